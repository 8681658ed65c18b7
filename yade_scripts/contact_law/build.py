"""Build the contact-law plugin against the installed YADE; a no-op when it is up to date.

Debian ships no YADE headers, so the headers come from the upstream source tarball that
Debian's own archive serves (the mirror is read from apt's sources configuration), checked
against a pinned sha256. Only headers are extracted, into the project's build folder; no
YADE code is kept in the repository.

The plugin is placed in a project-local YADE prefix (``.build/prefix``) whose library
folder holds symlinks to the installed YADE libraries and Python modules plus the plugin
in a subfolder; ``yade_scripts/yade`` runs YADE with ``YADE_PREFIX`` pointing there.

Run with the system interpreter: ``/usr/bin/python3 yade_scripts/contact_law/build.py``.
"""
import glob
import hashlib
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import sysconfig
import tarfile
import urllib.request

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
BUILD = os.path.join(ROOT, ".build")
SOURCES = [os.path.join(HERE, f) for f in ("SchaeferLaw.hpp", "SchaeferLaw.cpp", "DrumContactEngine.hpp",
                                           "DrumContactEngine.cpp")]
COMPILED = [s for s in SOURCES if s.endswith(".cpp")]
PLUGIN_NAME = "libdrum_contact_law.so"

# installed YADE version -> upstream source whose headers have its data layout
# (2023.02a: the 2025.2.0 headers give identical class layouts; checked by the tests)
HEADER_SOURCES = {
    "2023.02a": ("2025.2.0", "42702372251bf5e8f07a364bdf30533a1318947e4db90435b1f89293dc029156"),
    "2025.2.0": ("2025.2.0", "42702372251bf5e8f07a364bdf30533a1318947e4db90435b1f89293dc029156"),
}

# yade.config.features -> compile definitions (as YADE's CMakeLists sets them)
FEATURE_DEFINES = {
    "LOGGER": ["-DYADE_BOOST_LOG", "-DBOOST_LOG_DYN_LINK"],
    "COMPLEX_MP": ["-DYADE_COMPLEX_MP"],
    "VTK": ["-DYADE_VTK"],
    "OPENMP": ["-DYADE_OPENMP", "-fopenmp"],
    "GTS": ["-DYADE_GTS"],
    "QT5": ["-DYADE_OPENGL", "-DYADE_QT5"],
    # (no -frounding-math: the plugin has no CGAL code, and the flag keeps sqrt a library call,
    # which stops the pair kernel from being vectorised)
    "CGAL": ["-DYADE_CGAL", "-DCGAL_DISABLE_ROUNDING_MATH_CHECK"],
    "PFVFLOW": ["-DFLOW_ENGINE"],
    "LINSOLV": ["-DLINSOLV"],
    "MPI": ["-DYADE_MPI"],
    "TWOPHASEFLOW": ["-DTWOPHASEFLOW"],
    "LS_DEM": ["-DYADE_LS_DEM"],
    "FEMLIKE": ["-DYADE_FEM"],
    "GL2PS": ["-DYADE_GL2PS"],
    "LBMFLOW": ["-DLBM_ENGINE"],
    "THERMAL": ["-DTHERMAL"],
    "PARTIALSAT": ["-DPARTIALSAT"],
    "POTENTIAL_PARTICLES": ["-DYADE_POTENTIAL_PARTICLES"],
}
IGNORED_FEATURES = {"USEFUL_ERRORS"}


def fail(msg):
    sys.exit(f"build.py: {msg}")


def installed_yade():
    """Version, features and library folder of the installed double-precision YADE."""
    launcher = shutil.which("yade-double") or shutil.which("yade")
    if not launcher:
        fail("no YADE launcher on PATH (apt-get install yade)")
    text = open(os.path.realpath(launcher)).read()
    m = re.search(r"features,version,debugbuild='([^']*)'\.split\(' '\),'([^']*)'", text)
    lib = re.search(r"libPATH='([^']*)'", text)
    suffix = re.search(r"prefix,suffix=.*,'([^']*)'\s*$", text, re.M)
    if not (m and lib and suffix):
        fail(f"cannot read version and features from the YADE launcher {launcher}")
    features = [f for f in m.group(1).split() if f]
    return {
        "version": m.group(2),
        "features": sorted(set(features)),
        "libdir_rel": f"{lib.group(1)}/yade{suffix.group(1)}",
        "libdir": f"/usr/{lib.group(1)}/yade{suffix.group(1)}",
    }


def apt_mirrors(etc="/etc/apt"):
    """Archive URIs of Debian's main suites, from apt's own sources configuration."""
    uris = []
    files = [os.path.join(etc, "sources.list")] + sorted(glob.glob(os.path.join(etc, "sources.list.d", "*.list"))) \
        + sorted(glob.glob(os.path.join(etc, "sources.list.d", "*.sources")))
    for path in files:
        if not os.path.exists(path):
            continue
        text = open(path).read()
        if path.endswith(".sources"):
            for stanza in re.split(r"\n\s*\n", text):
                fields = dict(re.findall(r"^(\w[\w-]*):\s*(.*)$", stanza, re.M))
                if fields.get("Enabled", "yes").lower() == "no":
                    continue
                suites = fields.get("Suites", "").split()
                if "deb" in fields.get("Types", "").split() and any(not s.endswith("-security") for s in suites):
                    uris += fields.get("URIs", "").split()
        else:
            for line in text.splitlines():
                parts = re.sub(r"\[[^]]*\]", "", line.split("#")[0]).split()
                if len(parts) >= 3 and parts[0] == "deb" and not parts[2].endswith("-security"):
                    uris.append(parts[1])
    return [u.rstrip("/") for u in uris if u.startswith(("http://", "https://"))]


def fetch_headers(upstream, sha256):
    dest = os.path.join(BUILD, "yade-headers", upstream)
    if os.path.exists(os.path.join(dest, ".complete")):
        return dest
    os.makedirs(os.path.join(BUILD, "downloads"), exist_ok=True)
    tarball = os.path.join(BUILD, "downloads", f"yade_{upstream}.orig.tar.bz2")
    if not (os.path.exists(tarball) and _sha256(tarball) == sha256):
        errors = []
        for mirror in apt_mirrors():
            url = f"{mirror}/pool/main/y/yade/yade_{upstream}.orig.tar.bz2"
            try:
                with urllib.request.urlopen(url, timeout=120) as r, open(tarball + ".part", "wb") as f:
                    shutil.copyfileobj(r, f)
            except OSError as e:
                errors.append(f"{url}: {e}")
                continue
            if _sha256(tarball + ".part") != sha256:
                errors.append(f"{url}: sha256 mismatch")
                continue
            os.replace(tarball + ".part", tarball)
            break
        else:
            fail("could not fetch YADE headers: " + "; ".join(errors or ["no Debian mirror in apt's sources"]))
    tmp = dest + ".part"
    shutil.rmtree(tmp, ignore_errors=True)
    os.makedirs(tmp)
    with tarfile.open(tarball) as tar:
        members = []
        for m in tar.getmembers():
            parts = m.name.split("/", 1)
            if len(parts) == 2 and m.isfile() and parts[1].split("/")[0] in ("core", "lib", "pkg") \
                    and m.name.endswith((".hpp", ".h", ".ipp")):
                m.name = parts[1]
                members.append(m)
        tar.extractall(tmp, members=members)
    open(os.path.join(tmp, ".complete"), "w").close()
    shutil.rmtree(dest, ignore_errors=True)
    os.replace(tmp, dest)
    return dest


def _sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


# The instruction set the plugin is compiled for (`build.py --target`, `./run_all.sh setup --target`):
# "native", the CPU it is built on (its vector units: the pair kernel's pass 2 is vectorised), or
# "portable", any x86-64 (a cluster whose login and compute nodes differ). Both give the same rows
# to the bit: no fused multiply-adds (-ffp-contract=off) and no reassociation, and every sum is
# taken in a fixed scalar order (DrumContactEngine.cpp), so the vector width changes no result.
TARGETS = {"native": ["-march=native"], "portable": ["-march=x86-64", "-mtune=generic"]}


def compile_flags(yade, headers, target="native"):
    # -O3 -fno-math-errno: inlined sqrt, same IEEE results; -fno-trapping-math: the kernel may compute
    # both branches of a select (no FP exceptions are looked at); -ffp-contract=off: no FMA
    # contraction on FMA machines, so native and portable builds give the same bits
    flags = ["-std=gnu++17", "-O3", "-fno-math-errno", "-fno-trapping-math", "-ffp-contract=off", *TARGETS[target],
             "-fPIC", "-shared", "-DEIGEN_DONT_VECTORIZE", "-DEIGEN_DONT_ALIGN",
             "-DEIGEN_DISABLE_UNALIGNED_ARRAY_ASSERT", "-DYADE_REAL_BIT=64", "-DYADE_REAL_DEC=15",
             "-DMAX_LOG_LEVEL=4", "-DBOOST_BIND_GLOBAL_PLACEHOLDERS", "-DBOOST_ALLOW_DEPRECATED_HEADERS"]
    unknown = [f for f in yade["features"] if f not in FEATURE_DEFINES and f not in IGNORED_FEATURES]
    if unknown:
        fail(f"YADE {yade['version']} has features this build does not know how to match: {unknown}")
    for f in yade["features"]:
        flags += FEATURE_DEFINES.get(f, [])
    includes = [headers, "/usr/include/eigen3", sysconfig.get_paths()["include"]]
    mpi = subprocess.run(["mpicxx", "--showme:incdirs"], capture_output=True, text=True)
    if mpi.returncode == 0:
        includes += mpi.stdout.split()
    return flags + [f"-I{i}" for i in includes]


def make_prefix(yade, plugin_dir):
    """Project-local YADE prefix: symlinks to the installed libraries, plus our plugin folder."""
    libdir = os.path.join(BUILD, "prefix", yade["libdir_rel"])
    os.makedirs(libdir, exist_ok=True)
    for name in os.listdir(yade["libdir"]):
        link = os.path.join(libdir, name)
        target = os.path.join(yade["libdir"], name)
        if os.path.islink(link) and os.readlink(link) == target:
            continue
        if os.path.lexists(link):
            os.remove(link)
        os.symlink(target, link)
    return os.path.join(libdir, plugin_dir)


def host_cpu(cpuinfo="/proc/cpuinfo"):
    """The CPU as a build and a run's session record it: the kernel's model name with its family and
    model, e.g. "AMD EPYC (family 25, model 1)". A virtual machine may name CPUs of different
    generations alike ("AMD EPYC" for Zen 1 and Zen 3), so the name alone says too little. The
    machine type where /proc/cpuinfo has none."""
    fields = {}
    try:
        for line in open(cpuinfo):
            if not line.strip():
                break  # the first processor's block is enough
            key, _, value = line.partition(":")
            fields[key.strip()] = value.strip()
    except OSError:
        pass
    name = fields.get("model name")
    if not name:
        return platform.machine()
    if "cpu family" in fields and "model" in fields:
        return f"{name} (family {fields['cpu family']}, model {fields['model']})"
    return name


def native_arch(compiler="g++"):
    """What -march=native means to the compiler on this host: the architecture it resolves to and a
    hash of every target option it then enables (instruction sets, tuning). A native plugin is redone
    when this changes, and only then: the same CPU name can hide other instruction sets."""
    r = subprocess.run([compiler, "-march=native", "-Q", "--help=target"], capture_output=True, text=True)
    if r.returncode != 0:
        fail(f"{compiler} -march=native -Q --help=target failed: {r.stderr.strip()}")
    march = next((line.split()[-1] for line in r.stdout.splitlines() if line.strip().startswith("-march=")), None)
    return {"march": march, "options_sha256": hashlib.sha256(r.stdout.encode()).hexdigest()}


def read_stamp(path=None):
    """What the plugin in place was built from (plugin.stamp.json), or None."""
    path = path or os.path.join(BUILD, "plugin.stamp.json")
    try:
        return json.load(open(path))
    except (OSError, ValueError):
        return None


def choose_target(argv, stamp):
    """--target T, else $DRUM_BUILD_TARGET, else the target of the plugin in place, else native."""
    target = None
    args = list(argv)
    while args:
        a = args.pop(0)
        if a == "--target" and args:
            target = args.pop(0)
        elif a.startswith("--target="):
            target = a.split("=", 1)[1]
        else:
            fail(f"unknown argument {a!r} (usage: build.py [--target {'|'.join(TARGETS)}])")
    target = target or os.environ.get("DRUM_BUILD_TARGET") or (stamp or {}).get("target") or "native"
    if target not in TARGETS:
        fail(f"--target = {target!r}: must be one of {', '.join(TARGETS)}")
    return target


def main(argv=()):
    yade = installed_yade()
    if yade["version"] not in HEADER_SOURCES:
        fail(f"no compatible headers are known for YADE {yade['version']} "
             f"(known: {', '.join(sorted(HEADER_SOURCES))}); add its source tarball to HEADER_SOURCES")
    upstream, sha256 = HEADER_SOURCES[yade["version"]]
    out_dir = make_prefix(yade, "drum_segregation")
    plugin = os.path.join(out_dir, PLUGIN_NAME)
    stamp_path = os.path.join(BUILD, "plugin.stamp.json")
    previous = read_stamp(stamp_path)
    target = choose_target(argv, previous)
    h = hashlib.sha256()
    for s in SOURCES:
        h.update(open(s, "rb").read())
    headers_dir = os.path.join(BUILD, "yade-headers", upstream)
    flags = compile_flags(yade, headers_dir, target)
    stamp = {"yade": yade, "headers": upstream, "sources_sha256": h.hexdigest(), "target": target,
             "flags": [f for f in flags if f.startswith(("-O", "-f", "-m"))],
             # a native build is redone where -march=native means something else; a portable one is not
             "cpu": host_cpu() if target == "native" else None,
             "native": native_arch() if target == "native" else None}
    if os.path.exists(plugin) and previous == stamp:
        return
    headers = fetch_headers(upstream, sha256)
    os.makedirs(out_dir, exist_ok=True)
    cmd = ["g++", *compile_flags(yade, headers, target), *COMPILED, "-o", plugin + ".part"]
    print(f"building the contact-law plugin for YADE {yade['version']} (headers {upstream}, target {target}: "
          f"{' '.join(TARGETS[target])}) ...", flush=True)
    r = subprocess.run(cmd)
    if r.returncode != 0:
        fail("compilation failed: " + " ".join(cmd))
    os.replace(plugin + ".part", plugin)
    json.dump(stamp, open(stamp_path, "w"), indent=1)
    print(f"plugin: {os.path.relpath(plugin, ROOT)}")


if __name__ == "__main__":
    main(sys.argv[1:])
