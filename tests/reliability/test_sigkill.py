"""A writer killed with SIGKILL at 24 seeded random moments, start-up included, leaves either
no run file (killed before it took its name: only ``run.h5.part``, which the readers name in
their error) or one that ``ballast info``, `analysis.open_run` and the restart open, holding
the complete frames of the run bitwise (positions finite, time increasing) and a checkpoint
of one of them (issue 17, parts 2 and 4).

The writers are forked from a server process that has imported everything once (a fresh
interpreter per kill would cost seconds), and each one reports its phases on the server's
stdout: ``built`` (the Simulation exists; next comes the RunWriter's start-up) and
``attached`` (the writer has published the file). 8 kills fall at a random delay after
``built`` (the writer's start-up: file creation, layout, first frame, rename) and 16 at a
random delay after ``attached`` (the run: frames, history, checkpoints), both seeded. The
reference is the same run left to finish (the run is deterministic: one thread, no seed).
"""
import json
import os
import select
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import runfile_cases as rc

FRAMES = 12
SERVER = r"""
import json, os, sys, time
import runfile_cases as rc
import ballast, h5py, numpy        # imported once, before any fork
print(json.dumps({"ready": True}), flush=True)

def say(**kw):
    os.write(1, (json.dumps(kw) + "\n").encode())

def child(path, frames):
    t0 = time.perf_counter()
    sim = ballast.Simulation(rc.scene(), progress=False, threads=1)
    say(phase="built", t=time.perf_counter() - t0)
    w = sim.add(ballast.RunWriter(path, every=rc.EVERY))
    say(phase="attached", t=time.perf_counter() - t0)
    for k in range(frames - 1):
        sim.run(steps=rc.EVERY)
    w.close()
    say(phase="done", t=time.perf_counter() - t0)

for line in sys.stdin:
    path, frames = line.split()
    pid = os.fork()
    if pid == 0:
        try:
            child(path, int(frames))
        finally:
            os._exit(0)
    say(pid=pid)
    _, status = os.waitpid(pid, 0)
    say(status=status)
"""


class Server:
    def __init__(self):
        self.proc = subprocess.Popen([sys.executable, "-c", SERVER], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True, env=rc.child_env(),
                                     cwd=str(rc.ROOT))
        self.fd, self.buf = self.proc.stdout.fileno(), b""
        assert self.next(120).get("ready")

    def next(self, timeout=60):
        """The next JSON line of the server and its children (read from the descriptor:
        several lines may arrive at once)."""
        while b"\n" not in self.buf:
            r, _, _ = select.select([self.fd], [], [], timeout)
            assert r, "the writer server gave no answer"
            chunk = os.read(self.fd, 65536)
            assert chunk, "the writer server died"
            self.buf += chunk
        line, self.buf = self.buf.split(b"\n", 1)
        return json.loads(line)

    def run(self, path, phase=None, delay=0.0):
        """Fork a writer to ``path``; with ``phase``, SIGKILL it ``delay`` [s] after it
        reports that phase. Returns (phases seen, exit status)."""
        self.proc.stdin.write(f"{path} {FRAMES}\n")
        self.proc.stdin.flush()
        seen, pid = {}, None
        while True:
            msg = self.next()
            if "pid" in msg:
                pid = msg["pid"]
            elif "phase" in msg:
                seen[msg["phase"]] = msg["t"]
                if msg["phase"] == phase:
                    time.sleep(delay)
                    try:
                        os.kill(pid, signal.SIGKILL)
                    except ProcessLookupError:      # it finished first
                        pass
            elif "status" in msg:
                return seen, msg["status"]

    def close(self):
        self.proc.stdin.close()
        self.proc.wait(30)


@pytest.fixture(scope="module")
def server():
    s = Server()
    yield s
    s.close()


def test_sigkill_at_random_moments(server, tmp_path):
    ref = tmp_path / "ref.h5"
    seen, status = server.run(ref)
    assert status == 0 and "done" in seen
    truth = rc.truth_of(ref)
    assert len(truth.steps) == FRAMES
    t_start = seen["attached"] - seen["built"]
    t_run = seen["done"] - seen["attached"]
    rng = np.random.default_rng(20261219)
    plan = ([("built", d) for d in rng.uniform(0, 1.5 * t_start, 8)]
            + [("attached", d) for d in rng.uniform(0, t_run, 16)])
    summary = {"no file": 0, "frames": []}
    with rc.Readers(timeout=30, out=tmp_path) as readers:
        for k, (phase, delay) in enumerate(plan):
            path = tmp_path / f"killed{k}.h5"
            seen, status = server.run(path, phase, delay)
            where = f"kill {k} ({delay * 1e3:.1f} ms after '{phase}', phases {seen})"
            if not path.exists():
                # killed before the rename: no run file, the readers say why
                assert "attached" not in seen, where
                assert status == signal.SIGKILL, where
                ans = readers.read("info", str(path))
                assert ans["outcome"] == "clean", (where, ans)
                if os.path.exists(f"{path}.part"):
                    assert "killed during start-up" in ans["message"], (where, ans)
                summary["no file"] += 1
                continue
            for reader in ("info", "open_run", "restart"):
                ans = readers.read(reader, str(path))
                assert ans["outcome"] == "accepted", f"{where} {reader}: {ans}"
                if reader == "restart":
                    # a checkpoint of one of the reference frames, bitwise; 10 steps finite
                    assert ans["step"] in truth.steps and ans["finite"], (where, ans)
                    assert ans["x"] == truth.pos_by_step[ans["step"]], (where, ans)
                    continue
                n = ans["n"]
                assert 1 <= n <= FRAMES, (where, reader, ans)
                if reader == "open_run":
                    assert ans["time_ok"], (where, ans)             # finite, increasing
                    assert ans["steps"] == truth.steps[:n], (where, ans)
                    assert ans["pos"] == truth.pos[:n], (where, ans)
                    summary["frames"].append(n)
    # the plan reached both phases: kills before the file existed and kills mid-run
    assert summary["no file"] >= 1, summary
    # coverage of the plan, not a property of the writer: the delays are drawn over the
    # first (cold) run's duration, and on a quiet machine later runs finish sooner, so fewer
    # kills land mid-run; at least 3 of the 16 must, so the mid-run path is exercised
    assert sum(1 for n in summary["frames"] if 1 < n < FRAMES) >= 3, summary
