"""Force networks and force chains (Peters et al. 2005 criterion) on a known network.

`analysis_runs.Column`: a column of 5 spheres (radius r = 0.01 m) along z pressed between
floor and lid by F = 100 N at every contact, a row of 3 along x pressed between two side
walls by F, and two spectators touching the column sideways with 0.01 F. Hand results:
* particle stress of a column sphere: sigma_zz = 2 r F / V (two contacts, lever r each), of
  a row sphere sigma_xx = 2 r F / V; a spectator 0.01 r F / V, below the mean, so it is no
  chain member;
* chains: [0, 1, 2, 3, 4] (5 particles, length 8 r = 0.08 m, 0 deg from z) and [7, 8, 9]
  (3 particles, length 4 r, 90 deg); the spectator contacts are not chain links.
The numbers are sums of a few products of exact binary fractions: 1e-12 relative.
"""
import networkx as nx
import numpy as np
import pytest

import analysis
from analysis import forcechains as fc
from analysis import export
from analysis_runs import Column


@pytest.fixture(scope="module")
def column(tmp_path_factory):
    col = Column()
    return col, analysis.open_run(col.make(tmp_path_factory.mktemp("col") / "run.h5"))


def test_particle_stress(column):
    col, run = column
    s = fc.particle_stress(run, -1)
    assert s.attrs["units"] == "Pa"
    V = 4 / 3 * np.pi * col.r ** 3
    expect = 2 * col.r * col.F / V
    for k in range(5):
        assert float(s[k].sel(row="z", col="z")) == pytest.approx(expect, rel=1e-12)
    for k in (7, 8, 9):
        assert float(s[k].sel(row="x", col="x")) == pytest.approx(expect, rel=1e-12)
    assert float(s[5].sel(row="x", col="x")) == pytest.approx(0.01 * col.r * col.F / V,
                                                              rel=1e-12)


def test_known_chains(column):
    col, run = column
    chains, edges = fc.chains(run, -1)
    assert chains == [[0, 1, 2, 3, 4], [7, 8, 9]]
    st = fc.chain_statistics(run, -1)
    assert st["n_particles"].values.tolist() == [5, 3]
    np.testing.assert_allclose(st["length"].values, [8 * col.r, 4 * col.r], rtol=1e-12)
    np.testing.assert_allclose(st["span"].values, [8 * col.r, 4 * col.r], rtol=1e-12)
    np.testing.assert_allclose(st["orientation"].values, [0.0, 90.0], atol=1e-9)
    np.testing.assert_allclose(st["mean_force"].values, col.F, rtol=1e-12)
    assert st.attrs["criterion"].startswith("Peters et al. (2005)")
    e = fc.chain_edges(run, -1)
    assert sorted(zip(e["i"].values.tolist(), e["j"].values.tolist())) == \
        [(0, 1), (1, 2), (2, 3), (3, 4), (7, 8), (8, 9)]
    assert e["force"].attrs["units"] == "N"


def test_angle_criterion(column):
    """With a 0 deg tolerance the straight chains stay; a longer minimum length drops the
    row of 3."""
    col, run = column
    assert fc.chains(run, -1, angle=0.0)[0] == [[0, 1, 2, 3, 4], [7, 8, 9]]
    assert fc.chains(run, -1, min_length=4)[0] == [[0, 1, 2, 3, 4]]


def test_network_and_graphml(column, tmp_path):
    col, run = column
    g = fc.force_network(run, -1)
    assert g.number_of_nodes() == 10 and g.number_of_edges() == 8    # wall contacts excluded
    assert g.edges[0, 1]["fn"] == pytest.approx(col.F)
    assert g.edges[0, 1]["fz"] == pytest.approx(-col.F)     # force on the lower index
    p = tmp_path / "net.graphml"
    export.to_graphml(run, p)
    back = nx.read_graphml(p)
    assert back.number_of_edges() == 8
    assert float(back.edges["1", "5"]["fn"]) == pytest.approx(0.01 * col.F)
    export.to_graphml(run, tmp_path / "chains.graphml", chains_only=True)
    ch = nx.read_graphml(tmp_path / "chains.graphml")
    assert ch.number_of_edges() == 6
    assert {int(d["chain"]) for _, _, d in ch.edges(data=True)} == {0, 1}
    net = fc.chain_network(run, -1)
    assert [net.nodes[n]["chain"] for n in range(10)] == [0] * 5 + [-1, -1] + [1] * 3
    assert net.graph["criterion"] == fc.CRITERION
