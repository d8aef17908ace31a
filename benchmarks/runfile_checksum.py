"""Cost of the run file's Fletcher32 checksums on writing (issue 17, part 2).

Writes the same frames (tests/fakesim.FakeSim: positions, velocities, contacts, history)
with the writer as it is, and with `ballast.runfile.schema.CHECKSUM` emptied (no Fletcher32 filter),
alternating the two ``REPEATS`` times, and prints the median time per frame of each and
the ratio. Default: 20,000 spheres, 40 frames, gzip level 1 (the writer's default) and 0.

    OMP_NUM_THREADS=1 python benchmarks/runfile_checksum.py [N_SPHERES] [FRAMES]
"""
import os
import statistics
import sys
import tempfile
import time

sys.path[:0] = [os.path.join(os.path.dirname(__file__), "..", "tests"),
                os.path.join(os.path.dirname(__file__), "..")]

from fakesim import FakeSim  # noqa: E402

import ballast.runfile.schema as schema  # noqa: E402
from ballast.writer import RunWriter  # noqa: E402

REPEATS = 3
_CHECKSUM = dict(schema.CHECKSUM)


def per_frame(n, frames, checksum, compression, d):
    schema.CHECKSUM.clear()
    if checksum:
        schema.CHECKSUM.update(_CHECKSUM)
    try:
        sim = FakeSim(n_spheres=n, max_contacts=2 * n)
        p = os.path.join(d, "bench.h5")
        w = sim.add(RunWriter(p, every=1, history_every=1, compression=compression,
                              contact_chunk=max(4 * n, 4096)))
        t0 = time.perf_counter()
        sim.run(frames)
        w.close()
        return (time.perf_counter() - t0) / frames, os.path.getsize(p)
    finally:
        schema.CHECKSUM.update(_CHECKSUM)


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 20_000
    frames = int(sys.argv[2]) if len(sys.argv) > 2 else 40
    with tempfile.TemporaryDirectory() as d:
        for compression in (1, 0):
            t = {True: [], False: []}
            for _ in range(REPEATS):
                for checksum in (False, True):
                    t[checksum].append(per_frame(n, frames, checksum, compression, d)[0])
            a, b = statistics.median(t[False]), statistics.median(t[True])
            print(f"{n} spheres, gzip {compression}: {a * 1e3:.2f} ms/frame without "
                  f"checksums, {b * 1e3:.2f} ms/frame with: x{b / a:.3f}")


if __name__ == "__main__":
    main()
