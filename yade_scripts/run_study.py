"""Entry point: run one seed of a study, resuming from its checkpoint if there is one.

    yade_scripts/yade -n -x yade_scripts/run_study.py STUDY [--seed K] [--results DIR]
                      [--revolutions R] [--max-minutes M]

STUDY is a name in studies/ or a path to a .toml file. The run folder is
DIR/<study>/seed<K> (DIR defaults to results/). A finished run is left alone; a run with a
checkpoint continues from it; otherwise the bed is placed, settled and rotated.
--revolutions overrides how far to run (the physics stays the study's; a run that reaches it
short of the study's revolutions is "at target", not "finished"); --max-minutes stops cleanly
after that much wall time (state "paused", or "paused while settling"), and so do SIGTERM,
SIGINT, SIGHUP and SIGUSR1 (run_control.PAUSE_SIGNALS; a batch system's warning): within
about a second of wall time, at any phase and scale, with a checkpoint (inside an output
row if need be; the resumed run is the same to the bit). --checkpoint-minutes adds
checkpoints on a wall-clock interval. --check only checks the command line (no YADE needed).
Exit codes: run_record.EXIT (0 done or paused, 2 bad input, 3 busy, 4 not finite, 5 not
writable; docs/safety.md says what each guarantees).
"""
import argparse
import errno
import math
import os
import shlex
import subprocess
import sys
import time

import numpy as np

from yade_scripts import layout, packing, runlock, study
from yade_scripts import recorders as rec
from yade_scripts.layout import ROOT
from yade_scripts.run_control import Progress, Stopper, quiet_when_closed
from yade_scripts.run_folder import RunFolder, RunFolderDamaged
from yade_scripts import run_meta, run_record
from yade_scripts.run_meta import Schedule, new_meta, new_session
from yade_scripts.run_settling import Settling, into_scene
from yade_scripts.run_trajectory import Trajectory


def law_sources_sha256():
    """Hash of the contact-law sources (SchaeferLaw and DrumContactEngine, .hpp and .cpp)."""
    import hashlib

    h = hashlib.sha256()
    folder = os.path.join(ROOT, "yade_scripts", "contact_law")
    for name in sorted(f for f in os.listdir(folder) if f.endswith((".hpp", ".cpp"))):
        with open(os.path.join(folder, name), "rb") as f:
            h.update(name.encode() + b"\0" + f.read())
    return h.hexdigest()


def plugin_build():
    """How the contact-law plugin in use was compiled (contact_law/build.py's stamp: target, compiler
    flags and what -march=native resolved to) and the CPU this run is on (build.host_cpu)."""
    import json

    from yade_scripts.contact_law.build import host_cpu

    try:
        stamp = json.load(open(os.path.join(ROOT, ".build", "plugin.stamp.json")))
    except (OSError, ValueError):
        stamp = {}
    return {"target": stamp.get("target"), "flags": stamp.get("flags"),
            "march": (stamp.get("native") or {}).get("march"), "cpu": host_cpu()}


def git_commit():
    try:
        head = subprocess.run(["git", "-C", ROOT, "rev-parse", "HEAD"], capture_output=True, text=True, check=True)
        dirty = subprocess.run(["git", "-C", ROOT, "status", "--porcelain", "--", "yade_scripts", "studies"],
                               capture_output=True, text=True).stdout.strip()
        return head.stdout.strip() + ("-dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return None


MAX_PARTICLES = 100_000  # the guard's default: a larger study needs --max-particles (a typo in D or L is costly)


def parse_args(argv):
    ap = argparse.ArgumentParser(prog="run_study.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("study", help="a study's name (studies/NAME.toml) or a study file's path")
    ap.add_argument("--seed", type=int, default=None, help="seed to run (default: the study's first)")
    ap.add_argument("--results", default=layout.RESULTS, help="the results folder the run folders are in (default: results/ of the project)")
    ap.add_argument("--revolutions", type=float, default=None, help="run up to this many revolutions")
    ap.add_argument("--max-minutes", type=float, default=None, help="pause after this much wall time")
    ap.add_argument("--checkpoint-minutes", type=float, default=30.0,
                    help="also checkpoint after this much wall time without one (inside a row if need be)")
    ap.add_argument("--max-particles", type=int, default=MAX_PARTICLES,
                    help="refuse studies with more particles (the paper's drum has 41,769)")
    ap.add_argument("--check", action="store_true",
                    help="only check the command line (the study, its values, these options) and exit: 0 when a "
                         "run could start, 2 naming what is wrong; needs no YADE, writes nothing")
    return ap.parse_args(argv)


# for the size estimate of --max-particles (BENCHMARKS.md: paper scale, one thread; YADE's
# bodies, the engine's arrays and placement, measured ~2.5 KiB per particle at 42k)
US_PER_PARTICLE_STEP = 0.11
BYTES_PER_PARTICLE = 2500


EXIT = run_record.EXIT  # the exit codes (the module's docstring, docs/safety.md)


_held = []  # the run folder's lock once taken (take_lock): a refusal after it gives it back unchanged


def bad_input(msg):
    """Refuse the command: the message, exit 2, nothing changed (the lock file as it was)."""
    print(f"run_study.py: {msg}", file=sys.stderr)
    for lock in _held:
        runlock.release_unchanged(lock)
    sys.exit(EXIT["bad input"])


class Run:
    """One run of a study: from its folder's state to the target, in three rooms: its settling
    (run_settling.Settling: the bed placed or taken from settling.npz, let fall, kept), the onset of
    rotation here (settled.npz, snapshot 0, the checkpoint of t = 0), and its rotation (rotate: the
    rows, with the snapshots and checkpoints of its run_trajectory.Trajectory). What meta.json says
    is its Record's (run_record.py), the folder's files its RunFolder's (run_folder.py). stopper:
    run_control.Stopper (the --max-minutes budget and signals); checkpoint_minutes: the wall-clock
    interval of extra checkpoints (and of settling.npz)."""

    def __init__(self, name, params, chain, seed, run_dir, target_rev, stopper, checkpoint_minutes,
                 asked=(None, layout.RESULTS)):
        self.name, self.p, self.seed, self.dir = name, params, seed, run_dir
        self.asked = asked  # (the study as the command line gave it, --results): what next_steps prints
        self.chain = [os.path.relpath(c, ROOT) if layout.in_project(c) else os.path.basename(c) for c in chain]
        self.schedule = Schedule(params, target_rev)
        self.folder = RunFolder(run_dir)
        self.stopper, self.checkpoint_minutes = stopper, checkpoint_minutes
        self.label = f"{name}/seed{seed}"
        self.record = run_record.Record(self.folder, self.label)  # meta.json
        self.settling = Settling(params, self.folder, self.record, stopper, 60 * checkpoint_minutes, self.label)
        self.track = None  # run_trajectory.Trajectory, from the onset of rotation

    # -- from the folder's state to the rotation -------------------------------------------------
    def fresh(self):
        """Place the bed, settle it and begin the rotation; False when paused while settling."""
        import yade.config

        p = self.p
        pos, radius, species = packing.place(p, self.seed)
        n_small, n_large = int(np.sum(species == 0)), int(np.sum(species == 1))
        os.makedirs(self.folder.snapshots, exist_ok=True)
        self.record.meta = new_meta(self.name, self.chain, p, self.seed, yade.config.version, git_commit(), n_small,
                                    n_large, packing.solid_volume(radius), self.schedule)
        self.record.write()
        rotation, bed = into_scene(p, pos, radius, species)
        return self.settle_and_begin(rotation, bed, settle_steps=0)

    def resume_settling(self, meta):
        """Continue a settling that was paused (settling.npz; meta: the folder's meta.json)."""
        self.record.meta = meta
        try:
            rotation, bed, steps = self.settling.resume()
        except RunFolderDamaged as e:
            bad_input(str(e))
        return self.settle_and_begin(rotation, bed, settle_steps=steps)

    def settle_and_begin(self, rotation, bed, settle_steps):
        """Settle (pausable), then the onset of rotation: t = 0. Returns False when paused."""
        from yade_scripts import scene

        p = self.p
        settled = self.settling.settle(bed, settle_steps)
        if settled is None:
            return False
        t_settle, speed = settled
        # meta.json says "settled" first: a settled.npz without a checkpoint after it (a kill or a
        # full disk in between) is then the checkpoint of t = 0 (proceed: start_from_settled)
        self.record.write(state=run_meta.SETTLED, settle_time_s=t_settle, settle_max_speed=speed)
        # onset of rotation: t = 0, revolution 0; the law's cumulative energies start from 0
        # (a resumed run sets them to the checkpoint's values, so both add the same numbers)
        arrays = bed.arrays()
        self.track = Trajectory(p, self.schedule, self.folder, self.record, bed,
                                rec.EnergyLedger.at_onset(arrays, bed.radius, p["gravity"]))
        scene.start_rotation(p, rotation)
        contacts = rec.contact_statistics(p)  # of the settled bed: kept in settled.npz for snapshot 0
        self.track.save_state(self.folder.settled, arrays, **contacts)
        self.begin_rotation(arrays, contacts)
        self.settling.done()
        print(f"{self.label}: {self.record.meta['n_small']} small + {self.record.meta['n_large']} large, settled in "
              f"{t_settle:.3f} s", flush=True)
        return True

    def begin_rotation(self, arrays, contacts):
        """Snapshot 0 and the checkpoint of t = 0 (after settled.npz)."""
        self.track.snapshot(arrays, contacts)
        self.track.checkpoint(arrays)

    def start_from_settled(self, settled, meta):
        """The run was stopped after settled.npz and before the checkpoint of t = 0: rotate from
        settled.npz, writing snapshot 0 and that checkpoint again (the same bytes)."""
        self.resume(settled, meta)
        contacts = {k: settled[k] for k in rec.CONTACT_STATISTICS if k in settled}
        self.begin_rotation(self.track.bed.arrays(), contacts)

    def resume(self, ck, meta):
        """Continue from a checkpoint (RunFolder.load_checkpoint()); meta: the folder's meta.json, whose
        non-physics parameters (engine, revolutions, ...) become the study's as it is now."""
        from yade_scripts import scene

        self.record.meta = meta
        meta.update(params=self.p, finished=None)
        p = self.p
        steps = int(ck["steps"])
        rotation, bed = into_scene(p, ck["pos"], ck["radius"], ck["species"], ck["vel"], ck["ang_vel"], steps)
        scene.restore_engine_state(p, ck)
        self.track = Trajectory(p, self.schedule, self.folder, self.record, bed, rec.EnergyLedger.from_checkpoint(ck),
                                steps, int(ck["rows"]), int(ck["snaps"]))
        scene.start_rotation(p, rotation, steps_turned=steps)
        self.folder.cut_back_to(self.track.rows, self.track.snaps)
        print(f"{self.label}: resumed at t = {self.track.t():.4f} s (rev {self.track.rev():.3f})", flush=True)

    # -- the rotation ----------------------------------------------------------------------------
    def rotate(self):
        """Rotate to the target: a row every iter_per_row steps, a snapshot and checkpoint every
        rows_per_snap rows, a checkpoint also every checkpoint_minutes of wall time; stop on a
        request (paused) or at the target. Returns the exit code."""
        track, schedule, p = self.track, self.schedule, self.p
        series = rec.Timeseries(self.folder.timeseries)
        self.record.begin_session(new_session(p, track.rev(), schedule.target_rev(), git_commit(),
                                              law_sources_sha256(), int(os.environ.get("OMP_NUM_THREADS", "1")),
                                              plugin_build()))
        wall0 = time.time()
        progress = Progress(self.label, track.rev(), schedule.target_rev(), wall0)
        last_checkpoint = time.time()
        while track.rows < schedule.n_rows_target:
            # back here at least every few seconds, for the wall-clock checkpoints
            done = self.stopper.run(schedule.iter_per_row - track.steps % schedule.iter_per_row,
                                    budget_s=min(5.0, 60 * self.checkpoint_minutes))
            track.steps += done
            if done and track.steps % schedule.iter_per_row == 0:  # a row is complete (not one already counted)
                track.rows += 1
                cum = track.ledger.now()
                arrays = track.bed.arrays()  # one read of the particles per row
                if not all(np.isfinite(a).all() for a in arrays):
                    return self.fail(f"the state is not finite (NaN or inf) at t = {track.t():.6g} s, rev "
                                     f"{track.rev():.4f} (row {track.rows}); {self.kept()}")
                mech = rec.mechanical_energies(arrays, track.bed.radius, p["gravity"])
                if not (np.isfinite(mech).all() and np.isfinite(list(cum.values())).all()):
                    return self.fail(f"the energies are not finite at t = {track.t():.6g} s, rev {track.rev():.4f} "
                                     f"(row {track.rows}: kinetic, potential, elastic = {mech}); {self.kept()}")
                series.append(track.ledger.close_row(track.t(), p["omega"], schedule.dt_row, cum, mech))
                if track.rows % schedule.rows_per_snap == 0:
                    track.snapshot(arrays)
                    track.checkpoint(arrays, run_meta.ROTATING, mech)
                    last_checkpoint = time.time()
                progress.row(track.rev(), track.ledger.closure(mech)["relative_error"])
            if self.stopper.requested():
                break
            if time.time() - last_checkpoint > 60 * self.checkpoint_minutes:  # also inside a row
                track.checkpoint(track.bed.arrays(), run_meta.ROTATING)
                last_checkpoint = time.time()
        progress.close()
        self.record.end_session(to_rev=track.rev(), wall_s=round(time.time() - wall0, 1))
        state = track.end_state()
        track.checkpoint(track.bed.arrays(), state)
        print(f"{self.label}: {track.end_words(state)}", flush=True)
        print(self.next_steps(state), flush=True)
        return 0

    def next_steps(self, state):
        """What a user does next, by the state the run stopped in: go on, or look at what it made; the
        commands as they would be typed here (the study file's path and the --results folder given,
        quoted for the shell where they need it)."""
        study_arg, results = self.asked
        here = os.path.abspath(results) == os.path.abspath(layout.RESULTS)
        where = "" if here else f" --results {shlex.quote(results)}"
        status = f"./run_all.sh status{where}"
        if state in run_meta.PAUSED_STATES:
            return f"next: the same command again goes on from here ({status} shows where each run stands)"
        further = (f"; ./run_all.sh run {shlex.quote(study_arg or self.name)} --seed {self.seed}{where} goes on to "
                   "the study's revolutions" if state == run_meta.AT_TARGET else
                   "; run with --revolutions N to take it further")
        return (f"next: ./run_all.sh analyse {shlex.quote(self.name)} --seed {self.seed}{where} (tables and figures in "
                f"{os.path.join(self.dir, 'figures')}), {status}{further}")

    def at_target(self, ck, meta):
        """A checkpoint at or past the target: nothing to run; meta.json's state made right if a kill
        came between the last checkpoint and its final meta.json (it would say "rotating")."""
        self.record.meta = meta
        self.track = track = Trajectory(self.p, self.schedule, self.folder, self.record, None, None,
                                        int(ck["steps"]), int(ck["rows"]), int(ck["snaps"]))
        state = track.end_state()
        if meta.get("state") != state or meta.get("rows_written") != track.rows:
            self.record.end_session(to_rev=track.rev(), stopped="after its last checkpoint")
            self.record.progress(track.rev(), meta.get("energy_closure"), track.rows, track.snaps, state)
        print(f"{self.label}: already {track.end_words(state)}, nothing to do", flush=True)
        print(self.next_steps(state), flush=True)
        return EXIT["done"]

    def kept(self):
        """What a run that has just failed in the rotation leaves to go on from, in words."""
        if self.track.rows <= 1:  # the first row of the rotation: not a rare event, the study's numbers
            return ("the checkpoint of the rotation's start is kept, but a resume would fail the same way: the "
                    "state blows up in the first row, so look at the study's parameters (gravity, dt, kn, omega, "
                    "the radii) before running again")
        return "the last good checkpoint is kept"

    def fail(self, why, kind="not finite"):
        """Stop as failed (run_record.Record.fail); returns the exit code."""
        return self.record.fail(why, kind, self.track.rev())

    def fail_to_write(self, e):
        """Stop as failed after a write error (run_record.Record.fail_to_write)."""
        if self.track is None:
            return self.record.fail_to_write(e, " while settling")
        return self.record.fail_to_write(e, f" at t = {self.track.t():.6g} s, rev {self.track.rev():.4f}",
                                         self.track.rev())


def main(argv):
    """Read the command line, check it and the folder, take the folder's lock and go on. Returns
    the exit code (EXIT)."""
    quiet_when_closed()  # a closed stdout (`| head`) never fails a run
    args = parse_args(argv)
    try:
        name, params, chain, seed, target = checked(args)
    except study.StudyError as e:
        bad_input(str(e))
    if args.check:  # run_all.sh asks before it builds anything (a typo costs no build, --all-seeds says it once)
        print(f"{name}/seed{seed}: the command line is valid ({sum(packing.particle_counts(params)):,} particles, "
              f"to rev {target:g}, into {layout.run_dir(args.results, name, seed)}); nothing was run or written")
        return EXIT["done"]
    run_dir = layout.run_dir(args.results, name, seed)
    check_folder_params(run_dir, params)
    run = Run(name, params, chain, seed, run_dir, target, Stopper(args.max_minutes), args.checkpoint_minutes,
              asked=(args.study, args.results))
    lock = take_lock(run_dir, run.schedule)  # noqa: F841 (held until the process ends)
    try:
        return proceed(run)
    except OSError as e:  # a full disk (or another I/O error) while writing the folder
        return run.fail_to_write(e)


def refuse_too_large(name, params, max_particles):
    """study.StudyError, with the memory and CPU-hours it would cost, when the study's bed has more
    than max_particles (the guard of a run, a SLURM task and a sweep's combination)."""
    n_particles = sum(packing.particle_counts(params))
    if n_particles > max_particles:
        steps_per_rev = study.revolution_period(params) / params["dt"]
        cpu_h = n_particles * steps_per_rev * US_PER_PARTICLE_STEP * 1e-6 / 3600
        raise study.StudyError(
            f"{name}: {n_particles:,} particles (D = {params['D']!r}, L = {params['L']!r}): about "
            f"{n_particles * BYTES_PER_PARTICLE / 2 ** 30:.1f} GiB of memory and {cpu_h:.3g} CPU-hours per "
            f"revolution; above --max-particles = {max_particles:,} (raise it to run this)")


def checked(args):
    """(name, params, chain, seed, target revolution) of the command line, or study.StudyError naming
    what is wrong: the study, the seed, --revolutions, the size against --max-particles,
    --max-minutes, --checkpoint-minutes, --results (slurm_array checks each task's line with it)."""
    name, params, chain = study.load(args.study)
    seed = params["seeds"][0] if args.seed is None else args.seed
    if seed < 0:
        raise study.StudyError(f"--seed = {seed}: must be >= 0")
    target = params["revolutions"] if args.revolutions is None else args.revolutions
    if not (target > 0 and math.isfinite(target)):
        raise study.StudyError(f"--revolutions = {target}: must be a finite number > 0")
    refuse_too_large(name, params, args.max_particles)
    if args.max_minutes is not None and not args.max_minutes > 0:
        raise study.StudyError(f"--max-minutes = {args.max_minutes}: must be > 0")
    if not (args.checkpoint_minutes > 0 and math.isfinite(args.checkpoint_minutes)):
        raise study.StudyError(f"--checkpoint-minutes = {args.checkpoint_minutes}: must be a finite number > 0")
    for folder in (args.results, os.path.join(args.results, name)):
        if os.path.exists(folder) and not os.path.isdir(folder):
            raise study.StudyError(f"--results = {args.results}: {folder} is a file, not a folder")
    return name, params, chain, seed, target


def check_folder_params(run_dir, params):
    """Exit 2, changing nothing, when the folder's meta.json is damaged or was made with other
    physics than params (study.physics_changes)."""
    path = os.path.join(run_dir, layout.META)
    if not os.path.exists(path):
        return
    try:
        meta = run_meta.load_meta(run_dir, keys=("params",))
    except (OSError, run_meta.MetaError) as e:
        bad_input(f"{path} is damaged ({e}); nothing was changed. Restore it, or move the folder aside to start "
                  "afresh.")
    changed = study.physics_changes(meta["params"], params)
    if changed:
        diff = ", ".join(f"{k}: {meta['params'].get(k)!r} -> {params.get(k)!r}" for k in changed)
        bad_input(f"{run_dir} was produced by other parameters ({diff}); nothing was changed. "
                  "Use another study name or --results folder.")


def proceed(run):
    """With the folder's lock held: resume the run from its checkpoint or settling, or start it
    afresh; then rotate to the target. Returns the exit code."""
    label = f"{run.name}/seed{run.seed}"
    run.folder.remove_temporaries()
    if not os.path.exists(run.folder.meta):
        return run.rotate() if start_fresh(run) else EXIT["done"]
    meta = layout.read_json_table(run.folder.meta)  # as it is now that this process owns the folder
    meta["target_rev"] = run.schedule.target_rev()
    for key in ("failure", "failure_kind"):  # an earlier failure stays in its session's record
        meta.pop(key, None)
    problem = run_meta.thinned_problem(meta.get("thinned_snapshots"), meta.get("snapshots_written"))
    if problem:
        bad_input(f"{run.folder.meta}: thinned_snapshots {problem}; nothing was changed. Restore meta.json (e.g. "
                  "from git).")
    if run.folder.has_checkpoint():
        try:
            ck = run.folder.load_checkpoint(label, run_meta.thinned_snapshots(meta))
        except RunFolderDamaged as e:
            bad_input(str(e))
        if int(ck["rows"]) >= run.schedule.n_rows_target:
            return run.at_target(ck, meta)
        run.resume(ck, meta)
    elif (settled := run.folder.settled_start()) is not None:  # stopped after settled.npz, before a checkpoint
        run.start_from_settled(settled, meta)
    elif os.path.exists(run.folder.settling):  # paused while settling
        if not run.resume_settling(meta):
            return EXIT["done"]
    elif run.folder.has_trajectory_data():
        bad_input(f"{run.dir}: meta.json, rows or snapshots exist but checkpoint.npz is missing: this folder "
                  "holds a trajectory that cannot be continued; nothing was changed. Move it aside to start "
                  "afresh, or restore its checkpoint.npz.")
    elif not start_fresh(run):  # died while placing or settling before its first settling checkpoint
        return EXIT["done"]
    return run.rotate()


def start_fresh(run):
    """Place, settle and start rotating; False when paused while settling; exit 2 when the
    placement fails (e.g. the bed cannot be fitted)."""
    try:
        return run.fresh()
    except study.StudyError as e:
        bad_input(str(e))


def rows_done(run_dir):
    """meta.json's rows_written (0 when there is none to read)."""
    try:
        return int((layout.read_meta(run_dir) or {}).get("rows_written") or 0)
    except (ValueError, TypeError):
        return 0


def take_lock(run_dir, schedule):
    """The run folder's exclusive lock, or exit 3 naming the process that holds it; in a folder this
    process cannot write, exit 0 when the run is already at the target (schedule), else 5."""
    try:
        lock = runlock.acquire(run_dir)
        _held.append(lock)
        return lock
    except runlock.RunFolderBusy as e:
        print(f"run_study.py: {e}", file=sys.stderr)
        sys.exit(EXIT["busy"])
    except OSError as e:  # the folder cannot be made or written: nothing was written
        read_only = e.errno in (errno.EROFS, errno.EACCES, errno.EPERM)
        if read_only and rows_done(run_dir) >= schedule.n_rows_target:  # nothing would be written anyway
            print(f"{run_dir}: its target already reached (state: {run_meta.folder_state(run_dir)}; a folder this "
                  "process cannot write), nothing to do")
            sys.exit(EXIT["done"])
        print(f"run_study.py: cannot make or write the run folder {run_dir} ({e.strerror or e}); nothing was written",
              file=sys.stderr)
        sys.exit(EXIT["disk full"] if e.errno in (errno.ENOSPC, errno.EDQUOT) else
                 EXIT["write error"] if e.errno in (errno.EROFS, errno.EACCES, errno.EPERM) else EXIT["bad input"])


if __name__ == "__main__":
    try:
        code = main(sys.argv[1:])
    finally:  # stopped, whatever the way: a signal now changes nothing
        from yade_scripts.run_control import ignore_pause_signals
        ignore_pause_signals()
    sys.exit(code)
