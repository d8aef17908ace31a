"""A loading test from a parameter file: ``TEST = cyclic | sand | crushing`` and its keys
(`ballast.inputs.legacy_study_keys`, docs/legacy-inputs.md) mapped onto a study dict, so that
`ballast.scenes.study.run_study` runs it as it runs a study TOML file.

The materials come from the manual's keys (``dens``, ``YoungM`` or ``KN``, ``rns``, ``rzs``,
``amu``, ``eps``, ``ARF``; the wall: ``nu_Wall``, ``eps_Wall``, ``dens_Wall``, ``ARF_Wall``), the
generation from ``cc``, ``pattern``, ``GROWTH``, ``NGROWTH``, ``NFILL``, ``restart`` and the
sizes from ``GRADATION`` or ``IPATTERN``, ``D``, ``DMAX/D``, ``DMIN/D``. The keys a study does not
use (``nstep``, ``NPrint``, ``gz``, ...: a study sets its own time step, duration, outputs and
gravity) are named in a warning.

Example
-------
>>> from ballast.inputs.legacy_study import read_legacy_study
>>> st = read_legacy_study("examples/legacy/cyclic_box.txt")
>>> st["study"]["type"], st["load"]
('cyclic_box', {'type': 'sinusoid', 'mean': 3000.0, 'amplitude': 2500.0, 'frequency': 5.0})
"""
from __future__ import annotations

import os
import re
import warnings

from ..errors import InputError
from ._common import strip_comment
from .legacy import LegacyParameters, read_legacy_parameters, read_legacy_parameters_string
from .legacy_study_keys import STUDY_SPEC

__all__ = ["study_from_legacy", "read_legacy_study", "is_legacy_study", "STUDY_TYPES"]

#: TEST value -> study type of ballast.scenes.study
STUDY_TYPES = {"cyclic": "cyclic_box", "sand": "sand", "crushing": "crushing"}

# keys of the manual a study reads (the rest are named in a warning)
_USED_ALL = {"dens", "YoungM", "rns", "rzs", "amu", "eps", "ARF", "nu_Wall", "eps_Wall", "cc",
             "pattern", "GROWTH", "NGROWTH", "NFILL", "restart", "IPATTERN", "D", "DMAX/D",
             "DMIN/D", "XO", "YO", "ZO"}
_USED = {"cyclic_box": _USED_ALL | {"TContact"}, "sand": _USED_ALL | {"TContact"},
         "crushing": _USED_ALL | {"BSTRENGTH", "RPBN", "BOND_MODEL"}}
# keys of the manual that go unchanged into [specimen] (study.py reads the legacy spellings)
_SPECIMEN = ("cc", "pattern", "GROWTH", "NGROWTH", "NFILL", "restart")
_SIZES = ("IPATTERN", "D", "DMAX/D", "DMIN/D")
# study-key -> (table path, key) for the plain one-to-one keys
_PLAIN = {
    "SEED": ("study", "seed"), "OUTPUT": ("study", "output"),
    "GRADATION": ("specimen", "gradation"), "GRADATION_SCALE": ("specimen", "scale"),
    "BED_DEPTH": ("specimen", "bed_depth"),
    "CYCLES": ("test", "cycles"), "SLEEPER_WIDTH": ("test", "sleeper_width"),
    "SLEEPER_LENGTH": ("test", "sleeper_length"), "SLEEPER_HEIGHT": ("test", "sleeper_height"),
    "SERVO_EVERY": ("test", "servo_every"), "ALPHA": ("test", "alpha"),
    "VCI": ("sand", "vci"), "FOULING": ("sand", "fouling"),
    "SAND_SIZE_RATIO": ("sand", "size_ratio"), "E_F": ("sand", "e_f"),
    "GS_F": ("sand", "gs_f"), "VIBRATION": ("sand", "vibration"),
    "VIBRATE_TIME": ("sand", "vibrate_time"), "P0075": ("sand", "p0075"),
    "SAND_ROLLING": ("sand", "rolling"),
    "LEVEL_STRESS": ("level", "stress"), "LEVEL_FRICTION": ("level", "friction"),
    "FINAL_STRAIN": ("crushing", "final_strain"), "STRAIN_RATE": ("crushing", "strain_rate"),
    "SEAT_STRESS": ("crushing", "seat_stress"),
}
_LOAD = {"sinusoid": {"LOAD_MEAN": "mean", "LOAD_AMPLITUDE": "amplitude",
                      "LOAD_FREQUENCY": "frequency"},
         "train": {"LOAD_PEAK": "peak", "LOAD_BASE": "base", "TRAIN_SPEED": "speed",
                   "CAR_LENGTH": "car_length", "INFLUENCE_LENGTH": "influence_length"}}
_REQUIRED_LOAD = {"sinusoid": ("LOAD_MEAN", "LOAD_AMPLITUDE", "LOAD_FREQUENCY"),
                  "train": ("LOAD_PEAK", "LOAD_BASE", "TRAIN_SPEED")}
# the tests each test-specific key belongs to
_ONLY = {"cyclic_box": set(), "sand": set(), "crushing": set()}
for _k in ("LOAD", "CYCLES", "SLEEPER_WIDTH", "SLEEPER_LENGTH", "SLEEPER_HEIGHT",
           "SERVO_EVERY", "ALPHA", *_LOAD["sinusoid"], *_LOAD["train"]):
    _ONLY["cyclic_box"].add(_k)
    _ONLY["sand"].add(_k)
for _k in ("VCI", "FOULING", "SAND_SIZE_RATIO", "E_F", "GS_F", "VIBRATION", "VIBRATE_TIME",
           "P0075", "SAND_ROLLING", "dens_Sand", "amu_Sand", "eps_Sand", "ARF_Sand"):
    _ONLY["sand"].add(_k)
for _k in ("SPHERES_PER_STONE", "BOND_MODULUS_FILL", "KN_FILL", "AMU_FILL", "LEVEL_STRESS",
           "LEVEL_FRICTION", "FINAL_STRAIN", "STRAIN_RATE", "SEAT_STRESS", "BOND_MODULUS"):
    _ONLY["crushing"].add(_k)
_ALL_ONLY = set().union(*_ONLY.values())


def _err(p, key, message):
    return InputError(message, p.file, p.lines.get(key), key)


def _material(p, friction, restitution, density, rolling, stiffness=None):
    """A material dict (keywords of Scene.add_material) from the file's keys."""
    m = {"density": p[density] if density in p else p["dens"]}
    if stiffness is not None:
        m["normal_stiffness"] = stiffness
    elif "KN" in p:
        m["normal_stiffness"] = p["KN"]
    else:
        m["youngs_modulus"] = p["YoungM"]
    for prop, key in (("stiffness_ratio", "rns"), ("damping_ratio", "rzs")):
        if key in p:
            m[prop] = p[key]
    m["restitution"] = p[restitution]
    m["friction"] = p[friction]
    for key in rolling:
        if key in p:
            m["rolling_friction"] = p[key]
            break
    return m


def _region(p):
    o = [p.get("XO", 0.0), p.get("YO", 0.0), p.get("ZO", 0.0)]
    if "BOX" in p and "CYLINDER" in p:
        raise _err(p, "CYLINDER", "give BOX or CYLINDER, not both (the region the bed is made "
                                  f"in; BOX is on line {p.lines['BOX']})")
    if "BOX" in p:
        return {"type": "box", "lo": o, "hi": [a + b for a, b in zip(o, p["BOX"])]}
    if "CYLINDER" in p:
        r, h = p["CYLINDER"]
        return {"type": "cylinder", "center": o[:2], "radius": r, "z0": o[2], "z1": o[2] + h}
    raise _err(p, "TEST", "a loading test needs the region its bed is made in: BOX = lx ly lz "
                          "[m] or CYLINDER = radius height [m]")


def study_from_legacy(params):
    """The study dict (`ballast.scenes.study`) of a parameter file with ``TEST`` set.

    ``params`` is a `LegacyParameters` (`read_legacy_parameters`), or a path. Every problem is
    an `InputError` naming the file, the line and the key. The dict's ``_base`` is the file's
    folder (a relative ``CACHE`` is found there, as for a study TOML file).
    """
    p = params if isinstance(params, LegacyParameters) else read_legacy_parameters(params)
    if "TEST" not in p:
        raise InputError("not a loading test: the key TEST (cyclic, sand or crushing) is "
                         "missing", p.file, None, "TEST")
    kind = STUDY_TYPES[p["TEST"]]
    for key in p:
        if key in _ALL_ONLY and key not in _ONLY[kind]:
            raise _err(p, key, f"{key} is not a key of TEST = {p['TEST']} (see "
                               "docs/legacy-inputs.md, 'Loading tests')")
    need = ["dens", "eps", "amu", "nu_Wall", "eps_Wall"]
    for key in need:
        if key not in p:
            raise _err(p, key, f"required key {key!r} is missing (the materials of the test "
                               "need it: see docs/legacy-inputs.md)")
    if ("KN" in p) == ("YoungM" in p):
        raise _err(p, "KN" if "KN" in p else "TEST",
                   "give the contact stiffness once: YoungM [Pa] or KN [N/m]" +
                   (f" (YoungM is on line {p.lines['YoungM']})" if "KN" in p else ""))
    study = {"study": {"type": kind}, "materials": {}, "specimen": {}}
    for key, (table, name) in _PLAIN.items():
        if key in p:
            study.setdefault(table, {})[name] = p[key]
    study["study"].setdefault("seed", 1)
    if "OUTPUT" not in p:
        study["study"]["output"] = f"{kind}.h5"

    ballast = _material(p, "amu", "eps", "dens", ("ARF",))
    wall = _material(p, "nu_Wall", "eps_Wall", "dens_Wall", ("ARF_Wall", "ARF"))
    m = study["materials"]
    if kind == "crushing":
        # the file's materials are those under the platen; the stones are deposited and
        # levelled soft and slippery (a dense bed, quickly: examples/crushing.toml)
        m["crushing_ballast"], m["crushing_wall"] = ballast, wall
        kn, mu = p.get("KN_FILL", 1e5), p.get("AMU_FILL", 0.1)
        fill = {}
        for name, mat in (("ballast", ballast), ("wall", wall)):
            fill[name] = {"density": mat["density"], "normal_stiffness": kn}
            fill[name].update({k: mat[k] for k in ("stiffness_ratio", "damping_ratio",
                                                   "restitution") if k in mat})
            fill[name]["friction"] = mu
        m["ballast"], m["wall"] = fill["ballast"], fill["wall"]
    else:
        m["ballast"], m["wall"] = ballast, wall

    sp = study["specimen"]
    sp["region"] = _region(p)
    sizes = [k for k in _SIZES if k in p]
    if "GRADATION" in p and sizes:
        raise _err(p, sizes[0], f"the sizes are given twice: GRADATION (line "
                                f"{p.lines['GRADATION']}) and {sizes[0]}; give one")
    if "GRADATION" not in p:
        if "IPATTERN" not in p or "D" not in p:
            raise _err(p, "TEST", "a loading test needs the particle sizes: GRADATION = NAME, "
                                  "or IPATTERN and D (with DMAX/D, DMIN/D)")
        if "GRADATION_SCALE" in p:
            raise _err(p, "GRADATION_SCALE", "GRADATION_SCALE scales a GRADATION; with "
                                             "IPATTERN and D the sizes are given in metres")
        for k in sizes:
            sp[k] = p[k]
    for k in _SPECIMEN:
        if k in p:
            sp[k] = p[k]
    sp["cache"] = p.get("CACHE", os.path.splitext(os.path.basename(p.file))[0] +
                        ".specimen.npz")
    if "TContact" in p and kind != "crushing":
        if p["TContact"] == 2 and "KN" in p:
            raise _err(p, "TContact", "TContact = 2 (Hertz-Mindlin) takes its stiffness from "
                                      f"YoungM, not KN (line {p.lines['KN']})")
        law = {1: "linear", 2: "hertz"}[p["TContact"]]
        sp["contact_law"] = law
        study.setdefault("test", {})["contact_law"] = law

    if kind == "crushing":
        if "SPHERES_PER_STONE" not in p:
            raise _err(p, "TEST", "TEST = crushing needs bonded stones: SPHERES_PER_STONE = N")
        k = {"type": "agglomerate", "spheres_per_stone": p["SPHERES_PER_STONE"]}
        if "BOND_MODULUS_FILL" in p:
            k["bond"] = {"bond_modulus": p["BOND_MODULUS_FILL"]}
        sp["kind"] = k
        if "level" in study:
            study["level"].setdefault("friction", 0.0)
            if "stress" not in study["level"]:
                raise _err(p, "LEVEL_FRICTION", "LEVEL_FRICTION needs LEVEL_STRESS [Pa] (the "
                                                "stress the levelling plate stops at)")
        bond = _bond(p)
        if bond:
            study.setdefault("crushing", {})["bond"] = bond
    else:
        load_type = p.get("LOAD", "sinusoid")
        other = "train" if load_type == "sinusoid" else "sinusoid"
        for key in _LOAD[other]:
            if key in p:
                raise _err(p, key, f"{key} is a key of LOAD = {other} (LOAD is {load_type})")
        for key in _REQUIRED_LOAD[load_type]:
            if key not in p:
                raise _err(p, key, f"required key {key!r} is missing (LOAD = {load_type} "
                                   "needs it)")
        load = {"type": load_type}
        load.update({name: p[key] for key, name in _LOAD[load_type].items() if key in p})
        if load_type == "train" and load["base"] > load["peak"]:
            raise _err(p, "LOAD_BASE", f"LOAD_BASE = {load['base']:g} N exceeds LOAD_PEAK = "
                                       f"{load['peak']:g} N")
        study["load"] = load
        study.setdefault("test", {})
        if kind == "sand":
            _sand(p, study, ballast)
    unused = [k for k in p if k not in _USED[kind] and k not in STUDY_SPEC]
    if unused:
        warnings.warn(f"{p.file}: keys not used by TEST = {p['TEST']} (a loading test sets "
                      f"its own time step, duration, outputs and gravity): "
                      f"{', '.join(f'{k} (line {p.lines.get(k)})' for k in unused)}",
                      stacklevel=2)
    study["_base"] = os.path.dirname(os.path.abspath(p.file))
    study["_path"] = str(p.file)          # errors of later checks (ballast study --set) name it
    return study


def _bond(p):
    """The crushing test's bond overrides: BOND_MODULUS, or the manual's BSTRENGTH and RPBN
    (ballast.bonds.legacy_bond_settings: strengths BSTRENGTH, modulus BSTRENGTH/RPBN)."""
    bond = {}
    if "BOND_MODEL" in p and p["BOND_MODEL"] != "P":
        raise _err(p, "BOND_MODEL", "the crushing test bonds its stones with parallel bonds "
                                    "(BOND_MODEL = P)")
    if "BSTRENGTH" in p:
        bond["tensile_strength"] = bond["shear_strength"] = p["BSTRENGTH"]
    if "RPBN" in p:
        if "BOND_MODULUS" in p:
            raise _err(p, "BOND_MODULUS", f"the bond modulus is given twice: BOND_MODULUS and "
                                          f"RPBN (line {p.lines['RPBN']}, modulus = "
                                          "BSTRENGTH / RPBN); give one")
        if "BSTRENGTH" not in p:
            raise _err(p, "RPBN", "RPBN is the ratio of BSTRENGTH to the bond modulus: it "
                                  "needs BSTRENGTH")
        if p["RPBN"] <= 0:
            raise _err(p, "RPBN", "RPBN must be > 0 for a bond modulus BSTRENGTH / RPBN")
        bond["bond_modulus"] = p["BSTRENGTH"] / p["RPBN"]
    if "BOND_MODULUS" in p:
        bond["bond_modulus"] = p["BOND_MODULUS"]
    return bond


def _sand(p, study, ballast):
    sand = study.setdefault("sand", {})
    fouling = sand.get("fouling", "explicit")
    if fouling == "implicit":
        for key in ("SAND_SIZE_RATIO", "VIBRATION", "VIBRATE_TIME", "dens_Sand", "amu_Sand",
                    "eps_Sand", "ARF_Sand"):
            if key in p:
                raise _err(p, key, f"{key} needs sand spheres: FOULING = implicit rains none")
        return
    if "SAND_ROLLING" in p:
        raise _err(p, "SAND_ROLLING", "SAND_ROLLING is a key of FOULING = implicit (explicit "
                                      "fouling rains sand spheres with their own ARF_Sand)")
    s = {"density": p.get("dens_Sand", 1000.0 * p.get("GS_F", 2.65))}
    for k in ("youngs_modulus", "normal_stiffness", "stiffness_ratio", "damping_ratio"):
        if k in ballast:
            s[k] = ballast[k]
    s["restitution"] = p.get("eps_Sand", p["eps"])
    s["friction"] = p.get("amu_Sand", 0.5)
    if "ARF_Sand" in p or "ARF" in p:
        s["rolling_friction"] = p.get("ARF_Sand", p.get("ARF"))
    study["materials"]["sand"] = s


_TEST_KEY = re.compile(r"(?:^|[\s,&$])test\s*=", re.IGNORECASE)


def is_legacy_study(path):
    """True if ``path`` is a parameter file with a ``TEST`` key (not a study TOML file).

    Decided from the text alone (a TOML file with a ``[study]`` table is not one); a file that
    cannot be read, or is named ``*.toml``, is not one (the reader then says why)."""
    if os.fspath(path).lower().endswith(".toml") or not os.path.isfile(path):
        return False      # (a FIFO or device would block the read: its reader refuses it)
    try:
        with open(path, "rb") as f:
            text = f.read().decode("utf-8", "replace")
    except OSError:
        return False
    try:
        import tomllib
        if "study" in tomllib.loads(text):
            return False
    except Exception:   # noqa: BLE001 - not TOML: the parameter file's syntax decides below
        pass
    return any(_TEST_KEY.search(strip_comment(line, "!#")) for line in text.splitlines())


def read_legacy_study(path):
    """The study dict of the parameter file ``path`` (see `study_from_legacy`). An ``OUTPUT``
    or ``CACHE`` written in it must lie below the file's folder (docs/security.md); both are
    resolved there (`ballast.scenes.study.run_study`, ``_base``)."""
    from ._common import confined_path
    p = read_legacy_parameters(path)
    study = study_from_legacy(p)
    for key in ("OUTPUT", "CACHE"):
        if key in p:
            confined_path(p[key], ".", p.file, p.lines.get(key), key, f"the {key} path")
    return study


def read_legacy_study_string(text, source="<string>"):
    """The study dict of a parameter file's text (see `study_from_legacy`)."""
    return study_from_legacy(read_legacy_parameters_string(text, source))
