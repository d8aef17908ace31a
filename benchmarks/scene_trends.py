"""Trend check of the cyclic box (ballast.md 3.3: higher friction -> less settlement; 4.2:
fouled -> more): settlement after N cycles for several friction values, averaged over beds
of several seeds. Prints a table; not a test (too slow for CI on 2 cores).

    PYTHONPATH=. python benchmarks/scene_trends.py [--seeds 3] [--cycles 6]
"""
import argparse

import numpy as np

from ballast.scenes import cyclic_box as cb
from ballast.scenes.regions import Box
from ballast.scenes.sand import implicit_friction
from ballast.scenes.specimen import generate

MAT = dict(density=2700.0, normal_stiffness=1e6, restitution=0.4, friction=0.6,
           rolling_friction=0.2)
WALL = dict(density=7800.0, normal_stiffness=1e6, restitution=0.4, friction=0.4)
PROGRAM = cb.SinusoidLoad(mean=1500.0, amplitude=1000.0, frequency=10.0)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--cycles", type=int, default=6)
    a = ap.parse_args()
    mus = {"mu 0.9": 0.9, "mu 0.6 (clean)": 0.6,
           "implicit VCI 40 (mu %.3f)" % implicit_friction(0.6, 40): implicit_friction(0.6, 40)}
    res = {k: [] for k in mus}
    for seed in range(1, a.seeds + 1):
        bed = generate(Box((0, 0, 0), (0.3, 0.2, 0.5)), MAT, WALL, bed_depth=0.15, cc=0.3,
                       seed=seed, cache=f"/tmp/trend_bed_{seed}.npz", restart=True)
        for k, mu in mus.items():
            box = cb.build(bed, dict(MAT, friction=mu), WALL, PROGRAM, cycles=a.cycles, seed=seed)
            path = f"/tmp/trend_{seed}_{mu:.3f}.h5"
            box.run(path)
            m = cb.cycle_metrics(path)
            s = m["settlement"]
            res[k].append((s[-1], s[-1] - s[0]))
            print(seed, k, "settlement %.3f mm, after cycle 1 %.3f mm" % (s[-1] * 1e3,
                  (s[-1] - s[0]) * 1e3), flush=True)
    print("\nmean over seeds [mm]: total, after cycle 1")
    for k, v in res.items():
        v = np.array(v) * 1e3
        print(f"{k:28s} {v[:, 0].mean():7.3f} +- {v[:, 0].std(ddof=1) / np.sqrt(len(v)):.3f}"
              f"   {v[:, 1].mean():7.3f} +- {v[:, 1].std(ddof=1) / np.sqrt(len(v)):.3f}")


if __name__ == "__main__":
    main()
