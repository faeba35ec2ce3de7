/* The libcamera backend: `libcamera:ID[,format=GREY|Y16|Z16][,width=W,height=H][,fx=,fy=,cx=,cy=]
 * [,threshold=T]`. The camera work is in libcamera_glue.cpp (C++, optional at build time);
 * this file is the source_ops table: options, frame metadata, malformed-frame accounting.
 * Without libcamera at build time the backend registers and open() says so. */
#include <poll.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "drivers/libcamera_source.h"
#include "base/clock.h"
#include "drivers/source_args.h"

#ifndef FCCMESH_HAVE_LIBCAMERA

static int lc_open(source *s, const char *arg)
{
    (void)arg;
    return source_not_built(s, "libcamera-dev present and FCCMESH_WITH_LIBCAMERA=AUTO or ON");
}
static int lc_list(FILE *out) { return source_not_built_list(out, "libcamera"); }

const source_ops SOURCE_LIBCAMERA = {
    .scheme = "libcamera",
    .summary = "libcamera mono camera (not built in)",
    .open = lc_open,
    .list = lc_list,
};

#else

#include "drivers/libcamera_glue.h"

typedef struct lc_state {
    lcg *g;
    frame_format fmt;
    double fx, fy, cx, cy;
    int threshold;
    uint64_t delivered;
} lc_state;

#define LC_KNOWN "format, width, height, fx, fy, cx, cy, threshold"

static int lc_open(source *s, const char *arg)
{
    source_args a;
    char *e = s->err;
    size_t el = sizeof s->err;
    if (source_args_parse(&a, arg ? arg : "", e, el) < 0) return SOURCE_ERR;
    if (!a.positional[0]) {
        snprintf(e, el, "expected libcamera:ID[,key=value...], got '%.100s' (--list-sources shows the ids)",
                 arg ? arg : "");
        return SOURCE_ERR;
    }
    lc_state st = {.fmt = FRAME_GREY, .threshold = -1};
    const char *fmt = source_args_str(&a, "format", "GREY");
    uint64_t w, h, thr;
    if (source_args_u64(&a, "width", 0, 1, 16384, &w, e, el) || source_args_u64(&a, "height", 0, 1, 16384, &h, e, el) ||
        source_args_u64(&a, "threshold", 65536, 0, 65535, &thr, e, el) ||
        source_args_double(&a, "fx", 0, 1e-3, 1e6, &st.fx, e, el) ||
        source_args_double(&a, "fy", 0, 1e-3, 1e6, &st.fy, e, el) ||
        source_args_double(&a, "cx", 0, 1e-3, 1e6, &st.cx, e, el) ||
        source_args_double(&a, "cy", 0, 1e-3, 1e6, &st.cy, e, el) || source_args_check_unused(&a, LC_KNOWN, e, el))
        return SOURCE_ERR;
    if (!strcmp(fmt, "GREY")) st.fmt = FRAME_GREY;
    else if (!strcmp(fmt, "Y16")) st.fmt = FRAME_Y16;
    else if (!strcmp(fmt, "Z16")) st.fmt = FRAME_Z16;
    else {
        snprintf(e, el, "format=%s not supported; supported: GREY, Y16, Z16", fmt);
        return SOURCE_ERR;
    }
    if (thr <= 65535) st.threshold = (int)thr;
    const char *id = a.positional;
    lc_state *ps = malloc(sizeof *ps);
    if (!ps) {
        snprintf(s->err, sizeof s->err, "out of memory");
        return SOURCE_ERR;
    }
    *ps = st;
    ps->g = lcg_open(id, st.fmt, (uint32_t)w, (uint32_t)h, e, el);
    if (!ps->g) {
        free(ps);
        return SOURCE_ERR;
    }
    s->apidata = ps;
    return 0;
}

static int lc_start(source *s)
{
    lc_state *st = s->apidata;
    return lcg_start(st->g, s->err, sizeof s->err) ? SOURCE_ERR : 0;
}

static int lc_next(source *s, frame *out, int timeout_ms)
{
    lc_state *st = s->apidata;
    uint64_t deadline = timeout_ms < 0 ? UINT64_MAX : fcc_now_ns() + (uint64_t)timeout_ms * 1000000u;
    for (;;) {
        lcg_frame f;
        if (lcg_next(st->g, &f)) {
            int bpp = frame_format_bpp(st->fmt);
            if (!f.ok || f.stride < f.width * (uint32_t)bpp || f.bytesused < (size_t)f.stride * f.height) {
                s->c.malformed++;
                continue;
            }
            memset(out, 0, sizeof *out);
            out->format = st->fmt;
            out->width = f.width;
            out->height = f.height;
            out->stride = f.stride;
            out->timestamp_ns = f.timestamp_ns ? f.timestamp_ns : fcc_now_ns();
            out->sequence = f.sequence;
            out->K.fx = st->fx > 0 ? st->fx : 0.866 * f.width;
            out->K.fy = st->fy > 0 ? st->fy : out->K.fx;
            out->K.cx = st->cx > 0 ? st->cx : f.width / 2.0;
            out->K.cy = st->cy > 0 ? st->cy : f.height / 2.0;
            out->pose.R[0] = out->pose.R[4] = out->pose.R[8] = 1.0;
            if (st->fmt == FRAME_Z16) {
                out->layer = -1;
            } else {
                out->layer = (int32_t)st->delivered;
                out->threshold = st->threshold >= 0 ? (uint16_t)st->threshold : (st->fmt == FRAME_GREY ? 128 : 2048);
            }
            out->data = f.data;
            out->size = (size_t)f.stride * f.height;
            st->delivered++;
            return 1;
        }
        uint64_t now = fcc_now_ns();
        if (now >= deadline) {
            return 0;
        }
        int wait = deadline == UINT64_MAX ? -1 : (int)((deadline - now + 999999u) / 1000000u);
        struct pollfd p = {lcg_fd(st->g), POLLIN, 0};
        (void)poll(&p, 1, wait);
    }
}

static int lc_fd(source *s)
{
    lc_state *st = s->apidata;
    return lcg_fd(st->g);
}

static void lc_stop(source *s)
{
    lc_state *st = s->apidata;
    if (st) lcg_stop(st->g);
}

static void lc_close(source *s)
{
    lc_state *st = s->apidata;
    if (!st) return;
    lcg_close(st->g);
    free(st);
    s->apidata = NULL;
}

static int lc_list(FILE *out) { return lcg_list(out); }

const source_ops SOURCE_LIBCAMERA = {
    .scheme = "libcamera",
    .summary = "libcamera mono camera (GREY, or 16-bit mono as Y16 slices / Z16 depth)",
    .open = lc_open,
    .start = lc_start,
    .next = lc_next,
    .fd = lc_fd,
    .stop = lc_stop,
    .close = lc_close,
    .list = lc_list,
};

#endif
