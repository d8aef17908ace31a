"""Exports: contacts and spheres to Parquet, force networks to GraphML, frames to VTU
(spheres, walls and contacts for ParaView: `to_vtu`, from `analysis.vtk`).

Sphere exports carry the ``displacement`` [m] of every sphere since a reference frame
(``displacement_from``, default 0: the first frame; `analysis.displacement`).

>>> to_parquet("run.h5", "contacts.parquet")              # all frames: rows written
73
>>> spheres_to_parquet("run.h5", "spheres.parquet", displacement_from=2)   # doctest: +SKIP
>>> g = to_graphml("run.h5", "network.graphml", frame=-1)
>>> to_vtu("run.h5", "frames/run")[10:12]  # spheres; then walls, contacts (analysis.vtk)
['frames/run_0010.vtu', 'frames/run.pvd']
"""
from __future__ import annotations

import os

import numpy as np

from .displacement import displacement
from .io import as_run, contacts_dataframe, frames, n_frames, _frame_index
from .vtk import sphere_arrays, to_pyvista, to_vtu  # noqa: F401  (exports of analysis.vtk)


def to_parquet(run, path, frames_=None):
    """Write the contacts of the given frames (default all) to a Parquet file, one row group
    per frame (one frame in memory at a time); columns as `analysis.contacts_dataframe`,
    with the units (JSON) in the schema metadata. Returns the number of rows written."""
    tree = as_run(run)
    ks = range(n_frames(tree)) if frames_ is None else [_frame_index(tree, k) for k in
                                                         np.atleast_1d(frames_)]
    units = {"time": "s", "px": "m", "py": "m", "pz": "m", **{k: "N" for k in (
        "fnx", "fny", "fnz", "ftx", "fty", "ftz", "fn", "ft")}}
    dfs = (contacts_dataframe(tree, [] if k is None else [k]) for k in list(ks) or [None])
    return _write_parquet(path, dfs, {"units": units,
                                      "source": str(tree.attrs.get("source", ""))})


#: units of the columns of `spheres_dataframe`
SPHERE_UNITS = {"time": "s", "x": "m", "y": "m", "z": "m", "radius": "m", "vx": "m/s",
                "vy": "m/s", "vz": "m/s", "speed": "m/s", "ux": "m", "uy": "m", "uz": "m",
                "displacement": "m"}


def spheres_dataframe(run, frames_=None, displacement_from=0):
    """One row per sphere and frame (default all frames): ``frame``, ``time`` [s],
    ``sphere``, centre ``x y z`` [m], ``radius`` [m], velocity ``vx vy vz`` and ``speed``
    [m/s], displacement since frame ``displacement_from`` ``ux uy uz`` [m] and its length
    ``displacement`` [m]."""
    import pandas as pd
    tree = as_run(run)
    ds = frames(tree)
    ks = range(n_frames(tree)) if frames_ is None else [_frame_index(tree, k) for k in
                                                         np.atleast_1d(frames_)]
    ref = ds["position"].isel(frame=_frame_index(tree, displacement_from)).values
    r = ds["radius"].values
    parts = []
    for k in ks:
        x = ds["position"].isel(frame=k).values
        v = ds["velocity"].isel(frame=k).values
        u = displacement(x, ref)
        n = len(x)
        parts.append(pd.DataFrame({
            "frame": np.full(n, k, np.int64), "time": np.full(n, float(tree["time"][k])),
            "sphere": np.arange(n, dtype=np.int64), "x": x[:, 0], "y": x[:, 1], "z": x[:, 2],
            "radius": r, "vx": v[:, 0], "vy": v[:, 1], "vz": v[:, 2],
            "speed": np.linalg.norm(v, axis=1), "ux": u[:, 0], "uy": u[:, 1], "uz": u[:, 2],
            "displacement": np.linalg.norm(u, axis=1)}))
    if not parts:
        return pd.DataFrame({c: pd.Series(dtype=float) for c in
                             ["frame", "time", "sphere", *list(SPHERE_UNITS)[1:]]})
    return pd.concat(parts, ignore_index=True)


def spheres_to_parquet(run, path, frames_=None, displacement_from=0):
    """Write `spheres_dataframe` to a Parquet file, one row group per frame (one frame in
    memory at a time), units and the displacement's reference frame in the schema metadata.
    Returns the number of rows written."""
    tree = as_run(run)
    ks = range(n_frames(tree)) if frames_ is None else [_frame_index(tree, k) for k in
                                                         np.atleast_1d(frames_)]
    ref = _frame_index(tree, displacement_from)
    dfs = (spheres_dataframe(tree, [] if k is None else [k], ref) for k in list(ks) or [None])
    return _write_parquet(path, dfs, {"units": SPHERE_UNITS, "displacement_from": ref,
                                      "source": str(tree.attrs.get("source", ""))})


def _write_parquet(path, dataframes, metadata):
    """Write DataFrames to one Parquet file, one row group each (one in memory at a time),
    with ``metadata`` as JSON text under its keys in the schema metadata (``units``: column
    -> unit). Returns the number of rows written."""
    import json
    from ballast.runfile.extras import require
    pa = require("export", "pyarrow")
    pq = require("export", "pyarrow.parquet")
    writer, rows = None, 0
    try:
        for df in dataframes:
            table = pa.Table.from_pandas(df, preserve_index=False)
            meta = dict(table.schema.metadata or {})
            meta.update({k.encode(): json.dumps(v).encode() for k, v in metadata.items()})
            table = table.replace_schema_metadata(meta)
            if writer is None:
                writer = pq.ParquetWriter(os.fspath(path), table.schema)
            writer.write_table(table)
            rows += len(df)
    finally:
        if writer is not None:
            writer.close()
    return rows


def to_graphml(run, path, frame=-1, chains_only=False):
    """Write the force network of a frame (`force_network`) to GraphML; with
    ``chains_only`` only the force-chain links, with a ``chain`` attribute on each edge."""
    import networkx as nx
    from .forcechains import chain_network, force_network
    g = chain_network(run, frame) if chains_only else force_network(run, frame)
    nx.write_graphml(g, os.fspath(path))
    return g


def frame_mesh(run, frame, displacement_from=0):
    """A `meshio.Mesh` of the spheres of one frame: one vertex per sphere with the point
    arrays of `analysis.vtk.sphere_arrays` (``radius`` and ``diameter`` [m], ``velocity``,
    ``speed`` [m/s], ``angular_velocity`` [rad/s], ``displacement`` [m] since frame
    ``displacement_from`` and its ``displacement_magnitude``, ``fragment``, ``agglomerate``,
    ``body``, ``material``)."""
    import meshio
    x, data = sphere_arrays(run, frame, displacement_from)
    return meshio.Mesh(x, [("vertex", np.arange(len(x)).reshape(-1, 1))], point_data=data)
