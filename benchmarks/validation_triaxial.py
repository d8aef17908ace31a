"""Cyclic triaxial test against the UOW laboratory curves (ballast.md 3.4, 4.2): the validation
of issue 16 (items 3 and 5), and the single-condition machinery check.

``--matrix``: every condition of `CONDITIONS` (and with ``--fouling`` the VCI series of
`FOULING`, implicit fouling `ballast.scenes.sand.implicit_material`) on the calibrated set
(`ballast.scenes.triaxial.CALIBRATED`, unchanged: predicted, not fitted), on the specimen of
``--diameter`` (height 2x; the gradation scaled by ``--scale``) for each ``--seeds``, to
``--cycles``; one run file and one JSON row per run in ``--out``; ``--part K/N`` runs every
N-th. ``--report``: from those, the tables of docs/validation.md (simulated against the
laboratory at N = 10, 100; ln N slope; M_r) and one figure per condition
(`analysis.figures.triaxial_figure` with the laboratory curve beside it) into ``--figures``.

    OMP_NUM_THREADS=1 PYTHONPATH=. python benchmarks/validation_triaxial.py --matrix \
        --fouling --cycles 10 --seeds 1 2 --out /tmp/val --part 1/2   # and 2/2 beside it
    PYTHONPATH=. python benchmarks/validation_triaxial.py --report --out /tmp/val \
        --figures docs/validation

The single condition (below) prints the machinery's checks as well:

Runs one condition of examples/cyclic_triaxial.toml (the full 300 x 600 mm specimen of the
calibrated set, ballast.scenes.triaxial.CALIBRATED, unless ``--reduced``: soft single spheres,
the machinery check), and prints the specimen's porosity, the lateral stress per height band during
the consolidation, the servo's tracking error per cycle, the permanent axial strain at
N = 10 and 100 (where run) beside the laboratory's, the resilient modulus and the CPU time.
Not a test: the full size takes hours of CPU for 100 cycles.

    PYTHONPATH=. python benchmarks/validation_triaxial.py                    # full, 100 cycles
    PYTHONPATH=. python benchmarks/validation_triaxial.py --cycles 10 --frequency 20
    PYTHONPATH=. python benchmarks/validation_triaxial.py --cycles 10 \
        --set triaxial.deviator_max=120e3          # a deviator the sphere specimen carries
    PYTHONPATH=. python benchmarks/validation_triaxial.py --reduced --frequency 5 40
        # the reduced specimen of tests/test_scenes_triaxial.py at 5 and 40 Hz (about a
        # minute each): the numbers of docs/scenes.md "Cyclic triaxial test"
"""
import argparse
import os
import tempfile
import time

import numpy as np

from triaxial_lab import (FOULING, FOULING_CONDITION, LAB, LAB_CURVE, LAB_CURVE_N, LAB_FIT,
                          MODULUS_BAND, lab_key)

#: the reduced specimen of tests/test_scenes_triaxial.py
REDUCED = {"specimen": dict(diameter=0.12, height=0.24, scale=0.7, layers=2, cc=0.3,
                            porosity_target=0.40, compaction_friction=0.1),
           "materials": {"ballast": {"density": 2700.0, "normal_stiffness": 2e5,
                                     "restitution": 0.4, "friction": 0.6,
                                     "rolling_friction": 0.1},
                         "wall": {"density": 7800.0, "normal_stiffness": 2e5,
                                  "restitution": 0.4, "friction": 0.3}},
           "triaxial": dict(confining_pressure=30e3, deviator_min=5e3, deviator_max=25e3)}


#: the ln N slopes b [% per ln N] of the laboratory fits over N = 1-1e3 (None: not fitted)
LAB_SLOPE = {k: (LAB_FIT[k][1] if k in LAB_FIT else None) for k in LAB_CURVE}
#: the conditions of issue 16 item 3: name -> (sigma3' [Pa], q_min [Pa], q_max [Pa], f [Hz]);
#: q_min 45 kPa in every test (the ram stays in contact, dem-triaxial.md 4). The first is the
#: calibration condition, the others are predicted with its parameters
CONDITIONS = {"calibration": (60e3, 45e3, 230e3, 5.0), "sigma3_30": (30e3, 45e3, 230e3, 5.0),
              "sigma3_10": (10e3, 45e3, 230e3, 5.0), "q_370": (60e3, 45e3, 370e3, 5.0),
              "f_20": (60e3, 45e3, 230e3, 20.0)}
#: the order the laboratory gives (more strain first) at N = 10 and 100 (LAB_CURVE)
LAB_ORDER = ("sigma3_10", "q_370", "sigma3_30", "f_20", "calibration")
def matrix_runs(fouling):
    """The runs of `--matrix`: a list of (name, condition dict, VCI or None)."""
    runs = []
    for name, (s3, qmin, qmax, f) in CONDITIONS.items():
        runs.append((name, dict(confining_pressure=s3, deviator_min=qmin, deviator_max=qmax,
                                frequency=f), None))
    if fouling:
        s3, qmin, qmax, f = FOULING_CONDITION
        for vci in FOULING:
            runs.append((f"vci_{vci}", dict(confining_pressure=s3, deviator_min=qmin,
                                            deviator_max=qmax, frequency=f), vci))
    return runs


def run_matrix(a):
    """Run this process's share of the matrix (see the module text)."""
    import copy
    import json
    import sys
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import calibrate_triaxial as ct
    from ballast.scenes.triaxial import default_kind, default_materials
    from ballast.scenes.sand import implicit_material
    spec = dict(ct.REDUCED, diameter=a.diameter, height=2 * a.diameter, scale=a.scale)
    jobs = [(seed, run) for seed in a.seeds for run in matrix_runs(a.fouling)
            if not a.only or run[0] in a.only]
    k, n = (int(v) for v in a.part.split("/"))
    for seed, (name, cond, vci) in jobs[k - 1::n]:
        tag = f"{name}_s{seed}"
        if os.path.exists(os.path.join(a.out, tag + ".json")):
            continue
        mats, kind = default_materials(), default_kind()
        placed = copy.deepcopy(mats)
        for key, v in a.trial.items():      # a calibration candidate (--trial), not the set
            if key in kind:
                kind[key] = v
            else:
                mats["ballast"][key] = v
                if not a.trial_test_only:
                    placed["ballast"][key] = v
        sp, cpu_sp = ct.specimen(kind, placed, spec, seed, a.out)
        if vci is not None:
            mats["ballast"] = implicit_material(mats["ballast"], float(vci))
        r = ct.run_point(sp, mats, a.cycles, os.path.join(a.out, tag + ".h5"), seed,
                         dt_factor=a.dt_factor, condition=cond)
        r.update(name=name, seed=seed, vci=vci, condition=cond, specimen_cpu_s=cpu_sp,
                 diameter=a.diameter, scale=a.scale, dt_factor=a.dt_factor,
                 trial=a.trial, trial_test_only=a.trial_test_only, eps=None)
        import analysis.triaxial as at
        c = at.cycles(os.path.join(a.out, tag + ".h5"))
        r["eps"] = [float(e) for e in c["permanent_axial_strain"].values]
        r["M_r_cycles"] = [float(m) for m in c["resilient_modulus"].values]
        r["tracking"] = [float(e) for e in c["tracking_error"].values]
        with open(os.path.join(a.out, tag + ".json"), "w") as f:
            json.dump(r, f, indent=1, default=float)
        print(f"{tag}: eps_p(1) {100 * r['eps_1']:.2f} %, eps_p({r['cycles']}) "
              f"{100 * r['eps_N']:.2f} %, M_r {r['M_r'] / 1e6:.0f} MPa, tracking max "
              f"{100 * r['tracking_max']:.2f} %, {r['cpu_per_cycle']:.0f} CPU s/cycle",
              flush=True)


def row_from_run(path, name, seed):
    """The `--matrix` row of a run file whose run did not finish (complete cycles only; CPU
    time unknown: NaN); None if no cycle is complete."""
    import analysis.triaxial as at
    try:
        info = at.test_info(path)
        c = at.cycles(path)
    except (OSError, KeyError, ValueError):
        return None
    c = c.isel(cycle=np.nonzero(c["complete"].values)[0])
    if c.sizes["cycle"] == 0:
        return None
    ea = c["permanent_axial_strain"].values
    mr = c["resilient_modulus"].values
    runs = {n: (cond, vci) for n, cond, vci in matrix_runs(True)}
    cond, vci = runs[name]
    return dict(name=name, seed=seed, vci=vci, condition=cond, n_stones=int(info["n_stones"]),
                n_spheres=int(info["n_spheres"]), dt=info["dt"], cycles=int(len(ea)),
                eps=[float(e) for e in ea], eps_1=float(ea[0]), eps_N=float(ea[-1]),
                M_r=float(np.nanmean(mr[1:])) if len(mr) > 1 else float(mr[0]),
                M_r_cycles=[float(m) for m in mr],
                tracking=[float(e) for e in c["tracking_error"].values],
                tracking_max=float(np.nanmax(c["tracking_error"].values)),
                cpu_per_cycle=float("nan"), partial=True)


def ln_slope(eps, n_from=2):
    """The slope b [1 per ln N] of eps = a + b ln N over cycles ``n_from``..end (cycle 1 holds
    the first loading's strain, which the laboratory's ln N fit over 1-1e3 also smooths)."""
    N = np.arange(1, len(eps) + 1)
    m = N >= n_from
    if m.sum() < 2:
        return float("nan")
    return float(np.polyfit(np.log(N[m]), np.asarray(eps)[m], 1)[0])


def report(a):
    """Tables (printed, markdown) and figures of the runs in ``a.out``."""
    import glob
    import json
    rows = [json.load(open(f)) for f in sorted(glob.glob(os.path.join(a.out, "*_s*.json")))]
    have = {(r["name"], r["seed"]) for r in rows}
    for f in sorted(glob.glob(os.path.join(a.out, "*_s*.h5"))):
        # a run cut short (or still running): its complete cycles, no CPU time
        name, _, seed = os.path.basename(f)[:-3].rpartition("_s")
        if (name, int(seed)) not in have and name in dict((n, 0) for n, _, _ in
                                                          matrix_runs(True)):
            r = row_from_run(f, name, int(seed))
            if r is not None:
                rows.append(r)
    if not rows:
        raise SystemExit(f"no runs in {a.out} (run --matrix first)")
    by = {}
    for r in rows:
        by.setdefault(r["name"], []).append(r)

    def at_n(r, n):
        return r["eps"][n - 1] if len(r["eps"]) >= n else float("nan")

    print("| condition | sigma3' / q_max / f | seeds | N run | eps_p(1) sim [%] | lab | "
          "eps_p(10) sim [%] | lab | eps_p(10) - eps_p(1) sim [%] | lab | "
          "eps_p(100) sim [%] | lab | ln N slope, N >= 2, sim / lab fit [% per ln N] | "
          "M_r [MPa] | tracking max [%] | CPU s / cycle |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    means = {}
    for name in list(CONDITIONS) + [n for n in by if n.startswith("vci_")]:
        if name not in by:
            continue
        rs = by[name]
        c = rs[0]["condition"]
        key = lab_key(c["confining_pressure"], c["deviator_max"], c["frequency"])
        lab = LAB_CURVE.get(key)
        e1 = [100 * at_n(r, 1) for r in rs]
        e10 = [100 * at_n(r, 10) for r in rs]
        d10 = [a - b for a, b in zip(e10, e1)]
        e100 = [100 * at_n(r, 100) for r in rs]
        slope = [100 * ln_slope(r["eps"]) for r in rs]
        mr = [r["M_r"] / 1e6 for r in rs]
        means[name] = (np.nanmean(e10), np.nanmean(e100))

        def fmt(v):
            v = [x for x in v if np.isfinite(x)]
            if not v:
                return "-"
            return (f"{np.mean(v):.2f}" + (f" ({min(v):.2f}-{max(v):.2f})" if len(v) > 1
                                           else ""))
        ls = LAB_SLOPE.get(key)
        print(f"| {name} | {key[0]} / {key[1]} / {key[2]} | {len(rs)} | "
              f"{min(r['cycles'] for r in rs)} | {fmt(e1)} | {lab[0] if lab else '-'} | "
              f"{fmt(e10)} | {lab[1] if lab else '-'} | {fmt(d10)} | "
              f"{f'{lab[1] - lab[0]:.1f}' if lab else '-'} | "
              f"{fmt(e100)} | {lab[2] if lab else '-'} | {fmt(slope)} / "
              f"{ls if ls else '-'} | {fmt(mr)} | "
              f"{fmt([100 * r['tracking_max'] for r in rs])} | "
              f"{np.mean([r['cpu_per_cycle'] for r in rs]):.0f} |")
    done = [n for n in LAB_ORDER if n in means]
    if done:
        # at N = 10, or at the last cycle every condition reached if that is earlier
        n_ord = min(10, min(r["cycles"] for n in done for r in by[n]))
        sim = sorted(done, key=lambda n: -np.mean([at_n(r, n_ord) for r in by[n]]))
        print(f"\norder by eps_p({n_ord}), simulated: {' > '.join(sim)}; laboratory (at "
              f"N = 10): {' > '.join(done)}")
    if "vci_0" in by:
        print("\n| VCI [%] | strain ratio to clean at N = 10, simulated | at N = 100 | "
              "laboratory at N = 100 |")
        print("|---|---|---|---|")
        for vci, lab in FOULING.items():
            if f"vci_{vci}" in means:
                r10 = means[f"vci_{vci}"][0] / means["vci_0"][0]
                r100 = means[f"vci_{vci}"][1] / means["vci_0"][1]
                print(f"| {vci} | {r10:.2f} | {r100:.2f} | {lab:.2f} |")
    if a.figures:
        from analysis.figures import triaxial_figure
        os.makedirs(a.figures, exist_ok=True)
        for name, rs in by.items():
            r = rs[0]
            c = r["condition"]
            key = lab_key(c["confining_pressure"], c["deviator_max"], c["frequency"])
            ref = ({"laboratory (Sun et al. 2016)": (LAB_CURVE_N,
                                                     np.array(LAB_CURVE[key]) / 100)}
                   if key in LAB_CURVE and r["vci"] is None else None)
            fig = triaxial_figure(os.path.join(a.out, f"{name}_s{r['seed']}.h5"),
                                  reference=ref, modulus_band=MODULUS_BAND, log_cycles=True)
            fig.suptitle(f"{name}: sigma3' {key[0]} kPa, q {round(c['deviator_min'] / 1e3)}-"
                         f"{key[1]} kPa, {key[2]} Hz" + (f", VCI {r['vci']} % (implicit)"
                                                         if r["vci"] is not None else "")
                         + f"; seed {r['seed']}, {r['n_stones']} stones")
            fig.savefig(os.path.join(a.figures, f"{name}.png"), dpi=90)
            print(f"wrote {os.path.join(a.figures, name + '.png')}")


def run_one(study, frequency, cycles, out):
    from ballast.scenes.study import run_study
    import analysis.triaxial as at
    study = dict(study, triaxial=dict(study["triaxial"], frequency=float(frequency),
                                      cycles=int(cycles)))
    t = time.process_time()
    w = time.time()
    path = run_study(study, output=out, progress=False)
    cpu, wall = time.process_time() - t, time.time() - w
    info = at.test_info(path)
    c = at.cycles(path)
    err = at.lateral_stress_error(path)
    print(f"f = {frequency:g} Hz: {info['n_stones']} stones, porosity {info['porosity']:.3f} "
          f"(target {info.get('porosity_target')}), dt {info['dt']:.3g} s, servo every "
          f"{info['servo']['every']} steps; CPU {cpu:.1f} s, wall {wall:.1f} s "
          "(specimen included unless cached)")
    print("  lateral stress per band / sigma3' - 1 (consolidation, bottom first): "
          + ", ".join(f"{100 * e:+.2f} %" for e in err.values))
    te = c["tracking_error"].values
    print(f"  tracking error RMS(F-L)/(max L - min L) per cycle [%]: "
          + ", ".join(f"{100 * e:.2f}" for e in te) + f"; max {100 * np.nanmax(te):.2f} %"
          f" (of the half amplitude: {200 * np.nanmax(te):.2f} %)")
    ea = c["permanent_axial_strain"].values
    print("  permanent axial strain [%]: " + ", ".join(f"{100 * e:.3f}" for e in ea))
    print("  resilient modulus [MPa]: " + ", ".join(f"{m / 1e6:.1f}" for m in
                                                   c["resilient_modulus"].values))
    key = (round(info["confining_pressure"] / 1e3), round(info["deviator_max"] / 1e3),
           round(frequency))
    lab = LAB.get(key)
    for n, k in ((10, 0), (100, 1)):
        if n <= len(ea):
            ref = f", laboratory {lab[k]:.1f} %" if lab else ""
            print(f"  N = {n}: simulated {100 * ea[n - 1]:.3f} %{ref}")
    return path


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--reduced", action="store_true")
    ap.add_argument("--matrix", action="store_true", help="every condition (module text)")
    ap.add_argument("--fouling", action="store_true", help="--matrix: and the VCI series")
    ap.add_argument("--report", action="store_true", help="tables and figures of --out")
    ap.add_argument("--figures", default=None, help="--report: folder for the figures")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1])
    ap.add_argument("--diameter", type=float, default=0.09, help="--matrix: [m], height 2x")
    ap.add_argument("--scale", type=float, default=0.7, help="--matrix: gradation scale")
    ap.add_argument("--dt-factor", type=float, default=None,
                    help="--matrix: fraction of the stability limit (default: build's)")
    ap.add_argument("--part", default="1/1", metavar="K/N")
    ap.add_argument("--only", nargs="+", default=None, help="--matrix: these runs only")
    ap.add_argument("--trial", nargs="+", default=[], metavar="KEY=VALUE",
                    help="--matrix: a candidate set instead of the calibrated one: stone "
                         "kind keys (n_spheres=16) and stone material keys (friction=1.0)")
    ap.add_argument("--trial-test-only", action="store_true",
                    help="--trial: its material keys in the test only, the specimen placed "
                         "and settled with the calibrated set's (a denser specimen: "
                         "docs/validation.md 'Strength')")
    ap.add_argument("--frequency", type=float, nargs="+", default=[5.0])
    ap.add_argument("--cycles", type=int, default=None)
    ap.add_argument("--out", default=None)
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="as ballast study --set")
    a = ap.parse_args()
    from ballast.scenes.triaxial import default_kind, default_materials
    from calibrate_triaxial import overrides
    try:
        a.trial = overrides(a.trial, dict(default_materials()["ballast"], **default_kind()),
                            "--trial")
    except ValueError as e:
        ap.error(str(e))
    if a.matrix or a.report:
        if not a.out:
            ap.error("--matrix and --report need --out")
        os.makedirs(a.out, exist_ok=True)
        if a.matrix:
            run_matrix(a)
        if a.report:
            report(a)
        return
    from ballast.scenes.study import read_study
    here = os.path.dirname(os.path.abspath(__file__))
    from ballast.scenes.study import apply_overrides
    study = apply_overrides(read_study(os.path.join(here, "..", "examples",
                                                    "cyclic_triaxial.toml")), a.set)
    out = a.out or tempfile.mkdtemp(prefix="triaxial_")
    os.makedirs(out, exist_ok=True)
    if a.reduced:
        study["specimen"].update(REDUCED["specimen"])
        study["materials"] = REDUCED["materials"]
        # the machinery check of docs/scenes.md: soft single spheres, not the calibrated set
        study["specimen"]["kind"] = {"type": "sphere"}
        study["triaxial"].update(REDUCED["triaxial"])
        study["specimen"]["cache"] = os.path.join(out, "reduced_specimen.npz")
    else:
        study["specimen"]["cache"] = os.path.join(out, "full_specimen.npz")
    cycles = a.cycles or (4 if a.reduced else 100)
    for f in a.frequency:
        run_one(study, f, cycles, os.path.join(out, f"triaxial_{f:g}Hz.h5"))


if __name__ == "__main__":
    main()
