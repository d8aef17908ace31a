"""Calibration of the default stone strength: Weibull modulus and size law of crushed stones.

Crushes populations of default stones (`ballast.crushing.crush_population`: spherical stones of
about 60 bonded spheres, bond strengths from `stone_bond_strength(d)` with Weibull scatter
M_BOND) at each size and prints, per size, the fitted Weibull modulus m with its bootstrap
standard error, the 37 % strength sigma37 [MPa] and its ratio to the mean bond strength, then
the log-log slope of sigma37 against d (target -3/M_STONE) and the m of the size-normalised
pooled strengths. Seeds are blocks of stones (stone k of seed s is seeded s * 1000 + k), so
every figure is reproducible. Settings of the stones can be varied to repeat the calibration
table of docs/bonds.md ("Crushing and calibration").

    PYTHONPATH=. python benchmarks/crushing_calibration.py --sizes 0.04 --stones 100 \\
        --seeds 31 32 33 41 42 [--gap 0.3] [--spheres 60] [--m-bond 4] [--workers 2]

Target (ballast.md 5.3 and 5.4): m about 2.35-3, sigma37 proportional to d^(-3/m).
"""
import argparse
import os
from concurrent.futures import ProcessPoolExecutor

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
import numpy as np  # noqa: E402

from analysis.crushing import characteristic_stress, weibull_fit  # noqa: E402
from ballast import crushing  # noqa: E402


def _block(args):
    d, n, seed, spheres, m_bond, gap = args
    res = crushing.crush_population(d, n, seed=seed, spheres_per_stone=spheres, m_bond=m_bond,
                                    gap_tolerance=gap, threads=1)
    return d, np.array([characteristic_stress(r.force, r.diameter) for r in res])


def _fit(st, rng, boot=200):
    m, s0 = weibull_fit(st)
    se = np.std([weibull_fit(rng.choice(st, len(st)))[0] for _ in range(boot)])
    return m, se, s0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", type=float, nargs="+", default=[0.03, 0.04, 0.06],
                    help="stone diameters [m]")
    ap.add_argument("--stones", type=int, default=100, help="stones per size and seed")
    ap.add_argument("--seeds", type=int, nargs="+", default=[51, 52])
    ap.add_argument("--spheres", type=int, default=60, help="spheres per stone")
    ap.add_argument("--m-bond", type=float, default=crushing.M_BOND,
                    help="Weibull modulus of the bond strengths")
    ap.add_argument("--gap", type=float, default=crushing.CRUSH_GAP,
                    help="bond gap tolerance [fraction of the smaller radius]")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    a = ap.parse_args()
    jobs = [(d, a.stones, s, a.spheres, a.m_bond, a.gap) for d in a.sizes for s in a.seeds]
    with ProcessPoolExecutor(a.workers) as ex:
        out = list(ex.map(_block, jobs))
    rng = np.random.default_rng(0)
    print(f"stones of {a.spheres} spheres, bonds at gap {a.gap}, M_BOND {a.m_bond}, "
          f"E {crushing.E_ROCK:g} Pa; seeds {a.seeds}, {a.stones} stones per seed")
    s37, pooled = [], []
    for d in a.sizes:
        st = np.concatenate([x for dd, x in out if dd == d])
        m, se, s0 = _fit(st, rng)
        s37.append(s0)
        pooled.append(st * (d / 0.04) ** (3.0 / crushing.M_STONE))
        print(f"  d = {1e3 * d:5.1f} mm: {len(st)} stones, m = {m:.2f} +- {se:.2f}, "
              f"sigma37 = {s0 / 1e6:.2f} MPa = {s0 / crushing.stone_bond_strength(d):.4f} "
              f"x mean bond strength")
    if len(a.sizes) > 1:
        slope = np.polyfit(np.log(a.sizes), np.log(s37), 1)[0]
        m, se, s0 = _fit(np.concatenate(pooled), rng)
        print(f"  log-log slope of sigma37 against d: {slope:.2f} (target "
              f"{-3.0 / crushing.M_STONE:.2f}); pooled, normalised to 40 mm: m = {m:.2f} +- "
              f"{se:.2f}, sigma37 = {s0 / 1e6:.2f} MPa (default {crushing.SIGMA37_40 / 1e6:.2f})")


if __name__ == "__main__":
    main()
