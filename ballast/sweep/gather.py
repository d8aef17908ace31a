"""The results of a sweep gathered into one xarray Dataset.

Dimensions: one per swept parameter (grid), or ``point`` (Latin hypercube, with the sampled
values as coordinates along it), then ``seed``, then each output's own dimensions. Outputs of
different lengths at different points (time series of runs of different lengths) are aligned
on their coordinates with NaN filling; a dimension without a coordinate gets ``0, 1, ...``.
A non-index coordinate of an output that differs from point to point (the ``time`` of each
frame, when the time step depends on a swept value) gets the sweep's dimensions too. Such
coordinates are named after their output (``z_time`` for the ``time`` of output ``z``).
Points that failed or have not run hold NaN (or ""), and the variables ``status`` ("ok",
"failed", "pending"), ``error``, ``run_file`` and ``wall_time`` [s] say why.
"""
from __future__ import annotations

import datetime as _dt
import json
import os

import numpy as np

__all__ = ["gather", "save"]


def _coords(sweep):
    import xarray as xr
    coords = {}
    if sweep.sampling == "grid":
        for p in sweep.parameters:
            coords[p.name] = xr.Variable((p.name,), np.asarray(p.values), _par_attrs(p))
    else:
        coords["point"] = xr.Variable(("point",), np.arange(sweep.lhs["points"]),
                                      {"units": "1", "long_name": "Latin hypercube sample"})
        for p in sweep.parameters:
            coords[p.name] = xr.Variable(("point",), np.asarray(p.values), _par_attrs(p))
    coords["seed"] = xr.Variable(("seed",), np.asarray(sweep.seeds), {"units": "1"})
    return coords


def _par_attrs(p):
    a = {"scene_path": p.path_text, "long_name": f"scene value {p.path_text}"}
    if p.units:
        a["units"] = p.units
    return a


def gather(sweep):
    """One Dataset of every point's outputs and status (reads the points' result files)."""
    import xarray as xr
    from .runner import point_task

    shape, dims = sweep.shape, sweep.dims
    n = len(sweep.points)
    flat = [np.ravel_multi_index(p.index, shape) for p in sweep.points]
    status = np.full(n, "pending", dtype=object)
    error = np.full(n, "", dtype=object)
    run_file = np.full(n, "", dtype=object)
    wall = np.full(n, np.nan)
    per_var = {}              # variable -> list of (flat index, DataArray)
    order = []
    for p, k in zip(sweep.points, flat):
        t = point_task(sweep, p)
        run_file[k] = os.path.relpath(t.run_file, sweep.output_dir)
        if os.path.exists(t.result_file):
            with xr.open_dataset(t.result_file, engine="h5netcdf") as ds:
                ds = ds.load()
            status[k] = "ok"
            wall[k] = float(ds.attrs.get("run_wall_s", np.nan))
            for v in ds.data_vars:
                if v not in per_var:
                    per_var[v] = []
                    order.append(v)
                per_var[v].append((k, ds[v]))
        elif os.path.exists(t.error_file):
            status[k] = "failed"
            with open(t.error_file, encoding="utf-8") as fh:
                lines = fh.read().splitlines()
            error[k] = lines[1] if len(lines) > 1 else ""
    coords = _coords(sweep)
    out = xr.Dataset(coords=coords)
    names = {o.name for o in sweep.outputs}
    for v in [o.name for o in sweep.outputs if o.name in per_var] + [
            v for v in order if v not in names]:
        for name, da in _stack(per_var[v], n, shape, dims).items():
            if name is None:
                out[v] = da
            else:                       # a coordinate of the output that differs by point
                out = out.assign_coords({name: da})
    meta = {"status": (status, "1", "ok, failed (see error) or pending"),
            "error": (error, "1", "the error of a failed point"),
            "run_file": (run_file, "1", "run file of the point, relative to this file"),
            "wall_time": (wall, "s", "wall time of the point's run")}
    for name, (vals, units, long) in meta.items():
        arr = vals.reshape(shape)
        if arr.dtype == object:
            arr = arr.astype(str)
        out[name] = xr.DataArray(arr, dims=dims, attrs={"units": units, "long_name": long})
    out.attrs.update(
        title=f"ballast sweep {os.path.basename(sweep.path)}", sweep_file=os.path.abspath(sweep.path),
        sweep_toml=sweep.text, base_scene=os.path.abspath(sweep.scene_path),
        sampling=sweep.sampling, outputs=json.dumps([o.spec() for o in sweep.outputs],
                                                    default=str),
        points=n, points_finished=int((status == "ok").sum()),
        created=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"))
    if sweep.sampling != "grid":
        out.attrs.update(lhs_points=sweep.lhs["points"], lhs_seed=sweep.lhs["seed"])
    return out


def _stack(items, n, shape, dims):
    """Stack the per-point DataArrays of one variable into the sweep's dimensions. Returns
    {None: the variable} plus {coord: DataArray} for non-index coordinates that vary."""
    import xarray as xr
    das = []
    for k, da in items:
        da = da.assign_coords({d: np.arange(da.sizes[d]) for d in da.dims
                               if d not in da.indexes})
        das.append(da.expand_dims(__pt=[k]))
    numeric = all(np.issubdtype(d.dtype, np.number) or d.dtype == bool for d in das)
    fill = np.nan if numeric else ""
    if numeric and len(das) < n:          # missing points become NaN
        das = [d.astype(float) for d in das]
    cat = xr.concat(das, dim="__pt", join="outer", fill_value=fill, coords="different",
                    compat="equals")
    cat = cat.reindex(__pt=np.arange(n), fill_value=fill)
    inner = [d for d in cat.dims if d != "__pt"]
    cat = cat.transpose("__pt", *inner)

    def reshape(a, adims):
        vals = np.asarray(a.values)
        if vals.dtype == object:
            vals = vals.astype(str)
        return vals.reshape(shape + vals.shape[1:]), dims + tuple(adims)

    vals, vdims = reshape(cat, inner)
    index = {d: cat.indexes[d] for d in inner if d in cat.indexes}
    keep, vary = {}, {}
    for c, var in cat.coords.items():
        if c == "__pt" or c in index:
            continue
        if "__pt" in var.dims:
            vary[c] = var
        else:
            keep[c] = var
    res = {None: xr.DataArray(vals, dims=vdims, coords={**index, **keep}, attrs=cat.attrs)}
    for c, var in vary.items():
        var = var.transpose("__pt", *[d for d in var.dims if d != "__pt"])
        v, vd = reshape(var, [d for d in var.dims if d != "__pt"])
        res[c] = xr.DataArray(v, dims=vd, coords={d: index[d] for d in vd if d in index},
                              attrs=var.attrs)
    return res


def save(ds, path):
    """Write the gathered Dataset to NetCDF (h5netcdf), atomically."""
    from .point import write_atomic
    write_atomic(path, lambda p: ds.to_netcdf(p, engine="h5netcdf"))
