"""The periodic controls, each judged against its walled drum over the same revolutions: without
end walls no axial segregation while the walled bed's phi_a falls, the radial core still there
(phi_r below its random-mixing value), and no fast anti-phase oscillations of phi_a and phi_r in the revolutions
where the walled drum has them (its first rise and its quasi-plateau), as far as the control has
got. Each judge takes the control's runs.RunTables and the walled drum's (seed0; None without one)
and returns a verdicts.Verdict. The angle of repose's row is bed.repose_at_the_ends (periodic:
within 'sigmas' of zero)."""
from analysis import timeline
from analysis.claims.structure import plateau_tiles, rise_window, tile_words, window_oscillations
from analysis.claims.windows import base, plateau_of, radial_note, span, window_mean
from analysis.verdicts import T, Verdict, beyond, finite, not_yet, of_parts


def periodic_no_axial(run, walled=None):
    """phi_a over the control's last last_rev revolutions above periodic_phi_a (no axial
    segregation), judged once the walled drum's phi_a over the same revolutions has fallen below
    that threshold by 'sigmas' uncertainties: before it has, the control says nothing yet."""
    claim = (f"periodic boundaries: no axial segregation (phi_a over the last {T('last_rev'):g} rev stays near "
             "its mixed value while the walled drum's falls)")
    op = run.order_parameters
    if len(op) <= 16:
        return not_yet(claim, "order parameters", runs=[run.name])
    end = float(op["rev"].iloc[-1])
    window = (end - T("last_rev"), end)
    value, unc = window_mean(op, "phi_a", *window)
    word, why = beyond(value, unc, T("periodic_phi_a"))
    mixed = float(op["phi_a_random"].iloc[-1]) if "phi_a_random" in op else float("nan")
    shows = f"{span(window)}: phi_a {value:.3f} +- {unc:.3f} (random mixing {mixed:.3f})"
    numbers = {"phi_a": (value, unc)}
    if walled is not None and len(walled.order_parameters):
        w_value, w_unc = window_mean(walled.order_parameters, "phi_a", *window)
        shows += f"; {walled.name} over the same revolutions: phi_a {w_value:.3f} +- {w_unc:.3f}"
        numbers["walled_phi_a"] = (w_value, w_unc)
        fallen = finite(w_value) and w_value < T("periodic_phi_a") - T("sigmas") * (w_unc if finite(w_unc) else 0)
        if not fallen:
            return not_yet(claim, f"the revolutions where {walled.name}'s phi_a has fallen below "
                                  f"{T('periodic_phi_a'):g}", runs=[run.name, walled.name], shows=shows)
    return Verdict(claim, word, why=why, shows=shows, runs=[run.name] + ([walled.name] if walled else []),
                   windows={"last": window}, numbers=numbers)


def periodic_radial(run, walled=None):
    """The radial core still forms without end walls: phi_r's lowest one-revolution mean up to
    radial_search_rev (the timeline's) below its random-mixing value by more than radial_core,
    beyond 'sigmas' noises of a difference of two such means. Not a minimum it rises from: in the
    walled drum the axial bands drain the core, a periodic bed may keep it."""
    claim = "periodic boundaries: radial segregation still there (phi_r falls below its random-mixing value)"
    rad, op = run.timeline.get("radial"), run.order_parameters
    ref = (walled.timeline.get("radial") if walled is not None else None) or {}
    there = f"; {walled.name}: lowest {ref['value']:.3f} at rev {ref['rev']:.2f}" if ref else ""
    if rad is None or "phi_r_random" not in op:  # (an analysis of older code has no baseline)
        return not_yet(claim, "phi_r's first revolutions and its random-mixing baseline", runs=[run.name])
    rev, phi_r = op["rev"].to_numpy(dtype=float), op["phi_r"].to_numpy(dtype=float)
    mixed = float(op["phi_r_random"].mean())
    u = 2 ** 0.5 * timeline.noise(rev, phi_r)
    drop = mixed - rad["value"]
    word, why = beyond(drop, u, T("radial_core"))
    shows = (f"phi_r lowest at rev {rad['rev']:.2f}{radial_note(run.timeline)} ({rad['value']:.3f}; random "
             f"mixing {mixed:.3f}: {drop:.3f} below){there}")
    searched = run.timeline["end_rev"] >= T("radial_search_rev") or run.finished
    if word != "reproduced" and not searched:
        return not_yet(claim, f"phi_r's lowest point up to rev {T('radial_search_rev'):g} (the control at rev "
                              f"{run.timeline['end_rev']:.1f})", runs=[run.name], shows=shows)
    return Verdict(**base(run, claim, word=word, why=why, shows=shows,
                          numbers={"radial_drop": (drop, u), "radial_rev": (rad["rev"], rad["uncertainty"])}))


def oscillation_windows(walled):
    """The walled drum's windows of fast oscillations: its first rise (from the earlier minimum to
    the quasi-plateau) and its first quasi-plateau in windows of the rise's length (as its own judge
    cuts them: structure.oscillations_on_plateau); [] before its first cycle."""
    cycles = walled.timeline.get("cycles") or []
    if not cycles:
        return []
    rise = rise_window(cycles[0])
    out = [rise]
    p = plateau_of(walled.timeline)
    if p and p["to_rev"] - p["from_rev"] >= T("oscillation_min_rev"):
        out += plateau_tiles(p["from_rev"], p["to_rev"], max(rise[1] - rise[0], T("oscillation_min_rev")))
    return out


def periodic_no_oscillations(run, walled=None):
    """No fast anti-phase oscillations without end walls: in the walled drum's windows of fast
    oscillations (oscillation_windows), cut at the control's end, no phi_a period stands out of red
    noise (p >= period_p_value) and phi_a's amplitude at the best period is below
    phi_o_amplitude_ratio x the walled drum's there (the paper's 'hardly visible'). A window the
    control has covered for fewer than oscillation_min_rev revolutions is left for later; the
    compared revolutions are printed."""
    claim = ("periodic boundaries: no fast anti-phase oscillations of phi_a and phi_r in the revolutions where the "
             "walled drum has them")
    if walled is None:
        return not_yet(claim, "a walled run of the same drum", runs=[run.name])
    windows = oscillation_windows(walled)
    if not windows:
        return not_yet(claim, f"{walled.name}'s first common minimum and its rise", runs=[run.name, walled.name])
    end = run.timeline["end_rev"]
    covered = [(lo, min(hi, end)) for lo, hi in windows if min(hi, end) - lo >= T("oscillation_min_rev")]
    if not covered:
        lo = windows[0][0]
        return not_yet(claim, f"rev {lo:.1f}-{lo + T('oscillation_min_rev'):.1f} ({walled.name}'s rise from rev "
                              f"{lo:.1f}; the control at rev {end:.1f})", runs=[run.name, walled.name],
                       shows=f"{walled.name} oscillates in " + ", ".join(span(w) for w in windows))
    mine = [window_oscillations(run, *w) for w in covered]
    theirs = [window_oscillations(walled, *w) for w in covered]
    limit, ratio = T("period_p_value"), T("phi_o_amplitude_ratio")
    quiet = [not (finite((m["period_a"] or {}).get("p_value")) and m["period_a"]["p_value"] < limit) for m in mine]
    # no period at all in a window (no amplitude at it) is no oscillation there
    small = [not finite(m["amplitude_at_period"]["a"]) or (finite(t["amplitude_at_period"]["a"]) and
             m["amplitude_at_period"]["a"] < ratio * t["amplitude_at_period"]["a"]) for m, t in zip(mine, theirs)]
    n = len(covered)
    parts = [(f"no significant phi_a period (p >= {limit:g}) in {sum(quiet)} of {n} window(s)", all(quiet)),
             (f"phi_a's amplitude below {ratio:g} x {walled.name}'s in {sum(small)} of {n} window(s)", all(small))]
    word, why = of_parts(parts)

    left = [w for w in windows if w[1] > end]
    shows = "; ".join(f"{span((m['from_rev'], m['to_rev']))}: {tile_words(m)} ({walled.name}'s phi_a "
                      f"{t['amplitude_at_period']['a']:.4f})" for m, t in zip(mine, theirs))
    shows += f" (compared: {', '.join(span(w) for w in covered)}" + (
        f"; later: {walled.name}'s windows to rev {windows[-1][1]:.1f})" if left else ")")
    waits = f"the control to rev {windows[-1][1]:.1f}" if left and not run.finished else ""
    return Verdict(claim, word, why=why + (f"; waits for {waits}" if waits else ""), shows=shows,
                   runs=[run.name, walled.name], parts=parts, waits_for=waits,
                   windows={f"window_{k}": w for k, w in enumerate(covered)},
                   numbers={"amplitude_a": (mine[0]["amplitude_at_period"]["a"], None),
                            "p_value": ((mine[0]["period_a"] or {}).get("p_value"), None)})
