/* The v4l2 backend against the in-process fake device (fake_v4l2.h): frames and their
 * metadata, EAGAIN, malformed buffers, device loss and reopen, format changes, refusals. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <linux/videodev2.h>
#include <string.h>
#include "drivers/v4l2.h"
#include "fake_v4l2.h"

#define N(a) (sizeof(a) / sizeof((a)[0]))

static void open_fake(source *s, fake_v4l2 *f, const char *arg)
{
    memset(s, 0, sizeof *s);
    s->ops = &SOURCE_V4L2;
    int r = v4l2_open_with(s, arg, &f->sys);
    if (r) fprintf(stderr, "open failed: %s\n", s->err);
    assert_int_equal(r, 0);
    assert_int_equal(s->ops->start(s), 0);
}

static void close_fake(source *s, fake_v4l2 *f)
{
    s->ops->close(s);
    assert_null(s->apidata);
    assert_int_equal(f->fd, -1);      /* closed */
    assert_int_equal(f->mapped, 0);   /* every mapping undone */
    fake_v4l2_free(f);
}

/* The frame's pixels are exactly the fake's pattern for the buffer it came from. */
static uint32_t check_pixels(const fake_v4l2 *f, const frame *fr)
{
    uint32_t key = fake_v4l2_key_of(f, fr->data);
    assert_int_not_equal(key, UINT32_MAX);
    int bpp = frame_format_bpp(fr->format);
    for (uint32_t y = 0; y < fr->height; y++)
        for (uint32_t x = 0; x < fr->width; x++) {
            uint16_t want = fake_v4l2_pixel(key, x, y), got;
            const uint8_t *p = fr->data + (size_t)y * fr->stride + (size_t)x * (size_t)bpp;
            if (bpp == 1) {
                got = p[0];
                want &= 0xff;
            } else {
                memcpy(&got, p, 2);
            }
            if (got != want) fail_msg("pixel (%u,%u) of key %u: %u != %u", x, y, key, got, want);
        }
    assert_int_equal(fr->timestamp_ns, fake_v4l2_ts_us(key) * 1000u);
    char err[128];
    assert_int_equal(frame_validate(fr, err, sizeof err), 0);
    return key;
}

static void frames_delivered_with_metadata(void **state)
{
    (void)state;
    static const fv_step script[] = {{FV_FRAME, 0, 0, 0}, {FV_FRAME, 0, 0, 0}, {FV_FRAME, 0, 0, 0}, {FV_FRAME, 0, 0, 0}, {FV_FRAME, 0, 0, 0},
                                     {FV_FRAME, 0, 0, 0}, {FV_FRAME, 0, 0, 0}, {FV_FRAME, 0, 0, 0}, {FV_FRAME, 0, 0, 0}, {FV_FRAME, 0, 0, 0}};
    const uint32_t fmts[] = {V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_Z16};
    fake_v4l2 f;
    fake_v4l2_init(&f, fmts, 2, 320, 240, script, N(script));
    source s;
    open_fake(&s, &f, "/dev/video0,buffers=3,fx=500,fy=501,cx=160.5,cy=119.5");
    assert_int_equal(f.nbuf, 3);
    assert_int_equal(f.fourcc, V4L2_PIX_FMT_Z16); /* negotiated away from YUYV */
    for (uint32_t i = 0; i < N(script); i++) {
        frame fr;
        assert_int_equal(s.ops->next(&s, &fr, 100), 1);
        assert_int_equal(fr.format, FRAME_Z16);
        assert_int_equal(fr.width, 320);
        assert_int_equal(fr.height, 240);
        assert_int_equal(fr.stride, 640);
        assert_int_equal(fr.size, 640 * 240);
        assert_int_equal(fr.sequence, i);
        assert_int_equal(fr.layer, -1);
        assert_true(fr.K.fx == 500 && fr.K.fy == 501 && fr.K.cx == 160.5 && fr.K.cy == 119.5);
        assert_true(fr.pose.R[0] == 1 && fr.pose.R[4] == 1 && fr.pose.R[8] == 1 && fr.pose.t[2] == 0);
        assert_int_equal(check_pixels(&f, &fr), i);
    }
    frame fr;
    assert_int_equal(s.ops->next(&s, &fr, 10), 0); /* script over: a timeout */
    assert_int_equal(s.c.malformed, 0);
    assert_int_equal(s.c.reopens, 0);
    assert_true(s.ops->fd(&s) >= 0);
    s.ops->stop(&s);
    assert_int_equal(f.mapped, 0);
    close_fake(&s, &f);
}

static void eagain_is_retried(void **state)
{
    (void)state;
    static const fv_step script[] = {{FV_FRAME, 0, 0, 0}, {FV_EAGAIN, 0, 0, 0}, {FV_EAGAIN, 0, 0, 0}, {FV_FRAME, 0, 0, 0}};
    const uint32_t fmts[] = {V4L2_PIX_FMT_Z16};
    fake_v4l2 f;
    fake_v4l2_init(&f, fmts, 1, 64, 48, script, N(script));
    source s;
    open_fake(&s, &f, "/dev/video0");
    frame fr;
    assert_int_equal(s.ops->next(&s, &fr, 100), 1);
    assert_int_equal(fr.sequence, 0);
    assert_int_equal(s.ops->next(&s, &fr, 100), 1);
    assert_int_equal(fr.sequence, 1);
    check_pixels(&f, &fr);
    close_fake(&s, &f);
}

static void malformed_dropped_stream_goes_on(void **state)
{
    (void)state;
    static const fv_step script[] = {{FV_FRAME, 0, 0, 0}, {FV_SHORT, 0, 0, 0},   {FV_FRAME, 0, 0, 0},
                                     {FV_OVERSIZE, 0, 0, 0}, {FV_ERRFLAG, 0, 0, 0}, {FV_FRAME, 0, 0, 0}};
    const uint32_t fmts[] = {V4L2_PIX_FMT_Y16};
    fake_v4l2 f;
    fake_v4l2_init(&f, fmts, 1, 100, 30, script, N(script));
    source s;
    open_fake(&s, &f, "/dev/video0,buffers=2,threshold=1000");
    const uint64_t want_seq[] = {0, 2, 5};
    for (int i = 0; i < 3; i++) {
        frame fr;
        assert_int_equal(s.ops->next(&s, &fr, 100), 1);
        assert_int_equal(fr.format, FRAME_Y16);
        assert_int_equal(fr.sequence, want_seq[i]);
        assert_int_equal(fr.layer, (int32_t)want_seq[i]);
        assert_int_equal(fr.threshold, 1000);
        assert_int_equal(check_pixels(&f, &fr), want_seq[i]);
    }
    assert_int_equal(s.c.malformed, 3);
    close_fake(&s, &f);
}

static void reopen_after_enodev(void **state)
{
    (void)state;
    /* gone for 3 open attempts, then back */
    static const fv_step script[] = {{FV_FRAME, 0, 0, 0}, {FV_FRAME, 0, 0, 0}, {FV_ENODEV, 3, 0, 0}, {FV_FRAME, 0, 0, 0}, {FV_FRAME, 0, 0, 0}};
    const uint32_t fmts[] = {V4L2_PIX_FMT_Z16};
    fake_v4l2 f;
    fake_v4l2_init(&f, fmts, 1, 80, 60, script, N(script));
    source s;
    open_fake(&s, &f, "/dev/video0,backoff_ms=1,backoff_max_ms=4");
    uint64_t last = 0;
    for (uint32_t i = 0; i < 4; i++) {
        frame fr;
        assert_int_equal(s.ops->next(&s, &fr, 5000), 1);
        if (i) assert_true(fr.sequence > last); /* increasing across the reopen */
        last = fr.sequence;
        assert_int_equal(check_pixels(&f, &fr), i);
        assert_int_equal(s.ops->fd(&s), f.fd);
    }
    assert_int_equal(s.c.reopens, 1);
    assert_int_equal(f.failed_opens, 3);
    assert_int_equal(f.opens, 2);
    assert_int_equal(f.streamons, 2);
    close_fake(&s, &f);
}

static void reopen_after_eio(void **state)
{
    (void)state;
    static const fv_step script[] = {{FV_FRAME, 0, 0, 0}, {FV_EIO, 0, 0, 0}, {FV_FRAME, 0, 0, 0}, {FV_EIO, 0, 0, 0}, {FV_FRAME, 0, 0, 0}};
    const uint32_t fmts[] = {V4L2_PIX_FMT_GREY};
    fake_v4l2 f;
    fake_v4l2_init(&f, fmts, 1, 33, 17, script, N(script));
    source s;
    open_fake(&s, &f, "/dev/video0,backoff_ms=1");
    for (uint32_t i = 0; i < 3; i++) {
        frame fr;
        assert_int_equal(s.ops->next(&s, &fr, 5000), 1);
        assert_int_equal(fr.format, FRAME_GREY);
        assert_int_equal(fr.stride, 33);
        assert_int_equal(fr.threshold, 128);
        assert_int_equal(check_pixels(&f, &fr), i);
    }
    assert_int_equal(s.c.reopens, 2);
    close_fake(&s, &f);
}

static void reopen_after_pollerr(void **state)
{
    (void)state;
    static const fv_step script[] = {{FV_FRAME, 0, 0, 0}, {FV_UNPLUG, 2, 0, 0}, {FV_FRAME, 0, 0, 0}};
    const uint32_t fmts[] = {V4L2_PIX_FMT_Y16};
    fake_v4l2 f;
    fake_v4l2_init(&f, fmts, 1, 40, 30, script, N(script));
    source s;
    open_fake(&s, &f, "/dev/video0,backoff_ms=1");
    for (uint32_t i = 0; i < 2; i++) {
        frame fr;
        assert_int_equal(s.ops->next(&s, &fr, 5000), 1);
        assert_int_equal(check_pixels(&f, &fr), i);
    }
    assert_int_equal(s.c.reopens, 1);
    assert_int_equal(f.failed_opens, 2);
    close_fake(&s, &f);
}

static void lost_device_honours_timeout(void **state)
{
    (void)state;
    static const fv_step script[] = {{FV_FRAME, 0, 0, 0}, {FV_ENODEV, 1000000, 0, 0}};
    const uint32_t fmts[] = {V4L2_PIX_FMT_Z16};
    fake_v4l2 f;
    fake_v4l2_init(&f, fmts, 1, 16, 16, script, N(script));
    source s;
    open_fake(&s, &f, "/dev/video0,backoff_ms=2,backoff_max_ms=8");
    frame fr;
    assert_int_equal(s.ops->next(&s, &fr, 100), 1);
    assert_int_equal(s.ops->next(&s, &fr, 30), 0); /* lost: returns on time, no frame */
    assert_int_equal(s.ops->next(&s, &fr, 30), 0);
    assert_int_equal(s.ops->fd(&s), -1);
    assert_int_equal(s.c.reopens, 0);
    assert_true(f.failed_opens >= 2);
    close_fake(&s, &f);
}

static void format_change_renegotiates(void **state)
{
    (void)state;
    static const fv_step script[] = {{FV_FRAME, 0, 0, 0}, {FV_FMT_CHANGE, 160, 120, 0}, {FV_FRAME, 0, 0, 0},
                                     {FV_FMT_CHANGE, 400, 300, 0}, {FV_FRAME, 0, 0, 0}};
    const uint32_t fmts[] = {V4L2_PIX_FMT_Z16};
    fake_v4l2 f;
    fake_v4l2_init(&f, fmts, 1, 320, 240, script, N(script));
    source s;
    open_fake(&s, &f, "/dev/video0");
    const uint32_t w[] = {320, 160, 400}, h[] = {240, 120, 300};
    for (int i = 0; i < 3; i++) {
        frame fr;
        assert_int_equal(s.ops->next(&s, &fr, 100), 1);
        assert_int_equal(fr.width, w[i]);
        assert_int_equal(fr.height, h[i]);
        assert_int_equal(fr.stride, 2 * w[i]);
        assert_int_equal(check_pixels(&f, &fr), (uint32_t)i);
    }
    assert_int_equal(f.streamons, 3);
    assert_int_equal(s.c.reopens, 0);
    close_fake(&s, &f);
}

static void format_change_to_unsupported_is_undone(void **state)
{
    (void)state;
    /* the device switches itself to YUYV; the backend asks for Z16 back */
    static const fv_step script[] = {{FV_FRAME, 0, 0, 0}, {FV_FMT_CHANGE, 64, 64, V4L2_PIX_FMT_YUYV}, {FV_FRAME, 0, 0, 0}};
    const uint32_t fmts[] = {V4L2_PIX_FMT_Z16, V4L2_PIX_FMT_YUYV};
    fake_v4l2 f;
    fake_v4l2_init(&f, fmts, 2, 32, 32, script, N(script));
    source s;
    open_fake(&s, &f, "/dev/video0");
    frame fr;
    assert_int_equal(s.ops->next(&s, &fr, 100), 1);
    assert_int_equal(s.ops->next(&s, &fr, 100), 1);
    assert_int_equal(fr.format, FRAME_Z16);
    assert_int_equal(fr.width, 64);
    check_pixels(&f, &fr);
    close_fake(&s, &f);
}

static void yuyv_only_refused(void **state)
{
    (void)state;
    const uint32_t fmts[] = {V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_MJPEG};
    fake_v4l2 f;
    fake_v4l2_init(&f, fmts, 2, 640, 480, NULL, 0);
    source s;
    memset(&s, 0, sizeof s);
    s.ops = &SOURCE_V4L2;
    assert_int_equal(v4l2_open_with(&s, "/dev/video3", &f.sys), SOURCE_ERR);
    assert_string_equal(s.err, "/dev/video3 offers YUYV, MJPG; supported: Z16, Y16, GREY");
    assert_null(s.apidata);
    assert_int_equal(f.fd, -1);
    fake_v4l2_free(&f);
}

static void requested_format_not_offered(void **state)
{
    (void)state;
    const uint32_t fmts[] = {V4L2_PIX_FMT_GREY, V4L2_PIX_FMT_YUYV};
    fake_v4l2 f;
    fake_v4l2_init(&f, fmts, 2, 640, 480, NULL, 0);
    source s;
    memset(&s, 0, sizeof s);
    s.ops = &SOURCE_V4L2;
    assert_int_equal(v4l2_open_with(&s, "/dev/video1,format=Z16", &f.sys), SOURCE_ERR);
    assert_string_equal(s.err, "/dev/video1 does not offer Z16; it offers GREY, YUYV; supported: Z16, Y16, GREY");
    assert_int_equal(v4l2_open_with(&s, "/dev/video1,format=RGB3", &f.sys), SOURCE_ERR);
    assert_string_equal(s.err, "format=RGB3 not supported; supported: Z16, Y16, GREY");
    assert_int_equal(f.fd, -1);
    fake_v4l2_free(&f);
}

static void capabilities_checked(void **state)
{
    (void)state;
    const uint32_t fmts[] = {V4L2_PIX_FMT_Z16};
    fake_v4l2 f;
    fake_v4l2_init(&f, fmts, 1, 64, 64, NULL, 0);
    source s;
    memset(&s, 0, sizeof s);
    s.ops = &SOURCE_V4L2;
    f.caps = V4L2_CAP_VIDEO_OUTPUT | V4L2_CAP_STREAMING;
    assert_int_equal(v4l2_open_with(&s, "/dev/video0", &f.sys), SOURCE_ERR);
    assert_string_equal(s.err, "/dev/video0 (fake depth camera) is not a single-planar video capture device");
    f.caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_READWRITE;
    assert_int_equal(v4l2_open_with(&s, "/dev/video0", &f.sys), SOURCE_ERR);
    assert_string_equal(s.err, "/dev/video0 (fake depth camera) does not support streaming I/O");
    assert_int_equal(f.fd, -1);
    /* a driver that grants a single buffer is refused at start */
    f.caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
    f.max_bufs = 1;
    assert_int_equal(v4l2_open_with(&s, "/dev/video0", &f.sys), 0);
    assert_int_equal(s.ops->start(&s), SOURCE_ERR);
    assert_string_equal(s.err, "/dev/video0: driver gave 1 buffers, need 2..32");
    s.ops->close(&s);
    assert_int_equal(f.fd, -1);
    assert_int_equal(f.mapped, 0);
    fake_v4l2_free(&f);
}

static void bad_options_refused(void **state)
{
    (void)state;
    const uint32_t fmts[] = {V4L2_PIX_FMT_Z16};
    fake_v4l2 f;
    fake_v4l2_init(&f, fmts, 1, 64, 64, NULL, 0);
    const char *bad[] = {"", ",width=3", "/dev/video0,buffers=1", "/dev/video0,buffers=99", "/dev/video0,width=-4",
                         "/dev/video0,fx=abc", "/dev/video0,colour=blue", "/dev/video0,width"};
    for (size_t i = 0; i < N(bad); i++) {
        source s;
        memset(&s, 0, sizeof s);
        s.ops = &SOURCE_V4L2;
        assert_int_equal(v4l2_open_with(&s, bad[i], &f.sys), SOURCE_ERR);
        assert_true(s.err[0] != 0);
        assert_int_equal(f.opens, 0); /* refused before touching the device */
    }
    source s;
    memset(&s, 0, sizeof s);
    s.ops = &SOURCE_V4L2;
    assert_int_equal(v4l2_open_with(&s, "/dev/video0,colour=blue", &f.sys), SOURCE_ERR);
    assert_string_equal(s.err, "unknown option 'colour' (known: format, width, height, buffers, fx, fy, cx, cy, "
                               "threshold, backoff_ms, backoff_max_ms)");
    fake_v4l2_free(&f);
}

static void real_seam_missing_node(void **state)
{
    (void)state;
    source s;
    memset(&s, 0, sizeof s);
    s.ops = &SOURCE_V4L2;
    assert_int_equal(s.ops->open(&s, "/nonexistent/video9"), SOURCE_ERR);
    assert_string_equal(s.err, "cannot open /nonexistent/video9: No such file or directory");
    /* a file that is not a V4L2 node: QUERYCAP fails with ENOTTY through real ioctl */
    assert_int_equal(s.ops->open(&s, "/dev/null"), SOURCE_ERR);
    assert_non_null(strstr(s.err, "is not a V4L2 device"));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(frames_delivered_with_metadata),
        cmocka_unit_test(eagain_is_retried),
        cmocka_unit_test(malformed_dropped_stream_goes_on),
        cmocka_unit_test(reopen_after_enodev),
        cmocka_unit_test(reopen_after_eio),
        cmocka_unit_test(reopen_after_pollerr),
        cmocka_unit_test(lost_device_honours_timeout),
        cmocka_unit_test(format_change_renegotiates),
        cmocka_unit_test(format_change_to_unsupported_is_undone),
        cmocka_unit_test(yuyv_only_refused),
        cmocka_unit_test(requested_format_not_offered),
        cmocka_unit_test(capabilities_checked),
        cmocka_unit_test(bad_options_refused),
        cmocka_unit_test(real_seam_missing_node),
    };
    return cmocka_run_group_tests_name("v4l2", tests, NULL, NULL);
}
