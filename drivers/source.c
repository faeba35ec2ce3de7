/* The source registry and URI dispatch. Validation of every delivered frame happens here, so
 * no backend can hand a malformed frame downstream: it is counted, logged (rate-limited) and
 * dropped, and the stream goes on. */
#include "drivers/source.h"
#include <stdlib.h>
#include <string.h>
#include <time.h>

extern const source_ops SOURCE_SIM;
extern const source_ops SOURCE_REPLAY;
extern const source_ops SOURCE_V4L2;      /* drivers/v4l2.c */
extern const source_ops SOURCE_LIBCAMERA; /* drivers/libcamera_source.c (says "not built in" without libcamera) */
extern const source_ops SOURCE_USB;       /* drivers/kinect_usb.c (says "not built in" without libusb) */
/* Device backends (drivers/v4l2..., libcamera..., kinect.../usb...): declare `extern const source_ops
 * SOURCE_<NAME>;` above and add one line per backend to the table below (wrap a line in
 * #ifdef if the backend is optional at build time). Nothing else needs to change. */

static const source_ops *const BACKENDS[] = {
    &SOURCE_SIM,
    &SOURCE_REPLAY,
    /* add device backends here, one line each */
    &SOURCE_V4L2,
    &SOURCE_LIBCAMERA,
    &SOURCE_USB,
};

#define N_BACKENDS (sizeof BACKENDS / sizeof BACKENDS[0])

typedef struct source_impl {
    source pub;      /* first: a source* is a source_impl* */
    int started;
    uint64_t malformed_logged;
} source_impl;

static const source_ops *find_scheme(const char *uri, size_t len)
{
    for (size_t i = 0; i < N_BACKENDS; i++)
        if (strlen(BACKENDS[i]->scheme) == len && !memcmp(BACKENDS[i]->scheme, uri, len))
            return BACKENDS[i];
    return NULL;
}

static void known_schemes(char *buf, size_t n)
{
    buf[0] = 0;
    for (size_t i = 0; i < N_BACKENDS; i++) {
        size_t l = strlen(buf);
        snprintf(buf + l, n - l, "%s%s:", i ? ", " : "", BACKENDS[i]->scheme);
    }
}

source *source_open(const char *uri, char *err, size_t errlen)
{
    return source_open_hint(uri, -1, err, errlen);
}

source *source_open_hint(const char *uri, int lattice_hint, char *err, size_t errlen)
{
    char known[256];
    known_schemes(known, sizeof known);
    if (!uri || !*uri) {
        snprintf(err, errlen, "empty source URI (known kinds: %s)", known);
        return NULL;
    }
    const char *colon = strchr(uri, ':');
    if (!colon) {
        snprintf(err, errlen, "source '%s' has no scheme: expected KIND:ARGS (known kinds: %s)", uri, known);
        return NULL;
    }
    const source_ops *ops = find_scheme(uri, (size_t)(colon - uri));
    if (!ops) {
        snprintf(err, errlen, "unknown source kind '%.*s' (known kinds: %s)", (int)(colon - uri), uri, known);
        return NULL;
    }
    source_impl *si = calloc(1, sizeof *si);
    if (!si) {
        snprintf(err, errlen, "out of memory");
        return NULL;
    }
    si->pub.ops = ops;
    si->pub.lattice_hint = lattice_hint;
    si->pub.slice_lattice = -1;
    if (ops->open(&si->pub, colon + 1)) {
        snprintf(err, errlen, "%s: %s", ops->scheme, si->pub.err[0] ? si->pub.err : "open failed");
        if (si->pub.apidata && ops->close)
            ops->close(&si->pub);
        free(si);
        return NULL;
    }
    return &si->pub;
}

int source_start(source *s)
{
    source_impl *si = (source_impl *)s;
    if (si->started)
        return 0;
    int r = s->ops->start ? s->ops->start(s) : 0;
    if (!r)
        si->started = 1;
    return r;
}

static int64_t now_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000 + ts.tv_nsec / 1000000;
}

int source_next(source *s, frame *out, int timeout_ms)
{
    source_impl *si = (source_impl *)s;
    if (!si->started && source_start(s))
        return SOURCE_ERR;
    int64_t deadline = timeout_ms >= 0 ? now_ms() + timeout_ms : -1;
    for (;;) {
        int left = timeout_ms;
        if (deadline >= 0) {
            int64_t l = deadline - now_ms();
            left = l > 0 ? (int)l : 0;
        }
        int r = s->ops->next(s, out, left);
        if (r == 0) {
            s->c.timeouts++;
            return 0;
        }
        if (r != 1)
            return r;
        char why[160];
        if (frame_validate(out, why, sizeof why)) {
            s->c.malformed++;
            if (si->malformed_logged < 10 || s->c.malformed % 1000 == 0) {
                fprintf(stderr, "%s: dropped malformed frame %llu: %s\n", s->ops->scheme,
                        (unsigned long long)out->sequence, why);
                si->malformed_logged++;
            }
            continue;
        }
        s->c.frames++;
        return 1;
    }
}

int source_fd(source *s) { return s->ops->fd ? s->ops->fd(s) : -1; }

void source_close(source *s)
{
    if (!s)
        return;
    source_impl *si = (source_impl *)s;
    if (si->started && s->ops->stop)
        s->ops->stop(s);
    if (s->ops->close)
        s->ops->close(s);
    free(si);
}

void source_list_all(FILE *out)
{
    for (size_t i = 0; i < N_BACKENDS; i++) {
        fprintf(out, "%s: %s\n", BACKENDS[i]->scheme, BACKENDS[i]->summary);
        if (BACKENDS[i]->list)
            BACKENDS[i]->list(out);
    }
}
