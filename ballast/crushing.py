"""Single-stone crushing between two platens, and the calibrated default stone strength.

`crush` squeezes one agglomerate between a fixed floor and a platen moving down at constant
speed and records the platen force against its displacement; the characteristic stress
``sigma = F_peak / d^2`` (McDowell & Amon 2000; d the stone's equivalent diameter) and the
Weibull fit of a population are analysis (`analysis.crushing.characteristic_stress`,
`analysis.crushing.weibull_fit`).

Default strengths (`stone_bond_strength`): bond strengths follow the weakest-link size law
``sigma_bond(d) = SIGMA_BOND_40 (d / 40 mm)^(-3/M_STONE)`` with Weibull scatter of modulus
``M_BOND`` between bonds; geometrically similar stones (sphere size proportional to the stone
size) then carry the size law into the stone strengths (docs/bonds.md, "Calibration").

Example
-------
>>> from ballast.crushing import crush_population
>>> res = crush_population(0.04, 2, seed=1, spheres_per_stone=40)   # two 40 mm stones
>>> len(res), all(r.force.max() > 0 for r in res)    # force curves [N]; metrics: analysis
(2, True)
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .agglomerate import SphereShape, add_agglomerate, build_stone

#: target Weibull modulus of stone strength: the middle of 2.35 (Chen, Liu, Hu & Gao 2023,
#: *Sustainability* 15:16363, diametral tests on ballast) and 3 (Lim, McDowell & Collop 2004,
#: *Granular Matter* 6:229-237); docs/bonds.md
M_STONE = 2.7
#: Weibull modulus of the bond strengths inside a stone. The stone modulus depends on it only
#: weakly (60-sphere stones bonded at gap 0.1, 300 stones each: 2.25 / 2.38 / 2.44 for M_BOND
#: 4 / 8 / 20) and strongly on the stones' bond coordination (`CRUSH_GAP`), docs/bonds.md
M_BOND = 4.0
#: gap tolerance [fraction of the smaller radius] of the calibrated stones' bonds: 0.3 gives
#: 6.2 bonds per sphere and a stone Weibull modulus of 2.70 +- 0.09 (500 stones of 40 mm),
#: the middle of the published 2.35-3; the builder's 0.1 (4.9 per sphere) gives 2.25 +- 0.11
CRUSH_GAP = 0.3
#: mean bond strength [Pa] of a 40 mm stone (bonds of other sizes follow the size law of
#: `stone_bond_strength`). The reference data give m and the size law, not an absolute level:
#: this is a chosen default (209.4 MPa), the level the crushing scene (docs/scenes.md) was set
#: up with, where it was written as a 20 MPa stone over the earlier ratio 0.0955
SIGMA_BOND_40 = 20e6 / 0.0955
#: calibrated ratio sigma37(stone) / mean bond strength for the default stones (60 spheres,
#: radii 0.6-1 r0, solid fraction 0.55, bonds at CRUSH_GAP, E_ROCK, mu = 0.5, M_BOND = 4,
#: platen at 10 d/s): 0.1496 over 500 stones of 40 mm (seeds 31-33, 41, 42), 0.1484 over 200
#: (seeds 51, 52; benchmarks/crushing_calibration.py, docs/bonds.md)
STONE_TO_BOND = 0.149
#: characteristic (37 %) stress F/d^2 [Pa] of a default 40 mm stone (31.2 MPa)
SIGMA37_40 = STONE_TO_BOND * SIGMA_BOND_40
#: bond modulus and contact Young's modulus of the crushing agglomerates [Pa]. A DEM
#: parameter, 10x granite's modulus: the stones must stay brittle (bond strain at break
#: below 1e-3); at 5e10 Pa with bond strengths of 380 MPa the failure turns ductile and the
#: Weibull modulus falls to about 1.4 (docs/bonds.md)
E_ROCK = 5e11


def stone_bond_strength(d):
    """Default mean bond strength [Pa] of a stone of equivalent diameter d [m]."""
    return SIGMA_BOND_40 * (d / 0.04) ** (-3.0 / M_STONE)


@dataclass
class CrushResult:
    """``displacement`` [m] and ``force`` [N] of the platen, ``diameter`` d [m], bonds broken
    at the end, bond count (metrics: `analysis.crushing`)."""

    displacement: np.ndarray
    force: np.ndarray
    diameter: float
    broken: int
    n_bonds: int


def crush(stone, tensile_strength, shear_strength=None, strength_scatter=None, seed=1,
          speed=None, youngs_modulus=E_ROCK, density=2650.0, friction=0.5, record_every=20,
          max_strain=0.15, drop=0.5, local_damping=0.2, threads=None):
    """Crush ``stone`` (a `Stone`) between a fixed floor and a platen moving down at ``speed``
    [m/s] (default 10 d per second: about 40 elastic wave transits of the stone before the
    peak, so the test is quasi-static). Bond strengths [Pa] as `add_agglomerate`.

    Stops once the force has fallen below ``drop`` times its peak after at least 20 % more
    displacement than at the peak, or at ``max_strain`` of d. Returns a `CrushResult`.
    """
    import ballast
    d = stone.size
    speed = 10.0 * d if speed is None else float(speed)
    sc = ballast.Scene(gravity=(0, 0, 0))
    sc.add_material("rock", density=density, youngs_modulus=youngs_modulus, restitution=0.3,
                    friction=friction)
    sc.add_material("steel", density=7800.0, youngs_modulus=10 * youngs_modulus,
                    restitution=0.3, friction=friction)
    add_agglomerate(sc, stone, (0, 0, 0), "rock", tensile_strength=tensile_strength,
                    shear_strength=shear_strength or tensile_strength,
                    strength_scatter=strength_scatter, seed=seed,
                    bond_modulus=youngs_modulus)
    z = stone.centers[:, 2]
    lo = float(np.min(z - stone.radii))
    hi = float(np.max(z + stone.radii))
    sc.add_plane((0, 0, lo), (0, 0, 1), "steel", name="floor")
    sc.add_plane((0, 0, hi), (0, 0, -1), "steel", name="platen",
                 motion=ballast.ConstantVelocity((0, 0, -speed)))
    sim = ballast.Simulation(sc, seed=seed, local_damping=local_damping, threads=threads,
                             progress=False, impact_velocity=max(1.0, speed))
    disp, force = [0.0], [0.0]
    peak = [0.0, 0.0]
    done = [False]

    def record(s):
        u = -float(s.walls["platen"].displacement[2])
        f = float(s.walls["platen"].force[2])
        disp.append(u)
        force.append(f)
        if f > peak[0]:
            peak[0], peak[1] = f, u
        if (peak[0] > 0 and f < drop * peak[0] and u > 1.2 * peak[1]) or u > max_strain * d:
            done[0] = True

    sim.add(ballast.Callback(record, ballast.Periodic(record_every)))
    chunk = record_every * 50
    while not done[0]:
        sim.run(steps=chunk)
    return CrushResult(np.array(disp), np.array(force), d, int(sim.bonds.n_broken),
                       sim.n_bonds)


def crush_population(d, n, seed=1, spheres_per_stone=60, strength=None, m_bond=None,
                     gap_tolerance=CRUSH_GAP, **kw):
    """Crush ``n`` stones of equivalent diameter d [m] (spherical shape, radii in
    [0.6, 1] r0 with r0 set for about ``spheres_per_stone`` spheres), the bond strengths
    from `stone_bond_strength` with Weibull scatter ``M_BOND``, bonds between spheres whose gap
    is at most ``gap_tolerance`` of the smaller radius; returns the `CrushResult` list.
    """
    # radii scale with d (geometrically similar stones)
    frac = 0.55
    r_mean3 = frac * (d / 2) ** 3 / spheres_per_stone       # mean r^3
    r0 = (r_mean3 / 0.544) ** (1 / 3)                        # <r^3> of U(0.6, 1) r0 is 0.544 r0^3
    out = []
    sigma = stone_bond_strength(d) if strength is None else strength
    mb = M_BOND if m_bond is None else m_bond
    for k in range(n):
        stone = build_stone(SphereShape(d / 2), 0.6 * r0, r0, seed=seed * 1000 + k,
                            fraction=frac, gap_tolerance=gap_tolerance)
        out.append(crush(stone, sigma, strength_scatter=("weibull", mb),
                         seed=seed * 1000 + k, **kw))
    return out
