"""Parallel-bond pair tests PB-1..PB-4, combined loading and PB-6 (verification.md 5.2, 5.4),
for parallel and cohesive bonds.

Numbers of the pair (bondpair.py): kn A = 1.5708e7 N/m, ks A = 6.2832e6 N/m,
kn I = 392.70 N m/rad, ks J = 314.16 N m/rad; breaks at F = 314.16 N (tension and shear),
M = 0.7854 N m (bending), M = 1.5708 N m (twist).

Tolerances (from verification.md 5.2): stiffness 0.1 %; the break load within one load
increment, and the increments are chosen at 0.1 % of the break load (< 0.5 %). With prescribed
motion the bond law is linear in the increments, so the stiffness agrees to rounding plus the
second-order geometry of the test (a shear or bending displacement of 5e-5 m over L = 0.02 m
turns the bond axis by 2.5e-3 rad: effects of order 1e-5), far inside 0.1 %.
"""
import math

import numpy as np
import pytest

import ballast
from bondpair import (A, I, J, KN, KS, L, R, RHO, SIG_C, TAU_C, Driver, pair_scene,
                      run_until_break)

F_BREAK = SIG_C * A            # 314.16 N
M_BEND = SIG_C * I / R         # 0.7854 N m
M_TWIST = TAU_C * J / R        # 1.5708 N m


def test_reference_numbers():
    # the figures of verification.md 5.2, to the digits printed there
    assert KN * A == pytest.approx(1.5708e7, rel=1e-4)
    assert KN * I == pytest.approx(392.70, rel=1e-4)
    assert KS * J == pytest.approx(314.16, rel=1e-4)
    assert F_BREAK == pytest.approx(314.16, rel=1e-4)
    assert M_BEND == pytest.approx(0.7854, rel=1e-4)
    assert M_TWIST == pytest.approx(1.5708, rel=1e-4)


# The driven tests run for the parallel bond and for the cohesive bond, which is a parallel bond
# in every formula but replaces the pair's contact law while intact: the pair only touches (no
# overlap, friction 0), so the two must give the same numbers.
@pytest.fixture(params=["parallel", "cohesive"])
def model(request):
    return request.param


def _sim(model="parallel", **kw):
    # both spheres held and driven: no free mode sets a time step, so give the one the free
    # pair would get (about 1e-6 s); the driven tests do not depend on it
    return ballast.Simulation(pair_scene(model=model, **kw), threads=1, progress=False, dt=1e-6)


def test_pb1_axial_stiffness_and_tensile_break(model):
    sim = _sim(model)
    du = F_BREAK / (KN * A) / 1000           # 0.1 % of the break load per step
    v = np.array([[0, 0, 0], [du / sim.dt, 0, 0]])
    w = np.zeros((2, 3))
    d = Driver(sim)
    for _ in range(300):
        d.step(v, w)
    u = sim.spheres.position[1, 0] - L
    fb = sim.bonds.force[0]
    assert fb[0] == pytest.approx(-KN * A * u, rel=1e-3)        # pulls sphere 1 back
    # what the integrator sees: the force on the held spheres is the bond's (no contact)
    assert np.allclose(sim.spheres.force[1], fb, rtol=0, atol=1e-9 * F_BREAK)
    assert np.allclose(sim.spheres.force[0], -fb, rtol=0, atol=1e-9 * F_BREAK)
    sigma, tau = sim.bonds.stresses()
    assert sigma[0] == pytest.approx(KN * u, rel=1e-9) and tau[0] == pytest.approx(0, abs=1e-6)

    sim = _sim(model)
    (f_before, _), steps = run_until_break(sim, lambda k: (v, w), 2000)
    inc = KN * A * du
    assert -f_before[0] < F_BREAK <= -f_before[0] + inc * (1 + 1e-9)
    assert inc <= 0.005 * F_BREAK
    ev = sim.bond_events
    assert list(ev["mode"]) == [0] and list(ev["bond"]) == [0]
    assert ev["normal_stress"][0] >= SIG_C and ev["normal_stress"][0] < SIG_C * 1.005
    # zero force on the break step and the next
    assert np.all(sim.bonds.force == 0) and np.all(sim.spheres.force == 0)
    Driver(sim).step(v, w)
    assert np.all(sim.spheres.force == 0) and np.all(sim.spheres.torque == 0)


def test_pb1_force_controlled_with_local_damping():
    # sphere 1 free, loaded by an external force and settled by Cundall local damping: the
    # static extension must be F/(kn A) (0.1 %); a slow ramp in 0.25 % steps breaks the bond
    # within one step of 314.16 N (a dynamic overshoot can only make it break one step early)
    sc = pair_scene(fixed=(True, False))
    sim = ballast.Simulation(sc, threads=1, progress=False, local_damping=0.7)
    sim.spheres.external_force[1] = [150.0, 0, 0]
    sim.run(steps=4000)
    u = sim.spheres.position[1, 0] - L
    assert u == pytest.approx(150.0 / (KN * A), rel=1e-3)
    assert np.linalg.norm(sim.spheres.velocity[1]) < 1e-6
    # each increment overshoots by sqrt((1 - alpha)/(1 + alpha)) = 0.42 of itself, less
    # than one increment, so the ramp (from 150 N) breaks the bond at the right increment
    inc = 0.0025 * F_BREAK
    f = 150.0
    while sim.bonds.intact[0]:
        sim.spheres.external_force[1] = [f, 0, 0]
        sim.run(steps=400)
        f += inc
    f_break = f - inc
    assert F_BREAK - inc <= f_break < F_BREAK + inc
    assert sim.bond_events["mode"].tolist() == [0]


def test_local_damping_decay_per_half_cycle():
    # Cundall damping on a linear spring: the force is (1 - alpha) f moving towards
    # equilibrium and (1 + alpha) f moving away, so each half cycle the amplitude shrinks by
    # sqrt((1 - alpha)/(1 + alpha)) and the first peak is v0 sqrt(m/((1 + alpha) k)).
    # Tolerance 0.5 %: the sign of v lags half a step at the turning points (error of order
    # (omega dt)^2 ~ 1e-3 of the peak).
    # Released at rest from the unstretched state under a constant pull, the sphere swings
    # about the static extension u0 = F/k with amplitude u0 (it stays in tension, so the
    # ordinary contact never acts).
    alpha, fpull = 0.2, 150.0     # the first swing reaches 1.82 F = 272 N < 314 N
    sc = pair_scene(fixed=(True, False))
    sim = ballast.Simulation(sc, threads=1, progress=False, local_damping=alpha)
    sim.spheres.external_force[1] = [fpull, 0, 0]
    m = sim.spheres.mass[1]
    k = KN * A
    u0 = fpull / k
    omega = math.sqrt(k / m)
    steps = int(4 * math.pi / omega / sim.dt)
    xs = []
    for _ in range(steps):
        sim.run(steps=1)
        xs.append(sim.spheres.position[1, 0] - L - u0)
    xs = np.array(xs)
    peaks = [abs(xs[i]) for i in range(1, len(xs) - 1)
             if abs(xs[i]) >= abs(xs[i - 1]) and abs(xs[i]) > abs(xs[i + 1])]
    assert len(peaks) >= 3
    r = math.sqrt((1 - alpha) / (1 + alpha))
    assert peaks[0] == pytest.approx(u0 * r, rel=5e-3)
    for p, q in zip(peaks, peaks[1:3]):
        assert q / p == pytest.approx(r, rel=5e-3)


def test_pb2_shear_stiffness_and_shear_break(model):
    # sphere 1 moved sideways with its rotation blocked (held, w = 0): shear at the contact
    # point F = ks A du, break at tau_c A; sigma stays tiny (the stretch is second order)
    sim = _sim(model)
    du = F_BREAK / (KS * A) / 1000
    v = np.array([[0, 0, 0], [0, du / sim.dt, 0]])
    w = np.zeros((2, 3))
    d = Driver(sim)
    for _ in range(300):
        d.step(v, w)
    x = sim.spheres.position
    n = (x[1] - x[0]) / np.linalg.norm(x[1] - x[0])
    fb = sim.bonds.force[0]
    fs = fb - np.dot(fb, n) * n
    us = sim.spheres.position[1, 1]
    assert np.linalg.norm(fs) == pytest.approx(KS * A * us, rel=1e-3)
    assert fs[1] < 0
    assert np.allclose(sim.bonds.moment[0], 0, atol=1e-12)

    sim = _sim(model)
    d = Driver(sim)
    tau_before = 0.0
    while sim.bonds.intact[0]:
        tau_before = sim.bonds.stresses()[1][0]
        d.step(v, w)
    inc = KS * A * du
    assert tau_before * A < F_BREAK <= tau_before * A + inc * (1 + 1e-6)
    assert sim.bond_events["mode"].tolist() == [1]
    assert np.all(sim.spheres.force == 0)


def _bend_drive(sim, omega_vec):
    """Spin sphere 1 about its contact point: v1 = aj w x n, so the contact point stays put
    and the bond's shear force stays zero (the loaded sphere is free to translate)."""
    def drive(k):
        x = sim.spheres.position
        dvec = x[1] - x[0]
        n = dvec / np.linalg.norm(dvec)
        aj = R - 0.5 * (2 * R - np.linalg.norm(dvec))
        v = np.array([[0, 0, 0], aj * np.cross(omega_vec, n)])
        w = np.array([[0, 0, 0], omega_vec])
        return v, w
    return drive


def test_pb3_bending_stiffness_and_break(model):
    sim = _sim(model)
    dth = M_BEND / (KN * I) / 1000
    om = np.array([0, 0, dth / sim.dt])
    drive = _bend_drive(sim, om)
    d = Driver(sim)
    for k in range(300):
        d.step(*drive(k))
    theta = 300 * dth
    m = sim.bonds.moment[0]
    assert -m[2] == pytest.approx(KN * I * theta, rel=1e-3)
    assert np.linalg.norm(sim.bonds.force[0]) < 1e-6 * F_BREAK
    sim = _sim(model)
    (_, m_before), steps = run_until_break(sim, _bend_drive(sim, om), 2000)
    inc = KN * I * dth
    assert abs(m_before[2]) < M_BEND <= abs(m_before[2]) + inc * (1 + 1e-6)
    assert sim.bond_events["mode"].tolist() == [0]      # bending breaks in tension


def test_pb4_twist_stiffness_and_break(model):
    sim = _sim(model)
    dth = M_TWIST / (KS * J) / 1000
    om = np.array([dth / sim.dt, 0, 0])
    v = np.zeros((2, 3))
    w = np.array([[0, 0, 0], om])
    d = Driver(sim)
    for _ in range(300):
        d.step(v, w)
    assert -sim.bonds.moment[0, 0] == pytest.approx(KS * J * 300 * dth, rel=1e-3)
    assert np.linalg.norm(sim.bonds.force[0]) == 0.0
    # the twist acts on the spheres: -M on sphere 0, +M on sphere 1
    assert sim.spheres.torque[1, 0] == pytest.approx(sim.bonds.moment[0, 0], rel=1e-12)
    sim = _sim(model)
    (_, m_before), steps = run_until_break(sim, lambda k: (v, w), 2000)
    inc = KS * J * dth
    assert abs(m_before[0]) < M_TWIST <= abs(m_before[0]) + inc * (1 + 1e-6)
    assert sim.bond_events["mode"].tolist() == [1]


@pytest.mark.parametrize("share", [0.25, 0.75])
def test_combined_tension_and_bending_linear_interaction(share, model):
    # pull and bend together so that tension supplies `share` of sigma_c at the break:
    # the bond must break where F/A + M Rb/I = sigma_c (verification.md 5.2), within one
    # increment (0.1 % of sigma_c per step)
    sim = _sim(model)
    steps = 1000
    du = share * SIG_C / KN / steps
    dth = (1 - share) * SIG_C / (KN * R) / steps
    bend = _bend_drive(sim, np.array([0, 0, dth / sim.dt]))

    def drive(k):
        v, w = bend(k)
        x = sim.spheres.position
        n = (x[1] - x[0]) / np.linalg.norm(x[1] - x[0])
        return v + np.array([[0, 0, 0], n * du / sim.dt]), w
    (f_b, m_b), k = run_until_break(sim, drive, 2 * steps)
    x = sim.spheres.position
    s_before = -f_b[0] / A + abs(m_b[2]) * R / I
    assert s_before < SIG_C <= s_before + 1.001e-3 * SIG_C
    assert abs(k - steps) <= 1
    f_part = -f_b[0] / A / SIG_C
    assert f_part == pytest.approx(share, abs=2e-3)
    assert sim.bond_events["mode"].tolist() == [0]


def _rot(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


@pytest.mark.parametrize("axis", [(0, 0, 1), (1, 0, 0), (1, 1, 1)])
def test_pb6_objectivity_rigid_rotation(axis, model):
    # load the bond in tension, shear, bending and twist, then rotate the pair rigidly by 90
    # degrees in 1000 steps: the stored force and moment must turn with the pair and not
    # change otherwise; |dF|, |dM| <= 1e-9 of the loads (verification.md 5.4)
    sim = _sim(model, strengths=(math.inf, math.inf))
    d = Driver(sim)
    dt = sim.dt
    for _ in range(100):
        d.step(np.array([[0, 0, 0], [1e-8 / dt, 2e-8 / dt, -1e-8 / dt]]),
               np.array([[0, 0, 0], [3e-6 / dt, -2e-6 / dt, 1e-6 / dt]]))
    f0, m0 = sim.bonds.force[0].copy(), sim.bonds.moment[0].copy()
    assert np.linalg.norm(f0) > 10 and np.linalg.norm(m0) > 0.01
    x0 = sim.spheres.position.copy()
    c = x0.mean(axis=0)
    nsteps = 1000
    om = np.asarray(axis, float) / np.linalg.norm(axis) * (math.pi / 2) / (nsteps * dt)
    for k in range(1, nsteps + 1):
        Rk = _rot(axis, (math.pi / 2) * k / nsteps)
        x = c + (x0 - c) @ Rk.T
        v = np.cross(om, x - c)
        d.set_positions(x, v, np.array([om, om]))
    R90 = _rot(axis, math.pi / 2)
    df = np.linalg.norm(sim.bonds.force[0] - R90 @ f0)
    dm = np.linalg.norm(sim.bonds.moment[0] - R90 @ m0)
    assert df <= 1e-9 * np.linalg.norm(f0), df
    assert dm <= 1e-9 * np.linalg.norm(m0), dm


def test_vibrating_pair_energy_in_verlet_band():
    # a free bonded pair set vibrating in all four modes (axial, shear, bending, twist) with no
    # damping: kinetic + bond energy may only fluctuate inside the velocity-Verlet band of
    # TS-1, (omega dt)^2/4 of the energy for the fastest mode, and must not drift. The bound
    # takes the fastest mode's Gershgorin frequency that the dt rule computes (>= the true one)
    # a gap of 1e-4 m (bond made across it) keeps the ordinary contact out of the motion
    sc = pair_scene(fixed=(False, False), strengths=(math.inf, math.inf), gap=1e-4)
    sim = ballast.Simulation(sc, threads=1, progress=False)
    sim.spheres.velocity[...] = [[-0.01, -0.004, 0.002], [0.01, 0.004, -0.002]]
    sim.spheres.angular_velocity[...] = [[0.3, 0.5, -0.2], [-0.3, -0.5, 0.2]]
    from ballast.timestep import bond_modes
    s = sc.spheres
    mass = RHO * 4 / 3 * math.pi * s["radius"] ** 3
    wmax = max(b for _, _, b in bond_modes(sc, mass, s["radius"], ~s["fixed"]))
    band = (wmax * sim.dt) ** 2 / 4
    e = []
    for _ in range(200):
        sim.run(steps=25)
        en = sim.energies()
        e.append(en["kinetic"] + en["elastic"])
    e = np.array(e)
    e0 = e[0]
    assert sim.energies()["elastic"] > 0.1 * e0          # the bond is really working
    assert np.max(np.abs(e - e0)) / e0 <= band, (np.max(np.abs(e - e0)) / e0, band)
    assert band < 1e-2


def test_dt_rule_covers_bond_modes():
    # the stiffest mode of the held-sphere pair is the bond's shear mode with rotation,
    # omega^2 = ks A (1/m + R^2/I) = 3.5 ks A/m; the rule is T/50 = pi/(50 omega)
    sc = pair_scene(fixed=(True, False), stiff=(5e12, 2e12))
    sim = ballast.Simulation(sc, progress=False)
    m = sim.spheres.mass[1]
    w_shear = math.sqrt(3.5 * 2e12 * A / m)
    assert sim.timestep.governing == "shear mode of the bonds"
    assert sim.dt == pytest.approx(math.pi / (50 * w_shear), rel=1e-12)
    assert sim.timestep.dt_crit == pytest.approx(2 / w_shear, rel=1e-12)
    with pytest.raises(ballast.TimeStepError):
        ballast.Simulation(sc, progress=False, dt=2.1 / w_shear)
