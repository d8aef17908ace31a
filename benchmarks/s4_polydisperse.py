"""S4 "polydisperse bed" benchmark: a settled ballast bed with sand at size ratio 10 in its voids.

What is measured
----------------
The scene: about 500 stones (``--small``: 100), diameters uniform in 30-50 mm (d50 40 mm),
rho = 2600 kg/m3, placed on a jittered lattice in a square box of five analytic planes and
settled under gravity with local damping (0.5 s, ours, untimed); then sand spheres of diameter
d50/10 = 4 mm fill the lowest voids on a cubic lattice (spacing (1 - 1e-6) d: every sand sphere
touches its neighbours and the stones it meets), as many as foul the bed to VCI = 25 % (`ballast.scenes.sand.fouling_mass` with the
bed's porosity, e_f = 0.7: 25 % of the void volume, in the sand's bulk volume), about 50,000
spheres in all (``--small``: about 10,000). Contact law as in S1 (linear, kn = 1e5 N/m for every
body, kt/kn = 2/7, mu = 0.5, e = 0.5, no rolling friction), dt from the rule, skin 10 % of the
sand diameter. The lattice slumps into the voids during the run, so contacts open, close and
the lists are rebuilt (builds per block are reported). Besides the blocks, the cost of one
``--vibrate`` moves the floor as the sand scene's rain does
(`rain_sand`'s default vibration, 1 mm at 30 Hz) during the timed blocks: the lists are then
rebuilt as often as in that scene, and the blocks show what the grid costs there (use blocks of
a few thousand steps: a build comes every few hundred). Besides the blocks, the cost of one
neighbour build is timed on its own for each configuration (a step with a forced rebuild less
a step without, median of ``--builds`` pairs): the grid's share, whatever the build frequency.

Each configuration -- grid (multi-level, the default, or ``grid_levels=1``: the one-level grid
sized by the largest sphere, as before) x threads (1, 2) -- is a `Simulation` of the same
warmed state (one untimed warm-up of ``--warm`` steps, then every configuration starts from its
positions and velocities). The timed blocks are interleaved: block k of every configuration
runs before block k + 1 of any, and since the results do not depend on the grid or the thread
count (bitwise; tests/test_neighbor_multilevel.py), every configuration integrates the very
same trajectory: the ratios compare equal work at equal moments of a shared, noisy machine.
S1 (the dense monodisperse settle of benchmarks/s1_settle.py, its packing and law) at the same
sphere count (50k; ``--small``: 10k) runs in the same interleaved loop, so "S4 / S1" is a ratio
from one invocation too. The median block is reported; ``cpu/wall`` well below the thread count
means the run lost its core to another tenant; the per-CPU-second rate (CPU time of the
process over the thread count) is the steadier figure there.

LAMMPS (``lmp``) with ``neighbor ... multi`` would run beside it if installed; it is not on the
development machine, so the script says so and skips it (the deck is not written: with no
``lmp`` to check it against, an untested deck would be a number nobody could trust).

Usage
-----
    python benchmarks/s4_polydisperse.py            # ~50k spheres, 3 blocks of 200 steps
    python benchmarks/s4_polydisperse.py --small    # ~10k spheres, 3 blocks of 400 steps
Options: --threads 1,2  --blocks K  --steps N  --warm N  --no-one-level  --no-s1  --json OUT
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import statistics
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.dirname(HERE))   # this checkout's ballast, not an installed one

RHO, KN, MU, E_REST, G = 2600.0, 1.0e5, 0.5, 0.5, 9.81
D_LO, D_HI, SIZE_RATIO, VCI, E_F = 0.03, 0.05, 10.0, 25.0, 0.7


def material():
    return dict(density=RHO, normal_stiffness=KN, friction=MU, stiffness_ratio=2.0 / 7.0,
                damping_ratio=0.0, rolling_friction=0.0, restitution=E_REST)


def rain_vibration():
    """The floor vibration of the sand scene's rain (`ballast.scenes.sand.rain_sand`'s
    default): (amplitude [m], frequency [Hz])."""
    import inspect
    from ballast.scenes.sand import rain_sand
    return inspect.signature(rain_sand).parameters["vibration"].default


def box_scene(L, skin, vibrate=False):
    import ballast
    sc = ballast.Scene(gravity=(0.0, 0.0, -G), contact_law="linear", skin=skin)
    sc.add_material("stone", **material())
    amp, freq = rain_vibration()
    for name, p, nrm in (("floor", (0, 0, 0), (0, 0, 1)), ("x0", (0, 0, 0), (1, 0, 0)),
                         ("x1", (L, 0, 0), (-1, 0, 0)), ("y0", (0, 0, 0), (0, 1, 0)),
                         ("y1", (0, L, 0), (0, -1, 0))):
        motion = ballast.scene.Sinusoid((0, 0, amp), freq) if vibrate and name == "floor" \
            else None
        sc.add_plane(point=p, normal=nrm, material="stone", name=name, motion=motion)
    return sc


def settled_bed(n_stones, seed=1):
    """Stones placed at concentration 0.35 on a jittered lattice and settled (ours, damped)."""
    import ballast
    from ballast.scenes.regions import Box
    from ballast.scenes.specimen import place
    rng = np.random.default_rng(seed)
    d = rng.uniform(D_LO, D_HI, n_stones)
    # footprint for a bed about as deep as wide once settled (solid fraction ~0.6)
    L = (np.sum(math.pi / 6 * d ** 3) / 0.6) ** (1 / 3)
    x = place(Box((0, 0, 0), (L, L, 3 * L)), d, 0.35, rng, pattern=1)
    sc = box_scene(L, skin=0.1 * D_LO)
    sc.add_spheres(x, 0.5 * d, "stone")
    sim = ballast.Simulation(sc, local_damping=0.1, progress=False)
    sim.run(time=1.0)
    return np.array(sim.spheres.position), 0.5 * d, L


def sand_in_voids(xs, rs, L, ds, n_want):
    """Sand centres on a cubic lattice of spacing (1 - 1e-6) ds in the lowest voids of the bed:
    each sphere touches its lattice neighbours and the stones it meets (overlap 1e-6 ds, about
    the sand's own weight over kn), so the sand starts as a packed, contact-rich fill, not a
    cloud."""
    a = (1 - 1e-6) * ds
    top = float(np.max(xs[:, 2] + rs))
    g = np.arange(0.5 * a, L - 0.5 * a, a)
    gz = np.arange(0.5 * a, top, a)
    free = np.ones((len(g), len(g), len(gz)), dtype=bool)
    for c, r in zip(xs, rs):
        reach = r + 0.5 * ds - 1e-6 * ds
        sl = [slice(max(0, int((c[k] - reach - 0.5 * a) // a)),
                    int((c[k] + reach - 0.5 * a) // a) + 2) for k in range(3)]
        X, Y, Z = np.meshgrid(g[sl[0]], g[sl[1]], gz[sl[2]], indexing="ij")
        hit = (X - c[0]) ** 2 + (Y - c[1]) ** 2 + (Z - c[2]) ** 2 < reach ** 2
        free[sl[0], sl[1], sl[2]] &= ~hit
    i, j, k = np.nonzero(free)
    pts = np.column_stack([g[i], g[j], gz[k]])
    pts = pts[np.argsort(pts[:, 2], kind="stable")]
    if len(pts) < n_want:
        raise SystemExit(f"only {len(pts)} lattice sites in the voids for {n_want} sand spheres")
    return pts[:n_want]


def s4_state(n_stones):
    """Stones and sand (positions, radii, box side, counts, porosity)."""
    from ballast.scenes.sand import fouling_mass
    from ballast.scenes.specimen import porosity_in_box
    xs, rs, L = settled_bed(n_stones)
    top = float(np.max(xs[:, 2]))
    d50 = float(np.median(2 * rs))
    # bulk porosity one d50 away from the walls, floor and top (specimen.py's definition)
    n_b = porosity_in_box(xs, rs, (d50, d50, d50), (L - d50, L - d50, top - d50))
    e_b = n_b / (1 - n_b)
    m_b = float(np.sum(RHO * 4 / 3 * math.pi * rs ** 3))
    ds = d50 / SIZE_RATIO
    m_f = fouling_mass(VCI, E_F, e_b, RHO / 1000, RHO / 1000, m_b)
    ns = int(round(m_f / (RHO * math.pi / 6 * ds ** 3)))
    x_sand = sand_in_voids(xs, rs, L, ds, ns)
    x = np.vstack([xs, x_sand])
    r = np.concatenate([rs, np.full(ns, 0.5 * ds)])
    return dict(x=x, r=r, L=L, n_stones=len(rs), n_sand=ns, porosity=n_b, ds=ds, d50=d50)


def s4_sim(st, x, v, threads, levels, vibrate=False):
    import ballast
    sc = box_scene(st["L"], skin=0.1 * st["ds"], vibrate=vibrate)
    sc.add_spheres(x, st["r"], "stone", velocities=v)
    return ballast.Simulation(sc, threads=threads, grid_levels=levels, progress=False)


def coordination(sim):
    c = sim.contacts()
    return 2.0 * int((c["j"] >= 0).sum()) / sim.n_spheres


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--small", action="store_true", help="100 stones, ~10k spheres")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--blocks", type=int, default=3)
    ap.add_argument("--steps", type=int, default=None, help="steps per block")
    ap.add_argument("--warm", type=int, default=300, help="untimed warm-up steps")
    ap.add_argument("--builds", type=int, default=5, help="timed forced rebuilds")
    ap.add_argument("--no-one-level", action="store_true", help="skip the one-level grid")
    ap.add_argument("--no-s1", action="store_true", help="skip S1 at the same sphere count")
    ap.add_argument("--vibrate", action="store_true",
                    help="timed blocks with the floor vibrating as in the sand scene's rain")
    ap.add_argument("--json", metavar="OUT")
    args = ap.parse_args(argv)
    import ballast
    from s1_settle import PEERS, SIZES, build_sim, load_packing, loadavg
    threads = [int(t) for t in args.threads.split(",")]
    steps = args.steps or (400 if args.small else 200)
    t0 = time.perf_counter()
    st = s4_state(100 if args.small else 500)
    n = len(st["r"])
    print(f"S4 polydisperse: {st['n_stones']} stones d {D_LO * 1e3:.0f}-{D_HI * 1e3:.0f} mm "
          f"(bed porosity {st['porosity']:.3f}) + {st['n_sand']} sand d {st['ds'] * 1e3:.2f} mm "
          f"(size ratio {SIZE_RATIO:g}, VCI {VCI:g} %) = {n} spheres; built in "
          f"{time.perf_counter() - t0:.1f} s; ballast {os.path.dirname(ballast.__file__)}; "
          f"load {loadavg()}", flush=True)
    if shutil.which("lmp") is None:
        print("LAMMPS: `lmp` is not installed on this machine: the side-by-side run with "
              "`neighbor ... multi` is skipped", flush=True)
    else:
        print("LAMMPS: `lmp` found, but this script has no S4 deck yet (see its docstring): "
              "skipped", flush=True)
    # one warm-up, shared by every configuration
    t0 = time.perf_counter()
    warm = s4_sim(st, st["x"], None, max(threads), 0)
    warm.run(steps=args.warm)
    x0, v0 = np.array(warm.spheres.position), np.array(warm.spheres.velocity)
    print(f"warm-up {args.warm} steps in {time.perf_counter() - t0:.1f} s, dt = {warm.dt:.3g} s, "
          f"{warm._core.grid_levels} grid levels", flush=True)
    del warm
    configs = {}
    for t in threads:
        configs[("S4", "multi-level", t)] = s4_sim(st, x0, v0, t, 0, args.vibrate)
        if not args.no_one_level:
            configs[("S4", "one-level", t)] = s4_sim(st, x0, v0, t, 1, args.vibrate)
    s1n = 10000 if args.small else 50000
    if not args.no_s1:
        xp = load_packing(PEERS, s1n)
        for t in threads:
            sim = build_sim(xp, SIZES[s1n][1], t)
            sim.run(steps=200)   # untimed: the contact history is rebuilt
            configs[("S1", "multi-level", t)] = sim
    blocks = {k: [] for k in configs}
    builds = {k: [] for k in configs}
    for b in range(args.builds):
        for key, sim in configs.items():
            # CPU time: on a shared machine it counts this process's work only
            w0 = time.process_time()
            sim.run(steps=1)
            w1 = time.process_time()
            sim._core.request_build()
            sim.run(steps=1)
            builds[key].append((time.process_time() - w1) - (w1 - w0))
    for b in range(args.blocks):
        for key, sim in configs.items():
            nb0 = sim.neighbour_builds
            c0, w0 = time.process_time(), time.perf_counter()
            sim.run(steps=steps)
            w, c = time.perf_counter() - w0, time.process_time() - c0
            blocks[key].append(dict(wall=w, cpu=c, builds=sim.neighbour_builds - nb0))
            print(f"  block {b}: {key[0]} {key[1]:11s} {key[2]} thr: {w:.3f} s, cpu/wall "
                  f"{c / w:.2f}, {sim.neighbour_builds - nb0} builds, load {loadavg()}",
                  flush=True)
    # the configurations integrate one trajectory (bitwise): check it, it is the premise
    s4 = [s for k, s in configs.items() if k[0] == "S4"]
    same = all(np.array_equal(s.spheres.position, s4[0].spheres.position) for s in s4)
    rows = []
    for key, bl in blocks.items():
        sim = configs[key]
        w = statistics.median(x["wall"] for x in bl)
        rows.append(dict(scene=key[0], grid=key[1], threads=key[2], n=sim.n_spheres,
                         wall=w, rate=sim.n_spheres * steps / w,
                         cpu_rate=sim.n_spheres * steps * key[2] /
                         statistics.median(x["cpu"] for x in bl),
                         cpu_wall=statistics.median(x["cpu"] / x["wall"] for x in bl),
                         builds=statistics.mean(x["builds"] for x in bl),
                         levels=sim._core.grid_levels, coord=coordination(sim),
                         build=statistics.median(builds[key]) if builds[key] else float("nan")))
    rate = {(r["scene"], r["grid"], r["threads"]): r["rate"] for r in rows}
    print()
    print(f"S4 ({n} spheres, size ratio {SIZE_RATIO:g}) and S1 ({s1n}), {args.blocks} "
          f"interleaved blocks x {steps} steps, median block; S4 configurations bitwise "
          f"identical: {same}")
    print("| scene | grid | threads | N | levels | wall/block | particle-steps/s | "
          "multi/one-level | S4/S1 | speed-up vs 1 thread | cpu/wall | builds/block | "
          "coordination | one build (CPU) | one-level/multi build | particle-steps per thread "
          "CPU-s | multi/one-level (CPU) |")
    print("|" + "---|" * 17)
    bt = {(r["scene"], r["grid"], r["threads"]): r["build"] for r in rows}
    crate = {(r["scene"], r["grid"], r["threads"]): r["cpu_rate"] for r in rows}
    for r in rows:
        k1 = (r["scene"], "one-level", r["threads"])
        s1 = ("S1", "multi-level", r["threads"])
        t1 = (r["scene"], r["grid"], threads[0])
        ml = rate[(r["scene"], "multi-level", r["threads"])] / rate[k1] \
            if r["grid"] == "multi-level" and k1 in rate else None
        vs1 = r["rate"] / rate[s1] if r["scene"] == "S4" and s1 in rate else None
        f = lambda v, fmt: "-" if v is None else fmt % v  # noqa: E731
        bl = bt[k1] / r["build"] if r["grid"] == "multi-level" and k1 in bt else None
        mlc = crate[(r["scene"], "multi-level", r["threads"])] / crate[k1] \
            if r["grid"] == "multi-level" and k1 in crate else None
        print(f"| {r['scene']} | {r['grid']} | {r['threads']} | {r['n']:,} | {r['levels']} | "
              f"{r['wall']:.3f} s | {r['rate']:.3g} | {f(ml, '%.2f')} | {f(vs1, '%.2f')} | "
              f"{f(r['rate'] / rate[t1], '%.2fx')} | {r['cpu_wall']:.2f} | "
              f"{r['builds']:.1f} | {r['coord']:.2f} | {r['build'] * 1e3:.1f} ms | "
              f"{f(bl, '%.1f')} | {r['cpu_rate']:.3g} | {f(mlc, '%.2f')} |")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(dict(argv=sys.argv, rows=rows, blocks={"/".join(map(str, k)): v
                                                             for k, v in blocks.items()},
                           same_trajectory=same, n_stones=st["n_stones"], n_sand=st["n_sand"],
                           porosity=st["porosity"]), fh, indent=1)
        print(f"saved {args.json}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
