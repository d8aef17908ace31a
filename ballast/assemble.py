"""Turn a `Scene` into the compiled core's arrays: sphere state and masses, stiffness, wall
records, pair tables, bond tables, rigid bodies, and the parameter record.

`ballast.Simulation` calls these once when it is made (and again on a restart, which rebuilds
the same arrays from the run file's scene); it keeps the time loop, the operations, the views
and the checkpoint. The enum values and record widths used here (contact laws, wall kinds and
motions, bond models, pair-table width, wall-slot limit) are those of the core's header,
read from `ballast._core`, never retyped.

Example
-------
>>> import ballast
>>> from ballast import assemble
>>> sc = ballast.Scene(gravity=(0, 0, -9.81))
>>> _ = sc.add_material("granite", density=2700.0, normal_stiffness=1e6)
>>> _ = sc.add_sphere((0, 0, 0.05), 0.02, "granite")
>>> s = assemble.sphere_arrays(sc)
>>> round(float(s.state["mass"][0]), 6)          # 2700 * 4/3 pi 0.02^3 [kg]
0.090478
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _core
from .bodies import build_bodies
from .errors import InputError
from .scene import Plane
from .timestep import PAIR_FIELDS, pair_properties

#: arrays of the sphere state handed to the core by pointer (the caller owns them)
STATE_ARRAYS = ("x", "v", "w", "f", "t", "fext", "radius", "mass", "inv_mass", "inv_inertia",
                "kbody", "mat")

if len(PAIR_FIELDS) != _core.PAIR_NVAL:       # pragma: no cover - a header/Python mismatch
    raise ImportError(f"ballast.timestep.PAIR_FIELDS names {len(PAIR_FIELDS)} pair constants, "
                      f"the core's bc_pair holds {_core.PAIR_NVAL}")


@dataclass
class SphereArrays:
    """``state``: the core's sphere arrays (free spheres, then clump members); ``n_free``;
    ``bodies``: the rigid-body arrays or None; ``total_mass`` [kg] of what moves."""

    state: dict
    n_free: int
    bodies: dict | None
    total_mass: float


def sphere_arrays(scene):
    """The sphere state of ``scene`` at t = 0: positions, velocities (0 for fixed spheres),
    masses and inverse masses and inertias (0 for fixed spheres), body stiffness of the
    linear law, material index; clump members appended after the free spheres."""
    sp = scene.spheres
    n = len(sp["radius"])
    mats = scene.materials
    dens = np.array([mats[m].density for m in sp["material"]], dtype=float)
    radius = np.ascontiguousarray(sp["radius"], dtype=np.float64)
    mass = dens * 4.0 / 3.0 * math.pi * radius ** 3
    inertia = 0.4 * mass * radius ** 2
    fixed = sp["fixed"]
    st = {
        "x": np.ascontiguousarray(sp["center"], dtype=np.float64).copy(),
        "v": np.where(fixed[:, None], 0.0, sp["velocity"]).astype(np.float64),
        "w": np.where(fixed[:, None], 0.0, sp["angular_velocity"]).astype(np.float64),
        "f": np.zeros((n, 3)), "t": np.zeros((n, 3)), "fext": np.zeros((n, 3)),
        "radius": radius, "mass": mass,
        "inv_mass": np.where(fixed, 0.0, 1.0 / mass),
        "inv_inertia": np.where(fixed, 0.0, 1.0 / inertia),
        "kbody": np.array([mats[m].body_stiffness(r) for m, r in zip(sp["material"], radius)],
                          dtype=np.float64),
        "mat": np.ascontiguousarray(sp["material"], dtype=np.int32),
    }
    for k in ("v", "w"):
        st[k] = np.ascontiguousarray(st[k])
    bodies = None
    if scene.clumps:      # member spheres follow the free ones (ballast/bodies.py)
        st, bodies = _with_members(st, scene)
    total = float(mass[~fixed].sum()) if n else 0.0
    if bodies is not None:
        total += float(bodies["mass"][bodies["inv_mass"] > 0].sum())
    return SphereArrays(st, n, bodies, total)


def _with_members(st, scene):
    """The state arrays with the clump members appended, and the body arrays."""
    mem, b = build_bodies(scene)
    mats = scene.materials
    add = {"x": mem["center"], "v": mem["velocity"], "w": mem["angular_velocity"],
           "radius": mem["radius"], "mass": mem["mass"], "inv_mass": mem["inv_mass"],
           "inv_inertia": mem["inv_inertia"], "mat": mem["material"],
           "kbody": np.array([mats[m].body_stiffness(r) for m, r in
                              zip(mem["material"], mem["radius"])], dtype=np.float64)}
    m = len(mem["radius"])
    for k in ("f", "t", "fext"):
        add[k] = np.zeros((m, 3))
    out = {k: np.ascontiguousarray(np.concatenate([st[k], add[k].astype(st[k].dtype)]))
           for k in st}
    n_free = len(st["radius"])
    b["body"] = np.concatenate([np.full(n_free, -1, np.int32), mem["body"]])
    b["members"] = (np.arange(m) + n_free).astype(np.int32)
    return out, b


@dataclass
class WallArrays:
    """``records``: one dict per wall in the core's bc_wall layout; ``tri`` (T, 9) [m] the
    mesh triangles in their initial pose, ``tri_wall`` (T,) their wall; ``reference`` (W, 3)
    [m] each wall's reference point (a plane's point, a mesh's vertex centroid)."""

    records: list
    tri: np.ndarray
    tri_wall: np.ndarray
    reference: np.ndarray


def motion_record(motion):
    """(kind, parameters) of a scene motion in the core's terms (`_core.MOTIONS`)."""
    p = np.asarray(motion.params(), dtype=np.float64)
    if p.shape != (_core.MOTION_NPAR,):
        raise InputError(f"a wall motion has {_core.MOTION_NPAR} parameters, "
                         f"{type(motion).__name__} gave {p.shape}", None, None, "motion")
    return int(motion.kind), p


def wall_arrays(scene):
    """The walls of ``scene`` for the core (`WallArrays`)."""
    mats = scene.materials
    records, tris, tri_wall = [], [], []
    for k, w in enumerate(scene.walls):
        m = mats[w.material]
        kind, mp = motion_record(w.motion)
        wd = dict(mat=w.material, motion=kind, mparam=list(mp),
                  k_const=m.normal_stiffness or 0.0,
                  k_per_radius=0.0 if m.normal_stiffness else math.pi * m.youngs_modulus / 2,
                  point=[0.0] * 3, normal=[0.0] * 3, tri_start=0, tri_count=0)
        if isinstance(w, Plane):
            wd.update(type=_core.WALL_PLANE, point=list(w.point), normal=list(w.normal))
        else:
            wd.update(type=_core.WALL_MESH, tri_start=len(tris), tri_count=len(w.triangles))
            tris.extend(w.vertices[w.triangles].reshape(-1, 9))
            tri_wall.extend([k] * len(w.triangles))
        records.append(wd)
    tri = np.ascontiguousarray(np.array(tris, dtype=np.float64).reshape(-1, 9))
    tri_wall = np.ascontiguousarray(np.array(tri_wall, dtype=np.int32))
    ref = np.array([np.array(w.point) if isinstance(w, Plane) else w.vertices.mean(axis=0)
                    for w in scene.walls]).reshape(-1, 3)
    return WallArrays(records, tri, tri_wall, ref)


def motion_offset(motion, t):
    """Translation [m] (3,) of a wall under a scene motion at time t [s] (as the core moves
    it)."""
    kind, p = motion_record(motion)
    if kind == _core.MOTION_VELOCITY:
        return p[:3] * t + p[3:6]
    if kind == _core.MOTION_SINUSOID:
        return p[:3] * math.sin(p[3] * t + p[4])
    return np.zeros(3)


def pair_tables(scene):
    """(pp, pw): (nmat^2, PAIR_NVAL) pair constants (`ballast.timestep.PAIR_FIELDS`) of
    sphere-sphere and of sphere-wall contacts, row ``a * nmat + b``."""
    mats = scene.materials
    nm = len(mats)
    pp = np.zeros((nm * nm, _core.PAIR_NVAL))
    pw = np.zeros((nm * nm, _core.PAIR_NVAL))
    for a in range(nm):
        for b in range(nm):
            pp[a * nm + b] = [pair_properties(mats[a], mats[b])[f] for f in PAIR_FIELDS]
            pw[a * nm + b] = [pair_properties(mats[a], mats[b], wall=True)[f]
                              for f in PAIR_FIELDS]
    return pp, pw


def bond_arrays(scene, x, restart=None):
    """Arrays of the bonds for the core: the table (`BondTable.arrays`), and the state (zero
    force and moment, reference normal i -> j from the positions ``x`` [m]) or the
    restart's ``bond_state`` / ``bond_intact``."""
    b = scene.bonds.arrays(scene)
    nb = len(b["model"])
    state = np.zeros((nb, _core.BOND_NSTATE))
    d = x[b["ij"][:, 1]] - x[b["ij"][:, 0]]
    L = np.linalg.norm(d, axis=1)
    if np.any(L == 0):
        k = int(np.flatnonzero(L == 0)[0])
        raise InputError(f"bond {k}: spheres {b['ij'][k, 0]} and {b['ij'][k, 1]} are at the "
                         "same place", None, None, "bonds")
    state[:, 6:9] = d / L[:, None]
    intact = np.ones(nb, np.uint8)
    if restart is not None and "bond_state" in restart:
        state[...] = restart["bond_state"]
        intact[...] = np.asarray(restart["bond_intact"]).astype(np.uint8)
    b.update(state=state, intact=intact)
    return b


def wall_speeds(scene):
    """Speed scale [m/s] of every prescribed wall motion (velocity, or 2 pi f A)."""
    out = []
    for w in scene.walls:
        if hasattr(w.motion, "velocity"):
            out.append(np.linalg.norm(w.motion.velocity))
        elif hasattr(w.motion, "amplitude"):
            out.append(np.linalg.norm(w.motion.amplitude) * 2 * math.pi * w.motion.frequency)
    return out


def energy_floor(x, radius, total_mass, gravity, impact_velocity):
    """Energy scale [J] below which kinetic-energy growth is not a blow-up: the mass times
    (g times the bed's extent plus the reference speed squared)."""
    if len(radius):
        lo, hi = x.min(axis=0), x.max(axis=0)
        # an infinite extent is refused by the neighbour grid (BC_ERR_EXTENT) right after
        with np.errstate(over="ignore", invalid="ignore"):
            extent = float(np.linalg.norm(hi - lo) + 2 * radius.max())
    else:
        extent = 1.0
    g = float(np.linalg.norm(gravity))
    return max(total_mass * (g * extent + impact_velocity ** 2), 1e-300)


def core_params(scene, dt, skin, max_overlap, energy_floor, isearch, threads, wall_slots,
                local_damping, lever_arm="contact"):
    """The core's parameter record (bc_params) as the wrapper takes it."""
    slots = int(wall_slots)
    if not 1 <= slots <= _core.MAX_WALL_SLOTS:
        raise InputError(f"expected 1 <= wall_slots <= {_core.MAX_WALL_SLOTS}, got "
                         f"{wall_slots!r}", None, None, "wall_slots")
    return dict(dt=dt, gravity=list(scene.gravity), skin=skin,
                law=_core.CONTACT_LAWS[scene.contact_law], nmat=len(scene.materials),
                max_overlap=float(max_overlap), energy_floor=energy_floor, energy_factor=1e3,
                check_every=100, isearch=int(isearch or 0), nthreads=threads, nslot=slots,
                local_damping=float(local_damping), lever_arm=_core.LEVER_ARMS[lever_arm])
