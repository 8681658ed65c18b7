"""A run's snapshots as VTK files for ParaView: one animation of the bed and the turning drum.

    /usr/bin/python3 -m analysis.vtk_export STUDY|RUN_DIR [--seed K] [--results DIR] [--every K]
                                            [--out DIR]                    (./run_all.sh vtk)

Writes into RUN_DIR/vtk/ (or --out, for one run): for every K-th snapshot `spheres_NNNNNN.vtp`
(points at the sphere centres with point data radius [m] (float32), species (uint8: 0 small,
1 large), id (int32: the particle's place in the run's arrays, the same in every frame), and
velocity [m/s] and angular_velocity [rad/s] when the snapshot has them (a thinned folder's compact
snapshots have neither); field data t [s] and rev) and `drum_NNNNNN.vtp` (the shell's strips and,
with end walls, the two end discs, at the drum's angle at that time: the polygon's vertex k at
polar angle 2 pi k / sides - omega t in the x-z plane), plus `run.pvd`, a collection with the
snapshots' times, which ParaView opens as one animation (show spheres with the Glyph filter:
glyph type Sphere, scale array radius, scale factor 2). Written by VTK's own
vtkXMLPolyDataWriter: binary, appended, zlib-compressed, each array in the type it has in the
snapshot (docs/storage.md gives the bytes per frame).
"""
import argparse
import math
import os
import shutil
import sys

import numpy as np

from analysis import runs
from yade_scripts import layout

# how to look at the files, printed after an export
HOW_TO_VIEW = ("open {pvd} in ParaView; spheres: Filters > Glyph, glyph type Sphere, scale array radius, "
               "scale factor 2, colour by species")


def write_polydata(path, points, point_data=None, polys=None, field_data=None):
    """A .vtp file through vtkXMLPolyDataWriter (binary, appended, zlib), atomically: points (n,3),
    point data {name: (n,) or (n,3) array, kept in its type}, polygons (lists of vertex indices; a
    vertex per point when there are none), field data {name: number}."""
    from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray
    from vtkmodules.vtkCommonCore import vtkPoints
    from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData
    from vtkmodules.vtkIOXML import vtkXMLPolyDataWriter

    points = np.ascontiguousarray(points)
    poly = vtkPolyData()
    pts = vtkPoints()
    pts.SetData(numpy_to_vtk(points, deep=True))
    poly.SetPoints(pts)
    cells = vtkCellArray()
    if polys:
        offsets = np.concatenate([[0], np.cumsum([len(p) for p in polys])])
        connectivity = np.concatenate([np.asarray(p) for p in polys])
    else:
        offsets, connectivity = np.arange(len(points) + 1), np.arange(len(points))
    cells.SetData(numpy_to_vtkIdTypeArray(offsets.astype(np.int64), deep=True),
                  numpy_to_vtkIdTypeArray(connectivity.astype(np.int64), deep=True))
    (poly.SetPolys if polys else poly.SetVerts)(cells)
    for name, values in (point_data or {}).items():
        arr = numpy_to_vtk(np.ascontiguousarray(values), deep=True)
        arr.SetName(name)
        poly.GetPointData().AddArray(arr)
    for name, value in (field_data or {}).items():
        arr = numpy_to_vtk(np.array([value], dtype=np.float64), deep=True)
        arr.SetName(name)
        poly.GetFieldData().AddArray(arr)

    def write(tmp):
        w = vtkXMLPolyDataWriter()
        w.SetFileName(tmp)
        w.SetInputData(poly)
        w.SetDataModeToAppended()
        w.EncodeAppendedDataOff()  # raw binary, not base64
        w.SetCompressorTypeToZLib()
        if w.Write() != 1:
            raise OSError(f"vtkXMLPolyDataWriter could not write {tmp}")
    layout.atomic_write(path, write)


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


# what the export reads of the resolved study (the drum it draws)
VTK_PARAMS = ("D", "L", "omega", "cylinder_segments", "boundary")


def export(run_dir, every=1, out=None):
    """Every `every`-th snapshot of a run as .vtp files and run.pvd in `out` (RUN_DIR/vtk by default).
    Returns (the folder, the frames written). The frames are written into a temporary folder beside
    `out` and moved into it only when all of them and run.pvd are: a damaged snapshot, a full disk or
    a kill leaves `out` as it was (frames without their run.pvd never)."""
    meta = runs.load_meta(run_dir, keys=("params",), params=VTK_PARAMS)
    params = meta["params"]
    out = out or os.path.join(run_dir, "vtk")
    parent = os.path.dirname(os.path.abspath(out))
    os.makedirs(parent, exist_ok=True)
    layout.remove_stale_temporaries(parent)  # a killed export's temporary folder
    work = layout.temp_path(os.path.abspath(out))
    os.makedirs(work)
    try:
        entries = write_frames(run_dir, params, every, work)
        os.makedirs(out, exist_ok=True)
        for name in sorted(os.listdir(work), key=lambda n: n == "run.pvd"):  # run.pvd last
            os.replace(os.path.join(work, name), os.path.join(out, name))
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return out, len(entries)


def write_frames(run_dir, params, every, out):
    """The frames of write_polydata and run.pvd into the folder out; returns [(t, stem)]."""
    entries = []
    for k, path in enumerate(runs.snapshot_paths(run_dir)):
        if k % every:
            continue
        s = runs.load_snapshot(path)
        stem = f"{layout.snapshot_index(path):06d}"
        data = {"radius": s["radius"], "species": s["species"].astype(np.uint8),
                "id": np.arange(len(s["radius"]), dtype=np.int32)}
        for name, key in (("velocity", "vel"), ("angular_velocity", "ang_vel")):
            if key in s:
                data[name] = s[key]
        t, rev = float(s["t"]), float(s["rev"])
        write_polydata(os.path.join(out, f"spheres_{stem}.vtp"), s["pos"], data, field_data={"t": t, "rev": rev})
        points, polys = drum_geometry(params, t)
        write_polydata(os.path.join(out, f"drum_{stem}.vtp"), points, polys=polys, field_data={"t": t, "rev": rev})
        entries.append((t, stem))
    lines = ['<?xml version="1.0"?>', '<VTKFile type="Collection" version="1.0">', "<Collection>"]
    for t, stem in entries:
        lines.append(f'<DataSet timestep="{t:.9g}" part="0" file="spheres_{stem}.vtp"/>')
        lines.append(f'<DataSet timestep="{t:.9g}" part="1" file="drum_{stem}.vtp"/>')
    lines += ["</Collection>", "</VTKFile>"]
    layout.write_text(os.path.join(out, "run.pvd"), "\n".join(lines) + "\n")
    return entries


def main(argv=None):
    ap = argparse.ArgumentParser(prog="vtk_export", description=__doc__.split("\n\n")[0])
    ap.add_argument("study", help="a study's name (its runs under --results) or a run folder")
    ap.add_argument("--seed", type=int, default=None, help="one seed of the study (default: every seed)")
    ap.add_argument("--results", default=layout.RESULTS, help="the results folder the run folders are in (default: results/ of the project)")
    ap.add_argument("--every", type=int, default=1, help="every K-th snapshot (default 1: all)")
    ap.add_argument("--out", default=None, help="folder (default RUN_DIR/vtk; one run only)")
    args = ap.parse_args(argv)
    if args.every < 1:
        print(f"vtk_export: --every = {args.every}: must be >= 1", file=sys.stderr)
        return 2
    dirs = runs.run_dirs(args.study, args.results, args.seed)
    if not dirs:
        print(f"vtk_export: {runs.no_runs(args.study, args.results, args.seed)}", file=sys.stderr)
        return 2
    if args.out and len(dirs) > 1:
        print(f"vtk_export: --out is for one run; {args.study} has {len(dirs)} (give --seed)", file=sys.stderr)
        return 2
    for d in dirs:
        runs.check_out(args.out or os.path.join(d, "vtk"), folder=True)
    for d in dirs:
        runs.not_while_thinning(d)
        out, n = export(d, args.every, args.out)
        print(f"vtk_export: {n} snapshots written to {out}; " + HOW_TO_VIEW.format(pvd=os.path.join(out, "run.pvd")))
    return 0


if __name__ == "__main__":
    sys.exit(runs.cli("vtk_export", main))
