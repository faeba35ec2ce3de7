/* fccmeshd --publish and libfccmesh's mqtt:// reader against a real mosquitto on loopback:
 *   - the mesh read from the broker equals the socket mesh bit for bit once the source ended
 *     (a reader there from the start, one that came late, and fccmesh-cat's PLY), removals
 *     included;
 *   - two daemons with two regions of one scene give the union (= one daemon, no region), no
 *     block is published by both; a third daemon with another spacing on the same prefix is
 *     logged as a mismatch by both sides;
 *   - the broker killed and restarted mid-scan (no persistence; then SIGTERM with persistence)
 *     ends with the exact mesh;
 *   - a daemon that cannot reach its broker serves its sockets and logs once per backoff step;
 *   - malformed retained payloads are skipped and counted by the client;
 *   - a raw subscriber arriving after the daemon exited gets every block and both metas with
 *     the retain flag, the blocks exactly the socket's, the metas the socket WELCOME's space,
 *     epoch and final seq.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <mosquitto.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>
#include "base/clock.h"
#include "../daemon/harness.h"
#include "broker_harness.h"
#include "proto/broker.h"
#include "proto/client.h"

#define ALL_CODINGS ((1u << PROTO_CODING_RAW) | (1u << PROTO_CODING_MESHOPT) | (1u << PROTO_CODING_ZSTD))

/* depth frames of the moving scene: blocks appear, change and are carved away (removals) */
/* misses as no evidence: measured and fill records (docs/depth-fusion.md, "Measured and fill") */
static const char *SRC_DEPTH_FILL = "sim:scene=moving,mode=depth,width=96,height=72,frames=48,fps=0,dropout=0.001";
static const char *SRC_TORUS = "sim:scene=torus,mode=slices,fps=0";

static void start_daemon(daemon_proc *d, const char *src, const char *const *extra)
{
    const char *args[40] = {"--source", src, "--queue-frames", "4096", "--method", "rd", "--threads", "1"};
    int n = 8;
    for (int i = 0; extra && extra[i] && n < 38; i++)
        args[n++] = extra[i];
    args[n] = NULL;
    assert_int_equal(daemon_start(d, NULL, args), 0);
}

/* The daemon's mesh over its socket, once the source ended. */
static void socket_mesh(daemon_proc *d, mesh *out, size_t *ids_ever)
{
    tclient c;
    assert_int_equal(tclient_open(&c, d->addr), 0);
    assert_int_equal(tclient_hello(&c, NULL, ALL_CODINGS), 0);
    assert_int_equal(tclient_wait_quiet(&c, 60000), 0);
    assert_int_equal(c.gaps, 0);
    assert_int_equal(tclient_mesh(&c, out), 0);
    if (ids_ever)
        *ids_ever = mesh_store_ids(c.store);
    tclient_close(&c);
}

static fccmesh_client *broker_client(const char *url)
{
    fccmesh_options o;
    memset(&o, 0, sizeof o);
    o.timeout_ms = harness_ms(15000);
    fccmesh_client *c = NULL;
    int rc = fccmesh_connect(url, &o, &c);
    if (rc)
        fprintf(stderr, "connect %s: %s\n", url, proto_strerror(rc));
    assert_int_equal(rc, 0);
    return c;
}

/* Poll c until it is LIVE and its mesh equals want (1), or ms passed (0). */
static int wait_equal(fccmesh_client *c, const mesh *want, int ms)
{
    long end = ((long)fcc_now_ms()) + harness_ms(ms), next = 0;
    while (((long)fcc_now_ms()) < end) {
        fccmesh_poll(c, 20);
        if (((long)fcc_now_ms()) < next || fccmesh_get_state(c) != FCCMESH_LIVE)
            continue;
        next = ((long)fcc_now_ms()) + 200;
        mesh got = {0};
        assert_int_equal(mesh_store_union(fccmesh_store(c), &got), 0);
        int eq = got.nt == want->nt && got.nv == want->nv && mesh_equal(&got, want);
        mesh_free(&got);
        if (eq)
            return 1;
    }
    mesh got = {0};
    mesh_store_union(fccmesh_store(c), &got);
    fprintf(stderr, "broker mesh: state %d, %u triangles %u vertices in %zu blocks; want %u / %u\n",
            (int)fccmesh_get_state(c), got.nt, got.nv, mesh_store_count(fccmesh_store(c)), want->nt, want->nv);
    mesh_free(&got);
    return 0;
}

static int count_lines(const char *text, const char *needle)
{
    int n = 0;
    for (const char *p = text; (p = strstr(p, needle)); p += strlen(needle))
        n++;
    return n;
}

static int setup(void **state)
{
    (void)state;
    if (!broker_bin()) {
        fprintf(stderr, "no mosquitto binary: skipping\n");
        return -1;
    }
    mosquitto_lib_init();
    return 0;
}

/* ---- 1: broker mesh == socket mesh ---- */

static void test_broker_equals_socket(void **state)
{
    (void)state;
    broker_proc b;
    assert_int_equal(broker_start(&b, NULL, 0, 0), 0);
    char url[200];
    broker_proc_url(&b, "site/scan1", url, sizeof url);
    daemon_proc d;
    const char *extra[] = {"--publish", url, "--publish-id", "solo", NULL};
    start_daemon(&d, SRC_DEPTH_FILL, extra);
    fccmesh_client *early = broker_client(url);   /* here while the scan runs */
    mesh want = {0};
    size_t ever = 0;
    socket_mesh(&d, &want, &ever);
    assert_true(want.nt > 1000);
    fprintf(stderr, "socket mesh: %u triangles; %zu blocks held ever\n", want.nt, ever);
    assert_true(wait_equal(early, &want, 30000));
    /* removals happened (blocks ever held > blocks now) and reached the early reader */
    assert_true(ever > mesh_store_count(fccmesh_store(early)));
    fccmesh_counters k;
    fccmesh_get_counters(early, &k);
    assert_int_equal(k.malformed, 0);
    assert_string_equal(fccmesh_welcome(early)->method, "rd");
    fccmesh_client *late = broker_client(url);    /* from the retained store only */
    assert_true(wait_equal(late, &want, 30000));
    /* what the broker retains: exactly the live blocks (removals cleared their topics) */
    assert_int_equal(mesh_store_count(fccmesh_store(late)), mesh_store_ids(fccmesh_store(late)));
    /* fill records are retained and read back as fill */
    assert_true(fccmesh_fill_triangle_count(late) > 0);
    assert_int_equal(fccmesh_fill_triangle_count(late), fccmesh_fill_triangle_count(early));
    fccmesh_close(early);
    fccmesh_close(late);

    /* fccmesh-cat through the broker writes the same PLY as through the socket */
    char bin[512], p1[400], p2[400];
    snprintf(p1, sizeof p1, "%s/sock.ply", d.dir);
    snprintf(p2, sizeof p2, "%s/mqtt.ply", d.dir);
    const char *a1[] = {harness_bin("fccmesh-cat", bin, sizeof bin), "--connect", d.addr, "--out", p1, "--exit-when-idle", "1", NULL};
    assert_int_equal(run_cmd(a1, 30000, NULL, NULL), 0);
    const char *a2[] = {bin, "--connect", url, "--out", p2, "--exit-when-idle", "1", NULL};
    assert_int_equal(run_cmd(a2, 30000, NULL, NULL), 0);
    for (int closed = 0; closed < 2; closed++) {
        if (closed) { /* the closed surface, with each face's kind in the PLY */
            const char *c1[] = {bin, "--connect", d.addr, "--out", p1, "--exit-when-idle", "1", "--surface", "closed", NULL};
            assert_int_equal(run_cmd(c1, 30000, NULL, NULL), 0);
            const char *c2[] = {bin, "--connect", url, "--out", p2, "--exit-when-idle", "1", "--surface", "closed", NULL};
            assert_int_equal(run_cmd(c2, 30000, NULL, NULL), 0);
        }
        size_t n1, n2;
        char *x = read_file_all(p1, &n1), *y = read_file_all(p2, &n2);
        assert_non_null(x);
        assert_non_null(y);
        assert_int_equal(n1, n2);
        assert_memory_equal(x, y, n1);
        assert_true(!closed || strstr(x, "property uchar measured") != NULL);
        free(x);
        free(y);
    }
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);
    mesh_free(&want);
    broker_stop(&b, SIGTERM);
}

/* ---- 2: regions ---- */

typedef struct seen { block_id id; uint64_t epoch[2]; int n; } seen;
typedef struct raw_sub { const char *prefix; seen *s; size_t n, cap; int dup; } raw_sub;

static void raw_on_message(struct mosquitto *m, void *ud, const struct mosquitto_message *msg)
{
    (void)m;
    raw_sub *r = ud;
    block_id id;
    if (!msg->payloadlen || broker_topic_block_id(msg->topic, r->prefix, &id))
        return;
    proto_msg pm;
    if (broker_block_decode(msg->payload, (size_t)msg->payloadlen, id, &pm))
        return;
    uint64_t ep = pm.u.blocks.d.epoch;
    proto_msg_free(&pm);
    size_t i = 0;
    while (i < r->n && r->s[i].id != id)
        i++;
    if (i == r->n) {
        if (r->n == r->cap) {
            r->cap = r->cap ? 2 * r->cap : 256;
            r->s = realloc(r->s, r->cap * sizeof *r->s);
        }
        r->s[r->n++] = (seen){id, {ep, 0}, 1};
        return;
    }
    seen *s = &r->s[i];
    if (s->epoch[0] != ep && (s->n < 2 || s->epoch[1] != ep)) {
        if (s->n < 2)
            s->epoch[s->n++] = ep;
        r->dup++;
        fprintf(stderr, "block %016llx published by two daemons\n", (unsigned long long)id);
    }
}

static void test_regions_union(void **state)
{
    (void)state;
    broker_proc b;
    assert_int_equal(broker_start(&b, NULL, 0, 0), 0);
    char url[200];
    broker_proc_url(&b, "site/regions", url, sizeof url);

    /* the reference: one daemon, no region, read over its socket */
    daemon_proc ref;
    start_daemon(&ref, SRC_TORUS, NULL);
    mesh want = {0};
    socket_mesh(&ref, &want, NULL);
    tclient c;
    assert_int_equal(tclient_open(&c, ref.addr), 0);
    assert_int_equal(tclient_hello(&c, NULL, ALL_CODINGS), 0);
    assert_int_equal(tclient_wait_quiet(&c, 60000), 0);
    /* split at the median block anchor x (an anchor exactly on the boundary: the half-open
     * rule decides it) */
    size_t nb = mesh_store_count(c.store);
    assert_true(nb > 8);
    block_id mid_id;
    mesh_store_at(c.store, nb / 2, &mid_id, NULL);
    int bc[3];
    block_id_unpack(mid_id, bc);
    const lattice_xf *xf = &c.welcome.xf;
    double p = (double)bc[0] * 16;
    double split = xf->t[0] + xf->s * (xf->R[0] * p + xf->R[1] * 0.0 + xf->R[2] * 0.0);
    tclient_close(&c);
    assert_int_equal(daemon_stop(&ref, SIGTERM, 10000), 0);

    char ra[200], rb[200];
    snprintf(ra, sizeof ra, "-1000,-1000,-1000,%.17g,1000,1000", split);
    snprintf(rb, sizeof rb, "%.17g,-1000,-1000,1000,1000,1000", split);
    /* a raw subscriber notes which daemon (epoch) published each block */
    raw_sub rs = {.prefix = "site/regions"};
    struct mosquitto *raw = mosquitto_new(NULL, true, &rs);
    assert_non_null(raw);
    mosquitto_message_callback_set(raw, raw_on_message);
    assert_int_equal(mosquitto_connect(raw, "127.0.0.1", b.port, 30), 0);
    assert_int_equal(mosquitto_subscribe(raw, NULL, "site/regions/blocks/+", 1), 0);

    daemon_proc da, db, dc;
    const char *ea[] = {"--publish", url, "--publish-id", "west", "--region", ra, NULL};
    const char *eb[] = {"--publish", url, "--publish-id", "east", "--region", rb, NULL};
    start_daemon(&da, SRC_TORUS, ea);
    start_daemon(&db, SRC_TORUS, eb);
    fccmesh_client *r = broker_client(url);
    long end = ((long)fcc_now_ms()) + harness_ms(30000);
    int ok = 0;
    while (!ok && ((long)fcc_now_ms()) < end) {
        mosquitto_loop(raw, 10, 1);
        ok = wait_equal(r, &want, 200);
    }
    assert_true(ok);
    for (long t = ((long)fcc_now_ms()) + 500; ((long)fcc_now_ms()) < t;)
        mosquitto_loop(raw, 10, 1);
    assert_int_equal(rs.dup, 0);
    assert_true(rs.n >= nb);   /* every block seen, each from one daemon */

    /* a third daemon with another spacing on the same prefix (a region with no blocks) */
    const char *ec[] = {"--publish", url, "--publish-id", "odd", "--spacing", "0.03", "--region", "500,500,500,501,501,501", NULL};
    start_daemon(&dc, SRC_TORUS, ec);
    end = ((long)fcc_now_ms()) + harness_ms(15000);
    int seen_a = 0, seen_c = 0;
    while ((!seen_a || !seen_c) && ((long)fcc_now_ms()) < end) {
        usleep(100000);
        char *la = daemon_log(&da), *lc = daemon_log(&dc);
        seen_a = la && strstr(la, "metadata mismatch") && strstr(la, "'odd'");
        seen_c = lc && strstr(lc, "metadata mismatch") && (strstr(lc, "'west'") || strstr(lc, "'east'"));
        free(la);
        free(lc);
    }
    assert_true(seen_a);
    assert_true(seen_c);
    /* the odd one publishes nothing: the union is unchanged */
    assert_true(wait_equal(r, &want, 5000));
    fccmesh_close(r);
    mosquitto_disconnect(raw);
    mosquitto_destroy(raw);
    free(rs.s);
    daemon_stop(&da, SIGTERM, 10000);
    daemon_stop(&db, SIGTERM, 10000);
    daemon_stop(&dc, SIGTERM, 10000);
    mesh_free(&want);
    broker_stop(&b, SIGTERM);
}

/* ---- 2b: what a late subscriber gets: retained blocks and metadata ---- */

typedef struct late_sub {
    const char *prefix;
    size_t blocks, empty, not_retained, undecodable, other;
    block_id *ids;
    size_t ids_cap;
    int meta_n, own_meta_n;   /* PREFIX/meta, PREFIX/meta/<id> */
    proto_welcome meta, own_meta;
} late_sub;

static void late_on_message(struct mosquitto *m, void *ud, const struct mosquitto_message *msg)
{
    (void)m;
    late_sub *r = ud;
    if (!msg->retain)
        r->not_retained++;
    size_t pl = strlen(r->prefix);
    if (strncmp(msg->topic, r->prefix, pl) || msg->topic[pl] != '/') {
        r->other++;
        return;
    }
    const char *rest = msg->topic + pl + 1;
    block_id id;
    if (!broker_topic_block_id(msg->topic, r->prefix, &id)) {
        if (!msg->payloadlen) {
            r->empty++;
            return;
        }
        proto_msg pm;
        if (broker_block_decode(msg->payload, (size_t)msg->payloadlen, id, &pm)) {
            r->undecodable++;
            return;
        }
        proto_msg_free(&pm);
        if (r->blocks == r->ids_cap) {
            r->ids_cap = r->ids_cap ? 2 * r->ids_cap : 256;
            r->ids = realloc(r->ids, r->ids_cap * sizeof *r->ids);
            assert_non_null(r->ids);
        }
        r->ids[r->blocks++] = id;
    } else if (!strcmp(rest, "meta") || !strncmp(rest, "meta/", 5)) {
        proto_welcome w;
        if (!msg->payloadlen || broker_meta_decode(msg->payload, (size_t)msg->payloadlen, &w)) {
            r->undecodable++;
            return;
        }
        if (!strcmp(rest, "meta")) {
            r->meta = w;
            r->meta_n++;
        } else {
            r->own_meta = w;
            r->own_meta_n++;
        }
    } else {
        r->other++;
    }
}

static int cmp_id(const void *a, const void *b)
{
    block_id x = *(const block_id *)a, y = *(const block_id *)b;
    return x < y ? -1 : x > y;
}

/* The welcome a subscriber reads from the broker describes the daemon's space, as its socket
 * WELCOME does. */
static void assert_meta_matches(const proto_welcome *m, const proto_welcome *sock, const char *name)
{
    assert_int_equal(m->lattice, sock->lattice);
    assert_int_equal(m->block_log2, sock->block_log2);
    assert_int_equal(m->vkey_den, sock->vkey_den);
    assert_true(m->epoch == sock->epoch);
    assert_memory_equal(&m->xf, &sock->xf, sizeof m->xf);
    assert_string_equal(m->method, sock->method);
    assert_string_equal(m->name, name);
}

/* A subscriber that arrives after the daemon has published everything and exited: every
 * message it gets carries the MQTT retain flag; the blocks are exactly the daemon's blocks
 * (each decodes as its own one-record DELTA), and PREFIX/meta and PREFIX/meta/<id> hold the
 * daemon's WELCOME (space, method, epoch, the last seq). */
static void test_retained_for_late_subscriber(void **state)
{
    (void)state;
    broker_proc b;
    assert_int_equal(broker_start(&b, NULL, 0, 0), 0);
    char url[200];
    broker_proc_url(&b, "site/late", url, sizeof url);
    daemon_proc d;
    const char *extra[] = {"--publish", url, "--publish-id", "lone", NULL};
    start_daemon(&d, SRC_TORUS, extra);
    /* the socket's view: blocks, welcome, final seq */
    tclient c;
    assert_int_equal(tclient_open(&c, d.addr), 0);
    assert_int_equal(tclient_hello(&c, NULL, ALL_CODINGS), 0);
    assert_int_equal(tclient_wait_quiet(&c, 60000), 0);
    size_t nb = mesh_store_count(c.store);
    assert_true(nb > 8);
    block_id *want = malloc(nb * sizeof *want);
    assert_non_null(want);
    for (size_t i = 0; i < nb; i++)
        mesh_store_at(c.store, i, &want[i], NULL);
    qsort(want, nb, sizeof *want, cmp_id);
    proto_welcome sock = c.welcome;
    uint64_t final_seq = c.seq;
    mesh m = {0};
    assert_int_equal(tclient_mesh(&c, &m), 0);
    tclient_close(&c);
    /* the broker has it all (the client's reader says so), then the daemon goes */
    fccmesh_client *r = broker_client(url);
    assert_true(wait_equal(r, &m, 30000));
    fccmesh_close(r);
    mesh_free(&m);
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);

    late_sub ls;
    memset(&ls, 0, sizeof ls);
    ls.prefix = "site/late";
    struct mosquitto *raw = mosquitto_new(NULL, true, &ls);
    assert_non_null(raw);
    mosquitto_message_callback_set(raw, late_on_message);
    assert_int_equal(mosquitto_connect(raw, "127.0.0.1", b.port, 30), 0);
    assert_int_equal(mosquitto_subscribe(raw, NULL, "site/late/#", 1), 0);
    /* retained messages come at once; wait for the expected count, then a little longer for
     * anything extra (no daemon is left to publish live) */
    long end = ((long)fcc_now_ms()) + harness_ms(20000);
    while ((ls.blocks < nb || !ls.meta_n || !ls.own_meta_n) && ((long)fcc_now_ms()) < end)
        mosquitto_loop(raw, 20, 1);
    for (long t = ((long)fcc_now_ms()) + 300; ((long)fcc_now_ms()) < t;)
        mosquitto_loop(raw, 10, 1);
    mosquitto_disconnect(raw);
    mosquitto_destroy(raw);
    fprintf(stderr, "late subscriber: %zu blocks (socket %zu), %zu empty, %zu not retained, metas %d + %d\n",
            ls.blocks, nb, ls.empty, ls.not_retained, ls.meta_n, ls.own_meta_n);
    assert_int_equal(ls.not_retained, 0);
    assert_int_equal(ls.undecodable, 0);
    assert_int_equal(ls.other, 0);
    assert_int_equal(ls.empty, 0);   /* a removal clears its topic: no empty retained message */
    assert_int_equal(ls.blocks, nb);
    qsort(ls.ids, ls.blocks, sizeof *ls.ids, cmp_id);
    for (size_t i = 0; i < nb; i++)
        assert_true(ls.ids[i] == want[i]);
    assert_int_equal(ls.meta_n, 1);
    assert_int_equal(ls.own_meta_n, 1);
    assert_meta_matches(&ls.meta, &sock, "lone");
    assert_meta_matches(&ls.own_meta, &sock, "lone");
    assert_true(ls.meta.seq == final_seq);
    assert_true(ls.own_meta.seq == final_seq);
    free(ls.ids);
    free(want);
    broker_stop(&b, SIGTERM);
}

/* ---- 3: broker killed and restarted mid-scan ---- */

static void restart_case(int persist, int sig)
{
    broker_proc b;
    assert_int_equal(broker_start(&b, NULL, 0, persist), 0);
    char url[200];
    broker_proc_url(&b, "site/restart", url, sizeof url);
    daemon_proc d;
    const char *extra[] = {"--publish", url, "--publish-id", "r1", NULL};
    /* ~3 s of frames: the broker goes away in the middle */
    start_daemon(&d, "sim:scene=moving,mode=depth,width=96,height=72,frames=48,fps=16", extra);
    fccmesh_client *r = broker_client(url);
    for (long t = ((long)fcc_now_ms()) + 1000; ((long)fcc_now_ms()) < t;)
        fccmesh_poll(r, 20);
    broker_stop(&b, sig);
    for (long t = ((long)fcc_now_ms()) + 700; ((long)fcc_now_ms()) < t;)
        fccmesh_poll(r, 20);
    assert_int_equal(broker_restart(&b), 0);
    mesh want = {0};
    socket_mesh(&d, &want, NULL);
    assert_true(wait_equal(r, &want, 40000));
    fccmesh_client *late = broker_client(url);
    assert_true(wait_equal(late, &want, 30000));
    char *log = daemon_log(&d);
    assert_non_null(log);
    if (!strstr(log, "connected again") || (persist && !strstr(log, "broker holds our blocks up to seq")))
        fprintf(stderr, "daemon log:\n%s\n", log);
    assert_non_null(strstr(log, "connected again"));
    if (persist)   /* it kept our records: only what changed is sent again */
        assert_non_null(strstr(log, "broker holds our blocks up to seq"));
    free(log);
    fccmesh_close(r);
    fccmesh_close(late);
    daemon_stop(&d, SIGTERM, 10000);
    mesh_free(&want);
    broker_stop(&b, SIGTERM);
}

static void test_broker_restart(void **state)
{
    (void)state;
    restart_case(0, SIGKILL);   /* the retained store is lost: everything again */
    restart_case(1, SIGTERM);   /* saved and restored: the blocks changed meanwhile */
}

/* ---- 4: no broker ---- */

static void test_unreachable_broker(void **state)
{
    (void)state;
    broker_proc b;   /* only for a free port with nothing on it */
    memset(&b, 0, sizeof b);
    assert_int_equal(broker_start(&b, NULL, 0, 0), 0);
    broker_stop(&b, SIGKILL);
    char url[200];
    broker_proc_url(&b, "site/none", url, sizeof url);
    daemon_proc d;
    const char *extra[] = {"--publish", url, NULL};
    long t0 = ((long)fcc_now_ms());
    start_daemon(&d, SRC_TORUS, extra);
    mesh m = {0};
    socket_mesh(&d, &m, NULL);
    assert_true(m.nt > 1000);
    mesh_free(&m);
    /* attempts at 0, 0.5, 1.5, 3.5, 7.5 s (backoff 0.5 s doubling): at 5 s, four lines */
    long wait = t0 + 5000 - ((long)fcc_now_ms());
    if (wait > 0)
        usleep((useconds_t)wait * 1000);
    char *log = daemon_log(&d);
    assert_non_null(log);
    int n = count_lines(log, "cannot connect");
    fprintf(stderr, "%d connect failures logged in 5 s\n", n);
    assert_in_range(n, 3, 5);
    assert_non_null(strstr(log, "next attempt in 0.5 s"));
    assert_non_null(strstr(log, "next attempt in 1.0 s"));
    assert_non_null(strstr(log, "next attempt in 2.0 s"));
    free(log);
    /* still serving */
    tclient c;
    assert_int_equal(tclient_open(&c, d.addr), 0);
    assert_int_equal(tclient_hello(&c, NULL, ALL_CODINGS), 0);
    assert_int_equal(tclient_wait_quiet(&c, 20000), 0);
    tclient_close(&c);
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);
}

/* ---- 5: malformed retained payloads ---- */

static void pub(struct mosquitto *m, const char *topic, const void *p, size_t n)
{
    assert_int_equal(mosquitto_publish(m, NULL, topic, (int)n, p, 1, true), 0);
}

static void test_malformed_payloads(void **state)
{
    (void)state;
    broker_proc b;
    assert_int_equal(broker_start(&b, NULL, 0, 0), 0);
    struct mosquitto *m = mosquitto_new(NULL, true, NULL);
    assert_non_null(m);
    assert_int_equal(mosquitto_connect(m, "127.0.0.1", b.port, 30), 0);
    /* a meta */
    proto_welcome w;
    memset(&w, 0, sizeof w);
    w.version = 1;
    w.block_log2 = 4;
    w.vkey_den = 840;
    w.epoch = 7;
    w.seq = 1;
    xf_identity(&w.xf);
    w.xf.s = 0.02;
    snprintf(w.method, sizeof w.method, "rd");
    snprintf(w.units, sizeof w.units, "m");
    proto_buf pb = {0};
    assert_int_equal(broker_meta_payload(&pb, &w), 0);
    pub(m, "t5/meta", pb.p, pb.n);
    /* one good block: a triangle */
    vkey v[3] = {{0, 0, 0}, {0, 420, 0}, {420, 0, 0}};
    uint32_t t[1][3] = {{0, 1, 2}};
    mesh tri = {.v = v, .nv = 3, .t = t, .nt = 1};
    proto_buf rec = {0}, good = {0}, other = {0};
    assert_int_equal(proto_block_encode(&rec, 1, 5, &tri, PROTO_CODING_RAW), 0);
    assert_int_equal(broker_block_payload(&good, 7, 1, rec.p, rec.n), 0);
    pub(m, "t5/blocks/0000000000000001", good.p, good.n);
    /* malformed: garbage, a bad topic id, the right record on the wrong topic, a truncated one */
    pub(m, "t5/blocks/0000000000000002", "garbage!", 8);
    pub(m, "t5/blocks/xyz", good.p, good.n);
    pub(m, "t5/blocks/0000000000000003", good.p, good.n);
    pub(m, "t5/blocks/0000000000000004", good.p, good.n - 3);
    assert_int_equal(proto_block_encode(&other, 5, 1, &tri, PROTO_CODING_RAW), 0);   /* a record, not a DELTA */
    pub(m, "t5/blocks/0000000000000005", other.p, other.n);
    for (long e = ((long)fcc_now_ms()) + 500; ((long)fcc_now_ms()) < e;)
        mosquitto_loop(m, 10, 1);
    char url[200];
    broker_proc_url(&b, "t5", url, sizeof url);
    fccmesh_client *c = broker_client(url);
    assert_int_equal(fccmesh_wait_live(c, harness_ms(10000)), 0);
    fccmesh_counters k;
    fccmesh_get_counters(c, &k);
    assert_int_equal(k.malformed, 5);
    assert_int_equal(mesh_store_count(fccmesh_store(c)), 1);
    uint64_t rv;
    const mesh *got = mesh_store_find(fccmesh_store(c), 1, &rv);
    assert_non_null(got);
    assert_true(mesh_equal(got, &tri));
    /* live: one more bad payload, then a removal of the good block */
    pub(m, "t5/blocks/0000000000000006", "\x01\x02", 2);
    pub(m, "t5/blocks/0000000000000001", NULL, 0);
    long end = ((long)fcc_now_ms()) + harness_ms(5000);
    while (((long)fcc_now_ms()) < end && (k.malformed < 6 || mesh_store_count(fccmesh_store(c)))) {
        mosquitto_loop(m, 5, 1);
        fccmesh_poll(c, 20);
        fccmesh_get_counters(c, &k);
    }
    assert_int_equal(k.malformed, 6);
    assert_int_equal(mesh_store_count(fccmesh_store(c)), 0);
    fccmesh_close(c);
    proto_buf_free(&pb);
    proto_buf_free(&rec);
    proto_buf_free(&good);
    proto_buf_free(&other);
    mosquitto_disconnect(m);
    mosquitto_destroy(m);
    broker_stop(&b, SIGTERM);
}

int main(void)
{
    signal(SIGPIPE, SIG_IGN);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_malformed_payloads),
        cmocka_unit_test(test_broker_equals_socket),
        cmocka_unit_test(test_regions_union),
        cmocka_unit_test(test_retained_for_late_subscriber),
        cmocka_unit_test(test_unreachable_broker),
        cmocka_unit_test(test_broker_restart),
    };
    int rc = cmocka_run_group_tests(tests, setup, NULL);
    mosquitto_lib_cleanup();
    return rc;
}
