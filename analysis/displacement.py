"""Sphere displacement since a reference frame: the one definition used by the display
(``color_by="displacement"``, the ``--stats`` table) and the exports (VTU, Parquet).

The displacement of sphere i at frame k since frame r is ``position[k, i] - position[r, i]``
[m] (the reference frame r defaults to 0, the first frame written; negative r counts from the
end). The run file keeps every sphere in every frame, in the same order, so the difference is
per sphere.

>>> import numpy as np
>>> displacement([[1.0, 2.0, 3.5]], [[1.0, 2.0, 3.0]])
array([[0. , 0. , 0.5]])
>>> magnitude_unit(0.004)            # the colour bar of a few millimetres is in mm
('mm', 1000.0)
"""
from __future__ import annotations

import numpy as np

__all__ = ["displacement", "displacement_magnitude", "magnitude_unit", "frame_displacement"]


def displacement(position, reference):
    """Displacement [m], (N, 3): ``position`` [m] minus ``reference`` [m], sphere by sphere."""
    p = np.asarray(position, float)
    r = np.asarray(reference, float)
    if p.shape != r.shape:
        raise ValueError(f"displacement: the frame has {p.shape[0]} spheres and the reference "
                         f"frame {r.shape[0]} (expected the same spheres)")
    return p - r


def displacement_magnitude(position, reference):
    """Length [m] of each sphere's displacement, (N,)."""
    return np.linalg.norm(displacement(position, reference), axis=1)


def magnitude_unit(high):
    """Unit for showing displacements up to ``high`` [m]: ``("mm", 1e3)`` below 1 m, else
    ``("m", 1.0)``; the factor turns metres into the unit. Ballast beds move millimetres: a
    bar labelled 0.5 .. 4 mm reads better than 0.0005 .. 0.004 m."""
    return ("mm", 1e3) if abs(float(high)) < 1.0 else ("m", 1.0)


def frame_displacement(run, frame, since=0):
    """Displacement [m], (N, 3), of every sphere at ``frame`` since frame ``since`` of a run
    (a path or a DataTree of `analysis.open_run`)."""
    from .io import _frame_index, as_run, frames
    tree = as_run(run)
    k, r = _frame_index(tree, frame), _frame_index(tree, since)
    pos = frames(tree)["position"]
    return displacement(pos.isel(frame=k).values, pos.isel(frame=r).values)
