"""Binary collisions against the closed forms of verification.md 2.1-2.3 and the Hertz
references of 3 (CO-2).

Every impact runs with g = 0 (trap 3 of verification.md) at the rule's dt = T_bc/50, with the
first touch in the middle of a step (phase 0.37), so the numbers are not a lucky landing.
"""

import numpy as np
import pytest

from impact import closed_form, collision

K = 1e5
R = 0.01
RHO = 2600.0


@pytest.mark.parametrize("wall", [False, True], ids=["sphere-sphere", "sphere-plane"])
@pytest.mark.parametrize("e", [1.0, 0.9, 0.5, 0.1])
def test_normal_impact_matches_closed_form(e, wall):
    out = collision(e, wall=wall, k=K, r=R, rho=RHO)
    ref = closed_form(e, K, out["M"], 1.0)
    # the rule: dt = T_bc/50 exactly (frictionless, the normal mode governs)
    assert out["dt"] == pytest.approx(ref["T"] / 50, rel=1e-12)
    # restitution: VV is symplectic at e = 1 (error ~ dt^2, verification.md 2.1 gives 2e-5);
    # with a dashpot the onset and end of the contact inside a step are integrated and the
    # dashpot is corrected for its half-step lag (ext/contact.c damping_factor), so the
    # requested e is met to 0.5 % (measured 0.2 % at e = 0.1, docs/accuracy.md (d); it was first
    # order, 0.02 at T/50, before)
    tol = 2e-5 if e == 1.0 else 5e-3 * e
    assert abs(out["e"] - e) <= tol
    # contact duration counted in whole steps lies in [T - dt, T], i.e. [0.98, 1.00] T_bc
    t_contact = out["steps"] * out["dt"]
    assert 0.98 * ref["T"] - 1e-15 <= t_contact <= ref["T"] * (1 + 1e-9)
    # peak overlap (interpolated between step ends): 0.5 % from the integration at T/50, plus,
    # with a dashpot, the extra stiffness of the dashpot's half-step lag, relative c w_n dt
    # (docs/core.md: the dashpot is corrected, the spring is not), and its share of the
    # damping before the peak, together below 2 zeta w_n dt (measured: 2.2 % at e = 0.1,
    # bound 4.6 %)
    tol = 5e-3 + 2 * ref["zeta"] * ref["wn"] * out["dt"]
    assert out["dmax"] == pytest.approx(ref["dmax"], rel=tol)


def test_restitution_met_at_every_dt_and_phase():
    # the restitution error was first order in dt (the dashpot's jump at first touch, 7.5e-3
    # at T/50 for e = 0.5); now the requested e holds to 0.5 % at T/25, T/50 and T/100 and at
    # every landing phase (e = 0.5: measured below 0.1 %)
    phases = np.linspace(0.05, 0.95, 7)
    for f in (2.0, 1.0, 0.5):
        for p in phases:
            out = collision(0.5, phase=p, dt_factor=f)
            assert abs(out["e"] - 0.5) <= 2.5e-3, (f, p, out["e"])


def test_elastic_energy_stays_in_verlet_band():
    # e = 1: total energy (kinetic + spring) during the contact may only oscillate inside the
    # velocity-Verlet band (w dt)^2/4 of E0 (verification.md TS-1); 10 % slack for the
    # entry/exit steps where the spring switches on and off
    out = collision(1.0, keep_history=True)
    ref = closed_form(1.0, K, out["M"], 1.0)
    E = np.array([h[2] for h in out["history"]])
    E0 = 0.5 * out["M"] * 1.0 ** 2
    band = (ref["wn"] * out["dt"]) ** 2 / 4
    assert np.max(np.abs(E - E0)) / E0 <= 1.1 * band
    assert np.abs(E[-1] - E0) / E0 <= 1e-4


@pytest.mark.parametrize("e", [1.0, 0.9])
def test_oblique_gross_sliding(e):
    # Rigid-body impulse relations (verification.md 2.3): sliding throughout needs
    # v_ct >= 3.5 mu (1+e) v_n; here v_t/(mu v_n) = 20. Expect v_t' = v_t - mu (1+e) v_n and
    # R w' = 2.5 mu (1+e) v_n, with e the realised restitution. Tolerance 0.5 %: the lever arm
    # (0.1 %) and the tensile tail of the unclamped dashpot, which the Coulomb cap excludes
    # (< 0.1 % of the normal impulse at e = 0.9).
    mu, vn = 0.1, 1.0
    vt = 20 * mu * vn
    # a stiff contact (k = 1e8 N/m: peak overlap 0.1 % of R), since the rigid-body relations
    # take the lever arm as R while the contact point sits at R - delta
    out = collision(e, wall=True, friction=mu, vt=vt, k=1e8)
    e_real = out["e"]
    vt_after = out["v"][0, 0]
    spin = out["w"][0, 1] * R      # rolling forward about +y for motion along +x
    assert vt_after == pytest.approx(vt - mu * (1 + e_real) * vn, rel=5e-3)
    assert spin == pytest.approx(2.5 * mu * (1 + e_real) * vn, rel=5e-3)


def test_hertz_normal_impact_co2():
    # Chung & Ooi test 2 (verification.md 3, CO-2): Al alloy sphere R = 0.1 m at 0.2 m/s on a
    # rigid plane (E_wall 1e6 x larger, so E* = E/(1 - nu^2)); Hertz: delta_max = 4.972e-5 m,
    # t_c = 7.317e-4 s. Tolerances: 0.5 % on delta_max (4-digit reference, sampling), t_c within
    # one step plus 0.5 %.
    out = collision(1.0, wall=True, law="hertz", youngs=7.0e10, wall_youngs=7.0e16,
                    poisson=0.30, rho=2699.0, r=0.10, v0=0.2)
    assert out["e"] == pytest.approx(1.0, abs=1e-4)
    assert out["dmax"] == pytest.approx(4.972e-5, rel=5e-3)
    tc = out["steps"] * out["dt"]
    assert abs(tc - 7.317e-4) <= out["dt"] + 5e-3 * 7.317e-4


def test_requested_restitution_is_what_collision_yields():
    # the mapping e -> zeta is the manual's and the force is not clamped (documented in
    # ext/contact.c): the collision must not come out at the clamped value e_F (2.2), which
    # for e = 0.5 would be 0.550
    out = collision(0.5, phase=0.5, dt_factor=0.25)
    assert abs(out["e"] - 0.5) < 0.005
    assert abs(out["e"] - 0.55028) > 0.04
