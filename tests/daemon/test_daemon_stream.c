/* The real fccmeshd, three stream behaviours:
 *   - SUBSCRIBE with a region (lattice and world frame): the client then holds exactly the
 *     blocks whose box meets the region, each bit for bit the block an unfiltered client of
 *     the same daemon holds; every record after the subscription's SNAPSHOT BEGIN (snapshot
 *     and deltas) is such a block; SUBSCRIBE "all" brings the whole mesh back; an invalid
 *     region (lo > hi, NaN, unknown frame, "all" with a box) is ERROR E_VALUE and that client
 *     alone is cut off;
 *   - --record FILE on a finite sim source, then a second daemon on replay:FILE,rate=0: the
 *     two daemons' client meshes are equal bit for bit; for depth both run with a one-frame
 *     queue, which a sim at fps=0 and a replay at rate=0 (paced by no clock) must wait on
 *     rather than drop frames from;
 *   - a client with a tiny SO_RCVBUF reading 100 bytes at a time with pauses while the stream
 *     runs (so the daemon's shared DELTA frames go out in partial sendmsg calls) ends with
 *     exactly the fast client's mesh, with no sequence gap and no decode error.
 * Block boxes: docs/protocol.md §5.1 (block b covers lattice positions b·B .. b·B+B−1); the
 * daemon widens that by the reach of a block's cells, so the exact checks use region faces in
 * block interiors (where the two readings agree) and a face-on-block-edge region is checked
 * to lie between them.
 */
#include <float.h>
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <arpa/inet.h>
#include <errno.h>
#include <math.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>
#include "mesh/mesh_surface.h"
#include "mesh/mesh_topology.h"
#include "grid/grid.h"
#include "base/clock.h"
#include "harness.h"

#define ALL_CODINGS ((1u << PROTO_CODING_RAW) | (1u << PROTO_CODING_MESHOPT) | (1u << PROTO_CODING_ZSTD) | (1u << PROTO_CODING_DIFF))

static void start_daemon(daemon_proc *d, const char *dir, const char *source, const char *k1, const char *v1,
                         const char *k2, const char *v2)
{
    const char *args[] = {"--source", source, "--queue-frames", "4096", "--log-level", "warn", k1, v1, k2, v2, NULL};
    assert_int_equal(daemon_start(d, dir, args), 0);
}

/* Pump until the first snapshot is complete. */
static void wait_live(tclient *c)
{
    uint64_t end = fcc_now_ms() + (uint64_t)harness_ms(20000);
    while (!c->live && !c->closed && fcc_now_ms() < end)
        assert_int_equal(tclient_pump(c, 20), 0);
    assert_true(c->live);
}

/* ---- regions ---- */

typedef struct region {
    double lo[3], hi[3];   /* lattice coordinates */
} region;

/* Does block id's box meet r? pad 0: the §5.1 box b·B .. b·B+B−1; pad 1: widened by one
 * lattice unit each way. */
static int block_meets(block_id id, const region *r, int B, int pad)
{
    int b[3];
    block_id_unpack(id, b);
    for (int i = 0; i < 3; i++) {
        double lo = (double)b[i] * B - pad, hi = (double)b[i] * B + B - 1 + pad;
        if (hi < r->lo[i] || lo > r->hi[i])
            return 0;
    }
    return 1;
}

/* Watches a region client: after the SUBSCRIBE went out, the next SNAPSHOT BEGIN starts the
 * filtered stream; every record from then on must meet the region (padded box). */
typedef struct watch {
    region r;
    int B;
    int subscribed, filtered;
    uint64_t outside, records, deltas, delta_records;
} watch;

static watch *g_watch[8];
static tclient *g_watched[8];

static void on_msg(tclient *c, const proto_msg *m)
{
    watch *w = NULL;
    for (int i = 0; i < 8; i++)
        if (g_watched[i] == c)
            w = g_watch[i];
    if (!w || (m->h.type != PROTO_SNAPSHOT && m->h.type != PROTO_DELTA))
        return;
    if (m->h.type == PROTO_SNAPSHOT && (m->h.flags & PROTO_FLAG_BEGIN) && w->subscribed)
        w->filtered = 1;
    if (!w->filtered)
        return;
    const proto_blocks *x = &m->u.blocks;
    for (size_t i = 0; i < x->d.n; i++) {
        w->records++;
        if (!block_meets(x->d.u[i].id, &w->r, w->B, 1))
            w->outside++;
    }
    if (m->h.type == PROTO_DELTA) {
        w->deltas++;
        w->delta_records += x->d.n;
    }
}

static void watch_client(int slot, tclient *c, watch *w)
{
    g_watch[slot] = w;
    g_watched[slot] = c;
    c->on_msg = on_msg;
}

static void unwatch_all(void)
{
    memset(g_watch, 0, sizeof g_watch);
    memset(g_watched, 0, sizeof g_watched);
}

static int send_subscribe(tclient *c, int frame, const double lo[3], const double hi[3])
{
    proto_msg m;
    memset(&m, 0, sizeof m);
    m.h.type = PROTO_SUBSCRIBE;
    m.u.subscribe.frame = (uint8_t)frame;
    memcpy(m.u.subscribe.lo, lo, sizeof m.u.subscribe.lo);
    memcpy(m.u.subscribe.hi, hi, sizeof m.u.subscribe.hi);
    return tclient_send(c, &m);
}

/* got holds exactly the blocks of all that meet r (pad 0 and pad 1 agree there), each with
 * the same revision and the same mesh. */
static void assert_region_exact(const tclient *got, const tclient *all, const region *r, int B)
{
    size_t want = 0, n = mesh_store_count(all->store);
    for (size_t i = 0; i < n; i++) {
        block_id id;
        uint64_t rev, rev2;
        const mesh *m = mesh_store_at(all->store, i, &id, &rev);
        int strict = block_meets(id, r, B, 0), padded = block_meets(id, r, B, 1);
        assert_int_equal(strict, padded);   /* the region's faces are inside blocks */
        const mesh *g = mesh_store_find(got->store, id, &rev2);
        if (!strict) {
            assert_null(g);
            continue;
        }
        want++;
        assert_non_null(g);
        assert_true(rev == rev2);
        assert_true(mesh_equal(g, m));
    }
    assert_true(want > 0 && want < n);   /* the region cuts the mesh */
    assert_int_equal(mesh_store_count(got->store), want);
}

/* Each block all holds that meets r's §5.1 box is in got, same mesh; got holds no block
 * beyond the padded box and none all does not hold. */
static void assert_region_between(const tclient *got, const tclient *all, const region *r, int B)
{
    size_t n = mesh_store_count(all->store), inside = 0;
    for (size_t i = 0; i < n; i++) {
        block_id id;
        uint64_t rev, rev2;
        const mesh *m = mesh_store_at(all->store, i, &id, &rev);
        const mesh *g = mesh_store_find(got->store, id, &rev2);
        if (block_meets(id, r, B, 0)) {
            assert_non_null(g);
            inside++;
        }
        if (g) {
            assert_true(block_meets(id, r, B, 1));
            assert_true(rev == rev2);
            assert_true(mesh_equal(g, m));
        }
    }
    assert_true(inside > 0);
    for (size_t i = 0; i < mesh_store_count(got->store); i++) {
        block_id id;
        mesh_store_at(got->store, i, &id, NULL);
        assert_non_null(mesh_store_find(all->store, id, NULL));
    }
}

/* Block coordinate range (per axis) of the blocks c holds. */
static void block_range(const tclient *c, int lo[3], int hi[3])
{
    for (int i = 0; i < 3; i++) {
        lo[i] = 1 << 30;
        hi[i] = -(1 << 30);
    }
    for (size_t k = 0; k < mesh_store_count(c->store); k++) {
        block_id id;
        int b[3];
        mesh_store_at(c->store, k, &id, NULL);
        block_id_unpack(id, b);
        for (int i = 0; i < 3; i++) {
            if (b[i] < lo[i])
                lo[i] = b[i];
            if (b[i] > hi[i])
                hi[i] = b[i];
        }
    }
}

static void test_subscribe_region(void **state)
{
    (void)state;
    /* the reference: the whole torus from a daemon that has finished (fps=0) */
    daemon_proc d0;
    start_daemon(&d0, NULL, "sim:scene=torus,mode=slices,fps=0", NULL, NULL, NULL, NULL);
    tclient all0;
    assert_int_equal(tclient_open(&all0, d0.addr), 0);
    assert_int_equal(tclient_hello(&all0, NULL, 1u), 0);
    assert_int_equal(tclient_wait_quiet(&all0, 20000), 0);
    int blo[3], bhi[3];
    block_range(&all0, blo, bhi);
    int B = 1 << all0.welcome.block_log2;
    assert_true(B >= 4);
    assert_true(bhi[0] - blo[0] >= 3 && bhi[1] - blo[1] >= 3 && bhi[2] - blo[2] >= 1);
    tclient_close(&all0);
    assert_int_equal(daemon_stop(&d0, SIGTERM, 10000), 0);

    /* the live stream: the same scan at a pace, so deltas follow the subscriptions */
    daemon_proc d;
    start_daemon(&d, NULL, "sim:scene=torus,mode=slices,fps=20", "--stats-interval", "0", NULL, NULL);
    tclient all, lat, wld, edge, back;
    tclient *cs[] = {&all, &lat, &wld, &edge, &back};
    for (int i = 0; i < 5; i++) {
        assert_int_equal(tclient_open(cs[i], d.addr), 0);
        assert_int_equal(tclient_hello(cs[i], NULL, i % 2 ? ALL_CODINGS : 1u), 0);
    }
    for (int i = 0; i < 5; i++)
        wait_live(cs[i]);

    /* lattice box with faces mid-block: x from the second block column to the middle one,
     * y and z over all but the first blocks */
    watch wl = {.B = B}, ww = {.B = B}, we = {.B = B};
    int xm = (blo[0] + bhi[0]) / 2;
    double h = B / 2.0;
    wl.r = (region){{(blo[0] + 1) * B + h, blo[1] * B + B + h, (double)blo[2] * B - 100},
                    {xm * B + h + 0.25, (bhi[1] + 5.0) * B, bhi[2] * B + h}};
    /* world box (lattice x to the right of the middle, y low half) */
    ww.r = (region){{xm * B + B + h, blo[1] * B + h, blo[2] * B + h},
                    {(bhi[0] + 3.0) * B, ((blo[1] + bhi[1]) / 2) * B + h + 0.5, bhi[2] * B + h}};
    /* faces on block edges: the §5.1 box and the padded one differ here */
    we.r = (region){{(double)(blo[0] + 1) * B, (double)(blo[1] + 1) * B, (double)blo[2] * B},
                    {(double)xm * B + B - 1, (double)bhi[1] * B, (double)bhi[2] * B + B - 1}};
    watch_client(0, &lat, &wl);
    watch_client(1, &wld, &ww);
    watch_client(2, &edge, &we);

    assert_int_equal(send_subscribe(&lat, PROTO_REGION_LATTICE, wl.r.lo, wl.r.hi), 0);
    wl.subscribed = 1;
    const lattice_xf *xf = &wld.welcome.xf;
    for (int i = 0; i < 9; i++)   /* the world box maps onto ww.r only for R = I */
        assert_true(xf->R[i] == (i % 4 == 0 ? 1.0 : 0.0));
    double wlo[3], whi[3];
    for (int i = 0; i < 3; i++) {
        wlo[i] = xf->t[i] + xf->s * ww.r.lo[i];
        whi[i] = xf->t[i] + xf->s * ww.r.hi[i];
    }
    assert_int_equal(send_subscribe(&wld, PROTO_REGION_WORLD, wlo, whi), 0);
    ww.subscribed = 1;
    assert_int_equal(send_subscribe(&edge, PROTO_REGION_LATTICE, we.r.lo, we.r.hi), 0);
    we.subscribed = 1;
    /* back: a region, then "all" again */
    assert_int_equal(send_subscribe(&back, PROTO_REGION_LATTICE, wl.r.lo, wl.r.hi), 0);
    for (int k = 0; k < 20; k++)
        for (int i = 0; i < 5; i++)
            assert_int_equal(tclient_pump(cs[i], 2), 0);
    static const double zero[3];
    assert_int_equal(send_subscribe(&back, PROTO_REGION_ALL, zero, zero), 0);

    /* invalid regions, each on its own client: ERROR E_VALUE, cut off */
    const double lo1[3] = {0, 0, 0}, hi1[3] = {10, -1, 10}, nan3[3] = {0, NAN, 0}, ten[3] = {10, 10, 10};
    struct {
        int frame;
        const double *lo, *hi;
    } bad[] = {{PROTO_REGION_LATTICE, lo1, hi1}, {PROTO_REGION_WORLD, nan3, ten}, {3, lo1, ten},
               {PROTO_REGION_ALL, lo1, ten}, {PROTO_REGION_WORLD, ten, lo1}};
    for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
        tclient e;
        assert_int_equal(tclient_open(&e, d.addr), 0);
        assert_int_equal(tclient_hello(&e, NULL, 1u), 0);
        wait_live(&e);
        assert_int_equal(send_subscribe(&e, bad[k].frame, bad[k].lo, bad[k].hi), 0);
        uint64_t end = fcc_now_ms() + (uint64_t)harness_ms(10000);
        while (!e.closed && fcc_now_ms() < end)
            assert_int_equal(tclient_pump(&e, 20), 0);
        assert_true(e.closed);
        assert_int_equal(e.error_code, PROTO_E_VALUE);
        tclient_close(&e);
        for (int i = 0; i < 5; i++)
            assert_int_equal(tclient_pump(cs[i], 0), 0);
    }
    assert_true(daemon_alive(&d));

    for (int i = 0; i < 5; i++)
        assert_int_equal(tclient_wait_quiet(cs[i], 30000), 0);
    for (int i = 0; i < 5; i++) {
        assert_int_equal(cs[i]->gaps, 0);
        assert_int_equal(cs[i]->error_code, 0);
    }
    /* the same daemon's full mesh is the finished torus */
    mesh a = {0}, a0 = {0};
    assert_true(mesh_store_count(all.store) > 8);

    watch *ws[] = {&wl, &ww, &we};
    for (int i = 0; i < 3; i++) {
        assert_int_equal(ws[i]->filtered, 1);
        assert_int_equal(ws[i]->outside, 0);
        assert_true(ws[i]->records > 0);
    }
    /* the subscriptions went out while the scan ran: deltas followed them, only in-region */
    assert_true(wl.deltas > 0 && wl.delta_records > 0);
    assert_true(ww.deltas > 0 && ww.delta_records > 0);
    assert_region_exact(&lat, &all, &wl.r, B);
    assert_region_exact(&wld, &all, &ww.r, B);
    assert_region_between(&edge, &all, &we.r, B);
    /* back to "all": the whole mesh */
    assert_int_equal(tclient_mesh(&back, &a), 0);
    assert_int_equal(tclient_mesh(&all, &a0), 0);
    assert_true(a0.nt > 1000);
    assert_true(mesh_equal(&a, &a0));
    /* a world box of +-DBL_MAX (its lattice image overflowed to NaN and held nothing): the
     * whole mesh */
    tclient huge;
    assert_int_equal(tclient_open(&huge, d.addr), 0);
    assert_int_equal(tclient_hello(&huge, NULL, 1u), 0);
    wait_live(&huge);
    const double dmin[3] = {-DBL_MAX, -DBL_MAX, -DBL_MAX}, dmax[3] = {DBL_MAX, DBL_MAX, DBL_MAX};
    assert_int_equal(send_subscribe(&huge, PROTO_REGION_WORLD, dmin, dmax), 0);
    assert_int_equal(tclient_wait_quiet(&huge, 30000), 0);
    mesh hm = {0};
    assert_int_equal(tclient_mesh(&huge, &hm), 0);
    assert_true(mesh_equal(&hm, &a0));
    mesh_free(&hm);
    tclient_close(&huge);
    mesh_free(&a);
    mesh_free(&a0);
    unwatch_all();
    for (int i = 0; i < 5; i++)
        tclient_close(cs[i]);
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);
}

/* ---- --record, then replay ---- */

static void connect_quiet(tclient *c, const char *addr, uint32_t codings)
{
    assert_int_equal(tclient_open(c, addr), 0);
    assert_int_equal(tclient_hello(c, NULL, codings), 0);
    assert_int_equal(tclient_wait_quiet(c, 30000), 0);
    assert_int_equal(c->gaps, 0);
}

/* queue: --queue-frames for both daemons (NULL: the default of start_daemon, 4096); with 1 a
 * source paced by no clock (sim fps=0, replay rate=0) must still lose no frame. */
static void record_then_replay(const char *source, const char *rate, const char *queue, int expect_fill)
{
    char dir[256], rec[300], replay[400];
    assert_int_equal(harness_tmpdir(dir, sizeof dir), 0);
    snprintf(rec, sizeof rec, "%s/frames.rec", dir);
    snprintf(replay, sizeof replay, "replay:%s,rate=%s", rec, rate);

    daemon_proc d1;
    start_daemon(&d1, dir, source, "--record", rec, queue ? "--queue-frames" : NULL, queue);
    tclient c1;
    connect_quiet(&c1, d1.addr, ALL_CODINGS);
    int64_t in1 = tclient_stat(&c1, "frames_in");
    assert_true(in1 > 0);
    assert_int_equal(tclient_stat(&c1, "frames_dropped"), 0);
    mesh m1 = {0}, k1m = {0};
    assert_int_equal(tclient_mesh(&c1, &m1), 0);
    assert_true(m1.nt > 100);
    uint8_t *k1 = NULL, *k2 = NULL;
    assert_int_equal(mesh_store_union_kinds(c1.store, &k1m, &k1), 0); /* each triangle's kind, by record */
    assert_true(mesh_equal(&k1m, &m1));
    lattice_xf xf1 = c1.welcome.xf;
    tclient_close(&c1);
    assert_int_equal(daemon_stop(&d1, SIGTERM, 10000), 0);   /* closes the recording */
    struct stat sb;
    assert_int_equal(stat(rec, &sb), 0);
    assert_true(sb.st_size > 32);

    daemon_proc d2;
    start_daemon(&d2, dir, replay, queue ? "--queue-frames" : NULL, queue, NULL, NULL);
    tclient c2;
    connect_quiet(&c2, d2.addr, 1u);
    assert_int_equal(tclient_stat(&c2, "frames_in"), in1);
    assert_int_equal(tclient_stat(&c2, "frames_dropped"), 0);
    assert_int_equal(tclient_stat(&c2, "frames_bad") > 0 ? 1 : 0, 0);
    mesh m2 = {0};
    assert_int_equal(tclient_mesh(&c2, &m2), 0);
    assert_int_equal(m2.nt, m1.nt);
    assert_int_equal(m2.nv, m1.nv);
    assert_true(mesh_equal(&m1, &m2));
    mesh k2m = {0};
    assert_int_equal(mesh_store_union_kinds(c2.store, &k2m, &k2), 0); /* the kinds survive record/replay */
    assert_memory_equal(k1, k2, m1.nt);
    /* what a client that knows nothing of fill records welds: still the closed 2-manifold */
    mesh_topology tp;
    assert_int_equal(mesh_topology_compute(&m2, &tp), 0);
    assert_true(tp.manifold && tp.boundary_edges == 0);
    if (expect_fill) {
        uint32_t nf = 0;
        for (uint32_t i = 0; i < m1.nt; i++)
            nf += !k1[i];
        assert_true(nf > 0 && nf < m1.nt);
    }
    mesh_free(&k1m);
    mesh_free(&k2m);
    free(k1);
    free(k2);
    assert_memory_equal(&xf1, &c2.welcome.xf, sizeof xf1);
    tclient_close(&c2);
    assert_int_equal(daemon_stop(&d2, SIGTERM, 10000), 0);
    mesh_free(&m1);
    mesh_free(&m2);
    unlink(rec);
}

static void test_record_replay_depth(void **state)
{
    (void)state;
    record_then_replay("sim:scene=torus,mode=depth,frames=24,fps=0,width=160,height=120,noise=0.002,orbit=24", "0", "1", 0);
}

/* misses as no evidence (dropout): measured and fill records, the same kinds after replay */
static void test_record_replay_depth_fill(void **state)
{
    (void)state;
    record_then_replay("sim:scene=torus,mode=depth,frames=16,fps=0,width=160,height=120,noise=0.002,orbit=16,"
                       "dropout=0.001", "0", "1", 1);
}

static void test_record_replay_slices(void **state)
{
    (void)state;
    record_then_replay("sim:scene=torus,mode=slices,fps=0", "1", NULL, 0);
}

/* ---- a slow reader with a tiny receive buffer ---- */

/* Connect with SO_RCVBUF set before connect (so a TCP window is small from the start). */
static int connect_small_rcvbuf(const char *addr, int rcvbuf)
{
    int fd;
    if (!strncmp(addr, "unix:", 5)) {
        struct sockaddr_un sun;
        memset(&sun, 0, sizeof sun);
        sun.sun_family = AF_UNIX;
        snprintf(sun.sun_path, sizeof sun.sun_path, "%s", addr + 5);
        fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
        if (fd < 0)
            return -1;
        if (setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf) ||
            connect(fd, (struct sockaddr *)&sun, sizeof sun)) {
            close(fd);
            return -1;
        }
        return fd;
    }
    if (strncmp(addr, "tcp://", 6))
        return -1;
    const char *colon = strrchr(addr + 6, ':');
    if (!colon)
        return -1;
    char host[64];
    snprintf(host, sizeof host, "%.*s", (int)(colon - addr - 6), addr + 6);
    struct sockaddr_in sin;
    memset(&sin, 0, sizeof sin);
    sin.sin_family = AF_INET;
    sin.sin_port = htons((uint16_t)atoi(colon + 1));
    if (inet_pton(AF_INET, host, &sin.sin_addr) != 1)
        return -1;
    fd = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd < 0)
        return -1;
    if (setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf) ||
        connect(fd, (struct sockaddr *)&sin, sizeof sin)) {
        close(fd);
        return -1;
    }
    return fd;
}

static void open_slow(tclient *c, const char *addr)
{
    memset(c, 0, sizeof *c);
    c->fd = connect_small_rcvbuf(addr, 1024);
    assert_true(c->fd >= 0);
    c->dec = proto_decoder_new(0);
    assert_non_null(c->dec);
    proto_decoder_check_seq(c->dec, 0);
    c->store = mesh_store_new();
    assert_non_null(c->store);
    assert_int_equal(tclient_hello(c, NULL, 1u), 0);   /* raw: the largest frames */
}

/* One recv of at most 100 bytes, fed to the client. */
static void read_piece(tclient *c)
{
    uint8_t buf[100];
    ssize_t r = recv(c->fd, buf, sizeof buf, MSG_DONTWAIT);
    if (r > 0)
        assert_int_equal(tclient_feed(c, buf, (size_t)r), 0);
    else if (r == 0)
        c->closed = 1;
    else
        assert_true(errno == EAGAIN || errno == EINTR);
}

/* The stream (~1 MB raw) outruns a 100-byte reader: on the Unix socket the daemon's send
 * buffer (the kernel default, ~200 kB) fills, so sendmsg stops inside shared DELTA frames;
 * on TCP the kernel may buffer it all, but the tiny window still splits every segment.
 * --client-buffer 256 kB also sends some blocks by the pending set, between shared frames. */
static void test_slow_reader_partial_frames(void **state)
{
    (void)state;
    daemon_proc d;
    char dir[256], unixaddr[300];
    assert_int_equal(harness_tmpdir(dir, sizeof dir), 0);
    snprintf(unixaddr, sizeof unixaddr, "unix:%s/d.sock", dir);
    const char *args[] = {"--source", "sim:scene=torus,mode=slices,fps=25", "--queue-frames", "4096", "--listen",
                          unixaddr, "--listen", "tcp://127.0.0.1:0", "--client-buffer", "262144",
                          "--stats-interval", "0", "--log-level", "info", NULL};
    assert_int_equal(daemon_start(&d, dir, args), 0);
    char *log = daemon_log(&d);
    const char *t = strstr(log, "listening on tcp://");
    assert_non_null(t);
    char tcpaddr[100];
    snprintf(tcpaddr, sizeof tcpaddr, "%.*s", (int)strcspn(t + 13, "\n"), t + 13);
    free(log);

    enum { NS = 2 };
    tclient fast, slow[NS];
    assert_int_equal(tclient_open(&fast, d.addr), 0);
    assert_int_equal(tclient_hello(&fast, NULL, 1u), 0);
    open_slow(&slow[0], tcpaddr);
    open_slow(&slow[1], unixaddr);

    /* while the scan runs (~1 s at 25 fps) and after: 100-byte reads with pauses */
    uint64_t end = fcc_now_ms() + 3000, max_lag[NS] = {0}, iter = 0;
    while (fcc_now_ms() < end) {
        for (int i = 0; i < NS; i++)
            if (!slow[i].closed)
                read_piece(&slow[i]);
        if (iter++ % 16 == 0) {
            assert_int_equal(tclient_pump(&fast, 0), 0);
            for (int i = 0; i < NS; i++)
                if (fast.live && fast.seq > slow[i].seq && fast.seq - slow[i].seq > max_lag[i])
                    max_lag[i] = fast.seq - slow[i].seq;
        }
        usleep(300);
    }
    assert_int_equal(tclient_wait_quiet(&fast, 30000), 0);
    for (int i = 0; i < NS; i++) {
        assert_false(slow[i].closed);
        assert_int_equal(slow[i].gaps, 0);
        assert_true(max_lag[i] > 0);   /* it was behind: the daemon held output for it */
    }
    /* drain the rest in small pieces, without pauses */
    uint64_t until = fcc_now_ms() + (uint64_t)harness_ms(30000);
    for (int i = 0; i < NS; i++)
        while (fcc_now_ms() < until && !slow[i].closed && !(slow[i].live && slow[i].seq == fast.seq)) {
            struct pollfd pf = {.fd = slow[i].fd, .events = POLLIN};
            if (poll(&pf, 1, 200) > 0)
                read_piece(&slow[i]);
        }
    mesh a = {0};
    assert_int_equal(tclient_mesh(&fast, &a), 0);
    assert_true(a.nt > 1000);
    assert_int_equal(fast.gaps, 0);
    for (int i = 0; i < NS; i++) {
        assert_int_equal(tclient_wait_quiet(&slow[i], 30000), 0);
        assert_int_equal(slow[i].gaps, 0);
        assert_int_equal(slow[i].error_code, 0);
        assert_true(slow[i].seq == fast.seq);
        assert_true(slow[i].deltas > 0);
        mesh b = {0};
        assert_int_equal(tclient_mesh(&slow[i], &b), 0);
        assert_true(mesh_equal(&a, &b));
        mesh_free(&b);
        tclient_close(&slow[i]);
    }
    mesh_free(&a);
    tclient_close(&fast);
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);
}

static int kill_all(void **state)
{
    (void)state;
    harness_kill_all();
    return 0;
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_subscribe_region),
        cmocka_unit_test(test_record_replay_depth),
        cmocka_unit_test(test_record_replay_depth_fill),
        cmocka_unit_test(test_record_replay_slices),
        cmocka_unit_test(test_slow_reader_partial_frames),
    };
    signal(SIGPIPE, SIG_IGN);
    return cmocka_run_group_tests(tests, NULL, kill_all);
}
