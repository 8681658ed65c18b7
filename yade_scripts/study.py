"""Load, extend and validate a study file (``studies/<name>.toml``).

A study is the physics of one campaign: geometry, particles, contact law, time step,
rotation, boundary, seeds, length and output cadence. ``extends = "paper"`` takes every
value of ``studies/paper.toml`` and overrides the keys given (a path ending in .toml is
taken relative to the extending file). Loading resolves the chain,
checks every key (unknown key, wrong type, out-of-range value, a fill that does not fit,
a time step above the stability estimate) and returns a flat dict of parameters.

Plain Python (tomllib, math): used by the YADE scripts and by the analysis alike.
"""
import math
import os
import tomllib

STUDIES_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "studies")


class StudyError(ValueError):
    """A study file that cannot be run; the message names the key and the value."""


def _positive(v):
    return v > 0


def _fraction(v):
    return 0 < v < 1


# the most sides (or rings) a drum may have: the paper's drum needs 96 sides for a sagitta of
# 0.08 mm; 4096 sides of a 0.3 m drum leave 4e-8 m. More only costs memory (facets, strips).
MAX_SEGMENTS = 4096

# key: (type, check, what the check means, doc)
# the densest random placement the packing can make (a denser gas of spheres jams before it settles)
PLACEMENT_MAX = 0.35

SCHEMA = {
    "description": (str, None, "", "one line saying what the study is for"),
    # drum
    "D": (float, _positive, "> 0", "drum diameter [m]"),
    "L": (float, _positive, "> 0", "drum length along the axis y [m]"),
    "omega": (float, _positive, "> 0", "angular speed of drum and end walls about +y [rad/s]"),
    "boundary": (str, lambda v: v in ("walls", "periodic"), "one of 'walls', 'periodic'",
                 "'walls': flat end walls rotating with the drum; 'periodic': periodic along the axis"),
    "cylinder_segments": (int, lambda v: 12 <= v <= MAX_SEGMENTS, f"in [12, {MAX_SEGMENTS}]",
                          "sides of the polygon that approximates the cylinder"),
    "axial_segments": (int, lambda v: 1 <= v <= MAX_SEGMENTS, f"in [1, {MAX_SEGMENTS}]",
                       "facet rings along the axis (periodic needs >= 4)"),
    # particles
    "species": (str, lambda v: v in ("bidisperse", "small", "large"), "one of 'bidisperse', 'small', 'large'",
                "bidisperse mixture, or a monodisperse bed of one species"),
    "radius_small": (float, _positive, "> 0", "radius of the small species [m]"),
    "radius_large": (float, _positive, "> 0", "radius of the large species [m]"),
    "number_ratio": (int, lambda v: v >= 1, ">= 1", "small particles per large particle"),
    "fill_fraction": (float, _fraction, "in (0, 1)", "bed volume at dense packing / drum volume"),
    "dense_packing_fraction": (float, lambda v: 0 < v <= 0.7405, "in (0, 0.7405]",
                               "solid fraction of the dense bed that defines the fill"),
    "density": (float, _positive, "> 0", "particle density [kg/m^3]"),
    # contact law
    "kn": (float, _positive, "> 0", "normal spring constant k_n [N/m]"),
    "restitution": (float, lambda v: 0 < v <= 1, "in (0, 1]", "normal restitution coefficient"),
    "eta_t": (float, lambda v: v >= 0, ">= 0", "tangential viscous coefficient eta_t [kg/s]"),
    "mu": (float, lambda v: v >= 0, ">= 0", "Coulomb friction coefficient"),
    # run
    "dt": (float, _positive, "> 0", "time step [s]"),
    "gravity": (float, lambda v: v >= 0, ">= 0", "gravitational acceleration along -z [m/s^2]"),
    "revolutions": (float, _positive, "> 0", "revolutions to simulate after the onset of rotation"),
    "seeds": (list, lambda v: len(v) > 0 and all(type(s) is int and s >= 0 for s in v) and len(set(v)) == len(v),
              "a non-empty list of distinct integers >= 0", "random seeds, one run each"),
    "placement_solid_fraction": (float, lambda v: 0 < v <= PLACEMENT_MAX, f"in (0, {PLACEMENT_MAX}]",
                                 "solid fraction of the region where particles are first placed at random"),
    "settle_speed": (float, _positive, "> 0", "settling ends when no particle is faster [m/s]"),
    "settle_max_time": (float, _positive, "> 0", "settling ends at the latest after this time [s]"),
    # output
    "timeseries_per_rev": (int, lambda v: v >= 1, ">= 1", "rows of timeseries.csv per revolution"),
    "snapshots_per_rev": (int, lambda v: v >= 1, ">= 1", "snapshots (and checkpoints) per revolution"),
    "cell_target": (int, lambda v: v >= 2, ">= 2", "particles per filled cell for the order parameters"),
    # numerics
    "contact_engine": (str, lambda v: v in CONTACT_ENGINES, "one of 'fused', 'interaction_loop'",
                       "'fused': DrumContactEngine (analytic strips, Verlet list); 'interaction_loop': "
                       "YADE's collider + Ig2/Ip2/Law2 functors on facets (the reference)"),
    "fused_shell": (str, lambda v: v in FUSED_SHELLS, "one of 'strips', 'facet_triangles'",
                    "the fused engine's shell: 'strips' (one contact per rectangular strip: the physics); "
                    "'facet_triangles' (two triangles per strip, each its own contact, as the interaction_loop "
                    "chain's facets: for comparing the two engines; walled drums only)"),
}
# Keys that may change between the segments of one run without making it another run:
# what it is called, which seeds and how far it goes, how it is analysed, which engine
# computes the contacts (meta.json's sessions record which one each segment used).
NOT_PHYSICS = ("description", "seeds", "revolutions", "cell_target", "contact_engine")
# Keys added after runs were made, with the value those runs implicitly used.
DEFAULTS_OF_OLDER_RUNS = {"contact_engine": "interaction_loop", "fused_shell": "strips"}
META_KEYS = ("extends",)
CONTACT_ENGINES = ("fused", "interaction_loop")
FUSED_SHELLS = ("strips", "facet_triangles")


# a study file is a few lines: one larger than this is not one (and is not read to its end)
MAX_STUDY_BYTES = 1 << 20


def _read(path):
    if not os.path.exists(path):
        raise StudyError(f"study file not found: {path}{did_you_mean(path)}")
    if not os.path.isfile(path):  # a folder, a device (/dev/zero), a pipe
        raise StudyError(f"{path}: not a study file (a {'folder' if os.path.isdir(path) else 'special file'})")
    try:
        with open(path, "rb") as f:
            text = f.read(MAX_STUDY_BYTES + 1)
    except OSError as e:
        raise StudyError(f"{path}: cannot be read ({e.strerror or e})") from None
    if len(text) > MAX_STUDY_BYTES:
        raise StudyError(f"{path}: larger than {MAX_STUDY_BYTES} bytes: not a study file")
    try:
        return tomllib.loads(text.decode())
    except UnicodeDecodeError as e:
        raise StudyError(f"{path}: not text ({e})") from None
    except (tomllib.TOMLDecodeError, ValueError) as e:  # ValueError: e.g. an integer of > 4300 digits
        raise StudyError(f"{path}: not valid TOML: {e}") from None


def study_names():
    """The studies in studies/ by name."""
    return sorted(os.path.splitext(f)[0] for f in os.listdir(STUDIES_DIR) if f.endswith(".toml"))


def did_you_mean(path):
    """' (did you mean 'x'?)' for a study in studies/ close to a path's name, else ''."""
    import difflib

    if os.path.dirname(os.path.abspath(path)) != os.path.abspath(STUDIES_DIR):
        stem = os.path.splitext(os.path.basename(path))[0]  # extends = "paper.toml" beside another folder's file
        return f" (a bare name is a study of studies/: extends = {stem!r})" if stem in study_names() else ""
    close = difflib.get_close_matches(os.path.splitext(os.path.basename(path))[0], study_names(), n=1)
    return f" (did you mean '{close[0]}'? the studies: {', '.join(study_names())})" if close else \
        f" (the studies: {', '.join(study_names())})"


def study_path(name_or_path, relative_to=None):
    """studies/<name>.toml for a bare name; a path (ending in .toml or with a folder) as given,
    relative to `relative_to` (the extending file's folder) or the working directory."""
    if not (name_or_path.endswith(".toml") or os.sep in name_or_path):
        return os.path.join(STUDIES_DIR, name_or_path + ".toml")
    return os.path.abspath(os.path.join(relative_to or os.getcwd(), name_or_path))


def _resolve(path, seen):
    if path in seen:
        raise StudyError(f"{path}: 'extends' makes a cycle: {' -> '.join(seen + [path])}")
    raw = _read(path)
    parent = raw.get("extends")
    if parent is None:
        return dict(raw), [path]
    if not isinstance(parent, str):
        raise StudyError(f"{path}: extends = {parent!r}: must be the name of a study")
    base, chain = _resolve(study_path(parent, relative_to=os.path.dirname(path)), seen + [path])
    base.update(raw)
    return base, chain + [path]


def load_with(name_or_path, overrides, where):
    """The params of a study with some keys set otherwise (a sweep's combination), validated as a
    study file extending it would be; StudyError naming `where` when they are not valid."""
    raw, _ = _resolve(study_path(name_or_path), [])
    raw = dict(raw, **overrides)
    params = {k: v for k, v in raw.items() if k not in META_KEYS}
    validate(params, where=where)
    return params


def load(name_or_path):
    """Resolve and validate a study; returns (name, params, chain of files)."""
    path = study_path(name_or_path)
    raw, chain = _resolve(path, [])
    params = {k: v for k, v in raw.items() if k not in META_KEYS}
    validate(params, where=os.path.basename(path))
    return os.path.splitext(os.path.basename(path))[0], params, chain


def value_problem(key, value):
    """What is wrong with the value of a SCHEMA key ("key = value: must be ..."), or None: its type
    (an int where a float is asked is one), a finite number, SCHEMA's check. The study files'
    validation and the check of a run's recorded params (run_meta.load_meta) both ask it."""
    typ, check, meaning, _ = SCHEMA[key]
    if typ is float and type(value) is int:
        try:
            value = float(value)
        except OverflowError:
            return f"{key} = an integer of {value.bit_length()} bits: must be a finite number (too large for a float)"
    if type(value) is not typ:
        return f"{key} = {value!r:.200}: must be of type {typ.__name__}" + (f" ({meaning})" if check is not None else "")
    if typ is float and not math.isfinite(value):
        return f"{key} = {value!r}: must be a finite number"
    if check is not None and not check(value):
        return f"{key} = {value!r:.200}: must be {meaning}"
    return None


def validate(params, where="study"):
    for key, value in params.items():
        if key not in SCHEMA:
            import difflib

            close = difflib.get_close_matches(key, list(SCHEMA), n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise StudyError(f"{where}: unknown key '{key}' (= {value!r}){hint}; known keys: {', '.join(sorted(SCHEMA))}")
        problem = value_problem(key, value)
        if problem:
            raise StudyError(f"{where}: {problem}")
        if SCHEMA[key][0] is float:
            params[key] = float(value)
    missing = [k for k in SCHEMA if k not in params and k != "description"]
    if missing:
        raise StudyError(f"{where}: missing keys: {', '.join(missing)}")
    p = params
    if p["radius_large"] < p["radius_small"]:
        raise StudyError(f"{where}: radius_large = {p['radius_large']!r}: must be >= radius_small = {p['radius_small']!r}")
    r_max = max_radius(p)
    if 2 * r_max >= min(p["L"], p["D"] / 4):
        raise StudyError(f"{where}: radius {r_max!r}: particles do not fit in a drum of D = {p['D']!r}, L = {p['L']!r}")
    if p["fused_shell"] == "facet_triangles" and p["boundary"] == "periodic":
        raise StudyError(f"{where}: fused_shell = {p['fused_shell']!r}: only for walled drums (boundary = 'walls'), "
                         f"not boundary = {p['boundary']!r}")
    if p["boundary"] == "periodic" and p["axial_segments"] < 4:
        raise StudyError(f"{where}: axial_segments = {p['axial_segments']!r}: a periodic drum needs >= 4 "
                         "(no facet may span more than a quarter of the periodic cell)")
    try:
        solid = p["fill_fraction"] * p["dense_packing_fraction"] * drum_volume(p)
        room = placement_room(p)
        counts = particle_counts(p)
    except (OverflowError, ZeroDivisionError) as e:
        raise StudyError(f"{where}: D = {p['D']!r}, L = {p['L']!r}, radius_small = {p['radius_small']!r}, "
                         f"radius_large = {p['radius_large']!r}: the drum's volume or particle count is not a "
                         f"finite number ({e})") from None
    present = {"bidisperse": (0, 1), "small": (0,), "large": (1,)}[p["species"]]
    if any(counts[i] < 1 for i in present):
        raise StudyError(f"{where}: fill_fraction = {p['fill_fraction']!r}: the bed would hold {counts[0]} small and "
                         f"{counts[1]} large particles (species = {p['species']!r}, number_ratio = "
                         f"{p['number_ratio']!r}); a {p['species']} bed needs at least one of each of its species")
    if solid / room > p["placement_solid_fraction"]:
        fits = p["fill_fraction"] * p["placement_solid_fraction"] / (solid / room)
        fix = (f"raise placement_solid_fraction to {solid / room:.3f} (at most {PLACEMENT_MAX}) or lower fill_fraction "
               f"to {fits:.3g}" if solid / room <= PLACEMENT_MAX else
               f"lower fill_fraction to {fits:.3g} (or to {fits * PLACEMENT_MAX / p['placement_solid_fraction']:.3g} "
               f"with placement_solid_fraction = {PLACEMENT_MAX}, its largest)")
        raise StudyError(f"{where}: fill_fraction = {p['fill_fraction']!r}: the bed does not fit; its solid volume "
                         f"{solid:.4g} m^3 is {solid / room:.3f} of the drum's room for particle centres "
                         f"{room:.4g} m^3, above placement_solid_fraction = {p['placement_solid_fraction']!r}: {fix}")
    if p["timeseries_per_rev"] % p["snapshots_per_rev"] != 0:
        raise StudyError(f"{where}: snapshots_per_rev = {p['snapshots_per_rev']!r}: must divide timeseries_per_rev = "
                         f"{p['timeseries_per_rev']!r} (a snapshot is taken at the end of an output row)")
    froude = p["omega"] ** 2 * (p["D"] / 2) / p["gravity"] if p["gravity"] > 0 else 0.0
    if froude >= 1:
        raise StudyError(f"{where}: omega = {p['omega']!r}: the bed would centrifuge (omega^2 R / g = {froude:.3g} >= 1 "
                         f"for D = {p['D']!r}, gravity = {p['gravity']!r})")
    dt_max = stable_dt(p)
    if p["dt"] > dt_max:
        raise StudyError(f"{where}: dt = {p['dt']!r}: above the stability estimate {dt_max:.3g} s "
                         "(min of contact duration/50 and the tangential-dashpot limit 2 m/(7 eta_t))")
    steps_per_rev = revolution_period(p) / p["dt"]  # (finite: omega and dt are finite and > 0; may be inf)
    if not steps_per_rev <= MAX_STEPS_PER_REV:
        raise StudyError(f"{where}: omega = {p['omega']!r}, dt = {p['dt']!r}: {steps_per_rev:.3g} time steps a "
                         f"revolution, above {MAX_STEPS_PER_REV:.0e} (the paper's drum takes 8e+05): a run would "
                         "step for days without one revolution")
    if steps_per_rev < p["timeseries_per_rev"]:
        raise StudyError(f"{where}: timeseries_per_rev = {p['timeseries_per_rev']!r}: more rows a revolution than its "
                         f"{steps_per_rev:.4g} time steps (omega = {p['omega']!r}, dt = {p['dt']!r}): at most one row "
                         "a step")
    return params


def physics_changes(old, new):
    """Keys whose values differ between two resolved studies, ignoring NOT_PHYSICS keys."""
    keys = (set(old) | set(new)) - set(NOT_PHYSICS)
    return sorted(k for k in keys if old.get(k, DEFAULTS_OF_OLDER_RUNS.get(k)) != new.get(k, DEFAULTS_OF_OLDER_RUNS.get(k)))


def sphere_volume(r):
    return 4.0 / 3.0 * math.pi * r ** 3


def particle_counts(p):
    """(n_small, n_large) of a study: the bed's solid volume is fill_fraction *
    dense_packing_fraction * V_drum; a bidisperse bed is made of n_large units of (1 large +
    number_ratio small) spheres, n_large = round(V_s / v_unit); a monodisperse bed has
    round(V_s / v) spheres of its one species."""
    solid = p["fill_fraction"] * p["dense_packing_fraction"] * drum_volume(p)
    if p["species"] == "small":
        return int(round(solid / sphere_volume(p["radius_small"]))), 0
    if p["species"] == "large":
        return 0, int(round(solid / sphere_volume(p["radius_large"])))
    unit = sphere_volume(p["radius_large"]) + p["number_ratio"] * sphere_volume(p["radius_small"])
    n_large = int(round(solid / unit))
    return p["number_ratio"] * n_large, n_large


def max_radius(p):
    return p["radius_small"] if p["species"] == "small" else p["radius_large"]


def min_radius(p):
    return p["radius_large"] if p["species"] == "large" else p["radius_small"]


def drum_volume(p):
    return math.pi * (p["D"] / 2) ** 2 * p["L"]


def placement_room(p):
    """Volume available to particle centres (drum shrunk by the largest radius) [m^3]."""
    r = max_radius(p)
    length = p["L"] if p["boundary"] == "periodic" else p["L"] - 2 * r
    return math.pi * (p["D"] / 2 - r) ** 2 * length


def stable_dt(p):
    """Stability estimate of the explicit integration [s].

    Normal: a contact of two of the lightest spheres lasts t_c = pi sqrt(m/(2 k_n)); we
    require dt <= t_c/50. Tangential: the slip of a sphere pair relaxes through the dashpot
    with rate eta_t (1/m1 + R1^2/I1 + 1/m2 + R2^2/I2) = 7 eta_t/m; explicit integration of a
    dashpot is stable for dt < 2 m/(7 eta_t).
    """
    m = p["density"] * 4 / 3 * math.pi * min_radius(p) ** 3
    t_contact = math.pi * math.sqrt(m / 2 / p["kn"])
    limits = [t_contact / 50]
    if p["eta_t"] > 0:
        limits.append(2 * m / (7 * p["eta_t"]))
    return min(limits)


def verlet_skin(p):
    """Verlet skin of the fused contact engine [m]: half the smallest radius (1 mm for R = 2 mm:
    ~30 list builds per 20,000 steps in the settled scaled drum). A numerical setting, not physics;
    the LIGGGHTS benchmark uses the same skin."""
    return 0.5 * min(p["radius_small"], p["radius_large"])


MAX_STEPS_PER_REV = 1e9  # time steps a revolution a study may ask for (the paper's: 8e5)


def revolution_period(p):
    """The drum's period [s]: 2 pi / omega."""
    return 2 * math.pi / p["omega"]


def revolutions(omega, t):
    """The revolutions the drum has turned at time t [s] after the onset of rotation: the one place
    they are computed from omega (the rows' "rev", a run's progress, its target)."""
    return omega * t / (2 * math.pi)


def describe_schema():
    """The keys of a study, their meaning and their checks (for the README and --help)."""
    return "\n".join(f"{k:26s} {t.__name__:6s} {doc}" + (f" ({m})" if m else "")
                     for k, (t, _, m, doc) in SCHEMA.items())
