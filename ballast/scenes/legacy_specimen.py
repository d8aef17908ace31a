"""The key blocks of a BallastDEM 1.0 parameter file: generate them, or read the user's blocks.

A legacy parameter file describes how its particles are made rather than listing them. With
``restart = .false.`` `generate_legacy_specimen` maps its keys onto
`ballast.scenes.specimen.generate`:

* kind of block (``BLOCKS``, an extension key; manual Figure 5.4): ``sphere`` (default),
  ``clump`` (the inlaid stones of Fig. 5.4a: rigid clumps of ``NSPB`` spheres, default 8,
  from `ballast.scenes.kinds.ClumpKind.from_library`) or ``bonded`` (the breakable stones of
  Fig. 5.4b: ``NSPB`` spheres, default 20, packed in the sieve-size sphere and bonded with
  ``BOND_MODEL``, ``BSTRENGTH`` and ``RPBN`` exactly as `ballast.agglomerate.add_agglomerate`
  uses them: strength ``BSTRENGTH`` [Pa] (contact bonds: ``BSTRENGTH pi Rb^2`` [N]), bond
  modulus ``BSTRENGTH / RPBN`` [Pa], no scatter);
* region: the legacy funnel-shaped boundary, a `FunnelHopper` whose base box is the bounding
  box of the structure file's mesh (the lab box, already moved by ``XO YO ZO``) and whose
  funnel rises one box height above it, flaring to 1.5 times the box's half-widths; the bed
  fills the box to its rim (``bed_depth`` = the box height, unless given);
* sizes: ``IPATTERN`` with ``D``, ``DMAX/D``, ``DMIN/D`` (`ballast.scenes.gradation`);
* ``pattern``, ``cc``, ``GROWTH``, ``NGROWTH``, ``NFILL``: as in `generate`; gravity ``gz``
  (it must point down, gz < 0, to pour the bed onto the floor);
* the generated specimen is saved in the output folder as ``<stem>-<hash>.specimen.npz``
  (stem and content hash of the parameter file: one cache per input file, never beside the
  inputs) with its block file ``<stem>-<hash>.blocks``; a cache made from the same inputs
  and seed is reused (it holds the very specimen the generation would make).

With ``restart = .true.`` the blocks are read from the block file ``BLOCKFILE`` (default:
``<stem>.blocks`` beside the parameter file; `ballast.inputs.blocks`), which must be of the
kind ``BLOCKS`` names and lie inside the structure's box.

Example
-------
>>> from ballast.scene import Scene
>>> from ballast.scenes.legacy_specimen import wants_generation
>>> sc = Scene.from_legacy("examples/legacy/parameters.txt", "examples/legacy/box.dat")
>>> wants_generation(sc)           # no particles listed; D and IPATTERN say how to make them
True
"""
from __future__ import annotations

import hashlib
import json
import os

import numpy as np

from ..errors import InputError

#: tolerated press of a block-file sphere into the structure's walls or into a sphere of
#: another block, as a fraction of its radius (a settled bed presses by ~1e-3; 10 % is a
#: sphere put in the wrong place, and the first step would fire it out)
OVERLAP_LIMIT = 0.1

# the field of an error raised inside the generation -> the legacy key it comes from
_FIELD_KEY = {"cc": "cc", "pattern": "pattern", "GROWTH": "GROWTH", "gz": "gz", "D": "D",
              "spheres_per_stone": "NSPB", "n_spheres": "NSPB", "tensile_strength": "BSTRENGTH",
              "shear_strength": "BSTRENGTH", "bond_modulus": "RPBN",
              "normal_stiffness": "RPBN", "model": "BOND_MODEL", "region": "D"}


def wants_generation(scene):
    """True for a legacy scene without particles whose file says how to make them (``D`` and
    ``IPATTERN``) or where to read them (``restart = .true.``)."""
    p = scene.legacy
    return bool(p) and scene.n_spheres == 0 and scene.n_clumps == 0 and (
        bool(p.get("restart", False)) or ("D" in p and "IPATTERN" in p))


def material_kwargs(scene, name):
    """The keyword arguments of `Scene.add_material` (without the name) of material ``name``
    (``ballast`` or ``wall`` of a legacy scene), as `generate` takes them."""
    d = scene.materials[scene.material_index(name)].to_dict()
    d.pop("name", None)
    return d



def _line(scene, key):
    return (getattr(scene, "legacy_lines", None) or {}).get(key)


def _err(scene, message, key):
    return InputError(message, scene.legacy_file, _line(scene, key), key)


def legacy_region(scene):
    """The funnel-shaped boundary over the structure mesh's bounding box (see the module doc)."""
    from .regions import Box, FunnelHopper
    meshes = [w for w in scene.walls if hasattr(w, "triangles")]
    if not meshes:
        raise InputError("making the key blocks needs the structure file (the box they are "
                         "poured into): give --structure FILE", scene.legacy_file, None,
                         "structure")
    v = np.concatenate([np.asarray(w.vertices, float) for w in meshes])
    lo, hi = v.min(axis=0), v.max(axis=0)
    if np.any(hi - lo <= 0):
        raise InputError(f"the structure mesh is flat (bounds {lo.tolist()} to {hi.tolist()}): "
                         "expected a box to pour the key blocks into", scene.legacy_file, None,
                         "structure")
    return FunnelHopper(Box(lo, hi), z1=hi[2] + (hi[2] - lo[2]), flare=1.5)


def input_stem(scene):
    """``<stem>-<hash>``: the parameter file's name without its extension and the first 12 hex
    digits of the SHA-256 of its content (of its keys when it is not a readable file)."""
    f = scene.legacy_file
    if f and os.path.isfile(f):
        with open(f, "rb") as fh:
            data = fh.read()
        stem = os.path.splitext(os.path.basename(os.fspath(f)))[0]
    else:
        data = json.dumps(scene.legacy, sort_keys=True).encode()
        stem = "legacy"
    return f"{stem}-{hashlib.sha256(data).hexdigest()[:12]}"


def block_kind(scene):
    """The `ballast.scenes.kinds` kind of the scene's ``BLOCKS`` (None for spheres)."""
    from .kinds import AgglomerateKind, ClumpKind
    p = scene.legacy
    blocks = p.get("BLOCKS", "sphere")
    if blocks == "sphere":
        return None
    if blocks == "clump":
        return ClumpKind.from_library(count=4, n_spheres=int(p.get("NSPB", 8)))
    if "BSTRENGTH" not in p:
        raise _err(scene, "bonded blocks need the bond strength BSTRENGTH [Pa]", "BLOCKS")
    from ..bonds import legacy_bond_settings
    leg = legacy_bond_settings(p)
    bond = dict(model=leg.get("model", "parallel"), tensile_strength=leg["strength_stress"],
                shear_strength=leg["strength_stress"], strength_scatter=None)
    if "bond_modulus" in leg:
        bond["bond_modulus"] = leg["bond_modulus"]
    return AgglomerateKind(spheres_per_stone=int(p.get("NSPB", 20)), bond=bond)


def generate_legacy_specimen(scene, output_dir=None, cache=None, bed_depth=None, seed=1,
                             progress=False):
    """Make the key blocks of a legacy scene and add them to it (material ``ballast``): read
    them from the block file with ``restart = .true.``, else generate them; returns the
    `Specimen`.

    Parameters
    ----------
    scene : Scene
        From `Scene.from_legacy` with a structure file; it must hold no particles yet.
    output_dir : str or None
        Folder of the generated specimen's cache and block file (the run file's folder);
        None: the current directory (never the inputs' folder).
    cache : str or None
        The ``.npz`` file of the generated specimen; None: ``<stem>-<hash>.specimen.npz`` in
        ``output_dir`` (`input_stem`).
    bed_depth : float or None
        Bed depth [m] after strike-off; None: the height of the structure's box.
    seed : int
        Seeds every random choice (the same file and seed give the same specimen).

    Every problem is an `InputError` naming the parameter file and the key.
    """
    p = scene.legacy
    if scene.n_spheres or scene.n_clumps:
        raise _err(scene, "the scene already holds particles: nothing to generate", "restart")
    region = legacy_region(scene)
    if p.get("restart", False):
        return _read_user_blocks(scene, region)
    for key in ("D", "IPATTERN"):
        if key not in p:
            raise _err(scene, f"generating the key blocks (restart = .false.) needs the key "
                       f"{key}", key)
    try:
        return _generate(scene, region, output_dir, cache, bed_depth, seed, progress)
    except InputError as exc:
        if exc.file is not None:
            raise
        key = _FIELD_KEY.get(str(exc.field), exc.field)
        raise _err(scene, exc.reason, key) from None


def _generate(scene, region, output_dir, cache, bed_depth, seed, progress):
    from ..inputs.blocks import write_blocks
    from ..inputs.legacy import origin
    from .specimen import generate, generate_kwargs_from_legacy
    p = scene.legacy
    lo, hi = region.base.bounds
    depth = float(hi[2] - lo[2]) if bed_depth is None else float(bed_depth)
    gz = float(scene.gravity[2])
    if not gz < 0:
        raise _err(scene, f"gz = {gz:g} does not point down to the floor of the structure (z = "
                   f"{lo[2]:g} m): the key blocks are poured onto it, so generating them needs "
                   "gz < 0", "gz")
    out = os.getcwd() if output_dir is None else os.fspath(output_dir)
    stem = os.path.join(out, input_stem(scene))
    if cache is None:
        os.makedirs(out, exist_ok=True)
        cache = stem + ".specimen.npz"
    kw = generate_kwargs_from_legacy(p)
    kw.pop("restart", None)
    sp = generate(region, material_kwargs(scene, "ballast"), material_kwargs(scene, "wall"),
                  bed_depth=depth, seed=seed, cache=cache, restart=True,
                  contact_law=scene.contact_law,
                  progress=progress, kind=block_kind(scene), gravity=scene.gravity, **kw)
    sp.add_to(scene, "ballast")
    write_blocks(os.path.splitext(os.fspath(cache))[0].removesuffix(".specimen") + ".blocks",
                 sp, origin(p))
    return sp


def block_file(scene):
    """The block file that ``restart = .true.`` reads: ``BLOCKFILE`` (relative to the parameter
    file's folder) or ``<stem>.blocks`` beside the parameter file."""
    p, f = scene.legacy, scene.legacy_file
    base = os.path.dirname(os.fspath(f)) if f else "."
    if "BLOCKFILE" in p:
        return os.path.join(base, p["BLOCKFILE"])
    stem = os.path.splitext(os.path.basename(os.fspath(f)))[0] if f else "legacy"
    return os.path.join(base, stem + ".blocks")


def _read_user_blocks(scene, region):
    from ..agglomerate import Stone, add_agglomerate, bonded_pairs
    from ..clumps import ClumpTemplate
    from ..inputs.blocks import GAP_TOLERANCE, check_members, read_blocks
    from ..inputs.legacy import origin
    from .specimen import Specimen, porosity_in_box
    p = scene.legacy
    path = block_file(scene)
    key = "BLOCKFILE" if "BLOCKFILE" in p else "restart"
    if not os.path.isfile(path):
        raise _err(scene, f"restart = .true. reads the key blocks from the block file {path}, "
                   "which does not exist (write one with ballast.inputs.blocks.write_blocks, or "
                   "use the .blocks file a generation leaves in its output folder; set "
                   "BLOCKFILE to name another)", key)
    b = read_blocks(path)
    want = p.get("BLOCKS", "sphere")
    if b.kind != want:
        raise InputError(f"the block file holds {b.kind} blocks but the parameter file says "
                         f"BLOCKS = {want} ({scene.legacy_file}, line {_line(scene, 'BLOCKS')})",
                         b.file, b.header_line, "kind")
    check_members(b)
    x = b.centers + np.asarray(origin(p))
    r = b.radii
    _check_inside(b, x, r, region)
    if b.kind == "sphere":
        scene.add_spheres(x, r, "ballast")
    elif b.kind == "clump":
        for k in range(b.n_blocks):
            m = b.block == k
            mean = x[m].mean(axis=0)
            tpl = ClumpTemplate(x[m] - mean, r[m])
            # the template's frame is the file's: the members land where the file puts them
            scene.add_clump(tpl, center=mean + tpl.geometry()[1], material="ballast")
    else:
        for k in range(b.n_blocks):
            m = b.block == k
            stone = Stone(x[m], r[m], bonded_pairs(x[m], r[m], GAP_TOLERANCE), None, float("nan"))
            try:
                add_agglomerate(scene, stone, (0.0, 0.0, 0.0), "ballast")
            except InputError as exc:
                raise _err(scene, exc.reason, _FIELD_KEY.get(str(exc.field), exc.field)) from None
    lo, hi = region.base.bounds
    top = float(np.max(x[:, 2] + r))
    sp = Specimen(x, r, region, top - float(lo[2]), float("nan"), {"block_file": path})
    d50 = sp.d50
    ilo = np.array([lo[0], lo[1], lo[2]])
    ihi = np.array([hi[0], hi[1], max(top - d50, lo[2] + 1e-9)])
    sp.porosity = porosity_in_box(x, r, ilo, ihi, n_points=50_000)
    return sp


def _check_inside(b, x, r, region):
    """Refuse a sphere that presses into the structure's box or into another block's sphere
    by more than OVERLAP_LIMIT of its radius."""
    from scipy.spatial import cKDTree
    lo, hi = (np.asarray(v, float) for v in region.base.bounds)
    tol = OVERLAP_LIMIT * r
    out = np.flatnonzero(np.any(x[:, :2] - r[:, None] < lo[:2] - tol[:, None], axis=1)
                         | np.any(x[:, :2] + r[:, None] > hi[:2] + tol[:, None], axis=1)
                         | (x[:, 2] - r < lo[2] - tol))
    if out.size:
        k = out[0]
        raise InputError(f"the sphere at ({', '.join(f'{v:g}' for v in x[k])}) m, radius "
                         f"{r[k]:g} m, reaches outside the structure's box ({lo.tolist()} to "
                         f"{hi.tolist()} m, after the origin XO YO ZO): it would start inside a "
                         "wall", b.file, int(b.lines[k]), "sphere")
    if len(r) > 1:
        pairs = cKDTree(x).query_pairs(2 * float(r.max()), output_type="ndarray")
        if len(pairs):
            i, j = pairs[:, 0], pairs[:, 1]
            if b.block is not None:
                keep = b.block[i] != b.block[j]
                i, j = i[keep], j[keep]
            ov = r[i] + r[j] - np.linalg.norm(x[i] - x[j], axis=1)
            bad = np.flatnonzero(ov > OVERLAP_LIMIT * np.minimum(r[i], r[j]))
            if bad.size:
                a, c = sorted((int(b.lines[i[bad[0]]]), int(b.lines[j[bad[0]]])))
                raise InputError(f"the spheres on lines {a} and {c} overlap by "
                                 f"{ov[bad[0]]:.3g} m, more than {OVERLAP_LIMIT:g} of the "
                                 "smaller radius", b.file, c, "sphere")
