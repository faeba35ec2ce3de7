/* Measuring meshes for fccmesh-bench accuracy (see accuracy_mesh.h). */
#include "bench/accuracy_mesh.h"
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "sim/rng.h"

static int cmp_d(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

/* ---- point to triangle distance (squared) ---------------------------------------------- */

static double dot3(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

static double seg_d2(const double *p, const double *a, const double *b)
{
    double ab[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, ap[3] = {p[0] - a[0], p[1] - a[1], p[2] - a[2]};
    double l = dot3(ab, ab), t = l > 0 ? dot3(ap, ab) / l : 0;
    t = t < 0 ? 0 : t > 1 ? 1 : t;
    double d[3] = {ap[0] - t * ab[0], ap[1] - t * ab[1], ap[2] - t * ab[2]};
    return dot3(d, d);
}

static double tri_d2(const double *p, const double *a, const double *b, const double *c)
{
    double e0[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, e1[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    double n[3] = {e0[1] * e1[2] - e0[2] * e1[1], e0[2] * e1[0] - e0[0] * e1[2], e0[0] * e1[1] - e0[1] * e1[0]};
    double nn = dot3(n, n);
    if (nn > 0) {
        double ap[3] = {p[0] - a[0], p[1] - a[1], p[2] - a[2]};
        double h = dot3(ap, n) / nn;
        double q[3] = {ap[0] - h * n[0], ap[1] - h * n[1], ap[2] - h * n[2]}; /* in-plane, relative to a */
        double d00 = dot3(e0, e0), d01 = dot3(e0, e1), d11 = dot3(e1, e1), d20 = dot3(q, e0), d21 = dot3(q, e1);
        double den = d00 * d11 - d01 * d01;
        double v = (d11 * d20 - d01 * d21) / den, w = (d00 * d21 - d01 * d20) / den;
        if (v >= 0 && w >= 0 && v + w <= 1)
            return h * h * nn;
    }
    return fmin(seg_d2(p, a, b), fmin(seg_d2(p, b, c), seg_d2(p, c, a)));
}

/* ---- a hash of triangles by cell ------------------------------------------------------- */

typedef struct tri_hash {
    double cell;
    uint64_t *key;   /* sorted cell keys, one per (cell, triangle) entry */
    uint32_t *tri;
    size_t n;
} tri_hash;

static uint64_t cell_key(int64_t x, int64_t y, int64_t z)
{
    return ((uint64_t)(x & 0x1fffff)) | ((uint64_t)(y & 0x1fffff) << 21) | ((uint64_t)(z & 0x1fffff) << 42);
}

typedef struct kt { uint64_t k; uint32_t t; } kt;
static int cmp_kt(const void *a, const void *b)
{
    const kt *x = a, *y = b;
    return x->k < y->k ? -1 : x->k > y->k ? 1 : (x->t > y->t) - (x->t < y->t);
}

static int hash_build(tri_hash *h, const wmesh *m, double cell)
{
    size_t cap = m->nt * 2 + 16, n = 0;
    kt *e = malloc(cap * sizeof *e);
    if (!e)
        return -1;
    for (size_t t = 0; t < m->nt; t++) {
        double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
        for (int j = 0; j < 3; j++)
            for (int a = 0; a < 3; a++) {
                lo[a] = fmin(lo[a], m->v[3 * m->t[t][j] + a]);
                hi[a] = fmax(hi[a], m->v[3 * m->t[t][j] + a]);
            }
        int64_t l[3], u[3];
        for (int a = 0; a < 3; a++)
            l[a] = (int64_t)floor(lo[a] / cell), u[a] = (int64_t)floor(hi[a] / cell);
        for (int64_t z = l[2]; z <= u[2]; z++)
            for (int64_t y = l[1]; y <= u[1]; y++)
                for (int64_t x = l[0]; x <= u[0]; x++) {
                    if (n == cap) {
                        kt *g = realloc(e, (cap *= 2) * sizeof *e);
                        if (!g) {
                            free(e);
                            return -1;
                        }
                        e = g;
                    }
                    e[n++] = (kt){cell_key(x, y, z), (uint32_t)t};
                }
    }
    qsort(e, n, sizeof *e, cmp_kt);
    h->cell = cell;
    h->n = n;
    h->key = malloc((n ? n : 1) * sizeof *h->key);
    h->tri = malloc((n ? n : 1) * sizeof *h->tri);
    if (!h->key || !h->tri) {
        free(e);
        return -1;
    }
    for (size_t i = 0; i < n; i++)
        h->key[i] = e[i].k, h->tri[i] = e[i].t;
    free(e);
    return 0;
}

static void hash_free(tri_hash *h)
{
    free(h->key);
    free(h->tri);
}

/* Squared distance from p to the nearest triangle within one cell of p's cell (INFINITY if none). */
static double hash_nearest_d2(const tri_hash *h, const wmesh *m, const double p[3])
{
    double best = INFINITY;
    int64_t c[3] = {(int64_t)floor(p[0] / h->cell), (int64_t)floor(p[1] / h->cell), (int64_t)floor(p[2] / h->cell)};
    for (int dz = -1; dz <= 1; dz++)
        for (int dy = -1; dy <= 1; dy++)
            for (int dx = -1; dx <= 1; dx++) {
                uint64_t k = cell_key(c[0] + dx, c[1] + dy, c[2] + dz);
                size_t lo = 0, hi = h->n;
                while (lo < hi) {
                    size_t mid = (lo + hi) / 2;
                    if (h->key[mid] < k)
                        lo = mid + 1;
                    else
                        hi = mid;
                }
                for (size_t i = lo; i < h->n && h->key[i] == k; i++) {
                    const uint32_t *t = m->t[h->tri[i]];
                    best = fmin(best, tri_d2(p, m->v + 3 * t[0], m->v + 3 * t[1], m->v + 3 * t[2]));
                }
            }
    return best;
}

/* ---- the true surface ------------------------------------------------------------------ */

static int in_region(const sim_scene *sc, const double w[3])
{
    if (strcmp(sc->name, "room"))
        return 1;
    return fabs(w[0]) < 2 && fabs(w[1]) < 2 && w[2] > 0 && w[2] < 3; /* what faces the room's inside */
}

static void sdf_gradient(const sim_scene *sc, const double p[3], double g[3])
{
    const double e = 1e-5;
    for (int a = 0; a < 3; a++) {
        double q[3] = {p[0], p[1], p[2]};
        q[a] += e;
        double dp = sim_scene_sdf(sc, q, 0);
        q[a] -= 2 * e;
        g[a] = (dp - sim_scene_sdf(sc, q, 0)) / (2 * e);
    }
}

/* 1 if the distance changes sign across p along the gradient g (length gl): p is on the
 * boundary of the union, not on a face buried where two solids touch (the distance there is
 * <= 0 on both sides and its gradient vanishes). */
static int crosses(const sim_scene *sc, const double p[3], const double g[3], double gl)
{
    const double h = 1e-4;
    double a[3], b[3];
    for (int i = 0; i < 3; i++)
        a[i] = p[i] + h * g[i] / gl, b[i] = p[i] - h * g[i] / gl;
    return sim_scene_sdf(sc, a, 0) > 0 && sim_scene_sdf(sc, b, 0) < 0;
}

/* n points on the scene's surface, about uniform by area: uniform points of the band
 * |sdf| < band around it, projected onto it along the distance's gradient; points that land
 * where two solids touch (no sign change across them) are dropped. */
double *surface_samples(const sim_scene *sc, size_t n, double band, uint64_t seed, size_t *got, double *area)
{
    double *out = malloc(3 * n * sizeof *out);
    sim_rng r;
    sim_rng_seed(&r, seed, 3);
    size_t k = 0;
    uint64_t tries = 0;
    for (; k < n && tries < 4000 * (uint64_t)n; tries++) {
        double p[3];
        for (int a = 0; a < 3; a++)
            p[a] = sc->lo[a] - band + (sc->hi[a] - sc->lo[a] + 2 * band) * sim_rng_uniform(&r);
        double d = sim_scene_sdf(sc, p, 0);
        if (fabs(d) >= band || !in_region(sc, p))
            continue;
        double g[3], gl = 0;
        for (int it = 0; it < 4; it++) {
            sdf_gradient(sc, p, g);
            gl = sqrt(dot3(g, g));
            if (it == 3 || !(gl > 0))
                break;
            d = sim_scene_sdf(sc, p, 0);
            for (int a = 0; a < 3; a++)
                p[a] -= d * g[a] / (gl * gl);
        }
        if (!(gl > 0.5) || !crosses(sc, p, g, gl))
            continue; /* where two solids touch (a box standing on the table): no surface */
        memcpy(out + 3 * k++, p, sizeof p);
    }
    *got = k;
    if (area) {
        double vol = 1;
        for (int a = 0; a < 3; a++)
            vol *= sc->hi[a] - sc->lo[a] + 2 * band;
        *area = tries ? (double)k / (double)tries * vol / (2 * band) : 0;
    }
    return out;
}

static double tri_area(const wmesh *m, size_t t)
{
    const double *a = m->v + 3 * m->t[t][0], *b = m->v + 3 * m->t[t][1], *c = m->v + 3 * m->t[t][2];
    double e0[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, e1[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    double n[3] = {e0[1] * e1[2] - e0[2] * e1[1], e0[2] * e1[0] - e0[0] * e1[2], e0[0] * e1[1] - e0[1] * e1[0]};
    return 0.5 * sqrt(dot3(n, n));
}

double wmesh_area(const wmesh *m, const uint8_t *flag, uint8_t want)
{
    double a = 0;
    for (size_t t = 0; t < m->nt; t++)
        if (!flag || flag[t] == want)
            a += tri_area(m, t);
    return a;
}

int measure(const sim_scene *sc, const wmesh *m, double s, const double *truth, size_t ntruth, const uint8_t *seen,
            size_t nsamp, accuracy *acc)
{
    memset(acc, 0, sizeof *acc);
    if (!m->nt) {
        acc->mean = acc->rms = acc->p95 = acc->max = INFINITY;
        return 0;
    }
    double *cdf = malloc(m->nt * sizeof *cdf), *err = malloc(nsamp * sizeof *err);
    if (!cdf || !err) {
        free(cdf);
        free(err);
        return -1;
    }
    double total = 0;
    for (size_t t = 0; t < m->nt; t++) {
        total += tri_area(m, t);
        cdf[t] = total;
    }
    sim_rng r;
    sim_rng_seed(&r, 17, 5);
    double sum = 0, sq = 0, mx = 0, sgn = 0;
    for (size_t i = 0; i < nsamp; i++) {
        double x = sim_rng_uniform(&r) * total;
        size_t lo = 0, hi = m->nt - 1;
        while (lo < hi) {
            size_t mid = (lo + hi) / 2;
            if (cdf[mid] < x)
                lo = mid + 1;
            else
                hi = mid;
        }
        double u = sim_rng_uniform(&r), v = sim_rng_uniform(&r);
        if (u + v > 1)
            u = 1 - u, v = 1 - v;
        const double *a = m->v + 3 * m->t[lo][0], *b = m->v + 3 * m->t[lo][1], *c = m->v + 3 * m->t[lo][2];
        double p[3];
        for (int k = 0; k < 3; k++)
            p[k] = a[k] + u * (b[k] - a[k]) + v * (c[k] - a[k]);
        double sd = sim_scene_sdf(sc, p, 0) / s, e = fabs(sd);
        sgn += sd;
        err[i] = e;
        sum += e;
        sq += e * e;
        mx = fmax(mx, e);
    }
    qsort(err, nsamp, sizeof *err, cmp_d);
    acc->mean = sum / (double)nsamp;
    acc->rms = sqrt(sq / (double)nsamp);
    acc->p95 = err[(size_t)(0.95 * (double)(nsamp - 1))];
    acc->max = mx;
    acc->bias = sgn / (double)nsamp;
    free(cdf);
    free(err);
    tri_hash h;
    if (hash_build(&h, m, 2 * s))
        return -1;
    size_t near = 0, nseen[2] = {0, 0}, near_seen[2] = {0, 0};
    for (size_t i = 0; i < ntruth; i++) {
        int c = hash_nearest_d2(&h, m, truth + 3 * i) <= 4 * s * s;
        near += (size_t)c;
        for (int k = 0; k < 2; k++)
            if (!seen || seen[i] > k) {
                nseen[k]++;
                near_seen[k] += (size_t)c;
            }
    }
    acc->completeness = ntruth ? (double)near / (double)ntruth : 0;
    acc->completeness_seen = nseen[0] ? (double)near_seen[0] / (double)nseen[0] : 0;
    acc->completeness_seen2 = nseen[1] ? (double)near_seen[1] / (double)nseen[1] : 0;
    hash_free(&h);
    return 0;
}

/* ---- topology of a world mesh (for the peer): components, boundary edges ---------------- */

static uint32_t uf_find(uint32_t *p, uint32_t x)
{
    while (p[x] != x)
        x = p[x] = p[p[x]];
    return x;
}
static int cmp_u64(const void *a, const void *b)
{
    uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
    return x < y ? -1 : x > y;
}

void world_topology(const wmesh *m, uint32_t *components, uint64_t *boundary)
{
    uint32_t *p = malloc((m->nv ? m->nv : 1) * sizeof *p);
    uint8_t *used = calloc(m->nv ? m->nv : 1, 1);
    uint64_t *e = malloc((3 * m->nt + 1) * sizeof *e);
    for (uint32_t i = 0; i < m->nv; i++)
        p[i] = i;
    for (size_t t = 0; t < m->nt; t++)
        for (int j = 0; j < 3; j++) {
            uint32_t a = m->t[t][j], b = m->t[t][(j + 1) % 3];
            used[a] = 1;
            uint32_t ra = uf_find(p, a), rb = uf_find(p, b);
            if (ra != rb)
                p[ra] = rb;
            e[3 * t + (size_t)j] = a < b ? (uint64_t)a << 32 | b : (uint64_t)b << 32 | a;
        }
    uint32_t c = 0;
    for (uint32_t i = 0; i < m->nv; i++)
        c += used[i] && uf_find(p, i) == i;
    qsort(e, 3 * m->nt, sizeof *e, cmp_u64);
    uint64_t bnd = 0;
    for (size_t i = 0; i < 3 * m->nt;) {
        size_t j = i;
        while (j < 3 * m->nt && e[j] == e[i])
            j++;
        bnd += j - i == 1;
        i = j;
    }
    *components = c;
    *boundary = bnd;
    free(p);
    free(used);
    free(e);
}

/* binary little-endian PLY with float x,y,z (+ any other vertex floats) and uchar/int lists */
int read_ply(const char *path, wmesh *m)
{
    memset(m, 0, sizeof *m);
    FILE *f = fopen(path, "rb");
    if (!f)
        return -1;
    char line[256];
    size_t nv = 0, nt = 0;
    int vprops = 0, in_vertex = 0, binary = 0, vbytes = 0, xyz_float = 1, xyz_bytes = 0;
    while (fgets(line, sizeof line, f)) {
        if (!strncmp(line, "format binary_little_endian", 27))
            binary = 1;
        else if (sscanf(line, "element vertex %zu", &nv) == 1)
            in_vertex = 1;
        else if (sscanf(line, "element face %zu", &nt) == 1)
            in_vertex = 0;
        else if (in_vertex && !strncmp(line, "property ", 9)) {
            int b = strstr(line, "double") ? 8 : strstr(line, "uchar") || strstr(line, "uint8") ? 1 : 4;
            if (vprops < 3) {
                if (b != 4 && b != 8)
                    xyz_float = 0;
                if (!xyz_bytes)
                    xyz_bytes = b;
                else if (xyz_bytes != b)
                    xyz_float = 0;
            }
            vbytes += b;
            vprops++;
        } else if (!strncmp(line, "end_header", 10))
            break;
    }
    if (!binary || !xyz_float || vprops < 3) {
        fclose(f);
        return -1;
    }
    m->v = malloc((nv ? nv : 1) * 3 * sizeof *m->v);
    m->t = malloc((nt ? nt : 1) * sizeof *m->t);
    unsigned char *rec = malloc((size_t)vbytes);
    int ok = m->v && m->t && rec;
    for (size_t i = 0; ok && i < nv; i++) {
        ok = fread(rec, 1, (size_t)vbytes, f) == (size_t)vbytes;
        for (int a = 0; ok && a < 3; a++) {
            if (xyz_bytes == 8) {
                double x;
                memcpy(&x, rec + 8 * a, 8);
                m->v[3 * i + (size_t)a] = x;
            } else {
                float x;
                memcpy(&x, rec + 4 * a, 4);
                m->v[3 * i + (size_t)a] = x;
            }
        }
    }
    for (size_t i = 0; ok && i < nt; i++) {
        unsigned char c;
        int32_t idx[3];
        ok = fread(&c, 1, 1, f) == 1 && c == 3 && fread(idx, 4, 3, f) == 3;
        for (int a = 0; ok && a < 3; a++) {
            ok = idx[a] >= 0 && (size_t)idx[a] < nv;
            m->t[i][a] = (uint32_t)idx[a];
        }
    }
    free(rec);
    fclose(f);
    m->nv = nv;
    m->nt = nt;
    return ok ? 0 : -1;
}

void wmesh_free(wmesh *m)
{
    free(m->v);
    free(m->t);
}

int to_world(const grid_t *g, const mesh *in, wmesh *out)
{
    out->nv = in->nv;
    out->nt = in->nt;
    out->v = malloc((in->nv ? in->nv : 1) * 3 * sizeof *out->v);
    out->t = malloc((in->nt ? in->nt : 1) * sizeof *out->t);
    if (!out->v || !out->t)
        return -1;
    for (uint32_t i = 0; i < in->nv; i++) {
        double p[3];
        vkey_to_lattice(in->v[i], p);
        xf_to_world(grid_xf(g), p, out->v + 3 * i);
    }
    memcpy(out->t, in->t, in->nt * sizeof *out->t);
    return 0;
}

