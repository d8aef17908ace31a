"""``ballast demo`` and ``ballast study``: run the default cyclic box (or a study file) end to end.

``ballast demo [-o DIR]`` generates the demo specimen (the calibrated box of
examples/cyclic_box.toml: about 80 latite basalt stones of 8-sphere clumps, Hertz-Mindlin at
E 30 GPa, compacted towards the tamped porosity 0.40), runs 10 load cycles of 45-230 kPa at 5
Hz on the sleeper, and writes ``demo.h5``; then ``demo-report.pdf`` (`analysis.report`, the ``[report]`` extra) and
``demo.mp4`` (`analysis.render`, the ``[render]`` extra and off-screen OpenGL; 10 frames per
load cycle, coloured by displacement since the first frame); where one of them cannot be
imported it says which extra to install (`ballast.runfile.extras`). ``ballast study FILE.toml``
runs any study file. Both import the analysis package only here, after the run.
"""
from __future__ import annotations

import os

from ..runfile.extras import MissingExtraError, install_hint
from ..runfile.progress import phase, phases

#: the pip extra (ballast.runfile.extras.EXTRAS) of each analysis module the demo uses
_EXTRA_OF = {"reporting": "report", "render": "render"}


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


#: the demo's phases (`ballast.runfile.progress`: a bar each, one overall ETA) and each one's share
#: of the demo's wall time, for that ETA: the seconds each took in one measured demo
#: (`ballast demo` with a log for stderr prints them; CHANGELOG.md)
DEMO_PHASES = ("specimen", "load test", "report", "animation")
DEMO_WEIGHTS = (165.2, 751.1, 14.7, 30.2)     # the calibrated box, 2026-12-20, machine under load 8

#: the demo's extras: (what, module, function, file suffix, keyword arguments)
_EXTRAS = (("report", "reporting", "report", "-report.pdf", {}),
           # coloured by displacement since the first frame: the settlement the test is
           # about builds up over the movie (by speed, the cycles' slow bed is one colour)
           ("animation", "render", "animate", ".mp4", {"progress": False,
                                                       "color_by": "displacement"}))


def _extras(run, outdir, stem, progress=False):
    made = []
    for what, module, name, suffix, kw in _EXTRAS:
        with phase(what, enabled=progress):
            make = _function(module, name)
            if isinstance(make, ImportError):
                hint = ("" if isinstance(make, MissingExtraError)
                        else f"; {install_hint(_EXTRA_OF[module])}")
                print(f"ballast demo: no {what} written: {make}{hint}")
                continue
            out = os.path.join(outdir, stem + suffix)
            try:
                make(run, out, **kw)
                made.append(out)
            except Exception as exc:   # the run file stands (e.g. no off-screen rendering)
                print(f"ballast demo: no {what}: {type(exc).__name__}: {exc}")
    return made


def print_cycles(run):
    """Print the per-cycle settlement and resilient modulus of a cyclic run, computed by
    `analysis.settlement.cycles` (the numbers of the report and of ``.ballast.cycles()``)."""
    from analysis.settlement import cycle_lines, cycles
    for line in cycle_lines(cycles(run)):
        print(f"  {line}")


def cmd_demo(args):
    from ..scenes.study import DEMO, run_study
    import copy
    os.makedirs(args.output, exist_ok=True)
    study = copy.deepcopy(DEMO)
    study["_base"] = os.path.abspath(args.output)
    if args.cycles:
        study["test"]["cycles"] = args.cycles
    with phases(DEMO_PHASES, DEMO_WEIGHTS, prog="ballast demo"):
        run = run_study(study, output=os.path.join(args.output, "demo.h5"),
                        progress=not args.quiet)
        print(f"ballast demo: wrote {run}")
        print_cycles(run)
        for f in _extras(run, args.output, "demo", progress=not args.quiet):
            print(f"ballast demo: wrote {f}")
    return 0


def print_triaxial(run):
    """The per-cycle table of a cyclic triaxial run, from `analysis.triaxial` (the numbers
    of ``.ballast.triaxial_cycles()``), and the lateral stress per height band."""
    import numpy as np
    from analysis.triaxial import consolidation_state, cycles, lateral_stress_error
    c = cycles(run)
    cs = consolidation_state(run)
    s3 = cs.attrs["confining_pressure"]
    print(f"  consolidated at sigma3' = {s3 / 1e3:.1f} kPa: axial stress "
          f"{float(cs['axial_stress']) / 1e3:.2f} kPa, lateral stress "
          f"{float(cs['lateral_stress']) / 1e3:.2f} kPa; lateral stress per height band "
          f"(bottom first) / sigma3' - 1: "
          + ", ".join(f"{100 * e:+.2f} %" for e in lateral_stress_error(run).values))
    print(f"  strains from the end of consolidation (H_c = {c.attrs['H_c']:.4g} m), "
          "compression +; resilient modulus dq / eps_r; tracking error RMS(F - L) / "
          "(max L - min L) per cycle")
    for n, ea, ev, mr, te in zip(c["cycle"].values, c["permanent_axial_strain"].values,
                                 c["permanent_volumetric_strain"].values,
                                 c["resilient_modulus"].values, c["tracking_error"].values):
        mod = f"{mr / 1e6:8.2f} MPa" if np.isfinite(mr) else "     n/a"
        print(f"  cycle {int(n):4d}: permanent axial strain {100 * ea:7.3f} %, volumetric "
              f"{100 * ev:7.3f} %, resilient modulus {mod}, tracking error {100 * te:5.2f} %")


def cmd_study(args):
    from ..scenes.study import apply_overrides, read_study, run_study
    study = apply_overrides(read_study(args.file), args.set)
    out = run_study(study, output=args.output, progress=not args.quiet)
    for path in (out if isinstance(out, list) else [out]):
        print(f"ballast study: wrote {path}")
        kind = study.get("study", {}).get("type", "cyclic_box")
        if kind in ("cyclic_box", "sand"):
            print_cycles(path)
        elif kind == "triaxial":
            print_triaxial(path)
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
    s = subparsers.add_parser("study", help="run an engineering study file (examples/*.toml), or a "
                               "parameter file with TEST (examples/legacy/*.txt)")
    s.add_argument("file")
    s.add_argument("-o", "--output", help="run file (default: [study] output)")
    s.add_argument("-q", "--quiet", action="store_true")
    s.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a value of the study file (TOML value, e.g. "
                        "triaxial.frequency=20); repeatable")
    s.set_defaults(func=cmd_study)
