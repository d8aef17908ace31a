/* core.c: system life cycle, the velocity-Verlet step loop, stability checks and state export. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "internal.h"

static void motion_at(const bc_wall *w, double t, double *off, double *vel) {
    const double *m = w->mparam;
    for (int d = 0; d < 3; d++) {
        switch (w->motion) {
        case BC_MOTION_VELOCITY:
            /* m[3..5]: offset at t = 0, so a servo can change the velocity without a jump */
            off[d] = m[d] * t + m[3 + d];
            vel[d] = m[d];
            break;
        case BC_MOTION_SINUSOID:
            off[d] = m[d] * sin(m[3] * t + m[4]);
            vel[d] = m[d] * m[3] * cos(m[3] * t + m[4]);
            break;
        default:
            off[d] = 0.0;
            vel[d] = 0.0;
        }
    }
}

/* Move the walls to time t; their velocity is taken at the half step t - dt/2, where the
 * sphere velocities seen by the dashpots are. Returns the largest travel since the last build. */
static double move_walls(bc_system *sys, double t) {
    double maxw = 0.0, tmp[3];
    for (int32_t k = 0; k < sys->nwalls; k++) {
        motion_at(sys->walls + k, t, sys->wall_off + 3 * k, tmp);
        motion_at(sys->walls + k, t - 0.5 * sys->p.dt, tmp, sys->wall_vel + 3 * k);
        double d[3];
        for (int q = 0; q < 3; q++) d[q] = sys->wall_off[3 * k + q] - sys->wall_off_build[3 * k + q];
        double l = sqrt(dot3(d, d));
        if (l > maxw) maxw = l;
    }
    return maxw;
}

void bc_destroy(bc_system *sys) {
    if (!sys) return;
    bc__bonds_free(sys);
    free(sys->walls); free(sys->tri); free(sys->tri_wall); free(sys->pp); free(sys->pw);
    free(sys->wall_off); free(sys->wall_vel); free(sys->wall_off_build); free(sys->planes);
    free(sys->x_build); free(sys->nb_start); free(sys->nb_j); free(sys->ph); free(sys->pf); free(sys->pk);
    free(sys->pact); free(sys->ptq); free(sys->inc_start); free(sys->acc); free(sys->pmask); free(sys->inc); free(sys->mc_start); free(sys->mc_tri);
    free(sys->cell_start); free(sys->cell_items); free(sys->ws_start); free(sys->sw); free(sys->sk); free(sys->sh);
    free(sys->sf); free(sys->old_start); free(sys->old_j); free(sys->old_h); free(sys->bR);
    free(sys);
}

static void *dup(const void *p, size_t bytes) {
    void *q = malloc(bytes > 0 ? bytes : 1);
    if (q && bytes) memcpy(q, p, bytes);
    return q;
}

bc_status bc_create(bc_system **out, const bc_params *p, const bc_spheres *s, int32_t nwalls,
                    const bc_wall *walls, int64_t ntri, const double *tri,
                    const int32_t *tri_wall, const bc_pair *pp, const bc_pair *pw, double time,
                    int64_t step) {
    *out = NULL;
    if (!(p->dt > 0.0) || !(p->skin > 0.0) || p->nmat < 1 || s->n < 0 || nwalls < 0 ||
        ntri < 0 || p->nslot < 1 || p->nslot > BC_MAX_WALL_SLOTS || s->n > INT32_MAX ||
        !(p->local_damping >= 0.0 && p->local_damping < 1.0) ||
        (p->lever_arm != BC_ARM_CONTACT && p->lever_arm != BC_ARM_RIGID))
        return BC_ERR_ARG;
    bc_system *sys = calloc(1, sizeof(bc_system));
    if (!sys) return BC_ERR_NOMEM;
    sys->p = *p;
    sys->s = *s;
    const int64_t n = s->n;
    const size_t nm2 = (size_t)p->nmat * (size_t)p->nmat;
    sys->nwalls = nwalls;
    sys->walls = dup(walls, sizeof(bc_wall) * (size_t)nwalls);
    sys->ntri = ntri;
    sys->tri = dup(tri, sizeof(double) * 9 * (size_t)ntri);
    sys->tri_wall = dup(tri_wall, sizeof(int32_t) * (size_t)ntri);
    sys->pp = dup(pp, sizeof(bc_pair) * nm2);
    sys->pw = dup(pw, sizeof(bc_pair) * nm2);
    sys->wall_off = calloc((size_t)nwalls * 3 + 1, sizeof(double));
    sys->wall_vel = calloc((size_t)nwalls * 3 + 1, sizeof(double));
    sys->wall_off_build = calloc((size_t)nwalls * 3 + 1, sizeof(double));
    sys->planes = malloc(sizeof(int32_t) * ((size_t)nwalls + 1));
    sys->x_build = calloc((size_t)n * 3 + 1, sizeof(double));
    sys->inc_start = calloc((size_t)n + 1, sizeof(int64_t));
    sys->acc = calloc((size_t)n * 6 + 1, sizeof(double));
    sys->pmask = calloc((size_t)n + 1, sizeof(uint64_t));
    sys->mc_start = calloc((size_t)n + 1, sizeof(int64_t));
    sys->cell_items = malloc(sizeof(int64_t) * ((size_t)n + 1));
    /* the wall-slot pool starts empty; each build lays it out (bc__pool_wall_slots) */
    sys->ws_start = calloc((size_t)n + 1, sizeof(int64_t));
    sys->sw = malloc(sizeof(int32_t));
    sys->sk = calloc(1, sizeof(int64_t));
    sys->sh = calloc(SH, sizeof(double));
    sys->sf = calloc(SF, sizeof(double));
    if (!sys->walls || !sys->tri || !sys->tri_wall || !sys->pp || !sys->pw || !sys->wall_off ||
        !sys->wall_vel || !sys->wall_off_build || !sys->planes || !sys->x_build ||
        !sys->inc_start || !sys->acc || !sys->pmask || !sys->mc_start || !sys->cell_items || !sys->ws_start || !sys->sw || !sys->sk ||
        !sys->sh || !sys->sf) {
        bc_destroy(sys);
        return BC_ERR_NOMEM;
    }
    sys->sw[0] = -1;
    for (int32_t k = 0; k < nwalls; k++)
        if (walls[k].type == BC_WALL_PLANE) sys->planes[sys->nplanes++] = k;
    sys->hs = 3;
    for (size_t k = 0; k < nm2; k++)
        if (pp[k].mur > 0.0) sys->hs = PH;
    for (int64_t t = 0; t < ntri; t++)
        if (tri_wall[t] < 0 || tri_wall[t] >= nwalls) { bc_destroy(sys); return BC_ERR_ARG; }
    sys->time = time;
    sys->step = step;
    move_walls(sys, time);
    sys->need_build = 1;
    sys->ke_prev = 0.0;
    *out = sys;
    return BC_OK;
}

bc_status bc_init_forces(bc_system *sys) {
    bc_status st = bc__build(sys);
    if (st != BC_OK) return st;
    if (sys->bd.n) bc__bonds_load(sys);
    st = bc__forces(sys, 0, 0, 1, NULL);
    if (sys->bd.n) bc__bonds_store(sys);
    if (sys->b.nb) bc__bodies_gather(sys);
    return st;
}

static double kinetic_energy(const bc_system *sys) {
    const bc_spheres *s = &sys->s;
    const int32_t *body = sys->b.body;
    double ke = sys->b.nb ? bc__bodies_kinetic(sys) : 0.0;
    for (int64_t i = 0; i < s->n; i++) {
        if (s->inv_mass[i] == 0.0 || (body && body[i] >= 0)) continue;
        const double *v = s->v + 3 * i, *w = s->w + 3 * i;
        ke += 0.5 * s->mass[i] * dot3(v, v) + 0.5 * dot3(w, w) / s->inv_inertia[i];
    }
    return ke;
}

/* The opening half kick and the drift of sphere i (not a clump member, not fixed); returns its
 * squared displacement since the last build [m^2]. dmp: local damping on (a constant at each
 * call, so each loop is compiled without the test). */
static inline __attribute__((always_inline)) double kick_drift(bc_system *sys, int64_t i,
                                                               const int dmp) {
    bc_spheres *s = &sys->s;
    const double im = s->inv_mass[i];
    if (im == 0.0 || (sys->b.body && sys->b.body[i] >= 0)) return 0.0;
    const double dt = sys->p.dt, hdt = 0.5 * dt, alpha = sys->p.local_damping;
    const double ii = s->inv_inertia[i];
    double d2 = 0.0;
    for (int q = 0; q < 3; q++) {
        const int64_t k = 3 * i + q;
        double vk = s->v[k] + hdt * (dmp ? bc__damped(s->f[k], s->v[k], alpha) : s->f[k]) * im;
        double xk = s->x[k] + dt * vk;
        s->v[k] = vk;
        s->x[k] = xk;
        s->w[k] += hdt * (dmp ? bc__damped(s->t[k], s->w[k], alpha) : s->t[k]) * ii;
        double d = xk - sys->x_build[k];
        d2 += d * d;
    }
    return d2;
}

/* kick_drift over the spheres [a, b) of a scene without clumps, in one loop the compiler
 * vectorises: a fixed sphere's (inverse mass 0) state is written back unchanged, its squared
 * displacement taken as 0; the operations of each sphere are kick_drift's. Returns the largest
 * squared displacement. */
static inline __attribute__((always_inline)) double kick_drift_free(bc_system *sys, int64_t a,
                                                                    int64_t b, const int dmp) {
    bc_spheres *s = &sys->s;
    double *restrict v = s->v, *restrict x = s->x, *restrict w = s->w;
    const double *restrict f = s->f, *restrict t = s->t, *restrict xb = sys->x_build;
    const double *restrict imv = s->inv_mass, *restrict iiv = s->inv_inertia;
    const double dt = sys->p.dt, hdt = 0.5 * dt, alpha = sys->p.local_damping;
    double maxd2 = 0.0;
#pragma omp simd reduction(max : maxd2)
    for (int64_t i = a; i < b; i++) {
        const double im = imv[i], ii = iiv[i];
        const int fixed = im == 0.0;
        double d2 = 0.0;
        for (int q = 0; q < 3; q++) {
            const int64_t k = 3 * i + q;
            const double v0 = v[k], x0 = x[k], w0 = w[k];
            const double vk = v0 + hdt * (dmp ? bc__damped(f[k], v0, alpha) : f[k]) * im;
            const double xk = x0 + dt * vk;
            const double wk = w0 + hdt * (dmp ? bc__damped(t[k], w0, alpha) : t[k]) * ii;
            v[k] = fixed ? v0 : vk;
            x[k] = fixed ? x0 : xk;
            w[k] = fixed ? w0 : wk;
            const double d = xk - xb[k];
            d2 += d * d;
        }
        d2 = fixed ? 0.0 : d2;
        maxd2 = d2 > maxd2 ? d2 : maxd2;
    }
    return maxd2;
}

/* without local damping, at the baseline's two lanes or (bc__simd_width 4) with AVX2's four */
static double kick_drift_free0(bc_system *sys, int64_t a, int64_t b) {
    return kick_drift_free(sys, a, b, 0);
}
#if defined(__x86_64__) && defined(__GNUC__)
__attribute__((target("avx2"))) static double kick_drift_free0_avx2(bc_system *sys, int64_t a,
                                                                    int64_t b) {
    return kick_drift_free(sys, a, b, 0);
}
#endif

static bc_status advance(bc_system *sys, int64_t nsteps) {
    bc_spheres *s = &sys->s;
    const int64_t n = s->n;
    const double dt = sys->p.dt, skin = sys->p.skin;
    const int dmp = sys->p.local_damping != 0.0;
    if (sys->pk == NULL) {   /* never built, or a rebuild ran out of memory */
        bc_status st = bc__build(sys);
        if (st != BC_OK) return st;
    }
    for (int64_t it = 0; it < nsteps; it++) {
        double maxd2 = 0.0;
        /* the blocks of the force pass (bc__block), so each thread's x, v, f stay in its
         * core's cache; one thread or few spheres: one block */
        const int par = !bc__one_pass(sys);
#pragma omp parallel num_threads(NT(sys)) reduction(max : maxd2) if(par)
        {
            int64_t a = 0, b = n;
            if (par) bc__block(sys, omp_get_thread_num(), omp_get_num_threads(), &a, &b);
            if (!sys->b.body && sys->simd != 1) {
                double m;
                if (dmp) m = kick_drift_free(sys, a, b, 1);
#if defined(__x86_64__) && defined(__GNUC__)
                else if (bc__simd_width(sys) == 4) m = kick_drift_free0_avx2(sys, a, b);
#endif
                else m = kick_drift_free0(sys, a, b);
                if (m > maxd2) maxd2 = m;
            } else if (dmp) {
                for (int64_t i = a; i < b; i++) {
                    double d2 = kick_drift(sys, i, 1);
                    if (d2 > maxd2) maxd2 = d2;
                }
            } else {
                for (int64_t i = a; i < b; i++) {
                    double d2 = kick_drift(sys, i, 0);
                    if (d2 > maxd2) maxd2 = d2;
                }
            }
        }
        if (sys->b.nb) {
            double md2 = bc__bodies_drift(sys);
            if (md2 > maxd2) maxd2 = md2;
        }
        sys->step++;
        sys->time += dt;
        double maxw = move_walls(sys, sys->time);
        sys->steps_since_build++;
        double maxd = sqrt(maxd2);
        if (sys->need_build || 2.0 * maxd > skin || maxd + maxw > skin ||
            (sys->p.isearch > 0 && sys->steps_since_build >= sys->p.isearch)) {
            bc_status st = bc__build(sys);
            if (st != BC_OK) { sys->err_step = sys->step; return st; }
        }
        int64_t bad = INT64_MAX;
        /* pf is read by bc_export_contacts after the call: the last step stores it */
        bc_status st = bc__forces(sys, 1, 1, it == nsteps - 1, &bad);
        if (st != BC_OK) return st;
        if (sys->b.nb) {
            bc__bodies_gather_kick(sys);
            /* members got their velocities from the body kick just now */
            const bc_bodies *B = &sys->b;
            for (int64_t m = 0; m < B->mstart[B->nb]; m++) {
                const int64_t i = B->members[m];
                if (i >= bad) continue;
                double chk = 0.0;
                for (int q = 0; q < 3; q++) {
                    const int64_t k = 3 * i + q;
                    chk += s->x[k] + s->v[k] + s->w[k] + s->f[k];
                }
                if (!isfinite(chk)) bad = i;
            }
        }
        if (bad != INT64_MAX) {
            sys->err_step = sys->step;
            sys->err_particle = bad;
            sys->err_value = NAN;
            return BC_ERR_NAN;
        }
        if (sys->p.check_every > 0 && sys->step % sys->p.check_every == 0) {
            double ke = kinetic_energy(sys);
            double ref = sys->ke_prev > sys->p.energy_floor ? sys->ke_prev : sys->p.energy_floor;
            if (ke > sys->p.energy_factor * ref) {
                /* name the fastest sphere */
                int64_t arg = -1;
                double vmax = -1.0;
                for (int64_t i = 0; i < n; i++) {
                    double v2 = dot3(s->v + 3 * i, s->v + 3 * i);
                    if (v2 > vmax) { vmax = v2; arg = i; }
                }
                sys->err_step = sys->step;
                sys->err_particle = arg;
                sys->err_value = ke / ref;
                return BC_ERR_ENERGY;
            }
            sys->ke_prev = ke;
        }
    }
    return BC_OK;
}

/* The bond kernels work on their own copy of the bond state (bonds.c): taken from the caller's
 * array on entry, given back on every return, so Python sees (and may change) bd.state between
 * calls only. */
bc_status bc_advance(bc_system *sys, int64_t nsteps) {
    if (sys->bd.n) bc__bonds_load(sys);
    bc_status st = advance(sys, nsteps);
    if (sys->bd.n) bc__bonds_store(sys);
    return st;
}

void bc_error_info(const bc_system *sys, int64_t *step, int64_t *particle, double *value) {
    *step = sys->err_step;
    *particle = sys->err_particle == INT64_MAX ? -1 : sys->err_particle;
    *value = sys->err_value;
}

double bc_time(const bc_system *sys) { return sys->time; }
int64_t bc_step(const bc_system *sys) { return sys->step; }
int64_t bc_nbuilds(const bc_system *sys) { return sys->nbuilds; }

bc_status bc_set_dt(bc_system *sys, double dt) {
    if (!(dt > 0.0) || !isfinite(dt)) return BC_ERR_ARG;
    sys->p.dt = dt;
    sys->need_build = 1;   /* the pair constants depend on dt (contact.c linear_dashpots) */
    return BC_OK;
}

void bc_request_build(bc_system *sys) { sys->need_build = 1; }

bc_status bc_set_grid_levels(bc_system *sys, int32_t levels) {
    if (levels < 0 || levels > BC_GRID_MAX_LEVELS) return BC_ERR_ARG;
    sys->grid_levels = levels;
    sys->need_build = 1;
    return BC_OK;
}

int32_t bc_grid_levels(const bc_system *sys) { return sys->nlevels; }

void bc_set_lean(bc_system *sys, int32_t on) { sys->no_lean = !on; }

int32_t bc_set_simd(bc_system *sys, int32_t mode) {
    sys->simd = mode >= 0 && mode <= 2 ? mode : 0;
    return bc__simd_width(sys);
}

bc_status bc_set_local_damping(bc_system *sys, double alpha) {
    if (!(alpha >= 0.0 && alpha < 1.0)) return BC_ERR_ARG;
    sys->p.local_damping = alpha;
    return BC_OK;
}

bc_status bc_set_wall_motion(bc_system *sys, int32_t wall, int32_t motion, const double *mparam) {
    if (wall < 0 || wall >= sys->nwalls || motion < BC_MOTION_FIXED || motion > BC_MOTION_SINUSOID)
        return BC_ERR_ARG;
    sys->walls[wall].motion = motion;
    memcpy(sys->walls[wall].mparam, mparam, BC_MOTION_NPAR * sizeof(double));
    move_walls(sys, sys->time);
    return BC_OK;
}

void bc_wall_offset(const bc_system *sys, int32_t wall, double *off) {
    memcpy(off, sys->wall_off + 3 * wall, 3 * sizeof(double));
}

void bc_get_wall_motion(const bc_system *sys, int32_t wall, int32_t *motion, double *mparam) {
    *motion = sys->walls[wall].motion;
    memcpy(mparam, sys->walls[wall].mparam, BC_MOTION_NPAR * sizeof(double));
}

int64_t bc_count_contacts(const bc_system *sys) {
    int64_t c = 0;
    for (int64_t k = 0; k < sys->npairs; k++) c += sys->pact[k] == 1;
    const int64_t ns = sys->ws_start[sys->s.n];
    for (int64_t k = 0; k < ns; k++) c += sys->sw[k] >= 0;
    return c;
}

void bc_export_contacts(const bc_system *sys, int64_t *ci, int64_t *cj, double *point,
                        double *fn, double *ft) {
    const bc_spheres *s = &sys->s;
    int64_t c = 0;
    for (int64_t i = 0; i < s->n; i++) {
        for (int64_t k = sys->nb_start ? sys->nb_start[i] : 0;
             sys->nb_start && k < sys->nb_start[i + 1]; k++) {
            if (sys->pact[k] != 1) continue;
            const int64_t j = sys->nb_j[k];
            double d[3] = {s->x[3 * j] - s->x[3 * i], s->x[3 * j + 1] - s->x[3 * i + 1],
                           s->x[3 * j + 2] - s->x[3 * i + 2]};
            double dist = sqrt(dot3(d, d));
            double nrm[3] = {d[0] / dist, d[1] / dist, d[2] / dist};
            double delta = s->radius[i] + s->radius[j] - dist;
            const double *F = sys->pf + PF * k;
            double fnn = dot3(F, nrm);
            for (int q = 0; q < 3; q++) {
                point[3 * c + q] = s->x[3 * i + q] + (s->radius[i] - 0.5 * delta) * nrm[q];
                fn[3 * c + q] = fnn * nrm[q];
                ft[3 * c + q] = F[q] - fnn * nrm[q];
            }
            ci[c] = i;
            cj[c] = j;
            c++;
        }
    }
    for (int64_t i = 0; i < s->n; i++) {
        for (int64_t k = sys->ws_start[i]; k < sys->ws_start[i + 1]; k++) {
            if (sys->sw[k] < 0) continue;
            const double *o = sys->sf + SF * k;
            for (int q = 0; q < 3; q++) {
                fn[3 * c + q] = o[q];
                ft[3 * c + q] = o[3 + q];
                point[3 * c + q] = o[6 + q];
            }
            ci[c] = i;
            cj[c] = -(int64_t)sys->sw[k] - 1;
            c++;
        }
    }
}

void bc_wall_forces(const bc_system *sys, double *out) {
    memset(out, 0, sizeof(double) * 3 * (size_t)sys->nwalls);
    const int64_t ns = sys->ws_start[sys->s.n];
    for (int64_t k = 0; k < ns; k++) {
        if (sys->sw[k] < 0) continue;
        const double *o = sys->sf + SF * k;
        for (int q = 0; q < 3; q++) out[3 * sys->sw[k] + q] -= o[q] + o[3 + q];
    }
}

void bc_energies(const bc_system *sys, double *kinetic, double *elastic) {
    *kinetic = kinetic_energy(sys);
    double e = bc__pair_energy(sys);
    const int64_t ns = sys->ws_start[sys->s.n];
    for (int64_t k = 0; k < ns; k++)
        if (sys->sw[k] >= 0) e += sys->sf[SF * k + 9];
    if (sys->bd.n) e += bc__bond_energy(sys);
    *elastic = e;
}

int64_t bc_count_pair_history(const bc_system *sys) {
    int64_t c = 0;
    for (int64_t k = 0; k < sys->npairs; k++) c += sys->pact[k] == 1;
    return c;
}

void bc_export_pair_history(const bc_system *sys, int64_t *pi, int64_t *pj, double *h) {
    int64_t c = 0;
    for (int64_t i = 0; i < sys->s.n; i++)
        for (int64_t k = sys->nb_start ? sys->nb_start[i] : 0;
             sys->nb_start && k < sys->nb_start[i + 1]; k++) {
            if (sys->pact[k] != 1) continue;
            pi[c] = i;
            pj[c] = sys->nb_j[k];
            memset(h + PH * c, 0, sizeof(double) * PH);
            memcpy(h + PH * c, sys->ph + sys->hs * k, sizeof(double) * (size_t)sys->hs);
            c++;
        }
}

int64_t bc_count_wall_history(const bc_system *sys) {
    int64_t c = 0;
    const int64_t ns = sys->ws_start[sys->s.n];
    for (int64_t k = 0; k < ns; k++) c += sys->sw[k] >= 0;
    return c;
}

void bc_export_wall_history(const bc_system *sys, int64_t *sphere, int32_t *wall, int64_t *key,
                            double *h) {
    int64_t c = 0;
    for (int64_t i = 0; i < sys->s.n; i++)
        for (int64_t k = sys->ws_start[i]; k < sys->ws_start[i + 1]; k++) {
            if (sys->sw[k] < 0) continue;
            sphere[c] = i;
            wall[c] = sys->sw[k];
            key[c] = sys->sk[k];
            memcpy(h + SH * c, sys->sh + SH * k, sizeof(double) * SH);
            c++;
        }
}

bc_status bc_import_history(bc_system *sys, int64_t np, const int64_t *pi, const int64_t *pj,
                            const double *ph, int64_t nw, const int64_t *sphere,
                            const int32_t *wall, const int64_t *key, const double *wh) {
    const int64_t n = sys->s.n;
    for (int64_t c = 0; c < np; c++) {
        if (pi[c] < 0 || pj[c] <= pi[c] || pj[c] >= n) return BC_ERR_ARG;
        if (c > 0 && (pi[c] < pi[c - 1] || (pi[c] == pi[c - 1] && pj[c] <= pj[c - 1])))
            return BC_ERR_ARG;
    }
    for (int64_t c = 0; c < nw; c++)
        if (sphere[c] < 0 || sphere[c] >= n || wall[c] < 0 || wall[c] >= sys->nwalls)
            return BC_ERR_ARG;
    free(sys->old_start); free(sys->old_j); free(sys->old_h);
    sys->old_start = calloc((size_t)n + 1, sizeof(int64_t));
    sys->old_j = malloc(sizeof(int32_t) * ((size_t)np + 1));
    sys->old_h = malloc(sizeof(double) * PH * ((size_t)np + 1));
    if (!sys->old_start || !sys->old_j || !sys->old_h) return BC_ERR_NOMEM;
    for (int64_t c = 0; c < np; c++) {
        sys->old_start[pi[c] + 1]++;
        sys->old_j[c] = (int32_t)pj[c];
    }
    for (int64_t i = 0; i < n; i++) sys->old_start[i + 1] += sys->old_start[i];
    if (np) memcpy(sys->old_h, ph, sizeof(double) * PH * (size_t)np);
    /* a pool holding exactly the imported contacts, each sphere's in their order; the build
     * below lays it out for the candidates */
    int64_t *ws = calloc((size_t)n + 1, sizeof(int64_t));
    if (!ws) return BC_ERR_NOMEM;
    for (int64_t c = 0; c < nw; c++) ws[sphere[c] + 1]++;
    for (int64_t i = 0; i < n; i++) {
        if (ws[i + 1] > sys->p.nslot) { free(ws); return BC_ERR_WALL_SLOTS; }
        ws[i + 1] += ws[i];
    }
    const size_t tot = (size_t)nw + 1;
    int32_t *sw = malloc(sizeof(int32_t) * tot);
    int64_t *sk = malloc(sizeof(int64_t) * tot);
    double *sh = malloc(sizeof(double) * SH * tot);
    double *sf = calloc(SF * tot, sizeof(double));
    int64_t *fill = malloc(sizeof(int64_t) * ((size_t)n + 1));
    if (!sw || !sk || !sh || !sf || !fill) {
        free(ws); free(sw); free(sk); free(sh); free(sf); free(fill);
        return BC_ERR_NOMEM;
    }
    memcpy(fill, ws, sizeof(int64_t) * ((size_t)n + 1));
    for (int64_t c = 0; c < nw; c++) {
        const int64_t a = fill[sphere[c]]++;
        sw[a] = wall[c];
        sk[a] = key[c];
        memcpy(sh + SH * a, wh + SH * c, sizeof(double) * SH);
    }
    sw[nw] = -1;
    free(fill);
    bc__wall_pool_adopt(sys, ws, sw, sk, sh, sf);
    /* the lists are built from the current positions and the history merged in */
    return bc__build(sys);
}
