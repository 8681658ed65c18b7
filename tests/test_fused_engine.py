"""The fused DrumContactEngine: the same law as YADE's InteractionLoop chain, one contact per
strip of the shell, forces continuous across the polygon's kinks, energy conserved.

Real YADE, tiny scenes (tests/yade_cases.py); the expectations are computed here in numpy,
independently of the engine's own geometry code.
"""
import math

import numpy as np
import pytest

from conftest import case_result


@pytest.mark.parametrize("name, masses", [("scaled_d100", "per_species"), ("periodic", "per_species"),
                                          ("periodic", "unequal")])
def test_same_forces_as_the_interaction_loop_on_a_dense_turning_bed(name, masses):
    """Sphere pairs and end walls (periodic: minimum image along y) on the committed
    checkpoint of a run: every sphere's force and torque within 1e-10 of YADE's functors. The
    pair kernel has a version for each kind of scene (periodic or not, one mass per species or
    not); "unequal" makes every third sphere heavier, so that eta_n comes from each pair's masses."""
    res = case_result("equivalence", name, masses)
    assert res["n"] > 1000
    assert res["force_rel"] < 1e-10 and res["torque_rel"] < 1e-10
    assert res["per_sphere_force_rel"] < 1e-10
    for key, value in res["energy_loop"].items():
        assert res["energy_fused"][key] == pytest.approx(value, rel=1e-9, abs=1e-18), key
    if name != "periodic":  # the end walls' part of the wall classes, booked by both engines
        for key in ("diss_normal_sw_end", "diss_normal_lw_end"):
            assert 0 < res["energy_loop"][key] <= res["energy_loop"][key.replace("_end", "")]


def test_facet_triangles_shell_is_the_interaction_loops_facets():
    """fused_shell = 'facet_triangles' on the committed dense bed with the whole drum: the same
    shell contacts as YADE's facets (seam and kink doubles included), forces to 1e-10 with the
    drum at rest; turning, within eta_t omega^2 R dt per contact (YADE moves facets with chord
    velocities). The strips differ, by their fewer contacts."""
    res = case_result("facet_equivalence", "scaled_d100")
    rest, turning = res["cases"]["at_rest"], res["cases"]["turning"]
    for case in (rest, turning):
        counts = case["shell_contacts"]
        assert counts["fused_facet_triangles"] == counts["interaction_loop"] > counts["fused_strips"] > 100
        assert case["strips_force_rel"] > 0.1
    assert rest["force_rel"] < 1e-10 and rest["torque_rel"] < 1e-10
    assert 0 < turning["force_abs_max"] < 3 * res["wall_velocity_bound"]  # at most three shell contacts per sphere


def _law(p, overlap, normal, u, mass):
    """Eqs. (1)-(3) for a sphere (body 2) against a wall (body 1): force on the sphere."""
    ln_e = math.log(p["restitution"])
    eta_n = -2 * ln_e * math.sqrt(mass * p["kn"]) / math.sqrt(math.pi ** 2 + ln_e ** 2)
    u_n = float(normal @ u)
    u_t = u - u_n * normal
    slip = float(np.linalg.norm(u_t))
    f_n = p["kn"] * overlap - eta_n * u_n
    f_t = min(p["eta_t"] * slip, p["mu"] * abs(f_n))
    F = f_n * normal - (f_t / slip * u_t if slip > 0 else 0)
    return F, eta_n * u_n ** 2, f_t * slip


def expected_wall_contacts(p, angle, x, r, v, w):
    """Force, torque and energy rates of a single sphere against the shell (every rectangular strip,
    closest point, edges included; a vertex reached by both its strips counts once) and the end walls."""
    R, n, L, omega = p["D"] / 2, p["cylinder_segments"], p["L"], p["omega"]
    beta = 2 * math.pi / n
    mass = p["density"] * 4 / 3 * math.pi * r ** 3
    spin = np.array([0.0, omega, 0.0])
    vert = [np.array([R * math.cos(angle + k * beta), R * math.sin(angle + k * beta)]) for k in range(n + 1)]
    side = float(np.linalg.norm(vert[1] - vert[0]))
    F, T = np.zeros(3), np.zeros(3)
    rates = {"diss_normal": 0.0, "diss_tangential": 0.0, "work_cyl": 0.0, "work_end": 0.0,
             "diss_normal_end": 0.0, "diss_tangential_end": 0.0}
    contacts = {"cyl": 0, "end": 0}

    def contact(overlap, normal, c, wall_point, kind):
        u_wall = np.cross(spin, c - wall_point)
        u = v + np.cross(w, c - x) - u_wall
        f, dn, dt_ = _law(p, overlap, normal, u, mass)
        F[:] += f
        T[:] += np.cross(c - x, f)
        rates["diss_normal"] += dn
        rates["diss_tangential"] += dt_
        rates["work_" + kind] += float(f @ u_wall)
        if kind == "end":
            rates["diss_normal_end"] += dn
            rates["diss_tangential_end"] += dt_
        contacts[kind] += 1

    p2 = np.array([x[0], x[2]])
    for k in range(n):
        a, t = vert[k], (vert[k + 1] - vert[k]) / side
        s = float((p2 - a) @ t)
        if s <= 0:
            prev_a, prev_t = vert[k - 1 if k else n - 1], (vert[k if k else n] - vert[k - 1 if k else n - 1]) / side
            if float((p2 - prev_a) @ prev_t) >= side:
                continue
        q2 = a + min(side, max(0.0, s)) * t
        closest = np.array([q2[0], min(L / 2, max(-L / 2, x[1])), q2[1]])
        d = x - closest
        dist = float(np.linalg.norm(d))
        if dist < r:
            normal = d / dist
            overlap = r - dist
            contact(overlap, normal, x - (r - overlap / 2) * normal, np.zeros(3), "cyl")
    for yw in (-L / 2, L / 2):
        dist = x[1] - yw
        if abs(dist) < r:
            c = np.array([x[0], yw, x[2]])
            contact(r - abs(dist), np.array([0.0, 1.0 if dist > 0 else -1.0, 0.0]), c, np.array([0.0, yw, 0.0]), "end")
    return F, T, rates, contacts


@pytest.fixture(scope="module")
def shell():
    return case_result("shell")


@pytest.mark.parametrize("case", ["strip_middle_small_at_rest", "strip_middle_large_sliding", "near_diagonal_small",
                                  "kink_small", "kink_large_spinning", "end_wall_small", "end_and_shell_large"])
def test_single_sphere_against_the_turning_walls(shell, case):
    """Force, torque, booked dissipation and wall work of one step, against the closed form with
    the wall's velocity omega x c at the contact point (the drum turned 1234 steps)."""
    p, c = shell["params"], shell["cases"][case]
    x, v, w = (np.array(c[k], float) for k in ("pos", "vel", "ang_vel"))
    F, T, rates, contacts = expected_wall_contacts(p, shell["polygon_angle"], x, c["radius"], v, w)
    assert sum(contacts.values()) >= 1, "the case must touch a wall"
    np.testing.assert_allclose(c["force"], F, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(c["torque"], T, rtol=1e-9, atol=1e-18)
    species = ("small", "large")[c["species"]]
    cls = ("sw", "lw")[c["species"]]
    dt = p["dt"]
    e = c["energy"]
    assert e.get(f"diss_normal_{cls}", 0.0) == pytest.approx(rates["diss_normal"] * dt, rel=1e-9, abs=1e-22)
    assert e.get(f"diss_tangential_{cls}", 0.0) == pytest.approx(rates["diss_tangential"] * dt, rel=1e-9, abs=1e-22)
    assert e.get(f"work_cyl_{species}", 0.0) == pytest.approx(rates["work_cyl"] * dt, rel=1e-9, abs=1e-22)
    assert e.get(f"work_end_{species}", 0.0) == pytest.approx(rates["work_end"] * dt, rel=1e-9, abs=1e-22)
    # the end walls' part of the class, booked once more (the cylinder's part is the rest)
    for kind in ("normal", "tangential"):
        assert e.get(f"diss_{kind}_{cls}_end", 0.0) == pytest.approx(rates[f"diss_{kind}_end"] * dt, rel=1e-9, abs=1e-22)
    other = ("large", "small")[c["species"]]
    assert e.get(f"work_cyl_{other}", 0.0) == 0.0 and e.get(f"work_end_{other}", 0.0) == 0.0
    other_cls = ("lw", "sw")[c["species"]]
    assert all(e.get(f"diss_{kind}_{other_cls}{part}", 0.0) == 0.0 for kind in ("normal", "tangential")
               for part in ("", "_end"))
    # contact counts: small/large with the cylinder, small/large with the end walls
    counts = c["counts"]
    assert counts[3 + c["species"]] == contacts["cyl"] and counts[5 + c["species"]] == contacts["end"]
    assert c["on_walls"][c["species"]] == (1 if contacts["cyl"] else 0)


def test_sliding_sphere_is_dragged_by_the_turning_wall(shell):
    """A sphere at rest on a turning strip: friction pulls it along the wall's motion
    (omega y x c), and the wall does positive work on it."""
    p, c = shell["params"], shell["cases"]["strip_middle_small_at_rest"]
    x = np.array(c["pos"])
    wall_velocity = np.cross([0, p["omega"], 0], x)
    radial = np.array([x[0], 0, x[2]]) / math.hypot(x[0], x[2])
    tangential_force = np.array(c["force"]) - (np.array(c["force"]) @ radial) * radial
    assert tangential_force @ wall_velocity > 0
    assert c["energy"]["work_cyl_small"] > 0


def test_one_contact_across_a_strip_diagonal():
    """At constant depth below a strip, a sphere crossing the seam of its two triangles keeps one
    contact and the force k_n depth; YADE's facets give it two contacts (twice the force)."""
    res = case_result("seam")
    fused, loop = res["rows"]["fused"], res["rows"]["interaction_loop"]
    assert all(r["contacts"] == 1 for r in fused)
    np.testing.assert_allclose([r["force"] for r in fused], res["expected_force"], rtol=1e-9)
    assert max(r["contacts"] for r in loop) >= 2  # the artefact the fused engine removes
    assert max(r["force"] for r in loop) > 1.5 * res["expected_force"]


def test_force_continuous_across_a_kink():
    """Along the inner parallel of the polygon at constant depth, across a vertex: the sphere
    touches both strips near the corner, and the force changes no faster than k_n times the
    path length (it would jump by k_n depth if a contact appeared or vanished abruptly)."""
    res = case_result("kink")
    F = np.array(res["forces"])
    jumps = np.linalg.norm(np.diff(F, axis=0), axis=1)
    assert jumps.max() < 2 * res["kn"] * res["step_m"]
    assert jumps.max() < 0.5 * res["kn"] * res["depth"]
    assert max(res["contacts"]) == 2 and res["contacts"][0] == 1 and res["contacts"][-1] == 1
    # at the start and the end a single strip at depth: k_n depth
    assert np.linalg.norm(F[0]) == pytest.approx(res["kn"] * res["depth"], rel=1e-9)
    assert np.linalg.norm(F[-1]) == pytest.approx(res["kn"] * res["depth"], rel=1e-9)


def test_a_sphere_circling_the_shell_keeps_its_contacts_without_list_builds():
    """The engine follows a sphere's sector of the polygon from step to step by itself (not only
    at list builds): bouncing round the shell for more than a turn with the list built once, the
    sphere stays inside (overlap ~ v_n sqrt(m / k_n) ~ 0.1 mm, well below its radius) and, the
    contacts being elastic and frictionless, keeps its energy (kinetic + elastic)."""
    r = case_result("orbit")
    assert r["rebuilds"] == 1
    assert r["travelled_rad"] > 2 * math.pi
    assert r["rho_max"] < r["inradius"] - r["radius"] + 0.5e-3
    # the kinetic energy is of the half-step velocity and the elastic one of the step's overlap:
    # they differ by ~ omega_n dt (6e-3) times the elastic share (up to ~6 % in a bounce)
    assert r["energy_end"] == pytest.approx(r["energy_start"], rel=1e-3)


def test_frictionless_elastic_gas_conserves_energy_in_the_fused_drum():
    res = case_result("gas", "fused")
    assert res["contacts_seen"] > 100
    # leapfrog energy (half-step velocities) wobbles by ~3e-4 in collisions; a shell whose force
    # jumped at the kinks or seams drifts by 3e-3 to 2e-2 (measured when edge contacts were dropped)
    assert res["drift_relative"] < 5e-4


def test_own_leapfrog_is_newtons():
    """With integrate=True the engine updates the spheres itself (the chain has no Newton):
    2000 steps of a turning bed give the trajectory of YADE's Newton, to the bit. The engine also
    turns the facets: their vertices are those of the drum built at the angle it has turned, and
    the walls' velocities those a RotationEngine gives them (the chain's is dead)."""
    res = case_result("integrator")
    assert res["steps"] == 2000 and res["facet_vertex_max_diff_m"] < 1e-13
    assert res["facet_turn_m"] > 1e-3  # they did turn
    # (x turned by omega dt - x) / dt: round-off ~1e-17 m / dt ~ 1e-11 m/s; velocities left from
    # the start of the run would be off by the 2000 steps' turn, ~0.016 * omega R ~ 1e-3 m/s
    assert res["rotation_engine_dead"]
    assert res["wall_vel_max_diff"] < 1e-9 * res["wall_speed"] and res["wall_ang_vel_max_diff"] == 0.0
    assert res["vel_scale"] > 0.01 and res["ang_vel_scale"] > 1  # the bed really moves
    assert res["pos_max_diff_m"] == 0.0 and res["vel_max_diff"] == 0.0 and res["ang_vel_max_diff"] == 0.0


def test_two_threads_find_the_same_contacts_as_one():
    """The committed dense bed of scaled_d100 in the whole turning drum, one step on one and on two
    threads: the list build (each thread a range of spheres, the lists laid end to end) gives the
    same list, the shell (each thread a range of the spheres near it) and the pairs the same
    contacts and spheres on walls, every sphere the same force and torque but for the order its
    thread buffers are summed in (a few ulps), the energies likewise."""
    one, two = (case_result("thread_split", "scaled_d100", threads=k) for k in (1, 2))
    assert (one["threads"], two["threads"]) == (1, 2)
    assert two["list_entries"] == one["list_entries"] > 1000 and two["rebuilds"] == one["rebuilds"] == 1
    assert two["contact_counts"] == one["contact_counts"] and min(one["contact_counts"]) > 0
    assert two["spheres_on_walls"] == one["spheres_on_walls"]
    for key in ("f", "t"):
        a, b = np.array(one[key]), np.array(two[key])
        assert np.abs(a - b).max() <= 1e-12 * np.abs(a).max(), key
    for key, value in one["energy"].items():
        assert two["energy"][key] == pytest.approx(value, rel=1e-12, abs=1e-30), key


def test_pair_kernel_books_exactly_the_pairs_that_touch():
    """Pairs in the Verlet list at gaps of -10 um, -1 nm, +1 nm, +10 um and +0.5 mm (ss, sl, ll),
    approaching: the branch-free compaction of the pair kernel must count, force and book the
    two overlapping pairs of each class and nothing of the three that do not touch. Elastic
    energy and normal dissipation against the closed forms k_n delta^2 / 2 and eta_n u_n^2 dt
    (a non-touching pair booked would add its negative overlap's square and its damping)."""
    res = case_result("list_margin")
    pairs, forces, torques = res["pairs"], np.array(res["forces"]), np.array(res["torques"])
    assert res["list_entries"] == len(pairs)  # every pair in the list, no pair across pairs
    kn, dt, e = res["kn"], res["dt"], res["restitution"]
    ln_e = math.log(e)
    elastic, diss = 0.0, [0.0, 0.0, 0.0]
    for k, pair in enumerate(pairs):
        f = forces[2 * k: 2 * k + 2]
        if pair["gap"] < 0:
            assert np.linalg.norm(f[0]) > 0, pair
            np.testing.assert_array_equal(f[0], -f[1])
            delta = -pair["gap"]
            m1, m2 = (res["density"] * 4 / 3 * math.pi * r ** 3 for r in (pair["r1"], pair["r2"]))
            eta_n = -2 * ln_e * math.sqrt(m1 * m2 / (m1 + m2) * kn) / math.sqrt(math.pi ** 2 + ln_e ** 2)
            elastic += 0.5 * kn * delta ** 2
            diss[pair["cls"]] += eta_n * (2 * res["speed"]) ** 2 * dt
        else:
            assert not f.any() and not torques[2 * k: 2 * k + 2].any(), pair
    touching = [sum(1 for q in pairs if q["cls"] == c and q["gap"] < 0) for c in range(3)]
    assert res["counts"][:3] == touching == [2, 2, 2]
    assert res["energy"]["elastic"] == pytest.approx(elastic, rel=1e-9)
    for c, name in enumerate(("ss", "sl", "ll")):
        # u_n of the step: the approach speed, less what one step of the spring changed (< 1e-3 of it)
        assert res["energy"][f"diss_normal_{name}"] == pytest.approx(diss[c], rel=2e-3), name
