"""Compare studies (e.g. bidisperse vs monodisperse vs periodic, or seeds): one table, one figure.

    /usr/bin/python3 -m analysis.compare STUDY [STUDY ...] [--results DIR] [--name NAME]

Brings each run's analysis up to date (analysis.report), then writes
results/comparisons/NAME.csv (one row per run) and NAME.png (phi_a and total dissipation
against revolutions, one line per run). NAME defaults to the studies joined by '+'.
"""
import argparse
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from analysis import energy, figures, report, runs  # noqa: E402
from yade_scripts import layout  # noqa: E402


def run_row(run, window_rev=2.0):
    """One run's row (run: a runs.RunTables with its analysis summary): its order parameters over
    the last window_rev revolutions, their minima (the timeline's: analysis/timeline.py), the
    dissipation over the mixed start (from the end of the spin-up) and the last window_rev, the
    energy balance, the angle of repose and the fast oscillations."""
    meta, summary, op = run.meta, run.summary, run.order_parameters
    row = {"study": meta["study"], "seed": meta["seed"], "boundary": meta["params"]["boundary"],
           "species": meta["params"]["species"], "n_small": meta["n_small"], "n_large": meta["n_large"],
           "revolutions_done": meta.get("revolutions_done"), "state": meta.get("state")}
    tl = run.timeline or {}
    if len(op) and op["phi_o"].notna().any():
        last = op[op["rev"] > op["rev"].iloc[-1] - window_rev]
        lowest = tl.get("lowest") or {}
        for c in ("phi_o", "phi_r", "phi_a"):
            row[f"{c}_last"] = float(last[c].mean())
        for c in ("phi_o", "phi_a"):  # the timeline's minimum (analysis/timeline.py: one definition)
            row[f"{c}_min"] = (lowest.get(c) or {}).get("value")
            row[f"{c}_min_rev"] = (lowest.get(c) or {}).get("rev")
    d = run.dissipation
    if len(d):
        start = (tl.get("spin_up") or {}).get("rev", 0.0)
        first = d.loc[(d["rev"] >= start) & (d["rev"] <= start + window_rev), "diss_total"].mean()
        row["spin_up_end_rev"] = start
        row["diss_total_first_W"] = float(first)
        row["diss_total_last_W"] = float(d.loc[d["rev"] > d["rev"].iloc[-1] - window_rev, "diss_total"].mean())
        row["diss_drop"] = (row["diss_total_first_W"] - row["diss_total_last_W"]) / row["diss_total_first_W"]
        row["energy_balance_error"] = (summary.get("energy_balance_timeseries") or {}).get("relative_error")
    rep = summary.get("repose") or {}
    row["repose_end_minus_middle_deg"] = rep.get("end_minus_middle_deg")
    row["repose_uncertainty_deg"] = rep.get("uncertainty_deg")
    osc = summary.get("fast_oscillations") or {}
    row["oscillation_period_rev"] = osc.get("period_rev_a")
    row["correlation_phi_a_phi_r"] = osc.get("correlation_a_r")
    return row


def fig_comparison(tables):
    """phi_a and the total dissipation of each run (tables: {label: runs.RunTables})."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for label, run in tables.items():
        op = run.order_parameters
        if len(op) and op["phi_a"].notna().any():
            top.plot(op["rev"], energy.running_mean(op, ["phi_a"], 0.25)["phi_a"], label=label)
        if len(run.dissipation):
            d = energy.smoothed(run.dissipation[["rev", "diss_total"]], 0.25)
            bottom.plot(d["rev"], d["diss_total"], label=label)
    top.set_ylabel(r"$\phi_a$ (quarter-rev mean)")
    bottom.set_ylabel("total dissipation [W]")
    bottom.set_xlabel("revolutions after onset of rotation")
    top.legend(fontsize=8)
    bottom.legend(fontsize=8)
    top.set_title("Comparison of runs")
    fig.tight_layout()
    return fig


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python3 -m analysis.compare", description=__doc__.split("\n\n")[0])
    ap.add_argument("studies", nargs="+")
    ap.add_argument("--results", default=layout.RESULTS)
    ap.add_argument("--name", default=None)
    args = ap.parse_args(argv)
    rows, tables = [], {}
    missing = [s for s in args.studies if not runs.run_dirs(s, args.results)]
    if missing:
        print(f"compare: no runs of {', '.join(missing)} under {args.results}", file=sys.stderr)
        return 2
    for study in args.studies:
        for d in runs.run_dirs(study, args.results):
            run = runs.RunTables(d, report.analyse_run(d))  # each file read once, handed on
            rows.append(run_row(run))
            tables[f"{study}/{os.path.basename(d)}"] = run
    name = args.name or "+".join(os.path.basename(os.path.normpath(s)) for s in args.studies)
    out = os.path.join(args.results, "comparisons")
    os.makedirs(out, exist_ok=True)
    pd.DataFrame(rows).to_csv(os.path.join(out, f"{name}.csv"), index=False)
    fig = fig_comparison(tables)
    figures.save(fig, os.path.join(out, f"{name}.png"))
    print(f"compare: {len(rows)} runs -> {os.path.join(out, name + '.csv')}")
    return 0


if __name__ == "__main__":
    sys.exit(runs.cli("compare", main))
