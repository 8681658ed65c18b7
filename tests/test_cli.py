"""run_all.sh as a new user meets it: help, and a mistyped command."""
import os
import re
import subprocess

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run_all(*args):
    return subprocess.run(["bash", os.path.join(ROOT, "run_all.sh"), *args], capture_output=True, text=True, timeout=60)


def test_help_lists_every_command_of_the_dispatcher():
    text = open(os.path.join(ROOT, "run_all.sh")).read()
    cases = set(re.findall(r"^  ([a-z]+)(?:\|[a-z-]+)*\)", text, flags=re.M)) - {"default"}
    for flag in ("help", "-h", "--help"):
        out = run_all(flag)
        assert out.returncode == 0 and not out.stderr
        listed = set(re.findall(r"^  \./run_all\.sh ([a-z]+)", out.stdout, flags=re.M))
        assert cases <= listed, cases - listed


def test_a_mistyped_command_exits_2_with_the_nearest_one():
    out = run_all("repotr")
    assert out.returncode == 2 and "did you mean 'report'?" in out.stderr and "thin" in out.stderr


def test_paths_are_read_from_the_callers_folder(tmp_path):
    """A study file, --results and a run folder given relative to the folder run_all.sh is called
    from (not the project's root)."""
    (tmp_path / "mine.toml").write_text('extends = "smoke"\nrevolutions = 0.01\n')
    run_all = os.path.join(ROOT, "run_all.sh")
    proc = subprocess.run([run_all, "run", "mine.toml", "--results", "res"], cwd=tmp_path, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (tmp_path / "res" / "mine" / "seed0" / "meta.json").exists()
    status = subprocess.run([run_all, "status", "--results", "res"], cwd=tmp_path, capture_output=True, text=True)
    assert status.returncode == 0 and "mine" in status.stdout and "finished" in status.stdout
    thin = subprocess.run([run_all, "thin", "res/mine/seed0"], cwd=tmp_path, capture_output=True, text=True)
    assert thin.returncode == 0, thin.stderr[-2000:]


@pytest.mark.parametrize("extra", [[], ["--all-seeds"]])
def test_a_mistyped_study_exits_2_with_the_nearest_one(extra):
    proc = subprocess.run([os.path.join(ROOT, "run_all.sh"), "run", "papr", *extra], capture_output=True, text=True,
                          cwd=ROOT, timeout=300)
    assert proc.returncode == 2 and "did you mean 'paper'?" in proc.stderr, proc.stderr[-1500:]
    assert "Traceback" not in proc.stderr
