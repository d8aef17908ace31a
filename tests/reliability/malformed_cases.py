"""The malformed-input catalogue of tests/reliability/test_malformed_inputs.py (issue 17).

Every case is a set of input files (or a Python call) and the outcome it must have: an
`InputError` naming ``field`` (and the file, and for study and sweep files the line), or
acceptance (``field=None``). Each case runs in a forked child with a timeout, so a hang or a
crash of one case is reported as such and the others go on. A case is run through the Python
API and, where ``cli`` is set, through ``ballast.cli.main``.

Outcome classes (the issue's): ``clean`` (the expected outcome), ``traceback`` (an exception
other than `InputError`, or a traceback printed by the command), ``hang`` (timeout), ``crash``
(the child died of a signal), ``silent`` (accepted although malformed), ``unclear`` (refused,
but without naming the field, file or line asked for, or with another exit status than 2)
and ``refused`` (a valid input refused).

``python malformed_cases.py`` prints the counts per route (and ``-v`` every non-clean case).
"""
from __future__ import annotations

import io
import math
import os
import pickle
import signal
import sys
import tempfile
import time
import traceback
from dataclasses import dataclass, field as dc_field

import tomli_w

TIMEOUT = 8.0          # seconds per case and route: the slowest clean case takes < 1 s


@dataclass
class Case:
    id: str
    fmt: str                       # scene, xyz, mesh, structure, clumps, legacy, blocks, study,
    #                                sweep, api
    files: dict                    # name -> str or bytes (a value of None: a FIFO; "DIR": a dir)
    api: object                    # callable(folder) -> anything; raises on refusal
    field: object = None           # expected field (str or tuple of alternatives); None: accept
    cli: list | None = None        # argv of ballast.cli.main (relative to the case folder)
    file: str | None = None        # the file the error must name (basename)
    line: bool = False             # the error must carry a line number
    check: object = None           # callable(folder) -> str or None: extra check (e.g. no code ran)


# ------------------------------------------------------------------------------ base inputs
def base_scene():
    return {"scene": {"gravity": [0.0, 0.0, -9.81]},
            "materials": {"g": {"density": 2700.0, "normal_stiffness": 1e6}},
            "spheres": [{"material": "g", "center": [[0.0, 0.0, 0.05], [0.0, 0.0, 0.15]],
                         "radius": [0.02, 0.02]}],
            "walls": [{"type": "plane", "material": "g", "point": [0.0, 0.0, 0.0],
                       "normal": [0.0, 0.0, 1.0]}],
            "run": {"steps": 2}}


def _set(d, path, value):
    node = d
    for p in path[:-1]:
        node = node[p]
    if value is _DEL:
        del node[path[-1]]
    else:
        node[path[-1]] = value


_DEL = object()


def scene_text(*edits):
    d = base_scene()
    for path, value in edits:
        _set(d, path, value)
    return tomli_w.dumps(d)


LEGACY = open(os.path.join(os.path.dirname(__file__), "..", "..", "examples", "legacy",
                           "parameters.txt")).read()


def legacy_text(key, value):
    """parameters.txt with the line of ``key`` replaced (or appended when absent)."""
    out, done = [], False
    for ln in LEGACY.splitlines():
        words = ln.split("=")[0].split()
        if words and words[0] == key and not done:
            out.append(f"{key} = {value}" if value is not None else "")
            done = True
        else:
            out.append(ln)
    if not done and value is not None:
        out.append(f"{key} = {value}")
    return "\n".join(out) + "\n"


def base_study():
    return {"study": {"type": "cyclic_box", "seed": 1, "output": "cb.h5"},
            "materials": {"ballast": {"density": 2700.0, "normal_stiffness": 1e6,
                                      "restitution": 0.4, "friction": 0.6},
                          "wall": {"density": 7800.0, "normal_stiffness": 1e6}},
            "specimen": {"region": {"type": "box", "lo": [0.0, 0.0, 0.0],
                                    "hi": [0.45, 0.25, 0.6]},
                         "gradation": "tbt2140_special", "bed_depth": 0.18, "cc": 0.3},
            "load": {"type": "sinusoid", "mean": 3000.0, "amplitude": 2500.0,
                     "frequency": 5.0},
            "test": {"cycles": 2}}


def study_text(*edits):
    d = base_study()
    for path, value in edits:
        _set(d, path, value)
    return tomli_w.dumps(d)


def base_sweep():
    return {"sweep": {"scene": "s.toml", "seeds": [1]},
            "parameters": [{"path": "materials.g.friction", "values": [0.3, 0.5]}]}


def sweep_text(*edits):
    d = base_sweep()
    for path, value in edits:
        _set(d, path, value)
    return tomli_w.dumps(d)


# ------------------------------------------------------------------------------ API calls
def _sim_of(scene):
    from ballast.runsettings import build_simulation, simulation_kwargs
    return build_simulation(scene, progress=False, **simulation_kwargs(scene.run_settings))


def api_scene(name="s.toml"):
    def go(d):
        from ballast.runsettings import load_scene, run_length, writer_kwargs
        scene = load_scene(os.path.join(d, name), output_dir=d)
        sim = _sim_of(scene)
        length = run_length(scene.run_settings, required=False, source=name)
        if length.steps is not None or length.time is not None:
            writer_kwargs(scene.run_settings, length.total_steps(sim.dt))
        return sim
    return go


def cli_run(name="s.toml"):
    return ["run", name, "-o", "out.h5", "--steps", "1", "-q"]


def api_legacy(d):
    from ballast.inputs import read_legacy_parameters, scene_from_legacy
    read_legacy_parameters(os.path.join(d, "p.txt"))
    return scene_from_legacy(os.path.join(d, "p.txt"))


def api_blocks(d):
    from ballast.inputs import read_blocks
    return read_blocks(os.path.join(d, "b.txt"))


def api_study(d):
    from ballast.scenes.study import read_study
    return read_study(os.path.join(d, "st.toml"))


def api_study_named(name):
    def go(d):
        from ballast.scenes.study import read_study
        return read_study(os.path.join(d, name))
    return go


def api_sweep(d):
    from ballast.sweep.spec import read_sweep
    return read_sweep(os.path.join(d, "sw.toml"))


def api_mesh(name):
    def go(d):
        from ballast.inputs import read_mesh_file
        return read_mesh_file(os.path.join(d, name))
    return go


def api_structure(d):
    from ballast.inputs import read_structure
    return read_structure(os.path.join(d, "b.dat"))


# ------------------------------------------------------------------------------ the cases
def _scene_cases():
    S = ("spheres", 0)
    M = ("materials", "g")
    W = ("walls", 0)
    nan, inf = float("nan"), float("inf")
    table = [
        # materials
        ("density-negative", [(M + ("density",), -1.0)], "density"),
        ("density-zero", [(M + ("density",), 0.0)], "density"),
        ("density-nan", [(M + ("density",), nan)], "density"),
        ("density-inf", [(M + ("density",), inf)], "density"),
        ("density-1e-320", [(M + ("density",), 1e-320)], "density"),
        ("density-1e300", [(M + ("density",), 1e300)], "density"),
        ("density-string", [(M + ("density",), "heavy")], "density"),
        ("density-bool", [(M + ("density",), True)], "density"),
        ("density-missing", [(M + ("density",), _DEL)], "density"),
        ("density-array", [(M + ("density",), [2700.0])], "density"),
        ("stiffness-negative", [(M + ("normal_stiffness",), -5.0)], "normal_stiffness"),
        ("stiffness-nan", [(M + ("normal_stiffness",), nan)], "normal_stiffness"),
        ("stiffness-1e300", [(M + ("normal_stiffness",), 1e300)], "normal_stiffness"),
        ("stiffness-1e-300", [(M + ("normal_stiffness",), 1e-300)], "normal_stiffness"),
        ("stiffness-missing", [(M + ("normal_stiffness",), _DEL)], "youngs_modulus"),
        ("youngs-1e300", [(M + ("youngs_modulus",), 1e300)], "youngs_modulus"),
        ("restitution-zero", [(M + ("restitution",), 0.0)], "restitution"),
        ("restitution-1.5", [(M + ("restitution",), 1.5)], "restitution"),
        ("friction-negative", [(M + ("friction",), -1.0)], "friction"),
        ("friction-nan", [(M + ("friction",), nan)], "friction"),
        ("friction-1e300", [(M + ("friction",), 1e300)], "friction"),
        ("poisson-0.7", [(M + ("poisson_ratio",), 0.7)], "poisson_ratio"),
        ("material-unknown-key", [(M + ("colour",), "grey")], "colour"),
        ("materials-not-table", [(("materials",), 5)], "materials"),
        # spheres
        ("radius-count", [(S + ("radius",), [0.02])], "radius"),
        ("radius-negative", [(S + ("radius",), [-0.02, 0.02])], "radius"),
        ("radius-zero", [(S + ("radius",), [0.0, 0.02])], "radius"),
        ("radius-1e-300", [(S + ("radius",), [1e-300, 0.02])], "radius"),
        ("radius-1e300", [(S + ("radius",), [1e300, 0.02])], "radius"),
        ("radius-nan", [(S + ("radius",), [nan, 0.02])], "radius"),
        ("radius-string", [(S + ("radius",), ["a", 0.02])], "radius"),
        ("radius-nested", [(S + ("radius",), [[0.02], 0.02])], "radius"),
        ("center-2d", [(S + ("center",), [[0.0, 0.0], [0.0, 0.0, 0.15]])], "center"),
        ("center-inf", [(S + ("center",), [[0.0, 0.0, inf], [0.0, 0.0, 0.15]])], "center"),
        ("center-1.5e308", [(S + ("center",), [[0.0, 0.0, 1.5e308], [0.0, 0.0, -1.5e308]])],
         "center"),
        ("center-1e12", [(S + ("center",), [[0.0, 0.0, 1e12], [0.0, 0.0, 0.15]])], "center"),
        ("center-string", [(S + ("center",), "origin")], "center"),
        ("spheres-coincident", [(S + ("center",), [[0.0, 0.0, 0.05], [0.0, 0.0, 0.05]])],
         "center"),
        ("spheres-deep-overlap", [(S + ("center",), [[0.0, 0.0, 0.05], [0.0, 0.0, 0.06]])],
         "center"),
        ("spheres-slight-overlap", [(S + ("center",), [[0.0, 0.0, 0.05], [0.0, 0.0, 0.089]])],
         None),
        ("spheres-touching", [(S + ("center",), [[0.0, 0.0, 0.05], [0.0, 0.0, 0.09]])], None),
        ("sphere-material-unknown", [(S + ("material",), "nope")], "material"),
        ("sphere-material-missing", [(S + ("material",), _DEL)], "material"),
        ("velocity-nan", [(S + ("velocity",), [[0.0, 0.0, nan], [0.0, 0.0, 0.0]])],
         "velocity"),
        ("velocity-1e300", [(S + ("velocity",), [[0.0, 0.0, 1e300], [0.0, 0.0, 0.0]])],
         "velocity"),
        ("angular-velocity-count", [(S + ("angular_velocity",), [[0.0, 0.0, 0.0]])],
         "angular_velocity"),
        ("fixed-string", [(S + ("fixed",), "yes")], "fixed"),
        ("sphere-unknown-key", [(S + ("colour",), "red")], "colour"),
        ("sphere-file-missing", [(S, {"material": "g", "file": "missing.xyz"})], "file"),
        ("sphere-file-and-center", [(S + ("file",), "s.xyz")], ("file", "center")),
        # scene table
        ("unknown-table", [(("foo",), {"a": 1})], "foo"),
        ("gravity-2", [(("scene", "gravity"), [0.0, 0.0])], "gravity"),
        ("gravity-string", [(("scene", "gravity"), [0.0, 0.0, "g"])], "gravity"),
        ("gravity-1e300", [(("scene", "gravity"), [0.0, 0.0, 1e300])], "gravity"),
        ("contact-law-unknown", [(("scene", "contact_law"), "magic")], "contact_law"),
        ("skin-negative", [(("scene", "skin"), -1.0)], "skin"),
        ("skin-1e300", [(("scene", "skin"), 1e300)], "skin"),
        ("skin-1e-300", [(("scene", "skin"), 1e-300)], "skin"),
        # walls
        ("wall-type-unknown", [(W + ("type",), "sphere")], "type"),
        ("wall-normal-zero", [(W + ("normal",), [0.0, 0.0, 0.0])], "normal"),
        ("wall-point-nan", [(W + ("point",), [0.0, 0.0, nan])], "point"),
        ("wall-point-1e300", [(W + ("point",), [0.0, 0.0, 1e300])], "point"),
        ("wall-material-missing", [(W + ("material",), _DEL)], "material"),
        ("wall-motion-unknown", [(W + ("motion",), {"type": "warp"})], "type"),
        ("wall-motion-frequency", [(W + ("motion",), {"type": "sinusoid",
                                                      "amplitude": [0.0, 0.0, 0.01],
                                                      "frequency": -1.0})], "frequency"),
        ("wall-motion-velocity-nan", [(W + ("motion",), {"type": "velocity",
                                                         "velocity": [0.0, 0.0, nan]})],
         "velocity"),
        ("wall-names-twice", [(("walls",), [dict(base_scene()["walls"][0], name="a"),
                                            dict(base_scene()["walls"][0], name="a")])],
         "name"),
        ("mesh-inline-degenerate", [(W, {"type": "mesh", "material": "g",
                                         "vertices": [[0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0]],
                                         "triangles": [[0, 1, 2]]})], "triangles"),
        ("mesh-inline-index", [(W, {"type": "mesh", "material": "g",
                                    "vertices": [[0.0, 0, 0], [1.0, 0, 0], [0.0, 1, 0]],
                                    "triangles": [[0, 1, 7]]})], "triangles"),
        # run
        ("steps-1.5", [(("run", "steps"), 1.5)], "steps"),
        ("steps-negative", [(("run", "steps"), -3)], "steps"),
        ("steps-zero", [(("run", "steps"), 0)], "steps"),
        ("steps-string", [(("run", "steps"), "ten")], "steps"),
        ("threads-negative", [(("run", "threads"), -3)], "threads"),
        ("threads-1e6", [(("run", "threads"), 1000000)], "threads"),
        ("seed-2**70", [(("run", "seed"), 2 ** 70)], "seed"),
        ("seed-negative", [(("run", "seed"), -1)], "seed"),
        ("seed-float", [(("run", "seed"), 1.5)], "seed"),
        ("dt-negative", [(("run", "dt"), -1e-5)], "dt"),
        ("dt-nan", [(("run", "dt"), nan)], "dt"),
        ("dt-1e-300", [(("run", "dt"), 1e-300)], "dt"),
        ("time-negative", [(("run", "steps"), _DEL), (("run", "time"), -1.0)], "time"),
        ("time-inf", [(("run", "steps"), _DEL), (("run", "time"), inf)], "time"),
        ("time-and-steps", [(("run", "time"), 1.0)], "time"),
        ("max-overlap-2", [(("run", "max_overlap"), 2.0)], "max_overlap"),
        ("output-every-zero", [(("run", "output_every"), 0)], "output_every"),
        ("wall-slots-100", [(("run", "wall_slots"), 100)], "wall_slots"),
        ("force-dt-int", [(("run", "force_dt"), 1)], "force_dt"),
        ("run-unknown-key", [(("run", "nsteps"), 5)], "nsteps"),
        ("output-dotdot", [(("run", "output"), "../escape.h5")], "output"),
        ("output-absolute", [(("run", "output"), "/tmp/ballast-abs-escape.h5")], "output"),
        ("output-inside", [(("run", "output"), "sub/ok.h5")], None),
        ("icont-zero", [(("run", "icont"), 0)], "icont"),
        ("local-damping-1", [(("run", "local_damping"), 1.0)], "local_damping"),
        # legacy, bonds, agglomerates
        ("legacy-youngm-negative", [(("legacy",), {"YoungM": -1.0})], "YoungM"),
        ("legacy-unknown", [(("legacy",), {"FOO": 1})], "FOO"),
        ("bond-index", [(("bonds",), {"i": [0], "j": [5], "model": ["parallel"],
                                      "radius_multiplier": [1.0], "normal_stiffness": [1e9],
                                      "shear_stiffness": [1e9], "tensile_strength": [1e6],
                                      "shear_strength": [1e6]})], ("j", "i", "bonds")),
        ("agglomerates-length", [(("agglomerates",), {"of": [0]})], "of"),
        # the valid base itself
        ("valid", [], None),
    ]
    out = []
    for name, edits, fld in table:
        out.append(Case(f"scene/{name}", "scene", {"s.toml": scene_text(*edits)},
                        api_scene(), fld, cli_run(), file="s.toml"))
    deep = "[" * 5000 + "]" * 5000
    raw = [
        ("syntax-error", "[scene\ngravity = [0, 0, -9.81]\n", ("scene", None), True),
        ("duplicate-key", "[run]\nsteps = 1\nsteps = 2\n", "steps", True),
        ("deep-array", scene_text() + f"\n[legacy]\nD = {deep}\n", ("D", None), False),
        ("deep-radius", scene_text().replace("radius = [", f"radius = [{deep}, ", 1),
         ("radius", None), False),
        ("deep-inline-table", scene_text() + "\n[foo]\nx = " + "{a = " * 3000 + "1"
         + "}" * 3000 + "\n", ("foo", "x", None), False),
        ("empty", "", "materials", False),
        ("not-utf8", b"[scene]\ngravity = [0, 0, -9.81] # \xff\xfe\n", "file", True),
        ("binary", bytes(range(256)) * 4, ("file", None), False),
        ("nul-bytes", b"[run]\nsteps = 1\x00\n", ("file", "steps"), True),
        ("bom-valid", "\ufeff" + scene_text(), None, False),
        ("long-key", scene_text() + "\n[foo]\n" + "k" * 100000 + " = 1\n", "foo", True),
    ]
    for name, text, fld, line in raw:
        out.append(Case(f"scene/{name}", "scene", {"s.toml": text}, api_scene(), fld,
                        cli_run(), file="s.toml", line=line))
    out.append(Case("scene/missing-file", "scene", {}, api_scene(), ("file", None), cli_run(),
                    file="s.toml"))
    out.append(Case("scene/directory", "scene", {"s.toml": "DIR"}, api_scene(), ("file", None),
                    cli_run(), file="s.toml"))
    out.append(Case("scene/fifo", "scene", {"s.toml": None}, api_scene(), ("file", None),
                    cli_run(), file="s.toml"))
    return out


def _xyz_cases():
    rows = "0 0 0.05 0.02\n0 0 0.15 0.02\n"
    table = [
        ("two-columns", "0 0\n0 0\n", "x"),
        ("mixed-columns", "0 0 0.05 0.02\n0 0 0.15\n", ("r", "z", "x")),
        ("nan", "0 0 nan 0.02\n", "z"),
        ("overflow", "0 0 1e999 0.02\n", "z"),
        ("radius-zero", "0 0 0.05 0\n", "r"),
        ("radius-negative", "0 0 0.05 -0.02\n", "r"),
        ("radius-1e-300", "0 0 0.05 1e-300\n", ("r", "radius")),
        ("radius-1e300", "0 0 0.05 1e300\n", ("r", "radius")),
        ("center-1e300", "0 0 1e300 0.02\n", ("z", "center")),
        ("empty", "", "x"),
        ("comments-only", "# nothing\n\n", "x"),
        ("letters", "a b c d\n", "x"),
        ("fortran-exponent", "0 0 0.05d0 0.02\n0 0 0.15 2.0D-2\n", None),
        ("coincident", "0 0 0.05 0.02\n0 0 0.05 0.02\n", "center"),
        ("deep-overlap", "0 0 0.05 0.02\n0 0 0.055 0.02\n", "center"),
        ("valid", rows, None),
        ("five-columns", "0 0 0.05 0.02 1\n", "x"),
        ("not-utf8", b"0 0 0.05 0.02 \xff\n", ("file", None)),
        ("binary", bytes(range(256)), ("file", "x", None)),
    ]
    out = []
    for name, text, fld in table:
        files = {"s.toml": scene_text((("spheres", 0), {"material": "g", "file": "s.xyz"})),
                 "s.xyz": text}
        out.append(Case(f"xyz/{name}", "xyz", files, api_scene(), fld, cli_run(),
                        file=None if fld in ("center",) else "s.xyz"))
    return out


def _stl_ascii(tris):
    out = ["solid t"]
    for a, b, c in tris:
        out += ["facet normal 0 0 1", " outer loop"] + [f"  vertex {p[0]} {p[1]} {p[2]}"
                                                        for p in (a, b, c)]
        out += [" endloop", "endfacet"]
    return "\n".join(out + ["endsolid t"]) + "\n"


def _stl_binary(tris, count=None):
    import struct
    body = b"".join(struct.pack("<12fH", 0, 0, 1, *a, *b, *c, 0) for a, b, c in tris)
    return b"\0" * 80 + struct.pack("<I", len(tris) if count is None else count) + body


_TRI = [((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
        ((1.0, 0.0, 0.0), (1.0, 1.0, 0.0), (0.0, 1.0, 0.0))]
_OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n"


def _mesh_cases():
    nan = float("nan")
    table = [
        ("stl-ascii-valid", "m.stl", _stl_ascii(_TRI), None),
        ("stl-binary-valid", "m.stl", _stl_binary(_TRI), None),
        ("obj-valid", "m.obj", _OBJ, None),
        ("obj-text-named-stl", "m.stl", _OBJ, "file"),
        ("stl-named-obj", "m.obj", _stl_ascii(_TRI), "file"),
        ("binary-stl-named-obj", "m.obj", _stl_binary(_TRI), "file"),
        ("stl-empty", "m.stl", "", ("file", "triangles")),
        ("stl-no-facets", "m.stl", "solid t\nendsolid t\n", ("file", "triangles")),
        ("stl-truncated-binary", "m.stl", _stl_binary(_TRI, count=10), "file"),
        ("stl-binary-count-huge", "m.stl", _stl_binary(_TRI, count=2 ** 31), "file"),
        ("stl-garbage-after-solid", "m.stl", "solid t\nthis is not a facet\n", "file"),
        ("stl-vertex-letters", "m.stl", _stl_ascii(_TRI).replace("vertex 1.0", "vertex x", 1),
         "file"),
        # meshio reads a facet without its 'endloop' line: the geometry is complete
        ("stl-missing-endloop", "m.stl", _stl_ascii(_TRI).replace(" endloop\n", "", 1),
         None),
        ("stl-binary-nan", "m.stl", _stl_binary([((0.0, 0.0, nan), (1.0, 0, 0), (0, 1.0, 0))]),
         "vertices"),
        ("stl-degenerate", "m.stl", _stl_ascii([((0, 0, 0), (1, 0, 0), (2, 0, 0))]),
         "triangles"),
        ("stl-1e300", "m.stl", _stl_ascii([((0, 0, 0), (1e300, 0, 0), (0, 1e300, 0))]),
         "vertices"),
        ("stl-random-bytes", "m.stl", bytes(range(256)) * 3, "file"),
        ("obj-quad", "m.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n", "triangles"),
        ("obj-index-out", "m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "triangles"),
        ("obj-index-negative", "m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -3\n",
         ("triangles", "file")),
        ("obj-empty", "m.obj", "", ("file", "triangles")),
        ("obj-no-faces", "m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n", ("file", "triangles")),
        ("obj-letters", "m.obj", "v 0 0 x\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", ("file", "vertices")),
        ("obj-nan", "m.obj", "v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "vertices"),
        ("obj-binary", "m.obj", bytes(range(256)) * 3, "file"),
        ("ply-extension", "m.ply", _OBJ, "file"),
        ("no-extension", "m", _OBJ, "file"),
        ("stl-directory", "m.stl", "DIR", "file"),
        ("stl-fifo", "m.stl", None, "file"),
    ]
    out = []
    for name, fname, content, fld in table:
        out.append(Case(f"mesh/{name}-api", "mesh", {fname: content}, api_mesh(fname), fld,
                        None, file=fname))
        files = {"s.toml": scene_text((("walls", 0), {"type": "mesh", "material": "g",
                                                       "file": fname})), fname: content}
        if name in ("stl-directory", "stl-fifo"):
            continue
        out.append(Case(f"mesh/{name}-scene", "mesh", files, api_scene(), fld, cli_run(),
                        file=fname))
    return out


def _structure_cases():
    ok = "3 1\n0 0 0\n1 0 0\n0 1 0\n1 2 3\n"
    table = [
        ("valid", ok, None),
        ("empty", "", "n_nodes"),
        ("counts-one", "3\n0 0 0\n", "n_triangles"),
        ("count-real", "3.0 1\n0 0 0\n1 0 0\n0 1 0\n1 2 3\n", "n_nodes"),
        ("too-few-lines", "3 1\n0 0 0\n1 0 0\n", "n_nodes"),
        ("extra-lines", ok + "1 2 3\n", "n_triangles"),
        ("node-two-coords", "3 1\n0 0\n1 0 0\n0 1 0\n1 2 3\n", "node"),
        ("node-nan", "3 1\n0 0 nan\n1 0 0\n0 1 0\n1 2 3\n", "z"),
        ("node-1e300", "3 1\n0 0 1e300\n1 0 0\n0 1 0\n1 2 3\n", ("z", "node", "vertices")),
        ("triangle-zero", "3 1\n0 0 0\n1 0 0\n0 1 0\n0 1 2\n", "triangle"),
        ("triangle-degenerate", "3 1\n0 0 0\n1 0 0\n2 0 0\n1 2 3\n", "triangle"),
        ("huge-count", "1000000000 1\n0 0 0\n", "n_nodes"),
        ("binary", bytes(range(256)), ("file", "n_nodes", None)),
    ]
    out = []
    for name, text, fld in table:
        out.append(Case(f"structure/{name}", "structure", {"b.dat": text}, api_structure, fld,
                        None, file="b.dat"))
    files = {"s.toml": scene_text((("walls", 0), {"type": "mesh", "material": "g",
                                                   "structure": "b.dat"})),
             "b.dat": "3 1\n0 0 0\n1 0 0\n0 1 0\n1 2 4\n"}
    out.append(Case("structure/in-scene", "structure", files, api_scene(), "triangle",
                    cli_run(), file="b.dat"))
    return out


def _clump_cases():
    def scene(templates, clumps):
        d = base_scene()
        d["templates"] = templates
        d["clumps"] = clumps
        return tomli_w.dumps(d)
    t_ok = {"t": {"centers": [[0.0, 0, 0], [0.01, 0, 0]], "radii": [0.01, 0.008]}}
    c_ok = [{"template": "t", "material": "g", "center": [0.2, 0.2, 0.3]}]
    lib = lambda **kw: {"t": {"library": dict({"n_spheres": 4, "elongation": 0.7,
                                               "flatness": 0.6, "size": 0.04, "seed": 3},
                                              **kw)}}
    table = [
        ("valid", t_ok, c_ok, None),
        ("radii-count", {"t": {"centers": [[0.0, 0, 0]], "radii": [0.01, 0.02]}}, c_ok,
         "radii"),
        ("radius-negative", {"t": {"centers": [[0.0, 0, 0]], "radii": [-0.01]}}, c_ok,
         "radii"),
        ("radius-1e-300", {"t": {"centers": [[0.0, 0, 0]], "radii": [1e-300]}}, c_ok,
         "radii"),
        ("center-nan", {"t": {"centers": [[0.0, 0, float("nan")]], "radii": [0.01]}}, c_ok,
         "centers"),
        ("no-source", {"t": {"resolution": 40}}, c_ok, ("centers", "t")),
        ("two-sources", {"t": dict(t_ok["t"], file="x.txt")}, c_ok, ("file", "centers")),
        ("template-unknown", t_ok, [dict(c_ok[0], template="nope")], "template"),
        ("template-missing", t_ok, [{"material": "g", "center": [0.2, 0.2, 0.3]}],
         "template"),
        ("clump-material-unknown", t_ok, [dict(c_ok[0], material="nope")], "material"),
        ("orientation-zero", t_ok, [dict(c_ok[0], orientation=[0.0, 0, 0, 0])],
         "orientation"),
        ("orientation-3", t_ok, [dict(c_ok[0], orientation=[1.0, 0, 0])], "orientation"),
        ("clump-center-inf", t_ok, [dict(c_ok[0], center=[0.0, 0, float("inf")])], "center"),
        ("clump-center-1e300", t_ok, [dict(c_ok[0], center=[0.0, 0, 1e300])], "center"),
        ("clump-unknown-key", t_ok, [dict(c_ok[0], colour="red")], "colour"),
        ("resolution-zero", {"t": dict(t_ok["t"], resolution=0)}, c_ok, "resolution"),
        ("resolution-1e9", {"t": dict(t_ok["t"], resolution=10 ** 9)}, c_ok, "resolution"),
        ("library-n-spheres-float", lib(n_spheres=1e9), c_ok, "n_spheres"),
        ("library-n-spheres-1e9", lib(n_spheres=10 ** 9), c_ok, "n_spheres"),
        ("library-n-spheres-zero", lib(n_spheres=0), c_ok, "n_spheres"),
        ("library-elongation-2", lib(elongation=2.0), c_ok, "elongation"),
        ("library-size-negative", lib(size=-0.04), c_ok, "size"),
        ("library-unknown", lib(colour=1), c_ok, "colour"),
        ("mesh-missing-n", {"t": {"mesh": "m.stl"}}, c_ok, ("n_spheres", "mesh")),
        ("template-file-missing", {"t": {"file": "nope.txt"}}, c_ok, "file"),
        ("templates-not-table", {"t": 5}, c_ok, "t"),
    ]
    out = []
    for name, t, c, fld in table:
        out.append(Case(f"clumps/{name}", "clumps", {"s.toml": scene(t, c)}, api_scene(), fld,
                        cli_run(), file="s.toml"))
    return out


def _legacy_cases():
    table = [
        ("dens-negative", "dens", "-1.0", "dens"),
        ("dens-nan", "dens", "NaN", "dens"),
        ("dens-1d-320", "dens", "1d-320", "dens"),
        ("dens-1d300", "dens", "1d300", "dens"),
        ("youngm-letters", "YoungM", "abc", "YoungM"),
        ("youngm-1d300", "YoungM", "1d300", "YoungM"),
        ("nstep-real", "nstep", "1.5", "nstep"),
        ("nstep-negative", "nstep", "-3", "nstep"),
        ("cc-2", "cc", "2.0", "cc"),
        ("eps-zero", "eps", "0.0", "eps"),
        ("unknown-key", "FOO", "1", "FOO"),
        ("d-1d300", "D", "1d300", "D"),
        ("d-1d-300", "D", "1d-300", "D"),
        ("restart-maybe", "restart", "maybe", "restart"),
        ("bond-x", "BOND_MODEL", "X", "BOND_MODEL"),
        ("isearch-zero", "isearch", "0", "isearch"),
        ("maxnbw-zero", "MAXNB_W", "0", "MAXNB_W"),
        ("tcontact-3", "TContact", "3", "TContact"),
        ("gz-inf", "gz", "Inf", "gz"),
        ("skin-negative", "skin", "-1.0", "skin"),
        ("dmin-gt-dmax", "DMIN/D", "2.0", ("DMIN/D", "DMAX/D")),
        ("nfill-1e9", "NFILL", "1000000000", None),          # a long run, not malformed
        ("ngrowth-real", "NGROWTH", "1e4", "NGROWTH"),
        ("amu-string", "amu", "'high'", "amu"),
        ("valid", "amu", "0.6", None),
    ]
    out = []
    for name, key, value, fld in table:
        out.append(Case(f"legacy/{name}", "legacy", {"p.txt": legacy_text(key, value)},
                        api_legacy, fld, None if fld is None else cli_run("p.txt"),
                        file="p.txt", line=True))
    raw = [
        ("xyz-count", LEGACY.replace("XO YO ZO   = 0.0 0.0 0.0", "XO YO ZO = 0.0 0.0"), "XO"),
        ("duplicate", LEGACY + "dens = 2600.0\n", "dens"),
        ("namelist-unterminated", "&params\n dens = 2700.0,\n nstep = 10\n",
         ("&params", "params", None)),
        ("binary", bytes(range(256)) * 2, ("file", None)),
        ("empty", "", "dens"),
        ("deep-parentheses", "dens = " + "(" * 5000 + "\n", "dens"),
    ]
    for name, text, fld in raw:
        out.append(Case(f"legacy/{name}", "legacy", {"p.txt": text}, api_legacy, fld,
                        None if fld is None else cli_run("p.txt"), file="p.txt",
                        line=fld not in (("file", None), "dens")))
    return out


def _blocks_cases():
    table = [
        ("valid", "blocks sphere 2\n0 0 0 0.01\n0.1 0 0 0.01\n", None),
        ("no-header", "0 0 0 0.01\n", "header"),
        ("kind-unknown", "blocks rock 1\n0 0 0 0.01\n", "kind"),
        ("n-zero", "blocks sphere 0\n", "N"),
        ("n-real", "blocks sphere 1.5\n0 0 0 0.01\n", "N"),
        ("n-mismatch", "blocks sphere 3\n0 0 0 0.01\n", "N"),
        ("three-values", "blocks sphere 1\n0 0 0\n", "sphere"),
        ("nan", "blocks sphere 1\n0 0 nan 0.01\n", "z"),
        ("radius-zero", "blocks sphere 1\n0 0 0 0\n", "r"),
        ("radius-1e-300", "blocks sphere 1\n0 0 0 1e-300\n", "r"),
        ("radius-1e300", "blocks sphere 1\n0 0 0 1e300\n", "r"),
        ("center-1e300", "blocks sphere 1\n0 0 1e300 0.01\n", "z"),
        ("block-zero", "blocks clump 1\n0 0 0 0.01 0\n", "block"),
        ("block-gap", "blocks clump 2\n0 0 0 0.01 1\n1 0 0 0.01 3\n", "block"),
        ("block-real", "blocks clump 1\n0 0 0 0.01 1.0\n", "block"),
        ("empty", "", "header"),
        # the reader reads; the overlap of a block file's spheres is checked where they are
        # placed (ballast.scenes.legacy_specimen, with the line)
        ("coincident", "blocks sphere 2\n0 0 0 0.01\n0 0 0 0.01\n", None),
        ("binary", bytes(range(256)), ("file", "header", None)),
    ]
    out = []
    for name, text, fld in table:
        out.append(Case(f"blocks/{name}", "blocks", {"b.txt": text}, api_blocks, fld, None,
                        file="b.txt", line=fld not in (None, ("file", "header", None))
                        and name != "empty"))
    return out


def _study_cases():
    SP, L, T, MB = ("specimen",), ("load",), ("test",), ("materials", "ballast")
    table = [
        ("unknown-table", [(("foo",), {"a": 1})], "foo"),
        ("missing-specimen", [(SP, _DEL)], "specimen"),
        # a box study without [materials] or without its stones takes the calibrated set
        # (ballast.scenes.study.box_defaults): read, not refused
        ("missing-materials", [(("materials",), _DEL)], None),
        ("specimen-unknown-key", [(SP + ("colour",), 1)], "colour"),
        ("cc-2", [(SP + ("cc",), 2.0)], "cc"),
        ("cc-string", [(SP + ("cc",), "dense")], "cc"),
        ("bed-depth-negative", [(SP + ("bed_depth",), -0.1)], "bed_depth"),
        ("bed-depth-nan", [(SP + ("bed_depth",), float("nan"))], "bed_depth"),
        ("region-type", [(SP + ("region",), {"type": "sphere"})], "type"),
        ("region-lo-gt-hi", [(SP + ("region", "hi"), [-1.0, -1.0, -1.0])], "hi"),
        ("region-1e300", [(SP + ("region", "hi"), [1e300, 1.0, 1.0])], "hi"),
        ("region-missing", [(SP + ("region",), _DEL)], "region"),
        ("gradation-unknown", [(SP + ("gradation",), "pebbles")], "gradation"),
        ("nfill-1e9", [(SP + ("nfill",), 10 ** 9)], None),   # a long run, not malformed
        ("nfill-real", [(SP + ("nfill",), 1.5)], "nfill"),
        ("density-negative", [(MB + ("density",), -1.0)], "density"),
        ("density-1e-320", [(MB + ("density",), 1e-320)], "density"),
        ("material-unknown-key", [(MB + ("colour",), 1)], "colour"),
        ("ballast-missing", [(MB, _DEL)], None),
        ("load-type", [(L + ("type",), "magic")], "type"),
        ("load-frequency-negative", [(L + ("frequency",), -5.0)], "frequency"),
        ("load-mean-nan", [(L + ("mean",), float("nan"))], "mean"),
        ("load-unknown-key", [(L + ("colour",), 1)], "colour"),
        ("cycles-real", [(T + ("cycles",), 1.5)], "cycles"),
        ("cycles-negative", [(T + ("cycles",), -1)], "cycles"),
        ("cycles-1e9", [(T + ("cycles",), 10 ** 9)], None),  # a long run, not malformed
        ("test-unknown-key", [(T + ("colour",), 1)], "colour"),
        ("type-unknown", [(("study", "type"), "shear")], "type"),
        ("seed-2**70", [(("study", "seed"), 2 ** 70)], "seed"),
        ("seed-negative", [(("study", "seed"), -1)], "seed"),
        ("output-dotdot", [(("study", "output"), "../escape.h5")], "output"),
        ("output-absolute", [(("study", "output"), "/tmp/ballast-escape.h5")], "output"),
        ("cache-dotdot", [(SP + ("cache",), "../../cache.npz")], "cache"),
        ("run-threads", [(("run",), {"threads": -3})], "threads"),
        ("run-unknown", [(("run",), {"steps": 5})], "steps"),
        ("valid", [], None),
    ]
    out = []
    for name, edits, fld in table:
        out.append(Case(f"study/{name}", "study", {"st.toml": study_text(*edits)}, api_study,
                        fld, None if fld is None else ["check", "st.toml", "--probe-steps", "1"],
                        file="st.toml", line=fld is not None))
    raw = [("syntax", "[study\ntype = 1\n", ("study", None)),
           ("deep-array", study_text() + "\n[foo]\nx = " + "[" * 5000 + "]" * 5000 + "\n",
            ("foo", "x", None))]
    for name, text, fld in raw:
        out.append(Case(f"study/{name}", "study", {"st.toml": text}, api_study, fld,
                        ["study", "st.toml", "-q"], file="st.toml", line=True))
    leg = open(os.path.join(os.path.dirname(__file__), "..", "..", "examples", "legacy",
                            "cyclic_box.txt")).read()

    def leg_edit(key, value):
        lines = [(f"{key} = {value}" if ln.split("=")[0].strip() == key else ln)
                 for ln in leg.splitlines()]
        return "\n".join(lines) + "\n"
    for name, key, value, fld in [("legacy-load", "LOAD", "magic", "LOAD"),
                                  ("legacy-cycles", "CYCLES", "-1", "CYCLES"),
                                  ("legacy-cycles-real", "CYCLES", "2.5", "CYCLES"),
                                  ("legacy-seed-big", "SEED", str(2 ** 70), "SEED")]:
        out.append(Case(f"study/{name}", "study", {"st.txt": leg_edit(key, value)},
                        api_study_named("st.txt"), fld, ["study", "st.txt", "-q"],
                        file="st.txt", line=True))
    return out


_MARKER = "imported-user-code"
_EVIL = f"open({_MARKER!r}, 'w').write('ran')\ndef f(path):\n    return 1.0\n"


def _no_marker(d):
    return "code from the sweep's python_path ran" if os.path.exists(
        os.path.join(d, _MARKER)) else None


def _sweep_cases():
    P = ("parameters", 0)
    out_block = lambda fn: [{"name": "x", "function": fn}]
    table = [
        ("valid", [], None),
        ("function-os-system", [(("outputs",), out_block("os:system"))], "function"),
        ("function-builtins-eval", [(("outputs",), out_block("builtins:eval"))], "function"),
        ("function-subprocess", [(("outputs",), out_block("subprocess:call"))], "function"),
        ("function-user-code", [(("sweep", "python_path"), ["."]),
                                (("outputs",), out_block("evil:f"))], "function"),
        ("function-syntax", [(("outputs",), out_block("not a function"))], "function"),
        ("num-1e7", [(P, {"path": "materials.g.friction", "start": 0.1, "stop": 0.9,
                          "num": 10 ** 7})], "num"),
        ("num-real", [(P, {"path": "materials.g.friction", "start": 0.1, "stop": 0.9,
                           "num": 1.5})], "num"),
        ("num-zero", [(P, {"path": "materials.g.friction", "start": 0.1, "stop": 0.9,
                           "num": 0})], "num"),
        ("grid-too-big", [(("parameters",), [{"path": f"materials.g.{k}", "start": 0.1,
                                              "stop": 0.9, "num": 400}
                                             for k in ("friction", "rolling_friction",
                                                       "restitution")])], "num"),
        ("values-empty", [(P + ("values",), [])], "values"),
        ("values-nan", [(P + ("values",), [float("nan")])], "values"),
        ("values-mixed", [(P + ("values",), [0.3, "a"])], "values"),
        ("values-twice", [(P + ("values",), [0.3, 0.3])], "values"),
        ("path-unknown", [(P + ("path",), "materials.nope.friction")], "path"),
        ("path-owned", [(P + ("path",), "run.seed")], "path"),
        ("path-table", [(P + ("path",), "materials.g")], "path"),
        ("path-missing", [(P, {"values": [1.0]})], "path"),
        ("seeds-2**70", [(("sweep", "seeds"), [2 ** 70])], "seeds"),
        ("seeds-negative", [(("sweep", "seeds"), [-1])], "seeds"),
        ("seeds-twice", [(("sweep", "seeds"), [1, 1])], "seeds"),
        ("output-dotdot", [(("sweep", "output"), "../escape")], "output"),
        ("output-absolute", [(("sweep", "output"), "/tmp/ballast-escape")], "output"),
        ("output-inside", [(("sweep", "output"), "runs/a")], None),
        ("scene-missing", [(("sweep", "scene"), "nope.toml")], "scene"),
        ("scene-key-missing", [(("sweep", "scene"), _DEL)], "scene"),
        ("unknown-key", [(("sweep", "colour"), 1)], "colour"),
        ("unknown-table", [(("foo",), {"a": 1})], "foo"),
        ("lhs-points-1e9", [(("latin_hypercube",), {"points": 10 ** 9, "seed": 1}),
                            (P, {"path": "materials.g.friction", "start": 0.1, "stop": 0.9})],
         "points"),
        ("lhs-seed-missing", [(("latin_hypercube",), {"points": 4}),
                              (P, {"path": "materials.g.friction", "start": 0.1,
                                   "stop": 0.9})], "seed"),
        ("log-start-zero", [(P, {"path": "materials.g.friction", "start": 0.0, "stop": 0.9,
                                 "num": 3, "spacing": "log"})], "start"),
        ("kwargs-not-table", [(("outputs",), [{"name": "x", "function":
                                               "analysis.settlement:final_settlement",
                                               "kwargs": 5}])], "kwargs"),
        ("output-name-reserved", [(("outputs",), [{"name": "seed", "function":
                                                   "analysis.settlement:final_settlement"}])],
         "name"),
        ("python-path-missing", [(("sweep", "python_path"), ["nope"])], "python_path"),
        ("parameters-missing", [(("parameters",), _DEL)], "parameters"),
    ]
    out = []
    for name, edits, fld in table:
        files = {"sw.toml": sweep_text(*edits), "s.toml": scene_text(), "evil.py": _EVIL}
        out.append(Case(f"sweep/{name}", "sweep", files, api_sweep, fld,
                        ["sweep", "sw.toml", "--list"], file="sw.toml", line=fld is not None,
                        check=_no_marker))
    raw = [("syntax", "[sweep\nscene = 1\n", ("sweep", None)),
           ("deep-array", sweep_text() + "\n[foo]\nx = " + "[" * 5000 + "]" * 5000 + "\n",
            ("foo", "x", None))]
    for name, text, fld in raw:
        out.append(Case(f"sweep/{name}", "sweep", {"sw.toml": text, "s.toml": scene_text()},
                        api_sweep, fld, ["sweep", "sw.toml", "--list"], file="sw.toml",
                        line=True))
    # --list runs nothing even for a sweep whose user code is allowed
    files = {"sw.toml": sweep_text((("sweep", "python_path"), ["."]),
                                   (("outputs",), out_block("evil:f"))),
             "s.toml": scene_text(), "evil.py": _EVIL}
    out.append(Case("sweep/list-allow-code-runs-nothing", "sweep", files, lambda d: None, None,
                    ["sweep", "sw.toml", "--list", "--allow-code"], check=_no_marker))
    return out


def _api_cases():
    import ballast
    from ballast import Scene

    def scene(**kw):
        s = Scene(**kw)
        s.add_material("g", density=2700.0, normal_stiffness=1e6)
        s.add_sphere((0, 0, 0.05), 0.02, "g")
        s.add_sphere((0, 0, 0.15), 0.02, "g")
        s.add_plane((0, 0, 0), (0, 0, 1), "g")
        return s

    def sim(**kw):
        return ballast.Simulation(scene(), progress=False, **kw)

    def mat(**kw):
        def go(d):
            s = Scene()
            args = dict(density=2700.0, normal_stiffness=1e6)
            args.update(kw)
            s.add_material("g", **args)
        return go

    def sphere(center=(0, 0, 0.05), radius=0.02, material="g", **kw):
        def go(d):
            s = scene()
            s.add_sphere(center, radius, material, **kw)
        return go

    def run(**kw):
        def go(d):
            sim().run(progress=False, **kw)
        return go

    def coincident(d):
        s = scene()
        s.add_sphere((0, 0, 0.15), 0.02, "g")
        return ballast.Simulation(s, progress=False)

    def many_coincident(d):
        s = scene()
        import numpy as np
        s.add_spheres(np.tile([[0.3, 0.3, 0.3]], (50, 1)), 0.01, "g")
        return ballast.Simulation(s, progress=False)

    nan, inf = float("nan"), float("inf")
    table = [
        ("gravity-nan", lambda d: Scene(gravity=(0, 0, nan)), "gravity"),
        ("gravity-1e300", lambda d: Scene(gravity=(0, 0, 1e300)), "gravity"),
        ("contact-law", lambda d: Scene(contact_law="magic"), "contact_law"),
        ("skin-negative", lambda d: Scene(skin=-1.0), "skin"),
        ("density-1e-320", mat(density=1e-320), "density"),
        ("density-1e300", mat(density=1e300), "density"),
        ("density-negative", mat(density=-1.0), "density"),
        ("density-string", mat(density="heavy"), "density"),
        ("youngs-inf", mat(youngs_modulus=inf), "youngs_modulus"),
        ("restitution-2", mat(restitution=2.0), "restitution"),
        ("material-unknown-kw", mat(colour=1), "colour"),
        ("radius-1e-300", sphere(radius=1e-300), "radius"),
        ("radius-1e300", sphere(radius=1e300), "radius"),
        ("radius-nan", sphere(radius=nan), "radius"),
        ("radius-negative", sphere(radius=-1.0), "radius"),
        ("radius-string", sphere(radius="big"), "radius"),
        ("center-2", sphere(center=(0, 0)), "center"),
        ("center-nan", sphere(center=(0, 0, nan)), "center"),
        ("center-1.5e308", sphere(center=(0, 0, 1.5e308)), "center"),
        ("material-unknown", sphere(material="nope"), "material"),
        ("velocity-1e300", sphere(velocity=(0, 0, 1e300)), "velocity"),
        ("fixed-string", sphere(fixed="yes"), "fixed"),
        ("threads-negative", lambda d: sim(threads=-3), "threads"),
        ("threads-1e6", lambda d: sim(threads=10 ** 6), "threads"),
        ("seed-2**70", lambda d: sim(seed=2 ** 70), "seed"),
        ("seed-negative", lambda d: sim(seed=-1), "seed"),
        ("seed-real", lambda d: sim(seed=1.5), "seed"),
        ("seed-string", lambda d: sim(seed="one"), "seed"),
        ("dt-negative", lambda d: sim(dt=-1.0), "dt"),
        ("dt-1e-300", lambda d: sim(dt=1e-300), "dt"),
        ("max-overlap-2", lambda d: sim(max_overlap=2.0), "max_overlap"),
        ("local-damping-nan", lambda d: sim(local_damping=nan), "local_damping"),
        ("wall-slots-zero", lambda d: sim(wall_slots=0), "wall_slots"),
        ("icont-zero", lambda d: sim(icont=0), "icont"),
        ("isearch-negative", lambda d: sim(isearch=-1), "isearch"),
        ("skin-arg-nan", lambda d: sim(skin=nan), "skin"),
        ("steps-real", run(steps=1.5), "steps"),
        ("steps-negative", run(steps=-1), "steps"),
        ("steps-string", run(steps="ten"), "steps"),
        ("time-nan", run(time=nan), "time"),
        ("run-neither", run(), "steps"),
        ("coincident", coincident, "center"),
        ("many-coincident", many_coincident, "center"),
        ("plane-normal-zero", lambda d: scene().add_plane((0, 0, 0), (0, 0, 0), "g"),
         "normal"),
        ("mesh-degenerate", lambda d: scene().add_mesh([[0, 0, 0], [1, 0, 0], [2, 0, 0]],
                                                      [[0, 1, 2]], "g"), "triangles"),
        ("bond-self", lambda d: scene().add_bond(0, 0), ("j", "i")),
        ("bond-index", lambda d: scene().add_bond(0, 99), ("j", "i")),
        ("agglomerate-negative", lambda d: scene().set_agglomerate([0], -1), "agglomerate"),
        ("wall-velocity-index", lambda d: sim().set_wall_velocity(99, (0, 0, 0)), "wall"),
        ("from-toml-missing", lambda d: Scene.from_toml(os.path.join(d, "nope.toml")),
         ("file", None)),
        ("valid", lambda d: sim().run(steps=2, progress=False), None),
    ]
    return [Case(f"api/{name}", "api", {}, fn, fld) for name, fn, fld in table]


def all_cases():
    return (_scene_cases() + _xyz_cases() + _mesh_cases() + _structure_cases()
            + _clump_cases() + _legacy_cases() + _blocks_cases() + _study_cases()
            + _sweep_cases() + _api_cases())


# ------------------------------------------------------------------------------ running
def _write_files(d, files):
    for name, content in files.items():
        p = os.path.join(d, name)
        if content is None:
            os.mkfifo(p)
        elif content == "DIR":
            os.mkdir(p)
        else:
            with open(p, "wb") as fh:
                fh.write(content if isinstance(content, bytes) else content.encode())


def _child(case, route, d):
    """Run one route of a case here; returns the outcome record."""
    from ballast.errors import InputError
    os.chdir(d)
    err = io.StringIO()
    rec = {}
    try:
        if route == "api":
            case.api(d)
            rec["kind"] = "ok"
        else:
            from ballast.cli import main
            from contextlib import redirect_stderr, redirect_stdout
            with redirect_stderr(err), redirect_stdout(io.StringIO()):
                try:
                    rc = main(case.cli)
                except SystemExit as exc:
                    rc = exc.code if isinstance(exc.code, int) else (0 if exc.code is None
                                                                       else 2)
                    if not isinstance(exc.code, int) and exc.code is not None:
                        print(exc.code, file=sys.stderr)
            rec["kind"] = "exit"
            rec["rc"] = rc
    except InputError as exc:
        rec.update(kind="input_error", field=exc.field, file=exc.file, line=exc.line,
                   msg=str(exc))
    except BaseException as exc:       # noqa: BLE001 - the class is what is measured
        rec.update(kind="exception", type=type(exc).__name__, msg=str(exc)[:300],
                   tb=traceback.format_exc()[-1500:])
    rec["stderr"] = err.getvalue()[-3000:]
    if case.check is not None:
        rec["check"] = case.check(d)
    return rec


class _Child:
    """One route of a case running in a forked child; `poll` collects its record."""

    def __init__(self, case, route):
        self.case, self.route = case, route
        self.tmp = tempfile.TemporaryDirectory(prefix="malformed-")
        d = self.tmp.name
        _write_files(d, case.files)
        r, w = os.pipe()
        pid = os.fork()
        if pid == 0:                      # child
            try:
                os.close(r)
                devnull = os.open(os.devnull, os.O_WRONLY)
                os.dup2(devnull, 1)
                os.dup2(devnull, 2)
                rec = _child(case, route, d)
                data = pickle.dumps(rec)
            except BaseException as exc:  # noqa: BLE001
                data = pickle.dumps({"kind": "exception", "type": type(exc).__name__,
                                     "msg": str(exc)[:300], "stderr": ""})
            with os.fdopen(w, "wb") as fh:
                fh.write(data)
            os._exit(0)
        os.close(w)
        os.set_blocking(r, False)
        self.pid, self.fd, self.chunks, self.t0 = pid, r, [], time.monotonic()
        self.result = None

    def _drain(self):
        try:
            while True:
                part = os.read(self.fd, 1 << 16)
                if not part:
                    return
                self.chunks.append(part)
        except BlockingIOError:
            pass

    def poll(self, timeout):
        """True when finished (``self.result`` set)."""
        self._drain()
        done, status = os.waitpid(self.pid, os.WNOHANG)
        if done:
            self._drain()
            if os.WIFSIGNALED(status):
                self.result = ("crash", f"signal {os.WTERMSIG(status)}")
            elif not self.chunks:
                self.result = ("crash", "no record")
            else:
                rec = pickle.loads(b"".join(self.chunks))
                self.result = classify(self.case, self.route, rec)
        elif time.monotonic() - self.t0 > timeout:
            os.kill(self.pid, signal.SIGKILL)
            os.waitpid(self.pid, 0)
            self.result = ("hang", f"no answer in {timeout:g} s")
        if self.result is not None:
            os.close(self.fd)
            self.tmp.cleanup()
            return True
        return False


def run_all(jobs, workers=2, timeout=TIMEOUT):
    """Run ``jobs`` ((case, route) pairs) in forked children, up to ``workers`` at a time
    (a hang costs only its own timeout); returns {(case.id, route): (outcome, detail)}."""
    pending, running, out = list(jobs), [], {}
    while pending or running:
        while pending and len(running) < workers:
            c, r = pending.pop(0)
            running.append(_Child(c, r))
        for ch in list(running):
            if ch.poll(timeout):
                running.remove(ch)
                out[(ch.case.id, ch.route)] = ch.result
        time.sleep(0.001)
    return out


def run_case(case, route, timeout=TIMEOUT):
    """Run one route of a case in a forked child and classify it: (outcome, detail)."""
    return run_all([(case, route)], 1, timeout)[(case.id, route)]


def _names(fld):
    return fld if isinstance(fld, tuple) else (fld,)


def classify(case, route, rec):
    want = case.field
    if rec.get("check"):
        return "silent", rec["check"]
    kind = rec["kind"]
    if kind == "exception":
        return "traceback", f"{rec['type']}: {rec['msg']}"
    if route == "api":
        if kind == "ok":
            return ("clean", "accepted") if want is None else ("silent", "accepted")
        # an InputError
        if want is None:
            return "refused", rec["msg"]
        names = _names(want)
        fld = rec["field"]
        ok_field = (fld in names or any(n is not None and fld is not None and
                                        (fld.endswith("." + n) or fld.startswith(n + "."))
                                        for n in names))
        if not ok_field:
            return "unclear", f"field {fld!r}, expected {want!r}: {rec['msg']}"
        if case.file and (rec["file"] is None or
                          os.path.basename(str(rec["file"]).split(":")[0]) != case.file):
            return "unclear", f"names file {rec['file']!r}, expected {case.file}: {rec['msg']}"
        if case.line and rec["line"] is None:
            return "unclear", f"no line: {rec['msg']}"
        return "clean", rec["msg"]
    # cli
    err = rec["stderr"]
    if "Traceback (most recent call last)" in err:
        return "traceback", err.strip().splitlines()[-1]
    if kind == "input_error":          # escaped main()
        return "traceback", f"InputError escaped main: {rec['msg']}"
    rc = rec["rc"]
    if rc == 0:
        return ("clean", "accepted") if want is None else ("silent", "exit 0")
    if want is None:
        return "refused", f"exit {rc}: {err.strip()[-300:]}"
    names = [n for n in _names(want) if n is not None]
    if rc != 2:
        return "unclear", f"exit {rc}: {err.strip()[-300:]}"
    if names and not any(n in err for n in names) and None not in _names(want):
        return "unclear", f"field {want!r} not named: {err.strip()[-300:]}"
    if case.file and case.file not in err:
        return "unclear", f"file not named: {err.strip()[-300:]}"
    return "clean", err.strip()[-300:]


CLASSES = ("clean", "traceback", "hang", "crash", "silent", "unclear", "refused")


#: modules imported before forking, so each child does not import them again
PRELOAD = ("ballast.cli", "ballast.cli.run", "ballast.cli.check", "ballast.cli.sweep",
           "ballast.cli.demo", "ballast.simulation", "ballast.writer", "ballast.runsettings",
           "ballast.check", "ballast.inputs", "ballast.sweep.spec", "ballast.sweep.runner",
           "ballast.scenes.study", "ballast.scenes.legacy_specimen", "ballast.runfile",
           "h5py", "meshio", "tqdm", "scipy.spatial")


def preload():
    import importlib
    for name in PRELOAD:
        importlib.import_module(name)


def routes_of(case, cli_accepted=True):
    """The routes a case runs: the API always; the command line where it has one (for an
    accepted case only with ``cli_accepted``: a run that starts costs about a second)."""
    out = ["api"]
    if case.cli is not None and (case.field is not None or cli_accepted):
        out.append("cli")
    return out


def measure(cases, verbose=False, routes=("api", "cli")):
    import collections
    counts = {r: collections.Counter() for r in routes}
    jobs = [(c, r) for c in cases for r in routes if not (r == "cli" and c.cli is None)]
    res = run_all(jobs)
    bad = []
    for c, route in jobs:
        out, detail = res[(c.id, route)]
        counts[route][out] += 1
        if out != "clean":
            bad.append((c.id, route, out, detail))
    return counts, bad


if __name__ == "__main__":
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    preload()
    cases = all_cases()
    if len(sys.argv) > 1 and not sys.argv[1].startswith("-"):
        cases = [c for c in cases if any(c.id.startswith(p) for p in sys.argv[1:]
                                         if not p.startswith("-"))]
    t0 = time.time()
    counts, bad = measure(cases)
    n_inputs = len(cases)
    print(f"{n_inputs} malformed or edge inputs ({sum(c.field is not None for c in cases)} "
          f"to refuse, {sum(c.field is None for c in cases)} to accept); "
          f"{time.time() - t0:.0f} s")
    for route, cnt in counts.items():
        tried = sum(cnt.values())
        print(f"  {route}: tried {tried} / " + " / ".join(f"{k} {cnt.get(k, 0)}"
                                                          for k in CLASSES))
    import collections
    byfmt = collections.defaultdict(collections.Counter)
    for cid, route, out, _ in bad:
        byfmt[cid.split("/")[0]][out] += 1
    for f, cnt in sorted(byfmt.items()):
        print(f"    not clean in {f}: {dict(cnt)}")
    if "-v" in sys.argv:
        for row in bad:
            print("   ", *row)
