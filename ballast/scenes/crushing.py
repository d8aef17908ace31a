"""Crushing test: breakable agglomerate ballast in a cylinder loaded by a platen.

Each stone is an agglomerate of small spheres on a jittered close-packed lattice inside a
sphere of diameter d, joined to its touching neighbours by parallel bonds
(``scene.add_bond(i, j, model="parallel", ...)``, DESIGN.md sec. 3, the bonds work of issue 4).
The agglomerates are packed in a `Cylinder` (spheres of diameter d as stand-ins during
deposition, `ballast.scenes.specimen.generate`), replaced by their agglomerates, and a rigid
platen (a plane ``platen``) descends at constant speed to the final axial strain
(default 8 %, covering the original study's 0.009-0.076). The run file records the platen
force (history ``wall_force``), its displacement, and every bond break (events group), so
axial stress = F / (pi R^2), axial strain = platen travel / specimen height, and broken bonds
vs strain follow from the file (`crushing_metrics`).

Bond strengths are scene inputs: ballast.md 5.3 gives no published bond values; calibrate them
on single-agglomerate crushing (target Weibull modulus 2-4 and sigma37 ~ d^-1.3, Chen et al.
2023).

Status: the scene builder below is written against the bond API of DESIGN.md sec. 3; it needs
``Scene.add_bond`` and ``Simulation.bonds`` from the bonds branch and raises a clear error
without them.

Example
-------
>>> import numpy as np
>>> from ballast.scenes.crushing import agglomerate_layout
>>> c, r, pairs = agglomerate_layout(0.04, 0.0025, np.random.default_rng(0))
>>> bool(len(c) > 200 and np.all(np.linalg.norm(c, axis=1) + r <= 0.02 + 1e-12))
True
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import InputError


def agglomerate_layout(d, sub_radius, rng, jitter=0.05):
    """Sub-sphere centres (relative to the stone's centre) [m], radii [m] and the bonded pairs
    (touching neighbours) of one agglomerate of diameter ``d`` [m].

    Sub-spheres of radius ``sub_radius`` sit on a face-centred cubic lattice (contact
    distance 2 r), shrunk by ``jitter`` of r at random so the stones are not all alike;
    those whose sphere lies inside the stone's sphere are kept."""
    r = float(sub_radius)
    R = 0.5 * float(d)
    if not (0 < r < R):
        raise InputError(f"expected 0 < sub_radius < d/2, got {sub_radius!r}", None, None,
                         "sub_radius")
    a = 2 * math.sqrt(2) * r            # fcc cube edge for touching spheres of radius r
    n = int(math.ceil(R / a)) + 1
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]]) * a
    g = np.arange(-n, n + 1) * a
    cells = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    pts = (cells[:, None, :] + basis[None]).reshape(-1, 3)
    pts = pts + (rng.random(3) - 0.5) * a          # random lattice offset
    radii = r * (1 - jitter * rng.random(len(pts)))
    keep = np.linalg.norm(pts, axis=1) + radii <= R
    pts, radii = pts[keep], radii[keep]
    from scipy.spatial import cKDTree
    pairs = np.array(sorted(cKDTree(pts).query_pairs(2 * r * 1.001)), dtype=np.int64).reshape(-1, 2)
    return pts, radii, pairs


def agglomerate_builder(sub_radius, bond):
    """A builder for `ballast.scenes.kinds.AgglomerateKind`: ``bond`` holds the keyword
    arguments of ``scene.add_bond`` (model, radius_multiplier, stiffnesses [Pa/m],
    strengths [Pa])."""
    def build(scene, center, d, material, rng):
        if not hasattr(scene, "add_bond"):
            raise InputError("the crushing test needs Scene.add_bond (the bonds work, issue 4)",
                             None, None, "bond")
        c, r, pairs = agglomerate_layout(d, sub_radius, rng)
        idx = scene.add_spheres(np.asarray(center) + c, r, material)
        for i, j in pairs:
            scene.add_bond(int(idx[i]), int(idx[j]), **bond)
        return idx
    return build


def build(specimen, material, wall_material, sub_radius, bond, strain_rate=0.5,
          final_strain=0.08, seed=1, dt_factor=0.2, local_damping=0.3, progress=False):
    """The crushing test on a packed ``specimen`` (spheres in a `Cylinder` region).

    Returns ``(sim, platen_speed [m/s], steps, info)``; the platen starts on the top stone
    and moves down at ``strain_rate * height`` [m/s] (quasi-static: 0.5 /s, with local
    damping) until ``final_strain``.
    """
    import ballast
    from .specimen import build_scene, stable_dt
    if not hasattr(ballast.Scene, "add_bond"):
        raise InputError("the crushing test needs Scene.add_bond (bonds work, issue 4, not "
                         "merged yet)", None, None, "bond")
    if final_strain < 0.08:
        raise InputError(f"expected a final strain >= 0.08, got {final_strain!r}", None, None,
                         "final_strain")
    cyl = specimen.region
    rng = np.random.default_rng(seed)
    top = float(np.max(specimen.centers[:, 2] + specimen.radii))
    height = top - cyl.z0
    sc = build_scene(cyl.with_top(top + 0.01), material, wall_material)
    b = agglomerate_builder(sub_radius, bond)
    for c, r in zip(specimen.centers, specimen.radii):
        b(sc, c, 2 * r, "ballast", rng)
    v = strain_rate * height
    sc.add_plane(point=(0, 0, top), normal=(0, 0, -1), material="wall", name="platen",
                 motion=ballast.scene.ConstantVelocity((0, 0, -v)))
    sim = ballast.Simulation(sc, seed=seed, dt=stable_dt(None, sc, dt_factor),
                             local_damping=local_damping, progress=progress)
    steps = int(math.ceil(final_strain / strain_rate / sim.dt))
    info = dict(height=height, area=math.pi * cyl.radius ** 2, platen="platen",
                strain_rate=strain_rate, final_strain=final_strain)
    return sim, v, steps, info


def crushing_metrics(path):
    """Axial strain, stress [Pa] and broken-bond count per history sample of a crushing run."""
    import json
    import h5py
    with h5py.File(path, "r") as f:
        info = json.loads(f.attrs["crushing_test"])
        names = [n.decode() if isinstance(n, bytes) else str(n) for n in f["wall_name"][()]]
        k = names.index(info["platen"])
        h = f["history"]
        strain = -h["wall_displacement"][:, k, 2] / info["height"]
        stress = h["wall_force"][:, k, 2] / info["area"]   # bed pushes the platen up
        broken = h["broken_bonds"][()]
    return {"strain": strain, "stress": stress, "broken_bonds": broken}
