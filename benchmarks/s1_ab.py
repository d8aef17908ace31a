"""S1 per CPU-second with the ballast of a given checkout: for A/B timings of two cores.

    python benchmarks/s1_ab.py ROOT N        # ROOT: a checkout with a built core; N: 10000, 50000

Builds S1 (s1_settle.py's packing and scene) with ``ROOT``'s ballast, 1 thread, runs 300 warm-up
steps, then 3 blocks of 500, and prints the best and median particle-steps per CPU-second
(``time.process_time``, so a run that shares its core with another job is charged only for its
own time). Alternate two ROOTs in one shell loop, e.g.

    for r in /work/main . /work/main .; do OMP_NUM_THREADS=1 python benchmarks/s1_ab.py $r 10000; done
"""
import os
import sys
import time

root = os.path.abspath(sys.argv[1])
n = int(sys.argv[2])
sys.path.insert(0, root)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import s1_settle  # noqa: E402

import ballast  # noqa: E402

x = s1_settle.load_packing(s1_settle.PEERS, n)
sim = s1_settle.build_sim(x, s1_settle.SIZES[n][1], 1)
sim.run(steps=300)
rates = []
for _ in range(3):
    c = time.process_time()
    sim.run(steps=500)
    rates.append(n * 500 / (time.process_time() - c))
print(f"{os.path.dirname(ballast.__file__)} N={n}: particle-steps per CPU-s best {max(rates):.3e}, "
      f"median {sorted(rates)[1]:.3e}")
