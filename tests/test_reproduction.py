"""The reproduction report: its figures, the run timelines (known answers on synthetic runs with the
paper's sequence placed where asked), the claims judged on them, and the writer."""
import json
import os

import numpy as np
import pandas as pd
import pytest

from analysis import figures, reproduction, scale_table


def test_seed_band_mean_lies_inside_the_band_and_the_runs():
    rev = np.arange(0, 10.01, 0.125)
    runs = [pd.DataFrame({"rev": rev, "phi_a": 0.9 - 0.01 * k - 0.005 * rev}) for k in range(4)]
    runs.append(pd.DataFrame({"rev": rev[rev <= 6], "phi_a": (0.85 - 0.005 * rev)[rev <= 6]}))  # a shorter run
    band = figures.seed_band(runs, "phi_a")
    assert band["rev"].max() == pytest.approx(6.0)  # only where every run has data
    assert (band["runs"] == 5).all()
    grid = band["rev"].to_numpy()
    each = np.array([np.interp(grid, r["rev"], r["phi_a"]) for r in runs])
    assert ((each.min(axis=0) <= band["mean"]) & (band["mean"] <= each.max(axis=0))).all()  # among the runs
    assert (band["std"] > 0).all()
    at3 = np.array([0.9 - 0.01 * k - 0.015 for k in range(4)] + [0.85 - 0.015])
    row = band[np.isclose(band["rev"], 3.0)].iloc[0]
    assert row["mean"] == pytest.approx(at3.mean()) and row["std"] == pytest.approx(at3.std(ddof=1))


def test_large_fraction_by_eighth():
    L = 0.08
    y = np.linspace(-L / 2 + 1e-4, L / 2 - 1e-4, 800)
    species = (np.abs(y) > 0.3 * L).astype(int)  # large only in the outer parts
    from analysis.order_parameters import large_fraction_by_eighth

    frac = large_fraction_by_eighth({"pos": np.stack([0 * y, y, 0 * y], 1), "species": species}, L)
    assert frac[0] == 1.0 and frac[7] == 1.0 and frac[3] == 0.0 and frac[4] == 0.0


def _power_ts(drop_large, rev_max=10.0, seed=0):
    rev = np.arange(1, int(rev_max * 40) + 1) / 40
    rng = np.random.default_rng(seed)
    frac = rev / rev_max
    return pd.DataFrame({"rev": rev, "t": rev,
                         "power_cyl_small": 0.040 + rng.normal(0, 1e-4, len(rev)),
                         "power_cyl_large": 0.040 * (1 - drop_large * frac) + rng.normal(0, 1e-4, len(rev)),
                         "power_end_small": 0.009 + rng.normal(0, 1e-5, len(rev)),
                         "power_end_large": 0.009 + rng.normal(0, 1e-5, len(rev))})


def test_energy_seed_means_band_contains_the_mean():
    tss = [_power_ts(0.2, seed=k) for k in range(3)]
    fig = figures.fig_energy_seed_means(tss, {"power_cyl_large": "large"}, "t", "W")
    ax = fig.axes[0]
    mean_line = [ln for ln in ax.lines if ln.get_linewidth() == 2][0]
    band = ax.collections[0].get_paths()[0].vertices
    y = np.asarray(mean_line.get_ydata())
    assert len([ln for ln in ax.lines if ln.get_linewidth() == 0.5]) == 3
    assert band[:, 1].min() <= y.min() and y.max() <= band[:, 1].max()


def test_campaign_cost_adds_up_the_sessions_by_cpu_and_threads():
    """Known answer: three ended sessions (two on one thread of one CPU, one on two threads) and a
    running one (not counted): revolutions and hours add up per CPU and thread count."""
    cpu = {"build": {"cpu": "X"}}
    meta = {"sessions": [dict(cpu, threads=1, from_rev=0.0, to_rev=0.5, wall_s=3600, ended="t"),
                         dict(cpu, threads=1, from_rev=0.5, to_rev=1.5, wall_s=7200, ended="t"),
                         dict(cpu, threads=2, from_rev=1.5, to_rev=3.5, wall_s=7200, ended="t"),
                         dict(cpu, threads=2, from_rev=3.5)]}
    one, two = scale_table.campaign_cost(meta)
    assert (one["cpu"], one["threads"], one["revs"], one["hours"]) == ("X", 1, 1.5, 3.0)
    assert one["rate"] == pytest.approx(0.5) and one["cpu_hours_per_rev"] == pytest.approx(2.0)
    assert (two["threads"], two["rate"], two["cpu_hours_per_rev"]) == (2, 1.0, 2.0)
    assert scale_table.campaign_cost({"sessions": [{"threads": 1, "from_rev": 0, "to_rev": 1, "wall_s": 36,
                                                      "ended": "t"}]})[0]["cpu"] == "not recorded"



# --- the run's timeline: known answers ------------------------------------------------------------
from analysis import claims, oscillations, stages, timeline, verdicts  # noqa: E402
from analysis.verdicts import T, Verdict  # noqa: E402
import synthetic  # noqa: E402


def sequence_run(finished=True, end_rev=45.0, **kw):
    op, ts = synthetic.sequence_tables(end_rev=end_rev, **kw)
    return synthetic.tables_run(op, ts, finished=finished)


@pytest.mark.parametrize("first", [8.0, 11.0, 16.0])
def test_the_timeline_finds_the_papers_sequence_where_it_is_placed(first):
    """The paper's sequence placed with its first common minimum at rev 8, 11 and 16 (the second 27
    rev later), a spin-up ramp of 0.3 rev, phi_r's minimum at 2.5, the dissipation relaxing from 3
    rev before the first minimum, noise, the run 7 rev past the second minimum: each stage within
    its tolerance."""
    run = sequence_run(first_rev=first, second_rev=first + 27, end_rev=first + 34)
    tl = run.timeline
    assert tl["spin_up"]["rev"] == pytest.approx(0.3, abs=0.15)  # the ramp's e-folding is 0.075 rev
    assert tl["radial"]["confirmed"] and tl["radial"]["rev"] == pytest.approx(2.5, abs=0.25)
    first_c, second_c = tl["cycles"]
    for c, at in ((first_c, first), (second_c, first + 27)):
        assert c["rev"] == pytest.approx(at, abs=max(0.5, c["uncertainty"]))
        assert c["uncertainty"] < 1.0
        assert c["rise"]["ended"] and c["rise"]["to_rev"] == pytest.approx(at + 4.0, abs=1.0)  # the rise lasts 4 rev
    assert tl["relaxation"]["rev"] == pytest.approx(first - 3.0, abs=1.0)
    assert tl["relaxation"]["minimum"]["confirmed"]
    assert tl["relaxation"]["minimum"]["rev"] == pytest.approx(first + 3.0, abs=1.0)  # flat from 3 rev after
    assert tl["final"]["reached"] and tl["final"]["to_rev"] == pytest.approx(first + 34, abs=0.1)


@pytest.mark.parametrize("first, on_time", [(8.0, False), (11.0, True), (16.0, False)])
def test_a_late_or_early_stage_reads_as_late_or_early_not_as_absent(first, on_time):
    run = sequence_run(first_rev=first, second_rev=first + 27, end_rev=first + 34)
    cycle, when = claims.first_cycle(run), claims.first_cycle_timing(run)
    assert cycle.word == "reproduced"
    assert when.word == ("reproduced" if on_time else "not")
    if not on_time:
        assert ("late" if first > 11 else "early") in when.why
    assert claims.second_cycle(run).word == "reproduced"
    assert claims.second_cycle_timing(run).word == ("reproduced" if on_time else "not")
    relaxed = claims.relaxation_timing(run)  # from 3 rev before the minimum: rev 5 against 8 when first = 8
    assert relaxed.word == "reproduced" if on_time else (relaxed.word == "reproduced" or
                                                        ("early" if first < 11 else "late") in relaxed.why)


def test_no_start_window_contains_the_spin_up():
    """A ramp over the first 0.3 rev: the old 'first 2 revolutions' mean lies low by several per
    cent; the mixed-start window begins at the measured end of the spin-up and sits at the plateau."""
    run = sequence_run(first_rev=11.0, second_rev=None)
    d = run.dissipation
    plateau = run.timeline["spin_up"]["plateau"]["diss_total"]
    old = d.loc[d["rev"] <= 2.0, "diss_total"].mean()
    lo, hi = claims.mixed_start(run)
    new = claims.window_mean(d, "diss_total", lo, hi)[0]
    assert (plateau - old) / plateau > 0.02
    assert abs(new - plateau) / plateau < 0.005
    assert lo >= run.timeline["spin_up"]["rev"]
    v = claims.early_dissipation(run)
    assert v.windows["first"][0] == lo


@pytest.mark.parametrize("period, phase, expected", [(1.5, 180.0, "reproduced"), (1.2, 180.0, "reproduced"),
                                                     (1.5, 0.0, "not")])
def test_oscillations_of_known_period_and_phase_in_the_rise(period, phase, expected):
    run = sequence_run(first_rev=11.0, second_rev=None, period_rev=period, osc_phase_r_deg=phase, rise_rev=5.0)
    v = claims.oscillations_in_rise(run)
    assert v.word == expected, v.text
    assert v.numbers["period_rev"][0] == pytest.approx(period, rel=0.05)
    lo, hi = v.windows["rise"]
    assert lo == pytest.approx(11.0, abs=1.0) and hi == pytest.approx(16.0, abs=1.0)


@pytest.mark.parametrize("amplitude, phase, expected", [(0.01, 180.0, "reproduced"), (0.03, 180.0, "partly"),
                                                        (0.01, 0.0, "partly"), (0.0, 180.0, "not")])
def test_oscillations_on_the_quasi_plateau_weaker_than_in_the_rise(amplitude, phase, expected):
    """Oscillations placed on the quasi-plateau (rev 16-32), anti-phase or in phase, weaker (0.01)
    or stronger (0.03) than the rise's 0.02, or none (noise only: its phase may fall in anti-phase,
    its period is not significant): judged on the plateau the timeline finds."""
    run = sequence_run(first_rev=11.0, second_rev=38.0, end_rev=45.0, rise_rev=5.0, plateau_osc_amplitude=amplitude,
                       osc_phase_r_deg=phase)
    v = claims.oscillations_on_plateau(run)
    assert v.word == expected, v.text
    lo, hi = v.windows["plateau"]
    assert lo == pytest.approx(16.0, abs=1.5) and hi == pytest.approx(32.0, abs=1.5)
    if amplitude:
        assert v.numbers["period_rev"][0] == pytest.approx(1.0, rel=0.05)
        assert v.numbers["amplitude_a"][0] == pytest.approx(amplitude, rel=0.2)
    assert "the fall after it, rev 3" in v.shows


def test_a_wandering_period_on_a_long_plateau_is_measured_window_by_window():
    """Oscillations stronger than the rise's (0.025 against 0.02) on a 22-rev plateau, their period
    taking turns between 0.75 and 1.0 rev every 5 rev (paper seed0's plateau): one sinusoid over the
    whole plateau finds them at about half their amplitude, below the rise's, 'lesser' by
    construction; judged in windows of the rise's length they are stronger than the rise's (partly:
    not lesser), the period significant in the windows together."""
    run = sequence_run(first_rev=11.0, second_rev=None, end_rev=37.0, finished=False, rise_rev=5.0,
                       plateau_osc_amplitude=0.025, plateau_period_rev=(0.75, 1.0))
    lo, hi = run.timeline["cycles"][0]["rise"]["plateau"]["from_rev"], run.timeline["end_rev"]
    whole = claims.structure.window_oscillations(run, lo, hi)["amplitude_at_period"]["a"]
    in_rise = claims.structure.window_oscillations(run, *claims.structure.rise_window(run.timeline["cycles"][0]))
    assert whole < in_rise["amplitude_at_period"]["a"] < 0.02
    v = claims.oscillations_on_plateau(run)
    assert v.word == "partly", v.text
    assert [h for _, h in v.parts] == [True, True, True, False]
    assert v.numbers["amplitude_a"][0] == pytest.approx(0.025, rel=0.25)
    assert "windows together (Fisher's p = " in v.why and " in 4 of 4 windows" in v.why


def test_fishers_combined_p_value_known_answers():
    """One test: its own p. Two of p = 0.1: -2 ln(0.01) = 9.21 on 4 degrees, p = 0.01 (1 + 4.605) =
    0.056. Noise-like p-values (0.5 each) stay insignificant; a missing period counts as 1."""
    assert oscillations.fisher_combined([0.03]) == pytest.approx(0.03)
    assert oscillations.fisher_combined([0.1, 0.1]) == pytest.approx(0.01 * (1 - np.log(0.01)), rel=1e-9)
    assert oscillations.fisher_combined([0.5] * 4) > 0.5
    assert oscillations.fisher_combined([0.01, None]) == oscillations.fisher_combined([0.01, 1.0])


def test_no_quasi_plateau_oscillations_before_the_plateau_or_without_a_cycle():
    assert claims.oscillations_on_plateau(sequence_run(first_rev=11.0, second_rev=None, end_rev=14.0,
                                                       finished=False)).word == "not yet"
    assert claims.oscillations_on_plateau(sequence_run(first_rev=None, end_rev=20.0)).word == "not"


def test_sinusoid_fit_finds_a_known_period_in_a_short_window_over_a_rising_trend():
    rev = np.arange(0, 4.01, 0.125)
    rng = np.random.default_rng(1)
    y = 0.4 + 0.08 * rev - 0.01 * rev ** 2 + 0.02 * np.sin(2 * np.pi * rev / 1.4 + 0.3) + rng.normal(0, 0.002, len(rev))
    est = oscillations.sinusoid_fit(rev, y, 0.5, 2.25)
    assert est["period_rev"] == pytest.approx(1.4, rel=0.03) and est["significant"]
    noise_only = 0.4 + 0.08 * rev + rng.normal(0, 0.01, len(rev))
    assert not oscillations.sinusoid_fit(rev, noise_only, 0.5, 2.25)["significant"]


def test_a_series_that_only_falls_has_no_cycle():
    running = sequence_run(first_rev=None, second_rev=None, end_rev=20.0, finished=False)
    assert running.timeline["cycles"] == []
    assert claims.first_cycle(running).word == "not yet"
    assert claims.first_cycle(running).waits_for == "a first common minimum"
    assert claims.oscillations_in_rise(running).word == "not yet"
    finished = sequence_run(first_rev=None, second_rev=None, end_rev=20.0, finished=True)
    assert claims.first_cycle(finished).word == "not"
    assert claims.first_cycle_timing(finished).word == "not"


def test_a_run_that_stops_mid_rise():
    """The first minimum at rev 16 and the run stopped at rev 18 (2 rev into a 4-rev rise): the
    minimum and a rise, no quasi-plateau yet (partly), the oscillations wait for 3 rev of rise, the
    second cycle and the final state wait."""
    run = sequence_run(first_rev=16.0, second_rev=None, end_rev=18.0, finished=False)
    c = run.timeline["cycles"][0]
    assert c["rev"] == pytest.approx(16.0, abs=0.6) and not c["rise"]["ended"]
    v = claims.first_cycle(run)
    assert v.word == "partly" and [h for _, h in v.parts] == [True, True, False]
    assert v.waits_for == "the quasi-plateau" and v.text.endswith("; waits for the quasi-plateau)")
    assert claims.oscillations_in_rise(run).word == "not yet"
    assert claims.second_cycle(run).word == "not yet"
    for judge in (claims.final_least, claims.final_drop, claims.final_by_class):
        assert judge(run).word == "not yet" and "second cycle" in judge(run).waits_for
    assert not run.timeline["final"]["reached"]


@pytest.mark.parametrize("first, on_time", [(11.0, True), (16.0, False)])
def test_the_quasi_plateau_ends_where_phi_o_and_phi_a_fall_into_the_second_cycle(first, on_time):
    """The second cycle's fall begins 6 rev before its minimum (synthetic.sequence_tables): the first
    quasi-plateau runs from the rise's end (4 rev after the first minimum) to that fall, found within
    half the slope's span; the last quasi-plateau has not ended at the run's end. First minimum at
    11 (second 38): the fall from rev 32, on time against the paper's ~30; at 16 (second 43): from
    37, late."""
    second = first + 27
    run = sequence_run(first_rev=first, second_rev=second, end_rev=second + 7)
    one, two = (c["rise"]["plateau"] for c in run.timeline["cycles"])
    assert one["ended"] and one["from_rev"] == pytest.approx(first + 4.0, abs=1.0)
    assert one["to_rev"] == pytest.approx(second - 6.0, abs=one["uncertainty"])
    assert not two["ended"] and two["to_rev"] == pytest.approx(second + 7.0, abs=0.1)
    v = claims.second_cycle_start(run)
    assert v.word == ("reproduced" if on_time else "not"), v.text
    assert v.numbers["fall_rev"][0] == one["to_rev"]
    assert "late" in v.why or on_time
    assert scale_table.plateau_at(run.timeline, 0) == f"rev {one['from_rev']:.1f}-{one['to_rev']:.1f}"


def test_a_quasi_plateau_that_never_ends_is_not_a_second_cycle():
    """No second cycle: the first quasi-plateau lasts to the run's end; waiting while the run goes
    on, 'not' once it is finished."""
    running = sequence_run(first_rev=11.0, second_rev=None, end_rev=30.0, finished=False)
    assert not running.timeline["cycles"][0]["rise"]["plateau"]["ended"]
    assert claims.second_cycle_start(running).word == "not yet"
    assert claims.second_cycle_start(running).waits_for == "phi_o and phi_a to fall into a second common minimum"
    finished = sequence_run(first_rev=11.0, second_rev=None, end_rev=30.0, finished=True)
    assert claims.second_cycle_start(finished).word == "not"


def test_a_stage_that_has_not_come_reads_as_late_once_it_is_late_whatever_comes_next():
    """No second cycle (first minimum at 11, its plateau from ~15 to the run's end): the timing rows
    wait while the earliest revolution a stage can still be placed at (pending_rev before the end)
    is within the tolerance of the paper's, and read 'not (late by at least end - pending_rev -
    paper)' after; the phenomenon rows keep waiting, naming the plateau's length so far against the
    paper's ~15."""
    def timing_rows(end_rev):
        run = sequence_run(first_rev=11.0, second_rev=None, end_rev=end_rev, finished=False)
        return run, claims.second_cycle_start(run), claims.second_cycle_timing(run)

    run, start, second = timing_rows(36.0)  # 36 - 5 = 31: within 1.5 + 2 x 0.5 of the paper's 30
    assert start.word == second.word == "not yet"
    run, start, second = timing_rows(40.0)  # 35: late by at least 5.0 against 30; 35 - 38 < 0 for the minimum
    end = run.timeline["end_rev"]
    assert start.word == "not" and f"late by at least {end - 5.0 - 30.0:.1f} rev (allowed 2.5)" in start.why
    assert start.waits_for == "phi_o and phi_a to fall into a second common minimum"
    assert second.word == "not yet"
    run, start, second = timing_rows(50.0)  # 45 - 38 = 7 beyond 1.5 + 2 x the first minimum's uncertainty
    u = run.timeline["cycles"][0]["uncertainty"]
    assert 7.0 > 1.5 + 2 * u
    assert second.word == "not" and second.why.startswith(f"late by at least {run.timeline['end_rev'] - 43.0:.1f} rev")
    phenomenon = claims.second_cycle(run)
    assert phenomenon.word == "not yet" and phenomenon.waits_for == "a second common minimum"
    plateau = run.timeline["cycles"][0]["rise"]["plateau"]
    assert (f"the quasi-plateau from rev {plateau['from_rev']:.1f} to at least rev {plateau['to_rev']:.1f}"
            in phenomenon.shows and "the paper's lasts ~15" in phenomenon.shows)
    finished = sequence_run(first_rev=11.0, second_rev=None, end_rev=50.0, finished=True)
    assert claims.second_cycle_timing(finished).word == "not" and "late" not in claims.second_cycle_timing(finished).why


def test_a_stage_read_as_late_before_it_came_is_at_least_as_late_once_it_has():
    """The second minimum at rev 50 (its fall from 44): at rev 47 neither it nor the plateau's end is
    found, and both timing rows read late by at least so much; at rev 57 both are found, later than
    that: a 'late by at least' is never turned by what comes next."""
    before = sequence_run(first_rev=11.0, second_rev=50.0, end_rev=47.0, finished=False)
    assert len(before.timeline["cycles"]) == 1
    after = sequence_run(first_rev=11.0, second_rev=50.0, end_rev=57.0, finished=False)
    assert len(after.timeline["cycles"]) == 2
    for judge, paper in ((claims.second_cycle_timing, 38.0), (claims.second_cycle_start, 30.0)):
        early, late = judge(before), judge(after)
        assert early.word == late.word == "not", (early.text, late.text)
        at_least = float(early.why.split("late by at least ")[1].split(" rev")[0])
        found = float(late.why.split("late by ")[1].split(" rev")[0])
        assert found >= at_least > 0


def test_a_step_down_on_the_quasi_plateau_is_not_the_fall_into_the_second_cycle():
    """phi_o and phi_a step down by 0.03 over rev 20-22, on the quasi-plateau after the first minimum
    (rev 11, the rise to 15), and stay there (paper seed0 at rev 24-26): a fall whose 2-rev slopes
    are below -plateau_slope, which the rule of slopes alone read as the plateau's end. With no
    common minimum after it the plateau has not ended (the second cycle's start waits); with the
    second cycle's fall placed at rev 32 (minimum at 38) the plateau ends there, not at the step."""
    step = (20.0, 0.03)
    running = sequence_run(first_rev=11.0, second_rev=None, end_rev=30.0, finished=False, plateau_step=step)
    rev, op = running.order_parameters["rev"].to_numpy(), running.order_parameters
    assert all(timeline.slope(rev, op[c].to_numpy(), 20.0, 22.0) < -2 * T("plateau_slope") for c in ("phi_o", "phi_a"))
    p = running.timeline["cycles"][0]["rise"]["plateau"]
    assert not p["ended"] and p["to_rev"] == pytest.approx(30.0, abs=0.1)
    assert claims.second_cycle_start(running).word == "not yet"
    later = sequence_run(first_rev=11.0, second_rev=38.0, end_rev=45.0, plateau_step=step)
    one = later.timeline["cycles"][0]["rise"]["plateau"]
    assert one["ended"] and one["to_rev"] == pytest.approx(32.0, abs=one["uncertainty"])
    assert one["uncertainty"] < 1.0
    assert claims.second_cycle_start(later).word == "reproduced"


@pytest.mark.parametrize("rise", [0.05, -0.02])
def test_a_sloping_quasi_plateau_ends_where_the_fall_into_the_second_minimum_begins(rise):
    """The paper's plateau, 'where this rise becomes very slow' (phi_o and phi_a rising by 0.05 from
    rev 15 to 32), or one sinking slowly by 0.02 (-0.0012/rev, within plateau_slope): either ends at
    rev 32, where the fall into the minimum at 38 begins, not where the plateau crosses its median
    level or first dips."""
    run = sequence_run(first_rev=11.0, second_rev=38.0, end_rev=45.0, plateau_rise=rise, plateau_osc_amplitude=0.01)
    one = run.timeline["cycles"][0]["rise"]["plateau"]
    assert one["ended"] and one["to_rev"] == pytest.approx(32.0, abs=one["uncertainty"])
    assert one["uncertainty"] < 1.0


@pytest.mark.parametrize("share, carried_by, expected", [(0.8, "power_cyl_large", "reproduced"),
                                                          (0.3, "power_cyl_large", "partly"),
                                                          (0.8, "power_cyl_small", "partly")])
def test_the_dissipation_rises_again_where_it_is_placed(share, carried_by, expected):
    """The dissipation relaxes by 15 % to a flat minimum from 3 rev after the first common minimum
    (rev 11) and rises again from rev 30 over 2 rev by `share` of that drop, the extra power
    delivered to `carried_by`: the rise found at rev 30 (within its uncertainty and the half
    revolution of the running mean), the share brought back, the rise on time against the paper's
    ~30; nearly to the early level only with more than half the drop back, and the large particles
    at the cylinder carrying it."""
    run = sequence_run(first_rev=11.0, second_rev=38.0, diss_rise_rev=30.0, diss_rise_share=share,
                       rise_carried_by=carried_by)
    rise = run.timeline["relaxation"]["rise"]
    assert rise["reached"] and rise["rev"] == pytest.approx(30.0, abs=rise["uncertainty"] + 0.5)
    assert rise["uncertainty"] < 1.5  # the last time the noisy flat minimum crossed its level, to the rise
    assert rise["level"] == pytest.approx(4.5 * 0.85, rel=0.005)
    assert rise["recovered"] == pytest.approx(share, abs=0.05)
    v = claims.dissipation_rise(run)
    assert v.word == expected, v.text
    assert [h for _, h in v.parts] == [True, share > 0.5, carried_by == "power_cyl_large"]
    assert claims.dissipation_rise_timing(run).word == "reproduced"


def test_a_dissipation_that_stays_at_its_minimum_has_not_risen():
    """A flat minimum from rev 14 to the run's end at 36, no rise: waiting while the run goes on,
    'not' once it is finished; before its minimum is confirmed it waits for that."""
    running = sequence_run(first_rev=11.0, second_rev=None, end_rev=36.0, finished=False)
    assert running.timeline["relaxation"]["minimum"]["confirmed"]
    assert not running.timeline["relaxation"]["rise"]["reached"]
    for judge in (claims.dissipation_rise, claims.dissipation_rise_timing):
        assert judge(running).word == "not yet"
        assert judge(running).waits_for == "the dissipation to rise again from its minimum"
    finished = sequence_run(first_rev=11.0, second_rev=None, end_rev=36.0, finished=True)
    assert claims.dissipation_rise(finished).word == "not"
    assert claims.dissipation_rise_timing(finished).word == "not"
    falling = sequence_run(first_rev=11.0, second_rev=None, end_rev=13.0, finished=False)
    assert not falling.timeline["relaxation"]["minimum"]["confirmed"]
    assert claims.dissipation_rise(falling).waits_for == "the quasi-stationary minimum"


@pytest.mark.parametrize("second_swing, expected", [(0.5, "reproduced"), (-0.5, "partly")])
def test_the_transition_into_the_second_cycle_against_the_early_stage(second_swing, expected):
    """Small-large hands 0.5 W to large-large over rev 1-8 (the early stage, up to the relaxation's
    start at 8) and `second_swing` W again over rev 32-38 (from the end of the first quasi-plateau,
    the second cycle's fall, to its minimum at 38), their sum constant: both change considerably
    and their sum is about constant; in the early stage's directions only when the swing is the
    same way. While the second minimum has not come: the changes so far, waiting for it."""
    swings = ((1.0, 8.0, 0.5), (32.0, 38.0, second_swing))
    run = sequence_run(first_rev=11.0, second_rev=38.0, sl_ll_swings=swings)
    v = claims.second_transition(run)
    assert v.word == expected, v.text
    assert [h for _, h in v.parts] == [True, second_swing > 0, True]
    assert v.windows["first"][0] == run.timeline["cycles"][0]["rise"]["plateau"]["to_rev"]
    assert v.windows["last"][1] == run.timeline["cycles"][1]["rev"]
    assert abs(v.numbers["diss_sl_ll"][0]) < 0.01
    running = sequence_run(first_rev=11.0, second_rev=38.0, end_rev=36.0, finished=False, sl_ll_swings=swings)
    assert len(running.timeline["cycles"]) == 1
    w = claims.second_transition(running)
    assert w.word == "not yet" and w.waits_for == "the second common minimum"
    assert w.shows.startswith("so far, the quasi-plateau, rev ") and "sl -" in w.shows


def test_the_spin_up_ramp_is_not_the_dissipations_noise():
    """A ramp from 10 % to the plateau over the first 0.3 rev, then 0.3 % noise: the noise of a
    one-revolution mean counted from the end of the spin-up is the plateau's own (the standard
    error of 0.3 % white noise over a revolution of 40 rows); counted from the start it is several
    times larger."""
    _, ts = synthetic.sequence_tables(first_rev=None, second_rev=None, end_rev=12.0)
    rev, total = ts["rev"].to_numpy(), (ts["diss_ss"] + ts["diss_sl"] + ts["diss_ll"] + ts["diss_sw"]
                                        + ts["diss_lw"]).to_numpy()
    after = timeline.Series(rev, total, noise_from=1.0).u
    expected = 0.003 * 4.5 / np.sqrt(40)
    assert after == pytest.approx(expected, rel=0.5)
    assert timeline.Series(rev, total).u > 3 * after


# --- the rules of item 8 ------------------------------------------------------------------------------

def test_one_definition_of_a_minimum_and_its_uncertainty_is_the_trough_width():
    rev = np.arange(0, 30.01, 0.125)
    rng = np.random.default_rng(2)
    sharp = 0.9 - 0.2 * np.exp(-np.abs(rev - 10) / 0.5) + rng.normal(0, 0.002, len(rev))
    wide = 0.9 - 0.2 * np.clip((6 - np.abs(rev - 10)) / 4, 0, 1) + rng.normal(0, 0.002, len(rev))  # flat 8-12
    (ms,), (mw,) = ([m for m in timeline.minima(rev, x)[0] if m["standing_out"]] for x in (sharp, wide))
    assert ms["rev"] == pytest.approx(10, abs=0.3) and mw["rev"] == pytest.approx(10, abs=1.0)
    assert ms["uncertainty"] < 0.6 and mw["uncertainty"] == pytest.approx(2.0, abs=0.5)  # not the 0.125 step
    assert timeline.lowest(rev, wide)["value"] == pytest.approx(mw["value"])  # the same running mean
    # the scale table and the claims print the timeline's numbers
    run = sequence_run(first_rev=11.0, second_rev=None)
    c = run.timeline["cycles"][0]
    row = scale_table.scale_row(run)
    assert f"rev {c['rev']:.1f} +- {c['uncertainty']:.1f}" in row["first"]
    assert f"common minimum rev {c['rev']:.1f} +- {c['uncertainty']:.1f}" in claims.first_cycle(run).shows


def test_the_considerable_change_rule_is_max_of_threshold_and_two_sigmas():
    """'Considerable' is |change| > max(considerable_change, sigmas x u), as the table says."""
    assert T("considerable_change") == 0.2
    run = sequence_run(first_rev=11.0, second_rev=None)
    d = run.dissipation.copy()
    rev = d["rev"].to_numpy()
    end = timeline.early_stage_end(run.timeline)[0]
    frac = np.clip((rev - 0.3) / (end - 0.3), 0, 1)
    d["diss_sl"] = d["diss_sl"] * (1 - 0.3 * frac)  # -30 %, small noise: considerable
    d["diss_ss"] = d["diss_ss"] + 0.3 * d["diss_sl"].mean() * frac / 0.4 * 0.4  # keeps the total about flat
    d["diss_total"] = d[["diss_ss", "diss_sl", "diss_ll", "diss_walls"]].sum(axis=1)
    run.__dict__["dissipation"] = d
    v = claims.early_dissipation(run)
    assert v.word == "reproduced" and "sl" in v.parts[1][0], v.text
    noisy = d.copy()
    noisy["diss_sl"] = noisy["diss_sl"] * (1 + np.random.default_rng(0).normal(0, 1.5, len(d)))  # u of ~20 %
    run.__dict__["dissipation"] = noisy
    rel, u, _, _ = claims.change(noisy, "diss_sl", v.windows["first"], v.windows["last"])
    considerable = "sl" in claims.early_dissipation(run).parts[1][0]
    assert considerable == (abs(rel) > max(0.2, 2 * u))


def test_a_verdict_on_the_edge_prints_the_comparison():
    """Spread 0.0093 against 2 x 0.0046: 'not', and the printed comparison says 0.0093 > 0.0092."""
    runs_ = []
    for k, level in enumerate((0.900, 0.9186)):
        rev = np.arange(0, 45.01, 0.125)
        noise = np.random.default_rng(k).normal(0, 1, len(rev))
        op = pd.DataFrame({"rev": rev, "phi_a": level + 0.0046 * 2 * noise})
        run = synthetic.tables_run(op, synthetic.sequence_tables(first_rev=None, second_rev=None)[1], seed=k)
        run.__dict__["timeline"] = {"final": {"reached": True, "from_rev": 43.0, "to_rev": 45.0}}
        runs_.append(run)
    v = reproduction.same_final_state(runs_)
    spread, own = v.numbers["spread"][0], v.numbers["own"][0]
    assert v.word == ("reproduced" if spread <= 2 * own else "not")
    assert f"spread {spread:.4f}" in v.why and f"{2 * own:.4f}" in v.why and f"2 x {own:.4f}" in v.why


def test_a_claim_of_several_parts_checks_each_part():
    """The total did not drop, small-small rose 15 %, large-large 30 %: every part but small-large's
    is 'no', the verdict 'not' (the old judge said 'partly')."""
    run = sequence_run(first_rev=None, second_rev=None)
    d = run.dissipation.copy()
    frac = np.clip(d["rev"].to_numpy() / 45, 0, 1)
    d["diss_sl"] *= 1 - 0.3 * frac
    d["diss_ss"] *= 1 + 0.15 * frac  # 0.4 x 15 % + 0.1 x 30 % = 0.3 x 30 %: the total flat
    d["diss_ll"] *= 1 + 0.3 * frac
    d["diss_total"] = d[["diss_ss", "diss_sl", "diss_ll", "diss_walls"]].sum(axis=1)
    run.__dict__["dissipation"] = d
    v = claims.final_by_class(run)
    assert [h for _, h in v.parts] == [False, True, False, False]
    assert v.word == "not"
    assert verdicts.of_parts([("a", True), ("b", False), ("c", True)])[0] == "partly"
    assert verdicts.of_parts([("a", False), ("b", True), ("c", True)])[0] == "not"
    assert verdicts.of_parts([("a", True), ("b", False)])[0] == "partly"


@pytest.mark.parametrize("value, unc, threshold, larger, expected", [
    (2.5, 1.0, 0.0, True, "reproduced"), (1.0, 1.0, 0.0, True, "partly"), (-3.0, 1.0, 0.0, True, "not"),
    (2.75, 0.25, 2.5, False, "partly"), (1.0, 0.25, 2.5, False, "reproduced"), (0.045, 0.02, 0.20, True, "not")])
def test_beyond_follows_the_numbers(value, unc, threshold, larger, expected):
    assert verdicts.beyond(value, unc, threshold, larger)[0] == expected


def test_timing_says_late_early_or_on_time():
    assert verdicts.timing(16.2, 1.1, 11.0) == ("not", "late by 5.2 rev (allowed 3.7)")
    assert verdicts.timing(8.0, 0.5, 11.0)[0] == "not" and "early by 3.0" in verdicts.timing(8.0, 0.5, 11.0)[1]
    assert verdicts.timing(12.0, 0.2, 11.0)[0] == "reproduced"


def test_the_thresholds_table_decides_the_verdicts(monkeypatch):
    run = sequence_run(first_rev=16.0, second_rev=None, end_rev=25.0, finished=False)
    assert claims.first_cycle_timing(run).word == "not"
    monkeypatch.setitem(verdicts.THRESHOLDS, "on_time_rev", (6.0, "timing rows", "test"))
    assert claims.first_cycle_timing(run).word == "reproduced"
    lines = verdicts.threshold_lines()
    assert len(lines) == 2 + len(verdicts.THRESHOLDS)
    assert any(line.startswith("| `on_time_rev` | 6.0 |") for line in lines)


def test_a_verdict_has_one_of_the_four_words():
    with pytest.raises(ValueError, match="verdict word"):
        Verdict("c", "maybe")
    v = verdicts.over_seeds("c", [Verdict("c", w, runs=[f"s/seed{k}"]) for k, w in
                                  enumerate(("reproduced", "partly", "reproduced", "not"))])
    assert (v.word, v.why) == ("reproduced", "2 of 4 seeds")
    assert "seed1 partly" in v.shows


# --- the writer --------------------------------------------------------------------------------------

def test_every_row_is_a_verdict_with_no_runs(tmp_path):
    """With no runs at all, each row of ROWS still gives its Verdict, saying what it waits for."""
    judged = reproduction.all_verdicts({}, str(tmp_path))
    assert len(judged) == sum(len(studies) for _, studies in reproduction.ROWS) + 1
    assert all(isinstance(v, Verdict) and v.word == "not yet" and v.waits_for for _, v in judged)


def test_report_writes_markdown_and_claims_json_from_the_same_verdicts(tmp_path, monkeypatch):
    """A results folder with one synthetic scaled_d100 run: REPRODUCTION.md and claims.json are
    written, every claims.json entry has a word, the markdown row of each claim carries that word,
    and each of the run's tables is read at most once, its analysis included (the tables it builds
    are handed on); a second report, with the analysis up to date, reads each once too."""
    import json

    from analysis import report, runs

    results = tmp_path / "results"
    synthetic.write_run(str(results / "scaled_d100" / "seed0"), n_snapshots=41, n=600)
    reads = []
    real = pd.read_csv
    monkeypatch.setattr(pd, "read_csv", lambda path, *a, **k: reads.append(os.path.basename(str(path))) or
                        real(path, *a, **k))
    out = tmp_path / "REPRODUCTION.md"
    reproduction.write(str(results), str(out))
    text = out.read_text()
    entries = json.loads((results / "reproduction" / "claims.json").read_text())
    assert len(entries) == len(reproduction.all_verdicts({}, str(results)))
    for e in entries:
        assert e["word"] in verdicts.WORDS
        assert f"| {e['claim']} | {e['study']} |" in text
    claims_rows = text.split("## Claims")[1].split("###")[0].splitlines()
    rows = [line for line in claims_rows if line.startswith("| ") and not line.startswith("| claim |")]
    assert rows and all(line.replace("\\|", "").count("|") == 6 for line in rows), rows[:2]  # five cells each
    assert "## The runs' timelines" in text
    assert sorted(reads) == sorted(set(reads)), reads  # each file of the run read at most once
    reads.clear()
    first = ((results / "reproduction" / "claims.json").read_bytes(), text)
    reproduction.write(str(results), str(out))
    assert sorted(reads) == sorted(set(reads)) and "timeseries.csv" in reads, reads
    # the second report reads analysis.json where the first had the analysis in memory: the same report
    assert ((results / "reproduction" / "claims.json").read_bytes(), out.read_text()) == first
    assert runs.RunTables(str(results / "scaled_d100" / "seed0")).timeline["spin_up"] is not None
    # a report stopped while its files are written (a full disk at the second) leaves both as they were,
    # and a killed report's temporary file is cleaned by the next
    stale = results / "reproduction" / "claims.json.999999-00000000.part"
    stale.write_text("half")
    def full_disk_at_the_report(kind, path):
        if path == str(out):
            raise OSError(28, "No space left on device", path)
    monkeypatch.setattr(reproduction.layout, "fault_point", full_disk_at_the_report)
    with pytest.raises(OSError):
        reproduction.write(str(results), str(out))
    assert ((results / "reproduction" / "claims.json").read_bytes(), out.read_text()) == first
    assert not stale.exists() and not [n for n in os.listdir(results / "reproduction") if n.endswith(".part")]
    assert not [n for n in os.listdir(tmp_path) if n.endswith(".part")]


def test_the_report_brings_every_run_up_to_date_and_judges_only_its_studies(tmp_path):
    """A run of a study the report does not judge (the demo's reference, a sweep's) is analysed by
    the report too, so that no committed folder keeps figures of older code; it is in no claim."""
    results = tmp_path / "results"
    synthetic.write_run(str(results / "scaled_d100" / "seed0"), n_snapshots=9, n=300)
    synthetic.write_run(str(results / "my_own" / "seed0"), n_snapshots=9, n=300)
    out = tmp_path / "REPRODUCTION.md"
    reproduction.write(str(results), str(out))
    summary = json.loads((results / "my_own" / "seed0" / "analysis.json").read_text())
    assert summary["figures"] and all((results / "my_own" / "seed0" / "figures" / f).exists()
                                      for f in summary["figures"])
    assert "my_own" not in (results / "reproduction" / "claims.json").read_text()


def test_the_space_time_slices_know_where_the_large_particles_are():
    """Large particles at both ends (|y| > 0.35 L) and, in the middle, only in the top layer of the
    bed: the whole bed's middle slices hold them in the top layer's share, the surface layer's middle
    slices mostly; both tables make the figure."""
    from analysis import figures
    from analysis.order_parameters import large_fraction_along_axis

    L = 0.22
    g = np.stack(np.meshgrid(np.arange(-0.1, 0.1, 0.008), np.arange(-L / 2 + 0.002, L / 2, 0.004),
                             np.arange(-0.14, -0.06, 0.008), indexing="ij"), -1).reshape(-1, 3)
    top = g[:, 2] >= g[:, 2].max() - 1e-9
    large = (np.abs(g[:, 1]) > 0.35 * L) | top
    snap = {"pos": g, "species": large.astype(int), "radius": np.where(large, 0.004, 0.002)}
    bed = large_fraction_along_axis(snap, L)
    surface = large_fraction_along_axis(snap, L, layer="surface")
    assert len(bed) == 24 and bed[0] == 1.0 and bed[-1] == 1.0
    assert bed[12] == pytest.approx(top.sum() / len(g) * 1.0, abs=0.05)  # the top layer's share
    assert surface[12] > 0.4 and surface[12] > 3 * bed[12]
    rows = pd.DataFrame([{"rev": r, **{f"bed_large_{k}": f for k, f in enumerate(bed)},
                          **{f"surface_large_{k}": f for k, f in enumerate(surface)}} for r in (0.0, 1.0, 2.0)])
    rev, y, frac = figures.space_time(rows, "bed")
    assert list(rev) == [0.0, 1.0, 2.0] and frac.shape == (3, 24) and y[0] == pytest.approx(-0.5 + 1 / 48)
    figures.fig_space_time(rows, L)


def test_the_spin_up_ends_after_its_overshoot():
    """A ramp that overshoots the plateau by 15 % around rev 0.4 and settles by rev 0.6: the spin-up
    ends there, not where the ramp first reaches the plateau (rev ~0.3)."""
    op, ts = synthetic.sequence_tables(first_rev=None, second_rev=None, end_rev=10.0)
    r = ts["rev"].to_numpy()
    bump = 1 + 0.15 * np.exp(-((r - 0.45) / 0.08) ** 2)
    for c in ("diss_ss", "diss_sl", "diss_ll", "diss_sw", "diss_lw", "power_cyl_small", "power_cyl_large",
              "power_end_small", "power_end_large"):
        ts[c] = ts[c] * bump
    su = synthetic.tables_run(op, ts).timeline["spin_up"]
    assert 0.55 <= su["rev"] <= 0.75


def test_the_oscillations_are_judged_in_the_rise_after_each_minimum():
    run = sequence_run(first_rev=11.0, second_rev=38.0, end_rev=45.0, rise_rev=5.0)
    v = claims.oscillations_in_rise(run)
    assert v.word == "reproduced"
    assert "; rise 2 (rev 3" in v.shows and v.shows.endswith(")") and "reproduced" in v.shows.split("; rise 2")[1]


# --- the periodic controls against their walled drum: known answers -------------------------------
def control_run(end_rev, phi_a=0.98, oscillate=None, seed=3):
    """A control without end walls: phi_r's first minimum at 2.5 (the core forms), phi_o and phi_a
    flat at their mixed value (phi_a: `phi_a`) with noise; oscillate (lo, hi, amplitude): phi_a and
    phi_r in anti-phase with period 1.3 rev over [lo, hi]."""
    op, ts = synthetic.sequence_tables(first_rev=None, second_rev=None, end_rev=end_rev, seed=seed)
    rng = np.random.default_rng(seed + 1)
    op["phi_o"] = 0.97 + rng.normal(0, 0.002, len(op))
    op["phi_a"] = phi_a + rng.normal(0, 0.002, len(op))
    op["phi_a_random"] = op["phi_r_random"] = 0.98
    if oscillate:
        lo, hi, amplitude = oscillate
        inside = (op["rev"] > lo) & (op["rev"] <= hi)
        w = 2 * np.pi * (op["rev"] - lo) / 1.3
        op["phi_a"] += np.where(inside, amplitude * np.sin(w), 0.0)
        op["phi_r"] -= np.where(inside, 0.5 * amplitude * np.sin(w), 0.0)
    return synthetic.tables_run(op, ts, finished=False, study="control")


def test_a_control_without_axial_segregation_is_judged_where_the_walled_drum_has_segregated():
    """The walled drum's phi_a (synthetic sequence, first minimum at 11) is still near 1 over rev
    0.5-2.5 and well below 0.95 from rev ~4: a control at rev 2.5 waits; at rev 8 with phi_a 0.98 it
    reproduces 'no axial segregation'; one that segregates (phi_a 0.85) does not."""
    walled = sequence_run(first_rev=11.0, second_rev=None, end_rev=30.0, finished=False)
    early = claims.periodic_no_axial(control_run(2.5), walled)
    assert early.word == "not yet" and "phi_a has fallen below 0.95" in early.waits_for
    v = claims.periodic_no_axial(control_run(8.0), walled)
    assert v.word == "reproduced" and v.numbers["walled_phi_a"][0] < 0.9, v.text
    assert "over the same revolutions" in v.shows and v.windows["last"][1] == pytest.approx(8.0)
    assert claims.periodic_no_axial(control_run(8.0, phi_a=0.85), walled).word == "not"


def test_a_control_keeps_its_radial_core():
    """phi_r falls by 0.12 to rev 2.5 (synthetic): the core is there, at rev 8 and already at rev
    3; a control that keeps it (phi_r staying low, no minimum it rises from) too; one whose phi_r
    never leaves its mixed value waits up to radial_search_rev, then reads not."""
    v = claims.periodic_radial(control_run(8.0))
    assert v.word == "reproduced" and v.numbers["radial_rev"][0] == pytest.approx(2.5, abs=0.3)
    assert claims.periodic_radial(control_run(3.0)).word == "reproduced"
    kept = control_run(8.0)
    op = kept.order_parameters
    op["phi_r"] = np.where(op["rev"] > 2.5, 0.83, op["phi_r"])
    kept = synthetic.tables_run(op, kept.timeseries, finished=False, study="control")
    assert not kept.timeline["radial"]["confirmed"] and claims.periodic_radial(kept).word == "reproduced"
    assert "(lowest up to rev 5.0, no rise from it)" in claims.periodic_radial(kept).shows
    assert "no rise" not in claims.periodic_radial(control_run(8.0)).shows  # a minimum it rises from
    flat = control_run(8.0)
    op = flat.order_parameters
    op["phi_r"] = 0.98 + np.random.default_rng(5).normal(0, 0.002, len(op))
    assert claims.periodic_radial(synthetic.tables_run(op, flat.timeseries, finished=False)).word == "not"
    ts = flat.timeseries
    early = synthetic.tables_run(op[op["rev"] <= 3.0], ts[ts["rev"] <= 3.0], finished=False)
    assert claims.periodic_radial(early).word == "not yet"


@pytest.mark.parametrize("amplitude, expected", [(0.0, "reproduced"), (0.02, "not")])
def test_a_control_has_no_fast_oscillations_where_the_walled_drum_has_them(amplitude, expected):
    """The walled drum oscillates in its rise (rev 10-15, period 1.5, amplitude 0.02; the synthetic
    sequence) and its quasi-plateau; a quiet control reproduces 'no fast oscillations' over the
    windows it has covered, one oscillating as strongly (period 1.3) does not; a control short of
    the rise's first oscillation_min_rev waits, naming the revolutions."""
    walled = sequence_run(first_rev=11.0, second_rev=None, end_rev=30.0, finished=False, plateau_osc_amplitude=0.015)
    lo = claims.structure.rise_window(walled.timeline["cycles"][0])[0]
    short = claims.periodic_no_oscillations(control_run(lo + 2.0), walled)
    assert short.word == "not yet" and f"rev {lo:.1f}-{lo + 3:.1f}" in short.waits_for
    v = claims.periodic_no_oscillations(control_run(22.0, oscillate=(lo, 22.0, amplitude)), walled)
    assert v.word == expected, v.text
    assert "compared: rev" in v.shows and v.waits_for.startswith("the control to rev")
    assert claims.periodic_no_oscillations(control_run(22.0), None).word == "not yet"


def test_a_report_of_a_folder_without_runs_is_refused_and_writes_nothing(tmp_path):
    """`report --results` naming a folder that does not exist, or one with no runs, exits 2 naming
    it, and the report it would have replaced is untouched (the committed REPRODUCTION.md is never
    overwritten by a report of no runs)."""
    out = tmp_path / "REPRODUCTION.md"
    out.write_text("the committed report\n")
    (tmp_path / "empty").mkdir()
    for folder in (tmp_path / "no-such-folder", tmp_path / "empty"):
        assert reproduction.runs.cli("reproduction", lambda: reproduction.main(
            ["--results", str(folder), "--out", str(out)])) == 2
        assert out.read_text() == "the committed report\n"
        assert not (folder / "reproduction").exists()


def test_the_json_reports_keep_six_significant_digits_and_the_verdict_its_word():
    """claims.json and analysis.json keep JSON_DIGITS significant digits (the float noise of another
    CPU, here 1e-15 relative, is gone); a number on a threshold's edge is judged before the rounding,
    so its word stays though its rounded number equals the threshold."""
    x = 0.024838959706659714
    assert verdicts.clean({"a": [x, x * (1 + 1e-15)], "b": np.float64(802.8150019271102)}) == \
        {"a": [0.024839, 0.024839], "b": 802.815}
    assert verdicts.clean([float("nan"), 3, True, "s"]) == [None, 3, True, "s"]
    word, why = verdicts.beyond(0.95 + 1e-9, 0.0, 0.95)
    v = Verdict("edge", word, why=why, numbers={"phi_a": (0.95 + 1e-9, 0.0)})
    d = v.as_dict()
    assert d["word"] == "reproduced" and d["numbers"]["phi_a"] == [0.95, 0.0]


def test_a_windows_oscillation_fit_is_made_once_per_run_and_handed_on(monkeypatch):
    """The rise's fit (200 red-noise surrogates) was made four times a report for paper seed0 (the
    rise's judge, the period's, the plateau's and the scale table): now once per run and window,
    the same numbers for every judge that asks."""
    run = sequence_run(first_rev=11.0, second_rev=None, end_rev=30.0, finished=False, plateau_osc_amplitude=0.015)
    calls = []
    real = oscillations.in_window
    monkeypatch.setattr(oscillations, "in_window", lambda *a, **k: calls.append(a[1:3]) or real(*a, **k))
    first = [claims.oscillations_in_rise(run).as_dict(), claims.oscillation_period(run).as_dict(),
             claims.oscillations_on_plateau(run).as_dict()]
    n = len(calls)
    assert n == len(set(calls))  # each window fitted once
    again = [claims.oscillations_in_rise(run).as_dict(), claims.oscillation_period(run).as_dict(),
             claims.oscillations_on_plateau(run).as_dict()]
    scale_table.scale_row(run)
    assert len(calls) == n and again == first


def test_every_row_points_to_a_figure_of_the_registry():
    """claims.FIGURE_OF names a kind of figure for every judge of the report's rows, and each kind
    is a figure the analysis or the report draws (figures.RUN_FIGURES; REPORT_FIGURES where the
    report draws it over seeds); a row's figure is found by it, not by the judge's name."""
    from analysis import figures

    judges = {judge for judge, _ in reproduction.ROWS}
    assert judges <= set(claims.FIGURE_OF), judges - set(claims.FIGURE_OF)
    assert set(claims.FIGURE_OF.values()) <= set(figures.RUN_FIGURES)
    run = synthetic.tables_run(*synthetic.sequence_tables(end_rev=12.0), finished=False)
    for judge in judges:
        path = reproduction.figure_of(judge, "nostudy", run, "results")
        kind = claims.FIGURE_OF[judge]
        shared = figures.report_figure(kind, "nostudy") if kind in figures.REPORT_FIGURES else None
        assert os.path.basename(path) in (figures.RUN_FIGURES[kind], shared)


def test_the_power_verdict_of_a_periodic_drum_has_no_end_wall_part():
    """A periodic drum delivers nothing at end walls (it has none): its power verdict is judged on
    the cylinder and the total alone, with no relative change of a zero (the report once stopped on
    ZeroDivisionError there); the walled drum's verdict keeps its end-wall part."""
    op, ts = synthetic.sequence_tables(end_rev=20.0)
    walled = synthetic.tables_run(op, ts)
    ts = ts.copy()
    ts["power_end_small"], ts["power_end_large"] = 0.0, 0.0
    periodic = synthetic.tables_run(op, ts)
    periodic.meta["params"]["boundary"] = "periodic"
    v = claims.power(periodic)
    assert v.word in verdicts.WORDS and not any("end walls" in text for text, _ in v.parts), v.parts
    assert "no end walls (periodic)" in v.shows
    assert any("end walls" in text for text, _ in claims.power(walled).parts)


@pytest.mark.parametrize("end_rev, tail", [(8.0, "(lowest up to rev 5.0, no rise from it)"),
                                           (4.0, "(lowest up to rev 4.0, no rise from it yet)")])
def test_a_phi_r_that_only_falls_has_its_lowest_point_not_a_first_minimum(end_rev, tail):
    """phi_r falling through the whole search (radial_search_rev: a periodic bed that keeps its
    core): the timeline keeps its lowest point, unconfirmed, and both tables and the figures' marks
    say it is the lowest point with no rise from it, not a first minimum; a minimum phi_r rises
    from prints as before."""
    rev = np.arange(0, end_rev + 1e-9, 0.025)
    phi_r = 0.98 - 0.06 * rev + np.random.default_rng(3).normal(0, 0.002, len(rev))
    op = pd.DataFrame({"rev": rev, "phi_o": 0.98 - 0.04 * rev, "phi_r": phi_r, "phi_a": np.full(len(rev), 0.98)})
    tl = timeline.run_timeline(op, pd.DataFrame())
    assert tl["radial"]["confirmed"] is False
    assert tl["radial"]["rev"] == pytest.approx(min(end_rev, T("radial_search_rev")), abs=0.6)
    assert scale_table.radial_at(tl).endswith(tail)
    assert [m[0] for m in figures.timeline_marks(tl)] == ["radial_lowest"]
    risen = dict(tl, radial=dict(tl["radial"], confirmed=True))
    assert scale_table.radial_at(risen) == scale_table.at(risen["radial"])
    assert [m[0] for m in figures.timeline_marks(risen)] == ["radial"]
