#include "sim/scene.h"
#include <math.h>
#include <stdio.h>
#include <string.h>

const char *sim_scene_names(void) { return "ball, torus, box, lshape, genus2, moving, room, tabletop, floor"; }

/* plain minimum / maximum (no NaN rules): the libm calls dominate the ray caster otherwise */
static inline double mn(double a, double b) { return a < b ? a : b; }
static inline double mx(double a, double b) { return a > b ? a : b; }

static double cuboid_sdf(const double c[3], const double h[3], const double w[3])
{
    double q[3], out = 0, in = -INFINITY;
    for (int a = 0; a < 3; a++) {
        q[a] = fabs(w[a] - c[a]) - h[a];
        double m = mx(q[a], 0);
        out += m * m;
        in = mx(in, q[a]);
    }
    return sqrt(out) + mn(in, 0.0);
}

/* A cuboid turned by yaw about the vertical through its centre: the cuboid's distance in its
 * own frame (a rotation is an isometry, so the distance stays exact). */
static double turned_cuboid_sdf(const sim_part *p, const double w[3])
{
    double dx = w[0] - p->c[0], dy = w[1] - p->c[1];
    double l[3] = {p->cy * dx + p->sy * dy, -p->sy * dx + p->cy * dy, w[2] - p->c[2]};
    static const double zero[3] = {0, 0, 0};
    return cuboid_sdf(zero, p->h, l);
}

static void add_cuboid(sim_scene *sc, double cx, double cy, double cz, double hx, double hy, double hz)
{
    sim_part *p = &sc->part[sc->n++];
    memset(p, 0, sizeof *p);
    p->is_cuboid = 1;
    p->c[0] = cx, p->c[1] = cy, p->c[2] = cz;
    p->h[0] = hx, p->h[1] = hy, p->h[2] = hz;
}

static void add_turned_cuboid(sim_scene *sc, double cx, double cy, double cz, double hx, double hy, double hz,
                              double yaw)
{
    add_cuboid(sc, cx, cy, cz, hx, hy, hz);
    sim_part *p = &sc->part[sc->n - 1];
    p->turned = 1;
    p->yaw = yaw;
    p->cy = cos(yaw);
    p->sy = sin(yaw);
}

static void add_shape(sim_scene *sc, shape_kind k, double cx, double cy, double cz, double R, double r)
{
    sim_part *p = &sc->part[sc->n++];
    memset(p, 0, sizeof *p);
    p->sh.kind = k;
    p->sh.c[0] = cx, p->sh.c[1] = cy, p->sh.c[2] = cz;
    p->sh.R = R;
    p->sh.r = r;
}

static void part_bounds(const sim_part *p, double lo[3], double hi[3])
{
    if (p->is_cuboid) {
        double e[3] = {p->h[0], p->h[1], p->h[2]};
        if (p->turned) { /* the turned rectangle's extents */
            e[0] = fabs(p->cy) * p->h[0] + fabs(p->sy) * p->h[1];
            e[1] = fabs(p->sy) * p->h[0] + fabs(p->cy) * p->h[1];
        }
        for (int a = 0; a < 3; a++)
            lo[a] = p->c[a] - e[a], hi[a] = p->c[a] + e[a];
        return;
    }
    const shape *s = &p->sh;
    double e[3];
    switch (s->kind) {
    case SHAPE_TORUS: e[0] = e[1] = s->R + s->r, e[2] = s->r; break;
    case SHAPE_GENUS2: e[0] = 2 * s->R + s->r, e[1] = s->R + s->r, e[2] = s->r; break;
    default: e[0] = e[1] = e[2] = s->R; break;
    }
    for (int a = 0; a < 3; a++) /* a margin for the smooth union of genus2 */
        lo[a] = s->c[a] - e[a] - 0.05 * s->R, hi[a] = s->c[a] + e[a] + 0.05 * s->R;
}

/* An interior wall 10 cm thick through the origin along axis a (0: along x, at y = 0; 1: along
 * y, at x = 0), from -5 to 5 m, with door openings centred at +-2.5 m: three full-height
 * segments and a lintel over each door. */
static void add_wall_with_doors(sim_scene *sc, int a)
{
    const double hw = SIM_FLOOR_DOOR_WIDTH / 2, t = 0.05, dh = SIM_FLOOR_DOOR_HEIGHT;
    const double seg[3][2] = {{-5, -2.5 - hw}, {-2.5 + hw, 2.5 - hw}, {2.5 + hw, 5}};
    for (int i = 0; i < 3; i++) {
        double c = (seg[i][0] + seg[i][1]) / 2, h = (seg[i][1] - seg[i][0]) / 2;
        if (a == 0)
            add_cuboid(sc, c, 0, 1.5, h, t, 1.5);
        else
            add_cuboid(sc, 0, c, 1.5, t, h, 1.5);
    }
    for (int d = -1; d <= 1; d += 2) { /* lintels from the door's top to the ceiling */
        double zc = (dh + 3) / 2, zh = (3 - dh) / 2;
        if (a == 0)
            add_cuboid(sc, 2.5 * d, 0, zc, hw, t, zh);
        else
            add_cuboid(sc, 0, 2.5 * d, zc, t, hw, zh);
    }
}

/* The floor scene (sim/scene.h): shell, interior walls, then each room's furniture. */
static void make_floor(sim_scene *sc, double R)
{
    add_cuboid(sc, 0, 0, -0.05, 5.1, 5.1, 0.05); /* floor */
    add_cuboid(sc, 0, 0, 3.05, 5.1, 5.1, 0.05);  /* ceiling */
    add_cuboid(sc, 5.05, 0, 1.5, 0.05, 5.1, 1.6); /* outer walls */
    add_cuboid(sc, -5.05, 0, 1.5, 0.05, 5.1, 1.6);
    add_cuboid(sc, 0, 5.05, 1.5, 5.1, 0.05, 1.6);
    add_cuboid(sc, 0, -5.05, 1.5, 5.1, 0.05, 1.6);
    add_wall_with_doors(sc, 0);
    add_wall_with_doors(sc, 1);
    /* -x -y: kitchen counter along the outer wall, a table on a pedestal */
    add_cuboid(sc, -2.5, -4.65, 0.45, 1.8, 0.3, 0.45);
    add_cuboid(sc, -4.0, -3.5, 0.72, 0.5, 0.7, 0.03);
    add_cuboid(sc, -4.0, -3.5, 0.345, 0.06, 0.06, 0.345);
    /* +x -y: sofa seat and back, a coffee table turned 15 degrees, a ball */
    add_cuboid(sc, 3.5, -4.4, 0.22, 1.0, 0.4, 0.22);
    add_cuboid(sc, 3.5, -4.85, 0.45, 1.0, 0.1, 0.45);
    add_turned_cuboid(sc, 3.5, -3.3, 0.2, 0.5, 0.3, 0.2, 15.0 * 3.141592653589793 / 180.0);
    add_shape(sc, SHAPE_BALL, 4.3, -2.0, R ? R : 0.25, R ? R : 0.25, 0);
    /* +x +y: bed, wardrobe against the outer wall, a torus lying on the bed */
    add_cuboid(sc, 3.8, 3.9, 0.25, 1.0, 0.9, 0.25);
    add_cuboid(sc, 4.7, 1.2, 1.0, 0.3, 0.6, 1.0);
    add_shape(sc, SHAPE_TORUS, 4.2, 4.2, 0.55, 0.15, 0.05);
    /* -x +y: desk (top on two side panels) with a ball on it, a stool, a shelf, a big ball */
    add_cuboid(sc, -4.6, 3.0, 0.74, 0.35, 0.7, 0.02);
    add_cuboid(sc, -4.6, 2.35, 0.36, 0.35, 0.03, 0.36);
    add_cuboid(sc, -4.6, 3.65, 0.36, 0.35, 0.03, 0.36);
    add_shape(sc, SHAPE_BALL, -4.6, 3.3, 0.84, 0.08, 0);
    add_cuboid(sc, -3.9, 3.0, 0.23, 0.22, 0.22, 0.23);
    add_cuboid(sc, -2.5, 4.75, 0.9, 1.0, 0.2, 0.9);
    add_shape(sc, SHAPE_BALL, -1.0, 4.0, 0.33, 0.33, 0);
    sc->centre[2] = 1.0;
    sc->orbit_radius = 2.5;
    sc->orbit_height = 0.5;
    sc->walk_half = 2.5;
    sc->walk_corner = 1.0;
    sc->walk_sweep = 40.0;
    sc->walk_sweep_len = (8 * 1.5 + 2 * 3.141592653589793) / 5; /* five sweeps a loop */
}

int sim_scene_make(sim_scene *sc, const char *name, const sim_scene_params *p, char *err, size_t errlen)
{
    memset(sc, 0, sizeof *sc);
    sc->moving = -1;
    snprintf(sc->name, sizeof sc->name, "%s", name);
    double R = p ? p->radius : 0, r = p ? p->tube : 0;
    if (R < 0 || r < 0 || !isfinite(R) || !isfinite(r)) {
        snprintf(err, errlen, "scene sizes must be positive");
        return -1;
    }
    shape_kind k;
    if (!shape_parse(name, &k)) {
        static const double defR[] = {0.5, 0.5, 0.4, 0.4, 0.35}, defr[] = {0, 0.2, 0, 0, 0.14};
        if (!R)
            R = defR[k];
        if (!r)
            r = defr[k] ? defr[k] * R / defR[k] : 0;
        if ((k == SHAPE_TORUS || k == SHAPE_GENUS2) && r >= R) {
            snprintf(err, errlen, "scene %s: tube %g must be below radius %g", name, r, R);
            return -1;
        }
        add_shape(sc, k, 0, 0, 0, R, r);
        double ext = (k == SHAPE_GENUS2) ? 2 * R + r : (k == SHAPE_TORUS ? R + r : R);
        sc->orbit_radius = 4 * ext;
        sc->orbit_height = 1.5 * ext;
    } else if (!strcmp(name, "moving")) {
        add_cuboid(sc, 0, 0, -0.05, 1.5, 1.5, 0.05);  /* floor */
        add_cuboid(sc, 0.3, -0.2, 0.2, 0.2, 0.2, 0.2); /* a box */
        sc->moving = sc->n;
        add_shape(sc, SHAPE_BALL, 0.7, 0, 0.35, R ? R : 0.2, 0);
        sc->move_radius = 0.7;
        sc->move_height = 0.35;
        sc->period = 120;
        sc->centre[2] = 0.2;
        sc->orbit_radius = 2.5;
        sc->orbit_height = 1.2;
    } else if (!strcmp(name, "room")) {
        add_cuboid(sc, 0, 0, -0.05, 2.1, 2.1, 0.05);   /* floor */
        add_cuboid(sc, 0, 0, 3.05, 2.1, 2.1, 0.05);    /* ceiling */
        add_cuboid(sc, 2.05, 0, 1.5, 0.05, 2.1, 1.6);  /* walls */
        add_cuboid(sc, -2.05, 0, 1.5, 0.05, 2.1, 1.6);
        add_cuboid(sc, 0, 2.05, 1.5, 2.1, 0.05, 1.6);
        add_cuboid(sc, 0, -2.05, 1.5, 2.1, 0.05, 1.6);
        add_cuboid(sc, 0.8, 0.6, 0.72, 0.5, 0.3, 0.03);  /* table top and pedestal */
        add_cuboid(sc, 0.8, 0.6, 0.36, 0.08, 0.08, 0.36);
        add_cuboid(sc, -1.7, 1.2, 0.9, 0.25, 0.5, 0.9);  /* cabinet */
        add_cuboid(sc, 0, -1.6, 0.22, 0.9, 0.35, 0.22);  /* sofa seat and back */
        add_cuboid(sc, 0, -1.9, 0.45, 0.9, 0.08, 0.45);
        add_shape(sc, SHAPE_BALL, -0.6, -0.3, 0.3, R ? R : 0.3, 0);
        sc->centre[2] = 1.0;
        sc->orbit_radius = 1.0;
        sc->orbit_height = 0.5;
        sc->walk_half = 1.0; /* SIM_WALK_HALF, SIM_WALK_CORNER */
        sc->walk_corner = 0.5;
    } else if (!strcmp(name, "floor")) {
        make_floor(sc, R);
    } else if (!strcmp(name, "tabletop")) {
        const double T = SIM_TABLE_TOP, slab = 0.03, br = R ? R : 0.1;
        add_cuboid(sc, 0, 0, T - slab / 2, 0.5, 0.5, slab / 2); /* the table top */
        for (int i = 0; i < 4; i++) /* legs from the floor up into the slab's middle */
            add_cuboid(sc, i & 1 ? 0.44 : -0.44, i & 2 ? 0.44 : -0.44, (T - slab / 2) / 2, 0.02, 0.02,
                       (T - slab / 2) / 2);
        add_shape(sc, SHAPE_BALL, -0.22, 0.2, T + br, br, 0);
        add_turned_cuboid(sc, 0.2, 0.18, T + 0.08, 0.1, 0.07, 0.08, 30.0 * 3.141592653589793 / 180.0);
        add_shape(sc, SHAPE_TORUS, 0.0, -0.22, T + 0.03, 0.08, 0.03); /* lying flat: axis z */
        sc->centre[2] = T + 0.05;
        sc->orbit_radius = 1.2;
        sc->orbit_height = 0.7;
    } else {
        snprintf(err, errlen, "unknown scene '%s' (known: %s)", name, sim_scene_names());
        return -1;
    }
    for (int a = 0; a < 3; a++)
        sc->lo[a] = INFINITY, sc->hi[a] = -INFINITY;
    for (int i = 0; i < sc->n; i++) {
        double lo[3], hi[3];
        part_bounds(&sc->part[i], lo, hi);
        if (i == sc->moving) /* the whole circle the ball sweeps */
            for (int a = 0; a < 2; a++)
                lo[a] = -sc->move_radius - sc->part[i].sh.R, hi[a] = sc->move_radius + sc->part[i].sh.R;
        for (int a = 0; a < 3; a++)
            sc->lo[a] = fmin(sc->lo[a], lo[a]), sc->hi[a] = fmax(sc->hi[a], hi[a]);
    }
    return 0;
}

static void moving_centre(const sim_scene *sc, double frame, double c[3])
{
    double a = 6.283185307179586 * frame / sc->period;
    c[0] = sc->move_radius * cos(a);
    c[1] = sc->move_radius * sin(a);
    c[2] = sc->move_height;
}

void sim_scene_pose(sim_scene *sc, double frame)
{
    if (sc->moving < 0)
        return;
    moving_centre(sc, frame, sc->part[sc->moving].sh.c);
    sc->moving = -1;
}

double sim_scene_sdf(const sim_scene *sc, const double w[3], double frame)
{
    double d = INFINITY;
    for (int i = 0; i < sc->n; i++) {
        const sim_part *p = &sc->part[i];
        double di;
        if (p->is_cuboid)
            di = p->turned ? turned_cuboid_sdf(p, w) : cuboid_sdf(p->c, p->h, w);
        else if (i == sc->moving) {
            shape s = p->sh;
            moving_centre(sc, frame, s.c);
            di = shape_sdf(&s, w);
        } else
            di = shape_sdf(&p->sh, w);
        d = mn(d, di);
    }
    return d;
}

int sim_scene_shape(const sim_scene *sc, shape *out)
{
    if (sc->n != 1 || sc->part[0].is_cuboid)
        return -1;
    *out = sc->part[0].sh;
    return 0;
}
