"""Clumps in the scene file: the ``[templates.NAME]`` tables and ``[[clumps]]`` blocks.

Format (docs/clumps.md, docs/scene-format.md)::

    [templates.stone]                 # exactly one source:
    centers = [[0, 0, 0], [0.01, 0, 0]]    # member centres [m] ...
    radii = [0.01, 0.008]                   # ... and radii [m]
    # file = "stone.txt"                    # or a file of "x y z r" lines
    # mesh = "stone.stl"  n_spheres = 12    # or a closed mesh filled with spheres (seed, scale)
    # library = {n_spheres = 8, elongation = 0.7, flatness = 0.6, size = 0.04, seed = 3}
    resolution = 40                         # optional: grid cells per smallest radius

    [[clumps]]
    template = "stone"
    material = "granite"
    center = [[0, 0, 0.1], [0, 0, 0.2]]     # one [x, y, z] or a list [m]
    orientation = [1, 0, 0, 0]              # quaternion w, x, y, z (one or one per clump)
    velocity = [0, 0, 0]                    # [m/s], angular_velocity [rad/s], fixed (bool)

`Scene.to_dict` writes every template as explicit centres and radii, so a scene read back
holds exactly the same members whatever their original source.
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError

TEMPLATE_KEYS = ("centers", "radii", "file", "mesh", "n_spheres", "seed", "scale", "library",
                 "resolution", "min_radius_ratio")
LIBRARY_KEYS = ("n_spheres", "elongation", "flatness", "size", "seed", "n_vertices",
                "min_radius_ratio")
CLUMP_KEYS = ("template", "material", "center", "orientation", "velocity", "angular_velocity",
              "fixed")
#: the most cells per smallest radius of a template's mass-property grid: the grid has about
#: (resolution * size / min radius)^3 cells, so 10x the default (40) is already 1000x its cost
MAX_RESOLUTION = 400
#: the most member spheres of a generated template (mesh or library): each is a sphere of
#: every stone of that template
MAX_MEMBERS = 10_000


def read_templates(reader, scene, tables):
    from ..clumps import ClumpTemplate
    from .. import shapes
    out = {}
    for name, t in tables.items():
        base = ("templates", name)
        if not isinstance(t, dict):
            reader.fail(f"expected a table [templates.{name}], got a value", base, name)
        reader.unknown(t, TEMPLATE_KEYS, base, f"[templates.{name}]")
        given = [k for k in ("centers", "file", "mesh", "library") if k in t]
        if len(given) != 1:
            reader.fail("a template needs exactly one of: centers (with radii), file, mesh, "
                        f"library; got {', '.join(given) or 'none'}", base,
                        given[1] if given[1:] else "centers")
        src = given[0]
        res = {}
        if "resolution" in t:
            res["resolution"] = reader.number(t["resolution"], base + ("resolution",), lo=0.0,
                                              lo_open=True, hi=MAX_RESOLUTION,
                                              what="a resolution (cells per smallest radius; "
                                              f"at most {MAX_RESOLUTION}: the grid's cost "
                                              "grows as its cube)")
        try:
            if src == "centers":
                if "radii" not in t:
                    reader.fail("centers need radii [m] (one per member or one for all)", base,
                                "radii")
                c = reader.vectors(t["centers"], None, base + ("centers",), "centers",
                                   "centre", "m")
                r = reader.radii(t["radii"], len(c), base + ("radii",), "radii")
                tpl = ClumpTemplate(c, r, name=name, **res)
            elif src == "file":
                full = reader.find_file(t["file"], base + ("file",), "clump sphere file")
                tpl = shapes.template_from_sphere_file(full, name=name)
            elif src == "mesh":
                full = reader.find_file(t["mesh"], base + ("mesh",), "mesh file")
                if "n_spheres" not in t:
                    reader.fail("a mesh template needs n_spheres", base, "n_spheres")
                kw = dict(n_spheres=_members(reader, t["n_spheres"], base + ("n_spheres",)),
                          seed=reader.integer(t.get("seed", 0), base + ("seed",), lo=0))
                if "scale" in t:
                    kw["scale"] = reader.number(t["scale"], base + ("scale",), lo=0.0,
                                                lo_open=True, what="a scale factor")
                if "min_radius_ratio" in t:
                    kw["min_radius_ratio"] = reader.number(
                        t["min_radius_ratio"], base + ("min_radius_ratio",), lo=0.0, hi=1.0)
                tpl = shapes.template_from_mesh_file(full, name=name, **kw)
            else:
                lib = t["library"]
                lb = base + ("library",)
                if not isinstance(lib, dict):
                    reader.fail("expected a table {n_spheres = ..., elongation = ..., ...}", lb,
                                "library")
                reader.unknown(lib, LIBRARY_KEYS, lb, "a library template")
                if "n_spheres" not in lib:
                    reader.fail("a library template needs n_spheres", lb, "n_spheres")
                kw = {}
                for key in LIBRARY_KEYS:
                    if key in lib:
                        if key == "n_spheres":
                            kw[key] = _members(reader, lib[key], lb + (key,))
                        elif key in ("seed", "n_vertices"):
                            kw[key] = reader.integer(lib[key], lb + (key,), lo=0)
                            if key == "n_vertices" and kw[key] > 100_000:
                                reader.fail(f"expected at most 100000 vertices, got "
                                            f"{kw[key]}", lb + (key,))
                        else:
                            kw[key] = reader.number(lib[key], lb + (key,), lo=0.0,
                                                    lo_open=True)
                tpl = shapes.stone(name=name, **kw)
        except InputError as exc:
            if exc.file is not None and exc.file != reader.source:
                raise
            reader.relocate(exc, base)
        if src != "centers" and res:
            tpl.resolution = res["resolution"]
        out[name] = scene.add_template(tpl)
    return out


def _members(reader, v, path):
    n = reader.integer(v, path, lo=1, what="a number of member spheres")
    if n > MAX_MEMBERS:
        reader.fail(f"expected at most {MAX_MEMBERS} member spheres per template, got {n} "
                    f"(every stone of the template has them all)", path)
    return n


def read_clumps(reader, scene, block, base, templates):
    reader.unknown(block, CLUMP_KEYS, base, "[[clumps]]")
    for key in ("template", "material", "center"):
        if key not in block:
            reader.fail(f"a [[clumps]] block needs {key}", base, key)
    tname = reader.string(block["template"], base + ("template",), what="a template name")
    if tname not in templates:
        reader.fail(f"unknown template {tname!r} (defined: {', '.join(templates) or 'none'})",
                    base + ("template",))
    mat = reader.string(block["material"], base + ("material",), what="a material name")
    defined = [m.name for m in scene.materials]
    if mat not in defined:
        reader.fail(f"unknown material {mat!r} (defined: {', '.join(defined) or 'none'})",
                    base + ("material",))
    c = reader.vectors(block["center"], None, base + ("center",), "center", "centre", "m")
    n = len(c)
    q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    if "orientation" in block:
        q = _quats(reader, block["orientation"], n, base + ("orientation",))
    v = np.zeros((n, 3)) if "velocity" not in block else reader.vectors(
        block["velocity"], n, base + ("velocity",), "velocity", "velocity", "m/s")
    w = np.zeros((n, 3)) if "angular_velocity" not in block else reader.vectors(
        block["angular_velocity"], n, base + ("angular_velocity",), "angular_velocity",
        "angular velocity", "rad/s")
    fixed = [False] * n
    if "fixed" in block:
        fixed = reader.per_sphere(block["fixed"], n, base + ("fixed",), "fixed",
                                  lambda e, p, j: reader.boolean(e, p, "fixed"), "fixed flags")
    for k in range(n):
        try:
            scene.add_clump(templates[tname], c[k], q[k], mat, v[k], w[k], bool(fixed[k]))
        except InputError as exc:
            reader.relocate(exc, base)


def _quats(reader, v, n, path):
    def one(e, p):
        if (not isinstance(e, list) or len(e) != 4
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in e)):
            reader.fail(f"expected a quaternion [w, x, y, z], got {e!r}", p, "orientation")
        a = np.array(e, dtype=float)
        if not np.all(np.isfinite(a)) or not np.linalg.norm(a) > 0:
            reader.fail(f"expected a finite non-zero quaternion [w, x, y, z], got {e!r}", p,
                        "orientation")
        return a
    if isinstance(v, list) and v and not isinstance(v[0], list):
        return np.tile(one(v, path), (n, 1))
    if not isinstance(v, list) or len(v) != n:
        reader.fail(f"expected one quaternion [w, x, y, z] or a list of {n} (one per clump)",
                    path, "orientation")
    return np.array([one(e, path + (j,)) for j, e in enumerate(v)])


def clumps_to_dict(scene):
    """The ``templates`` and ``clumps`` tables of `Scene.to_dict`."""
    templates = {t.name: t.to_dict() for t in scene.templates}
    blocks = []
    for c in scene.clumps:
        key = (c["template"], c["material"])
        if not blocks or blocks[-1][0] != key:
            blocks.append((key, []))
        blocks[-1][1].append(c)
    out = []
    for (ti, mi), cl in blocks:
        b = {"template": scene.templates[ti].name, "material": scene.materials[mi].name,
             "center": [c["center"].tolist() for c in cl],
             "orientation": [c["orientation"].tolist() for c in cl]}
        if any(np.any(c["velocity"]) for c in cl):
            b["velocity"] = [c["velocity"].tolist() for c in cl]
        if any(np.any(c["angular_velocity"]) for c in cl):
            b["angular_velocity"] = [c["angular_velocity"].tolist() for c in cl]
        if any(c["fixed"] for c in cl):
            b["fixed"] = [c["fixed"] for c in cl]
        out.append(b)
    return {"templates": templates, "clumps": out}
