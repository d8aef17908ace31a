"""Peak memory per sphere for each phase of a run, and the cost of building a scene sphere by
sphere (issue 17 part 5: "scale without surprises").

What is measured
----------------
For each N (default 1e5; ``--n 1e5,1e6`` for more) a fresh interpreter builds a cubic lattice
of N spheres (d = 10 mm, spacing 1.05 d, resting on a floor plane; gravity on), then:

1. **build**: ``Scene.add_sphere`` called N times in a Python loop (the path that was O(N^2));
   its time per sphere over the first N/10 spheres and over all N shows whether it is
   amortised O(1) (the two agree within noise);
2. **Simulation(...)**: the core's arrays, the first neighbour build and force evaluation;
3. **step**: 20 steps;
4. **frame write**: a `RunWriter` (contacts, checkpoint, gzip level 1) attached (one frame)
   and 20 more steps with a frame every 10 (two more frames).

Peak memory is the process's peak resident set (``ru_maxrss``) after each phase; a phase's
figure is the growth of that peak over the previous phase, per sphere, and "total" is the peak
over the baseline (the interpreter having imported numpy, h5py and ballast), per sphere. The
peak never falls, so a phase that frees what the previous one held shows as 0. Timings are of
a shared machine: compare the per-sphere build times of one invocation only.

Usage
-----
    python benchmarks/scale_memory.py            # N = 1e5
    python benchmarks/scale_memory.py --n 1e5,1e6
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

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def peak():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024   # Linux: KiB


def worker(n, tmp):
    sys.path.insert(0, ROOT)   # this checkout's ballast
    import h5py  # noqa: F401  (in the baseline: the writer needs it anyway)
    import numpy as np
    import ballast
    from ballast.writer import RunWriter
    out = dict(n=n, ballast=os.path.dirname(ballast.__file__))
    d = 0.01
    m = int(np.ceil(n ** (1 / 3)))
    k = np.arange(m ** 3)[:n]
    x = (np.column_stack([k // (m * m), (k // m) % m, k % m]) * 1.05 * d + 0.5 * d).tolist()
    base = peak()
    out["baseline"] = base
    sc = ballast.Scene(skin=0.1 * d)
    sc.add_material("m", density=2600.0, normal_stiffness=1e5, restitution=0.5, friction=0.5)
    sc.add_plane(point=(0, 0, 0), normal=(0, 0, 1), material="m")
    t0 = time.perf_counter()
    tenth = max(n // 10, 1)
    for q, c in enumerate(x):
        if q == tenth:
            out["add_sphere_first_tenth_s"] = (time.perf_counter() - t0) / tenth
        sc.add_sphere(c, 0.5 * d, "m")
    out["add_sphere_all_s"] = (time.perf_counter() - t0) / n
    out["rows_copied_per_sphere"] = sc.sphere_rows_copied / n
    del x
    phases = [("build", peak())]
    sim = ballast.Simulation(sc, progress=False)
    phases.append(("Simulation(...)", peak()))
    sim.run(steps=20)
    phases.append(("step", peak()))
    path = os.path.join(tmp, f"scale_{n}.h5")
    w = sim.add(RunWriter(path, every=10, contacts=True, checkpoint_every=1))
    sim.run(steps=20)
    w.close()
    phases.append(("frame write", peak()))
    out["file_bytes"] = os.path.getsize(path)
    prev = base
    out["phases"] = []
    for name, p in phases:
        out["phases"].append(dict(phase=name, grow_per_sphere=(p - prev) / n,
                                  total_per_sphere=(p - base) / n))
        prev = p
    print("RESULT " + json.dumps(out))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", default="1e5", help="comma list of sphere counts (default 1e5)")
    ap.add_argument("--worker", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--tmp", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        return worker(args.worker, args.tmp)
    sizes = [int(float(s)) for s in args.n.split(",")]
    with tempfile.TemporaryDirectory(prefix="scale_memory_") as tmp:
        for n in sizes:
            r = subprocess.run([sys.executable, os.path.abspath(__file__), "--worker", str(n),
                                "--tmp", tmp], capture_output=True, text=True)
            lines = [ln for ln in r.stdout.splitlines() if ln.startswith("RESULT ")]
            if r.returncode or not lines:
                raise SystemExit(f"N = {n} failed (rc {r.returncode}):\n{r.stderr[-3000:]}")
            res = json.loads(lines[-1][7:])
            print(f"N = {n:,} ({res['ballast']}): add_sphere {res['add_sphere_first_tenth_s'] * 1e6:.2f} "
                  f"us/sphere over the first tenth, {res['add_sphere_all_s'] * 1e6:.2f} us over "
                  f"all ({res['rows_copied_per_sphere']:.2f} rows copied per sphere); run file "
                  f"{res['file_bytes'] / n:.0f} B/sphere for 3 frames")
            print("| phase | peak RSS growth per sphere | peak RSS over baseline per sphere |")
            print("|---|---|---|")
            for p in res["phases"]:
                print(f"| {p['phase']} | {p['grow_per_sphere']:.0f} B | "
                      f"{p['total_per_sphere']:.0f} B |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
