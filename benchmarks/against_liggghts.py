"""Side-by-side speed: this package (YADE + its contact engine) against LIGGGHTS 3.8.

    /usr/bin/python3 -m benchmarks.against_liggghts STUDY [--steps 20000] [--repeats 2]
                     [--threads 1 2] [--engine fused|interaction_loop] [--start BED]
    (./run_all.sh bench STUDY --against liggghts runs this)

Both codes start from the same bed (--start, an npz such as benchmark.py --save-start writes;
else the study's settled.npz from results/, or a bed that YADE places and drops for
--drop-seconds, saved once under .build/bench/), the same
drum (the study's polygon as STL strips, end walls as triangle fans), the same law and
dt (benchmarks/liggghts/drum.in). Runs alternate A B A B; each prints µs per
particle-step of the timed loop only (YADE: benchmark.py's timer after 100 warm-up
steps; LIGGGHTS: its "Loop time"). The last line is a JSON summary with the medians and
the ratio YADE / LIGGGHTS per thread count. Threads: YADE -j N (OpenMP), LIGGGHTS
mpirun -np N. Plain Python: no YADE import.
"""
import argparse
import json
import math
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile

import numpy as np

from yade_scripts import drum, layout, study
from yade_scripts.layout import ROOT

INPUT = os.path.join(ROOT, "benchmarks", "liggghts", "drum.in")


def start_bed(name, seed, drop_seconds, start=None):
    """Path of the bed both codes start from: `start` when given, else the study's settled bed, else
    one made once with YADE (placed, dropped for drop_seconds)."""
    if start is not None:
        return os.path.abspath(start)
    settled = os.path.join(layout.run_dir(layout.RESULTS, name, seed), layout.SETTLED)
    if os.path.exists(settled):
        return settled
    path = os.path.join(ROOT, ".build", "bench", f"{name}_seed{seed}_drop{drop_seconds:g}.npz")
    if not os.path.exists(path):
        os.makedirs(os.path.dirname(path), exist_ok=True)
        subprocess.run([os.path.join(ROOT, "yade_scripts", "yade"), os.path.join(ROOT, "yade_scripts", "benchmark.py"),
                        name, "--seed", str(seed), "--drop-seconds", str(drop_seconds), "--save-start", path],
                       check=True, cwd=ROOT)
    return path


def write_stl(path, triangles, name):
    with open(path, "w") as f:
        f.write(f"solid {name}\n")
        for t in triangles:
            f.write("facet normal 0 0 0\n outer loop\n")
            for v in t:
                f.write("  vertex %.12g %.12g %.12g\n" % tuple(v))
            f.write(" endloop\nendfacet\n")
        f.write(f"endsolid {name}\n")


def end_wall_fans(p):
    n, R = p["cylinder_segments"], p["D"] / 2
    tris = []
    for y in (-p["L"] / 2, p["L"] / 2):
        for k in range(n):
            t0, t1 = 2 * math.pi * k / n, 2 * math.pi * (k + 1) / n
            tris.append([(0, y, 0), (R * math.cos(t0), y, R * math.sin(t0)), (R * math.cos(t1), y, R * math.sin(t1))])
    return tris


def write_liggghts_case(p, bed, folder):
    """bed.data (atom_style granular, velocities included), shell.stl, ends.stl."""
    b = np.load(bed)
    pos, vel, w, radius, species = b["pos"], b["vel"], b["ang_vel"], b["radius"], b["species"]
    pad = 2 * float(radius.max())
    R, h = p["D"] / 2 + pad, p["L"] / 2 + pad
    with open(os.path.join(folder, "bed.data"), "w") as f:
        f.write(f"drum-segregation bed\n\n{len(radius)} atoms\n3 atom types\n\n")
        f.write(f"{-R} {R} xlo xhi\n{-h} {h} ylo yhi\n{-R} {R} zlo zhi\n\nAtoms\n\n")
        for k in range(len(radius)):
            f.write(f"{k + 1} {int(species[k]) + 1} {2 * radius[k]:.12g} {p['density']:.12g} "
                    f"{pos[k, 0]:.17g} {pos[k, 1]:.17g} {pos[k, 2]:.17g}\n")
        f.write("\nVelocities\n\n")
        for k in range(len(radius)):
            f.write(f"{k + 1} {vel[k, 0]:.17g} {vel[k, 1]:.17g} {vel[k, 2]:.17g} "
                    f"{w[k, 0]:.17g} {w[k, 1]:.17g} {w[k, 2]:.17g}\n")
    write_stl(os.path.join(folder, "shell.stl"), drum.cylinder_triangles(p), "shell")
    write_stl(os.path.join(folder, "ends.stl"), end_wall_fans(p), "ends")
    return len(radius)


def run_liggghts(p, folder, steps, ranks, skin):
    m = lambda r: p["density"] * 4 / 3 * math.pi * r ** 3  # noqa: E731
    var = {"N": steps, "dt": p["dt"], "g": p["gravity"], "skin": skin, "omega": p["omega"], "kn": p["kn"],
           "etat": p["eta_t"], "mu": p["mu"], "rest": p["restitution"], "ms": m(p["radius_small"]),
           "ml": m(p["radius_large"]), "walls": 1 if p["boundary"] == "walls" else 0}
    cmd = ["liggghts", "-in", INPUT, "-log", "log.liggghts", "-echo", "none"]
    for k, v in var.items():
        cmd += ["-var", k, repr(v) if isinstance(v, float) else str(v)]
    if ranks > 1:
        cmd = ["mpirun", "--allow-run-as-root", "--oversubscribe", "-np", str(ranks)] + cmd
    proc = subprocess.run(cmd, cwd=folder, capture_output=True, text=True)
    log = open(os.path.join(folder, "log.liggghts")).read() if os.path.exists(os.path.join(folder, "log.liggghts")) else ""
    m_loop = re.search(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms", log)
    if proc.returncode != 0 or not m_loop:
        raise RuntimeError(f"LIGGGHTS failed ({proc.returncode}) in {folder}:\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
    t, atoms = float(m_loop.group(1)), int(m_loop.group(4))
    builds = re.search(r"Neighbor list builds = (\d+)", log)
    return {"code": "liggghts", "threads": ranks, "particles": atoms, "steps": steps, "wall_s": t,
            "us_per_particle_step": t / steps / atoms * 1e6, "list_builds": int(builds.group(1)) if builds else None}


def run_yade(name, bed, steps, threads, engine):
    cmd = [os.path.join(ROOT, "yade_scripts", "yade"), "-j", str(threads), os.path.join(ROOT, "yade_scripts", "benchmark.py"),
           name, "--steps", str(steps), "--start", bed]
    if engine:
        cmd += ["--engine", engine]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("BENCHMARK ")]
    if proc.returncode != 0 or not line:
        raise RuntimeError(f"YADE benchmark failed ({proc.returncode}):\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
    out = json.loads(line[0][10:])
    out["code"] = "yade"
    return out


def main(argv):
    ap = argparse.ArgumentParser(prog="against_liggghts.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("study")
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=2, help="A B pairs per thread count")
    ap.add_argument("--threads", type=int, nargs="+", default=[1])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--engine", choices=("fused", "interaction_loop"), default=None)
    ap.add_argument("--drop-seconds", type=float, default=0.5,
                    help="without --start or a settled run: the bed YADE places and drops this long")
    ap.add_argument("--start", default=None, help="start both codes from this bed (npz: pos, vel, ang_vel, radius, species)")
    ap.add_argument("--check", action="store_true", help="check the study and the options, run nothing (before "
                                                         "LIGGGHTS is installed)")
    args = ap.parse_args(argv)

    def refuse(why):  # bad input: exit 2, as every command of the package
        print(f"against_liggghts.py: {why}", file=sys.stderr)
        sys.exit(2)

    try:
        name, p, _ = study.load(args.study)
    except study.StudyError as e:
        refuse(e)
    for key, value, least in (("--steps", args.steps, 1), ("--repeats", args.repeats, 1), ("--threads", args.threads, 1),
                              ("--drop-seconds", args.drop_seconds, 0)):
        if min(value if isinstance(value, list) else [value]) < least:
            refuse(f"{key} = {value}: must be >= {least}")
    if args.start is not None and not os.path.isfile(args.start):
        refuse(f"--start {args.start}: no such file")
    if args.check:
        return 0
    if not shutil.which("liggghts"):
        sys.exit("against_liggghts.py: LIGGGHTS not found (apt-get install liggghts)")
    bed = start_bed(name, args.seed, args.drop_seconds, args.start)
    folder = tempfile.mkdtemp(prefix="liggghts_")
    write_liggghts_case(p, bed, folder)
    skin = study.verlet_skin(p)  # the fused engine's
    rows = []
    for threads in args.threads:
        for _ in range(args.repeats):
            for run in (lambda: run_yade(name, bed, args.steps, threads, args.engine),
                        lambda: run_liggghts(p, folder, args.steps, threads, skin)):
                r = run()
                rows.append(r)
                print(json.dumps({k: r.get(k) for k in ("code", "threads", "particles", "steps", "wall_s",
                                                        "us_per_particle_step", "contact_engine")}), flush=True)
    summary = {"study": name, "start": os.path.relpath(bed, ROOT), "steps": args.steps, "by_threads": {}}
    for threads in args.threads:
        med = {c: statistics.median(r["us_per_particle_step"] for r in rows if r["code"] == c and r["threads"] == threads)
               for c in ("yade", "liggghts")}
        summary["by_threads"][threads] = {"yade_us": round(med["yade"], 4), "liggghts_us": round(med["liggghts"], 4),
                                          "ratio_yade_over_liggghts": round(med["yade"] / med["liggghts"], 3)}
    print("SUMMARY " + json.dumps(summary), flush=True)
    shutil.rmtree(folder, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
