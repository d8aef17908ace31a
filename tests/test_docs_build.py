"""The documentation site (issue 18 part 5): ``sphinx-build -W`` (every warning an error:
a broken docstring, a missing page, an unreadable image or download fails) builds the HTML
site of docs/ with the guides, the tutorials, the gallery of display options and the API
reference generated from the docstrings. sphinx and myst-parser are in the ``test`` extra,
so CI has them; the build runs in one process (``-j 1``) and executes no notebook (about
15 s on 2 cores; tests/test_notebooks.py runs the notebooks)."""
import pathlib
import re
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_sphinx_builds_with_warnings_as_errors(tmp_path):
    out = tmp_path / "html"
    r = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-j", "1", "-q",
                        "-b", "html", "-d", str(tmp_path / "doctrees"), str(ROOT / "docs"),
                        str(out)], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert r.returncode == 0, r.stdout[-5000:] + r.stderr[-5000:]
    # every guide of docs/ is a page of the site
    for md in (ROOT / "docs").glob("*.md"):
        assert (out / f"{md.stem}.html").is_file(), md.name
    # the API reference holds the public names, with their docstrings
    api_b = (out / "api" / "ballast.html").read_text()
    api_a = (out / "api" / "analysis.html").read_text()
    for name in ("ballast.Scene", "ballast.Simulation", "ballast.RunWriter"):
        assert f'id="{name}"' in api_b, name
    for name in ("analysis.io.open_run", "analysis.settlement.cycles", "analysis.reporting.report",
                 "analysis.accessor.DatasetAccessor"):
        assert f'id="{name}"' in api_a, name
    # the gallery shows every picture of docs/display, each with a caption
    gallery = (out / "gallery.html").read_text()
    for img in (ROOT / "docs" / "display").iterdir():
        assert f"_images/{img.name}" in gallery, img.name
    assert gallery.count("<figcaption>") == len(list((ROOT / "docs" / "display").iterdir()))
    # the tutorials are downloadable from their page
    tut = (out / "tutorials" / "index.html").read_text()
    for nb in (ROOT / "docs" / "tutorials").glob("*.ipynb"):
        assert re.search(rf'href="[^"]*{re.escape(nb.name)}"', tut), nb.name
