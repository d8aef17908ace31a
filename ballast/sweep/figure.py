"""The summary figure of a sweep: each output against each parameter (matplotlib).

One panel per (output, parameter): rows are outputs, columns parameters. On a grid, each panel
draws the output against its parameter with one line per combination of the other parameters
(up to 6; beyond that their mean with a min-max band); on a Latin hypercube, one dot per
sample. Several seeds are averaged, with their min-max range shaded. An output with dimensions
of its own (a time series) is shown by its mean over them, said in the axis label.
"""
from __future__ import annotations

import itertools

import numpy as np

__all__ = ["summary_figure", "plottable_outputs"]

MAX_LINES = 6


def plottable_outputs(ds, sweep):
    """Numeric data variables that hold outputs (not status, error, run_file, wall_time)."""
    skip = {"status", "error", "run_file", "wall_time"}
    return [v for v in ds.data_vars if v not in skip
            and np.issubdtype(ds[v].dtype, np.number) and set(sweep.dims) <= set(ds[v].dims)]


def _label(da, name):
    u = da.attrs.get("units")
    return f"{name} [{u}]" if u else name


def summary_figure(ds, sweep, path=None):
    """Draw (and with ``path`` save as PNG) the summary figure; returns the Figure."""
    from ..runfile.extras import require
    matplotlib = require("sweep", "matplotlib")
    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    outs = plottable_outputs(ds, sweep)
    pars = [p.name for p in sweep.parameters]
    nr, nc = max(1, len(outs)), len(pars)
    fig = Figure(figsize=(3.6 * nc, 2.8 * nr), layout="constrained")
    if not outs:
        ax = fig.add_subplot(1, 1, 1)
        ax.axis("off")
        ax.text(0.5, 0.5, "no numeric outputs to show", ha="center", va="center")
    for r, v in enumerate(outs):
        da = ds[v]
        extra = [d for d in da.dims if d not in sweep.dims]
        ylab = _label(da, v) + (f"\n(mean over {', '.join(extra)})" if extra else "")
        if extra:
            da = da.mean(extra)
        lo, hi, mid = da.min("seed"), da.max("seed"), da.mean("seed")
        for c, p in enumerate(pars):
            ax = fig.add_subplot(nr, nc, r * nc + c + 1)
            x = ds[p]
            xv, ticks = _positions(x.values)
            if sweep.sampling == "grid":
                _grid_panel(ax, mid, lo, hi, p, [q for q in pars if q != p], xv, ds)
            else:
                ax.plot(xv, mid.values, "o", ms=4)
                if ds.sizes["seed"] > 1:
                    ax.vlines(xv, lo.values, hi.values, alpha=0.4)
            if ticks is not None:
                ax.set_xticks(np.arange(len(ticks)), ticks)
            if r == nr - 1:
                ax.set_xlabel(_label(x, p))
            if c == 0:
                ax.set_ylabel(ylab)
            ax.grid(alpha=0.3)
    n_ok = int((ds["status"] == "ok").sum())
    fig.suptitle(f"{ds.attrs.get('title', 'sweep')}: {n_ok} of {ds['status'].size} points"
                 + (f", {ds.sizes['seed']} seeds (mean, min-max shaded)"
                    if ds.sizes["seed"] > 1 else ""))
    if path is not None:
        fig.savefig(path, dpi=100)
    return fig


def _positions(values):
    """Numeric x positions; strings and booleans become categories."""
    if np.issubdtype(values.dtype, np.number):
        return values, None
    cats = list(dict.fromkeys(values.tolist()))
    return np.array([cats.index(v) for v in values.tolist()]), [str(c) for c in cats]


def _grid_panel(ax, mid, lo, hi, p, others, xv, ds):
    order = np.argsort(xv, kind="stable")
    if not others:
        ax.plot(xv[order], mid.values[order], "o-", ms=4)
        if ds.sizes["seed"] > 1:
            ax.fill_between(xv[order], lo.values[order], hi.values[order], alpha=0.25)
        return
    combos = list(itertools.product(*[range(ds.sizes[q]) for q in others]))
    if len(combos) <= MAX_LINES:
        for combo in combos:
            sel = dict(zip(others, combo))
            y = mid.isel(sel).transpose(p).values
            lab = ", ".join(f"{q}={_short(ds[q].values[i])}" for q, i in sel.items())
            line, = ax.plot(xv[order], y[order], "o-", ms=4, label=lab)
            if ds.sizes["seed"] > 1:
                ax.fill_between(xv[order], lo.isel(sel).transpose(p).values[order],
                                hi.isel(sel).transpose(p).values[order], alpha=0.2,
                                color=line.get_color())
        ax.legend(fontsize=6)
    else:
        y = mid.mean(others).transpose(p).values
        ax.plot(xv[order], y[order], "o-", ms=4, label=f"mean over {', '.join(others)}")
        ax.fill_between(xv[order], lo.min(others).transpose(p).values[order],
                        hi.max(others).transpose(p).values[order], alpha=0.25)
        ax.legend(fontsize=6)


def _short(v):
    return f"{v:.4g}" if isinstance(v, (float, np.floating)) else str(v)
