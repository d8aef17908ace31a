"""Cyclic triaxial test: strains, permanent strain and resilient modulus per cycle, lateral stress.

The one definition of each of these quantities for a run of `ballast.scenes.triaxial` (root
attribute ``triaxial_test``, docs/run-file.md "Test descriptions"). The per-cycle quantities
reuse the cycle segmentation of `analysis.settlement.cycles` (valleys, peaks, resilient
displacement against the chord, tracking error), with the platen as the loaded wall.

Zero of strain: the end of the isotropic consolidation (``t_consolidated``), as in the lab;
compression is positive.

* specimen height ``H(t)`` [m] = ``platen_start`` + top platen displacement - bottom platen
  displacement (history, every sample); ``H_c`` = H at ``t_consolidated``;
* axial strain ``eps_a(t) = (H_c - H(t)) / H_c`` per history sample;
* envelope (per frame): the side between the platens cut into the test's membrane cells
  (``n_theta`` sectors by ``n_z`` rings); in each cell the largest ``rho + a`` (distance from
  the axis of a sphere's outer point) of the spheres whose centre lies in it; an empty cell
  takes the mean of its ring. Volume ``V = sum(outer^2 / 2 dtheta dz)``;
* volumetric strain ``eps_v = (V_c - V) / V_c`` per frame (the envelope needs positions, which
  only frames hold), V_c interpolated at ``t_consolidated``;
* per cycle N (`analysis.settlement.cycles`, windows from ``t0``): permanent axial strain
  ``eps_p(N)`` = axial strain at the valley after the peak; permanent volumetric strain = eps_v
  at the cycle's end ``t0 + N / f`` (the load minimum), interpolated between frames;
  resilient axial strain ``eps_r = s_r / H_c`` (s_r against the chord between the valleys);
  resilient modulus ``M_r = dq / eps_r`` with ``dq = dF / A0`` (settlement.cycles' modulus with
  A0 and H_c); tracking error ``RMS(F - L) / (max L - min L)`` over the cycle (settlement's);
* lateral stress per height band and frame: the outward radial force the band's spheres put
  on the membrane, ``sum_i (sum of contact forces on i) . e_rho(i)`` over the spheres whose
  centre lies in the band (contacts of the frame; wall contacts included), over the band's
  envelope area ``sum(outer dtheta dz)``. In statics the contact forces on a sphere balance
  its weight (vertical) and the membrane force, so this is the pressure the specimen carries
  at the membrane; it differs from the applied one by the stones' radial inertia and by empty
  cells. A clump (``body_of``) is one stone: its members' contact forces are summed (the
  forces between its members are internal), and the sum is projected on the resultant
  direction of the membrane's normals at its membrane members (the outermost sphere of a
  cell, weighted as the membrane weights them: outer radius times the ring's empty-cell
  factor) and shared among those members' bands in those weights; in statics that is the
  membrane force on the clump, whatever the number of cells it spans. A clump with no member
  on the membrane contributes its force along e_rho at its centroid, in its centroid's band.

>>> eps = permanent_axial_strain("triaxial.h5", 10)       # doctest: +SKIP
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import xarray as xr

from . import settlement as _settlement
from .io import (TRIAXIAL_TEST, along_time, as_run, frame_contacts, frames, group, n_frames, source_of,
                 stored_test, wall_index)

if TYPE_CHECKING:
    from .io import Run


def test_info(run: Run) -> dict:
    """The run's ``triaxial_test`` description; ValueError if it has none."""
    info = stored_test(run, TRIAXIAL_TEST)
    if info is None:
        raise ValueError(f"run file '{source_of(run)}' has no '{TRIAXIAL_TEST}' attribute: "
                         "not a run of ballast.scenes.triaxial, or the test did not finish (a "
                         "killed run gets it from its checkpoint with "
                         "ballast.scenes.triaxial.recover_description)")
    return info


test_info.__test__ = False  # type: ignore[attr-defined]  # not a pytest test (its name)


def specimen_height(run: Run) -> xr.DataArray:
    """Specimen height H [m] (top platen above the bottom one) per history sample, along
    ``time`` [s] (`analysis.io.along_time`)."""
    tree = as_run(run)
    info = test_info(tree)
    h = group(tree, "history")
    d = h["wall_displacement"].isel(xyz=2)
    top = d.isel(wall=wall_index(tree, info["platen_wall"])).values
    bot = d.isel(wall=wall_index(tree, info["bottom_wall"])).values
    H = xr.DataArray(float(info["platen_start"]) + top - bot, dims="sample",
                     coords={"time": ("sample", h["time"].values)},
                     attrs={"units": "m", "long_name": "specimen height between the platens"})
    return along_time(H.rename("height"), "sample")


def _consolidated_height(run, info=None):
    info = info or test_info(run)
    H = specimen_height(run)
    return float(np.interp(float(info["t_consolidated"]), H["time"].values, H.values))


def axial_strain(run: Run) -> xr.DataArray:
    """Axial strain [1] per history sample, compression positive, zero at the end of the
    consolidation (``t_consolidated``)."""
    tree = as_run(run)
    H = specimen_height(tree)
    hc = _consolidated_height(tree)
    out = ((hc - H) / hc).rename("axial_strain")
    out.attrs = {"units": "1", "long_name": "axial strain (H_c - H) / H_c, compression +",
                 "zero": "end of consolidation", "H_c": hc, "H_c_units": "m"}
    return out


def _cells(x, r, zb, zt, n_theta, n_z):
    """Outer radius [m] of each membrane cell (n_z, n_theta) (empty cells: their ring's mean)
    and each sphere's ring (-1 outside the platens' span: clipped to the end rings)."""
    rho = np.hypot(x[:, 0], x[:, 1])
    outer = rho + r
    it = np.clip(np.floor((np.arctan2(x[:, 1], x[:, 0]) + math.pi) / (2 * math.pi)
                          * n_theta).astype(np.int64), 0, n_theta - 1)
    iz = np.clip(np.floor((x[:, 2] - zb) / (zt - zb) * n_z).astype(np.int64), 0, n_z - 1)
    cell = np.full(n_z * n_theta, -np.inf)
    np.maximum.at(cell, iz * n_theta + it, outer)
    cell = cell.reshape(n_z, n_theta)
    for k in range(n_z):
        row = cell[k]
        bad = ~np.isfinite(row)
        if bad.all():
            row[:] = 0.0
        elif bad.any():
            row[bad] = row[~bad].mean()
    return cell, iz, rho


def _frame_geometry(run, info):
    """Per frame: time, platen heights (bottom, top) [m], positions, radii."""
    ds = frames(run)
    wp = ds["wall_position"].isel(xyz=2).values
    kb = wall_index(run, info["bottom_wall"])
    kt = wall_index(run, info["platen_wall"])
    return (ds["time"].values, wp[:, kb], wp[:, kt], ds["position"], ds["radius"].values)


def envelope(run: Run) -> xr.Dataset:
    """Per frame: specimen ``volume`` [m^3] of the envelope and ``radius`` [m] per ring
    (``time``, ``ring``; `analysis.io.along_time`), the mean outer radius of the ring's cells
    (module text)."""
    tree = as_run(run)
    info = test_info(tree)
    m = info["membrane"]
    nt, nz = int(m["n_theta"]), int(m["n_z"])
    t, zb, zt, pos, r = _frame_geometry(tree, info)
    vol = np.zeros(len(t))
    rad = np.zeros((len(t), nz))
    dth = 2 * math.pi / nt
    for f in range(len(t)):
        cell, _, _ = _cells(pos.isel(frame=f).values, r, zb[f], zt[f], nt, nz)
        dz = (zt[f] - zb[f]) / nz
        vol[f] = float(np.sum(0.5 * cell ** 2) * dth * dz)
        rad[f] = cell.mean(axis=1)
    return xr.Dataset({"volume": (("frame",), vol, {"units": "m^3", "long_name":
                                                    "volume inside the envelope"}),
                       "radius": (("frame", "ring"), rad, {"units": "m", "long_name":
                                                           "mean outer radius of the ring"})},
                      coords={"time": ("frame", t, {"units": "s"})}).pipe(along_time, "frame")


def volumetric_strain(run: Run) -> xr.DataArray:
    """Volumetric strain [1] per frame (along ``time`` [s], `analysis.io.along_time`),
    compression positive, zero at the end of the consolidation (V_c interpolated between the
    frames around it)."""
    tree = as_run(run)
    info = test_info(tree)
    env = envelope(tree)
    t, v = env["time"].values, env["volume"].values
    vc = float(np.interp(float(info["t_consolidated"]), t, v))
    out = xr.DataArray((vc - v) / vc, dims="frame", coords={"time": ("frame", t)},
                       name="volumetric_strain",
                       attrs={"units": "1", "long_name": "volumetric strain (V_c - V) / V_c, "
                              "compression +", "zero": "end of consolidation", "V_c": vc,
                              "V_c_units": "m^3"})
    return along_time(out, "frame")


def lateral_stress(run: Run, start: float | None = None, end: float | None = None
                   ) -> xr.DataArray:
    """Lateral (radial) stress [Pa] the specimen carries at the membrane, per frame and height
    band (``time``, ``band``; band 0 at the bottom; `analysis.io.along_time`), as defined in
    the module text; only the frames with ``start <= time <= end`` [s] where given."""
    tree = as_run(run)
    info = test_info(tree)
    m = info["membrane"]
    nt, nz, nb = int(m["n_theta"]), int(m["n_z"]), int(info["bands"])
    per = nz // nb
    t, zb, zt, pos, r = _frame_geometry(tree, info)
    keep = np.ones(len(t), bool)
    if start is not None:
        keep &= t >= float(start) - 1e-12
    if end is not None:
        keep &= t <= float(end) + 1e-12
    idx = np.flatnonzero(keep)
    n = len(r)
    ds = frames(tree)
    body = ds["body_of"].values.astype(np.int64) if "body_of" in ds else None
    if body is not None and not (body >= 0).any():
        body = None
    bpos = ds["body_position"].values if body is not None else None
    out = np.full((len(idx), nb), np.nan)
    dth = 2 * math.pi / nt
    for row, f in enumerate(idx):
        x = pos.isel(frame=f).values
        cell, iz, rho = _cells(x, r, zb[f], zt[f], nt, nz)
        c = frame_contacts(tree, int(f))
        i, j = c["i"].values, c["j"].values
        fc = c["normal_force"].values + c["tangential_force"].values
        net = np.zeros((n, 3))
        np.add.at(net, i, fc)
        s = j >= 0
        np.add.at(net, j[s], -fc[s])
        er = x[:, :2] / np.maximum(rho, 1e-300)[:, None]
        radial = np.sum(net[:, :2] * er, axis=1)
        dz = (zt[f] - zb[f]) / nz
        band = iz // per
        if body is not None and bpos is not None:
            radial, band = _body_radial(net, x, r, er, band, body, bpos[f], zb[f], zt[f],
                                        nt, nz, per)
        force = np.bincount(band, weights=radial, minlength=nb)
        area = cell.sum(axis=1).reshape(nb, per).sum(axis=1) * dth * dz
        out[row] = force / area
    ls = xr.DataArray(out, dims=("frame", "band"),
                      coords={"time": ("frame", t[idx]), "frame": ("frame", idx),
                              "band": np.arange(nb)},
                      name="lateral_stress",
                      attrs={"units": "Pa", "long_name": "outward radial force of the band's "
                             "spheres on the membrane over the band's envelope area",
                             "confining_pressure": float(info["confining_pressure"])})
    return along_time(ls, "frame")


def _skin(x, r, zb, zt, n_theta, n_z):
    """The membrane's spheres: per occupied cell the one whose outer point lies farthest from
    the axis (``ballast.scenes.triaxial.envelope_cells``' rule, ties to the higher index), and
    the ring factor ``n_theta / occupied cells of its ring``; returns (spheres, weights
    ``outer * factor`` [m]): the membrane force on each is p dtheta dz times its weight."""
    rho = np.hypot(x[:, 0], x[:, 1])
    outer = rho + r
    it = np.clip(np.floor((np.arctan2(x[:, 1], x[:, 0]) + math.pi) / (2 * math.pi)
                          * n_theta).astype(np.int64), 0, n_theta - 1)
    iz = np.clip(np.floor((x[:, 2] - zb) / (zt - zb) * n_z).astype(np.int64), 0, n_z - 1)
    cell = iz * n_theta + it
    order = np.lexsort((outer, cell))
    cs = cell[order]
    k = order[np.r_[cs[1:] != cs[:-1], True]]
    ring = cell[k] // n_theta
    occupied = np.bincount(ring, minlength=n_z)
    return k, outer[k] * (n_theta / occupied[ring])


def _body_radial(net, x, r, er, band, body, bpos, zb, zt, n_theta, n_z, per):
    """Per-sphere radial forces and bands with the clumps' members replaced by their bodies'
    (module text): a clump's net contact force F_b, projected on the resultant direction
    W_b = sum w_i e_rho(i) of its membrane members i (weights of `_skin`), is put on those
    members in proportion to w_i, ``(F_b . W_b) w_i / |W_b|^2``; a clump with no membrane
    member puts F_b . e_rho(centroid) on the band of its centroid."""
    radial = np.sum(net[:, :2] * er, axis=1)
    band = band.copy()
    mem = body >= 0
    nbody = len(bpos)
    radial[mem] = 0.0
    Fb = np.zeros((nbody, 2))
    np.add.at(Fb, body[mem], net[mem, :2])
    k, w = _skin(x, r, zb, zt, n_theta, n_z)
    on = body[k] >= 0
    k, w = k[on], w[on]
    b = body[k]
    W = np.zeros((nbody, 2))
    np.add.at(W, b, w[:, None] * er[k])
    W2 = np.sum(W * W, axis=1)
    radial[k] = np.sum(Fb[b] * W[b], axis=1) * w / W2[b]
    # clumps off the membrane: their first member carries the body's force and band
    skinned = np.zeros(nbody, bool)
    skinned[b] = True
    idx = np.flatnonzero(mem)
    first = idx[np.r_[True, body[idx][1:] != body[idx][:-1]]]
    free = first[~skinned[body[first]]]
    if len(free):
        bb = body[free]
        c = bpos[bb]
        rc = np.maximum(np.hypot(c[:, 0], c[:, 1]), 1e-300)
        radial[free] = np.sum(Fb[bb] * c[:, :2], axis=1) / rc
        band[free] = np.clip(np.floor((c[:, 2] - zb) / (zt - zb) * n_z).astype(np.int64), 0,
                             n_z - 1) // per
    return radial, band


def lateral_stress_error(run: Run, start: float | None = None, end: float | None = None
                         ) -> xr.DataArray:
    """Per band: the lateral stress averaged over the frames with ``start <= time <= end`` [s]
    (default: the second half of the consolidation) relative to sigma3', minus 1 [1]."""
    tree = as_run(run)
    info = test_info(tree)
    if start is None:
        start = 0.5 * (float(info["t_seat"]) + float(info["t_consolidated"]))
    if end is None:
        end = float(info["t_consolidated"])
    ls = lateral_stress(tree, start, end)
    if not ls.sizes["time"]:
        raise ValueError(f"no frame between t = {start:.6g} and {end:.6g} s")
    mean = ls.values.mean(axis=0)
    s3 = float(info["confining_pressure"])
    return xr.DataArray(mean / s3 - 1, dims="band", coords={"band": ls["band"].values},
                        name="lateral_stress_error",
                        attrs={"units": "1", "long_name": "mean lateral stress / sigma3' - 1",
                               "start": float(start), "end": float(end),
                               "frames": int(ls.sizes["time"])})


def cycles(run: Run) -> xr.Dataset:
    """Per load cycle N (coordinate ``cycle``): ``permanent_axial_strain``,
    ``permanent_volumetric_strain``, ``resilient_axial_strain`` [1], ``resilient_modulus``
    [Pa], ``deviator_amplitude`` [Pa], ``tracking_error`` [1] and ``complete`` (module text);
    the segmentation is `analysis.settlement.cycles`'."""
    tree = as_run(run)
    info = test_info(tree)
    hc = _consolidated_height(tree, info)
    f, t0 = float(info["frequency"]), float(info["t0"])
    c = _settlement.cycles(tree, wall=info["platen_wall"], frequency=f, start=t0,
                           area=float(info["area"]), depth=hc)
    c = c.isel(cycle=slice(0, int(info["cycles"])))
    s = _settlement.settlement(tree, info["platen_wall"])
    s_c = float(np.interp(float(info["t_consolidated"]), s["time"].values, s.values))
    N = c["cycle"].values
    eps_p = (c["permanent"].values - s_c) / hc
    ev = volumetric_strain(tree) if n_frames(tree) else None
    if ev is not None and ev.sizes["time"] >= 2:
        tend = t0 + N / f
        tv = ev["time"].values
        epv = np.where(tend <= tv[-1] + 1e-12, np.interp(tend, tv, ev.values), np.nan)
    else:
        epv = np.full(len(N), np.nan)

    def var(x, units, long_name):
        return xr.DataArray(np.asarray(x, float), dims="cycle",
                            attrs={"units": units, "long_name": long_name})

    ds = xr.Dataset(
        {"permanent_axial_strain": var(eps_p, "1", "axial strain at the valley after the "
                                       "peak, zero at the end of consolidation"),
         "permanent_volumetric_strain": var(epv, "1", "volumetric strain at the cycle's end "
                                            "(load minimum)"),
         "resilient_axial_strain": var(c["resilient"].values / hc, "1",
                                       "resilient axial strain s_r / H_c"),
         "resilient_modulus": var(c["modulus"].values, "Pa", "resilient modulus dq / eps_r"),
         "deviator_amplitude": var(c["load_amplitude"].values / float(info["area"]), "Pa",
                                   "dq = dF / A0, peak against the valleys"),
         "tracking_error": var(c["tracking_error"].values, "1",
                               "RMS(F - L) / (max L - min L) over the cycle"),
         "complete": xr.DataArray(c["complete"].values, dims="cycle",
                                  attrs={"units": "1", "long_name": "the history covers the "
                                         "whole cycle"})},
        coords={"cycle": ("cycle", N, {"units": "1", "long_name": "load cycle N"})})
    ds.attrs = {"H_c": hc, "H_c_units": "m", "area": float(info["area"]), "area_units": "m^2",
                "zero": "end of consolidation", "frequency": f, "frequency_units": "Hz",
                "t0": t0, "confining_pressure": float(info["confining_pressure"])}
    return ds


def permanent_axial_strain(run: Run, cycle: int | None = None) -> xr.DataArray:
    """Permanent axial strain [1] after load cycle ``cycle`` (N = 1, 2, ...), or per cycle
    (None): `cycles`' ``permanent_axial_strain``."""
    p = cycles(run)["permanent_axial_strain"]
    if cycle is None:
        return p
    if int(cycle) not in p["cycle"].values:
        raise ValueError(f"cycle {cycle} is not in the run (cycles "
                         f"{', '.join(str(int(n)) for n in p['cycle'].values)})")
    return p.sel(cycle=int(cycle))


def consolidation_state(run: Run) -> xr.Dataset:
    """At the end of the consolidation: ``axial_stress`` [Pa] (platen force / A0, mean over
    the second half of the consolidation) and ``lateral_stress`` [Pa] (mean over bands and
    the frames of that half), with sigma3' in the attributes."""
    tree = as_run(run)
    info = test_info(tree)
    a, b = (0.5 * (float(info["t_seat"]) + float(info["t_consolidated"])),
            float(info["t_consolidated"]))
    h = group(tree, "history")
    t = h["time"].values
    F = h["wall_force"].isel(wall=wall_index(tree, info["platen_wall"]), xyz=2).values
    sel = (t >= a) & (t <= b)
    sa = float(np.mean(F[sel])) / float(info["area"])
    err = lateral_stress_error(tree, a, b)
    sl = float(np.mean(err.values + 1)) * float(info["confining_pressure"])
    return xr.Dataset({"axial_stress": ((), sa, {"units": "Pa"}),
                       "lateral_stress": ((), sl, {"units": "Pa"})},
                      attrs={"confining_pressure": float(info["confining_pressure"]),
                             "start": a, "end": b})
