"""The legacy structure file of BallastDEM 1.0: a rigid boundary made of triangles.

Layout (docs/legacy-inputs.md)::

    n_nodes n_triangles          first line: how many nodes and triangles follow
    x y z                        n_nodes lines: node coordinates [m]
    ...
    i j k                        n_triangles lines: three 1-based node numbers per triangle
    ...

Blank lines are skipped, and ``#`` or ``!`` start a comment. Coordinates may use Fortran
exponents (``1.0d-3``). Every malformed line raises `ballast.InputError` with its line number.
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..scene import validate_mesh
from ._common import parse_integer, parse_real, read_text, strip_comment

__all__ = ["read_structure", "read_structure_string"]


def read_structure(path):
    """Read a structure file.

    Returns
    -------
    vertices : float64 array (V, 3)
        Node coordinates [m].
    triangles : int64 array (T, 3)
        0-based node indices of each triangle.
    """
    text = read_text(path, "structure file", field="file")
    return read_structure_string(text, source=str(path))


def read_structure_string(text, source="<string>"):
    """Parse the text of a structure file; ``source`` names it in error messages."""
    rows = []                               # (line number, tokens) of every data line
    for no, raw in enumerate(text.splitlines(), start=1):
        tokens = strip_comment(raw, "#!").replace(",", " ").split()
        if tokens:
            rows.append((no, tokens))
    if not rows:
        raise InputError("the structure file is empty: expected a first line "
                         "'n_nodes n_triangles'", source, 1, "n_nodes")

    no, tokens = rows[0]
    if len(tokens) != 2:
        raise InputError(f"expected the counts 'n_nodes n_triangles' (2 integers), got "
                         f"{len(tokens)} value{'s' if len(tokens) != 1 else ''}", source, no,
                         "n_triangles" if len(tokens) == 1 else "n_nodes")
    n_nodes = parse_integer(tokens[0], source, no, "n_nodes")
    n_tri = parse_integer(tokens[1], source, no, "n_triangles")
    if n_nodes < 3:
        raise InputError(f"expected at least 3 nodes, got {n_nodes}", source, no, "n_nodes")
    if n_tri < 1:
        raise InputError(f"expected at least 1 triangle, got {n_tri}", source, no, "n_triangles")
    count_line = no
    body = rows[1:]
    if len(body) < n_nodes + n_tri:
        if len(body) < n_nodes:
            msg = (f"line {count_line} declares {n_nodes} nodes and {n_tri} triangles, but only "
                   f"{len(body)} data lines follow (expected {n_nodes} node lines, then "
                   f"{n_tri} triangle lines)")
            fld = "n_nodes"
        else:
            msg = (f"line {count_line} declares {n_nodes} nodes and {n_tri} triangles, but only "
                   f"{len(body) - n_nodes} lines follow the {n_nodes} node lines (expected "
                   f"{n_tri} triangle lines)")
            fld = "n_triangles"
        raise InputError(msg, source, count_line, fld)
    if len(body) > n_nodes + n_tri:
        extra_line = body[n_nodes + n_tri][0]
        raise InputError(f"unexpected data after the {n_tri} triangles declared on line "
                         f"{count_line} (expected the file to end here; is n_triangles "
                         f"too small?)", source, extra_line, "n_triangles")

    node_lines = np.empty(n_nodes, dtype=np.int64)
    vertices = np.empty((n_nodes, 3))
    for k in range(n_nodes):
        no, tokens = body[k]
        node_lines[k] = no
        if len(tokens) != 3:
            raise InputError(f"node {k + 1}: expected 3 coordinates 'x y z' [m], got "
                             f"{len(tokens)} values", source, no, "node")
        for c, name in enumerate("xyz"):
            vertices[k, c] = parse_real(tokens[c], source, no, name, f"the {name} coordinate")

    tri_lines = np.empty(n_tri, dtype=np.int64)
    triangles = np.empty((n_tri, 3), dtype=np.int64)
    for k in range(n_tri):
        no, tokens = body[n_nodes + k]
        tri_lines[k] = no
        if len(tokens) != 3:
            raise InputError(f"triangle {k + 1}: expected 3 node numbers, got {len(tokens)} "
                             f"values", source, no, "triangle")
        for c in range(3):
            idx = parse_integer(tokens[c], source, no, "triangle")
            if not 1 <= idx <= n_nodes:
                raise InputError(f"triangle {k + 1}: node number {idx} is outside 1..{n_nodes} "
                                 f"(node numbers are 1-based)", source, no, "triangle")
            triangles[k, c] = idx - 1

    try:
        return validate_mesh(vertices, triangles, file=source, name="structure",
                             line_of_triangle=lambda t: int(tri_lines[t]),
                             line_of_vertex=lambda v: int(node_lines[v]))
    except InputError as exc:
        # validate_mesh names its fields after arrays; here a bad item is a triangle line
        fld = "triangle" if str(exc.field).endswith("triangles") else "node"
        raise InputError(exc.reason, source, exc.line, fld) from None
