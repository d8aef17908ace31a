# cython: language_level=3
"""ballast._core: the Python boundary of the C core (ext/ballast_core.h).

Every C call runs with the GIL released. State arrays are owned by the caller (NumPy) and
passed by pointer: they must be C-contiguous and of the exact dtype, never copied, so that
``Simulation.spheres.position`` and friends stay live views of the core's state.
"""
import numpy as np
cimport numpy as cnp
from libc.stdint cimport int8_t, int32_t, int64_t, uint8_t
from libc.string cimport memset

from ballast_core cimport *


cnp.import_array()

# The enum values, record widths and limits of ballast_core.h, the one source of them: the
# Python side (ballast.assemble, ballast.bonds, the checkpoint layout) reads them from here.
VERSION = BC_VERSION
#: contact laws (bc_params.law), by the scene's name of the law
LAW_LINEAR = BC_LAW_LINEAR
LAW_HERTZ = BC_LAW_HERTZ
CONTACT_LAWS = {"linear": BC_LAW_LINEAR, "hertz": BC_LAW_HERTZ}
#: lever-arm conventions of the tangential force (bc_params.lever_arm), by name
ARM_CONTACT = BC_ARM_CONTACT
ARM_RIGID = BC_ARM_RIGID
LEVER_ARMS = {"contact": BC_ARM_CONTACT, "rigid": BC_ARM_RIGID}
#: wall kinds (bc_wall.type)
WALL_PLANE = BC_WALL_PLANE
WALL_MESH = BC_WALL_MESH
WALL_KINDS = {"plane": BC_WALL_PLANE, "mesh": BC_WALL_MESH}
#: wall motions (bc_wall.motion), by the scene file's motion type, and their parameter count
MOTION_FIXED = BC_MOTION_FIXED
MOTION_VELOCITY = BC_MOTION_VELOCITY
MOTION_SINUSOID = BC_MOTION_SINUSOID
MOTIONS = {"fixed": BC_MOTION_FIXED, "velocity": BC_MOTION_VELOCITY,
           "sinusoid": BC_MOTION_SINUSOID}
MOTION_NPAR = BC_MOTION_NPAR
#: bond models (bc_bonds.model), by name; parameters and restart state per bond
BOND_PARALLEL = BC_BOND_PARALLEL
BOND_CONTACT = BC_BOND_CONTACT
BOND_COHESIVE = BC_BOND_COHESIVE
BOND_MODELS = {"parallel": BC_BOND_PARALLEL, "contact": BC_BOND_CONTACT,
               "cohesive": BC_BOND_COHESIVE}
BOND_NPAR = BC_BOND_NPAR
BOND_NSTATE = BC_BOND_NSTATE
#: most wall contacts one sphere can hold (Simulation's wall_slots)
MAX_WALL_SLOTS = BC_MAX_WALL_SLOTS
#: doubles of contact history per sphere pair or wall slot (checkpoint pair/wall_history)
HISTORY_NVAL = BC_HISTORY_NVAL
#: most levels of the neighbour grid (Simulation's grid_levels)
GRID_MAX_LEVELS = BC_GRID_MAX_LEVELS
#: doubles of one bc_pair record (the pair tables' row; ballast.timestep.PAIR_FIELDS names them)
PAIR_NVAL = sizeof(bc_pair) // sizeof(double)

WALL_FIELDS = ("type", "mat", "motion", "mparam", "k_const", "k_per_radius", "point", "normal",
               "tri_start", "tri_count")

_KINDS = {BC_ERR_NAN: "nan", BC_ERR_ENERGY: "energy", BC_ERR_OVERLAP: "overlap",
          BC_ERR_NOMEM: "memory", BC_ERR_ARG: "argument", BC_ERR_WALL_SLOTS: "wall_slots",
          BC_ERR_EXTENT: "extent"}


class CoreError(RuntimeError):
    """An error code from the C core, with the step, particle and value it reported."""

    def __init__(self, code, step=-1, particle=-1, value=float("nan")):
        self.code, self.step, self.particle, self.value = int(code), int(step), int(particle), value
        self.kind = _KINDS.get(self.code, "unknown")
        super().__init__(f"core error {self.kind} (code {self.code}) at step {self.step}, "
                         f"particle {self.particle}, value {self.value!r}")


def _arr(a, dtype, shape, name, writable=False):
    """The one gatekeeper for arrays handed to C: exact dtype, C order, shape; no copies."""
    if not isinstance(a, np.ndarray):
        raise TypeError(f"{name}: expected a numpy array, got {type(a).__name__}")
    if a.dtype != np.dtype(dtype):
        raise TypeError(f"{name}: expected dtype {np.dtype(dtype)}, got {a.dtype}")
    if not a.flags.c_contiguous:
        raise ValueError(f"{name}: expected a C-contiguous array")
    if writable and not a.flags.writeable:
        raise ValueError(f"{name}: expected a writable array")
    if tuple(a.shape) != tuple(shape):
        raise ValueError(f"{name}: expected shape {tuple(shape)}, got {a.shape}")
    return a


cdef class Core:
    """A running system. Create with the state arrays (kept alive here) and the scene tables."""

    cdef bc_system *sys
    cdef object _keep
    cdef object _keep_bodies
    cdef public int64_t n
    cdef public int32_t nwalls

    def __cinit__(self, dict s, list walls, tri, tri_wall, pp, pw, dict p, double time,
                  int64_t step):
        self.sys = NULL
        cdef int64_t n = len(s["radius"])
        self.n = n
        cdef bc_spheres sp
        cdef bc_params par
        cdef bc_wall *cw = NULL
        cdef int32_t nw = len(walls)
        self.nwalls = nw
        nmat = int(p["nmat"])
        keep = {}
        for name in ("x", "v", "w", "f", "t", "fext"):
            keep[name] = _arr(s[name], np.float64, (n, 3), name, writable=True)
        for name in ("radius", "mass", "inv_mass", "inv_inertia", "kbody"):
            keep[name] = _arr(s[name], np.float64, (n,), name)
        keep["mat"] = _arr(s["mat"], np.int32, (n,), "mat")
        ntri = len(tri_wall)
        keep["tri"] = _arr(tri, np.float64, (ntri, 9), "tri")
        keep["tri_wall"] = _arr(tri_wall, np.int32, (ntri,), "tri_wall")
        keep["pp"] = _arr(pp, np.float64, (nmat * nmat, PAIR_NVAL), "pp")
        keep["pw"] = _arr(pw, np.float64, (nmat * nmat, PAIR_NVAL), "pw")
        self._keep = keep

        cdef double[:, ::1] x = keep["x"], v = keep["v"], w = keep["w"]
        cdef double[:, ::1] f = keep["f"], t = keep["t"], fe = keep["fext"]
        cdef double[::1] rad = keep["radius"], mass = keep["mass"], im = keep["inv_mass"]
        cdef double[::1] ii = keep["inv_inertia"], kb = keep["kbody"]
        cdef int32_t[::1] mat = keep["mat"]
        sp.n = n
        sp.x = &x[0, 0] if n else NULL
        sp.v = &v[0, 0] if n else NULL
        sp.w = &w[0, 0] if n else NULL
        sp.f = &f[0, 0] if n else NULL
        sp.t = &t[0, 0] if n else NULL
        sp.fext = &fe[0, 0] if n else NULL
        sp.radius = &rad[0] if n else NULL
        sp.mass = &mass[0] if n else NULL
        sp.inv_mass = &im[0] if n else NULL
        sp.inv_inertia = &ii[0] if n else NULL
        sp.kbody = &kb[0] if n else NULL
        sp.mat = &mat[0] if n else NULL

        par.dt = p["dt"]
        for k in range(3):
            par.gravity[k] = p["gravity"][k]
        par.skin = p["skin"]
        par.law = p["law"]
        par.nmat = nmat
        par.max_overlap = p["max_overlap"]
        par.energy_floor = p["energy_floor"]
        par.energy_factor = p["energy_factor"]
        par.check_every = p["check_every"]
        par.isearch = p["isearch"]
        par.nthreads = p["nthreads"]
        par.nslot = p["nslot"]
        par.local_damping = p.get("local_damping", 0.0)
        par.lever_arm = p.get("lever_arm", BC_ARM_CONTACT)

        cdef bytes wbuf = b"\0" * (sizeof(bc_wall) * max(nw, 1))
        cw = <bc_wall *> <char *> wbuf
        for k, wd in enumerate(walls):
            cw[k].type = wd["type"]
            cw[k].mat = wd["mat"]
            cw[k].motion = wd["motion"]
            if len(wd["mparam"]) != BC_MOTION_NPAR:
                raise ValueError(f"wall {k}: mparam: expected {BC_MOTION_NPAR} numbers")
            for q in range(BC_MOTION_NPAR):
                cw[k].mparam[q] = wd["mparam"][q]
            cw[k].k_const = wd["k_const"]
            cw[k].k_per_radius = wd["k_per_radius"]
            for q in range(3):
                cw[k].point[q] = wd["point"][q]
                cw[k].normal[q] = wd["normal"][q]
            cw[k].tri_start = wd["tri_start"]
            cw[k].tri_count = wd["tri_count"]

        cdef double[:, ::1] trv = keep["tri"]
        cdef int32_t[::1] trw = keep["tri_wall"]
        cdef double[:, ::1] ppv = keep["pp"], pwv = keep["pw"]
        cdef const double *trp = &trv[0, 0] if ntri else NULL
        cdef const int32_t *trwp = &trw[0] if ntri else NULL
        cdef bc_status st
        with nogil:
            st = bc_create(&self.sys, &par, &sp, nw, cw, ntri, trp, trwp,
                           <bc_pair *> &ppv[0, 0], <bc_pair *> &pwv[0, 0], time, step)
        self._check(st)

    def __dealloc__(self):
        if self.sys != NULL:
            bc_destroy(self.sys)
            self.sys = NULL

    cdef _check(self, bc_status st):
        """Turn a C status into a Python exception (the one place that does so)."""
        cdef int64_t step = -1, particle = -1
        cdef double value = float("nan")
        if st == BC_OK:
            return
        if st == BC_ERR_NOMEM:
            raise MemoryError("the DEM core could not allocate memory")
        if st == BC_ERR_ARG and self.sys == NULL:
            raise ValueError("the DEM core rejected its parameters (dt, skin, sizes)")
        if self.sys != NULL:
            bc_error_info(self.sys, &step, &particle, &value)
        raise CoreError(st, step, particle, value)

    def set_bodies(self, dict b):
        """Declare rigid clumps: arrays x, v, w, f, t, fext, text, tbody (B, 3), q (B, 4),
        mass, inv_mass (B,), inertia (B, 3), mstart (B+1,) int64, members (M,) int32,
        local (M, 3), body (N,) int32. They are kept alive and used in place."""
        cdef bc_bodies cb
        memset(&cb, 0, sizeof(cb))
        nb = len(b["mass"])
        keep = {}
        for name in ("x", "v", "w", "f", "t", "fext", "text", "tbody"):
            keep[name] = _arr(b[name], np.float64, (nb, 3), name, writable=True)
        keep["q"] = _arr(b["q"], np.float64, (nb, 4), "q", writable=True)
        keep["mass"] = _arr(b["mass"], np.float64, (nb,), "mass")
        keep["inv_mass"] = _arr(b["inv_mass"], np.float64, (nb,), "inv_mass")
        keep["inertia"] = _arr(b["inertia"], np.float64, (nb, 3), "inertia")
        keep["mstart"] = _arr(b["mstart"], np.int64, (nb + 1,), "mstart")
        nm = len(b["members"])
        keep["members"] = _arr(b["members"], np.int32, (nm,), "members")
        keep["local"] = _arr(b["local"], np.float64, (nm, 3), "local")
        keep["body"] = _arr(b["body"], np.int32, (self.n,), "body")
        self._keep_bodies = keep
        cdef double[:, ::1] x, v, w, f, t, fe, te, tb, q, ine, loc
        cdef double[::1] ms, im
        cdef int64_t[::1] mst
        cdef int32_t[::1] mem, bod
        cb.nb = nb
        if nb:
            x = keep["x"]; v = keep["v"]; w = keep["w"]; f = keep["f"]; t = keep["t"]
            fe = keep["fext"]; te = keep["text"]; tb = keep["tbody"]; q = keep["q"]
            ine = keep["inertia"]; loc = keep["local"]; ms = keep["mass"]; im = keep["inv_mass"]
            mst = keep["mstart"]; mem = keep["members"]; bod = keep["body"]
            cb.x = &x[0, 0]; cb.v = &v[0, 0]; cb.w = &w[0, 0]; cb.f = &f[0, 0]; cb.t = &t[0, 0]
            cb.fext = &fe[0, 0]; cb.text = &te[0, 0]; cb.tbody = &tb[0, 0]; cb.q = &q[0, 0]
            cb.mass = &ms[0]; cb.inv_mass = &im[0]; cb.inertia = &ine[0, 0]
            cb.mstart = &mst[0]; cb.members = &mem[0]; cb.local = &loc[0, 0]; cb.body = &bod[0]
        cdef bc_status st
        with nogil:
            st = bc_set_bodies(self.sys, &cb)
        self._check(st)

    def place_bodies(self):
        """Set member positions and velocities from the body state."""
        with nogil:
            bc_place_bodies(self.sys)

    def init_forces(self):
        cdef bc_status st
        with nogil:
            st = bc_init_forces(self.sys)
        self._check(st)

    def advance(self, int64_t nsteps):
        """Advance nsteps steps (GIL released)."""
        cdef bc_status st
        with nogil:
            st = bc_advance(self.sys, nsteps)
        self._check(st)

    @property
    def time(self):
        return bc_time(self.sys)

    @property
    def step(self):
        return bc_step(self.sys)

    @property
    def nbuilds(self):
        return bc_nbuilds(self.sys)

    def set_dt(self, double dt):
        self._check(bc_set_dt(self.sys, dt))

    def request_build(self):
        bc_request_build(self.sys)

    def set_grid_levels(self, int32_t levels):
        """Most levels of the neighbour grid from the next build: 0 automatic, 1 one level."""
        self._check(bc_set_grid_levels(self.sys, levels))

    def set_lean(self, bint on):
        """Lean paths of the force loop on (default) or off (the general law everywhere; the
        results are bitwise the same, which tests/test_lean_path.py checks)."""
        bc_set_lean(self.sys, 1 if on else 0)

    def set_simd(self, int32_t mode):
        """Lanes of the lean law: 0 the widest the processor has (default), 1 none, 2 the
        x86-64-v2 baseline's two. Returns the lane width now in use (1, 2 or 4); the results
        are bitwise the same for every mode (tests/test_lean_path.py)."""
        return bc_set_simd(self.sys, mode)

    @property
    def grid_levels(self):
        """Non-empty levels of the neighbour grid at the last build."""
        return bc_grid_levels(self.sys)

    def set_local_damping(self, double alpha):
        self._check(bc_set_local_damping(self.sys, alpha))

    def set_wall_motion(self, int32_t wall, int32_t motion, mparam):
        cdef double[::1] m = np.ascontiguousarray(mparam, dtype=np.float64)
        if m.shape[0] != BC_MOTION_NPAR:
            raise ValueError(f"mparam: expected {BC_MOTION_NPAR} numbers")
        self._check(bc_set_wall_motion(self.sys, wall, motion, &m[0]))

    def wall_motions(self):
        """(W, 1 + MOTION_NPAR) float64: each wall's motion kind (MOTION_*) and parameters
        now, as `set_wall_motion` takes them."""
        out = np.zeros((self.nwalls, 1 + BC_MOTION_NPAR))
        cdef double[:, ::1] o = out
        cdef int32_t kind
        for k in range(self.nwalls):
            bc_get_wall_motion(self.sys, k, &kind, &o[k, 1])
            o[k, 0] = kind
        return out

    def wall_offsets(self):
        out = np.zeros((self.nwalls, 3))
        cdef double[:, ::1] o = out
        for k in range(self.nwalls):
            bc_wall_offset(self.sys, k, &o[k, 0])
        return out

    def contacts(self):
        """Dict of the contacts in force: i, j (wall as -(wall+1)), point, normal_force,
        tangential_force (forces on sphere i)."""
        cdef int64_t c
        with nogil:
            c = bc_count_contacts(self.sys)
        ci = np.empty(c, np.int64)
        cj = np.empty(c, np.int64)
        pt = np.empty((c, 3))
        fn = np.empty((c, 3))
        ft = np.empty((c, 3))
        cdef int64_t[::1] a = ci, b = cj
        cdef double[:, ::1] p_ = pt, n_ = fn, t_ = ft
        if c:
            with nogil:
                bc_export_contacts(self.sys, &a[0], &b[0], &p_[0, 0], &n_[0, 0], &t_[0, 0])
        return {"i": ci, "j": cj, "point": pt, "normal_force": fn, "tangential_force": ft}

    def count_contacts(self):
        cdef int64_t c
        with nogil:
            c = bc_count_contacts(self.sys)
        return c

    def wall_forces(self):
        out = np.zeros((self.nwalls, 3))
        cdef double[:, ::1] o = out
        if self.nwalls:
            with nogil:
                bc_wall_forces(self.sys, &o[0, 0])
        return out

    def energies(self):
        cdef double ke = 0, el = 0
        with nogil:
            bc_energies(self.sys, &ke, &el)
        return ke, el

    def export_history(self):
        """Contact history arrays for a checkpoint."""
        cdef int64_t np_, nw
        with nogil:
            np_ = bc_count_pair_history(self.sys)
            nw = bc_count_wall_history(self.sys)
        pi = np.zeros(np_, np.int64)
        pj = np.zeros(np_, np.int64)
        ph = np.zeros((np_, BC_HISTORY_NVAL))
        ws = np.zeros(nw, np.int64)
        ww = np.zeros(nw, np.int32)
        wk = np.zeros(nw, np.int64)
        wh = np.zeros((nw, BC_HISTORY_NVAL))
        cdef int64_t[::1] a = pi, b = pj, c = ws, e = wk
        cdef int32_t[::1] d = ww
        cdef double[:, ::1] h1 = ph, h2 = wh
        if np_:
            with nogil:
                bc_export_pair_history(self.sys, &a[0], &b[0], &h1[0, 0])
        if nw:
            with nogil:
                bc_export_wall_history(self.sys, &c[0], &d[0], &e[0], &h2[0, 0])
        return {"pair_i": pi, "pair_j": pj, "pair_history": ph, "wall_sphere": ws,
                "wall_index": ww, "wall_key": wk, "wall_history": wh}

    def import_history(self, dict h):
        pi = _arr(h["pair_i"], np.int64, (len(h["pair_i"]),), "pair_i")
        np_ = len(pi)
        pj = _arr(h["pair_j"], np.int64, (np_,), "pair_j")
        ph = _arr(h["pair_history"], np.float64, (np_, BC_HISTORY_NVAL), "pair_history")
        ws = _arr(h["wall_sphere"], np.int64, (len(h["wall_sphere"]),), "wall_sphere")
        nw = len(ws)
        ww = _arr(h["wall_index"], np.int32, (nw,), "wall_index")
        wk = _arr(h["wall_key"], np.int64, (nw,), "wall_key")
        wh = _arr(h["wall_history"], np.float64, (nw, BC_HISTORY_NVAL), "wall_history")
        # one spare element keeps the pointers valid for empty arrays
        pi_ = np.append(pi, 0); pj_ = np.append(pj, 0)
        ph_ = np.vstack([ph, np.zeros((1, BC_HISTORY_NVAL))])
        ws_ = np.append(ws, 0); ww_ = np.append(ww, 0).astype(np.int32)
        wk_ = np.append(wk, 0); wh_ = np.vstack([wh, np.zeros((1, BC_HISTORY_NVAL))])
        cdef int64_t[::1] a = pi_, b = pj_, c = ws_, e = wk_
        cdef int32_t[::1] d = ww_
        cdef double[:, ::1] h1 = ph_, h2 = wh_
        cdef int64_t n1 = np_, n2 = nw
        cdef bc_status st
        with nogil:
            st = bc_import_history(self.sys, n1, &a[0], &b[0], &h1[0, 0], n2, &c[0], &d[0],
                                   &e[0], &h2[0, 0])
        self._check(st)

    def set_bonds(self, dict b):
        """Hand the bond arrays to the core (kept alive here, never copied): ij (nb, 2) int64,
        model (nb,) int32, par (nb, BOND_NPAR) float64, state (nb, BOND_NSTATE) float64
        (writable), intact (nb,) uint8 (writable)."""
        nb = len(b["model"])
        keep = {"ij": _arr(b["ij"], np.int64, (nb, 2), "bond ij"),
                "model": _arr(b["model"], np.int32, (nb,), "bond model"),
                "par": _arr(b["par"], np.float64, (nb, BC_BOND_NPAR), "bond par"),
                "state": _arr(b["state"], np.float64, (nb, BC_BOND_NSTATE), "bond state",
                              writable=True),
                "intact": _arr(b["intact"], np.uint8, (nb,), "bond intact", writable=True)}
        self._keep["bonds"] = keep
        cdef bc_bonds cb
        cb.n = nb
        cdef int64_t[:, ::1] ij = keep["ij"]
        cdef int32_t[::1] mo = keep["model"]
        cdef double[:, ::1] pa = keep["par"], stt = keep["state"]
        cdef uint8_t[::1] it = keep["intact"]
        cb.ij = &ij[0, 0] if nb else NULL
        cb.model = &mo[0] if nb else NULL
        cb.par = &pa[0, 0] if nb else NULL
        cb.state = &stt[0, 0] if nb else NULL
        cb.intact = &it[0] if nb else NULL
        cdef bc_status st
        with nogil:
            st = bc_set_bonds(self.sys, &cb)
        self._check(st)

    def bond_stresses(self, int64_t nb):
        """Current (sigma, tau) [Pa] of every bond (tension-positive sigma)."""
        sig = np.zeros(nb)
        tau = np.zeros(nb)
        cdef double[::1] a = sig, c = tau
        if nb:
            with nogil:
                bc_bond_stresses(self.sys, &a[0], &c[0])
        return sig, tau

    def drain_bond_events(self):
        """Break events since the last call: dict of step, time, bond, mode, position,
        normal_stress, shear_stress; the core's buffer is emptied."""
        cdef int64_t c = bc_bond_event_count(self.sys)
        step = np.zeros(c, np.int64)
        tm = np.zeros(c)
        bond = np.zeros(c, np.int64)
        mode = np.zeros(c, np.int8)
        pos = np.zeros((c, 3))
        sig = np.zeros(c)
        tau = np.zeros(c)
        cdef int64_t[::1] a = step, b_ = bond
        cdef double[::1] t_ = tm, s_ = sig, u_ = tau
        cdef int8_t[::1] m_ = mode
        cdef double[:, ::1] p_ = pos
        if c:
            with nogil:
                bc_bond_events_drain(self.sys, &a[0], &t_[0], &b_[0], &m_[0], &p_[0, 0],
                                     &s_[0], &u_[0])
        return {"step": step, "time": tm, "bond": bond, "mode": mode, "position": pos,
                "normal_stress": sig, "shear_stress": tau}
