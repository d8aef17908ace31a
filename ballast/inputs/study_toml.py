"""Validation of a study file (TOML, `ballast.scenes.study`): every table and key checked when
read, each problem an `InputError` with the file, the line (`TomlLocator`) and the field.

A study file's tables are keyword arguments of the builders (`ballast.scenes.specimen.generate`,
`ballast.scenes.cyclic_box.build`, ...); the keys each table allows are those arguments (and
the legacy spellings of [specimen]), and each value is checked by the gatekeeper of scalar
values (`ballast.materials._finite` and `_integer`: finite, in range, of a plausible
magnitude). Output and cache paths must lie below the study file's folder
(`ballast.inputs._common.confined_path`).
"""
from __future__ import annotations

from ..errors import InputError
from ..materials import Material, _finite, _integer
from ._common import confined_path
from .scene_toml import _kind, parse_toml
from .toml_locator import LocatedErrors

__all__ = ["validate_study", "STUDY_TABLES"]

STUDY_TYPES = ("cyclic_box", "sand", "crushing", "triaxial")
#: top-level tables of a study file
STUDY_TABLES = ("study", "materials", "specimen", "load", "test", "sand", "level", "crushing",
                "triaxial", "run")
#: study types whose [materials] default to the calibrated set (triaxial.CALIBRATED)
CALIBRATED_DEFAULT = ("triaxial", "cyclic_box", "sand")
#: materials a study uses
MATERIALS = ("ballast", "wall", "sand", "crushing_ballast", "crushing_wall")

# value specs: ("real", kind, lo, lo_open, hi, hi_open) | ("int", lo, hi) | ("bool",) |
# ("str",) | ("choice", options) | ("vec3", kind) | ("path",) | ("any",)
_R = lambda kind="ratio", lo=None, lo_open=False, hi=None, hi_open=False: (  # noqa: E731
    "real", kind, lo, lo_open, hi, hi_open)
_POS_LEN = _R("length", 0.0, True)
_FRACTION = _R("ratio", 0.0, True, 1.0)
_COUNT = ("int", 0, None)
SPECIMEN = {
    "region": ("region",), "gradation": ("gradation",), "scale": _R("ratio", 0.0, True),
    "bed_depth": _POS_LEN, "porosity_estimate": _R("ratio", 0.0, True, 1.0, True),
    "cc": _FRACTION, "pattern": ("int", 0, 1), "growth": _R("ratio", 0.0, True),
    "ngrowth": _COUNT, "growth_stages": ("int", 1, None), "nfill": _COUNT, "settle": _COUNT,
    "local_damping": _R("ratio", 0.0, False, 1.0, True), "kind": ("any",),
    "cache": ("path",), "restart": ("bool",), "contact_law": ("choice", ("linear", "hertz")),
    "dt_factor": _FRACTION, "gravity": ("vec3", "acceleration"),
    # a compacted box bed (cyclic_box.compacted_bed)
    "porosity_target": _R("ratio", 0.0, True, 1.0, True), "compaction_friction": _R("ratio", 0.0),
    # legacy spellings (study.py maps them)
    "GROWTH": _R("ratio", 0.0, True), "NGROWTH": _COUNT, "NFILL": _COUNT,
    "IPATTERN": ("int", 0, None), "D": _POS_LEN, "DMAX/D": _R("ratio", 0.0, True),
    "DMIN/D": _R("ratio", 0.0, True),
}
LOAD = {"sinusoid": {"type": ("str",), "mean": _R("modulus", 0.0), "amplitude": _R("modulus", 0.0),
                     "frequency": _R("frequency", 0.0, True)},
        "train": {"type": ("str",), "peak": _R("modulus", 0.0), "base": _R("modulus", 0.0),
                  "speed": _R("speed", 0.0, True), "car_length": _POS_LEN,
                  "axles": ("any",), "influence_length": _POS_LEN}}
_REQUIRED_LOAD = {"sinusoid": ("mean", "amplitude", "frequency"),
                  "train": ("peak", "base", "speed")}
TEST = {"cycles": ("int", 1, None), "sleeper_width": _POS_LEN, "sleeper_length": _POS_LEN,
        "sleeper_height": _POS_LEN, "gap": _R("length", 0.0), "servo_every": ("int", 1, None),
        "alpha": _R("ratio", 0.0), "v_max": _R("speed", 0.0, True), "layers": ("any",),
        "local_damping": _R("ratio", 0.0, False, 1.0, True),
        "contact_law": ("choice", ("linear", "hertz")), "dt_factor": _FRACTION}
SAND = {"vci": ("any",), "fouling": ("choice", ("explicit", "implicit")),
        "size_ratio": _R("ratio", 0.0, True), "e_f": _R("ratio", 0.0, True),
        "gs_f": _R("ratio", 0.0, True), "vibration": ("any",), "vibrate_time": _R("time", 0.0),
        "p0075": _R("ratio", 0.0), "rolling": ("any",), "cc": _FRACTION, "sweep": ("any",),
        "hold_stones": ("any",), "local_damping": _R("ratio", 0.0, False, 1.0, True),
        "dt_factor": _FRACTION}
LEVEL = {"stress": _R("modulus", 0.0, True), "friction": _R("ratio", 0.0),
         "speed": _R("speed", 0.0, True), "unload": ("any",), "dt_factor": _FRACTION,
         "local_damping": _R("ratio", 0.0, False, 1.0, True), "records": ("int", 1, None)}
CRUSHING = {"spheres_per_stone": ("int", 1, 10000), "bond": ("any",),
            "strain_rate": _R("ratio", 0.0, True), "final_strain": _R("ratio", 0.0, True, 1.0),
            "dt_factor": _FRACTION, "local_damping": _R("ratio", 0.0, False, 1.0, True),
            "sub_radius": ("any",), "strength_scale": _R("ratio", 0.0, True),
            "records": ("int", 1, None), "seat_stress": _R("modulus", 0.0)}
_TABLES = {"specimen": SPECIMEN, "test": TEST, "sand": SAND, "level": LEVEL,
           "crushing": CRUSHING}
# a triaxial study (ballast.scenes.triaxial): [specimen] is layered_specimen's, [test] build's;
# [triaxial]'s keys are ballast.scenes.study.TRIAXIAL_KEYS (their presence and order, q_min <
# q_max, are checked there, after any --set)
TRIAXIAL_SPECIMEN = {
    "diameter": _POS_LEN, "height": _POS_LEN, "gradation": ("gradation",),
    "scale": _R("ratio", 0.0, True), "layers": ("int", 1, None),
    "porosity_target": _R("ratio", 0.0, True, 1.0, True),
    "compaction_friction": _R("ratio", 0.0), "cc": _FRACTION, "kind": ("any",),
    "local_damping": _R("ratio", 0.0, False, 1.0, True), "dt_factor": _FRACTION,
    "contact_law": ("choice", ("linear", "hertz")), "segments": ("int", 3, None),
    "cache": ("path",), "restart": ("bool",)}
TRIAXIAL_TEST = {
    "consolidation_time": _R("time", 0.0), "ramp_time": _R("time", 0.0),
    "alpha": _R("ratio", 0.0, True, 1.0), "n_theta": ("int", 1, None), "n_z": ("int", 1, None),
    "bands": ("int", 1, None), "membrane_every": ("int", 1, None),
    "servo_every": ("int", 1, None), "v_max": _R("speed", 0.0, True),
    "local_damping": _R("ratio", 0.0, False, 1.0, True),
    "contact_law": ("choice", ("linear", "hertz")), "dt_factor": _FRACTION}
TRIAXIAL = {"confining_pressure": _R("modulus", 0.0, True), "deviator_min": _R("modulus", 0.0),
            "deviator_max": _R("modulus", 0.0, True), "frequency": _R("frequency", 0.0, True),
            "cycles": ("int", 1, None)}
_TRIAXIAL_TABLES = {"specimen": TRIAXIAL_SPECIMEN, "test": TRIAXIAL_TEST, "triaxial": TRIAXIAL}


class _StudyReader(LocatedErrors):
    def __init__(self, text, source, base_dir):
        self.text, self.source, self.base_dir = text, source, base_dir
        self._locator = None

    def gate(self, fn, path, *args, **kw):
        """Run a gatekeeper check, re-raised at the line of ``path``."""
        try:
            return fn(*args, **kw)
        except InputError as exc:
            self.fail(exc.reason, path)

    def table(self, d, name, required=True):
        if name not in d:
            if required:
                self.fail(f"missing table [{name}]", (), name)
            return {}
        t = d[name]
        if not isinstance(t, dict):
            self.fail(f"expected a table [{name}], got {_kind(t)}", (name,), name)
        return t

    def keys(self, t, allowed, path, what):
        for k in t:
            if k not in allowed:
                self.fail(f"unknown key {k!r} in {what} (allowed: {', '.join(allowed)})",
                          path + (k,), k)

    def value(self, v, spec, path):
        key = path[-1]
        kind = spec[0]
        if kind == "real":
            _, mk, lo, lo_open, hi, hi_open = spec
            return self.gate(_finite, path, v, key, lo=lo, lo_open=lo_open, hi=hi,
                             hi_open=hi_open, kind=mk)
        if kind == "int":
            return self.gate(_integer, path, v, key, lo=spec[1], hi=spec[2])
        if kind == "bool":
            if not isinstance(v, bool):
                self.fail(f"expected true or false, got {_kind(v)}", path)
        elif kind == "str":
            if not isinstance(v, str):
                self.fail(f"expected a string, got {_kind(v)}", path)
        elif kind == "choice":
            if v not in spec[1]:
                self.fail(f"expected one of {', '.join(map(repr, spec[1]))}, got {_kind(v)}",
                          path)
        elif kind == "vec3":
            if not isinstance(v, list) or len(v) != 3:
                self.fail(f"expected 3 numbers [x, y, z], got {_kind(v)}", path)
            for k, c in enumerate(v):
                self.value(c, _R(spec[1]), path + (k,))
        elif kind == "path":
            return self.gate(confined_path, path, v, self.base_dir, field=key,
                             what=f"the {key} path")
        elif kind == "gradation":
            from ..scenes.gradation import GRADATIONS
            if not isinstance(v, str) or v not in GRADATIONS:
                self.fail(f"unknown gradation {_kind(v)} (expected one of "
                          f"{', '.join(GRADATIONS)})", path)
        elif kind == "region":
            self.region(v, path)
        return v

    def region(self, r, path):
        if not isinstance(r, dict):
            self.fail(f"expected a table {{type = \"box\" | \"cylinder\", ...}}, got {_kind(r)}",
                      path)
        t = r.get("type", "box")
        want = {"box": ("type", "lo", "hi"), "cylinder": ("type", "center", "radius", "z0", "z1")}
        if t not in want:
            self.fail(f"unknown region type {_kind(t)} (expected \"box\" or \"cylinder\")",
                      path + ("type",), "type")
        self.keys(r, want[t], path, f"a {t} region")
        for k in want[t][1:]:
            if k not in r:
                self.fail(f"a {t} region needs {k}", path, k)
        if t == "box":
            lo = [self.value(c, _R("coordinate"), path + ("lo", k))
                  for k, c in enumerate(self._vec(r["lo"], path + ("lo",)))]
            hi = [self.value(c, _R("coordinate"), path + ("hi", k))
                  for k, c in enumerate(self._vec(r["hi"], path + ("hi",)))]
            if not all(a < b for a, b in zip(lo, hi)):
                self.fail(f"a box needs lo < hi in every coordinate, got lo = {lo}, hi = {hi}",
                          path + ("hi",), "hi")
        else:
            c = r["center"]
            if not isinstance(c, list) or len(c) != 2:
                self.fail(f"expected the axis position [x, y] [m] (2 numbers), got {_kind(c)}",
                          path + ("center",))
            for k, x in enumerate(c):
                self.value(x, _R("coordinate"), path + ("center", k))
            self.value(r["radius"], _POS_LEN, path + ("radius",))
            z0 = self.value(r["z0"], _R("coordinate"), path + ("z0",))
            z1 = self.value(r["z1"], _R("coordinate"), path + ("z1",))
            if not z0 < z1:
                self.fail(f"a cylinder needs z0 < z1, got {z0} and {z1}", path + ("z1",))

    def _vec(self, v, path):
        if not isinstance(v, list) or len(v) != 3:
            self.fail(f"expected 3 numbers [x, y, z] [m], got {_kind(v)}", path)
        return v

    def materials(self, t, kind):
        for name, props in t.items():
            p = ("materials", name)
            if name not in MATERIALS:
                self.fail(f"unknown material {name!r} (a study uses: {', '.join(MATERIALS)})",
                          p, name)
            if not isinstance(props, dict):
                self.fail(f"expected a table [materials.{name}], got {_kind(props)}", p, name)
            lines = {k: self.line(p + (k,)) for k in props}
            lines["name"] = self.line(p)
            try:
                Material.create(name, file=self.source, lines=lines, **props)
            except InputError as exc:
                if exc.line is None:
                    raise InputError(exc.reason, self.source, self.line(p), exc.field) from None
                raise
        # a triaxial or cyclic box study without [materials.ballast] takes the calibrated
        # set (ballast.scenes.triaxial.CALIBRATED; study.box_defaults)
        need = ([] if kind in CALIBRATED_DEFAULT else ["ballast"]) + (
            ["crushing_ballast", "crushing_wall"] if kind == "crushing" else [])
        for name in need:
            if name not in t:
                self.fail(f"a {kind} study needs [materials.{name}]", ("materials",), name)

    def build(self, d):
        self.keys(d, STUDY_TABLES, (), "the study file (top-level tables)")
        st = self.table(d, "study")
        self.keys(st, ("type", "seed", "output"), ("study",), "[study]")
        kind = st.get("type", "cyclic_box")
        self.value(kind, ("choice", STUDY_TYPES), ("study", "type"))
        if "seed" in st:
            self.gate(_integer, ("study", "seed"), st["seed"], "seed", "seed")
        if "output" in st:
            self.value(st["output"], ("path",), ("study", "output"))
        self.materials(self.table(d, "materials", required=kind not in CALIBRATED_DEFAULT),
                       kind)
        sp = self.table(d, "specimen")
        if kind != "triaxial" and "region" not in sp:
            self.fail("[specimen] needs region = {type = \"box\", lo = [...], hi = [...]}",
                      ("specimen",), "region")
        if kind == "triaxial":
            self.table(d, "triaxial")
        elif "triaxial" in d:
            self.fail(f"[triaxial] belongs to a study of type \"triaxial\", not {kind!r}",
                      ("triaxial",), "triaxial")
        tables = _TRIAXIAL_TABLES if kind == "triaxial" else _TABLES
        for name, spec in tables.items():
            t = self.table(d, name, required=False)
            self.keys(t, tuple(spec), (name,), f"[{name}]")
            for k, v in t.items():
                self.value(v, spec[k], (name, k))
        if "load" in d:
            ld = self.table(d, "load")
            lt = ld.get("type", "sinusoid")
            if lt not in LOAD:
                self.fail(f"unknown load type {_kind(lt)} (expected \"sinusoid\" or \"train\")",
                          ("load", "type"), "type")
            self.keys(ld, tuple(LOAD[lt]), ("load",), f"a {lt} [load]")
            for k in _REQUIRED_LOAD[lt]:
                if k not in ld:
                    self.fail(f"a {lt} load needs {k}", ("load",), k)
            for k, v in ld.items():
                self.value(v, LOAD[lt][k], ("load", k))
        return d


def validate_study(d, text, source, base_dir):
    """Check a study file's tables (``d``, as `tomllib` read ``text``); returns ``d``."""
    return _StudyReader(text, source, base_dir).build(d)


def read_study_text(text, source, base_dir):
    """Parse and check the TOML text of a study file; syntax errors name their line."""
    d = parse_toml(text, source)
    return validate_study(d, text, source, base_dir)

