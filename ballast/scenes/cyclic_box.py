"""Ballast box under cyclic load: box walls, a sleeper resting on the bed, a force servo.

The sleeper is a rigid cuboid mesh (wall ``sleeper``) placed on the bed surface. A
`ForceServo` drives it so that the force the bed exerts on it follows a load program
(`SinusoidLoad` or the several-axle `TrainLoad`). The run file's history group then holds, at
every sample, the sleeper force (``wall_force``), its displacement (``wall_displacement``) and
the target (``load``), and the root attribute ``cyclic_test`` describes the test (t0, the
end of seating; frequency; cycles; sleeper area; bed depth ...), so the settlement per cycle
and the resilient modulus follow from the file alone: `analysis.settlement.cycles` (the
solver computes none of them).

Control law (every ``every`` steps, update interval Tu = every * dt)::

    e   = L(t) - F_z                     target minus measured force [N] (F_z > 0: bed pushes up)
    n   = max(Nc, 1)                     Nc: contacts on the sleeper now
    k   = n kn / layers                  stiffness estimate [N/m] (contacts of stiffness kn)
    c   = n cn                           dashpot estimate [N s/m], cn = 2 zeta sqrt(m kn)
    v_z = -(alpha * e + L(t + Tu) - L(t) - c v_old) / (k Tu + c)    [m/s], |v_z| <= v_max

The servo of Itasca's PFC (gain alpha A/(kn Nc dt), for a force instead of a stress) with a
feed-forward of the target's change, and with the contact dashpots in the plant: a velocity v
after v_old, held for Tu, changes the force by about ``k Tu v + c (v - v_old)``, so
``alpha = 1`` would cancel the error in one update for a bed as stiff as the estimate
(``incremental``; without the ``c v_old`` term, the law `ForceServo` keeps by default, each
update starts from rest, and where c >> k Tu a period-2 oscillation decays only slowly).

The box's servo is derived from the bed and the load (`build`, the same definitions as the
triaxial platen's, `ballast.scenes.triaxial` "Servo gain"): ``layers = H / d50`` (the stone
layers in series under the sleeper, so the estimate is Nc kn d50 / H), ``every`` from
`servo_settings` (an RMS error of 1 % of the amplitude while the bed is down to 1/12 of the
estimate, as a yielding first cycle is), ``v_max`` from `servo_speed_cap` (one mean contact
overlap at the peak load per update, with Nc = A / d50^2) and, while it seats, the cap
`seating_speed` (the speed at which the dashpots alone would carry L(0): faster, the seat
ends on the blow). The earlier fixed settings (every 5 steps, layers 1, v_max 0.1 m/s, not
incremental) made the demo's sleeper sink at the cap in its first cycle carrying a fraction of
its target (21 % tracking error in cycle 1, so the first cycle's settlement measured the
servo); they are still there as arguments. `ForceServo.capped` counts the updates after the
seat at which the cap bound (0 in the box's tests).

Stones (issue 16 part 4): without materials of its own a box takes the calibrated set of the
cyclic triaxial test (`calibrated_materials`, `calibrated_kind`: `ballast.scenes.triaxial
.CALIBRATED`, its one owner: latite basalt under Hertz-Mindlin, clumps of the shape library,
steel walls and sleeper), on a bed compacted towards the porosity of a tamped bed
(`compacted_bed`, `TAMPED_POROSITY`). With Hertz the servo's contact stiffness ``kn`` is the
triaxial platen's (`sleeper_stiffness`: the tangent stiffness at the mean load per sleeper
contact), so gains and cap follow from the same definitions.

Example
-------
>>> from ballast.scenes.cyclic_box import SinusoidLoad, TrainLoad
>>> L = SinusoidLoad(mean=10e3, amplitude=8e3, frequency=5.0)
>>> round(L(0.0)), round(L(0.1))          # starts at the minimum, peaks half a period later
(2000, 18000)
>>> T = TrainLoad(peak=20e3, base=2e3, speed=25.0)
>>> round(T.frequency, 2)                 # one car (25 m) per period
1.0
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..operations import Operation, Periodic, RunRecord, pack_floats, unpack_floats


# ---------------------------------------------------------------------------- load programs
@dataclass(frozen=True)
class SinusoidLoad:
    """``L(t) = mean - amplitude cos(2 pi f t)`` [N] for t >= 0: starts at the minimum."""

    mean: float
    amplitude: float
    frequency: float

    def __post_init__(self):
        if not (self.frequency > 0):
            raise InputError(f"expected a positive frequency [Hz], got {self.frequency!r}",
                             None, None, "frequency")
        if not (0 <= self.amplitude <= self.mean):
            raise InputError(f"expected 0 <= amplitude <= mean (the sleeper is pushed, never "
                             f"pulled), got mean {self.mean}, amplitude {self.amplitude}", None,
                             None, "amplitude")

    def __call__(self, t):
        return self.mean - self.amplitude * np.cos(2 * math.pi * self.frequency * np.asarray(t))

    @property
    def minimum(self):
        return self.mean - self.amplitude

    @property
    def maximum(self):
        return self.mean + self.amplitude

    def to_dict(self):
        return {"type": "sinusoid", "mean": self.mean, "amplitude": self.amplitude,
                "frequency": self.frequency}


@dataclass(frozen=True)
class TrainLoad:
    """Load on one sleeper from a train of identical cars passing at ``speed`` [m/s].

    Each axle adds a bell ``(peak - base) exp(-(x / w)^2)`` [N] as it passes at distance x [m]
    (``w = influence_length``, about two sleeper spacings: the rail spreads an axle load over
    3-5 sleepers); ``base`` [N] is the static preload. Axle positions within a car
    ``axles`` [m] default to a 25 m passenger car with bogie centres 17.5 m apart and 2.5 m
    axle spacing (typical of Chinese CRH and European coaches). The period is one car,
    ``frequency = speed / car_length``.
    """

    peak: float
    base: float
    speed: float
    car_length: float = 25.0
    axles: tuple = (2.5, 5.0, 20.0, 22.5)
    influence_length: float = 1.2

    def __post_init__(self):
        if not (self.speed > 0 and self.car_length > 0 and self.influence_length > 0):
            raise InputError("train load: speed, car_length and influence_length must be > 0",
                             None, None, "train")
        if not (0 <= self.base <= self.peak):
            raise InputError("train load: expected 0 <= base <= peak [N]", None, None, "peak")

    @property
    def frequency(self):
        return self.speed / self.car_length

    def __call__(self, t):
        x = (self.speed * np.asarray(t, float)) % self.car_length
        s = 0.0
        for a in self.axles:
            for shift in (-self.car_length, 0.0, self.car_length):
                s = s + np.exp(-((x - a - shift) / self.influence_length) ** 2)
        return self.base + (self.peak - self.base) * s

    @property
    def minimum(self):
        return float(np.min(self(np.linspace(0, 1 / self.frequency, 2001))))

    @property
    def maximum(self):
        return float(np.max(self(np.linspace(0, 1 / self.frequency, 2001))))

    @property
    def mean(self):
        return float(np.mean(self(np.linspace(0, 1 / self.frequency, 2001))))

    @property
    def amplitude(self):
        return 0.5 * (self.maximum - self.minimum)

    def to_dict(self):
        return {"type": "train", "peak": self.peak, "base": self.base, "speed": self.speed,
                "car_length": self.car_length, "axles": list(self.axles),
                "influence_length": self.influence_length}


def load_from_dict(d):
    """A load program from its ``to_dict`` form (the scene file's ``[load]`` table)."""
    d = dict(d)
    t = d.pop("type", "sinusoid")
    try:
        if t == "sinusoid":
            return SinusoidLoad(float(d["mean"]), float(d["amplitude"]), float(d["frequency"]))
        if t == "train":
            if "axles" in d:
                d["axles"] = tuple(d["axles"])
            return TrainLoad(**d)
        if t == "triaxial":
            from .triaxial import TriaxialLoad
            return TriaxialLoad(**{k: float(v) for k, v in d.items()})
    except KeyError as exc:
        raise InputError(f"load type {t!r} needs {exc.args[0]!r}", None, None, "load") from None
    except TypeError as exc:
        raise InputError(f"load: {exc}", None, None, "load") from None
    raise InputError(f"unknown load type {t!r} (expected sinusoid, train or triaxial)", None, None,
                     "load.type")


# ---------------------------------------------------------------------------- the servo
class ForceServo(Operation):
    """Drive wall ``wall`` vertically so that the bed's force on it follows ``program``.

    Parameters
    ----------
    wall : str
        Wall name (a mesh or plane whose normal force is vertical).
    program : callable
        Target load L(t) [N] (downward on the bed), t counted from ``t0`` [s].
    t0 : float or None
        Simulated time [s] at which the program starts. None: first seat the sleeper (hold
        the target L(0) until the force, averaged over 5 ms, reaches 0.9 L(0)), then
        start the program there.
    every : int
        Steps between updates.
    alpha : float
        Fraction of the error corrected per update for a bed as stiff as its contacts.
    kn : float
        Normal contact stiffness [N/m] of a sphere-sleeper contact (the gain's scale).
    v_max : float
        Largest sleeper speed [m/s].
    layers : float
        Number of grain layers the load passes through in series (bed depth / d50): the
        stiffness estimate is Nc kn / layers.
    cn : float
        Normal dashpot [N s/m] of one sphere-sleeper contact.
    incremental : bool
        Count the dashpot force already there: a velocity v after v_old changes the force by
        ``k Tu v + c (v - v_old)``, so ``v_z = -(alpha e + ff - c v_old) / (k Tu + c)``. Without
        it (the default, as the box was calibrated) the law above treats each update as
        starting from rest; where ``c >> k Tu`` (an update interval of a few steps on a
        many-contact platen) that leaves a period-2 oscillation that decays only as
        ``(c / (k Tu + c))^n``. The triaxial platen (`ballast.scenes.triaxial`) uses it.
    record : bool
        Keep the target and measured force of every update (`tracking`; they go into every
        checkpoint). False for a servo updated every step over a long test: the run file's
        history holds both at every sample, which is what the analysis reads.
    v_seat : float or None
        Largest speed [m/s] while seating (None: ``v_max``); the box's is `seating_speed`.

    Notes
    -----
    Attribute ``capped``: the number of updates after t0 at which the speed cap bound (kept in
    the checkpoint).

    Record: `tracking` gives the target and measured force at every update after ``t0``
    (the tracking error per cycle is `analysis.settlement.cycles`'s, from the run file).

    Run file and restarts: it provides the history variable ``load`` (the target L at its
    last update [N]); its `key` is ``force_servo:<wall>``, and `state` holds its settings,
    the program (``to_dict``), the seat time t0, the seating average and the record, so
    `from_state` rebuilds it exactly and a restarted run goes on mid-cycle bitwise.
    """

    provides = frozenset({"load"})

    def __init__(self, wall, program, kn, t0=None, every=5, alpha=1.0, v_max=0.1,
                 layers=1.0, cn=0.0, amplitude=None, incremental=False, record=True,
                 v_seat=None):
        self.wall = wall
        self.program = program
        self.kn = float(kn)
        self.t0 = None if t0 is None else float(t0)
        self.every = int(every)
        self.alpha = float(alpha)
        self.v_max = float(v_max)
        self.layers = float(layers)
        self.cn = float(cn)
        self.incremental = bool(incremental)
        self.record = bool(record)
        self.v_seat = None if v_seat is None else float(v_seat)
        self._v = 0.0              # velocity set at the last update [m/s] (incremental)
        if not (0 < self.alpha <= 1):
            raise InputError(f"expected 0 < alpha <= 1, got {alpha!r}", None, None, "alpha")
        self.trigger = Periodic(self.every)
        self.amplitude = amplitude
        self.times, self.targets, self.forces = [], [], []
        self.load = None           # target at the last update [N]
        self._favg = 0.0
        self.capped = 0            # updates after t0 at which the speed cap bound

    @property
    def key(self):
        return f"force_servo:{self.wall}"

    def history_values(self, sim):
        return {} if self.load is None else {"load": self.load}

    def state(self):
        out = {"wall": self.wall, "program": self.program.to_dict(), "kn": self.kn,
               "t0": self.t0, "every": self.every, "alpha": self.alpha, "v_max": self.v_max,
               "layers": self.layers, "cn": self.cn, "amplitude": self.amplitude,
               "favg": self._favg, "load": self.load,
               "times": pack_floats(self.times), "targets": pack_floats(self.targets),
               "forces": pack_floats(self.forces), "capped": self.capped}
        if self.incremental:           # (absent: the box's checkpoints stay as they were)
            out.update(incremental=True, v=self._v)
        if not self.record:
            out["record"] = False
        if self.v_seat is not None:
            out["v_seat"] = self.v_seat
        return out

    def restore(self, state):
        mine = self.state()
        for k in ("wall", "program", "kn", "every", "alpha", "v_max", "layers", "cn"):
            if state[k] != mine[k]:
                raise InputError(f"the checkpoint's servo has {k} = {state[k]!r}, this one "
                                 f"{mine[k]!r}", None, None, k)
        if bool(state.get("incremental", False)) != self.incremental:
            raise InputError(f"the checkpoint's servo has incremental = "
                             f"{state.get('incremental', False)!r}, this one "
                             f"{self.incremental!r}", None, None, "incremental")
        self._v = float(state.get("v", 0.0))
        self.capped = int(state.get("capped", 0))
        self.t0 = state["t0"]
        self._favg = state["favg"]
        self.load = state["load"]
        self.times, self.targets, self.forces = (
            unpack_floats(state[k]).tolist() for k in ("times", "targets", "forces"))

    @classmethod
    def from_state(cls, state):
        """The servo whose `state` this is, in that state."""
        servo = cls(state["wall"], load_from_dict(state["program"]), kn=state["kn"],
                    every=state["every"], alpha=state["alpha"], v_max=state["v_max"],
                    layers=state["layers"], cn=state["cn"], amplitude=state["amplitude"],
                    incremental=state.get("incremental", False),
                    record=state.get("record", True), v_seat=state.get("v_seat"))
        servo.restore(state)
        return servo

    def target(self, t):
        if self.t0 is None:          # seating: hold the program's starting load
            return float(self.program(0.0))
        return float(self.program(max(t - self.t0, 0.0)))

    def attach(self, sim):
        self._k = sim.scene.wall_index(self.wall)
        self._favg = 0.0
        self.act(sim)

    def resume(self, sim):
        # restored: the wall already moves as this servo last set it (checkpoint wall_motion)
        self._k = sim.scene.wall_index(self.wall)

    def act(self, sim):
        t = sim.time
        tu = self.every * sim.dt
        L = self.target(t)
        F = float(sim.wall_forces()[self._k][2])
        c = sim.contacts()
        nc = int(np.count_nonzero(c["j"] == -(self._k + 1)))
        k = max(nc, 1) * self.kn / self.layers
        cd = max(nc, 1) * self.cn
        e = L - F
        ff = 0.0 if self.t0 is None else self.target(t + tu) - L
        if self.incremental:
            v = -(self.alpha * e + ff - cd * self._v) / (k * tu + cd)
        else:
            v = -(self.alpha * e + ff) / (k * tu + cd)
        cap = self.v_max if self.t0 is not None or self.v_seat is None else self.v_seat
        if abs(v) > cap:
            v = math.copysign(cap, v)
            if self.t0 is not None:
                self.capped += 1
        self._v = v
        sim.set_wall_velocity(self._k, (0.0, 0.0, v))
        self.load = L
        if self.t0 is None:
            # seated once the force, averaged over about 5 ms (single stones rattle), has
            # reached 0.9 L(0)
            self._favg += (F - self._favg) * min(1.0, tu / 0.005)
            if self._favg >= 0.9 * L:
                self.t0 = t
        elif self.record:
            self.times.append(t)
            self.targets.append(L)
            self.forces.append(F)

    def tracking(self):
        """(times [s], targets [N], measured forces [N]) at the updates after t0."""
        return np.array(self.times), np.array(self.targets), np.array(self.forces)


# ---------------------------------------------------------------------------- servo gains
def servo_settings(frequency, dt, alpha=1.0, target=0.01, r_min=1.0 / 12.0):
    """Steps between a `ForceServo`'s updates: the largest number within
    ``Tu = target alpha r_min / (2 pi f (1 - r_min))`` [s] (``frequency`` f [Hz], ``dt``
    [s]), for an RMS error of at most ``target`` of the amplitude while the bed is down to
    ``r_min`` of the servo's stiffness estimate (`ballast.scenes.triaxial`, "Servo gain")."""
    tu = target * alpha * r_min / (2 * math.pi * frequency * (1 - r_min))
    return max(1, int(tu / dt))


def servo_speed_cap(f_max, contacts, kn, tu):
    """A `ForceServo`'s speed cap [m/s]: one mean contact overlap at the peak load ``f_max``
    [N] over ``contacts`` contacts of stiffness ``kn`` [N/m] per update interval ``tu`` [s].
    Faster, the wall would overrun its contacts within one update; a lower cap binds while a
    yielding bed flows in the first cycle."""
    return float(f_max) / float(contacts) / float(kn) / float(tu)


def seating_speed(f_seat, contacts, cn):
    """Seating speed cap [m/s]: the speed at which the dashpots ``cn`` [N s/m] of ``contacts``
    contacts alone carry the seating load ``f_seat`` [N]. Faster, the seat ends on the blow of
    the impact (the seating average reaches 0.9 L(0) on dashpot force) before the bed has
    taken the load statically."""
    return float(f_seat) / (float(contacts) * float(cn))


# ---------------------------------------------------------------------------- the scene
def sleeper_mesh(lo, hi):
    """Closed cuboid ``lo``..``hi`` [m] as 8 vertices and 12 outward triangles."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    v = np.array([[lo[0], lo[1], lo[2]], [hi[0], lo[1], lo[2]], [hi[0], hi[1], lo[2]],
                  [lo[0], hi[1], lo[2]], [lo[0], lo[1], hi[2]], [hi[0], lo[1], hi[2]],
                  [hi[0], hi[1], hi[2]], [lo[0], hi[1], hi[2]]])
    t = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                  [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])
    return v, t


@dataclass
class CyclicBox:
    """A built cyclic box test: the `ballast.Simulation`, its servo and the geometry.

    `run` writes the test to a run file; `restart` rebuilds the test from a run file's
    checkpoint (the servo and the test's progress included), and its `run` continues it to a
    new run file, bitwise as if the first run had gone on.
    """

    sim: object
    servo: ForceServo
    program: object
    sleeper_area: float
    bed_depth: float
    sleeper_bottom: float
    cycles: int
    info: dict = field(default_factory=dict)
    max_seating_time: float = 2.0
    record: RunRecord | None = None

    #: checkpoint key of the test's description and progress (a `RunRecord`)
    RECORD_KEY = "cyclic_box"

    @property
    def period(self):
        return 1.0 / self.program.frequency

    def run(self, path, samples_per_cycle=40, frames_per_cycle=10, progress=None):
        """Seat the sleeper, run ``cycles`` load cycles, writing the run file ``path``; then store
        the test description (`info`) in the file's root attribute ``cyclic_test`` (JSON).

        Frames are evenly spaced in time, seating included: one frame interval (``frame_every``
        steps, ``frames_per_cycle`` frames per load cycle, rounded down to whole history
        samples, so at least that many) is also the length of the seating's run calls, whose
        ends the writer would otherwise add as frames. A restarted box (`restart`) goes on from
        its checkpoint with the sampling it had (``samples_per_cycle`` and
        ``frames_per_cycle`` are then not used)."""
        import ballast
        sim = self.sim
        if self.record is None:
            spc = int(round(self.period / sim.dt))
            # samples on servo updates, so the recorded load is the target at that very step
            q = self.servo.every
            hist = max(spc // samples_per_cycle // q, 1) * q
            frame_every = max(spc // frames_per_cycle // hist, 1) * hist
            self.record = sim.add(RunRecord(self.RECORD_KEY, dict(
                info=self.info, sleeper_area=self.sleeper_area, bed_depth=self.bed_depth,
                sleeper_bottom=self.sleeper_bottom, cycles=self.cycles,
                max_seating_time=self.max_seating_time, history_every=hist,
                frame_every=frame_every,
                # seating runs in chunks of one frame interval (whole samples) from
                # start_step, so no run call ends off the frame grid; end_step is set once
                # seated
                chunk=frame_every, start_step=int(sim.step), end_step=None,
                # each checkpoint rewrites the servo's whole record: about two per cycle
                checkpoint_every=max(frames_per_cycle // 2, 1))))
        rec = self.record.data
        hist, chunk, start = rec["history_every"], rec["chunk"], rec["start_step"]
        w = sim.add(ballast.RunWriter(path, every=rec["frame_every"], history_every=hist,
                                      checkpoint_every=rec.get("checkpoint_every", 1)))
        try:
            while rec["end_step"] is None:
                # the test's decisions fall on chunk ends, as in an uninterrupted run
                left = chunk - (sim.step - start) % chunk
                if left == chunk:
                    if self.servo.t0 is not None:
                        end = self.servo.t0 + self.cycles * self.period
                        rec["end_step"] = int(sim.step + int(math.ceil(
                            (end - sim.time) / sim.dt / hist)) * hist)
                        break
                    if sim.time > self.max_seating_time:
                        raise InputError(f"the sleeper did not seat on the bed within "
                                         f"{self.max_seating_time:g} s of simulated time",
                                         None, None, "seating")
                sim.run(steps=left, progress=False)
            self.info["t0"] = self.servo.t0
            sim.run(steps=rec["end_step"] - sim.step, progress=progress)
        finally:
            w.close()
        if isinstance(self.info.get("servo"), dict):
            self.info["servo"]["capped"] = int(self.servo.capped)
        write_test_info(path, self.info)
        return path

    @classmethod
    def restart(cls, path, **kwargs):
        """The test of run file ``path`` at its latest checkpoint, ready to `run` on (to a new
        run file). Keyword arguments go to `ballast.Simulation.restart` (e.g. threads)."""
        import ballast
        sim = ballast.Simulation.restart(path, **kwargs)
        rest = sim.restored_operations
        if cls.RECORD_KEY not in rest:
            raise InputError(f"run file '{path}': its checkpoint holds no cyclic box test "
                             "(operation state 'cyclic_box')", str(path), None, "operations")
        rec = rest[cls.RECORD_KEY]
        servo_key = f"force_servo:{rec['info']['sleeper_wall']}"
        if servo_key not in rest:
            raise InputError(f"run file '{path}': its checkpoint holds no servo state "
                             f"'{servo_key}'", str(path), None, "operations")
        # the operations again in their first order (servo, record), each restored when added
        servo = sim.add(ForceServo.from_state(rest[servo_key]))
        record = sim.add(RunRecord(cls.RECORD_KEY))
        d = record.data
        return cls(sim, servo, servo.program, d["sleeper_area"], d["bed_depth"],
                   d["sleeper_bottom"], int(d["cycles"]), dict(d["info"]),
                   d["max_seating_time"], record)


def write_test_info(path, info):
    """Store the test description ``info`` in the run file's root attribute ``cyclic_test``
    (JSON; its keys are the schema's, `ballast.runfile.TEST_ATTRIBUTES`)."""
    from .. import runfile
    runfile.write_test_attribute(path, runfile.CYCLIC_TEST, info)


#: Porosity of a tamped ballast bed [1], the target of `compacted_bed`: clean ballast has
#: about 45 % voids (Feldman & Nissen, Queensland Rail, "Percentage void contamination"),
#: which compaction and tamping lower; 0.40 is the middle of the 0.36-0.45 of placed
#: specimens (docs/scenes.md, "The calibrated box"), the same target as the calibrated
#: triaxial specimen's (benchmarks/calibrate_triaxial.py)
TAMPED_POROSITY = 0.40


def calibrated_materials():
    """``{"ballast": ..., "wall": ...}`` of the calibrated set (`ballast.scenes.triaxial
    .CALIBRATED`, its one owner): latite basalt under Hertz-Mindlin with the calibrated
    friction and rolling friction, steel walls and sleeper (`ballast.materials.ROCKS`)."""
    from .triaxial import default_materials
    return default_materials()


def calibrated_kind():
    """The calibrated stone shape (`ballast.scenes.triaxial.CALIBRATED` ``kind``: clumps of
    the shape library)."""
    from .triaxial import default_kind
    return default_kind()


def compacted_bed(region, material=None, wall_material=None, gradation="tbt2140_special",
                  scale=1.0, bed_depth=0.15, kind="calibrated",
                  porosity_target=TAMPED_POROSITY, compaction_friction=0.1, cc=0.3, pattern=0, seed=1,
                  cache=None, restart=False, local_damping=0.3, dt_factor=0.2,
                  placement_stiffness=None, progress=False):
    """A box bed compacted towards the porosity of a tamped bed (`TAMPED_POROSITY`); returns
    the `ballast.scenes.specimen.Specimen` of `ballast.scenes.specimen.generate` (the shared
    specimen code: placement, deposition, strike-off at ``bed_depth`` [m], porosity one d50
    inside the walls, floor and top).

    Compaction as the triaxial's `ballast.scenes.triaxial.layered_specimen` does it: the
    stones are deposited with ``compaction_friction`` in place of their own friction (they
    slide into a denser packing, as under the tamping tines and the vibratory hammer), and a
    rock given by its E and nu (Hertz-Mindlin) is placed with the linear law at
    ``placement_stiffness`` [N/m] (default the triaxial's `PLACEMENT_STIFFNESS`: the packing
    is the geometry's; the test's seating then loads it with the rock's own law). The box
    bed is one lift (3-5 stones deep: the triaxial's lifts are 2-4 d50 each).
    ``material``, ``wall_material``, ``kind`` default to the calibrated set
    (`calibrated_materials`, ``"calibrated"``: `calibrated_kind`). ``porosity_target`` sets
    how many stones are made and is stored in ``meta["porosity_target"]`` beside the achieved
    ``porosity``."""
    from .specimen import generate
    from .triaxial import PLACEMENT_STIFFNESS, _placement_material, contact_law_of
    d = calibrated_materials()
    material = d["ballast"] if material is None else dict(material)
    wall_material = d["wall"] if wall_material is None else dict(wall_material)
    if isinstance(kind, str) and kind == "calibrated":
        kind = calibrated_kind()
    compact = dict(material, friction=float(compaction_friction))
    wall = dict(wall_material)
    ps = PLACEMENT_STIFFNESS if placement_stiffness is None else float(placement_stiffness)
    if contact_law_of(material) == "hertz":
        compact = _placement_material(compact, ps)
        wall = _placement_material(wall, ps)
    sp = generate(region, compact, wall, gradation=gradation, scale=scale,
                  bed_depth=bed_depth, porosity_estimate=porosity_target, cc=cc, pattern=pattern,
                  kind=kind,
                  seed=seed, cache=cache, restart=restart, local_damping=local_damping,
                  dt_factor=dt_factor, contact_law="linear", progress=progress)
    sp.meta["porosity_target"] = float(porosity_target)
    sp.meta["compaction_friction"] = float(compaction_friction)
    return sp


def sleeper_stiffness(material, wall_material, radius, force, contact_law):
    """The servo's ``kn`` [N/m]: one stone-sleeper contact's normal stiffness. Hertz-Mindlin:
    the tangent stiffness at ``force`` [N] per contact (`ballast.scenes.triaxial
    .platen_stiffness`, the triaxial platen's definition; ``radius`` [m] the mean member
    sphere); linear: the contact's series spring (`_wall_kn`)."""
    if contact_law == "hertz":
        from .triaxial import platen_stiffness
        return platen_stiffness(material, wall_material, radius, force)
    return _wall_kn(None, material, wall_material)


def build(specimen, material, wall_material, program, cycles=10, sleeper_width=None,
          sleeper_length=None, sleeper_height=0.15, gap=0.005, servo_every=None, alpha=1.0,
          v_max=None, layers=None, incremental=True, record=False, v_seat=None,
          local_damping=0.0, contact_law=None, dt_factor=0.2, seed=1,
          sand_material=None, simulation=None, progress=False):
    """A `CyclicBox` on a packed ``specimen`` (made in a `Box` region).

    The sleeper spans the box along y (less ``gap`` [m] each side, so it never touches the side
    walls) and is ``sleeper_width`` [m] wide along x (default: 0.4 of the box length), centred,
    its bottom at the highest sphere top under its footprint; the servo first seats it (see
    `ForceServo`), and the load cycles start there. ``simulation``: further `Simulation`
    keyword arguments (a study file's ``[run]`` table: threads, wall_slots ...).

    Servo: ``servo_every``, ``v_max`` [m/s], ``layers``, ``v_seat`` [m/s] default to the
    derivation of the module text (None); ``incremental`` counts the dashpot force on the
    sleeper; ``record`` keeps the servo's per-update record (off: the history has target and
    force at every sample).

    ``contact_law``: None takes `ballast.scenes.triaxial.contact_law_of` the material
    (Hertz-Mindlin for a rock given by its E and nu, as the calibrated set; linear for a
    ``normal_stiffness``). With Hertz the servo's ``kn`` is `sleeper_stiffness` at the mean
    load per sleeper contact (Nc = A / d50^2), as the triaxial platen's.
    """
    import ballast
    from .specimen import build_scene, stable_dt
    from .triaxial import contact_law_of
    contact_law = contact_law_of(material, contact_law)
    box = specimen.region
    lo, hi = box.bounds
    L = hi - lo
    sw = 0.4 * L[0] if sleeper_width is None else float(sleeper_width)
    sl = L[1] - 2 * gap if sleeper_length is None else float(sleeper_length)
    cx, cy = 0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])
    x, r = specimen.centers, specimen.radii
    # the sleeper starts above everything under it (sand left on top included): the servo
    # then seats it through whatever lies there
    under = (np.abs(x[:, 0] - cx) < 0.5 * sw + r) & (np.abs(x[:, 1] - cy) < 0.5 * sl + r)
    z_bot = float(np.max((x[:, 2] + r)[under])) + 1e-4
    # sand lying higher than the stones under the footprint: the seating squeezes it first,
    # so descent from first contact includes it (analysis.settlement.cycles reports
    # settlement_stones, that descent less this layer)
    stones = under if specimen.is_sand is None else under & ~specimen.is_sand
    sand_on_top = (z_bot - 1e-4 - float(np.max((x[:, 2] + r)[stones]))) if stones.any() else 0.0
    sc = build_scene(box.with_top(z_bot + sleeper_height + 0.1), material, wall_material,
                     contact_law)
    v, t = sleeper_mesh((cx - 0.5 * sw, cy - 0.5 * sl, z_bot),
                        (cx + 0.5 * sw, cy + 0.5 * sl, z_bot + sleeper_height))
    sc.add_mesh(v, t, material="wall", name="sleeper")
    if specimen.is_sand is not None:
        if sand_material is None:
            raise InputError("a fouled specimen needs sand_material", None, None, "sand")
        sc.add_material("sand", **sand_material)
    specimen.add_to(sc, "ballast")
    dt = stable_dt(None, sc, dt_factor)
    sim = ballast.Simulation(sc, seed=seed, dt=dt, local_damping=local_damping,
                             progress=progress, **dict(simulation or {}))
    d50 = specimen.d50
    n_contacts = sw * sl / (d50 * d50)          # about one contact per stone under the sleeper
    kn = sleeper_stiffness(material, wall_material, float(np.mean(r)),
                           float(program.mean) / n_contacts, contact_law)
    from ..materials import damping_ratio_from_restitution
    zeta = damping_ratio_from_restitution(float(material.get("restitution", 0.5)))
    if getattr(specimen, "kind", None) is not None and specimen.kind.name == "clump":
        # a member's contacts are damped with its clump's mass (docs/clumps.md)
        vol = specimen.kind.volumes(specimen.particles)
    else:
        vol = 4 / 3 * np.pi * r ** 3
    m_mean = float(np.mean(material["density"] * vol))
    cn = 2 * zeta * np.sqrt(m_mean * kn)
    depth = z_bot - float(lo[2])
    stack = max(depth / d50, 1.0)           # stone layers in series under the sleeper
    r_min = 1.0 / 12.0
    if contact_law == "hertz":
        # the estimate is the sleeper's contacts' own stiffness (layers 1), and the update
        # interval keeps the 1 % design for a bed down to 1/12 of the layered estimate
        # (r_min / stack): under a few stiffened Hertz contacts (one contact at 5x the mean
        # load per contact, measured on the calibrated bed at friction 0.9) the layered
        # estimate asks for 2-3 times the speed the contact takes in one update, and the
        # servo rang at its cap (tracking 24 % of the range in cycles 1-2, 5337 updates
        # capped); docs/scenes.md "The calibrated box"
        if layers is None:
            layers = 1.0
        r_min = r_min / stack
    if layers is None:
        layers = stack
    layers = float(layers)
    if servo_every is None:
        servo_every = servo_settings(program.frequency, dt, alpha, r_min=r_min)
    servo_every = int(servo_every)
    if v_max is None:
        v_max = servo_speed_cap(program.maximum, n_contacts, kn, servo_every * dt)
    if v_seat is None and incremental:
        v_seat = seating_speed(float(program(0.0)), n_contacts, cn)
    servo = ForceServo("sleeper", program, kn=kn, every=servo_every, alpha=alpha, v_max=v_max,
                       layers=layers, cn=cn, incremental=incremental, record=record,
                       v_seat=v_seat)
    sim.add(servo)
    area = sw * sl
    info = dict(program=program.to_dict(), frequency=program.frequency, t0=None,
                cycles=int(cycles), sleeper_area=area, sleeper_width=sw, sleeper_length=sl,
                bed_depth=z_bot - float(lo[2]), sleeper_wall="sleeper", kn=kn,
                servo=dict(every=servo_every, alpha=alpha, v_max=servo.v_max, layers=layers,
                           incremental=bool(incremental), v_seat=v_seat, cn=cn),
                porosity=specimen.porosity, n_spheres=int(specimen.n), dt=dt,
                sand_on_top=sand_on_top)
    if contact_law != "linear":     # (absent: the linear box's description stays as it was)
        info.update(contact_law=contact_law, youngs_modulus=material.get("youngs_modulus"),
                    friction=material.get("friction"),
                    rolling_friction=material.get("rolling_friction", 0.0),
                    n_stones=int(specimen.n_particles), d50=d50,
                    porosity_target=specimen.meta.get("porosity_target"))
    return CyclicBox(sim, servo, program, area, z_bot - float(lo[2]), z_bot, int(cycles), info)


def _wall_kn(scene, material, wall_material):
    """Sphere-wall normal stiffness [N/m] (series springs, as the contact law combines them)."""
    ka = material.get("normal_stiffness")
    kb = wall_material.get("normal_stiffness")
    if ka and kb:
        return 2 * ka * kb / (ka + kb)
    # Hertz: a representative secant stiffness is not defined; use the ballast's E * d50 scale
    E = material.get("youngs_modulus", 1e9)
    return float(E) * 0.02
