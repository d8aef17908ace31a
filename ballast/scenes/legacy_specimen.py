"""The key blocks of a BallastDEM 1.0 parameter file: generate (or reload) its specimen.

A legacy parameter file describes how its particles are made rather than listing them:
``restart`` (false: generate; true: read the packed specimen back), ``pattern`` (arrangement at
placement), ``IPATTERN``, ``D``, ``DMAX/D``, ``DMIN/D`` (sizes), ``cc`` (initial
concentration), ``GROWTH`` and ``NGROWTH`` (growth), ``NFILL`` (deposition steps) and
``XO YO ZO`` (the origin of the coordinates). `generate_legacy_specimen` maps them onto
`ballast.scenes.specimen.generate`:

* region: the legacy funnel-shaped boundary, a `FunnelHopper` whose base box is the bounding
  box of the structure file's mesh (the lab box) and whose funnel rises one box height above
  it, flaring to 1.5 times the box's half-widths; the bed fills the box to its rim
  (``bed_depth`` = the box height, unless given);
* sizes: ``IPATTERN`` with ``D``, ``DMAX/D``, ``DMIN/D`` (`ballast.scenes.gradation`);
* ``pattern``, ``cc``, ``GROWTH``, ``NGROWTH``, ``NFILL``: as in `generate`;
* ``restart``: the packed specimen is saved to ``cache`` (default: the parameter file's name
  with ``.specimen.npz``) and, with ``restart = .true.``, read back when it was made from the
  same inputs;
* the materials ``ballast`` and ``wall`` of the scene; the particles join the scene as spheres
  of material ``ballast``, shifted by the origin ``XO YO ZO``.

Example
-------
>>> from ballast.scene import Scene
>>> from ballast.scenes.legacy_specimen import wants_generation
>>> sc = Scene.from_legacy("examples/legacy/parameters.txt", "examples/legacy/box.dat")
>>> wants_generation(sc)           # no particles listed; D and IPATTERN say how to make them
True
"""
from __future__ import annotations

import os

import numpy as np

from ..errors import InputError


def wants_generation(scene):
    """True for a legacy scene without particles whose file says how to make them."""
    return bool(scene.legacy) and scene.n_spheres == 0 and "D" in scene.legacy and \
        "IPATTERN" in scene.legacy


def _material(scene, name):
    d = scene.materials[scene.material_index(name)].to_dict()
    d.pop("name", None)
    return d


def legacy_region(scene):
    """The funnel-shaped boundary over the structure mesh's bounding box (see the module doc)."""
    from .regions import Box, FunnelHopper
    meshes = [w for w in scene.walls if hasattr(w, "triangles")]
    if not meshes:
        raise InputError("generating the key blocks needs the structure file (the box they are "
                         "poured into): give --structure FILE", scene.legacy_file, None,
                         "restart")
    v = np.concatenate([np.asarray(w.vertices, float) for w in meshes])
    lo, hi = v.min(axis=0), v.max(axis=0)
    if np.any(hi - lo <= 0):
        raise InputError(f"the structure mesh is flat (bounds {lo.tolist()} to {hi.tolist()}): "
                         "expected a box to pour the key blocks into", scene.legacy_file, None,
                         "structure")
    return FunnelHopper(Box(lo, hi), z1=hi[2] + (hi[2] - lo[2]), flare=1.5)


def generate_legacy_specimen(scene, cache=None, bed_depth=None, seed=1, progress=False):
    """Generate (or, with ``restart = .true.``, reload) the key blocks of a legacy scene and add
    them to it as spheres of material ``ballast``; returns the `Specimen`.

    Parameters
    ----------
    scene : Scene
        From `Scene.from_legacy` with a structure file; it must hold no spheres yet.
    cache : str or None
        The ``.npz`` file of the packed specimen; None: beside the parameter file.
    bed_depth : float or None
        Bed depth [m] after strike-off; None: the height of the structure's box.
    seed : int
        Seeds every random choice (the same file and seed give the same specimen).
    """
    from .specimen import generate, generate_kwargs_from_legacy
    p = scene.legacy
    for key in ("D", "IPATTERN"):
        if key not in p:
            raise InputError(f"generating the key blocks needs the key {key}",
                             scene.legacy_file, None, key)
    if scene.n_spheres:
        raise InputError("the scene already holds particles: nothing to generate",
                         scene.legacy_file, None, "restart")
    region = legacy_region(scene)
    lo, hi = region.base.bounds
    depth = float(hi[2] - lo[2]) if bed_depth is None else float(bed_depth)
    if cache is None:
        base = scene.legacy_file or "legacy"
        cache = os.path.splitext(os.fspath(base))[0] + ".specimen.npz"
    kw = generate_kwargs_from_legacy(p)
    kw["restart"] = bool(kw.get("restart", False))
    sp = generate(region, _material(scene, "ballast"), _material(scene, "wall"), bed_depth=depth,
                  seed=seed, cache=cache, contact_law=scene.contact_law, progress=progress,
                  gravity=scene.gravity, **kw)
    origin = np.array([p.get("XO", 0.0), p.get("YO", 0.0), p.get("ZO", 0.0)], float)
    scene.add_spheres(np.asarray(sp.centers) + origin, np.asarray(sp.radii), "ballast")
    return sp
