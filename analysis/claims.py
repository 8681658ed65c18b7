"""The paper's claims about its sequence of states, each judged on one run in the window where
the paper places it, located on that run's own timeline (analysis/timeline.py). The same judges
serve the scaled drums and the paper's drum.

A judge takes a run (runs.RunTables) and returns a verdicts.Verdict. A phenomenon and when it
came are separate rows: `first_cycle` says whether the run has a common minimum of phi_o and phi_a
with a fast rise and a quasi-plateau after it; `first_cycle_timing` says at which revolution,
against the paper's 11, so that a late phenomenon reads as late, not as absent. A run that has
not reached a stage says which stage its claim waits for.

Windows: the "mixed start" is the last_rev revolutions from the measured end of the spin-up
(never the spin-up itself); the "early stage" runs from the spin-up's end to the start of the
relaxation (else the first common minimum); the "final state" is the last last_rev revolutions
once the timeline has reached it. Plain numpy/pandas.
"""
import numpy as np

from analysis import contacts, oscillations, stages, timeline
from analysis.verdicts import T, Verdict, beyond, finite, of_parts, not_yet, timing

CLASSES = ("diss_ss", "diss_sl", "diss_ll")


def window_mean(table, column, lo, hi):
    """(mean, standard error from quarter-revolution block means) of a column over [lo, hi]."""
    rev = table["rev"].to_numpy(dtype=float)
    sel = (rev >= lo) & (rev <= hi)
    if sel.sum() < 2:
        return float("nan"), float("nan")
    return stages.window_mean(table[column].to_numpy(dtype=float), rev, sel, timeline.BLOCK_REV)


def change(table, column, first, last):
    """(relative change, its uncertainty, first mean, last mean) of a column from window `first`
    to window `last` ((lo, hi) each)."""
    (a, ua), (b, ub) = window_mean(table, column, *first), window_mean(table, column, *last)
    return (b - a) / a, float(np.hypot(ua, ub)) / abs(a), a, b


def pct(rel, unc=None):
    return f"{100 * rel:+.1f}" + (f" +- {100 * unc:.1f} %" if unc is not None else " %")


def span(w):
    return f"rev {w[0]:.1f}-{w[1]:.1f}"


def spun_up(run):
    """The end of the spin-up (rev), or None."""
    su = run.timeline.get("spin_up")
    return su["rev"] if su else None


def mixed_start(run):
    """The mixed-start window (from the end of the spin-up), or None when the run is shorter."""
    s = spun_up(run)
    return (s, s + T("last_rev")) if s is not None and run.timeline["end_rev"] >= s + T("last_rev") else None


def final_window(run):
    f = run.timeline.get("final") or {}
    return (f["from_rev"], f["to_rev"]) if f.get("reached") else None


def base(run, claim, **kw):
    return dict(claim=claim, runs=[run.name], **kw)


# --- the order parameters ---------------------------------------------------------------------

def radial_first(run):
    """phi_r has its first minimum (after the spin-up) before the first common minimum of phi_o
    and phi_a: radial segregation comes first."""
    claim = "radial segregation first: phi_r's first minimum before the first common minimum of phi_o and phi_a"
    rad = run.timeline.get("radial")
    if rad is None:
        return not_yet(claim, f"{T('radial_search_rev'):g} revolutions of order parameters", runs=[run.name])
    cycles = run.timeline.get("cycles") or []
    before = cycles[0]["rev"] if cycles else run.timeline["end_rev"]
    parts = [("phi_r has a minimum it rises from", rad["confirmed"]),
             (f"before the first common minimum (rev {before:.1f})" if cycles else
              f"before the run's end (no common minimum yet, rev {before:.1f})", rad["rev"] < before)]
    word, why = of_parts(parts)
    return Verdict(**base(run, claim, word=word, why=why, parts=parts,
                            shows=f"phi_r lowest at rev {rad['rev']:.2f} +- {rad['uncertainty']:.2f} "
                                  f"({rad['value']:.3f})", numbers={"radial_rev": (rad["rev"], rad["uncertainty"])}))


def radial_timing(run):
    claim = f"when: phi_r's first minimum (paper: ~{T('radial_by_rev'):g} rev)"
    rad = run.timeline.get("radial")
    if rad is None or not rad["confirmed"]:
        return not_yet(claim, "phi_r's first minimum", runs=[run.name])
    word, why = timing(rad["rev"], rad["uncertainty"], T("radial_by_rev"))
    return Verdict(**base(run, claim, word=word, why=why, shows=f"rev {rad['rev']:.2f} +- {rad['uncertainty']:.2f}",
                            numbers={"radial_rev": (rad["rev"], rad["uncertainty"])}))


def cycle_parts(run, cycle, u_o, u_a):
    """The parts of a cycle: the common minimum, the rise of both beyond 'sigmas' noises, the
    quasi-plateau reached."""
    rise = cycle["rise"]
    s = T("sigmas")
    return [("a common minimum of phi_o and phi_a standing out of their dips", True),
            (f"both rise after it (phi_o {rise['rise_o']:+.3f}, phi_a {rise['rise_a']:+.3f}, beyond {s:g} x "
             f"{u_o:.3f} / {u_a:.3f})", rise["rise_o"] > s * u_o and rise["rise_a"] > s * u_a),
            (f"a quasi-plateau from rev {rise['to_rev']:.1f}" if rise["ended"] else
             f"a quasi-plateau (the rise goes on at the run's end, rev {rise['to_rev']:.1f})", rise["ended"])]


def cycle_words(c):
    rise = c["rise"]
    return (f"phi_o lowest at rev {c['phi_o']['rev']:.1f} +- {c['phi_o']['uncertainty']:.1f} ({c['phi_o']['value']:.3f}), "
            f"phi_a at rev {c['phi_a']['rev']:.1f} +- {c['phi_a']['uncertainty']:.1f} ({c['phi_a']['value']:.3f}); "
            f"common minimum rev {c['rev']:.1f} +- {c['uncertainty']:.1f}; rise to rev {rise['to_rev']:.1f}: "
            f"phi_o {rise['rise_o']:+.3f}, phi_a {rise['rise_a']:+.3f}")


def noises(run):
    """The noise of a difference of two one-revolution means of phi_o and of phi_a."""
    op = run.order_parameters
    return tuple(np.sqrt(2) * timeline.noise(op["rev"].to_numpy(dtype=float), op[c].to_numpy(dtype=float))
                 for c in ("phi_o", "phi_a"))


def no_cycle(run, claim, k, waits):
    """The verdict when a run has fewer than k + 1 common minima: not yet while it runs, not once
    finished (with the dips it has)."""
    lowest = run.timeline.get("lowest") or {}
    dips = "; ".join(f"{c} lowest at rev {m['rev']:.1f} ({m['value']:.3f})" for c, m in lowest.items() if m)
    if not run.finished:
        return not_yet(claim, waits, runs=[run.name], shows=f"no {'second ' if k else ''}common minimum standing "
                                                              f"out yet; {dips}")
    return Verdict(**base(run, claim, word="not", why="no common minimum stands out of the series' dips",
                            shows=dips))


def cycle_claim(run, k):
    names = ("first", "second")
    claim = (f"{names[k]} cycle: phi_o and phi_a reach a common minimum, then rise quickly to a quasi-plateau")
    if not run.bidisperse or len(run.order_parameters) < 16:
        return not_yet(claim, "order parameters", runs=[run.name])
    cycles = run.timeline.get("cycles") or []
    if len(cycles) <= k:
        return no_cycle(run, claim, k, f"a {names[k]} common minimum")
    c = cycles[k]
    parts = cycle_parts(run, c, *noises(run))
    word, why = of_parts(parts)
    return Verdict(**base(run, claim, word=word, why=why, parts=parts, shows=cycle_words(c),
                            windows={"rise": (c["rise"]["from_rev"], c["rise"]["to_rev"])},
                            numbers={"minimum_rev": (c["rev"], c["uncertainty"]),
                                     "rise_o": (c["rise"]["rise_o"], None), "rise_a": (c["rise"]["rise_a"], None)}))


def first_cycle(run):
    return cycle_claim(run, 0)


def second_cycle(run):
    return cycle_claim(run, 1)


def cycle_timing(run, k):
    paper = T("paper_first_rev") if k == 0 else T("paper_second_rev")
    claim = f"when: the {('first', 'second')[k]} common minimum (paper: rev {paper:g})"
    cycles = run.timeline.get("cycles") or []
    if len(cycles) <= k:
        return no_cycle(run, claim, k, f"the {('first', 'second')[k]} common minimum")
    c = cycles[k]
    word, why = timing(c["rev"], c["uncertainty"], paper)
    return Verdict(**base(run, claim, word=word, why=why, shows=f"rev {c['rev']:.1f} +- {c['uncertainty']:.1f}",
                            numbers={"minimum_rev": (c["rev"], c["uncertainty"])}))


def first_cycle_timing(run):
    return cycle_timing(run, 0)


def second_cycle_timing(run):
    return cycle_timing(run, 1)


def rise_window(cycle):
    """The window of the fast oscillations: from the earlier of the two minima to the rise's end."""
    return min(cycle["phi_o"]["rev"], cycle["phi_a"]["rev"]), cycle["rise"]["to_rev"]


def oscillation_parts(osc):
    """The parts of the fast-oscillation claim, the exchange itself first: phi_r in anti-phase with
    phi_a at phi_a's period, that period significant against red noise, phi_o hardly moving."""
    pa = osc["period_a"] or {}
    amp = osc["amplitude_at_period"]
    return [(f"phi_r in anti-phase with phi_a (|{osc['phase_a_r_deg']:.0f}| >= {T('antiphase_deg')} deg)",
             finite(osc["phase_a_r_deg"]) and abs(osc["phase_a_r_deg"]) >= T("antiphase_deg")),
            (f"a significant phi_a period ({pa['period_rev']:.2f} rev, p = {pa['p_value']:.3f}, below 0.05)"
             if pa.get("period_rev") else f"a phi_a period ({pa.get('reason')})", bool(pa.get("significant"))),
            (f"hardly visible in phi_o ({amp['o']:.4f} < {T('phi_o_amplitude_ratio')} x {amp['a']:.4f})",
             finite(amp["o"]) and amp["o"] < T("phi_o_amplitude_ratio") * amp["a"])]


def oscillations_in_rise(run):
    """The fast oscillations in the rise after the first common minimum (the paper: 'during the
    fast increases of phi_o and phi_a'), oscillations.in_window."""
    claim = "fast oscillations of phi_a and phi_r in anti-phase, hardly visible in phi_o, in the rise after a minimum"
    cycles = run.timeline.get("cycles") or []
    if not cycles:
        return no_cycle(run, claim, 0, "a common minimum and the rise after it")
    lo, hi = rise_window(cycles[0])
    if hi - lo < T("oscillation_min_rev"):
        if not cycles[0]["rise"]["ended"] and not run.finished:
            return not_yet(claim, f"{T('oscillation_min_rev'):g} rev of the rise (rev {lo:.1f}-{hi:.1f} so far)",
                           runs=[run.name])
        return Verdict(**base(run, claim, word="not", why=f"the rise lasts {hi - lo:.1f} rev, fewer than "
                                                           f"{T('oscillation_min_rev'):g}", windows={"rise": (lo, hi)}))
    # periods up to half the rise, or up to the longest one that counts as the paper's if that is longer
    longest = max((hi - lo) / 2, T("paper_period_rev") * T("period_factor"))
    osc = oscillations.in_window(run.order_parameters, lo, hi, max_period_rev=longest)
    parts = oscillation_parts(osc)
    word, why = of_parts(parts)
    pa = osc["period_a"] or {}
    return Verdict(**base(run, claim, word=word, why=why, parts=parts, windows={"rise": (lo, hi)},
                            shows=f"{span((lo, hi))}, detrended: correlation of phi_a and phi_r "
                                  f"{osc['correlation_a_r']:+.2f}, phase {osc['phase_a_r_deg']:.0f} deg; amplitudes "
                                  f"phi_a {osc['amplitude_at_period']['a']:.4f}, phi_r "
                                  f"{osc['amplitude_at_period']['r']:.4f}, phi_o {osc['amplitude_at_period']['o']:.4f}",
                            numbers={"period_rev": (pa.get("period_rev"), None), "p_value": (pa.get("p_value"), None),
                                     "correlation_a_r": (osc["correlation_a_r"], None)}))


def oscillation_period(run):
    claim = f"the fast oscillations' period (paper: ~{T('paper_period_rev'):g} rev)"
    cycles = run.timeline.get("cycles") or []
    v = oscillations_in_rise(run)
    if v.word == "not yet" or not cycles or "period_rev" not in v.numbers:
        return not_yet(claim, v.waits_for or "a period in the rise", runs=[run.name]) if v.word == "not yet" else \
            Verdict(**base(run, claim, word="not", why=v.why or "no period measured", shows="no rise to measure it in"))
    period, p = v.numbers["period_rev"][0], v.numbers["p_value"][0]
    if period is None:
        return Verdict(**base(run, claim, word="not", why="no period in the rise", windows=v.windows))
    ratio = period / T("paper_period_rev")
    ok = 1 / T("period_factor") <= ratio <= T("period_factor")
    word = ("reproduced" if ok else "not") if p is not None and p < 0.05 else ("partly" if ok else "not")
    return Verdict(**base(run, claim, word=word, windows=v.windows,
                            why=f"{period:.2f} rev is {ratio:.2f} x the paper's (within {T('period_factor'):g}x: "
                                f"{'yes' if ok else 'no'}); p = {p:.3f}" + ("" if p < 0.05 else ", not significant"),
                            shows=f"{period:.2f} rev in {span(v.windows['rise'])}",
                            numbers={"period_rev": (period, None)}))


# --- the energy -------------------------------------------------------------------------------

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
    table = run.dissipation
    rel = {c: change(table, c, first, last) for c in ("diss_total",) + CLASSES + ("diss_walls",)}
    total, u_total = rel["diss_total"][:2]
    lim = {c: max(T("considerable_change"), T("sigmas") * rel[c][1]) for c in rel}
    flat_lim = max(T("about_constant"), T("sigmas") * u_total)
    considerable = [c for c in CLASSES + ("diss_walls",) if abs(rel[c][0]) > lim[c]]
    parts = [(f"total about constant (|{pct(total)}| <= {100 * flat_lim:.1f} %)", abs(total) <= flat_lim),
             ("a class changes considerably (" + (", ".join(c[5:] for c in considerable) or "none") + ")",
              bool(considerable))]
    word, why = of_parts(parts)
    return Verdict(**base(run, claim, word=word, why=why, parts=parts, windows={"first": first, "last": last},
                            shows=f"{span(first)} -> {span(last)} (the early stage ends at {by}, rev {end:.1f}): "
                                  f"total {pct(*rel['diss_total'][:2])}; " + ", ".join(
                                      f"{c[5:]} {pct(*rel[c][:2])}" for c in CLASSES + ("diss_walls",))
                                  + f" (considerable: |change| > max({100 * T('considerable_change'):.0f} %, "
                                    f"{T('sigmas'):g} u))",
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
    m = rel["minimum"]
    d = run.dissipation
    u = float(np.hypot(rel["early_uncertainty"], timeline.noise(d["rev"].to_numpy(dtype=float),
                                                                 d["diss_total"].to_numpy(dtype=float))))
    drop = (level - m["value"]) / level
    parts = [(f"leaves the early level at rev {rel['rev']:.1f} +- {rel['uncertainty']:.1f}", True),
             (f"drops {100 * drop:.1f} % (beyond {T('sigmas'):g} x {100 * u / level:.1f} %)",
              level - m["value"] > T("sigmas") * u),
             (f"a quasi-stationary minimum (reached at rev {m['rev']:.1f}, lowest at rev {m['lowest_rev']:.1f})"
              if m["confirmed"] else
              f"a quasi-stationary minimum (still falling at the run's end; lowest at rev {m['lowest_rev']:.1f})",
              m["confirmed"])]
    word, why = of_parts(parts)
    return Verdict(**base(run, claim, word=word, why=why, parts=parts,
                            shows=f"early level {1e3 * level:.1f} mW -> {1e3 * m['value']:.1f} mW at rev "
                                  f"{m['lowest_rev']:.1f}",
                            numbers={"start_rev": (rel["rev"], rel["uncertainty"]), "drop": (drop, u / level)}))


def relaxation_timing(run):
    claim = f"when: the dissipation's relaxation starts (paper: rev {T('paper_relaxation_rev'):g})"
    rel = run.timeline.get("relaxation") or {}
    if rel.get("rev") is None:
        v = relaxation(run)
        return not_yet(claim, "the relaxation", runs=[run.name]) if v.word == "not yet" else \
            Verdict(**base(run, claim, word="not", why="no relaxation", shows="the dissipation never leaves its "
                                                                               "early level"))
    word, why = timing(rel["rev"], rel["uncertainty"], T("paper_relaxation_rev"))
    return Verdict(**base(run, claim, word=word, why=why, shows=f"rev {rel['rev']:.1f} +- {rel['uncertainty']:.1f}",
                            numbers={"start_rev": (rel["rev"], rel["uncertainty"])}))


def relaxed_window(run):
    """The window of the relaxed state: last_rev around the relaxation's minimum, else the final
    state, else the run's last last_rev revolutions."""
    rel, w = run.timeline.get("relaxation") or {}, T("last_rev")
    if rel.get("rev") is not None and rel["minimum"]["confirmed"]:
        r = rel["minimum"]["lowest_rev"]
        return (r - w / 2, r + w / 2), "the relaxed minimum"
    end = run.timeline["end_rev"]
    return (end - w, end), "the last revolutions"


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
    ch = {c: change(p, c, first, last) for c in ("power_cyl_small", "power_cyl_large", "power_end_walls", "power_total")}
    share = float(p["power_cylinder"].mean() / p["power_total"].mean())
    s = T("sigmas")
    d_large, d_small = ch["power_cyl_large"][3] - ch["power_cyl_large"][2], ch["power_cyl_small"][3] - ch["power_cyl_small"][2]
    end_lim = max(T("about_constant"), s * ch["power_end_walls"][1])
    parts = [(f"cylinder share {100 * share:.0f} % > {100 * T('cylinder_share'):.0f} %", share > T("cylinder_share")),
             (f"end walls about constant (|{pct(ch['power_end_walls'][0])}| <= {100 * end_lim:.1f} %)",
              abs(ch["power_end_walls"][0]) <= end_lim),
             (f"the total drops ({pct(*ch['power_total'][:2])}, beyond {s:g} uncertainties)",
              ch["power_total"][0] < -s * ch["power_total"][1]),
             (f"mostly in the large at the cylinder ({1e3 * d_large:+.1f} mW against the small's {1e3 * d_small:+.1f})",
              d_large < 0 and d_large < d_small)]
    word, why = of_parts(parts)
    shows = (f"{span(first)} -> {span(last)} ({where}): total {pct(*ch['power_total'][:2])}, end walls "
             f"{pct(*ch['power_end_walls'][:2])}, cylinder to small {pct(*ch['power_cyl_small'][:2])}, to large "
             f"{pct(*ch['power_cyl_large'][:2])}")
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
    from analysis import energy
    w, d = T("last_rev"), run.dissipation
    rev = d["rev"].to_numpy(dtype=float)
    smooth = energy.running_mean(d, ["diss_total"], w)["diss_total"].to_numpy()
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
    value, u = window_mean(run.dissipation, "diss_total", *final)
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
    claim = "final state: total dissipation ~25 % below the mixed start"
    first, final = mixed_start(run), final_window(run)
    if first is None or final is None:
        return not_yet(claim, (run.timeline.get("final") or {}).get("waits_for", "the final state"), runs=[run.name])
    rel, u, a, b = change(run.dissipation, "diss_total", first, final)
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
    ch = {c: change(run.dissipation, c, first, final)[:2] for c in ("diss_total",) + CLASSES}
    s = T("sigmas")
    (tot, ut), (ss, uss), (sl, usl), (ll, ull) = (ch[c] for c in ("diss_total",) + CLASSES)
    ll_lim = max(T("about_constant"), s * ull)
    parts = [(f"the total drops ({pct(tot, ut)})", tot < -s * ut),
             (f"small-large drops most ({pct(sl, usl)})", sl < -s * usl and sl <= min(ss, ll)),
             (f"small-small drops slightly ({pct(ss, uss)}: a drop, less than small-large's)", ss < 0 and ss > sl),
             (f"large-large about constant (|{pct(ll)}| <= {100 * ll_lim:.1f} %)", abs(ll) <= ll_lim)]
    word, why = of_parts(parts)
    return Verdict(**base(run, claim, word=word, why=why, parts=parts, windows={"first": first, "final": final},
                            shows=f"{span(first)} -> {span(final)}: " + ", ".join(
                                f"{c[5:]} {pct(*ch[c])}" for c in ch), numbers=ch))


# --- the bed ----------------------------------------------------------------------------------

def axial_at_the_ends(run):
    claim = "axial segregation: large particles gather at the end walls (last 2 rev)"
    bed = run.bed_profiles
    cols = [f"large_fraction_{k}" for k in range(8)]
    if not len(bed) or not all(c in bed for c in cols):
        return not_yet(claim, "bed profiles", runs=[run.name])
    w = T("last_rev")
    last = bed[bed["rev"] >= bed["rev"].iloc[-1] - w]
    fr = last[cols].to_numpy()
    diff = fr[:, list(T("end_eighths"))].mean(axis=1) - fr[:, list(T("middle_eighths"))].mean(axis=1)
    value, unc = float(diff.mean()), float(diff.std(ddof=1) / np.sqrt(len(diff))) if len(diff) > 1 else float("nan")
    word, why = beyond(value, unc, T("axial_excess"))
    window = (float(last["rev"].iloc[0]), float(last["rev"].iloc[-1]))
    return Verdict(**base(run, claim, word=word, why=why, windows={"last": window},
                            shows=f"{span(window)}: large fraction in the end eighths minus the middle {value:+.3f} "
                                  f"+- {unc:.3f}", numbers={"excess": (value, unc)}))


def repose_at_the_ends(run, paper_range=False):
    """The end walls' angle of repose above the middle's (the paper: 4-6 deg); periodic: within
    'sigmas' of zero."""
    from analysis.verdicts import in_range
    periodic = run.params.get("boundary") == "periodic"
    claim = ("periodic: no end-wall increase of the angle of repose" if periodic else
             "the end walls' angle of repose 4-6 deg above the middle's" if paper_range else
             "the angle of repose at the end walls above the middle")
    rep = run.summary.get("repose") or {}
    value, unc = rep.get("end_minus_middle_deg"), rep.get("uncertainty_deg")
    if value is None:
        return not_yet(claim, "an angle of repose", runs=[run.name])
    if periodic:
        ok = abs(value) <= T("sigmas") * (unc or 0)
        word, why = ("reproduced" if ok else "not"), f"|{value:.2f}| {'<=' if ok else '>'} {T('sigmas'):g} x {unc:.2f}"
    elif paper_range:
        word, why = in_range(value, unc, *T("paper_repose_deg"))
    else:
        word, why = beyond(value, unc, T("repose_excess_deg"))
    window = (rep.get("from_rev", float("nan")), rep.get("to_rev", float("nan")))
    return Verdict(**base(run, claim, word=word, why=why, windows={"last": window},
                            shows=f"end - middle {value:+.2f} +- {unc:.2f} deg ({span(window)})",
                            numbers={"end_minus_middle_deg": (value, unc)}))


def paper_repose(run):
    return repose_at_the_ends(run, paper_range=True)


def periodic_no_axial(run):
    claim = "periodic boundaries: no axial segregation (phi_a over the last 2 rev stays near its mixed value)"
    op = run.order_parameters
    if len(op) <= 16:
        return not_yet(claim, "order parameters", runs=[run.name])
    end = float(op["rev"].iloc[-1])
    window = (end - T("last_rev"), end)
    value, unc = window_mean(op, "phi_a", *window)
    word, why = beyond(value, unc, T("periodic_phi_a"))
    base_ = float(op["phi_a_random"].iloc[-1]) if "phi_a_random" in op else float("nan")
    return Verdict(**base(run, claim, word=word, why=why, windows={"last": window},
                            shows=f"{span(window)}: phi_a {value:.3f} +- {unc:.3f} (random mixing {base_:.3f})",
                            numbers={"phi_a": (value, unc)}))


# The sequence of states, in the paper's order: the same judges on every drum
SEQUENCE = (radial_first, radial_timing, first_cycle, first_cycle_timing, oscillations_in_rise, oscillation_period,
            early_dissipation, relaxation, relaxation_timing, power, second_cycle, second_cycle_timing,
            final_least, final_drop, final_by_class, axial_at_the_ends)
