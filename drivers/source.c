/* The source registry and URI dispatch. Validation of every delivered frame happens here, so
 * no backend can hand a malformed frame downstream: it is counted, logged (rate-limited) and
 * dropped, and the stream goes on. */
#include "drivers/source.h"
#include "base/clock.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "drivers/source_args.h"

extern const source_ops SOURCE_SIM;
extern const source_ops SOURCE_REPLAY;
extern const source_ops SOURCE_TUM;       /* drivers/tum_source.c */
extern const source_ops SOURCE_V4L2;      /* drivers/v4l2.c */
extern const source_ops SOURCE_LIBCAMERA; /* drivers/libcamera_source.c (source_not_built without libcamera) */
extern const source_ops SOURCE_USB;       /* drivers/kinect_usb.c (source_not_built without libusb) */
/* Device backends (drivers/v4l2..., libcamera..., kinect.../usb...): declare `extern const source_ops
 * SOURCE_<NAME>;` above and add one line per backend to the table below (wrap a line in
 * #ifdef if the backend is optional at build time). Nothing else needs to change. */

static const source_ops *const BACKENDS[] = {
    &SOURCE_SIM,
    &SOURCE_REPLAY,
    &SOURCE_TUM,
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
    /* the keys every source takes (SOURCE_COMMON_KEYS) */
    int has_mount;
    frame_pose mount;
    enum { POSES_OWN = 0, POSES_FILE = 1, POSES_STREAM = 2 } poses;
    pose_track track;            /* poses=FILE */
    pose_live live;              /* poses=stream */
    int live_init;
    uint64_t gap_ns;
    int turntable;
    double turn_rad_per_s, axis[3], axis_point[3];
    int have_t0;
    uint64_t t0;
    uint64_t nopose_logged;
    int has_edge_filter;         /* edge_filter= given: overrides the backend's default */
    double edge_filter;
} source_impl;

int source_edge_filter_parse(const char *v, double *out, char *err, size_t errlen)
{
    char *end;
    double m = strtod(v, &end);
    if (!strcmp(v, "off") || (*v && !*end && m == 0)) {
        *out = 0;
        return 0;
    }
    if (!strcmp(v, "on")) {
        *out = SOURCE_EDGE_SENSOR;
        return 0;
    }
    m = *v && !*end && isfinite(m) ? (double)llround(m * 1e6) / 1e6 : 0; /* recorded in micrometres */
    if (!(m > 0 && m <= 0.5)) {
        snprintf(err, errlen,
                 "option edge_filter=%s: expected 0 or off, on (the sensor model's jump), or a jump in metres in "
                 "(0, 0.5]",
                 v);
        return -1;
    }
    *out = m;
    return 0;
}

/* "X:Y:Z" -> v (three finite numbers). */
static int parse_vec3(const char *key, const char *v, double out[3], char *err, size_t errlen)
{
    char *end;
    const char *p = v;
    for (int i = 0; i < 3; i++) {
        out[i] = strtod(p, &end);
        if (end == p || !isfinite(out[i]) || (i < 2 && *end != ':') || (i == 2 && *end)) {
            snprintf(err, errlen, "option %s=%s: expected X:Y:Z (three numbers separated by ':')", key, v);
            return -1;
        }
        p = end + 1;
    }
    return 0;
}

/* Take the common keys out of arg (into si), leaving the backend's own in rest. */
static int common_keys(source_impl *si, const char *scheme, const char *arg, char *rest, size_t restlen, char *err,
                       size_t errlen)
{
    source_args *a = calloc(1, sizeof *a);
    if (!a) {
        snprintf(err, errlen, "out of memory");
        return -1;
    }
    int rc = -1;
    char e[256];
    if (source_args_parse(a, arg, e, sizeof e)) {
        snprintf(err, errlen, "%s", e);
        goto out;
    }
    const char *name = source_args_str(a, "name", NULL);
    if (name) {
        if (!*name || strlen(name) >= sizeof si->pub.name) {
            snprintf(err, errlen, "option name=%s: 1 to %zu bytes", name, sizeof si->pub.name - 1);
            goto out;
        }
        snprintf(si->pub.name, sizeof si->pub.name, "%s", name);
    }
    static const char *const MK[7] = {"tx", "ty", "tz", "qx", "qy", "qz", "qw"};
    double m[7];
    int any = 0;
    for (int i = 0; i < 7; i++) {
        if (source_args_str(a, MK[i], NULL))
            any = 1;
        if (source_args_double(a, MK[i], i == 6 ? 1 : 0, -1e6, 1e6, &m[i], e, sizeof e)) {
            snprintf(err, errlen, "%s", e);
            goto out;
        }
    }
    if (any) {
        double norm;
        if (pose_quat_check(m + 3, &norm)) {
            snprintf(err, errlen, "source %s%s%s: mount quaternion (qx=%g, qy=%g, qz=%g, qw=%g) has norm %.9g, not 1 (tolerance %g)",
                     scheme, si->pub.name[0] ? " " : "", si->pub.name, m[3], m[4], m[5], m[6], norm, POSE_QUAT_TOL);
            goto out;
        }
        pose_sample ms = {0, {m[0], m[1], m[2]}, {m[3], m[4], m[5], m[6]}};
        pose_from_sample(&ms, &si->mount);
        si->has_mount = 1;
    }
    double gap;
    if (source_args_double(a, "pose_gap", 0.1, 0, 1e6, &gap, e, sizeof e)) {
        snprintf(err, errlen, "%s", e);
        goto out;
    }
    si->gap_ns = (uint64_t)llround(gap * 1e9);
    const char *poses = source_args_str(a, "poses", NULL);
    if (poses && !strcmp(poses, "stream")) {
        if (pose_live_init(&si->live)) {
            snprintf(err, errlen, "out of memory");
            goto out;
        }
        si->live_init = 1;
        si->poses = POSES_STREAM;
    } else if (poses) {
        if (!*poses) {
            snprintf(err, errlen, "option poses=: expected a TUM file or 'stream'");
            goto out;
        }
        if (pose_tum_load(poses, &si->track, e, sizeof e)) {
            snprintf(err, errlen, "poses=: %s", e);
            goto out;
        }
        si->poses = POSES_FILE;
    }
    const char *ef = source_args_str(a, "edge_filter", NULL);
    if (ef && source_edge_filter_parse(ef, &si->edge_filter, err, errlen))
        goto out;
    si->has_edge_filter = ef != NULL;
    const char *tt = source_args_str(a, "turntable", NULL);
    double dps = 0;
    if (source_args_double(a, "turntable", 0, -1e6, 1e6, &dps, e, sizeof e)) {
        snprintf(err, errlen, "%s", e);
        goto out;
    }
    const char *ax = source_args_str(a, "axis", NULL), *ap = source_args_str(a, "axis_point", NULL);
    if ((ax || ap) && !tt) {
        snprintf(err, errlen, "option %s= needs turntable=DEG_PER_S", ax ? "axis" : "axis_point");
        goto out;
    }
    if (tt) {
        double axis[3] = {0, 0, 1}, pt[3] = {0, 0, 0};
        if ((ax && parse_vec3("axis", ax, axis, err, errlen)) || (ap && parse_vec3("axis_point", ap, pt, err, errlen)))
            goto out;
        double n = sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
        if (!(n > 0)) {
            snprintf(err, errlen, "option axis=%s: the axis must not be zero", ax);
            goto out;
        }
        for (int i = 0; i < 3; i++) {
            si->axis[i] = axis[i] / n;
            si->axis_point[i] = pt[i];
        }
        si->turntable = 1;
        si->turn_rad_per_s = dps * 3.14159265358979323846 / 180;
    }
    /* the rest, for the backend */
    size_t k = 0;
    rest[0] = 0;
    if (a->positional[0])
        k += (size_t)snprintf(rest + k, restlen - k, "%s", a->positional);
    for (int i = 0; i < a->n && k < restlen; i++)
        if (!a->kv[i].used)
            k += (size_t)snprintf(rest + k, restlen - k, "%s%s=%s", k ? "," : "", a->kv[i].key, a->kv[i].val);
    if (k >= restlen) {
        snprintf(err, errlen, "source arguments too long");
        goto out;
    }
    rc = 0;
out:
    free(a);
    return rc;
}

static void free_common(source_impl *si)
{
    pose_track_free(&si->track);
    if (si->live_init) {
        pose_live_destroy(&si->live);
        si->live_init = 0;
    }
}

int source_pose_stream(const source *s) { return ((const source_impl *)s)->poses == POSES_STREAM; }

int source_push_pose(source *s, const pose_sample *p)
{
    source_impl *si = (source_impl *)s;
    if (si->poses != POSES_STREAM)
        return -1;
    return pose_live_push(&si->live, p);
}

void source_pose_close(source *s)
{
    source_impl *si = (source_impl *)s;
    if (si->poses == POSES_STREAM)
        pose_live_close(&si->live);
}

void source_counters_get(source *s, source_counters *out)
{
    source_impl *si = (source_impl *)s;
    *out = s->c;
    if (si->poses == POSES_STREAM) {
        pthread_mutex_lock(&si->live.mu);
        out->poses_received = si->live.received;
        out->poses_backwards = si->live.backwards;
        pthread_mutex_unlock(&si->live.mu);
    }
}

void source_counters_line(source *s, char *buf, size_t n)
{
    source_impl *si = (source_impl *)s;
    source_counters c;
    source_counters_get(s, &c);
    size_t k = (size_t)snprintf(buf, n, "%llu frames", (unsigned long long)c.frames);
    if (c.malformed && k < n)
        k += (size_t)snprintf(buf + k, n - k, ", %llu malformed", (unsigned long long)c.malformed);
    if (si->poses != POSES_OWN && k < n)
        k += (size_t)snprintf(buf + k, n - k, ", %llu dropped for want of a pose (range %llu, gap %llu, late %llu)",
                              (unsigned long long)(c.no_pose_range + c.no_pose_gap + c.no_pose_late),
                              (unsigned long long)c.no_pose_range, (unsigned long long)c.no_pose_gap,
                              (unsigned long long)c.no_pose_late);
    if (si->poses == POSES_STREAM && k < n)
        snprintf(buf + k, n - k, ", %llu poses received (%llu backwards), pose lag %.1f ms (max %.1f)",
                 (unsigned long long)c.poses_received, (unsigned long long)c.poses_backwards,
                 (double)c.pose_lag_us / 1000.0, (double)c.pose_lag_us_max / 1000.0);
}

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
    si->pub.pose_wait_ms = 100;
    si->pub.edge_filter = SOURCE_EDGE_SENSOR; /* real sensors and tum:; sim and replay: their open */
    char *rest = malloc(4096);
    char why[512];
    if (!rest) {
        snprintf(err, errlen, "out of memory");
        free(si);
        return NULL;
    }
    if (common_keys(si, ops->scheme, colon + 1, rest, 4096, why, sizeof why)) {
        snprintf(err, errlen, "%s: %s", ops->scheme, why);
        free(rest);
        free_common(si);
        free(si);
        return NULL;
    }
    if (ops->open(&si->pub, rest)) {
        const char *e = si->pub.err[0] ? si->pub.err : "open failed";
        snprintf(err, errlen, "%s: %s%s", ops->scheme, e,
                 strstr(e, "unknown option") ? "; every source also takes " SOURCE_COMMON_KEYS : "");
        if (si->pub.apidata && ops->close)
            ops->close(&si->pub);
        free(rest);
        free_common(si);
        free(si);
        return NULL;
    }
    free(rest);
    if (si->has_edge_filter)
        si->pub.edge_filter = si->edge_filter;
    if (si->poses == POSES_OWN && si->pub.default_poses[0]) {
        if (pose_tum_load(si->pub.default_poses, &si->track, why, sizeof why)) {
            snprintf(err, errlen, "%s: %s", ops->scheme, why);
            source_close(&si->pub);
            return NULL;
        }
        si->poses = POSES_FILE;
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

/* The common pose keys on one delivered frame: 0, or a reason to drop it (counted). */
static int apply_poses(source_impl *si, frame *f, int64_t deadline_ms)
{
    (void)deadline_ms;
    source *s = &si->pub;
    frame_pose P = f->pose;
    if (si->poses != POSES_OWN) {
        pose_sample ps;
        int r;
        if (si->poses == POSES_FILE) {
            r = pose_track_at(&si->track, f->timestamp_ns, si->gap_ns, &ps);
        } else {
            uint64_t t_in = fcc_now_ns();
            r = pose_live_wait(&si->live, f->timestamp_ns, si->gap_ns,
                               t_in + (uint64_t)(s->pose_wait_ms > 0 ? s->pose_wait_ms : 0) * 1000000ull, &ps);
            pthread_mutex_lock(&si->live.mu);
            s->c.poses_received = si->live.received;
            s->c.poses_backwards = si->live.backwards;
            pthread_mutex_unlock(&si->live.mu);
            uint64_t lag = (fcc_now_ns() - t_in) / 1000;
            s->c.pose_lag_us = lag;
            if (lag > s->c.pose_lag_us_max)
                s->c.pose_lag_us_max = lag;
            if (r == POSE_AFTER) {
                s->c.no_pose_late++;
                return 1;
            }
        }
        if (r == POSE_GAP) {
            s->c.no_pose_gap++;
            return POSE_GAP;
        }
        if (r != POSE_OK) {
            s->c.no_pose_range++;
            return r;
        }
        pose_from_sample(&ps, &P);
    }
    if (si->has_mount)
        pose_compose(&P, &si->mount, &P);
    if (si->turntable) {
        if (!si->have_t0) {
            si->t0 = f->timestamp_ns;
            si->have_t0 = 1;
        }
        double dt = f->timestamp_ns >= si->t0 ? (double)(f->timestamp_ns - si->t0) * 1e-9
                                               : -(double)(si->t0 - f->timestamp_ns) * 1e-9;
        frame_pose T;
        pose_axis_angle(si->axis, -si->turn_rad_per_s * dt, si->axis_point, &T);
        pose_compose(&T, &P, &P);
    }
    f->pose = P;
    return 0;
}

int source_next(source *s, frame *out, int timeout_ms)
{
    source_impl *si = (source_impl *)s;
    if (!si->started && source_start(s))
        return SOURCE_ERR;
    int64_t deadline = timeout_ms >= 0 ? (int64_t)fcc_now_ms() + timeout_ms : -1;
    for (;;) {
        int left = timeout_ms;
        if (deadline >= 0) {
            int64_t l = deadline - (int64_t)fcc_now_ms();
            left = l > 0 ? (int)l : 0;
        }
        int r = s->ops->next ? s->ops->next(s, out, left) : SOURCE_ERR;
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
        int pr = apply_poses(si, out, deadline);
        if (pr) {
            if (si->nopose_logged < 10 || (s->c.no_pose_range + s->c.no_pose_gap + s->c.no_pose_late) % 1000 == 0) {
                fprintf(stderr, "%s%s%s: dropped frame %llu at %.6f s: %s\n", s->ops->scheme, s->name[0] ? " " : "",
                        s->name, (unsigned long long)out->sequence, (double)out->timestamp_ns * 1e-9,
                        pr == POSE_GAP ? "in a gap between poses longer than pose_gap"
                        : pr == 1      ? "no pose arrived within --pose-wait"
                                       : "outside the poses' time range");
                si->nopose_logged++;
            }
            if (deadline >= 0 && (int64_t)fcc_now_ms() >= deadline)
                return 0;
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
    free_common(si);
    free(si);
}

int source_not_built(source *s, const char *how)
{
    snprintf(s->err, sizeof s->err, "not built in (configure with %s)", how);
    return SOURCE_ERR;
}

int source_not_built_list(FILE *out, const char *lib)
{
    fprintf(out, "  (not built in: no %s at build time)\n", lib);
    return 0;
}

void source_list_all(FILE *out)
{
    fprintf(out, "every source: name=NAME, mount tx=,ty=,tz=,qx=,qy=,qz=,qw=, poses=FILE (TUM) | poses=stream, "
                 "pose_gap=S, turntable=DEG_PER_S,axis=X:Y:Z,axis_point=X:Y:Z, edge_filter=0|on|METRES\n");
    for (size_t i = 0; i < N_BACKENDS; i++) {
        fprintf(out, "%s: %s\n", BACKENDS[i]->scheme, BACKENDS[i]->summary);
        if (BACKENDS[i]->list)
            BACKENDS[i]->list(out);
    }
}
