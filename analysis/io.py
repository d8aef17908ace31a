"""Opening run files (schema ``ballastdem-run`` v1, ``docs/run-file.md``) as xarray objects.

Nothing here imports the solver: the file is read by its schema with h5py, h5netcdf and
xarray, so a run written by another process, one still being written, or one left by a
crashed writer opens the same way. Every open uses HDF5's SWMR read mode (``swmr=True``),
which works on all three; a frame (history sample, event) whose ``time`` is still NaN is one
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
import time as _time
import tomllib

import numpy as np

SCHEMA = "ballastdem-run"
#: schema versions this reader understands
SCHEMA_VERSIONS = (1,)
#: h5py / xarray ``driver_kwds`` for every read (SWMR read mode)
READ_KWARGS = {"swmr": True, "libver": "latest"}
#: the groups `open_run` puts in its DataTree (the checkpoint is for restarts, not analysis)
GROUPS = ("contacts", "history", "events")


class RunFileError(OSError):
    """A file that is missing, truncated, not HDF5, or not a ``ballastdem-run`` run file."""


# ------------------------------------------------------------------------------ low level
def _str(v):
    if isinstance(v, np.ndarray) and v.size == 1:
        v = v.reshape(-1)[0]
    if isinstance(v, np.generic):
        v = v.item()
    return v.decode() if isinstance(v, bytes) else str(v)


def _scalar(v):
    if isinstance(v, np.ndarray) and v.size == 1:
        return v.reshape(-1)[0].item()
    if isinstance(v, np.generic):
        return v.item()
    return v


def superblock(path):
    """The first 48 bytes of the HDF5 superblock of a file, from its signature on (the
    signature may follow a user block of 512, 1024 ... 8192 bytes), with the offset where it
    starts: ``(offset, head)``; None if the file has no HDF5 signature there."""
    sig = b"\x89HDF\r\n\x1a\n"
    with open(path, "rb") as fh:
        for offset in (0, 512, 1024, 2048, 4096, 8192):     # after a possible user block
            fh.seek(offset)
            head = fh.read(48)
            if head[:8] == sig:
                return offset, head
    return None


def _check_not_truncated(path):
    """Refuse a file shorter than the end-of-file address in its superblock.

    A truncated file can still open, and then every metadata read of an SWMR reader fails its
    checksum and is retried with growing sleeps for minutes; the superblock (version 2 or 3,
    the layout of run files) states where the file ends, so compare that with the size.
    """
    size = os.path.getsize(path)
    found = superblock(path)
    if found is None:
        return
    offset, head = found
    if len(head) < 36 or head[8] < 2 or head[9] != 8:
        return          # another superblock layout: let HDF5 judge
    eof = int.from_bytes(head[28:36], "little")
    if offset + eof > size:
        raise RunFileError(f"cannot open run file '{path}': truncated ({size} bytes, "
                           f"the superblock says {offset + eof})")


def open_h5(path):
    """The run file as a read-only ``h5py.File`` in SWMR read mode, after checking the schema.

    Raises `RunFileError` naming the path for a missing, truncated or foreign file, and for a
    ``schema_version`` this reader does not know.
    """
    import h5py
    path = os.fspath(path)
    if not os.path.exists(path):
        raise RunFileError(f"run file '{path}' does not exist")
    if os.path.isdir(path):
        raise RunFileError(f"run file '{path}' is a directory")
    _check_not_truncated(path)
    try:
        f = h5py.File(path, "r", **READ_KWARGS)
    except OSError as exc:
        size = os.path.getsize(path)
        raise RunFileError(f"cannot open run file '{path}' ({size} bytes): not an HDF5 file, "
                           f"or truncated ({exc})") from None
    try:
        if "schema" not in f.attrs:
            raise RunFileError(f"'{path}' is not a {SCHEMA} run file: HDF5 without a "
                               "'schema' root attribute")
        schema = _str(f.attrs["schema"])
        if schema != SCHEMA:
            raise RunFileError(f"'{path}' is not a {SCHEMA} run file (schema '{schema}')")
        version = int(_scalar(f.attrs.get("schema_version", -1)))
        if version not in SCHEMA_VERSIONS:
            raise RunFileError(f"'{path}' has {SCHEMA} schema_version {version}; this reader "
                               f"knows {', '.join(map(str, SCHEMA_VERSIONS))}")
        missing = [k for k in ("time", "step", "position", "radius", "contacts", "history",
                               "events") if k not in f]
        if missing:
            raise RunFileError(f"'{path}' is a damaged {SCHEMA} file: missing "
                               f"{', '.join(missing)}")
    except RunFileError:
        f.close()
        raise
    except Exception as exc:       # HDF5 metadata cut off or overwritten
        f.close()
        raise RunFileError(f"cannot read run file '{path}' ({os.path.getsize(path)} bytes): "
                           f"truncated or damaged ({type(exc).__name__}: {exc})") from None
    return f


def complete_count(time_values):
    """Number of leading entries whose ``time`` is written (finite): the complete ones."""
    t = np.asarray(time_values, dtype=float)
    bad = np.flatnonzero(~np.isfinite(t))
    return int(bad[0]) if bad.size else len(t)


def _open_xr(path, group):
    from . import h5view
    for attempt in range(50):
        try:
            return h5view.open_dataset(path, group, READ_KWARGS)
        except ValueError as exc:
            # a writer resizes the datasets along an unlimited dimension one by one: a reader
            # may catch them at different lengths between two flushes; look again
            if "conflicting sizes" not in str(exc) or attempt == 49:
                raise
            _time.sleep(0.01)
        except (OSError, KeyError, RuntimeError) as exc:
            raise RunFileError(f"cannot read group '{group or '/'}' of run file '{path}': "
                               f"{exc}") from None


def release(path):
    """Close this process's cached HDF5 handles of a run file.

    HDF5 shares one handle (and its metadata cache) among all opens of a file in a process,
    so while an earlier open is alive a new one would see the file as it was then. xarray
    keeps its files in an LRU cache and reopens an evicted file on demand, so closing them is
    safe for trees still in use. `open_run` and `open_group` call this first, so each sees
    the file as it is now.
    """
    try:
        from xarray.backends.file_manager import FILE_CACHE
    except ImportError:          # pragma: no cover - other xarray layouts
        return
    real = os.path.realpath(path)
    for key in list(FILE_CACHE.keys()):
        try:
            args = key[1]
            if not any(isinstance(a, str) and os.path.realpath(a) == real for a in args):
                continue
            f = FILE_CACHE.pop(key)
        except (TypeError, IndexError, KeyError):
            continue
        try:
            f.close()
        except Exception:        # already closed
            pass


def _limits(path):
    """Counts of complete frames, contacts, samples and events, read in one SWMR open."""
    with open_h5(path) as f:
        try:
            n = complete_count(f["time"][...])
            start = f["contacts/frame_start"][:n]
            count = f["contacts/frame_count"][:n]
            nc = int(start[-1] + count[-1]) if n else 0
            return {"frame": n, "contact": nc,
                    "sample": complete_count(f["history/time"][...]),
                    "event": complete_count(f["events/time"][...])}
        except (OSError, RuntimeError, KeyError, ValueError) as exc:
            raise RunFileError(f"cannot read run file '{path}': truncated or damaged "
                               f"({type(exc).__name__}: {exc})") from None


def open_group(path, group=None, complete=True, _limits_=None):
    """One group of a run file as a lazy `xarray.Dataset` (SWMR read).

    ``group``: None or "/" (frames), "contacts", "history" or "events". With ``complete``
    only finished frames (samples, events) are kept. Each call sees the file as it is now:
    reopen to follow a run being written.
    """
    from . import accessor  # noqa: F401  (registers the .ballast accessor)
    path = os.fspath(path)
    if _limits_ is None:
        release(path)
    lim = _limits(path) if _limits_ is None else _limits_
    grp = None if group in (None, "/") else str(group).strip("/")
    ds = _open_xr(path, grp)
    ds.encoding["source"] = path
    if not complete:
        return ds
    cut = {d: slice(0, lim[d]) for d in ("frame", "contact", "sample", "event")
           if d in ds.dims}
    return ds.isel(cut) if cut else ds


def open_run(path, complete=True):
    """The run as an `xarray.DataTree`: root = frames, children ``contacts``, ``history``,
    ``events``; lazy (no frame data is read until used) and safe on a file being written or
    left by a crashed writer.

    Root dims ``frame, sphere, body, bond, wall, xyz, quat`` with ``time`` and ``step`` as
    coordinates along ``frame``. The root attributes are the file's, plus ``source`` (the
    path), which lets every function here reopen the file if it needs another group.

    >>> run = open_run("run.h5")                                   # doctest: +SKIP
    >>> run["history"]["wall_displacement"].sel(xyz="z")           # doctest: +SKIP
    """
    import xarray as xr
    from . import accessor  # noqa: F401  (registers the .ballast accessor)
    path = os.fspath(path)
    release(path)
    lim = _limits(path)
    root = open_group(path, None, complete, lim)
    parts = {"/": root}
    for g in GROUPS:
        parts[g] = open_group(path, g, complete, lim)
    if complete:
        # the frames of contacts must match the root's (a frame may have finished between
        # the two opens)
        n = root.sizes["frame"]
        c = parts["contacts"]
        if c.sizes["frame"] != n:
            c = c.isel(frame=slice(0, n))
            end = int(c["frame_start"][-1] + c["frame_count"][-1]) if n else 0
            parts["contacts"] = c.isel(contact=slice(0, end))
    tree = xr.DataTree.from_dict(parts)
    tree.attrs = dict(root.attrs)
    tree.attrs["source"] = path
    return tree


def source_of(obj):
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


def as_run(run):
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


def frames(run):
    """The root (frames) Dataset of a run."""
    return as_run(run).to_dataset(inherit=False)


def group(run, name):
    """One child group (``contacts``, ``history``, ``events``) of a run as a Dataset."""
    return as_run(run)[name].to_dataset(inherit=False)


def n_frames(run):
    return as_run(run).sizes["frame"] if "frame" in as_run(run).dims else 0


def _frame_index(run, frame):
    n = n_frames(run)
    k = int(frame)
    if k < 0:
        k += n
    if not 0 <= k < n:
        raise IndexError(f"frame {frame} out of range: the run has {n} complete frames")
    return k


def frame_contacts(run, frame):
    """The contacts of one frame as a Dataset along ``contact`` (``i``, ``j``, ``point``,
    ``normal_force``, ``tangential_force``, ``bonded``), with the frame's ``time`` [s] and
    ``step`` as attributes. ``j < 0`` is wall ``-(j + 1)``. ``frame`` may be negative."""
    tree = as_run(run)
    k = _frame_index(tree, frame)
    c = tree["contacts"].to_dataset(inherit=False)
    s = int(c["frame_start"][k])
    m = int(c["frame_count"][k])
    out = c.drop_dims("frame").isel(contact=slice(s, s + m)).load()
    out = out.assign_coords(xyz=["x", "y", "z"])
    out.attrs = {"frame": k, "time": float(tree["time"][k]), "step": int(tree["step"][k]),
                 "recorded": int(_scalar(c.attrs.get("recorded", 1))),
                 "units_note": "forces on sphere i [N], points [m]"}
    return out


def contacts_dataframe(run, frames=None):
    """Contacts of the given frames (default all) as a `pandas.DataFrame`, one row per contact:
    ``frame, time [s], step, i, j, px, py, pz [m], fnx.. [N], ftx.. [N], fn [N] (normal force
    magnitude), ft [N], bonded, wall`` (wall index or -1)."""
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


def scene(run, spheres=False):
    """The scene stored in the run (root attribute ``scene``) as a dict (parsed TOML); the
    ``[[spheres]]`` tables are left out unless ``spheres=True`` (the file's ``radius``,
    ``material_of`` and frames hold the same data)."""
    text = as_run(run).attrs.get("scene", "")
    try:
        return _parse_scene(_str(text), bool(spheres)) if text else {}
    except tomllib.TOMLDecodeError as exc:
        raise RunFileError(f"the 'scene' attribute of run file '{source_of(run)}' is not "
                           f"valid TOML: {exc}") from None


#: root attributes (JSON) in which a scene's test driver describes its test; read by name
#: here only (the run-file schema owns the names)
CYCLIC_TEST = "cyclic_test"
CRUSHING_TEST = "crushing_test"


def stored_test(run, name=CYCLIC_TEST):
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


def wall_names(run):
    tree = as_run(run)
    return [_str(w) for w in tree["wall_name"].values] if "wall_name" in tree else []


def wall_index(run, wall):
    """Index of a wall given by name or index; a clear error naming the walls otherwise."""
    names = wall_names(run)
    if isinstance(wall, (int, np.integer)):
        if not -len(names) <= int(wall) < len(names):
            raise KeyError(f"wall {wall} out of range: the run has {len(names)} walls")
        return int(wall) % len(names)
    if wall not in names:
        raise KeyError(f"no wall named {wall!r} in the run (walls: {', '.join(names) or 'none'})")
    return names.index(wall)


def material_densities(run):
    """Density [kg/m^3] of each material index (order of the scene's materials), or None."""
    mats = scene(run).get("materials", {})
    if not mats:
        return None
    return np.array([float(m.get("density", np.nan)) for m in mats.values()])
