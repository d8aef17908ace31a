"""Bond failures: over time, by mode (tension / shear), per agglomerate, and against strain.

The ``events`` group has one row per bond break (step, time, bond, mode 0 tension / 1 shear,
position, stresses); counts are read from it alone, so no frame is read. The agglomerate of a
broken bond is that of its first sphere when the run has a bond table, else that of the sphere
nearest to the break position in the last frame before the break.

>>> bf = bond_failures("run.h5")          # cumulative counts vs time
>>> int(bf["total"][-1]), bf.attrs["n_bonds"]     # one of the two bonds broke
(1, 2)
>>> failures_by_mode("run.h5").to_series()
mode
tension    1
shear      0
Name: failures, dtype: int64
"""
from __future__ import annotations

import numpy as np
import xarray as xr

from .fragments import bond_pairs
from .io import along_time, as_run, frames, group

MODES = ("tension", "shear")


def events(run):
    """The bond-break events (complete rows) as a Dataset along ``event``."""
    return group(run, "events").load()


def n_bonds(run):
    return int(as_run(run).sizes.get("bond", 0))


def bond_failures(run, times=None):
    """Cumulative broken bonds vs time (Dataset along ``time``): ``total``, ``tension``,
    ``shear`` [1] and ``fraction`` [1] of all bonds. ``times`` [s]: where to count (default
    the history sample times, and the event times when there is no history)."""
    tree = as_run(run)
    ev = events(tree)
    te, mode = ev["time"].values, ev["mode"].values
    if times is None:
        h = group(tree, "history")
        times = h["time"].values if h.sizes.get("sample", 0) else np.sort(te)
    times = np.asarray(times, float)
    nb = n_bonds(tree)

    def cum(sel):
        return np.searchsorted(np.sort(te[sel]), times, side="right")

    tot = cum(np.ones(len(te), bool))
    u = lambda units, ln: {"units": units, "long_name": ln}    # noqa: E731
    return xr.Dataset(
        {"total": ("time", tot, u("1", "bonds broken")),
         "tension": ("time", cum(mode == 0), u("1", "bonds broken in tension")),
         "shear": ("time", cum(mode == 1), u("1", "bonds broken in shear")),
         "fraction": ("time", tot / nb if nb else np.full(len(times), np.nan),
                      u("1", "broken fraction of all bonds"))},
        coords={"time": ("time", times, {"units": "s"})}, attrs={"n_bonds": nb})


def failures_by_mode(run):
    """Bonds broken [1] per failure mode (coordinate ``mode``: tension, shear)."""
    m = events(run)["mode"].values
    return xr.DataArray([int(np.sum(m == 0)), int(np.sum(m == 1))], dims="mode",
                        coords={"mode": list(MODES)}, name="failures",
                        attrs={"units": "1", "long_name": "bond failures by mode"})


def event_agglomerate(run):
    """Agglomerate of each event's bond (DataArray along ``event``; -1 for none)."""
    tree = as_run(run)
    ev = events(tree)
    ds = frames(tree)
    agg = ds["agglomerate_of"].values
    pairs = bond_pairs(tree)
    if len(ev["bond"]) == 0:
        a = np.zeros(0, np.int64)
    elif pairs is not None:
        a = agg[pairs[ev["bond"].values, 0]]
    else:
        from scipy.spatial import cKDTree
        ft = ds["time"].values
        a = np.empty(len(ev["bond"]), np.int64)
        k = np.clip(np.searchsorted(ft, ev["time"].values, side="right") - 1, 0, len(ft) - 1)
        for kk in np.unique(k):
            sel = k == kk
            tr = cKDTree(ds["position"].isel(frame=int(kk)).values)
            _, nearest = tr.query(ev["position"].values[sel])
            a[sel] = agg[nearest]
    return xr.DataArray(a, dims="event", name="agglomerate", attrs={"units": "1"})


def failures_by_agglomerate(run):
    """Bonds broken [1] per agglomerate (coordinate ``agglomerate``), and where the run has
    a bond table the agglomerate's bond count and broken fraction, as a Dataset."""
    tree = as_run(run)
    a = event_agglomerate(tree).values
    ids = np.unique(frames(tree)["agglomerate_of"].values)
    ids = ids[ids >= 0]
    if len(a) and np.any(a < 0):
        ids = np.union1d(ids, [-1])
    # counts per id by sorted search (the ids can be many: one per stone)
    sa = np.sort(a)
    broken = (np.searchsorted(sa, ids, "right") - np.searchsorted(sa, ids, "left")).astype(
        np.int64)
    out = xr.Dataset({"broken": ("agglomerate", broken, {"units": "1"})},
                     coords={"agglomerate": ids})
    pairs = bond_pairs(tree)
    if pairs is not None:
        agg = frames(tree)["agglomerate_of"].values
        sb = np.sort(agg[pairs[:, 0]])
        nb = (np.searchsorted(sb, ids, "right") - np.searchsorted(sb, ids, "left")).astype(
            np.int64)
        out["bonds"] = ("agglomerate", nb, {"units": "1"})
        with np.errstate(invalid="ignore", divide="ignore"):
            out["fraction"] = ("agglomerate", broken / nb, {"units": "1"})
    return out


def broken_fraction_vs_strain(run, axis="z", top=None, bottom=None):
    """Broken-bond fraction [1] at each frame, along ``time`` [s] (`analysis.io.along_time`)
    with the axial strain [1] as coordinate (``.plot(x="axial_strain")``)."""
    from .packing import axial_strain
    tree = as_run(run)
    eps = axial_strain(tree, axis, top, bottom)
    bf = bond_failures(tree, times=frames(tree)["time"].values)
    da = xr.DataArray(bf["fraction"].values, dims="frame",
                      coords={"axial_strain": ("frame", eps.values, {"units": "1"}),
                              "time": ("frame", eps["time"].values, {"units": "s"})},
                      name="broken_fraction",
                      attrs={"units": "1", "long_name": "broken-bond fraction",
                             "n_bonds": bf.attrs["n_bonds"]})
    return along_time(da, "frame")
