"""Bond failures, fragments, size distributions and the ballast breakage index.

Known answers:
* a bond graph of 9 spheres (a chain 0-1-2-3-4-5 and 6-7-8) with bonds 2-3 and 7-8 broken
  has the fragments {0,1,2}, {3,4,5}, {6,7}, {8}; a clump's members are one fragment;
* `analysis_runs.Stones`: two stones of 1000 spheres (diameter D/10, D = 40 mm) each; all
  999 bonds of stone 0 break (600 in tension, then 399 in shear) at steps 100..1098. The
  PSD before is 100 % at size D, after 50 % at D/10 and 50 % at D, and with the maximum
  breakage boundary from 0 % at 0.075 mm to 100 % at D the areas are A = 50 and
  B = 50 (L - 1) [% decade], L = log10(D / 0.075 mm), so BBI = 1/L = 0.36670 (exact to
  rounding: the integration is exact for step curves and a linear boundary).
"""
import numpy as np
import pytest

import analysis
from analysis import breakage, fragments
from analysis_runs import Stones, write
from fakesim import FakeSim

CHAIN = np.array([[0, 1], [1, 2], [2, 3], [3, 4], [4, 5], [6, 7], [7, 8]])
BROKEN = [2, 6]            # bonds 2-3 and 7-8


def chain_run(path, table, body=None):
    """``table``: the 7 bonds in the run file's bond table (bond_i, bond_j, bond_intact);
    otherwise no bonds in the file, the intact ones only as contacts flagged bonded."""
    x = np.column_stack([np.arange(9) * 0.02, np.zeros(9), np.zeros(9)])
    intact = lambda s, k: np.isin(np.arange(7), BROKEN, invert=True) | (k < 5)  # noqa: E731

    def contacts(s, k):
        p = CHAIN[intact(s, k)]
        return {"i": p[:, 0], "j": p[:, 1], "bonded": np.ones(len(p), bool)}
    sim = FakeSim(centers=x, radii=0.01, n_walls=1, n_bonds=7 if table else 0,
                  bond_pairs=CHAIN if table else None, body=body,
                  n_bodies=0 if body is None else int(max(body)) + 1,
                  agglomerate=[0] * 6 + [1] * 3,
                  script={"position": lambda s, k: x, "bond_intact": intact,
                          "contacts": contacts})
    write(sim, path, 10, every=5)
    return path


@pytest.mark.parametrize("table", [True, False], ids=["bond-table", "bonded-contacts"])
def test_fragments_of_a_known_bond_graph(tmp_path, table):
    p = analysis.open_run(chain_run(tmp_path / "run.h5", table))
    assert fragments.fragment_labels(p, 0).values.tolist() == [0] * 6 + [1] * 3
    lab = fragments.fragment_labels(p, -1)
    assert lab.values.tolist() == [0, 0, 0, 1, 1, 1, 2, 2, 3]
    assert lab.attrs["n_fragments"] == 4
    fr = fragments.fragments(p, -1)
    assert fr["n_spheres"].values.tolist() == [3, 3, 2, 1]
    assert fr["agglomerate"].values.tolist() == [0, 0, 1, 1]
    v = 4 / 3 * np.pi * 0.01 ** 3
    np.testing.assert_allclose(fr["volume"].values, np.array([3, 3, 2, 1]) * v, rtol=1e-12)
    np.testing.assert_allclose(fr["mass"].values, 2700.0 * fr["volume"].values, rtol=1e-12)
    np.testing.assert_allclose(fr["centroid"].values[0], [0.02, 0, 0], atol=1e-15)
    assert fragments.fragment_counts(p).values.tolist() == [2, 4, 4]


def test_clump_members_are_one_fragment(tmp_path):
    """Spheres 2 and 3 in one rigid body: the broken bond 2-3 does not split them."""
    p = chain_run(tmp_path / "run.h5", True, body=[-1, -1, 0, 0, -1, -1, -1, -1, -1])
    assert fragments.fragment_labels(p, -1).values.tolist() == [0] * 6 + [1, 1, 2]


@pytest.fixture(scope="module")
def stones(tmp_path_factory):
    st = Stones()
    d = tmp_path_factory.mktemp("stones")
    return (st, analysis.open_run(st.make(d / "table.h5", with_table=True)),
            analysis.open_run(st.make(d / "contacts.h5")))


def test_psd_and_breakage_index(stones):
    st, p_table, p_contacts = stones
    D = st.D
    L = np.log10(D / 0.075e-3)
    for p in (p_table, p_contacts):
        fr0, fr1 = fragments.fragments(p, 0), fragments.fragments(p, -1)
        assert fr0.sizes["fragment"] == 2 and fr1.sizes["fragment"] == 1001
        np.testing.assert_allclose(fr0["size"].values, D, rtol=1e-12)
        psd = fragments.size_distribution(p, -1, sieves=[D / 20, D / 5, 2 * D])
        np.testing.assert_allclose(psd.values, [0, 50, 100], atol=1e-9)
        assert psd.attrs["units"] == "%" and psd["size"].attrs["units"] == "m"
        b = fragments.breakage_index(p)
        assert float(b["A"]) == pytest.approx(50.0, rel=1e-9)
        assert float(b["B"]) == pytest.approx(50.0 * (L - 1), rel=1e-9)
        assert float(b["BBI"]) == pytest.approx(1 / L, rel=1e-9)
        assert float(b["BBI"]) == pytest.approx(0.36670, abs=1e-5)
        # nothing broken: BBI 0
        assert float(fragments.breakage_index(p, 0, 0)["BBI"]) == 0.0


def test_bond_failures_over_time_mode_and_agglomerate(stones):
    st, p_table, p_contacts = stones
    bf = breakage.bond_failures(p_table)
    t = bf["time"].values
    expect = np.searchsorted(st.break_step * st.dt, t, side="right")
    np.testing.assert_array_equal(bf["total"].values, expect)
    np.testing.assert_array_equal(bf["tension"].values, np.minimum(expect, 600))
    np.testing.assert_array_equal(bf["shear"].values, np.maximum(expect - 600, 0))
    np.testing.assert_allclose(bf["fraction"].values, expect / 1998)
    assert bf["total"].values[-1] == 999
    # the history's own count (RunWriter: events written so far) lags one sample here,
    # because the builder appends the events of a step after the sample of that step
    h = p_table["history"]
    np.testing.assert_array_equal(h["broken_bonds"].values[1:], bf["total"].values[:-1])
    m = breakage.failures_by_mode(p_table)
    assert m.sel(mode="tension") == 600 and m.sel(mode="shear") == 399
    for p in (p_table, p_contacts):         # bond table, or nearest sphere to the event
        a = breakage.failures_by_agglomerate(p)
        assert a["agglomerate"].values.tolist() == [0, 1]
        assert a["broken"].values.tolist() == [999, 0]
    a = breakage.failures_by_agglomerate(p_table)
    np.testing.assert_array_equal(p_table["bond_i"].values, st.pairs[:, 0])
    assert a["bonds"].values.tolist() == [999, 999]
    np.testing.assert_allclose(a["fraction"].values, [1.0, 0.0])


def test_broken_fraction_vs_strain(stones):
    st, p, _ = stones
    bf = breakage.broken_fraction_vs_strain(p)
    # a frame at the end of every run(50) call: steps 0, 50, ..., 1200; bonds broken by
    # step s: those with break_step <= s, of 1998
    steps = p["step"].values
    assert list(steps) == list(range(0, 1201, 50))
    np.testing.assert_allclose(bf.values, np.searchsorted(st.break_step, steps, "right") / 1998)
    np.testing.assert_allclose(bf["axial_strain"].values, 0.0, atol=1e-15)   # spheres fixed


def test_real_simulation_bond_break(tmp_path):
    """`ballast.Simulation`: a bonded chain 0-1-2-3 (no gravity) whose halves fly apart at
    1 m/s each, the middle bond weak (1e5 Pa), the outer ones unbreakable in practice
    (1e12 Pa). The middle bond breaks in tension and nothing else: one event, mode tension;
    fragments {0, 1} and {2, 3} at the end (one before); agglomerate 0 lost 1 of its 3 bonds."""
    ballast = pytest.importorskip("ballast")
    try:
        Simulation = ballast.Simulation
    except ImportError as exc:
        pytest.skip(str(exc))
    scene = ballast.Scene(gravity=(0, 0, 0))
    scene.add_material("granite", density=2700.0, youngs_modulus=1e8, restitution=0.5)
    for k in range(4):
        scene.add_sphere(center=(0.02 * k, 0, 0), radius=0.01, material="granite",
                         velocity=(-1.0 if k < 2 else 1.0, 0, 0))
    for k in range(3):
        scene.add_bond(k, k + 1, model="parallel", tensile_strength=1e5 if k == 1 else 1e12,
                       shear_strength=1e12)
    scene.set_agglomerate([0, 1, 2, 3], 0)
    sim = Simulation(scene, seed=1, progress=False)
    w = sim.add(ballast.RunWriter(tmp_path / "run.h5", every=200, history_every=50))
    sim.run(steps=2000)
    w.close()
    run = analysis.open_run(tmp_path / "run.h5")
    assert run["bond_i"].values.tolist() == [0, 1, 2]
    assert run["bond_intact"].values[-1].tolist() == [1, 0, 1]
    assert fragments.fragment_labels(run, 0).values.tolist() == [0, 0, 0, 0]
    assert fragments.fragment_labels(run, -1).values.tolist() == [0, 0, 1, 1]
    assert breakage.failures_by_mode(run).values.tolist() == [1, 0]
    a = breakage.failures_by_agglomerate(run)
    assert a["broken"].values.tolist() == [1] and a["bonds"].values.tolist() == [3]
    assert breakage.bond_failures(run)["total"].values[-1] == 1
