"""Crushing metrics (analysis.crushing) on a synthetic platen record with known answers.

A platen (plane ``platen``) moves down at v = 0.1 m/s, so its travel is u = v t; the specimen
pushes it up with F = K (u - u_s) above the seat u_s = 2 mm, rising to a peak at u = 6 mm and
falling linearly after it (0 below the seat). ``crushing_test`` states h0 = 0.1 m,
area = 5e-3 m^2, seat 2 mm. By hand: strain (u - u_s) / h0, compression positive (the
platen's travel towards the specimen); stress F / area; peak stress K (6 - 2) mm / area at
strain 0.04. The samples are exact float64 arithmetic on the same numbers, so 1e-12 relative.
"""
import json

import h5py
import numpy as np
import pytest

from analysis import crushing as ac
from analysis_runs import write
from fakesim import FakeSim

V, K, US, UP, H0, AREA = 0.1, 1e6, 2e-3, 6e-3, 0.1, 5e-3
DT = 1e-4


def force(u):
    rise = K * (u - US)
    fall = K * (UP - US) - 2 * K * (u - UP)
    return np.where(u < US, 0.0, np.where(u <= UP, rise, np.maximum(fall, 0.0)))


@pytest.fixture(scope="module")
def crush_run(tmp_path_factory):
    def disp(s_, k):
        return [[0, 0, 0], [0, 0, -V * k * DT]]

    def wf(s_, k):
        return [[0, 0, 0], [0, 0, float(force(V * k * DT))]]

    sim = FakeSim(n_walls=1, dt=DT, script={"wall_displacement": disp, "wall_force": wf,
                                             "wall_position": disp})
    sim.scene.add_plane(point=(0, 0, 0.1), normal=(0, 0, -1), material="steel",
                        name="platen")
    path = str(tmp_path_factory.mktemp("crush") / "crush.h5")
    write(sim, path, 1000, every=500, history_every=10)       # u up to 10 mm
    with h5py.File(path, "a") as f:
        f.attrs["crushing_test"] = json.dumps(dict(platen="platen", height=H0, area=AREA,
                                                   seat_displacement=US))
    return path


def test_strain_stress_and_peak_by_hand(crush_run):
    m = ac.crushing_metrics(crush_run)
    t = m["time"].values
    u = V * np.round(t / DT) * DT
    np.testing.assert_allclose(m["strain"].values, (u - US) / H0, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(m["stress"].values, force(u) / AREA, rtol=1e-12, atol=1e-6)
    assert m["strain"].attrs["units"] == "1" and m["stress"].attrs["units"] == "Pa"
    assert m["strain"].values[0] < 0                    # before the seat: negative strain
    p = ac.peak_stress(crush_run)
    assert float(p) == pytest.approx(K * (UP - US) / AREA, rel=1e-12)
    assert p.attrs["strain"] == pytest.approx((UP - US) / H0, rel=1e-12)


def test_characteristic_stress_and_weibull_fit():
    """F_peak / d^2 of a force history; the maximum-likelihood Weibull fit of 4000 strengths
    drawn with m = 2.7, sigma0 = 30 MPa returns them to 4 standard errors (m: 0.78 m / sqrt n
    = 0.033, so 0.14; sigma0: 1.05 / (m sqrt n) = 0.6 %, so 2.5 %)."""
    assert ac.characteristic_stress([0.0, 3.0e3, 5.0e3, 1.0e3], 0.04) == pytest.approx(
        5.0e3 / 0.04 ** 2, rel=1e-15)
    rng = np.random.default_rng(5)
    st = 30e6 * rng.weibull(2.7, 4000)
    m, s0 = ac.weibull_fit(st)
    assert m == pytest.approx(2.7, abs=0.14) and s0 == pytest.approx(30e6, rel=0.025)


def test_not_a_crushing_run(tmp_path):
    sim = FakeSim(n_walls=1)
    path = write(sim, str(tmp_path / "plain.h5"), 20, every=10)
    with pytest.raises(ValueError, match="no 'crushing_test' attribute"):
        ac.crushing_metrics(path)


def test_accessor_gives_the_same_numbers(crush_run):
    import analysis
    run = analysis.open_run(crush_run)
    assert float(run.ballast.peak_stress()) == float(ac.peak_stress(crush_run))
    np.testing.assert_array_equal(run.ballast.crushing_metrics()["strain"].values,
                                  ac.crushing_metrics(crush_run)["strain"].values)
