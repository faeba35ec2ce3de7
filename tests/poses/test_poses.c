/* Poses for real sensors (drivers/pose.h, the keys every source takes in drivers/source.c):
 *   - a mount composes with the source's pose, checked against Rodrigues' formula on points;
 *   - a non-unit mount quaternion is an error naming the source and the norm;
 *   - TUM parsing: comments and blank lines skipped, bad lines named by line number;
 *   - interpolation (linear + slerp) on an analytic trajectory sampled every 10 ms stays within
 *     1e-9 of the true pose; times outside the samples or in a gap have none;
 *   - poses=FILE: a pose file at the frames' exact timestamps gives bit-identical poses; frames
 *     outside the range and in gaps are dropped and counted, the others kept;
 *   - poses=stream: a frame waits for bracketing poses (pushed from another thread) and is
 *     interpolated; without poses it is dropped after the wait (counted); backwards poses are
 *     dropped and counted;
 *   - turntable: a fixed camera with turntable= gives the orbit's poses and its occupancy;
 *   - two fixed cameras on opposite sides of a ball, each told its mount, fuse into exactly the
 *     occupancy of one camera visiting both positions; moving one mount by 2 cm changes it;
 *   - tum:DIR: a folder in the TUM RGB-D layout written from the simulator (16-bit PNGs through
 *     libpng, depth.txt, groundtruth.txt) fuses exactly like the same frames replayed with their
 *     poses; a corrupt and a missing PNG are counted and skipped; no depth.txt: error at open;
 *   - tum: with fx != fy and cx, cy off centre: every point a patch of pixels updates lies on
 *     that patch's rays under the given intrinsics, its surface at the given depth. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include "drivers/pose.h"
#include "drivers/source.h"
#include <png.h>
#include "drivers/record.h"
#include "grid/grid.h"
#include "grid/integrate.h"
#include "tests/poses/pose_rec.h"

#define SIM "sim:scene=ball,width=32,height=24,fps=1000,orbit=12"

static char g_dir[256];

static void path_in(char *out, size_t n, const char *name) { snprintf(out, n, "%s/%s", g_dir, name); }

static int setup(void **st)
{
    (void)st;
    const char *t = getenv("TMPDIR");
    snprintf(g_dir, sizeof g_dir, "%s/fccmesh-poses-XXXXXX", t && *t ? t : "/tmp");
    return mkdtemp(g_dir) ? 0 : -1;
}

static int teardown(void **st)
{
    (void)st;
    char cmd[400];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", g_dir);
    return system(cmd) == 0 ? 0 : -1;
}

static void write_text(const char *path, const char *text)
{
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    fputs(text, f);
    assert_int_equal(fclose(f), 0);
}

/* Rodrigues: rotation by angle about unit axis n (independent of the quaternion code). */
static void rodrigues(const double n[3], double a, double R[9])
{
    double c = cos(a), s = sin(a), C = 1 - c;
    double x = n[0], y = n[1], z = n[2];
    double M[9] = {c + x * x * C,     x * y * C - z * s, x * z * C + y * s, y * x * C + z * s, c + y * y * C,
                   y * z * C - x * s, z * x * C - y * s, z * y * C + x * s, c + z * z * C};
    memcpy(R, M, sizeof M);
}

static void apply(const double R[9], const double t[3], const double x[3], double y[3])
{
    for (int i = 0; i < 3; i++)
        y[i] = R[3 * i] * x[0] + R[3 * i + 1] * x[1] + R[3 * i + 2] * x[2] + t[i];
}

static void first_frame(const char *uri, frame *f, source **keep)
{
    char err[512];
    source *s = source_open(uri, err, sizeof err);
    if (!s)
        fail_msg("%s: %s", uri, err);
    assert_int_equal(source_next(s, f, 5000), 1);
    *keep = s;
}

static void test_mount_composition(void **st)
{
    (void)st;
    const double n[3] = {0.267261241912424, 0.534522483824849, 0.801783725737273}; /* (1,2,3)/sqrt(14) */
    const double a = 0.7, tm[3] = {0.3, -1.25, 2.5};
    char uri[512];
    snprintf(uri, sizeof uri, "%s,frames=1,name=cam,tx=%.17g,ty=%.17g,tz=%.17g,qx=%.17g,qy=%.17g,qz=%.17g,qw=%.17g", SIM,
             tm[0], tm[1], tm[2], n[0] * sin(a / 2), n[1] * sin(a / 2), n[2] * sin(a / 2), cos(a / 2));
    frame plain, mounted;
    source *s1, *s2;
    first_frame(SIM ",frames=1", &plain, &s1);
    first_frame(uri, &mounted, &s2);
    assert_string_equal(s2->name, "cam");
    double Rm[9];
    rodrigues(n, a, Rm);
    const double xs[3][3] = {{0, 0, 1}, {0.5, -0.25, 2}, {-1, 3, 0.1}};
    for (int k = 0; k < 3; k++) {
        double inner[3], want[3], got[3];
        apply(Rm, tm, xs[k], inner);                               /* mount: camera -> rig */
        apply(plain.pose.R, plain.pose.t, inner, want);            /* source pose: rig -> world */
        apply(mounted.pose.R, mounted.pose.t, xs[k], got);
        for (int i = 0; i < 3; i++)
            assert_true(fabs(got[i] - want[i]) < 1e-12);
    }
    source_close(s1);
    source_close(s2);
}

static void test_mount_quaternion_norm(void **st)
{
    (void)st;
    char err[512];
    source *s = source_open(SIM ",name=left,qx=0,qy=0,qz=0,qw=0.9", err, sizeof err);
    assert_null(s);
    assert_non_null(strstr(err, "left"));
    assert_non_null(strstr(err, "norm 0.9"));
    /* 1e-7 off: accepted */
    s = source_open(SIM ",qw=1.0000001", err, sizeof err);
    assert_non_null(s);
    source_close(s);
    /* a backend's unknown key still fails by name, and the common keys are listed */
    s = source_open(SIM ",txx=1", err, sizeof err);
    assert_null(s);
    assert_non_null(strstr(err, "'txx'"));
    assert_non_null(strstr(err, "poses"));
    /* axis without turntable, a bad axis */
    assert_null(source_open(SIM ",axis=0:0:1", err, sizeof err));
    assert_non_null(strstr(err, "turntable"));
    assert_null(source_open(SIM ",turntable=10,axis=0:0", err, sizeof err));
    assert_non_null(strstr(err, "X:Y:Z"));
}

static void test_tum_parsing(void **st)
{
    (void)st;
    char p[300], err[512];
    path_in(p, sizeof p, "good.txt");
    write_text(p, "# ground truth\n\n  # indented comment\n1.5 1 2 3 0 0 0 1\n"
                  "1.600000001 1 2 3 0 0 0.6 0.8  # trailing comment\n\t2 0 0 0 0 0 0 1\n");
    pose_track t;
    assert_int_equal(pose_tum_load(p, &t, err, sizeof err), 0);
    assert_int_equal(t.n, 3);
    assert_true(t.s[0].t_ns == 1500000000ull);
    assert_true(t.s[1].t_ns == 1600000001ull);
    assert_true(t.s[1].q[2] == 0.6);
    pose_track_free(&t);
    struct {
        const char *text, *want;
    } bad[] = {
        {"# c\n1 0 0 0 0 0 0 1\n2 0 0 0 0 0 1\n", ":3:"},                      /* 7 fields */
        {"1 0 0 0 0 0 0 1\n2 0 0 x 0 0 0 1\n", ":2:"},                        /* not a number */
        {"1 0 0 0 0 0 0 1\n\n0.5 0 0 0 0 0 0 1\n", ":3:"},                    /* backwards */
        {"1 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n", ":2:"},                        /* repeated */
        {"1 0 0 0 0 0 0 2\n", "norm 2"},                                     /* not unit */
        {"-1 0 0 0 0 0 0 1\n", ":1:"},                                       /* negative time */
        {"1 0 0 0 0 0 0 nan\n", ":1:"},
        {"# only comments\n", "no poses"},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        write_text(p, bad[i].text);
        err[0] = 0;
        assert_int_equal(pose_tum_load(p, &t, err, sizeof err), -1);
        if (!strstr(err, bad[i].want))
            fail_msg("case %zu: '%s' lacks '%s'", i, err, bad[i].want);
    }
    assert_int_equal(pose_tum_load("/nonexistent/poses.txt", &t, err, sizeof err), -1);
    assert_non_null(strstr(err, "/nonexistent/poses.txt"));
    /* and through a source URI: the error names the file and the line */
    write_text(p, "1 0 0 0 0 0 0 1\nbogus\n");
    char uri[600];
    snprintf(uri, sizeof uri, "%s,poses=%s", SIM, p);
    assert_null(source_open(uri, err, sizeof err));
    assert_non_null(strstr(err, ":2:"));
}

/* Analytic trajectory: p(t) = p0 + v t, rotation angle w t about a fixed axis after R0. */
static void truth(double t, double p[3], double R[9])
{
    static const double n[3] = {0.48, 0.6, 0.64}; /* unit */
    const double p0[3] = {1, -2, 0.5}, v[3] = {0.3, 0.1, -0.2}, w = 2.5;
    for (int i = 0; i < 3; i++)
        p[i] = p0[i] + v[i] * t;
    double Rn[9], R0[9];
    rodrigues(n, w * t, Rn);
    static const double n0[3] = {0, 0.6, 0.8};
    rodrigues(n0, 1.1, R0);
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            R[3 * i + j] = Rn[3 * i] * R0[j] + Rn[3 * i + 1] * R0[3 + j] + Rn[3 * i + 2] * R0[6 + j];
}

static void test_interpolation(void **st)
{
    (void)st;
    pose_track tr = {0};
    const uint64_t T0 = 1000000000ull, DT = 10000000ull; /* 10 ms */
    for (int k = 0; k <= 100; k++) {
        pose_sample s;
        s.t_ns = T0 + (uint64_t)k * DT;
        double R[9];
        truth((double)(k * DT) * 1e-9, s.p, R);
        pose_R_to_quat(R, s.q);
        assert_int_equal(pose_track_push(&tr, &s), 0);
    }
    uint64_t x = 12345;
    double worst = 0;
    for (int i = 0; i < 1000; i++) {
        x = x * 6364136223846793005ull + 1442695040888963407ull;
        uint64_t t = T0 + (x >> 11) % (100 * DT);
        pose_sample got;
        assert_int_equal(pose_track_at(&tr, t, 100000000ull, &got), POSE_OK);
        frame_pose fp;
        pose_from_sample(&got, &fp);
        double p[3], R[9];
        truth((double)(t - T0) * 1e-9, p, R);
        for (int j = 0; j < 3; j++)
            worst = fmax(worst, fabs(fp.t[j] - p[j]));
        for (int j = 0; j < 9; j++)
            worst = fmax(worst, fabs(fp.R[j] - R[j]));
    }
    assert_true(worst < 1e-9);
    pose_sample o;
    assert_int_equal(pose_track_at(&tr, T0 - 1, 100000000ull, &o), POSE_BEFORE);
    assert_int_equal(pose_track_at(&tr, T0 + 100 * DT + 1, 100000000ull, &o), POSE_AFTER);
    assert_int_equal(pose_track_at(&tr, T0 + 5 * DT + 1, DT - 1, &o), POSE_GAP); /* a 10 ms gap > 9.99 ms */
    assert_int_equal(pose_track_at(&tr, T0 + 5 * DT, DT - 1, &o), POSE_OK);     /* exactly on a sample */
    /* the slerp takes the short way even when the stored quaternions have opposite signs */
    pose_sample a = {0, {0, 0, 0}, {0, 0, 0, 1}}, b = {100, {0, 0, 0}, {0, 0, -sin(0.05), -cos(0.05)}};
    pose_interp(&a, &b, 50, &o);
    assert_true(fabs(fabs(o.q[2]) - sin(0.025)) < 1e-12);
    pose_track_free(&tr);
}

static void test_pose_file(void **st)
{
    (void)st;
    char rec_own[300], rec_bare[300], tum[300], uri[800], err[512];
    path_in(rec_own, sizeof rec_own, "own.fccrec");
    path_in(rec_bare, sizeof rec_bare, "bare.fccrec");
    path_in(tum, sizeof tum, "poses.txt");
    const uint64_t T0 = 5000000000ull, DT = 33333333ull;
    pose_rec_frame fr[10];
    assert_int_equal(pose_rec_make(SIM ",frames=10", 10, T0, DT, 0, rec_own, tum, fr), 0);
    assert_int_equal(pose_rec_make(SIM ",frames=10", 10, T0, DT, 1, rec_bare, NULL, NULL), 0);
    /* exact timestamps: the same poses, bit for bit */
    snprintf(uri, sizeof uri, "replay:%s,rate=0,poses=%s", rec_bare, tum);
    source *s = source_open(uri, err, sizeof err);
    if (!s)
        fail_msg("%s", err);
    frame f;
    for (int k = 0; k < 10; k++) {
        assert_int_equal(source_next(s, &f, 5000), 1);
        assert_memory_equal(&f.pose, &fr[k].pose, sizeof f.pose);
    }
    assert_int_equal(source_next(s, &f, 5000), SOURCE_EOF);
    source_close(s);
    /* a file covering frames 2..8 with frame 5's pose missing (a 67 ms gap) */
    FILE *tf = fopen(tum, "w");
    assert_non_null(tf);
    for (int k = 2; k <= 8; k++) {
        if (k == 5)
            continue;
        char ts[40];
        pose_rec_seconds(fr[k].t_ns, ts, sizeof ts);
        fprintf(tf, "%s %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n", ts, fr[k].pose.t[0], fr[k].pose.t[1],
                fr[k].pose.t[2], fr[k].q[0], fr[k].q[1], fr[k].q[2], fr[k].q[3]);
    }
    assert_int_equal(fclose(tf), 0);
    snprintf(uri, sizeof uri, "replay:%s,rate=0,poses=%s,pose_gap=0.05", rec_bare, tum);
    s = source_open(uri, err, sizeof err);
    assert_non_null(s);
    int got = 0;
    uint64_t seen[10];
    int r;
    while ((r = source_next(s, &f, 5000)) != SOURCE_EOF) {
        if (r == 0)
            continue;
        assert_int_equal(r, 1);
        seen[got++] = f.sequence;
    }
    assert_int_equal(got, 6);   /* 2, 3, 4, 6, 7, 8 */
    assert_true(seen[0] == 2 && seen[1] == 3 && seen[2] == 4 && seen[3] == 6 && seen[4] == 7 && seen[5] == 8);
    assert_true(s->c.no_pose_range == 3);   /* 0, 1, 9 */
    assert_true(s->c.no_pose_gap == 1);     /* 5: between 4 and 6 */
    assert_true(s->c.frames == 6);
    source_close(s);
    /* with the default gap (0.1 s) frames 5 and 6 are interpolated */
    snprintf(uri, sizeof uri, "replay:%s,rate=0,poses=%s", rec_bare, tum);
    s = source_open(uri, err, sizeof err);
    assert_non_null(s);
    got = 0;
    while ((r = source_next(s, &f, 5000)) != SOURCE_EOF)
        if (r == 1) {
            if (f.sequence == 5)
                for (int i = 0; i < 3; i++)  /* on the orbit's chord between frames 4 and 6 */
                    assert_true(fabs(f.pose.t[i] - (fr[4].pose.t[i] + fr[6].pose.t[i]) / 2) < 1e-9);
            got++;
        }
    assert_int_equal(got, 7);
    assert_true(s->c.no_pose_gap == 0 && s->c.no_pose_range == 3);
    source_close(s);
}

typedef struct pusher {
    source *s;
    const pose_rec_frame *fr;
    int n;
} pusher;

static void *push_main(void *p)
{
    pusher *pu = p;
    for (int k = 0; k < pu->n; k++) {
        usleep(2000);
        pose_sample ps = {pu->fr[k].t_ns, {0}, {0}};
        memcpy(ps.p, pu->fr[k].pose.t, sizeof ps.p);
        memcpy(ps.q, pu->fr[k].q, sizeof ps.q);
        source_push_pose(pu->s, &ps);
    }
    return NULL;
}

static void test_pose_stream(void **st)
{
    (void)st;
    char rec_bare[300], uri[800], err[512];
    path_in(rec_bare, sizeof rec_bare, "bare2.fccrec");
    const uint64_t T0 = 7000000000ull, DT = 33333333ull;
    pose_rec_frame fr[6];
    assert_int_equal(pose_rec_make(SIM ",frames=6", 6, T0, DT, 1, rec_bare, NULL, fr), 0);
    snprintf(uri, sizeof uri, "replay:%s,rate=0,poses=stream,name=arm", rec_bare);
    source *s = source_open(uri, err, sizeof err);
    assert_non_null(s);
    assert_true(source_pose_stream(s));
    s->pose_wait_ms = 20000;   /* frames wait for the pusher however slow the machine is */
    pusher pu = {s, fr, 6};
    pthread_t th;
    assert_int_equal(pthread_create(&th, NULL, push_main, &pu), 0);
    frame f;
    for (int k = 0; k < 6; k++) {
        int r;
        while ((r = source_next(s, &f, 1000)) == 0)
            ;
        assert_int_equal(r, 1);
        assert_memory_equal(&f.pose, &fr[k].pose, sizeof f.pose);
    }
    pthread_join(th, NULL);
    assert_true(s->c.poses_received == 6);
    /* backwards and repeated poses: dropped and counted */
    pose_sample old = {fr[2].t_ns, {0, 0, 0}, {0, 0, 0, 1}};
    assert_int_equal(source_push_pose(s, &old), 1);
    assert_int_equal(source_push_pose(s, &old), 1);
    source_close(s);
    /* no poses at all: each frame waits pose_wait_ms, then is dropped and counted */
    s = source_open(uri, err, sizeof err);
    assert_non_null(s);
    s->pose_wait_ms = 5;
    int r;
    while ((r = source_next(s, &f, 1000)) != SOURCE_EOF)
        assert_int_equal(r, 0);
    assert_true(s->c.no_pose_late == 6);
    assert_true(s->c.frames == 0);
    source_close(s);
    /* a plain source takes no pose stream */
    s = source_open(SIM, err, sizeof err);
    pose_sample any = {1, {0, 0, 0}, {0, 0, 0, 1}};
    assert_int_equal(source_push_pose(s, &any), -1);
    source_close(s);
}

static grid_t *fuse(const char *const *uris, int n);
static uint64_t occupancy_diff(const grid_t *a, const grid_t *b);

/* The sim orbit's frame k pose is D^k * P0 for a rotation D about the orbit's axis: a fixed
 * camera at P0 with turntable= turning the other way gives the same poses. */
static void test_turntable(void **st)
{
    (void)st;
    char rec_bare[300], uri[1200], err[512];
    path_in(rec_bare, sizeof rec_bare, "bare3.fccrec");
    const int N = 12;
    const uint64_t T0 = 1000000000ull, DT = 50000000ull; /* 20 fps */
    pose_rec_frame fr[12];
    assert_int_equal(pose_rec_make(SIM ",frames=12", N, T0, DT, 1, rec_bare, NULL, fr), 0);
    /* D = P1 * P0^-1: R_D = R1 R0^T, t_D = t1 - R_D t0 */
    const frame_pose *P0 = &fr[0].pose, *P1 = &fr[1].pose;
    double RD[9], tD[3];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            RD[3 * i + j] = P1->R[3 * i] * P0->R[3 * j] + P1->R[3 * i + 1] * P0->R[3 * j + 1] + P1->R[3 * i + 2] * P0->R[3 * j + 2];
    for (int i = 0; i < 3; i++)
        tD[i] = P1->t[i] - (RD[3 * i] * P0->t[0] + RD[3 * i + 1] * P0->t[1] + RD[3 * i + 2] * P0->t[2]);
    /* axis and angle of R_D */
    double ax[3] = {RD[7] - RD[5], RD[2] - RD[6], RD[3] - RD[1]};
    double s2 = sqrt(ax[0] * ax[0] + ax[1] * ax[1] + ax[2] * ax[2]);
    double ang = atan2(s2 / 2, (RD[0] + RD[4] + RD[8] - 1) / 2);
    for (int i = 0; i < 3; i++)
        ax[i] /= s2;
    /* a point c on the axis: (I - R_D) c = t_D in the plane normal to the axis; pick u, v there */
    double u[3] = {1, 0, 0};
    if (fabs(ax[0]) > 0.9)
        u[0] = 0, u[1] = 1;
    double d = u[0] * ax[0] + u[1] * ax[1] + u[2] * ax[2];
    for (int i = 0; i < 3; i++)
        u[i] -= d * ax[i];
    double nu = sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
    for (int i = 0; i < 3; i++)
        u[i] /= nu;
    double v[3] = {ax[1] * u[2] - ax[2] * u[1], ax[2] * u[0] - ax[0] * u[2], ax[0] * u[1] - ax[1] * u[0]};
    /* in (u, v) coordinates (I - R_D) is [[1-cos, sin], [-sin, 1-cos]] */
    double tu = tD[0] * u[0] + tD[1] * u[1] + tD[2] * u[2], tv = tD[0] * v[0] + tD[1] * v[1] + tD[2] * v[2];
    double a11 = 1 - cos(ang), a12 = sin(ang), det = a11 * a11 + a12 * a12;
    double cu = (a11 * tu - a12 * tv) / det, cv = (a12 * tu + a11 * tv) / det;
    double c[3];
    for (int i = 0; i < 3; i++)
        c[i] = cu * u[i] + cv * v[i];
    double deg_per_s = -ang / ((double)DT * 1e-9) * 180 / 3.14159265358979323846;
    snprintf(uri, sizeof uri,
             "replay:%s,rate=0,tx=%.17g,ty=%.17g,tz=%.17g,qx=%.17g,qy=%.17g,qz=%.17g,qw=%.17g,turntable=%.17g,"
             "axis=%.17g:%.17g:%.17g,axis_point=%.17g:%.17g:%.17g",
             rec_bare, P0->t[0], P0->t[1], P0->t[2], fr[0].q[0], fr[0].q[1], fr[0].q[2], fr[0].q[3], deg_per_s, ax[0],
             ax[1], ax[2], c[0], c[1], c[2]);
    source *s = source_open(uri, err, sizeof err);
    if (!s)
        fail_msg("%s", err);
    frame f;
    double worst = 0;
    for (int k = 0; k < N; k++) {
        assert_int_equal(source_next(s, &f, 5000), 1);
        for (int i = 0; i < 9; i++)
            worst = fmax(worst, fabs(f.pose.R[i] - fr[k].pose.R[i]));
        for (int i = 0; i < 3; i++)
            worst = fmax(worst, fabs(f.pose.t[i] - fr[k].pose.t[i]));
    }
    assert_true(worst < 1e-9);
    source_close(s);
    /* and the scans agree: the turntable's occupancy is the orbit's */
    char own[300], uown[400];
    path_in(own, sizeof own, "orbit3.fccrec");
    assert_int_equal(pose_rec_make(SIM ",frames=12", N, T0, DT, 0, own, NULL, NULL), 0);
    snprintf(uown, sizeof uown, "replay:%s,rate=0", own);
    const char *a[] = {uri}, *b[] = {uown};
    grid_t *ga = fuse(a, 1), *gb = fuse(b, 1);
    assert_true(grid_count_occupied(gb) > 0);
    assert_true(occupancy_diff(ga, gb) == 0);
    grid_free(ga);
    grid_free(gb);
}

/* Integrate every frame of each URI in turn into a fresh grid over the sim ball's volume. */
static grid_t *fuse(const char *const *uris, int n)
{
    char err[512];
    source *sim = source_open(SIM, err, sizeof err);
    assert_non_null(sim);
    assert_true(sim->has_volume);
    lattice_xf xf;
    xf_identity(&xf);
    xf.s = 0.02;
    grid_t *g = grid_new(LATTICE_FCC, &xf);
    int blo[3], bhi[3];
    grid_volume_from_world(g, sim->volume, sim->volume + 3, blo, bhi);
    assert_int_equal(grid_set_volume(g, blo, bhi, NULL), 0);
    integrate_opts o;
    integrate_default_opts(&o, 0.02);
    o.no_return_free = sim->no_return_free;
    source_close(sim);
    integrator *it = integrator_new(&o);
    for (int i = 0; i < n; i++) {
        source *s = source_open(uris[i], err, sizeof err);
        if (!s)
            fail_msg("%s: %s", uris[i], err);
        frame f;
        int r;
        while ((r = source_next(s, &f, 5000)) != SOURCE_EOF) {
            assert_int_equal(r, 1);
            assert_int_equal(integrate_frame(it, g, &f, NULL, NULL, err, sizeof err), 0);
        }
        source_close(s);
    }
    integrator_free(it);
    return g;
}

static uint64_t occupancy_diff(const grid_t *a, const grid_t *b)
{
    int blo[3], bhi[3];
    assert_true(grid_volume(a, blo, bhi));
    int lo[3], dim[3];
    for (int i = 0; i < 3; i++) {
        lo[i] = blo[i] * GRID_B - 2;
        dim[i] = (bhi[i] - blo[i]) * GRID_B + 4;
    }
    size_t n = (size_t)dim[0] * (size_t)dim[1] * (size_t)dim[2];
    uint8_t *oa = malloc(n), *ob = malloc(n);
    assert_non_null(oa);
    assert_non_null(ob);
    grid_gather(a, lo, dim, oa);
    grid_gather(b, lo, dim, ob);
    uint64_t d = 0;
    for (size_t i = 0; i < n; i++)
        d += oa[i] != ob[i];
    free(oa);
    free(ob);
    return d;
}

static void mount_uri(char *out, size_t n, const char *rec, const pose_rec_frame *p, double dx)
{
    snprintf(out, n, "replay:%s,rate=0,tx=%.17g,ty=%.17g,tz=%.17g,qx=%.17g,qy=%.17g,qz=%.17g,qw=%.17g", rec,
             p->pose.t[0] + dx, p->pose.t[1], p->pose.t[2], p->q[0], p->q[1], p->q[2], p->q[3]);
}

static void test_two_mounted_cameras(void **st)
{
    (void)st;
    char ra[300], rb[300], rab[300];
    path_in(ra, sizeof ra, "cam_a.fccrec");
    path_in(rb, sizeof rb, "cam_b.fccrec");
    path_in(rab, sizeof rab, "visits.fccrec");
    pose_rec_frame fr[7];
    const char *sim = SIM ",frames=7"; /* orbit=12: frames 0 and 6 are on opposite sides */
    assert_int_equal(pose_rec_make_some(sim, 7, 1u << 0, 1000000000ull, 0, 1, ra, NULL, fr), 0);
    assert_int_equal(pose_rec_make_some(sim, 7, 1u << 6, 1000000000ull, 0, 1, rb, NULL, NULL), 0);
    assert_int_equal(pose_rec_make_some(sim, 7, 1u << 0 | 1u << 6, 1000000000ull, 0, 0, rab, NULL, NULL), 0);
    /* the views really are opposite */
    double dot = fr[0].pose.R[2] * fr[6].pose.R[2] + fr[0].pose.R[5] * fr[6].pose.R[5] + fr[0].pose.R[8] * fr[6].pose.R[8];
    if (!(dot < -0.5)) /* the orbit looks down at the ball: opposite sides, not anti-parallel axes */
        fail_msg("optical axes not opposite: cos %g", dot);
    char ua[600], ub[600], ub2[600], uab[400];
    mount_uri(ua, sizeof ua, ra, &fr[0], 0);
    mount_uri(ub, sizeof ub, rb, &fr[6], 0);
    mount_uri(ub2, sizeof ub2, rb, &fr[6], 0.02);
    snprintf(uab, sizeof uab, "replay:%s,rate=0", rab);
    const char *two[] = {ua, ub}, *one[] = {uab}, *moved[] = {ua, ub2};
    grid_t *g2 = fuse(two, 2), *g1 = fuse(one, 1), *gm = fuse(moved, 2);
    assert_true(grid_count_occupied(g1) > 0);
    assert_true(occupancy_diff(g1, g2) == 0);
    uint64_t d = occupancy_diff(g1, gm);
    assert_true(d > 100);   /* 2 cm = one lattice unit: a visible shell of points moves */
    grid_free(g1);
    grid_free(g2);
    grid_free(gm);
}

static void write_png16(const char *path, const uint16_t *v, uint32_t w, uint32_t h)
{
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    png_structp p = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
    png_infop info = png_create_info_struct(p);
    assert_non_null(p);
    assert_non_null(info);
    png_init_io(p, f);
    png_set_IHDR(p, info, w, h, 16, PNG_COLOR_TYPE_GRAY, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
                 PNG_FILTER_TYPE_DEFAULT);
    png_write_info(p, info);
    png_set_swap(p);
    for (uint32_t y = 0; y < h; y++)
        png_write_row(p, (png_const_bytep)(v + (size_t)y * w));
    png_write_end(p, NULL);
    png_destroy_write_struct(&p, &info);
    assert_int_equal(fclose(f), 0);
}

static void test_tum_dataset(void **st)
{
    (void)st;
    char dir[300], sub[330], path[400], ref[300], err[512];
    path_in(dir, sizeof dir, "rgbd_dataset_sim");
    snprintf(sub, sizeof sub, "%s/depth", dir);
    assert_int_equal(mkdir(dir, 0755), 0);
    assert_int_equal(mkdir(sub, 0755), 0);
    path_in(ref, sizeof ref, "tum_ref.fccrec");
    /* the simulator at the benchmark's intrinsics (640x480, 525, 319.5, 239.5 are the sim's own
     * defaults only by accident; give them explicitly on both sides) */
    const int N = 6;
    source *sim = source_open(SIM ",frames=6", err, sizeof err);
    assert_non_null(sim);
    record_hints hints = {sim->has_volume, {0}, sim->no_return_free, 1, sim->edge_filter};
    memcpy(hints.volume, sim->volume, sizeof hints.volume);
    record_writer *w = record_writer_open_hints(ref, 0, &hints, err, sizeof err);
    assert_non_null(w);
    snprintf(path, sizeof path, "%s/depth.txt", dir);
    FILE *dt = fopen(path, "w");
    snprintf(path, sizeof path, "%s/groundtruth.txt", dir);
    FILE *gt = fopen(path, "w");
    assert_non_null(dt);
    assert_non_null(gt);
    fprintf(dt, "# depth maps\n# file: 'rgbd_dataset_sim'\n# timestamp filename\n");
    fprintf(gt, "# ground truth trajectory\n# timestamp tx ty tz qx qy qz qw\n");
    frame_intrinsics K = {0, 0, 0, 0};
    for (int k = 0; k < N; k++) {
        frame f;
        assert_int_equal(source_next(sim, &f, 5000), 1);
        assert_int_equal(f.format, FRAME_Z16);
        K = f.K;
        uint64_t t = 1305031102175304000ull + (uint64_t)k * 33333333ull;
        uint16_t *v = malloc((size_t)f.width * f.height * 2);
        float *m = malloc((size_t)f.width * f.height * 4);
        assert_non_null(v);
        assert_non_null(m);
        for (uint32_t y = 0; y < f.height; y++)
            for (uint32_t x = 0; x < f.width; x++) {
                uint16_t mm;
                memcpy(&mm, f.data + (size_t)y * f.stride + 2 * x, 2);
                uint32_t u = (uint32_t)mm * 5u;   /* 5000 per metre */
                v[(size_t)y * f.width + x] = (uint16_t)(u > 65535 ? 0 : u);
                m[(size_t)y * f.width + x] = (float)((double)v[(size_t)y * f.width + x] / 5000.0);
            }
        char ts[40], name[64];
        pose_rec_seconds(t, ts, sizeof ts);
        snprintf(name, sizeof name, "depth/%s.png", ts);
        snprintf(path, sizeof path, "%s/%s", dir, name);
        write_png16(path, v, f.width, f.height);
        fprintf(dt, "%s %s\n", ts, name);
        double q[4];
        pose_R_to_quat(f.pose.R, q);
        fprintf(gt, "%s %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n", ts, f.pose.t[0], f.pose.t[1], f.pose.t[2], q[0], q[1],
                q[2], q[3]);
        frame g = f;
        g.format = FRAME_F32;
        g.stride = f.width * 4;
        g.data = (const uint8_t *)m;
        g.size = (size_t)f.width * f.height * 4;
        g.timestamp_ns = t;
        pose_quat_to_R(q, g.pose.R);
        assert_int_equal(record_writer_write(w, &g, err, sizeof err), 0);
        free(v);
        free(m);
    }
    assert_int_equal(record_writer_close(w, err, sizeof err), 0);
    source_close(sim);
    assert_int_equal(fclose(dt), 0);
    assert_int_equal(fclose(gt), 0);
    char uri[900], uref[400];
    snprintf(uri, sizeof uri, "tum:%s,rate=0,fx=%.17g,fy=%.17g,cx=%.17g,cy=%.17g", dir, K.fx, K.fy, K.cx, K.cy);
    snprintf(uref, sizeof uref, "replay:%s,rate=0", ref);
    const char *a[] = {uri}, *b[] = {uref};
    grid_t *ga = fuse(a, 1), *gb = fuse(b, 1);
    assert_true(grid_count_occupied(gb) > 0);
    assert_true(occupancy_diff(ga, gb) == 0);
    grid_free(ga);
    grid_free(gb);
    /* the benchmark's default intrinsics */
    snprintf(uri, sizeof uri, "tum:%s,rate=0", dir);
    source *s = source_open(uri, err, sizeof err);
    assert_non_null(s);
    frame f;
    assert_int_equal(source_next(s, &f, 5000), 1);
    assert_true(f.K.fx == 525 && f.K.fy == 525 && f.K.cx == 319.5 && f.K.cy == 239.5);
    source_close(s);
    /* a corrupt PNG and a missing one: counted, skipped; the others still come */
    snprintf(path, sizeof path, "%s/depth.txt", dir);
    FILE *d2 = fopen(path, "a");
    assert_non_null(d2);
    fprintf(d2, "1305031102.999 depth/missing.png\n1305031103.000 depth/corrupt.png\n");
    assert_int_equal(fclose(d2), 0);
    snprintf(path, sizeof path, "%s/depth/corrupt.png", dir);
    write_text(path, "\x89PNG\r\n\x1a\nthis is not a png at all");
    s = source_open(uri, err, sizeof err);
    assert_non_null(s);
    int got = 0, r;
    while ((r = source_next(s, &f, 5000)) != SOURCE_EOF) {
        assert_int_equal(r, 1);
        got++;
    }
    assert_int_equal(got, N);
    assert_true(s->c.malformed == 2);
    source_close(s);
    /* no depth.txt: an error at open, naming it */
    char empty[300];
    path_in(empty, sizeof empty, "not_a_dataset");
    assert_int_equal(mkdir(empty, 0755), 0);
    snprintf(uri, sizeof uri, "tum:%s", empty);
    assert_null(source_open(uri, err, sizeof err));
    assert_non_null(strstr(err, "depth.txt"));
}

/* tum: with fx != fy (and cx, cy off the image centre): a patch of pixels at 1 m, fused, puts
 * every point the frames updated on the rays of that patch under the intrinsics given, and
 * its surface at the depth given, moved by the groundtruth pose. Using fx for fy (or cx for
 * cy) moves the points off those rays. */
static void test_tum_intrinsics(void **st)
{
    (void)st;
    const uint32_t W = 80, H = 60;
    const double fx = 70, fy = 95, cx = 37.5, cy = 27.0, depth = 1.0;
    const int u0 = 60, u1 = 66, v0 = 46, v1 = 52; /* the patch, inclusive */
    const double t[3] = {0.05, -0.02, 0.1};       /* camera -> world: a translation */
    char dir[300], sub[330], path[400], err[512];
    path_in(dir, sizeof dir, "rgbd_dataset_fxfy");
    snprintf(sub, sizeof sub, "%s/depth", dir);
    assert_int_equal(mkdir(dir, 0755), 0);
    assert_int_equal(mkdir(sub, 0755), 0);
    uint16_t *img = calloc((size_t)W * H, sizeof *img);
    assert_non_null(img);
    for (int v = v0; v <= v1; v++)
        for (int u = u0; u <= u1; u++)
            img[(size_t)v * W + (size_t)u] = (uint16_t)(depth * 5000);
    snprintf(path, sizeof path, "%s/depth.txt", dir);
    FILE *dt = fopen(path, "w");
    snprintf(path, sizeof path, "%s/groundtruth.txt", dir);
    FILE *gt = fopen(path, "w");
    assert_non_null(dt);
    assert_non_null(gt);
    const int N = 3;
    for (int k = 0; k < N; k++) {
        char ts[40], name[64];
        pose_rec_seconds(1305031102175304000ull + (uint64_t)k * 33333333ull, ts, sizeof ts);
        snprintf(name, sizeof name, "depth/%s.png", ts);
        snprintf(path, sizeof path, "%s/%s", dir, name);
        write_png16(path, img, W, H);
        fprintf(dt, "%s %s\n", ts, name);
        fprintf(gt, "%s %.17g %.17g %.17g 0 0 0 1\n", ts, t[0], t[1], t[2]);
    }
    free(img);
    assert_int_equal(fclose(dt), 0);
    assert_int_equal(fclose(gt), 0);

    lattice_xf xf;
    xf_identity(&xf);
    xf.s = 0.01;
    grid_t *g = grid_new(LATTICE_FCC, &xf);
    grid_set_min_weight(g, 2);
    const double lo[3] = {t[0] - 0.05, t[1] - 0.05, t[2] + 0.05}, hi[3] = {t[0] + 0.4, t[1] + 0.35, t[2] + 1.2};
    int blo[3], bhi[3];
    grid_volume_from_world(g, lo, hi, blo, bhi);
    assert_int_equal(grid_set_volume(g, blo, bhi, NULL), 0);
    integrate_opts o;
    integrate_default_opts(&o, xf.s);
    integrator *it = integrator_new(&o);
    char uri[600];
    snprintf(uri, sizeof uri, "tum:%s,rate=0,fx=%g,fy=%g,cx=%g,cy=%g", dir, fx, fy, cx, cy);
    source *s = source_open(uri, err, sizeof err);
    if (!s)
        fail_msg("%s", err);
    frame f;
    int r, got = 0;
    while ((r = source_next(s, &f, 5000)) != SOURCE_EOF) {
        assert_int_equal(r, 1);
        if (integrate_frame(it, g, &f, NULL, NULL, err, sizeof err))
            fail_msg("%s", err);
        got++;
    }
    assert_int_equal(got, N);
    source_close(s);
    integrator_free(it);
    /* every updated point against the pinhole of the test: camera = world - t */
    uint64_t updated = 0, surface = 0, off_ray = 0;
    double zmin = 1e9, zmax = -1e9;
    for (size_t bi = 0; bi < grid_block_count(g); bi++) {
        const grid_block *b = grid_block_at(g, bi);
        for (int i = 0; i < GRID_B_VOL; i++) {
            int p[3] = {b->b[0] * GRID_B + (i & 15), b->b[1] * GRID_B + ((i >> 4) & 15), b->b[2] * GRID_B + (i >> 8)};
            if (((p[0] + p[1] + p[2]) & 1) || !b->w[i])
                continue;
            double l[3] = {p[0], p[1], p[2]}, w[3];
            xf_to_world(&xf, l, w);
            double c[3] = {w[0] - t[0], w[1] - t[1], w[2] - t[2]};
            double u = fx * c[0] / c[2] + cx, v = fy * c[1] / c[2] + cy;
            updated++;
            /* the integrator takes the nearest pixel: half a pixel around the patch */
            if (!(u > u0 - 0.5 - 1e-3 && u < u1 + 0.5 + 1e-3 && v > v0 - 0.5 - 1e-3 && v < v1 + 0.5 + 1e-3))
                off_ray++;
            if (b->w[i] >= 2 && b->v[i] > 0) { /* observed inside: just behind the surface */
                surface++;
                zmin = c[2] < zmin ? c[2] : zmin;
                zmax = c[2] > zmax ? c[2] : zmax;
            }
        }
    }
    print_message("tum fx %g fy %g: %llu points updated, %llu off the patch's rays, %llu inside at z %.3f .. %.3f\n",
                  fx, fy, (unsigned long long)updated, (unsigned long long)off_ray, (unsigned long long)surface, zmin,
                  zmax);
    assert_true(updated > 500);
    assert_int_equal(off_ray, 0);
    assert_true(surface > 20);
    assert_true(zmin >= depth - 1e-6 && zmax <= depth + o.truncation + 1e-6);
    grid_free(g);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_mount_composition), cmocka_unit_test(test_mount_quaternion_norm),
        cmocka_unit_test(test_tum_parsing),       cmocka_unit_test(test_interpolation),
        cmocka_unit_test(test_pose_file),         cmocka_unit_test(test_pose_stream),
        cmocka_unit_test(test_turntable),         cmocka_unit_test(test_two_mounted_cameras),
        cmocka_unit_test(test_tum_dataset),       cmocka_unit_test(test_tum_intrinsics),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
