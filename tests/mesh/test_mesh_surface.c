/* The measured surface's tidying and kinds (mesh/mesh_surface.h) on hand-made and random
 * meshes, against what the header says, computed here without its code: at a vertex whose
 * measured triangles form several fans the largest fan stays (ties: the one holding the lowest
 * triangle index), every vertex ends with at most one fan, measured components of fewer than
 * min_component triangles become fill (exactly min_component stay), and
 * mesh_store_union_kinds marks a triangle fill exactly when a fill record holds it. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>
#include "grid/grid.h"
#include "mesh/delta.h"
#include "mesh/mesh.h"
#include "mesh/mesh_surface.h"

static uint64_t rs = 12345;
static uint32_t rnd(uint32_t n)
{
    rs = rs * 6364136223846793005ULL + 1442695040888963407ULL;
    return (uint32_t)((rs >> 33) % n);
}

static vkey K(int i) { return vkey_make(i, 3 * i + 1, 7 * i + 2); } /* key order = i order */

/* A canonical mesh of triangles over vertex numbers (K(i)); tri[n][3]. */
static void build(mesh *m, const int (*tri)[3], int n)
{
    tri_soup s = {0};
    for (int i = 0; i < n; i++)
        assert_int_equal(soup_push(&s, K(tri[i][0]), K(tri[i][1]), K(tri[i][2])), 0);
    assert_int_equal(mesh_from_soup(m, &s), 0);
    soup_free(&s);
}

/* Whether triangle t of m uses the key K(i). */
static int uses(const mesh *m, uint32_t t, int i)
{
    for (int c = 0; c < 3; c++)
        if (vkey_eq(m->v[m->t[t][c]], K(i)))
            return 1;
    return 0;
}

static int shares_edge(const mesh *m, uint32_t a, uint32_t b)
{
    int n = 0;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            n += m->t[a][i] == m->t[b][j];
    return n >= 2;
}

/* The number of fans of the measured triangles around vertex v: flood over pairs that share
 * an edge through v (two common vertices, v one of them). */
static int fans_at(const mesh *m, const uint8_t *k, uint32_t v)
{
    uint32_t *at = malloc((m->nt + 1) * sizeof *at), n = 0;
    int8_t *seen = calloc(m->nt + 1, 1);
    for (uint32_t t = 0; t < m->nt; t++)
        if (k[t] && (m->t[t][0] == v || m->t[t][1] == v || m->t[t][2] == v))
            at[n++] = t;
    int fans = 0;
    uint32_t *stack = malloc((n + 1) * sizeof *stack);
    for (uint32_t s = 0; s < n; s++) {
        if (seen[s])
            continue;
        fans++;
        uint32_t top = 0;
        stack[top++] = s;
        seen[s] = 1;
        while (top) {
            uint32_t a = stack[--top];
            for (uint32_t b = 0; b < n; b++)
                if (!seen[b] && shares_edge(m, at[a], at[b]))
                    seen[b] = 1, stack[top++] = b;
        }
    }
    free(at);
    free(seen);
    free(stack);
    return fans;
}

/* The smallest edge-connected component of measured triangles (UINT32_MAX if none). */
static uint32_t smallest_component(const mesh *m, const uint8_t *k)
{
    int8_t *seen = calloc(m->nt + 1, 1);
    uint32_t *stack = malloc((m->nt + 1) * sizeof *stack), best = UINT32_MAX;
    for (uint32_t s = 0; s < m->nt; s++) {
        if (!k[s] || seen[s])
            continue;
        uint32_t top = 0, size = 0;
        stack[top++] = s;
        seen[s] = 1;
        while (top) {
            uint32_t a = stack[--top];
            size++;
            for (uint32_t b = 0; b < m->nt; b++)
                if (k[b] && !seen[b] && shares_edge(m, a, b))
                    seen[b] = 1, stack[top++] = b;
        }
        best = size < best ? size : best;
    }
    free(seen);
    free(stack);
    return best;
}

/* Two fans at vertex 0 (the smallest key, so index 0): 3 triangles around 1..4, 2 around
 * 5..7. The larger stays measured. */
static void largest_fan_stays(void **unused)
{
    (void)unused;
    static const int tri[][3] = {{0, 1, 2}, {0, 2, 3}, {0, 3, 4}, {0, 5, 6}, {0, 6, 7}};
    mesh m;
    build(&m, tri, 5);
    assert_int_equal(m.nt, 5);
    uint8_t k[5];
    memset(k, 1, sizeof k);
    assert_int_equal(fans_at(&m, k, 0), 2);
    mesh_surface_stats st;
    assert_int_equal(mesh_surface_tidy(&m, k, 0, &st), 0);
    for (uint32_t t = 0; t < m.nt; t++)
        assert_int_equal(k[t], uses(&m, t, 1) || uses(&m, t, 2) || uses(&m, t, 3) || uses(&m, t, 4));
    assert_int_equal(st.fans_split, 2);
    assert_int_equal(st.components_dropped, 0);
    /* the same at a vertex that is not index 0: shift every number by 10, centre 10 */
    static const int tri2[][3] = {{0, 1, 2}, {10, 15, 16}, {10, 16, 17}, {10, 11, 12}, {10, 12, 13}, {10, 13, 14}};
    mesh m2;
    build(&m2, tri2, 6);
    uint8_t k2[6];
    memset(k2, 1, sizeof k2);
    assert_int_equal(mesh_surface_tidy(&m2, k2, 0, NULL), 0);
    for (uint32_t t = 0; t < m2.nt; t++)
        assert_int_equal(k2[t], !uses(&m2, t, 15) && !uses(&m2, t, 17));
    mesh_free(&m);
    mesh_free(&m2);
}

/* A tie (2 and 2): the fan holding the lowest triangle index stays. */
static void tie_lowest_index(void **unused)
{
    (void)unused;
    static const int tri[][3] = {{0, 5, 6}, {0, 6, 7}, {0, 1, 2}, {0, 2, 3}};
    mesh m;
    build(&m, tri, 4);
    uint8_t k[4];
    memset(k, 1, sizeof k);
    assert_int_equal(mesh_surface_tidy(&m, k, 0, NULL), 0);
    assert_int_equal(k[0], 1); /* triangle 0 is (0, 1, 2): its fan (1..3) stays */
    for (uint32_t t = 0; t < m.nt; t++)
        assert_int_equal(k[t], uses(&m, t, 1) || uses(&m, t, 3));
    mesh_free(&m);
}

/* Strips of 4 and of 3 triangles, min_component 4: the 4 stay, the 3 become fill. */
static void min_component_bound(void **unused)
{
    (void)unused;
    static const int tri[][3] = {{0, 1, 2}, {1, 2, 3}, {2, 3, 4}, {3, 4, 5}, {10, 11, 12}, {11, 12, 13}, {12, 13, 14}};
    mesh m;
    build(&m, tri, 7);
    uint8_t k[7];
    for (uint32_t mc = 0; mc <= 5; mc++) {
        memset(k, 1, sizeof k);
        mesh_surface_stats st;
        assert_int_equal(mesh_surface_tidy(&m, k, mc, &st), 0);
        for (uint32_t t = 0; t < m.nt; t++) {
            const int big = uses(&m, t, 0) || uses(&m, t, 1) || uses(&m, t, 5) || uses(&m, t, 2) || uses(&m, t, 3) ||
                            uses(&m, t, 4);
            assert_int_equal(k[t], big ? 4 >= mc : 3 >= mc);
        }
        assert_int_equal(st.components_dropped, (mc > 3) + (mc > 4));
        assert_int_equal(st.triangles_dropped, 3 * (mc > 3) + 4 * (mc > 4));
        assert_int_equal(st.fans_split, 0);
    }
    mesh_free(&m);
}

/* Random soups over few vertices (many fans, non-manifold edges): the flags only shrink, each
 * vertex ends with at most one fan, no component below min_component, the stats add up. */
static void random_properties(void **unused)
{
    (void)unused;
    for (int rep = 0; rep < 300; rep++) {
        const int nvk = 6 + (int)rnd(12), ntri = 1 + (int)rnd(40);
        int(*tri)[3] = malloc((size_t)ntri * sizeof *tri);
        for (int i = 0; i < ntri; i++)
            for (int c = 0; c < 3; c++)
                tri[i][c] = (int)rnd((uint32_t)nvk);
        mesh m;
        build(&m, (const int(*)[3])tri, ntri);
        free(tri);
        if (!m.nt) {
            mesh_free(&m);
            continue;
        }
        uint8_t *k = malloc(m.nt), *was = malloc(m.nt);
        for (uint32_t t = 0; t < m.nt; t++)
            k[t] = was[t] = rnd(5) != 0;
        const uint32_t mc = rnd(6);
        mesh_surface_stats st;
        assert_int_equal(mesh_surface_tidy(&m, k, mc, &st), 0);
        uint32_t flipped = 0;
        for (uint32_t t = 0; t < m.nt; t++) {
            assert_true(k[t] <= was[t]);
            flipped += was[t] && !k[t];
        }
        for (uint32_t v = 0; v < m.nv; v++)
            if (fans_at(&m, k, v) > 1)
                fail_msg("rep %d: vertex %u keeps %d measured fans", rep, v, fans_at(&m, k, v));
        uint32_t small = smallest_component(&m, k);
        assert_true(small == UINT32_MAX || small >= mc);
        assert_int_equal(st.fans_split + st.triangles_dropped, flipped);
        free(k);
        free(was);
        mesh_free(&m);
    }
}

/* mesh_store_union_kinds: a triangle is fill exactly when some fill record holds its keys. */
static void union_kinds_by_record(void **unused)
{
    (void)unused;
    for (int rep = 0; rep < 60; rep++) {
        mesh_store *s = mesh_store_new();
        assert_non_null(s);
        mesh parts[8];
        int isfill[8], np = 0;
        const int only_fill = rep % 4 == 0;
        for (int b = 0; b < 4; b++)
            for (int f = 0; f < 2; f++) {
                if (rnd(3) == 0 || (only_fill && !f))
                    continue;
                int tri[6][3], n = 1 + (int)rnd(6);
                for (int i = 0; i < n; i++)
                    for (int c = 0; c < 3; c++)
                        tri[i][c] = 40 * b + 20 * f + (int)rnd(8); /* disjoint keys per record */
                mesh m;
                build(&m, (const int(*)[3])tri, n);
                if (!m.nt) {
                    mesh_free(&m);
                    continue;
                }
                mesh_copy(&parts[np], &m);
                isfill[np++] = f;
                block_id id = block_id_pack(b - 2, 1 - b, b % 2 ? -3 : 2);
                assert_int_equal(mesh_store_put(s, f ? block_id_fill(id) : id, 1, &m), 1);
            }
        mesh u;
        uint8_t *k;
        assert_int_equal(mesh_store_union_kinds(s, &u, &k), 0);
        uint32_t total = 0, fills = 0;
        for (int p = 0; p < np; p++)
            total += parts[p].nt, fills += isfill[p] ? parts[p].nt : 0;
        assert_int_equal(u.nt, total);
        assert_int_equal(mesh_store_fill_triangles(s), fills);
        for (uint32_t t = 0; t < u.nt; t++) {
            int in_fill = 0;
            for (int p = 0; p < np; p++)
                for (uint32_t j = 0; isfill[p] && j < parts[p].nt; j++)
                    in_fill |= vkey_eq(parts[p].v[parts[p].t[j][0]], u.v[u.t[t][0]]) &&
                               vkey_eq(parts[p].v[parts[p].t[j][1]], u.v[u.t[t][1]]) &&
                               vkey_eq(parts[p].v[parts[p].t[j][2]], u.v[u.t[t][2]]);
            if (k[t] != !in_fill)
                fail_msg("rep %d: triangle %u marked %s", rep, t, k[t] ? "measured" : "fill");
        }
        for (int p = 0; p < np; p++)
            mesh_free(&parts[p]);
        mesh_free(&u);
        free(k);
        mesh_store_free(s);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(largest_fan_stays),   cmocka_unit_test(tie_lowest_index),
        cmocka_unit_test(min_component_bound), cmocka_unit_test(random_properties),
        cmocka_unit_test(union_kinds_by_record),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
