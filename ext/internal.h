/* internal.h: the state of a bc_system shared by core.c, neighbor.c and contact.c. */
#ifndef BALLAST_INTERNAL_H
#define BALLAST_INTERNAL_H

#include <math.h>

#include "ballast_core.h"

#ifdef _OPENMP
#include <omp.h>
#define NT(sys) ((sys)->p.nthreads > 0 ? (sys)->p.nthreads : omp_get_max_threads())
#else
#define NT(sys) 1
static inline int omp_get_thread_num(void) { return 0; }
static inline int omp_get_num_threads(void) { return 1; }
#endif

/* Per-pair stored data (indexed like the neighbour list). */
#define PH 6   /* history: tangential spring xs[3] [m], rolling spring torque mr[3] [N m]; the
                  stride of the history of checkpoints (sys->hs is the stride in memory: 3 when no
                  pair has rolling friction, since then mr stays zero) */
#define PF 3   /* result: force on i [3], for the contact export (energies are recomputed on
                  demand; the torques of a block-crossing pair are in ptq) */
#define PK 8   /* constants of a pair, set at build: M [kg], Kn [N/m], Cn [N s/m], R* [m], Cs [N s/m],
                  Ks [N/m] (the force per unit history), the slipping element's force factor and
                  the spring's growth factor (Cn, Cs and the factors depend on dt: contact.c
                  linear_dashpots) */

/* Per wall slot stored data. */
#define SH 6   /* history as PH */
#define SF 10  /* normal force on sphere [3], tangential force [3], point [3], energy */

/* The constants a bond's kernel needs besides its strengths: one record per distinct set (a
 * bond kind; most scenes have a few, as many as bonds at worst), so a block of bonds streams 160
 * bytes instead of 448. Derived from bc_bonds.par and the radii, fixed once the system exists. */
typedef struct {
    double KN, KS;          /* force stiffness: kn A, ks A [N/m] (contact bond: kn, ks) */
    double KT, KB;          /* moment stiffness: ks J (twist), kn I (bending) [N m]; 0 contact */
    double iA, RbI, RbJ;    /* 1/A [m^-2], Rb/I, Rb/J [m^-3] (0 for a contact bond) */
    double ri, rj;          /* radii of spheres i and j [m] */
    int32_t cforce;         /* 1 for a contact bond (force only, strengths in N) */
    int32_t mom;            /* 1 if KT or KB is nonzero (the moment is updated) */
} bc_bkind;

/* Per-slot constants of the bonds in slots 4p .. 4p + 3 (lanes 0-3; the bond of each slot is
 * kb), for bonds.c's hot loop, which treats four bonds in the four lanes of a vector: each
 * field of a block is one aligned load. */
typedef struct {
    double st[4], ss[4];    /* tensile and shear strength [Pa] (contact bond: [N]) */
    int32_t i3[4], j3[4];   /* 3 i, 3 j: offsets of the spheres' rows in x, v, w */
    int32_t kd[4];          /* kind of each slot's bond (bc_bkind) */
    int32_t kb[4];          /* bond index of each slot (result slot, flags, events), -1 empty */
    int32_t mixed;          /* 1 if the lanes differ in cforce or mom (never run as one block) */
    int32_t uni;            /* 1 if the four lanes have one kind (its constants broadcast) */
} __attribute__((aligned(32))) bc_bkon;   /* 160 bytes: whole-vector loads stay aligned */

/* Working copy of the state of the bonds in slots 4p .. 4p + 3 (lanes 0-3), four lanes a field
 * as in bc_bkon, so a block of four intact bonds loads and stores whole vectors. It is copied from the
 * caller's bd.state when bc_advance / bc_init_forces start and back when they return
 * (bc__bonds_load / bc__bonds_store); in between only this copy is current for the bonds it
 * holds. It holds only the intact bonds, packed into whole blocks (bonds.c's header). */
typedef struct {
    double F[3][4], M[3][4];   /* force and moment on j [N], [N m] (state 0-2, 3-5) */
    double nr[3][4];           /* reference normal (state 6-8) */
} bc_bblk;

struct bc_system {
    bc_params p;
    bc_spheres s;
    int32_t nwalls;
    bc_wall *walls;
    int64_t ntri;
    double *tri;            /* ntri x 9, initial pose */
    int32_t *tri_wall;
    bc_pair *pp, *pw;
    double *wall_off;       /* nwalls x 3, translation at the current time */
    double *wall_vel;       /* nwalls x 3, velocity at the current half step */
    double *wall_off_build; /* translation when the lists were built */
    int32_t nplanes;
    int32_t *planes;        /* indices of plane walls */
    double time;
    int64_t step;

    /* neighbour lists */
    double *x_build;
    int64_t *nb_start;      /* n+1 */
    int32_t *nb_j;          /* pairs (i, nb_j[k]) for k in [nb_start[i], nb_start[i+1]), j > i */
    int64_t npairs, cap_pairs;
    int hs;                 /* history doubles per pair: 3 (no rolling friction) or PH */
    double *ph;             /* npairs x hs */
    double *pf;             /* npairs x PF: written on the last step of an advance
                               (bc_export_contacts reads it), and every step for the pairs that
                               cross a thread's block (bc__forces reads them) */
    double *pk;             /* npairs x PK, or one record (pks == 0: all spheres alike) */
    int64_t pks;            /* stride of pk: PK or 0 */
    uint8_t *pact;          /* 1 if the pair is in contact; 2 if its contact ended in the last
                               step (pf holds the dashpot completion of contact.c pair_exit) */
    int64_t *inc_start;     /* n+1: for sphere s, the pairs (i, s) with i < s, by increasing i */
    int64_t *inc;           /* npairs: pair indices; NULL until a pass with several threads
                               needs them after a build (neighbor.c bc__reverse_index) */
    double *ptq;            /* npairs x 6, several threads: the torques on i and on j of the
                               pairs that reach a later thread's block (contact.c bc__forces);
                               allocated on first use, only those entries are ever written */
    double *acc;            /* n x 6: the reverse sums of the pairs (i, s), i < s, added as i
                               increases and zeroed once used */
    int acc_dirty;          /* acc may hold sums no pass consumed (an error return) */
    uint64_t *pmask;        /* n: planes within reach at the last build (bit k: k-th plane) */
    int64_t *mc_start;      /* n+1: mesh triangle candidates per sphere */
    int32_t *mc_tri;
    int64_t nmc, cap_mc;
    int64_t steps_since_build, nbuilds;
    int need_build;

    /* grid */
    int64_t *cell_start;    /* the cells of every grid level, level after level (neighbor.c) */
    int64_t *cell_items;
    int64_t ncell_cap;
    int32_t grid_levels;    /* most levels, 0 automatic (bc_set_grid_levels) */
    int32_t nlevels;        /* non-empty levels of the last build */
    int32_t no_lean;        /* bc_set_lean(sys, 0): the general contact law for every pair */
    int32_t simd;           /* bc_set_simd: 0 widest lanes, 1 no lanes, 2 baseline lanes */

    /* wall slots: a pool, sphere i's slots ws_start[i] .. ws_start[i + 1] - 1, as many as it
       can have wall contacts until the next build (at most nslot; neighbor.c
       pool_wall_slots), the used ones a prefix; most spheres of a bed have none */
    int64_t *ws_start;      /* n + 1 */
    int32_t *sw;            /* wall index or -1 */
    int64_t *sk;            /* feature key */
    double *sh;             /* n x nslot x SH */
    double *sf;             /* n x nslot x SF */

    /* history waiting to be merged at the next build (restart) */
    int64_t *old_start;
    int32_t *old_j;
    double *old_h;

    /* bonds (bonds.c): bd.n == 0 in a scene without bonds */
    bc_bonds bd;
    int64_t *binc_start;    /* n+1: bonds of each sphere, by increasing bond index */
    int32_t *binc;          /* 2 nb: 2 bond + side (0: the sphere is the bond's i, 1: its j) */
    bc_bblk *bst;           /* (nb + 3) / 4: working copy of the bond state, four slots a record */
    double *bres;           /* nb x 9 result slots (bonds.c BR), one bond a record for the gather,
                               by bond index */
    bc_bkon *bkon;          /* (nb + 3) / 4: per-slot constants, four slots a record */
    bc_bkind *bkind;        /* the distinct kinds of constants */
    int32_t *bkind_of;      /* nb: kind of each bond */
    int64_t nslot;          /* slots in use, 0 .. nslot - 1: intact or dead (bonds.c) */
    int32_t *bbrk;          /* nb: slots whose bond broke in this step (nbrk entries) */
    int64_t nbrk;
    int64_t ndead;          /* slots whose bond broke in this call, left in place (bonds.c) */
    double *bacc;           /* n x 6: one thread, slots in bond order: each sphere's bond force
                               and torque sum, added by the kernel as it goes (bdirect) */
    int bdirect;            /* this evaluation summed into bacc (else: result slots + gather) */
    int bacc_dirty;         /* bacc may hold sums a pass did not consume (rows are zeroed as
                               the force pass takes them) */
    int bsorted;            /* the slots hold their bonds in increasing bond index */
    int64_t *bpair;         /* nb: neighbour-list pair of a bond that replaces a contact, or -1 */
    uint8_t *pbond;         /* >= npairs: 1 if the pair's contact law is replaced by a bond */
    int64_t pbond_cap, pbond_builds;
    int has_rbond;          /* some bond replaces its pair's contact law (contact, cohesive) */
    double *bev;            /* break events waiting to be drained */
    int64_t nev, cap_ev;
    bc_bodies b;            /* rigid clumps (clumps.c); b.nb == 0 and b.body == NULL without */
    double *bR;             /* clumps.c scratch: nb x 9 R(q), then nmembers x 3 lever arms */

    double ke_prev;
    int64_t err_step, err_particle;
    double err_value;
};

/* bc__forces sums the pairs in one pass (one thread, or too few spheres to share out); the
 * bond kernels' direct sums rely on it */
static inline int bc__one_pass(const bc_system *sys) { return NT(sys) == 1 || sys->s.n < 1024; }

/* The block of spheres [*a, *b) of thread t of nt in the integration loop and the force pass:
 * contiguous, balanced by the work of a sphere, taken as 1 + its listed pairs (the pair loop
 * and the per-sphere work cost about the same per item in S1); the split point of thread t is
 * the first i with i + nb_start[i] >= t (n + npairs) / nt. Any split gives the same results
 * (contact.c bc__forces), so this only balances the load. */
static inline int64_t bc__split(const bc_system *sys, int t, int nt) {
    const int64_t n = sys->s.n;
    if (t <= 0) return 0;
    if (t >= nt) return n;
    if (!sys->nb_start) return (int64_t)((double)n * t / nt);
    const double target = (double)(n + sys->nb_start[n]) * t / nt;
    int64_t lo = 0, hi = n;   /* first i in [0, n] with i + nb_start[i] >= target */
    while (lo < hi) {
        int64_t mid = lo + (hi - lo) / 2;
        if ((double)(mid + sys->nb_start[mid]) >= target) hi = mid; else lo = mid + 1;
    }
    return lo;
}
static inline void bc__block(const bc_system *sys, int t, int nt, int64_t *a, int64_t *b) {
    *a = bc__split(sys, t, nt);
    *b = bc__split(sys, t + 1, nt);
}
#define BC_BONDS_PAR 2048   /* bonds from which the bond loop runs on several threads */

/* neighbor.c */
bc_status bc__build(bc_system *sys);
void bc__wall_pool_adopt(bc_system *sys, int64_t *ws, int32_t *sw, int64_t *sk, double *sh,
                         double *sf);
/* Lay the wall-slot pool out anew (ws_start): each sphere as many slots as its walls within
 * reach at this build (planes of pmask, mesh candidates), at most nslot, at least its used
 * ones, which are carried over in their order. */
bc_status bc__pool_wall_slots(bc_system *sys);
/* The reverse lists inc_start, inc of the current lists (for a pass with several threads). */
bc_status bc__reverse_index(bc_system *sys);

/* contact.c */
/* Forces and torques of the current positions (walls, pairs, bonds), summed per sphere as
 * (m g + f_ext) + own-pair sum + reverse-pair sum, then bonds, then walls; with kick != 0 the
 * closing half kick of the spheres that are not clump members follows in the same pass. With
 * one thread the per-pair results (pf) are stored only when keep_pf != 0. *bad receives the
 * lowest index of a sphere whose state is not finite (INT64_MAX if none). */
bc_status bc__forces(bc_system *sys, int update_history, int kick, int keep_pf, int64_t *bad);
double bc__pair_energy(const bc_system *sys);
void bc__pair_constants(const bc_system *sys, int64_t i, int64_t j, double *out);

/* bonds.c */
bc_status bc__bond_forces(bc_system *sys, int update_history);
void bc__bond_sum(bc_system *sys, int64_t i, double *F, double *T);
double bc__bond_energy(const bc_system *sys);
void bc__bonds_free(bc_system *sys);
void bc__bonds_load(bc_system *sys);         /* bd.state -> working copy (bst) */
void bc__bonds_store(bc_system *sys);        /* working copy -> bd.state */
/* clumps.c */
void bc__bodies_place(bc_system *sys);
double bc__bodies_drift(bc_system *sys);     /* returns the members' max squared displacement */
void bc__bodies_gather(bc_system *sys);
void bc__bodies_gather_kick(bc_system *sys);
double bc__bodies_kinetic(const bc_system *sys);

/* helpers */
static inline double dot3(const double *a, const double *b) {
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}
static inline void cross3(const double *a, const double *b, double *c) {
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}

/* Cundall's non-viscous local damping of one force component against the velocity. */
static inline double bc__damped(double f, double v, double alpha) {
    if (alpha == 0.0 || v == 0.0) return f;
    return f - alpha * fabs(f) * (v > 0.0 ? 1.0 : -1.0);
}

/* Closest point on triangle (a, b, c) to p. Returns the feature: 0 face, 1 edge, 2 vertex. */
int bc__closest_on_triangle(const double *p, const double *a, const double *b, const double *c,
                            double *q);

/* contact.c: the lane width of the lean law's batch (bc_set_simd), 1 = no batch */
int32_t bc__simd_width(const bc_system *sys);

#endif
