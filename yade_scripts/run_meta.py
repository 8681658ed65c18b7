"""What a run folder's meta.json holds, and the run's clock: plain Python, no YADE.

- Schedule: the output schedule of a study (steps per timeseries row, rows per snapshot, rows
  up to a target revolution) and the time and revolution of a step count.
- new_meta(): meta.json of a fresh run (what produced it, the bed, the schedule); new_session():
  the record of one segment of the run (engine, code, from and to which revolution), and
  changes_since(): which of the keys that may change between segments did change.
"""
import datetime
import math

from yade_scripts import study


# meta.json's "state": what the run is doing, or where it stopped (README "Safety")
SETTLING = "settling"                        # placing or settling the bed (a process writes the folder)
PAUSED_SETTLING = "paused while settling"    # stopped on a request while settling: run again to go on
SETTLED = "settled"                          # settled, the rotation about to begin
ROTATING = "rotating"                        # rotating (a process writes the folder)
PAUSED = "paused"                            # stopped on a request (a signal, --max-minutes): run again to go on
AT_TARGET = "at target"                      # at the --revolutions it was run to, short of the study's revolutions
FINISHED = "finished"                        # at the study's revolutions (or beyond: --revolutions)
FAILED = "failed"                            # stopped by an error (failure, failure_kind say which)
LIVE_STATES = (SETTLING, ROTATING)           # the states of a folder that a process is writing
PAUSED_STATES = (PAUSED, PAUSED_SETTLING)    # stopped on a request, with a checkpoint: a batch task requeues these


def now():
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


class Schedule:
    """The study's output schedule: a row every iter_per_row steps (timeseries_per_rev rows per
    revolution), a snapshot and checkpoint every rows_per_snap rows, n_rows_target rows to reach
    target_rev revolutions (whole rows, rounded up, unless the target is within the rows' rounding to
    whole steps of a row: that row)."""

    def __init__(self, p, target_rev):
        self.dt, self.omega = p["dt"], p["omega"]
        self.period = study.revolution_period(p)
        self.iter_per_row = max(1, int(round(self.period / (p["timeseries_per_rev"] * p["dt"]))))
        self.rows_per_snap = max(1, int(round(p["timeseries_per_rev"] / p["snapshots_per_rev"])))
        self.dt_row = self.iter_per_row * p["dt"]
        # rows to the target, whole rows rounded up; but a target that the rows miss only by the rounding
        # of a row to whole steps (at most half a step a row) ends at that row, not one past it
        exact = target_rev * self.period / self.dt_row
        slack = math.ceil(exact) * 0.5 / self.iter_per_row + 1e-9
        self.n_rows_target = max(1, int(round(exact)) if abs(exact - round(exact)) <= slack else int(math.ceil(exact)))

    def t(self, steps):
        return steps * self.dt

    def rev(self, steps):
        return study.revolutions(self.omega, self.t(steps))

    def target_rev(self):
        """The revolution the schedule runs to (the end of its last output row)."""
        return study.revolutions(self.omega, self.n_rows_target * self.dt_row)


def new_meta(name, chain, p, seed, yade_version, git_commit, n_small, n_large, solid_volume, schedule):
    """meta.json of a run that starts now: settling, nothing written yet."""
    return {
        "study": name, "study_files": chain, "params": p, "seed": seed,
        "yade_version": yade_version, "git_commit": git_commit,
        "n_small": n_small, "n_large": n_large,
        "solid_volume_m3": solid_volume,
        "fill_fraction_dense": solid_volume / p["dense_packing_fraction"] / study.drum_volume(p),
        "started": now(), "finished": None, "state": SETTLING, "revolutions_done": 0.0,
        "target_rev": schedule.target_rev(),
        "energy_closure": None, "output": {"rows_per_rev": p["timeseries_per_rev"], "dt_row_s": schedule.dt_row,
                                           "rows_per_snapshot": schedule.rows_per_snap},
        "produced_by": "yade_scripts/run_study.py", "sessions": [],
    }


# keys of a session that may change from one segment of a run to the next, and are noted when they do
NOTED_CHANGES = ("contact_engine", "law_sha256")


def new_session(p, from_rev, target_rev, git_commit, law_sha256, threads, build=None):
    """The record of the segment of the run that starts now (build: the plugin's target, compiler
    flags and the CPU, run_study.plugin_build())."""
    return {"started": now(), "from_rev": from_rev, "contact_engine": p["contact_engine"], "target_rev": target_rev,
            "git_commit": git_commit, "law_sha256": law_sha256, "threads": threads, "build": build}


def changes_since(previous, session):
    """The NOTED_CHANGES keys whose value differs from the previous session's (none for the first)."""
    return [k for k in NOTED_CHANGES if previous and previous.get(k) != session[k]]


def thinned_problem(ranges, written):
    """What is wrong with meta.json's thinned_snapshots (analysis.thin's [first, last] ranges), or None;
    checked before any range is expanded (a range [0, 3e9] is refused, not built)."""
    if ranges is None:
        return None
    if not isinstance(ranges, list):
        return f"= {str(ranges)[:60]}: must be a list of [first, last] snapshot numbers"
    limit = written if isinstance(written, int) else None
    for r in ranges:
        if not (isinstance(r, list) and len(r) == 2 and all(type(k) is int for k in r) and 0 <= r[0] <= r[1]):
            return f"holds {str(r)[:40]}: each must be [first, last], whole numbers, 0 <= first <= last"
        if limit is not None and r[1] >= limit:
            return f"holds {r}: past the {limit} snapshots the run has written"
    return None


def thinned_snapshots(meta):
    """The snapshot numbers analysis.thin removed from the folder (meta.json "thinned_snapshots":
    [first, last] ranges, checked by thinned_problem first)."""
    return {k for first, last in meta.get("thinned_snapshots") or () for k in range(first, last + 1)}
