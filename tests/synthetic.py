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


def sequence_tables(first_rev=11.0, second_rev=38.0, end_rev=45.0, radial_rev=2.5, spin_up_rev=0.3,
                    relax_lead_rev=3.0, rise_rev=4.0, period_rev=1.5, osc_amplitude=0.02, osc_phase_r_deg=180.0,
                    noise=0.002, seed=0, snapshots_per_rev=8, rows_per_rev=40, diss_rise_rev=None,
                    diss_rise_share=0.8, rise_carried_by="power_cyl_large", sl_ll_swings=(), plateau_osc_amplitude=0.0,
                    plateau_period_rev=1.0, plateau_step=None, plateau_rise=0.0):
    """Order parameters and a timeseries with the paper's sequence placed where asked (known
    answers for analysis/timeline.py): phi_r's minimum at radial_rev; common minima of phi_o and
    phi_a at first_rev and second_rev (None: the series only falls after the first), each followed by
    a rise of rise_rev revolutions to a quasi-plateau, with oscillations of period_rev in phi_a and
    phi_r (phase of phi_r against phi_a: osc_phase_r_deg) during each rise and none in phi_o, and of
    plateau_osc_amplitude and plateau_period_rev (the same phase; a tuple: those periods taking turns
    every 5 rev) on the quasi-plateau after the first rise
    (to the second minimum's fall, or the end); plateau_step (at_rev, depth): phi_o and phi_a step
    down by depth over the 2 rev from at_rev and stay there (a fall no minimum follows); plateau_rise:
    phi_o and phi_a rise by this much, linearly, over the first quasi-plateau (to the second fall;
    the paper's plateau 'where this rise becomes very slow'); the
    dissipation ramping up over spin_up_rev, flat, relaxing from relax_lead_rev before the first
    minimum by 15 % to a flat minimum 3 rev after it, and the power equal to it; from diss_rise_rev
    (None: never) rising again over 2 rev by diss_rise_share of that drop, the extra power all
    delivered as rise_carried_by; for each (lo, hi, amount) of sl_ll_swings, small-large dissipating
    `amount` W less and large-large as much more, linearly over [lo, hi] and kept after (their sum
    and the total unchanged). first_rev None: phi_o and phi_a only fall. Returns (op, ts)."""
    rng = np.random.default_rng(seed)
    rev = np.arange(0, int(end_rev * snapshots_per_rev) + 1) / snapshots_per_rev

    def cycle_shape(r, at, depth, lead):
        """0 far before, falling to -depth at `at` over `lead` rev, rising by 0.8 depth over rise_rev."""
        fall = np.clip((r - (at - lead)) / lead, 0, 1)
        rise = np.clip((r - at) / rise_rev, 0, 1)
        return -depth * fall + 0.8 * depth * (3 * rise ** 2 - 2 * rise ** 3)

    if first_rev is None:
        phi_o = 0.97 - 0.5 * (1 - np.exp(-rev / 15))
        phi_a = 0.98 - 0.5 * (1 - np.exp(-rev / 15))
        rises = []
    else:
        phi_o = 0.97 + cycle_shape(rev, first_rev, 0.5, first_rev - 1.0)
        phi_a = 0.98 + cycle_shape(rev, first_rev, 0.5, first_rev - 2.0)
        rises = [(first_rev, first_rev + rise_rev)]
        if second_rev is not None:
            lead = 6.0
            phi_o = phi_o + cycle_shape(rev, second_rev, 0.35, lead)
            phi_a = phi_a + cycle_shape(rev, second_rev, 0.35, lead)
            rises.append((second_rev, second_rev + rise_rev))
    if plateau_rise and first_rev is not None:
        lo, hi = first_rev + rise_rev, (second_rev - 6.0 if second_rev is not None else end_rev)
        climb = plateau_rise * np.clip((rev - lo) / (hi - lo), 0, 1)
        phi_o, phi_a = phi_o + climb, phi_a + climb
    if plateau_step is not None:
        step = plateau_step[1] * np.clip((rev - plateau_step[0]) / 2.0, 0, 1)
        phi_o, phi_a = phi_o - step, phi_a - step
    phi_r = 0.95 - 0.12 * np.exp(-((rev - radial_rev) / 1.0) ** 2)
    waves = [(lo, hi, period_rev, osc_amplitude) for lo, hi in rises]
    if rises and plateau_osc_amplitude:
        waves.append((rises[0][1], second_rev - 6.0 if second_rev is not None else end_rev, plateau_period_rev,
                      plateau_osc_amplitude))
    for lo, hi, period, amplitude in waves:
        inside = (rev > lo) & (rev <= hi)
        if np.ndim(period):  # periods taking turns, each for 5 rev (a wandering period), phase continuous
            periods = np.asarray(period, dtype=float)[(np.maximum(rev - lo, 0) // 5.0).astype(int) % len(period)]
            w = np.cumsum(2 * np.pi * np.gradient(rev) / periods)
            w -= w[np.searchsorted(rev, lo)]
        else:
            w = 2 * np.pi * (rev - lo) / period
        phi_a = phi_a + np.where(inside, amplitude * np.sin(w), 0.0)
        phi_r = phi_r + np.where(inside, 0.5 * amplitude * np.sin(w + np.radians(osc_phase_r_deg)), 0.0)
    op = pd.DataFrame({"snapshot": np.arange(len(rev)), "t": rev * 4.0, "rev": rev,
                       **{c: v + rng.normal(0, noise, len(rev)) for c, v in
                          (("phi_o", phi_o), ("phi_r", phi_r), ("phi_a", phi_a))}})
    r = np.arange(1, int(end_rev * rows_per_rev) + 1) / rows_per_rev
    level = 4.5 * (1 - 0.9 * np.exp(-r / (spin_up_rev / 4)))
    if first_rev is not None:
        start = first_rev - relax_lead_rev
        level = level * (1 - 0.15 * np.clip((r - start) / (relax_lead_rev + 3.0), 0, 1))
    extra = np.zeros(len(r))
    if diss_rise_rev is not None:
        extra = 4.5 * 0.15 * diss_rise_share * np.clip((r - diss_rise_rev) / 2.0, 0, 1)
    level = level * (1 + rng.normal(0, 0.003, len(r)))
    ts = pd.DataFrame({"t": r * 4.0, "rev": r})
    for c, share in (("diss_ss", 0.4), ("diss_sl", 0.3), ("diss_ll", 0.1), ("diss_sw", 0.15), ("diss_lw", 0.05)):
        ts[c] = share * (level + extra)
    for lo, hi, amount in sl_ll_swings:
        swing = amount * np.clip((r - lo) / (hi - lo), 0, 1)
        ts["diss_sl"] -= swing
        ts["diss_ll"] += swing
    for c, share in (("power_cyl_small", 0.6), ("power_cyl_large", 0.3), ("power_end_small", 0.07),
                     ("power_end_large", 0.03)):
        ts[c] = share * level + (extra if c == rise_carried_by else 0.0)
    ts["e_kin"], ts["e_pot"], ts["e_elastic"] = 0.01, -1.0, 0.001
    return op, ts


def tables_run(op, ts, finished=True, study="synthetic", seed=0, **extra):
    """A runs.RunTables of tables in memory (sequence_tables), its timeline found."""
    from analysis import energy, runs

    meta = {"study": study, "seed": seed, "state": "finished" if finished else "rotating",
            "revolutions_done": float(ts["rev"].max()), "n_small": 800, "n_large": 100,
            "params": {"D": 0.3, "L": 0.22, "radius_small": 0.002, "boundary": "walls", "species": "bidisperse"}}
    return runs.RunTables.of_tables(f"{study}/seed{seed}", meta, timeseries=ts, order_parameters=op,
                                    dissipation=energy.dissipation_table(ts), power=energy.power_table(ts),
                                    bed_profiles=pd.DataFrame(), wall_contacts=pd.DataFrame(), **extra)
