"""The xarray backend ``engine="ballast"``: a run file, complete frames only.

Registered as an entry point (``pyproject.toml``: ``[project.entry-points."xarray.backends"]
ballast = "analysis.backend:BallastBackend"``), so after installation

>>> import xarray as xr
>>> ds = xr.open_dataset("run.h5", engine="ballast")                     # doctest: +SKIP
>>> h = xr.open_dataset("run.h5", engine="ballast", group="history")      # doctest: +SKIP
>>> run = xr.open_datatree("run.h5", engine="ballast")                   # doctest: +SKIP

Without installation, pass the class:

>>> from analysis.backend import BallastBackend
>>> ds = xr.open_dataset("run.h5", engine=BallastBackend)
>>> ds.sizes["sphere"], ds.sizes["frame"]
(8, 11)
>>> sorted(xr.open_datatree("run.h5", engine=BallastBackend).children)
['contacts', 'events', 'history']

Only xarray's public backend API (`xarray.backends.BackendEntrypoint`) is used here; the
Datasets come from `analysis.io` (coordinates ``wall``, ``xyz``, ``time`` as described in
`analysis.io.open_group` and `analysis.io.open_run`).
"""
from __future__ import annotations

import os
from collections.abc import Iterable
from typing import Any

import xarray as xr
from xarray.backends import BackendEntrypoint

from ballast.runfile import SCHEMA, RunFileError, as_str, open_h5, superblock

from .io import GROUPS, open_group, open_run


def _path(filename_or_obj: Any) -> str:
    if not isinstance(filename_or_obj, (str, os.PathLike)):
        raise TypeError("the ballast engine reads run files by path, got "
                        f"{type(filename_or_obj).__name__}")
    return os.fspath(filename_or_obj)


class BallastBackend(BackendEntrypoint):
    """SWMR-safe reader of BallastDEM run files (schema ``ballastdem-run``).

    ``open_dataset`` reads one group (``group=None`` or ``"/"``: the frames; ``"contacts"``,
    ``"history"``, ``"events"``), ``open_datatree`` the whole run (as `analysis.open_run`),
    ``open_groups_as_dict`` the groups as Datasets by path. All lazy: only ``time``,
    ``step`` and the wall names are read on opening. ``complete=False`` also keeps the frames
    (samples, events) a live writer has not finished.
    """

    description = "BallastDEM run files (schema ballastdem-run), SWMR read, complete frames"
    url = "https://github.com/ballastdem/ballastdem/blob/main/docs/run-file.md"
    open_dataset_parameters = ("filename_or_obj", "drop_variables", "group", "complete")
    supports_groups = True

    def open_dataset(self, filename_or_obj: Any, *,  # type: ignore[override]
                     drop_variables: str | Iterable[str] | None = None,
                     group: str | None = None, complete: bool = True) -> xr.Dataset:
        """One group of the run file as a lazy Dataset (`analysis.io.open_group`)."""
        ds = open_group(_path(filename_or_obj), group, complete=complete)
        return ds.drop_vars(_names(drop_variables), errors="ignore")

    def open_datatree(self, filename_or_obj: Any, *,  # type: ignore[override]
                      drop_variables: str | Iterable[str] | None = None,
                      group: str | None = None, complete: bool = True,
                      **kwargs: Any) -> xr.DataTree:
        """The whole run (frames, ``contacts``, ``history``, ``events``) as a lazy DataTree
        (`analysis.io.open_run`); with ``group``, the subtree at that group."""
        tree = open_run(_path(filename_or_obj), complete=complete)
        drop = _names(drop_variables)
        if drop:
            tree = tree.map_over_datasets(lambda d: d.drop_vars(drop, errors="ignore"))
        if group not in (None, "", "/"):
            node = tree[str(group).strip("/")]
            if not isinstance(node, xr.DataTree):
                raise KeyError(f"run file '{filename_or_obj}' has no group {group!r} "
                               f"(groups: {', '.join(GROUPS)})")
            tree = node
        return tree

    def open_groups_as_dict(self, filename_or_obj: Any, *,  # type: ignore[override]
                            drop_variables: str | Iterable[str] | None = None,
                            complete: bool = True, **kwargs: Any) -> dict[str, xr.Dataset]:
        """Each group as a lazy Dataset, by path: ``"/"`` (frames), ``"/contacts"``,
        ``"/history"``, ``"/events"``."""
        tree = self.open_datatree(filename_or_obj, drop_variables=drop_variables,
                                  complete=complete)
        return {"/": tree.to_dataset(inherit=False),
                **{f"/{g}": tree.children[g].to_dataset(inherit=False) for g in GROUPS}}

    def guess_can_open(self, filename_or_obj: Any) -> bool:
        """True for a BallastDEM run file whatever its name: an HDF5 file whose root attribute
        ``schema`` is ``ballastdem-run`` (read from the header and the root's attributes only,
        no data); False for anything else, a plain HDF5 file named ``run.h5`` included."""
        if not isinstance(filename_or_obj, (str, os.PathLike)):
            return False
        path = os.fspath(filename_or_obj)
        try:
            if not os.path.isfile(path) or superblock(path) is None:
                return False
            with open_h5(path) as f:
                return as_str(f.attrs.get("schema", "")) == SCHEMA
        except (OSError, RunFileError):
            return False


def _names(drop_variables: str | Iterable[str] | None) -> list[str]:
    if drop_variables is None:
        return []
    if isinstance(drop_variables, str):
        return [drop_variables]
    return list(drop_variables)
