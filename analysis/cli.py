"""``ballast report run.h5 -o report.pdf``: the analysis subcommands of the ``ballast`` CLI.

`register(subparsers)` adds them to ``ballast``'s argument parser (called from
``ballast/cli/``, lazily); this module does not import the solver.
"""
from __future__ import annotations

import os
import sys


def cmd_report(args):
    from .io import RunFileError
    from .reporting import report
    out = args.output or os.path.splitext(args.run)[0] + "-report.pdf"
    kw = {}
    if args.frequency is not None:
        kw["frequency"] = args.frequency
    if args.start is not None:
        kw["start"] = args.start
    try:
        pages = report(args.run, out, frame=args.frame, wall=args.wall, **kw)
    except (RunFileError, KeyError, ValueError) as exc:
        # a run file that cannot be read, or a frame or wall it does not have: bad input
        print(f"ballast report: {exc}", file=sys.stderr)
        return 2
    print(f"ballast report: {len(pages)} pages ({', '.join(pages)}) -> {out}", file=sys.stderr)
    return 0


def register(subparsers):
    """Add ``report`` to the ``ballast`` subcommands."""
    r = subparsers.add_parser("report", help="multi-page PDF report of a run file")
    r.add_argument("run", help="run file (HDF5)")
    r.add_argument("-o", "--output", help="PDF to write (default: RUN-report.pdf)")
    r.add_argument("--frame", type=int, default=-1, help="frame for force chains and tables")
    r.add_argument("--wall", help="wall whose settlement is reported (default: 'sleeper', "
                   "else the first moving wall)")
    r.add_argument("--frequency", type=float, help="load frequency [Hz] (default: from the "
                   "scene or the load signal)")
    r.add_argument("--start", type=float, help="time [s] at which cyclic loading starts")
    r.set_defaults(func=cmd_report)
    return r
