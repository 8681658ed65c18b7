"""The default job's check: a fresh run of a study against its committed reference run.

    /usr/bin/python3 -m analysis.demo_check NEW_RUN_DIR REFERENCE_RUN_DIR [--wall-s S]

The simulation is deterministic on one thread (fused engine: sorted neighbour lists, fixed
summation order, the drum's angle from an integer step count), so on the same platform
(Debian 12, x86-64, the same YADE) the new rows must equal the reference's to the last
printed digit: the tolerance is zero. Prints a short summary (where the figures are, the
order parameters at the end, the energy closure, the wall time) and exits 1 naming the
first row that differs. Plain pandas.
"""
import argparse
import json
import os
import sys

from analysis import runs
from yade_scripts import layout


def first_difference(new_csv, ref_csv):
    """(row index, column) of the first difference of two timeseries files, or None."""
    a, b = open(new_csv).read().splitlines(), open(ref_csv).read().splitlines()
    header = a[0].split(",")
    if a[:1] != b[:1]:
        return -1, f"columns {header} vs {b[0].split(',') if b else []}"
    for k, (x, y) in enumerate(zip(a, b)):
        if x != y:
            cols = [h for h, u, v in zip(header, x.split(","), y.split(",")) if u != v]
            return k - 1, cols[0] if cols else "?"
    if len(a) != len(b):
        return min(len(a), len(b)) - 1, f"row count {len(a) - 1} vs {len(b) - 1}"
    return None


def main(argv):
    ap = argparse.ArgumentParser(prog="demo_check")
    ap.add_argument("new")
    ap.add_argument("reference")
    ap.add_argument("--wall-s", type=float, default=None)
    args = ap.parse_args(argv)
    run = runs.load_run(args.new)
    meta, ops = run.meta, run.order_parameters
    phi = {k: float(ops[k].iloc[-1]) for k in ("phi_o", "phi_r", "phi_a")} if len(ops) else {}
    diff = first_difference(os.path.join(args.new, layout.TIMESERIES), os.path.join(args.reference, layout.TIMESERIES))
    summary = {"run": args.new, "figures": runs.figures_dir(args.new), "revolutions": meta["revolutions_done"],
               "order_parameters_at_end": phi, "energy_closure": meta["energy_closure"]["relative_error"],
               "wall_s": args.wall_s, "reference": args.reference,
               "rows_match_reference": diff is None}
    print("SUMMARY " + json.dumps(summary))
    print(f"figures: {summary['figures']}")
    print("phi at the end: " + ", ".join(f"{k} = {v:.3f}" for k, v in phi.items()))
    print(f"energy closure: {summary['energy_closure']:+.2e}" + (f"; wall time {args.wall_s:.0f} s" if args.wall_s else ""))
    if diff is None:
        print(f"rows identical to the reference {args.reference} (tolerance: zero, one thread, same platform)")
        return 0
    print(f"rows differ from the reference {args.reference} from row {diff[0]} ({diff[1]}); on another platform "
          "(libm, CPU without the same rounding) the chaotic bed amplifies last-digit differences", file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
