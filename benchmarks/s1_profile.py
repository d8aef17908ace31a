"""S1 10k scene for profilers: the settled 10k bed of s1_settle.py, WARM then N steps, 1 thread.

    valgrind --tool=callgrind --collect-atstart=no --toggle-collect=bc_advance \
        [--cache-sim=yes --D1=32768,8,64 --LL=524288,8,64] \
        python benchmarks/s1_profile.py [WARM N [THREADS [SIMD]]]  # default 100 100 1 0

SIMD: Core.set_simd's mode (0 the widest lanes the processor has, 1 none, 2 the x86-64-v2
baseline's two lanes); the checksums do not depend on it.

Prints particle-steps/s (wall and process cpu; meaningless under valgrind) and two checksums of
the final state, which show whether a change of ext/ changed the results (100 100 at 55870cd:
3165.6007631138964 -12.068779710022858). Imports the ballast of the checkout it sits in.
"""
import os
import sys
import time

# the checkout's ballast, not an installed one (the script's folder alone goes on sys.path)
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import s1_settle  # noqa: E402

import numpy as np  # noqa: E402

peers = s1_settle.PEERS   # $PEERS, ../shared/peers beside the checkout, or /work/shared/peers
warm = int(sys.argv[1]) if len(sys.argv) > 1 else 100
n = int(sys.argv[2]) if len(sys.argv) > 2 else 100
threads = int(sys.argv[3]) if len(sys.argv) > 3 else 1
simd = int(sys.argv[4]) if len(sys.argv) > 4 else 0
x = s1_settle.load_packing(peers, 10000)
sim = s1_settle.build_sim(x, 0.2, threads)
width = sim._core.set_simd(simd)
sim.run(steps=warm)
t0, c0 = time.perf_counter(), time.process_time()
sim.run(steps=n)
t1, c1 = time.perf_counter(), time.process_time()
print(f"particle-steps/s: wall {1e4 * n / (t1 - t0):.3e}, cpu {1e4 * n / (c1 - c0):.3e}; "
      f"load {os.getloadavg()[0]:.2f}; lanes {width}")
print("checksums", repr(float(np.asarray(sim.spheres.position).sum())),
      repr(float(np.asarray(sim.spheres.velocity).sum())))
