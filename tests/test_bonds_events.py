"""Break events, the run file's bond data, and restarts with bonds.

Five bonded pairs side by side, each driven differently (tension, shear, twist, bending, none):
exactly one event per broken bond, with the mode the loading implies, written to the run file
with the step at which the bond's intact flag fell.
"""
import math

import numpy as np
import pytest

import ballast
from ballast.runfile import read_checkpoint
from bondpair import KN, KS, L, R, RHO, SIG_C, TAU_C

h5py = pytest.importorskip("h5py")


def _pairs_scene(n=5):
    sc = ballast.Scene(gravity=(0, 0, 0))
    sc.add_material("rock", density=RHO, youngs_modulus=1e9, restitution=0.5, friction=0.5)
    for k in range(n):
        a = sc.add_sphere((0, 0.1 * k, 0), R, "rock", fixed=True)
        b = sc.add_sphere((L, 0.1 * k, 0), R, "rock", fixed=True)
        sc.add_bond(a, b, normal_stiffness=KN, shear_stiffness=KS, tensile_strength=SIG_C,
                    shear_strength=TAU_C)
        sc.set_agglomerate([a, b], k)
    return sc


def test_one_event_per_broken_bond_with_its_mode(tmp_path):
    sc = _pairs_scene()
    sim = ballast.Simulation(sc, threads=1, progress=False, dt=1e-6)
    path = tmp_path / "events.h5"
    w = sim.add(ballast.RunWriter(path, every=50, history_every=10))
    dt = sim.dt
    # rates so that each bond breaks at a different step (between 300 and 900)
    u_t = SIG_C / KN / 300          # tension: breaks after 300 steps
    u_s = TAU_C / KS / 500          # shear: 500
    th_t = TAU_C / (KS * R) / 700   # twist: tau = |Mn| R/J = ks theta R, 700
    th_b = SIG_C / (KN * R) / 900   # bending: sigma = kn theta R, 900
    fell = {}
    prev = [sim.bonds.intact.copy()]
    pos = [np.array(sim.spheres.position)]

    def drive(sim):
        # runs after every step: note the bonds that fell in it, then set the next motion
        for b in np.flatnonzero(prev[0] & ~sim.bonds.intact):
            fell[int(b)] = sim.step
        prev[0] = sim.bonds.intact.copy()
        x = pos[0]
        v = np.zeros((10, 3))
        om = np.zeros((10, 3))
        v[1] = [u_t / dt, 0, 0]
        v[3] = [0, 0, u_s / dt]
        om[5] = [th_t / dt, 0, 0]
        om[7] = [0, 0, th_b / dt]
        n = (x[7] - x[6]) / np.linalg.norm(x[7] - x[6])
        v[7] = 0.5 * np.linalg.norm(x[7] - x[6]) * np.cross(om[7], n)
        pos[0] = x + v * dt
        sim.spheres.position = pos[0]
        sim.spheres.velocity[...] = v
        sim.spheres.angular_velocity[...] = om

    drive(sim)
    sim.add(ballast.Callback(drive, ballast.Periodic(1)))
    sim.run(steps=1000)
    w.close()
    assert sorted(fell) == [0, 1, 2, 3]
    assert abs(fell[0] - 300) <= 1 and abs(fell[1] - 500) <= 1
    assert abs(fell[2] - 700) <= 1 and abs(fell[3] - 900) <= 1
    ev = sim.bond_events
    assert ev["bond"].tolist() == [0, 1, 2, 3]
    assert ev["mode"].tolist() == [0, 1, 1, 0]
    assert ev["step"].tolist() == [fell[b] for b in range(4)]
    with h5py.File(path, "r") as f:
        g = f["events"]
        assert g["bond"][:].tolist() == [0, 1, 2, 3]
        assert g["mode"][:].tolist() == [0, 1, 1, 0]
        assert g["step"][:].tolist() == [fell[b] for b in range(4)]
        assert np.allclose(g["time"][:], np.array([fell[b] for b in range(4)]) * dt, rtol=1e-12)
        # the stress that broke it is at the strength, within one increment (0.34 %)
        sig, tau = g["normal_stress"][:], g["shear_stress"][:]
        assert SIG_C <= sig[0] <= SIG_C * 1.004 and SIG_C <= sig[3] <= SIG_C * 1.004
        assert TAU_C <= tau[1] <= TAU_C * 1.004 and TAU_C <= tau[2] <= TAU_C * 1.004
        # position: the bond centre (contact point) of its pair
        assert np.allclose(g["position"][0], [R + 0.5 * u_t * 300, 0, 0], atol=1e-6)
        assert g["position"][2][1] == pytest.approx(0.2)
        # bond table, intact per frame, agglomerates, broken count in the history
        assert f["bond_i"][:].tolist() == [0, 2, 4, 6, 8]
        assert f["bond_j"][:].tolist() == [1, 3, 5, 7, 9]
        assert np.allclose(f["bond_radius"][:], R)
        assert np.allclose(f["bond_tensile_strength"][:], SIG_C)
        assert f["bond_intact"].shape == (f["step"].shape[0], 5)
        steps = f["step"][:]
        for k, s in enumerate(steps):
            want = [int(not (b in fell and fell[b] <= s)) for b in range(5)]
            assert f["bond_intact"][k].tolist() == want, s
        assert f["agglomerate_of"][:].tolist() == [0, 0, 1, 1, 2, 2, 3, 3, 4, 4]
        assert f["history/broken_bonds"][-1] == 4


def _stone_scene():
    """A 3 x 3 x 4 cubic lattice of bonded spheres dropped onto a floor: weak enough that
    bonds break on impact."""
    sc = ballast.Scene(gravity=(0, 0, -9.81))
    sc.add_material("rock", density=2650.0, youngs_modulus=5e8, restitution=0.5, friction=0.5,
                    rolling_friction=0.05)
    r = 0.005
    idx = {}
    for a in range(3):
        for b in range(3):
            for c in range(4):
                idx[a, b, c] = sc.add_sphere((2 * r * a, 2 * r * b, 0.0062 + 2 * r * c), r, "rock",
                                             velocity=(0.3, 0, -2.0))
    rng = np.random.default_rng(3)
    for (a, b, c), k in idx.items():
        for da, db, dc in ((1, 0, 0), (0, 1, 0), (0, 0, 1)):
            m = idx.get((a + da, b + db, c + dc))
            if m is not None:
                model = ("contact", "parallel", "cohesive")[(a + b + c) % 3]
                stress = model != "contact"     # strengths [Pa], else [N]
                sc.add_bond(k, m, model=model, normal_stiffness=2e10 if stress else None,
                            tensile_strength=float(rng.uniform(2e5, 6e5)) if stress else 3.0,
                            shear_strength=float(rng.uniform(2e5, 6e5)) if stress
                            else math.inf)
    sc.set_agglomerate(list(idx.values()), 0)
    sc.add_plane((0, 0, 0), (0, 0, 1), "rock", name="floor")
    return sc


def test_restart_with_bonds_continues_bitwise(tmp_path):
    scene = _stone_scene()
    full = ballast.Simulation(scene, threads=1, progress=False)
    full.run(steps=4000)
    part = ballast.Simulation(scene, threads=1, progress=False)
    path = tmp_path / "part.h5"
    w = part.add(ballast.RunWriter(path, every=1000))
    part.run(steps=2000)
    w.close()
    n_before = len(part.bond_events["bond"])
    assert read_checkpoint(path)["scalars"]["step"] == 2000
    cont = ballast.Simulation.restart(path, threads=1, progress=False)
    assert cont.n_bonds == scene.n_bonds
    assert np.array_equal(cont.bonds.intact, part.bonds.intact)
    cont.run(steps=2000)
    n_full = len(full.bond_events["bond"])
    # bonds break before and after the restart point, so both halves are exercised
    assert 0 < n_before < n_full, (n_before, n_full)
    for name in ("position", "velocity", "angular_velocity"):
        assert np.array_equal(getattr(cont.spheres, name), getattr(full.spheres, name)), name
    assert np.array_equal(cont.bonds.intact, full.bonds.intact)
    assert np.array_equal(cont.bonds.force, full.bonds.force)
    assert np.array_equal(cont.bonds.moment, full.bonds.moment)
    for k in cont.bond_events:
        assert np.array_equal(cont.bond_events[k], full.bond_events[k][n_before:]), k
    # bonds of all three models broke
    model = np.asarray(full.bonds.model)[full.bond_events["bond"]]
    assert set(model) == {"parallel", "contact", "cohesive"}
