"""Fault injection at every write point of a run and of `thin` (layout.FAULT_ENV, a hook for the
tests only): the process is killed (SIGKILL), or the write fails as on a full disk (ENOSPC), at the
N-th write of one kind of file. Each case then resumes, and must end with the rows and snapshots
of the run that was never interrupted, byte for byte, and meta.json right. This is what random
kills only hope to hit: every window between two writes, each in turn.
"""
import json
import os
import shutil
import subprocess

import numpy as np
import pytest

from yade_scripts import layout
from conftest import ROOT, YADE

PY = "/usr/bin/python3"
KILLED = -9  # the return code of a process killed by SIGKILL

# (kind, N): the N-th write of that kind in a fresh smoke run. Its writes, in order: meta.json (1, the
# fresh run), settling.npz (only with a short --checkpoint-minutes), meta.json (2, settled),
# settled.npz, snapshot 0, checkpoint 1, meta.json (3), meta.json (4, the rotation's session),
# the header, then per snapshot interval 4 rows, a snapshot, the rotation of checkpoint.npz to
# checkpoint.prev.npz, a checkpoint and meta.json; the last meta.json (9) says "finished".
# Every kind, and each window of its own: the fresh meta.json, the settled one (before settled.npz),
# the session's, the final one; snapshot 0 (before the first checkpoint) and a later one; a row
# cut in the middle; the checkpoint of t = 0 and a later one; the rotation.
RUN_CASES = [("meta", 1), ("meta", 2), ("meta", 4), ("meta", 9), ("settled", 1), ("snapshot", 1), ("snapshot", 3),
             ("header", 1), ("row", 6), ("checkpoint", 1), ("checkpoint", 3), ("rotation", 1)]
SETTLING_CASES = [("settling", 1)]


def run(results, *extra, fault=None):
    env = dict(os.environ, OMP_NUM_THREADS="1")
    env.pop(layout.FAULT_ENV, None)
    if fault:
        env[layout.FAULT_ENV] = fault
    return subprocess.run(YADE + [os.path.join(ROOT, "yade_scripts/run_study.py"), "smoke", "--results", str(results),
                                  *extra], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)


def assert_same_run(run_dir, reference):
    """Rows, snapshots (every array) and the state of a finished run, as the uninterrupted one's."""
    assert (run_dir / "timeseries.csv").read_bytes() == open(os.path.join(reference, "timeseries.csv"), "rb").read()
    snaps = sorted(os.listdir(run_dir / "snapshots"))
    assert snaps == sorted(os.listdir(os.path.join(reference, "snapshots")))
    for name in snaps:
        a, b = np.load(run_dir / "snapshots" / name), np.load(os.path.join(reference, "snapshots", name))
        assert sorted(a.files) == sorted(b.files), name
        for key in a.files:
            np.testing.assert_array_equal(a[key], b[key], err_msg=f"{name}: {key}")
    meta, ref = json.load(open(run_dir / "meta.json")), json.load(open(os.path.join(reference, "meta.json")))
    assert meta["state"] == "finished" and meta["finished"]
    for key in ("rows_written", "snapshots_written", "revolutions_done", "n_small", "n_large"):
        assert meta[key] == ref[key], key
    assert not [p for p in run_dir.rglob("*.part")]  # no temporary file left behind


@pytest.mark.parametrize("mode", ["kill", "enospc"])
@pytest.mark.parametrize("kind, n", RUN_CASES + SETTLING_CASES)
def test_a_fault_at_any_write_of_a_run_resumes_to_the_uninterrupted_run(smoke_run, tmp_path, kind, n, mode):
    extra = ("--checkpoint-minutes", "0.001") if (kind, n) in SETTLING_CASES else ()  # settling.npz kept often
    faulty = run(tmp_path, *extra, fault=f"{kind}:{n}:{mode}")
    assert faulty.returncode == (KILLED if mode == "kill" else 5), faulty.stdout[-1500:] + faulty.stderr[-1500:]
    assert "Traceback" not in faulty.stderr
    run_dir = tmp_path / "smoke" / "seed0"
    if mode == "enospc" and (kind, n) != ("meta", 1):
        meta = json.load(open(run_dir / "meta.json"))
        assert meta["state"] == "failed" and meta["failure_kind"] == "disk full", meta.get("state")
    resumed = run(tmp_path)
    assert resumed.returncode == 0, resumed.stdout[-2000:] + resumed.stderr[-2000:]
    assert_same_run(run_dir, smoke_run)


def test_a_kill_after_the_last_checkpoint_leaves_a_state_that_a_rerun_makes_right(smoke_run, tmp_path):
    """Killed between the last checkpoint and the final meta.json (which says "finished"): the rerun
    has nothing to run, and says so, and meta.json says "finished" again (it said "rotating")."""
    assert run(tmp_path, fault="meta:9:kill").returncode == KILLED
    run_dir = tmp_path / "smoke" / "seed0"
    assert json.load(open(run_dir / "meta.json"))["state"] == "rotating"
    before = (run_dir / "timeseries.csv").read_bytes()
    again = run(tmp_path)
    assert again.returncode == 0 and "nothing to do" in again.stdout
    assert (run_dir / "timeseries.csv").read_bytes() == before
    assert_same_run(run_dir, smoke_run)


# -- thin ------------------------------------------------------------------------------------------

def thin(run_dir, fault=None):
    env = dict(os.environ)
    env.pop(layout.FAULT_ENV, None)
    if fault:
        env[layout.FAULT_ENV] = fault
    return subprocess.run([PY, "-m", "analysis.thin", str(run_dir)], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=600)


def folder_state(run_dir):
    """What thin leaves: the snapshots kept (every array), meta.json's record, the analysis rows."""
    snaps = {p.name: {k: v for k, v in np.load(p).items()} for p in sorted((run_dir / "snapshots").iterdir())}
    meta = json.load(open(run_dir / "meta.json"))
    rows = (run_dir / "order_parameters.csv").read_text()
    return snaps, meta["thinned_snapshots"], rows


@pytest.fixture(scope="module")
def thinned_reference(smoke_run, tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("thinned") / "smoke" / "seed0"
    shutil.copytree(smoke_run, run_dir)
    assert thin(run_dir).returncode == 0
    return folder_state(run_dir)


def assert_same_folder(a, b):
    (snaps_a, record_a, rows_a), (snaps_b, record_b, rows_b) = a, b
    assert sorted(snaps_a) == sorted(snaps_b) and record_a == record_b and rows_a == rows_b
    for name in snaps_a:
        assert sorted(snaps_a[name]) == sorted(snaps_b[name]), name
        for key in snaps_a[name]:
            np.testing.assert_array_equal(snaps_a[name][key], snaps_b[name][key])


# thin's writes: the analysis (tables, figures, analysis.json), meta.json's record, the deletions,
# the compaction of the kept snapshots, the analysis again
@pytest.mark.parametrize("mode", ["kill", "enospc"])
@pytest.mark.parametrize("kind, n", [("table", 1), ("meta", 1), ("delete", 2), ("snapshot", 1)])
def test_a_fault_in_thin_leaves_a_folder_that_runs_and_that_thin_again_completes(smoke_run, thinned_reference,
                                                                                    tmp_path, kind, n, mode):
    results = tmp_path / "results"
    run_dir = results / "smoke" / "seed0"
    shutil.copytree(smoke_run, run_dir)
    faulty = thin(run_dir, fault=f"{kind}:{n}:{mode}")
    assert faulty.returncode == (KILLED if mode == "kill" else 5), faulty.stdout[-1500:] + faulty.stderr[-1500:]
    assert "Traceback" not in faulty.stderr
    if mode == "enospc":
        assert "make room and run thin again" in faulty.stderr
    # the folder is one a run accepts: nothing to do (the run is finished), no refusal
    again = run(results)
    assert again.returncode == 0 and "nothing to do" in again.stdout, again.stdout[-1500:] + again.stderr[-1500:]
    assert thin(run_dir).returncode == 0
    assert_same_folder(folder_state(run_dir), thinned_reference)
    assert not [p for p in run_dir.rglob("*.part")]


def test_a_cut_back_that_fails_at_its_close_keeps_every_row(tmp_path, monkeypatch):
    """The resume's cut-back of timeseries.csv (Timeseries.truncate) on a full disk: the buffered
    text never reaches the disk and the error comes when the file is closed. It is raised, and the
    rows stay as they were: a short file is never renamed over them (a file left to the garbage
    collector drops that error). An empty file (a header that never reached the disk) is started
    afresh, not a traceback."""
    import builtins
    import errno

    from yade_scripts import recorders

    class FullDisk:
        def __init__(self, f):
            self.f = f

        def write(self, text):
            return len(text)

        def writelines(self, lines):
            pass

        def close(self):
            self.f.close()
            raise OSError(errno.ENOSPC, "No space left on device")

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.close()

    def full_open(path, mode="r", *args, **kw):
        f = builtins.open(path, mode, *args, **kw)
        return FullDisk(f) if "w" in mode else f

    path = tmp_path / "timeseries.csv"
    ts = recorders.Timeseries(str(path))
    row = {c: 1.0 for c in recorders.COLUMNS}
    for _ in range(5):
        ts.append(row)
    before = path.read_bytes()
    for module in (layout, recorders):
        monkeypatch.setattr(module, "open", full_open, raising=False)
    with pytest.raises(OSError):
        ts.truncate(2)
    assert path.read_bytes() == before
    monkeypatch.undo()
    ts.truncate(2)
    assert len(path.read_text().splitlines()) == 3
    path.write_text("")
    recorders.Timeseries(str(path))
    assert path.read_text() == ",".join(recorders.COLUMNS) + "\n"


def test_files_written_together_are_all_renamed_or_none(tmp_path, monkeypatch):
    """layout.atomic_write_all: a full disk at the second of two files leaves both as they were, no
    temporary file behind, and the error names the file it was writing; a kill (any exception) the
    same; without a fault both hold the new text."""
    import errno

    a, b = tmp_path / "claims.json", tmp_path / "REPRODUCTION.md"
    a.write_text("old a")
    b.write_text("old b")

    def full_at_b(kind, path):
        if path == str(b):
            raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(layout, "fault_point", full_at_b)
    with pytest.raises(OSError) as e:
        layout.write_texts({str(a): "new a", str(b): "new b"})
    assert e.value.filename == str(b)
    assert (a.read_text(), b.read_text()) == ("old a", "old b")
    monkeypatch.setattr(layout, "fault_point", lambda kind, path: (_ for _ in ()).throw(KeyboardInterrupt)
                        if path == str(b) else None)
    with pytest.raises(KeyboardInterrupt):
        layout.write_texts({str(a): "new a", str(b): "new b"})
    assert (a.read_text(), b.read_text()) == ("old a", "old b")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["REPRODUCTION.md", "claims.json"]
    monkeypatch.undo()
    layout.write_texts({str(a): "new a", str(b): "new b"})
    assert (a.read_text(), b.read_text()) == ("new a", "new b")
