"""Study files: one TOML file describes a whole engineering test (specimen, materials, load).

Format (see examples/cyclic_box_soft.toml for every key with its source, and
examples/cyclic_box.toml for the calibrated box, which needs no [materials])::

    [study]
    type = "cyclic_box"            # or "sand" (cyclic box on beds fouled to several VCI),
                                   # or "crushing" (agglomerates in a cylinder, needs bonds),
                                   # or "triaxial" (cyclic triaxial test, see below)
    seed = 1
    output = "cyclic_box.h5"       # run file (sand: one per VCI, suffixed _vciNN)
    [materials.ballast]            # keyword arguments of Scene.add_material
    [materials.wall]
    [materials.sand]               # sand study only (explicit fouling)
    [specimen]                     # arguments of ballast.scenes.specimen.generate
    region = {type = "box", lo = [0, 0, 0], hi = [0.45, 0.25, 0.6]}
    gradation = "tbt2140_special"
    bed_depth = 0.18
    cc = 0.3                       # legacy cc; also pattern, GROWTH, NGROWTH, NFILL, restart
    # stones given by their rock (no [materials]: the calibrated set), or porosity_target /
    # compaction_friction given: cyclic_box.compacted_bed (gradation, scale, bed_depth, cc,
    # pattern, kind, porosity_target, compaction_friction, cache, restart)
    [load]                         # type = "sinusoid" (mean, amplitude, frequency) or "train"
    [test]                         # cycles, sleeper_width, sleeper_height, servo_every, alpha,
                                   # v_max [m/s], layers (servo: derived when absent)
    [sand]                         # vci = [0, 10, 25], size_ratio, e_f, gs_f, vibration;
                                   # fouling = "implicit": no sand, ballast friction and
                                   # rolling friction lowered with VCI (e_f, gs_f, rolling)
    [level]                        # crushing: arguments of crushing.level (stress, friction)
    [crushing]                     # crushing: arguments of crushing.run
    [run]                          # optional: threads, wall_slots, max_overlap, isearch of
                                   # the test's simulation (as a scene's [run] table;
                                   # ballast.runsettings)

A ``triaxial`` study (examples/cyclic_triaxial.toml, `ballast.scenes.triaxial`) has instead::

    [specimen]                     # arguments of triaxial.layered_specimen: diameter, height
                                   # [m], gradation, scale, layers, porosity_target,
                                   # compaction_friction, cc, kind, cache, restart
    [triaxial]                     # the test (SI, every key required):
    confining_pressure = 60e3      # sigma3' [Pa]
    deviator_min = 45e3            # q at the load minimum [Pa]
    deviator_max = 230e3           # q at the load maximum [Pa]
    frequency = 5.0                # [Hz]
    cycles = 10                    # load cycles [1]
    [test]                         # optional: arguments of triaxial.build (consolidation_time,
                                   # ramp_time [s], alpha, n_theta, n_z, bands, membrane_every,
                                   # servo_every, v_max [m/s])

Any value can be overridden from the command line, ``ballast study FILE --set
triaxial.frequency=20`` (`apply_overrides`; repeatable; the value is TOML).

Legacy key names are accepted in [specimen] (``GROWTH``, ``NGROWTH``, ``NFILL``, ``restart``,
``IPATTERN``, ``DMAX/D``, ``DMIN/D``, ``D``).

Example
-------
>>> from ballast.scenes.study import DEMO
>>> DEMO["study"]["type"]
'cyclic_box'
"""
from __future__ import annotations

import copy
import os

from ..errors import InputError

#: The default study of ``ballast demo``: the calibrated box of examples/cyclic_box.toml (its
#: sources there), 10 cycles of 45-230 kPa on the sleeper at 5 Hz. No [materials]: the
#: calibrated set (`box_defaults`, `ballast.scenes.triaxial.CALIBRATED`).
DEMO = {
    "study": {"type": "cyclic_box", "seed": 1, "output": "demo.h5"},
    "specimen": {"region": {"type": "box", "lo": [0.0, 0.0, 0.0], "hi": [0.12, 0.10, 0.21]},
                 "gradation": "uow_triaxial", "scale": 0.7, "bed_depth": 0.07, "cc": 0.3,
                 "porosity_target": 0.40, "compaction_friction": 0.1, "restart": True,
                 "cache": "demo_specimen.npz"},
    "load": {"type": "sinusoid", "mean": 742.5, "amplitude": 499.5, "frequency": 5.0},
    "test": {"cycles": 10, "sleeper_width": 0.06},
}

#: [run] keys of a study file: `Simulation` settings of the test's simulation that leave the
#: test itself unchanged (its seed is [study]'s; its time step and damping the builders' own)
STUDY_RUN_KEYS = ("threads", "wall_slots", "max_overlap", "isearch")

_LEGACY = {"GROWTH": "growth", "NGROWTH": "ngrowth", "NFILL": "nfill", "restart": "restart",
           "pattern": "pattern", "cc": "cc"}


def read_study(path):
    """Read a study TOML file into a dict (errors name the file).

    A BallastDEM 1.0 parameter file with a ``TEST`` key is read too
    (`ballast.inputs.legacy_study`, docs/legacy-inputs.md "Loading tests"): the same dict."""
    from ..inputs._common import read_text
    from ..inputs.legacy_study import is_legacy_study, read_legacy_study
    from ..inputs.study_toml import read_study_text
    if is_legacy_study(path):
        return read_legacy_study(path)
    path = os.fspath(path)
    text = read_text(path, "study file", field="file")
    base = os.path.dirname(os.path.abspath(path))
    d = read_study_text(text, path, base)
    if "run" in d:
        from ..inputs.scene_toml import read_run_table
        d["run"] = read_run_table(d["run"], text, path, keys=STUDY_RUN_KEYS)
    d["_base"] = base
    d["_path"] = str(path)
    if d.get("study", {}).get("type") == "triaxial":
        triaxial_defaults(d)
    elif d.get("study", {}).get("type", "cyclic_box") in ("cyclic_box", "sand"):
        box_defaults(d)
    return d


def box_defaults(study):
    """A cyclic box (or sand) study without [materials.ballast] takes the calibrated set
    (`ballast.scenes.triaxial.CALIBRATED`, its one owner): latite basalt stones under
    Hertz-Mindlin, steel box
    and sleeper, and, unless ``specimen.kind`` is given, the calibrated clumps; its bed is
    then compacted (`cyclic_box.compacted_bed`, ``specimen.compaction_friction`` and
    ``porosity_target`` default to its own). Filled in here so that ``--set
    materials.ballast.friction=0.6`` finds them. Returns the study."""
    return _calibrated_defaults(study)


def triaxial_defaults(study):
    """A triaxial study without [materials.ballast] takes the calibrated set
    (`ballast.scenes.triaxial.CALIBRATED`, its one owner) whole: the stones' and platens'
    materials and, unless ``specimen.kind`` is given, the stone shape; filled in here so that
    ``--set materials.ballast.friction=0.6`` finds them. A study that gives its own stones
    keeps them (and spheres unless it names a kind). Returns the study."""
    return _calibrated_defaults(study)


def _calibrated_defaults(study):
    """The study's [materials] and stone kind from the calibrated set where it gives no
    stones (`box_defaults`, `triaxial_defaults`)."""
    from .triaxial import default_kind, default_materials
    m = study.setdefault("materials", {})
    if "ballast" not in m:
        d = default_materials()
        m["ballast"] = d["ballast"]
        m.setdefault("wall", d["wall"])
        study.setdefault("specimen", {}).setdefault("kind", default_kind())
    return study


#: the keys of a triaxial study's [triaxial] table, all required: (name, units, meaning)
TRIAXIAL_KEYS = (("confining_pressure", "Pa", "effective cell pressure sigma3'"),
                 ("deviator_min", "Pa", "deviator stress q at the load minimum"),
                 ("deviator_max", "Pa", "deviator stress q at the load maximum"),
                 ("frequency", "Hz", "load frequency"),
                 ("cycles", "1", "number of load cycles"))


def triaxial_settings(study):
    """The [triaxial] table of a triaxial study, checked: a dict of the `TRIAXIAL_KEYS`
    (floats; ``cycles`` an int). Errors name the file and ``triaxial.<key>``."""
    src = study.get("_path")
    t = study.get("triaxial")
    if not isinstance(t, dict):
        raise InputError("a triaxial study needs the table [triaxial] (confining_pressure, "
                         "deviator_min, deviator_max, frequency, cycles)", src, None, "triaxial")
    names = [k for k, _, _ in TRIAXIAL_KEYS]
    bad = sorted(set(t) - set(names))
    if bad:
        raise InputError(f"unknown key {bad[0]!r} in [triaxial] (expected "
                         f"{', '.join(names)})", src, None, f"triaxial.{bad[0]}")
    out = {}
    for k, units, meaning in TRIAXIAL_KEYS:
        if k not in t:
            raise InputError(f"[triaxial] needs {k} ({meaning} [{units}])", src, None,
                             f"triaxial.{k}")
        v = t[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InputError(f"expected a number for {k} [{units}], got {v!r}", src, None,
                             f"triaxial.{k}")
        out[k] = float(v)
    if out["cycles"] != int(out["cycles"]) or out["cycles"] < 1:
        raise InputError(f"expected a whole number of cycles >= 1, got {t['cycles']!r}", src,
                         None, "triaxial.cycles")
    out["cycles"] = int(out["cycles"])
    for k in ("confining_pressure", "frequency"):
        if not out[k] > 0:
            raise InputError(f"expected {k} > 0, got {t[k]!r}", src, None, f"triaxial.{k}")
    if not out["deviator_min"] >= 0:
        raise InputError(f"expected deviator_min >= 0 [Pa], got {t['deviator_min']!r}", src,
                         None, "triaxial.deviator_min")
    if not out["deviator_max"] > out["deviator_min"]:
        raise InputError(f"expected deviator_max > deviator_min, got {t['deviator_max']!r} "
                         f"<= {t['deviator_min']!r} [Pa]", src, None, "triaxial.deviator_max")
    return out


def apply_overrides(study, assignments):
    """Apply ``section.key=value`` assignments (``ballast study --set``) to a study dict, in
    order; returns the study. The value is read as TOML (``20``, ``6e4``, ``"uow_triaxial"``,
    ``[0, 10]``), a bare word as a string. The table must be in the study (any depth:
    ``materials.ballast.friction=0.5``) and the key in it already, or a [triaxial] key of a
    triaxial study; a value of another type than the one it replaces is refused. Errors are
    `InputError` exceptions naming the key."""
    import tomllib
    src = study.get("_path")
    for a in assignments or ():
        if "=" not in a:
            raise InputError(f"--set expects section.key=value, got {a!r}", src, None, a)
        path, text = a.split("=", 1)
        path = path.strip()
        parts = path.split(".")
        if len(parts) < 2 or not all(parts):
            raise InputError(f"--set expects section.key=value, got {a!r}", src, None, path)
        try:
            value = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = text.strip()
        table = study
        for p in parts[:-1]:
            if not isinstance(table.get(p), dict):
                raise InputError(f"--set {path}: the study has no table "
                                 f"[{'.'.join(parts[:parts.index(p) + 1])}]", src, None, path)
            table = table[p]
        key = parts[-1]
        allowed = set(table)
        if parts[:-1] == ["triaxial"]:
            allowed |= {k for k, _, _ in TRIAXIAL_KEYS}
        if key not in allowed:
            raise InputError(f"--set {path}: no key {key!r} in [{'.'.join(parts[:-1])}] "
                             f"(it has {', '.join(sorted(allowed)) or 'no keys'})", src, None,
                             path)
        old = table.get(key)
        num = (int, float)
        if old is not None and not (
                (isinstance(old, num) and not isinstance(old, bool) and isinstance(value, num)
                 and not isinstance(value, bool)) or type(old) is type(value)):
            raise InputError(f"--set {path}: expected a {type(old).__name__} like the file's "
                             f"{old!r}, got {text.strip()!r}", src, None, path)
        table[key] = value
    if study.get("study", {}).get("type") == "triaxial":
        triaxial_settings(study)
    return study


def _triaxial_specimen(study, progress):
    from .triaxial import layered_specimen
    sp = dict(study["specimen"])
    if sp.get("cache") and "_base" in study:
        sp["cache"] = os.path.join(study["_base"], sp["cache"])
    m = study["materials"]
    try:
        return layered_specimen(material=m["ballast"], wall_material=m.get("wall"),
                                seed=study["study"].get("seed", 1), progress=progress, **sp)
    except TypeError as exc:
        raise InputError(f"[specimen]: {exc}", study.get("_path"), None, "specimen") from None


def _triaxial(study, progress):
    """The built `ballast.scenes.triaxial.Triaxial` of a triaxial study."""
    from . import triaxial
    t = triaxial_settings(study)
    specimen = _triaxial_specimen(study, progress)
    m = study["materials"]
    try:
        return triaxial.build(specimen, m["ballast"], m.get("wall", m["ballast"]),
                              seed=study["study"].get("seed", 1), progress=progress,
                              simulation=_simulation(study), **t, **dict(study.get("test", {})))
    except TypeError as exc:
        raise InputError(f"[test]: {exc}", study.get("_path"), None, "test") from None


def _region(d):
    from .regions import Box, Cylinder
    t = d.get("type", "box")
    if t == "box":
        return Box(d["lo"], d["hi"])
    if t == "cylinder":
        return Cylinder(d["center"], d["radius"], d["z0"], d["z1"])
    raise InputError(f"unknown region type {t!r} (expected box or cylinder)", None, None,
                     "specimen.region.type")


#: [specimen] keys that make a box study's bed a compacted one (`cyclic_box.compacted_bed`)
COMPACTION_KEYS = ("compaction_friction", "porosity_target")


def _specimen(study, progress):
    from .specimen import generate
    from .triaxial import contact_law_of
    sp = dict(study["specimen"])
    region = _region(sp.pop("region"))
    m = study["materials"]
    if (contact_law_of(m["ballast"]) == "hertz" or any(k in sp for k in COMPACTION_KEYS)) \
            and study["study"].get("type", "cyclic_box") in ("cyclic_box", "sand"):
        # stones given by their rock (the calibrated set): the compacted bed, placed with the
        # linear placement law (cyclic_box.compacted_bed)
        from .cyclic_box import compacted_bed
        if sp.get("cache") and "_base" in study:
            sp["cache"] = os.path.join(study["_base"], sp["cache"])
        try:
            return compacted_bed(region, m["ballast"], m.get("wall"),
                                 seed=study["study"].get("seed", 1), progress=progress, **sp)
        except TypeError as exc:
            raise InputError(f"[specimen]: {exc}", study.get("_path"), None,
                             "specimen") from None
    legacy = {k: sp.pop(k) for k in ("IPATTERN", "D", "DMAX/D", "DMIN/D") if k in sp}
    for old, new in _LEGACY.items():
        if old in sp and old != new:
            sp[new] = sp.pop(old)
    if sp.get("cache") and "_base" in study:
        sp["cache"] = os.path.join(study["_base"], sp["cache"])
    return generate(region, m["ballast"], m.get("wall"), legacy=legacy or None,
                    seed=study["study"].get("seed", 1), progress=progress, **sp)


def _simulation(study):
    """The `Simulation` keyword arguments of a study's optional [run] table."""
    from ..runsettings import simulation_kwargs
    return simulation_kwargs({k: v for k, v in study.get("run", {}).items()
                              if k in STUDY_RUN_KEYS})


def _crushing_specimen(study, specimen, progress):
    m, seed = study["materials"], study["study"].get("seed", 1)
    if "level" in study:
        from . import crushing
        # compact and level the top with the deposition materials ([level] holds the
        # keyword arguments of crushing.level: stress [Pa], friction ...)
        specimen = crushing.level(specimen, m["ballast"], m.get("wall", m["ballast"]),
                                  seed=seed, **dict(study["level"]))
    return specimen


def study_simulation(study, progress=False, log=None):
    """The simulation a study (dict from `read_study`, or `DEMO`) runs, built but not run, with
    its specimen generated (or reloaded from its cache) as `run_study` does: for
    ``ballast check``. Returns ``(sim, steps)``, ``steps`` the steps of the loading (the
    cyclic box: its load cycles, not the seating before them; the crushing test: platen
    travel to the final strain, not the seating). ``log``: a callable given one line per stage.

    A sand study's beds are made by runs of their own (raining sand into the bed), so it is
    not built here: an `InputError` says to check its cyclic box as a ``cyclic_box`` study."""
    import math
    from . import cyclic_box as cb
    study = copy.deepcopy(study)
    kind = study["study"].get("type", "cyclic_box")
    if kind in ("cyclic_box", "sand"):
        box_defaults(study)
    if kind == "triaxial":
        t = _triaxial(study, progress)
        end = t.program.cycle_start + t.cycles * t.period
        return t.sim, int(math.ceil(end / t.sim.dt))
    if kind not in ("cyclic_box", "crushing"):
        raise InputError(f"a {kind!r} study cannot be checked before its runs (its beds are "
                         "made by raining sand); check its cyclic box as a study of type "
                         "cyclic_box", None, None, "study.type")
    seed = study["study"].get("seed", 1)
    m = study["materials"]
    if log:
        log("generating the study's specimen (or reloading it from its cache)")
    specimen = _specimen(study, progress)
    if log:
        log(f"{specimen.n} particles, bed porosity {specimen.porosity:.3f}")
    if kind == "crushing":
        from . import crushing
        specimen = _crushing_specimen(study, specimen, progress)
        kw = {k: v for k, v in dict(study.get("crushing", {})).items()
              if k not in ("records", "seat_stress")}           # crushing.run's own
        sim, _, steps, _ = crushing.build(specimen, m["crushing_ballast"], m["crushing_wall"],
                                          seed=seed, progress=progress,
                                          simulation=_simulation(study), **kw)
        return sim, steps
    program = cb.load_from_dict(study.get("load", {}))
    box = cb.build(specimen, m["ballast"], m.get("wall", m["ballast"]), program, seed=seed,
                   progress=progress, simulation=_simulation(study), **study.get("test", {}))
    return box.sim, int(math.ceil(box.cycles * box.period / box.sim.dt))


def run_study(study, output=None, progress=None):
    """Run a study (dict from `read_study`, or `DEMO`); returns the run file path(s).

    Its phases ``specimen`` and ``load test`` are `ballast.runfile.progress` phases (a bar each on
    a terminal, a line at each start and end in a log with ``progress`` True)."""
    from ..runfile.progress import phase
    from . import cyclic_box as cb
    study = copy.deepcopy(study)
    kind = study["study"].get("type", "cyclic_box")
    if kind in ("cyclic_box", "sand"):
        box_defaults(study)
    seed = study["study"].get("seed", 1)
    out = output
    if out is None:
        # a study file's output lies below its folder (checked when read), and is resolved
        # there as its cache is; DEMO's (no _base): here
        out = study["study"].get("output", f"{kind}.h5")
        if "_base" in study:
            out = os.path.join(study["_base"], out)
    m = study["materials"]
    if kind == "triaxial":
        return _triaxial(study, progress).run(out, progress=progress)
    with phase("specimen", enabled=progress):
        specimen = _specimen(study, progress)
        if kind == "crushing":
            specimen = _crushing_specimen(study, specimen, progress)
    if kind == "crushing":
        from . import crushing
        with phase("load test", enabled=progress):
            return crushing.run(specimen, m["crushing_ballast"], m["crushing_wall"], out,
                                seed=seed, progress=progress, simulation=_simulation(study),
                                **dict(study.get("crushing", {})))
    program = cb.load_from_dict(study.get("load", {}))
    test = dict(study.get("test", {}))
    test["simulation"] = _simulation(study)
    if kind == "cyclic_box":
        with phase("load test", enabled=progress):
            box = cb.build(specimen, m["ballast"], m.get("wall", m["ballast"]), program,
                           seed=seed, progress=progress, **test)
            return box.run(out, progress=progress)
    if kind == "sand":
        from .sand import vci_series
        sand = dict(study.get("sand", {}))
        levels = sand.pop("vci", [0, 25])
        fouling = sand.pop("fouling", "explicit")
        cycles = test.pop("cycles", 10)
        if fouling == "explicit" and "sand" not in m:
            raise InputError("a sand study with explicit fouling needs [materials.sand]",
                             None, None, "materials.sand")
        res = vci_series(specimen, m["ballast"], m.get("wall"), m.get("sand"), program,
                         vci_levels=levels, output=out, cycles=cycles, seed=seed, sand=sand,
                         test=test, fouling=fouling, progress=progress)
        return [r["path"] for r in res]
    raise InputError(f"unknown study type {kind!r} (expected cyclic_box, sand, crushing or "
                     "triaxial)",
                     None, None, "study.type")
