"""Figures for notebooks and reports: each function takes a run (path or `open_run` tree)
and returns a `matplotlib.figure.Figure` (made without pyplot, so nothing is shown or kept
open behind your back; in a notebook the returned Figure displays itself).

>>> fig = settlement_figure("run.h5", wall="sleeper")           # doctest: +SKIP
>>> fig.savefig("settlement.png")                                 # doctest: +SKIP
"""
from __future__ import annotations

import numpy as np

from ballast.runfile.extras import require

require("report", "matplotlib")   # the message names the extra when it is missing
from matplotlib.figure import Figure  # noqa: E402

from . import breakage, forcechains, fragments, settlement, stats
from .io import as_run


def _fig(ncols=1, size=(6.4, 4.2)):
    fig = Figure(figsize=size, layout="constrained")
    axes = [fig.add_subplot(1, ncols, k + 1) for k in range(ncols)]
    return fig, axes if ncols > 1 else axes[0]


def _empty(ax, text):
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes)
    ax.set_xticks([])
    ax.set_yticks([])


def settlement_figure(run, wall=None, **cycle_kw):
    """Settlement [mm] vs time, and permanent settlement vs load cycle N with the fit
    S = a + b ln N (coefficients in the legend; fitted to the complete cycles, an incomplete
    one drawn as an open marker labelled so)."""
    tree = as_run(run)
    fig, (a1, a2) = _fig(2, (10, 4))
    s = settlement.settlement(tree, wall)
    a1.plot(s["time"].values, 1e3 * s.values, lw=0.8)
    a1.set(xlabel="time [s]", ylabel="settlement [mm]",
           title=f"wall '{s.attrs['wall']}', zero at the {s.attrs['zero']}", )
    a1.title.set_fontsize(8)
    c = settlement.cycles(tree, wall, **cycle_kw)
    done = c["complete"].values
    if int(done.sum()) >= 2:
        fit = settlement.settlement_fit(c)
        N = c["cycle"].values
        a2.semilogx(N[done], 1e3 * c["permanent"].values[done], "o", ms=3, label="permanent")
        _incomplete(a2, N, 1e3 * c["permanent"].values, done, semilog=True)
        N = N[done]
        nn = np.geomspace(N.min(), N.max(), 100)
        a, b = float(fit["a"]), float(fit["b"])
        a2.semilogx(nn, 1e3 * (a + b * np.log(nn)), "-",
                    label=f"S = {1e3 * a:.4g} + {1e3 * b:.4g} ln N [mm]\n"
                          f"R² = {float(fit['r2']):.4f}")
        a2.legend()
        a2.set(xlabel="load cycle N", ylabel="permanent settlement [mm]")
    else:
        _empty(a2, "fewer than 2 complete load cycles")
    return fig


def _incomplete(ax, N, y, done, semilog=False):
    """Incomplete cycles as open markers, labelled, so they are never read as complete."""
    bad = ~done & np.isfinite(y)
    if bad.any():
        (ax.semilogx if semilog else ax.plot)(N[bad], y[bad], "o", mfc="none", ms=5,
                                              color="tab:red", label="incomplete cycle")
        ax.legend()


def modulus_figure(run, wall=None, **cycle_kw):
    """Resilient modulus [MPa] and resilient displacement [mm] per complete load cycle (an
    incomplete one as an open marker, labelled so)."""
    c = settlement.cycles(run, wall, **cycle_kw)
    fig, (a1, a2) = _fig(2, (10, 4))
    done = c["complete"].values
    if not done.any():
        _empty(a1, "no complete load cycles")
        _empty(a2, "no complete load cycles")
        return fig
    N = c["cycle"].values
    if np.all(np.isfinite(c["modulus"].values[done])):
        y, label = 1e-6 * c["modulus"].values, "resilient modulus [MPa]"
    else:
        y, label = 1e-6 * c["stiffness"].values, "resilient stiffness [MN/m]"
    a1.plot(N[done], y[done], "o-", ms=3)
    _incomplete(a1, N, y, done)
    a1.set(ylabel=label)
    a1.set(xlabel="load cycle N", title=f"area {c.attrs['area']:.4g} m², depth "
           f"{c.attrs['depth']:.4g} m")
    a2.plot(N[done], 1e3 * c["resilient"].values[done], "o-", ms=3)
    _incomplete(a2, N, 1e3 * c["resilient"].values, done)
    a2.set(xlabel="load cycle N", ylabel="resilient displacement [mm]")
    return fig


def strain_breakage_figure(run, axis="z", top=None, bottom=None):
    """Broken-bond fraction [%] vs axial strain [%]."""
    fig, ax = _fig()
    if breakage.n_bonds(run) == 0:
        _empty(ax, "no bonds in this run")
        return fig
    bf = breakage.broken_fraction_vs_strain(run, axis, top, bottom)
    ax.plot(100 * bf["axial_strain"].values, 100 * bf.values, "o-", ms=3)
    ax.set(xlabel="axial strain [%]", ylabel="broken bonds [%]",
           title=f"{bf.attrs['n_bonds']} bonds")
    return fig


def bond_failure_figure(run):
    """Cumulative bond failures vs time by mode, and counts per mode."""
    fig, (a1, a2) = _fig(2, (10, 4))
    bf = breakage.bond_failures(run)
    t = bf["time"].values
    for key in ("total", "tension", "shear"):
        a1.step(t, bf[key].values, where="post", label=key)
    a1.legend()
    a1.set(xlabel="time [s]", ylabel="broken bonds")
    m = breakage.failures_by_mode(run)
    a2.bar(m["mode"].values, m.values, color=["tab:orange", "tab:green"])
    a2.set(ylabel="broken bonds", title="by failure mode")
    return fig


def psd_figure(run, initial=0, final=-1):
    """Particle size distributions (percent passing by mass vs size [mm]) before and after,
    with the boundary of maximum breakage and the BBI."""
    fig, ax = _fig()
    fi, ff = fragments.fragments(run, initial), fragments.fragments(run, final)
    d = np.concatenate([fi["size"].values, ff["size"].values])
    if d.size == 0:
        _empty(ax, "no particles")
        return fig
    sieves = np.geomspace(0.075e-3, 2 * d.max(), 300)
    for fr, label in ((initial, "before"), (final, "after")):
        p = fragments.size_distribution(run, fr, sieves)
        ax.semilogx(1e3 * sieves, p.values, label=f"{label} (frame {p.attrs['frame']})",
                    drawstyle="steps-post")
    bbi = fragments.breakage_index(run, initial, final)
    dm = bbi.attrs["d_max"]
    ax.semilogx([0.075, 1e3 * dm], [0, 100], "k--", lw=0.8, label="maximum-breakage boundary")
    ax.set(xlabel="size [mm]", ylabel="passing [%]", title=f"BBI = {float(bbi['BBI']):.4f}")
    ax.legend()
    return fig


def force_chain_figure(run, frame=-1, plane="xz", angle=45.0, min_length=3):
    """Force network projected on a plane: every contact in grey, chain links in colour with
    width proportional to the normal force."""
    from matplotlib.collections import LineCollection
    tree = as_run(run)
    fig, ax = _fig(size=(6.4, 5.2))
    ax_ = ["xyz".index(plane[0]), "xyz".index(plane[1])]
    g = forcechains.force_network(tree, frame)
    pos = np.array([[g.nodes[n]["x"], g.nodes[n]["y"], g.nodes[n]["z"]] for n in g.nodes])
    if len(pos) == 0:
        _empty(ax, "no spheres")
        return fig
    ax.scatter(pos[:, ax_[0]], pos[:, ax_[1]], s=2, c="0.7")
    segs = [pos[[a, b]][:, ax_] for a, b in g.edges]
    if segs:
        ax.add_collection(LineCollection(segs, colors="0.75", linewidths=0.5))
    e = forcechains.chain_edges(tree, frame, angle, min_length)
    if e.sizes["edge"]:
        f = e["force"].values
        cs = [pos[[a, b]][:, ax_] for a, b in zip(e["i"].values, e["j"].values)]
        lc = LineCollection(cs, array=f, cmap="plasma", linewidths=0.5 + 3.5 * f / f.max())
        ax.add_collection(lc)
        fig.colorbar(lc, ax=ax, label="normal force [N]")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set(xlabel=f"{plane[0]} [m]", ylabel=f"{plane[1]} [m]",
           title=f"force chains ({int(e['chain'].max()) + 1 if e.sizes['edge'] else 0}), "
                 f"frame {e.attrs['frame']}")
    return fig


def statistics_figure(run, frame=-1):
    """Distribution of contact normal forces f/<f> (log scale) and of sphere speeds (counts
    on a log scale)."""
    fig, (a1, a2) = _fig(2, (10, 4))
    cs = stats.contact_force_statistics(run, frame)
    if int(cs["count"]):
        a1.semilogy(cs["f_over_mean"].values, np.where(cs["pdf"] > 0, cs["pdf"], np.nan), "o-",
                    ms=3)
        a1.set(xlabel="f / <f>", ylabel="probability density",
               title=f"{int(cs['count'])} contacts, <f> = {float(cs['mean']):.3g} N")
    else:
        _empty(a1, "no contacts recorded")
    tree = as_run(run)
    v = tree["velocity"].isel(frame=frame).values
    if v.size:
        # counts on a log scale: a few fast spheres (a rattler, a stone breaking off) set the
        # range and would leave the bulk in one bar of a linear plot
        a2.hist(np.linalg.norm(v, axis=1), bins=30, log=True)
    a2.set(xlabel="speed [m/s]", ylabel="spheres (log scale)")
    return fig


def crushing_figure(run):
    """Axial stress [kPa, or MPa above 1 MPa] vs axial strain [%] of a platen crushing test
    (`analysis.crushing.crushing_metrics`), the peak after the seat marked, and the bonds
    broken so far vs strain."""
    from . import crushing
    m = crushing.crushing_metrics(run)
    fig, (a1, a2) = _fig(2, (10, 4))
    e, s = 100 * m["strain"].values, m["stress"].values
    big = s.size and np.nanmax(np.abs(s)) >= 1e6
    f, unit = (1e-6, "MPa") if big else (1e-3, "kPa")
    a1.plot(e, f * s, lw=0.9)
    try:
        p = crushing.peak_stress(run)
        a1.plot([100 * p.attrs["strain"]], [f * float(p)], "o", mfc="none", color="tab:red",
                label=f"peak {f * float(p):.4g} {unit} at {100 * p.attrs['strain']:.3g} %")
        a1.legend()
    except ValueError:
        pass
    a1.axvline(0, color="0.6", lw=0.6, ls=":")
    a1.set(xlabel="axial strain [%]", ylabel=f"axial stress [{unit}]")
    a2.plot(e, m["broken_bonds"].values, lw=0.9, color="tab:orange")
    a2.set(xlabel="axial strain [%]", ylabel="broken bonds")
    if e.size and np.nanmax(e) > 0:
        # the test is read from the seat on: the approach before it only squeezes the axis
        lo = -0.1 * np.nanmax(e)
        for ax in (a1, a2):
            ax.set_xlim(lo, 1.02 * np.nanmax(e))
        shown = f * s[e >= lo]
        if shown.size and np.nanmax(shown) > 0:
            a1.set_ylim(min(0.0, float(np.nanmin(shown))), 1.08 * float(np.nanmax(shown)))
    return fig


def triaxial_figure(run, reference=None, modulus_band=None, log_cycles=False):
    """Permanent axial and volumetric strain [%] and resilient modulus [MPa] per load cycle
    of a cyclic triaxial test (`analysis.triaxial.cycles`; an incomplete cycle as an open
    marker, labelled so).

    ``reference``: laboratory curves to draw beside the simulated one, a dict of label ->
    ``(N, permanent axial strain [1])`` (arrays or sequences; drawn as dashed lines with
    markers); ``modulus_band``: a published range of M_r, ``(low, high)`` [Pa], shaded;
    ``log_cycles``: N on a log axis (the laboratory's ln N fits are straight there).

    >>> fig = triaxial_figure(path, reference={"Sun et al. 2016": ([1, 10, 100],
    ...                                                            [0.003, 0.010, 0.025])})
    ... # doctest: +SKIP
    """
    from . import triaxial
    c = triaxial.cycles(run)
    fig, (a1, a2) = _fig(2, (10, 4))
    N, done = c["cycle"].values, c["complete"].values
    if not done.any():
        _empty(a1, "no complete load cycles")
        _empty(a2, "no complete load cycles")
        return fig
    plot1 = a1.semilogx if log_cycles else a1.plot
    ea = 100 * c["permanent_axial_strain"].values
    ev = 100 * c["permanent_volumetric_strain"].values
    plot1(N[done], ea[done], "o-", ms=3, label="axial (simulated)")
    if np.isfinite(ev[done]).any():
        plot1(N[done], ev[done], "s--", ms=3, label="volumetric (simulated)")
    for label, (rn, re) in (reference or {}).items():
        rn, re = np.asarray(rn, float), 100 * np.asarray(re, float)
        plot1(rn, re, "k^--" if len(rn) < 10 else "k--", ms=5, lw=0.9, mfc="none",
              label=f"axial, {label}")
    _incomplete(a1, N, ea, done, semilog=log_cycles)
    a1.legend(fontsize="small")
    a1.set(xlabel="load cycle N", ylabel="permanent strain [%]",
           title=f"zero at the {c.attrs['zero']}")
    m = 1e-6 * c["resilient_modulus"].values
    (a2.semilogx if log_cycles else a2.plot)(N[done], m[done], "o-", ms=3, label="simulated")
    if modulus_band is not None:
        a2.axhspan(1e-6 * modulus_band[0], 1e-6 * modulus_band[1], color="0.85",
                   label="published range", zorder=0)
        a2.legend(fontsize="small")
    _incomplete(a2, N, m, done, semilog=log_cycles)
    a2.set(xlabel="load cycle N", ylabel="resilient modulus M_r [MPa]")
    return fig
