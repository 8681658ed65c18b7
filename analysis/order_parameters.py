"""Entropy-of-mixing order parameters of a bed (Arntz et al., eq. 4).

For a grid of cells, S = sum_cells N_c sum_i x_ic ln x_ic, with x_ic the number fraction
of species i in cell c. The fully segregated bed has S_seg = 0, the fully mixed one
S_mix = N sum_i X_i ln X_i (X_i the global fractions), so

    phi = (S - S_seg) / (S_mix - S_seg) = S / S_mix,  0 (segregated) ... 1 (mixed).

Three grids, aligned with the drum:
- phi_o: boxes of a_o x b_o x a_o (x, y, z)             (overall mixing)
- phi_r: bars along the axis, square a_r x a_r in x-z  (low for radial segregation)
- phi_a: discs (slabs) across the axis, thickness a_a  (low for axial segregation)

Excluded volume at the walls. No particle centre comes nearer a wall than its radius, so a
cell that reaches into the layer of thickness R_max beside a wall holds only small particles
there even in a perfectly mixed bed: the literal grid from the end wall reads phi_a = 0.947 on
the settled random scaled_d100 bed, whose finite-cell expectation is 0.980, and cubes and bars
cut by the shell are biased the same way. The treatment here is to merge each wall layer into
the cells next to it: every centre is mapped into the region the largest centres can reach
(y clipped to [-L/2 + R_max, L/2 - R_max] with end walls; the radius clamped to R_in - R_max,
R_in the inradius of the polygon shell) and the grids tile that region. This needs no particle
volumes (the alternative, spreading each particle's volume over the cells it overlaps, changes
what a cell's "number of particles" means), keeps every cell's count an integer, and gives a
random bed its random value. Periodic runs have no end walls: y is wrapped and tiled exactly.

Placement. Discs: n = round(N / target) slabs tile the y span exactly. Boxes: y tiled exactly
by round(span / a_o) layers (so b_o is within a factor (1 +- 1/2n) of a_o; exact cubes cannot
reach a target occupancy when only 2-3 layers fit in a small drum), x and z of side a_o. Bars
and boxes depend on where the grid starts in x-z (and, periodic, in y); the same SHIFTS (8
origins, fractions of a cell, a fixed low-discrepancy set) are used for every snapshot and phi
is the mean over them. That removes the origin's +-0.006 jitter of a single grid on a ~20-cell
bed and makes a sharp band read the same wherever it sits relative to the cells.

Cell sizes, per snapshot: a_r and a_o are chosen by a bracketing search so that the filled
(non-empty) cells hold `target` particles on average (75 in the paper), within +-5 % where the
step function allows (the occupancy actually reached is returned and recorded). Discs hold
exactly N / n.

Random baseline: `expected_random_phi` gives E[phi] of a bed with the same cell counts and
species drawn at random (multinomial cells), so a measured phi is read against its own
finite-cell value, not against 1. On the committed settled beds every phi is within 0.01 of it
(tests/test_order_parameters.py).

The literal grid (cubes a_o and bars a_r from the corner (-D/2, -L/2, -D/2), discs from the
end wall, no wall layers, one origin) is kept as phi_o_literal, phi_r_literal, phi_a_literal
for comparison with the paper's fig. 1.
A bed of one species has S_mix = 0: the parameters are undefined and returned as NaN.

Command line (one snapshot):
    /usr/bin/python3 -m analysis.order_parameters SNAPSHOT.npz [--target 75]
prints {"phi_o": ..., "phi_r": ..., "phi_a": ...} (null where undefined).
"""
import argparse
import json
import math
import os
import sys
from collections import namedtuple
from functools import lru_cache

import numpy as np

from analysis import runs
from yade_scripts import layout

PHIS = ("phi_o", "phi_r", "phi_a")
TOLERANCE = 0.05  # relative, of the mean occupancy of filled cells
# grid origins as fractions of a cell (x, y, z): a fixed 8-point low-discrepancy set
SHIFTS = tuple((i / 8, ((3 * i) % 8) / 8 + 1 / 16, ((5 * i) % 8) / 8 + 1 / 32) for i in range(8))

Geometry = namedtuple("Geometry", "D L periodic end_layer shell_radius shell_layer")
Geometry.__doc__ = """Where the centres can be: drum D, L; periodic along y or not; the end walls'
excluded layer (R_max with walls, 0 periodic); the shell's inradius and its excluded layer."""


def geometry_of(params):
    """The Geometry of a run from its resolved study parameters."""
    r_max = params["radius_small"] if params["species"] == "small" else params["radius_large"]
    periodic = params["boundary"] != "walls"
    return Geometry(params["D"], params["L"], periodic, 0.0 if periodic else r_max,
                    params["D"] / 2 * math.cos(math.pi / params["cylinder_segments"]), r_max)


def plain_geometry(D, L, periodic=False):
    """No excluded layers (a circle of diameter D, grids from the walls): for synthetic beds."""
    return Geometry(D, L, periodic, 0.0, D / 2, 0.0)


def mixing_entropy(cell_index, species, n_species=None):
    """S = sum_c N_c sum_i x_ic ln x_ic for integer cell indices (N,) and species (N,)."""
    species = np.asarray(species, dtype=np.int64)
    cell_index = np.asarray(cell_index, dtype=np.int64)
    k = int(n_species or species.max() + 1)
    counts = np.bincount(cell_index * k + species, minlength=(cell_index.max() + 1) * k).reshape(-1, k)
    counts = counts[counts.sum(axis=1) > 0].astype(float)  # filled cells only
    totals = counts.sum(axis=1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(counts > 0, counts * np.log(counts / totals), 0.0)
    return float(terms.sum()), counts


def mixed_entropy(species, n_species=None):
    """S_mix = N sum_i X_i ln X_i of the whole bed (0 for one species)."""
    species = np.asarray(species, dtype=np.int64)
    counts = np.bincount(species, minlength=int(n_species or species.max() + 1)).astype(float)
    counts = counts[counts > 0]
    return float(np.sum(counts * np.log(counts / counts.sum())))


def accessible_positions(pos, geo):
    """Centres mapped into the region the largest centres can reach: y clipped to the end walls'
    inner span (wrapped when periodic), the radius clamped to shell_radius - shell_layer."""
    q = np.array(pos, dtype=float)
    if geo.periodic:
        q[:, 1] = (q[:, 1] + geo.L / 2) % geo.L - geo.L / 2
    else:
        q[:, 1] = np.clip(q[:, 1], -geo.L / 2 + geo.end_layer, geo.L / 2 - geo.end_layer)
    r_max = geo.shell_radius - geo.shell_layer
    r = np.hypot(q[:, 0], q[:, 2])
    scale = np.where(r > r_max, r_max / np.maximum(r, 1e-300), 1.0)
    q[:, 0] *= scale
    q[:, 2] *= scale
    return q


def _span(geo):
    return -geo.L / 2 + geo.end_layer, geo.L - 2 * geo.end_layer


def disc_index(y, L, n_slabs, wall_layer=0.0, periodic=False):
    """Slab of each particle: n_slabs slabs tiling [-L/2 + wall_layer, L/2 - wall_layer], the
    wall layers joining the first and the last slab (wall_layer = 0: the literal grid); periodic:
    slabs tiling the period, wrapped."""
    lo, width = -L / 2 + wall_layer, (L - 2 * wall_layer) / n_slabs
    idx = np.floor((np.asarray(y, dtype=float) - lo) / width).astype(np.int64)
    return idx % n_slabs if periodic else np.clip(idx, 0, n_slabs - 1)


def _xz_index(q, a, shift, geo):
    """Square cells of side a in x-z, the origin `shift` cells below -(region radius)."""
    r = geo.shell_radius - geo.shell_layer
    n = int(math.ceil(2 * r / a)) + 2
    ix = np.clip(np.floor((q[:, 0] + r) / a + shift[0]), 0, n - 1).astype(np.int64)
    iz = np.clip(np.floor((q[:, 2] + r) / a + shift[2]), 0, n - 1).astype(np.int64)
    return ix * n + iz


def layers(geo, a):
    """Number of y layers of the boxes for a side a: the span tiled exactly."""
    return max(1, int(round(_span(geo)[1] / a)))


def grid_cells(q, geo, kind, a, shift, n_y=None):
    """Cell index of each (accessible) centre for grid kind 'o' (boxes of side a in x-z, n_y
    layers in y; default: the span tiled by layers of about a) or 'r' (bars)."""
    cell = _xz_index(q, a, shift, geo)
    if kind == "r":
        return cell
    n_y = n_y or layers(geo, a)
    lo, span = _span(geo)
    u = (q[:, 1] - lo) / span * n_y
    if geo.periodic:
        iy = np.floor(u + shift[1]).astype(np.int64) % n_y
    else:
        iy = np.clip(np.floor(u), 0, n_y - 1).astype(np.int64)
    return cell * n_y + iy


def _occupancy(cell):
    return len(cell) / np.count_nonzero(np.bincount(cell))


def mean_occupancy(q, geo, kind, a, shifts=SHIFTS, n_y=None):
    """Mean number of particles per filled cell, averaged over the grid origins."""
    return float(np.mean([_occupancy(grid_cells(q, geo, kind, a, s, n_y)) for s in shifts]))


def size_for_target(q, geo, kind, target, shifts=SHIFTS, iterations=40, n_y=None):
    """(a, occupancy): the side whose filled cells hold `target` particles on average, by
    bracketing then bisecting in log a; the closest evaluated size is returned (occupancy is a
    step function of a, not always able to hit the target exactly)."""
    n = len(q)
    # start from the area (bars) or volume (boxes) the bed would fill at a solid fraction ~0.6
    area = 0.25 * math.pi * geo.D ** 2 * 0.25
    start = math.sqrt(area * target / n) if kind == "r" else (
        (area * _span(geo)[1] * target / n) ** (1 / 3) if n_y is None else math.sqrt(area * n_y * target / n))
    best = []

    def occ(a):
        m = mean_occupancy(q, geo, kind, a, shifts, n_y)
        best.append((abs(m - target), a, m))
        return m

    lo = hi = start
    m_lo = m_hi = occ(start)
    for _ in range(60):  # bracket
        if m_lo > target:
            lo /= 1.2
            m_lo = occ(lo)
        elif m_hi < target:
            hi *= 1.2
            m_hi = occ(hi)
        else:
            break
    for _ in range(iterations):
        if hi / lo < 1 + 1e-9:
            break
        mid = math.sqrt(lo * hi)
        if occ(mid) < target:
            lo = mid
        else:
            hi = mid
    _, a, m = min(best)
    return a, m


def box_size_for_target(q, geo, target, shifts=SHIFTS):
    """(a, n_y, occupancy) of the boxes: for the layer counts next to a cube's, the x-z side
    that meets the target; of those within TOLERANCE, the most nearly cubic."""
    span = _span(geo)[1]
    a_cube = size_for_target(q, geo, "o", target, shifts)[0]
    options = []
    for n_y in sorted({max(1, int(round(span / a_cube)) + k) for k in (-1, 0, 1)}):
        a, m = size_for_target(q, geo, "o", target, shifts, n_y=n_y)
        options.append((abs(m / target - 1) > TOLERANCE, abs(math.log(a * n_y / span)), a, n_y, m))
    _, _, a, n_y, m = min(options)
    return a, n_y, m


def cell_sizes(pos, D, L, target=75, geometry=None):
    """Cell sizes (a_o, n_y, a_r, a_a) giving about `target` particles per filled cell: the boxes'
    x-z side and number of y layers, the bars' side, the discs' thickness [m]."""
    geo = geometry or plain_geometry(D, L)
    q = accessible_positions(pos, geo)
    a_o, n_y, _ = box_size_for_target(q, geo, target)
    return a_o, n_y, size_for_target(q, geo, "r", target)[0], _span(geo)[1] / max(1, int(round(len(q) / target)))


@lru_cache(maxsize=None)
def _expected_cell_entropy(n, x_large):
    """E[S_c] of a cell of n particles, each large with probability x_large."""
    k = np.arange(n + 1)
    logp = np.array([math.lgamma(n + 1) - math.lgamma(j + 1) - math.lgamma(n - j + 1) for j in k]) \
        + k * math.log(x_large) + (n - k) * math.log(1 - x_large)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(k > 0, k * np.log(k / n), 0.0) + np.where(k < n, (n - k) * np.log((n - k) / n), 0.0)
    return float(np.sum(np.exp(logp) * s))


def expected_random_phi(cell_counts, fractions):
    """Expected phi of a randomly mixed bed with the given particles per cell (finite-cell bias).

    Each cell of n particles holds a multinomial draw with the global fractions; with two
    species E[S_c] = sum_k Binom(k; n, X) (k ln(k/n) + (n-k) ln((n-k)/n)), and
    E[phi] = sum_c E[S_c] / (N sum_i X_i ln X_i). Only two species are supported here.
    """
    X = np.asarray(fractions, dtype=float)
    if len(X) != 2:
        raise ValueError(f"fractions = {fractions!r}: the expectation is implemented for two species")
    counts = np.asarray(cell_counts, dtype=int)
    total = sum(_expected_cell_entropy(int(n), float(X[1])) * m for n, m in zip(*np.unique(counts, return_counts=True)))
    return total / (int(counts.sum()) * float(np.sum(X * np.log(X))))


def _phi_of(cell, species, s_mix, fractions):
    """(phi, random baseline, filled cells, mean per filled cell) of one grid."""
    s, counts = mixing_entropy(cell, species, n_species=max(2, int(species.max()) + 1))
    per_cell = counts.sum(axis=1)
    if s_mix < 0 and len(fractions) == 2:
        return s / s_mix, expected_random_phi(per_cell, fractions), len(counts), float(per_cell.mean())
    nan = float("nan")
    return (s / s_mix if s_mix < 0 else nan), nan, len(counts), float(per_cell.mean())


def order_parameters(pos, species, D, L, target=75, geometry=None, sizes=None, shifts=SHIFTS):
    """phi_o, phi_r, phi_a (NaN for one species), their random baselines phi_*_random, the
    literal grid's phi_*_literal, the cell sizes (a_o, b_o, a_r, a_a) and occupancies
    (per_cell_*: mean particles per filled cell; filled_*). geometry: Geometry (default: a
    plain drum D x L with no excluded layers); sizes: (a_o, n_y, a_r, a_a) to use instead of the
    per-bed search."""
    geo = geometry or plain_geometry(D, L)
    species = np.asarray(species, dtype=np.int64)
    q = accessible_positions(pos, geo)
    s_mix = mixed_entropy(species)
    counts = np.bincount(species)
    fractions = counts[counts > 0] / len(species)  # of the species present (a baseline needs two)
    a_o, n_y, a_r, a_a = cell_sizes(pos, D, L, target, geo) if sizes is None else sizes
    n_y = int(n_y)
    lo, span = _span(geo)
    n_slabs = max(1, int(round(span / a_a)))
    out = {"a_o": a_o, "b_o": span / n_y, "a_r": a_r, "a_a": span / n_slabs}
    for kind, a in (("o", a_o), ("r", a_r)):
        res = [_phi_of(grid_cells(q, geo, kind, a, s, n_y), species, s_mix, fractions) for s in shifts]
        phi, base, filled, per = (np.mean(v) for v in zip(*res))
        out.update({f"phi_{kind}": float(phi), f"phi_{kind}_random": float(base), f"filled_{kind}": float(filled),
                    f"per_cell_{kind}": float(per)})
    slabs = disc_index(q[:, 1], L, n_slabs, geo.end_layer, geo.periodic)
    phi, base, filled, per = _phi_of(slabs, species, s_mix, fractions)
    out.update({"phi_a": phi, "phi_a_random": base, "filled_a": float(filled), "per_cell_a": per})
    # the literal grid: from the corner (-D/2, -L/2, -D/2), no wall layers, one origin
    p = np.asarray(pos, dtype=float)
    if geo.periodic:
        p = p.copy()
        p[:, 1] = (p[:, 1] + L / 2) % L - L / 2
    corner = np.array([-D / 2, -L / 2, -D / 2])
    for kind, a, axes in (("o", a_o, [0, 1, 2]), ("r", a_r, [0, 2]), ("a", L / n_slabs, [1])):
        idx = np.floor((p[:, axes] - corner[axes]) / a).astype(np.int64)
        idx -= idx.min(axis=0)
        cell = np.ravel_multi_index(idx.T, idx.max(axis=0) + 1)
        out[f"phi_{kind}_literal"] = _phi_of(cell, species, s_mix, fractions)[0]
    return out


def last_revolution_summary(table, window_rev=1.0):
    """Per order parameter, over the snapshots of the last `window_rev` revolutions of a table
    (columns rev, phi_*, phi_*_random, phi_*_literal): mean, standard deviation of the
    snapshots, their number, the mean random-mixing baseline and the literal grid's mean."""
    if not len(table):
        return None
    rev = np.asarray(table["rev"], dtype=float)
    last = rev >= rev[-1] - window_rev
    out = {"from_rev": float(rev[last][0]), "to_rev": float(rev[-1]), "snapshots": int(last.sum())}
    for name in PHIS:
        v = np.asarray(table[name], dtype=float)[last]
        entry = {"mean": float(np.mean(v)), "std": float(np.std(v, ddof=1)) if len(v) > 1 else float("nan")}
        for extra in ("random", "literal"):
            col = f"{name}_{extra}"
            if col in table:
                entry[f"{extra}_mean"] = float(np.mean(np.asarray(table[col], dtype=float)[last]))
        out[name] = entry
    return out


def read_geometry(snapshot_path, pos):
    """The Geometry of the run beside snapshots/ (its meta.json), else a plain drum just
    enclosing the particle positions."""
    run_dir = os.path.dirname(os.path.dirname(os.path.abspath(snapshot_path)))
    if os.path.exists(os.path.join(run_dir, layout.META)):
        return geometry_of(runs.load_meta(run_dir)["params"])
    r = np.hypot(pos[:, 0], pos[:, 2]).max()
    return plain_geometry(2 * r * 1.001, 2 * np.abs(pos[:, 1]).max() * 1.001)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python3 -m analysis.order_parameters",
                                 description="Order parameters phi_o, phi_r, phi_a of one snapshot, as JSON.")
    ap.add_argument("snapshot")
    ap.add_argument("--target", type=int, default=75, help="particles per filled cell (default 75)")
    args = ap.parse_args(argv)
    if args.target < 2:
        ap.error(f"--target = {args.target}: must be >= 2")
    import zipfile

    try:
        with np.load(args.snapshot) as snap:
            pos, species = np.asarray(snap["pos"], dtype=float), np.asarray(snap["species"])
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as e:
        print(f"order_parameters: cannot read {args.snapshot}: {type(e).__name__}: {e}", file=sys.stderr)
        return 2
    problem = runs.snapshot_problem(pos, species)
    if problem:
        print(f"order_parameters: {args.snapshot}: {problem}", file=sys.stderr)
        return 2
    geo = read_geometry(args.snapshot, pos)
    res = order_parameters(pos, species, geo.D, geo.L, args.target, geometry=geo)
    out = {k: (None if math.isnan(res[k]) else res[k]) for k in PHIS}
    if len(np.unique(species)) < 2:
        out["undefined"] = "one species only: S_mix = 0, the order parameters are undefined"
        print("order_parameters: one species only, the order parameters are undefined", file=sys.stderr)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(runs.cli("order_parameters", main))


def large_fraction_by_eighth(snapshot, L):
    """Fraction of large particles in each eighth of the drum's length (y from -L/2 to L/2)."""
    y, large = snapshot["pos"][:, 1], snapshot["species"] == 1
    edges = np.linspace(-L / 2, L / 2, 9)
    idx = np.clip(np.digitize(y, edges) - 1, 0, 7)
    return np.array([large[idx == k].mean() if (idx == k).any() else np.nan for k in range(8)])


AXIAL_SLICES = 24  # slices along the axis of the space-time figure (the axial-segregation literature's)


def large_fraction_along_axis(snapshot, L, slices=AXIAL_SLICES, layer=None):
    """Fraction of large particles in each of `slices` slices of the drum's length (y from -L/2 to
    L/2), NaN where a slice is empty. layer="surface": only the particles of the free-surface layer,
    those within two large diameters below the highest particle of their column (columns of one
    large diameter in x and y, seen along gravity)."""
    pos, large = snapshot["pos"], snapshot["species"] == 1
    if layer == "surface":
        cell = 4.0 * float(np.max(snapshot["radius"]))  # two large radii per column side: one large diameter
        keys = np.floor(pos[:, [0, 1]] / (cell / 2)).astype(np.int64)
        _, col = np.unique(keys, axis=0, return_inverse=True)
        top = np.full(col.max() + 1, -np.inf)
        np.maximum.at(top, col, pos[:, 2])
        keep = pos[:, 2] >= top[col] - cell
        pos, large = pos[keep], large[keep]
    edges = np.linspace(-L / 2, L / 2, slices + 1)
    idx = np.clip(np.digitize(pos[:, 1], edges) - 1, 0, slices - 1)
    counts = np.bincount(idx, minlength=slices)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, np.bincount(idx, weights=large, minlength=slices) / np.maximum(counts, 1), np.nan)

