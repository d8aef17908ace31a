"""Clump mass properties (verification.md 7.1, 7.2) and rigid-body rotation (7.3, 7.5, 7.7)."""
import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import ellipk

import ballast
from ballast.clumps import ClumpTemplate, quat_to_matrix, two_sphere_properties

# verification.md 7.1: r1, r2, d, V_lens, V_union, z_centroid, I_axial, I_transverse
TABLE = [(1, 1, 1.0, 1.3089969, 7.0685835, 0.5, 3.0041480, 5.2130803),
         (1, 1, 1.5, 0.3599742, 8.0176063, 0.75, 3.2972406, 8.0326393),
         (1, 0.5, 0.75, 0.4049709, 4.3074181, 0.0288462, 1.6862092, 1.8081717)]


@pytest.mark.parametrize("row", TABLE)
def test_two_sphere_closed_form(row):
    r1, r2, d, lens, vol, zc, ia, it = row
    p = two_sphere_properties(r1, r2, d)
    # the table prints 7 decimals: agreement to its rounding (5e-8 absolute)
    for key, ref in (("lens", lens), ("volume", vol), ("centroid", zc), ("I_axial", ia),
                     ("I_transverse", it)):
        assert p[key] == pytest.approx(ref, abs=5.1e-8, rel=0)
    # the analytic path against an independent quadrature of the union's disc slices, to
    # the 1e-10 relative of verification.md 7.1
    a = (d * d + r1 * r1 - r2 * r2) / (2 * d)

    def area(z):
        rr = r1 * r1 - z * z if z <= a else r2 * r2 - (z - d) ** 2
        return math.pi * max(rr, 0.0)
    opts = dict(points=[a], epsabs=0, epsrel=1e-13, limit=200)
    V = quad(area, -r1, d + r2, **opts)[0]
    M1 = quad(lambda z: z * area(z), -r1, d + r2, **opts)[0]
    zq = M1 / V
    Ia = quad(lambda z: area(z) ** 2 / (2 * math.pi), -r1, d + r2, **opts)[0]
    It = quad(lambda z: area(z) ** 2 / (4 * math.pi) + (z - zq) ** 2 * area(z), -r1, d + r2,
              **opts)[0]
    assert p["volume"] == pytest.approx(V, rel=1e-10)
    assert p["centroid"] == pytest.approx(zq, rel=1e-10)
    assert p["I_axial"] == pytest.approx(Ia, rel=1e-10)
    assert p["I_transverse"] == pytest.approx(It, rel=1e-10)
    # d -> 0 limit: one sphere (V = 4.18879, I = 1.67552)
    assert two_sphere_properties(1, 1, 1e-9)["volume"] == pytest.approx(4 / 3 * math.pi, 1e-8)


@pytest.mark.parametrize("res, tol_v, tol_i", [(20, 2e-3, 4e-3), (40, 5e-4, 1e-3)])
def test_grid_convergence(res, tol_v, tol_i):
    # verification.md 7.2 acceptance at R/h = 20 and 40, over 8 random grid offsets, for all
    # three reference clumps (R = the smaller radius)
    rng = np.random.default_rng(7)
    for r1, r2, d, *_ in TABLE:
        p = two_sphere_properties(r1, r2, d)
        t = ClumpTemplate([(0, 0, 0), (0, 0, d)], [r1, r2])
        for _ in range(8):
            m, c, I, A = t.mass_properties(1.0, resolution=res, offset=rng.random(3))
            assert abs(m / p["volume"] - 1) <= tol_v
            assert abs(c[2] - p["centroid"]) <= tol_v * d
            # the smallest moment is axial for these elongated unions; axis along z
            assert abs(I[0] / p["I_axial"] - 1) <= tol_i
            assert abs(I[1] / p["I_transverse"] - 1) <= tol_i
            assert abs(I[2] / p["I_transverse"] - 1) <= tol_i
            # the symmetry axis found within 6 mrad (grid anisotropy at random offsets)
            assert abs(abs(A[2, 0]) - 1) < 2e-5


def test_default_resolution_meets_7_2():
    t = ClumpTemplate([(0, 0, 0), (0, 0, 1.0)], [1.0, 1.0])
    p = two_sphere_properties(1, 1, 1)
    m, _, I, _ = t.mass_properties(2.0)
    assert abs(m / (2 * p["volume"]) - 1) <= 5e-4
    assert abs(I[0] / (2 * p["I_axial"]) - 1) <= 1e-3


def test_principal_axes_reconstruct_members():
    # CL-3: rotating the body-frame member offsets back reproduces the given centres (1e-12)
    rng = np.random.default_rng(3)
    c = rng.normal(scale=0.5, size=(5, 3))
    c[1:] = c[0] + np.cumsum(rng.normal(scale=0.3, size=(4, 3)), axis=0) * 0.8
    t = ClumpTemplate(c, [0.5, 0.45, 0.4, 0.5, 0.35])
    m, I, local, qa, cen = t.body_frame(1000.0, resolution=10)
    A = quat_to_matrix(qa)
    assert np.allclose(local @ A.T + cen, c, atol=1e-12, rtol=0)
    assert np.linalg.det(A) == pytest.approx(1.0, abs=1e-12)
    # inertia diagonal in the body frame
    _, c2, J = t.geometry(resolution=10)
    D = A.T @ (1000.0 * J) @ A
    assert np.allclose(D, np.diag(I), atol=1e-9 * I.max())


def _free_body_sim(template, inertia=None, mass=None, w0=(0, 0, 0), dt=1e-5, q=(1, 0, 0, 0)):
    sc = ballast.Scene(gravity=(0, 0, 0))
    sc.add_material("m", density=7750.0, normal_stiffness=1e5)
    sc.add_clump(template, center=(0, 0, 0), orientation=q, material="m", angular_velocity=w0)
    sim = ballast.Simulation(sc, dt=dt, force_dt=True, progress=False)
    if inertia is not None:
        # the integrator test of 7.5 needs a cylinder's inertia: set the body's moments
        sim._bodies["inertia"][0] = inertia
        sim._bodies["mass"][0] = mass
    return sim


def test_rb1_symmetric_top_constant_body_torque():
    # verification.md 7.5: cylinder rho = 7750, R = 0.05, H = 0.15; body torque 0.025 N m
    # about the symmetry axis; omega(0.7 s) body frame = (1.833364, -0.619168, 0.886922)
    m = 9.130254
    Ix, Ip = 1.141282e-2, 2.282563e-2
    sim = _free_body_sim(ClumpTemplate([(0, 0, 0)], [0.05]), (Ix, Ip, Ip), m,
                         w0=(0.3, -0.9, 0.6))
    sim.bodies.body_torque[0] = (0.025, 0, 0)
    sim._core.init_forces()      # the torque enters the first half kick
    sim.run(steps=70000)
    assert sim.time == pytest.approx(0.7, rel=1e-12)
    R = quat_to_matrix(sim.bodies.orientation[0])
    wb = R.T @ sim.bodies.angular_velocity[0]
    # analytic solution with the tabulated moments
    t = 0.7
    phi = 0.3 * t + 0.025 * t * t / (2 * Ix)
    z = (-0.9 + 0.6j) * np.exp(-1j * (Ip - Ix) / Ip * phi)
    ref = np.array([0.3 + 0.025 * t / Ix, z.real, z.imag])
    assert np.allclose(ref, [1.833364, -0.619168, 0.886922], atol=2e-6)
    # tolerance of 7.5: relative error of omega below 1e-4
    assert np.linalg.norm(wb - ref) / np.linalg.norm(ref) < 1e-4


def _three_sphere():
    return ClumpTemplate([(0, 0, 0), (0.012, 0, 0), (0, 0.007, 0)], [0.008, 0.006, 0.005])


def test_torque_free_energy_and_momentum():
    # DLM splitting: spatial angular momentum kept to round-off, energy error bounded O(dt^2)
    # without drift. |w| dt = 2e-3 rad; over ~30 rotation periods the energy stays within
    # 1e-5 relative (the O((w dt)^2) bound with a margin) and L within 1e-9 (round-off of the
    # frame conversions, measured 2e-11 after 1e5 steps).
    w0 = np.array([15.0, 25.0, 10.0])
    sim = _free_body_sim(_three_sphere(), w0=w0, dt=2e-3 / np.linalg.norm(w0))
    L0 = sim.bodies.angular_momentum()[0].copy()
    E0 = sim.bodies.kinetic_energy()[0]
    Es = []
    for _ in range(50):
        sim.run(steps=2000)
        Es.append(sim.bodies.kinetic_energy()[0])
        assert np.linalg.norm(sim.bodies.angular_momentum()[0] - L0) <= 1e-9 * np.linalg.norm(L0)
    rotations = np.linalg.norm(w0) * sim.time / (2 * math.pi)
    assert rotations > 25
    assert np.max(np.abs(np.array(Es) / E0 - 1)) < 1e-5
    # the energy seen by the core's stability check agrees
    assert sim.energies()["kinetic"] == pytest.approx(Es[-1], rel=1e-12)


def test_intermediate_axis_flip_period():
    # CL-3 / Landau 37: spin about the intermediate axis with a small perturbation; the body-
    # frame component along it changes sign every 2 K(k)/lambda (Jacobi sn).
    tpl = _three_sphere()
    sim = _free_body_sim(tpl, w0=(0, 0, 0), dt=2e-5)
    I1, I2, I3 = sim.bodies.inertia[0]
    assert I1 < I2 < I3
    R0 = quat_to_matrix(sim.bodies.orientation[0])
    wb0 = np.array([0.02, 20.0, 0.05])
    sim.bodies.angular_velocity = (R0 @ wb0)[None]
    Ivec = np.array([I1, I2, I3])
    L2 = float(np.sum((Ivec * wb0) ** 2))
    E2 = float(np.sum(Ivec * wb0 ** 2))        # 2E
    assert L2 > E2 * I2
    lam = math.sqrt((I3 - I2) * (L2 - E2 * I1) / (I1 * I2 * I3))
    k2 = (I2 - I1) * (E2 * I3 - L2) / ((I3 - I2) * (L2 - E2 * I1))
    half = 2 * ellipk(k2) / lam              # time between sign changes of w2
    times, prev, t_prev = [], None, 0.0
    n_chunk = 10
    while len(times) < 3:
        sim.run(steps=n_chunk)
        R = quat_to_matrix(sim.bodies.orientation[0])
        w2 = (R.T @ sim.bodies.angular_velocity[0])[1]
        if prev is not None and prev * w2 < 0:
            times.append(t_prev + (sim.time - t_prev) * prev / (prev - w2))
        prev, t_prev = w2, sim.time
        assert sim.time < 10 * half
    # dt = 2e-5 s resolves the flip (|w| dt = 4e-4 rad); 0.3 % covers the O(dt^2) shift of
    # the energy and the linear interpolation of the crossings
    assert np.diff(times) == pytest.approx([half, half], rel=3e-3)


def test_rb3_one_member_clump_is_a_sphere():
    # a clump of one member moves exactly like the same sphere (mass, inertia, trajectory
    # to 1e-12): drop both onto a plane with spin and friction
    def run(as_clump):
        sc = ballast.Scene(gravity=(0, 0, -9.81))
        sc.add_material("g", density=2600.0, normal_stiffness=1e5, restitution=0.5,
                        friction=0.4)
        if as_clump:
            sc.add_clump(ClumpTemplate([(0, 0, 0)], [0.01]), center=(0, 0, 0.012),
                         material="g", velocity=(0.3, 0, -0.5), angular_velocity=(1, 2, 3))
        else:
            sc.add_sphere((0, 0, 0.012), 0.01, "g", velocity=(0.3, 0, -0.5),
                          angular_velocity=(1, 2, 3))
        sc.add_plane((0, 0, 0), (0, 0, 1), "g")
        sim = ballast.Simulation(sc, dt=4e-6, progress=False)
        sim.run(steps=4000)
        return sim
    a, b = run(True), run(False)
    m = 2600 * 4 / 3 * math.pi * 1e-6
    assert a.bodies.mass[0] == pytest.approx(m, rel=1e-15)
    assert a.bodies.inertia[0] == pytest.approx([0.4 * m * 1e-4] * 3, rel=1e-15)
    for name in ("position", "velocity", "angular_velocity"):
        x, y = getattr(a.spheres, name), getattr(b.spheres, name)
        scale = max(np.abs(y).max(), 1e-3)
        assert np.abs(x - y).max() <= 1e-12 * scale, name
    assert np.abs(a.bodies.position - b.spheres.position).max() <= 1e-14
