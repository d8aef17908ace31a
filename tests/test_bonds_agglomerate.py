"""Agglomerate building: packing inside shapes, bonding by gap tolerance, placement, ids, the
scene file round trip, the legacy bond keys, and thread independence with bonds."""
import math

import numpy as np
import pytest
import scipy.spatial

import ballast
from ballast.agglomerate import (BoxShape, CylinderShape, MeshShape, SphereShape,
                                 add_agglomerate, bonded_pairs, build_stone)
from ballast.bonds import legacy_bond_settings, scatter


def _cube_mesh(h):
    v = np.array([[x, y, z] for x in (-h, h) for y in (-h, h) for z in (-h, h)], float)
    t = scipy.spatial.ConvexHull(v).simplices.copy()
    for k, (a, b, c) in enumerate(t):          # orient outwards
        if np.dot(np.cross(v[b] - v[a], v[c] - v[a]), v[a]) < 0:
            t[k] = [a, c, b]
    return v + 0.3, t                          # off the origin: the shape recentres it


@pytest.mark.parametrize("shape,inside", [
    (SphereShape(0.02), lambda x, r: np.linalg.norm(x, axis=1) + r - 0.02),
    (BoxShape((0.04, 0.03, 0.03)), lambda x, r: np.max(np.abs(x) + r[:, None]
                                                       - [0.02, 0.015, 0.015], axis=1)),
    (CylinderShape(0.015, 0.04), lambda x, r: np.maximum(np.hypot(x[:, 0], x[:, 1]) + r - 0.015,
                                                         np.abs(x[:, 2]) + r - 0.02)),
    (MeshShape(*_cube_mesh(0.02)), lambda x, r: np.max(np.abs(x) + r[:, None] - 0.02, axis=1)),
])
def test_packing_is_dense_inside_and_free_of_overlap(shape, inside):
    # (the mesh shape's inside and distance queries are costly: a shorter growth schedule)
    fast = dict(growth_stages=10, iters=20) if isinstance(shape, MeshShape) else {}
    stone = build_stone(shape, 0.0025, 0.004, seed=2, **fast)
    x, r = stone.centers, stone.radii
    # inside the shape: to 0.5 % of rmin (the mesh projection converges from outside at corners)
    assert np.max(inside(x, r)) <= 5e-3 * 0.0025
    # no overlap left (the last step shrinks what still overlaps)
    d = scipy.spatial.distance.pdist(x)
    rs = (r[:, None] + r[None, :])[np.triu_indices(len(r), 1)]
    assert np.min(d - rs) >= -1e-12
    # dense: solid fraction at least 0.5 (random packings of spheres in a container: 0.5-0.6)
    assert 0.5 <= stone.fraction <= 0.6
    assert r.min() >= 0.0025 * 0.95 and r.max() <= 0.004
    # bonded pairs: exactly the pairs within the gap tolerance (0.1 of the smaller radius)
    i, j = stone.pairs.T
    gap = np.linalg.norm(x[j] - x[i], axis=1) - r[i] - r[j]
    assert np.all(gap <= 0.1 * np.minimum(r[i], r[j]))
    all_gaps = d - rs
    rmin = np.minimum(r[:, None], r[None, :])[np.triu_indices(len(r), 1)]
    assert np.count_nonzero(all_gaps <= 0.1 * rmin) == stone.n_bonds
    # coordination of a bonded packing: 4-7 bonds per sphere
    assert 4.0 <= 2 * stone.n_bonds / stone.n_spheres <= 7.0


def test_mesh_shape_rejects_open_mesh():
    v, t = _cube_mesh(0.02)
    with pytest.raises(ballast.InputError):
        MeshShape(v, t[:-1])


def test_gap_tolerance():
    x = np.array([[0, 0, 0], [0.0205, 0, 0], [0, 0.0208, 0]])   # gaps 0.05 R, 0.08 R
    r = np.full(3, 0.01)
    assert bonded_pairs(x, r, 0.1).tolist() == [[0, 1], [0, 2]]
    assert bonded_pairs(x, r, 0.06).tolist() == [[0, 1]]


def test_placement_ids_and_strength_scatter():
    stone = build_stone(SphereShape(0.02), 0.003, 0.005, seed=4)
    sc = ballast.Scene(gravity=(0, 0, 0))
    sc.add_material("rock", density=2650.0, youngs_modulus=1e9)
    sc.add_sphere((1, 1, 1), 0.01, "rock")
    q = (math.cos(0.4), 0, math.sin(0.4), 0)     # 0.8 rad about y
    a0 = add_agglomerate(sc, stone, (0, 0, 0.5), "rock", orientation=q, tensile_strength=1e6,
                         shear_strength=2e6, strength_scatter=("weibull", 3.0), seed=5)
    a1 = add_agglomerate(sc, stone, (0.2, 0, 0.5), "rock", tensile_strength=1e6,
                         shear_strength=2e6)
    assert (a0, a1) == (0, 1)
    agg = sc.agglomerate
    assert agg[0] == -1 and np.all(agg[1:1 + stone.n_spheres] == 0)
    assert np.all(agg[1 + stone.n_spheres:] == 1)
    x = sc.spheres["center"][1:1 + stone.n_spheres]
    # rigid placement: distances kept, centroid moved
    assert np.allclose(scipy.spatial.distance.pdist(x),
                       scipy.spatial.distance.pdist(stone.centers), atol=1e-15)
    assert np.allclose(x.mean(0) - stone.centers.mean(0) @ np.array(
        [[math.cos(0.8), 0, math.sin(0.8)], [0, 1, 0], [-math.sin(0.8), 0, math.cos(0.8)]]).T,
        [0, 0, 0.5], atol=1e-12)
    st = sc.bonds.column("tensile_strength")[:stone.n_bonds]
    assert st.std() > 0.1 * st.mean()                # scattered
    assert np.all(sc.bonds.column("tensile_strength")[stone.n_bonds:] == 1e6)
    # default bond stiffness from the material's modulus: kn = E/(Ri + Rj), ks = kn/2.5
    i, j = sc.bonds.column("i")[0], sc.bonds.column("j")[0]
    r = sc.spheres["radius"]
    assert sc.bonds.column("normal_stiffness")[0] == pytest.approx(1e9 / (r[i] + r[j]))
    assert sc.bonds.column("shear_stiffness")[0] == pytest.approx(1e9 / (r[i] + r[j]) / 2.5)


def test_weibull_scatter_statistics():
    # the Weibull draw has the requested mean and modulus (MLE on 20000 draws: ~1 %)
    from scipy.stats import weibull_min
    s = scatter(2e6, 20000, np.random.default_rng(1), "weibull", 3.0)
    m, _, _ = weibull_min.fit(s, floc=0)
    assert s.mean() == pytest.approx(2e6, rel=0.02) and m == pytest.approx(3.0, rel=0.03)
    s = scatter(2e6, 20000, np.random.default_rng(1), "normal", 0.2)
    assert s.std() / s.mean() == pytest.approx(0.2, rel=0.05) and s.min() > 0


def test_scene_file_round_trip_keeps_bonds_and_agglomerates():
    stone = build_stone(SphereShape(0.015), 0.003, 0.005, seed=4)
    sc = ballast.Scene(gravity=(0, 0, -9.81))
    sc.add_material("rock", density=2650.0, youngs_modulus=1e9)
    add_agglomerate(sc, stone, (0, 0, 0.5), "rock", model="contact", tensile_strength=50.0,
                    shear_strength=math.inf)
    back = ballast.Scene.from_toml_string(sc.to_toml())
    assert back.n_bonds == sc.n_bonds
    for c in ("i", "j", "normal_stiffness", "shear_stiffness", "tensile_strength",
              "shear_strength"):
        assert np.array_equal(back.bonds.column(c), sc.bonds.column(c)), c
    assert list(back.bonds.column("model")) == ["contact"] * sc.n_bonds
    assert np.array_equal(back.agglomerate, sc.agglomerate)


def test_scene_file_rejects_bad_bonds():
    sc = ballast.Scene()
    sc.add_material("rock", density=2650.0, youngs_modulus=1e9)
    sc.add_sphere((0, 0, 0), 0.01, "rock")
    sc.add_sphere((0.02, 0, 0), 0.01, "rock")
    sc.add_bond(0, 1, tensile_strength=1e6, shear_strength=1e6)
    text = sc.to_toml()
    with pytest.raises(ballast.InputError) as e:
        ballast.Scene.from_toml_string(text.replace("j = [\n    1,\n]", "j = [\n    7,\n]")
                                       .replace("j = [ 1, ]", "j = [ 7, ]")
                                       .replace("j = [1]", "j = [7]"), source="s.toml")
    assert e.value.field == "j" and "sphere index" in e.value.reason
    with pytest.raises(ballast.InputError):
        sc.add_bond(1, 0, tensile_strength=1e6, shear_strength=1e6)   # bonded already
    with pytest.raises(ballast.InputError):
        sc.add_bond(0, 1, model="glue", tensile_strength=1, shear_strength=1)


def test_legacy_keys_set_bond_defaults():
    leg = {"BOND_MODEL": "P", "BSTRENGTH": 3e6, "RPBN": 1e-3}
    assert legacy_bond_settings(leg) == {"model": "parallel", "strength_stress": 3e6,
                                         "bond_modulus": 3e9}
    stone = build_stone(SphereShape(0.015), 0.003, 0.005, seed=4)
    sc = ballast.Scene()
    sc.add_material("rock", density=2650.0, youngs_modulus=1e9)
    sc.legacy = leg
    add_agglomerate(sc, stone, (0, 0, 0), "rock")
    i, j = sc.bonds.column("i"), sc.bonds.column("j")
    r = sc.spheres["radius"]
    assert np.allclose(sc.bonds.column("normal_stiffness"), 3e9 / (r[i] + r[j]))
    assert np.all(sc.bonds.column("tensile_strength") == 3e6)
    # the bond then breaks in tension at a normal strain RPBN: sigma = kn du = Ebar du/L
    sc = ballast.Scene()
    sc.add_material("rock", density=2650.0, youngs_modulus=1e9)
    sc.legacy = {"BOND_MODEL": "C", "BSTRENGTH": 3e6, "RPBN": 1e-3}
    add_agglomerate(sc, stone, (0, 0, 0), "rock")
    rb = np.minimum(r[i], r[j])
    assert set(sc.bonds.column("model")) == {"contact"}
    assert np.allclose(sc.bonds.column("tensile_strength"), 3e6 * math.pi * rb ** 2)
    assert np.allclose(sc.bonds.column("normal_stiffness"),
                       3e9 * math.pi * rb ** 2 / (r[i] + r[j]))


@pytest.mark.parametrize("model", ["parallel", "cohesive"])
def test_bonded_stone_bitwise_for_1_and_2_threads(model):
    # 1100 spheres (above the 1024 at which the core goes parallel), bonded, falling onto a
    # floor and breaking: 1 and 2 threads must agree bit for bit
    stone = build_stone(BoxShape((0.12, 0.12, 0.06)), 0.0035, 0.005, seed=8, growth_stages=8,
                        iters=15)
    assert stone.n_spheres > 1024
    sc = ballast.Scene(gravity=(0, 0, -9.81))
    sc.add_material("rock", density=2650.0, youngs_modulus=1e8, restitution=0.5,
                    friction=0.5)
    add_agglomerate(sc, stone, (0, 0, 0.0305), "rock", velocity=(0, 0, -1.0),
                    tensile_strength=1e5, shear_strength=1e5,
                    strength_scatter=("weibull", 3.0), seed=2, model=model)
    sc.add_plane((0, 0, 0), (0, 0, 1), "rock", name="floor")
    out = []
    for th in (1, 2):
        sim = ballast.Simulation(sc, threads=th, progress=False)
        sim.run(steps=1000)
        out.append((sim.spheres.position.copy(), sim.bonds.force.copy(),
                    sim.bonds.intact.copy(), sim.bond_events["bond"].copy()))
    assert out[0][2].sum() < len(out[0][2])          # some bonds broke
    for a, b in zip(*out):
        assert np.array_equal(a, b)
