/* Quaternions, mounts, TUM files, interpolation and the live pose track (pose.h). */
#include "drivers/pose.h"
#include "base/clock.h"
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

double pose_quat_norm(const double q[4]) { return sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]); }

int pose_quat_check(const double q[4], double *norm)
{
    double n = pose_quat_norm(q);
    if (norm)
        *norm = n;
    return isfinite(n) && fabs(n - 1.0) <= POSE_QUAT_TOL ? 0 : -1;
}

void pose_quat_to_R(const double qin[4], double R[9])
{
    double n = pose_quat_norm(qin);
    double x = qin[0] / n, y = qin[1] / n, z = qin[2] / n, w = qin[3] / n;
    R[0] = 1 - 2 * (y * y + z * z);
    R[1] = 2 * (x * y - z * w);
    R[2] = 2 * (x * z + y * w);
    R[3] = 2 * (x * y + z * w);
    R[4] = 1 - 2 * (x * x + z * z);
    R[5] = 2 * (y * z - x * w);
    R[6] = 2 * (x * z - y * w);
    R[7] = 2 * (y * z + x * w);
    R[8] = 1 - 2 * (x * x + y * y);
}

void pose_R_to_quat(const double R[9], double q[4])
{
    double tr = R[0] + R[4] + R[8];
    if (tr > 0) {
        double s = sqrt(tr + 1.0) * 2;
        q[3] = 0.25 * s;
        q[0] = (R[7] - R[5]) / s;
        q[1] = (R[2] - R[6]) / s;
        q[2] = (R[3] - R[1]) / s;
    } else if (R[0] > R[4] && R[0] > R[8]) {
        double s = sqrt(1.0 + R[0] - R[4] - R[8]) * 2;
        q[3] = (R[7] - R[5]) / s;
        q[0] = 0.25 * s;
        q[1] = (R[1] + R[3]) / s;
        q[2] = (R[2] + R[6]) / s;
    } else if (R[4] > R[8]) {
        double s = sqrt(1.0 + R[4] - R[0] - R[8]) * 2;
        q[3] = (R[2] - R[6]) / s;
        q[0] = (R[1] + R[3]) / s;
        q[1] = 0.25 * s;
        q[2] = (R[5] + R[7]) / s;
    } else {
        double s = sqrt(1.0 + R[8] - R[0] - R[4]) * 2;
        q[3] = (R[3] - R[1]) / s;
        q[0] = (R[2] + R[6]) / s;
        q[1] = (R[5] + R[7]) / s;
        q[2] = 0.25 * s;
    }
    double n = pose_quat_norm(q);
    double sg = q[3] < 0 ? -1 : 1;
    for (int i = 0; i < 4; i++)
        q[i] *= sg / n;
}

void pose_identity(frame_pose *p)
{
    memset(p, 0, sizeof *p);
    p->R[0] = p->R[4] = p->R[8] = 1;
}

void pose_from_sample(const pose_sample *s, frame_pose *out)
{
    pose_quat_to_R(s->q, out->R);
    memcpy(out->t, s->p, sizeof out->t);
}

void pose_compose(const frame_pose *a, const frame_pose *b, frame_pose *out)
{
    frame_pose r;
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++)
            r.R[3 * i + j] = a->R[3 * i] * b->R[j] + a->R[3 * i + 1] * b->R[3 + j] + a->R[3 * i + 2] * b->R[6 + j];
        r.t[i] = a->R[3 * i] * b->t[0] + a->R[3 * i + 1] * b->t[1] + a->R[3 * i + 2] * b->t[2] + a->t[i];
    }
    *out = r;
}

void pose_axis_angle(const double axis[3], double angle, const double c[3], frame_pose *out)
{
    double n = sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
    double s = sin(angle / 2) / n;
    double q[4] = {axis[0] * s, axis[1] * s, axis[2] * s, cos(angle / 2)};
    pose_quat_to_R(q, out->R);
    /* world = R*(x - c) + c */
    for (int i = 0; i < 3; i++)
        out->t[i] = c[i] - (out->R[3 * i] * c[0] + out->R[3 * i + 1] * c[1] + out->R[3 * i + 2] * c[2]);
}

void pose_interp(const pose_sample *a, const pose_sample *b, uint64_t t_ns, pose_sample *out)
{
    if (t_ns <= a->t_ns || b->t_ns <= a->t_ns) {
        *out = *a;
        out->t_ns = t_ns;
        return;
    }
    if (t_ns >= b->t_ns) {
        *out = *b;
        out->t_ns = t_ns;
        return;
    }
    double u = (double)(t_ns - a->t_ns) / (double)(b->t_ns - a->t_ns);
    pose_sample r;
    r.t_ns = t_ns;
    for (int i = 0; i < 3; i++)
        r.p[i] = a->p[i] + u * (b->p[i] - a->p[i]);
    double qa[4], qb[4];
    double na = pose_quat_norm(a->q), nb = pose_quat_norm(b->q);
    for (int i = 0; i < 4; i++)
        qa[i] = a->q[i] / na, qb[i] = b->q[i] / nb;
    double d = qa[0] * qb[0] + qa[1] * qb[1] + qa[2] * qb[2] + qa[3] * qb[3];
    if (d < 0) {
        d = -d;
        for (int i = 0; i < 4; i++)
            qb[i] = -qb[i];
    }
    double wa, wb;
    if (d > 1 - 1e-12) {
        wa = 1 - u;
        wb = u;
    } else {
        double th = acos(d), st = sin(th);
        wa = sin((1 - u) * th) / st;
        wb = sin(u * th) / st;
    }
    for (int i = 0; i < 4; i++)
        r.q[i] = wa * qa[i] + wb * qb[i];
    double n = pose_quat_norm(r.q);
    for (int i = 0; i < 4; i++)
        r.q[i] /= n;
    *out = r;
}

void pose_track_free(pose_track *t)
{
    free(t->s);
    memset(t, 0, sizeof *t);
}

int pose_track_push(pose_track *t, const pose_sample *s)
{
    if (t->n && s->t_ns <= t->s[t->n - 1].t_ns)
        return -1;
    if (t->n == t->cap) {
        size_t cap = t->cap ? t->cap * 2 : 256;
        pose_sample *p = realloc(t->s, cap * sizeof *p);
        if (!p)
            return -2;
        t->s = p;
        t->cap = cap;
    }
    t->s[t->n++] = *s;
    return 0;
}

/* Samples in s[0..n) (possibly a rotated ring: idx maps logical to physical). */
static int track_at(const pose_sample *s, size_t n, size_t head, size_t ring, uint64_t t_ns, uint64_t gap_ns,
                    pose_sample *out)
{
#define AT(i) (&s[ring ? (head + (i)) % ring : (i)])
    if (!n || t_ns < AT(0)->t_ns)
        return POSE_BEFORE;
    if (t_ns > AT(n - 1)->t_ns)
        return POSE_AFTER;
    size_t lo = 0, hi = n - 1; /* AT(lo) <= t_ns; find the last such */
    while (lo < hi) {
        size_t mid = lo + (hi - lo + 1) / 2;
        if (AT(mid)->t_ns <= t_ns)
            lo = mid;
        else
            hi = mid - 1;
    }
    const pose_sample *a = AT(lo);
    if (a->t_ns == t_ns) {
        *out = *a;
        return POSE_OK;
    }
    const pose_sample *b = AT(lo + 1);
    if (b->t_ns - a->t_ns > gap_ns)
        return POSE_GAP;
    pose_interp(a, b, t_ns, out);
    return POSE_OK;
#undef AT
}

int pose_track_at(const pose_track *t, uint64_t t_ns, uint64_t gap_ns, pose_sample *out)
{
    return track_at(t->s, t->n, 0, 0, t_ns, gap_ns, out);
}

/* "SSS.FFFFFFFFF" -> ns, exactly (no float rounding: recorded ns timestamps round-trip). */
static int parse_seconds(const char *tok, uint64_t *ns)
{
    const char *p = tok;
    uint64_t sec = 0, frac = 0;
    int digits = 0, fd = 0;
    while (isdigit((unsigned char)*p)) {
        if (sec > 18000000000ull)
            return -1;
        sec = sec * 10 + (uint64_t)(*p++ - '0');
        digits++;
    }
    if (*p == '.') {
        p++;
        while (isdigit((unsigned char)*p)) {
            if (fd < 9) {
                frac = frac * 10 + (uint64_t)(*p - '0');
                fd++;
            }
            p++;
            digits++;
        }
    }
    if (*p || !digits)
        return -1;
    while (fd < 9) {
        frac *= 10;
        fd++;
    }
    *ns = sec * 1000000000ull + frac;
    return 0;
}

int pose_tum_parse_line(const char *line, pose_sample *s, char *err, size_t errlen)
{
    const char *p = line;
    while (*p == ' ' || *p == '\t')
        p++;
    if (!*p || *p == '#' || *p == '\n' || *p == '\r')
        return 0;
    char buf[512];
    size_t len = strcspn(p, "#\r\n");
    if (len >= sizeof buf) {
        snprintf(err, errlen, "line too long");
        return -1;
    }
    memcpy(buf, p, len);
    buf[len] = 0;
    char *tok[9], *save = NULL;
    int n = 0;
    for (char *t = strtok_r(buf, " \t,", &save); t; t = strtok_r(NULL, " \t,", &save)) {
        if (n == 9) {
            snprintf(err, errlen, "more than 8 fields (expected: timestamp tx ty tz qx qy qz qw)");
            return -1;
        }
        tok[n++] = t;
    }
    if (n != 8) {
        snprintf(err, errlen, "%d fields, expected 8: timestamp tx ty tz qx qy qz qw", n);
        return -1;
    }
    if (parse_seconds(tok[0], &s->t_ns)) {
        snprintf(err, errlen, "timestamp '%s' is not a non-negative number of seconds", tok[0]);
        return -1;
    }
    double v[7];
    for (int i = 0; i < 7; i++) {
        char *end;
        errno = 0;
        v[i] = strtod(tok[i + 1], &end);
        if (*end || errno || !isfinite(v[i])) {
            snprintf(err, errlen, "field %d '%s' is not a finite number", i + 2, tok[i + 1]);
            return -1;
        }
    }
    memcpy(s->p, v, sizeof s->p);
    memcpy(s->q, v + 3, sizeof s->q);
    double norm;
    if (pose_quat_check(s->q, &norm)) {
        snprintf(err, errlen, "quaternion norm %.9g is not 1 (tolerance %g)", norm, POSE_QUAT_TOL);
        return -1;
    }
    return 1;
}

int pose_tum_load(const char *path, pose_track *t, char *err, size_t errlen)
{
    FILE *f = fopen(path, "r");
    if (!f) {
        snprintf(err, errlen, "%s: %s", path, strerror(errno));
        return -1;
    }
    memset(t, 0, sizeof *t);
    char line[1024];
    unsigned long ln = 0;
    int rc = 0;
    while (fgets(line, sizeof line, f)) {
        ln++;
        char why[200];
        pose_sample s;
        int r = pose_tum_parse_line(line, &s, why, sizeof why);
        if (r == 0)
            continue;
        if (r < 0) {
            snprintf(err, errlen, "%s:%lu: %s", path, ln, why);
            rc = -1;
            break;
        }
        int pr = pose_track_push(t, &s);
        if (pr == -1) {
            snprintf(err, errlen, "%s:%lu: timestamp %s s is not after the previous line's", path, ln,
                     strtok(line, " \t"));
            rc = -1;
            break;
        }
        if (pr < 0) {
            snprintf(err, errlen, "%s: out of memory", path);
            rc = -1;
            break;
        }
    }
    if (!rc && ferror(f)) {
        snprintf(err, errlen, "%s: read error", path);
        rc = -1;
    }
    if (!rc && t->n == 0) {
        snprintf(err, errlen, "%s: no poses", path);
        rc = -1;
    }
    fclose(f);
    if (rc)
        pose_track_free(t);
    return rc;
}

/* ---- live ---- */

int pose_live_init(pose_live *l)
{
    memset(l, 0, sizeof *l);
    l->ring = calloc(POSE_LIVE_KEEP, sizeof *l->ring);
    if (!l->ring)
        return -1;
    pthread_mutex_init(&l->mu, NULL);
    pthread_condattr_t ca;
    pthread_condattr_init(&ca);
    pthread_condattr_setclock(&ca, CLOCK_MONOTONIC);
    pthread_cond_init(&l->cv, &ca);
    pthread_condattr_destroy(&ca);
    return 0;
}

void pose_live_destroy(pose_live *l)
{
    if (!l->ring)
        return;
    pthread_mutex_destroy(&l->mu);
    pthread_cond_destroy(&l->cv);
    free(l->ring);
    l->ring = NULL;
}

int pose_live_push(pose_live *l, const pose_sample *s)
{
    pthread_mutex_lock(&l->mu);
    if (l->n && s->t_ns <= l->ring[(l->head + l->n - 1) % POSE_LIVE_KEEP].t_ns) {
        l->backwards++;
        pthread_mutex_unlock(&l->mu);
        return 1;
    }
    if (l->n == POSE_LIVE_KEEP) {
        l->head = (l->head + 1) % POSE_LIVE_KEEP;
        l->n--;
    }
    l->ring[(l->head + l->n) % POSE_LIVE_KEEP] = *s;
    l->n++;
    l->received++;
    pthread_cond_broadcast(&l->cv);
    pthread_mutex_unlock(&l->mu);
    return 0;
}

int pose_live_wait(pose_live *l, uint64_t t_ns, uint64_t gap_ns, uint64_t deadline_ns, pose_sample *out)
{
    pthread_mutex_lock(&l->mu);
    int r;
    for (;;) {
        r = l->n ? track_at(l->ring, l->n, l->head, POSE_LIVE_KEEP, t_ns, gap_ns, out) : POSE_AFTER;
        if (r != POSE_AFTER || l->closed)
            break;
        if (fcc_now_ns() >= deadline_ns)
            break;
        struct timespec dl = fcc_timespec(deadline_ns);
        pthread_cond_timedwait(&l->cv, &l->mu, &dl);
    }
    if (r == POSE_OK && l->n) {
        uint64_t newest = l->ring[(l->head + l->n - 1) % POSE_LIVE_KEEP].t_ns;
        l->last_lag_ns = newest >= t_ns ? newest - t_ns : 0;
    }
    pthread_mutex_unlock(&l->mu);
    return r;
}

void pose_live_close(pose_live *l)
{
    pthread_mutex_lock(&l->mu);
    l->closed = 1;
    pthread_cond_broadcast(&l->cv);
    pthread_mutex_unlock(&l->mu);
}
