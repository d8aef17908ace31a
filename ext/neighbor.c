/* neighbor.c: cell grid + Verlet skin neighbour lists, mesh candidates, history carry-over.
 *
 * Pairs (i, j), i < j, whose gap is below the skin are listed per i in increasing j (a CSR
 * layout). Contact history is carried from the previous list to the new one by merging the two
 * sorted j lists of each i, so it survives every rebuild. The grid's cell is at least the
 * largest diameter plus the skin; a cap on the cell count keeps memory bounded for sparse
 * scenes.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "internal.h"

typedef struct {
    double lo[3], h;
    int64_t nc[3], ncell;
} grid_t;

static int64_t cell_coord(const grid_t *g, double x, int d) {
    int64_t c = (int64_t)floor((x - g->lo[d]) / g->h);
    if (c < 0) c = 0;
    if (c >= g->nc[d]) c = g->nc[d] - 1;
    return c;
}

static bc_status make_grid(bc_system *sys, grid_t *g) {
    const int64_t n = sys->s.n;
    const double *x = sys->s.x;
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    double rmax = 0.0;
    for (int64_t i = 0; i < n; i++) {
        for (int d = 0; d < 3; d++) {
            if (x[3 * i + d] < lo[d]) lo[d] = x[3 * i + d];
            if (x[3 * i + d] > hi[d]) hi[d] = x[3 * i + d];
        }
        if (sys->s.radius[i] > rmax) rmax = sys->s.radius[i];
    }
    if (n == 0) {
        for (int d = 0; d < 3; d++) { lo[d] = 0.0; hi[d] = 0.0; }
    }
    double h = 2.0 * rmax + sys->p.skin;
    if (!(h > 0.0)) h = 1.0;
    /* cap the number of cells at about 2n + 64 by growing the cell */
    double cap = 2.0 * (double)n + 64.0;
    for (;;) {
        double nc = 1.0;
        for (int d = 0; d < 3; d++) nc *= floor((hi[d] - lo[d]) / h) + 1.0;
        if (nc <= cap) break;
        h *= 1.25;
    }
    g->h = h;
    g->ncell = 1;
    for (int d = 0; d < 3; d++) {
        g->lo[d] = lo[d];
        g->nc[d] = (int64_t)floor((hi[d] - lo[d]) / h) + 1;
        g->ncell *= g->nc[d];
    }
    if (g->ncell + 1 > sys->ncell_cap) {
        free(sys->cell_start);
        sys->cell_start = malloc(sizeof(int64_t) * (size_t)(g->ncell + 1));
        if (!sys->cell_start) return BC_ERR_NOMEM;
        sys->ncell_cap = g->ncell + 1;
    }
    /* counting sort of spheres into cells; stable, so each cell lists spheres by index */
    int64_t *cs = sys->cell_start;
    memset(cs, 0, sizeof(int64_t) * (size_t)(g->ncell + 1));
    int64_t *cellof = malloc(sizeof(int64_t) * (size_t)(n > 0 ? n : 1));
    if (!cellof) return BC_ERR_NOMEM;
    for (int64_t i = 0; i < n; i++) {
        int64_t c = (cell_coord(g, x[3 * i], 0) * g->nc[1] + cell_coord(g, x[3 * i + 1], 1))
                        * g->nc[2] + cell_coord(g, x[3 * i + 2], 2);
        cellof[i] = c;
        cs[c + 1]++;
    }
    for (int64_t c = 0; c < g->ncell; c++) cs[c + 1] += cs[c];
    int64_t *fill = malloc(sizeof(int64_t) * (size_t)(g->ncell > 0 ? g->ncell : 1));
    if (!fill) { free(cellof); return BC_ERR_NOMEM; }
    memcpy(fill, cs, sizeof(int64_t) * (size_t)g->ncell);
    for (int64_t i = 0; i < n; i++) sys->cell_items[fill[cellof[i]]++] = i;
    free(fill);
    free(cellof);
    return BC_OK;
}

/* Visit the neighbours j > i of sphere i within the skin; count only, or write sorted. */
static int64_t pairs_of(const bc_system *sys, const grid_t *g, int64_t i, int32_t *out) {
    const double *x = sys->s.x;
    const double *r = sys->s.radius;
    const double skin = sys->p.skin;
    const int32_t *body = sys->b.body;
    int64_t c[3];
    for (int d = 0; d < 3; d++) c[d] = cell_coord(g, x[3 * i + d], d);
    int64_t m = 0;
    for (int64_t a = c[0] - 1; a <= c[0] + 1; a++) {
        if (a < 0 || a >= g->nc[0]) continue;
        for (int64_t b = c[1] - 1; b <= c[1] + 1; b++) {
            if (b < 0 || b >= g->nc[1]) continue;
            for (int64_t e = c[2] - 1; e <= c[2] + 1; e++) {
                if (e < 0 || e >= g->nc[2]) continue;
                int64_t cell = (a * g->nc[1] + b) * g->nc[2] + e;
                for (int64_t k = sys->cell_start[cell]; k < sys->cell_start[cell + 1]; k++) {
                    int64_t j = sys->cell_items[k];
                    if (j <= i) continue;
                    if (sys->s.inv_mass[i] == 0.0 && sys->s.inv_mass[j] == 0.0) continue;
                    if (body && body[i] >= 0 && body[i] == body[j]) continue;  /* one clump */
                    double dx = x[3 * j] - x[3 * i], dy = x[3 * j + 1] - x[3 * i + 1],
                           dz = x[3 * j + 2] - x[3 * i + 2];
                    double cut = r[i] + r[j] + skin;
                    if (dx * dx + dy * dy + dz * dz < cut * cut) {
                        if (out) {
                            /* insertion keeps the list sorted by j */
                            int64_t q = m;
                            while (q > 0 && out[q - 1] > (int32_t)j) { out[q] = out[q - 1]; q--; }
                            out[q] = (int32_t)j;
                        }
                        m++;
                    }
                }
            }
        }
    }
    return m;
}

static double point_triangle_dist(const double *p, const double *t) {
    double q[3];
    bc__closest_on_triangle(p, t, t + 3, t + 6, q);
    double d[3] = {p[0] - q[0], p[1] - q[1], p[2] - q[2]};
    return sqrt(dot3(d, d));
}

/* Mesh triangle candidates per sphere: triangles within radius + skin of the centre. */
static bc_status build_mesh_candidates(bc_system *sys, const grid_t *g) {
    const int64_t n = sys->s.n;
    sys->nmc = 0;
    memset(sys->mc_start, 0, sizeof(int64_t) * (size_t)(n + 1));
    if (sys->ntri == 0 || n == 0) return BC_OK;
    double rmax = 0.0;
    for (int64_t i = 0; i < n; i++) if (sys->s.radius[i] > rmax) rmax = sys->s.radius[i];
    const double reach = rmax + sys->p.skin;
    int64_t cap = 0, cnt = 0;
    int64_t *pi = NULL;
    int32_t *pt = NULL;
    for (int64_t t = 0; t < sys->ntri; t++) {
        const double *off = sys->wall_off + 3 * sys->tri_wall[t];
        double v[9];
        for (int k = 0; k < 9; k++) v[k] = sys->tri[9 * t + k] + off[k % 3];
        int64_t lo[3], hi[3];
        int skip = 0;
        for (int d = 0; d < 3; d++) {
            double mn = fmin(v[d], fmin(v[3 + d], v[6 + d])) - reach;
            double mx = fmax(v[d], fmax(v[3 + d], v[6 + d])) + reach;
            double top = g->lo[d] + g->h * (double)g->nc[d];
            if (mx < g->lo[d] || mn > top) { skip = 1; break; }
            lo[d] = cell_coord(g, mn, d);
            hi[d] = cell_coord(g, mx, d);
        }
        if (skip) continue;
        for (int64_t a = lo[0]; a <= hi[0]; a++)
            for (int64_t b = lo[1]; b <= hi[1]; b++)
                for (int64_t e = lo[2]; e <= hi[2]; e++) {
                    int64_t cell = (a * g->nc[1] + b) * g->nc[2] + e;
                    for (int64_t k = sys->cell_start[cell]; k < sys->cell_start[cell + 1]; k++) {
                        int64_t i = sys->cell_items[k];
                        if (point_triangle_dist(sys->s.x + 3 * i, v) >=
                            sys->s.radius[i] + sys->p.skin)
                            continue;
                        if (cnt == cap) {
                            cap = cap ? 2 * cap : 1024;
                            int64_t *npi = realloc(pi, sizeof(int64_t) * (size_t)cap);
                            int32_t *npt = realloc(pt, sizeof(int32_t) * (size_t)cap);
                            if (!npi || !npt) {
                                free(npi ? npi : pi);
                                free(npt ? npt : pt);
                                return BC_ERR_NOMEM;
                            }
                            pi = npi;
                            pt = npt;
                        }
                        pi[cnt] = i;
                        pt[cnt] = (int32_t)t;
                        cnt++;
                    }
                }
    }
    if (cnt > sys->cap_mc) {
        free(sys->mc_tri);
        sys->mc_tri = malloc(sizeof(int32_t) * (size_t)cnt);
        if (!sys->mc_tri) { free(pi); free(pt); sys->cap_mc = 0; return BC_ERR_NOMEM; }
        sys->cap_mc = cnt;
    }
    /* counting sort by sphere; triangles stay in increasing order per sphere */
    for (int64_t k = 0; k < cnt; k++) sys->mc_start[pi[k] + 1]++;
    for (int64_t i = 0; i < n; i++) sys->mc_start[i + 1] += sys->mc_start[i];
    int64_t *fill = malloc(sizeof(int64_t) * (size_t)n);
    if (!fill) { free(pi); free(pt); return BC_ERR_NOMEM; }
    memcpy(fill, sys->mc_start, sizeof(int64_t) * (size_t)n);
    for (int64_t k = 0; k < cnt; k++) sys->mc_tri[fill[pi[k]]++] = pt[k];
    free(fill);
    free(pi);
    free(pt);
    sys->nmc = cnt;
    return BC_OK;
}

bc_status bc__build(bc_system *sys) {
    const int64_t n = sys->s.n;
    grid_t g;
    bc_status st = make_grid(sys, &g);
    if (st != BC_OK) return st;

    int64_t *start = calloc((size_t)(n + 1), sizeof(int64_t));
    if (!start) return BC_ERR_NOMEM;
#pragma omp parallel for schedule(dynamic, 256) num_threads(NT(sys)) if(n >= 1024)
    for (int64_t i = 0; i < n; i++) start[i + 1] = pairs_of(sys, &g, i, NULL);
    for (int64_t i = 0; i < n; i++) start[i + 1] += start[i];
    const int64_t np = start[n];

    /* the per-pair results and constants are not carried over: free them first, so that the
     * peak memory of a rebuild holds only the lists and histories twice */
    free(sys->pf); free(sys->pk); free(sys->inc);
    sys->pf = NULL; sys->pk = NULL; sys->inc = NULL;
    const int hs = sys->hs;
    int32_t *nj = malloc(sizeof(int32_t) * (size_t)(np > 0 ? np : 1));
    double *nh = calloc((size_t)(np > 0 ? np : 1) * (size_t)hs, sizeof(double));
    double *nf = calloc((size_t)(np > 0 ? np : 1) * PF, sizeof(double));
    uint8_t *na = calloc((size_t)(np > 0 ? np : 1), 1);
    int64_t *ninc = malloc(sizeof(int64_t) * (size_t)(np > 0 ? np : 1));
    /* spheres all alike (one material, radius, mass and stiffness, none fixed): every pair has
     * the same constants, so one record serves all pairs (stride 0) and the pair loop streams
     * 32 bytes less per pair */
    int alike = n >= 2;
    for (int64_t i = 1; i < n && alike; i++)
        alike = sys->s.mat[i] == sys->s.mat[0] && sys->s.radius[i] == sys->s.radius[0] &&
                sys->s.inv_mass[i] == sys->s.inv_mass[0] && sys->s.kbody[i] == sys->s.kbody[0];
    alike = alike && sys->s.inv_mass[0] > 0.0;
    sys->pks = alike ? 0 : PK;
    double *nk = malloc(sizeof(double) * PK * (size_t)(np > 0 && !alike ? np : 1));
    if (!nj || !nh || !nf || !na || !ninc || !nk) {
        free(start); free(nj); free(nh); free(nf); free(na); free(ninc); free(nk);
        return BC_ERR_NOMEM;
    }
#pragma omp parallel for schedule(dynamic, 256) num_threads(NT(sys)) if(n >= 1024)
    for (int64_t i = 0; i < n; i++) {
        pairs_of(sys, &g, i, nj + start[i]);
        for (int64_t k = start[i]; k < start[i + 1] && !alike; k++)
            bc__pair_constants(sys, i, nj[k], nk + PK * k);
    }

    if (alike) bc__pair_constants(sys, 0, 1, nk);

    /* carry the history over: merge the old and new sorted lists of each i */
    const int64_t *os = sys->old_start ? sys->old_start : sys->nb_start;
    const int32_t *oj = sys->old_start ? sys->old_j : sys->nb_j;
    const double *oh = sys->old_start ? sys->old_h : sys->ph;
    const int ohs = sys->old_start ? PH : hs;   /* imported history comes with PH doubles */
    const uint8_t *oa = sys->old_start ? NULL : sys->pact;
    if (os) {
#pragma omp parallel for schedule(dynamic, 256) num_threads(NT(sys)) if(n >= 1024)
        for (int64_t i = 0; i < n; i++) {
            int64_t a = os[i], ae = os[i + 1], b = start[i], be = start[i + 1];
            while (a < ae && b < be) {
                if (oj[a] == nj[b]) {
                    memcpy(nh + hs * b, oh + ohs * a, sizeof(double) * (size_t)hs);
                    if (oa) {
                        na[b] = oa[a];
                    } else {
                        na[b] = 1;   /* exported only while in contact */
                    }
                    a++;
                    b++;
                } else if (oj[a] < nj[b]) {
                    a++;
                } else {
                    b++;
                }
            }
        }
    }
    if (sys->old_start) {
        free(sys->old_start); free(sys->old_j); free(sys->old_h);
        sys->old_start = NULL; sys->old_j = NULL; sys->old_h = NULL;
    }
    free(sys->nb_start); free(sys->nb_j); free(sys->ph); free(sys->pact);
    sys->pk = nk;
    sys->nb_start = start;
    sys->nb_j = nj;
    sys->ph = nh;
    sys->pf = nf;
    sys->pact = na;
    sys->inc = ninc;
    sys->npairs = np;

    /* reverse lists for the gather: for sphere s, the pairs (i, s) by increasing i */
    int64_t *is = sys->inc_start;
    memset(is, 0, sizeof(int64_t) * (size_t)(n + 1));
    for (int64_t k = 0; k < np; k++) is[nj[k] + 1]++;
    for (int64_t i = 0; i < n; i++) is[i + 1] += is[i];
    int64_t *fill = malloc(sizeof(int64_t) * (size_t)(n > 0 ? n : 1));
    if (!fill) return BC_ERR_NOMEM;
    memcpy(fill, is, sizeof(int64_t) * (size_t)n);
    for (int64_t i = 0; i < n; i++)
        for (int64_t k = start[i]; k < start[i + 1]; k++) ninc[fill[nj[k]]++] = k;
    free(fill);

    /* planes within reach of each sphere */
    for (int64_t i = 0; i < n; i++) {
        uint64_t m = 0;
        for (int32_t p = 0; p < sys->nplanes && p < 64; p++) {
            const bc_wall *wl = sys->walls + sys->planes[p];
            const double *off = sys->wall_off + 3 * sys->planes[p];
            double rel[3] = {sys->s.x[3 * i] - wl->point[0] - off[0],
                             sys->s.x[3 * i + 1] - wl->point[1] - off[1],
                             sys->s.x[3 * i + 2] - wl->point[2] - off[2]};
            if (dot3(rel, wl->normal) < sys->s.radius[i] + sys->p.skin) m |= (uint64_t)1 << p;
        }
        sys->pmask[i] = m;
    }

    st = build_mesh_candidates(sys, &g);
    if (st != BC_OK) return st;

    memcpy(sys->x_build, sys->s.x, sizeof(double) * 3 * (size_t)n);
    memcpy(sys->wall_off_build, sys->wall_off, sizeof(double) * 3 * (size_t)sys->nwalls);
    sys->steps_since_build = 0;
    sys->nbuilds++;
    sys->need_build = 0;
    return BC_OK;
}
