"""The contract between the simulation and the analysis (yade_scripts/layout.py): the plugins
book the energies it names, nothing else spells a run folder's file names, and the names give
the columns the committed runs have."""
import ast
import os
import re

import pytest

from conftest import ROOT, case_result
from yade_scripts import layout


def test_both_engines_book_the_contracts_energy_names():
    got = case_result("names")
    assert got["fused"] == layout.ENERGY_NAMES
    assert got["interaction_loop"] == layout.ENERGY_NAMES
    assert got["contact_counts"] == len(layout.CONTACT_CLASSES)
    assert got["spheres_on_walls"] == 4  # cylinder (small, large), end walls (small, large)
    # the engine names its timed sections (benchmark.py reads them; no copy on this side)
    assert len(got["sections"]) == got["section_times"] == len(set(got["sections"])) and "pairs" in got["sections"]


def test_a_new_energy_term_is_one_row_of_the_table(monkeypatch):
    """A term added to layout.ENERGY_TERMS (as after a new row of SchaeferLaw.hpp's table) gets its
    column at the end of a run's columns, its rate in every row, its share of its group, the totals
    and the energy balance, with nothing else changed: the recipe of docs/simulation.md."""
    from yade_scripts import recorders

    rolling = layout.EnergyTerm("diss_rolling_ss", layout.DISSIPATED, "diss_rolling_ss", layout.class_dissipation("ss"))
    terms = layout.ENERGY_TERMS + [rolling]
    assert layout.columns_of(layout.ENERGY_TERMS) == layout.COLUMNS
    assert layout.columns_of(terms) == layout.COLUMNS + ["diss_rolling_ss"]
    before = {t.name: 0.0 for t in terms}
    now = {t.name: 2.0 for t in terms}  # every term 2 J over the row: 4 W at dt_row 0.5 s
    plain = recorders.make_row(1.0, 1.0, 0.5, now, before, (0.0, 0.0, 0.0))
    closure = recorders.energy_closure(now, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    monkeypatch.setattr(layout, "ENERGY_TERMS", terms)
    row = recorders.make_row(1.0, 1.0, 0.5, now, before, (0.0, 0.0, 0.0))
    assert row["diss_rolling_ss"] == 4.0
    assert row[layout.class_dissipation("ss")] == plain[layout.class_dissipation("ss")] + 4.0 == 12.0
    assert row[layout.DISS_TOTAL] == plain[layout.DISS_TOTAL] + 4.0
    assert {k: v for k, v in row.items() if k not in ("diss_rolling_ss", layout.class_dissipation("ss"), layout.DISS_TOTAL)} \
        == {k: v for k, v in plain.items() if k not in (layout.class_dissipation("ss"), layout.DISS_TOTAL)}
    new = recorders.energy_closure(now, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert new["dissipation_J"] == closure["dissipation_J"] + 2.0 and new["work_walls_J"] == closure["work_walls_J"]


def test_energy_names_hold_the_balance_and_the_wall_split():
    assert layout.TRACKED == [n for n in layout.ENERGY_NAMES if n != layout.ELASTIC]
    # every term's rate has a column of its own or a group; each column a run has is named once
    assert all(t.column or t.group for t in layout.ENERGY_TERMS if t.role != layout.STORED)
    assert [t.name for t in layout.ENERGY_TERMS if t.role == layout.STORED] == [layout.ELASTIC]
    assert len(layout.DISSIPATION_CLASS_NAMES) == 2 * len(layout.ENERGY_CLASSES)
    assert set(layout.WALL_WORK.values()) < set(layout.ENERGY_NAMES)
    assert len(set(layout.COLUMNS)) == len(layout.COLUMNS)
    # each wall class's split has a column per wall kind, and the end part is booked by the law
    for c in layout.WALL_CLASSES:
        assert {layout.wall_split(c, w) for w in layout.WALLS} <= set(layout.COLUMNS)
        assert {layout.dissipation_name(k, c, "end") for k in layout.DISSIPATION_KINDS} <= set(layout.ENERGY_NAMES)


@pytest.mark.parametrize("run", ["demo/seed0", "scaled_d100/seed0", "paper/seed0"])
def test_committed_runs_have_the_contracts_columns(run):
    with open(os.path.join(layout.RESULTS, run, layout.TIMESERIES)) as f:
        assert f.readline().rstrip("\n").split(",") == layout.COLUMNS


def test_run_dir_and_snapshot_names_round_trip():
    d = layout.run_dir("res", "paper", 12)
    assert d == os.path.join("res", "paper", "seed12") and layout.seed_of(d) == 12
    assert layout.seed_of("res/paper/seedling") is None
    assert layout.snapshot_index(layout.snapshot_name(417)) == 417
    for other in ("snap_00001.npz", "snap_000001.npz.part", "notes.txt", "snap_abcdef.npz"):
        assert layout.snapshot_index(other) is None


FOLDER_FILES = [getattr(layout, n) for n in ("META", "TIMESERIES", "SETTLED", "SETTLING", "CHECKPOINT", "PREV_CHECKPOINT",
                                             "LOCK", "ORDER_PARAMETERS", "ANALYSIS", "ANALYSIS_PENDING", "BED_PROFILES", "WALL_CONTACTS",
                                             "REPOSE_PROFILE", "DISSIPATION_SMOOTHED", "POWER_SMOOTHED")]


def code_files():
    """Every Python file of the package's code, its subfolders (analysis/claims/) included."""
    for folder in ("yade_scripts", "analysis", "benchmarks"):
        for here, dirs, names in os.walk(os.path.join(ROOT, folder)):
            dirs.sort()
            for name in sorted(names):
                if name.endswith(".py") and name != "layout.py":
                    yield os.path.relpath(os.path.join(here, name), ROOT)


def string_literals(path):
    """The strings of a Python file's code, docstrings left out; an f-string with {} for each of
    its fields."""
    tree = ast.parse(open(os.path.join(ROOT, path)).read())
    skip = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                skip.add(id(first.value))
        if isinstance(node, ast.JoinedStr):
            skip |= {id(v) for v in node.values}
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.JoinedStr):
            out.append("".join(v.value if isinstance(v, ast.Constant) else "{}" for v in node.values))
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in skip:
            out.append(node.value)
    return out


def seed_folders_built_by_hand(path):
    """os.path.join(..., f"seed{k}", ...) calls: run folders made without layout.run_dir."""
    tree = ast.parse(open(os.path.join(ROOT, path)).read())
    return [ast.unparse(n)[:70] for n in ast.walk(tree)
            if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute) and n.func.attr == "join"
            and any(isinstance(a, ast.JoinedStr) and a.values and isinstance(a.values[0], ast.Constant)
                    and a.values[0].value.startswith(layout.SEED_PREFIX) for a in n.args)]


NAMES = "|".join(re.escape(f) for f in FOLDER_FILES + ["snap_"])
# a path, not a sentence (messages may name the files): a file name alone or at the end of a path
PATH_IN_CODE = re.compile(rf"^[^\s]*(?:{NAMES})[^\s]*$")
PATH_IN_SHELL = re.compile(rf"/(?:{NAMES})|/seed(?:\$\w+|\d+)(?:/|\"|$)")


def test_in_project_goes_by_whole_folder_names(monkeypatch, tmp_path):
    """A neighbouring folder whose name begins like the project's (<root>2) is outside it; a string
    prefix test (str.startswith) would take it in."""
    root = tmp_path / "drum"
    (root / "studies").mkdir(parents=True)
    monkeypatch.setattr(layout, "ROOT", str(root))
    assert layout.in_project(str(root))
    assert layout.in_project(str(root / "studies" / "x.toml"))
    assert layout.in_project(str(root / "studies" / ".." / "results"))
    assert not layout.in_project(str(tmp_path / "drum2" / "x.toml"))
    assert not layout.in_project(str(root / ".." / "other"))
    assert not layout.in_project(str(tmp_path))
    monkeypatch.chdir(root / "studies")  # a relative path is read from the working folder
    assert layout.in_project("x.toml") and not layout.in_project("../../drum2/x.toml")


def test_no_code_but_the_contract_spells_a_run_folder_path():
    offenders = [f"{path}: {s[:70]!r}" for path in code_files() for s in string_literals(path) if PATH_IN_CODE.search(s)]
    offenders += [f"{path}: {c}" for path in code_files() for c in seed_folders_built_by_hand(path)]
    for k, line in enumerate(open(os.path.join(ROOT, "run_all.sh")), 1):
        if not line.lstrip().startswith("#") and PATH_IN_SHELL.search(line):
            offenders.append(f"run_all.sh:{k}: {line.strip()[:70]}")
    assert not offenders, "run folder paths spelled outside yade_scripts/layout.py:\n" + "\n".join(offenders)


def test_the_launcher_sets_the_only_import_path():
    """yade_scripts is a package: no module of it, of the analysis or of the benchmarks puts a
    folder on sys.path (the launcher puts the project root, tests/conftest.py the same)."""
    offenders = [p for p in code_files() if p != os.path.join("yade_scripts", "launch.py")
                 and "sys.path.insert" in open(os.path.join(ROOT, p)).read()]
    assert not offenders


def _keywords_of_calls(path, method):
    """The keyword names of every call of .method(...) in a source file."""
    tree = ast.parse(open(path).read())
    return {k.arg for node in ast.walk(tree) if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
            and node.func.attr == method for k in node.keywords if k.arg}


def test_the_meta_json_reference_is_the_codes():
    """docs/meta_json.md is made from run_meta.META_KEYS and SESSION_KEYS; every key a run writes
    (new_meta, new_session, Record.write / progress / end_session, thin's) and every key of the
    committed runs' meta.json is one of them."""
    from yade_scripts import run_meta, study

    assert open(os.path.join(ROOT, "docs", "meta_json.md")).read() == run_meta.meta_keys_markdown()
    name, p, chain = study.load("demo")
    meta = run_meta.new_meta(name, chain, p, 0, "2023.02a", "abc", 8, 1, 1e-6, run_meta.Schedule(p, 1.0))
    assert set(meta) <= set(run_meta.META_KEYS)
    assert set(run_meta.new_session(p, 0.0, 1.0, "abc", "law", 1)) <= set(run_meta.SESSION_KEYS)
    sources = [os.path.join(ROOT, "yade_scripts", f) for f in ("run_record.py", "run_study.py")]
    written = set().union(*(_keywords_of_calls(f, "write") | _keywords_of_calls(f, "progress") for f in sources))
    assert written and written - {"rev", "closure", "rows", "snaps"} <= set(run_meta.META_KEYS)
    # progress's own arguments are named as meta.json keys inside it: those must be listed too
    assert {"revolutions_done", "energy_closure", "rows_written", "snapshots_written", "finished"} <= set(run_meta.META_KEYS)
    ended = set().union(*(_keywords_of_calls(f, "end_session") for f in sources))
    assert ended and ended <= set(run_meta.SESSION_KEYS)
    thin = ast.parse(open(os.path.join(ROOT, "analysis", "thin.py")).read())
    assigned = {n.slice.value for n in ast.walk(thin) if isinstance(n, ast.Subscript) and isinstance(n.ctx, ast.Store)
                and isinstance(n.value, ast.Name) and n.value.id == "meta" and isinstance(n.slice, ast.Constant)}
    assert assigned and assigned <= set(run_meta.META_KEYS)
    for path in sorted(__import__("glob").glob(os.path.join(layout.RESULTS, "*", "seed*", layout.META))):
        m = layout.read_meta(os.path.dirname(path))
        assert set(m) <= set(run_meta.META_KEYS), (path, set(m) - set(run_meta.META_KEYS))
        for s in m["sessions"]:
            assert set(s) <= set(run_meta.SESSION_KEYS), (path, set(s) - set(run_meta.SESSION_KEYS))


def test_the_derived_energy_columns_are_spelled_in_the_contract_only():
    """diss_total, power_total, diss_walls, power_cylinder and power_end_walls are layout's
    constants: no other module of the code spells one as a string (in an f-string's text either)."""
    derived = {layout.DISS_TOTAL, layout.POWER_TOTAL, layout.DISS_WALLS, layout.POWER_CYLINDER, layout.POWER_END_WALLS}
    offenders = [f"{path}: {s!r}" for path in code_files() for s in string_literals(path)
                 if any(re.search(rf"(?<![\w]){name}(?![\w])", s) for name in derived)]
    assert not offenders, "derived energy columns spelled outside yade_scripts/layout.py:\n" + "\n".join(offenders)
