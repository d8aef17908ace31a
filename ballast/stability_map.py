"""Stability map: the largest stable time step of three contact configurations, by bisection.

The single-spring limit of velocity Verlet is ``omega dt < 2`` (the YADE documentation, "DEM
formulation", stability; Belytschko, Liu & Moran 2000, *Nonlinear Finite Elements for Continua
and Structures*, with damping; docs/stability.md); O'Sullivan & Bray (2004, *Eng. Comput.*
21:278-303) and Otsubo, O'Sullivan & Shire (2017, *Comput. Geotech.* 86:67-79) show that the
limit of a dense packing is smaller, since
a sphere with many stiff contacts has higher frequencies than one contact. This module measures
the limit for

* ``single``: one sphere resting on a plane under gravity (one persistent contact);
* ``column``: ``n`` spheres stacked on a plane in a square tube as wide as a sphere (a chain
  of contacts: the top frequency of a chain of masses approaches twice that of one contact);
* ``packing``: ``n`` polydisperse spheres (rolling friction 0.1) settled into a box of five
  planes (coordination about 3, plus wall contacts); rattlers that never come to rest are held
  fixed;

for the linear law (restitution ``e`` and stiffness ratio ``rns``) and Hertz-Mindlin (``rns`` does
not apply there: ``Ks/Sn = 4 G*/E*`` is set by the Poisson ratio, 0.857 for nu = 0.25).

**Blow-up criterion.** Each trial starts from the configuration at rest (its contact history
included) with a random kick of ``kick`` [m/s] to every sphere, normal and tangential, then runs
``steps`` steps without local damping. The step is unstable when the run stops with
`ballast.StabilityError` (NaN, energy runaway, overlap) or when the kinetic energy of a sphere
ever exceeds ``growth`` (default 100) times the largest kinetic energy that sphere reaches up to the same
time when the same kicked state is run at the rule's dt (per sphere: an unstable contact shows
locally before the whole packing does), so that physical growth, which both runs share, is
not counted. Below the limit a kick can only decay (e < 1) or
oscillate in the Verlet band; above it, some mode grows geometrically. The kick is small enough
that a growing tangential mode reaches the growth factor before the Coulomb cap turns it into
(dissipative) sliding.

**Normalisation.** Thresholds are given as ``dt*/T_bc``, with ``T_bc`` the contact duration the
time-step rule uses for that scene (`ballast.timestep.TimeStepReport.contact_time`: the shortest
binary-collision duration over the pairs the scene can form), and as the margin ``dt*/dt_rule``
over the rule's own step. For the Hertz law the rule evaluates the stiffness at the peak overlap of
an impact at ``impact_velocity``; here that speed is set so that this peak overlap equals the
largest overlap of the resting configuration, i.e. the rule is applied at the stiffness actually
present.

Example
-------
>>> from ballast.stability_map import threshold
>>> r = threshold("single", "linear", e=0.5, rns=1.0, steps=1500)
>>> round(r["dt_star"] / r["dt_crit"], 1)       # the single-contact Verlet limit, TS-2/TS-3
1.0
>>> r["margin"] > 10                            # dt*/dt_rule
True
"""
from __future__ import annotations

import math

import numpy as np

from .errors import StabilityError
from .scene import Scene
from .simulation import Simulation
from .timestep import time_step

R = 0.01            # sphere radius [m]
RHO = 2600.0        # [kg/m^3]
K = 1e5             # linear per-body stiffness [N/m]
E = 1e8             # Hertz Young's modulus [Pa]
NU = 0.25
G = 9.81            # [m/s^2]
MU = 0.5
ROLLING = 0.1       # rolling friction of the packing [-]


def _material(scene, law, e, rns, rolling=0.0):
    kw = dict(density=RHO, restitution=e, friction=MU, stiffness_ratio=rns, poisson_ratio=NU,
              rolling_friction=rolling)
    if law == "linear":
        scene.add_material("b", normal_stiffness=K, **kw)
    else:
        scene.add_material("b", youngs_modulus=E, **kw)


def _mass():
    return RHO * 4.0 / 3.0 * math.pi * R ** 3


def _hertz_overlap(force, rstar, estar):
    return (3.0 * force / (4.0 * estar * math.sqrt(rstar))) ** (2.0 / 3.0)


def _estar(wall):
    one = (1 - NU * NU) / E
    return 1.0 / (2 * one)          # sphere-sphere and sphere-wall of the same material


def column_scene(law, e, rns, n=8):
    """``n`` spheres of radius R stacked on the plane z = 0, at their static equilibrium."""
    s = Scene(gravity=(0, 0, -G), contact_law=law)
    _material(s, law, e, rns)
    m = _mass()
    z, centres = 0.0, []
    for k in range(n):
        load = (n - k) * m * G          # weight carried by the contact below sphere k
        if law == "linear":
            delta = load / K            # Kn = 2 k k/(k + k) = k for both pair kinds
        else:
            delta = _hertz_overlap(load, R if k == 0 else R / 2, _estar(k == 0))
        z = (R - delta) if k == 0 else z + 2 * R - delta
        centres.append((0.0, 0.0, z))
    s.add_spheres(centres, R, "b")
    s.add_plane((0, 0, 0), (0, 0, 1), "b", name="floor")
    if n > 1:
        # a square tube just wider than the spheres: a free column of spheres buckles (rolls
        # off) at the rate sqrt(g/R), a physical growth the blow-up test must not mistake
        # for a numerical one
        w = R * (1 + 1e-4)
        for nrm, name in (((1, 0, 0), "x0"), ((-1, 0, 0), "x1"), ((0, 1, 0), "y0"),
                          ((0, -1, 0), "y1")):
            s.add_plane(-w * np.array(nrm, float), nrm, "b", name=name)
    return s


def packing_scene(law, e, rns, n=64, seed=2, fixed=False):
    """``n`` spheres (radii 0.8-1.0 R) on a loose lattice in a box, to be settled.

    ``fixed``: bool or (n,) mask of spheres held in place (rattlers frozen after settling)."""
    rng = np.random.default_rng(seed)
    side = int(math.ceil(math.sqrt(n / 4)))
    layers = int(math.ceil(n / side ** 2))
    L = side * 2.2 * R
    kz, ky, kx = np.meshgrid(np.arange(layers), np.arange(side), np.arange(side), indexing="ij")
    g = np.stack([kx, ky, kz], -1).reshape(-1, 3)[:n]          # filled from the bottom up
    c = (g + 0.5) * 2.2 * R + rng.uniform(-0.05, 0.05, g.shape) * R
    s = Scene(gravity=(0, 0, -G), contact_law=law)
    # rolling friction lets the packing come to rest (frictional spheres without it keep
    # rolling slowly in their pockets); its spring is one more mode the rule covers
    _material(s, law, e, rns, rolling=ROLLING)
    s.add_spheres(c, R * rng.uniform(0.8, 1.0, n), "b", fixed=fixed)
    for p, nrm, name in (((0, 0, 0), (0, 0, 1), "floor"), ((0, 0, 0), (1, 0, 0), "x0"),
                         ((L, 0, 0), (-1, 0, 0), "x1"), ((0, 0, 0), (0, 1, 0), "y0"),
                         ((0, L, 0), (0, -1, 0), "y1")):
        s.add_plane(p, nrm, "b", name=name)
    return s


def _hertz_velocity(delta, m, rstar, estar):
    """Impact speed [m/s] whose Hertz peak overlap is ``delta`` (inverse of
    ``delta = (15 M v^2 / (16 E* sqrt(R*)))^(2/5)``)."""
    return math.sqrt(delta ** 2.5 * 16 * estar * math.sqrt(rstar) / (15 * m))


def _max_overlap(sim):
    x, r = sim.spheres.position, sim.spheres.radius
    c = sim.contacts()
    d = 0.0
    for i, j in zip(c["i"], c["j"]):
        if j >= 0:
            d = max(d, r[i] + r[j] - np.linalg.norm(x[i] - x[j]))
        elif j == -1:                   # the floor, wall 0
            d = max(d, r[i] - x[i, 2])
    return d


def _peak(sim):
    """Kinetic energy of each sphere [J] (translation and rotation)."""
    v, w = sim.spheres.velocity, sim.spheres.angular_velocity
    m, r = sim.spheres.mass, sim.spheres.radius
    return 0.5 * m * (np.sum(v * v, axis=1) + 0.4 * r * r * np.sum(w * w, axis=1))


class Configuration:
    """A resting configuration (state and contact history) from which trials start."""

    def __init__(self, kind, law, e, rns, n=None, settle_steps=5000):
        self.kind, self.law, self.e, self.rns = kind, law, e, rns
        if kind == "single":
            scene = column_scene(law, e, rns, n=1)
        elif kind == "column":
            scene = column_scene(law, e, rns, n=n or 8)
        elif kind == "packing":
            scene = packing_scene(law, e, rns, n=n or 64)
        else:
            raise ValueError(f"unknown configuration {kind!r} (single, column, packing)")
        self.scene = scene
        vref = None
        if law == "hertz":
            vref = self._static_velocity(scene)
        sim = Simulation(scene, impact_velocity=vref, progress=False)
        if kind == "packing":
            # fall and bounce freely, then drain the remaining motion with local damping
            # until an undamped stretch leaves every sphere below 1e-4 m/s
            sim.run(time=0.4)
            for _ in range(20):
                self.settle_damped(sim, settle_steps)
                sim.spheres.velocity = 0.0
                sim.spheres.angular_velocity = 0.0
                sim.run(steps=2000)
                self.residual_speed = float(np.abs(sim.spheres.velocity).max())
                if self.residual_speed < 1e-4:
                    break
            self.n_frozen = 0
            if self.residual_speed >= 1e-4:
                # a rattler wedged in a gap keeps falling and bouncing: hold the spheres that
                # still move (they act as walls), so every trial starts from a true rest
                speed = np.linalg.norm(sim.spheres.velocity, axis=1)
                mask = speed >= 1e-4
                self.n_frozen = int(mask.sum())
                scene = packing_scene(law, e, rns, n=n or 64, fixed=mask)
                self.scene, self.impact_velocity = scene, vref
                st = sim.checkpoint_state()
                st["v"][mask] = 0.0
                st["w"][mask] = 0.0
                self.state = st
                sim = self._start(sim.dt, 0.0, 0)
                self.settle_damped(sim, settle_steps)
                sim.spheres.velocity = 0.0
                sim.spheres.angular_velocity = 0.0
                sim.run(steps=2000)
                self.residual_speed = float(np.abs(sim.spheres.velocity).max())
            if law == "hertz":
                # re-evaluate the rule at the stiffness of the settled packing's largest overlap
                d = _max_overlap(sim)
                vref = _hertz_velocity(d, _mass() / 2, R / 2, _estar(False))
        self.impact_velocity = vref
        self.state = sim.checkpoint_state()
        rep = time_step(scene, impact_velocity=vref or 1.0)
        self.dt_rule, self.t_bc, self.dt_crit = rep.dt, rep.contact_time, rep.dt_crit

    @staticmethod
    def settle_damped(sim, steps):
        core = sim._core
        core.set_local_damping(0.7)
        sim.run(steps=steps)
        core.set_local_damping(0.0)

    def _static_velocity(self, scene):
        n = scene.n_spheres if self.kind != "packing" else 1
        load = n * _mass() * G
        d = _hertz_overlap(load, R, _estar(True))
        return _hertz_velocity(d, _mass(), R, _estar(True))

    def _start(self, dt, kick, seed):
        # the stored state's arrays; its JSON records (operations, settings) are not restored
        # here: each trial starts a fresh simulation of the same scene
        st = {k: np.array(v, copy=True) for k, v in self.state.items()
              if k not in ("scalars", "operations", "settings")}
        rng = np.random.default_rng(seed)
        kv = rng.normal(size=st["x"].shape)
        kv *= kick / np.linalg.norm(kv, axis=1, keepdims=True)
        kv[self.scene.spheres["fixed"]] = 0.0
        st["v"] = st["v"] + kv
        hist = {k: np.ascontiguousarray(st.pop(k)) for k in
                ("pair_i", "pair_j", "pair_history", "wall_sphere", "wall_index", "wall_key",
                 "wall_history")}
        hist["wall_index"] = hist["wall_index"].astype(np.int32)
        restart = {**st, "history": hist, "time": 0.0, "step": 0}
        return Simulation(self.scene, dt=dt, force_dt=True, impact_velocity=self.impact_velocity,
                          progress=False, _restart=restart)

    def _reference(self, t_end, kick, seed):
        """Running maximum of `_peak` at the rule's dt, up to ``t_end`` [s]."""
        key = (kick, seed)
        ref = getattr(self, "_ref", None)
        if ref is None or ref["key"] != key:
            sim = self._start(self.dt_rule, kick, seed)
            ref = self._ref = dict(key=key, sim=sim, t=[0.0], ke=[_peak(sim)])
        sim = ref["sim"]
        while ref["t"][-1] < t_end:
            sim.run(steps=10)
            ref["t"].append(sim.time)
            ref["ke"].append(np.maximum(ref["ke"][-1], _peak(sim)))
        return np.array(ref["t"]), np.array(ref["ke"])

    def trial(self, dt, steps=2000, kick=1e-6, growth=100.0, seed=0):
        """Run ``steps`` steps at ``dt`` [s] after a kick; returns (stable, worst energy ratio).

        The ratio is, over the spheres, the largest of a sphere's kinetic energy over the
        largest value that sphere reached in the same kicked state run at the rule's dt up to
        the same time (per sphere, since an unstable contact first shows locally, and a sphere
        still falling into its pocket moves alike in both runs), so that a physical growth
        (a column starting to buckle, a packing creeping) is not taken for a numerical one.
        """
        sim = self._start(dt, kick, seed)
        t_ref, ke_ref = self._reference(steps * dt, kick, seed)
        worst = 0.0
        every = 20
        floor = 0.5 * sim.spheres.mass * kick ** 2
        try:
            for _ in range(steps // every):
                sim.run(steps=every)
                k = min(np.searchsorted(t_ref, sim.time, side="right"), len(t_ref) - 1)
                worst = max(worst, float(np.max(_peak(sim) / np.maximum(ke_ref[k], floor))))
                if worst > growth:
                    return False, worst
        except StabilityError:
            return False, math.inf
        return True, worst


def threshold(kind, law, e, rns, steps=2000, rel_tol=0.02, n=None, config=None, hi=None):
    """Largest stable dt of one configuration, by doubling then bisection (in log dt).

    Returns a dict: ``dt_star`` [s], ``t_bc`` [s], ``dt_rule`` [s], ``dt_crit`` [s] (the rule's
    single-contact Verlet limit), ``ratio`` = dt*/T_bc, ``margin`` = dt*/dt_rule and
    ``trials``. ``dt_star`` is bracketed to within ``rel_tol``.
    """
    cfg = config or Configuration(kind, law, e, rns, n=n)
    lo = cfg.dt_rule
    trials = 0
    ok, _ = cfg.trial(lo, steps=steps)
    trials += 1
    if not ok:
        return dict(dt_star=0.0, t_bc=cfg.t_bc, dt_rule=cfg.dt_rule, dt_crit=cfg.dt_crit,
                    ratio=0.0, margin=0.0, trials=trials, unstable_at_rule=True)
    up = hi or 4 * lo
    while True:
        ok, _ = cfg.trial(up, steps=steps)
        trials += 1
        if not ok:
            break
        lo, up = up, 2 * up
        if up > 1e4 * cfg.dt_rule:
            raise RuntimeError(f"{kind}/{law}: no blow-up up to 1e4 x the rule's dt")
    while up / lo > 1 + rel_tol:
        mid = math.sqrt(lo * up)
        ok, _ = cfg.trial(mid, steps=steps)
        trials += 1
        if ok:
            lo = mid
        else:
            up = mid
    return dict(dt_star=lo, t_bc=cfg.t_bc, dt_rule=cfg.dt_rule, dt_crit=cfg.dt_crit,
                ratio=lo / cfg.t_bc, margin=lo / cfg.dt_rule, trials=trials,
                unstable_at_rule=False)
