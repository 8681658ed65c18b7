"""The plugin build's reading of apt's sources and of the YADE launcher (no network)."""
import importlib.util
import os

from conftest import ROOT

spec = importlib.util.spec_from_file_location("build", os.path.join(ROOT, "yade_scripts", "contact_law", "build.py"))
build = importlib.util.module_from_spec(spec)
spec.loader.exec_module(build)


def test_mirrors_from_deb822_and_one_line_sources(tmp_path):
    (tmp_path / "sources.list.d").mkdir()
    (tmp_path / "sources.list").write_text(
        "# comment\ndeb [arch=amd64] http://mirror.example/debian bookworm main\n"
        "deb http://security.example/debian-security bookworm-security main\n")
    (tmp_path / "sources.list.d" / "debian.sources").write_text(
        "Types: deb\nURIs: http://other.example/debian/\nSuites: bookworm bookworm-updates\nComponents: main\n\n"
        "Types: deb\nURIs: http://security.example/debian-security\nSuites: bookworm-security\nComponents: main\n\n"
        "Types: deb-src\nURIs: http://src.example/debian\nSuites: bookworm\n\n"
        "Enabled: no\nTypes: deb\nURIs: http://off.example/debian\nSuites: bookworm\n")
    assert build.apt_mirrors(str(tmp_path)) == ["http://mirror.example/debian", "http://other.example/debian"]


def test_installed_yade_is_read_from_its_launcher():
    yade = build.installed_yade()
    assert yade["version"] in build.HEADER_SOURCES
    assert "OPENMP" in yade["features"]
    assert os.path.exists(os.path.join(yade["libdir"], "py", "yade", "__init__.py"))
    assert all(f in build.FEATURE_DEFINES or f in build.IGNORED_FEATURES for f in yade["features"])
