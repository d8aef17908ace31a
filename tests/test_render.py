"""Off-screen display options (analysis.render): each option changes the picture as it should.

Pictures are small (at most 200x150) and the scenes a few spheres, drawn with parallel
projection from a preset camera, so where each sphere lands is known. Colour checks use the
pixel at a sphere's projected centre with ``light="camera"``: the impostor shader gives the
facing point the full colour (shade = ambient + diffuse * cos 0 = 1), so the tolerance is
what 8-bit rounding and the centre pixel's offset of at most half a pixel from the exact
centre can move it: 4 levels of 255.

Rendering is probed in a subprocess first (a missing GL library would kill pytest); without
it these tests are skipped with the reason, unless BALLAST_REQUIRE_RENDER=1 (CI) turns the
skip into a failure.
"""
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from render_runs import write_run

from analysis.render import DisplayOptions, RunData, animate, headless, snapshot
from analysis.render.draw import FrameRenderer, map_colors

TOL = 4   # 8-bit levels, see the module docstring


@pytest.fixture(scope="module", autouse=True)
def rendering():
    ok, detail = headless.probe()
    if not ok:
        if os.environ.get("BALLAST_REQUIRE_RENDER") == "1":
            pytest.fail(f"off-screen rendering unavailable: {detail}")
        pytest.skip(f"off-screen rendering unavailable: {detail}")


def _row(x):
    return np.array([[x, 0.5, 0.5] for x in x])


def _px(r, point):
    """Pixel (row, col) of world ``point`` in the renderer's picture."""
    ren = r.pl.renderer
    ren.SetWorldPoint(*point, 1.0)
    ren.WorldToDisplay()
    x, y, _ = ren.GetDisplayPoint()
    h = r.o.size[1]
    return int(round(h - 1 - y)), int(round(x))


def _draw(path, frame=0, **opts):
    opts.setdefault("size", (200, 150))
    opts.setdefault("labels", False)
    opts.setdefault("colorbar", False)
    opts.setdefault("light", "camera")
    run = RunData(path)
    r = FrameRenderer(run, DisplayOptions(**opts), n_frames=run.n_frames())
    img = r.draw(run.frame(frame))
    return r, img, run


def _close(r, run):
    r.close()
    run.close()


@pytest.fixture(scope="module")
def three(tmp_path_factory):
    """Three spheres on a line along x at y = z = 0.5, speeds 0, 1, 2 m/s, radii 0.1 .. 0.14."""
    p = tmp_path_factory.mktemp("render") / "three.h5"
    P = _row([0.1, 0.5, 0.9])
    V = np.array([[0, 0, 0], [1.0, 0, 0], [0, 2.0, 0]])
    return write_run(str(p), P, V, radius=[0.1, 0.12, 0.14])


def test_background_colour_at_corner(three):
    for name, rgb in (("yellow", (255, 255, 0)), ("#3366cc", (0x33, 0x66, 0xCC))):
        img = snapshot(three, background=name, size=(120, 90), labels=False, colorbar=False)
        assert img.shape == (90, 120, 3)
        for corner in (img[0, 0], img[-1, -1], img[0, -1]):
            assert np.abs(corner.astype(int) - rgb).max() <= 1


def test_colour_by_speed_ends_and_middle(three):
    r, img, run = _draw(three, camera="front", parallel=True, cmap="jet")
    want = map_colors([0.0, 1.0, 2.0], "jet", 0.0, 2.0)
    for k in range(3):
        got = img[_px(r, run.frame(0).position[k])].astype(int)
        assert np.abs(got - want[k]).max() <= TOL, (k, got, want[k])
    # jet's ends: dark blue for the slowest, dark red for the fastest
    assert want[0][2] > 120 and want[0][:2].max() == 0
    assert want[2][0] > 120 and want[2][1:].max() == 0
    _close(r, run)


def test_colour_by_diameter_and_constant(three):
    # the defaults: viridis between the 2nd and 98th percentile of the diameters
    # (numpy's linear interpolation: 0.2016 and 0.2784 m), the ends just outside clamped
    r, img, run = _draw(three, camera="front", parallel=True, color_by="diameter")
    assert r.o.cmap == "viridis"
    want = map_colors([0.2, 0.24, 0.28], "viridis", 0.2016, 0.2784)
    pos = run.frame(0).position
    for k in range(3):
        assert np.abs(img[_px(r, pos[k])].astype(int) - want[k]).max() <= TOL
    _close(r, run)
    r, img, run = _draw(three, camera="front", parallel=True, color_by="constant",
                        color="#33cc66")
    for k in range(3):
        assert np.abs(img[_px(r, pos[k])].astype(int) - (0x33, 0xCC, 0x66)).max() <= TOL
    _close(r, run)


def test_light_on_x_axis_lights_the_x_side(three):
    # a point of the middle sphere at 60 % of its radius towards +x (normal (0.6, 0, 0.8)
    # in view coordinates for the front camera) and the mirror point towards -x
    side = {}
    for light in ("x", "-x"):
        r, img, run = _draw(three, camera="front", parallel=True, color_by="constant",
                            color="white", light=light, size=(400, 300))
        c = run.frame(0).position[1]
        plus = img[_px(r, c + [0.6 * 0.12, 0, 0])].astype(float).mean()
        minus = img[_px(r, c - [0.6 * 0.12, 0, 0])].astype(float).mean()
        side[light] = (plus, minus)
        _close(r, run)
    amb = 0.22
    lit, dark = 255 * (amb + (1 - amb) * 0.6), 255 * amb
    # the sampled pixel is within half a pixel of the 60 % point; the sphere's radius is about
    # 22 px, so the cosine there is 0.6 +- 0.023, about 5 levels, plus 2 levels of rounding
    # and of where the impostor's pixel centres fall
    assert abs(side["x"][0] - lit) < 8 and abs(side["x"][1] - dark) < 8
    assert abs(side["-x"][1] - lit) < 8 and abs(side["-x"][0] - dark) < 8


def test_section_hides_front_and_rear(tmp_path):
    # spheres at y = 0, 0.5, 1 and x = 0, 0.5, 1: front camera sees each separately
    P = np.array([[0.0, 0.0, 0.5], [0.5, 0.5, 0.5], [1.0, 1.0, 0.5]])
    path = write_run(str(tmp_path / "sec.h5"), P, radius=0.1)
    bg = np.array([255, 255, 255])
    for front, rear, shown in ((0.0, 1.0, [1, 1, 1]), (0.25, 1.0, [0, 1, 1]),
                               (0.0, 0.75, [1, 1, 0]), (0.25, 0.75, [0, 1, 0])):
        r, img, run = _draw(path, camera="front", parallel=True, color_by="constant",
                            color="red", section_front=front, section_rear=rear)
        for k in range(3):
            drawn = np.abs(img[_px(r, P[k])].astype(int) - bg).max() > 50
            assert drawn == bool(shown[k]), (front, rear, k)
        _close(r, run)


def test_wall_opacity_blends_pixels_behind_it(tmp_path):
    """With ``wall_style="surface"`` (the default cuts this wall away, see
    `test_cutaway_draws_near_walls_as_outlines`)."""
    P = np.array([[0.5, 0.5, 0.5]])
    lid = dict(type="mesh", name="screen", vertices=[[0, 0.1, 0], [1, 0.1, 0], [1, 0.1, 1],
                                                     [0, 0.1, 1]],
               triangles=[[0, 1, 2], [0, 2, 3]])
    path = write_run(str(tmp_path / "wall.h5"), P, radius=0.2, walls=[lid])
    vals = {}
    for walls, a in ((False, 0.0), (True, 0.0), (True, 0.5), (True, 1.0)):
        r, img, run = _draw(path, camera="front", parallel=True, color_by="constant",
                            color="red", walls=walls, wall_opacity=a, wall_color="blue",
                            wall_style="surface")
        vals[(walls, a)] = img[_px(r, P[0])].astype(float)
        _close(r, run)
    sphere, wall = vals[(False, 0.0)], vals[(True, 1.0)]
    assert np.abs(vals[(True, 0.0)] - sphere).max() <= 2          # invisible wall
    assert wall[2] > wall[0] + 50                                  # the blue wall hides it
    # alpha blending: half the wall's colour plus half the sphere's, within 4 levels
    assert np.abs(vals[(True, 0.5)] - 0.5 * (sphere + wall)).max() <= TOL
    r, img, run = _draw(path, walls=True, wall_opacity=1.0, wall_color="blue",
                        wall_style="surface", camera="back", parallel=True,
                        color_by="constant", color="red")      # from behind: sphere in front
    assert img[_px(r, P[0])][0] > 200
    _close(r, run)


def _contacts(forces):
    return {"i": np.array([0, 2]), "j": np.array([1, 3]),
            "normal_force": np.array([[0, 0, forces[0]], [0, 0, forces[1]]])}


def test_force_chains_only_where_contacts_carry_force(tmp_path):
    P = np.array([[0.0, 0.5, 0.0], [0.4, 0.5, 0.0], [0.0, 0.5, 1.0], [0.4, 0.5, 1.0]])
    path = write_run(str(tmp_path / "chain.h5"), P, radius=0.1,
                     contacts=[_contacts([10.0, 100.0])])
    bg = np.array([255, 255, 255])
    r, img, run = _draw(path, camera="front", parallel=True, chains="alone",
                        chain_threshold=50.0, chain_width=0.5, chain_cmap="jet")
    weak = img[_px(r, 0.5 * (P[0] + P[1]))].astype(int)
    strong = img[_px(r, 0.5 * (P[2] + P[3]))].astype(int)
    assert np.abs(weak - bg).max() <= 2          # 10 N < threshold: no chain
    assert strong[0] > 100 and strong[2] < 60    # 100 N, the top of the range: red end
    assert r.o.cmap != r.o.chain_cmap == "jet"
    assert r.chain_count == 1
    # the spheres themselves are not drawn with chains="alone"
    assert np.abs(img[_px(r, P[0])].astype(int) - bg).max() <= 2
    _close(r, run)
    # default threshold: the mean (55 N) keeps the 100 N contact only; with particles
    r, img, run = _draw(path, camera="front", parallel=True, chains="with_particles",
                        particle_opacity=0.3, color_by="constant", color="white")
    assert r.chain_count == 1 and abs(r.chain_threshold_used - 55.0) < 1e-9
    _close(r, run)


def test_distinct_blocks_after_a_bond_breaks(tmp_path):
    # two agglomerates (0-1 and 2-3) bonded; in frame 1 the bond 2-3 is broken
    P = np.array([[0.0, 0.5, 0.5], [0.3, 0.5, 0.5], [0.7, 0.5, 0.5], [1.0, 0.5, 0.5]])
    con = [dict(i=[0, 2], j=[1, 3], normal_force=np.zeros((2, 3)), bonded=[True, True]),
           dict(i=[0], j=[1], normal_force=np.zeros((1, 3)), bonded=[True])]
    path = write_run(str(tmp_path / "blocks.h5"), np.stack([P, P]), radius=0.12,
                     contacts=con, agglomerate_of=[0, 0, 1, 1])
    cols = []
    for k in (0, 1):
        r, img, run = _draw(path, frame=k, camera="front", parallel=True, color_by="blocks")
        cols.append([img[_px(r, p)].astype(int) for p in P])
        _close(r, run)

    def same(a, b):
        return np.abs(a - b).max() <= TOL
    c0, c1 = cols
    assert same(c0[0], c0[1]) and same(c0[2], c0[3]) and not same(c0[1], c0[2])
    assert same(c1[0], c1[1]) and not same(c1[2], c1[3])
    assert same(c1[0], c0[0]) and same(c1[2], c0[2])   # the piece with the lowest index


def test_clump_members_drawn_and_coloured_as_one_block(tmp_path):
    # one two-sphere clump, rotated by 90 degrees about y between the frames
    P0 = np.array([[0.3, 0.5, 0.5], [0.7, 0.5, 0.5], [1.5, 0.5, 0.5]])
    P1 = np.array([[0.5, 0.5, 0.3], [0.5, 0.5, 0.7], [1.5, 0.5, 0.5]])
    q = np.array([[[1.0, 0, 0, 0]], [[np.cos(np.pi / 4), 0, np.sin(np.pi / 4), 0]]])
    path = write_run(str(tmp_path / "clump.h5"), np.stack([P0, P1]), radius=0.2,
                     body_of=[0, 0, -1], orientation=q)
    for k, P in ((0, P0), (1, P1)):
        r, img, run = _draw(path, frame=k, camera="front", parallel=True, color_by="blocks")
        c = [img[_px(r, p)].astype(int) for p in P]
        assert np.abs(c[0] - c[1]).max() <= TOL and np.abs(c[0] - c[2]).max() > 30
        _close(r, run)


def test_picture_size_zoom_and_projection(tmp_path):
    # equal spheres at different depths: same size in parallel projection, not in perspective
    from scipy import ndimage
    P = np.array([[0.0, 0.0, 0.5], [1.0, 2.0, 0.6]])     # not flat: 3D data
    path = write_run(str(tmp_path / "proj.h5"), P, radius=0.15)

    def areas(**kw):
        r, img, run = _draw(path, camera="front", color_by="constant", color="black",
                            size=(240, 160), **kw)
        lab, _ = ndimage.label(img.max(axis=2) < 128)
        out = [int(np.count_nonzero(lab == lab[_px(r, p)])) for p in P]
        dist = [np.linalg.norm(np.asarray(r.pl.camera.position) - p) for p in P]
        _close(r, run)
        return img.shape, out, dist
    shape, (a, b), _ = areas(parallel=True)
    assert shape == (160, 240, 3)
    # parallel: depth does not change the size; a disc of ~9 px radius has a rim of ~57
    # pixels, so rasterisation moves the area by a few per cent: 10 % allowed
    assert abs(a / b - 1.0) < 0.10
    _, (pa, pb), (da, db) = areas(parallel=False)
    # perspective: the picture size goes as 1/distance, the area as its square
    assert abs((pa / pb) / (db / da) ** 2 - 1.0) < 0.15
    _, (za, zb), _ = areas(parallel=True, zoom=2.0)
    assert abs(za / a - 4.0) < 0.4              # zoom 2: twice the diameter, 4 x the area


def test_two_d_data_viewed_along_the_flat_axis(tmp_path):
    P = np.array([[0.0, 0.3, 0.0], [1.0, 0.3, 0.0], [0.5, 0.3, 0.8]])   # all at y = 0.3
    path = write_run(str(tmp_path / "flat.h5"), P, radius=0.1)
    r, img, run = _draw(path, color_by="constant", color="black")
    assert r.axis2d == 1 and r.pl.camera.parallel_projection
    rows_cols = [_px(r, p) for p in P]
    # seen along y: the two spheres at z = 0 on one picture row, x order kept
    assert rows_cols[0][0] == rows_cols[1][0] and rows_cols[0][1] < rows_cols[1][1]
    assert rows_cols[2][0] < rows_cols[0][0]
    for rc in rows_cols:
        assert img[rc].max() < 60
    _close(r, run)


def test_statistics_overlay(three):
    r, img, run = _draw(three, stats=True)
    s = r.last_stats
    assert s["spheres"] == 3 and s["spheres shown"] == 3
    assert abs(s["speed max [m/s]"] - 2.0) < 1e-12 and abs(s["speed mean [m/s]"] - 1.0) < 1e-12
    assert abs(s["diameter max [m]"] - 0.28) < 1e-12
    _close(r, run)
    plain = snapshot(three, size=(200, 150), labels=False, colorbar=False)
    with_stats = snapshot(three, size=(200, 150), labels=False, colorbar=False, stats=True)
    corner = (slice(100, 150), slice(0, 100))          # the table is in the lower left
    assert np.abs(plain[corner].astype(int) - with_stats[corner]).max() > 100


def _moving_run(path, n=5):
    P = np.stack([_row([0.1, 0.5, 0.9]) + [0, 0, 0.05 * k] for k in range(n)])
    V = np.stack([np.array([[0, 0, 0.1 * k], [0, 0, 1], [0, 0, 2]]) for k in range(n)])
    walls = [dict(type="plane", point=(0, 0, 0), normal=(0, 0, 1), name="floor")]
    return write_run(path, P, V, radius=0.1, walls=walls)


def test_animation_files_frame_count_size_fps(tmp_path):
    import imageio.v2 as iio
    path = _moving_run(str(tmp_path / "mov.h5"))
    info = animate(path, str(tmp_path / "a.mp4"), size=(160, 96), fps=7, stride=2,
                   progress=False)
    assert info.frames == [0, 2, 4]
    rd = iio.get_reader(str(tmp_path / "a.mp4"))
    frames = [f for f in rd]
    meta = rd.get_meta_data()
    rd.close()
    assert len(frames) == 3 and frames[0].shape == (96, 160, 3)
    assert abs(meta["fps"] - 7) < 1e-6
    info = animate(path, str(tmp_path / "a.gif"), size=(80, 60), fps=5, progress=False)
    from PIL import Image
    im = Image.open(str(tmp_path / "a.gif"))
    assert im.n_frames == 5 and im.size == (80, 60)
    # GIF stores the frame duration in hundredths of a second: 200 ms exactly for 5 fps
    assert im.info["duration"] == 200
    with pytest.raises(ValueError, match="even width and height"):
        animate(path, str(tmp_path / "odd.mp4"), size=(81, 60), progress=False)


def test_time_label_changes_between_frames(tmp_path):
    path = _moving_run(str(tmp_path / "lab.h5"), n=2)
    a = snapshot(path, frame=0, size=(200, 150), colorbar=False)
    b = snapshot(path, frame=1, size=(200, 150), colorbar=False)
    top = (slice(0, 20), slice(0, 120))
    assert np.abs(a[top].astype(int) - b[top]).max() > 100


def test_follow_renders_a_run_while_it_is_written(tmp_path):
    """A writer process appends 6 frames, one every 0.4 s; --follow draws all of them and
    finishes only after the writer closed the file."""
    run = str(tmp_path / "live.h5")
    ready = str(tmp_path / "started")
    code = textwrap.dedent(f"""
        import sys, time, numpy as np
        sys.path.insert(0, {os.path.dirname(__file__)!r})
        import ballast
        from render_runs import ScriptedSim
        P = np.stack([np.array([[0.1, 0.5, 0.5], [0.9, 0.5, 0.5]]) + [0, 0, 0.05 * k]
                      for k in range(6)])
        sim = ScriptedSim(P, np.zeros_like(P), np.array([0.1, 0.1]))
        w = ballast.RunWriter({run!r}, every=1, checkpoint_every=0)
        sim.add(w)
        open({ready!r}, "w").close()
        for k in range(5):
            time.sleep(0.4)
            sim.run(1)
        w.close()
    """)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    proc = subprocess.Popen([sys.executable, "-c", code], env=env)
    try:
        import time
        t0 = time.monotonic()
        while not os.path.exists(ready):
            assert proc.poll() is None, "writer died"
            assert time.monotonic() - t0 < 60
            time.sleep(0.05)
        info = animate(run, str(tmp_path / "live.gif"), size=(80, 60), follow=True, poll=0.1,
                       idle_timeout=60, progress=False)
        assert proc.wait(timeout=60) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
    assert info.frames == list(range(6))


def test_missing_gl_library_is_an_error_not_a_crash(tmp_path):
    """Force the OSMesa window: where libOSMesa is missing, VTK would segfault on the first
    render; the API must raise RenderingUnavailable instead (or render, where it exists)."""
    path = write_run(str(tmp_path / "one.h5"), np.array([[0.5, 0.5, 0.5]]), radius=0.1)
    code = ("from analysis.render import snapshot, RenderingUnavailable\n"
            "try:\n"
            f"    snapshot({path!r}, size=(32, 24))\n"
            "    print('RENDERED')\n"
            "except RenderingUnavailable as e:\n"
            "    print('UNAVAILABLE', e)\n")
    env = dict(os.environ, VTK_DEFAULT_OPENGL_WINDOW="vtkOSOpenGLRenderWindow",
               PYTHONPATH=os.pathsep.join(sys.path))
    env.pop("BALLAST_RENDER_PROBE", None)
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                       timeout=180)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "RENDERED" in p.stdout or ("UNAVAILABLE" in p.stdout and "apt-get install" in
                                      p.stdout and "vtkOSOpenGLRenderWindow" in p.stdout)


def test_bad_options_name_the_option(three):
    for kw, msg in ((dict(color_by="colour"), "color_by"), (dict(background="nocolour"),
                                                            "background"),
                    (dict(section_front=0.8, section_rear=0.2), "section_front"),
                    (dict(size=(0, 10)), "size"), (dict(particle_opacity=2), "particle_opacity"),
                    (dict(light="w"), "light")):
        with pytest.raises(ValueError, match=f"display option '{msg}'"):
            DisplayOptions(**kw)
    with pytest.raises(ValueError, match="unknown display option 'colour'"):
        snapshot(three, colour="red")
    with pytest.raises(IndexError, match="has 1 complete frames"):
        snapshot(three, frame=7)


def test_translucent_spheres_blend_with_what_is_behind(tmp_path):
    """Opacity a over a white background: the facing point of an impostor shows
    a*colour + (1-a)*white, and two overlapping layers (1-a)^2 of the white. Sphere meshes
    (``sphere_style="mesh"``) blend their front and back surfaces, so only the order is
    checked there: one layer lighter than two, both between the colour and the white."""
    P = np.array([[0.0, 0.5, 0.5], [0.0, 0.0, 0.5], [1.0, 0.5, 0.5]])   # 1 in front of 0
    path = write_run(str(tmp_path / "tr.h5"), P, radius=0.15)
    a = 0.3
    for style in ("impostor", "mesh"):
        r, img, run = _draw(path, camera="front", parallel=True, color_by="constant",
                            color="red", particle_opacity=a, sphere_style=style)
        one = img[_px(r, P[2])].astype(int)        # a single layer
        two = img[_px(r, P[1])].astype(int)        # two layers on one line of sight
        _close(r, run)
        if style == "impostor":
            assert abs(one[0] - 255) <= TOL and abs(one[1] - 255 * (1 - a)) <= TOL, one
            assert abs(two[1] - 255 * (1 - a) ** 2) <= TOL, two
        else:
            assert one[0] > 240 and 20 < two[1] < one[1] < 250, (one, two)


def test_command_line_snapshot_and_animate(tmp_path, capsys):
    from ballast.cli import main
    import imageio.v2 as iio
    path = _moving_run(str(tmp_path / "cli.h5"), n=4)
    png = str(tmp_path / "s.png")
    assert main(["snapshot", path, "-o", png, "--frame", "1", "--size", "96x64",
                 "--background", "red", "--no-labels", "--no-colorbar"]) == 0
    img = iio.imread(png)
    assert img.shape[:2] == (64, 96) and tuple(img[0, 0, :3]) == (255, 0, 0)
    gif = str(tmp_path / "a.gif")
    assert main(["animate", path, "-o", gif, "--size", "64x48", "--stride", "3", "-q",
                 "--fps", "4"]) == 0
    assert len(iio.mimread(gif)) == 2                   # frames 0 and 3
    assert main(["snapshot", path, "-o", png, "--frame", "9"]) == 2
    assert "out of range" in capsys.readouterr().err
    assert main(["snapshot", "--data-format", "3d"]) == 0
    assert "position(frame, sphere, xyz)" in capsys.readouterr().out


def test_load_cycle_label(tmp_path):
    from ballast.scene import Sinusoid
    P = np.stack([_row([0.1, 0.5, 0.9])] * 3)
    walls = [dict(type="plane", point=(0, 0, 0), normal=(0, 0, 1), name="floor",
                  motion=Sinusoid((0, 0, 0.001), 5.0))]
    path = write_run(str(tmp_path / "cyc.h5"), P, radius=0.1, walls=walls, dt=0.15)
    r, img, run = _draw(path, frame=2, labels=True)
    # t = 0.3 s at 5 Hz: 1.5 cycles done, in the second cycle
    assert r.freq == 5.0 and "load cycle 2, phase 0.50  (5 Hz)" in r.label_text(run.frame(2))
    _close(r, run)


def test_walls_move_with_wall_position(tmp_path):
    """A lid (mesh) at z = 1 hides a sphere below it (top at z = 0.95) when seen from above;
    lowered by 0.3 m (wall_position of frame 1) it is below the sphere, which shows."""
    P = np.stack([np.array([[0.5, 0.5, 0.3], [0.5, 0.5, 0.85]])] * 2)
    lid = dict(type="mesh", name="lid", vertices=[[0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]],
               triangles=[[0, 1, 2], [0, 2, 3]])
    off = np.array([[[0, 0, 0]], [[0, 0, -0.3]]])           # lid at z = 1, then z = 0.7
    path = write_run(str(tmp_path / "lid.h5"), P, radius=0.1, walls=[lid], wall_offsets=off)
    seen = []
    for k in (0, 1):
        r, img, run = _draw(path, frame=k, camera="top", parallel=True, color_by="constant",
                            color="red", wall_color="blue", wall_opacity=1.0,
                            wall_style="surface")
        assert np.allclose(run.frame(k).wall_position[0], [0.5, 0.5, 1.0 - 0.3 * k])
        seen.append(img[_px(r, P[0, 1] + [0, 0, 0.1])].astype(int))   # the sphere's top
        _close(r, run)
    assert seen[0][2] > 200 and seen[0][0] < 60       # frame 0: the blue lid on top
    assert seen[1][0] > 200 and seen[1][2] < 60       # frame 1: the red sphere above the lid


def test_follow_stops_when_the_writer_dies(tmp_path):
    """A writer killed (SIGKILL) after 3 frames leaves the file's 'open for write' flag set;
    following ends anyway (the writer's pid is gone) with the 3 flushed frames."""
    import signal
    import time
    run = str(tmp_path / "dead.h5")
    ready = str(tmp_path / "three")
    code = textwrap.dedent(f"""
        import sys, time, numpy as np
        sys.path.insert(0, {os.path.dirname(__file__)!r})
        import ballast
        from render_runs import ScriptedSim
        P = np.stack([np.array([[0.1, 0.5, 0.5], [0.9, 0.5, 0.5]])] * 10)
        sim = ScriptedSim(P, np.zeros_like(P), np.array([0.1, 0.1]))
        sim.add(ballast.RunWriter({run!r}, every=1, checkpoint_every=0))
        sim.run(2)
        open({ready!r}, "w").close()
        time.sleep(600)
    """)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    proc = subprocess.Popen([sys.executable, "-c", code], env=env)
    try:
        t0 = time.monotonic()
        while not os.path.exists(ready):
            assert proc.poll() is None and time.monotonic() - t0 < 60
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        info = animate(run, str(tmp_path / "dead.gif"), size=(64, 48), follow=True, poll=0.1,
                       idle_timeout=60, progress=False)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert info.frames == [0, 1, 2] and info.seconds < 50


# ------------------------------------------------------------ a movie that shows the test
@pytest.fixture(scope="module")
def cyclic(tmp_path_factory):
    """A small cyclic box test written as `ballast demo` writes its run (58 spheres, seating
    then 2 load cycles at 10 Hz; about 5 s to build the bed and 5 s to run on one core)."""
    from ballast.scenes import cyclic_box as cb
    from ballast.scenes.regions import Box
    from ballast.scenes.specimen import generate
    mat = dict(density=2700.0, normal_stiffness=1e6, restitution=0.4, friction=0.6,
               rolling_friction=0.2)
    wall = dict(density=7800.0, normal_stiffness=1e6, restitution=0.4, friction=0.4)
    bed = generate(Box((0, 0, 0), (0.2, 0.15, 0.4)), mat, wall, bed_depth=0.1, cc=0.3, seed=2)
    box = cb.build(bed, mat, wall, cb.SinusoidLoad(mean=1500.0, amplitude=1000.0,
                                                   frequency=10.0), cycles=2, seed=1)
    path = str(tmp_path_factory.mktemp("cyclic") / "box.h5")
    box.run(path)
    return path


def test_cyclic_run_frames_evenly_spaced_ten_per_cycle(cyclic):
    import h5py
    import json
    with h5py.File(cyclic, "r") as f:
        t, step = f["time"][...], f["step"][...]
        every, dt = int(f.attrs["frame_every"][0]), float(f.attrs["dt"][0])
        info = json.loads(f.attrs["cyclic_test"])
    # one frame interval from the first frame (seating included) to the last, which may be
    # shorter (the test ends at t0 + cycles / f, on a history sample)
    d = np.diff(step)
    assert np.all(d[:-1] == every) and 0 < d[-1] <= every
    np.testing.assert_allclose(np.diff(t)[:-1], every * dt, rtol=1e-9)
    f, t0 = info["frequency"], info["t0"]
    # there is a seating phase, and it has frames too (it takes 0.034 s on this bed at the
    # derived servo's seating speed, 0.06 s under the old 0.1 m/s cap: 3 frames of 0.01 s)
    assert np.count_nonzero(t < t0) >= 2, (t0, t[:5])
    for c in range(info["cycles"]):
        inside = (t >= t0 + c / f) & (t < t0 + (c + 1) / f)
        assert inside.sum() >= 10, (c, inside.sum())


def test_movie_range_is_2nd_to_98th_percentile_of_the_run(cyclic, tmp_path):
    import h5py
    with h5py.File(cyclic, "r") as f:
        speeds = np.linalg.norm(f["velocity"][...], axis=2)
    # over every sphere in every frame drawn (stride 6: frames 0, 6, 12 ...)
    want = np.percentile(speeds[::6].ravel(), [2, 98])
    info = animate(cyclic, str(tmp_path / "m.gif"), size=(160, 96), progress=False, stride=6)
    assert info.frames == list(range(0, len(speeds), 6))
    np.testing.assert_allclose(info.color_range, want, rtol=1e-12)
    assert info.colorbar_title == ("particle speed [m/s];  colours: 2nd-98th percentile of "
                                   "the run")
    # a still: the frame's own percentiles, so stated
    with RunData(cyclic) as rd:
        r = FrameRenderer(rd, DisplayOptions(size=(160, 96)), n_frames=rd.n_frames())
        fr = rd.frame(5)
        _, rng = r.sphere_colors(fr)
        np.testing.assert_allclose(rng, np.percentile(speeds[5], [2, 98]), rtol=1e-12)
        r.draw(fr)
        assert r.sphere_bar.GetTitle().endswith("2nd-98th percentile of the frame")
        r.close()
    n = len(info.frames)
    assert f"{n} frames at 10 fps = {n / 10:.1f} s of video" in info.describe()


def test_label_shows_seating_then_cycle_and_phase(cyclic):
    import json
    with RunData(cyclic) as rd:
        info = rd.cyclic_test()
        t0, f = info["t0"], info["frequency"]
        r = FrameRenderer(rd, DisplayOptions(size=(160, 96)), n_frames=rd.n_frames())
        t = rd.times()
        k0 = int(np.flatnonzero(t < t0)[-1])
        k1 = int(np.flatnonzero(t > t0 + 1.0 / f)[0])     # in the second cycle
        assert "seating" in r.label_text(rd.frame(k0))
        phase = (t[k1] - t0) * f - 1.0
        assert f"load cycle 2 of 2, phase {phase:.2f}  (10 Hz)" in r.label_text(rd.frame(k1))
        r.close()
    assert json.dumps(info)         # the label's source: the run's cyclic_test attribute


def test_cutaway_draws_near_walls_as_outlines(tmp_path):
    """A plane between the front camera and the sphere (y = 0.2) is an outline by default, so
    the sphere shows; the plane behind it (y = 0.8) stays a surface. As surfaces (the old
    style) the front plane hides the sphere."""
    P = np.array([[0.5, 0.5, 0.5]])
    walls = [dict(type="plane", point=(0, 0.2, 0), normal=(0, 1, 0), name="front"),
             dict(type="plane", point=(0, 0.8, 0), normal=(0, -1, 0), name="back")]
    path = write_run(str(tmp_path / "cut.h5"), P, radius=0.1, walls=walls)
    for style, front_hides in (("cutaway", False), ("surface", True)):
        r, img, run = _draw(path, camera="front", parallel=True, color_by="constant",
                            color="red", wall_color="blue", wall_style=style)
        assert [r.near_wall(w) for w in run.walls] == [True, False]
        centre = img[_px(r, P[0])].astype(int)
        beside = img[_px(r, P[0] - [0.3, 0, 0])].astype(int)     # no sphere: the back wall
        if front_hides:
            assert centre[2] > 200 and centre[0] < 60
        else:
            assert centre[0] > 200 and centre[2] < 60
        assert beside[2] > 200 and beside[0] < 60
        _close(r, run)


def test_cutaway_of_meshes_open_by_triangle_closed_whole(tmp_path):
    """An open mesh (a screen of two triangles in front of the sphere) is cut away triangle by
    triangle; a closed one (a cube, as the sleeper is a closed box, also in front of
    the bed but beside the sphere) is drawn whole, its front face too."""
    P = np.array([[0.5, 0.5, 0.5]])
    screen = dict(type="mesh", name="screen", vertices=[[0, 0.1, 0], [1, 0.1, 0], [1, 0.1, 1],
                                                        [0, 0.1, 1]],
                  triangles=[[0, 1, 2], [0, 2, 3]])
    c = np.array([[x, y, z] for z in (0.3, 0.7) for y in (0.15, 0.25) for x in (0.65, 0.95)])
    cube = dict(type="mesh", name="cube", vertices=c[[0, 1, 3, 2, 4, 5, 7, 6]],
                triangles=[[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                           [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])
    path = write_run(str(tmp_path / "meshes.h5"), P, radius=0.1, walls=[screen, cube])
    r, img, run = _draw(path, camera="front", parallel=True, color_by="constant",
                        color="red", wall_color="blue")
    assert list(r.near_faces(run.walls[0])) == [True, True]
    assert not r.near_faces(run.walls[1]).any()
    # off the diagonal drawn as a line, the sphere shows through the cut-away screen
    seen = img[_px(r, P[0] + [0.05, 0, -0.05])].astype(int)   # red, shaded: not the wall
    assert seen[0] > 150 and seen[2] < 60, seen
    cube_px = img[_px(r, [0.8, 0.15, 0.5])].astype(int)       # the cube's front face: shown
    assert cube_px[2] > cube_px[0] + 50
    _close(r, run)


def test_follow_waits_for_a_file_its_writer_holds(tmp_path):
    """``animate --follow`` started while another process holds the file open for writing
    (HDF5's lock: "unable to lock file", the failure of docs/make_display_stills.py) waits
    for it (`analysis.render.runread.open_when_ready`) and then draws every frame."""
    from test_render_follow_open import _frames, _hold_locked
    live = _frames(tmp_path / "live.h5")
    proc = _hold_locked(live, tmp_path / "ready")
    try:
        info = animate(live, str(tmp_path / "follow.gif"), size=(64, 48), follow=True,
                       poll=0.05, idle_timeout=60, progress=False)
        assert proc.wait(timeout=60) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
    assert info.frames == [0, 1, 2]      # the file closed: every frame drawn, then done
