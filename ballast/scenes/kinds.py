"""Particle kinds a specimen is made of: the extension point for clumps and agglomerates.

A kind turns a size (the diameter d [m] drawn from a gradation) into scene items. Placement
only needs `bounding_radius`; `add` puts one particle into a `ballast.Scene` and returns the
indices of the spheres it made; `state` reads the packed positions back from a `Simulation`.

* `SphereKind`: one sphere of diameter d.
* `ClumpKind(template)`: a `ballast.ClumpTemplate` scaled so that its bounding sphere has
  diameter d, at a random orientation (needs the clumps work, issue 3).
* `AgglomerateKind(builder)`: ``builder(scene, center, d, material, rng)`` adds a bonded
  agglomerate (spheres + ``scene.add_bond``) and returns its sphere indices (issue 4); see
  `ballast.scenes.crushing.agglomerate`.

Example
-------
>>> from ballast.scenes.kinds import SphereKind
>>> SphereKind().bounding_radius(0.04)
0.02
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError


def random_quaternions(rng, n):
    """``n`` unit quaternions (w, x, y, z) uniform on SO(3) (Shoemake's method)."""
    u = rng.random((n, 3))
    a, b = np.sqrt(1 - u[:, 0]), np.sqrt(u[:, 0])
    t1, t2 = 2 * np.pi * u[:, 1], 2 * np.pi * u[:, 2]
    return np.c_[b * np.cos(t2), a * np.sin(t1), a * np.cos(t1), b * np.sin(t2)]


class SphereKind:
    """Plain spheres (the default)."""

    name = "sphere"

    def bounding_radius(self, d):
        return 0.5 * d

    def add_all(self, scene, centers, diameters, material, rng):
        """Add every particle; returns a list of sphere-index arrays (one per particle)."""
        idx = scene.add_spheres(centers, 0.5 * np.asarray(diameters), material)
        return [np.array([k]) for k in idx]

    def positions(self, sim, groups):
        """Centres [m] of the particles now (one row per particle)."""
        return np.asarray(sim.spheres.position)[np.concatenate(groups)]


class ClumpKind:
    """Rigid clumps of one template, scaled so the bounding sphere has diameter d."""

    name = "clump"

    def __init__(self, template):
        self.template = template
        c = np.asarray(template.centers, float)
        r = np.asarray(template.radii, float)
        self._centroid = c.mean(axis=0)
        self._reach = float(np.max(np.linalg.norm(c - self._centroid, axis=1) + r))

    def bounding_radius(self, d):
        return 0.5 * d

    def add_all(self, scene, centers, diameters, material, rng):
        if not hasattr(scene, "add_clump"):
            raise InputError("clump particles need Scene.add_clump (the clumps work, issue 3)",
                             None, None, "kind")
        import ballast
        q = random_quaternions(rng, len(centers))
        groups = []
        for c, d, o in zip(centers, diameters, q):
            s = 0.5 * d / self._reach
            t = ballast.ClumpTemplate(centers=(np.asarray(self.template.centers) -
                                               self._centroid) * s,
                                      radii=np.asarray(self.template.radii) * s)
            before = scene.n_spheres
            scene.add_clump(t, center=tuple(c), orientation=tuple(o), material=material)
            groups.append(np.arange(before, scene.n_spheres))
        return groups

    def positions(self, sim, groups):
        return np.asarray(sim.bodies.position)


class AgglomerateKind:
    """Bonded agglomerates made by ``builder(scene, center, d, material, rng) -> indices``."""

    name = "agglomerate"

    def __init__(self, builder):
        self.builder = builder

    def bounding_radius(self, d):
        return 0.5 * d

    def add_all(self, scene, centers, diameters, material, rng):
        return [np.asarray(self.builder(scene, c, d, material, rng))
                for c, d in zip(centers, diameters)]

    def positions(self, sim, groups):
        x = np.asarray(sim.spheres.position)
        return np.array([x[g].mean(axis=0) for g in groups])
