"""Particle kinds a specimen is made of: spheres, rigid clumps and bonded agglomerates.

A kind turns sieve sizes d [m] (drawn from a gradation, `ballast.scenes.gradation`) into
particles and carries their state (a dict of arrays) through the stages of
`ballast.scenes.specimen.generate`:

* ``prepare(d, rng)``: per-particle choices that do not depend on position (template, scale,
  the stone's packing and bond strengths);
* ``bounding_diameters(state)`` (N,) [m]: what placement keeps apart;
* ``place(state, centers, rng, shrink)``: positions and random orientations, sizes / shrink;
* ``add(scene, state, material)``: the particles into a `ballast.Scene` (returns a handle);
* ``read(sim, state, handle)``: the state after a stage;
* ``grow(state, factor)``: growth by a factor, scaling each particle about its centroid;
* ``select(state, keep)``: the particles kept by the strike-off;
* ``centroids(state)`` (N, 3) [m], ``solid_spheres(state)``: centres, radii [m] of the solid
  used for the porosity.

Kinds:

* `SphereKind`: one sphere of diameter d.
* `ClumpKind(templates, size_measure)`: rigid clumps of shape-library templates
  (`ballast.shapes`), one drawn at random per stone, scaled so that its ``size_measure``
  equals the sieve size d (default ``"intermediate"``: the extent along the middle principal
  axis, Zingg's I; a square-hole sieve retains a stone by its two smaller dimensions, and
  its aperture is usually taken as the I dimension). Growth scales the template (member
  centres about the centroid, and radii). Orientations are uniform on SO(3).
* `AgglomerateKind(spheres_per_stone, ...)`: bonded stones of `ballast.agglomerate` (spheres
  packed in a sphere of diameter d, parallel bonds with the `ballast.crushing` calibrated
  default strengths); growth scales the member positions about the stone's centroid and the
  radii, and re-creates the intact bonds at the new size (broken ones stay broken).

Example
-------
>>> from ballast.scenes.kinds import SphereKind
>>> import numpy as np
>>> SphereKind().bounding_diameters({"size": np.array([0.04])}).tolist()
[0.04]
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import InputError


def random_quaternions(rng, n):
    """``n`` unit quaternions (w, x, y, z) uniform on SO(3) (Shoemake's method)."""
    u = rng.random((n, 3))
    a, b = np.sqrt(1 - u[:, 0]), np.sqrt(u[:, 0])
    t1, t2 = 2 * np.pi * u[:, 1], 2 * np.pi * u[:, 2]
    return np.c_[b * np.cos(t2), a * np.sin(t1), a * np.cos(t1), b * np.sin(t2)]


def _conj(q):
    return np.array([q[0], -q[1], -q[2], -q[3]])


def _take(state, keep, per_particle):
    return {k: (v[keep] if k in per_particle else v) for k, v in state.items()}


# ----------------------------------------------------------------------------- spheres
class SphereKind:
    """Plain spheres (the default)."""

    name = "sphere"

    def to_meta(self):
        return {"type": "sphere"}

    def prepare(self, d, rng):
        return {"size": np.asarray(d, float)}

    def bounding_diameters(self, state):
        return state["size"]

    def place(self, state, centers, rng, shrink):
        state.update(x=np.asarray(centers, float), r=0.5 * state["size"] / shrink,
                     v=np.zeros((len(centers), 3)))
        return state

    def add(self, scene, state, material):
        return scene.add_spheres(state["x"], state["r"], material, velocities=state["v"])

    def read(self, sim, state, handle):
        state["x"] = np.array(sim.spheres.position)
        state["v"] = np.array(sim.spheres.velocity)

    def grow(self, state, factor):
        state["r"] = state["r"] * factor

    def full_size(self, state):
        state["r"] = 0.5 * state["size"]

    def select(self, state, keep):
        return _take(state, keep, ("size", "x", "r", "v"))

    def centroids(self, state):
        return state["x"]

    def solid_spheres(self, state):
        return state["x"], state["r"]

    def rest(self, state):
        state["v"] = np.zeros_like(state["v"])


# ----------------------------------------------------------------------------- clumps
class ClumpKind:
    """Rigid clumps: a library of `ballast.ClumpTemplate` shapes, one drawn uniformly per
    stone, scaled so that ``size_measure`` equals the stone's sieve size d [m].

    ``size_measure``: ``"intermediate"`` (extent along the middle principal axis of inertia,
    Zingg's I, the default), ``"equivalent"`` (diameter of the sphere of the clump's volume)
    or ``"bounding"`` (diameter of the smallest centroid-centred sphere holding it).
    """

    name = "clump"
    SIZE_MEASURES = ("intermediate", "equivalent", "bounding")

    def __init__(self, templates, size_measure="intermediate"):
        from ..clumps import ClumpTemplate
        if isinstance(templates, ClumpTemplate):
            templates = [templates]
        templates = list(templates)
        if not templates or not all(isinstance(t, ClumpTemplate) for t in templates):
            raise InputError("a clump kind needs one or more ballast.ClumpTemplate", None,
                             None, "templates")
        if size_measure not in self.SIZE_MEASURES:
            raise InputError(f"unknown size_measure {size_measure!r} (expected one of "
                             f"{', '.join(self.SIZE_MEASURES)})", None, None, "size_measure")
        self.size_measure = size_measure
        self.templates = templates
        self._base = []
        for t in templates:
            vol, cen, J = t.geometry()
            local = t.centers - cen
            _, A = np.linalg.eigh(J)
            proj = local @ A
            ext = (proj + t.radii[:, None]).max(axis=0) - (proj - t.radii[:, None]).min(axis=0)
            reach = float(np.max(np.linalg.norm(local, axis=1) + t.radii))
            measure = {"intermediate": float(np.sort(ext)[1]),
                       "equivalent": (6 * vol / math.pi) ** (1 / 3),
                       "bounding": 2 * reach}[size_measure]
            self._base.append(dict(local=local, radii=t.radii.copy(), vol=vol, J=J,
                                   reach=reach, measure=measure, res=t.resolution))
        import hashlib
        h = hashlib.sha256()
        for t in templates:
            h.update(np.ascontiguousarray(t.centers).tobytes())
            h.update(np.ascontiguousarray(t.radii).tobytes())
        self.meta = {"type": "clump", "size_measure": size_measure,
                     "n_templates": len(templates), "templates_sha": h.hexdigest()[:16]}

    @classmethod
    def from_library(cls, count=4, n_spheres=8, elongation=0.7, flatness=0.7, seed=0,
                     spread=0.1, min_radius_ratio=0.3, size_measure="intermediate"):
        """Templates from `ballast.shapes.stone_library` (unit size; each stone is scaled to
        its sieve size)."""
        from .. import shapes
        lib = shapes.stone_library(int(count), int(n_spheres), elongation, flatness, size=1.0,
                                   seed=int(seed), spread=spread,
                                   min_radius_ratio=min_radius_ratio)
        k = cls(lib, size_measure)
        k.meta.update(library=dict(count=int(count), n_spheres=int(n_spheres),
                                   elongation=elongation, flatness=flatness, seed=int(seed),
                                   spread=spread, min_radius_ratio=min_radius_ratio))
        return k

    def to_meta(self):
        return dict(self.meta)

    def arrays(self):
        """The library as arrays (for a saved specimen): member centres, radii, start."""
        n = [len(t) for t in self.templates]
        return {"lib_centers": np.vstack([t.centers for t in self.templates]),
                "lib_radii": np.concatenate([t.radii for t in self.templates]),
                "lib_start": np.r_[0, np.cumsum(n)].astype(np.int64)}

    @classmethod
    def from_arrays(cls, a, size_measure):
        from ..clumps import ClumpTemplate
        s = a["lib_start"]
        return cls([ClumpTemplate(a["lib_centers"][s[k]:s[k + 1]], a["lib_radii"][s[k]:s[k + 1]])
                    for k in range(len(s) - 1)], size_measure)

    def scaled(self, t, s):
        """Template ``t`` scaled by ``s``, centred on its centroid. Its volume, centroid and
        inertia are the base template's times s^3, 0, s^5: the grid of the integration
        (spacing min(radius)/resolution) scales with the template, so this is what the grid
        would give, without integrating once per stone."""
        from ..clumps import ClumpTemplate
        b = self._base[t]
        tpl = ClumpTemplate(b["local"] * s, b["radii"] * s, resolution=b["res"])
        tpl._cache[(b["res"], (0.5, 0.5, 0.5))] = (b["vol"] * s ** 3, np.zeros(3),
                                                   b["J"] * s ** 5)
        return tpl

    def prepare(self, d, rng):
        d = np.asarray(d, float)
        t = rng.integers(len(self.templates), size=len(d))
        m = np.array([self._base[k]["measure"] for k in t])
        return {"size": d, "template": t.astype(np.int64), "scale_full": d / m}

    def bounding_diameters(self, state):
        reach = np.array([self._base[k]["reach"] for k in state["template"]])
        return 2 * reach * state["scale_full"]

    def place(self, state, centers, rng, shrink):
        n = len(centers)
        state.update(x=np.asarray(centers, float), q=random_quaternions(rng, n),
                     scale=state["scale_full"] / shrink, v=np.zeros((n, 3)), w=np.zeros((n, 3)))
        return state

    def add(self, scene, state, material):
        tpls = []
        for k in range(len(state["size"])):
            tpl = self.scaled(int(state["template"][k]), float(state["scale"][k]))
            scene.add_clump(tpl, center=state["x"][k], orientation=state["q"][k],
                            material=material, velocity=state["v"][k],
                            angular_velocity=state["w"][k])
            tpls.append(tpl)
        return tpls

    def read(self, sim, state, handle):
        from ..clumps import quat_mul
        b = sim.bodies
        state["x"] = np.array(b.position)
        state["v"] = np.array(b.velocity)
        state["w"] = np.array(b.angular_velocity)
        qb = np.array(b.orientation)
        q = np.empty_like(qb)
        sc = sim.scene
        for k, tpl in enumerate(handle):
            # the core turns the principal frame; the template frame is qb * conj(qa)
            rho = sc.materials[sc.clumps[k]["material"]].density
            qa = tpl.body_frame(rho)[3]
            qk = quat_mul(qb[k], _conj(qa))
            q[k] = qk / np.linalg.norm(qk)
        state["q"] = q

    def grow(self, state, factor):
        state["scale"] = state["scale"] * factor

    def full_size(self, state):
        state["scale"] = state["scale_full"].copy()

    def volume_factor(self):
        """Mean clump volume over the library, relative to the sphere of diameter d."""
        return float(np.mean([b["vol"] / (math.pi / 6 * b["measure"] ** 3)
                              for b in self._base]))

    def volumes(self, state):
        """Solid volume [m^3] of each clump at its current scale."""
        return np.array([self._base[t]["vol"] for t in state["template"]]) * state["scale"] ** 3

    def select(self, state, keep):
        return _take(state, keep, ("size", "template", "scale_full", "x", "q", "scale", "v",
                                   "w"))

    def centroids(self, state):
        return state["x"]

    def solid_spheres(self, state):
        from ..clumps import quat_to_matrix
        xs, rs = [], []
        R = quat_to_matrix(state["q"])
        for k in range(len(state["size"])):
            b = self._base[int(state["template"][k])]
            s = float(state["scale"][k])
            xs.append(state["x"][k] + (b["local"] * s) @ R[k].T)
            rs.append(b["radii"] * s)
        if not xs:
            return np.zeros((0, 3)), np.zeros(0)
        return np.vstack(xs), np.concatenate(rs)

    def rest(self, state):
        state["v"] = np.zeros_like(state["v"])
        state["w"] = np.zeros_like(state["w"])


# ----------------------------------------------------------------------------- agglomerates
class AgglomerateKind:
    """Bonded agglomerates (`ballast.agglomerate`): each stone of sieve size d is a packing
    of about ``spheres_per_stone`` spheres (radii uniform in [rmin_ratio, 1] r0, solid
    ``fraction`` of the sphere of diameter d) joined by parallel bonds.

    ``bond``: keyword arguments of `Scene.add_bond` for the stones' bonds
    (``radius_multiplier``, ``bond_modulus`` [Pa], ``kn_over_ks``), plus ``tensile_strength``
    and ``shear_strength`` [Pa] (default: ``ballast.crushing.stone_bond_strength(d)``, the
    calibrated mean of a stone of size d) and ``strength_scatter`` (default
    ``("weibull", ballast.crushing.M_BOND)``) and ``model``: ``"parallel"`` (default) or
    ``"contact"`` (strengths and bond modulus over the disc pi Rb^2,
    `ballast.bonds.contact_bond_from_stress`, as `ballast.agglomerate.add_agglomerate` makes a
    legacy contact bond). Without ``bond_modulus`` parallel bonds take the spheres' Young's
    modulus and contact bonds the pair's contact stiffness.
    """

    name = "agglomerate"
    BOND_KEYS = ("radius_multiplier", "bond_modulus", "kn_over_ks", "tensile_strength",
                 "shear_strength", "strength_scatter", "model")

    def __init__(self, spheres_per_stone=20, rmin_ratio=0.6, fraction=0.55, bond=None,
                 gap_tolerance=0.1):
        n = int(spheres_per_stone)
        if n < 2 or n != spheres_per_stone:
            raise InputError(f"expected an integer spheres_per_stone >= 2, got "
                             f"{spheres_per_stone!r}", None, None, "spheres_per_stone")
        if not (0 < rmin_ratio <= 1):
            raise InputError(f"expected 0 < rmin_ratio <= 1, got {rmin_ratio!r}", None, None,
                             "rmin_ratio")
        bond = dict(bond or {})
        bad = sorted(set(bond) - set(self.BOND_KEYS))
        if bad:
            raise InputError(f"unknown bond keys {bad} (expected {', '.join(self.BOND_KEYS)})",
                             None, None, "bond")
        model = bond.pop("model", "parallel")
        if model not in ("parallel", "contact"):
            raise InputError(f"expected bond model 'parallel' or 'contact' for an agglomerate "
                             f"specimen, got {model!r}", None, None, "model")
        if "strength_scatter" in bond and bond["strength_scatter"] is not None:
            bond["strength_scatter"] = tuple(bond["strength_scatter"])
        self.spheres_per_stone = n
        self.rmin_ratio = float(rmin_ratio)
        self.fraction = float(fraction)
        self.gap_tolerance = float(gap_tolerance)
        self.bond = bond
        self.model = model
        self.meta = {"type": "agglomerate", "spheres_per_stone": n,
                     "rmin_ratio": self.rmin_ratio, "fraction": self.fraction,
                     "gap_tolerance": self.gap_tolerance,
                     "bond": {k: (list(v) if isinstance(v, tuple) else v)
                              for k, v in bond.items()}}
        if model != "parallel":     # parallel-bond specimens keep their cache keys
            self.meta["bond"]["model"] = model

    def to_meta(self):
        return dict(self.meta)

    def r0(self, d):
        """Largest sphere radius [m] of a stone of size d [m] (mean r^3 of U(a, 1) r0 is
        (1 - a^4) / (4 (1 - a)) r0^3, or r0^3 for a = 1)."""
        a = self.rmin_ratio
        m3 = 1.0 if a == 1 else (1 - a ** 4) / (4 * (1 - a))
        return (self.fraction * (0.5 * d) ** 3 / self.spheres_per_stone / m3) ** (1 / 3)

    def prepare(self, d, rng):
        from .. import crushing as bc
        from ..agglomerate import SphereShape, build_stone
        from ..bonds import scatter
        d = np.asarray(d, float)
        seeds = rng.integers(1 << 31, size=len(d))
        loc, rad, own, pairs, st, ss = [], [], [], [], [], []
        m = 0
        dist, spread = self.bond.get("strength_scatter", ("weibull", bc.M_BOND)) or (None, 0.0)
        for k, (dk, sk) in enumerate(zip(d, seeds)):
            r0 = self.r0(dk)
            stone = build_stone(SphereShape(0.5 * dk), rmin=self.rmin_ratio * r0, rmax=r0,
                                seed=int(sk), fraction=self.fraction,
                                gap_tolerance=self.gap_tolerance)
            stone = _largest_bonded_part(stone)
            brng = np.random.default_rng(int(sk))
            mean_t = self.bond.get("tensile_strength", bc.stone_bond_strength(dk))
            mean_s = self.bond.get("shear_strength", mean_t)
            st.append(scatter(mean_t, stone.n_bonds, brng, dist, spread))
            ss.append(scatter(mean_s, stone.n_bonds, brng, dist, spread))
            loc.append(stone.centers)
            rad.append(stone.radii)
            own.append(np.full(stone.n_spheres, k, np.int64))
            pairs.append(stone.pairs + m)
            m += stone.n_spheres
        cat = (lambda a, shape: np.concatenate(a) if a else np.zeros(shape))
        return {"size": d, "seed": seeds.astype(np.int64), "local": cat(loc, (0, 3)),
                "r_full": cat(rad, (0,)), "owner": cat(own, (0,)).astype(np.int64),
                "pairs": cat(pairs, (0, 2)).astype(np.int64), "st": cat(st, (0,)),
                "ss": cat(ss, (0,)), "intact": np.ones(sum(len(p) for p in pairs), bool)}

    def bounding_diameters(self, state):
        return state["size"]

    def place(self, state, centers, rng, shrink):
        from ..clumps import quat_to_matrix
        q = random_quaternions(rng, len(centers))
        R = quat_to_matrix(q)
        own = state["owner"]
        rel = np.einsum("mij,mj->mi", R[own], state["local"]) / shrink
        m = len(own)
        state.update(x=np.asarray(centers, float)[own] + rel, r=state["r_full"] / shrink,
                     v=np.zeros((m, 3)), w=np.zeros((m, 3)), q0=q)
        return state

    def add(self, scene, state, material):
        start = scene.n_spheres
        idx = scene.add_spheres(state["x"], state["r"], material, velocities=state["v"],
                                angular_velocities=state["w"])
        base = scene.n_agglomerates
        own = state["owner"]
        for k in range(len(state["size"])):
            scene.set_agglomerate(idx[own == k], base + k)
        kw = {k: v for k, v in self.bond.items() if k in ("radius_multiplier", "bond_modulus",
                                                          "kn_over_ks")}
        live = np.flatnonzero(state["intact"])
        if self.model == "contact":
            # strengths [Pa] and bond modulus over pi Rb^2, as add_agglomerate turns the
            # legacy BSTRENGTH and RPBN into a contact bond
            from ..bonds import contact_bond_from_stress
            p = state["pairs"][live]
            ri, rj = state["r"][p[:, 0]], state["r"][p[:, 1]]
            lam = kw.get("radius_multiplier", 1.0)
            ft, kn = contact_bond_from_stress(state["st"][live], ri, rj, lam,
                                              kw.get("bond_modulus"))
            fs = contact_bond_from_stress(state["ss"][live], ri, rj, lam)[0]
            for k, (i, j) in enumerate(p):
                scene.add_bond(int(start + i), int(start + j), model="contact",
                               radius_multiplier=lam,
                               normal_stiffness=None if kn is None else float(kn[k]),
                               kn_over_ks=kw.get("kn_over_ks"),
                               tensile_strength=float(ft[k]), shear_strength=float(fs[k]))
            return live
        for b in live:
            i, j = state["pairs"][b]
            scene.add_bond(int(start + i), int(start + j), model="parallel",
                           tensile_strength=float(state["st"][b]),
                           shear_strength=float(state["ss"][b]), **kw)
        return live

    def read(self, sim, state, handle):
        n = len(state["r"])
        state["x"] = np.array(sim.spheres.position)[:n]
        state["v"] = np.array(sim.spheres.velocity)[:n]
        state["w"] = np.array(sim.spheres.angular_velocity)[:n]
        ok = np.asarray(sim.bonds.intact, bool)
        intact = state["intact"].copy()
        intact[handle] = ok[:len(handle)]
        state["intact"] = intact

    def centroids(self, state):
        own, r = state["owner"], state["r"]
        w = r ** 3
        n = len(state["size"])
        c = np.zeros((n, 3))
        np.add.at(c, own, state["x"] * w[:, None])
        return c / np.bincount(own, weights=w, minlength=n)[:, None]

    def grow(self, state, factor):
        c = self.centroids(state)[state["owner"]]
        state["x"] = c + (state["x"] - c) * factor
        state["r"] = state["r"] * factor

    def full_size(self, state):
        ratio = (state["r_full"] / state["r"])
        per = np.ones(len(state["size"]))
        per[state["owner"]] = ratio          # the same ratio for every member of a stone
        c = self.centroids(state)[state["owner"]]
        state["x"] = c + (state["x"] - c) * per[state["owner"]][:, None]
        state["r"] = state["r_full"].copy()

    def volume_factor(self):
        return 1.0              # counted by their envelopes (spheres of diameter d)

    def volumes(self, state):
        return 4 / 3 * math.pi * self.envelopes(state)[1] ** 3

    def select(self, state, keep):
        keep = np.asarray(keep, bool)
        new = np.cumsum(keep) - 1
        mk = keep[state["owner"]]
        mold = np.flatnonzero(mk)
        mnew = -np.ones(len(mk), np.int64)
        mnew[mold] = np.arange(len(mold))
        bk = mk[state["pairs"][:, 0]] & mk[state["pairs"][:, 1]]
        out = {k: state[k][keep] for k in ("size", "seed", "q0")}
        out.update({k: state[k][mk] for k in ("local", "r_full", "x", "r", "v", "w")})
        out["owner"] = new[state["owner"][mk]]
        out["pairs"] = mnew[state["pairs"][bk]]
        out.update({k: state[k][bk] for k in ("st", "ss", "intact")})
        return out

    def solid_spheres(self, state):
        return state["x"], state["r"]

    def envelopes(self, state):
        """Stone centroids (N, 3) [m] and envelope radii (N,) [m] (half the current size)."""
        n = len(state["size"])
        scale = np.ones(n)
        if len(state["r"]):
            scale = (np.bincount(state["owner"], weights=state["r"], minlength=n)
                     / np.maximum(np.bincount(state["owner"], weights=state["r_full"],
                                              minlength=n), 1e-300))
        return self.centroids(state), 0.5 * state["size"] * scale

    def rest(self, state):
        state["v"] = np.zeros_like(state["v"])
        state["w"] = np.zeros_like(state["w"])


def _largest_bonded_part(stone):
    """The stone without members that no chain of bonds joins to its largest bonded part (a
    loose member would fall out of the stone; coarse stones of ~10 spheres have some)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    n = stone.n_spheres
    p = stone.pairs
    g = coo_matrix((np.ones(len(p)), (p[:, 0], p[:, 1])), shape=(n, n))
    nc, lab = connected_components(g, directed=False)
    if nc == 1:
        return stone
    keep = lab == np.argmax(np.bincount(lab))
    new = -np.ones(n, np.int64)
    new[keep] = np.arange(int(keep.sum()))
    pk = keep[p[:, 0]] & keep[p[:, 1]]
    from ..agglomerate import Stone
    r = stone.radii[keep]
    return Stone(stone.centers[keep], r, new[p[pk]], stone.shape,
                 float(np.sum(4 / 3 * math.pi * r ** 3)) / stone.shape.volume)


def kind_from_dict(d):
    """A kind from a study/specimen table: ``{type = "sphere"}``,
    ``{type = "clump", count, n_spheres, elongation, flatness, seed, spread, min_radius_ratio,
    size_measure}`` or ``{type = "agglomerate", spheres_per_stone, rmin_ratio, fraction,
    bond = {...}}``."""
    if d is None:
        return SphereKind()
    if isinstance(d, (SphereKind, ClumpKind, AgglomerateKind)):
        return d
    if isinstance(d, str):
        d = {"type": d}
    if not isinstance(d, dict):
        raise InputError(f"expected a kind table, got {d!r}", None, None, "kind")
    d = dict(d)
    t = d.pop("type", "sphere")
    allowed = {"sphere": (), "clump": ("count", "n_spheres", "elongation", "flatness", "seed",
                                       "spread", "min_radius_ratio", "size_measure"),
               "agglomerate": ("spheres_per_stone", "rmin_ratio", "fraction", "bond",
                               "gap_tolerance")}
    if t not in allowed:
        raise InputError(f"unknown particle kind {t!r} (expected sphere, clump or "
                         "agglomerate)", None, None, "kind.type")
    bad = sorted(set(d) - set(allowed[t]))
    if bad:
        raise InputError(f"unknown keys {bad} for kind {t!r} (expected "
                         f"{', '.join(allowed[t]) or 'none'})", None, None, "kind")
    if t == "sphere":
        return SphereKind()
    if t == "clump":
        return ClumpKind.from_library(**d)
    return AgglomerateKind(**d)
