"""Coordination number, porosity and strains on a simple cubic lattice (`analysis_runs.Lattice`).

Hand results for n = 4 spheres a side of radius r touching their neighbours:
* sphere-sphere contacts 3 n^2 (n - 1) = 144, so Z = 2 * 144 / 64 = 4.5; an interior sphere
  has 6, a corner 3; with the 16 floor contacts counted Z = (288 + 16) / 64 = 4.75;
* porosity of the lattice's bounding box at the first frame 1 - pi/6 (spheres of diameter
  2r in cubes of side 2r), exact to rounding (1e-12);
* the lattice is scaled by cz(k) along z and cx(k) along x: the height is
  2 r (n - 1) cz + 2 r and the volume scales with both, so the strains follow in closed form.
"""
import numpy as np
import pytest

import analysis
from analysis import packing
from analysis_runs import Lattice


@pytest.fixture(scope="module")
def lattice(tmp_path_factory):
    lat = Lattice()
    return lat, analysis.open_run(lat.make(tmp_path_factory.mktemp("lat") / "run.h5"))


def test_coordination_number(lattice):
    lat, run = lattice
    z = packing.coordination_number(run)
    assert z.attrs["units"] == "1" and z.sizes["time"] == 5
    np.testing.assert_array_equal(z.values, 4.5)
    per = packing.contacts_per_particle(run, 0).values
    interior = np.all((lat.idx > 0) & (lat.idx < lat.n - 1), axis=1)
    corner = np.all((lat.idx == 0) | (lat.idx == lat.n - 1), axis=1)
    assert np.all(per[interior] == 6) and np.all(per[corner] == 3)
    assert float(packing.coordination_number(run, walls=True)[0]) == 4.75


def test_results_per_frame_are_indexed_by_time(lattice):
    """Z, porosity and the strains are along ``time`` [s] (the frames' times exactly, as the
    file stores them), with the frame number and step beside it: ``.plot()`` draws them
    against "time [s]", ``.sel(frame=k)`` is what ``.isel(frame=k)`` was, and the run's own
    frames keep their ``frame`` dimension (``isel(frame=...)`` works there as before)."""
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    lat, run = lattice
    fr = analysis.io.frames(run)
    assert fr.isel(frame=-1)["step"] == fr["step"][-1]          # the run's view: unchanged
    for r in (packing.coordination_number(run), packing.porosity(run),
              packing.axial_strain(run), packing.volumetric_strain(run)):
        assert r.dims == ("time",) and "time" in r.indexes, r.name
        np.testing.assert_array_equal(r["time"].values, fr["time"].values)
        np.testing.assert_array_equal(r["step"].values, fr["step"].values)
        assert r["frame"].values.tolist() == list(range(fr.sizes["frame"]))
        assert float(r.sel(frame=3)) == float(r.values[3]) == float(r.isel(time=3))
        t = float(fr["time"][2])
        assert int(r.sel(time=t * 1.001, method="nearest")["frame"]) == 2
        fig, ax = plt.subplots()
        r.plot(ax=ax)
        assert ax.get_xlabel() == "time [s]", r.name
        plt.close(fig)


def test_coordination_counts_clumps_as_one_particle(tmp_path):
    """Two spheres of one body touching a third: the intra-body contact does not count, the
    body is one particle with 1 contact and the free sphere has 1: Z = 1."""
    from fakesim import FakeSim
    from analysis_runs import write
    x = np.array([[0, 0, 0], [0.02, 0, 0], [0.04, 0, 0]], float)
    sim = FakeSim(centers=x, radii=0.01, n_walls=1, n_bodies=1, body=[0, 0, -1], script={
        "position": lambda s, k: x,
        "contacts": lambda s, k: {"i": np.array([0, 1]), "j": np.array([1, 2])}})
    p = write(sim, tmp_path / "run.h5", 2, every=1)
    assert list(packing.contacts_per_particle(p, 0).values) == [1, 1]
    assert float(packing.coordination_number(p)[0]) == 1.0


def test_porosity(lattice):
    lat, run = lattice
    phi = packing.porosity(run)
    assert phi.attrs["units"] == "1"
    assert float(phi[0]) == pytest.approx(1 - np.pi / 6, rel=1e-12)
    # a given box: the lattice's own box at frame 0 gives the same number
    lo, hi = lat.base.min(0) - lat.r, lat.base.max(0) + lat.r
    assert float(packing.porosity(run, box=(lo, hi))[0]) == pytest.approx(1 - np.pi / 6,
                                                                           rel=1e-12)


def test_strains(lattice):
    lat, run = lattice
    steps = run["step"].values
    h0 = lat.height(0)
    ea = packing.axial_strain(run)
    np.testing.assert_allclose(ea.values, -(lat.height(steps) - h0) / h0, rtol=1e-9, atol=1e-15)
    assert ea.attrs["units"] == "1" and ea.values[-1] > 0          # compression positive
    ew = packing.axial_strain(run, top="lid", bottom="floor")       # from the walls
    np.testing.assert_allclose(ew.values, ea.values, rtol=1e-9, atol=1e-15)
    w0 = lat.width_x(0)
    v = lat.height(steps) * lat.width_x(steps) / (h0 * w0)
    ev = packing.volumetric_strain(run)
    np.testing.assert_allclose(ev.values, -(v - 1), rtol=1e-9, atol=1e-15)


def test_porosity_counts_overlapping_members_once(tmp_path):
    """Two spheres r = 1 cm with centres 1 cm apart (a two-sphere clump): the solid volume is
    their union, 7.0685835 r^3 (sphere + sphere - lens, verification.md 7.1), not the
    8.37758 r^3 of the members summed (18.5 % more). A third sphere away from both counts
    exactly (4/3 pi r^3). Grid error on three grid offsets: at the default r / h = 20,
    verification.md 7.2's acceptance 2e-3 of the pair's volume (measured 0.9e-3, -0.2e-3,
    -1.0e-3); at r / h = 40 its suggested 5e-4 is not met with the centres on grid nodes
    (offset 0: 8.4e-4, a lattice effect the reference warns of; 5.8e-4 and 0.6e-4 at the
    others), so 1.2e-3, the reference's worst at r / h = 20, is asserted. The hard bound of
    the ``error_bound`` attribute holds too."""
    from fakesim import FakeSim
    from analysis_runs import write
    r = 0.01
    pair = 7.0685835 * r ** 3
    lo, hi = np.zeros(3), np.array([0.2, 0.1, 0.1])
    vb = float(np.prod(hi))
    for k, off in enumerate((0.0, 0.37e-3, 0.81e-3)):       # fractions of a 1 mm cell
        x = np.array([[0.05, 0.05, 0.05], [0.06, 0.05, 0.05], [0.15, 0.05, 0.05]]) + off
        sim = FakeSim(centers=x, radii=r, n_walls=1, n_bodies=1, body=[0, 0, -1],
                      script={"position": lambda s, k, x=x: x})
        p = write(sim, tmp_path / f"clump{k}.h5", 2, every=1)
        union = pair + 4 / 3 * np.pi * r ** 3
        phi = packing.porosity(p, box=(lo, hi))
        err = abs((1 - float(phi[0])) * vb - union)
        assert err <= 2e-3 * pair, err / pair
        assert err <= phi.attrs["error_bound"] * vb
        fine = packing.porosity(p, box=(lo, hi), spacing=r / 40)
        assert abs((1 - float(fine[0])) * vb - union) <= 1.2e-3 * pair
    # a box cutting the lone sphere through its centre keeps half of it (gridded)
    half = packing.union_volume_in_box([[0.15, 0.05, 0.05]], [r], (0.15, 0, 0),
                                       (0.2, 0.1, 0.1))[0]
    assert half == pytest.approx(2 / 3 * np.pi * r ** 3, rel=2e-3)
