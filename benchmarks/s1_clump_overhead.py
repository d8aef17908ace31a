"""Does a sphere-only scene pay for the clump machinery? S1 10k settled bed, ours before/after.

Runs the S1 10k packing (peers/data/settled_10k.xyz.gz, linear law kn = 1e5 N/m, e = 0.5,
mu = 0.5, dt = 5e-6 s, skin 1 mm, open box of 5 planes) with the package found first on
PYTHONPATH, 1 thread, 300 warm-up + 3 x 1000 timed steps; prints the median sphere-steps/s.
Run it alternately for two trees in one session and compare the ratio, e.g.
    for t in /work/main /work/wt-clumps /work/main /work/wt-clumps; do
        PYTHONPATH=$t OMP_NUM_THREADS=1 python benchmarks/s1_clump_overhead.py; done
"""
import gzip
import statistics
import sys
import time

import numpy as np

import ballast

path = sys.argv[1] if len(sys.argv) > 1 else "/work/shared/peers/data/settled_10k.xyz.gz"
with gzip.open(path, "rt") as f:
    a = np.loadtxt(f)
x = a[:, :3]
sc = ballast.Scene(gravity=(0, 0, -9.81), skin=1e-3)
sc.add_material("g", density=2600.0, normal_stiffness=1e5, restitution=0.5, friction=0.5,
                stiffness_ratio=2 / 7, damping_ratio=0.0)
sc.add_spheres(x, 0.005, "g")
L = 0.2
for p, nrm in (((0, 0, 0), (0, 0, 1)), ((0, 0, 0), (1, 0, 0)), ((L, 0, 0), (-1, 0, 0)),
               ((0, 0, 0), (0, 1, 0)), ((0, L, 0), (0, -1, 0))):
    sc.add_plane(p, nrm, "g")
sim = ballast.Simulation(sc, dt=5e-6, force_dt=True, threads=1, progress=False)
sim.run(steps=300)
rates, cpu = [], []
for _ in range(3):
    t0, c0 = time.perf_counter(), time.process_time()
    sim.run(steps=1000)
    rates.append(len(x) * 1000 / (time.perf_counter() - t0))
    cpu.append(len(x) * 1000 / (time.process_time() - c0))
# on a shared machine the CPU-time rate (sphere-steps per CPU second) is the steadier figure
print(f"{ballast.__file__}: {statistics.median(rates):.3e} sphere-steps/s wall, "
      f"{statistics.median(cpu):.3e} per CPU s (blocks {', '.join(f'{r:.2e}' for r in cpu)})")
