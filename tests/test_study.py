"""Study files: the paper's values, Froude similarity of the scaled drums, validation errors."""
import math

import pytest

from yade_scripts import study
from conftest import ROOT, run_yade


def test_paper_study_has_the_papers_values():
    _, p, _ = study.load("paper")
    assert (p["D"], p["L"], p["omega"]) == (0.300, 0.220, math.pi / 2)
    assert (p["radius_small"], p["radius_large"], p["number_ratio"]) == (0.002, 0.004, 8)
    assert (p["kn"], p["restitution"], p["eta_t"], p["mu"]) == (125.0, 0.1, 1.0, 0.5)
    assert (p["dt"], p["density"], p["fill_fraction"], p["boundary"]) == (5e-6, 2500.0, 0.25, "walls")
    assert len(p["seeds"]) == 11


@pytest.mark.parametrize("name", ["scaled_d100", "scaled_d150", "demo", "smoke", "mono_small", "periodic"])
def test_scaled_studies_are_froude_similar(name):
    _, paper, _ = study.load("paper")
    _, p, _ = study.load(name)
    assert p["L"] / p["D"] == pytest.approx(paper["L"] / paper["D"], rel=1e-12)
    assert p["omega"] ** 2 * p["D"] == pytest.approx(paper["omega"] ** 2 * paper["D"], rel=1e-12)
    for k in ("radius_small", "radius_large", "kn", "restitution", "eta_t", "mu", "dt", "density"):
        assert p[k] == paper[k], k


def write(tmp_path, text, name="bad.toml"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize("line, words", [
    ("diamter = 0.1", ["unknown key", "diamter"]),
    ("omgea = 1.0", ["unknown key", "omgea", "did you mean 'omega'?"]),
    ("D = 'wide'", ["D", "'wide'", "float"]),
    ("gravity = [0, 0, 9.81]", ["gravity = [0, 0, 9.81]", "must be of type float (>= 0)"]),  # a magnitude
    ("species = ['small', 'large']", ["species", "of type str (one of 'bidisperse', 'small', 'large')"]),
    ("D = -0.1", ["D", "-0.1", "> 0"]),
    ("radius_small = 0", ["radius_small", "0"]),
    ("fill_fraction = 0.9", ["fill_fraction", "does not fit", "lower fill_fraction to"]),
    ("dt = 1e-4", ["dt", "0.0001", "stability"]),
    ("seeds = [1, -2]", ["seeds"]),
    ("boundary = 'open'", ["boundary", "'open'"]),
    ("seeds = [0, 0]", ["seeds", "[0, 0]", "distinct"]),
    ("density = inf", ["density", "inf", "finite"]),
    ("mu = inf", ["mu", "inf", "finite"]),
    ("gravity = inf", ["gravity", "inf", "finite"]),
    ("D = inf", ["D", "inf", "finite"]),
    ("revolutions = inf", ["revolutions", "inf", "finite"]),
    ("D = nan", ["D", "nan", "finite"]),
    ("snapshots_per_rev = 300", ["snapshots_per_rev", "300", "divide", "200"]),
    ("snapshots_per_rev = 16", ["snapshots_per_rev", "16", "divide"]),
    ("omega = 30.0", ["omega", "30.0", "centrifuge"]),
    ("omega = 5e-324", ["omega = 5e-324", "time steps a revolution", "1e+09"]),  # the audit's OverflowError
    ("omega = 1e-300", ["omega = 1e-300", "time steps a revolution"]),  # stepped for ever without a row
    ("dt = 1e-300", ["dt = 1e-300", "time steps a revolution"]),
    ("timeseries_per_rev = 1000000000\nsnapshots_per_rev = 40", ["timeseries_per_rev = 1000000000", "at most one row"]),
    ("fused_shell = 'triangles'", ["fused_shell", "'triangles'", "'facet_triangles'"]),
    ("fused_shell = 'facet_triangles'\nboundary = 'periodic'\naxial_segments = 4",
     ["fused_shell", "'facet_triangles'", "walled", "'periodic'"]),
])
def test_validation_names_key_and_value(tmp_path, line, words):
    path = write(tmp_path, f'extends = "{ROOT}/studies/smoke.toml"\n{line}\n')
    with pytest.raises(study.StudyError) as err:
        study.load(path)
    for w in words:
        assert w in str(err.value)


def test_dt_limit_is_the_tangential_dashpot_limit_for_the_paper():
    _, p, _ = study.load("paper")
    m = 2500 * 4 / 3 * math.pi * 0.002 ** 3
    assert study.stable_dt(p) == pytest.approx(2 * m / 7, rel=1e-12)
    assert p["dt"] < study.stable_dt(p)


def test_bad_study_exits_nonzero_and_writes_nothing(tmp_path):
    path = write(tmp_path, f'extends = "{ROOT}/studies/smoke.toml"\nmu = -1\n')
    results = tmp_path / "results"
    proc = run_yade("yade_scripts/run_study.py", path, "--results", results, check=False)
    assert proc.returncode == 2
    assert "mu = -1" in proc.stderr
    assert not results.exists()


def test_extends_cycle_is_an_error(tmp_path):
    write(tmp_path, 'extends = "b.toml"\n', "a.toml")
    write(tmp_path, 'extends = "a.toml"\n', "b.toml")
    with pytest.raises(study.StudyError, match="cycle"):
        study.load(str(tmp_path / "a.toml"))


def test_periodic_study_needs_axial_rings(tmp_path):
    path = write(tmp_path, f'extends = "{ROOT}/studies/smoke.toml"\nboundary = "periodic"\naxial_segments = 2\n')
    with pytest.raises(study.StudyError, match="axial_segments = 2"):
        study.load(path)


@pytest.mark.parametrize("args, words", [
    (["--revolutions", "inf"], ["--revolutions", "inf", "finite"]),
    (["--revolutions", "0"], ["--revolutions", "0"]),
])
def test_bad_command_line_exits_2_and_writes_nothing(tmp_path, args, words):
    results = tmp_path / "results"
    proc = run_yade("yade_scripts/run_study.py", "smoke", "--results", results, *args, check=False)
    assert proc.returncode == 2, proc.stderr
    for w in words:
        assert w in proc.stderr
    assert not results.exists()


def test_a_huge_drum_is_refused_with_its_cost(tmp_path):
    """D = 5 m would be millions of particles: refused before placing anything, saying how many,
    how much memory and how many CPU-hours per revolution, and how to allow it."""
    path = write(tmp_path, f'extends = "{ROOT}/studies/paper.toml"\nD = 5.0\nL = 3.6\nomega = 0.38\n')
    results = tmp_path / "results"
    proc = run_yade("yade_scripts/run_study.py", path, "--results", results, check=False, timeout=120)
    assert proc.returncode == 2, proc.stderr
    for w in ("particles", "GiB", "CPU-hours per revolution", "--max-particles"):
        assert w in proc.stderr
    assert not results.exists()


def test_schedule_of_rows_snapshots_and_revolutions():
    """scaled_d100: omega = 2.7207 rad/s, dt = 5e-6 s, 40 rows and 8 snapshots per revolution."""
    from yade_scripts import run_meta
    _, p, _ = study.load("scaled_d100")
    s = run_meta.Schedule(p, 25.0)
    period = 2 * math.pi / p["omega"]  # 2.3094 s
    assert s.iter_per_row == round(period / (40 * p["dt"])) == 11547
    assert s.rows_per_snap == 5 and s.dt_row == pytest.approx(11547 * 5e-6)
    # 25 revolutions are 1000.0005 rows of 11547 steps: past row 1000 by the rounding of the rows to
    # whole steps only, so the run ends there (not one row later, at 25.025)
    assert s.n_rows_target == 1000
    assert abs(s.target_rev() - 25.0) < 0.5 / 40
    assert s.rev(round(period / p["dt"])) == pytest.approx(1.0, abs=1e-6)
    session = run_meta.new_session(p, 0.0, 25.0, "abc", "law1", 1)
    assert run_meta.changes_since(None, session) == []
    assert run_meta.changes_since(dict(session, law_sha256="law0"), session) == ["law_sha256"]


@pytest.mark.parametrize("where, needle", [
    ("folder", "not a study file (a folder)"),
    ("device", "not a study file (a special file)"),
    ("extends device", "/dev/zero: not a study file (a special file)"),
    ("huge", "larger than 1048576 bytes"),
    ("typo", "did you mean 'paper'?"),
    ("extends a study's file name", "/paper.toml (a bare name is a study of studies/: extends = 'paper')"),
])
def test_a_study_that_is_not_a_file_is_refused_at_once(tmp_path, where, needle):
    """A folder, a device (read without end before), a huge file, or a near-miss name: a StudyError
    naming it, never a traceback or a read that does not end."""
    arg = {"folder": str(tmp_path) + "/", "device": "/dev/zero", "typo": "papr"}.get(where)
    if where == "extends device":
        (tmp_path / "s.toml").write_text('extends = "/dev/zero"\n')
        arg = str(tmp_path / "s.toml")
    if where == "extends a study's file name":  # read beside the extending file, where there is none
        (tmp_path / "s.toml").write_text('extends = "paper.toml"\n')
        arg = str(tmp_path / "s.toml")
    if where == "huge":
        (tmp_path / "h.toml").write_text("# " + "x" * (1 << 20) + "\n")
        arg = str(tmp_path / "h.toml")
    with pytest.raises(study.StudyError, match=needle.replace("(", r"\(").replace(")", r"\)").replace("?", r"\?")):
        study.load(arg)


def test_a_fill_that_does_not_fit_names_the_key_to_raise_and_its_limit():
    """The smoke drum places 0.276 at placement_solid_fraction = 0.32, 0.302 at its largest, 0.35."""
    _, p, _ = study.load("smoke")
    with pytest.raises(study.StudyError, match=r"raise placement_solid_fraction to 0\.3[23]\d \(at most 0\.35\)"):
        study.validate(dict(p, fill_fraction=0.29), where="s")
    study.validate(dict(p, fill_fraction=0.29, placement_solid_fraction=0.35), where="s")


@pytest.mark.parametrize("name, rev", [("scaled_d100", 60.0), ("scaled_d100", 45.0), ("scaled_d150", 60.0),
                                       ("demo", 2.0), ("paper", 100.0)])
def test_a_run_ends_at_the_revolution_asked_not_a_row_past_it(name, rev):
    """The rows are whole steps long (iter_per_row = round(period / rows per rev / dt)): the target
    falls short of or past a row by that rounding only, and the run ends at that row (before,
    scaled_d100 ran 2401 rows to 60.025 rev); a target inside a row still ends at the row after."""
    from yade_scripts.run_meta import Schedule

    _, p, _ = study.load(name)
    s = Schedule(p, rev)
    assert s.n_rows_target == round(rev * p["timeseries_per_rev"])
    assert abs(s.target_rev() - rev) < 0.5 / p["timeseries_per_rev"]
    inside = Schedule(p, rev + 0.4 / p["timeseries_per_rev"])
    assert inside.n_rows_target == s.n_rows_target + 1
