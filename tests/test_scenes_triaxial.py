"""Reduced cyclic triaxial test (ballast.scenes.triaxial, analysis.triaxial, the triaxial study).

One run is shared by the tests: a 120 x 240 mm specimen of about 230 spheres (the UOW
gradation at 0.7 scale, D / d50 = 4.6), built in 2 compacted lifts, kn = 2e5 N/m (soft, so that
dt is 1.2e-5 s), sigma3' = 30 kPa, q 5-25 kPa at 40 Hz (the hardest frequency of the 5-40 Hz
range for the servo: its update interval shrinks as 1/f until it reaches one step, at 40 Hz
here), 4 cycles. About 20 s of CPU (measured 21 s; 73 s wall on the shared machine). The
same specimen serves the restart test (2 + 2 short runs) and the study check; a clump
specimen of its own (52 clumps) the membrane on clumps.
"""
import json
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


SPECIMEN = dict(diameter=0.12, height=0.24, scale=0.7, layers=2, cc=0.3, porosity_target=0.40,
                compaction_friction=0.1)


@pytest.fixture(scope="module")
def specimen(tmp_path_factory):
    d = tmp_path_factory.mktemp("specimen")
    return tx.layered_specimen(material=MAT, wall_material=WALL, seed=1,
                               cache=str(d / "specimen.npz"), **SPECIMEN), d


@pytest.fixture(scope="module")
def test_run(tmp_path_factory, specimen):
    d = tmp_path_factory.mktemp("triaxial")
    sp = specimen[0]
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


def test_figure_draws_the_laboratory_curve_beside_the_run(test_run):
    # docs/validation.md's figures: the simulated strain per cycle and the laboratory's curve
    # on the same axes, in percent, and the published modulus band shaded; the plotted values
    # are the data given (exact: no fit or interpolation happens in the figure)
    import analysis.triaxial as at
    from analysis.figures import triaxial_figure
    _, _, path = test_run
    lab = ([1, 10, 100], [0.003, 0.010, 0.025])
    fig = triaxial_figure(path, reference={"laboratory": lab}, modulus_band=(150e6, 350e6),
                          log_cycles=True)
    a1, a2 = fig.axes[:2]
    lines = {ln.get_label(): ln for ln in a1.get_lines()}
    np.testing.assert_array_equal(lines["axial, laboratory"].get_ydata(), [0.3, 1.0, 2.5])
    sim = lines["axial (simulated)"]
    eps = at.cycles(path)["permanent_axial_strain"].values
    np.testing.assert_allclose(sim.get_ydata(), 100 * eps, rtol=1e-12)
    assert a1.get_xscale() == "log"
    band = [p for p in a2.patches if p.get_label() == "published range"]
    assert len(band) == 1
    # the band spans the range in MPa (a Rectangle in data units on y)
    r = band[0]
    assert (r.get_y(), r.get_y() + r.get_height()) == (150, 350)


def test_interrupted_test_keeps_its_description(specimen, test_run, tmp_path):
    # Ctrl-C in cycle 3 of 4: the run file still describes the test, its first two cycles
    # read as complete and the rest as incomplete (never as results), and the cycles that
    # were run are those of an uninterrupted test
    import ballast
    import analysis.triaxial as at
    sp = specimen[0]
    t = tx.build(sp, MAT, WALL, SIGMA3, 5e3, 25e3, 40.0, cycles=4)

    def interrupt(sim):
        if t.servo.t0 is not None and sim.time > t.servo.t0 + t.program.cycle_start + 2.5 / 40:
            raise KeyboardInterrupt
    t.sim.add(ballast.Callback(interrupt, 50))
    path = str(tmp_path / "cut.h5")
    with pytest.raises(KeyboardInterrupt):
        t.run(path)
    c = at.cycles(path)
    assert c["complete"].values.tolist()[:2] == [True, True]
    assert not c["complete"].values[2:].any()
    # the same test as the uninterrupted fixture's (the callback only reads the state)
    full = at.cycles(test_run[2])
    np.testing.assert_array_equal(c["permanent_axial_strain"].values[:2],
                                  full["permanent_axial_strain"].values[:2])


def test_duration_stops_the_test_within_a_cycle(specimen, test_run, tmp_path):
    # the strength probe's cut: 1.5 of 4 cycles. The run ends within one history sample of
    # t0 + duration (the end falls on whole samples), cycle 1 reads complete and bitwise that
    # of the uncut test, cycle 2 incomplete; a duration beyond the cycles is refused before
    # anything runs
    import analysis.triaxial as at
    sp = specimen[0]
    t = tx.build(sp, MAT, WALL, SIGMA3, 5e3, 25e3, 40.0, cycles=4)
    with pytest.raises(InputError, match="duration") as e:
        t.run(str(tmp_path / "bad.h5"), duration=5 / 40)
    assert e.value.field == "duration" and t.sim.step == 0
    path = t.run(str(tmp_path / "cut.h5"), duration=1.5 / 40)
    info = at.test_info(path)
    end = float(at.axial_strain(path)["time"].values[-1])
    sample = t.record.data["history_every"] * t.sim.dt
    assert 0 <= end - (info["t0"] + 1.5 / 40) < sample + 1e-12
    c = at.cycles(path)
    assert c["complete"].values.tolist()[:2] == [True, False]
    np.testing.assert_array_equal(c["permanent_axial_strain"].values[:1],
                                  at.cycles(test_run[2])["permanent_axial_strain"].values[:1])


def test_killed_test_gets_its_description_from_the_checkpoint(test_run, tmp_path):
    # a run killed before its end writes no description (SIGKILL); recover_description
    # rebuilds it from the latest checkpoint: the same times and settings as the finished
    # run's own, so the same cycles are read
    import shutil
    import h5py
    import analysis.triaxial as at
    from ballast import runfile
    path = str(tmp_path / "killed.h5")
    shutil.copy(test_run[2], path)
    with h5py.File(path, "a") as f:
        del f.attrs[runfile.TRIAXIAL_TEST]
    with pytest.raises(runfile.RunFileError, match="no 'triaxial_test'"):
        runfile.read_test_attribute(path, runfile.TRIAXIAL_TEST)
    info = tx.recover_description(path)
    own = at.test_info(test_run[2])
    for k in ("t_seat", "t_consolidated", "t0", "area", "confining_pressure", "cycles"):
        assert info[k] == pytest.approx(own[k], rel=1e-12), k
    np.testing.assert_array_equal(at.cycles(path)["permanent_axial_strain"].values,
                                  at.cycles(test_run[2])["permanent_axial_strain"].values)


def test_tamper_applies_its_pressure_and_compacts_the_lift():
    # layered_specimen(tamp=...): each lift is tamped by a force servo cycling 0.1-1 x the
    # pressure; it applies that program to within the servo criterion of every test here
    # (RMS(F - L) at most 2.5 % of the range, the 5 % of the amplitude; measured
    # 0.44 %), and the poured lift comes down under it, by less than one stone (measured
    # 11.2 mm at d50 = 26.6 mm: a lift of 3.8 d50 compacting by 11 %)
    sp = tx.layered_specimen(material=MAT, wall_material=WALL, seed=1, diameter=0.1,
                             height=0.1, scale=0.7, layers=1, cc=0.3, porosity_target=0.4,
                             compaction_friction=0.1,
                             tamp=dict(pressure=30e3, frequency=20, cycles=3))
    (lift,) = sp.meta["tamped"]
    assert lift["tracking"] <= 0.025, lift
    assert 0 < lift["settlement"] < sp.d50, lift
    assert sp.meta["tamp"] == dict(pressure=30e3, frequency=20.0, cycles=3.0)
    with pytest.raises(InputError, match="tamping"):
        tx.tamp_lift(None, None, None, MAT, WALL, "linear", -1.0, 20.0, 3)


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


# ---------------------------------------------------------------------------- clumps
@pytest.fixture(scope="module")
def clump_run(tmp_path_factory):
    # 52 clumps of 4 spheres (a shape-library template set, Zingg 0.7 / 0.7) in a 90 x 150 mm
    # cylinder, one lift; 1 cycle at 40 Hz after the consolidation (about 20 s CPU)
    from ballast.scenes.kinds import ClumpKind
    d = tmp_path_factory.mktemp("clumps")
    kind = ClumpKind.from_library(count=3, n_spheres=4, seed=0)
    sp = tx.layered_specimen(0.09, 0.15, MAT, WALL, scale=0.7, layers=1, cc=0.3,
                             porosity_target=0.42, compaction_friction=0.1, seed=1, kind=kind)
    t = tx.build(sp, MAT, WALL, SIGMA3, 5e3, 25e3, 40.0, cycles=1)
    path = t.run(str(d / "clumps.h5"))
    return t, sp, path


def test_membrane_holds_sigma3_on_clumps(clump_run):
    # the membrane forces on a clump's outer members reach its body (the core sums a member's
    # external force into its body's force, and its moment about the centroid into the
    # torque); the lateral stress the clumps carry, summed per clump (analysis.triaxial), is
    # sigma3' within the issue's 3 % in every band once static (second half of the
    # consolidation; measured: -1.4 ... +0.6 %)
    import analysis.triaxial as at
    t, sp, path = clump_run
    assert 30 <= sp.n_particles <= 60 and t.sim.n_bodies == sp.n_particles
    err = at.lateral_stress_error(path)
    assert err.attrs["frames"] >= 3
    assert np.all(np.abs(err.values) <= 0.03), err.values


def test_membrane_force_on_clumps_is_sigma3_times_the_side(clump_run):
    # at a membrane update the inward forces on the outermost spheres (all clump members here)
    # sum, ring by ring and in all, to sigma3' times the envelope area (1e-9: rounding; the
    # lone-clump test below checks that these forces reach the bodies)
    import analysis.triaxial as at
    t, _, _ = clump_run
    sim, m = t.sim, t.membrane
    sim.run(steps=m.every - sim.step % m.every)
    zw = sim.wall_positions()[:, 2]
    zb, zt = zw[sim.scene.wall_index("bottom_platen")], zw[sim.scene.wall_index("top_platen")]
    x, r = sim.spheres.position, sim.spheres.radius
    cell, iz, rho = at._cells(x, r, zb, zt, m.n_theta, m.n_z)
    f = sim.spheres.external_force
    assert np.all(sim.spheres.body >= 0)           # every sphere a clump member
    assert np.count_nonzero(f[:, 0]) >= m.n_theta    # the membrane loads members
    inward = -np.sum(f[:, :2] * x[:, :2], axis=1) / rho
    applied = np.bincount(iz, weights=inward, minlength=m.n_z)
    area = cell.sum(axis=1) * (2 * math.pi / m.n_theta) * (zt - zb) / m.n_z
    np.testing.assert_allclose(applied, SIGMA3 * area, rtol=1e-9)
    total = float(np.sum(inward))
    assert abs(total / (SIGMA3 * area.sum()) - 1) < 1e-9


def test_clump_body_gets_member_force_and_moment():
    # one 4-sphere clump alone in zero gravity under the membrane (one ring of 4 cells, the
    # forces set once): the body's force is the sum of the membrane forces on its members and
    # its torque their moment about the centroid, to rounding (1e-12 of the force)
    import ballast
    tpl = ballast.ClumpTemplate([(0, 0, 0), (0.012, 0, 0), (0, 0.01, 0.004),
                                 (0.006, 0.004, 0.01)], [0.01, 0.008, 0.007, 0.006])
    sc = ballast.Scene(gravity=(0, 0, 0))
    sc.add_material("g", density=2700.0, normal_stiffness=1e5)
    sc.add_plane(point=(0, 0, -0.5), normal=(0, 0, 1), material="g", name="bottom")
    sc.add_plane(point=(0, 0, 0.5), normal=(0, 0, -1), material="g", name="top")
    sc.add_clump(tpl, center=(0.03, 0.01, 0.0), material="g")
    sim = ballast.Simulation(sc, dt=1e-6, progress=False)
    sim.add(tx.LateralPressure(SIGMA3, "bottom", "top", n_theta=4, n_z=1, every=10 ** 6))
    sim.run(steps=3)
    f = sim.spheres.external_force.copy()
    loaded = np.any(f != 0, axis=1)
    assert loaded.sum() >= 1
    X, x = sim.bodies.position[0], sim.spheres.position
    T_expected = np.cross(x - X, f).sum(axis=0)
    assert np.linalg.norm(T_expected) > 1e-3 * np.abs(f).max() * 0.01   # off the centroid
    scale = np.abs(f).max()
    np.testing.assert_allclose(sim.bodies.force[0], f.sum(axis=0), rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(sim.bodies.torque[0], T_expected, rtol=0,
                               atol=1e-12 * scale * 0.01)


# ---------------------------------------------------------------------------- restart
class _Stop(Exception):
    pass


def _stop_at(step):
    import ballast

    def boom(sim):
        raise _Stop(sim.step)
    return ballast.Callback(boom, ballast.Periodic(step))


def test_restart_mid_test_is_bitwise(test_run, specimen, tmp_path):
    # the 4 cycles of test_run straight against 2 cycles + a stop (as a Ctrl-C leaves it: the
    # writer's checkpoint at that step) + Triaxial.restart + the other 2: every history row
    # and every frame after the stop, bit for bit (tolerance 0: the solver sums in a fixed
    # order and the checkpoint holds every float64 of the state, the membrane's and the
    # servo's included)
    import h5py
    full, sp, full_path = test_run
    t0 = full.info["t0"]
    stop = int((t0 + 2.0 / 40.0) / full.sim.dt) + 7            # early in cycle 3, off the grids
    part = tx.build(sp, MAT, WALL, SIGMA3, 5e3, 25e3, 40.0, cycles=4)
    part.sim.add(_stop_at(stop))
    with pytest.raises(_Stop):
        part.run(str(tmp_path / "part.h5"))
    cont = tx.Triaxial.restart(tmp_path / "part.h5")
    assert cont.membrane.state() == part.membrane.state()
    assert cont.servo.state() == part.servo.state()
    tx.restart(tmp_path / "part.h5", str(tmp_path / "cont.h5"))
    with h5py.File(full_path) as f, h5py.File(tmp_path / "cont.h5") as g:
        hf = {k: f["history/" + k][()] for k in f["history"] if k != "sample"}
        hc = {k: g["history/" + k][()] for k in hf}
        after_f, after_c = hf["step"] > stop, hc["step"] > stop
        assert after_c.sum() > 40 and after_c.sum() == after_f.sum()
        for k in hf:
            assert np.array_equal(hf[k][after_f], hc[k][after_c], equal_nan=True), k
        sf, sc_ = f["step"][()], g["step"][()]
        kf, kc = np.flatnonzero(sf > stop), np.flatnonzero(sc_ > stop)
        assert len(kc) >= 3 and np.array_equal(sf[kf], sc_[kc])
        for k in ("time", "position", "velocity", "angular_velocity", "wall_position",
                  "wall_force"):
            assert np.array_equal(f[k][kf], g[k][kc]), k
        # the contacts of the last frame (forces included)
        cf, cc = f["contacts"], g["contacts"]
        a = slice(int(cf["frame_start"][kf[-1]]), int(cf["frame_start"][kf[-1]])
                  + int(cf["frame_count"][kf[-1]]))
        b = slice(int(cc["frame_start"][kc[-1]]), int(cc["frame_start"][kc[-1]])
                  + int(cc["frame_count"][kc[-1]]))
        for k in ("i", "j", "normal_force", "tangential_force"):
            assert np.array_equal(cf[k][a], cc[k][b]), k
        info_f = json.loads(f.attrs["triaxial_test"])
        info_c = json.loads(g.attrs["triaxial_test"])
    assert info_c == info_f


def test_restart_needs_a_triaxial_checkpoint(tmp_path):
    # a run file whose checkpoint holds no triaxial test: the error names the file and field
    import ballast
    sc = ballast.Scene()
    sc.add_material("g", **MAT)
    sc.add_plane(point=(0, 0, 0), normal=(0, 0, 1), material="g")
    sc.add_spheres([[0, 0, 0.02]], [0.01], "g")
    sim = ballast.Simulation(sc, dt=1e-5, progress=False)
    w = sim.add(ballast.RunWriter(str(tmp_path / "plain.h5"), every=10))
    sim.run(steps=20)
    w.close()
    with pytest.raises(InputError, match="no triaxial test") as e:
        tx.Triaxial.restart(tmp_path / "plain.h5")
    assert e.value.field == "operations" and e.value.file.endswith("plain.h5")


# ---------------------------------------------------------------------------- ballast check
def test_ballast_check_on_a_triaxial_study(specimen, tmp_path, capsys):
    # `ballast check` builds the study's test as `ballast study` does (its specimen reloaded
    # from the cache the fixture wrote) and counts the loading: seat excluded, consolidation,
    # ramp and the cycles, ceil((t_cycle_start + N / f) / dt) steps
    import shutil
    from ballast import cli
    sp, d = specimen
    shutil.copy(d / "specimen.npz", tmp_path / "specimen.npz")
    toml = tmp_path / "study.toml"
    mat = ", ".join(f"{k} = {v!r}" for k, v in MAT.items())
    wall = ", ".join(f"{k} = {v!r}" for k, v in WALL.items())
    spec = "\n".join(f"{k} = {v!r}" for k, v in SPECIMEN.items())
    toml.write_text(f"""[study]
type = "triaxial"
seed = 1
output = "t.h5"
[materials]
ballast = {{{mat}}}
wall = {{{wall}}}
[specimen]
{spec}
cache = "specimen.npz"
restart = true
[triaxial]
confining_pressure = 30e3
deviator_min = 5e3
deviator_max = 25e3
frequency = 40.0
cycles = 3
""")
    assert cli.main(["check", str(toml), "--probe-steps", "20"]) == 0
    out = capsys.readouterr().out
    assert f"Scene({sp.n} spheres" in out
    t = tx.build(sp, MAT, WALL, SIGMA3, 5e3, 25e3, 40.0, cycles=3)
    steps = math.ceil((t.program.cycle_start + 3 / 40.0) / t.sim.dt)
    assert f"cost: {steps} steps" in out, out
    bad = toml.read_text().replace("cycles = 3", "cycles = 2.5")
    toml.write_text(bad)
    with pytest.raises(InputError) as e:
        from ballast.scenes.study import read_study
        read_study(str(toml))
    assert e.value.field == "cycles" and e.value.line == bad.splitlines().index(
        "cycles = 2.5") + 1


# ---------------------------------------------------------------------------- the rock
def _hertz_pair_force(material, radius, overlap):
    """Normal force [N] the core gives two equal spheres of ``material`` at ``overlap`` [m]
    (at rest, no gravity: one step at a tiny dt, so the spheres have not moved)."""
    import ballast
    sc = ballast.Scene(contact_law="hertz", gravity=(0, 0, 0))
    sc.add_material("ballast", **material)
    sc.add_spheres([[0, 0, 0], [0, 0, 2 * radius - overlap]], [radius, radius], "ballast")
    sim = ballast.Simulation(sc, seed=1, dt=1e-9, threads=1)
    sim.run(steps=1)
    c = sim.contacts()
    assert len(c["i"]) == 1
    return float(np.linalg.norm(c["normal_force"][0]))


@pytest.mark.parametrize("name", ["latite_basalt", "granite"])
def test_rock_preset_gives_the_hertz_stiffness(name):
    # the rock preset through the core's Hertz-Mindlin law: F = 4/3 E* sqrt(R*) delta^1.5 with
    # 1/E* = 2 (1 - nu^2) / E (Johnson 1985, eq. 4.22), and its tangent stiffness dF/d delta
    # (central difference) = (6 E*^2 R* F)^(1/3), the stiffness the linear match and the servo
    # use (ballast.materials.hertz_normal_stiffness). restitution 1: no dashpot force from the
    # half-step velocity. Tolerances: 1e-9 on the force (rounding of the overlap 2R - delta),
    # 1e-6 on the difference quotient (h = 1e-9 m at delta = 1e-5 m: truncation ~(h/delta)^2,
    # rounding ~1e-16 F / h)
    from ballast.materials import ROCKS, effective_modulus, hertz_normal_stiffness, rock
    m = rock(name, restitution=1.0, friction=0.7)
    assert m["youngs_modulus"] == ROCKS[name]["youngs_modulus"] and 30e9 <= m["youngs_modulus"] <= 60e9
    R, d, h = 0.01, 1e-5, 1e-9
    es = effective_modulus(m["youngs_modulus"], m["poisson_ratio"])
    assert es == pytest.approx(m["youngs_modulus"] / (2 * (1 - m["poisson_ratio"] ** 2)), rel=1e-12)
    F = _hertz_pair_force(m, R, d)
    assert F == pytest.approx(4 / 3 * es * math.sqrt(R / 2) * d ** 1.5, rel=1e-9)
    k = (_hertz_pair_force(m, R, d + h) - _hertz_pair_force(m, R, d - h)) / (2 * h)
    assert k == pytest.approx(hertz_normal_stiffness(es, R / 2, F), rel=1e-6)
    assert k == pytest.approx(2 * es * math.sqrt(R / 2 * d), rel=1e-6)


# ---------------------------------------------------------------------------- calibrated set
@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    # the example study as shipped (no [materials], no kind: the calibrated set) on the reduced
    # specimen of benchmarks/calibrate_triaxial.py (90 x 180 mm, scale 0.7, 2 lifts): built,
    # not run (about 12 s CPU for the specimen)
    from ballast.scenes import study as st
    d = tmp_path_factory.mktemp("calibrated")
    study = apply_overrides(read_study(EXAMPLE), [
        "specimen.diameter=0.09", "specimen.height=0.18", "specimen.scale=0.7",
        "specimen.layers=2", "specimen.porosity_target=0.40", "specimen.restart=false",
        f"specimen.cache={json.dumps(str(d / 'sp.npz'))}", "triaxial.cycles=1"])
    return study, st._triaxial(study, False)


def test_study_uses_the_calibrated_parameter_set(calibrated):
    # one owner: the study without [materials] takes tx.CALIBRATED, whose rock is a
    # ballast.materials.ROCKS preset; the test built from it has Hertz-Mindlin contacts with
    # that E and nu, the set's friction, the set's clumps, and the servo's stiffness is the
    # Hertz tangent stiffness of a platen contact at the mean cycle load (exact: same formula)
    from ballast.materials import ROCKS
    study, t = calibrated
    c = tx.CALIBRATED
    mats = tx.default_materials()
    assert study["materials"]["ballast"] == mats["ballast"]
    assert study["specimen"]["kind"] == c["kind"]
    sc = t.sim.scene
    assert sc.contact_law == "hertz" and t.info["contact_law"] == "hertz"
    stone = sc.materials[sc.material_index("ballast")] if hasattr(sc, "material_index") else \
        [m for m in sc.materials if m.name == "ballast"][0]
    E = c["youngs_modulus"] or ROCKS[c["rock"]]["youngs_modulus"]
    assert stone.youngs_modulus == E == t.info["youngs_modulus"]
    assert stone.poisson_ratio == ROCKS[c["rock"]]["poisson_ratio"]
    assert stone.friction == c["friction"] and stone.rolling_friction == c["rolling_friction"]
    assert t.sim.n_bodies == t.info["n_stones"] > 0
    assert t.info["spheres_per_stone"] == c["kind"]["n_spheres"]
    p = t.program
    kn = tx.platen_stiffness(mats["ballast"], mats["wall"], float(np.mean(t.sim.spheres.radius)),
                             p.mean / (p.area / t.info["d50"] ** 2))
    assert t.info["kn"] == pytest.approx(kn, rel=1e-12)


def test_clump_specimen_is_built_to_its_porosity(calibrated):
    # the calibrated clumps placed in 2 lifts at compaction friction 0.1 (the specimen of
    # benchmarks/calibrate_triaxial.py): porosity by point counting in the inner cylinder
    # (radius R - d50 = 19 mm, one d50 from the floor and from the stones' top: about 10
    # stones' worth, so a single stone more or less inside moves it by about 0.03) within 0.05
    # of the 0.40 aimed at (measured: 0.417 with 8 spheres per stone, 0.397 and 0.366 with 4);
    # the laboratory's n = 0.41-0.43 (dem-triaxial.md 4)
    _, t = calibrated
    assert t.info["porosity_target"] == 0.40
    assert abs(t.info["porosity"] - 0.40) <= 0.05, t.info["porosity"]
    assert t.info["n_stones"] >= 50
