"""Particle counts and the seeded, randomly mixed initial placement (plain numpy).

Counts: study.particle_counts (the study's validation needs them: a bed of no particles is
refused there); re-exported here.

Placement: random sequential addition (no overlaps) of the large spheres first, then the
small ones, in the lower part of the drum whose volume is V_s / placement_solid_fraction
(or the whole drum if that is less), so the bed starts randomly mixed and falls only a
short way while it settles.
"""
import math

import numpy as np

from yade_scripts.study import StudyError, max_radius, particle_counts, sphere_volume  # noqa: F401 (used here and re-exported)

SMALL, LARGE = 0, 1


def solid_volume(radius):
    return float(np.sum(4.0 / 3.0 * np.pi * np.asarray(radius) ** 3))


def _segment_area(rho, z0):
    """Area of the part of a disc of radius rho below the height z0 (centre at 0)."""
    z0 = min(max(z0, -rho), rho)
    return rho ** 2 * (math.pi - math.acos(z0 / rho)) + z0 * math.sqrt(rho ** 2 - z0 ** 2)


def placement_region(p):
    """(rho, half_length, z_top): particle centres go where x^2+z^2 <= rho^2, |y| <= half_length, z <= z_top."""
    r = max_radius(p)
    gap = 0.05 * r
    rho = p["D"] / 2 - r - gap
    half = p["L"] / 2 - r - gap
    n_small, n_large = particle_counts(p)
    need = (n_small * sphere_volume(p["radius_small"]) + n_large * sphere_volume(p["radius_large"])) \
        / p["placement_solid_fraction"]
    area = need / (2 * half)
    if area >= math.pi * rho ** 2:
        return rho, half, rho
    lo, hi = -rho, rho
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _segment_area(rho, mid) < area else (lo, mid)
    return rho, half, hi


def place(p, seed, max_tries=200000):
    """Seeded random mixed placement: (pos (N,3), radius (N,), species (N,)), large first."""
    n_small, n_large = particle_counts(p)
    rng = np.random.default_rng(seed)
    rho, half, z_top = placement_region(p)
    radii = np.concatenate([np.full(n_large, p["radius_large"]), np.full(n_small, p["radius_small"])])
    species = np.concatenate([np.full(n_large, LARGE, dtype=np.int8), np.full(n_small, SMALL, dtype=np.int8)])
    cell = 2 * radii.max()
    grid = {}
    pos = np.empty((len(radii), 3))
    for i, r in enumerate(radii):
        for _ in range(max_tries):
            x, y, z = rng.uniform((-rho, -half, -rho), (rho, half, z_top))
            if x * x + z * z > rho * rho:
                continue
            key = (int(math.floor(x / cell)), int(math.floor(y / cell)), int(math.floor(z / cell)))
            if _free(grid, pos, radii, key, x, y, z, r):
                pos[i] = (x, y, z)
                grid.setdefault(key, []).append(i)
                break
        else:
            raise StudyError(f"placement_solid_fraction = {p['placement_solid_fraction']!r}: could not place "
                             f"particle {i} of {len(radii)} without overlap; lower it")
    return pos, radii, species


def _free(grid, pos, radii, key, x, y, z, r):
    kx, ky, kz = key
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            for dz in (-1, 0, 1):
                for j in grid.get((kx + dx, ky + dy, kz + dz), ()):
                    q = pos[j]
                    if (q[0] - x) ** 2 + (q[1] - y) ** 2 + (q[2] - z) ** 2 < (r + radii[j]) ** 2:
                        return False
    return True
