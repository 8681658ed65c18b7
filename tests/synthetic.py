"""Synthetic beds and run folders that follow the data contract (no YADE)."""
import json
import os

import numpy as np
import pandas as pd

D, L = 0.30, 0.22
R_SMALL, R_LARGE = 0.002, 0.004


def half_drum_bed(n, seed=0, fraction_large=1 / 9, D=D, L=L):
    """n particle centres uniformly in the lower half of the drum; species drawn at random."""
    rng = np.random.default_rng(seed)
    r = np.sqrt(rng.uniform(0, 1, n)) * (D / 2 - R_LARGE)
    th = rng.uniform(np.pi, 2 * np.pi, n)
    pos = np.stack([r * np.cos(th), rng.uniform(-L / 2 + R_LARGE, L / 2 - R_LARGE, n), r * np.sin(th)], axis=1)
    species = (rng.uniform(size=n) < fraction_large).astype(np.int8)
    radius = np.where(species == 1, R_LARGE, R_SMALL)
    return pos, radius, species


def write_run(run_dir, n_snapshots=40, n=2000, snapshots_per_rev=8, rows_per_rev=40, seed=0, species_fn=None,
              finished=True):
    """A run folder with meta.json, timeseries.csv and snapshots following the contract."""
    os.makedirs(os.path.join(run_dir, "snapshots"), exist_ok=True)
    omega = np.pi / 2
    params = {"D": D, "L": L, "omega": omega, "dt": 5e-6, "cell_target": 75, "timeseries_per_rev": rows_per_rev,
              "snapshots_per_rev": snapshots_per_rev, "boundary": "walls", "species": "bidisperse",
              "radius_small": 0.002, "radius_large": 0.004, "cylinder_segments": 16}
    pos, radius, species = half_drum_bed(n, seed)
    for k in range(n_snapshots):
        rev = k / snapshots_per_rev
        sp = species if species_fn is None else species_fn(pos, rev)
        np.savez_compressed(os.path.join(run_dir, "snapshots", f"snap_{k:06d}.npz"), pos=pos.astype(np.float32),
                            vel=np.zeros_like(pos, dtype=np.float32), radius=radius.astype(np.float32),
                            species=sp.astype(np.int8), t=rev * 2 * np.pi / omega, rev=rev)
    n_rows = int((n_snapshots - 1) / snapshots_per_rev * rows_per_rev)
    rev = np.arange(1, n_rows + 1) / rows_per_rev
    t = rev * 2 * np.pi / omega
    ts = pd.DataFrame({"t": t, "rev": rev})
    for c, v in (("diss_ss", 0.4), ("diss_sl", 0.3), ("diss_ll", 0.1), ("diss_sw", 0.15), ("diss_lw", 0.05)):
        ts[c] = v * (1 - 0.25 * rev / rev[-1])
    total = ts[["diss_ss", "diss_sl", "diss_ll", "diss_sw", "diss_lw"]].sum(axis=1)
    ts["power_cyl_small"], ts["power_cyl_large"] = 0.6 * total, 0.3 * total
    ts["power_end_small"], ts["power_end_large"] = 0.07 * total, 0.03 * total
    ts["e_kin"], ts["e_pot"], ts["e_elastic"] = 0.01, -1.0, 0.001
    ts.to_csv(os.path.join(run_dir, "timeseries.csv"), index=False)
    meta = {"study": "synthetic", "params": params, "seed": seed, "yade_version": "none", "git_commit": None,
            "n_small": int((species == 0).sum()), "n_large": int((species == 1).sum()), "started": "2026-01-01",
            "finished": "2026-01-02" if finished else None, "revolutions_done": float(rev[-1]),
            "energy_closure": {"relative_error": 0.0}, "state": "finished" if finished else "rotating"}
    json.dump(meta, open(os.path.join(run_dir, "meta.json"), "w"))
    return params
