"""The cyclic box with the calibrated stones (issue 16 part 4): settlement per cycle and
resilient modulus on a compacted bed, the trends of ballast.md 3.3 / 4.2 over several seeds,
and the numbers to set beside the cyclic triaxial's at the matching stress. Not a test
(minutes to an hour of CPU): prints tables and writes a JSON file of every run.

Bed (`BED`, `cyclic_box.compacted_bed`): the stones of the reduced triaxial specimen of
benchmarks/calibrate_triaxial.py (the UOW gradation at scale 0.7, d 13-37 mm, d50 26 mm;
8-sphere clumps, latite basalt E 30 GPa Hertz-Mindlin, friction 0.7, rolling friction 0.3:
`ballast.scenes.triaxial.CALIBRATED`), compacted at friction 0.1 towards the tamped porosity
0.40 (ballast.md 2.3), in a 120 x 100 mm steel box 70 mm deep (about 80 stones, 640
spheres). Sleeper 60 x 90 mm (half the box length: a narrower one on this bed bore on two
stones and failed in bearing), steel. Load (`pressure`): the sleeper pressure cycles between
the triaxial calibration curve's q_min and q_max, 45-230 kPa, at 5 Hz, so the box's
permanent strain (settlement / bed depth) and modulus (`analysis.settlement.cycles`:
(dF/A)/(s_r/H)) can be set beside the triaxial's eps_p and M_r at sigma3' 60 kPa
(docs/validation.md).

Conditions per seed (default): friction 0.5, 0.7 (the calibrated set: the control), 0.9 (the
same bed, only the test's friction changed), and implicit fouling at VCI 40
(`sand.vci_series(..., fouling="implicit")`: friction and rolling friction lowered from the
calibrated ones). What docs/scenes.md "The calibrated box" shows was run as (about 85 CPU s
a run, 9 runs, in two processes):

    OMP_NUM_THREADS=1 PYTHONPATH=. python benchmarks/validation_box.py --seeds 1 2 3 \
        --cycles 4 --conditions mu0.7 mu0.9 vci40 --out runs/box --part 1/2   # and 2/2
    PYTHONPATH=. python benchmarks/validation_box.py --gather runs/box   # the tables
"""
import argparse
import glob
import json
import os
import time

import numpy as np

from analysis.settlement import cycles
from ballast.scenes import cyclic_box as cb
from ballast.scenes import sand
from ballast.scenes.regions import Box

#: the bed of the box runs (module text); the CI test (tests/test_box_servo.py) uses it too
BED = dict(box=(0.12, 0.10), bed_depth=0.07, gradation="uow_triaxial", scale=0.7, cc=0.3)
#: sleeper width as a fraction of the box length (module text)
SLEEPER_FRACTION = 0.5
#: sleeper pressure range [Pa]: the triaxial calibration curve's q_min, q_max
PRESSURE = (45e3, 230e3)
FREQUENCY = 5.0
FRICTIONS = (0.5, 0.7, 0.9)
VCI = 40.0


def bed(seed, cache_dir=None):
    """The compacted calibrated bed of `BED` for ``seed`` (cached in ``cache_dir``)."""
    lx, ly = BED["box"]
    cache = None if cache_dir is None else os.path.join(cache_dir, f"box_bed_{seed}.npz")
    return cb.compacted_bed(Box((0, 0, 0), (lx, ly, 3 * BED["bed_depth"])),
                            gradation=BED["gradation"], scale=BED["scale"],
                            bed_depth=BED["bed_depth"], cc=BED["cc"], seed=seed, cache=cache,
                            restart=cache is not None)


def sleeper():
    """(width, length, area) of the sleeper [m, m, m^2] on the `BED` box (the build's 5 mm
    gap to each side wall along y)."""
    lx, ly = BED["box"]
    w, length = SLEEPER_FRACTION * lx, ly - 2 * 0.005
    return w, length, w * length


def pressure_program(p_min, p_max, frequency, area):
    """A `SinusoidLoad` [N] cycling the sleeper pressure between ``p_min`` and ``p_max``
    [Pa] over ``area`` [m^2] at ``frequency`` [Hz]."""
    return cb.SinusoidLoad(mean=0.5 * area * (p_min + p_max),
                           amplitude=0.5 * area * (p_max - p_min), frequency=frequency)


def summary(path, cpu):
    """What a run gives (`analysis.settlement.cycles`, the one definition; the test
    description of the run file) and its cost."""
    from ballast import runfile
    c = cycles(path)
    info = runfile.read_test_attribute(path, runfile.CYCLIC_TEST)
    return dict(permanent=c["permanent"].values.tolist(),
                settlement_total=c["settlement_total"].values.tolist(),
                seating=float(c["seating"]), modulus=c["modulus"].values.tolist(),
                tracking=c["tracking_error"].values.tolist(),
                complete=bool(c["complete"].all()), capped=int(info["servo"]["capped"]),
                bed_depth=float(info["bed_depth"]), dt=float(info["dt"]),
                n_spheres=int(info["n_spheres"]), kn=float(info["kn"]), cpu_s=cpu)


def run_condition(b, seed, name, cycles_, out):
    """One run on bed ``b``: ``name`` ``mu0.5`` .. (the calibrated set at that friction) or
    ``vci40`` (implicit fouling of the calibrated set)."""
    m = cb.calibrated_materials()
    sw, _, area = sleeper()
    program = pressure_program(*PRESSURE, FREQUENCY, area)
    t = time.process_time()
    if name.startswith("mu"):
        mat = dict(m["ballast"], friction=float(name[2:]))
        box = cb.build(b, mat, m["wall"], program, cycles=cycles_, seed=seed,
                       sleeper_width=sw)
        path = box.run(os.path.join(out, f"box_{seed}_{name}.h5"))
    else:
        r, = sand.vci_series(b, m["ballast"], m["wall"], None, program,
                             vci_levels=(float(name[3:]),),
                             output=os.path.join(out, f"box_{seed}_implicit.h5"),
                             cycles=cycles_, seed=seed, fouling="implicit",
                             test=dict(sleeper_width=sw))
        path = r["path"]
    return summary(path, time.process_time() - t)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--cycles", type=int, default=5)
    ap.add_argument("--conditions", nargs="+",
                    default=[f"mu{m:g}" for m in FRICTIONS] + [f"vci{VCI:g}"])
    ap.add_argument("--part", default="1/1")
    ap.add_argument("--out", default="validation_box-runs")
    ap.add_argument("--gather", metavar="DIR")
    a = ap.parse_args()
    if a.gather:
        return gather(a.gather)
    os.makedirs(a.out, exist_ok=True)
    k, n = (int(x) for x in a.part.split("/"))
    jobs = [(s, c) for s in a.seeds for c in a.conditions][k - 1::n]
    for seed, name in jobs:
        t = time.process_time()
        b = bed(seed, a.out)
        tb = time.process_time() - t
        r = run_condition(b, seed, name, a.cycles, a.out)
        r.update(seed=seed, condition=name, n_stones=int(b.n_particles),
                 porosity=float(b.porosity), porosity_slab=float(b.meta["porosity_slab"]),
                 bed_cpu_s=tb)
        with open(os.path.join(a.out, f"box_{seed}_{name}.json"), "w") as f:
            json.dump(r, f)
        print(f"seed {seed} {name}: {b.n_particles} stones, porosity {b.porosity:.3f}, "
              f"permanent {np.round(np.array(r['permanent']) * 1e3, 3)} mm, modulus "
              f"{np.round(np.array(r['modulus']) / 1e6, 1)} MPa, tracking max "
              f"{100 * max(r['tracking']):.2f} %, capped {r['capped']}, "
              f"{r['cpu_s']:.0f} CPU s", flush=True)


def gather(d):
    rs = [json.load(open(p)) for p in sorted(glob.glob(os.path.join(d, "box_*.json")))]
    by = {}
    for r in rs:
        by.setdefault(r["condition"], {})[r["seed"]] = r
    print(f"{len(rs)} runs; sleeper pressure {PRESSURE[0] / 1e3:g}-{PRESSURE[1] / 1e3:g} kPa "
          f"at {FREQUENCY:g} Hz; strain = settlement / bed depth")
    print("| condition | seed | stones | porosity | eps_p(1) [%] | eps_p(N) [%] | from first "
          "contact [mm] | M_r cycle 2 .. N [MPa] | tracking max [%] | capped | CPU s / cycle |")
    for c in sorted(by):
        for s, r in sorted(by[c].items()):
            H = r["bed_depth"]
            print(f"| {c} | {s} | {r['n_stones']} | {r['porosity']:.3f} | "
                  f"{100 * r['permanent'][0] / H:.3f} | {100 * r['permanent'][-1] / H:.3f} | "
                  f"{1e3 * r['settlement_total'][-1]:.2f} | "
                  + " ".join(f"{m / 1e6:.0f}" for m in r["modulus"][1:])
                  + f" | {100 * max(r['tracking']):.2f} | {r['capped']} | "
                  f"{r['cpu_s'] / len(r['permanent']):.1f} |")
    ctrl = by.get("mu0.7", {})

    def trend(title, a, b, key, fn, more):
        seeds = sorted(set(by.get(a, {})) & set(by.get(b, {})))
        if not seeds:
            return
        va = np.array([fn(by[a][s][key]) for s in seeds])
        vb = np.array([fn(by[b][s][key]) for s in seeds])
        ratio = vb / va
        holds = np.all(ratio > 1) if more else np.all(ratio < 1)
        print(f"{title}: {b} / {a} per seed {np.round(ratio, 3)} (mean {ratio.mean():.3f}, "
              f"min {ratio.min():.3f}, max {ratio.max():.3f}); holds on every seed: {holds}")

    last = lambda v: v[-1]                                       # noqa: E731
    mean_mod = lambda v: float(np.nanmean(v[1:]))                # noqa: E731
    mus = sorted((c for c in by if c.startswith("mu")), key=lambda c: float(c[2:]))
    if len(mus) >= 2:
        lo, hi = mus[0], mus[-1]
        trend("settlement from t0, friction", lo, hi, "permanent", last, False)
        trend("settlement from first contact, friction", lo, hi, "settlement_total", last,
              False)
        trend("modulus (mean of cycles 2..N), friction", lo, hi, "modulus", mean_mod, True)
        trend("modulus at N, friction", lo, hi, "modulus", last, True)
    trend("settlement from t0, fouling", "mu0.7", f"vci{VCI:g}", "permanent", last, True)
    trend("settlement from first contact, fouling", "mu0.7", f"vci{VCI:g}",
          "settlement_total", last, True)
    trend("modulus at N, fouling (lower expected)", "mu0.7", f"vci{VCI:g}", "modulus", last,
          False)
    if ctrl:
        rise = {s: r["modulus"][-1] / r["modulus"][1] for s, r in ctrl.items()}
        print("modulus with N (control): M_r(N) / M_r(2) per seed "
              + ", ".join(f"{s}: {v:.3f}" for s, v in sorted(rise.items()))
              + f"; holds on every seed: {all(v > 1 for v in rise.values())}")
        e = np.array([100 * r["permanent"][-1] / r["bed_depth"] for r in ctrl.values()])
        m = np.array([np.nanmean(r["modulus"][1:]) / 1e6 for r in ctrl.values()])
        print(f"control over {len(ctrl)} seeds: eps_p(N) {e.mean():.3f} % (min {e.min():.3f}, "
              f"max {e.max():.3f}); M_r {m.mean():.1f} MPa (min {m.min():.1f}, max "
              f"{m.max():.1f}); dt {ctrl[min(ctrl)]['dt']:.3g} s")


if __name__ == "__main__":
    main()
