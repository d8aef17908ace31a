"""Crushing test: breakable agglomerate ballast in a cylinder loaded by a platen.

Each stone is a bonded agglomerate of `ballast.agglomerate` (spheres packed in a sphere of
the stone's sieve size d, parallel bonds, docs/bonds.md). The preferred specimen is
deposited as bonded stones (`ballast.scenes.specimen.generate` with
`ballast.scenes.kinds.AgglomerateKind`), so the stones fill the cylinder as they settled;
a specimen of spheres is still accepted (each sphere replaced by an agglomerate inside it,
which leaves gaps: the stones are smaller than the spheres they replace, and the platen may
find no resistance). A rigid platen (a plane ``platen``) descends at constant speed to the
final axial strain (default 8 %, covering the original study's 0.009-0.076). The run file
records the platen force (history ``wall_force``), its displacement, and every bond break
(events group), and ``crushing_test`` (JSON) the seat and the specimen's height and area, so
axial stress, axial strain and broken bonds vs strain follow from the file
(`analysis.crushing.crushing_metrics`; the solver computes none of them). `level`
compacts and levels the deposited bed first (a plate at a few kPa, frictionless), as a lab
specimen is compacted and its top levelled, so the platen bears on many stones at once.

Bond strengths: the calibrated defaults of the bonds work (`ballast.crushing`: mean
``stone_bond_strength(d)``, Weibull modulus ``M_BOND``, calibrated so that the default 40 mm
stones have a Weibull modulus of 2.35-3 and sigma37 ~ d^(-3/2.7): Chen et al. 2023,
*Sustainability* 15:16363; Lim, McDowell & Collop 2004, *Granular Matter* 6:229-237; docs/bonds.md)
unless ``bond`` overrides them;
bond modulus ``E_ROCK`` unless overridden (docs/scenes.md, "Crushing", for the CI choice).

`agglomerate_layout` below is a simpler fcc layout kept for builders that want a regular
lattice.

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
from ..scene import STANDARD_GRAVITY
from ..operations import Operation, Periodic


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


def build(specimen, material, wall_material, spheres_per_stone=30, bond=None,
          strain_rate=10.0, final_strain=0.08, seed=1, dt_factor=0.2, local_damping=0.3,
          sub_radius=None, strength_scale=1.0, simulation=None, progress=False):
    """The crushing test on a packed ``specimen`` in a `Cylinder` region.

    An agglomerate specimen (`AgglomerateKind`) is used as deposited: its intact bonds are
    made again with ``bond_modulus`` (default `E_ROCK`) and their drawn strengths (the
    calibrated defaults unless ``bond`` gives ``tensile_strength`` / ``shear_strength``).
    In a sphere specimen every stone of diameter d becomes a bonded agglomerate (`ballast.agglomerate.build_stone`
    in a sphere of diameter d, about ``spheres_per_stone`` spheres of radii 0.6-1 r0, bonds of
    `ballast.crushing` defaults: mean strength ``stone_bond_strength(d)``, Weibull scatter
    M_BOND, bond modulus E_ROCK, all calibrated to the stone Weibull modulus and size law of
    docs/bonds.md) at a random orientation; ``bond`` overrides the keyword arguments of
    `add_agglomerate` (model, tensile_strength [Pa] ...). A platen (plane ``platen``) starts on
    the top stone and moves down at ``strain_rate * height`` [m/s] (10 /s as the bonds work's
    single-stone test, 10 d per second: the elastic wave crosses the specimen thousands of
    times before 8 %, so the loading is quasi-static; local damping 0.3) to ``final_strain``
    (>= 0.08). ``strength_scale`` multiplies every bond strength (default 1: the calibrated
    values); a scaled model of a full-size specimen uses ``(d_model / d_prototype)^(3 / M_STONE)``
    so that its stones have the prototype's F/d^2 strength (docs/scenes.md, "Crushing").
    ``simulation``: further `Simulation` keyword arguments (a study file's ``[run]`` table).
    Returns ``(sim, platen_speed [m/s], steps, info)``.
    """
    import ballast
    from ballast import crushing as bc
    from ballast.agglomerate import SphereShape, add_agglomerate, build_stone
    from .kinds import random_quaternions
    from .specimen import stable_dt
    if final_strain < 0.08:
        raise InputError(f"expected a final strain >= 0.08, got {final_strain!r}", None, None,
                         "final_strain")
    strength_scale = float(strength_scale)
    if not (strength_scale > 0):
        raise InputError(f"expected strength_scale > 0, got {strength_scale!r}", None, None,
                         "strength_scale")
    cyl = specimen.region
    rng = np.random.default_rng(seed)
    top = float(np.max(specimen.centers[:, 2] + specimen.radii))
    height = top - cyl.z0
    sc = ballast.Scene(gravity=STANDARD_GRAVITY)
    sc.add_material("ballast", **material)
    sc.add_material("wall", **wall_material)
    v, t = cyl.mesh(32, top + 0.05)
    sc.add_plane(point=(0, 0, cyl.z0), normal=(0, 0, 1), material="wall", name="floor")
    sc.add_mesh(v, t, material="wall", name="side")
    bond = dict(bond or {})
    kind = getattr(specimen, "kind", None)
    if kind is not None and kind.name == "agglomerate":
        # deposited as bonded stones: the same stones, bonds re-made with the crushing
        # stiffness (E_ROCK unless overridden) and their drawn strengths (calibrated defaults
        # of the sieve size unless ``bond`` gives a strength)
        p = specimen.particles
        idx = sc.add_spheres(p["x"], p["r"], "ballast")
        for k in range(len(p["size"])):
            sc.set_agglomerate(idx[p["owner"] == k], k)
        mod = bond.pop("bond_modulus", bc.E_ROCK)
        st = bond.pop("tensile_strength", None)
        ss = bond.pop("shear_strength", st)
        for b in np.flatnonzero(p["intact"]):
            i, j = p["pairs"][b]
            sc.add_bond(int(idx[i]), int(idx[j]), model="parallel", bond_modulus=mod,
                        tensile_strength=strength_scale * float(p["st"][b] if st is None else st),
                        shear_strength=strength_scale * float(p["ss"][b] if ss is None else ss),
                        **bond)
        n_stones = len(p["size"])
    else:
        q = random_quaternions(rng, specimen.n)
        for k, (c, r) in enumerate(zip(specimen.centers, specimen.radii)):
            r0 = r * (0.55 / spheres_per_stone) ** (1 / 3) / 0.82 if sub_radius is None \
                else float(sub_radius)
            stone = build_stone(SphereShape(r), rmin=0.6 * r0, rmax=r0, seed=seed + k)
            kw = dict(tensile_strength=bc.stone_bond_strength(2 * r),
                      shear_strength=bc.stone_bond_strength(2 * r),
                      strength_scatter=("weibull", bc.M_BOND), bond_modulus=bc.E_ROCK,
                      model="parallel")
            kw.update(bond)
            kw["tensile_strength"] = strength_scale * kw["tensile_strength"]
            kw["shear_strength"] = strength_scale * kw["shear_strength"]
            add_agglomerate(sc, stone, center=c, material="ballast", orientation=q[k],
                            seed=seed + k, **kw)
        n_stones = specimen.n
    speed = strain_rate * height
    sc.add_plane(point=(0, 0, top), normal=(0, 0, -1), material="wall", name="platen",
                 motion=ballast.scene.ConstantVelocity((0, 0, -speed)))
    sim = ballast.Simulation(sc, seed=seed, dt=stable_dt(None, sc, dt_factor),
                             local_damping=local_damping, progress=progress,
                             **dict(simulation or {}))
    steps = int(math.ceil(final_strain / strain_rate / sim.dt))
    info = dict(height=height, area=math.pi * cyl.radius ** 2, platen="platen",
                strain_rate=strain_rate, final_strain=final_strain, n_stones=int(n_stones),
                strength_scale=strength_scale,
                n_bonds=int(sim.n_bonds))
    return sim, speed, steps, info


def _press(sim, k, area, stress, chunk, max_travel, message, field):
    """Run ``sim`` ``chunk`` steps at a time until the stress on the descending plane wall
    ``k`` (its force over ``area`` [m^2]) has been at least ``stress`` [Pa] on three samples
    in a row; InputError(``message``, field ``field``) once the wall has gone down more than
    ``max_travel`` [m] without that."""
    held = 0
    while held < 3:
        if -sim.wall_displacements()[k][2] > max_travel:
            raise InputError(message, None, None, field)
        sim.run(steps=chunk, progress=False)
        held = held + 1 if sim.wall_forces()[k][2] / area >= stress else 0


def level(specimen, material, wall_material, stress=3e3, friction=0.0, speed=0.05,
          unload=1e-3, seed=1, dt_factor=0.2, local_damping=0.3, records=400):
    """Compact and level an agglomerate ``specimen`` (`AgglomerateKind`) before the
    crushing test, as a lab specimen is compacted and its top levelled before the platen is
    seated; returns a new `Specimen` (the input is not changed).

    A flat plate descends at ``speed`` [m/s] on the bed with the deposition materials
    ``material`` / ``wall_material`` (the soft ones of `generate`), their friction set to
    ``friction`` (default 0; None keeps theirs), until it carries ``stress`` [Pa] over three
    samples: the stones that stick out are pushed down and slide into the voids beside
    them. The plate then rises by ``unload`` [m] and the bed rests for as long again, so the
    plate's load is gone and the contacts keep only gravity's small overlaps (as a
    deposited bed has). The drawn bond strengths and intact flags are kept; the bonds are
    the deposition's soft ones and do not break at this stress. ``meta["levelled"]`` records
    the stress, friction and plate travel [m].

    Why: without it the platen of the crushing test bears on the one to three stones that
    stand highest (in the 80 mm CI cylinder the highest top is 0.4-10.6 mm above the next,
    more than the 3 mm of an 8 % strain), the load runs down one column of stones and the
    broken bonds rise in one or two bursts. Friction 0: at the deposition's 0.1 the stones
    jam and the top stays rough (seed 3: the 2nd-6th highest tops 0.4-4.7 mm below the
    highest at 2 kPa, against 0.3-1.1 mm frictionless at 3 kPa; docs/scenes.md)."""
    import copy
    import ballast
    from .specimen import build_scene, stable_dt
    kind = getattr(specimen, "kind", None)
    if kind is None or kind.name != "agglomerate":
        raise InputError("level needs an agglomerate specimen (AgglomerateKind)", None, None,
                         "specimen")
    if not (stress > 0 and speed > 0 and unload >= 0):
        raise InputError(f"expected stress > 0, speed > 0, unload >= 0, got {stress!r}, "
                         f"{speed!r}, {unload!r}", None, None, "stress")
    if friction is not None:
        if not friction >= 0:
            raise InputError(f"expected friction >= 0, got {friction!r}", None, None,
                             "friction")
        material = dict(material, friction=float(friction))
        wall_material = dict(wall_material, friction=float(friction))
    st = {k: (v.copy() if isinstance(v, np.ndarray) else v)
          for k, v in specimen.particles.items()}
    cyl = specimen.region
    sc = build_scene(cyl, material, wall_material)
    handle = kind.add(sc, st, "ballast")
    top = float(np.max(st["x"][:, 2] + st["r"]))
    sc.add_plane(point=(0, 0, top), normal=(0, 0, -1), material="wall", name="plate",
                 motion=ballast.scene.ConstantVelocity((0, 0, -speed)))
    sim = ballast.Simulation(sc, seed=seed, dt=stable_dt(None, sc, dt_factor),
                             local_damping=local_damping, progress=False)
    k = sim.scene.wall_index("plate")
    area = math.pi * cyl.radius ** 2
    height = top - cyl.z0
    chunk = max(int(height / speed / sim.dt / records), 1)
    # a bed compacts by a few tens of % at most: deeper means the plate found no support
    _press(sim, k, area, stress, chunk, height - 0.4 * specimen.bed_depth,
           "the levelling plate went below 40 % of the bed depth", "stress")
    travel = -float(sim.wall_displacements()[k][2])
    if unload > 0:
        sim.set_wall_velocity(k, (0, 0, speed))
        sim.run(steps=max(int(math.ceil(unload / speed / sim.dt)), 1))
        sim.set_wall_velocity(k, (0, 0, 0))
        sim.run(steps=max(int(math.ceil(unload / speed / sim.dt)), 1))
    kind.read(sim, st, handle)
    kind.rest(st)
    x, r = kind.solid_spheres(st)
    out = copy.copy(specimen)
    out.centers, out.radii, out.particles = x, r, st
    out.meta = dict(specimen.meta, levelled=dict(stress=float(stress), travel=travel,
                                                 speed=float(speed), friction=friction))
    return out


class PlatenSeat(Operation):
    """Drives the crushing test's stages from the platen's load: seating, then loading.

    Every ``chunk`` steps (from ``start_step``) while seating: the platen is seated once the
    axial stress (its force over ``area`` [m^2]) has been at least ``seat_stress`` [Pa] on
    three checks in a row; that position is zero strain, and the loading then runs to
    ``final_strain`` of the seated height at ``speed`` [m/s] (``end_step``). InputError
    once the platen has gone down more than ``max_travel`` [m] unseated. ``info`` (the
    test's description, seat added) and the stage are its `state` (key ``crushing_platen``),
    so `restart` goes on bitwise from a run file's checkpoint.
    """

    key = "crushing_platen"

    def __init__(self, wall, area, seat_stress, chunk, max_travel, final_strain, speed, info,
                 frame_every, start_step=0):
        self.wall, self.area, self.seat_stress = str(wall), float(area), float(seat_stress)
        self.chunk, self.max_travel = int(chunk), float(max_travel)
        self.final_strain, self.speed = float(final_strain), float(speed)
        self.info, self.frame_every = dict(info), int(frame_every)
        self.start_step = int(start_step)
        self.held, self.end_step = 0, None
        self.trigger = Periodic(self.chunk, self.start_step)

    @property
    def seated(self):
        return self.end_step is not None

    def attach(self, sim):
        self._k = sim.scene.wall_index(self.wall)

    def act(self, sim):
        if self.seated:
            return
        k = self._k
        self.held = self.held + 1 if sim.wall_forces()[k][2] / self.area >= self.seat_stress \
            else 0
        if self.held >= 3:
            seat = -float(sim.wall_displacements()[k][2])
            self.info.update(seat_time=float(sim.time), seat_displacement=seat,
                             height=self.info["height"] - seat, seat_stress=self.seat_stress)
            self.end_step = int(sim.step) + int(math.ceil(
                self.final_strain * self.info["height"] / self.speed / sim.dt))
        elif -sim.wall_displacements()[k][2] > self.max_travel:
            raise InputError("the platen found no resistance over half the specimen", None,
                             None, "seat_stress")

    def state(self):
        return {"wall": self.wall, "area": self.area, "seat_stress": self.seat_stress,
                "chunk": self.chunk, "max_travel": self.max_travel,
                "final_strain": self.final_strain, "speed": self.speed, "info": self.info,
                "frame_every": self.frame_every, "start_step": self.start_step,
                "held": self.held, "end_step": self.end_step}

    def restore(self, state):
        self.held, self.end_step = int(state["held"]), state["end_step"]
        self.info = dict(state["info"])

    @classmethod
    def from_state(cls, state):
        """The driver whose `state` this is, in that state."""
        op = cls(state["wall"], state["area"], state["seat_stress"], state["chunk"],
                 state["max_travel"], state["final_strain"], state["speed"], state["info"],
                 state["frame_every"], state["start_step"])
        op.restore(state)
        return op


def run(specimen, material, wall_material, path, records=200, seat_stress=50e3, operations=(),
        **kw):
    """Build and run the crushing test to the run file ``path``; returns it.

    The platen first descends until the axial stress stays at ``seat_stress`` [Pa] or more
    over three history samples (50 kPa: it rests on the stones, not on the one that sticks out
    highest, and not on the impact spike of its first touch); that position is zero
    strain, and it then goes on to ``final_strain`` of the seated height (`PlatenSeat`). The
    history is sampled ``records`` times over the loading; ``crushing_test`` (JSON) stores
    the seat (time, displacement, height). ``operations``: more operations for the run
    (e.g. a `ballast.Callback`), added after the test's own. A stopped run goes on with
    `restart`."""
    sim, speed, steps, info = build(specimen, material, wall_material, **kw)
    hist = max(steps // records, 1)
    # seated once the stress stays above seat_stress for 3 samples (0.04 % strain apart
    # at records = 200): the first touch of a stone gives an impact spike of
    # v sqrt(k m), about 180 N = 60 kPa for a 20 mm stone at 0.12 m/s, not a seat
    seat = sim.add(PlatenSeat("platen", info["area"], seat_stress, hist, 0.5 * info["height"],
                              info["final_strain"], speed, info, max(steps // 20, 1),
                              start_step=sim.step))
    for op in operations:
        sim.add(op)
    return _drive(sim, seat, path, kw.get("progress", False))


def restart(path, new_path, progress=False, **kwargs):
    """Continue the crushing test of run file ``path`` from its latest checkpoint, writing
    the rest to ``new_path`` (returned), bitwise as if the first run had gone on. Keyword
    arguments go to `ballast.Simulation.restart` (e.g. threads)."""
    import ballast
    sim = ballast.Simulation.restart(path, **kwargs)
    state = sim.restored_operations.get(PlatenSeat.key)
    if state is None:
        raise InputError(f"run file '{path}': its checkpoint holds no crushing test "
                         f"(operation state '{PlatenSeat.key}')", str(path), None,
                         "operations")
    seat = sim.add(PlatenSeat.from_state(state))
    return _drive(sim, seat, new_path, progress)


def _drive(sim, seat, path, progress):
    import ballast
    from .. import runfile
    w = sim.add(ballast.RunWriter(path, every=seat.frame_every, history_every=seat.chunk))
    try:
        while not seat.seated:
            # to the next check (run calls end where an uninterrupted run's did)
            sim.run(steps=seat.chunk - (sim.step - seat.start_step) % seat.chunk,
                    progress=False)
        sim.run(steps=seat.end_step - sim.step, progress=progress)
    finally:
        w.close()
    runfile.write_test_attribute(path, runfile.CRUSHING_TEST, seat.info)
    return path
