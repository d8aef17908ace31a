"""`FakeSim`: a stand-in for `ballast.Simulation` with the interface the run writer reads.

Every value it reports is a pure function of ``(seed, step)`` (random numbers drawn from a
generator seeded with both), so a test can recompute exactly what a file must hold at any step
without keeping a log, and a test in another process can do the same. Nothing is physical:
the arrays only have the right shapes, dtypes and a varying number of contacts per step
(zero at some steps), which is what writer and reader tests need.

>>> sim = FakeSim(n_spheres=4)
>>> sim.run(10)
>>> sim.step, sim.spheres.position.shape
(10, (4, 3))
"""
from __future__ import annotations

import numpy as np

import ballast

WALL_NAMES = ("floor", "lid", "left", "right", "front", "back")


class FakeSpheres:
    """The ``sim.spheres`` view: position, velocity, angular_velocity (N, 3); radius, material."""

    def __init__(self, position, velocity, angular_velocity, radius, material):
        self.position = position
        self.velocity = velocity
        self.angular_velocity = angular_velocity
        self.radius = radius
        self.material = material


class FakeSim:
    """Deterministic fake simulation: N spheres of two materials, W named planes.

    ``run(steps)`` fires operations the way `ballast.Simulation.run` does: it jumps to the
    nearest step any operation asked for (`next_step`), calls `act` on the operations due
    there, and calls `finish` on all of them when the run ends.
    """

    def __init__(self, n_spheres=12, n_walls=2, seed=3, dt=1e-4, step=0, max_contacts=9):
        self.seed, self.dt, self.step = int(seed), float(dt), int(step)
        self.max_contacts = int(max_contacts)
        scene = ballast.Scene(gravity=(0.0, 0.0, -9.81))
        scene.add_material("granite", density=2700.0, youngs_modulus=1e9, restitution=0.5)
        scene.add_material("steel", density=7800.0, youngs_modulus=2e11, restitution=0.8)
        rng = np.random.default_rng([self.seed, 99])
        half = n_spheres // 2
        centers = rng.random((n_spheres, 3))
        radii = 0.01 + 0.01 * rng.random(n_spheres)
        scene.add_spheres(centers[:half], radii[:half], "granite")
        scene.add_spheres(centers[half:], radii[half:], "steel")
        for k in range(n_walls):
            scene.add_plane(point=(0, 0, k), normal=(0, 0, 1 if k % 2 == 0 else -1),
                            material="steel", name=WALL_NAMES[k % 6] + ("" if k < 6 else str(k)))
        self.scene = scene
        self.operations = []
        self._radius = scene.spheres["radius"].copy()
        self._material = scene.spheres["material"].astype(np.int32)
        self.spheres = self._spheres_at(self.step)

    # ---- what the writer reads
    @property
    def time(self):
        return self.time_at(self.step)

    @property
    def n_spheres(self):
        return len(self._radius)

    @property
    def n_walls(self):
        return len(self.scene.walls)

    def wall_positions(self):
        return self._rng(2).normal(size=(self.n_walls, 3))

    def wall_forces(self):
        return self._rng(3).normal(size=(self.n_walls, 3)) * 1e3

    def wall_displacements(self):
        return self._rng(4).normal(size=(self.n_walls, 3)) * 1e-3

    def contacts(self):
        return self.contacts_at(self.step)

    def energies(self):
        v = self.spheres.velocity
        return {"kinetic": 0.5 * float(np.sum(v * v)), "elastic": float(self.step) * 1e-3}

    def checkpoint_layout(self):
        return {"position": (np.dtype(np.float64), (3,)),
                "velocity": (np.dtype(np.float64), (3,)),
                "angular_velocity": (np.dtype(np.float64), (3,)),
                "contact_pair": (np.dtype(np.int64), (2,)),
                "tangential_spring": (np.dtype(np.float64), (3,)),
                "rolling_spring": (np.dtype(np.float64), (3, 3)),
                "bond_intact": (np.dtype(bool), ())}

    def checkpoint_state(self):
        return self.checkpoint_at(self.step)

    def run_info(self):
        return {"version": ballast.__version__, "threads": 1, "contact_law": "linear",
                "core": "fake"}

    # ---- expected values at any step (used by the tests)
    def time_at(self, step):
        return step * self.dt

    def _rng(self, stream, step=None):
        return np.random.default_rng([self.seed, self.step if step is None else step, stream])

    def _spheres_at(self, step):
        rng = self._rng(0, step)
        n = self.n_spheres
        return FakeSpheres(rng.normal(size=(n, 3)), rng.normal(size=(n, 3)),
                           rng.normal(size=(n, 3)), self._radius, self._material)

    def spheres_at(self, step):
        return self._spheres_at(step)

    def n_contacts_at(self, step):
        return (7 * step + step // 10 + 3) % (self.max_contacts + 1)

    def contacts_at(self, step):
        rng = self._rng(1, step)
        c = self.n_contacts_at(step)
        n, w = max(self.n_spheres, 1), max(self.n_walls, 1)
        i = rng.integers(0, n, c).astype(np.int64)
        other = rng.integers(0, n, c)
        wall = -(rng.integers(0, w, c) + 1)
        j = np.where((rng.random(c) < 0.3) & (self.n_walls > 0), wall, other).astype(np.int64)
        return {"i": i, "j": j, "point": rng.normal(size=(c, 3)),
                "normal_force": rng.normal(size=(c, 3)),
                "tangential_force": rng.normal(size=(c, 3)),
                "bonded": rng.random(c) < 0.2}

    def checkpoint_at(self, step):
        s = self._spheres_at(step)
        rng = self._rng(5, step)
        c = self.n_contacts_at(step)
        return {"position": s.position, "velocity": s.velocity,
                "angular_velocity": s.angular_velocity,
                "contact_pair": rng.integers(-5, 2**40, (c, 2)).astype(np.int64),
                "tangential_spring": rng.normal(size=(c, 3)),
                "rolling_spring": rng.normal(size=(c, 3, 3)),
                "bond_intact": rng.random(c) < 0.5,
                "scalars": {"step": int(step), "time": self.time_at(step), "dt": self.dt}}

    # ---- driving
    def add(self, op):
        self.operations.append(op)
        op.attach(self)
        return op

    def advance_to(self, step):
        self.step = int(step)
        self.spheres = self._spheres_at(self.step)

    def run(self, steps):
        target = self.step + int(steps)
        for op in self.operations:
            op.start(self)
        try:
            while self.step < target:
                due = [op.next_step(self.step) for op in self.operations]
                nxt = min([d for d in due if d is not None] + [target])
                self.advance_to(nxt)
                for op, d in zip(self.operations, due):
                    if d == self.step:
                        op.act(self)
        finally:
            for op in self.operations:
                op.finish(self)
