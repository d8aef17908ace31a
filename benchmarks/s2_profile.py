"""S2 clump scene for profilers: build it (s2_clumps.build), run WARM then N steps, 1 thread.

Instruction counts of the step loop only (deterministic on a shared machine):
    WARM=100 N=200 OMP_NUM_THREADS=1 valgrind --tool=callgrind --collect-atstart=no \\
        --toggle-collect=bc_advance python benchmarks/s2_profile.py
    callgrind_annotate --inclusive=yes callgrind.out.<pid>
SCENE=path.pkl keeps the built scene in a pickle (made on the first run, loaded afterwards),
which saves the scene build under valgrind (about half of the run's time there).
"""
import os
import pickle
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import s2_clumps  # noqa: E402

import ballast  # noqa: E402

cache = os.environ.get("SCENE")
if cache and os.path.exists(cache):
    with open(cache, "rb") as f:
        sc = pickle.load(f)
else:
    sc, _ = s2_clumps.build()
    if cache:
        with open(cache, "wb") as f:
            pickle.dump(sc, f)
sim = ballast.Simulation(sc, dt=5e-6, force_dt=True, threads=1, progress=False)
sim.run(steps=int(os.environ.get("WARM", "100")))
t0 = time.perf_counter()
sim.run(steps=int(os.environ.get("N", "200")))
print(f"{time.perf_counter() - t0:.2f} s wall, {sim.n_contacts} contacts, "
      f"{sim.neighbour_builds} builds")
