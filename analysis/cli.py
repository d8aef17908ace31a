"""``ballast report run.h5 -o report.pdf``: the analysis subcommands of the ``ballast`` CLI.

`register(subparsers)` adds them to ``ballast``'s argument parser (called from
``ballast/cli/``, lazily); this module does not import the solver.

Exit status of ``ballast report``: 0 when every page was written; 1 when the run file cannot
be read; 2 when a page that was asked for cannot be made (an option that does not fit the
run, such as ``--wall`` naming a wall it does not have: the message names the option and
what the run has). With ``--keep-going`` the other pages are written and what was skipped is
listed, and the status is still 2 (as ``make -k``), so a pipeline sees the gap.
"""
from __future__ import annotations

import os
import sys


def cmd_report(args):
    from .io import RunFileError
    from .reporting import ReportError, report
    out = args.output or os.path.splitext(args.run)[0] + "-report.pdf"
    kw = {}
    if args.frequency is not None:
        kw["frequency"] = args.frequency
    if args.start is not None:
        kw["start"] = args.start
    try:
        pages = report(args.run, out, frame=args.frame, wall=args.wall,
                       page_size=args.page_size, keep_going=args.keep_going, **kw)
    except ReportError as exc:
        print(f"ballast report: {exc}; no report written (--keep-going writes the other "
              f"pages)", file=sys.stderr)
        return 2
    except (RunFileError, KeyError, ValueError, OSError) as exc:
        print(f"ballast report: {exc}", file=sys.stderr)
        return 2
    print(f"ballast report: {len(pages)} pages ({', '.join(pages)}) -> {out}", file=sys.stderr)
    for title, why in pages.skipped:
        print(f"ballast report: skipped {title}: {why}", file=sys.stderr)
    return 2 if pages.skipped else 0


def register(subparsers):
    """Add ``report`` to the ``ballast`` subcommands."""
    r = subparsers.add_parser(
        "report", help="PDF report of a run file (cover, model tables, the pages the run's "
        "test and content call for)")
    r.add_argument("run", help="run file (HDF5)")
    r.add_argument("-o", "--output", help="PDF to write (default: RUN-report.pdf)")
    r.add_argument("--frame", type=int, default=-1,
                   help="frame of the force-chain, size-distribution and statistics pages "
                   "(default: the last)")
    r.add_argument("--wall", help="wall of the settlement pages of a cyclic test (default: "
                   "the cyclic test's sleeper, else 'sleeper', else the first moving wall)")
    r.add_argument("--frequency", type=float, help="load frequency [Hz] of a cyclic test "
                   "(default: from the run's cyclic_test, the scene or the load signal)")
    r.add_argument("--start", type=float, help="time [s] at which cyclic loading starts")
    r.add_argument("--page-size", choices=("a4", "letter"), default="a4",
                   help="page size of every page (default: a4)")
    r.add_argument("--keep-going", action="store_true",
                   help="write the pages that can be made and list the ones that cannot "
                   "(exit status 2 all the same)")
    r.set_defaults(func=cmd_report)
    return r
