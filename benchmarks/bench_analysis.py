"""Benchmark: open a large run, compute the settlement curve and the bond-failure counts.

    python benchmarks/bench_analysis.py                      # 1,000 frames x 50,000 spheres
    python benchmarks/bench_analysis.py --frames 100 --spheres 50000 --keep run.h5

Phase 1 writes a run file with the real `ballast.RunWriter` (driven by the test suite's
`FakeSim` with a scripted cyclic sleeper: 10 history samples per frame, 40 per load cycle,
60,000 bonds with a bond table, of which 20,000 break during the run, no contacts recorded).
Phase 2 runs in a fresh process and measures, for each step, the wall time, the peak of
Python/numpy allocations during the step (tracemalloc), and the growth of the process's peak
resident set (ru_maxrss) since the imports, which includes a warm-up pass of all steps. The
claim checked: none of open / settlement curve / bond counts needs memory proportional to the
file (they read the history and events groups; the settlement's default bed depth reads one
frame), so the memory is printed next to the file size and the size of one frame.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def build(path, frames, spheres, bonds=60_000, broken=20_000):
    sys.path[:0] = [ROOT, os.path.join(ROOT, "tests")]
    import numpy as np
    from ballast.writer import RunWriter
    from fakesim import FakeSim

    every, hist = 40, 4          # steps per frame, per history sample; cycle = 160 steps
    dt, f = 1e-4, 1.0 / (160 * 1e-4)
    side = int(np.ceil(spheres ** (1 / 3)))
    idx = np.indices((side, side, side)).reshape(3, -1).T[:spheres]
    x0 = 0.04 * idx + 0.02

    def settle(t):
        return 2e-3 + 5e-4 * np.log1p(f * t) + 1e-4 * 0.5 * (1 - np.cos(2 * np.pi * f * t))

    def force(t):
        return 1e3 + 2e4 * 0.5 * (1 - np.cos(2 * np.pi * f * t))

    pos = lambda s, k: x0 - [0, 0, settle(k * dt)]                      # noqa: E731
    zeros = np.zeros((spheres, 3))
    br_step = np.sort(np.random.default_rng(1).integers(1, frames * every, broken))
    b = np.arange(bonds)
    sim = FakeSim(centers=x0, radii=0.02, n_walls=2, dt=dt, n_bonds=bonds,
                  bond_pairs=np.column_stack([b % spheres, (b + 1) % spheres]),
                  agglomerate=np.arange(spheres) // 10, script={
                      "position": pos, "velocity": lambda s, k: zeros,
                      "contacts": lambda s, k: {"i": np.zeros(0, int), "j": np.zeros(0, int)},
                      "wall_displacement": lambda s, k: [[0, 0, 0], [0, 0, -settle(k * dt)]],
                      "wall_force": lambda s, k: [[0, 0, -force(k * dt)], [0, 0, force(k * dt)]],
                      "wall_position": lambda s, k: [[0, 0, 0], [0, 0, 1 - settle(k * dt)]],
                      "bond_intact": lambda s, k: np.arange(bonds) >= np.searchsorted(
                          br_step, k, "right")})
    sim._spheres_at = _fast_spheres(sim)
    w = sim.add(RunWriter(path, every=every, history_every=hist, contacts=False,
                          checkpoint_every=0))
    done = 0
    from tqdm import tqdm
    for _ in tqdm(range(frames - 1), desc="writing frames", unit="frame"):
        sim.run(every)
        n = int(np.searchsorted(br_step, sim.step, "right"))
        if n > done:
            b = np.arange(done, n)
            w.add_events(br_step[b], br_step[b] * dt, b, b % 2, x0[b % spheres], 2e6, 1e6)
            done = n
    w.close()


def _fast_spheres(sim):
    """Skip FakeSim's random arrays (3 x N normals per step): the script gives them all."""
    from fakesim import FakeSpheres
    import numpy as np
    w0 = np.zeros((sim.n_spheres, 3))

    def spheres_at(step):
        return FakeSpheres(sim.script["position"](sim, step), sim.script["velocity"](sim, step),
                           w0, sim._radius, sim._material, None, sim._agglomerate)
    return spheres_at


def measure(path):
    sys.path[:0] = [ROOT]
    import tracemalloc
    import numpy as np    # noqa: F401  (imports before the baseline)
    import xarray         # noqa: F401
    import analysis
    from analysis import breakage, settlement
    small = path + ".warm.h5"
    out = {}
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss      # after imports
    # first-use costs (xarray loads dask on its first array operation) outside the timings:
    # one full pass on the same file first
    warm = analysis.open_run(path)
    settlement.settlement_fit(settlement.cycles(warm, wall="lid"))
    breakage.bond_failures(warm), breakage.failures_by_mode(warm)
    breakage.failures_by_agglomerate(warm)
    warm.close()
    del warm
    tracemalloc.start()
    steps = [("open_run", lambda: analysis.open_run(path)),
             ("settlement curve (cycles + S = a + b ln N fit)",
              lambda: settlement.settlement_fit(settlement.cycles(run, wall="lid"))),
             ("bond counts (over time + by mode + per agglomerate)",
              lambda: (breakage.bond_failures(run), breakage.failures_by_mode(run),
                       breakage.failures_by_agglomerate(run)))]
    run = None
    for name, fn in steps:
        tracemalloc.reset_peak()
        t0 = time.perf_counter()
        res = fn()
        el = time.perf_counter() - t0
        peak = tracemalloc.get_traced_memory()[1]
        if run is None:
            run = res
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        out[name] = {"seconds": el, "tracemalloc_peak_MiB": peak / 2**20,
                     "peak_rss_growth_MiB": (rss - base) / 1024}
    c = settlement.cycles(run, wall="lid")
    out["result"] = {"cycles": int(c.sizes["cycle"]),
                     "b_mm": 1e3 * float(settlement.settlement_fit(c)["b"]),
                     "broken": int(breakage.failures_by_mode(run).sum()),
                     "frames": int(run.sizes["frame"]), "spheres": int(run.sizes["sphere"])}
    if os.path.exists(small):
        os.remove(small)
    print(json.dumps(out))


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=1000)
    p.add_argument("--spheres", type=int, default=50_000)
    p.add_argument("--keep", help="write the run here and keep it (else a temporary file)")
    p.add_argument("--measure", help=argparse.SUPPRESS)
    a = p.parse_args()
    if a.measure:
        return measure(a.measure)
    path = a.keep or os.path.join(tempfile.mkdtemp(), "bench.h5")
    if not os.path.exists(path):
        t0 = time.perf_counter()
        build(path, a.frames, a.spheres)
        print(f"wrote {path}: {a.frames} frames x {a.spheres} spheres in "
              f"{time.perf_counter() - t0:.1f} s", file=sys.stderr)
    size = os.path.getsize(path)
    env = dict(os.environ, PYTHONPATH=ROOT)
    r = subprocess.run([sys.executable, __file__, "--measure", path], env=env,
                       capture_output=True, text=True)
    if r.returncode:
        sys.exit(r.stderr)
    res = json.loads(r.stdout.strip().splitlines()[-1])
    frame = a.spheres * 3 * 8 * 3
    print(f"run file {size / 2**20:.1f} MiB, {res['result']['frames']} frames x "
          f"{res['result']['spheres']} spheres; one frame's sphere arrays "
          f"{frame / 2**20:.1f} MiB (uncompressed)")
    for name, v in res.items():
        if name == "result":
            continue
        print(f"  {name:52s} {v['seconds']:8.3f} s   peak RSS since imports +{v['peak_rss_growth_MiB']:6.1f} "
              f"MiB   step's allocations peak {v['tracemalloc_peak_MiB']:7.2f} MiB")
    print(f"  result: {res['result']}")
    if not a.keep:
        os.remove(path)


if __name__ == "__main__":
    main()
