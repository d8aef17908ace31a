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

/* Cundall's non-viscous damping, as for spheres (core.c). */
static inline double damped(double f, double v, double alpha) {
    if (alpha == 0.0 || v == 0.0) return f;
    return f - alpha * fabs(f) * (v > 0.0 ? 1.0 : -1.0);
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
        T0 = damped(T0, w0, alpha);
        T1 = damped(T1, w1, alpha);
        T2 = damped(T2, w2, alpha);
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
        const double fa = alpha != 0.0 ? damped(f[a], v[a], alpha) : f[a];
        v[a] += hdt * fa * im;
    }
}

/* Lever arm of member m in the global frame, r = R(q) local_m, kept with the rotation matrices
 * (after the nb x 9 block of sys->bR) while q is unchanged, so the closing velocity update
 * reuses the drift's product instead of recomputing it (bitwise the same numbers). */
static inline double *lever(const bc_system *sys, int64_t m) {
    return sys->bR + 9 * sys->b.nb + 3 * m;
}

/* Members of body k from its new pose: positions, velocities, spins, and the largest squared
 * travel since the last neighbour build. Restrict-qualified locals let the compiler keep the
 * body state in registers across the member stores (the arrays never overlap). */
static inline void place_pose(bc_system *sys, int64_t k, const double *R, double *maxd2) {
    const bc_bodies *B = &sys->b;
    double *restrict sx = sys->s.x, *restrict sv = sys->s.v, *restrict sw = sys->s.w;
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
        double *restrict rc = lever(sys, m);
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
    const int32_t *restrict mem = B->members;
    const double V0 = B->v[3 * k], V1 = B->v[3 * k + 1], V2 = B->v[3 * k + 2];
    const double W0 = B->w[3 * k], W1 = B->w[3 * k + 1], W2 = B->w[3 * k + 2];
    for (int64_t m = B->mstart[k], e = B->mstart[k + 1]; m < e; m++) {
        const int64_t i = mem[m];
        const double *restrict rc = lever(sys, m);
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
    /* rotation matrices (nb x 9), then the members' lever arms (nmembers x 3) */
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
        double *R = sys->bR + 9 * k;
        quat_to_mat(B->q + 4 * k, R);
        place_pose(sys, k, R, &dummy);
    }
}

double bc__bodies_drift(bc_system *sys) {
    const bc_bodies *B = &sys->b;
    const int64_t nb = B->nb;
    const double dt = sys->p.dt, hdt = 0.5 * dt, alpha = sys->p.local_damping;
    double maxd2 = 0.0;
#pragma omp parallel for schedule(static) reduction(max : maxd2) num_threads(NT(sys)) if(nb >= 256)
    for (int64_t k = 0; k < nb; k++) {
        double *R = sys->bR + 9 * k;
        if (B->inv_mass[k] != 0.0) {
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
        place_pose(sys, k, R, &maxd2);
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
    for (int64_t k = 0; k < nb; k++) gather_one(sys, k, sys->bR + 9 * k);
}

/* Force sum, then the closing half kick and the member velocities, in one pass per body. */
void bc__bodies_gather_kick(bc_system *sys) {
    const bc_bodies *B = &sys->b;
    const int64_t nb = B->nb;
    const double hdt = 0.5 * sys->p.dt, alpha = sys->p.local_damping;
#pragma omp parallel for schedule(static) num_threads(NT(sys)) if(nb >= 256)
    for (int64_t k = 0; k < nb; k++) {
        const double *R = sys->bR + 9 * k;
        gather_one(sys, k, R);
        if (B->inv_mass[k] != 0.0) {
            const double *I = B->inertia + 3 * k;
            double L[3];
            kick_rot(B, k, hdt, alpha, R, L);
            double wb[3] = {L[0] / I[0], L[1] / I[1], L[2] / I[2]};
            mat_vec(R, wb, B->w + 3 * k);
            kick_trans(B, k, hdt, alpha);
        }
        place_velocity(sys, k);
    }
}

double bc__bodies_kinetic(const bc_system *sys) {
    const bc_bodies *B = &sys->b;
    double ke = 0.0;
    for (int64_t k = 0; k < B->nb; k++) {
        if (B->inv_mass[k] == 0.0) continue;
        double wb[3];
        mat_t_vec(sys->bR + 9 * k, B->w + 3 * k, wb);
        const double *I = B->inertia + 3 * k, *v = B->v + 3 * k;
        ke += 0.5 * B->mass[k] * dot3(v, v) +
              0.5 * (I[0] * wb[0] * wb[0] + I[1] * wb[1] * wb[1] + I[2] * wb[2] * wb[2]);
    }
    return ke;
}
