/* contact.c: contact laws and the force evaluation of one step.
 *
 * Convention: for a contact of sphere i with body j (a sphere or a wall), n is the unit vector
 * from i's centre towards j, delta >= 0 the overlap, and vrel the velocity of i's contact point
 * relative to j's; vn = vrel.n > 0 while the overlap grows. The normal force on i is -fn n with
 *   linear:  fn = Kn delta + Cn vn, Kn = 2 kA kB/(kA+kB), Cn = 2 zeta sqrt(M Kn) damping_factor
 *   Hertz:   fn = 4/3 E* sqrt(R*) delta^3/2 + 2 sqrt(5/6) zeta sqrt(Sn M) vn, Sn = 2 E* sqrt(R* delta)
 * The normal force is not clamped at zero, so a binary collision lasts until the overlap is back
 * to zero and yields exactly the restitution that zeta was derived from; the Coulomb cap uses
 * max(fn, 0). The tangential spring xs (history) is rotated into the current tangent plane
 * (length kept), incremented by vt dt; trial force Ft = -Ks xs - Cs vt (linear: Ks, Cs from
 * linear_dashpots, nominally rns Kn and rzs Cn; Hertz: Ks = 8 G* sqrt(R* delta),
 * Cs = 2 sqrt(5/6) zeta sqrt(Ks M)). If |Ft| > mu max(fn, 0) the force is scaled to the cap and
 * the spring-dashpot element, in series with the slider, stretches so that it carries the cap
 * (backward Euler; no dashpot: the reset xs = -Ft/Ks). Linear law, issue 15 (docs/core.md):
 * (1) a contact that begins or ends inside a step is integrated over the part of the step it
 * lasted (onset_fraction; exit_forces: the normal force's rest and the tangential force after
 * the last sample's slot); (2) the normal dashpot is corrected for the half-step lag of
 * velocity Verlet (damping_factor: the discrete ratio is the requested one), which leaves the
 * normal mode running q times faster than the continuous one; the tangential pair (Ks, Cs) is
 * set so that its discrete map has the eigenvalues of the continuous tangential mode run at
 * the same q (linear_dashpots), so the whole contact is the continuous one on a time axis
 * scaled by 1/q and an oblique rebound does not depend on dt to first order; the slipping
 * element carries the cap less the part that the dashpot's half-step lag put into the trial,
 * Cs at dt/2 with at the contact point's tangential acceleration at the last step (lag_accel):
 * a lone sliding contact's is B/2 of the cap (B = Cs dt/mt; the element then carries
 * kv = 1/(1 + B/2) of it, its continuous static stretch), a contact sliding steadily inside a
 * packing or under a balanced load has none and carries the cap itself (Coulomb, at any dt);
 * the history xs stays the spring's force over Ks = rns Kn (independent of dt: a restart at
 * another dt keeps its forces), the matched stiffness entering as its growth kg vt dt per step,
 * kg = Ks'/Ks;
 * (3) in a step whose slot [-1/2, 1/2] holds a stick-slip kink or the cap's collapse where fn
 * turns tensile, the friction is the slot integral of the trial force (growing by -Ks vt dt
 * per step) held to the cap along fn's line (capped_integral), not the sample; so is the onset
 * step's, over the part [-on, 1/2] of its slot that the contact lasted; both only where the step
 * resolves the contact (omega dt <= 0.5), the cap's line rising at Kn vn dt per step. Rolling
 * friction is the elastic-plastic spring-dashpot (Ai et al. 2011, type C): Mr += -kr wr dt
 * with kr = 2.25 Kn mur^2 Rr^2, capped at mur Rr max(fn, 0); below the cap a dashpot
 * -etar 2 sqrt(Ir kr) wr acts.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "internal.h"

/* Project a history vector onto the tangent plane of n, keeping its length (so a rigidly
 * rotating pair keeps its spring). The rescale factor 1/sqrt(1 - eps), eps = (h.n)^2/|h|^2, is
 * taken from its series while eps < 1e-4 (error below 1e-12), which spares a square root in
 * the common case of a slowly turning contact. */
static inline void rotate_into_plane(double *h, const double *n) {
    double hn = dot3(h, n);
    if (hn == 0.0) return;
    double l0 = dot3(h, h);
    double eps = hn * hn / l0;
    double s = eps < 1e-4 ? 1.0 + eps * (0.5 + 0.375 * eps) : (eps < 1.0 ? 1.0 / sqrt(1.0 - eps) : 0.0);
    for (int d = 0; d < 3; d++) h[d] = (h[d] - hn * n[d]) * s;
}

/* The factor on a dashpot C = 2 z sqrt(m K) so that velocity Verlet, whose dashpot sees the
 * velocity of the half step before (dt/2 late), damps the oscillator of frequency w/dt like the
 * continuous one of ratio z: the leapfrog map x' = x + dt u, u' = u - (a x' + b u) (a = w^2,
 * b = 2 c w) has eigenvalues l1, l2 of effective ratio -(ln l1 + ln l2)/(2 sqrt(ln l1 ln l2)),
 * c sqrt(1 + c w) to first order; c = z/sqrt(1 + z w) exp(y(z w, w)) with the fitted y below
 * solves it to 4e-4 (relative) for z <= 3, w <= 0.3 (benchmarks/contact_accuracy.py --fit;
 * docs/core.md). The springs are left as
 * they are (static overlaps stay F/Kn), so the lag's extra stiffness, (c w) relative, stays:
 * the contact lasts that much less. w = omega dt is about 0.06-0.08 at the rule's dt; above 0.5
 * (8 x the rule's step, towards the stability limit w = 2 of docs/stability.md) and for
 * z = 0 the factor is 1. */
static double damping_factor(double z, double w) {
    if (!(z > 0.0) || !(w > 0.0) || w > 0.5) return 1.0;
    if (w > 0.3) w = 0.3;
    const double x = z * w, w2 = w * w;
    const double y = x * x * (-0.40256332 + 0.02473577 * x) + w2 * (0.04082994 + 0.01845208 * x);
    /* exp(y) by its series: |y| < 0.04 where the fit holds, error below 1e-5 */
    return (1.0 + y * (1.0 + 0.5 * y)) / sqrt(1.0 + x);
}

/* Linear law: the normal dashpot cn [N s/m] and the tangential spring and dashpot ks [N/m],
 * cs [N s/m] of a contact of effective mass M [kg] and normal stiffness kn [N/m] at step dt [s].
 * cn carries its damping_factor. The tangential mode of solid spheres has the effective mass
 * mt = M/3.5 (1/mt = 1/M + R_i^2/I_i + R_j^2/I_j), stiffness rns kn, ratio zt = rzs zeta
 * sqrt(3.5/rns). Velocity Verlet runs a damped oscillator as one with the same ratio (after
 * damping_factor) but a frequency q times the continuous one, and q differs between the modes
 * (to first order 1 + zeta w/2 for a mode of ratio zeta and w = omega dt): the tangential
 * oscillation then ends out of phase with the normal one, and an oblique rebound depends on dt
 * to first order. So the tangential pair (Ks', cs) is set so that its leapfrog map, x' = x + dt u,
 * u' = u - (Ks' x' + cs u) dt/mt, has the eigenvalues of the continuous tangential mode run q
 * times faster, q that of the normal mode's map: the whole contact is the continuous one with
 * time scaled by 1/q, and a binary impact rebounds as the continuous one does (only the
 * duration is 1/q). The map's eigenvalues have product 1 - B and sum 2 - A - B (A = Ks' dt^2/mt,
 * B = cs dt/mt), the continuous mode's l = exp(q s dt), s = omega_t (-zt +- sqrt(zt^2 - 1)):
 * product exp(-2 q zt wt), sum 2 exp(-q zt wt) cos(q wt sqrt(1 - zt^2)) (cosh where zt > 1).
 * The slipping element (the spring and its dashpot behind the slider, massless) has no lag to
 * compensate: to first order the map runs the mode of stiffness Ks' (1 + B/2) = q^2 rns kn, the
 * B/2 being the lagged dashpot's Cs at dt/2 with at = -Ks' x/mt. kv = 1/(1 + B/2) (1 exactly
 * without a dashpot) is what a lone sliding contact's element carries of the cap (at = Ft/mt),
 * which makes its static stretch the continuous one, cap/(q^2 rns kn) on the scaled time axis,
 * and the trial continuous at re-stick. It is the bound of the element's factor, not the
 * factor: contact_law_k takes the lag from the acceleration the contact point had (lag_accel),
 * which is zero where the contact slides steadily (a packing's slow shear, a pushed stone), and
 * there the element carries the cap. (A fixed kv made every slowly sliding contact chatter
 * between kv and 1 of its cap, a friction deficit and a self-excited vibration that grow with
 * dt: a sand-fouled cyclic box at 0.2 dt_crit, kv = 0.88 for its sand, did not seat under the
 * sleeper, docs/core.md.)
 * The outputs: ks = rns kn (the force per unit history) and kg = Ks'/ks, the spring's growth per
 * unit tangential displacement, Ks' = A mt/dt^2 the matched stiffness. The static
 * tangential stiffness of a sticking contact is Ks' = kg ks: 0.93-0.98 rns kn at e = 0.1-0.5
 * at the rule's dt, 0.999 at e = 0.98 (first order in dt; docs/core.md). Not for w > 0.5 (as
 * damping_factor), zeta >= 1 or a missing mode: cs nominal, kv = kg = 1. */
static void linear_dashpots_eval(const bc_pair *pr, double M, double kn, double dt, double *cn,
                                 double *ks, double *cs, double *kv, double *kg) {
    const double sk = sqrt(M * kn);
    const double w = M > 0.0 ? sqrt(kn / M) * dt : 0.0;
    const double z = pr->zeta;
    *cn = 2.0 * z * sk * damping_factor(z, w);
    const double ks0 = pr->rns * kn, cs0 = pr->rzs * 2.0 * z * sk;
    *ks = ks0;
    *cs = cs0;
    *kv = 1.0;
    *kg = 1.0;
    if (!(ks0 > 0.0) || !(w > 0.0) || w > 0.5 || !(z < 1.0)) return;
    /* the normal map's phase advance per step against the continuous w sqrt(1 - z^2) */
    const double b = *cn * dt / M, P = 1.0 - b, S = 2.0 - w * w - b;
    const double cth = S / (2.0 * sqrt(P));
    if (!(P > 0.0) || !(cth < 1.0) || !(cth > -1.0)) return;
    const double q = acos(cth) / (w * sqrt(1.0 - z * z));
    const double mt = M / 3.5, wt = sqrt(ks0 / mt) * dt, zt = cs0 / (2.0 * sqrt(ks0 * mt));
    const double r = q * wt * sqrt(fabs(1.0 - zt * zt));
    const double Pt = exp(-2.0 * q * zt * wt);
    const double St = 2.0 * exp(-q * zt * wt) * (zt < 1.0 ? cos(r) : cosh(r));
    const double Bt = 1.0 - Pt, At = 2.0 - Bt - St;
    if (!(At > 0.0)) return;
    *kg = At * mt / (dt * dt * ks0);
    *cs = Bt * mt / dt;
    *kv = 1.0 / (1.0 + 0.5 * Bt);
}

/* linear_dashpots_eval behind a one-entry cache: wall contacts ask for it every step (their
 * constants depend on the sphere), mostly with the arguments of the call before (spheres
 * alike); a hit returns the same numbers, so results do not depend on it. The force pass keeps
 * one cache per thread's block (dash_cache in block_pass_k); other callers share one per
 * thread (linear_dashpots). */
typedef struct {
    const bc_pair *pr;
    double M, kn, dt, zeta, rns, rzs, out[5];
} dash_cache;

static inline void linear_dashpots_c(dash_cache *c, const bc_pair *pr, double M, double kn,
                                     double dt, double *cn, double *ks, double *cs, double *kv,
                                     double *kg) {
    if (!(c->pr == pr && c->M == M && c->kn == kn && c->dt == dt && c->zeta == pr->zeta &&
          c->rns == pr->rns && c->rzs == pr->rzs)) {
        linear_dashpots_eval(pr, M, kn, dt, c->out, c->out + 1, c->out + 2, c->out + 3,
                             c->out + 4);
        c->pr = pr;
        c->M = M;
        c->kn = kn;
        c->dt = dt;
        c->zeta = pr->zeta;
        c->rns = pr->rns;
        c->rzs = pr->rzs;
    }
    *cn = c->out[0];
    *ks = c->out[1];
    *cs = c->out[2];
    *kv = c->out[3];
    *kg = c->out[4];
}

static void linear_dashpots(const bc_pair *pr, double M, double kn, double dt, double *cn,
                            double *ks, double *cs, double *kv, double *kg) {
    static _Thread_local dash_cache c = {NULL, 0, 0, 0, 0, 0, 0, {0, 0, 0, 0, 0}};
    linear_dashpots_c(&c, pr, M, kn, dt, cn, ks, cs, kv, kg);
}

/* The integral over [a, b] of min(S, max(0, A + B t)), B < 0 (S may be HUGE_VAL). */
static double clamp_integral(double A, double B, double S, double a, double b) {
    const double t1 = (S - A) / B, t0 = -A / B;   /* the line meets S, then 0 */
    double r = 0.0;
    const double u = b < t1 ? b : t1;
    if (u > a) r += S * (u - a);
    const double lo = a > t1 ? a : t1, hi = b < t0 ? b : t0;
    if (hi > lo) r += A * (hi - lo) + 0.5 * B * (hi * hi - lo * lo);
    return r;
}

/* The integral over [t0, t1] (in steps) of the tangential force F0 + f1 t [N] held to the cap
 * mu max(0, a + b t) (the normal force's line, a [N], b [N per step]) along its own direction,
 * into out [N x steps]: the midpoint rule on NX pieces. It runs only in a step where the contact
 * turns from stick to slip (or its cap collapses); the kink where the cap catches the force
 * costs it O(1/NX^2) of (|f1| + mu |b|) (t1 - t0)^2 (NX = 8 against 16 moves e_t of the
 * oblique grid of docs/accuracy.md (d) by 2e-4 at most). */
static void capped_integral(const double *F0, const double *f1, double mu, double a, double b,
                            double t0, double t1, double *out) {
    enum { NX = 8 };
    out[0] = out[1] = out[2] = 0.0;
    const double hx = (t1 - t0) / NX;
    for (int k = 0; k < NX; k++) {
        const double t = t0 + (k + 0.5) * hx, cap = mu * (a + b * t);
        if (!(cap > 0.0)) continue;
        double fk[3];
        for (int q = 0; q < 3; q++) fk[q] = F0[q] + f1[q] * t;
        const double m2 = dot3(fk, fk), sc = m2 > cap * cap ? cap / sqrt(m2) : 1.0;
        for (int q = 0; q < 3; q++) out[q] += sc * fk[q] * hx;
    }
}

/* Fraction of the step [0, dt] during which a new contact overlapped: delta/(vn dt) while the
 * overlap grew at vn [m/s] through the whole step; 0 (no onset treatment) for an overlap
 * older than the step (set up overlapping, or not approaching). */
static inline double onset_fraction(double delta, double vn, double dt) {
    return (vn > 0.0 && delta <= vn * dt) ? delta / (vn * dt) : 0.0;
}

/* The force on i [N] that completes a linear contact which ended during this step (delta <= 0
 * now, vn < 0; vrel the contact-point velocity of i relative to j, n from i to j; xs the
 * tangential spring of the last sample). That sample, at the previous step end (tau = 0, in
 * steps), stood for the leapfrog slot up to tau = 1/2, as the smooth continuation of the
 * force; the overlap lasted until tau = g = 1 - delta/(vn dt). Missing (this step adds it: the
 * delay of an O(dt) impulse, second order): the integral over [0, g] of the force the
 * contact had less the integral over [0, 1/2] of the continuation. Normal: fn falls along the
 * line from its sample to Cn vn at tau = g, so Cn vn (g - 1/2) - Kn vn dt (g - 1/2)^2/2.
 * Tangential: the last sample's slot already holds the capped force's integral over
 * [-1/2, 1/2] (contact_law_k), with the cap zero beyond the end; what is missing is the part
 * over [1/2, g] where g > 1/2 (below). */
static void exit_forces(const bc_pair *pr, double kn, double cn, double ks, double cs,
                        double kg, const double *xs,
                        const double *n, const double *vrel, double delta, double dt,
                        double *fi) {
    fi[0] = fi[1] = fi[2] = 0.0;
    const double vn = dot3(vrel, n);
    if (!(vn < 0.0)) return;
    double g = 1.0 - delta / (vn * dt);
    if (g < 0.0) g = 0.0;
    if (g > 1.0) g = 1.0;
    const double h = g - 0.5;
    const double fe = cn * vn * h - kn * vn * dt * 0.5 * h * h;
    for (int q = 0; q < 3; q++) fi[q] = -fe * n[q];
    /* tangential: the last sample's slot [-1/2, 1/2] took the capped force's integral over it
     * (contact_law_k), the cap's line falling to zero where the contact ended; what is
     * missing is the part after the slot, [1/2, g], of the force continued from the spring
     * the last sample left, st = -Ks xs - Cs vt, growing by -Ks vt dt per step, under the cap
     * mu max(fn, 0) on the normal force's line from its sample to Cn vn at g */
    if (!(pr->mu > 0.0) || !(g > 0.5)) return;
    const double fl = kn * (delta - vn * dt) + cn * vn;   /* fn of the last sample */
    double vt[3] = {vrel[0] - vn * n[0], vrel[1] - vn * n[1], vrel[2] - vn * n[2]}, st[3], f1[3];
    for (int q = 0; q < 3; q++) {
        st[q] = -ks * xs[q] - cs * vt[q];
        f1[q] = -ks * kg * vt[q] * dt;
    }
    double add[3];
    capped_integral(st, f1, pr->mu, fl, (cn * vn - fl) / g, 0.5, g, add);
    for (int q = 0; q < 3; q++) fi[q] += add[q];
}

typedef struct {
    double M;      /* effective mass [kg] */
    double kn;     /* linear normal stiffness [N/m] */
    double rstar;  /* effective radius [m] */
    double cn;     /* linear normal damping [N s/m] */
    double cs;     /* linear tangential damping [N s/m] */
    double ks;     /* linear tangential stiffness [N/m] */
    double kv;     /* bound of the slipping element's force factor (a lone contact's) */
    double kg;     /* the spring's growth per unit tangential displacement (cn, ks, cs, kv, kg:
                      linear_dashpots) */
    double rr;     /* rolling radius [m] */
    double ir;     /* reduced rolling inertia [kg m^2] */
    int slot;      /* the slot test of contact_law_k (kn dt^2 <= M/4) where known, else -1 */
} contact_in;

/* Evaluate one contact. h: history (xs[3], then mr[3] where pr->mur > 0); outputs fn (repulsive
 * magnitude), ft (on i) and mr (rolling torque on i). The stored elastic energy is not computed
 * here (contact_energy, on demand). */
#define LAW_ANY 0      /* law and rolling friction read at run time */
#define LAW_LINEAR_NR 1 /* the linear law and no rolling friction: the loop of most scenes */

/* Where the slipping element of a contact finds the tangential acceleration of its contact
 * point at the last step (lag_accel): spheres i and j (j < 0: a wall) and their lever arms. */
typedef struct {
    int64_t i, j;
    double ai, aj;   /* lever arms [m] */
} lag_src;

/* The acceleration [m/s^2] of i's contact point relative to j's at the last evaluation, from
 * the bodies' total forces and torques stored then (s->f, s->t: the previous step's, since
 * every contact of a step is evaluated before any sphere's total is stored), its normal part
 * removed. A clump member moves with its body: its contact point takes the body's
 * acceleration, invm F + alpha x (point - centroid) with alpha = R I^-1 R^T T (the body's total
 * force F and torque T of the last evaluation, R its rotation), so a one-member clump is the
 * sphere it stands for; a wall and a fixed body count as not accelerating. */
static void lag_accel(const bc_system *sys, const lag_src *ls, const double *n, double *at) {
    const bc_spheres *s = &sys->s;
    const int32_t *body = sys->b.body;
    at[0] = at[1] = at[2] = 0.0;
    for (int side = 0; side < 2; side++) {
        const int64_t k = side ? ls->j : ls->i;
        if (k < 0) continue;
        const double sg = side ? -1.0 : 1.0, arm = side ? ls->aj : ls->ai;
        if (body && body[k] >= 0) {
            const bc_bodies *B = &sys->b;
            const int64_t b = body[k];
            const double im = B->inv_mass[b];
            if (!(im > 0.0)) continue;
            const double *R = sys->bR + 9 * b, *I = B->inertia + 3 * b;
            const double *F = B->f + 3 * b, *T = B->t + 3 * b;
            double tb[3], al[3], d[3], axd[3], axn[3];
            for (int c = 0; c < 3; c++)
                tb[c] = (R[c] * T[0] + R[3 + c] * T[1] + R[6 + c] * T[2]) / I[c];
            for (int r = 0; r < 3; r++) {
                al[r] = R[3 * r] * tb[0] + R[3 * r + 1] * tb[1] + R[3 * r + 2] * tb[2];
                d[r] = s->x[3 * k + r] - B->x[3 * b + r];
            }
            cross3(al, d, axd);
            cross3(al, n, axn);
            for (int q = 0; q < 3; q++) at[q] += sg * (im * F[q] + axd[q]) + arm * axn[q];
            continue;
        }
        const double im = s->inv_mass[k], ii = s->inv_inertia[k];
        const double *f = s->f + 3 * k, *t = s->t + 3 * k;
        double al[3] = {ii * t[0], ii * t[1], ii * t[2]}, axn[3];
        cross3(al, n, axn);
        /* contact point of i at +arm n, of j at -arm n: both give arm (alpha x n) */
        for (int q = 0; q < 3; q++) at[q] += sg * (im * f[q]) + arm * axn[q];
    }
    const double an = dot3(at, n);
    for (int q = 0; q < 3; q++) at[q] -= an * n[q];
}

/* The factor kl of the cap that a slipping element carries (contact_law_k): 1/(1 + l), l the
 * lag of the dashpot Cs = cel [N s/m] at dt/2 [s] with the contact point's acceleration
 * (lag_accel) along the capped force ft [N] (cap = |ft| > 0), held to [0, 1/kv - 1]. */
static __attribute__((noinline)) double slip_kl(const bc_system *sys, const lag_src *ls, const double *n, const double *ft,
                      double cap, double cel, double kv, double dt) {
    double at[3];
    lag_accel(sys, ls, n, at);
    double l = 0.5 * dt * cel * dot3(at, ft) / (cap * cap);
    const double lmax = 1.0 / kv - 1.0;
    if (!(l > 0.0)) l = 0.0;
    if (l > lmax) l = lmax;
    return 1.0 / (1.0 + l);
}

/* lean (a constant): the contact is older than the step (on = 0) and kind is LAW_LINEAR_NR;
 * the onset's weights (ws = wd = 1, ramp = 0) are then folded by hand, which the compiler may
 * not do: x + 0 y is x only for x != -0, true of the overlap (> 0) and of the history (it
 * starts at +0, and no sum, rotation or slip update of it yields -0), so the results are
 * bitwise the general law's (tests/test_lean_path.py). */
static inline __attribute__((always_inline)) void
contact_law_k(const bc_system *sys, const bc_pair *pr, const contact_in *c, const double *n,
              double delta, const double *vrel, const double *wrel, double *h, int upd,
              double on, lag_src ls, double *fn_out, double *ft, double *mr,
              const int kind, const int lean) {
    const double dt = sys->p.dt;
    double vn = dot3(vrel, n);
    double vt[3] = {vrel[0] - vn * n[0], vrel[1] - vn * n[1], vrel[2] - vn * n[2]};
    /* onset (on > 0: the contact is new and began a fraction on of this step before its end):
     * the springs start from the displacement of that fraction, and the linear dashpots carry
     * the impulse of the part of the force's leapfrog slot [t - dt/2, t + dt/2] plus the part
     * of the previous slot during which the spheres overlapped: weight on + 1/2 (docs/core.md) */
    double ws = 1.0, wd = 1.0, ramp = 0.0;
    if (!lean && on > 0.0) ws = on;
    double fn, ks, cs, kn_tan, kv = 1.0, kg = 1.0;
    if (kind == LAW_LINEAR_NR || sys->p.law == BC_LAW_LINEAR) {
        /* and the linear springs, whose force ramps up from zero at the onset, the slot
         * integral of the ramp less the sample: displacement rate x dt (on - 1/2)^2/2 */
        if (!lean && on > 0.0) { wd = on + 0.5; ramp = 0.5 * (on - 0.5) * (on - 0.5) * dt; }
        fn = lean ? c->kn * delta + c->cn * vn : c->kn * (delta + ramp * vn) + wd * c->cn * vn;
        ks = c->ks;
        cs = lean ? c->cs : wd * c->cs;
        kv = c->kv;
        kg = c->kg;
        kn_tan = c->kn;
    } else {
        double sq = sqrt(c->rstar * delta);
        double sn = 2.0 * pr->estar * sq;
        double fel = (4.0 / 3.0) * pr->estar * sq * delta;
        const double k56 = 1.8257418583505538; /* 2 sqrt(5/6) */
        fn = fel + k56 * pr->zeta * sqrt(sn * c->M) * vn;
        ks = 8.0 * pr->gstar * sq;
        cs = k56 * pr->zeta * sqrt(ks * c->M);
        kn_tan = sn;
    }
    double *xs = h;
    if (pr->mu > 0.0) {
        const double sdt = ws * dt, gdt = kg * sdt;
        double x0[3] = {xs[0], xs[1], xs[2]};
        if (upd) {
            rotate_into_plane(xs, n);
            x0[0] = xs[0]; x0[1] = xs[1]; x0[2] = xs[2];
            xs[0] += vt[0] * gdt;
            xs[1] += vt[1] * gdt;
            xs[2] += vt[2] * gdt;
        }
        if (lean)
            for (int d = 0; d < 3; d++) ft[d] = -ks * xs[d] - cs * vt[d];
        else
            for (int d = 0; d < 3; d++) ft[d] = -ks * (xs[d] + kg * ramp * vt[d]) - cs * vt[d];
        double cap = pr->mu * (fn > 0.0 ? fn : 0.0);
        double f2 = dot3(ft, ft), cel = cs;
        /* linear law, a contact older than the step: the force of the slot [-1/2, 1/2] (in
         * steps) is the slot's integral of the trial force, growing by f1 = -Ks vt dt per step,
         * held to the cap mu max(fn, 0) along fn's line (rate b = Kn vn dt per step: the
         * dashpot's part of fn's rate, -Cn fn/M for a lone contact, is left out, since a contact
         * of a packing or a resting one is not alone: there the normal acceleration is near
         * zero and the lone-contact line would lower the cap by 2 zeta omega dt of fn per step,
         * which took force off every resting contact near its cap, more the larger the step, so
         * a settled packing crept when restarted at a larger dt), wherever the two cross
         * inside the slot: the step where the contact turns from stick to slip, or where the
         * cap of a damped contact collapses as fn turns tensile, then gives the impulse of that kink to second order, not that of
         * the sample (a first-order error in where the kink falls, which set the rebound of
         * near-normal impacts that slip only in their last step, docs/core.md). A slot wholly
         * in stick or wholly in slip keeps the sample, whose error is second order */
        double fm[3], b = 0.0;
        int mean = 0;
        /* the slot integrals take the trial force as linear across the slot, true where the
         * step resolves the contact's oscillation: for w = omega dt <= 0.5 of the normal mode
         * (8 x the rule's step; the bound of damping_factor and linear_dashpots). Beyond it the
         * force changes by its own size in a step, and the integral of that line held to the
         * cap averages a stick oscillation that velocity Verlet amplifies above its limit (a
         * single resting contact then survived to 1.3 x that limit, docs/stability.md): there
         * the samples, as on main */
        const int slot = (kind == LAW_LINEAR_NR || sys->p.law == BC_LAW_LINEAR) &&
                         (c->slot >= 0 ? c->slot : c->kn * dt * dt <= 0.25 * c->M);
        if (!lean && slot && on > 0.0) {
            /* onset: the slot holds the contact from its touch, tau = -on, to 1/2; the same
             * integral over [-on, 1/2] of the trial force (the dashpot's Cs vt from the touch,
             * the spring growing from zero) held to the cap along fn's line (from Cn vn at the
             * touch): in stick or in slip throughout it is the weighted sample above (weights
             * on + 1/2 and the ramp are that integral), and where the contact starts near its
             * cap it follows the slip of the first part of the step. Stick or slip at the
             * sample itself is decided on the unweighted trial and cap there */
            double F0[3], f1[3];
            for (int d = 0; d < 3; d++) {
                F0[d] = -ks * xs[d] - c->cs * vt[d];
                f1[d] = -ks * kg * vt[d] * dt;
            }
            const double fn0 = c->kn * delta + c->cn * vn;
            b = dt * (c->kn * vn - c->cn * fn0 / c->M);
            capped_integral(F0, f1, pr->mu, fn0, b, -on, 0.5, fm);
            mean = 1;
            for (int d = 0; d < 3; d++) ft[d] = F0[d];
            f2 = dot3(F0, F0);
            cap = pr->mu * (fn0 > 0.0 ? fn0 : 0.0);
            cel = c->cs;
        } else if (slot) {
            /* the slot integral is taken where the slot is not wholly in stick, nor wholly in
             * slip on a cap that stays positive, nor so slow that the sample's error at a kink,
             * below (|f1| + mu |b|)/8 of a step's impulse, is under 1.25e-3 of it: the contacts
             * of a resting packing held at their cap would pay it every step for nothing. The
             * slow test first, without square roots (|f1| and mu |b| each below 5e-3 of the
             * cap): most contacts of a packing leave here */
            const double tol = 2e-2 * cap;
            const double kgs = ks * kg, f1s = kgs * kgs * dot3(vt, vt) * dt * dt;
            b = dt * c->kn * vn;
            if (!(pr->mu * fabs(b) <= tol && f1s <= tol * tol)) {
                const double mb = pr->mu * fabs(b);
                const double f1n = sqrt(f1s), fa = sqrt(f2);
                const double clo = pr->mu * fn - 0.5 * mb, chi = pr->mu * fn + 0.5 * mb;
                if (!(fa + 0.5 * f1n <= clo) && !(fa - 0.5 * f1n >= chi && clo >= 0.0)) {
                    double f1[3] = {-kgs * vt[0] * dt, -kgs * vt[1] * dt, -kgs * vt[2] * dt};
                    capped_integral(ft, f1, pr->mu, fn, b, -0.5, 0.5, fm);
                    mean = 1;
                }
            }
        }
        if (f2 > cap * cap) {
            double s = cap / sqrt(f2);
            for (int d = 0; d < 3; d++) ft[d] *= s;
            /* slip: the spring-dashpot element (in series with the slider) carries the cap and
             * stretches by D over the step, -Ks (x0 + D) - Cs D/dt = Ft (backward Euler of
             * Ks xs + Cs dxs/dt = -Ft): the dashpot acts on the element's rate, not on the
             * sliding speed, so the state at re-stick does not depend on the step
             * (docs/core.md; Cs = 0 gives the classic reset xs = -Ft/Ks) */
            if (upd && ks > 0.0) {
                const double den = ks + cel / gdt;
                /* the element carries the cap less what the lag of the dashpot's velocity,
                 * -at dt/2, put into the trial (Cs at dt/2, its part along the capped force, a
                 * fraction l of it): bounded by a lone contact's (at = Ft/mt: l = B/2, kl = kv)
                 * and zero where the contact point does not accelerate (steady sliding: the
                 * element then carries the cap, whatever dt) */
                const double kl = kv < 1.0 && cap > 0.0 ? slip_kl(sys, &ls, n, ft, cap, cel, kv, dt)
                                                        : 1.0;
                for (int d = 0; d < 3; d++) xs[d] = x0[d] - (kl * ft[d] + ks * x0[d]) / den;
            }
        }
        if (mean) for (int d = 0; d < 3; d++) ft[d] = fm[d];
    } else {
        ft[0] = ft[1] = ft[2] = 0.0;
    }
    mr[0] = mr[1] = mr[2] = 0.0;
    if (kind == LAW_ANY && pr->mur > 0.0) {
        double *ms = h + 3;
        double kr = 2.25 * kn_tan * pr->mur * pr->mur * c->rr * c->rr;
        double wn = dot3(wrel, n);
        double wr[3] = {wrel[0] - wn * n[0], wrel[1] - wn * n[1], wrel[2] - wn * n[2]};
        if (upd) {
            rotate_into_plane(ms, n);
            for (int d = 0; d < 3; d++) ms[d] -= kr * wr[d] * (ws * dt);
        }
        double mmax = pr->mur * c->rr * (fn > 0.0 ? fn : 0.0);
        double m2 = dot3(ms, ms);
        if (m2 > mmax * mmax) {
            double s = m2 > 0.0 ? mmax / sqrt(m2) : 0.0;
            for (int d = 0; d < 3; d++) {
                if (upd) ms[d] *= s;
                mr[d] = upd ? ms[d] : ms[d] * s;
            }
        } else {
            double cr = wd * pr->etar * 2.0 * sqrt(c->ir * kr);
            for (int d = 0; d < 3; d++) mr[d] = ms[d] - cr * wr[d];
        }
    }
    *fn_out = fn;
}

static void contact_law(const bc_system *sys, const bc_pair *pr, const contact_in *c,
                        const double *n, double delta, const double *vrel, const double *wrel,
                        double *h, int upd, double on, const lag_src *ls, double *fn_out,
                        double *ft, double *mr) {
    contact_law_k(sys, pr, c, n, delta, vrel, wrel, h, upd, on, *ls, fn_out, ft, mr, LAW_ANY, 0);
}

/* The elastic energy stored in one contact of the state contact_law left: normal spring,
 * tangential spring (stiffness as in contact_law) and rolling spring [J]. */
static double contact_energy(const bc_system *sys, const bc_pair *pr, const contact_in *c,
                             double delta, const double *h) {
    double e, ks, kn_tan;
    if (sys->p.law == BC_LAW_LINEAR) {
        e = 0.5 * c->kn * delta * delta;
        ks = c->ks / c->kg;   /* the history is the force over c->ks, the spring kg c->ks */
        kn_tan = c->kn;
    } else {
        double sq = sqrt(c->rstar * delta);
        double fel = (4.0 / 3.0) * pr->estar * sq * delta;
        e = 0.4 * fel * delta;
        ks = 8.0 * pr->gstar * sq;
        kn_tan = 2.0 * pr->estar * sq;
    }
    if (pr->mu > 0.0) e += 0.5 * ks * dot3(h, h);
    if (pr->mur > 0.0) {
        double kr = 2.25 * kn_tan * pr->mur * pr->mur * c->rr * c->rr;
        if (kr > 0.0) e += 0.5 * dot3(h + 3, h + 3) / kr;
    }
    return e;
}

/* The contact constants of a sphere pair from its stored record (M, Kn, Cn, R*, Cs); the rolling
 * radius is R*, the rolling inertia is set by the caller where rolling friction acts. */
static inline contact_in pair_in(const double *pk) {
    contact_in c;
    c.M = pk[0];
    c.kn = pk[1];
    c.cn = pk[2];
    c.rstar = pk[3];
    c.cs = pk[4];
    c.ks = pk[5];
    c.kv = pk[6];
    c.kg = pk[7];
    c.rr = c.rstar;
    c.ir = 0.0;
    c.slot = -1;
    return c;
}

static inline double body_inertia_inv(const bc_spheres *s, int64_t i) {
    /* inverse of I + m R^2 (rolling about the contact point); 0 for fixed spheres */
    if (s->inv_mass[i] == 0.0) return 0.0;
    return 1.0 / (1.0 / s->inv_inertia[i] + s->mass[i] * s->radius[i] * s->radius[i]);
}

void bc__pair_constants(const bc_system *sys, int64_t i, int64_t j, double *out) {
    const bc_spheres *s = &sys->s;
    double imi = s->inv_mass[i], imj = s->inv_mass[j];
    double M = (imi + imj) > 0.0 ? 1.0 / (imi + imj) : 0.0;
    double ki = s->kbody[i], kj = s->kbody[j];
    double kn = 2.0 * ki * kj / (ki + kj);
    const bc_pair *pr = sys->pp + (int64_t)s->mat[i] * sys->p.nmat + s->mat[j];
    out[0] = M;
    out[1] = kn;
    linear_dashpots(pr, M, kn, sys->p.dt, out + 2, out + 5, out + 4, out + 6, out + 7);
    out[3] = s->radius[i] * s->radius[j] / (s->radius[i] + s->radius[j]);
}

static void record_error(bc_system *sys, int code, int64_t particle, double value, int *err) {
#pragma omp critical(bc_error)
    {
        if (*err == 0 || particle < sys->err_particle) {
            *err = code;
            sys->err_particle = particle;
            sys->err_value = value;
        }
    }
}

/* The force on i and the torques on i and j [N, N m] that complete the linear contact of
 * spheres i, j (positions, velocities, spins, radii) that ended during this step
 * (exit_forces); the lever arms are the radii (the overlap is gone). */
static __attribute__((noinline)) void pair_exit(const bc_system *sys, const bc_pair *pr,
                                                const double *pk, const double *xi,
                                                const double *vi, const double *wi, double ri,
                                                const double *xj, const double *vj,
                                                const double *wj, double rj, const double *xs,
                                                double *fi, double *ti, double *tj) {
    double d[3] = {xj[0] - xi[0], xj[1] - xi[1], xj[2] - xi[2]};
    double dist = sqrt(dot3(d, d));
    double n[3] = {d[0] / dist, d[1] / dist, d[2] / dist};
    double a[3], b[3], vrel[3];
    cross3(wi, n, a);
    cross3(wj, n, b);
    for (int q = 0; q < 3; q++) vrel[q] = vi[q] - vj[q] + ri * a[q] + rj * b[q];
    exit_forces(pr, pk[1], pk[2], pk[5], pk[4], pk[7], xs, n, vrel, ri + rj - dist,
                sys->p.dt, fi);
    double nxf[3];
    cross3(n, fi, nxf);
    for (int q = 0; q < 3; q++) { ti[q] = ri * nxf[q]; tj[q] = rj * nxf[q]; }
}

/* What sphere j receives from pair k (force -fi, torque tj), added to j's reverse sum; the
 * force on i is also stored (o: pf) when keep_pf, for the contact export. */
static inline __attribute__((always_inline)) void
deliver_to_j(double *o, double *rev, int keep_pf, int64_t j, const double *fi, const double *tj) {
    if (keep_pf)
        for (int q = 0; q < 3; q++) o[q] = fi[q];
    double *r = rev + 6 * j;
    for (int q = 0; q < 3; q++) { r[q] -= fi[q]; r[3 + q] += tj[q]; }
}

/* A pair evaluated ahead of the pass (bc__forces): its force on i in o (pf), its torques on
 * i and j in ot (ptq), for i's pass and j's owner. */
static inline __attribute__((always_inline)) void
store_ahead(double *o, double *ot, const double *fi, const double *ti, const double *tj) {
    for (int q = 0; q < 3; q++) { o[q] = fi[q]; ot[q] = ti[q]; ot[3 + q] = tj[q]; }
}

/* How pair_forces_k runs over sphere i's list (a constant at each call). */
#define PASS_ALL 0     /* every pair: the one pass of one thread */
#define PASS_BLOCK 1   /* the pairs with j < jcut, the others' results taken from the store */
#define PASS_AHEAD 2   /* only the pairs with j >= jcut (the list's tail), results stored */

/* Sphere-sphere pairs of sphere i's list; the force and torque on i are summed (in the list's
 * order) into F, T. What j receives goes straight into j's reverse sum rev[j] (j > i is
 * finished later in the same pass), and is stored with the pair (pf) when keep_pf. With
 * several threads (bc__forces) the pairs that reach a later thread's block (j >= jcut) are
 * evaluated ahead (PASS_AHEAD: force on i and torque on j stored in pf, torque on i in ptq,
 * pact 0 marking a pair with nothing), and the block's pass (PASS_BLOCK) takes their force
 * and torque on i in their place of the order (j's owner adds j's part). Every thread count
 * thus adds the same terms in the same order. */
/* What the pair loop reads through sys, read once for a pass over a block of spheres (the
 * stores of the loop, pact being a byte array, would otherwise make the compiler reload all
 * of it after each of them). */
typedef struct {
    const double *x, *v, *w, *rad, *pkon;
    const int32_t *nbj, *mat;
    const int64_t *nb_start;
    double *ph, *pf, *ptq;
    uint8_t *pact;
    const uint8_t *pbond;
    const bc_pair *pp;
    int64_t pks;
    int32_t nmat;
    int hs, lean;
    int slot0;   /* spheres alike (pks 0): contact_law_k's slot test of the one record */
    double max_overlap;
} pair_ctx;

static inline __attribute__((always_inline)) pair_ctx pair_ctx_of(const bc_system *sys,
                                                                   const int kind) {
    const bc_spheres *s = &sys->s;
    pair_ctx cx = {s->x, s->v, s->w, s->radius, sys->pk, sys->nb_j, s->mat, sys->nb_start,
                   sys->ph, sys->pf, sys->ptq, sys->pact, sys->pbond, sys->pp, sys->pks,
                   sys->p.nmat, kind == LAW_LINEAR_NR ? 3 : sys->hs, !sys->no_lean, -1,
                   sys->p.max_overlap};
    if (sys->pks == 0 && sys->pk) {
        const double dt = sys->p.dt;
        cx.slot0 = sys->pk[1] * dt * dt <= 0.25 * sys->pk[0];
    }
    return cx;
}

/* Entry k of sphere i's list (the body of pair_forces_k's loop): the force and torque on i
 * added to Fl, Tl, what j receives delivered (or, PASS_AHEAD, stored). */
static inline __attribute__((always_inline)) void
pair_entry_k(bc_system *sys, const pair_ctx *cx, int64_t i, int64_t k, const double *xi,
             const double *vi, const double *wi, double ri, const bc_pair *prow, int upd,
             int *err, double *rev, int keep_pf, double *Fl, double *Tl, int64_t jcut,
             const int kind, const int mode) {
    const bc_spheres *s = &sys->s;
    const double *restrict x = cx->x, *restrict v = cx->v, *restrict w = cx->w;
    const double *restrict rad = cx->rad;
    const int32_t *restrict nbj = cx->nbj;
    double *restrict ph = cx->ph, *restrict pf = cx->pf;
    uint8_t *restrict pact = cx->pact;
    const uint8_t *restrict pbond = cx->pbond;
    const double *restrict pkon = cx->pkon;
    const int64_t pks = cx->pks;
    const int onemat = cx->nmat == 1;
    const int32_t *restrict mat = cx->mat;
    const int hs = cx->hs;
    const double max_overlap = cx->max_overlap;
    const int lean = cx->lean;
    double *restrict ptq = cx->ptq;

    if (mode == PASS_BLOCK && nbj[k] >= jcut) {
        if (pact[k])
            for (int q = 0; q < 3; q++) { Fl[q] += pf[PF * k + q]; Tl[q] += ptq[6 * k + q]; }
        return;
    }
    /* a pair whose contact law a bond replaces is passed before its j is read (a bonded
     * scene can have almost every listed pair so) */
    if (pbond && pbond[k]) {
        if (pact[k]) {
            pact[k] = 0;
            if (upd) memset(ph + hs * k, 0, sizeof(double) * (size_t)hs);
        }
        return;
    }
    const int64_t j = nbj[k];
    double d[3] = {x[3 * j] - xi[0], x[3 * j + 1] - xi[1], x[3 * j + 2] - xi[2]};
    double d2 = dot3(d, d);
    const double rj = rad[j];
    double rs = ri + rj;
    if (d2 >= rs * rs || d2 == 0.0) {
        if (pact[k]) {
            /* a contact that ended in this step: the linear dashpot's missing part, along
             * n (no torque), summed like a contact force; pact 2 lets the gather take it */
            if (upd && pact[k] == 1 && d2 > 0.0 && (kind == LAW_LINEAR_NR ||
                                                   sys->p.law == BC_LAW_LINEAR)) {
                double fi[3], ti[3], tj[3];
                pair_exit(sys, prow + mat[j], pkon + pks * k, xi, vi, wi, ri, x + 3 * j,
                          v + 3 * j, w + 3 * j, rj, ph + hs * k, fi, ti, tj);
                if (mode == PASS_AHEAD) {
                    store_ahead(pf + PF * k, ptq + 6 * k, fi, ti, tj);
                } else {
                    for (int q = 0; q < 3; q++) { Fl[q] += fi[q]; Tl[q] += ti[q]; }
                    deliver_to_j(pf + PF * k, rev, keep_pf, j, fi, tj);
                }
                pact[k] = 2;
            } else {
                pact[k] = 0;
            }
            if (upd) memset(ph + hs * k, 0, sizeof(double) * (size_t)hs);
        }
        return;
    }
    double dist = sqrt(d2);
    double id = 1.0 / dist;
    double n[3] = {d[0] * id, d[1] * id, d[2] * id};
    double delta = rs - dist;
    double rmin = ri < rj ? ri : rj;
    if (delta > max_overlap * rmin) record_error(sys, BC_ERR_OVERLAP, i, delta / rmin, err);
    const int rigid = kind == LAW_ANY && sys->p.lever_arm == BC_ARM_RIGID;
    double ai = rigid ? ri : ri - 0.5 * delta, aj = rigid ? rj : rj - 0.5 * delta;
    const double *wj = w + 3 * j;
    double wxn_i[3], wxn_j[3];
    cross3(wi, n, wxn_i);
    cross3(wj, n, wxn_j);
    double vrel[3], wrel[3];
    for (int q = 0; q < 3; q++) {
        vrel[q] = vi[q] - v[3 * j + q] + ai * wxn_i[q] + aj * wxn_j[q];
        wrel[q] = wi[q] - wj[q];
    }
    contact_in c = pair_in(pkon + pks * k);
    if (pks == 0) c.slot = cx->slot0;
    const bc_pair *pr0 = onemat ? prow : prow + mat[j];
    if (kind == LAW_ANY && pr0->mur > 0.0) {
        double iri = body_inertia_inv(s, i), irj = body_inertia_inv(s, j);
        c.ir = 1.0 / (iri + irj);
    }
    double fn, ft[3], mr[3];
    const lag_src ls = {i, j, ai, aj};
    if (kind == LAW_LINEAR_NR && pact[k] == 1 && lean) {
        contact_law_k(sys, pr0, &c, n, delta, vrel, wrel, ph + hs * k, upd, 0.0, ls, &fn,
                      ft, mr, kind, 1);
    } else {
        const double on = (upd && pact[k] != 1)
                              ? onset_fraction(delta, dot3(vrel, n), sys->p.dt) : 0.0;
        contact_law_k(sys, pr0, &c, n, delta, vrel, wrel, ph + hs * k, upd, on, ls, &fn,
                      ft, mr, kind, 0);
    }
    double nxf[3], fi[3], tj[3];
    cross3(n, ft, nxf);
    if (mode == PASS_AHEAD) {
        double ti[3];
        for (int q = 0; q < 3; q++) {
            fi[q] = -fn * n[q] + ft[q];
            tj[q] = kind == LAW_LINEAR_NR ? aj * nxf[q] : aj * nxf[q] - mr[q];
            ti[q] = kind == LAW_LINEAR_NR ? ai * nxf[q] : ai * nxf[q] + mr[q];
        }
        store_ahead(pf + PF * k, ptq + 6 * k, fi, ti, tj);
    } else {
        for (int q = 0; q < 3; q++) {
            fi[q] = -fn * n[q] + ft[q];
            tj[q] = kind == LAW_LINEAR_NR ? aj * nxf[q] : aj * nxf[q] - mr[q];
            Fl[q] += fi[q];
            Tl[q] += kind == LAW_LINEAR_NR ? ai * nxf[q] : ai * nxf[q] + mr[q];
        }
        deliver_to_j(pf + PF * k, rev, keep_pf, j, fi, tj);
    }
    pact[k] = 1;
}

static inline __attribute__((always_inline)) void
pair_forces_k(bc_system *sys, const pair_ctx *cx, int64_t i, int upd, int *err, double *rev,
              int keep_pf, double *F, double *T, int64_t jcut, const int kind, const int mode) {
    const double *restrict x = cx->x, *restrict v = cx->v, *restrict w = cx->w;
    const int32_t *restrict nbj = cx->nbj;
    const int onemat = cx->nmat == 1;
    const bc_pair *prow = onemat ? cx->pp : cx->pp + (int64_t)cx->mat[i] * cx->nmat;
    const double xi[3] = {x[3 * i], x[3 * i + 1], x[3 * i + 2]};
    const double vi[3] = {v[3 * i], v[3 * i + 1], v[3 * i + 2]};
    const double wi[3] = {w[3 * i], w[3 * i + 1], w[3 * i + 2]};
    const double ri = cx->rad[i];
    double Fl[3] = {0.0, 0.0, 0.0}, Tl[3] = {0.0, 0.0, 0.0};
    const int64_t kend = cx->nb_start[i + 1];
    int64_t kbeg = cx->nb_start[i];
    if (mode == PASS_AHEAD) {   /* the lists are sorted by j: the pairs j >= jcut are the tail */
        while (kbeg < kend && nbj[kbeg] < jcut) kbeg++;
    }
    for (int64_t k = kbeg; k < kend; k++)
        pair_entry_k(sys, cx, i, k, xi, vi, wi, ri, prow, upd, err, rev, keep_pf, Fl, Tl, jcut,
                     kind, mode);
    if (mode != PASS_AHEAD)
        for (int q = 0; q < 3; q++) { F[q] = Fl[q]; T[q] = Tl[q]; }
}

double bc__pair_energy(const bc_system *sys) {
    const bc_spheres *s = &sys->s;
    const int hs = sys->hs;
    double e = 0.0;
    for (int64_t i = 0; i < s->n && sys->nb_start; i++)
        for (int64_t k = sys->nb_start[i]; k < sys->nb_start[i + 1]; k++) {
            if (sys->pact[k] != 1) continue;
            const int64_t j = sys->nb_j[k];
            double d[3] = {s->x[3 * j] - s->x[3 * i], s->x[3 * j + 1] - s->x[3 * i + 1],
                           s->x[3 * j + 2] - s->x[3 * i + 2]};
            double delta = s->radius[i] + s->radius[j] - sqrt(dot3(d, d));
            contact_in c = pair_in(sys->pk + sys->pks * k);
            const bc_pair *pr = sys->pp + (int64_t)s->mat[i] * sys->p.nmat + s->mat[j];
            e += contact_energy(sys, pr, &c, delta, sys->ph + hs * k);
        }
    return e;
}

typedef struct {
    int32_t wall;
    int32_t type;
    int64_t key;
    double q[3];
    double nrm[3];  /* from the wall towards the sphere centre */
    double dist;
} wcand;

#define MAXCAND 64

/* A contact of sphere i with wall wi (feature key: the triangle of a mesh) held at the last
 * step and not found in this one: if it ended during the step, the force and torque that
 * complete it (exit_forces) are added to F, T. (They are not in the wall's force record: the
 * slot is gone; a force of order Cn vn/2 for one step.) */
static __attribute__((noinline)) void wall_exit(const bc_system *sys, int64_t i, int32_t wi,
                                                int64_t key, const double *xs, double *F,
                                                double *T) {
    const bc_spheres *s = &sys->s;
    const bc_wall *wl = sys->walls + wi;
    const double *off = sys->wall_off + 3 * wi;
    const double *xi = s->x + 3 * i;
    const double ri = s->radius[i];
    double n[3], dist;
    if (wl->type == BC_WALL_PLANE) {
        double rel[3] = {xi[0] - wl->point[0] - off[0], xi[1] - wl->point[1] - off[1],
                         xi[2] - wl->point[2] - off[2]};
        dist = dot3(rel, wl->normal);
        for (int q = 0; q < 3; q++) n[q] = -wl->normal[q];
    } else {
        if (key < 0 || key >= sys->ntri) return;
        double v[9], q3[3];
        for (int q = 0; q < 9; q++) v[q] = sys->tri[9 * key + q] + off[q % 3];
        bc__closest_on_triangle(xi, v, v + 3, v + 6, q3);
        double dv[3] = {xi[0] - q3[0], xi[1] - q3[1], xi[2] - q3[2]};
        dist = sqrt(dot3(dv, dv));
        if (!(dist > 0.0)) return;
        for (int q = 0; q < 3; q++) n[q] = -dv[q] / dist;
    }
    const double delta = ri - dist;
    if (delta > 0.0) return;   /* still overlapping: dropped for another reason */
    const bc_pair *pr = sys->pw + (int64_t)s->mat[i] * sys->p.nmat + wl->mat;
    double kw = wl->k_const > 0.0 ? wl->k_const : wl->k_per_radius * ri;
    const double kn = 2.0 * s->kbody[i] * kw / (s->kbody[i] + kw);
    double cn, ks, cs, kv, kg;
    linear_dashpots(pr, s->mass[i], kn, sys->p.dt, &cn, &ks, &cs, &kv, &kg);
    const double *vw = sys->wall_vel + 3 * wi;
    double wxn[3], vrel[3], fi[3], nxf[3];
    cross3(s->w + 3 * i, n, wxn);
    for (int q = 0; q < 3; q++) vrel[q] = s->v[3 * i + q] + ri * wxn[q] - vw[q];
    exit_forces(pr, kn, cn, ks, cs, kg, xs, n, vrel, delta, sys->p.dt, fi);
    cross3(n, fi, nxf);
    for (int q = 0; q < 3; q++) { F[q] += fi[q]; T[q] += ri * nxf[q]; }
}

/* Wall contacts of sphere i; adds their force and torque to F, T. */
static void wall_forces(bc_system *sys, int64_t i, int upd, double *F, double *T, int *err,
                        dash_cache *dc) {
    const bc_spheres *s = &sys->s;
    const int32_t nslot = sys->p.nslot;
    /* i's slots in the pool: as many as it can have contacts (neighbor.c pool_wall_slots) */
    const int64_t s0 = sys->ws_start[i];
    const int32_t cap = (int32_t)(sys->ws_start[i + 1] - s0);
    if (cap == 0) return;
    int32_t *sw = sys->sw + s0;
    int64_t *sk = sys->sk + s0;
    double *sh = sys->sh + SH * s0;
    double *sf = sys->sf + SF * s0;
    const double *xi = s->x + 3 * i;
    const double ri = s->radius[i];
    const uint64_t pm = sys->nplanes > 64 ? ~(uint64_t)0 : sys->pmask[i];
    if (pm == 0 && sys->mc_start[i] == sys->mc_start[i + 1] && sw[0] < 0) return;
    wcand cand[MAXCAND];
    int nc = 0;
    if (s->inv_mass[i] != 0.0) {
        for (int32_t p = 0; p < sys->nplanes; p++) {
            if (p < 64 && !(pm >> p & 1)) continue;
            const int32_t wi = sys->planes[p];
            const bc_wall *wl = sys->walls + wi;
            const double *off = sys->wall_off + 3 * wi;
            double rel[3] = {xi[0] - wl->point[0] - off[0], xi[1] - wl->point[1] - off[1],
                             xi[2] - wl->point[2] - off[2]};
            double ds = dot3(rel, wl->normal);
            if (ds >= ri) continue;
            if (nc == MAXCAND) { record_error(sys, BC_ERR_WALL_SLOTS, i, (double)nc, err); break; }
            wcand *c = cand + nc++;
            c->wall = wi;
            c->type = 0;
            c->key = 0;
            for (int q = 0; q < 3; q++) {
                c->q[q] = xi[q] - ds * wl->normal[q];
                c->nrm[q] = wl->normal[q];
            }
            c->dist = ds;
        }
        for (int64_t m = sys->mc_start[i]; m < sys->mc_start[i + 1]; m++) {
            const int32_t t = sys->mc_tri[m];
            const int32_t wi = sys->tri_wall[t];
            const double *off = sys->wall_off + 3 * wi;
            double v[9];
            for (int q = 0; q < 9; q++) v[q] = sys->tri[9 * t + q] + off[q % 3];
            double q[3];
            int type = bc__closest_on_triangle(xi, v, v + 3, v + 6, q);
            double dv[3] = {xi[0] - q[0], xi[1] - q[1], xi[2] - q[2]};
            double d2 = dot3(dv, dv);
            if (d2 >= ri * ri) continue;
            double dist = sqrt(d2);
            double nrm[3];
            if (dist > 1e-12 * ri) {
                for (int a = 0; a < 3; a++) nrm[a] = dv[a] / dist;
            } else {
                double e1[3] = {v[3] - v[0], v[4] - v[1], v[5] - v[2]};
                double e2[3] = {v[6] - v[0], v[7] - v[1], v[8] - v[2]};
                cross3(e1, e2, nrm);
                double l = sqrt(dot3(nrm, nrm));
                for (int a = 0; a < 3; a++) nrm[a] /= l;
            }
            /* insertion by distance, so the closest feature of a mesh is seen first */
            if (nc == MAXCAND) { record_error(sys, BC_ERR_WALL_SLOTS, i, (double)nc, err); break; }
            int pos = nc++;
            while (pos > 0 && cand[pos - 1].wall == wi && cand[pos - 1].dist > dist) {
                cand[pos] = cand[pos - 1];
                pos--;
            }
            wcand *c = cand + pos;
            c->wall = wi;
            c->type = type;
            c->key = t;
            memcpy(c->q, q, sizeof q);
            memcpy(c->nrm, nrm, sizeof nrm);
            c->dist = dist;
        }
    }
    /* one contact per touched feature region of a mesh: an edge or vertex contact is dropped
     * when its point lies on (or behind) the tangent plane of a closer accepted contact of the
     * same mesh, which removes duplicates at shared edges and vertices of coplanar or convex
     * neighbours; a face contact duplicating an accepted one at the same point is dropped. */
    int keep[MAXCAND];
    const double tol = 1e-9 * ri;
    int nk = 0;
    for (int a = 0; a < nc; a++) {
        int ok = 1;
        for (int b = 0; b < nk && ok; b++) {
            const wcand *A = cand + keep[b], *C = cand + a;
            if (A->wall != C->wall || sys->walls[C->wall].type != BC_WALL_MESH) continue;
            double dq[3] = {C->q[0] - A->q[0], C->q[1] - A->q[1], C->q[2] - A->q[2]};
            if (C->type == 0) {
                if (dot3(dq, dq) <= tol * tol && dot3(C->nrm, A->nrm) > 1.0 - 1e-9) ok = 0;
            } else if (dot3(dq, A->nrm) <= tol) {
                ok = 0;
            }
        }
        if (ok) keep[nk++] = a;
    }
    if (nk > nslot) {
        record_error(sys, BC_ERR_WALL_SLOTS, i, (double)nk, err);
        nk = nslot;
    }
    if (nk > cap) nk = cap;   /* never: every contact is one of the cap >= min(nslot, ...) candidates */
    /* match the new contacts with the old slots: same wall and feature first, then any old
     * contact of the same wall (a sphere rolling from one triangle onto the next keeps its
     * springs) */
    double oh[BC_MAX_WALL_SLOTS * SH];
    int32_t ow[BC_MAX_WALL_SLOTS];
    int64_t okey[BC_MAX_WALL_SLOTS];
    int used[BC_MAX_WALL_SLOTS] = {0};
    /* slots are filled from the front, so the used ones are a prefix */
    int no = 0;
    while (no < cap && sw[no] >= 0) no++;
    if (no == 0 && nk == 0) return;
    for (int a = 0; a < no; a++) {
        ow[a] = sw[a];
        okey[a] = sk[a];
        memcpy(oh + SH * a, sh + SH * a, sizeof(double) * SH);
    }
    int src[MAXCAND];
    for (int a = 0; a < nk; a++) {
        src[a] = -1;
        const wcand *C = cand + keep[a];
        for (int b = 0; b < no; b++)
            if (!used[b] && ow[b] == C->wall && okey[b] == C->key) { src[a] = b; used[b] = 1; break; }
    }
    for (int a = 0; a < nk; a++) {
        if (src[a] >= 0) continue;
        const wcand *C = cand + keep[a];
        for (int b = 0; b < no; b++)
            if (!used[b] && ow[b] == C->wall) { src[a] = b; used[b] = 1; break; }
    }
    const int32_t nmat = sys->p.nmat;
    if (upd && sys->p.law == BC_LAW_LINEAR)
        for (int b = 0; b < no; b++)
            if (!used[b]) wall_exit(sys, i, ow[b], okey[b], oh + SH * b, F, T);
    for (int a = 0; a < nk; a++) {
        const wcand *C = cand + keep[a];
        const bc_wall *wl = sys->walls + C->wall;
        double h[SH] = {0, 0, 0, 0, 0, 0};
        if (src[a] >= 0) memcpy(h, oh + SH * src[a], sizeof h);
        double n[3] = {-C->nrm[0], -C->nrm[1], -C->nrm[2]};
        double delta = ri - C->dist;
        if (delta > sys->p.max_overlap * ri) record_error(sys, BC_ERR_OVERLAP, i, delta / ri, err);
        double ai = sys->p.lever_arm == BC_ARM_RIGID ? ri : (C->dist > 0.0 ? C->dist : 0.0);
        double wxn[3];
        cross3(s->w + 3 * i, n, wxn);
        const double *vw = sys->wall_vel + 3 * C->wall;
        double vrel[3];
        for (int q = 0; q < 3; q++) vrel[q] = s->v[3 * i + q] + ai * wxn[q] - vw[q];
        const bc_pair *pr = sys->pw + (int64_t)s->mat[i] * nmat + wl->mat;
        contact_in c;
        c.M = s->mass[i];
        double kw = wl->k_const > 0.0 ? wl->k_const : wl->k_per_radius * ri;
        c.kn = 2.0 * s->kbody[i] * kw / (s->kbody[i] + kw);
        c.rstar = ri;
        c.cn = c.cs = c.ks = 0.0;
        c.kv = c.kg = 1.0;
        if (sys->p.law == BC_LAW_LINEAR)
            linear_dashpots_c(dc, pr, c.M, c.kn, sys->p.dt, &c.cn, &c.ks, &c.cs, &c.kv, &c.kg);
        c.rr = ri;
        c.ir = pr->mur > 0.0 ? 1.0 / body_inertia_inv(s, i) : 0.0;
        c.slot = -1;
        double fn, ft[3], mr[3];
        const double on = (upd && src[a] < 0) ? onset_fraction(delta, dot3(vrel, n), sys->p.dt)
                                              : 0.0;
        const lag_src ls = {i, -1, ai, 0.0};
        /* the linear law without rolling friction in its own copy (the pair loop's kind: the
         * same operations), and the lean one for a contact held since the last step */
        if (sys->p.law == BC_LAW_LINEAR && !(pr->mur > 0.0)) {
            if (src[a] >= 0 && !sys->no_lean)
                contact_law_k(sys, pr, &c, n, delta, vrel, s->w + 3 * i, h, upd, 0.0, ls, &fn,
                              ft, mr, LAW_LINEAR_NR, 1);
            else
                contact_law_k(sys, pr, &c, n, delta, vrel, s->w + 3 * i, h, upd, on, ls, &fn,
                              ft, mr, LAW_LINEAR_NR, 0);
        } else {
            contact_law(sys, pr, &c, n, delta, vrel, s->w + 3 * i, h, upd, on, &ls, &fn, ft, mr);
        }
        double nxf[3];
        cross3(n, ft, nxf);
        double *o = sf + SF * a;
        for (int q = 0; q < 3; q++) {
            o[q] = -fn * n[q];
            o[3 + q] = ft[q];
            o[6 + q] = C->q[q];
            F[q] += o[q] + ft[q];
            T[q] += ai * nxf[q] + mr[q];
        }
        o[9] = contact_energy(sys, pr, &c, delta, h);
        sw[a] = C->wall;
        sk[a] = C->key;
        memcpy(sh + SH * a, h, sizeof h);
    }
    for (int a = nk; a < no; a++) {
        sw[a] = -1;
        sk[a] = 0;
        memset(sh + SH * a, 0, sizeof(double) * SH);
    }
}

/* Sphere i's total from its own-pair sum (F, T) and reverse sum R: gravity and external force,
 * bonds, walls; stored in f, t; then (kick) the closing half kick. Returns 0 if i's state is not
 * finite. */
typedef struct {   /* what finish reads through sys, read once for a block (as pair_ctx) */
    const double *mass, *fext, *inv_mass, *inv_inertia, *x;
    double *v, *w, *f, *t;
    const int64_t *ws_start;
    const int32_t *body;
    int64_t nbonds;
    double g[3], hdt, alpha;
} fin_ctx;

static inline __attribute__((always_inline)) fin_ctx fin_ctx_of(const bc_system *sys) {
    const bc_spheres *s = &sys->s;
    fin_ctx fx = {s->mass, s->fext, s->inv_mass, s->inv_inertia, s->x, s->v, s->w, s->f, s->t,
                  sys->ws_start, sys->b.body, sys->bd.n,
                  {sys->p.gravity[0], sys->p.gravity[1], sys->p.gravity[2]},
                  0.5 * sys->p.dt, sys->p.local_damping};
    return fx;
}

static inline __attribute__((always_inline)) int
finish(bc_system *sys, const fin_ctx *fx, int64_t i, const double *own, const double *R, int upd,
       int kick, int *err, dash_cache *dc) {
    double F[3], T[3];
    const double m = fx->mass[i];
    for (int q = 0; q < 3; q++) {
        F[q] = m * fx->g[q] + fx->fext[3 * i + q];
        F[q] += own[q];
        F[q] += R[q];
        T[q] = own[3 + q];
        T[q] += R[3 + q];
    }
    if (fx->nbonds) bc__bond_sum(sys, i, F, T);
    /* most spheres touch no wall: decide that before paying for the call */
    if (fx->ws_start[i + 1] != fx->ws_start[i]) wall_forces(sys, i, upd, F, T, err, dc);
    double chk = 0.0;
    const int member = fx->body && fx->body[i] >= 0;   /* moves with its body */
    double *v = fx->v, *w = fx->w;
    if (kick && !member) {
        const double hdt = fx->hdt, alpha = fx->alpha;
        const double im = fx->inv_mass[i], ii = fx->inv_inertia[i];
        if (alpha == 0.0) {
            for (int q = 0; q < 3; q++) {
                v[3 * i + q] += hdt * F[q] * im;
                w[3 * i + q] += hdt * T[q] * ii;
            }
        } else {
            for (int q = 0; q < 3; q++) {
                const int64_t k = 3 * i + q;
                v[k] += hdt * bc__damped(F[q], v[k], alpha) * im;
                w[k] += hdt * bc__damped(T[q], w[k], alpha) * ii;
            }
        }
    }
    for (int q = 0; q < 3; q++) {
        const int64_t k = 3 * i + q;
        fx->f[k] = F[q];
        fx->t[k] = T[q];
        chk += fx->x[k] + v[k] + w[k] + F[q];
    }
    return isfinite(chk);
}

/* The lean law over a batch of pairs, lane by lane (bc_set_simd): the pairs of a group of
 * spheres that touch since the last step (linear law, no rolling friction, the history
 * updated) are gathered into the arrays of a lane_batch, the law's common path runs over them
 * in one loop the compiler vectorises (two lanes at the x86-64-v2 baseline, four with AVX2),
 * and the results are summed and delivered in the list's order (block_pass_lanes_k). Each lane
 * runs the operations of contact_law_k's lean path in the same order (IEEE operations and
 * square roots are lane-independent, and -ffp-contract=off keeps them unfused), its branches
 * as selects of both sides, so the results are bitwise the scalar law's: tests/test_lean_path.py
 * checks every path (lanes at either width, scalar lean, general law) against the others. A
 * lane whose slot needs the integral (capped_integral) or whose overlap is an error is flagged
 * and evaluated again by the scalar code from the untouched history (3.6 % of the lanes in
 * S1); a slipping lane is finished in the lanes, its lag factor (slip_kl) in the sum pass. */
#define LANES 64   /* list entries (and spheres) of a group, at most as many lanes: 22 KiB a batch */
typedef struct {
    double dx[LANES], dy[LANES], dz[LANES], d2[LANES], ri[LANES], rj[LANES];
    long i3[LANES], j3[LANES], k3[LANES];   /* 3 i, 3 j, 3 k: where the loop reads v, w, h */
    /* per lane where the pairs differ (pair records or several materials) */
    double kn[LANES], cn[LANES], ks[LANES], cs[LANES], kg[LANES], kv[LANES], mu[LANES];
    long slot[LANES];
    /* results: force on i, torques on i and j, the new history, the flag (1: the scalar law
     * again; 2: slipping, the element's update waits for its lag factor, slip_kl) and what
     * that update needs: the normal, the lever arms, the rotated history, the capped force,
     * the element's stiffness plus dashpot rate */
    double fx[LANES], fy[LANES], fz[LANES], tix[LANES], tiy[LANES], tiz[LANES];
    double tjx[LANES], tjy[LANES], tjz[LANES], ox[LANES], oy[LANES], oz[LANES];
    long flag[LANES];
    double nx[LANES], ny[LANES], nz[LANES], ai[LANES], aj[LANES];
    double rx[LANES], ry[LANES], rz[LANES], gx[LANES], gy[LANES], gz[LANES];
    double cap[LANES], den[LANES];
} __attribute__((aligned(64))) lane_batch;

typedef struct {
    double dt, max_overlap, kn, cn, ks, cs, kg, kv, mu;
    long slot;
    const double *v, *w, *h;
} lane_const;

/* The lanes' loop is compiled without trapping math: the compiler sinks an operation that only
 * one side of a select uses into that side, and would then not run it for every lane, as it
 * might raise a floating-point flag (the flags are never read; the values are IEEE's either
 * way). */
#pragma GCC push_options
#pragma GCC optimize("no-trapping-math")
/* uni: the constants of cc for every lane; lagv: a slipping lane may need slip_kl (kv < 1
 * somewhere), so the update's inputs are stored. */
static inline __attribute__((always_inline)) void lanes_law_k(lane_batch *restrict B, int nl,
                                                              const lane_const *cc,
                                                              const int uni, const int lagv) {
    const double dt = cc->dt, max_overlap = cc->max_overlap;
    const double *restrict v = cc->v, *restrict w = cc->w, *restrict ph = cc->h;
#pragma omp simd
    for (int l = 0; l < nl; l++) {
        const double kn = uni ? cc->kn : B->kn[l], cn = uni ? cc->cn : B->cn[l];
        const double ks = uni ? cc->ks : B->ks[l], cs = uni ? cc->cs : B->cs[l];
        const double kg = uni ? cc->kg : B->kg[l], mu = uni ? cc->mu : B->mu[l];
        const double kv = uni ? cc->kv : B->kv[l];
        const long slot = uni ? cc->slot : B->slot[l];
        /* pair_entry_k: the normal, the overlap, the lever arms, vrel */
        const double dist = sqrt(B->d2[l]), id = 1.0 / dist;
        const double n0 = B->dx[l] * id, n1 = B->dy[l] * id, n2 = B->dz[l] * id;
        const double ri = B->ri[l], rj = B->rj[l];
        const double rs = ri + rj, delta = rs - dist;
        const double rmin = ri < rj ? ri : rj;
        const long over = delta > max_overlap * rmin;
        const double ai = ri - 0.5 * delta, aj = rj - 0.5 * delta;
        const long i3 = B->i3[l], j3 = B->j3[l], k3 = B->k3[l];
        const double wi0 = w[i3], wi1 = w[i3 + 1], wi2 = w[i3 + 2];
        const double wj0 = w[j3], wj1 = w[j3 + 1], wj2 = w[j3 + 2];
        const double ci0 = wi1 * n2 - wi2 * n1, ci1 = wi2 * n0 - wi0 * n2, ci2 = wi0 * n1 - wi1 * n0;
        const double cj0 = wj1 * n2 - wj2 * n1, cj1 = wj2 * n0 - wj0 * n2, cj2 = wj0 * n1 - wj1 * n0;
        const double vr0 = v[i3] - v[j3] + ai * ci0 + aj * cj0;
        const double vr1 = v[i3 + 1] - v[j3 + 1] + ai * ci1 + aj * cj1;
        const double vr2 = v[i3 + 2] - v[j3 + 2] + ai * ci2 + aj * cj2;
        /* contact_law_k, lean: normal force, history rotated and grown, trial force */
        const double vn = vr0 * n0 + vr1 * n1 + vr2 * n2;
        const double vt0 = vr0 - vn * n0, vt1 = vr1 - vn * n1, vt2 = vr2 - vn * n2;
        const double fn = kn * delta + cn * vn;
        const double gdt = kg * dt;
        const double h0 = ph[k3], h1 = ph[k3 + 1], h2 = ph[k3 + 2];
        /* rotate_into_plane, both branches of its factor computed and selected */
        const double hn = h0 * n0 + h1 * n1 + h2 * n2;
        const double l0 = h0 * h0 + h1 * h1 + h2 * h2;
        const double eps = hn * hn / l0;
        const double sser = 1.0 + eps * (0.5 + 0.375 * eps), sq = 1.0 / sqrt(1.0 - eps);
        const double sc = eps < 1e-4 ? sser : (eps < 1.0 ? sq : 0.0);
        const int rot = !(hn == 0.0);
        const double r0 = (h0 - hn * n0) * sc, r1 = (h1 - hn * n1) * sc, r2 = (h2 - hn * n2) * sc;
        const double x0 = rot ? r0 : h0, x1 = rot ? r1 : h1, x2 = rot ? r2 : h2;
        const double xs0 = x0 + vt0 * gdt, xs1 = x1 + vt1 * gdt, xs2 = x2 + vt2 * gdt;
        const double ft0 = -ks * xs0 - cs * vt0, ft1 = -ks * xs1 - cs * vt1,
                     ft2 = -ks * xs2 - cs * vt2;
        const double cap = mu * (fn > 0.0 ? fn : 0.0);
        const double f2 = ft0 * ft0 + ft1 * ft1 + ft2 * ft2;
        const long slip = f2 > cap * cap;
        /* the slot test: whether the slot integral is due (then the scalar law again) */
        const double tol = 2e-2 * cap;
        const double kgs = ks * kg, f1s = kgs * kgs * (vt0 * vt0 + vt1 * vt1 + vt2 * vt2) * dt * dt;
        const double b = dt * kn * vn;
        const double mb = mu * fabs(b);
        const double f1n = sqrt(f1s), fa = sqrt(f2);
        const double clo = mu * fn - 0.5 * mb, chi = mu * fn + 0.5 * mb;
        const long slow = (mu * fabs(b) <= tol) & (f1s <= tol * tol);
        const long kink = !(fa + 0.5 * f1n <= clo) & !((fa - 0.5 * f1n >= chi) & (clo >= 0.0));
        /* slip: the force scaled to the cap, the element stretched so that it carries kl of
         * the cap: kl = 1 here, the lanes that need slip_kl (kv < 1, cap > 0) finished in
         * block_pass_lanes_k */
        const double sf = cap / sqrt(f2);
        const double g0 = slip ? ft0 * sf : ft0, g1 = slip ? ft1 * sf : ft1,
                     g2 = slip ? ft2 * sf : ft2;
        const double den = ks + cs / gdt;
        const double y0 = x0 - (g0 + ks * x0) / den, y1 = x1 - (g1 + ks * x1) / den,
                     y2 = x2 - (g2 + ks * x2) / den;
        const long el = slip & (ks > 0.0);
        const long lag = lagv ? el & (kv < 1.0) & (cap > 0.0) : 0;
        B->flag[l] = (over | (slot & !slow & kink)) | (lag << 1);
        /* the pair's results (pair_entry_k) */
        B->fx[l] = -fn * n0 + g0;
        B->fy[l] = -fn * n1 + g1;
        B->fz[l] = -fn * n2 + g2;
        const double m0 = n1 * g2 - n2 * g1, m1 = n2 * g0 - n0 * g2, m2 = n0 * g1 - n1 * g0;
        B->tix[l] = ai * m0;
        B->tiy[l] = ai * m1;
        B->tiz[l] = ai * m2;
        B->tjx[l] = aj * m0;
        B->tjy[l] = aj * m1;
        B->tjz[l] = aj * m2;
        B->ox[l] = el ? y0 : xs0;
        B->oy[l] = el ? y1 : xs1;
        B->oz[l] = el ? y2 : xs2;
        if (lagv) {
            B->nx[l] = n0;
            B->ny[l] = n1;
            B->nz[l] = n2;
            B->ai[l] = ai;
            B->aj[l] = aj;
            B->rx[l] = x0;
            B->ry[l] = x1;
            B->rz[l] = x2;
            B->gx[l] = g0;
            B->gy[l] = g1;
            B->gz[l] = g2;
            B->cap[l] = cap;
            B->den[l] = den;
        }
    }
}

/* one instantiation of lanes_law_k per (uniform, damped) variant and per instruction set:
 * the same source, so the same operations in the same order (bitwise the same results) */
#define BC_LANES_VARIANT(name, attr, uni, damp)                                           \
    attr static void name(lane_batch *B, int nl, const lane_const *cc) {                \
        lanes_law_k(B, nl, cc, uni, damp);                                              \
    }
BC_LANES_VARIANT(lanes_uni, , 1, 1)
BC_LANES_VARIANT(lanes_uni0, , 1, 0)
BC_LANES_VARIANT(lanes_gen, , 0, 1)
#if defined(__x86_64__) && defined(__GNUC__)
#define BC_HAVE_AVX2 1
BC_LANES_VARIANT(lanes_uni_avx2, __attribute__((target("avx2"))), 1, 1)
BC_LANES_VARIANT(lanes_uni0_avx2, __attribute__((target("avx2"))), 1, 0)
BC_LANES_VARIANT(lanes_gen_avx2, __attribute__((target("avx2"))), 0, 1)
#endif
#pragma GCC pop_options

/* The lane width bc_set_simd asks for, as far as the processor has it: 2 (baseline), 4 (AVX2). */
int32_t bc__simd_width(const bc_system *sys) {
    if (sys->simd == 1) return 1;
#ifdef BC_HAVE_AVX2
    if (sys->simd == 0 && __builtin_cpu_supports("avx2")) return 4;
#endif
    return 2;
}

/* finish over the ng spheres i0, i0 + 1, ... of a group at once, for a scene without bonds,
 * clumps or local damping (kick on): group_sum the total (gravity, external force, own sum in
 * ot, reverse sum) into ot, then the caller's wall contacts, then group_kick the closing kick,
 * the stores, the reverse sums zeroed and ok[g] the finiteness test; each sphere's operations
 * are finish's, in its order (|chk| <= DBL_MAX is isfinite(chk)). Loops over spheres, which the
 * compiler vectorises. */
#include <float.h>
static inline __attribute__((always_inline)) void group_sum_k(const fin_ctx *restrict fx,
                                                              int64_t i0, int ng,
                                                              double *restrict ot,
                                                              const double *restrict rev) {
    const double *restrict mass = fx->mass, *restrict fext = fx->fext;
    const double g0 = fx->g[0], g1 = fx->g[1], g2 = fx->g[2];
#pragma omp simd
    for (int g = 0; g < ng; g++) {
        const int64_t i = i0 + g;
        const double m = mass[i];
        const double *R = rev + 6 * i;
        double *o = ot + 6 * g;
        double F0 = m * g0 + fext[3 * i], F1 = m * g1 + fext[3 * i + 1], F2 = m * g2 + fext[3 * i + 2];
        F0 += o[0];
        F1 += o[1];
        F2 += o[2];
        F0 += R[0];
        F1 += R[1];
        F2 += R[2];
        double T0 = o[3], T1 = o[4], T2 = o[5];
        T0 += R[3];
        T1 += R[4];
        T2 += R[5];
        o[0] = F0;
        o[1] = F1;
        o[2] = F2;
        o[3] = T0;
        o[4] = T1;
        o[5] = T2;
    }
}

static inline __attribute__((always_inline)) void group_kick_k(const fin_ctx *restrict fx,
                                                               int64_t i0, int ng,
                                                               const double *restrict ot,
                                                               double *restrict rev,
                                                               long *restrict ok) {
    const double *restrict im_ = fx->inv_mass, *restrict ii_ = fx->inv_inertia;
    const double *restrict x = fx->x;
    double *restrict v = fx->v, *restrict w = fx->w, *restrict f = fx->f, *restrict t = fx->t;
    const double hdt = fx->hdt;
#pragma omp simd
    for (int g = 0; g < ng; g++) {
        const int64_t i = i0 + g;
        const double im = im_[i], ii = ii_[i];
        const double *o = ot + 6 * g;
        double chk = 0.0;
        for (int q = 0; q < 3; q++) {
            const int64_t k = 3 * i + q;
            const double vk = v[k] + hdt * o[q] * im, wk = w[k] + hdt * o[3 + q] * ii;
            v[k] = vk;
            w[k] = wk;
            f[k] = o[q];
            t[k] = o[3 + q];
            chk += x[k] + vk + wk + o[q];
        }
        for (int q = 0; q < 6; q++) rev[6 * i + q] = 0.0;
        ok[g] = fabs(chk) <= DBL_MAX;
    }
}

static void group_sum(const fin_ctx *fx, int64_t i0, int ng, double *ot, const double *rev) {
    group_sum_k(fx, i0, ng, ot, rev);
}
static void group_kick(const fin_ctx *fx, int64_t i0, int ng, const double *ot, double *rev,
                       long *ok) {
    group_kick_k(fx, i0, ng, ot, rev, ok);
}
#ifdef BC_HAVE_AVX2
__attribute__((target("avx2"))) static void group_sum_avx2(const fin_ctx *fx, int64_t i0, int ng,
                                                           double *ot, const double *rev) {
    group_sum_k(fx, i0, ng, ot, rev);
}
__attribute__((target("avx2"))) static void group_kick_avx2(const fin_ctx *fx, int64_t i0,
                                                            int ng, const double *ot,
                                                            double *rev, long *ok) {
    group_kick_k(fx, i0, ng, ot, rev, ok);
}
#endif

/* pair_entry_k of the lean kind out of line, for the entries the lanes leave (onsets, ends,
 * stored block-crossing pairs, flagged lanes): rare, and inlined they cost the lanes' sum loop
 * its registers. */
static __attribute__((noinline)) void pair_entry_scalar(bc_system *sys, const pair_ctx *cx,
                                                        int64_t i, int64_t k, int *err,
                                                        double *rev, int keep_pf, double *Fl,
                                                        double *Tl, int64_t jcut, int mode) {
    const double *xi = cx->x + 3 * i, *vi = cx->v + 3 * i, *wi = cx->w + 3 * i;
    const bc_pair *prow = cx->nmat == 1 ? cx->pp : cx->pp + (int64_t)cx->mat[i] * cx->nmat;
    if (mode == PASS_BLOCK)
        pair_entry_k(sys, cx, i, k, xi, vi, wi, cx->rad[i], prow, 1, err, rev, keep_pf, Fl, Tl,
                     jcut, LAW_LINEAR_NR, PASS_BLOCK);
    else
        pair_entry_k(sys, cx, i, k, xi, vi, wi, cx->rad[i], prow, 1, err, rev, keep_pf, Fl, Tl,
                     jcut, LAW_LINEAR_NR, PASS_ALL);
}

/* block_pass_k's pass over [a, b) with the lean law in lanes (LAW_LINEAR_NR, history updated,
 * not PASS_AHEAD): groups of consecutive spheres whose lists hold at most LANES entries; a
 * group's touching pairs are gathered, run in lanes, then each sphere of the group in order
 * sums its list in the list's order (a lane's results, or the scalar pair_entry_k for every
 * other entry and for flagged lanes) and is finished. Every read of the law (positions,
 * velocities and spins of i and j, the history) happens before the group's first finish
 * changes anything: finish(i) kicks only i, whose pairs (i' <= i, i) are all in the group
 * or before it, as in the one-by-one pass. */
static inline __attribute__((always_inline)) void
block_pass_lanes_k(bc_system *sys, int64_t a, int64_t b, int kick, int keep_pf, double *rev,
                   int64_t jcut, int *err, int64_t *bad, const int mode, const int uni) {
    const int kind = LAW_LINEAR_NR;
    const pair_ctx cx = pair_ctx_of(sys, kind);
    const fin_ctx fx = fin_ctx_of(sys);
    dash_cache dc = {NULL, 0, 0, 0, 0, 0, 0, {0, 0, 0, 0, 0}};
    /* (not restrict: the scalar entries and the finishes write v, w, the history and pact
     * through other pointers) */
    const double *x = cx.x, *v = cx.v, *w = cx.w;
    const double *rad = cx.rad, *ph = cx.ph, *pkon = cx.pkon;
    const int32_t *nbj = cx.nbj;
    const int64_t *nbs = cx.nb_start;
    const uint8_t *pact = cx.pact;
    const uint8_t *pbond = cx.pbond;
    const int onemat = cx.nmat == 1;
    const double dt = sys->p.dt;
    lane_const cc = {dt, cx.max_overlap, 0, 0, 0, 0, 0, 0, 0, 0, v, w, ph};
    if (uni) {
        cc.kn = pkon[1];
        cc.cn = pkon[2];
        cc.cs = pkon[4];
        cc.ks = pkon[5];
        cc.kg = pkon[7];
        cc.kv = pkon[6];
        cc.mu = cx.pp->mu;
        cc.slot = cx.slot0 >= 0 ? cx.slot0 : pkon[1] * dt * dt <= 0.25 * pkon[0];
    }
    /* the one record's kv >= 1: no lane needs slip_kl */
    const int lagv = !uni || cc.kv < 1.0;
    void (*law)(lane_batch *, int, const lane_const *) =
        uni ? (lagv ? lanes_uni : lanes_uni0) : lanes_gen;
#ifdef BC_HAVE_AVX2
    if (bc__simd_width(sys) == 4)
        law = uni ? (lagv ? lanes_uni_avx2 : lanes_uni0_avx2) : lanes_gen_avx2;
#endif
    lane_batch B;
    /* finish a group at once (group_sum, group_kick) where nothing but walls joins the sums */
    const int grouped = kick && !fx.body && !fx.nbonds && fx.alpha == 0.0;
    double ot[6 * LANES];
    long okg[LANES];
    void (*gsum)(const fin_ctx *, int64_t, int, double *, const double *) = group_sum;
    void (*gkick)(const fin_ctx *, int64_t, int, const double *, double *, long *) = group_kick;
#ifdef BC_HAVE_AVX2
    if (bc__simd_width(sys) == 4) {
        gsum = group_sum_avx2;
        gkick = group_kick_avx2;
    }
#endif
    /* the group's entries with something to do, in the list's order: the pair evk, and its
     * lane or SCALAR; those of the group's s-th sphere end at evend[s] */
    int64_t evk[LANES];
    int16_t evc[LANES], evend[LANES];
    enum { SCALAR = -1 };
    int64_t i = a;
    while (i < b) {
        /* gather: the group [i, i1) */
        int ne = 0, nl = 0, nev = 0;
        int64_t i1 = i;
        while (i1 < b && i1 - i < LANES && ne + (nbs[i1 + 1] - nbs[i1]) <= LANES) {
            const double xi0 = x[3 * i1], xi1 = x[3 * i1 + 1], xi2 = x[3 * i1 + 2];
            const double ri = rad[i1];
            const bc_pair *prow = onemat ? cx.pp : cx.pp + (int64_t)cx.mat[i1] * cx.nmat;
            ne += (int)(nbs[i1 + 1] - nbs[i1]);
            for (int64_t k = nbs[i1]; k < nbs[i1 + 1]; k++) {
                const int64_t j = nbj[k];
                if ((mode == PASS_BLOCK && j >= jcut) || (!uni && pbond && pbond[k])) {
                    evk[nev] = k;
                    evc[nev++] = SCALAR;
                    continue;
                }
                const double d0 = x[3 * j] - xi0, d1 = x[3 * j + 1] - xi1, d2 = x[3 * j + 2] - xi2;
                const double dd = d0 * d0 + d1 * d1 + d2 * d2;
                const double rj = rad[j], rs = ri + rj;
                if (dd >= rs * rs || dd == 0.0) {
                    if (pact[k]) {   /* an end (else nothing to do) */
                        evk[nev] = k;
                        evc[nev++] = SCALAR;
                    }
                    continue;
                }
                if (pact[k] != 1) {
                    evk[nev] = k;
                    evc[nev++] = SCALAR;
                    continue;
                }
                if (!uni) {
                    const double mu = (onemat ? prow : prow + cx.mat[j])->mu;
                    if (!(mu > 0.0)) {
                        evk[nev] = k;
                        evc[nev++] = SCALAR;
                        continue;
                    }
                    const double *pk = pkon + cx.pks * k;
                    B.kn[nl] = pk[1];
                    B.cn[nl] = pk[2];
                    B.cs[nl] = pk[4];
                    B.ks[nl] = pk[5];
                    B.kg[nl] = pk[7];
                    B.kv[nl] = pk[6];
                    B.mu[nl] = mu;
                    B.slot[nl] = cx.pks == 0 && cx.slot0 >= 0 ? cx.slot0
                                                              : pk[1] * dt * dt <= 0.25 * pk[0];
                }
                const int l = nl++;
                evk[nev] = k;
                evc[nev++] = (int16_t)l;
                B.dx[l] = d0;
                B.dy[l] = d1;
                B.dz[l] = d2;
                B.d2[l] = dd;
                B.ri[l] = ri;
                B.rj[l] = rj;
                B.i3[l] = 3 * i1;
                B.j3[l] = 3 * j;
                B.k3[l] = 3 * k;
            }
            evend[i1 - i] = (int16_t)nev;
            i1++;
        }
        if (i1 == i) {
            /* a list longer than a batch: the scalar pass for this sphere */
            double own[6];
            pair_forces_k(sys, &cx, i, 1, err, rev, keep_pf, own, own + 3, jcut, kind, mode);
            double *R = rev + 6 * i;
            if (!finish(sys, &fx, i, own, R, 1, kick, err, &dc) && i < *bad) *bad = i;
            for (int q = 0; q < 6; q++) R[q] = 0.0;
            i++;
            continue;
        }
        if (nl) law(&B, nl, &cc);
        /* sum and deliver in the list's order, then finish, sphere by sphere (grouped: the
         * finishes after the group's sums; every read of the sums precedes every kick, as
         * in the sphere-by-sphere order, since a sphere's sum never reads a sphere before it) */
        int t = 0;
        const int64_t i0 = i;
        for (int gs = 0; i < i1; i++, gs++) {
            double Fl[3] = {0.0, 0.0, 0.0}, Tl[3] = {0.0, 0.0, 0.0};
            for (; t < evend[gs]; t++) {
                const int64_t k = evk[t];
                const int c = evc[t];
                if (c == SCALAR || B.flag[c] & 1) {
                    pair_entry_scalar(sys, &cx, i, k, err, rev, keep_pf, Fl, Tl, jcut, mode);
                    continue;
                }
                if (B.flag[c]) {
                    /* slipping with a lag factor: contact_law_k's element update */
                    const lag_src ls = {i, nbj[k], B.ai[c], B.aj[c]};
                    const double n[3] = {B.nx[c], B.ny[c], B.nz[c]};
                    const double g[3] = {B.gx[c], B.gy[c], B.gz[c]};
                    const double x0[3] = {B.rx[c], B.ry[c], B.rz[c]};
                    const double kv = uni ? cc.kv : B.kv[c], cs = uni ? cc.cs : B.cs[c];
                    const double ks = uni ? cc.ks : B.ks[c], den = B.den[c];
                    const double kl = slip_kl(sys, &ls, n, g, B.cap[c], cs, kv, dt);
                    B.ox[c] = x0[0] - (kl * g[0] + ks * x0[0]) / den;
                    B.oy[c] = x0[1] - (kl * g[1] + ks * x0[1]) / den;
                    B.oz[c] = x0[2] - (kl * g[2] + ks * x0[2]) / den;
                }
                const double fi[3] = {B.fx[c], B.fy[c], B.fz[c]};
                const double tj[3] = {B.tjx[c], B.tjy[c], B.tjz[c]};
                Fl[0] += fi[0];
                Fl[1] += fi[1];
                Fl[2] += fi[2];
                Tl[0] += B.tix[c];
                Tl[1] += B.tiy[c];
                Tl[2] += B.tiz[c];
                double *h = cx.ph + 3 * k;
                h[0] = B.ox[c];
                h[1] = B.oy[c];
                h[2] = B.oz[c];
                deliver_to_j(cx.pf + PF * k, rev, keep_pf, nbj[k], fi, tj);
            }
            if (grouped) {
                double *o = ot + 6 * gs;
                o[0] = Fl[0];
                o[1] = Fl[1];
                o[2] = Fl[2];
                o[3] = Tl[0];
                o[4] = Tl[1];
                o[5] = Tl[2];
                continue;
            }
            double own[6] = {Fl[0], Fl[1], Fl[2], Tl[0], Tl[1], Tl[2]};
            double *R = rev + 6 * i;
            if (!finish(sys, &fx, i, own, R, 1, kick, err, &dc) && i < *bad) *bad = i;
            for (int q = 0; q < 6; q++) R[q] = 0.0;
        }
        if (grouped) {
            const int ng = (int)(i1 - i0);
            gsum(&fx, i0, ng, ot, rev);
            for (int gs = 0; gs < ng; gs++) {
                const int64_t ii = i0 + gs;
                if (fx.ws_start[ii + 1] != fx.ws_start[ii])
                    wall_forces(sys, ii, 1, ot + 6 * gs, ot + 6 * gs + 3, err, &dc);
            }
            gkick(&fx, i0, ng, ot, rev, okg);
            for (int gs = 0; gs < ng; gs++)
                if (!okg[gs] && i0 + gs < *bad) *bad = i0 + gs;
        }
    }
}

/* The one pass over the spheres [a, b): sphere i's pairs (pair_forces_k, jcut: the first sphere
 * of the next thread's block, INT64_MAX for the one pass of one thread), then its total
 * (finish), its reverse sum being complete once the spheres before it are done; *bad: the
 * first sphere whose state is not finite. block_ahead: the PASS_AHEAD part, the pairs of
 * [a, b) that reach j >= jcut (most spheres have nothing ahead: their list's last j is in the
 * block). */
static inline __attribute__((always_inline)) void
block_pass_k(bc_system *sys, int64_t a, int64_t b, int upd, int kick, int keep_pf, double *rev,
             int64_t jcut, int *err, int64_t *bad, const int kind, const int mode) {
    const pair_ctx cx = pair_ctx_of(sys, kind);
    const fin_ctx fx = fin_ctx_of(sys);
    dash_cache dc = {NULL, 0, 0, 0, 0, 0, 0, {0, 0, 0, 0, 0}};
    for (int64_t i = a; i < b; i++) {
        double own[6];
        pair_forces_k(sys, &cx, i, upd, err, rev, keep_pf, own, own + 3, jcut, kind, mode);
        double *R = rev + 6 * i;
        if (!finish(sys, &fx, i, own, R, upd, kick, err, &dc) && i < *bad) *bad = i;
        for (int q = 0; q < 6; q++) R[q] = 0.0;
    }
}

static inline int lean_kind(const bc_system *sys) {
    return sys->p.law == BC_LAW_LINEAR && sys->hs == 3 && sys->p.lever_arm == BC_ARM_CONTACT;
}

static void block_pass(bc_system *sys, int64_t a, int64_t b, int upd, int kick, int keep_pf,
                       double *rev, int64_t jcut, int *err, int64_t *bad) {
    const int fast = lean_kind(sys);
    /* the lanes (uni: every pair of one record and material, no bonds) */
    const int uni = sys->pks == 0 && sys->p.nmat == 1 && !sys->pbond;
    if (fast && upd && !sys->no_lean && sys->simd != 1 && sys->pk && (!uni || sys->pp->mu > 0.0)) {
        if (jcut == INT64_MAX) {
            if (uni) block_pass_lanes_k(sys, a, b, kick, keep_pf, rev, jcut, err, bad, PASS_ALL, 1);
            else block_pass_lanes_k(sys, a, b, kick, keep_pf, rev, jcut, err, bad, PASS_ALL, 0);
        } else {
            if (uni) block_pass_lanes_k(sys, a, b, kick, keep_pf, rev, jcut, err, bad, PASS_BLOCK, 1);
            else block_pass_lanes_k(sys, a, b, kick, keep_pf, rev, jcut, err, bad, PASS_BLOCK, 0);
        }
        return;
    }
    if (jcut == INT64_MAX) {
        if (fast) block_pass_k(sys, a, b, upd, kick, keep_pf, rev, jcut, err, bad, LAW_LINEAR_NR, PASS_ALL);
        else block_pass_k(sys, a, b, upd, kick, keep_pf, rev, jcut, err, bad, LAW_ANY, PASS_ALL);
    } else {
        if (fast) block_pass_k(sys, a, b, upd, kick, keep_pf, rev, jcut, err, bad, LAW_LINEAR_NR, PASS_BLOCK);
        else block_pass_k(sys, a, b, upd, kick, keep_pf, rev, jcut, err, bad, LAW_ANY, PASS_BLOCK);
    }
}

static inline __attribute__((always_inline)) void
block_ahead_k(bc_system *sys, int64_t a, int64_t b, int upd, int *err, const int kind) {
    const pair_ctx cx = pair_ctx_of(sys, kind);
    for (int64_t i = a; i < b; i++)
        if (cx.nb_start[i + 1] > cx.nb_start[i] && cx.nbj[cx.nb_start[i + 1] - 1] >= b)
            pair_forces_k(sys, &cx, i, upd, err, NULL, 1, NULL, NULL, b, kind, PASS_AHEAD);
}

static void block_ahead(bc_system *sys, int64_t a, int64_t b, int upd, int *err) {
    if (lean_kind(sys)) block_ahead_k(sys, a, b, upd, err, LAW_LINEAR_NR);
    else block_ahead_k(sys, a, b, upd, err, LAW_ANY);
}

bc_status bc__forces(bc_system *sys, int update_history, int kick, int keep_pf,
                     int64_t *bad_out) {
    const int64_t n = sys->s.n;
    int err = 0;
    int64_t bad = INT64_MAX;
    sys->err_particle = INT64_MAX;
    if (sys->bd.n) {
        bc_status st = bc__bond_forces(sys, update_history);
        if (st != BC_OK) return st;
    }
    if (bc__one_pass(sys)) {
        /* one pass: sphere i's reverse sum is complete once the spheres before it are done */
        double *rev = sys->acc;
        if (sys->acc_dirty) memset(rev, 0, sizeof(double) * 6 * (size_t)n);
        sys->acc_dirty = 0;
        block_pass(sys, 0, n, update_history, kick, keep_pf, rev, INT64_MAX, &err, &bad);
        if (sys->bd.n && sys->bdirect) sys->bacc_dirty = 0;   /* every row taken */
    } else {
        /* the one pass of above, on each thread's block of spheres [a, b) (bc__block: the
         * blocks of the integration loop): first, the pairs that reach a later block (i in this
         * block, j >= b) are evaluated and stored; after one barrier, each thread adds to the
         * reverse sums of its own spheres what the earlier blocks' stored pairs give them (these
         * come first in the canonical order, by increasing i), then runs the one pass over its
         * block, the stored pairs taking their place in i's own sum. The terms and their order
         * are the one-thread pass's, so the result does not depend on the thread count; no pair
         * result is stored but those of block-crossing pairs (a few per cent of the pairs) */
        if (!sys->inc) {
            bc_status st = bc__reverse_index(sys);
            if (st != BC_OK) return st;
        }
        if (!sys->ptq && sys->npairs > 0) {
            sys->ptq = malloc(sizeof(double) * 6 * (size_t)sys->npairs);
            if (!sys->ptq) return BC_ERR_NOMEM;
        }
        const int dirty = sys->acc_dirty;
#pragma omp parallel num_threads(NT(sys)) reduction(min : bad)
        {
            int64_t a, b;
            bc__block(sys, omp_get_thread_num(), omp_get_num_threads(), &a, &b);
            block_ahead(sys, a, b, update_history, &err);
            double *rev = sys->acc;
            if (dirty) memset(rev + 6 * a, 0, sizeof(double) * 6 * (size_t)(b - a));
#pragma omp barrier
            const int64_t kb = sys->nb_start[a];   /* pairs k < kb are those of spheres < a */
            for (int64_t j = a; j < b; j++) {
                double *R = rev + 6 * j;
                for (int64_t e = sys->inc_start[j]; e < sys->inc_start[j + 1]; e++) {
                    const int64_t k = sys->inc[e];
                    if (k >= kb) break;   /* by increasing i: the rest are from this block */
                    if (!sys->pact[k]) continue;
                    const double *pf = sys->pf + PF * k, *tj = sys->ptq + 6 * k + 3;
                    for (int q = 0; q < 3; q++) { R[q] -= pf[q]; R[3 + q] += tj[q]; }
                }
            }
            int64_t tbad = INT64_MAX;
            block_pass(sys, a, b, update_history, kick, keep_pf, rev, b, &err, &tbad);
            if (tbad < bad) bad = tbad;
        }
        sys->acc_dirty = 0;
    }
    if (bad_out) *bad_out = bad;
    if (err) {
        sys->err_step = sys->step;
        return (bc_status)err;
    }
    return BC_OK;
}

/* Closest point on a triangle (Voronoi regions of vertices, edges, face). */
int bc__closest_on_triangle(const double *p, const double *a, const double *b, const double *c,
                            double *q) {
    double ab[3], ac[3], ap[3];
    for (int k = 0; k < 3; k++) { ab[k] = b[k] - a[k]; ac[k] = c[k] - a[k]; ap[k] = p[k] - a[k]; }
    double d1 = dot3(ab, ap), d2 = dot3(ac, ap);
    if (d1 <= 0.0 && d2 <= 0.0) { memcpy(q, a, 3 * sizeof(double)); return 2; }
    double bp[3];
    for (int k = 0; k < 3; k++) bp[k] = p[k] - b[k];
    double d3 = dot3(ab, bp), d4 = dot3(ac, bp);
    if (d3 >= 0.0 && d4 <= d3) { memcpy(q, b, 3 * sizeof(double)); return 2; }
    double vc = d1 * d4 - d3 * d2;
    if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {
        double t = d1 / (d1 - d3);
        for (int k = 0; k < 3; k++) q[k] = a[k] + t * ab[k];
        return 1;
    }
    double cp[3];
    for (int k = 0; k < 3; k++) cp[k] = p[k] - c[k];
    double d5 = dot3(ab, cp), d6 = dot3(ac, cp);
    if (d6 >= 0.0 && d5 <= d6) { memcpy(q, c, 3 * sizeof(double)); return 2; }
    double vb = d5 * d2 - d1 * d6;
    if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {
        double t = d2 / (d2 - d6);
        for (int k = 0; k < 3; k++) q[k] = a[k] + t * ac[k];
        return 1;
    }
    double va = d3 * d6 - d5 * d4;
    if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
        double t = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        for (int k = 0; k < 3; k++) q[k] = b[k] + t * (c[k] - b[k]);
        return 1;
    }
    double den = 1.0 / (va + vb + vc);
    double v = vb * den, w = vc * den;
    for (int k = 0; k < 3; k++) q[k] = a[k] + ab[k] * v + ac[k] * w;
    return 0;
}
