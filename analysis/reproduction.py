"""The reproduction report: every run's analysis brought up to date, REPRODUCTION.md and its
figures under results/reproduction/ (first version: the claims the committed runs can speak to).

    /usr/bin/python3 -m analysis.reproduction [--results DIR] [--out FILE]    (./run_all.sh report)

Claim by claim: the paper's statement, what the runs show (a number with its uncertainty),
and a verdict that follows from the numbers (verdict()): "reproduced", "partly", "not", or
"not yet" with what is missing. Plain numpy/pandas/matplotlib.
"""
import argparse
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from analysis import compare, contacts, energy, figures, report, runs, stages  # noqa: E402
from yade_scripts import layout  # noqa: E402
from analysis.order_parameters import large_fraction_by_eighth  # noqa: E402,F401 (the claims' name for it)

STUDIES = ("scaled_d100", "scaled_d150", "seeds_d100", "periodic", "mono_small", "mono_large", "paper")

# What the verdicts rest on, in one table (REPRODUCTION.md prints it under the claims):
# name -> (value, the claims that use it, what it means)
THRESHOLDS = {
    "sigmas": (2, "all", "a number beyond its threshold by more than this many uncertainties: reproduced; short "
                         "of it by more: not; in between: partly (verdict)"),
    "last_rev": (2.0, "all", "'the first / the last 2 revolutions': the windows of the energy changes, the final "
                             "state and the bed at the end"),
    "radial_by_rev": (2.5, "radial first", "phi_r's first minimum at or before this revolution (paper: ~2.5)"),
    "radial_search_rev": (5.0, "radial first", "phi_r's first minimum is looked for up to this revolution"),
    "rev_resolution": (0.25, "radial first", "uncertainty of a revolution read off quarter-revolution means"),
    "end_eighths": ((0, 7), "axial", "the eighths of the length at the end walls (counted from 0)"),
    "middle_eighths": ((3, 4), "axial", "the eighths in the middle"),
    "axial_excess": (0.0, "axial", "large fraction at the ends minus the middle, last 2 rev: above this"),
    "repose_excess_deg": (0.0, "repose", "end - middle angle of repose above this (periodic: within 'sigmas' of 0)"),
    "paper_repose_deg": ((4.0, 6.0), "repose at the paper's scale", "the paper's end - middle angle: reproduced "
                                                                    "within 'sigmas' of this range"),
    "periodic_phi_a": (0.95, "periodic", "phi_a over the last 2 rev above this: no axial segregation (segregated "
                                         "beds reach 0.90 at D = 0.10 m)"),
    "minima_within_rev": (1.5, "stages", "minima of phi_o and phi_a this close are together; a first one with a "
                                         "rise after each: partly; two deep ones (stages.py): reproduced"),
    "paper_first_rev": (11.0, "first minimum at the paper's scale", "the paper's first minimum of phi_o and phi_a: "
                                                                       "the run's is at it within minima_within_rev"),
    "paper_second_rev": (38.0, "stages", "the paper's second minimum: two need runs 2 rev past it"),
    "dissipation_drop": (0.20, "dissipation", "the total's relative drop above this (paper: ~25 %)"),
    "about_constant": (0.10, "dissipation, power", "a relative change within this, or within 'sigmas', is "
                                                   "'about constant' (large-large, the end walls)"),
    "early_until_rev": (8.0, "early dissipation", "the paper's early stage: up to this revolution (its relaxation "
                                                  "starts there); the first and the last 2 rev of it are compared"),
    "considerable_change": (0.2, "early dissipation", "a class's relative change beyond this and 'sigmas' is "
                                                      "considerable (the paper gives no number)"),
    "cylinder_share": (0.5, "power", "the cylinder's share of the delivered power above this"),
    "paper_period_rev": (1.5, "oscillations", "the paper's period of the fast oscillations"),
    "period_factor": (1.5, "oscillations", "a period within this factor of the paper's is the paper's (all three "
                                           "signs at another period: partly)"),
    "antiphase_deg": (135, "oscillations", "phi_a and phi_r in anti-phase: their phase difference at least this"),
    "phi_o_amplitude_ratio": (0.5, "oscillations", "phi_o's amplitude at the period below this times phi_a's: "
                                                   "hardly visible"),
    "final_from_rev": (40.0, "same final state", "judged from this revolution on (after the paper's second "
                                                 "minimum); reproduced when the seeds' phi_a spread is within "
                                                 "'sigmas' of their own uncertainty"),
    "seed_share": (0.5, "seed by seed", "a claim judged per seed is reproduced (partly) when at least this share "
                                        "of the seeds say so (partly or better)"),
}


def T(name):
    """The value of a threshold of THRESHOLDS."""
    return THRESHOLDS[name][0]


def threshold_lines():
    """THRESHOLDS as markdown lines."""
    return (["| threshold | value | claims | meaning |", "|---|---|---|---|"]
            + [f"| `{name}` | {value} | {where} | {meaning} |" for name, (value, where, meaning) in THRESHOLDS.items()])


def seed_band(tables, column, step_rev=0.125):
    """Mean and standard deviation over runs of `column` on a common revolution grid (each run
    interpolated, only where every run has data): DataFrame(rev, mean, std, runs)."""
    tables = [t for t in tables if len(t) and t[column].notna().any()]
    if not tables:
        return pd.DataFrame(columns=["rev", "mean", "std", "runs"])
    top = min(float(t["rev"].max()) for t in tables)
    grid = np.arange(0.0, top + 1e-9, step_rev)
    values = np.array([np.interp(grid, t["rev"].to_numpy(), t[column].to_numpy()) for t in tables])
    std = values.std(axis=0, ddof=1) if len(tables) > 1 else np.zeros(len(grid))
    return pd.DataFrame({"rev": grid, "mean": values.mean(axis=0), "std": std, "runs": len(tables)})


def verdict(value, uncertainty, threshold, larger_is_reproduced=True, needed=None):
    """The verdict a number gives on a claim 'value beyond threshold': reproduced when it is
    beyond by more than two uncertainties, not when short of it by more than two, partly in
    between; 'not yet' (with what is needed) when there is no number."""
    if value is None or not np.isfinite(value):
        return "not yet" + (f" ({needed})" if needed else "")
    margin = (value - threshold) if larger_is_reproduced else (threshold - value)
    u = 0.0 if uncertainty is None or not np.isfinite(uncertainty) else float(uncertainty)
    if margin > T("sigmas") * u:
        return "reproduced"
    if margin < -T("sigmas") * u:
        return "not"
    return "partly"


def draw_seed_band(ax, tables, column, color, label):
    """On ax: each run's quarter-revolution mean of `column` thin, the mean over runs thick with
    +- one standard deviation shaded."""
    smooth = [pd.DataFrame({"rev": t["rev"], column: energy.running_mean(t, [column], 0.25)[column]})
              for t in tables if len(t) and column in t]
    for sm in smooth:
        ax.plot(sm["rev"], sm[column], color=color, lw=0.5, alpha=0.5)
    band = seed_band(smooth, column)
    if len(band):
        ax.plot(band["rev"], band["mean"], color=color, lw=2, label=f"{label} (mean of {int(band['runs'].iloc[0])})")
        ax.fill_between(band["rev"], band["mean"] - band["std"], band["mean"] + band["std"], color=color, alpha=0.2)


def fig1_seed_band(ops, title):
    """Fig. 1 over seeds: each run thin, the mean thick, +- one standard deviation shaded."""
    fig, ax = plt.subplots(figsize=(8, 4))
    for column, color, label in (("phi_o", "C0", r"$\phi_o$"), ("phi_r", "C1", r"$\phi_r$"), ("phi_a", "C2", r"$\phi_a$")):
        draw_seed_band(ax, ops, column, color, label)
    ax.set_xlabel("revolutions after onset of rotation")
    ax.set_ylabel("order parameter, wall layers merged (quarter-rev mean)")
    ax.set_ylim(0, 1.05)
    ax.set_title(title)
    ax.legend(loc="lower left")
    fig.tight_layout()
    return fig


def fig_repose_side_by_side(profiles):
    """Angle of repose along the axis for several studies (y / L so drums of any length compare)."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for label, (profile, L) in profiles.items():
        ax.errorbar(profile["y"] / L, profile["angle_deg"], yerr=profile["angle_se_deg"], marker="o", capsize=3,
                    label=label)
    ax.set_xlabel("y / L")
    ax.set_ylabel("angle of repose [deg]")
    ax.legend()
    fig.tight_layout()
    return fig


def fig_energy_seed_means(tss, columns, title, ylabel):
    """A fig. 5 / fig. 6 panel over seeds: for each column its quarter-revolution mean per run
    (thin) and the mean over runs with +- one standard deviation (thick, shaded)."""
    fig, ax = plt.subplots(figsize=(8, 4))
    for k, (column, label) in enumerate(columns.items()):
        draw_seed_band(ax, tss, column, f"C{k}", label)
    ax.set_xlabel("revolutions after onset of rotation")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def window_change(table, column, window_rev=T("last_rev"), block_rev=T("rev_resolution")):
    """(first, last, uncertainty of last - first): means of `column` over the first and the last
    window_rev revolutions; the uncertainty from the spread of block_rev-revolution block means
    (standard error of each window, combined)."""
    rev, values = table["rev"].to_numpy(dtype=float), table[column].to_numpy(dtype=float)
    if len(rev) < 2 or rev[-1] < 2 * window_rev:
        return float("nan"), float("nan"), float("nan")
    (first, u1), (last, u2) = (stages.window_mean(values, rev, sel, block_rev)
                               for sel in (rev <= window_rev, rev > rev[-1] - window_rev))
    return first, last, float(np.hypot(u1, u2))


def seed_changes(tables, columns, window_rev=T("last_rev"), min_seeds=3):
    """Relative change of each column from the first window_rev revolutions to the window_rev
    revolutions before R, for one run or as the mean over seeds. R is the furthest revolution
    that min(min_seeds, number of runs) of the runs have reached: shorter runs are left out, the
    others cut at R (one run: R is its end). The uncertainty of one run is its block-mean one;
    over n seeds the larger of their standard error and the runs' own uncertainties (rms) over
    sqrt(n). None when the runs are too short (2 + 2 revolutions), else {"used" (indices of the
    runs used), "end" (R), "first", "last" (mean values over the runs used), "rel", "unc",
    "rel_each" (each run's relative change)}."""
    if not tables:
        return None
    ends = sorted((float(t["rev"].max()) for t in tables), reverse=True)
    end = ends[min(min_seeds, len(tables)) - 1]
    used = [k for k, t in enumerate(tables) if float(t["rev"].max()) >= end]
    per = [{c: window_change(tables[k][tables[k]["rev"] <= end], c, window_rev) for c in columns} for k in used]
    if not all(np.isfinite(ch[c][0]) for ch in per for c in columns):
        return None
    out = {"used": used, "end": end, "first": {}, "last": {}, "rel": {}, "unc": {}, "rel_each": {}}
    n = len(used)
    for c in columns:
        first, last, own = (np.array([ch[c][i] for ch in per]) for i in range(3))
        rel, own_rel = (last - first) / first, own / first
        out["first"][c], out["last"][c] = float(first.mean()), float(last.mean())
        out["rel"][c], out["rel_each"][c] = float(rel.mean()), rel.tolist()
        out["unc"][c] = float(own_rel[0]) if n == 1 else float(max(rel.std(ddof=1), np.sqrt(np.mean(own_rel ** 2)))
                                                                / np.sqrt(n))
    return out


def window_words(res):
    """The windows of a seed_changes result, in words."""
    n, end = len(res["used"]), res["end"]
    if n == 1:
        return "first 2 rev -> last 2 rev"
    return f"mean of {n} seeds, first 2 rev -> rev {end - 2:.1f}-{end:.1f}"


def as_list(ts):
    """One timeseries or a list of them (seeds) -> a list."""
    return [ts] if isinstance(ts, pd.DataFrame) else list(ts)


def power_claim(ts, walls=None):
    """Numbers and verdict for 'power mostly delivered at the cylinder, the end walls about constant,
    the drop carried by the large particles at the cylinder'. ts: one run's timeseries, or several
    seeds' (their mean, seed_changes); walls: one run's wall_contacts table."""
    powers = [energy.power_table(t) for t in as_list(ts)]
    res = seed_changes(powers, ("power_cyl_small", "power_cyl_large", "power_end_walls", "power_total"))
    if res is None:
        return {"shows": "runs too short (2 + 2 revolutions needed)", "verdict": "not yet (longer runs)"}
    share = float(np.mean([powers[k]["power_cylinder"].mean() / powers[k]["power_total"].mean() for k in res["used"]]))
    rel, unc, first, last = res["rel"], res["unc"], res["first"], res["last"]
    parts = [share > T("cylinder_share"),
             abs(rel["power_end_walls"]) <= max(T("about_constant"), T("sigmas") * unc["power_end_walls"]),
             rel["power_total"] < -T("sigmas") * unc["power_total"]
             and last["power_cyl_large"] - first["power_cyl_large"] < last["power_cyl_small"] - first["power_cyl_small"]]
    shows = (f"cylinder share of the power {100 * share:.0f} %; {window_words(res)}: total "
             f"{100 * rel['power_total']:+.1f} +- {100 * unc['power_total']:.1f} %, end walls "
             f"{100 * rel['power_end_walls']:+.1f} +- {100 * unc['power_end_walls']:.1f} %, cylinder to small "
             f"{100 * rel['power_cyl_small']:+.1f} %, to large {100 * rel['power_cyl_large']:+.1f} %")
    w_first, w_last = contacts.window_rows(walls, "fraction_on_cylinder_large") if walls is not None else ([], [])
    if len(w_first):
        shows += (f"; {'first seed: ' if len(res['used']) > 1 else ''}fraction of large particles touching the "
                  f"cylinder {w_first['fraction_on_cylinder_large'].mean():.3f}"
                  f" (rev {w_first['rev'].iloc[0]:.1f}-{w_first['rev'].iloc[-1]:.1f}) -> "
                  f"{w_last['fraction_on_cylinder_large'].mean():.3f} (rev {w_last['rev'].iloc[0]:.1f}-"
                  f"{w_last['rev'].iloc[-1]:.1f}), small {w_first['fraction_on_cylinder_small'].mean():.3f} -> "
                  f"{w_last['fraction_on_cylinder_small'].mean():.3f}")
    verdict_ = "reproduced" if all(parts) else ("partly" if parts[0] and (parts[1] or parts[2]) else "not")
    if not parts[2]:
        verdict_ += " (no drop of the total power yet)"
    return {"shows": shows, "verdict": verdict_, "share": share, "relative": rel, "uncertainty": unc, "window": res}


def seeds_claim(runs_of_study, window_rev=T("last_rev"), final_from_rev=T("final_from_rev")):
    """Numbers and verdict for 'seeds reach the same final state': phi_a over the same window
    [R - window_rev, R] of the seeds that have run at least R revolutions, R the furthest that two
    or more seeds have reached (a seed still short of it is left out and counted). Reproduced
    when the spread over those seeds is within two of the seeds' own (within-window) uncertainties;
    not yet before final_from_rev revolutions (the paper's final state follows its second minimum,
    at rev 38)."""
    tables = [(d, runs.load_order_parameters(d)) for d in runs_of_study]
    tables = [(d, t) for d, t in tables if len(t) and t["phi_a"].notna().any()]
    if len(tables) < 2:
        return {"shows": f"{len(tables)} seed(s) with order parameters", "verdict": "not yet (two or more seeds)"}
    end = sorted((float(t["rev"].max()) for _, t in tables), reverse=True)[1]
    shorter = sum(1 for _, t in tables if float(t["rev"].max()) < end)
    tables = [(d, t) for d, t in tables if float(t["rev"].max()) >= end]
    means, uncs = [], []
    for _, t in tables:
        w = t[(t["rev"] >= end - window_rev) & (t["rev"] <= end)]["phi_a"]
        means.append(float(w.mean()))
        uncs.append(float(w.std(ddof=1) / np.sqrt(max(1, len(w) / 4))))  # ~4 snapshots per correlation time
    spread, own = float(np.std(means, ddof=1)), float(np.mean(uncs))
    shows = (f"{len(tables)} seeds at rev {end - window_rev:.1f}-{end:.1f}: phi_a = "
             + ", ".join(f"{m:.3f}" for m in means) + f" (spread {spread:.3f}, each +- {own:.3f})"
             + (f"; {shorter} more seed(s) not that far yet" if shorter else ""))
    if end < final_from_rev:
        return {"shows": shows, "verdict": f"not yet ({end:.0f} rev in common; the paper's final state comes "
                                           f"after rev {final_from_rev:.0f})"}
    return {"shows": shows, "verdict": "reproduced" if spread <= T("sigmas") * max(own, 1e-3) else "not"}


def dissipation_claims(ts):
    """Two claims on the dissipation, first 2 rev -> last 2 rev: the total ~25 % lower (reproduced
    when the drop exceeds 20 % by two uncertainties), and the drop carried by the small-large
    class most (it falls significantly and by more than ss and ll, relative) with large-large about
    constant (within 10 % or two uncertainties). ts: one run's timeseries, or several seeds' (their
    mean, seed_changes). Returns (total, classes), each {"shows", "verdict"}."""
    res = seed_changes([energy.dissipation_table(t) for t in as_list(ts)], ("diss_total", "diss_ss", "diss_sl",
                                                                            "diss_ll"))
    if res is None:
        short = {"shows": "runs too short (2 + 2 revolutions needed)", "verdict": "not yet (longer runs)"}
        return short, short
    rel, unc = res["rel"], res["unc"]
    each = (" (seeds: " + ", ".join(f"{100 * r:+.1f}" for r in res["rel_each"]["diss_total"]) + " %)"
            if len(res["used"]) > 1 else "")
    total = {"shows": f"{window_words(res)}: total {1e3 * res['first']['diss_total']:.1f} -> "
                      f"{1e3 * res['last']['diss_total']:.1f} mW: {100 * rel['diss_total']:+.1f} +- "
                      f"{100 * unc['diss_total']:.1f} %" + each,
             "verdict": verdict(-rel["diss_total"], unc["diss_total"], T("dissipation_drop")), "window": res}
    parts = [rel["diss_sl"] < -T("sigmas") * unc["diss_sl"], rel["diss_sl"] <= min(rel["diss_ss"], rel["diss_ll"]),
             abs(rel["diss_ll"]) <= max(T("about_constant"), T("sigmas") * unc["diss_ll"])]
    classes = {"shows": f"{window_words(res)}: " + ", ".join(f"{c[5:]} {100 * rel[c]:+.1f} +- {100 * unc[c]:.1f} %"
                                                            for c in ("diss_ss", "diss_sl", "diss_ll")),
               "verdict": "reproduced" if all(parts) else ("partly" if parts[0] and (parts[1] or parts[2]) else "not")}
    return total, classes


def early_dissipation_claim(ts, until_rev=T("early_until_rev")):
    """'During the early stage the total dissipation hardly changes, despite considerable changes in
    the individual contributions' (fig. 5): from the first 2 to the last 2 revolutions up to
    until_rev, the total's relative change is within about_constant (or 'sigmas'), and some
    class's (ss, sl, ll, walls) is beyond considerable_change and 'sigmas'. Reproduced: both;
    partly: the total flat, no class changing that much; not: the total changes. Returns {"shows",
    "verdict"}; "not yet" before the run reaches until_rev."""
    table = energy.dissipation_table(ts)
    if not len(table) or float(table["rev"].max()) < until_rev:
        return {"shows": f"needs rev {until_rev:g}", "verdict": f"not yet (rev {until_rev:g})"}
    res = seed_changes([table[table["rev"] <= until_rev]], ("diss_total", "diss_ss", "diss_sl", "diss_ll", "diss_walls"))
    rel = {c: (res["rel"][c], res["unc"][c]) for c in res["rel"]}
    (total, u_total), classes = rel.pop("diss_total"), rel
    flat = abs(total) <= max(T("about_constant"), T("sigmas") * u_total)
    considerable = [c for c, (r, u) in classes.items() if abs(r) > max(T("considerable_change"), T("sigmas") * u)]
    w = T("last_rev")
    shows = (f"rev 0-{w:g} -> {until_rev - w:g}-{until_rev:g}: total {100 * total:+.1f} +- {100 * u_total:.1f} %; "
             + ", ".join(f"{c[5:]} {100 * r:+.1f} +- {100 * u:.1f} %" for c, (r, u) in classes.items()))
    return {"shows": shows, "verdict": "not" if not flat else "reproduced" if considerable else "partly"}


def first_minimum_parts(o, a, within_rev=T("minima_within_rev")):
    """(both rise after their minimum by more than 'sigmas' uncertainties, the two minima within
    within_rev of each other) for the stages.stage results of phi_o and phi_a."""
    return (all(f["rise"] > T("sigmas") * f["rise_uncertainty"] for f in (o, a)),
            abs(o["min_rev"] - a["min_rev"]) <= within_rev)


def stages_claim(op, paper_second_rev=T("paper_second_rev"), within_rev=T("minima_within_rev")):
    """Numbers and verdict for 'phi_o and phi_a reach deep minima together (rev 11 and 38), rising
    quickly to a quasi-plateau after each' (analysis/stages.py). Partly: a first minimum of both
    within within_rev revolutions, each followed by a rise beyond two uncertainties; the second
    needs runs past the paper's second minimum; reproduced: two deep minima (ones that stand out of
    the series, stages.py) of phi_o and phi_a within within_rev of each other."""
    found = {c: stages.stage(op, c) for c in ("phi_o", "phi_a")}
    if any(f is None for f in found.values()):
        return {"shows": "runs too short", "verdict": "not yet (longer runs)"}
    o, a = found["phi_o"], found["phi_a"]

    def part(name, f):
        text = (f"{name} lowest at rev {f['min_rev']:.1f} ({f['min_value']:.3f}), then {f['rise']:+.3f} +- "
                f"{f['rise_uncertainty']:.3f} to the last 2 rev")
        return text + (f", within reach of that level from rev {f['plateau_rev'][0]:.1f}" if f["plateau_rev"] else "")
    shows = part("phi_o", o) + "; " + part("phi_a", a)
    first = all(first_minimum_parts(o, a, within_rev))
    end = float(op["rev"].max())
    if end < paper_second_rev + 2:
        if first:
            return {"shows": shows, "found": found, "verdict": f"partly (a first minimum together; the paper's "
                                                              f"second, at rev {paper_second_rev:.0f}, needs "
                                                              f"{paper_second_rev + 2:.0f}+ revolutions)"}
        return {"shows": shows, "found": found, "verdict": f"not yet (no common minimum with a rise after it in "
                                                          f"{end:.0f} rev; "
                                           f"the paper's cycles take {paper_second_rev + 2:.0f}+)"}
    common = [r for r in o["minima_rev"] if any(abs(r - q) <= within_rev for q in a["minima_rev"])]
    shows += ("; common deep minima at rev " + ", ".join(f"{r:.1f}" for r in common) if common
              else "; no common deep minima (none standing out of the series' dips)")
    return {"shows": shows, "found": found,
            "verdict": "reproduced" if len(common) >= 2 else ("partly" if first else "not")}


def seeds_verdict(verdicts):
    """One verdict for a claim judged seed by seed (the first seed's verdict first): 'reproduced'
    when at least half of the seeds say so, else 'partly' when at least half say partly or
    better, else the first seed's; with how many seeds said what."""
    n = len(verdicts)
    if n < 2:
        return verdicts[0] if verdicts else "not yet (no run)"
    full = sum(v.startswith("reproduced") for v in verdicts)
    part = full + sum(v.startswith("partly") for v in verdicts)
    if full >= T("seed_share") * n:
        return f"reproduced ({full} of {n} seeds)"
    if part >= T("seed_share") * n:
        return f"partly ({part} of {n} seeds partly or better)"
    return f"{verdicts[0]}; {part} of {n} seeds partly or better"


def stages_over_seeds(name, dirs):
    """The stages claim of each seed with order parameters: the first seed's numbers in full,
    the others' minima in short, and seeds_verdict over all."""
    judged = [(d, stages_claim(op)) for d, op in ((d, runs.load_order_parameters(d)) for d in dirs) if len(op)]
    if not judged:
        return {"shows": "no run", "verdict": f"not yet ({name})"}
    (d0, r0), others = judged[0], judged[1:]
    shows = f"{name} {os.path.basename(d0)}: {r0['shows']}"

    def short(d, r):
        if "found" not in r:
            return f"{os.path.basename(d)}: {r['shows']}"
        o, a = r["found"]["phi_o"], r["found"]["phi_a"]
        return (f"{os.path.basename(d)}: lowest phi_o / phi_a at rev {o['min_rev']:.1f} / {a['min_rev']:.1f}, "
                f"rises {o['rise']:+.3f} / {a['rise']:+.3f} (+- {o['rise_uncertainty']:.3f} / "
                f"{a['rise_uncertainty']:.3f}), {r['verdict'].split(' (')[0]}")
    if others:
        shows += "; other seeds: " + "; ".join(short(d, r) for d, r in others)
    return {"shows": shows, "verdict": seeds_verdict([r["verdict"] for _, r in judged])}


def oscillation_claim(osc, paper_period_rev=T("paper_period_rev")):
    """Numbers and verdict for 'fast oscillations (~1.5 rev) of phi_a and phi_r in anti-phase,
    hardly visible in phi_o': a significant phi_a period, phi_r within 45 degrees of anti-phase,
    phi_o's component at that period below half of phi_a's. All three, at a period within a factor
    1.5 of the paper's: reproduced; all three at another period (the scaled drum may change it),
    or a significant period alone: partly."""
    pa = (osc or {}).get("period_a") or {}
    if not pa.get("period_rev"):
        return {"shows": f"no period: {pa.get('reason', 'no run')}", "verdict": "not yet (more revolutions and seeds)"}
    amp = osc.get("amplitude_at_period") or {}
    phase = osc.get("phase_a_r_deg", float("nan"))
    parts = [bool(pa.get("significant")), abs(phase) >= T("antiphase_deg"),
             amp.get("o", float("nan")) < T("phi_o_amplitude_ratio") * amp.get("a", float("nan"))]
    shows = (f"phi_a period {pa['period_rev']:.2f} rev (paper ~{paper_period_rev} rev; p = {pa['p_value']:.3f}), "
             f"a-r phase {phase:.0f} deg, correlation {osc.get('correlation_a_r', float('nan')):+.2f}; amplitude at "
             f"that period: phi_a {amp.get('a', float('nan')):.4f}, phi_r {amp.get('r', float('nan')):.4f}, "
             f"phi_o {amp.get('o', float('nan')):.4f}")
    if all(parts) and not 1 / T("period_factor") <= pa["period_rev"] / paper_period_rev <= T("period_factor"):
        return {"shows": shows, "verdict": f"partly (all but the period: {pa['period_rev']:.1f} rev)"}
    return {"shows": shows, "verdict": "reproduced" if all(parts) else ("partly" if parts[0] else "not")}


def oscillations_over_seeds(name, runs_of_study):
    """The oscillation claim of each seed (its analysis summary): the first seed's numbers in
    full, the others' period, significance and phase in short, and seeds_verdict over all."""
    if not runs_of_study:
        return {"shows": "no run", "verdict": f"not yet ({name})"}
    judged = [(d, summary.get("fast_oscillations"), oscillation_claim(summary.get("fast_oscillations")))
              for d, summary, _ in runs_of_study]
    (d0, _, r0), others = judged[0], judged[1:]
    shows = f"{name} {os.path.basename(d0)}: {r0['shows']}"

    def short(d, osc, r):
        pa = (osc or {}).get("period_a") or {}
        if not pa.get("period_rev"):
            return f"{os.path.basename(d)}: no period"
        return (f"{os.path.basename(d)}: {pa['period_rev']:.2f} rev (p = {pa['p_value']:.3f}), phase "
                f"{osc.get('phase_a_r_deg', float('nan')):.0f} deg, {r['verdict'].split(' (')[0]}")
    if others:
        shows += "; other seeds: " + "; ".join(short(*j) for j in others)
    return {"shows": shows, "verdict": seeds_verdict([r["verdict"] for _, _, r in judged])}


def collect(results):
    out = {}
    for name in STUDIES:
        for run_dir in runs.run_dirs(name, results):
            summary = report.analyse_run(run_dir)
            out.setdefault(name, []).append((run_dir, summary, compare.run_row(run_dir, summary)))
    return out


class Evidence:
    """What the claims read: the runs by study (collect()), their figures, and each scaled study's
    seeds' rows and their dissipation claims (each computed once, for the claims that share them)."""

    def __init__(self, data, results):
        self.data, self.results = data, results
        self._seeds = {}
        self._dissipation = {}

    def first(self, name):
        """(run_dir, summary, row) of a study's first seed, or None."""
        return self.data.get(name, [None])[0]

    def seeds(self, name):
        """(run folders, timeseries) of a study's seeds that have rows."""
        if name not in self._seeds:
            self._seeds[name] = seeds_timeseries(self.data.get(name, []))
        return self._seeds[name]

    def dissipation(self, name):
        """(total, classes, where, end) of dissipation_claims over a study's seeds: the verdicts of
        the total and by class, the words that say which seeds and revolutions, the window's end."""
        if name not in self._dissipation:
            dirs, tss = self.seeds(name)
            if tss:
                total, classes = dissipation_claims(tss)
            else:
                total = classes = {"shows": "no run", "verdict": f"not yet ({name})"}
            window = total.get("window")
            self._dissipation[name] = (total, classes, (f"{name} {seed_words(dirs, window)}: " if window else ""),
                                       window["end"] if window else 0.0)
        return self._dissipation[name]

    def shared(self, stem):
        """A figure of results/reproduction/."""
        return os.path.join(self.results, "reproduction", stem)

    @staticmethod
    def own(run, stem):
        """A figure of one run."""
        return os.path.join(run[0], layout.FIGURES, stem) if run else ""


def radial_minimum(run_dir):
    """(revolution, uncertainty) of phi_r's minimum (quarter-revolution means) in the first
    radial_search_rev revolutions of a run, or (None, None) with fewer than 5 rows there."""
    op = runs.load_order_parameters(run_dir)
    early = op[op["rev"] <= T("radial_search_rev")] if len(op) else op
    if len(early) <= 4:
        return None, None
    col = "phi_r_smooth" if "phi_r_smooth" in op else "phi_r"
    return float(early.loc[early[col].idxmin(), "rev"]), T("rev_resolution")


def range_verdict(value, uncertainty, lo, hi):
    """'reproduced' when value is within 'sigmas' uncertainties of [lo, hi], 'not' otherwise."""
    u = T("sigmas") * (uncertainty or 0.0)
    return "reproduced" if lo - u <= value <= hi + u else "not"


def claim_radial_first(ev):
    main = ev.first("scaled_d100")
    value, unc = radial_minimum(main[0]) if main else (None, None)
    return {"claim": "radial segregation first: phi_r has its minimum by ~2.5 revolutions",
            "shows": f"scaled_d100 seed0: first-5-rev minimum of phi_r at rev {value:.2f} (+- {unc})"
                     if value is not None else "no run",
            "verdict": verdict(value, unc, T("radial_by_rev"), larger_is_reproduced=False, needed="scaled_d100"),
            "figure": ev.shared("fig1_scaled_d100.png")}


def claim_axial_at_the_ends(ev):
    main = ev.first("scaled_d100")
    value = unc = None
    if main:
        bed = runs.load_table(main[0], layout.BED_PROFILES)  # a row per snapshot (report.py)
        per_rev = int(runs.load_meta(main[0])["params"]["snapshots_per_rev"])
        fr = bed[[f"large_fraction_{k}" for k in range(8)]].to_numpy()[-int(T("last_rev") * per_rev):]
        ends, middle = fr[:, list(T("end_eighths"))].mean(axis=1), fr[:, list(T("middle_eighths"))].mean(axis=1)
        diff = ends - middle
        value, unc = float(diff.mean()), float(diff.std(ddof=1) / np.sqrt(len(diff)))
    return {"claim": "axial segregation: large particles gather at the end walls",
            "shows": f"scaled_d100 seed0, last 2 rev: large fraction in the end eighths minus the middle "
                     f"= {value:+.3f} +- {unc:.3f}" if value is not None else "no run",
            "verdict": verdict(value, unc, T("axial_excess"), needed="scaled_d100"),
            "figure": ev.own(main, "fig2_bed_views.png")}


def claim_repose_at_the_ends(ev, name):
    """The end walls' angle of repose above the middle's (bidisperse and monodisperse); none when
    the boundary is periodic (reproduced when within sigmas of zero)."""
    run = ev.first(name)
    rep = (run[1].get("repose") or {}) if run else {}
    value, unc = rep.get("end_minus_middle_deg"), rep.get("uncertainty_deg")
    if name != "periodic":
        v = verdict(value, unc, T("repose_excess_deg"), needed=f"a {name} run")
        claim = f"{name}: angle of repose at the end walls above the middle"
    else:
        v = "not yet (a periodic run)" if value is None else \
            ("reproduced" if abs(value) <= T("sigmas") * (unc or 0) else "not")
        claim = "periodic: no end-wall increase of the angle of repose"
    return {"claim": claim, "shows": f"end - middle = {value:+.2f} +- {unc:.2f} deg "
            f"(rev {rep.get('from_rev', float('nan')):.1f}-{rep.get('to_rev', float('nan')):.1f})"
            if value is not None else "no run", "verdict": v, "figure": ev.shared("repose_profiles.png")}


def claim_periodic_no_axial(ev):
    run = ev.first("periodic")
    op = runs.load_order_parameters(run[0]) if run else pd.DataFrame()
    value = unc = None
    if len(op):
        rev = op["rev"].to_numpy(dtype=float)
        if len(rev) > 16:
            value, unc = stages.window_mean(op["phi_a"].to_numpy(dtype=float), rev, rev > rev[-1] - T("last_rev"))
            baseline = float(op["phi_a_random"].iloc[-1]) if "phi_a_random" in op else float("nan")
    return {"claim": "periodic boundaries: no axial segregation (phi_a stays near its mixed value; "
                     "segregated beds here reach 0.90 at D = 0.10 m)",
            "shows": (f"periodic seed0: phi_a over the last 2 rev = {value:.3f} +- {unc:.3f} (random mixing "
                      f"{baseline:.3f})") if value is not None else "no run",
            "verdict": verdict(value, unc, T("periodic_phi_a"), needed="a periodic run"),
            "figure": ev.own(run, "fig1_order_parameters.png")}


def claim_stages(ev, name):
    res = stages_over_seeds(name, [d for d, _, _ in ev.data.get(name, [])])
    return {"claim": f"{name}: phi_o and phi_a reach deep minima together (paper: rev 11 and 38), then a "
                     "quick rise and a quasi-plateau", "shows": res["shows"],
            "verdict": res["verdict"], "figure": ev.shared(f"fig1_{name}.png")}


def claim_dissipation_lower(ev, name):
    total, _, where, end = ev.dissipation(name)
    return {"claim": f"{name}: total dissipation ~25 % lower in the final state than in the mixed start",
            "shows": where + total["shows"],
            "verdict": total["verdict"] + (f" (at {end:.0f} of the paper's 80-100 revolutions)" if end else ""),
            "figure": ev.shared(f"fig5_{name}.png")}


def claim_dissipation_by_class(ev, name):
    _, classes, where, _ = ev.dissipation(name)
    return {"claim": f"{name}: the drop carried by the small-large collisions most, small-small slightly, "
                     "large-large about constant", "shows": where + classes["shows"],
            "verdict": classes["verdict"], "figure": ev.shared(f"fig5_{name}.png")}


def claim_early_dissipation(ev, name):
    run = ev.first(name)
    res = early_dissipation_claim(runs.load_timeseries(run[0])) if run else {"shows": "no run",
                                                                              "verdict": f"not yet ({name})"}
    return {"claim": f"{name}: early dissipation flat (to rev {T('early_until_rev'):g}) despite considerable changes "
                     "in the individual contributions",
            "shows": (f"{name} seed0, " if run else "") + res["shows"], "verdict": res["verdict"],
            "figure": ev.own(run, "fig5_dissipation.png")}


def claim_oscillations(ev, name):
    res = oscillations_over_seeds(name, ev.data.get(name, []))
    return {"claim": f"{name}: fast oscillations of phi_a and phi_r in anti-phase (~1.5 rev), hardly visible "
                     "in phi_o", "shows": res["shows"], "verdict": res["verdict"],
            "figure": ev.shared(f"fig1_{name}.png")}


def claim_power(ev, name):
    """Power mostly at the cylinder, the end walls constant, the drop in the large particles (the
    contact fractions exist for segments run since they were recorded: scaled_d150 has them all)."""
    run = ev.first(name)
    dirs, tss = ev.seeds(name)
    if tss:
        walls = runs.load_table(run[0], layout.WALL_CONTACTS)
        res = power_claim(tss, walls if len(walls) else None)
        window = res.get("window")
        shows = (f"{name} {seed_words(dirs, window)}: " if window else "") + res["shows"]
        v = res["verdict"]
    else:
        shows, v = "no run", f"not yet ({name})"
    return {"claim": f"{name}: power mostly delivered at the cylinder, end walls about constant, the drop "
                     "carried by the large particles at the cylinder (fewer of them touching it)",
            "shows": shows, "verdict": v, "figure": ev.shared(f"fig6_{name}.png")}


def claim_same_final_state(ev):
    same = [d for name in ("scaled_d100", "seeds_d100") for d, _, _ in ev.data.get(name, [])]
    res = seeds_claim(same)
    return {"claim": "different seeds reach the same final state", "shows": f"D = 0.10 m: {res['shows']}",
            "verdict": res["verdict"], "figure": ev.shared("fig1_scaled_d100.png")}


# The claims, in the order of REPRODUCTION.md: (function, its arguments after the Evidence)
CLAIMS = ((claim_radial_first, ()), (claim_axial_at_the_ends, ()),
          *((claim_repose_at_the_ends, (name,)) for name in ("scaled_d100", "mono_small", "mono_large", "periodic")),
          (claim_periodic_no_axial, ()),
          *((claim_stages, (name,)) for name in ("scaled_d100", "scaled_d150")),
          *((claim_early_dissipation, (name,)) for name in ("scaled_d100", "scaled_d150")),
          *((f, (name,)) for name in ("scaled_d100", "scaled_d150")
            for f in (claim_dissipation_lower, claim_dissipation_by_class)),
          *((claim_oscillations, (name,)) for name in ("scaled_d100", "scaled_d150")),
          *((claim_power, (name,)) for name in ("scaled_d100", "scaled_d150")),
          (claim_same_final_state, ()))


def claims(data, results):
    """The rows of the claims table: {"claim", "shows", "verdict", "figure"} each (CLAIMS)."""
    ev = Evidence(data, results)
    return [f(ev, *args) for f, args in CLAIMS]


def seeds_timeseries(runs_of_study):
    """(run folders, timeseries) of a study's seeds that have rows, in seed order."""
    pairs = [(d, runs.load_timeseries(d)) for d, _, _ in runs_of_study]
    pairs = [(d, ts) for d, ts in pairs if ts is not None and len(ts)]
    return [d for d, _ in pairs], [ts for _, ts in pairs]


def seed_words(dirs, window):
    """'seed0' or 'seeds 0, 1, 2' for the runs a seed_changes result used (folders named seed<k>)."""
    used = [os.path.basename(dirs[k]).replace("seed", "") for k in (window["used"] if window else [])]
    left = len(dirs) - len(used)
    words = f"seed{used[0]}" if len(used) == 1 else "seeds " + ", ".join(used)
    return words + (f" ({left} shorter seed(s) left out)" if left and len(used) > 1 else "")


def literal_vs_merged(data):
    """Rows per run: each phi at t = 0 on the literal grid, with wall layers merged, and its random
    baseline; and the mean over the run of (merged - literal)."""
    rows = []
    for name in data:
        for run_dir, _, _ in data[name]:
            op = runs.load_order_parameters(run_dir)
            if not len(op) or "phi_o_literal" not in op or op["phi_o"].isna().all():
                continue
            row = {"run": f"{name}/{os.path.basename(run_dir)}"}
            for phi in ("phi_o", "phi_r", "phi_a"):
                row[phi] = (float(op[f"{phi}_literal"].iloc[0]), float(op[phi].iloc[0]), float(op[f"{phi}_random"].iloc[0]),
                            float((op[phi] - op[f"{phi}_literal"]).mean()))
            rows.append(row)
    return rows


# The paper's claims at its own scale (D/d = 75): each is judged, by the function beside it, once the
# run has reached the revolution it needs. judge(run_dir, summary, needs) -> what the run shows, ending
# in ": <verdict>".

def paper_radial_first(run_dir, summary, needs):
    value, unc = radial_minimum(run_dir)
    if value is None:
        return "no order parameters: not yet"
    return (f"phi_r's first-{T('radial_search_rev'):g}-rev minimum at rev {value:.2f} (+- {unc}): "
            + verdict(value, unc, T("radial_by_rev"), larger_is_reproduced=False))


def paper_repose(run_dir, summary, needs):
    rep = summary.get("repose") or {}
    if rep.get("end_minus_middle_deg") is None:
        return "no angle of repose in the analysis: not yet"
    value, unc = rep["end_minus_middle_deg"], rep["uncertainty_deg"]
    return (f"end - middle {value:+.1f} +- {unc:.1f} deg (rev {rep['from_rev']:.1f}-{rep['to_rev']:.1f}): "
            + range_verdict(value, unc, *T("paper_repose_deg")))


NO_TIMESERIES = "no timeseries: not yet"


def paper_early_dissipation(run_dir, summary, needs):
    ts = runs.load_timeseries(run_dir)
    if not len(ts):
        return NO_TIMESERIES
    res = early_dissipation_claim(ts, needs)
    return f"{res['shows']}: {res['verdict']}"


def paper_oscillations(run_dir, summary, needs):
    """The scaled drums' reading (oscillation_claim on the whole run's analysis), so that the scale
    table compares like with like; the paper sees the oscillations during the fast rises after its
    minima, so the row waits for the first one (rev 11) and a few revolutions of the rise."""
    res = oscillation_claim(summary.get("fast_oscillations"))
    return f"{res['shows']}: {res['verdict']}"


def paper_first_minimum(run_dir, summary, needs):
    """The first minimum of phi_o and of phi_a after the radial stage, read up to rev `needs` (so
    that a later one, the paper's second at rev 38, is not taken for it; stages.stage: one-revolution
    means, the rise after it to the 2 revolutions before `needs`): reproduced when both rise after
    it by more than 'sigmas' uncertainties, lie within minima_within_rev of each other and of the
    paper's rev 11; partly when they do all that at another revolution; not otherwise (a bed still
    falling has no minimum by that revolution)."""
    op = runs.load_order_parameters(run_dir)
    op = op[op["rev"] <= needs] if len(op) else op
    found = {c: stages.stage(op, c) for c in ("phi_o", "phi_a")} if len(op) else {}
    if not found or any(f is None for f in found.values()):
        return "order parameters too short: not yet"
    o, a = found["phi_o"], found["phi_a"]
    # (the lowest point is searched before the last revolutions, whose mean is the rise's end)
    rise_from = needs - T("last_rev")
    last = f"rev {rise_from:g}-{needs:g}"
    shows = "; ".join(f"{c} lowest before rev {rise_from:g} at rev {f['min_rev']:.1f} ({f['min_value']:.3f}), "
                      f"then {f['rise']:+.3f} +- {f['rise_uncertainty']:.3f} to {last}" for c, f in found.items())
    rises, together = first_minimum_parts(o, a)
    at_paper = all(abs(f["min_rev"] - T("paper_first_rev")) <= T("minima_within_rev") for f in (o, a))
    if not rises:
        return f"{shows}: not (no rise after the lowest point yet)"
    if not together:
        return f"{shows}: not (the two minima are apart)"
    return f"{shows}: " + ("reproduced" if at_paper else f"partly (together, but at rev {o['min_rev']:.1f} / "
                                                        f"{a['min_rev']:.1f})")


def paper_dissipation_relaxes(run_dir, summary, needs):
    """'Between revolutions 8 and 30 the total dissipation gradually relaxes to a quasi-stationary
    minimum' (fig. 5; the row quotes the overall ~25 %): the total's mean over the last_rev
    revolutions before rev early_until_rev against those before `needs`, block-mean uncertainties;
    verdict() on the relative drop against dissipation_drop."""
    ts = runs.load_timeseries(run_dir)
    if not len(ts):
        return NO_TIMESERIES
    table = energy.dissipation_table(ts)
    rev, values = table["rev"].to_numpy(dtype=float), table["diss_total"].to_numpy(dtype=float)
    w, start = T("last_rev"), T("early_until_rev")
    (first, u1), (last, u2) = (stages.window_mean(values, rev, (rev > end - w) & (rev <= end), T("rev_resolution"))
                               for end in (start, needs))
    rel, unc = (last - first) / first, float(np.hypot(u1, u2)) / first
    return (f"total, rev {start - w:g}-{start:g} -> {needs - w:g}-{needs:g}: {1e3 * first:.1f} -> {1e3 * last:.1f} "
            f"mW, {100 * rel:+.1f} +- {100 * unc:.1f} %: " + verdict(-rel, unc, T("dissipation_drop")))


def paper_power(run_dir, summary, needs):
    ts, walls = runs.load_timeseries(run_dir), runs.load_table(run_dir, layout.WALL_CONTACTS)
    if not len(ts):
        return NO_TIMESERIES
    res = power_claim(ts, walls if len(walls) else None)
    return f"{res['shows']}: {res['verdict']}"


def final_dissipation_claim(ts, before_rev=T("paper_second_rev"), window_rev=T("last_rev")):
    """'A final stationary state with an even lower energy dissipation rate than before the
    transition' (fig. 5; the state 'requiring the least work of all traversed states'): the total
    dissipation's mean over the last window_rev revolutions against the lowest centred window_rev
    running mean lying wholly before before_rev (the paper's second minimum), verdict() on how much
    lower the final one is (above 0 by 'sigmas' uncertainties, the final window's block-mean one
    for each of the two). Returns {"shows", "verdict"}; "not yet" until the run has a final window
    past before_rev."""
    table = energy.dissipation_table(ts)
    rev, values = table["rev"].to_numpy(dtype=float), table["diss_total"].to_numpy(dtype=float)
    if len(rev) < 2 or rev[-1] - window_rev < before_rev or rev[0] > before_rev - window_rev:
        return {"shows": f"needs a final {window_rev:g} rev past rev {before_rev:g}", "verdict": "not yet"}
    final, unc = stages.window_mean(values, rev, rev > rev[-1] - window_rev, T("rev_resolution"))
    smooth = energy.running_mean(table, ["diss_total"], window_rev)["diss_total"].to_numpy()
    earlier = np.flatnonzero((rev >= window_rev / 2) & (rev <= before_rev - window_rev / 2))
    k = earlier[np.argmin(smooth[earlier])]
    u = float(np.hypot(unc, unc))
    return {"shows": f"dissipation over the last {window_rev:g} rev {1e3 * final:.1f} mW, the lowest {window_rev:g}-rev "
                     f"mean before rev {before_rev:g} {1e3 * smooth[k]:.1f} mW (at rev {rev[k]:.1f}): "
                     f"{1e3 * (smooth[k] - final):+.1f} +- {1e3 * u:.1f} mW lower",
            "verdict": verdict(float(smooth[k] - final), u, 0.0)}


def paper_second_cycle(run_dir, summary, needs):
    """Two parts: the stages claim (two deep minima of phi_o and phi_a together, stages_claim) and
    the final state's dissipation below every earlier one (final_dissipation_claim). Both
    reproduced: reproduced; one of them reproduced or partly: partly; else not."""
    op, ts = runs.load_order_parameters(run_dir), runs.load_timeseries(run_dir)
    if not len(op) or not len(ts):
        return "no order parameters or timeseries: not yet"
    parts = [stages_claim(op), final_dissipation_claim(ts)]
    both = all(p["verdict"] == "reproduced" for p in parts)
    some = any(p["verdict"].startswith(("reproduced", "partly")) for p in parts)
    return "; ".join(p["shows"] for p in parts) + ": " + ("reproduced" if both else "partly" if some else "not")


FIRST_RISE_REV = 15.0  # the paper's first minimum (rev 11) and four revolutions of the fast rise after it
PAPER_SCALE_CLAIMS = (  # (claim, the revolution it needs, its judge)
    ("radial segregation first: phi_r has its minimum by ~2.5 revolutions", 5.0, paper_radial_first),
    ("the end walls' angle of repose 4-6 deg above the middle's", 2.5, paper_repose),
    ("early dissipation flat despite considerable changes in the individual contributions", T("early_until_rev"),
     paper_early_dissipation),
    ("fast oscillations of phi_a and phi_r in anti-phase, period ~1.5 rev, in the rise after the first minimum",
     FIRST_RISE_REV, paper_oscillations),
    ("first minimum of phi_o and phi_a at rev 11", FIRST_RISE_REV, paper_first_minimum),
    ("dissipation relaxes between rev 8 and 30 (~25 % lower)", 30.0, paper_dissipation_relaxes),
    ("power to the large particles at the cylinder falls as they leave it", 30.0, paper_power),
    ("second cycle: phi_o minimum at rev 38; minimal-dissipation final state", 45.0,
     paper_second_cycle),
)


def campaign_cost(meta):
    """Revolutions, wall hours, rev/h and CPU-hours per revolution of a run's ended sessions
    (meta.json "sessions"), by CPU model (the session's build; "not recorded" before sessions kept it) and
    thread count."""
    by = {}
    for s in meta.get("sessions") or ():
        if "ended" not in s or not s.get("wall_s"):
            continue
        key = ((s.get("build") or {}).get("cpu") or "not recorded", int(s.get("threads") or 1))
        revs, hours = by.get(key, (0.0, 0.0))
        by[key] = (revs + s["to_rev"] - s["from_rev"], hours + s["wall_s"] / 3600)
    return [{"cpu": cpu, "threads": nt, "revs": revs, "hours": hours, "rate": revs / hours,
             "cpu_hours_per_rev": nt * hours / revs} for (cpu, nt), (revs, hours) in sorted(by.items()) if revs > 0]


def paper_scale_rows(run):
    """The paper-scale section: each claim, the revolution it needs, and what the paper run shows
    so far (run: (run_dir, analysis summary, row) of paper seed0, or None): its judge's words once
    the run has reached that revolution."""
    done = float(run[1].get("revolutions_done") or 0) if run else 0.0
    rows = []
    for claim, needs, judge in PAPER_SCALE_CLAIMS:
        shows = ("no run" if not run else judge(run[0], run[1], needs) if done >= needs
                 else f"not yet (rev {done:.2f} of {needs:g})")
        rows.append({"claim": claim, "needs": needs, "shows": shows})
    return rows


# The drums of the scale table (REPRODUCTION.md), smallest first; seed0 of each, all read with the
# same windows and definitions
SCALE_STUDIES = ("scaled_d100", "scaled_d150", "paper")
SCALE_WINDOW_REV = T("last_rev")  # the first and the last windows of the energy changes
PERIOD_NEED_REV = 10.0  # the phi_a period is read from this revolution on (2.5 of the longest period searched, 4 rev)


def fmt_change(first, last, unc):
    """'+4.3 +- 3.3 %' of a window_change result, or why there is none."""
    if not np.isfinite(first):
        return f"needs {2 * SCALE_WINDOW_REV:g} rev"
    return f"{100 * (last - first) / first:+.1f} +- {100 * unc / abs(first):.1f} %"


def scale_row(run):
    """One drum of the scale table from (run_dir, analysis summary, row) of its seed0: D/d (d the
    small diameter), particles, revolutions, the deepest phi_o and phi_a (quarter-revolution means)
    and their revolutions, phi_r's minimum in the first 5 revolutions, the change of the total
    dissipation and of the power to the large particles at the cylinder from the first 2 to the
    last 2 revolutions, the end - middle angle of repose and the phi_a oscillation period."""
    run_dir, summary, _ = run
    meta = runs.load_meta(run_dir)
    p = meta["params"]
    op = runs.load_order_parameters(run_dir)
    row = {"study": meta["study"], "D/d": p["D"] / (2 * p["radius_small"]), "particles": meta["n_small"] + meta["n_large"],
           "rev": float(meta.get("revolutions_done") or 0)}
    for phi in ("phi_o", "phi_a"):
        col = f"{phi}_smooth" if f"{phi}_smooth" in op else phi
        if len(op):
            k = op[col].idxmin()
            row[phi] = f"{op.loc[k, col]:.3f} at rev {op.loc[k, 'rev']:.1f}" + \
                (" (still falling)" if op.loc[k, "rev"] > row["rev"] - 0.25 else "")
    value, _ = radial_minimum(run_dir)
    if value is not None:
        short = row["rev"] < T("radial_search_rev")
        row["phi_r_early"] = f"rev {value:.2f}" + (f" (of {row['rev']:.1f})" if short else "")
    ts = runs.load_timeseries(run_dir)
    if len(ts):
        row["dissipation"] = fmt_change(*window_change(energy.dissipation_table(ts), "diss_total", SCALE_WINDOW_REV))
        row["power_cyl_large"] = fmt_change(*window_change(energy.power_table(ts), "power_cyl_large",
                                                           SCALE_WINDOW_REV))
    rep = summary.get("repose") or {}
    if rep.get("end_minus_middle_deg") is not None:
        row["end_minus_middle"] = f"{rep['end_minus_middle_deg']:+.1f} +- {rep['uncertainty_deg']:.1f} deg"
    pa = (summary.get("fast_oscillations") or {}).get("period_a") or {}
    row["period_a"] = (f"needs {PERIOD_NEED_REV:g} rev" if row["rev"] < PERIOD_NEED_REV
                       else f"{pa['period_rev']:.2f} rev (p = {pa['p_value']:.2f})" if pa.get("period_rev")
                       else f"none ({pa.get('reason') or 'too short'})")
    return row


SCALE_COLUMNS = (("D/d", "D/d"), ("particles", "particles"), ("rev", "rev reached"), ("phi_o", "deepest phi_o"),
                 ("phi_a", "deepest phi_a"), ("phi_r_early", "phi_r minimum (first 5 rev)"),
                 ("dissipation", "total dissipation, first 2 -> last 2 rev"),
                 ("power_cyl_large", "power to the large at the cylinder, first 2 -> last 2 rev"),
                 ("end_minus_middle", "end - middle angle of repose (last 2 rev)"),
                 ("period_a", "phi_a oscillation period"))


def scale_lines(data):
    """The scale table (markdown lines): one row per drum of SCALE_STUDIES that has a run."""
    rows = [scale_row(data[name][0]) for name in SCALE_STUDIES if data.get(name)]
    lines = ["| study | " + " | ".join(title for _, title in SCALE_COLUMNS) + " |",
             "|---" * (len(SCALE_COLUMNS) + 1) + "|"]
    for r in rows:
        cells = [f"{r['D/d']:.3g}", f"{r['particles']:,}", f"{r['rev']:.2f}"] + \
                [str(r.get(key, "")) for key, _ in SCALE_COLUMNS[3:]]
        lines.append(f"| {r['study']} seed0 | " + " | ".join(cells) + " |")
    return lines


def write(results, out):
    data = collect(results)
    fig_dir = os.path.join(results, "reproduction")
    os.makedirs(fig_dir, exist_ok=True)
    written = []
    for name in ("scaled_d100", "scaled_d150", "seeds_d100"):
        ops = [op for op in (runs.load_order_parameters(d) for d, _, _ in data.get(name, [])) if len(op)]
        if ops:
            path = os.path.join(fig_dir, f"fig1_{name}.png")
            figures.save(fig1_seed_band(ops, f"{name}: order parameters, {len(ops)} run(s)"), path)
            written.append(path)
    for name in ("scaled_d100", "scaled_d150"):
        tss = [runs.load_timeseries(d) for d, _, _ in data.get(name, [])]
        tss = [t for t in tss if len(t)]
        if not tss:
            continue
        power_columns = {**{c: f"cylinder, {sp}" for c, sp in energy.POWER_CYLINDER.items()},
                         **{c: f"end walls, {sp}" for c, sp in energy.POWER_END_WALLS.items()}, "power_total": "total"}
        for stem, table, columns, ylabel in (
                ("fig5", energy.dissipation_table, dict(energy.DISSIPATION, diss_total="total"), "dissipation [W]"),
                ("fig6", energy.power_table, power_columns, "power [W]")):
            path = os.path.join(fig_dir, f"{stem}_{name}.png")
            figures.save(fig_energy_seed_means([table(t) for t in tss], columns,
                                               f"{name}: {stem} over {len(tss)} run(s)", ylabel), path)
            written.append(path)
    profiles = {}
    for name in ("scaled_d100", "mono_small", "mono_large", "periodic"):
        for d, _, _ in data.get(name, [])[:1]:
            profile = runs.load_table(d, layout.REPOSE_PROFILE)
            if len(profile):
                profiles[name] = (profile, runs.load_meta(d)["params"]["L"])
    if profiles:
        path = os.path.join(fig_dir, "repose_profiles.png")
        figures.save(fig_repose_side_by_side(profiles), path)
        written.append(path)
    table = pd.DataFrame([r for name in data for _, _, r in data[name]])
    lines = ["# Reproduction of Arntz et al.: claim by claim", "",
             "Written by `./run_all.sh report` (analysis/reproduction.py) from the committed runs; "
             "rerun it when runs have gone on. Scaled drums (D/d ≈ 25 at D = 0.10 m instead of 75) may "
             "change the time scale of segregation and its outcome (compare the scaled_d100 and scaled_d150 rows, D/d ≈ 25 "
             "and 37: the depth and timing of the minima of the order parameters and the period of the fast oscillations); "
             "the paper runs 80–100 revolutions; what a paper-scale revolution costs is under \"At the "
             "paper's scale\", measured by the campaign's own sessions.", "",
             "| claim | what the runs show | verdict | figure |", "|---|---|---|---|"]
    here = os.path.dirname(os.path.abspath(out))
    lines += [f"| {c['claim']} | {c['shows']} | {c['verdict']} | "
              + (f"`{os.path.relpath(c['figure'], here)}`" if c.get("figure") else "") + " |"
              for c in claims(data, results)]
    lines += ["", "### What the verdicts mean", "",
              "Each claim is a function of analysis/reproduction.py (`CLAIMS`, in this order); the numbers it "
              "judges by are these (`THRESHOLDS`). A verdict on a number with an uncertainty: *reproduced* when it "
              "is beyond the threshold by more than `sigmas` uncertainties, *not* when short of it by more, "
              "*partly* in between; a claim of several parts: *reproduced* when all hold, *partly* when the first "
              "and one other do; *not yet* when the runs are too short to say.", ""] + threshold_lines()
    paper = data.get("paper", [None])[0]
    lines += ["", "## At the paper's scale (D/d = 75, 41,769 particles)", "",
              "paper seed0, the campaign's run (`./run_all.sh run paper`): each claim, the revolution it needs "
              "before it can be judged, and where the run is.", "",
              "| claim | needs rev | paper seed0 |", "|---|---|---|"]
    lines += [f"| {r['claim']} | {r['needs']:g} | {r['shows']} |" for r in paper_scale_rows(paper)]
    cost = campaign_cost(runs.load_meta(paper[0])) if paper else []
    if cost:
        lines += ["", "What a revolution has cost, from meta.json's sessions (wall time of each session, the CPU "
                      "it ran on, threads; beside other work or alone, as each session's notes say):", "",
                  "| CPU | threads | revolutions | hours | rev/h | CPU-hours per rev |", "|---|---|---|---|---|---|"]
        lines += [f"| {c['cpu']} | {c['threads']} | {c['revs']:.2f} | {c['hours']:.1f} | {c['rate']:.2f} | "
                  f"{c['cpu_hours_per_rev']:.2f} |" for c in cost]
    lines += ["", "## How the phenomena grow with the drum", "",
              "seed0 of each drum, the same windows and definitions (quarter-revolution means of the order "
              "parameters; energy changes from the first to the last 2 revolutions reached, with block-mean "
              "uncertainties; the paper's drum as far as its run has got). Paper: phi_r minimum by ~2.5 rev, "
              "phi_o/phi_a minima at rev 11 and 38, dissipation ~25 % lower at the end, the end walls' angle "
              "4-6 deg above the middle, phi_a period ~1.5 rev.", ""] + scale_lines(data)
    lines += ["", "## Runs", "", "| study | seed | state | revolutions | energy closure |", "|---|---|---|---|---|"]
    for _, r in table.iterrows():
        lines.append(f"| {r['study']} | {r['seed']} | {r['state']} | {r['revolutions_done']:.2f} | "
                     f"{r.get('energy_balance_error', float('nan')):+.1e} |")
    lines += ["", "## Order parameters: literal grid vs wall layers", "",
              "At t = 0 (the settled, randomly mixed bed): literal grid (the paper's, from the walls) → wall layers "
              "merged (analysis/order_parameters.py), with the random-mixing expectation for the same cells; and the mean "
              "over all snapshots of merged − literal.", "",
              "| run | φ_o at 0 | φ_r at 0 | φ_a at 0 | mean Δφ_o | mean Δφ_r | mean Δφ_a |", "|---|---|---|---|---|---|---|"]
    for r in literal_vs_merged(data):
        cells = [f"{r[p][0]:.3f} → {r[p][1]:.3f} (random {r[p][2]:.3f})" for p in ("phi_o", "phi_r", "phi_a")]
        lines.append(f"| {r['run']} | " + " | ".join(cells) + " | " +
                     " | ".join(f"{r[p][3]:+.3f}" for p in ("phi_o", "phi_r", "phi_a")) + " |")
    lines += ["", "## Figures", ""] + [f"- `{os.path.relpath(f, os.path.dirname(out))}`" for f in written]
    with open(out + ".part", "w") as f:
        f.write("\n".join(lines) + "\n")
    os.replace(out + ".part", out)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(prog="reproduction", description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", default=layout.RESULTS)
    ap.add_argument("--out", default=os.path.join(layout.ROOT, "REPRODUCTION.md"))
    args = ap.parse_args(argv)
    print(f"wrote {write(args.results, args.out)}")
    return 0


if __name__ == "__main__":
    sys.exit(runs.cli("reproduction", main))
