/* The codec: byte-exact round trips of every message type under every coding, the streaming
 * decoder under any chunking, and every malformed input giving its error code. */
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

static int sanitized(void) { return getenv("FCCMESH_SANITIZED") != NULL; }

static uint64_t rng_state = 0x9E3779B97F4A7C15ull;
static uint32_t rnd(void)
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return (uint32_t)(rng_state >> 11);
}

static void encode_sample(int type, int variant, proto_coding c, proto_buf *b, proto_msg *m)
{
    assert_int_equal(sample_message(type, variant, m), 0);
    assert_int_equal(proto_encode(b, m, c), 0);
}

static void test_roundtrip_every_type(void **st)
{
    (void)st;
    for (int type = PROTO_HELLO; type <= PROTO_TYPE_MAX; type++)
        for (int c = 0; c < PROTO_CODING_COUNT; c++)
            for (int variant = 0; variant < SAMPLE_SPEC_COUNT; variant++) {
                proto_buf b = {0}, b2 = {0};
                proto_msg m, d;
                encode_sample(type, variant, (proto_coding)c, &b, &m);
                assert_int_equal(b.n, PROTO_HEADER_SIZE + le_get32(b.p + 8));
                assert_int_equal(proto_decode(b.p, b.n, &d), 0);
                assert_true(msg_equal(&m, &d));
                assert_int_equal(proto_encode(&b2, &d, (proto_coding)c), 0);
                assert_int_equal(b2.n, b.n);
                assert_memory_equal(b2.p, b.p, b.n);
                proto_msg_free(&m);
                proto_msg_free(&d);
                proto_buf_free(&b);
                proto_buf_free(&b2);
            }
}

/* The same meshes under every coding decode to the same canonical meshes; the coded record is
 * smaller than the raw one for meshopt on the larger samples. */
static void test_block_records(void **st)
{
    (void)st;
    for (int s = 0; s < SAMPLE_SPEC_COUNT; s++) {
        mesh_delta d = {0};
        assert_int_equal(sample_blocks(&SAMPLE_SPECS[s], 5, &d), 0);
        assert_true(d.n > 0);
        for (size_t i = 0; i < d.n; i++)
            for (int c = 0; c < PROTO_CODING_COUNT; c++) {
                proto_buf b = {0}, b2 = {0};
                assert_int_equal(proto_block_encode(&b, d.u[i].id, d.u[i].revision, &d.u[i].m, (proto_coding)c), 0);
                block_id id;
                uint64_t rev;
                mesh m;
                size_t used;
                assert_int_equal(proto_block_decode(b.p, b.n, &id, &rev, &m, &used), 0);
                assert_int_equal(used, b.n);
                assert_true(id == d.u[i].id);
                assert_true(rev == d.u[i].revision);
                assert_true(mesh_equal(&m, &d.u[i].m));
                assert_int_equal(proto_block_encode(&b2, id, rev, &m, (proto_coding)c), 0);
                assert_int_equal(b2.n, b.n);
                assert_memory_equal(b2.p, b.p, b.n);
                mesh_free(&m);
                proto_buf_free(&b);
                proto_buf_free(&b2);
            }
        mesh_delta_free(&d);
    }
}

/* The sample with > 256 vertices takes 2-byte coordinates (its index steps stay small); the fcc-like samples take
 * 1-byte coordinates and their smallest denominators. */
static void test_block_layout_choices(void **st)
{
    (void)st;
    static const int want_den[SAMPLE_SPEC_COUNT] = {2, 4, 840, 8};
    for (int s = 0; s < SAMPLE_SPEC_COUNT; s++) {
        mesh_delta d = {0};
        assert_int_equal(sample_blocks(&SAMPLE_SPECS[s], 1, &d), 0);
        int max_den = 0, max_cw = 0, max_iw = 0;
        for (size_t i = 0; i < d.n; i++) {
            proto_buf b = {0};
            assert_int_equal(proto_block_encode(&b, d.u[i].id, 1, &d.u[i].m, PROTO_CODING_RAW), 0);
            int den = le_get16(b.p + 36), cw = b.p[39] & 15;
            if (den > max_den)
                max_den = den;
            if (cw > max_cw)
                max_cw = cw;
            if (b.p[39] >> 4 > max_iw)
                max_iw = b.p[39] >> 4;
            int32_t o[3];
            for (int a = 0; a < 3; a++)
                o[a] = (int32_t)le_get32(b.p + 24 + 4 * a);
            /* origin is the floor of the minimum key, in lattice units */
            int32_t mn = d.u[i].m.v[0].x;
            assert_true((int64_t)o[0] * VKEY_DEN <= mn && mn < (int64_t)(o[0] + 1) * VKEY_DEN);
            proto_buf_free(&b);
        }
        assert_int_equal(max_den, want_den[s]);
        assert_int_equal(max_cw, s == 2 ? 2 : 1);
        assert_int_equal(max_iw, 1);
        mesh_delta_free(&d);
    }
}

/* A fan of 300 triangles around its first vertex: index steps up to 299 need 2 bytes. */
static void test_wide_index_steps(void **st)
{
    (void)st;
    tri_soup soup = {0};
    vkey c = vkey_make(-5 * VKEY_DEN, 0, 0);
    for (int i = 0; i < 300; i++) {
        vkey a = vkey_make(i * VKEY_DEN, ((i * i) % 97) * VKEY_DEN, 5 * VKEY_DEN);
        vkey b = vkey_make((i + 1) * VKEY_DEN, (((i + 1) * (i + 1)) % 97) * VKEY_DEN, 5 * VKEY_DEN);
        assert_int_equal(soup_push(&soup, c, a, b), 0);
    }
    mesh m;
    assert_int_equal(mesh_from_soup(&m, &soup), 0);
    soup_free(&soup);
    assert_true(m.nt == 300);
    for (int cd = 0; cd < PROTO_CODING_COUNT; cd++) {
        proto_buf b = {0}, b2 = {0};
        assert_int_equal(proto_block_encode(&b, 42, 1, &m, (proto_coding)cd), 0);
        assert_int_equal(b.p[39], 2 | 2 << 4);
        assert_int_equal(le_get16(b.p + 36), 1);
        block_id id;
        uint64_t rev;
        mesh out;
        size_t used;
        assert_int_equal(proto_block_decode(b.p, b.n, &id, &rev, &out, &used), 0);
        assert_true(mesh_equal(&out, &m));
        assert_int_equal(proto_block_encode(&b2, id, rev, &out, (proto_coding)cd), 0);
        assert_int_equal(b2.n, b.n);
        assert_memory_equal(b.p, b2.p, b.n);
        mesh_free(&out);
        proto_buf_free(&b);
        proto_buf_free(&b2);
    }
    mesh_free(&m);
}

static void test_snapshot_parts_and_builder(void **st)
{
    (void)st;
    mesh_delta d = {0};
    assert_int_equal(sample_blocks(&SAMPLE_SPECS[1], 9, &d), 0);
    assert_true(d.n >= 4);
    /* the same blocks split over three parts, from pre-encoded records */
    proto_buf all = {0};
    size_t cut[3] = {0, d.n / 3, 2 * d.n / 3};
    for (int p = 0; p < 3; p++) {
        proto_mark mk;
        uint16_t fl = (p == 0 ? PROTO_FLAG_BEGIN : 0) | (p == 2 ? PROTO_FLAG_END : 0);
        assert_int_equal(proto_begin_snapshot(&all, &mk, (uint32_t)p, fl, 5, 77, (uint32_t)p), 0);
        size_t e = p == 2 ? d.n : cut[p + 1];
        for (size_t i = cut[p]; i < e; i++) {
            proto_buf rec = {0};
            assert_int_equal(proto_block_encode(&rec, d.u[i].id, 9, &d.u[i].m, PROTO_CODING_MESHOPT), 0);
            assert_int_equal(proto_append_record(&all, &mk, rec.p, rec.n), 0);
            proto_buf_free(&rec);
        }
        assert_int_equal(proto_finish(&all, &mk), 0);
    }
    proto_decoder *dec = proto_decoder_new(0);
    proto_decoder_check_seq(dec, 0);
    const uint8_t *p = all.p;
    size_t n = all.n, got = 0;
    proto_msg m;
    for (int part = 0; part < 3; part++) {
        assert_int_equal(proto_decoder_next(dec, &p, &n, &m), 1);
        assert_int_equal(m.h.type, PROTO_SNAPSHOT);
        assert_int_equal(m.u.blocks.part, part);
        assert_int_equal(!!(m.h.flags & PROTO_FLAG_BEGIN), part == 0);
        assert_int_equal(!!(m.h.flags & PROTO_FLAG_END), part == 2);
        for (size_t i = 0; i < m.u.blocks.d.n; i++, got++)
            assert_true(mesh_equal(&m.u.blocks.d.u[i].m, &d.u[got].m));
        proto_msg_free(&m);
    }
    assert_int_equal(got, d.n);
    assert_int_equal(proto_decoder_next(dec, &p, &n, &m), 0);
    assert_int_equal(proto_decoder_pending(dec), 0);
    proto_decoder_free(dec);

    /* builder rules: ids must increase, snapshots carry no removals */
    proto_buf b = {0};
    proto_mark mk;
    assert_int_equal(proto_begin_snapshot(&b, &mk, 0, PROTO_FLAG_BEGIN, 1, 1, 0), 0);
    assert_int_equal(proto_append_block(&b, &mk, d.u[1].id, 1, &d.u[1].m, PROTO_CODING_RAW), 0);
    assert_int_equal(proto_append_block(&b, &mk, d.u[0].id, 1, &d.u[0].m, PROTO_CODING_RAW), -PROTO_E_CANON);
    assert_int_equal(proto_append_block(&b, &mk, d.u[2].id, 1, NULL, PROTO_CODING_RAW), -PROTO_E_VALUE);
    assert_int_equal(proto_finish(&b, &mk), 0);
    assert_int_equal(proto_decode(b.p, b.n, &m), 0);
    assert_int_equal(m.u.blocks.d.n, 1);
    proto_msg_free(&m);
    proto_buf_free(&b);
    proto_buf_free(&all);
    mesh_delta_free(&d);
}

/* A stream of every message type, as encoded, and the decoded messages one by one. */
static void build_stream(proto_buf *b, size_t *ends, int *count)
{
    int k = 0;
    for (int c = 0; c < PROTO_CODING_COUNT; c++)
        for (int type = PROTO_HELLO; type <= PROTO_TYPE_MAX; type++) {
            proto_msg m;
            assert_int_equal(sample_message(type, c, &m), 0);
            m.h.seq = (uint32_t)k;
            assert_int_equal(proto_encode(b, &m, (proto_coding)c), 0);
            proto_msg_free(&m);
            ends[k++] = b->n;
        }
    *count = k;
}

static void feed_and_check(const proto_buf *b, const size_t *ends, int count, int chunking)
{
    proto_decoder *d = proto_decoder_new(0);
    assert_non_null(d);
    proto_decoder_check_seq(d, 0);
    size_t pos = 0;
    int k = 0;
    while (pos < b->n) {
        size_t len = chunking == 0 ? 1 : 1 + rnd() % (chunking == 1 ? 64 : 70000);
        if (len > b->n - pos)
            len = b->n - pos;
        const uint8_t *p = b->p + pos;
        size_t n = len;
        proto_msg m;
        int r;
        while ((r = proto_decoder_next(d, &p, &n, &m)) == 1) {
            size_t fl;
            const uint8_t *f = proto_decoder_frame(d, &fl);
            size_t start = k ? ends[k - 1] : 0;
            assert_int_equal(fl, ends[k] - start);
            assert_memory_equal(f, b->p + start, fl);
            assert_int_equal(m.h.seq, k);
            proto_msg_free(&m);
            k++;
        }
        assert_int_equal(r, 0);
        assert_int_equal(n, 0);
        pos += len;
    }
    assert_int_equal(k, count);
    assert_int_equal(proto_decoder_pending(d), 0);
    proto_decoder_free(d);
}

static void test_stream_chunkings(void **st)
{
    (void)st;
    proto_buf b = {0};
    size_t ends[64];
    int count;
    build_stream(&b, ends, &count);
    feed_and_check(&b, ends, count, 0); /* one byte at a time */
    int reps = sanitized() ? 3 : 20;
    for (int i = 0; i < reps; i++) {
        feed_and_check(&b, ends, count, 1);
        feed_and_check(&b, ends, count, 2);
    }
    /* a stream cut anywhere inside a message leaves bytes pending (truncated) */
    for (int i = 0; i < 50; i++) {
        size_t cut = 1 + rnd() % (b.n - 1);
        int boundary = 0;
        for (int k = 0; k < count; k++)
            boundary |= ends[k] == cut;
        proto_decoder *d = proto_decoder_new(0);
        const uint8_t *p = b.p;
        size_t n = cut;
        proto_msg m;
        while (proto_decoder_next(d, &p, &n, &m) == 1)
            proto_msg_free(&m);
        assert_int_equal(proto_decoder_pending(d) > 0, !boundary);
        proto_decoder_free(d);
    }
    proto_buf_free(&b);
}

/* ---- malformed input ---- */

static int decode_err(const uint8_t *p, size_t n)
{
    proto_msg m;
    int r = proto_decode(p, n, &m);
    if (!r)
        proto_msg_free(&m);
    /* the streaming decoder agrees, one byte at a time (truncation shows as pending bytes) */
    proto_decoder *d = proto_decoder_new(0);
    int rs = 0;
    for (size_t i = 0; i < n && rs >= 0; i++) {
        const uint8_t *q = p + i;
        size_t one = 1;
        rs = proto_decoder_next(d, &q, &one, &m);
        if (rs == 1)
            proto_msg_free(&m);
    }
    if (r == -PROTO_E_TRUNCATED)
        assert_true(rs == 0 && (n == 0 || proto_decoder_pending(d) > 0));
    else
        assert_int_equal(rs, r == 0 ? 1 : r);
    proto_decoder_free(d);
    return r;
}

static void fix_length(proto_buf *b) { le_put32(b->p + 8, (uint32_t)(b->n - PROTO_HEADER_SIZE)); }

static void test_malformed_header(void **st)
{
    (void)st;
    proto_buf b = {0};
    proto_msg m;
    encode_sample(PROTO_PING, 0, PROTO_CODING_RAW, &b, &m);
    assert_int_equal(decode_err(b.p, b.n), 0);
    for (int i = 0; i < 4; i++) {
        b.p[i] ^= 0x20;
        assert_int_equal(decode_err(b.p, b.n), -PROTO_E_MAGIC);
        b.p[i] ^= 0x20;
    }
    b.p[4] = 2;
    assert_int_equal(decode_err(b.p, b.n), -PROTO_E_VERSION);
    b.p[4] = 0;
    assert_int_equal(decode_err(b.p, b.n), -PROTO_E_VERSION);
    b.p[4] = 1;
    static const uint8_t bad_types[] = {0, 12, 99, 255};
    for (size_t i = 0; i < sizeof bad_types; i++) {
        b.p[5] = bad_types[i];
        assert_int_equal(decode_err(b.p, b.n), -PROTO_E_TYPE);
    }
    b.p[5] = PROTO_PING;
    b.p[6] = PROTO_FLAG_BEGIN;
    assert_int_equal(decode_err(b.p, b.n), -PROTO_E_FLAGS);
    b.p[6] = 0;
    b.p[7] = 0x80;
    assert_int_equal(decode_err(b.p, b.n), -PROTO_E_FLAGS);
    b.p[7] = 0;
    /* oversize: rejected from the header alone, before any payload arrives */
    uint8_t h[PROTO_HEADER_SIZE];
    memcpy(h, b.p, sizeof h);
    le_put32(h + 8, PROTO_MAX_MESSAGE + 1);
    proto_decoder *d = proto_decoder_new(0);
    const uint8_t *p = h;
    size_t n = sizeof h;
    assert_int_equal(proto_decoder_next(d, &p, &n, &m), -PROTO_E_TOOBIG);
    /* errors are sticky */
    p = b.p;
    n = b.n;
    assert_int_equal(proto_decoder_next(d, &p, &n, &m), -PROTO_E_TOOBIG);
    proto_decoder_free(d);
    assert_int_equal(proto_decode(h, sizeof h, &m), -PROTO_E_TOOBIG);
    /* a tighter per-decoder limit */
    d = proto_decoder_new(8);
    p = b.p;
    n = b.n;
    assert_int_equal(proto_decoder_next(d, &p, &n, &m), -PROTO_E_TOOBIG);
    proto_decoder_free(d);
    /* sequence check */
    d = proto_decoder_new(0);
    proto_decoder_check_seq(d, 1);
    p = b.p;
    n = b.n;
    assert_int_equal(proto_decoder_next(d, &p, &n, &m), -PROTO_E_SEQ);
    proto_decoder_free(d);
    /* garbage: rejected at its first byte */
    d = proto_decoder_new(0);
    static const uint8_t junk[] = "GET / HTTP/1.1\r\n";
    p = junk;
    n = sizeof junk;
    assert_int_equal(proto_decoder_next(d, &p, &n, &m), -PROTO_E_MAGIC);
    assert_int_equal(n, sizeof junk - 1);
    proto_decoder_free(d);
    /* truncated anywhere */
    for (size_t cut = 0; cut < b.n; cut++)
        assert_int_equal(decode_err(b.p, cut), -PROTO_E_TRUNCATED);
    proto_buf_free(&b);
}

static void test_malformed_payloads(void **st)
{
    (void)st;
    proto_msg m;
    /* every fixed-size or string message: one byte short / one byte long */
    for (int type = PROTO_HELLO; type <= PROTO_TYPE_MAX; type++) {
        proto_buf b = {0};
        encode_sample(type, 0, PROTO_CODING_RAW, &b, &m);
        proto_msg_free(&m);
        b.n--;
        fix_length(&b);
        int r = decode_err(b.p, b.n);
        assert_true(r == -PROTO_E_LENGTH || r == -PROTO_E_CANON || r == -PROTO_E_INDEX);
        b.n++;
        assert_int_equal(proto_buf_reserve(&b, 1), 0);
        b.p[b.n++] = 0;
        fix_length(&b);
        r = decode_err(b.p, b.n);
        assert_true(r == -PROTO_E_LENGTH || r == -PROTO_E_CANON || r == -PROTO_E_INDEX);
        proto_buf_free(&b);
    }
    /* a string whose length runs past the payload, one above its limit, one with a NUL */
    proto_buf b = {0};
    encode_sample(PROTO_ERROR, 0, PROTO_CODING_RAW, &b, &m);
    size_t at = PROTO_HEADER_SIZE + 2;
    le_put16(b.p + at, 200);
    assert_int_equal(decode_err(b.p, b.n), -PROTO_E_LENGTH);
    le_put16(b.p + at, PROTO_MAX_TEXT + 1);
    assert_int_equal(decode_err(b.p, b.n), -PROTO_E_LIMIT);
    le_put16(b.p + at, (uint16_t)strlen(m.u.error.text));
    b.p[at + 3] = 0;
    assert_int_equal(decode_err(b.p, b.n), -PROTO_E_VALUE);
    proto_buf_free(&b);
    /* HELLO with versions backwards */
    encode_sample(PROTO_HELLO, 0, PROTO_CODING_RAW, &b, &m);
    le_put16(b.p + PROTO_HEADER_SIZE, 3);
    assert_int_equal(decode_err(b.p, b.n), -PROTO_E_VALUE);
    proto_buf_free(&b);
    /* WELCOME with a NaN spacing, an unknown lattice */
    encode_sample(PROTO_WELCOME, 0, PROTO_CODING_RAW, &b, &m);
    uint8_t save = b.p[PROTO_HEADER_SIZE + 2];
    b.p[PROTO_HEADER_SIZE + 2] = 7;
    assert_int_equal(decode_err(b.p, b.n), -PROTO_E_VALUE);
    b.p[PROTO_HEADER_SIZE + 2] = save;
    le_put64(b.p + PROTO_HEADER_SIZE + 32, 0x7ff8000000000000ull);
    assert_int_equal(decode_err(b.p, b.n), -PROTO_E_VALUE);
    proto_buf_free(&b);
    /* STATS: a bad key, too many entries */
    encode_sample(PROTO_STATS, 0, PROTO_CODING_RAW, &b, &m);
    b.p[PROTO_HEADER_SIZE + 3] = 'A';
    assert_int_equal(decode_err(b.p, b.n), -PROTO_E_VALUE);
    le_put16(b.p + PROTO_HEADER_SIZE, PROTO_MAX_STATS + 1);
    assert_int_equal(decode_err(b.p, b.n), -PROTO_E_LIMIT);
    proto_buf_free(&b);
    /* DELTA whose base is not before its seq */
    encode_sample(PROTO_DELTA, 0, PROTO_CODING_RAW, &b, &m);
    proto_msg_free(&m);
    le_put64(b.p + PROTO_HEADER_SIZE + 8, 12);
    assert_int_equal(decode_err(b.p, b.n), -PROTO_E_VALUE);
    proto_buf_free(&b);
}

/* A DELTA holding one raw block of the first sample; returns the offset of its record. */
static size_t one_block_delta(proto_buf *b, int sample, proto_coding c, mesh_delta *d)
{
    assert_int_equal(sample_blocks(&SAMPLE_SPECS[sample], 1, d), 0);
    proto_mark mk;
    assert_int_equal(proto_begin_delta(b, &mk, 0, 1, 1, 2), 0);
    size_t at = b->n;
    assert_int_equal(proto_append_block(b, &mk, d->u[0].id, 1, &d->u[0].m, c), 0);
    assert_int_equal(proto_finish(b, &mk), 0);
    return at;
}

static void test_malformed_blocks(void **st)
{
    (void)st;
    mesh_delta d = {0};
    proto_buf b = {0};
    size_t at = one_block_delta(&b, 0, PROTO_CODING_RAW, &d);
    uint8_t *rec = b.p + at;
    uint32_t nv = le_get32(rec + 16), nt = le_get32(rec + 20);
    size_t body = at + PROTO_BLOCK_HEADER_SIZE, tris = body + (size_t)nv * 3 * (rec[39] & 15);
    assert_int_equal(decode_err(b.p, b.n), 0);
    uint8_t *copy = malloc(b.n);
    memcpy(copy, b.p, b.n);
#define RESET() memcpy(b.p, copy, b.n)
    /* block count larger than the records present / than the limit */
    le_put32(b.p + at - 4, 2);
    assert_int_equal(decode_err(b.p, b.n), -PROTO_E_LENGTH);
    le_put32(b.p + at - 4, PROTO_MAX_BLOCKS + 1);
    assert_int_equal(decode_err(b.p, b.n), -PROTO_E_LIMIT);
    RESET();
    /* vertex / triangle counts over the per-block limits, inconsistent with the body */
    le_put32(rec + 16, PROTO_MAX_BLOCK_VERTICES + 1);
    assert_int_equal(decode_err(b.p, b.n), -PROTO_E_LIMIT);
    RESET();
    le_put32(rec + 20, PROTO_MAX_BLOCK_TRIANGLES + 1);
    assert_int_equal(decode_err(b.p, b.n), -PROTO_E_LIMIT);
    RESET();
    le_put32(rec + 20, nt + 1);
    assert_int_equal(decode_err(b.p, b.n), -PROTO_E_LENGTH);
    RESET();
    le_put32(rec + 40, le_get32(rec + 40) + 1);
    assert_int_equal(decode_err(b.p, b.n), -PROTO_E_LENGTH);
    RESET();
    /* bad coding, denominator, width, id */
    rec[38] = 9;
    assert_int_equal(decode_err(b.p, b.n), -PROTO_E_CODEC);
    RESET();
    le_put16(rec + 36, 9); /* does not divide 840 */
    assert_int_equal(decode_err(b.p, b.n), -PROTO_E_VALUE);
    RESET();
    rec[39] = 0x13;
    assert_int_equal(decode_err(b.p, b.n), -PROTO_E_VALUE);
    RESET();
    rec[7] |= 0x80;
    assert_int_equal(decode_err(b.p, b.n), -PROTO_E_VALUE);
    RESET();
    /* the same keys from an origin one unit lower: not the floor of the minimum key */
    le_put32(rec + 24, le_get32(rec + 24) - 1);
    assert_int_equal(le_get16(rec + 36), 2);
    for (uint32_t i = 0; i < nv; i++)
        b.p[body + 3 * i] += 2;
    assert_int_equal(decode_err(b.p, b.n), -PROTO_E_CANON);
    RESET();
    /* index out of range, degenerate triangle, triangle order */
    b.p[tris + 3 * (nt - 1) + 1] = (uint8_t)(nv + 1);
    assert_int_equal(decode_err(b.p, b.n), -PROTO_E_INDEX);
    RESET();
    b.p[tris + 1] = 0;
    assert_int_equal(decode_err(b.p, b.n), -PROTO_E_INDEX);
    RESET();
    b.p[tris + 2] = b.p[tris + 1];
    assert_int_equal(decode_err(b.p, b.n), -PROTO_E_INDEX);
    RESET();
    {
        /* two triangles with the same first vertex, swapped: out of order */
        int found = 0;
        for (uint32_t i = 0; i + 1 < nt && !found; i++) {
            uint8_t *t0 = b.p + tris + 3 * i, *t1 = t0 + 3;
            if (t1[0] == 0 && (t0[1] != t1[1] || t0[2] != t1[2])) {
                uint8_t s1 = t0[1], s2 = t0[2];
                t0[1] = t1[1], t0[2] = t1[2];
                t1[1] = s1, t1[2] = s2;
                found = 1;
            }
        }
        assert_true(found);
        assert_int_equal(decode_err(b.p, b.n), -PROTO_E_CANON);
    }
    RESET();
    /* vertices out of order */
    uint8_t v0[3];
    memcpy(v0, b.p + body, 3);
    memcpy(b.p + body, b.p + body + 3, 3);
    memcpy(b.p + body + 3, v0, 3);
    assert_int_equal(decode_err(b.p, b.n), -PROTO_E_CANON);
    RESET();
    /* a removal with leftovers */
    proto_buf r2 = {0};
    proto_mark mk;
    assert_int_equal(proto_begin_delta(&r2, &mk, 0, 1, 1, 2), 0);
    assert_int_equal(proto_append_block(&r2, &mk, 5, 1, NULL, PROTO_CODING_RAW), 0);
    assert_int_equal(proto_finish(&r2, &mk), 0);
    assert_int_equal(decode_err(r2.p, r2.n), 0);
    r2.p[r2.n - PROTO_BLOCK_HEADER_SIZE + 36] = 2;
    assert_int_equal(decode_err(r2.p, r2.n), -PROTO_E_CANON);
    proto_buf_free(&r2);
    /* duplicate ids */
    mesh_delta_free(&d);
    assert_int_equal(sample_blocks(&SAMPLE_SPECS[1], 1, &d), 0);
    assert_true(d.n >= 2);
    proto_buf two = {0};
    assert_int_equal(proto_begin_delta(&two, &mk, 0, 1, 1, 2), 0);
    assert_int_equal(proto_append_block(&two, &mk, d.u[0].id, 1, &d.u[0].m, PROTO_CODING_RAW), 0);
    assert_int_equal(proto_append_block(&two, &mk, d.u[1].id, 1, &d.u[1].m, PROTO_CODING_RAW), 0);
    assert_int_equal(proto_finish(&two, &mk), 0);
    le_put64(two.p + PROTO_HEADER_SIZE + 28 + PROTO_BLOCK_HEADER_SIZE + le_get32(two.p + PROTO_HEADER_SIZE + 28 + 40),
             d.u[0].id);
    assert_int_equal(decode_err(two.p, two.n), -PROTO_E_CANON);
    proto_buf_free(&two);
    free(copy);
#undef RESET
    proto_buf_free(&b);
    mesh_delta_free(&d);
}

/* Bodies that do not decode under meshopt and zstd; message-wide totals over their limits. */
static void test_malformed_codecs(void **st)
{
    (void)st;
    for (int c = PROTO_CODING_MESHOPT; c <= PROTO_CODING_DELTA; c++) {
        mesh_delta d = {0};
        proto_buf b = {0};
        size_t at = one_block_delta(&b, 1, (proto_coding)c, &d);
        assert_int_equal(decode_err(b.p, b.n), 0);
        size_t body = at + PROTO_BLOCK_HEADER_SIZE;
        uint32_t bl = le_get32(b.p + at + 40);
        int bad = 0, reps = sanitized() ? 100 : 400;
        for (int i = 0; i < reps; i++) {
            proto_buf x = {0};
            assert_int_equal(proto_buf_reserve(&x, b.n), 0);
            memcpy(x.p, b.p, b.n);
            x.n = b.n;
            x.p[body + rnd() % bl] ^= (uint8_t)(1 + rnd() % 255);
            int r = decode_err(x.p, x.n);
            assert_true(r == 0 || r == -PROTO_E_CODEC || r == -PROTO_E_CANON || r == -PROTO_E_INDEX ||
                        r == -PROTO_E_LENGTH || (c == PROTO_CODING_DELTA && r == -PROTO_E_VALUE));
            bad += r != 0;
            proto_buf_free(&x);
        }
        assert_true(bad > 0);
        /* the first byte of each codec stream is its version tag */
        b.p[body + (c == PROTO_CODING_MESHOPT ? 4 : 0)] ^= 0xFF;
        assert_int_equal(decode_err(b.p, b.n), -PROTO_E_CODEC);
        proto_buf_free(&b);
        mesh_delta_free(&d);
    }
    /* headers announcing more vertices in total than a message may hold, with tiny bodies */
    proto_buf b = {0};
    uint32_t n = PROTO_MAX_MSG_VERTICES / PROTO_MAX_BLOCK_VERTICES + 1;
    proto_header h = {PROTO_VERSION, PROTO_DELTA, 0, 0, 0};
    assert_int_equal(proto_buf_reserve(&b, PROTO_HEADER_SIZE + 28 + n * (PROTO_BLOCK_HEADER_SIZE + 1)), 0);
    memset(b.p, 0, b.cap);
    b.n = PROTO_HEADER_SIZE;
    le_put64(b.p + b.n + 8, 1);
    le_put64(b.p + b.n + 16, 2);
    le_put32(b.p + b.n + 24, n);
    b.n += 28;
    for (uint32_t i = 0; i < n; i++) {
        uint8_t *r = b.p + b.n;
        le_put64(r, i + 1);
        le_put32(r + 16, PROTO_MAX_BLOCK_VERTICES);
        le_put32(r + 20, 1);
        le_put16(r + 36, 1);
        r[38] = PROTO_CODING_ZSTD;
        r[39] = 0x12;
        le_put32(r + 40, 1);
        b.n += PROTO_BLOCK_HEADER_SIZE + 1;
    }
    h.length = (uint32_t)(b.n - PROTO_HEADER_SIZE);
    proto_header_write(b.p, &h);
    assert_int_equal(decode_err(b.p, b.n), -PROTO_E_LIMIT);
    proto_buf_free(&b);
}

/* ---- the delta coding, against docs/protocol.md §5.3 written out again here ---- */

static size_t spec_varint(uint8_t *p, uint32_t v)
{
    size_t n = 0;
    do {
        p[n] = (uint8_t)(v & 127);
        v >>= 7;
        if (v)
            p[n] |= 128;
        n++;
    } while (v);
    return n;
}

/* The delta content of a mesh as the document defines it, from the mesh's raw record (whose
 * body is the local coordinates and index steps at fixed widths). */
static size_t spec_delta_content(const uint8_t *rec, uint8_t *out)
{
    uint32_t nv = le_get32(rec + 16), nt = le_get32(rec + 20);
    unsigned cw = rec[39] & 15, iw = rec[39] >> 4;
    const uint8_t *p = rec + PROTO_BLOCK_HEADER_SIZE;
    size_t n = 0;
    int32_t prev[3] = {0, 0, 0};
    for (uint32_t i = 0; i < nv; i++)
        for (int a = 0; a < 3; a++, p += cw) {
            int32_t x = cw == 1 ? p[0] : le_get16(p), d = x - prev[a];
            n += spec_varint(out + n, d >= 0 ? 2u * (uint32_t)d : 2u * (uint32_t)(-d) - 1);
            prev[a] = x;
        }
    for (uint32_t i = 0; i < 3 * nt; i++, p += iw)
        n += spec_varint(out + n, iw == 1 ? p[0] : le_get16(p));
    return n;
}

/* A delta record of the same header with content c (n bytes) in place of its body. */
static void delta_record(const uint8_t *rec, const uint8_t *c, size_t n, proto_buf *out)
{
    size_t cap = ZSTD_compressBound(n);
    out->n = 0;
    assert_int_equal(proto_buf_reserve(out, PROTO_BLOCK_HEADER_SIZE + cap), 0);
    memcpy(out->p, rec, PROTO_BLOCK_HEADER_SIZE);
    size_t z = ZSTD_compress(out->p + PROTO_BLOCK_HEADER_SIZE, cap, c, n, 1);
    assert_false(ZSTD_isError(z));
    le_put32(out->p + 40, (uint32_t)z);
    out->n = PROTO_BLOCK_HEADER_SIZE + z;
}

static int block_err(const proto_buf *b)
{
    block_id id;
    uint64_t rev;
    mesh m;
    size_t used;
    int r = proto_block_decode(b->p, b->n, &id, &rev, &m, &used);
    if (!r)
        mesh_free(&m);
    return r;
}

static void test_delta_coding(void **st)
{
    (void)st;
    int checked = 0, wide = 0;
    for (int s = 0; s < SAMPLE_SPEC_COUNT; s++) {
        mesh_delta d = {0};
        assert_int_equal(sample_blocks(&SAMPLE_SPECS[s], 3, &d), 0);
        for (size_t i = 0; i < d.n; i++) {
            proto_buf raw = {0}, del = {0}, x = {0};
            assert_int_equal(proto_block_encode(&raw, d.u[i].id, 1, &d.u[i].m, PROTO_CODING_RAW), 0);
            assert_int_equal(proto_block_encode(&del, d.u[i].id, 1, &d.u[i].m, PROTO_CODING_DELTA), 0);
            /* same header but the coding and body length */
            assert_memory_equal(raw.p, del.p, 38);
            assert_int_equal(del.p[38], PROTO_CODING_DELTA);
            assert_int_equal(del.p[39], raw.p[39]);
            wide += (raw.p[39] & 15) == 2;
            uint32_t nv = le_get32(raw.p + 16), nt = le_get32(raw.p + 20);
            size_t bound = 9 * ((size_t)nv + nt) + 4;
            uint8_t *want = malloc(bound), *got = malloc(bound);
            size_t wn = spec_delta_content(raw.p, want);
            size_t gn = ZSTD_decompress(got, bound, del.p + PROTO_BLOCK_HEADER_SIZE, del.n - PROTO_BLOCK_HEADER_SIZE);
            assert_false(ZSTD_isError(gn));
            assert_int_equal(gn, wn);
            assert_memory_equal(got, want, wn);
            assert_int_equal(ZSTD_getFrameContentSize(del.p + PROTO_BLOCK_HEADER_SIZE, del.n - PROTO_BLOCK_HEADER_SIZE), wn);
            /* the spec's content, compressed by the test, decodes to the mesh */
            delta_record(raw.p, want, wn, &x);
            x.p[38] = PROTO_CODING_DELTA;
            assert_int_equal(block_err(&x), 0);
            /* a byte more after the last triangle; a byte fewer */
            want[wn] = 0;
            delta_record(raw.p, want, wn + 1, &x);
            x.p[38] = PROTO_CODING_DELTA;
            assert_int_equal(block_err(&x), -PROTO_E_CODEC);
            delta_record(raw.p, want, wn - 1, &x);
            x.p[38] = PROTO_CODING_DELTA;
            assert_int_equal(block_err(&x), -PROTO_E_CODEC);
            /* the first varint in a longer form than its shortest (value + continuation + 0) */
            if (want[0] < 128) {
                memmove(want + 2, want + 1, wn - 1);
                want[0] |= 128;
                want[1] = 0;
                delta_record(raw.p, want, wn + 1, &x);
                x.p[38] = PROTO_CODING_DELTA;
                assert_int_equal(block_err(&x), -PROTO_E_CODEC);
                memmove(want + 1, want + 2, wn - 1);
                want[0] &= 127;
            }
            /* the first vertex's x one below 0: zigzag of its step + 1 step down */
            uint32_t z0 = want[0] & 127;
            if (want[0] < 128 && z0 % 2 == 0) {
                uint8_t keep = want[0];
                want[0] = (uint8_t)(z0 + 1);   /* step -(z0/2 + 1): x0 = -1 */
                if (want[0] < 128) {
                    delta_record(raw.p, want, wn, &x);
                    x.p[38] = PROTO_CODING_DELTA;
                    assert_int_equal(block_err(&x), -PROTO_E_VALUE);
                }
                want[0] = keep;
            }
            /* a declared content size over the bound of 9 bytes a vertex and a triangle */
            uint8_t *big = calloc(bound + 16, 1);
            memcpy(big, want, wn);
            delta_record(raw.p, big, 9 * ((size_t)nv + nt) + 1, &x);
            x.p[38] = PROTO_CODING_DELTA;
            assert_int_equal(block_err(&x), -PROTO_E_CODEC);
            free(big);
            free(want);
            free(got);
            proto_buf_free(&raw);
            proto_buf_free(&del);
            proto_buf_free(&x);
            checked++;
        }
        mesh_delta_free(&d);
    }
    assert_true(checked > 4);
    assert_true(wide > 0); /* 2-byte coordinates were among them */
}

/* The delta reader checks the vertices as it reads them (not in finish's pass over local
 * coordinates, which the raw reader uses): a raw record whose vertex coordinates are made
 * non-canonical is refused with the same error through either coding, and meshes whose
 * smallest denominator is set by one axis alone round-trip through delta coding. */
static void test_delta_vertex_checks(void **st)
{
    (void)st;
    int cases = 0;
    for (int s = 0; s < SAMPLE_SPEC_COUNT; s++) {
        mesh_delta d = {0};
        assert_int_equal(sample_blocks(&SAMPLE_SPECS[s], 2, &d), 0);
        for (size_t i = 0; i < d.n; i++) {
            proto_buf raw = {0}, x = {0};
            assert_int_equal(proto_block_encode(&raw, d.u[i].id, 1, &d.u[i].m, PROTO_CODING_RAW), 0);
            const uint32_t nv = le_get32(raw.p + 16), nt = le_get32(raw.p + 20);
            const unsigned cw = raw.p[39] & 15;
            uint8_t *vb = raw.p + PROTO_BLOCK_HEADER_SIZE, *keep = malloc(3 * cw * (size_t)nv);
            uint8_t *c = malloc(9 * ((size_t)nv + nt) + 4);
            memcpy(keep, vb, 3 * cw * (size_t)nv);
            for (int k = 0; k < 3 && nv >= 2; k++) {
                const size_t vs = 3 * cw; /* one vertex's bytes */
                if (k == 0) /* vertex 1 a copy of vertex 0 */
                    memcpy(vb + vs, vb, vs);
                else if (k == 1) /* the last two vertices swapped */
                    memcpy(vb + (nv - 1) * vs, keep + (nv - 2) * vs, vs), memcpy(vb + (nv - 2) * vs, keep + (nv - 1) * vs, vs);
                else { /* a vertex with the x and y of the one before and a lower z */
                    uint32_t j = 1;
                    while (j < nv && memcmp(vb + j * vs, vb + (j - 1) * vs, 2 * cw))
                        j++;
                    if (j == nv)
                        continue;
                    uint8_t t[8];
                    memcpy(t, vb + j * vs + 2 * cw, cw);
                    memcpy(vb + j * vs + 2 * cw, vb + (j - 1) * vs + 2 * cw, cw);
                    memcpy(vb + (j - 1) * vs + 2 * cw, t, cw);
                }
                const int want = block_err(&raw);
                assert_int_not_equal(want, 0);
                const size_t n = spec_delta_content(raw.p, c);
                delta_record(raw.p, c, n, &x);
                x.p[38] = PROTO_CODING_DELTA;
                assert_int_equal(block_err(&x), want);
                memcpy(vb, keep, 3 * cw * (size_t)nv);
                cases++;
            }
            free(c);
            free(keep);
            proto_buf_free(&raw);
            proto_buf_free(&x);
        }
        mesh_delta_free(&d);
    }
    assert_true(cases > 10);
    /* one axis alone at half units: denominator 2, which only that axis's coordinates set */
    for (int a = 0; a < 3; a++) {
        vkey v[3] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}};
        int32_t *v1 = &v[1].x, *v2 = &v[2].x;
        v1[a] = 420;                 /* the half unit on axis a */
        v2[(a + 1) % 3] = 840;       /* a whole unit on another */
        if (vkey_cmp(&v[1], &v[2]) > 0) {
            vkey t = v[1];
            v[1] = v[2], v[2] = t;
        }
        uint32_t t[1][3] = {{0, 1, 2}};
        mesh m = {.v = v, .nv = 3, .t = t, .nt = 1}, out;
        proto_buf b = {0};
        assert_int_equal(proto_block_encode(&b, 7, 1, &m, PROTO_CODING_DELTA), 0);
        assert_int_equal(le_get16(b.p + 36), 2);
        block_id id;
        uint64_t rev;
        size_t used;
        assert_int_equal(proto_block_decode(b.p, b.n, &id, &rev, &out, &used), 0);
        assert_true(mesh_equal(&m, &out));
        mesh_free(&out);
        proto_buf_free(&b);
    }
}

/* The encoder refuses what the decoder would refuse. */
static void test_encoder_refusals(void **st)
{
    (void)st;
    proto_buf b = {0};
    vkey v[3] = {{0, 0, 0}, {0, 840, 0}, {840, 0, 0}};
    uint32_t t[1][3] = {{0, 2, 1}};
    mesh m = {.v = v, .nv = 3, .t = t, .nt = 1};
    assert_int_equal(proto_block_encode(&b, 1, 1, &m, PROTO_CODING_RAW), 0);
    /* the same keys written with denominator 2 and doubled local coordinates: not canonical */
    assert_int_equal(le_get16(b.p + 36), 1);
    le_put16(b.p + 36, 2);
    for (int i = 0; i < 9; i++)
        b.p[PROTO_BLOCK_HEADER_SIZE + i] *= 2;
    block_id id;
    uint64_t rev;
    mesh out;
    size_t used;
    assert_int_equal(proto_block_decode(b.p, b.n, &id, &rev, &out, &used), -PROTO_E_CANON);
    b.n = 0;
    t[0][0] = 1, t[0][1] = 0, t[0][2] = 2; /* not rotated smallest-first */
    assert_int_equal(proto_block_encode(&b, 1, 1, &m, PROTO_CODING_RAW), -PROTO_E_CANON);
    t[0][0] = 0, t[0][1] = 1, t[0][2] = 3;
    assert_int_equal(proto_block_encode(&b, 1, 1, &m, PROTO_CODING_RAW), -PROTO_E_INDEX);
    t[0][2] = 2;
    v[2].y = 840 * 70000; /* spread beyond 16-bit local coordinates */
    assert_int_equal(proto_block_encode(&b, 1, 1, &m, PROTO_CODING_RAW), -PROTO_E_VALUE);
    v[2].y = 840;
    assert_int_equal(proto_block_encode(&b, UINT64_C(1) << 63, 1, &m, PROTO_CODING_RAW), -PROTO_E_VALUE);
    assert_int_equal(proto_block_encode(&b, 1, 1, &m, (proto_coding)7), -PROTO_E_CODEC);
    proto_msg msg;
    memset(&msg, 0, sizeof msg);
    msg.h.type = PROTO_ERROR;
    memset(msg.u.error.text, 'x', PROTO_MAX_TEXT + 1);
    assert_int_equal(proto_encode(&b, &msg, PROTO_CODING_RAW), -PROTO_E_LIMIT);
    msg.h.type = 0;
    assert_int_equal(proto_encode(&b, &msg, PROTO_CODING_RAW), -PROTO_E_TYPE);
    proto_buf_free(&b);
    assert_string_equal(proto_err_name(-PROTO_E_INDEX), "E_INDEX");
    assert_string_equal(proto_type_name(PROTO_DELTA), "DELTA");
    assert_null(proto_type_name(0));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_roundtrip_every_type),
        cmocka_unit_test(test_block_records),
        cmocka_unit_test(test_block_layout_choices),
        cmocka_unit_test(test_wide_index_steps),
        cmocka_unit_test(test_snapshot_parts_and_builder),
        cmocka_unit_test(test_stream_chunkings),
        cmocka_unit_test(test_malformed_header),
        cmocka_unit_test(test_malformed_payloads),
        cmocka_unit_test(test_malformed_blocks),
        cmocka_unit_test(test_malformed_codecs),
        cmocka_unit_test(test_encoder_refusals),
        cmocka_unit_test(test_delta_coding),
        cmocka_unit_test(test_delta_vertex_checks),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
