"""Build a YADE scene from a resolved study: materials, the law, engines, drum, spheres.

Two engine chains compute the same law (study key ``contact_engine``):
- ``fused``: ForceResetter (dead), DrumContactEngine (contact_law/DrumContactEngine.hpp: sphere
  pairs, the shell as rectangular strips, the end walls, in one engine, which also
  integrates the spheres and turns the walls, positions and velocities), RotationEngine
  (dead). No NewtonIntegrator: it would visit every body to move the few walls. Nothing adds
  to O.forces (the engine keeps its forces), so the ForceResetter is dead: clearing the
  container of every body each step cost 2.5 % of a paper-scale step. hand_forces_to_yade()
  revives it. The RotationEngine is dead because the engine gives the walls the velocities
  it would (it took a sine and cosine per wall body, 3 % of a step at D = 0.10 m); it stays in
  the chain for start_rotation. The facets and walls are still in the scene (and turned), but
  the contacts are computed from the drum's geometry; O.interactions stays empty.
- ``interaction_loop``: ForceResetter, InsertionSortCollider, InteractionLoop with YADE's
  Ig2 functors on the facets and walls, Ip2/Law2 of SchaeferLaw.hpp, RotationEngine, Newton.
"""
import math

import numpy as np

from yade import O, utils, Vector3, Quaternion
from yade import (ForceResetter, InsertionSortCollider, Bo1_Sphere_Aabb, Bo1_Facet_Aabb, InteractionLoop,
                  Ig2_Sphere_Sphere_ScGeom, Ig2_Facet_Sphere_ScGeom, Ig2_Wall_Sphere_ScGeom, Bo1_Wall_Aabb,
                  Ip2_FrictMat_FrictMat_SchaeferPhys, DrumContactEngine,
                  Law2_ScGeom_SchaeferPhys_Basic, RotationEngine, NewtonIntegrator, FrictMat)

from yade_scripts import drum
from yade_scripts import study
from yade_scripts.packing import LARGE

def build(p, steps_turned=0):
    """Empty scene with the drum and engines, the drum at rest after having turned
    `steps_turned` steps at omega; returns the RotationEngine."""
    O.reset()
    fused = p["contact_engine"] == "fused"
    if p["boundary"] == "periodic":
        drum.set_periodic_cell(p)
    material = O.materials.append(FrictMat(density=p["density"], frictionAngle=math.atan(p["mu"]), young=1.0,
                                           label="particles"))
    facet_ids = drum.add_drum(p, material, phase=-p["omega"] * p["dt"] * steps_turned)
    rotation = RotationEngine(ids=facet_ids, rotationAxis=(0, 1, 0), angularVelocity=0.0,
                              rotateAroundZero=True, zeroPoint=(0, 0, 0), label="rotation",
                              dead=fused)
    install_engines(p, rotation, drum_present=True)
    if fused:
        O.engines[1].turnedBodies = facet_ids
    return rotation


def contact_engines(p, drum_present=True):
    """The engines that compute the contacts, for the study's contact_engine."""
    if p["contact_engine"] == "fused":
        return [DrumContactEngine(
            kn=p["kn"], restitution=p["restitution"], etaT=p["eta_t"], mu=p["mu"], largeMask=drum.LARGE_MASK,
            drumRadius=p["D"] / 2, sides=p["cylinder_segments"] if drum_present else 0, phase=0.0, omega=0.0,
            endWalls=drum_present and p["boundary"] == "walls", halfLength=p["L"] / 2,
            facetTriangles=p["fused_shell"] == "facet_triangles", axialRings=p["axial_segments"],
            skin=study.verlet_skin(p),
            integrate=True, gravity=(0, 0, -p["gravity"]), label="contacts")]
    return [
        # facets of one wall never pair with each other (same mask, a bit in avoidSelfInteractionMask)
        InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Facet_Aabb(), Bo1_Wall_Aabb()],
                              avoidSelfInteractionMask=drum.CYLINDER_MASK | drum.END_WALL_MASK),
        InteractionLoop(
            [Ig2_Sphere_Sphere_ScGeom(), Ig2_Facet_Sphere_ScGeom(), Ig2_Wall_Sphere_ScGeom()],
            [Ip2_FrictMat_FrictMat_SchaeferPhys(kn=p["kn"], restitution=p["restitution"], etaT=p["eta_t"],
                                                mu=p["mu"], largeMask=drum.LARGE_MASK,
                                                endWallMask=drum.END_WALL_MASK)],
            [Law2_ScGeom_SchaeferPhys_Basic(label="law")],
        ),
    ]


def install_engines(p, *kinematic_engines, drum_present=False):
    """The engine chain of every run and test: contacts, kinematics, Newton (no damping).
    drum_present: the fused engine computes the study's shell and end walls (the
    interaction_loop chain finds whatever facets and walls the scene has)."""
    # the fused engine integrates the spheres and turns the walls itself: no Newton
    fused = p["contact_engine"] == "fused"
    newton = [] if fused else [newton_integrator(p)]
    O.engines = [ForceResetter(dead=fused, label="force_resetter"), *contact_engines(p, drum_present),
                 *kinematic_engines, *newton]
    O.dt = p["dt"]
    # the fused engine books the law's energies itself (bookEnergies); YADE's own energy
    # terms (NewtonIntegrator's) are not used and cost time
    O.trackEnergy = not fused


def hand_forces_to_yade():
    """The fused engine adds its forces and torques to O.forces instead of integrating the
    spheres (for NewtonIntegrator, or to read them), and O.forces is cleared each step again."""
    O.engines[1].integrate = False
    O.engines[0].dead = False


def newton_integrator(p, mask=-1):
    """YADE's NewtonIntegrator for the study (no damping); the interaction_loop chain's last engine."""
    return NewtonIntegrator(gravity=(0, 0, -p["gravity"]), damping=0.0, mask=mask, label="newton")


def start_rotation(p, rotation, steps_turned=0):
    """Turn the walls at omega, `steps_turned` steps after the onset of rotation; their
    velocities are set now so the first step already sees them."""
    rotation.angularVelocity = p["omega"]
    if p["contact_engine"] == "fused":
        O.engines[1].omega = p["omega"]
        O.engines[1].rotationSteps = steps_turned
    q = Quaternion(Vector3(0, 1, 0), p["omega"] * p["dt"])
    for i in rotation.ids:
        s = O.bodies[i].state
        s.angVel = Vector3(0, p["omega"], 0)
        s.vel = (q * s.pos - s.pos) / p["dt"]


def engine_state(p):
    """The contact engine's own part of the run's state, for a checkpoint (arrays by name): the
    fused engine's order of the spheres (body ids) and the steps since it last ordered them,
    which decide how its sums are ordered. Empty for the interaction_loop chain."""
    if p["contact_engine"] != "fused":
        return {}
    e = O.engines[1]
    return {"engine_order": np.array(e.order, dtype=np.int32), "engine_steps_since_sort": np.int64(e.stepsSinceSort)}


def restore_engine_state(p, saved):
    """Give the contact engine back its state from a checkpoint (engine_state()); a checkpoint
    without it (older code) leaves the engine to order the spheres at the next step."""
    if p["contact_engine"] != "fused" or "engine_order" not in saved:
        return
    e = O.engines[1]
    e.order = [int(i) for i in saved["engine_order"]]
    e.stepsSinceSort = int(saved["engine_steps_since_sort"])
    e.requestRebuild()


def add_spheres(pos, radius, species, vel=None, ang_vel=None):
    """Append spheres (material 0); species 1 is large. Returns their ids in the order given."""
    material = O.materials[0]
    ids = []
    for i in range(len(radius)):
        mask = drum.SHARED_MASK | (drum.LARGE_MASK if species[i] == LARGE else drum.SMALL_MASK)
        b = utils.sphere(Vector3(*pos[i]), float(radius[i]), material=material, mask=mask)
        if vel is not None:
            b.state.vel = Vector3(*vel[i])
        if ang_vel is not None:
            b.state.angVel = Vector3(*ang_vel[i])
        ids.append(O.bodies.append(b))
    return ids
