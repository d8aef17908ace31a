"""Clumps in contact: planes, meshes, spheres and other clumps under both laws; effective-mass
restitution (verification.md 7.3); threads, restart and scene-file round trip."""
import math

import numpy as np
import pytest

import ballast
from ballast.clumps import ClumpTemplate, quat_to_matrix
from ballast.runfile import read_checkpoint

R = 0.01
DUMBBELL = ClumpTemplate([(-0.005, 0, 0), (0.005, 0, 0)], [R, R])   # r1 = r2, d = R


def _scene(law="linear", g=(0, 0, -9.81), e=0.5, mu=0.5):
    sc = ballast.Scene(gravity=g, contact_law=law)
    kw = dict(restitution=e, friction=mu)
    if law == "linear":
        sc.add_material("g", density=2600.0, normal_stiffness=1e5, **kw)
    else:
        sc.add_material("g", density=2600.0, youngs_modulus=1e8, poisson_ratio=0.25, **kw)
    return sc


def _floor_mesh():
    v = np.array([[-0.1, -0.1, 0], [0.1, -0.1, 0], [0.1, 0.1, 0], [-0.1, 0.1, 0]])
    return v, np.array([[0, 1, 2], [0, 2, 3]])


@pytest.mark.parametrize("law", ["linear", "hertz"])
@pytest.mark.parametrize("wall", ["plane", "mesh"])
def test_clump_comes_to_rest_carrying_its_weight(law, wall):
    # a tilted 3-sphere clump dropped onto a plane or a two-triangle mesh settles; the wall
    # then carries its weight m g (static: 1e-6 relative once the motion has died out)
    sc = _scene(law)
    t = ClumpTemplate([(0, 0, 0), (0.008, 0, 0), (0, 0.006, 0.003)], [0.005, 0.004, 0.004])
    sc.add_clump(t, center=(0.001, 0.002, 0.015), orientation=(0.9, 0.1, 0.3, 0.2),
                 material="g", velocity=(0.05, 0, -0.2))
    if wall == "plane":
        sc.add_plane((0, 0, 0), (0, 0, 1), "g", name="floor")
    else:
        v, tr = _floor_mesh()
        sc.add_mesh(v, tr, "g", name="floor")
    sim = ballast.Simulation(sc, progress=False, local_damping=0.0)
    sim.run(time=0.6)
    mg = sim.bodies.mass[0] * 9.81
    assert np.linalg.norm(sim.bodies.velocity[0]) < 1e-6
    assert sim.walls["floor"].force[2] == pytest.approx(-mg, rel=1e-6)
    # resting on at least two members' contacts or one member with the centroid above it
    assert sim.bodies.position[0, 2] > 0


def _impact(orientation_deg, e=0.5, law="linear", v0=0.2):
    """Dumbbell falling (g = 0) onto a frictionless plane with its axis at the given angle
    from the horizontal; returns (realised e at the contact point, effective-mass factor)."""
    sc = _scene(law, g=(0, 0, 0), e=e, mu=0.0)
    a = math.radians(orientation_deg)
    q = (math.cos(a / 2), 0, math.sin(a / 2), 0)     # about y: the lower sphere hits
    zc = 0.005 * math.sin(a) + R + 5e-4
    sc.add_clump(DUMBBELL, center=(0, 0, zc), orientation=q, material="g",
                 velocity=(0, 0, -v0))
    sc.add_plane((0, 0, 0), (0, 0, 1), "g", name="floor")
    sim = ballast.Simulation(sc, progress=False, icont=4)
    members = sim.bodies.members(0)
    low = members[np.argmin(sim.spheres.position[members, 2])]

    def point_velocity():
        X, V, W = sim.bodies.position[0], sim.bodies.velocity[0], sim.bodies.angular_velocity[0]
        r = sim.spheres.position[low] - X + (0, 0, -R)
        return (V + np.cross(W, r))[2], r
    vn0, r0 = point_velocity()
    touched = False
    for _ in range(20000):
        sim.run(steps=5)
        if sim.n_contacts:
            touched = True
        elif touched:
            break
    assert touched and sim.n_contacts == 0
    vn1, _ = point_velocity()
    m, It = sim.bodies.mass[0], sim.bodies.inertia[0, 1]
    return -vn1 / vn0, 1.0 + m * r0[0] ** 2 / It


def test_centred_impact_gives_the_requested_restitution():
    # normal through the centroid (axis vertical): the contact's effective mass is the clump
    # mass, so the requested e is realised (dt = T/200: integration error < 2e-3)
    e_real, factor = _impact(90.0)
    assert factor == pytest.approx(1.0, abs=1e-12)
    assert e_real == pytest.approx(0.5, abs=2e-3)


@pytest.mark.parametrize("angle", [30.0, 50.0])
def test_off_centre_impact_matches_the_effective_mass_restitution(angle):
    # the damping coefficient is built from the clump mass m (docs/clumps.md), while the
    # contact point responds with 1/M_eff = 1/m + (r x n).I^-1 (r x n): the realised
    # damping ratio is zeta sqrt(m/M_eff) and e' = exp(-pi zeta'/sqrt(1 - zeta'^2)).
    e_real, factor = _impact(angle)
    zeta = -math.log(0.5) / math.sqrt(math.pi ** 2 + math.log(0.5) ** 2)
    z2 = zeta * math.sqrt(factor)
    e_pred = math.exp(-math.pi * z2 / math.sqrt(1 - z2 * z2))
    assert factor > 1.05
    # 5e-3: integration error plus the lever arm's change during the contact (rotation of a
    # few milliradians)
    assert e_real == pytest.approx(e_pred, abs=5e-3)
    assert abs(e_real - 0.5) > 0.01


def _binary(law, partner):
    """Clump (dumbbell, axis along x) hitting a sphere or a second dumbbell head-on along x
    (the normal through both centroids); returns the realised e and the momentum error."""
    sc = _scene(law, g=(0, 0, 0), mu=0.3)
    v0 = 0.5
    sc.add_clump(DUMBBELL, center=(0, 0, 0), material="g", velocity=(v0, 0, 0))
    gap = 2e-4
    if partner == "sphere":
        sc.add_sphere((0.005 + 2 * R + gap, 0, 0), R, "g")
    else:
        sc.add_clump(DUMBBELL, center=(0.01 + 2 * R + gap, 0, 0), material="g")
    sim = ballast.Simulation(sc, progress=False, icont=4)
    n_free = sim.n_spheres - 2 * sim.n_bodies

    def state():
        p = sim.bodies.mass[0] * sim.bodies.velocity[0]
        v1 = sim.bodies.velocity[0, 0]
        if partner == "sphere":
            m2 = 2600 * 4 / 3 * math.pi * R ** 3
            p = p + m2 * sim.spheres.velocity[0]
            v2 = sim.spheres.velocity[0, 0]
        else:
            p = p + sim.bodies.mass[1] * sim.bodies.velocity[1]
            v2 = sim.bodies.velocity[1, 0]
        return p, v1, v2
    p0, a0, b0 = state()
    touched = False
    for _ in range(20000):
        sim.run(steps=5)
        if sim.n_contacts:
            touched = True
        elif touched:
            break
    assert touched and n_free == (1 if partner == "sphere" else 0)
    p1, a1, b1 = state()
    return (b1 - a1) / (a0 - b0), np.linalg.norm(p1 - p0) / np.linalg.norm(p0)


@pytest.mark.parametrize("partner", ["sphere", "clump"])
def test_clump_binary_collisions_linear(partner):
    # head-on, normal through both centroids: requested e (dt = T/200), momentum to round-off
    e_real, dp = _binary("linear", partner)
    assert e_real == pytest.approx(0.5, abs=2e-3)
    assert dp < 1e-13


@pytest.mark.parametrize("partner", ["sphere", "clump"])
def test_clump_binary_collisions_hertz(partner):
    # Hertz: the same collision between two spheres of the same masses and radii gives the
    # same e (the contact only sees R* and the effective mass); momentum to round-off
    e_real, dp = _binary("hertz", partner)
    sc = _scene("hertz", g=(0, 0, 0), mu=0.3)
    m1 = DUMBBELL.mass_properties(2600.0)[0]
    m2 = m1 if partner == "clump" else 2600 * 4 / 3 * math.pi * R ** 3
    # spheres with the clumps' masses: density scaled, radius kept
    sc2 = ballast.Scene(gravity=(0, 0, 0), contact_law="hertz")
    vs = 4 / 3 * math.pi * R ** 3
    for name, m in (("a", m1), ("b", m2)):
        sc2.add_material(name, density=m / vs, youngs_modulus=1e8, poisson_ratio=0.25,
                         restitution=0.5, friction=0.3)
    sc2.add_sphere((0, 0, 0), R, "a", velocity=(0.5, 0, 0))
    sc2.add_sphere((2 * R + 2e-4, 0, 0), R, "b")
    s2 = ballast.Simulation(sc2, progress=False, icont=4)
    touched = False
    for _ in range(20000):
        s2.run(steps=5)
        if s2.n_contacts:
            touched = True
        elif touched:
            break
    v = s2.spheres.velocity[:, 0]
    e_ref = (v[1] - v[0]) / 0.5
    assert e_real == pytest.approx(e_ref, abs=2e-3)
    assert dp < 1e-13


def _pile(n_side=8):
    sc = _scene("linear")
    rng = np.random.default_rng(5)
    t = ClumpTemplate([(0, 0, 0), (0.006, 0, 0), (0.003, 0.005, 0), (0.003, 0.0017, 0.005)],
                      [0.004, 0.004, 0.0035, 0.0035])
    k = 0
    for i in range(n_side):
        for j in range(n_side):
            for h in range(5):
                q = rng.normal(size=4)
                sc.add_clump(t, center=(i * 0.02, j * 0.02, 0.012 + h * 0.02),
                             orientation=q / np.linalg.norm(q), material="g",
                             velocity=rng.normal(scale=1.0, size=3) - (0, 0, 1.0))
                k += 1
    sc.add_sphere((0.05, 0.05, 0.12), 0.005, "g")
    sc.add_plane((0, 0, 0), (0, 0, 1), "g", name="floor")
    sc.add_plane((-0.012, 0, 0), (1, 0, 0), "g")
    sc.add_plane((0, -0.012, 0), (0, 1, 0), "g")
    return sc


def test_threads_bitwise_with_clumps():
    # 320 clumps (1,280 members, above the core's parallel thresholds) thrown at each other:
    # body sums run over members in a fixed order, so 1 and 2 threads agree bitwise
    sc = _pile()
    out = []
    for th in (1, 2):
        sim = ballast.Simulation(sc, threads=th, progress=False)
        seen = 0
        for _ in range(20):
            sim.run(steps=100)
            seen += sim.n_contacts
        out.append(sim)
    a, b = out
    assert seen > 50     # contact-steps sampled: the bodies did collide
    for name in ("position", "velocity", "orientation", "angular_velocity"):
        assert np.array_equal(getattr(a.bodies, name), getattr(b.bodies, name)), name
    assert np.array_equal(a.spheres.position, b.spheres.position)


def test_restart_bitwise_with_clumps(tmp_path):
    sc = _pile(4)
    full = ballast.Simulation(sc, threads=1, progress=False)
    seen = 0
    for _ in range(20):
        full.run(steps=100)
        seen += full.n_contacts
    assert seen > 10       # contact-steps sampled: springs are carried across the restart
    part = ballast.Simulation(sc, threads=1, progress=False)
    path = tmp_path / "part.h5"
    w = part.add(ballast.RunWriter(path, every=500))
    part.run(steps=1000)
    w.close()
    ck = read_checkpoint(path)
    assert ck["body_q"].shape == (part.n_bodies, 4) and ck["body_q"].dtype == np.float64
    cont = ballast.Simulation.restart(path, threads=1, progress=False)
    cont.run(steps=1000)
    for name in ("position", "velocity", "orientation", "angular_velocity"):
        assert np.array_equal(getattr(cont.bodies, name), getattr(full.bodies, name)), name
    for name in ("position", "velocity", "angular_velocity"):
        assert np.array_equal(getattr(cont.spheres, name), getattr(full.spheres, name)), name


def test_scene_toml_round_trip(tmp_path):
    sc = _pile(2)
    stone = ballast.shapes.stone(4, 0.7, 0.6, 0.02, seed=2)
    sc.add_clump(stone, center=(0.1, 0.1, 0.1), orientation=(0.5, 0.5, 0.5, 0.5),
                 material="g", angular_velocity=(1, 2, 3), fixed=True)
    text = sc.to_toml()
    back = ballast.Scene.from_toml_string(text)
    assert back.to_dict() == sc.to_dict()
    assert back.n_clumps == sc.n_clumps and back.n_members == sc.n_members
    a = ballast.Simulation(sc, progress=False)
    b = ballast.Simulation(back, progress=False)
    for name in ("position", "orientation", "mass", "inertia"):
        assert np.array_equal(getattr(a.bodies, name), getattr(b.bodies, name)), name


def test_scene_toml_sources_and_errors(tmp_path):
    (tmp_path / "stone.txt").write_text("# x y z r\n0 0 0 0.01\n0.01 0 0 0.008\n")
    v = np.array([[0, 0, 0], [0.04, 0, 0], [0, 0.03, 0], [0, 0, 0.02]], float)
    tri = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    import meshio
    meshio.write_points_cells(tmp_path / "tet.stl", v, [("triangle", tri)])
    (tmp_path / "s.toml").write_text("""
[materials.g]
density = 2600.0
normal_stiffness = 1e5
[templates.a]
file = "stone.txt"
[templates.b]
mesh = "tet.stl"
n_spheres = 3
[templates.c]
library = {n_spheres = 4, elongation = 0.8, flatness = 0.7, size = 0.03, seed = 1}
[[clumps]]
template = "a"
material = "g"
center = [[0, 0, 0.1], [0, 0, 0.2]]
[[clumps]]
template = "b"
material = "g"
center = [0.1, 0, 0.1]
orientation = [0, 0, 0, 1]
[[clumps]]
template = "c"
material = "g"
center = [0.2, 0, 0.1]
""")
    sc = ballast.Scene.from_toml(tmp_path / "s.toml")
    assert sc.n_clumps == 4
    assert [len(t) for t in sc.templates] == [2, 3, 4]
    # every member of the mesh template lies inside the tetrahedron
    tb = sc.templates[1]
    from ballast.shapes import _convex_distance
    assert np.all(_convex_distance(v, tri)(tb.centers) >= tb.radii - 1e-4)
    bad = (tmp_path / "s.toml").read_text().replace('template = "c"', 'template = "zz"')
    with pytest.raises(ballast.InputError) as exc:
        ballast.Scene.from_toml_string(bad, source="bad.toml", base_dir=str(tmp_path))
    assert exc.value.line is not None and "unknown template 'zz'" in str(exc.value)
    (tmp_path / "bad.txt").write_text("0 0 0 0.01\n0 0 x 0.01\n")
    with pytest.raises(ballast.InputError) as exc:
        ballast.shapes.template_from_sphere_file(tmp_path / "bad.txt")
    assert exc.value.line == 2


def test_run_file_holds_what_draws_a_clump(tmp_path):
    # orientation, body_position, body_of and the templates group rebuild every member centre
    # from the body pose: x = X + R(q) member_center (to 1e-15 m)
    import h5py
    sc = _pile(2)
    sim = ballast.Simulation(sc, progress=False)
    path = tmp_path / "run.h5"
    w = sim.add(ballast.RunWriter(path, every=200))
    sim.run(steps=400)
    w.close()
    with h5py.File(path, "r") as f:
        q = f["orientation"][-1]
        X = f["body_position"][-1]
        pos = f["position"][-1]
        body = f["body_of"][:]
        tof = f["template_of"][:]
        g = f["templates"]
        ms, mc = g["member_start"][:], g["member_count"][:]
        cen, rad = g["member_center"][:], g["member_radius"][:]
        assert f["body_mass"][:] == pytest.approx(sim.bodies.mass)
    for b in range(sim.n_bodies):
        t = tof[b]
        loc = cen[ms[t]:ms[t] + mc[t]]
        idx = np.flatnonzero(body == b)
        assert np.allclose(pos[idx], X[b] + loc @ quat_to_matrix(q[b]).T, atol=1e-15, rtol=0)
        assert np.array_equal(rad[ms[t]:ms[t] + mc[t]], sim.spheres.radius[idx])
    import xarray as xr
    ds = xr.open_dataset(path, engine="h5netcdf", group="templates")
    assert ds["member_center"].dims == ("member", "xyz")
