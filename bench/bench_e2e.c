/* fccmesh-bench e2e: frame-in -> delta-applied-at-client latency through the real daemon.
 * The simulated 30 fps depth camera orbiting the moving scene is first rendered once into a
 * recording (drivers/record.h) with the sensor's nominal clock (frame i at i/30 s); the daemon
 * (fccmeshd next to this binary) then runs on replay:FILE,rate=1, so a frame arrives as from a
 * real sensor and rendering it costs the measured host nothing (--source live: the daemon
 * renders the sim itself, as before). 1, 8 and 32 libfccmesh clients connect over a Unix
 * socket, each in its own process as deployed clients would be (--client-mode single: all in
 * one thread of the bench process); each records (seq, CLOCK_MONOTONIC apply time) and these
 * are matched with the daemon's per-delta frame arrival times (FCCMESHD_LATENCY_LOG). Then a
 * fresh client takes a snapshot: its wire bytes over the mesh's triangles is
 * bytes_per_triangle (the coding negotiated: diff when offered, whose snapshot records are self-contained), beside the fixed layouts it is
 * compared with (voxblox: 18 B/triangle, nvblox: float32 xyz + int32 idx).
 *   fccmesh-bench e2e [--frames N] [--clients 1,8,32] [--width W --height H]
 *                     [--source replay|live] [--client-mode fork|single]
 *                     [--coding all|raw|meshopt|zstd|delta|diff] [--client-nice N] [--hold-steps N]
 *                     [--start-delay S]
 * stream_bytes_per_triangle is client 0's bytes over the whole stream per final triangle;
 * --hold-steps is passed to the daemon (default: the daemon's own default).
 * --start-delay (replay only, default 1.5 s): the replay's first frame comes that long after
 * the daemon starts (replay:...,delay=S), so every client is connected and has its (empty)
 * snapshot before the stream begins, as a scanner's viewers would be; 0: frames from the start,
 * and a client still connecting counts its snapshot of the first deltas as their latency.
 * With forked clients, cpu_busy_first_s and cpu_busy are the share of the machine's cores the
 * daemon and the clients kept busy in the stream's first second and over the whole stream
 * (/proc CPU times; near 1: the latencies are queueing for CPU on this machine).
 */
#include <errno.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>
#include "drivers/record.h"
#include "base/clock.h"
#include "drivers/source.h"
#include "proto/client.h"

typedef struct applied { uint64_t seq, t, bytes_in; } applied;
typedef struct cl { fccmesh_client *c; applied *a; size_t n, cap; } cl;

static void on_delta(void *u, uint64_t epoch, uint64_t seq, size_t nb)
{
    cl *x = u;
    (void)epoch;
    (void)nb;
    if (x->n == x->cap) {
        x->cap = x->cap ? 2 * x->cap : 256;
        x->a = realloc(x->a, x->cap * sizeof *x->a);
    }
    fccmesh_counters k = {0};
    if (x->c)
        fccmesh_get_counters(x->c, &k);
    x->a[x->n++] = (applied){seq, fcc_now_ns(), k.bytes_in};
}

static int cmp_d(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static int client_nice;        /* --client-nice: the client processes' niceness */
static uint32_t client_codings = FCCMESH_CODINGS_ALL; /* --coding: the codings the clients offer (all by default; the daemon picks diff) */
static const char *coding_name = "all";
static int hold_steps = -1;    /* --hold-steps for the daemon; -1: its default */
static double start_delay = 1.5; /* --start-delay: seconds before the replay's first frame */

/* Render the sim once into rec (frames stamped with the sensor clock, i/30 s). */
static int record_sim(const char *rec, int frames, int w, int h, double *seconds)
{
    char uri[256], err[256];
    snprintf(uri, sizeof uri, "sim:scene=moving,mode=depth,fps=0,frames=%d,width=%d,height=%d", frames, w, h);
    uint64_t t0 = fcc_now_ns();
    source *src = source_open(uri, err, sizeof err);
    if (!src || source_start(src)) {
        fprintf(stderr, "bench e2e: %s: %s\n", uri, src ? src->err : err);
        source_close(src);
        return -1;
    }
    record_hints hints = {0};
    hints.has_volume = src->has_volume;
    memcpy(hints.volume, src->volume, sizeof hints.volume);
    hints.no_return_free = src->no_return_free;
    hints.has_edge_filter = 1;
    hints.edge_filter = src->edge_filter;
    record_writer *wr = record_writer_open_hints(rec, 1, &hints, err, sizeof err);
    if (!wr) {
        fprintf(stderr, "bench e2e: %s\n", err);
        source_close(src);
        return -1;
    }
    int n = 0, rc = 0;
    frame f;
    while (n < frames) {
        int r = source_next(src, &f, 5000);
        if (r == 0)
            continue;
        if (r < 0) {
            if (r != SOURCE_EOF) {
                fprintf(stderr, "bench e2e: %s\n", src->err);
                rc = -1;
            }
            break;
        }
        f.timestamp_ns = (uint64_t)((double)n * 1e9 / 30.0);
        if (record_writer_write(wr, &f, err, sizeof err)) {
            fprintf(stderr, "bench e2e: %s\n", err);
            rc = -1;
            break;
        }
        n++;
    }
    source_close(src);
    if (record_writer_close(wr, err, sizeof err)) {
        fprintf(stderr, "bench e2e: %s\n", err);
        rc = -1;
    }
    *seconds = (double)(fcc_now_ns() - t0) / 1e9;
    return rc;
}

static int connect_retry(const char *addr, fccmesh_options *o, fccmesh_client **out)
{
    int rc = -1;
    for (int t = 0; t < 200 && rc < 0; t++) {
        rc = fccmesh_connect(addr, o, out);
        if (rc < 0)
            usleep(20000);
    }
    if (rc < 0)
        fprintf(stderr, "bench e2e: cannot connect: %s\n", proto_strerror(rc));
    return rc;
}

/* A client process: apply the stream until the daemon says BYE (or deadline), then write
 * the byte count and the (seq, applied time) pairs to out. */
static int client_proc(const char *addr, const char *out, uint64_t deadline)
{
    cl c;
    memset(&c, 0, sizeof c);
    fccmesh_options o;
    memset(&o, 0, sizeof o);
    o.codings = client_codings;
    o.cb.on_delta = on_delta;
    o.cb.user = &c;
    if (connect_retry(addr, &o, &c.c) < 0)
        return 1;
    while (fcc_now_ns() < deadline && fccmesh_poll(c.c, 100) >= 0)
        ;
    fccmesh_counters k;
    fccmesh_get_counters(c.c, &k);
    fccmesh_close(c.c);
    FILE *f = fopen(out, "wb");
    if (!f)
        return 1;
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    uint64_t cpu_us = (uint64_t)(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) * 1000000u +
                      (uint64_t)(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec);
    uint64_t hdr[4] = {k.bytes_in, c.n, cpu_us, (uint64_t)ru.ru_minflt};
    int ok = fwrite(hdr, sizeof hdr, 1, f) == 1 && (c.n == 0 || fwrite(c.a, sizeof *c.a, c.n, f) == c.n);
    ok = fclose(f) == 0 && ok;
    free(c.a);
    return ok ? 0 : 1;
}

static int read_client(const char *path, cl *c, uint64_t *bytes_in, uint64_t *cpu_us, uint64_t *faults)
{
    FILE *f = fopen(path, "rb");
    uint64_t hdr[4];
    if (!f || fread(hdr, sizeof hdr, 1, f) != 1 || hdr[1] > (1u << 24)) {
        if (f)
            fclose(f);
        return -1;
    }
    c->n = c->cap = hdr[1];
    c->a = malloc((c->n ? c->n : 1) * sizeof *c->a);
    int ok = c->a && fread(c->a, sizeof *c->a, c->n, f) == c->n;
    fclose(f);
    *bytes_in = hdr[0];
    *cpu_us = hdr[2];
    *faults = hdr[3];
    return ok ? 0 : -1;
}


/* One run of run_one: its folder, addresses and what the stages hand on. */
typedef struct e2e_run {
    char dir[64], sock[256], lat[256], addr[300];
    int nclients, frames, w, h, forked;
    const char *rec;
    cl *c;                    /* the clients' (seq, apply time) samples */
    pid_t *kids;              /* forked client processes */
    uint64_t end;             /* the stream is over three seconds after this */
    uint64_t t_start;         /* when the daemon was started */
    pid_t daemon;
    double busy[2];           /* forked: share of the machine's cores busy (daemon and clients)
                               * in the stream's first second, and over the whole stream; -1 unknown */
    int failed;
} e2e_run;

/* The daemon on the replay (or live sim) source, its latency log in the run's folder. */
static pid_t spawn_daemon(const e2e_run *r, const char *daemon_bin)
{
    char src[512];
    if (r->rec)
        snprintf(src, sizeof src, start_delay > 0 ? "replay:%s,rate=1,delay=%g" : "replay:%s,rate=1", r->rec,
                 start_delay);
    else
        snprintf(src, sizeof src, "sim:scene=moving,mode=depth,fps=30,frames=%d,width=%d,height=%d", r->frames, r->w,
                 r->h);
    pid_t pid = fork();
    if (pid == 0) {
        setenv("FCCMESHD_LATENCY_LOG", r->lat, 1);
        char l2[300];
        snprintf(l2, sizeof l2, "unix:%s", r->sock);
        if (!freopen("/dev/null", "w", stderr))
            _exit(127);
        char hs[16];
        snprintf(hs, sizeof hs, "%d", hold_steps);
        if (hold_steps >= 0)
            execl(daemon_bin, daemon_bin, "--source", src, "--listen", l2, "--spacing", "0.02", "--stats-interval", "0",
                  "--log-level", "error", "--hold-steps", hs, (char *)NULL);
        else
            execl(daemon_bin, daemon_bin, "--source", src, "--listen", l2, "--spacing", "0.02", "--stats-interval", "0",
                  "--log-level", "error", (char *)NULL);
        _exit(127);
    }
    return pid;
}

/* CPU seconds (user + system) process pid has used so far, from /proc; -1 if unknown. */
static double proc_cpu_s(pid_t pid)
{
    char path[64];
    snprintf(path, sizeof path, "/proc/%d/stat", (int)pid);
    FILE *f = fopen(path, "r");
    if (!f)
        return -1;
    char buf[1024];
    size_t n = fread(buf, 1, sizeof buf - 1, f);
    fclose(f);
    buf[n] = 0;
    const char *p = strrchr(buf, ')'); /* (comm may hold spaces) */
    unsigned long long ut, st;
    if (!p || sscanf(p + 1, " %*c %*d %*d %*d %*d %*d %*u %*u %*u %*u %*u %llu %llu", &ut, &st) != 2)
        return -1;
    return (double)(ut + st) / (double)sysconf(_SC_CLK_TCK);
}

/* CPU seconds of the daemon and the forked clients together; -1 if any is unknown. */
static double run_cpu_s(const e2e_run *r)
{
    double s = proc_cpu_s(r->daemon);
    for (int i = 0; i < r->nclients && s >= 0; i++) {
        double c = proc_cpu_s(r->kids[i]);
        s = c < 0 ? -1 : s + c;
    }
    return s;
}

/* The clients: forked processes (which write their samples when the daemon says BYE), or all
 * polled here until the stream has been over for three seconds. Forked, the CPU the daemon
 * and the clients use is sampled at the stream's start, one second in and at its end (busy). */
static void run_clients(e2e_run *r)
{
    if (r->forked) {
        for (int i = 0; i < r->nclients; i++) {
            char out[300];
            snprintf(out, sizeof out, "%s/client-%d.bin", r->dir, i);
            fflush(stdout);
            r->kids[i] = fork();
            if (r->kids[i] == 0) {
                if (client_nice && nice(client_nice) == -1 && errno)
                    _exit(1);
                _exit(client_proc(r->addr, out, r->end + 30000000000ull));
            }
        }
        const double cores = (double)sysconf(_SC_NPROCESSORS_ONLN), len = r->frames / 30.0;
        const uint64_t t0 = r->t_start + (uint64_t)((r->rec ? start_delay : 0) * 1e9);
        const uint64_t at[3] = {t0, t0 + 1000000000ull, t0 + (uint64_t)(len * 1e9)};
        double cpu[3] = {-1, -1, -1};
        for (int k = 0; fcc_now_ns() < r->end;) {
            uint64_t now = fcc_now_ns();
            if (k < 3 && now >= at[k])
                cpu[k++] = run_cpu_s(r);
            uint64_t next = k < 3 ? at[k] : r->end;
            usleep(next > now && next - now < 50000000ull ? (useconds_t)((next - now) / 1000) : 50000);
        }
        r->busy[0] = cpu[0] >= 0 && cpu[1] >= 0 ? (cpu[1] - cpu[0]) / cores : -1;
        r->busy[1] = cpu[0] >= 0 && cpu[2] >= 0 && len > 0 ? (cpu[2] - cpu[0]) / (cores * len) : -1;
        return;
    }
    fccmesh_options o;
    memset(&o, 0, sizeof o);
    o.codings = client_codings;
    o.cb.on_delta = on_delta;
    for (int i = 0; i < r->nclients && !r->failed; i++) {
        o.cb.user = &r->c[i];
        r->failed = connect_retry(r->addr, &o, &r->c[i].c) < 0;
    }
    struct pollfd *pf = calloc((size_t)r->nclients, sizeof *pf);
    while (!r->failed && fcc_now_ns() < r->end) {
        for (int i = 0; i < r->nclients; i++)
            pf[i] = (struct pollfd){.fd = fccmesh_fd(r->c[i].c), .events = POLLIN};
        if (poll(pf, (nfds_t)r->nclients, 50) < 0 && errno != EINTR)
            break;
        for (int i = 0; i < r->nclients; i++)
            if (pf[i].revents)
                fccmesh_poll(r->c[i].c, 0);
    }
    free(pf);
}

/* A fresh client's snapshot: wire bytes per triangle (and the triangles in *tris). */
static double snapshot_bytes_per_triangle(const e2e_run *r, uint64_t *tris)
{
    fccmesh_client *f = NULL;
    fccmesh_options fo;
    memset(&fo, 0, sizeof fo);
    fo.codings = client_codings;
    double bpt = 0;
    *tris = 0;
    if (!r->failed && fccmesh_connect(r->addr, &fo, &f) >= 0 && fccmesh_wait_live(f, 10000) >= 0) {
        fccmesh_counters k;
        fccmesh_get_counters(f, &k);
        *tris = mesh_store_triangles(fccmesh_store(f));
        bpt = *tris ? (double)k.bytes_in / (double)*tris : 0;
    }
    fccmesh_close(f);
    return bpt;
}

/* Forked clients: wait for each and read its samples; client 0's stream bytes in *bytes0. */
static void collect_clients(e2e_run *r, uint64_t *bytes0, uint64_t *cpu_us, uint64_t *faults)
{
    for (int i = 0; i < r->nclients; i++) {
        int cs;
        char out[300];
        snprintf(out, sizeof out, "%s/client-%d.bin", r->dir, i);
        uint64_t b = 0, cu = 0, fl = 0;
        if (waitpid(r->kids[i], &cs, 0) < 0 || !WIFEXITED(cs) || WEXITSTATUS(cs) ||
            read_client(out, &r->c[i], &b, &cu, &fl)) {
            fprintf(stderr, "bench e2e: client process %d failed\n", i);
            r->failed = 1;
        }
        if (i == 0)
            *bytes0 = b;
        *cpu_us += cu;
        *faults += fl;
        unlink(out);
    }
}

typedef struct e2e_latency { size_t n; double p50, p99, max, p99_after_1s; } e2e_latency;

/* Match the daemon's per-seq arrival times with the clients' apply times (the clients are
 * closed and their samples freed on the way). */
static e2e_latency match_latency(e2e_run *r)
{
    size_t nlat = 0, cap = 1024, nsteady = 0;
    double *ms = malloc(cap * sizeof *ms), *steady = malloc(cap * sizeof *steady);
    FILE *lf = fopen(r->lat, "r");
    unsigned long long seq, tin, tpub;
    uint64_t *tin_of = calloc(1u << 20, sizeof *tin_of), *tpub_of = calloc(1u << 20, sizeof *tpub_of);
    if (!tin_of || !tpub_of || !ms || !steady) {
        fprintf(stderr, "bench e2e: out of memory matching the samples\n");
        exit(1);
    }
    while (lf && fscanf(lf, "%llu %llu %llu", &seq, &tin, &tpub) == 3)
        if (seq < (1u << 20))
            tin_of[seq] = tin, tpub_of[seq] = tpub;
    if (lf)
        fclose(lf);
    /* FCCMESH_BENCH_E2E_DUMP=FILE: every sample as "clients client seq ms bytes_in pub_ms"
     * (appended; pub_ms: frame in to the daemon's publishing of the delta) */
    const char *dump = getenv("FCCMESH_BENCH_E2E_DUMP");
    FILE *df = dump && *dump ? fopen(dump, "a") : NULL;
    for (int i = 0; i < r->nclients; i++) {
        cl *c = &r->c[i];
        for (size_t j = 0; j < c->n; j++) {
            applied a = c->a[j];
            if (a.seq >= (1u << 20) || !tin_of[a.seq])
                continue;
            if (df)
                fprintf(df, "%d %d %llu %.3f %llu %.3f\n", r->nclients, i, (unsigned long long)a.seq,
                        (double)(a.t - tin_of[a.seq]) / 1e6, (unsigned long long)a.bytes_in,
                        (double)(tpub_of[a.seq] - tin_of[a.seq]) / 1e6);
            if (nlat == cap) {
                cap *= 2;
                ms = realloc(ms, cap * sizeof *ms);
                steady = realloc(steady, cap * sizeof *steady);
            }
            ms[nlat++] = (double)(a.t - tin_of[a.seq]) / 1e6;
            if (a.seq > 30) /* after the first second: the volume no longer changes everywhere */
                steady[nsteady++] = ms[nlat - 1];
        }
        fccmesh_close(c->c);
        free(c->a);
    }
    if (df)
        fclose(df);
    qsort(ms, nlat, sizeof *ms, cmp_d);
    qsort(steady, nsteady, sizeof *steady, cmp_d);
    e2e_latency L = {.n = nlat,
                     .p50 = nlat ? ms[nlat / 2] : -1,
                     .p99 = nlat ? ms[(size_t)((double)(nlat - 1) * 0.99)] : -1,
                     .max = nlat ? ms[nlat - 1] : -1,
                     .p99_after_1s = nsteady ? steady[(size_t)((double)(nsteady - 1) * 0.99)] : -1};
    free(ms);
    free(steady);
    free(tin_of);
    free(tpub_of);
    return L;
}

static int run_one(const char *daemon_bin, int nclients, int frames, int w, int h, const char *rec, int forked)
{
    e2e_run r = {.nclients = nclients, .frames = frames, .w = w, .h = h, .forked = forked, .rec = rec};
    snprintf(r.dir, sizeof r.dir, "/tmp/fccmesh-bench-e2e-XXXXXX");
    if (!mkdtemp(r.dir))
        return -1;
    snprintf(r.sock, sizeof r.sock, "%s/d.sock", r.dir);
    snprintf(r.lat, sizeof r.lat, "%s/latency.txt", r.dir);
    snprintf(r.addr, sizeof r.addr, "unix:%s", r.sock);
    r.t_start = fcc_now_ns();
    r.busy[0] = r.busy[1] = -1;
    pid_t pid = r.daemon = spawn_daemon(&r, daemon_bin);
    r.c = calloc((size_t)nclients, sizeof *r.c);
    r.kids = calloc((size_t)nclients, sizeof *r.kids);
    r.end = fcc_now_ns() + (uint64_t)((frames / 30.0 + (rec ? start_delay : 0)) * 1e9) + 3000000000ull;
    run_clients(&r);
    uint64_t tris;
    double bpt = snapshot_bytes_per_triangle(&r, &tris);
    uint64_t bytes0 = 0;
    if (!forked && !r.failed) {
        fccmesh_counters k0;
        fccmesh_get_counters(r.c[0].c, &k0);
        bytes0 = k0.bytes_in;
    }
    kill(pid, SIGTERM); /* BYE to every client: the client processes write their results */
    int st;
    struct rusage dru;
    memset(&dru, 0, sizeof dru);
    wait4(pid, &st, 0, &dru);
    double daemon_cpu = (double)(dru.ru_utime.tv_sec + dru.ru_stime.tv_sec) +
                        (double)(dru.ru_utime.tv_usec + dru.ru_stime.tv_usec) / 1e6;
    uint64_t client_cpu_us = 0, client_faults = 0;
    if (forked)
        collect_clients(&r, &bytes0, &client_cpu_us, &client_faults);
    e2e_latency L = match_latency(&r);
    if (!r.failed)
        printf("{\"bench\":\"e2e\",\"clients\":%d,\"source\":\"%s\",\"client_mode\":\"%s\",\"coding\":\"%s\",\"frames\":%d,\"width\":%d,"
               "\"height\":%d,\"samples\":%zu,\"p50_ms\":%.3f,\"p99_ms\":%.3f,\"max_ms\":%.3f,\"p99_ms_after_1s\":%.3f,"
               "\"bytes_per_triangle\":%.3f,\"triangles\":%llu,"
               "\"voxblox_bytes_per_triangle\":18,\"nvblox_bytes_per_triangle_min\":%.1f,"
               "\"stream_bytes_client0\":%llu,\"stream_bytes_per_triangle\":%.1f,\"hold_steps\":%d,\"daemon_cpu_ms_per_frame\":%.2f,"
               "\"client_cpu_ms_per_frame\":%.3f,\"daemon_faults_per_frame\":%.1f,\"client_faults_per_frame\":%.1f,\"client_nice\":%d,\"start_delay_s\":%g,\"cpu_busy_first_s\":%.3f,\"cpu_busy\":%.3f,\"daemon_exit\":%d}\n",
               nclients, rec ? "replay" : "live", forked ? "fork" : "single", coding_name, frames, w, h, L.n, L.p50,
               L.p99, L.max, L.p99_after_1s, bpt, (unsigned long long)tris,
               /* nvblox: float32 xyz per vertex + int32 index per corner; a closed mesh has ~V = T/2 */
               (12.0 * 0.5 + 12.0), (unsigned long long)bytes0, tris ? (double)bytes0 / (double)tris : -1.0, hold_steps,
               daemon_cpu * 1e3 / frames,
               forked ? (double)client_cpu_us / 1e3 / nclients / frames : -1.0, (double)dru.ru_minflt / frames,
               forked ? (double)client_faults / nclients / frames : -1.0, forked ? client_nice : 0,
               rec ? start_delay : 0.0, r.busy[0], r.busy[1], WIFEXITED(st) ? WEXITSTATUS(st) : -1);
    fflush(stdout);
    free(r.kids);
    free(r.c);
    unlink(r.lat);
    unlink(r.sock);
    rmdir(r.dir);
    return r.failed ? -1 : 0;
}

int bench_e2e(int argc, char **argv)
{
    int frames = 150, w = 320, h = 240, live = 0, forked = 1;
    char clients[64] = "1,8,32";
    for (int i = 1; i < argc; i += 2) {
        if (i + 1 >= argc) {
            fprintf(stderr, "bench e2e: %s needs a value\n", argv[i]);
            return 2;
        }
        if (!strcmp(argv[i], "--frames"))
            frames = atoi(argv[i + 1]);
        else if (!strcmp(argv[i], "--clients"))
            snprintf(clients, sizeof clients, "%s", argv[i + 1]);
        else if (!strcmp(argv[i], "--width"))
            w = atoi(argv[i + 1]);
        else if (!strcmp(argv[i], "--height"))
            h = atoi(argv[i + 1]);
        else if (!strcmp(argv[i], "--coding") && (!strcmp(argv[i + 1], "all") || !strcmp(argv[i + 1], "raw") ||
                                                   !strcmp(argv[i + 1], "meshopt") || !strcmp(argv[i + 1], "zstd") ||
                                                   !strcmp(argv[i + 1], "delta") || !strcmp(argv[i + 1], "diff"))) {
            coding_name = argv[i + 1];
            client_codings = !strcmp(coding_name, "raw")       ? 1u << PROTO_CODING_RAW
                             : !strcmp(coding_name, "meshopt") ? 1u << PROTO_CODING_MESHOPT
                             : !strcmp(coding_name, "zstd")    ? 1u << PROTO_CODING_ZSTD
                             : !strcmp(coding_name, "delta")   ? 1u << PROTO_CODING_DELTA
                             : !strcmp(coding_name, "diff")    ? 1u << PROTO_CODING_DIFF
                                                               : FCCMESH_CODINGS_ALL;
        } else if (!strcmp(argv[i], "--hold-steps"))
            hold_steps = atoi(argv[i + 1]);
        else if (!strcmp(argv[i], "--start-delay")) {
            char *end;
            start_delay = strtod(argv[i + 1], &end);
            if (end == argv[i + 1] || *end)
                start_delay = -1; /* refused below */
        }
        else if (!strcmp(argv[i], "--client-nice"))
            client_nice = atoi(argv[i + 1]);
        else if (!strcmp(argv[i], "--source") && (!strcmp(argv[i + 1], "live") || !strcmp(argv[i + 1], "replay")))
            live = !strcmp(argv[i + 1], "live");
        else if (!strcmp(argv[i], "--client-mode") &&
                 (!strcmp(argv[i + 1], "fork") || !strcmp(argv[i + 1], "single")))
            forked = !strcmp(argv[i + 1], "fork");
        else {
            fprintf(stderr, "bench e2e: bad option %s %s\n", argv[i], argv[i + 1]);
            return 2;
        }
    }
    if (!(start_delay >= 0 && start_delay <= 60)) {
        fprintf(stderr, "bench e2e: --start-delay must be 0..60 seconds\n");
        return 2;
    }
    if (frames <= 0 || w <= 0 || h <= 0) {
        fprintf(stderr, "bench e2e: --frames, --width and --height must be positive\n");
        return 2;
    }
    char self[4096];
    ssize_t n = readlink("/proc/self/exe", self, sizeof self - 32);
    if (n <= 0)
        return 1;
    self[n] = 0;
    char *slash = strrchr(self, '/');
    snprintf(slash + 1, 32, "fccmeshd");
    if (access(self, X_OK)) {
        fprintf(stderr, "bench e2e: %s not built (cmake --build ... --target fccmeshd)\n", self);
        return 1;
    }
    char rdir[] = "/tmp/fccmesh-bench-rec-XXXXXX", rec[300];
    if (!live) {
        double secs;
        if (!mkdtemp(rdir))
            return 1;
        snprintf(rec, sizeof rec, "%s/sim.rec", rdir);
        if (record_sim(rec, frames, w, h, &secs)) {
            unlink(rec);
            rmdir(rdir);
            return 1;
        }
        printf("{\"bench\":\"e2e_record\",\"frames\":%d,\"width\":%d,\"height\":%d,\"render_seconds\":%.3f}\n", frames, w,
               h, secs);
        fflush(stdout);
    }
    int rc = 0;
    for (char *tok = strtok(clients, ","); tok && !rc; tok = strtok(NULL, ","))
        if (run_one(self, atoi(tok), frames, w, h, live ? NULL : rec, forked))
            rc = 1;
    if (!live) {
        unlink(rec);
        rmdir(rdir);
    }
    return rc;
}
