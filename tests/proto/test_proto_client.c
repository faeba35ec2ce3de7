/* libfccmesh against an in-process fake server: over a socketpair (scripted, one thread) and
 * over TCP loopback and a Unix socket path (a server thread): handshake, snapshot in parts,
 * deltas, a gap -> RESYNC -> snapshot, PING/PONG, STATS, BYE, a bad token, malformed and
 * truncated server output, bad addresses. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <netinet/in.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>
#include "proto/client.h"
#include "tests/proto/proto_samples.h"

typedef struct server {
    int fd;
    uint32_t seq;
    proto_decoder *dec;
} server;

static void srv_send_bytes(server *s, const uint8_t *p, size_t n)
{
    while (n) {
        ssize_t w = send(s->fd, p, n, MSG_NOSIGNAL);
        assert_true(w > 0);
        p += w;
        n -= (size_t)w;
    }
}

static void srv_send(server *s, proto_msg *m, proto_coding c)
{
    proto_buf b = {0};
    m->h.seq = s->seq++;
    assert_int_equal(proto_encode(&b, m, c), 0);
    srv_send_bytes(s, b.p, b.n);
    proto_buf_free(&b);
}

static void srv_recv(server *s, proto_msg *m)
{
    for (;;) {
        uint8_t c;
        const uint8_t *p = &c;
        size_t n = 0;
        int r = proto_decoder_next(s->dec, &p, &n, m);
        if (r == 1)
            return;
        assert_int_equal(r, 0);
        ssize_t got = recv(s->fd, &c, 1, 0);
        assert_int_equal(got, 1);
        p = &c;
        n = 1;
        r = proto_decoder_next(s->dec, &p, &n, m);
        if (r == 1)
            return;
        assert_int_equal(r, 0);
    }
}

static void welcome(proto_msg *m, proto_coding coding)
{
    assert_int_equal(sample_message(PROTO_WELCOME, 0, m), 0);
    m->u.welcome.coding = (uint8_t)coding;
    m->u.welcome.epoch = 5;
    m->u.welcome.seq = 100;
}

/* A fake server on one end of a socket pair (the client's is sv[0]) that has sent its
 * WELCOME in `coding`; the WELCOME waits in the socket until the client reads it. */
static server fake_server(int sv[2], proto_coding coding)
{
    assert_int_equal(socketpair(AF_UNIX, SOCK_STREAM, 0, sv), 0);
    server s = {sv[1], 0, proto_decoder_new(0)};
    proto_msg m;
    welcome(&m, coding);
    srv_send(&s, &m, PROTO_CODING_RAW);
    return s;
}

/* Send d as a snapshot of `parts` messages (epoch 5, at seq). */
static void srv_snapshot(server *s, const mesh_delta *d, uint64_t seq, int parts, proto_coding c)
{
    for (int p = 0; p < parts; p++) {
        proto_buf b = {0};
        proto_mark mk;
        uint16_t fl = (p == 0 ? PROTO_FLAG_BEGIN : 0) | (p == parts - 1 ? PROTO_FLAG_END : 0);
        assert_int_equal(proto_begin_snapshot(&b, &mk, s->seq++, fl, 5, seq, (uint32_t)p), 0);
        for (size_t i = d->n * (size_t)p / (size_t)parts; i < d->n * (size_t)(p + 1) / (size_t)parts; i++)
            assert_int_equal(proto_append_block(&b, &mk, d->u[i].id, d->u[i].revision, &d->u[i].m, c), 0);
        assert_int_equal(proto_finish(&b, &mk), 0);
        srv_send_bytes(s, b.p, b.n);
        proto_buf_free(&b);
    }
}

typedef struct seen {
    int blocks, removed, snap_begin, snap_end, deltas, resyncs, stats, pongs;
    uint64_t pong_nonce;
} seen;

static void on_block(void *u, fccmesh_block_id id, uint64_t rev, const fccmesh_block *m)
{
    seen *s = u;
    s->blocks++;
    s->removed += m == NULL;
}
static void on_snapshot(void *u, int begin, uint64_t e, uint64_t q)
{
    seen *s = u;
    if (begin)
        s->snap_begin++;
    else
        s->snap_end++;
}
static void on_delta(void *u, uint64_t e, uint64_t q, size_t n) { ((seen *)u)->deltas++; }
static void on_resync(void *u, uint64_t e, uint64_t q) { ((seen *)u)->resyncs++; }
static void on_stats(void *u, const fccmesh_stat *e, size_t n) { ((seen *)u)->stats += (int)n; }
static void on_pong(void *u, uint64_t nonce, uint64_t rtt)
{
    ((seen *)u)->pongs++;
    ((seen *)u)->pong_nonce = nonce;
}

static fccmesh_options options(seen *s, const char *token)
{
    fccmesh_options o;
    memset(&o, 0, sizeof o);
    o.token = token;
    o.timeout_ms = 3000;
    o.codings = FCCMESH_CODINGS_ALL;
    o.cb = (fccmesh_callbacks){s, on_block, on_snapshot, on_delta, on_resync, on_stats, on_pong};
    return o;
}

/* The store holds exactly the blocks of d. */
static void assert_store_is(const mesh_store *st, const mesh_delta *d)
{
    size_t live = 0;
    for (size_t i = 0; i < d->n; i++) {
        if (!d->u[i].m.nt)
            continue;
        live++;
        uint64_t rev;
        const mesh *m = mesh_store_find(st, d->u[i].id, &rev);
        assert_non_null(m);
        assert_true(rev == d->u[i].revision);
        assert_true(mesh_equal(m, &d->u[i].m));
    }
    assert_int_equal(mesh_store_count(st), live);
}

/* The public header's view of the store (fccmesh.h only) agrees with the blocks of d, checked
 * with the codec's own types: counts, per-block views, the welded mesh in lattice units. */
static void assert_public_view(const fccmesh_client *c, const mesh_delta *d)
{
    size_t live = 0;
    uint64_t tris = 0;
    for (size_t i = 0; i < d->n; i++)
        if (d->u[i].m.nt) {
            live++;
            tris += d->u[i].m.nt;
        }
    assert_int_equal(fccmesh_block_count(c), live);
    assert_true(fccmesh_triangle_count(c) == tris);
    block_id prev = 0;
    for (size_t i = 0; i < live; i++) {
        fccmesh_block b;
        assert_int_equal(fccmesh_get_block(c, i, &b), 0);
        assert_true(i == 0 || b.id > prev);
        prev = b.id;
        const mesh *m = NULL;
        for (size_t j = 0; j < d->n; j++)
            if (d->u[j].id == b.id)
                m = &d->u[j].m;
        assert_non_null(m);
        assert_int_equal(b.nv, m->nv);
        assert_int_equal(b.nt, m->nt);
        for (uint32_t k = 0; k < m->nv; k++)
            assert_true(b.keys[k].x == m->v[k].x && b.keys[k].y == m->v[k].y && b.keys[k].z == m->v[k].z);
        for (uint32_t k = 0; k < m->nt; k++)
            assert_memory_equal(b.triangles[k], m->t[k], sizeof m->t[k]);
    }
    assert_int_equal(fccmesh_get_block(c, live, &(fccmesh_block){0}), -PROTO_E_VALUE);
    /* the welded union, independently: every block's triangles by key, merged */
    const mesh **parts = calloc(d->n + 1, sizeof *parts);
    size_t np = 0;
    for (size_t i = 0; i < d->n; i++)
        if (d->u[i].m.nt)
            parts[np++] = &d->u[i].m;
    mesh u = {0};
    assert_int_equal(mesh_merge(&u, parts, np), 0);
    free(parts);
    fccmesh_mesh w;
    assert_int_equal(fccmesh_get_mesh(c, 0, &w), 0);
    assert_int_equal(w.nv, u.nv);
    assert_int_equal(w.nt, u.nt);
    assert_int_equal(fccmesh_vertex_count(c), u.nv);
    for (uint32_t k = 0; k < u.nv; k++) {
        assert_true(w.vertices[3 * k] == (float)((double)u.v[k].x / VKEY_DEN));
        assert_true(w.vertices[3 * k + 1] == (float)((double)u.v[k].y / VKEY_DEN));
        assert_true(w.vertices[3 * k + 2] == (float)((double)u.v[k].z / VKEY_DEN));
    }
    assert_memory_equal(w.triangles, u.t, (size_t)u.nt * 3 * sizeof(uint32_t));
    fccmesh_mesh_free(&w);
    mesh_free(&u);
}

static void poll_until(fccmesh_client *c, int *counter, int want)
{
    for (int i = 0; i < 100 && *counter < want; i++)
        assert_true(fccmesh_poll(c, 100) >= 0);
    assert_int_equal(*counter, want);
}

/* The client answers what it was just sent with its first RESYNC (epoch 5, at seq) and waits
 * for a snapshot. */
static void expect_resync(fccmesh_client *c, server *s, seen *sn, uint64_t seq)
{
    proto_msg m;
    poll_until(c, &sn->resyncs, 1);
    srv_recv(s, &m);
    assert_int_equal(m.h.type, PROTO_RESYNC);
    assert_true(m.u.resync.epoch == 5 && m.u.resync.seq == seq);
    assert_int_equal(fccmesh_get_state(c), FCCMESH_WAIT_SNAPSHOT);
}

static void test_session_over_socketpair(void **st)
{
    (void)st;
    for (int coding = 0; coding < PROTO_CODING_COUNT; coding++) {
        int sv[2];
        server s = fake_server(sv, (proto_coding)coding);
        proto_decoder_check_seq(s.dec, 0);
        proto_msg m;
        seen sn = {0};
        fccmesh_options o = options(&sn, "T0k3n");
        fccmesh_client *c;
        assert_int_equal(fccmesh_attach(sv[0], &o, &c), 0);
        assert_int_equal(fccmesh_get_state(c), FCCMESH_WAIT_SNAPSHOT);
        assert_string_equal(fccmesh_welcome(c)->method, "rd");
        srv_recv(&s, &m);
        assert_int_equal(m.h.type, PROTO_HELLO);
        assert_string_equal(m.u.hello.token, "T0k3n");
        assert_int_equal(m.u.hello.version_min, PROTO_VERSION_MIN);
        assert_int_equal(m.u.hello.version_max, PROTO_VERSION_MAX);
        assert_true(m.u.hello.codings & (1u << coding));

        /* snapshot in three parts */
        mesh_delta d = {0};
        assert_int_equal(sample_blocks(&SAMPLE_SPECS[1], 1, &d), 0);
        srv_snapshot(&s, &d, 100, 3, (proto_coding)coding);
        assert_int_equal(fccmesh_wait_live(c, 3000), 0);
        assert_int_equal(sn.snap_begin, 1);
        assert_int_equal(sn.snap_end, 1);
        assert_int_equal(sn.blocks, (int)d.n);
        assert_store_is(fccmesh_store(c), &d);
        assert_public_view(c, &d);
        assert_int_equal(fccmesh_wait_idle(c, 30, 2000), 0);

        /* a delta: replace block 0, remove block 1 */
        mesh_delta other = {0};
        assert_int_equal(sample_blocks(&SAMPLE_SPECS[0], 1, &other), 0);
        mesh_free(&d.u[0].m);
        assert_int_equal(mesh_copy(&d.u[0].m, &other.u[0].m), 0);
        d.u[0].revision = 2;
        mesh_free(&d.u[1].m);
        d.u[1].revision = 2;
        proto_buf b = {0};
        proto_mark mk;
        assert_int_equal(proto_begin_delta(&b, &mk, s.seq++, 5, 100, 101), 0);
        for (int i = 0; i < 2; i++)
            assert_int_equal(proto_append_block(&b, &mk, d.u[i].id, 2, &d.u[i].m, (proto_coding)coding), 0);
        assert_int_equal(proto_finish(&b, &mk), 0);
        srv_send_bytes(&s, b.p, b.n);
        poll_until(c, &sn.deltas, 1);
        assert_int_equal(sn.removed, 1);
        assert_store_is(fccmesh_store(c), &d);
        uint64_t ep, sq;
        fccmesh_position(c, &ep, &sq);
        assert_true(ep == 5 && sq == 101);

        /* a gap: base 105 while the client holds 101 -> RESYNC, later deltas ignored */
        b.n = 0;
        assert_int_equal(proto_begin_delta(&b, &mk, s.seq++, 5, 105, 106), 0);
        assert_int_equal(proto_append_block(&b, &mk, d.u[0].id, 9, NULL, (proto_coding)coding), 0);
        assert_int_equal(proto_finish(&b, &mk), 0);
        srv_send_bytes(&s, b.p, b.n);
        expect_resync(c, &s, &sn, 101);
        b.n = 0;
        assert_int_equal(proto_begin_delta(&b, &mk, s.seq++, 5, 106, 107), 0);
        assert_int_equal(proto_append_block(&b, &mk, d.u[0].id, 10, NULL, (proto_coding)coding), 0);
        assert_int_equal(proto_finish(&b, &mk), 0);
        srv_send_bytes(&s, b.p, b.n);
        proto_buf_free(&b);
        mesh_delta_free(&d);
        assert_int_equal(sample_blocks(&SAMPLE_SPECS[3], 7, &d), 0);
        srv_snapshot(&s, &d, 107, 1, (proto_coding)coding);
        poll_until(c, &sn.snap_end, 2);
        assert_int_equal(fccmesh_get_state(c), FCCMESH_LIVE);
        assert_int_equal(sn.deltas, 1);
        assert_store_is(fccmesh_store(c), &d);

        /* PING from the server is answered; the client's PING gets our PONG */
        memset(&m, 0, sizeof m);
        m.h.type = PROTO_PING;
        m.u.ping.nonce = 77;
        srv_send(&s, &m, PROTO_CODING_RAW);
        assert_int_equal(fccmesh_poll(c, 1000), 0);   /* handled, but no mesh progress */
        srv_recv(&s, &m);
        assert_int_equal(m.h.type, PROTO_PONG);
        assert_true(m.u.ping.nonce == 77);
        assert_int_equal(fccmesh_ping(c, 1234), 0);
        srv_recv(&s, &m);
        assert_int_equal(m.h.type, PROTO_PING);
        m.h.type = PROTO_PONG;
        srv_send(&s, &m, PROTO_CODING_RAW);
        poll_until(c, &sn.pongs, 1);
        assert_true(sn.pong_nonce == 1234);

        /* STATS on request */
        assert_int_equal(fccmesh_request_stats(c), 0);
        srv_recv(&s, &m);
        assert_int_equal(m.h.type, PROTO_STATS);
        assert_int_equal(m.u.stats.n, 0);
        assert_int_equal(sample_message(PROTO_STATS, 0, &m), 0);
        srv_send(&s, &m, PROTO_CODING_RAW);
        poll_until(c, &sn.stats, 8);
        {
            fccmesh_stat e[PROTO_MAX_STATS];
            size_t ne = fccmesh_get_stats(c, e, PROTO_MAX_STATS);
            assert_int_equal(ne, m.u.stats.n);
            for (size_t i = 0; i < ne; i++) {
                assert_string_equal(e[i].key, m.u.stats.e[i].key);
                assert_int_equal(e[i].is_f64, m.u.stats.e[i].kind == PROTO_STAT_F64);
                if (e[i].is_f64)
                    assert_true(e[i].f64 == m.u.stats.e[i].v.f);
                else
                    assert_true(e[i].u64 == m.u.stats.e[i].v.u);
            }
            fccmesh_counters k;
            fccmesh_get_counters(c, &k);
            assert_true(k.stats == 1);
        }

        /* BYE closes the session; the next poll says so */
        memset(&m, 0, sizeof m);
        m.h.type = PROTO_BYE;
        m.u.error.code = 1;
        strcpy(m.u.error.text, "shutting down");
        srv_send(&s, &m, PROTO_CODING_RAW);
        for (int i = 0; i < 50 && fccmesh_get_state(c) != FCCMESH_CLOSED; i++)
            fccmesh_poll(c, 100);
        assert_int_equal(fccmesh_get_state(c), FCCMESH_CLOSED);
        assert_string_equal(fccmesh_error_text(c), "shutting down");
        assert_int_equal(fccmesh_poll(c, 0), -PROTO_E_IO);
        fccmesh_counters n;
        fccmesh_get_counters(c, &n);
        assert_true(n.snapshots == 2 && n.deltas == 1 && n.resyncs == 1);
        fccmesh_close(c);
        mesh_delta_free(&d);
        mesh_delta_free(&other);
        proto_decoder_free(s.dec);
        close(sv[1]);
    }
}

/* Diff coding: a live DELTA's records are edits of the blocks the client holds; one naming a
 * revision the client does not hold makes it resync (not fail), and nothing of it is applied. */
static void test_diff_deltas(void **st)
{
    (void)st;
    int sv[2];
    server s = fake_server(sv, PROTO_CODING_DIFF);
    proto_msg m;
    seen sn = {0};
    fccmesh_options o = options(&sn, NULL);
    fccmesh_client *c;
    assert_int_equal(fccmesh_attach(sv[0], &o, &c), 0);
    srv_recv(&s, &m);
    assert_int_equal(m.h.type, PROTO_HELLO);
    assert_true(m.u.hello.codings & (1u << PROTO_CODING_DIFF));
    mesh_delta d = {0};
    assert_int_equal(sample_blocks(&SAMPLE_SPECS[1], 1, &d), 0);
    assert_true(d.n >= 2);
    srv_snapshot(&s, &d, 100, 1, PROTO_CODING_DIFF);
    assert_int_equal(fccmesh_wait_live(c, 3000), 0);
    /* block 0 without every fifth triangle, as an edit of revision 1 */
    tri_soup soup = {0};
    const mesh *b0 = &d.u[0].m;
    for (uint32_t i = 0; i < b0->nt; i++)
        if (i % 5)
            assert_int_equal(soup_push(&soup, b0->v[b0->t[i][0]], b0->v[b0->t[i][1]], b0->v[b0->t[i][2]]), 0);
    mesh edited;
    assert_int_equal(mesh_from_soup(&edited, &soup), 0);
    soup_free(&soup);
    proto_buf r = {0}, b = {0};
    assert_int_equal(proto_block_encode_diff(&r, d.u[0].id, 2, &edited, 1, b0), 0);
    uint64_t want;
    assert_int_equal(proto_block_base(r.p, r.n, &want), 0);
    assert_int_equal(want, 1);
    proto_mark mk;
    assert_int_equal(proto_begin_delta(&b, &mk, s.seq++, 5, 100, 101), 0);
    assert_int_equal(proto_append_record(&b, &mk, r.p, r.n), 0);
    assert_int_equal(proto_finish(&b, &mk), 0);
    srv_send_bytes(&s, b.p, b.n);
    poll_until(c, &sn.deltas, 1);
    mesh_free(&d.u[0].m);
    d.u[0].m = edited;
    d.u[0].revision = 2;
    assert_store_is(fccmesh_store(c), &d);
    /* block 1 edited from revision 7, which the client does not hold (it has 1) */
    proto_buf_free(&r);
    r = (proto_buf){0};
    assert_int_equal(proto_block_encode_diff(&r, d.u[1].id, 9, &d.u[1].m, 7, &d.u[1].m), 0);
    b.n = 0;
    assert_int_equal(proto_begin_delta(&b, &mk, s.seq++, 5, 101, 102), 0);
    assert_int_equal(proto_append_record(&b, &mk, r.p, r.n), 0);
    assert_int_equal(proto_finish(&b, &mk), 0);
    srv_send_bytes(&s, b.p, b.n);
    expect_resync(c, &s, &sn, 101);
    assert_int_equal(sn.deltas, 1);
    assert_store_is(fccmesh_store(c), &d); /* nothing of that DELTA applied */
    proto_buf_free(&r);
    proto_buf_free(&b);
    mesh_delta_free(&d);
    fccmesh_close(c);
    proto_decoder_free(s.dec);
    close(sv[1]);
}

/* codings = 0 offers raw only, as on the wire; undefined bits are not sent. */
static void test_codings_zero_is_raw(void **st)
{
    (void)st;
    const uint32_t asked[] = {0, 0xffffffe0u, FCCMESH_CODINGS_ALL, 1u << FCCMESH_CODING_ZSTD};
    const uint32_t sent[] = {1, 1, 31, 5};
    for (int i = 0; i < 4; i++) {
        int sv[2];
        server s = fake_server(sv, PROTO_CODING_RAW);
        proto_msg m;
        fccmesh_options o = options(NULL, NULL);
        o.codings = asked[i];
        fccmesh_client *c;
        assert_int_equal(fccmesh_attach(sv[0], &o, &c), 0);
        srv_recv(&s, &m);
        assert_int_equal(m.h.type, PROTO_HELLO);
        assert_int_equal(m.u.hello.codings, sent[i]);
        fccmesh_info info;
        fccmesh_get_info(c, &info);
        assert_string_equal(info.method, "rd");
        assert_int_equal(info.coding, 0);
        fccmesh_close(c);
        proto_decoder_free(s.dec);
        close(sv[1]);
    }
}

static void test_bad_token_and_bad_server(void **st)
{
    (void)st;
    /* the server refuses the token */
    int sv[2];
    assert_int_equal(socketpair(AF_UNIX, SOCK_STREAM, 0, sv), 0);
    server s = {sv[1], 0, NULL};
    proto_msg m;
    memset(&m, 0, sizeof m);
    m.h.type = PROTO_ERROR;
    m.u.error.code = PROTO_E_AUTH;
    strcpy(m.u.error.text, "bad token");
    srv_send(&s, &m, PROTO_CODING_RAW);
    fccmesh_client *c = (fccmesh_client *)&s;
    fccmesh_options o = options(NULL, "wrong");
    assert_int_equal(fccmesh_attach(sv[0], &o, &c), -PROTO_E_AUTH);
    assert_null(c);
    close(sv[1]);

    /* the server sends garbage after WELCOME: the client reports the decode error */
    assert_int_equal(socketpair(AF_UNIX, SOCK_STREAM, 0, sv), 0);
    s = (server){sv[1], 0, NULL};
    welcome(&m, PROTO_CODING_RAW);
    srv_send(&s, &m, PROTO_CODING_RAW);
    seen sn = {0};
    o = options(&sn, NULL);
    assert_int_equal(fccmesh_attach(sv[0], &o, &c), 0);
    srv_send_bytes(&s, (const uint8_t *)"HTTP/1.1 200 OK\r\n", 17);
    assert_int_equal(fccmesh_poll(c, 1000), -PROTO_E_MAGIC);
    assert_int_equal(fccmesh_get_state(c), FCCMESH_CLOSED);
    fccmesh_close(c);
    close(sv[1]);

    /* a DELTA before any snapshot is ignored (waiting for one); a coding the client did not
     * offer is refused at WELCOME */
    assert_int_equal(socketpair(AF_UNIX, SOCK_STREAM, 0, sv), 0);
    s = (server){sv[1], 0, NULL};
    welcome(&m, PROTO_CODING_ZSTD);
    srv_send(&s, &m, PROTO_CODING_RAW);
    o = options(&sn, NULL);
    o.codings = 1u << PROTO_CODING_MESHOPT;
    assert_int_equal(fccmesh_attach(sv[0], &o, &c), -PROTO_E_CODEC);
    close(sv[1]);

    /* the server dies inside a message */
    assert_int_equal(socketpair(AF_UNIX, SOCK_STREAM, 0, sv), 0);
    s = (server){sv[1], 0, NULL};
    welcome(&m, PROTO_CODING_RAW);
    srv_send(&s, &m, PROTO_CODING_RAW);
    o = options(&sn, NULL);
    assert_int_equal(fccmesh_attach(sv[0], &o, &c), 0);
    mesh_delta d = {0};
    assert_int_equal(sample_blocks(&SAMPLE_SPECS[1], 1, &d), 0);
    proto_buf b = {0};
    proto_mark mk;
    assert_int_equal(proto_begin_snapshot(&b, &mk, s.seq++, PROTO_FLAG_BEGIN | PROTO_FLAG_END, 5, 1, 0), 0);
    assert_int_equal(proto_append_block(&b, &mk, d.u[0].id, 1, &d.u[0].m, PROTO_CODING_RAW), 0);
    assert_int_equal(proto_finish(&b, &mk), 0);
    srv_send_bytes(&s, b.p, b.n / 2);
    close(sv[1]);
    int r = 0;
    for (int i = 0; i < 10 && r >= 0; i++)
        r = fccmesh_poll(c, 100);
    assert_int_equal(r, -PROTO_E_TRUNCATED);
    fccmesh_close(c);
    proto_buf_free(&b);
    mesh_delta_free(&d);
}

/* ---- real sockets: a server thread that does handshake + snapshot + waits for BYE ---- */

typedef struct thread_srv {
    int listen_fd;
    mesh_delta *d;
    int ok;
} thread_srv;

static void *serve_one(void *arg)
{
    thread_srv *t = arg;
    int fd = accept(t->listen_fd, NULL, NULL);
    if (fd < 0)
        return NULL;
    server s = {fd, 0, proto_decoder_new(1 << 16)};
    proto_msg m;
    srv_recv(&s, &m);
    if (m.h.type == PROTO_HELLO && !strcmp(m.u.hello.token, "tok")) {
        welcome(&m, PROTO_CODING_MESHOPT);
        srv_send(&s, &m, PROTO_CODING_RAW);
        srv_snapshot(&s, t->d, 100, 2, PROTO_CODING_MESHOPT);
        srv_recv(&s, &m);
        t->ok = m.h.type == PROTO_BYE;
    }
    proto_decoder_free(s.dec);
    close(fd);
    return NULL;
}

static void run_real(const char *addr, int listen_fd)
{
    mesh_delta d = {0};
    assert_int_equal(sample_blocks(&SAMPLE_SPECS[1], 3, &d), 0);
    thread_srv t = {listen_fd, &d, 0};
    pthread_t th;
    assert_int_equal(pthread_create(&th, NULL, serve_one, &t), 0);
    seen sn = {0};
    fccmesh_options o = options(&sn, "tok");
    fccmesh_client *c;
    assert_int_equal(fccmesh_connect(addr, &o, &c), 0);
    assert_int_equal(fccmesh_wait_live(c, 3000), 0);
    assert_store_is(fccmesh_store(c), &d);
    mesh u1, u2;
    assert_int_equal(mesh_store_union(fccmesh_store(c), &u1), 0);
    const mesh **parts = malloc(d.n * sizeof *parts);
    for (size_t i = 0; i < d.n; i++)
        parts[i] = &d.u[i].m;
    assert_int_equal(mesh_merge(&u2, parts, d.n), 0);
    assert_true(mesh_equal(&u1, &u2));
    free(parts);
    mesh_free(&u1);
    mesh_free(&u2);
    fccmesh_close(c);
    pthread_join(th, NULL);
    assert_true(t.ok);
    mesh_delta_free(&d);
}

static void test_tcp_and_unix(void **st)
{
    (void)st;
    int l = socket(AF_INET, SOCK_STREAM, 0);
    struct sockaddr_in sa = {.sin_family = AF_INET, .sin_addr.s_addr = htonl(INADDR_LOOPBACK)};
    assert_int_equal(bind(l, (struct sockaddr *)&sa, sizeof sa), 0);
    assert_int_equal(listen(l, 4), 0);
    socklen_t sl = sizeof sa;
    getsockname(l, (struct sockaddr *)&sa, &sl);
    char addr[128];
    snprintf(addr, sizeof addr, "tcp://127.0.0.1:%d", ntohs(sa.sin_port));
    run_real(addr, l);
    close(l);
    /* the port is closed now: unreachable */
    fccmesh_client *c;
    assert_int_equal(fccmesh_connect(addr, NULL, &c), -PROTO_E_ADDR);

    char path[108];
    snprintf(path, sizeof path, "/tmp/fccmesh-test-%d.sock", (int)getpid());
    unlink(path);
    l = socket(AF_UNIX, SOCK_STREAM, 0);
    struct sockaddr_un su = {.sun_family = AF_UNIX};
    strcpy(su.sun_path, path);
    assert_int_equal(bind(l, (struct sockaddr *)&su, sizeof su), 0);
    assert_int_equal(listen(l, 4), 0);
    snprintf(addr, sizeof addr, "unix:%s", path);
    run_real(addr, l);
    close(l);
    unlink(path);

    static const char *bad[] = {"", "tcp://", "tcp://host", "tcp://:80", "http://x:1", "unix:", "localhost:7878",
                                "unix:/nonexistent/dir/sock"};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++)
        assert_int_equal(fccmesh_connect(bad[i], NULL, &c), -PROTO_E_ADDR);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_session_over_socketpair),
        cmocka_unit_test(test_diff_deltas),
        cmocka_unit_test(test_bad_token_and_bad_server),
        cmocka_unit_test(test_codings_zero_is_raw),
        cmocka_unit_test(test_tcp_and_unix),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
