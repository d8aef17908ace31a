"""``ballast animate`` and ``ballast snapshot``: the display options on the command line.

    ballast snapshot run.h5 -o still.png --frame K [display options]
    ballast animate run.h5 -o movie.mp4 [--follow] [display options]
    ballast snapshot --data-format 3d                 what the renderer reads (2d or 3d)

Every `DisplayOptions` field is an option (``--color-by``, ``--section-front`` ...); ``ballast
animate --help`` lists them with the number of the option in docs/display.md (whose table
gives the section of the BallastDEM 1.0 manual each comes from).
"""
from __future__ import annotations

import os
import sys

from .options import AXES, CAMERAS, CHAINS, COLOR_BY, LIGHTS, OPTIONS, SPHERE_STYLES, WALL_STYLES


def _triple(text):
    parts = text.replace(",", " ").split()
    if len(parts) != 3:
        raise ValueError(f"expected 3 numbers 'x,y,z', got {text!r}")
    return tuple(float(p) for p in parts)


def _size(text):
    t = text.lower().replace("x", " ").replace(",", " ").split()
    if len(t) != 2:
        raise ValueError(f"expected WIDTHxHEIGHT, got {text!r}")
    return (int(t[0]), int(t[1]))


def _range(text):
    if text in ("run", "frame"):
        return text
    t = text.replace(",", " ").split()
    if len(t) != 2:
        raise ValueError(f"expected 'run', 'frame' or LOW,HIGH, got {text!r}")
    return (float(t[0]), float(t[1]))


def _pair(text):
    t = text.replace(",", " ").split()
    if len(t) != 2:
        raise ValueError(f"expected LOW,HIGH, got {text!r}")
    return (float(t[0]), float(t[1]))


def _dimension(text):
    return text if text == "auto" else int(text)


def _add_display_options(p, animation):
    sec = {f: o for o in OPTIONS for f in o.fields}

    def h(field, text):
        o = sec.get(field)
        # the repo's guide, not the 1.0 manual (which is not in the repo): its table maps
        # each option to its manual section
        return f"{text} [docs/display.md option {o.number}]" if o else text

    g = p.add_argument_group("display options (BallastDEM 1.0 viewer, docs/display.md)")
    g.add_argument("--background", help=h("background", "background colour (default white)"))
    g.add_argument("--color-by", choices=COLOR_BY,
                   help=h("color_by", "colour spheres by speed (default), diameter, "
                          "displacement (since --displacement-from), one constant colour, or "
                          "distinct blocks (fragments)"))
    g.add_argument("--displacement-from", type=int, metavar="K",
                   help=h("displacement_from", "reference frame of --color-by displacement "
                          "and of the --stats displacement row (default 0; negative from the "
                          "end)"))
    g.add_argument("--cmap", help=h("cmap", "colour map of the spheres (default viridis)"))
    g.add_argument("--color-range", type=_range, metavar="run|frame|LOW,HIGH",
                   help=h("color_range", "colour range: over the run, per frame, or fixed"))
    g.add_argument("--color-percentiles", type=_pair, metavar="LOW,HIGH",
                   help=h("color_percentiles", "percentiles spanning the colour map (default "
                          "2,98; 0,100 for min-max)"))
    g.add_argument("--no-colorbar", dest="colorbar", action="store_false", default=None,
                   help=h("colorbar", "no colour bar"))
    g.add_argument("--color", help=h("color", "colour for --color-by constant (default gold)"))
    g.add_argument("--light", choices=LIGHTS,
                   help=h("light", "light kit (default), head light, or on an axis"))
    g.add_argument("--chains", choices=CHAINS,
                   help=h("chains", "force chains: off, with_particles, alone"))
    g.add_argument("--chain-threshold", type=float, metavar="N",
                   help=h("chain_threshold", "chain contacts carry more than this normal force "
                          "[N] (default: the frame's mean)"))
    g.add_argument("--chain-cmap",
                   help=h("chain_cmap", "colour map of the force chains (default cividis)"))
    g.add_argument("--chain-width", type=float,
                   help=h("chain_width", "radius of the strongest chain / mean sphere radius"))
    g.add_argument("--particle-opacity", type=float,
                   help=h("particle_opacity", "sphere opacity in [0, 1] (below 1: translucent)"))
    g.add_argument("--section-axis", choices=AXES, help=h("section_axis", "depth axis"))
    g.add_argument("--section-front", type=float,
                   help=h("section_front", "hide spheres in front of this fraction [0, 1]"))
    g.add_argument("--section-rear", type=float,
                   help=h("section_rear", "hide spheres behind this fraction [0, 1]"))
    g.add_argument("--no-walls", dest="walls", action="store_false", default=None,
                   help=h("walls", "do not draw walls"))
    g.add_argument("--wall-style", choices=WALL_STYLES,
                   help=h("wall_style", "cutaway (default: walls in front of the bed as "
                          "outlines), edges (all outlines) or surface"))
    g.add_argument("--wall-color", help=h("wall_color", "wall colour"))
    g.add_argument("--wall-opacity", type=float, help=h("wall_opacity", "wall opacity [0, 1]"))
    g.add_argument("--size", type=_size, metavar="WxH",
                   help=h("size", "picture size in pixels (default 1280x720)"))
    g.add_argument("--camera", choices=CAMERAS, help=h("camera", "camera preset (default iso)"))
    g.add_argument("--camera-position", type=_triple, metavar="X,Y,Z",
                   help=h("camera_position", "camera position [m]"))
    g.add_argument("--focal-point", type=_triple, metavar="X,Y,Z",
                   help=h("focal_point", "focal point [m]"))
    g.add_argument("--view-up", type=_triple, metavar="X,Y,Z", help=h("view_up", "up vector"))
    g.add_argument("--zoom", type=float, help=h("zoom", "zoom factor (> 1 closer)"))
    g.add_argument("--parallel", action="store_true", default=None,
                   help=h("parallel", "parallel projection (default perspective)"))
    g.add_argument("--dimension", type=_dimension, choices=("auto", 2, 3),
                   help=h("dimension", "2D or 3D data (default auto)"))
    g.add_argument("--stats", action="store_true", default=None,
                   help=h("stats", "overlay a table of summary statistics"))
    g.add_argument("--sphere-style", choices=SPHERE_STYLES,
                   help="impostor (default, fast) or mesh (real sphere geometry)")
    g.add_argument("--sphere-resolution", type=int,
                   help="segments around a sphere for --sphere-style mesh (default 8)")
    g.add_argument("--no-labels", dest="labels", action="store_false", default=None,
                   help="no time / cycle label")
    g.add_argument("--cycle-frequency", type=float, metavar="HZ",
                   help="load frequency for the cycle label (default: from the scene)")
    if animation:
        g.add_argument("--fps", type=float, help=h("fps", "frames per second (default 10)"))
        g.add_argument("--stride", type=int, help=h("stride", "draw every STRIDE-th frame"))
        g.add_argument("--follow", action="store_true", default=None,
                       help=h("follow", "draw the run while it is written (waiting for the "
                              "file while its writer creates it); finish when the writer "
                              "closes the file"))
        g.add_argument("--idle-timeout", type=float, metavar="S", dest="idle_timeout",
                       help="with --follow: wait at most S seconds for the file to open, and "
                            "stop after S seconds without a new frame")


_FIELDS = ("background", "color_by", "displacement_from", "cmap", "color_range",
           "color_percentiles", "colorbar", "color", "light", "chains", "chain_threshold",
           "chain_cmap", "wall_style", "chain_width", "particle_opacity", "section_axis",
           "section_front", "section_rear", "walls", "wall_color", "wall_opacity", "size",
           "camera", "camera_position", "focal_point", "view_up", "zoom", "parallel",
           "dimension", "stats", "labels", "cycle_frequency", "fps", "stride", "follow",
           "sphere_style", "sphere_resolution")


def _options(args):
    return {k: getattr(args, k) for k in _FIELDS if getattr(args, k, None) is not None}


def _run(fn):
    from .headless import RenderingUnavailable
    from .runread import RunReadError
    try:
        return fn()
    except (RenderingUnavailable, RunReadError, ValueError, IndexError) as exc:
        print(f"ballast: {exc}", file=sys.stderr)
        return 2


def cmd_snapshot(args):
    if args.data_format:
        from .runread import data_format
        print(data_format(int(args.data_format[0])))
        return 0
    if not args.run or not args.output:
        print("ballast snapshot: give RUN.h5 and -o PICTURE.png", file=sys.stderr)
        return 2

    def go():
        from .movie import snapshot
        snapshot(args.run, args.output, frame=args.frame, time=args.time, **_options(args))
        print(f"ballast: wrote {args.output}", file=sys.stderr)
        return 0
    return _run(go)


def cmd_animate(args):
    def go():
        from .movie import animate
        info = animate(args.run, args.output, progress=not args.quiet,
                       idle_timeout=args.idle_timeout, **_options(args))
        print(f"ballast: wrote {args.output}: {info.describe()}", file=sys.stderr)
        return 0
    return _run(go)


def register(subparsers):
    """Add ``snapshot`` and ``animate`` to the ``ballast`` command's subparsers."""
    s = subparsers.add_parser("snapshot", help="a still picture of one frame of a run file",
                              description="Draw one frame of a run file off-screen.")
    s.add_argument("run", nargs="?", help="run file (HDF5)")
    s.add_argument("-o", "--output", help="picture to write (.png, .jpg)")
    s.add_argument("--frame", type=int, default=None,
                   help="frame index, negative from the end (default -1, the last) "
                        "[docs/display.md option 12]")
    s.add_argument("--time", type=float, help="draw the frame nearest this time [s]")
    s.add_argument("--data-format", choices=("2d", "3d"),
                   help="describe the data the renderer reads and exit "
                        "[docs/display.md option 14]")
    _add_display_options(s, animation=False)
    s.set_defaults(func=cmd_snapshot)

    a = subparsers.add_parser("animate", help="an MP4 or GIF animation of a run file",
                              description="Draw the frames of a run file off-screen into an "
                                          "MP4 (H.264) or GIF animation.")
    a.add_argument("run", help="run file (HDF5)")
    a.add_argument("-o", "--output", required=True, help="animation to write (.mp4 or .gif)")
    a.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    _add_display_options(a, animation=True)
    a.set_defaults(func=cmd_animate, idle_timeout=None)
    return s, a


def main(argv=None):
    """``python -m analysis.render.cli snapshot|animate ...`` (same as the ballast command)."""
    import argparse
    p = argparse.ArgumentParser(prog="ballast-render")
    register(p.add_subparsers(dest="command", required=True))
    args = p.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")
    sys.exit(main())
