"""The reproduction report's pieces on synthetic data: the seed band and the verdicts."""
import numpy as np
import pandas as pd
import pytest

from analysis import reproduction


def test_seed_band_mean_lies_inside_the_band_and_the_runs():
    rev = np.arange(0, 10.01, 0.125)
    runs = [pd.DataFrame({"rev": rev, "phi_a": 0.9 - 0.01 * k - 0.005 * rev}) for k in range(4)]
    runs.append(pd.DataFrame({"rev": rev[rev <= 6], "phi_a": (0.85 - 0.005 * rev)[rev <= 6]}))  # a shorter run
    band = reproduction.seed_band(runs, "phi_a")
    assert band["rev"].max() == pytest.approx(6.0)  # only where every run has data
    assert (band["runs"] == 5).all()
    lo, hi = band["mean"] - band["std"], band["mean"] + band["std"]
    assert ((lo <= band["mean"]) & (band["mean"] <= hi)).all()
    at3 = np.array([0.9 - 0.01 * k - 0.015 for k in range(4)] + [0.85 - 0.015])
    row = band[np.isclose(band["rev"], 3.0)].iloc[0]
    assert row["mean"] == pytest.approx(at3.mean()) and row["std"] == pytest.approx(at3.std(ddof=1))


@pytest.mark.parametrize("value, unc, threshold, larger, expected", [
    (2.5, 1.0, 0.0, True, "reproduced"),     # 2.5 > 2 * 1.0 above the threshold
    (1.0, 1.0, 0.0, True, "partly"),         # within two uncertainties
    (-3.0, 1.0, 0.0, True, "not"),           # more than two below
    (2.75, 0.25, 2.5, False, "partly"),      # a minimum at 2.75 +- 0.25 for 'by 2.5'
    (1.0, 0.25, 2.5, False, "reproduced"),
    (0.045, 0.02, 0.20, True, "not"),        # a 4.5 % drop for a claimed ~25 %
    (None, None, 0.0, True, "not yet (x)"),
    (float("nan"), 1.0, 0.0, True, "not yet (x)"),
])
def test_verdict_follows_the_numbers(value, unc, threshold, larger, expected):
    assert reproduction.verdict(value, unc, threshold, larger, needed="x") == expected


def test_large_fraction_by_eighth():
    L = 0.08
    y = np.linspace(-L / 2 + 1e-4, L / 2 - 1e-4, 800)
    species = (np.abs(y) > 0.3 * L).astype(int)  # large only in the outer parts
    frac = reproduction.large_fraction_by_eighth({"pos": np.stack([0 * y, y, 0 * y], 1), "species": species}, L)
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


def test_power_claim_follows_the_numbers():
    # the large particles at the cylinder lose 40 % of their power, the rest constant
    res = reproduction.power_claim(_power_ts(0.4))
    assert res["verdict"] == "reproduced"
    cylinder = 0.040 + 0.040 * (1 - 0.4 * 0.5)  # mean over the run: the large part at its mid value
    assert res["share"] == pytest.approx(cylinder / (cylinder + 0.018), rel=0.01)
    assert res["relative"]["power_end_walls"] == pytest.approx(0.0, abs=0.01)
    assert res["relative"]["power_cyl_large"] == pytest.approx(-0.4 * 0.8, abs=0.03)  # window centres 1 and 9 rev
    flat = reproduction.power_claim(_power_ts(0.0))
    assert flat["verdict"].startswith("partly") and "no drop" in flat["verdict"]
    short = reproduction.power_claim(_power_ts(0.4, rev_max=3.0))
    assert short["verdict"].startswith("not yet")


def _seed_dir(tmp_path, k, level, rev_max):
    d = tmp_path / f"seed{k}"
    d.mkdir()
    rev = np.arange(0, rev_max + 1e-9, 0.125)
    noise = np.random.default_rng(k).normal(0, 0.005, len(rev))
    pd.DataFrame({"rev": rev, "phi_a": level + noise}).to_csv(d / "order_parameters.csv", index=False)
    return str(d)


def test_seeds_claim_follows_the_numbers(tmp_path):
    (tmp_path / "a").mkdir()
    same = [_seed_dir(tmp_path / "a", k, 0.60, 40 + k) for k in range(3)]
    res = reproduction.seeds_claim(same)
    # the furthest two seeds have in common sets the window; the shorter seed is left out
    assert res["verdict"] == "reproduced" and "2 seeds at rev 39.0-41.0" in res["shows"]
    assert "1 more seed(s) not that far yet" in res["shows"]
    (tmp_path / "b").mkdir()
    apart = [_seed_dir(tmp_path / "b", k, 0.4 + 0.2 * k, 40) for k in range(3)]
    assert reproduction.seeds_claim(apart)["verdict"] == "not"
    (tmp_path / "c").mkdir()
    early = [_seed_dir(tmp_path / "c", k, 0.6, 8) for k in range(2)]
    assert reproduction.seeds_claim(early)["verdict"].startswith("not yet")
    assert reproduction.seeds_claim(early[:1])["verdict"] == "not yet (two or more seeds)"


def test_energy_seed_means_band_contains_the_mean():
    tss = [_power_ts(0.2, seed=k) for k in range(3)]
    fig = reproduction.fig_energy_seed_means(tss, {"power_cyl_large": "large"}, "t", "W")
    ax = fig.axes[0]
    mean_line = [ln for ln in ax.lines if ln.get_linewidth() == 2][0]
    band = ax.collections[0].get_paths()[0].vertices
    y = np.asarray(mean_line.get_ydata())
    assert len([ln for ln in ax.lines if ln.get_linewidth() == 0.5]) == 3
    assert band[:, 1].min() <= y.min() and y.max() <= band[:, 1].max()


def _dissipation_ts(drop_sl, drop_ss=0.0, rise_ll=0.0, rev_max=10.0, seed=0):
    """Dissipation classes changing linearly over the run (first window centred at rev 1, last at 9)."""
    rev = np.arange(1, int(rev_max * 40) + 1) / 40
    rng = np.random.default_rng(seed)
    frac = rev / rev_max

    def noisy(v):
        return v + rng.normal(0, 1e-4, len(rev))
    return pd.DataFrame({"rev": rev, "diss_ss": noisy(0.040 * (1 - drop_ss * frac)),
                         "diss_sl": noisy(0.030 * (1 - drop_sl * frac)), "diss_ll": noisy(0.010 * (1 + rise_ll * frac)),
                         "diss_sw": noisy(0.010), "diss_lw": noisy(0.010)})


def test_dissipation_claims_follow_the_numbers():
    # small-large falls 60 % over the run, small-small 20 %; the windows' mean revolutions are
    # 1.0125 and 9.0125 (fractions f1 = 0.10125, f2 = 0.90125 of the run): total 97.37 -> 76.57 mW,
    # -21.4 %, beyond the claimed 20 % only within noise; sl (1 - 0.6 f2) / (1 - 0.6 f1) - 1 = -51.1 %
    total, classes = reproduction.dissipation_claims(_dissipation_ts(0.6, 0.2))
    assert "97.4 -> 76.6 mW: -21.4" in total["shows"] and total["verdict"] == "partly"
    assert classes["verdict"] == "reproduced" and "sl -51.1" in classes["shows"]
    total, _ = reproduction.dissipation_claims(_dissipation_ts(1.0, 0.5))  # -24 % - 16 % -> total -40 %
    assert total["verdict"] == "reproduced"
    total, classes = reproduction.dissipation_claims(_dissipation_ts(0.2, rise_ll=1.0))  # sl down, ll up 80 %
    assert total["verdict"] == "not" and classes["verdict"] == "partly"
    total, classes = reproduction.dissipation_claims(_dissipation_ts(-0.2))  # sl rises
    assert classes["verdict"] == "not"
    total, _ = reproduction.dissipation_claims(_dissipation_ts(0.6, rev_max=3.0))
    assert total["verdict"].startswith("not yet")


def _stages_op(minima, rev_max, depth=0.1, width=1.5, noise=0.003, seed=0):
    rev = np.arange(0, rev_max + 1e-9, 0.125)
    phi = 0.9 - sum(depth * np.exp(-((rev - m) / width) ** 2) for m in minima)
    rng = np.random.default_rng(seed)
    return pd.DataFrame({"rev": rev, "phi_o": phi + rng.normal(0, noise, len(rev)),
                         "phi_a": phi - 0.05 + rng.normal(0, noise, len(rev))})


def test_stages_claim_follows_the_numbers():
    one = reproduction.stages_claim(_stages_op([11.0], 25))
    assert one["verdict"].startswith("partly") and "lowest at rev 11." in one["shows"]
    two = reproduction.stages_claim(_stages_op([11.0, 38.0], 45))
    assert two["verdict"] == "reproduced" and "common deep minima at rev 11." in two["shows"]
    flat = reproduction.stages_claim(_stages_op([], 25))
    assert flat["verdict"].startswith("not yet")
    assert reproduction.stages_claim(_stages_op([], 45))["verdict"] == "not"
    apart = _stages_op([11.0], 25)
    apart["phi_a"] = _stages_op([18.0], 25)["phi_a"]  # minima 7 rev apart: not together
    assert reproduction.stages_claim(apart)["verdict"].startswith("not yet")


@pytest.mark.parametrize("period, phase, amp_o, significant, expected", [
    (1.6, -178.0, 0.001, True, "reproduced"),
    (2.9, -178.0, 0.001, True, "partly (all but the period: 2.9 rev)"),
    (1.6, -20.0, 0.001, True, "partly"),       # in phase
    (1.6, -178.0, 0.008, True, "partly"),      # as strong in phi_o
    (1.6, -178.0, 0.001, False, "not"),        # no significant period
])
def test_oscillation_claim_follows_the_numbers(period, phase, amp_o, significant, expected):
    osc = {"period_a": {"period_rev": period, "p_value": 0.01 if significant else 0.3, "significant": significant},
           "phase_a_r_deg": phase, "correlation_a_r": -0.5, "amplitude_at_period": {"a": 0.01, "r": 0.008, "o": amp_o}}
    assert reproduction.oscillation_claim(osc)["verdict"] == expected


def _linear_table(drop, rev_max, noise=0.0, seed=0):
    """A column falling linearly by `drop` (relative) over rev 0..rev_max, rows every 1/40 rev."""
    rev = np.arange(1, int(rev_max * 40) + 1) / 40
    rng = np.random.default_rng(seed)
    return pd.DataFrame({"rev": rev, "x": 1.0 - drop * rev / rev_max + rng.normal(0, noise, len(rev))})


def test_seed_changes_known_answers():
    # one run: the windows' mean revolutions are 1.0125 and rev_max - 0.9875
    one = reproduction.seed_changes([_linear_table(0.5, 10.0)], ("x",))
    f1, f2 = 1.0125 / 10, (10 - 0.9875) / 10
    assert one["rel"]["x"] == pytest.approx((1 - 0.5 * f2) / (1 - 0.5 * f1) - 1, rel=1e-9)
    assert one["used"] == [0] and one["end"] == 10.0
    # three seeds of 10, 12 and 20 rev: R = 10 (the third furthest), each cut there: the same
    # change as the 10-rev run (each table falls over its own length: x(R) differs per seed)
    tabs = [_linear_table(0.5, 10.0), _linear_table(0.6, 12.0), _linear_table(1.0, 20.0)]
    three = reproduction.seed_changes(tabs, ("x",))
    assert three["end"] == 10.0 and three["used"] == [0, 1, 2]
    assert three["rel"]["x"] == pytest.approx(one["rel"]["x"], rel=1e-9)  # 0.05 per rev in all three
    # seeds that differ: the mean of their changes, the uncertainty their standard error
    tabs = [_linear_table(d, 10.0) for d in (0.2, 0.4, 0.6)]
    diff = reproduction.seed_changes(tabs, ("x",))
    each = np.array(diff["rel_each"]["x"])
    assert diff["rel"]["x"] == pytest.approx(each.mean()) and each[0] > each[1] > each[2]
    assert diff["unc"]["x"] == pytest.approx(each.std(ddof=1) / np.sqrt(3))
    # four seeds, one short: R is the third furthest (12), the short one is left out
    tabs = [_linear_table(0.5, 12.0), _linear_table(0.5, 5.0), _linear_table(0.5, 14.0), _linear_table(0.5, 13.0)]
    left = reproduction.seed_changes(tabs, ("x",))
    assert left["end"] == 12.0 and left["used"] == [0, 2, 3]
    # too short: None
    assert reproduction.seed_changes([_linear_table(0.5, 3.0)], ("x",)) is None
    # identical seeds with noise: the uncertainty falls back on the runs' own (not on a spread of 0)
    same = [_linear_table(0.3, 10.0, noise=0.01, seed=0)] * 3
    res = reproduction.seed_changes(same, ("x",))
    own = reproduction.seed_changes(same[:1], ("x",))["unc"]["x"]
    assert res["unc"]["x"] == pytest.approx(own / np.sqrt(3))


def test_dissipation_claims_over_seeds_follow_the_seed_mean():
    """Seeds whose small-large class falls 10, 60 and 110 %·(fraction of the run): the verdict and
    the numbers are those of the mean over the seeds, each seed's total listed."""
    tss = [_dissipation_ts(d, seed=k) for k, d in enumerate((0.1, 0.6, 1.1))]
    total, classes = reproduction.dissipation_claims(tss)
    single = [reproduction.dissipation_claims(ts)[0]["window"]["rel"]["diss_total"] for ts in tss]
    assert total["window"]["rel"]["diss_total"] == pytest.approx(np.mean(single), rel=1e-9)
    assert "mean of 3 seeds" in total["shows"] and "seeds: " in total["shows"]
    assert classes["verdict"] == "reproduced"
    assert reproduction.power_claim([_power_ts(0.4, seed=k) for k in range(3)])["verdict"] == "reproduced"


def test_seeds_verdict_is_what_half_of_the_seeds_reach():
    assert reproduction.seeds_verdict(["reproduced", "reproduced", "not"]) == "reproduced (2 of 3 seeds)"
    assert reproduction.seeds_verdict(["reproduced", "partly (x)", "not"]).startswith("partly (2 of 3")
    assert reproduction.seeds_verdict(["not yet (short)", "partly", "not"]) == \
        "not yet (short); 1 of 3 seeds partly or better"
    assert reproduction.seeds_verdict(["partly (y)"]) == "partly (y)"


def test_stages_over_seeds_judges_each_seed(tmp_path):
    dirs = []
    for k, minima in enumerate(([11.0], [12.0], [])):  # two seeds with a first minimum, one flat
        d = tmp_path / f"seed{k}"
        d.mkdir()
        _stages_op(minima, 25, seed=k).to_csv(d / "order_parameters.csv", index=False)
        dirs.append(str(d))
    res = reproduction.stages_over_seeds("drum", dirs)
    assert res["verdict"].startswith("partly (2 of 3 seeds")
    assert res["shows"].startswith("drum seed0: phi_o lowest at rev 11.")
    assert "seed1: lowest phi_o / phi_a at rev 12." in res["shows"] and "seed2: " in res["shows"]
    flat_first = reproduction.stages_over_seeds("drum", dirs[::-1])  # the first seed flat: its verdict leads
    assert flat_first["verdict"].startswith("partly (2 of 3")
    assert reproduction.stages_over_seeds("drum", [])["verdict"].startswith("not yet")


def test_only_deep_minima_count_as_the_papers_cycles():
    """Two deep minima (0.1) among shallow dips (0.02): the deep two are the common minima. The
    shallow dips alone, of depths as in the scaled drum's runs (0.010-0.025 on a 0.04 range),
    give no two deep common minima."""
    rev = np.arange(0, 45 + 1e-9, 0.125)

    def series(deep, shallow, depths):
        phi = 0.9 - sum(0.1 * np.exp(-((rev - m) / 1.5) ** 2) for m in deep)
        phi -= sum(d * np.exp(-((rev - m) / 1.0) ** 2) for m, d in zip(shallow, depths))
        phi += np.random.default_rng(1).normal(0, 0.002, len(rev))
        return pd.DataFrame({"rev": rev, "phi_o": phi, "phi_a": phi - 0.05})
    shallow, depths = [6.0, 16.0, 22.0, 29.0, 33.0], [0.012, 0.02, 0.025, 0.015, 0.01]
    both = reproduction.stages_claim(series([11.0, 38.0], shallow, depths))
    assert both["verdict"] == "reproduced" and both["shows"].endswith("common deep minima at rev 11.1, 38.0")
    fluctuating = series([], shallow, depths)
    fluctuating["phi_o"] -= 0.0004 * rev  # a slow drift, as in the runs
    assert reproduction.stages_claim(fluctuating)["verdict"] != "reproduced"


def test_oscillations_over_seeds_judges_each_seed():
    def osc(period, p, phase, amp_o):
        return {"fast_oscillations": {"period_a": {"period_rev": period, "p_value": p, "significant": p < 0.05},
                                      "phase_a_r_deg": phase, "correlation_a_r": -0.3,
                                      "amplitude_at_period": {"a": 0.005, "r": 0.003, "o": amp_o}}}
    runs_ = [("r/seed0", osc(1.6, 0.01, -175, 0.0005), None), ("r/seed1", osc(1.4, 0.02, 170, 0.001), None),
             ("r/seed2", osc(2.0, 0.40, -20, 0.004), None)]
    res = reproduction.oscillations_over_seeds("drum", runs_)
    assert res["verdict"] == "reproduced (2 of 3 seeds)"
    assert res["shows"].startswith("drum seed0: phi_a period 1.60 rev")
    assert "seed1: 1.40 rev (p = 0.020), phase 170 deg, reproduced" in res["shows"]
    assert "seed2: 2.00 rev (p = 0.400), phase -20 deg, not" in res["shows"]
    assert reproduction.oscillations_over_seeds("drum", [])["verdict"].startswith("not yet")


def test_paper_scale_rows_wait_for_the_revolutions_each_claim_needs():
    summary = {"revolutions_done": 3.0, "repose": {"end_minus_middle_deg": 4.6, "uncertainty_deg": 0.7,
                                                  "from_rev": 1.0, "to_rev": 3.0}}
    rows = {r["claim"]: r for r in reproduction.paper_scale_rows(("run", summary, {}))}
    assert len(rows) == len(reproduction.PAPER_SCALE_CLAIMS)
    angle = next(r for c, r in rows.items() if "angle of repose" in c)
    assert angle["shows"] == "end - middle +4.6 +- 0.7 deg (rev 1.0-3.0): reproduced"  # in the paper's 4-6
    first_min = next(r for c, r in rows.items() if "rev 11" in c)
    assert first_min["shows"] == "not yet (rev 3.00 of 15)"
    assert all(r["shows"] == "no run" for r in reproduction.paper_scale_rows(None))
    for value, expected in ((3.3, "reproduced"), (3.1, "not"), (6.7, "reproduced"), (6.9, "not")):  # 4 - 0.8, 6 + 0.8
        summary["repose"].update(end_minus_middle_deg=value, uncertainty_deg=0.4)
        angle = next(r for r in reproduction.paper_scale_rows(("run", summary, {})) if "angle of repose" in r["claim"])
        assert angle["shows"].endswith(f": {expected}"), (value, angle["shows"])


@pytest.mark.parametrize("rev_min, expected", [(1.75, "reproduced"), (2.5, "partly"), (3.25, "not")])
def test_paper_scale_radial_row_judges_the_minimum_of_phi_r(tmp_path, rev_min, expected):
    """Known answers: phi_r's first-5-rev minimum (quarter-revolution means) where a synthetic run
    puts it, judged against the paper's ~2.5 rev with the quarter-revolution resolution."""
    run_dir = tmp_path / "seed0"
    rev = np.arange(49) / 8
    pd.DataFrame({"rev": rev, "phi_r_smooth": 0.9 + 0.01 * (rev - rev_min) ** 2}).to_csv(
        run_dir.mkdir() or run_dir / "order_parameters.csv", index=False)
    rows = reproduction.paper_scale_rows((str(run_dir), {"revolutions_done": 6.0}, {}))
    radial = next(r for r in rows if r["claim"].startswith("radial segregation first"))
    assert radial["shows"] == f"phi_r's first-5-rev minimum at rev {rev_min:.2f} (+- 0.25): {expected}"


def test_scale_row_reads_a_drum_with_the_same_windows_and_definitions(tmp_path):
    """Known answers on a synthetic 10-revolution run: the deepest phi_o and phi_a where the
    series put them, phi_r's early minimum, the total dissipation and the power to the large
    particles at the cylinder falling linearly by 25 % over the run (first 2 -> last 2 rev:
    mean of 1 - r/40 over each window), the angle and period read from the summary."""
    import synthetic

    run_dir = tmp_path / "seed0"
    synthetic.write_run(str(run_dir), n_snapshots=81, snapshots_per_rev=8)
    rev = np.arange(81) / 8
    pd.DataFrame({"rev": rev, "phi_o_smooth": 0.9 + 0.01 * (rev - 6) ** 2, "phi_a_smooth": 0.8 + 0.01 * (rev - 7.5) ** 2,
                  "phi_r_smooth": 0.95 + 0.01 * (rev - 2.5) ** 2}).to_csv(run_dir / "order_parameters.csv", index=False)
    summary = {"repose": {"end_minus_middle_deg": 4.24, "uncertainty_deg": 0.31},
               "fast_oscillations": {"period_a": {"period_rev": 1.52, "p_value": 0.012}}}
    row = reproduction.scale_row((str(run_dir), summary, {}))
    assert row["D/d"] == pytest.approx(75) and row["rev"] == pytest.approx(10)
    assert row["phi_o"] == "0.900 at rev 6.0" and row["phi_a"] == "0.800 at rev 7.5"
    assert row["phi_r_early"] == "rev 2.50"
    rows = np.arange(1, 401) / 40
    first, last = ((1 - rows[sel] / 40).mean() for sel in (rows <= 2, rows > 8))
    assert row["dissipation"].startswith(f"{100 * (last - first) / first:+.1f} +- ")
    assert row["power_cyl_large"].startswith(f"{100 * (last - first) / first:+.1f} +- ")
    assert row["end_minus_middle"] == "+4.2 +- 0.3 deg" and row["period_a"] == "1.52 rev (p = 0.01)"
    lines = reproduction.scale_lines({"paper": [(str(run_dir), summary, {})]})
    assert len(lines) == 3 and lines[2].startswith("| synthetic seed0 | 75 | ")


def test_the_thresholds_table_decides_the_verdicts(monkeypatch):
    """A verdict moves with its threshold in THRESHOLDS (the one place it is set), and
    REPRODUCTION.md's table lists every threshold with its value."""
    ts = _dissipation_ts(1.0, 0.5)  # total -40 %
    assert reproduction.dissipation_claims(ts)[0]["verdict"] == "reproduced"
    monkeypatch.setitem(reproduction.THRESHOLDS, "dissipation_drop", (0.60, "dissipation", "test"))
    assert reproduction.dissipation_claims(ts)[0]["verdict"] == "not"
    monkeypatch.setitem(reproduction.THRESHOLDS, "sigmas", (1e6, "all", "test"))  # nothing is beyond 1e6 sigmas
    assert reproduction.verdict(1.0, 0.1, 0.0) == "partly"
    lines = reproduction.threshold_lines()
    assert len(lines) == 2 + len(reproduction.THRESHOLDS)
    assert any(line.startswith("| `dissipation_drop` | 0.6 |") for line in lines)


def test_every_claim_is_one_function_with_a_row(tmp_path):
    """With no runs at all, each function of CLAIMS still gives its row, saying what it needs."""
    rows = reproduction.claims({}, str(tmp_path))
    assert len(rows) == len(reproduction.CLAIMS)
    assert all(set(r) == {"claim", "shows", "verdict", "figure"} for r in rows)
    assert all(r["verdict"].startswith("not yet") for r in rows)


def test_campaign_cost_adds_up_the_sessions_by_cpu_and_threads():
    """Known answer: three ended sessions (two on one thread of one CPU, one on two threads) and a
    running one (not counted): revolutions and hours add up per CPU and thread count."""
    cpu = {"build": {"cpu": "X"}}
    meta = {"sessions": [dict(cpu, threads=1, from_rev=0.0, to_rev=0.5, wall_s=3600, ended="t"),
                         dict(cpu, threads=1, from_rev=0.5, to_rev=1.5, wall_s=7200, ended="t"),
                         dict(cpu, threads=2, from_rev=1.5, to_rev=3.5, wall_s=7200, ended="t"),
                         dict(cpu, threads=2, from_rev=3.5)]}
    one, two = reproduction.campaign_cost(meta)
    assert (one["cpu"], one["threads"], one["revs"], one["hours"]) == ("X", 1, 1.5, 3.0)
    assert one["rate"] == pytest.approx(0.5) and one["cpu_hours_per_rev"] == pytest.approx(2.0)
    assert (two["threads"], two["rate"], two["cpu_hours_per_rev"]) == (2, 1.0, 2.0)
    assert reproduction.campaign_cost({"sessions": [{"threads": 1, "from_rev": 0, "to_rev": 1, "wall_s": 36,
                                                      "ended": "t"}]})[0]["cpu"] == "not recorded"


@pytest.mark.parametrize("drop_sl, drop_ss, expected", [
    (0.6, -0.45, "reproduced"),  # sl -49 %, ss +32 % between the windows, the total (0.1 W) unchanged
    (0.0, 0.0, "partly"),        # nothing changes
    (0.6, 0.2, "not"),           # sl and ss both fall: the total -20 %
])
def test_early_dissipation_claim_follows_the_numbers(drop_sl, drop_ss, expected):
    """Known answers: classes changing linearly over 8 revolutions (the first window's mean at rev
    1, the last's at 7: 3/4 of each class's change), judged as the paper's fig. 5 words say: the
    total flat, some class changing considerably."""
    res = reproduction.early_dissipation_claim(_dissipation_ts(drop_sl, drop_ss, rev_max=8.0))
    assert res["verdict"] == expected, res
    assert res["shows"].startswith("rev 0-2 -> 6-8: total ")
    short = reproduction.early_dissipation_claim(_dissipation_ts(0.6, -0.45, rev_max=6.0))
    assert short["verdict"] == "not yet (rev 8)"
    longer = reproduction.early_dissipation_claim(_dissipation_ts(0.6, -0.45, rev_max=16.0))  # read to rev 8 only
    assert longer["shows"].startswith("rev 0-2 -> 6-8: ")


def _paper_run(tmp_path, name, op=None, diss_total=None, rev_max=46.0):
    """A paper-scale run folder with order parameters (a DataFrame) and/or a timeseries whose total
    dissipation is diss_total(rev) [W], split over the classes in fixed shares, the power too."""
    run_dir = tmp_path / name
    run_dir.mkdir()
    if op is not None:
        op.assign(phi_r=op.get("phi_r", 0.95)).to_csv(run_dir / "order_parameters.csv", index=False)
    if diss_total is not None:
        rev = np.arange(1, int(rev_max * 40) + 1) / 40
        total = diss_total(rev) + np.random.default_rng(0).normal(0, 1e-5, len(rev))
        pd.DataFrame({"rev": rev, "t": 4 * rev, **{c: s * total for c, s in (
            ("diss_ss", 0.4), ("diss_sl", 0.3), ("diss_ll", 0.1), ("diss_sw", 0.15), ("diss_lw", 0.05),
            ("power_cyl_small", 0.6), ("power_cyl_large", 0.3), ("power_end_small", 0.07),
            ("power_end_large", 0.03))}}).to_csv(run_dir / "timeseries.csv", index=False)
    return str(run_dir)


def _row(run_dir, start, rev_done, summary=None):
    rows = reproduction.paper_scale_rows((run_dir, dict(summary or {}, revolutions_done=rev_done), {}))
    return next(r for r in rows if r["claim"].startswith(start))["shows"]


@pytest.mark.parametrize("minima, expected", [
    ([11.0], "reproduced"),                       # the paper's rev 11
    ([13.0], "partly (together, but at rev 13."),  # 2 rev late: beyond minima_within_rev
    ([], "not (no rise after the lowest point yet)"),
])
def test_paper_scale_first_minimum_row_judges_its_timing(tmp_path, minima, expected):
    """Known answers: phi_o and phi_a with a Gaussian dip (depth 0.1, width 1.5 rev) where a
    synthetic 16-revolution run puts it, and a bed still falling (a linear decline, no dip)."""
    op = _stages_op(minima, 16.0)
    if not minima:
        op[["phi_o", "phi_a"]] = op[["phi_o", "phi_a"]].sub(0.01 * op["rev"], axis=0)
    shows = _row(_paper_run(tmp_path, "seed0", op), "first minimum", 16.0)
    assert f": {expected}" in shows, shows
    assert _row(_paper_run(tmp_path, "short", op), "first minimum", 14.9) == "not yet (rev 14.90 of 15)"


@pytest.mark.parametrize("drop, expected", [(0.30, "reproduced"), (0.20, "partly"), (0.05, "not")])
def test_paper_scale_dissipation_row_reads_rev_8_against_rev_30(tmp_path, drop, expected):
    """Known answers: a total of 0.1 W, flat to rev 8, falling linearly by `drop` to rev 28 and flat
    after it: the windows rev 6-8 and 28-30 lie on the flat parts (what comes after rev 30, a
    further fall, is not read). A drop of 20 %, the threshold, is 'partly'."""
    def total(rev):
        return 0.1 * (1 - drop * np.clip((rev - 8) / 20, 0, 1) - 0.2 * (rev > 30))
    shows = _row(_paper_run(tmp_path, "seed0", diss_total=total, rev_max=32.0), "dissipation relaxes", 32.0)
    assert shows.startswith(f"total, rev 6-8 -> 28-30: 100.0 -> {100 * (1 - drop):.1f} mW, {-100 * drop:+.1f} +- ")
    assert shows.endswith(f": {expected}"), shows


def test_final_dissipation_claim_compares_the_final_state_with_those_before_the_transition():
    """Known answers: a total falling to rev 40, flat after it (0.08 W at the end, the lowest
    2-rev mean before rev 38 centred at 37: 0.0815 W: reproduced); the same with a dip of 21 mW
    around rev 20 (the dip's lowest 2-rev mean at its right end, rev 22: 0.089 - 0.021 W: not); and a
    run that ends before rev 40 (not yet)."""
    rev = np.arange(1, 46 * 40 + 1) / 40
    base = 0.1 - 0.02 * np.clip(rev / 40, 0, 1) + np.random.default_rng(0).normal(0, 1e-5, len(rev))

    def ts(total):
        zero = 0 * rev
        return pd.DataFrame({"rev": rev, "diss_ss": total, "diss_sl": zero, "diss_ll": zero, "diss_sw": zero,
                             "diss_lw": zero})
    res = reproduction.final_dissipation_claim(ts(base))
    assert res["verdict"] == "reproduced" and "80.0 mW" in res["shows"] and "81.5 mW (at rev 37.0)" in res["shows"]
    res = reproduction.final_dissipation_claim(ts(base - 0.021 * (np.abs(rev - 20) < 3)))
    assert res["verdict"] == "not" and "68.0 mW (at rev 22.0)" in res["shows"], res["shows"]
    assert reproduction.final_dissipation_claim(ts(base)[rev <= 39.0])["verdict"] == "not yet"


def test_paper_scale_rows_all_give_a_verdict_once_reached(tmp_path):
    """At rev 46 every row is judged: each ends in one of the verdicts, none is left 'to be judged';
    the second cycle with two common minima (rev 11, 38) and the dissipation lowest at the end is
    reproduced."""
    run_dir = _paper_run(tmp_path, "seed0", _stages_op([11.0, 38.0], 46.0),
                         diss_total=lambda rev: 0.1 - 0.02 * np.clip(rev / 40, 0, 1))
    summary = {"repose": {"end_minus_middle_deg": 5.0, "uncertainty_deg": 0.3, "from_rev": 44.0, "to_rev": 46.0},
               "fast_oscillations": {"period_a": {"period_rev": 1.6, "p_value": 0.01, "significant": True},
                                     "phase_a_r_deg": -178.0, "correlation_a_r": -0.5,
                                     "amplitude_at_period": {"a": 0.01, "r": 0.008, "o": 0.001}}}
    rows = reproduction.paper_scale_rows((run_dir, dict(summary, revolutions_done=46.0), {}))
    verdicts = ("reproduced", "partly", "not", "not yet")
    for r in rows:
        assert any(r["shows"].split(": ")[-1].startswith(v) for v in verdicts), r
    shows = {r["claim"].split(":")[0].split(" (")[0]: r["shows"] for r in rows}
    assert shows["second cycle"].endswith(": reproduced"), shows["second cycle"]
    assert shows["fast oscillations of phi_a and phi_r in anti-phase, period ~1.5 rev, in the rise after the first "
                 "minimum"].endswith(": reproduced")
    assert shows["first minimum of phi_o and phi_a at rev 11"].endswith(": reproduced")
