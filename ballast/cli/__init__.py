"""The ``ballast`` command line: the front door above the solver and `analysis`.

    ballast run SCENE -o run.h5 [--steps N | --time T] [options]   run a scene to a run file
    ballast info run.h5                                            what a run file holds
    ballast check SCENE                                            dt, its margin, the cost
    ballast sweep SWEEP.toml [--scheduler ADDR] [--workers N]      a parameter study on Dask
    ballast demo [-o DIR] / ballast study FILE.toml                the engineering studies
    ballast report run.h5 -o report.pdf                            PDF report (analysis)
    ballast snapshot / animate run.h5 -o ...                       pictures (analysis.render)

This package is the only place where the solver (the rest of ``ballast``) and ``analysis``
meet, and nothing else imports it (docs/architecture.md). Each subcommand lives in a module of its
own (`run`, `check`, `sweep`, `demo`); the analysis subcommands are registered from
``analysis.cli`` and ``analysis.render.cli``, imported only when the command line asks for one
of them or for the list of all, so ``ballast run`` loads neither xarray's analysis nor
matplotlib nor VTK.
"""
from __future__ import annotations

import argparse
import sys

from .._version import __version__

__all__ = ["main", "SOLVER_COMMANDS", "ANALYSIS_COMMANDS"]

#: subcommands of the solver side: module of ballast.cli -> its commands
SOLVER_COMMANDS = {"run": ("run", "info"), "check": ("check",), "sweep": ("sweep",),
                   "demo": ("demo", "study")}
#: subcommands of the analysis package: module -> its commands (registered lazily)
ANALYSIS_COMMANDS = {"analysis.cli": ("report",), "analysis.render.cli": ("snapshot", "animate")}


def _command(argv):
    """The subcommand named on the command line (the first word not an option), or None."""
    for a in argv:
        if not a.startswith("-"):
            return a
    return None


def parser(command=None):
    """The ``ballast`` argument parser. With a ``command`` of the solver side, the analysis
    subcommands are left out (they cannot be reached then, and importing them would load the
    analysis package); otherwise every subcommand is registered."""
    import importlib
    p = argparse.ArgumentParser(prog="ballast", description="BallastDEM: DEM of railway ballast")
    p.add_argument("--version", action="version", version=f"ballastdem {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    solver = {c for cmds in SOLVER_COMMANDS.values() for c in cmds}
    for mod in SOLVER_COMMANDS:
        importlib.import_module(f".{mod}", __name__).register(sub)
    if command not in solver:
        for mod in ANALYSIS_COMMANDS:
            importlib.import_module(mod).register(sub)
    return p


def main(argv=None):
    """Run the ``ballast`` command line; returns the exit status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser(_command(argv)).parse_args(argv)
    from ..errors import BallastError, InputError
    try:
        return args.func(args)
    except InputError as exc:
        print(f"ballast: {exc}", file=sys.stderr)
        return 2
    except BallastError as exc:      # e.g. a scene that cannot start (wall slots, stability)
        print(f"ballast {args.command}: {exc}", file=sys.stderr)
        return 1
