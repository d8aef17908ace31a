"""A lazy `xarray.Dataset` of one group of a run file, read straight through h5py.

The run file is netCDF4 (HDF5 dimension scales), so h5netcdf reads it; but h5netcdf finds
the length of every unlimited dimension by scanning all variables, on every variable, which
makes an open cost seconds under SWMR. This reader takes each variable's dimension names from
its attached dimension scales and its shape from HDF5, and wraps the dataset in a lazily
indexed array: opening reads metadata only, and indexing reads the selected hyperslab.
The file handle lives in xarray's file cache (`xarray.backends.CachingFileManager`), opened in
SWMR read mode; `release` closes this module's handles of one file.

xarray's public API for lazily indexed backend arrays: `xarray.backends.BackendArray`
(subclassed here) and, for the indexing itself, the three names that xarray's own guide for
backend authors uses ("How to add a new backend", section "BackendArray subclassing",
https://docs.xarray.dev/en/stable/internals/how-to-add-new-backend.html):
``indexing.explicit_indexing_adapter``, ``indexing.IndexingSupport`` and
``indexing.LazilyIndexedArray``, which that guide imports from ``xarray.core.indexing`` (there
is no other public path to them). This module is the one place in the package that imports
from ``xarray.core``, and it uses only those three names (tests/test_analysis_xarray.py checks
both).
"""
from __future__ import annotations

import os
import threading
import weakref

import numpy as np
import xarray as xr
from xarray.backends import BackendArray, CachingFileManager
# the backend guide's import (module docstring): the only one from xarray.core in the package
from xarray.core import indexing

_PURE_DIM = b"This is a netCDF dimension but not a netCDF variable"
_HIDDEN = {"CLASS", "NAME", "DIMENSION_LIST", "REFERENCE_LIST", "_Netcdf4Dimid",
           "_Netcdf4Coordinates", "_nc3_strict", "_NCProperties"}
_LOCK = threading.Lock()
# the file managers this module opened, by real path: `release` closes them (a manager
# reopens its file on the next read, so closing is safe for datasets still in use)
_MANAGERS: dict[str, weakref.WeakSet] = {}


def release(path) -> None:
    """Close this process's handles of ``path`` opened here (they reopen on demand).

    HDF5 shares one handle, and its metadata cache, among all opens of a file in a process,
    so a new open while an old handle is alive would see the file as it was then.
    """
    with _LOCK:
        managers = list(_MANAGERS.pop(os.path.realpath(path), ()))
    for m in managers:
        m.close()


def _decode(v):
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.ndarray) and v.dtype.kind in "OS":
        return [x.decode() if isinstance(x, bytes) else x for x in v.tolist()]
    if isinstance(v, np.ndarray) and v.size == 1:
        return v.reshape(-1)[0]
    return v


class H5Array(BackendArray):
    """One HDF5 dataset as a lazily indexed array (basic slicing, read on demand)."""

    def __init__(self, manager, name, shape, dtype, strings):
        self.manager, self.name, self.strings = manager, name, strings
        self.shape = tuple(shape)
        self.dtype = np.dtype(object) if strings else np.dtype(dtype)

    def __getitem__(self, key):
        return indexing.explicit_indexing_adapter(key, self.shape,
                                                  indexing.IndexingSupport.BASIC, self._raw)

    def _raw(self, key):
        # bounds from this array's shape, which may be shorter than the dataset's (a file
        # being written: `open_dataset`'s limits), never from the dataset
        key = tuple(slice(*k.indices(n)) if isinstance(k, slice) else (k + n if k < 0 else k)
                    for k, n in zip(key, self.shape)) + tuple(key[len(self.shape):])
        with _LOCK:
            f = self.manager.acquire()
            try:
                ds = f[self.name]
                if self.strings:
                    a = np.asarray(ds.asstr()[key], dtype=object)
                else:
                    # read_array: a damaged chunk is a RunFileError, the stale checksum
                    # of a chunk that a writer was rewriting is read through
                    from ballast.runfile import read_array
                    a = np.asarray(read_array(ds, key))
            except (OSError, RuntimeError, KeyError) as exc:
                # a Fletcher32 checksum or a filter that fails, a chunk past the end
                from ballast.runfile import RunFileError, damaged
                if isinstance(exc, RunFileError):
                    raise
                raise damaged(f.filename, f"dataset '{self.name}'", exc) from None
        return a


def _dims(ds, own):
    out = []
    for k, ax in enumerate(ds.dims):
        if len(ax):
            out.append(ax[0].name.rsplit("/", 1)[-1])
        elif own is not None:
            out.append(own)
        else:
            out.append(f"dim_{k}")
    return out


def open_dataset(path, group=None, read_kwargs=None, limits=None):
    """The variables of one group (None: root) as a lazy Dataset; subgroups are not read.

    ``limits``: dimension name -> length; a variable longer along that dimension is seen cut
    to it (the writer resizes the variables along an unlimited dimension one by one, so they
    may differ in length; `ballast.runfile.complete_counts` gives the lengths to use).
    """
    import h5py
    manager = CachingFileManager(h5py.File, path, mode="r", kwargs=dict(read_kwargs or {}))
    with _LOCK:
        _MANAGERS.setdefault(os.path.realpath(path), weakref.WeakSet()).add(manager)
    f = manager.acquire()
    g = f if group in (None, "/") else f[group]
    variables, coords = {}, set()
    for key, ds in g.items():
        if not isinstance(ds, h5py.Dataset):
            continue
        attrs = ds.attrs
        name_attr = attrs.get("NAME", b"")
        is_scale = attrs.get("CLASS", b"") == b"DIMENSION_SCALE"
        if is_scale and isinstance(name_attr, bytes) and name_attr.startswith(_PURE_DIM):
            continue                  # a dimension only, no data
        strings = h5py.check_string_dtype(ds.dtype) is not None
        dims = _dims(ds, key if is_scale else None)
        shape = tuple(min(n, limits[d]) if limits and d in limits else n
                      for d, n in zip(dims, ds.shape))
        a = {k: _decode(v) for k, v in attrs.items() if k not in _HIDDEN}
        for c in str(a.pop("coordinates", "")).split():
            coords.add(c)
        data = indexing.LazilyIndexedArray(H5Array(manager, ds.name, shape, ds.dtype,
                                                   strings))
        fill = a.pop("_FillValue", None)
        variables[key] = xr.Variable(dims, data, attrs=a,
                                     encoding={} if fill is None else {"_FillValue": fill})
        if is_scale:
            coords.add(key)
    out = xr.Dataset(variables, attrs={k: _decode(v) for k, v in g.attrs.items()
                                       if k not in _HIDDEN})
    out = out.set_coords([c for c in coords if c in out.variables])
    out.set_close(manager.close)
    out.encoding["source"] = path
    return out
