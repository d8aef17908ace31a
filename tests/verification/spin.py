"""Helper for the spin cases of Chung & Ooi (CO-6..CO-8): one impact of a spinning sphere.

The plain head-on and oblique impacts use ``tests/impact.py`` (`collision`); this adds initial
spins and a second sphere of another size and density, and runs until the contact has ended.
"""
import math

import ballast


def spin_impact(law, e, mu, r1, rho1, v_n, spin, youngs=None, poisson=0.3, k=None,
                rns=2.0 / 7.0, rzs=2.0 / 7.0, partner="wall", r2=None, rho2=None,
                partner_spin=0.0, partner_velocity=0.0):
    """Sphere 1 (radius r1 [m], density rho1) moves along +x at v_n [m/s] spinning at ``spin``
    [rad/s] about +z, onto a rigid plane x = 0+ (``partner="wall"``, E or k 1e6 x larger:
    verification.md trap 1) or onto sphere 2 (radius r2, density rho2, moving at
    ``partner_velocity`` along x with spin ``partner_spin`` about z). g = 0.

    Returns dict of final velocities ``v1``, ``v2`` (3,), spins ``w1``, ``w2`` (3,) and the
    realised restitution ``e`` (relative normal speed ratio).
    """
    s = ballast.Scene(gravity=(0, 0, 0), contact_law=law)
    props = dict(restitution=e, friction=mu, poisson_ratio=poisson, stiffness_ratio=rns,
                 damping_ratio=rzs)
    stiff = dict(youngs_modulus=youngs) if youngs is not None else dict(normal_stiffness=k)
    big = ({"youngs_modulus": 1e6 * youngs} if youngs is not None
           else {"normal_stiffness": 1e6 * k})
    s.add_material("a", density=rho1, **stiff, **props)
    vref = 2 * abs(v_n) if law == "hertz" else None
    if partner == "wall":
        s.add_material("w", density=rho1, **big, **props)
        probe = _probe(s, law, r1, wall=True)
        dt = ballast.Simulation(probe, impact_velocity=vref, progress=False).dt
        gap = v_n * dt * 3.37
        s.add_sphere((-r1 - gap, 0, 0), r1, "a", velocity=(v_n, 0, 0), angular_velocity=(0, 0, spin))
        s.add_plane((0, 0, 0), (-1, 0, 0), "w", name="wall")
    else:
        s.add_material("b", density=rho2, **stiff, **props)
        probe = _probe(s, law, r1, wall=False, r2=r2)
        dt = ballast.Simulation(probe, impact_velocity=vref, progress=False).dt
        vrel = v_n - partner_velocity
        gap = vrel * dt * 3.37
        s.add_sphere((0, 0, 0), r1, "a", velocity=(v_n, 0, 0), angular_velocity=(0, 0, spin))
        s.add_sphere((r1 + r2 + gap, 0, 0), r2, "b", velocity=(partner_velocity, 0, 0),
                     angular_velocity=(0, 0, partner_spin))
    sim = ballast.Simulation(s, dt=dt, impact_velocity=vref, progress=False)
    seen = False
    for _ in range(200000):
        sim.run(steps=1)
        c = sim.n_contacts
        seen = seen or c > 0
        if seen and c == 0:
            sim.run(steps=1)   # the second half kick of the force that completes the contact
            break
    v, w = sim.spheres.velocity.copy(), sim.spheres.angular_velocity.copy()
    out = dict(v1=v[0], w1=w[0], dt=dt, sim=sim)
    if partner == "wall":
        out["e"] = -v[0, 0] / v_n
    else:
        out.update(v2=v[1], w2=w[1], e=(v[1, 0] - v[0, 0]) / (v_n - partner_velocity))
    return out


def _probe(scene, law, r1, wall, r2=None):
    p = ballast.Scene(gravity=(0, 0, 0), contact_law=law)
    for m in scene.materials:
        p.add_material(m.name, **m.to_dict())
    p.add_sphere((0, 0, 0), r1, "a")
    if wall:
        p.add_plane((r1, 0, 0), (-1, 0, 0), "w")
    else:
        p.add_sphere((r1 + r2, 0, 0), r2, "b")
    return p


def sphere_mass(r, rho):
    return rho * 4.0 / 3.0 * math.pi * r ** 3
