"""A lazy `xarray.Dataset` of one group of a run file, read straight through h5py.

The run file is netCDF4 (HDF5 dimension scales), so h5netcdf reads it; but h5netcdf finds
the length of every unlimited dimension by scanning all variables, on every variable, which
makes an open cost seconds under SWMR. This reader takes each variable's dimension names from
its attached dimension scales and its shape from HDF5, and keeps the data lazy: opening reads
metadata only, selecting (``isel``, ``sel``, ``transpose``) composes a view without reading,
and the values of a view are one read of its bounding hyperslab (integer arrays then picked
in numpy).
The file handle lives in xarray's file cache (`xarray.backends.CachingFileManager`), opened in
SWMR read mode; `release` closes this module's handles of one file.

Only xarray's public API is used (issue 18 part 1; tests/test_analysis_xarray.py checks that
nothing in the package imports from xarray's internal modules): `H5Array` subclasses
`xarray.backends.BackendArray` and is put into `xarray.Variable` as it is. xarray keeps such
explicitly indexed data unread and indexes it with its own indexer objects, which are
duck-typed here through their ``.tuple`` of per-axis keys: ``array[key]`` (basic: ints and
slices), ``array.oindex[key]`` (outer: also 1-D integer arrays, one per axis),
``array.vindex[key]`` (vectorized: integer arrays broadcast together, whose dimensions come
first in the result), ``array.transpose(order)`` and ``array.get_duck_array()`` (the values).
"""
from __future__ import annotations

import os
import threading
import weakref

import numpy as np
import xarray as xr
from xarray.backends import BackendArray, CachingFileManager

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
    """One HDF5 dataset, or a lazy selection of it, as an array xarray indexes explicitly.

    A view is one index per dataset axis (an int, a `range`, or a 1-D integer array) and the
    order of its remaining axes; indexing composes a new view without reading (basic and outer
    indexers), `get_duck_array` reads the bounding hyperslab once and applies the integer
    arrays with numpy. xarray's indexer objects are duck-typed through their ``.tuple``.
    """

    def __init__(self, manager, name, shape, dtype, strings, index=None, order=None):
        self.manager, self.name, self.strings = manager, name, strings
        self.dtype = np.dtype(object) if strings else np.dtype(dtype)
        self.index = tuple(range(n) for n in shape) if index is None else tuple(index)
        kept = [ix for ix in self.index if not isinstance(ix, int)]
        self.order = tuple(range(len(kept))) if order is None else tuple(order)
        self.shape = tuple(len(kept[o]) for o in self.order)

    # xarray asks a Variable's explicitly indexed data for these three (Variable.__getitem__,
    # Variable.transpose); BackendArray gives none of them
    @property
    def oindex(self):
        return _Indexer(self._outer)

    @property
    def vindex(self):
        return _Indexer(self._vectorized)

    def __getitem__(self, key):
        return self._outer(key)

    def transpose(self, order):
        return H5Array(self.manager, self.name, (), self.dtype, self.strings, self.index,
                       tuple(self.order[i] for i in order))

    def get_duck_array(self, dtype=None):
        return self._read()

    def _outer(self, key):
        key = tuple(getattr(key, "tuple", key))
        if len(key) != len(self.shape):
            raise IndexError(f"{len(key)} indices for {len(self.shape)} axes of "
                             f"'{self.name}'")
        kept = [d for d, ix in enumerate(self.index) if not isinstance(ix, int)]
        index = list(self.index)
        surviving = []
        for i, k in enumerate(key):
            d = kept[self.order[i]]
            index[d] = _compose(index[d], k, self.name)
            if not isinstance(index[d], int):
                surviving.append(d)
        new_kept = sorted(surviving)
        order = tuple(new_kept.index(d) for d in surviving)
        return H5Array(self.manager, self.name, (), self.dtype, self.strings, index, order)

    def _vectorized(self, key):
        key = tuple(k if isinstance(k, slice) else np.asarray(k) for k in key.tuple)
        # the bounding box of each integer array, read once; the arrays index it in numpy
        box, local = [], []
        for k, n in zip(key, self.shape):
            if isinstance(k, slice) or k.size == 0:
                box.append(k if isinstance(k, slice) else slice(0, 0))
                local.append(slice(None) if isinstance(k, slice) else k)
                continue
            k = np.where(k < 0, k + n, k)
            lo = int(k.min())
            box.append(slice(lo, int(k.max()) + 1))
            local.append(k - lo)
        sub = self._outer(tuple(box))._read()
        local = tuple(local)
        out = sub[local]
        # xarray's order: the broadcast dimensions of the arrays first, then the slices
        arrays = [i for i, k in enumerate(local) if not isinstance(k, slice)]
        if arrays and arrays == list(range(arrays[0], arrays[-1] + 1)) and arrays[0]:
            nb = len(np.broadcast_shapes(*(local[i].shape for i in arrays)))
            out = np.moveaxis(out, list(range(arrays[0], arrays[0] + nb)), list(range(nb)))
        return out

    def _read(self):
        h5key, post = [], []
        for ix in self.index:
            if isinstance(ix, int):
                h5key.append(ix)
            elif isinstance(ix, range):
                if len(ix) == 0:
                    h5key.append(slice(0, 0))
                    post.append(None)
                elif ix.step > 0:
                    h5key.append(slice(ix.start, ix[-1] + 1, ix.step))
                    post.append(None)
                else:          # h5py reads forward only
                    h5key.append(slice(ix[-1], ix[0] + 1, -ix.step))
                    post.append(slice(None, None, -1))
            else:              # an integer array: its bounding hyperslab
                if ix.size == 0:
                    h5key.append(slice(0, 0))
                    post.append(ix)
                else:
                    lo = int(ix.min())
                    h5key.append(slice(lo, int(ix.max()) + 1))
                    post.append(ix - lo)
        a = self._h5read(tuple(h5key))
        for axis, p in enumerate(post):
            if isinstance(p, slice):
                a = a[(slice(None),) * axis + (p,)]
            elif p is not None:
                a = np.take(a, p, axis=axis)
        if self.order != tuple(range(len(self.order))):
            a = np.transpose(a, self.order)
        return a

    def _h5read(self, key):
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


class _Indexer:
    """``array.oindex[key]`` / ``array.vindex[key]``: the indexing call xarray makes."""

    def __init__(self, getter):
        self.getter = getter

    def __getitem__(self, key):
        return self.getter(key)


def _compose(ix, k, name):
    """The dataset positions of view positions ``k`` (int, slice or integer array) of an axis
    whose positions are ``ix`` (a range or an integer array)."""
    if isinstance(k, slice):
        return ix[k]
    k = np.asarray(k)
    if k.dtype.kind == "b":
        k = np.flatnonzero(k)
    n = len(ix)
    if k.ndim == 0:
        i = int(k)
        if not -n <= i < n:
            raise IndexError(f"index {i} out of range for an axis of {n} in '{name}'")
        return int(ix[i])
    k = np.where(k < 0, k + n, k).astype(np.int64)
    if k.size and (k.min() < 0 or k.max() >= n):
        raise IndexError(f"index out of range for an axis of {n} in '{name}'")
    if isinstance(ix, range):
        return ix.start + ix.step * k
    return ix[k]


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
        data = H5Array(manager, ds.name, shape, ds.dtype, strings)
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
