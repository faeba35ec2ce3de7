/* Exhaustive single flips around a block corner for `sharp` (reach 6, docs/sharp-boundary.md):
 * in random contexts of boxes, cavities and noise (dense enough for the concave-corner masks,
 * the patterns that read 4-5 points away), every point of the 12^3 region around the corner
 * (0,0,0) of eight blocks - which holds corner, edge and face positions of the block
 * boundaries - is flipped and flipped back; after each single flip the incremental mesher's
 * held mesh of every block a flip there can influence equals a fresh march of that block.
 * The test counts the flips that changed a block farther than 2 from the flipped point on
 * some axis (what a dirty reach cut to 2, in march/incremental.c or in the extractor's
 * declared reach, would leave stale) and requires some of them, so it is not vacuous.
 *
 * A context is built to need the reach 5 of S (kind 6, the chain of docs/sharp-boundary.md
 * "Dependency reach"): the boundary bit at the origin comes from pass 2's mask A, whose long arm
 * (2,0,0) is a pass-1 point only through the arm end (4,0,0); the cuberille anchored at
 * (-1,0,0), in the block below x = 0, changes when (4,0,0) flips. A dirty reach of 4 marks
 * blocks from floor((4 - 4) / 16) = 0 up and leaves that block stale; the test requires such a
 * flip (a block changed farther than 4 away).
 *
 * Kind 7 needs the reach 6 of the vertex split ("Split lattice points"): the same chain one
 * point further in +x (S(1,0,0) depends on O(5,0,0)) with holes at (-1,1,-1) and (0,1,1), so
 * that the lattice point (0,1,0) is split and the copy of it that the cuberilles anchored at
 * x = -1 emit moves with the entry of the cuberille anchored at (0,0,0), whose corner (1,0,0)
 * is that S bit. A dirty reach of 5 marks blocks from floor((5 - 5) / 16) = 0 up and leaves the
 * block below x = 0 stale; the test requires a flip that changed a block farther than 5 away,
 * and checks every block within 6 after every flip. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>
#include "tests/test_select.h"
#include "march/incremental.h"

static int sanitized(void) { const char *e = getenv("FCCMESH_SANITIZED"); return e && *e == '1'; }

static uint64_t rng_state;
static uint32_t rnd(void)
{
    rng_state = rng_state * 6364136223846793005ULL + 1442695040888963407ULL;
    return (uint32_t)(rng_state >> 33);
}
static int rnd_in(int lo, int hi) { return lo + (int)(rnd() % (uint32_t)(hi - lo + 1)); }

enum { CTX_LO = -11, CTX_HI = 11, REG_LO = -6, REG_HI = 5, TRUE_REACH = 6, CUT_REACH = 2, NEAR_REACH = 4, SPLIT_REACH = 5 };

static void set_box(grid_t *g, const int lo[3], const int hi[3], int8_t v)
{
    for (int z = lo[2]; z < hi[2]; z++)
        for (int y = lo[1]; y < hi[1]; y++)
            for (int x = lo[0]; x < hi[0]; x++)
                assert_true(grid_set(g, x, y, z, v, NULL) >= 0);
}

/* Contexts (the test uses kinds 5, 6 and 7, described above; the others were measured while choosing it and give fewer
 * flips that change a block beyond distance 2: 0 - 20 in 3456):
 * kind 0: boxes of object, then box cavities, then sparse noise; 1: a solid with many small
 * cavities; 2: dense random fill; 3: cells of 2-3 points; 4: denser random fill; 5: a solid
 * with octant voids {1,2}^3 and random notches near them, plus 1 % noise. */
static void context(grid_t *g, int kind)
{
    int nbox = rnd_in(6, 12), ncav = rnd_in(4, 10), noise = rnd_in(0, 3);
    if (kind == 1) {
        const int lo[3] = {CTX_LO, CTX_LO, CTX_LO}, hi[3] = {CTX_HI, CTX_HI, CTX_HI};
        set_box(g, lo, hi, GRID_LOGODDS_ONE);
        nbox = 0;
        ncav = rnd_in(60, 200);
    } else if (kind == 2) {
        nbox = ncav = 0;
        noise = rnd_in(55, 80);
    } else if (kind == 3) { /* cells of 2-3 points, each object or not */
        for (int z = CTX_LO; z < CTX_HI; z += 2)
            for (int y = CTX_LO; y < CTX_HI; y += 2)
                for (int x = CTX_LO; x < CTX_HI; x += 2) {
                    const int lo[3] = {x, y, z}, hi[3] = {x + rnd_in(2, 3), y + rnd_in(2, 3), z + rnd_in(2, 3)};
                    set_box(g, lo, hi, (int8_t)(rnd() % 100 < 60 ? GRID_LOGODDS_ONE : -GRID_LOGODDS_ONE));
                }
        nbox = ncav = noise = 0;
    } else if (kind == 5) { /* solid with octant voids {1,2}^3 and random notches near them */
        const int lo[3] = {CTX_LO, CTX_LO, CTX_LO}, hi[3] = {CTX_HI, CTX_HI, CTX_HI};
        set_box(g, lo, hi, GRID_LOGODDS_ONE);
        int ng = rnd_in(8, 14);
        for (int k = 0; k < ng; k++) {
            int q[3], sg[3];
            for (int a = 0; a < 3; a++) {
                q[a] = rnd_in(REG_LO, REG_HI);
                sg[a] = rnd() & 1 ? 1 : -1;
            }
            for (int i = 0; i < 8; i++)
                assert_true(grid_set(g, q[0] + sg[0] * (1 + (i & 1)), q[1] + sg[1] * (1 + (i >> 1 & 1)),
                                     q[2] + sg[2] * (1 + (i >> 2 & 1)), -GRID_LOGODDS_ONE, NULL) >= 0);
            int nn = rnd_in(1, 3);
            for (int i = 0; i < nn; i++)
                assert_true(grid_set(g, q[0] + sg[0] * rnd_in(0, 3), q[1] + sg[1] * rnd_in(0, 3), q[2] + sg[2] * rnd_in(0, 3),
                                     -GRID_LOGODDS_ONE, NULL) >= 0);
        }
        nbox = ncav = 0;
        noise = 1;
    } else if (kind == 6) { /* the long-arm chain: S(0,0,0) depends on O(4,0,0) */
        const int lo[3] = {CTX_LO, CTX_LO, CTX_LO}, hi[3] = {CTX_HI, CTX_HI, CTX_HI};
        set_box(g, lo, hi, GRID_LOGODDS_ONE);
        const int oct_lo[3] = {1, 1, 1}, oct_hi[3] = {6, 6, 6}, ledge_lo[3] = {3, 1, 0}, ledge_hi[3] = {6, 6, 1};
        set_box(g, oct_lo, oct_hi, -GRID_LOGODDS_ONE);     /* mask A's octant void {1,2}^3 and beyond */
        set_box(g, ledge_lo, ledge_hi, -GRID_LOGODDS_ONE); /* pass 1 at (2,0,0) in the xy plane reads (4,0,0) */
        static const int pts[4][3] = {
            {1, 1, 0},  /* mask B at the origin fails: (1,1,0) is not object */
            {2, 0, 2},  /* (2,0,0) is not a concave-edge point in the yz plane */
            {0, -1, 2}, /* (0,0,2) stays a 6-border point */
            {0, 1, 1},  /* the cuberille anchored at (-1,0,0) is mixed */
        };
        for (int i = 0; i < 4; i++)
            assert_true(grid_set(g, pts[i][0], pts[i][1], pts[i][2], -GRID_LOGODDS_ONE, NULL) >= 0);
        nbox = ncav = noise = 0;
    } else if (kind == 7) { /* kind 6 shifted by +1 in x, and a split lattice point at (0,1,0) */
        const int lo[3] = {CTX_LO, CTX_LO, CTX_LO}, hi[3] = {CTX_HI, CTX_HI, CTX_HI};
        set_box(g, lo, hi, GRID_LOGODDS_ONE);
        const int oct_lo[3] = {2, 1, 1}, oct_hi[3] = {7, 6, 6}, ledge_lo[3] = {4, 1, 0}, ledge_hi[3] = {7, 6, 1};
        set_box(g, oct_lo, oct_hi, -GRID_LOGODDS_ONE);
        set_box(g, ledge_lo, ledge_hi, -GRID_LOGODDS_ONE);
        static const int pts[6][3] = {{2, 1, 0}, {3, 0, 2}, {1, -1, 2}, {1, 1, 1}, /* kind 6's, shifted */
                                      {-1, 1, -1}, {0, 1, 1}};                     /* the split at (0,1,0) */
        for (int i = 0; i < 6; i++)
            assert_true(grid_set(g, pts[i][0], pts[i][1], pts[i][2], -GRID_LOGODDS_ONE, NULL) >= 0);
        nbox = ncav = noise = 0;
    } else if (kind == 4) {
        nbox = ncav = 0;
        noise = rnd_in(80, 92);
    }
    for (int k = 0; k < nbox + ncav; k++) {
        int lo[3], hi[3];
        for (int a = 0; a < 3; a++) {
            lo[a] = rnd_in(CTX_LO, CTX_HI - 3);
            hi[a] = lo[a] + (kind == 1 ? rnd_in(2, 4) : rnd_in(2, 12));
            if (hi[a] > CTX_HI)
                hi[a] = CTX_HI;
        }
        set_box(g, lo, hi, (int8_t)(k < nbox ? GRID_LOGODDS_ONE : -GRID_LOGODDS_ONE));
    }
    for (int z = CTX_LO; z < CTX_HI; z++)
        for (int y = CTX_LO; y < CTX_HI; y++)
            for (int x = CTX_LO; x < CTX_HI; x++)
                if ((int)(rnd() % 100) < noise)
                    assert_true(grid_set(g, x, y, z, (int8_t)(grid_occupied(g, x, y, z) ? -GRID_LOGODDS_ONE : GRID_LOGODDS_ONE),
                                         NULL) >= 0);
}

/* the held mesh of each block that a flip at p can change (anchors within TRUE_REACH of p;
 * all eight for the initial march) equals a fresh march */
static int block_within(block_id id, const int p[3], int r);
static void check_blocks(const grid_t *g, const extractor *ex, const mesher *m, const mesh_delta *d, int px, int py, int pz)
{
    const int p[3] = {px, py, pz};
    for (int bz = -1; bz <= 0; bz++)
        for (int by = -1; by <= 0; by++)
            for (int bx = -1; bx <= 0; bx++) {
                const block_id id = block_id_pack(bx, by, bz);
                int updated = 0; /* re-marched just now: fresh by construction */
                for (size_t i = 0; d && i < d->n; i++)
                    updated |= d->u[i].id == id;
                if (updated || !block_within(id, p, TRUE_REACH))
                    continue;
                int lo[3] = {bx * GRID_B, by * GRID_B, bz * GRID_B}, hi[3] = {lo[0] + GRID_B, lo[1] + GRID_B, lo[2] + GRID_B};
                tri_soup s = {0};
                mesh fresh, empty = {0};
                assert_int_equal(ex->march_box(g, lo, hi, &s, NULL), 0);
                assert_int_equal(mesh_from_soup(&fresh, &s), 0);
                const mesh *held = mesh_store_find(mesher_store(m), id, NULL);
                if (!mesh_equal(held ? held : &empty, &fresh))
                    fail_msg("stale block (%d,%d,%d) after a flip at (%d,%d,%d): held %u triangles, fresh %u", bx, by, bz,
                             px, py, pz, held ? held->nt : 0, fresh.nt);
                mesh_free(&fresh);
                soup_free(&s);
            }
}

/* 1 if block id holds an anchor within `r` of p on every axis */
static int block_within(block_id id, const int p[3], int r)
{
    int b[3];
    block_id_unpack(id, b);
    for (int a = 0; a < 3; a++)
        if (p[a] + r < b[a] * GRID_B || p[a] - r > b[a] * GRID_B + GRID_B - 1)
            return 0;
    return 1;
}

typedef struct flip_counts { uint64_t deep, deeper, split, flips, changed; } flip_counts;

/* Every single flip in the region around the origin of a context of the given kind (5: random,
 * 6 and 7: the two chains), each checked against a full march; counts added to *k. */
static void flips_in_context(const extractor *ex, int c, int kind, flip_counts *k)
{
    grid_t *g = grid_new(LATTICE_CUBIC, NULL);
    assert_non_null(g);
    context(g, kind);
    mesher *m = mesher_new(g, ex, 1);
    assert_non_null(m);
    mesh_delta d = {0};
    flip_list fl = {0};
    assert_int_equal(mesher_mark_all(m), 0);
    assert_int_equal(mesher_march(m, &d), 0);
    check_blocks(g, ex, m, NULL, 0, 0, 0); /* every anchor of the 8 blocks is within 16 of the origin */
    uint64_t deep_c = 0, deeper_c = 0, split_c = 0;
    for (int z = REG_LO; z <= REG_HI; z++)
        for (int y = REG_LO; y <= REG_HI; y++)
            for (int x = REG_LO; x <= REG_HI; x++) {
                /* sanitized (about 20x slower): the chains' axis and a quarter of the rest */
                if (sanitized() && !(y == 0 && z == 0) && ((x + 2 * y + 3 * z) & 3))
                    continue;
                for (int back = 0; back < 2; back++) {
                    int8_t v = (int8_t)(grid_occupied(g, x, y, z) ? -GRID_LOGODDS_ONE : GRID_LOGODDS_ONE);
                    flip_list_clear(&fl);
                    assert_int_equal(grid_set(g, x, y, z, v, &fl), 1);
                    assert_int_equal(mesher_note_flips(m, &fl), 0);
                    assert_int_equal(mesher_march(m, &d), 0);
                    const int p[3] = {x, y, z};
                    int is_deep = 0, is_deeper = 0, is_split = 0;
                    for (size_t i = 0; i < d.n; i++) {
                        assert_true(block_within(d.u[i].id, p, TRUE_REACH));
                        is_deep |= !block_within(d.u[i].id, p, CUT_REACH);
                        is_deeper |= !block_within(d.u[i].id, p, NEAR_REACH);
                        is_split |= !block_within(d.u[i].id, p, SPLIT_REACH);
                    }
                    k->changed += d.n > 0;
                    deep_c += (uint64_t)is_deep;
                    deeper_c += (uint64_t)is_deeper;
                    split_c += (uint64_t)is_split;
                    k->flips++;
                    check_blocks(g, ex, m, &d, x, y, z);
                }
            }
    printf("context %d (kind %d): %llu flips changed a block beyond distance %d of the flip, %llu beyond %d, %llu beyond %d\n",
           c, kind, (unsigned long long)deep_c, CUT_REACH, (unsigned long long)deeper_c, NEAR_REACH,
           (unsigned long long)split_c, SPLIT_REACH);
    k->deep += deep_c;
    k->deeper += deeper_c;
    k->split += split_c;
    mesh_delta_free(&d);
    flip_list_free(&fl);
    mesher_free(m);
    grid_free(g);
}

static void report(const char *what, const flip_counts *k)
{
    printf("%s: %llu single flips, %llu changed the mesh, %llu beyond distance %d, %llu beyond %d\n", what,
           (unsigned long long)k->flips, (unsigned long long)k->changed, (unsigned long long)k->deep, CUT_REACH,
           (unsigned long long)k->deeper, NEAR_REACH);
}

/* Three random contexts (not under a sanitizer: time): some flips reach past distance 2. */
static void test_sharp_random_contexts(void **unused)
{
    (void)unused;
    if (sanitized())
        skip();
    const extractor *ex = extractor_find("sharp");
    assert_non_null(ex);
    flip_counts k = {0};
    rng_state = 0x5eed13bULL;
    const int contexts = 3;
    for (int c = 0; c < contexts; c++)
        flips_in_context(ex, c, 5, &k);
    report("random contexts", &k);
    assert_true(k.changed > k.flips / 4);
    assert_true(k.deep >= (uint64_t)contexts);
}

/* The chain context: a flip changes a block beyond distance 4 (the chain needs reach 5). */
static void test_sharp_chain(void **unused)
{
    (void)unused;
    const extractor *ex = extractor_find("sharp");
    assert_non_null(ex);
    flip_counts k = {0};
    rng_state = 0x5eed13bULL;
    flips_in_context(ex, 0, 6, &k);
    report("chain", &k);
    assert_true(k.changed > k.flips / 4);
    assert_true(k.deeper >= 1);
}

/* The split context: a flip changes a block beyond distance 5 (the split needs reach 6). */
static void test_sharp_split(void **unused)
{
    (void)unused;
    const extractor *ex = extractor_find("sharp");
    assert_non_null(ex);
    flip_counts k = {0};
    rng_state = 0x5eed13bULL;
    flips_in_context(ex, 0, 7, &k);
    report("split", &k);
    assert_true(k.changed > k.flips / 4);
    assert_true(k.split >= 1);
}

/* argv[1] selects tests (tests/test_select.h): ctest runs the contexts as separate tests
 * (sharp_reach_random, _chain, _split), so that none comes near its time limit under ASan. */
int main(int argc, char **argv)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_sharp_random_contexts),
        cmocka_unit_test(test_sharp_chain),
        cmocka_unit_test(test_sharp_split),
    };
    return test_select_run(tests, sizeof tests / sizeof tests[0], argc, argv);
}
