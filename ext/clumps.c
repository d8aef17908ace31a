/* clumps.c: rigid bodies made of overlapping member spheres ("inlaid" clumps).
 *
 * Member spheres stay in the sphere arrays, so every contact routine is unchanged; a sphere's
 * body index says which clump it belongs to (-1: a free sphere). Pairs of one body are left out
 * of the neighbour lists. Each step:
 *   1. half kick of the body: V += dt/2 F/m, L_b += dt/2 T_b (body-frame angular momentum);
 *   2. free rotation for dt by the symmetric splitting of Dullweber, Leimkuhler & McLachlan
 *      (J. Chem. Phys. 107:5840, 1997): exact rotations about the principal axes
 *      x(dt/2) y(dt/2) z(dt) y(dt/2) x(dt/2); drift X += dt V; members placed from the pose;
 *   3. forces on the spheres (contact.c), then summed per body in member order (fixed order,
 *      so bitwise the same for any thread count): F = m g + Fext + sum (f_i - m g),
 *      T = Text + R Tbody + sum (t_i + (x_i - X) x (f_i - m g));
 *   4. half kick as in 1; member velocities from the body.
 * The scheme is second order, time-reversible and symplectic: in torque-free motion each
 * sub-rotation is an exact flow that keeps the spatial angular momentum (to round-off) and the
 * energy oscillates within O(dt^2) without drift. For a body of isotropic inertia it reduces to
 * w += dt/2 T/I per half kick, as for a sphere.
 * Body state: X [m], V [m/s], q (w, x, y, z; body principal frame to global), w [rad/s] in the
 * global frame. Members carry the body mass as their mass (the contact's effective mass is that
 * of the whole clump, see docs/clumps.md) and gravity is applied once at the centroid.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "internal.h"

static inline void quat_to_mat(const double *q, double *R) {
    const double w = q[0], x = q[1], y = q[2], z = q[3];
    R[0] = 1.0 - 2.0 * (y * y + z * z); R[1] = 2.0 * (x * y - w * z); R[2] = 2.0 * (x * z + w * y);
    R[3] = 2.0 * (x * y + w * z); R[4] = 1.0 - 2.0 * (x * x + z * z); R[5] = 2.0 * (y * z - w * x);
    R[6] = 2.0 * (x * z - w * y); R[7] = 2.0 * (y * z + w * x); R[8] = 1.0 - 2.0 * (x * x + y * y);
}

static inline void mat_vec(const double *R, const double *a, double *b) {
    for (int r = 0; r < 3; r++) b[r] = R[3 * r] * a[0] + R[3 * r + 1] * a[1] + R[3 * r + 2] * a[2];
}

static inline void mat_t_vec(const double *R, const double *a, double *b) {
    for (int c = 0; c < 3; c++) b[c] = R[c] * a[0] + R[3 + c] * a[1] + R[6 + c] * a[2];
}

/* Exact rotation of the body about its principal axis k by the angle w_b[k] h: the body-frame
 * angular momentum turns the other way, the quaternion is right-multiplied. */
static inline __attribute__((always_inline)) void rotate_axis(const int k, double h,
                                                               const double *iI, double *L,
                                                               double *q) {
    const int a = (k + 1) % 3, b = (k + 2) % 3;
    /* half-angle sine and cosine; below |phi/2| = 2e-3 (every DEM step: w dt ~ 1e-3 or
     * less) their Taylor series to the 7th/8th order term is exact to round-off (truncation
     * below 1e-22 relative), which spares the sincos call */
    const double x = 0.5 * h * L[k] * iI[k], x2 = x * x;
    if (x == 0.0) return;
    double sh, ch;
    if (fabs(x) < 2e-3) {
        sh = x * (1.0 - x2 * (1.0 / 6.0) * (1.0 - x2 * (1.0 / 20.0) * (1.0 - x2 * (1.0 / 42.0))));
        ch = 1.0 - x2 * 0.5 * (1.0 - x2 * (1.0 / 12.0) * (1.0 - x2 * (1.0 / 30.0)));
    } else {
        sh = sin(x);
        ch = cos(x);
    }
    const double c = 1.0 - 2.0 * sh * sh, s = 2.0 * sh * ch;   /* cos phi, sin phi */
    const double la = L[a], lb = L[b];
    L[a] = c * la + s * lb;
    L[b] = -s * la + c * lb;
    /* q <- q (ch, sh e_k): with (i, j) = (a, b) cyclic after k */
    const double qw = q[0], qk = q[1 + k], qa = q[1 + a], qb = q[1 + b];
    q[0] = qw * ch - qk * sh;
    q[1 + k] = qk * ch + qw * sh;
    q[1 + a] = qa * ch + qb * sh;
    q[1 + b] = qb * ch - qa * sh;
}

/* Half kick of body k's angular velocity; on return Lb holds the body-frame momentum. */
static inline void kick_rot(const bc_bodies *B, int64_t k, double hdt, double alpha, const double *R,
                     double *Lb) {
    const double *w = B->w + 3 * k, *t = B->t + 3 * k;
    const double *I = B->inertia + 3 * k;
    const double w0 = w[0], w1 = w[1], w2 = w[2];
    double T0 = t[0], T1 = t[1], T2 = t[2];
    if (alpha != 0.0) {
        T0 = bc__damped(T0, w0, alpha);
        T1 = bc__damped(T1, w1, alpha);
        T2 = bc__damped(T2, w2, alpha);
    }
    /* R^T T and R^T w, as mat_t_vec */
    const double Tb0 = R[0] * T0 + R[3] * T1 + R[6] * T2, Tb1 = R[1] * T0 + R[4] * T1 + R[7] * T2,
                 Tb2 = R[2] * T0 + R[5] * T1 + R[8] * T2;
    const double wb0 = R[0] * w0 + R[3] * w1 + R[6] * w2, wb1 = R[1] * w0 + R[4] * w1 + R[7] * w2,
                 wb2 = R[2] * w0 + R[5] * w1 + R[8] * w2;
    Lb[0] = I[0] * wb0 + hdt * Tb0;
    Lb[1] = I[1] * wb1 + hdt * Tb1;
    Lb[2] = I[2] * wb2 + hdt * Tb2;
}

/* Half kick of body k's velocity (Cundall damping as for spheres). */
static inline void kick_trans(const bc_bodies *B, int64_t k, double hdt, double alpha) {
    double *v = B->v + 3 * k;
    const double *f = B->f + 3 * k;
    const double im = B->inv_mass[k];
    for (int a = 0; a < 3; a++) {
        const double fa = alpha != 0.0 ? bc__damped(f[a], v[a], alpha) : f[a];
        v[a] += hdt * fa * im;
    }
}

/* Per-body scratch owned by the system (one block, sys->bR): rotation matrices R(q) (nb x 9),
 * then the members' global lever arms R(q) local (nmembers x 3). 1/I is not kept: the caller
 * owns the moments and may change them between steps (tests/test_clumps.py does). */
static inline double *rmat(const bc_system *sys, int64_t k) { return sys->bR + 9 * k; }
/* The lever arms are kept while q is unchanged, so the closing velocity update reuses the
 * drift's product instead of recomputing it (bitwise the same numbers). */
static inline double *levers(const bc_system *sys) { return sys->bR + 9 * sys->b.nb; }

/* Members of body k from its new pose: positions, velocities, spins, and the largest squared
 * travel since the last neighbour build. Restrict-qualified locals let the compiler keep the
 * body state in registers across the member stores (the arrays never overlap). */
static inline void place_pose(bc_system *sys, int64_t k, const double *R, double *maxd2) {
    const bc_bodies *B = &sys->b;
    double *restrict sx = sys->s.x, *restrict sv = sys->s.v, *restrict sw = sys->s.w;
    double *restrict lev = levers(sys);
    const double *restrict xb = sys->x_build;
    const double *restrict loc = B->local;
    const int32_t *restrict mem = B->members;
    const double X0 = B->x[3 * k], X1 = B->x[3 * k + 1], X2 = B->x[3 * k + 2];
    const double V0 = B->v[3 * k], V1 = B->v[3 * k + 1], V2 = B->v[3 * k + 2];
    const double W0 = B->w[3 * k], W1 = B->w[3 * k + 1], W2 = B->w[3 * k + 2];
    const double R0 = R[0], R1 = R[1], R2 = R[2], R3 = R[3], R4 = R[4], R5 = R[5], R6 = R[6],
                 R7 = R[7], R8 = R[8];
    double md2 = *maxd2;
    for (int64_t m = B->mstart[k], e = B->mstart[k + 1]; m < e; m++) {
        const int64_t i = mem[m];
        const double *a = loc + 3 * m;
        const double r0 = R0 * a[0] + R1 * a[1] + R2 * a[2];
        const double r1 = R3 * a[0] + R4 * a[1] + R5 * a[2];
        const double r2 = R6 * a[0] + R7 * a[1] + R8 * a[2];
        double *restrict rc = lev + 3 * m;
        rc[0] = r0; rc[1] = r1; rc[2] = r2;
        const double x0 = X0 + r0, x1 = X1 + r1, x2 = X2 + r2;
        sx[3 * i] = x0; sx[3 * i + 1] = x1; sx[3 * i + 2] = x2;
        const double d0 = x0 - xb[3 * i], d1 = x1 - xb[3 * i + 1], d2 = x2 - xb[3 * i + 2];
        const double dd = d0 * d0 + d1 * d1 + d2 * d2;
        sv[3 * i] = V0 + (W1 * r2 - W2 * r1);
        sv[3 * i + 1] = V1 + (W2 * r0 - W0 * r2);
        sv[3 * i + 2] = V2 + (W0 * r1 - W1 * r0);
        sw[3 * i] = W0; sw[3 * i + 1] = W1; sw[3 * i + 2] = W2;
        if (dd > md2) md2 = dd;
    }
    *maxd2 = md2;
}

/* Member velocities and spins of body k from its velocity, pose unchanged since place_pose. */
static inline void place_velocity(bc_system *sys, int64_t k) {
    const bc_bodies *B = &sys->b;
    double *restrict sv = sys->s.v, *restrict sw = sys->s.w;
    const double *restrict lev = levers(sys);
    const int32_t *restrict mem = B->members;
    const double V0 = B->v[3 * k], V1 = B->v[3 * k + 1], V2 = B->v[3 * k + 2];
    const double W0 = B->w[3 * k], W1 = B->w[3 * k + 1], W2 = B->w[3 * k + 2];
    for (int64_t m = B->mstart[k], e = B->mstart[k + 1]; m < e; m++) {
        const int64_t i = mem[m];
        const double *restrict rc = lev + 3 * m;
        const double r0 = rc[0], r1 = rc[1], r2 = rc[2];
        sv[3 * i] = V0 + (W1 * r2 - W2 * r1);
        sv[3 * i + 1] = V1 + (W2 * r0 - W0 * r2);
        sv[3 * i + 2] = V2 + (W0 * r1 - W1 * r0);
        sw[3 * i] = W0; sw[3 * i + 1] = W1; sw[3 * i + 2] = W2;
    }
}

bc_status bc_set_bodies(bc_system *sys, const bc_bodies *b) {
    const int64_t n = sys->s.n;
    if (b->nb < 0) return BC_ERR_ARG;
    free(sys->bR);
    sys->bR = NULL;
    if (b->nb == 0) { memset(&sys->b, 0, sizeof sys->b); return BC_OK; }
    if (b->mstart[0] != 0) return BC_ERR_ARG;
    for (int64_t k = 0; k < b->nb; k++) {
        if (b->mstart[k + 1] <= b->mstart[k]) return BC_ERR_ARG;
        for (int64_t m = b->mstart[k]; m < b->mstart[k + 1]; m++) {
            int32_t i = b->members[m];
            if (i < 0 || i >= n || b->body[i] != k) return BC_ERR_ARG;
            if (m > b->mstart[k] && i <= b->members[m - 1]) return BC_ERR_ARG;
        }
        if (!(b->mass[k] > 0.0)) return BC_ERR_ARG;
    }
    sys->bR = malloc(sizeof(double) * (9 * (size_t)b->nb + 3 * (size_t)b->mstart[b->nb]));
    if (!sys->bR) return BC_ERR_NOMEM;
    sys->b = *b;
    sys->need_build = 1;
    bc__bodies_place(sys);
    return BC_OK;
}

void bc_place_bodies(bc_system *sys) { bc__bodies_place(sys); }

/* Members from the body pose; also refreshes the stored rotation matrices R(q), which the
 * step functions reuse while q is unchanged (kicks and the force sum do not change q). */
void bc__bodies_place(bc_system *sys) {
    const bc_bodies *B = &sys->b;
    double dummy = 0.0;
    for (int64_t k = 0; k < B->nb; k++) {
        double *R = rmat(sys, k);
        quat_to_mat(B->q + 4 * k, R);
        place_pose(sys, k, R, &dummy);
    }
}

/* Opening half kick, free rotation and drift of one free body (members not placed). */
static inline void drift_one(bc_system *sys, int64_t k, double dt, double alpha) {
    const bc_bodies *B = &sys->b;
    const double hdt = 0.5 * dt;
    double *R = rmat(sys, k);
    const double *I = B->inertia + 3 * k;
    const double iI[3] = {1.0 / I[0], 1.0 / I[1], 1.0 / I[2]};
    /* the quaternion in a local copy, so the five sub-rotations stay in registers */
    double *qk = B->q + 4 * k;
    double q[4] = {qk[0], qk[1], qk[2], qk[3]};
    double L[3];
    kick_rot(B, k, hdt, alpha, R, L);
    rotate_axis(0, hdt, iI, L, q);
    rotate_axis(1, hdt, iI, L, q);
    rotate_axis(2, dt, iI, L, q);
    rotate_axis(1, hdt, iI, L, q);
    rotate_axis(0, hdt, iI, L, q);
    double nq = 1.0 / sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    for (int a = 0; a < 4; a++) q[a] *= nq;
    for (int a = 0; a < 4; a++) qk[a] = q[a];
    quat_to_mat(q, R);
    double wb[3] = {L[0] * iI[0], L[1] * iI[1], L[2] * iI[2]};
    mat_vec(R, wb, B->w + 3 * k);
    kick_trans(B, k, hdt, alpha);
    for (int a = 0; a < 3; a++) B->x[3 * k + a] += dt * B->v[3 * k + a];
}

/* Closing half kick of one free body (after gather_one). */
static inline void kick_one(bc_system *sys, int64_t k, double hdt, double alpha) {
    const bc_bodies *B = &sys->b;
    const double *R = rmat(sys, k);
    const double *I = B->inertia + 3 * k;
    double L[3];
    kick_rot(B, k, hdt, alpha, R, L);
    double wb[3] = {L[0] / I[0], L[1] / I[1], L[2] / I[2]};
    mat_vec(R, wb, B->w + 3 * k);
    kick_trans(B, k, hdt, alpha);
}

#if defined(__SSE2__)
/* Two bodies at once, one per SSE2 lane. Every lane operation is the IEEE operation of the
 * scalar code above in the same order (no fused multiply-add: -ffp-contract=off, and the
 * intrinsics are single operations), so a body gets bitwise the numbers drift_one/kick_one
 * would give it, whichever partner it has: results do not depend on the pairing, hence not
 * on the thread count. Pairing halves the arithmetic instructions and, more important, runs
 * two independent chains through the five sub-rotations, whose latency bounds one body. */
#include <emmintrin.h>
/* setup.py's x86-64 baseline has no AVX; where the CPU has it, the pair kernels below run a
 * VEX-encoded copy (three-operand forms: far fewer register copies and spills), chosen once
 * when the module loads (GCC ifunc). AVX without FMA: the same IEEE operations in the same
 * order, so bitwise the same results as the baseline copy. */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__ELF__) && \
    !defined(__AVX__)
#define PAIR_KERNEL __attribute__((target_clones("avx", "default")))
#else
#define PAIR_KERNEL
#endif
typedef __m128d v2d;
#define VADD _mm_add_pd
#define VSUB _mm_sub_pd
#define VMUL _mm_mul_pd
#define VSET _mm_set1_pd
static inline v2d ld2(const double *a, const double *b) {
    return _mm_loadh_pd(_mm_load_sd(a), b);
}
static inline void st2(double *a, double *b, v2d v) { _mm_storel_pd(a, v); _mm_storeh_pd(b, v); }
static inline void load3(const double *a, v2d *out) {   /* rows a[0..2] and a[3..5] */
    for (int c = 0; c < 3; c++) out[c] = ld2(a + c, a + 3 + c);
}
static inline v2d vsel(v2d mask, v2d a, v2d b) {   /* mask ? a : b, lane by lane */
    return _mm_or_pd(_mm_and_pd(mask, a), _mm_andnot_pd(mask, b));
}
static inline v2d vneg(v2d a) { return _mm_xor_pd(a, VSET(-0.0)); }

/* bc__damped() of both lanes (alpha != 0) */
static inline v2d damped2(v2d f, v2d v, v2d alpha) {
    const v2d zero = _mm_setzero_pd();
    const v2d sgn = vsel(_mm_cmpgt_pd(v, zero), VSET(1.0), VSET(-1.0));
    const v2d d = VSUB(f, VMUL(VMUL(alpha, _mm_andnot_pd(VSET(-0.0), f)), sgn));
    return vsel(_mm_cmpeq_pd(v, zero), f, d);
}

/* rotate_axis for two bodies; L[3], q[4] hold (body a, body b) lanes. */
static inline __attribute__((always_inline)) void rotate_axis2(const int k, double h,
                                                                const v2d *iI, v2d *L, v2d *q) {
    const int a = (k + 1) % 3, b = (k + 2) % 3;
    const v2d x = VMUL(VMUL(VSET(0.5 * h), L[k]), iI[k]);
    /* a lane outside the Taylor range (or NaN): both lanes by the scalar code */
    if (_mm_movemask_pd(_mm_cmpnlt_pd(_mm_andnot_pd(VSET(-0.0), x), VSET(2e-3)))) {
        double La[3], Lb[3], qa[4], qb[4], iIa[3], iIb[3];
        for (int c = 0; c < 3; c++) { _mm_storel_pd(La + c, L[c]); _mm_storeh_pd(Lb + c, L[c]); }
        for (int c = 0; c < 3; c++) { _mm_storel_pd(iIa + c, iI[c]); _mm_storeh_pd(iIb + c, iI[c]); }
        for (int c = 0; c < 4; c++) { _mm_storel_pd(qa + c, q[c]); _mm_storeh_pd(qb + c, q[c]); }
        rotate_axis(k, h, iIa, La, qa);
        rotate_axis(k, h, iIb, Lb, qb);
        for (int c = 0; c < 3; c++) L[c] = ld2(La + c, Lb + c);
        for (int c = 0; c < 4; c++) q[c] = ld2(qa + c, qb + c);
        return;
    }
    const v2d one = VSET(1.0), x2 = VMUL(x, x);
    const v2d sh = VMUL(x, VSUB(one, VMUL(VMUL(x2, VSET(1.0 / 6.0)),
                                          VSUB(one, VMUL(VMUL(x2, VSET(1.0 / 20.0)),
                                                         VSUB(one, VMUL(x2, VSET(1.0 / 42.0))))))));
    const v2d ch = VSUB(one, VMUL(VMUL(x2, VSET(0.5)),
                                  VSUB(one, VMUL(VMUL(x2, VSET(1.0 / 12.0)),
                                                 VSUB(one, VMUL(x2, VSET(1.0 / 30.0)))))));
    const v2d sh2 = VMUL(VSET(2.0), sh);
    const v2d c = VSUB(one, VMUL(sh2, sh)), s = VMUL(sh2, ch);
    const v2d la = L[a], lb = L[b];
    const v2d qw = q[0], qk = q[1 + k], qa = q[1 + a], qb = q[1 + b];
    v2d nla = VADD(VMUL(c, la), VMUL(s, lb));
    v2d nlb = VADD(VMUL(vneg(s), la), VMUL(c, lb));
    v2d nqw = VSUB(VMUL(qw, ch), VMUL(qk, sh));
    v2d nqk = VADD(VMUL(qk, ch), VMUL(qw, sh));
    v2d nqa = VADD(VMUL(qa, ch), VMUL(qb, sh));
    v2d nqb = VSUB(VMUL(qb, ch), VMUL(qa, sh));
    /* x == 0: the scalar code returns before touching L and q (keeps -0.0 and non-finite
     * partners as they are) */
    const v2d z = _mm_cmpeq_pd(x, _mm_setzero_pd());
    if (_mm_movemask_pd(z)) {
        nla = vsel(z, la, nla); nlb = vsel(z, lb, nlb);
        nqw = vsel(z, qw, nqw); nqk = vsel(z, qk, nqk);
        nqa = vsel(z, qa, nqa); nqb = vsel(z, qb, nqb);
    }
    L[a] = nla; L[b] = nlb;
    q[0] = nqw; q[1 + k] = nqk; q[1 + a] = nqa; q[1 + b] = nqb;
}

/* kick_rot of bodies k and k+1: Lb[3] lanes, and the lanes of the rows of R */
static inline void kick_rot2(const bc_system *sys, int64_t k, double hdt, double alpha,
                             const v2d *R, v2d *Lb) {
    const bc_bodies *B = &sys->b;
    const double *w0 = B->w + 3 * k, *t0 = B->t + 3 * k, *I0 = B->inertia + 3 * k;
    v2d w[3], T[3], I[3];
    for (int c = 0; c < 3; c++) {
        w[c] = ld2(w0 + c, w0 + 3 + c);
        T[c] = ld2(t0 + c, t0 + 3 + c);
        I[c] = ld2(I0 + c, I0 + 3 + c);
    }
    if (alpha != 0.0) {
        const v2d al = VSET(alpha);
        for (int c = 0; c < 3; c++) T[c] = damped2(T[c], w[c], al);
    }
    const v2d h = VSET(hdt);
    for (int c = 0; c < 3; c++) {
        const v2d Tb = VADD(VADD(VMUL(R[c], T[0]), VMUL(R[3 + c], T[1])), VMUL(R[6 + c], T[2]));
        const v2d wb = VADD(VADD(VMUL(R[c], w[0]), VMUL(R[3 + c], w[1])), VMUL(R[6 + c], w[2]));
        Lb[c] = VADD(VMUL(I[c], wb), VMUL(h, Tb));
    }
}

/* kick_trans of bodies k and k+1 */
static inline void kick_trans2(const bc_system *sys, int64_t k, double hdt, double alpha) {
    const bc_bodies *B = &sys->b;
    double *v0 = B->v + 3 * k;
    const double *f0 = B->f + 3 * k;
    const v2d im = ld2(B->inv_mass + k, B->inv_mass + k + 1), h = VSET(hdt);
    for (int c = 0; c < 3; c++) {
        const v2d v = ld2(v0 + c, v0 + 3 + c);
        v2d f = ld2(f0 + c, f0 + 3 + c);
        if (alpha != 0.0) f = damped2(f, v, VSET(alpha));
        st2(v0 + c, v0 + 3 + c, VADD(v, VMUL(VMUL(h, f), im)));
    }
}

static inline void load_rmat2(const bc_system *sys, int64_t k, v2d *R) {
    const double *Ra = rmat(sys, k);
    for (int c = 0; c < 9; c++) R[c] = ld2(Ra + c, Ra + 9 + c);
}

/* w = R (L / I or L * iI) of bodies k and k+1 */
static inline void set_w2(const bc_system *sys, int64_t k, const v2d *R, const v2d *wb) {
    double *w0 = sys->b.w + 3 * k;
    for (int r = 0; r < 3; r++)
        st2(w0 + r, w0 + 3 + r,
            VADD(VADD(VMUL(R[3 * r], wb[0]), VMUL(R[3 * r + 1], wb[1])), VMUL(R[3 * r + 2], wb[2])));
}

/* drift_one of the free bodies k and k+1 */
PAIR_KERNEL static void drift_pair(bc_system *sys, int64_t k, double dt, double alpha) {
    const bc_bodies *B = &sys->b;
    const double hdt = 0.5 * dt;
    v2d R[9], L[3], q[4], iI[3];
    load_rmat2(sys, k, R);
    double *qk = B->q + 4 * k;
    for (int c = 0; c < 4; c++) q[c] = ld2(qk + c, qk + 4 + c);
    load3(B->inertia + 3 * k, iI);
    for (int c = 0; c < 3; c++) iI[c] = _mm_div_pd(VSET(1.0), iI[c]);
    kick_rot2(sys, k, hdt, alpha, R, L);
    rotate_axis2(0, hdt, iI, L, q);
    rotate_axis2(1, hdt, iI, L, q);
    rotate_axis2(2, dt, iI, L, q);
    rotate_axis2(1, hdt, iI, L, q);
    rotate_axis2(0, hdt, iI, L, q);
    const v2d n2 = VADD(VADD(VADD(VMUL(q[0], q[0]), VMUL(q[1], q[1])), VMUL(q[2], q[2])),
                        VMUL(q[3], q[3]));
    const v2d nq = _mm_div_pd(VSET(1.0), _mm_sqrt_pd(n2));
    for (int c = 0; c < 4; c++) {
        q[c] = VMUL(q[c], nq);
        st2(qk + c, qk + 4 + c, q[c]);
    }
    /* quat_to_mat */
    const v2d one = VSET(1.0), two = VSET(2.0);
    const v2d w = q[0], x = q[1], y = q[2], z = q[3];
    R[0] = VSUB(one, VMUL(two, VADD(VMUL(y, y), VMUL(z, z))));
    R[1] = VMUL(two, VSUB(VMUL(x, y), VMUL(w, z)));
    R[2] = VMUL(two, VADD(VMUL(x, z), VMUL(w, y)));
    R[3] = VMUL(two, VADD(VMUL(x, y), VMUL(w, z)));
    R[4] = VSUB(one, VMUL(two, VADD(VMUL(x, x), VMUL(z, z))));
    R[5] = VMUL(two, VSUB(VMUL(y, z), VMUL(w, x)));
    R[6] = VMUL(two, VSUB(VMUL(x, z), VMUL(w, y)));
    R[7] = VMUL(two, VADD(VMUL(y, z), VMUL(w, x)));
    R[8] = VSUB(one, VMUL(two, VADD(VMUL(x, x), VMUL(y, y))));
    double *Ra = rmat(sys, k);
    for (int c = 0; c < 9; c++) st2(Ra + c, Ra + 9 + c, R[c]);
    const v2d wb[3] = {VMUL(L[0], iI[0]), VMUL(L[1], iI[1]), VMUL(L[2], iI[2])};
    set_w2(sys, k, R, wb);
    kick_trans2(sys, k, hdt, alpha);
    double *x0 = B->x + 3 * k;
    const double *v0 = B->v + 3 * k;
    const v2d d = VSET(dt);
    for (int c = 0; c < 3; c++)
        st2(x0 + c, x0 + 3 + c, VADD(ld2(x0 + c, x0 + 3 + c), VMUL(d, ld2(v0 + c, v0 + 3 + c))));
}

/* kick_one of the free bodies k and k+1 */
PAIR_KERNEL static void kick_pair(bc_system *sys, int64_t k, double hdt, double alpha) {
    const double *I0 = sys->b.inertia + 3 * k;
    v2d R[9], L[3], wb[3];
    load_rmat2(sys, k, R);
    kick_rot2(sys, k, hdt, alpha, R, L);
    for (int c = 0; c < 3; c++) wb[c] = _mm_div_pd(L[c], ld2(I0 + c, I0 + 3 + c));
    set_w2(sys, k, R, wb);
    kick_trans2(sys, k, hdt, alpha);
}

/* The member loops of bodies k and k+1 side by side (member j of each), used when the two have
 * the same member count; the same per-lane arithmetic as place_pose, gather_one and
 * place_velocity, and lane by lane the same running max, so again bitwise their results. */
static inline int same_count(const bc_bodies *B, int64_t k) {
    return B->mstart[k + 1] - B->mstart[k] == B->mstart[k + 2] - B->mstart[k + 1];
}

/* The unit [k, e) is a pair of bodies whose member loops can run side by side. */
static inline int pair_same(const bc_bodies *B, int64_t k, int64_t e) {
    return e == k + 2 && same_count(B, k);
}

/* The unit [k, e) is a pair of free bodies (both integrated in the lanes). */
static inline int pair_free(const bc_bodies *B, int64_t k, int64_t e) {
    return e == k + 2 && B->inv_mass[k] != 0.0 && B->inv_mass[k + 1] != 0.0;
}


PAIR_KERNEL static void place_pose2(bc_system *sys, int64_t k, double *maxd2) {
    const bc_bodies *B = &sys->b;
    double *restrict sx = sys->s.x, *restrict sv = sys->s.v, *restrict sw = sys->s.w;
    double *restrict lev = levers(sys);
    const double *restrict xb = sys->x_build;
    const double *restrict loc = B->local;
    const int32_t *restrict mem = B->members;
    v2d R[9], X[3], V[3], W[3];
    load_rmat2(sys, k, R);
    load3(B->x + 3 * k, X);
    load3(B->v + 3 * k, V);
    load3(B->w + 3 * k, W);
    v2d md2 = VSET(*maxd2);
    const int64_t ma = B->mstart[k], mb = B->mstart[k + 1], n = mb - ma;
    for (int64_t j = 0; j < n; j++) {
        const int64_t ia = 3 * (int64_t)mem[ma + j], ib = 3 * (int64_t)mem[mb + j];
        const int64_t pa = 3 * (ma + j), pb = 3 * (mb + j);
        const v2d a0 = ld2(loc + pa, loc + pb), a1 = ld2(loc + pa + 1, loc + pb + 1),
                  a2 = ld2(loc + pa + 2, loc + pb + 2);
        v2d r[3];
        for (int c = 0; c < 3; c++)
            r[c] = VADD(VADD(VMUL(R[3 * c], a0), VMUL(R[3 * c + 1], a1)), VMUL(R[3 * c + 2], a2));
        v2d dd = _mm_setzero_pd();
        for (int c = 0; c < 3; c++) {
            st2(lev + pa + c, lev + pb + c, r[c]);
            const v2d x = VADD(X[c], r[c]);
            st2(sx + ia + c, sx + ib + c, x);
            const v2d d = VSUB(x, ld2(xb + ia + c, xb + ib + c));
            dd = c == 0 ? VMUL(d, d) : VADD(dd, VMUL(d, d));
        }
        st2(sv + ia, sv + ib, VADD(V[0], VSUB(VMUL(W[1], r[2]), VMUL(W[2], r[1]))));
        st2(sv + ia + 1, sv + ib + 1, VADD(V[1], VSUB(VMUL(W[2], r[0]), VMUL(W[0], r[2]))));
        st2(sv + ia + 2, sv + ib + 2, VADD(V[2], VSUB(VMUL(W[0], r[1]), VMUL(W[1], r[0]))));
        for (int c = 0; c < 3; c++) st2(sw + ia + c, sw + ib + c, W[c]);
        md2 = _mm_max_pd(dd, md2);   /* dd > md2 ? dd : md2, as place_pose */
    }
    double m0, m1;
    _mm_storel_pd(&m0, md2);
    _mm_storeh_pd(&m1, md2);
    *maxd2 = m1 > m0 ? m1 : m0;
}

PAIR_KERNEL static void gather_pair(bc_system *sys, int64_t k) {
    const bc_bodies *B = &sys->b;
    const double *restrict sf = sys->s.f, *restrict st = sys->s.t, *restrict sx = sys->s.x;
    const double *restrict sm = sys->s.mass;
    const int32_t *restrict mem = B->members;
    const v2d g[3] = {VSET(sys->p.gravity[0]), VSET(sys->p.gravity[1]), VSET(sys->p.gravity[2])};
    v2d R[9], X[3], tbody[3], F[3], T[3];
    load_rmat2(sys, k, R);
    load3(B->x + 3 * k, X);
    load3(B->tbody + 3 * k, tbody);
    load3(B->fext + 3 * k, F);
    load3(B->text + 3 * k, T);
    for (int r = 0; r < 3; r++)
        T[r] = VADD(T[r], VADD(VADD(VMUL(R[3 * r], tbody[0]), VMUL(R[3 * r + 1], tbody[1])),
                               VMUL(R[3 * r + 2], tbody[2])));
    const int64_t ma = B->mstart[k], mb = B->mstart[k + 1], n = mb - ma;
    for (int64_t j = 0; j < n; j++) {
        const int64_t i0 = mem[ma + j], i1 = mem[mb + j], ia = 3 * i0, ib = 3 * i1;
        const v2d mi = ld2(sm + i0, sm + i1);
        v2d f[3], r[3];
        for (int c = 0; c < 3; c++) {
            f[c] = VSUB(ld2(sf + ia + c, sf + ib + c), VMUL(mi, g[c]));
            r[c] = VSUB(ld2(sx + ia + c, sx + ib + c), X[c]);
            F[c] = VADD(F[c], f[c]);
        }
        T[0] = VADD(T[0], VADD(ld2(st + ia, st + ib), VSUB(VMUL(r[1], f[2]), VMUL(r[2], f[1]))));
        T[1] = VADD(T[1], VADD(ld2(st + ia + 1, st + ib + 1),
                               VSUB(VMUL(r[2], f[0]), VMUL(r[0], f[2]))));
        T[2] = VADD(T[2], VADD(ld2(st + ia + 2, st + ib + 2),
                               VSUB(VMUL(r[0], f[1]), VMUL(r[1], f[0]))));
    }
    const v2d mbody = ld2(B->mass + k, B->mass + k + 1);
    double *fo = B->f + 3 * k, *to = B->t + 3 * k;
    for (int c = 0; c < 3; c++) {
        st2(fo + c, fo + 3 + c, VADD(F[c], VMUL(mbody, g[c])));
        st2(to + c, to + 3 + c, T[c]);
    }
}

PAIR_KERNEL static void place_velocity2(bc_system *sys, int64_t k) {
    const bc_bodies *B = &sys->b;
    double *restrict sv = sys->s.v, *restrict sw = sys->s.w;
    const double *restrict lev = levers(sys);
    const int32_t *restrict mem = B->members;
    v2d V[3], W[3];
    load3(B->v + 3 * k, V);
    load3(B->w + 3 * k, W);
    const int64_t ma = B->mstart[k], mb = B->mstart[k + 1], n = mb - ma;
    for (int64_t j = 0; j < n; j++) {
        const int64_t ia = 3 * (int64_t)mem[ma + j], ib = 3 * (int64_t)mem[mb + j];
        const int64_t pa = 3 * (ma + j), pb = 3 * (mb + j);
        v2d r[3];
        for (int c = 0; c < 3; c++) r[c] = ld2(lev + pa + c, lev + pb + c);
        st2(sv + ia, sv + ib, VADD(V[0], VSUB(VMUL(W[1], r[2]), VMUL(W[2], r[1]))));
        st2(sv + ia + 1, sv + ib + 1, VADD(V[1], VSUB(VMUL(W[2], r[0]), VMUL(W[0], r[2]))));
        st2(sv + ia + 2, sv + ib + 2, VADD(V[2], VSUB(VMUL(W[0], r[1]), VMUL(W[1], r[0]))));
        for (int c = 0; c < 3; c++) st2(sw + ia + c, sw + ib + c, W[c]);
    }
}
#define BC_PAIRS 1
#else
#define BC_PAIRS 0
#endif

double bc__bodies_drift(bc_system *sys) {
    const bc_bodies *B = &sys->b;
    const int64_t nb = B->nb, np = BC_PAIRS ? (nb + 1) / 2 : nb;
    const double dt = sys->p.dt, alpha = sys->p.local_damping;
    double maxd2 = 0.0;
    /* unit p: bodies 2p, 2p+1 with pairs, body p without */
#pragma omp parallel for schedule(static) reduction(max : maxd2) num_threads(NT(sys)) if(nb >= 256)
    for (int64_t p = 0; p < np; p++) {
        const int64_t k = BC_PAIRS ? 2 * p : p, e = k + 1 + (BC_PAIRS && k + 1 < nb);
#if BC_PAIRS
        if (pair_free(B, k, e))
            drift_pair(sys, k, dt, alpha);
        else
#endif
            for (int64_t j = k; j < e; j++)
                if (B->inv_mass[j] != 0.0) drift_one(sys, j, dt, alpha);
#if BC_PAIRS
        if (pair_same(B, k, e))
            place_pose2(sys, k, &maxd2);
        else
#endif
            for (int64_t j = k; j < e; j++) place_pose(sys, j, rmat(sys, j), &maxd2);
    }
    return maxd2;
}

/* Sum of the member forces and torques of body k into B->f, B->t (members in index order). */
static inline void gather_one(bc_system *sys, int64_t k, const double *R) {
    const bc_bodies *B = &sys->b;
    const double *restrict sf = sys->s.f, *restrict st = sys->s.t, *restrict sx = sys->s.x;
    const double *restrict sm = sys->s.mass;
    const int32_t *restrict mem = B->members;
    const double g0 = sys->p.gravity[0], g1 = sys->p.gravity[1], g2 = sys->p.gravity[2];
    const double X0 = B->x[3 * k], X1 = B->x[3 * k + 1], X2 = B->x[3 * k + 2];
    const double mb = B->mass[k];
    double tb[3];
    mat_vec(R, B->tbody + 3 * k, tb);
    double F0 = B->fext[3 * k], F1 = B->fext[3 * k + 1], F2 = B->fext[3 * k + 2];
    double T0 = B->text[3 * k] + tb[0], T1 = B->text[3 * k + 1] + tb[1],
           T2 = B->text[3 * k + 2] + tb[2];
    for (int64_t m = B->mstart[k], e = B->mstart[k + 1]; m < e; m++) {
        const int64_t i = mem[m];
        const double mi = sm[i];
        const double f0 = sf[3 * i] - mi * g0, f1 = sf[3 * i + 1] - mi * g1,
                     f2 = sf[3 * i + 2] - mi * g2;
        const double r0 = sx[3 * i] - X0, r1 = sx[3 * i + 1] - X1, r2 = sx[3 * i + 2] - X2;
        F0 += f0; F1 += f1; F2 += f2;
        T0 += st[3 * i] + (r1 * f2 - r2 * f1);
        T1 += st[3 * i + 1] + (r2 * f0 - r0 * f2);
        T2 += st[3 * i + 2] + (r0 * f1 - r1 * f0);
    }
    double *f = B->f + 3 * k, *t = B->t + 3 * k;
    f[0] = F0 + mb * g0; f[1] = F1 + mb * g1; f[2] = F2 + mb * g2;
    t[0] = T0; t[1] = T1; t[2] = T2;
}

void bc__bodies_gather(bc_system *sys) {
    const int64_t nb = sys->b.nb;
#pragma omp parallel for schedule(static) num_threads(NT(sys)) if(nb >= 256)
    for (int64_t k = 0; k < nb; k++) gather_one(sys, k, rmat(sys, k));
}

/* Force sum, then the closing half kick and the member velocities, in one pass per body
 * (pair of bodies). */
void bc__bodies_gather_kick(bc_system *sys) {
    const bc_bodies *B = &sys->b;
    const int64_t nb = B->nb, np = BC_PAIRS ? (nb + 1) / 2 : nb;
    const double hdt = 0.5 * sys->p.dt, alpha = sys->p.local_damping;
#pragma omp parallel for schedule(static) num_threads(NT(sys)) if(nb >= 256)
    for (int64_t p = 0; p < np; p++) {
        const int64_t k = BC_PAIRS ? 2 * p : p, e = k + 1 + (BC_PAIRS && k + 1 < nb);
#if BC_PAIRS
        const int same = pair_same(B, k, e);
        if (same)
            gather_pair(sys, k);
        else
#endif
            for (int64_t j = k; j < e; j++) gather_one(sys, j, rmat(sys, j));
#if BC_PAIRS
        if (pair_free(B, k, e))
            kick_pair(sys, k, hdt, alpha);
        else
#endif
            for (int64_t j = k; j < e; j++)
                if (B->inv_mass[j] != 0.0) kick_one(sys, j, hdt, alpha);
#if BC_PAIRS
        if (same)
            place_velocity2(sys, k);
        else
#endif
            for (int64_t j = k; j < e; j++) place_velocity(sys, j);
    }
}

double bc__bodies_kinetic(const bc_system *sys) {
    const bc_bodies *B = &sys->b;
    double ke = 0.0;
    for (int64_t k = 0; k < B->nb; k++) {
        if (B->inv_mass[k] == 0.0) continue;
        double wb[3];
        mat_t_vec(rmat(sys, k), B->w + 3 * k, wb);
        const double *I = B->inertia + 3 * k, *v = B->v + 3 * k;
        ke += 0.5 * B->mass[k] * dot3(v, v) +
              0.5 * (I[0] * wb[0] * wb[0] + I[1] * wb[1] * wb[1] + I[2] * wb[2] * wb[2]);
    }
    return ke;
}
