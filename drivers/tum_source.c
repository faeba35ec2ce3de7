/* The `tum` backend: a folder in the TUM RGB-D benchmark layout.
 *   tum:DIR[,fx=,fy=,cx=,cy=][,rate=X]
 * DIR/depth.txt lists "timestamp depth/NAME.png" lines ('#' comments); each PNG is 16-bit grey,
 * 5000 units per metre, 0 = no data, read with libpng and delivered as F32 metres. The
 * intrinsics default to the benchmark's 525, 525, 319.5, 239.5. DIR/groundtruth.txt (TUM
 * trajectory), when present and no poses= is given, becomes the source's pose file
 * (interpolated at each frame's timestamp, frames outside it or in gaps dropped and counted,
 * source.c). A missing depth.txt is an error at open; a missing or corrupt PNG is counted in
 * c.malformed, logged with its name, and skipped. rate=1 (default) plays at the recorded pace,
 * 0 as fast as possible. */
#include <errno.h>
#include <png.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "drivers/source.h"
#include "base/clock.h"
#include "drivers/source_args.h"

#define TUM_KNOWN "fx, fy, cx, cy, rate"

typedef struct tum_entry {
    uint64_t t_ns;
    char *name;
} tum_entry;

typedef struct tum_state {
    char dir[512];
    tum_entry *e;
    size_t n, next;
    double fx, fy, cx, cy, rate;
    float *px;
    size_t px_cap;
    uint64_t t0_data, t0_mono;
    int started;
} tum_state;

static void tum_free(tum_state *st)
{
    for (size_t i = 0; i < st->n; i++)
        free(st->e[i].name);
    free(st->e);
    free(st->px);
    free(st);
}

static int tum_open(source *s, const char *arg)
{
    source_args a;
    if (source_args_parse(&a, arg, s->err, sizeof s->err))
        return -1;
    if (!a.positional[0]) {
        snprintf(s->err, sizeof s->err, "expected tum:DIR[,fx=,fy=,cx=,cy=][,rate=X]");
        return -1;
    }
    tum_state *st = calloc(1, sizeof *st);
    if (!st) {
        snprintf(s->err, sizeof s->err, "out of memory");
        return -1;
    }
    char *e = s->err;
    size_t el = sizeof s->err;
    if (source_args_double(&a, "fx", 525, 1e-3, 1e6, &st->fx, e, el) ||
        source_args_double(&a, "fy", 525, 1e-3, 1e6, &st->fy, e, el) ||
        source_args_double(&a, "cx", 319.5, -1e6, 1e6, &st->cx, e, el) ||
        source_args_double(&a, "cy", 239.5, -1e6, 1e6, &st->cy, e, el) ||
        source_args_double(&a, "rate", 1, 0, 1e6, &st->rate, e, el) || source_args_check_unused(&a, TUM_KNOWN, e, el)) {
        tum_free(st);
        return -1;
    }
    s->unpaced = st->rate == 0;
    snprintf(st->dir, sizeof st->dir, "%s", a.positional);
    char path[1100];
    snprintf(path, sizeof path, "%s/depth.txt", st->dir);
    FILE *f = fopen(path, "r");
    if (!f) {
        snprintf(s->err, sizeof s->err, "%.200s: %s", path, strerror(errno));
        tum_free(st);
        return -1;
    }
    char line[1024];
    unsigned long ln = 0;
    size_t cap = 0;
    int rc = 0;
    while (fgets(line, sizeof line, f)) {
        ln++;
        char *p = line;
        while (*p == ' ' || *p == '\t')
            p++;
        if (!*p || *p == '#' || *p == '\n' || *p == '\r')
            continue;
        char ts[64], name[512];
        /* the timestamp goes through the TUM pose parser's exact decimal reading */
        if (sscanf(p, "%63s %511s", ts, name) != 2) {
            snprintf(s->err, sizeof s->err, "%.180s:%lu: expected 'timestamp depth/NAME.png'", path, ln);
            rc = -1;
            break;
        }
        char fake[200], why[200];
        snprintf(fake, sizeof fake, "%s 0 0 0 0 0 0 1", ts);
        pose_sample ps;
        if (pose_tum_parse_line(fake, &ps, why, sizeof why) != 1) {
            snprintf(s->err, sizeof s->err, "%.150s:%lu: timestamp '%.40s' is not a number of seconds", path, ln, ts);
            rc = -1;
            break;
        }
        if (st->n == cap) {
            cap = cap ? cap * 2 : 256;
            tum_entry *ne = realloc(st->e, cap * sizeof *ne);
            if (!ne) {
                snprintf(s->err, sizeof s->err, "out of memory");
                rc = -1;
                break;
            }
            st->e = ne;
        }
        st->e[st->n].t_ns = ps.t_ns;
        st->e[st->n].name = strdup(name);
        if (!st->e[st->n].name) {
            snprintf(s->err, sizeof s->err, "out of memory");
            rc = -1;
            break;
        }
        st->n++;
    }
    fclose(f);
    if (rc) {
        tum_free(st);
        return -1;
    }
    snprintf(path, sizeof path, "%s/groundtruth.txt", st->dir);
    FILE *g = fopen(path, "r");
    if (g) {
        fclose(g);
        size_t l = strlen(path);
        if (l < sizeof s->default_poses)
            memcpy(s->default_poses, path, l + 1);
    }
    s->apidata = st;
    return 0;
}

typedef struct png_err {
    jmp_buf jb;
    char msg[160];
} png_err;

static void on_png_error(png_structp p, png_const_charp msg)
{
    png_err *pe = png_get_error_ptr(p);
    snprintf(pe->msg, sizeof pe->msg, "%s", msg);
    longjmp(pe->jb, 1);
}
static void on_png_warning(png_structp p, png_const_charp msg)
{
    (void)p;
    (void)msg;
}

/* Read a 16-bit grey PNG into st->px as metres; 0 or -1 with why. */
static int read_depth_png(tum_state *st, const char *path, uint32_t *w, uint32_t *h, char *why, size_t n)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        snprintf(why, n, "%s", strerror(errno));
        return -1;
    }
    png_err pe;
    pe.msg[0] = 0;
    png_structp p = png_create_read_struct(PNG_LIBPNG_VER_STRING, &pe, on_png_error, on_png_warning);
    png_infop info = p ? png_create_info_struct(p) : NULL;
    uint16_t *volatile row = NULL;
    if (!p || !info) {
        snprintf(why, n, "out of memory");
        png_destroy_read_struct(p ? &p : NULL, NULL, NULL);
        fclose(f);
        return -1;
    }
    if (setjmp(pe.jb)) {
        snprintf(why, n, "%s", pe.msg[0] ? pe.msg : "not a PNG");
        free(row);
        png_destroy_read_struct(&p, &info, NULL);
        fclose(f);
        return -1;
    }
    png_init_io(p, f);
    png_read_info(p, info);
    png_uint_32 W, H;
    int depth, color;
    png_get_IHDR(p, info, &W, &H, &depth, &color, NULL, NULL, NULL);
    if (depth != 16 || color != PNG_COLOR_TYPE_GRAY || W == 0 || H == 0 || W > 16384 || H > 16384) {
        snprintf(why, n, "%ux%u, %d-bit, colour type %d: expected 16-bit grey", (unsigned)W, (unsigned)H, depth, color);
        png_destroy_read_struct(&p, &info, NULL);
        fclose(f);
        return -1;
    }
    png_set_swap(p); /* PNG is big-endian; little-endian host order */
    if ((size_t)W * H > st->px_cap) {
        float *np = realloc(st->px, (size_t)W * H * sizeof *np);
        if (!np) {
            snprintf(why, n, "out of memory");
            png_destroy_read_struct(&p, &info, NULL);
            fclose(f);
            return -1;
        }
        st->px = np;
        st->px_cap = (size_t)W * H;
    }
    row = malloc(W * sizeof(uint16_t));
    if (!row)
        png_error(p, "out of memory");
    for (png_uint_32 y = 0; y < H; y++) {
        png_read_row(p, (png_bytep)row, NULL);
        for (png_uint_32 x = 0; x < W; x++)
            st->px[(size_t)y * W + x] = (float)((double)row[x] / 5000.0);
    }
    png_read_end(p, NULL);
    free(row);
    row = NULL;
    png_destroy_read_struct(&p, &info, NULL);
    fclose(f);
    *w = W;
    *h = H;
    return 0;
}

static int tum_next(source *s, frame *out, int timeout_ms)
{
    tum_state *st = s->apidata;
    for (;;) {
        if (st->next >= st->n)
            return SOURCE_EOF;
        const tum_entry *e = &st->e[st->next];
        if (st->rate > 0) {
            uint64_t now = fcc_now_ns();
            if (!st->started) {
                st->started = 1;
                st->t0_data = e->t_ns;
                st->t0_mono = now;
            }
            uint64_t due = st->t0_mono + (e->t_ns > st->t0_data ? (uint64_t)((double)(e->t_ns - st->t0_data) / st->rate) : 0);
            if (due > now) {
                uint64_t wait = due - now, lim = timeout_ms >= 0 ? (uint64_t)timeout_ms * 1000000u : wait;
                struct timespec ts = {(time_t)((wait < lim ? wait : lim) / 1000000000u),
                                      (long)((wait < lim ? wait : lim) % 1000000000u)};
                nanosleep(&ts, NULL);
                if (wait > lim)
                    return 0;
            }
        }
        st->next++;
        char path[1100], why[200];
        snprintf(path, sizeof path, "%s/%s", st->dir, e->name);
        uint32_t w, h;
        if (read_depth_png(st, path, &w, &h, why, sizeof why)) {
            s->c.malformed++;
            fprintf(stderr, "tum: skipped %s: %s\n", path, why);
            continue;
        }
        memset(out, 0, sizeof *out);
        out->format = FRAME_F32;
        out->width = w;
        out->height = h;
        out->stride = w * 4;
        out->timestamp_ns = e->t_ns;
        out->sequence = st->next - 1;
        out->K = (frame_intrinsics){st->fx, st->fy, st->cx, st->cy};
        pose_identity(&out->pose);
        out->layer = -1;
        out->data = (const uint8_t *)st->px;
        out->size = (size_t)w * h * 4;
        return 1;
    }
}

static void tum_close(source *s)
{
    if (s->apidata)
        tum_free(s->apidata);
    s->apidata = NULL;
}

const source_ops SOURCE_TUM = {
    .scheme = "tum",
    .summary = "TUM RGB-D benchmark folder: tum:DIR[,fx=,fy=,cx=,cy=][,rate=X] (depth.txt, depth/*.png at 5000/m, "
               "groundtruth.txt as the pose file)",
    .open = tum_open,
    .next = tum_next,
    .close = tum_close,
};
