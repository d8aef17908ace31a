"""Malformed inputs over every input format and the Python API (issue 17, part 4).

Each case of `malformed_cases` (over 300 malformed inputs and a few valid edge cases: scene
TOML, sphere files, meshes, structure files, clump tables, parameter files, block files,
study and sweep files, and Python calls) must have exactly its outcome: an `InputError`
naming the field (and the file, and for study and sweep files the line), exit status 2 and
no traceback from ``ballast.cli.main``, or acceptance. Every case runs in a forked child with
a timeout (`malformed_cases.TIMEOUT`), so a hang or a crash fails that case alone. The command
line is exercised in-process for every refused case, for a sample of accepted ones, and in a
subprocess (``python -m ballast.cli``) for a sample.

``python tests/reliability/malformed_cases.py -v`` prints the counts per outcome class.
"""
import os
import subprocess
import sys

import pytest

sys.path.insert(0, os.path.dirname(__file__))
import malformed_cases as mc  # noqa: E402

CASES = mc.all_cases()
#: accepted cases also run through the command line (a run that starts costs about 1 s)
CLI_ACCEPTED = {"scene/valid", "xyz/valid", "sweep/valid", "sweep/output-inside",
                "sweep/list-allow-code-runs-nothing", "mesh/obj-valid-scene"}
JOBS = [(c, r) for c in CASES for r in mc.routes_of(c, cli_accepted=c.id in CLI_ACCEPTED)]


def test_the_catalogue_covers_every_input_format():
    refused = [c for c in CASES if c.field is not None]
    assert len(refused) >= 200
    formats = {c.fmt for c in refused}
    assert formats == {"scene", "xyz", "mesh", "structure", "clumps", "legacy", "blocks",
                       "study", "sweep", "api"}
    assert len({c.id for c in CASES}) == len(CASES)


@pytest.fixture(scope="module")
def outcomes():
    mc.preload()                # imported once here, not by every forked child
    return mc.run_all(JOBS, workers=2)


@pytest.mark.parametrize("case,route", JOBS, ids=[f"{c.id}-{r}" for c, r in JOBS])
def test_malformed_input_gets_its_outcome(outcomes, case, route):
    outcome, detail = outcomes[(case.id, route)]
    want = "accepted" if case.field is None else f"refused naming {case.field!r}"
    assert outcome == "clean", f"{case.id} through the {route}: {outcome} ({detail}); " \
                               f"expected: {want}"


def _write(folder, files):
    os.makedirs(folder)
    mc._write_files(folder, files)


def test_the_command_in_a_subprocess(tmp_path):
    # the real `ballast` process: exit status 2, one message naming file and field, no
    # traceback; --debug shows it; a FIFO does not block; --list runs no code
    by_id = {c.id: c for c in CASES}
    runs = [("scene/density-nan", None, "density"),
            ("scene/fifo", None, "FIFO"),
            ("mesh/obj-text-named-stl-scene", None, "not an STL file"),
            ("sweep/function-os-system", None, "--allow-code"),
            ("scene/density-nan", "--debug", "Traceback")]
    procs = []
    env = dict(os.environ, OMP_NUM_THREADS="1",
               PYTHONPATH=os.path.dirname(os.path.dirname(os.path.dirname(
                   os.path.abspath(__file__)))))
    for k, (cid, extra, _) in enumerate(runs):
        case = by_id[cid]
        d = str(tmp_path / f"run{k}")
        _write(d, case.files)
        argv = [sys.executable, "-m", "ballast.cli"] + ([extra] if extra else []) + case.cli
        procs.append(subprocess.Popen(argv, cwd=d, env=env, stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, text=True))
    for (cid, extra, words), p in zip(runs, procs):
        out, err = p.communicate(timeout=60)
        assert p.returncode == 2 if extra is None else p.returncode != 0, (cid, err)
        assert words in err, (cid, err)
        if extra is None:
            assert "Traceback" not in err, (cid, err)
            assert len(err.strip().splitlines()) == 1, (cid, err)
            assert by_id[cid].file in err, (cid, err)
    assert not os.path.exists(tmp_path / "run3" / mc._MARKER)
