#include "sim/camera_path.h"
#include <math.h>
#include <string.h>

static const double TAU = 6.283185307179586;

int sim_path_parse_kind(const char *name, sim_path_kind *out)
{
    static const char *const names[] = {"orbit", "sphere", "turntable"};
    for (int i = 0; i < 3; i++)
        if (!strcmp(name, names[i])) {
            *out = (sim_path_kind)i;
            return 0;
        }
    return -1;
}

const char *sim_path_names(void) { return "orbit|sphere|turntable"; }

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
}

void sim_path_eye(const sim_path *p, uint64_t k, double eye[3])
{
    const double *c = p->centre;
    double d[3];
    switch (p->kind) {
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

void sim_path_place(const sim_path *p, uint64_t k, sim_camera *c)
{
    double eye[3];
    sim_path_eye(p, k, eye);
    sim_camera_look_at(c, eye, p->centre);
}
