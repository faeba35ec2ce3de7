#include "grid/integrate.h"
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

struct integrator {
    integrate_opts o;
    /* this frame's block set: open addressing over block ids, cleared by generation */
    uint64_t *keys;
    uint32_t *gen;
    size_t cap;      /* power of two */
    size_t used;
    uint32_t cur;
    grid_block **list;
    size_t n, lcap;
    float *depth;    /* this frame's depth in metres, 0 = none */
    size_t depth_cap;
};

void integrate_default_opts(integrate_opts *o, double spacing)
{
    memset(o, 0, sizeof *o);
    o->band = 2 * spacing;
    o->thickness = 2 * spacing;
    o->hit = 8;
    o->miss = 4;
    o->min_range = 0.1;
    o->max_range = 10.0;
    o->update_occupied = 1;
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
    return it;
}

void integrator_free(integrator *it)
{
    if (!it)
        return;
    free(it->keys);
    free(it->gen);
    free(it->list);
    free(it->depth);
    free(it);
}

const integrate_opts *integrator_opts(const integrator *it) { return &it->o; }

static inline uint64_t mix(uint64_t k)
{
    k ^= k >> 31;
    k *= UINT64_C(0x7fb5d329728ea185);
    k ^= k >> 27;
    return k;
}

static void set_begin(integrator *it)
{
    it->n = 0;
    it->used = 0;
    if (++it->cur == 0) { /* generation wrapped: really clear */
        if (it->gen)
            memset(it->gen, 0, it->cap * sizeof *it->gen);
        it->cur = 1;
    }
}

static int set_grow(integrator *it)
{
    size_t cap = it->cap ? 2 * it->cap : 1024;
    uint64_t *keys = malloc(cap * sizeof *keys);
    uint32_t *gen = calloc(cap, sizeof *gen);
    if (!keys || !gen) {
        free(keys);
        free(gen);
        return -1;
    }
    for (size_t k = 0; k < it->n; k++) { /* the list holds exactly the set's members */
        uint64_t id = it->list[k]->id;
        size_t i = mix(id) & (cap - 1);
        while (gen[i] == it->cur)
            i = (i + 1) & (cap - 1);
        gen[i] = it->cur;
        keys[i] = id;
    }
    free(it->keys);
    free(it->gen);
    it->keys = keys;
    it->gen = gen;
    it->cap = cap;
    return 0;
}

/* Add block (bx,by,bz) to this frame's set, creating it in the grid. 0, or -1 on OOM. */
static int set_add(integrator *it, grid_t *g, int bx, int by, int bz, const grid_block *existing, integrate_stats *st)
{
    uint64_t id = block_id_pack(bx, by, bz);
    if (2 * (it->used + 1) > it->cap && set_grow(it))
        return -1;
    size_t i = mix(id) & (it->cap - 1);
    while (it->gen[i] == it->cur) {
        if (it->keys[i] == id)
            return 0;
        i = (i + 1) & (it->cap - 1);
    }
    grid_block *b = (grid_block *)existing;
    if (!b) {
        size_t before = grid_block_count(g);
        b = grid_get_block(g, bx, by, bz);
        if (!b)
            return -1;
        if (st && grid_block_count(g) != before)
            st->blocks_new++;
    }
    if (it->n == it->lcap) {
        size_t cap = it->lcap ? 2 * it->lcap : 256;
        grid_block **l = realloc(it->list, cap * sizeof *l);
        if (!l)
            return -1;
        it->list = l;
        it->lcap = cap;
    }
    it->list[it->n++] = b;
    it->gen[i] = it->cur;
    it->keys[i] = id;
    it->used++;
    return 0;
}

static int pose_ok(const frame_pose *p)
{
    for (int i = 0; i < 9; i++)
        if (!isfinite(p->R[i]))
            return 0;
    for (int i = 0; i < 3; i++)
        if (!isfinite(p->t[i]))
            return 0;
    for (int i = 0; i < 3; i++) /* columns orthonormal */
        for (int j = 0; j < 3; j++) {
            double d = p->R[i] * p->R[j] + p->R[3 + i] * p->R[3 + j] + p->R[6 + i] * p->R[6 + j];
            if (fabs(d - (i == j)) > 1e-3)
                return 0;
        }
    return 1;
}

static int frame_size_ok(const frame *f, int bpp, char *err, size_t errlen)
{
    if (!f->data || !f->width || !f->height || f->stride < (uint64_t)f->width * (uint64_t)bpp ||
        f->size < (uint64_t)f->stride * f->height) {
        snprintf(err, errlen, "frame buffer does not hold %ux%u pixels (stride %u, %zu bytes)", f->width, f->height,
                 f->stride, f->size);
        return 0;
    }
    return 1;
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

static int lattice_coord_ok(double p) { return p > -(GRID_COORD_LIMIT - GRID_B) && p < GRID_COORD_LIMIT - GRID_B; }

/* floor for |x| < 2^31 without a libm call */
static inline int ifloor(double x)
{
    int i = (int)x;
    return i - (x < i);
}

static int collect_ray_blocks(integrator *it, grid_t *g, const depth_view *v, integrate_stats *st)
{
    const integrate_opts *o = &it->o;
    /* samples per ray: steps of at most half a block over the longest ray's interval */
    double dmax = 0;
    for (int c = 0; c < 4; c++) {
        double xn = ((c & 1 ? v->W - 1 : 0) - v->cx) / v->fx, yn = ((c & 2 ? v->H - 1 : 0) - v->cy) / v->fy;
        double D[3], l = 0;
        for (int i = 0; i < 3; i++) {
            D[i] = v->M[3 * i] * xn + v->M[3 * i + 1] * yn + v->M[3 * i + 2];
            l += D[i] * D[i];
        }
        dmax = fmax(dmax, sqrt(l));
    }
    const int ns = (int)ceil((o->band + o->thickness) * dmax / (GRID_B / 2.0)) + 1;
    const double dDx[3] = {v->M[0] / v->fx, v->M[3] / v->fx, v->M[6] / v->fx};
    int lx = INT32_MIN, ly = 0, lz = 0;
    for (int y = 0; y < v->H; y++) {
        const float *row = it->depth + (size_t)y * (size_t)v->W;
        double yn = (y - v->cy) / v->fy, xn0 = -v->cx / v->fx;
        double D[3];
        for (int i = 0; i < 3; i++)
            D[i] = v->M[3 * i] * xn0 + v->M[3 * i + 1] * yn + v->M[3 * i + 2];
        for (int x = 0; x < v->W; x++, D[0] += dDx[0], D[1] += dDx[1], D[2] += dDx[2]) {
            double d = row[x];
            if (d <= 0)
                continue;
            st->pixels++;
            double z0 = d - o->band, z1 = d + o->thickness;
            if (z0 < v->zmin)
                z0 = v->zmin;
            double dz = ns > 1 ? (z1 - z0) / (ns - 1) : 0;
            for (int k = 0; k < ns; k++) {
                double z = z0 + dz * k;
                double p[3] = {v->P0[0] + z * D[0], v->P0[1] + z * D[1], v->P0[2] + z * D[2]};
                if (!lattice_coord_ok(p[0]) || !lattice_coord_ok(p[1]) || !lattice_coord_ok(p[2]))
                    continue;
                int bx = grid_floor_div(ifloor(p[0])), by = grid_floor_div(ifloor(p[1])),
                    bz = grid_floor_div(ifloor(p[2]));
                if (bx == lx && by == ly && bz == lz)
                    continue;
                lx = bx, ly = by, lz = bz;
                if (set_add(it, g, bx, by, bz, NULL, st))
                    return -1;
            }
        }
    }
    return 0;
}

/* Could any point of block b be updated by this view? (conservative) */
static int block_in_frustum(const depth_view *v, const grid_block *b, double thickness)
{
    int out_l = 0, out_r = 0, out_t = 0, out_b = 0, near = 0, far = 0;
    for (int c = 0; c < 8; c++) {
        double p[3] = {b->b[0] * GRID_B + (c & 1 ? GRID_B : 0), b->b[1] * GRID_B + (c & 2 ? GRID_B : 0),
                       b->b[2] * GRID_B + (c & 4 ? GRID_B : 0)};
        double q[3];
        for (int i = 0; i < 3; i++)
            q[i] = v->A[3 * i] * p[0] + v->A[3 * i + 1] * p[1] + v->A[3 * i + 2] * p[2] + v->b[i];
        if (q[2] <= v->zmin) {
            near++;
            continue;
        }
        if (q[2] > v->zmax + thickness)
            far++;
        double u = v->fx * q[0] / q[2] + v->cx, w = v->fy * q[1] / q[2] + v->cy;
        out_l += u < -0.5;
        out_r += u > v->W - 0.5;
        out_t += w < -0.5;
        out_b += w > v->H - 0.5;
    }
    if (near == 8 || far == 8)
        return 0;
    if (near) /* straddles the near plane: keep */
        return 1;
    return !(out_l == 8 || out_r == 8 || out_t == 8 || out_b == 8);
}

static int update_block(integrator *it, grid_t *g, const depth_view *v, grid_block *b, int8_t lo, int8_t hi,
                        flip_list *flips, integrate_stats *st)
{
    const integrate_opts *o = &it->o;
    const int step = grid_lattice(g) == LATTICE_FCC ? 2 : 1;
    const double *A = v->A;
    const double dx[3] = {A[0] * step, A[3] * step, A[6] * step};
    const double band = o->band, thick = o->thickness, zmin = v->zmin;
    const double fx = v->fx, fy = v->fy, cx = v->cx + 0.5, cy = v->cy + 0.5; /* +0.5: round to nearest */
    const int W = v->W, H = v->H, hit = o->hit, miss = o->miss;
    const float *depth = it->depth;
    const int x0 = b->b[0] * GRID_B, y0 = b->b[1] * GRID_B, z0 = b->b[2] * GRID_B;
    uint64_t points = 0;
    const float ffx = (float)fx, ffy = (float)fy, fcx = (float)cx, fcy = (float)cy, fzmin = (float)zmin;
    const float fband = (float)band, fthick = (float)thick, fW = (float)W, fH = (float)H;
    const float fdx0 = (float)dx[0], fdx1 = (float)dx[1], fdx2 = (float)dx[2];
    for (int lz = 0; lz < GRID_B; lz++)
        for (int ly = 0; ly < GRID_B; ly++) {
            int lx0 = step == 2 ? ((ly + lz) & 1) : 0;
            double p[3] = {x0 + lx0, y0 + ly, z0 + lz};
            /* the row start in double (large coordinates), the 8..16 steps along it in float */
            float c0 = (float)(A[0] * p[0] + A[1] * p[1] + A[2] * p[2] + v->b[0]);
            float c1 = (float)(A[3] * p[0] + A[4] * p[1] + A[5] * p[2] + v->b[1]);
            float c2 = (float)(A[6] * p[0] + A[7] * p[1] + A[8] * p[2] + v->b[2]);
            int8_t *cell = b->v + (lz * GRID_B + ly) * GRID_B;
            for (int lx = lx0; lx < GRID_B; lx += step, c0 += fdx0, c1 += fdx1, c2 += fdx2) {
                if (c2 <= fzmin)
                    continue;
                float inv = 1.0f / c2;
                float u = ffx * c0 * inv + fcx, w = ffy * c1 * inv + fcy;
                if (!(u >= 0 && w >= 0 && u < fW && w < fH))
                    continue;
                float d = depth[(size_t)(int)w * (size_t)W + (size_t)(int)u];
                if (d <= 0)
                    continue;
                float diff = d - c2;
                int delta;
                if (diff > fband)
                    delta = -miss;
                else if (diff >= -fthick)
                    delta = hit;
                else
                    continue;
                points++;
                int old = cell[lx], nv = old + delta;
                if (nv < lo)
                    nv = lo;
                if (nv > hi)
                    nv = hi;
                if (nv == old)
                    continue;
                cell[lx] = (int8_t)nv;
                if ((old > 0) != (nv > 0)) {
                    b->n_occupied += nv > 0 ? 1u : (uint32_t)-1;
                    st->flips++;
                    if (flips && flip_list_push(flips, x0 + lx, y0 + ly, z0 + lz))
                        return -1;
                }
            }
        }
    st->points += points;
    return 0;
}

static int integrate_depth(integrator *it, grid_t *g, const frame *f, flip_list *flips, integrate_stats *st,
                           char *err, size_t errlen)
{
    const integrate_opts *o = &it->o;
    if (!frame_size_ok(f, f->format == FRAME_Z16 ? 2 : 4, err, errlen))
        return -1;
    if (!(f->K.fx > 0 && f->K.fy > 0 && isfinite(f->K.fx) && isfinite(f->K.fy) && isfinite(f->K.cx) &&
          isfinite(f->K.cy))) {
        snprintf(err, errlen, "depth frame without valid intrinsics (fx=%g fy=%g)", f->K.fx, f->K.fy);
        return -1;
    }
    if (!pose_ok(&f->pose)) {
        snprintf(err, errlen, "depth frame pose is not a finite rotation and translation");
        return -1;
    }
    if (!(o->band >= 0 && o->thickness >= 0 && o->hit > 0 && o->miss > 0 && o->max_range > o->min_range)) {
        snprintf(err, errlen, "bad integrator options (band, thickness >= 0, hit, miss > 0, ranges ordered)");
        return -1;
    }
    depth_view v;
    make_view(&v, grid_xf(g), f);
    v.zmin = o->min_range > 0 ? o->min_range : 1e-6;
    v.zmax = o->max_range;
    if (to_metres(it, f, &v))
        goto oom;
    set_begin(it);
    if (collect_ray_blocks(it, g, &v, st))
        goto oom;
    if (o->update_occupied) {
        size_t nb = grid_block_count(g);
        for (size_t i = 0; i < nb; i++) {
            const grid_block *b = grid_block_at(g, i);
            if (b->n_occupied && block_in_frustum(&v, b, o->thickness) &&
                set_add(it, g, b->b[0], b->b[1], b->b[2], b, st))
                goto oom;
        }
    }
    int8_t lo, hi;
    grid_get_clamp(g, &lo, &hi);
    for (size_t i = 0; i < it->n; i++)
        if (update_block(it, g, &v, it->list[i], lo, hi, flips, st))
            goto oom;
    st->blocks += it->n;
    return 0;
oom:
    snprintf(err, errlen, "out of memory integrating a depth frame");
    return -1;
}

/* ---- slices ---- */

static int integral(double x, long long *out)
{
    double r = floor(x + 0.5);
    if (!isfinite(x) || fabs(x - r) > 1e-9 || fabs(r) >= GRID_COORD_LIMIT)
        return 0;
    *out = (long long)r;
    return 1;
}

static int integrate_slice(integrator *it, grid_t *g, const frame *f, flip_list *flips, integrate_stats *st,
                           char *err, size_t errlen)
{
    int bpp = f->format == FRAME_Y16 ? 2 : 1;
    if (!frame_size_ok(f, bpp, err, errlen))
        return -1;
    long long R[9], t[3];
    for (int i = 0; i < 9; i++)
        if (!integral(f->pose.R[i], &R[i]) || llabs(R[i]) > 1) {
            snprintf(err, errlen, "slice pose rotation must have integer entries (-1, 0, 1)");
            return -1;
        }
    for (int i = 0; i < 3; i++)
        if (!integral(f->pose.t[i], &t[i])) {
            snprintf(err, errlen, "slice pose translation must be integral lattice units");
            return -1;
        }
    int8_t val = (int8_t)(it->o.slice_value > 127 ? 127 : it->o.slice_value < 1 ? 1 : it->o.slice_value);
    long long k = f->layer;
    for (uint32_t v = 0; v < f->height; v++) {
        const uint8_t *row = f->data + (size_t)v * f->stride;
        for (uint32_t u = 0; u < f->width; u++) {
            long long p[3];
            for (int i = 0; i < 3; i++)
                p[i] = R[3 * i] * u + R[3 * i + 1] * v + R[3 * i + 2] * k + t[i];
            if (llabs(p[0]) >= GRID_COORD_LIMIT || llabs(p[1]) >= GRID_COORD_LIMIT || llabs(p[2]) >= GRID_COORD_LIMIT) {
                snprintf(err, errlen, "slice pixel (%u,%u) of layer %lld maps outside the grid", u, v, k);
                return -1;
            }
            if (!lattice_is_point(grid_lattice(g), (int)p[0], (int)p[1], (int)p[2]))
                continue;
            uint16_t px;
            if (bpp == 2)
                memcpy(&px, row + 2 * u, 2);
            else
                px = row[u];
            int r = grid_set(g, (int)p[0], (int)p[1], (int)p[2], px >= f->threshold ? val : (int8_t)-val, flips);
            if (r < -1) {
                snprintf(err, errlen, "out of memory integrating a slice");
                return -1;
            }
            st->points++;
            st->flips += r == 1;
        }
    }
    return 0;
}

int integrate_frame(integrator *it, grid_t *g, const frame *f, flip_list *flips, integrate_stats *st, char *err,
                    size_t errlen)
{
    integrate_stats local = {0};
    if (!st)
        st = &local;
    int r;
    switch (f->format) {
    case FRAME_Z16:
    case FRAME_F32: r = integrate_depth(it, g, f, flips, st, err, errlen); break;
    case FRAME_Y16:
    case FRAME_GREY: r = integrate_slice(it, g, f, flips, st, err, errlen); break;
    default:
        snprintf(err, errlen, "cannot integrate frame format %d", (int)f->format);
        return -1;
    }
    if (!r)
        st->frames++;
    return r;
}
