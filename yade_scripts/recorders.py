"""Run folder I/O: meta.json, timeseries.csv, snapshots and checkpoints (YADE only for reading state).

Layout of ``results/<study>/seed<k>/`` (the data contract, see README):
- meta.json        resolved study, seed, versions, counts, state, revolutions done, energy closure
- timeseries.csv   one row per output interval: powers [W] averaged over the interval, energies [J] at its end
- snapshots/snap_NNNNNN.npz   pos, vel, radius, species (0 small, 1 large), t, rev
- settled.npz      the settled bed at the onset of rotation (t = 0)
- checkpoint.npz   latest complete state: particles, time, rows and snapshots written, cumulative energies

Everything is written to a temporary name and renamed, so a killed run leaves the last
complete file of each kind; on resume rows and snapshots after the checkpoint are dropped.
"""
import json
import math
import os

import numpy as np

CLASSES = ("ss", "sl", "ll", "sw", "lw")
WALL_WORK = {"power_cyl_small": "work_cyl_small", "power_cyl_large": "work_cyl_large",
             "power_end_small": "work_end_small", "power_end_large": "work_end_large"}
# the energies of the balance (work of the walls = dissipation + change of mechanical energy)
CUMULATIVE = [f"diss_{kind}_{c}" for c in CLASSES for kind in ("normal", "tangential")] + list(WALL_WORK.values())
# the end walls' part of the wall classes' dissipation (already inside diss_sw, diss_lw)
END_WALL_PARTS = [f"diss_{kind}_{c}_end" for c in ("sw", "lw") for kind in ("normal", "tangential")]
TRACKED = CUMULATIVE + END_WALL_PARTS
WALL_SPLIT = ["diss_sw_cyl", "diss_sw_end", "diss_lw_cyl", "diss_lw_end"]
# new columns go at the end: an older file keeps its columns in place and gains these (see Timeseries)
COLUMNS = (["t", "rev"] + [f"diss_{c}" for c in CLASSES] + list(WALL_WORK) + ["e_kin", "e_pot", "e_elastic"]
           + [f"diss_{kind}_{c}" for c in CLASSES for kind in ("normal", "tangential")]
           + ["diss_total", "power_total"] + WALL_SPLIT)


def atomic_write(path, write):
    """write(tmp) then rename over path; the file and its folder are fsynced, so after a crash of
    the node the path holds the old or the new content, complete."""
    tmp = path + ".part"
    try:
        write(tmp)
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError as e:  # e.g. a full disk: no partial file is left, and the error names the file
        if os.path.exists(tmp):
            os.remove(tmp)
        if e.filename is None:
            e.filename = path
        raise
    os.replace(tmp, path)
    fd = os.open(os.path.dirname(os.path.abspath(path)), os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _json_text(data):
    return json.dumps(data, indent=1, sort_keys=False) + "\n"


def _write_all(fd, data):
    """os.write until every byte of data is written (a short write goes on; an error raises)."""
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


def write_json(path, data):
    def w(tmp):
        with open(tmp, "w") as f:
            f.write(_json_text(data))
    atomic_write(path, w)


def write_json_in_place(path, data):
    """Overwrite an existing JSON file in place, in the blocks it already has: the last resort
    when the disk is too full for atomic_write's temporary file (not atomic: a crash during it can
    leave the file garbled)."""
    text = _json_text(data).encode()
    fd = os.open(path, os.O_WRONLY)
    try:
        _write_all(fd, text)
        os.ftruncate(fd, len(text))
        os.fsync(fd)
    finally:
        os.close(fd)


def save_npz(path, **arrays):
    """Compressed npz, made in memory and then written (a write error, e.g. a full disk, then
    leaves no half-closed archive behind: atomic_write removes the partial file)."""
    import io

    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)

    def w(tmp):
        with open(tmp, "wb") as f:
            f.write(buf.getbuffer())
    atomic_write(path, w)


def sphere_arrays(ids):
    """pos, vel, angVel (N,3) and mass (N,) of the given bodies, float64."""
    from yade import O

    n = len(ids)
    out = np.empty((n, 10))
    for k, i in enumerate(ids):
        s = O.bodies[i].state
        out[k, 0:3] = s.pos
        out[k, 3:6] = s.vel
        out[k, 6:9] = s.angVel
        out[k, 9] = s.mass
    return out[:, 0:3], out[:, 3:6], out[:, 6:9], out[:, 9]


def cumulative_energies():
    """The law's cumulative energies [J] from O.energy (0 for names not booked yet)."""
    from yade import O

    keys = set(O.energy.keys())
    return {name: (O.energy[name] if name in keys else 0.0) for name in TRACKED}


CONTACT_CLASSES = ("ss", "sl", "ll", "small_cylinder", "large_cylinder", "small_end", "large_end")


def contact_statistics(p):
    """Contacts at the last step, per class (CONTACT_CLASSES), and the spheres touching the
    cylinder and the end walls per species (small, large): the fused engine's counts; empty
    for the interaction_loop engine."""
    from yade import O

    if p["contact_engine"] != "fused":
        return {}
    e = O.engines[1]
    return {"contacts": np.array(e.contactCounts, dtype=np.int32),
            "spheres_on_cylinder": np.array(e.spheresOnWalls[:2], dtype=np.int32),
            "spheres_on_end_walls": np.array(e.spheresOnWalls[2:], dtype=np.int32)}


def zero_cumulative_energies():
    """Set the law's cumulative energies in O.energy to 0 (the onset of rotation)."""
    from yade import O

    for name in TRACKED:
        O.energy[name] = 0.0


def mechanical_energies(arrays, radius, gravity):
    """(e_kin, e_pot, e_elastic) [J] from sphere_arrays(): kinetic incl. rotation, gravity
    (z = 0 on the axis), springs."""
    from yade import O

    pos, vel, ang_vel, mass = arrays
    inertia = 0.4 * mass * radius ** 2
    e_kin = 0.5 * float(np.sum(mass * np.sum(vel ** 2, axis=1)) + np.sum(inertia * np.sum(ang_vel ** 2, axis=1)))
    e_pot = gravity * float(np.sum(mass * pos[:, 2]))
    e_el = O.energy["elastic"] if "elastic" in set(O.energy.keys()) else 0.0
    return e_kin, e_pot, e_el


class Timeseries:
    """Append-only CSV with one row per output interval; can be cut back to a checkpoint."""

    def __init__(self, path):
        self.path = path
        if not os.path.exists(path):
            with open(path, "w") as f:
                f.write(",".join(COLUMNS) + "\n")
            return
        with open(path) as f:
            lines = f.readlines()
        header = lines[0].rstrip("\n").split(",")
        if header != COLUMNS[:len(header)]:
            raise RuntimeError(f"{path}: its columns {header} are not a start of {COLUMNS}")
        if len(header) < len(COLUMNS):  # written before newer columns existed: they are empty in its rows
            pad = "," * (len(COLUMNS) - len(header))
            atomic_write(path, lambda tmp: open(tmp, "w").writelines(
                [",".join(COLUMNS) + "\n"] + [ln.rstrip("\n") + pad + "\n" for ln in lines[1:]]))

    @staticmethod
    def misfits(path, n_rows):
        """Why the file cannot continue after row n_rows: missing (when rows are due), a header that
        is not a start of COLUMNS, fewer than n_rows complete rows (a line cut short, or with another
        number of fields). [] when it can; lines after row n_rows are not looked at."""
        name = os.path.basename(path)
        if not os.path.exists(path):
            return [f"{name} is missing (the checkpoint follows {n_rows} rows)"] if n_rows > 0 else []
        with open(path) as f:
            header = f.readline()
            columns = header.rstrip("\n").split(",")
            if not header.endswith("\n") or columns != COLUMNS[:len(columns)] or len(columns) < 2:
                return [f"{name}: its header {header.strip()[:80]!r} is not a start of the contract's columns"]
            for k in range(1, n_rows + 1):
                line = f.readline()
                if not line.endswith("\n") or line.count(",") != len(columns) - 1:
                    what = "missing" if not line else "cut short" if not line.endswith("\n") else \
                        f"of {line.count(',') + 1} fields, not {len(columns)}"
                    return [f"{name}: row {k} (line {k + 1}) is {what}; the checkpoint follows {n_rows} rows"]
        return []

    def truncate(self, n_rows):
        with open(self.path) as f:
            lines = f.readlines()
        if len(lines) - 1 < n_rows:
            raise RuntimeError(f"{self.path} has {len(lines) - 1} rows, the checkpoint expects {n_rows}")
        if len(lines) - 1 > n_rows:
            atomic_write(self.path, lambda tmp: open(tmp, "w").writelines(lines[: n_rows + 1]))

    def append(self, row):
        """Add a row; if it cannot be written whole (a full disk), the file is cut back to where it was."""
        line = (",".join(f"{row[c]:.17g}" if c in ("t", "rev") else f"{row[c]:.10g}" for c in COLUMNS) + "\n").encode()
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)
        try:
            end = os.fstat(fd).st_size
            try:
                _write_all(fd, line)
                os.fsync(fd)
            except OSError as e:
                os.ftruncate(fd, end)
                if e.filename is None:
                    e.filename = self.path
                raise
        finally:
            os.close(fd)


def make_row(t, omega, dt_row, cum_now, cum_before, mech):
    """One timeseries row from cumulative energies at the ends of an interval of length dt_row."""
    d = {k: (cum_now[k] - cum_before[k]) / dt_row for k in TRACKED}  # NaN where cum_before is (not measured)
    row = {"t": t, "rev": omega * t / (2 * math.pi)}
    for c in CLASSES:
        row[f"diss_normal_{c}"] = d[f"diss_normal_{c}"]
        row[f"diss_tangential_{c}"] = d[f"diss_tangential_{c}"]
        row[f"diss_{c}"] = d[f"diss_normal_{c}"] + d[f"diss_tangential_{c}"]
    for col, name in WALL_WORK.items():
        row[col] = d[name]
    for c in ("sw", "lw"):
        row[f"diss_{c}_end"] = d[f"diss_normal_{c}_end"] + d[f"diss_tangential_{c}_end"]
        row[f"diss_{c}_cyl"] = row[f"diss_{c}"] - row[f"diss_{c}_end"]
    row["diss_total"] = sum(row[f"diss_{c}"] for c in CLASSES)
    row["power_total"] = sum(row[col] for col in WALL_WORK)
    row["e_kin"], row["e_pot"], row["e_elastic"] = mech
    return row


def energy_closure(cum, mech_now, mech_start):
    """Energy balance since the onset of rotation: work of the walls = dissipation + change of E_mech."""
    work = sum(cum[n] for n in WALL_WORK.values())
    diss = sum(cum[n] for n in CUMULATIVE if n.startswith("diss_"))
    delta = sum(mech_now) - sum(mech_start)
    residual = work - diss - delta
    scale = max(abs(work), abs(diss), 1e-300)
    return {"work_walls_J": work, "dissipation_J": diss, "delta_mechanical_J": delta,
            "residual_J": residual, "relative_error": residual / scale}
