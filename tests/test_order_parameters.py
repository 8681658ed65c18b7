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
    slabs = op.disc_index(pos[:, 1], L, round(L / res["a_a"]))
    assert res["phi_a_random"] == pytest.approx(op.expected_random_phi(np.bincount(slabs)[np.bincount(slabs) > 0], X),
                                                rel=1e-12)
    for name in ("o", "r", "a"):
        # the spread of phi over random beds is ~0.002 for ~600 cells of 75 particles
        assert res[f"phi_{name}"] == pytest.approx(res[f"phi_{name}_random"], abs=0.006), name
        assert 0.95 < res[f"phi_{name}_random"] < 1.0
    for name in ("o", "r"):  # the bracketing search meets the target within 5 %
        assert res[f"per_cell_{name}"] == pytest.approx(75, rel=op.TOLERANCE), name


def test_expected_random_phi_by_hand():
    # one cell of 2 particles, X_large = 1/2: E[S] = 2 * 1/2 * (2 ln 1/2) = -2 ln 2 / ... by hand
    # k = 0 or 2 (prob 1/4 each): S = 0; k = 1 (prob 1/2): S = 2 ln(1/2)
    expected = 0.5 * 2 * math.log(0.5) / (2 * math.log(0.5))
    assert op.expected_random_phi([2], [0.5, 0.5]) == pytest.approx(expected, rel=1e-12)
    assert op.expected_random_phi([1, 1, 1], [0.5, 0.5]) == 0.0  # one particle per cell: pure cells


def test_grids_are_sized_per_snapshot():
    # the same bed squeezed radially to 0.7 of its size (twice as dense in x-z): the target needs
    # bars 0.7 times as wide; a grid kept from the loose bed would hold about twice 75
    pos, radius, species = half_drum_bed(20000, seed=7)
    squeezed = pos * [0.7, 1, 0.7]
    loose = op.order_parameters(pos, species, D, L)
    dense = op.order_parameters(squeezed, species, D, L)
    for res in (loose, dense):
        for name in ("o", "r"):
            assert res[f"per_cell_{name}"] == pytest.approx(75, rel=op.TOLERANCE)
    assert dense["a_r"] / loose["a_r"] == pytest.approx(0.7, rel=0.05)
    kept = op.order_parameters(squeezed, species, D, L, sizes=(loose["a_o"], round(L / loose["b_o"]), loose["a_r"],
                                                               loose["a_a"]))
    assert kept["per_cell_r"] > 1.6 * 75


def test_periodic_grids_tile_the_length_exactly():
    """Periodic: a bed moved along y by one box layer (or one slab) and wrapped reads the same."""
    pos, radius, species = half_drum_bed(8000, seed=8)
    geo = op.plain_geometry(D, L, periodic=True)
    res = op.order_parameters(pos, species, D, L, geometry=geo)
    sizes = (res["a_o"], round(L / res["b_o"]), res["a_r"], res["a_a"])
    for step in (res["b_o"], res["a_a"]):
        moved = pos.copy()
        moved[:, 1] = (moved[:, 1] + step + L / 2) % L - L / 2
        again = op.order_parameters(moved, species, D, L, geometry=geo, sizes=sizes)
        if step == res["b_o"]:
            assert again["phi_o"] == pytest.approx(res["phi_o"], abs=1e-9)
        else:
            assert again["phi_a"] == pytest.approx(res["phi_a"], abs=1e-9)
    assert L / res["b_o"] == pytest.approx(round(L / res["b_o"]), abs=1e-9)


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


@pytest.mark.parametrize("name", ["scaled_d100", "periodic", "scaled_d150"])
def test_settled_random_bed_reads_its_random_phi(name):
    """A settled, randomly mixed bed of a real run (end walls, and periodic): each phi within 0.01
    of the finite-cell expectation of a random bed with these cells. With end walls the literal
    grid (slabs from the wall) reads far below it: no large centre fits within R_large of a wall."""
    s = np.load(os.path.join(ROOT, "results", name, "seed0", "settled.npz"))
    p = json.load(open(os.path.join(ROOT, "results", name, "seed0", "meta.json")))["params"]
    pos, species = s["pos"], s["species"].astype(int)
    geo = op.geometry_of(p)
    res = op.order_parameters(pos, species, p["D"], p["L"], 75, geometry=geo)
    slabs = op.disc_index(op.accessible_positions(pos, geo)[:, 1] if p["boundary"] == "periodic" else pos[:, 1],
                          p["L"], round((p["L"] - 2 * geo.end_layer) / res["a_a"]), geo.end_layer)
    fractions = [np.mean(species == 0), np.mean(species == 1)]
    assert res["phi_a_random"] == pytest.approx(op.expected_random_phi(np.bincount(slabs), fractions), rel=1e-12)
    for phi in op.PHIS:
        assert abs(res[phi] - res[f"{phi}_random"]) < 0.01, phi
    for kind in ("o", "r"):
        assert res[f"per_cell_{kind}"] == pytest.approx(75, rel=op.TOLERANCE)
    if p["boundary"] == "walls":
        assert geo.end_layer == p["radius_large"]
        assert res["phi_a_literal"] < res["phi_a_random"] - 0.02
    else:
        assert geo.end_layer == 0.0 and res["phi_a_literal"] == pytest.approx(res["phi_a"], abs=1e-12)


def test_wall_layers_are_merged_not_dropped():
    """Every particle is counted once, the clamped centres stay inside the reachable region."""
    s = np.load(os.path.join(ROOT, "results", "scaled_d100", "seed0", "settled.npz"))
    p = json.load(open(os.path.join(ROOT, "results", "scaled_d100", "seed0", "meta.json")))["params"]
    geo = op.geometry_of(p)
    q = op.accessible_positions(s["pos"], geo)
    assert len(q) == len(s["pos"])
    assert np.hypot(q[:, 0], q[:, 2]).max() <= geo.shell_radius - geo.shell_layer + 1e-12
    assert np.abs(q[:, 1]).max() <= p["L"] / 2 - p["radius_large"] + 1e-12
    res = op.order_parameters(s["pos"], s["species"], p["D"], p["L"], 75, geometry=geo)
    assert res["filled_a"] * res["per_cell_a"] == pytest.approx(len(q))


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


def test_last_revolution_summary_on_a_known_table():
    import pandas as pd

    rev = np.arange(0, 41) / 8  # 0 ... 5 rev, 8 snapshots per revolution
    table = pd.DataFrame({"rev": rev, "phi_o": 0.9, "phi_r": np.where(rev >= 4, 0.5 + 0.1 * (rev - 4), 0.0),
                          "phi_a": 0.7, "phi_a_random": 0.98, "phi_a_literal": 0.6})
    out = op.last_revolution_summary(table)
    assert (out["from_rev"], out["to_rev"], out["snapshots"]) == (4.0, 5.0, 9)
    assert out["phi_r"]["mean"] == pytest.approx(0.55)  # 0.5 ... 0.6 evenly: the snapshots before rev 4 are out
    assert out["phi_r"]["std"] == pytest.approx(np.std(0.5 + 0.1 * np.arange(9) / 8, ddof=1))
    assert out["phi_o"]["std"] < 1e-12 and "random_mean" not in out["phi_o"]
    assert out["phi_a"]["random_mean"] == 0.98 and out["phi_a"]["literal_mean"] == 0.6
