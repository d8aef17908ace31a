"""Sleeper settlement, load cycles, permanent and resilient displacement, resilient modulus.

The one definition of each of these quantities: the demo, the report, the ``.ballast``
accessor, ``ballast study`` and sweep outputs all call the functions here.

All of it comes from the ``history`` group (dense time series of wall displacement and force),
so no frame is read, and from the root attribute ``cyclic_test`` (JSON) when a cyclic box
test wrote one (`analysis.io.stored_test`). Sign conventions: the settlement of a wall is its
displacement along ``-axis`` (down for ``axis="z"``), positive when it sinks; the load on the
bed is the force the spheres exert on the wall along ``+axis`` (it pushes a sleeper up), or
the history ``load`` when a loading operation recorded it.

Zero of settlement. Where the run says when seating ended (``cyclic_test`` ``t0`` [s]: the
servo has pressed the sleeper onto the bed until it carries the program's starting load), the
settlement is zero at t0, as lab practice zeroes after a seating load; otherwise it is zero at
the first history sample. The ``zero`` attribute of every result says which. Descent from
first contact (the sleeper starts 0.1 mm above the highest stone under it) is
``settlement_total = seating + permanent``, with ``seating`` the descent from the first sample
to t0.

Cycles. A cycle N (1, 2, ...) is valley -> peak -> valley of the load, in windows that start
at t0 (or ``start``): the peak of cycle N is the largest load in the window
``[t0 + (N-1)/f, t0 + N/f)`` and its valleys are the smallest load between consecutive peaks
(the first valley from t0 on). A cycle is ``complete`` when the history reaches the end of
its window (to half a sample) and shows valley, peak, valley; an incomplete one (a run
stopped mid-cycle) is listed with ``complete = False`` and NaN where a valley is missing. A
window of fewer than 3 samples is not a cycle, and with a ``cyclic_test`` attribute no cycle
beyond its ``cycles`` count is listed. Then, per cycle,

* permanent displacement ``s_p(N)`` = settlement at the valley after the peak (unloaded);
* resilient displacement ``s_r(N) = s(peak) - (s(valley before) + s(valley after)) / 2``,
  the recoverable part: measured against the chord between the two unloaded states, it does
  not count the permanent drift accumulated inside the cycle (exactly so for a drift linear
  in time);
* load amplitude ``dF(N) = F(peak) - (F(valley before) + F(valley after)) / 2`` [N];
* bed stiffness ``k(N) = dF / s_r`` [N/m] (NaN where s_r <= 0: the bed gave way within the
  cycle, so the peak does not stand above the chord) and resilient (effective) modulus
  ``E_r(N) = (dF / A) / (s_r / H)`` [Pa], with A the loaded area and H the bed depth
  (stress amplitude over resilient strain, the box-test counterpart of a cyclic triaxial
  test's ``M_r = dq / eps_r``; docs/analysis.md): both from
  ``cyclic_test`` (``sleeper_area``; ``bed_depth``, floor to the sleeper's bottom at the
  start) when present, else the wall mesh's footprint and the sphere bed's height at the
  first frame;
* tracking error: ``RMS(F - L) / (max L - min L)`` over the cycle's window (both ends
  included), F the measured force on the wall, L the recorded target load (NaN when no load
  was recorded).

>>> c = cycles("run.h5", wall="sleeper")                     # doctest: +SKIP
>>> fit = settlement_fit(c)            # S = a + b ln N      # doctest: +SKIP
>>> float(fit["b"]), fit["b"].attrs["units"]                 # doctest: +SKIP
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import xarray as xr

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from .io import Run

from .io import (CYCLIC_TEST, along_time, as_run, frames, group, scene, stored_test,
                 wall_index, wall_names)

_AXES = {"x": 0, "y": 1, "z": 2}


def _axis(axis):
    if isinstance(axis, str):
        if axis not in _AXES:
            raise ValueError(f"axis must be 'x', 'y' or 'z', got {axis!r}")
        return _AXES[axis]
    return int(axis)


def default_wall(run: Run) -> str:
    """The wall a settlement refers to when none is named: the ``cyclic_test``'s sleeper
    wall, else 'sleeper' if there is one, else the first moving wall of the scene, else the
    last wall."""
    return _default_wall(as_run(run))


def _default_wall(run):
    names = wall_names(run)
    info = stored_test(run, CYCLIC_TEST) or {}
    if info.get("sleeper_wall") in names:
        return info["sleeper_wall"]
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


def _cyclic_test(tree, wall):
    """The ``cyclic_test`` description of the run if it is about wall ``wall``, else {}."""
    info = stored_test(tree, CYCLIC_TEST) or {}
    return info if info.get("sleeper_wall", wall) == wall else {}


def settlement(run: Run, wall: str | int | None = None, axis: str = "z") -> xr.DataArray:
    """Settlement [m] of a wall vs time: its displacement along ``-axis`` (positive down for
    "z"), one value per history sample, along ``time`` [s] (its index, `analysis.io.along_time`;
    ``sample`` and ``step`` are coordinates beside it); zero at the end of seating where the
    run's ``cyclic_test`` gives it (t0), else at the first sample (attrs ``zero``,
    ``zero_time`` [s])."""
    tree = as_run(run)
    wall = _default_wall(tree) if wall is None else wall
    w, a = wall_index(tree, wall), _axis(axis)
    name = wall_names(tree)[w]
    h = group(tree, "history")
    s = -h["wall_displacement"].isel(wall=w, xyz=a).load()
    s = s.drop_vars([c for c in s.coords if c not in ("time", "step")])
    t = s["time"].values
    t0 = _cyclic_test(tree, name).get("t0")
    if t0 is not None and len(t):
        zero = f"end of seating (cyclic_test t0 = {float(t0):.6g} s)"
        s = s - float(np.interp(float(t0), t, s.values))
    elif len(t):
        t0 = float(t[0])
        zero = f"first history sample (t = {t0:.6g} s)"
        s = s - float(s.values[0])
    else:
        zero = "no samples"
    out = _series(s, "settlement", "m", f"settlement of wall '{name}' "
                  f"(displacement along -{'xyz'[a]})")
    out.attrs.update(wall=name, zero=zero, zero_time=float("nan") if t0 is None else float(t0))
    return along_time(out, "sample")


def load(run: Run, wall: str | int | None = None, axis: str = "z") -> xr.DataArray:
    """Load [N] on the bed vs time: the history ``load`` where a loading operation recorded
    it (finite values), else the force of the spheres on the wall along ``+axis``; along
    ``time`` [s] as `settlement`."""
    tree = as_run(run)
    wall = _default_wall(tree) if wall is None else wall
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
    return along_time(out, "sample")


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


def estimate_frequency(t: ArrayLike, f: ArrayLike) -> float | None:
    """Frequency [Hz] of a periodic load from its upward crossings of the mean load; None
    with fewer than two crossings."""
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


def _measured_force(tree, w, a):
    return group(tree, "history")["wall_force"].isel(wall=w, xyz=a).values


def _recorded_load(tree):
    h = group(tree, "history")
    if "load" not in h:
        return None
    L = h["load"].values
    return L if L.size and np.all(np.isfinite(L)) else None


def cycles(run: Run, wall: str | int | None = None, axis: str = "z",
           frequency: float | None = None, start: float | None = None,
           area: float | None = None, depth: float | None = None) -> xr.Dataset:
    """Per-cycle settlement and elasticity of a cyclically loaded wall, as a Dataset along
    ``cycle`` (N = 1, 2, ...; coordinate) with variables (units in attrs; definitions in the
    module text):

    ``t_peak`` [s], ``permanent`` [m] (settlement at the valley after the peak, zero at t0),
    ``at_peak`` [m] (settlement at peak load), ``resilient`` [m] (against the chord between
    the valleys), ``load_amplitude`` [N], ``stiffness`` [N/m], ``modulus`` [Pa],
    ``complete`` (bool), ``tracking_error`` [1], ``settlement_total`` [m] (descent from the
    first sample: seating + permanent) and ``settlement_stones`` [m] (settlement_total less
    the ``cyclic_test``'s ``sand_on_top``, the sand layer above the stones under the sleeper);
    scalar ``seating`` [m] (descent from the first sample to t0; 0 without ``cyclic_test``).

    Defaults from the run's ``cyclic_test`` where it has one, else: ``wall`` `default_wall`;
    ``frequency`` [Hz] the wall motion's in the scene, else estimated from the load's mean
    crossings; ``start`` [s] (first window) t0, else the first sample; ``area`` [m^2] the wall
    mesh's footprint normal to ``axis``; ``depth`` [m] the sphere bed's height at the first
    frame. Attributes: wall, axis, frequency, area, depth (with their sources), start, zero.
    """
    tree = as_run(run)
    wall = _default_wall(tree) if wall is None else wall
    w, ax = wall_index(tree, wall), _axis(axis)
    name = wall_names(tree)[w]
    test = _cyclic_test(tree, name)
    s = settlement(tree, name, axis)
    F = load(tree, name, axis)
    t_all = s["time"].values
    s_all, f_all = s.values, F.values
    if start is None:
        start = test.get("t0")
    start = float(t_all[0]) if start is None and len(t_all) else start
    keep = np.ones(len(t_all), bool) if start is None else t_all >= float(start) - 1e-12
    t, sv, fv = t_all[keep], s_all[keep], f_all[keep]
    src = {}
    if frequency is None:
        frequency, src["frequency"] = test.get("frequency"), "cyclic_test"
    if frequency is None:
        frequency, src["frequency"] = _scene_frequency(tree, name), "scene wall motion"
    if frequency is None:
        frequency, src["frequency"] = estimate_frequency(t, fv), "load mean crossings"
    if area is None:
        area, src["area"] = test.get("sleeper_area"), "cyclic_test sleeper_area"
    if area is None:
        area, src["area"] = footprint_area(tree, name, axis), "wall mesh footprint"
    if depth is None:
        depth, src["depth"] = test.get("bed_depth"), "cyclic_test bed_depth"
    if depth is None:
        depth, src["depth"] = bed_depth(tree, axis), "sphere bed height at the first frame"
    n_max = test.get("cycles")
    seating = float(-s_all[0]) if test.get("t0") is not None and len(s_all) else 0.0
    sand_on_top = float(test.get("sand_on_top", 0.0) or 0.0)
    fm = _measured_force(tree, w, ax)
    L = _recorded_load(tree)
    rows = []
    if frequency and len(t) >= 3:
        period = 1.0 / float(frequency)
        t0 = float(start)
        dts = np.diff(t)
        half = 0.5 * float(np.median(dts)) if len(dts) else 0.0
        k = np.floor((t - t0) / period + 1e-9).astype(np.int64)
        wins = [np.flatnonzero(k == n) for n in range(int(k.max()) + 1)]
        peaks = [idx[np.argmax(fv[idx])] if len(idx) else -1 for idx in wins]
        # valleys: from t0 to the first peak, between peaks, after the last peak (all
        # windows, listed or not, so a valley never reaches past the next cycle's peak)
        pk = [p for p in peaks if p >= 0]
        bounds = [0] + pk + [len(t) - 1]
        val = [lo + int(np.argmin(fv[lo:hi + 1])) for lo, hi in zip(bounds[:-1], bounds[1:])]
        before = {p: val[j] for j, p in enumerate(pk)}
        after = {p: val[j + 1] for j, p in enumerate(pk)}
        for n, (idx, p) in enumerate(zip(wins, peaks)):
            if n_max is not None and n >= int(n_max):
                break
            if len(idx) < 3:
                continue
            v0, v1 = before[p], after[p]
            ok0, ok1 = v0 < p, v1 > p
            nan = float("nan")
            s_p = sv[v1] if ok1 else nan
            s_r = sv[p] - 0.5 * (sv[v0] + sv[v1]) if ok0 and ok1 else nan
            dF = fv[p] - 0.5 * (fv[v0] + fv[v1]) if ok0 and ok1 else nan
            reached = t[-1] >= t0 + (n + 1) * period - half - 1e-12
            complete = bool(reached and ok0 and ok1)
            track = nan
            if L is not None:
                # as the servo is judged: both window ends included
                sel = ((t_all >= t0 + n * period - 1e-12) &
                       (t_all <= t0 + (n + 1) * period + 1e-12))
                Li = L[sel]
                track = float(np.sqrt(np.mean((fm[sel] - Li) ** 2)) / max(np.ptp(Li), 1e-300))
            rows.append((n + 1, t[p], s_p, sv[p], s_r, dF, complete, track))
    a = np.array([r[:6] + r[7:] for r in rows], float).reshape(-1, 7)
    done = np.array([r[6] for r in rows], bool)
    N = a[:, 0].astype(np.int64)
    with np.errstate(divide="ignore", invalid="ignore"):
        # no stiffness where the peak does not stand above the chord (a bed giving way
        # within the cycle, typically the first): NaN, not a negative modulus
        rebound = np.where(a[:, 4] > 0, a[:, 4], np.nan)
        stiff = a[:, 5] / rebound
        mod = (a[:, 5] / area) / (rebound / depth) if area and depth else np.full(len(a), np.nan)

    def var(x, units, long_name):
        return xr.DataArray(x, dims="cycle", attrs={"units": units, "long_name": long_name})

    zero = s.attrs["zero"]
    ds = xr.Dataset(
        {"t_peak": var(a[:, 1], "s", "time of the peak load"),
         "permanent": var(a[:, 2], "m", f"permanent settlement after the cycle (unloaded), "
                          f"zero at the {zero}"),
         "at_peak": var(a[:, 3], "m", "settlement at the peak load"),
         "resilient": var(a[:, 4], "m", "resilient (recoverable) displacement, peak against "
                          "the chord between the valleys"),
         "load_amplitude": var(a[:, 5], "N", "load amplitude, peak minus unloaded"),
         "stiffness": var(stiff, "N/m", "resilient stiffness load_amplitude/resilient"),
         "modulus": var(mod, "Pa", "resilient (effective) modulus (dF/A)/(s_r/H)"),
         "complete": var(done, "1", "the history covers the whole cycle"),
         "tracking_error": var(a[:, 6], "1", "RMS(F - L) / (max L - min L) over the cycle"),
         "settlement_total": var(a[:, 2] + seating, "m",
                                 "descent from the first sample (seating + permanent)"),
         "settlement_stones": var(a[:, 2] + seating - sand_on_top, "m",
                                  "settlement_total less the sand above the stones"),
         "seating": ((), seating, {"units": "m", "long_name": "descent from the first "
                                   "sample to the end of seating"})},
        coords={"cycle": ("cycle", N, {"units": "1", "long_name": "load cycle N"})})
    ds.attrs = {"wall": name, "axis": "xyz"[ax], "frequency": float(frequency or 0.0),
                "frequency_units": "Hz", "area": float(area or np.nan), "area_units": "m^2",
                "depth": float(depth or np.nan), "depth_units": "m",
                "start": float("nan") if start is None else float(start), "start_units": "s",
                "zero": zero, "sand_on_top": sand_on_top,
                **{f"{k}_source": v for k, v in src.items()}}
    return ds


def final_settlement(run: Run, measure: str = "permanent", **kw: Any) -> xr.DataArray:
    """The settlement [m] after the last complete cycle (`cycles` arguments); ``measure``
    one of ``permanent`` (from t0), ``settlement_total`` (from first contact),
    ``settlement_stones``. NaN when no cycle is complete. A sweep output
    (``function = "analysis.settlement:final_settlement"``)."""
    c = cycles(run, **kw)
    v = c[measure].where(c["complete"], drop=True)
    val = float(v.values[-1]) if v.size else float("nan")
    return xr.DataArray(val, attrs={"units": "m", "long_name": f"{measure} after the last "
                                    f"complete cycle", "zero": c.attrs["zero"]})


def cycle_lines(c: xr.Dataset) -> list[str]:
    """The per-cycle table of a `cycles` Dataset as text lines, as the demo prints it and the
    report shows it: a line of definitions, then per cycle the permanent settlement [mm] and
    the resilient modulus [MPa] and the servo's tracking error [%] (an incomplete cycle marked
    so)."""
    lines = [f"settlement: zero at the {c.attrs['zero']}, at the unloaded valley after each "
             f"cycle; resilient modulus (dF/A)/(s_r/H), s_r against the chord between the "
             f"valleys, A = {c.attrs['area']:.4g} m^2, H = {c.attrs['depth']:.4g} m; tracking "
             f"error RMS(F - L) / (max L - min L) over the cycle; seating "
             f"{1e3 * float(c['seating']):.3f} mm before t0"]
    for n, s, e, te, ok in zip(c["cycle"].values, c["permanent"].values, c["modulus"].values,
                               c["tracking_error"].values, c["complete"].values):
        mod = f"{e / 1e6:8.2f} MPa" if np.isfinite(e) else "     n/a"
        trk = f"{100 * te:5.2f} %" if np.isfinite(te) else "  n/a"
        lines.append(f"cycle {int(n):3d}: settlement {s * 1e3:7.3f} mm, resilient modulus "
                     f"{mod}, tracking error {trk}" + ("" if ok else "  (incomplete cycle)"))
    return lines


def settlement_fit(c: xr.Dataset | Run, n_min: int = 1) -> xr.Dataset:
    """Least-squares fit ``S = a + b ln N`` of the permanent settlement per cycle.

    ``c``: the Dataset of `cycles` (or a run, from which `cycles` is computed with its
    defaults). Returns a Dataset of scalars ``a`` [m], ``b`` [m], ``r2`` [1], ``rmse`` [m]
    and ``n`` (cycles used: the complete ones with N >= n_min)."""
    if not isinstance(c, xr.Dataset) or "permanent" not in c:
        c = cycles(c)
    N = c["cycle"].values
    S = c["permanent"].values
    m = (N >= n_min) & np.isfinite(S)
    if "complete" in c:
        m &= c["complete"].values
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


def settlement_per_cycle(run: Run, **kw: Any) -> xr.DataArray:
    """The permanent settlement [m] vs load cycle N (a DataArray; `cycles` arguments)."""
    return cycles(run, **kw)["permanent"]


def resilient_modulus(run: Run, **kw: Any) -> xr.DataArray:
    """The resilient (effective) modulus [Pa] per load cycle (`cycles` arguments)."""
    return cycles(run, **kw)["modulus"]


# ------------------------------------------------------------------------ geometry helpers
def footprint_area(run: Run, wall: str | int, axis: str = "z") -> float | None:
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


def bed_depth(run: Run, axis: str = "z", frame: int = 0) -> float | None:
    """Height [m] of the sphere bed along ``axis`` at a frame: max(x + r) - min(x - r)."""
    ds = frames(run)
    if ds.sizes.get("frame", 0) == 0 or ds.sizes.get("sphere", 0) == 0:
        return None
    x = ds["position"].isel(frame=frame, xyz=_axis(axis)).values
    r = ds["radius"].values
    return float(np.max(x + r) - np.min(x - r))
