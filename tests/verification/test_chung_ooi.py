"""Chung & Ooi (2011) benchmark tests 1, 2, 3, 5, 6, 7, 8 (verification.md sec. 3).

Each test runs in the linear-law form of verification.md sec. 3 (against the closed forms of
2.1 and the rigid-body limits of 2.3) and with Hertz-Mindlin against the Hertz references
(docs/core.md gives the core's Hertz law). Every impact has g = 0 (trap 3). A "rigid" wall is a
wall material 1e6 x stiffer than the sphere (trap 1): for the linear law ``Kn -> 2 k``, for
Hertz ``E* -> E/(1 - nu^2)``. Each test states its pass criterion and why.

The closed forms and the single-collision driver come from ``tests/impact.py``; the spin cases
use ``spin.py`` beside this file.
"""
import math

import numpy as np
import pytest

from impact import closed_form, collision
from spin import spin_impact, sphere_mass


def hertz(M, estar, rstar, v):
    """Hertz elastic impact (verification.md sec. 3): delta_max [m], F_max [N], t_c [s]."""
    d = (15 * M * v ** 2 / (16 * estar * math.sqrt(rstar))) ** 0.4
    return d, 4.0 / 3.0 * estar * math.sqrt(rstar) * d ** 1.5, 2.9433 * d / v


def e_compressive(e, law="linear", m=1.0, estar=1.0, rstar=1.0, v=1.0):
    """Speed ratio at the moment the normal force turns tensile, e_F [-].

    The core does not clamp the normal force, so a collision yields e, but the Coulomb cap uses
    max(fn, 0): the friction impulse is mu times the compressive normal impulse m v (1 + e_F).
    Linear law: verification.md 2.2. Hertz (docs/core.md's dashpot): the single-contact ODE
    integrated with scipy to 1e-10.
    """
    zeta = 0.0 if e >= 1 else -math.log(e) / math.sqrt(math.pi ** 2 + math.log(e) ** 2)
    if law == "linear":
        phi = math.pi - math.atan(2 * zeta * math.sqrt(1 - zeta ** 2) / (1 - 2 * zeta ** 2))
        return math.exp(-zeta * phi / math.sqrt(1 - zeta ** 2))
    from scipy.integrate import solve_ivp
    kh = 4.0 / 3.0 * estar * math.sqrt(rstar)

    def force(d, dv):
        d = max(d, 0.0)
        return kh * d ** 1.5 + 2 * math.sqrt(5 / 6) * zeta * math.sqrt(
            2 * estar * math.sqrt(rstar * d) * m) * dv

    def rhs(t, y):
        return [y[1], -force(y[0], y[1]) / m]

    def tensile(t, y):
        return force(y[0], y[1]) if t > 0 and y[1] < 0 else 1.0
    tensile.terminal = True
    sol = solve_ivp(rhs, (0, 1.0), [0.0, v], events=tensile, rtol=1e-10, atol=1e-16,
                    max_step=1e-3 * hertz(m, estar, rstar, v)[2])
    return -sol.y_events[0][0][1] / v


def peak_force(out):
    return max(float(np.max(np.linalg.norm(h[3], axis=1))) if len(h[3]) else 0.0
               for h in out["history"])


# --------------------------------------------------------------------------------- CO-1
CO1 = {"glass": (4.8e10, 0.20, 2800.0, 5.8643e-3, 2.741e-4, 1.0697e4, 4.034e-5),
       "limestone": (2.0e10, 0.25, 2500.0, 5.2360e-3, 3.683e-4, 7.108e3, 5.420e-5)}


@pytest.mark.parametrize("name", sorted(CO1))
def test_co1_hertz_two_spheres(name):
    # R = 0.01 m, 10 m/s each (relative 20 m/s), e = 1. Pass: delta_max and F_max within 0.5 %
    # (4-digit references; the peak is sampled at step ends, error < (w dt/2)^2/2 = 0.05 %
    # at T/50), t_c within one step plus 0.5 %, rebound speed ratio 1 within 1e-4
    E, nu, rho, M, dref, fref, tref = CO1[name]
    out = collision(1.0, law="hertz", youngs=E, poisson=nu, rho=rho, r=0.01, v0=20.0,
                    keep_history=True)
    assert out["M"] == pytest.approx(M, rel=1e-4)
    assert hertz(M, E / (2 * (1 - nu * nu)), 0.005, 20.0)[0] == pytest.approx(dref, rel=1e-3)
    assert out["dmax"] == pytest.approx(dref, rel=5e-3)
    assert peak_force(out) == pytest.approx(fref, rel=5e-3)
    assert abs(out["steps"] * out["dt"] - tref) <= out["dt"] + 5e-3 * tref
    assert out["e"] == pytest.approx(1.0, abs=1e-4)


def test_co1_linear_two_spheres():
    # linear adaptation: Kn = M (pi/t_c)^2 matches the Hertz duration of glass (3.557e7 N/m);
    # two equal spheres of per-body k have Kn = k. Pass (verification.md CO-1): delta_max =
    # v0/w_n and F_max = v0 sqrt(Kn M) within 0.5 %, speed ratio 1 within 1e-4, T_bc within one
    # step; and the ratios to Hertz, 0.937 (overlap) and 0.854 (force), within 0.5 %
    M, tc = 5.8643e-3, 4.034e-5
    kn = M * (math.pi / tc) ** 2
    assert kn == pytest.approx(3.557e7, rel=1e-3)
    out = collision(1.0, k=kn, rho=2800.0, r=0.01, v0=20.0, keep_history=True)
    ref = closed_form(1.0, kn, out["M"], 20.0)
    assert out["dmax"] == pytest.approx(ref["dmax"], rel=5e-3)
    fmax = peak_force(out)
    assert fmax == pytest.approx(20.0 * math.sqrt(kn * out["M"]), rel=5e-3)
    assert out["e"] == pytest.approx(1.0, abs=1e-4)
    assert abs(out["steps"] * out["dt"] - ref["T"]) <= out["dt"] * (1 + 1e-9)
    assert out["dmax"] / 2.741e-4 == pytest.approx(0.937, rel=5e-3)
    assert fmax / 1.0697e4 == pytest.approx(0.854, rel=5e-3)


# --------------------------------------------------------------------------------- CO-2
CO2 = {"Al alloy": (7.0e10, 0.30, 2699.0, 11.3055, 4.972e-5, 1.1370e4, 7.317e-4),
       "Mg alloy": (4.0e10, 0.35, 1800.0, 7.5398, 5.212e-5, 7.233e3, 7.671e-4)}


@pytest.mark.parametrize("name", sorted(CO2))
def test_co2_hertz_sphere_on_rigid_plane(name):
    # R = 0.1 m at 0.2 m/s; wall E 1e6 x larger, so E* = E/(1 - nu^2). (delta_max and t_c of Al
    # alloy are also in tests/test_impact.py; here both materials and F_max.) Pass: 0.5 % on
    # delta_max and F_max, t_c within one step plus 0.5 %, e = 1 within 1e-4
    E, nu, rho, m, dref, fref, tref = CO2[name]
    out = collision(1.0, wall=True, law="hertz", youngs=E, wall_youngs=1e6 * E, poisson=nu,
                    rho=rho, r=0.10, v0=0.2, keep_history=True)
    assert out["m"] == pytest.approx(m, rel=1e-4)
    assert out["dmax"] == pytest.approx(dref, rel=5e-3)
    assert peak_force(out) == pytest.approx(fref, rel=5e-3)
    assert abs(out["steps"] * out["dt"] - tref) <= out["dt"] + 5e-3 * tref
    assert out["e"] == pytest.approx(1.0, abs=1e-4)


@pytest.mark.parametrize("name", sorted(CO2))
def test_co2_linear_rigid_wall_doubles_kn(name):
    # trap 1: per-body k = pi E R/2 of the linear law, wall E 1e6 x larger -> Kn = 2k k_w/(k +
    # k_w) = 2k (1 - 1e-6). Kn chosen to match the Hertz duration: Kn = m (pi/t_c)^2. Pass:
    # delta_max = v0 sqrt(m/Kn) within 0.5 %, e = 1 within 1e-4 (2e-5 expected), T_bc within one
    # step; a wall of the sphere's own stiffness gives Kn = k: duration sqrt(2) x longer
    E, nu, rho, m, dref, fref, tref = CO2[name]
    r = 0.10
    kn = m * (math.pi / tref) ** 2
    k = kn / 2
    e_lin = 2 * k / (math.pi * r)            # the linear law's k = pi E R / 2
    out = collision(1.0, wall=True, law="linear", youngs=e_lin, wall_youngs=1e6 * e_lin,
                    poisson=nu, rho=rho, r=r, v0=0.2)
    kn_eff = 2 * k * 1e6 * k / (k + 1e6 * k)
    ref = closed_form(1.0, kn_eff, m, 0.2)
    assert out["dmax"] == pytest.approx(ref["dmax"], rel=5e-3)
    assert out["e"] == pytest.approx(1.0, abs=1e-4)
    assert abs(out["steps"] * out["dt"] - tref) <= out["dt"] * (1 + 1e-9) + 1e-6 * tref
    soft = collision(1.0, wall=True, law="linear", youngs=e_lin, poisson=nu, rho=rho, r=r, v0=0.2)
    assert soft["steps"] * soft["dt"] == pytest.approx(math.sqrt(2) * tref, rel=0.03)


# --------------------------------------------------------------------------------- CO-3
CO3 = {"Al oxide": (3.8e11, 0.23, 4000.0, 8.089e-6, 615.4, 6.105e-6),
       "cast iron": (1.0e11, 0.25, 7000.0, 1.719e-5, 506.8, 1.297e-5)}
E_IN = (0.01, 0.2, 0.4, 0.6, 0.8, 1.0)


@pytest.mark.parametrize("name", sorted(CO3))
def test_co3_linear_restitution_sweep(name):
    # R = 0.0025 m at 3.9 m/s onto a rigid wall, mu = 0. The force is not clamped (docs/core.md),
    # so e_out = e_in: pass |e_out - e_in| <= 0.02 at T/50 (verification.md 2.1, first order
    # from the dashpot jump at first touch; 2e-5 at e = 1), and nowhere near the clamped e_F
    E, nu, rho = CO3[name][:3]
    r, m = 0.0025, sphere_mass(0.0025, rho)
    tc = CO3[name][5]
    k = m * (math.pi / tc) ** 2 / 2
    e_lin = 2 * k / (math.pi * r)
    for e in E_IN:
        out = collision(e, wall=True, youngs=e_lin, wall_youngs=1e6 * e_lin, poisson=nu,
                        rho=rho, r=r, v0=3.9)
        assert abs(out["e"] - e) <= (2e-5 if e == 1.0 else 0.02), (e, out["e"])
    out = collision(0.2, wall=True, youngs=e_lin, wall_youngs=1e6 * e_lin, rho=rho, r=r, v0=3.9)
    assert abs(out["e"] - 0.32486) > 0.1


@pytest.mark.parametrize("name", sorted(CO3))
def test_co3_hertz_restitution_sweep(name):
    # Hertz: elastic references delta_max, F_max, t_c (0.5 %, one step + 0.5 %); with damping
    # the paper's check is e_out against e_in, relative L1 error < 10 % (Kratos' criterion).
    # The core's Hertz dashpot 2 sqrt(5/6) zeta sqrt(Sn M) gives a speed-independent e, and
    # with the linear zeta(e) map it lands close to e_in (measured: 0.196 for 0.2, 0.0078 for
    # 0.01): also required, |e_out - e_in| <= 0.02 as for the linear law at T/50
    E, nu, rho, dref, fref, tref = CO3[name]
    kw = dict(wall=True, law="hertz", youngs=E, wall_youngs=1e6 * E, poisson=nu, rho=rho,
              r=0.0025, v0=3.9)
    out = collision(1.0, keep_history=True, **kw)
    assert out["dmax"] == pytest.approx(dref, rel=5e-3)
    assert peak_force(out) == pytest.approx(fref, rel=5e-3)
    assert abs(out["steps"] * out["dt"] - tref) <= out["dt"] + 5e-3 * tref
    e_out = np.array([collision(e, **kw)["e"] for e in E_IN])
    l1 = np.sum(np.abs(e_out - E_IN)) / np.sum(E_IN)
    assert l1 < 0.10, dict(zip(E_IN, e_out.round(4)))
    assert np.max(np.abs(e_out - E_IN)) <= 0.02, dict(zip(E_IN, e_out.round(4)))


# --------------------------------------------------------------------------------- CO-5
CO5 = {"steel": (2.08e11, 0.30, 7850.0, 3.81e-8), "polyethylene": (1.0e9, 0.40, 1400.0, 1.57e-7)}
X5 = (10.0, 14.0, 20.0, 40.0)


@pytest.mark.parametrize("law", ["linear", "hertz"])
@pytest.mark.parametrize("name", sorted(CO5))
def test_co5_oblique_sliding_limits(name, law):
    # R = 1e-5 m, v_n = 5 m/s, e = 1, mu = 0.3, rigid wall, x = v_t/(mu v_n) above 7: gross
    # sliding throughout, where (verification.md 2.3, CO-5) v'_ct/(mu v'_n) = x - 7 and
    # R w'/(mu v_n) = -5 whatever the contact law; v'_t = v_t - 2 mu v_n by momentum alone.
    # Pass: v'_t to 0.5 %; the spin (and so v'_ct) to 5 (0.005 + delta_max/R) absolute: the
    # rigid-body limit takes the lever arm as R, the core's wall contact point sits at R - delta
    # (delta_max/R: 0.6 % for steel, 2.5 % for polyethylene at these durations)
    E, nu, rho, tc = CO5[name]
    r, mu, vn = 1e-5, 0.3, 5.0
    m = sphere_mass(r, rho)
    for x in X5:
        vt = x * mu * vn
        if law == "linear":
            k = m * (math.pi / tc) ** 2 / 2
            e_lin = 2 * k / (math.pi * r)
            out = collision(1.0, wall=True, youngs=e_lin, wall_youngs=1e6 * e_lin, poisson=nu,
                            rho=rho, r=r, v0=vn, vt=vt, friction=mu)
        else:
            out = collision(1.0, wall=True, law="hertz", youngs=E, wall_youngs=1e6 * E,
                            poisson=nu, rho=rho, r=r, v0=vn, vt=vt, friction=mu)
        v, w = out["v"][0], out["w"][0]
        spin = -r * w[1]                     # R w~: spin part of the contact-point velocity
        vct = v[0] + spin
        tol = 5 * (0.005 + out["dmax"] / r)
        assert v[0] / (mu * vn) == pytest.approx(x - 2, rel=5e-3), x
        assert vct / (mu * v[2]) == pytest.approx(x - 7, abs=tol), x
        assert spin / (mu * vn) == pytest.approx(-5.0, abs=tol), x


# --------------------------------------------------------------------------------- CO-6
AL = (7.0e10, 0.33, 2700.0)
NYLON = (2.5e9, 0.40, 1000.0)


def _beta(out, r, w0):
    vct = out["v1"][1] + r * out["w1"][2]        # contact point velocity along +y
    return -vct / (r * w0)


@pytest.mark.parametrize("mat", ["Al alloy", "nylon"])
def test_co6_linear_spinning_sphere_on_plane(mat):
    # R = 0.1 m, v_n = 0.2 m/s, e = 0.5, mu = 0.4; linear law with kappa = Ks/Kn = 2/7 and equal
    # tangential and normal damping ratios (rzs = 2/7): then (verification.md CO-6) full sliding
    # X <= 1 gives beta = X - 1 and full stick X >= 1 + e gives beta = e for a code whose
    # friction cap follows the signed force. Here the cap is mu max(fn, 0): in full stick the
    # tangential oscillation (same frequency and damping as the normal one) is cut where the
    # normal force turns tensile, at t_F, so beta = e_F (0.550 at e = 0.5), not e. The [C]
    # values in between (X = 1.2 -> 0.170) assume the other convention (measured here: 0.224)
    # and are not asserted. X = 3.5 mu (1+e) v_n/(R w0); in the sliding
    # branch the friction impulse is mu times the compressive normal impulse, m v_n (1 + e_F)
    # (e_compressive: the force is not clamped, the Coulomb cap uses max(fn, 0); 0.550 at
    # e = 0.5), so beta = X_F - 1 with X_F = X (1 + e_F)/(1 + e).
    # Pass: +-0.01 in beta (the reference's limit tolerance)
    E, nu, rho = AL if mat == "Al alloy" else NYLON
    r, vn, e, mu = 0.10, 0.2, 0.5, 0.4
    m = sphere_mass(r, rho)
    k = m * (math.pi / 7.3e-4) ** 2 / 2          # a duration like the Hertz one
    for X, want in ((0.2, None), (0.5, None), (0.8, None), (2.0, "stick"), (4.0, "stick")):
        w0 = 3.5 * mu * (1 + e) * vn / (r * X)
        out = spin_impact("linear", e, mu, r, rho, vn, w0, k=k)
        Xf = 3.5 * mu * (1 + e_compressive(e)) * vn / (r * w0)
        ref = Xf - 1 if want is None else e_compressive(e)
        assert _beta(out, r, w0) == pytest.approx(ref, abs=0.01), (X, _beta(out, r, w0))


@pytest.mark.parametrize("mat", ["Al alloy", "nylon"])
def test_co6_hertz_sliding_branch(mat):
    # Hertz-Mindlin: the sliding branch X <= 1 is model-independent, beta = X_F - 1 with the
    # compressive normal impulse of the core's Hertz dashpot (e_compressive, integrated with
    # scipy). Pass: +-0.01 (the reference's limit tolerance)
    E, nu, rho = AL if mat == "Al alloy" else NYLON
    r, vn, e, mu = 0.10, 0.2, 0.5, 0.4
    for X in (0.2, 0.5, 0.8):
        w0 = 3.5 * mu * (1 + e) * vn / (r * X)
        out = spin_impact("hertz", e, mu, r, rho, vn, w0, youngs=E, poisson=nu)
        m = sphere_mass(r, rho)
        ef = e_compressive(e, "hertz", m, E / (1 - nu * nu), r, vn)
        Xf = 3.5 * mu * (1 + ef) * vn / (r * w0)
        assert _beta(out, r, w0) == pytest.approx(Xf - 1, abs=0.01), X


# --------------------------------------------------------------------------------- CO-7
@pytest.mark.parametrize("law", ["linear", "hertz"])
@pytest.mark.parametrize("mat", ["Al alloy", "copper"])
def test_co7_counter_spinning_spheres(mat, law):
    # two equal spheres R = 0.1 m, normal speeds +-0.2 m/s, spins +-w0 about z arranged so the
    # surfaces move together at the contact (relative tangential velocity zero): any model must
    # return w' = w0 and no tangential velocity. Pass (verification.md CO-7): |v'_t| <= 1e-6 R w0,
    # |w' - w0| <= 1e-6 w0; a sign error in v_rel would give a tangential force of order mu Fn
    E, nu, rho = AL if mat == "Al alloy" else (1.2e11, 0.35, 8900.0)
    r = 0.10
    m = sphere_mass(r, rho)
    for w0 in (0.175, 3.0, 21.0):
        kw = dict(youngs=E, poisson=nu) if law == "hertz" else dict(k=m * (math.pi / 7e-4) ** 2)
        out = spin_impact(law, 0.5, 0.4, r, rho, 0.2, w0, partner="sphere", r2=r, rho2=rho,
                          partner_spin=-w0, partner_velocity=-0.2, **kw)
        assert abs(out["v1"][1]) <= 1e-6 * r * w0 and abs(out["v2"][1]) <= 1e-6 * r * w0
        assert abs(out["w1"][2] - w0) <= 1e-6 * w0 and abs(out["w2"][2] + w0) <= 1e-6 * w0
        assert out["e"] == pytest.approx(0.5, abs=0.02 if law == "linear" else 0.05)


# --------------------------------------------------------------------------------- CO-8
@pytest.mark.parametrize("mat", ["Al alloy", "nylon"])
def test_co8_linear_small_on_large_sphere(mat):
    # R1 = 0.1 m at 0.2 m/s spinning at w0 onto R2 = 0.5 m at rest, 1000 x denser (mass ratio
    # 1.25e5: effectively immovable). Expected: the CO-6 limits (sliding beta = X - 1; with
    # kappa = 2/7 and equal damping ratios, stick beta = e_F; sliding with e_F, as CO-6).
    # Pass: +-0.01
    E, nu, rho = AL if mat == "Al alloy" else NYLON
    r1, r2, vn, e, mu = 0.10, 0.50, 0.2, 0.5, 0.4
    m = sphere_mass(r1, rho)
    k = m * (math.pi / 7.3e-4) ** 2
    for X, want in ((0.3, None), (0.7, None), (2.0, "stick"), (4.0, "stick")):
        w0 = 3.5 * mu * (1 + e) * vn / (r1 * X)
        out = spin_impact("linear", e, mu, r1, rho, vn, w0, k=k, partner="sphere", r2=r2,
                          rho2=1000 * rho)
        Xf = 3.5 * mu * (1 + e_compressive(e)) * vn / (r1 * w0)
        vct = (out["v1"][1] + r1 * out["w1"][2]) - (out["v2"][1] - r2 * out["w2"][2])
        beta = -vct / (r1 * w0)
        ref = Xf - 1 if want is None else e_compressive(e)
        assert beta == pytest.approx(ref, abs=0.01), (X, beta)


@pytest.mark.parametrize("mat", ["Al alloy", "nylon"])
def test_co8_hertz_curvature_and_sliding(mat):
    # Hertz: the contact uses R* = R1 R2/(R1 + R2) = 0.0833 m. Elastic head-on check of that:
    # delta_max from the Hertz formula with R* and M (0.5 %); then the sliding branch
    # beta = X_F - 1 (+-0.01), as CO-6
    E, nu, rho = AL if mat == "Al alloy" else NYLON
    r1, r2, vn, mu = 0.10, 0.50, 0.2, 0.4
    m1, m2 = sphere_mass(r1, rho), sphere_mass(r2, 1000 * rho)
    M = m1 * m2 / (m1 + m2)
    estar = E / (2 * (1 - nu * nu))
    out = spin_impact("hertz", 1.0, 0.0, r1, rho, vn, 0.0, youngs=E, poisson=nu,
                      partner="sphere", r2=r2, rho2=1000 * rho)
    sim = out["sim"]
    dref = hertz(M, estar, r1 * r2 / (r1 + r2), vn)[0]
    assert r1 * r2 / (r1 + r2) == pytest.approx(0.0833, abs=1e-4)
    # the peak overlap by re-running with a recording loop
    from spin import ballast  # noqa: F401  (same module objects)
    d = _peak_overlap_pair(E, nu, rho, r1, r2, vn)
    assert d == pytest.approx(dref, rel=5e-3)
    assert out["e"] == pytest.approx(1.0, abs=1e-4)
    assert sim.step > 0
    for X in (0.3, 0.7):
        w0 = 3.5 * mu * 1.5 * vn / (r1 * X)
        o = spin_impact("hertz", 0.5, mu, r1, rho, vn, w0, youngs=E, poisson=nu,
                        partner="sphere", r2=r2, rho2=1000 * rho)
        ef = e_compressive(0.5, "hertz", M, estar, r1 * r2 / (r1 + r2), vn)
        Xf = 3.5 * mu * (1 + ef) * vn / (r1 * w0)
        vct = (o["v1"][1] + r1 * o["w1"][2]) - (o["v2"][1] - r2 * o["w2"][2])
        assert -vct / (r1 * w0) == pytest.approx(Xf - 1, abs=0.01), X


def _peak_overlap_pair(E, nu, rho, r1, r2, vn):
    import ballast
    s = ballast.Scene(gravity=(0, 0, 0), contact_law="hertz")
    s.add_material("a", density=rho, youngs_modulus=E, poisson_ratio=nu, restitution=1.0,
                   friction=0.0)
    s.add_material("b", density=1000 * rho, youngs_modulus=E, poisson_ratio=nu,
                   restitution=1.0, friction=0.0)
    s.add_sphere((0, 0, 0), r1, "a", velocity=(vn, 0, 0))
    s.add_sphere((r1 + r2 + 1e-9, 0, 0), r2, "b")
    sim = ballast.Simulation(s, impact_velocity=2 * vn, progress=False)
    d = []
    for _ in range(100000):
        sim.run(steps=1)
        x = sim.spheres.position
        d.append(r1 + r2 - (x[1, 0] - x[0, 0]))
        if d[-1] < 0 and len(d) > 3 and max(d) > 0:
            break
    d = np.array(d)
    k = int(np.argmax(d))
    a, b, c = d[k - 1], d[k], d[k + 1]
    return b - (a - c) ** 2 / (8 * (a - 2 * b + c))
