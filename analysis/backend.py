"""The xarray backend ``engine="ballast"``: one group of a run file, complete frames only.

Registered as an entry point (``pyproject.toml``: ``[project.entry-points."xarray.backends"]
ballast = "analysis.backend:BallastBackend"``), so after installation

>>> import xarray as xr
>>> ds = xr.open_dataset("run.h5", engine="ballast")                     # doctest: +SKIP
>>> h = xr.open_dataset("run.h5", engine="ballast", group="history")      # doctest: +SKIP

Without installation, pass the class:

>>> from analysis.backend import BallastBackend
>>> ds = xr.open_dataset("run.h5", engine=BallastBackend)
>>> ds.sizes["sphere"], ds.sizes["frame"]
(8, 11)
"""
from __future__ import annotations

import os

from xarray.backends import BackendEntrypoint

from .io import open_group, open_h5


class BallastBackend(BackendEntrypoint):
    """SWMR-safe reader of BallastDEM run files (schema ``ballastdem-run``)."""

    description = "BallastDEM run files (schema ballastdem-run), SWMR read, complete frames"
    url = "https://github.com/ballastdem/ballastdem/blob/main/docs/run-file.md"
    open_dataset_parameters = ("filename_or_obj", "drop_variables", "group", "complete")

    def open_dataset(self, filename_or_obj, *, drop_variables=None, group=None, complete=True):
        ds = open_group(filename_or_obj, group, complete=complete)
        return ds.drop_vars(drop_variables or [], errors="ignore")

    def guess_can_open(self, filename_or_obj):
        if not isinstance(filename_or_obj, (str, os.PathLike)):
            return False
        try:
            open_h5(filename_or_obj).close()
            return True
        except Exception:
            return False
