"""Crushing test pieces that do not need bonds yet: the agglomerate layout.

fcc sub-spheres of radius r touching at 2 r: an interior sphere has 12 bonded neighbours
(the fcc coordination number), no two sub-spheres overlap, all lie inside the stone, and the
solid fraction of the stone is below the fcc limit pi/sqrt(18) = 0.7405 and above 0.4 (the
boundary layer is cut by the stone's sphere and radii shrink by up to 5 %: measured 0.467
for d/r = 16).
The platen test itself needs Scene.add_bond (issue 4) and is checked once bonds merge.
"""
import math

import numpy as np
import pytest

import ballast
from ballast.errors import InputError
from ballast.scenes.crushing import agglomerate_layout, agglomerate_builder


def test_agglomerate_layout_is_fcc_inside_the_stone():
    d, r = 0.04, 0.0025
    c, rad, pairs = agglomerate_layout(d, r, np.random.default_rng(0))
    assert np.all(np.linalg.norm(c, axis=1) + rad <= d / 2 + 1e-12)
    from scipy.spatial.distance import pdist
    assert pdist(c).min() >= 2 * r * (1 - 1e-9)               # no overlaps (radii <= r)
    coord = np.bincount(pairs.ravel(), minlength=len(c))
    interior = np.linalg.norm(c, axis=1) < d / 2 - 3 * r
    assert np.all(coord[interior] == 12)
    frac = np.sum(rad ** 3) / (d / 2) ** 3
    assert 0.4 < frac < math.pi / math.sqrt(18)


def test_builder_needs_bonds_and_says_so():
    if hasattr(ballast.Scene, "add_bond"):
        pytest.skip("bonds have merged: the full crushing test applies")
    sc = ballast.Scene()
    sc.add_material("b", density=2700.0, normal_stiffness=1e6)
    with pytest.raises(InputError, match="add_bond"):
        agglomerate_builder(0.0025, {})(sc, (0, 0, 0), 0.04, "b", np.random.default_rng(0))
