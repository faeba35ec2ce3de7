/* Record / replay: lossless round trip of every field, the shipped recording (not simulator
 * data), corrupt and truncated files stop at the first bad record with the earlier frames
 * delivered, malformed recorded frames are dropped and counted. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>
#include "drivers/record.h"
#include "drivers/source.h"

static char tmpdir[256];

static int setup(void **st)
{
    (void)st;
    snprintf(tmpdir, sizeof tmpdir, "/tmp/fccmesh-record-XXXXXX");
    return mkdtemp(tmpdir) ? 0 : -1;
}

static int teardown(void **st)
{
    (void)st;
    char cmd[300];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", tmpdir);
    return system(cmd) == 0 ? 0 : -1;
}

static void path_of(char *out, size_t n, const char *name) { snprintf(out, n, "%s/%s", tmpdir, name); }

typedef struct kept {
    frame f;
    uint8_t *data;
} kept;

/* Record n frames of uri into path, keeping copies. */
static void record_uri(const char *uri, const char *path, kept *k, int n)
{
    char err[256];
    source *s = source_open(uri, err, sizeof err);
    if (!s)
        fail_msg("%s", err);
    record_writer *w = record_writer_open(path, 0, err, sizeof err);
    assert_non_null(w);
    for (int i = 0; i < n; i++) {
        frame f;
        assert_int_equal(source_next(s, &f, 1000), 1);
        assert_int_equal(record_writer_write(w, &f, err, sizeof err), 0);
        k[i].f = f;
        k[i].data = malloc(f.size);
        memcpy(k[i].data, f.data, f.size);
    }
    assert_int_equal(record_writer_close(w, err, sizeof err), 0);
    source_close(s);
}

static void same_frame(const frame *a, const frame *b, const uint8_t *bdata)
{
    assert_int_equal(a->format, b->format);
    assert_int_equal(a->width, b->width);
    assert_int_equal(a->height, b->height);
    assert_int_equal(a->stride, b->stride);
    assert_int_equal(a->timestamp_ns, b->timestamp_ns);
    assert_int_equal(a->sequence, b->sequence);
    assert_int_equal(a->layer, b->layer);
    assert_int_equal(a->threshold, b->threshold);
    assert_memory_equal(&a->K, &b->K, sizeof a->K);
    assert_memory_equal(&a->pose, &b->pose, sizeof a->pose);
    assert_int_equal(a->size, b->size);
    assert_memory_equal(a->data, bdata, a->size);
}

static void round_trip(void **st)
{
    (void)st;
    char path[300], uri[320], err[256];
    kept k[6];
    path_of(path, sizeof path, "rt.fccrec");
    record_uri("sim:scene=moving,fps=0,width=48,height=36,noise=0.003,dropout=0.05", path, k, 4);
    /* slices too */
    char path2[300];
    path_of(path2, sizeof path2, "rt2.fccrec");
    record_uri("sim:scene=torus,mode=slices,fps=0,spacing=0.05,format=y16", path2, k + 4, 2);
    for (int pass = 0; pass < 2; pass++) {
        snprintf(uri, sizeof uri, "replay:%s,rate=0", pass ? path2 : path);
        source *s = source_open(uri, err, sizeof err);
        if (!s)
            fail_msg("%s", err);
        frame f;
        int n = pass ? 2 : 4;
        for (int i = 0; i < n; i++) {
            assert_int_equal(source_next(s, &f, 1000), 1);
            same_frame(&f, &k[pass * 4 + i].f, k[pass * 4 + i].data);
        }
        assert_int_equal(source_next(s, &f, 1000), SOURCE_EOF);
        assert_int_equal(s->c.frames, (uint64_t)n);
        source_close(s);
    }
    for (int i = 0; i < 6; i++)
        free(k[i].data);
}

/* tests/data/depth_ramp.fccrec, written by tests/sources/gen_replay_data.c */
static void shipped_file(void **st)
{
    (void)st;
    const char *dir = getenv("FCCMESH_SOURCE_DIR");
    char uri[600], err[256];
    snprintf(uri, sizeof uri, "replay:%s/tests/data/depth_ramp.fccrec,rate=0", dir ? dir : ".");
    source *s = source_open(uri, err, sizeof err);
    if (!s)
        fail_msg("%s", err);
    frame f;
    for (int i = 0; i < 3; i++) {
        assert_int_equal(source_next(s, &f, 1000), 1);
        assert_int_equal(f.format, FRAME_Z16);
        assert_int_equal(f.width, 32);
        assert_int_equal(f.height, 24);
        assert_int_equal(f.sequence, (uint64_t)i);
        assert_int_equal(f.timestamp_ns, 33333333ull * i);
        assert_true(f.K.fx == 30 && f.K.cx == 15.5 && f.K.cy == 11.5);
        assert_true(f.pose.R[0] == 1 && f.pose.R[4] == 1 && f.pose.R[8] == 1 && f.pose.t[2] == 0.1 * i);
        for (int v = 0; v < 24; v++)
            for (int u = 0; u < 32; u++) {
                unsigned want = (i == 1 && u == 5) ? 0 : 1000 + 10 * u + (v >= 12 ? 500 : 0) + 100 * i;
                const uint8_t *p = f.data + v * f.stride + 2 * u;
                assert_int_equal(p[0] | p[1] << 8, want);
            }
    }
    assert_int_equal(source_next(s, &f, 1000), 1);
    assert_int_equal(f.format, FRAME_GREY);
    assert_int_equal(f.layer, 7);
    assert_int_equal(f.threshold, 128);
    for (int v = 0; v < 8; v++)
        for (int u = 0; u < 16; u++)
            assert_int_equal(f.data[v * 16 + u], ((u + v) & 1) ? 0 : 255);
    assert_int_equal(source_next(s, &f, 1000), SOURCE_EOF);
    source_close(s);
}

static uint8_t *slurp(const char *path, size_t *n)
{
    FILE *f = fopen(path, "rb");
    assert_non_null(f);
    fseek(f, 0, SEEK_END);
    *n = (size_t)ftell(f);
    fseek(f, 0, SEEK_SET);
    uint8_t *b = malloc(*n);
    assert_int_equal(fread(b, 1, *n, f), *n);
    fclose(f);
    return b;
}

static void spit(const char *path, const uint8_t *b, size_t n)
{
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite(b, 1, n, f), n);
    fclose(f);
}

/* Play path: count the frames delivered, return the final status and message. */
static int play(const char *path, int *frames, char *msg, size_t msglen)
{
    char uri[400], err[256];
    snprintf(uri, sizeof uri, "replay:%s,rate=0", path);
    source *s = source_open(uri, err, sizeof err);
    if (!s) {
        snprintf(msg, msglen, "%s", err);
        *frames = -1;
        return SOURCE_ERR;
    }
    frame f;
    int r;
    *frames = 0;
    while ((r = source_next(s, &f, 1000)) == 1)
        (*frames)++;
    snprintf(msg, msglen, "%s", s->err);
    source_close(s);
    return r;
}

/* Byte offsets of each record in a recording made by record_uri. */
static size_t record_offset(const uint8_t *b, size_t n, int k)
{
    size_t off = RECORD_FILE_HEADER;
    for (int i = 0; i < k; i++) {
        assert_true(off + RECORD_FRAME_HEADER <= n);
        uint64_t comp = 0;
        for (int j = 0; j < 8; j++)
            comp |= (uint64_t)b[off + 184 + j] << (8 * j);
        off += RECORD_FRAME_HEADER + comp;
    }
    return off;
}

static void damaged_files(void **st)
{
    (void)st;
    char path[300], bad[300], msg[256];
    kept k[5];
    path_of(path, sizeof path, "good.fccrec");
    path_of(bad, sizeof bad, "bad.fccrec");
    record_uri("sim:scene=ball,fps=0,width=40,height=30,noise=0.002", path, k, 5);
    for (int i = 0; i < 5; i++)
        free(k[i].data);
    size_t n;
    uint8_t *b = slurp(path, &n);
    int frames;
    assert_int_equal(play(path, &frames, msg, sizeof msg), SOURCE_EOF);
    assert_int_equal(frames, 5);
    size_t r3 = record_offset(b, n, 3), r4 = record_offset(b, n, 4);
    /* truncated inside record 3's pixels, inside its header, and at a record boundary */
    spit(bad, b, r3 + RECORD_FRAME_HEADER + 10);
    assert_int_equal(play(bad, &frames, msg, sizeof msg), SOURCE_ERR);
    assert_int_equal(frames, 3);
    assert_non_null(strstr(msg, "record 3"));
    assert_non_null(strstr(msg, "truncated"));
    spit(bad, b, r3 + 50);
    assert_int_equal(play(bad, &frames, msg, sizeof msg), SOURCE_ERR);
    assert_int_equal(frames, 3);
    assert_non_null(strstr(msg, "truncated record header"));
    spit(bad, b, r4);
    assert_int_equal(play(bad, &frames, msg, sizeof msg), SOURCE_EOF);
    assert_int_equal(frames, 4);
    /* a flipped pixel byte: zstd's checksum catches it */
    uint8_t *c = malloc(n);
    memcpy(c, b, n);
    c[r3 + RECORD_FRAME_HEADER + (r4 - r3 - RECORD_FRAME_HEADER) / 2] ^= 0x40;
    spit(bad, c, n);
    assert_int_equal(play(bad, &frames, msg, sizeof msg), SOURCE_ERR);
    assert_int_equal(frames, 3);
    assert_non_null(strstr(msg, "record 3"));
    /* a flipped header byte (the width): the header checksum catches it */
    memcpy(c, b, n);
    c[r3 + 8] ^= 1;
    spit(bad, c, n);
    assert_int_equal(play(bad, &frames, msg, sizeof msg), SOURCE_ERR);
    assert_int_equal(frames, 3);
    assert_non_null(strstr(msg, "checksum"));
    /* garbage where the magic should be */
    memcpy(c, b, n);
    memcpy(c + r3, "JUNK", 4);
    spit(bad, c, n);
    assert_int_equal(play(bad, &frames, msg, sizeof msg), SOURCE_ERR);
    assert_non_null(strstr(msg, "magic"));
    /* not a recording at all; an empty file */
    spit(bad, (const uint8_t *)"hello world, this is not a recording", 36);
    assert_int_equal(play(bad, &frames, msg, sizeof msg), SOURCE_ERR);
    assert_non_null(strstr(msg, "not an fccmesh recording"));
    spit(bad, b, 0);
    assert_int_equal(play(bad, &frames, msg, sizeof msg), SOURCE_ERR);
    assert_non_null(strstr(msg, "shorter than"));
    free(c);
    free(b);
}

/* A recorded frame whose buffer does not hold its header's pixels: dropped on replay,
 * counted, the frames after it still delivered. */
static void malformed_recorded(void **st)
{
    (void)st;
    char path[300], err[256], uri[320];
    path_of(path, sizeof path, "malformed.fccrec");
    record_writer *w = record_writer_open(path, 0, err, sizeof err);
    assert_non_null(w);
    uint8_t px[64] = {0};
    for (int i = 0; i < 3; i++) {
        frame f = {.format = FRAME_GREY, .width = 8, .height = 8, .stride = 8, .data = px, .size = 64,
                   .sequence = (uint64_t)i};
        if (i == 1)
            f.size = 20;
        assert_int_equal(record_writer_write(w, &f, err, sizeof err), 0);
    }
    assert_int_equal(record_writer_close(w, err, sizeof err), 0);
    snprintf(uri, sizeof uri, "replay:%s,rate=0", path);
    source *s = source_open(uri, err, sizeof err);
    assert_non_null(s);
    frame f;
    assert_int_equal(source_next(s, &f, 1000), 1);
    assert_int_equal(f.sequence, 0);
    assert_int_equal(source_next(s, &f, 1000), 1);
    assert_int_equal(f.sequence, 2);
    assert_int_equal(source_next(s, &f, 1000), SOURCE_EOF);
    assert_int_equal(s->c.malformed, 1);
    assert_int_equal(s->c.frames, 2);
    source_close(s);
}

/* At a paced rate the second frame is not due at once: rate=0.02 plays the recording's 33 ms
 * step in 1.7 s, so that "not yet" holds however slow the machine is between the two calls
 * (at rate=1 the margin was the 33 ms itself). */
static void recorded_rate(void **st)
{
    (void)st;
    const char *dir = getenv("FCCMESH_SOURCE_DIR");
    char uri[600], err[256];
    snprintf(uri, sizeof uri, "replay:%s/tests/data/depth_ramp.fccrec,rate=0.02", dir ? dir : ".");
    source *s = source_open(uri, err, sizeof err);
    assert_non_null(s);
    frame f;
    assert_int_equal(source_next(s, &f, 1000), 1);
    assert_int_equal(source_next(s, &f, 0), 0);
    int r;
    while ((r = source_next(s, &f, 1000)) == 0) /* due 1.7 s later */
        ;
    assert_int_equal(r, 1);
    assert_int_equal(f.sequence, 1);
    source_close(s);
}

/* delay=S: no frame before S seconds after the start (a lower bound: a slow machine only
 * makes it later), then the stream as recorded (rate=0: at once); bad values refused. */
static void replay_delay(void **st)
{
    (void)st;
    const char *dir = getenv("FCCMESH_SOURCE_DIR");
    char uri[600], err[256];
    snprintf(uri, sizeof uri, "replay:%s/tests/data/depth_ramp.fccrec,rate=0,delay=1", dir ? dir : ".");
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    source *s = source_open(uri, err, sizeof err);
    if (!s)
        fail_msg("%s", err);
    frame f;
    /* a frame only once 1 s has passed (a pop right after the open may already be late on a
     * loaded machine: then the frame is due, and the clock says so) */
    int r = source_next(s, &f, 0);
    if (r == 0)
        r = source_next(s, &f, 10000);
    assert_int_equal(r, 1);
    clock_gettime(CLOCK_MONOTONIC, &t1);
    assert_true((double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec) >= 1.0);
    assert_int_equal(f.sequence, 0);
    assert_int_equal(source_next(s, &f, 0), 1); /* rate=0: the rest as fast as read */
    assert_int_equal(f.sequence, 1);
    source_close(s);
    const char *bad[] = {"delay=-1", "delay=x", "delay=1e9", "pace=1"};
    for (size_t i = 0; i < sizeof bad / sizeof *bad; i++) {
        snprintf(uri, sizeof uri, "replay:%s/tests/data/depth_ramp.fccrec,%s", dir ? dir : ".", bad[i]);
        err[0] = 0;
        assert_null(source_open(uri, err, sizeof err));
        if (!strstr(err, i < 3 ? "delay" : "rate, delay"))
            fail_msg("%s: %s", bad[i], err);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(round_trip),         cmocka_unit_test(shipped_file),  cmocka_unit_test(damaged_files),
        cmocka_unit_test(malformed_recorded), cmocka_unit_test(recorded_rate),  cmocka_unit_test(replay_delay),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
