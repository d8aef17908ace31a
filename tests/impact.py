"""Helpers for single-contact tests: build a binary collision and record it step by step."""
import math

import numpy as np

import ballast


def closed_form(e, kn, M, v0):
    """Linear spring-dashpot normal impact, verification.md 2.1 (contact ends at zero overlap)."""
    zeta = 0.0 if e >= 1 else -math.log(e) / math.sqrt(math.pi ** 2 + math.log(e) ** 2)
    wn = math.sqrt(kn / M)
    wd = wn * math.sqrt(1 - zeta ** 2)
    dmax = v0 / wn * math.exp(-zeta * math.acos(zeta) / math.sqrt(1 - zeta ** 2))
    return dict(zeta=zeta, wn=wn, T=math.pi / wd, dmax=dmax)


def collision(e, wall=False, phase=0.37, dt_factor=1.0, k=1e5, r=0.01, rho=2600.0, v0=1.0,
              friction=0.0, vt=0.0, law="linear", youngs=None, wall_youngs=None, poisson=0.25,
              rolling=0.0, keep_history=False, **simkw):
    """Run one head-on (or oblique) collision with g = 0; return measurements.

    The first touch falls at fraction ``phase`` of a step, so results do not hinge on a lucky
    landing. Returns dict: e (realised), steps_in_contact, dmax, dt, velocities, history.
    """
    scene = ballast.Scene(gravity=(0, 0, 0), contact_law=law)
    props = dict(restitution=e, friction=friction, poisson_ratio=poisson, rolling_friction=rolling)
    if youngs is None:
        scene.add_material("m", density=rho, normal_stiffness=k, **props)
    else:
        scene.add_material("m", density=rho, youngs_modulus=youngs, **props)
    if wall:
        if wall_youngs is None and youngs is None:
            scene.add_material("w", density=rho, normal_stiffness=k, **props)
        else:
            scene.add_material("w", density=rho, youngs_modulus=wall_youngs or youngs, **props)
    m = rho * 4 / 3 * math.pi * r ** 3
    # dt from the rule (frictionless: the normal mode governs), then scaled
    probe = ballast.Scene(gravity=(0, 0, 0), contact_law=law)
    for mat in scene.materials:
        probe.add_material(mat.name, **mat.to_dict())
    probe.add_sphere((0, 0, 0), r, "m")
    if wall:
        probe.add_plane((0, 0, -r), (0, 0, 1), "w")
    else:
        probe.add_sphere((2 * r, 0, 0), r, "m")
    vref = v0 if law == "hertz" else None
    dt = ballast.Simulation(probe, impact_velocity=vref, progress=False).dt * dt_factor
    gap = v0 * dt * (3 + phase)          # closes during the 4th step
    if wall:
        scene.add_sphere((0, 0, r + gap), r, "m", velocity=(vt, 0, -v0))
        scene.add_plane((0, 0, 0), (0, 0, 1), "w", name="wall")
    else:
        scene.add_sphere((0, 0, 0), r, "m", velocity=(0.5 * v0, 0.5 * vt, 0))
        scene.add_sphere((2 * r + gap, 0, 0), r, "m", velocity=(-0.5 * v0, -0.5 * vt, 0))
    sim = ballast.Simulation(scene, dt=dt, impact_velocity=vref, progress=False, **simkw)
    hist = []
    steps, seen, deltas = 0, False, []
    for _ in range(100000):
        sim.run(steps=1)
        x = sim.spheres.position
        if wall:
            delta = r - x[0, 2]
        else:
            delta = 2 * r - (x[1, 0] - x[0, 0])
        if delta > 0:
            seen = True
            steps += 1
            deltas.append(delta)
        if keep_history:
            en = sim.energies()
            hist.append((sim.time, delta, en["kinetic"] + en["elastic"],
                         sim.contacts()["normal_force"].copy()))
        if seen and delta <= 0 and _separating(sim, wall):
            # the step the contact ended in adds the rest of its dashpot (ext/contact.c
            # exit_forces), whose second half kick comes with the next step
            sim.run(steps=1)
            break
    # peak overlap: parabola through the largest sample and its neighbours (removes the
    # sampling error of step ends, up to (w dt/2)^2/2)
    d = np.array(deltas)
    k = int(np.argmax(d))
    dmax = d[k]
    if 0 < k < len(d) - 1:
        a, b, c = d[k - 1], d[k], d[k + 1]
        den = a - 2 * b + c
        if den < 0:
            dmax = b - (a - c) ** 2 / (8 * den)
    v = sim.spheres.velocity.copy()
    w = sim.spheres.angular_velocity.copy()
    if wall:
        e_out = v[0, 2] / v0
    else:
        e_out = (v[1, 0] - v[0, 0]) / v0
    M = m if wall else m / 2
    return dict(e=e_out, steps=steps, dmax=dmax, dt=dt, v=v, w=w, m=m, M=M, history=hist,
                sim=sim)


def _separating(sim, wall):
    v = sim.spheres.velocity
    return v[0, 2] > 0 if wall else v[1, 0] - v[0, 0] > 0
