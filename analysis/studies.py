"""The studies in studies/: name, description, particles, revolutions, and the cost per revolution
measured by their runs (the sessions in each run's meta.json: CPU-hours = wall time x threads).

    /usr/bin/python3 -m analysis.studies [--results DIR]        (./run_all.sh studies)
"""
import argparse
import sys

from analysis import runs
from yade_scripts import layout, study


def measured_cost(name, results):
    """(CPU-hours per revolution, revolutions measured) over the ended sessions of a study's runs,
    or (None, 0) when none has run yet."""
    cpu_h, revs = 0.0, 0.0
    for d in runs.run_dirs(name, results):
        try:
            meta = runs.load_meta(d)
        except (runs.RunDataError, OSError):
            continue
        for s in meta.get("sessions") or ():
            done = (s.get("to_rev") or 0) - (s.get("from_rev") or 0)
            if "ended" in s and s.get("wall_s") and done > 0:
                cpu_h += s["wall_s"] * (s.get("threads") or 1) / 3600
                revs += done
    return (cpu_h / revs if revs else None), revs


def rows(results=layout.RESULTS):
    out = []
    for name in study.study_names():
        try:
            _, p, _ = study.load(name)
        except study.StudyError as e:
            out.append((name, f"(does not load: {str(e)[:60]})", "", "", "", ""))
            continue
        cost, revs = measured_cost(name, results)
        out.append((name, p.get("description", ""), f"{sum(study.particle_counts(p)):,}", f"{p['revolutions']:g}",
                    "" if cost is None else f"{cost:.3g}", "" if cost is None else f"{revs:.3g}"))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python3 -m analysis.studies", description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", default=layout.RESULTS)
    args = ap.parse_args(argv)
    runs.results_folder(args.results)  # the measured costs are read there
    head = ("study", "description", "particles", "revolutions", "CPU-h per rev (measured)", "over rev")
    table = rows(args.results)
    widths = [max(len(str(r[i])) for r in table + [head]) for i in range(len(head))]
    for r in [head] + table:
        print("  ".join(str(v).ljust(w) for v, w in zip(r, widths)).rstrip())
    return 0


if __name__ == "__main__":
    sys.exit(runs.cli("studies", main))
