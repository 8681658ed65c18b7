"""Entropy-of-mixing order parameters of a bed (Arntz et al., eq. 4).

For a grid of cells, S = sum_cells N_c sum_i x_ic ln x_ic, with x_ic the number fraction
of species i in cell c. The fully segregated bed has S_seg = 0, the fully mixed one
S_mix = N sum_i X_i ln X_i (X_i the global fractions), so

    phi = (S - S_seg) / (S_mix - S_seg) = S / S_mix,  0 (segregated) ... 1 (mixed).

Three grids, all aligned with the drum (x and z from -D/2, y from -L/2):
- phi_o: cubic cells of side a_o                       (overall mixing)
- phi_r: bars along the axis, square a_r x a_r in x-z  (low for radial segregation)
- phi_a: discs (slabs) across the axis, thickness a_a  (low for axial segregation)

Excluded volume at the end walls (phi_a): no particle centre comes nearer an end wall than
its radius, so a slab thinner than R_large next to a wall holds only small particles even in
a perfectly mixed bed (at D = 0.10 m the literal grid reads 0.947 on a settled random bed
whose finite-cell expectation is 0.980). With end walls the discs therefore tile the span
the centres of the largest particles can reach, [-L/2 + R_max, L/2 - R_max], in n slabs,
and the two wall layers of thickness R_max join their adjacent slab (a particle's slab is
clipped to the first or last). This keeps n slabs of about `target` particles, needs no
particle volumes, and gives a random bed its random value (tests/test_order_parameters.py,
on the committed settled beds). The literal grid (slabs from -L/2) is kept as phi_a_literal
for comparison with the paper's fig. 1. Periodic runs have no walls: n slabs tile L exactly.
Cubes and bars keep the literal grid: on the committed settled beds phi_r reads within 0.01
of its expectation, phi_o 0.011 (walls) and 0.029 (periodic) below it (cubes that do not tile
the drum, and the shell's excluded layer; not corrected yet).

Cell sizes: chosen so that the filled (non-empty) cells hold `target` particles on
average (75 in the paper). Discs: n = round(N / target) slabs of thickness L / n. Bars and
cubes: the mean occupancy of filled cells grows as a^2 and a^3, so starting from the
bed's bulk volume the size is corrected a <- a (target / mean)^(1/d) a few times.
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

import numpy as np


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


def _cells(pos, origin, size, axes):
    idx = np.floor((pos[:, axes] - origin[axes]) / size).astype(np.int64)
    idx -= idx.min(axis=0)
    dims = idx.max(axis=0) + 1
    return np.ravel_multi_index(idx.T, dims)


def _mean_filled(cell_index):
    return len(cell_index) / np.count_nonzero(np.bincount(cell_index))


def cell_sizes(pos, D, L, target=75, iterations=6):
    """Cell sizes (a_o, a_r, a_a) [m] giving about `target` particles per filled cell."""
    pos = np.asarray(pos, dtype=float)
    n = len(pos)
    origin = np.array([-D / 2, -L / 2, -D / 2])
    n_slabs = max(1, int(round(n / target)))
    a_a = L / n_slabs
    # start from the bulk volume of a bed of solid fraction ~0.6 filling the occupied span
    bulk = 0.25 * math.pi * D ** 2 * L * 0.25
    sizes = {}
    for name, axes, d, start in (("o", [0, 1, 2], 3, (bulk * target / n) ** (1 / 3)),
                                 ("r", [0, 2], 2, math.sqrt(bulk / L * target / n))):
        a = start
        for _ in range(iterations):
            a *= (target / _mean_filled(_cells(pos, origin, a, axes))) ** (1 / d)
        sizes[name] = a
    return sizes["o"], sizes["r"], a_a


def disc_index(y, L, n_slabs, wall_layer=0.0):
    """Slab of each particle: n_slabs slabs tiling [-L/2 + wall_layer, L/2 - wall_layer], the
    wall layers joining the first and the last slab (wall_layer = 0: the literal grid)."""
    lo, width = -L / 2 + wall_layer, (L - 2 * wall_layer) / n_slabs
    return np.clip(np.floor((np.asarray(y, dtype=float) - lo) / width), 0, n_slabs - 1).astype(np.int64)


def order_parameters(pos, species, D, L, target=75, sizes=None, wall_layer=None):
    """{"phi_o", "phi_r", "phi_a", "phi_a_literal"} (NaN for one species) and the cell sizes and
    occupancies used. wall_layer: the end walls' excluded layer for the discs (the largest
    radius for a drum with end walls, 0 for a periodic one); None: estimated as 0 (literal)."""
    pos = np.asarray(pos, dtype=float)
    species = np.asarray(species, dtype=np.int64)
    if sizes is None:
        sizes = cell_sizes(pos, D, L, target)
    a_o, a_r, a_a = sizes
    n_slabs = max(1, int(round(L / a_a)))
    origin = np.array([-D / 2, -L / 2, -D / 2])
    s_mix = mixed_entropy(species)
    out = {"a_o": a_o, "a_r": a_r, "a_a": a_a, "wall_layer": float(wall_layer or 0.0)}
    cells = {"o": _cells(pos, origin, a_o, [0, 1, 2]), "r": _cells(pos, origin, a_r, [0, 2]),
             "a": disc_index(pos[:, 1], L, n_slabs, wall_layer or 0.0),
             "a_literal": disc_index(pos[:, 1], L, n_slabs, 0.0)}
    for name, cell in cells.items():
        s, counts = mixing_entropy(cell, species, n_species=species.max() + 1)
        out[f"phi_{name}"] = s / s_mix if s_mix < 0 else float("nan")
        out[f"filled_{name}"] = int(len(counts))
        out[f"mean_per_cell_{name}"] = float(counts.sum() / len(counts))
    return out


def wall_layer_of(params):
    """The end walls' excluded layer for a study: its largest radius with walls, 0 when periodic."""
    if params["boundary"] != "walls":
        return 0.0
    return params["radius_small"] if params["species"] == "small" else params["radius_large"]


def expected_random_phi(cell_counts, fractions):
    """Expected phi of a randomly mixed bed with the given particles per cell (finite-cell bias).

    Each cell of n particles holds a multinomial draw with the global fractions; with two
    species E[S_c] = sum_k Binom(k; n, X) (k ln(k/n) + (n-k) ln((n-k)/n)), and
    E[phi] = sum_c E[S_c] / (N sum_i X_i ln X_i). Only two species are supported here.
    """
    X = np.asarray(fractions, dtype=float)
    if len(X) != 2:
        raise ValueError(f"fractions = {fractions!r}: the expectation is implemented for two species")
    from math import lgamma
    total = 0.0
    for n in np.asarray(cell_counts, dtype=int):
        k = np.arange(n + 1)
        logp = np.array([lgamma(n + 1) - lgamma(j + 1) - lgamma(n - j + 1) for j in k]) \
            + k * math.log(X[1]) + (n - k) * math.log(X[0])
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(k > 0, k * np.log(k / n), 0.0) + np.where(k < n, (n - k) * np.log((n - k) / n), 0.0)
        total += float(np.sum(np.exp(logp) * s))
    N = int(np.sum(cell_counts))
    return total / (N * float(np.sum(X * np.log(X))))


def read_geometry(snapshot_path, pos):
    """(D, L) from the run's meta.json beside snapshots/, else from the particle positions."""
    meta = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(snapshot_path))), "meta.json")
    if os.path.exists(meta):
        p = json.load(open(meta))["params"]
        return p["D"], p["L"]
    r = np.hypot(pos[:, 0], pos[:, 2]).max()
    return 2 * r * 1.001, 2 * np.abs(pos[:, 1]).max() * 1.001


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
    problem = None
    if pos.ndim != 2 or pos.shape[1] != 3 or len(pos) == 0:
        problem = f"pos has shape {pos.shape}: needs (N, 3) with N >= 1"
    elif species.shape != (len(pos),):
        problem = f"species has shape {species.shape}: needs ({len(pos)},)"
    elif not np.isfinite(pos).all():
        problem = f"{int((~np.isfinite(pos)).any(axis=1).sum())} particle(s) with NaN or infinite positions"
    elif not np.isin(species, (0, 1)).all():
        problem = f"species values {sorted(set(np.unique(species).tolist()) - {0, 1})}: only 0 (small) and 1 (large)"
    if problem:
        print(f"order_parameters: {args.snapshot}: {problem}", file=sys.stderr)
        return 2
    D, L = read_geometry(args.snapshot, pos)
    res = order_parameters(pos, species, D, L, args.target)
    out = {k: (None if math.isnan(res[k]) else res[k]) for k in ("phi_o", "phi_r", "phi_a")}
    if len(np.unique(species)) < 2:
        out["undefined"] = "one species only: S_mix = 0, the order parameters are undefined"
        print("order_parameters: one species only, the order parameters are undefined", file=sys.stderr)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
