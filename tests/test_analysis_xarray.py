"""The xarray-native view of run files (issue 18 part 1): named coordinates (wall names,
``xyz``, ``time`` as index along ``frame`` and ``sample``, ``cycle``), the ``ballast`` engine's
`open_datatree` (lazy), `guess_can_open` by the schema attribute, the accessor's signatures
and completion, `analysis.__version__` and ``dir(analysis)``.

The cyclic sleeper record (tests/analysis_runs.py `Sleeper`) stores the force on the sleeper
as F(t) = F0 + F1 (1 - cos 2 pi f t) / 2 exactly (float64 as given), so values picked by
name and by time are compared with F at the picked time to 1e-12 relative (round-off of the
cosine only).
"""
import importlib.metadata
import inspect
import os
import shutil

import h5py
import numpy as np
import pytest
import xarray as xr

import analysis
from analysis.accessor import DataArrayAccessor, DatasetAccessor
from analysis.backend import BallastBackend
from analysis_runs import Sleeper


@pytest.fixture(scope="module")
def sleeper(tmp_path_factory):
    rec = Sleeper()
    return rec, rec.make(tmp_path_factory.mktemp("xr") / "run.h5", cycles=3)


def test_walls_by_name_and_xyz(sleeper):
    rec, p = sleeper
    ds = analysis.open_group(p)
    assert ds["wall"].values.tolist() == ["floor", "sleeper"]
    f = ds.wall_force.sel(wall="sleeper", xyz="z")
    np.testing.assert_allclose(f.values, rec.F(ds["time"].values), rtol=1e-12)
    np.testing.assert_array_equal(f.values, ds.wall_force.isel(wall=1, xyz=2).values)
    run = analysis.open_run(p)
    np.testing.assert_array_equal(run["wall_force"].sel(wall="sleeper").values,
                                  ds.wall_force.isel(wall=1).values)
    for name in ("history", "contacts", "events"):
        g = analysis.open_group(p, name)      # each group alone has its xyz labels
        assert g["xyz"].values.tolist() == ["x", "y", "z"], name
    h = analysis.open_group(p, "history")
    assert h["wall"].values.tolist() == ["floor", "sleeper"]     # from the root's wall_name


def test_time_is_the_index_of_samples_and_frames(sleeper):
    rec, p = sleeper
    run = analysis.open_run(p)
    h = run["history"].to_dataset()
    # samples every 50 steps of 1e-4 s: t = 0.1012 s is nearest the sample at 0.1 s (step 1000)
    s = h.sel(time=0.1012, method="nearest")
    assert int(s["step"]) == 1000
    assert float(s.wall_force.sel(wall="sleeper", xyz="z")) == pytest.approx(rec.F(0.1),
                                                                             rel=1e-12)
    da = run["history"]["wall_force"].sel(time=0.1012, method="nearest")
    assert int(da["step"]) == 1000
    assert h.sizes["time"] == 121 and "time" in h.indexes          # the node's dimension
    g = analysis.open_group(p, "history")                          # the group alone keeps
    assert g.sizes["sample"] == 121 and "time" in g.indexes         # the file's dimension
    fr = analysis.io.frames(run)
    assert int(fr.sel(time=0.6)["step"]) == 6000
    assert int(fr.isel(frame=-1)["step"]) == 6000                  # positional still works
    ds = xr.open_dataset(p, engine=BallastBackend)
    assert "time" in ds.indexes and int(ds.sel(time=0.6, method="nearest")["step"]) == 6000


def test_cycles_along_cycle(sleeper):
    rec, p = sleeper
    c = analysis.settlement.cycles(p, wall="sleeper")
    assert "cycle" in c.indexes and c["cycle"].values.tolist() == [1, 2, 3]
    # selection by cycle number: the permanent settlement after cycle N is D(N/f) = a + b ln N
    # (Sleeper; the valley of cycle N is a sample), as test_analysis_settlement checks for
    # all N; rtol 1e-9 as there
    assert float(c["permanent"].sel(cycle=2)) == pytest.approx(rec.a + rec.b * np.log(2),
                                                               rel=1e-9)


def test_open_datatree_engine_is_lazy(sleeper):
    rec, p = sleeper
    tree = xr.open_datatree(p, engine=BallastBackend)
    assert set(tree.children) == {"contacts", "history", "events"}
    for node, name in ((tree, "position"), (tree["history"], "wall_force"),
                       (tree["contacts"], "normal_force"), (tree["events"], "position")):
        v = node[name].variable
        assert not v._in_memory and not isinstance(v._data, np.ndarray), name
    ref = analysis.open_run(p)
    np.testing.assert_array_equal(tree["history"]["wall_force"].values,
                                  ref["history"]["wall_force"].values)
    groups = xr.open_groups(p, engine=BallastBackend)
    assert list(groups) == ["/", "/contacts", "/history", "/events"]
    sub = xr.open_datatree(p, engine=BallastBackend, group="history")
    assert sub.sizes["time"] == 121


def test_guess_can_open_reads_the_schema(sleeper, tmp_path):
    _, p = sleeper
    b = BallastBackend()
    plain = tmp_path / "run.h5"
    with h5py.File(plain, "w") as f:
        f["x"] = 1
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f.attrs["schema"] = "somebody-else"
    dat = tmp_path / "x.dat"
    shutil.copy(p, dat)
    text = tmp_path / "notes.h5"
    text.write_text("not hdf5")
    assert b.guess_can_open(dat) and b.guess_can_open(str(p))
    assert not b.guess_can_open(plain) and not b.guess_can_open(other)
    assert not b.guess_can_open(text) and not b.guess_can_open(tmp_path / "none.h5")


def test_accessor_signatures_docs_and_completion(sleeper):
    _, p = sleeper
    sig = inspect.signature(DatasetAccessor.cycles)
    assert list(sig.parameters) == ["self", "wall", "axis", "frequency", "start", "area",
                                    "depth"]
    for cls in (DatasetAccessor, DataArrayAccessor):
        for name in cls._METHODS:
            member = getattr(cls, name)
            params = inspect.signature(member.fget if isinstance(member, property)
                                       else member).parameters.values()
            assert not any(q.kind is q.VAR_KEYWORD for q in params), name
            doc = inspect.getdoc(member) or ""
            assert "Examples" in doc and ">>>" in doc, f"{cls.__name__}.{name}"
    ds = analysis.open_group(p)
    assert {"cycles", "settlement", "contacts"} <= set(dir(ds.ballast))
    assert {"magnitude", "summary", "units"} <= set(dir(ds["velocity"].ballast))


def test_version_and_dir():
    try:
        expected = importlib.metadata.version("ballastdem")
    except importlib.metadata.PackageNotFoundError:
        expected = "0+unknown"
    assert analysis.__version__ == expected
    assert {"open_run", "report", "settlement", "backend", "io"} <= set(dir(analysis))


def _xarray_core_uses(path):
    """(imported xarray.core modules, attributes used on them) of one source file."""
    import ast
    tree = ast.parse(open(path).read())
    mods, aliases = [], set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("xarray.core"):
            mods.append(node.module)
            aliases |= {a.asname or a.name for a in node.names}
        elif isinstance(node, ast.Import):
            mods += [a.name for a in node.names if a.name.startswith("xarray.core")]
    used = {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)
            and isinstance(n.value, ast.Name) and n.value.id in aliases}
    return mods, used


def test_nothing_of_ours_imports_xarray_core():
    """xarray's public backend API only (issue 18 part 1): no module of `analysis` or
    `ballast` imports from ``xarray.core`` or names it; the lazy reader of analysis/h5view.py
    subclasses the public `xarray.backends.BackendArray` and implements the indexing itself."""
    import pathlib
    root = pathlib.Path(__file__).resolve().parents[1]
    found = {}
    for pkg in ("analysis", "ballast"):
        for f in (root / pkg).rglob("*.py"):
            mods, used = _xarray_core_uses(f)
            if mods or "xarray.core" in f.read_text():
                found[f.relative_to(root).as_posix()] = (mods, used)
    assert found == {}
    src = (root / "analysis" / "io.py").read_text()
    assert "FILE_CACHE" not in src and "file_manager" not in src


def _count_reads(monkeypatch):
    """The HDF5 reads of analysis/h5view.py, as (dataset name, key, bytes returned)."""
    import ballast.runfile
    reads, read_array = [], ballast.runfile.read_array

    def counted(ds, key=Ellipsis):
        a = read_array(ds, key)
        reads.append((ds.name.rsplit("/", 1)[-1], key, np.asarray(a).nbytes))
        return a
    monkeypatch.setattr(ballast.runfile, "read_array", counted)
    return reads


def test_open_reads_metadata_and_indexing_reads_only_the_selection(sleeper, monkeypatch):
    """Laziness, counted in HDF5 reads: opening a group reads no data variable (only the
    index coordinates xarray builds its indexes from), selecting reads nothing, and the
    values of one frame of ``position`` are one read of exactly that frame's bytes (n x 3
    float64), equal bitwise to the same frame cut from the whole array."""
    rec, p = sleeper
    reads = _count_reads(monkeypatch)
    ds = analysis.open_group(p)
    index_names = set(ds.indexes)
    assert {name for name, _, _ in reads} <= index_names, reads
    del reads[:]
    pos = ds["position"]
    nf, n = pos.sizes["frame"], pos.sizes["sphere"]
    assert nf >= 2 and pos.dtype == np.float64
    one = ds.isel(frame=1)
    outer = ds["position"].isel(frame=[nf - 1, 0], xyz=[2, 0])
    assert reads == []                                  # selection composes, reads nothing
    frame = one["position"].values
    assert len(reads) == 1 and reads[0][0] == "position"
    assert reads[0][2] == n * 3 * 8                     # one frame's bytes
    sel = outer.values
    assert len(reads) == 2 and reads[1][0] == "position"
    whole = ds["position"].values
    np.testing.assert_array_equal(frame, whole[1])
    np.testing.assert_array_equal(sel, whole[[nf - 1, 0]][:, :, [2, 0]])
    pts = xr.DataArray([n - 1, 0, 1], dims="pts")          # pointwise (vectorized)
    np.testing.assert_array_equal(ds["position"].isel(frame=pts % nf, sphere=pts).values,
                                  whole[[(n - 1) % nf, 0, 1 % nf], [n - 1, 0, 1]])


def test_load_compute_pickle_and_dask_chunks_give_the_same_bits(sleeper):
    """The lazy arrays behave as xarray's own: `.load`, `.compute`, a pickled Dataset and
    dask chunks (``chunks={}``) give the values read directly, bitwise."""
    import pickle
    rec, p = sleeper
    ref = analysis.open_group(p, "history")["wall_force"].values
    ds = analysis.open_group(p, "history")
    np.testing.assert_array_equal(ds.compute()["wall_force"].values, ref)
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(ds))["wall_force"].values, ref)
    np.testing.assert_array_equal(ds.load()["wall_force"].values, ref)
    pytest.importorskip("dask")
    dk = xr.open_dataset(p, engine=BallastBackend, group="history", chunks={})
    assert type(dk["wall_force"].data).__module__.startswith("dask")
    np.testing.assert_array_equal(dk["wall_force"].values, ref)
    np.testing.assert_array_equal(dk["wall_force"].isel(wall=1).compute().values, ref[:, 1])


def test_release_closes_the_handles_and_old_views_reopen(sleeper):
    """`analysis.io.release` closes the handles this package opened on the file (its own
    registry, not xarray's private cache); a Dataset opened before still reads, the same
    numbers bitwise, by reopening."""
    from analysis import h5view
    rec, p = sleeper
    ds = analysis.open_group(p, "history")
    before = ds["wall_force"].values.copy()
    managers = list(h5view._MANAGERS[os.path.realpath(p)])
    assert managers
    open_ids = [m.acquire().id.valid for m in managers]
    assert all(open_ids)
    files = [m.acquire() for m in managers]
    analysis.io.release(p)
    assert os.path.realpath(p) not in h5view._MANAGERS
    assert not any(f.id.valid for f in files)            # closed
    np.testing.assert_array_equal(ds["wall_force"].values, before)   # reopened on demand


def test_the_history_node_of_the_tree_selects_by_time(sleeper):
    """`DataTree.sel` selects along dimensions only, so the history node of `open_run` (and
    of ``xr.open_datatree(engine="ballast")``) has ``time`` as its dimension: the node itself
    selects by time. Samples are every 50 steps of 1e-4 s (Sleeper), so t = 0.1012 s is
    nearest the sample at 0.1 s (step 1000, sample 20), and the sleeper's force there is
    F(0.1) of the record, to 1e-12 relative (round-off of the cosine only)."""
    rec, p = sleeper
    for run in (analysis.open_run(p), xr.open_datatree(p, engine=BallastBackend)):
        node = run["history"].sel(time=0.1012, method="nearest")
        assert isinstance(node, xr.DataTree)
        assert int(node["step"]) == 1000 and int(node["sample"]) == 20
        f = float(node["wall_force"].sel(wall="sleeper", xyz="z"))
        assert f == pytest.approx(rec.F(0.1), rel=1e-12)
        window = run["history"].sel(time=slice(0.1, 0.2))
        assert window["step"].values.tolist() == list(range(1000, 2001, 50))
        assert int(run["history"].isel(time=-1)["step"]) == 6000
    # the analysis functions see the file's sample dimension (group), unchanged
    g = analysis.io.group(run, "history")
    ref = analysis.open_group(p, "history")
    assert g.dims == ref.dims and "time" in g.indexes and "sample" not in g.coords
    np.testing.assert_array_equal(g["wall_force"].values, ref["wall_force"].values)
    assert analysis.io.n_samples(run) == 121
