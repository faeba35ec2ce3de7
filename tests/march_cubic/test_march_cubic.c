/* The cubic extractors sharp and dmc (docs/sharp-boundary.md): the generated tables close up
 * in every corner context, boxes / L-shapes / staircases / concave corners stay sharp and
 * closed, balls and tori are closed with the right Euler characteristic and components,
 * sharp never needs more triangles than dmc, random volumes are valid, block march equals
 * box march, and the declared reach bounds the dependency. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>
#include "tests/test_select.h"
#include "march/cubic/cubic_bits.h"
#include "march/cubic/cubic_cases.h"
#include "march/extractor.h"
#include "mesh/mesh_topology.h"
#include "march/cubic/cubic_sharp_boundary.h"
#include "march/cubic/cubic_split.h"
#include "sim/shape.h"

extern const extractor EXTRACTOR_SHARP, EXTRACTOR_DMC;

static int sanitized(void) { const char *e = getenv("FCCMESH_SANITIZED"); return e && *e == '1'; }

static uint64_t rng_state = 0x9e3779b97f4a7c15ull;
static uint64_t rnd(void)
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return rng_state;
}

/* ---- directed-edge balance of a triangle soup: a closed oriented 2-cycle ---- */
typedef struct dedge { vkey a, b; } dedge;
static int cmp_dedge(const void *x, const void *y)
{
    const dedge *p = x, *q = y;
    int c = vkey_cmp(&p->a, &q->a);
    return c ? c : vkey_cmp(&p->b, &q->b);
}
/* 1 if every directed edge is matched by as many reversed ones */
static int soup_balanced(const vkey *k, size_t nt)
{
    size_t n = 0;
    /* sort the directed edges and their reverses: equal multisets iff balanced */
    dedge *f = malloc((3 * nt + 1) * sizeof *f), *r = malloc((3 * nt + 1) * sizeof *r);
    assert_non_null(f);
    assert_non_null(r);
    n = 0;
    for (size_t t = 0; t < nt; t++) {
        const vkey *v = k + 3 * t;
        if (vkey_eq(v[0], v[1]) || vkey_eq(v[1], v[2]) || vkey_eq(v[0], v[2]))
            continue;
        for (int i = 0; i < 3; i++) {
            f[n] = (dedge){v[i], v[(i + 1) % 3]};
            r[n] = (dedge){v[(i + 1) % 3], v[i]};
            n++;
        }
    }
    qsort(f, n, sizeof *f, cmp_dedge);
    qsort(r, n, sizeof *r, cmp_dedge);
    int ok = 1;
    for (size_t i = 0; i < n && ok; i++)
        ok = !cmp_dedge(&f[i], &r[i]);
    free(f);
    free(r);
    return ok;
}

static int mesh_balanced(const mesh *m)
{
    vkey *k = malloc((3 * (size_t)m->nt + 1) * sizeof *k);
    assert_non_null(k);
    for (uint32_t t = 0; t < m->nt; t++)
        for (int i = 0; i < 3; i++)
            k[3 * t + i] = m->v[m->t[t][i]];
    int ok = soup_balanced(k, m->nt);
    free(k);
    return ok;
}

/* ---- exhaustive table check: every (O, S) assignment of 8 points, every cell around ---- */
static void emit_entry_thin(const cuberille_table *tb, unsigned idx, unsigned eb, unsigned thin, int x, int y, int z,
                            tri_soup *s)
{
    const ct_entry *e = ct_lookup2(tb, idx, eb, thin);
    for (uint32_t t = e->first; t < e->first + e->n; t++) {
        vkey v[3];
        for (int i = 0; i < 3; i++) {
            const int16_t *o = tb->t[t].v[i];
            assert_true(o[0] >= 0 && o[0] <= VKEY_DEN && o[1] >= 0 && o[1] <= VKEY_DEN && o[2] >= 0 && o[2] <= VKEY_DEN);
            v[i] = vkey_make(x * VKEY_DEN + o[0], y * VKEY_DEN + o[1], z * VKEY_DEN + o[2]);
        }
        assert_false(vkey_eq(v[0], v[1]) || vkey_eq(v[1], v[2]) || vkey_eq(v[0], v[2]));
        assert_int_equal(soup_push(s, v[0], v[1], v[2]), 0);
    }
}

static void emit_entry(const cuberille_table *tb, unsigned idx, unsigned eb, int x, int y, int z, tri_soup *s)
{
    emit_entry_thin(tb, idx, eb, 0, x, y, z, s);
}

/* The thin-arm faces of the cuberille anchored at (x,y,z) from the rule's text: a face with
 * exactly 3 object corners whose right-angle corner rc (diagonal to the missing one) is in S,
 * and p3 + (rc - p1) or p1 + (rc - p3) (p1, p3 its other corners) background. */
static unsigned claim_by_definition(int (*O)(const void *, int, int, int), const void *ctx, int x, int y, int z,
                                    unsigned o);
/* ... or (the bridge rule) when one of the two cuberilles sharing the face claims the diagonal
 * face through the edge from the missing corner to one of the face's two acute corners */
static unsigned thin_by_definition(int (*O)(const void *, int, int, int), const void *ctx, int x, int y, int z,
                                   unsigned o, unsigned sb)
{
    unsigned u = 0;
    for (int f = 0; f < 6; f++) {
        int a = f / 2, n = 0, miss = -1, c[4];
        for (int k = 0; k < 8; k++)
            if ((k >> a & 1) == (f & 1)) {
                if (o >> k & 1)
                    c[n++] = k;
                else
                    miss = k;
            }
        if (n != 3)
            continue;
        int rc = miss ^ (7 ^ (1 << a)), p[2], np = 0;
        if (!(sb >> rc & 1))
            continue;
        for (int i = 0; i < 3; i++)
            if (c[i] != rc)
                p[np++] = c[i];
        for (int i = 0; i < 2; i++) {
            int q[3];
            for (int d = 0; d < 3; d++)
                q[d] = (p[i] >> d & 1) + (rc >> d & 1) - (p[1 - i] >> d & 1);
            if (!O(ctx, x + q[0], y + q[1], z + q[2]))
                u |= 1u << f;
        }
        const int nb[3] = {x + (a == 0) * (f & 1 ? 1 : -1), y + (a == 1) * (f & 1 ? 1 : -1), z + (a == 2) * (f & 1 ? 1 : -1)};
        unsigned onb = 0;
        for (int k = 0; k < 8; k++)
            onb |= (unsigned)(O(ctx, nb[0] + (k & 1), nb[1] + (k >> 1 & 1), nb[2] + (k >> 2 & 1)) != 0) << k;
        const unsigned claims = claim_by_definition(O, ctx, x, y, z, o) | claim_by_definition(O, ctx, nb[0], nb[1], nb[2], onb);
        for (int i = 0; i < 2; i++) {
            int b = 0;
            while (((p[i] ^ miss) >> b & 1) == 0)
                b++;
            const int cax = 3 - a - b, g = 2 * cax + (p[i] >> cax & 1);
            if (claims >> g & 1)
                u |= 1u << f;
        }
    }
    return u;
}

typedef struct dense { const uint8_t *occ; int plo[3], dim[3]; } dense;
static int dense_occ(const void *ctx, int x, int y, int z)
{
    const dense *d = ctx;
    return d->occ[((size_t)(z - d->plo[2]) * d->dim[1] + (y - d->plo[1])) * d->dim[0] + (x - d->plo[0])];
}

/* The diagonal faces the cuberille anchored at (x,y,z) claims, from the rule's text: a face
 * whose object corners are just two, on a diagonal, is claimed when the cuberille has more
 * object corners off that face than there are object points in the 2 x 2 square beyond it, or
 * as many (not none) and the face is the cuberille's lower one on its axis. */
static unsigned claim_by_definition(int (*O)(const void *, int, int, int), const void *ctx, int x, int y, int z,
                                    unsigned o)
{
    unsigned c = 0;
    for (int f = 0; f < 6; f++) {
        int a = f / 2, side = f & 1, on = 0, off = 0, beyond = 0;
        unsigned onm = 0;
        for (int k = 0; k < 8; k++) {
            int b = o >> k & 1;
            if ((k >> a & 1) == side) {
                on += b;
                onm |= (unsigned)b << k;
            } else
                off += b;
        }
        if (on != 2 || __builtin_popcount((unsigned)(__builtin_ctz(onm) ^ (31 - __builtin_clz(onm)))) != 2)
            continue;
        for (int j = 0; j < 4; j++) {
            int p[3] = {x, y, z};
            p[a] += side ? 2 : -1;
            p[(a + 1) % 3] += j & 1;
            p[(a + 2) % 3] += j >> 1;
            beyond += O(ctx, p[0], p[1], p[2]) != 0;
        }
        if (off > beyond || (off == beyond && off > 0 && !side))
            c |= 1u << f;
    }
    return c;
}

/* state of point p of a w^3 block (0 outside) */
static uint8_t st_at(const uint8_t *st, int w, int px, int py, int pz)
{
    if (px < 0 || py < 0 || pz < 0 || px >= w || py >= w || pz >= w)
        return 0;
    return st[(pz * w + py) * w + px];
}

/* emptiness byte of the cuberille anchored at (x,y,z), computed point by point from the
 * definition: bit 2a+s when the 4 corners of the neighbour across that face, off the face,
 * are background */
static unsigned empty_byte_of(const uint8_t *st, int w, int x, int y, int z)
{
    unsigned b = 0;
    for (int a = 0; a < 3; a++)
        for (int sd = 0; sd < 2; sd++) {
            int any = 0;
            for (int j = 0; j < 4; j++) {
                int p[3] = {x, y, z}, u = (a + 1) % 3, v = (a + 2) % 3;
                p[a] += sd ? 2 : -1;
                p[u] += j & 1;
                p[v] += j >> 1;
                any |= st_at(st, w, p[0], p[1], p[2]) != 0;
            }
            b |= (unsigned)!any << (2 * a + sd);
        }
    return b;
}

/* Points p in [0,w)^3 carry state st[p] in {0 background, 1 interior object, 2 boundary};
 * everything else is background. March every cell that touches the points. */
static void table_context(const cuberille_table *tb, int sharp, const uint8_t *st, int w, tri_soup *s)
{
    for (int z = -1; z < w; z++)
        for (int y = -1; y < w; y++)
            for (int x = -1; x < w; x++) {
                unsigned o = 0, b = 0;
                for (int k = 0; k < 8; k++) {
                    uint8_t v = st_at(st, w, x + (k & 1), y + (k >> 1 & 1), z + (k >> 2 & 1));
                    o |= (unsigned)(v != 0) << k;
                    b |= (unsigned)(v == 2) << k;
                }
                emit_entry(tb, sharp ? (o | b << 8) : o, sharp ? empty_byte_of(st, w, x, y, z) : 0, x, y, z, s);
            }
}

static void test_tables_close_exhaustive(void **unused)
{
    (void)unused;
    const cuberille_table *ts = cuberille_table_sharp(), *td = cuberille_table_dmc();
    assert_non_null(ts);
    assert_non_null(td);
    tri_soup s = {0};
    uint8_t st[8];
    /* all 3^8 (O, S) assignments of one cuberille's corners, all 27 cells around */
    for (int c = 0; c < 6561; c++) {
        int v = c;
        for (int k = 0; k < 8; k++, v /= 3)
            st[(k >> 2 & 1) * 4 + (k >> 1 & 1) * 2 + (k & 1)] = (uint8_t)(v % 3);
        soup_clear(&s);
        table_context(ts, 1, st, 2, &s);
        assert_true(soup_balanced(s.k, s.n));
        soup_clear(&s);
        table_context(td, 0, st, 2, &s);
        assert_true(soup_balanced(s.k, s.n));
    }
    /* every entry with S not a subset of O is empty; the full cube emits nothing */
    for (unsigned idx = 0; idx < 65536; idx++)
        if ((idx >> 8) & ~idx & 255)
            assert_int_equal(ts->e[idx].n, 0);
    for (unsigned sb = 0; sb < 256; sb++)
        assert_int_equal(ts->e[255 | sb << 8].n, 0);
    /* every spanned component of every entry is one simple curve of 3..6 corners (a P1-P6
     * curve): the fallback flags never fire */
    for (unsigned idx = 0; idx < 65536; idx++)
        assert_int_equal(ts->e[idx].flags & (CT_REPEAT | CT_UNMAPPED), 0);
    assert_int_equal(td->e[255].n, 0);
    assert_int_equal(td->e[0].n, 0);
    /* random 4x4x4 contexts: neighbouring cells combine into closed cycles */
    int reps = sanitized() ? 300 : 3000;
    uint8_t big[64];
    for (int r = 0; r < reps; r++) {
        int fill = (int)(rnd() % 90) + 5;
        for (int i = 0; i < 64; i++) {
            int obj = (int)(rnd() % 100) < fill;
            big[i] = (uint8_t)(obj ? 1 + (rnd() & 1) : 0);
        }
        soup_clear(&s);
        table_context(ts, 1, big, 4, &s);
        assert_true(soup_balanced(s.k, s.n));
        soup_clear(&s);
        table_context(td, 0, big, 4, &s);
        assert_true(soup_balanced(s.k, s.n));
    }
    soup_free(&s);
}

/* ---- grids from voxel predicates ---- */
typedef int (*voxel_fn)(int x, int y, int z);

static grid_t *grid_from(voxel_fn fn, int lo, int hi)
{
    grid_t *g = grid_new(LATTICE_CUBIC, NULL);
    assert_non_null(g);
    for (int z = lo; z < hi; z++)
        for (int y = lo; y < hi; y++)
            for (int x = lo; x < hi; x++)
                if (fn(x, y, z))
                    assert_true(grid_set(g, x, y, z, GRID_LOGODDS_ONE, NULL) >= 0);
    return g;
}

static void check_closed(const mesh *m, int euler, uint32_t comps)
{
    mesh_topology t;
    assert_int_equal(mesh_topology_compute(m, &t), 0);
    for (uint32_t i = 0; i < m->nt; i++)
        for (int j = 0; j < 3; j++)
            assert_true(m->t[i][j] < m->nv);
    if (!t.manifold || !t.oriented || t.euler != euler || t.components != comps)
        fprintf(stderr, "topology: V %u T %u euler %lld comps %u boundary %llu nonmanifold e %llu v %u misoriented %llu\n",
                t.vertices, t.triangles, (long long)t.euler, t.components, (unsigned long long)t.boundary_edges,
                (unsigned long long)t.nonmanifold_edges, t.nonmanifold_vertices, (unsigned long long)t.misoriented_edges);
    assert_true(t.manifold);
    assert_true(t.oriented);
    assert_int_equal(t.euler, euler);
    assert_int_equal(t.components, comps);
}

static double signed_volume(const mesh *m)
{
    double v = 0;
    for (uint32_t i = 0; i < m->nt; i++) {
        double p[3][3];
        for (int j = 0; j < 3; j++)
            vkey_to_lattice(m->v[m->t[i][j]], p[j]);
        v += (p[0][0] * (p[1][1] * p[2][2] - p[1][2] * p[2][1]) - p[0][1] * (p[1][0] * p[2][2] - p[1][2] * p[2][0]) +
              p[0][2] * (p[1][0] * p[2][1] - p[1][1] * p[2][0])) / 6.0;
    }
    return v;
}

static int is_integral(vkey k) { return k.x % VKEY_DEN == 0 && k.y % VKEY_DEN == 0 && k.z % VKEY_DEN == 0; }

/* S of the grid at the integral point k (recomputed on a local box) */
static int in_S(const grid_t *g, vkey k)
{
    int p[3] = {k.x / VKEY_DEN, k.y / VKEY_DEN, k.z / VKEY_DEN};
    int r = SHARP_S_RADIUS, lo[3] = {p[0] - r, p[1] - r, p[2] - r}, dim[3] = {2 * r + 1, 2 * r + 1, 2 * r + 1};
    uint8_t occ[9 * 9 * 9], f[9 * 9 * 9];
    grid_gather(g, lo, dim, occ);
    sharp_boundary_compute(occ, dim, f);
    return (f[(r * 9 + r) * 9 + r] & SB_S) != 0;
}

/* counts triangles whose normal is not axis-aligned */
static uint32_t oblique_triangles(const mesh *m)
{
    uint32_t n = 0;
    for (uint32_t i = 0; i < m->nt; i++) {
        vkey a = m->v[m->t[i][0]], b = m->v[m->t[i][1]], c = m->v[m->t[i][2]];
        long long u[3] = {b.x - a.x, b.y - a.y, b.z - a.z}, w[3] = {c.x - a.x, c.y - a.y, c.z - a.z};
        long long nx = u[1] * w[2] - u[2] * w[1], ny = u[2] * w[0] - u[0] * w[2], nz = u[0] * w[1] - u[1] * w[0];
        n += ((nx != 0) + (ny != 0) + (nz != 0)) != 1;
    }
    return n;
}

static int has_vertex(const mesh *m, int x, int y, int z)
{
    vkey k = vkey_make(x * VKEY_DEN, y * VKEY_DEN, z * VKEY_DEN);
    for (uint32_t i = 0; i < m->nv; i++)
        if (vkey_eq(m->v[i], k))
            return 1;
    return 0;
}

typedef struct counts { uint32_t sharp, dmc; } counts;

/* march with both methods; checks march_full == march_full_box and sharp <= dmc */
static void march_both(const grid_t *g, mesh *ms, mesh *md, march_stats *st, counts *c)
{
    mesh b;
    assert_int_equal(march_full(g, &EXTRACTOR_SHARP, ms, st), 0);
    assert_int_equal(march_full_box(g, &EXTRACTOR_SHARP, &b, NULL), 0);
    assert_true(mesh_equal(ms, &b));
    mesh_free(&b);
    assert_int_equal(march_full(g, &EXTRACTOR_DMC, md, NULL), 0);
    assert_int_equal(march_full_box(g, &EXTRACTOR_DMC, &b, NULL), 0);
    assert_true(mesh_equal(md, &b));
    mesh_free(&b);
    assert_true(ms->nt <= md->nt);
    if (c) {
        c->sharp = ms->nt;
        c->dmc = md->nt;
    }
}

static int box_fn(int x, int y, int z) { return x >= 3 && x <= 12 && y >= -4 && y <= 7 && z >= 0 && z <= 20; }

static void test_box(void **unused)
{
    (void)unused;
    grid_t *g = grid_from(box_fn, -8, 24);
    mesh ms, md;
    march_stats st = {0};
    counts c;
    march_both(g, &ms, &md, &st, &c);
    check_closed(&ms, 2, 1);
    check_closed(&md, 2, 1);
    assert_true(signed_volume(&ms) > 0);
    assert_true(fabs(signed_volume(&ms) - 9.0 * 11 * 20) < 1e-6); /* the box through its boundary points */
    assert_int_equal(oblique_triangles(&ms), 0);
    for (uint32_t i = 0; i < ms.nv; i++) {
        assert_true(is_integral(ms.v[i]));
        assert_true(in_S(g, ms.v[i]));
    }
    int cx[2] = {3, 12}, cy[2] = {-4, 7}, cz[2] = {0, 20};
    for (int i = 0; i < 8; i++)
        assert_true(has_vertex(&ms, cx[i & 1], cy[i >> 1 & 1], cz[i >> 2 & 1]));
    /* two triangles per unit square of the box's faces */
    assert_int_equal(ms.nt, 4 * (9 * 11 + 9 * 20 + 11 * 20));
    assert_int_equal(st.unmapped, 0);
    printf("box 10x12x21: sharp %u dmc %u\n", c.sharp, c.dmc);
    mesh_free(&ms);
    mesh_free(&md);
    grid_free(g);
}

/* sharp shapes: all vertices boundary points or centre vertices, no oblique triangle */
static void check_sharp_shape(voxel_fn fn, int lo, int hi, const char *name, const int (*must)[3], int nmust)
{
    grid_t *g = grid_from(fn, lo, hi);
    mesh ms, md;
    counts c;
    march_both(g, &ms, &md, NULL, &c);
    check_closed(&ms, 2, 1);
    check_closed(&md, 2, 1);
    assert_true(signed_volume(&ms) > 0);
    assert_int_equal(oblique_triangles(&ms), 0);
    for (uint32_t i = 0; i < ms.nv; i++) {
        assert_true(is_integral(ms.v[i]));
        assert_true(in_S(g, ms.v[i]));
    }
    for (int i = 0; i < nmust; i++)
        assert_true(has_vertex(&ms, must[i][0], must[i][1], must[i][2]));
    printf("%s: sharp %u dmc %u\n", name, c.sharp, c.dmc);
    mesh_free(&ms);
    mesh_free(&md);
    grid_free(g);
}

/* L-shape prism: [0,12)x[0,12)x[0,8) minus [6,12)x[6,12): concave edge on x=y=5 */
static int l_fn(int x, int y, int z)
{
    return x >= 0 && x < 12 && y >= 0 && y < 12 && z >= 0 && z < 8 && !(x >= 6 && y >= 6);
}
/* three steps of depth 3 and height 2 in x-z, width 6 in y */
static int stair_fn(int x, int y, int z)
{
    if (x < 0 || x >= 12 || y < 0 || y >= 6 || z < 0)
        return 0;
    return z < 2 * (4 - x / 3);
}
/* a cube with one octant removed: a concave corner at (5,5,5) */
static int notch_fn(int x, int y, int z)
{
    return x >= 0 && x < 12 && y >= 0 && y < 12 && z >= 0 && z < 12 && !(x >= 6 && y >= 6 && z >= 6);
}

static void test_lshape_staircase_corner(void **unused)
{
    (void)unused;
    static const int l_must[][3] = {{5, 5, 0}, {5, 5, 3}, {5, 5, 7}};
    check_sharp_shape(l_fn, -6, 20, "lshape", l_must, 3);
    static const int s_must[][3] = {{2, 0, 5}, {3, 0, 5}, {5, 0, 3}, {6, 0, 3}, {3, 5, 5}, {6, 5, 3}};
    check_sharp_shape(stair_fn, -6, 20, "staircase", s_must, 6);
    static const int n_must[][3] = {{5, 5, 5}, {5, 5, 11}, {5, 11, 5}, {11, 5, 5}, {5, 5, 8}};
    check_sharp_shape(notch_fn, -6, 20, "notch", n_must, 5);
}

static void test_balls_tori(void **unused)
{
    (void)unused;
    int n = sanitized() ? 2 : 6;
    uint64_t sum_s[2] = {0, 0}, sum_d[2] = {0, 0};
    for (int i = 0; i < n; i++)
        for (int kind = 0; kind < 2; kind++) {
            grid_t *g = grid_new(LATTICE_CUBIC, NULL);
            lattice_xf xf;
            xf_identity(&xf);
            xf_set_rotation_deg(&xf, 13.0 * i + 7, 29.0 * i + 3, 41.0 * i + 11);
            xf.t[0] = 0.37 * i;
            xf.t[1] = -0.21 * i;
            xf.t[2] = 0.13;
            grid_set_xf(g, &xf);
            shape s = {.kind = kind ? SHAPE_TORUS : SHAPE_BALL, .c = {16.3, 15.7, 16.1},
                       .R = kind ? 9.0 + 0.5 * i : 7.0 + 1.3 * i, .r = 3.6};
            /* digitise a box holding the whole shape (a clipped shape can leave one-point-thin
             * slivers, which the boundary model emits two-sided) */
            double cl[3];
            xf_to_lattice(&xf, s.c, cl);
            int m = (int)(s.R + s.r) + 3, lo[3], hi[3];
            for (int a = 0; a < 3; a++) {
                lo[a] = (int)floor(cl[a]) - m;
                hi[a] = (int)floor(cl[a]) + m + 1;
            }
            assert_true(shape_digitise(g, &s, lo, hi, 0, NULL) > 0);
            mesh ms, md;
            march_stats st = {0};
            counts c;
            march_both(g, &ms, &md, &st, &c);
            check_closed(&ms, kind ? 0 : 2, 1);
            check_closed(&md, kind ? 0 : 2, 1);
            assert_int_equal(st.unmapped, 0);
            assert_true(signed_volume(&ms) > 0);
            printf("%s %d: sharp %u dmc %u (cells %llu nonmanifold %llu unmapped %llu)\n", kind ? "torus" : "ball", i, c.sharp,
                   c.dmc, (unsigned long long)st.cells, (unsigned long long)st.nonmanifold, (unsigned long long)st.unmapped);
            sum_s[kind] += c.sharp;
            sum_d[kind] += c.dmc;
            mesh_free(&ms);
            mesh_free(&md);
            grid_free(g);
        }
    printf("mean ball: sharp %.0f dmc %.0f; mean torus: sharp %.0f dmc %.0f\n", (double)sum_s[0] / n,
           (double)sum_d[0] / n, (double)sum_s[1] / n, (double)sum_d[1] / n);
}

static void test_random_volumes(void **unused)
{
    (void)unused;
    int reps = sanitized() ? 4 : 20;
    for (int r = 0; r < reps; r++) {
        grid_t *g = grid_new(LATTICE_CUBIC, NULL);
        int fill = 5 + (int)(rnd() % 46);
        int w = 20 + (int)(rnd() % 16), o = -(int)(rnd() % 20);
        for (int z = o; z < o + w; z++)
            for (int y = o; y < o + w; y++)
                for (int x = o; x < o + w; x++)
                    if ((int)(rnd() % 100) < fill)
                        assert_true(grid_set(g, x, y, z, GRID_LOGODDS_ONE, NULL) >= 0);
        const extractor *ex[2] = {&EXTRACTOR_SHARP, &EXTRACTOR_DMC};
        for (int e = 0; e < 2; e++) {
            mesh a, b;
            march_stats st = {0};
            assert_int_equal(march_full(g, ex[e], &a, &st), 0);
            assert_int_equal(march_full_box(g, ex[e], &b, NULL), 0);
            assert_true(mesh_equal(&a, &b));
            for (uint32_t i = 0; i < a.nt; i++)
                for (int j = 0; j < 3; j++)
                    assert_true(a.t[i][j] < a.nv);
            assert_true(mesh_balanced(&a));
            assert_true(st.cells > 0);
            assert_true(st.unmapped + st.nonmanifold <= st.cells);
            if (e == 0 && r < 4)
                printf("random fill %d%%: cells %llu nonmanifold %llu unmapped %llu\n", fill,
                       (unsigned long long)st.cells, (unsigned long long)st.nonmanifold, (unsigned long long)st.unmapped);
            mesh_free(&a);
            mesh_free(&b);
        }
        grid_free(g);
    }
}

/* a flip at p changes only cells anchored within reach of p */
/* a one-point-thick plate z = 0 over [0,10)^2, framed on two sides by a thick L (x < 3 or
 * y < 3, z in [0,4)): the plate's two sheets are coincident, the edges between them in 4
 * triangles, until the split (docs/sharp-boundary.md, "Split lattice points") separates them
 * along their normals */
static int framed_plate_fn(int x, int y, int z)
{
    if (x < 0 || x >= 10 || y < 0 || y >= 10 || z < 0)
        return 0;
    return (x < 3 || y < 3) ? z < 4 : z == 0;
}

static void test_split_plate(void **unused)
{
    (void)unused;
    grid_t *g = grid_from(framed_plate_fn, -6, 16);
    mesh ms;
    assert_int_equal(march_full(g, &EXTRACTOR_SHARP, &ms, NULL), 0);
    check_closed(&ms, 2, 1);
    assert_true(signed_volume(&ms) > 0);
    /* the copies: off the lattice by at most 9 key units, and the two sheets of the plate's
     * inner points apart in z (one above, one below the plane z = 0) */
    int above = 0, below = 0;
    for (uint32_t i = 0; i < ms.nv; i++) {
        const vkey k = ms.v[i];
        if (is_integral(k))
            continue;
        const int dx = k.x - VKEY_DEN * (int)lround((double)k.x / VKEY_DEN), dy = k.y - VKEY_DEN * (int)lround((double)k.y / VKEY_DEN),
                  dz = k.z - VKEY_DEN * (int)lround((double)k.z / VKEY_DEN);
        if (abs(dx) > 9 || abs(dy) > 9 || abs(dz) > 9)
            continue; /* a centre vertex */
        if (k.x > 4 * VKEY_DEN && k.y > 4 * VKEY_DEN && abs(k.z) <= 9) {
            above += dz > 0;
            below += dz < 0;
        }
    }
    printf("framed plate: %u triangles, inner plate points split %d above, %d below\n", ms.nt, above, below);
    assert_true(above > 0 && above == below);
    mesh_free(&ms);
    grid_free(g);
}

static void test_reach(void **unused)
{
    (void)unused;
    const extractor *ex[2] = {&EXTRACTOR_SHARP, &EXTRACTOR_DMC};
    int reps = sanitized() ? 2 : 8;
    for (int e = 0; e < 2; e++)
        for (int r = 0; r < reps; r++) {
            grid_t *g = grid_new(LATTICE_CUBIC, NULL);
            int fill = 20 + (int)(rnd() % 60);
            for (int z = -10; z < 11; z++)
                for (int y = -10; y < 11; y++)
                    for (int x = -10; x < 11; x++)
                        if ((int)(rnd() % 100) < fill)
                            grid_set(g, x, y, z, GRID_LOGODDS_ONE, NULL);
            grid_t *h = grid_clone(g);
            int8_t v = grid_get(h, 0, 0, 0);
            grid_set(h, 0, 0, 0, (int8_t)(v > 0 ? -GRID_LOGODDS_ONE : GRID_LOGODDS_ONE), NULL);
            int R = ex[e]->reach + 2, changed_far = 0, changed_edge = 0;
            for (int z = -R; z <= R; z++)
                for (int y = -R; y <= R; y++)
                    for (int x = -R; x <= R; x++) {
                        int lo[3] = {x, y, z}, hi[3] = {x + 1, y + 1, z + 1};
                        tri_soup a = {0}, b = {0};
                        assert_int_equal(ex[e]->march_box(g, lo, hi, &a, NULL), 0);
                        assert_int_equal(ex[e]->march_box(h, lo, hi, &b, NULL), 0);
                        int same = a.n == b.n && (!a.n || !memcmp(a.k, b.k, a.n * 3 * sizeof *a.k));
                        int far = abs(x) > ex[e]->reach || abs(y) > ex[e]->reach || abs(z) > ex[e]->reach;
                        if (!same && far)
                            changed_far++;
                        soup_free(&a);
                        soup_free(&b);
                    }
            (void)changed_edge;
            assert_int_equal(changed_far, 0);
            grid_free(g);
            grid_free(h);
        }
}

/* the masks: a 45-degree plane is not thickened, concave edges and corners are added */
static void test_masks(void **unused)
{
    (void)unused;
    enum { W = 13 };
    int dim[3] = {W, W, W};
    uint8_t occ[W * W * W], f[W * W * W];
    /* digital plane x+y+z <= 0 around the centre: S = points with sum 0 only */
    for (int z = 0; z < W; z++)
        for (int y = 0; y < W; y++)
            for (int x = 0; x < W; x++)
                occ[(z * W + y) * W + x] = (x - 6) + (y - 6) + (z - 6) <= 0;
    sharp_boundary_compute(occ, dim, f);
    for (int z = 4; z < W - 4; z++)
        for (int y = 4; y < W - 4; y++)
            for (int x = 4; x < W - 4; x++) {
                int s = (x - 6) + (y - 6) + (z - 6);
                assert_int_equal((f[(z * W + y) * W + x] & SB_S) != 0, s == 0);
            }
    /* prism x+y <= 0: S = x+y = 0 only */
    for (int z = 0; z < W; z++)
        for (int y = 0; y < W; y++)
            for (int x = 0; x < W; x++)
                occ[(z * W + y) * W + x] = (x - 6) + (y - 6) <= 0;
    sharp_boundary_compute(occ, dim, f);
    for (int z = 4; z < W - 4; z++)
        for (int y = 4; y < W - 4; y++)
            for (int x = 4; x < W - 4; x++)
                assert_int_equal((f[(z * W + y) * W + x] & SB_S) != 0, (x - 6) + (y - 6) == 0);
    /* 7-octant object: concave edges (pass 1) and the concave corner (pass 2) join S */
    for (int z = 0; z < W; z++)
        for (int y = 0; y < W; y++)
            for (int x = 0; x < W; x++)
                occ[(z * W + y) * W + x] = !(x > 6 && y > 6 && z > 6);
    sharp_boundary_compute(occ, dim, f);
    assert_true(f[(6 * W + 6) * W + 6] & SB_S);           /* corner */
    assert_false(f[(6 * W + 6) * W + 6] & SB_S1);         /* ... found by pass 2 only */
    assert_true(f[(8 * W + 6) * W + 6] & SB_S1);          /* concave edge (6,6,8) by pass 1 */
    assert_false(f[(5 * W + 5) * W + 5] & SB_S);          /* interior */
    assert_false(f[(6 * W + 6) * W + 5] & SB_S);          /* (5,6,6): interior, next to the corner */
}

/* the bit-row gather equals the byte gather (partial, full and absent blocks, negative
 * coordinates), and the bit-row boundary S equals the byte reference bit for bit */
static void test_rows_equal_bytes(void **unused)
{
    (void)unused;
    int reps = sanitized() ? 20 : 200;
    uint64_t pass1 = 0, pass2 = 0; /* points found by the masks (the comparison is not vacuous) */
    for (int r = 0; r < reps; r++) {
        grid_t *g = grid_new(LATTICE_CUBIC, NULL);
        assert_non_null(g);
        int fill = r & 1 ? 0 : 5 + (int)(rnd() % 90);
        int o0 = -24 + (int)(rnd() % 16);
        for (int z = o0; z < o0 + 40; z++)
            for (int y = o0; y < o0 + 40; y++)
                for (int x = o0; x < o0 + 40; x++) {
                    /* blobs of 16^3 full blocks, thin random shells elsewhere */
                    int blockfull = ((grid_floor_div(x) + grid_floor_div(y) + grid_floor_div(z)) & 3) == 0;
                    if (blockfull || (int)(rnd() % 100) < fill)
                        assert_true(grid_set(g, x, y, z, GRID_LOGODDS_ONE, NULL) >= 0);
                }
        int dim[3] = {9 + (int)(rnd() % 56), 9 + (int)(rnd() % 16), 9 + (int)(rnd() % 16)};
        int lo[3] = {o0 - 4 + (int)(rnd() % 30), o0 - 4 + (int)(rnd() % 30), o0 - 4 + (int)(rnd() % 30)};
        size_t n = (size_t)dim[0] * dim[1] * dim[2], nr = (size_t)dim[1] * dim[2];
        uint8_t *occ = malloc(n), *f = malloc(n);
        uint64_t *o = malloc(nr * 8), *s1 = malloc(nr * 8), *sb = malloc(nr * 8);
        assert_true(occ && f && o && s1 && sb);
        grid_gather(g, lo, dim, occ);
        int kind = cubic_gather_bits(g, lo, dim, o);
        size_t nobj = 0;
        for (size_t i = 0; i < n; i++)
            nobj += occ[i];
        assert_int_equal(kind, !nobj ? CB_EMPTY : nobj == n ? CB_FULL : CB_MIXED);
        sharp_boundary_compute(occ, dim, f);
        sharp_boundary_rows(o, dim, s1, sb);
        for (int z = 0; z < dim[2]; z++)
            for (int y = 0; y < dim[1]; y++) {
                size_t row = (size_t)z * dim[1] + y;
                if (dim[0] < 64)
                    assert_int_equal(o[row] >> dim[0], 0);
                for (int x = 0; x < dim[0]; x++) {
                    uint8_t v = f[row * dim[0] + x];
                    assert_int_equal((int)(o[row] >> x & 1), occ[row * dim[0] + x]);
                    assert_int_equal((int)(s1[row] >> x & 1), (v & SB_S1) != 0);
                    assert_int_equal((int)(sb[row] >> x & 1), (v & SB_S) != 0);
                    pass2 += (v & SB_S) && !(v & SB_S1);
                    if ((v & SB_S1) && x > 0 && y > 0 && z > 0 && x + 1 < dim[0] && y + 1 < dim[1] && z + 1 < dim[2]) {
                        size_t i = row * dim[0] + x, sy = dim[0], sz = (size_t)dim[0] * dim[1];
                        pass1 += occ[i - 1] && occ[i + 1] && occ[i - sy] && occ[i + sy] && occ[i - sz] && occ[i + sz];
                    }
                }
            }
        free(occ);
        free(f);
        free(o);
        free(s1);
        free(sb);
        grid_free(g);
    }
    assert_true(pass1 > 0);
    assert_true(pass2 > 0);
}

/* ---- P7 / P8 / P9 and unmapped ---- */

/* corners of face f = 2a+s (those with bit a == s) */
static unsigned face_mask(int f)
{
    unsigned m = 0;
    for (int c = 0; c < 8; c++)
        if ((c >> (f / 2) & 1) == (f & 1))
            m |= 1u << c;
    return m;
}

/* corner id of an integral key offset inside the cuberille, -1 if not a corner */
static int key_corner(const int16_t *v)
{
    int c = 0;
    for (int a = 0; a < 3; a++) {
        if (v[a] != 0 && v[a] != VKEY_DEN)
            return -1;
        c |= (v[a] == VKEY_DEN) << a;
    }
    return c;
}

/* triangles of entry e containing both corners p and q */
static int tri_cover(const cuberille_table *tb, const ct_entry *e, int p, int q)
{
    int n = 0;
    for (uint32_t t = e->first; t < e->first + e->n; t++) {
        int hp = 0, hq = 0;
        for (int i = 0; i < 3; i++) {
            int c = key_corner(tb->t[t].v[i]);
            hp |= c == p;
            hq |= c == q;
        }
        n += hp && hq;
    }
    return n;
}

static int is_p8(unsigned occ)
{
    for (int a = 0; a < 8; a++)
        if (occ == (1u << a | 1u << (a ^ 3) | 1u << (a ^ 5) | 1u << (a ^ 6) | 1u << (a ^ 7)))
            return 1;
    return 0;
}
static int is_p9(unsigned occ)
{
    unsigned miss = ~occ & 255u;
    for (int f = 0; f < 6; f++)
        if ((miss & face_mask(f)) == miss && __builtin_popcount(miss) == 2 && (miss == 0x81u || 1)) {
            int c[2], k = 0;
            for (int i = 0; i < 8; i++)
                if (miss >> i & 1)
                    c[k++] = i;
            if (__builtin_popcount((unsigned)(c[0] ^ c[1])) == 2)
                return 1;
        }
    return 0;
}

static void test_p7_p8_graphs(void **unused)
{
    (void)unused;
    const cuberille_table *tb = cuberille_table_sharp();
    assert_non_null(tb);
    /* labelled subgraphs of K4 per isomorphism class (a fact about graphs, not the code) */
    static const int k4_classes[12] = {0, 1, 6, 12, 3, 4, 4, 12, 3, 12, 6, 1};
    static const unsigned tets[2] = {0x96u, 0x69u};
    for (int k = 0; k < 2; k++) {
        unsigned idx = tets[k] | tets[k] << 8;
        assert_true(tb->e[idx].flags & CT_P7);
        int cnt[12] = {0};
        for (unsigned eb = 0; eb < 64; eb++) {
            const ct_entry *e = ct_lookup(tb, idx, eb);
            assert_true(e->cls >= 1 && e->cls <= 11);
            cnt[e->cls]++;
            /* G: the tetrahedron's edge on every face whose neighbour is not empty */
            int sides = e->flags & CT_NONMANIFOLD ? 2 : 1, parity_ok = 1;
            for (int f = 0; f < 6; f++) {
                unsigned on = tets[k] & face_mask(f);
                int p = __builtin_ctz(on), q = 31 - __builtin_clz(on), g = !(eb >> f & 1);
                int c = tri_cover(tb, e, p, q);
                assert_int_equal(c % sides, 0);
                c /= sides;
                if (g)
                    assert_true(c >= 1); /* every path of G is in the surface */
                parity_ok &= (c & 1) == g;
            }
            /* the paper's manifold graphs: 1 (no edge), 5 (triangle), 8 (4-cycle) */
            if (e->cls == 1 || e->cls == 5 || e->cls == 8)
                assert_true(parity_ok);
            if (e->cls == 1) { /* isolated tetrahedron: the closed one-sided tetrahedron */
                assert_int_equal(e->n, 4);
                assert_false(e->flags & CT_NONMANIFOLD);
            }
            if (e->cls == 5)
                assert_int_equal(e->n, 3 * sides); /* the sharp corner of three triangles */
            if (e->cls == 8)
                assert_int_equal(e->n, 2 * sides);
        }
        for (int c = 1; c <= 11; c++)
            assert_int_equal(cnt[c], k4_classes[c]);
    }
    for (int a = 0; a < 8; a++) {
        unsigned occ = 1u << a | 1u << (a ^ 3) | 1u << (a ^ 5) | 1u << (a ^ 6) | 1u << (a ^ 7);
        unsigned idx = occ | occ << 8;
        assert_true(tb->e[idx].flags & CT_P8);
        int cnt[5] = {0};
        for (unsigned eb = 0; eb < 64; eb++) {
            const ct_entry *e = ct_lookup(tb, idx, eb);
            int g = 0;
            for (int f = 0; f < 6; f++)
                g += (face_mask(f) >> a & 1) && !(eb >> f & 1); /* a's faces with a non-empty neighbour */
            assert_int_equal(e->cls, 1 + g);
            cnt[e->cls]++;
        }
        assert_int_equal(cnt[1], 8);
        assert_int_equal(cnt[2], 24);
        assert_int_equal(cnt[3], 24);
        assert_int_equal(cnt[4], 8);
    }
    /* P9: 12 placements, each non-manifold by design */
    int n9 = 0;
    for (unsigned occ = 0; occ < 256; occ++) {
        int p9 = (tb->e[occ | occ << 8].flags & CT_P9) != 0;
        assert_int_equal(p9, is_p9(occ));
        n9 += p9;
        if (p9)
            assert_true(tb->e[occ | occ << 8].flags & CT_NONMANIFOLD);
    }
    assert_int_equal(n9, 12);
}

/* P7 and P8 in all 64 emptiness contexts, with random fillings around: the soup closes */
static void test_p7_p8_contexts_close(void **unused)
{
    (void)unused;
    const cuberille_table *tb = cuberille_table_sharp();
    assert_non_null(tb);
    unsigned pats[10] = {0x96u, 0x69u};
    for (int a = 0; a < 8; a++)
        pats[2 + a] = 1u << a | 1u << (a ^ 3) | 1u << (a ^ 5) | 1u << (a ^ 6) | 1u << (a ^ 7);
    int fills = sanitized() ? 2 : 8;
    tri_soup s = {0};
    uint8_t st[64];
    for (int pi = 0; pi < 10; pi++)
        for (unsigned eb = 0; eb < 64; eb++)
            for (int r = 0; r < fills; r++) {
                for (int i = 0; i < 64; i++)
                    st[i] = (uint8_t)(rnd() % 3);
                for (int k = 0; k < 8; k++) /* the centre cuberille, anchor (1,1,1) */
                    st[((1 + (k >> 2)) * 4 + 1 + (k >> 1 & 1)) * 4 + 1 + (k & 1)] = (uint8_t)(pats[pi] >> k & 1 ? 2 : 0);
                for (int f = 0; f < 6; f++) {
                    int ax = f / 2, u = (ax + 1) % 3, v = (ax + 2) % 3, keep = (int)(rnd() % 4);
                    for (int j = 0; j < 4; j++) {
                        int p[3] = {1, 1, 1};
                        p[ax] = f & 1 ? 3 : 0;
                        p[u] += j & 1;
                        p[v] += j >> 1;
                        uint8_t *c = &st[(p[2] * 4 + p[1]) * 4 + p[0]];
                        if (eb >> f & 1)
                            *c = 0;
                        else if (j == keep && !*c)
                            *c = (uint8_t)(1 + (rnd() & 1));
                    }
                }
                assert_int_equal(empty_byte_of(st, 4, 1, 1, 1), eb);
                soup_clear(&s);
                table_context(tb, 1, st, 4, &s);
                assert_true(soup_balanced(s.k, s.n));
            }
    soup_free(&s);
}

static grid_t *grid_points(const int (*p)[3], int n)
{
    grid_t *g = grid_new(LATTICE_CUBIC, NULL);
    assert_non_null(g);
    for (int i = 0; i < n; i++)
        assert_true(grid_set(g, p[i][0], p[i][1], p[i][2], GRID_LOGODDS_ONE, NULL) >= 0);
    return g;
}

static void test_p7_p8_p9_objects(void **unused)
{
    (void)unused;
    /* a tetrahedron of 4 points: P7 with graph 1, a closed manifold */
    static const int tet[4][3] = {{4, 3, 3}, {3, 4, 3}, {3, 3, 4}, {4, 4, 4}};
    grid_t *g = grid_points(tet, 4);
    mesh m;
    march_stats st = {0};
    assert_int_equal(march_full(g, &EXTRACTOR_SHARP, &m, &st), 0);
    assert_int_equal(m.nt, 4);
    check_closed(&m, 2, 1);
    assert_true(signed_volume(&m) > 0);
    assert_int_equal(st.nonmanifold, 0);
    mesh_free(&m);
    grid_free(g);
    /* P8 alone: corner, its three face-diagonal partners and antipode. The three faces at
     * the antipode have 3 object corners with thin arms (nothing beyond): their diagonals are
     * open (thin-arm rule), so the regular construction closes it, a tetrahedron without the
     * corner. The cuberilles beyond the corner's faces are empty, so its diagonal paths are
     * erased (the paper's rule), and not counted unmapped */
    static const int p8[5][3] = {{3, 3, 3}, {4, 4, 3}, {4, 3, 4}, {3, 4, 4}, {4, 4, 4}};
    g = grid_points(p8, 5);
    memset(&st, 0, sizeof st);
    assert_int_equal(march_full(g, &EXTRACTOR_SHARP, &m, &st), 0);
    check_closed(&m, 2, 1);
    assert_true(signed_volume(&m) > 0);
    assert_int_equal(st.nonmanifold, 0);
    assert_int_equal(st.unmapped, 0);
    mesh_free(&m);
    grid_free(g);
    /* P9 alone (6 points, the missing two a diagonal of face x=3): its side faces' arms are
     * thin, so it closes as a manifold wedge, not the three patches of P9 */
    static const int p9[6][3] = {{3, 3, 3}, {3, 4, 4}, {4, 3, 3}, {4, 4, 3}, {4, 3, 4}, {4, 4, 4}};
    g = grid_points(p9, 6);
    memset(&st, 0, sizeof st);
    assert_int_equal(march_full(g, &EXTRACTOR_SHARP, &m, &st), 0);
    check_closed(&m, 2, 1);
    assert_true(signed_volume(&m) > 0);
    assert_int_equal(st.nonmanifold, 0);
    mesh_free(&m);
    grid_free(g);
}

/* unmapped, recomputed point by point. A cuberille counts when some face f holds just two
 * diagonal object corners p, q, the neighbour across f is not empty, and
 * - it is P7/P8 (S = O) with a thin face (the regular construction, which never uses a
 *   diagonal), or
 * - it is regular, or P9 with a thin face, and claims f (claim_by_definition), yet none of its
 *   triangles has both p and q as vertices (the bridge is not in its surface). */
static uint64_t unmapped_by_definition(const grid_t *g, const int lo[3], const int hi[3])
{
    const cuberille_table *tb = cuberille_table_sharp();
    assert_non_null(tb);
    int r = SHARP_S_RADIUS + 1, plo[3], dim[3];
    for (int a = 0; a < 3; a++) {
        plo[a] = lo[a] - r;
        dim[a] = hi[a] - lo[a] + 2 * r + 1;
    }
    size_t n = (size_t)dim[0] * dim[1] * dim[2];
    uint8_t *occ = malloc(n), *f = malloc(n);
    assert_true(occ && f);
    grid_gather(g, plo, dim, occ);
    sharp_boundary_compute(occ, dim, f);
    const dense dd = {occ, {plo[0], plo[1], plo[2]}, {dim[0], dim[1], dim[2]}};
    uint64_t count = 0;
    for (int z = lo[2]; z < hi[2]; z++)
        for (int y = lo[1]; y < hi[1]; y++)
            for (int x = lo[0]; x < hi[0]; x++) {
                unsigned o = 0, sb = 0;
                for (int k = 0; k < 8; k++) {
                    size_t i = ((size_t)(z - plo[2] + (k >> 2 & 1)) * dim[1] + (y - plo[1] + (k >> 1 & 1))) * dim[0] +
                               (x - plo[0] + (k & 1));
                    o |= (unsigned)occ[i] << k;
                    sb |= (unsigned)((f[i] & SB_S) != 0) << k;
                }
                if (!o || o == 255)
                    continue;
                /* P7/P8 with a thin face: the regular construction, every diagonal path kept
                 * unused; P9 with a thin face: the regular construction with its claims */
                const int p78 = sb == o && (o == 0x96u || o == 0x69u || is_p8(o)), comp = p78 || (sb == o && is_p9(o));
                const unsigned th = thin_by_definition(dense_occ, &dd, x, y, z, o, sb);
                if (comp && !th)
                    continue;
                const unsigned cl = p78 ? 0 : claim_by_definition(dense_occ, &dd, x, y, z, o);
                const ct_entry *e = ct_lookup2(tb, o | sb << 8, 0, th | cl);
                int bad = 0;
                for (int fc = 0; fc < 6 && !bad; fc++) {
                    unsigned on = o & face_mask(fc);
                    if (__builtin_popcount(on) != 2 || __builtin_popcount((unsigned)(__builtin_ctz(on) ^ (31 - __builtin_clz(on)))) != 2)
                        continue;
                    if (!p78 && !(cl >> fc & 1))
                        continue;
                    int a = fc / 2, sd = fc & 1, any = 0;
                    for (int j = 0; j < 4; j++) {
                        int p[3] = {x, y, z}, u = (a + 1) % 3, v = (a + 2) % 3;
                        p[a] += sd ? 2 : -1;
                        p[u] += j & 1;
                        p[v] += j >> 1;
                        any |= dense_occ(&dd, p[0], p[1], p[2]);
                    }
                    if (!any)
                        continue;
                    int used = 0, cp = __builtin_ctz(on), cq = 31 - __builtin_clz(on);
                    for (uint32_t t = e->first; !p78 && t < e->first + e->n && !used; t++) {
                        int hp = 0, hq = 0;
                        for (int k = 0; k < 3; k++) {
                            const int16_t *v = tb->t[t].v[k];
                            int isc = 1, c = 0;
                            for (int d = 0; d < 3; d++) {
                                isc &= v[d] == 0 || v[d] == VKEY_DEN;
                                c |= (v[d] == VKEY_DEN) << d;
                            }
                            hp |= isc && c == cp;
                            hq |= isc && c == cq;
                        }
                        used = hp && hq;
                    }
                    bad = !used;
                }
                count += bad;
            }
    free(occ);
    free(f);
    return count;
}

static int cmp_tri9(const void *x, const void *y)
{
    return memcmp(x, y, 3 * sizeof(vkey));
}

/* the extractor's output (bit rows, word-op emptiness byte) equals a cell-by-cell march from
 * the byte reference S and the emptiness byte by its definition, P7/P8 contexts included */
/* ---- the vertex split (docs/sharp-boundary.md, "Split lattice points") from its text, on a
 * whole soup: union-find over the triangles at a lattice point p, joined in pairs at each edge
 * p-q (an edge in more than two: sorted by angle round it, right-handed about its direction
 * from the lexicographically smaller end, ties backwards first and then by the third vertex;
 * brackets matched: a forward triangle with the next backward one in increasing angle). Each
 * class is a disc; with two or more, every disc gets a copy of p moved by 8 key units (max
 * norm, truncated) along 3360 x (the sum of its link vertices) + (the sum of its triangles'
 * normals), later discs one step further in x while they meet an earlier copy. ---- */
typedef struct vinc { vkey p; uint32_t t; } vinc;
static int cmp_vinc(const void *x, const void *y)
{
    const vinc *a = x, *b = y;
    int c = vkey_cmp(&a->p, &b->p);
    return c ? c : (a->t > b->t) - (a->t < b->t);
}
static int is_lattice(vkey k) { return k.x % VKEY_DEN == 0 && k.y % VKEY_DEN == 0 && k.z % VKEY_DEN == 0; }
static uint32_t uf(uint32_t *par, uint32_t x)
{
    while (par[x] != x)
        x = par[x] = par[par[x]];
    return x;
}
typedef struct rmember { int i, fwd; int64_t x, y; vkey third; } rmember;
static int cmp_rmember(const void *pa, const void *pb)
{
    const rmember *a = pa, *b = pb;
    int ha = a->y < 0 || (a->y == 0 && a->x < 0), hb = b->y < 0 || (b->y == 0 && b->x < 0);
    if (ha != hb)
        return ha - hb;
    int64_t c = a->x * b->y - a->y * b->x;
    if (c)
        return c > 0 ? -1 : 1;
    if (a->fwd != b->fwd)
        return a->fwd - b->fwd;
    return vkey_cmp(&a->third, &b->third);
}
static int64_t gcd_ll(int64_t a, int64_t b)
{
    if (a < 0)
        a = -a;
    if (b < 0)
        b = -b;
    return b ? gcd_ll(b, a % b) : a;
}

/* out = the triangles of all with inner[t] set, lattice points split; returns the points split.
 * disc_p / disc_one (room for 3 all->n) get each lattice point with an inner triangle and
 * whether its triangles are one disc (every edge at it in two, one class). */
static uint64_t split_by_definition(const tri_soup *all, const uint8_t *inner, tri_soup *out, vkey *disc_p,
                                    uint8_t *disc_one, size_t *ndisc)
{
    *ndisc = 0;
    size_t nv = 0;
    vinc *vi = malloc((3 * all->n + 1) * sizeof *vi);
    int32_t(*off)[3][3] = calloc(all->n + 1, sizeof *off);
    assert_true(vi && off);
    for (size_t t = 0; t < all->n; t++)
        for (int j = 0; j < 3; j++)
            if (is_lattice(all->k[3 * t + j]))
                vi[nv++] = (vinc){all->k[3 * t + j], (uint32_t)t};
    qsort(vi, nv, sizeof *vi, cmp_vinc);
    uint64_t nsplit = 0;
    for (size_t g0 = 0; g0 < nv;) {
        size_t g1 = g0;
        int any_inner = 0;
        while (g1 < nv && vkey_eq(vi[g1].p, vi[g0].p))
            any_inner |= inner[vi[g1++].t];
        const int n = (int)(g1 - g0);
        const vkey p = vi[g0].p;
        if (!any_inner || n > 64) {
            g0 = g1;
            continue;
        }
        vkey A[64], B[64]; /* triangle i = (p, A[i], B[i]) */
        uint32_t par[64];
        for (int i = 0; i < n; i++) {
            const vkey *v = all->k + 3 * vi[g0 + i].t;
            int j = 0;
            while (!vkey_eq(v[j], p))
                j++;
            A[i] = v[(j + 1) % 3];
            B[i] = v[(j + 2) % 3];
            par[i] = (uint32_t)i;
        }
        int ok = 1;
        for (int i = 0; i < 2 * n && ok; i++) {
            const vkey q = i < n ? A[i] : B[i - n]; /* the edge p-q, each distinct q once */
            int first = 1;
            for (int h = 0; h < i; h++)
                first &= !vkey_eq(h < n ? A[h] : B[h - n], q);
            if (!first)
                continue;
            rmember m[64];
            int nm = 0, nf = 0;
            const int p_low = vkey_cmp(&p, &q) < 0;
            const vkey lo_end = p_low ? p : q, hi_end = p_low ? q : p;
            int64_t d[3] = {hi_end.x - lo_end.x, hi_end.y - lo_end.y, hi_end.z - lo_end.z};
            int64_t gd = gcd_ll(gcd_ll(d[0], d[1]), d[2]);
            for (int a = 0; a < 3; a++)
                d[a] /= gd;
            int k = 0;
            for (int a = 1; a < 3; a++)
                if (llabs(d[a]) < llabs(d[k]))
                    k = a;
            const int64_t uk[3] = {k == 0, k == 1, k == 2};
            const int64_t e[3] = {d[1] * uk[2] - d[2] * uk[1], d[2] * uk[0] - d[0] * uk[2], d[0] * uk[1] - d[1] * uk[0]};
            const int64_t f[3] = {d[1] * e[2] - d[2] * e[1], d[2] * e[0] - d[0] * e[2], d[0] * e[1] - d[1] * e[0]};
            for (int h = 0; h < n; h++) {
                const int pq = vkey_eq(A[h], q), qp = vkey_eq(B[h], q);
                if (!pq && !qp)
                    continue;
                rmember x = {h, pq ? p_low : !p_low, 0, 0, pq ? B[h] : A[h]};
                const int64_t r[3] = {x.third.x - lo_end.x, x.third.y - lo_end.y, x.third.z - lo_end.z};
                x.x = r[0] * e[0] + r[1] * e[1] + r[2] * e[2];
                x.y = r[0] * f[0] + r[1] * f[1] + r[2] * f[2];
                nf += x.fwd;
                m[nm++] = x;
            }
            if (2 * nf != nm) {
                ok = 0;
                break;
            }
            qsort(m, (size_t)nm, sizeof *m, cmp_rmember);
            int done[64] = {0}, left = nm;
            while (left) { /* match an adjacent (among the unmatched) forward-then-backward pair */
                int hit = 0;
                for (int s = 0; s < nm && !hit; s++) {
                    if (done[s] || !m[s].fwd)
                        continue;
                    int t2 = (s + 1) % nm;
                    while (done[t2])
                        t2 = (t2 + 1) % nm;
                    if (!m[t2].fwd) {
                        done[s] = done[t2] = 1;
                        par[uf(par, (uint32_t)m[s].i)] = uf(par, (uint32_t)m[t2].i);
                        left -= 2;
                        hit = 1;
                    }
                }
                assert_true(hit);
            }
        }
        int comp[64], nc = 0;
        for (int i = 0; i < n; i++)
            comp[i] = -1;
        for (int i = 0; i < n && ok; i++) {
            uint32_t r = uf(par, (uint32_t)i);
            if (comp[r] < 0)
                comp[r] = nc++;
        }
        int distinct = 1;
        for (int i = 0; i < n; i++)
            for (int h = 0; h < i; h++)
                distinct &= !vkey_eq(A[h], A[i]);
        disc_p[*ndisc] = p;
        disc_one[(*ndisc)++] = (uint8_t)(ok && nc == 1 && distinct);
        if (ok && nc >= 2) {
            nsplit++;
            int32_t dl[64][3];
            for (int c = 0; c < nc; c++) {
                int64_t sum[3] = {0, 0, 0}, mx = 0;
                int64_t nrm[3] = {0, 0, 0};
                for (int i = 0; i < n; i++)
                    if (comp[uf(par, (uint32_t)i)] == c) {
                        const int64_t u[3] = {A[i].x - p.x, A[i].y - p.y, A[i].z - p.z};
                        const int64_t w[3] = {B[i].x - p.x, B[i].y - p.y, B[i].z - p.z};
                        for (int a = 0; a < 3; a++) {
                            sum[a] += u[a] + w[a];
                            nrm[a] += u[(a + 1) % 3] * w[(a + 2) % 3] - u[(a + 2) % 3] * w[(a + 1) % 3];
                        }
                    }
                for (int a = 0; a < 3; a++)
                    sum[a] = sum[a] * 4 * VKEY_DEN + nrm[a];
                for (int a = 0; a < 3; a++)
                    if (llabs(sum[a]) > mx)
                        mx = llabs(sum[a]);
                for (int a = 0; a < 3; a++)
                    dl[c][a] = mx ? (int32_t)(sum[a] * 8 / mx) : 0;
                for (int again = 1; again;) {
                    again = 0;
                    for (int h = 0; h < c; h++)
                        if (dl[h][0] == dl[c][0] && dl[h][1] == dl[c][1] && dl[h][2] == dl[c][2]) {
                            dl[c][0]++;
                            again = 1;
                        }
                }
            }
            for (int i = 0; i < n; i++) {
                const uint32_t t = vi[g0 + i].t;
                for (int j = 0; j < 3; j++)
                    if (vkey_eq(all->k[3 * t + j], p))
                        memcpy(off[t][j], dl[comp[uf(par, (uint32_t)i)]], sizeof off[t][j]);
            }
        }
        g0 = g1;
    }
    for (size_t t = 0; t < all->n; t++)
        if (inner[t]) {
            vkey v[3];
            for (int j = 0; j < 3; j++) {
                v[j] = all->k[3 * t + j];
                v[j].x += off[t][j][0];
                v[j].y += off[t][j][1];
                v[j].z += off[t][j][2];
            }
            assert_int_equal(soup_push(out, v[0], v[1], v[2]), 0);
        }
    free(vi);
    free(off);
    return nsplit;
}

static void test_march_equals_definition(void **unused)
{
    (void)unused;
    const cuberille_table *tb = cuberille_table_sharp();
    assert_non_null(tb);
    int reps = sanitized() ? 4 : 24;
    uint64_t compound = 0, thin_cells = 0, claim_cells = 0, splits = 0, discs_one = 0, discs_not = 0;
    for (int r = 0; r < reps; r++) {
        grid_t *g = grid_new(LATTICE_CUBIC, NULL);
        int fill = 5 + (int)(rnd() % 46), w = 12;
        for (int z = 0; z < w; z++)
            for (int y = 0; y < w; y++)
                for (int x = 0; x < w; x++)
                    if ((int)(rnd() % 100) < fill)
                        assert_true(grid_set(g, x, y, z, GRID_LOGODDS_ONE, NULL) >= 0);
        int lo[3] = {-2, -2, -2}, hi[3] = {w + 1, w + 1, w + 1}, pad = SHARP_S_RADIUS + 1, plo[3], dim[3];
        for (int a = 0; a < 3; a++) {
            plo[a] = lo[a] - pad;
            dim[a] = hi[a] - lo[a] + 2 * pad + 1;
        }
        size_t n = (size_t)dim[0] * dim[1] * dim[2];
        uint8_t *occ = malloc(n), *f = malloc(n);
        assert_true(occ && f);
        grid_gather(g, plo, dim, occ);
        sharp_boundary_compute(occ, dim, f);
        tri_soup a = {0}, b = {0}, all = {0};
        uint8_t *inner = NULL;
        size_t ninner = 0;
        const int E[3] = {hi[0] - lo[0] + 2, hi[1] - lo[1] + 2, hi[2] - lo[2] + 2};
        const ct_entry **ents = calloc((size_t)E[0] * E[1] * E[2], sizeof *ents);
        assert_non_null(ents);
        /* the cells of the box and one layer round it: the split of a corner reads all 8
         * cells at it */
        for (int z = lo[2] - 1; z <= hi[2]; z++)
            for (int y = lo[1] - 1; y <= hi[1]; y++)
                for (int x = lo[0] - 1; x <= hi[0]; x++) {
                    const int in_box = x >= lo[0] && y >= lo[1] && z >= lo[2] && x < hi[0] && y < hi[1] && z < hi[2];
                    unsigned o = 0, sb = 0, eb = 0;
                    for (int k = 0; k < 8; k++) {
                        size_t i = ((size_t)(z - plo[2] + (k >> 2 & 1)) * dim[1] + (y - plo[1] + (k >> 1 & 1))) * dim[0] +
                                   (x - plo[0] + (k & 1));
                        o |= (unsigned)occ[i] << k;
                        sb |= (unsigned)((f[i] & SB_S) != 0) << k;
                    }
                    for (int fc = 0; fc < 6; fc++) {
                        int ax = fc / 2, u = (ax + 1) % 3, v = (ax + 2) % 3, any = 0;
                        for (int j = 0; j < 4; j++) {
                            int p[3] = {x, y, z};
                            p[ax] += fc & 1 ? 2 : -1;
                            p[u] += j & 1;
                            p[v] += j >> 1;
                            any |= occ[((size_t)(p[2] - plo[2]) * dim[1] + (p[1] - plo[1])) * dim[0] + (p[0] - plo[0])];
                        }
                        eb |= (unsigned)!any << fc;
                    }
                    const dense dd = {occ, {plo[0], plo[1], plo[2]}, {dim[0], dim[1], dim[2]}};
                    unsigned th = thin_by_definition(dense_occ, &dd, x, y, z, o, sb);
                    unsigned cl = claim_by_definition(dense_occ, &dd, x, y, z, o);
                    if (in_box) {
                        compound += tb->e[o | sb << 8].ctx != 0 && !th;
                        thin_cells += th != 0;
                        claim_cells += cl != 0;
                    }
                    const size_t before = all.n;
                    ents[((size_t)(z - lo[2] + 1) * E[1] + (y - lo[1] + 1)) * E[0] + (x - lo[0] + 1)] =
                        ct_lookup2(tb, o | sb << 8, eb, th | cl);
                    emit_entry_thin(tb, o | sb << 8, eb, th | cl, x, y, z, &all);
                    if (all.n > ninner) {
                        ninner = 2 * all.n + 64;
                        inner = realloc(inner, ninner);
                        assert_non_null(inner);
                    }
                    for (size_t t = before; t < all.n; t++)
                        inner[t] = (uint8_t)in_box;
                }
        vkey *disc_p = malloc((3 * all.n + 1) * sizeof *disc_p);
        uint8_t *disc_one = malloc(3 * all.n + 1);
        size_t ndisc = 0;
        assert_true(disc_p && disc_one);
        splits += split_by_definition(&all, inner, &a, disc_p, disc_one, &ndisc);
        /* the extractor's quick test (cs_one_disc) answers exactly "one disc" */
        for (size_t i = 0; i < ndisc; i++) {
            const ct_entry *cells[8];
            for (int ci = 0; ci < 8; ci++) {
                const int q[3] = {disc_p[i].x / VKEY_DEN - 1 + (ci & 1), disc_p[i].y / VKEY_DEN - 1 + (ci >> 1 & 1),
                                  disc_p[i].z / VKEY_DEN - 1 + (ci >> 2 & 1)};
                cells[ci] = ents[((size_t)(q[2] - lo[2] + 1) * E[1] + (q[1] - lo[1] + 1)) * E[0] + (q[0] - lo[0] + 1)];
            }
            assert_int_equal(cs_one_disc(tb, cells), disc_one[i]);
            discs_one += disc_one[i];
            discs_not += !disc_one[i];
        }
        free(disc_p);
        free(disc_one);
        free(ents);
        soup_free(&all);
        free(inner);
        assert_int_equal(EXTRACTOR_SHARP.march_box(g, lo, hi, &b, NULL), 0);
        assert_int_equal(a.n, b.n);
        if (a.n) {
            qsort(a.k, a.n, 3 * sizeof(vkey), cmp_tri9);
            qsort(b.k, b.n, 3 * sizeof(vkey), cmp_tri9);
        }
        assert_true(!a.n || !memcmp(a.k, b.k, a.n * 3 * sizeof(vkey)));
        soup_free(&a);
        soup_free(&b);
        free(occ);
        free(f);
        grid_free(g);
    }
    assert_true(compound > 0);
    assert_true(thin_cells > 0);
    assert_true(claim_cells > 0);
    printf("equals definition: %llu lattice points split; quick test: %llu one disc, %llu not\n",
           (unsigned long long)splits, (unsigned long long)discs_one, (unsigned long long)discs_not);
    assert_true(splits > 0);
    assert_true(discs_one > 0 && discs_not >= splits); /* a split point is never one disc */
}

static int edge_cubes_fn(int x, int y, int z)
{
    int inz = z >= 0 && z < 6;
    return inz && ((x >= 0 && x < 6 && y >= 0 && y < 6) || (x >= 6 && x < 12 && y >= 6 && y < 12));
}

static void test_unmapped(void **unused)
{
    (void)unused;
    /* two boxes touching along an edge: the paper joins them there (object 18-connected),
     * the face-region construction keeps them apart: those cuberilles are counted */
    grid_t *g = grid_from(edge_cubes_fn, -4, 16);
    mesh m;
    march_stats st = {0};
    assert_int_equal(march_full(g, &EXTRACTOR_SHARP, &m, &st), 0);
    check_closed(&m, 4, 2);
    assert_true(st.unmapped > 0);
    int lo[3] = {-8, -8, -8}, hi[3] = {20, 20, 20};
    march_stats sb = {0};
    tri_soup s = {0};
    assert_int_equal(EXTRACTOR_SHARP.march_box(g, lo, hi, &s, &sb), 0);
    assert_int_equal(sb.unmapped, unmapped_by_definition(g, lo, hi));
    soup_free(&s);
    mesh_free(&m);
    grid_free(g);
    /* random volumes: the count equals the definition */
    int reps = sanitized() ? 3 : 12;
    uint64_t total = 0;
    for (int r = 0; r < reps; r++) {
        g = grid_new(LATTICE_CUBIC, NULL);
        int fill = 5 + (int)(rnd() % 46), w = 14;
        for (int z = 0; z < w; z++)
            for (int y = 0; y < w; y++)
                for (int x = 0; x < w; x++)
                    if ((int)(rnd() % 100) < fill)
                        assert_true(grid_set(g, x, y, z, GRID_LOGODDS_ONE, NULL) >= 0);
        int blo[3] = {-2, -2, -2}, bhi[3] = {w + 1, w + 1, w + 1};
        memset(&sb, 0, sizeof sb);
        tri_soup t = {0};
        assert_int_equal(EXTRACTOR_SHARP.march_box(g, blo, bhi, &t, &sb), 0);
        uint64_t want = unmapped_by_definition(g, blo, bhi);
        assert_int_equal(sb.unmapped, want);
        total += want;
        soup_free(&t);
        grid_free(g);
    }
    assert_true(total > 0);
}

/* argv[1] selects tests (tests/test_select.h): ctest runs three parts (march_cubic_tables,
 * _volumes, _rest) so that none comes near its time limit under ASan. */
int main(int argc, char **argv)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_tables_close_exhaustive),
        cmocka_unit_test(test_masks),
        cmocka_unit_test(test_rows_equal_bytes),
        cmocka_unit_test(test_p7_p8_graphs),
        cmocka_unit_test(test_p7_p8_contexts_close),
        cmocka_unit_test(test_p7_p8_p9_objects),
        cmocka_unit_test(test_unmapped),
        cmocka_unit_test(test_march_equals_definition),
        cmocka_unit_test(test_box),
        cmocka_unit_test(test_lshape_staircase_corner),
        cmocka_unit_test(test_balls_tori),
        cmocka_unit_test(test_random_volumes),
        cmocka_unit_test(test_split_plate),
        cmocka_unit_test(test_reach),
    };
    return test_select_run(tests, sizeof tests / sizeof tests[0], argc, argv);
}
