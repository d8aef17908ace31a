"""``ballast sweep SWEEP.toml [--scheduler ADDRESS] [--workers N]``.

Runs the unfinished points of a sweep on Dask (an embedded LocalCluster, or the scheduler at
ADDRESS), then gathers every point's outputs into ``OUTPUT/sweep.nc`` and draws
``OUTPUT/sweep.png``. Exit status 0 when every point finished, 1 when some failed (each is
reported with its error; the others are kept), 2 for a malformed sweep file.
"""
from __future__ import annotations

import os
import sys

__all__ = ["register", "cmd_sweep"]


def register(subparsers):
    """Add the ``sweep`` subcommand to the ``ballast`` command line."""
    s = subparsers.add_parser("sweep", help="run a parameter study on Dask (resumable)",
                              description=__doc__.split("\n\n")[1])
    s.add_argument("sweep", help="sweep TOML file (docs/sweep-format.md)")
    s.add_argument("--scheduler", metavar="ADDRESS",
                   help="address of a running Dask scheduler (default: a LocalCluster here)")
    s.add_argument("--workers", type=int, metavar="N",
                   help="workers of the LocalCluster (default: CPUs, at most the points)")
    s.add_argument("--list", action="store_true",
                   help="list the points and whether each is finished; run nothing (no code "
                        "of the sweep file is imported)")
    s.add_argument("--allow-code", action="store_true",
                   help="allow output functions other than the registered ones (code named "
                        "by the sweep file, found through its python_path): only for a file "
                        "you trust (docs/security.md)")
    s.add_argument("-o", "--output", metavar="DIR",
                   help="output folder (default: the file's [sweep] output, below its folder)")
    s.add_argument("--listen", metavar="HOST", default="127.0.0.1",
                   help="interface the embedded LocalCluster's scheduler and dashboard bind "
                        "to (default 127.0.0.1: this machine only; 0.0.0.0 exposes them, "
                        "unauthenticated, to the network)")
    s.add_argument("--no-figure", action="store_true", help="do not draw sweep.png")
    s.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=cmd_sweep)
    return s


def cmd_sweep(args):
    from ..sweep.spec import read_sweep
    from ..errors import InputError
    if not os.path.exists(args.sweep):
        raise InputError("no such sweep file", args.sweep, None, "sweep")
    if args.workers is not None and args.workers < 1:
        print("ballast sweep: --workers must be at least 1", file=sys.stderr)
        return 2
    if args.workers is not None and args.scheduler:
        print("ballast sweep: --workers sets up the embedded LocalCluster; a scheduler brings "
              "its own workers (give one of the two)", file=sys.stderr)
        return 2
    # --list reads the file without importing any output function: it runs nothing
    sweep = read_sweep(args.sweep, allow_code=args.allow_code, resolve=not args.list,
                       output=args.output)
    if args.list:
        from ..sweep.runner import plan
        done, todo = plan(sweep)
        finished = {t.key for t in done}
        failed = {t.key for t in todo if os.path.exists(t.error_file)}
        for p in sweep.points:
            state = ("finished" if p.key in finished else
                     "failed" if p.key in failed else "pending")
            print(f"{p.key}  {state:8s}  {p.label()}")
        print(f"{len(done)} of {len(sweep.points)} points finished; output folder "
              f"{sweep.output_dir}")
        return 0
    from ..sweep.runner import SchedulerError, run_sweep
    try:
        res = run_sweep(sweep, scheduler=args.scheduler, workers=args.workers,
                        progress=not args.quiet, figure=not args.no_figure,
                        listen=args.listen)
    except SchedulerError as exc:
        print(f"ballast sweep: {exc}", file=sys.stderr)
        return 2
    return 0 if res.ok else 1
