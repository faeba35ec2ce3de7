/* web_bridge: HTTP static files, WebSocket <-> upstream relay with protocol-message framing,
 * bounded buffering against a browser that does not read, close propagation both ways,
 * origin and frame-type checks, address parsing. The "browser" is a minimal RFC 6455 client
 * written here over a plain TCP socket; the "daemon" is the test holding the other end of
 * each upstream socketpair. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "daemon/web_bridge.h"
#include "base/clock.h"
#include "proto/proto.h"

/* ---- the fake daemon: its ends of the upstream connections land here ---- */
static pthread_mutex_t g_mu = PTHREAD_MUTEX_INITIALIZER;
static int g_fd = -1;
static int g_refuse;

static void to_daemon(int fd)
{
    pthread_mutex_lock(&g_mu);
    g_fd = fd;
    pthread_mutex_unlock(&g_mu);
}

/* Deadlines stretch by FCCMESH_TEST_SLOW (at least 1), x3 under FCCMESH_SANITIZED: waits end
 * when their condition holds, so a large factor costs time only on failure. */
static double test_slow(void)
{
    const char *e = getenv("FCCMESH_TEST_SLOW"), *z = getenv("FCCMESH_SANITIZED");
    double f = e && *e ? atof(e) : 1;
    f = f >= 1 && f <= 100 ? f : 1;
    return z && *z == '1' ? 3 * f : f;
}

/* The fixture's open_upstream: a non-blocking socketpair, one end to the bridge. */
static int upstream_pair(void *ctx, const char *peer)
{
    (void)ctx;
    (void)peer;
    int sv[2];
    if (g_refuse || socketpair(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0, sv))
        return -1;
    to_daemon(sv[1]);
    return sv[0];
}

static int take_daemon_fd(void)
{
    double t0 = fcc_now_s();
    while (fcc_now_s() - t0 < 5 * test_slow()) {
        pthread_mutex_lock(&g_mu);
        int fd = g_fd;
        g_fd = -1;
        pthread_mutex_unlock(&g_mu);
        if (fd >= 0)
            return fd;
        usleep(2000);
    }
    return -1;
}

/* ---- fixture: a bridge over a temp static dir ---- */
typedef struct { web_bridge *b; char dir[64]; int port; } fx;

static int setup(void **state)
{
    fx *f = calloc(1, sizeof *f);
    strcpy(f->dir, "/tmp/fccmesh-webtest-XXXXXX");
    if (!mkdtemp(f->dir))
        return -1;
    char p[128];
    snprintf(p, sizeof p, "%s/index.html", f->dir);
    FILE *fp = fopen(p, "w");
    fputs("<!doctype html><title>fccmesh test page</title>\n", fp);
    fclose(fp);
    char err[256];
    f->b = web_bridge_start("127.0.0.1:0", f->dir, 0, upstream_pair, NULL, err, sizeof err);
    if (!f->b) {
        fprintf(stderr, "%s\n", err);
        return -1;
    }
    f->port = web_bridge_port(f->b);
    g_refuse = 0;
    *state = f;
    return 0;
}

static int teardown(void **state)
{
    fx *f = *state;
    web_bridge_stop(f->b);
    char p[128];
    snprintf(p, sizeof p, "%s/index.html", f->dir);
    unlink(p);
    rmdir(f->dir);
    free(f);
    return 0;
}

/* ---- a tiny WebSocket client ---- */
static int tcp_connect(int port)
{
    int s = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    struct sockaddr_in a = {.sin_family = AF_INET, .sin_port = htons((uint16_t)port)};
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    assert_int_equal(connect(s, (struct sockaddr *)&a, sizeof a), 0);
    struct timeval tv = {5, 0};
    setsockopt(s, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    return s;
}

static void send_all(int s, const void *p, size_t n)
{
    while (n) {
        ssize_t k = send(s, p, n, MSG_NOSIGNAL);
        assert_true(k > 0);
        p = (const uint8_t *)p + k;
        n -= (size_t)k;
    }
}

static int recv_all(int s, void *p, size_t n)
{
    while (n) {
        ssize_t k = recv(s, p, n, 0);
        if (k <= 0)
            return -1;
        p = (uint8_t *)p + k;
        n -= (size_t)k;
    }
    return 0;
}

/* Handshake; returns the HTTP status code. */
static int ws_handshake(int s, int port, const char *origin)
{
    char req[512];
    int n = snprintf(req, sizeof req,
                     "GET /ws HTTP/1.1\r\nHost: 127.0.0.1:%d\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                     "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n"
                     "Sec-WebSocket-Protocol: fccmesh\r\n%s%s%s\r\n",
                     port, origin ? "Origin: " : "", origin ? origin : "", origin ? "\r\n" : "");
    send_all(s, req, (size_t)n);
    char resp[2048];
    size_t got = 0;
    while (got < sizeof resp - 1) {
        ssize_t k = recv(s, resp + got, 1, 0);
        if (k <= 0)
            break;
        got++;
        resp[got] = 0;
        if (got >= 4 && !memcmp(resp + got - 4, "\r\n\r\n", 4))
            break;
    }
    resp[got] = 0;
    int code = 0;
    if (sscanf(resp, "HTTP/1.1 %d", &code) != 1)
        return -1;
    return code;
}

static void ws_send(int s, int opcode, const void *data, size_t n)
{
    uint8_t h[14];
    size_t hl = 0;
    h[hl++] = (uint8_t)(0x80 | opcode);
    if (n < 126)
        h[hl++] = (uint8_t)(0x80 | n);
    else if (n < 65536) {
        h[hl++] = 0x80 | 126;
        h[hl++] = (uint8_t)(n >> 8);
        h[hl++] = (uint8_t)n;
    } else {
        h[hl++] = 0x80 | 127;
        for (int i = 7; i >= 0; i--)
            h[hl++] = (uint8_t)((uint64_t)n >> (8 * i));
    }
    const uint8_t mask[4] = {0x12, 0x34, 0x56, 0x78};
    memcpy(h + hl, mask, 4);
    hl += 4;
    send_all(s, h, hl);
    uint8_t *m = malloc(n + 1);
    for (size_t i = 0; i < n; i++)
        m[i] = ((const uint8_t *)data)[i] ^ mask[i & 3];
    send_all(s, m, n);
    free(m);
}

/* Next whole message: returns its opcode (2 binary, 8 close) or -1; *out malloc'd. */
static int ws_recv_msg(int s, uint8_t **out, size_t *len, int *fragments)
{
    uint8_t *buf = NULL;
    size_t n = 0;
    int op = -1, nfrag = 0;
    for (;;) {
        uint8_t h[2];
        if (recv_all(s, h, 2))
            goto fail;
        int fin = h[0] & 0x80, fop = h[0] & 0x0f;
        uint64_t l = h[1] & 0x7f;
        assert_false(h[1] & 0x80); /* server frames are unmasked */
        if (l == 126) {
            uint8_t e[2];
            if (recv_all(s, e, 2))
                goto fail;
            l = (uint64_t)e[0] << 8 | e[1];
        } else if (l == 127) {
            uint8_t e[8];
            if (recv_all(s, e, 8))
                goto fail;
            l = 0;
            for (int i = 0; i < 8; i++)
                l = l << 8 | e[i];
        }
        uint8_t *nb = realloc(buf, n + l + 1);
        assert_non_null(nb);
        buf = nb;
        if (recv_all(s, buf + n, l))
            goto fail;
        if (fop >= 8) { /* control frame: a close ends it, pings are ignored here */
            if (fop == 8) {
                memmove(buf, buf + n, l);
                *out = buf;
                *len = l;
                return 8;
            }
            continue;
        }
        if (op < 0) {
            assert_true(fop != 0);
            op = fop;
        } else {
            assert_int_equal(fop, 0); /* continuation */
        }
        n += l;
        nfrag++;
        if (fin)
            break;
    }
    *out = buf;
    *len = n;
    if (fragments)
        *fragments = nfrag;
    return op;
fail:
    free(buf);
    return -1;
}

static int ws_open(fx *f, int *daemon_fd)
{
    int s = tcp_connect(f->port);
    assert_int_equal(ws_handshake(s, f->port, NULL), 101);
    *daemon_fd = take_daemon_fd();
    assert_true(*daemon_fd >= 0);
    return s;
}

/* A protocol message: header with the given payload length, payload bytes a pattern. */
static uint8_t *make_msg(uint32_t payload, uint8_t tag, size_t *n)
{
    uint8_t *m = malloc(PROTO_HEADER_SIZE + payload);
    memcpy(m, PROTO_MAGIC, 4); /* header layout of docs/protocol.md, written by hand */
    m[4] = PROTO_VERSION;
    m[5] = PROTO_STATS;
    m[6] = m[7] = 0;
    for (int i = 0; i < 4; i++) {
        m[8 + i] = (uint8_t)(payload >> (8 * i));
        m[12 + i] = (uint8_t)(i == 0 ? tag : 0);
    }
    for (uint32_t i = 0; i < payload; i++)
        m[PROTO_HEADER_SIZE + i] = (uint8_t)(i * 7 + tag);
    *n = PROTO_HEADER_SIZE + payload;
    return m;
}

static void write_blocking(int fd, const uint8_t *p, size_t n)
{
    while (n) {
        ssize_t k = send(fd, p, n, MSG_NOSIGNAL);
        if (k < 0 && (errno == EAGAIN || errno == EINTR)) {
            struct pollfd pf = {fd, POLLOUT, 0};
            poll(&pf, 1, 1000);
            continue;
        }
        assert_true(k > 0);
        p += k;
        n -= (size_t)k;
    }
}

/* ---- tests ---- */

static void test_static_file(void **state)
{
    fx *f = *state;
    int s = tcp_connect(f->port);
    const char *req = "GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n";
    send_all(s, req, strlen(req));
    char buf[4096];
    size_t got = 0;
    ssize_t k;
    while (got < sizeof buf - 1 && (k = recv(s, buf + got, sizeof buf - 1 - got, 0)) > 0)
        got += (size_t)k;
    buf[got] = 0;
    close(s);
    assert_non_null(strstr(buf, "200"));
    assert_non_null(strstr(buf, "fccmesh test page"));
}

static void test_messages_both_ways(void **state)
{
    fx *f = *state;
    int d;
    int s = ws_open(f, &d);
    /* daemon -> browser: 3 messages in one write, one far larger than a fragment */
    size_t n0, n1, n2;
    uint8_t *m0 = make_msg(0, 1, &n0), *m1 = make_msg(200000, 2, &n1), *m2 = make_msg(33, 3, &n2);
    uint8_t *all = malloc(n0 + n1 + n2);
    memcpy(all, m0, n0);
    memcpy(all + n0, m1, n1);
    memcpy(all + n0 + n1, m2, n2);
    write_blocking(d, all, n0 + n1 + n2);
    const uint8_t *want[3] = {m0, m1, m2};
    size_t wlen[3] = {n0, n1, n2};
    for (int i = 0; i < 3; i++) {
        uint8_t *got;
        size_t len;
        int frags = 0;
        assert_int_equal(ws_recv_msg(s, &got, &len, &frags), 2);
        assert_int_equal(len, wlen[i]);
        assert_memory_equal(got, want[i], len);
        if (i == 1)
            assert_true(frags >= 2); /* 200 KB travels as fragments of one message */
        free(got);
    }
    /* browser -> daemon: two binary messages arrive as one byte stream */
    ws_send(s, 2, "FCCM-part-one", 13);
    ws_send(s, 2, "+two", 4);
    char rx[64] = {0};
    size_t got = 0;
    double t0 = fcc_now_s();
    while (got < 17 && fcc_now_s() - t0 < 5 * test_slow()) {
        ssize_t k = recv(d, rx + got, sizeof rx - 1 - got, MSG_DONTWAIT);
        if (k > 0)
            got += (size_t)k;
        else
            usleep(1000);
    }
    assert_string_equal(rx, "FCCM-part-one+two");
    free(m0);
    free(m1);
    free(m2);
    free(all);
    close(s);
    close(d);
}

static void test_slow_browser_is_bounded(void **state)
{
    fx *f = *state;
    int d;
    int s = ws_open(f, &d);
    int sz = 64 << 10; /* keep the kernel's share small so the bridge's bound is what we see */
    setsockopt(s, SOL_SOCKET, SO_RCVBUF, &sz, sizeof sz);
    size_t n;
    uint8_t *m = make_msg(65536 - PROTO_HEADER_SIZE, 9, &n);
    size_t total = 0, limit = (size_t)256 << 20;
    double stalled_since = -1;
    int nmsg = 0;
    size_t off = 0; /* bytes of the current message already written */
    while (total < limit) {
        ssize_t k = send(d, m + off, n - off, MSG_NOSIGNAL | MSG_DONTWAIT);
        if (k > 0) {
            total += (size_t)k;
            off += (size_t)k;
            if (off == n) {
                off = 0;
                nmsg++;
            }
            stalled_since = -1;
            continue;
        }
        assert_true(errno == EAGAIN || errno == EWOULDBLOCK);
        if (stalled_since < 0)
            stalled_since = fcc_now_s();
        else if (fcc_now_s() - stalled_since > 0.5)
            break;
        usleep(2000);
    }
    /* the bridge stopped reading: the daemon's writes blocked long before the cap */
    assert_true(total < ((size_t)48 << 20));
    /* drain it all: the whole messages first, then finish the one cut off and read it */
    for (int i = 0; i <= nmsg; i++) {
        if (i == nmsg) {
            if (!off)
                break;
            write_blocking(d, m + off, n - off);
        }
        uint8_t *got;
        size_t len;
        assert_int_equal(ws_recv_msg(s, &got, &len, NULL), 2);
        assert_int_equal(len, n);
        assert_memory_equal(got, m, n);
        free(got);
    }
    free(m);
    close(s);
    close(d);
}

static void test_daemon_close_flushes_then_closes(void **state)
{
    fx *f = *state;
    int d;
    int s = ws_open(f, &d);
    size_t n;
    uint8_t *m = make_msg(100, 4, &n);
    write_blocking(d, m, n);
    close(d);
    uint8_t *got;
    size_t len;
    assert_int_equal(ws_recv_msg(s, &got, &len, NULL), 2);
    assert_int_equal(len, n);
    assert_memory_equal(got, m, n);
    free(got);
    assert_int_equal(ws_recv_msg(s, &got, &len, NULL), 8);
    assert_true(len >= 2);
    assert_int_equal(got[0] << 8 | got[1], 1000);
    free(got);
    free(m);
    close(s);
}

static void test_browser_close_gives_daemon_eof(void **state)
{
    fx *f = *state;
    int d;
    int s = ws_open(f, &d);
    /* the bridge counts the connection just after it opened the upstream one, which this
     * test's daemon side may accept first: wait for the count */
    double t1 = fcc_now_s();
    while (web_bridge_connections(f->b) != 1 && fcc_now_s() - t1 < 5 * test_slow())
        usleep(1000);
    assert_int_equal(web_bridge_connections(f->b), 1);
    close(s);
    struct pollfd pf = {d, POLLIN, 0};
    assert_int_equal(poll(&pf, 1, (int)(5000 * test_slow())), 1);
    char c;
    assert_int_equal(recv(d, &c, 1, 0), 0);
    close(d);
    double t0 = fcc_now_s();
    while (web_bridge_connections(f->b) != 0 && fcc_now_s() - t0 < 5 * test_slow())
        usleep(2000);
    assert_int_equal(web_bridge_connections(f->b), 0);
}

static void test_bad_stream_closes(void **state)
{
    fx *f = *state;
    int d;
    int s = ws_open(f, &d);
    write_blocking(d, (const uint8_t *)"GARBAGE-GARBAGE-GARBAGE", 23);
    uint8_t *got;
    size_t len;
    assert_int_equal(ws_recv_msg(s, &got, &len, NULL), 8);
    assert_int_equal(got[0] << 8 | got[1], 1011);
    free(got);
    /* and an oversized length field */
    close(s);
    close(d);
    s = ws_open(f, &d);
    size_t n;
    uint8_t *m = make_msg(0, 1, &n);
    m[8] = m[9] = m[10] = m[11] = 0xff;
    write_blocking(d, m, n);
    assert_int_equal(ws_recv_msg(s, &got, &len, NULL), 8);
    assert_int_equal(got[0] << 8 | got[1], 1011);
    free(got);
    free(m);
    close(s);
    close(d);
}

static void test_text_frame_closes(void **state)
{
    fx *f = *state;
    int d;
    int s = ws_open(f, &d);
    ws_send(s, 1, "hello", 5);
    uint8_t *got;
    size_t len;
    assert_int_equal(ws_recv_msg(s, &got, &len, NULL), 8);
    assert_int_equal(got[0] << 8 | got[1], 1003);
    free(got);
    close(s);
    close(d);
}

static void test_foreign_origin_refused(void **state)
{
    fx *f = *state;
    int s = tcp_connect(f->port);
    assert_int_not_equal(ws_handshake(s, f->port, "http://evil.example"), 101);
    close(s);
    char origin[64];
    snprintf(origin, sizeof origin, "http://127.0.0.1:%d", f->port);
    s = tcp_connect(f->port);
    assert_int_equal(ws_handshake(s, f->port, origin), 101);
    int d = take_daemon_fd();
    assert_true(d >= 0);
    close(s);
    close(d);
}

static void test_refused_upstream_closes(void **state)
{
    fx *f = *state;
    g_refuse = 1;
    int s = tcp_connect(f->port);
    int code = ws_handshake(s, f->port, NULL);
    if (code == 101) {
        uint8_t *got;
        size_t len;
        assert_int_equal(ws_recv_msg(s, &got, &len, NULL), 8);
        free(got);
    }
    close(s);
    g_refuse = 0;
}

/* a blocking upstream on a second bridge: the bridge relays to the fd open_upstream returns */
static int upstream(void *ctx, const char *peer)
{
    (void)ctx;
    (void)peer;
    int sv[2];
    if (socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv))
        return -1;
    to_daemon(sv[1]); /* the test's "daemon" end */
    return sv[0];
}

static void test_upstream_mode(void **state)
{
    fx *f = *state;
    char err[256];
    web_bridge *b = web_bridge_start("127.0.0.1:0", f->dir, 0, upstream, NULL, err, sizeof err);
    assert_non_null(b);
    fx g = *f;
    g.b = b;
    g.port = web_bridge_port(b);
    int d;
    int s = ws_open(&g, &d);
    size_t n;
    uint8_t *m = make_msg(70000, 5, &n);
    write_blocking(d, m, n);
    uint8_t *got;
    size_t len;
    assert_int_equal(ws_recv_msg(s, &got, &len, NULL), 2);
    assert_int_equal(len, n);
    assert_memory_equal(got, m, n);
    free(got);
    free(m);
    ws_send(s, 2, "FCCMxyz", 7);
    char rx[8] = {0};
    struct pollfd pf = {d, POLLIN, 0};
    assert_int_equal(poll(&pf, 1, (int)(5000 * test_slow())), 1);
    assert_int_equal(recv(d, rx, 7, MSG_WAITALL), 7);
    assert_string_equal(rx, "FCCMxyz");
    close(s);
    assert_int_equal(poll(&pf, 1, (int)(5000 * test_slow())), 1);
    assert_int_equal(recv(d, rx, 1, 0), 0); /* browser gone: upstream closed */
    close(d);
    web_bridge_stop(b);
}

static void test_parse_addr(void **state)
{
    (void)state;
    char host[64], err[256];
    int port;
    assert_int_equal(web_bridge_parse_addr("127.0.0.1:8080", 0, host, sizeof host, &port, err, sizeof err), 0);
    assert_string_equal(host, "127.0.0.1");
    assert_int_equal(port, 8080);
    assert_int_equal(web_bridge_parse_addr("localhost:0", 0, host, sizeof host, &port, err, sizeof err), 0);
    assert_string_equal(host, "127.0.0.1");
    assert_int_equal(web_bridge_parse_addr("[::1]:9", 0, host, sizeof host, &port, err, sizeof err), 0);
    assert_string_equal(host, "::1");
    assert_int_equal(web_bridge_parse_addr("0.0.0.0:8080", 0, host, sizeof host, &port, err, sizeof err), -1);
    assert_non_null(strstr(err, "loopback"));
    assert_int_equal(web_bridge_parse_addr("0.0.0.0:8080", WEB_BRIDGE_ALLOW_REMOTE, host, sizeof host, &port, err, sizeof err), 0);
    const char *bad[] = {"", "8080", "127.0.0.1", "127.0.0.1:", "127.0.0.1:70000", "127.0.0.1:80x",
                         "example.com:80", "[::1]80", "::1:80", ":80"};
    for (size_t i = 0; i < sizeof bad / sizeof *bad; i++)
        assert_int_equal(web_bridge_parse_addr(bad[i], 0, host, sizeof host, &port, err, sizeof err), -1);
    /* start refuses a missing directory and a directory without index.html */
    assert_null(web_bridge_start("127.0.0.1:0", "/nonexistent/dir", 0, upstream_pair, NULL, err, sizeof err));
    assert_null(web_bridge_start("127.0.0.1:0", "/", 0, upstream_pair, NULL, err, sizeof err));
    assert_non_null(strstr(err, "index.html"));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_parse_addr),
        cmocka_unit_test_setup_teardown(test_static_file, setup, teardown),
        cmocka_unit_test_setup_teardown(test_messages_both_ways, setup, teardown),
        cmocka_unit_test_setup_teardown(test_slow_browser_is_bounded, setup, teardown),
        cmocka_unit_test_setup_teardown(test_daemon_close_flushes_then_closes, setup, teardown),
        cmocka_unit_test_setup_teardown(test_browser_close_gives_daemon_eof, setup, teardown),
        cmocka_unit_test_setup_teardown(test_bad_stream_closes, setup, teardown),
        cmocka_unit_test_setup_teardown(test_text_frame_closes, setup, teardown),
        cmocka_unit_test_setup_teardown(test_foreign_origin_refused, setup, teardown),
        cmocka_unit_test_setup_teardown(test_refused_upstream_closes, setup, teardown),
        cmocka_unit_test_setup_teardown(test_upstream_mode, setup, teardown),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
