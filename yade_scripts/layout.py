"""The contract between the simulation and the analysis: what a run folder holds and what its
columns and energies are called. Plain Python (numpy for npz only); the YADE scripts, the
analysis, the benchmarks, the SLURM script and run_all.sh all ask this module, and nothing else
spells a file name or an energy name (tests/test_layout.py holds the plugins' names against it).

    results/<study>/seed<k>/                    run_dir(results, study, seed)
      meta.json            resolved study, seed, versions, counts, state, revolutions, energy closure
                           (its keys: run_meta.META_KEYS and SESSION_KEYS, docs/meta_json.md)
      timeseries.csv       one row per output interval (COLUMNS): powers [W] averaged over the
                           interval, energies [J] at its end
      snapshots/snap_NNNNNN.npz   pos, vel, ang_vel, radius, species (0 small, 1 large), t, rev,
                           contacts (a thinned folder's are compact: no vel, ang_vel)
      settled.npz          the settled bed at the onset of rotation (t = 0)
      settling.npz         a bed still settling (a run paused while settling)
      checkpoint.npz       latest complete state; checkpoint.prev.npz the one before it
      run.lock             held (flock) by the process writing the folder
      -- written by the analysis (analysis.report) --
      order_parameters.csv, analysis.json, bed_profiles.csv, wall_contacts.csv,
      repose_profile.csv, dissipation_smoothed.csv, power_smoothed.csv, figures/*.png

Everything is written to a temporary name and renamed (atomic_write), so a killed run leaves
the last complete file of each kind.
"""
import collections
import io
import json
import os
import re
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RESULTS = os.path.join(ROOT, "results")
MAX_THREADS = 256  # OpenMP threads (or seeds at once) a run or a batch task may ask for
VERSION_FILE = os.path.join(ROOT, "VERSION")  # the package's version (CHANGELOG.md, CITATION.cff, meta.json)


def in_project(path):
    """Whether path (relative to the working folder, or absolute) lies in this project: by whole folder
    names, so a neighbouring folder whose name begins like the project's is not in it."""
    return os.path.commonpath([os.path.abspath(path), ROOT]) == ROOT


def package_version():
    """The package's version (VERSION), or 'unknown' when the file cannot be read."""
    try:
        with open(VERSION_FILE) as f:
            return f.read().strip() or "unknown"
    except OSError:
        return "unknown"

# --- the run folder ---------------------------------------------------------------------------
# written by the simulation
META = "meta.json"
TIMESERIES = "timeseries.csv"
SNAPSHOTS = "snapshots"
SETTLED = "settled.npz"
SETTLING = "settling.npz"
CHECKPOINT = "checkpoint.npz"
PREV_CHECKPOINT = "checkpoint.prev.npz"
LOCK = "run.lock"
# written by the analysis
ORDER_PARAMETERS = "order_parameters.csv"
ANALYSIS = "analysis.json"
ANALYSIS_PENDING = "analysis.pending.json"  # the snapshot tables' hashes an analysis under way has written
BED_PROFILES = "bed_profiles.csv"
WALL_CONTACTS = "wall_contacts.csv"
REPOSE_PROFILE = "repose_profile.csv"
DISSIPATION_SMOOTHED = "dissipation_smoothed.csv"
POWER_SMOOTHED = "power_smoothed.csv"
FIGURES = "figures"
SEED_PREFIX = "seed"


def run_dir(results, study, seed):
    """The folder of one run: <results>/<study>/seed<seed>."""
    return os.path.join(results, study, f"{SEED_PREFIX}{seed}")


def seed_of(path):
    """The seed of a run folder named by run_dir (…/seed<k>), or None."""
    name = os.path.basename(os.path.normpath(path))
    rest = name[len(SEED_PREFIX):]
    return int(rest) if name.startswith(SEED_PREFIX) and rest.isdigit() else None


def is_run_dir(path):
    return os.path.exists(os.path.join(path, META))


def snapshot_name(k):
    """The file of snapshot number k, inside SNAPSHOTS: snap_NNNNNN.npz."""
    return f"snap_{k:06d}.npz"


# a snapshot's arrays besides these two are what the analysis reads again (positions, radii, species,
# t, rev, the contact statistics); a compact snapshot (analysis.thin) is one without them: ~11 B a
# particle instead of ~34
SNAPSHOT_DYNAMICS = ("vel", "ang_vel")
# a snapshot's arrays: those every snapshot has (what the analysis reads: SNAPSHOT_READ), the
# dynamics, and the fused engine's contact statistics (contact counts per CONTACT_CLASSES, spheres
# on the cylinder and on the end walls per species)
SNAPSHOT_READ = ("pos", "radius", "species", "t", "rev")
CONTACT_STATISTICS = ("contacts", "spheres_on_cylinder", "spheres_on_end_walls")
SNAPSHOT_ARRAYS = SNAPSHOT_READ + SNAPSHOT_DYNAMICS + CONTACT_STATISTICS
# what a state the run resumes from must hold (checkpoint.npz, checkpoint.prev.npz, settled.npz;
# besides these: t, rev, the engine's order and the row's start energies)
CHECKPOINT_KEYS = ("pos", "vel", "ang_vel", "radius", "species", "steps", "rows", "snaps", "energy_names",
                   "energy_values", "mech_start")


def snapshot_index(path):
    """The number of a snapshot file (snap_NNNNNN.npz): its place in the run's sequence, which a
    thinned folder (analysis.thin) no longer holds in full; None for another file."""
    name = os.path.basename(path)
    digits = name[5:11]
    ok = name.startswith("snap_") and name.endswith(".npz") and len(name) == 15 and digits.isdigit()
    return int(digits) if ok else None


# --- the names of energies, contacts and columns ----------------------------------------------
# collision classes of the dissipation: small-small, small-large, large-large, small-wall, large-wall
ENERGY_CLASSES = ("ss", "sl", "ll", "sw", "lw")
WALL_CLASSES = ("sw", "lw")
WALLS = ("cyl", "end")
DISSIPATION_KINDS = ("normal", "tangential")
# the species by their number in a snapshot's "species" (0 small, 1 large), and the wall class of each
SPECIES = ("small", "large")
SPECIES_OF_WALL_CLASS = dict(zip(WALL_CLASSES, SPECIES))
ELASTIC = "elastic"


def power_name(wall, species):
    """power_<cyl|end>_<small|large>: the power [W] a wall kind delivers to a species (a timeseries column)."""
    return f"power_{wall}_{species}"


def work_name(wall, species):
    """work_<cyl|end>_<small|large>: the cumulative work of a wall kind on a species (an energy the law books)."""
    return f"work_{wall}_{species}"


def dissipation_name(kind, cls, wall=None):
    """diss_<normal|tangential>_<class>[_<wall>]: a cumulative dissipation booked by the law."""
    return f"diss_{kind}_{cls}" + (f"_{wall}" if wall else "")


def class_dissipation(cls):
    """diss_<class>: a class's dissipation [W], normal + tangential (a timeseries column)."""
    return f"diss_{cls}"


def wall_split(cls, wall):
    """diss_<sw|lw>_<cyl|end>: a wall class's dissipation [W] at one wall kind (a timeseries column)."""
    return f"diss_{cls}_{wall}"


# THE LAW'S ENERGY TERMS, one row each, in the order the plugins book them into O.energy (their
# energyNames: SchaeferLaw.hpp's table DRUM_SEGREGATION_ENERGY_TERMS; tests/test_layout.py holds
# the two tables together). Everything below that names, books, sums or balances an energy follows
# from these rows (docs/simulation.md, "Adding an energy term"):
#   name    what the plugins book into O.energy, cumulative [J] (the elastic energy: set every step)
#   role    DISSIPATED: a dissipation of the energy balance; DELIVERED: a wall's work on the bed;
#           STORED: the elastic energy, part of the bed's mechanical energy (the row's e_elastic);
#           PART: a part of a DISSIPATED term booked once more (outside the balance)
#   column  the timeseries column of its rate [W] (None: none of its own)
#   group   the timeseries column its rate is summed into (None: none)
DISSIPATED, DELIVERED, STORED, PART = "dissipated", "delivered", "stored", "part"
EnergyTerm = collections.namedtuple("EnergyTerm", "name role column group")
ENERGY_TERMS = (
    [EnergyTerm(dissipation_name(kind, c), DISSIPATED, dissipation_name(kind, c), class_dissipation(c))
     for c in ENERGY_CLASSES for kind in DISSIPATION_KINDS]
    + [EnergyTerm(work_name(wall, sp), DELIVERED, power_name(wall, sp), None) for wall in WALLS for sp in SPECIES]
    + [EnergyTerm(ELASTIC, STORED, None, None)]
    + [EnergyTerm(dissipation_name(kind, c, "end"), PART, None, wall_split(c, "end"))
       for c in WALL_CLASSES for kind in DISSIPATION_KINDS])


def terms(role):
    """The rows of ENERGY_TERMS of one role, in their order."""
    return [t for t in ENERGY_TERMS if t.role == role]


def _once(names):
    return list(dict.fromkeys(n for n in names if n))


# what both contact engines book into O.energy, in the plugins' order (their energyNames)
ENERGY_NAMES = [t.name for t in ENERGY_TERMS]
# the cumulative ones, which a run follows (O.energy and the checkpoint): all but the elastic energy
TRACKED = [t.name for t in ENERGY_TERMS if t.role != STORED]
DISSIPATION_CLASS_NAMES = [t.name for t in terms(DISSIPATED)]
# the energies of the balance (work of the walls = dissipation + change of mechanical energy)
CUMULATIVE = DISSIPATION_CLASS_NAMES + [t.name for t in terms(DELIVERED)]
# the end walls' part of the wall classes' dissipation (already inside diss_*_sw, diss_*_lw)
END_WALL_PARTS = [t.name for t in terms(PART)]
# the power a wall kind delivers to a species (a column), and its cumulative work (a term)
WALL_WORK = {t.column: t.name for t in terms(DELIVERED)}
# the columns the dissipated terms are summed into (one per collision class), in their order: what
# the total dissipation and the balance sum
DISSIPATION_GROUPS = _once(t.group for t in terms(DISSIPATED))
# the wall classes' dissipation at each wall kind: the end walls' from their parts, the cylinder's
# the class's less the end walls'
WALL_SPLIT = [wall_split(c, wall) for c in WALL_CLASSES for wall in WALLS]
# the fused engine's contact counts (contactCounts, and a snapshot's "contacts"), in its order
CONTACT_CLASSES = ("ss", "sl", "ll", "small_cylinder", "large_cylinder", "small_end", "large_end")
# the derived energy columns, each spelled here only: the totals a row carries (recorders.make_row),
# and the sums the analysis makes of a run's columns (analysis/energy.py's tables)
DISS_TOTAL = "diss_total"            # all collision classes [W]
POWER_TOTAL = "power_total"          # delivered by every wall [W]
DISS_WALLS = "diss_walls"            # the particle-wall classes together [W]
POWER_CYLINDER = "power_cylinder"    # the cylinder's, both species [W]
POWER_END_WALLS = "power_end_walls"  # the end walls', both species [W]
# timeseries.csv; new columns go at the end: an older file keeps its columns in place and gains
# these (recorders.Timeseries)
# (the first columns are in every timeseries.csv ever written; those after them came later, and an
# older file's rows have them empty: only the first may never be NaN)
CORE_COLUMNS = (["t", "rev"] + [class_dissipation(c) for c in ENERGY_CLASSES] + list(WALL_WORK)
                + ["e_kin", "e_pot", "e_elastic"])
HISTORY_COLUMNS = CORE_COLUMNS + DISSIPATION_CLASS_NAMES + [DISS_TOTAL, POWER_TOTAL] + WALL_SPLIT


def columns_of(energy_terms):
    """A run's timeseries columns: those it has had (HISTORY_COLUMNS), in the order they came, then
    the columns and groups of any term added to the law since, in the terms' order."""
    return _once(HISTORY_COLUMNS + [c for t in energy_terms for c in (t.column, t.group)])


COLUMNS = columns_of(ENERGY_TERMS)


# --- writing ----------------------------------------------------------------------------------
# What each write of a run folder is, for the fault-injection hook below (and its test): the
# file kinds of the simulation, the analysis tables, and thin's deletions.
WRITE_KINDS = {META: "meta", SETTLING: "settling", SETTLED: "settled", CHECKPOINT: "checkpoint",
               TIMESERIES: "timeseries"}
FAULT_KINDS = ("meta", "settling", "settled", "snapshot", "header", "row", "timeseries", "checkpoint", "rotation",
               "table", "delete")
# A test hook, tests only: DRUM_SEGREGATION_FAULT="KIND:N:kill" kills this process (SIGKILL) at
# its N-th write of KIND (FAULT_KINDS), after the bytes are on disk and before the write is made
# final (an atomic_write's rename, the end of a row); "KIND:N:enospc" makes that write fail as a
# full disk does. Unset (always, outside the tests): one dictionary lookup per write.
FAULT_ENV = "DRUM_SEGREGATION_FAULT"
_faults_seen = {}


def write_kind(path):
    """The FAULT_KINDS entry of an atomic_write of path."""
    name = os.path.basename(path)
    return WRITE_KINDS.get(name) or ("snapshot" if snapshot_index(name) is not None else "table")


def fault_point(kind, path):
    """The fault-injection hook (FAULT_ENV): nothing unless the variable names this kind."""
    spec = os.environ.get(FAULT_ENV)
    if not spec:
        return
    want, n, mode = spec.split(":")
    if want != kind:
        return
    _faults_seen[kind] = _faults_seen.get(kind, 0) + 1
    if _faults_seen[kind] != int(n):
        return
    if mode == "kill":
        import signal
        os.kill(os.getpid(), signal.SIGKILL)
    import errno
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), path)


# a temporary file: <name>.<pid>-<random>.part beside its target, so that two writers of one
# file (two `analyse` of one folder) never share one, and one that a killed writer left is known
TEMP_SUFFIX = ".part"
_TEMP = re.compile(r"\.(\d+)-[0-9a-f]{8}\.part$")


def temp_path(path):
    return f"{path}.{os.getpid()}-{os.urandom(4).hex()}{TEMP_SUFFIX}"


def temp_target(name):
    """(the file a temporary name (temp_path) was written for, the writer's pid), or None."""
    m = _TEMP.search(name)
    return (name[:m.start()], int(m.group(1))) if m else None


def alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_temporaries(*folders):
    """Remove the temporary files and folders (temp_path: a vtk export writes a folder) in these
    folders whose writer is no longer running on this host (killed mid-write); a live writer's are
    left alone. Returns their names."""
    import shutil

    removed = []
    for folder in folders:
        for name in os.listdir(folder) if os.path.isdir(folder) else ():
            temp = temp_target(name)
            if temp is not None and temp[1] != os.getpid() and not alive(temp[1]):
                path = os.path.join(folder, name)
                shutil.rmtree(path) if os.path.isdir(path) and not os.path.islink(path) else os.remove(path)
                removed.append(name)
    return removed


def atomic_write(path, write, kind=None):
    """write(tmp) then rename over path; the file and its folder are fsynced, so after a crash of
    the node the path holds the old or the new content, complete. kind: write_kind(path) unless
    given (the fault-injection hook)."""
    atomic_write_all({path: write}, kind)


def atomic_write_all(writes, kind=None):
    """{path: write}: each write(tmp) to its own temporary file, fsynced, and only once every one is
    written are they renamed into place, one after the other (each folder fsynced). A failure while
    any is written (a full disk, a kill) leaves every path as it was, with no partial file, and the
    error names the file; files written together (claims.json and REPRODUCTION.md) then never
    disagree but for the instant of the renames. kind: as atomic_write's."""
    temps = {}
    try:
        for path, write in writes.items():
            tmp = temps[path] = temp_path(path)
            write(tmp)
            fd = os.open(tmp, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
            fault_point(kind or write_kind(path), path)
    except BaseException as e:
        for tmp in temps.values():
            if os.path.exists(tmp):
                os.remove(tmp)
        if isinstance(e, OSError) and e.filename is None:
            e.filename = path
        raise
    for path, tmp in temps.items():
        os.replace(tmp, path)
        fsync_folder(path)


def fsync_folder(path):
    """fsync the folder of path (a rename or a removal in it then survives a crash of the node)."""
    fd = os.open(os.path.dirname(os.path.abspath(path)), os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_csv(path, table):
    """A pandas table as CSV (no index), atomically."""
    atomic_write(path, lambda tmp: table.to_csv(tmp, index=False))


def text_writer(text):
    """A write(tmp) for atomic_write that puts text in tmp."""
    def write(tmp):
        with open(tmp, "w") as f:
            f.write(text)
    return write


def write_text(path, text, kind=None):
    atomic_write(path, text_writer(text), kind)


def write_texts(texts):
    """{path: text}, written together (atomic_write_all)."""
    atomic_write_all({path: text_writer(text) for path, text in texts.items()})


def json_text(data):
    """JSON as a run folder keeps it: indent 1, keys in their order, a final newline."""
    return json.dumps(data, indent=1, sort_keys=False) + "\n"


def write_all(fd, data):
    """os.write until every byte of data is written (a short write goes on; an error raises)."""
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


def write_json(path, data):
    write_text(path, json_text(data))


def write_json_in_place(path, data):
    """Overwrite an existing JSON file in place, in the blocks it already has: the last resort
    when the disk is too full for atomic_write's temporary file (not atomic: a crash during it can
    leave the file garbled)."""
    text = json_text(data).encode()
    fd = os.open(path, os.O_WRONLY)
    try:
        write_all(fd, text)
        os.ftruncate(fd, len(text))
        os.fsync(fd)
    finally:
        os.close(fd)


def save_npz(path, **arrays):
    """Compressed npz, made in memory and then written (a write error, e.g. a full disk, then
    leaves no half-closed archive behind: atomic_write removes the partial file)."""
    import numpy as np

    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)

    def w(tmp):
        with open(tmp, "wb") as f:
            f.write(buf.getbuffer())
    atomic_write(path, w)


def keys_table(keys):
    """Markdown lines of a reference of a file's keys ({key: what it holds}): docs/meta_json.md,
    docs/analysis_json.md."""
    return ["| key | what it holds |", "|---|---|"] + [f"| `{k}` | {v.replace('|', '/')} |" for k, v in keys.items()]


class NotATable(ValueError):
    """A JSON file of a run folder that does not hold a table; the message names the file."""


def read_json_table(path):
    """The one reader of a run folder's JSON files (meta.json, analysis.json, the pending record):
    the table (dict) it holds; NotATable naming the file when it is not valid JSON, nested too deep
    or not a table; OSError (a missing file among them) as open gives it."""
    with open(path) as f:
        try:
            data = json.load(f)
        except RecursionError:
            raise NotATable(f"{path}: nested too deep") from None
        except ValueError as e:
            raise NotATable(f"{path}: not valid JSON ({e})") from None
    if not isinstance(data, dict):
        raise NotATable(f"{path}: not a table (got {str(data)[:60]})")
    return data


def kinds_problem(table, fields):
    """The first of a JSON table's keys that is there and not of its kind, as "key = value: must be
    ...", or None: fields maps key: (check, what the value must be) (run_meta.FIELDS for meta.json,
    runs.ANALYSIS_FIELDS for analysis.json)."""
    for key, (check, meaning) in fields.items():
        if key in table and not check(table[key]):
            return f"{key} = {str(table[key])[:60]!r}: must be {meaning}"
    return None


def read_meta(path):
    """The meta.json of the run folder path as a dict, or None (missing, unreadable, not a table):
    for the lookups that only report (the checked reader is run_meta.load_meta)."""
    try:
        return read_json_table(os.path.join(path, META))
    except (OSError, NotATable):
        return None


def main(argv):
    """For run_all.sh, so that no shell line spells the folder's layout:
    `python3 -m yade_scripts.layout run-dir RESULTS STUDY SEED` prints run_dir (its state:
    `python3 -m yade_scripts.run_meta state ...`)."""
    if len(argv) == 4 and argv[0] == "run-dir":
        print(run_dir(*argv[1:]))
        return 0
    print("usage: python3 -m yade_scripts.layout run-dir RESULTS STUDY SEED", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
