"""Energy, angle of repose, fast oscillations, figures and the report on synthetic data."""
import json
import math
import os
import subprocess

import numpy as np
import pandas as pd
import pytest

from analysis import energy, figures, oscillations, repose, report, runs
from conftest import ROOT
from synthetic import D, L, R_SMALL, write_run

PY = "/usr/bin/python3"


def test_running_mean_over_a_quarter_revolution():
    rev = np.arange(1, 401) / 40
    df = pd.DataFrame({"rev": rev, "x": np.where(np.arange(400) % 2 == 0, 1.0, 3.0)})
    smooth = energy.running_mean(df, ["x"], 0.25)  # 10 rows
    assert smooth["x"].iloc[100:300].to_numpy() == pytest.approx(2.0)


def test_energy_balance_of_a_consistent_series():
    rev = np.arange(1, 101) / 40
    t = rev * 4.0
    e = 0.5 * t  # mechanical energy grows at 0.5 W
    ts = pd.DataFrame({"t": t, "rev": rev, "diss_ss": 1.0, "diss_sl": 0.5, "diss_ll": 0.0, "diss_sw": 0.25,
                       "diss_lw": 0.25, "power_cyl_small": 2.0, "power_cyl_large": 0.3, "power_end_small": 0.1,
                       "power_end_large": 0.1, "e_kin": e, "e_pot": 0.0, "e_elastic": 0.0})
    bal = energy.energy_balance(ts)
    assert bal["relative_error"] == pytest.approx(0.0, abs=1e-12)
    ts["power_cyl_small"] = 2.25  # 10 % more work than the balance allows
    assert energy.energy_balance(ts)["relative_error"] == pytest.approx(0.25 / 2.75, rel=1e-9)


def test_an_empty_or_cut_snapshot_is_named_as_such(tmp_path):
    """A 0-byte or cut snapshot is 'not an npz file' with its size, not numpy's pickle message."""
    for content, words in ((b"", "0 bytes, empty"), (b"PK\x03", "3 bytes")):
        path = tmp_path / "snap_000001.npz"
        path.write_bytes(content)
        with pytest.raises(runs.RunDataError, match=f"not an npz file: {words}") as e:
            runs.load_snapshot(str(path))
        assert "pickle" not in str(e.value)


def test_the_one_mixed_start_change_of_a_column():
    """analysis.json's drop, compare's change and the final state's: mixed start (last_rev from the
    spin-up's end) -> the last last_rev revolutions, blank while the two windows overlap."""
    from analysis import windows

    rev = np.arange(1, 401) / 40
    table = pd.DataFrame({"rev": rev, "diss_total": np.where(rev <= 3, 1.0, 0.75)})
    rel, u, first, last = windows.mixed_start_change(table, "diss_total", 1.0, 10.0)
    assert (first, last, rel) == (1.0, 0.75, -0.25) and u == 0.0
    assert windows.state_windows(1.0, 10.0) == ((1.0, 3.0), (8.0, 10.0))
    assert windows.state_windows(1.0, 4.9) is None and np.isnan(windows.mixed_start_change(table, "diss_total", 1.0, 4.9)[0])
    assert windows.state_windows(0.0, None) is None  # a run with a snapshot and no row yet (no timeline)
    table.loc[rev < 2, "diss_total"] = np.nan  # an older file's rows without the column: left out
    assert windows.mixed_start_change(table, "diss_total", 1.0, 10.0)[2] == 1.0


def test_the_relative_change_of_a_column_that_starts_at_zero_is_no_number_and_judged_not():
    """A column whose first window is zero (a periodic drum's end-wall power) has no relative change:
    NaN, not a ZeroDivisionError that stops the report, nor an infinity; beyond() reads it as not."""
    from analysis import windows
    from analysis.verdicts import beyond

    rev = np.arange(1, 401) / 40
    table = pd.DataFrame({"rev": rev, "power_end_walls": np.where(rev <= 3, 0.0, 0.5)})
    rel, u, first, last = windows.change(table, "power_end_walls", (1.0, 3.0), (8.0, 10.0))
    assert np.isnan(rel) and np.isnan(u) and (first, last) == (0.0, 0.5)
    word, why = beyond(rel, u, 0.1)
    assert word == "not" and "no number" in why
    assert beyond(0.2, 0.01, 0.1)[0] == "reproduced"  # a number is still judged as before


@pytest.mark.parametrize("angle", [25.0, 32.0, 40.0])
def test_tilted_flat_surface_gives_its_angle(angle):
    """Small spheres at the number density of a dense bed (solid fraction 0.6) in a 3 cm layer under
    a plane through the axis at the given angle: every slice's fitted angle is within 0.5 degrees."""
    rng = np.random.default_rng(0)
    slope = math.tan(math.radians(angle))
    density = 0.6 / (4 / 3 * math.pi * R_SMALL ** 3)
    box = np.array([[-D / 2, D / 2], [-L / 2, L / 2], [-0.03, 0.0]])  # x, y, depth below the plane
    n = int(density * np.prod(box[:, 1] - box[:, 0]) * math.sqrt(1 + slope ** 2))
    u = rng.uniform(box[:, 0], box[:, 1], size=(n, 3))
    pos = np.stack([u[:, 0], u[:, 1], slope * u[:, 0] + u[:, 2] * math.sqrt(1 + slope ** 2)], axis=1)
    pos = pos[np.hypot(pos[:, 0], pos[:, 2]) < D / 2 - R_SMALL]
    profile = repose.repose_profile(pos, np.full(len(pos), R_SMALL), L)
    assert np.all(np.abs(profile["angle_deg"] - angle) < 0.5)
    diff, unc = repose.end_minus_middle(profile, L)
    assert abs(diff) < 0.5 and unc < 0.5


def test_sine_of_known_period_and_opposite_phases():
    rev = np.arange(0, 60, 1 / 8)
    a = 0.6 + 0.002 * rev + 0.03 * np.sin(2 * np.pi * rev / 1.5)
    r = 0.7 - 0.001 * rev - 0.02 * np.sin(2 * np.pi * rev / 1.5)
    o = 0.5 + 0.001 * rev
    res = oscillations.fast_oscillations(pd.DataFrame({"rev": rev, "phi_a": a, "phi_r": r, "phi_o": o}))
    assert res["period_rev_a"] == pytest.approx(1.5, rel=0.02)
    assert res["period_rev_r"] == pytest.approx(1.5, rel=0.02)
    assert res["correlation_a_r"] < -0.9
    assert abs(abs(res["phase_a_r_deg"]) - 180) < 10
    assert res["amplitude_o"] < 0.1 * res["amplitude_a"]
    amp = res["amplitude_at_period"]
    assert amp["a"] == pytest.approx(0.03, rel=0.05) and amp["r"] == pytest.approx(0.02, rel=0.05)
    assert amp["o"] < 1e-3


def test_amplitude_at_the_period_of_phi_a_sees_phi_o_take_part():
    """phi_o oscillating at phi_a's period with a third of its amplitude (another phase, on top
    of noise): its component at that period is measured, not its whole spread."""
    rng = np.random.default_rng(1)
    rev = np.arange(0, 40, 1 / 8)
    a = 0.8 + 0.03 * np.sin(2 * np.pi * rev / 1.5) + rng.normal(0, 0.005, len(rev))
    r = 0.9 - 0.03 * np.sin(2 * np.pi * rev / 1.5) + rng.normal(0, 0.005, len(rev))
    o = 0.85 + 0.01 * np.sin(2 * np.pi * rev / 1.5 + 0.7) + rng.normal(0, 0.005, len(rev))
    res = oscillations.fast_oscillations(pd.DataFrame({"rev": rev, "phi_a": a, "phi_r": r, "phi_o": o}))
    amp = res["amplitude_at_period"]
    assert amp["o"] == pytest.approx(0.01, rel=0.15)
    assert amp["a"] == pytest.approx(0.03, rel=0.1)


def test_a_peak_at_the_edge_of_the_searched_range_is_no_period():
    """A slow drift (period 7 rev, searched 0.5-4) peaks at the range's edge: no period, and the reason."""
    rev = np.arange(0, 8, 1 / 8)
    est = oscillations.period_estimate(np.sin(2 * np.pi * rev / 7.0), rev, 0.5, 4.0)
    assert est["period_rev"] is None and "edge" in est["reason"]
    assert np.isnan(oscillations.dominant_period(np.sin(2 * np.pi * rev / 7.0), rev, 0.5, 4.0))


def test_period_significance_against_red_noise():
    """A 1.5-rev sine in noise is significant; red noise alone (AR(1)) is not, at the 5 % level."""
    rng = np.random.default_rng(4)
    rev = np.arange(0, 40, 1 / 8)
    noise = np.zeros(len(rev))
    for i in range(1, len(rev)):
        noise[i] = 0.7 * noise[i - 1] + rng.normal(0, 0.01)
    signal = oscillations.period_estimate(noise + 0.03 * np.sin(2 * np.pi * rev / 1.5), rev, 0.5, 4.0)
    assert signal["period_rev"] == pytest.approx(1.5, rel=0.03) and signal["significant"]
    alone = oscillations.period_estimate(noise, rev, 0.5, 4.0)
    assert not alone["significant"]


def test_figures_render_with_their_panels():
    rev = np.arange(1, 81) / 8
    op = pd.DataFrame({"rev": rev, "phi_o": 0.5, "phi_r": 0.6, "phi_a": 0.7})
    assert len(figures.fig1_order_parameters(op).axes[0].lines) == 3
    op["phi_a_literal"], op["phi_o_random"], op["phi_r_random"], op["phi_a_random"] = 0.65, 0.98, 0.98, 0.98
    lines = figures.fig1_order_parameters(op).axes[0].lines
    assert len(lines) == 7  # three phi, three baselines, the literal phi_a
    assert sorted(float(ln.get_ydata()[0]) for ln in lines) == [0.5, 0.6, 0.65, 0.7, 0.98, 0.98, 0.98]
    snap = {"pos": np.array([[0, 0, -0.1], [0.01, 0.01, -0.1]]), "radius": np.array([0.002, 0.004]),
            "species": np.array([0, 1]), "rev": 1.0}
    fig = figures.fig_bed_views(snap)
    assert [ax.get_title().split(" (")[0] for ax in fig.axes] == ["top view", "side view", "bottom view",
                                                                  "front view"]
    assert all(len(ax.collections) == 1 for ax in fig.axes)
    # each view is what a camera there sees, not its mirror image: screen right x screen up points at it
    for name, (h, v, depth, sign, down, *_) in figures.VIEWS.items():
        right, up, toward = np.eye(3)[h], np.eye(3)[v] * (-1 if down else 1), np.eye(3)[depth] * sign
        np.testing.assert_array_equal(np.cross(right, up), toward, err_msg=name)
    assert fig.axes[0].yaxis_inverted() and not fig.axes[1].yaxis_inverted()  # top: +x down; side: +z up
    ts = pd.DataFrame({"t": rev, "rev": rev, **{c: 1.0 for c in ["diss_ss", "diss_sl", "diss_ll", "diss_sw",
                       "diss_lw", "power_cyl_small", "power_cyl_large", "power_end_small", "power_end_large"]}})
    fig5 = figures.fig5_dissipation(energy.smoothed(energy.dissipation_table(ts)))
    assert [len(ax.lines) for ax in fig5.axes] == [1, 4]  # the total on its own scale, the classes below
    assert len(figures.fig6_power(energy.smoothed(energy.power_table(ts))).axes) == 3  # total, cylinder, end walls


def test_the_energy_figures_show_a_relaxation_of_a_few_per_cent_and_key_the_timeline():
    """A total dissipation ramping up over the first 0.3 rev (from a tenth of its level), then
    relaxing by 5 % from rev 6: the total's axis is scaled to the run after the spin-up, so the 5 %
    fill more than a third of it (on an axis from 0 they would be 5 %), the spin-up is said to be
    clipped; the timeline's marks carry a key beside the axes (no paragraph of title)."""
    import synthetic

    op, ts = synthetic.sequence_tables(first_rev=9.0, second_rev=None, end_rev=14.0)
    run = synthetic.tables_run(op, ts, finished=False)
    fig = figures.fig5_dissipation(energy.smoothed(run.dissipation), tl=run.timeline)
    top = fig.axes[0]
    lo, hi = top.get_ylim()
    level = 4.5
    assert (hi - lo) < 3 * 0.15 * level and hi < 1.1 * level and lo > 0.7 * level
    assert any("spin-up" in t.get_text() and "clipped" in t.get_text() for t in top.texts)
    key = top.get_legend()
    labels = [t.get_text() for t in key.get_texts()]
    assert "end of the spin-up" in labels and "common minimum of phi_o, phi_a (+- shaded)" in labels
    assert "\n" not in top.get_title()
    assert figures.clipped_texts(fig) == []


def test_figures_are_saved_as_palette_pngs(tmp_path):
    """figures.save: 8 bit a pixel (at most PALETTE_COLOURS colours) at matplotlib's size, each
    pixel within a few levels of matplotlib's own PNG, a third of its bytes or less, and the same
    bytes for the same figure (a run's figures are redrawn at every commit)."""
    from PIL import Image

    snap = {"pos": np.random.default_rng(0).uniform(-0.1, 0.1, (3000, 3)) * [1, 1, 0.5] - [0, 0, 0.05],
            "radius": np.full(3000, 0.002), "species": (np.arange(3000) % 9 == 0).astype(int), "rev": 1.0}
    ref = str(tmp_path / "ref.png")
    fig = figures.fig_bed_views(snap)
    fig.savefig(ref, dpi=figures.DPI)
    paths = [str(tmp_path / f"bed{k}.png") for k in range(2)]
    for path in paths:
        figures.save(figures.fig_bed_views(snap), path)
    with Image.open(paths[0]) as im, Image.open(ref) as full:
        assert im.mode == "P" and im.size == full.size
        assert len(im.getcolors(maxcolors=1 << 16)) <= figures.PALETTE_COLOURS
        diff = np.abs(np.asarray(im.convert("RGB"), float) - np.asarray(full.convert("RGB"), float))
    assert diff.mean() < 1 and np.percentile(diff, 99) < 12  # of 255 levels (0.27 and 6 here)
    assert os.path.getsize(paths[0]) < os.path.getsize(ref) / 2.5
    assert open(paths[0], "rb").read() == open(paths[1], "rb").read()


def test_a_text_past_the_figure_edge_is_named():
    """figures.clipped_texts: an axis label longer than its axis (tight_layout cannot help) is
    named, a title wrapped by fitted_title is not; save() prints what it names."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    ax.set_ylabel("order parameter (1: random mixing, 0: fully segregated) and the window it is averaged over")
    long_title = "the largest excursion of the detrended phi_a " * 4
    fig.suptitle(long_title)
    fig.tight_layout()
    assert figures.clipped_texts(fig) == [ax.get_ylabel(), long_title]
    ax.set_ylabel("order parameter\n(1: random mixing)")
    fig.suptitle(figures.fitted_title(fig, long_title, fontsize=12))
    fig.tight_layout()
    assert figures.clipped_texts(fig) == []
    plt.close(fig)


def test_report_on_a_synthetic_run_and_a_growing_one(tmp_path, capsys):
    run = str(tmp_path / "synthetic" / "seed0")
    # phi_a oscillates: large particles move between the end walls and everywhere with period 2 rev
    def species_fn(pos, rev):
        band = np.abs(pos[:, 1]) > L / 2 - L / 18
        rng = np.random.default_rng(int(rev * 8))
        mixed = rng.uniform(size=len(pos)) < 1 / 9
        return np.where(np.sin(2 * np.pi * rev / 2.0) > 0, band, mixed).astype(int)
    write_run(run, n_snapshots=81, species_fn=species_fn, finished=False)
    summary = report.analyse_run(run)
    op = pd.read_csv(os.path.join(run, "order_parameters.csv"))
    assert len(op) == 81 and {"phi_o", "phi_r", "phi_a", "phi_a_smooth"} <= set(op.columns)
    s = summary["timeline"]["spin_up"]["rev"]  # the linear fall: 1 - 0.025 rev, the mixed start centred at s + 1
    assert summary["dissipation_drop_mixed_start_to_last"] == pytest.approx(0.025 * (9 - s - 1) / (1 - 0.025 * (s + 1)),
                                                                            rel=0.03)
    assert summary["fast_oscillations"]["period_rev_a"] == pytest.approx(2.0, rel=0.05)
    for f in report.FIGURES:
        assert os.path.getsize(os.path.join(run, "figures", f)) > 1000
    assert "runs past the figure's edge" not in capsys.readouterr().err  # every text inside its figure
    # up to date: nothing is rewritten
    stamp = os.path.getmtime(os.path.join(run, "analysis.json"))
    report.analyse_run(run)
    assert os.path.getmtime(os.path.join(run, "analysis.json")) == stamp
    # more snapshots arrive: only the new ones are added
    write_run(run, n_snapshots=97, species_fn=species_fn, finished=False)
    report.analyse_run(run)
    op2 = pd.read_csv(os.path.join(run, "order_parameters.csv"))
    assert len(op2) == 97
    pd.testing.assert_frame_equal(op2.iloc[:81][["phi_o", "phi_r", "phi_a"]], op[["phi_o", "phi_r", "phi_a"]])


def test_status_lists_runs_with_their_progress(tmp_path, capsys):
    from analysis import status
    write_run(str(tmp_path / "synthetic" / "seed0"), n_snapshots=9, finished=False)
    write_run(str(tmp_path / "synthetic" / "seed1"), n_snapshots=9, seed=1)
    import fcntl

    # seed0's meta.json says rotating: so it is while a process holds its lock, else it stopped
    with open(tmp_path / "synthetic" / "seed0" / "run.lock", "w") as lock:
        fcntl.flock(lock.fileno(), fcntl.LOCK_EX)
        assert status.main(["--results", str(tmp_path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].split()[:4] == ["synthetic", "seed0", "rotating", "1.00"]
    assert lines[2].split()[:3] == ["synthetic", "seed1", "finished"]
    assert status.main(["--results", str(tmp_path)]) == 0
    last_row = pd.read_csv(tmp_path / "synthetic" / "seed0" / "timeseries.csv")["t"].iloc[-1]
    assert f"stopped (no process) at t = {last_row:.4g} s" in capsys.readouterr().out.splitlines()[1]
    assert status.main(["other", "--results", str(tmp_path)]) == 2


def test_demo_check_names_the_first_differing_row(tmp_path):
    from analysis.demo_check import first_difference

    rows = ["t,rev,power_total", "0.1,0.05,1.25", "0.2,0.10,1.5", "0.3,0.15,1.75"]
    a, b, c = tmp_path / "a.csv", tmp_path / "b.csv", tmp_path / "c.csv"
    a.write_text("\n".join(rows) + "\n")
    b.write_text("\n".join(rows) + "\n")
    c.write_text("\n".join(rows[:2] + ["0.2,0.10,1.5000001"] + rows[3:]) + "\n")
    assert first_difference(a, b) is None
    assert first_difference(a, c) == (1, "power_total")
    b.write_text("\n".join(rows[:3]) + "\n")
    assert first_difference(a, b)[0] == 2


def test_load_run_gives_pandas_objects(tmp_path):
    from analysis.runs import load_run

    results = tmp_path / "results"
    write_run(str(results / "synthetic" / "seed3"), n_snapshots=5, seed=3, finished=False)
    r = load_run("synthetic", 3, results=str(results))  # by study and seed, or by folder
    assert r.path == load_run(str(results / "synthetic" / "seed3")).path
    assert r.meta["state"] == "rotating" and len(r.timeseries) == 20 and "diss_ss" in r.timeseries
    assert r.order_parameters.empty and r.analysis == {} and r.snapshot_numbers == [0, 1, 2, 3, 4]
    snap = r.snapshot(2)
    assert snap["pos"].shape == (2000, 3) and float(snap["rev"]) == 0.25
    assert len(r.dissipation) == 20 and "diss_total" in r.dissipation
    with pytest.raises(KeyError, match="no snapshot 9"):
        r.snapshot(9)
    with pytest.raises(FileNotFoundError, match="not a run folder"):
        load_run(str(tmp_path))
    ts = results / "synthetic" / "seed3" / "timeseries.csv"
    lines = ts.read_text().splitlines(keepends=True)
    ts.write_text("".join(lines[:5] + [lines[6], lines[5]] + lines[7:]))  # two rows swapped (the audit's -0.59 balance)
    with pytest.raises(runs.RunDataError, match="timeseries.csv: row 6 .* does not come after row 5"):
        load_run("synthetic", 3, results=str(results)).timeseries
    ts.write_text("t,rev,diss_total\n0.1,0.5,2.0\n")
    with pytest.raises(runs.RunDataError, match="timeseries.csv: no column diss_ss"):
        load_run("synthetic", 3, results=str(results)).timeseries


def test_the_library_works_from_a_script_in_any_folder(tmp_path):
    """The README's recipe: a script of one's own, in a folder of one's own, imports the package
    (PYTHONPATH, or ./run_all.sh python) and reads a committed run by study and seed."""
    script = tmp_path / "mine.py"
    script.write_text("from analysis.runs import load_run\n"
                      "r = load_run('demo', 0)\n"
                      "print(len(r.timeseries), r.snapshot(0)['pos'].shape, r.analysis['study'], "
                      "round(float(r.order_parameters['phi_o'].iloc[-1]), 3))\n")
    env = dict(os.environ, PYTHONPATH=ROOT)
    for cmd, e in (([PY, str(script)], env), ([os.path.join(ROOT, "run_all.sh"), "python", str(script)], None)):
        proc = subprocess.run(cmd, cwd=tmp_path, env=e, capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr[-2000:]
        n_rows, shape, study = proc.stdout.split()[0], proc.stdout.split("(")[1].split(")")[0], proc.stdout.split()[3]
        assert int(n_rows) > 0 and shape.startswith("531") and study == "demo"


def test_the_analysis_json_reference_is_the_codes(tmp_path):
    """docs/analysis_json.md is made from report.ANALYSIS_KEYS, and an analysis writes exactly those keys."""
    import shutil

    assert open(os.path.join(ROOT, "docs", "analysis_json.md")).read() == report.analysis_keys_markdown()
    run = tmp_path / "demo" / "seed0"
    shutil.copytree(os.path.join(ROOT, "results", "demo", "seed0"), run)
    summary = report.analyse_run(str(run), force=True)
    assert set(summary) == set(report.ANALYSIS_KEYS)


def test_status_speed_and_eta_from_the_sessions():
    from analysis.status import speed_and_eta

    meta = {"params": {"revolutions": 60}, "state": "rotating", "revolutions_done": 12.0,
            "updated": "2026-01-01T02:00:00+00:00",
            "sessions": [{"started": "2026-01-01T00:00:00+00:00", "from_rev": 2.0, "target_rev": 25.0}]}
    rate, eta = speed_and_eta(meta)
    assert rate == pytest.approx(5.0) and eta == pytest.approx(13.0 / 5.0)
    meta["sessions"][-1].update(ended="x", wall_s=3600.0, to_rev=12.0)
    meta["state"] = "paused"
    assert speed_and_eta(meta) == (pytest.approx(10.0), pytest.approx(1.3))


def test_vtk_export_reads_back_in_vtk(tmp_path):
    """Snapshots as .vtp for ParaView: read back with VTK's own reader, the spheres have their
    count, radii and species, and the drum's vertices lie on the circle of radius D/2."""
    vtk = pytest.importorskip("vtk", reason="VTK's Python module (python3-paraview / python3-vtk9) is not installed")
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from analysis import vtk_export

    run = tmp_path / "run"
    write_run(str(run), n_snapshots=6, n=500)
    out, written = vtk_export.export(str(run), every=2)
    assert written == 3
    pvd = open(os.path.join(out, "run.pvd")).read()
    assert pvd.count("<DataSet") == 6 and 'file="spheres_000004.vtp"' in pvd
    snap = np.load(run / "snapshots" / "snap_000004.npz")
    reader = vtk.vtkXMLPolyDataReader()
    reader.SetFileName(os.path.join(out, "spheres_000004.vtp"))
    reader.Update()
    poly = reader.GetOutput()
    assert poly.GetNumberOfPoints() == len(snap["radius"])
    np.testing.assert_allclose(vtk_to_numpy(poly.GetPointData().GetArray("radius")), snap["radius"], rtol=1e-6)
    np.testing.assert_array_equal(vtk_to_numpy(poly.GetPointData().GetArray("species")), snap["species"])
    np.testing.assert_allclose(vtk_to_numpy(poly.GetPoints().GetData()), snap["pos"], rtol=1e-6, atol=1e-9)
    assert poly.GetPointData().GetArray("velocity") is not None
    # VTK's own writer: binary appended zlib, each array in its snapshot's type, an id, the revolution
    head = open(os.path.join(out, "spheres_000004.vtp"), "rb").read(2000)
    assert b'format="appended"' in head and b"vtkZLibDataCompressor" in head
    types = {name: poly.GetPointData().GetArray(name).GetDataTypeAsString() for name in ("radius", "species", "id")}
    assert types == {"radius": "float", "species": "unsigned char", "id": "int"}
    assert poly.GetPoints().GetData().GetDataTypeAsString() == "float"  # float32 kept float32
    np.testing.assert_array_equal(vtk_to_numpy(poly.GetPointData().GetArray("id")), np.arange(len(snap["radius"])))
    assert vtk_to_numpy(poly.GetFieldData().GetArray("rev"))[0] == float(snap["rev"])
    reader.SetFileName(os.path.join(out, "drum_000004.vtp"))
    reader.Update()
    pts = vtk_to_numpy(reader.GetOutput().GetPoints().GetData())
    np.testing.assert_allclose(np.hypot(pts[:, 0], pts[:, 2]), D / 2, rtol=1e-6)
    assert reader.GetOutput().GetNumberOfPolys() == 16 + 2  # strips and the two end discs
    from analysis import thin  # a compact snapshot (a thinned folder's): the same, without velocities
    assert thin.compact(str(run / "snapshots" / "snap_000004.npz"))
    vtk_export.export(str(run), every=2)
    reader.SetFileName(os.path.join(out, "spheres_000004.vtp"))
    reader.Update()
    assert reader.GetOutput().GetPointData().GetArray("velocity") is None
    np.testing.assert_allclose(vtk_to_numpy(reader.GetOutput().GetPoints().GetData()), snap["pos"], rtol=1e-6, atol=1e-9)
    # a refused export (a damaged snapshot after good ones) leaves the folder as it was: no frame
    # without its run.pvd, no temporary folder
    fresh = tmp_path / "fresh"
    (run / "snapshots" / "snap_000005.npz").write_bytes(b"not a snapshot")
    with pytest.raises(runs.RunDataError):
        vtk_export.export(str(run), every=1, out=str(fresh))
    assert not fresh.exists() and not [n for n in os.listdir(tmp_path) if n.endswith(".part")]
    before = sorted(os.listdir(out))
    with pytest.raises(runs.RunDataError):
        vtk_export.export(str(run), every=1)
    assert sorted(os.listdir(out)) == before and not [n for n in os.listdir(run) if n.endswith(".part")]


def test_a_compact_snapshot_is_11_bytes_a_particle(tmp_path):
    """The storage rule of a large folder (docs/storage.md): a kept snapshot of a bed in the
    drum, as the run writes it (float32 positions, velocities and angular velocities), is ~34 B a
    particle; compact, ~11 (the float32 positions, 12 B, compress a little, the species and the
    radii to almost nothing; 11.0 on the paper run's bed), with the arrays the analysis reads unchanged."""
    from analysis import thin

    rng = np.random.default_rng(3)
    n = 20000
    species = (rng.uniform(size=n) < 1 / 9).astype(np.int8)
    pos = np.column_stack([rng.uniform(-0.15, 0.15, n), rng.uniform(-0.11, 0.11, n), rng.uniform(-0.15, 0, n)])
    path = str(tmp_path / "snap_000000.npz")
    arrays = dict(pos=pos.astype(np.float32), vel=rng.normal(0, 0.1, (n, 3)).astype(np.float32),
                  ang_vel=rng.normal(0, 10, (n, 3)).astype(np.float32), radius=np.where(species, 0.004, 0.002).astype(np.float32),
                  species=species, t=np.float64(1.0), rev=np.float64(0.25), contacts=np.arange(7, dtype=np.int32))
    np.savez_compressed(path, **arrays)
    assert os.path.getsize(path) / n > 30
    assert thin.compact(path) and not thin.compact(path)  # the second time: nothing to drop
    assert 9 < os.path.getsize(path) / n < 13
    with np.load(path) as s:
        assert sorted(s.files) == sorted(set(arrays) - {"vel", "ang_vel"})
        for k in s.files:
            np.testing.assert_array_equal(s[k], arrays[k])


def test_analysis_rows_are_keyed_by_snapshot_and_code_version(tmp_path, monkeypatch):
    """A snapshot regenerated with another time (a resume that cut the run back) has its row
    and the rows after it recomputed; an analysis made by other code is redone."""
    run = str(tmp_path / "synthetic" / "seed0")
    write_run(run, n_snapshots=12, finished=False)
    report.analyse_run(run)
    op = pd.read_csv(os.path.join(run, "order_parameters.csv"))
    # snapshot 7 regenerated: other time, all particles of one kind in one half (segregated)
    path = os.path.join(run, "snapshots", "snap_000007.npz")
    s = dict(np.load(path))
    s["t"] = np.float64(s["t"] + 1e-3)
    s["species"] = (s["pos"][:, 1] > 0).astype(np.int8)
    np.savez(path, **s)
    report.analyse_run(run)
    op2 = pd.read_csv(os.path.join(run, "order_parameters.csv"))
    assert op2.loc[7, "t"] == pytest.approx(float(s["t"]), abs=1e-12)
    assert op2.loc[7, "phi_a"] < 0.5 < op.loc[7, "phi_a"]
    pd.testing.assert_frame_equal(op2.iloc[:7][["phi_o", "phi_a"]], op.iloc[:7][["phi_o", "phi_a"]])
    # other analysis code: redone even though nothing in the run changed
    stamp = os.path.getmtime(os.path.join(run, "analysis.json"))
    report.analyse_run(run)
    assert os.path.getmtime(os.path.join(run, "analysis.json")) == stamp
    monkeypatch.setattr(report, "analysis_version", lambda: "another")
    summary = report.analyse_run(run)
    assert summary["analysis_version"] == "another"
    assert os.path.getmtime(os.path.join(run, "analysis.json")) > stamp


def test_every_class_and_wall_has_its_own_curve():
    """Distinct constant values per class, wall and species: each table column and each plotted
    curve carries its own (a figure that plots one class for all, a wall total of one species, or
    end-wall power of small particles only, fails here)."""
    rev = np.arange(1, 81) / 8
    values = {"diss_ss": 1.0, "diss_sl": 2.0, "diss_ll": 3.0, "diss_sw": 4.0, "diss_lw": 5.0,
              "diss_sw_cyl": 3.0, "diss_sw_end": 1.0, "diss_lw_cyl": 4.5, "diss_lw_end": 0.5,
              "power_cyl_small": 10.0, "power_cyl_large": 20.0, "power_end_small": 30.0, "power_end_large": 40.0}
    ts = pd.DataFrame({"t": rev, "rev": rev, **values})
    diss = energy.dissipation_table(ts)
    assert (diss["diss_walls"] == 9.0).all() and (diss["diss_total"] == 15.0).all()
    power = energy.power_table(ts)
    assert (power["power_cylinder"] == 30.0).all() and (power["power_end_walls"] == 70.0).all()
    assert (power["power_total"] == 100.0).all()

    def curves(ax):
        return {ln.get_label(): float(np.mean(ln.get_ydata())) for ln in ax.lines}

    total, classes = figures.fig5_dissipation(energy.smoothed(energy.dissipation_table(ts))).axes
    assert curves(total) == {"total": 15.0}
    assert curves(classes) == {"small-small": 1.0, "small-large": 2.0, "large-large": 3.0, "particle-wall": 9.0}
    top, cylinder, ends = figures.fig6_power(energy.smoothed(energy.power_table(ts))).axes
    assert curves(top) == {"total (all walls)": 100.0}
    assert curves(cylinder) == {"small": 10.0, "large": 20.0}
    assert curves(ends) == {"small": 30.0, "large": 40.0, "end walls total": 70.0}
    assert curves(figures.fig5_wall_dissipation(energy.smoothed(energy.dissipation_table(ts))).axes[0]) == {
        "small-cylinder": 3.0, "large-cylinder": 4.5, "small-end wall": 1.0, "large-end wall": 0.5,
        "particle-wall total": 9.0}
    # a run from before the split has no wall figure
    before_split = ts.drop(columns=["diss_sw_cyl", "diss_sw_end", "diss_lw_cyl", "diss_lw_end"])
    assert figures.fig5_wall_dissipation(energy.smoothed(energy.dissipation_table(before_split))) is None


def test_wall_contact_table_by_hand():
    from analysis import contacts

    species = np.r_[np.zeros(80, int), np.ones(10, int)]
    snaps = [{"rev": 0.0, "species": species}]  # an older snapshot: no contact statistics
    for k in range(1, 9):
        snaps.append({"rev": k / 2, "species": species, "contacts": np.array([10, 5, 1, 20, 4, 3, 1]),
                      "spheres_on_cylinder": np.array([16, 2 if k < 5 else 1]), "spheres_on_end_walls": np.array([3, 1])})
    t = contacts.contact_table(snaps)
    assert t.loc[0, ["contacts_ss", "fraction_on_cylinder_large"]].isna().all()
    row = t.loc[1]
    assert row["fraction_on_cylinder_small"] == 16 / 80 and row["fraction_on_cylinder_large"] == 2 / 10
    assert row["coordination_small"] == (2 * 10 + 5) / 80 and row["coordination_large"] == (5 + 2 * 1) / 10
    assert (row["contacts_large_cylinder"], row["on_end_small"], row["on_end_large"]) == (4, 3, 1)
    # rows with data: rev 0.5 ... 2.0 at 0.2, rev 2.5 ... 4.0 at 0.1; first 2 rev of them: 0.5 ... 2.5,
    # last 2 rev: 2.0 ... 4.0
    from analysis import windows

    # the mixed start of rev 0 ... 2 has the rows of rev 0.5 ... 2.0 (the empty one left out), the
    # last 2 rev (2 ... 4) those of rev 2.0 ... 4.0
    first, last = windows.state_means(t, "fraction_on_cylinder_large", 0.0, 4.0)
    assert first == pytest.approx(0.2) and last == pytest.approx((0.2 + 4 * 0.1) / 5)


def test_deep_minima_stand_out_and_shallow_ones_do_not():
    from analysis import stages

    x = [1.0, 0.5, 1.0, 0.9, 1.0, 0.4, 0.8, 0.75, 0.9]  # minima at 1, 3, 5, 7
    minima = stages.prominent_minima(x, 0.04)
    assert minima == [1, 3, 5, 7]
    # each rises to the lower of the highest points towards its neighbouring minima
    assert stages.prominences(x, minima) == pytest.approx([0.5, 0.1, 0.4, 0.05])
    assert stages.standing_out([0.5, 0.1, 0.4, 0.05]) == [0, 2]  # 0.4 >= 2 x 0.1
    assert stages.standing_out([0.5, 0.3, 0.4, 0.05]) == [0, 1, 2]
    assert stages.standing_out([0.5, 0.4, 0.3, 0.2, 0.15]) == []  # none twice any other (at most three)
    assert stages.standing_out([0.3]) == [0]
    assert stages.standing_out([]) == []


def test_a_thinned_folder_gives_the_numbers_of_the_full_one(tmp_path):
    """analysis.thin keeps one snapshot per revolution and the last one, without their velocities;
    the figures then show kept snapshots only; analysing the thinned folder again, even from
    scratch, gives every row and number of the full folder (rows are keyed by snapshot number, the
    rows of deleted snapshots are kept; the angle of repose of the last two revolutions comes from
    bed_profiles.csv)."""
    import shutil
    from analysis import thin

    def segregating(pos, rev):  # large particles drift to the ends: the order parameters move
        rng = np.random.default_rng(int(rev * 8))
        p_large = 1 / 9 * (1 + np.clip(rev / 3, 0, 1) * np.sign(np.abs(pos[:, 1]) - 0.05))
        return (rng.uniform(size=len(pos)) < p_large).astype(np.int8)

    full = str(tmp_path / "full" / "synthetic" / "seed0")
    write_run(full, n_snapshots=41, n=1500, species_fn=segregating)
    for path in sorted(os.listdir(os.path.join(full, "snapshots"))):  # the fused engine's contact fields
        f = os.path.join(full, "snapshots", path)
        s = dict(np.load(f))
        k = int(path[5:11])
        s.update(contacts=np.array([900 + k, 300, 40, 60 - k % 5, 9, 12, 3]), spheres_on_cylinder=np.array([55, 8 + k % 3]),
                 spheres_on_end_walls=np.array([12, 3]))
        np.savez(f, **s)
    before = report.analyse_run(full)
    thinned = str(tmp_path / "thinned" / "synthetic" / "seed0")
    shutil.copytree(full, thinned)
    files = {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in __import__("pathlib").Path(thinned).rglob("*")
             if p.is_file()}
    assert thin.main([thinned, "--dry-run"]) == 0  # says what would go, writes nothing (no analysis, no lock)
    assert {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in __import__("pathlib").Path(thinned).rglob("*")
            if p.is_file()} == files
    kept, deleted, compacted = thin.thin(thinned)
    assert kept == compacted == [0, 8, 16, 24, 32, 40] and len(deleted) == 41 - 6
    assert not any(os.path.exists(os.path.join(thinned, "snapshots", f"snap_{k:06d}.npz")) for k in deleted)
    for k in kept:
        with np.load(os.path.join(thinned, "snapshots", f"snap_{k:06d}.npz")) as s:
            assert "vel" not in s.files and "pos" in s.files and s["pos"].dtype == np.float32
    shown = json.load(open(os.path.join(thinned, "analysis.json")))["figure_snapshots"]
    assert {k for ks in shown.values() for k in ks} <= set(kept) and shown["fig2_bed_views.png"] == [40]
    assert {k for ks in before["figure_snapshots"].values() for k in ks} - set(kept)  # the full folder's were others
    assert thin.thin(thinned)[1:] == ([], [])  # a thinned folder is thinned: nothing more to do
    after = report.analyse_run(thinned, force=True)
    for name in ("order_parameters.csv", "wall_contacts.csv", "bed_profiles.csv"):
        a, b = pd.read_csv(os.path.join(full, name)), pd.read_csv(os.path.join(thinned, name))
        assert len(a) == 41
        pd.testing.assert_frame_equal(a, b)
    for key in ("order_parameters", "fast_oscillations", "repose", "wall_contacts", "dissipation_drop_mixed_start_to_last"):
        assert json.dumps(after[key], sort_keys=True) == json.dumps(before[key], sort_keys=True), key
    assert thin.main([thinned, "--last-revs", "-1"]) == 2


def test_the_analysis_version_hashes_the_code_an_analysis_runs():
    """analysis_version() reads the files of code_of_analysis(): exactly the project's modules that
    importing analysis.report loads (a module it misses would not redo analyses it changes), and
    not those that only read the analyses (editing a claim of reproduction redoes nothing)."""
    import subprocess
    import sys
    from yade_scripts import layout

    loaded = subprocess.run([sys.executable, "-c", "import sys, analysis.report; print(' '.join(sorted("
                             "m for m in sys.modules if m.startswith(('analysis.', 'yade_scripts.')))))"],
                            cwd=layout.ROOT, capture_output=True, text=True, check=True).stdout.split()
    files = {os.path.relpath(p, layout.ROOT) for p in report.code_of_analysis()}
    assert files == {m.replace(".", "/") + ".py" for m in loaded}
    assert {"analysis/report.py", "analysis/order_parameters.py", "analysis/figures.py", "yade_scripts/layout.py"} <= files
    assert not files & {"analysis/reproduction.py", "analysis/compare.py", "analysis/thin.py"}


def test_the_analysis_version_reads_code_not_comments_or_docstrings():
    """Known answers: a comment, a docstring and the layout change nothing; a number, a string that
    is not a docstring and a statement do."""
    base = 'def f(x):\n    """Doc."""\n    return x + 1  # one\n'
    same = ['def f(x):\n    """Another doc."""\n    return x + 1\n',
            '# a comment\ndef f(x):\n    return (x +\n            1)\n']
    other = ['def f(x):\n    """Doc."""\n    return x + 2\n',
             'def f(x):\n    "Doc."\n    y = "text"\n    return x + 1\n',
             'def f(x):\n    """Doc."""\n    print(x)\n    return x + 1\n']
    assert all(report.code_only(s) == report.code_only(base) for s in same)
    assert all(report.code_only(s) != report.code_only(base) for s in other)
    assert report.code_only('"""Only a docstring."""\n') == report.code_only("")


def test_currency_is_by_content_not_by_file_time(tmp_path):
    """A fresh clone's checkout gives every file a new time: the analysis is still up to date
    (nothing rewritten); a change of content is seen whatever the file times say."""
    run = str(tmp_path / "synthetic" / "seed0")
    write_run(run, n_snapshots=12, finished=False)
    report.analyse_run(run)
    outputs = [os.path.join(run, f) for f in ("analysis.json", "order_parameters.csv", "bed_profiles.csv")]
    before = {p: (open(p, "rb").read(), os.path.getmtime(p)) for p in outputs}
    old = before[outputs[0]][1] - 3600
    for folder, _, files in os.walk(run):  # the inputs newer than the outputs, as a checkout may leave them
        for f in files:
            p = os.path.join(folder, f)
            os.utime(p, (old, old) if p in outputs else (old + 7200, old + 7200))
    assert report.analyse_run(run)["inputs_sha256"] == json.load(open(outputs[0]))["inputs_sha256"]
    assert all(open(p, "rb").read() == before[p][0] and os.path.getmtime(p) == old for p in outputs)
    # the rows change but their file keeps an old time: analysed again
    ts = os.path.join(run, "timeseries.csv")
    last = open(ts).read().splitlines()[-1].split(",")
    last[0], last[1] = repr(float(last[0]) + 0.1), repr(float(last[1]) + 0.025)  # one row more, later
    with open(ts, "a") as f:
        f.write(",".join(last) + "\n")
    os.utime(ts, (old - 7200, old - 7200))
    summary = report.analyse_run(run)
    assert summary["inputs_sha256"] != json.loads(before[outputs[0]][0])["inputs_sha256"]
    assert os.path.getmtime(outputs[0]) > old


@pytest.mark.parametrize("name", ["order_parameters.csv", "bed_profiles.csv"])
def test_a_cut_or_edited_snapshot_table_is_made_again_and_refused_where_it_cannot_be(tmp_path, name):
    """analysis.json holds the hash of each table whose rows outlive their snapshots: a table cut
    or edited by hand is made again from the snapshots (the same bytes as before), not kept; in a
    thinned folder, whose deleted snapshots cannot give their rows again, it is refused (exit 2,
    naming the file, nothing written)."""
    from analysis import thin

    run = str(tmp_path / "synthetic" / "seed0")
    write_run(run, n_snapshots=17)
    report.analyse_run(run)
    path = os.path.join(run, name)
    good = open(path, "rb").read()
    lines = good.decode().splitlines(keepends=True)
    open(path, "w").write("".join(lines[:5]))  # cut: 4 rows of 17
    report.analyse_run(run)
    assert open(path, "rb").read() == good
    edited = good.decode().replace(lines[3].split(",")[2], "0.5", 1)
    open(path, "w").write(edited)
    report.analyse_run(run)
    assert open(path, "rb").read() == good
    assert thin.main([run]) == 0
    thinned = open(path, "rb").read()
    open(path, "w").write("".join(thinned.decode().splitlines(keepends=True)[:5]))
    before = {f: open(os.path.join(run, f), "rb").read() for f in ("analysis.json", name)}
    assert report.main([run]) == 2
    assert {f: open(os.path.join(run, f), "rb").read() for f in before} == before


def test_compare_prints_its_table_and_paths_and_says_why_a_number_is_blank(tmp_path, capsys):
    """compare over a bidisperse run and a one-species control: the markdown table has a row each,
    the control's order parameters blank with the reason, and the CSV and the PNG are named."""
    from analysis import compare

    results = tmp_path / "results"
    write_run(str(results / "bi" / "seed0"), n_snapshots=41)
    mono = str(results / "mono" / "seed0")
    write_run(mono, n_snapshots=41, species_fn=lambda pos, rev: np.zeros(len(pos), dtype=np.int8))
    meta = json.load(open(os.path.join(mono, "meta.json")))
    meta.update(n_small=meta["n_small"] + meta["n_large"], n_large=0)
    json.dump(meta, open(os.path.join(mono, "meta.json"), "w"))
    assert compare.main(["bi", "mono", "--results", str(results)]) == 0
    out = capsys.readouterr().out
    lines = [ln for ln in out.splitlines() if ln.startswith("| ")]
    assert len(lines) == 3 and lines[0].startswith("| run | state | rev | phi_o last")
    mono_row = next(ln for ln in lines if ln.startswith("| mono/seed0"))
    assert "one species: no order parameter" in mono_row and "0.9" not in mono_row.split("|")[4]
    csv = results / "comparisons" / "bi+mono.csv"
    png = results / "comparisons" / "bi+mono.png"
    assert f"table {csv}" in out and f"figure {png}" in out and png.exists()
    assert len(pd.read_csv(csv)) == 2
    # a run shorter than the spin-up and two windows: the dissipation's first, last and change blank,
    # as the row says; a study named twice is one row; a --name with a folder in it is refused
    write_run(str(results / "short" / "seed0"), n_snapshots=17)  # 2 rev
    assert compare.main(["short", "--results", str(results)]) == 0
    row = pd.read_csv(results / "comparisons" / "short.csv").iloc[0]
    assert row["revolutions_done"] < row["spin_up_end_rev"] + 4
    assert pd.isna(row.get("diss_total_first_W")) and pd.isna(row.get("diss_change_percent"))
    assert "two 2-rev windows" in row["why_blank"]
    capsys.readouterr()
    assert compare.main(["bi", "bi", "--results", str(results), "--name", "twice"]) == 0
    assert len(pd.read_csv(results / "comparisons" / "twice.csv")) == 1
    assert compare.main(["bi", "--results", str(results), "--name", "a/b"]) == 2
    assert "--name 'a/b'" in capsys.readouterr().err and not (results / "comparisons" / "a").exists()


def test_compare_blanks_a_period_longer_than_a_third_of_the_run_and_prints_the_change_in_per_cent():
    from analysis import compare

    row = {"revolutions_done": 10.0, "spin_up_end_rev": 1.0, "n_small": 8, "n_large": 1,
           "repose_end_minus_middle_deg": 1.0, "phi_o_last": 0.9}
    assert compare.longest_period(row) == pytest.approx(3.0)
    text = compare.markdown([{"run": "x", "state": "paused", "diss_change_percent": -8.23, "oscillation_period_rev": 1.234,
                              "oscillation_p_value": 0.0123}])
    assert "| -8.2 % |" in text and "| 1.23 (p = 0.0123) |" in text


def test_status_shows_a_run_short_of_the_studys_revolutions_at_target_with_the_time_to_them(tmp_path, capsys):
    """A run at the --revolutions it was given (state "at target"), or one that older code marked
    "finished" there: status says "at target", shows the study's revolutions and the time to them."""
    from analysis import status
    for seed, state in ((0, "at target"), (1, "finished")):
        run = tmp_path / "synthetic" / f"seed{seed}"
        write_run(str(run), n_snapshots=9, seed=seed)
        meta = json.load(open(run / "meta.json"))
        meta["params"]["revolutions"] = 60.0
        meta.update(state=state, target_rev=1.0, sessions=[{"started": "2026-01-01T00:00:00+00:00", "from_rev": 0.0,
                                                             "to_rev": 1.0, "wall_s": 3600, "threads": 1,
                                                             "ended": "2026-01-01T01:00:00+00:00"}])
        json.dump(meta, open(run / "meta.json", "w"))
    assert status.main(["--results", str(tmp_path)]) == 0
    for line in capsys.readouterr().out.splitlines()[1:]:
        assert "at target" in line and "(study 60)" in line and "2.5 d" in line, line  # 59 rev at 1 rev/h


def test_status_says_finished_by_the_rule_the_run_ends_by(tmp_path, capsys):
    """"finished" with the study's rows (run_meta.study_rows, the row the run itself ends at, whatever
    its revolution says after rounding to whole steps) stays finished; one row fewer is at target."""
    from analysis import status
    from yade_scripts import run_meta
    for seed, fewer in ((0, 0), (1, 1)):
        run = tmp_path / "synthetic" / f"seed{seed}"
        p = write_run(str(run), n_snapshots=9, seed=seed)
        meta = json.load(open(run / "meta.json"))
        meta["params"]["revolutions"] = 1.01  # 40.4 rows: the study ends at row 41 (rev 1.025)
        rows = run_meta.study_rows(meta["params"]) - fewer
        assert rows == 41 - fewer
        meta.update(rows_written=rows, revolutions_done=rows / p["timeseries_per_rev"])  # 40 rows: rev 1.0, within
        # half a row of 1.01, which a rule of its own in status took for finished
        json.dump(meta, open(run / "meta.json", "w"))
    assert status.main(["--results", str(tmp_path)]) == 0
    lines = capsys.readouterr().out.splitlines()[1:]
    assert lines[0].split()[2] == "finished" and lines[1].split()[2:4] == ["at", "target"], lines


def test_a_row_being_written_by_a_live_run_is_not_read_nor_an_error(tmp_path):
    """timeseries.csv of a live run may end in a row cut short (it is being appended): the loader
    reads the complete rows, and a cut cell is never taken for a NaN."""
    run = tmp_path / "synthetic" / "seed0"
    write_run(str(run), n_snapshots=5, finished=False)
    path = run / "timeseries.csv"
    whole = path.read_text()
    last = whole.splitlines()[-1]
    path.write_text(whole + last[: len(last) // 2])  # half a row more
    assert len(runs.load_timeseries(str(run))) == len(whole.splitlines()) - 1


def test_an_analysis_stopped_before_analysis_json_leaves_tables_the_next_one_knows(tmp_path, monkeypatch):
    """The audit: an analysis stopped (a full disk, a kill) after writing its tables and before
    analysis.json, in a thinned folder, was refused by every later analysis ('bed_profiles.csv
    differs from what the analysis wrote'), though the table was right. The tables' hashes are
    recorded first (layout.ANALYSIS_PENDING): the next analysis goes on, and removes the record."""
    from analysis import thin
    from yade_scripts import layout as lay

    run = str(tmp_path / "synthetic" / "seed0")
    write_run(run, n_snapshots=25, finished=False)
    assert thin.main([run]) == 0
    real_row = report.bed_row

    def new_code(params):  # a changed analysis: bed_profiles.csv's rows of the kept snapshots change
        row = real_row(params)
        return lambda s: {**row(s), "large_fraction_0": 0.5}
    monkeypatch.setattr(report, "bed_row", new_code)
    real_json = lay.write_json

    def full_disk(path, data):
        if os.path.basename(path) == lay.ANALYSIS:
            raise OSError(28, "No space left on device", path)
        real_json(path, data)
    monkeypatch.setattr(lay, "write_json", full_disk)
    with pytest.raises(OSError):
        report.analyse_run(run, force=True)
    assert os.path.exists(os.path.join(run, lay.ANALYSIS_PENDING))
    monkeypatch.setattr(lay, "write_json", real_json)
    summary = report.analyse_run(run)  # was: RunDataError, for good
    assert summary["tables_sha256"][lay.BED_PROFILES] == report.file_sha256(os.path.join(run, lay.BED_PROFILES))
    assert not os.path.exists(os.path.join(run, lay.ANALYSIS_PENDING))


def test_a_thinned_folders_table_cut_short_with_its_analysis_gone_is_refused(tmp_path):
    """The audit: a thinned folder's bed_profiles.csv cut mid-line with analysis.json gone was taken
    (31 of 61 rows kept, silently): the rows of the snapshots thin deleted cannot be made again, so
    the analysis refuses the table, naming it, and writes nothing."""
    from analysis import thin
    from yade_scripts import layout as lay

    run = str(tmp_path / "synthetic" / "seed0")
    write_run(run, n_snapshots=25, finished=False)
    assert thin.main([run]) == 0
    os.remove(os.path.join(run, lay.ANALYSIS))
    path = os.path.join(run, lay.BED_PROFILES)
    text = open(path).read()
    open(path, "w").write(text[: len(text) // 2])
    before = open(path).read()
    with pytest.raises(runs.RunDataError, match="bed_profiles.csv: no rows of .* snapshot\\(s\\) that thin deleted"):
        report.analyse_run(run)
    assert open(path).read() == before and not os.path.exists(os.path.join(run, lay.ANALYSIS))
    assert not os.path.exists(os.path.join(run, lay.ANALYSIS_PENDING))  # no table written before the refusal


# numpy's loops for AVX-512 off: the vector units of an older CPU (another rounding of sums and logs)
OTHER_CPU = {"NPY_DISABLE_CPU_FEATURES": "AVX512F AVX512CD AVX512_SKX AVX512_CLX AVX512_CNL AVX512_ICL"}


def test_an_analysis_on_other_vector_units_writes_the_same_analysis_json(tmp_path):
    """The demo run analysed afresh twice, as numpy computes here and with its AVX-512 loops off (as
    on a CPU without them): analysis.json is the same but for its time, its folder and the tables'
    hashes, though the order parameters differ in their last digits (the CSV keeps every digit):
    its numbers are rounded beyond that noise (verdicts.JSON_DIGITS). On a CPU without AVX-512 the
    two analyses are the same anyway. (A synthetic bed shows no such noise: it has to be a real one.)"""
    import shutil

    from numpy.core._multiarray_umath import __cpu_features__

    summaries, tables = [], []
    for env in ({}, OTHER_CPU):
        run_dir = tmp_path / ("other" if env else "here") / "demo" / "seed0"
        shutil.copytree(os.path.join(ROOT, "results", "demo", "seed0"), run_dir)
        out = subprocess.run([PY, "-m", "analysis.report", str(run_dir), "--force"], capture_output=True, text=True,
                             cwd=ROOT, env=dict(os.environ, **env))
        assert out.returncode == 0, out.stderr[-1500:]
        summary = json.loads((run_dir / "analysis.json").read_text())
        for key in ("updated", "tables_sha256", "run"):  # (the run's folder: two here)
            summary.pop(key)
        summaries.append(summary)
        tables.append((run_dir / "order_parameters.csv").read_text())
    assert summaries[0] == summaries[1]
    if __cpu_features__.get("AVX512F"):  # the arithmetic did differ, or the test would prove nothing
        assert tables[0] != tables[1]
