"""Clump templates: rigid bodies made of overlapping spheres ("inlaid" composite particles).

A `ClumpTemplate` holds member spheres (centres [m] in its own frame, radii [m]). Its mass,
centroid and principal inertia are those of the *union* of the members (overlaps counted
once), found by grid ("finite division") integration: cell centres of a regular grid of spacing
``h = min(radius)/resolution`` are tested against the union; each inside cell adds the mass
``rho h^3`` at its centre and its own inertia ``rho h^3 h^2/6`` about every axis. The default
resolution 40 comes from the grid-convergence data of docs/clumps.md (worst case over grid
offsets: 3.5e-4 in volume, 8.6e-4 in inertia at R/h = 40).

`two_sphere_properties` gives the exact closed form for two members (the lens of two spherical
caps: Weisstein, "Sphere-Sphere Intersection", MathWorld; docs/clumps.md); it is the check of
the grid, not the method.

Example
-------
>>> import ballast
>>> t = ballast.ClumpTemplate(centers=[(0, 0, 0), (0, 0, 1.0)], radii=[1.0, 1.0])
>>> m, c, I, axes = t.mass_properties(density=1.0)
>>> round(float(m), 2), round(float(c[2]), 3)    # union volume 7.0686, centroid halfway
(7.07, 0.5)
>>> exact = ballast.clumps.two_sphere_properties(1.0, 1.0, 1.0)
>>> bool(abs(m / exact["volume"] - 1) < 5e-4)
True
"""
from __future__ import annotations

import math

import numpy as np

from .errors import InputError

DEFAULT_RESOLUTION = 40
MAX_CELLS = 64_000_000


def _axes_quaternion(A):
    """Quaternion (w, x, y, z) of a proper rotation matrix A (columns: body axes in the
    template frame)."""
    from scipy.spatial.transform import Rotation
    x, y, z, w = Rotation.from_matrix(A).as_quat()
    q = np.array([w, x, y, z])
    return q if q[0] >= 0 else -q


def quat_to_matrix(q):
    """Rotation matrix (3, 3) of a unit quaternion (w, x, y, z) (or (N, 4) -> (N, 3, 3))."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = np.moveaxis(q, -1, 0)
    R = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
                  2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
                  2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1)
    return R.reshape(q.shape[:-1] + (3, 3))


def quat_mul(a, b):
    """Hamilton product a b of quaternions (w, x, y, z)."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


class ClumpTemplate:
    """A rigid clump shape: member sphere centres (M, 3) [m] in the template's frame and radii
    (M,) [m].

    Parameters
    ----------
    centers, radii : array-like
    name : str
        Label used in scene files and run files.
    resolution : float
        Default grid resolution, cells per smallest member radius (see `mass_properties`).
    """

    def __init__(self, centers, radii, name=None, resolution=DEFAULT_RESOLUTION):
        c = np.asarray(centers, dtype=float)
        if c.ndim != 2 or c.shape[1] != 3 or len(c) < 1:
            raise InputError(f"expected member centres as (M, 3) [m], got shape {c.shape}", None,
                             None, "centers")
        r = np.broadcast_to(np.asarray(radii, dtype=float), (len(c),)).copy()
        if not np.all(np.isfinite(c)):
            raise InputError("member centres must be finite", None, None, "centers")
        bad = np.flatnonzero(~(np.isfinite(r) & (r > 0)))
        if bad.size:
            raise InputError(f"member {bad[0]}: radius must be a positive length [m], got "
                             f"{r[bad[0]]!r}", None, None, "radii")
        self.centers = c
        self.radii = r
        self.name = name
        self.resolution = float(resolution)
        self._cache = {}
        if len(c) > 1 and not _connected(c, r):
            raise InputError("the member spheres do not form one connected body (every member "
                             "must overlap or touch another)", None, None, "centers")

    def __len__(self):
        return len(self.radii)

    def __repr__(self):
        return f"ClumpTemplate({len(self)} spheres, name={self.name!r})"

    # ------------------------------------------------------------------ mass properties
    def geometry(self, resolution=None, offset=(0.5, 0.5, 0.5)):
        """Volume [m^3], centroid (3,) [m], inertia tensor per unit density about the
        centroid (3, 3) [m^5], by grid integration of the union.

        ``resolution``: cells per smallest radius (default: the template's, 40);
        ``offset``: position of the cell centres inside a cell, as fractions of h in [0, 1)
        (the grid is anchored at the bounding box's low corner), for convergence studies.
        """
        res = self.resolution if resolution is None else float(resolution)
        key = (res, tuple(float(o) for o in offset))
        if key in self._cache:
            return self._cache[key]
        if len(self) == 1:
            r = float(self.radii[0])
            out = (4 / 3 * math.pi * r ** 3, self.centers[0].copy(),
                   np.eye(3) * 8 / 15 * math.pi * r ** 5)
            self._cache[key] = out
            return out
        out = _grid_integrate(self.centers, self.radii, res, np.asarray(offset, dtype=float))
        self._cache[key] = out
        return out

    def mass_properties(self, density, resolution=None, offset=(0.5, 0.5, 0.5)):
        """Mass [kg], centroid (3,) [m], principal moments (3,) ascending [kg m^2] and the
        principal axes (3, 3) [-] (columns, a proper rotation: det = +1) in the template frame.

        A one-member template gets the exact sphere values (so it behaves exactly as a
        sphere); otherwise the grid integration of `geometry`.
        """
        rho = float(density)
        if not (rho > 0 and math.isfinite(rho)):
            raise InputError(f"expected a positive density [kg/m^3], got {density!r}", None,
                             None, "density")
        vol, c, J = self.geometry(resolution, offset)
        return rho * vol, c.copy(), *self._principal(J, rho)

    @staticmethod
    def _principal(J, rho):
        w, A = np.linalg.eigh(rho * J)
        if np.linalg.det(A) < 0:
            A[:, 2] *= -1
        return w, A

    def body_frame(self, density, resolution=None):
        """(mass, principal moments (3,), member offsets from the centroid in the principal
        frame (M, 3) [m], quaternion of the principal frame in the template frame, centroid)."""
        m, c, I, A = self.mass_properties(density, resolution)
        local = (self.centers - c) @ A
        return m, I, local, _axes_quaternion(A), c

    def bounding_radius(self, resolution=None):
        """Largest distance [m] of a member surface from the centroid."""
        _, c, _ = self.geometry(resolution)
        return float(np.max(np.linalg.norm(self.centers - c, axis=1) + self.radii))

    def volume(self, resolution=None):
        """Volume of the union [m^3]."""
        return self.geometry(resolution)[0]

    def to_dict(self):
        d = {"centers": self.centers.tolist(), "radii": self.radii.tolist()}
        if self.resolution != DEFAULT_RESOLUTION:
            d["resolution"] = self.resolution
        return d

    def descriptors(self, resolution=None):
        """Shape descriptors of the union (see `ballast.shapes.descriptors`)."""
        from .shapes import descriptors
        return descriptors(self, resolution=resolution)


def _connected(c, r):
    d = np.linalg.norm(c[:, None] - c[None], axis=2)
    adj = d <= (r[:, None] + r[None]) * (1 + 1e-12)
    seen = np.zeros(len(c), bool)
    stack = [0]
    seen[0] = True
    while stack:
        k = stack.pop()
        for j in np.flatnonzero(adj[k] & ~seen):
            seen[j] = True
            stack.append(j)
    return bool(seen.all())


def _grid_integrate(c, r, res, offset):
    if not (res > 0 and math.isfinite(res)):
        raise InputError(f"expected a positive resolution (cells per smallest radius), got "
                         f"{res!r}", None, None, "resolution")
    if np.any((offset < 0) | (offset >= 1)):
        raise InputError(f"grid offset must lie in [0, 1), got {offset.tolist()}", None, None,
                         "offset")
    h = float(r.min()) / res
    lo = (c - r[:, None]).min(axis=0) - h
    hi = (c + r[:, None]).max(axis=0) + h
    n = np.ceil((hi - lo) / h).astype(int) + 1
    if np.prod(n.astype(float)) > MAX_CELLS:
        raise InputError(f"grid of {n.tolist()} cells exceeds {MAX_CELLS:.3g}: lower the "
                         f"resolution (now {res:g} cells per smallest radius)", None, None,
                         "resolution")
    axes = [lo[d] + (np.arange(n[d]) + offset[d]) * h for d in range(3)]
    inside = np.zeros(tuple(n), dtype=bool)
    for ci, ri in zip(c, r):
        sl = []
        for d in range(3):
            a = max(int(np.floor((ci[d] - ri - lo[d]) / h)) - 1, 0)
            b = min(int(np.ceil((ci[d] + ri - lo[d]) / h)) + 2, n[d])
            sl.append(slice(a, b))
        dx = (axes[0][sl[0]] - ci[0]) ** 2
        dy = (axes[1][sl[1]] - ci[1]) ** 2
        dz = (axes[2][sl[2]] - ci[2]) ** 2
        inside[sl[0], sl[1], sl[2]] |= (dx[:, None, None] + dy[None, :, None]
                                        + dz[None, None, :]) < ri * ri
    # moments from the 2-d marginals (exact sums over the inside cells)
    cxy = inside.sum(axis=2, dtype=np.int64).astype(float)
    cxz = inside.sum(axis=1, dtype=np.int64).astype(float)
    cyz = inside.sum(axis=0, dtype=np.int64).astype(float)
    x, y, z = axes
    cell = h ** 3
    N = cxy.sum()
    if N == 0:
        raise InputError("the grid found no cell inside the clump: raise the resolution", None,
                         None, "resolution")
    cx = cxy.sum(axis=1)
    cy = cxy.sum(axis=0)
    cz = cxz.sum(axis=0)
    sx, sy, sz = cx @ x, cy @ y, cz @ z
    cen = np.array([sx, sy, sz]) / N
    xr, yr, zr = x - cen[0], y - cen[1], z - cen[2]
    sxx, syy, szz = cx @ xr ** 2, cy @ yr ** 2, cz @ zr ** 2
    sxy = xr @ cxy @ yr
    sxz = xr @ cxz @ zr
    syz = yr @ cyz @ zr
    own = N * h * h / 6.0
    J = cell * np.array([[syy + szz + own, -sxy, -sxz],
                         [-sxy, sxx + szz + own, -syz],
                         [-sxz, -syz, sxx + syy + own]])
    return N * cell, cen, J


# ----------------------------------------------------------------------- exact two spheres
def _cap(r, a, b):
    """Volume, first and second axial moments and the axial inertia integrand of the slab
    a <= z <= b of a sphere of radius r centred at z = 0 (per unit density)."""
    def F(z):
        v = math.pi * (r * r * z - z ** 3 / 3)
        m1 = math.pi * (r * r * z * z / 2 - z ** 4 / 4)
        m2 = math.pi * (r * r * z ** 3 / 3 - z ** 5 / 5)
        # axial second moment of discs: pi (r^2 - z^2)^2 / 2
        ia = math.pi / 2 * (r ** 4 * z - 2 * r * r * z ** 3 / 3 + z ** 5 / 5)
        return np.array([v, m1, m2, ia])
    return F(b) - F(a)


def two_sphere_properties(r1, r2, d):
    """Exact volume, lens volume, centroid (distance from centre 1 towards centre 2), axial and
    transverse (about the centroid) inertia per unit density of the union of two spheres whose
    centres are ``d`` apart (Weisstein, "Sphere-Sphere Intersection", MathWorld). Units: lengths [m] -> [m^3], [m^5].

    >>> p = two_sphere_properties(1.0, 1.0, 1.0)
    >>> round(p["volume"], 7), round(p["I_axial"], 7)
    (7.0685835, 3.004148)
    """
    r1, r2, d = float(r1), float(r2), float(d)
    if d >= r1 + r2:
        lens = 0.0
        a = None
    elif d <= abs(r1 - r2):
        raise ValueError("one sphere lies inside the other")
    else:
        a = (d * d + r1 * r1 - r2 * r2) / (2 * d)
    # union as slabs along z (centre 1 at z = 0, centre 2 at z = d)
    if a is None:
        s1 = _cap(r1, -r1, r1)
        s2 = _cap(r2, -r2, r2)
        s2 = np.array([s2[0], s2[1] + d * s2[0], s2[2] + 2 * d * s2[1] + d * d * s2[0], s2[3]])
    else:
        s1 = _cap(r1, -r1, a)                 # sphere 1 up to the intersection plane
        t = _cap(r2, a - d, r2)               # sphere 2 beyond it, in its own coordinates
        s2 = np.array([t[0], t[1] + d * t[0], t[2] + 2 * d * t[1] + d * d * t[0], t[3]])
        lens = _cap(r1, a, r1)[0] + _cap(r2, -r2, a - d)[0]
    tot = s1 + s2
    V, M1, M2, Ia = tot
    zc = M1 / V
    # transverse inertia about the centroid: sum of disc transverse moments (axial/2) + z^2 dm
    It = Ia / 2 + (M2 - V * zc * zc)
    return {"volume": float(V), "lens": float(lens), "centroid": float(zc),
            "I_axial": float(Ia), "I_transverse": float(It)}
