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
