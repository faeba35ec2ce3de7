/* The sim floor scene (a 10 x 10 x 3 m apartment, sim/scene.h) and its walk (sim/camera_path.h):
 * distances exact where the nearest surface is known (inside walls, room middles, doorways),
 * the doors passable and only they, and the walk through the source: every eye in free space,
 * walking speed, a closed loop through every room, crossing walls only through doors, the head
 * sweeping. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "drivers/source.h"
#include "sim/camera_path.h"
#include "sim/scene.h"

static const double PI = 3.14159265358979323846;

static void make_floor_scene(sim_scene *sc)
{
    char err[256] = "";
    if (sim_scene_make(sc, "floor", NULL, err, sizeof err))
        fail_msg("floor: %s", err);
}

static double sdf3(const sim_scene *sc, double x, double y, double z)
{
    const double w[3] = {x, y, z};
    return sim_scene_sdf(sc, w, 0);
}

static void expect_sdf(const sim_scene *sc, double x, double y, double z, double want)
{
    double d = sdf3(sc, x, y, z);
    if (fabs(d - want) > 1e-12)
        fail_msg("sdf(%g, %g, %g) = %.15g, want %.15g", x, y, z, d, want);
}

static void floor_sdf(void **st)
{
    (void)st;
    sim_scene sc;
    make_floor_scene(&sc);
    assert_true(sc.n <= SIM_SCENE_MAX_PARTS);
    /* the box of the solids: the outer walls' outside, floor and ceiling slabs */
    const double lo[3] = {-5.1, -5.1, -0.1}, hi[3] = {5.1, 5.1, 3.1};
    for (int a = 0; a < 3; a++) {
        assert_true(fabs(sc.lo[a] - lo[a]) < 1e-12);
        assert_true(fabs(sc.hi[a] - hi[a]) < 1e-12);
    }
    /* inside a wall 10 cm thick, half-way through it: -5 cm exactly (interior walls away from
     * doors and their crossing, the outer walls) */
    const double in_wall[][2] = {{-4.0, 0}, {-1.2, 0}, {1.2, 0}, {4.0, 0}, {0, -4.0}, {0, -1.2}, {0, 1.2},
                                 {0, 4.0}, {5.05, -1.0}, {-5.05, 1.0}, {1.0, 5.05}, {-1.0, -5.05}};
    for (size_t i = 0; i < sizeof in_wall / sizeof in_wall[0]; i++)
        for (double z = 1.0; z <= 2.0; z += 0.5)
            expect_sdf(&sc, in_wall[i][0], in_wall[i][1], z, -0.05);
    /* each room's middle, 0.5 m under the ceiling: nothing closer than the ceiling */
    for (int q = 0; q < 4; q++)
        expect_sdf(&sc, q & 1 ? 2.5 : -2.5, q & 2 ? 2.5 : -2.5, 2.5, 0.5);
    /* a room's middle is free further down too (furniture stays clear of it) */
    for (int q = 0; q < 4; q++)
        for (double z = 1.0; z <= 2.0; z += 0.25)
            assert_true(sdf3(&sc, q & 1 ? 2.5 : -2.5, q & 2 ? 2.5 : -2.5, z) > 0.75);
    /* the doors: at the opening's centre the jambs are 0.45 m away (the lintel 0.6 m above
     * the eye height); through the whole wall thickness and beyond nothing is closer */
    const double door[4][2] = {{2.5, 0}, {-2.5, 0}, {0, 2.5}, {0, -2.5}};
    for (int d = 0; d < 4; d++) {
        int along_x = door[d][1] == 0; /* the wall at y = 0 runs along x */
        for (double z = 0.6; z <= 1.6; z += 0.25)
            expect_sdf(&sc, door[d][0], door[d][1], z, SIM_FLOOR_DOOR_WIDTH / 2);
        expect_sdf(&sc, door[d][0], door[d][1], 1.5, SIM_FLOOR_DOOR_WIDTH / 2);
        for (double t = -0.6; t <= 0.6; t += 0.01) { /* across the wall, at eye height */
            double x = door[d][0] + (along_x ? 0 : t), y = door[d][1] + (along_x ? t : 0);
            if (sdf3(&sc, x, y, 1.5) < SIM_FLOOR_DOOR_WIDTH / 2 - 1e-12)
                fail_msg("door %d blocked at offset %g: sdf %g", d, t, sdf3(&sc, x, y, 1.5));
        }
        /* and only the opening: the wall beside it and the lintel over it are solid */
        for (int side = -1; side <= 1; side += 2) {
            double off = side * (SIM_FLOOR_DOOR_WIDTH / 2 + 0.1);
            double x = door[d][0] + (along_x ? off : 0), y = door[d][1] + (along_x ? 0 : off);
            expect_sdf(&sc, x, y, 1.0, -0.05);
        }
        expect_sdf(&sc, door[d][0], door[d][1], (SIM_FLOOR_DOOR_HEIGHT + 3) / 2, -0.05);
    }
    /* the floor slab and the ceiling slab */
    expect_sdf(&sc, 0.7, 0.7, -0.05, -0.05);
    expect_sdf(&sc, 0.7, 0.7, 3.05, -0.05);
    /* the union is a lower bound of each part's exact distance and equals the least of them */
    for (int i = 0; i < 2000; i++) {
        double w[3] = {-5.5 + 11.0 * ((i * 37) % 1000) / 1000.0, -5.5 + 11.0 * ((i * 91) % 997) / 997.0,
                       -0.2 + 3.4 * ((i * 13) % 101) / 101.0};
        double d = sim_scene_sdf(&sc, w, 0), best = INFINITY;
        for (int p = 0; p < sc.n; p++) {
            sim_scene one = sc;
            one.n = 1;
            one.part[0] = sc.part[p];
            best = fmin(best, sim_scene_sdf(&one, w, 0));
        }
        assert_true(d == best);
    }
}

typedef struct pose {
    double R[9], t[3];
} pose;

enum { LOOP = SIM_WALK_FLOOR_TURN };

static int room_of(const double e[3])
{
    return (e[0] > 0) | (e[1] > 0) << 1;
}

static void floor_walk(void **st)
{
    (void)st;
    static pose p[LOOP + 1];
    char err[256] = "";
    /* orbit not given: the floor's walking-speed default */
    source *s = source_open("sim:scene=floor,fps=0,width=16,height=12,path=walk", err, sizeof err);
    if (!s)
        fail_msg("open: %s", err);
    assert_int_equal(source_start(s), 0);
    for (int i = 0; i <= LOOP; i++) {
        frame f;
        assert_int_equal(source_next(s, &f, -1), 1);
        memcpy(p[i].R, f.pose.R, sizeof p[i].R);
        memcpy(p[i].t, f.pose.t, sizeof p[i].t);
    }
    source_close(s);
    sim_scene sc;
    make_floor_scene(&sc);
    assert_memory_equal(p[LOOP].t, p[0].t, sizeof p[0].t); /* one loop, closed */
    const double L = 8 * (sc.walk_half - sc.walk_corner) + 2 * PI * sc.walk_corner;
    int visits[4] = {0, 0, 0, 0}, crossings = 0;
    double yaw_lo = INFINITY, yaw_hi = -INFINITY;
    for (int k = 0; k < LOOP; k++) {
        const double *e = p[k].t, *n = p[k + 1].t;
        double d = sim_scene_sdf(&sc, e, 0);
        if (!(d > 0.3))
            fail_msg("frame %d: eye (%g, %g, %g) only %g m from a surface", k, e[0], e[1], e[2], d);
        double mid[3] = {(e[0] + n[0]) / 2, (e[1] + n[1]) / 2, (e[2] + n[2]) / 2};
        assert_true(sim_scene_sdf(&sc, mid, 0) > 0.3);
        /* walking speed: ~1 m/s at 30 fps */
        double step = hypot(n[0] - e[0], n[1] - e[1]);
        if (step * 30 < 0.9 || step * 30 > 1.1)
            fail_msg("frame %d: %g m/s at 30 fps", k, step * 30);
        assert_true(step <= L / LOOP + 1e-9);
        visits[room_of(e)]++;
        if (room_of(n) != room_of(e)) { /* a crossing: through a door's opening */
            crossings++;
            double along = fabs(e[0] - n[0]) > fabs(e[1] - n[1]) ? fabs(mid[1]) : fabs(mid[0]);
            if (fabs(along - 2.5) > SIM_FLOOR_DOOR_WIDTH / 2 - 0.3)
                fail_msg("frame %d: crosses a wall %g m from the door's centre", k, along - 2.5);
        }
        /* the view: 20 degrees down, turned from the heading by a sweeping yaw */
        double fw[3] = {p[k].R[2], p[k].R[5], p[k].R[8]};
        assert_true(fabs(fw[2] + sin(20 * PI / 180)) < 1e-9);
        double head[2] = {(n[0] - e[0]) / step, (n[1] - e[1]) / step};
        double yaw = atan2(head[0] * fw[1] - head[1] * fw[0], head[0] * fw[0] + head[1] * fw[1]) * 180 / PI;
        yaw_lo = fmin(yaw_lo, yaw), yaw_hi = fmax(yaw_hi, yaw);
    }
    for (int r = 0; r < 4; r++) /* every room, each for a good share of the loop */
        if (visits[r] < LOOP / 8)
            fail_msg("room %d: %d frames of %d", r, visits[r], LOOP);
    assert_int_equal(crossings, 4); /* every door once */
    /* looking around: the yaw sweeps 30 +- 40 degrees (the chord heading is a few tenths off) */
    if (yaw_lo > -5 || yaw_hi < 65)
        fail_msg("yaw only from %g to %g degrees", yaw_lo, yaw_hi);
}

static void floor_options(void **st)
{
    (void)st;
    char err[256] = "";
    source *s = source_open("sim:scene=floor,fps=0,width=16,height=12,path=walk,orbit=100", err, sizeof err);
    assert_non_null(s);
    source_close(s);
    /* a working volume around the apartment, and the walk refused elsewhere */
    s = source_open("sim:scene=floor,fps=0,width=16,height=12", err, sizeof err);
    assert_non_null(s);
    assert_true(s->has_volume && s->volume[0] < -5.1 && s->volume[3] > 5.1 && s->volume[5] > 3.1);
    source_close(s);
    assert_null(source_open("sim:scene=torus,path=walk", err, sizeof err));
    assert_non_null(strstr(err, "scene=room or floor only"));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(floor_sdf),
        cmocka_unit_test(floor_walk),
        cmocka_unit_test(floor_options),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
