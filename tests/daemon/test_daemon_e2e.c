/* End to end over loopback with the real fccmeshd:
 *   - sim:scene=torus,mode=slices streamed to a client equals, bit for bit, `fccmesh-extract
 *     --shape torus` with the same parameters, and fccmesh-extract --grid of
 *     the same grid (the torus digitised on the slice scanner's box, built here independently
 *     with shape_digitise), both as canonical meshes and as PLY bytes (apart from the
 *     comment line, which names the writer); fccmesh-cat's PLY too;
 *   - 16 clients at once (TCP and Unix socket) all hold that mesh, with no sequence gap;
 *   - SIGTERM: every client gets BYE, exit 0, --state written; a restart with --state loses
 *     nothing (same mesh, a new epoch).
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
#include <unistd.h>
#include "grid/grid_file.h"
#include "harness.h"
#include "march/extractor.h"
#include "sim/scene.h"
#include "sim/shape.h"
#include "sim/slice_scanner.h"
#include "tools/mesh_export.h"

#define SPACING 0.02
#define ALL_CODINGS ((1u << PROTO_CODING_RAW) | (1u << PROTO_CODING_MESHOPT) | (1u << PROTO_CODING_ZSTD) | (1u << PROTO_CODING_DIFF))

static const char *SOURCE = "sim:scene=torus,mode=slices,fps=0";

/* The torus grid the slice source scans, built without the daemon. */
static grid_t *reference_grid(void)
{
    sim_scene sc;
    char err[256];
    assert_int_equal(sim_scene_make(&sc, "torus", NULL, err, sizeof err), 0);
    lattice_xf xf;
    xf_identity(&xf);
    xf.s = SPACING;
    sim_slicer sl;
    assert_int_equal(sim_slicer_init(&sl, &sc, LATTICE_FCC, &xf), 0);
    shape sh;
    assert_int_equal(sim_scene_shape(&sc, &sh), 0);
    grid_t *g = grid_new(LATTICE_FCC, &xf);
    assert_non_null(g);
    assert_true(shape_digitise(g, &sh, sl.lo, sl.hi, 1, NULL) > 0);
    return g;
}

/* PLY bytes without the "comment ..." header line. */
static char *ply_without_comment(const char *path, size_t *len)
{
    size_t n;
    char *b = read_file_all(path, &n);
    assert_non_null(b);
    char *c = strstr(b, "\ncomment ");
    char *hdr_end = strstr(b, "end_header\n");
    assert_non_null(hdr_end);
    if (c && c < hdr_end) {
        char *e = strchr(c + 1, '\n');
        memmove(c, e, n - (size_t)(e - b) + 1);
        n -= (size_t)(e - c);
    }
    *len = n;
    return b;
}

static void assert_same_ply(const char *a, const char *b)
{
    size_t na, nb;
    char *x = ply_without_comment(a, &na), *y = ply_without_comment(b, &nb);
    assert_int_equal(na, nb);
    assert_memory_equal(x, y, na);
    free(x);
    free(y);
}

static void start_torus(daemon_proc *d, const char *dir, const char *extra_key, const char *extra_val)
{
    const char *args[] = {"--source", SOURCE, "--queue-frames", "4096", "--method", "rd", "--log-level", "warn",
                          extra_key, extra_val, NULL};
    assert_int_equal(daemon_start(d, dir, args), 0);
}

static void connect_quiet(tclient *c, const char *addr, uint32_t codings)
{
    assert_int_equal(tclient_open(c, addr), 0);
    assert_int_equal(tclient_hello(c, NULL, codings), 0);
    assert_int_equal(tclient_wait_quiet(c, 20000), 0);
    assert_int_equal(c->gaps, 0);
}

static void test_torus_matches_extract(void **state)
{
    (void)state;
    daemon_proc d;
    start_torus(&d, NULL, NULL, NULL);
    tclient c;
    connect_quiet(&c, d.addr, ALL_CODINGS);
    assert_int_equal(c.welcome.lattice, LATTICE_FCC);
    assert_string_equal(c.welcome.method, "rd");

    mesh got = {0}, want = {0};
    assert_int_equal(tclient_mesh(&c, &got), 0);
    grid_t *g = reference_grid();
    assert_int_equal(march_full(g, extractor_find("rd"), &want, NULL), 0);
    assert_true(want.nt > 1000);
    assert_int_equal(got.nt, want.nt);
    assert_int_equal(got.nv, want.nv);
    assert_true(mesh_equal(&got, &want));

    /* PLY: the client's mesh vs fccmesh-extract --grid of the reference grid vs fccmesh-cat */
    char ref_grid[400], ref_ply[400], got_ply[400], cat_ply[400], err[512], bin[512], bin2[512];
    snprintf(ref_grid, sizeof ref_grid, "%s/ref.grid", d.dir);
    snprintf(ref_ply, sizeof ref_ply, "%s/ref.ply", d.dir);
    snprintf(got_ply, sizeof got_ply, "%s/got.ply", d.dir);
    snprintf(cat_ply, sizeof cat_ply, "%s/cat.ply", d.dir);
    assert_int_equal(grid_file_save(ref_grid, g, NULL, err, sizeof err), 0);
    const char *ex[] = {harness_bin("fccmesh-extract", bin, sizeof bin), "--grid", ref_grid, "--method", "rd", "--out",
                        ref_ply, NULL};
    assert_int_equal(run_cmd(ex, 30000, NULL, NULL), 0);
    assert_int_equal(mesh_export(got_ply, MESH_FORMAT_PLY, &got, &c.welcome.xf, "client", err, sizeof err), 0);
    assert_same_ply(got_ply, ref_ply);
    /* and literally `fccmesh-extract --shape torus` with the sim torus's parameters, on an
     * image placed around the world origin that holds the whole scanned box */
    {
        sim_scene sc;
        assert_int_equal(sim_scene_make(&sc, "torus", NULL, err, sizeof err), 0);
        shape sh;
        assert_int_equal(sim_scene_shape(&sc, &sh), 0);
        lattice_xf xf;
        xf_identity(&xf);
        xf.s = SPACING;
        sim_slicer sl;
        assert_int_equal(sim_slicer_init(&sl, &sc, LATTICE_FCC, &xf), 0);
        int n = 0;
        for (int a = 0; a < 3; a++)
            if (sl.hi[a] - sl.lo[a] > n)
                n = sl.hi[a] - sl.lo[a];
        n += n & 1; /* even: --points n^3/2 gives exactly this edge */
        char R[64], r[64], sp[64], pts[64], mn[96], centre[96], shape_ply[400];
        snprintf(R, sizeof R, "%.17g", sh.R);
        snprintf(r, sizeof r, "%.17g", sh.r);
        snprintf(sp, sizeof sp, "%.17g", SPACING);
        snprintf(pts, sizeof pts, "%lld", (long long)n * n * n / 2);
        snprintf(mn, sizeof mn, "%d,%d,%d", sl.lo[0], sl.lo[1], sl.lo[2]);
        snprintf(centre, sizeof centre, "%.17g,%.17g,%.17g", sh.c[0], sh.c[1], sh.c[2]);
        snprintf(shape_ply, sizeof shape_ply, "%s/shape.ply", d.dir);
        const char *exs[] = {bin, "--shape", "torus", "--radius", R, "--minor", r, "--center", centre,
                             "--spacing", sp, "--points", pts, "--image-min", mn, "--method", "rd",
                             "--out", shape_ply, NULL};
        assert_int_equal(run_cmd(exs, 30000, NULL, NULL), 0);
        assert_same_ply(got_ply, shape_ply);
    }
    if (access(harness_bin("fccmesh-cat", bin2, sizeof bin2), X_OK) == 0) {
        const char *cat[] = {bin2, "--connect", d.addr, "--out", cat_ply, "--exit-when-idle", "0.5", NULL};
        assert_int_equal(run_cmd(cat, 30000, NULL, NULL), 0);
        assert_same_ply(cat_ply, ref_ply);
    }

    mesh_free(&got);
    mesh_free(&want);
    grid_free(g);
    tclient_close(&c);
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);
}

static void test_sixteen_clients(void **state)
{
    (void)state;
    daemon_proc d;
    char dir[256], tcp[64] = "tcp://127.0.0.1:0";
    assert_int_equal(harness_tmpdir(dir, sizeof dir), 0);
    char unixaddr[300];
    snprintf(unixaddr, sizeof unixaddr, "unix:%s/d.sock", dir);
    const char *args[] = {"--source", SOURCE, "--queue-frames", "4096", "--listen", unixaddr, "--listen", tcp,
                          "--log-level", "info", NULL};
    assert_int_equal(daemon_start(&d, dir, args), 0);
    /* the second listen line names the TCP port */
    char *log = daemon_log(&d);
    const char *t = strstr(log, "listening on tcp://");
    assert_non_null(t);
    char tcpaddr[100];
    snprintf(tcpaddr, sizeof tcpaddr, "%.*s", (int)strcspn(t + 13, "\n"), t + 13);
    free(log);

    enum { N = 16 };
    tclient c[N];
    /* all connect at once, before the stream is over, with mixed codings and transports */
    for (int i = 0; i < N; i++) {
        uint32_t cod = i % 4 == 0 ? 1u : i % 4 == 1 ? 3u : i % 4 == 2 ? 5u : 1u << PROTO_CODING_DIFF;
        assert_int_equal(tclient_open(&c[i], i % 2 ? tcpaddr : d.addr), 0);
        assert_int_equal(tclient_hello(&c[i], NULL, cod), 0);
    }
    for (int round = 0; round < 40; round++)
        for (int i = 0; i < N; i++)
            tclient_pump(&c[i], 2);
    for (int i = 0; i < N; i++)
        assert_int_equal(tclient_wait_quiet(&c[i], 20000), 0);
    mesh want = {0};
    grid_t *g = reference_grid();
    assert_int_equal(march_full(g, extractor_find("delaunay"), &want, NULL), 0);
    for (int i = 0; i < N; i++) {
        mesh got = {0};
        assert_int_equal(c[i].gaps, 0);
        assert_int_equal(tclient_mesh(&c[i], &got), 0);
        assert_true(mesh_equal(&got, &want));
        mesh_free(&got);
    }
    /* shutdown: BYE to every client, exit 0 */
    kill(d.pid, SIGTERM);
    for (int i = 0; i < N; i++) {
        for (int k = 0; k < harness_polls(100) && !c[i].closed; k++)
            tclient_pump(&c[i], 20);
        assert_true(c[i].got_bye);
        tclient_close(&c[i]);
    }
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);
    mesh_free(&want);
    grid_free(g);
}

static void test_restart_state(void **state)
{
    (void)state;
    char dir[256], st[300];
    assert_int_equal(harness_tmpdir(dir, sizeof dir), 0);
    snprintf(st, sizeof st, "%s/state.fccm", dir);
    daemon_proc d;
    start_torus(&d, dir, "--state", st);
    tclient c;
    connect_quiet(&c, d.addr, 1u);
    mesh before = {0};
    assert_int_equal(tclient_mesh(&c, &before), 0);
    uint64_t epoch1 = c.epoch;
    assert_true(before.nt > 0);
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);
    tclient_close(&c);
    assert_int_equal(access(st, R_OK), 0);

    /* the saved state alone (fccmesh-extract --state) gives the same mesh */
    char bin[512], ply[400], err[512];
    snprintf(ply, sizeof ply, "%s/state.ply", dir);
    const char *ex[] = {harness_bin("fccmesh-extract", bin, sizeof bin), "--state", st, "--out", ply, NULL};
    assert_int_equal(run_cmd(ex, 30000, NULL, NULL), 0);
    char ply2[400];
    snprintf(ply2, sizeof ply2, "%s/before.ply", dir);
    lattice_xf xf;
    xf_identity(&xf);
    xf.s = SPACING;
    assert_int_equal(mesh_export(ply2, MESH_FORMAT_PLY, &before, &xf, NULL, err, sizeof err), 0);
    assert_same_ply(ply, ply2);

    /* restart on a source that adds nothing new (the same slices again: no flips) */
    daemon_proc d2;
    start_torus(&d2, dir, "--state", st);
    tclient c2;
    connect_quiet(&c2, d2.addr, 1u);
    mesh after = {0};
    assert_int_equal(tclient_mesh(&c2, &after), 0);
    assert_true(mesh_equal(&before, &after));
    assert_true(c2.epoch != epoch1);   /* every start a new epoch */
    tclient_close(&c2);
    assert_int_equal(daemon_stop(&d2, SIGINT, 10000), 0);
    mesh_free(&before);
    mesh_free(&after);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_torus_matches_extract),
        cmocka_unit_test(test_sixteen_clients),
        cmocka_unit_test(test_restart_state),
    };
    signal(SIGPIPE, SIG_IGN);
    return cmocka_run_group_tests(tests, NULL, NULL);
}
