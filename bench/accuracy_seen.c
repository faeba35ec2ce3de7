/* Which true-surface points a scan saw (see accuracy_seen.h). */
#include "bench/accuracy_seen.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Outward normal direction of the scene's surface at p (unnormalised central differences). */
static void scene_gradient(const sim_scene *sc, const double p[3], double g[3])
{
    const double e = 1e-5;
    for (int a = 0; a < 3; a++) {
        double q[3] = {p[0], p[1], p[2]};
        q[a] += e;
        double dp = sim_scene_sdf(sc, q, 0);
        q[a] -= 2 * e;
        g[a] = dp - sim_scene_sdf(sc, q, 0);
    }
}

/* The pose of one frame, ready for testing points. */
typedef struct view {
    double R[9], t[3];  /* camera to world */
    double fx, fy, cx, cy;
    double w, h;
} view;

/* 1 if the segment from the eye to p is clear of the scene until SEEN_END_GAP short of p. */
static int clear_sight(const sim_scene *sc, const double eye[3], const double p[3])
{
    double d[3] = {p[0] - eye[0], p[1] - eye[1], p[2] - eye[2]};
    double len = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    if (!(len > SEEN_END_GAP))
        return 1;
    for (int a = 0; a < 3; a++)
        d[a] /= len;
    double t = 0;
    for (int i = 0; i < SEEN_MAX_STEPS; i++) {
        if (t >= len - SEEN_END_GAP)
            return 1;
        double q[3] = {eye[0] + t * d[0], eye[1] + t * d[1], eye[2] + t * d[2]};
        double h = sim_scene_sdf(sc, q, 0);
        if (h < SEEN_HIT)
            return 0;
        t += h;
    }
    return 0;
}

static int view_sees(const sim_scene *sc, const view *v, double zmin, double zmax, const double p[3],
                     const double nrm[3])
{
    const double *e = v->t;
    double r[3] = {p[0] - e[0], p[1] - e[1], p[2] - e[2]};
    if (nrm[0] * r[0] + nrm[1] * r[1] + nrm[2] * r[2] >= 0)
        return 0; /* a back face (or exactly edge-on) */
    double c[3]; /* camera coordinates: R^T (p - t) */
    for (int a = 0; a < 3; a++)
        c[a] = v->R[a] * r[0] + v->R[3 + a] * r[1] + v->R[6 + a] * r[2];
    if (!(c[2] >= zmin && c[2] <= zmax))
        return 0;
    double u = v->fx * c[0] / c[2] + v->cx, w = v->fy * c[1] / c[2] + v->cy;
    if (!(u >= -0.5 && u < v->w - 0.5 && w >= -0.5 && w < v->h - 0.5))
        return 0;
    return clear_sight(sc, e, p);
}

int samples_seen(const sim_scene *sc, const bench_frame *fr, int n, double zmin, double zmax, const double *pts,
                 size_t np, uint8_t *seen, size_t *nseen)
{
    *nseen = 0;
    memset(seen, 0, np);
    view *vs = malloc((size_t)(n > 0 ? n : 1) * sizeof *vs);
    int nv = 0;
    if (!vs)
        return -1;
    for (int i = 0; i < n; i++) {
        const frame *f = &fr[i].f;
        if (f->format != FRAME_Z16 && f->format != FRAME_F32)
            continue;
        view *v = &vs[nv++];
        memcpy(v->R, f->pose.R, sizeof v->R);
        memcpy(v->t, f->pose.t, sizeof v->t);
        v->fx = f->K.fx, v->fy = f->K.fy, v->cx = f->K.cx, v->cy = f->K.cy;
        v->w = f->width, v->h = f->height;
    }
    size_t got = 0;
    int last = 0; /* start with the view that saw the previous point: it often sees this one too */
    for (size_t i = 0; i < np; i++) {
        const double *p = pts + 3 * i;
        double g[3];
        scene_gradient(sc, p, g);
        for (int k = 0; k < nv && seen[i] < 2; k++) {
            int j = (last + k) % nv;
            if (view_sees(sc, &vs[j], zmin, zmax, p, g)) {
                got += !seen[i]++;
                last = j;
            }
        }
    }
    free(vs);
    *nseen = got;
    return 0;
}
