"""Small YADE scenes with known answers, run by tests/test_contact_law.py.

    yade_scripts/yade -n -x tests/yade_cases.py CASE [options]

Each case prints one line 'RESULT {json}' with what it measured. Cases:
  restitution PAIR   head-on collision of ss, sl, ll, sw/lw (against a facet), sw_plane/lw_plane (a Wall)
  sliding            sphere resting on a facet with imposed slip: forces of one step vs the formulas
  gas                frictionless elastic gas in the closed smoke drum: energy drift
"""
import json
import math
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(sys.argv[0])))
sys.path.insert(0, os.path.join(ROOT, "yade_scripts"))

import numpy as np  # noqa: E402
from yade import O, utils, Vector3, FrictMat  # noqa: E402

import drum  # noqa: E402
import packing  # noqa: E402
import recorders  # noqa: E402
import scene  # noqa: E402
import study  # noqa: E402

PAPER = study.load("paper")[1]


def result(**values):
    print("RESULT " + json.dumps(values), flush=True)


def empty_scene(p):
    O.reset()
    O.materials.append(FrictMat(density=p["density"], frictionAngle=math.atan(p["mu"]), young=1.0))
    scene.install_engines(p)


def big_facet(z=0.0, mask=drum.SHARED_MASK | drum.CYLINDER_MASK):
    return O.bodies.append(utils.facet([(-1, -1, z), (2, -1, z), (-1, 2, z)], material=O.materials[0],
                                       fixed=True, mask=mask))


def restitution(pair, speed=0.5):
    p = dict(PAPER, gravity=0.0)
    empty_scene(p)
    rs, rl = p["radius_small"], p["radius_large"]
    (r1, s1), (r2, s2) = {"ss": ((rs, 0), (rs, 0)), "sl": ((rs, 0), (rl, 1)), "ll": ((rl, 1), (rl, 1)),
                          "sw": ((None, None), (rs, 0)), "lw": ((None, None), (rl, 1)),
                          "sw_plane": ((None, None), (rs, 0)), "lw_plane": ((None, None), (rl, 1))}[pair]
    gap = 1e-4
    if r1 is None and pair.endswith("_plane"):  # an end wall: a YADE Wall (exact plane)
        O.bodies.append(utils.wall((0, 0, 0), axis=2, material=O.materials[0],
                                   mask=drum.SHARED_MASK | drum.END_WALL_MASK))
        ids = scene.add_spheres([(0, 0, r2 + gap)], np.array([r2]), [s2], vel=[(0, 0, -speed)])
        before = -speed
    elif r1 is None:
        big_facet()
        ids = scene.add_spheres([(0, 0, r2 + gap)], np.array([r2]), [s2], vel=[(0, 0, -speed)])
        before = -speed
    else:
        ids = scene.add_spheres([(0, 0, 0), (0, 0, r1 + r2 + gap)], np.array([r1, r2]), [s1, s2],
                                vel=[(0, 0, speed / 2), (0, 0, -speed / 2)])
        before = -speed
    touched = False
    for _ in range(200000):
        O.step()
        n = O.interactions.countReal()
        touched = touched or n > 0
        if touched and n == 0:
            break
    v = [O.bodies[i].state.vel[2] for i in ids]
    after = v[0] if r1 is None else v[1] - v[0]
    result(pair=pair, restitution=-after / before, expected=p["restitution"], steps=O.iter)


def sliding():
    """One step of a sphere on a facet; the forces the law applied vs eqs. (1)-(3) evaluated here."""
    p = dict(PAPER)
    cases = {
        "coulomb": dict(v=(0.3, 0.0, 0.0), w=(0, 0, 0), wall=(0, 0, 0)),
        "viscous": dict(v=(2e-5, 0.0, 0.0), w=(0, 0, 0), wall=(0, 0, 0)),
        "rotation_coulomb": dict(v=(0, 0, 0), w=(0, 100.0, 0), wall=(0, 0, 0)),
        "spin_no_slip": dict(v=(0, 0, 0), w=(0, 0, 50.0), wall=(0, 0, 0)),
        "rotation_viscous": dict(v=(0, 0, 0), w=(0.0, 0.004, 0.0), wall=(0, 0, 0)),
        "rolling": dict(v=(0.01, 0, 0), w=None, wall=(0, 0, 0)),
        "moving_wall_viscous": dict(v=(0, 0, 0), w=(0, 0, 0), wall=(1e-5, 2e-5, 0.0)),
        "moving_wall_coulomb": dict(v=(0, 0, 0), w=(0, 0, 0), wall=(0.0, -0.2, 0.0)),
    }
    out = {}
    for name, c in cases.items():
        empty_scene(p)
        r = p["radius_large"]
        m = p["density"] * 4 / 3 * math.pi * r ** 3
        overlap = m * p["gravity"] / p["kn"]
        wall = big_facet()
        O.bodies[wall].state.vel = Vector3(*c["wall"])
        w = c["w"]
        if w is None:  # rolling without slip: u = v + w x (c - x) = 0, the contact point halfway into the overlap
            lever = r - overlap / 2
            w = (0.0, c["v"][0] / lever, 0.0)
        ids = scene.add_spheres([(0, 0, r - overlap)], np.array([r]), [1], vel=[c["v"]], ang_vel=[w])
        s = O.bodies[ids[0]].state
        x, v, om = np.array(s.pos), np.array(s.vel), np.array(s.angVel)
        v_wall = np.array(c["wall"])
        O.step()
        inter = O.interactions[wall, ids[0]]
        g, ph = inter.geom, inter.phys
        n = np.array(g.normal)          # from the facet (body 1) to the sphere (body 2)
        cp = np.array(g.contactPoint)
        u = (v + np.cross(om, cp - x)) - v_wall
        u_n = float(n @ u)
        u_t = u - u_n * n
        f_n = p["kn"] * g.penetrationDepth - ph.etaN * u_n
        slip = float(np.linalg.norm(u_t))
        f_t_mag = min(p["eta_t"] * slip, p["mu"] * abs(f_n))
        expected_ft = -f_t_mag * u_t / slip if slip > 0 else np.zeros(3)
        got_ft = np.array(ph.shearForce)
        got_fn = float(np.array(ph.normalForce) @ n)
        out[name] = {
            "regime": "coulomb" if p["mu"] * abs(f_n) < p["eta_t"] * slip else "viscous",
            "f_n": got_fn, "f_n_expected": f_n,
            "f_t": got_ft.tolist(), "f_t_expected": expected_ft.tolist(),
            "ft_over_mufn": float(np.linalg.norm(got_ft)) / (p["mu"] * abs(f_n)),
            "ft_over_etat_slip": float(np.linalg.norm(got_ft)) / (p["eta_t"] * slip) if slip > 0 else None,
            "slip": slip,
        }
    result(**out)


def gas(duration=0.1, speed=0.3, seed=3):
    """Frictionless elastic spheres (e = 1, mu = 0, eta_t = 0, no gravity) in the closed smoke drum at rest."""
    p = dict(study.load("smoke")[1], restitution=1.0, mu=0.0, eta_t=0.0, gravity=0.0)
    study.validate(p)
    scene.build(p)
    pos, radius, species = packing.place(p, seed)
    rng = np.random.default_rng(seed)
    vel = rng.normal(size=(len(radius), 3)) * speed / math.sqrt(3)
    ids = scene.add_spheres(pos, radius, species, vel=vel)
    energies = []
    chunk = int(round(0.005 / p["dt"]))
    collisions = 0
    for _ in range(int(round(duration / 0.005))):
        O.run(chunk, True)
        collisions += O.interactions.countReal()
        energies.append(sum(recorders.mechanical_energies(recorders.sphere_arrays(ids), radius, p["gravity"])))
    energies = np.array(energies)
    kinetic0 = 0.5 * float(np.sum(4 / 3 * math.pi * radius ** 3 * p["density"] * np.sum(vel ** 2, axis=1)))
    result(drift_relative=float((energies.max() - energies.min()) / kinetic0), kinetic0=kinetic0,
           contacts_seen=int(collisions), n=len(radius))


if __name__ == "__main__":
    case = sys.argv[1]
    {"restitution": lambda: restitution(sys.argv[2]), "sliding": sliding, "gas": gas}[case]()
