"""(Re)build the analysis of one run or of every run of a study, skipping what is up to date.

    /usr/bin/python3 -m analysis.report STUDY|RUN_DIR [--seed K] [--results DIR] [--force]

For each run folder it writes, beside the simulation's outputs:
- order_parameters.csv   phi_o, phi_r, phi_a per snapshot (appended as snapshots arrive)
                         and their quarter-revolution running means
- analysis.json          energy balance, dissipation drop, angle of repose, fast oscillations
- dissipation_smoothed.csv, power_smoothed.csv   quarter-revolution running means [W]
- repose_profile.csv     angle of repose per slice along the axis
- wall_contacts.csv      per snapshot: contacts per class, spheres touching the cylinder and the end
                         walls per species, coordination (runs with the fused engine)
- figures/*.png          fig1 order parameters, fig2 bed views, fig5 dissipation, fig6 power,
                         angle-of-repose profile
Works on a run that is still going (partial data) and on finished runs.
"""
import argparse
import datetime
import hashlib
import json
import math
import os
import sys

import numpy as np
import pandas as pd

from analysis import contacts, energy, figures, oscillations, repose, runs
from analysis.order_parameters import geometry_of, last_revolution_summary, order_parameters

FIGURES = ("fig1_order_parameters.png", "fig2_bed_views.png", "fig5_dissipation.png", "fig6_power.png",
           "fig_repose_profile.png")


def _mtime(path):
    return os.path.getmtime(path) if os.path.exists(path) else 0.0


def update_order_parameters(run_dir, params, rebuild=False):
    """Order parameters of the snapshots in order_parameters.csv, keyed by snapshot (index and
    time): rows whose snapshot is gone or has another time (regenerated after a resume) and
    everything after them are recomputed; rebuild=True recomputes all. Returns the table."""
    path = os.path.join(run_dir, "order_parameters.csv")
    snaps = runs.snapshot_paths(run_dir)
    old = pd.read_csv(path) if os.path.exists(path) and not rebuild else pd.DataFrame()
    if len(old) and "phi_o_random" not in old.columns:
        old = pd.DataFrame()  # made before the per-snapshot grids with wall layers: rebuild
    keep = 0
    for i in range(min(len(old), len(snaps))):
        with np.load(snaps[i]) as s:
            t_row, t_snap = float(old.loc[i, "t"]), float(s["t"])
            same = int(old.loc[i, "snapshot"]) == i and abs(t_row - t_snap) <= 1e-12 * max(1.0, abs(t_snap))
        if not same:
            break
        keep += 1
    old = old.iloc[:keep]
    geo = geometry_of(params)
    rows = []
    for i, sp in enumerate(snaps[len(old):], start=len(old)):
        s = runs.load_snapshot(sp)
        res = order_parameters(s["pos"], s["species"], params["D"], params["L"], params["cell_target"], geometry=geo)
        rows.append({"snapshot": i, "t": float(s["t"]), "rev": float(s["rev"]), **res})
    table = pd.concat([old.drop(columns=[c for c in old.columns if c.endswith("_smooth")]), pd.DataFrame(rows)],
                      ignore_index=True) if rows or len(old) else pd.DataFrame()
    if len(table):
        smooth = energy.running_mean(table, ["phi_o", "phi_r", "phi_a"], 0.25)
        for c in ("phi_o", "phi_r", "phi_a"):
            table[f"{c}_smooth"] = smooth[c]
        table.to_csv(path + ".part", index=False)
        os.replace(path + ".part", path)
    return table


def repose_summary(snaps, params, window_rev=2.0):
    """Mean angle-of-repose profile over the loaded snapshots of the last window_rev revolutions
    (after rev 0.5)."""
    if not snaps:
        return None, {}
    last = float(snaps[-1]["rev"])
    chosen = [s for s in snaps if float(s["rev"]) >= max(0.5, last - window_rev)] or snaps[-1:]
    profiles = [repose.repose_profile(s["pos"], s["radius"], params["L"]) for s in chosen]
    profile = repose.mean_profile(profiles)
    diff, unc = repose.end_minus_middle(profile, params["L"])
    return profile, {"end_minus_middle_deg": diff, "uncertainty_deg": unc,
                     "from_rev": float(chosen[0]["rev"]), "to_rev": float(chosen[-1]["rev"]),
                     "snapshots": len(chosen)}


def clean(obj):
    if isinstance(obj, dict):
        return {k: clean(v) for k, v in obj.items()}
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return clean(obj.item())
    return obj


def analysis_version():
    """Hash of the analysis code (every analysis/*.py): analyses made by other code are redone."""
    h = hashlib.sha256()
    folder = os.path.dirname(os.path.abspath(__file__))
    for name in sorted(f for f in os.listdir(folder) if f.endswith(".py")):
        with open(os.path.join(folder, name), "rb") as f:
            h.update(name.encode() + b"\0" + f.read())
    return h.hexdigest()[:16]


def analyse_run(run_dir, force=False):
    meta = runs.load_meta(run_dir)
    params = meta["params"]
    inputs = max(_mtime(os.path.join(run_dir, "timeseries.csv")), _mtime(os.path.join(run_dir, "meta.json")),
                 max([_mtime(p) for p in runs.snapshot_paths(run_dir)] or [0.0]))
    out_json = os.path.join(run_dir, "analysis.json")
    fig_dir = os.path.join(run_dir, "figures")
    version = analysis_version()
    previous = None
    if os.path.exists(out_json):
        try:
            previous = json.load(open(out_json))
        except ValueError:
            previous = None
    same_code = previous is not None and previous.get("analysis_version") == version
    if not force and same_code and _mtime(out_json) >= inputs:
        if all(os.path.exists(os.path.join(fig_dir, f)) for f in previous.get("figures", FIGURES)):
            print(f"{run_dir}: up to date")
            return previous
    op = update_order_parameters(run_dir, params, rebuild=force or not same_code)
    ts = runs.load_timeseries(run_dir)
    snaps = [runs.load_snapshot(p) for p in runs.snapshot_paths(run_dir)]  # read once, used below
    profile, repose_info = repose_summary(snaps, params)
    bidisperse = meta.get("n_small", 1) > 0 and meta.get("n_large", 1) > 0
    summary = {
        "run": os.path.relpath(run_dir, runs.ROOT) if run_dir.startswith(runs.ROOT) else run_dir,
        "study": meta["study"], "seed": meta["seed"], "state": meta.get("state"),
        "revolutions_done": meta.get("revolutions_done"),
        "energy_balance_timeseries": energy.energy_balance(ts) if len(ts) else None,
        "energy_closure_run": meta.get("energy_closure"),
        "dissipation_drop_first_to_last": energy.relative_drop(ts) if len(ts) else None,
        "dissipation_mean_W": energy.dissipation_table(ts).drop(columns="rev").mean().to_dict() if len(ts) else None,
        "repose": repose_info,
        "order_parameters": ("undefined: one species" if not bidisperse else
                             last_revolution_summary(op)),
        "fast_oscillations": oscillations.fast_oscillations(op) if bidisperse and len(op) else None,
        "produced_by": "analysis/report.py", "analysis_version": version,
        "updated": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }
    os.makedirs(fig_dir, exist_ok=True)
    made = {}
    if bidisperse and len(op):
        made["fig1_order_parameters.png"] = figures.fig1_order_parameters(op)
    if snaps:
        made["fig2_bed_views.png"] = figures.fig_bed_views(snaps[-1])
    if bidisperse and len(op) >= 3:
        # the paper's fig. 2: the bed at the deepest minimum of phi_o; fig. 4: front views half an
        # oscillation apart around the largest excursion of the detrended phi_a
        k_min = int(op["phi_o_smooth"].idxmin())
        made["fig2_bed_views_min_phi_o.png"] = figures.fig_bed_views(snaps[k_min])
        period = (summary["fast_oscillations"] or {}).get("period_rev_a")
        step = float(np.median(np.diff(op["rev"])))
        half = int(round(0.5 * period / step)) if period and np.isfinite(period) else 1
        k = int(np.argmax(np.abs(oscillations.detrend(op["phi_a"].to_numpy(), op["rev"].to_numpy()))))
        k = min(max(k, half), len(op) - 1 - half) if len(op) > 2 * half else len(op) // 2
        ks = sorted({max(0, k - half), k, min(len(op) - 1, k + half)})
        made["fig4_front_views.png"] = figures.fig4_front_views([snaps[i] for i in ks])
    if len(ts):
        for name, table in (("dissipation_smoothed.csv", energy.dissipation_table(ts)),
                            ("power_smoothed.csv", energy.power_table(ts))):
            energy.smoothed(table).to_csv(os.path.join(run_dir, name), index=False)
        made["fig5_dissipation.png"] = figures.fig5_dissipation(ts)
        by_wall = figures.fig5_wall_dissipation(ts)
        if by_wall is not None:
            made["fig5_wall_dissipation.png"] = by_wall
        made["fig6_power.png"] = figures.fig6_power(ts)
    walls = contacts.contact_table(snaps)
    if len(walls) and walls["contacts_ss"].notna().any():
        walls.to_csv(os.path.join(run_dir, "wall_contacts.csv"), index=False)
        if len(ts):
            made["fig6_wall_contacts.png"] = figures.fig6_wall_contacts(walls, ts)
        summary["wall_contacts"] = {c: dict(zip(("first_2_rev", "last_2_rev"), contacts.window_means(walls, c)))
                                    for c in ("fraction_on_cylinder_small", "fraction_on_cylinder_large",
                                              "coordination_small", "coordination_large")}
    if profile is not None:
        profile.to_csv(os.path.join(run_dir, "repose_profile.csv"), index=False)
        made["fig_repose_profile.png"] = figures.fig_repose_profile(profile, params["L"])
    for name, fig in made.items():
        fig.savefig(os.path.join(fig_dir, name), dpi=110)
        figures.plt.close(fig)
    if not bidisperse:  # fig1 is meaningless for one species: say so in place of the figure
        open(os.path.join(fig_dir, "fig1_order_parameters.png.txt"), "w").write(
            "one species only: the order parameters are undefined\n")
    summary["figures"] = sorted(made)
    with open(out_json + ".part", "w") as f:
        json.dump(clean(summary), f, indent=1)
        f.write("\n")
    os.replace(out_json + ".part", out_json)
    print(f"{summary['run']}: analysed to rev {meta.get('revolutions_done', 0):.2f} ({', '.join(made)})")
    return summary


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python3 -m analysis.report", description=__doc__.split("\n\n")[0])
    ap.add_argument("study", help="study name (all its seeds) or a run folder")
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--results", default=runs.RESULTS)
    ap.add_argument("--force", action="store_true", help="rebuild even if up to date")
    args = ap.parse_args(argv)
    dirs = runs.run_dirs(args.study, args.results, args.seed)
    if not dirs:
        print(f"report: no runs of '{args.study}'" + (f" with seed {args.seed}" if args.seed is not None else "")
              + f" under {args.results}", file=sys.stderr)
        return 2
    for d in dirs:
        analyse_run(d, args.force)
    return 0


if __name__ == "__main__":
    sys.exit(main())
