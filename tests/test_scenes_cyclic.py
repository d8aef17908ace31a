"""Cyclic ballast box: servo tracking, history group, settlement and modulus, friction and
fouling trends (ballast.md 3.3: higher friction -> less settlement; 3.3-3.4 and 4.2: fouled
beds settle more; settlement grows with N while its rate falls).

One small bed (about 200 spheres of the TB/T special grade, 0.3 x 0.2 m, 0.15 m deep) is made
once; each run is 6 cycles of 1.5 +- 1 kN at 10 Hz, soft contacts (kn = 1e6 N/m) to keep the
time step large. Fouling is the implicit model (friction lowered with VCI, sand.implicit_friction);
explicit sand is exercised in test_scenes_sand.py.
"""
import copy
import json

import h5py
import numpy as np
import pytest

from ballast.scenes import cyclic_box as cb
from ballast.scenes.regions import Box
from ballast.scenes.sand import implicit_friction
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
    return box, cb.cycle_metrics(str(path))


@pytest.fixture(scope="module")
def runs(bed, tmp_path_factory):
    d = tmp_path_factory.mktemp("cyclic")
    out = {}
    for name, mu in (("clean", 0.6), ("high_friction", 0.9),
                     ("fouled", implicit_friction(0.6, 40.0))):
        out[name] = _run(bed, d / f"{name}.h5", mu) + (d / f"{name}.h5",)
    return out


def test_servo_holds_the_force(runs):
    """After the first cycle (the transient of a just-seated bed), the rms of F - L over each
    cycle is below 10 % of the load range (measured 4-6 % on this 200-stone bed: single
    stones slipping and rattling under the sleeper make the force jump faster than a servo
    updating every 5 steps at <= 0.1 m/s can follow)."""
    for name, (box, m, _) in runs.items():
        assert np.all(m["tracking_error"][1:] < 0.10), (name, m["tracking_error"])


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
    s = m["settlement"]
    assert len(s) == CYCLES
    assert s[-1] > s[0] > 0
    inc = np.diff(np.r_[0.0, s])
    assert inc[0] > np.mean(inc[-3:])             # shakedown: the first cycle settles most


def test_effective_elasticity_from_history(runs):
    """Resilient displacement > 0 in every cycle after the first; the modulus is the
    stiffness times bed depth over sleeper area (E_eff = dsigma / (ds / H), ballast.md 3.5)
    and rises with the cycles (ballast.md 3.3: the deformation modulus rises with N)."""
    box, m, _ = runs["clean"]
    r = m["resilient"][1:]
    assert np.all(r > 0)
    np.testing.assert_allclose(m["modulus"], m["stiffness"] * box.bed_depth / box.sleeper_area,
                               rtol=1e-12)
    assert np.mean(m["modulus"][-2:]) > m["modulus"][1]


def test_friction_and_fouling_trends(runs):
    """ballast.md 3.3: higher friction -> less settlement; 4.2: fouled (lower friction,
    implicit VCI 40 %) -> more settlement than clean, under the same load."""
    s = {k: v[1]["settlement"][-1] for k, v in runs.items()}
    assert s["high_friction"] < s["clean"] < s["fouled"], s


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
