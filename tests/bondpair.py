"""The bonded pair of verification.md 5.2 and a kinematic driver for it.

Two spheres R = 0.01 m touching (L = 0.02 m), rho = 2650 kg/m^3, bond radius multiplier 1
(Rb = 0.01 m, A = 3.14159e-4 m^2, I = 7.85398e-9 m^4, J = 1.57080e-8 m^4),
kn = 5e10 Pa/m, ks = 2e10 Pa/m, strengths 1 MPa.

The driver moves sphere 1 (and optionally sphere 0) by prescribed velocities: both spheres are
held (``fixed=True``), so the integrator leaves them alone, and each step sets the new
position ``x + v dt`` together with the velocity ``v`` and spin ``w`` that the bond increments
read. The bond law is then probed with exactly known relative motion.
"""
import math

import numpy as np

import ballast

R, L, RHO = 0.01, 0.02, 2650.0
KN, KS = 5e10, 2e10
SIG_C = TAU_C = 1e6
A = math.pi * R ** 2
I = math.pi * R ** 4 / 4
J = math.pi * R ** 4 / 2


def pair_scene(model="parallel", fixed=(True, True), strengths=(SIG_C, TAU_C), stiff=(KN, KS),
               rolling_friction=0.0, friction=0.0, gap=0.0):
    sc = ballast.Scene(gravity=(0, 0, 0))
    sc.add_material("rock", density=RHO, youngs_modulus=1e9, restitution=0.5,
                    friction=friction, rolling_friction=rolling_friction)
    a = sc.add_sphere((0, 0, 0), R, "rock", fixed=fixed[0])
    b = sc.add_sphere((L + gap, 0, 0), R, "rock", fixed=fixed[1])
    sc.add_bond(a, b, model=model, normal_stiffness=stiff[0], shear_stiffness=stiff[1],
                tensile_strength=strengths[0], shear_strength=strengths[1])
    return sc


class Driver:
    """Prescribed motion of the held spheres of a simulation, one step at a time."""

    def __init__(self, sim):
        self.sim = sim
        self.x = np.array(sim.spheres.position)

    def step(self, v, w):
        """v, w: (N, 3) velocity [m/s] and spin [rad/s] of each sphere over the next step."""
        sim = self.sim
        self.x = self.x + np.asarray(v) * sim.dt
        sim.spheres.position = self.x
        sim.spheres.velocity[...] = v
        sim.spheres.angular_velocity[...] = w
        sim.run(steps=1)

    def set_positions(self, x, v, w):
        sim = self.sim
        self.x = np.array(x)
        sim.spheres.position = self.x
        sim.spheres.velocity[...] = v
        sim.spheres.angular_velocity[...] = w
        sim.run(steps=1)


def run_until_break(sim, drive, max_steps):
    """Drive until the bond breaks; returns (bond state before the break step, steps)."""
    d = Driver(sim)
    last = None
    for k in range(max_steps):
        before = (sim.bonds.force.copy(), sim.bonds.moment.copy())
        v, w = drive(k)
        d.step(v, w)
        if not sim.bonds.intact[0]:
            return (before[0][0], before[1][0]), k + 1
        last = before
    raise AssertionError(f"the bond did not break in {max_steps} steps (last {last})")
