"""`ballast sweep`: the sweep file, points as Dask tasks on a 2-worker LocalCluster, resuming,
failures, the gathered Dataset and its agreement with theory and with single runs.

The scene: one sphere (R = 10 mm) dropped from 10 mm above a floor (h0 = 1 cm of free fall),
with the linear law (k = 1e6 N/m). Its rebound apex is e^2 h0 above the contact height for
restitution e, whatever the gravity g (v_out = e sqrt(2 g h0), apex v_out^2 / 2g), less what
gravity takes during the contact (about 0.3 ms, where gravity acts besides the contact force).
Tolerance 1.5 % on e^2 h0, from what was measured: the contact law meets e within 0.2 % at any
landing phase (docs/accuracy.md (d)), and the apex converges in dt: at e = 0.5 it is 0.9939
e^2 h0 at g and 0.9914 at 2 g both at icont = 2 (used here) and at icont = 20, i.e. gravity
during the contact lowers it by 0.6 % and 0.9 %; with frames every 800 steps (about 1.5 ms)
some frame is within 0.77 ms of the apex, at most (g/2)(0.77 ms)^2 ~ 3e-6 m below it: 0.12 %
of the smallest apex (2.5 mm) at g = 9.81 m/s^2, 0.24 % at 2 g. So at most 1.1 % below;
measured 1.02 %.
"""
import copy
import os
import re
import tomllib

import numpy as np
import pytest
import tomli_w
import xarray as xr

import ballast
from ballast.cli import main as cli_main
from ballast.sweep import latin_hypercube, read_sweep, run_sweep
from ballast.sweep.figure import plottable_outputs, summary_figure

distributed = pytest.importorskip("distributed")

HERE = os.path.dirname(os.path.abspath(__file__))
H0, R = 0.01, 0.01
SCENE = f"""
[scene]
gravity = [0.0, 0.0, -9.81]

[materials.stone]
density = 2600.0
normal_stiffness = 1.0e6
restitution = 0.5
friction = 0.5

[[spheres]]
material = "stone"
center = [0.0, 0.0, {R + H0}]
radius = {R}

[[walls]]
type = "plane"
name = "floor"
material = "stone"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]

[run]
time = 0.1
output_every = 800
write_contacts = false
history_every = 10000
checkpoint_every = 1000
icont = 2
"""
OUTPUTS = """
[[outputs]]
name = "rebound"
function = "sweep_outputs:rebound"

[[outputs]]
name = "z"
function = "sweep_outputs:height"
input = "dataset"

[[outputs]]
name = "ke"
function = "sweep_outputs:final_kinetic_energy"
input = "dataset"
group = "history"
"""


def _write(folder, sweep_body, scene=SCENE, name="sweep.toml"):
    os.makedirs(folder, exist_ok=True)
    with open(os.path.join(folder, "drop.toml"), "w") as fh:
        fh.write(scene)
    path = os.path.join(folder, name)
    with open(path, "w") as fh:
        fh.write(f'[sweep]\nscene = "drop.toml"\npython_path = ["{HERE}"]\n' + sweep_body)
    return path


@pytest.fixture(scope="module")
def client():
    # processes: each worker its own interpreter, as on a real cluster (1.5 s to start here)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster, \
            distributed.Client(cluster) as c:
        yield c


GRID = """
[[parameters]]
path = "materials.stone.restitution"
values = [0.5, 0.9]

[[parameters]]
path = "scene.gravity.2"
name = "g"
values = [-9.81, -19.62]
""" + OUTPUTS


@pytest.fixture(scope="module")
def grid(tmp_path_factory, client):
    folder = str(tmp_path_factory.mktemp("grid"))
    path = _write(folder, GRID)
    res = run_sweep(read_sweep(path, allow_code=True), client=client, progress=False)
    return path, res


# ------------------------------------------------------------------------- sweep file
BAD = [
    ('[[parameters]]\npath = "materials.granite.friction"\nvalues = [0.1]\n', 5, "path",
     "no 'granite' in materials"),
    ('[[parameters]]\npath = "materials.stone.frction"\nvalues = [0.1]\n', 5, "path",
     "not a key the scene format allows"),
    ('[[parameters]]\npath = "walls.3.point.0"\nvalues = [0.1]\n', 5, "path",
     "1 entries in walls"),
    ('[[parameters]]\npath = "materials.stone"\nvalues = [0.1]\n', 5, "path", "is a table"),
    ('[[parameters]]\npath = "run.seed"\nvalues = [1, 2]\n', 5, "path", "seeds are given"),
    ('[[parameters]]\npath = "materials.stone.friction"\nvalues = [0.1, 0.1]\n', 6, "values",
     "given twice"),
    ('[[parameters]]\npath = "materials.stone.friction"\nvalues = [0.1, "a"]\n', 6, "values",
     "one kind"),
    ('[[parameters]]\npath = "materials.stone.friction"\nstart = 0.1\nstop = 0.5\n', 4,
     "num", "needs num"),
    ('[[parameters]]\npath = "run.output_every"\nstart = 100\nstop = 200\nnum = 4\n', 8, "num",
     "not ("),
    ('[[parameters]]\npath = "materials.stone.friction"\nvalues = [nan]\n', 6, "values",
     "finite"),
    ('[[parameters]]\npath = "materials.stone.friction"\nvalues = [0.1]\n[[outputs]]\n'
     'name = "x"\nfunction = "sweep_outputs:nope"\n', 9, "function", "cannot load"),
    ('[[parameters]]\npath = "materials.stone.friction"\nvalues = [0.1]\n[[outputs]]\n'
     'name = "friction"\nfunction = "sweep_outputs:rebound"\n', 8, "name", "already used"),
    ('[latin_hypercube]\npoints = 4\nseed = 1\n[[parameters]]\n'
     'path = "materials.stone.friction"\nvalues = [0.1]\n', 9, "values", "samples ranges"),
    ('[[parameters]]\npath = "materials.stone.friction"\nvalues = [0.1]\nwhat = 1\n', 7,
     "what", "unknown key"),
    ('[[parameters]]\npath = "run.steps"\nvalues = [100, 200]\n', 5, "path",
     "steps or by time, not both"),
]


@pytest.mark.parametrize("body,line,field,text", BAD)
def test_sweep_file_errors_name_file_line_and_field(tmp_path, body, line, field, text):
    path = _write(str(tmp_path), body)
    with pytest.raises(ballast.InputError) as ei:
        read_sweep(path, allow_code=True)
    e = ei.value
    assert (e.file, e.line, e.field) == (path, line, field), str(e)
    assert text in e.reason, str(e)


def test_a_scene_without_run_length_is_refused(tmp_path):
    path = _write(str(tmp_path), '[[parameters]]\npath = "materials.stone.friction"\n'
                  'values = [0.1]\n', scene=SCENE.replace("time = 0.1\n", ""))
    with pytest.raises(ballast.InputError, match="no \\[run\\] steps or time") as ei:
        read_sweep(path, allow_code=True)
    assert (ei.value.line, ei.value.field) == (2, "scene")


def test_ranges_grid_and_points(tmp_path):
    path = _write(str(tmp_path), """seeds = [3, 4]
[[parameters]]
path = "materials.stone.friction"
start = 0.1
stop = 0.5
num = 5

[[parameters]]
path = "materials.stone.density"
start = 1000.0
stop = 100000.0
num = 3
spacing = "log"

[[parameters]]
path = "run.output_every"
start = 100
stop = 300
num = 3
""")
    sw = read_sweep(path, allow_code=True)
    fr, de, oe = sw.parameters
    assert fr.values == pytest.approx([0.1, 0.2, 0.3, 0.4, 0.5], rel=0, abs=1e-15)
    assert de.values == pytest.approx([1e3, 1e4, 1e5], rel=1e-12)
    assert oe.values == [100, 200, 300] and all(type(v) is int for v in oe.values)
    assert sw.dims == ("friction", "density", "output_every", "seed")
    assert sw.shape == (5, 3, 3, 2) and len(sw.points) == 90
    p = sw.points[-1]
    assert p.values == {"friction": 0.5, "density": 1e5, "output_every": 300} and p.seed == 4
    assert p.scene["materials"]["stone"]["friction"] == 0.5
    assert p.scene["run"]["seed"] == 4 and p.scene["run"]["output_every"] == 300
    assert len({q.key for q in sw.points}) == 90            # every point its own files


def test_latin_hypercube_is_stratified_and_seeded(tmp_path):
    body = """
[latin_hypercube]
points = 7
seed = 11

[[parameters]]
path = "materials.stone.friction"
start = 0.2
stop = 0.9

[[parameters]]
path = "materials.stone.normal_stiffness"
start = 1.0e5
stop = 1.0e7
spacing = "log"

[[parameters]]
path = "run.output_every"
start = 10
stop = 16
"""
    sw = read_sweep(_write(str(tmp_path), body), allow_code=True)
    assert sw.dims == ("point", "seed") and sw.shape == (7, 1)
    fr, k, oe = (np.array(p.values) for p in sw.parameters)
    # the defining property: each of the 7 equal slices of a range holds exactly one sample
    assert sorted(np.floor((fr - 0.2) / 0.7 * 7).astype(int)) == list(range(7))
    u = (np.log(k) - np.log(1e5)) / (np.log(1e7) - np.log(1e5))
    assert sorted(np.floor(u * 7).astype(int)) == list(range(7))
    # integers 10..16 (7 of them) over 7 points: each integer exactly once
    assert sorted(oe.tolist()) == list(range(10, 17))
    assert all(type(v) is int for v in sw.parameters[2].values)
    again = read_sweep(_write(str(tmp_path), body), allow_code=True)
    assert [p.values for p in again.parameters] == [p.values for p in sw.parameters]
    other = latin_hypercube(sw.parameters, points=7, seed=12)
    assert not np.array_equal(other[0], fr)


# ---------------------------------------------------------------------------- running
def test_small_sweep_completes_and_matches_theory(grid):
    path, res = grid
    ds = res.dataset
    assert res.ok and len(res.ran) == 4 and not res.skipped
    assert ds["rebound"].dims == ("restitution", "g", "seed")
    assert (ds["status"] == "ok").all()
    e = ds["restitution"]
    ratio = ds["rebound"] / (e ** 2 * H0)
    assert float(abs(ratio - 1).max()) < 0.015, ratio.values
    # the apex does not depend on gravity (both sides scale with g); same tolerance
    assert float(abs(ds["rebound"].sel(g=-19.62) / ds["rebound"].sel(g=-9.81) - 1).max()) < 0.01
    # a time series output: one value per frame, padded with NaN where a run has fewer frames
    # (dt depends on e, so the number of frames does too); its time coordinate differs by point
    assert ds["z"].dims == ("restitution", "g", "seed", "frame")
    assert ds["z_time"].dims == ("restitution", "g", "seed", "frame")
    for idx in np.ndindex(*ds["rebound"].shape):
        sel = dict(zip(ds["rebound"].dims, idx))
        run_file = os.path.join(os.path.dirname(res.results_file),
                                str(ds["run_file"][sel].values))
        with xr.open_dataset(run_file, engine="h5netcdf") as run:
            n = run.sizes["frame"]
            assert np.array_equal(ds["z"].isel(sel).values[:n],
                                  run.position.isel(sphere=0).sel(xyz="z").values)
        assert np.isnan(ds["z"].isel(sel).values[n:]).all()
    # the energy left after the bounce is at most e^2 of the drop's m g h0 (1 % as above)
    m = 4 / 3 * np.pi * R ** 3 * 2600
    assert ds["ke"].attrs["units"] == "J"
    assert (ds["ke"] <= 1.01 * e ** 2 * m * abs(ds["g"]) * H0).all()
    # saved next to the runs, and read back the same
    assert os.path.dirname(res.results_file) == os.path.join(os.path.dirname(path),
                                                             "sweep-runs")
    with xr.open_dataset(res.results_file, engine="h5netcdf") as back:
        xr.testing.assert_identical(back.load(), ds)
    # the figure: one panel per output against each parameter
    assert os.path.getsize(res.figure_file) > 10_000
    fig = summary_figure(ds, read_sweep(path, allow_code=True))
    assert plottable_outputs(ds, read_sweep(path, allow_code=True)) == ["rebound", "z", "ke"]
    assert len(fig.axes) == 3 * 2


def test_rerun_skips_finished_points(grid, client):
    path, first = grid
    runs = sorted(os.path.join(os.path.dirname(first.results_file), "points", f)
                  for f in os.listdir(os.path.join(os.path.dirname(first.results_file),
                                                   "points")) if f.endswith(".h5"))
    stamps = [os.stat(f).st_mtime_ns for f in runs]
    again = run_sweep(read_sweep(path, allow_code=True), client=client, progress=False, figure=False)
    assert again.ran == [] and again.outputs_only == [] and len(again.skipped) == 4
    assert [os.stat(f).st_mtime_ns for f in runs] == stamps
    xr.testing.assert_equal(again.dataset[["rebound", "z", "ke"]],
                            first.dataset[["rebound", "z", "ke"]])
    # a point whose result marker is gone is run again, alone
    sw = read_sweep(path, allow_code=True)
    victim = sw.points[1]
    from ballast.sweep.runner import point_task
    t = point_task(sw, victim)
    for f in (t.result_file, t.run_marker):
        os.remove(f)
    third = run_sweep(sw, client=client, progress=False, figure=False)
    assert third.ran == [victim.label()] and len(third.skipped) == 3
    xr.testing.assert_equal(third.dataset["rebound"], first.dataset["rebound"])
    # a new output is computed from the existing run files, without running them again
    with open(path, "a") as fh:
        fh.write('\n[[outputs]]\nname = "rebound2"\nfunction = "sweep_outputs:rebound"\n')
    stamps = [os.stat(f).st_mtime_ns for f in runs]
    fourth = run_sweep(read_sweep(path, allow_code=True), client=client, progress=False, figure=False)
    assert fourth.ran == [] and len(fourth.outputs_only) == 4
    assert [os.stat(f).st_mtime_ns for f in runs] == stamps
    xr.testing.assert_equal(fourth.dataset["rebound2"].rename("rebound"),
                            first.dataset["rebound"])


def test_bad_point_fails_alone_with_its_message(tmp_path, client, capsys):
    path = _write(str(tmp_path), """
[[parameters]]
path = "materials.stone.restitution"
values = [0.5, 1.5, 0.9]

[[outputs]]
name = "rebound"
function = "sweep_outputs:rebound"

[[outputs]]
name = "low"
function = "sweep_outputs:picky"
kwargs = {limit = 0.005}
""")
    # through the command line, on the running cluster by its address
    rc = cli_main(["sweep", path, "--scheduler", client.scheduler.address, "-q",
                   "--allow-code"])
    err = capsys.readouterr().err
    assert rc == 1
    ds = xr.open_dataset(os.path.join(str(tmp_path), "sweep-runs", "sweep.nc"),
                         engine="h5netcdf").load()
    st = ds["status"].sel(seed=1)
    assert st.values.tolist() == ["ok", "failed", "failed"]
    # restitution 1.5: the scene reader's error, naming the point's scene file, line and key
    msg = str(ds["error"].sel(restitution=1.5, seed=1).values)
    assert "restitution" in msg and "expected a value <= 1, got 1.5" in msg
    file, line = re.search(r"InputError: (\S+\.toml), line (\d+), field 'restitution'",
                           msg).groups()
    assert "restitution = 1.5" in open(file).read().splitlines()[int(line) - 1]
    assert f"restitution=1.5, seed=1 failed: {msg}" in err
    # restitution 0.9: ran, but the output function refused (0.81 cm > 0.5 cm)
    msg9 = str(ds["error"].sel(restitution=0.9, seed=1).values)
    assert "output 'low' (sweep_outputs:picky): ValueError: rebound" in msg9
    # the good point is complete
    ok = ds.sel(restitution=0.5, seed=1)
    assert abs(float(ok["rebound"]) / (0.25 * H0) - 1) < 0.01
    assert float(ok["low"]) == float(ok["rebound"])
    assert np.isnan(float(ds["rebound"].sel(restitution=1.5, seed=1)))
    # fixing the output: the 0.9 point's run is reused (outputs only); 1.5 fails again
    text = open(path).read().replace("limit = 0.005", "limit = 0.05")
    open(path, "w").write(text)
    res = run_sweep(read_sweep(path, allow_code=True), client=client, progress=False, figure=False)
    # (the 0.5 point too: its outputs are those of other definitions now)
    assert sorted(res.outputs_only) == ["restitution=0.5, seed=1", "restitution=0.9, seed=1"]
    assert list(res.failures) == ["restitution=1.5, seed=1"] and res.ran == []
    assert abs(float(res.dataset["low"].sel(restitution=0.9, seed=1)) / (0.81 * H0) - 1) < 0.01


def test_results_identical_to_running_points_one_by_one(grid, tmp_path):
    # each point built here from the base scene by hand, run with `ballast run`, and its
    # outputs computed by calling the functions: the same numbers, bit for bit
    path, res = grid
    import sweep_outputs as so
    base = tomllib.loads(SCENE)
    ds = res.dataset
    # two of the four points (both values of each parameter; a third runs below) keep it short
    for e, g in zip(ds["restitution"].values, ds["g"].values):
        d = copy.deepcopy(base)
        d["materials"]["stone"]["restitution"] = float(e)
        d["scene"]["gravity"][2] = float(g)
        scene_file = tmp_path / f"p{e}_{g}.toml"
        scene_file.write_text(tomli_w.dumps(d))
        out = tmp_path / f"p{e}_{g}.h5"
        assert cli_main(["run", str(scene_file), "-o", str(out), "-q", "--seed", "1"]) == 0
        sel = dict(restitution=e, g=g, seed=1)
        assert so.rebound(str(out)) == float(ds["rebound"].sel(sel))
        with xr.open_dataset(out, engine="h5netcdf") as run:
            z = so.height(run).values
            run_file = os.path.join(os.path.dirname(res.results_file),
                                    str(ds["run_file"].sel(sel).values))
            with xr.open_dataset(run_file, engine="h5netcdf") as swept:
                for v in ("position", "velocity", "angular_velocity", "time"):
                    assert np.array_equal(run[v].values, swept[v].values), v
        assert np.array_equal(z, ds["z"].sel(sel).values[:len(z)])
    # and a point's own scene file, as the sweep wrote it, runs alone to the same frames
    sw = read_sweep(path, allow_code=True)
    from ballast.sweep.runner import point_task
    t = point_task(sw, sw.points[1])            # restitution 0.5, g = -19.62
    out = tmp_path / "alone.h5"
    assert cli_main(["run", t.scene_file, "-o", str(out), "-q"]) == 0
    with xr.open_dataset(out, engine="h5netcdf") as a, \
            xr.open_dataset(t.run_file, engine="h5netcdf") as b:
        assert np.array_equal(a.position.values, b.position.values)


def test_the_example_sweep_file_reads():
    sw = read_sweep(os.path.join(HERE, "..", "examples", "sweep_box_friction.toml"), allow_code=True)
    assert sw.dims == ("friction", "rolling_friction", "seed") and sw.shape == (3, 2, 2)
    assert [o.name for o in sw.outputs] == ["bed_height", "kinetic_energy"]


def test_latin_hypercube_sweep_on_an_embedded_cluster(tmp_path):
    # `ballast sweep FILE --workers 2`: the command starts (and stops) its own LocalCluster
    path = _write(str(tmp_path), """seeds = [5]
[latin_hypercube]
points = 3
seed = 2

[[parameters]]
path = "materials.stone.restitution"
start = 0.5
stop = 0.9

[[outputs]]
name = "rebound"
function = "sweep_outputs:rebound"
""")
    assert cli_main(["sweep", path, "--workers", "2", "-q", "--allow-code"]) == 0
    assert os.path.getsize(os.path.join(str(tmp_path), "sweep-runs", "sweep.png")) > 10_000
    ds = xr.open_dataset(os.path.join(str(tmp_path), "sweep-runs", "sweep.nc"),
                         engine="h5netcdf").load()
    assert ds["rebound"].dims == ("point", "seed")
    e = ds["restitution"].values
    assert ds["restitution"].dims == ("point",)
    assert sorted(np.floor((e - 0.5) / 0.4 * 3).astype(int)) == [0, 1, 2]
    assert float(abs(ds["rebound"].sel(seed=5) / (e ** 2 * H0) - 1).max()) < 0.01


def test_an_analysis_function_as_output(tmp_path, client):
    # any function of the analysis package (issue 6) that takes a run file's path: here the
    # settlement of a wall moved by a prescribed sinusoid, which is exactly -A sin(2 pi f t)
    # (the wall's motion is imposed, so only rounding separates them: 1e-12 m)
    pytest.importorskip("analysis.settlement")
    scene = SCENE.replace('normal = [0.0, 0.0, 1.0]', 'normal = [0.0, 0.0, 1.0]\nmotion = '
                          '{type = "sinusoid", amplitude = [0.0, 0.0, 0.001], frequency = 40.0}')
    scene = scene.replace("time = 0.1", "time = 0.02").replace("history_every = 10000",
                                                                "history_every = 100")
    path = _write(str(tmp_path), """
[[parameters]]
path = "walls.0.motion.amplitude.2"
name = "amplitude"
values = [0.001, 0.002]

[[outputs]]
name = "settlement"
function = "analysis.settlement:settlement"
kwargs = {wall = "floor"}
""", scene=scene)
    res = run_sweep(read_sweep(path, allow_code=True), client=client, progress=False, figure=False)
    assert res.ok, res.failures
    s = res.dataset["settlement"].sel(seed=1)
    assert s.attrs["units"] == "m" and s.dims == ("amplitude", "sample")
    t = s["settlement_time"]            # one time axis: the time step does not depend on A
    expect = -s["amplitude"] * np.sin(2 * np.pi * 40.0 * t)
    assert len(t.sample) > 50
    np.testing.assert_allclose(s.values, expect.values, rtol=0, atol=1e-12)


def test_stacking_aligns_outputs_of_different_lengths_and_kinds():
    from ballast.sweep.gather import _stack
    a = xr.DataArray([1.0, 2.0, 3.0], dims="frame", coords={"time": ("frame", [0., .1, .2])})
    b = xr.DataArray([4.0, 5.0], dims="frame", coords={"time": ("frame", [0., .2])})
    out = _stack([(0, a), (2, b)], n=4, shape=(2, 2), dims=("p", "seed"))
    v = out[None]
    assert v.dims == ("p", "seed", "frame") and v.shape == (2, 2, 3)
    np.testing.assert_array_equal(v.values[0, 0], [1, 2, 3])
    np.testing.assert_array_equal(v.values[1, 0], [4, 5, np.nan])      # padded
    assert np.isnan(v.values[0, 1]).all() and np.isnan(v.values[1, 1]).all()   # not run
    # the time coordinate differs between the points: it gets the sweep's dimensions
    np.testing.assert_array_equal(out["time"].values[1, 0], [0.0, 0.2, np.nan])
    s = _stack([(1, xr.DataArray("granite")), (3, xr.DataArray("basalt"))], n=4,
               shape=(4,), dims=("point",))[None]
    assert s.values.tolist() == ["", "granite", "", "basalt"]


def test_summary_figure_lines_per_combination(tmp_path):
    from ballast.sweep.gather import _coords
    path = _write(str(tmp_path), """seeds = [1, 2]
[[parameters]]
path = "materials.stone.friction"
values = [0.1, 0.2, 0.3]

[[parameters]]
path = "materials.stone.restitution"
values = [0.5, 0.9]

[[parameters]]
path = "scene.contact_law"
values = ["linear", "hertz"]
""")
    sw = read_sweep(path, allow_code=True)
    ds = xr.Dataset(coords=_coords(sw))
    ds["y"] = ds["friction"] * ds["restitution"] + ds["seed"] + 0 * (ds["contact_law"] == "x")
    ds["status"] = xr.full_like(ds["y"], 0).astype(str).where(False, "ok")
    fig = summary_figure(ds, sw)
    assert len(fig.axes) == 3
    fr, re_, law = fig.axes
    # friction: 2 x 2 = 4 combinations of the others -> 4 lines, each the mean over the seeds
    assert len(fr.lines) == 4
    y = fr.lines[0].get_ydata()
    np.testing.assert_allclose(y, [0.1 * 0.5 + 1.5, 0.2 * 0.5 + 1.5, 0.3 * 0.5 + 1.5])
    assert len(re_.lines) == 6                      # 3 x 2 combinations
    assert [t.get_text() for t in law.get_xticklabels()] == ["linear", "hertz"]
    import ballast.sweep.figure as figmod
    old, figmod.MAX_LINES = figmod.MAX_LINES, 3
    try:
        fig = summary_figure(ds, sw)                # too many combinations: their mean
        assert [len(ax.lines) for ax in fig.axes] == [1, 1, 1]
    finally:
        figmod.MAX_LINES = old
