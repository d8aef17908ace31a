"""Generation of the key blocks of a BallastDEM 1.0 parameter file (ballast.scenes.legacy_specimen).

The example parameter file with a small box (0.16 x 0.16 x 0.08 m), 30 mm stones and short
growth and deposition stages, so that the whole generation takes seconds.
"""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ballast import InputError
from ballast.inputs import read_legacy_parameters_string, scene_from_legacy

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "legacy"
PARAMS = (EXAMPLES / "parameters.txt").read_text()

L, H = 0.16, 0.08


def small_params(**changes):
    """The example file with the values of ``changes`` (KEY: text) replaced (None: removed);
    keys it does not hold are added at its end."""
    out = []
    for line in PARAMS.splitlines():
        key = line.split("=")[0].strip()
        if key in changes:
            new = changes.pop(key)
            if new is None:
                continue
            line = f"{key} = {new}"
        out.append(line)
    out += [f"{k} = {v}" for k, v in changes.items() if v is not None]
    return "\n".join(out) + "\n"


# no NFILL: the deposition lasts until the stones poured from the funnel have landed (the
# default of ballast.scenes.specimen.generate)
BASE = dict(D="0.02", NFILL=None, NGROWTH="400", cc="0.2", pattern="0")


def box_file(path, L=L, H=H):
    """An open box (floor and four sides) as a legacy structure file, 1-based node numbers."""
    v = [(0, 0, 0), (L, 0, 0), (L, L, 0), (0, L, 0), (0, 0, H), (L, 0, H), (L, L, H), (0, L, H)]
    t = [(1, 2, 3), (1, 3, 4), (1, 2, 6), (1, 6, 5), (2, 3, 7), (2, 7, 6), (3, 4, 8), (3, 8, 7),
         (4, 1, 5), (4, 5, 8)]
    path.write_text(f"{len(v)} {len(t)}\n" + "".join(f"{a} {b} {c}\n" for a, b, c in v)
                    + "".join(f"{a} {b} {c}\n" for a, b, c in t))
    return path


def make_scene(tmp_path, name="p.txt", **changes):
    par = tmp_path / name
    par.write_text(small_params(**dict(BASE, **changes)))
    return scene_from_legacy(str(par), str(box_file(tmp_path / "box.dat")))


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    from ballast.scenes.legacy_specimen import generate_legacy_specimen
    tmp = tmp_path_factory.mktemp("legacy")
    scene = make_scene(tmp)
    sp = generate_legacy_specimen(scene, output_dir=tmp / "out", seed=3)
    return tmp, scene, sp


def test_sizes_follow_ipattern_1(generated):
    # IPATTERN = 1: diameters uniform in number on [DMIN/D, DMAX/D] D = [15, 25] mm; every
    # generated sphere lies in that range exactly (nothing is clamped), and with ~200 stones the
    # mean is within 4 standard errors of the range's midpoint (sd of U(a, b) = (b - a)/sqrt 12;
    # the strike-off keeps the lower stones, which is independent of size to this precision)
    _, scene, sp = generated
    d = 2 * np.asarray(sp.radii)
    assert d.min() >= 0.75 * 0.02 - 1e-12 and d.max() <= 1.25 * 0.02 + 1e-12
    se = (1.25 - 0.75) * 0.02 / np.sqrt(12) / np.sqrt(len(d))
    assert abs(d.mean() - 0.02) < 4 * se
    assert scene.n_spheres == sp.n > 100


def test_key_blocks_fill_the_structure_box(generated):
    # poured through the funnel into the box of the structure file and struck off at its rim:
    # every centre inside the box (a sphere may press into a wall by at most 10 % of its
    # radius), none above the rim; the bed reaches the rim (its top within one diameter of it);
    # and it is packed: the bulk porosity (inner box one d50 from the walls) in 0.36-0.50, the
    # published 0.36-0.45 of clean ballast (reference/ballast.md 2.3) widened because the inner
    # box of this small bed holds two layers
    _, scene, sp = generated
    x, r = np.asarray(sp.centers), np.asarray(sp.radii)
    assert np.all(x[:, :2] >= r[:, None] * 0.9 - 1e-9)
    assert np.all(x[:, :2] <= L - r[:, None] * 0.9 + 1e-9)
    assert np.all(x[:, 2] >= r * 0.9 - 1e-9) and np.all(x[:, 2] <= H + 1e-9)
    assert x[:, 2].max() + r.max() > H - 0.025
    assert 0.36 < sp.porosity < 0.50


def generated_blocks(tmp):
    """The block file the fixture's generation left in its output folder."""
    (f,) = (tmp / "out").glob("p-*.blocks")
    return f


def test_cache_goes_to_the_output_folder_named_per_input(generated):
    # never beside the inputs: the output folder holds <stem>-<sha256 of the file>[:12]
    import hashlib
    tmp, _, _ = generated
    h = hashlib.sha256((tmp / "p.txt").read_bytes()).hexdigest()[:12]
    assert sorted(f.name for f in (tmp / "out").iterdir()) == [f"p-{h}.blocks",
                                                               f"p-{h}.specimen.npz"]
    assert not list(tmp.glob("*.npz"))
    # the example's two layouts hold equal keys but are two files: two caches
    from ballast.scenes.legacy_specimen import input_stem
    a = scene_from_legacy(EXAMPLES / "parameters.txt")
    b = scene_from_legacy(EXAMPLES / "parameters.nml")
    assert input_stem(a) != input_stem(b)
    assert input_stem(a).startswith("parameters-") and input_stem(b).startswith("parameters-")


def test_restart_true_reads_the_users_block_file(generated, tmp_path):
    # restart = .true. reads <stem>.blocks beside the parameter file: the generated bed's block
    # file (17 digits) gives back the very spheres, bit for bit
    from ballast.scenes.legacy_specimen import generate_legacy_specimen
    tmp, _, sp = generated
    (tmp_path / "p.blocks").write_text(generated_blocks(tmp).read_text())
    scene = make_scene(tmp_path, restart=".true.")
    again = generate_legacy_specimen(scene, output_dir=tmp_path / "out")
    assert np.array_equal(np.asarray(scene.spheres["center"]), np.asarray(sp.centers))
    assert np.array_equal(np.asarray(scene.spheres["radius"]), np.asarray(sp.radii))
    assert again.n == sp.n and not (tmp_path / "out").exists()      # nothing generated
    # the packing keys are then unused, and said so
    assert {"pattern", "cc", "NGROWTH", "GROWTH"} <= set(scene.unused_keys)


def test_origin_moves_the_structure_and_the_blocks_alike(generated, tmp_path):
    # XO YO ZO: the origin of the structure file's and the block file's coordinates; both move
    # by it (exact up to one rounding of the addition), so the bed stays inside its box
    from ballast.scenes.legacy_specimen import generate_legacy_specimen
    tmp, base, sp = generated
    (tmp_path / "p.blocks").write_text(generated_blocks(tmp).read_text())
    scene = make_scene(tmp_path, restart=".true.", **{"XO YO ZO": "1.0 2.0 -0.5"})
    generate_legacy_specimen(scene)
    shift = [1.0, 2.0, -0.5]
    got = np.asarray(scene.spheres["center"])
    assert np.allclose(got - np.asarray(sp.centers), shift, rtol=0, atol=1e-12)
    assert np.allclose(scene.walls[0].vertices - base.walls[0].vertices, shift, rtol=0,
                       atol=1e-12)
    import ballast
    sim = ballast.Simulation(scene, seed=3)       # no sphere starts inside a wall
    sim.run(steps=20)


def block_scene(tmp_path, blocks_text, **changes):
    (tmp_path / "p.blocks").write_text(blocks_text)
    return make_scene(tmp_path, restart=".true.", **changes)


@pytest.mark.parametrize("text, changes, line, field, words", [
    ("blocks sphere 1\n0.08 0.08 0.02 0.01\n", {"BLOCKS": "clump"}, 1, "kind",
     "BLOCKS = clump"),
    ("blocks sphere 2\n0.08 0.08 0.02 0.01\n# edge\n0.005 0.08 0.02 0.01\n", {}, 4, "sphere",
     "outside the structure's box"),
    ("blocks sphere 2\n0.08 0.08 0.02 0.01\n0.09 0.08 0.02 0.01\n", {}, 3, "sphere",
     "overlap"),
    ("blocks bonded 3\n0.05 0.05 0.02 0.01 1\n0.07 0.05 0.02 0.01 1\n0.12 0.05 0.02 0.01 1\n",
     {"BLOCKS": "bonded"}, 4, "block", "not bonded"),
    ("blocks clump 2\n0.05 0.05 0.02 0.01 1\n0.12 0.05 0.02 0.01\n", {"BLOCKS": "clump"}, 3,
     "sphere", "expected 5 values"),
    ("blocks clump 2\n0.05 0.05 0.02 0.01 1\n0.12 0.05 0.02 0.01 3\n", {"BLOCKS": "clump"}, 1,
     "block", "block 2 has no sphere"),
    ("blocks sphere 3\n0.05 0.05 0.02 0.01\n", {}, 1, "N", "declares 3 spheres"),
    ("0.05 0.05 0.02 0.01\n", {}, 1, "header", "blocks KIND N"),
])
def test_block_file_that_does_not_match_is_refused(tmp_path, text, changes, line, field, words):
    from ballast.scenes.legacy_specimen import generate_legacy_specimen
    scene = block_scene(tmp_path, text, **changes)
    with pytest.raises(InputError) as e:
        generate_legacy_specimen(scene)
    assert (Path(e.value.file).name, e.value.line, e.value.field) == ("p.blocks", line, field)
    assert words in e.value.reason


def test_restart_without_a_block_file_says_where_it_looked(tmp_path):
    from ballast.scenes.legacy_specimen import generate_legacy_specimen
    scene = make_scene(tmp_path, restart=".true.")
    with pytest.raises(InputError, match="p.blocks") as e:
        generate_legacy_specimen(scene)
    assert e.value.field == "restart" and e.value.line == 5


def test_gravity_away_from_the_floor_warns_and_cannot_pour(tmp_path):
    # gz > 0 points away from the floor (the structure's lowest face; line 36 of the small
    # file, which has no NFILL): a warning naming the key
    # at scene building; the generation, which pours the bed onto that floor, refuses it
    from ballast.scenes.legacy_specimen import generate_legacy_specimen
    with pytest.warns(UserWarning, match="gz"):
        scene = make_scene(tmp_path, gz="9.81")
    assert scene.gravity == (0.0, 0.0, 9.81)
    with pytest.raises(InputError, match="gz < 0") as e:
        generate_legacy_specimen(scene, output_dir=tmp_path / "out")
    assert e.value.field == "gz" and e.value.line == 36


def test_maxnb_w_sets_the_wall_slots(tmp_path):
    scene = make_scene(tmp_path, MAXNB_W="5")
    assert scene.run_settings["wall_slots"] == 5
    with pytest.raises(InputError, match="MAXNB_W") as e:
        scene_from_legacy(read_legacy_parameters_string(small_params(MAXNB_W="30"), "q.txt"))
    assert "16" in str(e.value)


def test_generation_needs_the_structure_file(tmp_path):
    from ballast.scenes.legacy_specimen import generate_legacy_specimen, wants_generation
    par = tmp_path / "p.txt"
    par.write_text(small_params(**BASE))
    scene = scene_from_legacy(str(par))
    assert wants_generation(scene)
    with pytest.raises(InputError, match="structure"):
        generate_legacy_specimen(scene)


def test_ballast_run_reads_the_blocks_then_runs(generated, tmp_path):
    # the CLI path: restart = .true. reads the block file, then a short run is written
    tmp, _, sp = generated
    (tmp_path / "p.blocks").write_text(generated_blocks(tmp).read_text())
    make_scene(tmp_path, restart=".true.")
    out = tmp_path / "run.h5"
    r = subprocess.run([sys.executable, "-m", "ballast.cli", "run", str(tmp_path / "p.txt"),
                        "--structure", str(tmp_path / "box.dat"), "--steps", "20", "--seed",
                        "3", "-o", str(out), "-q"],
                       capture_output=True, text=True, cwd=tmp_path,
                       env=dict(os.environ, PYTHONPATH=str(EXAMPLES.parents[1])))
    assert r.returncode == 0, r.stderr
    assert "reading the key blocks from" in r.stderr
    import h5py
    with h5py.File(out, "r") as f:
        assert f["radius"].shape[0] == sp.n


def test_key_blocks_are_deposited_under_the_files_gravity(tmp_path, monkeypatch):
    # gz of the parameter file is the deposition's gravity (it was 9.81 whatever the file said)
    from ballast.scenes import specimen
    from ballast.scenes.legacy_specimen import generate_legacy_specimen
    seen = {}

    def fake_generate(*args, **kw):
        seen.update(kw)
        raise RuntimeError("stop")
    monkeypatch.setattr(specimen, "generate", fake_generate)
    scene = make_scene(tmp_path, gz="-3.5")
    assert scene.gravity == (0.0, 0.0, -3.5)
    with pytest.raises(RuntimeError, match="stop"):
        generate_legacy_specimen(scene, seed=3, output_dir=tmp_path / "out")
    assert seen["gravity"] == (0.0, 0.0, -3.5)


def test_maxnb_w_too_small_is_an_input_error_naming_the_key(generated, tmp_path):
    # MAXNB_W = 1: a sphere touching the floor and a side needs two wall slots; the run stops
    # with the key named, no traceback
    tmp, _, _ = generated
    (tmp_path / "p.blocks").write_text(generated_blocks(tmp).read_text())
    make_scene(tmp_path, restart=".true.", MAXNB_W="1")
    r = subprocess.run([sys.executable, "-m", "ballast.cli", "run", str(tmp_path / "p.txt"),
                        "--structure", str(tmp_path / "box.dat"), "--steps", "20", "-o",
                        str(tmp_path / "run.h5"), "-q"],
                       capture_output=True, text=True, cwd=tmp_path,
                       env=dict(os.environ, PYTHONPATH=str(EXAMPLES.parents[1])))
    assert r.returncode != 0
    assert "field 'MAXNB_W'" in r.stderr and "line 30" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize("key, value, words", [
    ("cc", "0.7", "0 < cc <= 0.6"),
    ("pattern", "2", "not defined"),
    ("GROWTH", "0.9", "GROWTH >= 1"),
    ("IPATTERN", "7", "not defined"),
    ("D", "0.5", "does not fit"),
])
def test_generation_errors_name_the_key_and_its_line(tmp_path, key, value, words):
    # the errors raised inside the generation point at the parameter file's key, not at an
    # argument of the Python function (all are raised before any simulation step)
    from ballast.scenes.legacy_specimen import generate_legacy_specimen
    scene = make_scene(tmp_path, **{key: value})
    with pytest.raises(InputError) as e:
        generate_legacy_specimen(scene, output_dir=tmp_path / "out")
    assert (Path(e.value.file).name, e.value.field) == ("p.txt", key)
    assert e.value.line == scene.legacy_lines[key] and words in e.value.reason
