# ballast_core.pxd: mirror of ballast_core.h for the Cython wrapper.
from libc.stdint cimport int8_t, int32_t, int64_t, uint8_t

cdef extern from "ballast_core.h" nogil:
    int BC_VERSION
    int BC_LAW_LINEAR
    int BC_LAW_HERTZ
    int BC_WALL_PLANE
    int BC_WALL_MESH
    int BC_MOTION_FIXED
    int BC_MOTION_VELOCITY
    int BC_MOTION_SINUSOID
    int BC_ARM_CONTACT
    int BC_ARM_RIGID
    # constants Cython must know at compile time (array sizes)
    enum:
        BC_MAX_WALL_SLOTS
        BC_MOTION_NPAR
        BC_HISTORY_NVAL
        BC_GRID_MAX_LEVELS

    ctypedef enum bc_status:
        BC_OK
        BC_ERR_NAN
        BC_ERR_ENERGY
        BC_ERR_OVERLAP
        BC_ERR_NOMEM
        BC_ERR_ARG
        BC_ERR_WALL_SLOTS
        BC_ERR_EXTENT

    ctypedef struct bc_pair:
        double zeta, mu, rns, rzs, mur, etar, estar, gstar

    ctypedef struct bc_spheres:
        int64_t n
        double *x
        double *v
        double *w
        double *f
        double *t
        double *fext
        const double *radius
        const double *mass
        const double *inv_mass
        const double *inv_inertia
        const double *kbody
        const int32_t *mat

    ctypedef struct bc_wall:
        int32_t type
        int32_t mat
        int32_t motion
        int32_t pad
        double mparam[BC_MOTION_NPAR]
        double k_const
        double k_per_radius
        double point[3]
        double normal[3]
        int64_t tri_start
        int64_t tri_count

    ctypedef struct bc_params:
        double dt
        double gravity[3]
        double skin
        int32_t law
        int32_t nmat
        double max_overlap
        double energy_floor
        double energy_factor
        int32_t check_every
        int32_t isearch
        int32_t nthreads
        int32_t nslot
        double local_damping
        int32_t lever_arm

    int BC_BOND_PARALLEL
    int BC_BOND_CONTACT
    int BC_BOND_COHESIVE
    int BC_BOND_NPAR
    int BC_BOND_NSTATE

    ctypedef struct bc_bonds:
        int64_t n
        const int64_t *ij
        const int32_t *model
        const double *par
        double *state
        uint8_t *intact
    ctypedef struct bc_bodies:
        int64_t nb
        double *x
        double *v
        double *q
        double *w
        double *f
        double *t
        double *fext
        double *text
        double *tbody
        const double *mass
        const double *inv_mass
        const double *inertia
        const int64_t *mstart
        const int32_t *members
        const double *local
        const int32_t *body

    ctypedef struct bc_system:
        pass

    bc_status bc_set_bodies(bc_system *sys, const bc_bodies *b)
    void bc_place_bodies(bc_system *sys)

    bc_status bc_create(bc_system **out, const bc_params *p, const bc_spheres *s,
                        int32_t nwalls, const bc_wall *walls,
                        int64_t ntri, const double *tri, const int32_t *tri_wall,
                        const bc_pair *pp, const bc_pair *pw, double time, int64_t step)
    void bc_destroy(bc_system *sys)
    bc_status bc_init_forces(bc_system *sys)
    bc_status bc_advance(bc_system *sys, int64_t nsteps)
    void bc_error_info(const bc_system *sys, int64_t *step, int64_t *particle, double *value)
    double bc_time(const bc_system *sys)
    int64_t bc_step(const bc_system *sys)
    int64_t bc_nbuilds(const bc_system *sys)
    bc_status bc_set_dt(bc_system *sys, double dt)
    void bc_request_build(bc_system *sys)
    bc_status bc_set_grid_levels(bc_system *sys, int32_t levels)
    int32_t bc_grid_levels(const bc_system *sys)
    void bc_set_lean(bc_system *sys, int32_t on)
    int32_t bc_set_simd(bc_system *sys, int32_t mode)
    bc_status bc_set_local_damping(bc_system *sys, double alpha)
    bc_status bc_set_wall_motion(bc_system *sys, int32_t wall, int32_t motion, const double *mparam)
    void bc_wall_offset(const bc_system *sys, int32_t wall, double *off)
    void bc_get_wall_motion(const bc_system *sys, int32_t wall, int32_t *motion, double *mparam)
    int64_t bc_count_contacts(const bc_system *sys)
    void bc_export_contacts(const bc_system *sys, int64_t *ci, int64_t *cj, double *point,
                            double *fn, double *ft)
    void bc_wall_forces(const bc_system *sys, double *out)
    void bc_energies(const bc_system *sys, double *kinetic, double *elastic)
    int64_t bc_count_pair_history(const bc_system *sys)
    void bc_export_pair_history(const bc_system *sys, int64_t *pi, int64_t *pj, double *h)
    int64_t bc_count_wall_history(const bc_system *sys)
    void bc_export_wall_history(const bc_system *sys, int64_t *sphere, int32_t *wall,
                                int64_t *key, double *h)
    bc_status bc_import_history(bc_system *sys, int64_t np, const int64_t *pi, const int64_t *pj,
                                const double *ph, int64_t nw, const int64_t *sphere,
                                const int32_t *wall, const int64_t *key, const double *wh)
    bc_status bc_set_bonds(bc_system *sys, const bc_bonds *b)
    void bc_bond_stresses(const bc_system *sys, double *sigma, double *tau)
    int64_t bc_bond_event_count(const bc_system *sys)
    void bc_bond_events_drain(bc_system *sys, int64_t *step, double *time, int64_t *bond,
                              int8_t *mode, double *pos, double *sigma, double *tau)
