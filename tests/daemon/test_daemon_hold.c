/* Holding small moves through the real fccmeshd (docs/depth-fusion.md): the moving scene's
 * depth orbit at 30 fps (the e2e frames: blocks far from the moving ball and the orbit's new
 * evidence move a little, and holding them opens no seam with a changing neighbour, so some
 * are held; the small torus has none such), so the worker marches frame by frame and holds
 * blocks back; once the source has
 * ended the worker flushes, and a client that waits for the daemon to be quiet holds exactly
 * march_full of the grid the daemon saves on SIGTERM, with nothing held any more. With
 * --hold-steps 0 nothing is ever held. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "base/clock.h"
#include "grid/grid_file.h"
#include "harness.h"
#include "march/extractor.h"

static const char *SOURCE = "sim:scene=moving,mode=depth,frames=40,fps=30,width=320,height=240";
/* under the sanitizers (where the flush is not required) a lighter stream of the same scene */
static const char *SOURCE_SANITIZED = "sim:scene=moving,mode=depth,frames=20,fps=30,width=160,height=120";

static void run(const char *hold, int expect_flush)
{
    char dir[256], st[300];
    assert_int_equal(harness_tmpdir(dir, sizeof dir), 0);
    snprintf(st, sizeof st, "%s/state.fccm", dir);
    const char *args[] = {"--source", harness_sanitized() ? SOURCE_SANITIZED : SOURCE, "--state", st, "--hold-steps", hold, "--queue-frames", "4096",
                          "--log-level", "warn", NULL};
    daemon_proc d;
    assert_int_equal(daemon_start(&d, dir, args), 0);
    /* beside the raw client, one in delta coding and one in diff (its live deltas edits of the
     * blocks it holds): all three end with the same mesh, the diff one on far fewer bytes */
    tclient c, cd, cf;
    assert_int_equal(tclient_open(&c, d.addr), 0);
    assert_int_equal(tclient_hello(&c, NULL, 1u), 0);
    assert_int_equal(tclient_open(&cd, d.addr), 0);
    assert_int_equal(tclient_hello(&cd, NULL, 1u << PROTO_CODING_DELTA), 0);
    assert_int_equal(tclient_open(&cf, d.addr), 0);
    assert_int_equal(tclient_hello(&cf, NULL, 1u << PROTO_CODING_DIFF), 0);
    /* all three read as the stream goes (a client left unread falls behind and catches up on
     * whole records, as it should), then each waits for the daemon to be quiet */
    tclient *all[] = {&c, &cd, &cf};
    for (uint64_t end = fcc_now_ms() + (harness_sanitized() ? 3000 : 2500); fcc_now_ms() < end;)
        for (int k = 0; k < 3; k++)
            assert_int_equal(tclient_pump(all[k], 5), 0);
    assert_int_equal(tclient_wait_quiet(&c, 60000), 0);
    assert_int_equal(tclient_wait_quiet(&cd, 60000), 0);
    assert_int_equal(tclient_wait_quiet(&cf, 60000), 0);
    assert_int_equal(c.gaps, 0);
    assert_int_equal(cd.gaps + cf.gaps, 0);
    assert_int_equal(cd.welcome.coding, PROTO_CODING_DELTA);
    assert_int_equal(cf.welcome.coding, PROTO_CODING_DIFF);
    print_message("hold %s: stream bytes raw %llu, delta %llu, diff %llu; %llu diff records decoded against held "
                  "blocks\n", hold, (unsigned long long)c.bytes, (unsigned long long)cd.bytes,
                  (unsigned long long)cf.bytes, (unsigned long long)cf.base_hits);
    /* live deltas came as edits of what the client held, and every one named what it held */
    if (cf.base_hits == 0)
        fail_msg("no diff record named a base: the live deltas were not edits");
    assert_int_equal(cf.base_misses, 0);
    /* and the daemon says so: its count of such records is at least what this client decoded
     * (it counts each once per delta) */
    assert_true(tclient_stat(&cf, "diff_records") >= (int64_t)cf.base_hits);
    assert_int_equal(tclient_stat(&c, "blocks_held"), 0);
    int64_t flushes = tclient_stat(&c, "flushes");
    if (expect_flush && !harness_sanitized() && flushes < 1)
        fail_msg("no flush: nothing was held back");
    if (!expect_flush)
        assert_int_equal(flushes, 0);
    /* released holds are re-marches too; with nothing held none is released */
    const int64_t unheld = tclient_stat(&c, "blocks_unheld");
    assert_true(unheld >= 0 && unheld <= tclient_stat(&c, "dirty_blocks"));
    if (!expect_flush)
        assert_int_equal(unheld, 0);
    else if (!harness_sanitized() && unheld < 1) /* the moving scene releases dozens */
        fail_msg("no hold released: the seam rule did not run or is not reported");
    print_message("hold %s: %lld flushes, %lld holds released\n", hold, (long long)flushes, (long long)unheld);
    mesh got = {0};
    assert_int_equal(tclient_mesh(&c, &got), 0);
    assert_true(got.nt > 100);
    assert_int_equal(daemon_stop(&d, SIGTERM, 10000), 0);
    tclient_close(&c);
    char err[256];
    grid_t *g = grid_file_load(st, NULL, err, sizeof err);
    if (!g)
        fail_msg("%s", err);
    mesh want = {0}, gd = {0}, gf = {0};
    assert_int_equal(march_full(g, extractor_find("delaunay"), &want, NULL), 0);
    if (!mesh_equal(&got, &want))
        fail_msg("hold %s: the client's mesh is not march_full of the saved grid (%u vs %u triangles)", hold, got.nt,
                 want.nt);
    assert_int_equal(tclient_mesh(&cd, &gd), 0);
    assert_int_equal(tclient_mesh(&cf, &gf), 0);
    if (!mesh_equal(&gd, &want) || !mesh_equal(&gf, &want))
        fail_msg("hold %s: the delta / diff client's mesh is not march_full of the saved grid", hold);
    mesh_free(&gd);
    mesh_free(&gf);
    tclient_close(&cd);
    tclient_close(&cf);
    mesh_free(&got);
    mesh_free(&want);
    grid_free(g);
    harness_rmtree(dir);
}

static void test_flush_gives_full_mesh(void **state)
{
    (void)state;
    run("2", 1);
}

static void test_hold_off(void **state)
{
    (void)state;
    run("0", 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_flush_gives_full_mesh),
        cmocka_unit_test(test_hold_off),
    };
    int rc = cmocka_run_group_tests(tests, NULL, NULL);
    harness_kill_all();
    return rc;
}
