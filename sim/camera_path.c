#include "sim/camera_path.h"
#include <math.h>
#include <string.h>

static const double TAU = 6.283185307179586;

int sim_path_parse_kind(const char *name, sim_path_kind *out)
{
    static const char *const names[] = {"orbit", "sphere", "turntable", "hemisphere", "walk"};
    for (int i = 0; i < 5; i++)
        if (!strcmp(name, names[i])) {
            *out = (sim_path_kind)i;
            return 0;
        }
    return -1;
}

const char *sim_path_names(void) { return "orbit|sphere|turntable|hemisphere|walk"; }

void sim_path_init(sim_path *p, const sim_scene *sc, sim_path_kind kind, double radius, double height, double turn,
                   uint64_t views, const double *elevations, int n_elevations)
{
    memset(p, 0, sizeof *p);
    p->kind = kind;
    memcpy(p->centre, sc->centre, sizeof p->centre);
    p->radius = radius > 0 ? radius : sc->orbit_radius;
    p->height = height != 0 ? height : sc->orbit_height;
    p->turn = turn;
    p->views = views;
    if (n_elevations > SIM_PATH_MAX_ELEVATIONS)
        n_elevations = SIM_PATH_MAX_ELEVATIONS;
    p->n_elevations = n_elevations > 0 ? n_elevations : 0;
    for (int i = 0; i < p->n_elevations; i++)
        p->elevation[i] = elevations[i];
    p->walk_half = sc->walk_half > 0 ? sc->walk_half : SIM_WALK_HALF;
    p->walk_corner = sc->walk_half > 0 ? sc->walk_corner : SIM_WALK_CORNER;
    p->walk_sweep = sc->walk_sweep;
    p->walk_sweep_len = sc->walk_sweep_len;
}

/* Walk: the position (x, y relative to the centre) and unit heading at fraction u in [0, 1) of
 * the loop: four sides, each a straight of length 2(h - rc) then a quarter circle of radius
 * rc, the side i being side 0 turned by i * 90 degrees; side 0 runs up x = h. */
static void walk_at(const sim_path *pa, double u, double xy[2], double head[2])
{
    const double h = pa->walk_half, rc = pa->walk_corner, straight = 2 * (h - rc), arc = TAU / 4 * rc;
    double s = u * 4 * (straight + arc);
    int side = (int)(s / (straight + arc));
    if (side > 3)
        side = 3;
    s -= side * (straight + arc);
    double p[2], t[2];
    if (s < straight) {
        p[0] = h, p[1] = -(h - rc) + s;
        t[0] = 0, t[1] = 1;
    } else {
        double th = (s - straight) / rc;
        p[0] = (h - rc) + rc * cos(th), p[1] = (h - rc) + rc * sin(th);
        t[0] = -sin(th), t[1] = cos(th);
    }
    static const int cs[4][2] = {{1, 0}, {0, 1}, {-1, 0}, {0, -1}}; /* cos, sin of side * 90 deg */
    double c = cs[side][0], sn = cs[side][1];
    xy[0] = c * p[0] - sn * p[1], xy[1] = sn * p[0] + c * p[1];
    head[0] = c * t[0] - sn * t[1], head[1] = sn * t[0] + c * t[1];
}

static double walk_fraction(const sim_path *p, uint64_t k)
{
    double u = (double)k / (p->turn >= 1 ? p->turn : 1);
    u -= floor(u);
    return u < 1 ? u : 0;
}

void sim_path_eye(const sim_path *p, uint64_t k, double eye[3])
{
    const double *c = p->centre;
    double d[3];
    switch (p->kind) {
    case SIM_PATH_WALK: {
        double xy[2], head[2];
        walk_at(p, walk_fraction(p, k), xy, head);
        eye[0] = c[0] + xy[0], eye[1] = c[1] + xy[1], eye[2] = SIM_WALK_EYE_HEIGHT;
        return;
    }
    case SIM_PATH_HEMISPHERE: {
        uint64_t n = p->views ? p->views : 1, j = k % n;
        double zmin = sin(SIM_PATH_HEMISPHERE_MIN_ELEVATION * (TAU / 360.0));
        double z = 1.0 - (1.0 - zmin) * (2.0 * (double)j + 1.0) / (2.0 * (double)n);
        double rho = sqrt(fmax(0.0, 1.0 - z * z)), phi = (double)j * 2.399963229728653;
        d[0] = rho * cos(phi), d[1] = rho * sin(phi), d[2] = z;
        break;
    }
    case SIM_PATH_SPHERE: {
        uint64_t n = p->views ? p->views : 1, j = k % n;
        double z = 1.0 - (2.0 * (double)j + 1.0) / (double)n;
        double rho = sqrt(fmax(0.0, 1.0 - z * z));
        double phi = (double)j * 2.399963229728653; /* the golden angle, pi * (3 - sqrt(5)) */
        d[0] = rho * cos(phi), d[1] = rho * sin(phi), d[2] = z;
        break;
    }
    case SIM_PATH_TURNTABLE: {
        uint64_t turn = p->turn >= 1 ? (uint64_t)p->turn : 1, m = p->n_elevations > 0 ? (uint64_t)p->n_elevations : 1;
        uint64_t ring = (k / turn) % m, step = k % turn;
        double e = (p->n_elevations > 0 ? p->elevation[ring] : 0.0) * (TAU / 360.0);
        double a = TAU * (double)step / (double)turn;
        d[0] = cos(e) * cos(a), d[1] = cos(e) * sin(a), d[2] = sin(e);
        break;
    }
    default: { /* orbit: exactly sim_camera_orbit's eye */
        double a = TAU * (double)k / p->turn;
        eye[0] = c[0] + p->radius * cos(a);
        eye[1] = c[1] + p->radius * sin(a);
        eye[2] = c[2] + p->height;
        return;
    }
    }
    for (int i = 0; i < 3; i++)
        eye[i] = c[i] + p->radius * d[i];
}

void sim_path_target(const sim_path *p, uint64_t k, double target[3])
{
    if (p->kind != SIM_PATH_WALK) {
        memcpy(target, p->centre, 3 * sizeof *target);
        return;
    }
    double xy[2], head[2], eye[3];
    walk_at(p, walk_fraction(p, k), xy, head);
    sim_path_eye(p, k, eye);
    double yaw = SIM_WALK_YAW * (TAU / 360.0);
    const double pitch = SIM_WALK_PITCH * (TAU / 360.0);
    if (p->walk_sweep != 0 && p->walk_sweep_len > 0) { /* looking around: s walked along the loop */
        const double h = p->walk_half, rc = p->walk_corner;
        double s = walk_fraction(p, k) * (8 * (h - rc) + TAU * rc);
        yaw += p->walk_sweep * (TAU / 360.0) * sin(TAU * s / p->walk_sweep_len);
    }
    double in[2] = {-head[1], head[0]}; /* the inside of a counter-clockwise loop is on the left */
    for (int i = 0; i < 2; i++)
        target[i] = eye[i] + cos(pitch) * (cos(yaw) * head[i] + sin(yaw) * in[i]);
    target[2] = eye[2] - sin(pitch);
}

void sim_path_place(const sim_path *p, uint64_t k, sim_camera *c)
{
    double eye[3], target[3];
    sim_path_eye(p, k, eye);
    sim_path_target(p, k, target);
    sim_camera_look_at(c, eye, target);
}
