"""Loading tests from a parameter file (TEST = cyclic | sand | crushing, issue 19 part 4):
the example parameter files give the study dicts of the example TOML files, every bad value is
an error naming the file, line and key, and a tiny cyclic study runs end to end from one."""
import json
import os
import pathlib
import re
import warnings

import numpy as np
import pytest

from ballast.errors import InputError
from ballast.inputs.legacy_study import (is_legacy_study, read_legacy_study,
                                         read_legacy_study_string)
from ballast.inputs.legacy_study_keys import STUDY_KEYS, study_keys_markdown
from ballast.materials import Material
from ballast.scenes.study import read_study, run_study

ROOT = pathlib.Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
CYCLIC = (EXAMPLES / "legacy" / "cyclic_box.txt").read_text()


def _material(d):
    m = Material.create("m", **d).to_dict()
    return m


@pytest.mark.parametrize("toml, params", [("cyclic_box_soft.toml", "cyclic_box.txt"),
                                          ("sand_penetration.toml", "sand_penetration.txt"),
                                          ("crushing.toml", "crushing.txt")])
def test_example_parameter_files_give_the_example_studies(toml, params):
    a = read_study(EXAMPLES / toml)
    b = read_study(EXAMPLES / "legacy" / params)       # read_study dispatches on the content
    assert set(a) == set(b)
    for table in a:
        if table in ("_base", "_path"):        # where each was read from
            continue
        if table == "materials":
            # equal materials: an absent property and its default are the same material
            assert set(a[table]) == set(b[table])
            for name in a[table]:
                assert _material(a[table][name]) == _material(b[table][name]), name
        else:
            assert a[table] == b[table], table
    assert b["_base"] == str(EXAMPLES / "legacy")


def test_both_layouts_and_list_values():
    lines = read_legacy_study_string(
        CYCLIC.replace("TEST       = cyclic", "TEST = SAND") + "VCI = 0 10, 25\n", "p.txt")
    nml = ("&study test = 'sand', seed = 1, output = 'cyclic_box.h5'\n"
           " dens = 2700, KN = 1d6, eps = 0.4, amu = 0.6, ARF = 0.2, dens_Wall = 7800,\n"
           " nu_Wall = 0.4, eps_Wall = 0.4, ARF_Wall = 0, XO YO ZO = 0 0 0,\n"
           " BOX = 0.45, 0.25, 0.6, GRADATION = TBT2140_SPECIAL, BED_DEPTH = 0.18, cc = 0.3,\n"
           " pattern = 0, GROWTH = 1, NGROWTH = 0, restart = T,\n"
           " CACHE = 'cyclic_box_specimen.npz', LOAD = sinusoid, LOAD_MEAN = 3000,\n"
           " LOAD_AMPLITUDE = 2500, LOAD_FREQUENCY = 5, CYCLES = 10,\n"
           " VCI = 0, 10,\n   25 /\n")
    b = read_legacy_study_string(nml, "p.nml")
    lines.pop("_base"), b.pop("_base"), lines.pop("_path"), b.pop("_path")
    assert lines == b
    assert b["sand"]["vci"] == [0.0, 10.0, 25.0]
    assert b["specimen"]["gradation"] == "tbt2140_special"   # words in any case
    assert b["specimen"]["region"] == {"type": "box", "lo": [0.0, 0.0, 0.0],
                                       "hi": [0.45, 0.25, 0.6]}


def _replace(key, new):
    """CYCLIC with the line of ``key`` replaced by ``new``; returns (text, line of new)."""
    out = []
    for ln in CYCLIC.splitlines():
        if re.match(rf"{re.escape(key)}\s*=", ln, re.IGNORECASE):
            ln = new
        out.append(ln)
    if new not in out:
        out.append(new)
    return "\n".join(out) + "\n", out.index(new) + 1


@pytest.mark.parametrize("key, line, fragment", [
    ("TEST", "TEST = cycle", "expected one of cyclic, sand, crushing, got 'cycle'"),
    ("LOAD_FREQUENCY", "LOAD_FREQUENCY = 0", "expected a value > 0, got 0.0"),
    ("LOAD_MEAN", "LOAD_MEAN = -1", "expected a value >= 0, got -1.0"),
    ("CYCLES", "CYCLES = 2.5", "expected an integer, got the real number '2.5'"),
    ("BOX", "BOX = 0.45 0.25", "expected 3 numbers, got 2"),
    ("BOX", "BOX = 0.45 0.25 -0.6", "expected a value > 0, got -0.6"),
    ("GRADATION", "GRADATION = fine", "expected one of tbt2140_special"),
    ("LOAD", "LOAD = square", "expected one of sinusoid, train"),
    ("ALPHA", "ALPHA = 1.5", "expected a value > 0 and <= 1, got 1.5"),
    ("VCI", "VCI = 10", "VCI is not a key of TEST = cyclic"),
    ("SPHERES_PER_STONE", "SPHERES_PER_STONE = 10", "not a key of TEST = cyclic"),
    ("LOAD_PEAK", "LOAD_PEAK = 1e5", "LOAD_PEAK is a key of LOAD = train"),
    ("KN", "YoungM = 1e9", "give the contact stiffness once"),
    ("OUTPUT", "OUTPUT = ''", "expected a file name"),
    ("CYLINDER", "CYLINDER = 0.1 0.3", "give BOX or CYLINDER, not both"),
    ("IPATTERN", "IPATTERN = 1", "the sizes are given twice"),
    ("TContact", "TContact = 2", "takes its stiffness from YoungM, not KN"),
])
def test_bad_values_name_the_key_and_line(key, line, fragment):
    replaced = {"KN": "YoungM", "IPATTERN": "IPATTERN", "CYLINDER": "CYLINDER"}.get(key, key)
    text, no = _replace(replaced, line)
    with pytest.raises(InputError) as e:
        read_legacy_study_string(text, "p.txt")
    err = e.value
    expect_line = no if key not in ("KN",) else text.splitlines().index(
        next(ln for ln in text.splitlines() if ln.startswith("KN "))) + 1
    assert (err.file, err.line, err.field) == ("p.txt", expect_line, key)
    assert fragment in err.reason


def test_missing_keys_are_named():
    for key, fragment in (("LOAD_AMPLITUDE", "required key 'LOAD_AMPLITUDE' is missing"),
                          ("amu", "required key 'amu' is missing"),
                          ("BOX", "BOX = lx ly lz")):
        text = "\n".join(ln for ln in CYCLIC.splitlines()
                         if not re.match(rf"{key}\s*=", ln))
        with pytest.raises(InputError) as e:
            read_legacy_study_string(text, "p.txt")
        assert e.value.file == "p.txt" and fragment in e.value.reason
    text = CYCLIC.replace("TEST       = cyclic", "TEST = crushing").replace(
        "LOAD", "! LOAD").replace("CYCLES", "! CYCLES")
    with pytest.raises(InputError) as e:
        read_legacy_study_string(text, "p.txt")
    assert e.value.field == "TEST" and "SPHERES_PER_STONE" in e.value.reason


def test_crushing_bond_keys_of_the_manual():
    text = (EXAMPLES / "legacy" / "crushing.txt").read_text().replace(
        "BOND_MODULUS   = 5.0e10", "BSTRENGTH = 2e7\nRPBN = 1e-3")
    st = read_legacy_study_string(text, "c.txt")
    # ballast.bonds.legacy_bond_settings: modulus = BSTRENGTH / RPBN
    assert st["crushing"]["bond"] == {"tensile_strength": 2e7, "shear_strength": 2e7,
                                      "bond_modulus": pytest.approx(2e10, rel=1e-12)}
    with pytest.raises(InputError) as e:
        read_legacy_study_string(text + "BOND_MODULUS = 1e10\n", "c.txt")
    assert e.value.field == "BOND_MODULUS" and "given twice" in e.value.reason


def test_unused_manual_keys_are_named_in_a_warning():
    line = len(CYCLIC.splitlines()) + 1
    with pytest.warns(UserWarning, match=rf"nstep \(line {line}\), BSTRENGTH \(line "
                                         rf"{line + 1}\)"):
        # the bond strength is a crushing-test key: the cyclic test has no bonds
        read_legacy_study_string(CYCLIC + "nstep = 1000\nBSTRENGTH = 1e6\n", "p.txt")
    with warnings.catch_warnings():
        warnings.simplefilter("error")          # every key of the example is used
        read_legacy_study(EXAMPLES / "legacy" / "cyclic_box.txt")


def test_which_files_are_loading_tests():
    assert is_legacy_study(EXAMPLES / "legacy" / "cyclic_box.txt")
    assert not is_legacy_study(EXAMPLES / "legacy" / "parameters.txt")     # no TEST
    assert not is_legacy_study(EXAMPLES / "cyclic_box.toml")               # a study TOML file
    assert not is_legacy_study(EXAMPLES / "missing.txt")


def test_every_study_key_is_documented():
    doc = (ROOT / "docs" / "legacy-inputs.md").read_text()
    assert study_keys_markdown() in doc          # the table is made from the key table
    for key, *_ in STUDY_KEYS:
        assert f"| `{key}` |" in doc, key


TINY = """\
TEST = cyclic
dens = 2700.0
KN = 1.0e6
eps = 0.4
amu = 0.6
nu_Wall = 0.4
eps_Wall = 0.4
BOX = 0.12 0.08 0.25
GRADATION = tbt2140_special
GRADATION_SCALE = 0.5
BED_DEPTH = 0.04
cc = 0.3
LOAD_MEAN = 200.0
LOAD_AMPLITUDE = 100.0
LOAD_FREQUENCY = 40.0
CYCLES = 1
OUTPUT = tiny.h5
"""


def test_tiny_cyclic_study_from_a_parameter_file(tmp_path):
    """About 50 spheres, one cycle at 40 Hz: ~6 s of CPU."""
    import h5py
    params = tmp_path / "tiny.txt"
    params.write_text(TINY)
    out = run_study(read_study(params), output=str(tmp_path / "tiny.h5"))
    with h5py.File(out) as f:
        info = json.loads(f.attrs["cyclic_test"])
        h = f["history"]
        t, load = h["time"][:], h["load"][:]
        sleeper = list(f["wall_name"][:]).index(b"sleeper")
        force = h["wall_force"][:, sleeper, 2]
    assert info["program"] == {"type": "sinusoid", "mean": 200.0, "amplitude": 100.0,
                               "frequency": 40.0}
    assert info["cycles"] == 1 and info["kn"] == 1e6
    on = t >= info["t0"]
    # the program is 200 +- 100 N; sampled 40 times a cycle its extremes are within
    # A (1 - cos(pi / 40)) = 0.3 N of the true ones
    assert load[on].max() == pytest.approx(300.0, abs=0.5)
    assert load[on].min() == pytest.approx(100.0, abs=0.5)
    # the servo makes the sleeper carry it: the mean force over the cycle within 10 % (the
    # servo lags the load by a few samples; measured 3 %)
    assert force[on].mean() == pytest.approx(200.0, rel=0.10)
    assert os.path.exists(tmp_path / "tiny.specimen.npz")          # CACHE default


def test_implicit_fouling():
    sand = (EXAMPLES / "legacy" / "sand_penetration.txt").read_text()
    keep = [ln for ln in sand.splitlines()
            if not re.match(r"(SAND_SIZE_RATIO|VIBRATION|VIBRATE_TIME|\w+_Sand)\s*=", ln)]
    text = "\n".join(keep) + "\nFOULING = implicit\nSAND_ROLLING = .false.\n"
    st = read_legacy_study_string(text, "s.txt")
    assert st["sand"] == {"vci": [0.0, 10.0, 25.0, 40.0], "fouling": "implicit",
                          "e_f": 0.7, "gs_f": 2.65, "rolling": False}
    assert "sand" not in st["materials"]          # no sand spheres
    with pytest.raises(InputError) as e:
        read_legacy_study_string(text + "SAND_SIZE_RATIO = 3\n", "s.txt")
    assert e.value.field == "SAND_SIZE_RATIO" and e.value.line == len(keep) + 3
    with pytest.raises(InputError) as e:
        read_legacy_study_string(sand + "SAND_ROLLING = F\n", "s.txt")
    assert e.value.field == "SAND_ROLLING" and "FOULING = implicit" in e.value.reason


def test_ballast_run_on_a_loading_test_points_to_ballast_study():
    # a parameter file with TEST describes a study, not a scene: `ballast run` would build a
    # plain bed and ignore the test, so it refuses and names the key
    from ballast.runsettings import load_scene
    with pytest.raises(InputError) as exc:
        load_scene(EXAMPLES / "legacy" / "cyclic_box.txt")
    assert exc.value.field == "TEST" and "ballast study" in str(exc.value)
