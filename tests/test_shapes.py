"""Ballast-stone shape library: reproducibility from a seed and descriptors within bounds."""
import math

import numpy as np
import pytest

from ballast import shapes
from ballast.clumps import ClumpTemplate


def test_same_seed_same_stone():
    a = shapes.stone(8, 0.7, 0.6, 0.04, seed=11)
    b = shapes.stone(8, 0.7, 0.6, 0.04, seed=11)
    c = shapes.stone(8, 0.7, 0.6, 0.04, seed=12)
    assert np.array_equal(a.centers, b.centers) and np.array_equal(a.radii, b.radii)
    assert not np.array_equal(a.centers, c.centers)
    lib1 = shapes.stone_library(3, n_spheres=4, seed=5)
    lib2 = shapes.stone_library(3, n_spheres=4, seed=5)
    assert all(np.array_equal(x.centers, y.centers) for x, y in zip(lib1, lib2))


@pytest.mark.parametrize("n", [3, 4, 8, 12, 20])
def test_descriptors_within_bounds(n):
    for seed in ((1, 2) if n >= 12 else (1,)):
        t = shapes.stone(n, 0.7, 0.6, 0.04, seed=seed)
        assert len(t) == n
        d = shapes.descriptors(t)
        # members are inscribed: the union lies inside its polyhedron (grid error 1e-3)
        assert 0 < d["volume_ratio"] <= 1.0 + 1e-3
        assert d["L"] <= 0.04 * 1.05
        assert 0 < d["sphericity"] <= 1.0 + 5e-3
        assert d["elongation"] <= 1 and d["flatness"] <= 1
        if n >= 12:
            # with 12 or more spheres the union follows the polyhedron's proportions: the
            # Zingg ratios within 0.15 of the requested ones (the polyhedron's vertex
            # scatter alone moves them by up to ~0.1)
            assert abs(d["elongation"] - 0.7) < 0.15
            assert abs(d["flatness"] - 0.6) < 0.15
            assert d["volume_ratio"] > 0.55


def test_sphere_descriptors_exact():
    # one sphere: sphericity 1, ratios 1 (surface points 4000: area error < 1e-3)
    d = shapes.descriptors(ClumpTemplate([(0, 0, 0)], [0.02]))
    assert d["sphericity"] == pytest.approx(1.0, abs=1e-3)
    assert d["elongation"] == pytest.approx(1.0) and d["flatness"] == pytest.approx(1.0)
    # two equal spheres d = R: exact union area 2 * 4 pi R^2 * (1 - (1 - d/2R)/2) = 6 pi R^2
    t = ClumpTemplate([(0, 0, 0), (0.02, 0, 0)], [0.02, 0.02])
    assert shapes.surface_area(t) == pytest.approx(6 * math.pi * 0.02 ** 2, rel=2e-3)


def test_mesh_fill_stays_inside():
    from ballast.shapes import _convex_distance
    v, tri = shapes.random_polyhedron(0.8, 0.7, 0.03, seed=4)
    t = shapes.template_from_mesh(v, tri, 5, seed=1)
    # distance to the surface is underestimated by the sampling spacing, never over
    assert np.all(_convex_distance(v, tri)(t.centers) >= t.radii - 1e-9)
    with pytest.raises(Exception, match="not closed"):
        shapes.template_from_mesh(v, tri[:-1], 3)
