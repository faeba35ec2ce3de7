/* fccmesh-bench broker: one fccmeshd publishing to a mosquitto broker, N libfccmesh broker
 * readers (all in this process, one thread, polled together) for N = 1, 16, 64, 256.
 * Per N, a fresh broker (generated config, free 127.0.0.1 port, temp folder) and a fresh
 * daemon (fccmeshd next to this binary) on the simulated moving scene in depth mode; the
 * readers connect while it runs, and from the moment all are LIVE every delta counts:
 *   p50_ms, p99_ms        frame in (the daemon's FCCMESHD_LATENCY_LOG t_in of the delta)
 *                         to the last of that delta's blocks applied at a reader, over all
 *                         (reader, delta) pairs
 *   daemon_cpu_ms_per_frame, broker_cpu_ms_per_frame  /proc CPU time of the two processes
 *                         over the measured window, per delta in it
 *   readers_cpu_ms_per_frame  this process (all N readers: decoding every record)
 *   bytes_per_triangle    a fresh reader's snapshot from the retained store: payload and
 *                         topic bytes over the mesh's triangles
 * One JSON line per N.
 *   fccmesh-bench broker [--subscribers 1,16,64,256] [--frames N (75)] [--fps F (5)]
 *                        [--width W (64) --height H (48)] [--spacing S (0.08)] [--broker-bin PATH]
 * (small frames and a coarse spacing so that the daemon keeps up on a small machine: what is
 * measured is the way from the daemon through the broker, not the fusion.)
 */
#include <errno.h>
#include <pthread.h>
#include <fcntl.h>
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>
#include "base/clock.h"
#include "proto/client.h"

typedef struct applied { uint64_t seq, t; } applied;
typedef struct rd { fccmesh_client *c; applied *a; size_t n, cap; int measuring; } rd;

static void on_delta(void *u, uint64_t epoch, uint64_t seq, size_t nb)
{
    rd *x = u;
    (void)epoch;
    (void)nb;
    if (!x->measuring)
        return;
    if (x->n == x->cap) {
        size_t nc = x->cap ? 2 * x->cap : 1024;
        applied *na = realloc(x->a, nc * sizeof *na);
        if (!na)
            return;
        x->a = na;
        x->cap = nc;
    }
    x->a[x->n++] = (applied){seq, fcc_now_ns()};
}

static double proc_cpu_ms(pid_t pid)
{
    char path[64], buf[1024];
    snprintf(path, sizeof path, "/proc/%d/stat", (int)pid);
    FILE *f = fopen(path, "r");
    if (!f)
        return -1;
    size_t n = fread(buf, 1, sizeof buf - 1, f);
    fclose(f);
    buf[n] = 0;
    const char *p = strrchr(buf, ')');
    if (!p)
        return -1;
    unsigned long long ut = 0, st = 0;
    /* after ") ": state(3) ppid pgrp session tty tpgid flags minflt cminflt majflt cmajflt utime(14) stime(15) */
    if (sscanf(p + 2, "%*c %*d %*d %*d %*d %*d %*u %*u %*u %*u %*u %llu %llu", &ut, &st) != 2)
        return -1;
    return (double)(ut + st) * 1000.0 / (double)sysconf(_SC_CLK_TCK);
}

static double self_cpu_ms(void)
{
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    return (double)(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) * 1e3 + (double)(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec) / 1e3;
}

static int free_port(void)
{
    int s = socket(AF_INET, SOCK_STREAM, 0);
    struct sockaddr_in a;
    memset(&a, 0, sizeof a);
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t l = sizeof a;
    int port = -1;
    if (s >= 0 && !bind(s, (struct sockaddr *)&a, sizeof a) && !getsockname(s, (struct sockaddr *)&a, &l))
        port = ntohs(a.sin_port);
    if (s >= 0)
        close(s);
    return port;
}

static int port_open(int port)
{
    int s = socket(AF_INET, SOCK_STREAM, 0);
    struct sockaddr_in a;
    memset(&a, 0, sizeof a);
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    a.sin_port = htons((uint16_t)port);
    int ok = s >= 0 && !connect(s, (struct sockaddr *)&a, sizeof a);
    if (s >= 0)
        close(s);
    return ok;
}

static void stop_child(pid_t pid, int sig)
{
    if (pid <= 0)
        return;
    kill(pid, sig);
    uint64_t end = fcc_now_ns() + 5000000000ull;
    while (fcc_now_ns() < end && waitpid(pid, NULL, WNOHANG) != pid)
        usleep(10000);
    if (fcc_now_ns() >= end) {
        kill(pid, SIGKILL);
        waitpid(pid, NULL, 0);
    }
}

/* Readers connect from a few threads at once (distinct clients are independent). */
typedef struct conn_job { rd *r; int n, next, failed; const char *url; pthread_mutex_t mu; } conn_job;

static void *connector(void *arg)
{
    conn_job *j = arg;
    for (;;) {
        pthread_mutex_lock(&j->mu);
        int i = j->next < j->n && !j->failed ? j->next++ : -1;
        pthread_mutex_unlock(&j->mu);
        if (i < 0)
            return NULL;
        fccmesh_options o;
        memset(&o, 0, sizeof o);
        o.timeout_ms = 20000;
        o.cb.on_delta = on_delta;
        o.cb.user = &j->r[i];
        if (fccmesh_connect(j->url, &o, &j->r[i].c) < 0) {
            pthread_mutex_lock(&j->mu);
            j->failed = 1;
            pthread_mutex_unlock(&j->mu);
        }
    }
}

static int cmp_d(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static void rm_dir(const char *dir)
{
    const char *names[] = {"mosquitto.conf", "mosquitto.log", "latency.txt", "d.sock", NULL};
    char p[400];
    for (int i = 0; names[i]; i++) {
        snprintf(p, sizeof p, "%s/%s", dir, names[i]);
        unlink(p);
    }
    rmdir(dir);
}

static char spacing_text[32] = "0.08";

static int run_one(const char *daemon_bin, const char *broker_bin, int nsub, int frames, int fps, int w, int h)
{
    char dir[] = "/tmp/fccmesh-bench-broker-XXXXXX";
    if (!mkdtemp(dir))
        return -1;
    char conf[300], blog[300], lat[300], sock[300], url[200], src[300];
    snprintf(conf, sizeof conf, "%s/mosquitto.conf", dir);
    snprintf(blog, sizeof blog, "%s/mosquitto.log", dir);
    snprintf(lat, sizeof lat, "%s/latency.txt", dir);
    snprintf(sock, sizeof sock, "unix:%s/d.sock", dir);
    int port = free_port();
    FILE *f = fopen(conf, "w");
    if (!f || port <= 0) {
        if (f)
            fclose(f);
        rm_dir(dir);
        return -1;
    }
    fprintf(f, "listener %d 127.0.0.1\nallow_anonymous true\npersistence false\nmax_queued_messages 1000000\n"
               "max_inflight_messages 0\n%s",
            port, geteuid() == 0 ? "user root\n" : "");
    fclose(f);
    snprintf(url, sizeof url, "mqtt://127.0.0.1:%d/bench", port);
    snprintf(src, sizeof src, "sim:scene=moving,mode=depth,fps=%d,frames=%d,width=%d,height=%d", fps, frames, w, h);
    pid_t bpid = fork();
    if (bpid == 0) {
        int fd = open(blog, O_WRONLY | O_CREAT | O_TRUNC, 0644);
        if (fd >= 0) {
            dup2(fd, 1);
            dup2(fd, 2);
        }
        execl(broker_bin, broker_bin, "-c", conf, (char *)NULL);
        _exit(127);
    }
    for (uint64_t e = fcc_now_ns() + 5000000000ull; fcc_now_ns() < e && !port_open(port);)
        usleep(20000);
    pid_t dpid = fork();
    if (dpid == 0) {
        setenv("FCCMESHD_LATENCY_LOG", lat, 1);
        if (!freopen("/dev/null", "w", stderr))
            _exit(127);
        execl(daemon_bin, daemon_bin, "--source", src, "--listen", sock, "--spacing", spacing_text, "--stats-interval", "0",
              "--log-level", "error", "--publish", url, "--publish-id", "bench", (char *)NULL);
        _exit(127);
    }
    rd *r = calloc((size_t)nsub, sizeof *r);
    struct pollfd *pf = calloc((size_t)nsub, sizeof *pf);
    int failed = !r || !pf;
    if (!failed) {
        conn_job j = {.r = r, .n = nsub, .url = url};
        pthread_mutex_init(&j.mu, NULL);
        pthread_t th[8];
        int nt = nsub < 8 ? nsub : 8;
        for (int i = 0; i < nt; i++)
            pthread_create(&th[i], NULL, connector, &j);
        for (int i = 0; i < nt; i++)
            pthread_join(th[i], NULL);
        pthread_mutex_destroy(&j.mu);
        failed = j.failed;
    }
    uint64_t t0 = 0;
    double d0 = 0, b0 = 0, c0 = 0;
    uint64_t stream_end = fcc_now_ns() + (uint64_t)((double)frames / fps * 1e9) + 4000000000ull;
    while (!failed && fcc_now_ns() < stream_end) {
        for (int i = 0; i < nsub; i++)
            pf[i] = (struct pollfd){.fd = fccmesh_fd(r[i].c), .events = POLLIN};
        if (poll(pf, (nfds_t)nsub, 20) < 0 && errno != EINTR)
            break;
        int live = 1;
        for (int i = 0; i < nsub; i++) {
            if (pf[i].revents || pf[i].fd < 0)
                fccmesh_poll(r[i].c, 0);
            live &= fccmesh_get_state(r[i].c) == FCCMESH_LIVE;
        }
        if (!t0 && live) {
            t0 = fcc_now_ns();
            d0 = proc_cpu_ms(dpid);
            b0 = proc_cpu_ms(bpid);
            c0 = self_cpu_ms();
            for (int i = 0; i < nsub; i++)
                r[i].measuring = 1;
        }
    }
    double d1 = proc_cpu_ms(dpid), b1 = proc_cpu_ms(bpid), c1 = self_cpu_ms();
    /* the daemon's deltas: seq -> t_in */
    size_t nl = 0, capl = 0;
    uint64_t *lseq = NULL, *lt = NULL;
    FILE *lf = fopen(lat, "r");
    unsigned long long s, ti, tp;
    while (lf && fscanf(lf, "%llu %llu %llu", &s, &ti, &tp) == 3) {
        if (nl == capl) {
            capl = capl ? 2 * capl : 1024;
            lseq = realloc(lseq, capl * sizeof *lseq);
            lt = realloc(lt, capl * sizeof *lt);
        }
        lseq[nl] = s;
        lt[nl++] = ti;
    }
    if (lf)
        fclose(lf);
    size_t frames_in = 0;
    for (size_t i = 0; i < nl; i++)
        frames_in += lt[i] >= t0;
    /* latency per (reader, delta): the last block of that delta applied */
    size_t nlat = 0;
    double *lats = malloc((size_t)nsub * (nl ? nl : 1) * sizeof *lats);
    uint64_t *last = calloc(nl ? nl : 1, sizeof *last);
    for (int i = 0; i < nsub && lats && last && t0; i++) {
        memset(last, 0, (nl ? nl : 1) * sizeof *last);
        for (size_t k = 0; k < r[i].n; k++) {
            /* lseq is increasing: binary search */
            size_t lo = 0, hi = nl;
            while (lo < hi) {
                size_t mid = (lo + hi) / 2;
                if (lseq[mid] < r[i].a[k].seq)
                    lo = mid + 1;
                else
                    hi = mid;
            }
            if (lo < nl && lseq[lo] == r[i].a[k].seq && r[i].a[k].t > last[lo])
                last[lo] = r[i].a[k].t;
        }
        for (size_t k = 0; k < nl; k++)
            if (last[k] && lt[k] >= t0)
                lats[nlat++] = (double)(last[k] - lt[k]) / 1e6;
    }
    qsort(lats, nlat, sizeof *lats, cmp_d);
    /* a fresh reader: bytes per triangle of the retained snapshot */
    double bpt = 0;
    fccmesh_client *late = NULL;
    fccmesh_options lo;
    memset(&lo, 0, sizeof lo);
    lo.timeout_ms = 20000;
    if (!failed && fccmesh_connect(url, &lo, &late) >= 0 && fccmesh_wait_live(late, 20000) >= 0) {
        fccmesh_counters k;
        fccmesh_get_counters(late, &k);
        uint64_t tris = mesh_store_triangles(fccmesh_store(late));
        bpt = tris ? (double)k.bytes_in / (double)tris : 0;
    }
    fccmesh_close(late);
    for (int i = 0; i < nsub; i++) {
        fccmesh_close(r[i].c);
        free(r[i].a);
    }
    stop_child(dpid, SIGTERM);
    stop_child(bpid, SIGTERM);
    int ok = !failed && t0 && nlat && frames_in;
    if (ok)
        printf("{\"bench\":\"broker\",\"subscribers\":%d,\"p50_ms\":%.2f,\"p99_ms\":%.2f,\"daemon_cpu_ms_per_frame\":%.3f,"
               "\"broker_cpu_ms_per_frame\":%.3f,\"readers_cpu_ms_per_frame\":%.3f,\"bytes_per_triangle\":%.3f,\"frames\":%zu,\"samples\":%zu,"
               "\"width\":%d,\"height\":%d,\"fps\":%d,\"spacing\":%s}\n",
               nsub, lats[nlat / 2], lats[(size_t)((double)(nlat - 1) * 0.99)], (d1 - d0) / (double)frames_in,
               (b1 - b0) / (double)frames_in, (c1 - c0) / (double)frames_in, bpt, frames_in, nlat, w, h, fps, spacing_text);
    else
        fprintf(stderr, "fccmesh-bench broker: N=%d failed (connect %s, live %s, %zu deltas measured)\n", nsub,
                failed ? "failed" : "ok", t0 ? "yes" : "no", frames_in);
    fflush(stdout);
    free(lats);
    free(last);
    free(lseq);
    free(lt);
    free(r);
    free(pf);
    rm_dir(dir);
    return ok ? 0 : -1;
}

int bench_broker(int argc, char **argv)
{
    char subs[128] = "1,16,64,256";
    int frames = 75, fps = 5, w = 64, h = 48;
    const char *broker_bin = "/usr/sbin/mosquitto";
    for (int i = 1; i < argc; i += 2) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!v) {
            fprintf(stderr, "fccmesh-bench broker: %s needs a value\n", a);
            return 2;
        }
        if (!strcmp(a, "--subscribers"))
            snprintf(subs, sizeof subs, "%s", v);
        else if (!strcmp(a, "--frames"))
            frames = atoi(v);
        else if (!strcmp(a, "--fps"))
            fps = atoi(v);
        else if (!strcmp(a, "--width"))
            w = atoi(v);
        else if (!strcmp(a, "--height"))
            h = atoi(v);
        else if (!strcmp(a, "--spacing"))
            snprintf(spacing_text, sizeof spacing_text, "%s", v);
        else if (!strcmp(a, "--broker-bin"))
            broker_bin = v;
        else {
            fprintf(stderr, "fccmesh-bench broker: unknown option %s\n", a);
            return 2;
        }
    }
    if (frames < 10 || fps < 1 || w < 16 || h < 16 || access(broker_bin, X_OK)) {
        fprintf(stderr, "fccmesh-bench broker: bad options or no broker at %s (Debian package mosquitto)\n", broker_bin);
        return 2;
    }
    char self[512], daemon_bin[600];
    ssize_t n = readlink("/proc/self/exe", self, sizeof self - 1);
    if (n <= 0)
        return 1;
    self[n] = 0;
    char *slash = strrchr(self, '/');
    if (slash)
        *slash = 0;
    snprintf(daemon_bin, sizeof daemon_bin, "%s/fccmeshd", self);
    signal(SIGPIPE, SIG_IGN);
    int status = 0;
    for (char *tok = strtok(subs, ","); tok; tok = strtok(NULL, ","))
        if (run_one(daemon_bin, broker_bin, atoi(tok), frames, fps, w, h))
            status = 1;
    return status;
}
