"""The loading-test keys of a parameter file: ``TEST = cyclic | sand | crushing`` and the
keys that parameterise each test, in the file's ``KEY = value`` (or namelist) style.

This module only declares and converts the keys; `ballast.inputs.legacy` registers them in its
key table (so they are read, located and validated like the manual's keys) and
`ballast.inputs.legacy_study.study_from_legacy` maps them onto a study dict
(`ballast.scenes.study`). Each key's meaning, units, default and the study key it fills:
`STUDY_KEYS` below, rendered as the table of docs/legacy-inputs.md.

Kinds beyond the manual's (logical, int, real): ``word`` (one of a few words, any case),
``name`` (a file name, quoted or not; quote it in a namelist, where ``/`` ends the group) and
``reals`` (one key, one or more numbers: ``VCI = 0 10 25`` or, in a namelist, ``VCI = 0, 10, 25``).
"""
from __future__ import annotations

from ..errors import InputError
from ..scenes.sand import MAX_SIZE_RATIO
from ._common import parse_real

_POS = dict(lo=0.0, lo_open=True)
_NONNEG = dict(lo=0.0)

# key, kind, bounds, units, default, study key, meaning, tests it applies to
STUDY_KEYS = (
    ("TEST", "word", dict(words=("cyclic", "sand", "crushing")), "", "(none: not a study)",
     "study.type", "the loading test: cyclic sleeper load (`cyclic_box`), sand penetration "
     "(`sand`) or crushing (`crushing`)", "all"),
    ("SEED", "int", dict(lo=0), "", "1", "study.seed", "seeds every random choice", "all"),
    ("OUTPUT", "name", {}, "", "`TEST.h5` (cyclic_box.h5, sand.h5, crushing.h5)",
     "study.output", "the run file (sand: one per VCI level, suffixed `_vciNN`)", "all"),
    ("KN", "real", _POS, "N/m", "(none)", "materials.*.normal_stiffness",
     "normal stiffness of a linear contact, instead of `YoungM` (give one of the two)", "all"),
    ("dens_Wall", "real", _POS, "kg/m^3", "`dens`", "materials.wall.density",
     "density of the walls and the sleeper", "all"),
    ("ARF_Wall", "real", _NONNEG, "", "`ARF`", "materials.wall.rolling_friction",
     "rolling friction against the walls", "all"),
    ("BOX", "reals", dict(n=3, **_POS), "m", "(none)", "specimen.region (box)",
     "lengths x y z of the box the bed is made in, from the origin `XO YO ZO`", "cyclic, sand"),
    ("CYLINDER", "reals", dict(n=2, **_POS), "m", "(none)", "specimen.region (cylinder)",
     "radius and height of the cylinder the bed is made in (axis through `XO YO`, base at "
     "`ZO`)", "crushing"),
    ("GRADATION", "word", dict(words=None), "", "(none: sizes from `IPATTERN`, `D`, `DMAX/D`, "
     "`DMIN/D`)", "specimen.gradation", "a named size table (ballast.scenes.gradation: "
     "tbt2140_special, en13450_A, ...)", "all"),
    ("GRADATION_SCALE", "real", _POS, "", "1", "specimen.scale",
     "factor on every size of `GRADATION`", "all"),
    ("BED_DEPTH", "real", _POS, "m", "0.3", "specimen.bed_depth",
     "bed depth after the strike-off", "all"),
    ("CACHE", "name", {}, "", "`NAME.specimen.npz` beside the file", "specimen.cache",
     "file of the packed specimen (`restart = .true.` reads it back when it matches)", "all"),
    ("SPHERES_PER_STONE", "int", dict(lo=2), "", "(none: single spheres)",
     "specimen.kind (agglomerate)", "the stones are bonded agglomerates of this many spheres",
     "crushing (required)"),
    ("BOND_MODULUS_FILL", "real", _POS, "Pa", "the agglomerate default",
     "specimen.kind.bond.bond_modulus", "bond modulus of the stones while they are deposited",
     "crushing"),
    ("LOAD", "word", dict(words=("sinusoid", "train")), "", "sinusoid", "load.type",
     "the sleeper load: a sinusoid or a passing train", "cyclic, sand"),
    ("LOAD_MEAN", "real", _NONNEG, "N", "(required: sinusoid)", "load.mean",
     "mean sleeper force", "cyclic, sand"),
    ("LOAD_AMPLITUDE", "real", _NONNEG, "N", "(required: sinusoid)", "load.amplitude",
     "amplitude of the sleeper force", "cyclic, sand"),
    ("LOAD_FREQUENCY", "real", _POS, "Hz", "(required: sinusoid)", "load.frequency",
     "frequency of the sleeper force", "cyclic, sand"),
    ("LOAD_PEAK", "real", _POS, "N", "(required: train)", "load.peak",
     "train: the axle-group peak force on the sleeper", "cyclic, sand"),
    ("LOAD_BASE", "real", _NONNEG, "N", "(required: train)", "load.base",
     "train: the force between axle groups (<= `LOAD_PEAK`)", "cyclic, sand"),
    ("TRAIN_SPEED", "real", _POS, "m/s", "(required: train)", "load.speed", "train speed",
     "cyclic, sand"),
    ("CAR_LENGTH", "real", _POS, "m", "25", "load.car_length", "train: length of one car",
     "cyclic, sand"),
    ("INFLUENCE_LENGTH", "real", _POS, "m", "1.2", "load.influence_length",
     "train: length over which the rail spreads an axle load", "cyclic, sand"),
    ("CYCLES", "int", dict(lo=1), "", "10", "test.cycles", "load cycles",
     "cyclic, sand"),
    ("SLEEPER_WIDTH", "real", _POS, "m", "0.4 of the box length", "test.sleeper_width",
     "sleeper width along x", "cyclic, sand"),
    ("SLEEPER_LENGTH", "real", _POS, "m", "the box width less 2 x 5 mm", "test.sleeper_length",
     "sleeper length along y", "cyclic, sand"),
    ("SLEEPER_HEIGHT", "real", _POS, "m", "0.15", "test.sleeper_height", "sleeper height",
     "cyclic, sand"),
    ("SERVO_EVERY", "int", dict(lo=1), "", "derived", "test.servo_every",
     "time steps between force-servo updates", "cyclic, sand"),
    ("ALPHA", "real", dict(lo=0.0, lo_open=True, hi=1.0), "", "1", "test.alpha",
     "force-servo gain (fraction of the force error corrected per update)", "cyclic, sand"),
    ("VCI", "reals", dict(n_min=1, lo=0.0, hi=100.0, hi_open=True), "%", "0 25", "sand.vci",
     "void contaminant index of each fouled bed (0: clean, same vibration)", "sand"),
    ("FOULING", "word", dict(words=("explicit", "implicit")), "", "explicit", "sand.fouling",
     "explicit: sand spheres rained in; implicit: no sand, friction lowered with VCI", "sand"),
    ("SAND_SIZE_RATIO", "real", dict(lo=1.0, lo_open=True, hi=MAX_SIZE_RATIO), "", "8",
     "sand.size_ratio", "d50 of the ballast / diameter of the (coarse-grained) sand", "sand"),
    ("E_F", "real", _POS, "", "0.7", "sand.e_f", "void ratio of the sand in the voids", "sand"),
    ("GS_F", "real", _POS, "", "2.65", "sand.gs_f", "specific gravity of the sand", "sand"),
    ("P0075", "real", dict(lo=0.0, hi=100.0), "%", "0", "sand.p0075",
     "percent of the real sand passing 75 um (for the fouling index FI)", "sand"),
    ("SAND_ROLLING", "logical", {}, "", ".true.", "sand.rolling",
     "implicit fouling: lower the rolling friction with VCI too (.false.: the sliding "
     "friction alone)", "sand (implicit)"),
    ("VIBRATION", "reals", dict(n=2, **_POS), "m, Hz", "0.001 30", "sand.vibration",
     "floor amplitude and frequency while the sand works in", "sand"),
    ("VIBRATE_TIME", "real", _POS, "s", "0.3", "sand.vibrate_time", "vibration time", "sand"),
    ("dens_Sand", "real", _POS, "kg/m^3", "1000 `GS_F`", "materials.sand.density",
     "sand density", "sand (explicit)"),
    ("amu_Sand", "real", _NONNEG, "", "0.5", "materials.sand.friction",
     "sand friction coefficient", "sand (explicit)"),
    ("eps_Sand", "real", dict(lo=0.0, lo_open=True, hi=1.0), "", "`eps`",
     "materials.sand.restitution", "sand restitution coefficient", "sand (explicit)"),
    ("ARF_Sand", "real", _NONNEG, "", "`ARF`", "materials.sand.rolling_friction",
     "sand rolling friction", "sand (explicit)"),
    ("KN_FILL", "real", _POS, "N/m", "1e5", "materials.ballast/wall.normal_stiffness",
     "crushing: normal stiffness while the stones are deposited and levelled", "crushing"),
    ("AMU_FILL", "real", _NONNEG, "", "0.1", "materials.ballast/wall.friction",
     "crushing: friction while the stones are deposited (low: a dense bed)", "crushing"),
    ("LEVEL_STRESS", "real", _POS, "Pa", "(none: no levelling)", "level.stress",
     "crushing: the levelling plate stops once it carries this stress", "crushing"),
    ("LEVEL_FRICTION", "real", _NONNEG, "", "0 (when `LEVEL_STRESS` is given)",
     "level.friction", "crushing: friction while the top is levelled", "crushing"),
    ("FINAL_STRAIN", "real", dict(lo=0.08), "", "0.08", "crushing.final_strain",
     "axial strain the platen goes to", "crushing"),
    ("STRAIN_RATE", "real", _POS, "1/s", "10", "crushing.strain_rate", "platen strain rate",
     "crushing"),
    ("SEAT_STRESS", "real", _POS, "Pa", "50e3", "crushing.seat_stress",
     "zero strain where the platen carries this stress", "crushing"),
    ("BOND_MODULUS", "real", _POS, "Pa", "E_ROCK = 5e11 (or `BSTRENGTH / RPBN`)",
     "crushing.bond.bond_modulus", "bond modulus under the platen", "crushing"),
)

#: canonical key -> (kind, bounds), the form of the key table of `ballast.inputs.legacy`
STUDY_SPEC = {k[0]: (k[1], k[2]) for k in STUDY_KEYS}
#: the kinds this module converts (the manual's kinds are converted by legacy.py)
STUDY_KINDS = ("word", "name", "reals")
STUDY_WHY = {"VCI": "VCI is a percentage of the void volume",
             "SAND_SIZE_RATIO": f"the sand is coarser than 1/{MAX_SIZE_RATIO:g} of the "
                                "ballast (coarse graining) and finer than the ballast",
             "FINAL_STRAIN": "the crushing test goes to at least 8 % strain",
             "ALPHA": "a servo gain is a fraction"}


def _words(key, bounds):
    w = bounds.get("words")
    if w is None and key == "GRADATION":
        from ..scenes.gradation import GRADATIONS
        w = tuple(GRADATIONS)
    return w


def is_list_key(key):
    """True for a key that takes one or more values (``VCI = 0 10 25``)."""
    return STUDY_SPEC.get(key, ("",))[0] == "reals"


def _count(key, values, bounds, file, line):
    n, n_min = bounds.get("n"), bounds.get("n_min", 1)
    if n is not None and len(values) != n:
        raise InputError(f"expected {n} numbers, got {len(values)}", file, line, key)
    if len(values) < n_min:
        raise InputError(f"expected at least {n_min} number{'s' if n_min > 1 else ''}, got "
                         f"{len(values)}", file, line, key)


def _bounds_of(bounds):
    return {k: v for k, v in bounds.items() if k in ("lo", "hi", "lo_open", "hi_open")}


def convert_study_token(key, token, file, line, check):
    """The value of a study key of kind word/name/reals from its text ``token`` (for
    ``reals`` the values joined by spaces). ``check(key, v, file, line)`` checks one number's
    bounds (legacy.py's, so the messages match)."""
    kind, bounds = STUDY_SPEC[key]
    quoted = len(token) >= 2 and token[0] in "'\"" and token[-1] == token[0]
    bare = token[1:-1].strip() if quoted else token.strip()
    if kind == "name":
        if not bare:
            raise InputError("expected a file name, got an empty string", file, line, key)
        return bare
    if kind == "word":
        words = _words(key, bounds)
        low = {w.lower(): w for w in words}
        if bare.lower() not in low:
            raise InputError(f"expected one of {', '.join(words)}, got {token!r}", file, line,
                             key)
        return low[bare.lower()]
    if quoted:
        raise InputError(f"expected numbers, got the string {token}", file, line, key)
    values = [check(key, parse_real(t, file, line, key), file, line)
              for t in bare.replace(",", " ").split()]
    _count(key, values, bounds, file, line)
    return values


def check_study_value(key, value, file, line, check):
    """Validate a Python value for a study key of kind word/name/reals (a scene file's
    ``[legacy]`` table)."""
    kind, bounds = STUDY_SPEC[key]
    if kind in ("name", "word"):
        if not isinstance(value, str):
            raise InputError(f"expected a string, got {value!r}", file, line, key)
        return convert_study_token(key, value, file, line, check)
    vals = value if isinstance(value, (list, tuple)) else [value]
    out = []
    for v in vals:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or v != v or \
                v in (float("inf"), float("-inf")):
            raise InputError(f"expected finite numbers, got {value!r}", file, line, key)
        out.append(check(key, float(v), file, line))
    _count(key, out, bounds, file, line)
    return out


def _rule(kind, b):
    if kind == "word":
        w = b.get("words")
        return "one of " + (", ".join(f"`{x}`" for x in w) if w else "the gradation names")
    if kind == "name":
        return "file name"
    if kind == "logical":
        return "logical"
    r = []
    if b.get("lo") is not None:
        r.append((">" if b.get("lo_open") else ">=") + f" {b['lo']:g}")
    if b.get("hi") is not None:
        r.append(("<" if b.get("hi_open") else "<=") + f" {b['hi']:g}")
    base = {"int": "integer", "real": "real"}.get(kind)
    if kind == "reals":
        base = f"{b['n']} reals" if "n" in b else "1 or more reals"
    return base + (" " + ", ".join(r) if r else "")


def study_keys_markdown():
    """The table of docs/legacy-inputs.md ("Loading tests"), made from `STUDY_KEYS`."""
    rows = ["| key | type, rule | meaning | units | default | study key | tests |",
            "|---|---|---|---|---|---|---|"]
    for key, kind, b, units, default, maps, meaning, tests in STUDY_KEYS:
        rows.append(f"| `{key}` | {_rule(kind, b)} | {meaning} | "
                    f"{'[' + units + ']' if units else ''} | {default} | `{maps}` | {tests} |")
    return "\n".join(rows) + "\n"
