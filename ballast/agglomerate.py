"""Agglomerates: breakable stones made of bonded spheres packed densely inside a shape.

A stone is built in its own frame (shape centred on the origin) by

1. drawing polydisperse radii uniformly in ``[rmin, rmax]`` until their volume is
   ``fraction`` of the shape's;
2. placing the spheres at random inside the shape and *growing* them from half size to full
   size while overlaps are relaxed (each overlapping pair pushed apart by half its overlap, each
   sphere pushed back inside the shape), then relaxing at full size;
3. removing what overlap is left by shrinking the spheres concerned (so the stone starts
   without locked-in contact forces), and
4. bonding every pair whose gap is at most ``gap_tolerance`` times the smaller radius.

Shapes: `SphereShape`, `BoxShape`, `CylinderShape` and `MeshShape` (any closed triangle mesh,
e.g. a polyhedron of the clump shape library). `add_agglomerate` places a stone into a scene
(position, orientation quaternion w, x, y, z), bonds it and gives it an agglomerate id.

Example
-------
>>> import ballast
>>> from ballast.agglomerate import SphereShape, build_stone, add_agglomerate
>>> stone = build_stone(SphereShape(0.02), rmin=0.003, rmax=0.005, seed=1)
>>> stone.n_spheres > 20 and stone.n_bonds > stone.n_spheres
True
>>> scene = ballast.Scene(gravity=(0, 0, 0))
>>> _ = scene.add_material("rock", density=2650.0, youngs_modulus=1e9)
>>> add_agglomerate(scene, stone, center=(0, 0, 0.1), material="rock",
...                 tensile_strength=5e6, shear_strength=5e6, seed=1)
0
>>> scene.n_bonds == stone.n_bonds
True
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .bonds import scatter
from .errors import InputError


# ---------------------------------------------------------------------------- shapes
class SphereShape:
    """Ball of radius [m] centred on the origin."""

    def __init__(self, radius):
        self.radius = float(radius)
        if not self.radius > 0:
            raise InputError(f"expected a positive radius [m], got {radius!r}", None, None,
                             "radius")

    @property
    def volume(self):
        return 4.0 / 3.0 * math.pi * self.radius ** 3

    @property
    def half_extent(self):
        return np.full(3, self.radius)

    def contains(self, x, r):
        return np.linalg.norm(x, axis=1) <= self.radius - r

    def project(self, x, r):
        """Move the spheres (centres x, radii r) inside the shape."""
        d = np.linalg.norm(x, axis=1)
        lim = np.maximum(self.radius - r, 0.0)
        out = d > lim
        x[out] *= (lim[out] / np.maximum(d[out], 1e-300))[:, None]
        return x


class BoxShape:
    """Box of edge lengths ``size`` (3,) [m] centred on the origin."""

    def __init__(self, size):
        self.size = np.broadcast_to(np.asarray(size, float), (3,)).copy()
        if not np.all(self.size > 0):
            raise InputError(f"expected positive edge lengths [m], got {size!r}", None, None,
                             "size")

    @property
    def volume(self):
        return float(np.prod(self.size))

    @property
    def half_extent(self):
        return self.size / 2

    def contains(self, x, r):
        return np.all(np.abs(x) <= self.size / 2 - r[:, None], axis=1)

    def project(self, x, r):
        h = np.maximum(self.size / 2 - r[:, None], 0.0)
        return np.clip(x, -h, h)


class CylinderShape:
    """Cylinder of ``radius`` and ``height`` [m] along z, centred on the origin."""

    def __init__(self, radius, height):
        self.radius, self.height = float(radius), float(height)
        if not (self.radius > 0 and self.height > 0):
            raise InputError("expected a positive radius and height [m]", None, None, "radius")

    @property
    def volume(self):
        return math.pi * self.radius ** 2 * self.height

    @property
    def half_extent(self):
        return np.array([self.radius, self.radius, self.height / 2])

    def contains(self, x, r):
        return ((np.hypot(x[:, 0], x[:, 1]) <= self.radius - r)
                & (np.abs(x[:, 2]) <= self.height / 2 - r))

    def project(self, x, r):
        d = np.hypot(x[:, 0], x[:, 1])
        lim = np.maximum(self.radius - r, 0.0)
        out = d > lim
        x[out, :2] *= (lim[out] / np.maximum(d[out], 1e-300))[:, None]
        h = np.maximum(self.height / 2 - r, 0.0)
        x[:, 2] = np.clip(x[:, 2], -h, h)
        return x


def _closest_on_triangles(p, a, b, c):
    """Closest points q (P, T, 3) on triangles (T, 3) to points p (P, 3) (Ericson 5.1.5)."""
    p = p[:, None, :]
    ab, ac = b - a, c - a
    ap = p - a
    d1, d2 = np.sum(ab * ap, -1), np.sum(ac * ap, -1)
    bp = p - b
    d3, d4 = np.sum(ab * bp, -1), np.sum(ac * bp, -1)
    cp = p - c
    d5, d6 = np.sum(ab * cp, -1), np.sum(ac * cp, -1)
    vc = d1 * d4 - d3 * d2
    vb = d5 * d2 - d1 * d6
    va = d3 * d6 - d5 * d4
    with np.errstate(divide="ignore", invalid="ignore"):
        den = 1.0 / (va + vb + vc)
        v = vb * den
        w = vc * den
        q = a + ab * v[..., None] + ac * w[..., None]           # face
        t = d2 / (d2 - d6)
        m = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        q = np.where(m[..., None], a + t[..., None] * ac, q)
        t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        m = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)
        q = np.where(m[..., None], b + t[..., None] * (c - b), q)
        t = d1 / (d1 - d3)
        m = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        q = np.where(m[..., None], a + t[..., None] * ab, q)
    q = np.where(((d6 >= 0) & (d5 <= d6))[..., None], c, q)
    q = np.where(((d3 >= 0) & (d4 <= d3))[..., None], b, q)
    q = np.where(((d1 <= 0) & (d2 <= 0))[..., None], a, q)
    return q


class MeshShape:
    """The solid bounded by a closed triangle mesh (vertices (V, 3) [m], triangles (T, 3)),
    shifted so that its centroid is the origin. Inside: generalised winding number > 1/2."""

    def __init__(self, vertices, triangles):
        from .scene import validate_mesh
        v, t = validate_mesh(vertices, triangles, name="shape")
        a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
        vol6 = np.einsum("ij,ij->i", a, np.cross(b, c))
        vol = vol6.sum() / 6.0
        if not abs(vol) > 0:
            raise InputError("the shape mesh encloses no volume (is it closed and consistently oriented?)", None, None,
                             "triangles")
        if vol < 0:                      # inward normals: flip the winding
            t = t[:, ::-1]
            vol = -vol
            a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
            vol6 = -vol6
        centroid = (vol6[:, None] * (a + b + c)).sum(0) / (24.0 * vol)
        self.vertices = v - centroid
        self.triangles = t
        self._vol = float(vol)
        self._abc = [self.vertices[t[:, k]] for k in range(3)]
        c0 = self._closest(np.zeros((1, 3)))[0]
        self._r_in = float(np.linalg.norm(c0)) if self.winding(np.zeros((1, 3)))[0] > 0.5 \
            else 0.0
        # a closed mesh has an integer winding number everywhere off its surface
        probe = np.vstack([np.zeros(3), 0.5 * self.vertices[:8]])
        w = self.winding(probe)
        if np.max(np.abs(w - np.round(w))) > 1e-6:
            raise InputError(f"the shape mesh is not closed (winding numbers {np.round(w, 3)} "
                             "where a closed surface gives integers)", None, None, "triangles")

    @property
    def volume(self):
        return self._vol

    @property
    def half_extent(self):
        return np.abs(self.vertices).max(axis=0)

    def winding(self, x):
        """Generalised winding number of points x (P, 3): 1 inside, 0 outside."""
        out = np.zeros(len(x))
        a0, b0, c0 = self._abc
        for s in range(0, len(x), 1024):
            p = x[s:s + 1024, None, :]
            a, b, c = a0 - p, b0 - p, c0 - p
            la, lb, lc = (np.linalg.norm(a, axis=-1), np.linalg.norm(b, axis=-1),
                          np.linalg.norm(c, axis=-1))
            num = np.einsum("ptk,ptk->pt", a, np.cross(b, c))
            den = (la * lb * lc + np.einsum("ptk,ptk->pt", a, b) * lc
                   + np.einsum("ptk,ptk->pt", b, c) * la + np.einsum("ptk,ptk->pt", c, a) * lb)
            out[s:s + 1024] = np.arctan2(num, den).sum(axis=1) / (2 * math.pi)
        return out

    def _closest(self, x):
        q = np.empty_like(x)
        for s in range(0, len(x), 1024):
            qq = _closest_on_triangles(x[s:s + 1024], *self._abc)
            d2 = np.sum((qq - x[s:s + 1024, None, :]) ** 2, -1)
            k = np.argmin(d2, axis=1)
            q[s:s + 1024] = qq[np.arange(len(k)), k]
        return q

    def contains(self, x, r):
        out = np.linalg.norm(x, axis=1) + r <= self._r_in
        k = np.flatnonzero(~out)
        if len(k):
            d = np.linalg.norm(self._closest(x[k]) - x[k], axis=1)
            out[k] = (self.winding(x[k]) > 0.5) & (d >= r[k])
        return out

    def project(self, x, r):
        """Move spheres inside: onto the closest surface point plus r along the inward
        direction; repeated for the few that then cross another face (corners)."""
        # a ball around the centroid that touches no face is inside (the centroid is inside):
        # spheres within it need no test
        idx = np.flatnonzero(np.linalg.norm(x, axis=1) + r > self._r_in)
        for _ in range(6):
            xs = x[idx]
            inside = self.winding(xs) > 0.5
            q = self._closest(xs)
            dv = xs - q
            d = np.linalg.norm(dv, axis=1)
            bad = ~inside | (d < r[idx] * (1 - 1e-9))
            if not bad.any():
                break
            inward = np.where(inside[:, None], dv, -dv) / np.maximum(d, 1e-300)[:, None]
            x[idx[bad]] = q[bad] + r[idx[bad], None] * inward[bad]
            idx = idx[bad]
        return x


# ---------------------------------------------------------------------------- packing
@dataclass
class Stone:
    """A packed, bonded stone in its own frame: centres (N, 3) [m], radii (N,) [m], bonded
    pairs (B, 2), the shape, and the packing's solid fraction."""

    centers: np.ndarray
    radii: np.ndarray
    pairs: np.ndarray
    shape: object
    fraction: float

    @property
    def n_spheres(self):
        return len(self.radii)

    @property
    def n_bonds(self):
        return len(self.pairs)

    @property
    def size(self):
        """Equivalent diameter [m]: that of the sphere of the shape's volume."""
        return (6.0 * self.shape.volume / math.pi) ** (1.0 / 3.0)


def _relax(x, r, shape, iters, tol):
    """Jacobi relaxation of overlaps, each pair pushed apart by half its overlap."""
    rmax = r.max()
    for _ in range(iters):
        tree = cKDTree(x)
        pairs = tree.query_pairs(2 * rmax, output_type="ndarray")
        if len(pairs) == 0:
            return x, 0.0
        i, j = pairs[:, 0], pairs[:, 1]
        d = x[j] - x[i]
        dist = np.linalg.norm(d, axis=1)
        ov = r[i] + r[j] - dist
        m = ov > 0
        worst = float(np.max(ov / np.minimum(r[i], r[j]), initial=0.0))
        if worst <= tol:
            return x, worst
        i, j, d, dist, ov = i[m], j[m], d[m], dist[m], ov[m]
        n = d / np.maximum(dist, 1e-300)[:, None]
        move = np.zeros_like(x)
        np.add.at(move, i, -0.5 * ov[:, None] * n)
        np.add.at(move, j, 0.5 * ov[:, None] * n)
        x = shape.project(x + move, r)
    return x, worst


def pack_spheres(shape, rmin, rmax, seed=1, fraction=0.55, growth_stages=20, iters=30,
                 tol=1e-3):
    """Dense polydisperse packing inside ``shape``: (centres (N, 3), radii (N,)) [m].

    Radii uniform in [rmin, rmax] [m] until their volume is ``fraction`` of the shape's; the
    spheres are grown from half size in ``growth_stages`` stages with ``iters`` relaxation
    sweeps each, then relaxed at full size until the largest overlap is below ``tol`` of the
    smaller radius; what is left is removed by shrinking (radii then lie in
    [rmin (1 - tol), rmax]).
    """
    rmin, rmax = float(rmin), float(rmax)
    if not (0 < rmin <= rmax):
        raise InputError(f"expected 0 < rmin <= rmax, got {rmin!r}, {rmax!r}", None, None,
                         "rmin")
    if not (0 < fraction < 0.7):
        raise InputError(f"expected a solid fraction in (0, 0.7), got {fraction!r}", None,
                         None, "fraction")
    rng = np.random.default_rng(seed)
    target = fraction * shape.volume
    radii = []
    vol = 0.0
    while vol < target:
        r = rng.uniform(rmin, rmax, 256)
        for v in r:
            if vol >= target:
                break
            radii.append(v)
            vol += 4.0 / 3.0 * math.pi * v ** 3
    r_full = np.sort(np.array(radii))[::-1].copy()
    n = len(r_full)
    if n < 2:
        raise InputError(f"the shape holds fewer than 2 spheres of radius {rmin}..{rmax} m",
                         None, None, "rmax")
    h = shape.half_extent
    x = np.zeros((0, 3))
    while len(x) < n:
        cand = rng.uniform(-h, h, (4 * n, 3))
        cand = cand[shape.contains(cand, np.full(len(cand), 0.5 * rmin))]
        x = np.vstack([x, cand])
    x = x[:n].copy()
    for s in np.linspace(0.5, 1.0, growth_stages):
        r = r_full * s
        x = shape.project(x, r)
        x, _ = _relax(x, r, shape, iters, tol)
    x, worst = _relax(x, r_full, shape, 20 * iters, tol)
    # shrink what still overlaps so that no contact force is locked in
    r = r_full.copy()
    tree = cKDTree(x)
    pairs = tree.query_pairs(2 * rmax, output_type="ndarray")
    if len(pairs):
        i, j = pairs[:, 0], pairs[:, 1]
        ov = r[i] + r[j] - np.linalg.norm(x[j] - x[i], axis=1)
        cut = np.zeros(n)
        m = ov > 0
        np.maximum.at(cut, i[m], 0.5 * ov[m] * (1 + 1e-9))
        np.maximum.at(cut, j[m], 0.5 * ov[m] * (1 + 1e-9))
        r -= cut
    return x, r


def bonded_pairs(x, r, gap_tolerance=0.1):
    """Pairs (B, 2), i < j, whose gap is at most gap_tolerance times the smaller radius."""
    tree = cKDTree(x)
    pairs = tree.query_pairs(2 * r.max() * (1 + gap_tolerance), output_type="ndarray")
    if len(pairs) == 0:
        return np.zeros((0, 2), np.int64)
    i, j = pairs[:, 0], pairs[:, 1]
    gap = np.linalg.norm(x[j] - x[i], axis=1) - r[i] - r[j]
    keep = gap <= gap_tolerance * np.minimum(r[i], r[j])
    p = np.sort(pairs[keep], axis=1)
    return p[np.lexsort((p[:, 1], p[:, 0]))].astype(np.int64)


def build_stone(shape, rmin, rmax, seed=1, fraction=0.55, gap_tolerance=0.1, **pack):
    """Pack and bond a stone (see the module docstring); returns a `Stone`."""
    x, r = pack_spheres(shape, rmin, rmax, seed=seed, fraction=fraction, **pack)
    pairs = bonded_pairs(x, r, gap_tolerance)
    vol = float(np.sum(4.0 / 3.0 * math.pi * r ** 3))
    return Stone(x, r, pairs, shape, vol / shape.volume)


def _rotation(q):
    w, x, y, z = np.asarray(q, float) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def add_agglomerate(scene, stone, center, material, orientation=(1, 0, 0, 0),
                    velocity=(0, 0, 0), model=None, radius_multiplier=1.0,
                    normal_stiffness=None, shear_stiffness=None, bond_modulus=None,
                    kn_over_ks=None, tensile_strength=None, shear_strength=None,
                    strength_scatter=None, seed=1, agglomerate_id=None):
    """Place ``stone`` into ``scene`` at ``center`` [m] with ``orientation`` (w, x, y, z),
    bond its pairs and give its spheres one agglomerate id (returned).

    Bond arguments as `Scene.add_bond`; a ``None`` model, bond modulus or strength takes the
    scene's legacy defaults (``BOND_MODEL``, ``BSTRENGTH``, ``RPBN``: docs/bonds.md).
    ``strength_scatter``: None, ``("normal", cov)`` or ``("weibull", m)``; the tensile and
    shear strengths of each bond are drawn independently (seeded by ``seed``) about the given
    means.
    """
    from .bonds import contact_bond_from_stress, legacy_bond_settings
    leg = legacy_bond_settings(getattr(scene, "legacy", {}) or {})
    model = model or leg.get("model", "parallel")
    if bond_modulus is None and normal_stiffness is None:
        bond_modulus = leg.get("bond_modulus")
    rmat = _rotation(orientation)
    pos = np.asarray(center, float) + stone.centers @ rmat.T
    idx = scene.add_spheres(pos, stone.radii, material, velocities=np.broadcast_to(
        np.asarray(velocity, float), (stone.n_spheres, 3)))
    aid = scene.n_agglomerates if agglomerate_id is None else int(agglomerate_id)
    if aid in set(scene._agglomerate.values()):
        aid = max(scene._agglomerate.values()) + 1
    scene.set_agglomerate(idx, aid)
    rng = np.random.default_rng(seed)
    nb = stone.n_bonds
    st_mean, ss_mean = tensile_strength, shear_strength
    if "strength_stress" in leg:
        st_mean = leg["strength_stress"] if st_mean is None else st_mean
        ss_mean = leg["strength_stress"] if ss_mean is None else ss_mean
    if st_mean is None or ss_mean is None:
        raise InputError("an agglomerate needs tensile_strength and shear_strength (or the "
                         "legacy BSTRENGTH)", None, None, "tensile_strength")
    dist, spread = (None, 0.0) if strength_scatter is None else strength_scatter
    st = scatter(st_mean, nb, rng, dist, spread)
    ss = scatter(ss_mean, nb, rng, dist, spread)
    if model == "contact" and "strength_stress" in leg and tensile_strength is None:
        # the legacy strength is a stress: a contact bond's strength is that over pi Rb^2
        ri, rj = stone.radii[stone.pairs[:, 0]], stone.radii[stone.pairs[:, 1]]
        st = contact_bond_from_stress(st, ri, rj, radius_multiplier)[0]
        ss = contact_bond_from_stress(ss, ri, rj, radius_multiplier)[0]
    kn_c = normal_stiffness
    for k, (a, b) in enumerate(stone.pairs):
        kn_k = kn_c
        if model == "contact" and kn_c is None and bond_modulus is not None:
            kn_k = contact_bond_from_stress(1.0, stone.radii[a], stone.radii[b],
                                            radius_multiplier, bond_modulus)[1]
        scene.add_bond(int(idx[a]), int(idx[b]), model=model,
                       radius_multiplier=radius_multiplier, normal_stiffness=kn_k,
                       shear_stiffness=shear_stiffness, tensile_strength=float(st[k]),
                       shear_strength=float(ss[k]), bond_modulus=bond_modulus,
                       kn_over_ks=kn_over_ks)
    return aid
