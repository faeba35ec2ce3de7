/* v4l2 backend: capability check, format negotiation, mmap streaming, reopen on loss.
 * Every system call goes through st->sys (drivers/v4l2_sys.h). */
#include "drivers/v4l2.h"
#include "base/clock.h"
#include "base/err.h"
#include "drivers/source_args.h"
#include <errno.h>
#include <fcntl.h>
#include <glob.h>
#include <linux/videodev2.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>

#define V4L2_MAX_BUFS 32

typedef struct v4l2_buf { void *mem; size_t len; } v4l2_buf;

typedef struct v4l2_state {
    const v4l2_sys *sys;
    char path[200];
    int fd;                       /* -1 while closed or lost */
    /* options */
    uint32_t want_fourcc;         /* 0: first supported one offered */
    uint32_t want_w, want_h;      /* 0: keep the device's */
    unsigned want_bufs;
    double fx, fy, cx, cy;        /* 0: default from the size */
    int threshold;                /* -1: default for the format */
    int backoff0_ms, backoff_max_ms;
    /* negotiated */
    uint32_t fourcc;
    frame_format fmt;
    uint32_t w, h, stride, sizeimage;
    char card[33];
    v4l2_buf bufs[V4L2_MAX_BUFS];
    unsigned nbuf;
    int streaming;
    int held;                     /* buffer index lent to the caller, -1 if none */
    int started;                  /* start() called and stop() not yet */
    /* loss and reopen */
    int lost;
    int backoff_ms;
    unsigned failed_reopens;      /* since the loss, for rate-limited logging */
    uint64_t retry_at_ns;
    /* sequence numbers stay increasing across reopens */
    uint64_t seq_base, last_seq;
    int any_frame;
} v4l2_state;

static const uint32_t supported[] = {V4L2_PIX_FMT_Z16, V4L2_PIX_FMT_Y16, V4L2_PIX_FMT_GREY};
#define NSUPPORTED (sizeof supported / sizeof supported[0])

static void sleep_ns(uint64_t ns)
{
    struct timespec ts = {(time_t)(ns / 1000000000u), (long)(ns % 1000000000u)};
    while (nanosleep(&ts, &ts) < 0 && errno == EINTR) {
    }
}

static void fourcc_str(uint32_t f, char out[5])
{
    int n = 4;
    for (int i = 0; i < 4; i++) {
        char c = (char)((f >> (8 * i)) & 0xff);
        out[i] = (c >= 32 && c < 127) ? c : '?';
    }
    while (n > 1 && out[n - 1] == ' ') n--;
    out[n] = 0;
}

static frame_format fourcc_format(uint32_t f)
{
    switch (f) {
    case V4L2_PIX_FMT_Z16: return FRAME_Z16;
    case V4L2_PIX_FMT_Y16: return FRAME_Y16;
    case V4L2_PIX_FMT_GREY: return FRAME_GREY;
    }
    return (frame_format)0;
}

static int xioctl(v4l2_state *st, unsigned long req, void *arg)
{
    int r;
    do r = st->sys->ioctl(st->sys->ctx, st->fd, req, arg);
    while (r < 0 && errno == EINTR);
    return r;
}

static void supported_list(char *out, size_t n)
{
    out[0] = 0;
    for (size_t i = 0; i < NSUPPORTED; i++) {
        char f[5];
        fourcc_str(supported[i], f);
        size_t l = strlen(out);
        snprintf(out + l, n - l, "%s%s", i ? ", " : "", f);
    }
}

/* ---- options ---- */

#define V4L2_KNOWN "format, width, height, buffers, fx, fy, cx, cy, threshold, backoff_ms, backoff_max_ms"

static int parse_options(v4l2_state *st, const char *arg, char *err, size_t errlen)
{
    source_args a;
    if (source_args_parse(&a, arg, err, errlen) < 0) return -1;
    size_t plen = strlen(a.positional);
    if (plen == 0 || plen >= sizeof st->path) {
        fcc_err(err, errlen, "expected v4l2:/dev/videoN[,key=value...], got '%.100s'", arg);
        return -1;
    }
    memcpy(st->path, a.positional, plen + 1);
    const char *fmt = source_args_str(&a, "format", NULL);
    uint64_t w, h, bufs, thr, b0, bmax;
    if (source_args_u64(&a, "width", 0, 1, 16384, &w, err, errlen) ||
        source_args_u64(&a, "height", 0, 1, 16384, &h, err, errlen) ||
        source_args_u64(&a, "buffers", 4, 2, V4L2_MAX_BUFS, &bufs, err, errlen) ||
        source_args_u64(&a, "threshold", 65536, 0, 65535, &thr, err, errlen) ||
        source_args_u64(&a, "backoff_ms", 50, 1, 60000, &b0, err, errlen) ||
        source_args_u64(&a, "backoff_max_ms", 2000, 1, 600000, &bmax, err, errlen) ||
        source_args_double(&a, "fx", 0, 1e-3, 1e6, &st->fx, err, errlen) ||
        source_args_double(&a, "fy", 0, 1e-3, 1e6, &st->fy, err, errlen) ||
        source_args_double(&a, "cx", 0, 1e-3, 1e6, &st->cx, err, errlen) ||
        source_args_double(&a, "cy", 0, 1e-3, 1e6, &st->cy, err, errlen) ||
        source_args_check_unused(&a, V4L2_KNOWN, err, errlen))
        return -1;
    st->want_w = (uint32_t)w;
    st->want_h = (uint32_t)h;
    st->want_bufs = (unsigned)bufs;
    st->threshold = thr > 65535 ? -1 : (int)thr;
    st->backoff0_ms = (int)b0;
    st->backoff_max_ms = bmax < b0 ? (int)b0 : (int)bmax;
    if (fmt) {
        st->want_fourcc = 0;
        for (size_t i = 0; i < NSUPPORTED; i++) {
            char f[5];
            fourcc_str(supported[i], f);
            if (!strcmp(fmt, f)) st->want_fourcc = supported[i];
        }
        if (!st->want_fourcc) {
            char sup[64];
            supported_list(sup, sizeof sup);
            fcc_err(err, errlen, "format=%s not supported; supported: %s", fmt, sup);
            return -1;
        }
    }
    return 0;
}

/* ---- device: open, capabilities, format ---- */

static void dev_close(v4l2_state *st);

/* Pick the format: the requested one if offered, else the first supported one offered. */
static int negotiate(v4l2_state *st, char *err, size_t errlen)
{
    uint32_t offered[64];
    unsigned noff = 0;
    for (unsigned i = 0; i < 64; i++) {
        struct v4l2_fmtdesc d;
        memset(&d, 0, sizeof d);
        d.index = i;
        d.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        if (xioctl(st, VIDIOC_ENUM_FMT, &d) < 0) {
            if (errno == EINVAL) break;
            fcc_err(err, errlen, "%s: VIDIOC_ENUM_FMT: %s", st->path, strerror(errno));
            return -1;
        }
        offered[noff++] = d.pixelformat;
    }
    uint32_t pick = 0;
    for (size_t k = 0; k < NSUPPORTED && !pick; k++) {
        uint32_t f = st->want_fourcc ? st->want_fourcc : supported[k];
        for (unsigned i = 0; i < noff; i++)
            if (offered[i] == f) pick = f;
        if (st->want_fourcc) break;
    }
    if (!pick) {
        char offs[256] = "", sup[64], want[5];
        for (unsigned i = 0; i < noff; i++) {
            char f[5];
            fourcc_str(offered[i], f);
            size_t l = strlen(offs);
            snprintf(offs + l, sizeof offs - l, "%s%s", i ? ", " : "", f);
        }
        if (!noff) snprintf(offs, sizeof offs, "no formats");
        supported_list(sup, sizeof sup);
        if (st->want_fourcc) {
            fourcc_str(st->want_fourcc, want);
            fcc_err(err, errlen, "%s does not offer %s; it offers %s; supported: %s", st->path, want,
                   offs, sup);
        } else {
            fcc_err(err, errlen, "%s offers %s; supported: %s", st->path, offs, sup);
        }
        return -1;
    }
    struct v4l2_format f;
    memset(&f, 0, sizeof f);
    f.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(st, VIDIOC_G_FMT, &f) < 0) {
        fcc_err(err, errlen, "%s: VIDIOC_G_FMT: %s", st->path, strerror(errno));
        return -1;
    }
    f.fmt.pix.pixelformat = pick;
    if (st->want_w) f.fmt.pix.width = st->want_w;
    if (st->want_h) f.fmt.pix.height = st->want_h;
    f.fmt.pix.field = V4L2_FIELD_NONE;
    f.fmt.pix.bytesperline = 0;
    f.fmt.pix.sizeimage = 0;
    if (xioctl(st, VIDIOC_S_FMT, &f) < 0) {
        fcc_err(err, errlen, "%s: VIDIOC_S_FMT: %s", st->path, strerror(errno));
        return -1;
    }
    char got[5], asked[5];
    fourcc_str(f.fmt.pix.pixelformat, got);
    fourcc_str(pick, asked);
    if (f.fmt.pix.pixelformat != pick) {
        fcc_err(err, errlen, "%s: asked for %s, driver set %s", st->path, asked, got);
        return -1;
    }
    return 0;
}

/* Read the current format back (after S_FMT or a source change) into st. */
static int load_format(v4l2_state *st, char *err, size_t errlen)
{
    struct v4l2_format f;
    memset(&f, 0, sizeof f);
    f.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(st, VIDIOC_G_FMT, &f) < 0) {
        fcc_err(err, errlen, "%s: VIDIOC_G_FMT: %s", st->path, strerror(errno));
        return -1;
    }
    frame_format ff = fourcc_format(f.fmt.pix.pixelformat);
    char got[5], sup[64];
    fourcc_str(f.fmt.pix.pixelformat, got);
    if (!ff) {
        supported_list(sup, sizeof sup);
        fcc_err(err, errlen, "%s switched to %s; supported: %s", st->path, got, sup);
        return -1;
    }
    uint32_t bpp = (uint32_t)frame_format_bpp(ff);
    uint32_t w = f.fmt.pix.width, h = f.fmt.pix.height;
    uint32_t stride = f.fmt.pix.bytesperline ? f.fmt.pix.bytesperline : w * bpp;
    if (!w || !h || w > 16384 || h > 16384 || stride < w * bpp ||
        (f.fmt.pix.sizeimage && f.fmt.pix.sizeimage < (uint64_t)stride * h)) {
        fcc_err(err, errlen, "%s: inconsistent format %s %ux%u, %u bytes per line, %u bytes per image",
               st->path, got, w, h, f.fmt.pix.bytesperline, f.fmt.pix.sizeimage);
        return -1;
    }
    st->fourcc = f.fmt.pix.pixelformat;
    st->fmt = ff;
    st->w = w;
    st->h = h;
    st->stride = stride;
    st->sizeimage = stride * h;
    return 0;
}

static int dev_open(v4l2_state *st, char *err, size_t errlen)
{
    st->fd = st->sys->open(st->sys->ctx, st->path, O_RDWR | O_NONBLOCK | O_CLOEXEC);
    if (st->fd < 0) {
        fcc_err(err, errlen, "cannot open %s: %s", st->path, strerror(errno));
        return -1;
    }
    struct v4l2_capability cap;
    memset(&cap, 0, sizeof cap);
    if (xioctl(st, VIDIOC_QUERYCAP, &cap) < 0) {
        fcc_err(err, errlen, "%s is not a V4L2 device (VIDIOC_QUERYCAP: %s)", st->path, strerror(errno));
        goto fail;
    }
    memcpy(st->card, cap.card, sizeof st->card - 1);
    st->card[sizeof st->card - 1] = 0;
    uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
    if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) {
        fcc_err(err, errlen, "%s (%s) is not a single-planar video capture device", st->path, st->card);
        goto fail;
    }
    if (!(caps & V4L2_CAP_STREAMING)) {
        fcc_err(err, errlen, "%s (%s) does not support streaming I/O", st->path, st->card);
        goto fail;
    }
    if (negotiate(st, err, errlen) < 0 || load_format(st, err, errlen) < 0) goto fail;
    /* Source-change events tell us the format changed under us; not every driver has them. */
    struct v4l2_event_subscription sub;
    memset(&sub, 0, sizeof sub);
    sub.type = V4L2_EVENT_SOURCE_CHANGE;
    (void)xioctl(st, VIDIOC_SUBSCRIBE_EVENT, &sub);
    return 0;
fail:
    dev_close(st);
    return -1;
}

/* ---- streaming ---- */

static void stream_off(v4l2_state *st)
{
    if (st->fd >= 0 && st->streaming) {
        int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        (void)xioctl(st, VIDIOC_STREAMOFF, &type);
    }
    st->streaming = 0;
    st->held = -1;
    for (unsigned i = 0; i < st->nbuf; i++)
        if (st->bufs[i].mem) st->sys->munmap(st->sys->ctx, st->bufs[i].mem, st->bufs[i].len);
    if (st->fd >= 0 && st->nbuf) {
        struct v4l2_requestbuffers rb;
        memset(&rb, 0, sizeof rb);
        rb.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        rb.memory = V4L2_MEMORY_MMAP;
        (void)xioctl(st, VIDIOC_REQBUFS, &rb);
    }
    memset(st->bufs, 0, sizeof st->bufs);
    st->nbuf = 0;
}

static int stream_on(v4l2_state *st, char *err, size_t errlen)
{
    struct v4l2_requestbuffers rb;
    memset(&rb, 0, sizeof rb);
    rb.count = st->want_bufs;
    rb.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    rb.memory = V4L2_MEMORY_MMAP;
    if (xioctl(st, VIDIOC_REQBUFS, &rb) < 0) {
        fcc_err(err, errlen, "%s: VIDIOC_REQBUFS (mmap): %s", st->path, strerror(errno));
        return -1;
    }
    if (rb.count < 2 || rb.count > V4L2_MAX_BUFS) {
        fcc_err(err, errlen, "%s: driver gave %u buffers, need 2..%d", st->path, rb.count, V4L2_MAX_BUFS);
        st->nbuf = rb.count > V4L2_MAX_BUFS ? 0 : rb.count;
        goto fail;
    }
    st->nbuf = rb.count;
    for (unsigned i = 0; i < st->nbuf; i++) {
        struct v4l2_buffer b;
        memset(&b, 0, sizeof b);
        b.index = i;
        b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        b.memory = V4L2_MEMORY_MMAP;
        if (xioctl(st, VIDIOC_QUERYBUF, &b) < 0) {
            fcc_err(err, errlen, "%s: VIDIOC_QUERYBUF %u: %s", st->path, i, strerror(errno));
            goto fail;
        }
        if (b.length < st->sizeimage) {
            fcc_err(err, errlen, "%s: buffer %u holds %u bytes, a frame needs %u", st->path, i, b.length,
                   st->sizeimage);
            goto fail;
        }
        void *m = st->sys->mmap(st->sys->ctx, b.length, PROT_READ | PROT_WRITE, MAP_SHARED, st->fd,
                                (off_t)b.m.offset);
        if (m == MAP_FAILED) {
            fcc_err(err, errlen, "%s: mmap of buffer %u: %s", st->path, i, strerror(errno));
            goto fail;
        }
        st->bufs[i].mem = m;
        st->bufs[i].len = b.length;
    }
    for (unsigned i = 0; i < st->nbuf; i++) {
        struct v4l2_buffer b;
        memset(&b, 0, sizeof b);
        b.index = i;
        b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        b.memory = V4L2_MEMORY_MMAP;
        if (xioctl(st, VIDIOC_QBUF, &b) < 0) {
            fcc_err(err, errlen, "%s: VIDIOC_QBUF %u: %s", st->path, i, strerror(errno));
            goto fail;
        }
    }
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(st, VIDIOC_STREAMON, &type) < 0) {
        fcc_err(err, errlen, "%s: VIDIOC_STREAMON: %s", st->path, strerror(errno));
        goto fail;
    }
    st->streaming = 1;
    st->held = -1;
    return 0;
fail:
    stream_off(st);
    return -1;
}

static void dev_close(v4l2_state *st)
{
    stream_off(st);
    if (st->fd >= 0) st->sys->close(st->sys->ctx, st->fd);
    st->fd = -1;
}

/* ---- loss and reopen ---- */

static int is_loss(int e) { return e == ENODEV || e == EIO || e == ENXIO; }

static void lose(source *s, v4l2_state *st, const char *what, int e)
{
    fprintf(stderr, "v4l2: %s: device lost (%s: %s); closing, will reopen\n", st->path, what, strerror(e));
    dev_close(st);
    st->lost = 1;
    st->backoff_ms = st->backoff0_ms;
    st->retry_at_ns = fcc_now_ns() + (uint64_t)st->backoff_ms * 1000000u;
    (void)s;
}

static int try_reopen(source *s, v4l2_state *st)
{
    char why[256];
    if (dev_open(st, why, sizeof why) == 0 && stream_on(st, why, sizeof why) == 0) {
        st->lost = 0;
        st->failed_reopens = 0;
        s->c.reopens++;
        if (st->any_frame) st->seq_base = st->last_seq + 1;
        st->any_frame = 0;
        fprintf(stderr, "v4l2: %s: reopened (%u reopens so far)\n", st->path, (unsigned)s->c.reopens);
        return 0;
    }
    dev_close(st);
    st->failed_reopens++;
    if (st->failed_reopens <= 3 || st->backoff_ms < st->backoff_max_ms || st->failed_reopens % 30 == 0)
        fprintf(stderr, "v4l2: %s: reopen failed (%u tries), retrying in %d ms: %s\n", st->path, st->failed_reopens,
                st->backoff_ms, why);
    st->retry_at_ns = fcc_now_ns() + (uint64_t)st->backoff_ms * 1000000u;
    st->backoff_ms = st->backoff_ms * 2 > st->backoff_max_ms ? st->backoff_max_ms : st->backoff_ms * 2;
    return -1;
}

/* A source-change event: renegotiate and restart streaming at the new size. */
static int handle_events(source *s, v4l2_state *st)
{
    int change = 0;
    for (int n = 0; n < 64; n++) {
        struct v4l2_event ev;
        memset(&ev, 0, sizeof ev);
        if (xioctl(st, VIDIOC_DQEVENT, &ev) < 0) break;
        if (ev.type == V4L2_EVENT_SOURCE_CHANGE) change = 1;
    }
    if (!change) return 0;
    uint32_t ow = st->w, oh = st->h;
    char of[5];
    fourcc_str(st->fourcc, of);
    stream_off(st);
    if (load_format(st, s->err, sizeof s->err) < 0) {
        /* the device moved to a format we cannot use: ask for ours back */
        if (negotiate(st, s->err, sizeof s->err) < 0 || load_format(st, s->err, sizeof s->err) < 0) return -1;
    }
    char nf[5];
    fourcc_str(st->fourcc, nf);
    fprintf(stderr, "v4l2: %s: format changed from %s %ux%u to %s %ux%u; restarting the stream\n", st->path, of,
            ow, oh, nf, st->w, st->h);
    return stream_on(st, s->err, sizeof s->err);
}

static int requeue(v4l2_state *st, unsigned index)
{
    struct v4l2_buffer b;
    memset(&b, 0, sizeof b);
    b.index = index;
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    return xioctl(st, VIDIOC_QBUF, &b);
}

/* ---- source_ops ---- */

int v4l2_open_with(source *s, const char *arg, const v4l2_sys *sys)
{
    v4l2_state *st = calloc(1, sizeof *st);
    if (!st) {
        snprintf(s->err, sizeof s->err, "out of memory");
        return SOURCE_ERR;
    }
    st->sys = sys;
    st->fd = -1;
    st->held = -1;
    if (parse_options(st, arg ? arg : "", s->err, sizeof s->err) < 0 || dev_open(st, s->err, sizeof s->err) < 0) {
        free(st);
        return SOURCE_ERR;
    }
    s->apidata = st;
    return 0;
}

static int v4l2_open(source *s, const char *arg) { return v4l2_open_with(s, arg, &v4l2_sys_libc); }

static int v4l2_start(source *s)
{
    v4l2_state *st = s->apidata;
    if (st->started) return 0;
    if (!st->lost && stream_on(st, s->err, sizeof s->err) < 0) return SOURCE_ERR;
    st->started = 1;
    return 0;
}

static int v4l2_next(source *s, frame *out, int timeout_ms)
{
    v4l2_state *st = s->apidata;
    if (!st->started) {
        snprintf(s->err, sizeof s->err, "%s: next() before start()", st->path);
        return SOURCE_ERR;
    }
    uint64_t t0 = fcc_now_ns();
    uint64_t deadline = timeout_ms < 0 ? UINT64_MAX : t0 + (uint64_t)timeout_ms * 1000000u;
    if (st->held >= 0 && !st->lost) {
        unsigned idx = (unsigned)st->held;
        st->held = -1;
        if (requeue(st, idx) < 0) {
            if (!is_loss(errno)) {
                snprintf(s->err, sizeof s->err, "%s: VIDIOC_QBUF: %s", st->path, strerror(errno));
                return SOURCE_ERR;
            }
            lose(s, st, "VIDIOC_QBUF", errno);
        }
    }
    for (;;) {
        uint64_t now = fcc_now_ns();
        if (st->lost) {
            if (now >= st->retry_at_ns && try_reopen(s, st) == 0) continue;
            now = fcc_now_ns();
            if (now >= deadline) {
                return 0;
            }
            uint64_t until = st->retry_at_ns < deadline ? st->retry_at_ns : deadline;
            if (until > now) sleep_ns(until - now);
            continue;
        }
        int wait_ms;
        if (deadline == UINT64_MAX) wait_ms = -1;
        else if (now >= deadline) wait_ms = 0;
        else wait_ms = (int)((deadline - now + 999999u) / 1000000u);
        struct pollfd p = {st->fd, POLLIN | POLLPRI, 0};
        int r = st->sys->poll(st->sys->ctx, &p, 1, wait_ms);
        if (r < 0) {
            if (errno == EINTR) continue;
            snprintf(s->err, sizeof s->err, "%s: poll: %s", st->path, strerror(errno));
            return SOURCE_ERR;
        }
        if (r == 0) {
            return 0;
        }
        if (p.revents & POLLPRI) {
            if (handle_events(s, st) < 0) {
                if (!is_loss(errno)) return SOURCE_ERR;
                lose(s, st, "restarting after a format change", errno); /* gone mid-restart */
            }
            continue;
        }
        if ((p.revents & (POLLERR | POLLHUP | POLLNVAL)) && !(p.revents & POLLIN)) {
            lose(s, st, "poll", ENODEV);
            continue;
        }
        struct v4l2_buffer b;
        memset(&b, 0, sizeof b);
        b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        b.memory = V4L2_MEMORY_MMAP;
        if (xioctl(st, VIDIOC_DQBUF, &b) < 0) {
            int e = errno;
            if (e == EAGAIN) {
                if (fcc_now_ns() >= deadline) {
                    return 0;
                }
                continue;
            }
            if (is_loss(e)) {
                lose(s, st, "VIDIOC_DQBUF", e);
                continue;
            }
            snprintf(s->err, sizeof s->err, "%s: VIDIOC_DQBUF: %s", st->path, strerror(e));
            return SOURCE_ERR;
        }
        if (b.index >= st->nbuf) {
            snprintf(s->err, sizeof s->err, "%s: driver returned buffer %u of %u", st->path, b.index, st->nbuf);
            return SOURCE_ERR;
        }
        const char *bad = NULL;
        if (b.flags & V4L2_BUF_FLAG_ERROR) bad = "error flag";
        else if (b.bytesused < st->sizeimage) bad = "short";
        else if (b.bytesused > st->bufs[b.index].len) bad = "oversized";
        if (bad) {
            s->c.malformed++;
            if (s->c.malformed <= 10 || (s->c.malformed & (s->c.malformed - 1)) == 0)
                fprintf(stderr, "v4l2: %s: dropped %s buffer (%u bytes used, %u expected; %llu dropped)\n",
                        st->path, bad, b.bytesused, st->sizeimage, (unsigned long long)s->c.malformed);
            if (requeue(st, b.index) < 0) {
                if (!is_loss(errno)) {
                    snprintf(s->err, sizeof s->err, "%s: VIDIOC_QBUF: %s", st->path, strerror(errno));
                    return SOURCE_ERR;
                }
                lose(s, st, "VIDIOC_QBUF", errno);
            }
            continue;
        }
        memset(out, 0, sizeof *out);
        out->format = st->fmt;
        out->width = st->w;
        out->height = st->h;
        out->stride = st->stride;
        uint64_t ts = (uint64_t)b.timestamp.tv_sec * 1000000000u + (uint64_t)b.timestamp.tv_usec * 1000u;
        out->timestamp_ns = ts ? ts : fcc_now_ns();
        out->sequence = st->seq_base + b.sequence;
        st->last_seq = out->sequence;
        st->any_frame = 1;
        out->K.fx = st->fx > 0 ? st->fx : 0.866 * st->w; /* default: 60 degrees horizontal */
        out->K.fy = st->fy > 0 ? st->fy : out->K.fx;
        out->K.cx = st->cx > 0 ? st->cx : st->w / 2.0;
        out->K.cy = st->cy > 0 ? st->cy : st->h / 2.0;
        out->pose.R[0] = out->pose.R[4] = out->pose.R[8] = 1.0;
        if (st->fmt == FRAME_Z16) {
            out->layer = -1;
        } else {
            out->layer = (int32_t)out->sequence;
            out->threshold = st->threshold >= 0 ? (uint16_t)st->threshold : (st->fmt == FRAME_GREY ? 128 : 32768);
        }
        out->data = st->bufs[b.index].mem;
        out->size = st->sizeimage;
        st->held = (int)b.index;
        return 1;
    }
}

static int v4l2_fd(source *s)
{
    v4l2_state *st = s->apidata;
    return st->fd;
}

static void v4l2_stop(source *s)
{
    v4l2_state *st = s->apidata;
    if (!st) return;
    stream_off(st);
    st->started = 0;
}

static void v4l2_close(source *s)
{
    v4l2_state *st = s->apidata;
    if (!st) return;
    dev_close(st);
    free(st);
    s->apidata = NULL;
}

static int v4l2_list(FILE *out)
{
    glob_t g;
    int n = 0;
    if (glob("/dev/video*", 0, NULL, &g) == 0) {
        for (size_t i = 0; i < g.gl_pathc; i++) {
            source s;
            memset(&s, 0, sizeof s);
            s.ops = &SOURCE_V4L2;
            if (v4l2_open_with(&s, g.gl_pathv[i], &v4l2_sys_libc) == 0) {
                v4l2_state *st = s.apidata;
                char f[5];
                fourcc_str(st->fourcc, f);
                fprintf(out, "  v4l2:%s  %s  %s %ux%u\n", st->path, st->card, f, st->w, st->h);
                v4l2_close(&s);
            } else {
                fprintf(out, "  v4l2:%s  unusable: %s\n", g.gl_pathv[i], s.err);
            }
            n++;
        }
        globfree(&g);
    }
    if (!n) fprintf(out, "  (no /dev/video* nodes)\n");
    return n;
}

const source_ops SOURCE_V4L2 = {
    .scheme = "v4l2",
    .summary = "V4L2 capture device (Z16 depth, Y16/GREY slices), mmap streaming",
    .open = v4l2_open,
    .start = v4l2_start,
    .next = v4l2_next,
    .fd = v4l2_fd,
    .stop = v4l2_stop,
    .close = v4l2_close,
    .list = v4l2_list,
};
