"""Crushing test: the fcc agglomerate layout, and a small platen run end to end.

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


def crushing_curve(path, seed=1):
    """The CI crushing test of docs/scenes.md ("Crushing") for ``seed``, run to ``path``;
    returns `analysis.crushing.crushing_metrics` of the run (also used to check other seeds
    by hand)."""
    from analysis.crushing import crushing_metrics
    from ballast.scenes import crushing as cr
    from ballast.scenes.kinds import AgglomerateKind
    from ballast.scenes.regions import Cylinder
    from ballast.scenes.specimen import generate
    mat = dict(density=2650.0, normal_stiffness=1e5, restitution=0.4, friction=0.1)
    wall = dict(density=7800.0, normal_stiffness=1e5, restitution=0.4, friction=0.1)
    kind = AgglomerateKind(spheres_per_stone=15, bond=dict(bond_modulus=1e7))
    sp = generate(Cylinder((0, 0), 0.04, 0.0, 0.3), mat, wall, bed_depth=0.04, cc=0.4,
                  pattern=1, seed=seed, kind=kind,
                  legacy={"IPATTERN": 1, "D": 0.02, "DMAX/D": 1.25, "DMIN/D": 0.75})
    sp = cr.level(sp, mat, wall, stress=3e3, friction=0.0, seed=seed)
    cm = dict(density=2650.0, youngs_modulus=5e10, restitution=0.4, friction=0.8)
    cw = dict(density=7800.0, youngs_modulus=5e10, restitution=0.4, friction=0.4)
    cr.run(sp, cm, cw, path, seat_stress=200e3, strain_rate=3.0, seed=seed,
           bond=dict(bond_modulus=5e10))
    return crushing_metrics(path)


def broken_at(m, strain):
    """Broken bonds at the last history sample at or below ``strain``."""
    s, b = m["strain"].values, m["broken_bonds"].values
    return int(b[np.flatnonzero(s <= strain)[-1]])


def test_crushing_broken_bonds_rise_with_strain(tmp_path):
    """End to end with the calibrated default bond strengths (ballast.crushing
    stone_bond_strength(d), Weibull scatter M_BOND; no override): bonded agglomerates of
    15-25 mm (15 spheres per stone) deposited as bonded stones in an 80 mm cylinder to a
    40 mm bed (friction 0.1), compacted and levelled by a plate at 3 kPa with friction 0
    (`crushing.level`: otherwise the platen bears on the one to three highest stones and
    the breaks come in one or two bursts), then loaded with friction 0.8 between stones
    (UOW, ballast.md 2.3: 0.5-0.8) and 0.4 on the steel (the table's default): a platen
    seats at 200 kPa over three samples and goes to 8 % axial strain at 3 /s (inertial
    number 3 d / sqrt(p / rho) = 0.007 at the seat, less as the stress rises: quasi-static).

    Measured (docs/scenes.md, seeds 1 / 2 / 3 / 4 / 5, commit 202a2fc; the test runs seed
    1): first break at 1.01 / 1.12 / 1.40 / 1.04 / 1.52 % strain; broken bonds at 2 / 4 / 6 /
    8 % 2 / 32 / 80 / 92, 2 / 23 / 82 / 109, 12 / 42 / 81 / 97, 24 / 37 / 52 / 67,
    6 / 49 / 68 / 125; breaks in all seven 1 %-bins from 1 to 8 % for each seed; peak
    stress 33.4 / 37.9 / 32.4 / 11.1 / 40.5 MPa. Thresholds (set when all five seeds passed
    them with room; seed 4, the smallest bed, now misses the two marked *, docs/scenes.md):
    the strain reaches 8 % (the issue's minimum); broken bonds never decrease (a broken bond
    stays broken) and equal the events group's rows; breakage is a curve over the original
    study's 0.009-0.076 series (ballast.md 5.4, a regression record): bonds break in at
    least 6 of the 7 one-%-bins between 1 and 8 % (7 for every seed), at least 40 bonds
    are broken at 8 % (67-125), at most a quarter of them by 2 %* (0.02-0.12; seed 4 0.36:
    not one early burst), more between 4 and 8 % than between 0 and 4 %* (the curve does
    not flatten: 60 / 86 / 55 / 30 / 76 against 32 / 23 / 42 / 37 / 49) and the rank
    correlation of broken bonds with strain is above 0.9 (0.995-0.997); the first break lies
    below 3 % (1.0-1.5 %); the peak stress exceeds the seat's 200 kPa (the bed stiffens). Cost:
    46 s CPU."""
    import h5py
    from scipy.stats import spearmanr
    path = str(tmp_path / "crush.h5")
    m = crushing_curve(path, seed=1)
    s, b = m["strain"].values, m["broken_bonds"].values
    assert s[-1] >= 0.08 - 1e-6
    loading = s >= 0
    from analysis.crushing import peak_stress
    assert float(peak_stress(path)) > 200e3
    assert np.all(np.diff(b) >= 0)
    with h5py.File(path) as f:
        assert f["events"]["step"].shape[0] == b[-1]
    at = {e: broken_at(m, e / 100) for e in range(0, 9)}
    bins = [at[e + 1] - at[e] for e in range(1, 8)]
    assert sum(n > 0 for n in bins) >= 6, bins
    assert at[8] >= 40, at
    assert at[2] <= 0.25 * at[8], at
    assert at[8] - at[4] > at[4] - at[0], at
    assert spearmanr(s[loading], b[loading]).correlation > 0.9
    first = s[int(np.argmax(b > 0))]
    assert first < 0.03, first


def test_level_rejects_bad_input():
    """`crushing.level` needs an agglomerate specimen and a friction >= 0 (clear errors)."""
    from types import SimpleNamespace
    from ballast.errors import InputError
    from ballast.scenes.crushing import level
    with pytest.raises(InputError, match="agglomerate"):
        level(SimpleNamespace(kind=None), {}, {})
    agg = SimpleNamespace(kind=SimpleNamespace(name="agglomerate"))
    with pytest.raises(InputError, match="friction"):
        level(agg, {}, {}, friction=-0.1)
    with pytest.raises(InputError, match="stress"):
        level(agg, {}, {}, stress=0.0)
