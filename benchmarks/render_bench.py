"""Rendering speed of analysis.render: seconds per 1280x720 frame at 50,000 spheres.

Not a test. Writes a run file of N spheres of a ballast-like size spread in a box (with five
walls), then draws its frames with `FrameRenderer` as `animate` does, opaque and translucent
(opacity 0.3; point-sprite impostors, and sphere meshes for comparison), with and without force chains, and
reports the time per frame after the first (the first also compiles shaders; reported
separately), frames per second, the ratio to the 1 s (opaque) and 3 s (translucent) targets,
and the memory per sphere.

    PYTHONPATH=. python benchmarks/render_bench.py [--n 50000] [--frames 4] [--size 1280x720]
"""
from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))


def make_run(path, n, frames, seed=1):
    from render_runs import write_run
    rng = np.random.default_rng(seed)
    box = np.array([1.0, 0.6, 0.5])
    r = rng.uniform(0.004, 0.008, n)
    p0 = rng.random((n, 3)) * (box - 0.02) + 0.01
    P = np.stack([p0 + 0.002 * k * rng.normal(size=(n, 3)) for k in range(frames)])
    V = rng.normal(size=P.shape) * 0.1
    m = 2 * n        # about two strong contacts per sphere
    contacts = []
    for k in range(frames):
        i = rng.integers(0, n, m)
        j = (i + rng.integers(1, 50, m)) % n
        contacts.append(dict(i=i, j=j, normal_force=np.c_[np.zeros((m, 2)),
                                                          rng.exponential(10.0, m)]))
    walls = [dict(type="plane", point=(0, 0, 0), normal=(0, 0, 1), name="floor"),
             dict(type="plane", point=(0, 0, 0), normal=(1, 0, 0), name="left"),
             dict(type="plane", point=(1, 0, 0), normal=(-1, 0, 0), name="right"),
             dict(type="plane", point=(0, 0.6, 0), normal=(0, -1, 0), name="back"),
             dict(type="plane", point=(0, 0, 0), normal=(0, 1, 0), name="front")]
    return write_run(path, P, V, radius=r, walls=walls, contacts=contacts)


def rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def bench(path, label, frames, **opts):
    from analysis.render import DisplayOptions, RunData
    from analysis.render.draw import FrameRenderer
    run = RunData(path)
    before = rss_mb()
    t0 = time.perf_counter()
    r = FrameRenderer(run, DisplayOptions(**opts), n_frames=run.n_frames())
    times, cpu = [], []
    for k in range(frames):
        fr = run.frame(k)
        t, c = time.perf_counter(), time.process_time()
        img = r.draw(fr)
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    setup = time.perf_counter() - t0 - sum(times)
    r.close()
    run.close()
    after = rss_mb()
    nxt = float(np.median(times[1:])) if len(times) > 1 else times[0]
    return dict(label=label, first=times[0], next=nxt, setup=setup,
                cpu=float(np.median(cpu[1:])) if len(cpu) > 1 else cpu[0],
                rss_per_sphere=(after - before) * 1e6 / run.n_spheres, shape=img.shape)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=50_000)
    ap.add_argument("--frames", type=int, default=4)
    ap.add_argument("--size", default="1280x720")
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.size.lower().split("x"))
    from analysis.render import headless
    print("rendering with", headless.require_rendering(), "; load average",
          " ".join(f"{v:.2f}" for v in os.getloadavg()), "on", os.cpu_count(), "CPUs")
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "bench.h5")
        t = time.perf_counter()
        make_run(path, args.n, args.frames)
        print(f"run file: {args.n} spheres, {args.frames} frames, {2 * args.n} contacts per "
              f"frame, written in {time.perf_counter() - t:.1f} s")
        common = dict(size=(w, h), stats=True)
        # warm-up: load the GL libraries and h5py caches, so the memory growth below is the
        # renderer's own
        bench(path, "warm-up", 2, size=(64, 64))
        cases = [
            ("opaque, colour by speed", 1.0, dict()),
            ("opaque + force chains", 1.0, dict(chains="with_particles")),
            ("translucent 0.3 (impostors)", 3.0, dict(particle_opacity=0.3)),
            ("translucent 0.3 (sphere meshes)", 3.0, dict(particle_opacity=0.3,
                                                          sphere_style="mesh")),
            ("translucent 0.3 + force chains", 3.0, dict(particle_opacity=0.3,
                                                         chains="with_particles",
                                                         color_by="constant",
                                                         color="lightgrey")),
            ("section 0.25-0.75, opaque", 1.0, dict(section_front=0.25, section_rear=0.75)),
        ]
        print(f"\n{'case':34s} {'first [s]':>9s} {'next [s]':>9s} {'fps':>6s} "
              f"{'CPU [s]':>8s} {'target [s]':>10s} {'next/target':>11s} {'RSS/sphere':>11s}")
        for label, target, kw in cases:
            res = bench(path, label, args.frames, **common, **kw)
            print(f"{label:34s} {res['first']:9.3f} {res['next']:9.3f} "
                  f"{1 / res['next']:6.2f} {res['cpu']:8.3f} {target:10.1f} {res['next'] / target:11.2f} "
                  f"{res['rss_per_sphere']:8.0f} B")
        print(f"\npicture {w}x{h}; 'next' is the median time of frames 2..{args.frames} "
              "(swap data, render, read back), wall time; CPU is the process time of the same frames (all "
          "threads), which other load on the machine does not inflate; RSS/sphere is the growth of the peak resident "
              "memory of this process divided by the sphere count (0 once an earlier case has "
              "already reached the peak)")


if __name__ == "__main__":
    main()
