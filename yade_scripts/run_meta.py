"""What a run folder's meta.json holds, and the run's clock: plain Python, no YADE.

- Schedule: the output schedule of a study (steps per timeseries row, rows per snapshot, rows
  up to a target revolution) and the time and revolution of a step count.
- new_meta(): meta.json of a fresh run (what produced it, the bed, the schedule); new_session():
  the record of one segment of the run (engine, code, from and to which revolution), and
  changes_since(): which of the keys that may change between segments did change.
"""
import datetime
import math
import os
import sys

from yade_scripts import layout, study


# meta.json's "state": what the run is doing, or where it stopped (README "Safety")
SETTLING = "settling"                        # placing or settling the bed (a process writes the folder)
PAUSED_SETTLING = "paused while settling"    # stopped on a request while settling: run again to go on
SETTLED = "settled"                          # settled, the rotation about to begin
ROTATING = "rotating"                        # rotating (a process writes the folder)
PAUSED = "paused"                            # stopped on a request (a signal, --max-minutes): run again to go on
AT_TARGET = "at target"                      # at the --revolutions it was run to, short of the study's revolutions
FINISHED = "finished"                        # at the study's revolutions and at the target it was run to
FAILED = "failed"                            # stopped by an error (failure, failure_kind say which)
LIVE_STATES = (SETTLING, ROTATING)           # the states of a folder that a process is writing
PAUSED_STATES = (PAUSED, PAUSED_SETTLING)    # stopped on a request, with a checkpoint: a batch task requeues these
NO_RUN_FOLDER = "no run folder"             # (folder_state) no meta.json there, or none that can be read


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


def study_rows(p):
    """The rows of the study's own revolutions (p["revolutions"]): a run that has them is finished."""
    return Schedule(p, p["revolutions"]).n_rows_target


def end_state(p, rows, schedule):
    """The state of a run stopped after `rows` rows, run to schedule's target: paused short of that
    target (a request stopped it: an extension past the study's revolutions too), else finished
    at or past the study's revolutions, at target short of them (--revolutions)."""
    if rows < schedule.n_rows_target:
        return PAUSED
    return FINISHED if rows >= study_rows(p) else AT_TARGET


def has_ended(meta):
    """The run has reached the end it was run to: the study's revolutions (finished), or the
    --revolutions it was run to short of them (at target). Its timeline and verdicts are final
    (a stage not there is 'not', not 'not yet') until it is run further; a paused run has not."""
    return recorded_state(meta) in (FINISHED, AT_TARGET)


def recorded_state(meta):
    """The state of a run as its meta.json records it, a stopped one read by the rule the run ends
    by (end_state) from its rows and target_rev, so that status, the reports and a batch task's
    requeue read one state: older code wrote "finished" at a --revolutions short of the study's
    (at target) and at an extension stopped before its target (paused). A meta.json without
    target_rev, rows or params keeps its word."""
    state = meta.get("state")
    p = meta.get("params")
    if state not in (FINISHED, AT_TARGET) or not isinstance(p, dict):
        return state
    try:
        rows = meta.get("rows_written")
        if rows is None:  # (older meta.json)
            rows = round(float(meta.get("revolutions_done") or 0) * float(p["timeseries_per_rev"]))
        target = meta.get("target_rev")
        schedule = Schedule(p, float(target) if target is not None else float(p["revolutions"]))
        if target is None and int(rows) < schedule.n_rows_target:  # no target recorded: the study's is not it
            return AT_TARGET
        return end_state(p, int(rows), schedule)
    except (KeyError, TypeError, ValueError, ZeroDivisionError, OverflowError):
        return state


def folder_state(path):
    """The state of the run folder path as its meta.json records it (recorded_state: as status and
    the reports read it), or NO_RUN_FOLDER (unreadable or missing)."""
    meta = layout.read_meta(path)
    if not meta or "state" not in meta:
        return NO_RUN_FOLDER
    return str(recorded_state(meta))


def new_meta(name, chain, p, seed, yade_version, git_commit, n_small, n_large, solid_volume, schedule):
    """meta.json of a run that starts now: settling, nothing written yet."""
    return {
        "study": name, "study_files": chain, "params": p, "seed": seed,
        "yade_version": yade_version, "git_commit": git_commit, "package_version": layout.package_version(),
        "n_small": n_small, "n_large": n_large,
        "solid_volume_m3": solid_volume,
        "fill_fraction_dense": solid_volume / p["dense_packing_fraction"] / study.drum_volume(p),
        "started": now(), "finished": None, "state": SETTLING, "revolutions_done": 0.0,
        "target_rev": schedule.target_rev(),
        "energy_closure": None, "output": {"rows_per_rev": p["timeseries_per_rev"], "dt_row_s": schedule.dt_row,
                                           "rows_per_snapshot": schedule.rows_per_snap},
        "produced_by": "yade_scripts/run_study.py", "sessions": [],
    }


# meta.json, key by key: docs/meta_json.md is made from these tables (python3 -m yade_scripts.run_meta --keys),
# and a test holds them against what a run writes (new_meta, new_session, run_record.Record, analysis.thin)
META_KEYS = {
    "study": "the study's name",
    "study_files": "the study files read: the one it extends (at the root of its extends chain) first, its own last",
    "params": "the resolved study: every key of study.SCHEMA with the value the run used",
    "seed": "the seed of the random placement",
    "yade_version": "the YADE version that ran it",
    "git_commit": "the commit of the package when the run began (each session's own: sessions)",
    "package_version": "the package's version (VERSION) when the run began (each session's own: sessions)",
    "n_small": "small spheres", "n_large": "large spheres",
    "solid_volume_m3": "the spheres' volume [m^3]",
    "fill_fraction_dense": "the fill: the spheres' volume over the dense packing fraction, over the drum's volume",
    "started": "when the run began (UTC)",
    "finished": "when it reached the study's revolutions (UTC), or null",
    "state": "what the run is doing or where it stopped: settling, paused while settling, settled, rotating, paused, "
             "at target, finished, failed (docs/safety.md)",
    "revolutions_done": "revolutions of the drum at the last checkpoint",
    "target_rev": "the revolution the run was last started towards (--revolutions, else the study's), to its whole "
                  "output rows",
    "energy_closure": "the relative error of the energy balance at the last checkpoint (work against dissipation "
                      "and the change of mechanical energy), or null",
    "output": "the schedule: rows_per_rev, dt_row_s (a row's interval [s]), rows_per_snapshot",
    "produced_by": "the script that wrote the folder",
    "sessions": "one record per segment of the run (SESSION_KEYS)",
    "settle_time_s": "the simulated time the bed settled for [s]",
    "settle_max_speed": "the largest sphere speed when the settling ended [m/s] (null while it goes on)",
    "rows_written": "timeseries.csv's rows at the last checkpoint",
    "snapshots_written": "snapshots written at the last checkpoint",
    "updated": "when meta.json was last written (UTC)",
    "failure": "why the run failed (state failed)",
    "failure_kind": "the kind of failure, a key of run_record.EXIT: not finite, disk full, write error",
    "thinned_snapshots": "the snapshots `thin` removed, as [first, last] ranges (the rows of the analysis keep them)",
}
SESSION_KEYS = {
    "started": "when the segment began (UTC)",
    "from_rev": "the revolution it resumed at",
    "target_rev": "the revolution it was run to",
    "contact_engine": "fused or interaction_loop (study key contact_engine)",
    "git_commit": "the package's commit ('-dirty': yade_scripts/ or studies/ had uncommitted changes)",
    "package_version": "the package's version (VERSION)",
    "law_sha256": "the hash of the contact law's C++ sources (a change is noted: changed)",
    "threads": "OpenMP threads",
    "build": "the plugin's build: target, compiler flags, CPU",
    "changed": "the keys of NOTED_CHANGES (contact_engine, law_sha256, threads) that differ from the segment before",
    "ended": "when it ended (UTC)",
    "to_rev": "the revolution it ended at",
    "wall_s": "its wall time [s]",
    "failed": "why it failed, if it did",
    "stopped": "how it stopped when not at its own end (after its last checkpoint)",
}


def meta_keys_markdown():
    """docs/meta_json.md: the reference of meta.json's keys, from META_KEYS and SESSION_KEYS."""
    lines = ["# meta.json", "", "What a run writes into its folder's meta.json, key by key (made from "
             "`yade_scripts/run_meta.py`'s META_KEYS and SESSION_KEYS by `python3 -m yade_scripts.run_meta --keys`; a "
             "test holds it against what a run writes). Read it with `analysis.runs.load_run(...).meta`.", ""]
    lines += layout.keys_table(META_KEYS)
    lines += ["", "## sessions", "", "Each segment of the run (from a start or a resume to a pause, a target, the end or a "
              "failure) appends one record:", ""]
    lines += layout.keys_table(SESSION_KEYS)
    return "\n".join(lines) + "\n"


# keys of a session that may change from one segment of a run to the next, and are noted when they do,
# with what the change means for the rows from there on
NOTED_CHANGES = {
    "contact_engine": "another contact law's geometry: the rows from here are that engine's",
    "law_sha256": "the law's sources changed: see the commit for whether the arithmetic did",
    "threads": "the forces are summed in an order that follows the thread count, so the rows from here differ in "
               "their last digits from a run that went on on the other count (and the chaotic bed parts from it "
               "over a few revolutions); the statistics do not change",
}


def new_session(p, from_rev, target_rev, git_commit, law_sha256, threads, build=None):
    """The record of the segment of the run that starts now (build: the plugin's target, compiler
    flags and the CPU, run_study.plugin_build())."""
    return {"started": now(), "from_rev": from_rev, "contact_engine": p["contact_engine"], "target_rev": target_rev,
            "git_commit": git_commit, "package_version": layout.package_version(), "law_sha256": law_sha256,
            "threads": threads, "build": build}


def changes_since(previous, session):
    """The NOTED_CHANGES keys whose value differs from the previous session's (none for the first)."""
    return [k for k in NOTED_CHANGES if previous and previous.get(k) != session[k]]


class MetaError(ValueError):
    """A run folder's meta.json that cannot be used; the message names the file and what is wrong."""


def _count(v):
    return type(v) is int and v >= 0


def _number(v):
    return type(v) in (int, float) and math.isfinite(v) and v >= 0


# meta.json's keys that the tools read, each checked by load_meta when it is there:
# key: (check, what the value must be). The params are checked against study.SCHEMA.
FIELDS = {
    "study": (lambda v: type(v) is str and v != "", "a study name"),
    "seed": (_count, "a whole number >= 0"),
    "state": (lambda v: type(v) is str, "a state (a string)"),
    "revolutions_done": (_number, "a finite number >= 0"),
    "target_rev": (lambda v: v is None or _number(v), "a finite number >= 0, or null"),
    "n_small": (_count, "a whole number >= 0"),
    "n_large": (_count, "a whole number >= 0"),
    "rows_written": (_count, "a whole number >= 0"),
    "settle_time_s": (lambda v: v is None or _number(v), "a finite number >= 0, or null"),
    "energy_closure": (lambda v: v is None or type(v) is dict, "a table, or null"),
    "sessions": (lambda v: type(v) is list and all(type(x) is dict for x in v), "a list of tables"),
    "params": (lambda v: type(v) is dict, "a table (the resolved study)"),
}
# what the analysis reads of a run's meta.json: a folder without one of these is refused
ANALYSIS_KEYS = ("study", "seed", "revolutions_done", "params")
ANALYSIS_PARAMS = ("D", "L", "omega", "dt", "boundary", "species", "radius_small", "radius_large",
                   "cylinder_segments", "cell_target", "timeseries_per_rev", "snapshots_per_rev")


def load_meta(run_dir, keys=(), params=()):
    """THE checked reader of a run folder's meta.json: a table; each of its FIELDS that is there of
    the right kind; each params key of study.SCHEMA of its type and range (study.value_problem);
    snapshots_written and thinned_snapshots consistent (written_problem, thinned_problem); the
    `keys` and `params` a caller needs there (the analysis: ANALYSIS_KEYS, ANALYSIS_PARAMS).
    MetaError naming the file, the key and the value otherwise; FileNotFoundError when there is none."""
    path = os.path.join(run_dir, layout.META)
    try:
        meta = layout.read_json_table(path)
    except layout.NotATable as e:
        raise MetaError(str(e)) from None
    problem = fields_problem(meta, keys, params)
    if problem:
        raise MetaError(f"{path}: {problem}")
    problem = written_problem(meta)
    if problem:
        raise MetaError(f"{path}: {problem}")
    problem = thinned_problem(meta.get("thinned_snapshots"), meta.get("snapshots_written"))
    if problem:
        raise MetaError(f"{path}: thinned_snapshots {problem}")
    return meta


def fields_problem(meta, keys=(), params=()):
    """What is wrong with meta.json's FIELDS and params (load_meta), or None."""
    problem = layout.kinds_problem(meta, FIELDS)
    if problem:
        return problem
    missing = [k for k in keys if k not in meta]
    if missing:
        return f"no {', '.join(repr(k) for k in missing)} (what the run is: rerun it, or restore its meta.json)"
    recorded = meta.get("params", {})
    for key, value in recorded.items():
        problem = study.value_problem(key, value) if key in study.SCHEMA else None
        if problem:
            return f"params: {problem}"
    missing = [k for k in params if k not in recorded]
    if missing:
        return (f"params: no {', '.join(repr(k) for k in missing)} (the resolved study the run was made with: "
                "restore its meta.json)")
    return None


def written_problem(meta):
    """What is wrong with meta.json's snapshots_written, or None: a whole number >= 0 and no more
    than the run's revolutions could have written (snapshots_per_rev a revolution, the snapshot of
    t = 0, a revolution's more), checked before any range of snapshot numbers is built from it."""
    written = meta.get("snapshots_written")
    if written is None:
        return None
    if type(written) is not int or written < 0:
        return f"snapshots_written = {str(written)[:40]}: must be a whole number >= 0"
    try:
        # (a revolution's snapshots of slack: a live run's meta.json may lag its last snapshot)
        most = (float(meta.get("revolutions_done") or 0) + 1) * float(meta["params"]["snapshots_per_rev"]) + 2
    except (KeyError, TypeError, ValueError):
        return None
    if written > most:
        return (f"snapshots_written = {written}: more than its {meta.get('revolutions_done')} revolutions can have "
                f"written ({int(most)} at most)")
    return None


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


def main(argv):
    """`--keys`: the reference of meta.json's keys (docs/meta_json.md); `state RESULTS STUDY SEED`:
    folder_state of a study's seed, for run_all.sh and the SLURM script (no shell line reads a
    meta.json)."""
    if argv == ["--keys"]:
        print(meta_keys_markdown(), end="")
        return 0
    if len(argv) == 4 and argv[0] == "state":
        print(folder_state(layout.run_dir(*argv[1:])))
        return 0
    print("usage: python3 -m yade_scripts.run_meta --keys | state RESULTS STUDY SEED", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
