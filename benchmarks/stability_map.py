"""Stability map: largest stable dt / T_bc for a single contact, a column and a dense packing.

For each configuration (see `ballast.stability_map`), law (linear, Hertz-Mindlin), restitution
e in {0.1, 0.5, 0.9} and, for the linear law, stiffness ratio rns in {0.5, 1, 2}, the largest
stable time step is found by bisection on the blow-up criterion (to 2 %), and compared with the
default rule (ballast/timestep.py: T/50 over the normal, tangential and rolling modes, capped at
SAFETY = 0.1 of the single-contact Verlet limit).

Writes docs/stability_map.png (the chart) and docs/stability_map.json (every number), and prints
a table. The smallest margin dt*/dt_rule over the map is the rule's safety factor.

    python benchmarks/stability_map.py            # the full map (about 2 minutes on one core)
    python benchmarks/stability_map.py --quick    # e = 0.5, rns = 1 only
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

from tqdm import tqdm

from ballast.stability_map import threshold

HERE = os.path.dirname(os.path.abspath(__file__))
DOCS = os.path.join(HERE, "..", "docs")
KINDS = ("single", "column", "packing")
ES = (0.1, 0.5, 0.9)
RNS = (0.5, 1.0, 2.0)


def cases(quick):
    es, rs = ((0.5,), (1.0,)) if quick else (ES, RNS)
    for kind in KINDS:
        for e in es:
            for rns in rs:
                yield kind, "linear", e, rns
            yield kind, "hertz", e, None


def chart(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2), sharey=True)
    for ax, kind in zip(axes, KINDS):
        sel = [r for r in rows if r["kind"] == kind]
        for rns, mk in zip(RNS, "os^"):
            pts = sorted((r["e"], r["ratio"], r["dt_rule"] / r["t_bc"]) for r in sel
                         if r["law"] == "linear" and r["rns"] == rns)
            if pts:
                ax.plot([p[0] for p in pts], [p[1] for p in pts], mk + "-",
                        label=f"linear, rns = {rns:g}: limit")
                ax.plot([p[0] for p in pts], [p[2] for p in pts], mk + ":", color="grey",
                        alpha=0.7)
        pts = sorted((r["e"], r["ratio"], r["dt_rule"] / r["t_bc"]) for r in sel
                     if r["law"] == "hertz")
        if pts:
            ax.plot([p[0] for p in pts], [p[1] for p in pts], "kD-", label="Hertz: limit")
            ax.plot([p[0] for p in pts], [p[2] for p in pts], "kD:", alpha=0.5,
                    label="default rule (dotted)")
        ax.set_yscale("log")
        ax.set_title(kind)
        ax.set_xlabel("restitution e [-]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("dt / T_bc [-]")
    axes[0].legend(fontsize=7)
    worst = min(r["margin"] for r in rows)
    fig.suptitle(f"Largest stable dt (solid) and the default rule (dotted); smallest margin "
                 f"x{worst:.1f}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--steps", type=int, default=2000, help="steps per trial")
    p.add_argument("--out", default=DOCS)
    a = p.parse_args(argv)
    rows = []
    t0 = time.perf_counter()
    todo = list(cases(a.quick))
    for kind, law, e, rns in tqdm(todo, desc="stability map"):
        r = threshold(kind, law, e, rns if rns is not None else 1.0, steps=a.steps)
        rows.append(dict(kind=kind, law=law, e=e, rns=rns, **{k: float(v) for k, v in r.items()}))
    print(f"{'config':8s} {'law':6s} {'e':>4s} {'rns':>4s} {'dt*/T_bc':>9s} {'rule/T_bc':>9s} "
          f"{'margin':>7s} {'dt*/dt_crit1':>12s}")
    for r in rows:
        print(f"{r['kind']:8s} {r['law']:6s} {r['e']:4.1f} "
              f"{'-' if r['rns'] is None else format(r['rns'], '4.1f'):>4s} {r['ratio']:9.4f} "
              f"{r['dt_rule'] / r['t_bc']:9.4f} {r['margin']:7.1f} "
              f"{r['dt_star'] / r['dt_crit']:12.3f}")
    worst = min(rows, key=lambda r: r["margin"])
    print(f"smallest margin dt*/dt_rule = {worst['margin']:.2f} ({worst['kind']}, {worst['law']}, "
          f"e = {worst['e']}, rns = {worst['rns']}); {time.perf_counter() - t0:.0f} s")
    os.makedirs(a.out, exist_ok=True)
    suffix = "_quick" if a.quick else ""
    with open(os.path.join(a.out, f"stability_map{suffix}.json"), "w") as f:
        json.dump(dict(steps=a.steps, rows=rows), f, indent=1)
    chart(rows, os.path.join(a.out, f"stability_map{suffix}.png"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
