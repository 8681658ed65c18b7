"""The contact-law plugin against closed-form answers (real YADE, tiny scenes)."""
import numpy as np
import pytest

from conftest import case_result


@pytest.mark.parametrize("pair", ["ss", "sl", "ll", "sw", "lw", "sw_plane", "lw_plane"])
def test_head_on_restitution(pair):
    """e = 0.1 exactly in continuous time; YADE's leapfrog evaluates the dashpot with the velocity
    half a step old, which shifts e by about e |ln e| omega_n dt <= 0.002 for two small spheres."""
    res = case_result("restitution", pair)
    assert res["restitution"] == pytest.approx(0.100, abs=0.002)


@pytest.fixture(scope="module")
def sliding():
    return case_result("sliding")


@pytest.mark.parametrize("case, regime", [
    ("coulomb", "coulomb"), ("viscous", "viscous"), ("rotation_coulomb", "coulomb"),
    ("rotation_viscous", "viscous"), ("moving_wall_viscous", "viscous"), ("moving_wall_coulomb", "coulomb"),
])
def test_sliding_force_follows_the_regime(sliding, case, regime):
    r = sliding[case]
    assert r["regime"] == regime
    assert r["f_n"] == pytest.approx(r["f_n_expected"], rel=1e-9)
    ratio = r["ft_over_mufn"] if regime == "coulomb" else r["ft_over_etat_slip"]
    assert abs(ratio - 1) < 1e-6
    np.testing.assert_allclose(r["f_t"], r["f_t_expected"], rtol=1e-6, atol=1e-15)


def test_sliding_force_opposes_slip_including_rotation(sliding):
    # a sphere spinning about +y on a floor: its contact point moves at
    # u = w x (c - x) = (0, w, 0) x (0, 0, -r) = (-w r, 0, 0), so friction on the sphere points along +x
    assert sliding["rotation_coulomb"]["f_t"][0] > 0
    # a wall moving along -y drags the sphere along -y
    assert sliding["moving_wall_coulomb"]["f_t"][1] < 0


def test_rolling_and_spin_give_no_tangential_force(sliding):
    for case in ("rolling", "spin_no_slip"):
        assert sliding[case]["slip"] < 1e-12
        assert np.linalg.norm(sliding[case]["f_t"]) < 1e-12


def test_frictionless_elastic_gas_conserves_energy():
    res = case_result("gas", "interaction_loop")
    assert res["contacts_seen"] > 100  # the gas really collides
    assert res["drift_relative"] < 1e-3

