/* Every entry of the generated fcc case tables: the patches separate object from background
 * corners (crossing parity along segments to an interior point), are oriented from object to
 * background, are complement-symmetric, have their boundary on the cell boundary, use
 * face chords only where the rd rule says, and have the triangle sums worked out by hand in
 * docs/fcc-geometry.md (248 / 20 / 320 / 248). */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "march/fcc/fcc_cases.h"

typedef struct { double p[3]; } v3;

static v3 vof(const int8_t *h) { return (v3){{h[0] / 2.0, h[1] / 2.0, h[2] / 2.0}}; }
static v3 sub(v3 a, v3 b) { return (v3){{a.p[0] - b.p[0], a.p[1] - b.p[1], a.p[2] - b.p[2]}}; }
static v3 cross(v3 a, v3 b)
{
    return (v3){{a.p[1] * b.p[2] - a.p[2] * b.p[1], a.p[2] * b.p[0] - a.p[0] * b.p[2], a.p[0] * b.p[1] - a.p[1] * b.p[0]}};
}
static double dot(v3 a, v3 b) { return a.p[0] * b.p[0] + a.p[1] * b.p[1] + a.p[2] * b.p[2]; }

/* does the open segment a-b cross triangle t? (generic positions: no tolerance games) */
static int seg_hits(v3 a, v3 b, const int8_t t[3][3])
{
    v3 p0 = vof(t[0]), p1 = vof(t[1]), p2 = vof(t[2]);
    v3 d = sub(b, a), e1 = sub(p1, p0), e2 = sub(p2, p0), h = cross(d, e2);
    double det = dot(e1, h);
    if (fabs(det) < 1e-12)
        return 0;
    v3 s = sub(a, p0);
    double u = dot(s, h) / det;
    if (u < 0 || u > 1)
        return 0;
    v3 q = cross(s, e1);
    double v = dot(d, q) / det, w = dot(e2, q) / det;
    return v >= 0 && u + v <= 1 && w > 0 && w < 1;
}

static int side(const fcc_case *c, v3 x, v3 g)
{
    int n = 0;
    for (int i = 0; i < c->n; i++)
        n += seg_hits(x, g, c->v[i]);
    return n & 1;
}

/* corners (unit coords) of a cell kind: 0 octahedron / rd, 1/2 tetrahedron of parity 0/1 */
static int corners(int kind, v3 out[6])
{
    if (kind == 0) {
        for (int i = 0; i < 6; i++)
            out[i] = (v3){{FCC_OCTA_CORNERS[i][0], FCC_OCTA_CORNERS[i][1], FCC_OCTA_CORNERS[i][2]}};
        return 6;
    }
    for (int i = 0; i < 4; i++)
        out[i] = (v3){{FCC_TETRA_CORNERS[kind - 1][i][0], FCC_TETRA_CORNERS[kind - 1][i][1],
                       FCC_TETRA_CORNERS[kind - 1][i][2]}};
    return 4;
}

static void check_entry(const fcc_case *c, int kind, unsigned cfg, const char *what)
{
    v3 cn[6];
    int nc = corners(kind, cn);
    v3 g = {{0.0913, 0.0571, -0.0377}};
    if (kind)
        for (int a = 0; a < 3; a++)
            g.p[a] = 0.5 + g.p[a];
    int k0 = side(c, cn[0], g) ^ (int)(cfg & 1);
    for (int i = 0; i < nc; i++) {
        int s = side(c, cn[i], g) ^ k0;
        if (s != (int)((cfg >> i) & 1))
            fail_msg("%s cfg %u: corner %d on the wrong side", what, cfg, i);
    }
    for (int t = 0; t < c->n; t++) {
        v3 p0 = vof(c->v[t][0]), p1 = vof(c->v[t][1]), p2 = vof(c->v[t][2]);
        v3 n = cross(sub(p1, p0), sub(p2, p0));
        double len = sqrt(dot(n, n));
        assert_true(len > 1e-9); /* not degenerate */
        v3 ctr = {{(p0.p[0] + p1.p[0] + p2.p[0]) / 3, (p0.p[1] + p1.p[1] + p2.p[1]) / 3, (p0.p[2] + p1.p[2] + p2.p[2]) / 3}};
        v3 fwd = ctr, back = ctr;
        for (int a = 0; a < 3; a++) {
            fwd.p[a] += 1e-4 * n.p[a] / len;
            back.p[a] -= 1e-4 * n.p[a] / len;
        }
        /* normal points to the background (label 0), away from the object (label 1) */
        if ((side(c, fwd, g) ^ k0) != 0 || (side(c, back, g) ^ k0) != 1)
            fail_msg("%s cfg %u: triangle %d misoriented", what, cfg, t);
    }
}

/* Edges used once, as directed pairs of half-unit points, packed. */
static int boundary_edges(const fcc_case *c, int64_t *out)
{
    int n = 0;
    for (int t = 0; t < c->n; t++)
        for (int k = 0; k < 3; k++) {
            const int8_t *a = c->v[t][k], *b = c->v[t][(k + 1) % 3];
            int shared = 0;
            for (int u = 0; u < c->n; u++)
                for (int j = 0; j < 3; j++) {
                    const int8_t *x = c->v[u][j], *y = c->v[u][(j + 1) % 3];
                    if (!memcmp(x, b, 3) && !memcmp(y, a, 3))
                        shared = 1;
                }
            if (!shared) {
                int64_t key = 0;
                for (int i = 0; i < 3; i++)
                    key = key * 16 + (a[i] + 8);
                for (int i = 0; i < 3; i++)
                    key = key * 16 + (b[i] + 8);
                out[n++] = key;
            }
        }
    return n;
}

static int64_t rev_key(int64_t k) { return (k % 4096) * 4096 + k / 4096; }

static int cmp64(const void *a, const void *b)
{
    int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
    return x < y ? -1 : x > y;
}

/* complement: same boundary, reversed; strict: the same triangles, reversed */
static void check_complement(const fcc_case *c, const fcc_case *cc, int strict, const char *what, unsigned cfg)
{
    int64_t e[32], f[32];
    int ne = boundary_edges(c, e), nf = boundary_edges(cc, f);
    assert_int_equal(ne, nf);
    for (int i = 0; i < nf; i++)
        f[i] = rev_key(f[i]);
    qsort(e, (size_t)ne, sizeof *e, cmp64);
    qsort(f, (size_t)nf, sizeof *f, cmp64);
    if (memcmp(e, f, (size_t)ne * sizeof *e))
        fail_msg("%s cfg %u: complement has another boundary", what, cfg);
    assert_int_equal(c->n, cc->n);
    if (!strict)
        return;
    for (int t = 0; t < c->n; t++) {
        int found = 0;
        for (int u = 0; u < cc->n && !found; u++)
            for (int r = 0; r < 3 && !found; r++)
                found = !memcmp(c->v[t][0], cc->v[u][r], 3) && !memcmp(c->v[t][1], cc->v[u][(r + 2) % 3], 3) &&
                        !memcmp(c->v[t][2], cc->v[u][(r + 1) % 3], 3);
        if (!found)
            fail_msg("%s cfg %u: triangle %d not reversed in the complement", what, cfg, t);
    }
}

static int sum(const fcc_case *c, int n, int stride)
{
    int s = 0;
    for (int i = 0; i < n; i++)
        s += c[i * stride].n;
    return s;
}

static void test_generated(void **state)
{
    (void)state;
    assert_non_null(fcc_tables_get());
}

static void test_octa_and_tetra(void **state)
{
    (void)state;
    const fcc_tables *t = fcc_tables_get();
    for (unsigned cfg = 0; cfg < 64; cfg++) {
        check_entry(&t->octa[cfg], 0, cfg, "octa");
        check_entry(&t->split[cfg], 0, cfg, "split");
        check_complement(&t->octa[cfg], &t->octa[63 ^ cfg], 1, "octa", cfg);
        check_complement(&t->split[cfg], &t->split[63 ^ cfg], 1, "split", cfg);
    }
    for (int p = 0; p < 2; p++)
        for (unsigned cfg = 0; cfg < 16; cfg++) {
            check_entry(&t->tetra[p][cfg], 1 + p, cfg, "tetra");
            check_complement(&t->tetra[p][cfg], &t->tetra[p][15 ^ cfg], 1, "tetra", cfg);
        }
    assert_int_equal(sum(t->octa, 64, 1), 248);
    assert_int_equal(sum(t->split, 64, 1), 320);
    assert_int_equal(sum(t->tetra[0], 16, 1), 20);
    assert_int_equal(sum(t->tetra[1], 16, 1), 20);
    assert_int_equal(t->octa[0].n + t->octa[63].n + t->tetra[0][0].n + t->tetra[1][15].n, 0);
}

/* rd: is the segment a-b the short diagonal of rhombus {i, j} (both corners labelled l)? */
static int chord_kind(const int8_t *a, const int8_t *b, unsigned cfg)
{
    for (int i = 0; i < 6; i++)
        for (int j = i + 1; j < 6; j++) {
            if ((i ^ 1) == j)
                continue;
            int8_t m[3];
            int third = -1;
            for (int k = 0; k < 3; k++) {
                m[k] = (int8_t)(FCC_OCTA_CORNERS[i][k] + FCC_OCTA_CORNERS[j][k]);
                if (!m[k])
                    third = k;
            }
            int8_t p[3] = {m[0], m[1], m[2]}, q[3] = {m[0], m[1], m[2]};
            p[third] = -1;
            q[third] = 1;
            if ((!memcmp(a, p, 3) && !memcmp(b, q, 3)) || (!memcmp(a, q, 3) && !memcmp(b, p, 3))) {
                int li = (cfg >> i) & 1, lj = (cfg >> j) & 1;
                return li != lj ? 0 : li ? 1 : 2; /* 0 crossing, 1 object, 2 background rhombus */
            }
        }
    return 0;
}

static void count_chords(const fcc_case *c, unsigned cfg, int *obj, int *bg)
{
    *obj = *bg = 0;
    for (int t = 0; t < c->n; t++)
        for (int k = 0; k < 3; k++) {
            int kind = chord_kind(c->v[t][k], c->v[t][(k + 1) % 3], cfg);
            *obj += kind == 1;
            *bg += kind == 2;
        }
}

static void test_rd(void **state)
{
    (void)state;
    const fcc_tables *t = fcc_tables_get();
    int ne = 0;
    for (unsigned cfg = 0; cfg < 64; cfg++) {
        int e = __builtin_popcount(cfg) == 3 && ((cfg & 3) == 3 || (cfg & 12) == 12 || (cfg & 48) == 48);
        assert_int_equal(t->rd_is_e[cfg], e);
        ne += e;
        for (int ch = 0; ch < 2; ch++) {
            check_entry(&t->rd[cfg][ch], 0, cfg, "rd");
            check_complement(&t->rd[cfg][ch], &t->rd[63 ^ cfg][ch], !e, "rd", cfg);
            int o, b;
            count_chords(&t->rd[cfg][ch], cfg, &o, &b);
            /* an interior chord is counted once per triangle side: twice */
            assert_int_equal(b, 0);
            assert_int_equal(o, e ? 2 : 0);
        }
        check_entry(&t->rd_e2[cfg], 0, cfg, "rd-e2");
        check_complement(&t->rd_e2[cfg], &t->rd_e2[63 ^ cfg], !e, "rd-e2", cfg);
        int o, b;
        count_chords(&t->rd_e2[cfg], cfg, &o, &b);
        assert_int_equal(b, 0);
        assert_int_equal(o, e ? 4 : 0);
        if (e) {
            assert_int_equal(t->rd[cfg][0].n, 6);
            assert_int_equal(t->rd_e2[cfg].n, 6);
        }
    }
    assert_int_equal(ne, 12);
    assert_int_equal(sum(&t->rd[0][0], 64, 2), 248);
    assert_int_equal(sum(&t->rd[0][1], 64, 2), 248);
    assert_int_equal(sum(t->rd_e2, 64, 1), 248);
}

/* The rule is rotation-invariant: for any R it picks the candidate with the larger
 * n . (1,1,1) (lattice coordinates). */
static void test_rd_rule(void **state)
{
    (void)state;
    const fcc_tables *t = fcc_tables_get();
    lattice_xf xf;
    xf_identity(&xf);
    for (int k = 0; k < 50; k++) {
        xf_set_rotation_deg(&xf, 37.0 * k, 11.0 * k + 3, -23.0 * k);
        uint8_t ch[64];
        fcc_rd_choices(&xf, ch);
        for (int cfg = 0; cfg < 64; cfg++) {
            if (!t->rd_is_e[cfg]) {
                assert_int_equal(ch[cfg], 0);
                continue;
            }
            int d0 = t->rd_normal[cfg][0][0] + t->rd_normal[cfg][0][1] + t->rd_normal[cfg][0][2];
            int d1 = t->rd_normal[cfg][1][0] + t->rd_normal[cfg][1][1] + t->rd_normal[cfg][1][2];
            assert_int_not_equal(d0, d1);
            assert_int_equal(ch[cfg], d1 > d0);
        }
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_generated),
        cmocka_unit_test(test_octa_and_tetra),
        cmocka_unit_test(test_rd),
        cmocka_unit_test(test_rd_rule),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
