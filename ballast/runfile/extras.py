"""The optional parts of the package and what they need (pip extras), in one place.

``pip install ballastdem`` installs what ``ballast run`` and the xarray view of run files
need; the rest comes with an extra: ``[render]`` (pictures and movies: pyvista, VTK,
imageio, imageio-ffmpeg, matplotlib's colour maps), ``[report]`` (the PDF report and
figures: matplotlib), ``[export]`` (Parquet: pyarrow), ``[sweep]`` (parameter studies on
Dask distributed, with their summary figure), ``[all]`` (all of them). Every import of one
of those modules goes through `require`, so a missing one says which extra to install
instead of a bare ``ModuleNotFoundError``.

A leaf module like `ballast.errors`: stdlib only, it imports nothing of ours, so the
solver and `analysis` may both use it (docs/architecture.md).

>>> from ballast.runfile.extras import require
>>> require("report", "matplotlib").__name__
'matplotlib'
"""
from __future__ import annotations

import importlib
from types import ModuleType

#: extra -> the distributions it installs (pyproject.toml's optional-dependencies without
#: the version bounds; tests/test_extras.py checks that the two agree)
EXTRAS: dict[str, tuple[str, ...]] = {
    "render": ("pyvista", "vtk", "imageio", "imageio-ffmpeg", "matplotlib"),
    "report": ("matplotlib",),
    "export": ("pyarrow",),
    "sweep": ("dask[distributed]", "matplotlib"),
}

#: what each extra is for, for the message
PURPOSE = {"render": "pictures and movies of a run",
           "report": "the PDF report and its figures",
           "export": "Parquet export",
           "sweep": "parameter studies (ballast sweep)"}


class MissingExtraError(ImportError):
    """A module of an optional extra is not installed; the message names the extra."""


def install_hint(extra: str) -> str:
    """The command that installs ``extra`` (from PyPI, and in a source checkout)."""
    return f"pip install 'ballastdem[{extra}]' (in a source checkout: pip install -e '.[{extra}]')"


def require(extra: str, module: str) -> ModuleType:
    """Import ``module`` (a dotted name) that the extra ``extra`` installs, or raise
    `MissingExtraError` naming the extra and the command that installs it."""
    if extra not in EXTRAS:
        raise ValueError(f"unknown extra {extra!r}; extras: {', '.join(EXTRAS)}")
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingExtraError(
            f"{PURPOSE[extra]} needs the Python module '{module}', which cannot be imported "
            f"here ({exc}); it is part of the extra [{extra}]: {install_hint(extra)}") from exc
