"""The one reading of a scene's ``[run]`` table (docs/scene-format.md).

A ``[run]`` table (``scene.run_settings``, from a scene file, a legacy parameter file or a study
file) says how a scene is run: the `Simulation` arguments, the run length and the `RunWriter`
settings. ``ballast run``, ``ballast check``, ``ballast sweep`` and ``ballast study`` all turn it
into arguments here, so a key means the same in each of them:

* `simulation_kwargs`: ``Simulation(scene, **kw)`` arguments (seed, dt, force_dt, threads,
  icont, isearch, wall_slots, max_overlap, local_damping);
* `run_length`: ``steps`` or ``time`` [s] (one of the two);
* `writer_kwargs`: ``RunWriter(**kw)`` arguments (path from ``output``; ``every`` from
  ``output_every`` or ``frames``; history_every, write_contacts, checkpoint_every);
* `load_scene`: the scene a scene file or a legacy parameter file runs (a parameter file's key
  blocks generated, as ``ballast run`` does);
* `build_simulation`: ``Simulation(scene, **kw)``, whose input errors name the parameter
  file's key and line when the scene came from one.

Values given as ``overrides`` (the command line) win over the table; keys absent from both keep
the defaults of `Simulation` and `RunWriter` (they are not repeated here), except where a caller
passes ``defaults`` of its own (a sweep point runs on one thread unless told otherwise).

Example
-------
>>> from ballast.runsettings import simulation_kwargs, writer_kwargs
>>> simulation_kwargs({"dt": 1e-5, "wall_slots": 10, "steps": 100}, overrides={"threads": 2})
{'dt': 1e-05, 'threads': 2, 'wall_slots': 10}
>>> writer_kwargs({"frames": 50}, total_steps=1000)["every"]     # 1000 steps in 50 frames
20
"""
from __future__ import annotations

import os
from dataclasses import dataclass

from .errors import InputError

__all__ = ["SIMULATION_KEYS", "LENGTH_KEYS", "WRITER_KEYS", "simulation_kwargs", "run_length",
           "writer_kwargs", "RunLength", "load_scene", "DEFAULT_FRAMES", "DEFAULT_OUTPUT"]

#: [run] keys that are `Simulation` arguments of the same name
SIMULATION_KEYS = ("seed", "dt", "force_dt", "threads", "icont", "isearch", "wall_slots",
                   "max_overlap", "local_damping")
#: [run] keys of the run length (one of the two)
LENGTH_KEYS = ("steps", "time")
#: [run] keys of the run file ([run] key -> `RunWriter` argument)
WRITER_KEYS = {"output": "path", "output_every": "every", "frames": "every",
               "history_every": "history_every", "write_contacts": "contacts",
               "checkpoint_every": "checkpoint_every"}
#: frames of a run whose [run] table gives neither ``output_every`` nor ``frames``
DEFAULT_FRAMES = 100
#: run file of a run whose [run] table and command line name none
DEFAULT_OUTPUT = "run.h5"


def _merged(run_settings, overrides, defaults):
    """``overrides`` (None values: not given) over ``run_settings`` over ``defaults``."""
    out = dict(defaults or {})
    out.update({k: v for k, v in dict(run_settings or {}).items() if v is not None})
    out.update({k: v for k, v in dict(overrides or {}).items() if v is not None})
    return out


def _check_names(d, allowed, what):
    bad = sorted(set(d or {}) - set(allowed))
    if bad:
        raise ValueError(f"{what}: unknown [run] key(s) {', '.join(bad)} (expected "
                         f"{', '.join(allowed)})")


def simulation_kwargs(run_settings, overrides=None, defaults=None, exclude=()):
    """``Simulation(scene, **kw)`` keyword arguments from a ``[run]`` table.

    Parameters
    ----------
    run_settings : dict
        The ``[run]`` table (``scene.run_settings``); keys other than `SIMULATION_KEYS` are
        ignored here (they are the run length's and the writer's).
    overrides : dict or None
        Values that win over the table (the command line); a None value is "not given".
    defaults : dict or None
        Values used where neither gives one; otherwise `Simulation`'s own defaults apply.
    exclude : sequence of str
        Keys left out (a restart takes ``dt`` and ``seed`` from the checkpoint).
    """
    _check_names(overrides, SIMULATION_KEYS, "simulation_kwargs overrides")
    _check_names(defaults, SIMULATION_KEYS, "simulation_kwargs defaults")
    m = _merged(run_settings, overrides, defaults)
    return {k: m[k] for k in SIMULATION_KEYS if k in m and k not in exclude}


@dataclass(frozen=True)
class RunLength:
    """How long a run is: ``steps`` or ``time`` [s] (exactly one is not None)."""

    steps: int | None
    time: float | None

    def total_steps(self, dt):
        """Steps of the run at time step ``dt`` [s] (the time rounded to whole steps)."""
        return int(self.steps) if self.steps is not None else int(round(self.time / dt))

    def run(self, sim):
        """Advance ``sim`` by this length."""
        if self.steps is not None:
            sim.run(steps=int(self.steps))
        else:
            sim.run(time=float(self.time))


def run_length(run_settings, steps=None, time=None, required=True, source=None):
    """The run length: ``steps`` or ``time`` [s] given here (the command line), else the
    ``[run]`` table's. Giving both here is an error; one given here replaces either of the
    table's. With ``required`` a missing length is an `InputError` naming ``source``; without,
    a `RunLength` of two Nones is returned."""
    if steps is not None and time is not None:
        raise InputError("give steps or time, not both", source, None, "steps")
    rs = run_settings or {}
    if steps is None and time is None:
        steps, time = rs.get("steps"), rs.get("time")
    if steps is None and time is None and required:
        raise InputError("no run length: the [run] table has no steps or time (give --steps N "
                         "or --time T [s])", source, None, "steps")
    return RunLength(None if steps is None else int(steps), None if time is None else float(time))


def writer_kwargs(run_settings, total_steps, overrides=None):
    """``RunWriter(**kw)`` keyword arguments from a ``[run]`` table.

    ``every``: ``output_every``, else ``total_steps`` [steps] split into ``frames`` (default
    `DEFAULT_FRAMES`) frames; ``path``: ``output`` (default `DEFAULT_OUTPUT`). ``overrides``
    (None values: not given) hold [run] keys (`WRITER_KEYS`) that win over the table."""
    _check_names(overrides, WRITER_KEYS, "writer_kwargs overrides")
    m = _merged(run_settings, overrides, None)
    if "output_every" in m:
        every = int(m["output_every"])
    else:
        every = max(1, int(total_steps) // max(1, int(m.get("frames", DEFAULT_FRAMES))))
    kw = {"path": m.get("output", DEFAULT_OUTPUT), "every": every}
    for key in ("history_every", "write_contacts", "checkpoint_every"):
        if key in m:
            kw[WRITER_KEYS[key]] = m[key]
    return kw


def load_scene(path, structure=None, seed=None, progress=False, log=None, output_dir=None):
    """The scene that running ``path`` runs: a scene TOML file, or a BallastDEM 1.0 parameter
    file (with its ``structure`` triangle file) whose key blocks are generated (or, with
    ``restart = .true.``, read from the user's block file) as `generate_legacy_specimen` does.

    ``seed``: the generation's seed (default the ``[run]`` seed, else 1); ``log``: a callable
    given one line of text per stage (None: quiet); ``output_dir``: the folder of the generated
    specimen's cache (default the current folder; never the inputs' folder)."""
    from .scene import Scene
    path = os.fspath(path)
    if not os.path.exists(path):
        raise InputError("no such scene file", path, None, None)
    if path.lower().endswith(".toml"):
        scene = Scene.from_toml(path)
    else:
        from .inputs.legacy_study import is_legacy_study
        if is_legacy_study(path):
            raise InputError("this parameter file describes a loading test (TEST = ...): run "
                             "it with `ballast study`", path, None, "TEST")
        scene = Scene.from_legacy(path, structure)
    from .scenes.legacy_specimen import generate_legacy_specimen, wants_generation
    if wants_generation(scene):
        # a parameter file says how to make its key blocks rather than listing them
        if seed is None:
            seed = scene.run_settings.get("seed", 1)
        if log:
            if scene.legacy.get("restart", False):
                from .scenes.legacy_specimen import block_file
                log(f"reading the key blocks from {block_file(scene)} (restart = .true.)")
            else:
                log("generating the key blocks of the parameter file")
        sp = generate_legacy_specimen(scene, seed=seed, progress=progress,
                                      output_dir=output_dir)
        if log:
            log(f"{sp.n} particles, bed porosity {sp.porosity:.3f}")
    return scene


#: `Simulation` arguments and scene fields, and the parameter-file key each comes from
#: (ballast/inputs/legacy.py; docs/legacy-inputs.md, "Keys")
LEGACY_FIELDS = {"youngs_modulus": "YoungM", "density": "dens", "restitution": "eps",
                 "friction": "amu", "rolling_friction": "ARF", "stiffness_ratio": "rns",
                 "damping_ratio": "rzs", "materials": "dens", "skin": "skin",
                 "wall_slots": "MAXNB_W", "icont": "icont", "isearch": "isearch",
                 "contact_law": "TContact"}


def build_simulation(scene, **kwargs):
    """``Simulation(scene, **kwargs)``; for a scene read from a BallastDEM 1.0 parameter file an
    `InputError` about a value that came from the file names the file, the key and its line
    (e.g. ``youngs_modulus`` -> ``YoungM``), so a legacy user sees the key they wrote."""
    from .simulation import Simulation
    try:
        return Simulation(scene, **kwargs)
    except InputError as exc:
        file = getattr(scene, "legacy_file", None)
        key = LEGACY_FIELDS.get(str(exc.field))
        if exc.file is not None:
            raise
        if file is None or key is None:
            # a value of the scene as a whole: the scene's file names it
            src = getattr(scene, "source_file", None) or file
            if src is None:
                raise
            raise InputError(exc.reason, src, None, exc.field) from None
        raise InputError(exc.reason, file, scene.legacy_lines.get(key), key) from None
