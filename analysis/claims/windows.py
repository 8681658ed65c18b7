"""The windows of the claims on a run's own timeline (analysis/timeline.py): the mixed start (the
last_rev revolutions from the measured end of the spin-up, never the spin-up itself), the final
state (once the timeline has reached it), the relaxed state; means over them with block-mean
uncertainties, and the words that print them. Plain numpy."""

from analysis.verdicts import T, Verdict, timing
from analysis.windows import change, window_mean  # noqa: F401  (the claims take them from here)

CLASSES = ("diss_ss", "diss_sl", "diss_ll")


def pct(rel, unc=None):
    return f"{100 * rel:+.1f}" + (f" +- {100 * unc:.1f} %" if unc is not None else " %")


def span(w):
    return f"rev {w[0]:.1f}-{w[1]:.1f}"


def radial_note(tl):
    """What follows phi_r's first minimum (the timeline's "radial") where it prints: nothing when phi_r
    rises from it; else that it is the lowest point up to radial_search_rev (or the run's end, sooner)
    with no rise from it: a bed still falling there, or a periodic bed that keeps its core."""
    rad = tl.get("radial")
    if not rad or rad["confirmed"]:
        return ""
    limit, end = T("radial_search_rev"), tl.get("end_rev")
    searched = limit if end is None else min(limit, end)
    return f" (lowest up to rev {searched:.1f}, no rise from it{' yet' if searched < limit else ''})"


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


def relaxed_window(run):
    """The window of the relaxed state: last_rev around the lowest point of the relaxation's
    quasi-stationary minimum once confirmed, else the run's last last_rev revolutions (the final
    state's window, once reached)."""
    rel, w = run.timeline.get("relaxation") or {}, T("last_rev")
    if rel.get("rev") is not None and rel["minimum"]["confirmed"]:
        r = rel["minimum"]["lowest_rev"]
        return (r - w / 2, r + w / 2), "the relaxed minimum"
    end = run.timeline["end_rev"]
    return (end - w, end), "the last revolutions"


def plateau_of(tl, k=0):
    """The quasi-plateau after cycle k of a timeline (timeline.plateau_end), or None before it."""
    cycles = tl.get("cycles") or []
    return cycles[k]["rise"]["plateau"] if len(cycles) > k else None


def rise_of(tl):
    """The dissipation's rise again of a timeline (timeline.rise_again), or None before its relaxation."""
    return (tl.get("relaxation") or {}).get("rise")


def base(run, claim, **kw):
    return dict(claim=claim, runs=[run.name], **kw)


def timing_row(run, claim, rev, uncertainty, paper_rev, number, shows=None, digits=1, **kw):
    """The row of when a stage came, the one way every timing claim is written: found at rev +-
    uncertainty against the paper's revolution (verdicts.timing), shown as 'rev X +- u' unless
    `shows` says more, the stage's revolution kept under numbers[number]."""
    word, why = timing(rev, uncertainty, paper_rev)
    return Verdict(**base(run, claim, word=word, why=why,
                          shows=shows or f"rev {rev:.{digits}f} +- {uncertainty:.{digits}f}",
                          numbers={number: (rev, uncertainty)}, **kw))
