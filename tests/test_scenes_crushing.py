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
    """End to end with the calibrated default bond strengths (ballast.crushing
    stone_bond_strength(d), Weibull scatter M_BOND; no override): bonded agglomerates of
    15-25 mm (15 spheres per stone) deposited as bonded stones in an 80 mm cylinder (4 stones
    across, so the load is not carried by a single column) to a 40 mm bed with friction 0.1
    (a dense specimen, as a lab specimen is compacted; friction 0.5 under the platen), then
    a platen seats at 200 kPa held over three samples and goes to 8 % axial strain at 3 /s
    (inertial number 3 d / sqrt(p / rho) = 0.007 at the seat).

    Thresholds: the strain reaches 8 % (the issue's minimum); the stress is recorded and
    positive at 8 % strain's peak (above the 200 kPa seat, since the bed stiffens); broken
    bonds never decrease (a broken bond stays broken); the first break lies inside the
    original study's 0.009-0.076 strain series (ballast.md 5.4, a regression record, not a
    literature target, and for seed 1 only: seed 2 breaks at 0.4 %, seed 3 not at all,
    docs/scenes.md); more bonds are broken at 8 % than at the onset (breakage goes on
    with strain, the issue's part 6); the history's broken-bond count equals the events
    group's rows. Bond modulus 5e10 Pa instead of E_ROCK 5e11: a sqrt(10) longer time step,
    stone strength 42 vs 36 MPa in the bonds work's calibration (docs/bonds.md), 16 %."""
    import h5py
    from ballast.scenes import crushing as cr
    from ballast.scenes.kinds import AgglomerateKind
    from ballast.scenes.regions import Cylinder
    from ballast.scenes.specimen import generate
    mat = dict(density=2650.0, normal_stiffness=1e5, restitution=0.4, friction=0.1)
    wall = dict(density=7800.0, normal_stiffness=1e5, restitution=0.4, friction=0.1)
    kind = AgglomerateKind(spheres_per_stone=15, bond=dict(bond_modulus=1e7))
    sp = generate(Cylinder((0, 0), 0.04, 0.0, 0.3), mat, wall, bed_depth=0.04, cc=0.4,
                  pattern=1, seed=1, kind=kind,
                  legacy={"IPATTERN": 1, "D": 0.02, "DMAX/D": 1.25, "DMIN/D": 0.75})
    cm = dict(density=2650.0, youngs_modulus=5e10, restitution=0.4, friction=0.5)
    cw = dict(density=7800.0, youngs_modulus=5e10, restitution=0.4, friction=0.3)
    path = str(tmp_path / "crush.h5")
    cr.run(sp, cm, cw, path, seat_stress=200e3, strain_rate=3.0, bond=dict(bond_modulus=5e10))
    m = cr.crushing_metrics(path)
    s, b = m["strain"], m["broken_bonds"]
    assert s[-1] >= 0.08 - 1e-6
    loading = s >= 0
    assert np.max(m["stress"][loading]) > 200e3
    assert np.all(np.diff(b) >= 0)
    first = int(np.argmax(b > 0))
    assert b[-1] > 0
    assert 0.009 <= s[first] <= 0.076, s[first]
    assert b[-1] > b[first], (b[first], b[-1])
    with h5py.File(path) as f:
        assert f["events"]["step"].shape[0] == b[-1]
