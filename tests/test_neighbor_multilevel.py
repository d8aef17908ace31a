"""The multi-level neighbour grid (ext/neighbor.c, docs/core.md "Neighbour search").

Checks: on polydisperse packings at size ratios 1, 5, 10, 20 and 50 the contacts the core finds
are exactly the pairs a brute-force O(N^2) test finds (d < r_i + r_j: the definition, no
tolerance), with a tight skin (the search box as small as it gets) and the default one; the
number of grid levels is the one the rule gives (one per factor 2 in 2 r + skin); the
multi-level and the one-level grid give bitwise the same run (the pairs listed are a set, so
the grid must not change a bit) and so do 1 and 2 threads; positions the grid cannot span are
refused quickly with an InputError naming the sphere. Sand rained at size ratio 10:
tests/test_scenes_sand.py.
"""
import math
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import ballast
from ballast.errors import InputError

R_BIG = 0.01   # [m]


def packing(ratio, n_big=12, n_small=1500, seed=3):
    """Big spheres (radius R_BIG) and small ones (R_BIG/ratio), each new sphere put next to a
    random earlier one with a gap drawn in [-0.1, 0.1] of the small radius, kept if it overlaps
    no sphere by more than 0.15 of the smaller radius: a dense cluster where many pairs are
    just in or just out of contact, big-small pairs among them."""
    rng = np.random.default_rng(seed)
    rs = R_BIG / ratio
    radii = [R_BIG] * n_big + [rs] * n_small
    x = np.zeros((len(radii), 3))
    r = np.zeros(len(radii))
    k = 0
    for q, ri in enumerate(radii):
        for _ in range(200):
            if k == 0:
                c = np.zeros(3)
            else:
                # big spheres next to big ones, small ones next to any sphere
                pool = min(k, n_big) if q < n_big else k
                a = rng.integers(pool)
                u = rng.normal(size=3)
                c = x[a] + u / np.linalg.norm(u) * (r[a] + ri + rs * rng.uniform(-0.1, 0.1))
            d = np.linalg.norm(x[:k] - c, axis=1)
            if k == 0 or np.all(r[:k] + ri - d <= 0.15 * np.minimum(r[:k], ri)):
                x[k], r[k] = c, ri
                k += 1
                break
    return x[:k], r[:k]


def brute_force(x, r):
    """Pairs (i < j) with |x_i - x_j| < r_i + r_j, by testing every pair."""
    out = set()
    for i in range(len(r) - 1):
        d2 = np.sum((x[i + 1:] - x[i]) ** 2, axis=1)
        j = np.flatnonzero(d2 < (r[i] + r[i + 1:]) ** 2) + i + 1
        out.update((i, int(k)) for k in j)
    return out


def scene(x, r, skin=None, gravity=(0.0, 0.0, 0.0)):
    sc = ballast.Scene(gravity=gravity, skin=skin)
    sc.add_material("m", density=2600.0, normal_stiffness=1e5, restitution=0.5, friction=0.5)
    sc.add_spheres(x, r, "m")
    return sc


def found(sim):
    c = sim.contacts()
    return set(zip(c["i"].tolist(), c["j"].tolist()))


@pytest.mark.parametrize("ratio", [1, 5, 10, 20, 50])
def test_contacts_equal_brute_force(ratio):
    x, r = packing(ratio)
    truth = brute_force(x, r)
    rs = R_BIG / ratio
    assert len(truth) > 0.5 * len(r)          # the packing is a real test: many contacts
    if ratio > 1:
        assert any((i < 12) != (j < 12) for i, j in truth)   # big-small pairs among them
    # tight skin: the search box is r_i + r_max + skin, with nothing to spare
    for skin in (max(1e-6 * rs, 1e-9), None):   # 1e-9 m: the smallest length a scene takes
        sim = ballast.Simulation(scene(x, r, skin=skin), progress=False)
        assert found(sim) == truth
        # levels: spheres whose cells (2 r + skin) are within a factor 2 share one, so the
        # two sizes need two (non-empty) levels from a cell ratio of 2 on
        h_big, h_small = 2 * R_BIG + sim.skin, 2 * rs + sim.skin
        assert sim._core.grid_levels == (1 if h_big / h_small < 2 else 2)
        one = ballast.Simulation(scene(x, r, skin=skin), progress=False, grid_levels=1)
        assert one._core.grid_levels == 1
        assert found(one) == truth


def _run(x, r, steps, **kw):
    # the cluster falls onto nothing and spreads: contacts open and close, lists are rebuilt
    sim = ballast.Simulation(scene(x, r, gravity=(0.0, 0.0, -9.81)), progress=False, **kw)
    sim.run(steps=steps)
    return sim


def test_levels_and_threads_do_not_change_a_bit():
    """Ratio 10, more than 1,024 spheres (the several-thread path), 300 steps with rebuilds:
    multi-level vs one-level grid, 1 vs 2 threads, positions and velocities bitwise equal."""
    x, r = packing(10, n_small=1300)
    assert len(r) >= 1024
    runs = {(lv, t): _run(x, r, 300, grid_levels=lv, threads=t)
            for lv, t in ((0, 1), (1, 1), (0, 2))}
    ref = runs[(0, 1)]
    assert ref.neighbour_builds >= 2
    assert ref._core.grid_levels == 2 and runs[(1, 1)]._core.grid_levels == 1
    for key, sim in runs.items():
        assert np.array_equal(sim.spheres.position, ref.spheres.position), key
        assert np.array_equal(sim.spheres.velocity, ref.spheres.velocity), key
        assert found(sim) == found(ref), key


def test_extreme_coordinates_are_refused_quickly():
    """Two centres at +-1.5e308: the span overflows; the grid sizing used to loop forever
    (ignoring Ctrl-C). The scene refuses such a centre when it is added (its magnitude
    table); spheres moved there in a run reach the grid, which refuses them by its own check
    (neighbor.c check_extent). Run in a child so that a regression fails by timeout, not by
    hanging."""
    code = textwrap.dedent("""
        import numpy as np
        import ballast
        from ballast.errors import InputError
        sc = ballast.Scene()
        sc.add_material("m", density=2600.0, normal_stiffness=1e5, restitution=0.5,
                        friction=0.5)
        try:
            sc.add_sphere((1.5e308, 0, 0), 0.01, "m")
        except InputError as e:
            print("SCENE", e.field, e)
        sc.add_sphere((0.1, 0, 0), 0.01, "m")
        sc.add_sphere((-0.1, 0, 0), 0.01, "m")
        sim = ballast.Simulation(sc, progress=False)
        sim.spheres.position = np.array([[1.5e308, 0, 0], [-1.5e308, 0, 0]])
        try:
            sim.run(steps=1)
        except InputError as e:
            print("REFUSED", e.field, e)
    """)
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-W", "ignore", "-c", code], capture_output=True,
                         text=True, timeout=60)
    assert time.perf_counter() - t0 < 60
    lines = out.stdout.splitlines()
    assert len(lines) == 2, out.stderr[-2000:]
    assert lines[0].startswith("SCENE center ") and "1.5e+308" in lines[0]
    assert lines[1].startswith("REFUSED center "), out.stderr[-2000:]
    assert "coordinate 1.5e+308" in lines[1]


def test_far_outlier_is_named_and_sparse_scenes_run():
    x, r = packing(1, n_big=0, n_small=50)
    far = np.vstack([x, [[1e300, 0.0, 0.0]]])
    with pytest.raises(InputError, match=f"sphere {len(x)}: 1e\\+300") as e:
        ballast.Simulation(scene(far, np.append(r, R_BIG)), progress=False)
    assert e.value.field == "center"
    # 1,000 km apart is a sparse scene, not an absurd one (5e7 cells of 2 r + skin)
    sim = ballast.Simulation(scene([[0, 0, 0], [1e6, 0, 0]], 0.01), progress=False)
    sim.run(steps=10)
    assert sim.n_contacts == 0
