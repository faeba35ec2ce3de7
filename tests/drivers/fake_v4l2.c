#include "fake_v4l2.h"
#include <errno.h>
#include <linux/videodev2.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>

#define FV_FD 1000
#define FV_OFFSET_STEP 0x100000u

static uint32_t bpp_of(uint32_t fourcc)
{
    switch (fourcc) {
    case V4L2_PIX_FMT_GREY: return 1;
    default: return 2; /* Z16, Y16, YUYV */
    }
}

static uint32_t image_size(const fake_v4l2 *f) { return f->w * bpp_of(f->fourcc) * f->h; }

uint16_t fake_v4l2_pixel(uint32_t key, uint32_t x, uint32_t y)
{
    return (uint16_t)(key * 4099u + y * 131u + x * 7u + 1u);
}

uint64_t fake_v4l2_ts_us(uint32_t key) { return 1000000u + (uint64_t)key * 33333u; }

uint32_t fake_v4l2_key_of(const fake_v4l2 *f, const void *data)
{
    for (unsigned i = 0; i < f->nbuf; i++)
        if (f->bufs[i].mem == data) return f->bufs[i].key;
    return UINT32_MAX;
}

static void free_bufs(fake_v4l2 *f)
{
    for (unsigned i = 0; i < f->nbuf; i++) free(f->bufs[i].mem);
    memset(f->bufs, 0, sizeof f->bufs);
    f->nbuf = 0;
    f->fifo_n = 0;
}

static void fill(fake_v4l2 *f, unsigned i)
{
    uint32_t bpp = bpp_of(f->fourcc), key = f->key++;
    f->bufs[i].key = key;
    for (uint32_t y = 0; y < f->h; y++)
        for (uint32_t x = 0; x < f->w; x++) {
            uint16_t v = fake_v4l2_pixel(key, x, y);
            uint8_t *p = f->bufs[i].mem + (size_t)y * f->w * bpp + (size_t)x * bpp;
            if (bpp == 1) p[0] = (uint8_t)v;
            else memcpy(p, &v, 2);
        }
}

static int fv_open(void *ctx, const char *path, int flags)
{
    fake_v4l2 *f = ctx;
    (void)path;
    (void)flags;
    if (f->gone) {
        if (f->gone_opens_left) {
            f->gone_opens_left--;
            f->failed_opens++;
            errno = ENOENT;
            return -1;
        }
        f->gone = 0;
    }
    if (f->fd >= 0) {
        errno = EBUSY;
        return -1;
    }
    f->opens++;
    f->fd = FV_FD;
    return f->fd;
}

static int fv_close(void *ctx, int fd)
{
    fake_v4l2 *f = ctx;
    if (fd != f->fd || fd < 0) {
        errno = EBADF;
        return -1;
    }
    f->fd = -1;
    f->streaming = 0;
    free_bufs(f);
    f->closes++;
    return 0;
}

static int fv_dqbuf(fake_v4l2 *f, struct v4l2_buffer *b)
{
    if (!f->streaming) {
        errno = EINVAL;
        return -1;
    }
    if (f->pos >= f->nscript) {
        errno = EAGAIN;
        return -1;
    }
    const fv_step *st = &f->script[f->pos];
    switch (st->kind) {
    case FV_EAGAIN:
        f->pos++;
        errno = EAGAIN;
        return -1;
    case FV_ENODEV:
    case FV_UNPLUG: /* (normally poll sees it first) */
        f->pos++;
        f->gone = 1;
        f->gone_opens_left = st->a;
        errno = ENODEV;
        return -1;
    case FV_EIO:
        f->pos++;
        errno = EIO;
        return -1;
    case FV_FMT_CHANGE:
        f->pos++;
        f->w = st->a;
        f->h = st->b;
        if (st->c) f->fourcc = st->c;
        f->event_pending = 1;
        errno = EAGAIN;
        return -1;
    default:
        break;
    }
    if (!f->fifo_n) {
        errno = EAGAIN;
        return -1;
    }
    unsigned i = f->fifo[0];
    memmove(f->fifo, f->fifo + 1, (f->fifo_n - 1) * sizeof f->fifo[0]);
    f->fifo_n--;
    f->bufs[i].queued = 0;
    if (f->bufs[i].len < image_size(f)) { /* the format grew under a live stream */
        errno = EIO;
        return -1;
    }
    fill(f, i);
    f->pos++;
    memset(b, 0, sizeof *b);
    b->index = i;
    b->type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b->memory = V4L2_MEMORY_MMAP;
    b->length = (uint32_t)f->bufs[i].len;
    b->bytesused = image_size(f);
    b->flags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
    b->sequence = f->seq++;
    uint64_t us = fake_v4l2_ts_us(f->bufs[i].key);
    b->timestamp.tv_sec = (time_t)(us / 1000000u);
    b->timestamp.tv_usec = (suseconds_t)(us % 1000000u);
    if (st->kind == FV_SHORT) b->bytesused /= 2;
    if (st->kind == FV_OVERSIZE) b->bytesused = (uint32_t)f->bufs[i].len + 4096;
    if (st->kind == FV_ERRFLAG) b->flags |= V4L2_BUF_FLAG_ERROR;
    return 0;
}

static int fv_ioctl(void *ctx, int fd, unsigned long req, void *arg)
{
    fake_v4l2 *f = ctx;
    if (fd != f->fd || fd < 0) {
        errno = EBADF;
        return -1;
    }
    if (f->gone) {
        errno = ENODEV;
        return -1;
    }
    switch (req) {
    case VIDIOC_QUERYCAP: {
        struct v4l2_capability *c = arg;
        memset(c, 0, sizeof *c);
        strcpy((char *)c->driver, "fake");
        strcpy((char *)c->card, "fake depth camera");
        c->capabilities = f->caps | V4L2_CAP_DEVICE_CAPS;
        c->device_caps = f->caps;
        return 0;
    }
    case VIDIOC_ENUM_FMT: {
        struct v4l2_fmtdesc *d = arg;
        if (d->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || d->index >= (uint32_t)f->nformats) break;
        d->pixelformat = f->formats[d->index];
        return 0;
    }
    case VIDIOC_G_FMT:
    case VIDIOC_S_FMT: {
        struct v4l2_format *fm = arg;
        if (fm->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) break;
        if (req == VIDIOC_S_FMT) {
            if (f->nbuf) {
                errno = EBUSY;
                return -1;
            }
            for (int i = 0; i < f->nformats; i++)
                if (f->formats[i] == fm->fmt.pix.pixelformat) f->fourcc = fm->fmt.pix.pixelformat;
            if (fm->fmt.pix.width) f->w = fm->fmt.pix.width > 4096 ? 4096 : fm->fmt.pix.width;
            if (fm->fmt.pix.height) f->h = fm->fmt.pix.height > 4096 ? 4096 : fm->fmt.pix.height;
        }
        memset(&fm->fmt, 0, sizeof fm->fmt);
        fm->fmt.pix.pixelformat = f->fourcc;
        fm->fmt.pix.width = f->w;
        fm->fmt.pix.height = f->h;
        fm->fmt.pix.field = V4L2_FIELD_NONE;
        fm->fmt.pix.bytesperline = f->w * bpp_of(f->fourcc);
        fm->fmt.pix.sizeimage = image_size(f);
        return 0;
    }
    case VIDIOC_REQBUFS: {
        struct v4l2_requestbuffers *rb = arg;
        if (rb->memory != V4L2_MEMORY_MMAP || f->streaming) break;
        if (f->mapped) {
            errno = EBUSY;
            return -1;
        }
        free_bufs(f);
        unsigned n = rb->count < f->max_bufs ? rb->count : f->max_bufs;
        size_t len = ((size_t)image_size(f) + 4095) & ~(size_t)4095;
        for (unsigned i = 0; i < n; i++) {
            f->bufs[i].mem = calloc(1, len);
            f->bufs[i].len = len;
        }
        f->nbuf = n;
        rb->count = n;
        return 0;
    }
    case VIDIOC_QUERYBUF: {
        struct v4l2_buffer *b = arg;
        if (b->index >= f->nbuf) break;
        b->length = (uint32_t)f->bufs[b->index].len;
        b->m.offset = b->index * FV_OFFSET_STEP;
        return 0;
    }
    case VIDIOC_QBUF: {
        struct v4l2_buffer *b = arg;
        if (b->index >= f->nbuf || f->bufs[b->index].queued) break;
        f->bufs[b->index].queued = 1;
        f->fifo[f->fifo_n++] = b->index;
        return 0;
    }
    case VIDIOC_DQBUF:
        return fv_dqbuf(f, arg);
    case VIDIOC_STREAMON:
        if (!f->nbuf) break;
        f->streaming = 1;
        f->seq = 0;
        f->streamons++;
        return 0;
    case VIDIOC_STREAMOFF:
        f->streaming = 0;
        for (unsigned i = 0; i < f->nbuf; i++) f->bufs[i].queued = 0;
        f->fifo_n = 0;
        return 0;
    case VIDIOC_SUBSCRIBE_EVENT:
        return 0;
    case VIDIOC_DQEVENT: {
        struct v4l2_event *ev = arg;
        if (!f->event_pending) {
            errno = ENOENT;
            return -1;
        }
        f->event_pending = 0;
        memset(ev, 0, sizeof *ev);
        ev->type = V4L2_EVENT_SOURCE_CHANGE;
        return 0;
    }
    default:
        errno = ENOTTY;
        return -1;
    }
    errno = EINVAL;
    return -1;
}

static void *fv_mmap(void *ctx, size_t length, int prot, int flags, int fd, off_t offset)
{
    fake_v4l2 *f = ctx;
    (void)prot;
    (void)flags;
    unsigned i = (unsigned)(offset / FV_OFFSET_STEP);
    if (fd != f->fd || f->gone || offset % FV_OFFSET_STEP || i >= f->nbuf || length != f->bufs[i].len ||
        f->bufs[i].mapped) {
        errno = EINVAL;
        return MAP_FAILED;
    }
    f->bufs[i].mapped = 1;
    f->mapped++;
    return f->bufs[i].mem;
}

static int fv_munmap(void *ctx, void *addr, size_t length)
{
    fake_v4l2 *f = ctx;
    for (unsigned i = 0; i < f->nbuf; i++)
        if (f->bufs[i].mem == addr && f->bufs[i].mapped && f->bufs[i].len == length) {
            f->bufs[i].mapped = 0;
            f->mapped--;
            return 0;
        }
    errno = EINVAL;
    return -1;
}

static int fv_poll(void *ctx, struct pollfd *fds, nfds_t nfds, int timeout_ms)
{
    fake_v4l2 *f = ctx;
    (void)timeout_ms;
    int ready = 0;
    for (nfds_t k = 0; k < nfds; k++) {
        fds[k].revents = 0;
        if (fds[k].fd != f->fd || f->fd < 0) {
            fds[k].revents = POLLNVAL;
        } else if (f->gone) {
            fds[k].revents = POLLERR;
        } else if (f->streaming && f->pos < f->nscript && f->script[f->pos].kind == FV_UNPLUG) {
            f->gone = 1;
            f->gone_opens_left = f->script[f->pos].a;
            f->pos++;
            fds[k].revents = POLLERR | POLLHUP;
        } else {
            if (f->event_pending) fds[k].revents |= POLLPRI;
            if (f->streaming && f->pos < f->nscript) {
                fv_kind kind = f->script[f->pos].kind;
                int needs_buffer = kind == FV_FRAME || kind == FV_SHORT || kind == FV_OVERSIZE || kind == FV_ERRFLAG;
                if (!needs_buffer || f->fifo_n) fds[k].revents |= POLLIN;
            } else if (!f->streaming) {
                fds[k].revents |= POLLERR;
            }
        }
        fds[k].revents &= (short)(fds[k].events | POLLERR | POLLHUP | POLLNVAL);
        if (fds[k].revents) ready++;
    }
    return ready;
}

void fake_v4l2_init(fake_v4l2 *f, const uint32_t *formats, int nformats, uint32_t w, uint32_t h,
                    const fv_step *script, size_t nscript)
{
    memset(f, 0, sizeof *f);
    f->sys.open = fv_open;
    f->sys.close = fv_close;
    f->sys.ioctl = fv_ioctl;
    f->sys.mmap = fv_mmap;
    f->sys.munmap = fv_munmap;
    f->sys.poll = fv_poll;
    f->sys.ctx = f;
    f->caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
    f->nformats = nformats > 8 ? 8 : nformats;
    memcpy(f->formats, formats, (size_t)f->nformats * sizeof *formats);
    f->fourcc = formats[0];
    f->w = w;
    f->h = h;
    f->max_bufs = FV_MAX_BUFS;
    f->script = script;
    f->nscript = nscript;
    f->fd = -1;
}

void fake_v4l2_free(fake_v4l2 *f) { free_bufs(f); }
