/* The sim depth camera's trajectories (sim/camera_path.h, option path=): sphere views look at
 * the centre from the sphere, as proper rotations, and together see every side of a ball;
 * turntable rings sit at the requested elevations; orbit is the original formula bit for bit;
 * the look-at is defined at the poles; option errors. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "drivers/source.h"
#include "sim/depth_camera.h"

#define W 81 /* odd, so the centre pixel (40, 30) is exactly the principal point */
#define H 61
#define PI 3.141592653589793

typedef struct pose {
    double R[9], t[3];
    double fx, fy, cx, cy;
    uint16_t centre_mm;
} pose;

/* The poses of the first n frames of uri. */
static void read_poses(const char *uri, pose *out, int n)
{
    char err[256];
    source *s = source_open(uri, err, sizeof err);
    if (!s)
        fail_msg("%s: %s", uri, err);
    for (int i = 0; i < n; i++) {
        frame f;
        assert_int_equal(source_next(s, &f, 1000), 1);
        assert_int_equal(f.width, W);
        assert_int_equal(f.height, H);
        memcpy(out[i].R, f.pose.R, sizeof out[i].R);
        memcpy(out[i].t, f.pose.t, sizeof out[i].t);
        out[i].fx = f.K.fx, out[i].fy = f.K.fy, out[i].cx = f.K.cx, out[i].cy = f.K.cy;
        out[i].centre_mm = ((const uint16_t *)f.data)[(H / 2) * W + W / 2];
    }
    source_close(s);
}

static double dot3(const double a[3], const double b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

/* R^T R = I and det R = +1 to 1e-12, every entry finite. */
static void check_rotation(const double R[9], int k)
{
    for (int i = 0; i < 9; i++)
        if (!isfinite(R[i]))
            fail_msg("frame %d: R[%d] = %g", k, i, R[i]);
    for (int a = 0; a < 3; a++)
        for (int b = 0; b < 3; b++) {
            double s = 0;
            for (int i = 0; i < 3; i++)
                s += R[3 * i + a] * R[3 * i + b];
            if (fabs(s - (a == b)) > 1e-12)
                fail_msg("frame %d: (R^T R)[%d][%d] = %.17g", k, a, b, s);
        }
    double det = R[0] * (R[4] * R[8] - R[5] * R[7]) - R[1] * (R[3] * R[8] - R[5] * R[6]) +
                 R[2] * (R[3] * R[7] - R[4] * R[6]);
    if (fabs(det - 1) > 1e-12)
        fail_msg("frame %d: det R = %.17g", k, det);
}

/* The centre pixel's ray passes within 1e-9 of c. */
static void check_looks_at(const pose *p, const double c[3], int k)
{
    double dc[3] = {((W / 2) - p->cx) / p->fx, ((H / 2) - p->cy) / p->fy, 1.0}, dw[3], v[3];
    double n = sqrt(dot3(dc, dc));
    for (int i = 0; i < 3; i++)
        dc[i] /= n;
    for (int i = 0; i < 3; i++) {
        dw[i] = p->R[3 * i] * dc[0] + p->R[3 * i + 1] * dc[1] + p->R[3 * i + 2] * dc[2];
        v[i] = c[i] - p->t[i];
    }
    double along = dot3(v, dw);
    if (!(along > 0))
        fail_msg("frame %d: the centre lies behind the camera", k);
    double perp[3] = {v[0] - along * dw[0], v[1] - along * dw[1], v[2] - along * dw[2]};
    double miss = sqrt(dot3(perp, perp));
    if (!(miss < 1e-9))
        fail_msg("frame %d: the centre ray misses the centre by %g", k, miss);
}

static double dist_to(const double t[3], const double c[3])
{
    double v[3] = {t[0] - c[0], t[1] - c[1], t[2] - c[2]};
    return sqrt(dot3(v, v));
}

#define BALL_URI "sim:scene=ball,fps=0,width=81,height=61"
#define NV 60

static void sphere_views(void **st)
{
    (void)st;
    const double c[3] = {0, 0, 0};
    pose p[2 * NV];
    read_poses(BALL_URI ",path=sphere", p, 2 * NV); /* default: views=60, the scene's radius 4 * 0.5 */
    double zmin = 1, zmax = -1, mean[3] = {0, 0, 0}, min_sep = PI;
    for (int k = 0; k < 2 * NV; k++) {
        check_rotation(p[k].R, k);
        check_looks_at(&p[k], c, k);
        double r = dist_to(p[k].t, c);
        if (fabs(r - 2.0) > 1e-9)
            fail_msg("frame %d: eye at distance %.17g from the centre, not 2", k, r);
        /* it renders from there: the centre pixel sees the ball's near side */
        assert_true(fabs(p[k].centre_mm / 1000.0 - (2.0 - 0.5)) < 0.002);
        if (k >= NV) { /* frames=0 cycles through the views */
            assert_memory_equal(p[k].R, p[k - NV].R, sizeof p[k].R);
            assert_memory_equal(p[k].t, p[k - NV].t, sizeof p[k].t);
            continue;
        }
        zmin = fmin(zmin, p[k].t[2] / r), zmax = fmax(zmax, p[k].t[2] / r);
        for (int i = 0; i < 3; i++)
            mean[i] += p[k].t[i] / r / NV;
        for (int j = 0; j < k; j++)
            min_sep = fmin(min_sep, acos(fmin(1, dot3(p[k].t, p[j].t) / (r * r))));
    }
    /* spread over the whole sphere: near both poles, balanced, no two views close together */
    assert_true(zmax > 1 - 1.0 / NV - 1e-12);
    assert_true(zmin < -1 + 1.0 / NV + 1e-12);
    assert_true(sqrt(dot3(mean, mean)) < 0.02);
    assert_true(min_sep > 0.2); /* nearest neighbours are ~sqrt(4 pi / 60) = 0.46 rad apart */

    /* an explicit radius and view count */
    pose q[7];
    read_poses(BALL_URI ",path=sphere,orbit_radius=1.5,views=7", q, 7);
    for (int k = 0; k < 7; k++) {
        check_rotation(q[k].R, k);
        check_looks_at(&q[k], c, k);
        assert_true(fabs(dist_to(q[k].t, c) - 1.5) < 1e-9);
    }
    /* the room's centre is not the origin */
    pose rm[5];
    const double rc[3] = {0, 0, 1.0};
    read_poses("sim:scene=room,fps=0,width=81,height=61,path=sphere,views=5,orbit_radius=0.8", rm, 5);
    for (int k = 0; k < 5; k++) {
        check_rotation(rm[k].R, k);
        check_looks_at(&rm[k], rc, k);
        assert_true(fabs(dist_to(rm[k].t, rc) - 0.8) < 1e-9);
    }
}

static uint64_t splitmix(uint64_t *s)
{
    uint64_t z = (*s += UINT64_C(0x9E3779B97F4A7C15));
    z = (z ^ (z >> 30)) * UINT64_C(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94D049BB133111EB);
    return z ^ (z >> 31);
}

static double uniform(uint64_t *s) { return ((double)(splitmix(s) >> 11) + 0.5) / 9007199254740992.0; }

/* Is the ball's surface point R*d (ball centred at the origin) seen by camera p: in front,
 * inside the image, facing the camera? (The ball is convex: facing means unoccluded.) */
static int sees(const pose *p, const double d[3], double R)
{
    double x[3] = {R * d[0] - p->t[0], R * d[1] - p->t[1], R * d[2] - p->t[2]}, q[3];
    if (!(dot3(d, x) < 0)) /* dot(normal, eye - p) > 0 */
        return 0;
    for (int i = 0; i < 3; i++)
        q[i] = p->R[i] * x[0] + p->R[3 + i] * x[1] + p->R[6 + i] * x[2]; /* R^T x */
    if (!(q[2] > 0))
        return 0;
    double u = p->fx * q[0] / q[2] + p->cx, v = p->fy * q[1] / q[2] + p->cy;
    return u >= 0 && u <= W - 1 && v >= 0 && v <= H - 1;
}

/* The number of the 2000 random directions plus the two poles that no view sees. */
static int unseen(const pose *p, int n, double R)
{
    uint64_t s = 12345;
    int missed = 0;
    for (int i = 0; i < 2002; i++) {
        double d[3];
        if (i >= 2000) {
            d[0] = d[1] = 0, d[2] = i == 2000 ? 1 : -1;
        } else { /* uniform on the sphere: Gaussian vector, normalised */
            for (int a = 0; a < 3; a++)
                d[a] = sqrt(-2 * log(uniform(&s))) * cos(2 * PI * uniform(&s));
            double m = sqrt(dot3(d, d));
            for (int a = 0; a < 3; a++)
                d[a] /= m;
        }
        int seen = 0;
        for (int k = 0; k < n && !seen; k++)
            seen = sees(&p[k], d, R);
        missed += !seen;
    }
    return missed;
}

static void sphere_coverage(void **st)
{
    (void)st;
    pose p[NV];
    read_poses(BALL_URI ",path=sphere", p, NV);
    assert_int_equal(unseen(p, NV, 0.5), 0);
    /* the check is discriminating: one orbit leaves the bottom (at least) unseen */
    pose o[120];
    read_poses(BALL_URI, o, 120);
    assert_true(unseen(o, 120, 0.5) > 100);
}

static void turntable(void **st)
{
    (void)st;
    const double c[3] = {0, 0, 0}, want[3] = {-40, 0, 40};
    enum { TURN = 12, N = 2 * 3 * TURN };
    pose p[N];
    read_poses(BALL_URI ",path=turntable,orbit=12", p, N); /* default elevations -40:0:40 */
    for (int k = 0; k < N; k++) {
        check_rotation(p[k].R, k);
        check_looks_at(&p[k], c, k);
        double r = dist_to(p[k].t, c);
        assert_true(fabs(r - 2.0) < 1e-9);
        double elev = asin((p[k].t[2] - c[2]) / r) * 180 / PI, e = want[(k / TURN) % 3];
        if (fabs(elev - e) > 1e-9)
            fail_msg("frame %d: elevation %.12g, expected %g", k, elev, e);
        double az = atan2(p[k].t[1], p[k].t[0]), a = 2 * PI * (k % TURN) / TURN;
        assert_true(fabs(remainder(az - a, 2 * PI)) < 1e-9);
    }
    /* the poles and just off them: finite proper rotations that look at the centre */
    const double poles[4] = {90, -90, 89.9999, -89.99999999};
    pose q[8];
    read_poses(BALL_URI ",path=turntable,orbit=2,elevations=90:-90:89.9999:-89.99999999,orbit_radius=1", q, 8);
    for (int k = 0; k < 8; k++) {
        check_rotation(q[k].R, k);
        check_looks_at(&q[k], c, k);
        assert_true(fabs(dist_to(q[k].t, c) - 1) < 1e-9);
        double elev = asin(fmin(1, fmax(-1, q[k].t[2]))) * 180 / PI;
        assert_true(fabs(elev - poles[k / 2]) < 1e-5);
        assert_true(fabs(q[k].centre_mm / 1000.0 - 0.5) < 0.002);
    }
}

static void look_at_poles(void **st)
{
    (void)st;
    const double c[3] = {0.1, -0.2, 0.3};
    const double eyes[][3] = {{0.1, -0.2, 5}, {0.1, -0.2, -5}, {0.1 + 1e-12, -0.2, 5}, {0.1, -0.2 - 1e-7, -2},
                              {0.1 + 1e-3, -0.2, 2}, {0.1 + 1.7e-4, -0.2, 1.3}, {0.1 - 1.01e-4, -0.2, -0.7}, {3, 4, 0.3}};
    for (int i = 0; i < (int)(sizeof eyes / sizeof eyes[0]); i++) {
        sim_camera cam;
        memset(&cam, 0, sizeof cam);
        sim_camera_default_intrinsics(&cam, W, H);
        assert_int_equal(sim_camera_look_at(&cam, eyes[i], c), 0);
        pose p;
        memcpy(p.R, cam.R, sizeof p.R);
        memcpy(p.t, cam.t, sizeof p.t);
        p.fx = cam.fx, p.fy = cam.fy, p.cx = cam.cx, p.cy = cam.cy;
        check_rotation(p.R, i);
        check_looks_at(&p, c, i);
        assert_memory_equal(p.t, eyes[i], sizeof p.t);
    }
    sim_camera cam;
    memset(&cam, 0, sizeof cam);
    assert_int_equal(sim_camera_look_at(&cam, c, c), -1); /* no direction */
    const double bad[3] = {NAN, 0, 0};
    assert_int_equal(sim_camera_look_at(&cam, bad, c), -1);
}

/* The original orbit, written out independently: the pose of frame k. */
static void old_orbit(const double centre[3], double turn, double radius, double height, uint64_t k, double R[9],
                      double t[3])
{
    double angle = 6.283185307179586 * (double)k / turn;
    double pos[3] = {centre[0] + radius * cos(angle), centre[1] + radius * sin(angle), centre[2] + height};
    double f[3] = {centre[0] - pos[0], centre[1] - pos[1], centre[2] - pos[2]};
    double n = sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]);
    for (int i = 0; i < 3; i++)
        f[i] /= n;
    double r[3] = {f[1] * 1 - f[2] * 0, f[2] * 0 - f[0] * 1, f[0] * 0 - f[1] * 0}; /* f x (0, 0, 1) */
    n = sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
    for (int i = 0; i < 3; i++)
        r[i] /= n;
    double d[3] = {f[1] * r[2] - f[2] * r[1], f[2] * r[0] - f[0] * r[2], f[0] * r[1] - f[1] * r[0]};
    for (int i = 0; i < 3; i++) {
        R[3 * i + 0] = r[i], R[3 * i + 1] = d[i], R[3 * i + 2] = f[i];
        t[i] = pos[i];
    }
}

static void orbit_unchanged(void **st)
{
    (void)st;
    static const struct {
        const char *uri;
        double centre[3], turn, radius, height;
    } cases[] = {
        {BALL_URI, {0, 0, 0}, 120, 2.0, 0.75},
        {BALL_URI ",path=orbit", {0, 0, 0}, 120, 2.0, 0.75},
        {"sim:scene=torus,fps=0,width=81,height=61,orbit=7,orbit_radius=1.3,orbit_height=-0.4", {0, 0, 0}, 7, 1.3, -0.4},
        {"sim:scene=room,fps=0,width=81,height=61,path=orbit,orbit=13.5", {0, 0, 1.0}, 13.5, 1.0, 0.5},
    };
    enum { N = 30 };
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
        pose p[N];
        read_poses(cases[c].uri, p, N);
        for (int k = 0; k < N; k++) {
            double R[9], t[3];
            old_orbit(cases[c].centre, cases[c].turn, cases[c].radius, cases[c].height, (uint64_t)k, R, t);
            if (memcmp(R, p[k].R, sizeof R) || memcmp(t, p[k].t, sizeof t))
                fail_msg("%s frame %d: the pose differs from the original orbit", cases[c].uri, k);
        }
    }
}

static void expect_open_error(const char *uri, const char *needle)
{
    char err[256] = "";
    source *s = source_open(uri, err, sizeof err);
    if (s)
        fail_msg("'%s' opened", uri);
    if (!strstr(err, needle))
        fail_msg("'%s': message '%s' lacks '%s'", uri, err, needle);
}

static void path_errors(void **st)
{
    (void)st;
    expect_open_error("sim:path=spiral", "path=spiral: expected orbit|sphere|turntable|hemisphere|walk");
    expect_open_error("sim:path=sphere,views=0", "views=0");
    expect_open_error("sim:path=sphere,views=x", "views=x");
    expect_open_error("sim:path=turntable,elevations=100", "elevations=100");
    expect_open_error("sim:path=turntable,elevations=10::20", "elevations=10::20");
    expect_open_error("sim:path=turntable,elevations=10:", "elevations=10:");
    expect_open_error("sim:path=turntable,elevations=", "elevations=:");
    expect_open_error("sim:path=turntable,elevations=1:2:3:4:5:6:7:8:9:10:11:12:13:14:15:16:17:18:19:20:21:22:23:24:"
                      "25:26:27:28:29:30:31:32:33",
                      "more than 32");
    expect_open_error("sim:path=turntable,orbit=12.5", "whole number");
    expect_open_error("sim:path=sphere,elevations=0", "elevations does not apply to path=sphere");
    expect_open_error("sim:path=sphere,orbit=10", "orbit does not apply to path=sphere");
    expect_open_error("sim:path=turntable,orbit_height=1", "orbit_height does not apply to path=turntable");
    expect_open_error("sim:views=10", "views does not apply to path=orbit");
    expect_open_error("sim:elevations=0", "elevations does not apply to path=orbit");
    expect_open_error("sim:colour=red", "path, orbit");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(sphere_views),  cmocka_unit_test(sphere_coverage), cmocka_unit_test(turntable),
        cmocka_unit_test(look_at_poles), cmocka_unit_test(orbit_unchanged), cmocka_unit_test(path_errors),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
