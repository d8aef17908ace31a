"""The docstring examples of every module of `ballast` and `analysis` run and give what they
show (issue 14 part 7), one test per module so that a failure names it.

The modules are found at run time (`pkgutil.walk_packages`), so a module added, moved or
removed needs no change here. Examples that draw (``analysis.render`` and its users) run only
where off-screen rendering works (the probe of tests/test_render.py, in a subprocess, since a
missing GL library would kill pytest); elsewhere those modules are skipped with the reason.
Examples run in a temporary working directory holding a copy of examples/ and ``run.h5``, the
small run the analysis examples read (`write_example_run`; analysis/__init__.py describes it),
written only when a module's examples name it.
"""
import doctest
import importlib
import os
import pkgutil
import shutil

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

PACKAGES = ("ballast", "analysis")
FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


def _modules():
    names = []
    for pkg in PACKAGES:
        mod = importlib.import_module(pkg)
        names.append(pkg)
        names += [m.name for m in pkgutil.walk_packages(mod.__path__, pkg + ".")
                  if not m.name.rsplit(".", 1)[-1].startswith("_")]
    return sorted(names)


def _needs_display(module):
    """True if the module's examples draw: it is in analysis.render or its examples use it."""
    if module.__name__.startswith("analysis.render"):
        return True
    tests = doctest.DocTestFinder().find(module, module.__name__)
    return any("render" in ex.source and ("snapshot" in ex.source or "animate" in ex.source)
               for t in tests for ex in t.examples)


def write_example_run(path):
    """8 spheres: a row of five touching spheres on the floor and a stone of three bonded
    spheres dropped onto it from 2 cm, too weak to survive the landing (both bonds break in
    tension); 5000 steps, a frame every 500, contacts recorded."""
    import ballast
    sc = ballast.Scene(gravity=(0, 0, -9.81))
    sc.add_material("granite", density=2700.0, normal_stiffness=1e4, restitution=0.5,
                    friction=0.5, youngs_modulus=1e7)
    for k in range(5):
        sc.add_sphere((0.0399 * k, 0, 0.02), 0.02, "granite")
    stone = [sc.add_sphere((0.02 + 0.0399 * k, 0, 0.08), 0.02, "granite") for k in range(3)]
    for i, j in zip(stone, stone[1:]):
        sc.add_bond(i, j, tensile_strength=1e4, shear_strength=1e4)
    sc.set_agglomerate(stone, 0)
    sc.add_plane((0, 0, 0), (0, 0, 1), "granite", name="floor")
    sim = ballast.Simulation(sc, progress=False, threads=1)
    writer = ballast.RunWriter(path, every=500, history_every=100)
    sim.add(writer)
    sim.run(steps=5000)
    writer.close()


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    d = tmp_path_factory.mktemp("doctest")
    shutil.copytree(os.path.join(ROOT, "examples"), d / "examples")
    return d


@pytest.mark.parametrize("name", _modules())
def test_docstring_examples(name, workdir, monkeypatch):
    module = importlib.import_module(name)
    finder = doctest.DocTestFinder(exclude_empty=True)
    tests = [t for t in finder.find(module, name) if t.examples]
    if not tests:
        pytest.skip("no examples")
    if _needs_display(module):
        from analysis.render import headless
        ok, detail = headless.probe()
        if not ok:
            if os.environ.get("BALLAST_REQUIRE_RENDER") == "1":     # as tests/test_render.py
                pytest.fail(f"off-screen rendering unavailable: {detail}")
            pytest.skip(f"off-screen rendering unavailable: {detail}")
    if any('"run.h5"' in ex.source for t in tests for ex in t.examples
           if not ex.options.get(doctest.SKIP)) and not (workdir / "run.h5").exists():
        write_example_run(str(workdir / "run.h5"))
    monkeypatch.chdir(workdir)
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    failures = []
    for t in tests:
        out = []
        result = runner.run(t, out=out.append)
        if result.failed:
            failures.append("".join(out))
    assert not failures, "\n".join(failures)
