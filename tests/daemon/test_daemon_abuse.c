/* The daemon under hostile or broken clients; each case checks the daemon survives and the
 * well-behaved clients are unaffected (they end with the daemon's exact mesh, no gaps):
 *   a client killed mid-message (half a HELLO; a reset in the middle of a snapshot), garbage
 *   and fuzzed bytes, an oversized length, a bad token, one client too many, and a client
 *   that never reads while the mesh keeps changing (memory stays bounded; once it reads it
 *   catches up from its pending set to the exact mesh);
 * and the attacks of issue 12: a STATS/PING flood from a client that never reads (memory
 * stays near --client-buffer, the flooder is cut off with E_LIMIT), descriptor exhaustion
 * (ulimit -n 64, 120 connections: the log grows by kilobytes, a later client gets WELCOME),
 * slowloris handshakes (closed at the handshake deadline, an honest client gets in) and a
 * live client trickling one message byte by byte (cut at the idle limit); and crashes around
 * --state: a missing folder refused at start, stale temporaries removed at start, SIGKILL
 * after checkpoints leaves a state that loads (next run: a new epoch, the same mesh), and a
 * save over `ulimit -f` fails with exit 1 and a message, the old state intact; WebSocket
 * upgrades from a DNS-rebinding page (foreign Origin and Host) refused, loopback and
 * --http-origin ones accepted; failed tokens logged (rate-limited) and throttled per peer;
 * a HELLO token that is not UTF-8 (E_VALUE); a half-close inside a message (E_TRUNCATED); a
 * state file of a newer version ("made by a newer version") and one with a corrupt version
 * field ("corrupt").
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
#include <errno.h>
#include <netinet/in.h>
#include <arpa/inet.h>
#include <poll.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>
#include <xxhash.h>
#include "base/clock.h"
#include "harness.h"
#include "grid/grid_file.h"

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
    /* generous: a sanitized daemon on a loaded 2-core machine marches a frame in seconds */
    assert_int_equal(tclient_wait_quiet(&f, 90000), 0);
    assert_int_equal(tclient_wait_quiet(c, 90000), 0);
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
        for (int k = 0; k < harness_polls(50) && !c.closed; k++)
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
    for (int k = 0; k < harness_polls(100) && !big.closed; k++)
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
    for (int k = 0; k < harness_polls(100) && !early.closed; k++)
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
    for (int k = 0; k < harness_polls(100) && !bad.closed; k++)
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
    for (int k = 0; k < harness_polls(100) && !c.closed; k++)
        tclient_pump(&c, 20);
    assert_int_equal(c.error_code, PROTO_E_FULL);
    tclient_close(&c);
    assert_int_equal(tclient_wait_quiet(&a, 20000), 0);
    tclient_close(&a);
    tclient_close(&b);
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);
}

/* on_msg: the largest message a client received (c->ud: a size_t) */
static void note_message_size(tclient *c, const proto_msg *m)
{
    (void)m;
    size_t len = 0;
    proto_decoder_frame(c->dec, &len);
    size_t *mx = c->ud;
    if (len > *mx)
        *mx = len;
}

static void test_client_that_never_reads(void **st)
{
    (void)st;
    daemon_proc d;
    const int64_t client_buffer = 65536;
    size_t msg_max_reader = 0, msg_max_stuck = 0;
    int frames = harness_sanitized() ? 90 : 180;
    char src[200];
    snprintf(src, sizeof src, "sim:scene=moving,mode=depth,fps=60,frames=%d,width=160,height=120,orbit=60", frames);
    start(&d, src, "--client-buffer", "65536", "--stats-interval", "0.2");
    tclient reader, stuck;
    assert_int_equal(tclient_open(&stuck, d.addr), 0);
    stuck.on_msg = note_message_size;
    stuck.ud = &msg_max_stuck;
    int small = 4096;
    setsockopt(stuck.fd, SOL_SOCKET, SO_RCVBUF, &small, sizeof small);
    assert_int_equal(tclient_hello(&stuck, NULL, 1u), 0);
    assert_int_equal(tclient_open(&reader, d.addr), 0);
    reader.on_msg = note_message_size;
    reader.ud = &msg_max_reader;
    assert_int_equal(tclient_hello(&reader, NULL, 1u), 0);
    long rss_first = -1, rss_max = 0;
    int64_t pending_max = 0, blocks_max = 0, session_bytes_max = 0, tri_first = -1, tri_max = 0, queued_max = 0;
    for (int t = 0; t < 400; t++) {
        tclient_pump(&reader, 25);
        long rss = daemon_rss_kb(&d);
        /* the baseline: one second in, once the reader has a mesh (on a loaded machine the
         * first march can take longer; growth is measured from a running stream) */
        if (rss_first < 0 && t >= 40 && tclient_stat(&reader, "triangles") > 0) {
            rss_first = rss;
            tri_first = tclient_stat(&reader, "triangles");
        }
        int64_t tri = tclient_stat(&reader, "triangles");
        if (tri > tri_max)
            tri_max = tri;
        if (rss_first >= 0 && rss > rss_max)
            rss_max = rss;
        int64_t p = tclient_stat(&reader, "pending_max"), b = tclient_stat(&reader, "block_ids"),
                sb = tclient_stat(&reader, "session_bytes");
        if (p > pending_max)
            pending_max = p;
        if (b > blocks_max)
            blocks_max = b;
        if (sb > session_bytes_max)
            session_bytes_max = sb;
        int64_t q = tclient_stat(&reader, "client_queued_max");
        if (q > queued_max)
            queued_max = q;
        if (tclient_stat(&reader, "sources_running") == 0)
            break;
    }
    assert_true(rss_first > 0);
    /* the stalled client holds a set of block ids, never a backlog: daemon memory grows by
     * less than 16 MiB over the run (measured: 0.2 MiB). Under ASan the bound is 128 MiB: its
     * shadow memory, its quarantine of freed blocks (scripts/test caps it at 8 MiB) and its
     * size-class allocator, which keeps the pages of the per-frame block meshes of every size
     * it has seen, count in RSS (measured 78 MiB since depth meshes carry sub-lattice keys and
     * the carved scene changes more blocks per frame). The set stays below the number of block
     * ids the mesh ever had (removed blocks are pending too). */
    long rss_bound_kb = harness_sanitized() ? 128 * 1024 : 16 * 1024;
    /* the mesh itself grows as the scan carves more of the scene: its store and its records
     * in every coding are allowed on top (measured about 100 bytes per triangle) */
    if (tri_first >= 0 && tri_max > tri_first)
        rss_bound_kb += (long)((tri_max - tri_first) * 160 / 1024);
    print_message("daemon RSS growth %ld KiB (bound %ld KiB), mesh %lld -> %lld triangles, pending max %lld of %lld "
                  "blocks\n",
                  rss_max - rss_first, rss_bound_kb, (long long)tri_first, (long long)tri_max, (long long)pending_max,
                  (long long)blocks_max);
    /* (the RSS verdict waits until the queue bound below is checked: that one is exact) */
    const int rss_over = rss_max - rss_first >= rss_bound_kb;
    assert_true(pending_max <= blocks_max + 64);
    assert_true(session_bytes_max < 16 * 1024 * 1024);
    /* the stream went on while the stuck client was held (the worker batches frames when it
     * falls behind, so under load there may be only a few deltas) */
    assert_true(reader.deltas >= 1);
    assert_int_equal(reader.gaps, 0);
    /* the stalled client starts reading: it catches up to the exact mesh */
    assert_matches_fresh(&d, &stuck);
    assert_matches_fresh(&d, &reader);
    /* what was queued for a client never exceeded --client-buffer plus one message (the
     * largest either client received); shared live deltas count too */
    size_t one = msg_max_reader > msg_max_stuck ? msg_max_reader : msg_max_stuck;
    print_message("queued for one client: at most %lld bytes (--client-buffer %lld, largest message %zu)\n",
                  (long long)queued_max, (long long)client_buffer, one);
    assert_true(queued_max > client_buffer / 2); /* the stuck client's queue did fill */
    if (queued_max > client_buffer + (int64_t)one)
        fail_msg("%lld bytes queued for one client: over --client-buffer %lld plus one message (%zu)",
                 (long long)queued_max, (long long)client_buffer, one);
    if (rss_over)
        fail_msg("daemon RSS grew by %ld KiB (bound %ld KiB)", rss_max - rss_first, rss_bound_kb);
    assert_true(pending_max > 0);
    tclient_close(&stuck);
    tclient_close(&reader);
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);
}

static void sleep_ms(int ms)
{
    struct timespec ts = {ms / 1000, (long)(ms % 1000) * 1000000L};
    nanosleep(&ts, NULL);
}

static long file_size(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 ? (long)st.st_size : -1;
}

/* A raw flooder: HELLO, then as many requests of one type as the socket takes, never reading. */
typedef struct flooder {
    tclient c;
    int type;
    proto_buf pend;      /* encoded, not yet sent */
    size_t off;
    uint64_t sent_msgs;
} flooder;

static void flood_some(flooder *f)
{
    for (int rounds = 0; rounds < 64; rounds++) {
        if (f->off == f->pend.n) {
            f->pend.n = f->off = 0;
            for (int k = 0; k < 256; k++) {
                proto_msg m;
                memset(&m, 0, sizeof m);
                m.h.type = (uint8_t)f->type;
                m.h.version = PROTO_VERSION;
                m.h.seq = f->c.hseq++;
                if (f->type == PROTO_PING)
                    m.u.ping.nonce = f->sent_msgs + (uint64_t)k;
                assert_int_equal(proto_encode(&f->pend, &m, PROTO_CODING_RAW), 0);
            }
        }
        ssize_t w = send(f->c.fd, f->pend.p + f->off, f->pend.n - f->off, MSG_NOSIGNAL | MSG_DONTWAIT);
        if (w <= 0)
            return;   /* the daemon stopped reading (or cut us off) */
        f->off += (size_t)w;
        f->sent_msgs += (uint64_t)w / 20;
    }
}

static void test_reply_flood_never_read(void **st)
{
    (void)st;
    daemon_proc d;
    /* a 1 MiB client buffer; a stall over it is cut after min(idle, 10 s) = 3 s */
    const char *args[] = {"--source", TORUS, "--queue-frames", "4096", "--log-level", "warn", "--client-buffer",
                          "1048576", "--idle-timeout", "3", "--stats-interval", "0.5", NULL};
    assert_int_equal(daemon_start(&d, NULL, args), 0);
    tclient good;
    assert_int_equal(tclient_open(&good, d.addr), 0);
    assert_int_equal(tclient_hello(&good, NULL, 1u), 0);
    assert_int_equal(tclient_wait_quiet(&good, 20000), 0);
    long rss0 = daemon_rss_kb(&d), rss_max = rss0;
    assert_true(rss0 > 0);

    flooder fl[2];
    memset(fl, 0, sizeof fl);
    fl[0].type = PROTO_STATS;
    fl[1].type = PROTO_PING;
    for (int i = 0; i < 2; i++) {
        assert_int_equal(tclient_open(&fl[i].c, d.addr), 0);
        int small = 4096;
        setsockopt(fl[i].c.fd, SOL_SOCKET, SO_RCVBUF, &small, sizeof small);
        assert_int_equal(tclient_hello(&fl[i].c, NULL, 1u), 0);
    }
    /* two never-reading flooders together may hold 2 x (buffer + one reply) plus the kernel's
     * socket buffers; a few MiB on top (more under ASan: shadow memory and quarantine) */
    long bound_kb = 2 * 1024 + (harness_sanitized() ? 40 * 1024 : 8 * 1024);
    int64_t cut0 = tclient_stat(&good, "clients_cut");
    int cut_seen = 0;
    for (int t = 0; t < harness_polls(400) && !cut_seen; t++) {
        flood_some(&fl[0]);
        flood_some(&fl[1]);
        tclient_pump(&good, 25);
        long rss = daemon_rss_kb(&d);
        if (rss > rss_max)
            rss_max = rss;
        if (rss - rss0 > bound_kb)
            break;   /* failed: stop before the machine runs out of memory */
        cut_seen = tclient_stat(&good, "clients_cut") >= cut0 + 2;
    }
    print_message("daemon RSS %ld KiB -> max %ld KiB (+%ld, bound +%ld) under a STATS and a PING flood; "
                  "requests sent %llu + %llu\n",
                  rss0, rss_max, rss_max - rss0, bound_kb, (unsigned long long)fl[0].sent_msgs,
                  (unsigned long long)fl[1].sent_msgs);
    if (rss_max - rss0 > bound_kb)
        fail_msg("daemon RSS grew by %ld KiB under a reply flood (bound %ld KiB)", rss_max - rss0, bound_kb);
    assert_true(cut_seen);
    /* each flooder, reading at last, finds its replies cut short by ERROR E_LIMIT (both read
     * together: a cut session waits at most 2 s for its ERROR to be taken) */
    int decode_error[2] = {0, 0};
    for (int k = 0; k < harness_polls(500) && !(fl[0].c.closed && fl[1].c.closed); k++)
        for (int i = 0; i < 2; i++)
            if (!fl[i].c.closed && !decode_error[i])
                decode_error[i] = tclient_pump(&fl[i].c, 10) < 0;
    for (int i = 0; i < 2; i++) {
        assert_false(decode_error[i]);   /* the cut left a well-formed stream */
        assert_true(fl[i].c.closed);
        assert_int_equal(fl[i].c.error_code, PROTO_E_LIMIT);
        proto_buf_free(&fl[i].pend);
        tclient_close(&fl[i].c);
    }
    assert_true(daemon_alive(&d));
    assert_matches_fresh(&d, &good);
    tclient_close(&good);
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);
    harness_rmtree(d.dir);
}

static void test_descriptor_exhaustion(void **st)
{
    (void)st;
    daemon_proc d;
    harness_child_rlimit(RLIMIT_NOFILE, 64);
    const char *args[] = {"--source", TORUS, "--queue-frames", "4096", "--log-level", "warn", "--max-clients", "200",
                          NULL};
    int rc = daemon_start(&d, NULL, args);
    harness_child_rlimit(0, -1);
    assert_int_equal(rc, 0);
    long log0 = file_size(d.log);
    int fds[120];
    int n = 0;
    for (int i = 0; i < 120; i++) {
        fds[i] = harness_connect(d.addr);
        if (fds[i] >= 0)
            n++;
    }
    assert_true(n >= 100);
    sleep_ms(2000);   /* let a spinning loop show itself in the log */
    assert_true(daemon_alive(&d));
    /* some connections were refused with E_FULL, not left hanging (looked for until a
     * deadline: a loaded machine answers late) */
    int refused = 0, answered[120] = {0};
    for (uint64_t end = fcc_now_ms() + (uint64_t)harness_ms(10000); !refused && fcc_now_ms() < end;) {
        for (int i = 0; i < 120; i++) {
            if (fds[i] < 0 || answered[i])
                continue;
            struct pollfd pf = {.fd = fds[i], .events = POLLIN};
            if (poll(&pf, 1, 0) == 1) {
                answered[i] = 1;
                uint8_t buf[256];
                ssize_t r = recv(fds[i], buf, sizeof buf, MSG_DONTWAIT);
                proto_msg m;
                if (r >= PROTO_HEADER_SIZE && proto_decode(buf, (size_t)r, &m) == 0) {
                    refused += m.h.type == PROTO_ERROR && m.u.error.code == PROTO_E_FULL;
                    proto_msg_free(&m);
                }
            }
        }
        if (!refused)
            sleep_ms(50);
    }
    long grown = file_size(d.log) - log0;
    print_message("log grew by %ld bytes with 120 connections at ulimit -n 64; %d refused with E_FULL\n", grown,
                  refused);
    if (grown > 16 * 1024)
        fail_msg("the log grew by %ld bytes", grown);
    assert_true(refused > 0);
    /* it said it cannot raise the limit to what --max-clients needs */
    char *log = daemon_log(&d);
    assert_non_null(log);
    assert_non_null(strstr(log, "--max-clients 200 needs"));
    free(log);
    for (int i = 0; i < 120; i++)
        if (fds[i] >= 0)
            close(fds[i]);
    /* a client arriving after the flood is served */
    int welcomed = 0;
    for (int k = 0; k < harness_polls(50) && !welcomed; k++) {
        tclient c;
        assert_int_equal(tclient_open(&c, d.addr), 0);
        assert_int_equal(tclient_hello(&c, NULL, 1u), 0);
        for (int j = 0; j < harness_polls(25) && !c.welcomed && !c.closed; j++)
            tclient_pump(&c, 20);
        welcomed = c.welcomed;
        if (welcomed)
            assert_int_equal(tclient_wait_quiet(&c, 20000), 0);
        tclient_close(&c);
        if (!welcomed)
            sleep_ms(100);
    }
    assert_true(welcomed);
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);
    harness_rmtree(d.dir);
}

static void test_slowloris(void **st)
{
    (void)st;
    daemon_proc d;
    /* the default --handshake-timeout (5 s) */
    start(&d, TORUS, "--max-clients", "16", NULL, NULL);
    tclient good;
    assert_int_equal(tclient_open(&good, d.addr), 0);
    assert_int_equal(tclient_hello(&good, NULL, 1u), 0);
    assert_int_equal(tclient_wait_quiet(&good, 20000), 0);
    /* a valid HELLO with a long token, one byte per round: it would take far longer than the
     * handshake limit */
    char token[201];
    memset(token, 'x', 200);
    token[200] = 0;
    uint8_t h[512];
    size_t hn = hello_bytes(h, sizeof h, token);
    enum { NSLOW = 20 };
    tclient slow[NSLOW];
    size_t pos[NSLOW];
    for (int i = 0; i < NSLOW; i++) {
        assert_int_equal(tclient_open(&slow[i], d.addr), 0);
        pos[i] = 0;
    }
    int honest_in = 0, open_slow = NSLOW;
    for (int round = 0; round < 60 && open_slow; round++) {
        open_slow = 0;
        for (int i = 0; i < NSLOW; i++) {
            if (slow[i].closed)
                continue;
            if (pos[i] < hn && send(slow[i].fd, h + pos[i], 1, MSG_NOSIGNAL | MSG_DONTWAIT) == 1)
                pos[i]++;
            tclient_pump(&slow[i], 0);
            open_slow += !slow[i].closed;
        }
        if (round == 5 && !honest_in) {
            /* while the slowloris connections trickle, an honest client gets in */
            for (int k = 0; k < 20 && !honest_in; k++) {
                tclient c;
                assert_int_equal(tclient_open(&c, d.addr), 0);
                (void)tclient_hello(&c, NULL, 1u);   /* may fail: refused with E_FULL */
                for (int j = 0; j < 25 && !c.welcomed && !c.closed; j++)
                    tclient_pump(&c, 20);
                honest_in = c.welcomed;
                tclient_close(&c);
            }
        }
        tclient_pump(&good, 200);
    }
    int timed_out = 0, full = 0, welcomed = 0;
    for (int i = 0; i < NSLOW; i++) {
        timed_out += slow[i].error_code == PROTO_E_TIMEOUT;
        full += slow[i].error_code == PROTO_E_FULL;
        welcomed += slow[i].welcomed;
        if (!slow[i].closed)
            print_message("slow connection %d still open after %zu of %zu bytes\n", i, pos[i], hn);
    }
    print_message("slowloris: %d closed at the handshake deadline, %d refused E_FULL, %d still open\n", timed_out,
                  full, open_slow);
    assert_int_equal(open_slow, 0);
    assert_int_equal(welcomed, 0);
    assert_true(timed_out > 0);
    assert_int_equal(timed_out + full, NSLOW);
    assert_true(honest_in);
    for (int i = 0; i < NSLOW; i++)
        tclient_close(&slow[i]);
    assert_int_equal(good.gaps, 0);
    assert_false(good.closed);
    tclient_close(&good);
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);
    harness_rmtree(d.dir);
}

/* A churn of silent connections, each closed before it is a second old (so that none is ever
 * "old"), at more than the handshake cap: honest clients that send their HELLO at once still
 * get in (the oldest silent one is evicted for them). With a minimum age for eviction (1 s,
 * before) nearly every honest client was refused E_FULL. */
static void test_handshake_churn(void **st)
{
    (void)st;
    daemon_proc d;
    start(&d, TORUS, "--max-clients", "16", NULL, NULL); /* handshake cap 8 */
    enum { NCHURN = 12 };
    int churn[NCHURN];
    for (int i = 0; i < NCHURN; i++) {
        churn[i] = harness_connect(d.addr);
        assert_true(churn[i] >= 0);
        sleep_ms(50);
    }
    int tried = 0, welcomed = 0;
    for (int round = 0; round < 24; round++) {
        for (int k = 0; k < 3; k++) { /* the oldest silent connection is replaced: ages stay below 0.7 s */
            close(churn[0]);
            memmove(churn, churn + 1, (NCHURN - 1) * sizeof churn[0]);
            churn[NCHURN - 1] = harness_connect(d.addr);
            assert_true(churn[NCHURN - 1] >= 0);
            sleep_ms(50);
        }
        tclient c;
        assert_int_equal(tclient_open(&c, d.addr), 0);
        (void)tclient_hello(&c, NULL, 1u);
        for (int j = 0; j < harness_polls(25) && !c.welcomed && !c.closed; j++)
            tclient_pump(&c, 20);
        tried++;
        welcomed += c.welcomed;
        tclient_close(&c);
    }
    print_message("handshake churn: %d of %d honest clients welcomed\n", welcomed, tried);
    assert_true(welcomed * 10 >= tried * 9);
    for (int i = 0; i < NCHURN; i++)
        close(churn[i]);
    assert_true(daemon_alive(&d));
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);
    harness_rmtree(d.dir);
}

/* Only complete messages count as activity: a live client trickling one PING byte by byte is
 * cut at the idle limit. */
static void test_trickle_is_idle(void **st)
{
    (void)st;
    daemon_proc d;
    start(&d, TORUS, "--idle-timeout", "1.5", "--stats-interval", "0");
    tclient c;
    assert_int_equal(tclient_open(&c, d.addr), 0);
    assert_int_equal(tclient_hello(&c, NULL, 1u), 0);
    for (int k = 0; k < harness_polls(100) && !c.live; k++)
        tclient_pump(&c, 20);
    assert_true(c.live);
    /* the source done and the mesh sent: no more bytes to this client */
    assert_int_equal(tclient_wait_quiet(&c, 30000), 0);
    proto_msg m;
    memset(&m, 0, sizeof m);
    m.h.type = PROTO_PING;
    m.h.version = PROTO_VERSION;
    m.h.seq = c.hseq;
    proto_buf b = {0};
    assert_int_equal(proto_encode(&b, &m, PROTO_CODING_RAW), 0);
    /* one byte every 150 ms, never the last one; the trickle is still going when the loop
     * ends (b.n - 2 rounds, well over the idle limit) */
    size_t sent = 0;
    for (int round = 0; round < (int)b.n - 2 && !c.closed; round++) {
        if (send(c.fd, b.p + sent, 1, MSG_NOSIGNAL) == 1)
            sent++;
        tclient_pump(&c, 150);
    }
    assert_true(c.closed);
    assert_int_equal(c.error_code, PROTO_E_TIMEOUT);
    proto_buf_free(&b);
    tclient_close(&c);
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);
    harness_rmtree(d.dir);
}

static void request_stats(tclient *c)
{
    proto_msg m;
    memset(&m, 0, sizeof m);
    m.h.type = PROTO_STATS;
    assert_int_equal(tclient_send(c, &m), 0);
    uint64_t n0 = c->stats_count;
    /* until the reply is in (a deadline, not a count of polls: a loaded machine is slow) */
    uint64_t end = fcc_now_ms() + (uint64_t)harness_ms(10000);
    while (c->stats_count == n0 && !c->closed && fcc_now_ms() < end)
        tclient_pump(c, 20);
    assert_true(c->stats_count > n0);
}

/* A client whose output is backed up (a tiny receive buffer, never read) half-closes inside a
 * message: its session answers E_TRUNCATED behind the queued output and closes; meanwhile its
 * end of stream must not keep the network thread busy. Measured through STATS net_events over a
 * second: a readable end of stream polled again and again made ~6000 events a second; idle
 * (the reader's own deltas and STATS) is a few dozen. */
static void test_half_close_with_output_backed_up(void **st)
{
    (void)st;
    daemon_proc d;
    start(&d, "sim:scene=moving,mode=depth,fps=30,width=160,height=120", NULL, NULL, NULL, NULL);
    tclient mon;
    assert_int_equal(tclient_open(&mon, d.addr), 0);
    assert_int_equal(tclient_hello(&mon, NULL, 1u), 0);
    int fd = harness_connect(d.addr);
    assert_true(fd >= 0);
    int small = 4096;
    setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &small, sizeof small);
    uint8_t h[512];
    size_t n = hello_bytes(h, sizeof h, "");
    assert_int_equal(send(fd, h, n, MSG_NOSIGNAL), (ssize_t)n);
    sleep_ms(800); /* the snapshot fills its buffers */
    assert_int_equal(send(fd, "FCC", 3, MSG_NOSIGNAL), 3);
    assert_int_equal(shutdown(fd, SHUT_WR), 0);
    sleep_ms(100);
    request_stats(&mon);
    int64_t e0 = tclient_stat(&mon, "net_events");
    sleep_ms(1000);
    request_stats(&mon);
    int64_t e1 = tclient_stat(&mon, "net_events");
    print_message("net_events over 1 s after the half-close: %lld\n", (long long)(e1 - e0));
    assert_true(e0 > 0);
    assert_true(e1 - e0 < 1000);
    assert_true(daemon_alive(&d));
    close(fd);
    tclient_close(&mon);
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);
}

static void test_state_folder_missing(void **st)
{
    (void)st;
    char dir[256], state[400], sock[400], bin[512], errp[400];
    assert_int_equal(harness_tmpdir(dir, sizeof dir), 0);
    snprintf(state, sizeof state, "%s/no-such-folder/state.fccm", dir);
    snprintf(sock, sizeof sock, "unix:%s/d.sock", dir);
    snprintf(errp, sizeof errp, "%s/err.txt", dir);
    const char *argv[] = {harness_bin("fccmeshd", bin, sizeof bin), "--source", TORUS, "--state", state, "--listen",
                          sock, NULL};
    /* refused at once (a daemon that starts would run until the timeout: -1) */
    assert_int_equal(run_cmd(argv, 10000, NULL, errp), 1);
    char *e = read_file_all(errp, NULL);
    assert_non_null(e);
    print_message("%s", e);
    assert_non_null(strstr(e, state));
    assert_null(strstr(e, "listening on"));
    free(e);
    harness_rmtree(dir);
}

static void touch(const char *dir, const char *name)
{
    char p[600];
    snprintf(p, sizeof p, "%s/%s", dir, name);
    FILE *f = fopen(p, "w");
    assert_non_null(f);
    fputs("half a save\n", f);
    fclose(f);
}

static int exists_in(const char *dir, const char *name)
{
    char p[600];
    snprintf(p, sizeof p, "%s/%s", dir, name);
    return access(p, F_OK) == 0;
}

static void test_stale_temporaries(void **st)
{
    (void)st;
    char dir[256], state[400];
    assert_int_equal(harness_tmpdir(dir, sizeof dir), 0);
    snprintf(state, sizeof state, "%s/state.fccm", dir);
    touch(dir, "state.fccm.tmp-a1B2c3");   /* names of killed saves: removed */
    touch(dir, "state.fccm.tmp-zzzzzz");
    touch(dir, "other.fccm.tmp-a1B2c3");   /* not ours: kept */
    touch(dir, "state.fccm.tmp-toolong");
    touch(dir, "state.fccm.keep");
    daemon_proc d;
    const char *args[] = {"--source", TORUS, "--log-level", "warn", "--state", state, NULL};
    assert_int_equal(daemon_start(&d, dir, args), 0);
    assert_false(exists_in(dir, "state.fccm.tmp-a1B2c3"));
    assert_false(exists_in(dir, "state.fccm.tmp-zzzzzz"));
    assert_true(exists_in(dir, "other.fccm.tmp-a1B2c3"));
    assert_true(exists_in(dir, "state.fccm.tmp-toolong"));
    assert_true(exists_in(dir, "state.fccm.keep"));
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);
    harness_rmtree(dir);
}

static void quiet_client(tclient *c, const char *addr)
{
    assert_int_equal(tclient_open(c, addr), 0);
    assert_int_equal(tclient_hello(c, NULL, 1u), 0);
    assert_int_equal(tclient_wait_quiet(c, 20000), 0);
}

static void test_checkpoint_survives_sigkill(void **st)
{
    (void)st;
    char dir[256], state[400], ply[400], bin[512];
    assert_int_equal(harness_tmpdir(dir, sizeof dir), 0);
    snprintf(state, sizeof state, "%s/state.fccm", dir);
    snprintf(ply, sizeof ply, "%s/state.ply", dir);
    daemon_proc d;
    /* a source that waits for the worker (fps=0: unpaced, the capture blocks on a full queue
     * instead of dropping), so that every life integrates every slice whatever the load: a
     * paced source drops frames when the worker falls behind, a different some in each life */
    const char *args[] = {"--source", "sim:scene=torus,mode=slices,fps=0", "--log-level", "warn", "--state", state,
                          "--checkpoint-interval", "0.3", "--stats-interval", "0.2", NULL};
    assert_int_equal(daemon_start(&d, dir, args), 0);
    tclient c;
    quiet_client(&c, d.addr);
    mesh before = {0};
    assert_int_equal(tclient_mesh(&c, &before), 0);
    assert_true(before.nt > 0);
    request_stats(&c);
    assert_int_equal(tclient_stat(&c, "frames_dropped"), 0); /* every slice is in the mesh */
    assert_true(tclient_stat(&c, "frames_integrated") > 0);
    assert_int_equal(tclient_stat(&c, "frames_integrated"), tclient_stat(&c, "frames_in"));
    uint64_t epoch1 = c.epoch;
    /* wait for a checkpoint of the finished grid (every frame in it), then two more intervals */
    int64_t n = 0, frames = -1, in_ckpt = -2;
    for (uint64_t end = fcc_now_ms() + (uint64_t)harness_ms(30000); in_ckpt != frames && fcc_now_ms() < end;) {
        tclient_pump(&c, 50);
        request_stats(&c);
        n = tclient_stat(&c, "checkpoints");
        frames = tclient_stat(&c, "frames_integrated");
        in_ckpt = tclient_stat(&c, "checkpoint_frames");
    }
    assert_true(n >= 1);
    assert_int_equal(in_ckpt, frames);
    assert_int_equal(tclient_stat(&c, "checkpoint_failures"), 0);
    double copy_ms = -1, write_ms = -1;
    for (unsigned i = 0; i < c.stats.n; i++) {
        if (!strcmp(c.stats.e[i].key, "checkpoint_copy_ms"))
            copy_ms = c.stats.e[i].v.f;
        if (!strcmp(c.stats.e[i].key, "checkpoint_write_ms"))
            write_ms = c.stats.e[i].v.f;
    }
    print_message("checkpoint of %lld blocks: copy %.3f ms (worker), write %.3f ms (background)\n",
                  (long long)tclient_stat(&c, "blocks"), copy_ms, write_ms);
    sleep_ms(700);
    tclient_close(&c);
    assert_int_equal(daemon_stop(&d, SIGKILL, 10000), 128 + SIGKILL);

    /* what the killed daemon left loads and meshes */
    const char *ex[] = {harness_bin("fccmesh-extract", bin, sizeof bin), "--state", state, "--out", ply, NULL};
    assert_int_equal(run_cmd(ex, 30000, NULL, NULL), 0);
    assert_true(file_size(ply) > 0);

    /* the next life: the same mesh, a new epoch */
    daemon_proc d2;
    assert_int_equal(daemon_start(&d2, dir, args), 0);
    tclient c2;
    quiet_client(&c2, d2.addr);
    mesh after = {0};
    assert_int_equal(tclient_mesh(&c2, &after), 0);
    assert_true(mesh_equal(&before, &after));
    assert_true(c2.epoch != epoch1);
    tclient_close(&c2);
    assert_int_equal(daemon_stop(&d2, SIGKILL, 10000), 128 + SIGKILL);
    /* and the one after: killed again before any new checkpoint, still a new epoch */
    daemon_proc d3;
    assert_int_equal(daemon_start(&d3, dir, args), 0);
    tclient c3;
    quiet_client(&c3, d3.addr);
    assert_true(c3.epoch != epoch1 && c3.epoch != c2.epoch);
    tclient_close(&c3);
    assert_int_equal(daemon_stop(&d3, SIGTERM, 10000), 0);
    mesh_free(&before);
    mesh_free(&after);
    harness_rmtree(dir);
}

static void test_save_over_file_size_limit(void **st)
{
    (void)st;
    char dir[256], state[400];
    assert_int_equal(harness_tmpdir(dir, sizeof dir), 0);
    snprintf(state, sizeof state, "%s/state.fccm", dir);
    daemon_proc d;
    const char *args[] = {"--source", TORUS, "--log-level", "warn", "--state", state, NULL};
    assert_int_equal(daemon_start(&d, dir, args), 0);
    tclient c;
    quiet_client(&c, d.addr);
    tclient_close(&c);
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);
    size_t len0 = 0;
    uint8_t *old = (uint8_t *)read_file_all(state, &len0);
    assert_non_null(old);
    assert_true(len0 > 4096);

    /* ulimit -f: the next save cannot fit */
    harness_child_rlimit(RLIMIT_FSIZE, (long long)(len0 / 2));
    daemon_proc d2;
    int rc = daemon_start(&d2, dir, args);
    harness_child_rlimit(0, -1);
    assert_int_equal(rc, 0);
    quiet_client(&c, d2.addr);
    tclient_close(&c);
    int status = daemon_stop(&d2, SIGTERM, 10000);
    char *log = daemon_log(&d2);
    assert_non_null(log);
    print_message("exit %d; %s", status, strstr(log, "cannot save") ? strstr(log, "cannot save") : "(no message)\n");
    assert_int_equal(status, 1);
    assert_non_null(strstr(log, "cannot save state"));
    assert_non_null(strstr(log, strerror(EFBIG)));
    free(log);
    /* the old state is intact, no temporary left */
    size_t len1 = 0;
    uint8_t *now = (uint8_t *)read_file_all(state, &len1);
    assert_non_null(now);
    assert_int_equal(len1, len0);
    assert_memory_equal(now, old, len0);
    free(now);
    free(old);
    harness_rmtree(dir);
}

/* A WebSocket upgrade to 127.0.0.1:port with these Origin (NULL: none) and Host headers:
 * the HTTP status, or -1. */
/* A TCP connection to 127.0.0.1:port whose reads time out after timeout_s; -1 if refused. */
static int loopback_connect(int port, int timeout_s)
{
    int s = socket(AF_INET, SOCK_STREAM, 0);
    assert_true(s >= 0);
    struct sockaddr_in sin;
    memset(&sin, 0, sizeof sin);
    sin.sin_family = AF_INET;
    sin.sin_port = htons((uint16_t)port);
    sin.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    struct timeval tv = {timeout_s, 0};
    setsockopt(s, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    if (connect(s, (struct sockaddr *)&sin, sizeof sin)) {
        close(s);
        return -1;
    }
    return s;
}

static int ws_upgrade(int port, const char *origin, const char *host)
{
    int s = loopback_connect(port, 5);
    if (s < 0)
        return -1;
    char req[768];
    int n = snprintf(req, sizeof req,
                     "GET /ws HTTP/1.1\r\nHost: %s\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                     "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n"
                     "Sec-WebSocket-Protocol: fccmesh\r\n%s%s%s\r\n",
                     host, origin ? "Origin: " : "", origin ? origin : "", origin ? "\r\n" : "");
    assert_int_equal(send(s, req, (size_t)n, MSG_NOSIGNAL), n);
    char resp[1024];
    size_t got = 0;
    while (got < sizeof resp - 1) {
        ssize_t k = recv(s, resp + got, sizeof resp - 1 - got, 0);
        if (k <= 0)
            break;
        got += (size_t)k;
        resp[got] = 0;
        if (strstr(resp, "\r\n\r\n"))
            break;
    }
    resp[got] = 0;
    close(s);
    int code = -1;
    if (sscanf(resp, "HTTP/1.1 %d", &code) != 1)
        return -1;
    return code;
}

/* The daemon on TORUS with the viewer on 127.0.0.1 (a one-line index.html in its folder dir)
 * and one more flag k v: the viewer's port, read from the log. */
static int start_viewer(daemon_proc *d, char *dir, size_t dn, const char *k, const char *v)
{
    char index[400];
    assert_int_equal(harness_tmpdir(dir, dn), 0);
    snprintf(index, sizeof index, "%s/index.html", dir);
    FILE *f = fopen(index, "w");
    assert_non_null(f);
    fputs("<!doctype html><title>t</title>\n", f);
    fclose(f);
    const char *args[] = {"--source", TORUS, "--http", "127.0.0.1:0", "--web-root", dir, k, v, NULL};
    assert_int_equal(daemon_start(d, dir, args), 0);
    int port = 0;
    for (int i = 0; i < harness_polls(100) && !port; i++) {
        char *log = daemon_log(d);
        const char *at = log ? strstr(log, "viewer on http://127.0.0.1:") : NULL;
        if (at)
            port = atoi(at + strlen("viewer on http://127.0.0.1:"));
        free(log);
        if (!port)
            sleep_ms(50);
    }
    assert_true(port > 0);
    return port;
}

static void test_websocket_origin(void **st)
{
    (void)st;
    char dir[256];
    daemon_proc d;
    int port = start_viewer(&d, dir, sizeof dir, "--http-origin", "http://viewer.example:8080");
    char o_lo[64], o_lh[64], o_evil[64], h_lo[64], h_evil[64];
    snprintf(o_lo, sizeof o_lo, "http://127.0.0.1:%d", port);
    snprintf(o_lh, sizeof o_lh, "http://localhost:%d", port);
    snprintf(o_evil, sizeof o_evil, "http://rebind.example:%d", port);
    snprintf(h_lo, sizeof h_lo, "127.0.0.1:%d", port);
    snprintf(h_evil, sizeof h_evil, "rebind.example:%d", port);
    /* a DNS-rebinding page: its own name for 127.0.0.1 in Origin and Host */
    assert_int_not_equal(ws_upgrade(port, o_evil, h_evil), 101);
    /* loopback pages, and a genuine localhost Origin with a 127.0.0.1 Host */
    assert_int_equal(ws_upgrade(port, o_lo, h_lo), 101);
    assert_int_equal(ws_upgrade(port, o_lh, h_lo), 101);
    /* a loopback Origin but a foreign Host, a foreign Origin with a loopback Host */
    assert_int_not_equal(ws_upgrade(port, o_lh, h_evil), 101);
    assert_int_not_equal(ws_upgrade(port, o_evil, h_lo), 101);
    /* the listed origin (behind a proxy that keeps its Host) */
    assert_int_equal(ws_upgrade(port, "http://viewer.example:8080", "viewer.example:8080"), 101);
    /* a tool without Origin */
    assert_int_equal(ws_upgrade(port, NULL, h_lo), 101);
    assert_true(daemon_alive(&d));
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);
    harness_rmtree(dir);
}

static char g_error_text[1100];
static void keep_error_text(tclient *c, const proto_msg *m)
{
    (void)c;
    if (m->h.type == PROTO_ERROR)
        snprintf(g_error_text, sizeof g_error_text, "%s", m->u.error.text);
}

/* One HELLO on a fresh connection; the ERROR code (0: welcomed), its text in g_error_text. */
static int hello_once(const daemon_proc *d, const char *token)
{
    tclient c;
    assert_int_equal(tclient_open(&c, d->addr), 0);
    c.on_msg = keep_error_text;
    g_error_text[0] = 0;
    (void)tclient_hello(&c, token, 1u);
    for (int k = 0; k < harness_polls(100) && !c.closed && !c.welcomed; k++)
        tclient_pump(&c, 20);
    int code = c.welcomed ? 0 : c.error_code;
    tclient_close(&c);
    return code;
}

static void test_bad_tokens_throttled(void **st)
{
    (void)st;
    daemon_proc d;
    start(&d, TORUS, "--token", "open-sesame", NULL, NULL);
    assert_int_equal(hello_once(&d, "open-sesame"), 0);
    for (int i = 0; i < 5; i++) {
        assert_int_equal(hello_once(&d, "guess"), PROTO_E_AUTH);
        assert_string_equal(g_error_text, "bad token");
    }
    /* five failures from this peer: even the right token waits now */
    assert_int_equal(hello_once(&d, "open-sesame"), PROTO_E_AUTH);
    assert_non_null(strstr(g_error_text, "too many failed token attempts"));
    for (int i = 0; i < 20; i++)
        assert_int_equal(hello_once(&d, "guess"), PROTO_E_AUTH);
    char *log = daemon_log(&d);
    assert_non_null(log);
    int lines = 0;
    for (const char *p = log; (p = strstr(p, "bad token from")); p++)
        lines++;
    print_message("%d log lines for 5 bad tokens (then throttled)\n", lines);
    assert_true(lines >= 1 && lines <= 2);   /* rate-limited */
    assert_non_null(strstr(log, "failed token attempts from uid"));
    free(log);
    assert_true(daemon_alive(&d));
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);
    harness_rmtree(d.dir);
}

/* One HELLO with token through the viewer's WebSocket bridge at 127.0.0.1:port: upgrade, the
 * HELLO as one masked binary frame (mask 0), then read until the daemon's answer has come and
 * the bridge closes (or 3 s). */
static void ws_hello_once(int port, const char *token)
{
    int s = loopback_connect(port, 3);
    assert_true(s >= 0);
    char req[512];
    int n = snprintf(req, sizeof req,
                     "GET /ws HTTP/1.1\r\nHost: 127.0.0.1:%d\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                     "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n"
                     "Sec-WebSocket-Protocol: fccmesh\r\n\r\n",
                     port);
    assert_int_equal(send(s, req, (size_t)n, MSG_NOSIGNAL), n);
    char resp[1024];
    ssize_t got = recv(s, resp, sizeof resp - 1, 0);
    assert_true(got > 12 && !memcmp(resp, "HTTP/1.1 101", 12));
    uint8_t h[512], frame[600];
    size_t hn = hello_bytes(h, sizeof h, token);
    frame[0] = 0x82;
    frame[1] = (uint8_t)(0x80 | 126);
    frame[2] = (uint8_t)(hn >> 8), frame[3] = (uint8_t)hn;
    memset(frame + 4, 0, 4);
    memcpy(frame + 8, h, hn);
    assert_int_equal(send(s, frame, 8 + hn, MSG_NOSIGNAL), (ssize_t)(8 + hn));
    for (int k = 0; k < 30 && recv(s, resp, sizeof resp, 0) > 0; k++)
        ;
    close(s);
}

/* Wrong tokens sent through the viewer's bridge throttle that browser (its own identity, "ws
 * ADDRESS"), not every client: before, every bridged WebSocket reached the daemon from its own
 * first listener, so five wrong tokens from one browser refused the right token to everyone
 * of that identity (here: this uid on the unix socket) for 10 s. */
static void test_bad_tokens_through_bridge(void **st)
{
    (void)st;
    char dir[256];
    daemon_proc d;
    int port = start_viewer(&d, dir, sizeof dir, "--token", "open-sesame");
    for (int i = 0; i < 6; i++)
        ws_hello_once(port, "guess");
    char *log = NULL;
    for (int k = 0; k < 50; k++) { /* the throttle's warning names the browser */
        free(log);
        log = daemon_log(&d);
        if (log && strstr(log, "failed token attempts from ws 127.0.0.1"))
            break;
        sleep_ms(50);
    }
    assert_non_null(log);
    assert_non_null(strstr(log, "failed token attempts from ws 127.0.0.1"));
    free(log);
    /* a client of the daemon's own socket, with the right token, is not held back */
    assert_int_equal(hello_once(&d, "open-sesame"), 0);
    assert_true(daemon_alive(&d));
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);
    harness_rmtree(dir);
}

static void test_hello_utf8_and_truncation(void **st)
{
    (void)st;
    daemon_proc d;
    start(&d, TORUS, NULL, NULL, NULL, NULL);
    /* a token that is not UTF-8 (an overlong '/', a lone continuation byte) */
    assert_int_equal(hello_once(&d, "\xc0\xaf"), PROTO_E_VALUE);
    assert_int_equal(hello_once(&d, "ab\x80"), PROTO_E_VALUE);
    assert_int_equal(hello_once(&d, "gr\xc3\xbc\xc3\x9f dich"), 0);   /* UTF-8 is fine */
    /* half a HELLO, then the client closes its sending side: E_TRUNCATED */
    uint8_t h[512];
    size_t n = hello_bytes(h, sizeof h, "");
    tclient c;
    assert_int_equal(tclient_open(&c, d.addr), 0);
    assert_int_equal(send(c.fd, h, n / 2, MSG_NOSIGNAL), (ssize_t)(n / 2));
    shutdown(c.fd, SHUT_WR);
    for (int k = 0; k < harness_polls(100) && !c.closed; k++)
        tclient_pump(&c, 20);
    assert_true(c.closed);
    assert_int_equal(c.error_code, PROTO_E_TRUNCATED);
    tclient_close(&c);
    assert_true(daemon_alive(&d));
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);
    harness_rmtree(d.dir);
}

static void put_le(uint8_t *p, uint64_t v, int n)
{
    for (int i = 0; i < n; i++)
        p[i] = (uint8_t)(v >> (8 * i));
}

static void write_file(const char *path, const uint8_t *p, size_t n)
{
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite(p, 1, n, f), n);
    fclose(f);
}

static void test_state_file_versions(void **st)
{
    (void)st;
    char dir[256], state[400], bad[400], sock[400], errp[400], bin[512];
    assert_int_equal(harness_tmpdir(dir, sizeof dir), 0);
    snprintf(state, sizeof state, "%s/state.fccm", dir);
    snprintf(bad, sizeof bad, "%s/bad.fccm", dir);
    snprintf(sock, sizeof sock, "unix:%s/v.sock", dir);
    snprintf(errp, sizeof errp, "%s/err.txt", dir);
    daemon_proc d;
    const char *args[] = {"--source", TORUS, "--log-level", "warn", "--state", state, NULL};
    assert_int_equal(daemon_start(&d, dir, args), 0);
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);
    size_t len = 0;
    uint8_t *f = (uint8_t *)read_file_all(state, &len);
    assert_non_null(f);
    assert_true(len > 20);
    const char *argv[] = {harness_bin("fccmeshd", bin, sizeof bin), "--source", TORUS, "--state", bad, "--listen",
                          sock, NULL};
    /* a well-formed file of the next format version (checksum recomputed) */
    put_le(f + 8, GRID_FILE_VERSION + 1, 4);
    put_le(f + len - 8, XXH64(f, len - 8, 0), 8);
    write_file(bad, f, len);
    assert_int_equal(run_cmd(argv, 10000, NULL, errp), 1);
    char *e = read_file_all(errp, NULL);
    assert_non_null(e);
    print_message("%s", e);
    assert_non_null(strstr(e, "made by a newer version"));
    free(e);
    /* a flipped version byte (checksum left as it was) */
    put_le(f + 8, GRID_FILE_VERSION, 4);
    put_le(f + len - 8, XXH64(f, len - 8, 0), 8);
    f[11] = 0xff;
    write_file(bad, f, len);
    assert_int_equal(run_cmd(argv, 10000, NULL, errp), 1);
    e = read_file_all(errp, NULL);
    assert_non_null(e);
    print_message("%s", e);
    assert_non_null(strstr(e, "corrupt"));
    assert_null(strstr(e, "newer"));
    free(e);
    free(f);
    harness_rmtree(dir);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_killed_mid_message),
        cmocka_unit_test(test_garbage_and_fuzz),
        cmocka_unit_test(test_token_and_max_clients),
        cmocka_unit_test(test_client_that_never_reads),
        cmocka_unit_test(test_reply_flood_never_read),
        cmocka_unit_test(test_descriptor_exhaustion),
        cmocka_unit_test(test_slowloris), cmocka_unit_test(test_handshake_churn),
        cmocka_unit_test(test_trickle_is_idle),
        cmocka_unit_test(test_half_close_with_output_backed_up), cmocka_unit_test(test_state_folder_missing),
        cmocka_unit_test(test_stale_temporaries),
        cmocka_unit_test(test_checkpoint_survives_sigkill),
        cmocka_unit_test(test_save_over_file_size_limit),
        cmocka_unit_test(test_websocket_origin),
        cmocka_unit_test(test_bad_tokens_throttled), cmocka_unit_test(test_bad_tokens_through_bridge),
        cmocka_unit_test(test_hello_utf8_and_truncation),
        cmocka_unit_test(test_state_file_versions),
    };
    signal(SIGPIPE, SIG_IGN);
    return cmocka_run_group_tests(tests, NULL, NULL);
}
