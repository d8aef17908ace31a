"""The cyclic box's servo carries the target load from the first cycle (issue 16, parts 4, 6).

The box's `ForceServo` is derived from the bed's stiffness and the load frequency, with the
one definition the triaxial platen uses (`cyclic_box.servo_settings`, `servo_speed_cap`):
stiffness estimate Nc kn d50 / H, the dashpot force already on the sleeper counted
(``incremental``), an update interval Tu for 1 % RMS error of the amplitude while the bed is
down to 1/12 of the estimate, and a speed cap of one mean contact overlap at the peak load per
update. Before (every 5 steps, estimate Nc kn, cap 0.1 m/s) the demo's sleeper sank at the cap
in cycle 1 carrying 0.1-1.0 kN of its 5.5 kN target (tracking error 0.61 of the range).

One small bed (about 90 spheres of the TB/T special grade, 0.2 x 0.15 m, 0.1 m deep, soft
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
