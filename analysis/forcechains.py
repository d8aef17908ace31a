"""Force networks and force chains.

The force network of a frame is a `networkx.Graph`: one node per sphere (``x, y, z`` [m],
``radius`` [m]) and one edge per sphere-sphere contact (``fn``, ``ft`` [N] magnitudes,
``fx, fy, fz`` [N] total force on the lower-index sphere, ``px, py, pz`` [m] contact point,
``bonded``). Wall contacts are not edges; they do load the particles (stress below).

Force chains follow the criterion of Peters, Muthuswamy, Wibowo & Tordesillas (2005),
"Characterization of force chains in granular material", *Phys. Rev. E* 72, 041307:

1. particle stress ``sigma = -(1/V) sum_c sym(r_c (x) f_c)`` over the contacts of a sphere
   (``r_c`` centre to contact point, ``f_c`` the force on the sphere; compression positive);
   its largest principal value ``sigma_1`` and direction ``v`` form the particle load vector;
2. a particle is highly stressed when ``sigma_1`` exceeds the mean ``sigma_1`` of all
   particles;
3. two contacting highly stressed particles A, B may be neighbours in a chain when the branch
   vector AB lies within ``angle`` (default 45 degrees) of the load vectors of both;
4. the chain is quasi-linear: each particle keeps at most one such neighbour on each side of
   its load vector (the best aligned), and a link counts when both ends keep it;
5. a chain is a connected run of at least ``min_length`` (default 3) particles.

Chain length is counted in particles and measured in metres (sum of branch lengths); the
orientation is the angle [deg] between the chain's end-to-end vector and ``axis``.

Stable API for the renderer: `chain_edges(run, frame)` (sphere pairs, force, chain id), and
`strong_contacts(contacts, threshold)` (the force network above a force threshold, which the
renderer's force-chain display option draws).

>>> g = force_network("run.h5", -1)         # a networkx graph, one node per particle
>>> g.number_of_nodes()
8
>>> sorted(chain_statistics("run.h5", -1).data_vars)
['length', 'mean_force', 'n_particles', 'orientation', 'span']
"""
from __future__ import annotations

import numpy as np
import xarray as xr

from .io import as_run, frame_contacts, frames, _frame_index

CRITERION = "Peters et al. (2005), Phys. Rev. E 72, 041307"


def _frame_data(run, frame):
    tree = as_run(run)
    k = _frame_index(tree, frame)
    ds = frames(tree)
    x = ds["position"].isel(frame=k).values
    r = ds["radius"].values
    c = frame_contacts(tree, k)
    return tree, k, x, r, c


def sphere_contacts(contacts):
    """The sphere-sphere contacts of a frame's contact table (Dataset of `frame_contacts`, or
    a mapping with ``i``, ``j``, ``normal_force`` (C, 3) [N]): ``(rows, i, j, fn)``, the rows
    of the table (a boolean mask (C,)), both spheres and the normal force magnitude [N].
    These are the edges of `force_network`.

    >>> c = {"i": [0, 1], "j": [1, -1], "normal_force": [[0, 0, 3.0], [0, 4.0, 0]]}
    >>> sphere_contacts(c)[3]
    array([3.])
    """
    i = np.asarray(contacts["i"], np.int64)
    j = np.asarray(contacts["j"], np.int64)
    f = np.linalg.norm(np.asarray(contacts["normal_force"], float).reshape(-1, 3), axis=1)
    pp = j >= 0                 # j < 0: a wall
    return pp, i[pp], j[pp], f[pp]


def strong_contacts(contacts, threshold=None):
    """The force network filtered by force: ``(i, j, fn, threshold)`` of the sphere-sphere
    contacts whose normal force [N] exceeds ``threshold`` [N] (None: the mean over the
    frame's sphere-sphere contacts, the "strong network"; 0.0 when there are none). The
    renderer's force-chain display option draws these.

    >>> c = {"i": [0, 1, 2], "j": [1, 2, -1], "normal_force": [[0, 0, 1.0], [0, 0, 5.0],
    ...                                                        [9.0, 0, 0]]}
    >>> strong_contacts(c)
    (array([1]), array([2]), array([5.]), 3.0)
    """
    _, i, j, f = sphere_contacts(contacts)
    if f.size == 0:
        return i, j, f, 0.0
    t = float(f.mean()) if threshold is None else float(threshold)
    keep = f > t
    return i[keep], j[keep], f[keep], t


def force_network(run, frame=-1):
    """The force network of a frame as a `networkx.Graph` (module text)."""
    import networkx as nx
    tree, k, x, r, c = _frame_data(run, frame)
    g = nx.Graph(frame=k, time=float(c.attrs["time"]), units="SI", criterion="none")
    g.add_nodes_from((int(n), {"x": float(x[n, 0]), "y": float(x[n, 1]), "z": float(x[n, 2]),
                               "radius": float(r[n])}) for n in range(len(r)))
    rows, ei, ej, _ = sphere_contacts(c)
    fn, ft, p = c["normal_force"].values, c["tangential_force"].values, c["point"].values
    bonded = c["bonded"].values
    for m, a, b in zip(np.flatnonzero(rows), ei.tolist(), ej.tolist()):
        f = fn[m] + ft[m]
        if a > b:                       # the force on the lower index
            a, b, f = b, a, -f
        g.add_edge(a, b, fn=float(np.linalg.norm(fn[m])), ft=float(np.linalg.norm(ft[m])),
                   fx=float(f[0]), fy=float(f[1]), fz=float(f[2]), px=float(p[m, 0]),
                   py=float(p[m, 1]), pz=float(p[m, 2]), bonded=int(bonded[m]))
    return g


def particle_stress(run, frame=-1):
    """Stress tensor [Pa] of each sphere at a frame (DataArray ``sphere, row, col``),
    compression positive (module text, step 1)."""
    tree, k, x, r, c = _frame_data(run, frame)
    n = len(r)
    i, j = c["i"].values, c["j"].values
    f = c["normal_force"].values + c["tangential_force"].values
    p = c["point"].values
    s = np.zeros((n, 3, 3))
    ri = p - x[i]
    np.add.at(s, i, np.einsum("ka,kb->kab", ri, f))
    sph = j >= 0
    rj = p[sph] - x[j[sph]]
    np.add.at(s, j[sph], np.einsum("ka,kb->kab", rj, -f[sph]))
    s = -0.5 * (s + s.transpose(0, 2, 1)) / (4.0 / 3.0 * np.pi * r[:, None, None] ** 3)
    return xr.DataArray(s, dims=("sphere", "row", "col"), name="stress",
                        coords={"row": ["x", "y", "z"], "col": ["x", "y", "z"]},
                        attrs={"units": "Pa", "long_name": "particle stress (compression +)",
                               "frame": k})


def load_vectors(run, frame=-1):
    """(sigma_1 [Pa] (N,), unit major principal direction (N, 3)) of each sphere."""
    s = particle_stress(run, frame).values
    w, v = np.linalg.eigh(s)
    return w[:, -1], v[:, :, -1]


def chains(run, frame=-1, angle=45.0, min_length=3):
    """Force chains of a frame (module text). Returns ``(chains, edges)``: a list of chains,
    each a list of sphere indices in order along the chain, and the (m, 2) linked pairs."""
    import networkx as nx
    tree, k, x, r, c = _frame_data(run, frame)
    sig, v = load_vectors(tree, k)
    n = len(r)
    if n == 0:
        return [], np.zeros((0, 2), np.int64)
    high = sig > sig.mean()
    i, j = c["i"].values, c["j"].values
    m = (j >= 0)
    a, b = i[m], j[m]
    keep = (a != b) & high[a] & high[b]
    a, b = a[keep], b[keep]
    pairs = np.unique(np.sort(np.column_stack([a, b]), axis=1), axis=0) if len(a) else \
        np.zeros((0, 2), np.int64)
    cmin = np.cos(np.radians(angle))
    best = {}                       # (particle, side) -> (cos, neighbour)
    for p_, q_ in pairs:
        d = x[q_] - x[p_]
        d = d / np.linalg.norm(d)
        cp, cq = float(v[p_] @ d), float(v[q_] @ -d)
        if abs(cp) < cmin - 1e-12 or abs(cq) < cmin - 1e-12:
            continue
        for node, other, cs in ((p_, q_, cp), (q_, p_, cq)):
            key = (int(node), cs >= 0)
            cand = (abs(cs), -int(other))
            if key not in best or cand > best[key]:
                best[key] = cand
    chosen = {(node, -nego) for (node, _), (_, nego) in best.items()}
    links = [(p_, q_) for p_, q_ in pairs if (int(p_), int(q_)) in chosen
             and (int(q_), int(p_)) in chosen]
    g = nx.Graph()
    g.add_edges_from((int(p_), int(q_)) for p_, q_ in links)
    out = []
    for comp in nx.connected_components(g):
        if len(comp) < min_length:
            continue
        sub = g.subgraph(comp)
        ends = [u for u in sub if sub.degree(u) == 1]
        start = min(ends) if ends else min(comp)
        out.append(list(nx.dfs_preorder_nodes(sub, start)))
    out.sort(key=lambda ch: ch[0])
    inchain = {u for ch in out for u in ch}
    edges = np.array([(p_, q_) for p_, q_ in links if p_ in inchain], np.int64).reshape(-1, 2)
    return out, edges


def chain_edges(run, frame=-1, angle=45.0, min_length=3):
    """The links of the force chains of a frame, as a Dataset along ``edge``: ``i``, ``j``
    (spheres), ``force`` [N] (normal force magnitude of their contact), ``chain`` (index into
    `chains`' list). Stable API: the renderer draws chains from it."""
    tree, k, x, r, c = _frame_data(run, frame)
    ch, _ = chains(tree, k, angle, min_length)
    fn = np.linalg.norm(c["normal_force"].values, axis=1)
    ci, cj = c["i"].values, c["j"].values
    lookup = {}
    for m in np.flatnonzero(cj >= 0):
        key = (min(ci[m], cj[m]), max(ci[m], cj[m]))
        lookup[key] = lookup.get(key, 0.0) + fn[m]
    rows = [(a, b, lookup.get((min(a, b), max(a, b)), 0.0), n)
            for n, chain in enumerate(ch) for a, b in zip(chain[:-1], chain[1:])]
    a = np.array(rows, float).reshape(-1, 4)
    return xr.Dataset({"i": ("edge", a[:, 0].astype(np.int64), {"units": "1"}),
                       "j": ("edge", a[:, 1].astype(np.int64), {"units": "1"}),
                       "force": ("edge", a[:, 2], {"units": "N", "long_name": "normal force"}),
                       "chain": ("edge", a[:, 3].astype(np.int64), {"units": "1"})},
                      attrs={"frame": k, "criterion": CRITERION, "angle": float(angle),
                             "min_length": int(min_length)})


def chain_network(run, frame=-1, angle=45.0, min_length=3):
    """The force chains of a frame as a `networkx.Graph`: the chain links only, with the
    contact attributes of `force_network` and ``chain`` (index) on each edge, and
    ``chain`` on each node (-1 for spheres in no chain); graph attribute ``criterion``."""
    import networkx as nx
    g = force_network(run, frame)
    e = chain_edges(run, frame, angle, min_length)
    h = nx.Graph(**g.graph)
    h.graph["criterion"] = CRITERION
    h.add_nodes_from((n, {**d, "chain": -1}) for n, d in g.nodes(data=True))
    for a, b, ch in zip(e["i"].values, e["j"].values, e["chain"].values):
        h.add_edge(int(a), int(b), **g.edges[int(a), int(b)], chain=int(ch))
        h.nodes[int(a)]["chain"] = h.nodes[int(b)]["chain"] = int(ch)
    return h


def chain_statistics(run, frame=-1, angle=45.0, min_length=3, axis=(0.0, 0.0, 1.0)):
    """Per-chain statistics of a frame (Dataset along ``chain``): ``n_particles`` [1],
    ``length`` [m] (sum of branch lengths), ``span`` [m] (end to end), ``orientation`` [deg]
    (end-to-end vector vs ``axis``, 0..90), ``mean_force`` [N]."""
    tree, k, x, r, c = _frame_data(run, frame)
    ch, _ = chains(tree, k, angle, min_length)
    e = chain_edges(tree, k, angle, min_length)
    ax = np.asarray(axis, float) / np.linalg.norm(axis)
    rows = []
    for n, chain in enumerate(ch):
        pts = x[chain]
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        end = pts[-1] - pts[0]
        span = float(np.linalg.norm(end))
        ori = float(np.degrees(np.arccos(min(abs(end @ ax) / span, 1.0)))) if span else np.nan
        f = e["force"].values[e["chain"].values == n]
        rows.append((len(chain), seg.sum(), span, ori, f.mean() if len(f) else np.nan))
    a = np.array(rows, float).reshape(-1, 5)
    u = lambda units, ln: {"units": units, "long_name": ln}    # noqa: E731
    return xr.Dataset({"n_particles": ("chain", a[:, 0].astype(np.int64), u("1", "particles")),
                       "length": ("chain", a[:, 1], u("m", "sum of branch lengths")),
                       "span": ("chain", a[:, 2], u("m", "end-to-end distance")),
                       "orientation": ("chain", a[:, 3], u("deg", "angle to the axis")),
                       "mean_force": ("chain", a[:, 4], u("N", "mean normal force"))},
                      attrs={"frame": k, "criterion": CRITERION, "angle": float(angle),
                             "min_length": int(min_length), "axis": list(ax)})
