"""./run_all.sh slurm against a real single-node SLURM started here (tests/local_slurm.py): an
array of two seeds whose time limit is hit, so each task checkpoints on SLURM's warning, is
requeued and resumes; both finish and pass the data contract with no duplicated or missing row."""
import json
import os
import subprocess
import time

import numpy as np
import pandas as pd
import pytest

import local_slurm  # noqa: E402
from yade_scripts import run_meta, study
from conftest import ROOT


def test_the_cluster_options_reach_the_script_and_a_container_wraps_the_run(tmp_path):
    """-j, --mem, --account, --partition become #SBATCH lines (threads: --cpus-per-task and the run's
    -j); --container runs each task's simulation inside the image; bad values are refused (exit 2)."""
    image = tmp_path / "debian12.sif"
    image.write_bytes(b"stand-in")
    out = subprocess.run([os.path.join(ROOT, "run_all.sh"), "slurm", "smoke", "-j", "2", "--mem", "4G", "--account",
                          "proj_1", "--partition", "long", "--container", str(image), "--dry-run"],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    for line in ("#SBATCH --cpus-per-task=2", "#SBATCH --mem=4G", "#SBATCH --account=proj_1",
                 "#SBATCH --partition=long", f"exec --bind {ROOT} {image} yade_scripts/yade -j 2 "):
        assert line in out.stdout, line
    assert "./run_all.sh run" not in out.stdout  # a task never runs setup (the plugin is built at submission)
    for bad, needle in ((["-j", "0"], "-j = 0"), (["--mem", "lots"], "--mem = 'lots'"),
                        (["--account", "a b"], "--account = 'a b'"), (["--container", "/nonexistent.sif"], "no such image")):
        proc = subprocess.run([os.path.join(ROOT, "run_all.sh"), "slurm", "smoke", *bad, "--dry-run"],
                              capture_output=True, text=True, cwd=ROOT)
        assert proc.returncode == 2 and needle in proc.stderr, (bad, proc.stderr)


def test_dry_run_prints_the_array_script():
    out = subprocess.run([os.path.join(ROOT, "run_all.sh"), "slurm", "smoke", "--seeds", "3", "5", "--time", "2:00:00",
                          "--grace-seconds", "120", "--dry-run"], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    s = out.stdout
    for line in ("#SBATCH --array=0-1", "#SBATCH --cpus-per-task=1", "#SBATCH --time=2:00:00",
                 "#SBATCH --signal=B:TERM@120", "#SBATCH --requeue", "seeds=(3 5)", "scontrol requeue"):
        assert line in s, line
    bad = subprocess.run([os.path.join(ROOT, "run_all.sh"), "slurm", "smoke", "--seeds", "1", "1", "--dry-run"],
                         capture_output=True, text=True, cwd=ROOT)
    assert bad.returncode == 2 and "--seeds" in bad.stderr


def test_each_tasks_line_is_checked_as_its_run_checks_it_and_a_big_study_can_be_submitted(tmp_path):
    """A value every task would refuse (exit 2 in each task's log, on the cluster, after the queue)
    is refused here, once; a study above run_study.py's 100,000-particle guard goes through with
    --max-particles, which each task's run gets."""
    big = tmp_path / "long_drum.toml"
    big.write_text(f'extends = "{ROOT}/studies/paper.toml"\nL = 0.66\n')  # three paper drums long: ~125k
    for args, needle in ((["smoke", "--revolutions", "-3"], "--revolutions = -3.0: must be a finite number > 0"),
                         ([str(big)], "above --max-particles = 100,000")):
        proc = subprocess.run([os.path.join(ROOT, "run_all.sh"), "slurm", *args, "--dry-run"], capture_output=True,
                              text=True, cwd=ROOT)
        assert proc.returncode == 2 and proc.stderr.count(needle) == 1 and not proc.stdout, (args, proc.stderr)
    out = subprocess.run([os.path.join(ROOT, "run_all.sh"), "slurm", str(big), "--max-particles", "200000",
                          "--revolutions", "10", "--dry-run"], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert f'run_study.py {big} --seed "$seed" --results {ROOT}/results --revolutions 10.0 --max-particles 200000 &' \
        in out.stdout


@pytest.fixture(scope="module")
def slurm(tmp_path_factory):
    if os.environ.get(local_slurm.OPT_OUT):
        pytest.skip(f"{local_slurm.OPT_OUT} is set: no SLURM installed or started (slurm-wlm, munge)")
    if os.geteuid() != 0 or not local_slurm.install():
        pytest.skip("slurm-wlm and munge could not be installed here (apt-get as root needed)")
    s = local_slurm.LocalSlurm(tmp_path_factory.mktemp("slurm")).start()
    yield s
    s.stop()


def _metas(results, seeds):
    metas = {}
    for seed in seeds:
        try:
            metas[seed] = json.load(open(results / "arr" / f"seed{seed}" / "meta.json"))
        except (OSError, ValueError):
            pass
    return metas


def test_array_hits_its_time_limit_checkpoints_requeues_and_finishes(slurm, tmp_path):
    """Two seeds of the demo drum, a 1-minute limit with 30 s of grace: each task is stopped by
    SLURM's warning, checkpoints and is requeued. Once both seeds have rotated and paused, the
    study's `revolutions` (not physics: a run may be extended or shortened between segments) is
    set a little past where they are, so the requeued tasks finish: two or three tasks per seed on
    a machine of any speed, instead of as many as 6 revolutions need."""
    study_file = tmp_path / "arr.toml"
    base = f'extends = "{ROOT}/studies/demo.toml"\nseeds = [0, 1]\n'
    study_file.write_text(base + "revolutions = 6.0\n")  # more than a 30 s task does anywhere
    results = tmp_path / "results"
    env = dict(slurm.env)
    sub = subprocess.run([os.path.join(ROOT, "run_all.sh"), "slurm", str(study_file), "--time", "1",
                          "--grace-seconds", "30", "--results", str(results), "-j", "1", "--mem", "512M",
                          "--account", "drum", "--partition", "drum"], capture_output=True, text=True,
                         cwd=ROOT, env=env, timeout=600)
    assert sub.returncode == 0 and "Submitted batch job" in sub.stdout, sub.stdout + sub.stderr
    job = sub.stdout.split()[-1]
    deadline = time.time() + 1200
    revolutions = None
    while time.time() < deadline:
        q = subprocess.run(["squeue", "-h", "-j", job], capture_output=True, text=True, env=env).stdout.strip()
        if not q:
            break
        metas = _metas(results, (0, 1))
        if revolutions is None and len(metas) == 2 and all(m["state"] == "paused" and m.get("sessions")
                                                           for m in metas.values()):
            revolutions = round(max(m["revolutions_done"] for m in metas.values()) + 0.3, 3)
            study_file.write_text(base + f"revolutions = {revolutions}\n")
        time.sleep(3)
    else:
        pytest.fail(f"the array {job} did not end: {q}")
    assert revolutions is not None, "the seeds never paused on the time limit"
    p = study.load(str(study_file))[1]
    logs = sorted((results / "slurm-logs").glob("*.log"))
    text = "".join(open(f).read() for f in logs)
    for seed in (0, 1):
        run_dir = results / "arr" / f"seed{seed}"
        meta = json.load(open(run_dir / "meta.json"))
        assert meta["state"] == "finished", text[-3000:]
        assert len(meta["sessions"]) >= 2, "the time limit was not hit: no requeue"
        assert any(s.get("to_rev", 0) < revolutions for s in meta["sessions"][:-1])
        ts = pd.read_csv(run_dir / "timeseries.csv")
        dt_row = np.diff(ts["t"].to_numpy())
        assert (dt_row > 0).all() and np.allclose(dt_row, dt_row[0], rtol=1e-9)  # no duplicate, no gap
        assert len(ts) == int(np.ceil(revolutions * p["timeseries_per_rev"] - 1e-6)) or abs(ts["rev"].iloc[-1] - revolutions) < 0.03
        assert len(os.listdir(run_dir / "snapshots")) == len(ts) // (p["timeseries_per_rev"] // p["snapshots_per_rev"]) + 1
    assert "restart 1" in text  # requeued tasks ran again
    _an_extension_stopped_by_the_time_limit_is_paused_and_requeued(slurm, study_file, results, revolutions)


def _an_extension_stopped_by_the_time_limit_is_paused_and_requeued(slurm, study_file, results, revolutions):
    """The finished seed 0 extended by an array with --revolutions far past the study's (50 more: no
    1-minute task reaches it on any machine): its first task is stopped by the time limit short of
    the target, so it must be recorded paused (not finished) and requeued, and the requeued task
    resumes towards the same target; the array is then cancelled (its end would take hours)."""
    target = revolutions + 50
    before = len(_metas(results, (0,))[0]["sessions"])  # the first array's segments
    sub = subprocess.run([os.path.join(ROOT, "run_all.sh"), "slurm", str(study_file), "--seeds", "0", "--time", "1",
                          "--grace-seconds", "30", "--results", str(results), "-j", "1", "--mem", "512M",
                          "--revolutions", str(target), "--account", "drum", "--partition", "drum"],
                         capture_output=True, text=True, cwd=ROOT, env=slurm.env, timeout=600)
    assert sub.returncode == 0 and "Submitted batch job" in sub.stdout, sub.stdout + sub.stderr
    job = sub.stdout.split()[-1]
    states, extension = set(), []
    deadline = time.time() + 600
    try:
        while time.time() < deadline:
            meta = _metas(results, (0,)).get(0, {})
            extension = meta.get("sessions", [])[before:]
            if extension:  # (before, the seed is the first array's, finished)
                states.add(meta.get("state"))
            if len(extension) >= 2:  # the first task's session ended short of the target, and the requeued one began
                break
            time.sleep(2)
        else:
            pytest.fail(f"the extension was not requeued in 600 s: states seen {states}, sessions {extension}")
    finally:
        subprocess.run(["scancel", job], env=slurm.env)
    first, second = extension[:2]
    assert abs(first["target_rev"] - target) < 0.05, first  # the target asked for (to a row: whole rows)
    assert "ended" in first and revolutions - 0.01 < first["from_rev"] < first["to_rev"] < target, first
    assert abs(second["from_rev"] - first["to_rev"]) < 1e-9, (first, second)
    assert run_meta.FINISHED not in states, states  # never recorded finished short of its target
