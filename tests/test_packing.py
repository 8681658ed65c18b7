"""Particle counts, fill fraction and the seeded random placement."""
import math

import numpy as np
import pytest

from yade_scripts import packing
from yade_scripts import study


def test_paper_counts_fill_a_quarter_of_the_drum_at_dense_packing():
    _, p, _ = study.load("paper")
    n_small, n_large = packing.particle_counts(p)
    assert n_small == 8 * n_large
    solid = 4 / 3 * math.pi * (n_small * 0.002 ** 3 + n_large * 0.004 ** 3)
    fill = solid / p["dense_packing_fraction"] / (math.pi * 0.15 ** 2 * 0.22)
    # rounding to whole units of 9 particles changes the volume by at most half a unit
    unit = 4 / 3 * math.pi * (8 * 0.002 ** 3 + 0.004 ** 3)
    assert abs(fill - 0.25) <= 0.5 * unit / 0.64 / (math.pi * 0.15 ** 2 * 0.22) + 1e-12
    assert 40000 < n_small + n_large < 45000


def test_monodisperse_counts_keep_the_bed_volume():
    _, mono, _ = study.load("mono_small")
    _, bi, _ = study.load("scaled_d100")
    n_small, n_large = packing.particle_counts(mono)
    assert n_large == 0
    v_bi = 4 / 3 * math.pi * sum(n * r ** 3 for n, r in zip(packing.particle_counts(bi), (0.002, 0.004)))
    assert n_small * 4 / 3 * math.pi * 0.002 ** 3 == pytest.approx(v_bi, rel=0.01)


def test_placement_is_seeded_inside_the_drum_and_free_of_overlaps():
    _, p, _ = study.load("smoke")
    pos, r, sp = packing.place(p, 7)
    pos2, _, _ = packing.place(p, 7)
    pos3, _, _ = packing.place(p, 8)
    assert np.array_equal(pos, pos2)
    assert not np.allclose(pos, pos3)
    assert np.all(np.hypot(pos[:, 0], pos[:, 2]) + r <= p["D"] / 2)
    assert np.all(np.abs(pos[:, 1]) + r <= p["L"] / 2)
    d = np.linalg.norm(pos[:, None] - pos[None], axis=2) - (r[:, None] + r[None])
    np.fill_diagonal(d, 1)
    assert d.min() > 0
    assert (sp == 1).sum() * 8 == (sp == 0).sum()


def test_placement_mixes_the_species_randomly():
    """The fraction of large particles in the upper and lower halves of the placement is the same
    within four binomial standard deviations."""
    _, p, _ = study.load("scaled_d100")
    pos, r, sp = packing.place(p, 1)
    for axis in (1, 2):
        upper = pos[:, axis] > np.median(pos[:, axis])
        x_up, x_lo = sp[upper].mean(), sp[~upper].mean()
        x = sp.mean()
        sigma = math.sqrt(x * (1 - x) / upper.sum() * 2)
        assert abs(x_up - x_lo) < 4 * sigma
