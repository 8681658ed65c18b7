"""The plugin build's reading of apt's sources and of the YADE launcher (no network)."""
import importlib.util
import os
import platform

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


def test_host_cpu_tells_apart_cpus_of_one_name(tmp_path):
    # a virtual machine names Zen 1 and Zen 3 alike; the family and model tell them apart, so a native
    # build is redone and a session's cost is booked to the right CPU
    def cpuinfo(family, model):
        block = f"processor\t: 0\nvendor_id\t: AuthenticAMD\ncpu family\t: {family}\nmodel\t\t: {model}\n" \
                f"model name\t: AMD EPYC\nflags\t\t: fpu avx2\n\n"
        path = tmp_path / f"cpuinfo{family}"
        path.write_text(block + block.replace("processor\t: 0", "processor\t: 1"))
        return str(path)

    zen1, zen3 = build.host_cpu(cpuinfo(23, 1)), build.host_cpu(cpuinfo(25, 1))
    assert zen1 == "AMD EPYC (family 23, model 1)"
    assert zen3 == "AMD EPYC (family 25, model 1)"
    (tmp_path / "bare").write_text("processor\t: 0\nmodel name\t: Some CPU\n")
    assert build.host_cpu(str(tmp_path / "bare")) == "Some CPU"
    assert build.host_cpu(str(tmp_path / "missing")) == platform.machine()


def test_native_arch_is_what_the_compiler_resolves():
    arch = build.native_arch()
    assert arch["march"] and arch["march"] != "native"
    assert len(arch["options_sha256"]) == 64
