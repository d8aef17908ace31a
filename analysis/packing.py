"""Strains, porosity and coordination number, per frame.

Sign convention, for every strain of this package (here and `analysis.crushing`):
compression is positive, as in soil mechanics: ``eps_a = -(h - h0) / h0`` and
``eps_v = -(V - V0) / V0`` with ``h`` the specimen height and ``V`` its volume at a frame,
``h0``/``V0`` at the reference frame (default the first).

The height comes from two walls (``top`` and ``bottom``, distance of their reference points
along ``axis``) when they are given, else from the sphere extents ``max(x + r) - min(x - r)``;
the volume is the product of the extents along x, y and z (a box specimen). Porosity is
``1 - V_solid / V_box`` over a box, with V_solid the volume of the *union* of the spheres
inside the box (`union_volume_in_box`): overlapping clump members are counted once and the
parts of spheres outside the box are left out. Spheres wholly inside the box that overlap no
other sphere count exactly (4/3 pi r^3); the others are point-counted on a grid of cell
centres (spacing h, default a twentieth of their smallest radius), whose error is bounded by
the volume of the shells of half-width sqrt(3) h / 2 around their surfaces (the
``error_bound`` attribute, a hard bound, about 5.2 h / r of their volume); the error met is
far smaller, the cells' errors cancelling: for two overlapping spheres at r / h = 20, 3e-5
mean and 1.2e-3 worst over grid offsets (the grid-convergence data of docs/clumps.md).

Coordination number (mean contacts per particle) ``Z = 2 C / N`` counts the sphere-sphere
contacts C of the frame; contacts with walls are left out unless ``walls=True`` (then each
adds 1 to its sphere); with clumps, member spheres of one body are one particle and contacts
between members of the same body do not count.

Every result here is along ``time`` [s] (its index; `analysis.io.along_time`), with ``frame``
(the frame number) and ``step`` as coordinates, so ``.plot()`` draws it against time:

>>> z = coordination_number("run.h5")
>>> z.dims, z.attrs["long_name"]
(('time',), 'mean contacts per particle')
>>> int(z.sel(frame=3)["frame"]), z["time"].attrs["units"]
(3, 's')
"""
from __future__ import annotations

import numpy as np
import xarray as xr

from .io import along_time, as_run, frame_contacts, frames, n_frames, wall_index

_AXES = {"x": 0, "y": 1, "z": 2}


def _per_frame(values, tree, name, units, long_name, **attrs):
    ds = frames(tree)
    da = xr.DataArray(np.asarray(values, float), dims="frame",
                      coords={"time": ds["time"].load(), "step": ds["step"].load()},
                      name=name, attrs={"units": units, "long_name": long_name, **attrs})
    return along_time(da, "frame")


def _extent(ds, k, a):
    x = ds["position"].isel(frame=k, xyz=a).values
    r = ds["radius"].values
    return float(np.max(x + r) - np.min(x - r))


def height(run, axis="z", top=None, bottom=None):
    """Specimen height [m] per frame (walls ``top``/``bottom`` or sphere extents)."""
    tree = as_run(run)
    ds = frames(tree)
    a = _AXES[axis] if isinstance(axis, str) else int(axis)
    if top is not None and bottom is not None:
        wt, wb = wall_index(tree, top), wall_index(tree, bottom)
        wp = ds["wall_position"].isel(xyz=a)
        h = (wp.isel(wall=wt) - wp.isel(wall=wb)).values
        how = f"walls {top!r} - {bottom!r}"
    else:
        h = [_extent(ds, k, a) for k in range(ds.sizes["frame"])]
        how = "sphere extents"
    return _per_frame(np.abs(h), tree, "height", "m", f"specimen height along {'xyz'[a]}",
                      method=how)


def axial_strain(run, axis="z", top=None, bottom=None, reference=0):
    """Axial strain [1] per frame, compression positive, from `height`."""
    h = height(run, axis, top, bottom)
    h0 = float(h[reference])
    e = -(h - h0) / h0
    e.attrs = {"units": "1", "long_name": "axial strain (compression +)",
               "reference_frame": int(reference), "method": h.attrs["method"]}
    return e.rename("axial_strain")


def volume(run):
    """Box volume [m^3] of the sphere extents per frame."""
    tree = as_run(run)
    ds = frames(tree)
    v = [np.prod([_extent(ds, k, a) for a in range(3)]) for k in range(ds.sizes["frame"])]
    return _per_frame(v, tree, "volume", "m^3", "box volume of the sphere extents")


def volumetric_strain(run, reference=0):
    """Volumetric strain [1] per frame, compression positive, from `volume`."""
    v = volume(run)
    v0 = float(v[reference])
    e = -(v - v0) / v0
    e.attrs = {"units": "1", "long_name": "volumetric strain (compression +)",
               "reference_frame": int(reference)}
    return e.rename("volumetric_strain")


def union_volume_in_box(centers, radii, lo, hi, spacing=None, max_cells=50_000_000):
    """Volume [m^3] of the union of spheres (``centers`` (N, 3) [m], ``radii`` (N,) [m])
    inside the box ``lo``..``hi`` [m], and a hard bound on its error [m^3]: ``(V, bound)``.

    Spheres wholly inside that overlap no other sphere count exactly; the rest are
    point-counted on cell centres of a grid fitted to the box (spacing ``spacing`` [m], default
    a twentieth of their smallest radius, coarsened so the grid has at most ``max_cells``). A cell
    is misjudged only if a sphere surface crosses it, so the error is below the volume of the
    shells of half-width sqrt(3) h / 2 around those spheres' surfaces."""
    x = np.asarray(centers, float).reshape(-1, 3)
    r = np.asarray(radii, float).reshape(-1)
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    touches = np.all((x + r[:, None] > lo) & (x - r[:, None] < hi), axis=1)
    x, r = x[touches], r[touches]
    tol = 1e-9 * (r.max() if len(r) else 1.0)
    inside = np.all((x - r[:, None] >= lo - tol) & (x + r[:, None] <= hi + tol), axis=1)
    overlaps = np.zeros(len(r), bool)
    if len(r) > 1:
        from scipy.spatial import cKDTree
        pairs = cKDTree(x).query_pairs(2 * float(r.max()), output_type="ndarray")
        if len(pairs):
            i, j = pairs[:, 0], pairs[:, 1]
            d = np.linalg.norm(x[i] - x[j], axis=1)
            # touching (d = r_i + r_j to rounding) is not overlapping
            hit = d < (r[i] + r[j]) * (1 - 1e-9)
            overlaps[i[hit]] = True
            overlaps[j[hit]] = True
    exact = inside & ~overlaps
    vol = float(np.sum(4.0 / 3.0 * np.pi * r[exact] ** 3))
    g = ~exact
    if not g.any():
        return vol, 0.0
    xg, rg = x[g], r[g]
    h = float(spacing) if spacing else 0.05 * float(rg.min())
    size = hi - lo
    h = max(h, float(np.prod(size) / max_cells) ** (1 / 3))
    n = np.maximum(np.ceil(size / h).astype(np.int64), 1)
    step = size / n
    grid = np.zeros(tuple(n), bool)
    for c, rad in zip(xg, rg):
        a = np.clip(np.floor((c - rad - lo) / step - 0.5).astype(np.int64), 0, n)
        b = np.clip(np.ceil((c + rad - lo) / step + 0.5).astype(np.int64), 0, n)
        if np.any(b <= a):
            continue
        axes = [((np.arange(a[k], b[k]) + 0.5) * step[k] + lo[k] - c[k]) ** 2 for k in range(3)]
        d2 = axes[0][:, None, None] + axes[1][None, :, None] + axes[2][None, None, :]
        grid[a[0]:b[0], a[1]:b[1], a[2]:b[2]] |= d2 <= rad * rad
    vol += float(np.count_nonzero(grid)) * float(np.prod(step))
    delta = 0.5 * np.sqrt(3.0) * float(step.max())
    bound = float(np.sum(4.0 / 3.0 * np.pi * ((rg + delta) ** 3 - np.maximum(rg - delta, 0) ** 3)))
    return vol, bound


def porosity(run, box=None, spacing=None):
    """Porosity [1] per frame in a box ``((xmin, ymin, zmin), (xmax, ymax, zmax))`` [m],
    default the box of the sphere extents at each frame: ``1 - V_union / V_box`` with the
    union volume of `union_volume_in_box` (grid ``spacing`` [m]; attribute ``error_bound``
    [1], the largest hard bound on the porosity's error over the frames)."""
    tree = as_run(run)
    ds = frames(tree)
    r = ds["radius"].values
    out, worst = [], 0.0
    for k in range(ds.sizes["frame"]):
        x = ds["position"].isel(frame=k).values
        if box is None:
            lo, hi = (x - r[:, None]).min(axis=0), (x + r[:, None]).max(axis=0)
        else:
            lo, hi = np.asarray(box[0], float), np.asarray(box[1], float)
        v, bound = union_volume_in_box(x, r, lo, hi, spacing)
        vb = float(np.prod(hi - lo))
        out.append(1.0 - v / vb)
        worst = max(worst, bound / vb)
    return _per_frame(out, tree, "porosity", "1", "porosity (void volume / box volume, "
                      "union of the spheres)", error_bound=worst,
                      box="sphere extents" if box is None else str(np.asarray(box).tolist()))


def particle_of(run):
    """Particle index of each sphere: its body for clump members, else a new index after the
    bodies (free spheres are particles of their own)."""
    ds = frames(run)
    body = ds["body_of"].values.astype(np.int64)
    nb = int(body.max()) + 1 if body.size and body.max() >= 0 else 0
    free = body < 0
    out = body.copy()
    out[free] = nb + np.arange(int(free.sum()))
    return out


def contacts_per_particle(run, frame, walls=False):
    """Number of contacts [1] of each particle at one frame (DataArray along ``particle``)."""
    tree = as_run(run)
    c = frame_contacts(tree, frame)
    part = particle_of(tree)
    n = int(part.max()) + 1 if part.size else 0
    i, j = c["i"].values, c["j"].values
    sph = j >= 0
    pi, pj = part[i[sph]], part[j[sph]]
    other = pi != pj
    counts = np.bincount(pi[other], minlength=n) + np.bincount(pj[other], minlength=n)
    if walls:
        counts = counts + np.bincount(part[i[~sph]], minlength=n)
    return xr.DataArray(counts, dims="particle", name="contacts",
                        attrs={"units": "1", "long_name": "contacts per particle",
                               "walls": int(bool(walls)), "frame": c.attrs["frame"]})


def coordination_number(run, walls=False):
    """Mean coordination number Z [1] per frame."""
    tree = as_run(run)
    z = [float(contacts_per_particle(tree, k, walls).mean()) for k in range(n_frames(tree))]
    return _per_frame(z, tree, "coordination_number", "1", "mean contacts per particle",
                      walls=int(bool(walls)))
