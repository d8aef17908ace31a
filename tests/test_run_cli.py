"""End to end with the real core: restart continuity, SIGKILL and Ctrl-C survival, a reader
following a run, and the command line."""
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import xarray as xr

import ballast
from ballast.runfile import describe, read_checkpoint

R = 0.01


def _scene(n_side=6):
    rng = np.random.default_rng(7)
    s = ballast.Scene(gravity=(0, 0, -9.81))
    s.add_material("stone", density=2600.0, normal_stiffness=1e5, restitution=0.5, friction=0.5,
                   rolling_friction=0.05, stiffness_ratio=0.5, damping_ratio=0.5)
    g = np.stack(np.meshgrid(*[np.arange(n_side)] * 3, indexing="ij"), -1).reshape(-1, 3)
    c = (g + 0.5) * 1.96 * R + rng.uniform(-0.02, 0.02, g.shape) * R      # neighbours overlap
    s.add_spheres(c, R * rng.uniform(0.97, 1.0, len(c)), "stone",
                  velocities=rng.normal(0, 0.05, c.shape))
    L = n_side * 1.96 * R
    s.add_plane((0, 0, 0), (0, 0, 1), "stone", name="floor",
                motion=ballast.Sinusoid((0, 0, 0.0005), frequency=20.0))
    s.add_plane((0, 0, 0), (1, 0, 0), "stone", name="x0")
    s.add_plane((L, 0, 0), (-1, 0, 0), "stone", name="x1")
    v = np.array([(0, 0, 0), (0, L, 0), (0, L, L), (0, 0, L)], float) + (0, 0, 0)
    s.add_mesh(v + (0, 0, 0), [(0, 1, 2), (0, 2, 3)], "stone", name="ywall0")
    s.add_mesh(np.array([(0, 0, 0), (L, 0, 0), (L, 0, L), (0, 0, L)], float),
               [(0, 2, 1), (0, 3, 2)], "stone", name="y0")
    s.add_plane((0, L, 0), (0, -1, 0), "stone", name="y1")
    return s


def test_restart_continues_bitwise(tmp_path):
    # a run stopped at step 1500 and continued from its checkpoint must reach step 3000 with
    # exactly the state of an uninterrupted run (1 thread; contact history, tangential and
    # rolling springs, wall contacts and a moving floor all carried by the checkpoint)
    scene = _scene()
    full = ballast.Simulation(scene, threads=1, progress=False)
    full.run(steps=3000)
    part = ballast.Simulation(scene, threads=1, progress=False)
    path = tmp_path / "part.h5"
    w = part.add(ballast.RunWriter(path, every=500))
    part.run(steps=1500)
    w.close()
    assert read_checkpoint(path)["scalars"]["step"] == 1500
    cont = ballast.Simulation.restart(path, threads=1, progress=False)
    assert cont.step == 1500 and cont.time == part.time and cont.dt == full.dt
    cont.run(steps=1500)
    assert len(full.contacts()["i"]) > 100
    for name in ("position", "velocity", "angular_velocity"):
        assert np.array_equal(getattr(cont.spheres, name), getattr(full.spheres, name)), name
    assert np.array_equal(cont.wall_forces(), full.wall_forces())
    assert cont.time == full.time


def _write_scene(tmp_path, steps=400000, every=200):
    p = tmp_path / "scene.toml"
    s = _scene()
    s.run_settings = {"steps": steps, "output_every": every, "history_every": 50}
    p.write_text(s.to_toml())
    return p


def _env():
    env = dict(os.environ)
    env["OMP_NUM_THREADS"] = "1"
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _start_run(scene, out):
    """`ballast run` in a child process (1 thread, unbuffered). SIGINT is reset to its
    default in the child: a test run started in the background of a non-interactive shell
    ignores SIGINT, the child would inherit that and the Ctrl-C test would see no Ctrl-C."""
    return subprocess.Popen([sys.executable, "-m", "ballast.cli", "run", str(scene), "-o",
                             str(out), "-q"], env=_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _frames(path):
    try:
        with xr.open_dataset(path, engine="h5netcdf", cache=False,
                             driver_kwds={"swmr": True, "libver": "latest"}) as ds:
            t = ds.time.values
        return int(np.count_nonzero(np.isfinite(t)))
    except (OSError, ValueError, KeyError):
        return 0


def _wait_frames(path, n, timeout=120):
    t0 = time.time()
    seen = 0
    while time.time() - t0 < timeout:
        if path.exists():
            seen = _frames(path)
            if seen >= n:
                return seen
        time.sleep(0.1)
    raise AssertionError(f"only {seen} frames after {timeout} s")


def test_sigkill_leaves_every_flushed_frame_and_a_follower_sees_them(tmp_path):
    # `ballast run` writes in one process; this process follows the file (the frame count
    # never decreases and every frame it reports has its time written), then SIGKILLs the
    # writer; the file must open with xarray holding at least every frame seen before the kill
    scene = _write_scene(tmp_path)
    out = tmp_path / "run.h5"
    proc = _start_run(scene, out)
    try:
        counts = []
        _wait_frames(out, 2)
        for _ in range(15):
            counts.append(_frames(out))
            time.sleep(0.1)
        assert counts == sorted(counts) and counts[-1] > counts[0]
        seen = _wait_frames(out, counts[-1] + 3)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    with xr.open_dataset(out, engine="h5netcdf",
                         driver_kwds={"swmr": True, "libver": "latest"}) as ds:
        t = ds.time.values
        n = int(np.count_nonzero(np.isfinite(t)))
        assert n >= seen
        assert np.all(np.diff(t[:n]) > 0)
        assert np.all(np.isfinite(ds.position.values[:n]))
        assert ds.position.attrs["units"] == "m"
    assert "not closed" in describe(out) or "open" in describe(out)
    # and the crashed run can be continued from its checkpoint
    sim = ballast.Simulation.restart(out, progress=False)
    sim.run(steps=10)


def test_ctrl_c_stops_cleanly(tmp_path):
    scene = _write_scene(tmp_path)
    out = tmp_path / "run.h5"
    proc = _start_run(scene, out)
    _wait_frames(out, 3)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err.decode()
    assert b"flushed and valid" in err
    info = describe(out)
    assert "closed cleanly" in info
    with xr.open_dataset(out, engine="h5netcdf") as ds:      # a plain open works: closed file
        n = ds.sizes["frame"]
        assert n >= 3 and np.all(np.isfinite(ds.time.values))
    ck = read_checkpoint(out)
    assert ck["scalars"]["step"] >= 0


def test_cli_run_and_info(tmp_path):
    scene = _write_scene(tmp_path, steps=600, every=200)
    out = tmp_path / "small.h5"
    r = subprocess.run([sys.executable, "-m", "ballast.cli", "run", str(scene), "-o", str(out),
                        "-q"], env=_env(), capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([sys.executable, "-m", "ballast.cli", "info", str(out)], env=_env(),
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0
    assert "frames: 4" in r.stdout and "spheres: 216" in r.stdout and "floor" in r.stdout
    # a bad scene gets the InputError's file/line/field and exit status 2
    bad = tmp_path / "bad.toml"
    bad.write_text(scene.read_text().replace("restitution = 0.5", "restitution = 1.5"))
    r = subprocess.run([sys.executable, "-m", "ballast.cli", "run", str(bad), "-o",
                        str(tmp_path / "x.h5")], env=_env(), capture_output=True, text=True)
    assert r.returncode == 2
    assert "bad.toml" in r.stderr and "restitution" in r.stderr and "line" in r.stderr
