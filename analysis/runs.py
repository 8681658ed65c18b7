"""Reading a run folder for the analysis: meta, rows, snapshots, each checked, with errors that
name the file. The folder's layout and file names are the contract's (yade_scripts/layout.py).
"""
import errno
import functools
import glob
import os
import zipfile

import numpy as np
import pandas as pd

from yade_scripts import layout, run_control, run_meta, runlock


def run_dirs(study, results=layout.RESULTS, seed=None):
    """Run folders of a study (sorted by seed), or the folder itself if `study` is a run folder."""
    if layout.is_run_dir(study):
        return [study]
    if seed is not None:
        d = layout.run_dir(results, study, seed)
        return [d] if layout.is_run_dir(d) else []
    base = os.path.join(results, study)
    dirs = [os.path.join(base, n) for n in (os.listdir(base) if os.path.isdir(base) else [])]
    dirs = [d for d in dirs if layout.seed_of(d) is not None and layout.is_run_dir(d)]
    return sorted(dirs, key=layout.seed_of)


def no_runs(study, results=layout.RESULTS, seed=None):
    """What a command says when run_dirs(study, results, seed) finds nothing: the one message of
    report, vtk and load, for a run folder's path and a study's name alike; a study that has runs,
    but not of that seed, gets its seeds."""
    others = run_dirs(study, results) if seed is not None else []  # its runs of every seed
    if others:
        seeds = ", ".join(str(layout.seed_of(d)) for d in others)
        return f"{study}: no run of seed {seed} under {results} (its seeds there: {seeds})"
    return (f"{study}: not a run folder (no {layout.META}) and no runs of such a study"
            + (f" with seed {seed}" if seed is not None else "") + f" under {results}" + did_you_mean(study, results))


def results_folder(results, then=""):
    """Check the --results folder a command reads its runs from: RunDataError (exit 2 through cli)
    when there is no such folder, ended by `then`: what was therefore not done."""
    if not os.path.isdir(results):
        raise RunDataError(f"--results {results}: no such folder" + (f"; {then}" if then else ""))


def studies_with_runs(results=layout.RESULTS):
    """The studies that have run folders under results, by name."""
    names = os.listdir(results) if os.path.isdir(results) else []
    return sorted(n for n in names if run_dirs(n, results))


def did_you_mean(name, results=layout.RESULTS):
    """' (did you mean 'x'? ...)' for a study name (or a run folder's path) with no runs: the nearest
    study that has runs under results, and the list of them; '' when there are none."""
    import difflib

    have = studies_with_runs(results)
    if not have:
        return ""
    path = os.path.normpath(name)
    study = os.path.basename(os.path.dirname(path) if layout.seed_of(path) is not None else path)  # …/study/seedK
    close = difflib.get_close_matches(study, have, n=1)
    known = f"the studies with runs there: {', '.join(have)}"
    return f" (did you mean '{close[0]}'? {known})" if close else f" ({known})"


class RunDataError(ValueError):
    """A file of a run folder that the analysis cannot use (unreadable, cut short, NaN positions);
    the message names the file and what is wrong. The command-line tools exit 2 on it."""


# the errors of a file that cannot be written (a read-only folder or file system, no permission, a
# full disk) and the exit code a command gives for them (run_study.py's "write error" and "disk full")
WRITE_ERRNOS = (errno.EROFS, errno.EACCES, errno.EPERM, errno.ENOSPC, errno.EDQUOT)
WRITE_ERROR_EXIT = 5


def cli(prog, main):
    """Run a command-line main(); a RunDataError ends it with its message and exit 2, a file it cannot
    write (read-only, no permission, a full disk: WRITE_ERRNOS) with the file and why and exit 5; no
    traceback. Every write is atomic (layout.atomic_write): what was there before is as it was. Its
    output may be cut short by its reader (`| head`): the command then goes on quietly."""
    import sys

    run_control.quiet_when_closed()
    try:
        return main()
    except RunDataError as e:
        print(f"{prog}: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        if e.errno not in WRITE_ERRNOS:
            raise
        print(f"{prog}: cannot write {e.filename or 'a file'} ({e.strerror}); the files already there are as they "
              "were", file=sys.stderr)
        return WRITE_ERROR_EXIT


def check_out(path, folder=False):
    """Before a command works for minutes: the file (folder=True: the folder) it will write at `path`
    can be had. RunDataError (exit 2) for a path that is the other kind or lies under a file; the
    OSError of a write (exit 5) where the nearest folder there cannot be written: a temporary file
    (layout.temp_path) made and removed there tells, whoever runs it. Leaves nothing."""
    path = os.path.abspath(path)
    if os.path.exists(path) and os.path.isdir(path) != folder:
        raise RunDataError(f"{path}: {'not a folder' if folder else 'a folder, not a file'}; nothing was written")
    up = os.path.dirname(path)
    while not os.path.exists(up):
        up = os.path.dirname(up)
    if not os.path.isdir(up):
        raise RunDataError(f"{path}: {up} is a file, not a folder; nothing was written")
    probe = layout.temp_path(os.path.join(up, ".write-probe"))
    try:
        os.close(os.open(probe, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600))
    except OSError as e:
        if e.errno in WRITE_ERRNOS:
            raise OSError(e.errno, e.strerror + ("" if up == os.path.dirname(path) else f" in {up}"), path) from None
        raise RunDataError(f"{path}: nothing can be written in {up} ({e.strerror}); nothing was written") from None
    os.remove(probe)


def not_while_thinning(run_dir):
    """RunDataError when another process's `thin` holds the folder (it deletes snapshots as it goes):
    the analysis, vtk and the report wait for it to end rather than read a folder in change. A
    run's lock (a live run) does not stop them."""
    holder = runlock.lock_holder(run_dir)
    if holder and holder.get("by") == "thin" and holder.get("pid") != os.getpid():
        raise RunDataError(f"{run_dir}: thin (pid {holder.get('pid', '?')}) is working on it; run this again when it "
                           "is done (nothing was written)")


def load_meta(run_dir, keys=(), params=()):
    """meta.json, checked (run_meta.load_meta: its fields' kinds, the params against the study
    schema, the snapshot counts, the `keys` and `params` asked for there); RunDataError naming the
    file otherwise."""
    try:
        return run_meta.load_meta(run_dir, keys, params)
    except run_meta.MetaError as e:
        raise RunDataError(str(e)) from None


def read_csv(path, required=(), finite=()):
    """A CSV table of a run folder, checked: readable, not empty, the `required` columns there, every
    cell a number (or empty), none empty or NaN in the `finite` columns; RunDataError naming the
    file, the column and the row otherwise. Values round-trip exactly (float_precision). A last
    line without its newline (a row being written by a live run) is not read."""
    import io

    try:
        source = path
        with open(path, "rb") as f:
            size = f.seek(0, os.SEEK_END)
            if size and (f.seek(size - 1) or True) and f.read(1) != b"\n":  # a row being written
                f.seek(0)
                text = f.read()
                if b"\n" in text:  # read the complete lines only
                    source = io.BytesIO(text[:text.rfind(b"\n") + 1])
        table = pd.read_csv(source, float_precision="round_trip")
    except pd.errors.EmptyDataError:
        raise RunDataError(f"{path}: empty (not even a header)") from None
    except (pd.errors.ParserError, UnicodeDecodeError, ValueError) as e:
        raise RunDataError(f"{path}: not a CSV table ({type(e).__name__}: {str(e)[:80]})") from None
    missing = [c for c in required if c not in table.columns]
    if missing:
        raise RunDataError(f"{path}: no column {', '.join(missing)}")
    for c in table.columns:
        if table[c].dtype == object:
            bad = pd.to_numeric(table[c], errors="coerce").isna() & table[c].notna()
            if bad.any():
                k = int(np.flatnonzero(bad.to_numpy())[0])
                raise RunDataError(f"{path}: column {c}, row {k + 1}: {str(table[c].iloc[k])[:30]!r} is not a number")
    for c in finite:
        if c in table.columns and not np.isfinite(table[c].to_numpy(dtype=float)).all():
            k = int(np.flatnonzero(~np.isfinite(table[c].to_numpy(dtype=float)))[0])
            raise RunDataError(f"{path}: column {c}, row {k + 1}: empty or not finite "
                               f"({table[c].iloc[k]!r}); the analysis never averages such a cell in")
    return table


def load_timeseries(run_dir):
    """timeseries.csv, checked (read_csv): the contract's first columns there and finite in every
    row (layout.CORE_COLUMNS; the later ones may be empty in an older file's rows); an empty table
    when the run has written none yet."""
    path = os.path.join(run_dir, layout.TIMESERIES)
    if not os.path.exists(path):
        return pd.DataFrame()
    table = read_csv(path, required=layout.CORE_COLUMNS, finite=layout.CORE_COLUMNS)
    t = table["t"].to_numpy(dtype=float)
    back = np.flatnonzero(np.diff(t) <= 0)
    if len(back):  # the rows are summed as a trajectory (the energy balance): out of order they mean nothing
        k = int(back[0])
        raise RunDataError(f"{path}: row {k + 2} (t = {t[k + 1]!r} s) does not come after row {k + 1} (t = {t[k]!r} s): "
                           "the rows are out of order or repeated (edited by hand?); restore the file (e.g. from "
                           "git), nothing was written")
    return table


def load_table(run_dir, name):
    """A CSV table the analysis wrote in a run folder (name: a layout constant, e.g.
    layout.WALL_CONTACTS), checked (read_csv: keyed by a finite 'snapshot' where it has one), or an
    empty table when the run has none yet."""
    path = os.path.join(run_dir, name)
    return read_csv(path, finite=("snapshot",)) if os.path.exists(path) else pd.DataFrame()


def load_order_parameters(run_dir):
    """order_parameters.csv of a run (analysis.report writes it), or an empty table."""
    return load_table(run_dir, layout.ORDER_PARAMETERS)


def last_row_time(run_dir):
    """t [s] of the last complete row of timeseries.csv (read from the file's end), or None."""
    path = os.path.join(run_dir, layout.TIMESERIES)
    try:
        with open(path, "rb") as f:
            f.seek(0, os.SEEK_END)
            f.seek(max(0, f.tell() - 8192))
            lines = f.read().split(b"\n")
    except OSError:
        return None
    for line in reversed(lines[1:-1]):  # complete lines only (not the first: a header or a part line)
        try:
            return float(line.split(b",", 1)[0])
        except ValueError:
            return None
    return None


def snapshot_paths(run_dir):
    """The run's snapshot files, in their order (layout.snapshot_index)."""
    paths = glob.glob(os.path.join(run_dir, layout.SNAPSHOTS, "*"))
    return sorted((p for p in paths if layout.snapshot_index(p) is not None), key=layout.snapshot_index)


def snapshots_written(run_dir, meta=None):
    """How many snapshots the run has written (meta.json's snapshots_written; else one past the
    highest file on disk)."""
    meta = meta if meta is not None else load_meta(run_dir)
    if isinstance(meta.get("snapshots_written"), int):
        return meta["snapshots_written"]
    paths = snapshot_paths(run_dir)
    return layout.snapshot_index(paths[-1]) + 1 if paths else 0


def snapshot_problem(pos, species):
    """What makes positions and species unusable for the analysis, or None: not (N, 3) with
    N >= 1, species of another length, NaN or infinite positions, species other than 0 and 1."""
    pos, species = np.asarray(pos), np.asarray(species)
    if pos.ndim != 2 or pos.shape[1] != 3 or len(pos) == 0:
        return f"pos has shape {pos.shape}: needs (N, 3) with N >= 1"
    if species.shape != (len(pos),):
        return f"species has shape {species.shape}: needs ({len(pos)},)"
    if not np.isfinite(pos).all():
        return f"{int((~np.isfinite(pos)).any(axis=1).sum())} particle(s) with NaN or infinite positions"
    if not np.isin(species, (0, 1)).all():
        return f"species values {sorted(set(np.unique(species).tolist()) - {0, 1})}: only 0 (small) and 1 (large)"
    return None


def snapshot_time(path):
    """t [s] of a snapshot, reading only that array; RunDataError naming the file when it cannot."""
    try:
        with np.load(path) as s:
            return float(s["t"])
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as e:
        raise RunDataError(f"{path}: unreadable ({type(e).__name__}: {e})") from None


SNAPSHOT_REQUIRED = layout.SNAPSHOT_READ  # what the analysis reads of every snapshot (layout.py's contract)


def load_snapshot(path):
    """A snapshot's arrays; RunDataError naming the file when it cannot be read (cut short, not an
    npz, no pos/species/t) or its positions or species are unusable (snapshot_problem)."""
    if os.path.isfile(path) and not zipfile.is_zipfile(path):  # empty, cut before its directory, another file
        size = os.path.getsize(path)
        raise RunDataError(f"{path}: unreadable (not an npz file: {size} byte{'' if size == 1 else 's'}"
                           f"{', empty' if size == 0 else ''}; a snapshot cut short or overwritten)")
    try:
        with np.load(path) as s:
            snap = {k: s[k] for k in s.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
        raise RunDataError(f"{path}: unreadable ({type(e).__name__}: {e})") from None
    missing = [k for k in SNAPSHOT_REQUIRED if k not in snap]
    problem = f"no {', '.join(missing)}" if missing else snapshot_problem(snap["pos"], snap["species"])
    if not problem and snap["radius"].shape != snap["species"].shape:
        problem = f"radius has shape {snap['radius'].shape}: needs ({len(snap['pos'])},)"
    if not problem and not (np.isfinite(snap["radius"]) & (snap["radius"] > 0)).all():
        bad = snap["radius"][~(np.isfinite(snap["radius"]) & (snap["radius"] > 0))]
        problem = f"{len(bad)} radius value(s) not a finite number > 0 (e.g. {bad[0]!r})"
    if not problem and not all(np.shape(snap[k]) == () and np.isfinite(snap[k]) for k in ("t", "rev")):
        problem = "t and rev must be finite numbers"
    if problem:
        raise RunDataError(f"{path}: {problem}")
    return snap


def figures_dir(run_dir):
    d = os.path.join(run_dir, layout.FIGURES)
    os.makedirs(d, exist_ok=True)
    return d


def is_bidisperse(meta):
    """Both species in the bed (meta.json's counts; one missing: taken as there)."""
    return meta.get("n_small", 1) > 0 and meta.get("n_large", 1) > 0


class RunTables:
    """A run's tables, each read or built once on first use and then handed on: .meta, .params,
    .timeseries, .order_parameters, .dissipation and .power (energy.py), .bed_profiles,
    .wall_contacts, .repose_profile, .summary (its analysis.json: the analysis brings it up to
    date before; passed in), .timeline (timeline.run_timeline, or the one analysis.json holds)
    and .name ('study/seed<k>'). The report, the claims, the scale table and the figures read a
    run through one of these."""

    def __init__(self, run_dir, summary=None):
        if not layout.is_run_dir(run_dir):
            raise FileNotFoundError(f"{run_dir}: not a run folder (no {layout.META})")
        self.path = run_dir
        self.summary = summary or {}
        self._derived = {}

    @classmethod
    def of_tables(cls, name, meta, **tables):
        """A run made of tables already in memory (tests, synthetic runs): meta (with "params",
        "study", "state") and any of timeseries, order_parameters, dissipation, power,
        bed_profiles, wall_contacts, repose_profile, timeline; name 'study/seed<k>'."""
        run = cls.__new__(cls)
        run.path, run.summary, run._derived = name, tables.pop("summary", {}), {}
        run.__dict__.update(meta=meta, **tables)
        return run

    @classmethod
    def of_folder(cls, run_dir, summary, **tables):
        """A run folder's RunTables holding tables already built from it (report.analysed_run: the
        ones its analysis made), so that none of them is read again."""
        run = cls(run_dir, summary)
        run.__dict__.update(tables)  # the cached properties' values (functools.cached_property keeps them there)
        return run

    def derived(self, key, make):
        """What a judge derives from the run's tables (an oscillation fit of a window: 200 red-noise
        surrogates), made once by make() and handed to every judge that asks for the same key again
        (a judge that needs another's numbers, the scale table, a control's comparison)."""
        if key not in self._derived:
            self._derived[key] = make()
        return self._derived[key]

    @functools.cached_property
    def meta(self):
        return load_meta(self.path)

    @property
    def params(self):
        return self.meta.get("params") or {}

    @property
    def name(self):
        return f"{self.meta.get('study')}/{self.seed_name}"

    @property
    def seed_name(self):
        return os.path.basename(os.path.normpath(self.path))

    @property
    def revolutions_done(self):
        return float(self.meta.get("revolutions_done") or 0.0)

    @property
    def finished(self):
        """The run has reached the end it was run to (run_meta.has_ended: finished, or at target):
        the judges' verdicts on it are final."""
        return run_meta.has_ended(self.meta)

    @property
    def state(self):
        """The run's state, read as status and a batch task read it (run_meta.recorded_state)."""
        return run_meta.recorded_state(self.meta)

    @property
    def bidisperse(self):
        return is_bidisperse(self.meta)

    @property
    def periodic(self):
        """Periodic along the axis (no end walls), from the resolved study's boundary."""
        return self.params.get("boundary") == "periodic"

    @functools.cached_property
    def timeseries(self):
        return load_timeseries(self.path)

    @functools.cached_property
    def order_parameters(self):
        return load_order_parameters(self.path)

    @functools.cached_property
    def dissipation(self):
        from analysis import energy
        return energy.dissipation_table(self.timeseries) if len(self.timeseries) else pd.DataFrame()

    @functools.cached_property
    def power(self):
        from analysis import energy
        return energy.power_table(self.timeseries) if len(self.timeseries) else pd.DataFrame()

    @functools.cached_property
    def bed_profiles(self):
        return load_table(self.path, layout.BED_PROFILES)

    @functools.cached_property
    def wall_contacts(self):
        return load_table(self.path, layout.WALL_CONTACTS)

    @functools.cached_property
    def repose_profile(self):
        return load_table(self.path, layout.REPOSE_PROFILE)

    @functools.cached_property
    def timeline(self):
        from analysis import timeline
        if self.summary.get("timeline"):
            return self.summary["timeline"]
        op = self.order_parameters if self.bidisperse else pd.DataFrame()
        return timeline.run_timeline(op, self.dissipation, self.power, self.finished)


class Run(RunTables):
    """One run folder for a script of one's own (load_run): every table of RunTables as a pandas
    DataFrame (.meta, .timeseries, .order_parameters, .dissipation, .power, .bed_profiles,
    .wall_contacts, .repose_profile; empty when not written yet), .analysis (analysis.json as a
    dict: its keys, docs/analysis_json.md), .snapshots (the files, in order),
    .snapshot_numbers, .snapshot(k) (snapshot number k's arrays: pos, radius, species, t, rev, ...)
    and .path. Reads each file once, when first asked for."""

    def __init__(self, run_dir):
        super().__init__(run_dir)
        self.summary = self.analysis

    @functools.cached_property
    def analysis(self):
        return load_analysis(self.path) or {}

    @functools.cached_property
    def snapshots(self):
        return snapshot_paths(self.path)

    @property
    def snapshot_numbers(self):
        return [layout.snapshot_index(p) for p in self.snapshots]

    def snapshot(self, k):
        """Snapshot number k's arrays (load_snapshot: checked); KeyError naming the numbers there."""
        for p in self.snapshots:
            if layout.snapshot_index(p) == k:
                return load_snapshot(p)
        raise KeyError(f"{self.path}: no snapshot {k} (there are {len(self.snapshots)}: "
                       f"{self.snapshot_numbers[:5]}{' ...' if len(self.snapshots) > 5 else ''})")

    def __repr__(self):
        return (f"Run({self.path!r}: {self.meta.get('study')} seed {self.meta.get('seed')}, "
                f"{self.state} at rev {self.revolutions_done:.2f})")


def _names(v):
    return type(v) is list and all(type(x) is str for x in v)


# analysis.json's keys that say whether it is current (report.currency), each checked when there:
# key: (check, what the value must be)
ANALYSIS_FIELDS = {
    "analysis_version": (lambda v: type(v) is str, "a version string"),
    "inputs_sha256": (lambda v: type(v) is str, "a sha256 string"),
    "figures": (_names, "a list of file names"),
    "tables_sha256": (lambda v: type(v) is dict and all(type(x) is str for x in v.values()),
                      "a table of file name: sha256"),
}


def load_analysis(run_dir):
    """analysis.json of a run, checked (a table, its ANALYSIS_FIELDS of their kinds), or None when it
    has none yet; RunDataError naming the file and the key when it is not (the analysis makes it
    again)."""
    path = os.path.join(run_dir, layout.ANALYSIS)
    if not os.path.exists(path):
        return None
    try:
        summary = layout.read_json_table(path)
    except layout.NotATable as e:
        raise RunDataError(f"{e}; run ./run_all.sh analyse to make it again") from None
    problem = layout.kinds_problem(summary, ANALYSIS_FIELDS)
    if problem:
        raise RunDataError(f"{path}: {problem}; run ./run_all.sh analyse to make it again")
    return summary


def load_run(study_or_dir, seed=None, results=layout.RESULTS):
    """A run for a script of one's own (Run): a run folder, or a study's name and a seed (its first
    run when none is given) under `results`. From any folder, with the project on the path:

        PYTHONPATH=/path/to/drum-segregation /usr/bin/python3 my_script.py
        (or: ./run_all.sh python my_script.py)
    """
    dirs = run_dirs(study_or_dir, results, seed)
    if not dirs:
        raise FileNotFoundError(no_runs(study_or_dir, results, seed))
    return Run(dirs[0])
