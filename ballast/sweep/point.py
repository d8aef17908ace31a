"""What one point of a sweep does, as one Dask task: build its scene, run it to its own run file,
compute the outputs, and mark it finished.

Files of a point, in ``<output>/points/`` and named by the point's key (a hash of its scene
tables, its seed and the contents of the files the scene refers to):

* ``KEY.toml``: the point's scene (the base scene with the swept values and the seed); run it
  alone with ``ballast run KEY.toml -o run.h5``;
* ``KEY.h5``: its run file;
* ``KEY.run.json``: written (atomically) once the run has finished: the run file is complete;
* ``KEY.out-OKEY.nc``: the outputs (NetCDF, written atomically), ``OKEY`` a hash of the output
  definitions. **Its existence marks the point finished**; a rerun skips it. When only the
  outputs changed, a rerun computes the new ones from the existing run file without running;
* ``KEY.error.txt``: the error and traceback of a point that failed (removed on success).
"""
from __future__ import annotations

import json
import os
import sys
import time
import traceback
import uuid
from dataclasses import dataclass, field

import numpy as np

__all__ = ["PointTask", "execute_point", "run_scene", "compute_outputs", "write_atomic"]


@dataclass
class PointTask:
    """Everything a worker needs to run one point (plain data; pickled to the worker)."""
    key: str
    label: str
    scene_file: str
    run_file: str
    run_marker: str
    result_file: str
    error_file: str
    outputs: list
    outputs_key: str
    sweep_dims: tuple
    attrs: dict = field(default_factory=dict)
    python_path: list = field(default_factory=list)


def write_atomic(path, write):
    """Write a file through ``write(tmp_path)`` and rename it into place, so that ``path``
    either does not exist or is complete (a rename in one folder is atomic on POSIX)."""
    tmp = f"{path}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def run_scene(scene, path, progress=False):
    """Run ``scene`` by its ``[run]`` settings to the run file ``path``, as ``ballast run``
    does (`ballast.runsettings`: the same keys, the same defaults), with one thread unless
    ``run.threads`` says otherwise. Returns the finished `Simulation`."""
    import ballast
    from ..runsettings import run_length, simulation_kwargs, writer_kwargs
    rs = scene.run_settings
    # one thread per point by default: the points themselves run in parallel
    sim = ballast.Simulation(scene, progress=progress,
                             **simulation_kwargs(rs, defaults={"threads": 1}))
    length = run_length(rs)
    writer = ballast.RunWriter(**writer_kwargs(rs, length.total_steps(sim.dt),
                                               overrides={"output": os.fspath(path)}))
    sim.add(writer)
    try:
        length.run(sim)
    finally:
        writer.close()
    return sim


def compute_outputs(run_file, outputs, sweep_dims=()):
    """The outputs of one run file as an xarray Dataset, one variable per output (a Dataset
    returned by a function gives ``NAME_VAR`` variables)."""
    import xarray as xr
    variables = {}
    for o in outputs:
        try:
            fn = o.resolve()
            if o.input == "path":
                got = _as_arrays(o.name, fn(run_file, **o.kwargs))
            else:
                with xr.open_dataset(run_file, engine="h5netcdf", group=o.group) as ds:
                    got = _as_arrays(o.name, fn(ds, **o.kwargs))
        except Exception as exc:
            raise OutputError(f"output {o.name!r} ({o.function}): {type(exc).__name__}: "
                              f"{exc}") from exc
        for name, da in got.items():
            clash = set(da.dims) & set(sweep_dims)
            if clash:
                raise OutputError(f"output {o.name!r} ({o.function}) has dimension(s) "
                                  f"{', '.join(sorted(clash))}, which the sweep uses itself; "
                                  f"rename them in the function's result")
            variables[name] = da
    return xr.Dataset(variables)


class OutputError(RuntimeError):
    """An output function failed or returned something that is not a value."""


def _as_arrays(name, value):
    import pandas as pd
    import xarray as xr
    if isinstance(value, xr.Dataset):
        return {f"{name}_{v}": _clean(value[v].load(), f"{name}_{v}")
                for v in value.data_vars}
    if isinstance(value, xr.DataArray):
        return {name: _clean(value.load(), name)}
    if isinstance(value, (pd.Series, pd.DataFrame)):
        return _as_arrays(name, xr.DataArray(value) if isinstance(value, pd.Series)
                          else xr.Dataset.from_dataframe(value))
    if isinstance(value, (bool, int, float, str, np.generic)):
        return {name: xr.DataArray(value)}
    if isinstance(value, np.ndarray):
        return {name: xr.DataArray(value, dims=[f"{name}_dim_{k}" for k in range(value.ndim)])}
    raise OutputError(f"returned {type(value).__name__}; expected a number, a string, a numpy "
                      f"array or an xarray object")


def _clean(da, name):
    """A DataArray that NetCDF can store: no name, attributes as numbers or text, and its
    non-index coordinates prefixed with the output's name (``time`` of the frames of output
    ``z`` becomes ``z_time``), so that the coordinates of two outputs never clash."""
    da = da.copy()
    da.name = None
    # an analysis result along time (analysis.io.along_time: the frame or sample number beside
    # it) is stored along its number, its time a coordinate: the points' times differ where
    # dt does, so the sweep stacks such results by number
    num = [c for c in ("frame", "sample") if c in da.coords and da[c].dims == ("time",)]
    if "time" in da.dims and num:
        da = da.drop_indexes([c for c in ("time", num[0]) if c in da.indexes])
        da = da.swap_dims(time=num[0]).drop_vars(num[0])
    da = da.rename({c: f"{name}_{c}" for c in da.coords if c not in da.dims})
    da.attrs = {k: v if isinstance(v, (str, int, float, np.number)) else json.dumps(v, default=str)
                for k, v in da.attrs.items()}
    return da


def execute_point(task):
    """Run one point (the Dask task). Never raises: returns a dict with ``status`` ("ok" or
    "failed"), ``error`` (the message), ``ran`` (whether a simulation ran) and ``wall_s``."""
    t0 = time.perf_counter()
    for folder in task.python_path:
        if folder not in sys.path:
            sys.path.insert(0, folder)
    ran = False
    try:
        import ballast
        if not (os.path.exists(task.run_marker) and os.path.exists(task.run_file)):
            with open(task.scene_file, encoding="utf-8") as fh:
                text = fh.read()
            scene = ballast.Scene.from_toml_string(text, source=task.scene_file,
                                                   base_dir=os.path.dirname(task.scene_file))
            if os.path.exists(task.run_marker):
                os.remove(task.run_marker)
            sim = run_scene(scene, task.run_file)
            ran = True
            info = {"steps": int(sim.step), "time": float(sim.time), "dt": float(sim.dt),
                    "wall_s": time.perf_counter() - t0, "ballast_version": ballast.__version__}
            write_atomic(task.run_marker, lambda p: _write_json(p, info))
        with open(task.run_marker, encoding="utf-8") as fh:
            info = json.load(fh)
        ds = compute_outputs(task.run_file, task.outputs, task.sweep_dims)
        ds.attrs.update(task.attrs)
        ds.attrs.update(point_key=task.key, outputs_key=task.outputs_key,
                        run_file=os.path.basename(task.run_file), run_steps=info["steps"],
                        run_time=info["time"], run_wall_s=info["wall_s"])
        write_atomic(task.result_file, lambda p: ds.to_netcdf(p, engine="h5netcdf"))
        if os.path.exists(task.error_file):
            os.remove(task.error_file)
        return {"key": task.key, "status": "ok", "error": "", "ran": ran,
                "wall_s": time.perf_counter() - t0}
    except Exception as exc:
        msg = f"{type(exc).__name__}: {exc}"
        try:
            with open(task.error_file, "w", encoding="utf-8") as fh:
                fh.write(f"point {task.label}\n{msg}\n\n{traceback.format_exc()}")
        except OSError:
            pass
        return {"key": task.key, "status": "failed", "error": msg, "ran": ran,
                "wall_s": time.perf_counter() - t0}


def _write_json(path, data):
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(data, fh, indent=1)
