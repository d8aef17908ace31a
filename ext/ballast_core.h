/* ballast_core.h: the compiled time-stepping core of BallastDEM.
 *
 * Plain C11. The core owns no Python objects: the caller passes pointers to state arrays it owns
 * (positions, velocities, ...) and the core keeps internal arrays of its own (neighbour lists,
 * contact history). SI units everywhere: m, kg, s, N, Pa.
 *
 * Loop order of one step (velocity Verlet, LAMMPS style):
 *   1. half kick  v += dt/2 F/m, w += dt/2 T/I   (free spheres only)
 *   2. drift      x += dt v;  time += dt;  walls moved to their prescribed position at time
 *   3. neighbour rebuild if 2 max|x - x_build| > skin, or max|x - x_build| + max wall travel
 *      > skin, or isearch steps have passed (contact history carried over by sorted pair keys)
 *   4. forces at the new positions, with the half-step velocities in the dashpots
 *   5. half kick  v += dt/2 F/m, w += dt/2 T/I;  stability checks
 * With Cundall's local damping alpha > 0, each kick uses F_k - alpha |F_k| sign(v_k) per
 * component (and likewise for torques), for quasi-static stages.
 * Force summation per sphere runs over its contacts in a fixed order, so the result does not
 * depend on the number of OpenMP threads (bitwise).
 */
#ifndef BALLAST_CORE_H
#define BALLAST_CORE_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define BC_VERSION 1

typedef enum {
    BC_OK = 0,
    BC_ERR_NAN = 1,        /* a non-finite position, velocity or force */
    BC_ERR_ENERGY = 2,     /* kinetic energy grew beyond the allowed factor between checks */
    BC_ERR_OVERLAP = 3,    /* an overlap beyond max_overlap times the smaller radius */
    BC_ERR_NOMEM = 4,      /* an allocation failed */
    BC_ERR_ARG = 5,        /* an argument is out of range */
    BC_ERR_WALL_SLOTS = 6, /* a sphere touches more wall features than it has slots for */
    BC_ERR_EXTENT = 7      /* a position the neighbour grid cannot span: not finite, or the
                              spheres spread over more than 2^40 cells of the smallest sphere's
                              size (bc_error_info: the sphere and that coordinate) */
} bc_status;

enum { BC_LAW_LINEAR = 0, BC_LAW_HERTZ = 1 };
enum { BC_WALL_PLANE = 0, BC_WALL_MESH = 1 };
enum { BC_MOTION_FIXED = 0, BC_MOTION_VELOCITY = 1, BC_MOTION_SINUSOID = 2 };
/* lever arm of the tangential force: CONTACT, from the centre to the contact point (R - delta/2
 * for sphere pairs, R - delta for walls: the point on the wall surface); RIGID, the radius R */
enum { BC_ARM_CONTACT = 0, BC_ARM_RIGID = 1 };

/* Limits and record widths (ballast._core exports them; Python never retypes them) */
#define BC_MAX_WALL_SLOTS 16  /* largest bc_params.nslot: wall contacts one sphere can hold */
#define BC_MOTION_NPAR 7      /* parameters of a wall motion (bc_wall.mparam) */
#define BC_GRID_MAX_LEVELS 16 /* most levels of the neighbour grid (cell sizes a factor 2 apart) */
#define BC_HISTORY_NVAL 6     /* contact history per sphere pair or wall slot: tangential
                                 spring [m] (3), rolling spring torque [N m] (3) */

/* Interaction properties of a pair of materials (precomputed by the caller). */
typedef struct {
    double zeta;   /* normal damping ratio, zeta = -ln e / sqrt(pi^2 + ln^2 e) [-] */
    double mu;     /* sliding friction coefficient [-] */
    double rns;    /* Ks/Kn, linear law [-] */
    double rzs;    /* Cs/Cn [-] */
    double mur;    /* rolling friction coefficient [-] */
    double etar;   /* rolling dashpot ratio [-] */
    double estar;  /* Hertz effective Young's modulus [Pa] */
    double gstar;  /* Hertz effective shear modulus [Pa] */
} bc_pair;

/* Sphere state, struct of arrays, all owned by the caller. (n,3) arrays are row-major. */
typedef struct {
    int64_t n;
    double *x, *v, *w;        /* position [m], velocity [m/s], angular velocity [rad/s] */
    double *f, *t;            /* force [N] and torque [N m] of the last evaluation */
    double *fext;             /* external force [N] added every step */
    const double *radius;     /* [m] */
    const double *mass;       /* [kg] */
    const double *inv_mass;   /* [1/kg], 0 for fixed spheres */
    const double *inv_inertia;/* [1/(kg m^2)], 0 for fixed spheres */
    const double *kbody;      /* per-body normal stiffness of the linear law [N/m] */
    const int32_t *mat;       /* material index */
} bc_spheres;

/* A wall: an infinite plane or a rigid triangle mesh, with a prescribed translation. */
typedef struct {
    int32_t type;          /* BC_WALL_PLANE or BC_WALL_MESH */
    int32_t mat;           /* material index */
    int32_t motion;        /* BC_MOTION_* */
    int32_t pad;
    double mparam[BC_MOTION_NPAR]; /* velocity: v[3], offset at t=0 [3]; sinusoid: A[3], omega [rad/s], phase [rad] */
    double k_const;        /* body stiffness [N/m] if > 0 ...                     */
    double k_per_radius;   /* ... else k = k_per_radius * R of the touching sphere */
    double point[3];       /* plane: a point [m] */
    double normal[3];      /* plane: unit normal pointing into the domain */
    int64_t tri_start;     /* mesh: first triangle in the global triangle table */
    int64_t tri_count;     /* mesh: number of triangles */
} bc_wall;

typedef struct {
    double dt;             /* [s] */
    double gravity[3];     /* [m/s^2] */
    double skin;           /* Verlet skin [m] */
    int32_t law;           /* BC_LAW_* */
    int32_t nmat;
    double max_overlap;    /* allowed overlap as a fraction of the smaller radius */
    double energy_floor;   /* [J]: energy scale below which growth is not a blow-up */
    double energy_factor;  /* allowed growth of kinetic energy between two checks */
    int32_t check_every;   /* steps between energy checks */
    int32_t isearch;       /* max steps between neighbour builds, 0 = no limit */
    int32_t nthreads;      /* OpenMP threads, 0 = runtime default */
    int32_t nslot;         /* wall contacts a sphere can hold, 1..BC_MAX_WALL_SLOTS */
    double local_damping;  /* Cundall non-viscous damping coefficient alpha in [0, 1) */
    int32_t lever_arm;     /* BC_ARM_* */
} bc_params;

/* Bonds (bonds.c), arrays owned by the caller. i, j: sphere indices of each bond. */
/* PARALLEL: force and moment, beside the pair's contact law; CONTACT: force only, replacing
 * the pair's contact law while intact; COHESIVE: a parallel bond's force, moment, stresses and
 * strengths, replacing the pair's contact law while intact (one interaction per pair) */
enum { BC_BOND_PARALLEL = 0, BC_BOND_CONTACT = 1, BC_BOND_COHESIVE = 2 };
#define BC_BOND_NPAR 8    /* radius Rb [m], kn, ks (parallel, cohesive: [Pa/m]; contact: [N/m]),
                             tensile and shear strength (parallel, cohesive: [Pa]; contact: [N]),
                             A [m^2], I [m^4], J [m^4] */
#define BC_BOND_NSTATE 9  /* force on j [N] (3), moment on j [N m] (3), reference normal (3) */
typedef struct {
    int64_t n;
    const int64_t *ij;      /* n x 2 */
    const int32_t *model;   /* BC_BOND_* */
    const double *par;      /* n x BC_BOND_NPAR */
    double *state;          /* n x BC_BOND_NSTATE, float64 restart state */
    uint8_t *intact;        /* 1 intact, 0 broken */
} bc_bonds;
/* Rigid clumps (ext/clumps.c), all arrays owned by the caller. Members of body k are the
 * spheres members[mstart[k] .. mstart[k+1]) in increasing index; their body-frame offsets from
 * the centroid are local (3 per member, principal frame). body[i] is sphere i's body or -1. */
typedef struct {
    int64_t nb;
    double *x, *v, *q, *w;    /* centroid [m], velocity [m/s], quaternion w,x,y,z, ang. vel. [rad/s] */
    double *f, *t;            /* total force [N] and torque about the centroid [N m], last evaluation */
    double *fext, *text;      /* external force [N] and torque [N m], global frame */
    double *tbody;            /* external torque in the body (principal) frame [N m] */
    const double *mass;       /* [kg] */
    const double *inv_mass;   /* [1/kg], 0 for a fixed body */
    const double *inertia;    /* principal moments [kg m^2], 3 per body */
    const int64_t *mstart;    /* nb+1 */
    const int32_t *members;
    const double *local;      /* [m] */
    const int32_t *body;      /* per sphere */
} bc_bodies;

typedef struct bc_system bc_system;

/* Create a system. Walls and triangles (ntri x 9 doubles: 3 vertices of 3 coordinates, in the
 * mesh's initial pose; tri_wall gives the owning wall) and the pair tables (nmat*nmat each:
 * pp for sphere-sphere, pw[sphere_mat*nmat + wall_mat] for sphere-wall) are copied. */
bc_status bc_create(bc_system **out, const bc_params *p, const bc_spheres *s,
                    int32_t nwalls, const bc_wall *walls,
                    int64_t ntri, const double *tri, const int32_t *tri_wall,
                    const bc_pair *pp, const bc_pair *pw, double time, int64_t step);
void bc_destroy(bc_system *sys);

/* Declare rigid clumps (after bc_create, before the first force evaluation); members are placed
 * from the body pose at once. nb = 0 removes them. */
bc_status bc_set_bodies(bc_system *sys, const bc_bodies *b);
void bc_place_bodies(bc_system *sys);   /* after the caller changed a body pose or velocity */

/* Rebuild neighbour lists and evaluate forces at the current state without advancing the
 * tangential springs (the set-up evaluation before the first step). */
bc_status bc_init_forces(bc_system *sys);

/* Advance nsteps steps. On error the state is that of the failing step; see bc_error_info. */
bc_status bc_advance(bc_system *sys, int64_t nsteps);

void bc_error_info(const bc_system *sys, int64_t *step, int64_t *particle, double *value);
double bc_time(const bc_system *sys);
int64_t bc_step(const bc_system *sys);
int64_t bc_nbuilds(const bc_system *sys);
bc_status bc_set_dt(bc_system *sys, double dt);
void bc_request_build(bc_system *sys);          /* after the caller moved spheres */
/* Most levels of the neighbour grid (neighbor.c): 0 = automatic (up to BC_GRID_MAX_LEVELS,
 * one per factor 2 in 2 r + skin), 1 = one level with the cell of the largest sphere (the grid
 * of before; for comparisons). The pairs listed, hence the results, do not depend on it. */
bc_status bc_set_grid_levels(bc_system *sys, int32_t levels);
int32_t bc_grid_levels(const bc_system *sys);   /* non-empty levels of the last build */
/* The lean paths of the force loop (contact.c: a sphere pair touching since the last step under
 * the linear law without rolling friction), on (1, the default) or off (0: the general law for
 * every contact; for the test that both give bitwise the same results). */
void bc_set_lean(bc_system *sys, int32_t on);
/* The lean law's lanes (contact.c block_pass_lanes_k): mode 0 the widest the processor has (the
 * default: 4 with AVX2, else 2), 1 none (one pair at a time), 2 the x86-64-v2 baseline's 2.
 * Returns the width now in use (1, 2 or 4); every mode gives bitwise the same results. */
int32_t bc_set_simd(bc_system *sys, int32_t mode);
bc_status bc_set_local_damping(bc_system *sys, double alpha);
bc_status bc_set_wall_motion(bc_system *sys, int32_t wall, int32_t motion, const double *mparam);
void bc_wall_offset(const bc_system *sys, int32_t wall, double *off);
/* The motion a wall has now (the scene's, or the last bc_set_wall_motion): for checkpoints */
void bc_get_wall_motion(const bc_system *sys, int32_t wall, int32_t *motion, double *mparam);

/* Contacts now in force: sphere pairs in (i, j) order, then wall contacts by sphere. */
int64_t bc_count_contacts(const bc_system *sys);
void bc_export_contacts(const bc_system *sys, int64_t *ci, int64_t *cj, double *point,
                        double *fn, double *ft);
void bc_wall_forces(const bc_system *sys, double *out);   /* nwalls x 3, force ON the walls */
void bc_energies(const bc_system *sys, double *kinetic, double *elastic);

/* Contact history for checkpoints. Pairs: keys (i<j, sorted), 6 doubles each (tangential
 * spring [m], rolling spring torque [N m]). Wall slots: sphere, wall, feature key, 6 doubles. */
int64_t bc_count_pair_history(const bc_system *sys);
void bc_export_pair_history(const bc_system *sys, int64_t *pi, int64_t *pj, double *h);
int64_t bc_count_wall_history(const bc_system *sys);
void bc_export_wall_history(const bc_system *sys, int64_t *sphere, int32_t *wall,
                            int64_t *key, double *h);
bc_status bc_import_history(bc_system *sys, int64_t np, const int64_t *pi, const int64_t *pj,
                            const double *ph, int64_t nw, const int64_t *sphere,
                            const int32_t *wall, const int64_t *key, const double *wh);

/* Bonds: set once after bc_create (arrays kept by pointer); stresses now (tension-positive
 * sigma, tau [Pa]); break events since the last drain (drain empties the buffer). */
bc_status bc_set_bonds(bc_system *sys, const bc_bonds *b);
void bc_bond_stresses(const bc_system *sys, double *sigma, double *tau);
int64_t bc_bond_event_count(const bc_system *sys);
void bc_bond_events_drain(bc_system *sys, int64_t *step, double *time, int64_t *bond,
                          int8_t *mode, double *pos, double *sigma, double *tau);

#ifdef __cplusplus
}
#endif
#endif
