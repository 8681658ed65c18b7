"""The drum: facet cylinder along y with flat end walls, turned by a RotationEngine.

Geometry (plain numpy) is separate from the YADE part so it can be checked without YADE.
The cylinder is a polygon of ``cylinder_segments`` sides with its vertices on the circle
of radius D/2, split into ``axial_segments`` rings along y; the end walls are exact planes
(YADE Walls), which a rotation about the axis leaves in place while giving them the
velocity omega x r at every contact point. ``phase`` is the polar angle of the first vertex in the x-z plane
(x = R cos, z = R sin); a rotation by +alpha about +y lowers every polar angle by alpha,
so a drum that has turned for a time t is rebuilt with phase = -omega t.

Body.groupMask bits tell the contact law what a body is (all bodies share bit 0, so all
interact): SMALL_MASK, LARGE_MASK for spheres, CYLINDER_MASK, END_WALL_MASK for facets. The
collider's avoidSelfInteractionMask = CYLINDER_MASK | END_WALL_MASK keeps the facets of
one wall from pairing with each other.
"""
import math

import numpy as np

SHARED_MASK, SMALL_MASK, LARGE_MASK, CYLINDER_MASK, END_WALL_MASK = 1, 2, 4, 8, 16


def cylinder_triangles(p, phase=0.0):
    """Triangles (n, 3, 3) of the cylindrical shell: strips along y, two per polygon side and ring.

    Strips fill their bounding boxes (the collider pairs a sphere with every facet whose box
    it meets, so wide facets cost time); a periodic drum needs axial rings.
    """
    n = p["cylinder_segments"]
    R = p["D"] / 2
    theta = phase + 2 * math.pi * np.arange(n + 1) / n
    ys = np.linspace(-p["L"] / 2, p["L"] / 2, p["axial_segments"] + 1)
    tris = []
    for y0, y1 in zip(ys[:-1], ys[1:]):
        a = np.stack([R * np.cos(theta), np.full(n + 1, y0), R * np.sin(theta)], axis=1)
        b = np.stack([R * np.cos(theta), np.full(n + 1, y1), R * np.sin(theta)], axis=1)
        for k in range(n):
            tris += [(a[k], a[k + 1], b[k + 1]), (a[k], b[k + 1], b[k])]
    return np.array(tris)


def add_drum(p, material, phase=0.0):
    """Add the drum to O.bodies (YADE only): shell facets, and for boundary = 'walls' the two
    end walls as exact planes (YADE Wall bodies on the axis at y = -L/2, +L/2). Returns the ids."""
    from yade import O, utils

    ids = [O.bodies.append(utils.facet([tuple(v) for v in t], material=material, fixed=True, wire=True,
                                       mask=SHARED_MASK | CYLINDER_MASK))
           for t in cylinder_triangles(p, phase)]
    if p["boundary"] == "walls":
        for y in (-p["L"] / 2, p["L"] / 2):
            ids.append(O.bodies.append(utils.wall((0, y, 0), axis=1, material=material,
                                                  mask=SHARED_MASK | END_WALL_MASK)))
    return ids


def set_periodic_cell(p):
    """A periodic cell of length L along y, wide enough in x and z that nothing meets its image."""
    from yade import O, Matrix3

    O.periodic = True
    width = 3 * p["D"]
    O.cell.hSize = Matrix3(width, 0, 0, 0, p["L"], 0, 0, 0, width)
