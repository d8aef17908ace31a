"""Explicit sand penetration: coarse-grained sand rained on a small bed and vibrated in.

Checks: the sand mass gives the requested VCI (formula of ballast.md 4.1) to within one sand
sphere; the sand works into the bed (its centres end below the struck-off bed surface); FI of
the mix follows from the masses (all sand passes 4.75 mm, all ballast is retained); VCI 0 is
the vibrated clean control of a fouled series; the implicit fouling material; bad inputs are
refused before any run. The settlement trend of fouled beds: tests/test_scenes_trends.py.
"""
import math

import numpy as np
import pytest

from ballast.scenes import sand
from ballast.scenes.regions import Box
from ballast.scenes.specimen import generate

MAT = dict(density=2700.0, normal_stiffness=1e6, restitution=0.4, friction=0.6,
           rolling_friction=0.2)
WALL = dict(density=7800.0, normal_stiffness=1e6, restitution=0.4, friction=0.4)
SAND = dict(density=2650.0, normal_stiffness=1e6, restitution=0.4, friction=0.5)


@pytest.fixture(scope="module")
def bed():
    return generate(Box((0, 0, 0), (0.25, 0.2, 0.5)), MAT, WALL, bed_depth=0.12, cc=0.3, seed=2)


def test_sand_reaches_vci_and_enters_the_bed(bed):
    out = sand.rain_sand(bed, MAT, WALL, SAND, target_vci=10.0, size_ratio=4.0,
                         vibrate_time=0.15, seed=2)
    m_b = 2700 * 4 / 3 * math.pi * np.sum(bed.radii ** 3)
    one = 2650 * math.pi / 6 * out["sand_diameter"] ** 3
    # one sand sphere changes VCI by (1+e_f)/e_b * Gs_b/Gs_f * m1/M_b * 100
    dv = (1 + 0.7) / out["e_b"] * (2.7 / 2.65) * one / m_b * 100
    assert abs(out["vci"] - 10.0) <= dv
    assert out["fraction_in_bed"] > 0.9
    # VCI of the sand inside the bed: the same formula on the sand below the bed depth
    assert out["vci_in_bed"] == pytest.approx(out["vci"] * out["fraction_in_bed"], rel=1e-9)
    m_s = out["n_sand"] * one
    assert out["fi"] == pytest.approx(100 * m_s / (m_s + m_b), rel=1e-9)
    fouled = out["specimen"]
    assert fouled.is_sand.sum() == out["n_sand"]
    assert fouled.d50 == pytest.approx(bed.d50, rel=0.05)   # d50 of the stones, not the sand


def test_sand_at_size_ratio_10_enters_the_bed(bed):
    """Size ratio 10 (the multi-level neighbour grid; a ratio of 4 took minutes with the
    one-level grid sized by the stones): the sand mass gives the VCI to within one sand sphere,
    the sand is d50/10 and works into the bed (as at ratio 4 above)."""
    out = sand.rain_sand(bed, MAT, WALL, SAND, target_vci=2.0, size_ratio=10.0,
                         vibrate_time=0.05, seed=2)
    m_b = 2700 * 4 / 3 * math.pi * np.sum(bed.radii ** 3)
    one = 2650 * math.pi / 6 * out["sand_diameter"] ** 3
    dv = (1 + 0.7) / out["e_b"] * (2.7 / 2.65) * one / m_b * 100
    assert abs(out["vci"] - 2.0) <= dv
    assert out["sand_diameter"] == pytest.approx(bed.d50 / 10, rel=1e-12)
    assert out["n_sand"] > 500
    assert out["fraction_in_bed"] > 0.9


def test_vci_zero_is_the_vibrated_clean_control(bed):
    """No sand is placed, the stones are vibrated as for a fouled bed (so settle at least as
    dense: the top stones do not rise on average), and the indices are those of clean ballast."""
    out = sand.rain_sand(bed, MAT, WALL, SAND, target_vci=0.0, size_ratio=4.0,
                         vibrate_time=0.15, seed=2)
    assert out["n_sand"] == 0 and out["vci"] == 0.0 and out["vci_in_bed"] == 0.0
    assert out["fi"] == 0.0 and out["fi_class"] == "clean"
    assert np.isnan(out["fraction_in_bed"])
    sp = out["specimen"]
    assert sp.is_sand is None and sp.n == bed.n
    assert sp.top_height() <= bed.top_height() + 1e-3    # within 1 mm: it did not loosen


def test_fines_passing_75um_enter_fi():
    """FI = P4.75 + P0.075: sand of which 10 % passes 75 um adds a tenth of its own share."""
    assert sand.fi_of_mix(80.0, 20.0, 10.0) == pytest.approx(20.0 + 2.0)


@pytest.mark.parametrize("kw, match", [(dict(target_vci=-1.0), "VCI"),
                                       (dict(size_ratio=60.0), "size ratio"),
                                       (dict(p0075=120.0), "p0075")])
def test_bad_inputs_are_refused(bed, kw, match):
    with pytest.raises(Exception, match=match):
        sand.rain_sand(bed, MAT, WALL, SAND, **kw)


def test_implicit_material_scales_friction_and_rolling_friction():
    """One factor tan(53.4 deg)/tan(64.5 deg) = 0.642 at VCI 40 (Sweta & Hussaini, b.md 4.2),
    linear in VCI, on both the sliding and the rolling friction; ``rolling=False`` keeps the
    rolling friction; the other properties are untouched."""
    f40 = math.tan(math.radians(53.4)) / math.tan(math.radians(64.5))
    m = sand.implicit_material(MAT, 40.0)
    assert m["friction"] == pytest.approx(0.6 * f40, rel=1e-12)
    assert m["rolling_friction"] == pytest.approx(0.2 * f40, rel=1e-12)
    assert {k: v for k, v in m.items() if "friction" not in k} == \
        {k: v for k, v in MAT.items() if "friction" not in k}
    m20 = sand.implicit_material(MAT, 20.0, rolling=False)
    assert m20["friction"] == pytest.approx(0.6 * (1 - (1 - f40) / 2), rel=1e-12)
    assert m20["rolling_friction"] == 0.2
    assert sand.implicit_material(MAT, 0.0) == MAT
    with pytest.raises(Exception, match="VCI"):
        sand.implicit_material(MAT, 120.0)


@pytest.mark.parametrize("kw, match", [
    (dict(fouling="implicit", sand=dict(size_ratio=3.0)), "no sand settings"),
    (dict(fouling="wet"), "fouling model"),
    (dict(fouling="explicit", sand_material=None), "needs sand_material")])
def test_vci_series_refuses_settings_its_fouling_model_ignores(bed, kw, match, tmp_path):
    """Refused before any run: rain settings with implicit fouling (no sand is rained, so they
    would be ignored), an unknown model, explicit fouling without a sand material."""
    from ballast.scenes import cyclic_box as cb
    args = dict(sand_material=SAND)
    args.update(kw)
    with pytest.raises(Exception, match=match):
        sand.vci_series(bed, MAT, WALL, program=cb.SinusoidLoad(1500.0, 1000.0, 10.0),
                        output=str(tmp_path / "x.h5"), **args)
