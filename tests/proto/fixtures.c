#include "tests/proto/fixtures.h"
#include <inttypes.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <math.h>
#include <string.h>
#include <zstd.h>
#include "base/le.h"
#include "tests/proto/proto_samples.h"
#include "tools/mesh_export.h"

/* ---- building ---- */

static fixture *add(fixture_set *s, const char *name, int error)
{
    fixture *f = realloc(s->f, (size_t)(s->n + 1) * sizeof *f);
    if (!f)
        return NULL;
    s->f = f;
    f = &s->f[s->n++];
    memset(f, 0, sizeof *f);
    snprintf(f->name, sizeof f->name, "%s", name);
    f->error = error;
    return f;
}

/* Append message m (encoded with coding) to f; keep it as expected output when keep. */
static int put(fixture *f, proto_msg *m, proto_coding c, int keep)
{
    if (proto_encode(&f->bytes, m, c))
        return -1;
    if (!keep) {
        proto_msg_free(m);
        return 0;
    }
    proto_msg *x = realloc(f->msgs, (size_t)(f->nmsgs + 1) * sizeof *x);
    if (!x)
        return -1;
    f->msgs = x;
    f->msgs[f->nmsgs++] = *m;   /* takes ownership of the meshes */
    return 0;
}

static int valid(fixture_set *s, const char *name, int type, int variant, proto_coding c)
{
    fixture *f = add(s, name, 0);
    proto_msg m;
    if (!f || sample_message(type, variant, &m))
        return -1;
    m.h.seq = 0;
    return put(f, &m, c, 1);
}

/* A malformed fixture: sample message bytes, then edit() changes them. */
typedef void (*edit_fn)(proto_buf *b);

static int bad(fixture_set *s, const char *name, int err, int type, int variant, edit_fn edit)
{
    fixture *f = add(s, name, err);
    proto_msg m;
    if (!f || sample_message(type, variant, &m))
        return -1;
    m.h.seq = 0;
    if (put(f, &m, PROTO_CODING_RAW, 0))
        return -1;
    edit(&f->bytes);
    return 0;
}

static void fix_len(proto_buf *b) { le_put32(b->p + 8, (uint32_t)(b->n - PROTO_HEADER_SIZE)); }

/* offsets inside a DELTA of sample 0: payload 28 bytes of fields, then the first record */
#define REC0 (PROTO_HEADER_SIZE + 28)
#define BODY0 (REC0 + PROTO_BLOCK_HEADER_SIZE)

static void e_magic(proto_buf *b) { b->p[0] = 'X'; }
static void e_version(proto_buf *b) { b->p[4] = 2; }
static void e_type(proto_buf *b) { b->p[5] = 42; }
/* POSE: u64 t, f64 p[3] at +8, f64 q[4] at +32, str source at +64 */
static void put_f64_at(proto_buf *b, size_t off, double v)
{
    uint64_t u;
    memcpy(&u, &v, 8);
    le_put64(b->p + PROTO_HEADER_SIZE + off, u);
}
static void e_pose_nan(proto_buf *b) { put_f64_at(b, 16, NAN); }
static void e_pose_quat(proto_buf *b) { put_f64_at(b, 56, 0.801); }   /* |q| = 1.0008 */
static void e_pose_v1(proto_buf *b) { b->p[4] = 1; }                  /* POSE is not a version-1 type */
static void e_pose_empty_source(proto_buf *b)
{
    le_put16(b->p + PROTO_HEADER_SIZE + 64, 0);
    b->n = PROTO_HEADER_SIZE + 66;
    fix_len(b);
}
static void e_flags(proto_buf *b) { le_put16(b->p + 6, 0x0100); }
static void e_toobig(proto_buf *b)
{
    le_put32(b->p + 8, PROTO_MAX_MESSAGE + 1);
    b->n = PROTO_HEADER_SIZE;
}
static void e_trunc_header(proto_buf *b) { b->n = 9; }
static void e_trunc_payload(proto_buf *b) { b->n -= 3; }
static void e_short_string(proto_buf *b) { le_put16(b->p + PROTO_HEADER_SIZE + 2, 500); }
static void e_text_limit(proto_buf *b) { le_put16(b->p + PROTO_HEADER_SIZE + 2, PROTO_MAX_TEXT + 1); }
static void e_nul_string(proto_buf *b) { b->p[PROTO_HEADER_SIZE + 5] = 0; }
static void e_trailing(proto_buf *b)
{
    if (!proto_buf_reserve(b, 1))
        b->p[b->n++] = 0;
    fix_len(b);
}
static void e_short_fixed(proto_buf *b)
{
    b->n -= 1;
    fix_len(b);
}
static void e_count_more(proto_buf *b) { le_put32(b->p + REC0 - 4, le_get32(b->p + REC0 - 4) + 1); }
static void e_too_many_blocks(proto_buf *b) { le_put32(b->p + REC0 - 4, PROTO_MAX_BLOCKS + 1); }
static void e_body_len(proto_buf *b) { le_put32(b->p + REC0 + 40, le_get32(b->p + REC0 + 40) + 1000); }
static void e_block_vertices(proto_buf *b) { le_put32(b->p + REC0 + 16, PROTO_MAX_BLOCK_VERTICES + 1); }
static size_t tris0(const proto_buf *b) { return BODY0 + (size_t)le_get32(b->p + REC0 + 16) * 3 * (b->p[REC0 + 39] & 15); }
static void e_index_range(proto_buf *b)
{
    uint32_t nv = le_get32(b->p + REC0 + 16);
    b->p[tris0(b) + 1] = (uint8_t)(nv + 3);
}
static void e_degenerate(proto_buf *b) { b->p[tris0(b) + 2] = b->p[tris0(b) + 1]; }
static void e_zero_delta(proto_buf *b) { b->p[tris0(b) + 1] = 0; }
static void e_vertex_order(proto_buf *b)
{
    uint8_t t[3];
    memcpy(t, b->p + BODY0, 3);
    memcpy(b->p + BODY0, b->p + BODY0 + 3, 3);
    memcpy(b->p + BODY0 + 3, t, 3);
}
static void e_den(proto_buf *b) { le_put16(b->p + REC0 + 36, 9); }
static void e_den_not_smallest(proto_buf *b)
{
    /* den and every local coordinate doubled: the same keys, but den / 2 would do */
    uint32_t nv = le_get32(b->p + REC0 + 16);
    le_put16(b->p + REC0 + 36, (uint16_t)(2 * le_get16(b->p + REC0 + 36)));
    for (uint32_t i = 0; i < 3 * nv; i++)
        b->p[BODY0 + i] = (uint8_t)(2 * b->p[BODY0 + i]);
}
static void e_coding(proto_buf *b) { b->p[REC0 + 38] = 7; }
static void e_width(proto_buf *b) { b->p[REC0 + 39] = 0x14; } /* coordinate width 4 */
static void e_id_bit63(proto_buf *b) { b->p[REC0 + 7] |= 0x80; }
static void e_origin(proto_buf *b)
{
    /* same keys from one lattice unit lower in x: not floor(min key) */
    uint32_t nv = le_get32(b->p + REC0 + 16);
    int q = VKEY_DEN / le_get16(b->p + REC0 + 36);
    le_put32(b->p + REC0 + 24, le_get32(b->p + REC0 + 24) - 1);
    for (uint32_t i = 0; i < nv; i++)
        b->p[BODY0 + 3 * i] = (uint8_t)(b->p[BODY0 + 3 * i] + VKEY_DEN / q);
}
static void e_removal_fields(proto_buf *b)
{
    /* the last record of the sample DELTA is a removal */
    b->p[b->n - PROTO_BLOCK_HEADER_SIZE + 38] = 1;
}
static void e_ids_order(proto_buf *b)
{
    /* the removal's id (the largest) becomes 0: below the first record's */
    le_put64(b->p + b->n - PROTO_BLOCK_HEADER_SIZE, 0);
}
static void e_base_seq(proto_buf *b) { le_put64(b->p + PROTO_HEADER_SIZE + 8, 12); }
static void e_stats_key(proto_buf *b) { b->p[PROTO_HEADER_SIZE + 3] = '-'; }
static void e_stats_count(proto_buf *b) { le_put16(b->p + PROTO_HEADER_SIZE, PROTO_MAX_STATS + 1); }
static void e_welcome_lattice(proto_buf *b) { b->p[PROTO_HEADER_SIZE + 2] = 5; }
static void e_welcome_nan(proto_buf *b) { le_put64(b->p + PROTO_HEADER_SIZE + 32, UINT64_C(0x7ff8000000000000)); }
static void e_hello_versions(proto_buf *b) { le_put16(b->p + PROTO_HEADER_SIZE, 2); le_put16(b->p + PROTO_HEADER_SIZE + 2, 1); }
static void e_subscribe_box(proto_buf *b)
{
    /* lo.x above hi.x */
    uint64_t lo = le_get64(b->p + PROTO_HEADER_SIZE + 8);
    le_put64(b->p + PROTO_HEADER_SIZE + 8, le_get64(b->p + PROTO_HEADER_SIZE + 32));
    le_put64(b->p + PROTO_HEADER_SIZE + 32, lo);
}
static void e_snapshot_part(proto_buf *b) { le_put32(b->p + PROTO_HEADER_SIZE + 16, 1); }
static void e_codec_body(proto_buf *b) { b->p[BODY0 + 4] ^= 0xFF; }      /* meshopt: vertex stream tag */
static void e_zstd_body(proto_buf *b) { b->p[BODY0] ^= 0xFF; }           /* zstd: frame magic */
static void e_seq(proto_buf *b) { le_put32(b->p + 12, 5); }

/* delta: the first record's content with extra bytes after its last triangle, recompressed (a
 * well-formed zstd frame whose content is longer than its mesh: E_CODEC after decompression) */
/* The first delta record's content decompressed, changed by ed (which may grow it by up to 8
 * bytes: c has room), recompressed in place, the lengths fixed. */
typedef size_t (*content_fn)(uint8_t *c, size_t n);

static void delta_content_edit(proto_buf *b, content_fn ed)
{
    uint32_t bl = le_get32(b->p + REC0 + 40);
    unsigned long long cs = ZSTD_getFrameContentSize(b->p + BODY0, bl);
    uint8_t *c = malloc((size_t)cs + 8), *z = NULL;
    if (!c || ZSTD_isError(ZSTD_decompress(c, (size_t)cs, b->p + BODY0, bl)))
        goto out;
    size_t n = ed(c, (size_t)cs), cap = ZSTD_compressBound(n);
    z = malloc(cap);
    size_t zl = z ? ZSTD_compress(z, cap, c, n, 1) : 0;
    if (!z || ZSTD_isError(zl) || proto_buf_reserve(b, zl))
        goto out;
    memmove(b->p + BODY0 + zl, b->p + BODY0 + bl, b->n - BODY0 - bl);
    memcpy(b->p + BODY0, z, zl);
    b->n = b->n - bl + zl;
    le_put32(b->p + REC0 + 40, (uint32_t)zl);
    proto_header h;
    (void)proto_header_parse(b->p, &h);
    h.length = (uint32_t)(b->n - PROTO_HEADER_SIZE);
    proto_header_write(b->p, &h);
out:
    free(c);
    free(z);
}

/* Content bytes after the last triangle. */
static size_t c_trailing(uint8_t *c, size_t n)
{
    c[n] = 1;
    c[n + 1] = 1;
    return n + 2;
}

/* The first varint (the first vertex's x step) replaced by the k bytes of r. */
static size_t first_varint_as(uint8_t *c, size_t n, const uint8_t *r, size_t k)
{
    size_t l = 1;
    while (l < n && (c[l - 1] & 0x80))
        l++;
    memmove(c + k, c + l, n - l);
    memcpy(c, r, k);
    return n - l + k;
}

/* ... as a two-byte form of its value with a zero last byte (not the shortest): E_CODEC */
static size_t c_not_shortest(uint8_t *c, size_t n)
{
    const uint8_t r[2] = {(uint8_t)(c[0] | 0x80), 0};
    return c[0] & 0x80 ? n : first_varint_as(c, n, r, 2); /* (a one-byte step in the sample) */
}

/* ... as a four-byte varint: E_CODEC */
static size_t c_varint_long(uint8_t *c, size_t n)
{
    static const uint8_t r[4] = {0x80, 0x80, 0x80, 0x01};
    return first_varint_as(c, n, r, 4);
}

/* ... as the step -1 (zigzag 1) from 0: a local coordinate below 0, E_VALUE */
static size_t c_coord_negative(uint8_t *c, size_t n)
{
    static const uint8_t r[1] = {0x01};
    return first_varint_as(c, n, r, 1);
}

/* ... as the step +65536 (zigzag 131072, three bytes): a local coordinate above 65535, E_VALUE */
static size_t c_coord_over(uint8_t *c, size_t n)
{
    static const uint8_t r[3] = {0x80, 0x80, 0x08};
    return first_varint_as(c, n, r, 3);
}

static void e_delta_trailing(proto_buf *b) { delta_content_edit(b, c_trailing); }
static void e_delta_not_shortest(proto_buf *b) { delta_content_edit(b, c_not_shortest); }
static void e_delta_varint_long(proto_buf *b) { delta_content_edit(b, c_varint_long); }
static void e_delta_coord_negative(proto_buf *b) { delta_content_edit(b, c_coord_negative); }
static void e_delta_coord_over(proto_buf *b) { delta_content_edit(b, c_coord_over); }

static int bad_coded(fixture_set *s, const char *name, int err, proto_coding c, edit_fn edit)
{
    fixture *f = add(s, name, err);
    proto_msg m;
    if (!f || sample_message(PROTO_DELTA, 0, &m))
        return -1;
    m.h.seq = 0;
    if (put(f, &m, c, 0))
        return -1;
    edit(&f->bytes);
    return 0;
}

/* Message totals over the limits, with tiny bodies never reached. */
static int bad_totals(fixture_set *s)
{
    fixture *f = add(s, "bad_total_vertices", PROTO_E_LIMIT);
    if (!f)
        return -1;
    uint32_t n = PROTO_MAX_MSG_VERTICES / PROTO_MAX_BLOCK_VERTICES + 1;
    proto_buf *b = &f->bytes;
    size_t len = 28 + (size_t)n * (PROTO_BLOCK_HEADER_SIZE + 1);
    if (proto_buf_reserve(b, PROTO_HEADER_SIZE + len))
        return -1;
    memset(b->p, 0, PROTO_HEADER_SIZE + len);
    proto_header h = {PROTO_VERSION, PROTO_DELTA, 0, (uint32_t)len, 0};
    proto_header_write(b->p, &h);
    uint8_t *p = b->p + PROTO_HEADER_SIZE;
    le_put64(p + 8, 1);
    le_put64(p + 16, 2);
    le_put32(p + 24, n);
    p += 28;
    for (uint32_t i = 0; i < n; i++, p += PROTO_BLOCK_HEADER_SIZE + 1) {
        le_put64(p, i + 1);
        le_put32(p + 16, PROTO_MAX_BLOCK_VERTICES);
        le_put32(p + 20, 1);
        le_put16(p + 36, 1);
        p[38] = PROTO_CODING_ZSTD;
        p[39] = 0x12;
        le_put32(p + 40, 1);
    }
    b->n = PROTO_HEADER_SIZE + len;
    return 0;
}

/* Undefined codings bits are not an error (docs/protocol.md §10). */
static int hello_undefined_codings(fixture_set *s)
{
    fixture *f = add(s, "hello_codings_undefined_bits", 0);
    proto_msg m;
    if (!f || sample_message(PROTO_HELLO, 0, &m))
        return -1;
    m.h.seq = 0;
    m.u.hello.codings |= 0xffffffe0u;
    return put(f, &m, PROTO_CODING_RAW, 1);
}

/* WELCOME (a rotated, scaled, shifted lattice) then a DELTA: the JSON lists every vertex's
 * world position as libfccmesh computes it, for a second implementation to match bit for bit. */
static int world_transform(fixture_set *s)
{
    fixture *f = add(s, "world_transform", 0);
    proto_msg m;
    if (!f || sample_message(PROTO_WELCOME, 0, &m))
        return -1;
    m.h.seq = 0;
    m.u.welcome.xf.t[1] = 0.3;
    m.u.welcome.xf.t[2] = 1.0 / 3.0;
    if (put(f, &m, PROTO_CODING_RAW, 1) || sample_message(PROTO_DELTA, 1, &m))
        return -1;
    m.h.seq = 1;
    f->world = 1;
    return put(f, &m, PROTO_CODING_RAW, 1);
}

/* The codings the fixtures cover: those a second implementation (the viewer's decoder) reads.
 * diff (4) names a base the receiver holds; tests/proto/test_proto_diff.c covers it. */
#define FIXTURE_CODINGS (PROTO_CODING_DELTA + 1)

/* A stream of every type, then a good message and garbage: messages before the error count. */
static int streams(fixture_set *s)
{
    for (int c = 0; c < FIXTURE_CODINGS; c++) {
        char name[64];
        snprintf(name, sizeof name, "stream_%s", proto_coding_name(c));
        fixture *f = add(s, name, 0);
        if (!f)
            return -1;
        uint32_t seq = 0;
        for (int type = PROTO_HELLO; type <= PROTO_TYPE_MAX; type++) {
            proto_msg m;
            if (sample_message(type, c, &m))
                return -1;
            m.h.seq = seq++;
            if (put(f, &m, (proto_coding)c, 1))
                return -1;
        }
    }
    fixture *f = add(s, "stream_then_garbage", PROTO_E_MAGIC);
    proto_msg m;
    if (!f || sample_message(PROTO_PING, 0, &m))
        return -1;
    m.h.seq = 0;
    if (put(f, &m, PROTO_CODING_RAW, 1) || proto_buf_reserve(&f->bytes, 8))
        return -1;
    memcpy(f->bytes.p + f->bytes.n, "GARBAGE!", 8);
    f->bytes.n += 8;
    f = add(s, "stream_then_truncated", PROTO_E_TRUNCATED);
    if (!f || sample_message(PROTO_PING, 0, &m))
        return -1;
    m.h.seq = 0;
    if (put(f, &m, PROTO_CODING_RAW, 1) || sample_message(PROTO_DELTA, 1, &m))
        return -1;
    m.h.seq = 1;
    size_t at = f->bytes.n;
    if (put(f, &m, PROTO_CODING_RAW, 0))
        return -1;
    f->bytes.n = at + (f->bytes.n - at) / 2;
    return 0;
}

int fixtures_build(fixture_set *s)
{
    memset(s, 0, sizeof *s);
    static const char *tn[] = {NULL, "hello", "welcome", "subscribe", "snapshot", "delta", "resync",
                               "stats", "ping", "pong", "error", "bye", "pose"};
    int r = 0;
    for (int type = PROTO_HELLO; type <= PROTO_TYPE_MAX && !r; type++) {
        char name[64];
        if (type == PROTO_SNAPSHOT || type == PROTO_DELTA) {
            for (int c = 0; c < FIXTURE_CODINGS && !r; c++)
                for (int v = 0; v < SAMPLE_SPEC_COUNT && !r; v++) {
                    snprintf(name, sizeof name, "%s_s%d_%s", tn[type], v, proto_coding_name(c));
                    r = valid(s, name, type, v, (proto_coding)c);
                }
        } else {
            snprintf(name, sizeof name, "%s", tn[type]);
            r = valid(s, name, type, 0, PROTO_CODING_RAW);
        }
    }
    if (!r)
        r = valid(s, "subscribe_world", PROTO_SUBSCRIBE, 1, PROTO_CODING_RAW);
    if (!r)
        r = valid(s, "hello_no_token", PROTO_HELLO, 1, PROTO_CODING_RAW);
    if (!r)
        r = hello_undefined_codings(s);
    if (!r)
        r = world_transform(s);
    struct {
        const char *name;
        int err, type;
        edit_fn edit;
    } B[] = {
        {"bad_magic", PROTO_E_MAGIC, PROTO_PING, e_magic},
        {"bad_version", PROTO_E_VERSION, PROTO_PING, e_version},
        {"bad_type", PROTO_E_TYPE, PROTO_PING, e_type},
        {"bad_flags", PROTO_E_FLAGS, PROTO_PING, e_flags},
        {"bad_oversize_length", PROTO_E_TOOBIG, PROTO_PING, e_toobig},
        {"bad_truncated_header", PROTO_E_TRUNCATED, PROTO_PING, e_trunc_header},
        {"bad_truncated_payload", PROTO_E_TRUNCATED, PROTO_DELTA, e_trunc_payload},
        {"bad_string_past_end", PROTO_E_LENGTH, PROTO_ERROR, e_short_string},
        {"bad_string_limit", PROTO_E_LIMIT, PROTO_ERROR, e_text_limit},
        {"bad_string_nul", PROTO_E_VALUE, PROTO_ERROR, e_nul_string},
        {"bad_trailing_byte", PROTO_E_LENGTH, PROTO_PING, e_trailing},
        {"bad_short_fixed", PROTO_E_LENGTH, PROTO_RESYNC, e_short_fixed},
        {"bad_block_count", PROTO_E_LENGTH, PROTO_DELTA, e_count_more},
        {"bad_too_many_blocks", PROTO_E_LIMIT, PROTO_DELTA, e_too_many_blocks},
        {"bad_body_len", PROTO_E_LENGTH, PROTO_DELTA, e_body_len},
        {"bad_block_vertices", PROTO_E_LIMIT, PROTO_DELTA, e_block_vertices},
        {"bad_index_range", PROTO_E_INDEX, PROTO_DELTA, e_index_range},
        {"bad_degenerate", PROTO_E_INDEX, PROTO_DELTA, e_degenerate},
        {"bad_zero_index_step", PROTO_E_INDEX, PROTO_DELTA, e_zero_delta},
        {"bad_vertex_order", PROTO_E_CANON, PROTO_DELTA, e_vertex_order},
        {"bad_den", PROTO_E_VALUE, PROTO_DELTA, e_den},
        {"bad_den_not_smallest", PROTO_E_CANON, PROTO_DELTA, e_den_not_smallest},
        {"bad_coding", PROTO_E_CODEC, PROTO_DELTA, e_coding},
        {"bad_width", PROTO_E_VALUE, PROTO_DELTA, e_width},
        {"bad_id_bit63", PROTO_E_VALUE, PROTO_DELTA, e_id_bit63},
        {"bad_origin_not_floor", PROTO_E_CANON, PROTO_DELTA, e_origin},
        {"bad_removal_fields", PROTO_E_CANON, PROTO_DELTA, e_removal_fields},
        {"bad_ids_order", PROTO_E_CANON, PROTO_DELTA, e_ids_order},
        {"bad_delta_base", PROTO_E_VALUE, PROTO_DELTA, e_base_seq},
        {"bad_snapshot_part", PROTO_E_VALUE, PROTO_SNAPSHOT, e_snapshot_part},
        {"bad_stats_key", PROTO_E_VALUE, PROTO_STATS, e_stats_key},
        {"bad_stats_count", PROTO_E_LIMIT, PROTO_STATS, e_stats_count},
        {"bad_welcome_lattice", PROTO_E_VALUE, PROTO_WELCOME, e_welcome_lattice},
        {"bad_welcome_nan", PROTO_E_VALUE, PROTO_WELCOME, e_welcome_nan},
        {"bad_hello_versions", PROTO_E_VALUE, PROTO_HELLO, e_hello_versions},
        {"bad_subscribe_box", PROTO_E_VALUE, PROTO_SUBSCRIBE, e_subscribe_box},
        {"bad_seq", PROTO_E_SEQ, PROTO_PING, e_seq},
        {"bad_pose_nan", PROTO_E_VALUE, PROTO_POSE, e_pose_nan},
        {"bad_pose_quat_norm", PROTO_E_VALUE, PROTO_POSE, e_pose_quat},
        {"bad_pose_version1", PROTO_E_TYPE, PROTO_POSE, e_pose_v1},
        {"bad_pose_empty_source", PROTO_E_VALUE, PROTO_POSE, e_pose_empty_source},
    };
    for (size_t i = 0; i < sizeof B / sizeof B[0] && !r; i++)
        r = bad(s, B[i].name, B[i].err, B[i].type, 0, B[i].edit);
    static const struct {
        const char *name;
        int err;
        proto_coding coding;
        edit_fn edit;
    } C[] = {
        {"bad_meshopt_body", PROTO_E_CODEC, PROTO_CODING_MESHOPT, e_codec_body},
        {"bad_zstd_body", PROTO_E_CODEC, PROTO_CODING_ZSTD, e_zstd_body},
        {"bad_delta_body", PROTO_E_CODEC, PROTO_CODING_DELTA, e_zstd_body},
        {"bad_delta_trailing", PROTO_E_CODEC, PROTO_CODING_DELTA, e_delta_trailing},
        {"bad_delta_not_shortest", PROTO_E_CODEC, PROTO_CODING_DELTA, e_delta_not_shortest},
        {"bad_delta_varint_long", PROTO_E_CODEC, PROTO_CODING_DELTA, e_delta_varint_long},
        {"bad_delta_coord_negative", PROTO_E_VALUE, PROTO_CODING_DELTA, e_delta_coord_negative},
        {"bad_delta_coord_over", PROTO_E_VALUE, PROTO_CODING_DELTA, e_delta_coord_over},
    };
    for (size_t i = 0; i < sizeof C / sizeof C[0] && !r; i++)
        r = bad_coded(s, C[i].name, C[i].err, C[i].coding, C[i].edit);
    if (!r)
        r = bad_totals(s);
    if (!r)
        r = streams(s);
    if (r)
        fixtures_free(s);
    return r;
}

void fixtures_free(fixture_set *s)
{
    for (int i = 0; i < s->n; i++) {
        proto_buf_free(&s->f[i].bytes);
        for (int j = 0; j < s->f[i].nmsgs; j++)
            proto_msg_free(&s->f[i].msgs[j]);
        free(s->f[i].msgs);
    }
    free(s->f);
    memset(s, 0, sizeof *s);
}

/* ---- JSON ---- */

typedef struct sb { char *p; size_t n, cap; int oom; } sb;

static void sbf(sb *s, const char *fmt, ...)
{
    va_list ap;
    for (;;) {
        va_start(ap, fmt);
        int k = vsnprintf(s->p ? s->p + s->n : NULL, s->p ? s->cap - s->n : 0, fmt, ap);
        va_end(ap);
        if (k < 0) {
            s->oom = 1;
            return;
        }
        if (s->p && (size_t)k < s->cap - s->n) {
            s->n += (size_t)k;
            return;
        }
        size_t cap = s->cap ? s->cap * 2 : 4096;
        while (cap < s->n + (size_t)k + 1)
            cap *= 2;
        char *q = realloc(s->p, cap);
        if (!q) {
            s->oom = 1;
            return;
        }
        s->p = q;
        s->cap = cap;
    }
}

static void str(sb *s, const char *x)
{
    sbf(s, "\"");
    for (; *x; x++) {
        unsigned char c = (unsigned char)*x;
        if (c == '"' || c == '\\')
            sbf(s, "\\%c", c);
        else if (c < 0x20)
            sbf(s, "\\u%04x", c);
        else
            sbf(s, "%c", c);
    }
    sbf(s, "\"");
}

static void u64s(sb *s, uint64_t v) { sbf(s, "\"%" PRIu64 "\"", v); }

static void f64s(sb *s, double d) { sbf(s, "%.17g", d); }

static void msg_json(sb *s, const proto_msg *m)
{
    sbf(s, "{\"type\": \"%s\", \"flags\": %u, \"seq\": %u", proto_type_name(m->h.type), m->h.flags, m->h.seq);
    switch (m->h.type) {
    case PROTO_HELLO:
        sbf(s, ", \"version_min\": %u, \"version_max\": %u, \"codings\": %u, \"token\": ", m->u.hello.version_min,
            m->u.hello.version_max, m->u.hello.codings);
        str(s, m->u.hello.token);
        sbf(s, ", \"name\": ");
        str(s, m->u.hello.name);
        break;
    case PROTO_WELCOME: {
        const proto_welcome *w = &m->u.welcome;
        sbf(s, ", \"version\": %u, \"lattice\": \"%s\", \"coding\": \"%s\", \"block_log2\": %u, \"vkey_den\": %u",
            w->version, lattice_name((lattice_kind)w->lattice), proto_coding_name(w->coding), w->block_log2,
            w->vkey_den);
        sbf(s, ", \"epoch\": ");
        u64s(s, w->epoch);
        sbf(s, ", \"delta_seq\": ");
        u64s(s, w->seq);
        sbf(s, ", \"s\": ");
        f64s(s, w->xf.s);
        sbf(s, ", \"R\": [");
        for (int i = 0; i < 9; i++) {
            sbf(s, i ? ", " : "");
            f64s(s, w->xf.R[i]);
        }
        sbf(s, "], \"t\": [");
        for (int i = 0; i < 3; i++) {
            sbf(s, i ? ", " : "");
            f64s(s, w->xf.t[i]);
        }
        sbf(s, "], \"method\": ");
        str(s, w->method);
        sbf(s, ", \"units\": ");
        str(s, w->units);
        sbf(s, ", \"name\": ");
        str(s, w->name);
        break;
    }
    case PROTO_SUBSCRIBE:
        sbf(s, ", \"frame\": %u, \"lo\": [", m->u.subscribe.frame);
        for (int i = 0; i < 3; i++) {
            sbf(s, i ? ", " : "");
            f64s(s, m->u.subscribe.lo[i]);
        }
        sbf(s, "], \"hi\": [");
        for (int i = 0; i < 3; i++) {
            sbf(s, i ? ", " : "");
            f64s(s, m->u.subscribe.hi[i]);
        }
        sbf(s, "]");
        break;
    case PROTO_SNAPSHOT:
    case PROTO_DELTA: {
        const proto_blocks *b = &m->u.blocks;
        sbf(s, ", \"epoch\": ");
        u64s(s, b->d.epoch);
        sbf(s, ", \"delta_seq\": ");
        u64s(s, b->d.seq);
        if (m->h.type == PROTO_DELTA) {
            sbf(s, ", \"base_seq\": ");
            u64s(s, b->base_seq);
        } else {
            sbf(s, ", \"part\": %u", b->part);
        }
        sbf(s, ", \"blocks\": [");
        for (size_t i = 0; i < b->d.n; i++) {
            const block_update *u = &b->d.u[i];
            int bc[3];
            block_id_unpack(u->id, bc);
            sbf(s, "%s\n  {\"id\": \"%016" PRIx64 "\", \"block\": [%d, %d, %d], \"revision\": ", i ? "," : "", u->id,
                bc[0], bc[1], bc[2]);
            u64s(s, u->revision);
            sbf(s, ", \"vertices\": [");
            for (uint32_t k = 0; k < u->m.nv; k++)
                sbf(s, "%s[%d, %d, %d]", k ? ", " : "", u->m.v[k].x, u->m.v[k].y, u->m.v[k].z);
            sbf(s, "], \"triangles\": [");
            for (uint32_t k = 0; k < u->m.nt; k++)
                sbf(s, "%s[%u, %u, %u]", k ? ", " : "", u->m.t[k][0], u->m.t[k][1], u->m.t[k][2]);
            sbf(s, "]}");
        }
        sbf(s, "]");
        break;
    }
    case PROTO_RESYNC:
        sbf(s, ", \"epoch\": ");
        u64s(s, m->u.resync.epoch);
        sbf(s, ", \"delta_seq\": ");
        u64s(s, m->u.resync.seq);
        break;
    case PROTO_STATS:
        sbf(s, ", \"entries\": [");
        for (unsigned i = 0; i < m->u.stats.n; i++) {
            const proto_stat *e = &m->u.stats.e[i];
            sbf(s, "%s{\"key\": ", i ? ", " : "");
            str(s, e->key);
            if (e->kind == PROTO_STAT_U64) {
                sbf(s, ", \"kind\": \"u64\", \"value\": ");
                u64s(s, e->v.u);
            } else {
                sbf(s, ", \"kind\": \"f64\", \"value\": ");
                f64s(s, e->v.f);
            }
            sbf(s, "}");
        }
        sbf(s, "]");
        break;
    case PROTO_PING:
    case PROTO_PONG:
        sbf(s, ", \"nonce\": ");
        u64s(s, m->u.ping.nonce);
        sbf(s, ", \"time_ns\": ");
        u64s(s, m->u.ping.time_ns);
        break;
    case PROTO_ERROR:
    case PROTO_BYE:
        sbf(s, ", \"code\": %u, \"text\": ", m->u.error.code);
        str(s, m->u.error.text);
        break;
    case PROTO_POSE:
        sbf(s, ", \"timestamp_ns\": ");
        u64s(s, m->u.pose.timestamp_ns);
        sbf(s, ", \"p\": [");
        for (int i = 0; i < 3; i++) {
            sbf(s, i ? ", " : "");
            f64s(s, m->u.pose.p[i]);
        }
        sbf(s, "], \"q\": [");
        for (int i = 0; i < 4; i++) {
            sbf(s, i ? ", " : "");
            f64s(s, m->u.pose.q[i]);
        }
        sbf(s, "], \"source\": ");
        str(s, m->u.pose.source);
        break;
    }
    sbf(s, "}");
}

char *fixture_json(const fixture *f)
{
    sb s = {0};
    sbf(&s, "{\"name\": \"%s\", \"file\": \"%s.bin\", \"bytes\": %zu, ", f->name, f->name, f->bytes.n);
    if (f->error)
        sbf(&s, "\"error\": \"%s\", \"error_code\": %d, ", proto_err_name(f->error), f->error);
    else
        sbf(&s, "\"error\": null, \"error_code\": 0, ");
    sbf(&s, "\"messages\": [");
    for (int i = 0; i < f->nmsgs; i++) {
        sbf(&s, i ? ",\n" : "\n");
        msg_json(&s, &f->msgs[i]);
    }
    sbf(&s, "]");
    if (f->world && f->nmsgs && f->msgs[0].h.type == PROTO_WELCOME) {
        const lattice_xf *xf = &f->msgs[0].u.welcome.xf;
        int first = 1;
        sbf(&s, ", \"world\": [");
        for (int i = 1; i < f->nmsgs; i++) {
            const proto_msg *m = &f->msgs[i];
            if (m->h.type != PROTO_DELTA && m->h.type != PROTO_SNAPSHOT)
                continue;
            for (size_t j = 0; j < m->u.blocks.d.n; j++) {
                const mesh *bm = &m->u.blocks.d.u[j].m;
                for (uint32_t k = 0; k < bm->nv; k++) {
                    float w[3];
                    uint32_t u[3];
                    double p[3], d[3];
                    uint64_t q[3];
                    mesh_vertex_world(xf, bm->v[k], w);
                    memcpy(u, w, sizeof u);
                    vkey_to_lattice(bm->v[k], p);
                    xf_to_world(xf, p, d);
                    memcpy(q, d, sizeof q);
                    sbf(&s, "%s[\"%08x\", \"%08x\", \"%08x\", \"%016" PRIx64 "\", \"%016" PRIx64 "\", \"%016" PRIx64 "\"]",
                        first ? "\n" : ",\n", u[0], u[1], u[2], q[0], q[1], q[2]);
                    first = 0;
                }
            }
        }
        sbf(&s, "]");
    }
    sbf(&s, "}\n");
    if (s.oom) {
        free(s.p);
        return NULL;
    }
    return s.p;
}

static int write_file(const char *dir, const char *name, const void *p, size_t n)
{
    char path[4096];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    FILE *f = fopen(path, "wb");
    if (!f)
        return -1;
    int ok = fwrite(p, 1, n, f) == n;
    return (fclose(f) == 0 && ok) ? 0 : -1;
}

int fixtures_write(const fixture_set *s, const char *dir)
{
    sb idx = {0};
    sbf(&idx, "{\"format\": \"fccmesh protocol fixtures, version %d (docs/protocol.md)\",\n"
              " \"notes\": \"decode each file as one stream, checking header seq from 0; expect the messages in order, then the error (or none; E_TRUNCATED: the stream ends inside a message); "
              "64-bit integers are decimal strings, ids hex; vertices are keys (1/840 lattice units)\",\n"
              " \"fixtures\": [",
        PROTO_VERSION);
    for (int i = 0; i < s->n; i++) {
        const fixture *f = &s->f[i];
        char name[96];
        snprintf(name, sizeof name, "%s.bin", f->name);
        if (write_file(dir, name, f->bytes.p, f->bytes.n))
            return -1;
        char *j = fixture_json(f);
        snprintf(name, sizeof name, "%s.json", f->name);
        if (!j || write_file(dir, name, j, strlen(j))) {
            free(j);
            return -1;
        }
        free(j);
        sbf(&idx, "%s\n  {\"name\": \"%s\", \"error\": ", i ? "," : "", f->name);
        if (f->error)
            sbf(&idx, "\"%s\"}", proto_err_name(f->error));
        else
            sbf(&idx, "null}");
    }
    sbf(&idx, "\n]}\n");
    int r = idx.oom ? -1 : write_file(dir, "index.json", idx.p, idx.n);
    free(idx.p);
    return r;
}
