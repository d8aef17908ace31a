/* bonds.c: parallel bonds (Potyondy & Cundall 2004) and contact bonds, their breakage and the
 * event buffer. A scene without bonds never enters this file (sys->bd.n == 0).
 *
 * Conventions. For bond b between spheres i and j (as given, any order), n is the unit vector
 * from i's centre to j's, delta = Ri + Rj - L (negative for a gap), the bond centre is the
 * contact point xc = xi + (Ri - delta/2) n. The stored force F and moment M (global vectors,
 * caller-owned state) are those the bond exerts ON SPHERE j; sphere i receives -F and -M plus
 * the lever-arm torques. So Fn = F.n is POSITIVE IN COMPRESSION (the 2004 paper's sign), and
 *   sigma = -Fn/A + |Ms| Rb/I,   tau = |Fs|/A + |Mn| Rb/J   (tension-positive sigma).
 * Incremental update with the half-step velocities (those the dashpots see), vji the velocity of
 * j's contact point relative to i's, wji = wj - wi:
 *   F += -kn A (vji.n) dt n - ks A vji_t dt,   M += -ks J (wji.n) dt n - kn I wji_t dt.
 * Before the increment the stored F and M are carried with the contact frame: first rotated by
 * the exact rotation exp(wbar dt) of the mean spin wbar = (wi + wj)/2, then by the minimal
 * rotation that takes the rotated reference normal onto the current n. A rigidly moving pair
 * thus keeps its bond force and moment (objectivity, PB-6), and F.n stays the normal part.
 * Contact bonds: force only (M stays 0), kn, ks in N/m, strengths as forces: break when the
 * tensile force -Fn >= tensile strength or |Fs| >= shear strength.
 * A broken bond's force and moment are zero from the step it breaks on; the event is recorded
 * (step, time, bond, mode, centre, sigma, tau) in bond order after the parallel loop.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "internal.h"

#define BR 12  /* result slot: force on j [3], torque on i [3], torque on j [3], broke, sigma, tau */
#define EVW 9  /* event row: step, time, bond, mode, x, y, z, sigma, tau (as doubles) */

void bc__bonds_free(bc_system *sys) {
    free(sys->binc_start); free(sys->binc); free(sys->bres); free(sys->bpair);
    free(sys->pbond); free(sys->bev);
    sys->binc_start = NULL; sys->binc = NULL; sys->bres = NULL; sys->bpair = NULL;
    sys->pbond = NULL; sys->bev = NULL;
    sys->bd.n = 0;
}

bc_status bc_set_bonds(bc_system *sys, const bc_bonds *b) {
    const int64_t n = sys->s.n, nb = b->n;
    if (nb < 0) return BC_ERR_ARG;
    for (int64_t k = 0; k < nb; k++) {
        int64_t i = b->ij[2 * k], j = b->ij[2 * k + 1];
        if (i < 0 || j < 0 || i >= n || j >= n || i == j) return BC_ERR_ARG;
        if (b->model[k] != BC_BOND_PARALLEL && b->model[k] != BC_BOND_CONTACT) return BC_ERR_ARG;
    }
    bc__bonds_free(sys);
    if (nb == 0) return BC_OK;
    sys->bd = *b;
    sys->binc_start = calloc((size_t)n + 1, sizeof(int64_t));
    sys->binc = malloc(sizeof(int64_t) * 2 * (size_t)nb);
    sys->bres = calloc((size_t)nb * BR, sizeof(double));
    sys->bpair = malloc(sizeof(int64_t) * (size_t)nb);
    if (!sys->binc_start || !sys->binc || !sys->bres || !sys->bpair) {
        bc__bonds_free(sys);
        return BC_ERR_NOMEM;
    }
    /* per-sphere incidence in increasing bond index: the fixed summation order */
    for (int64_t k = 0; k < nb; k++) {
        sys->binc_start[b->ij[2 * k] + 1]++;
        sys->binc_start[b->ij[2 * k + 1] + 1]++;
    }
    for (int64_t i = 0; i < n; i++) sys->binc_start[i + 1] += sys->binc_start[i];
    int64_t *fill = malloc(sizeof(int64_t) * ((size_t)n + 1));
    if (!fill) { bc__bonds_free(sys); return BC_ERR_NOMEM; }
    memcpy(fill, sys->binc_start, sizeof(int64_t) * (size_t)n);
    for (int64_t k = 0; k < nb; k++) {
        sys->binc[fill[b->ij[2 * k]]++] = 2 * k;          /* side 0: sphere i */
        sys->binc[fill[b->ij[2 * k + 1]]++] = 2 * k + 1;  /* side 1: sphere j */
    }
    free(fill);
    sys->has_cbond = 0;
    for (int64_t k = 0; k < nb; k++) {
        sys->bpair[k] = -1;
        if (b->model[k] == BC_BOND_CONTACT) sys->has_cbond = 1;
    }
    sys->pbond_builds = -1;
    return BC_OK;
}

/* Contact bonds replace the ordinary contact of their pair while intact: flag those pairs of the
 * neighbour list (re-done after every rebuild, which renumbers the pairs). */
static bc_status map_contact_bonds(bc_system *sys) {
    if (sys->pbond_cap < sys->npairs || !sys->pbond) {
        free(sys->pbond);
        sys->pbond_cap = sys->npairs + sys->npairs / 4 + 64;
        sys->pbond = malloc((size_t)sys->pbond_cap);
        if (!sys->pbond) return BC_ERR_NOMEM;
    }
    memset(sys->pbond, 0, (size_t)sys->pbond_cap);
    const bc_bonds *b = &sys->bd;
    for (int64_t k = 0; k < b->n; k++) {
        sys->bpair[k] = -1;
        if (b->model[k] != BC_BOND_CONTACT || !b->intact[k] || !sys->nb_start) continue;
        int64_t i = b->ij[2 * k], j = b->ij[2 * k + 1];
        if (i > j) { int64_t t = i; i = j; j = t; }
        int64_t lo = sys->nb_start[i], hi = sys->nb_start[i + 1];
        while (lo < hi) {   /* the list of i is sorted by j */
            int64_t mid = lo + (hi - lo) / 2;
            if (sys->nb_j[mid] < j) lo = mid + 1; else hi = mid;
        }
        if (lo < sys->nb_start[i + 1] && sys->nb_j[lo] == j) {
            sys->bpair[k] = lo;
            sys->pbond[lo] = 1;
        }
    }
    sys->pbond_builds = sys->nbuilds;
    return BC_OK;
}

/* v <- rotation by the unit quaternion (qw, qv) */
static inline void qrot(double qw, const double *qv, double *v) {
    double t[3], u[3];
    cross3(qv, v, t);
    for (int d = 0; d < 3; d++) t[d] *= 2.0;
    cross3(qv, t, u);
    for (int d = 0; d < 3; d++) v[d] += qw * t[d] + u[d];
}

/* v <- minimal rotation taking unit m onto unit n: R v = c v + k x v + k (k.v)/(1 + c),
 * k = m x n, c = m.n (no trigonometry). */
static inline void swing(const double *m, const double *n, double *v) {
    double k[3], kv[3];
    cross3(m, n, k);
    double c = dot3(m, n);
    if (c <= -1.0 + 1e-12) return;   /* a flip within one step: not a physical motion */
    cross3(k, v, kv);
    double s = dot3(k, v) / (1.0 + c);
    for (int d = 0; d < 3; d++) v[d] = c * v[d] + kv[d] + s * k[d];
}

typedef struct {
    double n[3], ai, aj;
} bgeom;

static inline void bond_geometry(const bc_system *sys, int64_t i, int64_t j, bgeom *g) {
    const double *x = sys->s.x;
    double d[3] = {x[3 * j] - x[3 * i], x[3 * j + 1] - x[3 * i + 1], x[3 * j + 2] - x[3 * i + 2]};
    double L = sqrt(dot3(d, d));
    for (int q = 0; q < 3; q++) g->n[q] = d[q] / L;
    double delta = sys->s.radius[i] + sys->s.radius[j] - L;
    g->ai = sys->s.radius[i] - 0.5 * delta;
    g->aj = sys->s.radius[j] - 0.5 * delta;
}

static void one_bond(bc_system *sys, int64_t k, int upd, int64_t *nbreak) {
    const bc_bonds *b = &sys->bd;
    double *res = sys->bres + BR * k;
    if (!b->intact[k]) return;
    const int64_t i = b->ij[2 * k], j = b->ij[2 * k + 1];
    const bc_spheres *s = &sys->s;
    const double *p = b->par + BC_BOND_NPAR * k;
    const double A = p[5], I = p[6], J = p[7], Rb = p[0], kn = p[1], ks = p[2];
    double *F = b->state + BC_BOND_NSTATE * k, *M = F + 3, *nref = F + 6;
    const int contact = b->model[k] == BC_BOND_CONTACT;
    bgeom g;
    bond_geometry(sys, i, j, &g);
    const double *n = g.n;
    double Fn, Fs[3], Mn, Ms[3];
    if (upd) {
        const double dt = sys->p.dt;
        const double *wi = s->w + 3 * i, *wj = s->w + 3 * j;
        /* carry F, M with the frame: exact rotation by the mean spin, then the residual swing */
        double th[3] = {0.5 * (wi[0] + wj[0]) * dt, 0.5 * (wi[1] + wj[1]) * dt,
                        0.5 * (wi[2] + wj[2]) * dt};
        double h2 = 0.25 * dot3(th, th);    /* (half angle)^2 */
        if (h2 > 0.0) {
            double sc, qw;                  /* sin(h)/(2h) and cos(h) */
            if (h2 < 1e-6) {
                sc = 0.5 * (1.0 - h2 / 6.0 * (1.0 - h2 / 20.0 * (1.0 - h2 / 42.0)));
                qw = 1.0 - 0.5 * h2 * (1.0 - h2 / 12.0 * (1.0 - h2 / 30.0));
            } else {
                double h = sqrt(h2);
                sc = 0.5 * sin(h) / h;
                qw = cos(h);
            }
            double qv[3] = {th[0] * sc, th[1] * sc, th[2] * sc};
            qrot(qw, qv, F);
            qrot(qw, qv, M);
            qrot(qw, qv, nref);
        }
        swing(nref, n, F);
        swing(nref, n, M);
        for (int q = 0; q < 3; q++) nref[q] = n[q];
        /* relative motion of j's contact point with respect to i's */
        double wxn_i[3], wxn_j[3];
        cross3(wi, n, wxn_i);
        cross3(wj, n, wxn_j);
        double vji[3], wji[3];
        for (int q = 0; q < 3; q++) {
            vji[q] = s->v[3 * j + q] - s->v[3 * i + q] - g.ai * wxn_i[q] - g.aj * wxn_j[q];
            wji[q] = wj[q] - wi[q];
        }
        double un = dot3(vji, n) * dt, tn = dot3(wji, n) * dt;
        double KN = contact ? kn : kn * A, KS = contact ? ks : ks * A;
        for (int q = 0; q < 3; q++) {
            F[q] += -KN * un * n[q] - KS * (vji[q] * dt - un * n[q]);
            if (!contact) M[q] += -ks * J * tn * n[q] - kn * I * (wji[q] * dt - tn * n[q]);
        }
    }
    Fn = dot3(F, n);
    Mn = dot3(M, n);
    for (int q = 0; q < 3; q++) { Fs[q] = F[q] - Fn * n[q]; Ms[q] = M[q] - Mn * n[q]; }
    double fs = sqrt(dot3(Fs, Fs)), ms = sqrt(dot3(Ms, Ms));
    double sigma, tau;
    int mode = -1;
    if (contact) {
        sigma = -Fn / A;
        tau = fs / A;
        if (upd) {
            double rt = -Fn / p[3], rs = fs / p[4];
            if (rt >= 1.0 || rs >= 1.0) mode = rt >= rs ? 0 : 1;
        }
    } else {
        sigma = -Fn / A + ms * Rb / I;
        tau = fs / A + fabs(Mn) * Rb / J;
        if (upd) {
            double rt = sigma / p[3], rs = tau / p[4];
            if (rt >= 1.0 || rs >= 1.0) mode = rt >= rs ? 0 : 1;
        }
    }
    if (mode >= 0) {
        b->intact[k] = 0;
        memset(F, 0, sizeof(double) * 6);
        memset(res, 0, sizeof(double) * 9);
        res[9] = 1.0 + mode;
        res[10] = sigma;
        res[11] = tau;
        if (sys->bpair[k] >= 0) sys->pbond[sys->bpair[k]] = 0;   /* the contact law takes over */
        (*nbreak)++;
        return;
    }
    double nxF[3];
    cross3(n, F, nxF);
    for (int q = 0; q < 3; q++) {
        res[q] = F[q];
        res[3 + q] = -g.ai * nxF[q] - M[q];
        res[6 + q] = -g.aj * nxF[q] + M[q];
    }
}

static bc_status push_events(bc_system *sys) {
    const bc_bonds *b = &sys->bd;
    for (int64_t k = 0; k < b->n; k++) {
        double *res = sys->bres + BR * k;
        if (res[9] == 0.0) continue;
        if (sys->nev == sys->cap_ev) {
            int64_t cap = sys->cap_ev ? 2 * sys->cap_ev : 64;
            double *e = realloc(sys->bev, sizeof(double) * EVW * (size_t)cap);
            if (!e) return BC_ERR_NOMEM;
            sys->bev = e;
            sys->cap_ev = cap;
        }
        const int64_t i = b->ij[2 * k], j = b->ij[2 * k + 1];
        bgeom g;
        bond_geometry(sys, i, j, &g);
        double *e = sys->bev + EVW * sys->nev++;
        e[0] = (double)sys->step;
        e[1] = sys->time;
        e[2] = (double)k;
        e[3] = res[9] - 1.0;
        for (int q = 0; q < 3; q++) e[4 + q] = sys->s.x[3 * i + q] + g.ai * g.n[q];
        e[7] = res[10];
        e[8] = res[11];
        res[9] = 0.0;
    }
    return BC_OK;
}

bc_status bc__bond_forces(bc_system *sys, int upd) {
    if (sys->has_cbond && sys->pbond_builds != sys->nbuilds) {
        bc_status st = map_contact_bonds(sys);
        if (st != BC_OK) return st;
    }
    const int64_t nb = sys->bd.n;
    int64_t nbreak = 0;
#pragma omp parallel for schedule(static) reduction(+ : nbreak) num_threads(NT(sys)) if(nb >= 2048)
    for (int64_t k = 0; k < nb; k++) one_bond(sys, k, upd, &nbreak);
    if (nbreak) return push_events(sys);
    return BC_OK;
}

void bc__bond_gather(const bc_system *sys, int64_t i, double *F, double *T) {
    const uint8_t *intact = sys->bd.intact;
    for (int64_t e = sys->binc_start[i]; e < sys->binc_start[i + 1]; e++) {
        const int64_t k = sys->binc[e] >> 1;
        if (!intact[k]) continue;
        const double *r = sys->bres + BR * k;
        if (sys->binc[e] & 1) {
            for (int q = 0; q < 3; q++) { F[q] += r[q]; T[q] += r[6 + q]; }
        } else {
            for (int q = 0; q < 3; q++) { F[q] -= r[q]; T[q] += r[3 + q]; }
        }
    }
}

double bc__bond_energy(const bc_system *sys) {
    const bc_bonds *b = &sys->bd;
    double e = 0.0;
    for (int64_t k = 0; k < b->n; k++) {
        if (!b->intact[k]) continue;
        const double *p = b->par + BC_BOND_NPAR * k;
        const double *F = b->state + BC_BOND_NSTATE * k, *M = F + 3;
        bgeom g;
        bond_geometry(sys, b->ij[2 * k], b->ij[2 * k + 1], &g);
        double Fn = dot3(F, g.n), Mn = dot3(M, g.n);
        double fs2 = dot3(F, F) - Fn * Fn, ms2 = dot3(M, M) - Mn * Mn;
        if (b->model[k] == BC_BOND_CONTACT) {
            e += 0.5 * Fn * Fn / p[1] + 0.5 * fs2 / p[2];
        } else {
            e += 0.5 * Fn * Fn / (p[1] * p[5]) + 0.5 * fs2 / (p[2] * p[5]) +
                 0.5 * Mn * Mn / (p[2] * p[7]) + 0.5 * ms2 / (p[1] * p[6]);
        }
    }
    return e;
}

void bc_bond_stresses(const bc_system *sys, double *sigma, double *tau) {
    const bc_bonds *b = &sys->bd;
    for (int64_t k = 0; k < b->n; k++) {
        const double *p = b->par + BC_BOND_NPAR * k;
        const double *F = b->state + BC_BOND_NSTATE * k, *M = F + 3;
        bgeom g;
        bond_geometry(sys, b->ij[2 * k], b->ij[2 * k + 1], &g);
        double Fn = dot3(F, g.n), Mn = dot3(M, g.n);
        double fs = sqrt(fmax(dot3(F, F) - Fn * Fn, 0.0)), ms = sqrt(fmax(dot3(M, M) - Mn * Mn, 0.0));
        if (b->model[k] == BC_BOND_CONTACT) {
            sigma[k] = -Fn / p[5];
            tau[k] = fs / p[5];
        } else {
            sigma[k] = -Fn / p[5] + ms * p[0] / p[6];
            tau[k] = fs / p[5] + fabs(Mn) * p[0] / p[7];
        }
    }
}

int64_t bc_bond_event_count(const bc_system *sys) { return sys->nev; }

void bc_bond_events_drain(bc_system *sys, int64_t *step, double *time, int64_t *bond,
                          int8_t *mode, double *pos, double *sigma, double *tau) {
    for (int64_t c = 0; c < sys->nev; c++) {
        const double *e = sys->bev + EVW * c;
        step[c] = (int64_t)e[0];
        time[c] = e[1];
        bond[c] = (int64_t)e[2];
        mode[c] = (int8_t)e[3];
        for (int q = 0; q < 3; q++) pos[3 * c + q] = e[4 + q];
        sigma[c] = e[7];
        tau[c] = e[8];
    }
    sys->nev = 0;
}
