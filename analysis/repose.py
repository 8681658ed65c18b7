"""Dynamic angle of repose along the drum axis, from the free surface of snapshots.

The bed is cut into slices along y (by default 3 to 11, each at least 4 r_max thick). In each slice the free surface is traced by the top
(z + r) of the highest particle in bins of width 2 r_max along x; the central part of
the surface (central_fraction of its x-extent, away from the curved ends at the wall) is
fitted with a straight line z = m x + b by least squares, and the angle is atan|m|. The
fit's standard error gives the angle's uncertainty.
"""
import math

import numpy as np
import pandas as pd

# what a profile without any fitted angle says (each slice held fewer than 10 particles, or its
# free surface fewer than 3 points in its central part)
NO_FIT = "no slice had a free surface to fit (fewer than 10 particles in it, or 3 surface points)"


def surface_points(pos, radius, bin_width):
    """(x, z_top) of the highest particle top in each x bin."""
    x, top = pos[:, 0], pos[:, 2] + radius
    b = np.floor(x / bin_width).astype(np.int64)
    order = np.lexsort((top, b))
    last = np.r_[b[order][1:] != b[order][:-1], True]  # the highest particle of each bin comes last
    sel = order[last]
    return x[sel], top[sel]


def fit_angle(x, z):
    """(angle [deg], standard error [deg]) of the least-squares line through (x, z)."""
    n = len(x)
    if n < 3:
        return float("nan"), float("nan")
    A = np.stack([x, np.ones(n)], axis=1)
    coef, res, _, _ = np.linalg.lstsq(A, z, rcond=None)
    m = coef[0]
    resid = z - A @ coef
    s2 = float(resid @ resid) / max(n - 2, 1)
    se_m = math.sqrt(s2 / float(np.sum((x - x.mean()) ** 2)))
    return math.degrees(math.atan(abs(m))), math.degrees(se_m / (1 + m * m))


def repose_profile(pos, radius, L, n_slices=None, central_fraction=0.6):
    """Angle of repose per slice along y: DataFrame(y, angle_deg, angle_se_deg, points)."""
    pos = np.asarray(pos, dtype=float)
    radius = np.asarray(radius, dtype=float)
    r_max = float(radius.max())
    if n_slices is None:  # slices at least two large diameters thick, 3 to 11 of them
        n_slices = int(np.clip(round(L / (4 * r_max)), 3, 11))
    edges = np.linspace(-L / 2, L / 2, n_slices + 1)
    rows = []
    for y0, y1 in zip(edges[:-1], edges[1:]):
        inside = (pos[:, 1] >= y0) & (pos[:, 1] < y1)
        if inside.sum() < 10:
            rows.append((0.5 * (y0 + y1), float("nan"), float("nan"), 0))
            continue
        x, z = surface_points(pos[inside], radius[inside], 2 * r_max)
        lo, hi = np.quantile(x, [0.5 - central_fraction / 2, 0.5 + central_fraction / 2])
        keep = (x >= lo) & (x <= hi)
        angle, se = fit_angle(x[keep], z[keep])
        rows.append((0.5 * (y0 + y1), angle, se, int(keep.sum())))
    return pd.DataFrame(rows, columns=["y", "angle_deg", "angle_se_deg", "points"])


def mean_profile(profiles):
    """Mean over snapshots of per-slice angles, with the standard error of that mean."""
    angles = np.array([p["angle_deg"].to_numpy() for p in profiles])
    out = pd.DataFrame({"y": profiles[0]["y"]})
    n = np.sum(np.isfinite(angles), axis=0)
    out["angle_deg"] = np.nansum(angles, axis=0) / np.where(n > 0, n, np.nan)  # NaN where no snapshot fitted
    if len(profiles) > 1:
        out["angle_se_deg"] = np.nanstd(angles, axis=0, ddof=1) / np.sqrt(np.maximum(n, 1))
    else:
        out["angle_se_deg"] = profiles[0]["angle_se_deg"].to_numpy()
    out["snapshots"] = n
    return out


def end_minus_middle(profile, L, end_width=None):
    """(difference [deg], uncertainty [deg]) of the mean angle in the end slices minus the middle ones.

    End slices: the outermost slice at each wall (or all within end_width of a wall); middle:
    the central slice(s) (or all within end_width of the centre).
    """
    y, a, se = profile["y"].to_numpy(), profile["angle_deg"].to_numpy(), profile["angle_se_deg"].to_numpy()
    if end_width is None:
        end_width = (y[1] - y[0]) if len(y) > 1 else L / 2
    ends = np.abs(y) >= L / 2 - end_width
    middle = np.abs(y) <= max(end_width / 2, np.min(np.abs(y)) + 1e-12)
    def mean_se(mask):
        m = mask & np.isfinite(a)
        return float(np.mean(a[m])), float(np.sqrt(np.sum(se[m] ** 2)) / max(m.sum(), 1))
    (ae, se_e), (am, se_m) = mean_se(ends), mean_se(middle)
    return ae - am, math.hypot(se_e, se_m)
