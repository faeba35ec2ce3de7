/* The daemon under hostile or broken clients; each case checks the daemon survives and the
 * well-behaved clients are unaffected (they end with the daemon's exact mesh, no gaps):
 *   a client killed mid-message (half a HELLO; a reset in the middle of a snapshot), garbage
 *   and fuzzed bytes, an oversized length, a bad token, one client too many, and a client
 *   that never reads while the mesh keeps changing (memory stays bounded; once it reads it
 *   catches up from its pending set to the exact mesh).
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
#include <sys/socket.h>
#include <unistd.h>
#include "harness.h"

static const char *TORUS = "sim:scene=torus,mode=slices,fps=0";

static void start(daemon_proc *d, const char *source, const char *k1, const char *v1, const char *k2, const char *v2)
{
    const char *args[] = {"--source", source, "--queue-frames", "4096", "--log-level", "warn", k1, v1, k2, v2, NULL};
    assert_int_equal(daemon_start(d, NULL, args), 0);
}

/* A fresh client's mesh equals the given client's. */
static void assert_matches_fresh(const daemon_proc *d, tclient *c)
{
    tclient f;
    assert_int_equal(tclient_open(&f, d->addr), 0);
    assert_int_equal(tclient_hello(&f, NULL, 1u), 0);
    assert_int_equal(tclient_wait_quiet(&f, 20000), 0);
    assert_int_equal(tclient_wait_quiet(c, 20000), 0);
    mesh a = {0}, b = {0};
    assert_int_equal(tclient_mesh(&f, &a), 0);
    assert_int_equal(tclient_mesh(c, &b), 0);
    assert_true(a.nt > 0);
    assert_true(mesh_equal(&a, &b));
    assert_int_equal(c->gaps, 0);
    assert_int_equal(f.gaps, 0);
    mesh_free(&a);
    mesh_free(&b);
    tclient_close(&f);
}

static size_t hello_bytes(uint8_t *out, size_t cap, const char *token)
{
    proto_msg m;
    memset(&m, 0, sizeof m);
    m.h.type = PROTO_HELLO;
    m.h.version = PROTO_VERSION;
    m.u.hello.version_min = m.u.hello.version_max = PROTO_VERSION;
    m.u.hello.codings = 1;
    snprintf(m.u.hello.token, sizeof m.u.hello.token, "%s", token);
    proto_buf b = {0};
    assert_int_equal(proto_encode(&b, &m, PROTO_CODING_RAW), 0);
    assert_true(b.n <= cap);
    memcpy(out, b.p, b.n);
    size_t n = b.n;
    proto_buf_free(&b);
    return n;
}

static void test_killed_mid_message(void **st)
{
    (void)st;
    daemon_proc d;
    start(&d, TORUS, NULL, NULL, NULL, NULL);
    tclient good;
    assert_int_equal(tclient_open(&good, d.addr), 0);
    assert_int_equal(tclient_hello(&good, NULL, 1u), 0);
    uint8_t h[512];
    size_t n = hello_bytes(h, sizeof h, "");
    for (int i = 0; i < 8; i++) {
        int fd = harness_connect(d.addr);
        assert_true(fd >= 0);
        assert_int_equal(send(fd, h, n / 2 + (size_t)i, MSG_NOSIGNAL), (ssize_t)(n / 2 + (size_t)i));
        close(fd);
        /* welcomed, then reset in the middle of the snapshot */
        tclient k;
        assert_int_equal(tclient_open(&k, d.addr), 0);
        assert_int_equal(tclient_hello(&k, NULL, 1u), 0);
        uint8_t buf[300];
        recv(k.fd, buf, sizeof buf, MSG_WAITALL);
        struct linger lg = {1, 0};
        setsockopt(k.fd, SOL_SOCKET, SO_LINGER, &lg, sizeof lg);
        tclient_close(&k);
    }
    assert_true(daemon_alive(&d));
    assert_matches_fresh(&d, &good);
    tclient_close(&good);
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);
}

static uint64_t rng = 0x9E3779B97F4A7C15ull;
static uint32_t rnd(void)
{
    rng ^= rng << 13;
    rng ^= rng >> 7;
    rng ^= rng << 17;
    return (uint32_t)(rng >> 11);
}

static void test_garbage_and_fuzz(void **st)
{
    (void)st;
    daemon_proc d;
    start(&d, TORUS, NULL, NULL, NULL, NULL);
    tclient good;
    assert_int_equal(tclient_open(&good, d.addr), 0);
    assert_int_equal(tclient_hello(&good, NULL, 1u), 0);
    uint8_t h[512];
    size_t hn = hello_bytes(h, sizeof h, "");
    int rounds = harness_sanitized() ? 40 : 150, errors = 0, welcomed = 0;
    for (int r = 0; r < rounds; r++) {
        uint8_t buf[1024];
        size_t n;
        if (r % 3 == 0) { /* pure garbage */
            n = 1 + rnd() % sizeof buf;
            for (size_t i = 0; i < n; i++)
                buf[i] = (uint8_t)rnd();
        } else { /* a valid HELLO with a few bytes flipped, maybe followed by garbage */
            memcpy(buf, h, hn);
            n = hn;
            int flips = 1 + (int)(rnd() % 4);
            for (int f = 0; f < flips; f++)
                buf[rnd() % hn] ^= (uint8_t)(1u << (rnd() % 8));
            if (r % 3 == 2) {
                size_t extra = rnd() % 200;
                for (size_t i = 0; i < extra; i++)
                    buf[n++] = (uint8_t)rnd();
            }
        }
        tclient c;
        assert_int_equal(tclient_open(&c, d.addr), 0);
        send(c.fd, buf, n, MSG_NOSIGNAL);
        shutdown(c.fd, SHUT_WR);
        for (int k = 0; k < 50 && !c.closed; k++)
            if (tclient_pump(&c, 20) < 0)
                break;
        errors += c.error_code != 0;
        welcomed += c.welcomed;
        tclient_close(&c);
        if (r % 25 == 0)
            tclient_pump(&good, 1);
    }
    assert_true(errors > rounds / 2);
    /* an oversized length: ERROR E_TOOBIG, then closed */
    tclient big;
    assert_int_equal(tclient_open(&big, d.addr), 0);
    uint8_t hdr[PROTO_HEADER_SIZE];
    proto_header ph = {.version = PROTO_VERSION, .type = PROTO_HELLO, .length = 1u << 30, .seq = 0};
    proto_header_write(hdr, &ph);
    send(big.fd, hdr, sizeof hdr, MSG_NOSIGNAL);
    for (int k = 0; k < 100 && !big.closed; k++)
        tclient_pump(&big, 20);
    assert_int_equal(big.error_code, PROTO_E_TOOBIG);
    assert_true(big.closed);
    tclient_close(&big);
    /* a message not allowed before HELLO */
    tclient early;
    assert_int_equal(tclient_open(&early, d.addr), 0);
    proto_msg m;
    memset(&m, 0, sizeof m);
    m.h.type = PROTO_PING;
    tclient_send(&early, &m);
    for (int k = 0; k < 100 && !early.closed; k++)
        tclient_pump(&early, 20);
    assert_int_equal(early.error_code, PROTO_E_STATE);
    tclient_close(&early);

    assert_true(daemon_alive(&d));
    assert_matches_fresh(&d, &good);
    tclient_close(&good);
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);
    (void)welcomed;
}

static void test_token_and_max_clients(void **st)
{
    (void)st;
    daemon_proc d;
    start(&d, TORUS, "--token", "open-sesame", "--max-clients", "2");
    tclient bad;
    assert_int_equal(tclient_open(&bad, d.addr), 0);
    assert_int_equal(tclient_hello(&bad, "wrong", 1u), 0);
    for (int k = 0; k < 100 && !bad.closed; k++)
        tclient_pump(&bad, 20);
    assert_int_equal(bad.error_code, PROTO_E_AUTH);
    assert_false(bad.welcomed);
    tclient_close(&bad);

    tclient a, b, c;
    assert_int_equal(tclient_open(&a, d.addr), 0);
    assert_int_equal(tclient_hello(&a, "open-sesame", 1u), 0);
    assert_int_equal(tclient_open(&b, d.addr), 0);
    assert_int_equal(tclient_hello(&b, "open-sesame", 1u), 0);
    tclient_pump(&a, 100);
    tclient_pump(&b, 100);
    assert_true(a.welcomed && b.welcomed);
    assert_int_equal(tclient_open(&c, d.addr), 0);
    for (int k = 0; k < 100 && !c.closed; k++)
        tclient_pump(&c, 20);
    assert_int_equal(c.error_code, PROTO_E_FULL);
    tclient_close(&c);
    assert_int_equal(tclient_wait_quiet(&a, 20000), 0);
    tclient_close(&a);
    tclient_close(&b);
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);
}

static void test_client_that_never_reads(void **st)
{
    (void)st;
    daemon_proc d;
    int frames = harness_sanitized() ? 90 : 180;
    char src[200];
    snprintf(src, sizeof src, "sim:scene=moving,mode=depth,fps=60,frames=%d,width=160,height=120,orbit=60", frames);
    start(&d, src, "--client-buffer", "65536", "--stats-interval", "0.2");
    tclient reader, stuck;
    assert_int_equal(tclient_open(&stuck, d.addr), 0);
    int small = 4096;
    setsockopt(stuck.fd, SOL_SOCKET, SO_RCVBUF, &small, sizeof small);
    assert_int_equal(tclient_hello(&stuck, NULL, 1u), 0);
    assert_int_equal(tclient_open(&reader, d.addr), 0);
    assert_int_equal(tclient_hello(&reader, NULL, 1u), 0);
    long rss_first = -1, rss_max = 0;
    int64_t pending_max = 0, blocks_max = 0, session_bytes_max = 0;
    for (int t = 0; t < 400; t++) {
        tclient_pump(&reader, 25);
        long rss = daemon_rss_kb(&d);
        if (t == 40)
            rss_first = rss;
        if (rss > rss_max)
            rss_max = rss;
        int64_t p = tclient_stat(&reader, "pending_max"), b = tclient_stat(&reader, "block_ids"),
                sb = tclient_stat(&reader, "session_bytes");
        if (p > pending_max)
            pending_max = p;
        if (b > blocks_max)
            blocks_max = b;
        if (sb > session_bytes_max)
            session_bytes_max = sb;
        if (tclient_stat(&reader, "sources_running") == 0)
            break;
    }
    assert_true(rss_first > 0);
    /* the stalled client holds a set of block ids, never a backlog: daemon memory grows by
     * less than 16 MiB over the run (48 MiB under ASan, whose shadow memory and quarantine of
     * freed blocks (scripts/test caps it at 8 MiB) count in RSS), the set stays below the
     * number of block ids the mesh ever had (removed blocks are pending too) */
    long rss_bound_kb = harness_sanitized() ? 48 * 1024 : 16 * 1024;
    print_message("daemon RSS growth %ld KiB (bound %ld KiB), pending max %lld of %lld blocks\n",
                  rss_max - rss_first, rss_bound_kb, (long long)pending_max, (long long)blocks_max);
    if (rss_max - rss_first >= rss_bound_kb)
        fail_msg("daemon RSS grew by %ld KiB (bound %ld KiB)", rss_max - rss_first, rss_bound_kb);
    assert_true(pending_max > 0);
    assert_true(pending_max <= blocks_max + 64);
    assert_true(session_bytes_max < 16 * 1024 * 1024);
    assert_true(reader.deltas > 10);
    assert_int_equal(reader.gaps, 0);
    /* the stalled client starts reading: it catches up to the exact mesh */
    assert_matches_fresh(&d, &stuck);
    assert_matches_fresh(&d, &reader);
    tclient_close(&stuck);
    tclient_close(&reader);
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_killed_mid_message),
        cmocka_unit_test(test_garbage_and_fuzz),
        cmocka_unit_test(test_token_and_max_clients),
        cmocka_unit_test(test_client_that_never_reads),
    };
    signal(SIGPIPE, SIG_IGN);
    return cmocka_run_group_tests(tests, NULL, NULL);
}
