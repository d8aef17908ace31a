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
import os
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
    p.add_argument("--debug", action="store_true",
                   help="show the traceback of an error (also BALLAST_DEBUG=1)")
    sub = p.add_subparsers(dest="command", required=True)
    solver = {c for cmds in SOLVER_COMMANDS.values() for c in cmds}
    for mod in SOLVER_COMMANDS:
        importlib.import_module(f".{mod}", __name__).register(sub)
    if command not in solver:
        for mod in ANALYSIS_COMMANDS:
            importlib.import_module(mod).register(sub)
    return p


#: exit status of a malformed input (the file, line and field are named on stderr)
EXIT_INPUT = 2
#: exit status of a run that failed for another reason (unstable scene, unreachable scheduler)
EXIT_FAILED = 1


def _debug(argv):
    """``--debug`` anywhere before the subcommand's own arguments: show tracebacks."""
    if "--debug" in argv:
        argv.remove("--debug")
        return True
    return os.environ.get("BALLAST_DEBUG", "") not in ("", "0")


def main(argv=None):
    """Run the ``ballast`` command line; returns the exit status.

    This is the one handler of the whole command line: every subcommand's `InputError` (a
    malformed input: its message names the file, line and field) and `RunFileError` (a run
    file that cannot be read or written) end here with exit status 2, any other error of the
    package (`BallastError`: an unstable scene, a damaged run file)
    with 1, and an unexpected exception with 1 and a one-line message; none prints a
    traceback unless ``--debug`` is given (or ``BALLAST_DEBUG=1`` is set)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    debug = _debug(argv)
    args = parser(_command(argv)).parse_args(argv)
    from ..errors import BallastError, InputError
    from ..runfile.errors import RunFileError
    name = f"ballast {args.command}"
    try:
        return args.func(args)
    except KeyboardInterrupt:
        if debug:
            raise
        print(f"\n{name}: interrupted", file=sys.stderr)
        return 130
    except (InputError, RunFileError) as exc:   # a run file that cannot be read is an input
        if debug:
            raise
        print(f"{name}: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except BallastError as exc:      # e.g. a scene that cannot start (wall slots, stability)
        if debug:
            raise
        print(f"{name}: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except RecursionError:
        if debug:
            raise
        print(f"{name}: an input is nested too deeply to be read", file=sys.stderr)
        return EXIT_INPUT
    except MemoryError:
        if debug:
            raise
        print(f"{name}: out of memory (an input asks for more than this machine has)",
              file=sys.stderr)
        return EXIT_FAILED
    except OSError as exc:           # a file that cannot be read or written
        if debug:
            raise
        print(f"{name}: {exc.strerror or exc}"
              f"{': ' + str(exc.filename) if getattr(exc, 'filename', None) else ''}",
              file=sys.stderr)
        return EXIT_FAILED
    except Exception as exc:         # noqa: BLE001 - the last resort: one line, no traceback
        if debug:
            raise
        print(f"{name}: internal error: {type(exc).__name__}: {exc} (this is a bug; rerun "
              f"with --debug for the traceback and report it)", file=sys.stderr)
        return EXIT_FAILED
