"""A sweep: one study file per combination of the values given, each extending the base study.

    /usr/bin/python3 -m yade_scripts.sweep STUDY --set KEY=V1,V2 [--set KEY=V1,V2 ...] [--folder DIR]
    (./run_all.sh sweep STUDY --set ... [-j N] [--slurm] [--dry-run] runs them and compares them)

Each value is read as TOML (0.3, 2, "walls", true); a combination's file is
studies/sweeps/<STUDY>/<STUDY>-<key>-<value>[-<key>-<value>...].toml, holding `extends` and its
keys; `extends` is relative where the base study and the sweep's folder both lie in the project
(they move with it), else the base's absolute path. Every combination is validated (study.load)
before any file is written: a bad key or value ends the sweep with exit 2, naming the
combination, and nothing written. A file already there with other content is not overwritten
(exit 2). Prints the files, one a line. Plain Python.
"""
import argparse
import itertools
import json
import os
import re
import sys
import tomllib

from yade_scripts import layout, run_control, study
from yade_scripts import run_study  # the runs' particle guard (no YADE needed to import it)

SWEEPS = os.path.join(layout.ROOT, "studies", "sweeps")


def parse_set(text):
    """'KEY=V1,V2' -> (key, [values]); each value read as TOML."""
    key, sep, values = text.partition("=")
    if not sep or not key.strip() or not values.strip():
        raise study.StudyError(f"--set {text!r}: must be KEY=V1,V2,...")
    parsed = []
    for raw in values.split(","):
        try:
            parsed.append(tomllib.loads(f"v = {raw.strip()}")["v"])
        except tomllib.TOMLDecodeError:
            parsed.append(raw.strip())  # a bare word: a string
    return key.strip(), parsed


def toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):  # a TOML basic string: JSON's escapes (a newline, a quote, a control character) are TOML's
        return json.dumps(v)
    return repr(v)


def slug(v):
    """A value as a piece of a file name: '-' as 'm' (the pieces are joined by '-'), others '_'."""
    return re.sub(r"[^A-Za-z0-9.]+", "_", str(v).replace("-", "m")).strip("_")


def combinations(base, sets, folder=None, max_particles=None):
    """[(path, text)] of every combination of the --set values, each validated (StudyError naming the
    combination when one is not a valid study, is above max_particles, or would share its file name
    with another; a key that is not a study key, or a value given twice, is refused first). Each
    file's description is the base's with the combination's values."""
    name, params, _ = study.load(base)
    base_path = study.study_path(base)
    keys = [k for k, _ in sets]
    if len(set(keys)) != len(keys):
        raise study.StudyError(f"--set: a key given twice ({', '.join(keys)})")
    # a float key's integers are its floats (as study.validate reads them): 2 and 2.0 are one value
    sets = [(k, [float(v) if study.SCHEMA.get(k, (None,))[0] is float and type(v) is int else v for v in values])
            for k, values in sets]
    for key, values in sets:
        if key not in study.SCHEMA or key == "description":  # 'extends' and the like: no run could read the files
            raise study.StudyError(f"--set {key}=...: not a study key a sweep can vary (the keys: "
                                   f"{', '.join(k for k in sorted(study.SCHEMA) if k != 'description')})")
        repeated = sorted({repr(v) for v in values if values.count(v) > 1})
        if repeated:
            raise study.StudyError(f"--set {key}: {', '.join(repeated)} given twice (each combination runs once)")
    folder = folder or os.path.join(SWEEPS, name)
    in_project = layout.in_project(base_path) and layout.in_project(folder)
    out, named = [], {}
    for values in itertools.product(*(v for _, v in sets)):
        file_name = "-".join([name] + [f"{k}-{slug(v)}" for k, v in zip(keys, values)]) + ".toml"
        said = ", ".join(f"{k} = {v!r}" for k, v in zip(keys, values))
        if file_name in named:  # 0.3 and 0.30, or 'a b' and 'a_b': one file for two combinations
            raise study.StudyError(f"--set: {named[file_name]} and {said} would both be {file_name}; give values "
                                   "that differ in their file names")
        named[file_name] = said
        path = os.path.join(folder, file_name)
        extends = os.path.relpath(base_path, folder) if in_project else os.path.abspath(base_path)
        description = f"{params.get('description', name)}; sweep: {said}"
        text = (f"# sweep of {name}: written by yade_scripts/sweep.py\nextends = {toml_value(extends)}\n"
                f"description = {toml_value(description)}\n"
                + "".join(f"{k} = {toml_value(v)}\n" for k, v in zip(keys, values)))
        resolved = study.load_with(base, dict(zip(keys, values)), where=f"{file_name} ({said})")
        if max_particles is not None:
            run_study.refuse_too_large(f"{file_name} ({said})", resolved, max_particles)
        out.append((path, text))
    return out


def write(combos):
    """Write the files (refusing one there with other content); returns their paths."""
    for path, text in combos:
        if os.path.exists(path) and open(path).read() != text:
            raise study.StudyError(f"{path} exists with other content: not overwritten (move it aside, or sweep "
                                   "with --folder)")
    for path, text in combos:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        if not os.path.exists(path):
            layout.write_text(path, text)
    return [p for p, _ in combos]


def main(argv):
    run_control.quiet_when_closed()  # its text may be read by `| head`
    ap = argparse.ArgumentParser(prog="python3 -m yade_scripts.sweep", description=__doc__.split("\n\n")[0])
    ap.add_argument("study")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=V1,V2", help="a key and its values")
    ap.add_argument("--folder", default=None, help="where the study files go (default studies/sweeps/STUDY)")
    ap.add_argument("--max-particles", type=int, default=run_study.MAX_PARTICLES,
                    help=f"refuse a combination with more particles (the runs' guard, {run_study.MAX_PARTICLES:,})")
    ap.add_argument("--dry-run", action="store_true", help="print each file's path and text; write and run nothing")
    args = ap.parse_args(argv)
    try:
        if not args.set:
            raise study.StudyError("give at least one --set KEY=V1,V2")
        combos = combinations(args.study, [parse_set(s) for s in args.set], args.folder, args.max_particles)
        if args.dry_run:
            for path, text in combos:
                print(f"# {path}\n{text}")
            return 0
        files = write(combos)
    except study.StudyError as e:
        print(f"sweep: {e}; nothing written", file=sys.stderr)
        return 2
    except OSError as e:  # an unwritable --folder
        print(f"sweep: {e.filename or args.folder}: {e.strerror}; nothing written", file=sys.stderr)
        return 2
    print("\n".join(files))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
