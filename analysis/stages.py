"""The structural stages of a run (the paper's fig. 1): deep minima of phi_o and phi_a, reached
together (paper: revolutions 11 and 38), with a fast rise after each and a quasi-plateau.

A series is averaged over one revolution (centred running mean), which removes most of the
fast oscillations. The minima of a run are the points the averaged series falls to and rises
from by more than two uncertainties (a zigzag walk), the uncertainty being that of the rise
below. The first minimum is the earliest of them after the radial stage (after `after_rev`, and
at least `final_rev` before the end) that is at least half as prominent as the most prominent
one: a later dip as deep, or deeper by less than the noise, does not displace it, and a wiggle
before it does not count. A series with no such minimum (still falling, or flat) has its
lowest point there as its candidate. The rise after the first minimum is the mean of the last
`final_rev` revolutions less the averaged series at the minimum, with the uncertainty of the
two means from the spread of their quarter-revolution block means (the minimum of a noisy
series lies low by about that much: a rise within two uncertainties is no rise). The deep
minima of a long run are the few (at most three) that stand out, each at least twice as
prominent as any other, as the paper's two do in its fig. 1. A fluctuating bed with many dips
of about the same depth has none. The plateau after the first minimum is the
span from the first revolution where the averaged series comes within two uncertainties of its
final level to the end.
Plain numpy/pandas.
"""
import math

import numpy as np
import pandas as pd

from analysis import energy


def prominent_minima(values, prominence):
    """Indices of the minima a series falls to and then rises from by more than `prominence`
    (zigzag walk: a minimum is confirmed once the series has risen that far above it)."""
    x = np.asarray(values, dtype=float)
    minima, i_lo, i_hi, falling = [], 0, 0, None
    for i, v in enumerate(x):
        if falling is not True and v > x[i_hi]:
            i_hi = i
        if falling is not False and v < x[i_lo]:
            i_lo = i
        if falling is not True and x[i_hi] - v > prominence:
            falling, i_lo = True, i
        elif falling is not False and v - x[i_lo] > prominence:
            if falling:
                minima.append(i_lo)
            falling, i_hi = False, i
    return minima


def prominences(values, minima):
    """How far the series rises on both sides of each minimum before the next (or the series'
    end): the smaller of the two highest points between it and its neighbouring minima, less
    its value."""
    x = np.asarray(values, dtype=float)
    out = []
    for k, i in enumerate(minima):
        lo = minima[k - 1] if k > 0 else 0
        hi = minima[k + 1] if k + 1 < len(minima) else len(x) - 1
        out.append(float(min(np.nanmax(x[lo:i + 1]), np.nanmax(x[i:hi + 1])) - x[i]))
    return out


def standing_out(prom, ratio=2.0, at_most=3):
    """Positions (into prom) of the minima that stand out: the k most prominent, k <= at_most,
    each at least `ratio` times as prominent as every other one; [] when no such k exists."""
    order = sorted(range(len(prom)), key=lambda k: -prom[k])
    p = [prom[k] for k in order] + [0.0]
    for k in range(1, min(at_most, len(prom)) + 1):
        if p[k - 1] >= ratio * p[k]:
            return sorted(order[:k])
    return []


def window_mean(values, rev, sel, block_rev=0.25):
    """Mean of values[sel] and its standard error from block_rev block means."""
    v, r = values[sel], rev[sel]
    blocks = pd.Series(v).groupby(np.floor(r / block_rev)).mean()
    return float(v.mean()), float(blocks.std(ddof=1) / math.sqrt(len(blocks))) if len(blocks) > 1 else float("nan")


def stage(op, column, window_rev=1.0, after_rev=2.5, final_rev=2.0, ratio=2.0):
    """The first minimum of one order parameter (module docstring; `ratio` as in standing_out) and
    what follows it: {"min_rev", "min_value",
    "final_value", "rise", "rise_uncertainty", "plateau_rev" (start, end) or None, "minima_rev"
    (the deep minima after after_rev: standing_out among those more prominent than two
    uncertainties of the rise)}; None when the run is too short (after_rev + 2 final_rev
    revolutions needed)."""
    rev = op["rev"].to_numpy(dtype=float)
    values = op[column].to_numpy(dtype=float)
    if len(rev) < 16 or rev[-1] < after_rev + 2 * final_rev:
        return None
    smooth = energy.running_mean(op, [column], window_rev)[column].to_numpy()
    search = np.flatnonzero((rev >= after_rev) & (rev <= rev[-1] - final_rev))
    final, u_final = window_mean(values, rev, rev > rev[-1] - final_rev)

    def rise_uncertainty(k):
        at_min, u_min = window_mean(values, rev, np.abs(rev - rev[k]) <= window_rev / 2)
        return at_min, math.hypot(u_min, u_final)
    lowest = search[np.argmin(smooth[search])]
    minima = [i for i in prominent_minima(smooth, 2 * rise_uncertainty(lowest)[1]) if rev[i] >= after_rev]
    prom = prominences(smooth, minima)
    top = max(prom, default=0.0)
    first = [i for i, p in zip(minima, prom) if p >= top / ratio and rev[i] <= rev[search[-1]]]
    k = first[0] if first else lowest
    at_min, u = rise_uncertainty(k)
    near = np.flatnonzero((rev > rev[k]) & (np.abs(smooth - final) < 2 * u))
    deep = [minima[q] for q in standing_out(prom, ratio)]
    return {"min_rev": float(rev[k]), "min_value": float(smooth[k]), "final_value": final,
            "rise": final - at_min, "rise_uncertainty": u,
            "plateau_rev": (float(rev[near[0]]), float(rev[-1])) if len(near) else None,
            "minima_rev": [float(rev[i]) for i in deep]}
