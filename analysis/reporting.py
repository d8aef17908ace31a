"""`report(run, "report.pdf")`: a multi-page PDF report of a run.

Page 1 is the scene summary from the run file's root attributes (BallastDEM version, schema,
creation time, seed, dt, frames, simulated time, spheres and their sizes, materials, walls and
their motions, bodies, bonds); then one page per figure that applies to the run (settlement
and modulus when a wall moves cyclically, breakage pages when there are bonds, force chains
and statistics when contacts were recorded) and a page of statistics tables. A figure that
fails is replaced by a page saying why, so one odd quantity never costs the whole report.

>>> report("run.h5", "report.pdf")                              # doctest: +SKIP
"""
from __future__ import annotations

import os
import textwrap

import numpy as np

from ballast._extras import require

require("report", "matplotlib")   # the message names the extra when it is missing
from matplotlib.backends.backend_pdf import PdfPages  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from . import breakage, figures, settlement, stats  # noqa: E402
from .io import as_run, group, n_frames, n_samples, scene, wall_names, _str


def scene_summary(run):
    """The scene summary as a list of text lines (page 1 of the report)."""
    tree = as_run(run)
    a = tree.attrs
    sc = scene(tree)
    n = n_frames(tree)
    t = tree["time"].values if n else np.zeros(0)
    r = tree["radius"].values
    lines = [f"run file: {a.get('source', '?')}",
             f"BallastDEM {_str(a.get('version', '?'))}, schema {_str(a.get('schema', '?'))} "
             f"v{_str(a.get('schema_version', '?'))}, created {_str(a.get('created', '?'))}",
             f"seed {_str(a.get('seed', '?'))}, dt {float(a.get('dt', np.nan)):.4g} s, "
             f"contact law {_str(a.get('contact_law', sc.get('scene', {}).get('contact_law', '?')))}"
             f", threads {_str(a.get('threads', '?'))}",
             f"frames: {n}" + (f", time {t[0]:.6g} .. {t[-1]:.6g} s (simulated {t[-1] - t[0]:.6g}"
                               f" s), every {_str(a.get('frame_every', '?'))} steps" if n else ""),
             f"spheres: {len(r)}" + (f", radius {1e3 * r.min():.4g} .. {1e3 * r.max():.4g} mm, "
                                     f"mean {1e3 * r.mean():.4g} mm" if len(r) else ""),
             f"bodies (clumps): {tree.sizes.get('body', 0)}, bonds: {tree.sizes.get('bond', 0)}, "
             f"agglomerates: {len(np.unique(tree['agglomerate_of'].values[tree['agglomerate_of'].values >= 0]))}",
             f"gravity: {sc.get('scene', {}).get('gravity', '?')} m/s^2", "", "materials:"]
    for name, m in sc.get("materials", {}).items():
        keys = ", ".join(f"{k} {v:g}" for k, v in m.items() if isinstance(v, (int, float)))
        lines.append(f"  {name}: {keys}")
    lines += ["", "walls:"]
    for w in sc.get("walls", []):
        mo = w.get("motion", {"type": "fixed"})
        desc = ", ".join(f"{k} {v}" for k, v in mo.items() if k != "type")
        lines.append(f"  {w.get('name', '?')} ({w.get('type', '?')}, {w.get('material', '?')}): "
                     f"{mo.get('type', 'fixed')}" + (f" ({desc})" if desc else ""))
    if not sc.get("walls"):
        lines += [f"  {w}" for w in wall_names(tree)] or ["  none"]
    h = group(tree, "history")
    if h.sizes.get("sample", 0):
        ld = h["load"].values
        if np.any(np.isfinite(ld)):
            lines.append(f"applied load (history): {np.nanmin(ld):.4g} .. {np.nanmax(ld):.4g} N")
        wf = h["wall_force"].values
        for k, name in enumerate(wall_names(tree)):
            fz = wf[:, k, 2]
            lines.append(f"  force on wall '{name}' along z: {fz.min():.4g} .. {fz.max():.4g} N")
    run_table = sc.get("run", {})
    if run_table:
        lines += ["", "run settings: " + ", ".join(f"{k} = {v}" for k, v in run_table.items())]
    extra = {k: v for k, v in a.items() if k not in ("scene", "source", "schema",
             "schema_version", "version", "created", "seed", "dt", "contact_law", "threads",
             "frame_every", "writer_pid", "writer_host")}
    if extra:
        lines += ["", "other attributes: " + ", ".join(f"{k} = {_str(v)}" for k, v in extra.items())]
    return lines


def _text_page(title, lines, size=9):
    fig = Figure(figsize=(8.27, 11.69))
    fig.text(0.06, 0.96, title, fontsize=14, weight="bold", va="top")
    wrapped = []
    for ln in lines:
        wrapped += textwrap.wrap(ln, 100, subsequent_indent="      ") or [""]
    fig.text(0.06, 0.93, "\n".join(wrapped[:95]), fontsize=size, va="top", family="monospace")
    return fig


def _has_cycles(tree):
    try:
        return settlement.cycles(tree).sizes["cycle"] >= 2
    except Exception:
        return False


def report(run, path, frame=-1, wall=None, **cycle_kw):
    """Write the multi-page report of a run to ``path`` (PDF); returns the page titles."""
    tree = as_run(run)
    pages = []
    n = n_frames(tree)
    recorded = n and int(tree["contacts"].attrs.get("recorded", 1)) and \
        int(tree["contacts"]["frame_count"].sum()) > 0
    plan = [("Scene summary", lambda: _text_page("Scene summary", scene_summary(tree)))]
    if wall_names(tree) and n_samples(tree):
        plan.append(("Settlement", lambda: figures.settlement_figure(tree, wall, **cycle_kw)))
        if _has_cycles(tree):
            plan.append(("Resilient modulus",
                         lambda: figures.modulus_figure(tree, wall, **cycle_kw)))
    if tree.sizes.get("bond", 0) or tree["events"].sizes.get("event", 0):
        plan += [("Bond failures", lambda: figures.bond_failure_figure(tree)),
                 ("Strain and breakage", lambda: figures.strain_breakage_figure(tree))]
    if n:
        plan.append(("Particle size distribution", lambda: figures.psd_figure(tree, 0, frame)))
    if recorded:
        plan += [("Force chains", lambda: figures.force_chain_figure(tree, frame)),
                 ("Statistics", lambda: figures.statistics_figure(tree, frame))]
    if n:
        plan.append(("Statistics tables", lambda: _tables_page(tree, frame, recorded)))
    with PdfPages(os.fspath(path), metadata={"Title": "BallastDEM run report",
                                             "Creator": "analysis.report"}) as pdf:
        for title, make in plan:
            try:
                fig = make()
                if not fig._suptitle:
                    fig.suptitle(title)
            except Exception as exc:      # one failing page must not lose the report
                fig = _text_page(title, [f"this page could not be made: {type(exc).__name__}: "
                                         f"{exc}"])
            pdf.savefig(fig)
            pages.append(title)
    return pages


def _tables_page(tree, frame, recorded):
    lines = []
    for field in ("velocity", "radius"):
        lines += [f"{field} (frame {frame}):", stats.field_statistics(tree, field, frame)
                  .to_string(float_format=lambda v: f"{v:.4g}"), ""]
    if recorded:
        lines += ["contact normal force magnitude fn:",
                  stats.field_statistics(tree, "fn", frame).to_string(
                      float_format=lambda v: f"{v:.4g}"), ""]
    if n_samples(tree) and wall_names(tree):
        try:
            c = settlement.cycles(tree)
            if c.sizes["cycle"] >= 2:
                fit = settlement.settlement_fit(c)
                lines += [f"settlement fit S = a + b ln N (wall {c.attrs['wall']}): a = "
                          f"{float(fit['a']):.6g} m, b = {float(fit['b']):.6g} m, R^2 = "
                          f"{float(fit['r2']):.4f}, {int(fit['n'])} cycles", "",
                          *settlement.cycle_lines(c), "",
                          c.to_dataframe().to_string(float_format=lambda v: f"{v:.4g}",
                                                     max_rows=30), ""]
        except Exception as exc:
            lines += [f"cycles: not available ({exc})", ""]
    if tree["events"].sizes.get("event", 0):
        m = breakage.failures_by_mode(tree)
        lines += [f"bond failures: {int(m.sum())} ({int(m[0])} tension, {int(m[1])} shear)"]
    out = []
    for block in lines:
        out += block.split("\n")
    return _text_page("Statistics tables", out, size=7)
