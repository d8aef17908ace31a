"""The front door (issue 14 part 4): the command line lives in ``ballast/cli/``, nothing else
imports it, it is the only place where the solver and ``analysis`` meet, ``ballast run`` loads
no analysis, matplotlib or VTK, and no module-level import circle remains among the modules of
``ballast/`` and ``analysis/``.

The import graph is read from the source (every module's ``import`` statements, relative ones
resolved), so a circle or a crossing is found whether or not a test happens to import it."""
import ast
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _modules():
    """Dotted module name -> source path (None for a compiled extension)."""
    out = {}
    for top in ("ballast", "analysis"):
        for d, _, files in os.walk(ROOT / top):
            for f in files:
                p = Path(d) / f
                rel = p.relative_to(ROOT)
                if f.endswith(".py"):
                    parts = list(rel.with_suffix("").parts)
                    if parts[-1] == "__init__":
                        parts = parts[:-1]
                    out[".".join(parts)] = p
                elif f.endswith(".so"):
                    out[".".join(rel.parent.parts + (f.split(".")[0],))] = None
    return out


MODULES = _modules()


def _imports(name, path, module_level_only):
    """Our modules that module ``name`` imports; with ``module_level_only``, imports inside
    functions (lazy ones) are left out."""
    if path is None:
        return set()
    pkg = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()

    def visit(node, in_function):
        for ch in ast.iter_child_nodes(node):
            inner = in_function or isinstance(ch, (ast.FunctionDef, ast.AsyncFunctionDef,
                                                   ast.Lambda))
            if isinstance(ch, (ast.Import, ast.ImportFrom)) and not (module_level_only
                                                                   and in_function):
                if isinstance(ch, ast.Import):
                    found.update(a.name for a in ch.names)
                else:
                    if ch.level:
                        base = pkg.split(".")[:len(pkg.split(".")) - (ch.level - 1)]
                        mod = ".".join(base + ([ch.module] if ch.module else []))
                    else:
                        mod = ch.module
                    for a in ch.names:      # `from pkg import submodule` imports the submodule
                        found.add(f"{mod}.{a.name}" if f"{mod}.{a.name}" in MODULES else mod)
            visit(ch, inner)

    visit(ast.parse(path.read_text(encoding="utf-8")), False)
    return {m for m in found if m in MODULES}


def _cycles(graph):
    """Strongly connected components of more than one module, or with a self-loop (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]
    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10 * len(graph)))

    def strong(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1 or v in graph[v]:
                out.append(sorted(comp))

    for v in graph:
        if v not in index:
            strong(v)
    return out


def test_the_graph_reader_sees_known_edges():
    # the reader itself: edges that the source plainly has (absolute, relative, from-package)
    g = {n: _imports(n, p, True) for n, p in MODULES.items()}
    assert "ballast._core" in g["ballast.simulation"]           # from . import _core
    assert "ballast.errors" in g["ballast.runsettings"]         # from .errors import ...
    assert "ballast.runsettings" in _imports("ballast.cli.run", MODULES["ballast.cli.run"],
                                             False)             # a lazy import, all levels
    assert "ballast.runsettings" not in g["ballast.cli.run"]    # ... but not module level
    assert _cycles({"a": {"b"}, "b": {"a"}, "c": {"a"}}) == [["a", "b"]]


def test_no_module_level_import_circles():
    g = {n: _imports(n, p, True) for n, p in MODULES.items()}
    assert _cycles(g) == []


#: leaf modules of ``ballast`` (stdlib only, nothing of ours) that analysis may import too:
#: the optional extras and their messages, and the progress display (docs/architecture.md)
LEAVES = ("ballast.runfile.extras", "ballast.runfile.progress")


def test_layering_front_door_solver_analysis():
    full = {n: _imports(n, p, False) for n, p in MODULES.items()}
    for name, deps in full.items():
        front = name == "ballast.cli" or name.startswith("ballast.cli.")
        if not front:
            assert not {d for d in deps if d == "ballast.cli" or d.startswith("ballast.cli.")}, \
                f"{name} imports the front door"
        if name.startswith("ballast") and not front:
            assert not {d for d in deps if d.split(".")[0] == "analysis"}, \
                f"solver module {name} imports analysis"
        if name == "ballast.runfile" or name.startswith("ballast.runfile."):
            # the schema imports nothing of ours but the exception classes (a leaf module)
            bad = {d for d in deps if not (d.startswith("ballast.runfile") or d in
                                           ("ballast", "ballast.errors"))}
            assert not bad, f"schema module {name} imports {sorted(bad)}"
        if name in LEAVES:
            # stdlib-only helpers that both the solver and analysis use: nothing of ours
            assert not {d for d in deps if d.split(".")[0] in ("ballast", "analysis")
                        and d != "ballast"}, f"leaf module {name} imports {sorted(deps)}"
        if name.startswith("analysis"):
            bad = {d for d in deps if d.split(".")[0] == "ballast"
                   and not (d == "ballast.runfile" or d.startswith("ballast.runfile.")
                            or d in LEAVES)}
            assert not bad, f"{name} imports solver modules {sorted(bad)}"
    # the front door is a package: `python -m ballast.cli` and the console script
    assert MODULES["ballast.cli"].name == "__init__.py" and "ballast.cli.__main__" in MODULES
    text = (ROOT / "pyproject.toml").read_text()
    assert 'ballast = "ballast.cli:main"' in text


def _tiny_scene(tmp_path):
    import ballast
    s = ballast.Scene(gravity=(0, 0, -9.81))
    s.add_material("g", density=2700.0, normal_stiffness=1e5, restitution=0.5)
    s.add_sphere((0, 0, 0.011), 0.01, "g")
    s.add_plane((0, 0, 0), (0, 0, 1), "g", name="floor")
    s.run_settings = {"steps": 20, "output_every": 10}
    p = tmp_path / "tiny.toml"
    p.write_text(s.to_toml())
    return p


def _env():
    env = dict(os.environ, OMP_NUM_THREADS="1")
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    return env


def test_ballast_run_imports_no_analysis_matplotlib_or_vtk(tmp_path):
    scene = _tiny_scene(tmp_path)
    out = tmp_path / "run.h5"
    code = ("import json, sys\n"
            "from ballast.cli import main\n"
            "rc = main(sys.argv[1:])\n"
            "print(json.dumps({'rc': rc, 'modules': sorted(sys.modules)}))\n")
    r = subprocess.run([sys.executable, "-c", code, "run", str(scene), "-o", str(out), "-q"],
                       capture_output=True, text=True, env=_env(), cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout.strip().splitlines()[-1])
    assert got["rc"] == 0 and out.exists()
    loaded = got["modules"]
    assert "ballast.cli.run" in loaded and "ballast._core" in loaded     # it did run
    heavy = [m for m in loaded if m.split(".")[0] in ("analysis", "matplotlib", "vtk",
                                                       "vtkmodules", "pyvista")]
    assert heavy == []


def test_help_lists_every_subcommand():
    from ballast.cli import ANALYSIS_COMMANDS, SOLVER_COMMANDS
    r = subprocess.run([sys.executable, "-m", "ballast.cli", "--help"], capture_output=True,
                       text=True, env=_env(), cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr
    names = [c for cmds in (*SOLVER_COMMANDS.values(), *ANALYSIS_COMMANDS.values())
             for c in cmds]
    assert sorted(names) == sorted(["run", "info", "check", "sweep", "demo", "study",
                                    "report", "snapshot", "animate"])
    listed = r.stdout.split("{", 1)[1].split("}", 1)[0].split(",")
    assert sorted(listed) == sorted(names)
    for n in names:         # each with its one-line help
        assert any(line.strip().startswith(n + " ") for line in r.stdout.splitlines()), n


def test_demo_names_what_to_install_when_an_extra_is_missing(monkeypatch, capsys):
    # no "not available yet (issue N)": a missing package is named with the install command
    import importlib
    from ballast.cli import demo
    real = importlib.import_module

    def no_matplotlib(name, *a, **k):
        if name == "analysis.reporting":
            raise ImportError("No module named 'matplotlib'")
        if name == "analysis.render":
            raise ImportError("No module named 'pyvista'")
        return real(name, *a, **k)

    monkeypatch.setattr(importlib, "import_module", no_matplotlib)
    assert demo._extras("run.h5", ".", "demo") == []
    text = capsys.readouterr().out
    assert "issue" not in text and "not available yet" not in text
    # the extra that installs it (ballast.runfile.extras; pyproject.toml's optional-dependencies)
    assert "pip install 'ballastdem[report]'" in text and "pip install 'ballastdem[render]'" in text
    src = (ROOT / "ballast" / "cli" / "demo.py").read_text()
    assert "(issue 6)" not in src and "(issue 7)" not in src
