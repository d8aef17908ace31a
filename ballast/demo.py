"""``ballast demo`` and ``ballast study``: run the default cyclic box (or a study file) end to end.

``ballast demo [-o DIR]`` generates the demo specimen, runs 10 load cycles on the sleeper, and
writes ``demo.h5``; then, if the analysis package provides ``analysis.report`` and the display
package ``analysis.render``, also ``demo-report.pdf`` and ``demo.mp4`` (otherwise it says
they are not installed yet). ``ballast study FILE.toml`` runs any study file.
"""
from __future__ import annotations

import os


def _function(name, inner):
    """``analysis.<name>`` as a callable (a function, or a module holding ``inner``)."""
    try:
        import analysis
    except ImportError:
        return None
    obj = getattr(analysis, name, None)
    if obj is None:
        import importlib
        try:
            obj = importlib.import_module(f"analysis.{name}")
        except ImportError:
            return None
    if not callable(obj):
        obj = getattr(obj, inner, None)
    return obj if callable(obj) else None


def _extras(run, outdir, stem):
    made = []
    report = _function("report", "report")
    if report is None:
        print("ballast demo: analysis.report is not available yet (issue 6): no report written")
    else:
        pdf = os.path.join(outdir, f"{stem}-report.pdf")
        try:
            report(run, pdf)
            made.append(pdf)
        except Exception as exc:          # the run file stands; say why there is no report
            print(f"ballast demo: no report: {type(exc).__name__}: {exc}")
    render = _function("render", "animate")
    if render is None:
        print("ballast demo: analysis.render is not available yet (issue 7): no animation "
              "written")
    else:
        mp4 = os.path.join(outdir, f"{stem}.mp4")
        try:
            render(run, mp4, progress=False)
            made.append(mp4)
        except Exception as exc:          # e.g. no off-screen rendering on this machine
            print(f"ballast demo: no animation: {type(exc).__name__}: {exc}")
    return made


def print_cycles(run):
    """Print the per-cycle settlement and resilient modulus of a cyclic run, computed by
    `analysis.settlement.cycles` (the numbers of the report and of ``.ballast.cycles()``)."""
    from analysis.settlement import cycle_lines, cycles
    for line in cycle_lines(cycles(run)):
        print(f"  {line}")


def cmd_demo(args):
    from .scenes.study import DEMO, run_study
    import copy
    os.makedirs(args.output, exist_ok=True)
    study = copy.deepcopy(DEMO)
    study["_base"] = os.path.abspath(args.output)
    if args.cycles:
        study["test"]["cycles"] = args.cycles
    run = run_study(study, output=os.path.join(args.output, "demo.h5"),
                    progress=not args.quiet)
    print(f"ballast demo: wrote {run}")
    print_cycles(run)
    for f in _extras(run, args.output, "demo"):
        print(f"ballast demo: wrote {f}")
    return 0


def cmd_study(args):
    from .scenes.study import read_study, run_study
    study = read_study(args.file)
    out = run_study(study, output=args.output, progress=not args.quiet)
    for path in (out if isinstance(out, list) else [out]):
        print(f"ballast study: wrote {path}")
        kind = study.get("study", {}).get("type", "cyclic_box")
        if kind in ("cyclic_box", "sand"):
            print_cycles(path)
        elif kind == "crushing":
            from analysis.crushing import crushing_metrics, peak_stress
            p, m = peak_stress(path), crushing_metrics(path)
            print(f"  peak axial stress {float(p) / 1e6:.3f} MPa at strain "
                  f"{100 * p.attrs['strain']:.2f} % (platen travel from the seat / seated "
                  f"height, compression +); {int(m['broken_bonds'][-1])} bonds broken at "
                  f"{100 * float(m['strain'][-1]):.2f} %")
    return 0


def register(subparsers):
    d = subparsers.add_parser("demo", help="run the default cyclic ballast box end to end")
    d.add_argument("-o", "--output", default=".", help="directory for the files (default .)")
    d.add_argument("--cycles", type=int, help="load cycles (default 10)")
    d.add_argument("-q", "--quiet", action="store_true")
    d.set_defaults(func=cmd_demo)
    s = subparsers.add_parser("study", help="run an engineering study file (examples/*.toml)")
    s.add_argument("file")
    s.add_argument("-o", "--output", help="run file (default: [study] output)")
    s.add_argument("-q", "--quiet", action="store_true")
    s.set_defaults(func=cmd_study)
