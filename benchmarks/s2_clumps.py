"""S2 clump benchmark: 2,500 rigid clumps of 4 spheres (peers/README.md), ours vs the peers.

Scene: the settled packing of peers/data/clumps_2500.dump.gz (LIGGGHTS fix multisphere
output), spheres r = 5 mm at the vertices of a tetrahedron 3 mm from the clump centre, grouped
back into clumps by distance (members 4.9 mm apart, other spheres >= ~10 mm); each clump gets
the one template (grid-integrated at the default resolution) and the rotation that maps the
template onto its dumped members (Kabsch, scipy). Open box of 5 planes, L = 0.2 m. Linear law
kn = 1e5 N/m, e = 0.5, kt = 2/7 kn, no tangential dashpot, mu = 0.5, g = -9.81 z,
dt = 5e-6 s, skin 1 mm. 1,000 warm-up steps, then 3 timed blocks of 2,000 steps; the median
block is reported, for 1 and 2 threads, each in a fresh interpreter.

Peers (peers/results/summary.md, 1 thread, same machine kind): LIGGGHTS fix multisphere
7.9e6 sphere-steps/s (1.98e6 clump-steps/s), YADE 2.3e6 sphere-steps/s. The development
machine is shared, so only ratios from one invocation mean much; cpu/wall is printed to show
lost cores.

``--liggghts`` also runs LIGGGHTS (``liggghts`` on PATH, peers/liggghts/in.clump: its own
random insertion, 25,000 settling steps at 2e-5 s, then 1,000 + 3 x 2,000 steps at 5e-6 s; the
median 'Loop time' block) right after our 1-thread run, so that the two share the machine's
load; the ratio printed is then ours / LIGGGHTS of this invocation.

Usage: python benchmarks/s2_clumps.py [--threads 1,2] [--steps 2000] [--warm 1000] [--liggghts]
"""
import argparse
import gzip
import json
import os
import resource
import statistics
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

LIGGGHTS, YADE = 7.9e6, 2.3e6
PEERS = "/work/shared/peers"
DUMP = os.path.join(PEERS, "data", "clumps_2500.dump.gz")


def build(path=DUMP):
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree
    from scipy.spatial.transform import Rotation

    import ballast
    with gzip.open(path, "rt") as f:
        lines = f.read().splitlines()
    i0 = [i for i, l in enumerate(lines) if l.startswith("ITEM: ATOMS")][-1]
    P = np.array([[float(v) for v in l.split()[1:4]] for l in lines[i0 + 1:] if l.strip()])
    pairs = cKDTree(P).query_pairs(0.0075, output_type="ndarray")
    A = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(P),) * 2)
    nc, lab = connected_components(A, directed=False)
    assert (np.bincount(lab) == 4).all()
    a = 0.0017320508
    tpl = ballast.ClumpTemplate([(a, a, a), (a, -a, -a), (-a, a, -a), (-a, -a, a)], 0.005,
                                name="tetra4")
    sc = ballast.Scene(gravity=(0, 0, -9.81), skin=1e-3)
    sc.add_material("g", density=2600.0, normal_stiffness=1e5, restitution=0.5, friction=0.5,
                    stiffness_ratio=2 / 7, damping_ratio=0.0)
    _, cen, _ = tpl.geometry()
    ref = tpl.centers - cen
    order = np.argsort(lab, kind="stable")
    worst = 0.0
    for c in range(nc):
        m = P[order[4 * c:4 * c + 4]]
        mc = m.mean(axis=0)
        best = None
        for perm in ([0, 1, 2, 3], [1, 0, 2, 3]):      # even and odd vertex orders
            rot, rssd = Rotation.align_vectors(m[perm] - mc, ref)
            if best is None or rssd < best[1]:
                best = (rot, rssd)
        worst = max(worst, best[1])
        x, y, z, w = best[0].as_quat()
        sc.add_clump(tpl, center=mc, orientation=(w, x, y, z), material="g")
    L = 0.2
    for p, nrm in (((0, 0, 0), (0, 0, 1)), ((0, 0, 0), (1, 0, 0)), ((L, 0, 0), (-1, 0, 0)),
                   ((0, 0, 0), (0, 1, 0)), ((0, L, 0), (0, -1, 0))):
        sc.add_plane(p, nrm, "g")
    return sc, worst


def child(threads, warm, steps):
    import ballast
    sc, worst = build()
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    sim = ballast.Simulation(sc, dt=5e-6, force_dt=True, threads=threads, progress=False)
    sim.run(steps=warm)
    blocks = []
    for _ in range(3):
        t0, c0 = time.perf_counter(), time.process_time()
        b0 = sim.neighbour_builds
        sim.run(steps=steps)
        blocks.append(dict(wall=time.perf_counter() - t0, cpu=time.process_time() - c0,
                           builds=sim.neighbour_builds - b0, contacts=sim.n_contacts))
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(json.dumps(dict(threads=threads, n_spheres=sim.n_spheres, n_bodies=sim.n_bodies,
                          steps=steps, blocks=blocks, fit=worst,
                          rss_kib_per_sphere=(rss - rss0) / sim.n_spheres)))


def run_liggghts(steps, warm):
    """LIGGGHTS fix multisphere on S2: median timed block [sphere-steps/s], block walls [s]."""
    from s1_settle import parse_liggghts
    with tempfile.TemporaryDirectory() as tmp:
        log = os.path.join(tmp, "clump.log")
        cmd = ["liggghts", "-in", os.path.join(PEERS, "liggghts", "in.clump"), "-var", "NC",
               "2500", "-var", "L", "0.2", "-var", "H", "0.5", "-var", "nsettle", "25000",
               "-var", "nwarm", str(warm), "-var", "nsteps", str(steps), "-var", "out",
               os.path.join(tmp, "clumps.dump"), "-log", log,
               "-screen", os.path.join(tmp, "screen.txt")]   # -screen none crashes insert/pack
        p = subprocess.run(cmd, env=dict(os.environ, OMP_NUM_THREADS="1"), cwd=tmp,
                           capture_output=True, text=True)
        rc, text = p.returncode, p.stdout + p.stderr
        logtext = open(log, errors="replace").read() if os.path.exists(log) else ""
        if rc != 0:
            raise SystemExit(f"LIGGGHTS failed (rc {rc}): {text[-2000:]}\n{logtext[-2000:]}")
    blocks = parse_liggghts(logtext, nskip=2)      # skip the settling and warm-up runs
    walls = [b["wall"] for b in blocks]
    med = statistics.median(walls)
    return blocks[walls.index(med)]["atoms"] * steps / med, walls


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--warm", type=int, default=1000)
    ap.add_argument("--liggghts", action="store_true")
    ap.add_argument("--child", type=int)
    a = ap.parse_args()
    if a.child:
        return child(a.child, a.warm, a.steps)
    if a.liggghts and not shutil.which("liggghts"):
        raise SystemExit("--liggghts: no liggghts on PATH")
    print(f"S2: 2,500 clumps x 4 spheres, dt 5e-6 s; load {os.getloadavg()[0]:.2f}")
    lig = None
    for th in [int(t) for t in a.threads.split(",")]:
        env = dict(os.environ, OMP_NUM_THREADS=str(th))
        out = subprocess.run([sys.executable, __file__, "--child", str(th), "--steps",
                              str(a.steps), "--warm", str(a.warm)], env=env, check=True,
                             capture_output=True, text=True).stdout.strip().splitlines()[-1]
        r = json.loads(out)
        walls = [b["wall"] for b in r["blocks"]]
        med = statistics.median(walls)
        k = walls.index(med)
        sps = r["n_spheres"] * a.steps / med
        cps = r["n_bodies"] * a.steps / med
        b = r["blocks"][k]
        print(f"threads {th}: {sps:.3e} sphere-steps/s, {cps:.3e} clump-steps/s "
              f"(median of {', '.join(f'{w:.2f}' for w in walls)} s; cpu/wall "
              f"{b['cpu'] / b['wall']:.2f}; {b['contacts']} contacts, {b['builds']} builds); "
              f"vs LIGGGHTS {sps / LIGGGHTS:.2f}x, vs YADE {sps / YADE:.2f}x; "
              f"peak RSS {r['rss_kib_per_sphere'] * 1024:.0f} B/sphere; fit rssd "
              f"{r['fit']:.1e} m")
        if lig is not None:
            print(f"threads {th}: vs LIGGGHTS of this invocation {sps / lig:.2f}x")
        if a.liggghts and lig is None:
            lig, lw = run_liggghts(a.steps, a.warm)
            print(f"LIGGGHTS fix multisphere, 1 rank: {lig:.3e} sphere-steps/s (median of "
                  f"{', '.join(f'{w:.2f}' for w in lw)} s; load {os.getloadavg()[0]:.2f}); "
                  f"ours 1 thread / LIGGGHTS {sps / lig:.2f}x, LIGGGHTS / YADE {lig / YADE:.2f}x")
    print(f"load after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
