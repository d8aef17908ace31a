"""Following a run whose file its writer is still creating (issue 18: ``ballast animate
--follow`` failed with HDF5's "unable to lock file" when it opened ``live.h5`` first):
`analysis.render.runread.open_when_ready` retries until the file opens, within the idle
timeout, and `animate(..., follow=True)` uses it (tests/test_render.py
``test_follow_waits_for_a_file_its_writer_holds``, where rendering is probed once).

The writer is stood in for by what a reader meets: a file held open for writing by another
process (HDF5 locks it, so the reader's open fails exactly as in the report), and a file that
does not exist until it is renamed into place. Waits are checked against the time the stand-in
holds the file (1.0 s) with a margin for a loaded CI machine, never by exact timing.
"""
import os
import subprocess
import sys
import textwrap
import threading
import time

import h5py
import numpy as np
import pytest

from render_runs import write_run

from analysis.render import RunData, RunReadError
from analysis.render.runread import open_when_ready

HOLD = 1.0      # [s] the stand-in writer keeps the file locked


def _frames(path):
    P = np.stack([np.array([[0.1, 0.5, 0.5], [0.9, 0.5, 0.5]]) + [0, 0, 0.05 * k]
                  for k in range(3)])
    return write_run(str(path), P, radius=0.1)


def _hold_locked(path, ready):
    """A process that opens ``path`` for writing (HDF5 takes the file lock), says so by
    creating ``ready``, keeps it HOLD seconds and closes it."""
    code = textwrap.dedent(f"""
        import time, h5py
        f = h5py.File({str(path)!r}, "a")
        open({str(ready)!r}, "w").close()
        time.sleep({HOLD})
        f.close()
    """)
    proc = subprocess.Popen([sys.executable, "-c", code])
    t0 = time.monotonic()
    while not os.path.exists(ready):
        assert proc.poll() is None, "the stand-in writer died"
        assert time.monotonic() - t0 < 60
        time.sleep(0.02)
    return proc


def test_a_locked_file_is_waited_for(tmp_path):
    live = _frames(tmp_path / "live.h5")
    proc = _hold_locked(live, tmp_path / "ready")
    try:
        t0 = time.monotonic()
        with pytest.raises(RunReadError, match="lock"):       # the failure of the report
            RunData(live)
        with open_when_ready(live, poll=0.05, timeout=60) as run:
            waited = time.monotonic() - t0
            assert run.n_frames() == 3
        assert proc.wait(timeout=60) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
    assert waited > 0.3 * HOLD          # it did wait for the lock to go


def test_a_file_renamed_into_place_is_waited_for(tmp_path):
    done = _frames(tmp_path / "done.h5")
    live = str(tmp_path / "live.h5")
    timer = threading.Timer(0.5, os.replace, (done, live))
    timer.start()
    try:
        t0 = time.monotonic()
        with open_when_ready(live, poll=0.05, timeout=60) as run:
            assert run.n_frames() == 3
        assert time.monotonic() - t0 >= 0.4
    finally:
        timer.cancel()


def test_the_wait_ends_at_the_timeout_naming_the_file(tmp_path):
    missing = str(tmp_path / "never.h5")
    t0 = time.monotonic()
    with pytest.raises(RunReadError, match=r"never\.h5.*within 0\.3 s.*does not exist"):
        open_when_ready(missing, poll=0.05, timeout=0.3)
    assert 0.25 <= time.monotonic() - t0 < 10


def test_a_file_of_another_schema_is_an_error_at_once(tmp_path):
    other = str(tmp_path / "other.h5")
    with h5py.File(other, "w") as f:
        f.attrs["schema"] = "something-else"
    t0 = time.monotonic()
    with pytest.raises(RunReadError, match="schema 'something-else'"):
        open_when_ready(other, poll=0.05, timeout=None)       # would never end if it waited
    assert time.monotonic() - t0 < 10
