"""Strains, porosity and coordination number, per frame.

Compression is positive for both strains, as in soil mechanics:
``eps_a = -(h - h0) / h0`` and ``eps_v = -(V - V0) / V0`` with ``h`` the specimen height and
``V`` its volume at a frame, ``h0``/``V0`` at the reference frame (default the first).

The height comes from two walls (``top`` and ``bottom``, distance of their reference points
along ``axis``) when they are given, else from the sphere extents ``max(x + r) - min(x - r)``;
the volume is the product of the extents along x, y and z (a box specimen). Porosity is
``1 - V_solid / V_box`` over a box: the spheres with centres in the box count whole (their
overlaps and parts outside are not subtracted: exact for spheres that neither overlap nor
cross the box faces, and within the overlap volume otherwise).

Coordination number (mean contacts per particle) ``Z = 2 C / N`` counts the sphere-sphere
contacts C of the frame; contacts with walls are left out unless ``walls=True`` (then each
adds 1 to its sphere); with clumps, member spheres of one body are one particle and contacts
between members of the same body do not count.

>>> z = coordination_number("run.h5")
>>> z.dims, z.attrs["long_name"]
(('frame',), 'mean contacts per particle')
"""
from __future__ import annotations

import numpy as np
import xarray as xr

from .io import as_run, frame_contacts, frames, n_frames, wall_index

_AXES = {"x": 0, "y": 1, "z": 2}


def _per_frame(values, tree, name, units, long_name, **attrs):
    ds = frames(tree)
    da = xr.DataArray(np.asarray(values, float), dims="frame",
                      coords={"time": ds["time"].load(), "step": ds["step"].load()},
                      name=name, attrs={"units": units, "long_name": long_name, **attrs})
    return da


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


def porosity(run, box=None):
    """Porosity [1] per frame in a box ``((xmin, ymin, zmin), (xmax, ymax, zmax))`` [m];
    default the box of the sphere extents at each frame."""
    tree = as_run(run)
    ds = frames(tree)
    r = ds["radius"].values
    vs = 4.0 / 3.0 * np.pi * r ** 3
    out = []
    for k in range(ds.sizes["frame"]):
        x = ds["position"].isel(frame=k).values
        if box is None:
            lo, hi = (x - r[:, None]).min(axis=0), (x + r[:, None]).max(axis=0)
        else:
            lo, hi = np.asarray(box[0], float), np.asarray(box[1], float)
        inside = np.all((x >= lo) & (x <= hi), axis=1)
        out.append(1.0 - vs[inside].sum() / float(np.prod(hi - lo)))
    return _per_frame(out, tree, "porosity", "1", "porosity (void volume / box volume)",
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
