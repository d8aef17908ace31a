"""Cyclic triaxial test: a cylindrical specimen, a confining pressure on its side, a servo platen.

The UOW large cyclic triaxial test (Sun, Indraratna & Nimbalkar 2016, *J. Geotech.
Geoenviron. Eng.* 142(1); Tennakoon & Indraratna 2014, *Geotechnique* 64(6); docs/scenes.md): a
cylinder of ballast 300 mm in diameter and 600 mm high, built in compacted layers, confined by
a membrane at the effective cell pressure sigma3', consolidated isotropically, then loaded by a
deviator q that cycles between q_min and q_max at frequency f.

Specimen (`layered_specimen`). The stones are deposited in ``layers`` lifts into a rigid
cylindrical mould (as the lab's split mould); each lift falls under gravity with the
``compaction_friction`` in place of the stones' own friction (less friction lets the stones
slide into a denser packing, as the vibratory hammer does) and settles before the next is put
on top. The specimen is struck off at ``height`` and settles once more with the stones' own
friction. Its porosity (`Specimen.porosity`) is measured by point counting in the inner
cylinder one d50 away from the mould, the floor and the top; it is what a stated target
(``porosity_target``) is compared with (``meta["porosity_target"]``): the compaction friction
is the knob that sets it.

Confinement (`LateralPressure`): a pressure p on the specimen's side, as forces on its
outermost spheres (the forces-on-skin-particles membrane of Kratos' DEM material test and of
Cheung & O'Sullivan 2008). Every ``every`` steps the side between the
platens is cut into ``n_theta`` sectors by ``n_z`` rings (the rings follow the platens, so
the membrane shortens with the specimen); in each cell the sphere whose outer point
``rho + a`` lies farthest from the axis carries the membrane there and gets the horizontal
force ``p (rho + a) dtheta dz`` towards the axis. Why this and not servo walls: it is what the
core supports directly (per-sphere external forces, set between C calls), it deforms with the
specimen (every cell on its own: barrelling and shear bands are free to form, which a rigid
cylinder forbids: Qu, Feng, Wang & Wang 2019, *Comput. Geotech.* 115:103154), it needs no
membrane spheres (no extra stiffness, mass or time-step limit), and the force on a band is by construction p times the band's envelope area
``2 pi R_band dz`` (R_band: the mean outer radius of its occupied cells), so the cell pressure is held
whatever the radial strain. A sector wedge reaches the axis, so a cell is empty only when no
stone has its centre in it; its share of the ring's force then goes to the ring's occupied
cells (each ring carries p times its envelope area, the empty cells counted at the ring's mean
radius); a void at the surface lets the membrane push on the next stone in (membrane
penetration, which real membranes show with coarse stones). Clump specimens: the outermost
sphere may be a clump member; the core adds a member's external force to its body's force,
and its moment about the centroid to the torque, so the membrane loads clumps as it loads
spheres (the force acts along the member's radial line, through the member's centre and its
outer point alike). Not modelled: the
membrane's own stiffness (rubber hoop stress, about 1-2 kPa for a 4 mm membrane at a few %
radial strain) and its friction on the platens.

The measure of what the specimen carries is in `analysis.triaxial.lateral_stress`: from the
recorded contact forces, the outward radial force that each band's spheres put on the membrane
over the band's envelope area (statics: equal to the applied pressure; the difference is the
inertia of the stones and the cells left empty).

Loading (`TriaxialLoad`, through the cyclic box's `ForceServo` on the top platen, a plane):
the servo seats the platen at the axial stress sigma3' (isotropic), holds it for
``consolidation_time`` (isotropic consolidation, sigma1 = sigma3 = sigma3'), ramps the deviator
to q_min over ``ramp_time``, then cycles ``q = q_min + (q_max - q_min)(1 - cos 2 pi f t)/2``.
The platen force target is ``A0 (sigma3' + q)``, A0 the specimen's initial cross-section (no
area correction: at the strains of a few % it is below the servo's error; the analysis
reports the strains from which a corrected area follows). The run file's root attribute
``triaxial_test`` (`ballast.runfile.TEST_ATTRIBUTES`) holds the test's description; the zero
of strain is the end of consolidation, as in the lab.

Servo gain (`servo_settings`). The platen's `ForceServo` estimates the specimen's stiffness
as ``Nc kn / layers`` with ``layers = H / d50`` (the stone layers in series under the Nc
platen contacts) and counts the dashpot force already on the platen (``incremental``: with
many contacts the dashpots outweigh the springs over one update, and the plain law then falls
into a slowly decaying period-2 oscillation; measured: platen force alternating +1400 / -250 N
about a 530 N target). Per update Tu = every dt it corrects the fraction alpha r of its error,
r = K / K_est the ratio of the specimen's true stiffness to the estimate; its feed-forward
asks for 1 / r too little speed, so the error settles at about
``|1 - r| 2 pi f Tu dF / (alpha r)`` of the target's change. For an RMS error of at most 5 %
of the amplitude dF the update interval must be ``Tu <= 0.05 alpha r / (2 pi f (1 - r))``;
we ask for 1 % (``target``), with r as low as ``r_min = 1/12``: a specimen that yields in its first cycle is that much
softer than the estimate (measured on the reduced specimen of tests/test_scenes_triaxial.py,
H / d50 = 9.2: r = 0.08 while it collapses by 6 % in the first 5 Hz cycle, 0.37 while it
ratchets at 40 Hz, from the RMS error over the feed-forward step). ``every`` is the largest
number of steps within that Tu. Why 1 % and not the 5 % the issue allows: the first cycle's
strain depends on how closely the platen follows a collapsing specimen (measured at 5 Hz:
6.2 % strain in cycle 1 at every = 1, tracking error 0.2 % of the range; 8.4 % at every = 12,
3.05 %), so the servo must be well inside the tolerance for the strain to be the ballast's. The speed cap is one mean contact overlap at the peak load per
update, ``v_max = (F_max / Nc) / kn / Tu`` (Nc = A0 / d50^2 contacts on the platen): faster,
the platen would overrun its contacts within one update; a lower cap would bind while a
yielding specimen flows in the first cycle (the cyclic box's issue: a cap that binds measures
the servo, not the ballast; measured here: a cap of ten resilient speeds bound in the first 40
Hz cycle, tracking error 15.6 %).

Stones (`CALIBRATED`, docs/validation.md): a rock preset's E and nu under Hertz-Mindlin
(`contact_law_of`), clumps of the shape library, the calibrated friction and rolling
resistance; a triaxial study without [materials] takes them (`default_materials`,
`default_kind`). With Hertz the servo's ``kn`` is the tangent stiffness of a platen contact at
the mean cycle load (`platen_stiffness`), and the specimen is placed with a soft linear law
(`PLACEMENT_STIFFNESS`).

Example
-------
>>> from ballast.scenes.triaxial import TriaxialLoad
>>> L = TriaxialLoad(area=0.07, sigma3=60e3, q_min=45e3, q_max=230e3, frequency=5.0,
...                  consolidation_time=0.1, ramp_time=0.05)
>>> round(L(0.0)), round(L(0.15)), round(L(0.25))   # sigma3' A, then q_min, then q_max
(4200, 7350, 20300)
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..operations import Operation, Periodic, RunRecord
# the servo's gain and cap (module text, "Servo gain"): one definition, shared with the box
from .cyclic_box import servo_settings, servo_speed_cap  # noqa: F401


# ---------------------------------------------------------------------------- parameters
#: The calibrated parameter set of the cyclic triaxial test: the one owner of the stones'
#: contact parameters and shape (docs/validation.md "Calibration"; chosen by
#: benchmarks/calibrate_triaxial.py against the single curve sigma3' 60 kPa, q 45-230 kPa,
#: 5 Hz of Sun, Indraratna & Nimbalkar 2016). ``rock``: a `ballast.materials.ROCKS` preset, whose E and nu the
#: Hertz-Mindlin law takes (``youngs_modulus`` None: the rock's own); ``kind``: the stone
#: shape (`ballast.scenes.kinds.kind_from_dict`; spheres per stone from the convergence
#: measurement, benchmarks/calibrate_triaxial.py --convergence); ``wall``: the platens.
#: A triaxial study without [materials] or ``specimen.kind`` takes these
#: (`default_materials`, `default_kind`); ``ballast study FILE --set
#: materials.ballast.friction=0.6`` overrides one.
CALIBRATED = {
    "rock": "latite_basalt",
    "youngs_modulus": None,
    "friction": 0.7,
    "rolling_friction": 0.3,
    "restitution": 0.4,
    "kind": {"type": "clump", "count": 4, "n_spheres": 8, "elongation": 0.7,
             "flatness": 0.7, "seed": 0},
    "wall": {"rock": "steel", "friction": 0.5, "restitution": 0.4},
}


def default_materials(parameters=None):
    """``{"ballast": ..., "wall": ...}`` `Scene.add_material` keywords of a parameter set
    (default `CALIBRATED`): the rock preset's density, E [Pa] and nu with the set's friction,
    rolling friction and restitution."""
    from ..materials import rock
    c = CALIBRATED if parameters is None else parameters
    stone = rock(c["rock"], friction=float(c["friction"]),
                 rolling_friction=float(c["rolling_friction"]),
                 restitution=float(c["restitution"]))
    if c.get("youngs_modulus") is not None:
        stone["youngs_modulus"] = float(c["youngs_modulus"])
    w = dict(c["wall"])
    wall = rock(w.pop("rock"), **w)
    return {"ballast": stone, "wall": wall}


def default_kind(parameters=None):
    """The stone kind table of a parameter set (default `CALIBRATED`)."""
    c = CALIBRATED if parameters is None else parameters
    return dict(c["kind"])


def contact_law_of(material, contact_law=None):
    """The contact law of a triaxial scene: ``contact_law`` when given, else Hertz-Mindlin for
    stones given by their Young's modulus (a rock preset) and linear for stones given a
    ``normal_stiffness`` [N/m]."""
    if contact_law is not None:
        return contact_law
    m = material or {}
    if m.get("normal_stiffness") is None and m.get("youngs_modulus") is not None:
        return "hertz"
    return "linear"


def platen_stiffness(material, wall_material, radius, force):
    """Tangent normal stiffness [N/m] of a Hertz contact between a stone sphere of ``radius``
    [m] and a platen (a plane: R* = radius) carrying ``force`` [N]
    (`ballast.materials.hertz_normal_stiffness` with E* of the two materials). What the
    servo's estimate of the specimen's stiffness and the speed cap use in place of a linear
    ``kn`` (module text, "Servo gain")."""
    from ..materials import effective_modulus, hertz_normal_stiffness
    es = effective_modulus(float(material["youngs_modulus"]),
                           float(material.get("poisson_ratio", 0.25)),
                           float(wall_material["youngs_modulus"]),
                           float(wall_material.get("poisson_ratio", 0.25)))
    return hertz_normal_stiffness(es, float(radius), float(force))


# ---------------------------------------------------------------------------- load program
@dataclass(frozen=True)
class TriaxialLoad:
    """Platen force [N] of a cyclic triaxial test, t [s] from the seat of the platen.

    ``area * sigma3`` for t < consolidation_time; a half-cosine ramp to
    ``area * (sigma3 + q_min)`` over ``ramp_time``; then
    ``area * (sigma3 + q_min + (q_max - q_min) (1 - cos 2 pi f t') / 2)``, t' from the end of
    the ramp. Stresses [Pa], area [m^2], times [s], frequency [Hz].
    """

    area: float
    sigma3: float
    q_min: float
    q_max: float
    frequency: float
    consolidation_time: float
    ramp_time: float

    def __post_init__(self):
        for k in ("area", "sigma3", "frequency"):
            if not (getattr(self, k) > 0):
                raise InputError(f"triaxial load: expected {k} > 0, got {getattr(self, k)!r}",
                                 None, None, k)
        if not (0 <= self.q_min < self.q_max):
            raise InputError(f"triaxial load: expected 0 <= q_min < q_max [Pa], got "
                             f"{self.q_min!r}, {self.q_max!r}", None, None, "deviator_max")
        if not (self.consolidation_time >= 0 and self.ramp_time >= 0):
            raise InputError("triaxial load: consolidation_time and ramp_time must be >= 0 [s]",
                             None, None, "consolidation_time")

    @property
    def cycle_start(self):
        """Time [s] after the seat at which the first load cycle starts."""
        return self.consolidation_time + self.ramp_time

    def __call__(self, t):
        t = np.asarray(t, float)
        a, s3 = self.area, self.sigma3
        tr = (t - self.consolidation_time) / self.ramp_time if self.ramp_time > 0 else 1.0
        ramp = 0.5 * (1 - np.cos(math.pi * np.clip(tr, 0.0, 1.0)))
        tc = t - self.cycle_start
        cyc = 0.5 * (self.q_max - self.q_min) * (1 - np.cos(2 * math.pi * self.frequency * tc))
        q = np.where(tc > 0, self.q_min + cyc, self.q_min * ramp)
        q = np.where(t < self.consolidation_time, 0.0, q)
        return a * (s3 + q)

    @property
    def minimum(self):
        return self.area * self.sigma3

    @property
    def maximum(self):
        return self.area * (self.sigma3 + self.q_max)

    @property
    def amplitude(self):
        """Half the platen force range of the cycles [N]."""
        return 0.5 * self.area * (self.q_max - self.q_min)

    @property
    def mean(self):
        return self.area * (self.sigma3 + 0.5 * (self.q_min + self.q_max))

    def to_dict(self):
        return {"type": "triaxial", "area": self.area, "sigma3": self.sigma3,
                "q_min": self.q_min, "q_max": self.q_max, "frequency": self.frequency,
                "consolidation_time": self.consolidation_time, "ramp_time": self.ramp_time}


# ---------------------------------------------------------------------------- the membrane
def envelope_cells(x, r, z_bot, z_top, n_theta, n_z, center=(0.0, 0.0)):
    """The outermost sphere of each side cell: ``(cell, sphere, outer)`` for the occupied
    cells, ``cell = iz * n_theta + itheta`` (rings of equal height between ``z_bot`` and
    ``z_top`` [m], sectors of equal angle), ``outer = rho + a`` [m] of that sphere. A sphere
    belongs to the cell of its centre (centres below or above the platens to the end rings)."""
    x = np.asarray(x, float)
    dx, dy = x[:, 0] - center[0], x[:, 1] - center[1]
    rho = np.hypot(dx, dy)
    outer = rho + np.asarray(r, float)
    it = np.floor((np.arctan2(dy, dx) + math.pi) / (2 * math.pi) * n_theta).astype(np.int64)
    it = np.clip(it, 0, n_theta - 1)
    iz = np.floor((x[:, 2] - z_bot) / (z_top - z_bot) * n_z).astype(np.int64)
    iz = np.clip(iz, 0, n_z - 1)
    cell = iz * n_theta + it
    order = np.lexsort((outer, cell))           # within a cell, the outermost last
    cs = cell[order]
    last = np.r_[cs[1:] != cs[:-1], True]
    k = order[last]
    return cell[k], k, outer[k]


class LateralPressure(Operation):
    """A confining pressure on the specimen's side: forces on its outermost spheres.

    Parameters
    ----------
    pressure : float
        Cell pressure sigma3' [Pa].
    bottom, top : str
        The platen walls (planes); the side runs between their heights.
    n_theta, n_z : int
        Sectors and rings of the side's cells (about one d50 each way).
    every : int
        Steps between updates of the cells and forces.
    ramp_time : float
        The pressure rises linearly from 0 over this time [s] from the attach.

    See the module text for the rule (clump members included: their forces reach their
    bodies). Its `key` is ``lateral_pressure``; the forces in force are the spheres' external
    forces, which the checkpoint keeps; `from_state` rebuilds it.
    """

    key = "lateral_pressure"

    def __init__(self, pressure, bottom, top, n_theta, n_z, every=20, ramp_time=0.0,
                 center=(0.0, 0.0)):
        self.pressure = float(pressure)
        if not self.pressure > 0:
            raise InputError(f"expected a confining pressure > 0 [Pa], got {pressure!r}", None,
                             None, "confining_pressure")
        self.bottom, self.top = str(bottom), str(top)
        self.n_theta, self.n_z, self.every = int(n_theta), int(n_z), int(every)
        self.ramp_time = float(ramp_time)
        self.center = tuple(float(c) for c in center)
        self.t_start = None
        self.trigger = Periodic(self.every)

    def state(self):
        return {"pressure": self.pressure, "bottom": self.bottom, "top": self.top,
                "n_theta": self.n_theta, "n_z": self.n_z, "every": self.every,
                "ramp_time": self.ramp_time, "center": list(self.center),
                "t_start": self.t_start}

    def restore(self, state):
        mine = self.state()
        for k in ("pressure", "bottom", "top", "n_theta", "n_z", "every", "ramp_time",
                  "center"):
            if state[k] != mine[k]:
                raise InputError(f"the checkpoint's membrane has {k} = {state[k]!r}, this one "
                                 f"{mine[k]!r}", None, None, k)
        self.t_start = state["t_start"]

    @classmethod
    def from_state(cls, state):
        """The membrane whose `state` this is, in that state."""
        m = cls(state["pressure"], state["bottom"], state["top"], state["n_theta"],
                state["n_z"], every=state["every"], ramp_time=state["ramp_time"],
                center=tuple(state["center"]))
        m.restore(state)
        return m

    def attach(self, sim):
        self.t_start = float(sim.time)
        self.resume(sim)
        self.act(sim)

    def resume(self, sim):
        self._kb = sim.scene.wall_index(self.bottom)
        self._kt = sim.scene.wall_index(self.top)

    def pressure_at(self, t):
        """The pressure [Pa] applied at time t [s]."""
        if self.ramp_time <= 0:
            return self.pressure
        return self.pressure * min(1.0, max(t - self.t_start, 0.0) / self.ramp_time)

    def act(self, sim):
        zw = sim.wall_positions()[:, 2]
        zb, zt = float(zw[self._kb]), float(zw[self._kt])
        x = sim.spheres.position
        n = sim.n_spheres
        cell, k, outer = envelope_cells(x[:n], sim.spheres.radius[:n], zb, zt, self.n_theta,
                                        self.n_z, self.center)
        p = self.pressure_at(sim.time)
        dz, dth = (zt - zb) / self.n_z, 2 * math.pi / self.n_theta
        # an empty cell's share goes to the occupied cells of its ring (the membrane spans
        # the void and bears on the stones around it): each ring carries p over its whole
        # envelope, n_theta cells at the ring's mean outer radius
        ring = cell // self.n_theta
        occupied = np.bincount(ring, minlength=self.n_z)
        mag = p * outer * dth * dz * (self.n_theta / occupied[ring])
        dx = x[k, 0] - self.center[0]
        dy = x[k, 1] - self.center[1]
        rho = np.maximum(np.hypot(dx, dy), 1e-300)
        f = np.zeros((len(sim.spheres.external_force), 3))
        f[k, 0] = -mag * dx / rho
        f[k, 1] = -mag * dy / rho
        sim.spheres.external_force = f


# ---------------------------------------------------------------------------- the specimen
#: per-body linear stiffness [N/m] with which a Hertz specimen is placed (`layered_specimen`):
#: the largest placement force, the weight of the full 0.6 m specimen over a d50 stone
#: (`ballast.materials.mean_contact_force` at rho (1 - n) g H = 9.5 kPa: 12 N), compresses a
#: contact of two such bodies (1e5 N/m in series) by 0.12 mm, 0.3 % of d50: the packing is that
#: of rigid stones
PLACEMENT_STIFFNESS = 2e5


def _placement_material(material, stiffness):
    m = {k: v for k, v in dict(material).items() if k not in ("youngs_modulus", "poisson_ratio")}
    m["normal_stiffness"] = float(stiffness)
    return m


def _concat(a, b):
    return {k: np.concatenate([a[k], b[k]]) for k in a}


def tamp_lift(mould, kind, state, material, wall_material, contact_law, pressure, frequency,
              cycles, dt_factor=0.2, seed=1, progress=False):
    """Compact the stones of ``state`` in ``mould`` (a `Cylinder`) as the laboratory's
    vibratory hammer compacts each lift: a tamper (a plane at the stones' top, the mould's
    full section) pressed by the cyclic box's `ForceServo` with a force that cycles between
    0.1 and 1 times ``pressure`` [Pa] over the section, ``cycles`` times at ``frequency``
    [Hz], with the stones' own ``material`` and ``contact_law`` (the rock's: the fabric is made
    under the contact stiffness it will carry its load with); then the tamper is lifted and
    ``state`` read back. The servo's gains are `build`'s (`servo_settings`, `servo_speed_cap`,
    the Hertz platen stiffness at the mean load per top stone).

    Returns a dict: ``settlement`` [m], how far the lift's top came down (its highest stone
    top before, against the tamper's lowest position); ``tracking``, RMS(F - L) over the
    cycles / (max L - min L) [1], how closely the tamper applied its pressure."""
    import ballast
    from ..scene import STANDARD_GRAVITY
    from .cyclic_box import ForceServo, SinusoidLoad
    from .specimen import build_scene, stable_dt
    if not (pressure > 0 and frequency > 0 and int(cycles) >= 1):
        raise InputError(f"tamping: expected pressure > 0 [Pa], frequency > 0 [Hz] and cycles "
                         f">= 1, got {pressure!r}, {frequency!r}, {cycles!r}", None, None,
                         "tamp")
    sc = build_scene(mould, material, wall_material, contact_law, STANDARD_GRAVITY)
    handle = kind.add(sc, state, "ballast")
    x, r = kind.solid_spheres(state)
    z_top = float(np.max(x[:, 2] + r)) + 1e-4
    sc.add_plane(point=(0, 0, z_top), normal=(0, 0, -1), material="wall", name="tamper")
    dt = stable_dt(None, sc, dt_factor)
    sim = ballast.Simulation(sc, seed=seed, dt=dt, progress=False)
    area = math.pi * mould.radius ** 2
    d50 = float(np.median(kind.bounding_diameters(state)))
    n_top = max(area / (d50 * d50), 1.0)
    program = SinusoidLoad(0.55 * pressure * area, 0.45 * pressure * area, float(frequency))
    kn, cn = _platen_gains(sc, contact_law, material, wall_material, r,
                           kind.volumes(state) if kind.name == "clump" else None,
                           program.mean / n_top)
    every = servo_settings(frequency, dt)
    servo = ForceServo("tamper", program, kn=kn, every=every, alpha=1.0,
                       v_max=servo_speed_cap(program.maximum, n_top, kn, every * dt),
                       layers=1.0, cn=cn, incremental=True, record=True)
    sim.add(servo)
    chunk = max(int(0.005 / dt), 1)
    while servo.t0 is None:
        if sim.time > 0.5:
            raise InputError("tamping: the tamper did not seat on the lift within 0.5 s", None,
                             None, "tamp")
        sim.run(steps=chunk, progress=False)
    low = z_top
    n_left = int(math.ceil(int(cycles) / float(frequency) / dt))
    while n_left > 0:
        n = min(chunk, n_left)
        sim.run(steps=n, progress=False)
        n_left -= n
        low = min(low, float(sim.walls["tamper"].position[2]))
    kind.read(sim, state, handle)
    _, L, F = servo.tracking()
    track = float(np.sqrt(np.mean((F - L) ** 2)) / (L.max() - L.min())) if L.size else float("nan")
    return {"settlement": z_top - low, "tracking": track}


def _platen_gains(sc, contact_law, material, wall_material, r, clump_volumes, force):
    """``(kn, cn)`` of a servo-driven platen on the stones of scene ``sc`` (radii ``r``;
    ``clump_volumes``: the clumps' volumes, None for single spheres): with Hertz-Mindlin
    ``kn`` is the tangent stiffness of a platen contact at ``force`` [N] (`platen_stiffness`),
    else the linear wall contact's; ``cn`` the dashpot of the mean stone's mass (a member's
    contacts are damped with its clump's mass, docs/clumps.md) at the stones' restitution."""
    from ..materials import damping_ratio_from_restitution
    from .cyclic_box import _wall_kn
    if contact_law == "hertz":
        kn = platen_stiffness(material, wall_material, float(np.mean(r)), force)
    else:
        kn = _wall_kn(sc, material, wall_material)
    zeta = damping_ratio_from_restitution(float(material.get("restitution", 0.5)))
    vol = clump_volumes if clump_volumes is not None else 4 / 3 * np.pi * r ** 3
    m_mean = float(np.mean(material["density"] * vol))
    return kn, 2 * zeta * math.sqrt(m_mean * kn)


def layered_specimen(diameter=0.3, height=0.6, material=None, wall_material=None,
                     gradation="uow_triaxial", scale=1.0, layers=4, porosity_target=0.42,
                     compaction_friction=0.1, cc=0.3, kind=None, seed=1, local_damping=0.3,
                     dt_factor=0.2, contact_law=None, segments=32, cache=None,
                     restart=False, placement_stiffness=PLACEMENT_STIFFNESS, tamp=None,
                     progress=False):
    """A cylindrical specimen (``diameter`` x ``height`` [m]) built in ``layers`` compacted
    lifts (module text); returns a `ballast.scenes.specimen.Specimen` in a `Cylinder` region
    centred on the z axis, floor at z = 0.

    ``material``, ``wall_material``: `Scene.add_material` keywords of the stones and of the
    mould and platens. ``gradation`` sizes times ``scale``; ``kind``: spheres (default) or
    clumps (a `ballast.scenes.kinds` kind or its table). ``porosity_target``: the porosity
    aimed at [1] (it sets how many stones are made, and is stored beside the achieved one);
    ``compaction_friction``: the stones' friction while they are placed. ``cache`` and
    ``restart`` as `ballast.scenes.specimen.generate`. ``contact_law``: None takes
    `contact_law_of` the material (Hertz-Mindlin for a rock given by its E and nu).
    With Hertz-Mindlin the stones are placed (lifts and the last settle) with the linear law
    at the per-body stiffness ``placement_stiffness`` [N/m] (`PLACEMENT_STIFFNESS`): the
    packing is set by the stones' geometry and the compaction friction, not by their
    stiffness, and the rock's stiffness would cost 2-10x more steps; the test's consolidation
    then settles the specimen once more with the rock's own law.
    ``tamp``: None (poured lifts), or a dict ``pressure`` [Pa], ``frequency`` [Hz], ``cycles``:
    each lift is compacted by `tamp_lift` after it settles (the laboratory's vibratory
    hammer), at the stones' own friction and the rock's law.
    """
    from .gradation import get_gradation, sample_diameters
    from .kinds import kind_from_dict
    from .regions import Cylinder
    from .specimen import (Specimen, _key, _mean_volume, _run_stage, porosity_in_box, place)
    if material is None:
        raise InputError("the specimen needs the stones' material", None, None, "material")
    kind = kind_from_dict(kind)
    contact_law = contact_law_of(material, contact_law)
    if kind.name == "agglomerate":
        raise InputError("a layered triaxial specimen takes spheres or clumps", None, None,
                         "kind")
    layers = int(layers)
    if layers < 1:
        raise InputError(f"expected layers >= 1, got {layers!r}", None, None, "layers")
    R = 0.5 * float(diameter)
    region = Cylinder((0.0, 0.0), R, 0.0, float(height))
    meta = dict(test="triaxial", diameter=float(diameter), height=float(height),
                material=material, wall_material=wall_material,
                gradation=gradation if isinstance(gradation, str) else gradation.name,
                scale=scale, layers=layers, porosity_target=porosity_target,
                compaction_friction=compaction_friction, cc=cc, seed=seed,
                local_damping=local_damping, dt_factor=dt_factor, contact_law=contact_law,
                segments=segments, kind=kind.to_meta())
    if tamp is not None:
        tamp = {k: float(tamp[k]) for k in ("pressure", "frequency", "cycles")}
        meta["tamp"] = tamp
    rock, rock_wall, rock_law = material, dict(wall_material or material), contact_law
    if contact_law == "hertz":
        # placement with a soft linear law (docstring); the rock's E and nu are the test's
        meta["placement_stiffness"] = float(placement_stiffness)
        material = _placement_material(material, placement_stiffness)
        wall_material = _placement_material(wall_material or material, placement_stiffness)
        contact_law = "linear"
    meta["key"] = _key(meta)
    if restart and cache and os.path.exists(cache):
        sp = Specimen.load(cache, region)
        if sp.meta.get("key") == meta["key"]:
            return sp
    rng = np.random.default_rng(seed)
    sphere = kind.name == "sphere"
    g = get_gradation(gradation)
    # enough stones for the height at the target porosity, plus 10 % struck off
    solid = (1 - porosity_target) * region.footprint * height * 1.10 / (
        1.0 if sphere else kind.volume_factor())
    n = max(layers, int(round(solid / _mean_volume(g, scale, rng))))
    d = sample_diameters(g, n, rng, scale)
    st_all = kind.prepare(d, rng)
    lift = np.array_split(rng.permutation(n), layers)
    wall_material = dict(wall_material or material)
    compact = dict(material, friction=float(compaction_friction))
    from ..scene import STANDARD_GRAVITY
    g_eff = STANDARD_GRAVITY[2] * -(1 - local_damping)
    state, top = None, 0.0
    dt = None
    tamped = []
    for k, idx in enumerate(lift):
        st = {key: v[idx] for key, v in st_all.items()}
        bd = kind.bounding_diameters(st)
        x = place(Cylinder((0.0, 0.0), R, top, top + height), bd, cc, rng)
        st = kind.place(st, x, rng, 1.0)
        state = st if state is None else _concat(state, st)
        zmax = float((x[:, 2] + 0.5 * bd).max())
        mould = Cylinder((0.0, 0.0), R, 0.0, zmax + float(bd.max()))
        if dt is None:
            from .specimen import build_scene, stable_dt
            probe = build_scene(mould, compact, wall_material, contact_law)
            probe.add_spheres([[0, 0, 0.5], [0, 0, 0.7]], [0.5 * float(d.min())] * 2, "ballast")
            dt = stable_dt(None, probe, dt_factor)
        fall = math.sqrt(2 * max(zmax - top, 1e-9) / g_eff)
        settle = 3 * math.sqrt(2 * float(np.median(d)) / g_eff)
        _run_stage(mould, kind, state, compact, wall_material, contact_law, dt_factor,
                   local_damping, int((1.5 * fall + settle) / dt), seed, progress,
                   STANDARD_GRAVITY)
        if tamp is not None:
            tamped.append(tamp_lift(mould, kind, state, rock, rock_wall, rock_law,
                                    tamp["pressure"], tamp["frequency"], int(tamp["cycles"]),
                                    dt_factor, seed))
            kind.rest(state)
        # the next lift goes above the tops of this one's stones
        cx = kind.centroids(state)
        top = float(np.max(cx[:, 2] + 0.5 * kind.bounding_diameters(state)))
    state = kind.select(state, kind.centroids(state)[:, 2] <= height)
    kind.rest(state)
    settle = 3 * math.sqrt(2 * float(np.median(d)) / g_eff)
    _run_stage(region, kind, state, material, wall_material, contact_law, dt_factor,
               local_damping, int(settle / dt), seed, progress, STANDARD_GRAVITY)
    x, r = kind.solid_spheres(state)
    sp = Specimen(x, r, region, float(height), 0.0, meta)
    if tamped:
        # how each lift took its tamping (`tamp_lift`'s report), kept beside the specimen
        sp.meta["tamped"] = tamped
    if not sphere:
        sp.kind, sp.particles = kind, state
    d50 = sp.d50
    # one d50 below the stones' top where too few stones were made to reach the strike-off
    # (a packing looser than the target: else the void above them would count as pore space)
    top = min(float(height), float(np.max(x[:, 2] + r)))
    inner = Cylinder((0.0, 0.0), R - d50, d50, top - d50)
    lo, hi = inner.bounds
    sp.porosity = porosity_in_box(x, r, lo, hi, seed=seed, region=inner)
    sp.meta["porosity_target"] = porosity_target
    sp.meta["porosity_inner"] = dict(radius=R - d50, z0=d50, z1=top - d50)
    if cache:
        sp.save(cache)
    return sp


# ---------------------------------------------------------------------------- the test
@dataclass
class Triaxial:
    """A built cyclic triaxial test: the simulation, its platen servo, its membrane.

    The checkpoint holds the servo's, the membrane's and the test's state (keys
    ``force_servo:top_platen``, ``lateral_pressure``, ``triaxial``); `restart` rebuilds the
    test from it and its `run` continues to a new run file, bitwise as if the first run had
    gone on."""

    sim: object
    servo: object
    membrane: LateralPressure
    program: TriaxialLoad
    cycles: int
    info: dict = field(default_factory=dict)
    max_seating_time: float = 1.0
    record: RunRecord | None = None

    RECORD_KEY = "triaxial"

    @property
    def period(self):
        return 1.0 / self.program.frequency

    def run(self, path, samples_per_cycle=50, frames_per_cycle=4, consolidation_frames=10,
            progress=None, duration=None):
        """Seat the platen, consolidate, ramp and run ``cycles`` load cycles into run file
        ``path``; then store the test description in its root attribute ``triaxial_test``.

        ``duration`` [s]: stop that long after the first cycle's start instead (at most
        ``cycles`` periods; a strength probe needs only the rising half of its one cycle, and
        `analysis.triaxial.cycles` reads the cut cycle as incomplete).

        History samples fall on servo updates (the recorded target is that step's); frames
        (with contacts: the lateral stress is measured from them) ``frames_per_cycle`` per
        cycle, and at least ``consolidation_frames`` during the consolidation. A restarted
        test (`restart`) goes on with the sampling it had (the arguments are then not used)."""
        import ballast
        sim = self.sim
        load_time = self.cycles * self.period
        if duration is not None:
            if not 0 < duration <= load_time:
                raise InputError(f"expected 0 < duration <= cycles x period = {load_time:g} s,"
                                 f" got {duration!r}", None, None, "duration")
            load_time = float(duration)
        if self.record is None:
            spc = int(round(self.period / sim.dt))
            q = self.servo.every
            hist = max(spc // samples_per_cycle // q, 1) * q
            n_cons = int(self.program.consolidation_time / sim.dt)
            fe = min(max(spc // frames_per_cycle // hist, 1) * hist,
                     max(n_cons // max(consolidation_frames, 1) // hist, 1) * hist)
            self.record = sim.add(RunRecord(self.RECORD_KEY, dict(
                history_every=hist, frame_every=fe, info=self.info, cycles=self.cycles,
                max_seating_time=self.max_seating_time,
                # seating runs in chunks of whole samples from start_step; the decisions (seated?
                # the end step) fall on chunk ends, so a restart takes them where this run did
                chunk=max(int(0.02 / sim.dt) // hist, 1) * hist, start_step=int(sim.step),
                end_step=None)))
        rec = self.record.data
        hist, chunk, start = rec["history_every"], rec["chunk"], rec["start_step"]
        w = sim.add(ballast.RunWriter(path, every=rec["frame_every"], history_every=hist))
        finished = False
        try:
            while rec["end_step"] is None:
                left = chunk - (sim.step - start) % chunk
                if left == chunk:
                    if self.servo.t0 is not None:
                        end = self.servo.t0 + self.program.cycle_start + load_time
                        rec["end_step"] = int(sim.step + int(math.ceil(
                            (end - sim.time) / sim.dt / hist)) * hist)
                        break
                    if sim.time > self.max_seating_time:
                        raise InputError(f"the top platen did not seat within "
                                         f"{self.max_seating_time:g} s of simulated time",
                                         None, None, "seating")
                sim.run(steps=left, progress=False)
            sim.run(steps=rec["end_step"] - sim.step, progress=progress)
            finished = True
        finally:
            w.close()
            # an interrupted test (Ctrl-C, an error) keeps its description too, so that its
            # complete cycles can be read (`analysis.triaxial.cycles` marks the rest
            # incomplete); an error in writing it must not hide the one that stopped the run
            if self.servo.t0 is not None:
                try:
                    self._write_info(path)
                except Exception:
                    if finished:
                        raise
        return path

    def _write_info(self, path):
        t_seat = self.servo.t0
        self.info.update(t_seat=t_seat,
                         t_consolidated=t_seat + self.program.consolidation_time,
                         t0=t_seat + self.program.cycle_start)
        from .. import runfile
        runfile.write_test_attribute(path, runfile.TRIAXIAL_TEST, self.info)

    @classmethod
    def restart(cls, path, **kwargs):
        """The test of run file ``path`` at its latest checkpoint, ready to `run` on to a new
        run file, bitwise as if the first run had gone on (the membrane, the platen servo and
        the test's stage come back from the checkpoint's operation states). Keyword
        arguments go to `ballast.Simulation.restart` (e.g. threads)."""
        import ballast
        from .cyclic_box import ForceServo
        sim = ballast.Simulation.restart(path, **kwargs)
        rest = sim.restored_operations
        for key in (cls.RECORD_KEY, LateralPressure.key):
            if key not in rest:
                raise InputError(f"run file '{path}': its checkpoint holds no triaxial test "
                                 f"(operation state '{key}')", str(path), None, "operations")
        rec = rest[cls.RECORD_KEY]
        servo_key = f"force_servo:{rec['info']['platen_wall']}"
        if servo_key not in rest:
            raise InputError(f"run file '{path}': its checkpoint holds no servo state "
                             f"'{servo_key}'", str(path), None, "operations")
        # the operations again in their first order (membrane, servo, record)
        membrane = sim.add(LateralPressure.from_state(rest[LateralPressure.key]))
        servo = sim.add(ForceServo.from_state(rest[servo_key]))
        record = sim.add(RunRecord(cls.RECORD_KEY))
        d = record.data
        return cls(sim, servo, membrane, servo.program, int(d["cycles"]), dict(d["info"]),
                   d["max_seating_time"], record)


def recover_description(path):
    """Write the test description (root attribute ``triaxial_test``) of run file ``path`` from
    its latest checkpoint, for a run killed before it could (SIGKILL, a power cut: an
    interrupted `Triaxial.run` writes its own); returns the description (a dict). Cycles after
    the last history sample read as incomplete (`analysis.triaxial.cycles`). The write flags
    a killed writer leaves set are cleared first (`ballast.runfile.clear_crashed`, refused
    while the writer runs).

    >>> recover_description("killed_run.h5")["t0"]      # doctest: +SKIP
    0.1239
    """
    from .. import runfile
    from ..simulation import _json_array
    ck = runfile.read_checkpoint(path)
    ops = _json_array(ck, "operations", path) if "operations" in ck else {}
    rec = ops.get(Triaxial.RECORD_KEY)
    if rec is None:
        raise InputError(f"run file '{path}': its checkpoint holds no triaxial test "
                         f"(operation state '{Triaxial.RECORD_KEY}')", str(path), None,
                         "operations")
    info = dict(rec["info"])
    servo = ops.get(f"force_servo:{info['platen_wall']}", {})
    if servo.get("t0") is None:
        raise InputError(f"run file '{path}': the platen had not seated at the latest "
                         "checkpoint: no load cycle to describe", str(path), None, "t0")
    t_seat = float(servo["t0"])
    info.update(t_seat=t_seat, t_consolidated=t_seat + float(info["consolidation_time"]),
                t0=t_seat + float(info["consolidation_time"]) + float(info["ramp_time"]))
    if runfile.write_state(path)[0] == "crashed":
        runfile.clear_crashed(path)       # a killed writer's flags bar every write open
    runfile.write_test_attribute(path, runfile.TRIAXIAL_TEST, info)
    return info


def restart(path, new_path, progress=None, **kwargs):
    """Continue the triaxial test of run file ``path`` from its latest checkpoint into run
    file ``new_path`` (returned): `Triaxial.restart` then `Triaxial.run`."""
    return Triaxial.restart(path, **kwargs).run(new_path, progress=progress)


def build(specimen, material, wall_material, confining_pressure, deviator_min, deviator_max,
          frequency, cycles=10, consolidation_time=None, ramp_time=None, alpha=1.0,
          n_theta=None, n_z=None, bands=None, membrane_every=None, servo_every=None,
          v_max=None, local_damping=0.0, contact_law=None, dt_factor=0.2, seed=1,
          simulation=None, progress=False):
    """A `Triaxial` test on a ``specimen`` of `layered_specimen`: the mould replaced by the
    membrane (`LateralPressure` at ``confining_pressure`` sigma3' [Pa]), a bottom platen (plane
    at the floor) and a top platen (plane 0.1 mm above the highest stone) driven by the cyclic
    box's `ForceServo` through a `TriaxialLoad` (deviator ``deviator_min`` .. ``deviator_max``
    [Pa] at ``frequency`` [Hz], ``cycles`` cycles).

    Defaults: ``consolidation_time`` [s] 20 times the time a compression wave takes to cross
    the specimen at the contact stiffness (at least one load period), ``ramp_time`` one load
    period; ``n_theta``, ``n_z`` cells of about one d50 (``n_z`` a multiple of ``bands``, the
    height bands of the lateral-stress check, default 5); ``membrane_every`` steps between
    membrane updates (default: the time a stone of d50 takes to move 1 % of d50 at the
    platen's peak speed, at most 20); ``servo_every`` from `servo_settings`, ``v_max`` one
    mean contact overlap at the peak load per update (module text, "Servo gain").
    ``simulation``: further `Simulation` keyword arguments (a study's [run] table).
    ``contact_law``: None takes `contact_law_of` the material; with Hertz-Mindlin the servo's
    and the membrane's stiffness ``kn`` is the Hertz tangent stiffness of a platen contact at
    the mean cycle load (`platen_stiffness`).
    """
    import ballast
    from .cyclic_box import ForceServo
    from .specimen import stable_dt
    contact_law = contact_law_of(material, contact_law)
    R = specimen.region.radius
    H = float(specimen.bed_depth)
    x, r = specimen.centers, specimen.radii
    z_top = float(np.max(x[:, 2] + r)) + 1e-4
    d50 = specimen.d50
    sc = ballast.Scene(contact_law=contact_law)
    sc.add_material("ballast", **material)
    sc.add_material("wall", **(wall_material or material))
    sc.add_plane(point=(0, 0, 0), normal=(0, 0, 1), material="wall", name="bottom_platen")
    sc.add_plane(point=(0, 0, z_top), normal=(0, 0, -1), material="wall", name="top_platen")
    specimen.add_to(sc, "ballast")
    dt = stable_dt(None, sc, dt_factor)
    sim = ballast.Simulation(sc, seed=seed, dt=dt, local_damping=local_damping,
                             progress=progress, **dict(simulation or {}))
    area = math.pi * R * R
    n_plat = area / (d50 * d50)                # about one contact per stone on the platen
    mean_load = area * (float(confining_pressure)
                        + 0.5 * (float(deviator_min) + float(deviator_max)))
    clumps = getattr(specimen, "kind", None) is not None and specimen.kind.name == "clump"
    kn, cn = _platen_gains(sc, contact_law, material, wall_material or material, r,
                           specimen.kind.volumes(specimen.particles) if clumps else None,
                           mean_load / n_plat)
    layers = max(z_top / d50, 1.0)
    # the contact stiffness as a modulus: kn / d50 [Pa]; its wave speed sets the consolidation
    rho_b = float(material["density"]) * (1 - specimen.porosity)
    c_wave = math.sqrt(kn / d50 / rho_b)
    period = 1.0 / float(frequency)
    if consolidation_time is None:
        consolidation_time = max(20 * z_top / c_wave, period)
    if ramp_time is None:
        ramp_time = period
    program = TriaxialLoad(area, float(confining_pressure), float(deviator_min),
                           float(deviator_max), float(frequency), float(consolidation_time),
                           float(ramp_time))
    servo_every = (servo_settings(frequency, dt, alpha) if servo_every is None
                   else int(servo_every))
    if v_max is None:
        # one mean contact overlap at the peak load per update: faster, the platen would
        # overrun its contacts within one update; slower, it caps a yielding specimen's flow
        v_max = servo_speed_cap(program.maximum, n_plat, kn, servo_every * dt)
    servo = ForceServo("top_platen", program, kn=kn, every=servo_every, alpha=alpha,
                       v_max=v_max, layers=layers, cn=cn, incremental=True, record=False)
    bands = 5 if bands is None else int(bands)
    if n_z is None:
        n_z = bands * max(1, int(round(H / d50 / bands)))
    if n_z % bands:
        raise InputError(f"n_z ({n_z}) must be a multiple of bands ({bands})", None, None,
                         "n_z")
    if n_theta is None:
        n_theta = max(6, int(round(2 * math.pi * R / d50)))
    if membrane_every is None:
        v_peak = 2 * math.pi * frequency * program.amplitude / (n_plat * kn / layers)
        membrane_every = int(min(20, max(1, 0.01 * d50 / max(v_peak, 1e-12) / dt)))
    membrane = LateralPressure(confining_pressure, "bottom_platen", "top_platen", n_theta,
                               n_z, every=int(membrane_every), ramp_time=0.0)
    sim.add(membrane)
    sim.add(servo)
    info = dict(platen_wall="top_platen", bottom_wall="bottom_platen",
                program=program.to_dict(), confining_pressure=float(confining_pressure),
                deviator_min=float(deviator_min), deviator_max=float(deviator_max),
                frequency=float(frequency), cycles=int(cycles), t0=None, t_seat=None,
                t_consolidated=None, consolidation_time=float(consolidation_time),
                ramp_time=float(ramp_time), area=area, diameter=2 * R, height=H,
                platen_start=z_top, kn=kn, contact_law=contact_law,
                youngs_modulus=material.get("youngs_modulus"),
                poisson_ratio=material.get("poisson_ratio", 0.25),
                friction=material.get("friction", 0.5),
                rolling_friction=material.get("rolling_friction", 0.0),
                spheres_per_stone=float(specimen.n) / max(int(specimen.n_particles), 1),
                membrane=dict(n_theta=int(n_theta), n_z=int(n_z),
                                                         every=int(membrane_every)),
                bands=bands,
                servo=dict(every=servo_every, alpha=alpha, v_max=v_max, layers=layers, cn=cn),
                porosity=specimen.porosity,
                porosity_target=specimen.meta.get("porosity_target"),
                n_spheres=int(specimen.n), n_stones=int(specimen.n_particles), d50=d50, dt=dt)
    return Triaxial(sim, servo, membrane, program, int(cycles), info)
