/* The libcamera backend: `libcamera:ID[,format=GREY|Y16|Z16][,width=W,height=H][,fx=,fy=,cx=,cy=]
 * [,threshold=T]`. The camera work is in libcamera_glue.cpp (C++, optional at build time);
 * this file is the source_ops table: options, frame metadata, malformed-frame accounting.
 * Without libcamera at build time the backend registers and open() says so. */
#include <poll.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "drivers/libcamera_source.h"

#ifndef FCCMESH_HAVE_LIBCAMERA

static int lc_open(source *s, const char *arg)
{
    (void)arg;
    snprintf(s->err, sizeof s->err,
             "not built in (configure with libcamera-dev present and FCCMESH_WITH_LIBCAMERA=AUTO or ON)");
    return SOURCE_ERR;
}
static int lc_start(source *s) { (void)s; return SOURCE_ERR; }
static int lc_next(source *s, frame *out, int timeout_ms) { (void)s; (void)out; (void)timeout_ms; return SOURCE_ERR; }
static int lc_fd(source *s) { (void)s; return -1; }
static void lc_stop(source *s) { (void)s; }
static void lc_close(source *s) { (void)s; }
static int lc_list(FILE *out)
{
    fprintf(out, "  (not built in: no libcamera at build time)\n");
    return 0;
}
#define LC_SUMMARY "libcamera mono camera (not built in)"

#else

#include "drivers/libcamera_glue.h"

typedef struct lc_state {
    lcg *g;
    frame_format fmt;
    double fx, fy, cx, cy;
    int threshold;
    uint64_t delivered;
} lc_state;

static uint64_t now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000u + (uint64_t)ts.tv_nsec;
}

static int lc_open(source *s, const char *arg)
{
    char id[256];
    size_t l = strcspn(arg ? arg : "", ",");
    if (!arg || !l || l >= sizeof id) {
        snprintf(s->err, sizeof s->err, "expected libcamera:ID[,key=value...], got '%s'", arg ? arg : "");
        return SOURCE_ERR;
    }
    memcpy(id, arg, l);
    id[l] = 0;
    lc_state st = {.fmt = FRAME_GREY, .threshold = -1};
    unsigned long w = 0, h = 0;
    for (const char *p = arg[l] ? arg + l + 1 : NULL; p;) {
        const char *next = strchr(p, ',');
        char kv[64];
        size_t n = next ? (size_t)(next - p) : strlen(p);
        if (n >= sizeof kv) n = sizeof kv - 1;
        memcpy(kv, p, n);
        kv[n] = 0;
        p = next ? next + 1 : NULL;
        char *eq = strchr(kv, '='), *end = NULL;
        if (!eq) goto bad;
        *eq = 0;
        const char *k = kv, *v = eq + 1;
        if (!strcmp(k, "format")) {
            if (!strcmp(v, "GREY")) st.fmt = FRAME_GREY;
            else if (!strcmp(v, "Y16")) st.fmt = FRAME_Y16;
            else if (!strcmp(v, "Z16")) st.fmt = FRAME_Z16;
            else goto bad;
            continue;
        }
        double d = strtod(v, &end);
        if (end == v || *end || !(d > 0 && d < 1e6)) goto bad;
        if (!strcmp(k, "width")) w = (unsigned long)d;
        else if (!strcmp(k, "height")) h = (unsigned long)d;
        else if (!strcmp(k, "fx")) st.fx = d;
        else if (!strcmp(k, "fy")) st.fy = d;
        else if (!strcmp(k, "cx")) st.cx = d;
        else if (!strcmp(k, "cy")) st.cy = d;
        else if (!strcmp(k, "threshold") && d <= 65535) st.threshold = (int)d;
        else goto bad;
        continue;
    bad:
        snprintf(s->err, sizeof s->err,
                 "bad option '%s' (known: format=GREY|Y16|Z16, width, height, fx, fy, cx, cy, threshold)", kv);
        return SOURCE_ERR;
    }
    lc_state *ps = malloc(sizeof *ps);
    if (!ps) {
        snprintf(s->err, sizeof s->err, "out of memory");
        return SOURCE_ERR;
    }
    *ps = st;
    ps->g = lcg_open(id, st.fmt, (uint32_t)w, (uint32_t)h, s->err, sizeof s->err);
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
    uint64_t deadline = timeout_ms < 0 ? UINT64_MAX : now_ns() + (uint64_t)timeout_ms * 1000000u;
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
            out->timestamp_ns = f.timestamp_ns ? f.timestamp_ns : now_ns();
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
        uint64_t now = now_ns();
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
#define LC_SUMMARY "libcamera mono camera (GREY, or 16-bit mono as Y16 slices / Z16 depth)"

#endif

const source_ops SOURCE_LIBCAMERA = {
    .scheme = "libcamera",
    .summary = LC_SUMMARY,
    .open = lc_open,
    .start = lc_start,
    .next = lc_next,
    .fd = lc_fd,
    .stop = lc_stop,
    .close = lc_close,
    .list = lc_list,
};
