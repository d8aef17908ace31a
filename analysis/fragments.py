"""Fragments after breakage, particle size distributions and the ballast breakage index.

A fragment (the manual's "distinct block") is a connected component of the graph whose nodes
are the spheres and whose edges are the bonds still intact at a frame; the members of one
rigid body (clump) are joined too. Bond endpoints come from the bond table when the run file
has one (root variables ``bond_i``/``bond_j`` along ``bond``, or group ``bonds`` with ``i``,
``j``); otherwise from the contacts of the frame flagged ``bonded`` (an intact bond keeps its
pair in contact), which needs contacts to have been recorded.

Sizes. The size of a fragment is its volume-equivalent diameter ``d = (6 V / pi)^(1/3)`` with
``V`` the summed volume of its spheres (overlaps of clump members are not subtracted). The
particle size distribution (PSD) is the mass percentage of fragments smaller than each sieve
size ``d`` (mass from the material densities in the scene, volume where they are unknown).

Ballast breakage index (Indraratna, Lackenby & Christie 2005, *Geotechnique* 55(4):325-328):
on the plane percent passing vs log10(d),
``BBI = A / (A + B)``, A the area between the PSD after and before loading, B the area between
the PSD after and the arbitrary boundary of maximum breakage, the straight line from 0 %
at ``d_min = 0.075 mm`` to 100 % at the largest size ``d_max`` of the initial PSD. Areas are
integrated exactly (the PSDs are step functions in log d, the boundary is linear), with
negative parts (a curve above the boundary) counted as zero.

>>> labels = fragment_labels("run.h5", -1)          # fragment of each sphere
>>> labels.attrs["n_fragments"]   # the example run's 3-sphere stone lost one sphere
7
>>> 0 < float(breakage_index("run.h5")["BBI"]) < 1
True
"""
from __future__ import annotations

import numpy as np
import xarray as xr

from .io import as_run, frame_contacts, frames, material_densities, n_frames, _frame_index


def bond_pairs(run):
    """(n_bonds, 2) sphere indices of each bond from the run's bond table, or None (no
    table, or no bonds)."""
    tree = as_run(run)
    ds = frames(tree)
    if "bond_i" in ds and "bond_j" in ds:
        if ds.sizes.get("bond", 0) == 0:
            return None
        return np.column_stack([ds["bond_i"].values, ds["bond_j"].values]).astype(np.int64)
    if "bonds" in tree.children:
        b = tree["bonds"].to_dataset(inherit=False)
        if "i" in b and "j" in b:
            return np.column_stack([b["i"].values, b["j"].values]).astype(np.int64)
    return None


def intact_bonds(run, frame):
    """(m, 2) sphere pairs joined by an intact bond at a frame (bond table + ``bond_intact``,
    else the frame's bonded sphere-sphere contacts)."""
    tree = as_run(run)
    k = _frame_index(tree, frame)
    pairs = bond_pairs(tree)
    if pairs is not None and len(pairs):
        ok = tree["bond_intact"].isel(frame=k).values.astype(bool)
        return pairs[ok]
    c = frame_contacts(tree, k)
    b = c["bonded"].values.astype(bool) & (c["j"].values >= 0)
    return np.column_stack([c["i"].values[b], c["j"].values[b]]).astype(np.int64)


def fragment_roots(n, pairs, body_of=None):
    """Lowest sphere index of the fragment of each of ``n`` spheres: (n,) int64.

    ``pairs`` (m, 2): spheres joined by an intact bond; ``body_of`` (n,): rigid body of each
    sphere (-1 for a free sphere; None: no bodies), whose members are joined too. The root of
    an unbroken agglomerate is the same in every frame, so the renderer colours "distinct
    blocks" by it; `fragment_labels` ranks the roots 0..F-1.

    >>> fragment_roots(4, np.array([[0, 1], [2, 3]])[:1])
    array([0, 0, 2, 3])
    >>> fragment_roots(3, np.zeros((0, 2), int), np.array([-1, 5, 5]))
    array([0, 1, 1])
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    e = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    if body_of is not None:
        body = np.asarray(body_of, dtype=np.int64)
        # clump members: chain each member to the next of the same body
        order = np.argsort(body, kind="stable")
        bs = body[order]
        same = (bs[1:] == bs[:-1]) & (bs[1:] >= 0)
        e = np.concatenate([e, np.column_stack([order[:-1][same], order[1:][same]])])
    g = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    _, lab = connected_components(g, directed=False)
    first = np.full(lab.max() + 1 if n else 0, n, np.int64)
    np.minimum.at(first, lab, np.arange(n))
    return first[lab]


def fragment_labels(run, frame=-1):
    """Fragment of each sphere at a frame: DataArray along ``sphere`` of labels 0..F-1,
    numbered in the order of each fragment's lowest sphere index (so labels are stable when
    nothing breaks). Stable API: the renderer colours "distinct blocks" with its core,
    `fragment_roots`."""
    tree = as_run(run)
    k = _frame_index(tree, frame)
    ds = frames(tree)
    n = ds.sizes["sphere"]
    roots = fragment_roots(n, intact_bonds(tree, k), ds["body_of"].values)
    # renumber by lowest member index
    first, lab = np.unique(roots, return_inverse=True)
    return xr.DataArray(lab.reshape(-1).astype(np.int64), dims="sphere", name="fragment",
                        attrs={"units": "1", "long_name": "fragment (connected by intact bonds)",
                               "frame": k, "n_fragments": int(len(first))})


def fragments(run, frame=-1):
    """Table of the fragments at a frame (Dataset along ``fragment``): ``n_spheres`` [1],
    ``volume`` [m^3], ``mass`` [kg] (NaN where a density is unknown), ``size`` [m]
    (volume-equivalent diameter), ``agglomerate`` (of its spheres, -1 for none or mixed),
    ``centroid`` [m] (volume-weighted)."""
    tree = as_run(run)
    k = _frame_index(tree, frame)
    ds = frames(tree)
    lab = fragment_labels(tree, k).values
    nf = int(lab.max()) + 1 if lab.size else 0
    r = ds["radius"].values
    vol = 4.0 / 3.0 * np.pi * r ** 3
    dens = material_densities(tree)
    rho = dens[ds["material_of"].values] if dens is not None else np.full(len(r), np.nan)
    V = np.bincount(lab, vol, nf)
    M = np.bincount(lab, vol * rho, nf)
    x = ds["position"].isel(frame=k).values
    cen = np.column_stack([np.bincount(lab, vol * x[:, a], nf) for a in range(3)]) / V[:, None]
    agg = ds["agglomerate_of"].values
    amin = np.full(nf, np.iinfo(np.int64).max)
    amax = np.full(nf, np.iinfo(np.int64).min)
    np.minimum.at(amin, lab, agg)
    np.maximum.at(amax, lab, agg)
    fa = np.where(amin == amax, amin, -1)
    u = lambda units, ln: {"units": units, "long_name": ln}    # noqa: E731
    return xr.Dataset(
        {"n_spheres": ("fragment", np.bincount(lab, minlength=nf), u("1", "spheres")),
         "volume": ("fragment", V, u("m^3", "summed sphere volume")),
         "mass": ("fragment", M, u("kg", "mass from material densities")),
         "size": ("fragment", (6.0 * V / np.pi) ** (1.0 / 3.0),
                  u("m", "volume-equivalent diameter")),
         "agglomerate": ("fragment", fa, u("1", "agglomerate of the spheres, -1 none/mixed")),
         "centroid": (("fragment", "xyz"), cen, u("m", "volume-weighted centroid"))},
        coords={"xyz": ["x", "y", "z"]}, attrs={"frame": k, "time": float(ds["time"][k])})


def _weights(fr):
    m = fr["mass"].values
    return m if np.all(np.isfinite(m)) and m.sum() > 0 else fr["volume"].values


def size_distribution(run, frame=-1, sieves=None):
    """Particle size distribution at a frame: mass percentage [%] of fragments smaller than
    each sieve size [m] (coordinate ``size``). Default sieves: 60 sizes spaced evenly in
    log d from half the smallest to twice the largest fragment."""
    fr = fragments(run, frame)
    d, w = fr["size"].values, _weights(fr)
    if sieves is None:
        sieves = np.geomspace(0.5 * d.min(), 2.0 * d.max(), 60) if len(d) else np.zeros(0)
    sieves = np.asarray(sieves, float)
    p = np.array([100.0 * w[d < s].sum() / w.sum() for s in sieves]) if len(d) else sieves * 0
    return xr.DataArray(p, dims="size", coords={"size": ("size", sieves, {"units": "m"})},
                        name="passing", attrs={"units": "%", "long_name": "percent passing "
                                               "by mass", "frame": fr.attrs["frame"]})


def _steps(fr):
    """(sorted sizes, cumulative percent passing just above each size) of a fragment table."""
    d, w = fr["size"].values, _weights(fr)
    o = np.argsort(d)
    return d[o], 100.0 * np.cumsum(w[o]) / w.sum()


def _passing(sizes, cum, d):
    """Percent passing (strictly smaller) at sizes d for a step PSD."""
    idx = np.searchsorted(sizes, d, side="left")
    return np.where(idx > 0, cum[np.maximum(idx - 1, 0)], 0.0)


def _clipped_linear_integral(x0, x1, y0, y1):
    """Integral of max(y, 0) over [x0, x1] for y linear from y0 to y1."""
    if y0 >= 0 and y1 >= 0:
        return 0.5 * (y0 + y1) * (x1 - x0)
    if y0 <= 0 and y1 <= 0:
        return 0.0
    xc = x0 + (x1 - x0) * y0 / (y0 - y1)       # the zero crossing
    return 0.5 * y0 * (xc - x0) if y0 > 0 else 0.5 * y1 * (x1 - xc)


def breakage_index(run, initial=0, final=-1, d_min=0.075e-3, d_max=None):
    """Ballast breakage index BBI [1] between two frames (module text), with the areas
    ``A`` and ``B`` [% x decade] and the boundary used, as a Dataset of scalars."""
    tree = as_run(run)
    si, ci = _steps(fragments(tree, initial))
    sf, cf = _steps(fragments(tree, final))
    d_max = float(si.max()) if d_max is None else float(d_max)
    lo, hi = np.log10(d_min), np.log10(d_max)
    knots = np.log10(np.concatenate([si, sf]))
    xs = np.unique(np.concatenate([[lo, hi], knots[(knots > lo) & (knots < hi)]]))
    A = B = 0.0
    for x0, x1 in zip(xs[:-1], xs[1:]):
        xm = 0.5 * (x0 + x1)          # the step curves are constant inside the interval
        pi = float(_passing(si, ci, 10 ** xm))
        pf = float(_passing(sf, cf, 10 ** xm))
        A += max(pf - pi, 0.0) * (x1 - x0)
        b0 = 100.0 * (x0 - lo) / (hi - lo) - pf
        b1 = 100.0 * (x1 - lo) / (hi - lo) - pf
        B += _clipped_linear_integral(x0, x1, b0, b1)
    bbi = A / (A + B) if A + B > 0 else 0.0
    u = lambda units, ln: {"units": units, "long_name": ln}    # noqa: E731
    return xr.Dataset({"BBI": ((), bbi, u("1", "ballast breakage index A/(A+B)")),
                       "A": ((), A, u("% decade", "area between final and initial PSD")),
                       "B": ((), B, u("% decade", "area between maximum-breakage boundary "
                                      "and final PSD"))},
                      attrs={"d_min": d_min, "d_max": d_max, "size_units": "m",
                             "initial_frame": _frame_index(tree, initial),
                             "final_frame": _frame_index(tree, final),
                             "reference": "Indraratna, Lackenby & Christie (2005)"})


def fragment_counts(run):
    """Number of fragments [1] per frame."""
    tree = as_run(run)
    ds = frames(tree)
    n = [int(fragment_labels(tree, k).attrs["n_fragments"]) for k in range(n_frames(tree))]
    return xr.DataArray(n, dims="frame", coords={"time": ds["time"].load()},
                        name="fragments", attrs={"units": "1", "long_name": "fragments"})
