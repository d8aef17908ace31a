"""Clumped and bonded key blocks of a parameter file (``BLOCKS``), and their bonds.

The bond tests read a block file of one stone of two touching spheres (R = 10 mm) with
``restart = .true.``; the legacy bond keys then make its bond as `add_agglomerate` does:
parallel (``BOND_MODEL = P``): stiffness per area ``Ebar / (Ri + Rj)``, ``Ebar = BSTRENGTH /
RPBN``, strengths ``BSTRENGTH`` [Pa]; contact (``C``): the same over ``pi Rb^2``. Either way the
bond breaks in tension when the normal strain ``dn / (Ri + Rj)`` reaches ``RPBN``.
"""
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from ballast.inputs import scene_from_legacy
from test_legacy_specimen import EXAMPLES, box_file, small_params

R = 0.01
BSTRENGTH, RPBN = 5.0e6, 1.0e-3
PAIR = f"blocks bonded 2\n0.08 0.08 0.03 {R} 1\n{0.08 + 2 * R!r} 0.08 0.03 {R} 1\n"


def pair_scene(tmp_path, model):
    from ballast.scenes.legacy_specimen import generate_legacy_specimen
    par = tmp_path / "p.txt"
    par.write_text(small_params(restart=".true.", BLOCKS="bonded", BOND_MODEL=model,
                                gz="-9.81"))
    (tmp_path / "p.blocks").write_text(PAIR)
    scene = scene_from_legacy(str(par), str(box_file(tmp_path / "box.dat")))
    generate_legacy_specimen(scene)
    return scene


@pytest.mark.parametrize("model", ["P", "C"])
def test_bond_keys_make_the_bonds_and_the_run_file_holds_them(tmp_path, model):
    scene = pair_scene(tmp_path, model)
    b = scene.bonds.arrays(scene)
    ebar = BSTRENGTH / RPBN
    area = math.pi * R ** 2
    assert b["model"].tolist() == [{"P": 0, "C": 1}[model]]
    kn, st = b["par"][0, 1], b["par"][0, 3]
    if model == "P":    # per area [Pa/m] and stress [Pa]
        assert kn == pytest.approx(ebar / (2 * R), rel=1e-12)
        assert st == pytest.approx(BSTRENGTH, rel=1e-12)
    else:               # [N/m] and [N]: over the disc pi Rb^2
        assert kn == pytest.approx(ebar * area / (2 * R), rel=1e-12)
        assert st == pytest.approx(BSTRENGTH * area, rel=1e-12)
    assert not {"BOND_MODEL", "RPBN", "BSTRENGTH"} & set(scene.unused_keys)
    out = tmp_path / "run.h5"
    r = subprocess.run([sys.executable, "-m", "ballast.cli", "run", str(tmp_path / "p.txt"),
                        "--structure", str(tmp_path / "box.dat"), "--steps", "4", "-o",
                        str(out), "-q"], capture_output=True, text=True, cwd=tmp_path,
                       env=dict(os.environ, PYTHONPATH=str(EXAMPLES.parents[1])))
    assert r.returncode == 0, r.stderr
    import h5py
    with h5py.File(out, "r") as f:
        assert int(f["bond_model"][0]) == {"P": 0, "C": 1}[model]
        # the run file gives both models' strengths as stresses (contact: force over pi Rb^2)
        assert float(f["bond_tensile_strength"][0]) == pytest.approx(BSTRENGTH, rel=1e-12)
        assert float(f["bond_radius"][0]) == pytest.approx(R, rel=1e-12)


@pytest.mark.parametrize("model", ["P", "C"])
def test_bond_breaks_at_the_strain_rpbn(tmp_path, model):
    # pulled apart along its axis at a constant speed, the bond holds until dn = RPBN (Ri + Rj)
    # = 20 um and breaks on the step that passes it (tolerance: one step's travel, v dt)
    import ballast
    from bondpair import run_until_break
    from ballast.timestep import time_step
    scene = pair_scene(tmp_path, model)
    dt = time_step(scene).dt            # of the free pair: held spheres have no time step
    scene.spheres["fixed"][:] = True
    scene.gravity = (0.0, 0.0, 0.0)
    sim = ballast.Simulation(scene, seed=1, dt=dt)
    dn_break = RPBN * 2 * R
    v = dn_break / (200 * sim.dt)
    _, steps = run_until_break(sim, lambda k: (np.array([[0, 0, 0], [v, 0, 0]]), np.zeros((2, 3))),
                               1000)
    assert abs(steps * v * sim.dt - dn_break) <= 1.0001 * v * sim.dt


def test_clumped_blocks_from_the_parameter_file(tmp_path):
    # BLOCKS = clump, NSPB = 4: rigid clumps of 4 spheres poured into the box, each whole
    # (members = 4 x clumps), every member inside the box (10 % of a radius of press)
    from ballast.scenes.legacy_specimen import generate_legacy_specimen
    L, H = 0.1, 0.05
    par = tmp_path / "p.txt"
    par.write_text(small_params(D="0.03", YoungM="1.0e7", NFILL=None, NGROWTH="400", cc="0.2",
                                pattern="0", BLOCKS="clump", NSPB="4"))
    scene = scene_from_legacy(str(par), str(box_file(tmp_path / "box.dat", L=L, H=H)))
    sp = generate_legacy_specimen(scene, output_dir=tmp_path / "out", seed=3)
    assert scene.n_clumps == sp.n_particles > 5 and sp.n == 4 * scene.n_clumps
    x, r = np.asarray(sp.centers), np.asarray(sp.radii)
    assert np.all(x[:, :2] - 0.9 * r[:, None] >= -1e-9)
    assert np.all(x[:, :2] + 0.9 * r[:, None] <= L + 1e-9)
    assert np.all(x[:, 2] - 0.9 * r >= -1e-9)
    assert {"BOND_MODEL", "RPBN", "BSTRENGTH"} <= set(scene.unused_keys)
    # its block file reads back as the same clumps (members within 1e-12 m)
    from ballast.inputs.blocks import read_blocks
    (f,) = (tmp_path / "out").glob("p-*.blocks")
    b = read_blocks(f)
    assert b.kind == "clump" and b.n_blocks == scene.n_clumps
    assert np.array_equal(b.centers, x) and np.array_equal(np.bincount(b.block), [4] * b.n_blocks)


@pytest.mark.parametrize("model", ["P", "C"])
def test_bonded_blocks_from_the_parameter_file(tmp_path, model):
    # BLOCKS = bonded, NSPB = 4: stones of 4 spheres poured into a small box (soft, YoungM 1e7
    # Pa, RPBN 0.05, so that the generation takes seconds); every bond is made from the keys as
    # add_agglomerate makes it, Ebar = BSTRENGTH / RPBN, Rb = min(Ri, Rj): parallel kn =
    # Ebar / (Ri + Rj) [Pa/m], strengths BSTRENGTH [Pa]; contact kn = Ebar pi Rb^2 / (Ri + Rj)
    # [N/m], strengths BSTRENGTH pi Rb^2 [N] (rel 1e-12: a rounding or two); a 5 MPa bond
    # outlasts the pouring, so every stone is whole
    from ballast.scenes.legacy_specimen import generate_legacy_specimen
    rpbn = 0.05
    par = tmp_path / "p.txt"
    par.write_text(small_params(D="0.03", YoungM="1.0e7", NFILL=None, NGROWTH="400", cc="0.2",
                                pattern="0", RPBN=str(rpbn), BOND_MODEL=model, BLOCKS="bonded",
                                NSPB="4"))
    scene = scene_from_legacy(str(par), str(box_file(tmp_path / "box.dat", L=0.08, H=0.04)))
    sp = generate_legacy_specimen(scene, output_dir=tmp_path / "out", seed=3)
    assert sp.n_particles >= 5 and scene.n_spheres == sp.n
    assert np.all(sp.particles["intact"])
    b = scene.bonds.arrays(scene)
    r = np.asarray(scene.spheres["radius"])
    i, j = b["ij"][:, 0], b["ij"][:, 1]
    area = math.pi * np.minimum(r[i], r[j]) ** 2 if model == "C" else 1.0
    assert len(i) == len(sp.particles["pairs"]) > sp.n_particles
    assert np.all(b["model"] == {"P": 0, "C": 1}[model])
    np.testing.assert_allclose(b["par"][:, 1], BSTRENGTH / rpbn * area / (r[i] + r[j]),
                               rtol=1e-12)
    np.testing.assert_allclose(b["par"][:, 3], BSTRENGTH * area, rtol=1e-12)
    np.testing.assert_allclose(b["par"][:, 4], BSTRENGTH * area, rtol=1e-12)
    # the members of a bond belong to one stone
    own = np.asarray(sp.particles["owner"])
    assert np.array_equal(own[i], own[j])


def test_clump_block_file_reads_back_as_the_same_clumps(tmp_path):
    # a clump block file of two 2-sphere blocks: each block one rigid clump whose members sit
    # where the file puts them (1e-12 m: the centroid's round trip), moved by the origin
    import ballast
    from ballast.scenes.legacy_specimen import generate_legacy_specimen
    x = np.array([[0.05, 0.05, 0.012], [0.065, 0.05, 0.012], [0.11, 0.1, 0.012],
                  [0.11, 0.115, 0.02]])
    r = np.array([0.01, 0.008, 0.01, 0.01])
    (tmp_path / "mine.blocks").write_text(
        "# two clumps\nblocks clump 4\n"
        + "".join(f"{a:.17g} {b:.17g} {c:.17g} {d:.17g} {k}\n"
                  for (a, b, c), d, k in zip(x, r, [1, 1, 2, 2])))
    par = tmp_path / "p.txt"
    par.write_text(small_params(restart=".true.", BLOCKS="clump", BLOCKFILE="mine.blocks",
                                **{"XO YO ZO": "0.5 0 0"}))
    scene = scene_from_legacy(str(par), str(box_file(tmp_path / "box.dat")))
    generate_legacy_specimen(scene)
    assert scene.n_clumps == 2 and scene.n_spheres == 0
    sim = ballast.Simulation(scene, seed=1)
    got = np.asarray(sim.spheres.position)
    np.testing.assert_allclose(got, x + [0.5, 0, 0], rtol=0, atol=1e-12)


def test_sand_bed_from_the_parameter_files_clean_bed(tmp_path):
    # the third bed of Figure 5.4 as docs/legacy-inputs.md makes it: the clean bed generated
    # from the parameter file, sand rained in (coarse: d50/4, a short vibration, to keep the
    # test short). The placed sand mass is solved from VCI = 25 %, so VCI is met to one sand
    # sphere: 1/n_sand relative
    import ballast
    from ballast.scenes.legacy_specimen import generate_legacy_specimen, material_kwargs
    from ballast.scenes.sand import rain_sand
    par = tmp_path / "p.txt"
    par.write_text(small_params(D="0.03", YoungM="1.0e7", NFILL=None, NGROWTH="400", cc="0.2",
                                pattern="0"))
    box = box_file(tmp_path / "box.dat", L=0.1, H=0.05)
    scene = scene_from_legacy(str(par), str(box))
    sp = generate_legacy_specimen(scene, output_dir=tmp_path / "out", seed=3)
    sp.region = sp.region.base
    sand = dict(material_kwargs(scene, "ballast"), density=2650.0)
    res = rain_sand(sp, material_kwargs(scene, "ballast"), material_kwargs(scene, "wall"), sand,
                    target_vci=25.0, size_ratio=4.0, vibrate_time=0.02)
    assert res["n_sand"] > 50
    assert res["vci"] == pytest.approx(25.0, rel=1.0 / res["n_sand"])
    bed = ballast.Scene.from_legacy(str(par), str(box))
    bed.add_material("sand", **sand)
    res["specimen"].add_to(bed, "ballast")
    mats = np.asarray(bed.spheres["material"])
    assert np.count_nonzero(mats == bed.material_index("sand")) == res["n_sand"]
    assert np.count_nonzero(mats == bed.material_index("ballast")) == sp.n


def test_generation_with_an_origin_fills_the_moved_box(tmp_path):
    # XO YO ZO = 1 2 -0.5: the structure moves by the origin and the bed is generated in the
    # moved box, every sphere inside it (a press of at most 10 % of a radius), and a run starts
    # without a sphere in a wall (the stability check of step 0 would stop it)
    import ballast
    from ballast.scenes.legacy_specimen import generate_legacy_specimen
    L, H = 0.1, 0.05
    o = np.array([1.0, 2.0, -0.5])
    par = tmp_path / "p.txt"
    par.write_text(small_params(D="0.03", YoungM="1.0e7", NFILL=None, NGROWTH="400", cc="0.2",
                                pattern="0", **{"XO YO ZO": "1.0 2.0 -0.5"}))
    scene = scene_from_legacy(str(par), str(box_file(tmp_path / "box.dat", L=L, H=H)))
    sp = generate_legacy_specimen(scene, output_dir=tmp_path / "out", seed=3)
    np.testing.assert_allclose(scene.walls[0].vertices.min(axis=0), o, rtol=0, atol=1e-12)
    x = np.asarray(scene.spheres["center"]) - o
    r = np.asarray(scene.spheres["radius"])
    assert sp.n > 5
    assert np.all(x[:, :2] >= 0.9 * r[:, None] - 1e-9)
    assert np.all(x[:, :2] <= L - 0.9 * r[:, None] + 1e-9)
    assert np.all(x[:, 2] >= 0.9 * r - 1e-9) and np.all(x[:, 2] <= H + 1e-9)
    ballast.Simulation(scene, seed=3).run(steps=20)
