"""Settling: the placed bed falls with the drum at rest until it is still."""
import math
import time

import numpy as np

from yade_scripts import packing
from yade_scripts import recorders as rec


def drop(p, ids, stopper, steps_done=0, keep=None, keep_every_s=None, report=None, report_every_s=30.0):
    """Step until no particle is faster than settle_speed (looked at every 0.01 s of simulated
    time, after at least twice the free-fall time from the top of the placement region to the
    drum's bottom) or settle_max_time. Returns (steps done, largest speed at the last look,
    settled); settled is False when the stopper asked to stop first (within about a second of
    wall time), and the steps can be continued from there with the same result. keep(steps) is
    called after every keep_every_s of wall time (a checkpoint of the settling); report(t settled,
    largest speed, its threshold, the longest settling) every report_every_s (a progress line)."""
    _, _, z_top = packing.placement_region(p)
    t_min = 2 * math.sqrt(2 * (z_top + p["D"] / 2) / p["gravity"]) if p["gravity"] > 0 else 0.0
    chunk = max(1, int(round(0.01 / p["dt"])))
    speed = float("inf")
    last_kept = last_report = time.time()
    while True:
        if steps_done > 0 and steps_done % chunk == 0:  # at the end of a chunk: look at the speeds
            _, vel, _, _ = rec.sphere_arrays(ids)
            speed = float(np.sqrt((vel ** 2).sum(axis=1)).max())
            if steps_done * p["dt"] >= t_min and speed < p["settle_speed"]:
                return steps_done, speed, True
        if steps_done * p["dt"] >= p["settle_max_time"]:
            return steps_done, speed, True
        steps_done += stopper.run(chunk - steps_done % chunk, budget_s=keep_every_s)
        if stopper.requested():
            return steps_done, speed, False
        if keep is not None and time.time() - last_kept > keep_every_s:
            keep(steps_done)
            last_kept = time.time()
        if report is not None and time.time() - last_report > report_every_s:
            report(steps_done * p["dt"], speed, p["settle_speed"], p["settle_max_time"])
            last_report = time.time()
