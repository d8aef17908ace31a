"""Make the pictures of docs/display.md: one still (or short GIF) per display option.

    PYTHONPATH=. python docs/make_display_stills.py [--out docs/display] [--size 400x225]
        [--only 02-displacement.png 13-follow.gif ...]     # only these pictures

Data: the default example (examples/box_drop.toml, 288 stones rained into a box; run here
with `ballast run`, about 20 s), plus two small made-up runs written with the real run writer
(tests/render_runs.py): bonded agglomerates of which some broke (distinct blocks) and a flat
pile of spheres (2D data). Option 13 (non-stop) runs the example in a second process and
follows it with `ballast animate --follow` while it is written.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "tests"))


def ballast_cmd(*args):
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return [sys.executable, "-m", "ballast.cli", *args], env


def run_example(path, extra=()):
    cmd, env = ballast_cmd("run", os.path.join(ROOT, "examples", "box_drop.toml"), "-o", path,
                           "-q", *extra)
    subprocess.run(cmd, env=env, check=True)


def blocks_run(path):
    """12 agglomerates of 7 bonded spheres; in frame 1 six of them have broken in pieces."""
    from render_runs import write_run
    rng = np.random.default_rng(4)
    off = np.array([[0, 0, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1],
                    [0, 0, -1]]) * 0.018
    centres = np.array([[x, y, 0.05] for x in np.linspace(0.05, 0.35, 4)
                        for y in np.linspace(0.05, 0.25, 3)])
    P0 = np.concatenate([c + off for c in centres])
    agg = np.repeat(np.arange(len(centres)), 7)
    pairs = np.array([[7 * a, 7 * a + k] for a in range(len(centres)) for k in range(1, 7)])
    broken = np.zeros(len(pairs), bool)
    P1 = P0.copy()
    for a in range(0, len(centres), 2):           # every other agglomerate breaks
        ks = rng.choice(6, size=3, replace=False)
        for k in ks:
            b = 6 * a + k
            broken[b] = True
            s = pairs[b, 1]
            P1[s] += (P0[s] - P0[7 * a]) * 0.6 + [0, 0, -0.01]
    con = [dict(i=pairs[:, 0], j=pairs[:, 1], normal_force=np.zeros((len(pairs), 3)),
                bonded=np.ones(len(pairs), bool)),
           dict(i=pairs[~broken, 0], j=pairs[~broken, 1],
                normal_force=np.zeros(((~broken).sum(), 3)), bonded=np.ones((~broken).sum(),
                                                                           bool))]
    return write_run(path, np.stack([P0, P1]), radius=0.011, contacts=con,
                     agglomerate_of=agg)


def flat_run(path):
    """A 2D pile: 220 spheres with centres in the plane y = 0, speeds growing with height."""
    from render_runs import write_run
    rng = np.random.default_rng(2)
    pts = []
    for row in range(11):
        for col in range(20 - (row % 2)):
            pts.append([0.01 + 0.02 * col + 0.01 * (row % 2), 0.0, 0.01 + 0.0173 * row])
    P = np.array(pts) + rng.normal(scale=0.001, size=(len(pts), 3)) * [1, 0, 1]
    V = np.c_[np.zeros(len(P)), np.zeros(len(P)), -P[:, 2] * 5]
    walls = [dict(type="plane", point=(0, 0, 0), normal=(0, 0, 1), name="floor")]
    r = rng.uniform(0.007, 0.0099, len(P))
    return write_run(path, P, V, radius=r, walls=walls)


#: (file, option number, manual section, options, caption); "box", "blocks", "flat": data
STILLS = [
    ("01-background.png", 1, "3.2.1", "box", dict(background="#fff2a8"),
     "`background=\"#fff2a8\"`: a yellow background, as in the manual's figure 3.8 (b)"),
    ("02-speed.png", 2, "3.2.2", "box", dict(frame=12, color_by="speed"),
     "`color_by=\"speed\"` (default): blue slow to red fast, range from the run's min and max"),
    ("02-diameter.png", 2, "3.2.2", "box", dict(color_by="diameter"),
     "`color_by=\"diameter\"`: blue small to red large"),
    ("02-displacement.png", 2, "3.2.2", "box",
     dict(frame=20, color_by="displacement", displacement_from=8),
     "`color_by=\"displacement\", displacement_from=8`: how far each stone moved since frame 8"),
    ("03-constant.png", 3, "3.2.3", "box", dict(color_by="constant", color="yellowgreen"),
     "`color_by=\"constant\", color=\"yellowgreen\"`"),
    ("04-light-x.png", 4, "3.2.4", "box", dict(light="x", color_by="constant", color="white"),
     "`light=\"x\"`: the light on the x axis (the stones are lit from the right)"),
    ("04-light-z.png", 4, "3.2.4", "box", dict(light="z", color_by="constant", color="white"),
     "`light=\"z\"`: the light on the z axis (lit from above)"),
    ("05-blocks-before.png", 5, "3.2.5", "blocks", dict(frame=0, color_by="blocks"),
     "`color_by=\"blocks\"` before breakage: each agglomerate one colour"),
    ("05-blocks-after.png", 5, "3.2.5", "blocks", dict(frame=1, color_by="blocks"),
     "`color_by=\"blocks\"` after breakage: the pieces that broke off get their own colours"),
    ("06-chains-alone.png", 6, "3.2.6", "box", dict(chains="alone", walls=False),
     "`chains=\"alone\"`: contacts above the mean normal force, colour and width by force"),
    ("06-chains-particles.png", 6, "3.2.6", "box",
     dict(chains="with_particles", particle_opacity=0.25, color_by="constant",
          color="lightgrey", chain_width=0.5),
     "`chains=\"with_particles\", particle_opacity=0.25, chain_width=0.5`"),
    ("07-section.png", 7, "3.2.7", "box",
     dict(section_front=0.35, section_rear=0.65, camera="front", walls=False),
     "`section_front=0.35, section_rear=0.65, camera=\"front\"`: a slice of the bed along y"),
    ("08-boundary-hidden.png", 8, "3.2.8", "box", dict(walls=False),
     "`walls=False`: no boundary"),
    ("08-boundary-coloured.png", 8, "3.2.8", "box",
     dict(wall_color="steelblue", wall_opacity=0.6),
     "`wall_color=\"steelblue\", wall_opacity=0.6`"),
    ("10-picture-size.png", 10, "3.1", "box", dict(size=(240, 240)),
     "`size=(240, 240)`: width and height in pixels"),
    ("11-camera-top.png", 11, "1.5", "box", dict(camera="top", parallel=True),
     "`camera=\"top\", parallel=True`: seen from above, parallel projection"),
    ("11-camera-zoom.png", 11, "1.5", "box", dict(camera="front", zoom=2.0),
     "`camera=\"front\", zoom=2`: perspective, closer"),
    ("12-still-frame0.png", 12, "1.5", "box", dict(frame=0),
     "`ballast snapshot run.h5 --frame 0`: a still of any frame (here the first)"),
    ("14-2d.png", 14, "3.1", "flat", dict(),
     "2D data (all centres in the plane y = 0): seen along y with parallel projection"),
    ("15-statistics.png", 15, "1.5", "box", dict(stats=True, frame=20, size=(640, 360)),
     "`stats=True`: a table of summary statistics of the frame"),
]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "display"))
    ap.add_argument("--size", default="400x225")
    ap.add_argument("--only", nargs="+", metavar="NAME", help="make only these pictures")
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.size.split("x"))
    os.makedirs(args.out, exist_ok=True)
    from analysis.render import animate, snapshot
    def wanted(name):
        return not args.only or name in args.only

    with tempfile.TemporaryDirectory() as d:
        data = {"box": os.path.join(d, "box.h5"), "blocks": blocks_run(os.path.join(d, "b.h5")),
                "flat": flat_run(os.path.join(d, "f.h5"))}
        if any(wanted(s[0]) for s in STILLS) or wanted("09-playback.gif"):
            run_example(data["box"])
        for name, num, sec, src, opts, caption in STILLS:
            if not wanted(name):
                continue
            opts = dict(opts)
            opts.setdefault("size", (w, h))
            opts.setdefault("zoom", 1.25 if src == "box" else 1.2)
            snapshot(data[src], os.path.join(args.out, name), **opts)
            print(f"option {num:2d} ({sec}): {name}")
        # 9: playback speed, a short GIF
        if wanted("09-playback.gif"):
            animate(data["box"], os.path.join(args.out, "09-playback.gif"), size=(240, 136),
                    fps=8, stride=4, zoom=1.25, progress=False)
            print("option  9 (3.2.9): 09-playback.gif")
        if not wanted("13-follow.gif"):
            return
        # 13: non-stop, follow a run while a second process writes it
        live = os.path.join(d, "live.h5")
        cmd, env = ballast_cmd("run", os.path.join(ROOT, "examples", "box_drop.toml"), "-o",
                               live, "-q", "--time", "0.3", "--every", "4000")
        writer = subprocess.Popen(cmd, env=env)
        # started at once: the reader waits while the writer creates the file
        info = animate(live, os.path.join(args.out, "13-follow.gif"), size=(240, 136),
                       fps=8, follow=True, poll=0.2, idle_timeout=120, zoom=1.25,
                       progress=False)
        writer.wait()
        print(f"option 13 (1.5): 13-follow.gif ({info.n_frames} frames drawn while written)")


if __name__ == "__main__":
    main()
