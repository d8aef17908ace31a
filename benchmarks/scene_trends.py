"""Trend check of the cyclic box, the numbers behind docs/scenes.md "Measured trends" and the
margins of tests/test_scenes_trends.py. Not a test (minutes of CPU): prints tables.

These are the soft single-sphere beds of the tests (kn = 1e6 N/m, loose); the same trends on
the calibrated, compacted bed (Hertz at E 30 GPa, 8-sphere clumps) are measured by
benchmarks/validation_box.py.

* friction (ballast.md 3.3: higher friction -> less settlement): the same clean bed of each
  seed, its friction set to each ``--mu`` for the test, 0.5-2.5 kN at 10 Hz;
* fouling (ballast.md 4.2: fouled -> more settlement): `ballast.scenes.sand.vci_series` on the
  same clean bed of each seed at each ``--vci`` (coarse-grained sand, size ratio 3, the sand
  left on the surface swept off; VCI 0 is vibrated as the fouled beds are), the same load,
  for each sand of ``--sand-friction`` (0: the lubricating fines of tests/test_scenes_trends.py,
  no rolling resistance; otherwise rolling friction 0.2); ``--hold`` fixes the stones while
  the sand goes in (the same skeleton; VCI 0 is then the bed itself);
* implicit fouling (``--part implicit``): `vci_series(..., fouling="implicit")` at each
  ``--vci`` on the same clean bed of each seed (no sand; ballast friction and rolling friction
  lowered with VCI, `sand.implicit_material`; ``--sliding-only`` keeps the rolling friction).

Settlement is printed both from first contact ("total": seating under L(0) included) and
from the seated sleeper at t0 (lab practice); the tests use the first (why: docs/scenes.md).

    PYTHONPATH=. python benchmarks/scene_trends.py [--seeds 1 2 3] [--cycles 2]
        [--part friction fouling] [--mu 0.2 0.8] [--vci 0 25] [--sand-friction 0 0.5]
        [--hold] [--sliding-only]
    PYTHONPATH=. python benchmarks/scene_trends.py --seeds 1 2 3 4 5 --part implicit \
        --vci 0 25 40
"""
import argparse
import os
import tempfile
import time

import numpy as np

from analysis.settlement import cycles
from ballast.scenes import cyclic_box as cb
from ballast.scenes import sand
from ballast.scenes.regions import Box
from ballast.scenes.specimen import generate


def metrics(path):
    """The settlement of a run per cycle [m] by `analysis.settlement.cycles` (the one
    definition): ``settlement`` from t0, ``settlement_total`` from first contact,
    ``seating``, ``sand_on_top``."""
    c = cycles(path)
    return dict(settlement=c["permanent"].values, settlement_total=c["settlement_total"].values,
                seating=float(c["seating"]), sand_on_top=c.attrs["sand_on_top"])


def with_ratios(rs):
    """`vci_series` results with their `metrics` and ``ratio_total`` (final settlement from
    first contact over the VCI-0 level's)."""
    for r in rs:
        r.update(metrics(r["path"]))
    clean = [r for r in rs if r["vci_target"] == 0]
    for r in rs:
        r["ratio_total"] = (float(r["settlement_total"][-1] / clean[0]["settlement_total"][-1])
                            if clean else float("nan"))
    return rs

# the beds and load of tests/test_scenes_cyclic.py and tests/test_scenes_trends.py
MAT = dict(density=2700.0, normal_stiffness=1e6, restitution=0.4, friction=0.6,
           rolling_friction=0.2)
WALL = dict(density=7800.0, normal_stiffness=1e6, restitution=0.4, friction=0.4)
SAND = dict(density=2650.0, normal_stiffness=1e6, restitution=0.4, friction=0.5,
            rolling_friction=0.2)
PROGRAM = cb.SinusoidLoad(mean=1500.0, amplitude=1000.0, frequency=10.0)
RAIN = dict(size_ratio=3.0, vibrate_time=0.2, sweep=True)


def sand_material(mu):
    """The sand of the tests with friction ``mu``; mu 0: lubricating fines, no rolling resistance."""
    return dict(SAND, friction=mu, rolling_friction=0.0 if mu == 0 else 0.2)


def bed(seed, cache_dir):
    return generate(Box((0, 0, 0), (0.3, 0.2, 0.5)), MAT, WALL, bed_depth=0.15, cc=0.3,
                    seed=seed, cache=os.path.join(cache_dir, f"trend_bed_{seed}.npz"),
                    restart=True)


def table(title, res):
    print(f"\n{title}: mean over seeds (+- standard error) [mm]; ratio to the first row")
    keys = list(res)
    ref = np.mean([v[0] for v in res[keys[0]]])
    ref0 = np.mean([v[1] for v in res[keys[0]]])
    for k in keys:
        v = np.array(res[k]) * 1e3
        se = v.std(axis=0, ddof=1) / np.sqrt(len(v)) if len(v) > 1 else np.zeros(2)
        print(f"  {k:>10s}  total {v[:, 0].mean():6.2f} +- {se[0]:5.2f} (x{v[:, 0].mean() / ref / 1e3:4.2f})"
              f"   from t0 {v[:, 1].mean():6.2f} +- {se[1]:5.2f} (x{v[:, 1].mean() / ref0 / 1e3:4.2f})"
              f"   per seed total {np.round(v[:, 0], 1)}  from t0 {np.round(v[:, 1], 2)}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--cycles", type=int, default=2)
    ap.add_argument("--part", nargs="+", default=["friction", "fouling"])
    ap.add_argument("--mu", type=float, nargs="+", default=[0.2, 0.4, 0.6, 0.8])
    ap.add_argument("--vci", type=float, nargs="+", default=[0.0, 25.0])
    ap.add_argument("--sand-friction", type=float, nargs="+", default=[0.0, 0.5])
    ap.add_argument("--hold", action="store_true")
    ap.add_argument("--sliding-only", action="store_true")
    ap.add_argument("--dir", default=tempfile.gettempdir())
    a = ap.parse_args()
    fric = {f"mu {m:g}": [] for m in a.mu}
    foul = {mu: {f"VCI {v:g}": [] for v in a.vci} for mu in a.sand_friction}
    impl = {f"VCI {v:g}": [] for v in a.vci}
    for seed in a.seeds:
        b = bed(seed, a.dir)
        if "friction" in a.part:
            for mu in a.mu:
                t = time.perf_counter()
                box = cb.build(b, dict(MAT, friction=mu), WALL, PROGRAM, cycles=a.cycles,
                               seed=seed)
                path = os.path.join(a.dir, f"trend_{seed}_mu{mu:g}.h5")
                box.run(path)
                m = metrics(path)
                fric[f"mu {mu:g}"].append((m["settlement_total"][-1], m["settlement"][-1]))
                print(f"seed {seed} ({b.n} stones) mu {mu:g}: seating {m['seating'] * 1e3:.2f}"
                      f" mm, per cycle from t0 {np.round(m['settlement'] * 1e3, 2)} mm "
                      f"[{time.perf_counter() - t:.0f} s]", flush=True)
        if "fouling" in a.part:
            for mu in a.sand_friction:
                t = time.process_time()
                rs = sand.vci_series(b, MAT, WALL, sand_material(mu), PROGRAM, vci_levels=a.vci,
                                     output=os.path.join(a.dir, f"trend_{seed}_s{mu:g}.h5"),
                                     cycles=a.cycles, seed=seed,
                                     sand=dict(RAIN, hold_stones=a.hold))
                rs = with_ratios(rs)
                for r in rs:
                    foul[mu][f"VCI {r['vci_target']:g}"].append((r["settlement_total"][-1],
                                                                 r["settlement"][-1]))
                    print(f"seed {seed} sand mu {mu:g} VCI {r['vci_target']:g}: "
                          f"{r['vci']:.1f} % in the bed, FI {r['fi']:.1f} % ({r['fi_class']}), "
                          f"{r['n_sand']} sand, sand on top {r['sand_on_top'] * 1e3:.2f} mm, "
                          f"seating {r['seating'] * 1e3:.2f} mm, per cycle from first contact "
                          f"{np.round(r['settlement_total'] * 1e3, 2)} mm, ratio "
                          f"{r['ratio_total']:.2f}", flush=True)
                print(f"  [{time.process_time() - t:.1f} s CPU]")
        if "implicit" in a.part:
            t = time.process_time()
            rs = sand.vci_series(b, MAT, WALL, None, PROGRAM, vci_levels=a.vci,
                                 output=os.path.join(a.dir, f"trend_{seed}_implicit.h5"),
                                 cycles=a.cycles, seed=seed, fouling="implicit",
                                 sand=dict(rolling=not a.sliding_only))
            rs = with_ratios(rs)
            for r in rs:
                impl[f"VCI {r['vci_target']:g}"].append((r["settlement_total"][-1],
                                                        r["settlement"][-1]))
                print(f"seed {seed} implicit VCI {r['vci_target']:g}: mu {r['friction']:.3f}, "
                      f"mu_r {r['rolling_friction']:.3f}, FI {r['fi']:.1f} % "
                      f"({r['fi_class']}), seating {r['seating'] * 1e3:.2f} mm, per cycle "
                      f"from first contact {np.round(r['settlement_total'] * 1e3, 2)} mm, "
                      f"ratio {r['ratio_total']:.3f}", flush=True)
            print(f"  [{time.process_time() - t:.1f} s CPU]")
    print(f"\n{len(a.seeds)} seeds, {a.cycles} cycles of {PROGRAM.minimum:g}-{PROGRAM.maximum:g}"
          f" N at {PROGRAM.frequency:g} Hz")
    if "friction" in a.part:
        table("friction", fric)
    if "fouling" in a.part:
        for mu in a.sand_friction:
            table(f"fouling (coarse-grained sand, size ratio 3, sand mu {mu:g}"
                  f"{', stones held' if a.hold else ''})", foul[mu])
    if "implicit" in a.part:
        table("implicit fouling (friction" + ("" if a.sliding_only else " and rolling friction")
              + " lowered with VCI)", impl)


if __name__ == "__main__":
    main()
