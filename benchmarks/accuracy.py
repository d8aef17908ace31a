"""Speed-accuracy charts (docs/accuracy.md): what each modelling choice buys for what it costs.

(a) ``dt``: realised restitution error and contact-duration error of a binary collision
    (tests/impact.py's driver, g = 0, averaged over landing phases) against dt/T_bc, and the
    CPU time per simulated second of a 300-sphere settling bed at each dt.
(b) stones: porosity of a poured bed, angle of repose of a collapsed column and settlement of a
    bed whose floor vibrates for a set number of cycles, against the cost of the run, for single
    spheres with rolling friction mu_r (the shape surrogate) and clumps of 3, 4, 8, 12, 20
    spheres from the shape library (ballast.shapes.stone), and 32 as the reference; 4 to 8
    seeds per point (STONE_PLAN), mean and standard error.
(c) skin: CPU time and neighbour-list builds of the settling bed against the Verlet skin (the
    trajectories are checked to be bitwise identical: the skin only changes the cost).

From each, the default is the cheapest setting within 2 % of the converged answer (for (b):
the cheapest clump shown within 2 % of the 32-sphere mean at 90 % confidence, `choose_stones`,
ballast/check.py SPHERES_PER_STONE). Writes
docs/accuracy_dt.png, docs/accuracy_stones.png, docs/accuracy_skin.png, docs/accuracy.json.

    python benchmarks/accuracy.py            # the short default: (a)+(c) a few minutes on one
                                             # core, (b) about 60 CPU min, 2 workers
    python benchmarks/accuracy.py --only stones --workers 2
    python benchmarks/accuracy.py --only stones --merge --plan "20,32:7-8" --log pts.jsonl
                                             # add seeds to the stored points
    python benchmarks/accuracy.py --plot-only --merge-log pts.jsonl  # points of a stopped run
    python benchmarks/accuracy.py --full     # finer grids, more phases, bigger beds
    python benchmarks/accuracy.py --only dt,skin
    python benchmarks/accuracy.py --plot-only  # redraw from docs/accuracy.json
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numpy as np
from tqdm import tqdm

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))

import ballast                                         # noqa: E402
from ballast.scene import ConstantVelocity, Sinusoid   # noqa: E402
from impact import collision, closed_form              # noqa: E402

DOCS = os.path.join(HERE, "..", "docs")
R, RHO, K, G = 0.01, 2600.0, 1e5, 9.81


# ------------------------------------------------------------------------------ beds
def stone_templates(spheres, seed, count=3):
    """``count`` stones of ``spheres`` spheres from the shape library (elongation and flatness
    0.7), each scaled to the volume of a sphere of radius 0.8, 0.9, 1.0 R (the radii of the
    single-sphere beds), so every stone model fills the same solid volume."""
    from ballast.clumps import ClumpTemplate
    from ballast.shapes import stone
    out = []
    for k, r in enumerate(np.linspace(0.8, 1.0, count) * R):
        t = stone(spheres, 0.7, 0.7, 0.04, seed=1000 * seed + 37 * spheres + k)
        v = ClumpTemplate(t.centers, t.radii, resolution=20).volume()
        f = (4 / 3 * math.pi * r ** 3 / v) ** (1 / 3)
        # 20 cells per smallest radius: volume and inertia within 2e-3 / 4e-3 (docs/clumps.md)
        out.append(ClumpTemplate(t.centers * f, t.radii * f, name=f"stone{spheres}_{k}",
                                 resolution=20))
    return out


def bed_scene(n, mur=0.0, e=0.5, mu=0.5, seed=3, width=None, gate=False, spheres=1):
    """``n`` stones on a loose lattice above a floor in a box of planes.

    ``spheres=1``: single spheres (radii 0.8-1.0 R) with rolling friction ``mur``; otherwise
    clumps of ``spheres`` spheres (`stone_templates`, randomly turned, no rolling friction).
    ``gate=True`` makes the wall x = width a gate that opens (moves away at 2 m/s), so the
    column collapses into a heap on a long floor."""
    rng = np.random.default_rng(seed)
    L = width or 6 * 2.2 * R
    tmpl = stone_templates(spheres, seed) if spheres > 1 else None
    pitch = 2.2 * R if tmpl is None else 2.05 * max(t.bounding_radius() for t in tmpl)
    side = int(L // pitch) if tmpl is not None else int(round(L / pitch))
    layers = int(math.ceil(n / side ** 2))
    kz, ky, kx = np.meshgrid(np.arange(layers), np.arange(side), np.arange(side), indexing="ij")
    c = (np.stack([kx, ky, kz], -1).reshape(-1, 3)[:n] + 0.5) * pitch
    c += rng.uniform(-0.05, 0.05, c.shape) * R
    s = ballast.Scene(gravity=(0, 0, -G))
    s.add_material("stone", density=RHO, normal_stiffness=K, restitution=e, friction=mu,
                   rolling_friction=mur if tmpl is None else 0.0)
    if tmpl is None:
        s.add_spheres(c, R * rng.uniform(0.8, 1.0, n), "stone")
    else:
        from scipy.spatial.transform import Rotation
        ti = [s.add_template(t) for t in tmpl]
        q = Rotation.random(n, random_state=seed).as_quat()[:, [3, 0, 1, 2]]
        for k in range(n):
            s.add_clump(ti[k % len(ti)], c[k], q[k], "stone")
    s.add_plane((0, 0, 0), (0, 0, 1), "stone", name="floor")
    s.add_plane((0, 0, 0), (1, 0, 0), "stone", name="x0")
    s.add_plane((0, 0, 0), (0, 1, 0), "stone", name="y0")
    s.add_plane((0, L, 0), (0, -1, 0), "stone", name="y1")
    s.add_plane((L, 0, 0), (-1, 0, 0), "stone", name="x1",
                motion=ConstantVelocity((2.0, 0, 0)) if gate else None)
    return s, L


def solid_fraction(sim, L, n_pts=200_000, seed=0):
    """Solid fraction [-] of the bed away from walls (2 R) and surface (3 R), Monte Carlo
    (clump members are spheres of the sphere arrays: the union is what is sampled)."""
    from scipy.spatial import cKDTree
    x, r = sim.spheres.position, sim.spheres.radius
    top = np.quantile(x[:, 2], 0.9)
    lo = np.array([2 * R, 2 * R, 2 * R])
    hi = np.array([L - 2 * R, L - 2 * R, top - 3 * R])
    if hi[2] <= lo[2]:                 # bed too thin (or not settled) for a bulk region
        return float("nan")
    p = np.random.default_rng(seed).uniform(lo, hi, (n_pts, 3))
    # up to 24 nearest centres: a point in a big member may lie nearer small members' centres
    d, idx = cKDTree(x).query(p, k=min(24, len(x)))
    inside = np.any(d < r[idx], axis=1)
    return float(inside.mean())


def run_porosity(n, mur, settle_time, spheres=1, seed=3, width=None):
    s, L = bed_scene(n, mur, spheres=spheres, seed=seed, width=width)
    sim = ballast.Simulation(s, progress=False)
    t0 = time.process_time()
    sim.run(time=settle_time)
    cost = time.process_time() - t0
    return dict(porosity=1 - solid_fraction(sim, L), cost=cost, sim=sim, L=L)


def run_repose(n, mur, t_run, spheres=1, seed=3, settle_time=0.15):
    """Column collapse: the gate opens, the heap's slope is fitted on its surface profile."""
    width = 5 * 2.2 * R
    s, L = bed_scene(n, mur, width=width, gate=True, spheres=spheres, seed=seed)
    # a long floor beyond the gate: the floor plane is infinite; no far wall
    sim = ballast.Simulation(s, progress=False)
    gate = sim._core
    t0 = time.process_time()
    # settle in the closed box first: the gate stands still until then
    gate.set_wall_motion(4, 0, np.zeros(7))
    sim.run(time=settle_time)
    motion = ConstantVelocity((2.0, 0, 0))
    gate.set_wall_motion(4, motion.kind, np.ascontiguousarray(motion.params()))
    sim.run(time=t_run)
    cost = time.process_time() - t0
    x = sim.spheres.position
    bins = np.arange(0, x[:, 0].max() + 2 * R, 2 * R)
    idx = np.digitize(x[:, 0], bins)
    prof = np.array([(bins[k - 1] + R, x[idx == k, 2].max()) for k in np.unique(idx)])
    h = prof[:, 1]
    sel = (h > 0.2 * h.max()) & (h < 0.8 * h.max()) & (prof[:, 0] > 0)
    if sel.sum() < 3:
        return dict(repose=float("nan"), cost=cost)
    slope = np.polyfit(prof[sel, 0], h[sel], 1)[0]
    return dict(repose=float(math.degrees(math.atan(abs(slope)))), cost=cost)


def run_settlement(n, mur, settle_time, cycles, freq=20.0, amp=5e-4, spheres=1, seed=3,
                   width=None):
    """Porosity of the settled bed, then the loss of bed height [relative] after ``cycles``
    vertical floor oscillations of ``amp`` [m] at ``freq`` [Hz] (peak acceleration 0.8 g),
    the bed then resting on the floor again."""
    out = run_porosity(n, mur, settle_time, spheres=spheres, seed=seed, width=width)
    sim = out["sim"]
    h0 = float(np.quantile(sim.spheres.position[:, 2], 0.9))
    t1 = sim.time
    # the floor starts oscillating from its rest position (phase chosen so its offset is
    # continuous); contact history is kept
    motion = Sinusoid((0, 0, amp), freq, phase=(-2 * math.pi * freq * t1) % (2 * math.pi))
    sim._core.set_wall_motion(0, motion.kind, np.ascontiguousarray(motion.params()))
    t0 = time.process_time()
    sim.run(time=cycles / freq)
    sim._core.set_wall_motion(0, 0, np.zeros(7))
    sim.run(time=0.05)
    cost = out["cost"] + time.process_time() - t0
    h1 = float(np.quantile(sim.spheres.position[:, 2], 0.9))
    return dict(settlement=(h0 - h1) / h0, cost=cost, porosity=out["porosity"],
                porosity_cost=out["cost"], spheres_total=int(sim.n_spheres), dt=float(sim.dt))


# ------------------------------------------------------------------------------ (a) dt
def chart_dt(full):
    fac = (0.1, 0.05, 0.02, 0.01, 0.005) if not full else (0.1, 0.05, 1 / 30, 0.02, 0.01,
                                                           0.005, 0.0025)
    phases = np.linspace(0.05, 0.95, 5 if not full else 11)
    es = (0.2, 0.5, 0.9)
    rows = []
    for e in es:
        ref = closed_form(e, 1e5, 0.5 * RHO * 4 / 3 * math.pi * 0.01 ** 3, 1.0)
        for f in tqdm(fac, desc=f"(a) e = {e}"):
            de, dT = [], []
            for p in phases:
                out = collision(e, phase=p, dt_factor=f / 0.02)
                de.append(out["e"] - e)
                dT.append(out["steps"] * out["dt"] / ref["T"] - 1)
            rows.append(dict(e=e, dt_over_T=f, e_err=float(np.mean(np.abs(de))),
                             e_err_max=float(np.max(np.abs(de))),
                             T_err=float(np.mean(np.abs(dT)))))
    # cost: wall time per simulated second of a settling bed at each dt
    s, _ = bed_scene(300, 0.1)
    base = ballast.Simulation(s, progress=False)
    t_bc = base.timestep.contact_time
    base.run(time=0.1)                 # into contact first, so the timing is of a bed
    ck = base.checkpoint_state()
    cost = {}
    for f in fac:
        dt = f * t_bc
        sim = _restart(s, ck, dt)
        n = max(200, int(0.01 / dt))
        t0 = time.process_time()
        sim.run(steps=n)
        cost[f] = (time.process_time() - t0) / (n * dt)
    for r in rows:
        r["wall_per_sim_s"] = cost[r["dt_over_T"]]
    return rows


def _restart(scene, ck, dt, **kw):
    st = {k: np.array(ck[k]) for k in ("x", "v", "w", "f", "t", "fext")}
    hist = {k: np.ascontiguousarray(ck[k]) for k in ("pair_i", "pair_j", "pair_history",
                                                     "wall_sphere", "wall_index", "wall_key",
                                                     "wall_history")}
    hist["wall_index"] = hist["wall_index"].astype(np.int32)
    return ballast.Simulation(scene, dt=dt, force_dt=True, progress=False,
                              _restart={**st, "history": hist, "time": 0.0, "step": 0}, **kw)


# ------------------------------------------------------------------------------ (c) skin
def chart_skin(full, repeat=5):
    """CPU time of the process (best of ``repeat`` interleaved passes: the machine is shared,
    and CPU time is less disturbed by other tenants than wall time) and builds."""
    s, _ = bed_scene(300 if not full else 1000, 0.1)
    d_min = 2 * 0.8 * R
    skins = (0.01, 0.02, 0.05, 0.1, 0.2, 0.4, 0.8)
    walls = {sk: [] for sk in skins}
    info, ref = {}, None
    for _ in tqdm(range(repeat), desc="(c) skin passes"):
        for sk in skins:
            sim = ballast.Simulation(s, skin=sk * d_min, progress=False)
            t0 = time.process_time()
            sim.run(time=0.2 if not full else 0.6)
            walls[sk].append(time.process_time() - t0)
            x = sim.spheres.position.copy()
            same = True if ref is None else bool(np.array_equal(x, ref))
            ref = x if ref is None else ref
            info[sk] = dict(builds=int(sim.neighbour_builds), steps=int(sim.step),
                            identical_to_first=same and info.get(sk, {}).get(
                                "identical_to_first", True))
    return [dict(skin_over_dmin=sk, wall=min(walls[sk]), walls=walls[sk], **info[sk])
            for sk in skins]


# ------------------------------------------------------------------------------ (b) stones
#: the short default of chart (b): seeds per stone model (1 = the single spheres, every mu_r).
#: 32 is the reference ("the converged answer"); the dearer clumps get fewer seeds
STONE_PLAN = {1: range(1, 9), 3: range(1, 7), 4: range(1, 7), 8: range(1, 7), 12: range(1, 7),
              20: range(1, 7), 32: range(1, 5)}
STONE_PLAN_FULL = {c: range(1, 5) for c in (1, 3, 4, 8, 12, 20, 32)}


def parse_seeds(text):
    """``"1-4,7"`` -> [1, 2, 3, 4, 7]."""
    out = []
    for part in filter(None, text.split(",")):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b or a) + 1))
    return out


def parse_plan(text):
    """``"1:1-8;3,4:1-6"`` -> {1: [1..8], 3: [1..6], 4: [1..6]} (spheres per stone: seeds;
    1 = the single spheres, every mu_r)."""
    out = {}
    for item in filter(None, text.split(";")):
        counts, sep, seeds = item.partition(":")
        if not sep:
            raise SystemExit(f"--plan: expected 'COUNTS:SEEDS' (e.g. '20,32:1-4'), got {item!r}")
        for c in counts.split(","):
            out[int(c)] = parse_seeds(seeds)
    return out


def chart_stones(full, workers=2, plan=None, log=None):
    """Every stone model on the same beds: ``n`` stones in a 5 x 2.2 R (0.11 m) square box for
    porosity and settlement, ``n/2`` for the repose column; several seeds (bed layout, stone
    shapes, orientations) per point. ``plan``: {spheres per stone: seeds} (1: the single
    spheres, every mu_r); ``log``: a file each finished point is appended to (one JSON line),
    so a stopped run keeps its points (``--merge-log``)."""
    murs = (0.0, 0.05, 0.1, 0.2) if not full else (0.0, 0.02, 0.05, 0.1, 0.2, 0.3)
    plan = plan or (STONE_PLAN if not full else STONE_PLAN_FULL)
    n = 150 if not full else 400
    width = 5 * 2.2 * R
    cycles = 10 if not full else 50
    tasks = [(sph, mur, seed, n, width, cycles) for sph, seeds in plan.items()
             for mur in (murs if sph == 1 else (0.0,)) for seed in seeds]
    # seed by seed (a stopped run has whole seeds), the dearest first within a seed
    tasks.sort(key=lambda t: (t[2], -t[0]))
    # one process per (model, seed), at most ``workers`` at once; costs are each run's own
    # CPU time, so running two at once changes no number
    from concurrent.futures import ProcessPoolExecutor, as_completed
    rows = []
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futs = [pool.submit(_stone_point, *t) for t in tasks]
        for f in tqdm(as_completed(futs), total=len(futs), desc="(b) stone models x seeds"):
            rows.append(f.result())
            if log:
                with open(log, "a") as fh:
                    fh.write(json.dumps(rows[-1]) + "\n")
    return sorted(rows, key=_stone_key)


def _stone_key(r):
    return r["spheres_per_stone"], r["rolling_friction"], r["seed"]


def merge_stone_rows(old, new):
    """``old`` rows with every (model, seed) that ``new`` holds replaced by ``new``'s."""
    keys = {_stone_key(r) for r in new}
    return sorted([r for r in old if _stone_key(r) not in keys] + list(new), key=_stone_key)


def _stone_point(sph, mur, seed, n, width, cycles):
    # clump beds start higher (looser lattice): 0.4 s lets the tallest one land
    st = run_settlement(n, mur, 0.4, cycles=cycles, spheres=sph, seed=seed, width=width)
    rp = run_repose(n // 2, mur, 0.6, spheres=sph, seed=seed, settle_time=0.3)
    return dict(spheres_per_stone=sph, rolling_friction=mur, seed=seed, stones=n,
                spheres_total=st["spheres_total"], dt=st["dt"],
                porosity=st["porosity"], porosity_cost=st["porosity_cost"],
                repose=rp["repose"], repose_cost=rp["cost"],
                settlement=st["settlement"], settlement_cost=st["cost"])


STONE_OUTPUTS = ("porosity", "repose", "settlement")
#: two-sided confidence of the interval on (model - converged answer); 90 % two-sided is a
#: 5 % one-sided test on each side of the 2 % band (two one-sided tests: equivalence at 5 %)
CONFIDENCE = 0.90
BAND = 0.02
#: the trend reading (`stone_trend`) is used only where its line is not rejected at this level
LACK_OF_FIT_P = 0.05


def landed(row):
    """Whether a point's bed had landed when it was measured. Where the stones' largest
    bounding radius leaves only a 2 x 2 lattice in the box, the column (38 layers, about 1.9 m)
    is still falling after the settle time, and the point measures a falling cloud (porosity
    near 0.9, "settlement" near 90 %). A settled bed cannot lose half its height in the 10
    cycles of 0.5 mm, nor have a bulk porosity above 0.6: such points are left out."""
    return row["settlement"] < 0.5 and row["porosity"] < 0.6


def stone_summary(rows):
    """Per stone model {(spheres, mu_r): {output: dict(mean, sd, se, n, cost)}}: mean over
    seeds, sample standard deviation, standard error sd/sqrt(n) and mean CPU time [s]; points
    whose bed had not `landed` are left out."""
    rows = [r for r in rows if landed(r)]
    out = {}
    for key in sorted({(r["spheres_per_stone"], r["rolling_friction"]) for r in rows}):
        rr = [r for r in rows if (r["spheres_per_stone"], r["rolling_friction"]) == key]
        out[key] = {}
        for o in STONE_OUTPUTS:
            v = np.array([r[o] for r in rr], float)
            v = v[np.isfinite(v)]
            sd = float(np.std(v, ddof=1)) if len(v) > 1 else float("nan")
            out[key][o] = dict(mean=float(np.mean(v)) if len(v) else float("nan"), sd=sd,
                               se=sd / math.sqrt(len(v)) if len(v) > 1 else float("nan"),
                               n=int(len(v)),
                               cost=float(np.mean([r[o + "_cost"] for r in rr])))
    return out


def compare(a, ref, confidence=CONFIDENCE, band=BAND):
    """Where model ``a`` lies against the converged answer ``ref`` (two `stone_summary`
    entries): the relative difference d = (mean_a - mean_ref)/|mean_ref|, its standard error
    (both standard errors, Welch), the ``confidence`` interval of d (Student t, Welch's
    degrees of freedom) and the verdict: "within" when the whole interval lies inside
    +-``band``, "outside" when it lies wholly outside, else "unresolved". ``bound`` is the
    largest |d| the interval allows: the data show the model within that of the answer."""
    from scipy.stats import t as student
    m = abs(ref["mean"])
    va, vr = a["se"] ** 2, ref["se"] ** 2
    se = math.sqrt(va + vr)
    df = (va + vr) ** 2 / (va ** 2 / max(a["n"] - 1, 1) + vr ** 2 / max(ref["n"] - 1, 1))
    q = float(student.ppf(0.5 + confidence / 2, df))
    d = (a["mean"] - ref["mean"]) / m
    lo, hi = d - q * se / m, d + q * se / m
    verdict = ("within" if -band <= lo and hi <= band else
               "outside" if hi < -band or lo > band else "unresolved")
    return dict(d=d, se=se / m, lo=lo, hi=hi, bound=max(abs(lo), abs(hi)), verdict=verdict)


def stone_trend(rows, output, confidence=CONFIDENCE, band=BAND):
    """The trend reading of chart (b): every clump run (each seed) fitted by least squares as
    y = a + b/n (n spheres per stone), so a clump of n differs from the converged answer, the
    line's value at the finest clump n_ref (32), by b (1/n - 1/n_ref). It pools all clump runs,
    so its intervals are narrower than those of the pairwise `compare`, at the price of the
    assumed form (used between measured points only, not extrapolated to n -> infinity);
    ``lack_of_fit_p`` tests that form against the clump means (F test: a small p says the means
    scatter about the line more than the seeds do). Per clump: d = b (1/n - 1/n_ref) / y(n_ref)
    with its ``confidence`` interval (Student t, N - 2 degrees of freedom; the uncertainty of
    y(n_ref) in the denominator is second order and left out) and the verdict of `compare`."""
    from scipy.stats import f as fisher, t as student
    rr = [r for r in rows if r["spheres_per_stone"] > 1 and np.isfinite(r[output])
          and landed(r)]
    n = np.array([r["spheres_per_stone"] for r in rr], float)
    y = np.array([r[output] for r in rr], float)
    X = np.stack([np.ones_like(n), 1 / n], 1)
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    res = y - X @ coef
    N, groups = len(y), np.unique(n)
    s2 = float(res @ res) / (N - 2)
    cov = s2 * np.linalg.inv(X.T @ X)
    a, b = coef
    se_b = math.sqrt(cov[1, 1])
    n_ref = float(n.max())
    y_ref = a + b / n_ref
    se_ref = math.sqrt(cov[0, 0] + cov[1, 1] / n_ref ** 2 + 2 * cov[0, 1] / n_ref)
    q = float(student.ppf(0.5 + confidence / 2, N - 2))
    ss_pure = sum(float(((y[n == g] - y[n == g].mean()) ** 2).sum()) for g in groups)
    k = len(groups)
    lof = ((float(res @ res) - ss_pure) / (k - 2)) / (ss_pure / (N - k)) if k > 2 else 0.0
    out = dict(converged=float(y_ref), converged_se=se_ref, slope=float(b),
               slope_se=se_b, runs=N, lack_of_fit_p=float(fisher.sf(lof, k - 2, N - k)))
    per = {}
    for g in groups:
        x = 1 / g - 1 / n_ref
        d, h = b * x / abs(y_ref), q * se_b * x / abs(y_ref)
        per[str(int(g))] = dict(d=round(float(d), 5), lo=round(float(d - h), 5),
                                hi=round(float(d + h), 5),
                                verdict="within" if abs(d) + h <= band else
                                "outside" if abs(d) - h > band else "unresolved")
    out["clumps"] = per
    pick = None
    for g in sorted(groups, reverse=True)[1:]:
        if per[str(int(g))]["verdict"] != "within":
            break
        pick = int(g)
    out["cheapest_within"] = pick
    return out


def choose_stones(rows, confidence=CONFIDENCE, band=BAND):
    """Per output, the spheres per stone of the default (ballast/check.py SPHERES_PER_STONE).

    The converged answer is the mean of the finest clump of the chart (the reference, 32
    spheres). Every coarser clump is compared with it (`compare`: the ``confidence``
    interval of the relative difference, both standard errors). The choice is the cheapest
    clump that is *shown* within ``band`` (its whole interval inside +-2 %) and from which on
    every finer clump below the reference is shown within too (a coarse point inside the band
    by chance, with a finer one not, does not count): ``status = "resolved"``. Where no clump
    is shown within that way, the trend reading (`stone_trend`: all clump runs on one line in
    1/n, its value at the reference as the converged answer) picks the cheapest clump it shows
    within, if the line is not rejected (lack of fit p >= ``LACK_OF_FIT_P``):
    ``status = "resolved on the trend"``. Where neither shows a clump within, the output is
    not resolved to 2 % at this cost: the choice is then the finest clump below the reference
    (``status = "unresolved"``; the interval bounds say how near it is shown to be), or the
    reference itself when that clump is shown *outside* (``status = "not converged"``). For
    information: the cheapest clump from which on no clump is shown *outside* the band (the
    lenient reading, which noise makes cheaper), and the single spheres (mu_r) not shown
    outside."""
    summ = stone_summary(rows)
    clumps = sorted(k[0] for k in summ if k[0] > 1)
    finest = clumps[-1]
    below = clumps[:-1]
    out = {}
    for o in STONE_OUTPUTS:
        ref = summ[(finest, 0.0)][o]
        cmp = {k: compare(summ[k][o], ref, confidence, band) for k in summ
               if k != (finest, 0.0)}
        pick = None
        for c in reversed(below):
            if cmp[(c, 0.0)]["verdict"] != "within":
                break
            pick = c
        trend = stone_trend(rows, o, confidence, band)
        if pick is not None:
            status = "resolved"
        elif trend["cheapest_within"] and trend["lack_of_fit_p"] >= LACK_OF_FIT_P:
            pick, status = trend["cheapest_within"], "resolved on the trend"
        elif cmp[(below[-1], 0.0)]["verdict"] == "outside":
            pick, status = finest, "not converged"
        else:
            pick, status = below[-1], "unresolved"
        # for information, the lenient reading: the cheapest clump from which on no clump is
        # shown outside the band (noise makes it cheaper, so it is not the rule)
        lenient = finest
        for c in reversed(below):
            if cmp[(c, 0.0)]["verdict"] == "outside":
                break
            lenient = c
        out[f"spheres_per_stone({o})"] = pick
        out[f"status({o})"] = status
        out[f"converged({o})"] = ref["mean"]
        out[f"converged_se({o})"] = ref["se"]
        out[f"reference_spheres({o})"] = finest
        out[f"band_not_excluded_from({o})"] = lenient
        out[f"compare({o})"] = {("1+mu_r=%g" % k[1]) if k[0] == 1 else str(k[0]):
                                {kk: (round(v, 5) if isinstance(v, float) else v)
                                 for kk, v in c.items()} for k, c in sorted(cmp.items())}
        out[f"trend({o})"] = trend
        out[f"single_sphere_band_not_excluded({o})"] = sorted(
            k[1] for k, c in cmp.items() if k[0] == 1 and c["verdict"] != "outside")
    out["confidence"] = confidence
    return out


def stone_tables(rows):
    """The markdown tables of docs/accuracy.md (b): mean +- standard error per stone model,
    and each model's difference to the converged answer with its confidence interval."""
    summ = stone_summary(rows)
    ch = choose_stones(rows)
    fmt = dict(porosity=lambda v: f"{v:.4f}", repose=lambda v: f"{v:.2f}",
               settlement=lambda v: f"{100 * v:.2f} %")
    err = dict(porosity=lambda v: f"{v:.4f}", repose=lambda v: f"{v:.2f}",
               settlement=lambda v: f"{100 * v:.2f}")

    def name(k):
        return f"1 sphere, mu_r = {k[1]:g}" if k[0] == 1 else f"clump of {k[0]}"

    bed = {}
    for r in rows:
        bed[(r["spheres_per_stone"], r["rolling_friction"])] = r["spheres_total"]
    out = ["| stone model | spheres in bed | seeds | porosity | angle of repose [deg] | "
           "settlement after 10 cycles | CPU s (porosity / repose / settlement) |",
           "|---|---|---|---|---|---|---|"]
    for k, v in summ.items():
        cells = [f"{fmt[o](v[o]['mean'])} +- {err[o](v[o]['se'])}" for o in STONE_OUTPUTS]
        cost = " / ".join(f"{v[o]['cost']:.1f}" for o in STONE_OUTPUTS)
        out.append(f"| {name(k)} | {bed[k]} | {v['porosity']['n']} | " + " | ".join(cells)
                   + f" | {cost} |")
    out += ["", f"| stone model | " + " | ".join(
        f"{o}: d [{100 * ch['confidence']:.0f} % interval]" for o in STONE_OUTPUTS) + " |",
            "|---|---|---|---|"]
    keys = list(ch["compare(porosity)"])
    for k in keys:
        cells = []
        for o in STONE_OUTPUTS:
            c = ch[f"compare({o})"][k]
            cells.append(f"{100 * c['d']:+.1f} % [{100 * c['lo']:+.1f}, {100 * c['hi']:+.1f}] "
                         f"{c['verdict']}")
        lab = f"1 sphere, mu_r = {k.split('=')[1]}" if k.startswith("1+") else f"clump of {k}"
        out.append(f"| {lab} | " + " | ".join(cells) + " |")
    return "\n".join(out)


# ------------------------------------------------------------------------------ charts
def plot(res, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker  # noqa: F401  (minor log ticks unlabelled)
    if "dt" in res:
        fig, ax = plt.subplots(1, 2, figsize=(11, 4))
        for e in sorted({r["e"] for r in res["dt"]}):
            rr = sorted((r for r in res["dt"] if r["e"] == e), key=lambda r: r["dt_over_T"])
            c = [r["wall_per_sim_s"] for r in rr]
            ax[0].loglog(c, [r["e_err"] / e for r in rr], "o-", label=f"e = {e}")
            ax[1].loglog(c, [max(r["T_err"], 1e-6) for r in rr], "o-", label=f"e = {e}")
            for r in rr:
                ax[0].annotate(f"T/{1 / r['dt_over_T']:.0f}", (r["wall_per_sim_s"],
                               r["e_err"] / e), fontsize=6)
        for a, t in zip(ax, ("restitution error |de|/e [-]", "contact duration error [-]")):
            a.axhline(0.02, color="grey", ls=":", label="2 %")
            a.set_xlabel("CPU time per simulated second, 300-sphere bed [s/s]")
            a.set_ylabel(t)
            a.grid(True, which="both", alpha=0.3)
            a.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(os.path.join(out, "accuracy_dt.png"), dpi=110)
    if "skin" in res:
        fig, ax = plt.subplots(figsize=(5.5, 4))
        rr = res["skin"]
        ax.semilogx([r["skin_over_dmin"] for r in rr], [r["wall"] for r in rr], "o-")
        for r in rr:
            ax.annotate(f"{r['builds']} builds", (r["skin_over_dmin"], r["wall"]), fontsize=6)
        ax.set_xlabel("skin / smallest diameter [-]")
        ax.set_ylabel("CPU time of 0.2 s simulated, best of 5 [s]")
        ax.grid(True, which="both", alpha=0.3)
        fig.tight_layout()
        fig.savefig(os.path.join(out, "accuracy_skin.png"), dpi=110)
    if "stones" in res:
        summ = stone_summary(res["stones"])
        fig, ax = plt.subplots(1, 3, figsize=(14, 4.2))
        labs = ("porosity [-]", "angle of repose [deg]", "settlement / bed height [-]")
        for a, key, lab in zip(ax, STONE_OUTPUTS, labs):
            sph = sorted(k for k in summ if k[0] == 1)
            clu = sorted(k for k in summ if k[0] > 1)
            for ks, fmt, name in ((sph, "s", "1 sphere + rolling friction"),
                                  (clu, "o-", "clumps (shape library)")):
                a.errorbar([summ[k][key]["cost"] for k in ks], [summ[k][key]["mean"] for k in ks],
                           yerr=[summ[k][key]["se"] for k in ks], fmt=fmt, capsize=2, label=name)
                for k in ks:
                    a.annotate(f"mu_r={k[1]:g}" if k[0] == 1 else f"{k[0]}",
                               (summ[k][key]["cost"], summ[k][key]["mean"]), fontsize=7)
            ref = summ[clu[-1]][key]["mean"]
            a.axhspan((1 - BAND) * ref, (1 + BAND) * ref, color="grey", alpha=0.25,
                      label=f"+-2 % of {clu[-1][0]} spheres (converged)")
            tr = stone_trend(res["stones"], key)
            b = tr["slope"]
            a.plot([summ[k][key]["cost"] for k in clu],
                   [tr["converged"] + b * (1 / k[0] - 1 / clu[-1][0]) for k in clu], "k--",
                   lw=0.8, label=f"trend a + b/n (lack of fit p = {tr['lack_of_fit_p']:.2f})")
            a.set_xscale("log")
            a.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
            a.set_xlabel("CPU time of the run [s] (mean over seeds)")
            a.set_ylabel(lab)
            a.grid(True, which="both", alpha=0.3)
            a.legend(fontsize=7)
        nseed = sorted({summ[k]["porosity"]["n"] for k in summ})
        seeds = f"{nseed[0]}" if len(nseed) == 1 else f"{nseed[0]}-{nseed[-1]}"
        fig.suptitle(f"spheres per stone: mean over {seeds} seeds, bars 1 "
                     f"standard error; numbers = spheres per clump", fontsize=9)
        fig.tight_layout()
        fig.savefig(os.path.join(out, "accuracy_stones.png"), dpi=110)


def choose(res):
    """The cheapest setting within 2 % of the converged answer, per chart."""
    out = {}
    if "dt" in res:
        for e in sorted({r["e"] for r in res["dt"]}):
            ok = [r for r in res["dt"] if r["e"] == e and r["e_err"] / e <= 0.02
                  and r["T_err"] <= 0.02]
            best = max(ok, key=lambda r: r["dt_over_T"]) if ok else None
            out[f"dt_over_T_bc(e={e})"] = best and best["dt_over_T"]
    if "skin" in res:
        rr = res["skin"]
        best = min(rr, key=lambda r: r["wall"])
        out["skin_over_dmin"] = best["skin_over_dmin"]
        out["skin_wall_min"] = best["wall"]
    if "stones" in res:
        out.update(choose_stones(res["stones"]))
    return out


def _fresh_choice(old, new):
    """The stored choices updated by ``new``; chart (b)'s stored keys are dropped first when
    ``new`` has chart (b)'s (their names changed with the rule)."""
    if any(k.startswith("spheres_per_stone(") for k in new):
        old = {k: v for k, v in old.items() if not any(f"({o})" in k for o in STONE_OUTPUTS)}
    return {**old, **new}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--full", action="store_true")
    p.add_argument("--only", default="dt,skin,stones")
    p.add_argument("--out", default=DOCS)
    p.add_argument("--workers", type=int, default=2, help="processes for chart (b)")
    p.add_argument("--plan", help="chart (b): seeds per stone model, e.g. '1:1-8;3,4,8,12,20:1-6;"
                   "32:1-4' (1 = single spheres, every mu_r); default STONE_PLAN")
    p.add_argument("--seeds",
                   help="chart (b): these seeds (e.g. '3-6') for every model of the plan")
    p.add_argument("--counts", help="chart (b): only these models of the plan (e.g. '1,20,32')")
    p.add_argument("--merge", action="store_true",
                   help="chart (b): keep the stored points of models and seeds not run now")
    p.add_argument("--log", help="chart (b): append each finished point to this file (JSON lines)")
    p.add_argument("--merge-log", help="with --plot-only: merge the points of a --log file first")
    p.add_argument("--table", action="store_true",
                   help="print the markdown tables of chart (b) from accuracy.json")
    p.add_argument("--plot-only", action="store_true",
                   help="redraw the charts and choices from accuracy.json")
    a = p.parse_args(argv)
    path = os.path.join(a.out, "accuracy.json")
    if a.table:
        print(stone_tables(json.load(open(path))["stones"]))
        return 0
    if a.plot_only:
        # redraw, and re-derive the choices from the stored points
        res = json.load(open(path))
        if a.merge_log:
            new = [json.loads(line) for line in open(a.merge_log) if line.strip()]
            res["stones"] = merge_stone_rows(res.get("stones", []), new)
        res["choice"] = _fresh_choice(res.get("choice", {}), choose(res))
        with open(path, "w") as f:
            json.dump(res, f, indent=1)
        plot(res, a.out)
        print(json.dumps(res["choice"], indent=1))
        return 0
    plan = parse_plan(a.plan) if a.plan else dict(STONE_PLAN_FULL if a.full else STONE_PLAN)
    if a.seeds:
        plan = {c: parse_seeds(a.seeds) for c in plan}
    if a.counts:
        plan = {c: plan[c] for c in map(int, a.counts.split(",")) if c in plan}
    parts = a.only.split(",")
    res = {}
    t0 = time.perf_counter()
    if "dt" in parts:
        res["dt"] = chart_dt(a.full)
    if "skin" in parts:
        res["skin"] = chart_skin(a.full)
    old = json.load(open(path)) if os.path.exists(path) else {}
    if "stones" in parts:
        res["stones"] = chart_stones(a.full, workers=a.workers, plan=plan, log=a.log)
        if a.merge:
            res["stones"] = merge_stone_rows(old.get("stones", []), res["stones"])
    res["choice"] = choose(res)
    res["seconds"] = time.perf_counter() - t0
    os.makedirs(a.out, exist_ok=True)
    choice = res.pop("choice")
    old.update(res)
    old["choice"] = _fresh_choice(old.get("choice", {}), choice)
    res["choice"] = choice
    with open(path, "w") as f:
        json.dump(old, f, indent=1)
    plot(res, a.out)
    print(json.dumps(res["choice"], indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
