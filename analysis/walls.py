"""Wall geometry of a run, as drawn and exported: the one place that turns the scene's walls
into finite surfaces (numpy only; used by `analysis.render` and `analysis.vtk`).

The run file stores each wall's geometry in the scene TOML (root attribute ``scene``: a plane's
point and normal, a mesh's vertices and triangles) and its position per frame
(``wall_position``: the plane point, or the mesh's vertex mean). A wall at frame k is its scene
geometry moved by ``wall_position[k] - reference``. An infinite plane is shown as the polygon
where it cuts the scene's box (`scene_box`: the spheres of the first frame and the meshes, with
a 3 % margin), a quadrilateral for a plane normal to an axis.

>>> import numpy as np
>>> w = Wall("floor", "plane", np.zeros(3), normal=np.array([0.0, 0.0, 1.0]))
>>> pts, faces = wall_surface(w, np.zeros(3), (-1, -1, -1), (1, 1, 1))
>>> pts.shape, [len(f) for f in faces]            # the floor as one quadrilateral
((4, 3), [4])
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Wall", "walls_from_scene", "scene_box", "plane_box_polygon", "wall_surface"]


@dataclass
class Wall:
    """A wall of the scene: ``kind`` ``"plane"`` or ``"mesh"``; ``reference`` [m] is the plane
    point or the mesh's vertex mean (what ``wall_position`` moves)."""

    name: str
    kind: str
    reference: np.ndarray
    normal: np.ndarray | None = None
    vertices: np.ndarray | None = None
    triangles: np.ndarray | None = None
    frequency: float | None = None       # sinusoidal motion [Hz]


def walls_from_scene(scene, names=()):
    """The walls of a parsed scene dict (`analysis.io.scene`), named by ``names`` (the run
    file's ``wall_name``, in the same order) where given."""
    names = list(names)
    out = []
    for k, w in enumerate(scene.get("walls", [])[:len(names) or None]):
        motion = w.get("motion") or {}
        freq = float(motion["frequency"]) if motion.get("type") == "sinusoid" else None
        name = names[k] if k < len(names) else w.get("name", f"wall{k}")
        if w.get("type") == "plane":
            n = np.asarray(w["normal"], float)
            out.append(Wall(name, "plane", np.asarray(w["point"], float),
                            normal=n / np.linalg.norm(n), frequency=freq))
        elif w.get("type") == "mesh" and "vertices" in w:
            v = np.asarray(w["vertices"], float)
            out.append(Wall(name, "mesh", v.mean(axis=0), vertices=v,
                            triangles=np.asarray(w["triangles"], np.int64), frequency=freq))
    return out


def scene_box(position, radius, walls, pad=0.03):
    """(lo, hi) [m] of the spheres (centres +- radius), the mesh walls and the plane points,
    widened by ``pad`` times the box's diagonal on every side."""
    position = np.asarray(position, float).reshape(-1, 3)
    radius = np.asarray(radius, float).reshape(-1)
    pts = [position - radius[:, None], position + radius[:, None]] if len(position) else []
    for w in walls:
        pts.append(w.vertices if w.kind == "mesh" else w.reference[None])
    allp = np.concatenate([np.asarray(p).reshape(-1, 3) for p in pts]) if pts else \
        np.zeros((1, 3))
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    d = pad * max(float(np.linalg.norm(hi - lo)), 1e-9)
    return lo - d, hi + d


def plane_box_polygon(point, normal, lo, hi):
    """Vertices (K, 3) [m] of the polygon where a plane cuts the box [lo, hi], in order
    around the normal; (0, 3) when the plane misses the box."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    n = np.asarray(normal, float)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])])
    d = (corners - point) @ n
    pts = []
    for a in range(8):
        for b in range(a + 1, 8):
            if np.count_nonzero(corners[a] != corners[b]) != 1:
                continue          # not an edge of the box
            if d[a] == 0:
                pts.append(corners[a])
            if d[a] * d[b] < 0:
                pts.append(corners[a] + d[a] / (d[a] - d[b]) * (corners[b] - corners[a]))
    if len(pts) < 3:
        return np.zeros((0, 3))
    pts = np.array(pts)
    # a corner on the plane is found from several edges: one copy each (the rounding only
    # finds the copies; the vertices keep their computed values)
    pts = pts[np.sort(np.unique(np.round(pts, 12), axis=0, return_index=True)[1])]
    c = pts.mean(axis=0)
    u = np.cross(n, [1, 0, 0] if abs(n[0]) < 0.9 else [0, 1, 0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    ang = np.arctan2((pts - c) @ v, (pts - c) @ u)
    return pts[np.argsort(ang)]


def wall_surface(wall, position, lo, hi):
    """The surface of ``wall`` with its reference at ``position`` [m]: (points (P, 3) [m],
    faces: a list of vertex index arrays). A plane is one polygon clipped to the box
    [``lo``, ``hi``] (no face when it misses the box; its clip is taken at the scene geometry,
    then moved, so a moving plane keeps its size); a mesh is its triangles."""
    shift = np.asarray(position, float) - wall.reference
    if wall.kind == "plane":
        poly = plane_box_polygon(wall.reference, wall.normal, lo, hi)
        if len(poly) < 3:
            return np.zeros((0, 3)), []
        return poly + shift, [np.arange(len(poly))]
    return wall.vertices + shift, list(np.asarray(wall.triangles, np.int64))
