"""Sweep overhead and scaling: the same points run inline, one after the other, and as a
`ballast sweep` on an embedded LocalCluster with 1 and with 2 workers (cluster start included).

    PYTHONPATH=. OMP_NUM_THREADS=1 python benchmarks/sweep_workers.py [--points 4] [--spheres 216]

Prints wall times and the ratios (inline / sweep): above 1 means the sweep is faster. The scene
is a box of spheres settling under gravity (as tests/test_run_cli.py), sized by --spheres.
Timings on a shared machine vary from run to run; compare the ratios of one run.
"""
import argparse
import os
import shutil
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))


def scene_text(n_side, steps):
    rng = np.random.default_rng(7)
    r = 0.01
    g = np.stack(np.meshgrid(*[np.arange(n_side)] * 3, indexing="ij"), -1).reshape(-1, 3)
    c = (g + 0.5) * 2.2 * r + rng.uniform(-0.05, 0.05, g.shape) * r
    L = n_side * 2.2 * r
    centers = ",\n".join(f"[{x:.6f}, {y:.6f}, {z:.6f}]" for x, y, z in c)
    walls = "".join(f"""
[[walls]]
type = "plane"
material = "stone"
point = {p}
normal = {n}
""" for p, n in [([0, 0, 0], [0, 0, 1]), ([0, 0, 0], [1, 0, 0]), ([L, 0, 0], [-1, 0, 0]),
                 ([0, 0, 0], [0, 1, 0]), ([0, L, 0], [0, -1, 0])])
    return f"""[materials.stone]
density = 2600.0
normal_stiffness = 1.0e5
restitution = 0.5
friction = 0.5

[[spheres]]
material = "stone"
radius = {r}
center = [{centers}]
{walls}
[run]
steps = {steps}
output_every = {max(1, steps // 10)}
"""


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=4)
    ap.add_argument("--spheres", type=int, default=216)
    ap.add_argument("--steps", type=int, default=4000)
    a = ap.parse_args()
    import ballast
    from ballast.sweep import read_sweep, run_sweep
    from ballast.sweep.point import run_scene
    n_side = max(1, round(a.spheres ** (1 / 3)))
    tmp = tempfile.mkdtemp(prefix="sweep-bench-")
    try:
        text = scene_text(n_side, a.steps)
        with open(os.path.join(tmp, "box.toml"), "w") as fh:
            fh.write(text)
        fr = np.linspace(0.2, 0.8, a.points).tolist()
        body = (f'[sweep]\nscene = "box.toml"\n[[parameters]]\npath = '
                f'"materials.stone.friction"\nvalues = {fr}\n')
        t = time.perf_counter()
        for f in fr:
            s = ballast.Scene.from_toml_string(text.replace("friction = 0.5", f"friction = {f}"))
            run_scene(s, os.path.join(tmp, f"inline-{f}.h5"))
        inline = time.perf_counter() - t
        res = {}
        for w in (1, 2):
            path = os.path.join(tmp, f"w{w}.toml")
            with open(path, "w") as fh:
                fh.write(body)
            t = time.perf_counter()
            r = run_sweep(read_sweep(path), workers=w, progress=False, figure=False)
            res[w] = time.perf_counter() - t
            assert r.ok, r.failures
        print(f"{n_side ** 3} spheres, {a.steps} steps, {a.points} points, {os.cpu_count()} CPUs")
        print(f"inline, one after the other: {inline:.2f} s")
        for w, el in res.items():
            print(f"sweep, {w} worker(s): {el:.2f} s   inline/sweep = {inline / el:.2f}")
        print(f"2 workers vs 1: x{res[1] / res[2]:.2f}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
