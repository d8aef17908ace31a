"""Synthetic run files with known answers for the analysis tests.

Each builder drives `fakesim.FakeSim` with a ``script`` (positions, contacts, wall motion,
bond states given as functions of the step) through the real `ballast.RunWriter`, so the
files are exactly what the solver's writer produces, and returns the path with the numbers a
test needs to compute the expected results by hand.
"""
from __future__ import annotations

import numpy as np

import ballast
from ballast.writer import RunWriter
from fakesim import FakeSim


def write(sim, path, steps, **kw):
    w = sim.add(RunWriter(path, **kw))
    sim.run(steps)
    w.close()
    return path


# ------------------------------------------------------------------ cyclic sleeper record
class Sleeper:
    """A sleeper (closed box mesh 0.25 m x 0.20 m x 0.10 m, footprint 0.05 m^2) on a bed of
    16 spheres 0.30 m deep, loaded by F(t) = F0 + F1 (1 - cos 2 pi f t) / 2 while it sinks by
    s(t) = D(t) + A (1 - cos 2 pi f t) / 2, with the permanent drift
    D(t) = a f t for t < 1/f and D(t) = a + b ln(f t) after: so the settlement after cycle N
    is exactly a + b ln N."""

    a, b, A = 2.0e-3, 0.5e-3, 0.1e-3          # m
    F0, F1, f = 1.0e3, 20.0e3, 5.0            # N, N, Hz
    footprint, depth = 0.25 * 0.20, 0.30      # m^2, m
    dt, per_cycle = 1e-4, 40                   # s, history samples per cycle

    def D(self, t):
        x = self.f * np.asarray(t, float)
        return np.where(x < 1, self.a * x, self.a + self.b * np.log(np.maximum(x, 1e-300)))

    def s(self, t):
        return self.D(t) + self.A * 0.5 * (1 - np.cos(2 * np.pi * self.f * t))

    def F(self, t):
        return self.F0 + self.F1 * 0.5 * (1 - np.cos(2 * np.pi * self.f * t))

    def make(self, path, cycles=12):
        box = np.array([[x, y, z] for z in (0.30, 0.40) for y in (0.0, 0.20) for x in (0.0, 0.25)])
        tri = [[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
               [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]]
        g = np.array([[x, y, 0.0] for x in range(4) for y in range(4)]) * 0.06
        centers = g + [0.02, 0.02, 0.0]
        # bed: spheres from z = 0 (r = 0.02, centres at 0.02 and 0.26) -> depth 0.30 m
        centers[:, 2] = np.where(np.arange(16) % 2 == 0, 0.02, 0.28)
        sim = FakeSim(centers=centers, radii=0.02, n_walls=1, dt=self.dt, script={
            "position": lambda s_, k: centers,
            "wall_displacement": lambda s_, k: [[0, 0, 0], [0, 0, -self.s(k * self.dt)]],
            "wall_force": lambda s_, k: [[0, 0, -self.F(k * self.dt)],
                                         [0, 0, self.F(k * self.dt)]],
            "wall_position": lambda s_, k: [[0, 0, 0], [0.125, 0.1, 0.35 - self.s(k * self.dt)]],
            "contacts": lambda s_, k: {"i": np.zeros(0, np.int64), "j": np.zeros(0, np.int64)},
        })
        sim.scene.add_mesh(box, tri, material="steel", name="sleeper",
                           motion=ballast.Sinusoid((0.0, 0.0, 1e-4), self.f))
        steps_per_cycle = int(round(1 / (self.f * self.dt)))
        return write(sim, path, cycles * steps_per_cycle, every=steps_per_cycle * 4,
                     history_every=steps_per_cycle // self.per_cycle)


# ------------------------------------------------------------------------ cubic lattice
class Lattice:
    """n x n x n spheres of radius r on a simple cubic lattice of spacing 2 r, touching their
    6 neighbours (3 n^2 (n - 1) contacts), the bottom layer on the floor (wall 0). Over the
    run the lattice is compressed along z by the factor cz(k) = 1 - 1e-5 k and stretched
    along x by cx(k) = 1 + 2e-6 k (k the step), about its lowest corner."""

    n, r = 4, 0.01

    def __init__(self):
        n, r = self.n, self.r
        idx = np.array([(i, j, k) for k in range(n) for j in range(n) for i in range(n)])
        self.base = (2 * r) * idx + r
        self.idx = idx
        lin = lambda i, j, k: i + n * j + n * n * k       # noqa: E731
        pairs = []
        for i, j, k in idx:
            for di, dj, dk in ((1, 0, 0), (0, 1, 0), (0, 0, 1)):
                if i + di < n and j + dj < n and k + dk < n:
                    pairs.append((lin(i, j, k), lin(i + di, j + dj, k + dk)))
        self.pairs = np.array(pairs, np.int64)
        self.bottom = np.flatnonzero(idx[:, 2] == 0)

    @staticmethod
    def cz(k):
        return 1 - 1e-5 * k

    @staticmethod
    def cx(k):
        return 1 + 2e-6 * k

    def positions(self, k):
        x = self.base.copy()
        x[:, 0] = self.r + (x[:, 0] - self.r) * self.cx(k)
        x[:, 2] = self.r + (x[:, 2] - self.r) * self.cz(k)
        return x

    def contacts(self, k):
        x = self.positions(k)
        i, j = self.pairs[:, 0], self.pairs[:, 1]
        pt = 0.5 * (x[i] + x[j])
        nvec = (x[j] - x[i]) / np.linalg.norm(x[j] - x[i], axis=1)[:, None]
        fb = np.zeros((len(self.bottom), 3))
        fb[:, 2] = 1.0
        pb = x[self.bottom] - [0, 0, self.r]
        return {"i": np.concatenate([i, self.bottom]),
                "j": np.concatenate([j, np.full(len(self.bottom), -1)]),
                "point": np.concatenate([pt, pb]),
                "normal_force": np.concatenate([-nvec, fb]),
                "tangential_force": np.zeros((len(i) + len(self.bottom), 3))}

    def height(self, k):
        return 2 * self.r * (self.n - 1) * self.cz(k) + 2 * self.r

    def width_x(self, k):
        return 2 * self.r * (self.n - 1) * self.cx(k) + 2 * self.r

    def make(self, path, steps=1000, every=250):
        sim = FakeSim(centers=self.base, radii=self.r, n_walls=2, script={
            "position": lambda s_, k: self.positions(k),
            "contacts": lambda s_, k: self.contacts(k),
            "wall_position": lambda s_, k: [[0, 0, 0], [0, 0, self.height(k)]],
        })
        return write(sim, path, steps, every=every, history_every=every)


# ------------------------------------------------------------------------- bonded stones
class Stones:
    """Two bonded stones of m = 1000 spheres of diameter D/10 each (D = 40 mm), so each stone
    has the volume-equivalent size D; bonds join sphere k to k + 1 within a stone (999 per
    stone). Between the first and the last frame every bond of stone 0 breaks (events at known
    times; the first 600 in tension, the rest in shear) and stone 1 stays whole. So the first
    PSD is 100 % at D and the last is 50 % at D/10 and 50 % at D."""

    D, m = 0.040, 1000
    dt = 1e-4

    def __init__(self):
        self.n = 2 * self.m
        rng = np.random.default_rng(5)
        self.x = rng.random((self.n, 3)) * 0.1
        per = np.arange(self.m - 1)
        self.pairs = np.concatenate([np.column_stack([per, per + 1]),
                                     np.column_stack([per + self.m, per + self.m + 1])])
        self.agg = np.repeat([0, 1], self.m)
        self.break_step = 100 + np.arange(self.m - 1)        # bond b of stone 0 at step 100+b
        self.modes = (np.arange(self.m - 1) >= 600).astype(np.int8)

    def intact(self, k):
        ok = np.ones(len(self.pairs), bool)
        ok[: self.m - 1] = self.break_step > k
        return ok

    def contacts(self, k):
        p = self.pairs[self.intact(k)]
        return {"i": p[:, 0], "j": p[:, 1], "bonded": np.ones(len(p), bool),
                "normal_force": np.tile([0.0, 0.0, 1.0], (len(p), 1))}

    def make(self, path, with_table=False, steps=1200):
        """``with_table``: the bonds are in the run file's bond table (as RunWriter writes
        them); otherwise the file has no bonds and the bonded pairs appear only as contacts
        flagged ``bonded`` (the fallback for files without a bond table)."""
        nb = len(self.pairs) if with_table else 0
        sim = FakeSim(centers=self.x, radii=self.D / 20, n_walls=1, dt=self.dt,
                      n_bonds=nb, bond_pairs=self.pairs if with_table else None,
                      agglomerate=self.agg, script={
                          "position": lambda s_, k: self.x,
                          "bond_intact": lambda s_, k: self.intact(k),
                          "contacts": lambda s_, k: self.contacts(k)})
        w = sim.add(RunWriter(path, every=600, history_every=50))
        done = 0
        while sim.step < steps:
            sim.run(50)
            new = np.flatnonzero((self.break_step <= sim.step) &
                                 (np.arange(self.m - 1) >= done))
            if len(new):
                w.add_events(self.break_step[new], self.break_step[new] * self.dt, new,
                             self.modes[new], self.x[self.pairs[new, 0]], 2e6, 1e6)
                done = new[-1] + 1
        w.close()
        return path


# ------------------------------------------------------------------------- force chains
class Column:
    """A column of 5 spheres (radius r) along z between the floor (wall 0) and the lid
    (wall 1), each contact carrying F; a row of 3 spheres along x between walls 2 and 3 at
    z = 20 r carrying F; two spectators touching the column sideways with 0.01 F. By Peters et
    al. (2005) the column (5 particles, length 8 r, 0 degrees from z) and the row (3, length
    4 r, 90 degrees) are the only chains."""

    r, F = 0.01, 100.0

    def __init__(self):
        r = self.r
        col = [(0, 0, (2 * k + 1) * r) for k in range(5)]
        spect = [(2 * r, 0, 3 * r), (-2 * r, 0, 7 * r)]
        row = [(2 * k * r, 0, 20 * r) for k in range(3)]
        self.x = np.array(col + spect + row, float)

    def contacts(self, k=0):
        r, F, f = self.r, self.F, 0.01 * self.F
        rows = []      # (i, j, point, force on i)
        for a in range(4):
            rows.append((a, a + 1, (0, 0, (2 * a + 2) * r), (0, 0, -F)))
        rows.append((0, -1, (0, 0, 0), (0, 0, F)))
        rows.append((4, -2, (0, 0, 10 * r), (0, 0, -F)))
        rows.append((1, 5, (r, 0, 3 * r), (-f, 0, 0)))
        rows.append((3, 6, (-r, 0, 7 * r), (f, 0, 0)))
        rows.append((7, 8, (r, 0, 20 * r), (-F, 0, 0)))
        rows.append((8, 9, (3 * r, 0, 20 * r), (-F, 0, 0)))
        rows.append((7, -3, (-r, 0, 20 * r), (F, 0, 0)))
        rows.append((9, -4, (5 * r, 0, 20 * r), (-F, 0, 0)))
        return {"i": np.array([q[0] for q in rows]), "j": np.array([q[1] for q in rows]),
                "point": np.array([q[2] for q in rows], float),
                "normal_force": np.array([q[3] for q in rows], float),
                "tangential_force": np.zeros((len(rows), 3))}

    def make(self, path):
        sim = FakeSim(centers=self.x, radii=self.r, n_walls=4, script={
            "position": lambda s_, k: self.x, "contacts": self.contacts.__func__.__get__(self)
            if False else (lambda s_, k: self.contacts(k))})
        return write(sim, path, 10, every=10, history_every=10)
