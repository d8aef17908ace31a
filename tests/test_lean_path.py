"""The lean paths of the force loop (ext/contact.c contact_law_k, ``lean``) give bitwise the
general law's results.

The lean path folds the onset's weights by hand for a sphere pair touching since the last step
(linear law, no rolling friction); that is exact only because the overlap and the tangential
history are never -0 (contact_law_k's comment). The check: the same scene run with the lean
paths on (the default) and forced off (``Core.set_lean(False)``), and the lean law in lanes at
each width (``Core.set_simd``: 4 with AVX2, the baseline's 2, none), positions, velocities, spins
and contact forces compared byte for byte (no tolerance: the claim is bitwise equality), with 1
and with 2 threads (the block pass). The scene makes every branch of the law run: spheres of two
sizes and two materials rained with spin into a box onto a plane floor, so contacts start
(onset), stick, slip (at the Coulomb cap) and end, sphere-sphere and sphere-wall.
"""
import numpy as np
import pytest

import ballast

R = 0.005   # [m]


def rained_box(n=1300, seed=11, mono=False, rzs=1.0):
    """mono: one size and one material (the pairs then share one record: the lanes' uniform
    variant); rzs: the tangential damping ratio (0: no slipping element needs its lag factor,
    the uniform variant's second copy)."""
    rng = np.random.default_rng(seed)
    sc = ballast.Scene(gravity=(0.0, 0.0, -9.81))
    sc.add_material("a", density=2600.0, normal_stiffness=1e5, restitution=0.3, friction=0.5,
                    damping_ratio=rzs)
    sc.add_material("b", density=2000.0, normal_stiffness=5e4, restitution=0.6, friction=0.3)
    # a lattice (spacing 2 R, jittered) in a 12 x 12 column on a floor between two side walls,
    # squeezed onto the floor (a converging velocity field, 10 /s) and with random spins
    m = 12
    k = np.arange(n)
    x = np.stack([k % m, (k // m) % m, k // (m * m)], axis=1) * 2.0 * R
    x = x + rng.uniform(-0.02, 0.02, size=x.shape) * R
    r = np.where(rng.uniform(size=n) < 0.5, R, 0.9 * R)
    if mono:
        r[:] = R
    c = np.array([x[:, 0].mean(), x[:, 1].mean(), x[:, 2].min()])   # towards the floor's middle
    v = -10.0 * (x - c) + rng.normal(scale=0.05, size=(n, 3))
    w = rng.normal(scale=20.0, size=(n, 3))
    half = n // 2
    sc.add_spheres(x[:half], r[:half], "a", velocities=v[:half], angular_velocities=w[:half])
    sc.add_spheres(x[half:], r[half:], "a" if mono else "b", velocities=v[half:],
                   angular_velocities=w[half:])
    sc.add_plane((0, 0, -1.0 * R), (0, 0, 1), "a")
    sc.add_plane((-1.0 * R, 0, 0), (1, 0, 0), "b")
    sc.add_plane(((m - 1) * 2.0 * R + 1.0 * R, 0, 0), (-1, 0, 0), "a")
    return sc


def run(lean, threads, steps=1000, simd=0, mono=False, rzs=1.0):
    sim = ballast.Simulation(rained_box(mono=mono, rzs=rzs), progress=False, threads=threads)
    sim._core.set_lean(lean)
    sim._core.set_simd(simd)
    sim.run(steps=steps)
    c = sim.contacts()
    s = sim.spheres
    return sim, {"x": np.array(s.position), "v": np.array(s.velocity),
                 "w": np.array(s.angular_velocity), "fn": c["normal_force"],
                 "ft": c["tangential_force"], "i": c["i"], "j": c["j"]}


@pytest.mark.parametrize("threads", [1, 2])
def test_lean_path_is_bitwise_the_general_law(threads):
    sim, on = run(True, threads)
    _, off = run(False, threads)
    for key in on:
        assert on[key].tobytes() == off[key].tobytes(), key
    # the run exercised the branches: sphere and wall contacts, some at the Coulomb cap
    # (slip: |ft| = mu fn to rounding) and some well below it (stick)
    c = sim.contacts()
    fn = np.linalg.norm(c["normal_force"], axis=1)
    ft = np.linalg.norm(c["tangential_force"], axis=1)
    walls = c["j"] < 0
    assert walls.sum() > 10 and (~walls).sum() > 300
    ratio = ft[fn > 0] / fn[fn > 0]
    assert (ratio > 0.29).sum() > 100 and (ratio < 0.1).sum() > 100


@pytest.mark.parametrize("mono,rzs", [(False, 1.0), (True, 1.0), (True, 0.0)])
def test_lanes_are_bitwise_the_scalar_lean_law(mono, rzs):
    """The lean law in lanes (contact.c block_pass_lanes_k) at the widest width the processor
    has (4 with AVX2), at the x86-64-v2 baseline's 2, and one pair at a time (mode 1) give the
    same bytes, for pairs of their own records (two sizes and materials) and for pairs sharing
    one (mono), with and without tangential damping. The test above compares the default
    (the widest lanes) with the general law, on 1 and on 2 threads (the block pass's lanes)."""
    widths, out = [], []
    for mode in (0, 2, 1):
        sim, r = run(True, 1, simd=mode, mono=mono, rzs=rzs)
        widths.append(sim._core.set_simd(mode))
        out.append(r)
    assert widths[1:] == [2, 1] and widths[0] in (2, 4)
    for r in out[1:]:
        for key in r:
            assert r[key].tobytes() == out[0][key].tobytes(), key


def big_in_shell(n=3000, m=16, seed=5):
    """A sphere of 10 R in a lattice of spheres of R closing in on it at 0.2 m/s, with a skin of
    1.5 R: its list holds some 300 pairs, more than a group of the lanes (64 entries), so it
    takes the scalar pass beside the lanes of the others."""
    rng = np.random.default_rng(seed)
    sc = ballast.Scene(gravity=(0.0, 0.0, -9.81))
    sc.add_material("a", density=2600.0, normal_stiffness=1e5, restitution=0.3, friction=0.5)
    k = np.arange(n)
    x = np.stack([k % m, (k // m) % m, k // (m * m)], axis=1) * 2.0 * R
    x = x + rng.uniform(-0.02, 0.02, size=x.shape) * R
    c0 = np.array([x[:, 0].mean(), x[:, 1].mean(), 11.0 * R])
    dr = x - c0
    keep = np.linalg.norm(dr, axis=1) > 11.02 * R
    x, dr = x[keep], dr[keep]
    v = -0.2 * dr / np.linalg.norm(dr, axis=1)[:, None]
    sc.add_spheres(c0[None, :], np.array([10.0 * R]), "a")
    sc.add_spheres(x, np.full(len(x), R), "a", velocities=v)
    sc.add_plane((0, 0, -1.0 * R), (0, 0, 1), "a")
    return sc


def test_lanes_with_a_list_longer_than_a_group():
    out = []
    for mode in (0, 1):
        sim = ballast.Simulation(big_in_shell(), progress=False, threads=1, skin=1.5 * R)
        sim._core.set_simd(mode)
        sim.run(steps=2000)
        c = sim.contacts()
        s = sim.spheres
        out.append([np.array(s.position).tobytes(), np.array(s.velocity).tobytes(),
                    np.array(s.angular_velocity).tobytes(), c["normal_force"].tobytes(),
                    c["tangential_force"].tobytes()])
    assert out[0] == out[1]
    assert (c["i"] == 0).sum() > 5   # the big sphere touches several of its list
