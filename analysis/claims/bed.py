"""The claims on the bed at the end: the large particles at the end walls, the end walls' angle of
repose (the paper's 4-6 deg at its scale; periodic: no increase). Each judge takes a
runs.RunTables and returns a verdicts.Verdict (the periodic controls' other rows: claims/controls.py)."""
import numpy as np

from analysis.claims.windows import base, span
from analysis.verdicts import T, Verdict, beyond, in_range, not_yet


def axial_at_the_ends(run):
    claim = f"axial segregation: large particles gather at the end walls (last {T('last_rev'):g} rev)"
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
    periodic = run.periodic
    claim = ("periodic: no end-wall increase of the angle of repose" if periodic else
             f"the end walls' angle of repose {T('paper_repose_deg')[0]:g}-{T('paper_repose_deg')[1]:g} deg above "
             "the middle's" if paper_range else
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
