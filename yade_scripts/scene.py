"""Build a YADE scene from a resolved study: materials, the law, engines, drum, spheres."""
import math

from yade import O, utils, Vector3
from yade import (ForceResetter, InsertionSortCollider, Bo1_Sphere_Aabb, Bo1_Facet_Aabb, InteractionLoop,
                  Ig2_Sphere_Sphere_ScGeom, Ig2_Facet_Sphere_ScGeom, Ig2_Wall_Sphere_ScGeom, Bo1_Wall_Aabb,
                  Ip2_FrictMat_FrictMat_SchaeferPhys,
                  Law2_ScGeom_SchaeferPhys_Basic, RotationEngine, NewtonIntegrator, FrictMat)

import drum
from packing import LARGE


def build(p, phase=0.0):
    """Empty scene with the drum and engines (drum at rest); returns the RotationEngine."""
    O.reset()
    if p["boundary"] == "periodic":
        drum.set_periodic_cell(p)
    material = O.materials.append(FrictMat(density=p["density"], frictionAngle=math.atan(p["mu"]), young=1.0,
                                           label="particles"))
    facet_ids = drum.add_drum(p, material, phase)
    rotation = RotationEngine(ids=facet_ids, rotationAxis=(0, 1, 0), angularVelocity=0.0,
                              rotateAroundZero=True, zeroPoint=(0, 0, 0), label="rotation")
    install_engines(p, rotation)
    return rotation


def install_engines(p, *kinematic_engines):
    """The engine chain of every run and test: collider, the drum law, kinematics, Newton (no damping)."""
    O.engines = [
        ForceResetter(),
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
        *kinematic_engines,
        NewtonIntegrator(gravity=(0, 0, -p["gravity"]), damping=0.0, label="newton"),
    ]
    O.dt = p["dt"]
    O.trackEnergy = True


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
