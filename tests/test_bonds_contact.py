"""Contact bonds (legacy BOND_MODEL = C): force only, strengths as forces, no rolling resistance.

The pair of bondpair.py with a contact bond of kn = 1.5708e7 N/m, ks = 6.2832e6 N/m (the
parallel bond's kn A and ks A) and strengths 200 N (tension) and 150 N (shear). Prescribed
motion as in test_bonds_pair.py, increments 0.1 % of the break force (tolerance: one
increment, verification.md 5.2).
"""
import math

import numpy as np
import pytest

import ballast
from bondpair import A, R, Driver, pair_scene

KN_C, KS_C = 1.5708e7, 6.2832e6
FT, FS = 200.0, 150.0


def _sim(**kw):
    sc = pair_scene(model="contact", strengths=(FT, FS), stiff=(KN_C, KS_C), **kw)
    return ballast.Simulation(sc, threads=1, progress=False, dt=1e-6)


def _until_break(sim, v, w, limit=3000):
    d = Driver(sim)
    before = None
    for _ in range(limit):
        if not sim.bonds.intact[0]:
            return before
        before = (sim.bonds.force[0].copy(), sim.bonds.stresses())
        d.step(v, w)
    raise AssertionError("no break")


def test_contact_bond_breaks_in_tension_at_its_force():
    sim = _sim()
    du = FT / KN_C / 1000
    v = np.array([[0, 0, 0], [du / sim.dt, 0, 0]])
    f_before, _ = _until_break(sim, v, np.zeros((2, 3)))
    inc = KN_C * du
    assert -f_before[0] < FT <= -f_before[0] + inc * (1 + 1e-9)
    ev = sim.bond_events
    assert ev["mode"].tolist() == [0]
    # the event's stress is the force over pi Rb^2 (documented), here >= FT / A
    assert ev["normal_stress"][0] == pytest.approx(FT / A, rel=2e-3)
    assert np.all(sim.spheres.force == 0)


def test_contact_bond_breaks_in_shear_at_its_force():
    sim = _sim()
    du = FS / KS_C / 1000
    v = np.array([[0, 0, 0], [0, 0, du / sim.dt]])
    _, (sig, tau) = _until_break(sim, v, np.zeros((2, 3)))
    inc = KS_C * du
    assert tau[0] * A < FS <= tau[0] * A + inc * (1 + 1e-6)
    assert sim.bond_events["mode"].tolist() == [1]


def test_contact_bond_has_no_rolling_resistance():
    # roll sphere 1 over sphere 0 about the contact point (contact point at rest). A parallel
    # bond resists with kn I theta; an intact contact bond carries no moment, and the pair's
    # ordinary contact (here with rolling friction 0.5, which would resist) is replaced by the
    # bond while it holds, so the torque on sphere 1 stays exactly zero.
    om = np.array([0, 0, 200.0])
    res = {}
    for model in ("contact", "parallel"):
        sc = pair_scene(model=model, strengths=(math.inf, math.inf),
                        stiff=(KN_C, KS_C) if model == "contact" else (5e10, 2e10),
                        rolling_friction=0.5, friction=0.5)
        sim = ballast.Simulation(sc, threads=1, progress=False, dt=1e-6)
        d = Driver(sim)
        for _ in range(100):
            x = sim.spheres.position
            n = (x[1] - x[0]) / np.linalg.norm(x[1] - x[0])
            aj = np.linalg.norm(x[1] - x[0]) / 2
            d.step(np.array([[0, 0, 0], aj * np.cross(om, n)]), np.array([[0, 0, 0], om]))
        res[model] = (sim.spheres.torque[1].copy(), sim.bonds.moment[0].copy(),
                      sim.bonds.force[0].copy())
    t, m, f = res["contact"]
    assert np.all(m == 0)
    # the driver steps along the tangent of the rolling circle, which stretches the pair by
    # (v dt)^2/(2 aj) per step: 2e-8 m in all, a 0.3 N normal force. It lies along n and
    # makes no torque: what torque there is stays below 1e-7 of the parallel bond's moment
    assert np.linalg.norm(f) <= 0.01 * FS
    assert np.linalg.norm(t) <= 1e-7 * abs(res["parallel"][0][2])
    theta = 200.0 * 100 * 1e-6
    assert abs(res["parallel"][0][2]) == pytest.approx(5e10 * math.pi * R ** 4 / 4 * theta,
                                                       rel=1e-3)


def test_broken_contact_bond_hands_over_to_the_contact_law():
    # sphere 1 free, loaded by external forces and settled by local damping. While intact,
    # the contact bond replaces the pair's ordinary contact: a 100 N push compresses it by
    # 100 N / kn_bond (kn_bond = 2 Kn here, so the two are told apart) and no contact is
    # listed. Once broken in tension, the same push gives the contact law's 100 N / Kn.
    # Tolerance 0.1 % (static equilibrium reached by the damping to much better than that).
    kn_bond = 2 * 1.5707963267948966e7
    kn_law = 1.5707963267948966e7     # pi E R/2 per body, Kn = 2 k k/(k + k) = k
    sc = pair_scene(model="contact", fixed=(True, False), strengths=(FT, FS),
                    stiff=(kn_bond, KS_C))
    sim = ballast.Simulation(sc, threads=1, progress=False, local_damping=0.7)
    sim.spheres.external_force[1] = [-100.0, 0, 0]
    sim.run(steps=6000)
    delta = 2 * R - sim.spheres.position[1, 0]
    assert delta == pytest.approx(100.0 / kn_bond, rel=1e-3)
    assert len(sim.contacts()["i"]) == 0
    sim.spheres.external_force[1] = [250.0, 0, 0]
    while sim.bonds.intact[0]:
        sim.run(steps=10)
    assert sim.bond_events["mode"].tolist() == [0]
    sim.spheres.external_force[1] = [-100.0, 0, 0]
    sim.run(steps=20000)
    delta = 2 * R - sim.spheres.position[1, 0]
    assert delta == pytest.approx(100.0 / kn_law, rel=1e-3)
    c = sim.contacts()
    assert len(c["i"]) == 1 and not c["bonded"][0]
