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


@pytest.fixture(scope="module")
def sliding_other_eta_t():
    """eta_t = 0.37 kg/s: with the paper's 1.0, eta_t and eta_t^2 are the same number."""
    return case_result("sliding", "0.37")


REGIMES = [
    ("coulomb", "coulomb"), ("viscous", "viscous"), ("rotation_coulomb", "coulomb"),
    ("rotation_viscous", "viscous"), ("moving_wall_viscous", "viscous"), ("moving_wall_coulomb", "coulomb"),
    ("turning_wall_viscous", "viscous"), ("turning_wall_coulomb", "coulomb"),
    ("switch_viscous", "viscous"), ("switch_coulomb", "coulomb"),  # 1 % on either side of eta_t |u_t| = mu |f_n|
]


@pytest.mark.parametrize("case, regime", REGIMES)
def test_sliding_force_follows_the_regime_at_another_eta_t(sliding_other_eta_t, case, regime):
    test_sliding_force_follows_the_regime(sliding_other_eta_t, case, regime)


@pytest.mark.parametrize("case, regime", REGIMES)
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
    # a wall turning about +z through its centre (> 0.1 m from the sphere) moves under the sphere at
    # omega x (c - centre): that term of the wall's velocity drags the sphere along it, and in the
    # viscous regime |f_t| = eta_t |v_wall|
    for case, spin in (("turning_wall_viscous", 3e-5), ("turning_wall_coulomb", 0.7)):
        r = sliding[case]
        v_wall, f_t = np.array(r["v_wall"]), np.array(r["f_t"])
        assert np.linalg.norm(v_wall) > 0.1 * spin
        assert f_t @ v_wall / (np.linalg.norm(f_t) * np.linalg.norm(v_wall)) > 1 - 1e-9
    assert np.linalg.norm(sliding["turning_wall_viscous"]["f_t"]) == pytest.approx(
        1.0 * np.linalg.norm(sliding["turning_wall_viscous"]["v_wall"]), rel=1e-6)


def test_rolling_and_spin_give_no_tangential_force(sliding):
    for case in ("rolling", "spin_no_slip"):
        assert sliding[case]["slip"] < 1e-12
        assert np.linalg.norm(sliding[case]["f_t"]) < 1e-12


def test_frictionless_elastic_gas_conserves_energy():
    res = case_result("gas", "interaction_loop")
    assert res["contacts_seen"] > 100  # the gas really collides
    assert res["drift_relative"] < 1e-3



@pytest.mark.parametrize("engine", ["fused", "interaction_loop"])
@pytest.mark.parametrize("pair", ["ss", "sl", "ll"])
def test_a_collision_books_only_its_own_class(pair, engine):
    """Two spheres meet in a drum at rest: all the kinetic energy lost is booked under their own
    class (normal only when head-on, normal and tangential when oblique), nothing under any other
    class, wall or work. Tolerance: the leapfrog evaluates the dashpot half a step late, an error of
    order omega_n dt = 0.0065 (two small spheres) of the energy lost; 0.015 allows twice that."""
    import math

    res = case_result("collision", pair, engine)
    assert res["engine"] == {"fused": "DrumContactEngine", "interaction_loop": "InsertionSortCollider"}[engine]
    for kind in ("head_on", "oblique"):
        e, lost = res[kind]["energy"], res[kind]["kinetic_lost"]
        assert 0.1 * res[kind]["kinetic_before"] < lost < res[kind]["kinetic_before"]  # e = 0.1: much is lost
        normal, tangential = e[f"diss_normal_{pair}"], e[f"diss_tangential_{pair}"]
        assert normal + tangential == pytest.approx(lost, rel=0.015)
        others = {k: v for k, v in e.items() if k not in (f"diss_normal_{pair}", f"diss_tangential_{pair}")}
        assert all(v == 0.0 for v in others.values()), others
        if kind == "head_on":
            assert tangential < 1e-20 * normal + 1e-30
        else:  # the offset makes them slip
            assert 0.03 * lost < tangential < 0.5 * lost
    assert math.isfinite(res["oblique"]["kinetic_lost"])
