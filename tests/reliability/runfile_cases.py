"""Damaged and foreign run files, and the readers that must survive them.

`make_good` writes a small real run (3 spheres dropped on a floor, a checkpoint at every
frame); `make_cases` derives from it the damaged-file matrix (truncations, zeros, garbage
over data chunks, foreign HDF5/netCDF files, wrong schema, FIFO, devices, files of killed
writers, bad checkpoint arrays). `Readers` reads a file with every reader in a separate
process (`runfile_worker`) under a timeout, and `judge` turns the answer into the outcome
class the issue counts: ``clean`` (a RunFileError / InputError where an error is due),
``ok`` (accepted with the content that is there: every complete frame and nothing else,
bitwise), ``traceback``, ``hang``, ``crash`` or ``wrong`` (accepted with content that is not
there, or refused where the file is readable).
"""
from __future__ import annotations

import hashlib
import json
import os
import select
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
READERS = ("info", "open_run", "dataset", "datatree", "restart")
#: frames of the good run (every EVERY steps from step 0) and its writer's settings
FRAMES, EVERY = 16, 20


def child_env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(HERE)] + (
        [env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env["OMP_NUM_THREADS"] = "1"
    return env


def scene():
    """Two spheres resting on a floor (touching it and each other, about their static
    overlap) and one falling onto them: contacts in every frame."""
    import ballast
    s = ballast.Scene(gravity=(0.0, 0.0, -9.81))
    s.add_material("granite", density=2700.0, normal_stiffness=1e5, restitution=0.5,
                   friction=0.5)
    s.add_spheres([(0, 0, 0.01 - 1e-6), (0.0199, 0, 0.01 - 1e-6), (0.005, 0.003, 0.04)], 0.01,
                  "granite")
    s.add_plane(point=(0, 0, 0), normal=(0, 0, 1), material="granite", name="floor")
    return s


def write_run(path, frames=FRAMES, kill_after=None, **writer):
    """Run the scene with a RunWriter to ``path`` for ``frames`` frames (the same run, step
    for step, in every process: no thread or seed dependence)."""
    import ballast
    sim = ballast.Simulation(scene(), progress=False, threads=1)
    w = sim.add(ballast.RunWriter(path, every=EVERY, **writer))
    sim.run(steps=EVERY * (frames - 1))
    if kill_after is not None:
        os.kill(os.getpid(), signal.SIGKILL)
    w.close()
    return path


def sha(a):
    return hashlib.sha1(np.ascontiguousarray(a).tobytes()).hexdigest()[:16]


@dataclass
class Truth:
    """What the good run holds: per frame step and position digest, the checkpoints."""
    steps: list
    pos: list
    pos_by_step: dict


def truth_of(path):
    import h5py
    with h5py.File(path, "r") as f:
        steps = [int(s) for s in f["step"][...]]
        pos = [sha(p) for p in f["position"][...]]
    return Truth(steps, pos, dict(zip(steps, pos)))


@dataclass
class Case:
    """A file and, per reader, what is due: ``("error",)`` or ``("frames", n)`` (accepted
    with the first n frames of the good run; the restart: a checkpoint at one of the good
    run's frame steps >= the step of frame n - 1); ``("either", n)``: a clean error or the
    first n frames."""
    name: str
    path: str
    due: dict = field(default_factory=dict)

    def expect(self, reader):
        return self.due.get(reader, self.due.get("*"))


KILLED_AT_START = r"""
import os, signal, sys
import runfile_cases as rc
import ballast.writer as bw
orig = bw.RunWriter._define
def define(self, nc, sim):
    orig(self, nc, sim)
    os.kill(os.getpid(), signal.SIGKILL)          # before SWMR is switched on
bw.RunWriter._define = define
rc.write_run(sys.argv[1])
"""

KILLED_MID_RUN = r"""
import sys
import runfile_cases as rc
rc.write_run(sys.argv[1], frames=int(sys.argv[2]), kill_after=True)
"""


def _child(code, *args):
    subprocess.run([sys.executable, "-c", code, *map(str, args)], env=child_env(),
                   cwd=str(ROOT), capture_output=True, timeout=120)


def chunk_offset(path, name, index=0):
    """Byte offset and size of chunk ``index`` of dataset ``name`` (HDF5's chunk index)."""
    import h5py
    with h5py.File(path, "r", swmr=True, libver="latest") as f:
        info = f[name].id.get_chunk_info(index)
        return info.byte_offset, info.size


#: the cases of `make_cases`, in order (known before the files exist: pytest's parameters)
CASE_NAMES = (
    "good", "missing", "empty", "signature-only", "superblock-only",
    *(f"cut-{p:02d}pct" for p in (1, 5, 10, 25, 50, 75, 90, 95, 99)), "cut-1-byte",
    "zeros", "zeros-4k-middle", "text", "random", "garbage-time-chunk",
    "garbage-position-chunk", "garbage-checkpoint-chunk", "appended-garbage",
    "foreign-hdf5", "plain-hdf5", "netcdf4", "netcdf3", "schema-version-2",
    "schema-version-missing", "schema-version-text", "schema-other", "no-position",
    "scene-not-toml", "cut-between-resizes", "frame-begun-not-finished",
    "checkpoint-v-1-row", "checkpoint-pair-index", "checkpoint-x-dtype", "checkpoint-none",
    "fifo", "directory", "dev-zero", "dev-null", "killed-at-start", "killed-mid-run")

#: what a clean error must say (a regular expression), beyond naming the file
MESSAGES = {
    **{f"cut-{p:02d}pct": "truncated" for p in (1, 5, 10, 25, 50, 75, 90, 95, 99)},
    "cut-1-byte": "truncated", "signature-only": "truncated", "superblock-only": "truncated",
    "missing": "does not exist", "empty": "not an HDF5 file",
    "garbage-time-chunk": "dataset '/time'.*checksum",
    "garbage-position-chunk": "dataset '/position'",
    "garbage-checkpoint-chunk": "checkpoint array 'v'.*checksum",
    "schema-version-2": "schema_version 2; this reader knows 1",
    "schema-version-missing": "no 'schema_version'",
    "schema-version-text": "schema_version 'one'",
    "schema-other": "not a ballastdem-run run file", "foreign-hdf5": "not a ballastdem-run",
    "plain-hdf5": "not a ballastdem-run", "netcdf4": "not a ballastdem-run",
    "no-position": "missing position",
    "checkpoint-v-1-row": "'v' has 1 rows; the scene has 3 spheres",
    "checkpoint-pair-index": "index 1000000000, outside 0 .. 2",
    "checkpoint-x-dtype": "'x'", "checkpoint-none": "no complete checkpoint",
    "fifo": "is a FIFO", "directory": "is a directory", "dev-zero": "character device",
    "dev-null": "character device", "killed-at-start": "does not exist.*killed during start-up",
}


def make_cases(good, d):
    """The damaged-file matrix derived from the run file ``good`` in folder ``d``."""
    import h5py
    d = Path(d)
    d.mkdir(parents=True, exist_ok=True)
    data = Path(good).read_bytes()
    size = len(data)
    cases = [Case("good", str(good), {"*": ("frames", FRAMES)})]
    err = {"*": ("error",)}

    def put(name, content, due=err):
        p = d / f"{name}.h5"
        p.write_bytes(content)
        cases.append(Case(name, str(p), dict(due)))
        return p

    def copy(name, due=err):
        return put(name, data, due)

    cases.append(Case("missing", str(d / "missing.h5"), err))
    put("empty", b"")
    put("signature-only", data[:8])
    put("superblock-only", data[:48])
    for pct in (1, 5, 10, 25, 50, 75, 90, 95, 99):
        put(f"cut-{pct:02d}pct", data[:size * pct // 100])
    put("cut-1-byte", data[:-1])
    put("zeros", bytes(size))
    mid = size // 2 // 4096 * 4096
    # (frame data: the restart, reading the checkpoint only, may accept it)
    put("zeros-4k-middle", data[:mid] + bytes(4096) + data[mid + 4096:],
        {"*": ("error",), "restart": ("either", FRAMES)})
    put("text", b"time,step,position\n0,0,1.0\n" * 50)
    put("random", np.random.default_rng(17).bytes(size))
    # garbage over data chunks: must be reported, not returned
    rng = np.random.default_rng(4)
    # (the restart reads the checkpoint only: frame data damaged elsewhere is no concern)
    frame_bad = {"*": ("error",), "restart": ("frames", FRAMES)}
    for name, ds, due in (("garbage-time-chunk", "time", frame_bad),
                          # `ballast info` reads no positions: for it the file is fine
                          ("garbage-position-chunk", "position",
                           {**frame_bad, "info": ("frames", FRAMES)}),
                          ("garbage-checkpoint-chunk", "checkpoint/slot1/v",
                           {"*": ("frames", FRAMES), "restart": ("error",)})):
        off, n = chunk_offset(good, ds, 0)
        junk = rng.bytes(min(n, 4096))
        put(name, data[:off] + junk + data[off + len(junk):], due)
    put("appended-garbage", data + rng.bytes(4096), {"*": ("frames", FRAMES)})
    # foreign files
    p = d / "foreign.h5"
    with h5py.File(p, "w") as f:
        f["position"] = np.zeros((3, 3))
        f.attrs["schema"] = "something-else"
    cases.append(Case("foreign-hdf5", str(p), err))
    p = d / "plain.h5"
    with h5py.File(p, "w") as f:
        f["time"] = np.zeros(3)
    cases.append(Case("plain-hdf5", str(p), err))
    import xarray as xr
    ds = xr.Dataset({"time": ("frame", np.arange(3.0)),
                     "position": (("frame", "sphere", "xyz"), np.zeros((3, 2, 3)))})
    p = d / "netcdf4.h5"
    ds.to_netcdf(p, engine="h5netcdf")
    cases.append(Case("netcdf4", str(p), err))
    p = d / "netcdf3.h5"
    ds.to_netcdf(p, engine="scipy")
    cases.append(Case("netcdf3", str(p), err))

    # edited copies of the good file (h5py, append mode)
    def edited(name, fn, due=err):
        p = copy(name, due)
        with h5py.File(p, "a") as f:
            fn(f)
        return p
    edited("schema-version-2", lambda f: f.attrs.__setitem__("schema_version", 2))
    edited("schema-version-missing", lambda f: f.attrs.__delitem__("schema_version"))
    edited("schema-version-text", lambda f: f.attrs.__setitem__("schema_version", "one"))
    edited("schema-other", lambda f: f.attrs.__setitem__("schema", "ballastdem-sweep"))
    edited("no-position", lambda f: f.__delitem__("position"))
    edited("scene-not-toml", lambda f: f.attrs.__setitem__("scene", "[[[ not toml"),
           {"*": ("frames", FRAMES), "restart": ("error",)})

    def cut_position(f):
        f["position"].resize(FRAMES - 1, axis=0)
    edited("cut-between-resizes", cut_position, {"*": ("frames", FRAMES - 1)})

    def unfinished_time(f):
        f["time"][FRAMES - 1] = np.nan
    edited("frame-begun-not-finished", unfinished_time, {"*": ("frames", FRAMES - 1)})

    # checkpoint arrays that do not fit the scene: only the restart reads them
    ck_bad = {"*": ("frames", FRAMES), "restart": ("error",)}

    def current_slot(f):
        return f"checkpoint/slot{int(f['checkpoint/current'][()])}"

    def one_velocity_row(f):
        g = f[current_slot(f)]
        g["v"].resize(1, axis=0)
        g["ckpt_v"].resize(1, axis=0)
    edited("checkpoint-v-1-row", one_velocity_row, ck_bad)

    def pair_out_of_range(f):
        g = f[current_slot(f)]
        name = "pair_j" if g["pair_j"].shape[0] else "wall_sphere"
        assert g[name].shape[0], "the good run has no contact at its last checkpoint"
        g[name][0] = 10 ** 9
    edited("checkpoint-pair-index", pair_out_of_range, ck_bad)

    def wrong_dtype(f):
        g = f[current_slot(f)]
        g["x"].attrs["numpy_dtype"] = "<f4"
    edited("checkpoint-x-dtype", wrong_dtype, ck_bad)

    def no_checkpoint(f):
        f["checkpoint/current"][()] = -1
        for s in ("slot0", "slot1"):
            f[f"checkpoint/{s}/step"][()] = -1
    edited("checkpoint-none", no_checkpoint, ck_bad)

    # not regular files
    fifo = d / "fifo.h5"
    os.mkfifo(fifo)
    cases.append(Case("fifo", str(fifo), err))
    (d / "dir.h5").mkdir()
    cases.append(Case("directory", str(d / "dir.h5"), err))
    for dev in ("zero", "null"):
        p = d / f"dev-{dev}.h5"
        os.symlink(f"/dev/{dev}", p)
        cases.append(Case(f"dev-{dev}", str(p), err))
    # writers killed with SIGKILL (in their own processes)
    p = d / "killed-at-start.h5"
    _child(KILLED_AT_START, p)
    cases.append(Case("killed-at-start", str(p), {"*": ("either", 0), "restart": ("error",)}))
    p = d / "killed-mid-run.h5"
    _child(KILLED_MID_RUN, p, 9)
    cases.append(Case("killed-mid-run", str(p), {"*": ("frames", 9)}))
    return cases


class Readers:
    """Reader processes (`runfile_worker`), one request at a time, each under ``timeout``
    [s]: a request that takes longer is a hang (the process is killed and a new one
    started), a process that dies is a crash."""

    def __init__(self, timeout=10.0, out=None):
        self.timeout = timeout
        self.out = str(out or ".")
        self.proc = None

    def _start(self):
        self.proc = subprocess.Popen(
            [sys.executable, str(HERE / "runfile_worker.py")], stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=child_env(),
            cwd=str(ROOT))
        line = self._line(120)
        if line is None or not json.loads(line).get("ready"):
            raise RuntimeError("the reader process did not start")

    def _line(self, timeout):
        r, _, _ = select.select([self.proc.stdout], [], [], timeout)
        if not r:
            return None
        return self.proc.stdout.readline()

    def _stop(self):
        if self.proc is not None:
            if self.proc.poll() is None:
                self.proc.kill()
            self.proc.wait()
            self.proc = None

    def read(self, reader, path):
        if self.proc is None or self.proc.poll() is not None:
            self._start()
        t0 = time.perf_counter()
        self.proc.stdin.write(json.dumps({"reader": reader, "path": path, "out": self.out})
                              + "\n")
        self.proc.stdin.flush()
        line = self._line(self.timeout)
        dt = time.perf_counter() - t0
        if line is None:
            self._stop()
            return {"outcome": "hang", "seconds": dt}
        if not line:
            code = self.proc.wait()
            self.proc = None
            return {"outcome": "crash", "returncode": code, "seconds": dt}
        ans = json.loads(line)
        ans["seconds"] = dt
        return ans

    def close(self):
        if self.proc is not None and self.proc.poll() is None:
            self.proc.stdin.close()
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                pass
        self._stop()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def judge(ans, due, truth):
    """The outcome class of a reader's answer ``ans`` for what is ``due``:
    clean / ok / traceback / hang / crash / wrong."""
    out = ans["outcome"]
    if out in ("traceback", "hang", "crash"):
        return out
    kind = due[0]
    if out == "clean":
        return "clean" if kind in ("error", "either") else "wrong"
    # accepted
    if kind == "error":
        return "wrong"
    n = due[1]
    if "step" in ans:               # the restart: a checkpoint of one of the good frames
        k = truth.steps.index(ans["step"]) if ans["step"] in truth.steps else -1
        good = (k >= max(n - 1, 0) and ans["x"] == truth.pos[k] and ans["finite"])
        return "ok" if good else "wrong"
    if ans["n"] != n:
        return "wrong"
    if "pos" in ans and (ans["pos"] != truth.pos[:n] or ans["steps"] != truth.steps[:n]
                         or not ans["time_ok"]):
        return "wrong"
    return "ok"


def matrix(cases, truth, readers=READERS, timeout=10.0, out=None):
    """``{(case, reader): (outcome class, answer)}`` for every case and reader."""
    res = {}
    with Readers(timeout, out) as r:
        for c in cases:
            for reader in readers:
                ans = r.read(reader, c.path)
                res[(c.name, reader)] = (judge(ans, c.expect(reader), truth), ans)
    return res


def counts(res):
    """Per reader: tried, and the number of each outcome class."""
    out = {}
    for (_, reader), (cls, _) in res.items():
        row = out.setdefault(reader, {"tried": 0})
        row["tried"] += 1
        row[cls] = row.get(cls, 0) + 1
    return out


if __name__ == "__main__":           # python tests/reliability/runfile_cases.py [DIR]
    import tempfile
    sys.path[:0] = [str(ROOT), str(HERE)]      # this checkout's ballast, not an installed one
    d = Path(sys.argv[1] if len(sys.argv) > 1 else tempfile.mkdtemp())
    d.mkdir(parents=True, exist_ok=True)
    good = write_run(d / "good.h5")
    truth = truth_of(good)
    cases = make_cases(good, d / "cases")
    t0 = time.perf_counter()
    res = matrix(cases, truth, timeout=float(os.environ.get("READER_TIMEOUT", 10)),
                 out=str(d))
    for (name, reader), (cls, ans) in res.items():
        if cls not in ("clean", "ok"):
            print(f"{name:28s} {reader:9s} {cls:9s} {ans.get('error', '')} "
                  f"{str(ans.get('message', ''))[:110]}")
    print(f"{len(cases)} files, {time.perf_counter() - t0:.1f} s")
    for reader, row in counts(res).items():
        print(reader, json.dumps(row))
