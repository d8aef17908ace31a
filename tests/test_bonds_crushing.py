"""Single-stone crushing and the strength statistics of a population (ballast.md 5.3, 5.4).

Targets: the defaults are calibrated to a stone Weibull modulus of 2.35-3 (ballast.md 5.3,
the "scene default" line of 5.4; its validation band is the wider 2-4) and a 37 % strength
that falls with size as d^(-3/m); 40 mm stones have sigma37 = SIGMA37_40 (docs/bonds.md,
"Crushing and calibration").
"""

import numpy as np
import pytest

from analysis.crushing import characteristic_stress, peak_force, weibull_fit
from ballast.agglomerate import SphereShape, build_stone
from ballast.crushing import M_STONE, SIGMA37_40, crush, crush_population, stone_bond_strength


def test_single_stone_force_displacement_and_peak():
    stone = build_stone(SphereShape(0.02), 0.0029, 0.0049, seed=1)
    r = crush(stone, stone_bond_strength(0.04), strength_scatter=("weibull", 4.0), seed=1)
    k = int(np.argmax(r.force))
    fp = peak_force(r.force)
    # loading branch rises, then the stone fails: force falls to half the peak or less
    assert k > 5 and r.force[-1] <= 0.5 * fp
    assert np.all(np.diff(r.displacement) > 0)
    assert characteristic_stress(r.force, r.diameter) == pytest.approx(fp / 0.04 ** 2,
                                                                       rel=1e-12)
    assert r.diameter == pytest.approx(0.04, rel=1e-12)
    assert 0 < r.broken < r.n_bonds
    # initial stiffness positive and the curve below the peak roughly linear (brittle stone)
    assert r.force[k // 2] == pytest.approx(fp * r.displacement[k // 2]
                                            / r.displacement[k], rel=0.5)


def test_population_weibull_modulus_and_size_effect():
    # 20 stones at each of 30, 40 and 60 mm (the calibration used 500 at 40 mm: m = 2.70 +-
    # 0.09). Tolerances from the sampling error of the maximum-likelihood fit: sigma0 of 20
    # stones to about 1.05/(m sqrt n) = 9 %, so the log-log slope over the three sizes to
    # 0.09/sqrt(sum (ln d - mean)^2) = 0.20 (we allow 0.45); m of the 60 pooled size-normalised
    # strengths to 0.78 m/sqrt(n) = 0.27, so it must lie in the calibration band 2.35-3
    # widened by that; their sigma0 to 5 %, so within 15 % of SIGMA37_40.
    sizes = (0.03, 0.04, 0.06)
    s37, pooled = [], []
    for d in sizes:
        st = np.array([characteristic_stress(r.force, r.diameter)
                       for r in crush_population(d, 20, seed=3)])
        m, s0 = weibull_fit(st)
        s37.append(s0)
        pooled.extend(st * (d / 0.04) ** (3.0 / M_STONE))
    slope = np.polyfit(np.log(sizes), np.log(s37), 1)[0]
    assert slope == pytest.approx(-3.0 / M_STONE, abs=0.45), (slope, s37)
    assert s37[0] > s37[1] > s37[2]
    m, s0 = weibull_fit(pooled)
    assert 2.35 - 0.27 <= m <= 3.0 + 0.27, m
    # the calibrated 40 mm strength (pooled, normalised to 40 mm), to the sampling error
    assert s0 == pytest.approx(SIGMA37_40, rel=0.15), s0
