"""The import rules of docs/architecture.md, checked at run time: each part is imported in a
fresh interpreter and ``sys.modules`` is compared with what the part may load (this also sees
what the imported modules pull in indirectly). The source-level import graph (every import
statement, lazy ones included, and no module-level circle) is checked by
tests/test_cli_layout.py.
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
                                                   or m in ("ballast.errors", "ballast._version"))]
    assert not ours, ours


def test_importing_analysis_loads_no_solver_module():
    code = ("import pkgutil, importlib, analysis\n"
            "for m in pkgutil.walk_packages(analysis.__path__, 'analysis.'):\n"
            "    importlib.import_module(m.name)\n")
    loaded = _loaded_after(code)
    solver = [m for m in loaded if _is(m, "ballast")
              and not (m in ("ballast", "ballast.errors", "ballast._version")
                       or _is(m, "ballast.runfile"))]
    assert not solver, solver


def test_importing_the_solver_loads_no_analysis_and_no_plotting():
    # the module names come from the files: pkgutil.walk_packages would import every package
    # it walks, the front door included
    names = [n for n, _ in _modules("ballast") if not _is(n, "ballast.cli")]
    code = ("import importlib\n"
            f"for m in {names!r}:\n"
            "    importlib.import_module(m)\n")
    loaded = _loaded_after(code)
    bad = [m for m in loaded if _is(m, "analysis") or _is(m, "ballast.cli")
           or _is(m, "matplotlib") or _is(m, "pyvista") or _is(m, "vtkmodules")]
    assert not bad, bad
