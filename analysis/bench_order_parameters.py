"""Benchmark: the three order parameters of a 45,000-particle bed (cell sizes chosen too).

    /usr/bin/python3 -m analysis.bench_order_parameters [--n 45000] [--repeat 20]

Prints one JSON line with the median and best wall time in milliseconds.
"""
import argparse
import json
import statistics
import time

import numpy as np

from analysis.order_parameters import order_parameters


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python3 -m analysis.bench_order_parameters")
    ap.add_argument("--n", type=int, default=45000)
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    D, L = 0.30, 0.22
    r = np.sqrt(rng.uniform(0, 1, args.n)) * 0.146
    th = rng.uniform(np.pi, 2 * np.pi, args.n)
    pos = np.stack([r * np.cos(th), rng.uniform(-L / 2, L / 2, args.n), r * np.sin(th)], axis=1)
    species = (rng.uniform(size=args.n) < 1 / 9).astype(np.int8)
    times = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        order_parameters(pos, species, D, L, target=75)
        times.append((time.perf_counter() - t0) * 1e3)
    print(json.dumps({"particles": args.n, "median_ms": round(statistics.median(times), 2),
                      "best_ms": round(min(times), 2), "repeat": args.repeat, "numpy": np.__version__}))


if __name__ == "__main__":
    main()
