"""Ballast-stone shape library: clump templates that approximate angular crushed stone.

* `stone(n_spheres, elongation, flatness, size, seed)`: a random convex polyhedron (the convex
  hull of random points on an ellipsoid of axes L >= I >= S with I/L = elongation and
  S/I = flatness, Zingg's ratios) filled with ``n_spheres`` overlapping inscribed spheres;
* `stone_library(count, ...)`: many such stones from one seed;
* `template_from_sphere_file(path)`: a file listing ``x y z r`` per line;
* `template_from_mesh(vertices, triangles, n_spheres)` / `template_from_mesh_file(path, ...)`:
  a closed surface mesh filled with spheres;
* `descriptors(template)`: elongation, flatness, sphericity, volume, and the volume relative to
  the polyhedron or mesh it approximates.

Filling (the same for polyhedra and meshes): the interior is sampled with points; each new
sphere is the largest inscribed sphere at one of a set of candidate centres (radius = distance
to the surface), chosen greedily to cover the most not-yet-covered sample points, among the
candidates that overlap the spheres already placed (the clump stays one connected body) and
whose radius is at least ``min_radius_ratio`` of the first (largest) sphere (tiny corner
spheres would shrink the time step and cost contacts). Everything is drawn from
``numpy.random.default_rng(seed)``, so a seed gives the same stone on every machine.

Example
-------
>>> from ballast import shapes
>>> t = shapes.stone(8, elongation=0.7, flatness=0.6, size=0.04, seed=3)
>>> len(t)
8
>>> d = shapes.descriptors(t)
>>> bool(0 < d["volume_ratio"] <= 1.0)
True
"""
from __future__ import annotations

import math

import numpy as np

from .clumps import ClumpTemplate
from .errors import InputError


# ------------------------------------------------------------------------------- polyhedra
def random_polyhedron(elongation=0.7, flatness=0.7, size=1.0, n_vertices=14, rng=None,
                      seed=None):
    """A random convex polyhedron: ``(vertices (V, 3) [m], triangles (T, 3))``, outward
    oriented, of length ``size`` [m] along x, ``elongation*size`` along y and
    ``flatness*elongation*size`` along z (before the random vertex scatter)."""
    from scipy.spatial import ConvexHull
    for name, v in (("elongation", elongation), ("flatness", flatness)):
        if not (0 < v <= 1):
            raise InputError(f"expected 0 < {name} <= 1 (Zingg ratio), got {v!r}", None, None,
                             name)
    if not (size > 0):
        raise InputError(f"expected a positive size [m], got {size!r}", None, None, "size")
    if int(n_vertices) < 4:
        raise InputError(f"expected n_vertices >= 4, got {n_vertices!r}", None, None,
                         "n_vertices")
    rng = np.random.default_rng(seed) if rng is None else rng
    ax = 0.5 * size * np.array([1.0, elongation, elongation * flatness])
    while True:
        u = rng.normal(size=(int(n_vertices), 3))
        u /= np.linalg.norm(u, axis=1)[:, None]
        # the extreme points along each axis keep the set ratios; the rest scatter inwards
        u[:6] = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
        u[:6] += rng.normal(scale=0.15, size=(6, 3))
        u[:6] /= np.linalg.norm(u[:6], axis=1)[:, None]
        scale = rng.uniform(0.85, 1.0, size=len(u))
        scale[:6] = 1.0
        p = u * scale[:, None] * ax
        hull = ConvexHull(p)
        if len(hull.vertices) >= 4:
            break
    v = p[hull.vertices]
    remap = {int(k): i for i, k in enumerate(hull.vertices)}
    tri = np.array([[remap[int(a)] for a in s] for s in hull.simplices])
    # orient outwards
    c = v.mean(axis=0)
    for k, (a, b, e) in enumerate(tri):
        nrm = np.cross(v[b] - v[a], v[e] - v[a])
        if nrm @ (v[a] - c) < 0:
            tri[k] = [a, e, b]
    return v, tri


def _convex_distance(v, tri):
    """Signed distance to the faces of a convex polyhedron (positive inside)."""
    a, b, c = v[tri[:, 0]], v[tri[:, 1]], v[tri[:, 2]]
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1)[:, None]
    off = np.einsum("ij,ij->i", n, a)

    def dist(p):
        return (off[None, :] - p @ n.T).min(axis=1)
    return dist


def _mesh_distance(v, tri, spacing):
    """Inside test (winding number) and distance to the surface (to a dense surface sampling,
    less its spacing, so it never overestimates) of a closed triangle mesh."""
    from scipy.spatial import cKDTree
    a, b, c = v[tri[:, 0]], v[tri[:, 1]], v[tri[:, 2]]
    pts = []
    for k in range(len(tri)):
        lmax = max(np.linalg.norm(b[k] - a[k]), np.linalg.norm(c[k] - a[k]),
                   np.linalg.norm(c[k] - b[k]))
        m = max(int(math.ceil(lmax / spacing)), 1)
        i, j = np.meshgrid(np.arange(m + 1), np.arange(m + 1), indexing="ij")
        keep = i + j <= m
        s, t = i[keep] / m, j[keep] / m
        pts.append(a[k] + s[:, None] * (b[k] - a[k]) + t[:, None] * (c[k] - a[k]))
    tree = cKDTree(np.vstack(pts))

    def inside(p):
        # generalised winding number (Van Oosterom-Strackee solid angles)
        A = a[None] - p[:, None]
        B = b[None] - p[:, None]
        C = c[None] - p[:, None]
        la, lb, lc = (np.linalg.norm(X, axis=2) for X in (A, B, C))
        det = np.einsum("pij,pij->pi", A, np.cross(B, C))
        den = (la * lb * lc + np.einsum("pij,pij->pi", A, B) * lc
               + np.einsum("pij,pij->pi", B, C) * la + np.einsum("pij,pij->pi", C, A) * lb)
        w = np.arctan2(det, den).sum(axis=1) / (2 * math.pi)
        return w > 0.5

    def dist(p):
        d, _ = tree.query(p)
        out = d - spacing
        ins = np.zeros(len(p), bool)
        for s in range(0, len(p), 512):
            ins[s:s + 512] = inside(p[s:s + 512])
        return np.where(ins, out, -d)
    return dist


def fill_spheres(dist, lo, hi, n_spheres, rng, min_radius_ratio=0.3, n_samples=6000,
                 n_candidates=1500):
    """Greedy sphere filling of a solid given by ``dist(points) -> signed distance`` (positive
    inside) within the box ``lo``-``hi`` [m]. Returns centres (n, 3) and radii (n,)."""
    n = int(n_spheres)
    if n < 1:
        raise InputError(f"expected n_spheres >= 1, got {n_spheres!r}", None, None,
                         "n_spheres")
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)

    def interior(count):
        out = []
        got = 0
        while got < count:
            p = lo + rng.random((4 * count, 3)) * (hi - lo)
            d = dist(p)
            p, d = p[d > 0], d[d > 0]
            out.append((p, d))
            got += len(p)
        p = np.vstack([o[0] for o in out])[:count]
        d = np.concatenate([o[1] for o in out])[:count]
        return p, d

    samples, _ = interior(n_samples)
    cand, crad = interior(n_candidates)
    covered = np.zeros(len(samples), bool)
    centers, radii = [], []
    k0 = int(np.argmax(crad))
    for it in range(n):
        if it == 0:
            best = k0
        else:
            ok = crad >= min_radius_ratio * radii[0]
            C, R = np.array(centers), np.array(radii)
            dcc = np.linalg.norm(cand[:, None] - C[None], axis=2)
            ok &= np.any(dcc < (R[None] + crad[:, None]) * 0.95, axis=1)
            ok &= np.all(dcc > 1e-9, axis=1)
            if not ok.any():
                break
            idx = np.flatnonzero(ok)
            unc = samples[~covered]
            if len(unc) == 0:
                gain = crad[idx]
            else:
                d2 = ((cand[idx][:, None] - unc[None]) ** 2).sum(axis=2)
                gain = (d2 < crad[idx][:, None] ** 2).sum(axis=1) + 1e-3 * crad[idx] / radii[0]
            best = idx[int(np.argmax(gain))]
        centers.append(cand[best].copy())
        radii.append(float(crad[best]))
        covered |= ((samples - cand[best]) ** 2).sum(axis=1) < crad[best] ** 2
    if len(centers) < n:
        raise InputError(f"could fit only {len(centers)} of {n} spheres (radius ratio >= "
                         f"{min_radius_ratio}); lower min_radius_ratio or n_spheres", None,
                         None, "n_spheres")
    return np.array(centers), np.array(radii)


def stone(n_spheres, elongation=0.7, flatness=0.7, size=0.04, seed=0, n_vertices=14,
          min_radius_ratio=0.3, name=None):
    """One irregular stone: a `ClumpTemplate` of ``n_spheres`` spheres inside a random convex
    polyhedron of length ``size`` [m] (see module doc). The polyhedron is kept on the template
    as ``template.polyhedron = (vertices, triangles)`` for `descriptors`."""
    rng = np.random.default_rng(seed)
    v, tri = random_polyhedron(elongation, flatness, size, n_vertices, rng=rng)
    c, r = fill_spheres(_convex_distance(v, tri), v.min(axis=0), v.max(axis=0), n_spheres, rng,
                        min_radius_ratio=min_radius_ratio)
    t = ClumpTemplate(c, r, name=name or f"stone{n_spheres}_s{seed}")
    t.polyhedron = (v, tri)
    return t


def stone_library(count, n_spheres=8, elongation=0.7, flatness=0.7, size=0.04, seed=0,
                  spread=0.1, **kw):
    """``count`` stones from one seed; elongation and flatness of each are drawn uniformly
    within +-``spread`` of the given values (clipped to (0.05, 1])."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(int(count)):
        e = float(np.clip(elongation + rng.uniform(-spread, spread), 0.05, 1.0))
        f = float(np.clip(flatness + rng.uniform(-spread, spread), 0.05, 1.0))
        out.append(stone(n_spheres, e, f, size, seed=int(rng.integers(2 ** 31)),
                         name=f"stone{k}", **kw))
    return out


# ---------------------------------------------------------------------- files and meshes
def template_from_sphere_file(path, name=None):
    """A template from a text file of ``x y z r`` lines [m] (``#`` comments)."""
    from .inputs._common import parse_real, read_text, strip_comment
    text = read_text(path, "clump sphere file")
    rows = []
    for no, raw in enumerate(text.splitlines(), start=1):
        tok = strip_comment(raw, "#").split()
        if not tok:
            continue
        if len(tok) != 4:
            raise InputError(f"expected 4 columns 'x y z r', got {len(tok)}", str(path), no,
                             "x y z r")
        vals = [parse_real(t, str(path), no, f) for t, f in zip(tok, "xyzr")]
        if not vals[3] > 0:
            raise InputError(f"the radius must be a positive length [m], got {tok[3]}",
                             str(path), no, "r")
        rows.append(vals)
    if not rows:
        raise InputError("the clump sphere file has no data lines ('x y z r')", str(path), 1,
                         "x y z r")
    a = np.array(rows)
    try:
        return ClumpTemplate(a[:, :3], a[:, 3], name=name)
    except InputError as exc:
        raise InputError(exc.reason, str(path), None, exc.field) from None


def _check_closed(tri, file=None):
    edges = np.sort(np.vstack([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    if np.any(counts != 2):
        raise InputError(f"the mesh is not closed: {int(np.sum(counts != 2))} edges are not "
                         "shared by exactly two triangles", file, None, "triangles")


def template_from_mesh(vertices, triangles, n_spheres, seed=0, min_radius_ratio=0.3,
                       name=None, file=None):
    """Fill a closed triangle mesh (vertices [m]) with ``n_spheres`` spheres."""
    v = np.asarray(vertices, float)
    t = np.asarray(triangles, dtype=np.int64)
    _check_closed(t, file)
    ext = v.max(axis=0) - v.min(axis=0)
    spacing = float(ext.min()) / 60
    rng = np.random.default_rng(seed)
    c, r = fill_spheres(_mesh_distance(v, t, spacing), v.min(axis=0), v.max(axis=0), n_spheres,
                        rng, min_radius_ratio=min_radius_ratio, n_samples=4000,
                        n_candidates=1000)
    tpl = ClumpTemplate(c, r, name=name)
    tpl.polyhedron = (v, t)
    return tpl


def template_from_mesh_file(path, n_spheres, scale=1.0, **kw):
    """`template_from_mesh` of an STL/OBJ file (``scale`` multiplies the coordinates)."""
    from .inputs.meshfile import read_mesh_file
    v, t = read_mesh_file(path)
    return template_from_mesh(v * float(scale), t, n_spheres, file=str(path), **kw)


# ---------------------------------------------------------------------------- descriptors
def _mesh_volume(v, tri):
    a, b, c = v[tri[:, 0]], v[tri[:, 1]], v[tri[:, 2]]
    return abs(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def _fibonacci(m):
    k = np.arange(m) + 0.5
    phi = np.arccos(1 - 2 * k / m)
    th = math.pi * (1 + 5 ** 0.5) * k
    return np.stack([np.cos(th) * np.sin(phi), np.sin(th) * np.sin(phi), np.cos(phi)], axis=1)


def surface_area(template, points_per_sphere=4000):
    """Area [m^2] of the union's surface: each member's sphere area times the fraction of its
    (Fibonacci-lattice) surface points outside every other member; error ~ 1/points."""
    c, r = template.centers, template.radii
    u = _fibonacci(points_per_sphere)
    area = 0.0
    for i in range(len(r)):
        p = c[i] + r[i] * u
        free = np.ones(len(p), bool)
        for j in range(len(r)):
            if j != i:
                free &= ((p - c[j]) ** 2).sum(axis=1) >= r[j] ** 2
        area += 4 * math.pi * r[i] ** 2 * free.mean()
    return area


def descriptors(template, resolution=None):
    """Shape descriptors of a clump template (dict):

    * ``L, I, S`` [m]: extents of the union along its principal axes, longest first;
    * ``elongation = I/L``, ``flatness = S/I`` (Zingg);
    * ``sphericity``: Wadell's ``pi^(1/3) (6 V)^(2/3) / A`` (1 for a sphere);
    * ``volume`` [m^3] of the union (grid integration), ``area`` [m^2];
    * ``volume_ratio``: union volume / volume of the polyhedron or mesh it was fitted in
      (absent for templates without one).
    """
    vol, cen, J = template.geometry(resolution)
    _, A = np.linalg.eigh(J)
    proj = (template.centers - cen) @ A
    ext = (proj + template.radii[:, None]).max(axis=0) - (proj - template.radii[:, None]).min(
        axis=0)
    L, I, S = sorted(ext, reverse=True)
    area = surface_area(template)
    d = {"L": L, "I": I, "S": S, "elongation": I / L, "flatness": S / I,
         "sphericity": math.pi ** (1 / 3) * (6 * vol) ** (2 / 3) / area, "volume": vol,
         "area": area, "n_spheres": len(template)}
    poly = getattr(template, "polyhedron", None)
    if poly is not None:
        d["polyhedron_volume"] = _mesh_volume(*poly)
        d["volume_ratio"] = vol / d["polyhedron_volume"]
    return d
