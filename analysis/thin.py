"""Thin a run folder's snapshots before it is committed: keep what the analysis reads again.

    /usr/bin/python3 -m analysis.thin RUN_DIR [--last-revs R] [--dry-run]
    (./run_all.sh thin RUN_DIR ...)

A paper-scale snapshot is ~1.4 MB (42k particles); eight a revolution would put ~900 MB into
the repository over 80 revolutions. So a large folder is committed thinned:

1. every snapshot is analysed first (analysis.report: order_parameters.csv, wall_contacts.csv,
   bed_profiles.csv), so every analysis row exists before any snapshot is deleted;
2. kept: one snapshot per revolution (numbers that are multiples of snapshots_per_rev), every
   snapshot of the last `--last-revs` revolutions (default 0: none more) and the last one;
3. the others are deleted, and meta.json's "thinned_snapshots" ([first, last] ranges) says which:
   a resumed run accepts their absence, while it refuses a folder that lost any other snapshot.
   Their rows stay in the three tables, and a later analysis keeps them (rows are keyed by
   snapshot number): the thinned folder gives the same numbers. The run still resumes from its
   checkpoint;
4. the kept snapshots are made compact: their velocities (layout.SNAPSHOT_DYNAMICS), which no
   analysis reads, are dropped (~11 B a particle instead of ~34, 0.46 MB at paper scale;
   positions stay float32, as written, so every number computed from them is unchanged; a VTK
   export of a compact snapshot has no velocity field);
5. the folder is analysed again: the figures then show kept snapshots only (the nearest kept one
   to the row they are about), and no snapshot is kept for a figure's sake.

thin holds the run's lock (run.lock) while it works: a folder that a run is writing is refused
(exit 2, nothing deleted), and a run started meanwhile is refused (exit 3) until thin is done.
meta.json names the snapshots to be thinned before the first is deleted, so a thin that is killed
or stopped by a full disk (exit 5) leaves a folder that a run accepts and that `thin` run again
completes. Plain Python, no YADE.
"""
import argparse
import json
import os
import sys

import numpy as np

from analysis import report, runs
from yade_scripts import layout, runlock


def snapshots_to_keep(numbers, per_rev, last_revs=0.0):
    """The snapshot numbers a thinned folder keeps (see the module's docstring)."""
    if not numbers:
        return set()
    last = max(numbers)
    return {k for k in numbers if k % per_rev == 0 or k >= last - last_revs * per_rev}


def compact(path):
    """Rewrite a snapshot without its velocities (atomic_write: a failure leaves it whole).
    True when it had any."""
    with np.load(path) as s:
        arrays = {k: s[k] for k in s.files}
    if not any(k in arrays for k in layout.SNAPSHOT_DYNAMICS):
        return False
    layout.save_npz(path, **{k: v for k, v in arrays.items() if k not in layout.SNAPSHOT_DYNAMICS})
    return True


def thin(run_dir, last_revs=0.0, dry_run=False):
    """Analyse, delete the snapshots a thinned folder does not keep, make the kept ones compact,
    analyse again. Returns (kept, deleted, compacted). dry_run: only which would be kept and
    deleted, from the folder as it is (nothing analysed, nothing written)."""
    if not dry_run:
        report.analyse_run(run_dir)
    meta = runs.load_meta(run_dir)
    per_rev = int(meta["params"]["snapshots_per_rev"])
    paths = {layout.snapshot_index(p): p for p in runs.snapshot_paths(run_dir)}
    keep = snapshots_to_keep(set(paths), per_rev, last_revs)
    deleted = sorted(set(paths) - keep)
    if dry_run:
        return sorted(keep), deleted, []
    record_thinned(run_dir, meta, keep)  # first: the folder says which snapshots go, before any goes
    for k in deleted:
        layout.fault_point("delete", paths[k])
        os.remove(paths[k])
    if deleted:
        layout.fsync_folder(paths[deleted[0]])
    compacted = [k for k in sorted(keep) if compact(paths[k])]
    report.analyse_run(run_dir)
    return sorted(keep), deleted, compacted


def ranges(numbers):
    """[[first, last], ...] of the runs of consecutive numbers in a set."""
    out = []
    for k in sorted(numbers):
        if out and k == out[-1][1] + 1:
            out[-1][1] = k
        else:
            out.append([k, k])
    return out


def record_thinned(run_dir, meta, present):
    """meta.json "thinned_snapshots": the snapshots written and not kept (present: those kept) whose
    analysis rows exist (a resumed run accepts their absence: run_study.thinned_snapshots). One
    missing without a row was lost, not thinned: it is named and not recorded."""
    written = runs.snapshots_written(run_dir, meta)
    op = runs.load_order_parameters(run_dir)
    analysed = set(op["snapshot"].astype(int)) if len(op) else set()
    absent = set(range(written)) - present
    lost = sorted(absent - analysed)
    if lost:
        print(f"thin: WARNING: {run_dir}: snapshots {lost} are missing and were never analysed: lost, not thinned",
              file=sys.stderr)
    meta["thinned_snapshots"] = ranges(absent & analysed)
    layout.write_json(os.path.join(run_dir, layout.META), meta)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python3 -m analysis.thin", description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir")
    ap.add_argument("--last-revs", type=float, default=0.0, help="also keep every snapshot of these last revolutions")
    ap.add_argument("--dry-run", action="store_true", help="say what would be deleted, delete nothing")
    args = ap.parse_args(argv)
    if not layout.is_run_dir(args.run_dir):
        print(f"thin: {args.run_dir}: not a run folder (no {layout.META})", file=sys.stderr)
        return 2
    if not args.last_revs >= 0:
        print(f"thin: --last-revs = {args.last_revs}: must be >= 0", file=sys.stderr)
        return 2
    try:
        # held to the end: no run starts while thin works (a dry run writes nothing and takes no lock)
        lock = None if args.dry_run else runlock.acquire(args.run_dir, by="thin")  # noqa: F841
        kept, deleted, compacted = thin(args.run_dir, args.last_revs, args.dry_run)
    except runlock.RunFolderBusy as e:
        print(f"thin: {e} ({layout.LOCK} held); nothing was deleted", file=sys.stderr)
        return 2
    except runs.RunDataError as e:
        print(f"thin: {e}; nothing was deleted", file=sys.stderr)
        return 2
    except OSError as e:  # a full disk: every file is whole (atomic writes); thin again completes it
        print(f"thin: {args.run_dir}: {e.strerror or e} writing {e.filename or 'the folder'}; every file is whole "
              "and the run can go on: make room and run thin again to complete it", file=sys.stderr)
        return 5
    print(json.dumps({"run": args.run_dir, "kept": len(kept), "deleted": len(deleted), "compacted": len(compacted),
                      "dry_run": args.dry_run}))
    return 0


if __name__ == "__main__":
    sys.exit(runs.cli("thin", main))
