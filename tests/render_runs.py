"""Small run files with chosen contents for the rendering tests, written by `ballast.RunWriter`.

`write_run(path, positions, velocities, radius, ...)` drives the real writer with a scripted
stand-in for `Simulation` (derived from `fakesim.FakeSim`), so the file is exactly what the
solver's writer produces, but every sphere position, velocity, contact and bond is what the
test chose.
"""
from __future__ import annotations

import numpy as np

import ballast
from fakesim import FakeSim, FakeSpheres


class _Bodies:
    def __init__(self, q):
        self.orientation = q
        self.position = np.full((len(q), 3), np.nan)      # not scripted: the fill value


class _Bonds:
    def __init__(self, intact):
        self.intact = intact


class ScriptedSim(FakeSim):
    """Frame ``k`` (step ``k``) shows ``positions[k]``, ``velocities[k]``, ``contacts[k]``."""

    def __init__(self, positions, velocities, radius, walls=(), contacts=None,
                 bond_intact=None, n_bonds=0, body_of=None, agglomerate_of=None,
                 orientation=None, dt=1e-3, wall_offsets=None):
        self.seed, self.dt, self.step = 1, float(dt), 0
        self.max_contacts = 0
        self.P = np.asarray(positions, float)
        self.V = np.asarray(velocities, float)
        n = self.P.shape[1]
        scene = ballast.Scene(gravity=(0.0, 0.0, -9.81))
        scene.add_material("granite", density=2700.0, youngs_modulus=1e9, restitution=0.5)
        scene.add_spheres(self.P[0], np.asarray(radius, float), "granite")
        for w in walls:
            kind = w.pop("type")
            if kind == "plane":
                scene.add_plane(material="granite", **w)
            else:
                scene.add_mesh(w.pop("vertices"), w.pop("triangles"), material="granite", **w)
        self.scene = scene
        self.operations = []
        self._radius = np.asarray(radius, float)
        self._material = np.zeros(n, np.int32)
        self._contacts = contacts
        self._bond_intact = bond_intact
        self.n_bonds = int(n_bonds)
        self._body = body_of
        self._agg = agglomerate_of
        self._orient = orientation
        self._wall_off = None if wall_offsets is None else np.asarray(wall_offsets, float)
        self.n_bodies = 0 if orientation is None else np.asarray(orientation).shape[1]
        self.spheres = self._spheres_at(0)
        self._sync(0)

    def _sync(self, step):
        if self._orient is not None:
            self.bodies = _Bodies(np.asarray(self._orient, float)[step])
        if self.n_bonds:
            self.bonds = _Bonds(np.asarray(self._bond_intact, bool)[step])

    def _spheres_at(self, step):
        s = FakeSpheres(self.P[step], self.V[step], np.zeros_like(self.P[step]), self._radius,
                        self._material)
        if self._body is not None:
            s.body = np.asarray(self._body)
        if self._agg is not None:
            s.agglomerate = np.asarray(self._agg)
        return s

    def advance_to(self, step):
        super().advance_to(step)
        self._sync(self.step)

    def wall_positions(self):
        ref = np.array([w.point if hasattr(w, "normal") else w.vertices.mean(axis=0)
                        for w in self.scene.walls]).reshape(-1, 3)
        if self._wall_off is not None:      # (F, W, 3) translation of each wall per frame
            ref = ref + self._wall_off[self.step]
        return ref

    def wall_forces(self):
        return np.zeros((self.n_walls, 3))

    def wall_displacements(self):
        return np.zeros((self.n_walls, 3))

    def contacts_at(self, step):
        if self._contacts is None:
            return {"i": np.zeros(0, np.int64), "j": np.zeros(0, np.int64),
                    "point": np.zeros((0, 3)), "normal_force": np.zeros((0, 3)),
                    "tangential_force": np.zeros((0, 3)), "bonded": np.zeros(0, bool)}
        c = self._contacts[step]
        m = len(c["i"])
        out = {"i": np.asarray(c["i"], np.int64), "j": np.asarray(c["j"], np.int64),
               "normal_force": np.asarray(c["normal_force"], float).reshape(m, 3),
               "tangential_force": np.zeros((m, 3)),
               "bonded": np.asarray(c.get("bonded", np.zeros(m, bool)), bool)}
        out["point"] = 0.5 * (self.P[step][out["i"]] + self.P[step][np.maximum(out["j"], 0)])
        return out

    def checkpoint_at(self, step):
        return {"position": self.P[step], "velocity": self.V[step],
                "angular_velocity": np.zeros_like(self.P[step]),
                "contact_pair": np.zeros((0, 2), np.int64),
                "tangential_spring": np.zeros((0, 3)), "rolling_spring": np.zeros((0, 3, 3)),
                "bond_intact": np.zeros(0, bool),
                "scalars": {"step": int(step), "time": self.time_at(step), "dt": self.dt}}


def write_run(path, positions, velocities=None, radius=0.01, **kw):
    """Write a run file whose frame ``k`` holds ``positions[k]`` (F, N, 3) [m]."""
    P = np.asarray(positions, float)
    if P.ndim == 2:
        P = P[None]
    V = np.zeros_like(P) if velocities is None else np.asarray(velocities, float).reshape(P.shape)
    r = np.broadcast_to(np.asarray(radius, float), (P.shape[1],)).copy()
    sim = ScriptedSim(P, V, r, **kw)
    sim.add(ballast.RunWriter(path, every=1, checkpoint_every=0))
    if len(P) > 1:
        sim.run(len(P) - 1)
    else:
        sim.run(0)
    sim.operations[0].close()
    return path
