"""How the phenomena grow with the drum (REPRODUCTION.md's scale table) and what a paper-scale
revolution has cost (from meta.json's sessions). Every number of a row comes from the run's
timeline (analysis/timeline.py: one definition of a minimum, windows from the end of the
spin-up) or from its analysis summary. Plain numpy/pandas.
"""
from analysis import claims
from analysis.verdicts import T

# The drums of the scale table, smallest first, and the paper's drum's periodic control; seed0 of each
SCALE_STUDIES = ("scaled_d100", "scaled_d150", "paper", "paper_periodic")


def at(m):
    return f"rev {m['rev']:.1f} +- {m['uncertainty']:.1f}" if m else "-"


def radial_at(tl):
    """phi_r's first minimum as both tables print it (claims.radial_note after it when phi_r does not
    rise from it)."""
    return at(tl.get("radial")) + claims.radial_note(tl)


def scale_row(run):
    """One drum (a runs.RunTables) of the scale table."""
    p, tl = run.params, run.timeline
    row = {"study": run.meta["study"], "D/d": p["D"] / (2 * p["radius_small"]),
           "particles": run.meta["n_small"] + run.meta["n_large"], "rev": run.revolutions_done}
    su = tl.get("spin_up")
    row["spin_up"] = f"rev {su['rev']:.2f}" if su else "-"
    row["radial"] = radial_at(tl)
    cycles = tl.get("cycles") or []
    for k, key in enumerate(("first", "second")):
        if len(cycles) > k:
            c = cycles[k]
            row[key] = (f"{at(c)} (phi_o {c['phi_o']['value']:.3f}, phi_a {c['phi_a']['value']:.3f}); rise to rev "
                        f"{c['rise']['to_rev']:.1f}" + ("" if c["rise"]["ended"] else ", going on"))
        else:
            low = tl.get("lowest") or {}
            row[key] = ("none standing out; lowest phi_o " + at(low.get("phi_o")) if k == 0 and low.get("phi_o")
                        else "none standing out")
    rel = tl.get("relaxation") or {}
    row["relaxation"] = (f"from rev {rel['rev']:.1f} +- {rel['uncertainty']:.1f}" if rel.get("rev") is not None
                         else "none")
    for key, judge in (("final_drop", claims.final_drop), ("power", claims.power),
                       ("oscillations", claims.oscillation_period), ("repose", claims.repose_at_the_ends)):
        v = judge(run)
        row[key] = (v.shows.split(": ", 1)[-1] if v.word != "not yet" else f"waits for {v.waits_for}")
    return row


SCALE_COLUMNS = (("D/d", "D/d"), ("particles", "particles"), ("rev", "rev reached"), ("spin_up", "spin-up ends"),
                 ("radial", "phi_r first minimum"), ("first", "first common minimum of phi_o, phi_a"),
                 ("second", "second common minimum"), ("relaxation", "dissipation leaves its early level"),
                 ("final_drop", "dissipation, mixed start -> final state"),
                 ("power", "power, mixed start -> relaxed state"), ("oscillations", "fast oscillations in the rise"),
                 ("repose", "end - middle angle of repose"))


def scale_lines(runs_by_study):
    """The scale table (markdown lines): one row per drum of SCALE_STUDIES that has a run."""
    rows = [scale_row(runs_by_study[name][0]) for name in SCALE_STUDIES if runs_by_study.get(name)]
    lines = ["| study | " + " | ".join(title for _, title in SCALE_COLUMNS) + " |",
             "|---" * (len(SCALE_COLUMNS) + 1) + "|"]
    for r in rows:
        cells = [f"{r['D/d']:.3g}", f"{r['particles']:,}", f"{r['rev']:.2f}"] + \
                [str(r.get(key, "")) for key, _ in SCALE_COLUMNS[3:]]
        lines.append(f"| {r['study']} seed0 | " + " | ".join(cells) + " |")
    return lines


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


def timeline_lines(runs_by_study, studies=SCALE_STUDIES):
    """The run timelines side by side (markdown lines): each stage's revolution on each drum's seed0."""
    shown = [(name, runs_by_study[name][0]) for name in studies if runs_by_study.get(name)]
    stages = (("end of the spin-up", lambda tl: f"rev {tl['spin_up']['rev']:.2f} +- {tl['spin_up']['uncertainty']:.2f}"
               if tl.get("spin_up") else "-", "-"),
              ("phi_r's first minimum", radial_at, f"~{T('radial_by_rev'):g}"),
              ("the dissipation leaves its early level", lambda tl: (
                  f"rev {tl['relaxation']['rev']:.1f} +- {tl['relaxation']['uncertainty']:.1f}"
                  if (tl.get("relaxation") or {}).get("rev") is not None else "not reached"),
               f"{T('paper_relaxation_rev'):g}"),
              ("first common minimum of phi_o and phi_a", lambda tl: cycle_at(tl, 0), f"{T('paper_first_rev'):g}"),
              ("quasi-plateau after it", lambda tl: plateau_at(tl, 0), f"~{T('paper_plateau_rev'):g}"),
              ("the quasi-plateau ends: phi_o and phi_a fall into the next minimum", lambda tl: plateau_end_at(tl, 0),
               f"~{T('paper_second_start_rev'):g}"),
              ("relaxed dissipation minimum", lambda tl: (
                  at((tl.get("relaxation") or {}).get("minimum"))
                  + ("" if ((tl.get("relaxation") or {}).get("minimum") or {}).get("confirmed") else " (not confirmed)")
                  if (tl.get("relaxation") or {}).get("minimum") else "not reached"), f"~{T('paper_relaxed_rev'):g}"),
              ("the dissipation rises again", rise_again_at, f"~{T('paper_relaxed_rev'):g}"),
              ("second common minimum", lambda tl: cycle_at(tl, 1), f"{T('paper_second_rev'):g}"),
              ("final state", lambda tl: (f"rev {tl['final']['from_rev']:.1f}-{tl['final']['to_rev']:.1f} "
                                          f"({tl['final']['by']})" if tl["final"].get("reached") else "not reached"),
               "{:g}-{:g}".format(*T("paper_final_rev"))))
    lines = ["| stage | paper (rev) | " + " | ".join(f"{n} {r.seed_name}" for n, r in shown) + " |",
             "|---|---|" + "---|" * len(shown)]
    for title, cell, paper in stages:
        lines.append(f"| {title} | {paper} | " + " | ".join(cell(r.timeline) for _, r in shown) + " |")
    return lines


def cycle_at(tl, k):
    cycles = tl.get("cycles") or []
    return at(cycles[k]) if len(cycles) > k else "not reached"


def plateau_at(tl, k):
    cycles = tl.get("cycles") or []
    if len(cycles) <= k:
        return "not reached"
    rise = cycles[k]["rise"]
    if not rise["ended"]:
        return f"not yet (rising at rev {rise['to_rev']:.1f})"
    p = rise["plateau"]
    return f"rev {p['from_rev']:.1f}-{p['to_rev']:.1f}" if p["ended"] else f"from rev {p['from_rev']:.1f}"


def plateau_end_at(tl, k):
    p = claims.plateau_of(tl, k)
    return f"rev {p['to_rev']:.1f} +- {p['uncertainty']:.1f}" if p and p["ended"] else "not reached"


def rise_again_at(tl):
    rise = claims.rise_of(tl) or {}
    if not rise.get("reached"):
        return "not reached"
    return (f"rev {rise['rev']:.1f} +- {rise['uncertainty']:.1f} (highest since {rise['peak']['value']:.3g} W at rev "
            f"{rise['peak']['rev']:.1f}: {100 * rise['recovered']:.0f} % of the drop back)")
