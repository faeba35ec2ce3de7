/* fccmesh-bench e2e: frame-in -> delta-applied-at-client latency through the real daemon.
 * Spawns fccmeshd (next to this binary) on a 30 fps simulated depth camera orbiting the
 * moving scene, connects 1, 8 and 32 libfccmesh clients over a Unix socket, and matches the
 * daemon's per-delta frame arrival times (FCCMESHD_LATENCY_LOG, CLOCK_MONOTONIC) with the
 * times each client applied that delta. Then a fresh client takes a snapshot: its wire bytes
 * over the mesh's triangles is bytes_per_triangle (the coding negotiated: meshopt), beside the
 * fixed layouts it is compared with (voxblox: 18 B/triangle, nvblox: float32 xyz + int32 idx).
 *   fccmesh-bench e2e [--frames N] [--clients 1,8,32] [--width W --height H]
 */
#include <errno.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>
#include "proto/fccmesh.h"

static uint64_t mono(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000ull + (uint64_t)ts.tv_nsec;
}

typedef struct applied { uint64_t seq, t; } applied;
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
    x->a[x->n++] = (applied){seq, mono()};
}

static int cmp_d(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static int run_one(const char *daemon_bin, int nclients, int frames, int w, int h)
{
    char dir[] = "/tmp/fccmesh-bench-e2e-XXXXXX";
    if (!mkdtemp(dir))
        return -1;
    char sock[256], lat[256], src[256], addr[300];
    snprintf(sock, sizeof sock, "%s/d.sock", dir);
    snprintf(lat, sizeof lat, "%s/latency.txt", dir);
    snprintf(addr, sizeof addr, "unix:%s", sock);
    snprintf(src, sizeof src, "sim:scene=moving,mode=depth,fps=30,frames=%d,width=%d,height=%d", frames, w, h);
    pid_t pid = fork();
    if (pid == 0) {
        setenv("FCCMESHD_LATENCY_LOG", lat, 1);
        char l2[300];
        snprintf(l2, sizeof l2, "unix:%s", sock);
        freopen("/dev/null", "w", stderr);
        execl(daemon_bin, daemon_bin, "--source", src, "--listen", l2, "--spacing", "0.02", "--stats-interval", "0",
              "--log-level", "error", (char *)NULL);
        _exit(127);
    }
    cl *c = calloc((size_t)nclients, sizeof *c);
    fccmesh_options o;
    memset(&o, 0, sizeof o);
    o.cb.on_delta = on_delta;
    for (int i = 0; i < nclients; i++) {
        int rc = -1;
        for (int t = 0; t < 200 && rc < 0; t++) {
            o.cb.user = &c[i];
            rc = fccmesh_connect(addr, &o, &c[i].c);
            if (rc < 0)
                usleep(20000);
        }
        if (rc < 0) {
            fprintf(stderr, "bench e2e: cannot connect: %s\n", proto_strerror(rc));
            kill(pid, SIGKILL);
            waitpid(pid, NULL, 0);
            return -1;
        }
    }
    /* poll every client until the stream has been over for a second */
    uint64_t end = mono() + (uint64_t)(frames / 30.0 * 1e9) + 3000000000ull;
    struct pollfd *pf = calloc((size_t)nclients, sizeof *pf);
    while (mono() < end) {
        for (int i = 0; i < nclients; i++)
            pf[i] = (struct pollfd){.fd = fccmesh_fd(c[i].c), .events = POLLIN};
        if (poll(pf, (nfds_t)nclients, 50) < 0 && errno != EINTR)
            break;
        for (int i = 0; i < nclients; i++)
            if (pf[i].revents)
                fccmesh_poll(c[i].c, 0);
    }
    /* a fresh client's snapshot: wire bytes per triangle */
    fccmesh_client *f = NULL;
    fccmesh_options fo;
    memset(&fo, 0, sizeof fo);
    double bpt = 0, bpt_delta = 0;
    uint64_t tris = 0;
    if (fccmesh_connect(addr, &fo, &f) >= 0 && fccmesh_wait_live(f, 10000) >= 0) {
        fccmesh_counters k;
        fccmesh_get_counters(f, &k);
        tris = mesh_store_triangles(fccmesh_store(f));
        bpt = tris ? (double)k.bytes_in / (double)tris : 0;
    }
    fccmesh_close(f);
    fccmesh_counters k0;
    fccmesh_get_counters(c[0].c, &k0);
    kill(pid, SIGTERM);
    int st;
    waitpid(pid, &st, 0);
    /* match the daemon's per-seq arrival times with the clients' apply times */
    size_t nlat = 0, cap = 1024;
    double *ms = malloc(cap * sizeof *ms);
    FILE *lf = fopen(lat, "r");
    unsigned long long seq, tin, tpub;
    uint64_t *tin_of = calloc(1u << 20, sizeof *tin_of);
    while (lf && fscanf(lf, "%llu %llu %llu", &seq, &tin, &tpub) == 3)
        if (seq < (1u << 20))
            tin_of[seq] = tin;
    if (lf)
        fclose(lf);
    uint64_t changed_tris_bytes = k0.bytes_in;
    for (int i = 0; i < nclients; i++) {
        for (size_t j = 0; j < c[i].n; j++) {
            applied a = c[i].a[j];
            if (a.seq >= (1u << 20) || !tin_of[a.seq])
                continue;
            if (nlat == cap)
                ms = realloc(ms, (cap *= 2) * sizeof *ms);
            ms[nlat++] = (double)(a.t - tin_of[a.seq]) / 1e6;
        }
        fccmesh_close(c[i].c);
        free(c[i].a);
    }
    qsort(ms, nlat, sizeof *ms, cmp_d);
    double p50 = nlat ? ms[nlat / 2] : -1, p99 = nlat ? ms[(size_t)((double)(nlat - 1) * 0.99)] : -1;
    (void)bpt_delta;
    printf("{\"bench\":\"e2e\",\"clients\":%d,\"frames\":%d,\"width\":%d,\"height\":%d,\"samples\":%zu,"
           "\"p50_ms\":%.3f,\"p99_ms\":%.3f,\"max_ms\":%.3f,\"bytes_per_triangle\":%.3f,\"triangles\":%llu,"
           "\"voxblox_bytes_per_triangle\":18,\"nvblox_bytes_per_triangle_min\":%.1f,"
           "\"stream_bytes_client0\":%llu,\"daemon_exit\":%d}\n",
           nclients, frames, w, h, nlat, p50, p99, nlat ? ms[nlat - 1] : -1, bpt, (unsigned long long)tris,
           /* nvblox: float32 xyz per vertex + int32 index per corner; a closed mesh has ~V = T/2 */
           (12.0 * 0.5 + 12.0), (unsigned long long)changed_tris_bytes, WIFEXITED(st) ? WEXITSTATUS(st) : -1);
    fflush(stdout);
    free(ms);
    free(tin_of);
    free(pf);
    free(c);
    unlink(lat);
    unlink(sock);
    rmdir(dir);
    return 0;
}

int bench_e2e(int argc, char **argv)
{
    int frames = 150, w = 320, h = 240;
    char clients[64] = "1,8,32";
    for (int i = 1; i + 1 < argc; i += 2) {
        if (!strcmp(argv[i], "--frames"))
            frames = atoi(argv[i + 1]);
        else if (!strcmp(argv[i], "--clients"))
            snprintf(clients, sizeof clients, "%s", argv[i + 1]);
        else if (!strcmp(argv[i], "--width"))
            w = atoi(argv[i + 1]);
        else if (!strcmp(argv[i], "--height"))
            h = atoi(argv[i + 1]);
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
    for (char *tok = strtok(clients, ","); tok; tok = strtok(NULL, ","))
        if (run_one(self, atoi(tok), frames, w, h))
            return 1;
    return 0;
}
