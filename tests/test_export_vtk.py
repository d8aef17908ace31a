"""ParaView and notebook exports (analysis.vtk): VTU/PVD series of spheres, walls and contacts,
and `to_pyvista` MultiBlocks, checked against what the run file holds.

The run is scripted (tests/render_runs.py), so every number is known: 3 spheres of radii 10,
20 and 30 mm over 3 frames 1 ms apart, the middle one moving 5 mm along x per frame; a floor
(plane z = 0), a tilted plane that cuts the scene box in a polygon, and a two-triangle mesh lid
lowered 10 mm per frame; 2 contacts in frame 0, 3 in frame 1 (one with the floor), 0 in frame
2. Comparisons are exact where the export copies numbers, 1e-12 m where it computes them.
"""
import re
import xml.etree.ElementTree as ET

import h5py
import meshio
import numpy as np
import pytest

from render_runs import write_run

from analysis.vtk import to_pyvista, to_vtu

R = np.array([0.01, 0.02, 0.03])
P0 = np.array([[0.1, 0.1, 0.05], [0.2, 0.1, 0.05], [0.3, 0.15, 0.06]])
LID = [[0.0, 0.0, 0.2], [0.4, 0.0, 0.2], [0.4, 0.3, 0.2], [0.0, 0.3, 0.2]]


def _positions():
    return np.stack([P0 + [[0, 0, 0], [0.005 * k, 0, 0], [0, 0, 0]] for k in range(3)])


def _contacts():
    def c(i, j, fz):
        return {"i": i, "j": j, "normal_force": [[0, 0, f] for f in fz]}
    return [c([0, 1], [1, 2], [3.0, 4.0]), c([0, 1, 2], [1, 2, -1], [1.0, 2.0, 7.0]),
            c([], [], [])]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    path = tmp_path_factory.mktemp("vtk") / "run.h5"
    walls = [dict(type="plane", point=(0, 0, 0), normal=(0, 0, 1), name="floor"),
             dict(type="plane", point=(0.35, 0.2, 0.0), normal=(1, 1, 1), name="tilted"),
             dict(type="mesh", name="lid", vertices=LID, triangles=[[0, 1, 2], [0, 2, 3]])]
    off = np.zeros((3, 3, 3))
    off[:, 2, 2] = [0.0, -0.01, -0.02]
    return str(write_run(str(path), _positions(), radius=R, walls=walls, contacts=_contacts(),
                         wall_offsets=off))


@pytest.fixture(scope="module")
def files(run, tmp_path_factory):
    return to_vtu(run, tmp_path_factory.mktemp("out") / "bed")


def _series(files, tag):
    pat = re.compile(rf"bed{tag}_\d{{4}}\.vtu$")
    return [f for f in files if pat.search(f)]


def _pvd_times(path):
    root = ET.parse(path).getroot()
    return [(float(d.get("timestep")), d.get("file")) for d in root.iter("DataSet")]


def test_sphere_series_has_true_size_arrays_and_displacement(run, files):
    with h5py.File(run, "r") as f:
        radius, pos, times = f["radius"][...], f["position"][...], f["time"][...]
    sph = _series(files, "")
    assert len(sph) == 3
    for k, p in enumerate(sph):
        m = meshio.read(p)
        np.testing.assert_array_equal(m.points, pos[k])
        np.testing.assert_array_equal(m.point_data["radius"], radius)
        np.testing.assert_array_equal(m.point_data["diameter"], 2.0 * radius)
        np.testing.assert_allclose(m.point_data["displacement"], pos[k] - pos[0], atol=1e-12)
        # the middle sphere moved 5 mm per frame along x, the others not at all
        np.testing.assert_allclose(m.point_data["displacement_magnitude"],
                                   [0.0, 0.005 * k, 0.0], atol=1e-12)
    # the PVD collections: one entry per frame, at the frame's time
    for tag in ("", "_walls", "_contacts"):
        pvd = [f for f in files if f.endswith(f"bed{tag}.pvd")]
        assert len(pvd) == 1
        got = _pvd_times(pvd[0])
        assert [t for t, _ in got] == [float(t) for t in times]
        assert [name for _, name in got] == [f"bed{tag}_{k:04d}.vtu" for k in range(3)]


def test_glyph_recipe_gives_true_size_spheres(run):
    """ParaView's Sphere glyph has radius 0.5; scaled by ``diameter`` with factor 1 each
    sphere spans its diameter (the same glyph, in pyvista)."""
    import pyvista as pv
    sph = to_pyvista(run, 0)["spheres"]
    for k in range(3):
        one = sph.extract_points([k], adjacent_cells=False)
        g = one.glyph(scale="diameter", factor=1.0, geom=pv.Sphere(radius=0.5,
                                                                 theta_resolution=64,
                                                                 phi_resolution=64),
                      orient=False)
        b = np.asarray(g.bounds).reshape(3, 2)
        # a 64-segment polygonal sphere reaches the full radius at its poles (z) and within
        # 1 - cos(pi/64) = 0.12 % around the equator
        np.testing.assert_allclose(b[:, 1] - b[:, 0], 2 * R[k], rtol=2e-3)


def test_contacts_are_line_cells_with_forces(run, files):
    with h5py.File(run, "r") as f:
        count, pos = f["contacts/frame_count"][...], f["position"][...]
        start = f["contacts/frame_start"][...]
        fn = f["contacts/normal_force"][...]
        point = f["contacts/point"][...]
    import pyvista as pv
    con = _series(files, "_contacts")
    assert [c.endswith(f"_{k:04d}.vtu") for k, c in enumerate(con)] == [True] * 3
    for k, p in enumerate(con):
        m = pv.read(p)       # VTK's reader, as ParaView (meshio cannot read an empty grid)
        assert m.n_cells == count[k] == [2, 3, 0][k]
        assert set(m.celltypes) <= {pv.CellType.LINE}
        sl = slice(start[k], start[k] + count[k])
        if count[k]:
            np.testing.assert_array_equal(m.cell_data["normal_force"], fn[sl])
            np.testing.assert_allclose(m.cell_data["normal_force_magnitude"],
                                       np.linalg.norm(fn[sl], axis=1), rtol=1e-15)
        if k == 1:       # 0-1, 1-2 between centres; 2 with the floor: centre to contact point
            ends = m.points[m.cell_connectivity.reshape(-1, 2)]
            np.testing.assert_array_equal(ends[0], pos[1][[0, 1]])
            np.testing.assert_array_equal(ends[1], pos[1][[1, 2]])
            np.testing.assert_array_equal(ends[2], [pos[1][2], point[sl][2]])


def test_walls_series_planes_clipped_to_the_bed_box_and_meshes_moved(run, files):
    wal = _series(files, "_walls")
    # the scene box: spheres (centre +- radius), the lid's vertices and the planes' points,
    # 3 % of the diagonal added on every side (analysis.walls.scene_box)
    ext = np.concatenate([P0 - R[:, None], P0 + R[:, None], LID, [[0, 0, 0], [0.35, 0.2, 0]]])
    lo, hi = ext.min(axis=0), ext.max(axis=0)
    pad = 0.03 * np.linalg.norm(hi - lo)
    lo, hi = lo - pad, hi + pad
    for k, p in enumerate(wal):
        m = meshio.read(p)
        quads, tris = m.cells_dict["quad"], m.cells_dict["triangle"]
        assert len(quads) == 1 and len(tris) == 2 and "polygon" in m.cells_dict
        wall = dict(zip([c.type for c in m.cells], m.cell_data["wall"]))
        assert list(wall["quad"]) == [0] and list(wall["triangle"]) == [2, 2]
        assert list(wall["polygon"]) == [1]
        floor = m.points[quads[0]]
        np.testing.assert_allclose(floor[:, 2], 0.0, atol=1e-15)
        np.testing.assert_allclose(np.sort(np.unique(floor[:, 0])), [lo[0], hi[0]], atol=1e-12)
        np.testing.assert_allclose(np.sort(np.unique(floor[:, 1])), [lo[1], hi[1]], atol=1e-12)
        lid = m.points[np.unique(tris)]
        np.testing.assert_allclose(lid, np.asarray(LID) + [0, 0, -0.01 * k], atol=1e-12)
        # the tilted plane's polygon lies in its plane, inside the box
        poly = m.points[m.cells_dict["polygon"][0]]
        np.testing.assert_allclose((poly - [0.35, 0.2, 0.0]) @ np.ones(3), 0.0, atol=1e-12)
        assert np.all(poly >= lo - 1e-12) and np.all(poly <= hi + 1e-12)


def test_to_pyvista_blocks(run):
    import analysis
    for mb in (to_pyvista(run, 1), analysis.open_run(run).ballast.to_pyvista(1)):
        assert mb.keys() == ["spheres", "walls", "contacts"]
        s, w, c = mb["spheres"], mb["walls"], mb["contacts"]
        assert s.n_points == 3 and s.n_verts == 3
        np.testing.assert_array_equal(s["diameter"], 2 * R)
        np.testing.assert_allclose(s["displacement_magnitude"], [0, 0.005, 0], atol=1e-12)
        assert w.n_cells == 4 and list(w.cell_data["wall"]) == [0, 1, 2, 2]
        assert list(w.field_data["wall_name"]) == ["floor", "tilted", "lid"]
        assert c.n_lines == 3
        np.testing.assert_array_equal(c.cell_data["normal_force"][:, 2], [1.0, 2.0, 7.0])
        assert mb.field_data["time"][0] == pytest.approx(1e-3, abs=1e-15)
    assert to_pyvista(run, -1)["contacts"].n_cells == 0
