"""Regions that specimens are generated in, and the walls that bound them.

A region answers three questions: is a sphere of radius r at x inside it (`contains`), a
random point where such a sphere fits (`sample`), and its volume [m^3]. `add_walls` puts its
boundary into a `ballast.Scene` (planes for a box, triangle meshes for a cylinder or hopper).

Example
-------
>>> import numpy as np
>>> from ballast.scenes.regions import Box
>>> b = Box((0, 0, 0), (0.4, 0.3, 0.3))
>>> round(b.volume, 4)
0.036
>>> bool(b.contains(np.array([[0.2, 0.15, 0.1]]), np.array([0.05]))[0])
True
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import InputError


def _pos(v, name):
    v = float(v)
    if not (v > 0 and math.isfinite(v)):
        raise InputError(f"expected a positive length [m], got {v!r}", None, None, name)
    return v


class Region:
    """Base class. Subclasses define ``bounds`` ((3,), (3,)) [m], `contains` and `volume`."""

    def sample(self, rng, radius, n=1, tries=64):
        """``n`` random centres [m] where a sphere of ``radius`` [m] lies inside (rejection)."""
        lo, hi = self.bounds
        out = np.empty((0, 3))
        for _ in range(tries):
            p = lo + radius + rng.random((max(4 * n, 16), 3)) * np.maximum(hi - lo - 2 * radius, 0)
            ok = self.contains(p, np.full(len(p), radius))
            out = np.vstack([out, p[ok]])
            if len(out) >= n:
                return out[:n]
        raise InputError(f"a sphere of radius {radius:g} m does not fit in {self!r}", None, None,
                         "region")

    def with_top(self, z_top):
        """The same region cut (or extended) to end at height ``z_top`` [m]."""
        raise NotImplementedError


class Box(Region):
    """Axis-aligned box from ``lo`` to ``hi`` [m]."""

    def __init__(self, lo, hi):
        self.lo = np.asarray(lo, float).reshape(3)
        self.hi = np.asarray(hi, float).reshape(3)
        if np.any(self.hi <= self.lo):
            raise InputError(f"box: expected hi > lo in every axis, got lo={self.lo.tolist()} "
                             f"hi={self.hi.tolist()}", None, None, "region")

    @property
    def bounds(self):
        return self.lo, self.hi

    @property
    def footprint(self):
        """Horizontal area [m^2]."""
        return float((self.hi[0] - self.lo[0]) * (self.hi[1] - self.lo[1]))

    @property
    def volume(self):
        return float(np.prod(self.hi - self.lo))

    def contains(self, x, r):
        r = np.asarray(r)[:, None]
        return np.all((x - r >= self.lo) & (x + r <= self.hi), axis=1)

    def with_top(self, z_top):
        hi = self.hi.copy()
        hi[2] = z_top
        return Box(self.lo, hi)

    def add_walls(self, scene, material, top=False, prefix=""):
        """Floor and four side planes (and a lid if ``top``); returns their wall indices."""
        lo, hi = self.lo, self.hi
        walls = [("floor", lo, (0, 0, 1)), ("wall_x0", lo, (1, 0, 0)), ("wall_x1", hi, (-1, 0, 0)),
                 ("wall_y0", lo, (0, 1, 0)), ("wall_y1", hi, (0, -1, 0))]
        if top:
            walls.append(("lid", hi, (0, 0, -1)))
        return [scene.add_plane(point=p, normal=nrm, material=material, name=prefix + n)
                for n, p, nrm in walls]

    def __repr__(self):
        return f"Box(lo={self.lo.tolist()}, hi={self.hi.tolist()})"


class Cylinder(Region):
    """Vertical cylinder: axis through ``center`` (x, y) [m], ``radius`` [m], ``z0`` to ``z1``."""

    def __init__(self, center, radius, z0, z1):
        self.center = np.asarray(center, float).reshape(2)
        self.radius = _pos(radius, "radius")
        self.z0, self.z1 = float(z0), float(z1)
        if self.z1 <= self.z0:
            raise InputError(f"cylinder: expected z1 > z0, got {z0}, {z1}", None, None, "region")

    @property
    def bounds(self):
        c, R = self.center, self.radius
        return np.array([c[0] - R, c[1] - R, self.z0]), np.array([c[0] + R, c[1] + R, self.z1])

    @property
    def footprint(self):
        return math.pi * self.radius ** 2

    @property
    def volume(self):
        return self.footprint * (self.z1 - self.z0)

    def contains(self, x, r):
        rho = np.hypot(x[:, 0] - self.center[0], x[:, 1] - self.center[1])
        return (rho + r <= self.radius) & (x[:, 2] - r >= self.z0) & (x[:, 2] + r <= self.z1)

    def with_top(self, z_top):
        return Cylinder(self.center, self.radius, self.z0, z_top)

    def mesh(self, segments=32, z_top=None):
        """Side wall as triangles: (vertices (2S, 3), triangles (2S, 3)). The polygon is
        circumscribed, so a sphere inside the true circle never crosses it."""
        zt = self.z1 if z_top is None else z_top
        a = np.arange(segments) * 2 * math.pi / segments
        R = self.radius / math.cos(math.pi / segments)
        ring = np.c_[self.center[0] + R * np.cos(a), self.center[1] + R * np.sin(a)]
        v = np.vstack([np.c_[ring, np.full(segments, self.z0)], np.c_[ring, np.full(segments, zt)]])
        k = np.arange(segments)
        k1 = (k + 1) % segments
        t = np.vstack([np.c_[k, k1, k + segments], np.c_[k1, k1 + segments, k + segments]])
        return v, t

    def add_walls(self, scene, material, segments=32, z_top=None, prefix=""):
        """Floor plane and the side as a mesh; returns their wall indices."""
        v, t = self.mesh(segments, z_top)
        return [scene.add_plane(point=(0, 0, self.z0), normal=(0, 0, 1), material=material,
                                name=prefix + "floor"),
                scene.add_mesh(v, t, material=material, name=prefix + "side")]

    def __repr__(self):
        return (f"Cylinder(center={self.center.tolist()}, radius={self.radius}, "
                f"z0={self.z0}, z1={self.z1})")


class FunnelHopper(Region):
    """The legacy funnel: a box ``base`` below and, above its top, a square frustum whose
    half-widths grow linearly from the box's to ``flare`` times them at height ``z1`` [m].

    The particles are generated in the whole region (box + funnel) and fall into the box, as
    the legacy ``pattern`` generation did in its funnel-shaped boundary."""

    def __init__(self, base: Box, z1, flare=1.5):
        self.base = base
        self.z1 = float(z1)
        self.flare = _pos(flare, "flare")
        if self.z1 <= base.hi[2]:
            raise InputError("hopper: z1 must be above the box top", None, None, "region")

    def _half(self, z):
        b = self.base
        c = 0.5 * (b.lo + b.hi)
        h0 = 0.5 * (b.hi - b.lo)
        s = np.clip((z - b.hi[2]) / (self.z1 - b.hi[2]), 0, None)
        return c, h0[None, :2] * (1 + (self.flare - 1) * s[:, None])

    @property
    def bounds(self):
        b = self.base
        c = 0.5 * (b.lo + b.hi)
        h = 0.5 * (b.hi - b.lo) * self.flare
        return np.array([c[0] - h[0], c[1] - h[1], b.lo[2]]), np.array([c[0] + h[0], c[1] + h[1],
                                                                         self.z1])

    @property
    def footprint(self):
        return self.base.footprint

    @property
    def volume(self):
        b = self.base
        hgt = self.z1 - b.hi[2]
        a0 = b.footprint
        a1 = a0 * self.flare ** 2
        return b.volume + hgt / 3 * (a0 + a1 + math.sqrt(a0 * a1))

    def contains(self, x, r):
        b = self.base
        c, h = self._half(x[:, 2])
        # inside the slanted walls measured perpendicular to them (the slope is gentle)
        slope = (self.flare - 1) * 0.5 * (b.hi - b.lo)[:2] / (self.z1 - b.hi[2])
        m = np.where(x[:, 2:3] > b.hi[2], np.sqrt(1 + slope[None, :] ** 2), 1.0)
        inside = np.all(np.abs(x[:, :2] - c[:2]) + r[:, None] * m <= h, axis=1)
        return inside & (x[:, 2] - r >= b.lo[2]) & (x[:, 2] + r <= self.z1)

    def mesh(self):
        """The box's four vertical sides and the four funnel sides as one triangle mesh
        (vertices (12, 3), triangles (16, 3)); planes would extend past the funnel."""
        b = self.base
        c = 0.5 * (b.lo + b.hi)
        h0 = 0.5 * (b.hi - b.lo)
        h1 = h0 * self.flare
        sq = np.array([(-1, -1), (1, -1), (1, 1), (-1, 1)], float)

        def ring(h, z):
            return np.c_[c[0] + sq[:, 0] * h[0], c[1] + sq[:, 1] * h[1], np.full(4, z)]

        v = np.vstack([ring(h0, b.lo[2]), ring(h0, b.hi[2]), ring(h1, self.z1)])
        t = []
        for lev in (0, 4):
            for k in range(4):
                k1 = (k + 1) % 4
                t += [(lev + k, lev + k1, lev + k + 4), (lev + k1, lev + k1 + 4, lev + k + 4)]
        return v, np.array(t)

    def add_walls(self, scene, material, prefix=""):
        """A floor plane and the sides + funnel as one mesh; returns the wall indices."""
        v, t = self.mesh()
        return [scene.add_plane(point=self.base.lo, normal=(0, 0, 1), material=material,
                                name=prefix + "floor"),
                scene.add_mesh(v, t, material=material, name=prefix + "hopper")]

    def with_top(self, z_top):
        """Cut at ``z_top`` [m]: the base box alone if that is below the funnel (the flare
        stays that of the full funnel only when z_top is the original top)."""
        if z_top <= self.base.hi[2]:
            return self.base.with_top(z_top)
        return FunnelHopper(self.base, z_top, self.flare)

    def __repr__(self):
        return f"FunnelHopper(base={self.base!r}, z1={self.z1}, flare={self.flare})"
