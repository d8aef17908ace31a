"""Opening run files with `analysis` (no solver import): the DataTree, the backend, the
accessor, per-frame contacts and exports, laziness, files being written or left by a killed
writer, and clear errors for truncated and foreign files.

FakeSim's values are pure functions of (seed, step), so what a file must hold is recomputed
and compared exactly (the file stores float64/int64 as given).
"""
import importlib.metadata
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import meshio
import numpy as np
import pandas as pd
import pytest
import xarray as xr

import analysis
from analysis.backend import BallastBackend
from analysis.io import RunFileError
from analysis_runs import write
from fakesim import FakeSim

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent


def child_env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(TESTS)]
                                        + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    return env


@pytest.fixture(scope="module")
def fake(tmp_path_factory):
    sim = FakeSim()
    p = write(sim, tmp_path_factory.mktemp("fake") / "run.h5", 35, every=10, history_every=4)
    return sim, p


def test_open_run_tree(fake):
    sim, p = fake
    run = analysis.open_run(p)
    assert isinstance(run, xr.DataTree)
    assert set(run.children) == {"contacts", "history", "events"}
    assert run["step"].values.tolist() == [0, 10, 20, 30, 35]
    assert run.attrs["schema"] == "ballastdem-run" and run.attrs["source"] == str(p)
    for k, s in enumerate(run["step"].values):
        np.testing.assert_array_equal(run["position"].isel(frame=k).values,
                                      sim.spheres_at(int(s)).position)
    assert run["position"].attrs["units"] == "m"
    assert run["history"].sizes["time"] == 10        # the node is along time
    # per-frame contacts from the flat contact dimension
    for k, s in enumerate(run["step"].values):
        c = analysis.frame_contacts(run, k)
        exp = sim.contacts_at(int(s))
        for key in ("i", "j", "point", "normal_force", "tangential_force"):
            np.testing.assert_array_equal(c[key].values, exp[key])
        assert c.attrs["step"] == s
    df = analysis.contacts_dataframe(run)
    assert len(df) == int(run["contacts"]["frame_count"].sum())
    last = df[df.frame == 4]
    exp = sim.contacts_at(35)
    np.testing.assert_array_equal(last["fn"].values, np.linalg.norm(exp["normal_force"], axis=1))
    np.testing.assert_array_equal(last["wall"].values, np.where(exp["j"] < 0, -exp["j"] - 1, -1))


def test_backend_and_accessor(fake):
    sim, p = fake
    ds = xr.open_dataset(p, engine=BallastBackend)
    assert ds.sizes["frame"] == 5
    h = xr.open_dataset(p, engine=BallastBackend, group="history")
    assert h.sizes["sample"] == 10 and h["time"].attrs["units"] == "s"
    assert BallastBackend().guess_can_open(str(p))
    c = ds.ballast.contacts(-1)
    np.testing.assert_array_equal(c["i"].values, sim.contacts_at(35)["i"])
    t = ds["velocity"].ballast.summary(frame=-1)
    v = sim.spheres_at(35).velocity
    assert t.loc["velocity_x", "mean"] == pytest.approx(v[:, 0].mean(), rel=1e-12)
    assert t.loc["|velocity|", "max"] == pytest.approx(np.linalg.norm(v, axis=1).max())
    assert (t["units"] == "m/s").all()
    mag = ds["velocity"].ballast.magnitude()
    assert mag.attrs["units"] == "m/s"


def test_entry_point_name():
    """engine="ballast" names analysis.backend once the package is (re)installed from this
    tree; an older install that still points elsewhere is reported, not failed."""
    eps = [e for e in importlib.metadata.entry_points(group="xarray.backends")
           if e.name == "ballast"]
    if not eps or eps[0].value != "analysis.backend:BallastBackend":
        pytest.skip(f"installed entry point is {[e.value for e in eps]}; reinstall to use "
                    "analysis.backend:BallastBackend")
    assert eps[0].load() is BallastBackend


def test_statistics_table(fake):
    sim, p = fake
    t = analysis.stats.field_statistics(p, "radius")
    assert t.loc["radius", "count"] == 12
    assert t.loc["radius", "mean"] == pytest.approx(sim._radius.mean(), rel=1e-12)
    f = analysis.stats.frame_statistics(p, "velocity")
    exp = [np.linalg.norm(sim.spheres_at(s).velocity, axis=1).mean() for s in (0, 10, 20, 30, 35)]
    np.testing.assert_allclose(f["mean"].values, exp, rtol=1e-12)
    fn = analysis.stats.field_statistics(p, "fn", 4)
    assert fn.loc["fn", "max"] == pytest.approx(
        np.linalg.norm(sim.contacts_at(35)["normal_force"], axis=1).max())


def test_parquet_and_vtu(fake, tmp_path):
    sim, p = fake
    n = analysis.export.to_parquet(p, tmp_path / "c.parquet")
    back = pd.read_parquet(tmp_path / "c.parquet")
    assert len(back) == n == sum(sim.n_contacts_at(s) for s in (0, 10, 20, 30, 35))
    pd.testing.assert_frame_equal(back, analysis.contacts_dataframe(p), check_dtype=False)
    import json
    import pyarrow.parquet as pq
    meta = pq.read_schema(tmp_path / "c.parquet").metadata     # units as JSON, per column
    assert json.loads(meta[b"units"])["fn"] == "N"
    files = analysis.export.to_vtu(p, tmp_path / "vtu" / "run", frames_=[0, -1])
    # the spheres series first (then the walls and contacts series, tests/test_export_vtk.py)
    assert [os.path.basename(f) for f in files[:3]] == ["run_0000.vtu", "run_0004.vtu", "run.pvd"]
    m = meshio.read(files[1])
    np.testing.assert_array_equal(m.points, sim.spheres_at(35).position)
    np.testing.assert_array_equal(m.point_data["radius"], sim._radius)
    assert 'timestep="0.0035"' in open(files[2]).read()


# ------------------------------------------------------------------- bad files, laziness
def test_truncated_and_foreign_files(fake, tmp_path):
    _, p = fake
    cut = tmp_path / "cut.h5"
    data = Path(p).read_bytes()
    cut.write_bytes(data[: len(data) // 3])
    with pytest.raises(RunFileError, match=r"cut\.h5.*truncated"):
        analysis.open_run(cut)
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = 1
    with pytest.raises(RunFileError, match=r"other\.h5' is not a ballastdem-run run file"):
        analysis.open_run(other)
    text = tmp_path / "run.txt"
    text.write_text("hello")
    with pytest.raises(RunFileError, match="not an HDF5 file"):
        analysis.open_run(text)
    with pytest.raises(RunFileError, match="does not exist"):
        analysis.open_run(tmp_path / "none.h5")
    newer = tmp_path / "newer.h5"
    newer.write_bytes(data)
    with h5py.File(newer, "a") as f:
        f.attrs["schema_version"] = 2
    with pytest.raises(RunFileError, match="schema_version 2; this reader knows 1"):
        analysis.open_run(newer)


def _rchar():
    with open("/proc/self/io") as fh:
        return int(next(line for line in fh if line.startswith("rchar")).split()[1])


@pytest.mark.skipif(not os.path.exists("/proc/self/io"), reason="needs /proc/self/io")
def test_opening_does_not_read_the_frames(tmp_path):
    """A run of 60 frames x 2000 spheres (random float64, incompressible: about 8 MB of
    frame data): opening it and computing the settlement and the bond-failure counts reads
    under 1.5 MB (bytes read by the process, /proc/self/io rchar), while loading one
    frame's positions reads at least its 48 kB."""
    sim = FakeSim(n_spheres=2000, max_contacts=0)
    p = write(sim, tmp_path / "big.h5", 59, every=1, history_every=1, checkpoint_every=0)
    frame_bytes = 60 * 2000 * 3 * 8 * 3
    assert os.path.getsize(p) > 0.8 * frame_bytes
    # first the same calls on a small run, so that module imports (reading .py files, which
    # rchar counts) are done before the measurement
    small = write(FakeSim(), tmp_path / "small.h5", 5, every=1)
    analysis.breakage.bond_failures(analysis.open_run(small))
    analysis.settlement.settlement(small, wall="lid")
    r0 = _rchar()
    run = analysis.open_run(p)
    s = analysis.settlement.settlement(run, wall="lid")
    bf = analysis.breakage.bond_failures(run)
    used = _rchar() - r0
    assert s.sizes["time"] == 60 and bf.sizes["time"] == 60
    assert used < 1e6, used
    r1 = _rchar()
    run["position"].isel(frame=30).values
    assert _rchar() - r1 >= 2000 * 3 * 8 * 0.9


# ------------------------------------------------------------------- other processes
WRITER = r"""
import sys, time
from pathlib import Path
from fakesim import FakeSim
from ballast.writer import RunWriter
path, ack, total, burst = sys.argv[1], Path(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
sim = FakeSim()
w = sim.add(RunWriter(path, every=1, history_every=1))
print("ready", flush=True)
while w.frames_written < total:
    for _ in range(burst):
        sim.run(1)
    deadline = time.time() + 20          # wait until the reader has seen this burst
    while time.time() < deadline:
        try:
            if int(ack.read_text() or 0) >= w.frames_written:
                break
        except (FileNotFoundError, ValueError):
            pass
        time.sleep(0.005)
w.close()
print("done", flush=True)
"""


def test_reading_while_another_process_writes(tmp_path):
    """open_run in this process follows a writer process: the frame count grows through
    every burst, every frame seen is complete and holds exactly what was written, and its
    contacts are the writer's."""
    total, burst = 12, 4
    p, ack = tmp_path / "run.h5", tmp_path / "ack"
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(p), str(ack), str(total),
                             str(burst)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=child_env())
    ref, seen = FakeSim(), []
    try:
        assert proc.stdout.readline().strip() == "ready", proc.stderr.read()
        deadline = time.time() + 90
        while time.time() < deadline:
            run = analysis.open_run(p)
            n = run.sizes["frame"]
            if n:
                k = n - 1
                st = int(run["step"][k])
                assert np.all(np.isfinite(run["time"].values))
                np.testing.assert_array_equal(run["position"].isel(frame=k).values,
                                              ref.spheres_at(st).position)
                np.testing.assert_array_equal(analysis.frame_contacts(run, k)["i"].values,
                                              ref.contacts_at(st)["i"])
                c = run["contacts"]
                assert int(c["frame_start"][-1] + c["frame_count"][-1]) == c.sizes["contact"]
            seen.append(n)
            ack.write_text(str(n))
            if n >= total + 1:
                break
            time.sleep(0.01)
        assert proc.stdout.readline().strip() == "done", proc.stderr.read()
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    # the initial frame, then bursts of 4: the writer waits at 5, 9 and 13 frames
    assert seen == sorted(seen) and seen[-1] == total + 1
    assert set(range(burst + 1, total + 2, burst)) <= set(seen)


KILLED = r"""
import sys, time
from fakesim import FakeSim
from ballast.writer import RunWriter
sim = FakeSim()
w = sim.add(RunWriter(sys.argv[1], every=2, history_every=1))
while True:
    sim.run(2)
    print(w.frames_written, flush=True)
    time.sleep(0.002)
"""


def test_file_of_a_killed_writer(tmp_path):
    """After SIGKILL the file opens (SWMR) with at least every frame reported flushed, and
    the analysis functions work on it."""
    p = tmp_path / "run.h5"
    proc = subprocess.Popen([sys.executable, "-c", KILLED, str(p)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=child_env())
    try:
        flushed = 0
        while flushed < 6:
            line = proc.stdout.readline()
            assert line, proc.stderr.read()
            flushed = int(line)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    run = analysis.open_run(p)
    n = run.sizes["frame"]
    assert n >= flushed
    ref = FakeSim()
    st = int(run["step"][n - 1])
    np.testing.assert_array_equal(run["position"].isel(frame=n - 1).values,
                                  ref.spheres_at(st).position)
    s = analysis.settlement.settlement(run, wall="lid")
    assert s.sizes["time"] == run["history"].sizes["time"] > 0
    assert float(analysis.packing.coordination_number(run)[n - 1]) >= 0


def test_reader_agrees_with_h5netcdf(fake):
    """analysis reads groups straight through h5py (analysis.h5view); every variable,
    its dims and its attributes equal what xarray's h5netcdf engine reads."""
    _, p = fake
    run = analysis.open_run(p)
    for grp in (None, "contacts", "history", "events"):
        ref = xr.open_dataset(p, engine="h5netcdf", group=grp,
                              driver_kwds={"swmr": True, "libver": "latest"})
        # the groups as the file has them (the tree's history node is along time instead)
        ours = run.to_dataset(inherit=False) if grp is None else analysis.io.group(run, grp)
        # the labels analysis adds (analysis.io._label): xyz components and wall names
        added = set(ours.variables) - set(ref.variables)
        assert set(ref.variables) <= set(ours.variables) and added <= {"wall", "xyz"}, grp
        if "xyz" in added:
            assert ours["xyz"].values.tolist() == ["x", "y", "z"]
        if "wall" in added:
            assert ours["wall"].values.tolist() == run["wall_name"].values.astype(str).tolist()
        for name, v in ref.variables.items():
            assert ours[name].dims == v.dims, (grp, name)
            assert ours[name].attrs.get("units") == v.attrs.get("units"), (grp, name)
            a, b = ours[name].values, v.values
            if a.dtype.kind in "OU":
                assert a.astype(str).tolist() == b.astype(str).tolist()
            else:
                np.testing.assert_array_equal(a, b)
        assert set(ours.coords) - added == set(ref.coords), grp
        ref.close()
