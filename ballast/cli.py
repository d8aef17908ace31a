"""The ``ballast`` command line.

    ballast run SCENE -o run.h5 [--steps N | --time T] [options]   run a scene to a run file
    ballast info run.h5                                            what a run file holds
    ballast check SCENE                                            dt, its margin, the cost
    ballast sweep SWEEP.toml [--scheduler ADDR] [--workers N]      a parameter study on Dask
    ballast report run.h5 -o report.pdf                            PDF report (analysis)

SCENE is a scene TOML file, or a BallastDEM 1.0 parameter file (with ``--structure`` for its
triangle file). Ctrl-C stops a run cleanly: the run file is flushed and valid, with every frame
written so far and a checkpoint to restart from (``ballast run --restart run.h5``).
"""
from __future__ import annotations

import argparse
import os
import sys
import time

from . import __version__


def _load_scene(path, structure=None):
    from .scene import Scene
    if not os.path.exists(path):
        raise SystemExit(f"ballast: no such scene file: {path}")
    if str(path).lower().endswith(".toml"):
        return Scene.from_toml(path)
    return Scene.from_legacy(path, structure)


def _settings(scene, args):
    """Run settings: command line first, then the scene's [run] table, then defaults."""
    rs = dict(scene.run_settings)
    steps = args.steps if args.steps is not None else rs.get("steps")
    t = args.time if args.time is not None else rs.get("time")
    if args.steps is not None and args.time is not None:
        raise SystemExit("ballast run: give --steps or --time, not both")
    if args.steps is not None:
        t = None
    if args.time is not None:
        steps = None
    if steps is None and t is None:
        raise SystemExit("ballast run: the scene has no [run] steps or time; give --steps N "
                         "or --time T [s]")
    return rs, steps, t


def cmd_run(args):
    import ballast
    from .errors import BallastError

    if args.restart:
        sim = ballast.Simulation.restart(args.restart, threads=args.threads,
                                         progress=not args.quiet)
        scene = sim.scene
        rs = dict(scene.run_settings)
        if args.steps is None and args.time is None:
            raise SystemExit("ballast run --restart: give --steps N or --time T [s] to add")
        steps, t = args.steps, args.time
        out = args.output or (os.path.splitext(args.restart)[0] + "-continued.h5")
    else:
        scene = _load_scene(args.scene, args.structure)
        rs, steps, t = _settings(scene, args)
        from .scenes.legacy_specimen import generate_legacy_specimen, wants_generation
        if wants_generation(scene):
            # a parameter file says how to make its key blocks rather than listing them
            seed = args.seed if args.seed is not None else rs.get("seed", 1)
            print("ballast: generating the key blocks of the parameter file (restart = "
                  f"{bool(scene.legacy.get('restart', False))})", file=sys.stderr)
            sp = generate_legacy_specimen(scene, seed=seed, progress=not args.quiet)
            print(f"ballast: {sp.n} particles, bed porosity {sp.porosity:.3f}", file=sys.stderr)
        kw = dict(seed=args.seed if args.seed is not None else rs.get("seed", 1),
                  dt=args.dt if args.dt is not None else rs.get("dt"),
                  force_dt=args.force_dt or rs.get("force_dt", False),
                  threads=args.threads if args.threads is not None else rs.get("threads"),
                  icont=rs.get("icont", 1), isearch=rs.get("isearch"),
                  wall_slots=rs.get("wall_slots", 8),
                  progress=not args.quiet)
        if "max_overlap" in rs:
            kw["max_overlap"] = rs["max_overlap"]
        sim = ballast.Simulation(scene, **kw)
        out = args.output or rs.get("output") or "run.h5"
    if scene.unused_keys:
        print(f"ballast: legacy keys kept but not used yet: {', '.join(scene.unused_keys)}",
              file=sys.stderr)
    total = steps if steps is not None else int(round(t / sim.dt))
    every = args.every or rs.get("output_every")
    if every is None:
        frames = rs.get("frames", 100)
        every = max(1, total // max(1, int(frames)))
    writer = ballast.RunWriter(out, every=int(every),
                               history_every=args.history_every or rs.get("history_every"),
                               contacts=not args.no_contacts and rs.get("write_contacts", True),
                               checkpoint_every=rs.get("checkpoint_every", 1))
    sim.add(writer)
    print(f"ballast: {sim}; dt = {sim.dt:.4g} s ({sim.timestep.governing}; stability limit "
          f"{sim.timestep.dt_crit:.4g} s); writing {out} every {every} steps", file=sys.stderr)
    t0 = time.perf_counter()
    try:
        if steps is not None:
            sim.run(steps=int(steps))
        else:
            sim.run(time=float(t))
    except KeyboardInterrupt:
        writer.close()
        print(f"\nballast: interrupted at step {sim.step} (t = {sim.time:.6g} s); {out} is "
              f"flushed and valid; continue with `ballast run --restart {out} --steps N`",
              file=sys.stderr)
        return 130
    except BallastError as exc:
        writer.close()
        print(f"ballast: {exc}", file=sys.stderr)
        print(f"ballast: {out} holds every frame written before the error", file=sys.stderr)
        return 1
    writer.close()
    el = time.perf_counter() - t0
    n = max(sim.n_spheres, 1)
    print(f"ballast: done, {sim.step} steps, t = {sim.time:.6g} s, {el:.1f} s wall, "
          f"{n * total / max(el, 1e-9):.3g} particle-steps/s -> {out}", file=sys.stderr)
    return 0


def cmd_info(args):
    from .runfile import describe
    for p in args.runs:
        if not os.path.exists(p):
            print(f"ballast info: no such file: {p}", file=sys.stderr)
            return 1
        print(describe(p))
    return 0


def main(argv=None):
    p = argparse.ArgumentParser(prog="ballast", description="BallastDEM: DEM of railway ballast")
    p.add_argument("--version", action="version", version=f"ballastdem {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="run a scene to a run file")
    r.add_argument("scene", nargs="?", help="scene TOML file or legacy parameter file")
    r.add_argument("-o", "--output", help="run file to write (default: [run] output or run.h5)")
    r.add_argument("--steps", type=int, help="number of steps")
    r.add_argument("--time", type=float, help="simulated time [s]")
    r.add_argument("--dt", type=float, help="time step [s] (default: the stability rule)")
    r.add_argument("--force-dt", action="store_true", help="accept a dt above the limit")
    r.add_argument("--threads", type=int, help="OpenMP threads")
    r.add_argument("--seed", type=int)
    r.add_argument("--every", type=int, help="steps between frames")
    r.add_argument("--history-every", type=int, help="steps between history samples")
    r.add_argument("--no-contacts", action="store_true", help="do not record contacts")
    r.add_argument("--structure", help="legacy structure (triangle) file for a parameter file")
    r.add_argument("--restart", metavar="RUN.h5", help="continue from a run file's checkpoint")
    r.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=cmd_run)

    i = sub.add_parser("info", help="describe a run file")
    i.add_argument("runs", nargs="+")
    i.set_defaults(func=cmd_info)

    from . import check
    check.register(sub)

    from .sweep import register as register_sweep
    register_sweep(sub)
    from analysis.render.cli import register as register_render   # snapshot, animate
    register_render(sub)
    from . import demo
    demo.register(sub)

    from analysis.cli import register as _register_analysis
    _register_analysis(sub)

    args = p.parse_args(argv)
    if args.command == "run" and not args.scene and not args.restart:
        p.error("ballast run needs a SCENE (or --restart RUN.h5)")
    from .errors import InputError
    try:
        return args.func(args)
    except InputError as exc:
        print(f"ballast: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
