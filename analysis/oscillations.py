"""Fast oscillations of the order parameters (the paper: ~1.5 revolutions, phi_a and phi_r in
opposite phase, absent in phi_o).

A series is detrended by subtracting its centred running mean over window_rev revolutions;
its dominant period comes from the peak of the periodogram (Hann window, zero padding,
parabolic interpolation of the peak); the phase relation of two series from their
correlation coefficient and the phase difference of their components at that period.
"""
import math

import numpy as np
import pandas as pd

from analysis import energy


def detrend(values, rev, window_rev=4.0):
    """The series less its centred running mean over window_rev revolutions."""
    df = pd.DataFrame({"rev": np.asarray(rev, dtype=float), "y": np.asarray(values, dtype=float)})
    return (df["y"] - energy.running_mean(df, ["y"], window_rev)["y"]).to_numpy()


def _uniform(values, rev):
    rev = np.asarray(rev, dtype=float)
    step = float(np.median(np.diff(rev)))
    grid = np.arange(rev[0], rev[-1] + 0.5 * step, step)
    return np.interp(grid, rev, values), step


def dominant_period(values, rev, min_period_rev=0.5, max_period_rev=None):
    """Period [revolutions] of the strongest oscillation of a (detrended) series."""
    y, step = _uniform(np.asarray(values, dtype=float), rev)
    n = len(y)
    if n < 8:
        return float("nan")
    max_period_rev = max_period_rev or n * step / 2
    y = (y - y.mean()) * np.hanning(n)
    pad = 16 * int(2 ** math.ceil(math.log2(n)))
    power = np.abs(np.fft.rfft(y, pad)) ** 2
    freq = np.fft.rfftfreq(pad, step)
    ok = (freq >= 1 / max_period_rev) & (freq <= 1 / min_period_rev)
    if not ok.any():
        return float("nan")
    k = np.flatnonzero(ok)[np.argmax(power[ok])]
    if ok[k - 1] and k + 1 < len(power) and ok[k + 1]:  # parabolic interpolation of an inner peak (log power)
        a, b, c = np.log(power[k - 1: k + 2] + 1e-300)
        shift = 0.5 * (a - c) / (a - 2 * b + c) if a - 2 * b + c != 0 else 0.0
        f = freq[k] + shift * (freq[1] - freq[0])
    else:
        f = freq[k]
    return float(1 / f)


def phase_difference(a, b, rev, period):
    """Phase of b minus phase of a [deg, in (-180, 180]] at the given period."""
    rev = np.asarray(rev, dtype=float)
    w = 2 * math.pi / period
    basis = np.stack([np.cos(w * rev), np.sin(w * rev), np.ones_like(rev)], axis=1)
    phases = []
    for y in (a, b):
        c, s, _ = np.linalg.lstsq(basis, np.asarray(y, dtype=float), rcond=None)[0]
        phases.append(math.atan2(-s, c))
    d = (math.degrees(phases[1] - phases[0]) + 180) % 360 - 180
    return 180.0 if d == -180 else d


def fast_oscillations(op, window_rev=4.0, min_period_rev=0.5, max_period_rev=4.0):
    """Summary of the fast oscillations in an order-parameter table (columns rev, phi_o, phi_r, phi_a)."""
    rev = op["rev"].to_numpy()
    if len(rev) < 16:
        return {"period_rev_a": float("nan"), "period_rev_r": float("nan"), "correlation_a_r": float("nan"),
                "phase_a_r_deg": float("nan"), "amplitude_o": float("nan"), "amplitude_a": float("nan"),
                "amplitude_r": float("nan")}
    d = {k: detrend(op[f"phi_{k}"].to_numpy(), rev, window_rev) for k in "ora"}
    period_a = dominant_period(d["a"], rev, min_period_rev, max_period_rev)
    period_r = dominant_period(d["r"], rev, min_period_rev, max_period_rev)
    return {
        "period_rev_a": period_a, "period_rev_r": period_r,
        "correlation_a_r": float(np.corrcoef(d["a"], d["r"])[0, 1]),
        "phase_a_r_deg": phase_difference(d["a"], d["r"], rev, period_a) if np.isfinite(period_a) else float("nan"),
        "amplitude_o": float(np.std(d["o"])), "amplitude_a": float(np.std(d["a"])), "amplitude_r": float(np.std(d["r"])),
    }
