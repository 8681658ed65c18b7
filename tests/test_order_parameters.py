"""Order parameters on synthetic beds with known answers."""
import json
import math
import os
import subprocess

import numpy as np
import pytest

from analysis import order_parameters as op
from synthetic import D, L, half_drum_bed
from conftest import ROOT


def test_hand_counted_two_cells():
    # cell 0: 3 small + 1 large, cell 1: 4 small; global X = (7/8, 1/8)
    cells = np.array([0, 0, 0, 0, 1, 1, 1, 1])
    species = np.array([0, 0, 0, 1, 0, 0, 0, 0])
    s, counts = op.mixing_entropy(cells, species)
    by_hand = 3 * math.log(3 / 4) + 1 * math.log(1 / 4)  # cell 1 is pure: contributes 0
    assert s == pytest.approx(by_hand, rel=1e-12)
    s_mix = op.mixed_entropy(species)
    assert s_mix == pytest.approx(7 * math.log(7 / 8) + math.log(1 / 8), rel=1e-12)
    assert s / s_mix == pytest.approx(0.7463, abs=1e-4)  # -2.2493 / -3.0142


def test_randomly_mixed_bed_matches_the_finite_cell_expectation():
    pos, radius, species = half_drum_bed(45000, seed=1)
    res = op.order_parameters(pos, species, D, L, target=75)
    X = np.bincount(species) / len(species)
    for name, axes, a in (("o", [0, 1, 2], res["a_o"]), ("r", [0, 2], res["a_r"]), ("a", [1], res["a_a"])):
        cell = op._cells(pos, np.array([-D / 2, -L / 2, -D / 2]), a, axes)
        counts = np.bincount(cell)
        expected = op.expected_random_phi(counts[counts > 0], X)
        # the spread of phi over random beds is ~0.002 for ~600 cells of 75 particles
        assert res[f"phi_{name}"] == pytest.approx(expected, abs=0.006), name
        assert 0.95 < expected < 1.0
        assert res[f"mean_per_cell_{name}"] == pytest.approx(75, rel=0.15)


def test_large_particles_at_the_end_walls_give_low_phi_a_only():
    pos, radius, _ = half_drum_bed(45000, seed=2)
    species = (np.abs(pos[:, 1]) > L / 2 - L / 18).astype(int)  # 1/9 of the length, at the walls
    res = op.order_parameters(pos, species, D, L)
    assert res["phi_a"] < 0.05
    assert res["phi_r"] > 0.9
    assert 0.1 < res["phi_o"] < 0.7  # cubes that straddle the band boundary are mixed


def test_large_particles_at_the_periphery_give_low_phi_r_only():
    pos, radius, _ = half_drum_bed(45000, seed=3)
    r = np.hypot(pos[:, 0], pos[:, 2])
    species = (r > np.quantile(r, 8 / 9)).astype(int)
    res = op.order_parameters(pos, species, D, L)
    assert res["phi_r"] < 0.35
    assert res["phi_a"] > 0.9


def test_more_species_and_monodisperse():
    pos, radius, species = half_drum_bed(5000, seed=4)
    three = np.random.default_rng(0).integers(0, 3, len(pos))
    res = op.order_parameters(pos, three, D, L)
    assert 0.9 < res["phi_o"] <= 1.0
    mono = op.order_parameters(pos, np.zeros(len(pos), int), D, L)
    assert all(math.isnan(mono[k]) for k in ("phi_o", "phi_r", "phi_a"))


def test_command_line_prints_one_json_object(tmp_path):
    pos, radius, species = half_drum_bed(3000, seed=5)
    path = tmp_path / "snap_000000.npz"
    np.savez(path, pos=pos, radius=radius, species=species, vel=0 * pos, t=0.0, rev=0.0)
    out = subprocess.run(["/usr/bin/python3", "-m", "analysis.order_parameters", str(path), "--target", "75"],
                         capture_output=True, text=True, cwd=ROOT, check=True)
    res = json.loads(out.stdout)
    assert set(res) == {"phi_o", "phi_r", "phi_a"}
    assert all(0.9 < res[k] <= 1 for k in res)
    np.savez(path, pos=pos, radius=radius, species=0 * species, vel=0 * pos, t=0.0, rev=0.0)
    out = subprocess.run(["/usr/bin/python3", "-m", "analysis.order_parameters", str(path)],
                         capture_output=True, text=True, cwd=ROOT, check=True)
    res = json.loads(out.stdout)
    assert res["phi_o"] is None and "undefined" in res


@pytest.mark.parametrize("name", ["scaled_d100", "periodic"])
def test_settled_random_bed_reads_its_random_phi_a(name):
    """A settled, randomly mixed bed of a real run (end walls, and periodic): phi_a within 0.01 of
    the finite-cell expectation of a random bed with these slabs. With end walls the literal
    grid (slabs from the wall) reads far below it: no large centre fits within R_large of a wall."""
    import json

    s = np.load(os.path.join(ROOT, "results", name, "seed0", "settled.npz"))
    p = json.load(open(os.path.join(ROOT, "results", name, "seed0", "meta.json")))["params"]
    pos, species = s["pos"].copy(), s["species"].astype(int)
    if p["boundary"] == "periodic":
        pos[:, 1] = (pos[:, 1] + p["L"] / 2) % p["L"] - p["L"] / 2
    layer = op.wall_layer_of(p)
    res = op.order_parameters(pos, species, p["D"], p["L"], 75, wall_layer=layer)
    slabs = op.disc_index(pos[:, 1], p["L"], round(p["L"] / res["a_a"]), layer)
    fractions = [np.mean(species == 0), np.mean(species == 1)]
    expected = op.expected_random_phi(np.bincount(slabs), fractions)
    assert abs(res["phi_a"] - expected) < 0.01
    if p["boundary"] == "walls":
        assert layer == p["radius_large"]
        assert res["phi_a_literal"] < expected - 0.02
    else:
        assert layer == 0.0 and res["phi_a_literal"] == res["phi_a"]


@pytest.mark.parametrize("case, words", [
    ("nan", ["NaN or infinite"]), ("inf", ["NaN or infinite"]), ("species", ["species values", "[2]"]),
    ("empty", ["(0, 3)"]), ("truncated", ["cannot read"]), ("nokey", ["cannot read", "species"]),
])
def test_command_line_refuses_bad_snapshots(tmp_path, case, words):
    path = tmp_path / "snap.npz"
    pos = np.random.default_rng(0).uniform(-0.02, 0.02, (50, 3))
    species = np.r_[np.zeros(45, int), np.ones(5, int)]
    if case == "nan":
        pos[3, 1] = np.nan
    if case == "inf":
        pos[7, 0] = np.inf
    if case == "species":
        species[0] = 2
    if case == "empty":
        pos, species = np.zeros((0, 3)), np.zeros(0, int)
    if case == "nokey":
        np.savez(path, pos=pos)
    else:
        np.savez(path, pos=pos, species=species)
    if case == "truncated":
        path.write_bytes(path.read_bytes()[:100])
    proc = subprocess.run(["/usr/bin/python3", "-m", "analysis.order_parameters", str(path)], cwd=ROOT,
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    for w in words:
        assert w in proc.stderr
