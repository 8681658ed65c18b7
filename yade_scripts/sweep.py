"""A sweep: one study file per combination of the values given, each extending the base study.

    /usr/bin/python3 -m yade_scripts.sweep STUDY --set KEY=V1,V2 [--set KEY=V1,V2 ...] [--folder DIR]
    (./run_all.sh sweep STUDY --set ... [-j N] [--slurm] [--dry-run] runs them and compares them)

Each value is read as TOML (0.3, 2, "walls", true); a combination's file is
studies/sweeps/<STUDY>/<STUDY>-<key>-<value>[-<key>-<value>...].toml, holding `extends` and its
keys. Every combination is validated (study.load) before any file is written: a bad key or value
ends the sweep with exit 2, naming the combination, and nothing written. A file already there
with other content is not overwritten (exit 2). Prints the files, one a line. Plain Python.
"""
import argparse
import itertools
import os
import re
import sys
import tomllib

from yade_scripts import layout, study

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
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(v)


def slug(v):
    """A value as a piece of a file name: '-' as 'm' (the pieces are joined by '-'), others '_'."""
    return re.sub(r"[^A-Za-z0-9.]+", "_", str(v).replace("-", "m")).strip("_")


def combinations(base, sets, folder=None):
    """[(path, text)] of every combination of the --set values, each validated (StudyError naming the
    combination when one is not a valid study)."""
    name, _, _ = study.load(base)
    base_path = study.study_path(base)
    keys = [k for k, _ in sets]
    if len(set(keys)) != len(keys):
        raise study.StudyError(f"--set: a key given twice ({', '.join(keys)})")
    folder = folder or os.path.join(SWEEPS, name)
    out = []
    for values in itertools.product(*(v for _, v in sets)):
        file_name = "-".join([name] + [f"{k}-{slug(v)}" for k, v in zip(keys, values)]) + ".toml"
        path = os.path.join(folder, file_name)
        extends = os.path.relpath(base_path, folder)
        text = (f"# sweep of {name}: written by yade_scripts/sweep.py\nextends = {toml_value(extends)}\n"
                + "".join(f"{k} = {toml_value(v)}\n" for k, v in zip(keys, values)))
        study.load_with(base, dict(zip(keys, values)),
                        where=f"{file_name} ({', '.join(f'{k} = {v!r}' for k, v in zip(keys, values))})")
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
    ap = argparse.ArgumentParser(prog="python3 -m yade_scripts.sweep", description=__doc__.split("\n\n")[0])
    ap.add_argument("study")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=V1,V2", help="a key and its values")
    ap.add_argument("--folder", default=None, help="where the study files go (default studies/sweeps/STUDY)")
    args = ap.parse_args(argv)
    try:
        if not args.set:
            raise study.StudyError("give at least one --set KEY=V1,V2")
        files = write(combinations(args.study, [parse_set(s) for s in args.set], args.folder))
    except study.StudyError as e:
        print(f"sweep: {e}; nothing written", file=sys.stderr)
        return 2
    print("\n".join(files))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
