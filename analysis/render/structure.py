"""Fragments (distinct blocks) and force chains of one frame, for drawing.

These are the renderer's own small versions; when `analysis.fragments.fragment_labels` and
`analysis.forcechains.chain_edges` exist they can replace the bodies of `fragments` and
`chains` (the only two functions the renderer calls).

>>> import numpy as np
>>> fragments(4, np.array([[0, 1], [2, 3]]), np.array([True, False]))
array([0, 0, 2, 3])
"""
from __future__ import annotations

import numpy as np


def fragments(n, pairs, intact=None, body_of=None):
    """Fragment label of each of ``n`` spheres: the lowest sphere index of its fragment.

    A fragment is a connected set of spheres joined by intact bonds (``pairs`` (M, 2) with
    ``intact`` (M,) bool; None: all intact) or by membership of one rigid body (``body_of``
    (n,), -1 for a free sphere). Using the lowest index as the label keeps an unbroken
    agglomerate's label (and so its colour) the same in every frame.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    if intact is not None:
        pairs = pairs[np.asarray(intact, bool)]
    rows, cols = [pairs[:, 0]], [pairs[:, 1]]
    if body_of is not None:
        b = np.asarray(body_of)
        members = np.flatnonzero(b >= 0)
        if members.size:
            # join every member to the first member of its body
            order = members[np.argsort(b[members], kind="stable")]
            first = {}
            for s in order:           # bodies are few compared with spheres
                first.setdefault(int(b[s]), s)
            rows.append(order)
            cols.append(np.array([first[int(b[s])] for s in order], np.int64))
    r = np.concatenate(rows)
    c = np.concatenate(cols)
    ok = (r >= 0) & (r < n) & (c >= 0) & (c < n)
    g = coo_matrix((np.ones(ok.sum(), np.int8), (r[ok], c[ok])), shape=(n, n))
    _, comp = connected_components(g, directed=False)
    lowest = np.full(comp.max() + 1 if n else 0, n, np.int64)
    np.minimum.at(lowest, comp, np.arange(n))
    return lowest[comp]


def chains(contacts, threshold=None):
    """Force-chain contacts of a frame: ``(i, j, force)`` of sphere-sphere contacts whose
    normal force magnitude [N] exceeds ``threshold`` (None: the mean over the frame's
    sphere-sphere contacts, the usual "strong network" criterion).
    """
    i = np.asarray(contacts["i"], np.int64)
    j = np.asarray(contacts["j"], np.int64)
    f = np.linalg.norm(np.asarray(contacts["normal_force"], float).reshape(-1, 3), axis=1)
    pp = j >= 0
    i, j, f = i[pp], j[pp], f[pp]
    if f.size == 0:
        return i, j, f, 0.0
    t = float(f.mean()) if threshold is None else float(threshold)
    keep = f > t
    return i[keep], j[keep], f[keep], t
