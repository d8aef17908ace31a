"""Cohesive bonds: a parallel bond that replaces the pair's contact law while intact.

The pair of bondpair.py (kn = 5e10 Pa/m, A = 3.1416e-4 m^2: kn A = 1.5708e7 N/m), sphere 1
free, pushed onto the held sphere 0 by an external force and settled by local damping. The
contact law of the pair has Kn = pi E R / 2 = 1.5708e7 N/m (E = 1e9 Pa, R = 0.01 m), the same
as kn A here, so the tests pick kn = 2 x 5e10 to tell the springs apart (kn A = 2 Kn):

* parallel bond (acts beside the contact law): a 100 N push compresses the pair by
  100 / (kn A + Kn) = 100 / (3 Kn);
* cohesive bond (replaces it): 100 / (kn A) = 100 / (2 Kn), and no contact is listed;
* once a cohesive bond has broken in tension the same push gives the contact law's 100 / Kn.

Tolerance 0.1 %: static equilibrium is reached by the damping to much better than that, and
the overlap (3e-6 m on 0.02 m) changes the geometry by far less.
"""
import math

import h5py
import numpy as np
import pytest

import ballast
from bondpair import A, R, pair_scene

KN_LAW = math.pi * 1e9 * R / 2          # 1.5708e7 N/m, the pair's contact law
KN_BOND = 2 * KN_LAW / A                # per area [Pa/m]: kn A = 2 Kn


def _settle(sim, push, steps):
    sim.spheres.external_force[1] = [-push, 0.0, 0.0]
    sim.run(steps=steps)
    return 2 * R - sim.spheres.position[1, 0]


def _pair(model):
    sc = pair_scene(model=model, fixed=(True, False), stiff=(KN_BOND, KN_BOND / 2.5),
                    strengths=(1e6, 1e6))
    return ballast.Simulation(sc, threads=1, progress=False, local_damping=0.7)


@pytest.mark.parametrize("model, k_pair", [("parallel", 3 * KN_LAW), ("cohesive", 2 * KN_LAW)])
def test_compression_stiffness_with_and_without_the_contact_law(model, k_pair):
    sim = _pair(model)
    assert _settle(sim, 100.0, 6000) == pytest.approx(100.0 / k_pair, rel=1e-3)
    listed = len(sim.contacts()["i"])
    assert listed == (1 if model == "parallel" else 0)
    assert sim.bonds.intact[0]


def test_broken_cohesive_bond_hands_over_to_the_contact_law():
    sim = _pair("cohesive")
    _settle(sim, 100.0, 6000)
    # pull: the bond breaks in tension at sigma = 1 MPa, a force of 1e6 A = 314 N
    sim.spheres.external_force[1] = [400.0, 0, 0]
    while sim.bonds.intact[0]:
        sim.run(steps=10)
    ev = sim.bond_events
    assert ev["mode"].tolist() == [0]
    # a step's increment under the sudden 400 N pull is about 2 % of the strength (the
    # break load itself is tested to one increment of 0.1 % in PB-1)
    assert 1e6 <= ev["normal_stress"][0] < 1.05e6
    assert _settle(sim, 100.0, 20000) == pytest.approx(100.0 / KN_LAW, rel=1e-3)
    c = sim.contacts()
    assert len(c["i"]) == 1 and not c["bonded"][0]


def test_cohesive_bond_resists_rolling_like_a_parallel_bond():
    # roll sphere 1 over sphere 0 about the contact point by theta = 0.02 rad: the bending
    # moment is kn I theta (PB-3), and the pair's contact, here with rolling friction that
    # would add its own moment, is off while the bond holds
    om, nstep, dt = 200.0, 100, 1e-6
    out = {}
    for model in ("parallel", "cohesive"):
        sc = pair_scene(model=model, strengths=(math.inf, math.inf), rolling_friction=0.5,
                        friction=0.5)
        sim = ballast.Simulation(sc, threads=1, progress=False, dt=dt)
        x = np.array(sim.spheres.position)
        for _ in range(nstep):
            n = (x[1] - x[0]) / np.linalg.norm(x[1] - x[0])
            aj = np.linalg.norm(x[1] - x[0]) / 2
            v = np.array([[0, 0, 0], aj * np.cross([0, 0, om], n)])
            x = x + v * dt
            sim.spheres.position = x
            sim.spheres.velocity[...] = v
            sim.spheres.angular_velocity[...] = [[0, 0, 0], [0, 0, om]]
            sim.run(steps=1)
        out[model] = sim.bonds.moment[0][2]
    want = 5e10 * math.pi * R ** 4 / 4 * om * nstep * dt
    assert abs(out["cohesive"]) == pytest.approx(want, rel=1e-3)
    assert out["cohesive"] == out["parallel"]


def test_cohesive_model_in_the_run_file(tmp_path):
    sc = pair_scene(model="cohesive")
    sim = ballast.Simulation(sc, threads=1, progress=False, dt=1e-6)
    path = tmp_path / "c.h5"
    w = sim.add(ballast.RunWriter(path, every=1))
    sim.run(steps=2)
    w.close()
    with h5py.File(path, "r") as f:
        assert f["bond_model"][:].tolist() == [2]
        assert f["bond_tensile_strength"][0] == 1e6     # a stress, as for parallel bonds


def test_cohesive_model_in_the_scene_file():
    sc = pair_scene(model="cohesive")
    back = ballast.Scene.from_toml_string(sc.to_toml())
    assert list(back.bonds.column("model")) == ["cohesive"]
    assert back.bonds.column("normal_stiffness")[0] == sc.bonds.column("normal_stiffness")[0]
    bad = sc.to_toml().replace('"cohesive"', '"glued"')
    with pytest.raises(ballast.InputError, match="'parallel', 'contact' or 'cohesive'"):
        ballast.Scene.from_toml_string(bad)
