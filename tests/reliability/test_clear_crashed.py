"""A killed writer's run file can be opened for writing again (`ballast.runfile.clear_crashed`,
what ``h5clear -s`` does), keeping every frame it had; a running writer's file is refused."""
import h5py
import pytest

import runfile_cases as rc


def test_clear_crashed_reopens_a_killed_writers_file(tmp_path):
    from ballast import runfile
    path = tmp_path / "killed.h5"
    # the writer SIGKILLs itself after its frames (runfile_cases.write_run's kill_after)
    rc._child("import sys, runfile_cases as rc; rc.write_run(sys.argv[1], kill_after=True)",
              path)
    assert runfile.write_state(path)[0] == "crashed"
    with pytest.raises(OSError, match="h5clear"):
        h5py.File(path, "a")
    ref = tmp_path / "ref.h5"
    rc._child("import sys, runfile_cases as rc; rc.write_run(sys.argv[1])", ref)
    runfile.clear_crashed(path)
    assert not runfile.superblock_flags(path)
    with h5py.File(path, "a") as f:
        f.attrs["note"] = "added after the crash"
    # every frame the killed writer flushed is still there, bitwise the finished run's
    got, truth = rc.truth_of(path), rc.truth_of(ref)
    assert got.steps == truth.steps and len(got.steps) == rc.FRAMES
    assert got.pos == truth.pos


def test_clear_crashed_refuses_a_running_writer(tmp_path):
    import ballast
    from ballast import runfile
    path = tmp_path / "live.h5"
    sim = ballast.Simulation(rc.scene(), progress=False, threads=1)
    w = sim.add(ballast.RunWriter(path, every=rc.EVERY))
    sim.run(steps=rc.EVERY)
    try:
        with pytest.raises(runfile.RunFileError, match="not a crashed writer"):
            runfile.clear_crashed(path)
    finally:
        w.close()
