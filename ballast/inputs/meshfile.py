"""Triangle meshes from STL (ASCII or binary) and Wavefront OBJ files, read with meshio.

STL stores every facet with its own three corner points, so a closed surface read naively has
no shared vertices. `read_mesh_file` merges corners that coincide to within a small tolerance
(a fraction of the bounding-box diagonal), so triangles that share an edge share its two vertex
indices; the contact code needs that to give a sphere on an edge one contact, not two.
"""
from __future__ import annotations

import os
import warnings

import numpy as np

from ..errors import InputError
from ..scene import validate_mesh

__all__ = ["read_mesh_file", "merge_vertices"]

_FORMATS = {".stl": "stl", ".obj": "obj"}


def merge_vertices(points, tolerance):
    """Merge points closer than about ``tolerance`` [m] (same cell of a grid of that size).

    Returns ``(unique_points, first, inverse)``: the merged points in order of first
    appearance, the index in ``points`` of each one's first appearance, and for every input
    point the index of its merged point.
    """
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(p) == 0:
        return p.copy(), np.zeros(0, np.int64), np.zeros(0, np.int64)
    tol = max(float(tolerance), np.finfo(float).tiny)
    finite = np.all(np.isfinite(p), axis=1)
    key = np.zeros((len(p), 3), dtype=np.int64)
    if finite.any():
        lo = p[finite].min(axis=0)
        key[finite] = np.round((p[finite] - lo) / tol).astype(np.int64)
    # a non-finite point is never merged: give it a key of its own so validation reports it
    key[~finite] = -1 - np.arange(np.count_nonzero(~finite))[:, None]
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)              # unique() sorts by key; restore first appearance
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return p[first[order]].copy(), first[order].astype(np.int64), rank[inverse.reshape(-1)]


def _is_binary_stl(raw):
    # the same test meshio applies: a binary STL is 84 bytes plus 50 per facet
    if len(raw) < 84:
        return False
    n = int(np.frombuffer(raw[80:84], dtype="<u4")[0])
    return 84 + 50 * n == len(raw)


_OBJ_WORDS = {"v", "vt", "vn", "vp", "f", "o", "g", "s", "l", "p", "mtllib", "usemtl", "#"}


def _check_content(raw, fmt, binary, path):
    """Refuse a file whose content is not of the format its extension names (an OBJ text
    named .stl is read by meshio's STL reader as a few stray vertices)."""
    head = raw[:4096].lstrip()
    first = head.split(None, 1)[0].lower() if head.split() else b""
    if fmt == "stl":
        if binary:
            return
        if first == b"solid":
            if b"\0" in raw:
                raise InputError("not an STL file: an ASCII STL holds no NUL bytes, and the "
                                 "size is not that of a binary STL (84 + 50 n bytes)", path,
                                 None, "file")
            return
        looks = "an OBJ text" if first.decode("ascii", "replace") in _OBJ_WORDS else "neither"
        raise InputError(f"not an STL file ({looks}): an ASCII STL starts with 'solid', a "
                         f"binary STL is 84 + 50 n bytes (n facets); this file is "
                         f"{len(raw)} bytes", path, None, "file")
    if binary or first == b"solid":
        raise InputError("not an OBJ file: the content is an STL mesh; name it .stl", path,
                         None, "file")
    if b"\0" in raw:
        raise InputError("not an OBJ file: an OBJ file is text and holds no NUL bytes", path,
                         None, "file")


def _keyword_lines(text, keyword):
    """1-based numbers of the lines whose first word is ``keyword``."""
    out = []
    for no, line in enumerate(text.splitlines(), start=1):
        words = line.split(None, 1)
        if words and words[0].lower() == keyword:
            out.append(no)
    return out


def read_mesh_file(path, merge_tolerance=1e-6):
    """Read a triangle mesh from an ``.stl`` (ASCII or binary) or ``.obj`` file.

    Parameters
    ----------
    path : str or path-like
    merge_tolerance : float
        STL only: corners closer than this fraction of the bounding-box diagonal become one
        vertex.

    Returns
    -------
    vertices : float64 array (V, 3) [m, or the file's unit]
    triangles : int64 array (T, 3), 0-based

    Raises `ballast.InputError` naming the file (and, for text files, the line of the bad
    facet or face) for a missing or unreadable file, non-triangle cells, an empty mesh,
    non-finite coordinates, vertex indices out of range and degenerate triangles.
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in _FORMATS:
        raise InputError(f"unsupported mesh file type {ext or '(none)'!r}: expected .stl or .obj",
                         path, None, "file")
    if not os.path.exists(path) or os.path.isdir(path):
        raise InputError("mesh file not found" if not os.path.exists(path)
                         else "expected a mesh file, found a directory", path, None, "file")
    from ._common import refuse_special
    refuse_special(path, "mesh file")
    with open(path, "rb") as fh:
        raw = fh.read()
    fmt = _FORMATS[ext]
    binary = _is_binary_stl(raw)
    _check_content(raw, fmt, binary, path)
    text = None if binary else raw.decode("utf-8", errors="replace")

    import meshio
    try:
        with warnings.catch_warnings():
            # meshio's binary-STL size test overflows a uint32 on some ASCII files; harmless
            warnings.simplefilter("ignore", RuntimeWarning)
            mesh = meshio.read(path, file_format=fmt)
    except (Exception, SystemExit) as exc:  # meshio raises ReadError, ValueError, ...; on
        # some malformed STL it calls sys.exit, which must not end the program
        detail = str(exc) or type(exc).__name__
        raise InputError(f"not a readable {fmt.upper()} file ({detail})", path, None,
                         "file") from None

    face_lines, vertex_lines = [], []
    if text is not None:
        if fmt == "obj":
            face_lines, vertex_lines = _keyword_lines(text, "f"), _keyword_lines(text, "v")
        else:
            face_lines, vertex_lines = (_keyword_lines(text, "facet"),
                                        _keyword_lines(text, "vertex"))

    def line_of(lines, k):
        return int(lines[k]) if 0 <= k < len(lines) else None

    others = [b for b in mesh.cells if b.type != "triangle" and len(b.data)]
    if others:
        b = others[0]
        bad_line = None
        if fmt == "obj":   # the first face line with other than 3 vertices
            for no in face_lines:
                if len(text.splitlines()[no - 1].split()) != 4:
                    bad_line = no
                    break
        raise InputError(f"the mesh has {len(b.data)} {b.type} cell"
                         f"{'s' if len(b.data) != 1 else ''}; only triangles are supported "
                         f"(triangulate it first)", path, bad_line, "triangles")
    blocks = [np.asarray(b.data, dtype=np.int64) for b in mesh.cells if b.type == "triangle"]
    points = np.asarray(mesh.points, dtype=float)
    tri = np.concatenate(blocks) if blocks else np.zeros((0, 3), np.int64)
    if len(tri) == 0 or len(points) == 0:
        raise InputError("the mesh is empty: expected at least one triangle", path, None,
                         "triangles")
    if points.ndim != 2 or points.shape[1] != 3:
        raise InputError(f"expected 3 coordinates per vertex, got {points.shape[-1]}", path,
                         None, "vertices")

    if fmt == "stl":
        corners = points[tri].reshape(-1, 3)     # in file order: facet k owns corners 3k..3k+2
        finite = corners[np.all(np.isfinite(corners), axis=1)]
        diag = float(np.linalg.norm(finite.max(0) - finite.min(0))) if len(finite) else 0.0
        vertices, first, inverse = merge_vertices(corners, merge_tolerance * max(diag, 1e-300))
        triangles = inverse.reshape(-1, 3)
        corner_of_vertex = first
    else:
        vertices, triangles = points, tri
        corner_of_vertex = None
        bad = np.flatnonzero(np.any((tri < 0) | (tri >= len(points)), axis=1))
        if bad.size:
            k = int(bad[0])
            raise InputError(f"face {k + 1} refers to vertex numbers {(tri[k] + 1).tolist()}, "
                             f"outside 1..{len(points)} (negative, relative indices are not "
                             f"supported)", path, line_of(face_lines, k), "triangles")

    def line_of_vertex(v):
        if corner_of_vertex is not None:
            return line_of(vertex_lines, int(corner_of_vertex[v]))
        return line_of(vertex_lines, int(v))

    try:
        return validate_mesh(vertices, triangles, file=path, name="mesh",
                             line_of_triangle=lambda k: line_of(face_lines, int(k)),
                             line_of_vertex=line_of_vertex)
    except InputError as exc:
        fld = "triangles" if str(exc.field).endswith("triangles") else "vertices"
        raise InputError(exc.reason, path, exc.line, fld) from None
