"""Drum geometry (plain numpy)."""
import math

import numpy as np
import pytest

from yade_scripts import drum
from yade_scripts import study


@pytest.mark.parametrize("name", ["paper", "smoke_periodic"])
def test_cylinder_facets_lie_on_the_drum_and_cover_its_length(name):
    _, p, _ = study.load(name)
    tris = drum.cylinder_triangles(p, phase=0.3)
    n, m = p["cylinder_segments"], p["axial_segments"]
    assert tris.shape == (2 * n * m, 3, 3)
    np.testing.assert_allclose(np.hypot(tris[..., 0], tris[..., 2]), p["D"] / 2, rtol=1e-12)
    assert tris[..., 1].min() == pytest.approx(-p["L"] / 2) and tris[..., 1].max() == pytest.approx(p["L"] / 2)
    # the strips tile the polygon's lateral surface exactly
    area = 0.5 * np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1).sum()
    assert area == pytest.approx(n * p["D"] * math.sin(math.pi / n) * p["L"], rel=1e-12)
    # no facet spans more than a quarter of the periodic cell
    assert (np.ptp(tris[..., 1], axis=1) <= p["L"] / m + 1e-12).all()


def test_phase_turns_the_polygon_the_way_the_drum_turns():
    """A rotation by +alpha about +y maps (x, z) to (x cos a + z sin a, -x sin a + z cos a):
    the polar angle atan2(z, x) decreases by alpha, which is what phase = -omega t encodes."""
    _, p, _ = study.load("smoke")
    alpha = 0.2
    a = drum.cylinder_triangles(p, 0.0)[0, 0]
    b = drum.cylinder_triangles(p, -alpha)[0, 0]
    rotated = np.array([a[0] * math.cos(alpha) + a[2] * math.sin(alpha), a[1],
                        -a[0] * math.sin(alpha) + a[2] * math.cos(alpha)])
    np.testing.assert_allclose(b, rotated, atol=1e-15)
