"""Opening run files (schema ``ballastdem-run`` v1, ``docs/run-file.md``) as xarray objects.

Nothing here imports the solver: the file is read by its schema with h5py, h5netcdf and
xarray, so a run written by another process, one still being written, or one left by a
crashed writer opens the same way. Every open goes through `ballast.runfile.open_h5`'s checks
(file type, truncation, schema version, damaged metadata) and uses HDF5's SWMR read mode
(``swmr=True``), which works on all three; a frame (history sample, event) whose ``time`` is still NaN is one
the writer had begun but not finished, and is left out together with the contacts after the
last complete frame.

>>> import analysis
>>> run = analysis.open_run("run.h5")              # doctest: +SKIP
>>> run["position"].isel(frame=-1)                 # lazy until .values  # doctest: +SKIP
>>> analysis.frame_contacts(run, -1).to_dataframe()  # doctest: +SKIP
"""
from __future__ import annotations

import functools
import os
import re
import tomllib

from typing import TYPE_CHECKING, overload

import numpy as np

if TYPE_CHECKING:    # xarray loads on first open, so `ballast` starts without it
    from typing import Any, TypeAlias

    import pandas as pd
    import xarray as xr

    #: what every analysis function takes as ``run``: a run-file path, the DataTree of
    #: `open_run`, or a Dataset/DataArray opened from a run file
    Run: TypeAlias = "str | os.PathLike[str] | xr.DataTree | xr.Dataset | xr.DataArray"

# CYCLIC_TEST, CRUSHING_TEST, TRIAXIAL_TEST: the root attributes (JSON) in which a scene's test
# driver describes its test (the schema owns their names and keys, ballast.runfile.TEST_ATTRIBUTES)
from ballast.runfile import (CRUSHING_TEST, CYCLIC_TEST, READ_KWARGS,  # noqa: F401
                             SCHEMA, SCHEMA_VERSIONS, TRIAXIAL_TEST, RunFileError,
                             check_not_truncated, complete_count, h5_file, open_h5,
                             read_counts, superblock)
from ballast.runfile import as_scalar as _scalar, as_str as _str  # noqa: F401

#: the groups `open_run` puts in its DataTree (the checkpoint is for restarts, not analysis)
GROUPS = ("contacts", "history", "events")


def _open_xr(path, group, limits):
    """One group as a Dataset, every variable cut to ``limits`` (`read_counts`): the writer
    resizes the variables along an unlimited dimension one by one, so they may differ."""
    from . import h5view
    try:
        return h5view.open_dataset(path, group, READ_KWARGS, limits)
    except (OSError, KeyError, RuntimeError) as exc:
        raise RunFileError(f"cannot read group '{group or '/'}' of run file '{path}': "
                           f"{exc}") from None


def release(path: str | os.PathLike) -> None:
    """Close this process's cached HDF5 handles of a run file (`analysis.h5view.release`).

    HDF5 shares one handle (and its metadata cache) among all opens of a file in a process,
    so while an earlier open is alive a new one would see the file as it was then. The
    handles are xarray file managers that reopen the file on the next read, so closing them
    is safe for trees still in use. `open_run` and `open_group` call this first, so each
    sees the file as it is now.
    """
    from . import h5view
    h5view.release(os.fspath(path))


def open_group(path: str | os.PathLike, group: str | None = None, complete: bool = True,
               _limits_: dict | None = None, _index_time_: bool = True) -> xr.Dataset:
    """One group of a run file as a lazy `xarray.Dataset` (SWMR read).

    ``group``: None or "/" (frames), "contacts", "history" or "events". With ``complete``
    only finished frames (samples, events) are kept (`ballast.runfile.complete_counts`);
    without, every entry that all variables along its dimension already have. Each call sees
    the file as it is now: reopen to follow a run being written.

    Coordinates: ``xyz`` (``"x", "y", "z"``), ``wall`` (the wall names), and ``time`` [s] as
    an indexed coordinate along ``frame`` (root) or ``sample`` (history), ``step`` beside it:
    the dimensions keep their names, so ``ds.isel(frame=-1)`` and
    ``ds.sel(time=0.1, method="nearest")`` both work.

    >>> h = open_group("run.h5", "history")                           # doctest: +SKIP
    >>> h.wall_force.sel(wall="sleeper", xyz="z").sel(time=0.1, method="nearest")  # doctest: +SKIP
    """
    from . import accessor  # noqa: F401  (registers the .ballast accessor)
    path = os.fspath(path)
    if _limits_ is None:
        release(path)
    lim = read_counts(path, complete) if _limits_ is None else _limits_
    grp = None if group in (None, "/") else str(group).strip("/")
    ds = _label(_open_xr(path, grp, lim), path, _index_time_)
    ds.encoding["source"] = path
    return ds


#: the labels of the ``xyz`` dimension (components of every vector variable)
XYZ = ("x", "y", "z")


def _root_wall_names(path: str) -> list[str] | None:
    """The ``wall_name`` variable of the file's root (a handful of strings), or None."""
    try:
        with h5_file(path) as f:
            if "wall_name" not in f:
                return None
            return [_str(w) for w in f["wall_name"][()]]
    except (OSError, KeyError):
        return None


def _label(ds: xr.Dataset, path: str, index_time: bool = True) -> xr.Dataset:
    """Name the dimensions that have names or values (the xarray-native view of the file).

    * ``xyz``: coordinate ``["x", "y", "z"]`` in every group that has the dimension;
    * ``wall``: coordinate of the wall names (root variable ``wall_name``, kept as is), so
      ``ds.wall_force.sel(wall="sleeper")`` works in the root and in ``history``;
    * ``time`` [s]: an *indexed* coordinate along ``frame`` (root) and ``sample``
      (``history``), with ``step`` a plain coordinate beside it. The dimensions keep their
      names ``frame`` and ``sample`` (so ``.isel(frame=k)`` and ``sizes["sample"]`` work as
      before) and ``.sel(time=t, method="nearest")`` selects by time.

    Only ``time`` and ``wall_name`` are read for this (a few numbers per frame or sample).
    """
    if "xyz" in ds.dims and "xyz" not in ds.coords:
        ds = ds.assign_coords(xyz=("xyz", list(XYZ)))
    if "wall" in ds.dims and "wall" not in ds.coords:
        names = ([_str(w) for w in ds["wall_name"].values] if "wall_name" in ds.variables
                 else _root_wall_names(path))
        if names is not None and len(names) == ds.sizes["wall"]:
            ds = ds.assign_coords(wall=("wall", names, {"long_name": "wall name"}))
    for dim in ("frame", "sample") if index_time else ():
        if ("time" in ds.coords and ds["time"].dims == (dim,) and "time" not in ds.indexes):
            ds = ds.set_xindex("time")
    return ds


def open_run(path: str | os.PathLike, complete: bool = True) -> xr.DataTree:
    """The run as an `xarray.DataTree`: root = frames, children ``contacts``, ``history``,
    ``events``; lazy (no frame data is read until used) and safe on a file being written or
    left by a crashed writer.

    Root dims ``frame, sphere, body, bond, wall, xyz, quat`` with ``time`` [s] and ``step``
    as coordinates along ``frame``; coordinates ``wall`` (names) and ``xyz`` (inherited by
    the children).

    In the ``history`` node ``time`` [s] is the *dimension* (and its index), with ``step``
    and ``sample`` (the sample number) as coordinates along it, so the node itself selects
    by time: ``run["history"].sel(time=t, method="nearest")`` (`xarray.DataTree.sel` selects
    along dimensions only) and ``run["history"].isel(time=-1)``. `open_group`'s history
    Dataset and `group` keep the file's dimension ``sample`` with ``time`` as its index
    (``.sel(time=...)`` works there too). In the root ``time`` is a plain coordinate along
    ``frame``: a DataTree's children inherit the root's indexes, and the frames' times are
    not the samples'. The frames alone by time: ``frames(run).sel(time=t, method="nearest")``
    or `open_group`. The root attributes are the file's, plus ``source`` (the path), which
    lets every function here reopen the file if it needs another group.

    >>> run = open_run("run.h5")                                   # doctest: +SKIP
    >>> run["history"]["wall_displacement"].sel(xyz="z")           # doctest: +SKIP
    >>> run["history"].sel(time=0.1, method="nearest")             # doctest: +SKIP
    """
    import xarray as xr
    from . import accessor  # noqa: F401  (registers the .ballast accessor)
    path = os.fspath(path)
    release(path)
    # one count for every group, so the frames of the root and of contacts agree
    lim = read_counts(path, complete)
    parts = {"/": open_group(path, None, complete, lim, _index_time_=False)}
    for g in GROUPS:
        parts[g] = open_group(path, g, complete, lim)
    parts["history"] = _along_time(parts["history"])
    tree = xr.DataTree.from_dict(parts)
    tree.attrs = dict(parts["/"].attrs)
    tree.attrs["source"] = path
    return tree


def source_of(obj: Run) -> str | None:
    """The run-file path behind a DataTree, Dataset or DataArray from this package, or None."""
    import xarray as xr
    if isinstance(obj, (str, os.PathLike)):
        return os.fspath(obj)
    if isinstance(obj, xr.DataTree):
        return obj.root.attrs.get("source")
    enc = getattr(obj, "encoding", {}) or {}
    if "source" in enc:
        return enc["source"]
    return getattr(obj, "attrs", {}).get("source")


def as_run(run: Run) -> xr.DataTree:
    """A DataTree for a path, a DataTree (returned as is), or a Dataset/DataArray opened from
    a run file (its file is opened again as a whole run)."""
    import xarray as xr
    if isinstance(run, xr.DataTree):
        return run.root
    if isinstance(run, (str, os.PathLike)):
        return open_run(run)
    src = source_of(run)
    if src is None:
        raise TypeError(f"expected a run-file path or a DataTree from analysis.open_run, got "
                        f"{type(run).__name__} with no source file")
    return open_run(src)


def frames(run: Run) -> xr.Dataset:
    """The root (frames) Dataset of a run, with ``time`` [s] as index along ``frame``."""
    ds = as_run(run).to_dataset(inherit=False)
    return ds.set_xindex("time") if "time" in ds.coords and "time" not in ds.indexes else ds


#: attributes of the ``time`` index of every per-frame and per-sample result, so a plot labels
#: its axis "time [s]"
TIME_ATTRS = {"units": "s", "long_name": "time"}
_NUMBER = {"frame": "frame number", "sample": "history sample number"}


@overload
def along_time(obj: xr.DataArray, dim: str) -> xr.DataArray: ...


@overload
def along_time(obj: xr.Dataset, dim: str) -> xr.Dataset: ...


def along_time(obj, dim):
    """A result along ``dim`` (``"frame"`` or ``"sample"``, with a ``time`` coordinate) indexed
    by time: the dimension is ``time`` [s], so ``.plot()`` puts time [s] on the x axis and
    ``.sel(time=t, method="nearest")`` selects by time; ``step`` and ``dim`` (the frame or
    sample number, kept where the result has it, else 0, 1, ...) are coordinates along it,
    ``dim`` indexed too, so ``.sel(frame=k)`` picks frame k and ``.isel(time=-1)`` the last.

    The one form of every per-frame and per-sample result of this package (`packing`,
    `settlement`, `crushing`, `triaxial`, `breakage`).
    """
    import numpy as np
    if dim not in obj.dims or "time" not in obj.coords or obj["time"].dims != (dim,):
        return obj
    if "time" in obj.indexes:
        obj = obj.drop_indexes("time")
    num = (obj[dim].values if dim in obj.coords else np.arange(obj.sizes[dim]))
    obj = obj.drop_indexes(dim) if dim in obj.indexes else obj
    obj = obj.assign_coords({dim: (dim, num, {"long_name": _NUMBER.get(dim, dim)}),
                             "time": (dim, obj["time"].values, dict(TIME_ATTRS))})
    return obj.swap_dims({dim: "time"}).set_xindex(dim)


def _along_time(h: xr.Dataset) -> xr.Dataset:
    """The history Dataset of `open_group` (dimension ``sample``, ``time`` its index) with
    ``time`` as the dimension instead, and ``sample`` (the sample number) a coordinate: the
    view of the history node of `open_run`."""
    import numpy as np
    if "sample" not in h.dims:
        return h
    h = h.drop_indexes("time") if "time" in h.indexes else h
    h = h.assign_coords(sample=("sample", np.arange(h.sizes["sample"]),
                                {"long_name": "history sample number"}))
    return h.swap_dims(sample="time")


def _along_sample(h: xr.Dataset) -> xr.Dataset:
    """The inverse of `_along_time`: `open_group`'s history view (``sample`` dimension)."""
    if "time" not in h.dims or "sample" not in h.coords:
        return h
    return h.swap_dims(time="sample").drop_vars("sample").set_xindex("time")


def group(run: Run, name: str) -> xr.Dataset:
    """One child group (``contacts``, ``history``, ``events``) of a run as a Dataset, as
    `open_group` gives it (``history`` along ``sample``, with ``time`` as its index)."""
    ds = as_run(run).children[name].to_dataset(inherit=False)
    return _along_sample(ds) if name == "history" else ds


def n_samples(run: Run) -> int:
    """The number of (complete) history samples of a run."""
    return group(run, "history").sizes.get("sample", 0)


def n_frames(run: Run) -> int:
    return as_run(run).sizes["frame"] if "frame" in as_run(run).dims else 0


def _frame_index(run, frame):
    n = n_frames(run)
    k = int(frame)
    if k < 0:
        k += n
    if not 0 <= k < n:
        raise IndexError(f"frame {frame} out of range: the run has {n} complete frames")
    return k


def frame_contacts(run: Run, frame: int) -> xr.Dataset:
    """The contacts of one frame as a Dataset along ``contact`` (``i``, ``j``, ``point``,
    ``normal_force``, ``tangential_force``, ``bonded``), with the frame's ``time`` [s] and
    ``step`` as attributes. ``j < 0`` is wall ``-(j + 1)``. ``frame`` may be negative."""
    tree = as_run(run)
    k = _frame_index(tree, frame)
    c = tree.children["contacts"].to_dataset(inherit=False)
    s = int(c["frame_start"][k])
    m = int(c["frame_count"][k])
    out = c.drop_dims("frame").isel(contact=slice(s, s + m)).load()
    out = out.assign_coords(xyz=["x", "y", "z"])
    out.attrs = {"frame": k, "time": float(tree["time"][k]), "step": int(tree["step"][k]),
                 "recorded": int(_scalar(c.attrs.get("recorded", 1))),
                 "units_note": "forces on sphere i [N], points [m]"}
    return out


def contacts_dataframe(run: Run, frames: Any = None) -> pd.DataFrame:
    """Contacts of the given frames (default all) as a `pandas.DataFrame`, one row per contact:
    ``frame, time [s], step, i, j, px, py, pz [m], fnx, fny, fnz [N], ftx, fty, ftz [N], fn [N]
    (normal force magnitude), ft [N], bonded, wall`` (wall index or -1)."""
    import pandas as pd
    tree = as_run(run)
    n = n_frames(tree)
    ks = range(n) if frames is None else [_frame_index(tree, k) for k in np.atleast_1d(frames)]
    parts = [_contact_table(frame_contacts(tree, k)) for k in ks]
    if not parts:
        return _contact_table(None)
    return pd.concat(parts, ignore_index=True)


def _contact_table(c):
    import pandas as pd
    cols = ["frame", "time", "step", "i", "j", "px", "py", "pz", "fnx", "fny", "fnz", "ftx",
            "fty", "ftz", "fn", "ft", "bonded", "wall"]
    if c is None or c.sizes["contact"] == 0:
        return pd.DataFrame({k: pd.Series(dtype=float if k[0] in "pft" and k != "frame"
                                          else np.int64) for k in cols})
    m = c.sizes["contact"]
    p, fn, ft = c["point"].values, c["normal_force"].values, c["tangential_force"].values
    j = c["j"].values
    return pd.DataFrame({
        "frame": np.full(m, c.attrs["frame"], np.int64),
        "time": np.full(m, c.attrs["time"]), "step": np.full(m, c.attrs["step"], np.int64),
        "i": c["i"].values, "j": j,
        "px": p[:, 0], "py": p[:, 1], "pz": p[:, 2],
        "fnx": fn[:, 0], "fny": fn[:, 1], "fnz": fn[:, 2],
        "ftx": ft[:, 0], "fty": ft[:, 1], "ftz": ft[:, 2],
        "fn": np.linalg.norm(fn, axis=1), "ft": np.linalg.norm(ft, axis=1),
        "bonded": c["bonded"].values.astype(np.int8),
        "wall": np.where(j < 0, -j - 1, -1).astype(np.int64)})


# --------------------------------------------------------------------------- scene, walls
# a table header at the start of a line (Scene.to_toml writes them so; array elements are
# indented and end with a comma)
_HEADER = re.compile(r"^\[\[?[ \t]*([A-Za-z0-9_.\"' -]+?)[ \t]*\]\]?[ \t]*(#.*)?$",
                     re.MULTILINE)


@functools.lru_cache(maxsize=16)
def _parse_scene(text, spheres):
    if not spheres:
        # the sphere tables of a large bed are most of the text and nothing here needs them:
        # drop every [[spheres]] table (it runs to the next table header) before parsing
        parts, pos, skipping = [], 0, False
        for m in _HEADER.finditer(text):
            if not skipping:
                parts.append(text[pos:m.start()])
            skipping = m.group(1).strip() == "spheres"
            pos = m.start()
        if not skipping:
            parts.append(text[pos:])
        text = "".join(parts)
    return tomllib.loads(text)


def scene(run: Run, spheres: bool = False) -> dict:
    """The scene stored in the run (root attribute ``scene``) as a dict (parsed TOML); the
    ``[[spheres]]`` tables are left out unless ``spheres=True`` (the file's ``radius``,
    ``material_of`` and frames hold the same data)."""
    text = as_run(run).attrs.get("scene", "")
    try:
        return _parse_scene(_str(text), bool(spheres)) if text else {}
    except tomllib.TOMLDecodeError as exc:
        raise RunFileError(f"the 'scene' attribute of run file '{source_of(run)}' is not "
                           f"valid TOML: {exc}") from None




def stored_test(run: Run, name: str = CYCLIC_TEST) -> dict | None:
    """The test description a scene stored in the run file's root attribute ``name`` (JSON:
    ``cyclic_test`` of the cyclic box, ``crushing_test`` of the crushing test) as a dict, or
    None when the run has no such attribute."""
    text = as_run(run).attrs.get(name)
    if text is None:
        return None
    import json
    try:
        return json.loads(_str(text))
    except ValueError as exc:
        raise RunFileError(f"the {name!r} attribute of run file '{source_of(run)}' is not "
                           f"valid JSON: {exc}") from None


def wall_names(run: Run) -> list[str]:
    tree = as_run(run)
    if "wall_name" not in tree:
        return []
    return [_str(w) for w in tree.dataset["wall_name"].values]


def wall_index(run: Run, wall: str | int) -> int:
    """Index of a wall given by name or index; a clear error naming the walls otherwise."""
    names = wall_names(run)
    if isinstance(wall, (int, np.integer)):
        if not -len(names) <= int(wall) < len(names):
            raise KeyError(f"wall {wall} out of range: the run has {len(names)} walls")
        return int(wall) % len(names)
    if wall not in names:
        raise KeyError(f"no wall named {wall!r} in the run (walls: {', '.join(names) or 'none'})")
    return names.index(wall)


def material_densities(run: Run) -> np.ndarray | None:
    """Density [kg/m^3] of each material index (order of the scene's materials), or None."""
    mats = scene(run).get("materials", {})
    if not mats:
        return None
    return np.array([float(m.get("density", np.nan)) for m in mats.values()])
