"""`Simulation`: owns the state arrays and the operations, and drives the compiled core.

Example
-------
>>> import ballast
>>> scene = ballast.Scene(gravity=(0, 0, -9.81))
>>> _ = scene.add_material("granite", density=2700.0, normal_stiffness=1e6, restitution=0.5)
>>> _ = scene.add_sphere(center=(0, 0, 0.05), radius=0.02, material="granite")
>>> _ = scene.add_plane(point=(0, 0, 0), normal=(0, 0, 1), material="granite", name="floor")
>>> sim = ballast.Simulation(scene, progress=False)
>>> sim.run(time=1.0)
>>> round(float(sim.walls["floor"].force[2] / (sim.total_mass * 9.81)), 3)   # carries its weight
-1.0
"""
from __future__ import annotations

import json
import math
import os
import time as _time

import numpy as np

from ._version import __version__
from . import _core, assemble
from .errors import BallastError, InputError, StabilityError, TimeStepError
from .bodies import BODY_STATE, BodyView
from .bonds import MODEL_NAMES
from .operations import Operation
from .timestep import time_step


class SphereView:
    """Live views of the sphere state: position [m], velocity [m/s], angular_velocity [rad/s],
    force [N], torque [N m], external_force [N] (writable, added every step), radius [m],
    mass [kg], material (index).

    Positions read as a read-only view; assign ``sim.spheres.position = new`` to move spheres
    (the neighbour lists are then rebuilt)."""

    def __init__(self, sim):
        self._sim = sim

    def _ro(self, name):
        a = self._sim._state[name].view()
        a.flags.writeable = False
        return a

    @property
    def position(self):
        return self._ro("x")

    @position.setter
    def position(self, value):
        self._sim._state["x"][...] = value
        self._sim._core.request_build()

    @property
    def velocity(self):
        return self._sim._state["v"]

    @velocity.setter
    def velocity(self, value):
        self._sim._state["v"][...] = value

    @property
    def angular_velocity(self):
        return self._sim._state["w"]

    @angular_velocity.setter
    def angular_velocity(self, value):
        self._sim._state["w"][...] = value

    @property
    def external_force(self):
        return self._sim._state["fext"]

    @external_force.setter
    def external_force(self, value):
        self._sim._state["fext"][...] = value

    @property
    def force(self):
        return self._ro("f")

    @property
    def torque(self):
        return self._ro("t")

    @property
    def radius(self):
        return self._ro("radius")

    @property
    def mass(self):
        return self._ro("mass")

    @property
    def material(self):
        return self._ro("mat")

    @property
    def agglomerate(self):
        """(N,) agglomerate (bonded stone) of each sphere, -1 for none."""
        if getattr(self, "_agg", None) is None:
            agg = np.full(len(self), -1, np.int64)       # clump members are never bonded
            a = self._sim.scene.agglomerate
            agg[:len(a)] = a
            agg.flags.writeable = False
            self._agg = agg
        return self._agg

    @property
    def body(self):
        """(N,) clump (body) index of each sphere, -1 for a free sphere."""
        b = self._sim._bodies
        if b is None:
            return np.full(len(self), -1, np.int32)
        a = b["body"].view()
        a.flags.writeable = False
        return a

    def __len__(self):
        return len(self._sim._state["radius"])


class BondView:
    """Live views of the bonds (empty arrays in a scene without bonds).

    ``intact`` (B,) bool; ``i``, ``j`` sphere indices; ``model`` ("parallel", "contact" or
    "cohesive"); ``radius`` Rb [m]; ``tensile_strength``, ``shear_strength`` ([Pa] parallel and
    cohesive, [N] contact);
    ``force`` (B, 3) [N] and ``moment`` (B, 3) [N m] the bond exerts on sphere j (sphere i
    receives the opposite plus the lever-arm torque); ``stresses()`` -> (sigma, tau) [Pa],
    tension-positive sigma; ``n_broken``."""

    def __init__(self, sim):
        self._sim = sim
        b = sim._bonds
        nb = sim.n_bonds
        self._empty = b is None
        self._nb = nb

    def _get(self, key):
        b = self._sim._bonds
        return b[key] if b is not None else None

    @property
    def intact(self):
        it = self._get("intact")
        if it is None:
            return np.zeros(0, bool)
        v = it.view(np.bool_)
        v.flags.writeable = False
        return v

    @property
    def i(self):
        ij = self._get("ij")
        return np.zeros(0, np.int64) if ij is None else ij[:, 0]

    @property
    def j(self):
        ij = self._get("ij")
        return np.zeros(0, np.int64) if ij is None else ij[:, 1]

    @property
    def model(self):
        m = self._get("model")
        if m is None:
            return np.zeros(0, object)
        return np.array([MODEL_NAMES[c] for c in range(len(MODEL_NAMES))], object)[m]

    def _par(self, k):
        p = self._get("par")
        return np.zeros(0) if p is None else p[:, k]

    @property
    def radius(self):
        return self._par(0)

    @property
    def normal_stiffness(self):
        return self._par(1)

    @property
    def shear_stiffness(self):
        return self._par(2)

    @property
    def tensile_strength(self):
        return self._par(3)

    @property
    def shear_strength(self):
        return self._par(4)

    @property
    def force(self):
        st = self._get("state")
        return np.zeros((0, 3)) if st is None else st[:, 0:3]

    @property
    def moment(self):
        st = self._get("state")
        return np.zeros((0, 3)) if st is None else st[:, 3:6]

    def stresses(self):
        """(sigma, tau) [Pa] of every bond now (broken bonds: 0, 0)."""
        return self._sim._core.bond_stresses(self._nb)

    @property
    def n_broken(self):
        return int(self._nb - np.count_nonzero(self.intact))

    def __len__(self):
        return self._nb


class WallView:
    """One wall: ``force`` [N] exerted on it by the spheres, ``position`` [m] of its reference
    point (a plane's point, a mesh's vertex centroid), ``displacement`` [m] from t = 0."""

    def __init__(self, sim, index):
        self._sim, self.index = sim, index
        self.name = sim.scene.walls[index].name

    @property
    def force(self):
        return self._sim.wall_forces()[self.index]

    @property
    def position(self):
        return self._sim.wall_positions()[self.index]

    @property
    def displacement(self):
        return self._sim.wall_displacements()[self.index]

    def __repr__(self):
        return f"WallView({self.name!r}, force={self.force.tolist()} N)"


class WallsView:
    def __init__(self, sim):
        self._sim = sim

    def __getitem__(self, key):
        if isinstance(key, str):
            key = self._sim.scene.wall_index(key)
        return WallView(self._sim, key)

    def __len__(self):
        return len(self._sim.scene.walls)

    def __iter__(self):
        return (WallView(self._sim, k) for k in range(len(self)))


class Simulation:
    """A running DEM simulation of a `Scene`.

    Parameters
    ----------
    scene : ballast.Scene
    seed : int
        Seed of every random choice made for this run (stored in the run file).
    dt : float or None
        Time step [s]. None applies the rule of `ballast.timestep` (T_bc/50, refined by
        ``icont``). A value above the stability limit raises `TimeStepError` unless
        ``force_dt=True``.
    local_damping : float
        Cundall's non-viscous local damping coefficient in [0, 1) for quasi-static stages.
    threads : int or None
        OpenMP threads (None: ``OMP_NUM_THREADS`` or the runtime default). Results do not
        depend on it: forces are summed in a fixed order (bitwise identical).
    icont : int
        Legacy time-step refinement: ``dt = T/(50 icont)``.
    isearch : int or None
        Largest number of steps between neighbour rebuilds (legacy ``isearch``); rebuilds also
        happen whenever a sphere has moved half the skin.
    skin : float or None
        Verlet skin [m]; default ``scene.skin`` or 10 % of the smallest diameter.
    max_overlap : float
        Overlap, as a fraction of the smaller radius, that stops the run with `StabilityError`.
    impact_velocity : float or None
        Reference speed [m/s] for the Hertz stiffness in the dt rule and for the energy check;
        default max(1 m/s, twice the largest initial speed, wall speeds).
    wall_slots : int
        Wall contacts one sphere can hold at once (legacy ``MAXNB_W``), 1 to
        ``ballast._core.MAX_WALL_SLOTS`` (16).
    progress : bool or None
        Show a progress bar (steps/s, time left) when stderr is a terminal; elsewhere True
        writes a plain line at the start and end of each run or phase, None nothing
        (`ballast.runfile.progress`).
    lever_arm : str
        Lever arm of the tangential force and of the contact-point velocity: ``"contact"``
        (default: from the centre to the contact point, ``R - delta/2`` for sphere pairs,
        ``R - delta`` for walls) or ``"rigid"`` (the radius ``R``, the rigid-sphere answer;
        docs/core.md, "Lever arms").
    grid_levels : int
        Most levels of the neighbour grid (docs/core.md, "Neighbour search"): 0 (default)
        automatic, one per factor 2 in sphere size; 1 the one-level grid with the cell of the
        largest sphere, for comparisons. Results do not depend on it (bitwise).
    """

    def __init__(self, scene, seed=1, dt=None, local_damping=0.0, threads=None, force_dt=False,
                 icont=1, isearch=None, skin=None, max_overlap=0.3, impact_velocity=None,
                 wall_slots=8, progress=None, lever_arm="contact", grid_levels=0,
                 _restart=None):
        from .materials import _finite, _integer
        self.scene = scene
        self.seed = _integer(seed, "seed", "seed")
        self.progress = progress
        self.operations: list[Operation] = []
        _finite(local_damping, "local_damping", lo=0.0, hi=1.0, hi_open=True)
        _finite(max_overlap, "max_overlap", lo=0.0, lo_open=True, hi=1.0, hi_open=True)
        if threads is not None:
            _integer(threads, "threads", "threads")
        icont = _integer(icont, "icont", lo=1)
        if isearch is not None:
            isearch = _integer(isearch, "isearch", lo=0)
        wall_slots = _integer(wall_slots, "wall_slots")     # its range: assemble.core_params
        if skin is not None:
            _finite(skin, "skin", lo=0.0, lo_open=True, kind="length")
        if dt is not None:
            _finite(dt, "dt", lo=0.0, lo_open=True, kind="time step")
        if lever_arm not in _core.LEVER_ARMS:
            raise InputError(f"expected lever_arm in {sorted(_core.LEVER_ARMS)}, got "
                             f"{lever_arm!r}", None, None, "lever_arm")
        self.lever_arm = lever_arm
        if not (0.0 < float(max_overlap) < 1.0):
            raise InputError(f"expected 0 < max_overlap < 1, got {max_overlap!r}", None, None,
                             "max_overlap")
        if not scene.materials:
            raise InputError("the scene has no materials", None, None, "materials")
        if scene.contact_law == "hertz":
            for m in scene.materials:
                if m.youngs_modulus is None:
                    raise InputError(f"material '{m.name}': the Hertz-Mindlin law needs "
                                     "youngs_modulus [Pa]", None, None, "youngs_modulus")
        self.threads = int(threads if threads is not None else _env_threads())
        from .scene import check_initial_overlaps
        check_initial_overlaps(scene, max_overlap)
        sa = assemble.sphere_arrays(scene)
        st = sa.state
        self._n_free = sa.n_free
        self._bodies = sa.bodies
        self._state = st
        self.total_mass = sa.total_mass
        n = len(st["radius"])
        radius = st["radius"]

        speeds = [np.linalg.norm(st["v"], axis=1).max() if n else 0.0]
        speeds += assemble.wall_speeds(scene)
        self.impact_velocity = float(impact_velocity or max(1.0, 2 * max(speeds)))

        self.icont = int(icont)
        self.timestep = time_step(scene, icont=self.icont, impact_velocity=self.impact_velocity)
        if dt is None:
            dt = self.timestep.dt
        else:
            dt = float(dt)
            if not (dt > 0 and math.isfinite(dt)):
                raise InputError(f"expected a positive time step [s], got {dt!r}", None, None, "dt")
            if dt > self.timestep.dt_crit and not force_dt:
                raise TimeStepError(
                    f"dt = {dt:.6g} s is above the stability limit {self.timestep.dt_crit:.6g} s "
                    f"(set by the {self.timestep.critical}); the rule gives "
                    f"{self.timestep.dt:.6g} s. Pass force_dt=True to run anyway.")
        self._dt = dt

        if skin is None:
            skin = scene.skin if scene.skin is not None else (
                0.2 * float(radius.min()) if n else 1e-3)
        self.skin = float(skin)
        if not (self.skin > 0):
            raise InputError(f"expected a positive skin [m], got {skin!r}", None, None, "skin")

        wa = assemble.wall_arrays(scene)
        pp, pw = assemble.pair_tables(scene)
        floor = assemble.energy_floor(st["x"], radius, self.total_mass, scene.gravity,
                                      self.impact_velocity)
        self.isearch = int(isearch or 0)
        self.wall_slots = int(wall_slots)
        params = assemble.core_params(scene, dt, self.skin, max_overlap, floor, self.isearch,
                                      self.threads, self.wall_slots, local_damping,
                                      self.lever_arm)
        self.max_overlap = float(max_overlap)
        self.local_damping = float(local_damping)
        self._wall_ref = wa.reference
        t0, step0 = (0.0, 0) if _restart is None else (_restart["time"], _restart["step"])
        self._core = _core.Core(st, wa.records, wa.tri, wa.tri_wall, pp, pw, params, float(t0),
                                int(step0))
        if not (isinstance(grid_levels, (int, np.integer)) and
                0 <= grid_levels <= _core.GRID_MAX_LEVELS):
            raise InputError(f"expected 0 <= grid_levels <= {_core.GRID_MAX_LEVELS} (an "
                             f"integer), got {grid_levels!r}", None, None, "grid_levels")
        self._core.set_grid_levels(int(grid_levels))
        self._off0 = np.array([assemble.motion_offset(w.motion, 0.0)
                               for w in scene.walls]).reshape(-1, 3)
        self._bonds = None
        self.bond_events = _empty_events()
        if len(scene.bonds):
            self._bonds = assemble.bond_arrays(scene, st["x"], _restart)
            self._core.set_bonds(self._bonds)
        if self._bodies is not None:
            if _restart is not None:
                for k in BODY_STATE:
                    self._bodies[k][...] = _restart["body_" + k]
            self._core.set_bodies(self._bodies)
        #: states of operations read from a checkpoint, by key, not yet claimed by `add`
        self.restored_operations = {}
        if _restart is None:
            self._guard(self._core.init_forces)
        else:
            for k in ("x", "v", "w", "f", "t", "fext"):
                st[k][...] = _restart[k]
            self._guard(self._core.import_history, _restart["history"])
            for k, row in enumerate(_restart.get("wall_motion", ())):
                self._core.set_wall_motion(k, int(row[0]), row[1:])
            # the contacts in force (contacts(), wall forces, elastic energy of the first frame
            # and sample) are evaluated once at the restored state, without advancing any
            # spring; the forces the next step starts from are then the checkpoint's again
            self._guard(self._core.init_forces)
            for k in ("f", "t"):
                st[k][...] = _restart[k]
            if self._bodies is not None:
                for k in BODY_STATE:
                    self._bodies[k][...] = _restart["body_" + k]
            if self._bonds is not None:
                self._bonds["state"][...] = _restart["bond_state"]
                self._bonds["intact"][...] = np.asarray(_restart["bond_intact"]).astype(np.uint8)
            self.restored_operations = dict(_restart.get("operations", {}))
        self.spheres = SphereView(self)
        self.bodies = BodyView(self)
        self.walls = WallsView(self)
        self.bonds = BondView(self)
        self.wall_time = 0.0

    # ------------------------------------------------------------------ properties
    @property
    def dt(self):
        """Time step [s]."""
        return self._dt

    @property
    def time(self):
        """Simulated time [s]."""
        return self._core.time

    @property
    def step(self):
        """Steps taken since t = 0."""
        return self._core.step

    @property
    def n_spheres(self):
        return len(self._state["radius"])

    @property
    def n_bonds(self):
        """Number of bonds (intact or broken)."""
        return len(self.scene.bonds)

    @property
    def n_bodies(self):
        """Number of rigid clumps."""
        return 0 if self._bodies is None else len(self._bodies["mass"])

    def body_static_data(self):
        """Per-body arrays of the run file: template_of, body_mass, body_inertia."""
        if not self.n_bodies:
            return {}
        b = self._bodies
        return {"template_of": b["template"].astype(np.int64), "body_mass": b["mass"].copy(),
                "body_inertia": b["inertia"].copy()}

    def template_data(self):
        """The run file's templates group: names, member offsets in the body frame, radii."""
        if not self.n_bodies:
            return {}
        names, start, count, centers, radii = [], [], [], [], []
        for t in self.scene.templates:
            dens = [self.scene.materials[c["material"]].density for c in self.scene.clumps
                    if self.scene.templates[c["template"]] is t]
            _, _, local, _, _ = t.body_frame(dens[0] if dens else 1000.0)
            names.append(str(t.name))
            start.append(sum(count))
            count.append(len(t))
            centers.append(local)
            radii.append(t.radii)
        return {"template_name": np.array(names, dtype=object),
                "member_start": np.array(start, np.int64),
                "member_count": np.array(count, np.int64),
                "member_center": np.vstack(centers), "member_radius": np.concatenate(radii)}

    @property
    def n_walls(self):
        return len(self.scene.walls)

    @property
    def neighbour_builds(self):
        return self._core.nbuilds

    # ------------------------------------------------------------------ operations
    def add(self, operation):
        """Add an operation (a `RunWriter`, a load, a `Callback`); returns it.

        On a simulation made by `restart`, an operation whose `key` has state in the
        checkpoint (``restored_operations``) gets that state (``restore``) and resumes (``resume``)
        instead of being attached afresh: re-add a restarted run's operations, built as
        before, before its first `run`.
        """
        if not isinstance(operation, Operation):
            raise TypeError(f"expected a ballast Operation, got {type(operation).__name__}")
        key = operation.key
        for other in self.operations:
            if key is not None and other.key == key:
                raise ValueError(f"two operations with the key {key!r}")
            clash = set(operation.provides) & set(other.provides)
            if clash:
                raise ValueError(f"two operations provide the history variable "
                                 f"{sorted(clash)[0]!r}")
        self.operations.append(operation)
        state = self.restored_operations.pop(key, None) if key is not None else None
        if state is None:
            operation.attach(self)
        else:
            operation.restore(state)
            operation.resume(self)
        return operation

    def history_values(self):
        """The run file's history variables the operations supply now ({name: value}, each
        name declared in its operation's ``provides``)."""
        out = {}
        for op in self.operations:
            if not op.provides:
                continue
            vals = dict(op.history_values(self))
            extra = set(vals) - set(op.provides)
            if extra:
                raise ValueError(f"{type(op).__name__} gave the history value "
                                 f"{sorted(extra)[0]!r} it does not declare in provides")
            out.update(vals)
        return out

    def run(self, steps=None, time=None, progress=None):
        """Advance the simulation by ``steps`` steps or by ``time`` [s] of simulated time.

        Loop order: every operation's ``start`` is called; then, repeatedly, the core advances
        (in one C call, GIL released) to the nearest step at which an operation is due (or the
        end), each step being half kick, drift, neighbour rebuild when needed, forces, half kick
        and stability checks; at that step every due operation's ``act`` runs in the order the
        operations were added. Finally (also on an exception or Ctrl-C) every operation's
        ``finish`` runs, so files are flushed and valid. A Ctrl-C (SIGINT, in the main thread
        with Python's default handler) is taken at the end of the current C call, about 0.2 s
        at most, and raised there as KeyboardInterrupt; a second one interrupts at once.

        Raises `StabilityError` if the integration blows up.
        """
        from .materials import _finite, _integer
        if (steps is None) == (time is None):
            raise InputError("give exactly one of steps= or time= [s]", None, None, "steps")
        if time is not None:
            _finite(time, "time", lo=0.0, kind="time")
            steps = int(math.ceil(time / self._dt - 1e-9))
        steps = _integer(steps, "steps", lo=0, whole_reals=True)
        target = self.step + steps
        show = self.progress if progress is None else progress
        bar = None
        if steps > 0:
            # a bar on a terminal only; True also writes a line per phase into a log
            from .runfile.progress import bar as progress_bar
            bar = progress_bar(steps, "step", desc="run", enabled=show)
        for op in self.operations:
            op.start(self)
        chunk = 16
        t_start = _time.perf_counter()
        sigint = _DeferredInterrupt()
        try:
            while self.step < target:
                sigint.check()
                due = [op.next_step(self.step) for op in self.operations]
                nxt = min([d for d in due if d is not None and d > self.step] + [target])
                todo = min(nxt - self.step, chunk)
                t0 = _time.perf_counter()
                self._guard(self._core.advance, todo)
                if self._bonds is not None:
                    self._drain_events()
                el = _time.perf_counter() - t0
                # keep each C call near 0.2 s so Ctrl-C and the bar respond promptly
                chunk = max(1, min(chunk * 4, int(todo * 0.2 / el) if el > 0 else chunk * 4))
                if bar is not None:
                    bar.update(todo)
                if self.step == nxt:
                    for op, d in zip(self.operations, due):
                        if d == nxt:
                            op.act(self)
            sigint.check()
        finally:
            pending = sigint.restore()   # a Ctrl-C after the last check is not lost
            self.wall_time += _time.perf_counter() - t_start
            if bar is not None:
                bar.close()
            for op in self.operations:
                op.finish(self)
            if pending:
                raise KeyboardInterrupt

    def _drain_events(self):
        """Move the core's break events into ``bond_events`` and every writer's events group."""
        ev = self._core.drain_bond_events()
        if not len(ev["bond"]):
            return
        self.bond_events = {k: np.concatenate([self.bond_events[k], ev[k]])
                            for k in self.bond_events}
        for op in self.operations:
            op.bond_events(ev)

    def _guard(self, fn, *args):
        try:
            fn(*args)
        except _core.CoreError as exc:
            if exc.kind in ("nan", "energy", "overlap"):
                safe = self.timestep.dt if self._dt > self.timestep.dt * 1.0000001 else 0.5 * self._dt
                detail = {"energy": f"kinetic energy grew {exc.value:.3g}x in "
                                    f"100 steps",
                          "overlap": f"overlap {exc.value:.3g} of the radius (limit "
                                     f"{self.max_overlap:g})",
                          "nan": ""}[exc.kind]
                raise StabilityError(exc.kind, exc.step, exc.particle, safe, detail) from None
            if exc.kind == "extent":
                # the grid cannot be sized over such positions (neighbor.c check_extent)
                raise InputError(f"sphere {exc.particle}: coordinate {exc.value!r} [m] at step "
                                 f"{exc.step} is not finite or too far from the other "
                                 "spheres for the neighbour grid (the spheres may span at "
                                 "most 2**40 times the smallest sphere's diameter plus the "
                                 "skin)", None, None, "center") from None
            if exc.kind == "wall_slots":
                msg = (f"sphere {exc.particle} touches {int(exc.value)} wall features at step "
                       f"{exc.step}, more than wall_slots allows")
                leg = getattr(self.scene, "legacy", None) or {}
                if "MAXNB_W" in leg:
                    # the slots came from a parameter file: name its key (a sphere in a
                    # corner of the box touches the floor and two sides)
                    raise InputError(f"{msg} (MAXNB_W = {leg['MAXNB_W']}; a sphere in a "
                                     "corner of the structure touches 3 walls, and more "
                                     "triangles where they meet)", self.scene.legacy_file,
                                     (getattr(self.scene, "legacy_lines", None) or {}).get(
                                         "MAXNB_W"), "MAXNB_W") from None
                raise BallastError(msg) from None
            raise

    # ------------------------------------------------------------------ state queries
    def contacts(self):
        """Contacts in force now: dict of ``i``, ``j`` (sphere, or wall as -(wall+1)),
        ``point`` [m], ``normal_force`` [N], ``tangential_force`` [N] (forces on sphere i),
        ``bonded``."""
        c = self._core.contacts()
        c["bonded"] = np.zeros(len(c["i"]), dtype=bool)
        if self._bonds is not None and len(c["i"]):
            ij = self._bonds["ij"][self._bonds["intact"] == 1]
            n = self.n_spheres
            keys = np.minimum(ij[:, 0], ij[:, 1]) * n + np.maximum(ij[:, 0], ij[:, 1])
            sel = c["j"] >= 0
            c["bonded"][sel] = np.isin(c["i"][sel] * n + c["j"][sel], keys)
        return c

    @property
    def n_contacts(self):
        """Number of contacts in force now (sphere pairs and wall contacts)."""
        return self._core.count_contacts()

    def wall_forces(self):
        """(W, 3) total force [N] exerted by the spheres on each wall."""
        return self._core.wall_forces()

    def wall_displacements(self):
        """(W, 3) translation [m] of each wall since t = 0."""
        return self._core.wall_offsets() - self._off0

    def wall_positions(self):
        """(W, 3) reference point [m] of each wall now (plane point, mesh vertex centroid)."""
        return self._wall_ref + self._core.wall_offsets()

    def set_wall_velocity(self, wall, velocity):
        """Move a wall (name or index) at ``velocity`` (3,) [m/s] from now on.

        The wall continues from where it is (no jump): its motion becomes a constant velocity
        whose offset at t = 0 is chosen so that the current position is kept. Servos call this
        every few steps. The change is not stored in the scene; the checkpoint keeps it (array
        ``wall_motion``) and `restart` gives it back.

        >>> import ballast
        >>> sc = ballast.Scene(gravity=(0, 0, 0))
        >>> _ = sc.add_material("m", density=1000.0, normal_stiffness=1e4)
        >>> _ = sc.add_sphere(center=(0, 0, 1), radius=0.1, material="m")
        >>> _ = sc.add_plane(point=(0, 0, 0), normal=(0, 0, 1), material="m", name="floor")
        >>> sim = ballast.Simulation(sc, progress=False)
        >>> sim.set_wall_velocity("floor", (0, 0, 0.5))
        >>> sim.run(steps=100)
        >>> bool(abs(sim.walls["floor"].displacement[2] - 0.5 * sim.time) < 1e-12)
        True
        """
        k = self.scene.wall_index(wall) if isinstance(wall, str) else int(wall)
        if not 0 <= k < self.n_walls:
            raise InputError(f"no wall {wall!r} (the scene has {self.n_walls} walls)", None,
                             None, "wall")
        v = np.asarray(velocity, dtype=np.float64).reshape(-1)
        if v.shape != (3,) or not np.all(np.isfinite(v)):
            raise InputError(f"expected a finite velocity of 3 numbers [m/s], got {velocity!r}",
                             None, None, "velocity")
        off = self._core.wall_offsets()[k]
        mp = np.zeros(_core.MOTION_NPAR)
        mp[:3] = v
        mp[3:6] = off - v * self.time
        self._core.set_wall_motion(k, _core.MOTION_VELOCITY, mp)

    def energies(self):
        """Kinetic (translation + rotation) and elastic (springs) energy [J]."""
        ke, el = self._core.energies()
        return {"kinetic": ke, "elastic": el}

    def run_info(self):
        """Facts about this run for the run file's root attributes."""
        return {"version": __version__, "threads": self.threads, "contact_law":
                self.scene.contact_law, "dt_rule": self.timestep.dt,
                "dt_limit": self.timestep.dt_crit, "dt_governing": self.timestep.governing,
                "skin": self.skin, "icont": self.icont, "max_overlap": self.max_overlap,
                "local_damping": self.local_damping, "impact_velocity": self.impact_velocity,
                "lever_arm": self.lever_arm}

    # ------------------------------------------------------------------ checkpoints
    CHECKPOINT_LAYOUT = {
        "x": ("f8", (3,)), "v": ("f8", (3,)), "w": ("f8", (3,)), "f": ("f8", (3,)),
        "t": ("f8", (3,)), "fext": ("f8", (3,)),
        "pair_i": ("i8", ()), "pair_j": ("i8", ()),
        "pair_history": ("f8", (_core.HISTORY_NVAL,)),
        "wall_sphere": ("i8", ()), "wall_index": ("i4", ()), "wall_key": ("i8", ()),
        "wall_history": ("f8", (_core.HISTORY_NVAL,)),
        # the walls' motions now (kind, parameters): servos change them (set_wall_velocity)
        "wall_motion": ("f8", (1 + _core.MOTION_NPAR,), "1 (motion kind), then its "
                        "parameters: velocity m/s (3), offset at t = 0 m (3); or amplitude m "
                        "(3), omega rad/s, phase rad"),
        # JSON text (UTF-8 bytes): {key: state} of the keyed operations (Operation.state)
        "operations": ("u1", (), "1 (UTF-8 JSON text)"),
        # JSON text: the settings of this Simulation that a restart takes as its defaults
        "settings": ("u1", (), "1 (UTF-8 JSON text)"),
    }

    #: Simulation arguments a restart takes from the checkpoint unless given
    RESTART_SETTINGS = ("local_damping", "max_overlap", "isearch", "skin", "wall_slots",
                        "impact_velocity", "icont", "lever_arm")

    BODY_UNITS = {"x": "m", "v": "m/s", "q": "1", "w": "rad/s", "f": "N", "t": "N m",
                  "fext": "N", "text": "N m", "tbody": "N m"}

    def checkpoint_layout(self):
        """Arrays of the checkpoint: name -> (dtype, trailing shape[, units]); the first axis
        of each has the length of the array at that checkpoint."""
        out = {k: (np.dtype(v[0]),) + tuple(v[1:]) for k, v in self.CHECKPOINT_LAYOUT.items()}
        if self._bonds is not None:
            out["bond_state"] = (np.dtype("f8"), (_core.BOND_NSTATE,), "N, N m, 1: force and "
                                 "moment on j, reference normal")
            out["bond_intact"] = (np.dtype("i1"), (), "1")
        if self.n_bodies:
            for k in BODY_STATE:
                out["body_" + k] = (np.dtype("f8"), (4,) if k == "q" else (3,),
                                    self.BODY_UNITS[k])
        return out

    def checkpoint_state(self):
        """Everything needed to continue bitwise: float64 state, forces, contact history,
        bond state, the walls' current motions, the keyed operations' states and the
        settings (`RESTART_SETTINGS`)."""
        out = {k: self._state[k].copy() for k in ("x", "v", "w", "f", "t", "fext")}
        out["wall_motion"] = self._core.wall_motions()
        ops = {op.key: op.state() for op in self.operations if op.key is not None}
        out["operations"] = _json_bytes(ops)
        out["settings"] = _json_bytes({k: getattr(self, k) for k in self.RESTART_SETTINGS})
        if self.n_bodies:
            out.update({"body_" + k: self._bodies[k].copy() for k in BODY_STATE})
        out.update(self._core.export_history())
        if self._bonds is not None:
            out["bond_state"] = self._bonds["state"].copy()
            out["bond_intact"] = self._bonds["intact"].astype(np.int8)
        out["scalars"] = {"step": int(self.step), "time": float(self.time), "dt": float(self._dt)}
        return out

    @classmethod
    def restart(cls, path, **kwargs):
        """Continue the run stored in a run file's checkpoint group.

        The scene comes from the file's root ``scene`` attribute; keyword arguments are those
        of `Simulation`: ``dt`` and the `RESTART_SETTINGS` (local damping, skin, ...) default
        to the checkpoint's. The walls move as they did at the checkpoint (also where a servo
        had changed their motion). The keyed operations' states are in
        ``restored_operations``: add the run's operations again, built as before (e.g.
        ``ballast.scenes.cyclic_box.CyclicBox.restart`` does so), and each takes its state
        back when added (`add`). A new `RunWriter` writes the continuation.
        """
        from .runfile import read_checkpoint, read_scene_text
        from .scene import Scene
        ck = read_checkpoint(path)
        scene = Scene.from_toml_string(read_scene_text(path), source=f"{path}:scene")
        cls._check_checkpoint(ck, scene, path)
        sc = ck["scalars"]
        state = {k: np.asarray(ck[k]) for k in ("x", "v", "w", "f", "t", "fext")}
        if scene.clumps:
            for k in BODY_STATE:
                if "body_" + k not in ck:
                    raise InputError(f"the checkpoint lacks body_{k} for the scene's "
                                     f"{scene.n_clumps} clumps", str(path), None, "checkpoint")
                state["body_" + k] = np.asarray(ck["body_" + k])
        if len(state["x"]) != scene.n_spheres + scene.n_members:
            raise InputError(f"checkpoint holds {len(state['x'])} spheres, the scene "
                             f"{scene.n_spheres + scene.n_members}", str(path), None,
                             "checkpoint")
        hist = {k: np.ascontiguousarray(ck[k]) for k in
                ("pair_i", "pair_j", "pair_history", "wall_sphere", "wall_index", "wall_key",
                 "wall_history")}
        hist["wall_index"] = hist["wall_index"].astype(np.int32)
        if "bond_state" in ck:
            if len(ck["bond_state"]) != scene.n_bonds:
                raise InputError(f"checkpoint holds {len(ck['bond_state'])} bonds, the scene "
                                 f"{scene.n_bonds}", str(path), None, "checkpoint")
            state["bond_state"] = np.asarray(ck["bond_state"], np.float64)
            state["bond_intact"] = np.asarray(ck["bond_intact"])
        extra = {}
        if "wall_motion" in ck:
            wm = np.asarray(ck["wall_motion"], np.float64)
            if wm.shape != (len(scene.walls), 1 + _core.MOTION_NPAR):
                raise InputError(f"checkpoint holds {wm.shape} wall motions, the scene has "
                                 f"{len(scene.walls)} walls", str(path), None, "wall_motion")
            extra["wall_motion"] = wm
        if "operations" in ck:
            extra["operations"] = _json_array(ck, "operations", path)
        if "settings" in ck:
            for k, v in _json_array(ck, "settings", path).items():
                if k in cls.RESTART_SETTINGS:
                    kwargs.setdefault(k, v)
        kwargs.setdefault("dt", sc["dt"])
        kwargs.setdefault("force_dt", True)
        kwargs.setdefault("seed", max(int(sc.get("seed", 1)), 0))
        return cls(scene, _restart={**state, **extra, "history": hist, "time": sc["time"],
                                    "step": sc["step"]}, **kwargs)

    #: what the first axis of a checkpoint array counts (the rest are checked as a group)
    _CHECKPOINT_ROWS = {"x": "spheres", "v": "spheres", "w": "spheres", "f": "spheres",
                        "t": "spheres", "fext": "spheres", "wall_motion": "walls",
                        "bond_state": "bonds", "bond_intact": "bonds"}
    #: arrays a checkpoint may lack (older files); the others are required
    _CHECKPOINT_OPTIONAL = ("wall_motion", "operations", "settings")

    @classmethod
    def _check_checkpoint(cls, ck, scene, path):
        """Refuse a checkpoint whose arrays do not fit ``scene``: every array of the layout
        the scene implies is there (but `_CHECKPOINT_OPTIONAL`), with its dtype, trailing
        shape and row count; the contact lists agree in length and index existing spheres
        and walls; the kinematic state is finite. An `InputError` names the array."""
        n = scene.n_spheres + scene.n_members
        rows = {"spheres": n, "walls": len(scene.walls), "bonds": scene.n_bonds,
                "bodies": scene.n_clumps}
        layout = {k: (np.dtype(v[0]), tuple(v[1])) for k, v in cls.CHECKPOINT_LAYOUT.items()}
        if scene.n_bonds:
            layout["bond_state"] = (np.dtype("f8"), (_core.BOND_NSTATE,))
            layout["bond_intact"] = (np.dtype("i1"), ())
        counts = dict(cls._CHECKPOINT_ROWS)
        if scene.n_clumps:
            for k in BODY_STATE:
                layout["body_" + k] = (np.dtype("f8"), (4,) if k == "q" else (3,))
                counts["body_" + k] = "bodies"
        file = str(path)

        def fail(name, msg):
            raise InputError(f"checkpoint array '{name}' {msg}", file, None, name)

        for name, (dtype, trailing) in layout.items():
            if name not in ck:
                if name in cls._CHECKPOINT_OPTIONAL:
                    continue
                raise InputError(f"the checkpoint lacks the array '{name}', which this scene "
                                 "needs", file, None, name)
            a = np.asarray(ck[name])
            if a.dtype != dtype:
                fail(name, f"is {a.dtype}, expected {dtype}")
            if a.ndim != 1 + len(trailing) or a.shape[1:] != trailing:
                fail(name, f"has shape {a.shape}, expected (rows, "
                     f"{', '.join(map(str, trailing))})".replace(", )", ")"))
            what = counts.get(name)
            if what is not None and len(a) != rows[what]:
                fail(name, f"has {len(a)} rows; the scene has {rows[what]} {what}")
        for group in (("pair_i", "pair_j", "pair_history"),
                      ("wall_sphere", "wall_index", "wall_key", "wall_history")):
            lens = {k: len(ck[k]) for k in group}
            if len(set(lens.values())) > 1:
                fail(group[0], f"and {', '.join(group[1:])} differ in length: {lens}")
        for name, top in (("pair_i", n), ("pair_j", n), ("wall_sphere", n),
                          ("wall_index", len(scene.walls))):
            a = np.asarray(ck[name])
            if a.size and (a.min() < 0 or a.max() >= top):
                fail(name, f"holds index {int(a.min() if a.min() < 0 else a.max())}, outside "
                     f"0 .. {top - 1}")
        for name in ("x", "v", "w") + tuple(f"body_{k}" for k in ("x", "v", "q", "w")):
            if name in layout and not np.all(np.isfinite(ck[name])):
                fail(name, "holds non-finite values")

    def __repr__(self):
        return (f"Simulation({self.n_spheres} spheres, {self.n_bodies} clumps, {self.n_walls} "
                f"walls, step {self.step}, "
                f"t = {self.time:.6g} s, dt = {self._dt:.4g} s)")


def _env_threads():
    """OpenMP threads from ``OMP_NUM_THREADS`` (0, the runtime's default, when unset or not a
    single count such as "4,2")."""
    v = os.environ.get("OMP_NUM_THREADS", "").strip()
    return int(v) if v.isdigit() else 0


def _json_bytes(obj):
    """``obj`` as UTF-8 JSON in a uint8 array (a checkpoint array; floats exact: JSON writes
    a float's shortest round-trip repr)."""
    return np.frombuffer(json.dumps(obj, sort_keys=True, allow_nan=True).encode("utf-8"),
                         dtype=np.uint8).copy()


def _json_array(ck, name, path):
    """The JSON object in checkpoint array ``name`` (UTF-8 bytes), or an InputError."""
    try:
        obj = json.loads(bytes(np.asarray(ck[name], np.uint8)))
    except (ValueError, UnicodeDecodeError) as exc:
        raise InputError(f"checkpoint array '{name}' is not JSON text: {exc}", str(path), None,
                         name) from None
    if not isinstance(obj, dict):
        raise InputError(f"checkpoint array '{name}' holds {type(obj).__name__}, expected a "
                         "JSON object", str(path), None, name)
    return obj


def _empty_events():
    return {"step": np.zeros(0, np.int64), "time": np.zeros(0), "bond": np.zeros(0, np.int64),
            "mode": np.zeros(0, np.int8), "position": np.zeros((0, 3)),
            "normal_stress": np.zeros(0), "shear_stress": np.zeros(0)}


class _DeferredInterrupt:
    """Holds a Ctrl-C back to a point of the run loop where raising it is safe.

    Python raises KeyboardInterrupt wherever the main thread happens to be, also inside a
    weakref or finalizer callback, where it is printed and dropped ("Exception ignored in"):
    the run then went on to its end (seen in tests/test_run_cli.py's Ctrl-C test, 1 CI run in
    about 10). While a run lasts, the first SIGINT only sets a flag that `check` turns into
    KeyboardInterrupt; a second one raises at once. Only with Python's default handler, in the
    main thread: a handler of the caller's own is left alone.
    """

    def __init__(self):
        import signal
        import threading
        self.hit = False
        self._old = None
        if (threading.current_thread() is threading.main_thread()
                and signal.getsignal(signal.SIGINT) is signal.default_int_handler):
            self._old = signal.signal(signal.SIGINT, self._handler)

    def _handler(self, signum, frame):
        if self.hit:
            raise KeyboardInterrupt
        self.hit = True

    def check(self):
        if self.hit:
            self.hit = False
            raise KeyboardInterrupt

    def restore(self):
        """Put the previous handler back; returns True if a Ctrl-C is still pending."""
        if self._old is not None:
            import signal
            signal.signal(signal.SIGINT, self._old)
            self._old = None
        return self.hit
