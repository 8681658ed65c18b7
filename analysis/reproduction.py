"""The reproduction report: every run's analysis brought up to date, REPRODUCTION.md, its figures
under results/reproduction/ and the machine-readable results/reproduction/claims.json.

    /usr/bin/python3 -m analysis.reproduction [--results DIR] [--out FILE]    (./run_all.sh report)

Each run is read once (runs.RunTables) and its timeline found (analysis/timeline.py: the paper's
sequence of states, where this run shows them). Each claim is a judge of analysis/claims/ that
returns a Verdict (analysis/verdicts.py), judged on the window where the paper places it on the
run's own timeline; when a stage came is a row of its own. A claim judged seed by seed is one
Verdict over the seeds (verdicts.over_seeds). REPRODUCTION.md and claims.json are both written
from the Verdicts. Adding a claim: a judge in analysis/claims/ and a place in claims.SEQUENCE (the
sequence of states, on every drum) or a line in ROWS.
Plain numpy/pandas/matplotlib.
"""
import argparse
import os
import sys

import numpy as np

from analysis import claims, energy, figures, report, runs, scale_table, verdicts
from analysis.verdicts import T, Verdict, threshold_lines
from yade_scripts import layout

STUDIES = ("scaled_d100", "scaled_d150", "seeds_d100", "periodic", "mono_small", "mono_large", "paper",
           "paper_mono_large", "paper_periodic")
SEQUENCE_STUDIES = ("scaled_d100", "scaled_d150", "paper")  # the drums the paper's sequence is judged on
REPOSE_STUDIES = ("scaled_d100", "mono_small", "mono_large", "periodic", "paper_mono_large", "paper_periodic")
# The periodic controls and the walled drum each is judged against (its seed0): claims.CONTROL_SEQUENCE
CONTROLS = {"periodic": "scaled_d100", "paper_periodic": "paper"}

# The rows of the claims table, in the paper's order: (judge of analysis/claims/, the studies it is judged on)
ROWS = tuple((judge, SEQUENCE_STUDIES) for judge in claims.SEQUENCE) + (
    (claims.paper_repose, ("paper", "paper_mono_large")),
    (claims.repose_at_the_ends, REPOSE_STUDIES),
) + tuple((judge, tuple(CONTROLS)) for judge in claims.CONTROL_SEQUENCE)


def collect(results):
    """{study: [runs.RunTables]} of every run of STUDIES, each analysis brought up to date first
    and its tables handed on (report.analysed_run). Every other run under results (the demo's
    reference, a comparison run, a sweep's) is brought up to date too, so that no committed folder
    keeps figures of older code; the report judges none of them."""
    for name in runs.studies_with_runs(results):
        if name not in STUDIES:
            for d in runs.run_dirs(name, results):
                report.analyse_run(d)
    return {name: [report.analysed_run(d) for d in runs.run_dirs(name, results)]
            for name in STUDIES if runs.run_dirs(name, results)}


def figure_of(judge, name, run, results):
    """The figure a claim's row points to (claims.FIGURE_OF: the judge's kind of figure): the
    study's in results/reproduction/ where the report draws one (REPORT_FIGURES: several seeds, the
    repose profiles side by side), else the run's own (RUN_FIGURES)."""
    kind = claims.FIGURE_OF[judge]
    if kind in figures.REPORT_FIGURES:
        shared = os.path.join(results, "reproduction", figures.report_figure(kind, name))
        if os.path.exists(shared) or "{study}" not in figures.REPORT_FIGURES[kind]:
            return shared
    return os.path.join(run.path, layout.FIGURES, figures.RUN_FIGURES[kind])


def study_verdict(judge, name, runs_of_study, results, walled=None):
    """The Verdict of one judge on one study: each seed's, then one over the seeds; a control's
    judge (claims.CONTROL_SEQUENCE) against its walled drum's seed0 (walled)."""
    control = judge in claims.CONTROL_SEQUENCE
    each = [judge(r, walled) if control else judge(r) for r in runs_of_study]
    v = verdicts.over_seeds(each[0].claim if each else judge.__name__, each)
    v.figure = figure_of(judge, name, runs_of_study[0], results) if runs_of_study else ""
    return v


def same_final_state(runs_of_d100):
    """'Different seeds reach the same final state': phi_a over each seed's final window (seeds
    whose timeline has reached it), reproduced when the spread over the seeds is within 'sigmas' of
    their own uncertainty (the comparison printed, unrounded)."""
    claim = "different seeds reach the same final state (phi_a over the final window)"
    done = [r for r in runs_of_d100 if claims.final_window(r) and len(r.order_parameters)]
    if len(done) < 2:
        return verdicts.not_yet(claim, "two or more seeds in their final state",
                                runs=[r.name for r in runs_of_d100])
    means, uncs = zip(*(claims.window_mean(r.order_parameters, "phi_a", *claims.final_window(r)) for r in done))
    spread, own = float(np.std(means, ddof=1)), float(np.sqrt(np.mean(np.square(uncs))))
    word = "reproduced" if spread <= T("sigmas") * max(own, 1e-3) else "not"
    why = f"spread {spread:.4f} {'<=' if word == 'reproduced' else '>'} {T('sigmas'):g} x {own:.4f} = {T('sigmas') * own:.4f}"
    left = len(runs_of_d100) - len(done)
    return Verdict(claim, word, why=why, runs=[r.name for r in done],
                   shows=f"{len(done)} seeds: phi_a = " + ", ".join(f"{m:.3f}" for m in means)
                         + f" (spread {spread:.4f}, each +- {own:.4f})" + (f"; {left} seed(s) not there yet" if left else ""),
                   numbers={"spread": (spread, None), "own": (own, None)})


def all_verdicts(data, results):
    """[(study, Verdict)] in the order of ROWS, then the seeds' final state."""
    out = []
    for judge, studies in ROWS:
        for name in studies:
            rs = data.get(name, [])
            walled = (data.get(CONTROLS.get(name)) or [None])[0]
            out.append((name, study_verdict(judge, name, rs, results, walled) if rs else
                        verdicts.not_yet(judge.__name__.replace("_", " "), f"a {name} run")))
    d100 = data.get("scaled_d100", []) + data.get("seeds_d100", [])
    out.append(("scaled_d100 + seeds_d100", same_final_state(d100)))
    return out


def literal_vs_merged(data):
    """Rows per run: each phi at t = 0 on the literal grid, with wall layers merged, and its random
    baseline; and the mean over the run of (merged - literal)."""
    rows = []
    for name in data:
        for run in data[name]:
            op = run.order_parameters
            if not len(op) or "phi_o_literal" not in op or op["phi_o"].isna().all():
                continue
            row = {"run": run.name}
            for phi in ("phi_o", "phi_r", "phi_a"):
                row[phi] = (float(op[f"{phi}_literal"].iloc[0]), float(op[phi].iloc[0]), float(op[f"{phi}_random"].iloc[0]),
                            float((op[phi] - op[f"{phi}_literal"]).mean()))
            rows.append(row)
    return rows


def write_figures(data, fig_dir):
    written = []
    for name in ("scaled_d100", "scaled_d150", "seeds_d100"):
        ops = [r.order_parameters for r in data.get(name, []) if len(r.order_parameters)]
        if ops:
            path = os.path.join(fig_dir, figures.report_figure("order_parameters", name))
            figures.save(figures.fig1_seed_band(ops, f"{name}: order parameters, {len(ops)} run(s)"), path)
            written.append(path)
    power_columns = {**{c: f"cylinder, {sp}" for c, sp in energy.POWER_CYLINDER.items()},
                     **{c: f"end walls, {sp}" for c, sp in energy.POWER_END_WALLS.items()}, layout.POWER_TOTAL: "total"}
    for name in ("scaled_d100", "scaled_d150"):
        rs = [r for r in data.get(name, []) if len(r.timeseries)]
        if not rs:
            continue
        for kind, attr, columns, ylabel in (
                ("dissipation", "dissipation", {**energy.DISSIPATION, layout.DISS_TOTAL: "total"}, "dissipation [W]"),
                ("power", "power", power_columns, "power [W]")):
            path = os.path.join(fig_dir, figures.report_figure(kind, name))
            figures.save(figures.fig_energy_seed_means([getattr(r, attr) for r in rs], columns,
                                               f"{name}: {kind} over {len(rs)} run(s)", ylabel), path)
            written.append(path)
    for name in SEQUENCE_STUDIES:
        if data.get(name):
            path = os.path.join(fig_dir, figures.report_figure("timeline", name))
            figures.save(figures.fig_timeline(data[name][0]), path)
            written.append(path)
    shown = [(name, data[name][0]) for name in SEQUENCE_STUDIES + ("paper_periodic",)
             if data.get(name) and data[name][0].bidisperse]
    if shown:
        path = os.path.join(fig_dir, figures.report_figure("space_time"))
        figures.save(figures.fig_space_time_side_by_side(shown), path)
        written.append(path)
    profiles = {name: (data[name][0].repose_profile, data[name][0].params["L"])
                for name in REPOSE_STUDIES + ("paper",) if data.get(name) and len(data[name][0].repose_profile)}
    if profiles:
        path = os.path.join(fig_dir, figures.report_figure("repose_profile"))
        figures.save(figures.fig_repose_side_by_side(profiles), path)
        written.append(path)
    return written


def claim_lines(judged, here):
    lines = ["| claim | drum | what the run shows | verdict | figure |", "|---|---|---|---|---|"]
    for name, v in judged:
        fig = f"`{os.path.relpath(v.figure, here)}`" if v.figure else ""
        cells = (v.claim, name, v.shows, v.text)  # a '|' inside a cell (|x|) would split it: escaped
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + f" | {fig} |")
    return lines


def intro_lines():
    """REPRODUCTION.md's title, how it is made and read, and the timelines' heading."""
    return ["# Reproduction of Arntz et al.: claim by claim, on each run's own timeline", "",
             "Written by `./run_all.sh report` (analysis/reproduction.py) from the committed runs; rerun it when "
             "runs have gone on; the same verdicts are in `results/reproduction/claims.json`. The paper describes a "
             "sequence of states (mixed -> radial -> axial, a common minimum of phi_o and phi_a, a fast rise with "
             "fast oscillations, a quasi-plateau, a second cycle, a final state of least dissipation), with the "
             "revolutions of its one run. Each run's own timeline is found first (analysis/timeline.py); each claim "
             "is then judged in the window where the paper places it on that timeline, and *when* a stage came is a "
             "row of its own against the paper's revolution, so that a late phenomenon reads as late, not as absent. "
             "No window contains the spin-up. A stage a running run has not reached waits (not yet) until even the "
             "earliest revolution it could still be placed at is late; then its timing row reads 'late by at least'. "
             "The periodic controls (no end walls) are judged against their walled drum's seed0 over the same "
             "revolutions, as far as the control has got. Scaled drums (D/d ≈ 25 and 37 instead of 75) may change "
             "the time scale of segregation and its outcome.", "",
             "## The runs' timelines", "",
             "Each stage found in seed0 of each drum (revolution +- its uncertainty: the width of the trough for a "
             f"minimum), or not reached; figures `results/reproduction/{figures.report_figure('timeline', '<study>')}`.", ""]


def write(results, out):
    runs.results_folder(results, then=f"{os.path.basename(out)} was not written")
    runs.check_out(out)  # before every run is analysed
    runs.check_out(os.path.join(results, "reproduction"), folder=True)
    data = collect(results)
    if not data:
        raise runs.RunDataError(f"--results {results!r}: no runs of {', '.join(STUDIES)} in it; "
                                f"{os.path.basename(out)} was not written (it would report no runs)")
    fig_dir = os.path.join(results, "reproduction")
    os.makedirs(fig_dir, exist_ok=True)
    here = os.path.dirname(os.path.abspath(out))
    layout.remove_stale_temporaries(fig_dir, here)  # a killed report's
    written = write_figures(data, fig_dir)
    judged = all_verdicts(data, results)
    claims = [{"study": name, **v.as_dict(), "figure": os.path.relpath(v.figure, here) if v.figure else ""}
              for name, v in judged]
    lines = intro_lines()
    lines += scale_table.timeline_lines(data)
    lines += ["", "The large-particle fraction along the axis against revolution (24 slices; the whole bed above, "
              "the free-surface layer below; dashed: the common minima; a thinned folder keeps one snapshot per "
              "revolution): the bands forming, moving and merging.", "",
              f"![space-time]({os.path.relpath(os.path.join(fig_dir, figures.report_figure('space_time')), here)})"]
    lines += ["", "## Claims", ""] + claim_lines(judged, here)
    lines += ["", "### What the verdicts mean", "",
              "Each claim is a judge of analysis/claims/ (ROWS of analysis/reproduction.py, in this order); a study "
              "with several seeds is judged seed by seed (reproduced when at least `seed_share` of the seeds are). A "
              "number against a threshold: *reproduced* when beyond it by more than `sigmas` uncertainties, *not* when "
              "short of it by more, *partly* in between; the comparison is printed after the word. A claim of several "
              "parts: each part printed yes / no; *reproduced* when all hold, *partly* when the first and one other do "
              "(of two parts: the first); *not yet* names the stage the run has not reached. The thresholds "
              "(analysis/verdicts.py, `THRESHOLDS`):", ""] + threshold_lines()
    paper = data.get("paper", [None])[0]
    cost = scale_table.campaign_cost(paper.meta) if paper else []
    if cost:
        lines += ["", "## What a paper-scale revolution has cost", "",
                  "From paper seed0's meta.json sessions (wall time of each session, the CPU it ran on, threads; beside "
                  "other work or alone, as each session's notes say):", "",
                  "| CPU | threads | revolutions | hours | rev/h | CPU-hours per rev |", "|---|---|---|---|---|---|"]
        lines += [f"| {c['cpu']} | {c['threads']} | {c['revs']:.2f} | {c['hours']:.1f} | {c['rate']:.2f} | "
                  f"{c['cpu_hours_per_rev']:.2f} |" for c in cost]
    lines += ["", "## How the phenomena grow with the drum", "",
              "seed0 of each drum, read by the same timeline and judges (the paper's drum as far as its run has "
              f"got). Paper: phi_r minimum by ~{T('radial_by_rev'):g} rev, common minima at rev "
              f"{T('paper_first_rev'):g} and {T('paper_second_rev'):g}, the dissipation relaxing from rev "
              f"{T('paper_relaxation_rev'):g} and ~{100 * T('paper_drop'):g} % lower at the end, the end walls' angle "
              f"{T('paper_repose_deg')[0]:g}-{T('paper_repose_deg')[1]:g} deg above the middle, period "
              f"~{T('paper_period_rev'):g} rev.", ""]
    lines += scale_table.scale_lines(data)
    lines += ["", "## Runs", "", "| study | seed | state | revolutions | energy closure |", "|---|---|---|---|---|"]
    for name in data:
        for r in data[name]:
            err = (r.summary.get("energy_balance_timeseries") or {}).get("relative_error")
            lines.append(f"| {r.meta['study']} | {r.meta['seed']} | {r.state} | {r.revolutions_done:.2f} | "
                         + (f"{err:+.1e}" if err is not None else "-") + " |")
    lines += ["", "## Order parameters: literal grid vs wall layers", "",
              "At t = 0 (the settled, randomly mixed bed): literal grid (the paper's, from the walls) → wall layers "
              "merged (analysis/order_parameters.py), with the random-mixing expectation for the same cells; and the mean "
              "over all snapshots of merged − literal.", "",
              "| run | φ_o at 0 | φ_r at 0 | φ_a at 0 | mean Δφ_o | mean Δφ_r | mean Δφ_a |", "|---|---|---|---|---|---|---|"]
    for r in literal_vs_merged(data):
        cells = [f"{r[p][0]:.3f} → {r[p][1]:.3f} (random {r[p][2]:.3f})" for p in ("phi_o", "phi_r", "phi_a")]
        lines.append(f"| {r['run']} | " + " | ".join(cells) + " | " +
                     " | ".join(f"{r[p][3]:+.3f}" for p in ("phi_o", "phi_r", "phi_a")) + " |")
    lines += ["", "## Figures", ""] + [f"- `{os.path.relpath(f, here)}`" for f in written]
    layout.write_texts({os.path.join(fig_dir, "claims.json"): layout.json_text(claims),
                    out: "\n".join(lines) + "\n"})
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(prog="reproduction", description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", default=layout.RESULTS, help="the results folder the run folders are in (default: results/ of the project)")
    ap.add_argument("--out", default=os.path.join(layout.ROOT, "REPRODUCTION.md"),
                    help="the report's file (default: REPRODUCTION.md of the project)")
    args = ap.parse_args(argv)
    print(f"wrote {write(args.results, args.out)}")
    return 0


if __name__ == "__main__":
    sys.exit(runs.cli("reproduction", main))
