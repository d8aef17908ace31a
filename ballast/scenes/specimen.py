"""Specimen generation: placement at a concentration, growth, gravity deposition, save/reuse.

The legacy program generated its "key blocks" in a funnel-shaped boundary (``pattern``), grew
them (``NGROWTH`` steps, factor ``GROWTH``) and let them settle (``NFILL`` steps); ``restart =
true`` read a packed specimen back instead. `generate` does the same:

1. sizes: diameters d [m] from a gradation table or the legacy ``IPATTERN`` keys
   (`ballast.scenes.gradation`), as many as fill ``(1 - porosity) * footprint * bed_depth``;
2. placement: the particles, shrunk to d / GROWTH, are put in the region at solid
   concentration ``cc`` (the region's top is set so that sum(volume) / volume(region) = cc):
   ``pattern = 0`` random sequential addition (no overlaps), ``pattern = 1`` a cubic lattice
   with random jitter (for cc above about 0.3, where random addition jams);
3. growth: over ``ngrowth`` steps the radii grow to d in ``growth_stages`` equal factors
   (the simulation is rebuilt at each stage; the overlap each stage creates is
   GROWTH^(1/stages) - 1 of a radius);
4. deposition: ``nfill`` steps under gravity with local damping, then the bed is struck off
   at ``bed_depth`` (particles whose centre lies above it are removed, as a lab box is
   screeded) and left to settle again;
5. the packed specimen (`Specimen`) is saved to ``cache`` (``.npz``) and reused when
   ``restart=True`` and the file holds a specimen made from the same inputs.

`Specimen.porosity` is the bulk porosity: measured in the inner box one d50 away from the side
walls and the floor and one d50 below the struck-off top (the wall layers, looser than the
bulk, left out), by point counting. ``meta["porosity_slab"]`` is that of the whole slab from
the floor to ``bed_depth - d50``, walls included, from exact sphere-slab volumes.

Example
-------
>>> import numpy as np
>>> from ballast.scenes.regions import Box
>>> from ballast.scenes.specimen import place
>>> x = place(Box((0, 0, 0), (0.2, 0.2, 0.2)), np.full(50, 0.02), cc=0.2,
...           rng=np.random.default_rng(0))
>>> x.shape
(50, 3)
"""
from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from .gradation import get_gradation, legacy_diameters, sample_diameters
from .kinds import SphereKind


# ----------------------------------------------------------------------------- placement
def place(region, diameters, cc, rng, pattern=0, max_tries=400):
    """Centres [m] for spheres of ``diameters`` [m] in ``region`` at concentration ``cc``.

    The region is cut (or extended upwards) so that the spheres' volume is ``cc`` of it (but
    at least two largest diameters high).
    Returns (N, 3) in the order of ``diameters``.
    """
    cc = float(cc)
    if not (0 < cc <= 0.6):
        raise InputError(f"expected an initial concentration 0 < cc <= 0.6, got {cc!r}", None,
                         None, "cc")
    d = np.asarray(diameters, float)
    vol = math.pi / 6 * np.sum(d ** 3)
    lo, _ = region.bounds
    # at least two diameters high, so a thin bed still has room (cc is then lower)
    reg = region.with_top(lo[2] + max(vol / (cc * region.footprint), 2 * float(d.max())))
    if pattern == 0:
        return _random_addition(reg, d, rng, max_tries, cc)
    if pattern == 1:
        return _lattice(reg, d, rng)
    raise InputError(f"pattern {pattern!r} is not defined (0 random addition, 1 jittered "
                     "lattice)", None, None, "pattern")


def _random_addition(reg, d, rng, max_tries, cc):
    n = len(d)
    order = np.argsort(-d, kind="stable")
    cell = float(d.max())
    grid: dict = {}
    x = np.zeros((n, 3))
    r = 0.5 * d
    for k in order:
        for _ in range(max_tries):
            p = reg.sample(rng, r[k], 1)[0]
            key = tuple(np.floor(p / cell).astype(int))
            near = [j for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)
                    for j in grid.get((key[0] + a, key[1] + b, key[2] + c), ())]
            if near:
                near = np.array(near)
                if np.any(np.linalg.norm(x[near] - p, axis=1) < r[near] + r[k]):
                    continue
            x[k] = p
            grid.setdefault(key, []).append(k)
            break
        else:
            raise InputError(f"random addition jammed at cc = {cc:g} (placed "
                             f"{sum(len(v) for v in grid.values())} of {n}); lower cc or use "
                             "pattern = 1", None, None, "cc")
    return x


def _lattice(reg, d, rng):
    n = len(d)
    a = float(d.max()) * 1.001
    lo, hi = reg.bounds
    axes = [np.arange(lo[i] + 0.5 * a, hi[i] - 0.5 * a + 1e-12, a) for i in range(3)]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    g = g[reg.contains(g, np.full(len(g), 0.5 * a))]
    # the lattice may need more height than cc gives: extend upwards layer by layer
    while len(g) < n:
        top = g[:, 2].max() if len(g) else lo[2] - 0.5 * a
        lay = g[np.isclose(g[:, 2], g[:, 2].min())].copy() if len(g) else None
        if lay is None or not len(lay):
            raise InputError("the region is too small for one lattice layer", None, None,
                             "region")
        lay[:, 2] = top + a
        g = np.vstack([g, lay])
    g = g[np.lexsort((rng.random(len(g)), g[:, 2]))][:n]      # lowest layers, random sites
    jitter = (a - d[:, None]) * (rng.random((n, 3)) - 0.5)
    return g + jitter


# ----------------------------------------------------------------------------- porosity
def _cap(h, r):
    h = np.clip(h, 0.0, 2 * r)
    return math.pi * h * h * (3 * r - h) / 3.0


def solid_volume_in_slab(centers, radii, z0, z1):
    """Volume [m^3] of the spheres lying between heights ``z0`` and ``z1`` [m] (exact)."""
    z = np.asarray(centers)[:, 2]
    r = np.asarray(radii)
    below0 = _cap(z0 - (z - r), r)        # part of each sphere below z0
    below1 = _cap(z1 - (z - r), r)        # part below z1
    return float(np.sum(below1 - below0))


def porosity_in_box(centers, radii, lo, hi, n_points=200_000, seed=0, region=None):
    """Porosity of the box ``lo``..``hi`` [m] by counting random points inside no sphere
    (overlapping spheres, as a clump's members, count once). With ``region`` only the points
    inside it count (a cylinder's slab).

    The sampling error is sqrt(n (1 - n) / n_points), 0.0011 for 200 000 points at n = 0.4.
    """
    from scipy.spatial import cKDTree
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    p = lo + np.random.default_rng(seed).random((int(n_points), 3)) * (hi - lo)
    if region is not None:
        q = p.copy()
        q[:, 2] = 0.5 * sum(region.bounds[i][2] for i in (0, 1))      # test x, y only
        p = p[region.contains(q, np.zeros(len(q)))]
    c = np.asarray(centers)
    r = np.asarray(radii)
    tree = cKDTree(c)
    inside = np.zeros(len(p), bool)
    for k, nb in enumerate(tree.query_ball_point(p, float(r.max()))):
        if nb:
            nb = np.asarray(nb)
            inside[k] = np.any(np.sum((c[nb] - p[k]) ** 2, axis=1) <= r[nb] ** 2)
    return float(1.0 - inside.mean())


def porosity(centers, radii, footprint, z0, z1):
    """Porosity of the slab z0..z1 [m] of a bed of horizontal area ``footprint`` [m^2]."""
    return 1.0 - solid_volume_in_slab(centers, radii, z0, z1) / (footprint * (z1 - z0))


# ----------------------------------------------------------------------------- specimen
@dataclass
class Specimen:
    """A packed bed resting in ``region``: sphere ``centers`` (N, 3) [m] and ``radii`` (N,)
    [m] (for clumps and agglomerates: their member spheres), ``bed_depth`` [m] above the floor,
    measured ``porosity``, and ``meta`` (the inputs it was made from).

    Clump and agglomerate specimens also hold their ``kind`` (`ballast.scenes.kinds`) and
    ``particles``, the kind's state arrays: ``size`` (sieve size [m] per stone) and, for
    clumps, ``template``, ``scale``, ``x`` (centroid [m]), ``q`` (orientation of the template
    frame, w x y z); for agglomerates the member spheres (``x``, ``r``, ``owner``), the bonded
    ``pairs``, their strengths ``st``, ``ss`` [Pa] and ``intact`` flags."""

    centers: np.ndarray
    radii: np.ndarray
    region: object
    bed_depth: float
    porosity: float
    meta: dict = field(default_factory=dict)
    #: (N,) bool: which spheres are fouling sand (material "sand"); None for a clean bed
    is_sand: object = None
    #: the particle kind (None: spheres) and its state arrays
    kind: object = None
    particles: dict = None

    @property
    def n(self):
        return len(self.radii)

    @property
    def n_particles(self):
        """Number of stones (spheres, clumps or agglomerates)."""
        return self.n if self.particles is None else len(self.particles["size"])

    @property
    def d50(self):
        """Mass-median diameter [m] (clumps, agglomerates: of the sieve sizes)."""
        if self.particles is not None:
            d = np.sort(self.particles["size"])
        else:
            r = self.radii if self.is_sand is None else self.radii[~np.asarray(self.is_sand,
                                                                                bool)]
            d = 2 * np.sort(r)
        m = np.cumsum(d ** 3)
        return float(np.interp(0.5, m / m[-1], d))

    def top_height(self, footprint_fraction=0.5):
        """Height [m] of the bed surface: mean of the sphere tops in the upper layer."""
        top = self.centers[:, 2] + self.radii
        k = max(1, int(footprint_fraction * self.region.footprint / np.mean(
            math.pi * self.radii ** 2)))
        return float(np.mean(np.sort(top)[-k:]))

    def add_to(self, scene, material, sand_material="sand"):
        """Add the specimen to ``scene`` (sand spheres with ``sand_material``); returns the
        sphere indices (clumps: the body indices)."""
        if self.kind is not None and self.kind.name != "sphere":
            if self.is_sand is not None:
                raise InputError("sand in a clump or agglomerate bed is not supported", None,
                                 None, "kind")
            nb, ns = scene.n_clumps, scene.n_spheres
            self.kind.add(scene, self.particles, material)
            return (np.arange(nb, scene.n_clumps) if self.kind.name == "clump"
                    else np.arange(ns, scene.n_spheres))
        if self.is_sand is None:
            return scene.add_spheres(self.centers, self.radii, material)
        s = np.asarray(self.is_sand, bool)
        a = scene.add_spheres(self.centers[~s], self.radii[~s], material)
        b = scene.add_spheres(self.centers[s], self.radii[s], sand_material)
        return np.r_[a, b]

    def save(self, path):
        """Write to ``path`` (.npz) with the inputs as JSON (and the kind's state arrays)."""
        extra = {}
        if self.particles is not None:
            extra = {"p_" + k: v for k, v in self.particles.items()}
            if self.kind.name == "clump":
                extra.update(self.kind.arrays())
            extra["kind"] = json.dumps(self.kind.to_meta())
        np.savez(path, centers=self.centers, radii=self.radii, bed_depth=self.bed_depth,
                 porosity=self.porosity, meta=json.dumps(self.meta), **extra)

    @classmethod
    def load(cls, path, region):
        from .kinds import AgglomerateKind, ClumpKind
        try:
            z = np.load(path, allow_pickle=False)
            meta = json.loads(str(z["meta"]))
            sp = cls(z["centers"], z["radii"], region, float(z["bed_depth"]),
                     float(z["porosity"]), meta)
            if "kind" in z.files:
                km = json.loads(str(z["kind"]))
                sp.particles = {k[2:]: z[k] for k in z.files if k.startswith("p_")}
                if km["type"] == "clump":
                    sp.kind = ClumpKind.from_arrays(z, km["size_measure"])
                else:
                    sp.kind = AgglomerateKind(**{k: km[k] for k in (
                        "spheres_per_stone", "rmin_ratio", "fraction", "gap_tolerance",
                        "bond")})
            return sp
        except (OSError, KeyError, ValueError) as exc:
            raise InputError(f"cannot read a specimen: {exc}", str(path), None, "restart") from None


def _key(meta):
    return hashlib.sha256(json.dumps(meta, sort_keys=True).encode()).hexdigest()[:16]


def generate(region, material, wall_material=None, gradation="tbt2140_special", scale=1.0,
             legacy=None, bed_depth=0.3, porosity_estimate=0.40, cc=0.25, pattern=0,
             growth=1.0, ngrowth=0, growth_stages=10, nfill=None, settle=None,
             local_damping=0.3, seed=1, kind=None, cache=None, restart=False,
             contact_law="linear", dt_factor=0.2, progress=False, gravity=-9.81):
    """Generate (or reload) a packed specimen; returns a `Specimen`.

    Parameters
    ----------
    region : Box, Cylinder or FunnelHopper
        Where the bed is made; its floor is the bed's base. For a hopper the bed settles into
        its base box.
    material, wall_material : dict
        Keyword arguments of `Scene.add_material` (without the name) for the grains and walls.
    gradation : str or Gradation
        Size table (`ballast.scenes.gradation.GRADATIONS`), sizes multiplied by ``scale``.
    legacy : dict or None
        Instead of a gradation: ``{"IPATTERN": 1, "D": 0.04, "DMAX/D": 1.25, "DMIN/D": 0.8}``.
    bed_depth : float
        Target bed depth [m] after strike-off.
    porosity_estimate : float
        Porosity used to decide how many particles to make (enough for the depth, plus 15 %).
    cc, pattern, growth, ngrowth, nfill : legacy generation controls (see the module doc).
        For clumps and agglomerates ``cc`` is the concentration of their bounding spheres
        (what placement keeps apart); ``meta["cc_solid"]`` is the solid one.
    nfill : int or None
        Deposition steps (legacy ``NFILL``); None: 1.5 times the time to fall from the top of
        the placement region with the damped acceleration g (1 - local_damping), plus
        ``settle``.
    settle : int or None
        Steps to settle after the strike-off; None: three times the time for a particle to
        fall one median diameter (about 0.3 s for 40 mm ballast).
    local_damping : float
        Cundall damping during generation (a quasi-static stage).
    seed : int
        Seeds every random choice: the same inputs give the same specimen, bit for bit.
    kind : SphereKind (default), ClumpKind, AgglomerateKind, or a table for
        `ballast.scenes.kinds.kind_from_dict` (``{type = "clump", count = 4, ...}``)
    cache, restart : str or None, bool
        Where the packed specimen is saved; with ``restart=True`` an existing file made from
        the same inputs is read instead of generating.
    dt_factor : float
        Time step as a fraction of the stability limit (0.2: about 11 steps per contact).
    gravity : float
        The vertical gravitational acceleration [m/s^2] of the deposition (legacy ``gz``);
        negative: the bed is poured down onto the region's floor.
    """
    from .kinds import kind_from_dict
    kind = kind_from_dict(kind)
    sphere = kind.name == "sphere"
    growth = float(growth)
    if not (growth >= 1.0):
        raise InputError(f"expected GROWTH >= 1, got {growth!r}", None, None, "GROWTH")
    gravity = float(gravity)
    if not (gravity < 0) or not math.isfinite(gravity):
        raise InputError(f"gravity = {gravity:g} m/s^2 does not point down to the floor: the "
                         "particles are poured onto the region's floor, which needs a negative "
                         "(downward) gravity", None, None, "gz")
    meta = dict(region=repr(region), material=material, wall_material=wall_material,
                gradation=gradation if isinstance(gradation, str) else gradation.name,
                scale=scale, legacy=legacy, bed_depth=bed_depth,
                porosity_estimate=porosity_estimate, cc=cc, pattern=pattern, growth=growth,
                ngrowth=ngrowth, growth_stages=growth_stages, nfill=nfill, settle=settle,
                local_damping=local_damping, seed=seed, contact_law=contact_law,
                dt_factor=dt_factor)
    if not sphere:          # sphere specimens keep their cache keys
        meta["kind"] = kind.to_meta()
    if gravity != -9.81:    # as do those made under the standard gravity
        meta["gravity"] = gravity
    meta["key"] = _key(meta)
    if restart and cache and os.path.exists(cache):
        sp = Specimen.load(cache, region)
        if sp.meta.get("key") == meta["key"]:
            return sp
    rng = np.random.default_rng(seed)
    lo, _ = region.bounds
    base = getattr(region, "base", region)
    # the count fills the bed: for clumps the mean volume relative to the sieve-size sphere
    solid = (1 - porosity_estimate) * base.footprint * bed_depth * 1.15 / (
        1.0 if sphere else kind.volume_factor())
    if legacy is None:
        g = get_gradation(gradation)
        mean_v = _mean_volume(g, scale, rng)
        n = max(1, int(round(solid / mean_v)))
        d = sample_diameters(g, n, rng, scale)
    else:
        D = legacy["D"]
        ip = int(legacy.get("IPATTERN", 0))
        probe = legacy_diameters(ip, D, legacy.get("DMAX/D", 1), legacy.get("DMIN/D", 1),
                                 2000, np.random.default_rng(seed + 1))
        n = max(1, int(round(solid / np.mean(math.pi / 6 * probe ** 3))))
        d = legacy_diameters(ip, D, legacy.get("DMAX/D", 1), legacy.get("DMIN/D", 1), n, rng)
    st = kind.prepare(d, rng)
    bd = kind.bounding_diameters(st)
    x = place(region, bd / growth, cc, rng, pattern)
    # placement extends the region upwards when it cannot hold the particles at cc: the walls
    # of the deposition must then reach as high, or particles bounce out over the rim (an
    # open hopper overflows)
    top = float((x[:, 2] + 0.5 * bd / growth).max()) if len(x) else 0.0
    wall_region = region.with_top(top) if top > float(region.bounds[1][2]) else region
    st = kind.place(st, x, rng, growth)
    if not sphere:
        meta["cc_solid"] = float(cc * np.sum(kind.volumes(st)) / np.sum(math.pi / 6 * bd ** 3))
    wall_material = wall_material or material
    probe = build_scene(region, material, wall_material, contact_law, gravity)
    if sphere:
        probe.add_spheres(x[:1], [0.5 * float(d.min())], "ballast")
        probe.add_spheres(x[:1] + [0, 0, 0.1], [0.5 * float(d.min())], "ballast")
    else:
        kind.add(probe, st, "ballast")
    dt = stable_dt(None, probe, dt_factor)
    g_eff = -gravity * (1 - local_damping)
    if settle is None:
        settle = int(3 * math.sqrt(2 * float(np.median(d)) / g_eff) / dt)
    if nfill is None:
        nfill = int(1.5 * math.sqrt(2 * max(float(x[:, 2].max() - lo[2]), 1e-9) / g_eff) / dt
                    ) + int(settle)
    meta["nfill_used"], meta["settle_used"] = int(nfill), int(settle)
    stages = max(1, min(int(growth_stages), int(ngrowth))) if growth > 1 else 0
    for s in range(stages):
        kind.grow(st, growth ** (1.0 / stages))
        _run_stage(wall_region, kind, st, material, wall_material, contact_law, dt_factor,
                   local_damping, int(ngrowth) // stages, seed, progress, gravity)
    kind.full_size(st)
    _run_stage(wall_region, kind, st, material, wall_material, contact_law, dt_factor,
               local_damping, int(nfill), seed, progress, gravity)
    z0 = float(lo[2])
    st = kind.select(st, kind.centroids(st)[:, 2] <= z0 + bed_depth)
    if settle:
        kind.rest(st)
        _run_stage(wall_region, kind, st, material, wall_material, contact_law, dt_factor,
                   local_damping, int(settle), seed, progress, gravity)
    x, r = kind.solid_spheres(st)
    sp = Specimen(x, r, region, float(bed_depth), 0.0, meta)
    if not sphere:
        sp.kind, sp.particles = kind, st
    d50 = sp.d50
    blo, bhi = base.bounds
    from .regions import Box
    if sphere:
        sp.meta["porosity_slab"] = porosity(x, r, base.footprint, z0, z0 + bed_depth - d50)
    else:
        # member spheres overlap (clumps) and agglomerates are counted by their envelopes
        # (the voids inside a stone are the rock's, not the bed's): point counting
        px, pr = (kind.envelopes(st) if kind.name == "agglomerate" else (x, r))
        slo = np.array([blo[0], blo[1], z0])
        shi = np.array([bhi[0], bhi[1], z0 + bed_depth - d50])
        sp.meta["porosity_slab"] = porosity_in_box(px, pr, slo, shi, seed=seed, region=base)
    ilo = np.array([blo[0] + d50, blo[1] + d50, z0 + d50])
    ihi = np.array([bhi[0] - d50, bhi[1] - d50, z0 + bed_depth - d50])
    if isinstance(base, Box) and np.all(ihi > ilo):
        px, pr = (kind.envelopes(st) if kind.name == "agglomerate" else (x, r))
        sp.porosity = porosity_in_box(px, pr, ilo, ihi, seed=seed)
        if kind.name == "agglomerate":
            sp.meta["porosity_members"] = porosity_in_box(x, r, ilo, ihi, seed=seed)
    else:
        sp.porosity = sp.meta["porosity_slab"]
    if cache:
        sp.save(cache)
    return sp


def _mean_volume(g, scale, rng):
    d = sample_diameters(g, 4000, np.random.default_rng(rng.integers(1 << 31)), scale)
    return float(np.mean(math.pi / 6 * d ** 3))


def build_scene(region, material, wall_material, contact_law="linear", gravity=-9.81):
    """An empty scene with the two materials (``ballast``, ``wall``), the region's walls and
    vertical ``gravity`` [m/s^2]."""
    import ballast
    sc = ballast.Scene(gravity=(0, 0, gravity), contact_law=contact_law)
    sc.add_material("ballast", **material)
    sc.add_material("wall", **wall_material)
    region.add_walls(sc, "wall")
    return sc


def stable_dt(sim_cls, scene, dt_factor):
    """``dt_factor`` of the stability limit [s] (at least the rule's step)."""
    from ..timestep import time_step
    ts = time_step(scene)
    return max(ts.dt, float(dt_factor) * ts.dt_crit)


def _run_stage(region, kind, state, material, wall_material, law, dt_factor, damping, steps,
               seed, progress, gravity=-9.81):
    """Rebuild the scene from ``state``, run ``steps`` and read the state back."""
    import ballast
    sc = build_scene(region, material, wall_material, law, gravity)
    handle = kind.add(sc, state, "ballast")
    sim = ballast.Simulation(sc, seed=seed, dt=stable_dt(ballast.Simulation, sc, dt_factor),
                             local_damping=damping, progress=progress)
    if steps:
        sim.run(steps=steps)
    kind.read(sim, state, handle)


_LEGACY_KEYS = {"restart": "restart", "pattern": "pattern", "NFILL": "nfill",
                "NGROWTH": "ngrowth", "GROWTH": "growth", "cc": "cc"}


def generate_kwargs_from_legacy(legacy):
    """Keyword arguments of `generate` from a legacy parameter file's keys (``scene.legacy``
    of `Scene.from_legacy`): restart, pattern, NFILL, NGROWTH, GROWTH, cc, and the sizes
    IPATTERN, D, DMAX/D, DMIN/D.

    >>> generate_kwargs_from_legacy({"cc": 0.3, "IPATTERN": 1, "D": 0.04, "DMAX/D": 1.25,
    ...                              "DMIN/D": 0.75, "GROWTH": 1.02, "NGROWTH": 10000})
    {'ngrowth': 10000, 'growth': 1.02, 'cc': 0.3, 'legacy': {'IPATTERN': 1, 'D': 0.04, 'DMAX/D': 1.25, 'DMIN/D': 0.75}}
    """
    out = {new: legacy[old] for old, new in _LEGACY_KEYS.items() if old in legacy}
    sizes = {k: legacy[k] for k in ("IPATTERN", "D", "DMAX/D", "DMIN/D") if k in legacy}
    if sizes:
        if "D" not in sizes:
            raise InputError("the legacy sizes need D [m]", None, None, "D")
        out["legacy"] = sizes
    return out
