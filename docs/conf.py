"""Sphinx configuration of the BallastDEM documentation.

Build (warnings are errors, as in CI: tests/test_docs_build.py)::

    sphinx-build -W -j 1 -b html docs docs/_build/html

The pages are Markdown (MyST); the API reference is generated from the docstrings by autodoc
(numpy style through napoleon). Notebooks in ``tutorials/`` are not executed here:
tests/test_notebooks.py runs them.
"""
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
# document the source tree next to this folder, not another installed copy
sys.path.insert(0, ROOT)

from ballast._version import __version__ as release  # noqa: E402

project = "BallastDEM"
author = "BallastDEM developers"
copyright = "2026, BallastDEM developers"
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "**/.ipynb_checkpoints", "make_display_stills.py"]

# `name` in docstrings refers to a Python object (the package writes its docstrings so)
default_role = "py:obj"
myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3

autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
autodoc_typehints = "description"
# autodoc imports the modules, the solver's with the compiled core: build it first
# (pip install -e . does)
autosummary_generate = False
napoleon_numpy_docstring = True
napoleon_google_docstring = False
napoleon_use_rtype = False

html_theme = "alabaster"
html_title = f"BallastDEM {release}"
html_static_path = []
html_theme_options = {"description": "Discrete element simulation and analysis of railway "
                                     "ballast beds", "page_width": "1100px"}


# --------------------------------------------------------------------------- the gallery
GALLERY_MARK = "<!-- the stills: filled in from docs/make_display_stills.py STILLS by conf.py -->"


def _gallery_stills():
    """MyST figures of the stills, from the one list that makes them (STILLS)."""
    import importlib.util
    spec = importlib.util.spec_from_file_location(
        "make_display_stills", os.path.join(HERE, "make_display_stills.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)      # defines STILLS; draws nothing (main() is not run)
    out = ["## Stills", ""]
    for name, number, _section, _data, _opts, caption in mod.STILLS:
        out += [f":::{{figure}} display/{name}", ":width: 400px", "",
                f"{caption} (option {number})", ":::", ""]
    return "\n".join(out)


def _fill_gallery(app, docname, source):
    if docname == "gallery":
        source[0] = source[0].replace(GALLERY_MARK, _gallery_stills())


def setup(app):
    app.connect("source-read", _fill_gallery)
