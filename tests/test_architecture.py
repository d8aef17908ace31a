"""The import rules of docs/architecture.md: each part imports only the parts below it.

Two checks per rule: a static one that parses every module's imports (top-level and inside
functions, so a lazy import that breaks the layering is caught too), and a dynamic one that
imports a part in a fresh interpreter and looks at ``sys.modules`` (which also sees what the
imported modules pull in indirectly).
"""
from __future__ import annotations

import ast
import json
import os
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _modules(package):
    """(dotted module name, path) of every module of a package directory."""
    base = ROOT / package
    for path in sorted(base.rglob("*.py")):
        rel = path.relative_to(ROOT).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        yield ".".join(parts), path


def _imports(name, path):
    """Every module name a file imports: ``import a.b``, ``from a import b`` (as ``a.b``),
    relative imports resolved, and ``importlib.import_module("...")`` with a literal."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    pkg = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[:len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.add(mod)
            out.update(f"{mod}.{a.name}" for a in node.names if a.name != "*")
        elif (isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(
                node.func, "id", None)) == "import_module" and node.args
              and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)
              and not node.args[0].value.startswith(".")):
            out.add(node.args[0].value)
    return out


def _ours(mod):
    return mod.split(".")[0] in ("ballast", "analysis")


def _is(mod, prefix):
    return mod == prefix or mod.startswith(prefix + ".")


def _violations(package, allowed):
    bad = []
    for name, path in _modules(package):
        for mod in sorted(_imports(name, path)):
            if _ours(mod) and not allowed(name, mod):
                bad.append(f"{path.relative_to(ROOT)} imports {mod}")
    return bad


def _module_exists(mod):
    """Whether a dotted name is a module or package of ours (``from x import name`` adds
    ``x.name``, which is often a function, not a module)."""
    p = ROOT.joinpath(*mod.split("."))
    return p.with_suffix(".py").exists() or (p / "__init__.py").exists()


def test_analysis_imports_only_the_run_file_schema():
    def allowed(name, mod):
        if _is(mod, "analysis"):
            return True
        if _is(mod, "ballast.runfile"):
            return True
        # `from ballast import runfile` reads as ballast + ballast.runfile
        return mod == "ballast"
    bad = _violations("analysis", allowed)
    # a bare `ballast` is only fine as the parent of `from ballast import runfile`
    for name, path in _modules("analysis"):
        mods = _imports(name, path)
        if "ballast" in mods and not any(_is(m, "ballast.runfile") for m in mods):
            bad.append(f"{path.relative_to(ROOT)} imports ballast")
    assert not bad, "\n".join(bad)


def test_run_file_schema_imports_nothing_of_ours():
    def allowed(name, mod):
        if not _is(name, "ballast.runfile"):
            return True
        return _is(mod, "ballast.runfile") or mod == "ballast" or _is(mod, "ballast.errors")
    bad = [v for v in _violations("ballast", allowed) if "ballast/runfile" in v]
    assert not bad, "\n".join(bad)


def test_solver_imports_neither_analysis_nor_the_front_door():
    def allowed(name, mod):
        if _is(name, "ballast.cli"):
            return True
        return not (_is(mod, "analysis") or (_is(mod, "ballast.cli") and _module_exists(mod)))
    bad = _violations("ballast", allowed)
    assert not bad, "\n".join(bad)


def test_nothing_but_the_front_door_imports_it():
    def allowed(name, mod):
        return _is(name, "ballast.cli") or not _is(mod, "ballast.cli")
    bad = _violations("analysis", allowed) + [
        v for v in _violations("ballast", allowed) if "ballast/cli" not in v.split()[0]]
    assert not bad, "\n".join(bad)


def _loaded_after(code):
    """Sorted ``sys.modules`` of a fresh interpreter after running ``code``."""
    script = f"import sys, json\n{code}\nprint(json.dumps(sorted(sys.modules)))"
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + ([env["PYTHONPATH"]]
                                                        if env.get("PYTHONPATH") else []))
    r = subprocess.run([sys.executable, "-c", script], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_importing_the_schema_loads_neither_solver_nor_core_nor_xarray():
    loaded = _loaded_after("import ballast.runfile")
    heavy = [m for m in loaded if m in ("ballast._core", "ballast.simulation", "xarray",
                                         "analysis") or _is(m, "xarray")]
    assert not heavy, heavy
    ours = [m for m in loaded if _ours(m) and not (_is(m, "ballast.runfile") or m == "ballast"
                                                   or m == "ballast.errors")]
    assert not ours, ours


def test_importing_analysis_loads_no_solver_module():
    code = ("import pkgutil, importlib, analysis\n"
            "for m in pkgutil.walk_packages(analysis.__path__, 'analysis.'):\n"
            "    importlib.import_module(m.name)\n")
    loaded = _loaded_after(code)
    solver = [m for m in loaded if _is(m, "ballast")
              and not (m in ("ballast", "ballast.errors") or _is(m, "ballast.runfile"))]
    assert not solver, solver


def test_importing_the_solver_loads_no_analysis_and_no_plotting():
    code = ("import pkgutil, importlib, ballast\n"
            "for m in pkgutil.walk_packages(ballast.__path__, 'ballast.'):\n"
            "    if not (m.name == 'ballast.cli' or m.name.startswith('ballast.cli.')):\n"
            "        importlib.import_module(m.name)\n")
    loaded = _loaded_after(code)
    bad = [m for m in loaded if _is(m, "analysis") or _is(m, "ballast.cli")
           or _is(m, "matplotlib") or _is(m, "pyvista") or _is(m, "vtkmodules")]
    assert not bad, bad


@pytest.mark.parametrize("package", ["ballast", "analysis"])
def test_no_import_cycle_among_module_level_imports(package):
    """Module-level imports of ours form no cycle (function-level lazy imports may, since
    they run after both modules exist)."""
    graph = {}
    names = {n for pk in ("ballast", "analysis") for n, _ in _modules(pk)}
    for name, path in _modules(package):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        pkg = name if path.name == "__init__.py" else name.rpartition(".")[0]
        deps = set()
        for node in tree.body:        # module level only
            nodes = [node]
            if isinstance(node, ast.Try):
                nodes = node.body
            for n in nodes:
                if isinstance(n, ast.Import):
                    deps.update(a.name for a in n.names)
                elif isinstance(n, ast.ImportFrom):
                    if n.level:
                        base = pkg.split(".")
                        base = base[:len(base) - (n.level - 1)]
                        mod = ".".join(base + ([n.module] if n.module else []))
                    else:
                        mod = n.module or ""
                    deps.add(mod)
                    deps.update(f"{mod}.{a.name}" for a in n.names)
        # a package's own __init__ importing its children is not a cycle with them
        graph[name] = {d for d in deps if d in names and d != name
                       and not _is(d, name)}
    seen, stack, cycles = set(), [], []

    def visit(n):
        if n in stack:
            cycles.append(stack[stack.index(n):] + [n])
            return
        if n in seen:
            return
        seen.add(n)
        stack.append(n)
        for d in sorted(graph.get(n, ())):
            # importing a.b.c first imports a and a.b: a child importing its parent package
            # is how Python works, not a cycle of ours
            if not _is(n, d):
                visit(d)
        stack.pop()

    for n in sorted(graph):
        visit(n)
    assert not cycles, "\n".join(" -> ".join(c) for c in cycles)
