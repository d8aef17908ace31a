"""One reading of the ``[run]`` table (issue 14 part 3): `ballast.runsettings` turns it into
`Simulation` and `RunWriter` arguments for ``ballast run``, ``ballast check``, ``ballast sweep``
and ``ballast study`` alike, the command line winning over the file; ``ballast check`` on a
legacy parameter file or a study file checks the scene that would run (its specimen
generated), with the time step the run uses."""
import re
from pathlib import Path

import numpy as np
import pytest

import ballast
from ballast.cli import main
from ballast.inputs.scene_toml import RUN_KEYS
from ballast.runsettings import (LENGTH_KEYS, SIMULATION_KEYS, WRITER_KEYS, run_length,
                                 simulation_kwargs, writer_kwargs)

ROOT = Path(__file__).resolve().parents[1]

#: a [run] table whose every Simulation key differs from Simulation's default
RUN = {"wall_slots": 3, "max_overlap": 0.25, "threads": 1, "isearch": 7, "local_damping": 0.05,
       "icont": 2, "seed": 4}
EXPECT = dict(RUN)


def test_every_documented_run_key_has_one_reading():
    # each key validated by the scene reader and documented in docs/scene-format.md is read
    # here, by exactly one of the three groups: none is ignored, none read twice
    groups = [set(SIMULATION_KEYS), set(LENGTH_KEYS), set(WRITER_KEYS)]
    assert set().union(*groups) == set(RUN_KEYS)
    assert sum(len(g) for g in groups) == len(RUN_KEYS)
    doc = (ROOT / "docs" / "scene-format.md").read_text()
    table = doc.split("### `[run]`", 1)[1].split("\n### ", 1)[0]
    assert set(re.findall(r"^\| `(\w+)` \|", table, re.M)) == set(RUN_KEYS)


def test_command_line_wins_and_absent_keys_keep_the_defaults():
    rs = {"dt": 1e-5, "threads": 2, "steps": 100, "output": "a.h5", "frames": 50}
    kw = simulation_kwargs(rs, overrides={"threads": 1, "dt": None})     # None: not given
    assert kw == {"dt": 1e-5, "threads": 1}            # no wall_slots: Simulation's default
    assert simulation_kwargs({}, defaults={"threads": 1}) == {"threads": 1}
    assert simulation_kwargs({"threads": 3}, defaults={"threads": 1}) == {"threads": 3}
    # 1000 steps in 50 frames: a frame every 20 steps; output_every wins over frames
    w = writer_kwargs(rs, total_steps=1000)
    assert w == {"path": "a.h5", "every": 20}
    assert writer_kwargs(rs, 1000, overrides={"output_every": 7, "output": "b.h5"}) == \
        {"path": "b.h5", "every": 7}
    # 0.5 s at dt 1e-4 s: 5000 steps; steps given on the command line replace the file's time
    assert run_length({"time": 0.5}).total_steps(1e-4) == 5000
    assert run_length({"time": 0.5}, steps=30) == run_length({}, steps=30)
    with pytest.raises(ballast.InputError, match="steps or time"):
        run_length({}, source="s.toml")
    with pytest.raises(ValueError, match="unknown"):
        simulation_kwargs({}, overrides={"frames": 3})


class _Spy:
    """Records the keyword arguments of every `Simulation` made while installed."""

    def __init__(self, monkeypatch):
        self.calls = []
        real = ballast.Simulation.__init__

        def init(sim, scene, *a, **kw):
            self.calls.append(kw)
            real(sim, scene, *a, **kw)
        monkeypatch.setattr(ballast.Simulation, "__init__", init)

    def last(self, keys):
        return {k: self.calls[-1].get(k) for k in keys}


def _scene_file(tmp_path, run):
    s = ballast.Scene(gravity=(0, 0, -9.81))
    s.add_material("g", density=2700.0, normal_stiffness=1e5, restitution=0.5)
    s.add_sphere((0.0, 0.0, 0.0099), 0.01, "g")
    s.add_plane((0, 0, 0), (0, 0, 1), "g", name="floor")
    s.run_settings = dict(run, steps=20, output_every=10)
    p = tmp_path / "scene.toml"
    p.write_text(s.to_toml())
    return p


def test_run_check_and_sweep_give_the_simulation_the_same_run_settings(tmp_path, monkeypatch):
    from ballast.check import check_scene
    from ballast.sweep.point import run_scene
    scene = _scene_file(tmp_path, RUN)
    spy = _Spy(monkeypatch)
    assert main(["run", str(scene), "-o", str(tmp_path / "a.h5"), "-q"]) == 0
    assert spy.last(RUN) == EXPECT
    assert main(["check", str(scene), "--probe-steps", "5"]) == 0
    assert spy.last(RUN) == EXPECT and spy.calls[-1]["force_dt"] is True   # dt reported
    check_scene(ballast.Scene.from_toml(scene), probe_steps=5)
    assert spy.last(RUN) == EXPECT
    run_scene(ballast.Scene.from_toml(scene), tmp_path / "b.h5")
    assert spy.last(RUN) == EXPECT
    # the command line wins over the file, in the same way
    assert main(["run", str(scene), "-o", str(tmp_path / "c.h5"), "-q", "--seed", "9"]) == 0
    assert spy.last(RUN) == dict(EXPECT, seed=9)
    # a sweep point without [run] threads runs on one thread; ballast run leaves it open
    bare = _scene_file(tmp_path, {})
    run_scene(ballast.Scene.from_toml(bare), tmp_path / "d.h5")
    assert spy.calls[-1].get("threads") == 1
    assert main(["run", str(bare), "-o", str(tmp_path / "e.h5"), "-q"]) == 0
    assert "threads" not in spy.calls[-1]


def test_wall_slots_reach_the_core_from_every_command(tmp_path, capsys):
    # a sphere in a corner touches two walls: one wall slot is too few, in every consumer
    # (the core refuses it), two are enough
    from ballast.check import check_scene
    from ballast.errors import BallastError
    from ballast.sweep.point import run_scene

    def corner(slots):
        s = ballast.Scene(gravity=(0, 0, -9.81))
        s.add_material("g", density=2700.0, normal_stiffness=1e5, restitution=0.5)
        s.add_sphere((0.0099, 0.5, 0.0099), 0.01, "g")
        s.add_plane((0, 0, 0), (0, 0, 1), "g", name="floor")
        s.add_plane((0, 0, 0), (1, 0, 0), "g", name="side")
        s.run_settings = {"steps": 10, "wall_slots": slots}
        p = tmp_path / f"corner{slots}.toml"
        p.write_text(s.to_toml())
        return p

    one, two = corner(1), corner(2)
    assert main(["run", str(one), "-o", str(tmp_path / "x.h5"), "-q"]) == 1
    assert "more than wall_slots allows" in capsys.readouterr().err
    assert main(["check", str(one), "--probe-steps", "5"]) == 1
    assert "more than wall_slots allows" in capsys.readouterr().err
    with pytest.raises(BallastError, match="wall_slots"):
        run_scene(ballast.Scene.from_toml(one), tmp_path / "y.h5")
    with pytest.raises(BallastError, match="wall_slots"):
        check_scene(ballast.Scene.from_toml(one), probe_steps=5)
    assert main(["run", str(two), "-o", str(tmp_path / "z.h5"), "-q"]) == 0
    run_scene(ballast.Scene.from_toml(two), tmp_path / "w.h5")


def test_restart_keeps_the_stored_run_settings(tmp_path, monkeypatch):
    # the checkpoint's scene carries its [run] table: a continued run has the same wall
    # slots and overlap limit; dt and the seed come from the checkpoint itself
    scene = _scene_file(tmp_path, RUN)
    out = tmp_path / "a.h5"
    assert main(["run", str(scene), "-o", str(out), "-q"]) == 0
    spy = _Spy(monkeypatch)
    assert main(["run", "--restart", str(out), "--steps", "10", "-q",
                 "-o", str(tmp_path / "b.h5")]) == 0
    kw = spy.calls[-1]
    assert {k: kw.get(k) for k in ("wall_slots", "max_overlap", "isearch", "threads")} == \
        {k: RUN[k] for k in ("wall_slots", "max_overlap", "isearch", "threads")}
    # dt and seed: the checkpoint's, not re-derived from the table
    from ballast.runfile import read_checkpoint
    assert kw["dt"] == read_checkpoint(out)["scalars"]["dt"] and kw["seed"] == RUN["seed"]


# ------------------------------------------------------------ check on what would run
def _check_lines(capsys, argv):
    assert main(argv) == 0
    out = capsys.readouterr().out
    n = int(re.search(r"Scene\((\d+) spheres", out).group(1))
    dt = float(re.search(r"dt in use ([0-9.e+-]+) s", out).group(1))
    return n, dt, out


def test_check_on_a_legacy_file_checks_the_generated_key_blocks(tmp_path, capsys, monkeypatch):
    # the parameter file lists no particles: check generates them as `ballast run` does and
    # reports the sphere count and dt of the run (check prints dt to 6 digits); both keep the
    # generated specimen in their output folder (check: the current one), so the run reuses it
    import h5py
    from test_legacy_specimen import BASE, box_file, small_params
    monkeypatch.chdir(tmp_path)
    par = tmp_path / "p.txt"
    par.write_text(small_params(**BASE))
    box = box_file(tmp_path / "box.dat")
    n, dt, _ = _check_lines(capsys, ["check", str(par), "--structure", str(box),
                                     "--probe-steps", "5"])
    out = tmp_path / "run.h5"
    assert main(["run", str(par), "--structure", str(box), "--steps", "5", "-o", str(out),
                 "-q"]) == 0
    with h5py.File(out, "r") as f:
        assert f["radius"].shape[0] == n > 10
    sim = ballast.Simulation.restart(out, progress=False)
    assert dt == pytest.approx(sim.dt, rel=1e-5)


TINY_STUDY = """
[study]
type = "cyclic_box"
seed = 2
output = "tiny.h5"
[materials.ballast]
density = 2700.0
normal_stiffness = 1e6
restitution = 0.4
friction = 0.6
rolling_friction = 0.2
[materials.wall]
density = 7800.0
normal_stiffness = 1e6
restitution = 0.4
friction = 0.4
[specimen]
region = { type = "box", lo = [0.0, 0.0, 0.0], hi = [0.2, 0.16, 0.4] }
gradation = "tbt2140_special"
bed_depth = 0.08
cc = 0.3
pattern = 0
restart = true
cache = "tiny_specimen.npz"
[load]
type = "sinusoid"
mean = 500.0
amplitude = 400.0
frequency = 5.0
[test]
cycles = 2
[run]
threads = 1
wall_slots = 6
max_overlap = 0.2
"""


def test_check_and_run_of_a_study_file_build_the_same_simulation(tmp_path, capsys,
                                                                 monkeypatch):
    # ballast check on a study file: the specimen is generated (and cached), the cyclic box
    # built as `ballast study` builds it; its dt is cyclic_box.build's, 0.2 of the
    # single-contact limit (dt_factor), so the printed margin is 1/0.2 = 5
    from ballast.scenes import cyclic_box as cb
    from ballast.scenes.specimen import generate
    from ballast.scenes.regions import Box
    from ballast.scenes.study import read_study, run_study
    p = tmp_path / "tiny.toml"
    p.write_text(TINY_STUDY)
    spy = _Spy(monkeypatch)
    n, dt, out = _check_lines(capsys, ["check", str(p), "--probe-steps", "5"])
    assert "margin x5\n" in out
    checked = spy.calls[-1]
    st = read_study(p)
    m = st["materials"]
    sp = generate(Box((0, 0, 0), (0.2, 0.16, 0.4)), m["ballast"], m["wall"],
                  gradation="tbt2140_special", bed_depth=0.08, cc=0.3, pattern=0, restart=True,
                  seed=2, cache=str(tmp_path / "tiny_specimen.npz"))
    assert n == sp.n > 10
    # `ballast study` builds the same simulation: stop it before the load cycles
    monkeypatch.setattr(cb.CyclicBox, "run", lambda self, path, progress=None: path)
    run_study(st)
    ran = spy.calls[-1]
    assert {k: v for k, v in ran.items() if k != "progress"} == \
        {k: v for k, v in checked.items() if k != "progress"}
    assert {k: ran[k] for k in ("threads", "wall_slots", "max_overlap")} == \
        {"threads": 1, "wall_slots": 6, "max_overlap": 0.2}
    assert ran["dt"] == pytest.approx(dt, rel=1e-5)


def test_study_run_table_is_checked_with_its_line(tmp_path):
    from ballast.scenes.study import read_study
    p = tmp_path / "bad.toml"
    p.write_text(TINY_STUDY.replace("wall_slots = 6", "wall_slots = 40"))
    with pytest.raises(ballast.InputError) as e:
        read_study(p)
    line = TINY_STUDY.splitlines().index("wall_slots = 6") + 1
    assert e.value.line == line and e.value.field == "wall_slots"
    p.write_text(TINY_STUDY.replace("wall_slots = 6", "output_every = 6"))
    with pytest.raises(ballast.InputError, match="unknown key 'output_every'"):
        read_study(p)


def test_simulation_input_errors_of_a_parameter_file_name_its_key(tmp_path):
    # a value that reaches Simulation from a parameter file is refused under the file's own
    # key and line (here: the Hertz-Mindlin law without a Young's modulus, as if the file had
    # given TContact = 2 and a stiffness only)
    from test_legacy_specimen import BASE, small_params
    from ballast.runsettings import build_simulation
    par = tmp_path / "p.txt"
    par.write_text(small_params(**BASE))
    scene = ballast.Scene.from_legacy(str(par))
    scene.add_sphere((0.05, 0.05, 0.05), 0.01, "ballast")
    import dataclasses
    scene.contact_law = "hertz"
    for k, m in enumerate(scene.materials):
        scene.materials[k] = dataclasses.replace(m, youngs_modulus=None, normal_stiffness=1e6)
    with pytest.raises(ballast.InputError) as exc:
        build_simulation(scene, progress=False)
    assert (exc.value.file, exc.value.field) == (str(par), "YoungM")
    assert exc.value.line == scene.legacy_lines["YoungM"]
    # a scene from a TOML file keeps the Python argument's name
    scene.legacy_file = None
    with pytest.raises(ballast.InputError) as exc:
        build_simulation(scene, progress=False)
    assert exc.value.field == "youngs_modulus"
