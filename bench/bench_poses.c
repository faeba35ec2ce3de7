/* fccmesh-bench poses [--seconds S] [--jitter-ms J]: the cost of the pose keys (drivers/pose.h, source.c).
 *   1. pose matching: frames per second through pose_track_at (a 100 Hz TUM-like trajectory,
 *      slerp) + the mount + a turntable, with 1, 2 and 4 sensors in parallel threads, one
 *      trajectory each. JSON: sensors, fps.
 *   2. poses=stream latency: frames at 30 fps (they arrive at their timestamps), poses at
 *      100 Hz each arriving 0..J ms (uniform jitter, --jitter-ms, default 10) after its timestamp, in order, through the
 *      real pose_live track; the added latency of a frame is how long pose_live_wait held it
 *      (--pose-wait 100). JSON: sensors 1, fps, pose_rate_hz, added_latency_p50_ms / p99 / max,
 *      frames, frames_dropped. Target: p99 <= the pose interval + 5 ms, nothing dropped.
 *      Split into pose_arrival_* (until the first pose at or after the frame's timestamp was
 *      pushed: what a zero-cost implementation would add, set by the rate and the jitter) and
 *      wakeup_* (from that push until the waiting thread had the pose: the implementation). */
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "bench/benchlib.h"
#include "base/clock.h"
#include "drivers/pose.h"

static void sleep_until(uint64_t t)
{
    struct timespec ts = {(time_t)(t / 1000000000ull), (long)(t % 1000000000ull)};
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL))
        ;
}

static void traj(pose_track *t, int seed, double seconds)
{
    memset(t, 0, sizeof *t);
    for (int k = 0; k <= (int)(seconds * 100); k++) {
        double a = 0.7 * k * 0.01 + seed;
        pose_sample s = {1000000000ull + (uint64_t)k * 10000000ull,
                         {cos(a), sin(a), 0.1 * seed},
                         {0, 0, sin(a / 2), cos(a / 2)}};
        pose_track_push(t, &s);
    }
}

typedef struct match_job {
    pose_track t;
    uint64_t frames;
    double checksum;
} match_job;

static void *match_main(void *p)
{
    match_job *j = p;
    frame_pose M, T, P;
    pose_sample ms = {0, {0.1, 0.2, 0.3}, {0, 0.6, 0, 0.8}};
    pose_from_sample(&ms, &M);
    const double axis[3] = {0, 0, 1}, c[3] = {0, 0, 0};
    uint64_t t0 = j->t.s[0].t_ns, t1 = j->t.s[j->t.n - 1].t_ns;
    for (uint64_t t = t0; t <= t1; t += 1000000ull) { /* 1000 "frames" a second of trajectory */
        pose_sample s;
        if (pose_track_at(&j->t, t, 100000000ull, &s) != POSE_OK)
            continue;
        pose_from_sample(&s, &P);
        pose_compose(&P, &M, &P);
        pose_axis_angle(axis, -0.5 * (double)(t - t0) * 1e-9, c, &T);
        pose_compose(&T, &P, &P);
        j->checksum += P.t[0];
        j->frames++;
    }
    return NULL;
}

typedef struct stream_job {
    pose_live *l;
    uint64_t start, end;
    uint64_t rng;
    double jitter_ms;
    uint64_t *pushed_at;   /* [k]: when pose k (timestamp start + k*10 ms) was pushed */
    int n_poses;
} stream_job;

static double urand(uint64_t *x)
{
    *x = *x * 6364136223846793005ull + 1442695040888963407ull;
    return (double)(*x >> 11) / 9007199254740992.0;
}

/* Poses every 10 ms of the clock, each pushed 0..jitter_ms after its time, in order. */
static void *pose_main(void *p)
{
    stream_job *j = p;
    uint64_t last_arrival = 0;
    int k = 0;
    for (uint64_t t = j->start; k < j->n_poses; t += 10000000ull, k++) {
        uint64_t arrival = t + (uint64_t)(urand(&j->rng) * j->jitter_ms * 1e6);
        if (arrival < last_arrival)
            arrival = last_arrival;
        last_arrival = arrival;
        sleep_until(arrival);
        pose_sample s = {t, {0, 0, 0}, {0, 0, 0, 1}};
        uint64_t now = fcc_now_ns();
        pose_live_push(j->l, &s);
        j->pushed_at[k] = now;   /* read after the join */
    }
    return NULL;
}

static int cmp_d(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

int bench_poses(int argc, char **argv)
{
    double seconds = 5, jitter = 10;
    for (int i = 1; i < argc; i++)
        if (!strcmp(argv[i], "--seconds") && i + 1 < argc)
            seconds = atof(argv[++i]);
        else if (!strcmp(argv[i], "--jitter-ms") && i + 1 < argc && atof(argv[i + 1]) >= 0)
            jitter = atof(argv[++i]);
        else {
            fprintf(stderr, "usage: fccmesh-bench poses [--seconds S] [--jitter-ms J]\n");
            return 2;
        }
    static const int NS[] = {1, 2, 4};
    for (int k = 0; k < 3; k++) {
        int n = NS[k];
        match_job jobs[4];
        pthread_t th[4];
        for (int i = 0; i < n; i++) {
            memset(&jobs[i], 0, sizeof jobs[i]);
            traj(&jobs[i].t, i, 60);
        }
        double t0 = fcc_now_s();
        for (int i = 0; i < n; i++)
            pthread_create(&th[i], NULL, match_main, &jobs[i]);
        uint64_t frames = 0;
        double cs = 0;
        for (int i = 0; i < n; i++) {
            pthread_join(th[i], NULL);
            frames += jobs[i].frames;
            cs += jobs[i].checksum;
            pose_track_free(&jobs[i].t);
        }
        double dt = fcc_now_s() - t0;
        printf("{\"bench\":\"poses\",\"test\":\"match\",\"sensors\":%d,\"frames\":%llu,\"seconds\":%.4f,\"fps\":%.0f,"
               "\"checksum\":%.3f}\n",
               n, (unsigned long long)frames, dt, (double)frames / dt, cs);
        fflush(stdout);
    }
    /* the live stream */
    pose_live l;
    if (pose_live_init(&l))
        return 1;
    uint64_t start = fcc_now_ns() + 20000000ull;
    int nf = (int)(seconds * 30);
    stream_job sj = {&l, start, start + (uint64_t)nf * 33333333ull, 42, jitter, NULL, 0};
    sj.n_poses = (int)((sj.end + 50000000ull - start) / 10000000ull) + 1;
    sj.pushed_at = calloc((size_t)sj.n_poses, sizeof *sj.pushed_at);
    pthread_t pt;
    pthread_create(&pt, NULL, pose_main, &sj);
    double *lat = calloc((size_t)nf, sizeof *lat), *ideal = calloc((size_t)nf, sizeof *ideal),
           *over = calloc((size_t)nf, sizeof *over);
    uint64_t *tin = calloc((size_t)nf, sizeof *tin), *tout = calloc((size_t)nf, sizeof *tout);
    int *kk = calloc((size_t)nf, sizeof *kk);
    int dropped = 0, got = 0;
    for (int f = 0; f < nf; f++) {
        uint64_t ts = start + (uint64_t)f * 33333333ull;
        sleep_until(ts);   /* the frame arrives at its timestamp */
        uint64_t t_in = fcc_now_ns();
        pose_sample s;
        int r = pose_live_wait(&l, ts, 100000000ull, t_in + 100000000ull, &s);
        uint64_t t_out = fcc_now_ns();
        if (r != POSE_OK) {
            dropped++;
            continue;
        }
        tin[got] = t_in;
        tout[got] = t_out;
        kk[got] = (int)((ts - start + 9999999ull) / 10000000ull);   /* the first pose at or after ts */
        lat[got++] = (double)(t_out - t_in) * 1e-6;
    }
    pthread_join(pt, NULL);
    /* where the latency comes from: waiting for the bracketing pose to be pushed (the floor,
     * set by the pose rate and the jitter) and the rest (wakeup and scheduling) */
    for (int i = 0; i < got; i++) {
        uint64_t pa = kk[i] < sj.n_poses ? sj.pushed_at[kk[i]] : tin[i];
        uint64_t ready = pa > tin[i] ? pa : tin[i];
        ideal[i] = (double)(ready - tin[i]) * 1e-6;
        over[i] = tout[i] > ready ? (double)(tout[i] - ready) * 1e-6 : 0;
    }
    pose_live_destroy(&l);
    qsort(lat, (size_t)got, sizeof *lat, cmp_d);
    qsort(ideal, (size_t)got, sizeof *ideal, cmp_d);
    qsort(over, (size_t)got, sizeof *over, cmp_d);
#define PCT(a, p) (got ? (a)[(size_t)((p) * (got - 1))] : 0)
    double p50 = PCT(lat, 0.5), p99 = PCT(lat, 0.99), mx = got ? lat[got - 1] : 0;
    printf("{\"bench\":\"poses\",\"test\":\"stream\",\"sensors\":1,\"fps\":30,\"pose_rate_hz\":100,\"jitter_ms\":%g,"
           "\"frames\":%d,\"added_latency_p50_ms\":%.2f,\"added_latency_p99_ms\":%.2f,\"added_latency_max_ms\":%.2f,"
           "\"pose_arrival_p99_ms\":%.2f,\"pose_arrival_max_ms\":%.2f,\"wakeup_p50_ms\":%.3f,\"wakeup_p99_ms\":%.3f,"
           "\"wakeup_max_ms\":%.3f,\"frames_dropped\":%d,\"target_p99_ms\":15}\n",
           jitter, nf, p50, p99, mx, PCT(ideal, 0.99), got ? ideal[got - 1] : 0, PCT(over, 0.5), PCT(over, 0.99),
           got ? over[got - 1] : 0, dropped);
#undef PCT
    free(ideal);
    free(over);
    free(tin);
    free(tout);
    free(kk);
    free(sj.pushed_at);
    free(lat);
    return 0;
}
