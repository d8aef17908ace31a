"""The tutorial notebooks of docs/tutorials/ run from top to bottom (issue 18 part 5): each is
executed in a fresh kernel (nbclient, ipykernel; in the ``test`` extra) in a scratch folder,
and any cell error fails the test. The notebooks check their own numbers (a weight read back
from the floor force, the cycles and the report's pages), so a change that breaks what they
teach fails here. Each takes well under 30 s on 2 cores."""
import os
import pathlib
import shutil

import nbclient      # the test extra installs them: CI runs the notebooks, never skips them
import nbformat
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "docs" / "tutorials").glob("*.ipynb"))


def test_there_are_two_tutorials():
    assert [p.name for p in NOTEBOOKS] == ["01-run-and-analyse.ipynb", "02-study-report.ipynb"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path, tmp_path, monkeypatch):
    nb = nbformat.read(path, as_version=4)
    # the kernel imports this checkout (not another installed copy) and runs in one thread
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(
        [str(ROOT)] + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else [])))
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    shutil.copy(path, tmp_path / path.name)
    client = nbclient.NotebookClient(nb, timeout=300, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()          # raises CellExecutionError on the first cell that fails
    # stored without outputs: the repository keeps the sources, CI makes the outputs
    stored = nbformat.read(path, as_version=4)
    assert all(not c.get("outputs") for c in stored.cells if c.cell_type == "code")
