"""Reduced cyclic triaxial test (ballast.scenes.triaxial, analysis.triaxial, the triaxial study).

One run is shared by the tests: a 120 x 240 mm specimen of about 230 spheres (the UOW
gradation at 0.7 scale, D / d50 = 4.6), built in 2 compacted lifts, kn = 2e5 N/m (soft, so that
dt is 1.2e-5 s), sigma3' = 30 kPa, q 5-25 kPa at 40 Hz (the hardest frequency of the 5-40 Hz
range for the servo: its update interval shrinks as 1/f until it reaches one step, at 40 Hz
here), 4 cycles. About 20 s of CPU (measured 21 s; 73 s wall on the shared machine).
"""
import math
import os

import numpy as np
import pytest

from ballast.errors import InputError
from ballast.scenes import triaxial as tx
from ballast.scenes.study import apply_overrides, read_study

HERE = os.path.dirname(os.path.abspath(__file__))
EXAMPLE = os.path.join(HERE, "..", "examples", "cyclic_triaxial.toml")
MAT = {"density": 2700.0, "normal_stiffness": 2e5, "restitution": 0.4, "friction": 0.6,
       "rolling_friction": 0.1}
WALL = {"density": 7800.0, "normal_stiffness": 2e5, "restitution": 0.4, "friction": 0.3}
SIGMA3 = 30e3


@pytest.fixture(scope="module")
def test_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("triaxial")
    sp = tx.layered_specimen(0.12, 0.24, MAT, WALL, scale=0.7, layers=2, cc=0.3,
                             porosity_target=0.40, compaction_friction=0.1, seed=1)
    t = tx.build(sp, MAT, WALL, SIGMA3, 5e3, 25e3, 40.0, cycles=4)
    path = t.run(str(d / "triaxial.h5"))
    return t, sp, path


def test_specimen_is_built_to_its_porosity(test_run):
    # spheres deposited at friction 0.1 in a mould of D / d50 = 4.6: random close packing of
    # near-monosized spheres is 0.36-0.38 and the inner cylinder still feels the wall (Cu 1.5);
    # the target 0.40 within 0.03 (the point count's error is 0.001)
    _, sp, _ = test_run
    assert 150 < sp.n < 400
    assert abs(sp.porosity - sp.meta["porosity_target"]) < 0.03, sp.porosity


def test_lateral_stress_is_sigma3_in_every_band(test_run):
    # in statics the contact forces on the band's spheres balance the membrane forces, which
    # are sigma3' times the band's envelope area by construction; what remains is the stones'
    # radial inertia and the membrane's update interval (measured: 1.0 % at most in a band).
    # 3 %: the tolerance
    import analysis.triaxial as at
    _, _, path = test_run
    err = at.lateral_stress_error(path)
    assert err.sizes["band"] == 5 and err.attrs["frames"] >= 3
    assert np.all(np.abs(err.values) <= 0.03), err.values


def test_membrane_forces_are_the_analysis_envelope(test_run):
    # the forces the membrane applies now, ring by ring, are sigma3' times the envelope area
    # the analysis measures on the same positions (the two cell rules agree): to rounding
    import analysis.triaxial as at
    t, _, _ = test_run
    sim, m = t.sim, t.membrane
    t.sim.run(steps=m.every - sim.step % m.every)      # forces set at this very step
    zw = sim.wall_positions()[:, 2]
    zb, zt = zw[sim.scene.wall_index("bottom_platen")], zw[sim.scene.wall_index("top_platen")]
    x, r = sim.spheres.position, sim.spheres.radius
    cell, iz, rho = at._cells(x, r, zb, zt, m.n_theta, m.n_z)
    f = sim.spheres.external_force
    inward = -np.sum(f[:, :2] * x[:, :2], axis=1) / rho
    applied = np.bincount(iz, weights=inward, minlength=m.n_z)
    area = cell.sum(axis=1) * (2 * math.pi / m.n_theta) * (zt - zb) / m.n_z
    np.testing.assert_allclose(applied, SIGMA3 * area, rtol=1e-9)


def test_consolidation_is_isotropic(test_run):
    # the platen servo holds A0 sigma3' (measured 0.001 % off over the hold; 2 %) and the
    # membrane sigma3' (3 %, as above): sigma1 = sigma3 = sigma3'
    import analysis.triaxial as at
    _, _, path = test_run
    cs = at.consolidation_state(path)
    assert abs(float(cs["axial_stress"]) / SIGMA3 - 1) < 0.02
    assert abs(float(cs["lateral_stress"]) / SIGMA3 - 1) < 0.03


def test_servo_tracks_the_deviator_at_40_hz(test_run):
    # RMS(F - L) / (max L - min L) per cycle (analysis.settlement's definition) at most 2.5 %,
    # i.e. the 5 % of the load amplitude (half the range); measured 0.24-0.34 %. The
    # cycle's deviator amplitude is the program's (20 kPa) to 5 %
    import analysis.triaxial as at
    _, _, path = test_run
    c = at.cycles(path)
    assert c.sizes["cycle"] == 4 and bool(c["complete"].all())
    assert np.all(c["tracking_error"].values <= 0.025), c["tracking_error"].values
    np.testing.assert_allclose(c["deviator_amplitude"].values, 20e3, rtol=0.05)


def test_permanent_strain_accumulates(test_run):
    # cyclic loading compacts ballast (ballast.md 3.3: Suiker et al. 2005; the UOW curves of
    # 3.4 rise with N): the permanent axial strain is positive and grows every cycle
    import analysis
    import analysis.triaxial as at
    _, _, path = test_run
    run = analysis.open_run(path)
    eps = run.ballast.permanent_axial_strain()
    assert np.all(eps.values > 0) and np.all(np.diff(eps.values) > 0), eps.values
    assert float(run.ballast.permanent_axial_strain(4)) == float(eps.sel(cycle=4))
    # the per-sample strain passes through the per-cycle values, zero at consolidation
    ea = at.axial_strain(path)
    t0 = at.test_info(path)["t_consolidated"]
    assert abs(float(np.interp(t0, ea["time"].values, ea.values))) < 1e-12
    with pytest.raises(ValueError, match="cycle 9"):
        at.permanent_axial_strain(path, 9)


def test_study_overrides():
    study = read_study(EXAMPLE)
    apply_overrides(study, ["triaxial.frequency=20", "triaxial.confining_pressure=30e3",
                            "specimen.layers=3", "materials.ballast.friction=0.5"])
    assert study["triaxial"]["frequency"] == 20 and study["triaxial"]["confining_pressure"] == 3e4
    assert study["specimen"]["layers"] == 3 and study["materials"]["ballast"]["friction"] == 0.5
    for bad, field in (("triaxial.freq=20", "triaxial.freq"),
                       ("triaxial.frequency=fast", "triaxial.frequency"),
                       ("triaxial.frequency=-5", "triaxial.frequency"),
                       ("triaxial.cycles=2.5", "triaxial.cycles"),
                       ("triaxial.deviator_max=1e3", "triaxial.deviator_max"),
                       ("cell.pressure=1", "cell.pressure"),
                       ("frequency", "frequency")):
        with pytest.raises(InputError) as e:
            apply_overrides(read_study(EXAMPLE), [bad])
        assert e.value.field == field, (bad, e.value.field)
        assert e.value.file and e.value.file.endswith("cyclic_triaxial.toml")


def test_study_command_line_set(monkeypatch):
    # the command line hands --set to apply_overrides (checked before anything is built)
    from ballast import cli
    seen = {}

    def fake_run(study, output=None, progress=None):
        seen.update(study)
        raise SystemExit(0)

    monkeypatch.setattr("ballast.scenes.study.run_study", fake_run)
    with pytest.raises(SystemExit):
        cli.main(["study", EXAMPLE, "--set", "triaxial.cycles=3", "--set",
                  "triaxial.deviator_min=50e3"])
    assert seen["triaxial"]["cycles"] == 3 and seen["triaxial"]["deviator_min"] == 5e4
