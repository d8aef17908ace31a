"""Damaged, foreign and non-regular run files across every reader (issue 17, parts 2 and 4).

The matrix (`runfile_cases.make_cases`: truncations at 1 % .. 99 % and one byte, zeros,
garbage over data chunks, foreign HDF5 and netCDF files, wrong schema versions, bad
checkpoint arrays, FIFO, devices, files of writers killed with SIGKILL) is read by
``ballast info`` (`describe`), `analysis.open_run`, ``xr.open_dataset(engine="ballast")``,
``xr.open_datatree(engine="ballast")`` and the restart (`Simulation.restart`, 10 steps),
each in a reader process under a timeout, so a hang or a crash fails its case instead of
the suite. Each case asserts its exact outcome class: a clean `RunFileError` /
`InputError` saying what is wrong (`runfile_cases.MESSAGES`), or the file accepted with the
content it really holds, bitwise (the frames of the same deterministic run), nothing more.
"""
import re

import pytest

import runfile_cases as rc

#: a reader answering no faster than this hangs [s] (an answer takes ~0.1 s; generous for a
#: loaded CI machine)
TIMEOUT = 20.0


@pytest.fixture(scope="module")
def matrix(tmp_path_factory):
    d = tmp_path_factory.mktemp("damaged")
    good = rc.write_run(d / "good.h5")
    truth = rc.truth_of(good)
    cases = rc.make_cases(good, d / "cases")
    assert tuple(c.name for c in cases) == rc.CASE_NAMES
    return {c.name: c for c in cases}, rc.matrix(cases, truth, timeout=TIMEOUT, out=d)


@pytest.mark.parametrize("reader", rc.READERS)
@pytest.mark.parametrize("case", rc.CASE_NAMES)
def test_outcome(matrix, case, reader):
    cases, results = matrix
    cls, ans = results[(case, reader)]
    due = cases[case].expect(reader)
    want = {"error": "clean", "frames": "ok", "either": ("clean", "ok")}[due[0]]
    assert cls in want, f"{case} read by {reader}: {cls}, expected {due}: {ans}"
    if cls == "clean":
        msg = ans["message"]
        assert cases[case].path in msg, f"the error does not name the file: {msg}"
        pattern = rc.MESSAGES.get(case)
        if pattern and (reader == "restart" or not case.startswith("checkpoint-")):
            assert re.search(pattern, msg), f"{case} / {reader}: {msg!r} lacks {pattern!r}"


@pytest.mark.parametrize("case", [c for c in rc.CASE_NAMES if c.startswith("cut-")
                                  and c != "cut-between-resizes"])
def test_truncation_reported_within_a_second(matrix, case):
    """A cut file is refused as truncated from its superblock and size alone, without
    HDF5's metadata retries: within 1 s per reader (measured ~0.01 s; the answer's round
    trip through the reader process included)."""
    _, results = matrix
    for reader in rc.READERS:
        _, ans = results[(case, reader)]
        assert ans["outcome"] == "clean" and "truncated" in ans["message"]
        assert ans["seconds"] < 1.0, (reader, ans["seconds"])
