"""The sweep file (TOML): reading, validation and the list of points.

A sweep file names a base scene, the scene values to vary (by their path into the scene's TOML
tables), how to sample them (a full grid of lists and ranges, or a Latin hypercube), the seeds
and the outputs to compute from every point's run file. The format is in docs/sweep-format.md.
Every error is a `ballast.InputError` naming the sweep file, the line and the field.

>>> sweep = read_sweep("examples/sweep_box_friction.toml", allow_code=True)
>>> sweep.dims, sweep.shape
(('friction', 'rolling_friction', 'seed'), (3, 2, 2))
>>> sweep.points[0].label()
'friction=0.3, rolling_friction=0.05, seed=1'
"""
from __future__ import annotations

import copy
import hashlib
import importlib
import itertools
import json
import math
import os
import re
import sys
import tomllib
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..inputs._common import read_text
from ..inputs.legacy import canonical_key
from ..inputs._common import confined_path
from ..inputs.scene_toml import (MESH_KEYS, MOTION_KEYS, PLANE_KEYS, RUN_KEYS, SCENE_KEYS,
                                 SPHERE_KEYS, _kind, parse_toml)
from ..materials import _integer
from ..inputs.toml_locator import LocatedErrors
from ..materials import Material

__all__ = ["Sweep", "Parameter", "Output", "Point", "read_sweep", "set_path", "INPUTS",
           "allowed_function", "OUTPUT_MODULES", "ENTRY_POINT_GROUP", "MAX_POINTS"]

TABLES = ("sweep", "latin_hypercube", "parameters", "outputs")
SWEEP_KEYS = ("scene", "output", "seeds", "python_path")
LHS_KEYS = ("points", "seed", "scramble", "optimization")
PARAMETER_KEYS = ("path", "name", "values", "start", "stop", "num", "spacing")
OUTPUT_KEYS = ("name", "function", "input", "group", "kwargs")
#: what an output function is given: the run file's path, or an xarray Dataset of one group
INPUTS = ("path", "dataset")
#: names the results Dataset uses for itself
RESERVED = ("seed", "point", "status", "error", "run_file", "wall_time")
#: scene values a sweep sets itself
OWNED = {("run", "seed"): "seeds are given by `seeds` in [sweep]",
         ("run", "output"): "every point's run file is named by the sweep"}
#: tables that may be missing from the base scene and are created for a swept key
_CREATABLE = ("scene", "run", "legacy")
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
#: the most points (runs) a sweep may have: each is a run of its own with its files, and the
#: list of points (a copy of the scene each) is made when the file is read
MAX_POINTS = 100_000
#: modules of the package whose public functions are registered outputs: a sweep file may
#: name ``MODULE:FUNCTION`` of these without ``--allow-code`` (a function defined in the
#: module itself, named without dots: ``analysis.settlement:final_settlement``)
OUTPUT_MODULES = ("analysis.settlement", "analysis.packing", "analysis.breakage",
                  "analysis.crushing", "analysis.forcechains", "analysis.fragments",
                  "analysis.displacement", "analysis.stats")
#: the entry-point group by which an installed package registers output functions
#: (``[project.entry-points."ballast.sweep_outputs"] name = "pkg.mod:function"``)
ENTRY_POINT_GROUP = "ballast.sweep_outputs"
_FUNCTION = re.compile(r"[A-Za-z_][\w.]*:[A-Za-z_][\w.]*\Z")

# units of the scene values a sweep is likely to vary (docs/scene-format.md)
_UNITS = {
    "density": "kg/m^3", "youngs_modulus": "Pa", "normal_stiffness": "N/m", "radius": "m",
    "skin": "m", "time": "s", "dt": "s", "frequency": "Hz", "phase": "rad",
    "poisson_ratio": "1", "restitution": "1", "friction": "1", "stiffness_ratio": "1",
    "damping_ratio": "1", "rolling_friction": "1", "rolling_damping": "1", "steps": "1",
    "icont": "1", "isearch": "1", "max_overlap": "1", "scale": "1",
}


@dataclass
class Parameter:
    """One swept scene value: ``path`` into the scene's tables, the ``values`` it takes
    (grid) or its bounds ``start``/``stop`` (Latin hypercube)."""
    name: str
    path: tuple
    values: list | None = None
    start: float | None = None
    stop: float | None = None
    spacing: str = "linear"
    integer: bool = False
    line: int | None = None

    @property
    def units(self):
        last = next((p for p in reversed(self.path) if isinstance(p, str)), "")
        return _UNITS.get(last)

    @property
    def path_text(self):
        return ".".join(str(p) for p in self.path)


@dataclass
class Output:
    """One quantity computed from every point's run file by ``function`` ("module:name")."""
    name: str
    function: str
    input: str = "path"
    group: str | None = None
    kwargs: dict = field(default_factory=dict)
    line: int | None = None

    def resolve(self):
        """The callable named by ``function`` (imported here)."""
        mod, _, attr = self.function.partition(":")
        obj = importlib.import_module(mod)
        for part in attr.split("."):
            obj = getattr(obj, part)
        if not callable(obj):
            raise TypeError(f"{self.function} is not callable")
        return obj

    def spec(self):
        return {"name": self.name, "function": self.function, "input": self.input,
                "group": self.group, "kwargs": self.kwargs}


@dataclass
class Point:
    """One run of a sweep: its place in the results (``index``), the parameter ``values``,
    the ``seed``, the scene tables it runs and the ``key`` that names its files."""
    index: tuple
    values: dict
    seed: int
    scene: dict
    key: str

    def label(self):
        vals = ", ".join(f"{k}={_fmt(v)}" for k, v in self.values.items())
        return f"{vals}, seed={self.seed}" if vals else f"seed={self.seed}"


def _fmt(v):
    return f"{v:.6g}" if isinstance(v, float) else str(v)


@dataclass
class Sweep:
    """A validated sweep file (see `read_sweep`)."""
    path: str
    text: str
    scene_path: str
    scene_data: dict
    output_dir: str
    seeds: list
    parameters: list
    outputs: list
    sampling: str = "grid"
    lhs: dict = field(default_factory=dict)
    python_path: list = field(default_factory=list)
    points: list = field(default_factory=list)

    @property
    def dims(self):
        """Dimensions of the results: one per parameter (grid) or ``point``, then ``seed``."""
        if self.sampling == "grid":
            return tuple(p.name for p in self.parameters) + ("seed",)
        return ("point", "seed")

    @property
    def shape(self):
        if self.sampling == "grid":
            return tuple(len(p.values) for p in self.parameters) + (len(self.seeds),)
        return (int(self.lhs["points"]), len(self.seeds))

    @property
    def outputs_key(self):
        """Hash of the output definitions: a point's result is current when it matches."""
        blob = json.dumps([o.spec() for o in self.outputs], sort_keys=True, default=str)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


def set_path(data, path, value):
    """Set ``data[path[0]][path[1]]... = value`` in nested TOML tables (ints index arrays),
    creating the top-level tables ``scene``, ``run`` and ``legacy`` when missing."""
    node = data
    for n, part in enumerate(path[:-1]):
        if isinstance(part, str) and part not in node and n == 0 and part in _CREATABLE:
            node[part] = {}
        node = node[part]
    node[path[-1]] = value


def allowed_function(fn):
    """Why the output function ``fn`` ("module:name") may run without ``--allow-code``, or
    None when it is not registered: a public function of one of `OUTPUT_MODULES` (checked
    without importing anything but that module of this package), or the value of an entry
    point of `ENTRY_POINT_GROUP` (an installed package's registered output)."""
    mod, _, attr = fn.partition(":")
    if mod in OUTPUT_MODULES and _NAME.match(attr) and not attr.startswith("_"):
        import inspect
        obj = getattr(importlib.import_module(mod), attr, None)
        if inspect.isfunction(obj) and obj.__module__ == mod:
            return f"a registered output of {mod}"
        return None
    from importlib.metadata import entry_points
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.value.replace(" ", "") == fn:
            return f"registered by the entry point {ep.name!r} of an installed package"
    return None


def read_sweep(path, allow_code=False, resolve=True, output=None):
    """Read and validate a sweep file; relative names in it are relative to its folder.

    Parameters
    ----------
    allow_code : bool
        Allow output functions other than the registered ones (`allowed_function`): the code
        of any module, found through ``[sweep] python_path`` first (``ballast sweep
        --allow-code``). Without it such a function is refused, and nothing is imported.
    resolve : bool
        Import every output function now, so a missing one is reported here (with its line)
        rather than by every point. ``ballast sweep --list`` reads without: it runs nothing.
    output : str or None
        The output folder given on the command line (any path); None: the file's
        ``[sweep] output``, which must lie below the file's folder (docs/security.md).
    """
    path = os.fspath(path)
    text = read_text(path, "sweep file", field="file")
    r = _Reader(text, path)
    r.allow_code, r.resolve, r.output_arg = allow_code, resolve, output
    return r.build()




def _is_number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


class _Reader(LocatedErrors):
    def __init__(self, text, source):
        self.text, self.source = text, source
        self.base_dir = os.path.dirname(source) or "."
        self._locator = None
        self.allow_code, self.resolve, self.output_arg = False, True, None


    def unknown(self, table, allowed, path, what):
        for key in table:
            if key not in allowed:
                self.fail(f"unknown key {key!r} in {what} (allowed: {', '.join(allowed)})",
                          path + (key,), key)

    def integer(self, v, path, lo=None, what="an integer"):
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(f"expected {what}, got {_kind(v)}", path)
        if lo is not None and v < lo:
            self.fail(f"expected {what} >= {lo}, got {v}", path)
        return v

    def seed(self, v, path):
        try:
            return _integer(v, path[-1] if isinstance(path[-1], str) else "seeds", "seed")
        except InputError as exc:
            self.fail(exc.reason, path)

    def number(self, v, path, what="a number"):
        if not _is_number(v) or not math.isfinite(v):
            self.fail(f"expected {what} (finite), got {_kind(v)}", path)
        return v

    def string(self, v, path, what="a string"):
        if not isinstance(v, str) or not v:
            self.fail(f"expected {what} (non-empty), got {_kind(v)}", path)
        return v

    # ------------------------------------------------------------------------ the file
    def build(self):
        data = parse_toml(self.text, self.source)
        self.unknown(data, TABLES, (), "the sweep file (top-level tables)")
        for name in ("sweep", "latin_hypercube"):
            if name in data and not isinstance(data[name], dict):
                self.fail(f"expected a table [{name}], got {_kind(data[name])}", (name,))
        for name in ("parameters", "outputs"):
            if name in data and not (isinstance(data[name], list)
                                     and all(isinstance(b, dict) for b in data[name])):
                self.fail(f"expected [[{name}]] blocks (an array of tables), got "
                          f"{_kind(data[name])}", (name,))
        if "sweep" not in data:
            self.fail("a sweep file needs a [sweep] table with scene = \"SCENE.toml\"", (),
                      "sweep")
        sw = data["sweep"]
        self.unknown(sw, SWEEP_KEYS, ("sweep",), "[sweep]")
        scene_path, scene_data = self.base_scene(sw)
        python_path = self.python_path(sw.get("python_path", []))
        sampling, lhs = "grid", {}
        if "latin_hypercube" in data:
            sampling, lhs = "latin_hypercube", self.lhs(data["latin_hypercube"])
        params = [self.parameter(b, ("parameters", k), scene_data, sampling)
                  for k, b in enumerate(data.get("parameters", []))]
        if not params:
            self.fail("a sweep needs at least one [[parameters]] block", (), "parameters")
        self.check_names(params)
        self.check_length(scene_data, params, scene_path)
        seeds = self.seeds(sw, scene_data)
        outputs = [self.output(b, ("outputs", k), python_path)
                   for k, b in enumerate(data.get("outputs", []))]
        names = [p.name for p in params]
        seen = set()
        for k, o in enumerate(outputs):
            if o.name in names or o.name in RESERVED or o.name in seen:
                self.fail(f"output name {o.name!r} is already used (by a parameter, another "
                          f"output, or the results: {', '.join(RESERVED)})",
                          ("outputs", k, "name"))
            seen.add(o.name)
        if self.output_arg is not None:      # given on the command line: any folder
            out_dir = os.fspath(self.output_arg)
        else:
            out = sw.get("output", os.path.splitext(os.path.basename(self.source))[0] + "-runs")
            out = self.string(out, ("sweep", "output"), "a folder name")
            try:
                out_dir = confined_path(out, self.base_dir, field="output",
                                        what="the output folder")
            except InputError as exc:
                self.fail(exc.reason, ("sweep", "output"))
        self.check_size(data, params, seeds, sampling, lhs)
        sweep = Sweep(path=self.source, text=self.text, scene_path=scene_path,
                      scene_data=scene_data, output_dir=out_dir,
                      seeds=seeds, parameters=params, outputs=outputs, sampling=sampling,
                      lhs=lhs, python_path=python_path)
        sweep.points = self.points(sweep)
        return sweep

    def check_size(self, data, params, seeds, sampling, lhs):
        """Refuse a sweep of more than `MAX_POINTS` points before they are made."""
        if sampling == "grid":
            n, what = len(seeds), "the grid"
            for p in params:
                n *= len(p.values)
        else:
            n, what = lhs["points"] * len(seeds), "the Latin hypercube"
        if n > MAX_POINTS:
            k = max(range(len(params)), key=lambda j: len(params[j].values or ())) \
                if sampling == "grid" else None
            where = (("parameters", k, "num" if "num" in data["parameters"][k] else "values")
                     if k is not None else ("latin_hypercube", "points"))
            self.fail(f"{what} has {n} points (with the seeds), more than the {MAX_POINTS} a "
                      f"sweep may run (each point is a run with files of its own)", where)

    def base_scene(self, sw):
        if "scene" not in sw:
            self.fail("[sweep] needs scene = \"SCENE.toml\" (the base scene)", ("sweep",),
                      "scene")
        name = self.string(sw["scene"], ("sweep", "scene"), "the name of a scene TOML file")
        full = os.path.join(self.base_dir, os.path.expanduser(name))
        if not os.path.isfile(full):
            self.fail(f"base scene {name!r} not found (looked for {os.path.abspath(full)!r}; "
                      f"relative names are relative to the sweep file's folder)",
                      ("sweep", "scene"))
        from ..inputs.scene_toml import read_scene_toml
        read_scene_toml(full)                 # the base scene itself must be valid
        with open(full, "rb") as fh:
            return full, tomllib.load(fh)

    def python_path(self, v):
        p = ("sweep", "python_path")
        if not isinstance(v, list):
            self.fail(f"expected a list of folder names, got {_kind(v)}", p)
        out = []
        for k, e in enumerate(v):
            e = self.string(e, p + (k,), "a folder name")
            full = os.path.abspath(os.path.join(self.base_dir, e))
            if not os.path.isdir(full):
                self.fail(f"folder {e!r} not found (looked for {full!r})", p + (k,))
            out.append(full)
        return out

    def lhs(self, t):
        base = ("latin_hypercube",)
        self.unknown(t, LHS_KEYS, base, "[latin_hypercube]")
        for key in ("points", "seed"):
            if key not in t:
                self.fail(f"[latin_hypercube] needs {key} (an integer)", base, key)
        out = {"points": self.integer(t["points"], base + ("points",), 1),
               "seed": self.seed(t["seed"], base + ("seed",)),
               "scramble": t.get("scramble", True), "optimization": t.get("optimization")}
        if not isinstance(out["scramble"], bool):
            self.fail(f"expected true or false, got {_kind(out['scramble'])}",
                      base + ("scramble",))
        if out["points"] > MAX_POINTS:
            self.fail(f"points = {out['points']} is more than the {MAX_POINTS} a sweep may run "
                      f"(each point is a run with files of its own)", base + ("points",))
        if out["optimization"] not in (None, "random-cd", "lloyd"):
            self.fail(f"expected \"random-cd\" or \"lloyd\", got {_kind(out['optimization'])}",
                      base + ("optimization",))
        return out

    # ------------------------------------------------------------------- parameters
    def scene_path(self, v, where, scene_data):
        """A path ("materials.granite.friction" or ["legacy", "DMAX/D"]) that addresses one
        value of the base scene, or a key the scene format allows there."""
        if isinstance(v, str):
            parts = v.split(".")
            if not all(parts):
                self.fail(f"expected a dotted path such as \"materials.granite.friction\", got "
                          f"{v!r}", where)
            parts = [int(s) if s.isdigit() else s for s in parts]
        elif isinstance(v, list) and v and all(isinstance(s, (str, int)) for s in v):
            parts = list(v)
        else:
            self.fail(f"expected a dotted path such as \"materials.granite.friction\" (or a "
                      f"list of keys), got {_kind(v)}", where)
        path = tuple(parts)
        text = ".".join(map(str, path))
        if path in OWNED:
            self.fail(f"{text} cannot be swept: {OWNED[path]}", where)
        node, here = scene_data, ()
        for n, part in enumerate(path):
            last = n == len(path) - 1
            if isinstance(part, int):
                if not isinstance(node, list):
                    self.fail(f"{'.'.join(map(str, here)) or 'the scene'} is not an array: "
                              f"{text} cannot index it with {part}", where)
                if part >= len(node):
                    self.fail(f"{text}: the base scene has {len(node)} entries in "
                              f"{'.'.join(map(str, here))} (0-based index {part})", where)
            else:
                if not isinstance(node, dict):
                    self.fail(f"{'.'.join(map(str, here))} is not a table: {text} cannot "
                              f"address a key in it", where)
                if part not in node:
                    if last:
                        allowed = _allowed_keys(here, node, scene_data)
                        if allowed is not None and part in allowed:
                            return path
                        extra = f" (allowed: {', '.join(allowed)})" if allowed else ""
                        self.fail(f"{text}: the base scene has no {part!r} in "
                                  f"{'.'.join(map(str, here)) or 'its top level'}, and it is "
                                  f"not a key the scene format allows there{extra}", where)
                    if n == 0 and part in _CREATABLE and len(path) == 2:
                        allowed = _allowed_keys((part,), {}, scene_data)
                        if path[1] in allowed:
                            return path
                        self.fail(f"{text}: {path[1]!r} is not a key of [{part}] (allowed: "
                                  f"{', '.join(allowed)})", where)
                    self.fail(f"{text}: the base scene has no {part!r} in "
                              f"{'.'.join(map(str, here)) or 'its top level'}", where)
            node, here = node[part], here + (part,)
        if isinstance(node, (dict, list)):
            hint = f" (e.g. {text}.0)" if isinstance(node, list) else ""
            self.fail(f"{text} is {'a table' if isinstance(node, dict) else 'an array'}: "
                      f"address one value in it{hint}", where)
        return path

    def parameter(self, b, base, scene_data, sampling):
        self.unknown(b, PARAMETER_KEYS, base, "[[parameters]]")
        if "path" not in b:
            self.fail("a [[parameters]] block needs path = \"table.key\" (into the scene)", base,
                      "path")
        path = self.scene_path(b["path"], base + ("path",), scene_data)
        if "name" in b:
            name = self.string(b["name"], base + ("name",), "a name")
            if not _NAME.match(name):
                self.fail(f"expected a name of letters, digits and _, got {name!r}",
                          base + ("name",))
        else:
            name = next(str(p) for p in reversed(path) if isinstance(p, str))
        par = Parameter(name=name, path=path, line=self.line(base))
        spacing = b.get("spacing", "linear")
        if spacing not in ("linear", "log"):
            self.fail(f"expected \"linear\" or \"log\", got {_kind(spacing)}", base + ("spacing",))
        par.spacing = spacing
        has_range = "start" in b or "stop" in b
        if "values" in b:
            if sampling != "grid":
                self.fail("a Latin hypercube samples ranges: give start and stop, not values",
                          base + ("values",))
            if has_range or "num" in b or "spacing" in b:
                self.fail("give values, or start/stop/num, not both", base + ("values",))
            par.values = self.values(b["values"], base + ("values",))
            return par
        if not has_range:
            self.fail("a [[parameters]] block needs values = [...] or start, stop (and num for "
                      "a grid)", base, "values")
        for key in ("start", "stop"):
            if key not in b:
                self.fail(f"a range needs both start and stop", base, key)
            self.number(b[key], base + (key,), f"{key} as a number")
        start, stop = b["start"], b["stop"]
        par.start, par.stop = start, stop
        par.integer = isinstance(start, int) and isinstance(stop, int)
        if spacing == "log" and not (start > 0 and stop > 0):
            self.fail(f"log spacing needs start and stop > 0, got {start!r} and {stop!r}",
                      base + ("start",))
        if sampling != "grid":
            if "num" in b:
                self.fail("a Latin hypercube draws [latin_hypercube] points; remove num",
                          base + ("num",))
            if not start < stop:
                self.fail(f"expected start < stop, got {start!r} and {stop!r}", base + ("stop",))
            if par.integer and spacing == "log":
                self.fail("log spacing of integers is not supported; give start and stop as "
                          "reals (1.0)", base + ("spacing",))
            return par
        if "num" not in b:
            self.fail("a range of a grid needs num (the number of values)", base, "num")
        num = self.integer(b["num"], base + ("num",), 1, "num, an integer")
        if num > MAX_POINTS:
            self.fail(f"num = {num} is more than the {MAX_POINTS} points a sweep may run (each "
                      f"point is a run with files of its own)", base + ("num",))
        if num > 1 and start == stop:
            self.fail(f"start and stop are equal ({start!r}): num must be 1", base + ("num",))
        vals = (np.geomspace if spacing == "log" else np.linspace)(start, stop, num)
        if par.integer:
            ints = np.rint(vals)
            if not np.allclose(vals, ints, rtol=0, atol=1e-9 * max(1, abs(stop))):
                self.fail(f"start and stop are integers but num = {num} gives values that are "
                          f"not ({', '.join(f'{x:g}' for x in vals[:4])}...); choose num so "
                          f"the steps are whole, or write start/stop as reals ({float(start)})",
                          base + ("num",))
            par.values = [int(x) for x in ints]
        else:
            par.values = [float(x) for x in vals]
        return par

    def values(self, v, path):
        if not isinstance(v, list) or not v:
            self.fail(f"expected a non-empty list of values, got {_kind(v)}", path)
        kinds = set()
        for k, e in enumerate(v):
            if isinstance(e, bool):
                kinds.add("boolean")
            elif _is_number(e):
                if not math.isfinite(e):
                    self.fail(f"expected finite numbers, got {e!r}", path + (k,))
                kinds.add("number")
            elif isinstance(e, str):
                kinds.add("string")
            else:
                self.fail(f"values must be numbers, strings or booleans (one value of the "
                          f"scene each), got {_kind(e)}", path + (k,))
        if len(kinds) > 1:
            self.fail(f"values must all be of one kind, got {' and '.join(sorted(kinds))}s",
                      path)
        for k, e in enumerate(v):
            if any(e == f and type(e) is type(f) or (_is_number(e) and _is_number(f) and e == f)
                   for f in v[:k]):
                self.fail(f"value {e!r} is given twice", path + (k,))
        return list(v)

    def check_names(self, params):
        seen = {}
        for k, p in enumerate(params):
            if p.name in RESERVED:
                self.fail(f"parameter name {p.name!r} is reserved ({', '.join(RESERVED)}); give "
                          f"name = \"...\"", ("parameters", k, "path"), "name")
            if p.name in seen:
                j = seen[p.name]
                if params[j].path == p.path:
                    self.fail(f"{p.path_text} is swept twice", ("parameters", k, "path"))
                self.fail(f"two parameters would be called {p.name!r} ({params[j].path_text} and "
                          f"{p.path_text}); give one of them name = \"...\"",
                          ("parameters", k, "path"), "name")
            seen[p.name] = k

    def check_length(self, scene_data, params, scene_path):
        run = scene_data.get("run", {})
        swept = {p.path for p in params}
        if not ({"steps", "time"} & set(run)) and not ({("run", "steps"), ("run", "time")}
                                                      & swept):
            self.fail(f"the base scene {os.path.basename(scene_path)!r} has no [run] steps or "
                      f"time, and no parameter sets run.steps or run.time", ("sweep", "scene"))
        for k, p in enumerate(params):
            other = {("run", "steps"): "time", ("run", "time"): "steps"}.get(p.path)
            if other and other in run:
                self.fail(f"the base scene sets run.{other}: a run is given by steps or by "
                          f"time, not both; remove {other} from its [run] table to sweep "
                          f"{p.path_text}", ("parameters", k, "path"))

    def seeds(self, sw, scene_data):
        if "seeds" not in sw:
            return [scene_data.get("run", {}).get("seed", 1)]
        v, p = sw["seeds"], ("sweep", "seeds")
        if not isinstance(v, list) or not v:
            self.fail(f"expected a non-empty list of integer seeds, got {_kind(v)}", p)
        for k, e in enumerate(v):
            self.seed(e, p + (k,))
            if e in v[:k]:
                self.fail(f"seed {e} is given twice", p + (k,))
        return list(v)

    # ---------------------------------------------------------------------- outputs
    def output(self, b, base, python_path):
        self.unknown(b, OUTPUT_KEYS, base, "[[outputs]]")
        for key in ("name", "function"):
            if key not in b:
                self.fail(f"an [[outputs]] block needs {key}", base, key)
        name = self.string(b["name"], base + ("name",), "a name")
        if not _NAME.match(name):
            self.fail(f"expected a name of letters, digits and _, got {name!r}", base + ("name",))
        fn = self.string(b["function"], base + ("function",), "\"module:function\"")
        if not _FUNCTION.match(fn):
            self.fail(f"expected \"module:function\" (e.g. \"analysis.settlement:final_settlement\"), got "
                      f"{fn!r}", base + ("function",))
        inp = b.get("input", "path")
        if inp not in INPUTS:
            self.fail(f"expected one of {', '.join(map(repr, INPUTS))}, got {_kind(inp)}",
                      base + ("input",))
        group = b.get("group")
        if group is not None:
            if inp != "dataset":
                self.fail("group is only used with input = \"dataset\"", base + ("group",))
            self.string(group, base + ("group",), "a group name (e.g. \"history\")")
        kwargs = b.get("kwargs", {})
        if not isinstance(kwargs, dict):
            self.fail(f"expected a table of keyword arguments, got {_kind(kwargs)}",
                      base + ("kwargs",))
        out = Output(name=name, function=fn, input=inp, group=group, kwargs=kwargs,
                     line=self.line(base))
        if not self.allow_code and allowed_function(fn) is None:
            self.fail(f"{fn} is not a registered output function (the public functions of "
                      f"{', '.join(OUTPUT_MODULES)}, or one an installed package registers "
                      f"under the entry point group {ENTRY_POINT_GROUP!r}); a sweep file is "
                      f"data, and naming other code in it runs that code: give --allow-code "
                      f"(read_sweep(..., allow_code=True)) if you trust this file",
                      base + ("function",))
        if not self.resolve:
            return out
        with _on_path(python_path):
            try:
                out.resolve()
            except Exception as exc:      # import errors of user code come in every kind
                self.fail(f"cannot load {fn}: {type(exc).__name__}: {exc} (folders in "
                          f"[sweep] python_path are searched first)", base + ("function",))
        return out

    # ----------------------------------------------------------------------- points
    def points(self, sweep):
        params = sweep.parameters
        if sweep.sampling == "grid":
            combos = [(idx, {p.name: p.values[i] for p, i in zip(params, idx)})
                      for idx in itertools.product(*[range(len(p.values)) for p in params])]
        else:
            samples = latin_hypercube(params, **sweep.lhs)
            for p, col in zip(params, samples):
                p.values = col.tolist()
            combos = [((k,), {p.name: p.values[k] for p in params})
                      for k in range(sweep.lhs["points"])]
        files = _referenced_files(sweep.scene_data, os.path.dirname(sweep.scene_path))
        points = []
        for idx, vals in combos:
            for s, seed in enumerate(sweep.seeds):
                data = copy.deepcopy(sweep.scene_data)
                for p in params:
                    set_path(data, p.path, vals[p.name])
                data.setdefault("run", {})["seed"] = seed
                data["run"].pop("output", None)
                points.append(Point(index=idx + (s,), values=vals, seed=seed, scene=data,
                                    key=_point_key(data, files)))
        return points


def latin_hypercube(params, points, seed, scramble=True, optimization=None):
    """One array of ``points`` samples per parameter: a Latin hypercube in their ranges.

    Each range is cut into ``points`` equal intervals (in log space for ``spacing = "log"``)
    and every interval holds exactly one sample (scipy.stats.qmc.LatinHypercube, seeded).
    Integer ranges ``start..stop`` (both ends included) are sampled on
    ``[start, stop + 1)`` and floored, so each integer is equally likely.
    """
    from scipy.stats import qmc
    u = qmc.LatinHypercube(d=len(params), scramble=scramble, optimization=optimization,
                           rng=seed).random(points)
    cols = []
    for p, x in zip(params, u.T):
        if p.integer:
            cols.append(np.floor(p.start + x * (p.stop + 1 - p.start)).astype(np.int64))
        elif p.spacing == "log":
            lo, hi = math.log(p.start), math.log(p.stop)
            cols.append(np.exp(lo + x * (hi - lo)))
        else:
            cols.append(p.start + x * (p.stop - p.start))
    return cols


def _allowed_keys(here, node, scene_data):
    """Keys the scene format allows in the table at path ``here`` (None: not known)."""
    if here == ("scene",):
        return list(SCENE_KEYS)
    if here == ("run",):
        return list(RUN_KEYS)
    if len(here) == 2 and here[0] == "materials":
        return list(Material.FIELDS)
    if len(here) == 2 and here[0] == "spheres":
        return list(SPHERE_KEYS)
    if len(here) == 2 and here[0] == "walls":
        return list(PLANE_KEYS if node.get("type") == "plane" else MESH_KEYS)
    if len(here) == 3 and here[0] == "walls" and here[2] == "motion":
        return list(MOTION_KEYS.get(node.get("type"), ()))
    if here == ("legacy",):
        return _LegacyKeys()
    return None


class _LegacyKeys(list):
    """Any spelling of a parameter-file key the [legacy] table accepts."""

    def __contains__(self, key):
        return canonical_key(key) is not None


def _referenced_files(data, base_dir):
    """sha256 of every file the scene refers to, so a changed file makes new points."""
    out = {}
    for table in ("spheres", "walls"):
        for block in data.get(table, []):
            for key in ("file", "structure"):
                name = block.get(key) if isinstance(block, dict) else None
                if isinstance(name, str):
                    full = os.path.join(base_dir, os.path.expanduser(name))
                    try:
                        with open(full, "rb") as fh:
                            out[name] = hashlib.sha256(fh.read()).hexdigest()
                    except OSError:
                        out[name] = None
    return out


def _point_key(data, files):
    blob = json.dumps({"scene": data, "files": files}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


class _on_path:
    """Put folders first on sys.path for the duration (user modules of output functions)."""

    def __init__(self, folders):
        self.folders = [f for f in folders if f not in sys.path]

    def __enter__(self):
        sys.path[:0] = self.folders

    def __exit__(self, *exc):
        for f in self.folders:
            if f in sys.path:
                sys.path.remove(f)
