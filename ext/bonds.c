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

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "internal.h"

/* result slot: force on j [3], torque on i [3], torque on j [3]; after a break (the bond is no
 * longer gathered) 1 + mode, sigma, tau until push_events has recorded the event */
#define BR 9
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
    if (nb < 0 || nb > INT32_MAX / 2 || n > INT32_MAX) return BC_ERR_ARG;
    for (int64_t k = 0; k < nb; k++) {
        int64_t i = b->ij[2 * k], j = b->ij[2 * k + 1];
        if (i < 0 || j < 0 || i >= n || j >= n || i == j) return BC_ERR_ARG;
        if (b->model[k] != BC_BOND_PARALLEL && b->model[k] != BC_BOND_CONTACT) return BC_ERR_ARG;
    }
    bc__bonds_free(sys);
    if (nb == 0) return BC_OK;
    sys->bd = *b;
    sys->binc_start = calloc((size_t)n + 1, sizeof(int64_t));
    sys->binc = malloc(sizeof(int32_t) * 2 * (size_t)nb);
    sys->bres = calloc((size_t)nb * BR, sizeof(double));
    sys->bpair = malloc(sizeof(int64_t) * (size_t)nb);
    sys->bkon = aligned_alloc(64, 64 * (((size_t)nb + 1) / 2 * sizeof(bc_bkon) / 64 + 1));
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
        sys->binc[fill[b->ij[2 * k]]++] = (int32_t)(2 * k);          /* side 0: sphere i */
        sys->binc[fill[b->ij[2 * k + 1]]++] = (int32_t)(2 * k + 1);  /* side 1: sphere j */
    }
    free(fill);
    memset(sys->bkon, 0, ((size_t)nb + 1) / 2 * sizeof(bc_bkon));
    for (int64_t k = 0; k < nb; k++) {
        const double *p = b->par + BC_BOND_NPAR * k;
        const double Rb = p[0], kn = p[1], ks = p[2], A = p[5], I = p[6], J = p[7];
        bc_bkon *c = sys->bkon + k / 2;
        const int l = (int)(k & 1), cf = b->model[k] == BC_BOND_CONTACT;
        c->i[l] = (int32_t)b->ij[2 * k];
        c->j[l] = (int32_t)b->ij[2 * k + 1];
        c->cforce[l] = cf;
        c->KN[l] = cf ? kn : kn * A;
        c->KS[l] = cf ? ks : ks * A;
        c->KT[l] = cf ? 0.0 : ks * J;
        c->KB[l] = cf ? 0.0 : kn * I;
        c->iA[l] = 1.0 / A;
        c->RbI[l] = cf ? 0.0 : Rb / I;
        c->RbJ[l] = cf ? 0.0 : Rb / J;
        c->st[l] = p[3];
        c->ss[l] = p[4];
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

/* The hot loop works on two bonds at once, one per lane of a 2-wide double vector (SSE2 on
 * x86-64, NEON on aarch64, plain scalar code elsewhere; GCC/Clang vector extensions). Every lane
 * performs exactly the operations, in exactly the order, of the scalar formulas of the file
 * header (no fused multiply-add: the build has -ffp-contract=off), and no operation mixes lanes,
 * so a bond's result does not depend on its partner: 1 vs 2 threads, and bonds breaking around
 * it, stay bitwise identical, and so do the results of the former one-bond-at-a-time loop. The
 * branches of those formulas must go the same way in both lanes (mean spin exactly zero or not,
 * swing a flip or not, parallel or contact bond, series range of sin(h)/h); where they do not,
 * which is rare, each of the two bonds is redone alone with both lanes holding it. */
typedef double v2d __attribute__((vector_size(16)));
typedef int64_t v2m __attribute__((vector_size(16)));   /* comparison masks: 0 or -1 per lane */

#define BC_INLINE static inline __attribute__((always_inline))

BC_INLINE v2d V2(double a) { return (v2d){a, a}; }
BC_INLINE v2d ld2(const double *a, const double *b) {
#if defined(__SSE2__)
    return (v2d)_mm_loadh_pd(_mm_load_sd(a), b);
#else
    return (v2d){*a, *b};
#endif
}
BC_INLINE int vany(v2m m) { return (m[0] | m[1]) != 0; }
BC_INLINE int vall(v2m m) { return (m[0] & m[1]) != 0; }
BC_INLINE v2d vabs(v2d a) { return (v2d)((v2m)a & (v2m){INT64_MAX, INT64_MAX}); }
BC_INLINE v2d vsqrt(v2d a) {
#if defined(__SSE2__)
    return (v2d)_mm_sqrt_pd((__m128d)a);
#else
    return (v2d){sqrt(a[0]), sqrt(a[1])};
#endif
}
/* (a0 b0 + a1 b1) + a2 b2 and the cross product, in the order of dot3 and cross3 */
BC_INLINE v2d vdot(const v2d *a, const v2d *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
BC_INLINE void vcross(const v2d *a, const v2d *b, v2d *c) {
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}
/* v <- v rotated by the unit quaternion (qw, qv), given qv2 = 2 qv: v + (qw t + qv x t), t = qv2 x v */
BC_INLINE void vqrot(v2d qw, const v2d *qv, const v2d *qv2, v2d *v) {
    v2d t[3], u[3];
    vcross(qv2, v, t);
    vcross(qv, t, u);
    for (int d = 0; d < 3; d++) v[d] = v[d] + (qw * t[d] + u[d]);
}

/* nl == 2: bonds k and k + 1 (k even, both intact) in lanes 0 and 1; nl == 1: bond k alone in
 * both lanes. Reads the stored F, M, nref of bd.state, writes them back updated (upd) and the
 * result slot res = force on j [3], torque on i [3], torque on j [3]; a bond that breaks gets
 * F = M = 0, intact 0 and res = (1 + mode, sigma, tau, 0 ...) for push_events. Returns 1, having
 * written nothing, when the two lanes would take different branches (nl == 2 only). */
BC_INLINE int bond_lanes(bc_system *sys, int64_t k, const int nl, const int upd, int64_t *nbreak) {
    const bc_spheres *s = &sys->s;
    const double *x = s->x, *v = s->v, *w = s->w, *rad = s->radius;
    const bc_bkon *c = sys->bkon + k / 2;
    const int l0 = nl == 2 ? 0 : (int)(k & 1), l1 = nl == 2 ? 1 : l0;
#define KON(f) (nl == 2 ? *(const v2d *)c->f : V2(c->f[l0]))
    const int64_t i0 = c->i[l0], j0 = c->j[l0], i1 = c->i[l1], j1 = c->j[l1];
    const int cf = c->cforce[l0];
    if (nl == 2 && cf != c->cforce[1]) return 1;
    double *S0 = sys->bd.state + BC_BOND_NSTATE * k;
    double *S1 = nl == 2 ? S0 + BC_BOND_NSTATE : S0;
    v2d n[3], F[3], M[3];
    for (int q = 0; q < 3; q++)
        n[q] = ld2(x + 3 * j0 + q, x + 3 * j1 + q) - ld2(x + 3 * i0 + q, x + 3 * i1 + q);
    const v2d L = vsqrt(vdot(n, n)), iL = V2(1.0) / L;
    for (int q = 0; q < 3; q++) n[q] = n[q] * iL;
    const v2d ri = ld2(rad + i0, rad + i1), rj = ld2(rad + j0, rad + j1);
    const v2d hdelta = V2(0.5) * (ri + rj - L);
    const v2d ai = ri - hdelta, aj = rj - hdelta;
    for (int q = 0; q < 3; q++) {
        F[q] = ld2(S0 + q, S1 + q);
        M[q] = ld2(S0 + 3 + q, S1 + 3 + q);
    }
    if (upd) {
        const double dt = sys->p.dt, hd = 0.5 * dt;
        v2d wi[3], wj[3], th[3];
        for (int q = 0; q < 3; q++) {
            wi[q] = ld2(w + 3 * i0 + q, w + 3 * i1 + q);
            wj[q] = ld2(w + 3 * j0 + q, w + 3 * j1 + q);
            th[q] = (wi[q] + wj[q]) * V2(hd);
        }
        /* carry F, M with the frame: exact rotation by the mean spin, then the residual swing */
        v2d nr[3];
        for (int q = 0; q < 3; q++) nr[q] = ld2(S0 + 6 + q, S1 + 6 + q);
        const v2d h2 = V2(0.25) * vdot(th, th);    /* (half angle)^2 */
        const v2m spin = h2 > V2(0.0);
        if (nl == 2 && vany(spin) && !vall(spin)) return 1;
        if (spin[0]) {
            v2d sc, qw;                            /* sin(h)/(2h) and cos(h) */
            if (nl == 2 ? !vall(h2 < V2(1e-6)) : !(h2[0] < 1e-6)) {
                if (nl == 2) return 1;
                double h = sqrt(h2[0]);
                sc = V2(0.5 * sin(h) / h);
                qw = V2(cos(h));
            } else {   /* series (truncation below 1e-30 relative) */
                sc = V2(0.5) - h2 * V2(1.0 / 12.0) *
                                   (V2(1.0) - h2 * V2(1.0 / 20.0) * (V2(1.0) - h2 * V2(1.0 / 42.0)));
                qw = V2(1.0) - V2(0.5) * h2 *
                                   (V2(1.0) - h2 * V2(1.0 / 12.0) * (V2(1.0) - h2 * V2(1.0 / 30.0)));
            }
            v2d qv[3], qv2[3];
            for (int q = 0; q < 3; q++) {
                qv[q] = th[q] * sc;
                qv2[q] = V2(2.0) * qv[q];
            }
            vqrot(qw, qv, qv2, F);
            vqrot(qw, qv, qv2, M);
            vqrot(qw, qv, qv2, nr);
        }
        /* minimal rotation taking nref onto n: R v = cs v + kk x v + kk (kk.v)/(1 + cs); a flip
         * within one step (cs <= -1 + 1e-12) is not a physical motion and is not applied */
        v2d kk[3];
        vcross(nr, n, kk);
        const v2d cs = vdot(nr, n);
        const v2m swing = cs > V2(-1.0 + 1e-12);
        if (nl == 2 && !vall(swing) && vany(swing)) return 1;
        const int mom = c->KT[l0] != 0.0 || c->KB[l0] != 0.0;  /* a contact bond keeps M = 0 */
        if (nl == 2 && mom != (c->KT[1] != 0.0 || c->KB[1] != 0.0)) return 1;
        if (swing[0]) {
            const v2d ic = V2(1.0) / (V2(1.0) + cs);
            const v2d sF = vdot(kk, F) * ic, sM = vdot(kk, M) * ic;
            v2d kv[3];
            vcross(kk, F, kv);
            for (int q = 0; q < 3; q++) F[q] = cs * F[q] + kv[q] + sF * kk[q];
            vcross(kk, M, kv);
            for (int q = 0; q < 3; q++) M[q] = cs * M[q] + kv[q] + sM * kk[q];
        }
        /* relative motion of j's contact point with respect to i's, times dt */
        v2d wxn_i[3], wxn_j[3], du[3], dw[3];
        vcross(wi, n, wxn_i);
        vcross(wj, n, wxn_j);
        for (int q = 0; q < 3; q++) {
            du[q] = (ld2(v + 3 * j0 + q, v + 3 * j1 + q) - ld2(v + 3 * i0 + q, v + 3 * i1 + q) -
                     ai * wxn_i[q] - aj * wxn_j[q]) * V2(dt);
            dw[q] = (wj[q] - wi[q]) * V2(dt);
        }
        const v2d un = vdot(du, n);
        const v2d KN = KON(KN), KS = KON(KS);
        for (int q = 0; q < 3; q++) F[q] = F[q] + (-KN * un * n[q] - KS * (du[q] - un * n[q]));
        if (mom) {
            const v2d tn = vdot(dw, n), KT = KON(KT), KB = KON(KB);
            for (int q = 0; q < 3; q++) M[q] = M[q] + (-KT * tn * n[q] - KB * (dw[q] - tn * n[q]));
        }
    }
    const v2d Fn = vdot(F, n), Mn = vdot(M, n);
    v2d Fs[3], Ms[3];
    for (int q = 0; q < 3; q++) { Fs[q] = F[q] - Fn * n[q]; Ms[q] = M[q] - Mn * n[q]; }
    const v2d fs = vsqrt(vdot(Fs, Fs)), ms = vsqrt(vdot(Ms, Ms));
    /* contact bonds have RbI = RbJ = 0 and M = 0: sigma = -Fn/A, tau = fs/A */
    const v2d iA = KON(iA);
    const v2d sigma = -Fn * iA + ms * KON(RbI);
    const v2d tau = fs * iA + vabs(Mn) * KON(RbJ);
    /* strengths: [Pa] parallel, [N] contact (compared with A sigma, A tau) */
    const v2d ts = cf ? -Fn : sigma, ss = cf ? fs : tau;
    const v2d st = KON(st), ssh = KON(ss);
    const v2m brk = (ts >= st) | (ss >= ssh);
#undef KON
    v2d nxF[3], ti[3], tj[3];
    vcross(n, F, nxF);
    for (int q = 0; q < 3; q++) {
        ti[q] = -ai * nxF[q] - M[q];
        tj[q] = -aj * nxF[q] + M[q];
    }
    double *R0 = sys->bres + BR * k, *R1 = nl == 2 ? R0 + BR : R0;
    if (!upd || !vany(brk)) {
        for (int q = 0; q < 3; q++) {
#if defined(__SSE2__)
            if (upd) {
                _mm_storel_pd(S0 + q, (__m128d)F[q]);
                _mm_storel_pd(S0 + 3 + q, (__m128d)M[q]);
                _mm_storel_pd(S0 + 6 + q, (__m128d)n[q]);
            }
            _mm_storel_pd(R0 + q, (__m128d)F[q]);
            _mm_storel_pd(R0 + 3 + q, (__m128d)ti[q]);
            _mm_storel_pd(R0 + 6 + q, (__m128d)tj[q]);
            if (nl == 2) {
                if (upd) {
                    _mm_storeh_pd(S1 + q, (__m128d)F[q]);
                    _mm_storeh_pd(S1 + 3 + q, (__m128d)M[q]);
                    _mm_storeh_pd(S1 + 6 + q, (__m128d)n[q]);
                }
                _mm_storeh_pd(R1 + q, (__m128d)F[q]);
                _mm_storeh_pd(R1 + 3 + q, (__m128d)ti[q]);
                _mm_storeh_pd(R1 + 6 + q, (__m128d)tj[q]);
            }
#else
            if (upd) { S0[q] = F[q][0]; S0[3 + q] = M[q][0]; S0[6 + q] = n[q][0]; }
            R0[q] = F[q][0]; R0[3 + q] = ti[q][0]; R0[6 + q] = tj[q][0];
            if (nl == 2) {
                if (upd) { S1[q] = F[q][1]; S1[3 + q] = M[q][1]; S1[6 + q] = n[q][1]; }
                R1[q] = F[q][1]; R1[3 + q] = ti[q][1]; R1[6 + q] = tj[q][1];
            }
#endif
        }
        return 0;
    }
    for (int l = 0; l < nl; l++) {   /* upd, a break in at least one lane */
        const int64_t kl = k + l;
        double *S = l ? S1 : S0, *res = l ? R1 : R0;
        for (int q = 0; q < 3; q++) S[6 + q] = n[q][l];
        if (brk[l]) {
            const int mode = ts[l] / st[l] >= ss[l] / ssh[l] ? 0 : 1;
            sys->bd.intact[kl] = 0;
            memset(S, 0, sizeof(double) * 6);
            memset(res, 0, sizeof(double) * BR);
            res[0] = 1.0 + mode;
            res[1] = sigma[l];
            res[2] = tau[l];
            if (sys->bpair[kl] >= 0) sys->pbond[sys->bpair[kl]] = 0;   /* the contact law takes over */
            (*nbreak)++;
            continue;
        }
        for (int q = 0; q < 3; q++) {
            S[q] = F[q][l];
            S[3 + q] = M[q][l];
            res[q] = F[q][l];
            res[3 + q] = ti[q][l];
            res[6 + q] = tj[q][l];
        }
    }
    return 0;
}

/* A lone bond (its partner broken, the last of an odd count, or lanes that disagree). */
static __attribute__((noinline)) void bond_one(bc_system *sys, int64_t k, int upd, int64_t *nbreak) {
    if (upd) bond_lanes(sys, k, 1, 1, nbreak);
    else bond_lanes(sys, k, 1, 0, nbreak);
}

/* Pairs [p0, p1): the intact bonds 2p, 2p + 1 together, a lone intact one alone. */
static void bond_range(bc_system *sys, int64_t p0, int64_t p1, int upd, int64_t *nbreak) {
    const uint8_t *intact = sys->bd.intact;
    const int64_t nb = sys->bd.n;
    for (int64_t p = p0; p < p1; p++) {
        const int64_t k = 2 * p;
        const int a0 = intact[k], a1 = k + 1 < nb && intact[k + 1];
        if (a0 && a1) {
            if (upd ? bond_lanes(sys, k, 2, 1, nbreak) : bond_lanes(sys, k, 2, 0, nbreak)) {
                bond_one(sys, k, upd, nbreak);
                bond_one(sys, k + 1, upd, nbreak);
            }
        } else if (a0) {
            bond_one(sys, k, upd, nbreak);
        } else if (a1) {
            bond_one(sys, k + 1, upd, nbreak);
        }
    }
}

static bc_status push_events(bc_system *sys) {
    const bc_bonds *b = &sys->bd;
    for (int64_t k = 0; k < b->n; k++) {
        double *res = sys->bres + BR * k;
        if (b->intact[k] || res[0] == 0.0) continue;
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
        e[3] = res[0] - 1.0;
        for (int q = 0; q < 3; q++) e[4 + q] = sys->s.x[3 * i + q] + g.ai * g.n[q];
        e[7] = res[1];
        e[8] = res[2];
        res[0] = res[1] = res[2] = 0.0;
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
    const int64_t np = (nb + 1) / 2;
#pragma omp parallel for schedule(static) reduction(+ : nbreak) num_threads(NT(sys)) if(nb >= 2048)
    for (int64_t b = 0; b < (np + 63) / 64; b++)
        bond_range(sys, 64 * b, 64 * b + 64 < np ? 64 * b + 64 : np, upd, &nbreak);
    if (nbreak) return push_events(sys);
    return BC_OK;
}

/* Sum of the bond forces and torques on sphere i, in increasing bond index. The side of the
 * incidence picks the sign of the force (F - r == F + (-1) r exactly) and the torque's place in
 * the slot, without a branch. */
void bc__bond_gather(const bc_system *sys, int64_t i, double *F, double *T) {
    static const double sgn[2] = {-1.0, 1.0};
    const uint8_t *intact = sys->bd.intact;
    const int32_t *inc = sys->binc;
    double f0 = F[0], f1 = F[1], f2 = F[2], t0 = T[0], t1 = T[1], t2 = T[2];
    for (int64_t e = sys->binc_start[i]; e < sys->binc_start[i + 1]; e++) {
        const int32_t code = inc[e], k = code >> 1, side = code & 1;
        if (!intact[k]) continue;
        const double *r = sys->bres + BR * (int64_t)k, sg = sgn[side], *tq = r + 3 + 3 * side;
        f0 += sg * r[0]; f1 += sg * r[1]; f2 += sg * r[2];
        t0 += tq[0]; t1 += tq[1]; t2 += tq[2];
    }
    F[0] = f0; F[1] = f1; F[2] = f2;
    T[0] = t0; T[1] = t1; T[2] = t2;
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
