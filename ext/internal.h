/* internal.h: the state of a bc_system shared by core.c, neighbor.c and contact.c. */
#ifndef BALLAST_INTERNAL_H
#define BALLAST_INTERNAL_H

#include "ballast_core.h"

#ifdef _OPENMP
#include <omp.h>
#define NT(sys) ((sys)->p.nthreads > 0 ? (sys)->p.nthreads : omp_get_max_threads())
#else
#define NT(sys) 1
#endif

/* Per-pair stored data (indexed like the neighbour list). */
#define PH 6   /* history: tangential spring xs[3] [m], rolling spring torque mr[3] [N m] */
#define PF 7   /* result: force on i [3], torque on j [3], elastic energy */
#define PK 4   /* constants of a pair, set at build: M [kg], Kn [N/m], Cn [N s/m], R* [m] */

/* Per wall slot stored data. */
#define SH 6   /* history as PH */
#define SF 10  /* normal force on sphere [3], tangential force [3], point [3], energy */

/* Constants of one bond, derived from bc_bonds.par at bc_set_bonds (bonds.c's hot loop). */
typedef struct {
    int32_t i, j, cforce;   /* spheres; 1 for a contact bond (force only, strengths in N) */
    double KN, KS;          /* force stiffness: kn A, ks A [N/m] (contact bond: kn, ks) */
    double KT, KB;          /* moment stiffness: ks J (twist), kn I (bending) [N m]; 0 contact */
    double iA, RbI, RbJ;    /* 1/A [m^-2], Rb/I, Rb/J [m^-3] (0 for a contact bond) */
    double st, ss;          /* tensile and shear strength [Pa] (contact bond: [N]) */
} bc_bkon;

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
    double *ph;             /* npairs x PH */
    double *pf;             /* npairs x PF */
    double *pk;             /* npairs x PK */
    uint8_t *pact;          /* 1 if the pair is in contact */
    int64_t *inc_start;     /* n+1: for sphere s, the pairs (i, s) with i < s, by increasing i */
    int64_t *inc;           /* npairs: pair indices */
    double *acc;            /* n x 6: force and torque of each sphere's own pairs (s, j > s) */
    uint64_t *pmask;        /* n: planes within reach at the last build (bit k: k-th plane) */
    int64_t *mc_start;      /* n+1: mesh triangle candidates per sphere */
    int32_t *mc_tri;
    int64_t nmc, cap_mc;
    int64_t steps_since_build, nbuilds;
    int need_build;

    /* grid */
    int64_t *cell_start;
    int64_t *cell_items;
    int64_t ncell_cap;

    /* wall slots: n x nslot */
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
    int64_t *binc;          /* 2 nb: 2 bond + side (0: the sphere is the bond's i, 1: its j) */
    double *bres;           /* nb x 12 result slots */
    bc_bkon *bkon;          /* nb: per-bond constants */
    int64_t *bpair;         /* nb: neighbour-list pair of an intact contact bond, or -1 */
    uint8_t *pbond;         /* >= npairs: 1 if the pair's contact law is replaced by a bond */
    int64_t pbond_cap, pbond_builds;
    int has_cbond;
    double *bev;            /* break events waiting to be drained */
    int64_t nev, cap_ev;
    bc_bodies b;            /* rigid clumps (clumps.c); b.nb == 0 and b.body == NULL without */
    double *bR;             /* clumps.c scratch: nb x 9 R(q), then nmembers x 3 lever arms */

    double ke_prev;
    int64_t err_step, err_particle;
    double err_value;
};

/* neighbor.c */
bc_status bc__build(bc_system *sys);

/* contact.c */
bc_status bc__forces(bc_system *sys, int update_history);
void bc__pair_constants(const bc_system *sys, int64_t i, int64_t j, double *out);

/* bonds.c */
bc_status bc__bond_forces(bc_system *sys, int update_history);
void bc__bond_gather(const bc_system *sys, int64_t i, double *F, double *T);
double bc__bond_energy(const bc_system *sys);
void bc__bonds_free(bc_system *sys);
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

/* Closest point on triangle (a, b, c) to p. Returns the feature: 0 face, 1 edge, 2 vertex. */
int bc__closest_on_triangle(const double *p, const double *a, const double *b, const double *c,
                            double *q);

#endif
