"""Install what you use (issue 18 part 6): the pip extras of pyproject.toml and
`ballast.runfile.extras` agree, the core dependencies are what ``ballast run`` and the xarray view
need, a missing optional module names its extra (simulated by ``sys.modules[name] = None``,
which makes ``import name`` raise ImportError), and progress is drawn as bars only on a
terminal, as one plain line per phase in a log, with an overall ETA for multi-phase
commands."""
import importlib
import io
import re
import sys
import tomllib
from pathlib import Path

import pytest

from ballast.runfile import extras as _extras, progress as _progress
from ballast.runfile.extras import MissingExtraError

ROOT = Path(__file__).resolve().parents[1]


def _project():
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def _name(req):
    """The distribution (with its own extras) of a requirement, without version bounds."""
    return re.split(r"[<>=!~ ;]", req, maxsplit=1)[0]


def test_extras_of_pyproject_and_of_the_messages_agree():
    proj = _project()
    opt = proj["optional-dependencies"]
    for extra, dists in _extras.EXTRAS.items():
        assert sorted(_name(r) for r in opt[extra]) == sorted(dists), extra
    assert opt["all"] == [f"ballastdem[{','.join(_extras.EXTRAS)}]"]
    assert "ballastdem[all]" in opt["test"]
    # the documentation build and the notebooks run in CI, so the test extra has their tools
    assert {"pytest", "sphinx", "myst-parser", "nbclient", "nbformat", "ipykernel"} <= {
        _name(r) for r in opt["test"]}
    core = {_name(r) for r in proj["dependencies"]}
    heavy = {"pyvista", "vtk", "matplotlib", "imageio", "imageio-ffmpeg", "dask[distributed]",
             "dask", "distributed", "pyarrow"}
    assert not core & heavy, core & heavy
    assert {"numpy", "h5py", "xarray"} <= core


def test_the_readme_lists_the_dependencies_of_pyproject():
    """The README's dependency list names every core dependency and every extra."""
    text = (ROOT / "README.md").read_text()
    proj = _project()
    for req in proj["dependencies"]:
        assert f"`{_name(req)}`" in text, _name(req)
    for extra, reqs in proj["optional-dependencies"].items():
        if extra in ("all", "test"):
            continue
        assert f"`[{extra}]`" in text, extra
        for req in reqs:
            assert f"`{_name(req)}`" in text, (extra, req)
    assert 'pip install -e ".[all]"' in text


def test_require_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    with pytest.raises(MissingExtraError, match=r"ballastdem\[export\]") as e:
        _extras.require("export", "pyarrow")
    assert isinstance(e.value, ImportError) and "'pyarrow'" in str(e.value)
    with pytest.raises(ValueError, match="unknown extra"):
        _extras.require("nosuch", "json")


def test_a_missing_module_at_each_import_point_names_its_extra(monkeypatch, tmp_path):
    # render: pyvista, before any probing subprocess
    monkeypatch.setitem(sys.modules, "pyvista", None)
    from analysis.render import headless
    with pytest.raises(MissingExtraError, match=r"ballastdem\[render\]"):
        headless.require_rendering()
    # report and figures: matplotlib, at import
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    for mod in ("analysis.reporting", "analysis.figures"):
        monkeypatch.delitem(sys.modules, mod, raising=False)
        with pytest.raises(MissingExtraError, match=r"ballastdem\[report\]"):
            importlib.import_module(mod)
    # sweep: dask distributed, before a cluster starts
    monkeypatch.setitem(sys.modules, "distributed", None)
    from ballast.sweep import runner
    with pytest.raises(MissingExtraError, match=r"ballastdem\[sweep\]"):
        runner._run_tasks([], None, None, None, None, False, io.StringIO(), _progress.bar)


def test_the_demo_says_which_extra_to_install(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    monkeypatch.setitem(sys.modules, "pyvista", None)
    monkeypatch.delitem(sys.modules, "analysis.reporting", raising=False)
    from ballast.cli import demo
    assert demo._extras(str(tmp_path / "run.h5"), str(tmp_path), "demo") == []
    out = capsys.readouterr().out
    assert "no report written" in out and "ballastdem[report]" in out


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_progress_in_a_log_is_one_line_per_phase():
    log = io.StringIO()
    with _progress.phase("settling", file=log):
        with _progress.bar(1000, "step", file=log, enabled=True) as b:
            for _ in range(10):
                b.update(100)
                b.write("a message")
    text = log.getvalue()
    assert "\r" not in text and "\x1b" not in text         # no redrawn bar in a log
    lines = text.splitlines()
    assert lines[0] == "ballast: settling ..." and lines[1:11] == ["a message"] * 10
    assert re.fullmatch(r"ballast: settling done in \d+\.\d s", lines[11])
    assert len(lines) == 12
    # a bar outside a phase is its own phase; enabled=None writes nothing in a log
    log = io.StringIO()
    with _progress.bar(5, "frame", desc="animate x.mp4", file=log, enabled=True) as b:
        b.update(5)
    assert [ln.split(" done")[0] for ln in log.getvalue().splitlines()] == [
        "ballast: animate x.mp4 ...", "ballast: animate x.mp4"]
    log = io.StringIO()
    with _progress.bar(5, "frame", file=log, enabled=None) as b:
        b.update(5)
    assert log.getvalue() == ""


def test_progress_on_a_terminal_is_a_bar_per_phase_with_the_overall_eta():
    term = _Terminal()
    with _progress.phases(["specimen", "load test"], prog="ballast demo"):
        with _progress.phase("load test", file=term):
            with _progress.bar(100, "step", file=term, enabled=True) as b:
                b.update(100)
    text = term.getvalue()
    assert "\r" in text and "[2/2] load test" in text and "100/100" in text
    assert "ballast demo: " not in text                    # no log lines on a terminal
    # one bar line per phase: the several runs of one phase reuse its bar
    term = _Terminal()
    with _progress.phases(["specimen"]):
        with _progress.phase("specimen", file=term):
            for total in (30, 50, 20):
                with _progress.bar(total, "step", file=term, enabled=True) as b:
                    b.update(total)
    text = term.getvalue()
    assert text.count("\n") == 1, text                    # one line, redrawn in place
    assert "0.00/30.0" in text and "0.00/50.0" in text and "20.0/20.0" in text


def test_overall_eta_weighs_the_phases(monkeypatch):
    """Phases of weight 1 and 3: after the first (10 s), a quarter of the work is done, so
    the rest takes 10 s x 3 = 30 s; half-way through the second (at 25 s) 5/8 is done, so
    25 s x 3/5 = 15 s are left."""
    now = [0.0]
    monkeypatch.setattr(_progress.time, "perf_counter", lambda: now[0])
    log = io.StringIO()
    with _progress.phases(["a", "b"], weights=[1, 3]) as plan:
        with _progress.phase("a", file=log):
            now[0] = 10.0
        assert plan.eta() == pytest.approx(30.0, rel=1e-12)
        with _progress.phase("b", file=log):
            b = _progress.bar(10, "step", file=log, enabled=True)
            now[0] = 25.0
            b.update(5)
            assert plan.eta() == pytest.approx(15.0, rel=1e-12)
            b.close()
            now[0] = 40.0
    lines = log.getvalue().splitlines()
    assert lines == ["ballast: [1/2] a ...", "ballast: [1/2] a done in 10.0 s; all done in "
                     "about 0:30", "ballast: [2/2] b ...", "ballast: [2/2] b done in 30.0 s"]


def test_a_simulation_run_writes_no_bar_into_a_log(monkeypatch):
    import ballast
    s = ballast.Scene(gravity=(0, 0, -9.81))
    s.add_material("g", density=2700.0, normal_stiffness=1e5, restitution=0.5)
    s.add_sphere((0, 0, 0.011), 0.01, "g")
    s.add_plane((0, 0, 0), (0, 0, 1), "g", name="floor")
    log = io.StringIO()
    monkeypatch.setattr(sys, "stderr", log)
    sim = ballast.Simulation(s, progress=True)
    sim.run(steps=50)
    text = log.getvalue()
    assert "\r" not in text
    assert [ln.split(" done")[0] for ln in text.splitlines()] == ["ballast: run ...",
                                                                  "ballast: run"]


def test_animate_reports_the_clip_length():
    """45 frames at 15 fps play for 3.0 s, whatever the 52.3 s they took to draw."""
    from analysis.render.movie import AnimationInfo
    info = AnimationInfo("m.mp4", list(range(45)), 15.0, (1280, 720), 52.3, simulated=0.9)
    assert info.duration == 3.0
    assert info.describe() == ("45 frames at 15 fps = 3.0 s of video, 1280x720, "
                               "showing 0.9 s of the run")
