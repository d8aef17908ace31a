"""Simulation.set_wall_velocity: a wall continues from where it is (no jump), at the new
velocity, so a servo can change it every few steps."""
import numpy as np

import ballast


def test_set_wall_velocity_continues_without_jump():
    sc = ballast.Scene(gravity=(0, 0, 0))
    sc.add_material("m", density=1000.0, normal_stiffness=1e4)
    sc.add_sphere(center=(0, 0, 1), radius=0.1, material="m")
    sc.add_plane(point=(0, 0, 0), normal=(0, 0, 1), material="m", name="floor",
                 motion=ballast.scene.ConstantVelocity((0, 0, 0.2)))
    sim = ballast.Simulation(sc, progress=False)
    sim.run(steps=100)
    t1 = sim.time
    z1 = sim.walls["floor"].displacement[2]
    assert z1 == np.float64(0.2 * t1) or abs(z1 - 0.2 * t1) < 1e-15
    sim.set_wall_velocity("floor", (0, 0, -0.5))
    assert sim.walls["floor"].displacement[2] == z1            # no jump at the switch
    sim.run(steps=100)
    expect = z1 - 0.5 * (sim.time - t1)
    assert abs(sim.walls["floor"].displacement[2] - expect) < 1e-15
