"""One run's folder on disk as the simulation keeps it: reading its checkpoint, checking that
the outputs fit it, cutting them back to it. No physics and no YADE here (the file names and the
layout: layout.py).
"""
import os
import zipfile

import numpy as np

from yade_scripts import layout
from yade_scripts import recorders as rec


class RunFolderDamaged(RuntimeError):
    """The folder cannot be continued (no checkpoint that can be read and that its outputs fit);
    nothing in it was changed."""


class RunFolder:
    # what reading a state file (read_state) may raise
    UNREADABLE = (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile)

    def __init__(self, run_dir):
        self.dir = run_dir
        self.meta = os.path.join(run_dir, layout.META)
        self.checkpoint = os.path.join(run_dir, layout.CHECKPOINT)
        self.prev_checkpoint = os.path.join(run_dir, layout.PREV_CHECKPOINT)
        self.settling = os.path.join(run_dir, layout.SETTLING)
        self.settled = os.path.join(run_dir, layout.SETTLED)
        self.snapshots = os.path.join(run_dir, layout.SNAPSHOTS)
        self.timeseries = os.path.join(run_dir, layout.TIMESERIES)

    def snapshot(self, k):
        return os.path.join(self.snapshots, layout.snapshot_name(k))

    def write_meta(self, meta):
        layout.write_json(self.meta, meta)

    def keep_previous_checkpoint(self):
        """Before a new checkpoint is written: the current one becomes the fallback."""
        if os.path.exists(self.checkpoint):
            os.replace(self.checkpoint, self.prev_checkpoint)
            layout.fault_point("rotation", self.prev_checkpoint)

    def restore_checkpoint(self):
        """After a failed write: a checkpoint.npz that was being replaced is put back from
        checkpoint.prev.npz (keep_previous_checkpoint moved it there)."""
        if not os.path.exists(self.checkpoint) and os.path.exists(self.prev_checkpoint):
            os.replace(self.prev_checkpoint, self.checkpoint)

    def has_checkpoint(self):
        return os.path.exists(self.checkpoint) or os.path.exists(self.prev_checkpoint)

    def load_checkpoint(self, label, thinned=()):
        """The latest checkpoint that can be read and that the folder's outputs fit (misfits()):
        checkpoint.npz, or, when it is missing, damaged or ahead of the outputs (a row cut short,
        a snapshot lost), checkpoint.prev.npz (the one before; rows and snapshots after it are cut
        on resume and written again). Raises RunFolderDamaged, naming every problem, when neither
        will do. thinned: snapshot numbers deliberately removed (meta.json "thinned_snapshots")."""
        problems = []
        for path in (self.checkpoint, self.prev_checkpoint):
            if not os.path.exists(path):
                problems.append(f"{os.path.basename(path)} missing")
                continue
            try:
                ck = self.read_state(path)
            except self.UNREADABLE as e:
                problems.append(f"{os.path.basename(path)} unreadable ({type(e).__name__}: {e})")
                continue
            misfits = self.misfits(int(ck["rows"]), int(ck["snaps"]), thinned)
            if misfits:
                problems.append(f"{os.path.basename(path)} (row {int(ck['rows'])}, snapshot {int(ck['snaps'])}) does "
                                f"not fit the folder: {'; '.join(misfits)}")
                continue
            if problems:
                print(f"{label}: WARNING: {'; '.join(problems)}: resuming from "
                      f"{os.path.basename(path)} (row {int(ck['rows'])})", flush=True)
            return ck
        raise RunFolderDamaged(f"{self.dir}: no checkpoint to resume from ({'; '.join(problems)}); nothing was "
                               "changed. Restore the files named (e.g. from a copy or git), or move the folder aside "
                               "to start afresh.")

    def settled_start(self):
        """settled.npz as the checkpoint of t = 0, when the run stopped after writing it and before its
        first checkpoint (a kill, a full disk): readable, and no row and no snapshot but snapshot 0
        on disk. Else None (a folder with more than that is left to load_checkpoint's refusal)."""
        if not os.path.exists(self.settled) or rec.Timeseries.rows_on_disk(self.timeseries) > 0:
            return None
        snaps = os.listdir(self.snapshots) if os.path.isdir(self.snapshots) else []
        if any(layout.snapshot_index(f) not in (None, 0) for f in snaps):
            return None
        try:
            ck = self.read_state(self.settled)
        except self.UNREADABLE:
            return None
        return ck if int(ck["rows"]) == 0 and int(ck["snaps"]) == 0 else None

    def read_state(self, path):
        """A state the run can resume from (checkpoint.npz, checkpoint.prev.npz, settled.npz) as a
        dict of arrays: every one of layout.CHECKPOINT_KEYS, the spheres' state finite. Raises one of
        UNREADABLE saying what is wrong."""
        with np.load(path) as f:
            ck = {k: f[k] for k in f.files}
        missing = [k for k in layout.CHECKPOINT_KEYS if k not in ck]
        if missing:
            raise ValueError(f"no {', '.join(missing)}")
        if not all(np.isfinite(ck[k]).all() for k in ("pos", "vel", "ang_vel")):
            raise ValueError("non-finite state")
        return ck

    def misfits(self, rows, snaps, thinned=()):
        """What keeps the folder from continuing a checkpoint of `rows` rows and `snaps` snapshots:
        timeseries.csv missing, its header not the contract's, fewer than `rows` complete rows;
        a snapshot below `snaps` missing (and not thinned) or unreadable; settled.npz missing.
        [] when it fits."""
        out = rec.Timeseries.misfits(self.timeseries, rows)
        thinned = set(thinned)
        for k in range(snaps):
            path = self.snapshot(k)
            name = os.path.join(layout.SNAPSHOTS, os.path.basename(path))
            if not os.path.exists(path):
                if k not in thinned:
                    out.append(f"{name} is missing")
                continue
            try:
                with zipfile.ZipFile(path) as z:
                    if "pos.npy" not in z.namelist():
                        raise ValueError("no pos")
            except (OSError, ValueError, zipfile.BadZipFile) as e:
                out.append(f"{name} is damaged ({type(e).__name__}: {e})")
        if snaps > 0 and not os.path.exists(self.settled):
            out.append(f"{os.path.basename(self.settled)} is missing")
        return out

    def has_trajectory_data(self):
        """Rows or snapshots on disk (they belong to a trajectory that only its checkpoint continues)."""
        snaps = os.listdir(self.snapshots) if os.path.isdir(self.snapshots) else []
        return os.path.exists(self.timeseries) or any(layout.snapshot_index(f) is not None for f in snaps)

    def cut_back_to(self, rows, snaps):
        """Drop the rows and snapshots written after a checkpoint (rows, snaps: its counts)."""
        rec.Timeseries(self.timeseries).truncate(rows)
        for f in os.listdir(self.snapshots):
            k = layout.snapshot_index(f)
            if k is not None and k >= snaps:
                os.remove(os.path.join(self.snapshots, f))

    def remove_temporaries(self):
        """The temporary files that a killed writer left in the folder (layout.remove_stale_temporaries)."""
        return layout.remove_stale_temporaries(self.dir, self.snapshots)
