"""run_all.sh as a new user meets it: help, and a mistyped command."""
import json
import os
import re
import signal
import subprocess

import pandas as pd
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run_all(*args):
    return subprocess.run(["bash", os.path.join(ROOT, "run_all.sh"), *args], capture_output=True, text=True, timeout=60)


def test_help_lists_every_command_of_the_dispatcher():
    text = open(os.path.join(ROOT, "run_all.sh")).read()
    cases = set(re.findall(r"^  ([a-z]+)(?:\|[a-z-]+)*\)", text, flags=re.M)) - {"default"}
    for flag in ("help", "-h", "--help"):
        out = run_all(flag)
        assert out.returncode == 0 and not out.stderr
        listed = set(re.findall(r"^  \./run_all\.sh ([a-z]+)", out.stdout, flags=re.M))
        assert cases <= listed, cases - listed
    named = set(re.search(r'^COMMANDS="([a-z ]+)"', text, flags=re.M).group(1).split())  # what a typo is told
    assert cases <= named, cases - named


def test_a_mistyped_command_exits_2_with_the_nearest_one():
    out = run_all("repotr")
    assert out.returncode == 2 and "did you mean 'report'?" in out.stderr and "thin" in out.stderr


def test_paths_are_read_from_the_callers_folder(tmp_path):
    """A study file, --results and a run folder given relative to the folder run_all.sh is called
    from (not the project's root)."""
    (tmp_path / "mine.toml").write_text('extends = "smoke"\nrevolutions = 0.01\n')
    run_all = os.path.join(ROOT, "run_all.sh")
    proc = subprocess.run([run_all, "run", "mine.toml", "--results", "res"], cwd=tmp_path, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (tmp_path / "res" / "mine" / "seed0" / "meta.json").exists()
    status = subprocess.run([run_all, "status", "--results", "res"], cwd=tmp_path, capture_output=True, text=True)
    assert status.returncode == 0 and "mine" in status.stdout and "finished" in status.stdout
    thin = subprocess.run([run_all, "thin", "res/mine/seed0"], cwd=tmp_path, capture_output=True, text=True)
    assert thin.returncode == 0, thin.stderr[-2000:]


@pytest.mark.parametrize("extra", [[], ["--all-seeds"]])
def test_a_mistyped_study_exits_2_with_the_nearest_one(extra):
    proc = subprocess.run([os.path.join(ROOT, "run_all.sh"), "run", "papr", *extra], capture_output=True, text=True,
                          cwd=ROOT, timeout=300)
    assert proc.returncode == 2 and "did you mean 'paper'?" in proc.stderr, proc.stderr[-1500:]
    assert "Traceback" not in proc.stderr


def test_an_analysis_tool_that_cannot_write_says_which_file_and_exits_5(tmp_path):
    """A folder nobody may write in (/sys refuses even root): the file named, exit 5, no traceback;
    the same for any tool run through runs.cli (compare, report, vtk)."""
    from analysis import runs

    proc = subprocess.run([os.path.join(ROOT, "run_all.sh"), "vtk", "demo", "--out", "/sys/drum_vtk"], capture_output=True,
                          text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 5 and "cannot write /sys/drum_vtk" in proc.stderr and "Traceback" not in proc.stderr

    def read_only():
        raise OSError(30, "Read-only file system", str(tmp_path / "x.csv"))
    assert runs.cli("compare", read_only) == runs.WRITE_ERROR_EXIT


@pytest.mark.parametrize("command", [["status"], ["studies"], ["slurm", "paper", "--seeds", "0", "--dry-run"],
                                     ["sweep", "smoke", "--set", "mu=0.3,0.4", "--dry-run"]])
def test_a_reader_that_goes_away_ends_no_command_in_a_traceback(command):
    """`./run_all.sh status | head -1`: the reader closes the pipe before the command has written all;
    the command ends as it would have (exit 0), quietly, or as any Unix tool does there (the shell's
    printf of the SLURM script: SIGPIPE)."""
    proc = subprocess.Popen([os.path.join(ROOT, "run_all.sh"), *command], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    proc.stdout.close()  # before it writes a line
    err = proc.stderr.read()
    assert proc.wait(timeout=120) in (0, -signal.SIGPIPE) and "Traceback" not in err and "BrokenPipe" not in err, \
        err[-1500:]


@pytest.mark.parametrize("command, ending", [("status", ""), ("status paper", ""), ("studies", ""),
                                             ("report", "; REPRODUCTION.md was not written")])
def test_a_results_folder_that_is_not_there_is_named_and_nothing_is_made(tmp_path, command, ending):
    """One check (runs.results_folder) for each command that reads a --results folder as a whole."""
    gone = tmp_path / "no_such_results"
    proc = subprocess.run([os.path.join(ROOT, "run_all.sh"), *command.split(), "--results", str(gone)],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)
    prog = {"report": "reproduction"}.get(command, command.split()[0])
    assert proc.returncode == 2 and proc.stderr.strip().endswith(f"{prog}: --results {gone}: no such folder{ending}"), \
        proc.stderr[-1500:]
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("command", ["vtk", "compare", "analyse"])
def test_a_mistyped_study_of_the_analysis_tools_exits_2_with_the_nearest_one_that_has_runs(command):
    proc = subprocess.run([os.path.join(ROOT, "run_all.sh"), command, "paper_periodc"], capture_output=True,
                          text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 2 and "did you mean 'paper_periodic'?" in proc.stderr, proc.stderr[-1500:]
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize("command, needles", [
    ("run", ["--revolutions", "--max-minutes", "-j N", "--all-seeds", "--seed"]),
    ("analyse", ["--seed", "--force"]), ("compare", ["studies"]), ("status", ["--results"]),
    ("thin", ["--last-revs", "--dry-run"]), ("report", ["--out"]), ("vtk", ["--every", "--out"]),
    ("slurm", ["--partition", "--dry-run"]), ("bench", ["--steps"]), ("setup", ["--target"]),
    ("sweep", ["--set", "-j N", "--slurm", "--dry-run"]),
])
def test_every_command_has_its_help_without_building_or_yade(command, needles):
    proc = subprocess.run([os.path.join(ROOT, "run_all.sh"), command, "--help"], capture_output=True, text=True,
                          cwd=ROOT, timeout=60)
    assert proc.returncode == 0, proc.stderr
    for needle in needles:
        assert needle in proc.stdout, (command, needle, proc.stdout)
    described = re.findall(r"^  (-[-\w]+)", proc.stdout, flags=re.M)  # an option's line: one meaning each
    assert len(described) == len(set(described)), (command, sorted(o for o in described if described.count(o) > 1))
    assert "Using python version" not in proc.stdout + proc.stderr  # YADE was not imported


def test_vtk_takes_a_study_and_a_seed_like_analyse(tmp_path):
    proc = subprocess.run([os.path.join(ROOT, "run_all.sh"), "vtk", "demo", "--seed", "0", "--every", "50", "--out",
                           str(tmp_path / "v")], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "Glyph" in proc.stdout and (tmp_path / "v" / "run.pvd").exists()
    bad = subprocess.run([os.path.join(ROOT, "run_all.sh"), "vtk", "demo", "--seed", "7"], capture_output=True,
                         text=True, cwd=ROOT)
    assert bad.returncode == 2 and "demo: no run of seed 7" in bad.stderr and "its seeds there: 0" in bad.stderr
    for command in (["vtk", "demp", "--seed", "7"], ["analyse", "results/demp/seed0"]):  # a typo, a path: one message
        bad = subprocess.run([os.path.join(ROOT, "run_all.sh")] + command, capture_output=True, text=True, cwd=ROOT)
        assert bad.returncode == 2 and "not a run folder (no meta.json) and no runs of such a study" in bad.stderr
        assert "did you mean 'demo'?" in bad.stderr, bad.stderr


def test_studies_lists_every_study_with_its_particles_and_measured_cost(tmp_path):
    proc = subprocess.run([os.path.join(ROOT, "run_all.sh"), "studies"], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    names = sorted(f[:-5] for f in os.listdir(os.path.join(ROOT, "studies")) if f.endswith(".toml"))
    listed = [line.split()[0] for line in proc.stdout.splitlines()[1:]]
    assert listed == names
    paper = next(line for line in proc.stdout.splitlines() if line.startswith("paper "))
    assert "41,769" in paper
    # the measured cost: CPU-hours (wall time x threads) over the revolutions of the ended sessions
    from analysis import studies
    from synthetic import write_run
    run = tmp_path / "demo" / "seed0"
    write_run(str(run), n_snapshots=3)
    meta = json.load(open(run / "meta.json"))
    meta["sessions"] = [{"from_rev": 0, "to_rev": 2, "wall_s": 3600, "threads": 2, "ended": "x"},
                        {"from_rev": 2, "to_rev": 3, "wall_s": 1800, "threads": 1, "ended": "x"},
                        {"from_rev": 3, "to_rev": 3.5, "threads": 1}]  # still running: not counted
    (run / "meta.json").write_text(json.dumps(meta))
    assert studies.measured_cost("demo", str(tmp_path)) == (pytest.approx(2.5 / 3), 3)


def test_the_version_is_one_and_the_citation_says_it():
    version = open(os.path.join(ROOT, "VERSION")).read().strip()
    assert re.fullmatch(r"\d+\.\d+\.\d+", version)
    cff = open(os.path.join(ROOT, "CITATION.cff")).read()
    assert f'version: "{version}"' in cff and "license: GPL-2.0-or-later" in cff
    assert f"## {version}" in open(os.path.join(ROOT, "CHANGELOG.md")).read()
    assert "GNU GENERAL PUBLIC LICENSE" in open(os.path.join(ROOT, "LICENSE")).read()
    for flag in ("--version", "version"):
        out = subprocess.run([os.path.join(ROOT, "run_all.sh"), flag], capture_output=True, text=True, timeout=30)
        assert out.returncode == 0 and out.stdout == f"drum-segregation {version}\n"
    from yade_scripts import layout, run_meta
    assert layout.package_version() == version
    assert run_meta.new_session({"contact_engine": "fused"}, 0.0, 1.0, "c", "h", 1)["package_version"] == version


@pytest.mark.parametrize("stop", ["SIGTERM", "SIGHUP"])
def test_a_stop_request_to_a_sweep_pauses_every_running_combination(tmp_path, stop):
    """SIGTERM (a batch system's warning) or SIGHUP (a closed terminal) to `sweep -j 2`: both running
    combinations checkpoint and pause, the sweep says so and exits 0, and no compare is made."""
    import signal
    import time

    base = tmp_path / "long.toml"
    base.write_text(f'extends = "{ROOT}/studies/smoke.toml"\nseeds = [0]\nrevolutions = 20\n')
    results = tmp_path / "res"
    proc = subprocess.Popen([os.path.join(ROOT, "run_all.sh"), "sweep", str(base), "--set", "mu=0.3,0.5", "--folder",
                             str(tmp_path / "sw"), "--results", str(results), "-j", "2"], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            # under nohup (a suite run in the background) SIGHUP comes ignored, and a signal
                            # ignored when bash starts cannot be trapped: the sweep gets the default back
                            preexec_fn=lambda: signal.signal(signal.SIGHUP, signal.SIG_DFL))
    metas = [results / f"long-mu-{mu}" / "seed0" / "meta.json" for mu in ("0.3", "0.5")]

    def states():
        out = []
        for m in metas:
            try:
                out.append(json.load(open(m)).get("state"))
            except (OSError, ValueError):
                out.append(None)
        return out
    try:
        deadline = time.time() + 300
        while time.time() < deadline and states() != ["rotating", "rotating"] and proc.poll() is None:
            time.sleep(0.2)
        assert states() == ["rotating", "rotating"], states()
        proc.send_signal(getattr(signal, stop))
        out, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0 and "stopped on request" in out, out[-2000:] + err[-2000:]
    assert states() == ["paused", "paused"]
    assert not (results / "comparisons").exists()


def test_a_sweep_file_extends_its_base_relative_inside_the_project_and_absolute_outside(tmp_path, monkeypatch):
    """The sweep's files in studies/sweeps/ move with the project: a study of studies/ by a relative
    path; a base outside the project (or files written outside it) by its absolute path, which a
    relative one climbing out of the project would lose when the project moves. The project is one
    under tmp_path (the suite's own folders may lie inside the real one)."""
    from yade_scripts import layout, study, sweep

    project = tmp_path / "project"
    (project / "studies").mkdir(parents=True)
    monkeypatch.setattr(layout, "ROOT", str(project))
    inside, outside = project / "studies" / "base.toml", tmp_path / "mine.toml"
    for f in (inside, outside):
        f.write_text(f'extends = "{ROOT}/studies/smoke.toml"\n')
    sweeps = str(project / "studies" / "sweeps" / "base")
    cases = (((inside, sweeps), "../../base.toml"), ((outside, sweeps), str(outside)),
             ((inside, str(tmp_path / "sw")), str(inside)))
    for (base, folder), extends in cases:
        (path, text), = sweep.combinations(str(base), [("mu", [0.3])], folder=folder)
        assert f'extends = "{extends}"\n' in text, (base, folder, text)
        assert os.path.normpath(os.path.join(os.path.dirname(path), extends)) == str(base)


def test_a_sweep_writes_validated_study_files_runs_them_and_compares_them(tmp_path):
    """sweep over mu: one study file per value (extending the base), every run, then compare's table;
    a bad value is refused before anything is written or run."""
    base = tmp_path / "tiny.toml"
    base.write_text(f'extends = "{ROOT}/studies/smoke.toml"\nseeds = [0]\nrevolutions = 0.01\n')
    run_all = os.path.join(ROOT, "run_all.sh")
    bad = subprocess.run([run_all, "sweep", str(base), "--set", "mu=0.3,-1", "--folder", str(tmp_path / "sw")],
                         capture_output=True, text=True, cwd=tmp_path)
    assert bad.returncode == 2 and "mu = -1" in bad.stderr and "nothing written" in bad.stderr
    assert not (tmp_path / "sw").exists()
    for args, needle in ((["--set", "mu=0.3,0.3"], "0.3 given twice"), (["--set", "extends=a,b"], "not a study key"),
                         (["--set", "L=0.04,30.0"], "above --max-particles")):
        refused = subprocess.run([run_all, "sweep", str(base), *args, "--folder", str(tmp_path / "sw"),
                                  "--results", str(tmp_path / "res")], capture_output=True, text=True, cwd=tmp_path)
        assert refused.returncode == 2 and needle in refused.stderr, (args, refused.stderr)
        assert not (tmp_path / "sw").exists()
    dry = subprocess.run([run_all, "sweep", str(base), "--set", "mu=0.3,0.5", "--folder", str(tmp_path / "sw"),
                          "--dry-run"], capture_output=True, text=True, cwd=tmp_path)
    assert dry.returncode == 0 and "mu = 0.5\n" in dry.stdout and "sweep: mu = 0.3" in dry.stdout
    assert not (tmp_path / "sw").exists()
    proc = subprocess.run([run_all, "sweep", str(base), "--set", "mu=0.3,0.5", "--folder", str(tmp_path / "sw"),
                           "--results", str(tmp_path / "res"), "-j", "2"], capture_output=True, text=True,
                          cwd=tmp_path, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    files = sorted(os.listdir(tmp_path / "sw"))
    assert files == ["tiny-mu-0.3.toml", "tiny-mu-0.5.toml"]
    spans = []
    for f, mu in zip(files, (0.3, 0.5)):
        meta = json.load(open(tmp_path / "res" / f[:-5] / "seed0" / "meta.json"))
        assert meta["params"]["mu"] == mu and meta["state"] == "finished"
        assert meta["params"]["description"].endswith(f"; sweep: mu = {mu}")
        spans.append((meta["started"], meta["sessions"][-1]["ended"]))
    assert max(a for a, _ in spans) <= min(b for _, b in spans)  # -j 2: the two combinations ran at once
    assert "| tiny-mu-0.3/seed0 | 0.3 |" in proc.stdout and "| tiny-mu-0.5/seed0 | 0.5 |" in proc.stdout
    comparisons = tmp_path / "res" / "comparisons"
    assert (comparisons / "sweep-tiny.png").exists() and (comparisons / "sweep-tiny-against-mu.png").exists()
    assert list(pd.read_csv(comparisons / "sweep-tiny.csv")["param_mu"]) == [0.3, 0.5]


def test_all_seeds_with_one_seed_is_refused_naming_both_and_nothing_is_written(tmp_path):
    """'--all-seeds --seed 1' ran seed 1 once per seed of the study and summed it up as every seed;
    one or the other: exit 2, both named, no folder, no seed started."""
    for seed in (["--seed", "1"], ["--seed=1"]):
        proc = subprocess.run([os.path.join(ROOT, "run_all.sh"), "run", "smoke", "--all-seeds", *seed, "--results",
                               str(tmp_path / "res")], capture_output=True, text=True, cwd=ROOT, timeout=60)
        assert proc.returncode == 2 and "--seed 1 with --all-seeds" in proc.stderr, proc.stderr
        assert "started" not in proc.stdout and not (tmp_path / "res").exists()


@pytest.mark.parametrize("option, value, message", [
    ("--revolutions", "-3", "--revolutions = -3.0: must be a finite number > 0"),
    ("--max-minutes", "0", "--max-minutes = 0.0: must be > 0"),
    ("--revolutions", "abc", "argument --revolutions: invalid float value: 'abc'"),
])
def test_bad_run_options_are_refused_once_before_any_seed_starts(tmp_path, option, value, message):
    """The command line is checked before the build and before the seeds: with --all-seeds the
    message comes once, on the terminal (not in every seed's log), and no seed starts."""
    study_file = tmp_path / "bad_options.toml"
    study_file.write_text(f'extends = "{ROOT}/studies/smoke.toml"\nseeds = [0, 1]\n')
    for extra in ([], ["--all-seeds"]):
        proc = subprocess.run([os.path.join(ROOT, "run_all.sh"), "run", str(study_file), option, value, *extra,
                               "--results", str(tmp_path / "res")], capture_output=True, text=True, cwd=ROOT,
                              timeout=60)
        assert proc.returncode == 2 and proc.stderr.count(message) == 1, proc.stderr
        assert "started" not in proc.stdout and "Using python version" not in proc.stdout + proc.stderr
        assert not (tmp_path / "res").exists()


def test_the_readme_pandas_snippet_works_from_any_folder(tmp_path):
    """README's 'Data in pandas' block, run as a script of one's own from a folder outside the
    project with the project on PYTHONPATH, as the README says: it reads the committed runs by their
    study names and exits 0."""
    readme = open(os.path.join(ROOT, "README.md")).read()
    block = readme.split("## Data in pandas", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    script = tmp_path / "my_plot.py"
    script.write_text(block)
    env = dict(os.environ, PYTHONPATH=ROOT, MPLBACKEND="Agg")
    proc = subprocess.run(["/usr/bin/python3", str(script)], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "phi_o" in proc.stdout


def test_run_check_needs_no_yade_and_no_process_leaves_a_yade_temp_folder(tmp_path):
    """`run STUDY --check` confirms what would run and launches no YADE (no banner, no temporary
    folder); a script launched through yade_scripts/yade leaves no yade-* folder behind."""
    import glob
    import tempfile

    def yade_folders():
        return set(glob.glob(os.path.join(tempfile.gettempdir(), "yade-*")))

    before = yade_folders()
    proc = subprocess.run([os.path.join(ROOT, "run_all.sh"), "run", "smoke", "--check", "--results", str(tmp_path)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "the command line is valid" in proc.stdout and "189 particles" in proc.stdout
    assert "Using python version" not in proc.stdout + proc.stderr and not os.listdir(tmp_path)
    script = tmp_path / "hello.py"
    script.write_text("from yade import Omega\nprint(Omega().tmpFilename())\n")
    out = subprocess.run([os.path.join(ROOT, "yade_scripts", "yade"), str(script)], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0 and "yade-" in out.stdout
    assert not os.path.exists(os.path.dirname(out.stdout.strip().splitlines()[-1]))
    assert yade_folders() <= before


@pytest.mark.parametrize("jobs", ["0", "100000", "2x"])
def test_a_thread_count_out_of_range_is_refused_before_anything_starts(tmp_path, jobs):
    """-j 100000 segfaulted in OpenMP: run, the launcher and slurm take 1 to layout.MAX_THREADS (256)."""
    from yade_scripts import layout

    proc = subprocess.run([os.path.join(ROOT, "run_all.sh"), "run", "smoke", "-j", jobs, "--results", str(tmp_path)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and f"-j {jobs}" in proc.stderr and "[1, 256]" in proc.stderr
    assert not os.listdir(tmp_path)
    direct = subprocess.run([os.path.join(ROOT, "yade_scripts", "yade"), "-j", jobs, "x.py"], capture_output=True,
                            text=True, timeout=60)
    assert direct.returncode != 0 and "[1, 256]" in direct.stderr
    assert layout.MAX_THREADS == 256


def test_every_option_of_the_commands_says_what_it_does():
    """Each option and argument of run, slurm, compare, analyse, vtk, report and status has a help
    text (the audit found study, --results, --seed, --name, --seeds, --time, --grace-seconds and
    --revolutions without one)."""
    import argparse
    import contextlib
    import io

    from analysis import compare, reproduction, report, status, vtk_export
    from yade_scripts import run_study, slurm_array

    captured = []
    real = argparse.ArgumentParser.parse_args

    def capture(self, *a, **k):
        captured.append(self)
        raise SystemExit(0)
    argparse.ArgumentParser.parse_args = capture
    try:
        for main in (run_study.parse_args, slurm_array.main, compare.main, report.main, vtk_export.main,
                     reproduction.main, status.main):
            with contextlib.suppress(SystemExit), contextlib.redirect_stdout(io.StringIO()):
                main([])
    finally:
        argparse.ArgumentParser.parse_args = real
    missing = [f"{ap.prog}: {a.dest}" for ap in captured for a in ap._actions
               if not a.help and not isinstance(a, argparse._HelpAction)]
    assert len(captured) == 7 and not missing, missing
