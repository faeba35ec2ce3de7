/* The usb:kinect backend end to end through libusb and umockdev: a hand-written Kinect
 * camera (045e:02ae) in a umockdev testbed, whose usbfs ioctls are answered in-process by a
 * fake device (control transfers for the camera's register commands, isochronous URBs on
 * endpoint 0x82 filled from a synthesised packet stream). The binary re-executes itself under
 * umockdev-wrapper, which preloads the library that redirects /sys and /dev. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <errno.h>
#include <sys/ioctl.h>
#include <linux/usbdevice_fs.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <umockdev.h>
#include <unistd.h>
#include "drivers/kinect_stream.h"
#include "drivers/kinect_usb.h"

#define SYSPATH "/sys/devices/pci0000:00/0000:00:14.0/usb1/1-2"
#define DEVNODE "/dev/bus/usb/001/005"
#define SERIAL "A00364A11700045A"
#define NPIX (KINECT_DEPTH_W * KINECT_DEPTH_H)
#define NFRAMES 5

/* The camera as umockdev sees it: sysfs attributes and the raw descriptors (device: USB 2.0,
 * 045e:02ae, 1 configuration; interface 0 with isochronous endpoints 0x81 and 0x82). */
static const char *camera_desc =
    "P: /devices/pci0000:00/0000:00:14.0/usb1/1-2\n"
    "N: bus/usb/001/005\n"
    "E: SUBSYSTEM=usb\n"
    "E: DEVTYPE=usb_device\n"
    "E: DRIVER=usb\n"
    "E: DEVNAME=/dev/bus/usb/001/005\n"
    "E: BUSNUM=001\n"
    "E: DEVNUM=005\n"
    "E: PRODUCT=45e/2ae/10b\n"
    "A: busnum=1\\n\n"
    "A: devnum=5\\n\n"
    "A: idVendor=045e\\n\n"
    "A: idProduct=02ae\\n\n"
    "A: serial=" SERIAL "\\n\n"
    "A: product=Xbox NUI Camera\\n\n"
    "A: bConfigurationValue=1\\n\n"
    "A: speed=480\\n\n"
    "H: descriptors=12010002000000405E04AE020B0101020301"
    "09022000010100C032"
    "0904000002FFFFFF00"
    "0705810101C00B01"
    "07058201700B01\n";

/* ---- the fake camera behind usbfs ---- */

typedef struct fake_cam {
    pthread_mutex_t mu;
    int gone;                               /* unplugged: every ioctl fails with ENODEV */
    uint16_t regs[256];
    uint16_t log[64][2];                    /* register writes in order */
    int nlog;
    uint8_t reply[16];
    int reply_len;
    struct usbdevfs_urb *done[512];         /* completed, waiting to be reaped */
    int ndone;
    struct usbdevfs_urb *iso[64];           /* submitted iso URBs waiting for data */
    int niso;
    uint8_t *pkts;                          /* the packet stream: npkts x KINECT_DEPTH_PKT_SIZE */
    size_t *lens;
    size_t npkts, pos, limit;            /* packets sent so far, and allowed */
    unsigned controls, iso_submits, discards;
} fake_cam;

static fake_cam cam;
static uint16_t *raw_frames[NFRAMES];       /* the raw readings of each frame sent */
static UMockdevTestbed *testbed;
static UMockdevIoctlBase *handler;

/* Fill waiting iso URBs while streaming, up to packet limit (the test paces the camera so
 * that it sends no faster than frames are taken; the backend keeps only the newest frame).
 * Packets past the limit or the end of the stream go out empty, as a real idle pipe does. */
static void pump(void)
{
    while (cam.regs[0x06] == 2 && cam.niso && cam.pos < cam.limit) {
        struct usbdevfs_urb *u = cam.iso[0];
        memmove(cam.iso, cam.iso + 1, (size_t)(cam.niso - 1) * sizeof cam.iso[0]);
        cam.niso--;
        uint8_t *b = u->buffer;
        int total = 0;
        for (int i = 0; i < u->number_of_packets; i++) {
            size_t l = 0;
            if (cam.pos < cam.limit) {
                l = cam.lens[cam.pos];
                memcpy(b, cam.pkts + cam.pos * KINECT_DEPTH_PKT_SIZE, l);
                cam.pos++;
            }
            u->iso_frame_desc[i].actual_length = (unsigned)l;
            u->iso_frame_desc[i].status = 0;
            b += u->iso_frame_desc[i].length;
            total += (int)l;
        }
        u->actual_length = total;
        u->status = 0;
        u->error_count = 0;
        cam.done[cam.ndone++] = u;
    }
}

static void control(struct usbdevfs_urb *u)
{
    uint8_t *setup = u->buffer, *data = setup + 8;
    int wlen = setup[6] | setup[7] << 8;
    cam.controls++;
    u->status = 0;
    u->actual_length = 0;
    if (setup[0] == 0x40 && setup[1] == 0 && wlen >= 8 && data[0] == 'G' && data[1] == 'M') {
        uint16_t cmd = (uint16_t)(data[4] | data[5] << 8), tag = (uint16_t)(data[6] | data[7] << 8);
        int nwords = data[2] | data[3] << 8;
        if (cmd == 0x03 && nwords == 2 && wlen >= 12) {
            uint16_t reg = (uint16_t)(data[8] | data[9] << 8), val = (uint16_t)(data[10] | data[11] << 8);
            if (reg < 256) cam.regs[reg] = val;
            if (cam.nlog < 64) {
                cam.log[cam.nlog][0] = reg;
                cam.log[cam.nlog][1] = val;
                cam.nlog++;
            }
        }
        const uint8_t r[10] = {'R', 'B', 1, 0, (uint8_t)cmd, (uint8_t)(cmd >> 8), (uint8_t)tag, (uint8_t)(tag >> 8), 0, 0};
        memcpy(cam.reply, r, sizeof r);
        cam.reply_len = sizeof r;
        u->actual_length = wlen;
    } else if (setup[0] == 0xc0 && setup[1] == 0) {
        int n = cam.reply_len < wlen ? cam.reply_len : wlen;
        memcpy(data, cam.reply, (size_t)n);
        u->actual_length = n;
        cam.reply_len = 0;
    } else {
        u->status = -EPIPE; /* stall anything else */
    }
    cam.done[cam.ndone++] = u;
}

static gboolean on_ioctl(UMockdevIoctlBase *h, UMockdevIoctlClient *client, gpointer user)
{
    (void)h;
    (void)user;
    gulong req = umockdev_ioctl_client_get_request(client);
    UMockdevIoctlData *arg = umockdev_ioctl_client_get_arg(client);
    void *p; /* the ioctl's pointer argument: same address space, so usable directly */
    memcpy(&p, arg->data, sizeof p);
    int ret = 0, err = 0;
    pthread_mutex_lock(&cam.mu);
    int reap = req == USBDEVFS_REAPURB || req == USBDEVFS_REAPURBNDELAY;
    if (cam.gone && !(reap && cam.ndone)) { /* after a disconnect only the dead URBs can be reaped */
        ret = -1;
        err = ENODEV;
    } else {
        switch (req) {
        case USBDEVFS_GET_CAPABILITIES:
            *(uint32_t *)p = USBDEVFS_CAP_BULK_CONTINUATION | USBDEVFS_CAP_NO_PACKET_SIZE_LIM |
                             USBDEVFS_CAP_REAP_AFTER_DISCONNECT | USBDEVFS_CAP_ZERO_PACKET;
            break;
        case USBDEVFS_CLAIMINTERFACE:
        case USBDEVFS_RELEASEINTERFACE:
        case USBDEVFS_SETINTERFACE:
        case USBDEVFS_CLEAR_HALT:
        case USBDEVFS_RESET:
        case USBDEVFS_DISCONNECT_CLAIM:
            break;
        case USBDEVFS_GETDRIVER:
            ret = -1;
            err = ENODATA; /* no kernel driver bound */
            break;
        case USBDEVFS_SUBMITURB: {
            struct usbdevfs_urb *u = p;
            if (u->type == USBDEVFS_URB_TYPE_CONTROL) {
                control(u);
            } else if (u->type == USBDEVFS_URB_TYPE_ISO && u->endpoint == 0x82 && cam.niso < 64) {
                cam.iso_submits++;
                cam.iso[cam.niso++] = u;
            } else {
                ret = -1;
                err = EINVAL;
            }
            break;
        }
        case USBDEVFS_DISCARDURB: {
            int i = 0;
            while (i < cam.niso && cam.iso[i] != p) i++;
            if (i == cam.niso) {
                ret = -1;
                err = EINVAL;
                break;
            }
            struct usbdevfs_urb *u = cam.iso[i];
            memmove(cam.iso + i, cam.iso + i + 1, (size_t)(cam.niso - i - 1) * sizeof cam.iso[0]);
            cam.niso--;
            u->status = -ENOENT;
            cam.done[cam.ndone++] = u;
            cam.discards++;
            break;
        }
        case USBDEVFS_REAPURB:
        case USBDEVFS_REAPURBNDELAY:
            pump();
            if (!cam.ndone) {
                ret = -1;
                err = EAGAIN;
                break;
            }
            *(void **)p = cam.done[0];
            memmove(cam.done, cam.done + 1, (size_t)(cam.ndone - 1) * sizeof cam.done[0]);
            cam.ndone--;
            break;
        default:
            pthread_mutex_unlock(&cam.mu);
            return FALSE;
        }
    }
    pthread_mutex_unlock(&cam.mu);
    umockdev_ioctl_client_complete(client, ret, err);
    return TRUE;
}

/* ---- the packet stream: NFRAMES frames of random readings, frame `damaged` loses a packet ---- */

static void make_stream(int damaged)
{
    free(cam.pkts);
    free(cam.lens);
    for (int k = 0; k < NFRAMES; k++) free(raw_frames[k]);
    cam.pos = cam.limit = 0;
    uint32_t rng = 99;
    uint8_t *packed = malloc(KINECT_DEPTH_FRAME_BYTES);
    cam.pkts = malloc((size_t)NFRAMES * KINECT_DEPTH_PKTS * KINECT_DEPTH_PKT_SIZE);
    cam.lens = malloc((size_t)NFRAMES * KINECT_DEPTH_PKTS * sizeof *cam.lens);
    cam.npkts = 0;
    uint8_t seq = 17;
    for (int k = 0; k < NFRAMES; k++) {
        raw_frames[k] = malloc(NPIX * sizeof(uint16_t));
        for (int i = 0; i < NPIX; i++) {
            rng = rng * 1103515245u + 12345u;
            uint32_t r = (rng >> 8) % 1200;
            raw_frames[k][i] = (uint16_t)(r >= 1100 ? KINECT_DEPTH_NONE : r);
        }
        kinect_pack11(raw_frames[k], packed, NPIX);
        for (size_t i = 0; i < KINECT_DEPTH_PKTS; i++) {
            uint8_t kind = i == 0 ? KINECT_KIND_START : (i + 1 == KINECT_DEPTH_PKTS ? KINECT_KIND_END : KINECT_KIND_MIDDLE);
            uint8_t *pk = cam.pkts + cam.npkts * KINECT_DEPTH_PKT_SIZE;
            kinect_write_header(pk, KINECT_STREAM_DEPTH | kind, seq++, 5000u * (uint32_t)k);
            size_t off = i * KINECT_DEPTH_PKT_DATA, n = KINECT_DEPTH_FRAME_BYTES - off;
            if (n > KINECT_DEPTH_PKT_DATA) n = KINECT_DEPTH_PKT_DATA;
            memcpy(pk + KINECT_PKT_HEADER, packed + off, n);
            cam.lens[cam.npkts] = KINECT_PKT_HEADER + n;
            if (k == damaged && i == 120) cam.lens[cam.npkts] = 0; /* lost: an empty iso packet */
            cam.npkts++;
        }
    }
    free(packed);
}

static int which_frame(const frame *f)
{
    const uint16_t *mm = (const uint16_t *)f->data;
    for (int k = 0; k < NFRAMES; k++) {
        int same = 1;
        for (int i = 0; i < NPIX && same; i++) same = mm[i] == kinect_raw_to_mm(raw_frames[k][i]);
        if (same) return k;
    }
    return -1;
}

static int setup(void **state)
{
    (void)state;
    memset(&cam, 0, sizeof cam);
    pthread_mutex_init(&cam.mu, NULL);
    testbed = umockdev_testbed_new();
    handler = umockdev_ioctl_base_new();
    g_signal_connect(handler, "handle-ioctl", G_CALLBACK(on_ioctl), NULL);
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    g_clear_object(&handler);
    g_clear_object(&testbed);
    free(cam.pkts);
    free(cam.lens);
    for (int k = 0; k < NFRAMES; k++) free(raw_frames[k]);
    return 0;
}

static void plug(void)
{
    assert_true(umockdev_testbed_attach_ioctl(testbed, DEVNODE, handler, NULL));
    assert_non_null(umockdev_testbed_add_from_string(testbed, camera_desc, NULL));
}

static source *open_usb(const char *arg, int expect_ok)
{
    source *s = calloc(1, sizeof *s);
    s->ops = &SOURCE_USB;
    int r = s->ops->open(s, arg);
    if (expect_ok && r) fail_msg("open %s: %s", arg, s->err);
    if (!expect_ok) assert_int_equal(r, SOURCE_ERR);
    return s;
}

static void close_usb(source *s)
{
    s->ops->close(s);
    assert_null(s->apidata);
    free(s);
}

/* Runs first: the testbed is still empty. */
static void no_camera_is_a_clear_error(void **state)
{
    (void)state;
    source *s = open_usb("kinect", 0);
    assert_string_equal(s->err, "no Kinect camera (USB 045e:02ae) found among 0 USB devices");
    close_usb(s);
    s = open_usb("webcam", 0);
    assert_string_equal(s->err, "unknown device 'webcam'; supported: usb:kinect[:SERIAL] (Kinect v1, 045e:02ae)");
    close_usb(s);
    char *buf;
    size_t len;
    FILE *out = open_memstream(&buf, &len);
    assert_int_equal(SOURCE_USB.list(out), 0);
    fclose(out);
    assert_string_equal(buf, "  (no Kinect camera 045e:02ae)\n");
    free(buf);
}

static void camera_found_by_serial(void **state)
{
    (void)state;
    plug();
    char *buf;
    size_t len;
    FILE *out = open_memstream(&buf, &len);
    assert_int_equal(SOURCE_USB.list(out), 1);
    fclose(out);
    assert_string_equal(buf, "  usb:kinect:" SERIAL "  Kinect v1 camera, bus 1 device 5\n");
    free(buf);
    source *s = open_usb("kinect:NOTTHISONE", 0);
    assert_string_equal(s->err, "no Kinect camera with serial NOTTHISONE; cameras seen: " SERIAL);
    close_usb(s);
    s = open_usb("kinect:" SERIAL ",fx=575,bogus=1", 0);
    assert_string_equal(s->err, "unknown option 'bogus' (known: fx, fy, cx, cy, backoff_ms)");
    close_usb(s);
    s = open_usb("kinect,fx=-2", 0);
    assert_string_equal(s->err, "option fx=-2: expected a number in [0.001, 1e+06]");
    close_usb(s);
    s = open_usb("kinect:" SERIAL, 1);
    close_usb(s);
}

static void depth_frames_over_isochronous_transfers(void **state)
{
    (void)state;
    make_stream(2);
    source *s = open_usb("kinect:" SERIAL ",fx=575", 1);
    assert_int_equal(s->ops->start(s), 0);
    int got[NFRAMES], n = 0;
    uint64_t last_seq = 0;
    for (int tries = 0; tries < 100 && n < NFRAMES - 1; tries++) {
        pthread_mutex_lock(&cam.mu);
        if (cam.pos == cam.limit) cam.limit = cam.limit + KINECT_DEPTH_PKTS > cam.npkts ? cam.npkts : cam.limit + KINECT_DEPTH_PKTS;
        pthread_mutex_unlock(&cam.mu);
        frame f;
        int r = s->ops->next(s, &f, 200);
        assert_true(r == 0 || r == 1);
        if (!r) continue;
        assert_int_equal(f.format, FRAME_Z16);
        assert_int_equal(f.width, 640);
        assert_int_equal(f.height, 480);
        assert_int_equal(f.stride, 1280);
        assert_true(f.K.fx == 575 && f.K.cx == 319.5);
        if (n) assert_true(f.sequence > last_seq);
        last_seq = f.sequence;
        got[n++] = which_frame(&f);
    }
    /* every frame but the damaged one, each exactly (raw readings converted to mm) */
    assert_int_equal(n, NFRAMES - 1);
    const int want[] = {0, 1, 3, 4};
    for (int i = 0; i < n; i++) assert_int_equal(got[i], want[i]);
    assert_int_equal(s->c.malformed, 1);
    /* the camera was configured: reset, 11-bit, 640x480, 30 Hz, start */
    pthread_mutex_lock(&cam.mu);
    const uint16_t order[5][2] = {{0x06, 0}, {0x12, 3}, {0x13, 1}, {0x14, 30}, {0x06, 2}};
    assert_true(cam.nlog >= 5);
    assert_memory_equal(cam.log, order, sizeof order);
    pthread_mutex_unlock(&cam.mu);
    s->ops->stop(s);
    pthread_mutex_lock(&cam.mu);
    assert_int_equal(cam.regs[0x06], 0); /* stopped */
    assert_int_equal(cam.niso, 0);        /* every transfer cancelled and reaped */
    pthread_mutex_unlock(&cam.mu);
    close_usb(s);
}

/* Take frames until `want` have come or `tries` timeouts of 100 ms; pace the camera. */
static int take(source *s, int want, int tries, int *got)
{
    int n = 0;
    while (n < want && tries > 0) {
        pthread_mutex_lock(&cam.mu);
        if (cam.pos == cam.limit)
            cam.limit = cam.limit + KINECT_DEPTH_PKTS > cam.npkts ? cam.npkts : cam.limit + KINECT_DEPTH_PKTS;
        pthread_mutex_unlock(&cam.mu);
        frame f;
        int r = s->ops->next(s, &f, 100);
        assert_true(r == 0 || r == 1);
        if (r) got[n++] = which_frame(&f);
        else tries--;
    }
    return n;
}

static void detach_then_reattach_reopens(void **state)
{
    (void)state;
    make_stream(-1);
    source *s = open_usb("kinect,backoff_ms=20", 1);
    assert_int_equal(s->ops->start(s), 0);
    int got[NFRAMES];
    assert_int_equal(take(s, 1, 20, got), 1);
    assert_int_equal(got[0], 0);
    /* unplug, as the kernel does it: URBs in flight complete with -ESHUTDOWN and can still be
     * reaped; every other call answers ENODEV */
    pthread_mutex_lock(&cam.mu);
    cam.gone = 1;
    for (int i = 0; i < cam.niso; i++) {
        cam.iso[i]->status = -ESHUTDOWN;
        cam.iso[i]->actual_length = 0;
        cam.done[cam.ndone++] = cam.iso[i];
    }
    cam.niso = 0;
    pthread_mutex_unlock(&cam.mu);
    umockdev_testbed_uevent(testbed, SYSPATH, "remove");
    umockdev_testbed_remove_device(testbed, SYSPATH);
    /* at most the one frame finished before the unplug may still come out, whole */
    int n0 = take(s, 2, 5, got);
    assert_true(n0 <= 1);
    for (int i = 0; i < n0; i++) assert_true(got[i] >= 0);
    assert_int_equal(s->c.reopens, 0);
    /* plug it back in: the stream resumes where the camera is */
    pthread_mutex_lock(&cam.mu);
    cam.gone = 0;
    cam.regs[0x06] = 0;
    pthread_mutex_unlock(&cam.mu);
    umockdev_testbed_detach_ioctl(testbed, DEVNODE, NULL);
    plug();
    int n = take(s, 2, 50, got);
    assert_true(n >= 1);
    for (int i = 0; i < n; i++) assert_true(got[i] > 0); /* whole frames from after the replug */
    assert_int_equal(s->c.reopens, 1);
    close_usb(s);
}

int main(int argc, char **argv)
{
    (void)argc;
    const char *pre = getenv("LD_PRELOAD");
    if (!pre || !strstr(pre, "umockdev-preload")) {
        if (getenv("FCCMESH_UMOCKDEV_WRAPPED")) {
            fprintf(stderr, "umockdev-wrapper did not preload libumockdev-preload\n");
            return 1;
        }
        setenv("FCCMESH_UMOCKDEV_WRAPPED", "1", 1);
        /* preload umockdev; ASan must tolerate not being first in the library list */
        const char *a = getenv("ASAN_OPTIONS");
        char opts[512];
        snprintf(opts, sizeof opts, "%s%sverify_asan_link_order=0", a ? a : "", a && *a ? ":" : "");
        setenv("ASAN_OPTIONS", opts, 1);
        execlp("umockdev-wrapper", "umockdev-wrapper", argv[0], (char *)NULL);
        fprintf(stderr, "cannot run umockdev-wrapper: %s (Debian package umockdev)\n", strerror(errno));
        return 1;
    }
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(no_camera_is_a_clear_error),
        cmocka_unit_test(camera_found_by_serial),
        cmocka_unit_test(depth_frames_over_isochronous_transfers),
        cmocka_unit_test(detach_then_reattach_reopens),
    };
    return cmocka_run_group_tests_name("kinect_usb", tests, setup, teardown);
}
