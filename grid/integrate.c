#include "grid/integrate.h"
#include "grid/task_pool.h"
#include "grid/integrate_int.h"
#include "grid/closure_hull.h"
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

struct integrator {
    integrate_opts o;
    grid_block **list; /* this frame's blocks */
    uint8_t *mode;     /* per listed block: 1 project every point, 2 all free space */
    size_t n, lcap;
    float *depth;      /* this frame's depth in metres, 0 = none, -L: free up to z-depth L (a flying
                        * pixel, edge[i] > 0: and hidden behind its far depth edge[i]) */
    size_t depth_cap;
    float *edge;       /* edge filter: per pixel 0 or a flying pixel's far depth; near depths; 7 W scratch */
    size_t edge_cap;
    float *tmin, *tmax; /* per TILE x TILE pixels: min / max valid depth (+inf / -inf if none) */
    uint8_t *tflag;     /* per tile: TILE_NOEVIDENCE | TILE_FREE | TILE_EDGE pixels present */
    size_t tile_cap;
    uint64_t rcp[512]; /* ceil(2^32 / d): exact x / d for x < 2^16, d < 512 */
    task_pool *pool;   /* not owned; NULL: one thread */
    /* per listed block: the box of changed points; ext: its hull maxima changed (were old) */
    struct upd { int has, ext; int lo[3], hi[3]; int32_t old[GRID_HULL_K]; } *upd;
    size_t ucap;
    struct wstat { uint64_t points, flips; char pad[48]; } ws[64]; /* per pool worker */
};

#define TILE 8
#define TILE_NOEVIDENCE 1 /* a pixel with no return that is no evidence */
#define TILE_FREE 2       /* a pixel with no return that sees free space */
#define TILE_EDGE 4       /* a flying pixel: free up to a depth, then no evidence, hidden behind its far one */
#define SETTLE_WEIGHT 8   /* free space seen this often, wholly in front of surfaces, is left alone */

void integrate_default_opts(integrate_opts *o, double spacing)
{
    memset(o, 0, sizeof *o);
    o->truncation = 3 * spacing;
    o->max_weight = 64;
    o->min_range = 0.1;
    o->max_range = 10.0;
    o->auto_margin = 0.25;
    o->auto_max_blocks = 65536;
    o->slice_value = GRID_LOGODDS_ONE;
}

integrator *integrator_new(const integrate_opts *o)
{
    integrator *it = calloc(1, sizeof *it);
    if (!it)
        return NULL;
    if (o)
        it->o = *o;
    else
        integrate_default_opts(&it->o, 1.0);
    for (uint64_t d = 1; d < 512; d++)
        it->rcp[d] = ((UINT64_C(1) << 32) + d - 1) / d;
    return it;
}

void integrator_free(integrator *it)
{
    if (!it)
        return;
    free(it->list);
    free(it->mode);
    free(it->depth);
    free(it->edge);
    free(it->tmin);
    free(it->tmax);
    free(it->tflag);
    free(it->upd);
    free(it);
}

void integrator_set_pool(integrator *it, task_pool *pool) { it->pool = task_pool_threads(pool) <= 64 ? pool : NULL; }

const integrate_opts *integrator_opts(const integrator *it) { return &it->o; }

void integrator_set_edge_filter(integrator *it, double edge_filter) { it->o.edge_filter = edge_filter; }

static int list_add(integrator *it, grid_block *b)
{
    if (it->n == it->lcap) {
        size_t cap = it->lcap ? 2 * it->lcap : 256;
        grid_block **l = realloc(it->list, cap * sizeof *l);
        if (l)
            it->list = l;
        uint8_t *m = realloc(it->mode, cap);
        if (m)
            it->mode = m;
        if (!l || !m)
            return -1;
        it->lcap = cap;
    }
    it->list[it->n++] = b;
    return 0;
}

/* ---- depth ---- */

typedef struct depth_view {
    double A[9], b[3];  /* lattice -> camera */
    double M[9], P0[3]; /* camera ray (xn, yn, 1) per metre of z -> lattice: p = P0 + z M (xn,yn,1) */
    double fx, fy, cx, cy;
    int W, H;
    double zmin, zmax;
} depth_view;

static void make_view(depth_view *v, const lattice_xf *xf, const frame *f)
{
    const double *Rc = f->pose.R, *tc = f->pose.t, *R = xf->R, *t = xf->t, s = xf->s;
    /* A = s Rc^T R ; b = Rc^T (t - tc) ; M = R^T Rc / s ; P0 = R^T (tc - t) / s */
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double a = 0, m = 0;
            for (int k = 0; k < 3; k++) {
                a += Rc[3 * k + i] * R[3 * k + j];
                m += R[3 * k + i] * Rc[3 * k + j];
            }
            v->A[3 * i + j] = s * a;
            v->M[3 * i + j] = m / s;
        }
    for (int i = 0; i < 3; i++) {
        double bb = 0, p = 0;
        for (int k = 0; k < 3; k++) {
            bb += Rc[3 * k + i] * (t[k] - tc[k]);
            p += R[3 * k + i] * (tc[k] - t[k]);
        }
        v->b[i] = bb;
        v->P0[i] = p / s;
    }
    v->fx = f->K.fx, v->fy = f->K.fy, v->cx = f->K.cx, v->cy = f->K.cy;
    v->W = (int)f->width, v->H = (int)f->height;
}

static int to_metres(integrator *it, const frame *f, const depth_view *v)
{
    size_t n = (size_t)v->W * (size_t)v->H;
    if (n > it->depth_cap) {
        float *d = realloc(it->depth, n * sizeof *d);
        if (!d)
            return -1;
        it->depth = d;
        it->depth_cap = n;
    }
    for (int y = 0; y < v->H; y++) {
        const uint8_t *row = f->data + (size_t)y * f->stride;
        float *out = it->depth + (size_t)y * (size_t)v->W;
        for (int x = 0; x < v->W; x++) {
            double m;
            if (f->format == FRAME_Z16) {
                uint16_t mm;
                memcpy(&mm, row + 2 * x, 2);
                m = mm * 0.001;
            } else {
                float fl;
                memcpy(&fl, row + 4 * x, 4);
                m = isfinite(fl) ? fl : 0;
            }
            out[x] = (m >= v->zmin && m <= v->zmax) ? (float)m : 0.0f;
        }
    }
    return 0;
}

/* No-return pixels that may count as free space (no_return_free > 0) become -no_return_free; those within
 * k pixels of a valid one stay 0 (no evidence): a ray that just misses an object passes
 * within the truncation of its surface, and calling it free would pull the surface inwards.
 * k = the truncation seen at the nearest valid depth. Separable max filter of the valid mask. */
static int mark_free(integrator *it, const depth_view *v)
{
    const int W = v->W, H = v->H;
    float dmin = INFINITY;
    size_t n = (size_t)W * (size_t)H;
    for (size_t i = 0; i < n; i++)
        if (it->depth[i] > 0 && it->depth[i] < dmin)
            dmin = it->depth[i];
    int k = dmin == INFINITY ? 0 : (int)ceil(it->o.truncation * fmax(v->fx, v->fy) / dmin);
    if (k > W + H)
        k = W + H;
    uint8_t *near = malloc(n ? n : 1);
    if (!near)
        return -1;
    for (int y = 0; y < H; y++) { /* horizontal: running count of valid pixels in [x-k, x+k] */
        const float *d = it->depth + (size_t)y * (size_t)W;
        int cnt = 0;
        for (int x = 0; x < W && x <= k - 1; x++)
            cnt += d[x] > 0;
        for (int x = 0; x < W; x++) {
            if (x + k < W)
                cnt += d[x + k] > 0;
            if (x - k - 1 >= 0)
                cnt -= d[x - k - 1] > 0;
            near[(size_t)y * (size_t)W + (size_t)x] = cnt > 0;
        }
    }
    for (int x = 0; x < W; x++) { /* vertical */
        int cnt = 0;
        for (int y = 0; y < H && y <= k - 1; y++)
            cnt += near[(size_t)y * (size_t)W + (size_t)x];
        for (int y = 0; y < H; y++) {
            if (y + k < H)
                cnt += near[(size_t)(y + k) * (size_t)W + (size_t)x];
            if (y - k - 1 >= 0)
                cnt -= near[(size_t)(y - k - 1) * (size_t)W + (size_t)x];
            float *d = &it->depth[(size_t)y * (size_t)W + (size_t)x];
            if (*d == 0 && !cnt)
                *d = -fmaxf((float)it->o.no_return_free, FLT_MIN);
        }
    }
    free(near);
    return 0;
}

/* Per-tile depth range of the valid pixels; *valid counts them. A flying pixel (edge: not NULL)
 * spans its near depth (its free depth plus the truncation) to its far depth edge[i]. */
static int make_tiles(integrator *it, const depth_view *v, const float *edge, uint64_t *valid)
{
    uint64_t n_valid = 0;
    int tw = (v->W + TILE - 1) / TILE, th = (v->H + TILE - 1) / TILE;
    size_t n = (size_t)tw * (size_t)th;
    if (n > it->tile_cap) {
        float *a = realloc(it->tmin, n * sizeof *a);
        if (a)
            it->tmin = a;
        float *b = realloc(it->tmax, n * sizeof *b);
        if (b)
            it->tmax = b;
        uint8_t *c = realloc(it->tflag, n);
        if (c)
            it->tflag = c;
        if (!a || !b || !c)
            return -1;
        it->tile_cap = n;
    }
    for (size_t i = 0; i < n; i++) {
        it->tmin[i] = INFINITY;
        it->tmax[i] = -INFINITY;
        it->tflag[i] = 0;
    }
    for (int y = 0; y < v->H; y++) {
        const float *row = it->depth + (size_t)y * (size_t)v->W;
        float *mn = it->tmin + (size_t)(y / TILE) * (size_t)tw, *mx = it->tmax + (size_t)(y / TILE) * (size_t)tw;
        uint8_t *fl = it->tflag + (size_t)(y / TILE) * (size_t)tw;
        for (int x = 0; x < v->W; x++) {
            float d = row[x];
            if (d == 0) {
                fl[x / TILE] |= TILE_NOEVIDENCE;
                continue;
            }
            const float far = d < 0 && edge ? edge[(size_t)y * (size_t)v->W + (size_t)x] : 0;
            if (far > 0) {
                fl[x / TILE] |= TILE_EDGE;
                mn[x / TILE] = fminf(mn[x / TILE], -d + (float)it->o.truncation);
                mx[x / TILE] = fmaxf(mx[x / TILE], far);
                continue;
            } else if (d < 0) {
                fl[x / TILE] |= TILE_FREE;
                d = 1e30f; /* free as far as no_return_free: behind nothing, in front of everything */
            } else {
                n_valid++;
            }
            if (d < mn[x / TILE])
                mn[x / TILE] = d;
            if (d > mx[x / TILE])
                mx[x / TILE] = d;
        }
    }
    *valid = n_valid;
    return 0;
}

/* What this view can do to a box of positions: 0 nothing (outside the frustum, settled free
 * space wholly in front of the surface, or wholly hidden with nothing left to mark), 1 project
 * every point, 2 all free space (no projection), 3 all hidden behind the surface (only never-
 * seen points are marked). Conservative: it skips or shortcuts only where the per-point
 * update would give the same values. */
static int box_mode(const integrator *it, const depth_view *v, const int lo[3], int size, int settled,
                    int settled_occluded, double trunc)
{
    int out_l = 0, out_r = 0, out_t = 0, out_b = 0, near = 0, far = 0, behind = 0;
    double umin = INFINITY, umax = -INFINITY, wmin = INFINITY, wmax = -INFINITY, zlo = INFINITY, zhi = -INFINITY;
    for (int c = 0; c < 8; c++) { /* the box [lo, lo + size]: holds the positions lo .. lo + size - 1 */
        double p[3] = {lo[0] + (c & 1 ? size : 0), lo[1] + (c & 2 ? size : 0), lo[2] + (c & 4 ? size : 0)};
        double q[3];
        for (int i = 0; i < 3; i++)
            q[i] = v->A[3 * i] * p[0] + v->A[3 * i + 1] * p[1] + v->A[3 * i + 2] * p[2] + v->b[i];
        zlo = fmin(zlo, q[2]);
        zhi = fmax(zhi, q[2]);
        behind += q[2] < v->zmin * (1 - 1e-4); /* margins: the per-point test runs in float */
        if (q[2] <= v->zmin * (1 + 1e-4) + 1e-6) {
            near++;
            continue;
        }
        if (q[2] > v->zmax + trunc)
            far++;
        double u = v->fx * q[0] / q[2] + v->cx, w = v->fy * q[1] / q[2] + v->cy;
        umin = fmin(umin, u), umax = fmax(umax, u), wmin = fmin(wmin, w), wmax = fmax(wmax, w);
        out_l += u < -0.51;
        out_r += u > v->W - 0.49;
        out_t += w < -0.51;
        out_b += w > v->H - 0.49;
    }
    if (behind == 8 || far == 8)
        return 0;
    if (near) /* straddles the near plane: keep */
        return 1;
    if (out_l == 8 || out_r == 8 || out_t == 8 || out_b == 8)
        return 0;
    /* pixels the block's points can round to (perspective keeps them in the corners' hull) */
    int tw = (v->W + TILE - 1) / TILE;
    int u0 = (int)floor(umin) - 1, u1 = (int)ceil(umax) + 1, w0 = (int)floor(wmin) - 1, w1 = (int)ceil(wmax) + 1;
    int inside = u0 >= 0 && w0 >= 0 && u1 <= v->W - 1 && w1 <= v->H - 1;
    u0 = u0 < 0 ? 0 : u0, w0 = w0 < 0 ? 0 : w0;
    u1 = u1 > v->W - 1 ? v->W - 1 : u1, w1 = w1 > v->H - 1 ? v->H - 1 : w1;
    float dmin = INFINITY, dmax = -INFINITY;
    unsigned flags = 0;
    for (int ty = w0 / TILE; ty <= w1 / TILE; ty++)
        for (int tx = u0 / TILE; tx <= u1 / TILE; tx++) {
            size_t t = (size_t)ty * (size_t)tw + (size_t)tx;
            dmin = fminf(dmin, it->tmin[t]);
            dmax = fmaxf(dmax, it->tmax[t]);
            flags |= it->tflag[t];
        }
    if (dmax == -INFINITY) /* no valid pixel there */
        return 0;
    if (zlo > dmax + trunc + 1e-4 * (1 + dmax)) /* every point in view is occluded (dmax: flying pixels' far) */
        return !inside || (flags & (TILE_NOEVIDENCE | TILE_FREE)) ? 1 : settled_occluded ? 0 : 3;
    int in_front = zhi + trunc < dmin - 1e-4 * (1 + dmin);
    if (settled && in_front) /* free space, settled */
        return 0;
    /* every point sees free space: the same update for all, no projection needed */
    if (in_front && inside && !(flags & TILE_NOEVIDENCE) &&
        (!(flags & TILE_FREE) || zhi < it->o.no_return_free * (1 - 1e-4)))
        return 2;
    return 1;
}

static int block_needs_update(const integrator *it, const depth_view *v, const grid_block *b, double trunc)
{
    int lo[3] = {b->b[0] * GRID_B, b->b[1] * GRID_B, b->b[2] * GRID_B};
    return box_mode(it, v, lo, GRID_B, b->settled, b->occluded, trunc);
}

static int push_box(flip_list *flips, const int lo[3], const int hi[3])
{
    for (int c = 0; c < 8; c++)
        if (flip_list_push(flips, c & 1 ? hi[0] : lo[0], c & 2 ? hi[1] : lo[1], c & 4 ? hi[2] : lo[2]))
            return -1;
    return 0;
}

/* Writes only block b; the box of its changed points goes to *box (the caller pushes it), the
 * counts to *st: blocks can be updated in parallel. mode: box_mode()'s 1 (project), 2 (all
 * free space), 3 (all hidden behind the surface). */
static void update_block(const integrator *it, const grid_t *g, const depth_view *v, grid_block *b, int mode,
                         struct upd *box, struct wstat *st)
{
    const int all_free = mode == 2;
    const integrate_opts *o = &it->o;
    const int step = grid_lattice(g) == LATTICE_FCC ? 2 : 1;
    const double *A = v->A;
    const double dx[3] = {A[0] * step, A[3] * step, A[6] * step};
    const double fx = v->fx, fy = v->fy, cx = v->cx + 0.5, cy = v->cy + 0.5; /* +0.5: round to nearest */
    const int W = v->W, H = v->H;
    const int wcap = o->max_weight < 1 ? 1 : o->max_weight > 254 ? 254 : o->max_weight;
    const uint8_t mw = grid_min_weight(g), unk = b->in_volume;
    hull_cut cut; /* hidden points count only in the closure hull: tested per point where it cuts b */
    const grid_hull *hull = grid_hull_get(g);
    const int hcls = unk ? hull_classify(hull->closure, hull->h, b->b, &cut) : HULL_OUT;
#define IN_HULL() (hcls == HULL_IN || (hcls == HULL_CUT && hull_cut_contains(&cut, x0 + lx, y0 + ly, z0 + lz)))
    int hid = 0, ext_saved = 0, ext_rescan = 0;
    const float *depth = it->depth, *edge = it->o.edge_filter != 0 ? it->edge : NULL;
    const int x0 = b->b[0] * GRID_B, y0 = b->b[1] * GRID_B, z0 = b->b[2] * GRID_B;
    uint64_t points = 0;
    const float ffx = (float)fx, ffy = (float)fy, fcx = (float)cx, fcy = (float)cy, fzmin = (float)v->zmin;
    const float ftr = (float)o->truncation, qscale = (float)GRID_V_MAX / (float)o->truncation;
    const float fW = (float)W, fH = (float)H;
    const float fdx0 = (float)dx[0], fdx1 = (float)dx[1], fdx2 = (float)dx[2];
    int clo[3] = {GRID_B, GRID_B, GRID_B}, chi[3] = {-1, -1, -1};
    const int settle = wcap < SETTLE_WEIGHT ? wcap : SETTLE_WEIGHT;
    const uint64_t *rcp = it->rcp;
    int settled = 1, occluded = 1;
    /* a block that is neither skipped nor wholly free is refined once: its eight octants are
     * classified the same way, so only octants that straddle a surface project every point */
    const int H2 = GRID_B / 2;
    for (int oct = 0; oct < 8; oct++) {
        int olo[3] = {x0 + (oct & 1 ? H2 : 0), y0 + (oct & 2 ? H2 : 0), z0 + (oct & 4 ? H2 : 0)};
        int free_here = all_free, hidden_here = mode == 3;
        if (mode == 1) {
            int m = box_mode(it, v, olo, H2, 0, 0, o->truncation);
            if (!m) {
                settled = 0; /* not looked at: unknown whether settled */
                occluded = 0;
                continue;
            }
            free_here = m == 2;
            hidden_here = m == 3;
        }
    for (int lz = olo[2] - z0; lz < olo[2] - z0 + H2; lz++)
        for (int ly = olo[1] - y0; ly < olo[1] - y0 + H2; ly++) {
            int lx0 = (olo[0] - x0) + (step == 2 ? ((ly + lz + olo[0] - x0) & 1) : 0);
            const int lx_end = olo[0] - x0 + H2;
            double p[3] = {x0 + lx0, y0 + ly, z0 + lz};
            /* the row start in double (large coordinates), the 8..16 steps along it in float */
            float c0 = (float)(A[0] * p[0] + A[1] * p[1] + A[2] * p[2] + v->b[0]);
            float c1 = (float)(A[3] * p[0] + A[4] * p[1] + A[5] * p[2] + v->b[1]);
            float c2 = (float)(A[6] * p[0] + A[7] * p[1] + A[8] * p[2] + v->b[2]);
            const int row = (lz * GRID_B + ly) * GRID_B;
            int8_t *val = b->v + row;
            uint8_t *wt = b->w + row;
            for (int lx = lx0; lx < lx_end; lx += step, c0 += fdx0, c1 += fdx1, c2 += fdx2) {
                int ow = wt[lx], ov = val[lx];
                /* a never-seen point hidden behind the surface is marked (v = 1): now solid */
#define MARK_HIDDEN()                                                                                         \
    do {                                                                                                      \
        val[lx] = 1;                                                                                          \
        hid = 1;                                                                                              \
        if (!IN_HULL())                                                                                       \
            break;                                                                                            \
        b->n_occupied++;                                                                                      \
        grid_block_flip_bit(b, row + lx);                                                                     \
        st->flips++;                                                                                          \
        const int l_[3] = {lx, ly, lz};                                                                       \
        for (int a_ = 0; a_ < 3; a_++) {                                                                      \
            clo[a_] = l_[a_] < clo[a_] ? l_[a_] : clo[a_];                                                    \
            chi[a_] = l_[a_] > chi[a_] ? l_[a_] : chi[a_];                                                    \
        }                                                                                                     \
    } while (0)
                if (hidden_here) { /* every point hidden behind the surface: only the mark */
                    if (!ow && !ov && unk)
                        MARK_HIDDEN();
                    settled = 0;
                    continue;
                }
                if (free_here || c2 > fzmin) {
                    float sdf = ftr;
                    if (!free_here) {
                        float inv = 1.0f / c2;
                        float u = ffx * c0 * inv + fcx, w = ffy * c1 * inv + fcy;
                        sdf = -INFINITY;
                        if (u >= 0 && w >= 0 && u < fW && w < fH) {
                            size_t pix = (size_t)(int)w * (size_t)W + (size_t)(int)u;
                            float d = depth[pix];
                            sdf = d > 0 ? d - c2 : (d < 0 && c2 <= -d ? ftr : -INFINITY); /* free up to -d */
                            /* hidden: behind a valid pixel's surface, or a flying one's far depth */
                            if (((d > 0 && sdf < -ftr) || (d < 0 && edge && edge[pix] > 0 && c2 > edge[pix])) &&
                                !ow && !ov && unk) {
                                MARK_HIDDEN();
                                ov = 1;
                            }
                        }
                    }
                    {
                        if (sdf >= -ftr) {
                            int q = sdf >= ftr ? -GRID_V_MAX : (int)lrintf(-sdf * qscale);
                            int nv, nw;
                            if (!ow) {
                                nv = q;
                                nw = 1;
                            } else {
                                int num = ov * ow + q, den = ow + 1; /* round half away from zero */
                                uint32_t an = (uint32_t)(2 * (num >= 0 ? num : -num) + den);
                                int qd = (int)(((uint64_t)an * rcp[2 * den]) >> 32); /* exact an / (2 den) */
                                nv = num >= 0 ? qd : -qd;
                                nw = ow + 1 > wcap ? wcap : ow + 1;
                            }
                            points++;
                            if (nv != ov || nw != ow) {
                                const unsigned hin = hcls == HULL_CUT ? (ow >= mw && nw >= mw) || IN_HULL() : hcls == HULL_IN;
                                int was = grid_occ_rule(ov, (unsigned)ow, mw, hin),
                                    now = grid_occ_rule(nv, (unsigned)nw, mw, hin);
                                hid |= nw < mw && nv > -GRID_V_MAX;
                                val[lx] = (int8_t)nv;
                                wt[lx] = (uint8_t)nw;
                                if (was != now) {
                                    b->n_occupied += now ? 1u : (uint32_t)-1;
                                    grid_block_flip_bit(b, row + lx);
                                    st->flips++;
                                }
                                /* what placement reads changed: the occupancy, an observed
                                 * value, or whether the point is observed at all */
                                if (was != now || (nv != ov && nw >= mw) || (ow < mw && nw >= mw)) {
                                    /* observed occupied before or now, not both: the block's hull maxima */
                                    if (nw >= mw && (ow >= mw && ov > 0) != (nv > 0))
                                        hull_ext_change(b, hull->h, box->old, &ext_saved, &ext_rescan, x0 + lx, y0 + ly,
                                                        z0 + lz, nv > 0);
                                    int l[3] = {lx, ly, lz};
                                    for (int a = 0; a < 3; a++) {
                                        clo[a] = l[a] < clo[a] ? l[a] : clo[a];
                                        chi[a] = l[a] > chi[a] ? l[a] : chi[a];
                                    }
                                }
                                ow = nw, ov = nv;
                            }
                        }
                    }
                }
                settled &= ow >= settle && ov == -GRID_V_MAX;
                occluded &= ow > 0 || ov > 0;
            }
        }
    }
#undef MARK_HIDDEN
#undef IN_HULL
    b->hidden |= (uint8_t)hid;
    if (ext_rescan) /* a point that held a maximum left: from the values, in the parallel job */
        hull_block_extent(b, mw, grid_lattice(g));
    box->ext = ext_saved && memcmp(box->old, b->ext, sizeof box->old);
    b->settled = (uint8_t)settled;
    b->occluded = (uint8_t)(occluded && mode != 3 ? 1 : mode == 3 && unk);
    st->points += points;
    box->has = chi[0] >= 0;
    if (box->has)
        for (int a = 0; a < 3; a++) {
            box->lo[a] = (a == 0 ? x0 : a == 1 ? y0 : z0) + clo[a];
            box->hi[a] = (a == 0 ? x0 : a == 1 ? y0 : z0) + chi[a];
        }
}

typedef struct upd_ctx { integrator *it; grid_t *g; const depth_view *v; } upd_ctx;

static void update_one(void *arg, size_t i, int worker)
{
    upd_ctx *c = arg;
    update_block(c->it, c->g, c->v, c->it->list[i], c->it->mode[i], &c->it->upd[i], &c->it->ws[worker]);
}

static int valid_opts(const integrate_opts *o, char *err, size_t errlen)
{
    if (!(o->truncation > 0 && isfinite(o->truncation) && o->max_weight >= 1 && o->max_weight <= 254 &&
          o->max_range > o->min_range && o->min_range >= 0)) {
        snprintf(err, errlen, "bad integrator options (truncation > 0, max_weight 1..254, ranges ordered)");
        return 0;
    }
    return 1;
}

static int depth_prepare(integrator *it, const grid_t *g, const frame *f, depth_view *v, char *err, size_t errlen)
{
    const integrate_opts *o = &it->o;
    if (!integ_frame_size_ok(f, f->format == FRAME_Z16 ? 2 : 4, err, errlen))
        return -1;
    if (!(f->K.fx > 0 && f->K.fy > 0 && isfinite(f->K.fx) && isfinite(f->K.fy) && isfinite(f->K.cx) &&
          isfinite(f->K.cy))) {
        snprintf(err, errlen, "depth frame without valid intrinsics (fx=%g fy=%g)", f->K.fx, f->K.fy);
        return -1;
    }
    if (!integ_pose_ok(&f->pose)) {
        snprintf(err, errlen, "depth frame pose is not a finite rotation and translation");
        return -1;
    }
    if (!valid_opts(o, err, errlen))
        return -1;
    make_view(v, grid_xf(g), f);
    v->zmin = o->min_range > 0 ? o->min_range : 1e-6;
    v->zmax = o->max_range;
    if (to_metres(it, f, v)) {
        snprintf(err, errlen, "out of memory integrating a depth frame");
        return -1;
    }
    return 0;
}

int integrate_auto_volume(integrator *it, grid_t *g, const frame *f, flip_list *flips, char *err, size_t errlen)
{
    depth_view v;
    if (depth_prepare(it, g, f, &v, err, errlen))
        return -1;
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    const double *Rc = f->pose.R, *tc = f->pose.t;
    for (int y = 0; y < v.H; y++)
        for (int x = 0; x < v.W; x++) {
            double d = it->depth[(size_t)y * (size_t)v.W + (size_t)x];
            if (d <= 0)
                continue;
            double c[3] = {(x - v.cx) / v.fx * d, (y - v.cy) / v.fy * d, d};
            for (int i = 0; i < 3; i++) {
                double w = tc[i] + Rc[3 * i] * c[0] + Rc[3 * i + 1] * c[1] + Rc[3 * i + 2] * c[2];
                lo[i] = fmin(lo[i], w);
                hi[i] = fmax(hi[i], w);
            }
        }
    if (!(lo[0] <= hi[0])) {
        snprintf(err, errlen, "no working volume yet: the first depth frame has no valid pixel (set --volume)");
        return -1;
    }
    double ext = fmax(hi[0] - lo[0], fmax(hi[1] - lo[1], hi[2] - lo[2]));
    double m = fmin(0.5 * ext, it->o.auto_margin) + 2 * it->o.truncation;
    for (int i = 0; i < 3; i++)
        lo[i] -= m, hi[i] += m;
    int blo[3], bhi[3];
    grid_volume_from_world(g, lo, hi, blo, bhi);
    uint64_t nb = 1;
    for (int a = 0; a < 3; a++)
        nb *= (uint64_t)(bhi[a] - blo[a] + 1);
    if (nb > it->o.auto_max_blocks) {
        snprintf(err, errlen,
                 "the automatic working volume (%.2f..%.2f, %.2f..%.2f, %.2f..%.2f m) would hold %llu blocks, "
                 "more than %llu: set --volume",
                 lo[0], hi[0], lo[1], hi[1], lo[2], hi[2], (unsigned long long)nb,
                 (unsigned long long)it->o.auto_max_blocks);
        return -1;
    }
    int r = grid_set_volume(g, blo, bhi, flips);
    if (r) {
        snprintf(err, errlen, r == -2 ? "out of memory creating the working volume" : "bad working volume");
        return -1;
    }
    return 0;
}

int integ_depth(integrator *it, grid_t *g, const frame *f, flip_list *flips, integrate_stats *st,
                           char *err, size_t errlen)
{
    int vlo[3], vhi[3];
    if (!grid_volume(g, vlo, vhi)) {
        if (integrate_auto_volume(it, g, f, flips, err, errlen))
            return -1;
        grid_volume(g, vlo, vhi);
    }
    depth_view v;
    if (depth_prepare(it, g, f, &v, err, errlen))
        return -1;
    uint64_t valid = 0;
    /* the edge filter: classified on the measured depths, applied after mark_free */
    const size_t npx = (size_t)v.W * (size_t)v.H;
    float *edge = it->o.edge_filter != 0 ? depth_edges_buffer(&it->edge, &it->edge_cap, v.W, v.H) : NULL;
    if (it->o.edge_filter != 0 && !edge)
        goto oom;
    if (edge)
        st->edge_pixels += depth_edges_mark(it->depth, v.W, v.H, it->o.edge_filter, 1 / fmin(v.fx, v.fy), edge + npx,
                                            edge, edge + 2 * npx);
    if (it->o.no_return_free > 0 && mark_free(it, &v))
        goto oom;
    if (edge)
        depth_edges_apply(it->depth, edge + npx, npx, (float)it->o.truncation);
    if (make_tiles(it, &v, edge, &valid))
        goto oom;
    st->pixels += valid;
    it->n = 0;
    uint64_t skipped = 0;
    for (int bz = vlo[2]; bz <= vhi[2]; bz++)
        for (int by = vlo[1]; by <= vhi[1]; by++)
            for (int bx = vlo[0]; bx <= vhi[0]; bx++) {
                grid_block *b = (grid_block *)grid_find_block(g, bx, by, bz);
                if (!b) /* the volume's blocks all exist; nothing else is written */
                    continue;
                int mode = block_needs_update(it, &v, b, it->o.truncation);
                if (!mode) {
                    skipped++;
                    continue;
                }
                if (list_add(it, b))
                    goto oom;
                it->mode[it->n - 1] = (uint8_t)mode;
                st->blocks_free += mode == 2;
            }
    if (it->n > it->ucap) {
        struct upd *u = realloc(it->upd, it->n * sizeof *u);
        if (!u)
            goto oom;
        it->upd = u;
        it->ucap = it->n;
    }
    /* blocks are updated independently (in parallel with a pool); their boxes are pushed in
     * list order, so the flips do not depend on the thread count */
    int nw = task_pool_threads(it->pool);
    memset(it->ws, 0, (size_t)nw * sizeof it->ws[0]);
    upd_ctx ctx = {it, g, &v};
    task_pool_run(it->pool, it->n, update_one, &ctx);
    for (int w = 0; w < nw; w++) {
        st->points += it->ws[w].points;
        st->flips += it->ws[w].flips;
    }
    for (size_t i = 0; i < it->n; i++)
        if (it->upd[i].has && flips && push_box(flips, it->upd[i].lo, it->upd[i].hi))
            goto oom;
    hull_begin(g); /* H after the frame: blocks whose hidden points it moved over are recounted */
    for (size_t i = 0; i < it->n; i++)
        if (it->upd[i].ext)
            hull_block_changed(g, it->list[i], it->upd[i].old);
    if (hull_end(g, flips))
        goto oom;
    st->blocks += it->n;
    st->blocks_skipped += skipped;
    return 0;
oom:
    snprintf(err, errlen, "out of memory integrating a depth frame");
    return -1;
}
