"""Settlement, cycles, resilient displacement and modulus on a synthetic sleeper record.

`analysis_runs.Sleeper` writes (through the real RunWriter) a sleeper whose settlement is
s(t) = D(t) + A (1 - cos 2 pi f t)/2 under the load F(t) = F0 + F1 (1 - cos 2 pi f t)/2,
sampled 40 times per cycle so the samples fall on every peak and valley. Hand results:

* permanent settlement after cycle N: D(N/f) = a + b ln N (the valley of cycle N);
* resilient displacement of cycle N: A + D((N - 1/2)/f) - (D((N - 1)/f) + D(N/f))/2
  (the chord correction of the log drift, computed here from D itself);
* load amplitude F1; modulus (F1 / 0.05 m^2) / (s_r / 0.30 m).

Everything is float64 arithmetic on the same numbers, so the tolerance is 1e-9 relative
(a few hundred rounding steps of 1e-16); the fit of a + b ln N to exact points returns a and
b to 1e-9 relative as well.
"""
import numpy as np
import pytest
import xarray as xr

import analysis
from analysis import settlement as st
from analysis_runs import Sleeper


@pytest.fixture(scope="module")
def sleeper(tmp_path_factory):
    sl = Sleeper()
    return sl, sl.make(tmp_path_factory.mktemp("sl") / "run.h5")


def test_settlement_vs_time(sleeper):
    sl, path = sleeper
    s = st.settlement(path)          # the default wall is the one named 'sleeper'
    assert s.attrs["units"] == "m" and s.attrs["wall"] == "sleeper"
    np.testing.assert_allclose(s.values, sl.s(s["time"].values), rtol=1e-12, atol=1e-18)
    F = st.load(path)
    assert F.attrs["units"] == "N"
    np.testing.assert_allclose(F.values, sl.F(F["time"].values), rtol=1e-12)


def test_settlement_and_load_are_indexed_by_time(sleeper):
    """One value per history sample along ``time`` [s] (the samples' times as stored), with
    the sample number and step beside it: ``.plot()`` draws against "time [s]" (it drew
    against "sample"), ``.sel(sample=k)`` is what ``.isel(sample=k)`` was, and the history
    itself keeps its ``sample`` dimension (``isel(sample=...)`` there as before)."""
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    sl, path = sleeper
    h = analysis.open_group(path, "history")
    run = analysis.open_run(path)
    for r in (st.settlement(path), st.load(path), run.ballast.settlement()):
        assert r.dims == ("time",) and "time" in r.indexes
        np.testing.assert_array_equal(r["time"].values, h["time"].values)
        np.testing.assert_array_equal(r["step"].values, h["step"].values)
        k = 7
        assert int(h.isel(sample=k)["step"]) == int(r.sel(sample=k)["step"])
        assert float(r.sel(sample=k)) == float(r.isel(time=k)) == float(r.values[k])
        # samples every 5e-3 s: 0.0351 s is nearest the sample at 0.035 s (k = 7)
        assert int(r.sel(time=0.0351, method="nearest")["sample"]) == k
        fig, ax = plt.subplots()
        r.plot(ax=ax)
        assert ax.get_xlabel() == "time [s]"
        plt.close(fig)


def test_cycles_permanent_resilient_modulus(sleeper):
    sl, path = sleeper
    c = st.cycles(path)              # frequency from the scene's wall motion, area from mesh
    N = c["cycle"].values
    assert list(N) == list(range(1, 13))
    assert c.attrs["frequency"] == 5.0
    assert c.attrs["area"] == pytest.approx(sl.footprint, rel=1e-12)    # closed box: half
    assert c.attrs["depth"] == pytest.approx(sl.depth, rel=1e-12)
    f = sl.f
    np.testing.assert_allclose(c["permanent"].values, sl.a + sl.b * np.log(N), rtol=1e-9)
    res = sl.A + sl.D((N - 0.5) / f) - 0.5 * (sl.D((N - 1) / f) + sl.D(N / f))
    np.testing.assert_allclose(c["resilient"].values, res, rtol=1e-9)
    np.testing.assert_allclose(c["load_amplitude"].values, sl.F1, rtol=1e-12)
    np.testing.assert_allclose(c["stiffness"].values, sl.F1 / res, rtol=1e-9)
    np.testing.assert_allclose(c["modulus"].values,
                               (sl.F1 / sl.footprint) / (res / sl.depth), rtol=1e-9)
    for v, u in (("permanent", "m"), ("resilient", "m"), ("modulus", "Pa"),
                 ("stiffness", "N/m"), ("t_peak", "s")):
        assert c[v].attrs["units"] == u
    # after many cycles the chord correction vanishes: s_r -> A (exactly A in cycle 1,
    # where the drift is linear)
    assert c["resilient"].values[0] == pytest.approx(sl.A, rel=1e-9)


def test_settlement_fit(sleeper):
    sl, path = sleeper
    fit = st.settlement_fit(st.cycles(path))
    assert float(fit["a"]) == pytest.approx(sl.a, rel=1e-9)
    assert float(fit["b"]) == pytest.approx(sl.b, rel=1e-9)
    assert float(fit["r2"]) == pytest.approx(1.0, abs=1e-12)
    assert fit["b"].attrs["units"] == "m" and int(fit["n"]) == 12


def test_explicit_arguments_and_estimated_frequency(sleeper):
    """Given area/depth are used as given; without a scene frequency the mean crossings of
    the load give f (to 1e-9: the crossings are interpolated on an exact cosine, and the
    linear interpolation error cancels between the crossings, one period apart)."""
    sl, path = sleeper
    run = analysis.open_run(path)
    h = run["history"]
    f = st.estimate_frequency(h["time"].values, st.load(run).values)
    assert f == pytest.approx(sl.f, rel=1e-9)
    c = st.cycles(run, wall="sleeper", frequency=f, area=0.1, depth=0.6)
    np.testing.assert_allclose(c["modulus"].values,
                               (sl.F1 / 0.1) / (c["resilient"].values / 0.6), rtol=1e-12)
    # starting later drops the cycles before: the first is then the one starting at 1.0 s
    late = st.cycles(run, start=1.0)
    assert late.sizes["cycle"] == 7
    np.testing.assert_allclose(late["permanent"].values, sl.a + sl.b * np.log(np.arange(6, 13)),
                               rtol=1e-9)


def test_accessor_and_errors(sleeper):
    sl, path = sleeper
    run = analysis.open_run(path)
    assert float(run.ballast.settlement_fit()["b"]) == pytest.approx(sl.b, rel=1e-9)
    ds = xr.open_dataset(path, engine=analysis.backend.BallastBackend)
    assert float(ds.ballast.settlement_fit()["a"]) == pytest.approx(sl.a, rel=1e-9)
    with pytest.raises(KeyError, match="no wall named 'nope'.*floor, sleeper"):
        st.settlement(path, wall="nope")
    with pytest.raises(ValueError, match="axis must be"):
        st.settlement(path, axis="w")


# ------------------------------------------------------------- a run with a cyclic_test
INFO = dict(t0=0.2, frequency=5.0, cycles=10, sleeper_area=0.04, bed_depth=0.25,
            sand_on_top=0.5e-3, sleeper_wall="sleeper",
            # the rest of the schema's keys (ballast.runfile.TEST_ATTRIBUTES), unused here
            program={"type": "sinusoid", "mean": 3000.0, "amplitude": 2500.0,
                     "frequency": 5.0},
            sleeper_width=0.2, sleeper_length=0.2, kn=1e6,
            servo={"every": 5, "alpha": 1.0, "v_max": 0.1, "layers": 1.0, "cn": 0.0},
            porosity=0.4, n_spheres=100, dt=1e-5)


@pytest.fixture(scope="module")
def seated(tmp_path_factory):
    """The synthetic sleeper with the test description a cyclic box writes: seated at
    t0 = 0.2 s (one load period in), 10 cycles counted from there, area and depth given."""
    from ballast.scenes.cyclic_box import write_test_info
    sl = Sleeper()
    path = sl.make(tmp_path_factory.mktemp("seated") / "run.h5")
    write_test_info(str(path), INFO)
    return sl, str(path)


def test_cycles_zero_at_end_of_seating(seated):
    """With ``cyclic_test``: settlement zero at t0, windows from t0, at most ``cycles``
    cycles, area and depth from the test. By hand (D of `Sleeper`): the valley after cycle N
    from t0 is at (N + 1)/f, so the permanent settlement is D((N+1)/f) - D(1/f) = b ln(N+1);
    seating D(1/f) - D(0) = a; from first contact a + b ln(N+1); less the sand on top."""
    sl, path = seated
    c = st.cycles(path)
    N = c["cycle"].values
    assert list(N) == list(range(1, 11)) and bool(c["complete"].all())
    assert c.attrs["zero"].startswith("end of seating") and c.attrs["start"] == 0.2
    assert c.attrs["area"] == 0.04 and c.attrs["depth"] == 0.25
    np.testing.assert_allclose(c["permanent"].values, sl.b * np.log(N + 1), rtol=1e-9)
    assert float(c["seating"]) == pytest.approx(sl.a, rel=1e-9)
    np.testing.assert_allclose(c["settlement_total"].values, sl.a + sl.b * np.log(N + 1),
                               rtol=1e-9)
    np.testing.assert_allclose(c["settlement_stones"].values,
                               sl.a + sl.b * np.log(N + 1) - 0.5e-3, rtol=1e-9)
    res = sl.A + sl.D((N + 0.5) / sl.f) - 0.5 * (sl.D(N / sl.f) + sl.D((N + 1) / sl.f))
    np.testing.assert_allclose(c["modulus"].values, (sl.F1 / 0.04) / (res / 0.25), rtol=1e-9)
    s = st.settlement(path)
    assert s.attrs["zero"] == c.attrs["zero"]
    assert float(s.sel(time=0.2, method="nearest")) == pytest.approx(0.0, abs=1e-15)


def test_incomplete_last_cycle_is_flagged(tmp_path):
    """A run stopped half-way through its 4th cycle: cycles 1-3 complete, the 4th listed
    with complete = False (its peak is the last sample, so no unloading: NaN permanent and
    modulus), and the fit and figures use the complete ones only."""
    sl = Sleeper()
    path = sl.make(tmp_path / "half.h5", cycles=3.5)
    c = st.cycles(path)
    assert list(c["cycle"].values) == [1, 2, 3, 4]
    assert list(c["complete"].values) == [True, True, True, False]
    assert np.isnan(c["permanent"].values[3]) and np.isnan(c["modulus"].values[3])
    assert int(st.settlement_fit(c)["n"]) == 3
    assert float(st.final_settlement(path)) == pytest.approx(sl.a + sl.b * np.log(3),
                                                             rel=1e-9)
    lines = st.cycle_lines(c)
    assert lines[-1].endswith("(incomplete cycle)") and "incomplete" not in lines[-2]


def test_demo_prints_the_accessors_numbers(seated, capsys):
    """`ballast demo` prints per cycle the settlement [mm], modulus [MPa] and tracking error
    [%] of ``run.ballast.cycles()``, to the digits printed (3, 2, 2 decimals), same file."""
    from ballast.cli.demo import print_cycles
    sl, path = seated
    print_cycles(path)
    out = capsys.readouterr().out.splitlines()
    c = analysis.open_run(path).ballast.cycles()
    assert "zero at the end of seating" in out[0]
    rows = [ln for ln in out if ln.strip().startswith("cycle")]
    assert len(rows) == c.sizes["cycle"] == 10
    for ln, s, e, te in zip(rows, c["permanent"].values, c["modulus"].values,
                            c["tracking_error"].values):
        got_s = ln.split("settlement")[1].split("mm")[0].strip()
        got_e = ln.split("modulus")[1].split("MPa")[0].strip()
        got_t = ln.split("tracking error")[1].split("%")[0].strip()
        assert got_s == f"{s * 1e3:.3f}" and got_e == f"{e / 1e6:.2f}"
        assert got_t == (f"{100 * te:.2f}" if np.isfinite(te) else "n/a")
