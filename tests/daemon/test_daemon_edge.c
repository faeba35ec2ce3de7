/* The depth edge filter through the real fccmeshd (docs/drivers.md "Depth edge filter"): a
 * recording of frames with a band of flying pixels (a wall at 0.8 m beside one at 1.2 m, four
 * columns between them in steps of 8 cm), written without an edge-filter hint, is replayed:
 *   - by default (a recording without the hint: on) the daemon's mesh is that of
 *     edge_filter=on, and another than that of edge_filter=0: the source's setting reaches the
 *     integrator;
 *   - the daemon's --record of that replay carries the setting (the sensor model) in its
 *     header, so its own replay fuses as the live run did.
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
#include "drivers/record.h"
#include "harness.h"
#include "mesh/mesh.h"

#define W 160
#define H 120
#define NF 3

static char g_dir[256], g_rec[320];

static void write_band_recording(const char *path)
{
    static float px[W * H];
    for (int v = 0; v < H; v++)
        for (int u = 0; u < W; u++)
            px[v * W + u] = u < 80 ? 0.8f : u < 84 ? 0.88f + 0.08f * (float)(u - 80) : 1.2f;
    record_hints h;
    memset(&h, 0, sizeof h);
    h.has_volume = 1;
    const double vol[6] = {-0.16, -0.12, 0.6, 0.16, 0.12, 1.3};
    memcpy(h.volume, vol, sizeof vol);
    char err[256];
    record_writer *w = record_writer_open_hints(path, 0, &h, err, sizeof err);
    if (!w)
        fail_msg("%s", err);
    for (int k = 0; k < NF; k++) {
        frame f;
        memset(&f, 0, sizeof f);
        f.format = FRAME_F32;
        f.width = W, f.height = H, f.stride = W * 4, f.size = sizeof px, f.data = (const uint8_t *)px;
        f.layer = -1;
        f.sequence = (uint64_t)k;
        f.timestamp_ns = (uint64_t)(k + 1) * 33333333u;
        f.K = (frame_intrinsics){525, 525, 79.5, 59.5};
        f.pose.R[0] = f.pose.R[4] = f.pose.R[8] = 1;
        assert_int_equal(record_writer_write(w, &f, err, sizeof err), 0);
    }
    assert_int_equal(record_writer_close(w, err, sizeof err), 0);
}

/* The daemon's mesh once quiet, on source uri (record: --record FILE, or NULL). */
static void mesh_of(const char *uri, const char *record, mesh *out)
{
    const char *args[] = {"--source", uri, "--spacing", "0.005", "--queue-frames", "64", "--stats-interval", "0",
                          record ? "--record" : NULL, record, NULL};
    daemon_proc d;
    assert_int_equal(daemon_start(&d, NULL, args), 0);
    tclient c;
    assert_int_equal(tclient_open(&c, d.addr), 0);
    assert_int_equal(tclient_hello(&c, NULL, 1), 0);
    assert_int_equal(tclient_wait_quiet(&c, 60000), 0);
    assert_int_equal(tclient_stat(&c, "frames_integrated"), NF);
    assert_int_equal(tclient_mesh(&c, out), 0);
    tclient_close(&c);
    assert_int_equal(daemon_stop(&d, SIGTERM, 20000), 0);
}

static void replay_default_is_on(void **state)
{
    (void)state;
    char uri[400], rec2[340];
    mesh def = {0}, on = {0}, off = {0}, again = {0};
    snprintf(rec2, sizeof rec2, "%s/again.fccrec", g_dir);
    snprintf(uri, sizeof uri, "replay:%s,rate=0", g_rec);
    mesh_of(uri, rec2, &def);
    snprintf(uri, sizeof uri, "replay:%s,rate=0,edge_filter=on", g_rec);
    mesh_of(uri, NULL, &on);
    snprintf(uri, sizeof uri, "replay:%s,rate=0,edge_filter=0", g_rec);
    mesh_of(uri, NULL, &off);
    print_message("band: %u triangles by default, %u with edge_filter=on, %u with edge_filter=0\n", def.nt, on.nt,
                  off.nt);
    assert_true(def.nt > 100);
    assert_true(mesh_equal(&def, &on));
    assert_false(mesh_equal(&def, &off));
    /* the daemon's recording says what it fused with */
    char err[256];
    record_reader *rd = record_reader_open(rec2, err, sizeof err);
    if (!rd)
        fail_msg("%s", err);
    record_hints h;
    record_reader_hints(rd, &h);
    record_reader_close(rd);
    assert_int_equal(h.has_edge_filter, 1);
    assert_true(h.edge_filter == -1);
    snprintf(uri, sizeof uri, "replay:%s,rate=0", rec2);
    mesh_of(uri, NULL, &again);
    assert_true(mesh_equal(&def, &again));
    mesh_free(&def);
    mesh_free(&on);
    mesh_free(&off);
    mesh_free(&again);
}

static int setup(void **state)
{
    (void)state;
    if (harness_tmpdir(g_dir, sizeof g_dir))
        return -1;
    snprintf(g_rec, sizeof g_rec, "%s/band.fccrec", g_dir);
    write_band_recording(g_rec);
    return 0;
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(replay_default_is_on),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
