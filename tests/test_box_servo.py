"""The cyclic box's servo carries the target load from the first cycle (issue 16, parts 4, 6).

The box's `ForceServo` is derived from the bed's stiffness and the load frequency, with the
one definition the triaxial platen uses (`cyclic_box.servo_settings`, `servo_speed_cap`):
stiffness estimate Nc kn d50 / H, the dashpot force already on the sleeper counted
(``incremental``), an update interval Tu for 1 % RMS error of the amplitude while the bed is
down to 1/12 of the estimate, and a speed cap of one mean contact overlap at the peak load per
update. Before (every 5 steps, estimate Nc kn, cap 0.1 m/s) the demo's sleeper sank at the cap
in cycle 1 carrying 0.1-1.0 kN of its 5.5 kN target (tracking error 0.61 of the range).

One small soft bed (about 90 spheres of the TB/T special grade, 0.2 x 0.15 m, 0.1 m deep, soft
contacts kn = 1e6 N/m for a large time step), 2 cycles of 1.5 +- 1 kN at 5 and at 40 Hz.
"""
import numpy as np
import pytest

from analysis.settlement import cycles
from ballast.scenes import cyclic_box as cb
from ballast.scenes.regions import Box
from ballast.scenes.specimen import generate

MAT = dict(density=2700.0, normal_stiffness=1e6, restitution=0.4, friction=0.6,
           rolling_friction=0.2)
WALL = dict(density=7800.0, normal_stiffness=1e6, restitution=0.4, friction=0.4)


@pytest.fixture(scope="module")
def bed():
    return generate(Box((0, 0, 0), (0.2, 0.15, 0.4)), MAT, WALL, bed_depth=0.1, cc=0.3, seed=2)


@pytest.mark.parametrize("frequency", [5.0, 40.0])
def test_box_tracks_the_load_from_the_first_cycle(bed, tmp_path, frequency):
    """RMS(F - L) over every cycle, the first included, is within 5 % of the load amplitude
    (the issue's tolerance; 2.5 % of the range max L - min L, the unit of
    `analysis.settlement.cycles`' tracking_error), and the speed cap never binds after the
    seat (so the first cycle's settlement is the bed's, not the servo's).

    Tolerance: the servo is sized for 1 % of the amplitude (0.5 % of the range) at a bed 12
    times softer than its estimate (`servo_settings`); measured 0.05-0.4 % of the range on
    this bed, so 2.5 % is the issue's bound with a margin of 6 or more for seeds and platforms.
    With the old servo this bed tracked 1.2-1.5 % (5 Hz) but the demo's 5.5 kN bed 61 %."""
    program = cb.SinusoidLoad(mean=1500.0, amplitude=1000.0, frequency=frequency)
    box = cb.build(bed, MAT, WALL, program, cycles=2, seed=1)
    servo = box.servo
    # the settings are the shared derivation's, from the bed's stiffness and the frequency
    assert servo.every == cb.servo_settings(frequency, box.sim.dt)
    assert servo.layers == pytest.approx(box.bed_depth / bed.d50, rel=1e-12)
    n_contacts = box.info["sleeper_width"] * box.info["sleeper_length"] / bed.d50 ** 2
    assert servo.v_max == cb.servo_speed_cap(program.maximum, n_contacts, servo.kn,
                                             servo.every * box.sim.dt)
    path = box.run(str(tmp_path / "box.h5"), samples_per_cycle=40)
    c = cycles(path)
    te = c["tracking_error"].values
    assert len(te) == 2 and bool(c["complete"].all())
    assert np.all(te < 0.025), te
    assert servo.capped == 0
    # the bed carried the load: the peak force of each cycle is the target's within 5 %
    # of the amplitude (a sleeper sinking at a cap carries a fraction of it)
    assert np.all(np.abs(c["load_amplitude"].values - 2 * program.amplitude)
                  < 0.05 * 2 * program.amplitude), c["load_amplitude"].values


# ---------------------------------------------------------------- the calibrated box (part 4)
#: the compacted calibrated bed of benchmarks/validation_box.py (BED): 120 x 100 mm steel box,
#: 70 mm of the reduced triaxial specimen's stones (UOW gradation x 0.7, d50 26 mm), clumps
#: of 8 spheres, latite basalt E 30 GPa Hertz-Mindlin (ballast.scenes.triaxial.CALIBRATED)
CAL_BOX = Box((0, 0, 0), (0.12, 0.10, 0.21))


@pytest.fixture(scope="module")
def calibrated_bed():
    return cb.compacted_bed(CAL_BOX, gradation="uow_triaxial", scale=0.7, bed_depth=0.07,
                            seed=1)


def test_calibrated_box_tracks_the_load_from_the_first_cycle(calibrated_bed, tmp_path):
    """The box with the calibrated stones (no [materials]: `cyclic_box.calibrated_materials`,
    the triaxial's CALIBRATED; steel walls) on a bed compacted towards the tamped porosity,
    sleeper pressure 45-230 kPa (the triaxial calibration curve's q range) at 20 Hz, 2 cycles.

    Bed: bulk porosity within ballast.md 2.3's 0.36-0.45 for a placed/tamped bed (measured
    0.377 on this seed; target 0.40). Servo: its stiffness is the triaxial platen's
    definition (Hertz tangent stiffness at the mean load per sleeper contact,
    `triaxial.platen_stiffness`), and from cycle 1 the RMS of F - L is within 5 % of the
    amplitude (2.5 % of the range, the tracking_error's unit) with the cap never bound
    (`servo.capped == 0`). With Hertz the estimate is the sleeper contacts' own stiffness
    (layers 1) and the update interval is cut by the H / d50 = 2.6 layers instead
    (`cyclic_box.build`): here every 2 steps, cap 7.4 m/s. Measured 0.084 % and 0.054 % of
    the range in cycles 1, 2 (a margin of 30 for seeds and platforms; at 5 Hz on the three
    seeds of benchmarks/validation_box.py at most 0.72 %, in the collapsing first cycle at
    friction 0.9). With the layered estimate (every 9) this bed tracked 0.12 %, but at
    friction 0.9 and 5 Hz the sleeper, seated on one stone, rang at the cap (24 %, 5337
    updates capped); with a narrower sleeper (0.4 of the box) on a 150-stone bed the
    sleeper bore on two stones, gave way and tracked 51-89 % with the cap bound: the test
    also guards that this bed carries the load (the peak force of each cycle within 5 % of
    the target's)."""
    from ballast.scenes.triaxial import CALIBRATED, platen_stiffness
    bed = calibrated_bed
    assert bed.kind.name == "clump" and bed.n / bed.n_particles == CALIBRATED["kind"][
        "n_spheres"]
    assert 0.36 <= bed.porosity <= 0.45, bed.porosity
    m = cb.calibrated_materials()
    assert m["ballast"]["youngs_modulus"] == 30e9 and m["wall"]["youngs_modulus"] == 200e9
    sw, sl = 0.06, 0.09
    area = sw * sl
    program = cb.SinusoidLoad(mean=0.5 * area * (45e3 + 230e3),
                              amplitude=0.5 * area * (230e3 - 45e3), frequency=20.0)
    box = cb.build(bed, m["ballast"], m["wall"], program, cycles=2, seed=1, sleeper_width=sw)
    assert box.info["contact_law"] == "hertz"
    n_contacts = area / bed.d50 ** 2
    assert box.servo.kn == pytest.approx(platen_stiffness(
        m["ballast"], m["wall"], float(np.mean(bed.radii)), program.mean / n_contacts),
        rel=1e-12)
    path = box.run(str(tmp_path / "calibrated.h5"))
    c = cycles(path)
    te = c["tracking_error"].values
    assert len(te) == 2 and bool(c["complete"].all())
    assert np.all(te < 0.025), te
    assert box.servo.capped == 0
    assert np.all(np.abs(c["load_amplitude"].values - 2 * program.amplitude)
                  < 0.05 * 2 * program.amplitude), c["load_amplitude"].values
