"""``ballast check SCENE``: the time step, its margin, the cost and warnings of the scene that
would run (the checks are `ballast.check`'s).

SCENE is what ``ballast run`` or ``ballast study`` takes: a scene TOML file, a BallastDEM 1.0
parameter file (its key blocks are generated, or reloaded from their cache, first: the check
sees every sphere the run would have) or a study file (a TOML file with a ``[study]`` table:
its specimen is generated, or reloaded, and the test's simulation is built as ``ballast
study`` builds it).
"""
from __future__ import annotations

import sys


def _is_study(path):
    """True for a TOML file with a top-level ``[study]`` table."""
    import os
    import tomllib
    if not str(path).lower().endswith(".toml") or not os.path.isfile(path):
        return False      # (a FIFO would block here: the scene reader refuses it)
    try:
        with open(path, "rb") as f:
            return "study" in tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError):
        return False      # the scene reader reports the file's problem with its line


def _log(line):
    print(f"ballast check: {line}", file=sys.stderr)


def cmd_check(args):
    from ..check import check_scene, check_simulation
    outputs = [o for part in (args.outputs or []) for o in part.split(",") if o]
    study = _is_study(args.scene)
    # input errors (also of --for) end in the one handler of ballast.cli: exit status 2
    if study:
        from ..scenes.study import read_study, study_simulation
        sim, steps = study_simulation(read_study(args.scene), progress=False, log=_log)
        scene = sim.scene
        rep = check_simulation(sim, steps, outputs=outputs, budget_hours=args.budget,
                               probe_steps=args.probe_steps)
    else:
        from ..runsettings import load_scene
        scene = load_scene(args.scene, args.structure, log=_log)
        rep = check_scene(scene, outputs=outputs, budget_hours=args.budget,
                          probe_steps=args.probe_steps)
    print(f"scene: {scene}")
    for line in rep.lines():
        print(line)
    if study:
        print("(a study's cost counts its loading: the load cycles or the platen's travel, not "
              "the seating before it)")
    return 0


def register(subparsers):
    """Add the ``check`` subcommand."""
    from ..check import OUTPUTS
    c = subparsers.add_parser("check", help="time step, its margin, the expected cost and "
                                            "warnings for a scene, parameter or study file")
    c.add_argument("scene", help="scene TOML file, legacy parameter file or study file")
    c.add_argument("--structure", help="legacy structure (triangle) file for a parameter file")
    c.add_argument("--for", dest="outputs", action="append", metavar="OUTPUT",
                   help=f"what the run is for (repeat or comma-separate): {', '.join(OUTPUTS)}")
    c.add_argument("--budget", type=float, default=24.0,
                   help="wall-time budget [h] for the run length (default 24)")
    c.add_argument("--probe-steps", type=int, default=200, help="steps of the timing run")
    c.set_defaults(func=cmd_check)
