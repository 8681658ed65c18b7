"""The claims on the energy (fig. 5, 6): the early stage's flat total despite changes by class, the
relaxation to a quasi-stationary minimum and when it started, the rise again from that minimum
and when it came, the power delivered at the walls,
and the final state (the least dissipation of all, ~25 % below the mixed start, the drop by
class). Each judge takes a runs.RunTables and returns a verdicts.Verdict."""
import dataclasses

import numpy as np

from analysis import energy, timeline
from analysis.claims.windows import (CLASSES, base, change, final_window, mixed_start, pct, plateau_of, relaxed_window,
                                     rise_of, span, timing_row,
                                     spun_up, window_mean)
from analysis.verdicts import T, Verdict, beyond, finite, of_parts, not_yet, pending
from yade_scripts import layout


def class_changes(run, first, last):
    """{column: (relative change, its uncertainty, first mean, last mean)}, window first -> last, of
    the total dissipation, each class, the walls and small-large + large-large (diss_sl_ll)."""
    d = run.dissipation
    table = d.assign(diss_sl_ll=d["diss_sl"] + d["diss_ll"])
    return {c: change(table, c, first, last) for c in (layout.DISS_TOTAL,) + CLASSES + (layout.DISS_WALLS, "diss_sl_ll")}


def is_considerable(ch):
    """A relative change (class_changes' tuple) larger than considerable_change and 'sigmas' uncertainties."""
    return abs(ch[0]) > max(T("considerable_change"), T("sigmas") * ch[1])


def early_dissipation(run):
    """'During the early stage the total dissipation hardly changes, despite considerable changes in
    the individual contributions' (fig. 5): the first and the last last_rev of the early stage
    (spin-up end -> timeline.early_stage_end) compared."""
    claim = "early stage: total dissipation about constant despite considerable changes in the classes"
    start, (end, by) = spun_up(run), timeline.early_stage_end(run.timeline, run.finished)
    if start is None or end is None:
        return not_yet(claim, by if start is not None else "the end of the spin-up", runs=[run.name])
    w = T("last_rev")
    if end - start < 2 * w:
        return Verdict(**base(run, claim, word="not", why=f"the early stage (rev {start:.1f}-{end:.1f}, to {by}) is "
                                                           f"shorter than {2 * w:g} rev"))
    first, last = (start, start + w), (end - w, end)
    rel = class_changes(run, first, last)
    total, u_total = rel[layout.DISS_TOTAL][:2]
    flat_lim = max(T("about_constant"), T("sigmas") * u_total)
    considerable = [c for c in CLASSES + (layout.DISS_WALLS,) if is_considerable(rel[c])]
    parts = [(f"total about constant (|{pct(total)}| <= {100 * flat_lim:.1f} %)", abs(total) <= flat_lim),
             ("a class changes considerably (" + (", ".join(c[5:] for c in considerable) or "none") + ")",
              bool(considerable))]
    word, why = of_parts(parts)
    return Verdict(**base(run, claim, word=word, why=why, parts=parts, windows={"first": first, "last": last},
                            shows=f"{span(first)} -> {span(last)} (the early stage ends at {by}, rev {end:.1f}): "
                                  f"total {pct(*rel[layout.DISS_TOTAL][:2])}; " + ", ".join(
                                      f"{c[5:]} {pct(*rel[c][:2])}" for c in CLASSES + (layout.DISS_WALLS,))
                                  + f" (considerable: |change| > max({100 * T('considerable_change'):.0f} %, "
                                    f"{T('sigmas'):g} u))",
                            numbers={c: rel[c][:2] for c in rel}))


def second_transition(run):
    """'There is a close resemblance between the evolution of the various contributions to the
    dissipation during this transition period and that during the initial period ... between 2.5
    and 12.5 revolutions with that between 30 and 42.5 revolutions ... while the contributions of
    the small-large and large-large collisions to the total dissipation change substantially, their
    sum remains virtually constant' (fig. 5): from the end of the first quasi-plateau (phi_o and
    phi_a falling into the second common minimum) to that minimum, the first and last last_rev
    compared as in the early stage; the directions against the early stage's. Before the second
    minimum (the plateau has not ended: timeline.plateau_end): the changes over the plateau so far."""
    claim = ("the transition into the second cycle repeats the early stage's: small-large and large-large change "
             "considerably, in the early stage's directions, their sum about constant (paper: rev 2.5-12.5 and "
             "30-42.5)")
    cycles, plateau = run.timeline.get("cycles") or [], plateau_of(run.timeline)
    if not plateau:
        if run.finished:
            why = "no quasi-plateau after the first common minimum" if cycles else "no first common minimum"
            return Verdict(**base(run, claim, word="not", why=why, shows="no first cycle to end"))
        return not_yet(claim, "the first quasi-plateau", runs=[run.name])
    w = T("last_rev")
    early = early_dissipation(run).numbers
    directions = (f"the early stage's: sl {pct(*early['diss_sl'])}, ll {pct(*early['diss_ll'])}"
                  if "diss_sl" in early else "the early stage's: not measured")

    def words(first, last, rel):
        return (f"{span(first)} -> {span(last)}: sl {pct(*rel['diss_sl'][:2])}, ll {pct(*rel['diss_ll'][:2])}, "
                f"sl + ll {pct(*rel['diss_sl_ll'][:2])}, total {pct(*rel[layout.DISS_TOTAL][:2])} ({directions})")

    if not plateau["ended"]:  # no second common minimum (timeline.plateau_end): the plateau so far
        lo, top = plateau["from_rev"], run.timeline["end_rev"]
        first, last = (lo, lo + w), (top - w, top)
        so_far = (f"the quasi-plateau, {words(first, last, class_changes(run, first, last))}" if top - w >= lo + w
                  else f"the quasi-plateau from rev {lo:.1f}")
        if run.finished:
            return Verdict(**base(run, claim, word="not", why="no second cycle: the first quasi-plateau never ends",
                                  shows=so_far))
        return not_yet(claim, "the second common minimum", runs=[run.name], shows=f"so far, {so_far}")
    start, end = plateau["to_rev"], cycles[1]["rev"]
    if end - start < 2 * w:
        return Verdict(**base(run, claim, word="not", why=f"the transition (rev {start:.1f}-{end:.1f}) is shorter "
                                                           f"than {2 * w:g} rev"))
    first, last = (start, start + w), (end - w, end)
    rel = class_changes(run, first, last)
    s, lim = T("sigmas"), max(T("about_constant"), T("sigmas") * rel["diss_sl_ll"][1])
    same = "diss_sl" in early and all(np.sign(rel[c][0]) == np.sign(early[c][0]) for c in ("diss_sl", "diss_ll"))
    parts = [("small-large and large-large change considerably", is_considerable(rel["diss_sl"])
              and is_considerable(rel["diss_ll"])),
             ("in the early stage's directions", same),
             (f"their sum about constant (|{pct(rel['diss_sl_ll'][0])}| <= {100 * lim:.1f} %)",
              abs(rel["diss_sl_ll"][0]) <= lim)]
    word, why = of_parts(parts)
    return Verdict(**base(run, claim, word=word, why=why, parts=parts, windows={"first": first, "last": last},
                            shows=words(first, last, rel) + f" (considerable: |change| > max("
                                  f"{100 * T('considerable_change'):.0f} %, {s:g} u))",
                            numbers={c: rel[c][:2] for c in rel}))


def relaxation(run):
    """'Between revolutions 8 and 30 the total dissipation gradually relaxes to a quasi-stationary
    minimum' (fig. 5): it leaves its early level, drops beyond 'sigmas', and stops falling."""
    claim = "the total dissipation leaves its early level and relaxes to a quasi-stationary minimum"
    rel = run.timeline.get("relaxation")
    if rel is None:
        return not_yet(claim, "the end of the spin-up and the early level", runs=[run.name])
    level = rel["early_level"]
    if rel["rev"] is None:
        if run.finished:
            return Verdict(**base(run, claim, word="not", why="the dissipation never leaves its early level",
                                  shows=f"early level {1e3 * level:.1f} mW"))
        return not_yet(claim, "the dissipation to leave its early level", runs=[run.name],
                       shows=f"early level {1e3 * level:.1f} mW, not left yet")
    m, u = rel["minimum"], rel["noise"]
    drop = (level - m["value"]) / level
    parts = [(f"leaves the early level at rev {rel['rev']:.1f} +- {rel['uncertainty']:.1f}", True),
             (f"drops {100 * drop:.1f} % (beyond {T('sigmas'):g} x {100 * u / level:.1f} %)",
              level - m["value"] > T("sigmas") * u),
             (f"a quasi-stationary minimum (reached at rev {m['rev']:.1f}, lowest at rev {m['lowest_rev']:.1f})"
              if m["confirmed"] else
              f"a quasi-stationary minimum (still falling at the run's end; lowest at rev {m['lowest_rev']:.1f})",
              m["confirmed"])]
    word, why = of_parts(parts)
    waits = "" if m["confirmed"] or run.finished else "the quasi-stationary minimum"
    why += f"; waits for {waits}" if waits else ""
    return Verdict(**base(run, claim, word=word, why=why, parts=parts, waits_for=waits,
                            shows=f"early level {1e3 * level:.1f} mW -> {1e3 * m['value']:.1f} mW at rev "
                                  f"{m['lowest_rev']:.1f}",
                            numbers={"start_rev": (rel["rev"], rel["uncertainty"]), "drop": (drop, u / level)}))


def relaxation_timing(run):
    claim = f"when: the dissipation's relaxation starts (paper: rev {T('paper_relaxation_rev'):g})"
    rel = run.timeline.get("relaxation") or {}
    if rel.get("rev") is None:
        v = relaxation(run)
        return pending(claim, "the relaxation", run.timeline["end_rev"], T("paper_relaxation_rev"),
                       rel.get("uncertainty"), runs=[run.name]) if v.word == "not yet" else \
            Verdict(**base(run, claim, word="not", why="no relaxation", shows="the dissipation never leaves its "
                                                                               "early level"))
    return timing_row(run, claim, rel["rev"], rel["uncertainty"], T("paper_relaxation_rev"), "start_rev")


def dissipation_rise(run):
    """'Near revolution number 30 the dissipation rises again', through 'structures with
    dissipations almost as high as during the initial state' (fig. 5), with the power to the large
    particles at the cylinder back up (fig. 6: the final state is reached 'via two cycles of
    similar evolution', the dissipation lowered by lowering that power): the rise from the
    quasi-stationary minimum (timeline.rise_again), the share of the drop it brings back against
    rise_recovery, and the power to the large at the cylinder from the relaxed minimum's window to
    the last_rev window up to half a window past the highest one-revolution mean."""
    claim = ("the dissipation rises again from its quasi-stationary minimum, nearly to its early level, with more "
             "power to the large particles at the cylinder")
    rel, rise = run.timeline.get("relaxation") or {}, rise_of(run.timeline)
    if rise is None:  # no relaxation (yet)
        v = relaxation(run)
        if v.word == "not":
            return Verdict(**base(run, claim, word="not", why="no relaxation to rise from", shows=v.shows))
        return not_yet(claim, "the relaxation to a quasi-stationary minimum", runs=[run.name])
    m = rel["minimum"]
    if not rise["reached"]:
        if run.finished and m["confirmed"]:
            return Verdict(**base(run, claim, word="not", why="the dissipation stays at its minimum to the run's end",
                                  shows=f"minimum {1e3 * m['value']:.1f} mW at rev {m['lowest_rev']:.1f}"))
        return not_yet(claim, rise["waits_for"], runs=[run.name],
                       shows=f"minimum {1e3 * m['value']:.1f} mW at rev {m['lowest_rev']:.1f}; not risen yet")
    peak, w, end = rise["peak"], T("last_rev"), run.timeline["end_rev"]
    before, _ = relaxed_window(run)
    hi = min(peak["rev"] + w / 2, end)
    after = (hi - w, hi)
    large, u_large = change(run.power, "power_cyl_large", before, after)[:2] if len(run.power) else (np.nan, np.nan)
    parts = [(f"it rises from rev {rise['rev']:.1f} +- {rise['uncertainty']:.1f}", True),
             (f"nearly to its early level ({100 * rise['recovered']:.0f} % of the drop back; more than "
              f"{100 * T('rise_recovery'):.0f} %)", finite(rise["recovered"]) and rise["recovered"] > T("rise_recovery")),
             (f"more power to the large at the cylinder ({span(before)} -> {span(after)}: {pct(large, u_large)})",
              finite(large) and large > T("sigmas") * u_large)]
    word, why = of_parts(parts)
    shows = (f"early level {1e3 * rel['early_level']:.1f} mW -> quasi-stationary {1e3 * rise['level']:.1f} mW "
             f"({span(before)}) -> highest since {1e3 * peak['value']:.1f} mW at rev {peak['rev']:.1f}"
             f"{'' if run.finished else ' (so far)'}; power to the large at the cylinder {pct(large, u_large)}")
    return Verdict(**base(run, claim, word=word, why=why, parts=parts, shows=shows,
                            windows={"minimum": before, "peak": after},
                            numbers={"rise_rev": (rise["rev"], rise["uncertainty"]),
                                     "recovered": (rise["recovered"], None),
                                     "power_cyl_large": (large, u_large)}))


def risen(run):
    """The timeline's rise of the dissipation again (timeline.rise_again) once reached, else None."""
    rise = rise_of(run.timeline)
    return rise if rise and rise["reached"] else None


def dissipation_rise_timing(run):
    claim = f"when: the dissipation rises again (paper: near rev {T('paper_relaxed_rev'):g})"
    rise = risen(run)
    if rise is None:  # no rise: the phenomenon's own verdict under this claim, late once it is
        v = dataclasses.replace(dissipation_rise(run), claim=claim)
        if v.word != "not yet":
            return v
        return pending(claim, v.waits_for, run.timeline["end_rev"], T("paper_relaxed_rev"), runs=v.runs,
                       shows=v.shows)
    return timing_row(run, claim, rise["rev"], rise["uncertainty"], T("paper_relaxed_rev"), "rise_rev")


def power(run):
    """Fig. 6: most power delivered at the cylinder, the end walls about constant, and the drop of
    the total carried by the large particles at the cylinder (fewer touching it), mixed start ->
    the relaxed minimum."""
    claim = ("power mostly delivered at the cylinder, the end walls about constant, the drop carried by the large "
             "particles at the cylinder")
    first = mixed_start(run)
    if first is None or not len(run.power):
        return not_yet(claim, "the mixed start", runs=[run.name])
    last, where = relaxed_window(run)
    if last[0] < first[1]:
        return not_yet(claim, "revolutions after the mixed start", runs=[run.name])
    p = run.power
    walled = not run.periodic  # a periodic drum has no end walls: no part on them
    ch = {c: change(p, c, first, last) for c in ("power_cyl_small", "power_cyl_large", layout.POWER_TOTAL)
          + ((layout.POWER_END_WALLS,) if walled else ())}
    share = float(p[layout.POWER_CYLINDER].mean() / p[layout.POWER_TOTAL].mean())
    s = T("sigmas")
    d_large, d_small = ch["power_cyl_large"][3] - ch["power_cyl_large"][2], ch["power_cyl_small"][3] - ch["power_cyl_small"][2]
    parts = [(f"cylinder share {100 * share:.0f} % > {100 * T('cylinder_share'):.0f} %", share > T("cylinder_share"))]
    if walled:
        end_lim = max(T("about_constant"), s * ch[layout.POWER_END_WALLS][1])
        parts.append((f"end walls about constant (|{pct(ch[layout.POWER_END_WALLS][0])}| <= {100 * end_lim:.1f} %)",
                      abs(ch[layout.POWER_END_WALLS][0]) <= end_lim))
    parts += [(f"the total drops ({pct(*ch[layout.POWER_TOTAL][:2])}, beyond {s:g} uncertainties)",
               ch[layout.POWER_TOTAL][0] < -s * ch[layout.POWER_TOTAL][1]),
              (f"mostly in the large at the cylinder ({1e3 * d_large:+.1f} mW against the small's {1e3 * d_small:+.1f})",
               d_large < 0 and d_large < d_small)]
    word, why = of_parts(parts)
    ends = f"end walls {pct(*ch[layout.POWER_END_WALLS][:2])}" if walled else "no end walls (periodic)"
    shows = (f"{span(first)} -> {span(last)} ({where}): total {pct(*ch[layout.POWER_TOTAL][:2])}, {ends}, cylinder "
             f"to small {pct(*ch['power_cyl_small'][:2])}, to large {pct(*ch['power_cyl_large'][:2])}")
    walls = run.wall_contacts
    if len(walls) and "fraction_on_cylinder_large" in walls and walls["fraction_on_cylinder_large"].notna().any():
        f = {w: walls[(walls["rev"] >= a) & (walls["rev"] <= b)]["fraction_on_cylinder_large"].mean()
             for w, (a, b) in (("first", first), ("last", last))}
        if all(finite(v) for v in f.values()):
            shows += f"; large touching the cylinder {f['first']:.3f} -> {f['last']:.3f}"
    return Verdict(**base(run, claim, word=word, why=why, parts=parts, shows=shows,
                            windows={"first": first, "last": last}, numbers={c: ch[c][:2] for c in ch}))


def earlier_states(run, final):
    """(value, rev) of the lowest last_rev running mean of the total dissipation between the end of
    the mixed start's first half window and the final window (every earlier state after the
    spin-up)."""
    w, d = T("last_rev"), run.dissipation
    rev = d["rev"].to_numpy(dtype=float)
    smooth = energy.running_mean(d, [layout.DISS_TOTAL], w)[layout.DISS_TOTAL].to_numpy()
    sel = np.flatnonzero((rev >= spun_up(run) + w / 2) & (rev <= final[0] - w / 2))
    if not len(sel):
        return None, None
    k = sel[np.argmin(smooth[sel])]
    return float(smooth[k]), float(rev[k])


def final_least(run):
    """'A final stationary state with an even lower energy dissipation rate than before' (fig. 5;
    'the state requiring the least work of all traversed states'): the final window's total
    against the lowest last_rev mean of every earlier state after the spin-up."""
    claim = "final state: the least dissipation of every state after the spin-up"
    final = final_window(run)
    if final is None:
        return not_yet(claim, (run.timeline.get("final") or {}).get("waits_for", "the final state"), runs=[run.name])
    value, u = window_mean(run.dissipation, layout.DISS_TOTAL, *final)
    earlier, at = earlier_states(run, final)
    if earlier is None:
        return not_yet(claim, "states between the spin-up and the final state", runs=[run.name])
    uu = float(np.hypot(u, u))
    word, why = beyond(1e3 * (earlier - value), 1e3 * uu, 0.0, unit=" mW")
    return Verdict(**base(run, claim, word=word, why=why, windows={"final": final},
                            shows=f"final ({span(final)}) {1e3 * value:.1f} mW; lowest earlier {T('last_rev'):g}-rev "
                                  f"mean {1e3 * earlier:.1f} mW at rev {at:.1f}",
                            numbers={"final_W": (value, u), "lowest_earlier_W": (earlier, u)}))


def final_drop(run):
    """'The total dissipation is about 25 percent smaller in the final stationary state than in the
    initial fully mixed state': mixed start -> final state, against dissipation_drop."""
    claim = f"final state: total dissipation ~{100 * T('paper_drop'):g} % below the mixed start"
    first, final = mixed_start(run), final_window(run)
    if first is None or final is None:
        return not_yet(claim, (run.timeline.get("final") or {}).get("waits_for", "the final state"), runs=[run.name])
    rel, u, a, b = change(run.dissipation, layout.DISS_TOTAL, first, final)
    word, why = beyond(-rel, u, T("dissipation_drop"))
    return Verdict(**base(run, claim, word=word, why=why, windows={"first": first, "final": final},
                            shows=f"{span(first)} -> {span(final)}: {1e3 * a:.1f} -> {1e3 * b:.1f} mW, {pct(rel, u)}",
                            numbers={"relative_change": (rel, u)}))


def final_by_class(run):
    """'Mainly the lowering of the dissipation in the small particles ... small-large decreases most,
    small-small slightly, large-large almost the same': each part checked on its own."""
    claim = "final state: the drop carried by small-large most, small-small slightly, large-large about constant"
    first, final = mixed_start(run), final_window(run)
    if first is None or final is None:
        return not_yet(claim, (run.timeline.get("final") or {}).get("waits_for", "the final state"), runs=[run.name])
    ch = {c: change(run.dissipation, c, first, final)[:2] for c in (layout.DISS_TOTAL,) + CLASSES}
    s = T("sigmas")
    (tot, ut), (ss, uss), (sl, usl), (ll, ull) = (ch[c] for c in (layout.DISS_TOTAL,) + CLASSES)
    ll_lim = max(T("about_constant"), s * ull)
    parts = [(f"the total drops ({pct(tot, ut)})", tot < -s * ut),
             (f"small-large drops most ({pct(sl, usl)})", sl < -s * usl and sl <= min(ss, ll)),
             (f"small-small drops slightly ({pct(ss, uss)}: a drop, less than small-large's)", ss < 0 and ss > sl),
             (f"large-large about constant (|{pct(ll)}| <= {100 * ll_lim:.1f} %)", abs(ll) <= ll_lim)]
    word, why = of_parts(parts)
    return Verdict(**base(run, claim, word=word, why=why, parts=parts, windows={"first": first, "final": final},
                            shows=f"{span(first)} -> {span(final)}: " + ", ".join(
                                f"{c[5:]} {pct(*ch[c])}" for c in ch), numbers=ch))
