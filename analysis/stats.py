"""Summary statistics tables (pandas) of per-particle and per-contact fields.

`summary_table` describes any array-like or DataArray: one row per component (x, y, z for a
vector field) and one for the magnitude, columns ``count, mean, std, min, 25%, 50%, 75%, max``
and ``units``. `field_statistics` does it for a named field of a frame (``position``,
``velocity``, ``angular_velocity``, ``radius`` ... or a contact field ``normal_force``,
``tangential_force``, ``fn``, ``ft``); `frame_statistics` gives the mean, std, min and max of
a field's magnitude at every frame, reading one frame at a time.

>>> table = field_statistics("run.h5", "velocity", frame=-1)      # a pandas DataFrame
>>> list(table.index)
['velocity_x', 'velocity_y', 'velocity_z', '|velocity|']
>>> list(table.columns)
['count', 'mean', 'std', 'min', '25%', '50%', '75%', 'max', 'units']
"""
from __future__ import annotations

import numpy as np
import xarray as xr

from .io import as_run, frame_contacts, frames, n_frames, _frame_index

CONTACT_FIELDS = ("normal_force", "tangential_force", "point", "fn", "ft")
_COLUMNS = ["count", "mean", "std", "min", "25%", "50%", "75%", "max"]


def summary_table(values, name="value", units=None):
    """Statistics table of a field (see the module text) as a `pandas.DataFrame`."""
    import pandas as pd
    if isinstance(values, xr.DataArray):
        units = values.attrs.get("units", units)
        name = values.name or name
        values = values.values
    a = np.asarray(values, float)
    rows = {}
    if a.ndim == 2 and a.shape[1] == 3:
        for k, comp in enumerate("xyz"):
            rows[f"{name}_{comp}"] = a[:, k]
        rows[f"|{name}|"] = np.linalg.norm(a, axis=1)
    else:
        rows[name] = a.reshape(-1)
    table = pd.DataFrame({k: pd.Series(v).describe() for k, v in rows.items()}).T
    table = table.reindex(columns=_COLUMNS)
    table["count"] = table["count"].astype(int)
    table["units"] = units or ""
    return table


def _field(tree, field, k):
    if field in CONTACT_FIELDS:
        c = frame_contacts(tree, k)
        if field in ("fn", "ft"):
            v = c["normal_force" if field == "fn" else "tangential_force"]
            return xr.DataArray(np.linalg.norm(v.values, axis=1), name=field,
                                attrs={"units": "N"})
        return c[field]
    ds = frames(tree)
    if field not in ds:
        raise KeyError(f"no field {field!r} in the run (frame fields: "
                       f"{', '.join(v for v in ds.data_vars)}; contact fields: "
                       f"{', '.join(CONTACT_FIELDS)})")
    v = ds[field]
    return v.isel(frame=k).load() if "frame" in v.dims else v.load()


def field_statistics(run, field, frame=-1):
    """Statistics table of one field of one frame (module text)."""
    tree = as_run(run)
    return summary_table(_field(tree, field, _frame_index(tree, frame)), name=field)


def frame_statistics(run, field="velocity"):
    """Mean, std, min and max of a field's magnitude per frame, as a DataFrame indexed by
    frame with the time [s]; one frame in memory at a time."""
    import pandas as pd
    tree = as_run(run)
    rows = []
    units = ""
    for k in range(n_frames(tree)):
        v = _field(tree, field, k)
        units = v.attrs.get("units", units)
        a = np.asarray(v.values, float)
        m = np.linalg.norm(a, axis=-1) if a.ndim == 2 and a.shape[-1] == 3 else a.reshape(-1)
        rows.append({"frame": k, "time": float(tree["time"][k]),
                     "mean": m.mean() if m.size else np.nan,
                     "std": m.std() if m.size else np.nan,
                     "min": m.min() if m.size else np.nan,
                     "max": m.max() if m.size else np.nan})
    df = pd.DataFrame(rows).set_index("frame")
    df.attrs["units"] = units
    df.attrs["field"] = field
    return df


def contact_force_statistics(run, frame=-1, bins=30):
    """Contact-force statistics of a frame (sphere-sphere and wall contacts): a Dataset with
    the table values ``mean``, ``std``, ``max`` [N] of the normal force magnitude, the ratio
    ``ft_over_fn`` mean [1] (mobilised friction), and the distribution of ``f / <f>`` as
    ``pdf`` [1] on bin centres ``f_over_mean``."""
    tree = as_run(run)
    c = frame_contacts(tree, _frame_index(tree, frame))
    fn = np.linalg.norm(c["normal_force"].values, axis=1)
    ft = np.linalg.norm(c["tangential_force"].values, axis=1)
    mean = fn.mean() if fn.size else np.nan
    if fn.size and mean > 0:
        hist, edges = np.histogram(fn / mean, bins=bins, density=True)
    else:
        hist, edges = np.zeros(bins), np.linspace(0, 1, bins + 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.nanmean(np.where(fn > 0, ft / fn, np.nan)) if fn.size else np.nan
    u = lambda units, ln: {"units": units, "long_name": ln}    # noqa: E731
    return xr.Dataset(
        {"count": ((), int(fn.size), u("1", "contacts")),
         "mean": ((), mean, u("N", "mean normal force")),
         "std": ((), fn.std() if fn.size else np.nan, u("N", "std of the normal force")),
         "max": ((), fn.max() if fn.size else np.nan, u("N", "largest normal force")),
         "ft_over_fn": ((), ratio, u("1", "mean |ft|/|fn|")),
         "pdf": ("f_over_mean", hist, u("1", "probability density of f/<f>"))},
        coords={"f_over_mean": ("f_over_mean", 0.5 * (edges[1:] + edges[:-1]), {"units": "1"})},
        attrs={"frame": c.attrs["frame"], "time": c.attrs["time"]})
