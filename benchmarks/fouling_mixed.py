"""Fouling in the skeleton from the start: the stones of a clean test bed deposited together
with coarse-grained sand (sand between the stones, as Chi et al. 2024 find the coordination
number between ballast falling with sand content, ballast.md 4.2), against the same stones
deposited alone, the same placement, seed and load. An exploration behind docs/scenes.md
"Measured trends" (fouling), not a test and not a scene builder: the result scatters across
seeds with the sign changing, so tests/test_scenes_trends.py asserts the implicit model.

Both beds: the stones of `scene_trends.bed(seed)` (its struck-off set, so the same count),
placed by random addition at cc 0.3 (the same rng: the same stone positions), sand spheres of
d50 / ``--size-ratio`` added in the gaps of that region (a second rng), deposited with local
damping 0.3 for 1.5 damped fall times plus 2 x 0.3 s, no strike-off (it would remove stones
from the thicker fouled bed); then the cyclic test of scene_trends, settlement from first
contact (both measures printed).

    PYTHONPATH=. python benchmarks/fouling_mixed.py [--seeds 1 2 3 4] [--vci 25]
        [--sand-friction 0 0.5] [--cycles 4]
"""
import argparse
import math
import os
import tempfile
import time

import numpy as np
from scipy.spatial import cKDTree

import ballast
from ballast.scenes import cyclic_box as cb
from ballast.scenes import sand
from ballast.scenes.specimen import Specimen, build_scene, place, stable_dt

from scene_trends import MAT, PROGRAM, WALL, bed, metrics, sand_material


def deposit(region, rb, n_sand, ds, smat, seed, cc=0.3, damping=0.3):
    """Stones of radii ``rb`` [m] and ``n_sand`` sand spheres of diameter ``ds`` [m] placed
    together and deposited; returns centres, radii, is_sand."""
    rng = np.random.default_rng(seed)
    lo, _ = region.bounds
    xb = place(region, 2 * rb, cc, rng, pattern=0)
    ztop = float((xb[:, 2] + rb).max())
    reg = region.with_top(ztop)
    tree = cKDTree(xb)
    srng = np.random.default_rng(seed + 1000)      # the stones' draws stay those of the clean bed
    xs = []
    while len(xs) < n_sand:
        p = reg.sample(srng, ds / 2, 1)[0]
        nb = tree.query_ball_point(p, rb.max() + ds / 2)
        if nb and np.any(np.linalg.norm(xb[nb] - p, axis=1) < rb[nb] + ds / 2):
            continue
        if xs and np.any(np.linalg.norm(np.array(xs) - p, axis=1) < ds):
            continue
        xs.append(p)
    xs = np.array(xs).reshape(-1, 3)
    sc = build_scene(reg, MAT, WALL)
    sc.add_material("sand", **smat)
    sc.add_spheres(xb, rb, "ballast")
    if len(xs):
        sc.add_spheres(xs, np.full(len(xs), ds / 2), "sand")
    sim = ballast.Simulation(sc, seed=seed, dt=stable_dt(None, sc, 0.2), local_damping=damping)
    g_eff = 9.81 * (1 - damping)
    settle = 3 * math.sqrt(2 * float(np.median(2 * rb)) / g_eff)
    sim.run(time=1.5 * math.sqrt(2 * (ztop - lo[2]) / g_eff) + 2 * settle)
    x, r = np.array(sim.spheres.position), np.array(sim.spheres.radius)
    return x, r, np.arange(len(r)) >= len(rb)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4])
    ap.add_argument("--vci", type=float, default=25.0)
    ap.add_argument("--size-ratio", type=float, default=3.0)
    ap.add_argument("--sand-friction", type=float, nargs="+", default=[0.0, 0.5])
    ap.add_argument("--cycles", type=int, default=4)
    ap.add_argument("--dir", default=tempfile.gettempdir())
    a = ap.parse_args()
    for seed in a.seeds:
        b = bed(seed, a.dir)
        e_b = b.porosity / (1 - b.porosity)
        m_b = float(np.sum(MAT["density"] * 4 / 3 * math.pi * b.radii ** 3))
        ds = b.d50 / a.size_ratio
        res = {}
        for mu in [None] + list(a.sand_friction):
            smat = sand_material(0.5 if mu is None else mu)
            m_f = sand.fouling_mass(a.vci, 0.7, e_b, MAT["density"] / 1000, 2.65, m_b)
            ns = 0 if mu is None else int(round(m_f / (smat["density"] * math.pi / 6 * ds ** 3)))
            t = time.process_time()
            x, r, s = deposit(b.region, b.radii, ns, ds, smat, seed)
            sp = Specimen(x, r, b.region, b.bed_depth, b.porosity, {}, is_sand=s if ns else None)
            top = Specimen(x[~s], r[~s], b.region, b.bed_depth, 0.0).top_height()
            box = cb.build(sp, MAT, WALL, PROGRAM, cycles=a.cycles, seed=seed,
                           sand_material=smat)
            name = "clean" if mu is None else f"sand mu {mu:g}"
            path = os.path.join(a.dir, f"mixed_{seed}_{name.replace(' ', '')}.h5")
            box.run(path)
            m = metrics(path)
            res[name] = m["settlement_total"]
            print(f"seed {seed} {name}: {ns} sand, stone surface {top * 1e3:.1f} mm, sand on top "
                  f"{m['sand_on_top'] * 1e3:.2f} mm, seating {m['seating'] * 1e3:.2f} "
                  f"mm, per cycle from first contact {np.round(m['settlement_total'] * 1e3, 2)}"
                  f" mm, from t0 {np.round(m['settlement'] * 1e3, 2)} mm "
                  f"[{time.process_time() - t:.1f} s CPU]", flush=True)
        for k, v in res.items():
            if k != "clean":
                print(f"seed {seed} {k} / clean per cycle: {np.round(v / res['clean'], 3)}")


if __name__ == "__main__":
    main()
