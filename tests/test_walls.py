"""Spheres on planes and meshes: static load, one contact at shared edges and vertices."""
import math

import numpy as np
import pytest

import ballast

R, RHO, K, G = 0.01, 2600.0, 1e5, 9.81
M = RHO * 4 / 3 * math.pi * R ** 3


def _scene(mu=0.5, e=0.5, gravity=(0, 0, -G)):
    s = ballast.Scene(gravity=gravity)
    s.add_material("ball", density=RHO, normal_stiffness=K, restitution=e, friction=mu)
    s.add_material("wall", density=RHO, normal_stiffness=K, restitution=e, friction=mu)
    return s


def _grid_mesh(nx=4, ny=4, size=0.08):
    """A flat square of nx x ny cells, each split into two triangles (shared edges and
    vertices where 6 triangles meet)."""
    xs = np.linspace(-size / 2, size / 2, nx + 1)
    ys = np.linspace(-size / 2, size / 2, ny + 1)
    v = np.array([(x, y, 0.0) for y in ys for x in xs])
    t = []
    for j in range(ny):
        for i in range(nx):
            a = j * (nx + 1) + i
            b, c, d = a + 1, a + nx + 1, a + nx + 2
            t += [(a, b, d), (a, d, c)]
    return v, np.array(t)


def test_sphere_rests_on_plane_with_its_weight():
    # after the bounce decays (zeta w_n t ~ 70 e-folds) the plane carries m g to round-off;
    # tolerance 1e-9 relative
    s = _scene()
    s.add_sphere((0.003, -0.002, R + 0.002), R, "ball")
    s.add_plane((0, 0, 0), (0, 0, 1), "wall", name="floor")
    sim = ballast.Simulation(s, progress=False)
    sim.run(time=0.4)
    assert sim.walls["floor"].force == pytest.approx([0, 0, -M * G], rel=1e-9, abs=1e-12 * M * G)
    assert len(sim.contacts()["i"]) == 1
    # and the overlap is the static one, m g / Kn
    assert R - sim.spheres.position[0, 2] == pytest.approx(M * G / K, rel=1e-9)


@pytest.mark.parametrize("where", [(0.013, 0.007), (0.01, 0.01), (0.0, 0.0), (0.005, 0.005)],
                         ids=["face", "diagonal-edge", "vertex-6-triangles", "edge-midpoint"])
def test_sphere_rests_on_mesh_with_its_weight(where):
    # wherever it lands, face, shared edge or shared vertex, a flat mesh gives one contact
    # carrying m g (1e-9 relative), exactly like a plane
    s = _scene()
    v, t = _grid_mesh()
    s.add_mesh(v, t, "wall", name="floor")
    s.add_sphere((where[0], where[1], R + 0.002), R, "ball")
    sim = ballast.Simulation(s, progress=False)
    sim.run(time=0.4)
    assert sim.walls["floor"].force == pytest.approx([0, 0, -M * G], rel=1e-9, abs=1e-12 * M * G)
    c = sim.contacts()
    assert len(c["i"]) == 1 and c["j"][0] == -1
    assert R - sim.spheres.position[0, 2] == pytest.approx(M * G / K, rel=1e-9)


@pytest.mark.parametrize("path", ["across-edges", "through-vertices"])
def test_rolling_over_shared_edges_and_vertices_feels_one_contact(path):
    # a sphere placed at its static overlap and rolling without slip (v = w R) over a flat
    # triangulated floor: the normal force must stay m g (1e-6 relative) and the contact
    # count 1 at every step, also when the contact point passes a shared edge or a vertex
    # where six triangles meet (a duplicate contact would double the force)
    s = _scene(e=0.5)
    v, t = _grid_mesh(nx=4, ny=4, size=0.16)
    s.add_mesh(v, t, "wall", name="floor")
    d0 = M * G / K
    if path == "across-edges":
        start, vel = (-0.06, 0.013, R - d0), (0.5, 0.0, 0.0)
    else:
        start, vel = (-0.06, -0.06, R - d0), (0.5, 0.5, 0.0)   # along the cell diagonals
    vel = np.array(vel)
    omega = np.cross([0, 0, 1], vel) / (R - d0)
    s.add_sphere(start, R, "ball", velocity=vel, angular_velocity=omega)
    sim = ballast.Simulation(s, progress=False)
    fn, count = [], []
    while sim.spheres.position[0, 0] < 0.05:
        sim.run(steps=25)
        c = sim.contacts()
        count.append(len(c["i"]))
        fn.append(-sim.walls["floor"].force[2])
    assert set(count) == {1}
    assert np.max(np.abs(np.array(fn) / (M * G) - 1)) < 1e-6
    assert len(fn) > 100     # sampled often while crossing 8 triangle boundaries


def test_sphere_in_concave_corner_touches_both_faces():
    # a real second contact is not suppressed: in the corner of an L-shaped mesh (floor and a
    # vertical face) the sphere pressed by gravity along -x and -z touches both faces
    s = _scene(mu=0.0, gravity=(-G, 0, -G))
    v = np.array([(0, -0.05, 0), (0.1, -0.05, 0), (0.1, 0.05, 0), (0, 0.05, 0),
                  (0, -0.05, 0.1), (0, 0.05, 0.1)], dtype=float)
    t = np.array([(0, 1, 2), (0, 2, 3), (0, 3, 5), (0, 5, 4)])
    s.add_mesh(v, t, "wall", name="corner")
    s.add_sphere((R + 0.001, 0.001, R + 0.001), R, "ball")
    sim = ballast.Simulation(s, progress=False)
    sim.run(time=0.4)
    c = sim.contacts()
    assert len(c["i"]) == 2
    assert sim.walls["corner"].force == pytest.approx([-M * G, 0, -M * G], rel=1e-8,
                                                      abs=1e-10 * M * G)


def test_moving_plane_prescribed_motions():
    # a plane moving at constant velocity and a sinusoid: wall_position follows x0 + v t and
    # x0 + A sin(2 pi f t) exactly (it is prescribed), and a sphere resting on the rising
    # floor is carried up with it
    s = _scene()
    s.add_plane((0, 0, 0), (0, 0, 1), "wall", name="lift",
                motion=ballast.ConstantVelocity((0, 0, 0.01)))
    s.add_plane((0, 0, 1.0), (0, 0, -1), "wall", name="shaker",
                motion=ballast.Sinusoid((0, 0, 0.002), frequency=5.0))
    s.add_sphere((0, 0, R - M * G / K), R, "ball")
    sim = ballast.Simulation(s, progress=False)
    sim.run(time=0.3)
    t = sim.time
    assert sim.walls["lift"].position == pytest.approx([0, 0, 0.01 * t], abs=1e-15)
    assert sim.walls["shaker"].position[2] == pytest.approx(
        1.0 + 0.002 * math.sin(2 * math.pi * 5 * t), abs=1e-15)
    assert sim.spheres.position[0, 2] == pytest.approx(0.01 * t + R - M * G / K, abs=2e-5)
