"""A run as VTK data: ParaView files (`to_vtu`) and pyvista objects for notebooks
(`to_pyvista`). One frame is three data sets, built here once for both:

* **spheres**: one vertex per sphere with point arrays ``radius`` and ``diameter`` [m],
  ``velocity`` [m/s], ``speed`` [m/s], ``angular_velocity`` [rad/s], ``displacement`` [m]
  (vector since frame ``displacement_from``, `analysis.displacement`),
  ``displacement_magnitude`` [m], ``fragment``, ``agglomerate``, ``body``, ``material``;
* **walls**: every wall at its frame position, planes as the polygon where they cut the
  scene's box (a quadrilateral for a plane normal to an axis; `analysis.walls`), meshes (the
  sleeper) as their triangles; cell array ``wall`` (index in the run's wall list);
* **contacts**: one line cell per contact row of the frame, from the centre of sphere ``i``
  to the centre of sphere ``j`` (to the contact point for a wall contact, ``j < 0``); cell
  arrays ``normal_force`` and ``tangential_force`` [N] (on sphere ``i``),
  ``normal_force_magnitude`` [N], ``i``, ``j``, ``bonded``.

True-size spheres in ParaView: open ``<prefix>.pvd``, apply the Glyph filter with Glyph Type
"Sphere" (radius 0.5, ParaView's default), Scale Array ``diameter``, Scale Factor 1; colour by
``displacement_magnitude`` (or ``speed``). ``<prefix>_walls.pvd`` and
``<prefix>_contacts.pvd`` are the other two series (Tube filter, or colour the lines by
``normal_force_magnitude``).

>>> files = to_vtu("run.h5", "frames/run", frames_=[0, -1])
>>> [f.split("/")[-1] for f in files]                      # doctest: +NORMALIZE_WHITESPACE
['run_0000.vtu', 'run_0010.vtu', 'run.pvd', 'run_walls_0000.vtu', 'run_walls_0010.vtu',
 'run_walls.pvd', 'run_contacts_0000.vtu', 'run_contacts_0010.vtu', 'run_contacts.pvd']
>>> mb = to_pyvista("run.h5", -1)
>>> mb.keys(), mb["spheres"].n_points, mb["walls"].n_cells
(['spheres', 'walls', 'contacts'], 8, 1)
"""
from __future__ import annotations

import os
from xml.sax.saxutils import quoteattr

import numpy as np

from .displacement import displacement
from .io import _frame_index, as_run, frame_contacts, frames, n_frames, scene, wall_names
from .walls import scene_box, wall_surface, walls_from_scene

__all__ = ["sphere_arrays", "wall_arrays", "contact_arrays", "to_vtu", "to_pyvista",
           "write_pvd"]


def _frames(tree, frames_):
    return list(range(n_frames(tree))) if frames_ is None else \
        [_frame_index(tree, k) for k in np.atleast_1d(frames_)]


def sphere_arrays(run, frame, displacement_from=0):
    """(points (N, 3) [m], point arrays) of the spheres of one frame (module docstring)."""
    from .fragments import fragment_labels
    tree = as_run(run)
    k = _frame_index(tree, frame)
    ds = frames(tree)
    x = ds["position"].isel(frame=k).values
    v = ds["velocity"].isel(frame=k).values
    ref = ds["position"].isel(frame=_frame_index(tree, displacement_from)).values
    r = ds["radius"].values
    u = displacement(x, ref)
    return x, {"radius": r, "diameter": 2.0 * r, "velocity": v,
               "speed": np.linalg.norm(v, axis=1),
               "angular_velocity": ds["angular_velocity"].isel(frame=k).values,
               "displacement": u, "displacement_magnitude": np.linalg.norm(u, axis=1),
               "fragment": fragment_labels(tree, k).values.astype(np.int64),
               "agglomerate": ds["agglomerate_of"].values, "body": ds["body_of"].values,
               "material": ds["material_of"].values.astype(np.int64)}


def _walls_and_box(tree):
    ds = frames(tree)
    walls = walls_from_scene(scene(tree), wall_names(tree))
    lo, hi = scene_box(ds["position"].isel(frame=0).values, ds["radius"].values, walls)
    return walls, lo, hi


def wall_arrays(run, frame, geometry=None):
    """(points (P, 3) [m], faces: a list of vertex index arrays, ``wall`` index per face) of
    every wall at one frame (module docstring). ``geometry``: (walls, lo, hi) to reuse."""
    tree = as_run(run)
    k = _frame_index(tree, frame)
    walls, lo, hi = geometry or _walls_and_box(tree)
    wp = frames(tree)["wall_position"].isel(frame=k).values if walls else np.zeros((0, 3))
    pts, faces, which, n = [], [], [], 0
    for w, (wall, p) in enumerate(zip(walls, wp)):
        q, f = wall_surface(wall, p, lo, hi)
        pts.append(q)
        faces += [np.asarray(c) + n for c in f]
        which += [w] * len(f)
        n += len(q)
    pts = np.concatenate(pts) if pts else np.zeros((0, 3))
    return pts, faces, np.asarray(which, np.int64)


def contact_arrays(run, frame):
    """(points (2C, 3) [m], cell arrays) of the contact lines of one frame: line c joins
    points 2c and 2c + 1 (module docstring)."""
    tree = as_run(run)
    k = _frame_index(tree, frame)
    c = frame_contacts(tree, k)
    x = frames(tree)["position"].isel(frame=k).values
    i, j = c["i"].values.astype(np.int64), c["j"].values.astype(np.int64)
    fn, ft = c["normal_force"].values, c["tangential_force"].values
    pts = np.empty((2 * len(i), 3))
    pts[0::2] = x[i]
    pts[1::2] = np.where((j >= 0)[:, None], x[np.maximum(j, 0)], c["point"].values)
    return pts, {"normal_force": fn, "tangential_force": ft,
                 "normal_force_magnitude": np.linalg.norm(fn, axis=1), "i": i, "j": j,
                 "bonded": c["bonded"].values.astype(np.int8)}


def _meshio_cells(faces):
    """meshio cell blocks of polygons: triangles, quads, then polygons by size; and the order
    of the faces in those blocks."""
    by = {}
    for n, f in enumerate(faces):
        by.setdefault(len(f), []).append(n)
    blocks, order = [], []
    for size in sorted(by):
        kind = {3: "triangle", 4: "quad"}.get(size, "polygon")
        blocks.append((kind, np.array([faces[n] for n in by[size]], np.int64)))
        order += by[size]
    return blocks, np.asarray(order, np.int64)


def write_pvd(path, entries):
    """A ParaView collection ``path`` of (time [s], file) entries (files relative to it)."""
    lines = [f'    <DataSet timestep="{t!r}" part="0" file={quoteattr(os.path.basename(f))}/>'
             for t, f in entries]
    with open(path, "w") as fh:
        fh.write('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n'
                 "  <Collection>\n" + "\n".join(lines) + "\n  </Collection>\n</VTKFile>\n")
    return path


def to_vtu(run, prefix, frames_=None, displacement_from=0, walls=True, contacts=True):
    """Write frames (default all) as three VTU series with their ParaView collections:
    ``<prefix>_<k>.vtu`` + ``<prefix>.pvd`` (spheres), ``<prefix>_walls_<k>.vtu`` +
    ``<prefix>_walls.pvd``, ``<prefix>_contacts_<k>.vtu`` + ``<prefix>_contacts.pvd``
    (module docstring; the PVD times are the frames' times [s]). Returns the files written,
    each series' frames then its collection."""
    import meshio
    tree = as_run(run)
    ks = _frames(tree, frames_)
    prefix = os.fspath(prefix)
    os.makedirs(os.path.dirname(os.path.abspath(prefix)), exist_ok=True)
    times = [float(tree["time"][k]) for k in ks]
    geometry = _walls_and_box(tree) if walls else None
    out = []
    series = [("", "spheres")] + ([("_walls", "walls")] if walls else []) + \
        ([("_contacts", "contacts")] if contacts else [])
    for tag, what in series:
        entries = []
        for k, t in zip(ks, times):
            p = f"{prefix}{tag}_{k:04d}.vtu"
            if what == "spheres":
                x, data = sphere_arrays(tree, k, displacement_from)
                mesh = meshio.Mesh(x, [("vertex", np.arange(len(x)).reshape(-1, 1))],
                                   point_data=data)
            elif what == "walls":
                x, faces, which = wall_arrays(tree, k, geometry)
                blocks, order = _meshio_cells(faces)
                split = np.cumsum([len(b[1]) for b in blocks])[:-1]
                mesh = meshio.Mesh(x, blocks, cell_data={
                    "wall": np.split(which[order], split)} if blocks else {})
            else:
                x, data = contact_arrays(tree, k)
                m = len(x) // 2
                mesh = meshio.Mesh(x, [("line", np.arange(2 * m).reshape(m, 2))],
                                   cell_data={n: [a] for n, a in data.items()})
            mesh.write(p)
            out.append(p)
            entries.append((t, p))
        out.append(write_pvd(f"{prefix}{tag}.pvd", entries))
    return out


def to_pyvista(run, frame=-1, displacement_from=0):
    """One frame as a `pyvista.MultiBlock` for notebooks: blocks ``"spheres"`` (points with
    the arrays of the module docstring), ``"walls"`` (polygons, cell array ``wall``) and
    ``"contacts"`` (lines with the forces). True-size spheres:
    ``mb["spheres"].glyph(scale="diameter", geom=pyvista.Sphere(radius=0.5), orient=False)``.
    """
    from ballast.runfile.extras import require
    pv = require("render", "pyvista")     # the message names the extra when it is missing
    tree = as_run(run)
    k = _frame_index(tree, frame)
    x, data = sphere_arrays(tree, k, displacement_from)
    spheres = pv.PolyData(x)                       # one vertex cell per point
    for n, a in data.items():
        spheres.point_data[n] = a
    wx, faces, which = wall_arrays(tree, k)
    walls = pv.PolyData(wx, faces=np.concatenate([np.r_[len(f), f] for f in faces])) \
        if faces else pv.PolyData()
    if faces:
        walls.cell_data["wall"] = which
    walls.field_data["wall_name"] = wall_names(tree) or [""]
    cx, cdata = contact_arrays(tree, k)
    m = len(cx) // 2
    contacts = pv.PolyData(cx, lines=np.c_[np.full(m, 2), np.arange(0, 2 * m, 2),
                                           np.arange(1, 2 * m, 2)].ravel()) if m else \
        pv.PolyData()
    if m:
        for n, a in cdata.items():
            contacts.cell_data[n] = a
    mb = pv.MultiBlock({"spheres": spheres, "walls": walls, "contacts": contacts})
    mb.field_data["time"] = [float(tree["time"][k])]
    mb.field_data["frame"] = [k]
    return mb
