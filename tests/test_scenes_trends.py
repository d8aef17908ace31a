"""Trends of the cyclic box against /work/shared/reference/ballast.md: higher friction gives
less settlement (3.3, Yan, Zhao & Ji 2016 DEM box), asserted; lubricating fines give more
settlement than frictional fines (4.2, Sadeghi et al. 2023: sand lubricates), asserted; and
"a fouled bed settles more" (4.2: Tennakoon & Indraratna 2014 x1.2 at VCI 10 to x2.0 at
VCI 80), asserted with the implicit fouling model (`sand.implicit_material`: friction and
rolling friction lowered with VCI), since explicit coarse-grained sand on this bed does not
reproduce it (it props the stones; numbers in the tests and docs/scenes.md). Directions
only: no absolute number of these sources applies to a 180-stone sphere bed.

The beds and the load are those of tests/test_scenes_cyclic.py (0.3 x 0.2 m box, 0.15 m of
TB/T special grade, 0.5-2.5 kN at 10 Hz on a 0.12 x 0.19 m sleeper). Seed scatter was
measured once with benchmarks/scene_trends.py and the exploratory runs behind it (seeds 1-5;
numbers in docs/scenes.md); each assertion's comment states the margin.
"""
import json

import h5py
import numpy as np
import pytest

from analysis.settlement import cycles
from ballast.scenes import cyclic_box as cb
from ballast.scenes import sand
from ballast.scenes.regions import Box
from ballast.scenes.specimen import generate

MAT = dict(density=2700.0, normal_stiffness=1e6, restitution=0.4, friction=0.6,
           rolling_friction=0.2)
WALL = dict(density=7800.0, normal_stiffness=1e6, restitution=0.4, friction=0.4)
SAND = dict(density=2650.0, normal_stiffness=1e6, restitution=0.4, friction=0.5,
            rolling_friction=0.2)
# lubricating fines: sand-sand friction 0 and no rolling resistance, so a sand-stone contact
# has mu 0.3 and mu_r 0.1 (pair values are the means of the two materials, ballast/materials.py)
# against 0.6 / 0.2 stone-stone: wet, rounded fines at the stone contacts (Wang, Meguid & Mitri
# 2021 model fouling as a lower inter-particle friction; Sadeghi et al. 2023, ballast.md 4.2)
FINES = dict(SAND, friction=0.0, rolling_friction=0.0)
# coarse-grained sand (size ratio 3, 13 mm: docs/scenes.md, coarse-graining rule), worked in by
# 0.2 s of vibration; the sand left above the bed depth is swept off, else the sleeper seats on
# it and squeezing it counts as settlement (seed 1: 11.7 mm of sand under the sleeper)
RAIN = dict(size_ratio=3.0, vibrate_time=0.2, sweep=True)
PROGRAM = cb.SinusoidLoad(mean=1500.0, amplitude=1000.0, frequency=10.0)
CYCLES = 2


def _cycles(path):
    """The settlement per cycle of a run (analysis.settlement.cycles), every cycle complete."""
    c = cycles(path)
    assert bool(c["complete"].all()), c["complete"].values
    return c


@pytest.fixture(scope="module")
def beds():
    return {s: generate(Box((0, 0, 0), (0.3, 0.2, 0.5)), MAT, WALL, bed_depth=0.15, cc=0.3,
                        seed=s) for s in (1, 2)}


def test_higher_friction_settles_less(beds, tmp_path):
    """The same packed bed (made at mu = 0.6), friction set to 0.2 or 0.8 for the test.

    Settlement from first contact (the seating under L(0) included): the packing is the same
    at first contact and only the friction differs, and a bed too loose for mu = 0.2 gives
    way while seating on some beds (seed 1: 34 mm of seating, 3.7 mm in the next 2 cycles)
    and in the first cycle on others (seed 2: 13 mm, then 13.6 mm), so settlement counted
    from t0 alone turns the trend over on seed 1 (3.7 vs 7.6 mm at mu 0.8).

    Measured ratio s(0.2) / s(0.8) after 2 cycles, single seeds 1-5: 1.65, 2.40, 2.16, 1.31,
    1.57; the mean over two seeds is at least 1.46 for any pair of them (1.89 for seeds 1, 2).
    Asserted: mean over seeds 1, 2 above 1.3, below the weakest pair by 0.16 and below the
    weakest single seed; the direction holds on every seed measured.
    """
    s = {}
    for mu in (0.2, 0.8):
        vals = []
        for seed, bed in beds.items():
            box = cb.build(bed, dict(MAT, friction=mu), WALL, PROGRAM, cycles=CYCLES,
                           seed=seed)
            path = str(tmp_path / f"mu{mu}_{seed}.h5")
            box.run(path)
            m = _cycles(path)
            assert float(m["settlement_total"][-1]) == pytest.approx(
                float(m["seating"]) + float(m["permanent"][-1]))
            vals.append(float(m["settlement_total"][-1]))
        s[mu] = np.array(vals)
    assert np.all(s[0.2] > s[0.8]), s
    assert s[0.2].mean() > 1.3 * s[0.8].mean(), s


def test_vci_series_runs_the_same_test_on_each_bed(beds, tmp_path):
    """`vci_series` from one clean bed: VCI 0 (the same vibration, no sand) and VCI 10
    (coarse-grained sand, size ratio 3), the same cyclic test; per level the indices, a run
    file and the settlement per cycle.

    Not asserted: "a fouled bed settles more" (ballast.md 4.2). From t0 it is within the
    scatter (seed 1 after 2 cycles, VCI 0 vs 40: x1.98 or x0.62 depending on one stray sand
    sphere and 5 ms of rest; seeds 2-5 x1.90, 1.92, 4.10, 2.11); from first contact with the
    surface swept the fouled beds settle less on every seed (see the lubrication test below
    and docs/scenes.md, "Measured trends").
    """
    res = sand.vci_series(beds[1], MAT, WALL, SAND, PROGRAM, vci_levels=(0, 10),
                          output=str(tmp_path / "sand.h5"), cycles=1, seed=1,
                          sand=dict(size_ratio=3.0, vibrate_time=0.2))
    clean, fouled = res
    c = {r["vci_target"]: _cycles(r["path"]) for r in res}
    assert clean["n_sand"] == 0 and clean["vci"] == 0 and clean["fi_class"] == "clean"
    assert fouled["vci"] == pytest.approx(10.0, abs=0.1)        # to one sand sphere (0.06 %)
    assert fouled["vci_in_bed"] <= fouled["vci"]
    # FI = sand mass fraction, 5 % for this bed's porosity 0.478: Selig & Waters 1-10 %
    assert fouled["fi_class"] == "moderately clean"
    for r in res:
        m = c[r["vci_target"]]
        assert m.sizes["cycle"] == 1 and float(m["permanent"][0]) > 0
        with h5py.File(r["path"]) as f:
            info = json.loads(f.attrs["cyclic_test"])
        assert info["vci_target"] == r["vci_target"] and info["program"] == PROGRAM.to_dict()
        # from the stones' top: the sand the sleeper met above them left out
        assert float(m["settlement_stones"][-1]) == pytest.approx(
            float(m["settlement_total"][-1]) - info["sand_on_top"])
        assert m.attrs["sand_on_top"] == info["sand_on_top"]
    assert c[0.0].attrs["sand_on_top"] == 0.0


def test_lubricating_fines_settle_more_than_frictional_fines(beds, tmp_path):
    """The same clean bed of each seed fouled to VCI 25 with coarse-grained sand of friction
    0 (sand-stone 0.3, `FINES`) or 0.5 (sand-stone 0.55, `SAND`), the same vibration and load;
    settlement from first contact after 1 cycle. Sadeghi et al. (2023): sand lubricates the
    stone contacts, so lowering the fines' friction must raise the settlement.

    Measured s(FINES) / s(SAND), single seeds 1-3: 1.21, 1.33, 1.19 (9.09/7.53, 5.82/4.36,
    10.48/8.77 mm); the ratio of the means over two seeds is at least 1.20 for any pair (1.25
    for seeds 1, 2). Asserted: the direction on each of seeds 1 and 2, and the ratio of their
    means above 1.1, below the weakest single seed by 0.09. The frictional sand left more sand above the stones under
    the sleeper (seed 1: 2.6 vs 0.8 mm), which counts for it in this measure, so the margin
    is conservative.

    What this does not show: a fouled bed settling more than the clean one. Against the same
    bed vibrated without sand (13.03, 8.32, 15.87 mm after 1 cycle) both sands settle less:
    x0.70, 0.70, 0.66 with `FINES`, x0.58, 0.52, 0.55 with `SAND`; with the stones held still
    while the sand goes in (the very same skeleton, `hold_stones`) x0.72-0.88. The 13 mm
    spheres fill the voids and prop the stones; the lubrication lowers the propping but does
    not undo it at size ratio 3, and finer sand is beyond a test's cost (one VCI-25 bed, rain
    and 2 cycles: about 10 s CPU at size ratio 3; unfinished after 200 s at ratio 4 and after
    100 s at ratio 5, about 2000 sand spheres).
    """
    s = {}
    for name, mat in (("fines", FINES), ("sand", SAND)):
        vals = []
        for seed, bed in beds.items():
            r, = sand.vci_series(bed, MAT, WALL, mat, PROGRAM, vci_levels=(25,),
                                 output=str(tmp_path / f"{name}_{seed}.h5"), cycles=1,
                                 seed=seed, sand=RAIN)
            assert r["vci"] == pytest.approx(r["vci_in_bed"])    # all sand left is in the bed
            assert 20 < r["vci"] <= 25.1                           # swept: 2-5 % of the sand
            vals.append(float(_cycles(r["path"])["settlement_total"][-1]))
        s[name] = np.array(vals)
    assert np.all(s["fines"] > s["sand"]), s
    assert s["fines"].mean() > 1.1 * s["sand"].mean(), s


def test_implicitly_fouled_bed_settles_more_than_the_clean_one(beds, tmp_path):
    """The same clean bed of each seed, the same load, 2 cycles; VCI 0 against VCI 40 in the
    implicit fouling model (`vci_series(..., fouling="implicit")`: ballast friction 0.6 ->
    0.385 and rolling friction 0.2 -> 0.128, the factor tan(53.4)/tan(64.5) of Sweta &
    Hussaini's friction-angle loss at VCI 40, b.md 4.2). Settlement from first contact, as in
    the friction test (the same packing, only a contact property differs; a bed softened
    this way gives way partly while seating: seed 1, 24.6 vs 16.7 mm of seating).

    Why implicit: explicit sand the bed can resolve (13 mm spheres, size ratio 3) props the
    stones: rained into the bed, every fouled bed settles 0.52-0.88x its clean control;
    deposited together with the stones (sand in the stone contacts from the start) the
    ratio is 0.67-2.30 over seeds 1-4 with the sign changing (docs/scenes.md, Measured
    trends). Finer sand is beyond a test's cost.

    Measured s(VCI 40) / s(VCI 0) after 2 cycles, single seeds 1-5: 1.23, 1.58, 1.07, 1.11,
    1.08 (30.73/24.90, 20.04/12.65, 24.57/22.95, 23.76/21.49, 31.97/29.68 mm); the ratio of
    the means over two seeds is at least 1.074 for any pair (1.35 for seeds 1, 2).
    Asserted: the direction on each of seeds 1 and 2, and the ratio of their means above
    1.05, below the weakest pair and the weakest single seed (1.071). Lowering the sliding
    friction alone (rolling friction kept) gave 1.01, 1.55, 0.89, 1.08, 1.11: seed 3 turns
    over, which is why `implicit_material` scales both. Tennakoon & Indraratna's x1.42-1.57
    at VCI 25-50 after 5e5 cycles is larger than the 5-seed 1.17 here after 2 cycles; the
    magnitude is not asserted.
    """
    s = {0.0: [], 40.0: []}
    for seed, bed in beds.items():
        res = sand.vci_series(bed, MAT, WALL, None, PROGRAM, vci_levels=(0, 40),
                              output=str(tmp_path / f"implicit_{seed}.h5"), cycles=CYCLES,
                              seed=seed, fouling="implicit")
        for r in res:
            assert r["n_sand"] == 0 and r["vci"] == r["vci_target"]
            assert r["friction"] == pytest.approx(sand.implicit_friction(0.6, r["vci_target"]))
            assert r["rolling_friction"] == pytest.approx(
                sand.implicit_friction(0.2, r["vci_target"]))
            s[r["vci_target"]].append(float(_cycles(r["path"])["settlement_total"][-1]))
        # FI of the sand mass VCI 40 stands for on this bed (porosity 0.46-0.48): 16-18 %
        assert res[1]["fi_class"] == "moderately fouled"
    clean, fouled = np.array(s[0.0]), np.array(s[40.0])
    assert np.all(fouled > clean), s
    assert fouled.mean() > 1.05 * clean.mean(), s
