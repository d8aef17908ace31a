"""Calibrate the cyclic triaxial test's stones against ONE laboratory curve, and measure what the
choices of stiffness and shape do (issue 16 item 2; docs/validation.md).

The curve: Sun, Indraratna & Nimbalkar (2016), sigma3' = 60 kPa, q 45-230 kPa, 5 Hz: permanent
axial strain 1.0 % at N = 10 and 2.5 % at N = 100 (ballast.md 3.4, digitised, +-0.3 %).

Three measurements, each on the same reduced specimen (`REDUCED`: the UOW gradation scaled,
a cylinder of a few d50, built once per stone shape and cached in ``--out``), each printing a
table and writing ``--out``/NAME.json:

* ``--convergence``: spheres per stone 1 (single spheres, rolling friction as the shape
  surrogate), 4, 8, 12 (clumps of the shape library) at the calibrated contact parameters;
  permanent axial strain at N = ``--cycles`` and the mean resilient modulus of cycles 2..N;
  the first level whose change from the previous one is below 5 % in both is the converged
  one (ballast.md 6);
* ``--stiffness``: Young's modulus 1, 10, 30 GPa (Hertz-Mindlin) on the calibrated shape: what a
  reduced E does to the answer;
* ``--sweep FILE`` (default examples/calibrate_triaxial_sweep.toml): the grid of parameters
  of the sweep file (``[[parameters]]`` path + values, as a `ballast sweep` file; paths into
  the study: ``materials.ballast.friction``, ``...rolling_friction``, ``...youngs_modulus``),
  each point run on the reduced specimen; the best point by the objective below is printed
  as the set to put in `ballast.scenes.triaxial.CALIBRATED`.

Objective (stated once, `objective`): the RMS over the laboratory points reached (N = 10, 100)
of the relative error of the permanent axial strain, ``J = sqrt(mean_k ((eps(N_k) -
eps_lab(N_k)) / eps_lab(N_k))^2)``; in a run of fewer than 10 cycles, over every cycle run
against the laboratory curve's ln N fit (`CAL_FIT`). The resilient modulus is printed beside
it (not fitted: it is the validation's, ballast.md 3.4 / dem-triaxial.md 3).

Why not ``ballast sweep`` itself: its base must be a scene file (`ballast.sweep.spec` reads it
with the scene reader) and a triaxial test is a study; the sweep file here keeps the sweep
format's ``[sweep]`` / ``[[parameters]]`` tables so that the day `ballast sweep` takes studies
the same file runs there. The specimen is built once per shape and seed (the lab prepares
every specimen the same way; friction during placement is ``compaction_friction``), and each
point only changes the test's contact parameters.

    OMP_NUM_THREADS=1 PYTHONPATH=. python benchmarks/calibrate_triaxial.py --convergence
    OMP_NUM_THREADS=1 PYTHONPATH=. python benchmarks/calibrate_triaxial.py --stiffness
    OMP_NUM_THREADS=1 PYTHONPATH=. python benchmarks/calibrate_triaxial.py --sweep
    ... --full --cycles 100      # the full 300 x 600 mm specimen (hours of CPU per point)
"""
import argparse
import copy
import itertools
import json
import math
import os
import sys
import time
import tomllib

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, ".."))
sys.path.insert(0, HERE)

from triaxial_lab import LAB, LAB_FIT  # noqa: E402
#: the laboratory curve calibrated against (`CONDITION`): N -> permanent axial strain [1]
TARGET = {10: LAB[(60, 230, 5)][0] / 100, 100: LAB[(60, 230, 5)][1] / 100}
#: the same curve as its fit over N = 1-1e3, eps_a = a + b ln N [1] (rms 0.26 % strain over
#: the table), which gives a target at every N: the objective of runs too short for N = 10
CAL_FIT = tuple(v / 100 for v in LAB_FIT[(60, 230, 5)])


def lab_strain(n):
    """The laboratory curve's permanent axial strain [1] at cycle ``n`` (`CAL_FIT`)."""
    return CAL_FIT[0] + CAL_FIT[1] * math.log(n)
#: its condition
CONDITION = dict(confining_pressure=60e3, deviator_min=45e3, deviator_max=230e3,
                 frequency=5.0)
#: the reduced specimen: 90 x 180 mm at gradation scale 0.7 (d 13-37 mm, d50 26 mm,
#: D / d50 = 3.4; about 70 stones), 2 compacted lifts: what this shared 2-core machine can run
#: (docs/validation.md "Cost"). --full: the UOW 300 x 600 mm, 4 lifts
REDUCED = dict(diameter=0.09, height=0.18, scale=0.7, layers=2, cc=0.3, porosity_target=0.40,
               compaction_friction=0.1)
#: isotropic consolidation and ramp to q_min [s] of the calibration runs: 0.05 s is 20 times
#: the time a compression wave takes to cross the reduced specimen at E = 1 GPa (the build's
#: own rule) and a quarter of a 5 Hz period (build's default is one period: 4x the cost)
CONSOLIDATION = 0.05
RAMP = 0.05
FULL = dict(diameter=0.30, height=0.60, scale=1.0, layers=4, cc=0.3, porosity_target=0.40,
            compaction_friction=0.1)
#: the convergence ladder: spheres per stone (1: single spheres with rolling friction 0.3, the
#: surrogate of ballast.md 2.3)
LADDER = (1, 4, 8, 12)
SPHERE_ROLLING_FRICTION = 0.3
E_LADDER = (1e9, 10e9, 30e9)
SWEEP_FILE = os.path.join(HERE, "..", "examples", "calibrate_triaxial_sweep.toml")


def objective(ea):
    """The calibration's objective: RMS over the cycles run of the relative error of the
    permanent axial strain ``ea[N - 1]`` [1] against the laboratory curve: its table values
    at N = 10 and 100 (`TARGET`) where reached, else its ln N fit (`lab_strain`) at every
    N run (a run of a few cycles)."""
    n_run = len(ea)
    if n_run >= min(TARGET):
        errs = [(ea[n - 1] - TARGET[n]) / TARGET[n] for n in TARGET if n <= n_run]
    else:
        errs = [(ea[n - 1] - lab_strain(n)) / lab_strain(n) for n in range(1, n_run + 1)]
    return float(math.sqrt(np.mean(np.square(errs))))


def overrides(pairs, defaults, option):
    """``KEY=VALUE`` strings (``option``'s arguments) as a dict, each value cast to the type of
    ``defaults[KEY]``; a key not in ``defaults`` (or ``type``) is refused (ValueError)."""
    out = {}
    for kv in pairs:
        key, _, v = kv.partition("=")
        if key not in defaults or key == "type":
            raise ValueError(f"{option} {kv}: expected one of "
                             f"{sorted(set(defaults) - {'type'})}=VALUE")
        d = defaults[key]
        out[key] = v if isinstance(d, str) else type(d)(float(v))
    return out


def kind_tag(kind):
    """A file-name tag of a stone kind: ``sphere``, ``clump8``, and the keys that differ from
    the calibrated kind (a shape of its own gets its own specimen cache and run files)."""
    from ballast.scenes.triaxial import default_kind
    if kind.get("type") == "sphere":
        return "sphere"
    return f"clump{kind['n_spheres']}" + "".join(
        f"_{key}{kind[key]:g}" for key in sorted(kind)
        if key not in ("type", "n_spheres") and kind[key] != default_kind().get(key))


def specimen(kind, materials, spec, seed, out):
    """The reduced (or full) layered specimen of ``kind``, cached in ``out``."""
    from ballast.scenes import triaxial as tx
    from ballast.scenes.kinds import kind_from_dict
    kind_from_dict(kind)                # a bad kind is refused before anything is built
    tag = kind_tag(kind)
    cache = os.path.join(out, f"specimen_{tag}_d{spec['diameter']:g}_s{seed}.npz")
    t = time.process_time()
    sp = tx.layered_specimen(material=materials["ballast"], wall_material=materials["wall"],
                             kind=kind, seed=seed, cache=cache, restart=True, **spec)
    return sp, time.process_time() - t


def run_point(sp, materials, cycles, path, seed=1, dt_factor=None, condition=None,
              duration=None):
    """Run the calibration condition (or ``condition``: `CONDITION`'s keys) on specimen
    ``sp``, at ``dt_factor`` of the stability limit (None: `build`'s default), for ``cycles``
    cycles (or ``duration`` [s] of loading, `Triaxial.run`); a dict of the results."""
    from ballast.scenes import triaxial as tx
    import analysis.triaxial as at
    t0 = time.process_time()
    extra = {} if dt_factor is None else {"dt_factor": float(dt_factor)}
    test = tx.build(sp, materials["ballast"], materials["wall"], cycles=cycles, seed=seed,
                    consolidation_time=CONSOLIDATION, ramp_time=RAMP,
                    **dict(CONDITION, **(condition or {})), **extra)
    test.run(path, frames_per_cycle=1, duration=duration)
    cpu = time.process_time() - t0
    c = at.cycles(path)
    ea = c["permanent_axial_strain"].values
    mr = c["resilient_modulus"].values
    info = test.info
    eps = {n: float(ea[n - 1]) for n in TARGET if n <= len(ea)}
    return dict(n_stones=int(info["n_stones"]), n_spheres=int(info["n_spheres"]),
                spheres_per_stone=info["spheres_per_stone"], porosity=info["porosity"],
                porosity_target=info["porosity_target"], dt=info["dt"], kn=info["kn"],
                contact_law=info["contact_law"], youngs_modulus=info["youngs_modulus"],
                friction=info["friction"], rolling_friction=info["rolling_friction"],
                cycles=int(len(ea)), eps_1=float(ea[0]), eps_N=float(ea[-1]),
                eps_targets={str(k): v for k, v in eps.items()},
                objective=objective(ea),
                M_r=float(np.nanmean(mr[1:])) if len(mr) > 1 else float(mr[0]),
                tracking_max=float(np.nanmax(c["tracking_error"].values, initial=np.nan)),
                cpu_s=cpu, cpu_per_cycle=cpu / max(len(ea), 1))


def _row(label, r):
    return (f"{label:>22s} | {r['n_stones']:5d} | {r['n_spheres']:6d} | {r['dt']:.2e} | "
            f"{100 * r['eps_1']:6.3f} | {100 * r['eps_N']:6.3f} | {r['M_r'] / 1e6:7.1f} | "
            f"{100 * r['tracking_max']:5.2f} | {r['cpu_per_cycle']:7.1f}")


HEADER = (f"{'point':>22s} | stones | spheres | dt [s] | eps_p(1) % | eps_p(N) % | M_r MPa | "
          f"track % | CPU s/cycle")


def _save(out, name, rows):
    with open(os.path.join(out, f"{name}.json"), "w") as f:
        json.dump(rows, f, indent=1, default=float)


def _materials(a):
    from ballast.scenes.triaxial import default_materials
    m = default_materials()
    if a.youngs_modulus:
        m["ballast"]["youngs_modulus"] = float(a.youngs_modulus)
    return m


def convergence(a, out):
    from ballast.scenes.triaxial import default_kind
    rows = []
    print(f"spheres per stone ({a.cycles} cycles, CONDITION {CONDITION})\n" + HEADER)
    prev = None
    for n in a.ladder:
        mats = _materials(a)
        if n == 1:
            kind = {"type": "sphere"}
            mats["ballast"]["rolling_friction"] = SPHERE_ROLLING_FRICTION
        else:
            kind = dict(default_kind(), n_spheres=int(n))
        sp, cpu_sp = specimen(kind, mats, a.spec, a.seed, out)
        r = run_point(sp, mats, a.cycles, os.path.join(out, f"conv_{n}.h5"), a.seed)
        r.update(level=n, specimen_cpu_s=cpu_sp)
        if prev is not None:
            r["change_eps"] = abs(r["eps_N"] - prev["eps_N"]) / max(abs(prev["eps_N"]), 1e-12)
            r["change_M_r"] = abs(r["M_r"] - prev["M_r"]) / max(abs(prev["M_r"]), 1e-12)
        rows.append(r)
        _save(out, "convergence", rows)
        extra = (f" | change eps {100 * r['change_eps']:.1f} %, M_r {100 * r['change_M_r']:.1f} %"
                 if prev is not None else "")
        print(_row(f"{n} spheres/stone", r) + extra, flush=True)
        prev = r
    done = [r["level"] for r in rows[1:] if r["change_eps"] < 0.05 and r["change_M_r"] < 0.05]
    print(f"converged (change < 5 % in eps_p(N) and M_r from the level before): "
          f"{done[0] if done else 'not within the ladder ' + str(list(a.ladder))}")
    return rows


def stiffness(a, out):
    from ballast.scenes.triaxial import default_kind, default_materials
    rows = []
    print(f"Young's modulus ({a.cycles} cycles)\n" + HEADER)
    kind = default_kind()
    sp, cpu_sp = specimen(kind, default_materials(), a.spec, a.seed, out)
    for E in a.moduli:
        mats = default_materials()
        mats["ballast"]["youngs_modulus"] = float(E)
        r = run_point(sp, mats, a.cycles, os.path.join(out, f"E_{E:g}.h5"), a.seed)
        r.update(specimen_cpu_s=cpu_sp)
        rows.append(r)
        _save(out, "stiffness", rows)
        print(_row(f"E = {E / 1e9:g} GPa", r), flush=True)
    return rows


def time_steps(a, out):
    """The calibrated point on one specimen at each ``--dt-factors`` value (fractions of the
    stability limit): how far the answer moves with dt. The first factor is the reference.
    ``F+k`` runs at F (1 + 0.001 k) (``F+`` is ``F+1``): a perturbation far too small to change
    the integration's accuracy, so the spread over ``F, F+1, F+2, ...`` is the specimen's own
    chaotic floor. The ensemble of each F is summarised at the end (mean, standard error):
    dt matters only where the means differ by more than their standard errors allow."""
    rows = []
    print(f"time step ({a.cycles} cycles)\n" + HEADER + " | change eps_p(N) / M_r")
    mats = _materials(a)
    sp, cpu_sp = specimen(a.kind, mats, a.spec, a.seed, out)
    ref = None
    done = {}
    if os.path.exists(os.path.join(out, "time_step.json")):
        # a run of this ensemble cut short is continued: points already in out are kept
        done = {r["label"]: r for r in json.load(open(os.path.join(out, "time_step.json")))}
    for f in a.dt_factors:
        if f in done:
            rows.append(done[f])
            ref = ref or done[f]
            continue
        base, _, k = f.partition("+")
        fac = float(base) * (1 + 0.001 * (int(k) if k else (1 if "+" in f else 0)))
        r = run_point(sp, mats, a.cycles, os.path.join(out, f"dt_{f}.h5"), a.seed,
                      dt_factor=fac)
        r.update(dt_factor=fac, label=f, specimen_cpu_s=cpu_sp)
        if ref is None:
            ref = r
        r["change_eps"] = (r["eps_N"] - ref["eps_N"]) / ref["eps_N"]
        r["change_M_r"] = (r["M_r"] - ref["M_r"]) / ref["M_r"]
        rows.append(r)
        _save(out, "time_step", rows)
        print(_row(f"dt_factor {f}", r) + f" | {100 * r['change_eps']:+.1f} % / "
              f"{100 * r['change_M_r']:+.1f} %", flush=True)
    groups = {}
    for r in rows:
        groups.setdefault(r["label"].partition("+")[0], []).append(r)
    print("ensembles (mean +- standard error over the perturbed runs):")
    for g, rs in groups.items():
        e = np.array([r["eps_N"] for r in rs])
        m = np.array([r["M_r"] for r in rs])
        se = (lambda v: float(np.std(v, ddof=1) / math.sqrt(len(v))) if len(v) > 1 else
              float("nan"))
        print(f"  dt_factor {g} ({len(rs)} runs, dt {rs[0]['dt']:.3g} s): eps_p({a.cycles}) "
              f"{100 * e.mean():.3f} +- {100 * se(e):.3f} %, M_r {m.mean() / 1e6:.1f} +- "
              f"{se(m) / 1e6:.1f} MPa, {np.mean([r['cpu_per_cycle'] for r in rs]):.1f} "
              "CPU s/cycle")
    return rows


#: the strength probe: the deviator raised from q_min to PROBE_RATIO x sigma3' at the mean
#: loading rate of the calibration condition's rise, PROBE_RATE = 2 (q_max - q_min) f [Pa/s]
#: (a probe at 2.5x that rate read 3.7x more deviator at 0.5 % strain on the 90 mm specimen:
#: the strain lags the load, so the rate must be the test's), as the rising half of one
#: cycle, and the run stopped there. 25 sigma3' mobilises asin(25 / 27) = 67.8 deg, above
#: every laboratory condition (sigma3' 10 kPa, q 230 kPa: 66.9 deg)
PROBE_RATIO = 25.0
PROBE_RATE = 2 * (CONDITION["deviator_max"] - CONDITION["deviator_min"]) * CONDITION["frequency"]
#: axial strains [1] at which the probe reads the deviator (stress-controlled, it cannot pass
#: the peak: the strain runs away there)
PROBE_STRAINS = (0.005, 0.01, 0.02, 0.05)
#: mobilised friction angles [deg] at which the probe reads the axial strain (a condition's
#: q_max needs asin(q_max / (q_max + 2 sigma3')): 41 deg for the calibration condition, 66.9
#: deg for sigma3' 10 kPa)
PROBE_ANGLES = (45, 50, 55, 60, 65)


def probe_strength(path, sigma3):
    """Deviator q [Pa] at each `PROBE_STRAINS` axial strain of a strength-probe run, and the
    friction angle it mobilises, phi = asin(q / (q + 2 sigma3')) [deg]; NaN where the strain
    was not reached. And the axial strain [1] when q first mobilises each `PROBE_ANGLES`
    angle, ``eps_at_phi_<deg>``."""
    import analysis.triaxial as at
    import analysis.settlement as st
    info = at.test_info(path)
    ea = at.axial_strain(path)
    load = st.load(path, info["platen_wall"])
    t0 = float(info["t0"])
    t_end = t0 + 0.5 / float(info["frequency"])
    t = ea["time"].values
    m = (t >= t0) & (t <= t_end)
    q = np.interp(t[m], load["time"].values, load.values) / float(info["area"]) - sigma3
    e = ea.values[m]
    out = {}
    for s in PROBE_STRAINS:
        k = np.nonzero(e >= s)[0]
        qs = float(q[k[0]]) if k.size else float("nan")
        out[f"q_at_{s:g}"] = qs
        out[f"phi_at_{s:g}"] = (math.degrees(math.asin(qs / (qs + 2 * sigma3)))
                                if np.isfinite(qs) else float("nan"))
    for phi in PROBE_ANGLES:
        sn = math.sin(math.radians(phi))
        k = np.nonzero(q >= 2 * sigma3 * sn / (1 - sn))[0]
        out[f"eps_at_phi_{phi}"] = float(e[k[0]]) if k.size else float("nan")
    return out


def strength(a, out):
    """The strength probe (`PROBE_RATIO`, `PROBE_RATE`) at each ``--confining`` sigma3' for each
    point of ``--points`` (friction, rolling friction pairs) on one specimen: how much shear
    the specimen carries before it flows, against the q_max of the laboratory conditions
    (q 230 kPa at sigma3' 60 / 30 / 10 kPa mobilises 41 / 52.5 / 66.9 deg, 370 kPa at 60 kPa
    49 deg; fresh ballast 64.5 deg in direct shear, ballast.md 2.2)."""
    rows = []
    mats0 = _materials(a)
    sp, cpu_sp = specimen(a.kind, mats0, a.spec, a.seed, out)
    tag = kind_tag(a.kind)
    print(f"strength probe: q {CONDITION['deviator_min'] / 1e3:g} kPa -> {PROBE_RATIO:g} "
          f"sigma3' at {PROBE_RATE / 1e6:g} MPa/s; q [kPa] (phi [deg]) at axial strain "
          + ", ".join(f"{100 * s:g} %" for s in PROBE_STRAINS))
    for s3 in a.confining:
        for pt in a.points:
            mu, mur = (float(v) for v in pt.split(","))
            mats = copy.deepcopy(mats0)
            mats["ballast"].update(friction=mu, rolling_friction=mur)
            path = os.path.join(out, f"strength_{tag}_{mu:g}_{mur:g}_c{s3 / 1e3:g}_s{a.seed}.h5")
            q1 = PROBE_RATIO * s3
            rise = (q1 - CONDITION["deviator_min"]) / PROBE_RATE
            r = run_point(sp, mats, 1, path, a.seed, dt_factor=a.dt_factor_probe,
                          condition=dict(confining_pressure=s3, deviator_max=q1,
                                         frequency=0.5 / rise), duration=rise)
            r.update(probe_strength(path, s3), point=dict(friction=mu, rolling_friction=mur),
                     confining_pressure=s3, specimen_cpu_s=cpu_sp)
            rows.append(r)
            _save(out, f"strength_{tag}_s{a.seed}", rows)
            print(f"  sigma3' {s3 / 1e3:g} kPa, friction {mu:g}, rolling friction {mur:g}: "
                  + ", ".join(f"{r[f'q_at_{s:g}'] / 1e3:.0f} ({r[f'phi_at_{s:g}']:.1f})"
                              for s in PROBE_STRAINS)
                  + "; strain [%] at phi " + ", ".join(
                      f"{p} deg {100 * r[f'eps_at_phi_{p}']:.2f}" for p in PROBE_ANGLES)
                  + f"; {r['cpu_s']:.0f} CPU s", flush=True)
    return rows


def read_calibration_sweep(path):
    """The grid of a calibration sweep file: ``(names, paths, list of value tuples, seeds)``.
    Errors name the file and the field (`ballast.errors.InputError`)."""
    from ballast.errors import InputError
    with open(path, "rb") as f:
        d = tomllib.load(f)
    bad = sorted(set(d) - {"sweep", "parameters"})
    if bad:
        raise InputError(f"unknown table {bad[0]!r} (expected [sweep], [[parameters]])", path,
                         None, bad[0])
    sw = d.get("sweep", {})
    seeds = sw.get("seeds", [1])
    params = d.get("parameters", [])
    if not params:
        raise InputError("a calibration sweep needs [[parameters]]", path, None, "parameters")
    names, paths, values = [], [], []
    for i, p in enumerate(params):
        if "path" not in p or "values" not in p:
            raise InputError("each [[parameters]] needs path and values", path, None,
                             f"parameters[{i}]")
        if not p["path"].startswith("materials.ballast."):
            raise InputError(f"only materials.ballast.* is swept here, got {p['path']!r}", path,
                             None, f"parameters[{i}].path")
        paths.append(p["path"])
        names.append(p.get("name", p["path"].rsplit(".", 1)[-1]))
        values.append([float(v) for v in p["values"]])
    return names, paths, list(itertools.product(*values)), [int(s) for s in seeds]


def sweep(a, out):
    from ballast.scenes.triaxial import default_materials
    names, paths, grid, seeds = read_calibration_sweep(a.sweep)
    k, n = (int(v) for v in a.part.split("/"))
    grid = grid[k - 1::n]                 # this process's share of the grid (--part K/N)
    name = "sweep" if n == 1 else f"sweep_part{k}of{n}"
    rows = []
    print(f"calibration sweep {os.path.basename(a.sweep)}: {len(grid)} points x {len(seeds)} "
          f"seeds, {a.cycles} cycles\n" + HEADER + " | J")
    for seed in seeds:
        sp, cpu_sp = specimen(a.kind, default_materials(), a.spec, seed, out)
        for vals in grid:
            mats = _materials(a)
            for p, v in zip(paths, vals):
                mats["ballast"][p.rsplit(".", 1)[-1]] = v
            label = ", ".join(f"{n}={v:g}" for n, v in zip(names, vals))
            r = run_point(sp, mats, a.cycles, os.path.join(
                out, "sweep_" + "_".join(f"{v:g}" for v in vals) + f"_s{seed}.h5"), seed)
            r.update(point=dict(zip(names, vals)), seed=seed, specimen_cpu_s=cpu_sp)
            rows.append(r)
            _save(out, name, rows)
            print(_row(label[:22], r) + f" | {r['objective']:.3f}", flush=True)
    # the best over every part of the grid run so far into this folder (--part K/N)
    import glob
    every = [r for f in sorted(glob.glob(os.path.join(out, "sweep*.json")))
             for r in json.load(open(f))]
    ok = [r for r in every if np.isfinite(r["objective"])]
    if ok:
        best = min(ok, key=lambda r: r["objective"])
        print(f"best of {len(ok)} points by J (objective(): RMS relative error against the "
              f"laboratory curve): {best['point']} J = {best['objective']:.3f}, "
              f"eps_p(N={best['cycles']}) = {100 * best['eps_N']:.3f} %, "
              f"M_r = {best['M_r'] / 1e6:.1f} MPa")
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--convergence", action="store_true")
    ap.add_argument("--stiffness", action="store_true")
    ap.add_argument("--sweep", nargs="?", const=SWEEP_FILE, default=None)
    ap.add_argument("--time-step", action="store_true")
    ap.add_argument("--strength", action="store_true")
    ap.add_argument("--points", nargs="+", default=["0.7,0.3"],
                    help="--strength: friction,rolling_friction pairs")
    ap.add_argument("--confining", type=float, nargs="+",
                    default=[CONDITION["confining_pressure"]],
                    help="--strength: sigma3' [Pa] of the probes")
    ap.add_argument("--kind", nargs="+", default=[], metavar="KEY=VALUE", dest="kind_args",
                    help="--strength, --time-step, --sweep: the stone kind's keys changed "
                         "from the calibrated set's (e.g. n_spheres=16 elongation=0.6)")
    ap.add_argument("--dt-factor-probe", type=float, default=None)
    ap.add_argument("--dt-factors", nargs="+", default=["0.2", "0.2+", "0.1", "0.4"],
                    help="fractions of the stability limit for --time-step ('+': x1.001)")
    ap.add_argument("--ladder", type=int, nargs="+", default=list(LADDER))
    ap.add_argument("--moduli", type=float, nargs="+", default=list(E_LADDER))
    ap.add_argument("--cycles", type=int, default=10)
    ap.add_argument("--youngs-modulus", type=float, default=None,
                    help="[Pa] E of --convergence and --sweep (default: the calibrated set's)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--part", default="1/1", metavar="K/N",
                    help="run the K-th of N shares of the sweep's grid (N processes)")
    ap.add_argument("--full", action="store_true", help="the 300 x 600 mm specimen")
    ap.add_argument("--diameter", type=float, default=None, help="[m], height 2x")
    ap.add_argument("--tamp", default=None, metavar="PRESSURE,FREQUENCY,CYCLES",
                    help="compact each lift with the tamper of triaxial.tamp_lift "
                         "([Pa], [Hz], count); default: poured lifts")
    ap.add_argument("--out", default=os.path.join(HERE, "..", "examples",
                                                  "calibrate_triaxial_sweep-runs"))
    a = ap.parse_args()
    from ballast.scenes.triaxial import default_kind
    try:
        a.kind = dict(default_kind(), **overrides(a.kind_args, default_kind(), "--kind"))
    except ValueError as e:
        ap.error(str(e))
    a.spec = dict(FULL if a.full else REDUCED)
    if a.diameter:
        a.spec.update(diameter=a.diameter, height=2 * a.diameter)
    if a.tamp:
        p, f, c = (float(v) for v in a.tamp.split(","))
        a.spec["tamp"] = dict(pressure=p, frequency=f, cycles=c)
    os.makedirs(a.out, exist_ok=True)
    if not (a.convergence or a.stiffness or a.sweep or a.time_step or a.strength):
        ap.error("choose --convergence, --stiffness, --time-step, --strength and/or --sweep")
    if a.strength:
        strength(a, a.out)
    if a.time_step:
        time_steps(a, a.out)
    if a.convergence:
        convergence(a, a.out)
    if a.stiffness:
        stiffness(a, a.out)
    if a.sweep:
        sweep(a, a.out)


if __name__ == "__main__":
    main()
