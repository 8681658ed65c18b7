"""The windows of a run's state on its own timeline, and a column's mean and change over them:
the mixed start (the last_rev revolutions from the measured end of the spin-up, never the spin-up
itself) and the last last_rev revolutions, with block-mean uncertainties (BLOCK_REV blocks). The
one "mixed start -> last window" of analysis.json, compare and the claims (analysis/claims/windows.py
builds the claims' other windows on these). Plain numpy/pandas."""
import numpy as np

from analysis import stages
from analysis.verdicts import T


def window_mean(table, column, lo, hi):
    """(mean, standard error from quarter-revolution block means) of a column over [lo, hi]."""
    rev = table["rev"].to_numpy(dtype=float)
    sel = (rev >= lo) & (rev <= hi)
    if sel.sum() < 2:
        return float("nan"), float("nan")
    return stages.window_mean(table[column].to_numpy(dtype=float), rev, sel)


def change(table, column, first, last):
    """(relative change, its uncertainty, first mean, last mean) of a column from window `first`
    to window `last` ((lo, hi) each); the change and its uncertainty NaN where the first mean is
    zero or none (no relative change of a column that starts at nothing, e.g. a periodic drum's end
    walls): the judges read a NaN as a part that does not hold (verdicts.beyond, finite)."""
    (a, ua), (b, ub) = window_mean(table, column, *first), window_mean(table, column, *last)
    if not (np.isfinite(a) and a != 0):
        return float("nan"), float("nan"), a, b
    return (b - a) / a, float(np.hypot(ua, ub)) / abs(a), a, b


def state_windows(spin_up_rev, end_rev):
    """(the mixed start, the last last_rev revolutions): last_rev from the end of the spin-up, and up
    to the run's end; None while the two overlap (a run shorter than the spin-up and two windows) or
    before the run has a timeline (no row yet: end_rev None)."""
    w = T("last_rev")
    if spin_up_rev is None or end_rev is None or not end_rev >= spin_up_rev + 2 * w:
        return None
    return (spin_up_rev, spin_up_rev + w), (end_rev - w, end_rev)


def state_means(table, column, spin_up_rev, end_rev):
    """(mean over the mixed start, mean over the last last_rev revolutions) of a column (state_windows)
    from the rows that have it, however few (a thinned run's snapshots); NaNs while the windows
    overlap or where a window has no row."""
    windows = state_windows(spin_up_rev, end_rev)
    if windows is None:
        return float("nan"), float("nan")
    rows = table.dropna(subset=[column])
    return tuple(float(rows.loc[(rows["rev"] >= lo) & (rows["rev"] <= hi), column].mean()) for lo, hi in windows)


def mixed_start_change(table, column, spin_up_rev, end_rev):
    """change() of a column from the mixed start to the last last_rev revolutions (state_windows):
    the one 'mixed start -> last window' of analysis.json, compare and the claims' final state; NaNs
    while the windows overlap. Rows where the column is empty are left out (older snapshots)."""
    windows = state_windows(spin_up_rev, end_rev)
    if windows is None:
        return (float("nan"),) * 4
    return change(table.dropna(subset=[column]), column, *windows)
