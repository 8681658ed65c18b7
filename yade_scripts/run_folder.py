"""One run's folder on disk: where each file is, reading its checkpoint, cutting its outputs
back to a checkpoint. No physics and no YADE here (the layout itself: recorders.py, README).
"""
import os
import zipfile

import numpy as np

import recorders as rec


class RunFolderDamaged(RuntimeError):
    """The folder cannot be continued (no readable checkpoint); nothing in it was changed."""


class RunFolder:
    CHECKPOINT_KEYS = ("pos", "vel", "ang_vel", "radius", "species", "steps", "rows", "snaps", "energy_names",
                       "energy_values", "mech_start")

    def __init__(self, run_dir):
        self.dir = run_dir
        self.meta = os.path.join(run_dir, "meta.json")
        self.checkpoint = os.path.join(run_dir, "checkpoint.npz")
        self.prev_checkpoint = os.path.join(run_dir, "checkpoint.prev.npz")
        self.settling = os.path.join(run_dir, "settling.npz")
        self.settled = os.path.join(run_dir, "settled.npz")
        self.snapshots = os.path.join(run_dir, "snapshots")
        self.timeseries = os.path.join(run_dir, "timeseries.csv")

    def snapshot(self, k):
        return os.path.join(self.snapshots, f"snap_{k:06d}.npz")

    def write_meta(self, meta):
        rec.write_json(self.meta, meta)

    def keep_previous_checkpoint(self):
        """Before a new checkpoint is written: the current one becomes the fallback."""
        if os.path.exists(self.checkpoint):
            os.replace(self.checkpoint, self.prev_checkpoint)

    def has_checkpoint(self):
        return os.path.exists(self.checkpoint) or os.path.exists(self.prev_checkpoint)

    def load_checkpoint(self, label):
        """The latest readable checkpoint: checkpoint.npz, or, when it is missing or damaged,
        checkpoint.prev.npz (the one before; rows and snapshots after it are cut on resume).
        Raises RunFolderDamaged when neither can be read."""
        problems = []
        for path in (self.checkpoint, self.prev_checkpoint):
            if not os.path.exists(path):
                problems.append(f"{os.path.basename(path)} missing")
                continue
            try:
                with np.load(path) as f:
                    ck = {k: f[k] for k in f.files}
                missing = [k for k in self.CHECKPOINT_KEYS if k not in ck]
                if missing:
                    raise ValueError(f"no {', '.join(missing)}")
                if not all(np.isfinite(ck[k]).all() for k in ("pos", "vel", "ang_vel")):
                    raise ValueError("non-finite state")
            except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as e:
                problems.append(f"{os.path.basename(path)} unreadable ({type(e).__name__}: {e})")
                continue
            if problems:
                print(f"{label}: WARNING: {'; '.join(problems)}: resuming from "
                      f"{os.path.basename(path)} (row {int(ck['rows'])})", flush=True)
            return ck
        raise RunFolderDamaged(f"{self.dir}: no readable checkpoint ({'; '.join(problems)}); nothing was changed. "
                               "Move the folder aside to start afresh.")

    def has_trajectory_data(self):
        """Rows or snapshots on disk (they belong to a trajectory that only its checkpoint continues)."""
        snaps = os.listdir(self.snapshots) if os.path.isdir(self.snapshots) else []
        return os.path.exists(self.timeseries) or any(f.startswith("snap_") for f in snaps)

    def cut_back_to(self, rows, snaps):
        """Drop the rows and snapshots written after a checkpoint (rows, snaps: its counts)."""
        rec.Timeseries(self.timeseries).truncate(rows)
        for f in os.listdir(self.snapshots):
            if f.startswith("snap_") and int(f[5:11]) >= snaps:
                os.remove(os.path.join(self.snapshots, f))
