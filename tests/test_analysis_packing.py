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
    assert z.attrs["units"] == "1" and z.sizes["frame"] == 5
    np.testing.assert_array_equal(z.values, 4.5)
    per = packing.contacts_per_particle(run, 0).values
    interior = np.all((lat.idx > 0) & (lat.idx < lat.n - 1), axis=1)
    corner = np.all((lat.idx == 0) | (lat.idx == lat.n - 1), axis=1)
    assert np.all(per[interior] == 6) and np.all(per[corner] == 3)
    assert float(packing.coordination_number(run, walls=True)[0]) == 4.75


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
