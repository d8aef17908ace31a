"""The public API of analysis' opening, settlement, accessor and backend modules is typed
(PEP 561: analysis/py.typed) and passes mypy (issue 18 part 1). mypy is in the ``test``
extra; where it is not installed the check is skipped, saying so."""
import importlib.util
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODULES = ["analysis/io.py", "analysis/settlement.py", "analysis/accessor.py",
           "analysis/backend.py", "analysis/triaxial.py"]


def test_py_typed_marker():
    assert os.path.isfile(os.path.join(ROOT, "analysis", "py.typed"))
    text = open(os.path.join(ROOT, "pyproject.toml")).read()
    assert 'analysis = ["py.typed"]' in text     # shipped as package data


@pytest.mark.skipif(importlib.util.find_spec("mypy") is None,
                    reason="mypy is not installed (pip install -e .[test] installs it)")
def test_mypy_passes():
    r = subprocess.run([sys.executable, "-m", "mypy", *MODULES, "--ignore-missing-imports"],
                       cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
