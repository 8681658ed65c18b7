"""A short run of the smoke study: the data contract, the energy balance, resume after a kill."""
import json
import os
import re
import shlex
import shutil
import signal
import subprocess
import time

import numpy as np
import pandas as pd
import pytest

from yade_scripts import layout, packing, run_meta
from yade_scripts import study
from conftest import ROOT, YADE, run_yade

CONTRACT_COLUMNS = ["t", "rev", "diss_ss", "diss_sl", "diss_ll", "diss_sw", "diss_lw", "power_cyl_small",
                    "power_cyl_large", "power_end_small", "power_end_large", "e_kin", "e_pot", "e_elastic"]


def _wait_for_state(run_dir, states, proc, timeout=300):
    deadline = time.time() + timeout
    while time.time() < deadline and proc.poll() is None:
        try:
            if json.load(open(run_dir / "meta.json"))["state"] in states:
                return
        except (FileNotFoundError, json.JSONDecodeError, KeyError):
            pass
        time.sleep(0.05)
    pytest.fail(f"the run never reached {states}")


def _sigterm_after(proc, run_dir, state, seconds):
    """Wait for `state`, then `seconds`, send SIGTERM: the run must exit 0 within 10 s."""
    try:
        _wait_for_state(run_dir, (state,), proc)
        time.sleep(seconds)
        t0 = time.time()
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=60) == 0
        assert time.time() - t0 < 10
    finally:  # never leave a simulation running behind a failed test
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def _start(study_arg, results, *extra):
    return subprocess.Popen(YADE + [os.path.join(ROOT, "yade_scripts/run_study.py"), study_arg, "--results",
                                    str(results), *extra], cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)


def test_meta_follows_the_contract(smoke_run):
    meta = json.load(open(os.path.join(smoke_run, "meta.json")))
    _, p, _ = study.load("smoke")
    for key in ("study", "params", "seed", "yade_version", "git_commit", "n_small", "n_large", "started",
                "finished", "revolutions_done", "energy_closure"):
        assert key in meta, key
    assert meta["params"] == p
    assert (meta["n_small"], meta["n_large"]) == packing.particle_counts(p)
    assert meta["finished"] is not None and meta["state"] == "finished"
    assert meta["revolutions_done"] == pytest.approx(p["revolutions"], abs=1 / p["timeseries_per_rev"])
    assert set(meta) <= set(run_meta.META_KEYS)  # every key documented (docs/meta_json.md)
    assert all(set(s) <= set(run_meta.SESSION_KEYS) for s in meta["sessions"]) and meta["sessions"]


def test_energy_balance_closes(smoke_run):
    """Work delivered by the walls = dissipation + change of kinetic, potential and elastic energy."""
    closure = json.load(open(os.path.join(smoke_run, "meta.json")))["energy_closure"]
    assert closure["work_walls_J"] > 0 and closure["dissipation_J"] > 0
    assert abs(closure["relative_error"]) < 0.01


def test_timeseries_rows_and_powers(smoke_run):
    ts = pd.read_csv(os.path.join(smoke_run, "timeseries.csv"))
    for c in CONTRACT_COLUMNS:
        assert c in ts.columns, c
    _, p, _ = study.load("smoke")
    dt_row = np.diff(np.concatenate([[0.0], ts["t"].to_numpy()]))
    np.testing.assert_allclose(dt_row, dt_row[0], rtol=1e-9)
    assert dt_row[0] == pytest.approx(2 * np.pi / p["omega"] / p["timeseries_per_rev"], rel=1e-3)
    np.testing.assert_allclose(ts["rev"], ts["t"] * p["omega"] / (2 * np.pi), rtol=1e-12)
    diss = ts[[f"diss_{c}" for c in ("ss", "sl", "ll", "sw", "lw")]]
    assert (diss.to_numpy() >= 0).all()
    np.testing.assert_allclose(diss.sum(axis=1), ts["diss_total"], rtol=1e-6, atol=1e-12)
    # energy balance from the end of the first row to the end of the last:
    # sum over rows 2..n of (power - dissipation) dt = change of mechanical energy
    e_mech = ts["e_kin"] + ts["e_pot"] + ts["e_elastic"]
    net = float(((ts["power_total"] - ts["diss_total"]) * dt_row)[1:].sum())
    work = float((ts["power_total"] * dt_row)[1:].sum())
    assert net == pytest.approx(e_mech.iloc[-1] - e_mech.iloc[0], abs=0.02 * work)


def test_snapshots_follow_the_contract(smoke_run):
    snaps = sorted(os.listdir(os.path.join(smoke_run, "snapshots")))
    _, p, _ = study.load("smoke")
    assert snaps[0] == "snap_000000.npz"
    assert len(snaps) == round(p["revolutions"] * p["snapshots_per_rev"]) + 1
    s = np.load(os.path.join(smoke_run, "snapshots", snaps[-1]))
    assert set(s.files) == set(layout.SNAPSHOT_ARRAYS)  # the contract's arrays, no more, no fewer
    assert set(layout.CHECKPOINT_KEYS) <= set(np.load(os.path.join(smoke_run, layout.CHECKPOINT)).files)
    assert set(layout.CHECKPOINT_KEYS) <= set(np.load(os.path.join(smoke_run, layout.SETTLED)).files)
    n_small, n_large = packing.particle_counts(p)
    assert s["pos"].shape == (n_small + n_large, 3) and s["vel"].shape == s["pos"].shape
    assert set(np.unique(s["species"])) == {0, 1} and (s["species"] == 1).sum() == n_large
    np.testing.assert_allclose(np.sort(np.unique(s["radius"])), [p["radius_small"], p["radius_large"]], rtol=1e-6)
    assert float(s["rev"]) == pytest.approx(p["revolutions"], abs=1e-3)
    # the bed stays inside the drum
    assert (np.hypot(s["pos"][:, 0], s["pos"][:, 2]) < p["D"] / 2).all()
    assert (np.abs(s["pos"][:, 1]) < p["L"] / 2).all()


def test_same_seed_same_settled_state(smoke_run, tmp_path):
    """Settling is deterministic on one thread: a second run of the same seed starts from the same bed."""
    a = np.load(os.path.join(smoke_run, "settled.npz"))
    run_yade("yade_scripts/run_study.py", "smoke", "--results", tmp_path, "--revolutions", 0.01)
    b = np.load(os.path.join(tmp_path, "smoke", "seed0", "settled.npz"))
    np.testing.assert_array_equal(a["pos"], b["pos"])
    np.testing.assert_array_equal(a["vel"], b["vel"])


def _kill_after_rows(tmp_path, rows, extra_rows):
    """Start the smoke run; SIGKILL it once `rows` rows are checkpointed and `extra_rows` more
    rows have been written past that checkpoint (polled every few milliseconds: a row of the
    smoke drum takes ~40 ms here)."""
    run_dir = tmp_path / "smoke" / "seed0"
    proc = subprocess.Popen(YADE + [os.path.join(ROOT, "yade_scripts/run_study.py"), "smoke", "--results",
                                    str(tmp_path)], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.time() + 600
    try:
        checkpointed = None
        while time.time() < deadline and proc.poll() is None:
            try:
                if checkpointed is None:
                    meta = json.load(open(run_dir / "meta.json"))
                    if meta.get("rows_written", 0) >= rows and meta["state"] == "rotating":
                        checkpointed = meta["rows_written"]
                if checkpointed is not None and _rows_written(run_dir) >= checkpointed + extra_rows:
                    break
            except (FileNotFoundError, json.JSONDecodeError):
                pass
            time.sleep(0.003)
        else:
            pytest.fail(f"the run ended or timed out before {rows} rows were checkpointed and {extra_rows} more "
                        "written")
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    return run_dir


@pytest.mark.parametrize("rows, extra_rows", [(5, 2), (10, 0)])
def test_resume_after_kill_repeats_the_uninterrupted_run_bit_for_bit(smoke_run, tmp_path, rows, extra_rows):
    """Killed at some row (SIGKILL), resumed from its checkpoint: the timeseries and every snapshot
    are identical, byte for byte, to those of the run that was never interrupted (one thread,
    fused engine: sorted neighbour lists, the drum's angle from an integer step count)."""
    run_dir = _kill_after_rows(tmp_path, rows, extra_rows)
    killed = json.load(open(run_dir / "meta.json"))
    assert killed["finished"] is None
    run_yade("yade_scripts/run_study.py", "smoke", "--results", tmp_path)
    assert (run_dir / "timeseries.csv").read_bytes() == open(os.path.join(smoke_run, "timeseries.csv"), "rb").read()
    snaps = sorted(os.listdir(run_dir / "snapshots"))
    assert snaps == sorted(os.listdir(os.path.join(smoke_run, "snapshots")))
    for name in snaps:
        a, b = np.load(run_dir / "snapshots" / name), np.load(os.path.join(smoke_run, "snapshots", name))
        for key in ("pos", "vel", "t"):
            np.testing.assert_array_equal(a[key], b[key])
    assert json.load(open(run_dir / "meta.json"))["state"] == "finished"
    # a finished run is left alone
    before = (run_dir / "timeseries.csv").read_bytes()
    out = run_yade("yade_scripts/run_study.py", "smoke", "--results", tmp_path)
    assert "nothing to do" in out.stdout
    assert (run_dir / "timeseries.csv").read_bytes() == before


def test_sigterm_pauses_at_the_next_row(tmp_path):
    run_dir = tmp_path / "smoke" / "seed0"
    proc = _start("smoke", tmp_path)
    _wait_for_state(run_dir, ("rotating",), proc)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=120) == 0
    meta = json.load(open(run_dir / "meta.json"))
    assert meta["state"] == "paused" and meta["finished"] is None
    ts = pd.read_csv(run_dir / "timeseries.csv")
    assert len(ts) == meta["rows_written"] < 20  # stopped early, checkpoint at the last row written


def test_changed_parameters_refuse_to_touch_a_run(smoke_run, tmp_path):
    import shutil
    results = tmp_path / "results"
    shutil.copytree(os.path.dirname(os.path.dirname(smoke_run)), results)
    changed = tmp_path / "smoke.toml"  # same name, other physics
    changed.write_text(f'extends = "{ROOT}/studies/smoke.toml"\nmu = 0.4\n')
    before = (results / "smoke" / "seed0" / "timeseries.csv").read_bytes()
    proc = run_yade("yade_scripts/run_study.py", changed, "--results", results, check=False)
    assert proc.returncode == 2 and "mu: 0.5 -> 0.4" in proc.stderr
    assert (results / "smoke" / "seed0" / "timeseries.csv").read_bytes() == before


@pytest.mark.parametrize("name", ["smoke_periodic", "smoke_mono"])
def test_control_variants_run_and_close_their_energy_balance(name, tmp_path):
    run_yade("yade_scripts/run_study.py", name, "--results", tmp_path)
    run_dir = tmp_path / name / "seed0"
    meta = json.load(open(run_dir / "meta.json"))
    assert abs(meta["energy_closure"]["relative_error"]) < 0.01
    ts = pd.read_csv(run_dir / "timeseries.csv")
    snap = np.load(sorted((run_dir / "snapshots").iterdir())[-1])
    _, p, _ = study.load(name)
    if name == "smoke_periodic":  # no end walls; positions reported inside the periodic span
        assert (ts[["power_end_small", "power_end_large"]].to_numpy() == 0).all()
        assert (ts["power_cyl_small"] > 0).all()
        assert (np.abs(snap["pos"][:, 1]) <= p["L"] / 2).all()
    else:  # one species: nothing is booked for the large one
        assert meta["n_large"] == 0 and (snap["species"] == 0).all()
        assert (ts[["diss_sl", "diss_ll", "diss_lw", "power_cyl_large", "power_end_large"]].to_numpy() == 0).all()
        assert (ts["diss_ss"] > 0).all()


def test_analysis_of_a_real_run(smoke_run, tmp_path):
    """The analysis reads what the simulation writes: one row of order parameters per snapshot, the
    balance from the timeseries agrees with the run's own closure, and the figures are written."""
    import shutil
    from analysis import report
    run_dir = str(tmp_path / "seed0")
    shutil.copytree(smoke_run, run_dir)
    summary = report.analyse_run(run_dir)
    op = pd.read_csv(os.path.join(run_dir, "order_parameters.csv"))
    assert len(op) == len(os.listdir(os.path.join(run_dir, "snapshots")))
    assert ((op[["phi_o", "phi_r", "phi_a"]] > 0.5) & (op[["phi_o", "phi_r", "phi_a"]] <= 1)).all().all()
    assert abs(summary["energy_balance_timeseries"]["relative_error"]) < 0.01
    for name in summary["figures"]:
        assert os.path.getsize(os.path.join(run_dir, "figures", name)) > 1000


def test_extending_a_finished_run_on_two_threads(smoke_run, tmp_path):
    """--revolutions beyond a finished run continues it; on two OpenMP threads the law's energy
    bookkeeping (per-thread accumulators, ids refreshed in a named critical section) still closes."""
    import shutil
    results = tmp_path / "results"
    shutil.copytree(os.path.dirname(os.path.dirname(smoke_run)), results)
    run_dir = results / "smoke" / "seed0"
    before = pd.read_csv(run_dir / "timeseries.csv")
    run_yade("yade_scripts/run_study.py", "smoke", "--results", results, "--revolutions", 0.12, threads=2)
    after = pd.read_csv(run_dir / "timeseries.csv")
    _, p, _ = study.load("smoke")
    assert len(after) == round(0.12 * p["timeseries_per_rev"])
    pd.testing.assert_frame_equal(after.iloc[: len(before)], before)
    meta = json.load(open(run_dir / "meta.json"))
    assert meta["state"] == "finished" and abs(meta["energy_closure"]["relative_error"]) < 0.01
    assert len(meta["sessions"]) == 2


def _listening_sockets_of(pid):
    """Listening TCP/UDP sockets (local address:port) held by a process, from /proc."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    found = []
    for table in ("tcp", "tcp6", "udp", "udp6"):
        try:
            lines = open(f"/proc/{pid}/net/{table}").read().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            f = line.split()
            listening = f[3] == "0A" if table.startswith("tcp") else f[3] == "07"
            if listening and f[9] in inodes:
                found.append(f"{table} {f[1]}")
    return found


def test_a_running_simulation_listens_on_no_socket(tmp_path):
    """/usr/bin/yade would open a TCP Python prompt and an XMLRPC server on every interface;
    the package imports YADE as a library, so a run's process holds no listening socket."""
    run_dir = tmp_path / "smoke" / "seed0"
    proc = _start("smoke", tmp_path, "--revolutions", "1")
    try:
        _wait_for_state(run_dir, ("settling", "rotating"), proc)
        assert proc.poll() is None, "the run ended before it could be inspected"
        time.sleep(1.0)  # YADE's launcher starts its servers before the script runs; well past that now
        assert os.path.basename(os.readlink(f"/proc/{proc.pid}/exe")).startswith("python3")
        assert _listening_sockets_of(proc.pid) == []
    finally:
        proc.kill()
        proc.wait()


def test_a_second_writer_is_refused_at_once_naming_the_first(tmp_path):
    """Two runs of one study and seed: the second exits 3 within seconds, names the holder's
    pid, and the first run's rows are untouched by it."""
    run_dir = tmp_path / "smoke" / "seed0"
    first = _start("smoke", tmp_path, "--revolutions", "1")
    try:
        _wait_for_state(run_dir, ("rotating",), first)
        t0 = time.time()
        second = run_yade("yade_scripts/run_study.py", "smoke", "--results", tmp_path, check=False, timeout=60)
        assert second.returncode == 3
        assert time.time() - t0 < 30
        assert f"pid {first.pid}" in second.stderr and "being written by another run" in second.stderr
        assert first.poll() is None  # the first run goes on
    finally:
        first.kill()
        first.wait()
    # once the first process is gone (even by SIGKILL) the folder can be resumed
    out = run_yade("yade_scripts/run_study.py", "smoke", "--results", tmp_path, "--revolutions", "0.05")
    assert out.returncode == 0


def test_snapshots_carry_the_wall_contact_statistics(smoke_run):
    """Contacts per class and the spheres touching the cylinder and the end walls per species:
    the numbers the paper's explanation of figs. 5-6 needs (large particles leaving the cylinder)."""
    snaps = sorted(os.listdir(os.path.join(smoke_run, "snapshots")))
    s = np.load(os.path.join(smoke_run, "snapshots", snaps[-1]))
    _, n_large = packing.particle_counts(study.load("smoke")[1])
    contacts, on_cyl, on_end = s["contacts"], s["spheres_on_cylinder"], s["spheres_on_end_walls"]
    assert contacts.shape == (7,) and on_cyl.shape == (2,) and on_end.shape == (2,)
    assert contacts[0] > 0 and on_cyl.sum() > 0 and on_end.sum() > 0  # a settled bed touches all walls
    assert on_cyl[1] <= n_large and on_cyl[0] <= len(s["species"]) - n_large
    # a sphere touching the cylinder has at least one cylinder contact, at most a few (strips at a kink)
    assert on_cyl[0] <= contacts[3] <= 3 * on_cyl[0] and on_cyl[1] <= contacts[4] <= 3 * on_cyl[1]
    assert s["ang_vel"].shape == s["pos"].shape and np.abs(s["ang_vel"]).max() > 0


def test_all_seeds_in_parallel_a_failing_seed_does_not_stop_the_others(tmp_path):
    """./run_all.sh run STUDY --all-seeds -j 2: seed 0's folder was made by other physics (refused,
    exit 2), seed 1 runs to the end; the summary names both and the exit code says one failed."""
    study_file = tmp_path / "two.toml"
    study_file.write_text(f'extends = "{ROOT}/studies/smoke.toml"\nseeds = [0, 1]\nrevolutions = 0.02\n')
    results = tmp_path / "results"
    (results / "two" / "seed0").mkdir(parents=True)
    meta = {"params": dict(study.load(str(study_file))[1], kn=1.0), "state": "paused"}
    (results / "two" / "seed0" / "meta.json").write_text(json.dumps(meta))
    proc = subprocess.run([os.path.join(ROOT, "run_all.sh"), "run", str(study_file), "--results", str(results),
                           "--all-seeds", "-j", "2"], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert proc.returncode != 0
    assert "seed 0: exit 2" in proc.stdout and "seed 1: exit 0, finished" in proc.stdout
    assert json.load(open(results / "two" / "seed1" / "meta.json"))["state"] == "finished"
    assert json.load(open(results / "two" / "seed0" / "meta.json")) == meta  # untouched


def test_sigterm_while_settling_pauses_within_seconds_and_resumes_to_the_same_bed(tmp_path):
    """SIGTERM during settling: exit 0 within a few seconds, state 'paused while settling' with the
    bed kept (settling.npz); the resumed run settles to exactly the bed of an uninterrupted run."""
    ref = tmp_path / "ref"
    t0 = time.time()
    run_yade("yade_scripts/run_study.py", "demo", "--results", ref, "--revolutions", 0.01)
    whole = time.time() - t0  # start-up, settling (most of it) and 0.01 rev: a faster machine signals sooner
    results = tmp_path / "cut"
    run_dir = results / "demo" / "seed0"
    _sigterm_after(_start("demo", results, "--revolutions", "0.01"), run_dir, "settling", min(1.0, whole / 6))
    meta = json.load(open(run_dir / "meta.json"))
    assert meta["state"] == "paused while settling" and (run_dir / "settling.npz").exists()
    run_yade("yade_scripts/run_study.py", "demo", "--results", results, "--revolutions", 0.01)
    a, b = np.load(run_dir / "settled.npz"), np.load(ref / "demo" / "seed0" / "settled.npz")
    np.testing.assert_array_equal(a["pos"], b["pos"])
    np.testing.assert_array_equal(a["vel"], b["vel"])
    assert not (run_dir / "settling.npz").exists()
    assert (run_dir / "timeseries.csv").read_bytes() == (ref / "demo" / "seed0" / "timeseries.csv").read_bytes()


def _slow_rows(tmp_path, revolutions, rows_per_rev=4):
    """A smoke study with few rows per revolution (seconds of wall time per row) and its
    uninterrupted reference run: (study file, reference timeseries, results folder of the run to
    interrupt, its run folder, steps per row)."""
    study_file = tmp_path / "slow_rows.toml"
    study_file.write_text(f'extends = "{ROOT}/studies/smoke.toml"\ntimeseries_per_rev = {rows_per_rev}\n'
                          f'snapshots_per_rev = {rows_per_rev}\nrevolutions = {revolutions}\n')
    ref = tmp_path / "ref"
    run_yade("yade_scripts/run_study.py", study_file, "--results", ref)
    results = tmp_path / "cut"
    iter_per_row = int(round(2 * np.pi / study.load(str(study_file))[1]["omega"] / rows_per_rev / 5e-6))
    return study_file, ref / "slow_rows" / "seed0" / "timeseries.csv", results, results / "slow_rows" / "seed0", \
        iter_per_row


def _rows_written(run_dir):
    try:
        return max(0, len(open(run_dir / "timeseries.csv").read().splitlines()) - 1)
    except FileNotFoundError:
        return 0


def test_sigterm_inside_a_long_row_checkpoints_there_and_resumes_bit_for_bit(tmp_path):
    """Rows of a whole revolution (seconds of wall time each, several stop-check chunks): SIGTERM
    in the middle of the second row, timed from the measured duration of the first (so on any
    machine's speed), stops within seconds with a checkpoint inside the row; the resumed run
    writes the same rows."""
    study_file, ref_rows, results, run_dir, iter_per_row = _slow_rows(tmp_path, 2.0, rows_per_rev=1)
    proc = _start(str(study_file), results)
    _wait_for_state(run_dir, ("rotating",), proc)
    t0 = time.time()
    while _rows_written(run_dir) < 1 and proc.poll() is None and time.time() - t0 < 300:
        time.sleep(0.02)
    _sigterm_after(proc, run_dir, "rotating", (time.time() - t0) / 2)
    ck = np.load(run_dir / "checkpoint.npz")
    assert int(ck["steps"]) % iter_per_row != 0  # the checkpoint is inside a row
    assert json.load(open(run_dir / "meta.json"))["state"] == "paused"
    run_yade("yade_scripts/run_study.py", study_file, "--results", results)
    assert (run_dir / "timeseries.csv").read_bytes() == ref_rows.read_bytes()


def test_a_folder_whose_checkpoint_is_missing_is_refused_untouched(smoke_run, tmp_path):
    """Rows and snapshots without any checkpoint: refused (exit 2) with what is wrong and how to
    recover, nothing appended or deleted."""
    import shutil

    results = tmp_path / "results"
    run_dir = results / "smoke" / "seed0"
    shutil.copytree(smoke_run, run_dir)
    os.remove(run_dir / "checkpoint.npz")
    os.remove(run_dir / "checkpoint.prev.npz")  # (with the previous one there, the run resumes from it)
    (run_dir / "run.lock").write_text('{"by": "run", "host": "h", "pid": 1, "since": "then"}')  # the last run's
    before = {p: p.read_bytes() for p in run_dir.rglob("*") if p.is_file()}
    proc = run_yade("yade_scripts/run_study.py", "smoke", "--results", results, "--revolutions", 0.2, check=False)
    assert proc.returncode == 2
    assert "checkpoint.npz is missing" in proc.stderr
    after = {p: p.read_bytes() for p in run_dir.rglob("*") if p.is_file()}
    assert after == before  # the lock file too: the refused run took it and gave it back as it was


def test_a_damaged_checkpoint_falls_back_to_the_previous_one_and_repeats_the_run(smoke_run, tmp_path):
    """checkpoint.npz garbled (as by a crash of the node): the run resumes from
    checkpoint.prev.npz, cuts rows and snapshots back to it and ends with exactly the rows of the
    uninterrupted run. With both damaged it is refused (exit 2) and nothing is changed."""
    run_dir = tmp_path / "smoke" / "seed0"
    run_yade("yade_scripts/run_study.py", "smoke", "--results", tmp_path, "--revolutions", 0.05)
    assert (run_dir / "checkpoint.prev.npz").exists()
    (run_dir / "checkpoint.npz").write_bytes(b"PK\x03\x04 garbled")
    out = run_yade("yade_scripts/run_study.py", "smoke", "--results", tmp_path)
    assert "resuming from checkpoint.prev.npz" in out.stdout
    assert (run_dir / "timeseries.csv").read_bytes() == open(os.path.join(smoke_run, "timeseries.csv"), "rb").read()
    # both damaged: refused, untouched
    (run_dir / "checkpoint.npz").write_bytes(b"")
    (run_dir / "checkpoint.prev.npz").write_bytes(b"junk")
    before = (run_dir / "timeseries.csv").read_bytes()
    proc = run_yade("yade_scripts/run_study.py", "smoke", "--results", tmp_path, "--revolutions", 0.2, check=False)
    assert proc.returncode == 2 and "no checkpoint to resume from" in proc.stderr and "unreadable" in proc.stderr
    assert (run_dir / "timeseries.csv").read_bytes() == before


@pytest.mark.parametrize("content", ["", "{not json", "[]"])
def test_a_damaged_meta_json_is_refused_with_a_clear_message(tmp_path, content):
    run_dir = tmp_path / "smoke" / "seed0"
    run_dir.mkdir(parents=True)
    (run_dir / "meta.json").write_text(content)
    proc = run_yade("yade_scripts/run_study.py", "smoke", "--results", tmp_path, check=False)
    assert proc.returncode == 2 and "meta.json is damaged" in proc.stderr and "Traceback" not in proc.stderr
    assert (run_dir / "meta.json").read_text() == content


def test_a_second_sigterm_while_the_paused_run_exits_changes_nothing(tmp_path):
    """A batch system or a user repeating the signal: once the run has paused (its checkpoint and
    meta.json written), a second SIGTERM during the process's teardown leaves the exit code 0."""
    results = tmp_path / "results"
    run_dir = results / "smoke" / "seed0"
    proc = _start("smoke", results, "--revolutions", "5")
    try:
        _wait_for_state(run_dir, ("rotating",), proc)
        proc.send_signal(signal.SIGTERM)
        _wait_for_state(run_dir, ("paused",), proc, timeout=60)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=60) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_a_resume_on_another_thread_count_says_what_it_means(tmp_path):
    """The rows of a run resumed on another thread count differ in their last digits from those of
    one that went on as it was (the sums' order follows the thread count): the resume says so, and
    the session records it."""
    study_file = tmp_path / "s.toml"
    base = f'extends = "{ROOT}/studies/smoke.toml"\n'
    study_file.write_text(base + "revolutions = 0.02\n")
    results = tmp_path / "results"
    run_yade("yade_scripts/run_study.py", study_file, "--results", results)
    study_file.write_text(base + "revolutions = 0.04\n")
    out = run_yade("yade_scripts/run_study.py", study_file, "--results", results, threads=2)
    assert "NOTE: threads changed since the last session" in out.stdout and "threads 1 -> 2" in out.stdout
    assert "differ in their last digits" in out.stdout
    meta = json.load(open(results / "s" / "seed0" / "meta.json"))
    assert [s["threads"] for s in meta["sessions"]] == [1, 2] and meta["sessions"][-1]["changed"] == ["threads"]


def test_editing_what_is_not_physics_does_not_block_resuming(tmp_path):
    """description, seeds, revolutions, cell_target and contact_engine may change between the
    segments of a run; a physics key (kn) may not. The resumed sessions record the code."""
    study_file = tmp_path / "s.toml"
    base = f'extends = "{ROOT}/studies/smoke.toml"\n'
    study_file.write_text(base + "revolutions = 0.02\n")
    results = tmp_path / "results"
    run_yade("yade_scripts/run_study.py", study_file, "--results", results)
    study_file.write_text(base + 'description = "edited"\nseeds = [0, 4]\nrevolutions = 0.04\ncell_target = 30\n'
                          'contact_engine = "interaction_loop"\n')
    run_yade("yade_scripts/run_study.py", study_file, "--results", results)
    meta = json.load(open(results / "s" / "seed0" / "meta.json"))
    assert meta["state"] == "finished" and meta["revolutions_done"] == pytest.approx(0.04, abs=0.006)
    assert [s["contact_engine"] for s in meta["sessions"]] == ["fused", "interaction_loop"]
    assert meta["sessions"][-1]["changed"] == ["contact_engine"]
    assert all(len(s["law_sha256"]) == 64 and s["git_commit"] for s in meta["sessions"])
    study_file.write_text(base + "revolutions = 0.06\nkn = 130.0\n")
    proc = run_yade("yade_scripts/run_study.py", study_file, "--results", results, check=False)
    assert proc.returncode == 2 and "kn: 125.0 -> 130.0" in proc.stderr


def test_sigterm_to_run_all_reaches_the_simulation(tmp_path):
    """./run_all.sh run execs the simulation: SIGTERM to the command pauses the run, and no
    process of it is left behind."""
    run_dir = tmp_path / "smoke" / "seed0"
    proc = subprocess.Popen([os.path.join(ROOT, "run_all.sh"), "run", "smoke", "--results", str(tmp_path),
                             "--revolutions", "1"], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _sigterm_after(proc, run_dir, "rotating", 0.5)
    assert json.load(open(run_dir / "meta.json"))["state"] == "paused"
    left = subprocess.run(["pgrep", "-f", f"run_study.py smoke --results {tmp_path}"], capture_output=True, text=True)
    assert left.stdout.strip() == ""


def test_wall_clock_checkpoints_inside_a_row_survive_a_kill(tmp_path):
    """--checkpoint-minutes: checkpoints also inside a long row; SIGKILL before the row ends, and
    the resumed run continues from the last of them, to the same rows."""
    study_file, ref_rows, results, run_dir, iter_per_row = _slow_rows(tmp_path, 0.5)
    proc = _start(str(study_file), results, "--checkpoint-minutes", "0.004")  # every ~0.25 s
    try:
        _wait_for_state(run_dir, ("rotating",), proc)
        deadline = time.time() + 120
        while time.time() < deadline:
            try:
                steps = int(np.load(run_dir / "checkpoint.npz")["steps"])
            except (OSError, ValueError, KeyError, EOFError):
                steps = 0
            if steps % iter_per_row:
                break
            time.sleep(0.05)
        else:
            pytest.fail("no checkpoint inside a row")
    finally:
        proc.kill()
        proc.wait()
    run_yade("yade_scripts/run_study.py", study_file, "--results", results)
    assert (run_dir / "timeseries.csv").read_bytes() == ref_rows.read_bytes()


def test_a_run_whose_state_blows_up_stops_as_failed(tmp_path):
    """An absurd but finite gravity (1e300 m/s^2) sends the energies to infinity within a row: the
    run stops as 'failed' (exit 4), meta.json says when, no row with inf/NaN is written."""
    study_file = tmp_path / "blowup.toml"
    study_file.write_text(f'extends = "{ROOT}/studies/smoke.toml"\ngravity = 1e300\nrevolutions = 0.02\n')
    proc = run_yade("yade_scripts/run_study.py", study_file, "--results", tmp_path, check=False)
    assert proc.returncode == 4 and "FAILED" in proc.stderr
    run_dir = tmp_path / "blowup" / "seed0"
    meta = json.load(open(run_dir / "meta.json"))
    assert meta["state"] == "failed" and "not finite" in meta["failure"] and "t = " in meta["failure"]
    # in the first row: not a "last good checkpoint" to go on from, but the study's numbers to look at
    assert "a resume would fail the same way" in meta["failure"] and "last good checkpoint" not in meta["failure"]
    ts = pd.read_csv(run_dir / "timeseries.csv")
    assert len(ts) == 0 or np.isfinite(ts.to_numpy(dtype=float)).all()


def test_wall_dissipation_split_adds_up_to_the_wall_classes(smoke_run):
    """diss_sw = diss_sw_cyl + diss_sw_end (and lw): the end-wall part booked by the engine, both
    parts non-negative, the end walls' part a minority but not zero in a drum with end walls."""
    ts = pd.read_csv(os.path.join(smoke_run, "timeseries.csv"))
    for c in ("sw", "lw"):
        np.testing.assert_allclose(ts[f"diss_{c}_cyl"] + ts[f"diss_{c}_end"], ts[f"diss_{c}"], rtol=1e-6, atol=1e-15)
        assert (ts[f"diss_{c}_end"] >= 0).all() and (ts[f"diss_{c}_cyl"] >= -1e-12 * ts[f"diss_{c}"].abs().max()).all()
        assert 0 < ts[f"diss_{c}_end"].mean() < ts[f"diss_{c}_cyl"].mean()


def test_an_older_timeseries_gains_the_new_columns_empty(tmp_path):
    from yade_scripts import recorders as rec

    path = tmp_path / "timeseries.csv"
    old = [c for c in layout.COLUMNS if c not in layout.WALL_SPLIT]
    path.write_text(",".join(old) + "\n" + ",".join("1" for _ in old) + "\n")
    rec.Timeseries(str(path))
    ts = pd.read_csv(path)
    assert list(ts.columns) == layout.COLUMNS and len(ts) == 1
    assert ts[old].iloc[0].tolist() == [1] * len(old) and ts[layout.WALL_SPLIT].isna().all(axis=None)
    bad = tmp_path / "bad.csv"
    bad.write_text("t,rev,something_else\n")
    with pytest.raises(RuntimeError, match="something_else"):
        rec.Timeseries(str(bad))


def test_a_run_from_before_the_wall_split_resumes_with_it(smoke_run, tmp_path):
    """A run folder written before the end walls' part was booked (no such columns, no such energies
    in its checkpoints) resumes: every older column stays byte-identical to the uninterrupted run,
    the split is empty up to the row in progress at the resume and measured after it."""
    from yade_scripts import recorders as rec

    run_dir = _kill_after_rows(tmp_path, 5, 0)
    lines = (run_dir / "timeseries.csv").read_text().splitlines()
    keep = [i for i, c in enumerate(lines[0].split(",")) if c not in layout.WALL_SPLIT]
    (run_dir / "timeseries.csv").write_text("".join(",".join(ln.split(",")[i] for i in keep) + "\n" for ln in lines))
    for name in ("checkpoint.npz", "checkpoint.prev.npz"):
        if not (run_dir / name).exists():
            continue
        ck = dict(np.load(run_dir / name))
        mask = np.array([str(k) not in layout.END_WALL_PARTS for k in ck["energy_names"]])
        for k in ("energy_names", "energy_values", "row_start_energy_values"):
            ck[k] = ck[k][mask]
        np.savez(run_dir / name, **ck)
    resumed_at = int(np.load(run_dir / "checkpoint.npz")["rows"])
    run_yade("yade_scripts/run_study.py", "smoke", "--results", tmp_path)
    new, ref = pd.read_csv(run_dir / "timeseries.csv", dtype=str), pd.read_csv(os.path.join(smoke_run, "timeseries.csv"),
                                                                                 dtype=str)
    older = [c for c in layout.COLUMNS if c not in layout.WALL_SPLIT]
    assert list(new.columns) == layout.COLUMNS and new[older].equals(ref[older])
    split_new, split_ref = new[layout.WALL_SPLIT].astype(float), ref[layout.WALL_SPLIT].astype(float)
    assert split_new.iloc[:resumed_at + 1].isna().all(axis=None)
    np.testing.assert_allclose(split_new.iloc[resumed_at + 1:], split_ref.iloc[resumed_at + 1:], rtol=1e-6, atol=1e-15)


def test_no_attribute_of_a_run_is_set_from_outside_it():
    """run_study.main only reads the command line and hands it to Run; the energy ledger is its own
    object (recorders.EnergyLedger)."""
    import ast

    def root(target):  # run.meta["params"] -> run
        while isinstance(target, (ast.Attribute, ast.Subscript)):
            target = target.value
        return target.id if isinstance(target, ast.Name) else None

    tree = ast.parse(open(os.path.join(ROOT, "yade_scripts", "run_study.py")).read())
    run_class = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "Run")
    inside = {id(n) for n in ast.walk(run_class)}
    targets = [t for n in ast.walk(tree) if isinstance(n, (ast.Assign, ast.AugAssign)) and id(n) not in inside
               for t in (n.targets if isinstance(n, ast.Assign) else [n.target])]
    outside = [ast.unparse(t) for t in targets if isinstance(t, (ast.Attribute, ast.Subscript)) and root(t) == "run"]
    assert not outside, outside
    assert "cumulative" not in {n.name for n in run_class.body if isinstance(n, ast.FunctionDef)}


def test_sigterm_to_all_seeds_reaches_every_seed_which_checkpoints_and_the_summary_follows(tmp_path):
    """SIGTERM to './run_all.sh run STUDY --all-seeds -j 2' while both seeds rotate: each seed pauses
    at a checkpoint, no simulation is left running, the summary names both as paused, and a rerun
    of the same command resumes them."""
    study_file = tmp_path / "two.toml"
    study_file.write_text(f'extends = "{ROOT}/studies/smoke.toml"\nseeds = [0, 1]\nrevolutions = 50\n')
    results = tmp_path / "results"
    proc = subprocess.Popen([os.path.join(ROOT, "run_all.sh"), "run", str(study_file), "--results", str(results),
                             "--all-seeds", "-j", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=ROOT)
    metas = [results / "two" / f"seed{k}" / "meta.json" for k in (0, 1)]
    deadline = time.time() + 300
    while time.time() < deadline and not all(m.exists() and json.load(open(m)).get("state") == "rotating"
                                             and json.load(open(m)).get("revolutions_done", 0) > 0.02 for m in metas):
        time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=120)
    assert "stopped on request" in out, (out, err)
    for k in (0, 1):
        assert f"seed {k}: exit 0, paused" in out, out
        assert (results / "two" / f"seed{k}" / "checkpoint.npz").exists()
    ps = subprocess.run(["pgrep", "-f", str(study_file)], capture_output=True, text=True)
    assert ps.stdout.strip() == "", ps.stdout  # no seed left running as an orphan


@pytest.mark.parametrize("sig", [signal.SIGHUP, signal.SIGUSR1])
def test_sighup_and_sigusr1_pause_like_sigterm(tmp_path, sig):
    """A closed terminal (SIGHUP) or a batch system that warns with SIGUSR1: a checkpoint, state
    "paused", exit 0 (not killed without one)."""
    run_dir = tmp_path / "smoke" / "seed0"
    proc = _start("smoke", tmp_path)
    _wait_for_state(run_dir, ("rotating",), proc)
    proc.send_signal(sig)
    assert proc.wait(timeout=120) == 0
    meta = json.load(open(run_dir / "meta.json"))
    assert meta["state"] == "paused" and meta["rows_written"] == len(pd.read_csv(run_dir / "timeseries.csv"))


def test_a_signal_in_the_first_moment_pauses_the_run(tmp_path):
    """SIGTERM while the launcher still imports YADE (before run_study.py has begun): the run is
    not killed; it starts, pauses at once (while settling) and exits 0."""
    proc = _start("smoke", tmp_path)
    time.sleep(0.3)  # YADE's import takes ~1 s
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=120) == 0
    assert json.load(open(tmp_path / "smoke" / "seed0" / "meta.json"))["state"] == "paused while settling"


def test_a_closed_stdout_does_not_fail_the_run(smoke_run, tmp_path):
    """`./run_all.sh run smoke | head -1`: the reader goes away; the run goes on to its end, exit 0,
    with the rows of any other run."""
    proc = subprocess.Popen(YADE + [os.path.join(ROOT, "yade_scripts/run_study.py"), "smoke", "--results",
                                    str(tmp_path)], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    proc.stdout.readline()
    proc.stdout.close()
    assert proc.wait(timeout=300) == 0
    run_dir = tmp_path / "smoke" / "seed0"
    assert json.load(open(run_dir / "meta.json"))["state"] == "finished"
    assert (run_dir / "timeseries.csv").read_bytes() == open(os.path.join(smoke_run, "timeseries.csv"), "rb").read()


def test_a_run_to_fewer_revolutions_than_the_study_stops_at_target_not_finished(tmp_path):
    """--revolutions below the study's: state "at target" (the study's revolutions are not reached);
    run again to the same target: nothing to do, still "at target"; to the study's: "finished". The
    printed next: commands run as printed, in a --results folder whose name holds a space."""
    results = tmp_path / "my results"
    run_yade("yade_scripts/run_study.py", "smoke", "--results", results, "--revolutions", 0.05)
    meta = json.load(open(results / "smoke" / "seed0" / "meta.json"))
    assert meta["state"] == "at target" and meta["finished"] is None
    again = run_yade("yade_scripts/run_study.py", "smoke", "--results", results, "--revolutions", 0.05)
    assert "nothing to do" in again.stdout and "at target" in again.stdout
    assert (f"./run_all.sh run smoke --seed 0 --results {shlex.quote(str(results))} goes on to the study's revolutions"
            in again.stdout)
    analyse = shlex.split(re.search(r"next: \./run_all\.sh (analyse [^(]*) \(", again.stdout).group(1))  # as printed
    done = subprocess.run([os.path.join(ROOT, "run_all.sh"), *analyse], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and "analysed to rev 0.05" in done.stdout, done.stderr[-1500:]
    run_yade("yade_scripts/run_study.py", "smoke", "--results", results)
    meta = json.load(open(results / "smoke" / "seed0" / "meta.json"))
    assert meta["state"] == "finished" and meta["finished"]


def test_settling_reports_its_progress_while_it_settles(monkeypatch):
    """settling.drop calls report(t, largest speed, threshold, longest settling) every report_every_s
    of wall time (run_study prints it: a paper-scale bed settles for ~30 min); a stub of YADE's steps."""
    from yade_scripts import settling

    p = dict(study.load("smoke")[1], settle_max_time=0.05)
    speeds = iter([1.0] * 1000)
    monkeypatch.setattr(settling.rec, "sphere_arrays",
                        lambda ids: (None, np.full((3, 3), next(speeds) / np.sqrt(3)), None, None))

    class Steps:  # runs every step asked for at once, and never stops
        def run(self, n, budget_s=None):
            return n

        def requested(self):
            return False
    reports = []
    steps, speed, settled = settling.drop(p, [], Steps(), report=lambda *a: reports.append(a), report_every_s=0.0)
    assert settled and steps * p["dt"] >= p["settle_max_time"]
    assert len(reports) >= 3
    t, v, v_max, t_max = reports[-1]
    assert 0 < t <= t_max == p["settle_max_time"] and v == pytest.approx(1.0) and v_max == p["settle_speed"]


@pytest.mark.parametrize("stop", ["max-minutes", "SIGTERM", "SIGINT"])
def test_an_extension_stopped_before_its_target_is_paused_not_finished(smoke_run, tmp_path, stop):
    """A finished smoke run extended with --revolutions 5 (far past the study's 0.1) and stopped
    before it (--max-minutes, SIGTERM, SIGINT) is paused, towards its target 5: meta.json, status
    and the batch task's state read 'paused' (a task requeues it), never 'finished'; run again
    to the same target it goes on; without a target, the study's end is reached: finished."""
    from analysis import status
    from yade_scripts import layout as lay, run_meta

    results = tmp_path / "r"
    shutil.copytree(os.path.dirname(smoke_run), results / "smoke")
    run_dir = results / "smoke" / "seed0"
    if stop == "max-minutes":
        first = run_yade("yade_scripts/run_study.py", "smoke", "--results", results, "--revolutions", 5, "--max-minutes", 0.1)
        assert "next: the same command again goes on from here" in first.stdout  # what a user does next
    else:
        proc = _start("smoke", results, "--revolutions", "5")
        try:
            _wait_for_state(run_dir, ("rotating",), proc)
            time.sleep(2.0)
            proc.send_signal(getattr(signal, stop))
            assert proc.wait(timeout=60) == 0
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    meta = json.load(open(run_dir / "meta.json"))
    assert 0.1 < meta["revolutions_done"] < 5 and meta["target_rev"] == pytest.approx(5.0, abs=1e-3)
    assert meta["state"] == "paused", meta["state"]
    assert run_meta.folder_state(lay.run_dir(str(results), "smoke", 0)) == "paused"
    row = status.status_row(str(run_dir))
    assert row[2] == "paused" and row[4] == "5"
    out = run_yade("yade_scripts/run_study.py", "smoke", "--results", results)
    assert "already finished" in out.stdout
    assert (f"next: ./run_all.sh analyse smoke --seed 0 --results {results} (tables and figures in {run_dir / 'figures'})"
            in out.stdout)
    assert json.load(open(run_dir / "meta.json"))["state"] == "finished"


def test_older_meta_json_is_read_by_todays_rule():
    """meta.json of older code: 'finished' at a --revolutions short of the study's is at target; a
    'finished' extension short of its target_rev is paused; without target_rev the target shows
    as '-' (not the study's); a damaged meta.json keeps its word."""
    from analysis import status
    from yade_scripts import run_meta

    p = study.load("smoke")[1]  # 0.1 rev, 200 rows per revolution: 20 rows
    short = {"state": "finished", "params": p, "rows_written": 10, "revolutions_done": 0.05}
    assert run_meta.recorded_state(short) == "at target"
    extension = dict(short, rows_written=140, revolutions_done=0.7, target_rev=5.0)
    assert run_meta.recorded_state(extension) == "paused"
    assert run_meta.recorded_state(dict(extension, rows_written=1000, revolutions_done=5.0)) == "finished"
    assert run_meta.recorded_state(dict(short, rows_written=20, revolutions_done=0.1)) == "finished"
    assert run_meta.recorded_state({"state": "finished", "params": {"dt": "x"}}) == "finished"
    assert status.target_rev({"params": p, "sessions": [{}]}) is None
    # the judges' end of a run: finished, or at the target it was run to (not a paused extension)
    assert run_meta.has_ended(short) and not run_meta.has_ended(extension)
    assert run_meta.has_ended(dict(short, rows_written=20, revolutions_done=0.1))
