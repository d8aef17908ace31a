"""The scene file (TOML): reading and validation.

The format is described in docs/scene-format.md; it is what `Scene.to_toml` writes, so a scene
round-trips through text. The text is parsed with `tomllib`, then every table is checked here
(unknown keys, types, counts, finite values, ranges, material names) and the scene is built
through the public `Scene` API. Each error is a `ballast.InputError` with the file, the line of
the offending key (or array element) and the field.
"""
from __future__ import annotations

import datetime
import math
import os
import re
import tomllib

import numpy as np

from ..errors import InputError
from ..materials import MAGNITUDES, Material, _finite, _integer
from ..scene import CONTACT_LAWS, Scene, motion_from_dict, validate_mesh
from ._common import confined_path, parse_real, read_text, strip_comment
from .legacy import (GENERATION_KEYS, LEGACY_KEYS, UNUSED_KEYS, canonical_key,
                     check_legacy_value, unused_legacy_keys, EXTENSION_KEYS)
from .meshfile import read_mesh_file
from .structure import read_structure
from .toml_locator import LocatedErrors

__all__ = ["read_scene_toml", "read_scene_toml_string", "read_run_table", "TABLES", "RUN_KEYS"]

#: top-level tables of a scene file
TABLES = ("scene", "materials", "spheres", "walls", "templates", "clumps", "bonds",
          "agglomerates", "run", "legacy")
SCENE_KEYS = ("gravity", "contact_law", "skin")
SPHERE_KEYS = ("material", "center", "radius", "velocity", "angular_velocity", "fixed", "file")
PLANE_KEYS = ("type", "name", "material", "point", "normal", "motion")
MESH_KEYS = ("type", "name", "material", "motion", "vertices", "triangles", "file", "structure",
             "scale", "offset")
MOTION_KEYS = {"fixed": ("type",), "velocity": ("type", "velocity"),
               "sinusoid": ("type", "amplitude", "frequency", "phase")}

# [run]: key -> (kind, lower bound, whether the bound is excluded, upper bound (excluded))
_RUN = {
    "steps": ("int", 1), "time": ("real", 0.0, True), "dt": ("real", 0.0, True),
    "force_dt": ("bool",), "icont": ("int", 1), "isearch": ("int", 1), "seed": ("int", 0),
    "threads": ("int", 1), "max_overlap": ("real", 0.0, True, 1.0), "output_every": ("int", 1),
    "frames": ("int", 1), "history_every": ("int", 1), "checkpoint_every": ("int", 1),
    "write_contacts": ("bool",), "output": ("str",), "wall_slots": ("int", 1, 16),
    "local_damping": ("real", 0.0, False, 1.0),
}
#: keys of the [run] table
RUN_KEYS = tuple(_RUN)
#: [run] reals and their kinds of `ballast.materials.MAGNITUDES`
_RUN_KINDS = {"dt": "time step", "time": "time"}

_TOML_POS = re.compile(r"\s*\(at line (\d+), column (\d+)\)\s*$")
_TOML_END = re.compile(r"\s*\(at end of document\)\s*$")
_PART = r"""(?:[A-Za-z0-9_-]+|"[^"]*"|'[^']*')"""
_KEY_AT_LINE = re.compile(rf"\s*({_PART}(?:\s*\.\s*{_PART})*)\s*=")
_HEADER_AT_LINE = re.compile(rf"\s*\[\[?\s*({_PART}(?:\s*\.\s*{_PART})*)\s*\]")


def read_scene_toml(path):
    """Read a scene file; relative file names in it are relative to its folder."""
    path = os.fspath(path)
    text = read_text(path, "scene file", field="file")
    return read_scene_toml_string(text, source=path, base_dir=os.path.dirname(path) or ".",
                                  confine=True)


def read_scene_toml_string(text, source="<string>", base_dir=".", confine=False):
    """Build a `Scene` from TOML text.

    ``source`` names the text in error messages; ``base_dir`` is where the files it refers to
    (sphere ``.xyz``, mesh ``.stl``/``.obj``, structure files) are looked up. With
    ``confine`` (a scene read from a file) the ``[run]`` output must lie below ``base_dir``
    (`ballast.inputs._common.confined_path`); the scene's ``source_dir`` is ``base_dir``.
    """
    data = parse_toml(text, source)
    r = _Reader(text, source, base_dir)
    r.confine = confine
    scene = r.build(data)
    scene.source_dir = base_dir
    scene.source_file = source if confine else None
    return scene


def read_run_table(table, text="", source="<string>", keys=RUN_KEYS):
    """Validate a ``[run]`` table of another TOML file (a study file) as a scene's is
    validated, allowing only ``keys``; ``text`` (the file's text) gives the errors their line.
    Returns the checked table (as ``scene.run_settings``)."""
    r = _Reader(text, source, ".")
    if not isinstance(table, dict):
        r.fail("expected a table [run]", ("run",), "run")
    r.unknown(table, tuple(keys), ("run",), "[run]")
    return r.run(table)


def parse_toml(text, source):
    """`tomllib.loads`, its errors as `InputError` with the line (also for a document nested
    so deeply that the parser runs out of stack)."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise _syntax_error(exc, text, source) from None
    except RecursionError:
        depth, line = 0, 1
        for k, ch in enumerate(text):      # the line where the nesting passes 100 levels
            depth += ch in "[{"
            depth -= ch in "]}"
            if depth > 100:
                line = text.count("\n", 0, k) + 1
                break
        m = _KEY_AT_LINE.match(text.splitlines()[line - 1]) if text else None
        raise InputError("arrays or tables are nested too deeply to be read (more than the "
                         "parser's stack allows; a scene needs at most 3 levels)", source, line,
                         m.group(1).strip() if m else None) from None


def _syntax_error(exc, text, source):
    msg = str(exc)
    m = _TOML_POS.search(msg)
    line = col = None
    if m:
        line, col = int(m.group(1)), int(m.group(2))
        msg = msg[:m.start()]
    elif _TOML_END.search(msg):
        line = max(1, text.count("\n") + (0 if text.endswith("\n") else 1))
        msg = _TOML_END.sub("", msg) + " at the end of the file"
    field = None
    if line is not None:
        lines = text.splitlines()
        if 0 < line <= len(lines):
            k = _KEY_AT_LINE.match(lines[line - 1]) or _HEADER_AT_LINE.match(lines[line - 1])
            if k:
                field = re.sub(r"\s+", "", k.group(1)).replace('"', "").replace("'", "")
    where = f" (column {col})" if col else ""
    return InputError(f"TOML syntax error: {msg}{where}", source, line, field)


def _kind(v):
    if isinstance(v, bool):
        return f"the boolean {str(v).lower()}"
    if isinstance(v, str):
        return f"the string {v!r}"
    if isinstance(v, (int, float)):
        return f"the number {v!r}"
    if isinstance(v, list):
        return f"an array of {len(v)} value{'s' if len(v) != 1 else ''}" if v else "an empty array"
    if isinstance(v, dict):
        return "a table"
    if isinstance(v, (datetime.date, datetime.time)):
        return f"the date/time {v.isoformat()}"
    return repr(v)


_NUM = (int, float)   # exact types: a bool is not a number here


def _is_number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


class _Reader(LocatedErrors):
    """Validates the parsed tables of one scene file and builds the scene."""

    def __init__(self, text, source, base_dir):
        self.text, self.source, self.base_dir = text, source, base_dir
        self._locator = None
        self.confine = False

    # ------------------------------------------------------------------ error helpers

    def relocate(self, exc, base, prefix=None):
        """Re-raise an error of the Scene API (no file) at the line of the key it names."""
        if exc.file is not None:
            raise exc
        fld = exc.field or ""
        if prefix and fld.startswith(prefix + "."):
            fld = fld[len(prefix) + 1:]
        path = base + tuple(fld.split(".")) if fld else base
        raise InputError(exc.reason, self.source, self.line(path), fld or None) from None

    def unknown(self, table, allowed, path, what):
        for key in table:
            if key not in allowed:
                hint = ""
                if not path and key in SCENE_KEYS:
                    hint = f"; did you mean '{key}' in the [scene] table?"
                self.fail(f"unknown key {key!r} in {what} (allowed: {', '.join(allowed)}){hint}",
                          path + (key,), key)

    # ---------------------------------------------------------------- value checkers
    def number(self, v, path, field=None, lo=None, lo_open=False, hi=None, hi_open=False,
               what="a number"):
        if not _is_number(v):
            self.fail(f"expected {what}, got {_kind(v)}", path, field)
        f = float(v)
        if not math.isfinite(f):
            self.fail(f"expected {what} (finite), got {v!r}", path, field)
        if lo is not None and (f < lo or (lo_open and f == lo)):
            self.fail(f"expected {what} {'>' if lo_open else '>='} {lo:g}, got {v!r}", path,
                      field)
        if hi is not None and (f > hi or (hi_open and f == hi)):
            self.fail(f"expected {what} {'<' if hi_open else '<='} {hi:g}, got {v!r}", path,
                      field)
        return f

    def integer(self, v, path, field=None, lo=None, what="an integer"):
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(f"expected {what}, got {_kind(v)}", path, field)
        if lo is not None and v < lo:
            self.fail(f"expected {what} >= {lo}, got {v}", path, field)
        return v

    def boolean(self, v, path, field=None):
        if not isinstance(v, bool):
            self.fail(f"expected true or false, got {_kind(v)}", path, field)
        return v

    def string(self, v, path, field=None, what="a string"):
        if not isinstance(v, str) or not v:
            self.fail(f"expected {what} (non-empty), got {_kind(v)}", path, field)
        return v

    def vector(self, v, path, field=None, what="[x, y, z]", unit="m"):
        if not isinstance(v, list):
            self.fail(f"expected 3 numbers {what} [{unit}], got {_kind(v)}", path, field)
        if len(v) != 3:
            self.fail(f"expected 3 numbers {what} [{unit}], got {len(v)}", path, field)
        for c in v:
            if not _is_number(c):
                self.fail(f"expected 3 numbers {what} [{unit}], got {_kind(c)} in {v!r}", path,
                          field)
        if not all(math.isfinite(c) for c in v):
            self.fail(f"expected finite numbers {what} [{unit}], got {v!r}", path, field)
        return [float(c) for c in v]

    def vectors(self, v, n, path, field, item, unit):
        """A single vector (one item, or broadcast to ``n``) or a list of vectors: (n, 3)."""
        if isinstance(v, list) and v and all(_is_number(c) or isinstance(c, bool) for c in v):
            vec = self.vector(v, path, field, unit=unit)
            return np.tile(np.asarray(vec), (1 if n is None else n, 1))
        if not isinstance(v, list) or not v:
            if n is None:
                self.fail(f"expected [x, y, z] [{unit}] or a non-empty list of them, got "
                          f"{_kind(v)}", path, field)
            self.fail(f"expected [x, y, z] [{unit}] or a list of {n} of them (one per sphere), "
                      f"got {_kind(v)}", path, field)
        if n is not None and len(v) != n:
            self.fail(f"expected {n} {item} vectors (one per sphere) or a single [x, y, z], got "
                      f"{len(v)}", path, field)
        if all(type(e) is list and len(e) == 3 and type(e[0]) in _NUM and type(e[1]) in _NUM
               and type(e[2]) in _NUM for e in v):     # fast path for large, valid inputs
            out = np.array(v, dtype=float)
            if np.all(np.isfinite(out)):
                return out
        out = np.empty((len(v), 3))
        for j, e in enumerate(v):
            if not isinstance(e, list):
                self.fail(f"{item} {j + 1}: expected [x, y, z] [{unit}], got {_kind(e)}",
                          path + (j,), field)
            out[j] = self.vector(e, path + (j,), field, what=f"[x, y, z] for {item} {j + 1}",
                                 unit=unit)
        return out

    def per_sphere(self, v, n, path, field, check, item, fast=None):
        """A scalar for all ``n`` spheres, or a list of ``n`` values, each passed to check.

        ``fast(array)``, if given, accepts a list of plain numbers in one vectorised test."""
        if isinstance(v, list):
            if len(v) != n:
                self.fail(f"expected {n} {item} (one per sphere) or a single value, got "
                          f"{len(v)}", path, field)
            if fast is not None and all(type(e) in _NUM for e in v):
                a = np.array(v, dtype=float)
                if fast(a):
                    return a
            return [check(e, path + (j,), j) for j, e in enumerate(v)]
        return [check(v, path, None)] * n

    # ----------------------------------------------------------------------- tables
    def build(self, data):
        self.unknown(data, TABLES, (), "the scene file (top-level tables)")
        for name in ("scene", "materials", "templates", "run", "legacy"):
            if name in data and not isinstance(data[name], dict):
                self.fail(f"expected a table [{name}], got {_kind(data[name])}", (name,), name)
        for name in ("spheres", "walls", "clumps"):
            if name in data and not (isinstance(data[name], list)
                                     and all(isinstance(b, dict) for b in data[name])):
                self.fail(f"expected [[{name}]] blocks (an array of tables), got "
                          f"{_kind(data[name])}", (name,), name)
        scene = self.scene_table(data.get("scene", {}))
        self.materials(scene, data.get("materials", {}))
        for k, block in enumerate(data.get("spheres", [])):
            self.spheres(scene, block, ("spheres", k))
        for k, wall in enumerate(data.get("walls", [])):
            self.wall(scene, wall, ("walls", k))
        if "bonds" in data:
            self.bond_table(scene, data["bonds"])
        if "agglomerates" in data:
            self.agglomerates(scene, data["agglomerates"])
        if "templates" in data or "clumps" in data:
            from .clumps_toml import read_clumps, read_templates
            templates = read_templates(self, scene, data.get("templates", {}))
            for k, block in enumerate(data.get("clumps", [])):
                read_clumps(self, scene, block, ("clumps", k), templates)
        scene.run_settings = self.run(data.get("run", {}))
        from ..scene import check_initial_overlaps
        try:      # the stability check's limit of the [run] table (Simulation's default)
            check_initial_overlaps(scene, scene.run_settings.get("max_overlap", 0.3))
        except InputError as exc:
            self.fail(exc.reason, ("spheres",), "center")
        scene.legacy = self.legacy(data.get("legacy", {}))
        # generation keys: `ballast run` generates the key blocks when the scene has no
        # particles (ballast.scenes.legacy_specimen), as for a parameter file, with the same
        # unused keys; a scene that lists its particles does not use them (its bond keys then
        # set the defaults of its agglomerates)
        unused = (set(UNUSED_KEYS + GENERATION_KEYS) if scene.n_spheres or scene.n_clumps
                  else set(unused_legacy_keys(scene.legacy)))
        scene.unused_keys = [k for k in scene.legacy if k in unused]
        return scene

    def scene_table(self, t):
        base = ("scene",)
        self.unknown(t, SCENE_KEYS, base, "[scene]")
        kw = {}
        if "gravity" in t:
            kw["gravity"] = self.vector(t["gravity"], base + ("gravity",), unit="m/s^2")
        if "contact_law" in t:
            law = t["contact_law"]
            if law not in CONTACT_LAWS:
                self.fail(f"expected one of {', '.join(map(repr, CONTACT_LAWS))}, got "
                          f"{_kind(law)}", base + ("contact_law",))
            kw["contact_law"] = law
        if "skin" in t:
            kw["skin"] = self.number(t["skin"], base + ("skin",), lo=0.0, lo_open=True,
                                     what="a length [m]")
        try:
            return Scene(**kw)
        except InputError as exc:
            self.relocate(exc, base)

    def materials(self, scene, mats):
        for name, props in mats.items():
            base = ("materials", name)
            if not isinstance(props, dict):
                self.fail(f"expected a table [materials.{name}] of properties, got "
                          f"{_kind(props)}", base, name)
            self.unknown(props, Material.FIELDS, base, f"[materials.{name}]")
            for key, v in props.items():
                self.number(v, base + (key,), key)
            if "density" not in props:
                self.fail(f"material {name!r} needs density [kg/m^3]", base, "density")
            if "youngs_modulus" not in props and "normal_stiffness" not in props:
                self.fail(f"material {name!r} needs youngs_modulus [Pa] or normal_stiffness "
                          f"[N/m]", base, "youngs_modulus")
            try:
                scene.add_material(name, **props)
            except InputError as exc:
                self.relocate(exc, base, prefix=name)

    def material_names(self, scene, v, n, path):
        defined = [m.name for m in scene.materials]

        def check(e, p, j):
            if not isinstance(e, str):
                self.fail(f"expected a material name, got {_kind(e)}", p, "material")
            if e not in defined:
                self.fail(f"unknown material {e!r} (defined: {', '.join(defined) or 'none'})",
                          p, "material")
            return e
        return self.per_sphere(v, n, path, "material", check, "material names")

    def spheres(self, scene, b, base):
        self.unknown(b, SPHERE_KEYS, base, "[[spheres]]")
        if "file" in b:
            if "center" in b:
                self.fail("give either center or file, not both", base + ("center",))
            centers, radius_col = self.xyz_file(b["file"], base + ("file",))
            n = len(centers)
            if radius_col is None:
                if "radius" not in b:
                    self.fail(f"the file {b['file']!r} has 3 columns (x y z): give radius [m]",
                              base + ("file",), "radius")
                radius = self.radii(b["radius"], n, base + ("radius",))
            else:
                if "radius" in b:
                    self.fail(f"the file {b['file']!r} has a radius column (x y z r): remove "
                              f"radius here", base + ("radius",))
                radius = radius_col
        else:
            if "center" not in b:
                self.fail("a [[spheres]] block needs center = [x, y, z] (or a list of them) or "
                          "file", base, "center")
            centers = self.vectors(b["center"], None, base + ("center",), "center", "centre",
                                   "m")
            n = len(centers)
            if "radius" not in b:
                self.fail("a [[spheres]] block needs radius [m]", base, "radius")
            radius = self.radii(b["radius"], n, base + ("radius",))
        vel = ang = None
        if "velocity" in b:
            vel = self.vectors(b["velocity"], n, base + ("velocity",), "velocity", "velocity",
                               "m/s")
        if "angular_velocity" in b:
            ang = self.vectors(b["angular_velocity"], n, base + ("angular_velocity",),
                               "angular_velocity", "angular velocity", "rad/s")
        fixed = np.zeros(n, bool)
        if "fixed" in b:
            fixed = np.array(self.per_sphere(
                b["fixed"], n, base + ("fixed",), "fixed",
                lambda e, p, j: self.boolean(e, p, "fixed"), "fixed flags"), dtype=bool)
        if "material" not in b:
            self.fail("a [[spheres]] block needs material (a name, or one per sphere)", base,
                      "material")
        mats = self.material_names(scene, b["material"], n, base + ("material",))
        start = 0
        while start < n:          # one add_spheres call per run of equal material
            stop = start + 1
            while stop < n and mats[stop] == mats[start]:
                stop += 1
            sl = slice(start, stop)
            try:
                scene.add_spheres(centers[sl], radius[sl], mats[start],
                                  None if vel is None else vel[sl],
                                  None if ang is None else ang[sl], fixed[sl])
            except InputError as exc:
                self.relocate(exc, base)
            start = stop

    def radii(self, v, n, path, field="radius"):
        def check(e, p, j):
            label = "radius" if j is None else f"radius {j + 1}"
            r = self.number(e, p, field, what=f"{label} as a length [m]")
            if r <= 0:
                self.fail(f"{label} must be a positive length [m], got {e!r}", p, field)
            return r
        r = np.array(self.per_sphere(v, n, path, field, check, "radii",
                                     fast=lambda a: bool(np.all(np.isfinite(a) & (a > 0)))),
                     dtype=float)
        lo, hi = MAGNITUDES["length"]
        bad = np.flatnonzero((r < lo) | (r > hi))
        if bad.size:
            j = int(bad[0])
            try:
                _finite(r[j], "radius", kind="length")
            except InputError as exc:
                self.fail(exc.reason, path + ((j,) if isinstance(v, list) else ()), field)
        return r

    def find_file(self, v, path, what):
        name = self.string(v, path, what=f"the name of a {what}")
        full = os.path.join(self.base_dir, os.path.expanduser(name))
        if not os.path.isfile(full):
            state = "is a directory" if os.path.isdir(full) else "not found"
            self.fail(f"{what} {name!r} {state} (looked for {os.path.abspath(full)!r}; relative "
                      f"names are relative to the scene file's folder)", path)
        return full

    def xyz_file(self, v, path):
        """Centres (N, 3) and radii (N,) or None from a whitespace-column file."""
        full = self.find_file(v, path, "sphere file")
        text = read_text(full, "sphere file")
        rows, ncol, first = [], None, None
        names = ("x", "y", "z", "r")
        for no, raw in enumerate(text.splitlines(), start=1):
            tokens = strip_comment(raw, "#").split()
            if not tokens:
                continue
            if ncol is None:
                if len(tokens) not in (3, 4):
                    raise InputError(f"expected 3 columns 'x y z' or 4 columns 'x y z r', got "
                                     f"{len(tokens)}", full, no, "x")
                ncol, first = len(tokens), no
            elif len(tokens) != ncol:
                raise InputError(f"expected {ncol} columns like line {first}, got {len(tokens)}",
                                 full, no, names[min(len(tokens), ncol) - 1 if
                                                 len(tokens) < ncol else ncol - 1])
            vals = [parse_real(t, full, no, names[c]) for c, t in enumerate(tokens)]
            if ncol == 4 and vals[3] <= 0:
                raise InputError(f"the radius must be a positive length [m], got {tokens[3]}",
                                 full, no, "r")
            for c, x in enumerate(vals):      # the gatekeeper's magnitudes, at this line
                _finite(x, names[c], kind="length" if c == 3 else "coordinate", file=full,
                        line=no)
            rows.append(vals)
        if not rows:
            raise InputError("the sphere file has no data lines (expected 'x y z' or "
                             "'x y z r' per line)", full, 1, "x")
        a = np.array(rows, dtype=float)
        return a[:, :3].copy(), (a[:, 3].copy() if ncol == 4 else None)

    # ------------------------------------------------------------------------ walls
    def motion(self, m, base):
        path = base + ("motion",)
        if not isinstance(m, dict):
            self.fail(f"expected a table {{type = \"fixed\" | \"velocity\" | \"sinusoid\", ...}}, "
                      f"got {_kind(m)}", path, "motion")
        if "type" not in m:
            self.fail("a motion needs type = \"fixed\", \"velocity\" or \"sinusoid\"", path,
                      "motion.type")
        t = m["type"]
        if t not in MOTION_KEYS:
            self.fail(f"unknown motion type {t!r} (expected \"fixed\", \"velocity\" or "
                      f"\"sinusoid\")", path + ("type",), "motion.type")
        allowed = MOTION_KEYS[t]
        for key in m:
            if key not in allowed:
                self.fail(f"unknown key {key!r} for a {t} motion (allowed: {', '.join(allowed)})",
                          path + (key,), f"motion.{key}")
        for key in allowed[1:]:
            if key not in m and key != "phase":
                self.fail(f"a {t} motion needs {key}", path, f"motion.{key}")
        if t == "velocity":
            self.vector(m["velocity"], path + ("velocity",), "motion.velocity", unit="m/s")
        if t == "sinusoid":
            self.vector(m["amplitude"], path + ("amplitude",), "motion.amplitude", unit="m")
            self.number(m["frequency"], path + ("frequency",), "motion.frequency", lo=0.0,
                        lo_open=True, what="a frequency [Hz]")
            if "phase" in m:
                self.number(m["phase"], path + ("phase",), "motion.phase",
                            what="a phase [rad]")
        try:
            return motion_from_dict(m)
        except InputError as exc:
            self.relocate(exc, base)

    def wall(self, scene, w, base):
        if "type" not in w:
            self.fail("a [[walls]] block needs type = \"plane\" or \"mesh\"", base, "type")
        kind = w["type"]
        if kind not in ("plane", "mesh"):
            self.fail(f"unknown wall type {kind!r} (expected \"plane\" or \"mesh\")",
                      base + ("type",))
        allowed = PLANE_KEYS if kind == "plane" else MESH_KEYS
        self.unknown(w, allowed, base, f"a [[walls]] block of type {kind}")
        name = self.string(w["name"], base + ("name",), what="a wall name") if "name" in w \
            else None
        if "material" not in w:
            self.fail("a wall needs material", base, "material")
        defined = [m.name for m in scene.materials]
        mat = self.string(w["material"], base + ("material",), what="a material name")
        if mat not in defined:
            self.fail(f"unknown material {mat!r} (defined: {', '.join(defined) or 'none'})",
                      base + ("material",))
        motion = self.motion(w["motion"], base) if "motion" in w else None
        try:
            if kind == "plane":
                for key in ("point", "normal"):
                    if key not in w:
                        self.fail(f"a plane needs {key} = [x, y, z]", base, key)
                point = self.vector(w["point"], base + ("point",))
                normal = self.vector(w["normal"], base + ("normal",), unit="-")
                scene.add_plane(point, normal, mat, motion=motion, name=name)
            else:
                v, t = self.mesh_geometry(w, base)
                scene.add_mesh(v, t, mat, name=name, motion=motion)
        except InputError as exc:
            self.relocate(exc, base)

    def mesh_geometry(self, w, base):
        given = [k for k in ("vertices", "file", "structure") if k in w]
        if len(given) != 1:
            self.fail("a mesh needs exactly one of: vertices (with triangles), file (.stl or "
                      f".obj) or structure (legacy structure file); got "
                      f"{', '.join(given) or 'none'}", base + ((given[1],) if given[1:] else ()),
                      given[1] if given[1:] else "vertices")
        src = given[0]
        if src != "vertices" and "triangles" in w:
            self.fail(f"triangles go with vertices; a mesh read from {src} brings its own",
                      base + ("triangles",))
        if src == "vertices":
            for key in ("scale", "offset"):
                if key in w:
                    self.fail(f"{key} applies to meshes read from file or structure; write the "
                              f"vertices as they are meant", base + (key,))
            if "triangles" not in w:
                self.fail("vertices need triangles = [[i, j, k], ...] (0-based)", base,
                          "triangles")
            v = self.vectors(w["vertices"], None, base + ("vertices",), "vertices", "vertex",
                             "m")
            t = self.triangles(w["triangles"], base + ("triangles",))
            try:
                return validate_mesh(
                    v, t, name="mesh",
                    line_of_triangle=lambda k: self.line(base + ("triangles", int(k))),
                    line_of_vertex=lambda k: self.line(base + ("vertices", int(k))))
            except InputError as exc:
                fld = "triangles" if str(exc.field).endswith("triangles") else "vertices"
                raise InputError(exc.reason, self.source,
                                 exc.line or self.line(base + (fld,)), fld) from None
        full = self.find_file(w[src], base + (src,),
                              "mesh file" if src == "file" else "structure file")
        v, t = read_mesh_file(full) if src == "file" else read_structure(full)
        if "scale" in w:
            v = v * self.number(w["scale"], base + ("scale",), lo=0.0, lo_open=True,
                                what="a scale factor")
        if "offset" in w:
            v = v + np.asarray(self.vector(w["offset"], base + ("offset",)))
        return v, t

    def triangles(self, v, path):
        if not isinstance(v, list) or not v:
            self.fail(f"expected a non-empty list of [i, j, k] vertex indices, got {_kind(v)}",
                      path, "triangles")
        out = np.empty((len(v), 3), dtype=np.int64)
        for j, e in enumerate(v):
            if (not isinstance(e, list) or len(e) != 3
                    or not all(isinstance(c, int) and not isinstance(c, bool) for c in e)):
                self.fail(f"triangle {j + 1}: expected 3 integer vertex indices [i, j, k] "
                          f"(0-based), got {_kind(e) if not isinstance(e, list) else e!r}",
                          path + (j,), "triangles")
            out[j] = e
        return out

    # -------------------------------------------------------------------- bonds
    def bond_table(self, scene, t):
        """[bonds]: equal-length columns (docs/bonds.md), checked all at once."""
        from ..bonds import COLUMNS, MODELS, BondTable
        if not isinstance(t, dict):
            self.fail(f"expected a table [bonds], got {_kind(t)}", ("bonds",), "bonds")
        self.unknown(t, COLUMNS, ("bonds",), "the [bonds] table")
        for c in COLUMNS:
            if c not in t:
                self.fail(f"the [bonds] table needs the column '{c}'", ("bonds",), c)
            if not isinstance(t[c], list):
                self.fail(f"expected an array, got {_kind(t[c])}", ("bonds", c), c)
        nb = len(t["i"])
        for c in COLUMNS:
            if len(t[c]) != nb:
                self.fail(f"expected {nb} values (as many as bonds.i), got {len(t[c])}",
                          ("bonds", c), c)
        n = scene.n_spheres
        for c in ("i", "j"):
            for k, v in enumerate(t[c]):
                if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < n:
                    self.fail(f"bond {k}: expected a sphere index 0..{n - 1}, got {v!r}",
                              ("bonds", c, k), c)
        for k, v in enumerate(t["model"]):
            if v not in MODELS:
                self.fail(f"bond {k}: expected 'parallel', 'contact' or 'cohesive', got {v!r}",
                          ("bonds", "model", k), "model")
        for c in COLUMNS[3:]:
            for k, v in enumerate(t[c]):
                if not _is_number(v) or not v > 0 or (v == float("inf") and c in COLUMNS[3:6]):
                    self.fail(f"bond {k}: expected a positive number, got {v!r}",
                              ("bonds", c, k), c)
        keys = {}
        for k, (a, b) in enumerate(zip(t["i"], t["j"])):
            key = (min(a, b), max(a, b))
            if a == b or key in keys:
                self.fail(f"bond {k}: spheres {a} and {b} "
                          + ("are the same" if a == b else f"are bonded already (bond {keys[key]})"),
                          ("bonds", "j", k), "j")
            keys[key] = k
        scene.bonds = BondTable.from_dict(t)
        scene._bond_keys = set(keys)

    def agglomerates(self, scene, t):
        if not isinstance(t, dict) or set(t) != {"of"} or not isinstance(t["of"], list):
            self.fail("expected a table [agglomerates] with one array 'of' (agglomerate id per "
                      "sphere, -1 for none)", ("agglomerates",), "agglomerates")
        if len(t["of"]) != scene.n_spheres:
            self.fail(f"expected {scene.n_spheres} ids (one per sphere), got {len(t['of'])}",
                      ("agglomerates", "of"), "of")
        for k, v in enumerate(t["of"]):
            if isinstance(v, bool) or not isinstance(v, int) or v < -1:
                self.fail(f"sphere {k}: expected an agglomerate id >= -1, got {v!r}",
                          ("agglomerates", "of", k), "of")
            if v >= 0:
                scene._agglomerate[k] = v

    # -------------------------------------------------------------------- run, legacy
    def run(self, t):
        base = ("run",)
        self.unknown(t, RUN_KEYS, base, "[run]")
        out = {}
        for key, v in t.items():
            kind, *b = _RUN[key]
            p = base + (key,)
            if kind == "int":
                out[key] = self.integer(v, p, lo=b[0])
                if len(b) > 1 and v > b[1]:
                    self.fail(f"expected an integer <= {b[1]}, got {v}", p)
            elif kind == "real":
                out[key] = self.number(v, p, lo=b[0], lo_open=b[1],
                                       hi=b[2] if len(b) > 2 else None, hi_open=True)
            elif kind == "bool":
                out[key] = self.boolean(v, p)
            else:
                out[key] = self.string(v, p)
            try:       # the gatekeeper's ranges (a seed is 64-bit, dt not 1e-300 s ...)
                if key in _RUN_KINDS:
                    _finite(out[key], key, kind=_RUN_KINDS[key])
                elif key in ("seed", "threads"):
                    _integer(out[key], key, key)
                elif key == "output" and self.confine:
                    confined_path(out[key], self.base_dir, field=key, what="the run file")
            except InputError as exc:
                self.fail(exc.reason, p)
        if "steps" in out and "time" in out:
            self.fail("give steps or time, not both", base + ("time",))
        return out

    def legacy(self, t):
        out, seen = {}, {}
        for key, v in t.items():
            p = ("legacy", key)
            canon = canonical_key(key)
            if canon is None:
                self.fail(f"unknown legacy key {key!r} (allowed: "
                          f"{', '.join(LEGACY_KEYS + EXTENSION_KEYS)})", p, key)
            if canon in seen:
                self.fail(f"legacy key {canon!r} is given twice (as {seen[canon]!r} and "
                          f"{key!r})", p, key)
            seen[canon] = key
            try:
                out[canon] = check_legacy_value(canon, v)
            except InputError as exc:
                raise InputError(exc.reason, self.source, self.line(p), key) from None
        if "DMAX/D" in out and "DMIN/D" in out and out["DMIN/D"] > out["DMAX/D"]:
            self.fail(f"DMIN/D = {out['DMIN/D']:g} exceeds DMAX/D = {out['DMAX/D']:g}",
                      ("legacy", seen["DMIN/D"]), seen["DMIN/D"])
        return out

