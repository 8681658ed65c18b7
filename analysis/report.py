"""(Re)build the analysis of one run or of every run of a study, skipping what is up to date.

    /usr/bin/python3 -m analysis.report STUDY|RUN_DIR [--seed K] [--results DIR] [--force]

For each run folder it writes, beside the simulation's outputs:
- order_parameters.csv   phi_o, phi_r, phi_a per snapshot (appended as snapshots arrive)
                         and their quarter-revolution running means
- analysis.json          energy balance, dissipation drop, angle of repose, fast oscillations, the
                         run's timeline (analysis/timeline.py: the paper's stages where this run shows them)
- dissipation_smoothed.csv, power_smoothed.csv   quarter-revolution running means [W]
- repose_profile.csv     angle of repose per slice along the axis (mean over the last two revolutions)
- bed_profiles.csv       per snapshot: the angle of repose per slice, the fraction of large particles
                         per eighth of the length, and in 24 slices along the axis in the whole bed
                         (bed_large_k) and in its free-surface layer (surface_large_k) (rows keyed by
                         snapshot, as order_parameters.csv)
- wall_contacts.csv      per snapshot: contacts per class, spheres touching the cylinder and the end
                         walls per species, coordination (runs with the fused engine)
- figures/*.png          fig1 order parameters, fig2 bed views, fig5 dissipation, fig6 power,
                         angle-of-repose profile
Works on a run that is still going (partial data) and on finished runs.
"""
import argparse
import dataclasses
import datetime
import errno
import hashlib
import os
import sys

import numpy as np
import pandas as pd

from analysis import contacts, energy, figures, oscillations, repose, runs, timeline, verdicts
from analysis import windows
from analysis.verdicts import T
from analysis.order_parameters import (geometry_of, large_fraction_along_axis, large_fraction_by_eighth,
                                       last_revolution_summary, order_parameters)
from yade_scripts import layout, run_meta

# the figures an analysis.json of older code, without its "figures", is taken to have made
FIGURES = tuple(figures.RUN_FIGURES[k] for k in ("order_parameters", "bed_views", "dissipation", "power",
                                                 "repose_profile"))


def refuse_lost_rows(path, table, thinned, written):
    """RunDataError when a snapshot table that was there (path) lacks rows of snapshots thin deleted
    (thinned, below written): cut short with its analysis.json gone, it cannot be made again."""
    have = set(table["snapshot"].astype(int)) if len(table) and "snapshot" in table else set()
    lost = sorted(k for k in thinned if k < written and k not in have)
    if lost:
        raise runs.RunDataError(f"{path}: no rows of {len(lost)} snapshot(s) that thin deleted (e.g. {lost[0]}): cut "
                                "short, they cannot be made again; restore it (e.g. git checkout of the file), "
                                "nothing was written")


def update_order_parameters(run_dir, params, rebuild=False, written=None, thinned=()):
    """Order parameters of the snapshots in order_parameters.csv, keyed by snapshot (the file's
    number, and its time): rows whose snapshot has another time (regenerated after a resume) and
    everything after them, and rows at or past `written` (the snapshots the run has written; cut
    back by a resume), are recomputed or dropped; rows of snapshots that a thinned folder no longer
    holds are kept as they were computed (refused when some are missing: refuse_lost_rows).
    rebuild=True recomputes every snapshot on disk. Returns the table (run_tables writes it)."""
    path = os.path.join(run_dir, layout.ORDER_PARAMETERS)
    present = {layout.snapshot_index(p): p for p in runs.snapshot_paths(run_dir)}
    written = max(present, default=-1) + 1 if written is None else written
    old = runs.load_table(run_dir, layout.ORDER_PARAMETERS)
    if len(old) and "phi_o_random" not in old.columns:
        old = pd.DataFrame()  # made before the per-snapshot grids with wall layers: rebuild
    kept = []
    for _, row in (old.sort_values("snapshot").iterrows() if len(old) else ()):
        k = int(row["snapshot"])
        if k >= written:
            break
        if k in present:
            if rebuild:
                continue
            t_snap = runs.snapshot_time(present[k])
            if abs(float(row["t"]) - t_snap) > 1e-12 * max(1.0, abs(t_snap)):
                break  # regenerated: this row and the later ones are redone
        kept.append(row)
    old = pd.DataFrame(kept)
    done = set(old["snapshot"].astype(int)) if len(old) else set()
    geo = geometry_of(params)
    rows = []
    for k, sp in sorted(present.items()):
        if k in done or k >= written:
            continue
        s = runs.load_snapshot(sp)
        res = order_parameters(s["pos"], s["species"], params["D"], params["L"], params["cell_target"], geometry=geo)
        rows.append({"snapshot": k, "t": float(s["t"]), "rev": float(s["rev"]), **res})
    table = pd.concat([old.drop(columns=[c for c in old.columns if c.endswith("_smooth")]), pd.DataFrame(rows)],
                      ignore_index=True) if rows or len(old) else pd.DataFrame()
    if os.path.exists(path):
        refuse_lost_rows(path, table, thinned, written)
    if len(table):
        table["snapshot"] = table["snapshot"].astype(int)
        table = table.sort_values("snapshot").reset_index(drop=True)
        smooth = energy.running_mean(table, ["phi_o", "phi_r", "phi_a"], timeline.BLOCK_REV)
        for c in ("phi_o", "phi_r", "phi_a"):
            table[f"{c}_smooth"] = smooth[c]
    return table


def write_table(run_dir, name, table):
    """A snapshot table (SNAPSHOT_TABLES) written, its hash recorded first in the run folder's
    pending record (layout.ANALYSIS_PENDING, removed once analysis.json holds the hashes): an
    analysis stopped between its tables and analysis.json (a full disk, a kill) leaves tables the
    next analysis knows as its own, not as cut or edited (which a thinned folder would refuse)."""
    text = table.to_csv(index=False)
    pending_path = os.path.join(run_dir, layout.ANALYSIS_PENDING)
    pending = pending_hashes(run_dir)
    pending[name] = sha256_of([text.encode()])  # as file_sha256 gives the file's
    layout.write_json(pending_path, pending)
    layout.write_text(os.path.join(run_dir, name), text)


def pending_hashes(run_dir):
    """{table: sha256} of the pending record (write_table), {} when there is none or it is damaged."""
    try:
        data = layout.read_json_table(os.path.join(run_dir, layout.ANALYSIS_PENDING))
    except (OSError, layout.NotATable):
        return {}
    return {str(k): str(v) for k, v in data.items()}


def nearest_snapshot(snaps, k):
    """The number of the snapshot on disk nearest to k (snaps: {number: snapshot}; a thinned folder
    no longer holds every row's)."""
    return min(snaps, key=lambda j: (abs(j - k), j))


def update_snapshot_table(run_dir, name, snaps, written, row_of, fresh=False, thinned=()):
    """A table with a row per snapshot (row_of(snapshot) -> dict), keyed by snapshot number: rows of
    the snapshots on disk made from them, the rows of a thinned folder's deleted snapshots kept
    as they were (those at or past `written` dropped; none kept when fresh). snaps: {number: snapshot}."""
    path = os.path.join(run_dir, name)
    rows = pd.DataFrame([{"snapshot": k, **row_of(s)} for k, s in sorted(snaps.items())])
    if os.path.exists(path) and not fresh:
        old = runs.load_table(run_dir, name)
        if "snapshot" in old.columns:
            old = old[~old["snapshot"].isin(list(snaps)) & (old["snapshot"] < written)]
            rows = pd.concat([old, rows], ignore_index=True) if len(old) else rows
        refuse_lost_rows(path, rows, thinned, written)
    if len(rows):
        rows = rows.sort_values("snapshot").reset_index(drop=True)
    return rows


def bed_row(params):
    """row_of for bed_profiles.csv: the angle of repose per slice along the axis (repose.py) and the
    fraction of large particles per eighth of the length (what the snapshots' claims need)."""
    def row(s):
        out = {"rev": float(s["rev"])}
        prof = repose.repose_profile(s["pos"], s["radius"], params["L"])
        for k, r in prof.iterrows():
            out.update({f"y_{k}": r["y"], f"angle_deg_{k}": r["angle_deg"], f"angle_se_deg_{k}": r["angle_se_deg"],
                        f"points_{k}": r["points"]})
        for k, f in enumerate(large_fraction_by_eighth(s, params["L"])):
            out[f"large_fraction_{k}"] = f
        for layer in ("bed", "surface"):  # the space-time figure's slices
            fractions = large_fraction_along_axis(s, params["L"], layer=None if layer == "bed" else layer)
            out.update({f"{layer}_large_{k}": f for k, f in enumerate(fractions)})
        return out
    return row


def profiles_of(bed):
    """The per-slice repose profiles (DataFrames y, angle_deg, angle_se_deg, points) of the rows of
    bed_profiles.csv."""
    slices = sorted(int(c[2:]) for c in bed.columns if c.startswith("y_"))
    return [pd.DataFrame({"y": [r[f"y_{k}"] for k in slices], "angle_deg": [r[f"angle_deg_{k}"] for k in slices],
                          "angle_se_deg": [r[f"angle_se_deg_{k}"] for k in slices],
                          "points": [r[f"points_{k}"] for k in slices]}) for _, r in bed.iterrows()]


def repose_summary(bed, L, window_rev=None):
    """Mean angle-of-repose profile over the snapshots of the last window_rev revolutions (after
    rev 0.5), from the rows of bed_profiles.csv."""
    if not len(bed):
        return None, {}
    window_rev = window_rev or T("last_rev")
    last = float(bed["rev"].iloc[-1])
    chosen = bed[bed["rev"] >= max(0.5, last - window_rev)]
    chosen = chosen if len(chosen) else bed.iloc[-1:]
    profile = repose.mean_profile(profiles_of(chosen))
    window = {"from_rev": float(chosen["rev"].iloc[0]), "to_rev": float(chosen["rev"].iloc[-1]),
              "snapshots": len(chosen)}
    if not np.isfinite(profile["angle_deg"]).any():  # a bed too small or too young for a surface to fit
        return profile, {"end_minus_middle_deg": None, "uncertainty_deg": None, **window,
                         "why_none": repose.NO_FIT}
    diff, unc = repose.end_minus_middle(profile, L)
    return profile, {"end_minus_middle_deg": diff, "uncertainty_deg": unc, **window}


clean = verdicts.clean  # JSON-safe: NaN as None, numpy scalars as Python's


def code_of_analysis():
    """The files whose code an analysis of a run runs: this module and the project modules it
    imports, transitively (analysis.*, yade_scripts.layout), found by reading their imports.
    reproduction and compare, which only read the analyses, are not among them."""
    import ast

    def path_of(module):
        return os.path.join(layout.ROOT, *module.split(".")) + ".py"

    def imported(module):  # from analysis import x; from analysis.x import y; import analysis.x
        names = set()
        for node in ast.walk(ast.parse(open(path_of(module)).read())):
            if isinstance(node, ast.ImportFrom) and node.module:
                names |= {node.module} | {f"{node.module}.{a.name}" for a in node.names}
            elif isinstance(node, ast.Import):
                names |= {a.name for a in node.names}
        return {m for m in names if m.split(".")[0] in ("analysis", "yade_scripts") and os.path.exists(path_of(m))}

    seen, todo = set(), [__name__ if __name__ != "__main__" else "analysis.report"]
    while todo:
        module = todo.pop()
        if module not in seen:
            seen.add(module)
            todo += sorted(imported(module))
    return sorted(path_of(m) for m in seen)


def code_only(source):
    """A module's code without what does not run: its syntax tree (no comments, no layout) less the
    docstrings of the module, its classes and functions, as text."""
    import ast

    tree = ast.parse(source)
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            value = first.value if isinstance(first, ast.Expr) else None
            if isinstance(value, ast.Constant) and isinstance(value.value, str):
                node.body = node.body[1:]  # dumped, never compiled: an empty body is fine
    return ast.dump(tree)


def analysis_version():
    """Hash of the code an analysis runs (code_of_analysis: this module, the analysis modules it
    imports and the contract it reads the folder by, yade_scripts/layout.py), as code_only reads it:
    analyses made by other code are redone; a change to a comment, a docstring or the layout redoes
    none, nor does a change to a module that only reads them (reproduction)."""
    h = hashlib.sha256()
    for path in code_of_analysis():
        with open(path) as f:
            h.update(os.path.relpath(path, layout.ROOT).encode() + b"\0" + code_only(f.read()).encode())
    return h.hexdigest()[:16]


def inputs_digest(run_dir):
    """Hash of what the analysis of a run reads: meta.json, timeseries.csv and every snapshot
    (names and contents). An analysis is up to date when this and analysis_version() are what it
    recorded, whatever the files' times (a fresh clone's checkout changes nothing)."""
    h = hashlib.sha256()
    paths = [os.path.join(run_dir, layout.META), os.path.join(run_dir, layout.TIMESERIES)] + runs.snapshot_paths(run_dir)
    for path in paths:
        h.update(os.path.relpath(path, run_dir).encode() + b"\0")
        if os.path.exists(path):
            with open(path, "rb") as f:
                for block in iter(lambda: f.read(1 << 20), b""):
                    h.update(block)
        h.update(b"\0")
    return h.hexdigest()[:32]


# analysis.json, key by key: what analyse_run writes (docs/analysis_json.md is made from this
# table, `python3 -m analysis.report --keys`, and a test holds both against an analysis)
ANALYSIS_KEYS = {
    "run": "the run folder: relative to the project when inside it, else its absolute path",
    "study": "the study's name (meta.json)",
    "seed": "the seed",
    "state": "meta.json's state when analysed (run_meta: settling ... finished, at target, failed)",
    "revolutions_done": "revolutions the run had done",
    "energy_balance_timeseries": "work of the walls, dissipation, change of mechanical energy and relative error, "
                                 "summed from timeseries.csv's rows (energy.energy_balance)",
    "energy_closure_run": "the same balance as the run booked it (meta.json's energy_closure)",
    "dissipation_drop_mixed_start_to_last": "relative drop of the total dissipation from the mixed start (last_rev "
                                            "from the spin-up's end) to the last last_rev revolutions, -change of "
                                            "claims.windows.mixed_start_change (the claims' and compare's change)",
    "dissipation_mean_W": "mean dissipation [W] per collision class, the walls' split and the total, over the run",
    "repose": "end_minus_middle_deg and uncertainty_deg of the dynamic angle of repose over the last 2 rev "
              "(from_rev, to_rev, snapshots; why_none where no angle could be fitted)",
    "order_parameters": "phi_o, phi_r, phi_a (mean and more) over the last revolution, or why undefined "
                        "(one species)",
    "fast_oscillations": "periods of phi_a and phi_r (period_a/period_r: period_rev, p_value, significant), "
                         "their correlation and phase, amplitudes (oscillations.fast_oscillations)",
    "lost_snapshots": "snapshot numbers neither on disk nor thinned (damage): their rows are absent",
    "produced_by": "analysis/report.py",
    "analysis_version": "hash of the analysis code (code_of_analysis, comments and docstrings left out): another "
                        "hash redoes the analysis",
    "inputs_sha256": "hash of meta.json, timeseries.csv and every snapshot: another hash redoes it",
    "updated": "when (UTC)",
    "timeline": "the run's own timeline (timeline.run_timeline): end_rev, spin_up, relaxation (with its minimum "
                "and the rise again from it), radial, cycles (each with its rise and the quasi-plateau after it, to "
                "where phi_o and phi_a fall into the next common minimum), lowest, final; each stage a revolution and an uncertainty, or what it waits for",
    "wall_contacts": "fraction of each species on the cylinder and coordination, mean over the snapshots of the "
                     "mixed start and of the last last_rev revolutions (claims.windows.state_means; null where a "
                     "window has no snapshot, as in a thinned folder, or the two overlap; fused engine runs)",
    "figures": "the figures made (figures/)",
    "figure_snapshots": "the snapshot numbers each figure of a bed shows",
    "tables_sha256": "hashes of order_parameters.csv, bed_profiles.csv, wall_contacts.csv as written: a table "
                     "that differs is made again (or refused in a thinned folder)",
}


def analysis_keys_markdown():
    """docs/analysis_json.md: the reference of analysis.json's keys, from ANALYSIS_KEYS."""
    lines = ["# analysis.json", "", "What `./run_all.sh analyse` writes into each run folder's analysis.json, key by "
             "key (made from `analysis/report.py`'s ANALYSIS_KEYS by `python3 -m analysis.report --keys`; a test "
             "holds it against the code). Read it with `analysis.runs.load_run(...).analysis`.", ""]
    return "\n".join(lines + layout.keys_table(ANALYSIS_KEYS)) + "\n"


# the tables whose rows outlive the snapshots they were made from (a thinned folder keeps them): their
# hashes go into analysis.json, and a table that differs from what the analysis wrote is made again
SNAPSHOT_TABLES = (layout.ORDER_PARAMETERS, layout.BED_PROFILES, layout.WALL_CONTACTS)


SHA_DIGITS = 32  # hex digits of a hash analysis.json keeps


def sha256_of(blocks):
    """The hash of bytes given in blocks, as analysis.json keeps a hash."""
    h = hashlib.sha256()
    for block in blocks:
        h.update(block)
    return h.hexdigest()[:SHA_DIGITS]


def file_sha256(path):
    """The hash of a file as analysis.json keeps it (None when there is none)."""
    if not os.path.exists(path):
        return None
    with open(path, "rb") as f:
        return sha256_of(iter(lambda: f.read(1 << 20), b""))


def changed_tables(run_dir, previous, meta):
    """The SNAPSHOT_TABLES that differ from what the last analysis wrote (cut, edited, deleted):
    they are made again from the snapshots. In a thinned folder their rows of deleted snapshots
    cannot be: RunDataError, naming the file, nothing written."""
    recorded, pending = (previous or {}).get("tables_sha256") or {}, pending_hashes(run_dir)
    changed = [name for name in SNAPSHOT_TABLES if name in recorded
               and file_sha256(os.path.join(run_dir, name)) not in (recorded[name], pending.get(name))]
    if changed and meta.get("thinned_snapshots"):
        raise runs.RunDataError(f"{os.path.join(run_dir, changed[0])} differs from what the analysis wrote, and its "
                                "rows of the snapshots that thin deleted cannot be made again: restore it (e.g. "
                                "git checkout of the file); nothing was written")
    for name in changed:
        print(f"{run_dir}: {name} differs from what the analysis wrote (cut or edited): made again from the "
              "snapshots", flush=True)
    return changed


def analyse_run(run_dir, force=False, keep=None):
    """Bring a run's analysis up to date (only what is stale) and return its summary (analysis.json),
    in named steps: its currency (up to date: the summary as it is), its tables, its summary with
    the timeline, its figures, and analysis.json written last. keep: a dict that receives the
    tables this analysis built, by the names of runs.RunTables (meta, timeseries, order_parameters,
    dissipation, power, bed_profiles, wall_contacts, repose_profile), so that a caller hands them on
    instead of reading the files again; left empty when the analysis was up to date."""
    stale = currency(run_dir, force)
    if isinstance(stale, dict):  # up to date
        return stale
    t = run_tables(run_dir, stale)
    summary = run_summary(run_dir, stale, t)
    made, shown = run_figures(run_dir, stale, t, summary)
    summary.update(figures=sorted(made), figure_snapshots=shown,
                   tables_sha256={name: file_sha256(os.path.join(run_dir, name)) for name in SNAPSHOT_TABLES
                                  if os.path.exists(os.path.join(run_dir, name))})
    summary = clean(summary)  # as analysis.json keeps it: the next report, reading the file, sees the same numbers
    layout.write_json(os.path.join(run_dir, layout.ANALYSIS), summary)
    if os.path.exists(os.path.join(run_dir, layout.ANALYSIS_PENDING)):  # analysis.json holds the hashes now
        os.remove(os.path.join(run_dir, layout.ANALYSIS_PENDING))
    if keep is not None:
        keep.update(meta=stale.meta, timeseries=t.ts, order_parameters=t.op, dissipation=t.diss, power=t.power,
                    bed_profiles=t.bed, wall_contacts=t.walls, repose_profile=t.profile)
    print(f"{summary['run']}: analysed to rev {stale.meta.get('revolutions_done', 0):.2f} ({', '.join(made)})")
    return summary


@dataclasses.dataclass
class Stale:
    """What a run's analysis is made again from (currency): its meta.json, the analysis code's and
    the inputs' hashes, the tables that differ from what the analysis wrote, whether the code is
    the one that wrote the last analysis, the snapshots written."""
    meta: dict
    version: str
    inputs: str
    changed: list
    same_code: bool
    written: int
    force: bool

    @property
    def params(self):
        return self.meta["params"]

    @property
    def bidisperse(self):
        return runs.is_bidisperse(self.meta)


def currency(run_dir, force=False):
    """The run's analysis.json when it is up to date (the same code, inputs and tables, its figures
    there), else what the analysis is made again from (Stale). A damaged analysis.json is made
    again; a meta.json without params is refused."""
    runs.not_while_thinning(run_dir)
    meta = runs.load_meta(run_dir, run_meta.ANALYSIS_KEYS, run_meta.ANALYSIS_PARAMS)
    inputs = inputs_digest(run_dir)
    fig_dir = os.path.join(run_dir, layout.FIGURES)
    layout.remove_stale_temporaries(run_dir, fig_dir)  # a killed analysis's
    version = analysis_version()
    try:
        previous = runs.load_analysis(run_dir)
    except runs.RunDataError:  # the analysis's own output, damaged: made again
        print(f"{os.path.join(run_dir, layout.ANALYSIS)}: not an analysis (garbled or hand-made): the run is "
              "analysed afresh", file=sys.stderr)
        previous = None
    same_code = previous is not None and previous.get("analysis_version") == version
    changed = changed_tables(run_dir, previous, meta)
    interrupted = os.path.exists(os.path.join(run_dir, layout.ANALYSIS_PENDING))  # tables newer than analysis.json
    if not force and same_code and previous.get("inputs_sha256") == inputs and not changed and not interrupted:
        if all(os.path.exists(os.path.join(fig_dir, f)) for f in previous.get("figures", FIGURES)):
            print(f"{run_dir}: up to date")
            return previous
    return Stale(meta, version, inputs, changed, same_code, runs.snapshots_written(run_dir, meta), force)


@dataclasses.dataclass
class Tables:
    """A run's tables as its analysis builds them once (run_tables) and hands on: the order
    parameters, the timeseries, the snapshots on disk, the lost ones, the bed profiles, the wall
    contacts, the dissipation and power tables, the repose profile and its summary."""
    op: pd.DataFrame
    ts: pd.DataFrame
    snaps: dict
    lost: list
    bed: pd.DataFrame
    walls: pd.DataFrame
    diss: pd.DataFrame
    power: pd.DataFrame
    profile: pd.DataFrame
    repose_info: dict
    diss_smooth: pd.DataFrame  # the quarter-revolution running means, built once (dissipation_smoothed.csv)
    power_smooth: pd.DataFrame


def run_tables(run_dir, stale):
    """The run's tables (Tables), the stale ones made again from the snapshots; every snapshot table
    is built and checked before any is written (a table that lost rows thin deleted is refused with
    nothing written). A snapshot neither on disk nor thinned is said, and kept in the summary."""
    meta, params, written = stale.meta, stale.params, stale.written
    thinned = run_meta.thinned_snapshots(meta)
    op = update_order_parameters(run_dir, params, written=written, thinned=thinned,
                                 rebuild=stale.force or not stale.same_code or layout.ORDER_PARAMETERS in stale.changed)
    ts = runs.load_timeseries(run_dir)
    snaps = {layout.snapshot_index(p): runs.load_snapshot(p) for p in runs.snapshot_paths(run_dir)
             if layout.snapshot_index(p) < written}  # read once, used below
    lost = sorted(set(range(written)) - set(snaps) - thinned)
    if lost:  # neither on disk nor thinned: said, and kept in analysis.json, never skipped in silence
        print(f"{run_dir}: WARNING: snapshots {lost[:10]}{' ...' if len(lost) > 10 else ''} are missing (not "
              "thinned): their rows are absent from the analysis", file=sys.stderr)
    bed = update_snapshot_table(run_dir, layout.BED_PROFILES, snaps, written, bed_row(params),
                                fresh=layout.BED_PROFILES in stale.changed, thinned=thinned)
    walls = update_snapshot_table(run_dir, layout.WALL_CONTACTS, snaps, written, contacts.snapshot_row,
                                  fresh=layout.WALL_CONTACTS in stale.changed, thinned=thinned)
    if not (len(walls) and walls["contacts_ss"].notna().any()):
        walls = pd.DataFrame()
    for name, table in ((layout.ORDER_PARAMETERS, op), (layout.BED_PROFILES, bed), (layout.WALL_CONTACTS, walls)):
        if len(table):
            write_table(run_dir, name, table)
    profile, repose_info = repose_summary(bed, params["L"])
    diss = energy.dissipation_table(ts) if len(ts) else pd.DataFrame()  # built once, handed on
    power = energy.power_table(ts) if len(ts) else pd.DataFrame()
    diss_smooth = energy.smoothed(diss) if len(ts) else pd.DataFrame()
    power_smooth = energy.smoothed(power) if len(ts) else pd.DataFrame()
    if len(ts):
        for name, table in ((layout.DISSIPATION_SMOOTHED, diss_smooth), (layout.POWER_SMOOTHED, power_smooth)):
            layout.write_csv(os.path.join(run_dir, name), table)
    if profile is not None:
        layout.write_csv(os.path.join(run_dir, layout.REPOSE_PROFILE), profile)
    return Tables(op, ts, snaps, lost, bed, walls, diss, power,
                  profile if profile is not None else pd.DataFrame(), repose_info, diss_smooth, power_smooth)


def run_summary(run_dir, stale, t):
    """analysis.json's numbers (ANALYSIS_KEYS) but the figures': the energy balance, the
    dissipation, the repose, the order parameters and fast oscillations, the run's timeline and
    the windows that begin at its spin-up's end."""
    meta, bidisperse, ts, diss = stale.meta, stale.bidisperse, t.ts, t.diss
    tl = timeline.run_timeline(t.op if bidisperse else pd.DataFrame(), diss, t.power,
                               finished=run_meta.has_ended(meta), smoothed=(t.diss_smooth, t.power_smooth)) \
        if len(ts) else None
    start = ((tl or {}).get("spin_up") or {}).get("rev", 0.0)  # every "first" window begins at the spin-up's end
    end = tl["end_rev"] if tl else None
    summary = {
        "run": os.path.relpath(run_dir, layout.ROOT) if layout.in_project(run_dir) else os.path.abspath(run_dir),
        "study": meta["study"], "seed": meta["seed"], "state": meta.get("state"),
        "revolutions_done": meta.get("revolutions_done"),
        "energy_balance_timeseries": energy.energy_balance(ts) if len(ts) else None,
        "energy_closure_run": meta.get("energy_closure"),
        "dissipation_drop_mixed_start_to_last": -windows.mixed_start_change(diss, layout.DISS_TOTAL, start, end)[0]
                                                if len(ts) else None,
        "dissipation_mean_W": diss.drop(columns="rev").mean().to_dict() if len(ts) else None,
        "repose": t.repose_info,
        "order_parameters": ("undefined: one species" if not bidisperse else last_revolution_summary(t.op)),
        "fast_oscillations": oscillations.fast_oscillations(t.op) if bidisperse and len(t.op) else None,
        "lost_snapshots": t.lost,
        "produced_by": "analysis/report.py", "analysis_version": stale.version, "inputs_sha256": stale.inputs,
        "updated": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "timeline": tl,
    }
    if len(t.walls):
        summary["wall_contacts"] = {c: dict(zip(("mixed_start", "last_2_rev"),
                                                windows.state_means(t.walls, c, start, end)))
                                    for c in ("fraction_on_cylinder_small", "fraction_on_cylinder_large",
                                              "coordination_small", "coordination_large")}
    return summary


def run_figures(run_dir, stale, t, summary):
    """The run's figures (figures.RUN_FIGURES), drawn and saved: {file: figure} made and {file: the
    snapshot numbers it shows}."""
    fig_dir = os.path.join(run_dir, layout.FIGURES)
    os.makedirs(fig_dir, exist_ok=True)
    tl, params, bidisperse, names = summary["timeline"], stale.params, stale.bidisperse, figures.RUN_FIGURES
    made, shown = {}, {}  # figure -> the snapshot numbers it shows (a thinned folder keeps them)
    if bidisperse and len(t.op):
        made[names["order_parameters"]] = figures.fig1_order_parameters(t.op, tl=tl)
    if t.snaps:
        made[names["bed_views"]] = figures.fig_bed_views(t.snaps[max(t.snaps)], why="the last snapshot")
        shown[names["bed_views"]] = [max(t.snaps)]
    if bidisperse and len(t.op) >= 3 and t.snaps:
        bed_figures(t, summary, made, shown)
    if len(t.ts):
        made[names["dissipation"]] = figures.fig5_dissipation(t.diss_smooth, tl=tl)
        by_wall = figures.fig5_wall_dissipation(t.diss_smooth)
        if by_wall is not None:
            made[names["wall_dissipation"]] = by_wall
        made[names["power"]] = figures.fig6_power(t.power_smooth, tl=tl)
        if len(t.walls):
            made[names["wall_contacts"]] = figures.fig6_wall_contacts(t.walls, t.power_smooth)
    if bidisperse and len(t.bed) and "bed_large_0" in t.bed:
        made[names["space_time"]] = figures.fig_space_time(t.bed, params["L"], tl=tl)
    if len(t.profile):
        made[names["repose_profile"]] = figures.fig_repose_profile(t.profile, params["L"], t.repose_info)
    for name, fig in made.items():
        figures.save(fig, os.path.join(fig_dir, name))
    if not bidisperse:  # fig1 is meaningless for one species: say so in place of the figure
        layout.write_text(os.path.join(fig_dir, names["order_parameters"] + ".txt"),
                          "one species only: the order parameters are undefined\n")
    return made, shown


def bed_figures(t, summary, made, shown):
    """The paper's fig. 2, the bed at the deepest minimum of phi_o, and fig. 4, front views half an
    oscillation apart around the largest excursion of the detrended phi_a (the nearest snapshots on
    disk to the rows'), into made and shown."""
    op, snaps, names = t.op, t.snaps, figures.RUN_FIGURES
    k_min = nearest_snapshot(snaps, int(op.loc[int(op["phi_o_smooth"].idxmin()), "snapshot"]))
    made[names["bed_views_min_phi_o"]] = figures.fig_bed_views(
        snaps[k_min], why="the deepest minimum of phi_o (quarter-rev mean; the paper's fig. 2)")
    shown[names["bed_views_min_phi_o"]] = [k_min]
    period = (summary["fast_oscillations"] or {}).get("period_rev_a")
    step = float(np.median(np.diff(op["rev"])))
    half = int(round(0.5 * period / step)) if period and np.isfinite(period) else 1
    k = int(np.argmax(np.abs(oscillations.detrend(op["phi_a"].to_numpy(), op["rev"].to_numpy()))))
    k = min(max(k, half), len(op) - 1 - half) if len(op) > 2 * half else len(op) // 2
    ks = sorted({max(0, k - half), k, min(len(op) - 1, k + half)})
    asked = sorted({int(op.loc[i, "snapshot"]) for i in ks})
    front = sorted({nearest_snapshot(snaps, j) for j in asked})  # (others, or fewer, in a thinned folder)
    made[names["front_views"]] = figures.fig4_front_views(
        [snaps[j] for j in front],
        why=("the largest excursion of the detrended phi_a and half its period ("
             + (f"{period:.2f} rev" if period and np.isfinite(period) else "none found: one snapshot")
             + ") before and after (the paper's fig. 4: one fast oscillation)"
             + ("" if front == asked else "; the folder is thinned: the nearest snapshots it keeps, "
                "not half a period apart")))
    shown[names["front_views"]] = front


def analysed_run(run_dir, force=False):
    """The run brought up to date (analyse_run) as a runs.RunTables that holds the tables its
    analysis built (none read again): how the report, compare and thin obtain a run."""
    built = {}
    summary = analyse_run(run_dir, force, keep=built)
    return runs.RunTables.of_folder(run_dir, summary, **built)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python3 -m analysis.report", description=__doc__.split("\n\n")[0])
    ap.add_argument("study", nargs="?", help="study name (all its seeds) or a run folder")
    ap.add_argument("--seed", type=int, default=None, help="one seed of the study (default: every seed)")
    ap.add_argument("--results", default=layout.RESULTS, help="the results folder the run folders are in (default: results/ of the project)")
    ap.add_argument("--force", action="store_true", help="rebuild even if up to date")
    ap.add_argument("--keys", action="store_true", help="print the reference of analysis.json's keys and stop")
    args = ap.parse_args(argv)
    if args.keys:
        print(analysis_keys_markdown(), end="")
        return 0
    if args.study is None:
        ap.error("a study name or a run folder is needed")
    dirs = runs.run_dirs(args.study, args.results, args.seed)
    if not dirs:
        print(f"report: {runs.no_runs(args.study, args.results, args.seed)}", file=sys.stderr)
        return 2
    for d in dirs:
        try:
            analyse_run(d, args.force)
        except runs.RunDataError as e:
            print(f"report: {e}; nothing more of {d} was analysed", file=sys.stderr)
            return 2
        except OSError as e:  # a full disk: every file is whole (atomic writes); analyse again completes it
            fix = "make room" if e.errno in (errno.ENOSPC, errno.EDQUOT) else "make it writable"
            print(f"report: {d}: {e.strerror or e} writing {e.filename or 'the folder'}; every file is whole: {fix} "
                  "and analyse again", file=sys.stderr)
            return 5
    return 0


if __name__ == "__main__":
    sys.exit(runs.cli("report", main))
