"""``ballast run`` and ``ballast info``.

    ballast run SCENE -o run.h5 [--steps N | --time T] [options]   run a scene to a run file
    ballast info run.h5                                            what a run file holds

SCENE is a scene TOML file, or a BallastDEM 1.0 parameter file (with ``--structure`` for its
triangle file; its key blocks are generated first). The scene's ``[run]`` table gives the
settings (`ballast.runsettings`); options given here win over it. Ctrl-C stops a run cleanly:
the run file is flushed and valid, with every frame written so far and a checkpoint to restart
from (``ballast run --restart run.h5``).
"""
from __future__ import annotations

import os
import sys
import time


def _log(line):
    print(f"ballast: {line}", file=sys.stderr)


def cmd_run(args):
    import ballast
    from ..errors import BallastError, InputError
    from ..runsettings import (build_simulation, load_scene, run_length, simulation_kwargs,
                               writer_kwargs)

    if not args.scene and not args.restart:
        print("ballast run: needs a SCENE (or --restart RUN.h5)", file=sys.stderr)
        return 2
    if args.restart:
        # the checkpoint holds dt and the seed; the rest of the stored scene's [run] table
        # (wall slots, max overlap ...) applies as it did to the first part
        if args.steps is None and args.time is None:
            raise InputError("give --steps N or --time T [s] to add to the run", args.restart,
                             None, "--steps")
        from ..runfile import read_scene_text
        from ..scene import Scene
        rs = Scene.from_toml_string(read_scene_text(args.restart),
                                    source=f"{args.restart}:scene").run_settings
        kw = simulation_kwargs(rs, overrides={"threads": args.threads},
                               exclude=("dt", "force_dt", "seed"))
        sim = ballast.Simulation.restart(args.restart, progress=not args.quiet, **kw)
        scene = sim.scene
        length = run_length({}, steps=args.steps, time=args.time)
        out = args.output or (os.path.splitext(args.restart)[0] + "-continued.h5")
    else:
        # a generated specimen's cache goes beside the run file, never beside the inputs
        cache_dir = os.path.dirname(os.path.abspath(args.output)) if args.output else None
        scene = load_scene(args.scene, args.structure, seed=args.seed, progress=not args.quiet,
                           log=_log, output_dir=cache_dir)
        rs = scene.run_settings
        length = run_length(rs, steps=args.steps, time=args.time, source=args.scene)
        kw = simulation_kwargs(rs, overrides={"seed": args.seed, "dt": args.dt,
                                              "force_dt": args.force_dt or None,
                                              "threads": args.threads})
        sim = build_simulation(scene, progress=not args.quiet, **kw)
        out = args.output
        if out is None and rs.get("output"):
            # a scene file's output is below the scene's folder (checked when read)
            out = os.path.join(getattr(scene, "source_dir", None) or ".", rs["output"])
    if scene.unused_keys:
        print(f"ballast: legacy keys that change nothing in this run: "
              f"{', '.join(scene.unused_keys)}",
              file=sys.stderr)
    total = length.total_steps(sim.dt)
    wkw = writer_kwargs(rs, total, overrides={
        "output": out, "output_every": args.every, "history_every": args.history_every,
        "write_contacts": False if args.no_contacts else None})
    out, every = wkw["path"], wkw["every"]
    writer = ballast.RunWriter(**wkw)
    sim.add(writer)
    print(f"ballast: {sim}; dt = {sim.dt:.4g} s ({sim.timestep.governing}; stability limit "
          f"{sim.timestep.dt_crit:.4g} s); writing {out} every {every} steps", file=sys.stderr)
    t0 = time.perf_counter()
    try:
        length.run(sim)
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
    from ..runfile import describe
    for p in args.runs:
        # describe refuses a missing file itself (a RunFileError: exit 2), naming the
        # '.part' of a writer killed during start-up where there is one
        print(describe(p))
    return 0


def register(sub):
    """Add ``run`` and ``info`` to the ``ballast`` subcommands."""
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
