"""A run's snapshots as VTK files for ParaView: one animation of the bed and the turning drum.

    /usr/bin/python3 -m analysis.vtk_export RUN_DIR [--every K] [--out DIR]    (./run_all.sh vtk)

Writes into RUN_DIR/vtk/ (or --out): for every K-th snapshot `spheres_NNNNNN.vtp` (points at
the sphere centres with point data radius [m], species (0 small, 1 large), and velocity [m/s]
and angular_velocity [rad/s] when the snapshot has them: a thinned folder's compact snapshots
have neither) and `drum_NNNNNN.vtp` (the shell's
strips and, with end walls, the two end discs, at the drum's angle at that time: the
polygon's vertex k at polar angle 2 pi k / sides - omega t in the x-z plane), plus
`run.pvd`, a collection with the snapshots' times, which ParaView opens as one animation
(show spheres with the Glyph filter, scale by radius, factor 2). Plain numpy, XML ASCII.
"""
import argparse
import math
import os
import sys

import numpy as np

from analysis import runs
from yade_scripts import layout


def _array(name, values, components):
    flat = " ".join(f"{v:.9g}" for v in np.asarray(values, dtype=float).ravel())
    return (f'<DataArray type="Float64" Name="{name}" NumberOfComponents="{components}" format="ascii">'
            f"{flat}</DataArray>")


def write_polydata(path, points, point_data=None, polys=None):
    """A .vtp file: points (n,3), optional point data {name: (n,) or (n,3)}, optional polygons
    (list of vertex index lists); vertices are written for the points when there are no polygons."""
    points = np.asarray(points, dtype=float)
    n = len(points)
    lines = ['<?xml version="1.0"?>', '<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian">',
             "<PolyData>"]
    if polys:
        conn = " ".join(str(i) for p in polys for i in p)
        offsets = " ".join(str(v) for v in np.cumsum([len(p) for p in polys]))
        lines.append(f'<Piece NumberOfPoints="{n}" NumberOfVerts="0" NumberOfLines="0" NumberOfStrips="0" '
                     f'NumberOfPolys="{len(polys)}">')
    else:
        conn, offsets = " ".join(str(i) for i in range(n)), " ".join(str(i + 1) for i in range(n))
        lines.append(f'<Piece NumberOfPoints="{n}" NumberOfVerts="{n}" NumberOfLines="0" NumberOfStrips="0" '
                     'NumberOfPolys="0">')
    lines.append("<PointData>")
    for name, values in (point_data or {}).items():
        values = np.asarray(values)
        lines.append(_array(name, values, 1 if values.ndim == 1 else values.shape[1]))
    lines += ["</PointData>", "<Points>", _array("Points", points, 3), "</Points>"]
    cells = "Polys" if polys else "Verts"
    lines += [f"<{cells}>", f'<DataArray type="Int64" Name="connectivity" format="ascii">{conn}</DataArray>',
              f'<DataArray type="Int64" Name="offsets" format="ascii">{offsets}</DataArray>', f"</{cells}>"]
    lines += ["</Piece>", "</PolyData>", "</VTKFile>"]
    with open(path + ".part", "w") as f:
        f.write("\n".join(lines) + "\n")
    os.replace(path + ".part", path)


def drum_geometry(params, t):
    """Points and polygons of the shell (strips) and, with end walls, the two end discs at time t."""
    n, R, L = params["cylinder_segments"], params["D"] / 2, params["L"]
    theta = 2 * math.pi * np.arange(n) / n - params["omega"] * t
    ring = np.stack([R * np.cos(theta), np.zeros(n), R * np.sin(theta)], axis=1)
    front, back = ring + [0, -L / 2, 0], ring + [0, L / 2, 0]
    points = np.concatenate([front, back])
    polys = [[k, (k + 1) % n, n + (k + 1) % n, n + k] for k in range(n)]
    if params["boundary"] == "walls":
        polys += [list(range(n)), list(range(n, 2 * n))]
    return points, polys


def export(run_dir, every=1, out=None):
    meta = runs.load_meta(run_dir)
    params = meta["params"]
    out = out or os.path.join(run_dir, "vtk")
    os.makedirs(out, exist_ok=True)
    entries = []
    for k, path in enumerate(runs.snapshot_paths(run_dir)):
        if k % every:
            continue
        s = runs.load_snapshot(path)
        stem = f"{layout.snapshot_index(path):06d}"
        data = {"radius": s["radius"], "species": s["species"].astype(float)}
        for name, key in (("velocity", "vel"), ("angular_velocity", "ang_vel")):
            if key in s:
                data[name] = s[key]
        write_polydata(os.path.join(out, f"spheres_{stem}.vtp"), s["pos"], data)
        points, polys = drum_geometry(params, float(s["t"]))
        write_polydata(os.path.join(out, f"drum_{stem}.vtp"), points, polys=polys)
        entries.append((float(s["t"]), stem))
    lines = ['<?xml version="1.0"?>', '<VTKFile type="Collection" version="1.0">', "<Collection>"]
    for t, stem in entries:
        lines.append(f'<DataSet timestep="{t:.9g}" part="0" file="spheres_{stem}.vtp"/>')
        lines.append(f'<DataSet timestep="{t:.9g}" part="1" file="drum_{stem}.vtp"/>')
    lines += ["</Collection>", "</VTKFile>"]
    with open(os.path.join(out, "run.pvd"), "w") as f:
        f.write("\n".join(lines) + "\n")
    return out, len(entries)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="vtk_export", description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir")
    ap.add_argument("--every", type=int, default=1, help="every K-th snapshot (default 1: all)")
    ap.add_argument("--out", default=None, help="folder (default RUN_DIR/vtk)")
    args = ap.parse_args(argv)
    if args.every < 1:
        print(f"vtk_export: --every = {args.every}: must be >= 1", file=sys.stderr)
        return 2
    if not layout.is_run_dir(args.run_dir):
        print(f"vtk_export: {args.run_dir}: not a run folder (no {layout.META})", file=sys.stderr)
        return 2
    runs.not_while_thinning(args.run_dir)
    out, n = export(args.run_dir, args.every, args.out)
    print(f"vtk_export: {n} snapshots written to {out} (open {os.path.join(out, 'run.pvd')} in ParaView)")
    return 0


if __name__ == "__main__":
    sys.exit(runs.cli("vtk_export", main))
