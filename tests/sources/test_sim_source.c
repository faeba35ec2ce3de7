/* The source layer and the sim backend: URI errors, determinism, malformed-frame dropping,
 * end of stream, pacing fd. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <poll.h>
#include <stdio.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "drivers/source.h"

static void expect_open_error(const char *uri, const char *needle)
{
    char err[256] = "";
    source *s = source_open(uri, err, sizeof err);
    if (s)
        fail_msg("'%s' opened", uri ? uri : "(null)");
    if (!strstr(err, needle))
        fail_msg("'%s': message '%s' lacks '%s'", uri ? uri : "(null)", err, needle);
}

static void uri_errors(void **st)
{
    (void)st;
    expect_open_error("", "empty source URI");
    expect_open_error(NULL, "empty source URI");
    expect_open_error("nosuchkind", "no scheme");
    expect_open_error("bogus:x", "unknown source kind 'bogus'");
    expect_open_error("bogus:x", "sim:");
    expect_open_error("sim:scene=teapot", "unknown scene 'teapot'");
    expect_open_error("sim:mode=volume", "mode=volume");
    expect_open_error("sim:fps=fast", "fps=fast");
    expect_open_error("sim:frames=-3", "frames=-3");
    expect_open_error("sim:noise=2", "noise=2");
    expect_open_error("sim:dropout=1.5", "dropout=1.5");
    expect_open_error("sim:width=0", "width=0");
    expect_open_error("sim:colour=red", "unknown option 'colour'");
    expect_open_error("sim:scene", "sim takes KEY=VALUE");
    expect_open_error("sim:fps=1,,seed=2", "empty option");
    expect_open_error("sim:fps=1,fps=2", "given twice");
    expect_open_error("sim:fps=1,", "trailing comma");
    expect_open_error("sim:=3", "empty name");
    expect_open_error("sim:mode=slices,lattice=hex", "lattice=hex");
    expect_open_error("sim:scene=torus,radius=0.1,tube=0.2", "tube");
    expect_open_error("replay:", "replay:FILE");
    expect_open_error("replay:/nonexistent/file.rec", "cannot open recording /nonexistent/file.rec");
    expect_open_error("replay:x.rec,speed=2", "unknown option 'speed'");
}

static uint64_t frame_hash(const frame *f)
{
    uint64_t h = UINT64_C(1469598103934665603);
    for (size_t i = 0; i < f->size; i++)
        h = (h ^ f->data[i]) * UINT64_C(1099511628211);
    const uint8_t *p = (const uint8_t *)&f->pose;
    for (size_t i = 0; i < sizeof f->pose; i++)
        h = (h ^ p[i]) * UINT64_C(1099511628211);
    return h;
}

static void hashes(const char *uri, uint64_t *out, int n)
{
    char err[256];
    source *s = source_open(uri, err, sizeof err);
    if (!s)
        fail_msg("%s", err);
    frame f;
    for (int i = 0; i < n; i++) {
        assert_int_equal(source_next(s, &f, 1000), 1);
        assert_int_equal(f.sequence, (uint64_t)i);
        out[i] = frame_hash(&f);
    }
    source_close(s);
}

static void determinism(void **st)
{
    (void)st;
    uint64_t a[4], b[4], c[4];
    hashes("sim:scene=room,fps=0,width=64,height=48,noise=0.01,dropout=0.1,seed=7", a, 4);
    hashes("sim:scene=room,fps=0,width=64,height=48,noise=0.01,dropout=0.1,seed=7", b, 4);
    hashes("sim:scene=room,fps=0,width=64,height=48,noise=0.01,dropout=0.1,seed=8", c, 4);
    assert_memory_equal(a, b, sizeof a);
    for (int i = 0; i < 4; i++)
        assert_true(a[i] != c[i]);
    for (int i = 1; i < 4; i++) /* the camera moves */
        assert_true(a[i] != a[0]);
}

/* A depth frame holds metres of the right magnitude with the intrinsics and pose filled in. */
static void depth_frame_content(void **st)
{
    (void)st;
    char err[256];
    source *s = source_open("sim:scene=ball,fps=0,width=80,height=60,orbit_radius=2", err, sizeof err);
    assert_non_null(s);
    frame f;
    assert_int_equal(source_next(s, &f, 1000), 1);
    assert_int_equal(f.format, FRAME_Z16);
    assert_int_equal(f.width, 80);
    assert_int_equal(f.stride, 160);
    assert_true(f.K.fx > 0);
    const uint16_t *d = (const uint16_t *)f.data;
    /* the centre pixel looks at the ball's centre: depth = distance - R along the view axis */
    double dist = sqrt(f.pose.t[0] * f.pose.t[0] + f.pose.t[1] * f.pose.t[1] + f.pose.t[2] * f.pose.t[2]);
    uint16_t centre = d[30 * 80 + 40];
    assert_true(fabs(centre / 1000.0 - (dist - 0.5)) < 0.02);
    assert_int_equal(d[0], 0); /* the corner sees nothing */
    source_close(s);
}

static void malformed_dropped(void **st)
{
    (void)st;
    char err[256];
    source *s = source_open("sim:scene=ball,fps=0,width=32,height=24,frames=10,malformed=3", err, sizeof err);
    assert_non_null(s);
    frame f;
    uint64_t seqs[10];
    int n = 0, r;
    while ((r = source_next(s, &f, 1000)) == 1)
        seqs[n++] = f.sequence;
    assert_int_equal(r, SOURCE_EOF);
    assert_int_equal(n, 7);
    assert_int_equal(s->c.frames, 7);
    assert_int_equal(s->c.malformed, 3); /* sequences 2, 5, 8 */
    for (int i = 0; i < n; i++)
        assert_true(seqs[i] % 3 != 2);
    source_close(s);
}

static void paced_fd(void **st)
{
    (void)st;
    char err[256];
    /* 1 fps: "not due yet" holds however slow the machine is between two calls (at 20 fps the
     * margin was 50 ms) */
    source *s = source_open("sim:scene=ball,fps=1,width=16,height=12,frames=3", err, sizeof err);
    assert_non_null(s);
    assert_int_equal(source_start(s), 0);
    int fd = source_fd(s);
    assert_true(fd >= 0);
    frame f;
    assert_int_equal(source_next(s, &f, 5000), 1); /* the first frame is due at once */
    assert_int_equal(source_next(s, &f, 0), 0);    /* the next is 1 s away */
    assert_int_equal(s->c.timeouts, 1);
    struct pollfd p = {.fd = fd, .events = POLLIN};
    assert_int_equal(poll(&p, 1, 10000), 1);
    assert_int_equal(source_next(s, &f, 0), 1);
    assert_int_equal(source_next(s, &f, 10000), 1);
    assert_int_equal(source_next(s, &f, 10000), SOURCE_EOF);
    source_close(s);
}

static void list_sources(void **st)
{
    (void)st;
    char *buf = NULL;
    size_t len = 0;
    FILE *m = open_memstream(&buf, &len);
    source_list_all(m);
    fclose(m);
    assert_non_null(strstr(buf, "sim: "));
    assert_non_null(strstr(buf, "replay: "));
    free(buf);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(uri_errors),        cmocka_unit_test(determinism), cmocka_unit_test(depth_frame_content),
        cmocka_unit_test(malformed_dropped), cmocka_unit_test(paced_fd),    cmocka_unit_test(list_sources),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
