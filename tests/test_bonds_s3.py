"""Peer scene S3 (shared/peers/README.md) with cohesive bonds against YADE's published run.

S3 is YADE's bonded cylinder (6,812 spheres of r = 5 mm, every touching pair bonded by
CohFrictPhys with moments, plates closing at 0.1 m/s each, cohesion 2e5 Pa: no bond breaks).
Its log (peers/results/raw yade_s3*.log) prints the top plate's force after 2,000, 3,000 and
4,000 steps: 3.90e3, 5.69e3, 7.45e3 N. Our S3 (benchmarks/s3_bonded_cylinder.py, the same
settings mapped) with cohesive bonds, the one-interaction-per-pair law of that structure, must
give those forces to 6 %: the packings differ at the cylinder wall (6,643 spheres against
6,812, so the section carries about 2.5 % less) and YADE's bending and twisting springs
(alphaKr = alphaKtw = 0.5) are not our parallel-bond moment stiffnesses, which matter little
in uniaxial compression. Measured: 3.75e3, 5.50e3, 7.28e3 N (-2.3 to -3.8 %). With parallel
bonds, which act beside the contact law, the same compression gives 6.6e3 to 1.2e4 N (about
1.7x): that is what the test tells apart. YADE keeps all 37,639 bonds; ours break on
sigma = -Fn/A + |Ms| Rb/I, which adds the bending stress to YADE's force criterion, and 18 of
36,783 break by step 4,000, all at the rim of the top plate (z = 0.207 m, r = 0.08 m): at most
0.1 % may.
"""
import importlib.util
import pathlib

import numpy as np
import pytest

import ballast

YADE_FZ = {2000: 3.90e3, 3000: 5.69e3, 4000: 7.45e3}


def _s3():
    path = pathlib.Path(__file__).parents[1] / "benchmarks" / "s3_bonded_cylinder.py"
    spec = importlib.util.spec_from_file_location("s3_bonded_cylinder", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_s3_cohesive_plate_force_matches_yade():
    sc = _s3().scene(2e5, 0.1, model="cohesive")
    sim = ballast.Simulation(sc, dt=5e-6, local_damping=0.2, threads=2, progress=False,
                             force_dt=True)
    top = 1   # planes: bottom, top
    got = {}
    for step in sorted(YADE_FZ):
        sim.run(steps=step - sim.step)
        got[step] = float(np.asarray(sim.wall_forces())[top][2])
    for step, f in YADE_FZ.items():
        assert got[step] == pytest.approx(f, rel=0.06), (step, got)
    assert sim.bonds.n_broken <= 0.001 * sim.n_bonds
