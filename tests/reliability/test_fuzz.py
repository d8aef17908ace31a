"""Property-based fuzzing (Hypothesis) of the input parsers and the run-file readers (issue 17,
part 4).

Every example ends in exactly one of two outcome classes: a clean error (`InputError` naming
the source, for the parsers; `RunFileError` naming the file, for run files), or accepted with
the content that is there (the spheres given, the frames written, bitwise). Any other
exception, a hang (an alarm after `HANG` seconds in-process; a reader-process timeout for run
files) or a crash fails the example, and Hypothesis shrinks it.

CI runs a bounded, derandomized set (`CI_EXAMPLES` per test, no example database); set
``BALLAST_FUZZ_EXAMPLES=N`` for N random examples per test on demand:

    BALLAST_FUZZ_EXAMPLES=2000 python -m pytest tests/reliability/test_fuzz.py
"""
import math
import os
import signal
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import runfile_cases as rc
from ballast.errors import InputError
from ballast.inputs.legacy import LEGACY_KEYS, read_legacy_parameters_string
from ballast.scene import Scene

CI_EXAMPLES = 50
ON_DEMAND = int(os.environ.get("BALLAST_FUZZ_EXAMPLES", "0") or 0)
FUZZ = settings(max_examples=ON_DEMAND or CI_EXAMPLES, deadline=None, database=None,
                derandomize=not ON_DEMAND,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.function_scoped_fixture])
#: an in-process parse taking longer than this hangs [s] (a parse takes milliseconds)
HANG = 10


class Hang(Exception):
    pass


def _alarm(signum, frame):
    raise Hang(f"no answer within {HANG} s")


def outcome(fn, source):
    """("accepted", value) or ("clean", InputError) of ``fn()`` under the hang alarm; any
    other exception propagates (and fails the example)."""
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(HANG)
    try:
        return "accepted", fn()
    except InputError as exc:
        assert exc.file is not None and str(source) in str(exc.file), (
            f"the error does not name the source {source!r}: {exc}")
        return "clean", exc
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


# ------------------------------------------------------------------------- TOML values
def toml_value(v):
    """``v`` (None, bool, int, float, str, list) as TOML text."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    return "[" + ", ".join(toml_value(x) for x in v) + "]"


texts = st.text(st.characters(codec="utf-8", exclude_categories=("Cs", "Cc")), max_size=12)
weird_numbers = st.one_of(st.floats(), st.integers(-2 ** 70, 2 ** 70),
                          st.sampled_from([0.0, -1.0, 1e-300, 1e300, 1e-320, 5e-324]))
anything = st.recursive(st.one_of(weird_numbers, texts, st.booleans()),
                        lambda inner: st.lists(inner, max_size=4), max_leaves=10)
good_radius = st.floats(0.002, 0.02)
good_density = st.floats(500.0, 8000.0)
good_stiffness = st.floats(1e3, 1e8)


@st.composite
def scenes(draw):
    """A scene TOML text mixing valid values with arbitrary ones, and the spheres it
    states when every value is valid (None otherwise)."""
    valid = True

    def value(good):
        nonlocal valid
        if draw(st.integers(0, 9)) == 0:          # one value in ten: anything at all
            valid = False
            return draw(anything)
        return draw(good)
    n = draw(st.integers(1, 6))
    r = [value(good_radius) for _ in range(n)]
    # centres on a grid 0.05 m apart: no two valid spheres overlap (radius <= 0.02 m)
    centers = [[0.05 * (k % 3), 0.05 * (k // 3), 0.05] for k in range(n)]
    if draw(st.integers(0, 9)) == 0:
        valid = False
        centers[draw(st.integers(0, n - 1))] = draw(anything)
    lines = ["[scene]", f"gravity = {toml_value([0.0, 0.0, -9.81])}",
             "[materials.granite]", f"density = {toml_value(value(good_density))}",
             f"normal_stiffness = {toml_value(value(good_stiffness))}",
             f"restitution = {toml_value(value(st.floats(0.05, 0.95)))}",
             f"friction = {toml_value(value(st.floats(0.0, 1.0)))}",
             "[[spheres]]", 'material = "granite"', f"center = {toml_value(centers)}",
             f"radius = {toml_value(r)}"]
    if draw(st.booleans()):
        lines += ["[[walls]]", 'type = "plane"', 'material = "granite"',
                  f"point = {toml_value([0.0, 0.0, 0.0])}",
                  f"normal = {toml_value(value(st.just([0.0, 0.0, 1.0])))}"]
    if draw(st.integers(0, 9)) == 0:                 # an unknown key somewhere
        valid = False
        lines.insert(draw(st.integers(1, len(lines))), f"{draw(st.from_regex(r'[a-z]{1,8}', fullmatch=True))}x = 1")
    return "\n".join(lines) + "\n", (r if valid else None)


@st.composite
def mutated(draw, text):
    """``text`` with a few random edits: a cut, an insertion, a replaced range."""
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(text)))
        j = draw(st.integers(i, min(len(text), i + 20)))
        text = text[:i] + draw(st.one_of(st.just(""), texts, st.sampled_from(
            ["[", "]", "=", '"', "\n", "[[spheres]]", "nan", "1e999", ",", "#"]))) + text[j:]
    return text


@FUZZ
@given(scenes())
def test_scene_toml(case):
    text, radii = case
    cls, got = outcome(lambda: Scene.from_toml_string(text, source="fuzz.toml"), "fuzz.toml")
    if radii is not None:                     # every value valid: accepted, exactly
        assert cls == "accepted", got
        assert got.n_spheres == len(radii)
        assert [float(x) for x in got.spheres["radius"]] == radii


@FUZZ
@given(scenes().flatmap(lambda c: mutated(c[0])))
def test_scene_toml_text_edits(text):
    outcome(lambda: Scene.from_toml_string(text, source="edit.toml"), "edit.toml")


# ------------------------------------------------------------------- legacy parameters
tokens = st.one_of(st.floats().map(repr), st.integers(-2 ** 70, 2 ** 70).map(str),
                   st.sampled_from(["P", "C", ".true.", "1.5d3", "1e-320", "1e400", "", "nan",
                                    "'x'", "&end", "/", "=", ","]), texts)


@st.composite
def legacy_texts(draw):
    keys = st.one_of(st.sampled_from(LEGACY_KEYS), st.from_regex(r"[A-Za-z/]{1,7}",
                                                                  fullmatch=True))
    pairs = draw(st.lists(st.tuples(keys, st.lists(tokens, min_size=1, max_size=3)),
                          max_size=8))
    if draw(st.booleans()):
        body = ", ".join(f"{k}={' '.join(v)}" for k, v in pairs)
        return f"&params {body} /\n"
    return "".join(f"{k} = {' '.join(v)}  ! comment\n" for k, v in pairs)


@FUZZ
@given(legacy_texts())
def test_legacy_parameter_text(text):
    cls, got = outcome(lambda: read_legacy_parameters_string(text, source="fuzz.par"),
                       "fuzz.par")
    if cls == "accepted":
        assert set(got) <= set(rc_legacy_keys()), set(got) - set(rc_legacy_keys())


def rc_legacy_keys():
    from ballast.inputs.legacy import _SPEC
    return tuple(_SPEC)


# ----------------------------------------------------------------------- xyz sphere files
XYZ_DIR = Path(tempfile.mkdtemp(prefix="ballast-fuzz-xyz-"))


@st.composite
def xyz_texts(draw):
    """Rows of 3 or 4 columns (x y z [r]) on a grid, or arbitrary tokens; the radii the
    rows state when the file is valid (None otherwise)."""
    n = draw(st.integers(1, 6))
    ncol = draw(st.sampled_from([3, 4]))
    rows, radii, valid = [], [], True
    for k in range(n):
        row = [repr(0.05 * (k % 3)), repr(0.05 * (k // 3)), "0.05"]
        radii.append(draw(good_radius) if ncol == 4 else 0.01)
        if ncol == 4:
            row.append(repr(radii[-1]))
        if draw(st.integers(0, 7)) == 0:
            valid = False
            row[draw(st.integers(0, len(row) - 1))] = draw(tokens)
        if draw(st.integers(0, 15)) == 0:
            valid = False
            row = row[:draw(st.integers(0, len(row)))]
        rows.append(" ".join(row) + draw(st.sampled_from(["", "  # note", "\t"])))
    return "\n".join(rows) + "\n", ncol, (radii if valid else None)


@FUZZ
@given(xyz_texts())
def test_xyz_sphere_file(case):
    text, ncol, radii = case
    (XYZ_DIR / "s.xyz").write_text(text)
    scene = ("[materials.granite]\ndensity = 2700.0\nnormal_stiffness = 1e5\n"
             '[[spheres]]\nmaterial = "granite"\nfile = "s.xyz"\n'
             + ("radius = 0.01\n" if ncol == 3 else ""))
    cls, got = outcome(lambda: Scene.from_toml_string(scene, source="xyz.toml",
                                                      base_dir=str(XYZ_DIR)),
                       "")        # the error names the scene or the xyz file
    if radii is not None:
        assert cls == "accepted", got
        assert [float(x) for x in got.spheres["radius"]] == radii


# ----------------------------------------------------------------------------- run files
@pytest.fixture(scope="module")
def good_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzzrun")
    good = rc.write_run(d / "good.h5")
    with rc.Readers(timeout=20.0, out=d) as readers:
        yield good.read_bytes(), rc.truth_of(good), readers, d


damage = st.one_of(
    st.tuples(st.just("cut"), st.floats(0.0, 1.0, exclude_max=True)),
    st.tuples(st.just("flip"), st.lists(st.tuples(st.floats(0.0, 1.0, exclude_max=True),
                                                  st.integers(1, 255)),
                                        min_size=1, max_size=8)),
    st.tuples(st.just("overwrite"), st.floats(0.0, 1.0, exclude_max=True),
              st.integers(1, 4096), st.binary(min_size=1, max_size=64)))


@FUZZ
@given(damage, st.sampled_from(["info", "open_run", "open_run", "restart"]))
def test_damaged_run_file(good_run, how, reader):
    data, truth, readers, d = good_run
    b = bytearray(data)
    if how[0] == "cut":
        b = b[:int(how[1] * len(b))]
    elif how[0] == "flip":
        for where, x in how[1]:
            b[int(where * len(b))] ^= x
    else:
        i = int(how[1] * len(b))
        b[i:i + how[2]] = (how[3] * (how[2] // len(how[3]) + 1))[:len(b[i:i + how[2]])]
    p = d / "damaged.h5"
    p.write_bytes(bytes(b))
    ans = readers.read(reader, str(p))
    assert ans["outcome"] in ("clean", "accepted"), ans
    if ans["outcome"] == "clean":
        assert str(p) in ans["message"], ans
        return
    assert how[0] != "cut", f"a cut file was accepted: {ans}"
    # accepted: exactly what the good file holds
    due = ("frames", rc.FRAMES)
    assert rc.judge(ans, due, truth) == "ok", (how, ans)
