/* usb backend: Kinect v1 depth over libusb isochronous transfers. See kinect_usb.h. */
#include "drivers/kinect_usb.h"
#include "base/clock.h"
#include "drivers/source_args.h"
#include <stdlib.h>
#include <string.h>

#define USB_KNOWN "fx, fy, cx, cy, backoff_ms"

/* arg: kinect[:SERIAL][,key=value...] -> serial ("" = any) and the options in *a. */
static int parse_target(const char *arg, source_args *a, char *serial, size_t n, char *err, size_t errlen)
{
    if (source_args_parse(a, arg ? arg : "", err, errlen) < 0) return -1;
    const char *p = a->positional;
    if (strncmp(p, "kinect", 6) || (p[6] && p[6] != ':')) {
        snprintf(err, errlen, "unknown device '%.60s'; supported: usb:kinect[:SERIAL] (Kinect v1, 045e:02ae)", p);
        return -1;
    }
    serial[0] = 0;
    if (p[6] == ':') {
        size_t l = strlen(p + 7);
        if (!l || l >= n) {
            snprintf(err, errlen, "bad serial in '%.100s'", p);
            return -1;
        }
        memcpy(serial, p + 7, l + 1);
    }
    return 0;
}

#ifndef FCCMESH_HAVE_LIBUSB

static int usb_open(source *s, const char *arg)
{
    char serial[64];
    source_args a;
    if (parse_target(arg, &a, serial, sizeof serial, s->err, sizeof s->err) < 0) return SOURCE_ERR;
    return source_not_built(s, "libusb-1.0 present, FCCMESH_WITH_LIBUSB=ON");
}
static int usb_list(FILE *out) { return source_not_built_list(out, "libusb-1.0"); }

const source_ops SOURCE_USB = {
    .scheme = "usb",
    .summary = "Kinect v1 depth over libusb (not built in)",
    .open = usb_open,
    .list = usb_list,
};

#else

#include <errno.h>
#include <dirent.h>
#include <libusb.h>
#include <math.h>
#include <poll.h>
#include <pthread.h>
#include <sys/eventfd.h>
#include <time.h>
#include <unistd.h>
#include "drivers/kinect_stream.h"

#define NXFERS 8
#define PKTS_PER_XFER 32
#define DEPTH_EP 0x82
#define CTRL_TIMEOUT_MS 500

typedef struct kinect_state {
    libusb_context *ctx;
    libusb_device_handle *h;
    libusb_device *dev;                /* referenced while open */
    char want_serial[64], serial[64];
    /* options */
    double fx, fy, cx, cy;
    int backoff0_ms;
    /* streaming */
    struct libusb_transfer *xfer[NXFERS];
    int started;
    uint16_t tag;
    uint16_t mm_of_raw[2048];
    kinect_reassembler rs;             /* used by the event thread only */
    uint16_t *raw;                     /* event thread: unpack scratch */
    uint16_t *work, *ready, *front;    /* 640x480 mm: thread fills work, swaps with ready */
    /* shared with the event thread, under mu */
    pthread_mutex_t mu;
    int nlive;                         /* transfers in flight */
    int stopping;
    int have_ready;
    uint64_t ready_ts;
    int lost;                          /* device gone: transfers failed or hotplug left */
    int arrived;                       /* hotplug: a camera arrived */
    uint64_t dropped;                  /* rs.dropped_frames, published */
    /* event thread */
    pthread_t thread;
    int thread_on;
    volatile int quit;
    int efd;
    libusb_hotplug_callback_handle hp;
    int hp_on;
    /* reopen */
    int down;                          /* closed after a loss, waiting to reopen */
    int backoff_ms;
    uint64_t retry_at_ns;
    uint64_t seq;
    uint64_t reported;                 /* of the current reassembler's drops, added to c.malformed */
} kinect_state;

static void wake(kinect_state *st)
{
    uint64_t one = 1;
    ssize_t r = write(st->efd, &one, sizeof one);
    (void)r;
}

/* The serial of a device from sysfs (no need to open it), or "" if unknown. (opendir, not
 * glob: glob's internal directory calls escape LD_PRELOAD test harnesses such as umockdev.) */
static void sysfs_serial(libusb_device *d, char *out, size_t n)
{
    out[0] = 0;
    DIR *dir = opendir("/sys/bus/usb/devices");
    if (!dir) return;
    struct dirent *e;
    while (!out[0] && (e = readdir(dir))) {
        if (e->d_name[0] == '.') continue;
        char p[600];
        unsigned bus = 0, dev = 0;
        FILE *f;
        snprintf(p, sizeof p, "/sys/bus/usb/devices/%s/busnum", e->d_name);
        if ((f = fopen(p, "r"))) { if (fscanf(f, "%u", &bus) != 1) bus = 0; fclose(f); }
        snprintf(p, sizeof p, "/sys/bus/usb/devices/%s/devnum", e->d_name);
        if ((f = fopen(p, "r"))) { if (fscanf(f, "%u", &dev) != 1) dev = 0; fclose(f); }
        if (bus != libusb_get_bus_number(d) || dev != libusb_get_device_address(d)) continue;
        snprintf(p, sizeof p, "/sys/bus/usb/devices/%s/serial", e->d_name);
        if ((f = fopen(p, "r"))) {
            if (fgets(out, (int)n, f)) out[strcspn(out, "\r\n")] = 0;
            else out[0] = 0;
            fclose(f);
        }
    }
    closedir(dir);
}

static int is_camera(libusb_device *d)
{
    struct libusb_device_descriptor desc;
    return libusb_get_device_descriptor(d, &desc) == 0 && desc.idVendor == KINECT_USB_VID &&
           desc.idProduct == KINECT_USB_PID_CAMERA;
}

/* Find the camera (matching st->want_serial if set) and open it. */
static int find_and_open(kinect_state *st, char *err, size_t errlen)
{
    libusb_device **list;
    ssize_t n = libusb_get_device_list(st->ctx, &list);
    if (n < 0) {
        snprintf(err, errlen, "cannot list USB devices: %s", libusb_strerror((int)n));
        return -1;
    }
    char seen[192] = "";
    int ncam = 0;
    libusb_device *pick = NULL;
    for (ssize_t i = 0; i < n; i++) {
        if (!is_camera(list[i])) continue;
        char ser[64];
        sysfs_serial(list[i], ser, sizeof ser);
        size_t l = strlen(seen);
        snprintf(seen + l, sizeof seen - l, "%s%s", ncam ? ", " : "", ser[0] ? ser : "(no serial)");
        ncam++;
        if (!pick && (!st->want_serial[0] || !strcmp(ser, st->want_serial))) {
            pick = list[i];
            snprintf(st->serial, sizeof st->serial, "%s", ser);
        }
    }
    if (!pick) {
        if (!ncam)
            snprintf(err, errlen, "no Kinect camera (USB %04x:%04x) found among %zd USB devices", KINECT_USB_VID,
                     KINECT_USB_PID_CAMERA, n);
        else
            snprintf(err, errlen, "no Kinect camera with serial %s; cameras seen: %s", st->want_serial, seen);
        libusb_free_device_list(list, 1);
        return -1;
    }
    int r = libusb_open(pick, &st->h);
    if (r) {
        snprintf(err, errlen, "cannot open the Kinect camera %s (bus %u device %u): %s", st->serial,
                 libusb_get_bus_number(pick), libusb_get_device_address(pick), libusb_strerror(r));
        st->h = NULL;
        libusb_free_device_list(list, 1);
        return -1;
    }
    pthread_mutex_lock(&st->mu); /* the hotplug callback compares against st->dev */
    st->dev = libusb_ref_device(pick);
    pthread_mutex_unlock(&st->mu);
    libusb_free_device_list(list, 1);
    (void)libusb_set_auto_detach_kernel_driver(st->h, 1); /* gspca_kinect may hold it */
    r = libusb_claim_interface(st->h, 0);
    if (r) {
        snprintf(err, errlen, "cannot claim interface 0 of the Kinect camera %s: %s", st->serial,
                 libusb_strerror(r));
        libusb_close(st->h);
        pthread_mutex_lock(&st->mu);
        libusb_unref_device(st->dev);
        st->dev = NULL;
        pthread_mutex_unlock(&st->mu);
        st->h = NULL;
        return -1;
    }
    return 0;
}

static void close_device(kinect_state *st)
{
    if (st->h) {
        libusb_release_interface(st->h, 0);
        libusb_close(st->h);
    }
    pthread_mutex_lock(&st->mu);
    if (st->dev) libusb_unref_device(st->dev);
    st->dev = NULL;
    pthread_mutex_unlock(&st->mu);
    st->h = NULL;
}

/* ---- camera commands: 'GM' header, len in 16-bit words, command, tag; reply 'RB' ---- */

static int send_cmd(kinect_state *st, uint16_t cmd, const uint16_t *args, int nargs, char *err, size_t errlen)
{
    uint8_t obuf[64], ibuf[512];
    int olen = 8 + 2 * nargs;
    obuf[0] = 'G';
    obuf[1] = 'M';
    obuf[2] = (uint8_t)nargs;
    obuf[3] = 0;
    obuf[4] = (uint8_t)cmd;
    obuf[5] = (uint8_t)(cmd >> 8);
    obuf[6] = (uint8_t)st->tag;
    obuf[7] = (uint8_t)(st->tag >> 8);
    for (int i = 0; i < nargs; i++) {
        obuf[8 + 2 * i] = (uint8_t)args[i];
        obuf[9 + 2 * i] = (uint8_t)(args[i] >> 8);
    }
    int r = libusb_control_transfer(st->h, 0x40, 0, 0, 0, obuf, (uint16_t)olen, CTRL_TIMEOUT_MS);
    if (r != olen) {
        snprintf(err, errlen, "camera command 0x%02x failed: %s", cmd, r < 0 ? libusb_strerror(r) : "short write");
        return -1;
    }
    for (int tries = 0; tries < 50; tries++) {
        r = libusb_control_transfer(st->h, 0xc0, 0, 0, 0, ibuf, sizeof ibuf, CTRL_TIMEOUT_MS);
        if (r < 0) {
            snprintf(err, errlen, "camera reply to 0x%02x failed: %s", cmd, libusb_strerror(r));
            return -1;
        }
        if (r == 0) {
            usleep(1000);
            continue;
        }
        uint16_t rcmd = (uint16_t)(ibuf[4] | ibuf[5] << 8), rtag = (uint16_t)(ibuf[6] | ibuf[7] << 8);
        if (r < 8 || ibuf[0] != 'R' || ibuf[1] != 'B' || rcmd != cmd || rtag != st->tag) {
            snprintf(err, errlen, "bad camera reply to command 0x%02x (%d bytes)", cmd, r);
            return -1;
        }
        st->tag++;
        return 0;
    }
    snprintf(err, errlen, "no camera reply to command 0x%02x", cmd);
    return -1;
}

static int write_reg(kinect_state *st, uint16_t reg, uint16_t val, char *err, size_t errlen)
{
    const uint16_t args[2] = {reg, val};
    return send_cmd(st, 0x03, args, 2, err, errlen);
}

/* ---- event thread and transfers ---- */

static void deliver(kinect_state *st)
{
    kinect_unpack11(st->rs.buf, st->raw, KINECT_DEPTH_W * KINECT_DEPTH_H);
    for (size_t i = 0; i < (size_t)KINECT_DEPTH_W * KINECT_DEPTH_H; i++) st->work[i] = st->mm_of_raw[st->raw[i]];
    pthread_mutex_lock(&st->mu);
    uint16_t *t = st->ready;
    st->ready = st->work;
    st->work = t;
    st->have_ready = 1;
    st->ready_ts = fcc_now_ns();
    pthread_mutex_unlock(&st->mu);
    wake(st);
}

static void LIBUSB_CALL iso_done(struct libusb_transfer *t)
{
    kinect_state *st = t->user_data;
    if (t->status == LIBUSB_TRANSFER_COMPLETED) {
        for (int i = 0; i < t->num_iso_packets; i++) {
            struct libusb_iso_packet_descriptor *d = &t->iso_packet_desc[i];
            if (d->status != LIBUSB_TRANSFER_COMPLETED) continue;
            if (kinect_reasm_push(&st->rs, libusb_get_iso_packet_buffer_simple(t, (unsigned)i), d->actual_length))
                deliver(st);
        }
    }
    pthread_mutex_lock(&st->mu);
    st->dropped = st->rs.dropped_frames;
    int again = !st->stopping && !st->lost && t->status != LIBUSB_TRANSFER_NO_DEVICE &&
                t->status != LIBUSB_TRANSFER_CANCELLED;
    if (t->status == LIBUSB_TRANSFER_NO_DEVICE) st->lost = 1;
    pthread_mutex_unlock(&st->mu);
    if (again) {
        int r = libusb_submit_transfer(t);
        if (r == 0) return;
        pthread_mutex_lock(&st->mu);
        if (r == LIBUSB_ERROR_NO_DEVICE) st->lost = 1;
        pthread_mutex_unlock(&st->mu);
    }
    pthread_mutex_lock(&st->mu);
    st->nlive--;
    pthread_mutex_unlock(&st->mu);
    wake(st);
}

static int LIBUSB_CALL hotplug_cb(libusb_context *ctx, libusb_device *d, libusb_hotplug_event ev, void *user)
{
    kinect_state *st = user;
    (void)ctx;
    pthread_mutex_lock(&st->mu);
    if (ev == LIBUSB_HOTPLUG_EVENT_DEVICE_LEFT && d == st->dev) st->lost = 1;
    if (ev == LIBUSB_HOTPLUG_EVENT_DEVICE_ARRIVED) st->arrived = 1;
    pthread_mutex_unlock(&st->mu);
    wake(st);
    return 0;
}

static void *event_thread(void *arg)
{
    kinect_state *st = arg;
    while (!st->quit) {
        struct timeval tv = {0, 100000};
        libusb_handle_events_timeout_completed(st->ctx, &tv, NULL);
    }
    return NULL;
}

static void stop_transfers(kinect_state *st)
{
    pthread_mutex_lock(&st->mu);
    st->stopping = 1;
    pthread_mutex_unlock(&st->mu);
    for (int i = 0; i < NXFERS; i++)
        if (st->xfer[i]) libusb_cancel_transfer(st->xfer[i]);
    int live = 1;
    for (int waited = 0; waited < 200 && live; waited++) { /* up to 2 s for the cancellations */
        pthread_mutex_lock(&st->mu);
        live = st->nlive;
        pthread_mutex_unlock(&st->mu);
        if (live) usleep(10000);
    }
    if (!live)
        for (int i = 0; i < NXFERS; i++) {
            libusb_free_transfer(st->xfer[i]);
            st->xfer[i] = NULL;
        }
    else /* a transfer never came back: leak it rather than free memory libusb may still use */
        fprintf(stderr, "usb: %d isochronous transfers did not come back after cancelling\n", live);
    st->stopping = 0;
}

static int start_stream(kinect_state *st, char *err, size_t errlen)
{
    pthread_mutex_lock(&st->mu);
    int live = st->nlive;
    pthread_mutex_unlock(&st->mu);
    if (live) { /* the event thread may still touch the reassembler */
        snprintf(err, errlen, "%d earlier transfers still pending", live);
        return -1;
    }
    kinect_reasm_free(&st->rs);
    if (kinect_reasm_init(&st->rs, KINECT_STREAM_DEPTH, KINECT_DEPTH_PKT_DATA, KINECT_DEPTH_FRAME_BYTES) < 0) {
        snprintf(err, errlen, "out of memory");
        return -1;
    }
    pthread_mutex_lock(&st->mu);
    st->lost = 0;
    st->dropped = 0;
    pthread_mutex_unlock(&st->mu);
    st->reported = 0;
    for (int i = 0; i < NXFERS; i++) {
        struct libusb_transfer *t = libusb_alloc_transfer(PKTS_PER_XFER);
        uint8_t *buf = malloc((size_t)PKTS_PER_XFER * KINECT_DEPTH_PKT_SIZE);
        if (!t || !buf) {
            free(buf);
            libusb_free_transfer(t);
            snprintf(err, errlen, "out of memory");
            goto fail;
        }
        libusb_fill_iso_transfer(t, st->h, DEPTH_EP, buf, PKTS_PER_XFER * KINECT_DEPTH_PKT_SIZE, PKTS_PER_XFER,
                                 iso_done, st, 0);
        libusb_set_iso_packet_lengths(t, KINECT_DEPTH_PKT_SIZE);
        t->flags = LIBUSB_TRANSFER_FREE_BUFFER;
        st->xfer[i] = t;
        int r = libusb_submit_transfer(t);
        if (r) {
            snprintf(err, errlen, "cannot start isochronous transfers on endpoint 0x%02x: %s", DEPTH_EP,
                     libusb_strerror(r));
            goto fail;
        }
        pthread_mutex_lock(&st->mu);
        st->nlive++;
        pthread_mutex_unlock(&st->mu);
    }
    /* depth: reset, 11-bit packed, 640x480, 30 Hz, start */
    if (write_reg(st, 0x06, 0x00, err, errlen) || write_reg(st, 0x12, 0x03, err, errlen) ||
        write_reg(st, 0x13, 0x01, err, errlen) || write_reg(st, 0x14, 0x1e, err, errlen) ||
        write_reg(st, 0x06, 0x02, err, errlen))
        goto fail;
    return 0;
fail:
    stop_transfers(st);
    return -1;
}

static void stop_stream(kinect_state *st)
{
    char err[128];
    if (st->h && !st->lost) (void)write_reg(st, 0x06, 0x00, err, sizeof err);
    stop_transfers(st);
}

/* ---- options and source_ops ---- */

static int parse_options(kinect_state *st, source_args *a, char *err, size_t errlen)
{
    double b0;
    if (source_args_double(a, "fx", 580.0, 1e-3, 1e6, &st->fx, err, errlen) ||
        source_args_double(a, "fy", 580.0, 1e-3, 1e6, &st->fy, err, errlen) ||
        source_args_double(a, "cx", 319.5, 1e-3, 1e6, &st->cx, err, errlen) ||
        source_args_double(a, "cy", 239.5, 1e-3, 1e6, &st->cy, err, errlen) ||
        source_args_double(a, "backoff_ms", 100, 1, 60000, &b0, err, errlen) ||
        source_args_check_unused(a, USB_KNOWN, err, errlen))
        return -1;
    st->backoff0_ms = (int)b0;
    return 0;
}

static void usb_close(source *s);

static int usb_open(source *s, const char *arg)
{
    kinect_state *st = calloc(1, sizeof *st);
    if (!st) {
        snprintf(s->err, sizeof s->err, "out of memory");
        return SOURCE_ERR;
    }
    /* default intrinsics (parse_options): a commonly published Kinect v1 depth calibration,
     * fx = fy = 580, cx = 319.5, cy = 239.5; override per unit */
    st->efd = -1;
    pthread_mutex_init(&st->mu, NULL);
    s->apidata = st;
    source_args a;
    if (parse_target(arg, &a, st->want_serial, sizeof st->want_serial, s->err, sizeof s->err) < 0 ||
        parse_options(st, &a, s->err, sizeof s->err) < 0)
        goto fail;
    int r = libusb_init(&st->ctx);
    if (r) {
        snprintf(s->err, sizeof s->err, "libusb_init failed: %s (is usbfs available?)", libusb_strerror(r));
        st->ctx = NULL;
        goto fail;
    }
    if (find_and_open(st, s->err, sizeof s->err) < 0) goto fail;
    size_t npx = (size_t)KINECT_DEPTH_W * KINECT_DEPTH_H;
    st->raw = malloc(npx * sizeof *st->raw);
    st->work = malloc(npx * sizeof *st->work);
    st->ready = malloc(npx * sizeof *st->ready);
    st->front = malloc(npx * sizeof *st->front);
    st->efd = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
    if (!st->raw || !st->work || !st->ready || !st->front || st->efd < 0) {
        snprintf(s->err, sizeof s->err, "out of memory or eventfd: %s", strerror(errno));
        goto fail;
    }
    for (int raw = 0; raw < 2048; raw++) st->mm_of_raw[raw] = kinect_raw_to_mm((uint16_t)raw);
    if (libusb_has_capability(LIBUSB_CAP_HAS_HOTPLUG) &&
        libusb_hotplug_register_callback(st->ctx, LIBUSB_HOTPLUG_EVENT_DEVICE_ARRIVED | LIBUSB_HOTPLUG_EVENT_DEVICE_LEFT,
                                         0, KINECT_USB_VID, KINECT_USB_PID_CAMERA, LIBUSB_HOTPLUG_MATCH_ANY,
                                         hotplug_cb, st, &st->hp) == LIBUSB_SUCCESS)
        st->hp_on = 1;
    if (pthread_create(&st->thread, NULL, event_thread, st)) {
        snprintf(s->err, sizeof s->err, "cannot start the event thread");
        goto fail;
    }
    st->thread_on = 1;
    return 0;
fail:
    usb_close(s);
    return SOURCE_ERR;
}

static int usb_start(source *s)
{
    kinect_state *st = s->apidata;
    if (st->started) return 0;
    if (!st->down && start_stream(st, s->err, sizeof s->err) < 0) return SOURCE_ERR;
    st->started = 1;
    return 0;
}

/* Add the reassembler's newly abandoned frames to c.malformed (the registry adds its own). */
static void report_dropped(source *s, kinect_state *st)
{
    pthread_mutex_lock(&st->mu);
    uint64_t d = st->dropped;
    pthread_mutex_unlock(&st->mu);
    if (d > st->reported) s->c.malformed += d - st->reported;
    st->reported = d;
}

static void go_down(source *s, kinect_state *st)
{
    fprintf(stderr, "usb: Kinect camera %s detached; closing, will reopen when it is back\n", st->serial);
    stop_transfers(st);
    report_dropped(s, st);
    close_device(st);
    st->down = 1;
    st->backoff_ms = st->backoff0_ms;
    st->retry_at_ns = fcc_now_ns() + (uint64_t)st->backoff_ms * 1000000u;
}

static int try_reopen(source *s, kinect_state *st)
{
    char why[256];
    if (find_and_open(st, why, sizeof why) == 0 && start_stream(st, why, sizeof why) == 0) {
        st->down = 0;
        s->c.reopens++;
        fprintf(stderr, "usb: Kinect camera %s reopened (%llu reopens)\n", st->serial,
                (unsigned long long)s->c.reopens);
        return 0;
    }
    close_device(st);
    st->retry_at_ns = fcc_now_ns() + (uint64_t)st->backoff_ms * 1000000u;
    if (st->backoff_ms < 2000) st->backoff_ms *= 2;
    return -1;
}

static int usb_next(source *s, frame *out, int timeout_ms)
{
    kinect_state *st = s->apidata;
    if (!st->started) {
        snprintf(s->err, sizeof s->err, "next() before start()");
        return SOURCE_ERR;
    }
    uint64_t deadline = timeout_ms < 0 ? UINT64_MAX : fcc_now_ns() + (uint64_t)timeout_ms * 1000000u;
    for (;;) {
        pthread_mutex_lock(&st->mu);
        int lost = st->lost, arrived = st->arrived, ready = st->have_ready;
        st->arrived = 0;
        uint64_t ts = st->ready_ts;
        if (ready) {
            uint16_t *t = st->front;
            st->front = st->ready;
            st->ready = t;
            st->have_ready = 0;
        }
        if (st->dropped > st->reported) { /* incomplete frames the event thread abandoned */
            s->c.malformed += st->dropped - st->reported;
            st->reported = st->dropped;
        }
        pthread_mutex_unlock(&st->mu);
        if (ready && !st->down) {
            memset(out, 0, sizeof *out);
            out->format = FRAME_Z16;
            out->width = KINECT_DEPTH_W;
            out->height = KINECT_DEPTH_H;
            out->stride = KINECT_DEPTH_W * 2;
            out->timestamp_ns = ts;
            out->sequence = st->seq++;
            out->K.fx = st->fx;
            out->K.fy = st->fy;
            out->K.cx = st->cx;
            out->K.cy = st->cy;
            out->pose.R[0] = out->pose.R[4] = out->pose.R[8] = 1.0;
            out->layer = -1;
            out->data = (const uint8_t *)st->front;
            out->size = (size_t)KINECT_DEPTH_W * KINECT_DEPTH_H * 2;
            return 1;
        }
        if (!st->down && lost) go_down(s, st);
        uint64_t now = fcc_now_ns();
        if (st->down && (arrived || now >= st->retry_at_ns) && try_reopen(s, st) == 0) continue;
        now = fcc_now_ns();
        if (now >= deadline) {
            return 0;
        }
        uint64_t until = deadline;
        if (st->down && st->retry_at_ns < until) until = st->retry_at_ns;
        int wait_ms = until == UINT64_MAX ? -1 : (int)((until - now + 999999u) / 1000000u);
        struct pollfd p = {st->efd, POLLIN, 0};
        if (poll(&p, 1, wait_ms) > 0) {
            uint64_t v;
            ssize_t r = read(st->efd, &v, sizeof v);
            (void)r;
        }
    }
}

static int usb_fd(source *s)
{
    kinect_state *st = s->apidata;
    return st->efd;
}

static void usb_stop(source *s)
{
    kinect_state *st = s->apidata;
    if (!st || !st->started) return;
    if (!st->down) stop_stream(st);
    st->started = 0;
}

static void usb_close(source *s)
{
    kinect_state *st = s->apidata;
    if (!st) return;
    if (st->started) usb_stop(s);
    if (st->thread_on) {
        st->quit = 1;
        if (st->hp_on) libusb_hotplug_deregister_callback(st->ctx, st->hp);
        st->hp_on = 0;
        libusb_interrupt_event_handler(st->ctx);
        pthread_join(st->thread, NULL);
    }
    if (st->hp_on) libusb_hotplug_deregister_callback(st->ctx, st->hp);
    close_device(st);
    if (st->ctx) libusb_exit(st->ctx);
    if (st->efd >= 0) close(st->efd);
    kinect_reasm_free(&st->rs);
    free(st->raw);
    free(st->work);
    free(st->ready);
    free(st->front);
    pthread_mutex_destroy(&st->mu);
    free(st);
    s->apidata = NULL;
}

static int usb_list(FILE *out)
{
    libusb_context *ctx;
    int r = libusb_init(&ctx);
    if (r) {
        fprintf(out, "  (libusb unavailable: %s)\n", libusb_strerror(r));
        return 0;
    }
    libusb_device **list;
    ssize_t n = libusb_get_device_list(ctx, &list);
    int found = 0;
    for (ssize_t i = 0; i < n; i++) {
        if (!is_camera(list[i])) continue;
        char ser[64];
        sysfs_serial(list[i], ser, sizeof ser);
        fprintf(out, "  usb:kinect%s%s  Kinect v1 camera, bus %u device %u\n", ser[0] ? ":" : "", ser,
                libusb_get_bus_number(list[i]), libusb_get_device_address(list[i]));
        found++;
    }
    if (n >= 0) libusb_free_device_list(list, 1);
    if (!found) fprintf(out, "  (no Kinect camera %04x:%04x)\n", KINECT_USB_VID, KINECT_USB_PID_CAMERA);
    libusb_exit(ctx);
    return found;
}

const source_ops SOURCE_USB = {
    .scheme = "usb",
    .summary = "Kinect v1 depth camera (045e:02ae) over libusb, 11-bit 640x480 at 30 Hz",
    .open = usb_open,
    .start = usb_start,
    .next = usb_next,
    .fd = usb_fd,
    .stop = usb_stop,
    .close = usb_close,
    .list = usb_list,
};

#endif
