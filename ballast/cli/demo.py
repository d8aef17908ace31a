"""``ballast demo`` and ``ballast study``: run the default cyclic box (or a study file) end to end.

``ballast demo [-o DIR]`` generates the demo specimen, runs 10 load cycles on the sleeper, and
writes ``demo.h5``; then ``demo-report.pdf`` (`analysis.report`, needs matplotlib) and
``demo.mp4`` (`analysis.render`, needs pyvista/VTK, imageio-ffmpeg and off-screen OpenGL);
where one of them cannot be imported it says what to install. ``ballast study FILE.toml``
runs any study file. Both import the analysis package only here, after the run.
"""
from __future__ import annotations

import os


#: what each extra of the demo needs, for the message when it cannot be imported
_NEEDS = {"report": "matplotlib (pip install matplotlib)",
          "render": "pyvista with VTK and imageio-ffmpeg (pip install pyvista imageio-ffmpeg)"}


def _function(name, inner):
    """``analysis.<name>`` as a callable (a function, or a module holding ``inner``), or the
    ImportError that kept it from loading."""
    import importlib
    try:
        obj = importlib.import_module(f"analysis.{name}")
    except ImportError as exc:
        return exc
    if not callable(obj):
        obj = getattr(obj, inner, None)
    return obj if callable(obj) else ImportError(f"analysis.{name} has no {inner}")


def _extras(run, outdir, stem):
    made = []
    report = _function("reporting", "report")
    if isinstance(report, ImportError):
        print(f"ballast demo: no report written: it needs {_NEEDS['report']} ({report})")
    else:
        pdf = os.path.join(outdir, f"{stem}-report.pdf")
        try:
            report(run, pdf)
            made.append(pdf)
        except Exception as exc:          # the run file stands; say why there is no report
            print(f"ballast demo: no report: {type(exc).__name__}: {exc}")
    render = _function("render", "animate")
    if isinstance(render, ImportError):
        print(f"ballast demo: no animation written: it needs {_NEEDS['render']} ({render})")
    else:
        mp4 = os.path.join(outdir, f"{stem}.mp4")
        try:
            render(run, mp4, progress=False)
            made.append(mp4)
        except Exception as exc:          # e.g. no off-screen rendering on this machine
            print(f"ballast demo: no animation: {type(exc).__name__}: {exc}")
    return made


def cmd_demo(args):
    from ..scenes.cyclic_box import cycle_metrics
    from ..scenes.study import DEMO, run_study
    import copy
    os.makedirs(args.output, exist_ok=True)
    study = copy.deepcopy(DEMO)
    study["_base"] = os.path.abspath(args.output)
    if args.cycles:
        study["test"]["cycles"] = args.cycles
    run = run_study(study, output=os.path.join(args.output, "demo.h5"),
                    progress=not args.quiet)
    m = cycle_metrics(run)
    print(f"ballast demo: wrote {run}")
    for n, (s, e) in enumerate(zip(m["settlement"], m["modulus"]), 1):
        mod = f"{e / 1e6:8.2f} MPa" if e == e else "   n/a (no rebound in this cycle)"
        print(f"  cycle {n:3d}: settlement {s * 1e3:7.3f} mm, effective modulus {mod}")
    for f in _extras(run, args.output, "demo"):
        print(f"ballast demo: wrote {f}")
    return 0


def cmd_study(args):
    from ..scenes.study import read_study, run_study
    out = run_study(read_study(args.file), output=args.output, progress=not args.quiet)
    print(f"ballast study: wrote {out}")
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
