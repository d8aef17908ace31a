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
    """The example file with the values of ``changes`` (KEY: text) replaced (None: removed)."""
    out = []
    for line in PARAMS.splitlines():
        key = line.split("=")[0].strip()
        if key in changes:
            new = changes.pop(key)
            if new is None:
                continue
            line = f"{key} = {new}"
        out.append(line)
    assert not changes, changes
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
    sp = generate_legacy_specimen(scene, seed=3)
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


def test_restart_true_reads_the_same_specimen(generated, tmp_path):
    from ballast.scenes.legacy_specimen import generate_legacy_specimen
    tmp, _, sp = generated
    scene = make_scene(tmp, restart=".true.")      # the same file name: the same cache
    again = generate_legacy_specimen(scene, seed=3)
    assert np.array_equal(np.asarray(again.centers), np.asarray(sp.centers))
    assert np.array_equal(np.asarray(again.radii), np.asarray(sp.radii))


def test_origin_shifts_the_particles(generated):
    # XO YO ZO: the generated particles are placed in the file's coordinates (the same cached
    # specimen, moved by the origin: exact up to one rounding of the addition)
    from ballast.scenes.legacy_specimen import generate_legacy_specimen
    tmp, _, sp = generated
    scene = make_scene(tmp, restart=".true.", **{"XO YO ZO": "1.0 2.0 -0.5"})
    generate_legacy_specimen(scene, seed=3)
    got = np.asarray(scene.spheres["center"])
    assert np.allclose(got - np.asarray(sp.centers), [1.0, 2.0, -0.5], rtol=0, atol=1e-12)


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


def test_ballast_run_generates_then_runs(generated):
    # the CLI path: restart = .true. reuses the cached specimen, then a short run is written
    tmp, _, sp = generated
    make_scene(tmp, restart=".true.")       # p.txt as the fixture made it, with restart = true
    out = tmp / "run.h5"
    r = subprocess.run([sys.executable, "-m", "ballast.cli", "run", str(tmp / "p.txt"), "--structure",
                        str(tmp / "box.dat"), "--steps", "20", "--seed", "3", "-o", str(out),
                        "-q"],
                       capture_output=True, text=True, env=dict(os.environ))
    assert r.returncode == 0, r.stderr
    assert "generating the key blocks" in r.stderr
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
        generate_legacy_specimen(scene, seed=3)
    assert seen["gravity"] == (0.0, 0.0, -3.5)
