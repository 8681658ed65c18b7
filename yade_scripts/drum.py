"""The drum: facet cylinder along y with flat end walls, turned by a RotationEngine.

Geometry (plain numpy) is separate from the YADE part so it can be checked without YADE.
The cylinder is a polygon of ``cylinder_segments`` sides with its vertices on the circle
of radius D/2, split into ``axial_segments`` rings along y; each end wall is a fan of
triangles from the axis. ``phase`` is the polar angle of the first vertex in the x-z plane
(x = R cos, z = R sin); a rotation by +alpha about +y lowers every polar angle by alpha,
so a drum that has turned for a time t is rebuilt with phase = -omega t.

Body.groupMask bits tell the contact law what a body is (all bodies share bit 0, so all
interact): SMALL_MASK, LARGE_MASK for spheres, CYLINDER_MASK, END_WALL_MASK for facets.
"""
import math

import numpy as np

SHARED_MASK, SMALL_MASK, LARGE_MASK, CYLINDER_MASK, END_WALL_MASK = 1, 2, 4, 8, 16


def drum_triangles(p, phase=0.0):
    """(cylinder triangles (n,3,3), end-wall triangles (m,3,3)) for a resolved study."""
    n = p["cylinder_segments"]
    R = p["D"] / 2
    theta = phase + 2 * math.pi * np.arange(n + 1) / n
    ys = np.linspace(-p["L"] / 2, p["L"] / 2, p["axial_segments"] + 1)
    ring = lambda y: np.stack([R * np.cos(theta), np.full(n + 1, y), R * np.sin(theta)], axis=1)
    cyl = []
    for y0, y1 in zip(ys[:-1], ys[1:]):
        a, b = ring(y0), ring(y1)
        for k in range(n):
            cyl.append((a[k], a[k + 1], b[k + 1]))
            cyl.append((a[k], b[k + 1], b[k]))
    ends = []
    if p["boundary"] == "walls":
        for y in (-p["L"] / 2, p["L"] / 2):
            c, r = np.array([0.0, y, 0.0]), ring(y)
            ends += [(c, r[k], r[k + 1]) for k in range(n)]
    return np.array(cyl), np.array(ends).reshape(-1, 3, 3)


def add_drum(p, material, phase=0.0):
    """Add the drum's facets to O.bodies; returns their ids (YADE only)."""
    from yade import O, utils

    cyl, ends = drum_triangles(p, phase)
    ids = []
    for tris, mask in ((cyl, CYLINDER_MASK), (ends, END_WALL_MASK)):
        for t in tris:
            ids.append(O.bodies.append(utils.facet([tuple(v) for v in t], material=material, fixed=True,
                                                   wire=True, mask=SHARED_MASK | mask)))
    return ids


def set_periodic_cell(p):
    """A periodic cell of length L along y, wide enough in x and z that nothing meets its image."""
    from yade import O, Matrix3

    O.periodic = True
    width = 3 * p["D"]
    O.cell.hSize = Matrix3(width, 0, 0, 0, p["L"], 0, 0, 0, width)
