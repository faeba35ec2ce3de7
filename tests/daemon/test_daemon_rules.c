/* The session rules of docs/protocol.md §10 that a second implementation must know, checked on
 * the real daemon: a server without a token takes any token; the version is checked before the
 * token; undefined codings bits are ignored and the server picks delta, meshopt, zstd, raw in that
 * order; the snapshot comes without SUBSCRIBE, its parts consecutive with one epoch and seq;
 * server-only message types from a client are E_STATE; a passive client of a still scene on a
 * server without periodic STATS is cut at the idle limit, one that PINGs is not.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "harness.h"

static const char *TORUS = "sim:scene=torus,mode=slices,fps=0";

static void start(daemon_proc *d, const char *k1, const char *v1, const char *k2, const char *v2)
{
    const char *args[] = {"--source", TORUS, "--queue-frames", "4096", "--log-level", "warn", k1, v1, k2, v2, NULL};
    assert_int_equal(daemon_start(d, NULL, args), 0);
}

static void stop(daemon_proc *d)
{
    assert_int_equal(daemon_stop(d, SIGTERM, 10000), 0);
    harness_rmtree(d->dir);
}

static void pump_until_closed(tclient *c)
{
    for (int k = 0; k < harness_polls(200) && !c->closed; k++)
        tclient_pump(c, 20);
    assert_true(c->closed);
}

static void hello(tclient *c, uint16_t vmin, uint16_t vmax, uint32_t codings, const char *token)
{
    proto_msg m;
    memset(&m, 0, sizeof m);
    m.h.type = PROTO_HELLO;
    m.u.hello.version_min = vmin;
    m.u.hello.version_max = vmax;
    m.u.hello.codings = codings;
    snprintf(m.u.hello.token, sizeof m.u.hello.token, "%s", token);
    snprintf(m.u.hello.name, sizeof m.u.hello.name, "rules");
    assert_int_equal(tclient_send(c, &m), 0);
}

/* No --token: any token is taken, and the whole mesh arrives with no SUBSCRIBE sent. */
static void test_no_server_token_takes_any(void **st)
{
    (void)st;
    daemon_proc d;
    start(&d, NULL, NULL, NULL, NULL);
    tclient c;
    assert_int_equal(tclient_open(&c, d.addr), 0);
    hello(&c, 1, 1, 1u, "a token the server never asked for");
    assert_int_equal(tclient_wait_quiet(&c, 30000), 0);
    assert_true(c.welcomed && c.live);
    assert_true(c.snapshots >= 1);
    assert_int_equal(c.error_code, 0);
    mesh m = {0};
    assert_int_equal(tclient_mesh(&c, &m), 0);
    assert_true(m.nt > 1000);
    mesh_free(&m);
    tclient_close(&c);
    stop(&d);
}

/* With a token: no common version and a wrong token gives E_VERSION (the version comes first);
 * a right version and a wrong token gives E_AUTH. */
static void test_version_checked_before_token(void **st)
{
    (void)st;
    daemon_proc d;
    start(&d, "--token", "open-sesame", NULL, NULL);
    tclient a, b;
    assert_int_equal(tclient_open(&a, d.addr), 0);
    hello(&a, 9, 9, 1u, "wrong");
    pump_until_closed(&a);
    assert_int_equal(a.error_code, PROTO_E_VERSION);
    assert_false(a.welcomed);
    tclient_close(&a);
    assert_int_equal(tclient_open(&b, d.addr), 0);
    hello(&b, 1, 9, 1u, "wrong");
    pump_until_closed(&b);
    assert_int_equal(b.error_code, PROTO_E_AUTH);
    tclient_close(&b);
    stop(&d);
}

static int welcome_coding(const daemon_proc *d, uint32_t codings)
{
    tclient c;
    assert_int_equal(tclient_open(&c, d->addr), 0);
    hello(&c, 1, 1, codings, "");
    for (int k = 0; k < harness_polls(200) && !c.welcomed && !c.closed; k++)
        tclient_pump(&c, 20);
    assert_true(c.welcomed);
    int coding = c.welcome.coding;
    tclient_close(&c);
    return coding;
}

static void test_codings_choice(void **st)
{
    (void)st;
    daemon_proc d;
    start(&d, NULL, NULL, NULL, NULL);
    const uint32_t undefined = 0xffffffe0u;
    assert_int_equal(welcome_coding(&d, 0), PROTO_CODING_RAW);            /* 0 on the wire: raw only */
    assert_int_equal(welcome_coding(&d, undefined), PROTO_CODING_RAW);    /* undefined bits ignored */
    assert_int_equal(welcome_coding(&d, undefined | 1u << PROTO_CODING_ZSTD), PROTO_CODING_ZSTD);
    assert_int_equal(welcome_coding(&d, 1u << PROTO_CODING_ZSTD | 1u << PROTO_CODING_MESHOPT), PROTO_CODING_MESHOPT);
    assert_int_equal(welcome_coding(&d, 7u), PROTO_CODING_MESHOPT);
    assert_int_equal(welcome_coding(&d, 15u), PROTO_CODING_DELTA);        /* delta first when offered */
    assert_int_equal(welcome_coding(&d, undefined | 1u << PROTO_CODING_DELTA | 1u << PROTO_CODING_RAW), PROTO_CODING_DELTA);
    assert_int_equal(welcome_coding(&d, 31u), PROTO_CODING_DIFF);         /* diff before delta */
    assert_int_equal(welcome_coding(&d, 1u << PROTO_CODING_DIFF), PROTO_CODING_DIFF);
    stop(&d);
}

/* Snapshot parts: consecutive among mesh messages, one epoch and seq, part 0, 1, 2, ... */
typedef struct snap_watch {
    int in_snap, parts, bad, delta_inside, ended;
    uint64_t epoch, seq;
} snap_watch;

static void watch(tclient *c, const proto_msg *m)
{
    snap_watch *w = c->ud;
    if (m->h.type == PROTO_DELTA && w->in_snap)
        w->delta_inside++;
    if (m->h.type != PROTO_SNAPSHOT)
        return;
    const proto_blocks *x = &m->u.blocks;
    if (m->h.flags & PROTO_FLAG_BEGIN) {
        w->in_snap = 1;
        w->parts = 0;
        w->epoch = x->d.epoch;
        w->seq = x->d.seq;
    }
    if (!w->in_snap || x->part != (uint32_t)w->parts || x->d.epoch != w->epoch || x->d.seq != w->seq)
        w->bad++;
    w->parts++;
    if (m->h.flags & PROTO_FLAG_END) {
        w->in_snap = 0;
        w->ended++;
    }
}

static void test_snapshot_parts_consecutive(void **st)
{
    (void)st;
    daemon_proc d;
    /* a small output bound splits the torus' snapshot into many parts */
    start(&d, "--client-buffer", "65536", NULL, NULL);
    tclient c;
    snap_watch w = {0};
    assert_int_equal(tclient_open(&c, d.addr), 0);
    assert_int_equal(tclient_hello(&c, NULL, 1u), 0);
    assert_int_equal(tclient_wait_quiet(&c, 30000), 0);
    c.on_msg = watch;
    c.ud = &w;
    proto_msg m;
    memset(&m, 0, sizeof m);
    m.h.type = PROTO_RESYNC;
    assert_int_equal(tclient_send(&c, &m), 0);
    for (int k = 0; k < harness_polls(500) && !w.ended; k++)
        tclient_pump(&c, 20);
    assert_int_equal(w.ended, 1);
    assert_true(w.parts >= 3);
    assert_int_equal(w.bad, 0);
    assert_int_equal(w.delta_inside, 0);
    assert_int_equal(c.gaps, 0);
    tclient_close(&c);
    stop(&d);
}

static void send_type(tclient *c, int type)
{
    proto_msg m;
    memset(&m, 0, sizeof m);
    m.h.type = (uint8_t)type;
    if (type == PROTO_DELTA) {
        m.u.blocks.base_seq = 1;
        m.u.blocks.d.seq = 2;
    } else if (type == PROTO_WELCOME) {
        proto_welcome *x = &m.u.welcome;
        x->version = 1;
        x->block_log2 = 4;
        x->vkey_den = 840;
        x->xf.s = 1;
        x->xf.R[0] = x->xf.R[4] = x->xf.R[8] = 1;
    }
    assert_int_equal(tclient_send(c, &m), 0);
}

static void test_server_types_from_client(void **st)
{
    (void)st;
    daemon_proc d;
    start(&d, NULL, NULL, NULL, NULL);
    const int types[] = {PROTO_WELCOME, PROTO_SNAPSHOT, PROTO_DELTA};
    for (size_t i = 0; i < sizeof types / sizeof types[0]; i++)
        for (int before_hello = 0; before_hello < 2; before_hello++) {
            tclient c;
            assert_int_equal(tclient_open(&c, d.addr), 0);
            if (!before_hello) {
                assert_int_equal(tclient_hello(&c, NULL, 1u), 0);
                for (int k = 0; k < harness_polls(200) && !c.live; k++)
                    tclient_pump(&c, 20);
                assert_true(c.live);
            }
            if (types[i] == PROTO_SNAPSHOT) {
                proto_msg m;
                memset(&m, 0, sizeof m);
                m.h.type = PROTO_SNAPSHOT;
                m.h.flags = PROTO_FLAG_BEGIN | PROTO_FLAG_END;
                assert_int_equal(tclient_send(&c, &m), 0);
            } else {
                send_type(&c, types[i]);
            }
            pump_until_closed(&c);
            if (c.error_code != PROTO_E_STATE)
                fail_msg("type %d %s HELLO: error %d, want E_STATE", types[i], before_hello ? "before" : "after",
                         c.error_code);
            tclient_close(&c);
        }
    stop(&d);
}

/* A still scene, no periodic STATS: the passive client is cut at the idle limit, the pinger
 * stays. */
static void test_passive_client_must_ping(void **st)
{
    (void)st;
    daemon_proc d;
    start(&d, "--idle-timeout", "1.5", "--stats-interval", "0");
    tclient passive, pinger;
    assert_int_equal(tclient_open(&passive, d.addr), 0);
    assert_int_equal(tclient_hello(&passive, NULL, 1u), 0);
    assert_int_equal(tclient_open(&pinger, d.addr), 0);
    assert_int_equal(tclient_hello(&pinger, NULL, 1u), 0);
    assert_int_equal(tclient_wait_quiet(&passive, 30000), 0);
    assert_int_equal(tclient_wait_quiet(&pinger, 30000), 0);
    for (int round = 0; round < 12; round++) {   /* 12 x 400 ms: over 3 idle limits */
        proto_msg m;
        memset(&m, 0, sizeof m);
        m.h.type = PROTO_PING;
        m.u.ping.nonce = (uint64_t)round;
        assert_int_equal(tclient_send(&pinger, &m), 0);
        tclient_pump(&pinger, 200);
        tclient_pump(&passive, 200);
    }
    assert_true(passive.closed);
    assert_int_equal(passive.error_code, PROTO_E_TIMEOUT);
    assert_false(pinger.closed);
    assert_int_equal(pinger.error_code, 0);
    tclient_close(&passive);
    tclient_close(&pinger);
    stop(&d);
}

/* STATS carries exactly the keys of docs/protocol.md's table (sN_ for the one source: s0_). */
static void test_stats_keys_documented(void **st)
{
    (void)st;
    const char *src = getenv("FCCMESH_SOURCE_DIR");
    char path[1024];
    snprintf(path, sizeof path, "%s/docs/protocol.md", src && *src ? src : "..");
    char *doc = read_file_all(path, NULL);
    assert_non_null(doc);
    char keys[80][40];
    int kinds[80], nk = 0;
    for (const char *p = doc; (p = strstr(p, "\n  | `")) && nk < 80; p += 6) {
        char k[40], kind[8];
        if (sscanf(p, "\n  | `%39[a-zN_0-9]` | %7[a-z0-9] |", k, kind) != 2)
            continue;
        if (!strncmp(k, "sN_", 3))
            k[1] = '0';
        snprintf(keys[nk], sizeof keys[nk], "%s", k);
        kinds[nk++] = !strcmp(kind, "f64");
    }
    free(doc);
    assert_true(nk >= 30);
    daemon_proc d;
    start(&d, NULL, NULL, NULL, NULL);
    tclient c;
    assert_int_equal(tclient_open(&c, d.addr), 0);
    assert_int_equal(tclient_hello(&c, NULL, 1u), 0);
    assert_int_equal(tclient_wait_quiet(&c, 30000), 0);
    uint64_t before = c.stats_count;
    proto_msg m;
    memset(&m, 0, sizeof m);
    m.h.type = PROTO_STATS;
    assert_int_equal(tclient_send(&c, &m), 0);
    for (int k = 0; k < 200 && c.stats_count == before; k++)
        tclient_pump(&c, 20);
    assert_true(c.stats_count > before);
    for (int i = 0; i < c.stats.n; i++) {
        int found = -1;
        for (int j = 0; j < nk; j++)
            if (!strcmp(keys[j], c.stats.e[i].key))
                found = j;
        if (found < 0)
            fail_msg("the daemon sends STATS key %s, docs/protocol.md does not list it", c.stats.e[i].key);
        if (kinds[found] != (c.stats.e[i].kind == PROTO_STAT_F64))
            fail_msg("STATS key %s: kind differs from docs/protocol.md", c.stats.e[i].key);
    }
    for (int j = 0; j < nk; j++) {
        int found = 0;
        for (int i = 0; i < c.stats.n; i++)
            found |= !strcmp(keys[j], c.stats.e[i].key);
        if (!found)
            fail_msg("docs/protocol.md lists STATS key %s, the daemon does not send it", keys[j]);
    }
    tclient_close(&c);
    stop(&d);
}

/* fccmesh-cat's failures: bad usage exits 2 with the reason; an unreachable address exits 1
 * naming the cause; a refusal by the server shows its ERROR text. */
static void cat_expect(const char *const *argv, int want_status, const char *want_text, const char *dir)
{
    char errp[400];
    snprintf(errp, sizeof errp, "%s/cat.err", dir);
    int st = run_cmd(argv, 20000, NULL, errp);
    char *e = read_file_all(errp, NULL);
    assert_non_null(e);
    if (st != want_status || !strstr(e, want_text))
        fail_msg("fccmesh-cat %s: status %d (want %d), stderr '%s' (want '%s')", argv[2] ? argv[2] : "", st,
                 want_status, e, want_text);
    free(e);
}

static void test_cat_errors(void **st)
{
    (void)st;
    daemon_proc d;
    start(&d, "--token", "open-sesame", NULL, NULL);
    char cat[512], out[400], nosock[400];
    harness_bin("fccmesh-cat", cat, sizeof cat);
    snprintf(out, sizeof out, "%s/m.ply", d.dir);
    snprintf(nosock, sizeof nosock, "unix:%s/none.sock", d.dir);
    const char *usage[] = {cat, "--out", out, NULL};
    cat_expect(usage, 2, "--connect ADDR is required", d.dir);
    const char *badout[] = {cat, "--connect", d.addr, "--out", "m.stl", NULL};
    cat_expect(badout, 2, ".ply or .obj", d.dir);
    const char *missing[] = {cat, "--connect", nosock, "--out", out, NULL};
    cat_expect(missing, 1, "no such socket", d.dir);
    const char *scheme[] = {cat, "--connect", "http://127.0.0.1:1/", "--out", out, NULL};
    cat_expect(scheme, 1, "expected tcp://HOST:PORT, unix:PATH or mqtt://HOST:PORT/PREFIX", d.dir);
    const char *refused[] = {cat, "--connect", "tcp://127.0.0.1:1", "--out", out, NULL};
    cat_expect(refused, 1, "connection refused", d.dir);
    const char *token[] = {cat, "--connect", d.addr, "--out", out, "--token", "wrong", NULL};
    cat_expect(token, 1, "(bad token): bad token", d.dir); /* the server's own ERROR text */
    const char *notoken[] = {cat, "--connect", d.addr, "--out", out, NULL};
    cat_expect(notoken, 1, "no token given: this server requires one", d.dir);
    stop(&d);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_no_server_token_takes_any),
        cmocka_unit_test(test_version_checked_before_token),
        cmocka_unit_test(test_codings_choice),
        cmocka_unit_test(test_snapshot_parts_consecutive),
        cmocka_unit_test(test_server_types_from_client),
        cmocka_unit_test(test_passive_client_must_ping),
        cmocka_unit_test(test_stats_keys_documented),
        cmocka_unit_test(test_cat_errors),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
