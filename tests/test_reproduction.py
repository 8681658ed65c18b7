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
    same = [_seed_dir(tmp_path / "a", k, 0.60, 30 + k) for k in range(3)]
    res = reproduction.seeds_claim(same)
    assert res["verdict"] == "reproduced" and "rev 28.0-30.0" in res["shows"]  # the shortest seed sets the window
    (tmp_path / "b").mkdir()
    apart = [_seed_dir(tmp_path / "b", k, 0.4 + 0.2 * k, 30) for k in range(3)]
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
