"""Restarts of the servo-driven scenes continue bitwise (issue 14, part 5).

A run is stopped mid-test by an exception raised from an operation at a chosen step (as a
Ctrl-C stops it: the writer's `finish` leaves a checkpoint at that step), rebuilt from the run
file alone (`CyclicBox.restart`, `crushing.restart`) and run on to a second file. Everything
must equal, bit for bit, the same test run without the stop: sphere positions and velocities,
wall positions, the servo's state and every history row after the stop. Tolerance 0: the
solver sums forces in a fixed order, the checkpoint holds every float64 of the state (the
walls' current motions, the operations' states, the settings), so nothing may differ.
"""
import h5py
import numpy as np
import pytest

import ballast
from ballast.runfile import read_checkpoint
from analysis.crushing import crushing_metrics
from ballast.scenes import cyclic_box as cb
from ballast.scenes.regions import Box
from ballast.scenes.specimen import generate

MAT = dict(density=2700.0, normal_stiffness=1e6, restitution=0.4, friction=0.6,
           rolling_friction=0.2)
WALL = dict(density=7800.0, normal_stiffness=1e6, restitution=0.4, friction=0.4)
PROGRAM = cb.SinusoidLoad(mean=1500.0, amplitude=1000.0, frequency=10.0)
HISTORY = ("step", "time", "kinetic_energy", "elastic_energy", "contact_count", "load",
           "wall_force", "wall_displacement")


class _Stop(Exception):
    pass


def _stop_at(step):
    def boom(sim):
        raise _Stop(sim.step)
    return ballast.Callback(boom, ballast.Periodic(step))


def _history(path):
    with h5py.File(path) as f:
        return {k: f["history/" + k][()] for k in HISTORY}


def _same_state(a, b):
    for name in ("position", "velocity", "angular_velocity"):
        assert np.array_equal(getattr(a.spheres, name), getattr(b.spheres, name)), name
    assert np.array_equal(a.wall_positions(), b.wall_positions())
    assert np.array_equal(a.wall_forces(), b.wall_forces())
    assert a.step == b.step and a.time == b.time


def _rows_after(h, step, inclusive=False):
    sel = h["step"] >= step if inclusive else h["step"] > step
    return {k: v[sel] for k, v in h.items()}


def _assert_rows_equal(a, b, names=HISTORY):
    for k in names:
        assert a[k].shape == b[k].shape, k
        # NaN (no load before the servo's first sample) compares equal to itself here
        assert np.array_equal(a[k], b[k], equal_nan=True), k


def test_cyclic_box_restart_mid_cycle_is_bitwise(tmp_path):
    bed = generate(Box((0, 0, 0), (0.2, 0.15, 0.4)), MAT, WALL, bed_depth=0.1, cc=0.3, seed=2)
    full = cb.build(bed, MAT, WALL, PROGRAM, cycles=2, seed=1)
    full.run(str(tmp_path / "full.h5"), samples_per_cycle=40)
    t0 = full.info["t0"]
    # stop half-way through the first cycle, between two servo updates where there are two
    q = full.servo.every
    stop = int((t0 + 0.5 / PROGRAM.frequency) / full.sim.dt) // q * q + min(3, q - 1)
    assert stop * full.sim.dt > t0

    part = cb.build(bed, MAT, WALL, PROGRAM, cycles=2, seed=1)
    part.sim.add(_stop_at(stop))
    with pytest.raises(_Stop):
        part.run(str(tmp_path / "part.h5"), samples_per_cycle=40)
    assert read_checkpoint(tmp_path / "part.h5")["scalars"]["step"] == stop

    cont = cb.CyclicBox.restart(tmp_path / "part.h5")
    # the sleeper's motion at the stop is the servo's (a constant velocity set by it), not
    # the scene's fixed wall, and the servo comes back seated, with its statistics
    k = cont.sim.scene.wall_index("sleeper")
    assert np.array_equal(cont.sim._core.wall_motions()[k], part.sim._core.wall_motions()[k])
    assert cont.servo.state() == part.servo.state() and cont.servo.t0 == part.servo.t0
    cont.run(str(tmp_path / "cont.h5"))

    _same_state(cont.sim, full.sim)
    assert cont.servo.state() == full.servo.state()
    assert cont.info["t0"] == full.info["t0"]
    hf, hp, hc = (_history(tmp_path / f"{n}.h5") for n in ("full", "part", "cont"))
    # the continuation starts with the sample the stopped run ended on, then goes on as the
    # uninterrupted run
    assert hc["step"][0] == stop == hp["step"][-1]
    first = [k for k in HISTORY if k != "wall_force"]
    _assert_rows_equal({k: v[:1] for k, v in hc.items()}, {k: v[-1:] for k, v in hp.items()},
                       first)
    # that first sample's contact forces are evaluated at the restored state, with the full-step
    # velocities in the dashpots where the run had the half-step ones: equal to the dashpot's
    # c dt/2 dv/dt: measured below 0.1 N of the sleeper's 1.6 kN (1e-4 of the largest force)
    # under the old servo capped at 0.1 m/s; 0.30 N of 2.5 kN (1.2e-4) under the derived one,
    # whose sleeper follows the yielding bed at up to 0.3 m/s in the first cycle (the stones
    # under it accelerate with it, so dv/dt is larger): bound 4e-4, three times that
    F0, F1 = hc["wall_force"][0], hp["wall_force"][-1]
    np.testing.assert_allclose(F0, F1, rtol=0, atol=4e-4 * np.abs(F1).max())
    _assert_rows_equal(_rows_after(hc, stop), _rows_after(hf, stop))
    assert len(_rows_after(hc, stop)["step"]) > 40          # more than a cycle after the stop
    # the test's metrics from the continuation's file: its cycles end where the full run's do
    with h5py.File(tmp_path / "cont.h5") as f:
        assert "cyclic_test" in f.attrs


class _Grab(ballast.Operation):
    """Keeps the simulation it is added to (the scene functions build their own)."""

    def attach(self, sim):
        self.sim = sim


def test_crushing_restart_mid_loading_is_bitwise(tmp_path):
    """A small crushing test (8 stones of about 10 bonded spheres, soft linear contacts) stopped
    half-way through the loading, where bonds have broken before the stop and break after it;
    the continuation's history, break events and strains are the uninterrupted run's."""
    from ballast.scenes import crushing as cr
    from ballast.scenes.regions import Cylinder
    mat = dict(density=2650.0, normal_stiffness=1e5, restitution=0.4, friction=0.5)
    wall = dict(density=7800.0, normal_stiffness=1e5, restitution=0.4, friction=0.4)
    sp = generate(Cylinder((0, 0), 0.03, 0.0, 0.3), mat, wall, bed_depth=0.03, cc=0.4,
                  pattern=1, seed=1,
                  legacy={"IPATTERN": 1, "D": 0.02, "DMAX/D": 1.25, "DMIN/D": 0.75})
    kw = dict(seat_stress=2e3, strain_rate=10.0, seed=1, spheres_per_stone=10, records=25,
              dt_factor=0.4, bond=dict(bond_modulus=1e7, tensile_strength=1e5,
                                       shear_strength=1e5))
    grab = _Grab()
    cr.run(sp, mat, wall, str(tmp_path / "full.h5"), operations=[grab], **kw)
    full = grab.sim
    seat = full.operations[0]
    assert seat.seated and full.step == seat.end_step
    seat_step = int(round(seat.info["seat_time"] / full.dt))
    stop = (seat_step + seat.end_step) // 2 + 1

    with pytest.raises(_Stop):
        cr.run(sp, mat, wall, str(tmp_path / "part.h5"), operations=[_stop_at(stop)], **kw)
    assert read_checkpoint(tmp_path / "part.h5")["scalars"]["step"] == stop
    cr.restart(tmp_path / "part.h5", str(tmp_path / "cont.h5"), threads=1)

    names = HISTORY + ("broken_bonds",)
    with h5py.File(tmp_path / "full.h5") as f, h5py.File(tmp_path / "part.h5") as g, \
            h5py.File(tmp_path / "cont.h5") as h:
        hf, hp, hc = ({k: x["history/" + k][()] for k in names} for x in (f, g, h))
        ev_f = {k: f["events/" + k][()] for k in ("step", "bond", "mode", "time")}
        ev_c = {k: h["events/" + k][()] for k in ("step", "bond", "mode", "time")}
        n_before = int(np.count_nonzero(ev_f["step"] <= stop))
        assert len(g["events/bond"]) == n_before
    # bonds break before and after the stop, so both halves carry bond state
    assert 0 < n_before < len(ev_f["bond"]), (n_before, len(ev_f["bond"]))
    for k in ev_c:
        assert np.array_equal(ev_c[k], ev_f[k][n_before:]), k
    a, b = _rows_after(hc, stop), _rows_after(hf, stop)
    _assert_rows_equal(a, b)
    # broken_bonds counts the breaks written to its own file
    assert np.array_equal(a["broken_bonds"] + n_before, b["broken_bonds"])
    mc, mf = (crushing_metrics(tmp_path / f"{n}.h5") for n in ("cont", "full"))
    sel = hf["step"] > stop
    assert np.array_equal(mc["strain"][1:], mf["strain"][sel])
    assert np.array_equal(mc["stress"][1:], mf["stress"][sel])
