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
    """The ``sim.spheres`` view: position, velocity, angular_velocity (N, 3); radius, material;
    body (rigid body of each sphere, -1 free) and agglomerate (-1 none), all -1 unless
    given."""

    def __init__(self, position, velocity, angular_velocity, radius, material, body=None,
                 agglomerate=None):
        self.position = position
        self.velocity = velocity
        self.angular_velocity = angular_velocity
        self.radius = radius
        self.material = material
        n = len(radius)
        self.body = np.full(n, -1, np.int64) if body is None else body
        self.agglomerate = np.full(n, -1, np.int64) if agglomerate is None else agglomerate


class _View:
    """``sim.bodies`` / ``sim.bonds``: attributes computed for the current step."""

    def __init__(self, **values):
        self.__dict__.update(values)


class FakeSim:
    """Deterministic fake simulation: N spheres of two materials, W named planes.

    ``run(steps)`` fires operations the way `ballast.Simulation.run` does: it jumps to the
    nearest step any operation asked for (`next_step`), calls `act` on the operations due
    there, and calls `finish` on all of them when the run ends.
    """

    def __init__(self, n_spheres=12, n_walls=2, seed=3, dt=1e-4, step=0, max_contacts=9,
                 centers=None, radii=None, n_bodies=0, n_bonds=0, body=None, agglomerate=None,
                 script=None, bond_pairs=None):
        """``centers``/``radii`` replace the random spheres of the scene; ``n_bodies``,
        ``n_bonds``, ``body`` (N,), ``agglomerate`` (N,) give the clump and bond dimensions;
        ``script`` maps a quantity to a function ``f(sim, step)`` that replaces the random
        value: ``position``, ``velocity``, ``contacts`` (dict as `contacts_at`),
        ``wall_position``, ``wall_force``, ``wall_displacement`` (W, 3), ``orientation``
        (B, 4), ``bond_intact`` (n_bonds,) bool. ``bond_pairs`` (n_bonds, 2): the spheres of
        each bond (default sphere k % N with (k + 1) % N); the bond table the writer reads
        also has model "parallel", radius 1 mm and strengths 1 MPa. Without them the fake is
        as before."""
        self.seed, self.dt, self.step = int(seed), float(dt), int(step)
        self.max_contacts = int(max_contacts)
        self.script = dict(script or {})
        self.n_bodies, self.n_bonds = int(n_bodies), int(n_bonds)
        self._bond_pairs = None if bond_pairs is None else np.asarray(bond_pairs, np.int64)
        scene = ballast.Scene(gravity=(0.0, 0.0, -9.81))
        scene.add_material("granite", density=2700.0, youngs_modulus=1e9, restitution=0.5)
        scene.add_material("steel", density=7800.0, youngs_modulus=2e11, restitution=0.8)
        rng = np.random.default_rng([self.seed, 99])
        if centers is not None:
            centers = np.asarray(centers, float).reshape(-1, 3)
            n_spheres = len(centers)
        half = n_spheres // 2
        if centers is None:
            centers = rng.random((n_spheres, 3))
            radii = 0.01 + 0.01 * rng.random(n_spheres)
        else:
            half = n_spheres
            radii = np.broadcast_to(np.asarray(radii, float), (n_spheres,)).copy()
        self._body = None if body is None else np.asarray(body, np.int64)
        self._agglomerate = None if agglomerate is None else np.asarray(agglomerate, np.int64)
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
        if "wall_position" in self.script:
            return np.asarray(self.script["wall_position"](self, self.step), float)
        return self._rng(2).normal(size=(self.n_walls, 3))

    def wall_forces(self):
        if "wall_force" in self.script:
            return np.asarray(self.script["wall_force"](self, self.step), float)
        return self._rng(3).normal(size=(self.n_walls, 3)) * 1e3

    def wall_displacements(self):
        if "wall_displacement" in self.script:
            return np.asarray(self.script["wall_displacement"](self, self.step), float)
        return self._rng(4).normal(size=(self.n_walls, 3)) * 1e-3

    @property
    def script(self):
        # subclasses that do not call __init__ (tests/render_runs.py) have no script
        return self.__dict__.get("_script", {})

    @script.setter
    def script(self, value):
        self.__dict__["_script"] = value

    @property
    def bodies(self):
        if "_bodies" in self.__dict__:        # set by a subclass
            return self.__dict__["_bodies"]
        if "orientation" in self.script:
            q = np.asarray(self.script["orientation"](self, self.step), float)
        else:
            q = self._rng(6).normal(size=(self.n_bodies, 4))
            q /= np.maximum(np.linalg.norm(q, axis=1, keepdims=True), 1e-300)
        # centroids are not scripted: NaN, the run file's fill value
        return _View(orientation=q.reshape(self.n_bodies, 4),
                     position=np.full((self.n_bodies, 3), np.nan))

    @bodies.setter
    def bodies(self, value):
        self.__dict__["_bodies"] = value

    @property
    def bonds(self):
        if "_bonds" in self.__dict__:
            return self.__dict__["_bonds"]
        if "bond_intact" in self.script:
            intact = np.asarray(self.script["bond_intact"](self, self.step), bool)
        else:
            intact = self._rng(7).random(self.n_bonds) < 0.9
        nb = self.n_bonds
        pairs = self.__dict__.get("_bond_pairs")
        if pairs is None:
            k = np.arange(nb)
            pairs = np.column_stack([k % max(self.n_spheres, 1), (k + 1) % max(self.n_spheres, 1)])
        return _View(intact=intact.reshape(nb), i=pairs[:, 0], j=pairs[:, 1],
                     model=np.array(["parallel"] * nb), radius=np.full(nb, 1e-3),
                     tensile_strength=np.full(nb, 1e6), shear_strength=np.full(nb, 1e6))

    @bonds.setter
    def bonds(self, value):
        self.__dict__["_bonds"] = value

    def contacts(self):
        return self.contacts_at(self.step)

    @property
    def n_contacts(self):
        return len(self.contacts()["i"])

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

    def template_data(self):
        """No clump templates (the run file's templates group stays empty)."""
        return {}

    def body_static_data(self):
        """No per-body table (template_of, body_mass, body_inertia stay at their fill)."""
        return {}

    def history_values(self):
        """What the operations supply to the history group, as `Simulation.history_values`."""
        out = {}
        for op in self.operations:
            if op.provides:
                out.update(op.history_values(self))
        return out

    # ---- expected values at any step (used by the tests)
    def time_at(self, step):
        return step * self.dt

    def _rng(self, stream, step=None):
        return np.random.default_rng([self.seed, self.step if step is None else step, stream])

    def _spheres_at(self, step):
        rng = self._rng(0, step)
        n = self.n_spheres
        x, v, w = rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
        if "position" in self.script:
            x = np.asarray(self.script["position"](self, step), float).reshape(n, 3)
        if "velocity" in self.script:
            v = np.asarray(self.script["velocity"](self, step), float).reshape(n, 3)
        return FakeSpheres(x, v, w, self._radius, self._material, self._body, self._agglomerate)

    def spheres_at(self, step):
        return self._spheres_at(step)

    def n_contacts_at(self, step):
        if "contacts" in self.script:
            return len(self.script["contacts"](self, step)["i"])
        return (7 * step + step // 10 + 3) % (self.max_contacts + 1)

    def contacts_at(self, step):
        if "contacts" in self.script:
            c = dict(self.script["contacts"](self, step))
            m = len(c["i"])
            for key, shape in (("point", (m, 3)), ("normal_force", (m, 3)),
                               ("tangential_force", (m, 3)), ("bonded", (m,))):
                c[key] = np.zeros(shape) if key not in c else np.asarray(c[key]).reshape(shape)
            return c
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
