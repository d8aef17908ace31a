"""Crushing test: the fcc agglomerate layout, and a tiny platen run end to end.

fcc sub-spheres of radius r touching at 2 r: an interior sphere has 12 bonded neighbours
(the fcc coordination number), no two sub-spheres overlap, all lie inside the stone, and the
solid fraction of the stone is below the fcc limit pi/sqrt(18) = 0.7405 and above 0.4 (the
boundary layer is cut by the stone's sphere and radii shrink by up to 5 %: measured 0.467
for d/r = 16).
"""
import math

import numpy as np
import pytest

from ballast.scenes.crushing import agglomerate_layout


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


def test_crushing_run_records_strain_stress_and_breakage(tmp_path):
    """End to end on a tiny specimen (about 12 stones of the TB/T grade scaled by 0.5 in a
    60 mm cylinder, 12 spheres per stone): the platen seats, then reaches 8 % axial strain;
    broken bonds never decrease and rise between 1 % and 8 % strain (ballast.md 5.4: the
    original study's 0.009-0.076 strain series); the history's broken-bond count equals the
    events group's rows. Bonds are made weak (0.5 MPa, far below the calibrated defaults) so
    that this loose little specimen breaks within 8 %: it checks the recording, not strength."""
    import h5py
    from ballast.scenes import crushing as cr
    from ballast.scenes.regions import Cylinder
    from ballast.scenes.specimen import generate
    mat = dict(density=2700.0, normal_stiffness=1e6, restitution=0.4, friction=0.6,
               rolling_friction=0.2)
    wall = dict(density=7800.0, normal_stiffness=1e6, restitution=0.4, friction=0.4)
    sp = generate(Cylinder((0, 0), 0.03, 0.0, 0.3), mat, wall, scale=0.5, bed_depth=0.04,
                  cc=0.3, seed=1)
    cm = dict(density=2650.0, youngs_modulus=5e10, restitution=0.4, friction=0.5)
    cw = dict(density=7800.0, youngs_modulus=5e10, restitution=0.4, friction=0.3)
    path = str(tmp_path / "crush.h5")
    cr.run(sp, cm, cw, path, spheres_per_stone=12, seat_stress=20e3,
           bond=dict(bond_modulus=5e10, tensile_strength=5e5, shear_strength=5e5))
    m = cr.crushing_metrics(path)
    assert m["strain"][-1] >= 0.08 - 1e-6
    b = m["broken_bonds"]
    assert np.all(np.diff(b) >= 0)
    at = lambda e: b[np.searchsorted(m["strain"], e)]
    assert at(0.08 - 1e-6) > at(0.01)
    with h5py.File(path) as f:
        assert f["events"]["step"].shape[0] == b[-1]
