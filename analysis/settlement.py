"""Sleeper settlement, load cycles, permanent and resilient displacement, resilient modulus.

All of it comes from the ``history`` group (dense time series of wall displacement and force),
so no frame is read. Sign conventions: the settlement of a wall is its displacement along
``-axis`` (down for ``axis="z"``), positive when it sinks; the load on the bed is the force the
spheres exert on the wall along ``+axis`` (it pushes a sleeper up), or the history ``load``
when a loading operation recorded it.

Cycles. A cycle N (1, 2, ...) is valley -> peak -> valley of the load: the peak of cycle N is
the largest load in the window ``[t0 + (N-1)/f, t0 + N/f)`` and its valleys are the smallest
load between consecutive peaks. Then, per cycle,

* permanent displacement ``s_p(N)`` = settlement at the valley after the peak (unloaded);
* resilient displacement ``s_r(N) = s(peak) - (s(valley before) + s(valley after)) / 2``,
  the recoverable part: measured against the chord between the two unloaded states, it does
  not count the permanent drift accumulated inside the cycle (exactly so for a drift linear
  in time);
* load amplitude ``dF(N) = F(peak) - (F(valley before) + F(valley after)) / 2`` [N];
* bed stiffness ``k(N) = dF / s_r`` [N/m] and resilient (effective) modulus
  ``E_r(N) = (dF / A) / (s_r / H)`` [Pa], with A the loaded area and H the bed depth
  (../shared/reference/ballast.md 3.5: ``E_eff = d sigma / (d s_resilient / H)``).

>>> c = cycles("run.h5", wall="sleeper")                     # doctest: +SKIP
>>> fit = settlement_fit(c)            # S = a + b ln N      # doctest: +SKIP
>>> float(fit["b"]), fit["b"].attrs["units"]                 # doctest: +SKIP
"""
from __future__ import annotations

import numpy as np
import xarray as xr

from .io import as_run, frames, group, scene, wall_index, wall_names

_AXES = {"x": 0, "y": 1, "z": 2}


def _axis(axis):
    if isinstance(axis, str):
        if axis not in _AXES:
            raise ValueError(f"axis must be 'x', 'y' or 'z', got {axis!r}")
        return _AXES[axis]
    return int(axis)


def default_wall(run):
    """The wall a settlement refers to when none is named: 'sleeper' if there is one, else
    the first moving wall of the scene, else the last wall."""
    names = wall_names(run)
    if not names:
        raise ValueError("the run has no walls, so there is no settlement to measure")
    if "sleeper" in names:
        return "sleeper"
    walls = scene(run).get("walls", [])
    for w in walls:
        if w.get("motion", {}).get("type", "fixed") != "fixed" and w.get("name") in names:
            return w["name"]
    return names[-1]


def _series(da, name, units, long_name):
    da = da.rename(name)
    da.attrs = {"units": units, "long_name": long_name}
    return da


def settlement(run, wall=None, axis="z"):
    """Settlement [m] of a wall vs time: its displacement along ``-axis`` (positive down for
    "z"), one value per history sample, with ``time`` [s] as coordinate."""
    tree = as_run(run)
    wall = default_wall(tree) if wall is None else wall
    w, a = wall_index(tree, wall), _axis(axis)
    h = group(tree, "history")
    s = -h["wall_displacement"].isel(wall=w, xyz=a).load()
    s = s.drop_vars([c for c in s.coords if c not in ("time", "step")])
    out = _series(s, "settlement", "m", f"settlement of wall '{wall_names(tree)[w]}' "
                  f"(displacement along -{'xyz'[a]})")
    out.attrs["wall"] = wall_names(tree)[w]
    return out


def load(run, wall=None, axis="z"):
    """Load [N] on the bed vs time: the history ``load`` where a loading operation recorded
    it (finite values), else the force of the spheres on the wall along ``+axis``."""
    tree = as_run(run)
    wall = default_wall(tree) if wall is None else wall
    w, a = wall_index(tree, wall), _axis(axis)
    h = group(tree, "history")
    rec = h["load"].load() if "load" in h else None
    if rec is not None and rec.size and np.all(np.isfinite(rec.values)):
        f = rec
        src = "history load"
    else:
        f = h["wall_force"].isel(wall=w, xyz=a).load()
        src = f"force of the spheres on wall '{wall_names(tree)[w]}' along +{'xyz'[a]}"
    f = f.drop_vars([c for c in f.coords if c not in ("time", "step")])
    out = _series(f, "load", "N", "load on the bed")
    out.attrs["source"] = src
    return out


def _scene_frequency(run, wall):
    for w in scene(run).get("walls", []):
        if w.get("name") == wall:
            m = w.get("motion", {})
            for key in ("frequency",):
                if key in m:
                    return float(m[key])
            if "load" in w and "frequency" in w["load"]:
                return float(w["load"]["frequency"])
    return None


def estimate_frequency(t, f):
    """Frequency [Hz] of a periodic load from its upward crossings of the mean load."""
    t, f = np.asarray(t, float), np.asarray(f, float)
    if len(t) < 4 or np.ptp(f) == 0:
        return None
    g = f - 0.5 * (f.max() + f.min())
    up = np.flatnonzero((g[:-1] < 0) & (g[1:] >= 0))
    if len(up) < 2:
        return None
    # the crossing instants by linear interpolation between the two samples
    tc = t[up] - g[up] * (t[up + 1] - t[up]) / (g[up + 1] - g[up])
    return (len(tc) - 1) / (tc[-1] - tc[0])


def cycles(run, wall=None, axis="z", frequency=None, start=None, area=None, depth=None):
    """Per-cycle settlement and elasticity of a cyclically loaded wall, as a Dataset along
    ``cycle`` (N = 1, 2, ...; coordinate) with variables (units in attrs):

    ``t_peak`` [s], ``permanent`` [m], ``total`` [m] (settlement at peak load), ``resilient``
    [m], ``load_amplitude`` [N], ``stiffness`` [N/m], ``modulus`` [Pa] (see the module text).

    ``frequency`` [Hz]: the load frequency; default the wall motion's in the scene, else
    estimated from the load's mean crossings. ``start`` [s]: when loading begins (default the
    first sample). ``area`` [m^2]: loaded area (default the wall mesh's footprint normal to
    ``axis``); ``depth`` [m]: bed depth (default the sphere bed's height at the first frame).
    """
    tree = as_run(run)
    wall = default_wall(tree) if wall is None else wall
    name = wall_names(tree)[wall_index(tree, wall)]
    s = settlement(tree, name, axis)
    F = load(tree, name, axis)
    t = s["time"].values
    sv, fv = s.values, F.values
    keep = np.ones(len(t), bool) if start is None else t >= float(start)
    t, sv, fv = t[keep], sv[keep], fv[keep]
    if frequency is None:
        frequency = _scene_frequency(tree, name) or estimate_frequency(t, fv)
    if area is None:
        area = footprint_area(tree, name, axis)
    if depth is None:
        depth = bed_depth(tree, axis)
    rows = []
    if frequency and len(t) >= 3:
        period = 1.0 / float(frequency)
        t0 = t[0]
        k = np.floor((t - t0) / period + 1e-9).astype(np.int64)
        peaks = []
        for n in range(int(k.max()) + 1):
            idx = np.flatnonzero(k == n)
            if len(idx):
                peaks.append(idx[np.argmax(fv[idx])])
        # valleys: before the first peak, between peaks, after the last peak
        bounds = [0] + peaks + [len(t) - 1]
        valleys = []
        for lo, hi in zip(bounds[:-1], bounds[1:]):
            seg = np.arange(lo, hi + 1)
            valleys.append(seg[np.argmin(fv[seg])])
        for n, p in enumerate(peaks):
            v0, v1 = valleys[n], valleys[n + 1]
            if not (v0 < p < v1):
                continue       # an unfinished cycle (no unloading seen yet) or no valley
            s_r = sv[p] - 0.5 * (sv[v0] + sv[v1])
            dF = fv[p] - 0.5 * (fv[v0] + fv[v1])
            rows.append((n + 1, t[p], sv[v1], sv[p], s_r, dF))
    a = np.array(rows, float).reshape(-1, 6)
    N = a[:, 0].astype(np.int64)
    with np.errstate(divide="ignore", invalid="ignore"):
        stiff = a[:, 5] / a[:, 4]
        mod = (a[:, 5] / area) / (a[:, 4] / depth) if area and depth else np.full(len(a), np.nan)

    def var(x, units, long_name):
        return xr.DataArray(x, dims="cycle", attrs={"units": units, "long_name": long_name})

    ds = xr.Dataset(
        {"t_peak": var(a[:, 1], "s", "time of the peak load"),
         "permanent": var(a[:, 2], "m", "permanent settlement after the cycle (unloaded)"),
         "total": var(a[:, 3], "m", "settlement at the peak load"),
         "resilient": var(a[:, 4], "m", "resilient (recoverable) displacement"),
         "load_amplitude": var(a[:, 5], "N", "load amplitude, peak minus unloaded"),
         "stiffness": var(stiff, "N/m", "resilient stiffness load_amplitude/resilient"),
         "modulus": var(mod, "Pa", "resilient (effective) modulus (dF/A)/(s_r/H)")},
        coords={"cycle": ("cycle", N, {"units": "1", "long_name": "load cycle N"})})
    ds.attrs = {"wall": name, "axis": "xyz"[_axis(axis)], "frequency": float(frequency or 0.0),
                "frequency_units": "Hz", "area": float(area or np.nan), "area_units": "m^2",
                "depth": float(depth or np.nan), "depth_units": "m"}
    return ds


def settlement_fit(c, n_min=1):
    """Least-squares fit ``S = a + b ln N`` of the permanent settlement per cycle.

    ``c``: the Dataset of `cycles` (or a run, from which `cycles` is computed with its
    defaults). Returns a Dataset of scalars ``a`` [m], ``b`` [m], ``r2`` [1], ``rmse`` [m]
    and ``n`` (cycles used, those with N >= n_min)."""
    if not isinstance(c, xr.Dataset) or "permanent" not in c:
        c = cycles(c)
    N = c["cycle"].values
    S = c["permanent"].values
    m = (N >= n_min) & np.isfinite(S)
    N, S = N[m], S[m]
    if len(N) < 2:
        a = b = r2 = rmse = np.nan
    else:
        X = np.column_stack([np.ones(len(N)), np.log(N)])
        (a, b), *_ = np.linalg.lstsq(X, S, rcond=None)
        res = S - (a + b * np.log(N))
        rmse = float(np.sqrt(np.mean(res ** 2)))
        tot = float(np.sum((S - S.mean()) ** 2))
        r2 = 1.0 - float(np.sum(res ** 2)) / tot if tot > 0 else 1.0
    return xr.Dataset({"a": ((), float(a), {"units": "m", "long_name": "S at N = 1"}),
                       "b": ((), float(b), {"units": "m", "long_name": "settlement per e-fold of N"}),
                       "r2": ((), float(r2), {"units": "1", "long_name": "coefficient of determination"}),
                       "rmse": ((), float(rmse), {"units": "m", "long_name": "rms residual"}),
                       "n": ((), int(len(N)), {"units": "1", "long_name": "cycles fitted"})},
                      attrs={"model": "S = a + b ln N"})


def settlement_per_cycle(run, **kw):
    """The permanent settlement [m] vs load cycle N (a DataArray; `cycles` arguments)."""
    return cycles(run, **kw)["permanent"]


def resilient_modulus(run, **kw):
    """The resilient (effective) modulus [Pa] per load cycle (`cycles` arguments)."""
    return cycles(run, **kw)["modulus"]


# ------------------------------------------------------------------------ geometry helpers
def footprint_area(run, wall, axis="z"):
    """Area [m^2] of a mesh wall projected on the plane normal to ``axis`` (for a closed mesh
    half the total, i.e. the footprint); None for a plane or an unknown wall."""
    a = _axis(axis)
    for w in scene(run).get("walls", []):
        if w.get("name") != wall or w.get("type") != "mesh" or "vertices" not in w:
            continue
        v = np.asarray(w["vertices"], float)
        tri = np.asarray(w["triangles"], np.int64)
        e1, e2 = v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]]
        proj = 0.5 * np.abs(np.cross(e1, e2)[:, a])
        edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
        _, counts = np.unique(edges, axis=0, return_counts=True)
        closed = bool(np.all(counts == 2))
        return float(proj.sum() / (2.0 if closed else 1.0))
    return None


def bed_depth(run, axis="z", frame=0):
    """Height [m] of the sphere bed along ``axis`` at a frame: max(x + r) - min(x - r)."""
    ds = frames(run)
    if ds.sizes.get("frame", 0) == 0 or ds.sizes.get("sphere", 0) == 0:
        return None
    x = ds["position"].isel(frame=frame, xyz=_axis(axis)).values
    r = ds["radius"].values
    return float(np.max(x + r) - np.min(x - r))
