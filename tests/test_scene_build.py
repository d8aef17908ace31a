"""Building a scene sphere by sphere costs O(1) amortised per sphere (issue 14 part 7).

Timing tests are flaky on a shared machine, so the cost is checked by counting: the sphere
columns grow by doubling (at most log2(N/16) + 1 growths, fewer than 2N rows copied in all: the
copies 16 + 32 + ... + C/2 sum to less than the final capacity C, and C < 2N) and reading ``scene.spheres`` copies
nothing. benchmarks/scene_build.py gives the measured calls/s.
"""
import copy
import math

import numpy as np
import pytest

import ballast
from ballast.errors import InputError


def _scene():
    s = ballast.Scene()
    s.add_material("g", density=2700.0, youngs_modulus=1e9)
    s.add_material("h", density=2000.0, youngs_modulus=1e8)
    return s


def _rows(n):
    rng = np.random.default_rng(3)
    return (rng.random((n, 3)), 0.01 + 0.01 * rng.random(n), rng.random((n, 3)),
            rng.random((n, 3)), rng.random(n) < 0.2, rng.integers(0, 2, n))


def test_one_by_one_is_amortised_constant_and_equals_a_bulk_add():
    n = 5000
    c, r, v, w, fx, mat = _rows(n)
    s = _scene()
    for k in range(n):
        assert s.add_sphere(c[k], r[k], int(mat[k]), v[k], w[k], bool(fx[k])) == k
        # reading between appends (as add_bond does) must not copy the columns
        assert len(s.spheres["radius"]) == k + 1 == s.n_spheres
    assert s.sphere_growths <= math.log2(n / 16) + 1
    assert s.sphere_rows_copied < 2 * n
    bulk = _scene()
    for k in range(n):      # one bulk call per sphere's material keeps the order
        bulk.add_spheres(c[k:k + 1], r[k], int(mat[k]), v[k:k + 1], w[k:k + 1], fx[k])
    for key in ("center", "radius", "material", "velocity", "angular_velocity", "fixed"):
        np.testing.assert_array_equal(s.spheres[key], bulk.spheres[key], err_msg=key)
    assert s.spheres["material"].tolist() == mat.tolist()


def test_reading_spheres_is_a_view_and_copies_drop_the_spare_capacity():
    s = _scene()
    s.add_spheres(np.zeros((20, 3)), 0.01, "g")
    a = s.spheres["center"]
    s.add_sphere((1, 2, 3), 0.02, "h")
    b = s.spheres["center"]
    assert np.shares_memory(a, b) and b.shape == (21, 3) and b[20].tolist() == [1, 2, 3]
    d = copy.deepcopy(s)
    assert len(d._cols["radius"]) == 21
    np.testing.assert_array_equal(d.spheres["radius"], s.spheres["radius"])
    assert d.add_sphere((0, 0, 1), 0.01, "g") == 21 and s.n_spheres == 21


@pytest.mark.parametrize("kw, field, text", [
    (dict(center=(0, 0, float("nan"))), "center", "sphere 1: non-finite center"),
    (dict(center=(0, 0)), "center", "sphere 1: expected centers of 3 coordinates"),
    (dict(radius=-0.01), "radius", "sphere 1: radius must be a positive finite length"),
    (dict(velocity=(0, float("inf"), 0)), "velocity", "sphere 1: non-finite velocity"),
    (dict(material="nope"), "material", "unknown material 'nope'"),
])
def test_single_sphere_errors_are_those_of_the_checked_path(kw, field, text):
    s = _scene()
    s.add_sphere((0, 0, 0), 0.01, "g")
    args = dict(center=(0, 0, 1), radius=0.01, material="g") | kw
    with pytest.raises(InputError) as e:
        s.add_sphere(**args)
    assert text in str(e.value) and e.value.field == field
    assert s.n_spheres == 1
