"""Time-step rule, refusal of unstable steps, StabilityError, thread independence."""
import math

import numpy as np
import pytest

import ballast
from ballast.timestep import time_step

R, RHO, K, G = 0.01, 2600.0, 1e5, 9.81
M = RHO * 4 / 3 * math.pi * R ** 3


def _resting(mu=0.5, e=0.5, rns=1.0, kick=(0.0, 0.0, 0.0)):
    s = ballast.Scene(gravity=(0, 0, -G))
    s.add_material("b", density=RHO, normal_stiffness=K, restitution=e, friction=mu,
                   stiffness_ratio=rns)
    s.add_sphere((0, 0, R - M * G / K), R, "b", velocity=kick)
    s.add_plane((0, 0, 0), (0, 0, 1), "b", name="floor")
    return s


def test_rule_is_t_bc_over_50_and_covers_the_tangential_mode():
    # sphere on a wall of its material: Kn = k, M = m. Frictionless: dt = T_bc/50.
    # With friction the stick mode w_t = sqrt(3.5 rns) w_n governs (1.87 w_n at rns = 1,
    # verification.md TS-3), so dt shrinks by that factor (up to the damping factor sqrt(1-z^2))
    z = -math.log(0.5) / math.sqrt(math.pi ** 2 + math.log(0.5) ** 2)
    wn = math.sqrt(K / M)
    tbc = math.pi / (wn * math.sqrt(1 - z * z))
    rep = time_step(_resting(mu=0.0))
    assert rep.dt == pytest.approx(tbc / 50, rel=1e-12)
    assert rep.dt_crit == pytest.approx(2 * (math.sqrt(1 + z * z) - z) / wn, rel=1e-12)
    rep_f = time_step(_resting(mu=0.5))
    assert "tangential" in rep_f.governing
    wt = math.sqrt(3.5) * wn
    zt = 1.0 * z * math.sqrt(3.5)          # Cs = rzs Cn on the tangential mass M/3.5
    assert rep_f.dt == pytest.approx(math.pi / (wt * math.sqrt(1 - zt * zt)) / 50, rel=1e-12)
    # legacy icont refines it
    assert time_step(_resting(mu=0.0), icont=4).dt == pytest.approx(tbc / 200, rel=1e-12)


def test_rule_guards_vanishing_restitution():
    # e -> 0 sends zeta -> 1 and T_bc -> inf (verification.md CO-3 note, TS-2): the rule must
    # stay a tenth of the stability limit, and such a run must not blow up
    s = _resting(mu=0.0, e=1e-20)
    rep = time_step(s)
    assert math.isfinite(rep.dt) and rep.dt <= 0.1 * rep.dt_crit * (1 + 1e-12)
    sim = ballast.Simulation(s, progress=False)
    sim.run(steps=5000)
    assert sim.walls["floor"].force[2] == pytest.approx(-M * G, rel=1e-6)


def test_unstable_dt_is_refused_with_the_limit():
    s = _resting()
    rep = time_step(s)
    with pytest.raises(ballast.TimeStepError) as err:
        ballast.Simulation(s, dt=1.5 * rep.dt_crit, progress=False)
    assert f"{rep.dt_crit:.6g}" in str(err.value)
    assert "force_dt" in str(err.value)


def test_forced_unstable_run_raises_stability_error():
    # a sphere squeezed between two planes (5 % overlap each, g = 0) keeps a persistent
    # contact, so at 3x the stability limit its normal mode grows geometrically (TS-1:
    # |lambda| > 1 per step); the run must stop with StabilityError naming the step, the
    # sphere and a safe dt. A 1 mm/s kick seeds the growing mode.
    s = ballast.Scene(gravity=(0, 0, 0))
    s.add_material("b", density=RHO, normal_stiffness=K, restitution=0.5, friction=0.5)
    s.add_sphere((0, 0, 0.95 * R), R, "b", velocity=(0, 0, 1e-3))
    s.add_plane((0, 0, 0), (0, 0, 1), "b", name="floor")
    s.add_plane((0, 0, 1.9 * R), (0, 0, -1), "b", name="lid")
    rep = time_step(s)
    sim = ballast.Simulation(s, dt=3 * rep.dt_crit, force_dt=True, progress=False)
    with pytest.raises(ballast.StabilityError) as err:
        sim.run(steps=2000)
    exc = err.value
    assert exc.particle == 0
    assert 0 < exc.step < 200
    assert exc.safe_dt == pytest.approx(rep.dt, rel=1e-12)
    assert exc.kind in ("overlap", "energy", "nan")
    assert f"step {exc.step}" in str(exc) and "sphere 0" in str(exc)
    # at the rule's dt the same scene runs quietly
    sim = ballast.Simulation(s, progress=False)
    sim.run(steps=2000)


def test_tangential_mode_limit_is_where_stick_oscillation_grows():
    # TS-3: mu = 1, rns = 1, no dashpots, a small tangential kick that keeps the contact stuck.
    # At 1.05 x 2/w_t the tangential oscillation grows, at 0.95 x it stays bounded, which shows
    # that the stick mode (not the normal one) sets the limit the rule must cover
    # (the normal mode, w_n dt ~ 1.1, is stable in both)
    def run(factor):
        s = ballast.Scene(gravity=(0, 0, -G))
        s.add_material("b", density=RHO, normal_stiffness=K, restitution=1.0, friction=1.0,
                       damping_ratio=0.0)
        s.add_sphere((0, 0, R - M * G / K), R, "b", velocity=(1e-4, 0, 0))
        s.add_plane((0, 0, 0), (0, 0, 1), "b", name="floor")
        wt = math.sqrt(3.5 * K / M)
        sim = ballast.Simulation(s, dt=factor * 2 / wt, force_dt=True, progress=False)
        vmax = 0.0
        try:
            for _ in range(60):
                sim.run(steps=5)
                vmax = max(vmax, abs(sim.spheres.velocity[0, 0]))
        except ballast.StabilityError:
            return math.inf
        return vmax
    # below the limit the 0.1 mm/s kick stays bounded (1 %); above, it grows within a few steps
    # until the Coulomb cap turns it into dissipative sliding, so growth shows as a jump
    # (measured: x1.0 at 0.95, x3.9 at 1.05)
    assert run(0.95) <= 1.01e-4
    assert run(1.05) > 2e-4


def _packing(n_side=12, threads=1):
    rng = np.random.default_rng(3)
    s = ballast.Scene(gravity=(0, 0, -G))
    s.add_material("b", density=RHO, normal_stiffness=K, restitution=0.5, friction=0.5,
                   rolling_friction=0.05)
    g = np.stack(np.meshgrid(*[np.arange(n_side)] * 3, indexing="ij"), -1).reshape(-1, 3)
    # a slightly compressed lattice: most neighbours overlap from the start
    c = (g + 0.5) * 1.96 * R + rng.uniform(-0.02, 0.02, g.shape) * R
    s.add_spheres(c, R * rng.uniform(0.97, 1.0, len(c)), "b",
                  velocities=rng.normal(0, 0.05, c.shape))
    L = n_side * 1.96 * R
    s.add_plane((0, 0, 0), (0, 0, 1), "b", name="floor")
    s.add_plane((0, 0, 0), (1, 0, 0), "b", name="x0")
    s.add_plane((L, 0, 0), (-1, 0, 0), "b", name="x1")
    v = np.array([(0, 0, 0), (L, 0, 0), (L, L, 0), (0, L, 0)], float) + (0, 0, 0.0)
    s.add_mesh(v + (0, 0, 0), [(0, 1, 2), (0, 2, 3)], "b", name="meshfloor")
    s.add_plane((0, 0, 0), (0, 1, 0), "b", name="y0")
    s.add_plane((0, L, 0), (0, -1, 0), "b", name="y1")
    return ballast.Simulation(s, threads=threads, progress=False)


def test_one_and_two_threads_agree_bitwise():
    # forces are summed per sphere over its contacts in a fixed order, so the number of
    # threads cannot change a single bit (1728 spheres > the 1024 threshold for threading)
    a, b = _packing(threads=1), _packing(threads=2)
    for sim in (a, b):
        sim.run(steps=1500)
    assert a.neighbour_builds > 1
    assert len(a.contacts()["i"]) > 1000
    for name in ("position", "velocity", "angular_velocity"):
        assert np.array_equal(getattr(a.spheres, name), getattr(b.spheres, name))
    assert np.array_equal(a.wall_forces(), b.wall_forces())
