/* The diff coding (docs/protocol.md §5.3, diff): a block's mesh as edits of a base revision.
 * Round trips over bases the test edits itself (triangles dropped, vertices moved, new ones
 * added: the expected mesh comes from mesh_from_soup, not from the codec), the encoding unique
 * given its base (re-encoding the decoded mesh gives the same bytes), the copied share of an
 * edit counted independently, every rule of the script checked on hand-written contents, the
 * base checks (none held, another revision, not older), and a DELTA of diffs decoded through a
 * base source, including the receiver-not-at-base path. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <stdlib.h>
#include <string.h>
#include <zstd.h>
#include "proto/proto.h"
#include "base/le.h"
#include "tests/proto/proto_samples.h"

static uint64_t rng_state = 0x2545F4914F6CDD1Dull;
static uint32_t rnd(void)
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return (uint32_t)(rng_state >> 11);
}

/* base edited: each triangle dropped with probability drop/100, each vertex moved one 1/den
 * step on a random axis with probability move/100, and `add` triangles on new vertices next to
 * random old ones; canonical by mesh_from_soup. */
static void edit(const mesh *base, int den, int drop, int move, int add, mesh *out)
{
    const int32_t q = VKEY_DEN / den;
    vkey *k = malloc(base->nv * sizeof *k);
    assert_non_null(k);
    for (uint32_t i = 0; i < base->nv; i++) {
        k[i] = base->v[i];
        if ((int)(rnd() % 100) < move) {
            int32_t *c = (rnd() % 3 == 0) ? &k[i].x : (rnd() % 2) ? &k[i].y : &k[i].z;
            *c += (rnd() & 1) ? q : -q;
        }
    }
    tri_soup s = {0};
    for (uint32_t i = 0; i < base->nt; i++)
        if ((int)(rnd() % 100) >= drop)
            assert_int_equal(soup_push(&s, k[base->t[i][0]], k[base->t[i][1]], k[base->t[i][2]]), 0);
    for (int i = 0; i < add; i++) {
        vkey a = base->v[rnd() % base->nv], b = a, c = a;
        b.x += q * (int32_t)(1 + rnd() % 3);
        c.y += q * (int32_t)(1 + rnd() % 3);
        c.z += q;
        assert_int_equal(soup_push(&s, a, b, c), 0);
    }
    assert_int_equal(mesh_from_soup(out, &s), 0);
    soup_free(&s);
    free(k);
}

/* Keys both meshes have (the vertices a diff copies), by a merge of their sorted lists. */
static uint32_t common_keys(const mesh *a, const mesh *b)
{
    uint32_t n = 0;
    for (uint32_t i = 0, j = 0; i < a->nv && j < b->nv;) {
        int c = vkey_cmp(&a->v[i], &b->v[j]);
        n += !c;
        i += c <= 0;
        j += c >= 0;
    }
    return n;
}

static int decode_on(const proto_buf *b, const mesh *base, uint64_t base_rev, mesh *m)
{
    block_id id;
    uint64_t rev;
    size_t used;
    int r = proto_block_decode_on(b->p, b->n, base, base_rev, &id, &rev, m, &used);
    if (!r)
        assert_int_equal(used, b->n);
    return r;
}

/* Edited sample blocks round-trip through diff records against their bases; a diff is smaller
 * than the whole mesh when most of it is kept, and the same bytes come back on re-encoding. */
static void test_roundtrip_edits(void **st)
{
    (void)st;
    static const int edits[][3] = {{0, 0, 0}, {10, 0, 0}, {0, 10, 0}, {5, 5, 3}, {30, 20, 10}, {100, 0, 4}, {0, 100, 0}};
    uint64_t kept_small = 0, whole = 0, diffs = 0;
    for (int sp = 0; sp < SAMPLE_SPEC_COUNT; sp++) {
        mesh_delta d = {0};
        assert_int_equal(sample_blocks(&SAMPLE_SPECS[sp], 5, &d), 0);
        for (size_t i = 0; i < d.n; i++)
            for (size_t e = 0; e < sizeof edits / sizeof edits[0]; e++) {
                const mesh *base = &d.u[i].m;
                mesh m;
                edit(base, SAMPLE_SPECS[sp].den, edits[e][0], edits[e][1], edits[e][2], &m);
                if (!m.nt) {
                    mesh_free(&m);
                    continue;
                }
                proto_buf b = {0}, b2 = {0}, full = {0};
                assert_int_equal(proto_block_encode_diff(&b, d.u[i].id, 9, &m, 5, base), 0);
                assert_int_equal(b.p[38], PROTO_CODING_DIFF);
                uint64_t want;
                assert_int_equal(proto_block_base(b.p, b.n, &want), 0);
                /* a base is named exactly when at least a quarter of the vertices are kept */
                uint32_t kept = common_keys(base, &m);
                assert_int_equal(want != 0, (uint64_t)kept * 4 >= m.nv);
                if (want)
                    assert_int_equal(want, 5);
                mesh out;
                assert_int_equal(decode_on(&b, want ? base : NULL, want, &out), 0);
                assert_true(mesh_equal(&out, &m));
                assert_int_equal(proto_block_encode_diff(&b2, d.u[i].id, 9, &out, 5, base), 0);
                assert_int_equal(b2.n, b.n);
                assert_memory_equal(b2.p, b.p, b.n);
                assert_int_equal(proto_block_encode(&full, d.u[i].id, 9, &m, PROTO_CODING_DIFF), 0);
                if (want && e == 0) /* unchanged: two runs, a few bytes */
                    assert_true(b.n <= PROTO_BLOCK_HEADER_SIZE + 8 + 32);
                if (want && edits[e][0] < 100) { /* (all replaced: about the same size) */
                    diffs++;
                    kept_small += b.n < full.n;
                }
                whole++;
                mesh_free(&out);
                mesh_free(&m);
                proto_buf_free(&b);
                proto_buf_free(&b2);
                proto_buf_free(&full);
            }
        mesh_delta_free(&d);
    }
    assert_true(diffs > 0 && diffs < whole);  /* both kinds were made */
    assert_true(kept_small * 10 >= diffs * 9); /* and one that keeps triangles is nearly always smaller */
}

/* Without the base it names, or with another revision of it, a diff is E_STATE; a base not
 * older than the record is E_VALUE; a self-contained one decodes anywhere. */
static void test_base_checks(void **st)
{
    (void)st;
    mesh_delta d = {0};
    assert_int_equal(sample_blocks(&SAMPLE_SPECS[1], 5, &d), 0);
    const mesh *base = &d.u[0].m;
    mesh m;
    edit(base, SAMPLE_SPECS[1].den, 5, 5, 2, &m);
    proto_buf b = {0}, e = {0};
    assert_int_equal(proto_block_encode_diff(&b, d.u[0].id, 9, &m, 5, base), 0);
    uint64_t want;
    assert_int_equal(proto_block_base(b.p, b.n, &want), 0);
    assert_int_equal(want, 5);
    mesh out;
    assert_int_equal(decode_on(&b, NULL, 0, &out), -PROTO_E_STATE);
    assert_int_equal(decode_on(&b, base, 4, &out), -PROTO_E_STATE);
    block_id id;
    uint64_t rev;
    size_t used;
    assert_int_equal(proto_block_decode(b.p, b.n, &id, &rev, &out, &used), -PROTO_E_STATE);
    /* the base is the right revision but another mesh: the result is not the mesh */
    mesh other;
    edit(base, SAMPLE_SPECS[1].den, 50, 0, 0, &other);
    int r = decode_on(&b, &other, 5, &out);
    if (r == 0) {
        assert_false(mesh_equal(&out, &m));
        mesh_free(&out);
    }
    /* base revision not older than the record */
    assert_int_equal(proto_block_encode_diff(&e, d.u[0].id, 5, &m, 5, base), -PROTO_E_VALUE);
    le_put64(b.p + 8, 5); /* revision 5 over base 5 */
    assert_int_equal(decode_on(&b, base, 5, &out), -PROTO_E_VALUE);
    /* self-contained: no base needed; a base offered is not used */
    proto_buf_free(&b);
    b = (proto_buf){0};
    assert_int_equal(proto_block_encode(&b, d.u[0].id, 9, &m, PROTO_CODING_DIFF), 0);
    assert_int_equal(proto_block_base(b.p, b.n, &want), 0);
    assert_int_equal(want, 0);
    assert_int_equal(decode_on(&b, NULL, 0, &out), 0);
    assert_true(mesh_equal(&out, &m));
    mesh_free(&out);
    assert_int_equal(decode_on(&b, base, 5, &out), 0);
    assert_true(mesh_equal(&out, &m));
    mesh_free(&out);
    mesh_free(&other);
    mesh_free(&m);
    proto_buf_free(&b);
    proto_buf_free(&e);
    mesh_delta_free(&d);
}

/* ---- hand-written scripts ---- */

static uint8_t *put_v(uint8_t *p, uint32_t v)
{
    while (v >= 128) {
        *p++ = (uint8_t)(v | 128);
        v >>= 7;
    }
    *p++ = (uint8_t)v;
    return p;
}

/* A diff record of `result` over base revision 5 whose content is the n numbers given; its
 * layout: origin o (the added vertices' floor), den hand_den, both widths 1. */
static uint16_t hand_den = 1; /* the layout's den for the next hand_record */

static void hand_record(const mesh *result, const int32_t o[3], const uint32_t *nums, size_t n, proto_buf *out)
{
    proto_buf ref = {0};
    assert_int_equal(proto_block_encode(&ref, 77, 9, result, PROTO_CODING_DIFF), 0);
    uint8_t content[512], *p = content;
    for (size_t i = 0; i < n; i++)
        p = put_v(p, nums[i]);
    size_t cl = (size_t)(p - content), zb = ZSTD_compressBound(cl);
    memset(out, 0, sizeof *out);
    assert_int_equal(proto_buf_reserve(out, PROTO_BLOCK_HEADER_SIZE + 8 + zb), 0);
    memcpy(out->p, ref.p, PROTO_BLOCK_HEADER_SIZE);
    for (int a = 0; a < 3; a++)
        le_put32(out->p + 24 + 4 * a, (uint32_t)o[a]);
    le_put16(out->p + 36, hand_den);
    out->p[39] = 0x11;
    le_put64(out->p + PROTO_BLOCK_HEADER_SIZE, 5);
    size_t z = ZSTD_compress(out->p + PROTO_BLOCK_HEADER_SIZE + 8, zb, content, cl, 1);
    assert_false(ZSTD_isError(z));
    le_put32(out->p + 40, (uint32_t)(8 + z));
    out->n = PROTO_BLOCK_HEADER_SIZE + 8 + z;
    proto_buf_free(&ref);
}

/* zigzag of a step */
static uint32_t zz(int32_t d) { return d >= 0 ? (uint32_t)d * 2 : (uint32_t)(-d) * 2 - 1; }

/* Base: vertices 0..4 at x = 0..4 (y = z = 0, den 1), triangles (0,1,2), (1,2,3)... made
 * canonical; the hand scripts edit it. */
static void hand_base(mesh *m)
{
    static vkey v[6];
    static uint32_t t[4][3] = {{0, 1, 2}, {0, 2, 3}, {1, 3, 4}, {2, 4, 5}};
    for (int i = 0; i < 6; i++)
        v[i] = vkey_make(VKEY_DEN * i, VKEY_DEN * (i % 2), VKEY_DEN * (i / 3));
    mesh tmp = {.v = v, .nv = 6, .t = t, .nt = 4};
    assert_int_equal(mesh_copy(m, &tmp), 0);
}

static void test_hand_scripts(void **st)
{
    (void)st;
    mesh base, res;
    hand_base(&base);
    /* the result: base without its last vertex and last triangle, plus a new vertex 6 at
     * (6, 0, 0) with triangle (1, 3, 5) -- renumbered: base 0..4 kept, 5 dropped */
    tri_soup s = {0};
    for (uint32_t i = 0; i < 3; i++)
        assert_int_equal(soup_push(&s, base.v[base.t[i][0]], base.v[base.t[i][1]], base.v[base.t[i][2]]), 0);
    vkey nk = vkey_make(VKEY_DEN * 6, 0, 0);
    assert_int_equal(soup_push(&s, base.v[1], base.v[3], nk), 0);
    assert_int_equal(mesh_from_soup(&res, &s), 0);
    soup_free(&s);
    assert_int_equal(res.nv, 6);
    assert_int_equal(res.nt, 4);
    /* the encoder's own script decodes; then the hand-written variants. Header origin is
     * (0,0,0) and den 1, so the new vertex's local coordinates are (6, 0, 0). */
    proto_buf b = {0};
    assert_int_equal(proto_block_encode_diff(&b, 77, 9, &res, 5, &base), 0);
    mesh out;
    assert_int_equal(decode_on(&b, &base, 5, &out), 0);
    assert_true(mesh_equal(&out, &res));
    mesh_free(&out);
    proto_buf_free(&b);
    /* the result's triangles, renumbered: base (0,1,2) (0,2,3) (1,3,4) kept; (1,3,5) added
     * after them; base (2,4,5) skipped (its vertex 5 is gone). The one added vertex is the
     * layout's origin (6, 0, 0): local coordinates (0, 0, 0). */
    const int32_t at6[3] = {6, 0, 0}, at0[3] = {0, 0, 0}, at4[3] = {4, 0, 0};
    const uint32_t good[] = {1, 5, 1, 1, zz(0), zz(0), zz(0), /* vertices: copy 5, skip 1, add (6,0,0) */
                             1, 3, 1, 1, 0, 2, 4};            /* triangles: copy 3, skip 1, add (1,3,5) */
    hand_record(&res, at6, good, sizeof good / sizeof good[0], &b);
    assert_int_equal(decode_on(&b, &base, 5, &out), 0);
    assert_true(mesh_equal(&out, &res));
    mesh_free(&out);
    proto_buf_free(&b);
    /* and it is the encoder's own record */
    proto_buf enc = {0};
    hand_record(&res, at6, good, sizeof good / sizeof good[0], &b);
    assert_int_equal(proto_block_encode_diff(&enc, 77, 9, &res, 5, &base), 0);
    assert_int_equal(enc.n, b.n);
    assert_memory_equal(enc.p, b.p, b.n);
    proto_buf_free(&enc);
    proto_buf_free(&b);
    struct bad { const char *what; const int32_t *o; uint32_t n[32]; size_t k; int err; } bads[] = {
        {"no vertex runs", at6, {0}, 1, -PROTO_E_CODEC},
        {"a later run copies nothing", at6, {2, 5, 0, 0, 0, 1, 1, 0, 0, 0, 1, 3, 1, 1, 0, 2, 4}, 17, -PROTO_E_CANON},
        {"a run before the last changes nothing", at6, {2, 3, 0, 0, 2, 1, 1, 0, 0, 0, 1, 3, 1, 1, 0, 2, 4}, 17,
         -PROTO_E_CANON},
        {"runs do not use up the base", at6, {1, 5, 0, 1, 0, 0, 0, 1, 3, 1, 1, 0, 2, 4}, 14, -PROTO_E_CANON},
        {"copies past the base", at0, {1, 7, 0, 0, 1, 3, 1, 1, 0, 2, 4}, 11, -PROTO_E_CANON},
        /* the result is the good one's, by a script that is not the shortest */
        {"a dropped vertex added again", at4, {1, 4, 2, 2, zz(0), zz(0), zz(1), zz(2), zz(0), zz(-1),
                                               1, 2, 2, 2, 1, 2, 3, 0, 2, 4}, 20, -PROTO_E_CANON},
        {"a dropped triangle added again", at6, {1, 5, 1, 1, 0, 0, 0, 1, 2, 2, 2, 1, 2, 3, 0, 2, 4}, 17, -PROTO_E_CANON},
        {"a copied triangle on a skipped vertex", at6, {1, 5, 1, 1, 0, 0, 0, 1, 4, 0, 0}, 11, -PROTO_E_CANON},
        {"an added triangle out of range", at6, {1, 5, 1, 1, 0, 0, 0, 1, 3, 1, 1, 0, 2, 9}, 14, -PROTO_E_INDEX},
        {"an added triangle repeating an index", at6, {1, 5, 1, 1, 0, 0, 0, 1, 3, 1, 1, 0, 2, 2}, 14, -PROTO_E_INDEX},
        {"content left over", at6, {1, 5, 1, 1, 0, 0, 0, 1, 3, 1, 1, 0, 2, 4, 0}, 15, -PROTO_E_CODEC},
        {"content cut short", at6, {1, 5, 1, 1, 0, 0, 0, 1, 3, 1, 1, 0, 2}, 13, -PROTO_E_CODEC},
        {"an added vertex below the origin", at6, {1, 5, 1, 1, zz(-1), 0, 0, 1, 3, 1, 1, 0, 2, 4}, 14, -PROTO_E_VALUE},
        {"the origin below the added vertices' floor", at0, {1, 5, 1, 1, zz(6), 0, 0, 1, 3, 1, 1, 0, 2, 4}, 14,
         -PROTO_E_CANON},
        {"the added vertex one further: another mesh", at6, {1, 5, 1, 1, zz(1), 0, 0, 1, 3, 1, 1, 0, 2, 4}, 14,
         -PROTO_E_CANON},
        /* each of these is caught by one check only */
        {"copies after an added vertex that is larger", (const int32_t[3]){9, 0, 0},
         {2, 2, 0, 1, 0, 0, 0, 3, 1, 0, 2, 0, 0, 1, 0, 1, 2, 3, 1, 0}, 20, -PROTO_E_CANON},
        {"copied triangles before an added one that is larger", at6,
         {1, 5, 1, 1, 0, 0, 0, 2, 0, 0, 1, 1, 2, 4, 3, 1, 0}, 17, -PROTO_E_CANON},
        {"a copied vertex no triangle uses", at0, {1, 6, 0, 0, 1, 3, 1, 1, 1, 1, 2}, 11, -PROTO_E_CANON},
        {"an added vertex 106 units away: more than a raw record holds", (const int32_t[3]){106, 0, 0},
         {1, 5, 1, 1, 0, 0, 0, 1, 3, 1, 1, 0, 2, 4}, 14, -PROTO_E_VALUE},
        /* (at den 840: key 6 * 840 + 299, local 299, so 2-byte coordinates are needed) */
        {"an added vertex that needs 2-byte coordinates", at6, {1, 5, 1, 1, zz(299), 0, 0, 1, 3, 1, 1, 0, 2, 4}, 14,
         -PROTO_E_CANON},
    };
    for (size_t i = 0; i < sizeof bads / sizeof bads[0]; i++) {
        hand_den = strstr(bads[i].what, "2-byte") ? 840 : 1;
        hand_record(&res, bads[i].o, bads[i].n, bads[i].k, &b);
        int r = decode_on(&b, &base, 5, &out);
        if (r != bads[i].err)
            print_error("%s: got %d, want %d\n", bads[i].what, r, bads[i].err);
        assert_int_equal(r, bads[i].err);
        proto_buf_free(&b);
    }
    hand_den = 1;
    /* nothing added: the base without its last triangle (and so its vertex 5); the layout must
     * then be origin 0, den 1, cw 1 */
    mesh res2;
    tri_soup s2 = {0};
    for (uint32_t i = 0; i < 3; i++)
        assert_int_equal(soup_push(&s2, base.v[base.t[i][0]], base.v[base.t[i][1]], base.v[base.t[i][2]]), 0);
    assert_int_equal(mesh_from_soup(&res2, &s2), 0);
    soup_free(&s2);
    const uint32_t none_added[] = {1, 5, 1, 0, 1, 3, 1, 0};
    hand_record(&res2, at0, none_added, 8, &b);
    assert_int_equal(decode_on(&b, &base, 5, &out), 0);
    assert_true(mesh_equal(&out, &res2));
    mesh_free(&out);
    proto_buf enc2 = {0};
    assert_int_equal(proto_block_encode_diff(&enc2, 77, 9, &res2, 5, &base), 0);
    assert_int_equal(enc2.n, b.n);
    assert_memory_equal(enc2.p, b.p, b.n);
    proto_buf_free(&enc2);
    proto_buf_free(&b);
    hand_record(&res2, at6, none_added, 8, &b);
    assert_int_equal(decode_on(&b, &base, 5, &out), -PROTO_E_CANON);
    proto_buf_free(&b);
    mesh_free(&res2);
    mesh_free(&base);
    mesh_free(&res);
}

/* A mesh of hand_base's vertices (the first nv) and the given triangles, copied. */
static void hand_mesh(uint32_t nv, const uint32_t (*t)[3], uint32_t nt, mesh *out)
{
    mesh b;
    hand_base(&b);
    mesh tmp = {.v = b.v, .nv = nv, .t = (uint32_t(*)[3])t, .nt = nt};
    assert_int_equal(mesh_copy(out, &tmp), 0);
    mesh_free(&b);
}

/* Only the shortest script is accepted, also where triangles repeat (a canonical mesh may hold
 * one twice) and where a base is named for little kept. */
static void test_hand_uniqueness(void **st)
{
    (void)st;
    static const uint32_t t4[4][3] = {{0, 1, 2}, {0, 2, 3}, {1, 3, 4}, {2, 4, 5}};
    static const uint32_t t5[5][3] = {{0, 1, 2}, {0, 2, 3}, {1, 3, 4}, {2, 4, 5}, {2, 4, 5}};
    const int32_t at0[3] = {0, 0, 0}, at6[3] = {6, 0, 0};
    mesh b4, b5, out;
    hand_mesh(6, t4, 4, &b4);
    hand_mesh(6, t5, 5, &b5);
    proto_buf b = {0}, enc = {0};
    /* base T once, result T twice: copy it, then add it; adding it first and copying it after
     * is the same mesh by a longer script */
    assert_int_equal(proto_block_encode_diff(&enc, 77, 9, &b5, 5, &b4), 0);
    const uint32_t once_twice[] = {1, 6, 0, 0, 1, 4, 0, 1, 0, 2, 3};
    hand_record(&b5, at0, once_twice, sizeof once_twice / sizeof once_twice[0], &b);
    assert_int_equal(decode_on(&b, &b4, 5, &out), 0);
    assert_true(mesh_equal(&out, &b5));
    mesh_free(&out);
    assert_int_equal(enc.n, b.n);
    assert_memory_equal(enc.p, b.p, b.n);
    proto_buf_free(&b);
    proto_buf_free(&enc);
    const uint32_t add_then_copy[] = {1, 6, 0, 0, 2, 3, 0, 1, 1, 2, 3, 1, 0, 0};
    hand_record(&b5, at0, add_then_copy, sizeof add_then_copy / sizeof add_then_copy[0], &b);
    assert_int_equal(decode_on(&b, &b4, 5, &out), -PROTO_E_CANON);
    proto_buf_free(&b);
    /* base T twice, result T once: copy the first, skip the second; skipping the first and
     * copying the second is longer */
    assert_int_equal(proto_block_encode_diff(&enc, 77, 9, &b4, 5, &b5), 0);
    const uint32_t twice_once[] = {1, 6, 0, 0, 1, 4, 1, 0};
    hand_record(&b4, at0, twice_once, sizeof twice_once / sizeof twice_once[0], &b);
    assert_int_equal(decode_on(&b, &b5, 5, &out), 0);
    assert_true(mesh_equal(&out, &b4));
    mesh_free(&out);
    assert_int_equal(enc.n, b.n);
    assert_memory_equal(enc.p, b.p, b.n);
    proto_buf_free(&b);
    proto_buf_free(&enc);
    const uint32_t skip_then_copy[] = {1, 6, 0, 0, 2, 3, 1, 0, 1, 0, 0};
    hand_record(&b4, at0, skip_then_copy, sizeof skip_then_copy / sizeof skip_then_copy[0], &b);
    assert_int_equal(decode_on(&b, &b5, 5, &out), -PROTO_E_CANON);
    proto_buf_free(&b);
    /* one vertex of five kept: the encoder names no base, and a record that does is refused */
    vkey kv[5] = {b4.v[0], vkey_make(6 * VKEY_DEN, 0, 0), vkey_make(7 * VKEY_DEN, 0, 0), vkey_make(8 * VKEY_DEN, 0, 0),
                  vkey_make(9 * VKEY_DEN, 0, 0)};
    uint32_t kt[2][3] = {{0, 1, 2}, {0, 3, 4}};
    mesh little = {.v = kv, .nv = 5, .t = kt, .nt = 2};
    assert_int_equal(proto_block_encode_diff(&enc, 77, 9, &little, 5, &b4), 0);
    uint64_t want = 1;
    assert_int_equal(proto_block_base(enc.p, enc.n, &want), 0);
    assert_int_equal(want, 0);
    proto_buf_free(&enc);
    const uint32_t little_kept[] = {1, 1, 5, 4, 0, 0, 0, zz(1), 0, 0, zz(1), 0, 0, zz(1), 0, 0,
                                    1, 0, 4, 2, 0, 1, 2, 0, 3, 4};
    hand_record(&little, at6, little_kept, sizeof little_kept / sizeof little_kept[0], &b);
    assert_int_equal(decode_on(&b, &b4, 5, &out), -PROTO_E_CANON);
    proto_buf_free(&b);
    /* a base named with revision 0 cannot be */
    assert_int_equal(proto_block_encode_diff(&enc, 77, 9, &b5, 0, &b4), -PROTO_E_VALUE);
    proto_buf_free(&enc);
    mesh_free(&b4);
    mesh_free(&b5);
}

/* A DELTA of diff records through a base source: decoded against the bases it returns; when
 * the source says the receiver is not at the DELTA's base, the records are left as empty
 * updates of revision 0. */
typedef struct bases { const mesh_delta *d; int calls, moot; uint64_t epoch, base_seq, want; } bases;

static int base_of(void *u, uint64_t epoch, uint64_t base_seq, block_id id, uint64_t want, const mesh **m,
                   uint64_t *rev)
{
    bases *b = u;
    b->calls++;
    b->want = want;
    b->epoch = epoch;
    b->base_seq = base_seq;
    if (b->moot)
        return 1;
    *m = NULL;
    for (size_t i = 0; i < b->d->n; i++)
        if (b->d->u[i].id == id) {
            *m = &b->d->u[i].m;
            *rev = b->d->u[i].revision;
        }
    return 0;
}

static void test_delta_message(void **st)
{
    (void)st;
    mesh_delta base = {0}, next = {0};
    assert_int_equal(sample_blocks(&SAMPLE_SPECS[1], 5, &base), 0);
    proto_buf msg = {0};
    proto_mark mk;
    assert_int_equal(proto_begin_delta(&msg, &mk, 3, 1234, 41, 42), 0);
    for (size_t i = 0; i < base.n; i++) {
        mesh m;
        edit(&base.u[i].m, SAMPLE_SPECS[1].den, 3, 3, 1, &m);
        proto_buf r = {0};
        assert_int_equal(proto_block_encode_diff(&r, base.u[i].id, 9, &m, 5, &base.u[i].m), 0);
        assert_int_equal(proto_append_record(&msg, &mk, r.p, r.n), 0);
        assert_int_equal(mesh_delta_push(&next, base.u[i].id, 9, &m), 0);
        proto_buf_free(&r);
    }
    assert_int_equal(proto_finish(&msg, &mk), 0);
    proto_header h;
    assert_int_equal(proto_header_parse(msg.p, &h), 0);
    proto_msg out;
    /* no source: E_STATE */
    assert_int_equal(proto_decode(msg.p, msg.n, &out), -PROTO_E_STATE);
    bases bs = {.d = &base};
    proto_base_src src = {base_of, &bs};
    assert_int_equal(proto_decode_payload_on(&h, msg.p + PROTO_HEADER_SIZE, &out, &src), 0);
    assert_true(bs.calls > 0);
    assert_true(bs.epoch == 1234 && bs.base_seq == 41 && bs.want == 5);
    assert_int_equal(out.u.blocks.d.n, next.n);
    for (size_t i = 0; i < next.n; i++) {
        assert_true(out.u.blocks.d.u[i].id == next.u[i].id);
        assert_true(out.u.blocks.d.u[i].revision == 9);
        assert_true(mesh_equal(&out.u.blocks.d.u[i].m, &next.u[i].m));
    }
    proto_msg_free(&out);
    /* the receiver is elsewhere: nothing decoded, nothing a store would apply */
    bs.moot = 1;
    assert_int_equal(proto_decode_payload_on(&h, msg.p + PROTO_HEADER_SIZE, &out, &src), 0);
    assert_int_equal(out.u.blocks.d.n, next.n);
    for (size_t i = 0; i < next.n; i++) {
        const block_update *u = &out.u.blocks.d.u[i];
        uint64_t want = 0;
        (void)want;
        assert_true(u->id == next.u[i].id);
        /* a record that named no base (little kept) is decoded anyway */
        if (u->revision)
            assert_true(mesh_equal(&u->m, &next.u[i].m));
        else
            assert_int_equal(u->m.nt, 0);
    }
    proto_msg_free(&out);
    /* the streaming decoder with the source set */
    proto_decoder *dec = proto_decoder_new(0);
    bs.moot = 0;
    proto_decoder_set_bases(dec, &src);
    const uint8_t *p = msg.p;
    size_t n = msg.n;
    assert_int_equal(proto_decoder_next(dec, &p, &n, &out), 1);
    assert_int_equal(out.u.blocks.d.n, next.n);
    for (size_t i = 0; i < next.n; i++)
        assert_true(mesh_equal(&out.u.blocks.d.u[i].m, &next.u[i].m));
    proto_msg_free(&out);
    proto_decoder_free(dec);
    proto_buf_free(&msg);
    mesh_delta_free(&base);
    mesh_delta_free(&next);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_roundtrip_edits),
        cmocka_unit_test(test_base_checks),
        cmocka_unit_test(test_hand_scripts),
        cmocka_unit_test(test_hand_uniqueness),
        cmocka_unit_test(test_delta_message),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
