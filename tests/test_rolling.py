"""Rolling friction (Ai et al. 2011 type C) against RR-1 and RR-2 of verification.md 6.2-6.3."""
import math

import numpy as np
import pytest

import ballast

R, RHO, G = 0.02, 2500.0, 9.81


def _scene(mu, mur, gravity, velocity=(0, 0, 0)):
    s = ballast.Scene(gravity=gravity)
    s.add_material("ball", density=RHO, normal_stiffness=1e5, restitution=0.5, friction=mu,
                   rolling_friction=mur, damping_ratio=1.0)
    m = RHO * 4 / 3 * math.pi * R ** 3
    s.add_sphere((0, 0, R - m * math.sqrt(gravity[0] ** 2 + gravity[2] ** 2) / 1e5), R, "ball",
                 velocity=velocity)
    s.add_plane((0, 0, 0), (0, 0, 1), "ball", name="floor")
    return s, m


def test_rr1_sliding_then_rolling_to_rest():
    # RR-1 worked example: v0 = 1 m/s, w0 = 0, mu = 0.8, mu_r = 0.1: slip ends at
    # t_s = 0.03998 s with v_s = 0.6863 m/s; total 0.3698 m in 1.019 s. Tolerance 1 %
    # (verification.md); then a true rest, |w| < 1e-6 rad/s (the type-C spring holds it)
    s, m = _scene(0.8, 0.1, (0, 0, -G), velocity=(1.0, 0, 0))
    sim = ballast.Simulation(s, progress=False)
    # slip phase: contact-point velocity v - w R reaches zero at t_s
    ts = 1.0 / (G * (3.5 * 0.8 - 2.5 * 0.1))
    sim.run(time=ts * 0.5)
    v, w = sim.spheres.velocity[0, 0], sim.spheres.angular_velocity[0, 1]
    assert v - w * R > 0.05                     # still slipping halfway
    sim.run(time=ts * 0.6)
    v, w = sim.spheres.velocity[0, 0], sim.spheres.angular_velocity[0, 1]
    assert v == pytest.approx(0.6863, rel=1e-2)
    # rolling now: the contact point moves at most 0.2 % of v (the lever arm is R - delta,
    # delta/R = 4e-4, and the tangential spring is compliant)
    assert abs(v - w * R) < 2e-3 * v
    t_stop = None
    while sim.time < 1.6:
        sim.run(time=0.002)
        # stopped: below 2 mm/s, which a deceleration of 0.70 m/s^2 removes in 3 ms (0.3 %);
        # after that the elastic rolling spring lets the last creep die out
        if t_stop is None and abs(sim.spheres.velocity[0, 0]) < 2e-3:
            t_stop = sim.time
    assert t_stop == pytest.approx(1.019, rel=1e-2)
    assert sim.spheres.position[0, 0] == pytest.approx(0.3698, rel=1e-2)
    assert np.abs(sim.spheres.angular_velocity[0]).max() < 1e-6
    assert np.abs(sim.spheres.velocity[0]).max() < 1e-6 * 1.0


@pytest.mark.parametrize("angle,moves", [(15.0, False), (20.0, True)])
def test_rr2_incline(angle, moves):
    # RR-2: mu_r = 0.3, mu = 0.8. At 15 deg (tan = 0.268 < mu_r) the sphere stays put (creep
    # below 1e-6 m/s after the transient); at 20 deg it rolls with
    # a = (5/7) g (sin b - mu_r cos b) = 0.4212 m/s^2 (1 %). The incline is a tilted gravity.
    b = math.radians(angle)
    s, m = _scene(0.8, 0.3, (G * math.sin(b), 0, -G * math.cos(b)))
    sim = ballast.Simulation(s, progress=False)
    sim.run(time=0.1)                       # transient: springs load up
    x0, t0 = sim.spheres.position[0, 0], sim.time
    v0 = sim.spheres.velocity[0, 0]
    sim.run(time=0.4)
    x1, t1 = sim.spheres.position[0, 0], sim.time
    v1 = sim.spheres.velocity[0, 0]
    if moves:
        a = (v1 - v0) / (t1 - t0)
        assert a == pytest.approx((5 / 7) * G * (math.sin(b) - 0.3 * math.cos(b)), rel=1e-2)
        # rolling, not sliding: contact-point speed small
        assert abs(v1 - sim.spheres.angular_velocity[0, 1] * R) < 2e-3 * v1
    else:
        assert abs(v1) < 1e-6
        assert abs(x1 - x0) < 1e-6
