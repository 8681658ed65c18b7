"""Nothing silent, nothing lost: a damaged folder, a full disk, a dead run, bad numbers. Each
ends in a clear message naming the file, key or value, a documented exit code (run_study.EXIT)
and meta.json saying what happened; nothing written before is lost or changed; no traceback."""
import json
import os
import re
import shutil
import signal
import subprocess
import time

import numpy as np
import pytest

from yade_scripts import recorders as rec
from yade_scripts import run_meta, runlock
from yade_scripts import slurm_array
from yade_scripts import study
from conftest import ROOT, YADE, run_yade

PY = "/usr/bin/python3"


@pytest.fixture(scope="module")
def half_run(tmp_path_factory):
    """The smoke study run to half its length (rev 0.05 of 0.1): a folder to damage, resume and
    compare with the uninterrupted smoke_run."""
    results = tmp_path_factory.mktemp("half")
    run_yade("yade_scripts/run_study.py", "smoke", "--results", results, "--revolutions", 0.05)
    return results / "smoke" / "seed0"


def _copy(run_dir, tmp_path):
    results = tmp_path / "results"
    shutil.copytree(run_dir, results / "smoke" / "seed0")
    return results, results / "smoke" / "seed0"


def _files(run_dir):
    return {p: p.read_bytes() for p in run_dir.rglob("*") if p.is_file() and p.name != "run.lock"}


def _resume(results, *extra):
    return run_yade("yade_scripts/run_study.py", "smoke", "--results", results, *extra, check=False)


def _refused_untouched(results, run_dir, *needles):
    """The resume exits 2 naming what is wrong (every needle in stderr), no traceback, nothing changed."""
    before = _files(run_dir)
    proc = _resume(results)
    assert proc.returncode == 2, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    for needle in needles:
        assert needle in proc.stderr, (needle, proc.stderr)
    assert _files(run_dir) == before


# -- 1. timeseries.csv ----------------------------------------------------------------------------

def test_a_row_cut_mid_line_is_written_again_from_the_checkpoint_before(half_run, smoke_run, tmp_path):
    """The last row cut short (as `truncate -s -200`): the checkpoint after it does not fit the
    folder, so the run resumes from the one before, saying so, and ends with exactly the rows of
    the uninterrupted run (no glued line)."""
    results, run_dir = _copy(half_run, tmp_path)
    ts = run_dir / "timeseries.csv"
    os.truncate(ts, ts.stat().st_size - 200)
    proc = _resume(results)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "WARNING" in proc.stdout and "timeseries.csv: row 10 (line 11) is cut short" in proc.stdout
    assert "resuming from checkpoint.prev.npz" in proc.stdout
    assert ts.read_bytes() == open(os.path.join(smoke_run, "timeseries.csv"), "rb").read()


@pytest.mark.parametrize("damage, needle", [
    ("delete", "timeseries.csv is missing"),
    ("header", "timeseries.csv: its header"),
    ("cut early", "timeseries.csv: row 2 (line 3) is cut short"),
])
def test_a_timeseries_that_no_checkpoint_fits_is_refused_untouched(half_run, tmp_path, damage, needle):
    results, run_dir = _copy(half_run, tmp_path)
    ts = run_dir / "timeseries.csv"
    if damage == "delete":
        ts.unlink()
    elif damage == "header":
        ts.write_text(ts.read_text().replace("diss_ss", "dissipation_ss", 1))
    else:
        lines = ts.read_text().splitlines(keepends=True)
        ts.write_text("".join(lines[:2]) + lines[2][:20])
    _refused_untouched(results, run_dir, needle, "no checkpoint to resume from")
    assert ts.exists() == (damage != "delete")  # a deleted file is not made again as a header


# -- 2. snapshots and settled.npz -------------------------------------------------------------------

@pytest.mark.parametrize("damage, needle", [
    ("delete", "snapshots/snap_000001.npz is missing"),
    ("truncate", "snapshots/snap_000001.npz is damaged"),
    ("settled", "settled.npz is missing"),
])
def test_a_lost_or_damaged_snapshot_is_refused_naming_it(half_run, tmp_path, damage, needle):
    results, run_dir = _copy(half_run, tmp_path)
    snap = run_dir / "snapshots" / "snap_000001.npz"
    if damage == "delete":
        snap.unlink()
    elif damage == "truncate":
        os.truncate(snap, snap.stat().st_size // 2)
    else:
        (run_dir / "settled.npz").unlink()
    _refused_untouched(results, run_dir, needle)


def test_the_last_snapshot_lost_is_written_again(half_run, smoke_run, tmp_path):
    """The snapshot of the last checkpoint lost: the run resumes from the checkpoint before and
    writes it again, the same to the bit."""
    results, run_dir = _copy(half_run, tmp_path)
    last = sorted((run_dir / "snapshots").iterdir())[-1]
    last.unlink()
    proc = _resume(results)
    assert proc.returncode == 0 and f"snapshots/{last.name} is missing" in proc.stdout
    a, b = np.load(last), np.load(os.path.join(smoke_run, "snapshots", last.name))
    np.testing.assert_array_equal(a["pos"], b["pos"])


def test_a_thinned_folder_resumes_and_a_lost_snapshot_is_still_refused(half_run, smoke_run, tmp_path):
    """analysis.thin records what it removed (meta.json thinned_snapshots, only snapshots with an
    analysis row); the run resumes over those gaps, and over the kept snapshots made compact, to the
    rows of the uninterrupted run. A snapshot removed by hand is not one of them."""
    from analysis import report, thin

    results, run_dir = _copy(half_run, tmp_path)
    report.analyse_run(str(run_dir))
    (run_dir / "snapshots" / "snap_000001.npz").unlink()  # as thin removes one (the smoke drum's are all kept)
    thin.record_thinned(str(run_dir), json.load(open(run_dir / "meta.json")), {0, 2})
    assert all(thin.compact(str(run_dir / "snapshots" / f"snap_{k:06d}.npz")) for k in (0, 2))
    assert json.load(open(run_dir / "meta.json"))["thinned_snapshots"] == [[1, 1]]
    spare = tmp_path / "spare"
    shutil.copytree(results, spare)
    (spare / "smoke" / "seed0" / "snapshots" / "snap_000000.npz").unlink()  # not thinned: lost
    _refused_untouched(spare, spare / "smoke" / "seed0", "snap_000000.npz is missing")
    assert _resume(results).returncode == 0
    assert (run_dir / "timeseries.csv").read_bytes() == open(os.path.join(smoke_run, "timeseries.csv"), "rb").read()


def test_analysis_of_a_damaged_snapshot_names_it_and_exits_2(tmp_path):
    """A snapshot cut short, or with NaN positions: analyse, vtk and thin say which file and what,
    exit 2, no traceback."""
    run_dir = tmp_path / "seed0"
    shutil.copytree(os.path.join(ROOT, "results", "demo", "seed0"), run_dir)
    snap = run_dir / "snapshots" / "snap_000003.npz"
    s = dict(np.load(snap))
    s["pos"][5, 0] = np.nan
    np.savez(snap, **s)
    for args in (["analysis.report", str(run_dir), "--force"], ["analysis.thin", str(run_dir)]):
        out = subprocess.run([PY, "-m", *args], capture_output=True, text=True, cwd=ROOT)
        assert out.returncode == 2 and "snap_000003.npz: 1 particle(s) with NaN" in out.stderr, out.stderr
        assert "Traceback" not in out.stderr
    assert snap.exists() and len(list((run_dir / "snapshots").iterdir())) > 8  # thin deleted nothing
    os.truncate(snap, 1000)
    for args in (["analysis.report", str(run_dir)], ["analysis.vtk_export", str(run_dir), "--out", str(tmp_path / "v")]):
        out = subprocess.run([PY, "-m", *args], capture_output=True, text=True, cwd=ROOT)
        assert out.returncode == 2 and "snap_000003.npz: unreadable" in out.stderr, out.stderr
        assert "Traceback" not in out.stderr


@pytest.mark.parametrize("snapshots", [1, 2, 6, 7, 8])
def test_analysis_of_a_young_run(tmp_path, snapshots):
    """A run of less than a revolution (1-8 snapshots of the demo drum) is analysed: every figure
    that its data allow, one order-parameter row per snapshot."""
    from analysis import report
    import pandas as pd

    run_dir = tmp_path / "seed0"
    shutil.copytree(os.path.join(ROOT, "results", "demo", "seed0"), run_dir)
    meta = json.load(open(run_dir / "meta.json"))
    per_snap = meta["output"]["rows_per_snapshot"]
    for p in (run_dir / "snapshots").iterdir():
        if int(p.name[5:11]) >= snapshots:
            p.unlink()
    for name in os.listdir(run_dir):
        if name.endswith(".csv") and name != "timeseries.csv" or name == "analysis.json":
            os.remove(run_dir / name)
    lines = (run_dir / "timeseries.csv").read_text().splitlines(keepends=True)
    (run_dir / "timeseries.csv").write_text("".join(lines[: 1 + (snapshots - 1) * per_snap]))
    meta.update(snapshots_written=snapshots, rows_written=(snapshots - 1) * per_snap, state="paused",
                revolutions_done=(snapshots - 1) / meta["params"]["snapshots_per_rev"])
    (run_dir / "meta.json").write_text(json.dumps(meta))
    summary = report.analyse_run(str(run_dir))
    assert len(pd.read_csv(run_dir / "order_parameters.csv")) == snapshots
    assert "fig1_order_parameters.png" in summary["figures"]


# -- 3. a full disk ---------------------------------------------------------------------------------

def _tmpfs(folder, size):
    """A tmpfs of that size mounted at folder (made); skips the test where it cannot be mounted.
    Yields the folder, unmounts after."""
    folder.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)],
                                           capture_output=True).returncode != 0:
        pytest.skip("a tmpfs cannot be mounted here (root and mount needed)")
    yield folder
    subprocess.run(["umount", "-l", str(folder)], capture_output=True)


@pytest.fixture
def small_disk(tmp_path):
    """A tmpfs of 100 KiB (a smoke run needs ~140 KiB)."""
    yield from _tmpfs(tmp_path / "disk", "100k")


def test_a_full_disk_stops_as_failed_and_resumes_once_there_is_room(small_disk, smoke_run):
    proc = _resume(small_disk)
    assert proc.returncode == 5, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr and "disk full" in proc.stderr
    run_dir = small_disk / "smoke" / "seed0"
    meta = json.load(open(run_dir / "meta.json"))
    assert meta["state"] == "failed" and meta["failure_kind"] == "disk full"
    assert "make room and run again" in meta["failure"]
    assert not [p for p in run_dir.rglob("*.part")]  # no partial file left
    assert not rec.Timeseries.misfits(str(run_dir / "timeseries.csv"), meta["rows_written"])
    status = subprocess.run([PY, "-m", "analysis.status", "--results", str(small_disk)], capture_output=True,
                            text=True, cwd=ROOT)
    assert "failed: disk full" in status.stdout
    subprocess.run(["mount", "-o", "remount,size=10m", str(small_disk)], check=True)
    assert _resume(small_disk).returncode == 0
    assert (run_dir / "timeseries.csv").read_bytes() == open(os.path.join(smoke_run, "timeseries.csv"), "rb").read()
    assert json.load(open(run_dir / "meta.json"))["state"] == "finished"


# -- 4. wall-clock budgets and a stop that is pending at a row boundary ---------------------------

@pytest.mark.parametrize("minutes", ["0", "-1", "nan"])
def test_a_checkpoint_interval_that_is_not_positive_is_refused(tmp_path, minutes):
    proc = _resume(tmp_path, "--checkpoint-minutes", minutes)
    assert proc.returncode == 2 and f"--checkpoint-minutes = {float(minutes)}" in proc.stderr
    assert not (tmp_path / "smoke").exists()


def test_a_stop_pending_when_rotation_resumes_adds_no_row(half_run, smoke_run, tmp_path):
    """Resumed on a row boundary with a stop already due (--max-minutes 1e-9): paused with the
    rows it had, and the next resume ends with exactly the uninterrupted rows (no duplicate)."""
    results, run_dir = _copy(half_run, tmp_path)
    before = (run_dir / "timeseries.csv").read_bytes()
    proc = _resume(results, "--max-minutes", "1e-9")
    assert proc.returncode == 0 and json.load(open(run_dir / "meta.json"))["state"] == "paused"
    assert (run_dir / "timeseries.csv").read_bytes() == before
    assert _resume(results).returncode == 0
    assert (run_dir / "timeseries.csv").read_bytes() == open(os.path.join(smoke_run, "timeseries.csv"), "rb").read()


# -- 5. status --------------------------------------------------------------------------------------

def _status(results):
    out = subprocess.run([PY, "-m", "analysis.status", "--results", str(results)], capture_output=True, text=True,
                         cwd=ROOT)
    assert "Traceback" not in out.stderr
    return out


def test_status_reads_the_lock_a_killed_run_is_stopped_and_a_garbled_meta_is_named(half_run, tmp_path):
    results = tmp_path / "results"
    run_dir = results / "smoke" / "seed0"
    proc = subprocess.Popen(YADE + [os.path.join(ROOT, "yade_scripts/run_study.py"), "smoke", "--results",
                                    str(results), "--revolutions", "1"], cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 300
        while time.time() < deadline:
            try:
                if json.load(open(run_dir / "meta.json"))["state"] == "rotating" and \
                        len((run_dir / "timeseries.csv").read_text().splitlines()) > 3:
                    break
            except (OSError, ValueError, KeyError):
                pass
            time.sleep(0.05)
        live = _status(results).stdout
        assert "rotating" in live and "stopped" not in live and "1" in live.splitlines()[1].split()[4]
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert json.load(open(run_dir / "meta.json"))["state"] == "rotating"
    dead = _status(results).stdout.splitlines()[1]
    assert "stopped (no process) at t = " in dead
    # one garbled meta.json among the runs: named, the others still shown
    shutil.copytree(half_run, results / "smoke" / "seed7")
    (results / "smoke" / "seed7" / "meta.json").write_text("{garbled")
    out = _status(results)
    assert out.returncode == 0 and "meta.json unreadable" in out.stdout and "stopped (no process)" in out.stdout


def test_status_of_a_run_paused_while_settling_shows_the_revolutions_given(tmp_path):
    results = tmp_path / "results"
    proc = run_yade("yade_scripts/run_study.py", "smoke", "--results", results, "--revolutions", 0.03,
                    "--max-minutes", 1e-9)
    assert proc.returncode == 0
    row = _status(results).stdout.splitlines()[1]
    assert "paused while settling" in row and " 0.03 " in row


# -- 6. SLURM: requeue only a run that paused ------------------------------------------------------

@pytest.mark.parametrize("why, code", [("other physics", 2), ("locked", 3)])
def test_the_array_task_of_a_run_that_cannot_go_on_ends_with_its_code_not_requeued(tmp_path, why, code):
    """The array script, run as SLURM would run a task (a stand-in scontrol that records calls):
    a seed refused (exit 2) or locked (exit 3) ends the task with that code and a log line."""
    results = tmp_path / "results"
    run_dir = results / "smoke" / "seed0"
    run_dir.mkdir(parents=True)
    p = study.load("smoke")[1]
    lock = None
    if why == "other physics":
        (run_dir / "meta.json").write_text(json.dumps({"params": dict(p, kn=1.0), "state": "paused"}))
    else:
        lock = runlock.acquire(str(run_dir))
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    calls = tmp_path / "scontrol.calls"
    (bin_dir / "scontrol").write_text(f"#!/bin/sh\necho \"$@\" >> {calls}\n")
    (bin_dir / "scontrol").chmod(0o755)
    script = slurm_array.script("smoke", seeds=[0], results=str(results))
    env = dict(os.environ, PATH=f"{bin_dir}:{os.environ['PATH']}", SLURM_ARRAY_TASK_ID="0", SLURM_ARRAY_JOB_ID="7")
    try:
        out = subprocess.run(["bash", "-c", script], capture_output=True, text=True, env=env, timeout=300)
    finally:
        if lock:
            lock.close()
    assert out.returncode == code, out.stdout + out.stderr
    assert f"exit {code}" in out.stdout and "not requeued" in out.stdout
    assert not calls.exists()


# -- 7. bad numbers and bad places: messages, not tracebacks ------------------------------------

@pytest.mark.parametrize("line, needle", [
    ("D = 1e300", "the drum's volume or particle count is not a finite number"),
    ("D = " + "9" * 401, f"D = an integer of {int('9' * 401).bit_length()} bits: must be a finite number"),
    ("number_ratio = 1000000\nfill_fraction = 1e-9", "the bed would hold 0 small and 0 large particles"),
    ("cylinder_segments = 100000000", "cylinder_segments = 100000000: must be in [12, 4096]"),
    ("axial_segments = 100000000", "axial_segments = 100000000: must be in [1, 4096]"),
])
def test_absurd_numbers_are_refused_before_anything_is_written(tmp_path, line, needle):
    study_file = tmp_path / "absurd.toml"
    study_file.write_text(f'extends = "{ROOT}/studies/smoke.toml"\n{line}\n')
    with pytest.raises(study.StudyError, match=needle.replace("[", r"\[").replace("]", r"\]")):
        study.load(str(study_file))
    proc = run_yade("yade_scripts/run_study.py", study_file, "--results", tmp_path / "r", check=False)
    assert proc.returncode == 2 and needle in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "r").exists()


def test_results_that_is_a_file_is_refused(tmp_path):
    not_a_folder = tmp_path / "results"
    not_a_folder.write_text("x")
    proc = run_yade("yade_scripts/run_study.py", "smoke", "--results", not_a_folder, check=False)
    assert proc.returncode == 2 and "is a file, not a folder" in proc.stderr and "Traceback" not in proc.stderr
    assert not_a_folder.read_text() == "x"


def test_a_meta_json_whose_params_are_not_a_table_is_refused_everywhere(tmp_path):
    run_dir = tmp_path / "smoke" / "seed0"
    run_dir.mkdir(parents=True)
    (run_dir / "meta.json").write_text('{"params": 5}')
    proc = run_yade("yade_scripts/run_study.py", "smoke", "--results", tmp_path, check=False)
    assert proc.returncode == 2 and "meta.json is damaged" in proc.stderr and "Traceback" not in proc.stderr
    out = subprocess.run([PY, "-m", "analysis.report", str(run_dir)], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 2 and "params = '5': must be a table" in out.stderr and "Traceback" not in out.stderr
    assert (run_dir / "meta.json").read_text() == '{"params": 5}'


# -- 8. settling checkpoints on the wall clock -------------------------------------------------------

def test_a_kill_while_settling_loses_at_most_the_checkpoint_interval(smoke_run, tmp_path):
    """--checkpoint-minutes also keeps the settling bed (settling.npz, state "settling"); SIGKILL
    after one such checkpoint, and the resumed run settles to exactly the uninterrupted bed."""
    results = tmp_path / "results"
    run_dir = results / "smoke" / "seed0"
    proc = subprocess.Popen(YADE + [os.path.join(ROOT, "yade_scripts/run_study.py"), "smoke", "--results",
                                    str(results), "--checkpoint-minutes", "0.002"], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 300
        kept = None
        while time.time() < deadline and proc.poll() is None:
            try:
                kept = int(np.load(run_dir / "settling.npz")["settle_steps"])
                if json.load(open(run_dir / "meta.json"))["state"] == "settling":
                    break
            except (OSError, ValueError, KeyError, EOFError):
                pass
            time.sleep(0.01)
        else:
            pytest.fail("no settling checkpoint before the bed settled")
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert kept and kept > 0
    out = run_yade("yade_scripts/run_study.py", "smoke", "--results", results)
    assert "settling resumed at t = " in out.stdout
    a, b = np.load(run_dir / "settled.npz"), np.load(os.path.join(smoke_run, "settled.npz"))
    np.testing.assert_array_equal(a["pos"], b["pos"])
    assert (run_dir / "timeseries.csv").read_bytes() == open(os.path.join(smoke_run, "timeseries.csv"), "rb").read()


@pytest.mark.parametrize("command", [["status"], ["report"], ["analyse", "demo"], ["thin", "results/demo/seed0"]])
def test_the_analysis_before_setup_says_to_run_setup(tmp_path, command):
    """Debian's python3 without numpy (a machine before `./run_all.sh setup`): a message and exit
    2, no traceback. numpy is hidden by a package of that name that fails to import."""
    fake = tmp_path / "numpy"
    fake.mkdir()
    (fake / "__init__.py").write_text("raise ImportError('numpy hidden by the test')\n")
    proc = subprocess.run([os.path.join(ROOT, "run_all.sh"), *command], capture_output=True, text=True, timeout=60,
                          cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(tmp_path)))
    assert proc.returncode == 2
    assert "run ./run_all.sh setup first" in proc.stderr and "Traceback" not in proc.stderr


def benchmark(*args):
    proc = run_yade("yade_scripts/benchmark.py", "demo", "--steps", 3, *args, check=False)
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("BENCHMARK ")]
    return proc, json.loads(line[0][10:]) if line else None


@pytest.mark.parametrize("args, needle", [(("--start", "no_such_bed.npz"), "--start no_such_bed.npz: no such file"),
                                          (("--drop-seconds", -1), "--drop-seconds = -1.0: must be >= 0"),
                                          (("--start", "results/demo/seed0/settled.npz", "--drop-seconds", 0.1),
                                           "argument --drop-seconds: not allowed with argument --start")])
def test_a_benchmark_with_a_bed_that_cannot_be_had_is_refused(args, needle):
    proc, out = benchmark(*args)
    assert proc.returncode == 2 and needle in proc.stderr and out is None


def test_a_benchmark_starts_from_the_bed_asked_for():
    """--drop-seconds places a bed although the study has a settled run (the speed issue's bed);
    without it the settled run's bed is taken."""
    _, settled = benchmark()
    _, placed = benchmark("--drop-seconds", 0.001)
    assert settled["start"] == "results/demo/seed0/settled.npz"
    assert placed["start"] == "placed and dropped for 0.001 s"


@pytest.mark.parametrize("args, needle", [
    (["demo", "--start", "no_such_bed.npz", "--against", "liggghts"], "--start no_such_bed.npz: no such file"),
    (["demo", "--threads", "0", "--against", "liggghts"], "--threads = [0]: must be >= 1"),  # --against last
    (["--against", "liggghts", "demo", "--repeats", "0"], "--repeats = 0: must be >= 1"),
    (["demo", "--against", "liggghts", "--drop-seconds", "-1"], "--drop-seconds = -1.0: must be >= 0"),
    (["demp", "--against", "liggghts"], "did you mean 'demo'?"),
    (["demo", "--against", "lammps"], "only 'liggghts' is known (got 'lammps')"),
])
def test_a_side_by_side_benchmark_with_bad_options_is_refused_before_liggghts_is_installed(args, needle):
    proc = subprocess.run([os.path.join(ROOT, "run_all.sh"), "bench", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2 and needle in proc.stderr, proc.stderr[-1500:]
    assert "liggghts" not in proc.stdout.lower() and "Traceback" not in proc.stderr  # nothing installed, nothing run


def _array_task(tmp_path, results, revolutions=None, signal_after=None):
    """The array script run as SLURM runs a task, with a stand-in scontrol that records its calls;
    signal_after: SIGTERM to the task's shell after that many seconds (SLURM's warning)."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir(exist_ok=True)
    calls = tmp_path / "scontrol.calls"
    (bin_dir / "scontrol").write_text(f"#!/bin/sh\necho \"$@\" >> {calls}\n")
    (bin_dir / "scontrol").chmod(0o755)
    script = slurm_array.script("smoke", seeds=[0], results=str(results), revolutions=revolutions)
    env = dict(os.environ, PATH=f"{bin_dir}:{os.environ['PATH']}", SLURM_ARRAY_TASK_ID="0", SLURM_ARRAY_JOB_ID="7")
    proc = subprocess.Popen(["bash", "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    if signal_after is not None:
        time.sleep(signal_after)
        proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=300)
    return proc.returncode, out + err, calls.read_text() if calls.exists() else ""


def test_the_array_task_of_a_run_already_at_its_target_ends_not_requeued(half_run, tmp_path):
    """A folder at the task's --revolutions whose meta.json says "paused" (a pause that came with the
    last row): the run has nothing to do, says "at target", and the task ends: no requeue loop."""
    results, run_dir = _copy(half_run, tmp_path)
    meta = json.load(open(run_dir / "meta.json"))
    (run_dir / "meta.json").write_text(json.dumps(dict(meta, state="paused")))
    code, log, calls = _array_task(tmp_path, results, revolutions=0.05)
    assert code == 0 and "not requeued" in log and "at target" in log, log
    assert calls == ""
    assert json.load(open(run_dir / "meta.json"))["state"] == "at target"


@pytest.mark.parametrize("seconds", [0.05, 0.6])
def test_the_array_task_warned_in_its_first_moments_is_requeued(tmp_path, seconds):
    """SLURM's SIGTERM before the run has begun (the task's shell, setup, the launcher's import):
    the task requeues itself (exit 0), and the folder is one that the next task continues."""
    results = tmp_path / "results"
    code, log, calls = _array_task(tmp_path, results, signal_after=seconds)
    assert code == 0 and "requeued" in log and "not requeued" not in log, log
    assert "requeue 7_0" in calls
    again = _resume(results)
    assert again.returncode == 0, again.stderr[-2000:]
    assert json.load(open(results / "smoke" / "seed0" / "meta.json"))["state"] == "finished"


def test_a_name_or_folder_an_sbatch_line_cannot_hold_is_refused(tmp_path):
    with pytest.raises(study.StudyError, match="holds a space"):
        slurm_array.script("smoke", results=str(tmp_path / "my results"))
    proc = subprocess.run([os.path.join(ROOT, "run_all.sh"), "slurm", "smoke", "--results", str(tmp_path / "a b"),
                           "--dry-run"], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2 and "holds a space" in proc.stderr
    assert not (tmp_path / "a b").exists()


def test_slurm_help_prints_the_options_and_submits_nothing(tmp_path):
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "sbatch").write_text(f"#!/bin/sh\ntouch {tmp_path}/submitted\n")
    (bin_dir / "sbatch").chmod(0o755)
    env = dict(os.environ, PATH=f"{bin_dir}:{os.environ['PATH']}")
    proc = subprocess.run([os.path.join(ROOT, "run_all.sh"), "slurm", "--help"], capture_output=True, text=True,
                          cwd=ROOT, env=env)
    assert proc.returncode == 0 and "--partition" in proc.stdout and "--dry-run" in proc.stdout
    assert not (tmp_path / "submitted").exists()


def test_thin_holds_the_run_lock_while_it_works(tmp_path, monkeypatch):
    """A run started while thin deletes snapshots is refused (the folder is busy), not let in to
    write snapshots that thin then deletes."""
    from analysis import thin
    from synthetic import write_run

    run_dir = str(tmp_path / "synthetic" / "seed0")
    write_run(run_dir, n_snapshots=5)
    seen = []

    def thin_stub(run_dir, last_revs=0.0, dry_run=False):
        try:
            runlock.acquire(run_dir).close()
            seen.append("a run got in")
        except runlock.RunFolderBusy as e:
            seen.append(str(e))
        return [], [], []
    monkeypatch.setattr(thin, "thin", thin_stub)
    assert thin.main([run_dir]) == 0
    assert len(seen) == 1 and "being written by thin" in seen[0]
    assert runlock.lock_holder(run_dir) is None  # dropped when thin is done


def test_analysis_of_a_run_shorter_than_any_window(tmp_path):
    """`run smoke --revolutions 0.125` (a valid short run): analyse exits 0; the repose profile says
    why it has no angle where none could be fitted, and the figure says so."""
    run_yade("yade_scripts/run_study.py", "smoke", "--results", tmp_path, "--revolutions", 0.125)
    proc = subprocess.run([PY, "-m", "analysis.report", str(tmp_path / "smoke" / "seed0")], capture_output=True,
                          text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rep = json.load(open(tmp_path / "smoke" / "seed0" / "analysis.json"))["repose"]
    assert rep["end_minus_middle_deg"] is not None or rep["why_none"]
    assert (tmp_path / "smoke" / "seed0" / "figures" / "fig_repose_profile.png").exists()


def _edit_csv_cell(path, column, value, row=3):
    lines = path.read_text().splitlines(keepends=True)
    header = lines[0].rstrip("\n").split(",")
    cells = lines[row].rstrip("\n").split(",")
    cells[header.index(column)] = value
    lines[row] = ",".join(cells) + "\n"
    path.write_text("".join(lines))


def _drop_key(path, key):
    s = dict(np.load(path))
    s.pop(key)
    np.savez(path, **s)


def _set_key(path, key, value):
    s = dict(np.load(path))
    s[key] = value
    np.savez(path, **s)


def _without_table_hashes(run_dir):
    """An analysis.json from before the tables were hashed: a damaged table is then read, not rebuilt."""
    summary = json.load(open(run_dir / "analysis.json"))
    summary.pop("tables_sha256", None)
    (run_dir / "analysis.json").write_text(json.dumps(summary))


def _set_meta(run_dir, **values):
    meta = json.load(open(run_dir / "meta.json"))
    meta.update(values)
    (run_dir / "meta.json").write_text(json.dumps(meta))


def _edit_meta(run_dir, edit):
    meta = json.load(open(run_dir / "meta.json"))
    edit(meta)
    (run_dir / "meta.json").write_text(json.dumps(meta))


DAMAGED_META = [  # a meta.json edited by hand or by another tool: refused naming the key, by the analysis and status
    ("meta params without D", lambda m: m["params"].pop("D"), "meta.json: params: no 'D'"),
    ("meta params without cylinder_segments", lambda m: m["params"].pop("cylinder_segments"),
     "meta.json: params: no 'cylinder_segments'"),
    ("meta params without boundary", lambda m: m["params"].pop("boundary"), "meta.json: params: no 'boundary'"),
    ("meta params D a string", lambda m: m["params"].update(D="x"), "params: D = 'x': must be of type float"),
    ("meta params D negative", lambda m: m["params"].update(D=-0.1), "params: D = -0.1: must be > 0"),
    ("meta no study", lambda m: m.pop("study"), "meta.json: no 'study'"),
    ("meta seed a string", lambda m: m.update(seed="0"), "seed = '0': must be a whole number >= 0"),
    ("meta revolutions_done a string", lambda m: m.update(revolutions_done="abc"),
     "revolutions_done = 'abc': must be a finite number >= 0"),
    ("meta revolutions_done NaN", lambda m: m.update(revolutions_done=float("nan")),
     "revolutions_done = 'nan': must be a finite number >= 0"),
    ("meta sessions not a list", lambda m: m.update(sessions={"a": 1}), "sessions = \"{'a': 1}\": must be a list"),
]


DAMAGED_INPUTS = [(what, lambda d, edit=edit: _edit_meta(d, edit), needle) for what, edit, needle in DAMAGED_META] + [
    ("timeseries empty", lambda d: (d / "timeseries.csv").write_text(""), "timeseries.csv: empty"),
    ("timeseries text cell", lambda d: _edit_csv_cell(d / "timeseries.csv", "e_kin", "abc"),
     "timeseries.csv: column e_kin, row 3: 'abc' is not a number"),
    ("timeseries NaN cell", lambda d: _edit_csv_cell(d / "timeseries.csv", "diss_ss", ""),
     "timeseries.csv: column diss_ss, row 3: empty or not finite"),
    ("timeseries no column", lambda d: (d / "timeseries.csv").write_text("t,rev\n0.1,0.025\n"),
     "timeseries.csv: no column diss_ss"),
    ("order parameters empty", lambda d: (d / "order_parameters.csv").write_text(""), "order_parameters.csv: empty"),
    ("bed profiles text, not hashed",
     lambda d: (_edit_csv_cell(d / "bed_profiles.csv", "snapshot", "x"), _without_table_hashes(d)),
     "bed_profiles.csv: column snapshot, row 3: 'x' is not a number"),
    ("thinned huge range", lambda d: _set_meta(d, thinned_snapshots=[[0, 3e9]]), "thinned_snapshots holds [0, 3000000000.0]"),
    ("thinned past written", lambda d: _set_meta(d, thinned_snapshots=[[1, 10 ** 9]]), "past the"),
    ("thinned not a list", lambda d: _set_meta(d, thinned_snapshots={"a": 1}), "must be a list"),
    ("snapshot no radius", lambda d: _drop_key(d / "snapshots" / "snap_000004.npz", "radius"), "snap_000004.npz: no radius"),
    ("snapshot no rev", lambda d: _drop_key(d / "snapshots" / "snap_000004.npz", "rev"), "snap_000004.npz: no rev"),
    ("snapshot radius shape", lambda d: _set_key(d / "snapshots" / "snap_000004.npz", "radius", np.ones(3)),
     "snap_000004.npz: radius has shape (3,)"),
    ("snapshot t not a number", lambda d: _set_key(d / "snapshots" / "snap_000004.npz", "t", np.array([1.0, 2.0])),
     "snap_000004.npz: t and rev must be finite numbers"),
    ("snapshot negative radii", lambda d: _set_key(d / "snapshots" / "snap_000004.npz", "radius",
                                                  -np.load(d / "snapshots" / "snap_000004.npz")["radius"]),
     "snap_000004.npz: 531 radius value(s) not a finite number > 0"),
    ("snapshots written huge", lambda d: _set_meta(d, snapshots_written=10 ** 6),
     "snapshots_written = 1000000: more than"),
    ("timeseries out of order", lambda d: (d / "timeseries.csv").write_text(
        "".join((lambda ls: ls[:3] + [ls[4], ls[3]] + ls[5:])((d / "timeseries.csv").read_text().splitlines(True)))),
     "timeseries.csv: row 4"),
]


@pytest.mark.parametrize("what, damage, needle", DAMAGED_INPUTS, ids=[c[0] for c in DAMAGED_INPUTS])
def test_damaged_analysis_inputs_are_named_with_exit_2_never_a_traceback(tmp_path, what, damage, needle):
    """Each damaged input of the analysis (the run's files and the analysis's own tables) ends
    `analyse` with exit 2 and a message naming the file and what is wrong; nothing is averaged in."""
    run_dir = tmp_path / "demo" / "seed0"
    shutil.copytree(os.path.join(ROOT, "results", "demo", "seed0"), run_dir)
    damage(run_dir)
    out = subprocess.run([PY, "-m", "analysis.report", str(run_dir), "--force"], capture_output=True, text=True,
                         cwd=ROOT)
    assert out.returncode == 2 and needle in out.stderr, out.stderr[-2000:]
    assert "Traceback" not in out.stderr


@pytest.mark.parametrize("what, edit, needle", DAMAGED_META, ids=[c[0] for c in DAMAGED_META])
def test_a_damaged_meta_json_is_named_in_status_and_vtk(tmp_path, what, edit, needle):
    """The same damaged meta.json in status (its row says what is wrong, no traceback) and in vtk
    (exit 2, nothing written) as in the analysis."""
    from analysis import status

    run_dir = tmp_path / "demo" / "seed0"
    shutil.copytree(os.path.join(ROOT, "results", "demo", "seed0"), run_dir)
    _edit_meta(run_dir, edit)
    row = status.status_row(str(run_dir))
    missing = ": no '" in needle  # a key the analysis needs (status and vtk need fewer)
    assert ("unreadable" in row[2] and needle.split("meta.json: ")[-1] in row[2]) != missing, row
    out = subprocess.run([PY, "-m", "analysis.vtk_export", str(run_dir), "--out", str(tmp_path / "v"), "--every", "8"],
                         capture_output=True, text=True, cwd=ROOT)
    assert "Traceback" not in out.stderr, out.stderr[-1500:]
    if needle != "meta.json: no 'study'":  # (the export draws the drum: it needs no study name)
        assert out.returncode == 2 and needle.split("meta.json: ")[-1] in out.stderr, out.stderr[-1500:]
        assert not (tmp_path / "v").exists()


DAMAGED_ANALYSIS = [("[1, 2]", "not a table (got [1, 2])"), ('{"figures": null}', "figures = 'None': must be a list"),
                    ('{"figures": 3}', "figures = '3'"), ('{"analysis_version": [1]}', "analysis_version = '[1]'"),
                    ('{"tables_sha256": "x"}', "tables_sha256 = 'x': must be a table"),
                    ('{"inputs_sha256": null}', "inputs_sha256 = 'None'")]


def test_an_analysis_json_that_is_not_an_analysis_is_made_again(tmp_path):
    """analysis.json is the analysis's own output: garbled, or one of the keys that say whether it is
    current of the wrong kind, it is named and made again (never a traceback, never trusted)."""
    from analysis import runs

    run_dir = tmp_path / "demo" / "seed0"
    shutil.copytree(os.path.join(ROOT, "results", "demo", "seed0"), run_dir)
    good = json.load(open(run_dir / "analysis.json"))
    for text, needle in DAMAGED_ANALYSIS:
        damaged = json.loads(text)
        (run_dir / "analysis.json").write_text(json.dumps(dict(good, **damaged) if isinstance(damaged, dict)
                                                          else damaged))
        with pytest.raises(runs.RunDataError, match=re.escape(needle)):
            runs.load_analysis(str(run_dir))
    out = subprocess.run([PY, "-m", "analysis.report", str(run_dir)], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0 and "analysed afresh" in out.stderr, out.stderr[-2000:]
    assert json.load(open(run_dir / "analysis.json"))["figures"] == good["figures"]


def test_a_lost_snapshot_is_named_by_the_analysis_and_kept_in_analysis_json(tmp_path):
    run_dir = tmp_path / "demo" / "seed0"
    shutil.copytree(os.path.join(ROOT, "results", "demo", "seed0"), run_dir)
    meta = json.load(open(run_dir / "meta.json"))
    thinned = run_meta.thinned_snapshots(meta)
    k = next(k for k in range(1, meta["snapshots_written"]) if k not in thinned)
    (run_dir / "snapshots" / f"snap_{k:06d}.npz").unlink()
    out = subprocess.run([PY, "-m", "analysis.report", str(run_dir)], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0 and f"snapshots [{k}] are missing (not thinned)" in out.stderr, out.stderr[-2000:]
    assert json.load(open(run_dir / "analysis.json"))["lost_snapshots"] == [k]


def test_a_run_refuses_a_malformed_thinned_record_before_expanding_it(half_run, tmp_path):
    results, run_dir = _copy(half_run, tmp_path)
    _set_meta(run_dir, thinned_snapshots=[[0, 3e9]])
    _refused_untouched(results, run_dir, "thinned_snapshots holds [0, 3000000000.0]")


def test_the_analysis_waits_for_thin_and_not_for_a_live_run(tmp_path):
    """While thin holds a folder, analyse and vtk refuse (exit 2, "thin is working on it") and write
    nothing; a run's lock (a live run) does not stop them."""
    run_dir = tmp_path / "demo" / "seed0"
    shutil.copytree(os.path.join(ROOT, "results", "demo", "seed0"), run_dir)
    for by, code in (("thin", 2), ("run", 0)):
        lock = runlock.acquire(str(run_dir), by=by)
        try:
            for args in (["analysis.report", str(run_dir), "--force"],
                         ["analysis.vtk_export", str(run_dir), "--out", str(tmp_path / "v"), "--every", "50"]):
                out = subprocess.run([PY, "-m", *args], capture_output=True, text=True, cwd=ROOT)
                assert out.returncode == code, (by, args, out.stderr[-1500:])
                assert ("thin (pid" in out.stderr) == (by == "thin")
        finally:
            lock.close()


@pytest.fixture
def read_only(tmp_path):
    """A tmpfs the test fills, then remounts read-only."""
    yield from _tmpfs(tmp_path / "ro", "10m")


def test_a_read_only_results_folder_gives_messages_not_tracebacks(read_only, smoke_run, half_run):
    """A finished run there: nothing to do, exit 0; one that would go on: exit 5, nothing written;
    its analysis: exit 5, naming the file it could not write."""
    shutil.copytree(smoke_run, read_only / "done" / "smoke" / "seed0")
    shutil.copytree(half_run, read_only / "half" / "smoke" / "seed0")
    subprocess.run(["mount", "-o", "remount,ro", str(read_only)], check=True)
    done = _resume(read_only / "done")
    assert done.returncode == 0 and "nothing to do" in done.stdout, done.stderr[-1500:]
    half = _resume(read_only / "half")
    assert half.returncode == 5 and "Traceback" not in half.stderr and "nothing was written" in half.stderr
    ana = subprocess.run([PY, "-m", "analysis.report", str(read_only / "half" / "smoke" / "seed0"), "--force"],
                         capture_output=True, text=True, cwd=ROOT)
    assert ana.returncode == 5 and "Traceback" not in ana.stderr and "make it writable" in ana.stderr, ana.stderr[-1500:]
    for command in (["analysis.reproduction", "--results", str(read_only / "done"), "--out", str(read_only / "R.md")],
                    ["analysis.vtk_export", str(read_only / "done" / "smoke" / "seed0")]):
        out = subprocess.run([PY, "-m", *command], capture_output=True, text=True, cwd=ROOT, timeout=60)
        assert out.returncode == 5 and f"cannot write {read_only}" in out.stderr and "analysed" not in out.stdout, \
            (command, out.stderr[-1500:])  # the report: before it looks for runs


def test_sigterm_to_run_all_reaches_the_analysis_itself(tmp_path):
    """./run_all.sh analyse (as report, compare, thin, vtk, status, bench) execs its one process: a
    SIGTERM from timeout or a batch system ends the analysis, not only the shell in front of it
    (which left it writing on), and analysis.json is whole, the old one or the new."""
    run = tmp_path / "demo" / "seed0"
    shutil.copytree(os.path.join(ROOT, "results", "demo", "seed0"), run)
    proc = subprocess.Popen([os.path.join(ROOT, "run_all.sh"), "analyse", str(run), "--force"], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(2.0)  # the analysis of the demo run takes ~10 s
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=30)
        time.sleep(0.5)
        left = subprocess.run(["pgrep", "-f", f"analysis.report {run}"], capture_output=True, text=True).stdout
        assert left.strip() == "", "the analysis went on after its command was stopped"
    finally:
        subprocess.run(["pkill", "-f", f"analysis.report {run}"])
    json.loads((run / "analysis.json").read_text())


@pytest.mark.parametrize("command, out, needle", [
    ("report", "{tmp}", "{tmp}: a folder, not a file"),
    ("report", "{tmp}/a_file/R.md", "{tmp}/a_file is a file, not a folder"),
    ("report", "/proc/R.md", "nothing can be written in /proc"),
    ("vtk", "{tmp}/a_file", "{tmp}/a_file: not a folder"),
    ("vtk", "/proc/v", "nothing can be written in /proc"),
])
def test_an_out_that_cannot_be_written_is_refused_before_any_work(tmp_path, command, out, needle):
    """The report analyses every run (minutes) and vtk every snapshot before they write: an --out
    that cannot be had is told at once, exit 2, the file there as it was, no traceback (the report
    before it looks for runs: here, in a folder that has none)."""
    (tmp_path / "a_file").write_text("mine")
    args = ["vtk", "demo", "--every", "50"] if command == "vtk" else ["report", "--results", str(tmp_path)]
    proc = subprocess.run([os.path.join(ROOT, "run_all.sh"), *args, "--out", out.format(tmp=tmp_path)],
                          capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert proc.returncode == 2 and needle.format(tmp=tmp_path) in proc.stderr, proc.stderr[-1500:]
    assert "analysed" not in proc.stdout and "Traceback" not in proc.stderr
    assert (tmp_path / "a_file").read_text() == "mine" and sorted(os.listdir(tmp_path)) == ["a_file"]


def test_a_meta_json_with_a_huge_snapshot_count_or_nested_too_deep_is_refused_and_status_shows_the_rest(tmp_path,
                                                                                                       capsys):
    """The audit: snapshots_written = 10^12 (MemoryError: every number below it was expanded) or a
    meta.json nested 10^5 deep (RecursionError, which hid every other run in status): the analysis
    refuses it naming the key (exit 2), status shows it unreadable with the whole reason, and the
    other runs."""
    import json as js

    from analysis import report, runs, status
    from synthetic import write_run

    good, huge, deep = (tmp_path / "s" / f"seed{k}" for k in range(3))
    for run in (good, huge, deep):
        write_run(str(run), n_snapshots=9, finished=False)
    meta = js.load(open(huge / "meta.json"))
    meta["snapshots_written"] = 10 ** 12
    (huge / "meta.json").write_text(js.dumps(meta))
    (deep / "meta.json").write_text("[" * 100000 + "]" * 100000)
    with pytest.raises(runs.RunDataError, match="snapshots_written = 1000000000000: more than"):
        report.analyse_run(str(huge))
    with pytest.raises(runs.RunDataError, match="nested too deep"):
        runs.load_meta(str(deep))
    assert status.main(["--results", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "seed0" in out and "unreadable" in out and "more than its" in out
