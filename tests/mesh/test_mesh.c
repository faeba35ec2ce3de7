/* Canonical meshes: mesh_from_soup agrees with an independent, naive canonicaliser written
 * here (sort unique keys, rotate, sort triangles) on random soups, narrow and wide key ranges
 * (the radix path and the comparison fallback), with degenerate triangles; merge welds. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>
#include <pthread.h>
#include "mesh/mesh.h"
#include "mesh/mesh_topology.h"

static uint64_t st = 99;
static uint32_t rnd(void)
{
    st = st * 6364136223846793005ULL + 1442695040888963407ULL;
    return (uint32_t)(st >> 33);
}

static int cmpk(const void *a, const void *b) { return vkey_cmp(a, b); }
static int cmpt(const void *a, const void *b) { return memcmp(a, b, 0) + (((const uint32_t *)a)[0] != ((const uint32_t *)b)[0] ? (((const uint32_t *)a)[0] < ((const uint32_t *)b)[0] ? -1 : 1) : ((const uint32_t *)a)[1] != ((const uint32_t *)b)[1] ? (((const uint32_t *)a)[1] < ((const uint32_t *)b)[1] ? -1 : 1) : ((const uint32_t *)a)[2] != ((const uint32_t *)b)[2] ? (((const uint32_t *)a)[2] < ((const uint32_t *)b)[2] ? -1 : 1) : 0); }

/* the reference: O(n log n) with comparisons, no cleverness */
static void naive(const tri_soup *s, vkey **vo, uint32_t *nvo, uint32_t (**to)[3], uint32_t *nto)
{
    size_t nk = 3 * s->n;
    vkey *v = malloc((nk + 1) * sizeof *v);
    memcpy(v, s->k, nk * sizeof *v);
    qsort(v, nk, sizeof *v, cmpk);
    uint32_t nv = 0;
    for (size_t i = 0; i < nk; i++)
        if (!nv || vkey_cmp(&v[nv - 1], &v[i]))
            v[nv++] = v[i];
    uint32_t(*t)[3] = malloc((s->n + 1) * sizeof *t);
    uint32_t nt = 0;
    for (size_t i = 0; i < s->n; i++) {
        uint32_t id[3];
        for (int j = 0; j < 3; j++) {
            vkey *f = bsearch(&s->k[3 * i + j], v, nv, sizeof *v, cmpk);
            id[j] = (uint32_t)(f - v);
        }
        if (id[0] == id[1] || id[1] == id[2] || id[0] == id[2])
            continue;
        int r = id[0] < id[1] ? (id[0] < id[2] ? 0 : 2) : (id[1] < id[2] ? 1 : 2);
        for (int j = 0; j < 3; j++)
            t[nt][j] = id[(r + j) % 3];
        nt++;
    }
    qsort(t, nt, sizeof *t, cmpt);
    /* drop unused vertices */
    uint32_t *used = calloc(nv + 1, sizeof *used);
    for (uint32_t i = 0; i < nt; i++)
        for (int j = 0; j < 3; j++)
            used[t[i][j]] = 1;
    uint32_t m = 0;
    for (uint32_t i = 0; i < nv; i++)
        if (used[i]) {
            v[m] = v[i];
            used[i] = m++;
        }
    for (uint32_t i = 0; i < nt; i++)
        for (int j = 0; j < 3; j++)
            t[i][j] = used[t[i][j]];
    free(used);
    *vo = v;
    *nvo = nt ? m : 0;
    *to = t;
    *nto = nt;
}

static void check_soup(const tri_soup *s)
{
    mesh m;
    assert_int_equal(mesh_from_soup(&m, s), 0);
    vkey *v;
    uint32_t nv, nt, (*t)[3];
    naive(s, &v, &nv, &t, &nt);
    assert_int_equal(m.nv, nv);
    assert_int_equal(m.nt, nt);
    if (nv)
        assert_memory_equal(m.v, v, nv * sizeof *v);
    if (nt)
        assert_memory_equal(m.t, t, nt * sizeof *t);
    free(v);
    free(t);
    mesh_free(&m);
}

static void random_soups_step(int32_t spread, int32_t offset, int32_t step)
{
    for (int rep = 0; rep < 40; rep++) {
        tri_soup s = {0};
        int n = 1 + (int)(rnd() % 3000);
        vkey pool[64];
        for (int i = 0; i < 64; i++)
            pool[i] = vkey_make(step * (offset + (int32_t)(rnd() % (uint32_t)spread) - spread / 2),
                                step * (-offset + (int32_t)(rnd() % (uint32_t)spread)),
                                step * ((int32_t)(rnd() % (uint32_t)spread) - spread / 3) + 7 * step);
        for (int i = 0; i < n; i++) /* a small pool: many shared and some repeated keys */
            soup_push(&s, pool[rnd() % 64], pool[rnd() % 64], pool[rnd() % 64]);
        check_soup(&s);
        soup_free(&s);
    }
}

static void random_soups(int32_t spread, int32_t offset) { random_soups_step(spread, offset, 1); }

static void test_narrow(void **x) { (void)x; random_soups(50, 0); }
static void test_block_sized(void **x) { (void)x; random_soups(18 * VKEY_DEN, -7 * 16 * VKEY_DEN); }
/* keys on a coarse sub-lattice (fcc: multiples of 420) take the divided-key path */
static void test_common_step(void **x)
{
    (void)x;
    random_soups_step(40, -3 * 16, 420);
    random_soups_step(12, 5, 280);
}
static void test_wide_fallback(void **x) { (void)x; random_soups(INT32_MAX / 2, INT32_MAX / 4); }

static void test_merge_welds(void **x)
{
    (void)x;
    /* an octahedron split into two soups (upper and lower halves) welds into one closed mesh */
    vkey P[6] = {vkey_make(840, 0, 0), vkey_make(-840, 0, 0), vkey_make(0, 840, 0),
                 vkey_make(0, -840, 0), vkey_make(0, 0, 840), vkey_make(0, 0, -840)};
    int F[8][3] = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4}, {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
    tri_soup a = {0}, b = {0};
    for (int i = 0; i < 8; i++)
        soup_push(i < 4 ? &a : &b, P[F[i][0]], P[F[i][1]], P[F[i][2]]);
    mesh ma, mb, u;
    mesh_from_soup(&ma, &a);
    mesh_from_soup(&mb, &b);
    const mesh *parts[2] = {&ma, &mb};
    assert_int_equal(mesh_merge(&u, parts, 2), 0);
    mesh_topology t;
    mesh_topology_compute(&u, &t);
    assert_int_equal(u.nv, 6);
    assert_int_equal(u.nt, 8);
    assert_true(t.manifold);
    assert_true(t.oriented);
    assert_int_equal(t.euler, 2);
    /* flipping one triangle breaks orientation and is seen */
    tri_soup c = {0};
    for (int i = 0; i < 8; i++)
        soup_push(&c, P[F[i][0]], P[F[i][i == 3 ? 2 : 1]], P[F[i][i == 3 ? 1 : 2]]);
    mesh mc;
    mesh_from_soup(&mc, &c);
    mesh_topology_compute(&mc, &t);
    assert_false(t.oriented);
    /* removing one triangle leaves 3 boundary edges */
    c.n = 7;
    mesh md;
    mesh_from_soup(&md, &c);
    mesh_topology_compute(&md, &t);
    assert_int_equal(t.boundary_edges, 3);
    assert_false(t.manifold);
    mesh_free(&ma);
    mesh_free(&mb);
    mesh_free(&u);
    mesh_free(&mc);
    mesh_free(&md);
    soup_free(&a);
    soup_free(&b);
    soup_free(&c);
}

/* ---- mesh_topology on hand-made meshes: the manifold checker must see a pinched vertex ---- */
static void tetra_at(tri_soup *s, int ox, int oy, int oz, int sc)
{
    /* an outward tetrahedron with vertices o, o+sc*ex, o+sc*ey, o+sc*ez */
    vkey o = vkey_make(ox, oy, oz), a = vkey_make(ox + sc, oy, oz), b = vkey_make(ox, oy + sc, oz),
         c = vkey_make(ox, oy, oz + sc);
    if (sc < 0) { /* a reflection: keep the normals outward */
        vkey t = a;
        a = b;
        b = t;
    }
    assert_int_equal(soup_push(s, o, b, a), 0);
    assert_int_equal(soup_push(s, o, a, c), 0);
    assert_int_equal(soup_push(s, o, c, b), 0);
    assert_int_equal(soup_push(s, a, b, c), 0);
}

static void topo_of(const tri_soup *s, mesh_topology *t)
{
    mesh m;
    assert_int_equal(mesh_from_soup(&m, s), 0);
    assert_int_equal(mesh_topology_compute(&m, t), 0);
    mesh_free(&m);
}

/* A tetrahedron's canonical mesh, 4 vertices and 4 triangles, offset by o key units. */
static void small_mesh(mesh *m, int32_t o)
{
    tri_soup s = {0};
    tetra_at(&s, o, 0, 0, 1);
    assert_int_equal(mesh_from_soup(m, &s), 0);
    soup_free(&s);
    assert_int_equal(m->nt, 4);
}

/* Sharing: every holder reads the arrays until it is freed, whatever the order; the last
 * frees them (ASan: a use after free or a leak fails this); an empty mesh shares nothing;
 * a mesh copied from a shared one is its own. */
static void test_share_holders(void **unused)
{
    (void)unused;
    mesh ref, a, b, c, d;
    small_mesh(&ref, 0);
    for (int order = 0; order < 6; order++) {
        small_mesh(&a, 0);
        assert_int_equal(mesh_share(&b, &a), 0);
        assert_int_equal(mesh_share(&c, &b), 0); /* from a holder that is itself shared */
        assert_ptr_equal(a.v, b.v);
        assert_ptr_equal(b.t, c.t);
        assert_non_null(a.share);
        mesh *h[3] = {&a, &b, &c};
        const int perm[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
        for (int k = 0; k < 3; k++) {
            for (int j = k; j < 3; j++) /* every holder still alive reads the same mesh */
                assert_true(mesh_equal(h[perm[order][j]], &ref));
            mesh_free(h[perm[order][k]]);
            assert_null(h[perm[order][k]]->v);
        }
    }
    /* a copy of a shared mesh owns its arrays: freeing it leaves the holders alone */
    small_mesh(&a, 0);
    assert_int_equal(mesh_share(&b, &a), 0);
    assert_int_equal(mesh_copy(&d, &b), 0);
    assert_null(d.share);
    assert_ptr_not_equal(d.v, a.v);
    mesh_free(&d);
    mesh_free(&a);
    assert_true(mesh_equal(&b, &ref));
    mesh_free(&b);
    /* canonicalising one holder leaves the other's arrays alone */
    small_mesh(&a, 0);
    assert_int_equal(mesh_share(&b, &a), 0);
    assert_int_equal(mesh_canonicalize(&a), 0);
    assert_null(a.share);
    assert_true(mesh_equal(&a, &ref));
    mesh_free(&a);
    assert_true(mesh_equal(&b, &ref));
    assert_int_equal(mesh_share(&b, &b), -1); /* itself: refused, unchanged */
    assert_true(mesh_equal(&b, &ref));
    mesh_free(&b);
    mesh empty = {0};
    assert_int_equal(mesh_share(&a, &empty), 0);
    assert_null(a.v);
    assert_null(empty.share);
    mesh_free(&a);
    mesh_free(&ref);
}

#define SHARE_ROUNDS 2000
static mesh share_m[SHARE_ROUNDS][2];
static volatile uint64_t share_sum[2];
static void *free_one_side(void *p)
{
    const int side = (int)(intptr_t)p;
    for (int i = 0; i < SHARE_ROUNDS; i++) {
        uint64_t sum = 0; /* read before freeing: the other side may free at the same time */
        for (uint32_t k = 0; k < share_m[i][side].nv; k++)
            sum += (uint64_t)(uint32_t)share_m[i][side].v[k].x;
        share_sum[side] += sum;
        mesh_free(&share_m[i][side]);
    }
    return NULL;
}

/* Two threads dropping the two holders of each mesh at once (as the worker and the network
 * thread do): each mesh freed exactly once (ASan: no double free, no leak). */
static void test_share_threads(void **unused)
{
    (void)unused;
    for (int i = 0; i < SHARE_ROUNDS; i++) {
        small_mesh(&share_m[i][0], i);
        assert_int_equal(mesh_share(&share_m[i][1], &share_m[i][0]), 0);
    }
    pthread_t t;
    assert_int_equal(pthread_create(&t, NULL, free_one_side, (void *)(intptr_t)1), 0);
    free_one_side((void *)(intptr_t)0);
    assert_int_equal(pthread_join(t, NULL), 0);
    assert_true(share_sum[0] == share_sum[1]); /* both sides read the same keys */
    for (int i = 0; i < SHARE_ROUNDS; i++)
        assert_null(share_m[i][0].v);
}

static void test_topology_pinches(void **unused)
{
    (void)unused;
    mesh_topology t;
    /* one tetrahedron: a closed manifold sphere */
    tri_soup s = {0};
    tetra_at(&s, 0, 0, 0, 4);
    topo_of(&s, &t);
    assert_true(t.manifold && t.oriented);
    assert_int_equal(t.euler, 2);
    assert_int_equal(t.nonmanifold_vertices, 0);
    soup_free(&s);
    /* two cones (tetrahedra) touching at one point: every edge in two triangles, but the
     * shared vertex's link is two cycles */
    tri_soup c = {0};
    tetra_at(&c, 0, 0, 0, 4);
    tetra_at(&c, 0, 0, 0, -4);
    topo_of(&c, &t);
    assert_int_equal(t.boundary_edges, 0);
    assert_int_equal(t.nonmanifold_edges, 0);
    assert_int_equal(t.nonmanifold_vertices, 1);
    assert_false(t.manifold);
    assert_int_equal(t.components, 1);
    assert_int_equal(t.euler, 3);
    soup_free(&c);
    /* a bowtie: two triangles sharing only a vertex; no link is a cycle (the four open
     * corners' links are paths, the pinch's two paths) */
    tri_soup b = {0};
    assert_int_equal(soup_push(&b, vkey_make(0, 0, 0), vkey_make(4, 0, 0), vkey_make(4, 4, 0)), 0);
    assert_int_equal(soup_push(&b, vkey_make(0, 0, 0), vkey_make(-4, 0, 0), vkey_make(-4, -4, 0)), 0);
    topo_of(&b, &t);
    assert_int_equal(t.nonmanifold_vertices, 5);
    assert_int_equal(t.boundary_edges, 6);
    assert_false(t.manifold);
    soup_free(&b);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_topology_pinches),
        cmocka_unit_test(test_share_holders),
        cmocka_unit_test(test_share_threads),
        cmocka_unit_test(test_narrow),
        cmocka_unit_test(test_block_sized),
        cmocka_unit_test(test_common_step),
        cmocka_unit_test(test_wide_fallback),
        cmocka_unit_test(test_merge_welds),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
