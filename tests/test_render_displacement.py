"""Colour by displacement (issue 19 part 5): the displacement since frame 0 or a chosen frame
in the display (values, range, colour-bar title and unit), in the ``--stats`` table and as an
array of the VTU and Parquet exports.

The run: three spheres; sphere 0 translates by k (3, -4, 0) mm in frame k (|u| = 5k mm since
frame 0), sphere 1 by k (0, 0, 1) m (a large move, for the unit switch), sphere 2 stays.
Displacements are differences of the stored positions, so they are compared exactly where
the same subtraction is done, and to the chosen translation within float64 rounding of the
stored coordinates (1e-15 m) otherwise.
"""
import json
import os
import types

import meshio
import numpy as np
import pandas as pd
import pytest

from render_runs import write_run

from analysis.displacement import displacement_magnitude, frame_displacement, magnitude_unit
from analysis.export import frame_mesh, spheres_dataframe, spheres_to_parquet, to_vtu
from analysis.render import DisplayOptions, RunData, headless
from analysis.render.draw import bar_title, color_range_over, map_colors
from analysis.render.stats import format_statistics, frame_statistics

N_FRAMES = 4
START = np.array([[0.1, 0.5, 0.5], [0.5, 0.5, 0.5], [0.9, 0.5, 0.5]])
STEP0 = np.array([0.003, -0.004, 0.0])        # |STEP0| = 5 mm
STEP1 = np.array([0.0, 0.0, 1.0])


def positions(k):
    p = START.copy()
    p[0] += k * STEP0
    p[1] += k * STEP1
    return p


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    path = tmp_path_factory.mktemp("disp") / "moved.h5"
    return write_run(str(path), np.stack([positions(k) for k in range(N_FRAMES)]),
                     radius=[0.1, 0.12, 0.14])


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    """Only sphere 0 moves (5 mm a frame): its colour bar is in mm."""
    path = tmp_path_factory.mktemp("disp") / "small.h5"
    P = np.stack([START + np.outer([1, 0, 0], k * STEP0) for k in range(N_FRAMES)])
    return write_run(str(path), P, radius=[0.1, 0.12, 0.14])


def test_displacement_of_a_moved_sphere_is_its_translation(run):
    with RunData(run) as rd:
        ref = rd.frame(0).position
        for k in range(N_FRAMES):
            u = displacement_magnitude(rd.frame(k).position, ref)
            np.testing.assert_allclose(u, [0.005 * k, 1.0 * k, 0.0], rtol=0, atol=1e-15)
        # since a chosen frame: frame 3 since frame 1 is two translations
        u = displacement_magnitude(rd.frame(3).position, rd.frame(1).position)
        np.testing.assert_allclose(u, [0.010, 2.0, 0.0], rtol=0, atol=1e-15)


def test_colour_range_and_bar_title(run, small_run):
    with RunData(small_run) as rd:
        # min-max here (the default range is the 2nd-98th percentile, tests/test_render.py)
        o = DisplayOptions(color_by="displacement", color_percentiles=(0, 100))
        lo, hi = color_range_over(rd, range(N_FRAMES), o)
        assert lo == 0.0 and hi == pytest.approx(0.015, abs=1e-15)    # 3 x 5 mm
        # the bar shows millimetres: 0 .. 15 mm, titled with its reference frame
        assert bar_title(o, hi) == ("particle displacement since frame 0 [mm]", 1e3)
        o2 = o.with_(displacement_from=-1)
        lo, hi = color_range_over(rd, range(N_FRAMES), o2)
        assert (lo, hi) == (0.0, pytest.approx(0.015, abs=1e-15))   # frame 0 since frame 3
        assert bar_title(o2, hi, reference=3)[0] == "particle displacement since frame 3 [mm]"
        with pytest.raises(IndexError, match="display option 'displacement_from': frame 4"):
            color_range_over(rd, range(N_FRAMES), o.with_(displacement_from=N_FRAMES))
    with RunData(run) as rd:
        o = DisplayOptions(color_by="displacement", color_percentiles=(0, 100))
        assert color_range_over(rd, range(N_FRAMES), o)[1] == pytest.approx(3.0)
        assert bar_title(o, 3.0) == ("particle displacement since frame 0 [m]", 1.0)
    assert magnitude_unit(0.999) == ("mm", 1e3) and magnitude_unit(1.0) == ("m", 1.0)


def test_option_and_command_line(run):
    with pytest.raises(ValueError, match="displacement_from"):
        DisplayOptions(color_by="displacement", displacement_from=1.5)
    import argparse
    from analysis.render import cli
    p = argparse.ArgumentParser()
    s, _ = cli.register(p.add_subparsers(dest="command"))
    args = p.parse_args(["snapshot", "r.h5", "-o", "x.png", "--color-by", "displacement",
                         "--displacement-from", "-2"])
    opts = cli._options(args)
    assert opts["color_by"] == "displacement" and opts["displacement_from"] == -2
    DisplayOptions(**opts)


def test_stats_table_names_the_displacement(small_run):
    with RunData(small_run) as rd:
        fr = rd.frame(2)
        # the table reads the renderer's reference; a stand-in without a picture
        r = types.SimpleNamespace(run=rd, o=DisplayOptions(stats=True), reference_index=0,
                                  reference=rd.frame(0).position)
        s = frame_statistics(r, fr, np.ones(3, bool))
    assert s["displacement from frame"] == 0
    assert s["displacement max [m]"] == pytest.approx(0.010, abs=1e-15)
    assert s["displacement mean [m]"] == pytest.approx(0.010 / 3, abs=1e-15)
    row = [ln for ln in format_statistics(s).splitlines() if ln.startswith("displacement")]
    assert row == ["displacement mean 3.33  max 10 mm since frame 0"]


def test_exports_carry_the_displacement(run, tmp_path):
    import h5py
    with h5py.File(run) as f:
        P = f["position"][...]
    for ref in (0, 1, -1):
        kref = ref % N_FRAMES
        for k in range(N_FRAMES):
            m = frame_mesh(run, k, displacement_from=ref)
            np.testing.assert_array_equal(m.point_data["displacement"], P[k] - P[kref])
            np.testing.assert_array_equal(frame_displacement(run, k, ref), P[k] - P[kref])
    files = to_vtu(run, tmp_path / "vtu" / "moved", frames_=[2], displacement_from=1)
    back = meshio.read(files[0])
    np.testing.assert_array_equal(back.point_data["displacement"], P[2] - P[1])
    n = spheres_to_parquet(run, tmp_path / "s.parquet", displacement_from=1)
    df = pd.read_parquet(tmp_path / "s.parquet")
    assert n == len(df) == 3 * N_FRAMES
    u = df[["ux", "uy", "uz"]].to_numpy().reshape(N_FRAMES, 3, 3)
    np.testing.assert_array_equal(u, P - P[1])
    np.testing.assert_array_equal(df["displacement"].to_numpy(),
                                  np.linalg.norm(P - P[1], axis=2).ravel())
    pd.testing.assert_frame_equal(df, spheres_dataframe(run, displacement_from=1))
    import pyarrow.parquet as pq
    meta = pq.read_schema(tmp_path / "s.parquet").metadata
    assert json.loads(meta[b"displacement_from"]) == 1
    assert json.loads(meta[b"units"])["displacement"] == "m"
    with pytest.raises(IndexError):
        frame_mesh(run, 0, displacement_from=N_FRAMES)


def test_picture_colours_by_displacement(small_run):
    ok, detail = headless.probe()
    if not ok:
        if os.environ.get("BALLAST_REQUIRE_RENDER") == "1":
            pytest.fail(f"off-screen rendering unavailable: {detail}")
        pytest.skip(f"off-screen rendering unavailable: {detail}")
    from analysis.render.draw import FrameRenderer
    with RunData(small_run) as rd:
        o = DisplayOptions(color_by="displacement", camera="front", parallel=True,
                           light="camera", labels=False, size=(200, 150), stats=True,
                           cmap="jet")
        r = FrameRenderer(rd, o, color_range=(0.0, 0.015))
        fr = rd.frame(2)
        img = r.draw(fr)
        ren = r.pl.renderer
        # 0 and 10 mm on a 0 .. 15 mm range; the centre pixel's colour within 4 levels
        # (tests/test_render.py: 8-bit rounding and the half-pixel offset of the centre)
        want = map_colors([0.010, 0.0, 0.0], "jet", 0.0, 0.015)
        for k in range(3):
            ren.SetWorldPoint(*fr.position[k], 1.0)
            ren.WorldToDisplay()
            x, y, _ = ren.GetDisplayPoint()
            got = img[int(round(149 - y)), int(round(x))].astype(int)
            assert np.abs(got - want[k]).max() <= 4, (k, got, want[k])
        assert r.sphere_bar.GetTitle() == "particle displacement since frame 0 [mm]"
        assert tuple(r.bar_dummy.mapper.scalar_range) == pytest.approx((0.0, 15.0))
        assert r.last_stats["displacement max [m]"] == pytest.approx(0.010, abs=1e-15)
        r.close()
