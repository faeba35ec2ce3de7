/* POSE over the socket, against the real fccmeshd (loopback / Unix socket only):
 *   - with --token, a POSE before a HELLO with the token is E_AUTH; a version-1 session's POSE
 *     is E_TYPE; NaN, a non-unit quaternion, an unknown source, a source without poses=stream
 *     are E_VALUE; each error closes only that client, another client keeps working;
 *   - backwards POSE timestamps are dropped and counted (STATS poses_backwards), and frames of
 *     a poses=stream source that get no bracketing pose within --pose-wait are dropped and
 *     counted (frames_no_pose, s0_no_pose);
 *   - end to end: a depth recording with its poses stripped, re-supplied by a TUM file or by
 *     POSE messages (fccmesh_send_pose through libfccmesh, and fccmesh-pose), gives the mesh of
 *     the recording with its own poses;
 *   - two sources, one delivering late, are integrated in timestamp order (--reorder-ms). */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include "mesh/mesh.h"
#include "proto/client.h"
#include "tests/daemon/harness.h"
#include "tests/poses/pose_rec.h"

#define SIM "sim:scene=ball,width=64,height=48,fps=1000,orbit=8"
#define NF 8
static char g_dir[256], g_own[300], g_bare[300], g_tum[300];
static pose_rec_frame g_fr[NF];

static int setup(void **st)
{
    (void)st;
    if (harness_tmpdir(g_dir, sizeof g_dir))
        return -1;
    snprintf(g_own, sizeof g_own, "%s/own.fccrec", g_dir);
    snprintf(g_bare, sizeof g_bare, "%s/bare.fccrec", g_dir);
    snprintf(g_tum, sizeof g_tum, "%s/poses.txt", g_dir);
    if (pose_rec_make(SIM ",frames=8", NF, 3000000000ull, 33333333ull, 0, g_own, g_tum, g_fr) ||
        pose_rec_make(SIM ",frames=8", NF, 3000000000ull, 33333333ull, 1, g_bare, NULL, NULL))
        return -1;
    return 0;
}

static int teardown(void **st)
{
    (void)st;
    harness_kill_all();
    harness_rmtree(g_dir);
    return 0;
}

static void hello(tclient *c, const char *token, int vmax)
{
    proto_msg m;
    memset(&m, 0, sizeof m);
    m.h.type = PROTO_HELLO;
    m.u.hello.version_min = 1;
    m.u.hello.version_max = (uint16_t)vmax;
    m.u.hello.codings = 1;
    snprintf(m.u.hello.token, sizeof m.u.hello.token, "%s", token ? token : "");
    snprintf(m.u.hello.name, sizeof m.u.hello.name, "pose-test");
    assert_int_equal(tclient_send(c, &m), 0);
}

static void send_pose(tclient *c, const char *src, uint64_t t, double px, double qx, double qw)
{
    proto_msg m;
    memset(&m, 0, sizeof m);
    m.h.type = PROTO_POSE;
    m.u.pose.timestamp_ns = t;
    m.u.pose.p[0] = px;
    m.u.pose.q[0] = qx;
    m.u.pose.q[3] = qw;
    snprintf(m.u.pose.source, sizeof m.u.pose.source, "%s", src);
    assert_int_equal(tclient_send(c, &m), 0);
}

/* Connect, optionally HELLO, send one POSE; the error code that comes back (0 = none in 1 s). */
static int pose_error(const char *addr, int do_hello, int vmax, const char *src, uint64_t t, double px, double qx,
                      double qw)
{
    tclient c;
    assert_int_equal(tclient_open(&c, addr), 0);
    if (do_hello) {
        hello(&c, "T", vmax);
        for (int i = 0; i < harness_polls(40) && !c.welcomed && !c.closed; i++)
            tclient_pump(&c, 50);
        assert_true(c.welcomed);
        assert_int_equal(c.welcome.version, vmax);
    }
    send_pose(&c, src, t, px, qx, qw);
    for (int i = 0; i < harness_polls(40) && !c.closed; i++)
        tclient_pump(&c, 50);
    int e = c.error_code;
    tclient_close(&c);
    return e;
}

static void test_pose_errors(void **st)
{
    (void)st;
    char src[400];
    snprintf(src, sizeof src, "replay:%s,rate=0,poses=stream,name=arm", g_bare);
    const char *args[] = {"--source", src, "--source", SIM ",name=fixed,frames=2", "--token", "T", "--pose-wait", "50",
                          "--stats-interval", "0", NULL};
    daemon_proc d;
    assert_int_equal(daemon_start(&d, NULL, args), 0);
    tclient keep;
    assert_int_equal(tclient_open(&keep, d.addr), 0);
    hello(&keep, "T", 2);
    assert_int_equal(tclient_wait_quiet(&keep, 60000), 0);
    /* every frame of the stream source went without a pose: dropped after the wait, counted */
    assert_int_equal(tclient_stat(&keep, "s0_no_pose"), NF);
    assert_int_equal(tclient_stat(&keep, "s0_frames"), 0);
    assert_int_equal(tclient_stat(&keep, "frames_no_pose"), NF);
    assert_int_equal(tclient_stat(&keep, "s1_frames"), 2);

    assert_int_equal(pose_error(d.addr, 0, 2, "arm", 1, 0, 0, 1), PROTO_E_AUTH);
    assert_int_equal(pose_error(d.addr, 1, 1, "arm", 1, 0, 0, 1), PROTO_E_TYPE);
    assert_int_equal(pose_error(d.addr, 1, 2, "arm", 1, NAN, 0, 1), PROTO_E_VALUE);
    assert_int_equal(pose_error(d.addr, 1, 2, "arm", 1, 0, 0, 1.001), PROTO_E_VALUE);
    assert_int_equal(pose_error(d.addr, 1, 2, "arm", 1, 0, NAN, 1), PROTO_E_VALUE);
    assert_int_equal(pose_error(d.addr, 1, 2, "nosuch", 1, 0, 0, 1), PROTO_E_VALUE);
    assert_int_equal(pose_error(d.addr, 1, 2, "fixed", 1, 0, 0, 1), PROTO_E_VALUE);
    /* accepted (the 1e-7 norm error is within tolerance), then backwards and repeated: dropped.
     * 5 accepted and 2 dropped, so that each counter has a value of its own (a counter that
     * summed another's field would show). */
    tclient c;
    assert_int_equal(tclient_open(&c, d.addr), 0);
    hello(&c, "T", 2);
    send_pose(&c, "arm", 1000, 0, 0, 1.0000001);
    send_pose(&c, "arm", 2000, 0, 0, 1);
    send_pose(&c, "arm", 1500, 0, 0, 1);   /* backwards */
    send_pose(&c, "arm", 3000, 0, 0, 1);
    send_pose(&c, "arm", 3000, 0, 0, 1);   /* repeated */
    send_pose(&c, "arm", 4000, 0, 0, 1);
    send_pose(&c, "arm", 5000, 0, 0, 1);
    assert_int_equal(tclient_wait_quiet(&c, 20000), 0);
    assert_int_equal(c.error_code, 0);
    assert_false(c.closed);
    assert_int_equal(tclient_stat(&c, "poses_received"), 5);
    assert_int_equal(tclient_stat(&c, "poses_backwards"), 2);
    assert_int_equal(tclient_stat(&c, "s0_poses"), 5);
    assert_int_equal(tclient_stat(&c, "s1_poses"), 0);
    assert_int_equal(tclient_stat(&c, "frames_no_pose"), NF);
    tclient_close(&c);
    /* the first client lost nothing */
    assert_int_equal(tclient_wait_quiet(&keep, 20000), 0);
    assert_false(keep.closed);
    assert_int_equal(keep.gaps, 0);
    tclient_close(&keep);
    assert_int_equal(daemon_stop(&d, SIGTERM, 20000), 0);
    char *log = daemon_log(&d);
    assert_non_null(strstr(log, "not after the previous one"));
    free(log);
}

static int g_pongs;
static void on_pong(void *u, uint64_t nonce, uint64_t rtt)
{
    (void)u;
    (void)rtt;
    if (nonce == 77)
        g_pongs++;
}

/* Run a daemon on source URI, optionally feed poses, and return its mesh once quiet. */
enum { FEED_NONE, FEED_LIB, FEED_TOOL };
static void mesh_of(const char *uri, int feed, mesh *out)
{
    const char *args[] = {"--source", uri, "--pose-wait", "60000", "--queue-frames", "64", "--stats-interval", "0", NULL};
    daemon_proc d;
    assert_int_equal(daemon_start(&d, NULL, args), 0);
    if (feed == FEED_LIB) {
        fccmesh_options o;
        memset(&o, 0, sizeof o);
        o.cb.on_pong = on_pong;
        g_pongs = 0;
        fccmesh_client *fc;
        assert_int_equal(fccmesh_connect(d.addr, &o, &fc), 0);
        assert_int_equal(fccmesh_welcome(fc)->version, 2);
        /* every bad input is refused locally, nothing is sent */
        double p[3] = {0, 0, 0}, qbad[4] = {0, 0, 0, 2}, pnan[3] = {NAN, 0, 0}, q1[4] = {0, 0, 0, 1};
        assert_int_equal(fccmesh_send_pose(fc, "source0", 1, p, qbad), -PROTO_E_VALUE);
        assert_int_equal(fccmesh_send_pose(fc, "source0", 1, pnan, q1), -PROTO_E_VALUE);
        assert_int_equal(fccmesh_send_pose(fc, "", 1, p, q1), -PROTO_E_VALUE);
        for (int k = 0; k < NF; k++)
            assert_int_equal(fccmesh_send_pose(fc, "source0", g_fr[k].t_ns, g_fr[k].pose.t, g_fr[k].q), 0);
        /* the server reads a client only while it drains its output (the snapshot): read until
         * a PING sent after the poses comes back, so every pose has been handled */
        assert_int_equal(fccmesh_ping(fc, 77), 0);
        for (int i = 0; i < harness_polls(600) && !g_pongs; i++)
            assert_true(fccmesh_poll(fc, 100) >= 0);
        assert_true(g_pongs > 0);
        fccmesh_close(fc);
    } else if (feed == FEED_TOOL) {
        char bin[300];
        harness_bin("fccmesh-pose", bin, sizeof bin);
        const char *argv[] = {bin, "--connect", d.addr, "--source", "source0", "--rate", "0", g_tum, NULL};
        assert_int_equal(run_cmd(argv, 60000, NULL, NULL), 0);
    }
    tclient c;
    assert_int_equal(tclient_open(&c, d.addr), 0);
    assert_int_equal(tclient_hello(&c, NULL, 1), 0);
    assert_int_equal(tclient_wait_quiet(&c, 120000), 0);
    assert_int_equal(tclient_stat(&c, "frames_no_pose"), 0);
    assert_int_equal(tclient_stat(&c, "frames_integrated"), NF);
    if (feed != FEED_NONE)
        assert_int_equal(tclient_stat(&c, "poses_received"), NF);
    assert_int_equal(tclient_mesh(&c, out), 0);
    tclient_close(&c);
    assert_int_equal(daemon_stop(&d, SIGTERM, 20000), 0);
}

static void test_stripped_poses_resupplied(void **st)
{
    (void)st;
    char uri[800];
    mesh own = {0}, file = {0}, stream = {0}, tool = {0};
    snprintf(uri, sizeof uri, "replay:%s,rate=0", g_own);
    mesh_of(uri, FEED_NONE, &own);
    assert_true(own.nt > 100);
    snprintf(uri, sizeof uri, "replay:%s,rate=0,poses=%s", g_bare, g_tum);
    mesh_of(uri, FEED_NONE, &file);
    assert_true(mesh_equal(&own, &file));
    snprintf(uri, sizeof uri, "replay:%s,rate=0,poses=stream", g_bare);
    mesh_of(uri, FEED_LIB, &stream);
    assert_true(mesh_equal(&own, &stream));
    mesh_of(uri, FEED_TOOL, &tool);
    assert_true(mesh_equal(&own, &tool));
    /* and without the poses the mesh is another one (the test can tell) */
    mesh bare = {0};
    snprintf(uri, sizeof uri, "replay:%s,rate=0", g_bare);
    mesh_of(uri, FEED_NONE, &bare);
    assert_false(mesh_equal(&own, &bare));
    mesh_free(&own);
    mesh_free(&file);
    mesh_free(&stream);
    mesh_free(&tool);
    mesh_free(&bare);
}

/* Two fixed cameras, each with its own mount, into one grid: both are integrated and shown per
 * source in STATS; their names must differ. */
static void test_two_sources_one_grid(void **st)
{
    (void)st;
    char ra[300], rb[300], ua[700], ub[700];
    snprintf(ra, sizeof ra, "%s/cam_a.fccrec", g_dir);
    snprintf(rb, sizeof rb, "%s/cam_b.fccrec", g_dir);
    pose_rec_frame fr[5];
    assert_int_equal(pose_rec_make_some(SIM ",frames=5", 5, 1u << 0, 4000000000ull, 0, 1, ra, NULL, fr), 0);
    assert_int_equal(pose_rec_make_some(SIM ",frames=5", 5, 1u << 4, 4000000000ull, 0, 1, rb, NULL, NULL), 0);
    snprintf(ua, sizeof ua, "replay:%s,rate=0,name=left,tx=%.17g,ty=%.17g,tz=%.17g,qx=%.17g,qy=%.17g,qz=%.17g,qw=%.17g", ra,
             fr[0].pose.t[0], fr[0].pose.t[1], fr[0].pose.t[2], fr[0].q[0], fr[0].q[1], fr[0].q[2], fr[0].q[3]);
    snprintf(ub, sizeof ub, "replay:%s,rate=0,name=right,tx=%.17g,ty=%.17g,tz=%.17g,qx=%.17g,qy=%.17g,qz=%.17g,qw=%.17g", rb,
             fr[4].pose.t[0], fr[4].pose.t[1], fr[4].pose.t[2], fr[4].q[0], fr[4].q[1], fr[4].q[2], fr[4].q[3]);
    const char *args[] = {"--source", ua, "--source", ub, "--stats-interval", "0", NULL};
    daemon_proc d;
    assert_int_equal(daemon_start(&d, NULL, args), 0);
    tclient c;
    assert_int_equal(tclient_open(&c, d.addr), 0);
    assert_int_equal(tclient_hello(&c, NULL, 1), 0);
    assert_int_equal(tclient_wait_quiet(&c, 60000), 0);
    assert_int_equal(tclient_stat(&c, "frames_integrated"), 2);
    assert_int_equal(tclient_stat(&c, "s0_frames"), 1);
    assert_int_equal(tclient_stat(&c, "s1_frames"), 1);
    assert_int_equal(tclient_stat(&c, "frames_no_pose"), 0);
    mesh m = {0};
    assert_int_equal(tclient_mesh(&c, &m), 0);
    assert_true(m.nt > 100);
    mesh_free(&m);
    tclient_close(&c);
    assert_int_equal(daemon_stop(&d, SIGTERM, 20000), 0);
    /* one name twice: refused at start */
    snprintf(ub, sizeof ub, "replay:%s,rate=0,name=left", rb);
    char bin[300], out[400];
    harness_bin("fccmeshd", bin, sizeof bin);
    snprintf(out, sizeof out, "%s/dup.err", g_dir);
    const char *argv[] = {bin, "--source", ua, "--source", ub, "--listen", "unix:/nonexistent/x.sock", NULL};
    assert_int_equal(run_cmd(argv, 20000, NULL, out), 1);
    char *e = read_file_all(out, NULL);
    assert_non_null(e);
    assert_non_null(strstr(e, "both named 'left'"));
    free(e);
}

/* Several sources interleave by timestamp: "a" is replayed as fast as possible, "b" (its
 * timestamps 16 ms after a's) at a quarter of its recorded pace, so b's frames arrive late. In arrival
 * order the worker integrates b's frames after later ones of a (frames_out_of_order > 0); with
 * the window (--reorder-ms) a's frames wait for b, and every frame is integrated in timestamp
 * order. */
static int run_two(const char *ua, const char *ub, const char *reorder_ms, uint64_t *out_of_order,
                   uint64_t *reordered)
{
    const char *args[] = {"--source", ua, "--source", ub, "--reorder-ms", reorder_ms, "--queue-frames", "64",
                          "--stats-interval", "0", NULL};
    daemon_proc d;
    assert_int_equal(daemon_start(&d, NULL, args), 0);
    tclient c;
    assert_int_equal(tclient_open(&c, d.addr), 0);
    assert_int_equal(tclient_hello(&c, NULL, 1), 0);
    assert_int_equal(tclient_wait_quiet(&c, 60000), 0);
    int n = (int)tclient_stat(&c, "frames_integrated");
    *out_of_order = tclient_stat(&c, "frames_out_of_order");
    *reordered = tclient_stat(&c, "frames_reordered");
    assert_int_equal(tclient_stat(&c, "frames_dropped"), 0);
    tclient_close(&c);
    assert_int_equal(daemon_stop(&d, SIGTERM, 20000), 0);
    return n;
}

static void test_two_sources_timestamp_order(void **st)
{
    (void)st;
    char ra[300], rb[300], ua[400], ub[400];
    snprintf(ra, sizeof ra, "%s/ord_a.fccrec", g_dir);
    snprintf(rb, sizeof rb, "%s/ord_b.fccrec", g_dir);
    assert_int_equal(pose_rec_make(SIM ",frames=8", NF, 5000000000ull, 33333333ull, 0, ra, NULL, NULL), 0);
    assert_int_equal(pose_rec_make(SIM ",frames=8", NF, 5016000000ull, 33333333ull, 0, rb, NULL, NULL), 0);
    snprintf(ua, sizeof ua, "replay:%s,rate=0,name=a", ra);
    /* b at a quarter of its recorded pace (a frame every 133 ms): a's eight frames are all in
     * long before b's second even on a loaded machine; the window below is far longer than
     * b's whole run (about 1 s), and a frame waits in it only until b's next one comes */
    snprintf(ub, sizeof ub, "replay:%s,rate=0.25,name=b", rb);
    uint64_t ooo, reord;
    assert_int_equal(run_two(ua, ub, "0", &ooo, &reord), 2 * NF);
    assert_true(ooo > 0);
    assert_int_equal(reord, 0);   /* arrival order: nothing taken ahead */
    assert_int_equal(run_two(ua, ub, "30000", &ooo, &reord), 2 * NF);
    assert_int_equal(ooo, 0);
    assert_true(reord > 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_pose_errors),
        cmocka_unit_test(test_stripped_poses_resupplied),
        cmocka_unit_test(test_two_sources_one_grid),
        cmocka_unit_test(test_two_sources_timestamp_order),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
