"""State of every run (or of one study's runs): settled? revolutions done? finished?

    /usr/bin/python3 -m analysis.status [STUDY ...] [--results DIR]
"""
import argparse
import glob
import os
import sys

from analysis import runs


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python3 -m analysis.status", description=__doc__.split("\n\n")[0])
    ap.add_argument("studies", nargs="*")
    ap.add_argument("--results", default=runs.RESULTS)
    args = ap.parse_args(argv)
    studies = args.studies or sorted(os.path.basename(os.path.dirname(p))
                                     for p in glob.glob(os.path.join(args.results, "*", "seed*")))
    rows = []
    for study in dict.fromkeys(studies):
        for d in runs.run_dirs(study, args.results):
            m = runs.load_meta(d)
            target = m["params"].get("revolutions", float("nan"))
            closure = (m.get("energy_closure") or {}).get("relative_error")
            rows.append((m["study"], f"seed{m['seed']}", m.get("state", "?"), f"{m.get('revolutions_done', 0):.2f}",
                         f"{target:g}", m["n_small"] + m["n_large"], "" if closure is None else f"{closure:+.1e}"))
    if not rows:
        print("status: no runs" + (f" of {', '.join(args.studies)}" if args.studies else ""), file=sys.stderr)
        return 2
    head = ("study", "run", "state", "rev done", "rev target", "particles", "energy balance")
    widths = [max(len(str(r[i])) for r in rows + [head]) for i in range(len(head))]
    for r in [head] + rows:
        print("  ".join(str(v).ljust(w) for v, w in zip(r, widths)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
