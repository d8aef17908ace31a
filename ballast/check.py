"""The checks of ``ballast check SCENE`` (the command: `ballast.cli.check`): the time step, its
margin, the expected cost, and warnings.

What it reports:

* the rule's ``dt`` and what sets it, the single-contact stability limit and the margin of the
  ``dt`` in use to it, and the margin to the smallest limit the stability map measured
  (docs/stability.md: dense packings and columns are stable only up to a fraction
  ``MAP_FRACTION`` of the single-contact limit);
* the cost: steps for the scene's ``[run]`` length, and wall time from a short timing run;
* warnings for scenes that model more or less than their outputs need:

  - **coarse stones**: the stones are coarser (fewer spheres per stone, or single spheres
    without rolling friction) than the convergence chart (docs/accuracy.md) allows for an
    output named with ``--for`` (porosity, repose, settlement);
  - **stiff materials**: the run length needs more wall time than ``--budget`` [h]; the largest
    Young's modulus (or stiffness) that fits is given (wall time goes as ``sqrt(E)``);
  - **small skin**: the fastest sphere (initial speeds, wall speeds, free fall over the scene's
    height) crosses the skin in fewer than ``MIN_STEPS_PER_REBUILD`` steps, so the neighbour
    lists are rebuilt nearly every step (docs/accuracy.md, chart (c)).

Example
-------
>>> from ballast.check import check_scene
>>> import ballast
>>> s = ballast.Scene()
>>> _ = s.add_material("g", density=2700.0, normal_stiffness=1e6)
>>> _ = s.add_sphere((0, 0, 0.05), 0.02, "g")
>>> _ = s.add_plane((0, 0, 0), (0, 0, 1), "g")
>>> rep = check_scene(s, probe_steps=10)
>>> round(rep.margin, 1)                 # dt_crit/dt: T/50 sits this far below the limit
19.7
>>> rep.warnings
[]
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

#: the smallest stable dt of the stability map as a fraction of the single-contact limit
#: (benchmarks/stability_map.py; docs/stability.md); the margin to it is reported too
MAP_FRACTION = 0.45
#: rebuild at most every this many steps at the fastest speed (chart (c), docs/accuracy.md)
MIN_STEPS_PER_REBUILD = 10
#: a single sphere with rolling friction (the shape surrogate) counts as this many spheres
ROLLING_SPHERE = 1
#: spheres per stone for 2 % of the converged answer, per output, from chart (b)
#: (docs/accuracy.md; benchmarks/accuracy.py --only stones, ``choose_stones``): the cheapest
#: clump shown within +-2 % of the 32-sphere clumps' answer at 90 % confidence, every finer
#: clump too, either directly (against the 32-sphere runs) or on the trend (all clump runs on
#: a line in 1/n); where neither shows a clump within 2 % at the chart's cost (the output is
#: "unresolved" there) the finest clump below the reference, 20.
#: tests/verification/test_check.py checks these against docs/accuracy.json
SPHERES_PER_STONE = {"porosity": 12, "repose": 20, "settlement": 20}
OUTPUTS = tuple(SPHERES_PER_STONE)
#: outputs the chart could not resolve to 2 % (their entry above is the fallback)
UNRESOLVED = ("repose",)


def _target(o):
    """How the requirement for output ``o`` reads in a warning."""
    if o in UNRESOLVED:
        return (f"for {o} (not resolved to 2 % at the convergence chart's cost; its fallback "
                "choice)")
    return f"for {o} within 2 % of the converged answer"


@dataclass
class CheckReport:
    """What `check_scene` found: ``dt`` [s] in use, ``dt_rule`` [s], ``dt_crit`` [s]
    (single-contact limit), margins, ``steps``, ``seconds_per_step`` [s], ``wall_time`` [s]
    (None without a run length) and ``warnings`` (list of str)."""

    dt: float
    dt_rule: float
    dt_crit: float
    governing: str
    critical: str
    steps: int | None
    seconds_per_step: float
    warnings: list = field(default_factory=list)

    @property
    def margin(self):
        """How many times ``dt`` fits into the single-contact stability limit."""
        return self.dt_crit / self.dt

    @property
    def map_margin(self):
        """How many times ``dt`` fits into the smallest limit of the stability map."""
        return MAP_FRACTION * self.dt_crit / self.dt

    @property
    def wall_time(self):
        return None if self.steps is None else self.steps * self.seconds_per_step

    def lines(self):
        out = [f"dt rule: {self.dt_rule:.6g} s, set by the {self.governing}",
               f"stability limit (single contact): {self.dt_crit:.6g} s ({self.critical}); "
               f"dt in use {self.dt:.6g} s, margin x{self.margin:.3g}",
               f"stability map (dense packing, column): limit about {MAP_FRACTION:g} x the "
               f"single-contact one, margin x{self.map_margin:.3g}"]
        if self.steps is not None:
            out.append(f"cost: {self.steps} steps, about {_hms(self.wall_time)} of wall time "
                       f"({self.seconds_per_step * 1e6:.3g} us per step from a timing run)")
        else:
            out.append(f"cost: {self.seconds_per_step * 1e6:.3g} us per step (no [run] length "
                       f"in the scene)")
        out += [f"WARNING: {w}" for w in self.warnings]
        return out


def _hms(s):
    if s < 120:
        return f"{s:.3g} s"
    if s < 7200:
        return f"{s / 60:.3g} min"
    return f"{s / 3600:.3g} h"


def _max_speed(scene):
    """Largest speed [m/s] a sphere can reach: initial speeds, wall speeds, free fall."""
    s = scene.spheres
    v = [float(np.linalg.norm(s["velocity"], axis=1).max()) if scene.n_spheres else 0.0]
    for w in scene.walls:
        if hasattr(w.motion, "velocity"):
            v.append(float(np.linalg.norm(w.motion.velocity)))
        elif hasattr(w.motion, "amplitude"):
            v.append(float(np.linalg.norm(w.motion.amplitude) * 2 * math.pi * w.motion.frequency))
    g = float(np.linalg.norm(scene.gravity))
    if scene.n_spheres and g > 0:
        c = s["center"]
        pts = [c]
        for w in scene.walls:
            pts.append(np.atleast_2d(w.point if hasattr(w, "point") else w.vertices))
        allp = np.vstack(pts)
        gdir = np.asarray(scene.gravity) / g
        height = float((allp @ -gdir).max() - (allp @ -gdir).min())
        v.append(math.sqrt(2 * g * height))
    return max(v)


def coarse_stone_warnings(scene, outputs):
    """Warnings for stones coarser than the convergence chart allows for ``outputs``.

    A scene with clumps is judged by its clumps (free spheres beside them count as fines):
    every clump with fewer members than ``SPHERES_PER_STONE[output]`` is coarse. A scene of
    single spheres is coarse when any of its materials lacks rolling friction, or when the
    chart asks for more than ``ROLLING_SPHERE`` spheres per stone."""
    out = []
    if not outputs or (scene.n_spheres == 0 and scene.n_clumps == 0):
        return out
    mats = scene.materials
    members = np.array([len(scene.templates[c["template"]]) for c in scene.clumps], int)
    for o in outputs:
        need = SPHERES_PER_STONE[o]
        if members.size:
            few = int((members < need).sum())
            if few:
                out.append(f"{few} of {members.size} clumps have fewer than {need} spheres "
                           f"(fewest {members.min()}); {_target(o)} the convergence chart asks "
                           f"for at least {need} spheres per stone (docs/accuracy.md, chart (b))")
            continue
        used = np.unique(scene.spheres["material"])
        bare = [mats[m].name for m in used if mats[m].rolling_friction == 0]
        if bare:
            out.append(f"the stones are single spheres without rolling friction (material "
                       f"{', '.join(bare)}); for {o} a single sphere must carry rolling friction "
                       f"as a shape surrogate (docs/accuracy.md, chart (b))")
        if need > ROLLING_SPHERE:
            out.append(f"single-sphere stones: {_target(o)} the convergence chart asks for "
                       f"clumps of at least {need} spheres per stone (docs/accuracy.md, chart (b))")
    return out


def stiffness_warnings(scene, steps, per_step, budget_hours):
    """Warning when the run's wall time exceeds ``budget_hours``, with the modulus that fits."""
    if steps is None or budget_hours is None:
        return []
    wall = steps * per_step
    budget = budget_hours * 3600.0
    if wall <= budget:
        return []
    # dt goes as 1/sqrt(k), k proportional to E (or the given stiffness): wall ~ sqrt(E)
    f = (budget / wall) ** 2
    mats = [m for m in scene.materials]
    stiff = max(mats, key=lambda m: m.youngs_modulus or m.normal_stiffness or 0.0)
    if stiff.youngs_modulus is not None:
        what = f"youngs_modulus {stiff.youngs_modulus:.3g} Pa -> at most {stiff.youngs_modulus * f:.3g} Pa"
    else:
        what = (f"normal_stiffness {stiff.normal_stiffness:.3g} N/m -> at most "
                f"{stiff.normal_stiffness * f:.3g} N/m")
    return [f"the materials are so stiff that the run takes about {_hms(wall)} of wall time "
            f"(budget {budget_hours:g} h); to fit, soften material '{stiff.name}' "
            f"({what}; softer stones change the resilient modulus and the settlement: measure that before you rely on it) or shorten the run"]


def skin_warnings(scene, skin, dt):
    """Warning when the fastest sphere crosses the skin in fewer than
    ``MIN_STEPS_PER_REBUILD`` steps (the core rebuilds when a sphere has moved skin/2)."""
    v = _max_speed(scene)
    if v <= 0:
        return []
    steps_between = 0.5 * skin / (v * dt)
    if steps_between >= MIN_STEPS_PER_REBUILD:
        return []
    good = 2 * MIN_STEPS_PER_REBUILD * v * dt
    return [f"the skin {skin:.3g} m is small for the velocities: at {v:.3g} m/s a sphere moves "
            f"half of it in {steps_between:.2g} steps, so neighbour lists are rebuilt nearly "
            f"every step; use a skin of at least {good:.3g} m"]


def check_scene(scene, outputs=(), budget_hours=24.0, probe_steps=200, threads=None):
    """Check a scene run by its ``[run]`` table: dt, margins, cost from a ``probe_steps``
    timing run, and warnings.

    The `Simulation` is made from the ``[run]`` table as ``ballast run`` makes it
    (`ballast.runsettings.simulation_kwargs`), except that a ``dt`` above the limit is
    accepted (it is reported, not refused).

    Parameters
    ----------
    scene : ballast.Scene
    outputs : sequence of str
        Outputs the run is for: any of ``porosity``, ``repose``, ``settlement``.
    budget_hours : float
        Wall time [h] above which the materials count as impractically stiff.
    probe_steps : int
        Steps of the timing run.
    threads : int or None
        OpenMP threads of the timing run (None: the ``[run]`` table's, else the default).
    """
    from .runsettings import build_simulation, run_length, simulation_kwargs
    _check_outputs(outputs)
    rs = scene.run_settings
    sim = build_simulation(scene, progress=False, **simulation_kwargs(
        rs, overrides={"threads": threads, "force_dt": True}))
    length = run_length(rs, required=False)
    steps = None if length.steps is None and length.time is None else length.total_steps(sim.dt)
    return check_simulation(sim, steps, outputs, budget_hours, probe_steps)


def _check_outputs(outputs):
    for o in outputs:
        if o not in SPHERES_PER_STONE:
            from .errors import InputError
            raise InputError(f"unknown output {o!r} (expected one of {', '.join(OUTPUTS)})",
                             None, None, "--for")


def check_simulation(sim, steps=None, outputs=(), budget_hours=24.0, probe_steps=200):
    """Check a built `Simulation` (it is advanced by ``probe_steps`` steps): ``steps`` is the
    run's length in steps (None: unknown); the other arguments as in `check_scene`."""
    _check_outputs(outputs)
    scene = sim.scene
    rep = sim.timestep
    t0 = time.perf_counter()
    sim.run(steps=probe_steps, progress=False)
    per = (time.perf_counter() - t0) / max(probe_steps, 1)
    out = CheckReport(sim.dt, rep.dt, rep.dt_crit, rep.governing, rep.critical, steps, per)
    if sim.dt > rep.dt_crit:
        out.warnings.append("the time step in use is above the single-contact stability limit")
    elif sim.dt > MAP_FRACTION * rep.dt_crit:
        out.warnings.append("the time step in use is above the smallest limit of the stability "
                            "map (dense packings may blow up)")
    out.warnings += coarse_stone_warnings(scene, outputs)
    out.warnings += stiffness_warnings(scene, steps, per, budget_hours)
    out.warnings += skin_warnings(scene, sim.skin, sim.dt)
    return out
