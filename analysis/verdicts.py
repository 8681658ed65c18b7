"""What a verdict of the reproduction report is, and every number the verdicts rest on.

One result type, `Verdict`: the claim, the runs it read, the windows (revolution spans) it
judged, the numbers with their uncertainties, the verdict word and the comparison that decided
it. REPRODUCTION.md and results/reproduction/claims.json are both written from Verdicts; no
verdict is read back out of text.

The words: *reproduced*, *partly*, *not*, *not yet* (the run has not reached the stage the
claim needs; `waits_for` says which). A number judged against a threshold: reproduced when it
is beyond it by more than `sigmas` uncertainties, not when short of it by more, partly in
between (`beyond`). A claim of several parts: each part is judged and printed; reproduced when
all hold, partly when its first part and at least one other hold (of two parts: the first), not
otherwise (`of_parts`).
Plain Python and numpy.
"""
import dataclasses
import math

import numpy as np

WORDS = ("reproduced", "partly", "not", "not yet")

# What the verdicts and the run timelines rest on, in one table (REPRODUCTION.md prints it):
# name -> (value, where it is used, what it means)
THRESHOLDS = {
    "sigmas": (2, "all", "a number beyond its threshold by more than this many uncertainties: reproduced; short "
                         "of it by more: not; in between: partly"),
    "last_rev": (2.0, "all", "the length of a window of state: the mixed start (from the end of the spin-up), the "
                             "final state, the bed at the end"),
    "block_rev": (0.25, "all", "the quarter revolution: the paper's running means, and the blocks whose means give "
                               "a window's uncertainty"),
    # the timeline (analysis/timeline.py)
    "spinup_tolerance": (0.03, "timeline", "the spin-up ends after the last quarter-revolution mean of the total "
                                           "dissipation or power, before the plateau window, that lies outside "
                                           "this fraction of its early plateau (or 'sigmas' spreads of those "
                                           "means, where larger)"),
    "spinup_plateau_rev": ((1.0, 3.0), "timeline", "the early plateau of dissipation and power: their median "
                                                   "quarter-revolution mean over these revolutions"),
    "minimum_window_rev": (1.0, "timeline", "a minimum is the lowest point of the one-revolution running mean in "
                                            "a trough it rises from on both sides by more than 'sigmas' times the "
                                            "noise of a difference of two such means; its uncertainty is the "
                                            "half-width of the span within 'sigmas' noise of its value"),
    "minima_within_rev": (1.5, "timeline", "minima of phi_o and phi_a this close (plus their uncertainties) are "
                                           "one common minimum"),
    "standing_out_ratio": (2.0, "timeline", "a cycle's minimum stands out of the series' dips: at least this many "
                                            "times as prominent as every dip that does not (at most three do)"),
    "radial_search_rev": (5.0, "timeline", "phi_r's first minimum is looked for up to this revolution"),
    "plateau_slope": (0.005, "timeline", "the fast rise after a minimum ends (the quasi-plateau begins) where the "
                                         "slope of phi_o and of phi_a over the next plateau_span_rev is below this "
                                         "[per revolution]"),
    "plateau_span_rev": (2.0, "timeline", "the span over which the slope at the rise's end is fitted"),
    "relaxation_drop": (0.02, "timeline", "the dissipation has left its early level when its one-revolution mean "
                                          "lies below it by more than this fraction and 'sigmas' noise, for a "
                                          "revolution or more; it rises again when it lies above its "
                                          "quasi-stationary minimum by as much (this fraction of the early level)"),
    # the claims (analysis/claims/)
    "radial_by_rev": (2.5, "radial first", "the paper's first minimum of phi_r (~2.5 rev)"),
    "paper_first_rev": (11.0, "first cycle", "the paper's first common minimum of phi_o and phi_a"),
    "paper_second_rev": (38.0, "second cycle", "the paper's second minimum of phi_o"),
    "paper_relaxation_rev": (8.0, "relaxation", "where the paper's total dissipation starts to relax (rev 8-30)"),
    "paper_plateau_rev": (15.0, "timeline table", "where the paper's fast rise after its first minimum ends in the "
                                                  "quasi-plateau (about)"),
    "paper_relaxed_rev": (30.0, "dissipation rise", "where the paper's dissipation reaches its quasi-stationary "
                                                    "minimum and rises again (fig. 5: 'near revolution number 30')"),
    "paper_second_start_rev": (30.0, "second cycle", "where the paper's quasi-plateau ends and its second cycle "
                                                     "begins (fig. 3: 'starts after about 30 revolutions')"),
    "rise_recovery": (0.5, "dissipation rise", "the dissipation's rise comes 'almost as high as during the initial "
                                               "state' when its highest one-revolution mean since brings back more "
                                               "than this share of the relaxation's drop (nearer the early level "
                                               "than the minimum)"),
    "paper_final_rev": ((80.0, 100.0), "timeline table", "the paper's final state (its runs' last revolutions)"),
    "on_time_rev": (1.5, "timing rows", "a stage within this (and 'sigmas' uncertainties) of the paper's "
                                        "revolution comes on time; later: late, earlier: early"),
    "pending_rev": (5.0, "timing rows", "a stage a running run has not reached may still be placed up to this "
                                        "many revolutions before its end, once the revolutions after it confirm "
                                        "it (a minimum by the rise after it: paper seed0's first, 4.6 rev); its "
                                        "timing row reads late once even that revolution is"),
    "axial_excess": (0.0, "axial", "large fraction at the ends minus the middle, last 2 rev: above this"),
    "end_eighths": ((0, 7), "axial", "the eighths of the length at the end walls (counted from 0)"),
    "middle_eighths": ((3, 4), "axial", "the eighths in the middle"),
    "repose_excess_deg": (0.0, "repose", "end - middle angle of repose above this (periodic: within 'sigmas' of 0)"),
    "paper_repose_deg": ((4.0, 6.0), "repose", "the paper's end - middle angle: reproduced within 'sigmas' of "
                                               "this range"),
    "radial_core": (0.03, "periodic", "the radial core is there when phi_r's lowest one-revolution mean (up to "
                                      "radial_search_rev) lies below its random-mixing value by more than this "
                                      "(and 'sigmas' noise): a periodic bed keeps its core, with no minimum it rises "
                                      "from"),
    "periodic_phi_a": (0.95, "periodic", "phi_a over the last 2 rev above this: no axial segregation (segregated "
                                         "beds reach 0.90 at D = 0.10 m)"),
    "paper_drop": (0.25, "final state", "the paper's drop of the total dissipation, mixed start -> final state"),
    "dissipation_drop": (0.20, "final state", "the total's relative drop, mixed start -> final state, above this "
                                              "(paper: ~25 %)"),
    "about_constant": (0.10, "dissipation, power", "a relative change within this, or within 'sigmas', is "
                                                   "'about constant' (large-large, the end walls, the early total)"),
    "considerable_change": (0.20, "early dissipation", "a class's relative change larger than this, and larger than "
                                                       "'sigmas' uncertainties, is considerable (the paper gives "
                                                       "no number): |change| > max(this, sigmas x u)"),
    "cylinder_share": (0.5, "power", "the cylinder's share of the delivered power above this"),
    "oscillation_min_rev": (3.0, "oscillations", "a rise shorter than this has too few periods to be judged"),
    "period_p_value": (0.05, "oscillations", "a period is significant when fewer than this share of red-noise "
                                             "surrogates fit as well (p-value below this)"),
    "paper_period_rev": (1.5, "oscillations", "the paper's period of the fast oscillations"),
    "period_factor": (1.5, "oscillations", "a period within this factor of the paper's is the paper's"),
    "antiphase_deg": (135, "oscillations", "phi_a and phi_r in anti-phase: their phase difference at least this"),
    "phi_o_amplitude_ratio": (0.5, "oscillations", "phi_o's amplitude at the period below this times phi_a's: "
                                                   "hardly visible"),
    "plateau_amplitude_ratio": (1.0, "oscillations", "the oscillations on the quasi-plateau come 'to a lesser "
                                                     "extent' when phi_a's amplitude there is below this times "
                                                     "the rise's"),
    "seed_share": (0.5, "seed by seed", "a claim judged per seed is reproduced (partly) when at least this share "
                                        "of the seeds say so (partly or better)"),
}


def T(name):
    """The value of a threshold of THRESHOLDS."""
    return THRESHOLDS[name][0]


def threshold_lines():
    """THRESHOLDS as markdown lines."""
    return (["| threshold | value | used by | meaning |", "|---|---|---|---|"]
            + [f"| `{name}` | {value} | {where} | {meaning} |" for name, (value, where, meaning) in THRESHOLDS.items()])


@dataclasses.dataclass
class Verdict:
    """One claim judged: `word` one of WORDS; `why` the comparison that decided it (printed after
    the word); `shows` what the runs show, in words made from `numbers` ({name: (value,
    uncertainty)}); `windows` {name: (from_rev, to_rev)}; `waits_for` the stage a 'not yet' waits
    for; `parts` [(part, holds)] of a claim of several parts."""
    claim: str
    word: str
    shows: str = ""
    why: str = ""
    runs: list = dataclasses.field(default_factory=list)
    windows: dict = dataclasses.field(default_factory=dict)
    numbers: dict = dataclasses.field(default_factory=dict)
    parts: list = dataclasses.field(default_factory=list)
    waits_for: str = ""
    figure: str = ""

    def __post_init__(self):
        if self.word not in WORDS:
            raise ValueError(f"verdict word {self.word!r}: one of {WORDS}")

    @property
    def text(self):
        """The verdict as REPRODUCTION.md prints it: the word, then why."""
        why = self.why or (f"waits for {self.waits_for}" if self.waits_for else "")
        return self.word + (f" ({why})" if why else "")

    def as_dict(self):
        return clean(dataclasses.asdict(self))


# Significant digits of every float claims.json and analysis.json keep: more than any printed digit
# (REPRODUCTION.md prints at most 4-5) and far finer than any uncertainty a verdict weighs, far
# coarser than the last-digit noise another CPU's arithmetic gives (1e-16 to 1e-12 relative), so
# that a fresh clone's report on any CPU writes the same files
JSON_DIGITS = 6


def clean(obj):
    """JSON-safe: tuples as lists, NaN and infinities as None, numpy scalars as Python's, floats to
    JSON_DIGITS significant digits."""
    if isinstance(obj, dict):
        return {str(k): clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [clean(v) for v in obj]
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        obj = obj.item()
    if isinstance(obj, float):
        return float(f"{obj:.{JSON_DIGITS}g}") if math.isfinite(obj) else None
    return obj


def not_yet(claim, waits_for, **kw):
    return Verdict(claim, "not yet", shows=kw.pop("shows", f"waits for {waits_for}"), waits_for=waits_for, **kw)


def finite(x):
    return x is not None and np.isfinite(x)


def beyond(value, uncertainty, threshold, larger=True, unit=""):
    """(word, comparison) for 'value beyond threshold': reproduced when beyond it by more than
    'sigmas' uncertainties, not when short of it by more, partly in between. The comparison is
    printed with the numbers it compared, unrounded enough to show an edge (unit after them). No
    number (NaN: e.g. the relative change of a column whose first window is zero): not, saying so."""
    if not finite(value):
        return "not", f"no number to compare with {threshold:.4g}{unit} (got {value})"
    u = float(uncertainty) if finite(uncertainty) else 0.0
    margin = (value - threshold) if larger else (threshold - value)
    s = T("sigmas")
    if margin > s * u:
        word, rel = "reproduced", ">"
    elif margin < -s * u:
        word, rel = "not", "<"
    else:
        word, rel = "partly", "within"
    side = "beyond" if larger else "below"
    return word, (f"{value:.4g}{unit} {side} {threshold:.4g}{unit}: margin {margin:+.4g}{unit} {rel} "
                  + (f"+-{s:g} x {u:.3g}" if rel == "within" else f"{'' if rel == '>' else '-'}{s:g} x {u:.3g}")
                  + unit)


def of_parts(parts):
    """The word of a claim of several parts [(name, holds)]: reproduced when all hold, partly when
    the first and at least one other do (of two parts: the first), not otherwise; and the parts in
    words (yes / no each)."""
    holds = [bool(h) for _, h in parts]
    word = "reproduced" if all(holds) else ("partly" if holds[0] and (any(holds[1:]) or len(holds) == 2) else "not")
    return word, "; ".join(f"{name}: {'yes' if h else 'no'}" for (name, _), h in zip(parts, holds))


def in_range(value, uncertainty, lo, hi):
    """(word, comparison): reproduced when value is within 'sigmas' uncertainties of [lo, hi]."""
    u = T("sigmas") * (uncertainty or 0.0)
    word = "reproduced" if lo - u <= value <= hi + u else "not"
    return word, f"{value:.2f} against [{lo:g}, {hi:g}] widened by {T('sigmas'):g} x {uncertainty or 0.0:.2f}"


def timing(found_rev, uncertainty, paper_rev):
    """(word, comparison) of when a stage came against the paper's revolution: reproduced when
    within on_time_rev + 'sigmas' uncertainties, else not, saying late or early and by how much."""
    d = found_rev - paper_rev
    allowed = T("on_time_rev") + T("sigmas") * (uncertainty or 0.0)
    if abs(d) <= allowed:
        return "reproduced", f"on time: {d:+.1f} rev, within {allowed:.1f}"
    return "not", f"{'late' if d > 0 else 'early'} by {abs(d):.1f} rev (allowed {allowed:.1f})"


def late_by_at_least(end_rev, paper_rev, uncertainty=0.0):
    """(how late at least, allowed) for a stage a running run has not reached by end_rev, or None
    while it may still come on time: the earliest revolution it can still be placed at is
    pending_rev before the run's end; late once that is beyond the paper's revolution by more than
    timing()'s tolerance (on_time_rev + 'sigmas' x uncertainty, the uncertainty the stage would
    have: its counterpart's), so that no stage found later can turn the row to on time."""
    d = end_rev - T("pending_rev") - paper_rev
    allowed = T("on_time_rev") + T("sigmas") * (uncertainty or 0.0)
    return (d, allowed) if d > allowed else None


def pending(claim, waits_for, end_rev, paper_rev, uncertainty=0.0, **kw):
    """The timing row of a stage a running run has not reached: not yet (waiting for waits_for)
    while it may still come on time, else 'not (late by at least X rev)' (late_by_at_least), still
    naming what it waits for."""
    late = late_by_at_least(end_rev, paper_rev, uncertainty)
    if late is None:
        return not_yet(claim, waits_for, **kw)
    d, allowed = late
    why = (f"late by at least {d:.1f} rev (allowed {allowed:.1f}): not reached by rev {end_rev:.1f}; once it "
           f"comes, no earlier than rev {end_rev - T('pending_rev'):.1f}")
    return Verdict(claim, "not", shows=kw.pop("shows", f"waits for {waits_for}"), why=why, waits_for=waits_for,
                   **kw)


def over_seeds(claim, verdicts):
    """One Verdict for a claim judged seed by seed (verdicts: the seeds', first seed first):
    reproduced when at least seed_share of them say so, partly when that share say partly or
    better, else the first seed's word; 'not yet' when the first seed waits."""
    if not verdicts:
        return not_yet(claim, "a run")
    v0, n = verdicts[0], len(verdicts)
    if n == 1 or v0.word == "not yet":
        return dataclasses.replace(v0, claim=claim)
    full = sum(v.word == "reproduced" for v in verdicts)
    part = full + sum(v.word == "partly" for v in verdicts)
    if full >= T("seed_share") * n:
        word, why = "reproduced", f"{full} of {n} seeds"
    elif part >= T("seed_share") * n:
        word, why = "partly", f"{part} of {n} seeds partly or better"
    else:
        word, why = v0.word, f"first seed; {part} of {n} seeds partly or better"
    def seed(v):
        return v.runs[0].rsplit("/", 1)[-1] if v.runs else "?"
    shows = f"{seed(v0)}: {v0.shows}; other seeds: " + ", ".join(f"{seed(v)} {v.word}" for v in verdicts[1:])
    return dataclasses.replace(v0, claim=claim, word=word, why=why, shows=shows,
                               runs=[r for v in verdicts for r in v.runs])
