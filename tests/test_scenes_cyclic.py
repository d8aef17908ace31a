"""Cyclic ballast box: servo tracking, history group, settlement and modulus (ballast.md 3.2-3.3:
settlement grows with N while its rate falls; E_eff = dsigma / (ds_resilient / H), 3.5).

One small bed (about 200 spheres of the TB/T special grade, 0.3 x 0.2 m, 0.15 m deep) is made
once; each run is 6 cycles of 1.5 +- 1 kN at 10 Hz, soft contacts (kn = 1e6 N/m) to keep the
time step large.

The friction and fouling trends (ballast.md 3.3: higher friction -> less settlement; 4.2:
fouled -> more) are in tests/test_scenes_trends.py: counted from t0, as here, the friction
trend is lost in the stone-by-stone scatter under a 0.12 x 0.19 m sleeper (183-stone bed, 6
cycles: 6.6, 4.3, 5.8 and 8.5 mm for mu = 0.2, 0.386, 0.6, 0.9); counted from first contact
on the same bed, it holds (docs/scenes.md, "Measured trends").
"""
import json

import h5py
import numpy as np
import pytest

from analysis.settlement import cycles
from ballast.scenes import cyclic_box as cb
from ballast.scenes.regions import Box
from ballast.scenes.specimen import generate

MAT = dict(density=2700.0, normal_stiffness=1e6, restitution=0.4, friction=0.6,
           rolling_friction=0.2)
WALL = dict(density=7800.0, normal_stiffness=1e6, restitution=0.4, friction=0.4)
PROGRAM = cb.SinusoidLoad(mean=1500.0, amplitude=1000.0, frequency=10.0)
CYCLES = 6


@pytest.fixture(scope="module")
def bed(tmp_path_factory):
    return generate(Box((0, 0, 0), (0.3, 0.2, 0.5)), MAT, WALL, bed_depth=0.15, cc=0.3, seed=1)


def _run(bed, path, mu):
    mat = dict(MAT, friction=mu)
    box = cb.build(bed, mat, WALL, PROGRAM, cycles=CYCLES, seed=1)
    box.run(str(path), samples_per_cycle=40)
    return box, cycles(str(path))


@pytest.fixture(scope="module")
def runs(bed, tmp_path_factory):
    d = tmp_path_factory.mktemp("cyclic")
    out = {}
    for name, mu in (("clean", 0.6),):
        out[name] = _run(bed, d / f"{name}.h5", mu) + (d / f"{name}.h5",)
    return out


def test_servo_holds_the_force(runs):
    """In every cycle, the first included, the rms of F - L is within 5 % of the load
    amplitude (the issue's bound: 2.5 % of the range max L - min L, the tracking_error's unit).
    With the servo derived from the bed (tests/test_box_servo.py; here every 2 steps, cap
    12.3 m/s, never reached) measured 0.16 % in cycle 1, 0.01-0.08 % after, so the bound
    has a margin of 15; the old fixed
    servo (every 5 steps, layers 1, 0.1 m/s) had 11-15 % in the first cycle and 2-3.5 %
    afterwards, so this test used to skip cycle 1 and allow 5 % of the range."""
    for name, (box, m, _) in runs.items():
        te = m["tracking_error"].values
        assert np.all(te < 0.025), (name, te)
        assert box.servo.capped == 0, name


def test_history_resolves_cycles_and_carries_the_load(runs):
    box, m, path = runs["clean"]
    with h5py.File(path) as f:
        info = json.loads(f.attrs["cyclic_test"])
        t = f["history/time"][()]
        load = f["history/load"][()]
    after = t >= info["t0"]
    per_cycle = np.count_nonzero(after) / CYCLES
    assert per_cycle >= 30                        # at least 30 samples resolve each cycle
    # the load variable holds the target L(t - t0) of the program (sampled where set)
    np.testing.assert_allclose(load[after][1:], PROGRAM(t[after][1:] - info["t0"]),
                               atol=1e-6 * PROGRAM.maximum)


def test_settlement_grows_and_its_rate_falls(runs):
    _, m, _ = runs["clean"]
    assert m.attrs["zero"].startswith("end of seating")     # zero at t0, after seating
    assert bool(m["complete"].all())
    s = m["permanent"].values
    assert len(s) == CYCLES
    assert s[-1] > s[0] > 0
    inc = np.diff(np.r_[0.0, s])
    assert inc[0] > np.mean(inc[-3:])             # shakedown: the first cycle settles most
    assert np.mean(inc[1:3]) > 0 and np.all(s[1:] >= s[:-1] - 1e-4)   # no net rebound


def test_effective_elasticity_from_history(runs):
    """From the history group alone: the resilient displacement of every cycle after the
    first is positive and the modulus is (dF / A) / (s_r / H) recomputed by hand from the
    samples, with s_r the peak's settlement against the chord between the two valleys
    (analysis.settlement); the bed stiffness it implies is of the order of the contact
    stiffness times the contacts per layer over the layers (1e5-1e7 N/m for kn = 1e6 N/m).

    By hand: the load recorded is the program L(t - t0), a cosine with its minima at
    t0 + nT, so the valleys of cycle n + 1 are the samples nearest t0 + nT and t0 + (n+1)T
    and its peak the one nearest t0 + (n + 1/2)T (40 samples a cycle: the next sample is
    1 - cos(2 pi / 40) = 1.2 % of the range away). Same float64 numbers: 1e-12 relative.
    Was the rebound from the peak to the lowest force after it, with the measured force:
    that leaves out half the permanent drift of the cycle (the chord correction), so the
    old modulus was larger; the stiffness band 1e5-1e7 N/m holds for both."""
    box, m, path = runs["clean"]
    with h5py.File(path) as f:
        info = json.loads(f.attrs["cyclic_test"])
        t = f["history/time"][()]
        L = f["history/load"][()]
        s = -f["history/wall_displacement"][:, -1, 2]
    T = 1 / PROGRAM.frequency
    n = 2                                          # third cycle, by hand
    t0 = info["t0"]
    v0, p, v1 = (int(np.argmin(np.abs(t - (t0 + x * T)))) for x in (n, n + 0.5, n + 1))
    dF = L[p] - 0.5 * (L[v0] + L[v1])
    s_r = s[p] - 0.5 * (s[v0] + s[v1])
    E = (dF / info["sleeper_area"]) / (s_r / info["bed_depth"])
    assert m["modulus"].values[n] == pytest.approx(E, rel=1e-12)
    assert m.attrs["area"] == info["sleeper_area"] and m.attrs["depth"] == info["bed_depth"]
    assert np.all(m["resilient"].values[1:] > 0)
    k = m["stiffness"].values[1:]
    assert np.all((k > 1e5) & (k < 1e7)), k


def test_load_programs():
    """Sinusoid: mean and amplitude as set; train: one car per period, peak where two axles of
    neighbouring bogies overlap, never below the preload."""
    t = np.linspace(0, 1.0, 10001)
    L = PROGRAM(t)
    assert L.min() == pytest.approx(500.0, abs=1e-6) and L.max() == pytest.approx(2500.0,
                                                                                   rel=1e-6)
    tr = cb.TrainLoad(peak=20e3, base=2e3, speed=50.0)
    assert tr.frequency == pytest.approx(2.0)
    y = tr(np.linspace(0, 0.5, 5001))
    assert y.min() >= 2e3 - 1e-9
    np.testing.assert_allclose(tr(0.123), tr(0.123 + 0.5))
    with pytest.raises(Exception, match="amplitude"):
        cb.SinusoidLoad(mean=1.0, amplitude=2.0, frequency=1.0)
