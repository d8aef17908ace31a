"""Cost of building a scene one `Scene.add_sphere` call at a time (issue 14 part 7, issue 17
part 5: no super-linear step on the way to 1M spheres).

For each N: N calls of ``add_sphere`` in a loop (a cubic lattice, one material) timed with
``time.perf_counter``, then one read of ``scene.spheres``; printed: calls/s, the read's time,
how often the sphere columns grew, and in a second pass of the same build under
``tracemalloc`` the peak Python-allocated bytes per sphere (the columns are 85 bytes a sphere;
doubling the capacity keeps up to twice that, three times while growing). Calls/s that do not
fall with N is the O(1) amortised append.

    PYTHONPATH=. python benchmarks/scene_build.py [--sizes 1000 8000 64000 1000000] [--no-memory]

``PYTHONPATH=/other/checkout`` measures another version (the "before" column of the report).
"""
import argparse
import time
import tracemalloc


def build(n):
    import ballast
    scene = ballast.Scene()
    scene.add_material("granite", density=2700.0, youngs_modulus=1e9)
    side = max(1, round(n ** (1 / 3)) + 1)
    for k in range(n):
        i, j, m = k % side, (k // side) % side, k // (side * side)
        scene.add_sphere((0.05 * i, 0.05 * j, 0.05 * m), 0.02, "granite")
    return scene


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 8000, 64000, 1000000])
    ap.add_argument("--no-memory", action="store_true", help="skip the tracemalloc pass")
    a = ap.parse_args(argv)
    import ballast
    print(f"ballast from {ballast.__file__}")
    print(f"{'N':>9} {'build [s]':>10} {'calls/s':>9} {'read [ms]':>10} {'growths':>8} "
          f"{'peak B/sphere':>14}")
    for n in a.sizes:
        t = time.perf_counter()
        scene = build(n)
        dt = time.perf_counter() - t
        t = time.perf_counter()
        assert len(scene.spheres["radius"]) == n
        dr = time.perf_counter() - t
        growths = getattr(scene, "sphere_growths", "-")
        del scene
        per = "-"
        if not a.no_memory:
            tracemalloc.start()
            scene = build(n)
            scene.spheres
            per = f"{tracemalloc.get_traced_memory()[1] / n:.0f}"
            tracemalloc.stop()
            del scene
        print(f"{n:>9} {dt:>10.3f} {n / dt:>9.0f} {dr * 1e3:>10.2f} {growths!s:>8} {per:>14}",
              flush=True)


if __name__ == "__main__":
    main()
