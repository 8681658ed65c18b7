"""A run's settling, from the placed bed to the settled one: the bed put in the scene (placed afresh
or taken from settling.npz), let fall with the drum at rest (settling.drop, pausable), and kept in
settling.npz every --checkpoint-minutes of wall time and on a pause. What the rotation starts
from is a Bed. Needs YADE (the scene); what meta.json says is the Record's (run_record.py).
"""
import os
import zipfile

import numpy as np

from yade_scripts import layout, run_meta, settling
from yade_scripts import recorders as rec
from yade_scripts.run_folder import RunFolderDamaged


class Bed:
    """The spheres in the scene: their body ids, radii and species (0 small, 1 large)."""

    def __init__(self, ids, radius, species):
        self.ids, self.radius, self.species = ids, radius, species

    def arrays(self):
        """(pos, vel, ang_vel, ...) of the spheres now (recorders.sphere_arrays)."""
        return rec.sphere_arrays(self.ids)


def into_scene(p, pos, radius, species, vel=None, ang_vel=None, steps_turned=0):
    """The drum (turned by steps_turned steps) and these spheres as a fresh scene: (the drum's
    rotation engines, the Bed)."""
    from yade_scripts import scene

    rotation = scene.build(p, steps_turned=steps_turned)
    species = np.asarray(species).astype(np.int8)
    return rotation, Bed(scene.add_spheres(pos, radius, species, vel, ang_vel), radius, species)


class Settling:
    """The settling of one run (p: the resolved study; folder: its RunFolder; record: its
    run_record.Record; stopper: run_control.Stopper; keep_every_s: the wall-clock interval of
    settling.npz; label: 'study/seed<k>' for messages)."""

    def __init__(self, p, folder, record, stopper, keep_every_s, label):
        self.p, self.folder, self.record, self.stopper = p, folder, record, stopper
        self.keep_every_s, self.label = keep_every_s, label

    def resume(self):
        """(rotation, Bed, steps settled so far) of a settling that was paused, from settling.npz;
        RunFolderDamaged naming it when it is damaged (nothing is changed)."""
        from yade_scripts import scene

        try:
            s = dict(np.load(self.folder.settling))
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
            raise RunFolderDamaged(f"{self.folder.settling} is damaged ({type(e).__name__}: {e}); nothing was changed. "
                                   "Move it aside to settle afresh.") from None
        self.record.write(state=run_meta.SETTLING)  # settling again, from where it was kept
        rotation, bed = into_scene(self.p, s["pos"], s["radius"], s["species"], s["vel"], s["ang_vel"])
        scene.restore_engine_state(self.p, s)
        steps = int(s["settle_steps"])
        print(f"{self.label}: settling resumed at t = {steps * self.p['dt']:.4f} s", flush=True)
        return rotation, bed, steps

    def settle(self, bed, steps_done=0):
        """Let the bed fall (settling.drop), keeping it in settling.npz every keep_every_s of wall
        time (a kill loses at most that much settling); on a stop request keep it there and return
        None, else (time settled, largest speed)."""
        p, label = self.p, self.label
        steps_done, speed, settled = settling.drop(
            p, bed.ids, self.stopper, steps_done, keep=lambda steps: self.keep(bed, steps, run_meta.SETTLING),
            keep_every_s=self.keep_every_s,
            report=lambda t, v, v_max, t_max: print(f"{label}: settling, t = {t:.3f} s of at most {t_max:g} s, largest "
                                                    f"speed {v:.3g} m/s (settled below {v_max:g})", flush=True))
        if settled:
            return steps_done * p["dt"], speed
        self.keep(bed, steps_done, run_meta.PAUSED_SETTLING)
        print(f"{label}: paused while settling at t = {steps_done * p['dt']:.4f} s", flush=True)
        return None

    def keep(self, bed, steps_done, state):
        """settling.npz: the bed and the steps settled so far (resume continues from it)."""
        from yade_scripts import scene

        pos, vel, ang_vel, _ = bed.arrays()
        layout.save_npz(self.folder.settling, pos=pos, vel=vel, ang_vel=ang_vel, radius=bed.radius,
                        species=bed.species, settle_steps=steps_done, **scene.engine_state(self.p))
        self.record.write(state=state, settle_time_s=steps_done * self.p["dt"])

    def done(self):
        """The settling is over (settled.npz written): settling.npz goes."""
        if os.path.exists(self.folder.settling):
            os.remove(self.folder.settling)
