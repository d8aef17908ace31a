"""S1 per CPU-second with the ballast of a given checkout: for A/B timings of two cores.

    python benchmarks/s1_ab.py ROOT N [SIMD]  # ROOT: a checkout with a built core; N: 10000, 50000

SIMD (optional): Core.set_simd's mode (0 the widest lanes, 1 none, 2 the baseline's two), for
A/B timings of the lean law's lanes within one build.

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
simd = int(sys.argv[3]) if len(sys.argv) > 3 else None
sys.path.insert(0, root)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import s1_settle  # noqa: E402

import ballast  # noqa: E402

x = s1_settle.load_packing(s1_settle.PEERS, n)
sim = s1_settle.build_sim(x, s1_settle.SIZES[n][1], 1)
width = sim._core.set_simd(simd) if simd is not None else None
sim.run(steps=300)
rates = []
for _ in range(3):
    c = time.process_time()
    sim.run(steps=500)
    rates.append(n * 500 / (time.process_time() - c))
lanes = "" if width is None else f" lanes {width}"
print(f"{os.path.dirname(ballast.__file__)} N={n}{lanes}: particle-steps per CPU-s best "
      f"{max(rates):.3e}, median {sorted(rates)[1]:.3e}")
