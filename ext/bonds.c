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
    free(sys->pbond); free(sys->bev); free(sys->bkon);
    sys->bkon = NULL;
    sys->binc_start = NULL; sys->binc = NULL; sys->bres = NULL; sys->bpair = NULL;
    sys->pbond = NULL; sys->bev = NULL;
    sys->bd.n = 0;
}

bc_status bc_set_bonds(bc_system *sys, const bc_bonds *b) {
    const int64_t n = sys->s.n, nb = b->n;
    if (nb < 0 || n > INT32_MAX) return BC_ERR_ARG;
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
    sys->bkon = malloc(sizeof(bc_bkon) * (size_t)nb);
    if (!sys->binc_start || !sys->binc || !sys->bres || !sys->bpair || !sys->bkon) {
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
    for (int64_t k = 0; k < nb; k++) {
        const double *p = b->par + BC_BOND_NPAR * k;
        const double Rb = p[0], kn = p[1], ks = p[2], A = p[5], I = p[6], J = p[7];
        bc_bkon *c = sys->bkon + k;
        c->i = b->ij[2 * k];
        c->j = b->ij[2 * k + 1];
        c->cforce = b->model[k] == BC_BOND_CONTACT;
        c->KN = c->cforce ? kn : kn * A;
        c->KS = c->cforce ? ks : ks * A;
        c->KT = c->cforce ? 0.0 : ks * J;
        c->KB = c->cforce ? 0.0 : kn * I;
        c->iA = 1.0 / A;
        c->RbI = c->cforce ? 0.0 : Rb / I;
        c->RbJ = c->cforce ? 0.0 : Rb / J;
        c->st = p[3];
        c->ss = p[4];
    }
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

/* v <- rotation by the unit quaternion (qw, qv), given qv2 = 2 qv (t = 2 qv x v exactly) */
static inline void qrot(double qw, const double *qv, const double *qv2, double *v) {
    double t[3], u[3];
    cross3(qv2, v, t);
    cross3(qv, t, u);
    for (int d = 0; d < 3; d++) v[d] += qw * t[d] + u[d];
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

/* The hot loop: one bond's update. Per-bond constants come precomputed from bkon (one 80-byte
 * record instead of ij, model and par); 1/L, 1/(1 + c) of the swing and the series of the mean
 * spin's quaternion are each evaluated once; the break test compares stresses with strengths
 * directly (sigma >= st instead of sigma/st >= 1), the ratios are formed only on a break. */
static void one_bond(bc_system *sys, int64_t k, int upd, int64_t *nbreak) {
    const bc_bonds *b = &sys->bd;
    double *res = sys->bres + BR * k;
    if (!b->intact[k]) return;
    const bc_bkon *c = sys->bkon + k;
    const int64_t i = c->i, j = c->j;
    const bc_spheres *s = &sys->s;
    double *F = b->state + BC_BOND_NSTATE * k, *M = F + 3, *nref = F + 6;
    const double *xi = s->x + 3 * i, *xj = s->x + 3 * j;
    double n[3] = {xj[0] - xi[0], xj[1] - xi[1], xj[2] - xi[2]};
    const double L = sqrt(dot3(n, n)), iL = 1.0 / L;
    for (int q = 0; q < 3; q++) n[q] *= iL;
    const double ri = s->radius[i], rj = s->radius[j];
    const double hdelta = 0.5 * (ri + rj - L);
    const double ai = ri - hdelta, aj = rj - hdelta;
    if (upd) {
        const double dt = sys->p.dt;
        const double *wi = s->w + 3 * i, *wj = s->w + 3 * j;
        /* carry F, M with the frame: exact rotation by the mean spin, then the residual swing */
        const double hd = 0.5 * dt;
        double th[3] = {(wi[0] + wj[0]) * hd, (wi[1] + wj[1]) * hd, (wi[2] + wj[2]) * hd};
        double h2 = 0.25 * dot3(th, th);    /* (half angle)^2 */
        if (h2 > 0.0) {
            double sc, qw;                  /* sin(h)/(2h) and cos(h) */
            if (h2 < 1e-6) {
                sc = 0.5 - h2 * (1.0 / 12.0) *
                               (1.0 - h2 * (1.0 / 20.0) * (1.0 - h2 * (1.0 / 42.0)));
                qw = 1.0 - 0.5 * h2 * (1.0 - h2 * (1.0 / 12.0) * (1.0 - h2 * (1.0 / 30.0)));
            } else {
                double h = sqrt(h2);
                sc = 0.5 * sin(h) / h;
                qw = cos(h);
            }
            double qv[3] = {th[0] * sc, th[1] * sc, th[2] * sc};
            double qv2[3] = {2.0 * qv[0], 2.0 * qv[1], 2.0 * qv[2]};
            qrot(qw, qv, qv2, F);
            qrot(qw, qv, qv2, M);
            qrot(qw, qv, qv2, nref);
        }
        /* minimal rotation taking nref onto n: R v = cs v + kk x v + kk (kk.v)/(1 + cs) */
        double kk[3];
        cross3(nref, n, kk);
        const double cs = dot3(nref, n);
        if (cs > -1.0 + 1e-12) {   /* else a flip within one step: not a physical motion */
            const double ic = 1.0 / (1.0 + cs);
            double kv[3], sF = dot3(kk, F) * ic, sM = dot3(kk, M) * ic;
            cross3(kk, F, kv);
            for (int q = 0; q < 3; q++) F[q] = cs * F[q] + kv[q] + sF * kk[q];
            cross3(kk, M, kv);
            for (int q = 0; q < 3; q++) M[q] = cs * M[q] + kv[q] + sM * kk[q];
        }
        for (int q = 0; q < 3; q++) nref[q] = n[q];
        /* relative motion of j's contact point with respect to i's, times dt */
        double wxn_i[3], wxn_j[3];
        cross3(wi, n, wxn_i);
        cross3(wj, n, wxn_j);
        double du[3], dw[3];
        for (int q = 0; q < 3; q++) {
            du[q] = (s->v[3 * j + q] - s->v[3 * i + q] - ai * wxn_i[q] - aj * wxn_j[q]) * dt;
            dw[q] = (wj[q] - wi[q]) * dt;
        }
        const double un = dot3(du, n), tn = dot3(dw, n);
        const double KN = c->KN, KS = c->KS;
        for (int q = 0; q < 3; q++) F[q] += -KN * un * n[q] - KS * (du[q] - un * n[q]);
        if (c->KT != 0.0 || c->KB != 0.0) {
            const double KT = c->KT, KB = c->KB;
            for (int q = 0; q < 3; q++) M[q] += -KT * tn * n[q] - KB * (dw[q] - tn * n[q]);
        }
    }
    const double Fn = dot3(F, n), Mn = dot3(M, n);
    double Fs[3], Ms[3];
    for (int q = 0; q < 3; q++) { Fs[q] = F[q] - Fn * n[q]; Ms[q] = M[q] - Mn * n[q]; }
    const double fs = sqrt(dot3(Fs, Fs)), ms = sqrt(dot3(Ms, Ms));
    /* contact bonds have RbI = RbJ = 0 and M = 0: sigma = -Fn/A, tau = fs/A */
    const double sigma = -Fn * c->iA + ms * c->RbI;
    const double tau = fs * c->iA + fabs(Mn) * c->RbJ;
    /* strengths: [Pa] parallel, [N] contact (compared with A sigma, A tau) */
    const double ts = c->cforce ? -Fn : sigma, ss = c->cforce ? fs : tau;
    if (upd && (ts >= c->st || ss >= c->ss)) {
        const int mode = ts / c->st >= ss / c->ss ? 0 : 1;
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
        res[3 + q] = -ai * nxF[q] - M[q];
        res[6 + q] = -aj * nxF[q] + M[q];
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
