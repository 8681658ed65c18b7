"""Where results live and how to read a run folder (the one module that knows the layout).

results/<study>/seed<k>/
    meta.json, timeseries.csv, snapshots/snap_NNNNNN.npz      (written by the simulation)
    order_parameters.csv, analysis.json, figures/*.png         (written by analysis.report)
"""
import glob
import json
import os

import numpy as np
import pandas as pd

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RESULTS = os.path.join(ROOT, "results")


def run_dirs(study, results=RESULTS, seed=None):
    """Run folders of a study (sorted by seed), or the folder itself if `study` is a run folder."""
    if os.path.exists(os.path.join(study, "meta.json")):
        return [study]
    base = os.path.join(results, study)
    if seed is not None:
        d = os.path.join(base, f"seed{seed}")
        return [d] if os.path.exists(os.path.join(d, "meta.json")) else []
    dirs = [d for d in glob.glob(os.path.join(base, "seed*")) if os.path.exists(os.path.join(d, "meta.json"))]
    return sorted(dirs, key=lambda d: int(os.path.basename(d)[4:]))


def load_meta(run_dir):
    with open(os.path.join(run_dir, "meta.json")) as f:
        return json.load(f)


def load_timeseries(run_dir):
    path = os.path.join(run_dir, "timeseries.csv")
    if not os.path.exists(path):
        return pd.DataFrame()
    return pd.read_csv(path)


def snapshot_paths(run_dir):
    return sorted(glob.glob(os.path.join(run_dir, "snapshots", "snap_*.npz")))


def snapshot_index(path):
    """The number of a snapshot file (snap_NNNNNN.npz): its place in the run's sequence, which a
    thinned folder (analysis.thin) no longer holds in full."""
    return int(os.path.basename(path)[5:11])


def snapshots_written(run_dir, meta=None):
    """How many snapshots the run has written (meta.json's snapshots_written; else one past the
    highest file on disk)."""
    meta = meta if meta is not None else load_meta(run_dir)
    if isinstance(meta.get("snapshots_written"), int):
        return meta["snapshots_written"]
    paths = snapshot_paths(run_dir)
    return snapshot_index(paths[-1]) + 1 if paths else 0


def load_snapshot(path):
    with np.load(path) as s:
        return {k: s[k] for k in s.files}


def figures_dir(run_dir):
    d = os.path.join(run_dir, "figures")
    os.makedirs(d, exist_ok=True)
    return d


class Run:
    """One run folder as pandas objects: .meta (dict), .timeseries, .order_parameters
    (DataFrames; empty when not written yet), .snapshots (paths), .path."""

    def __init__(self, run_dir):
        if not os.path.exists(os.path.join(run_dir, "meta.json")):
            raise FileNotFoundError(f"{run_dir}: not a run folder (no meta.json)")
        self.path = run_dir
        self.meta = load_meta(run_dir)
        self.timeseries = load_timeseries(run_dir)
        ops = os.path.join(run_dir, "order_parameters.csv")
        self.order_parameters = pd.read_csv(ops) if os.path.exists(ops) else pd.DataFrame()
        self.snapshots = snapshot_paths(run_dir)

    def __repr__(self):
        return (f"Run({self.path!r}: {self.meta.get('study')} seed {self.meta.get('seed')}, "
                f"{self.meta.get('state')} at rev {self.meta.get('revolutions_done', 0):.2f})")


def load_run(run_dir):
    """A run's meta, timeseries and order parameters in one call (see Run)."""
    return Run(run_dir)
