/* fccmesh-bench soak: the daemon for N minutes under honest clients, abusive clients and kills.
 *
 *   fccmesh-bench soak [--minutes N] [--clients 16] [--abusers 4] [--kill-every SEC]
 *                      [--source URI] [--daemon PATH]
 *
 * One fccmeshd (next to this program unless --daemon) on a moving simulated depth source with
 * --state and --checkpoint-interval 2, on a Unix socket in a temporary folder. Honest clients
 * (libfccmesh) apply every delta; a delta whose base is not the sequence the client holds is
 * a gap (the library counts it and resyncs), and so is one that does not move forward within
 * an epoch; they reconnect after a restart. Abusive clients cycle through
 * garbage bytes, a one-byte-a-round HELLO (slowloris), a STATS flood that never reads, and an
 * idle connection; each connection the daemon closes on them counts as cut off. Every
 * --kill-every seconds the daemon gets SIGKILL and is restarted on the same state; the state
 * file's age at the kill is the run's lost time. RSS of the daemon is sampled every second.
 * One JSON line at the end: minutes, rss_start_mb, rss_peak_mb, rss_end_mb, honest_gaps,
 * honest_deltas, restarts, lost_seconds_max, abusive_cut_off. Not a test: it is long, and
 * only loopback (a Unix socket) is used. */
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>
#include "bench/benchlib.h"
#include "proto/client.h"
#include "base/clock.h"

#define MAX_CLIENTS 64

typedef struct honest {
    fccmesh_client *c;
    uint64_t epoch, seq;
    int have;
    uint64_t gaps, deltas;
} honest;

typedef struct abuser {
    int fd, kind;
    double started, next;
    size_t sent;
} abuser;

static char sock_path[300], state_path[300], daemon_bin[PATH_MAX], source_uri[400];
static pid_t daemon_pid = -1;

static void on_delta(void *user, uint64_t epoch, uint64_t seq, size_t nblocks)
{
    (void)nblocks;
    honest *h = user;
    if (h->have && epoch == h->epoch && seq <= h->seq)
        h->gaps++; /* a delta must move forward (one that does not follow on is a gap the library resyncs) */
    h->epoch = epoch, h->seq = seq, h->have = 1;
    h->deltas++;
}

static void close_honest(honest *h)
{
    fccmesh_counters c;
    fccmesh_get_counters(h->c, &c);
    h->gaps += c.resyncs; /* deltas whose base did not match what the client held */
    fccmesh_close(h->c);
    h->c = NULL;
}

static void on_snapshot(void *user, int begin, uint64_t epoch, uint64_t seq)
{
    honest *h = user;
    if (!begin) { /* a snapshot restarts the count */
        h->epoch = epoch, h->seq = seq, h->have = 1;
    }
}

static pid_t start_daemon(void)
{
    unlink(sock_path);
    pid_t p = fork();
    if (p == 0) {
        int nul = open("/dev/null", O_WRONLY);
        if (nul >= 0) {
            dup2(nul, 1);
            dup2(nul, 2);
        }
        char listen[320];
        snprintf(listen, sizeof listen, "unix:%s", sock_path);
        execl(daemon_bin, daemon_bin, "--source", source_uri, "--listen", listen, "--state", state_path,
              "--checkpoint-interval", "2", "--client-buffer", "1048576", "--log-level", "error", (char *)NULL);
        _exit(127);
    }
    for (int i = 0; i < 100; i++) { /* wait for the socket */
        struct stat st;
        if (stat(sock_path, &st) == 0)
            break;
        usleep(50000);
    }
    return p;
}

static long rss_kb(pid_t p)
{
    char path[64], line[256];
    snprintf(path, sizeof path, "/proc/%d/status", (int)p);
    FILE *f = fopen(path, "r");
    long kb = -1;
    if (!f)
        return -1;
    while (fgets(line, sizeof line, f))
        if (!strncmp(line, "VmRSS:", 6))
            kb = strtol(line + 6, NULL, 10);
    fclose(f);
    return kb;
}

static int unix_connect(void)
{
    int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    struct sockaddr_un a = {0};
    a.sun_family = AF_UNIX;
    size_t l = strlen(sock_path);
    if (l >= sizeof a.sun_path) {
        if (fd >= 0)
            close(fd);
        return -1;
    }
    memcpy(a.sun_path, sock_path, l + 1);
    if (fd < 0 || connect(fd, (struct sockaddr *)&a, sizeof a)) {
        if (fd >= 0)
            close(fd);
        return -1;
    }
    return fd;
}

static void encode(proto_buf *b, proto_type t)
{
    proto_msg m;
    memset(&m, 0, sizeof m);
    m.h.type = (uint8_t)t;
    if (t == PROTO_HELLO) {
        m.u.hello.version_min = m.u.hello.version_max = PROTO_VERSION;
        snprintf(m.u.hello.name, sizeof m.u.hello.name, "soak-abuser");
    }
    b->n = 0;
    proto_encode(b, &m, PROTO_CODING_RAW);
}

/* Advance one abuser; returns 1 when the daemon closed its connection (cut off). */
static int abuse(abuser *a, double now)
{
    if (a->fd < 0) {
        if (now < a->next)
            return 0;
        a->fd = unix_connect();
        a->started = now;
        a->sent = 0;
        a->kind = (a->kind + 1) % 4;
        if (a->fd < 0) {
            a->next = now + 0.5;
            return 0;
        }
    }
    char buf[4096];
    ssize_t r = recv(a->fd, buf, sizeof buf, MSG_DONTWAIT | MSG_PEEK);
    if (r == 0 || (r < 0 && errno != EAGAIN && errno != EWOULDBLOCK)) {
        close(a->fd);
        a->fd = -1;
        a->next = now + 0.2;
        return 1;
    }
    if (a->kind != 2 && r > 0) /* the flooder never reads; the others drain */
        (void)recv(a->fd, buf, sizeof buf, MSG_DONTWAIT);
    proto_buf b = {0};
    switch (a->kind) {
    case 0: /* garbage */
        for (int i = 0; i < 64; i++)
            buf[i] = (char)(rand() & 0xff);
        (void)send(a->fd, buf, 64, MSG_NOSIGNAL | MSG_DONTWAIT);
        break;
    case 1: /* slowloris: one byte of a valid HELLO per round */
        encode(&b, PROTO_HELLO);
        if (a->sent < b.n && send(a->fd, b.p + a->sent, 1, MSG_NOSIGNAL | MSG_DONTWAIT) == 1)
            a->sent++;
        break;
    case 2: /* HELLO, then STATS requests without reading */
        if (!a->sent) {
            encode(&b, PROTO_HELLO);
            (void)send(a->fd, b.p, b.n, MSG_NOSIGNAL | MSG_DONTWAIT);
            a->sent = 1;
        }
        encode(&b, PROTO_STATS);
        for (int i = 0; i < 64; i++)
            (void)send(a->fd, b.p, b.n, MSG_NOSIGNAL | MSG_DONTWAIT);
        break;
    default: /* idle */
        break;
    }
    proto_buf_free(&b);
    if (now - a->started > 60) { /* give up on a connection the daemon keeps (counted as not cut) */
        close(a->fd);
        a->fd = -1;
    }
    return 0;
}

int bench_soak(int argc, char **argv)
{
    double minutes = 5, kill_every = 60;
    int nclients = 16, nabusers = 4;
    snprintf(source_uri, sizeof source_uri, "sim:scene=moving,mode=depth,fps=15,width=320,height=240");
    daemon_bin[0] = 0;
    for (int i = 1; i + 1 < argc; i += 2) {
        if (!strcmp(argv[i], "--minutes"))
            minutes = atof(argv[i + 1]);
        else if (!strcmp(argv[i], "--clients"))
            nclients = atoi(argv[i + 1]);
        else if (!strcmp(argv[i], "--abusers"))
            nabusers = atoi(argv[i + 1]);
        else if (!strcmp(argv[i], "--kill-every"))
            kill_every = atof(argv[i + 1]);
        else if (!strcmp(argv[i], "--source"))
            snprintf(source_uri, sizeof source_uri, "%s", argv[i + 1]);
        else if (!strcmp(argv[i], "--daemon"))
            snprintf(daemon_bin, sizeof daemon_bin, "%s", argv[i + 1]);
        else {
            fprintf(stderr, "usage: fccmesh-bench soak [--minutes N] [--clients N] [--abusers N] [--kill-every SEC] "
                            "[--source URI] [--daemon PATH]\n");
            return 2;
        }
    }
    if (!(minutes > 0) || nclients < 1 || nclients > MAX_CLIENTS || nabusers < 0 || nabusers > MAX_CLIENTS ||
        !(kill_every > 1)) {
        fprintf(stderr, "soak: bad values\n");
        return 2;
    }
    if (!daemon_bin[0]) { /* fccmeshd beside this program */
        ssize_t n = readlink("/proc/self/exe", daemon_bin, sizeof daemon_bin - 16);
        if (n <= 0)
            return 1;
        daemon_bin[n] = 0;
        char *slash = strrchr(daemon_bin, '/');
        snprintf(slash ? slash + 1 : daemon_bin, 16, "fccmeshd");
    }
    char dir[] = "/tmp/fccmesh-soak-XXXXXX";
    if (!mkdtemp(dir))
        return 1;
    snprintf(sock_path, sizeof sock_path, "%s/d.sock", dir);
    snprintf(state_path, sizeof state_path, "%s/state.fccm", dir);
    signal(SIGPIPE, SIG_IGN);
    daemon_pid = start_daemon();
    honest hc[MAX_CLIENTS];
    abuser ab[MAX_CLIENTS];
    memset(hc, 0, sizeof hc);
    for (int i = 0; i < nabusers; i++)
        ab[i] = (abuser){-1, i % 4, 0, 0, 0};
    double t0 = fcc_now_s(), end = t0 + 60 * minutes, next_kill = t0 + kill_every, next_rss = t0 + 2;
    long rss_start = -1, rss_peak = 0, rss_end = 0;
    uint64_t restarts = 0, cut = 0;
    double lost_max = 0;
    while (fcc_now_s() < end) {
        double now = fcc_now_s();
        for (int i = 0; i < nclients; i++) {
            honest *h = &hc[i];
            if (!h->c) {
                fccmesh_options o;
                memset(&o, 0, sizeof o);
                o.cb.user = h;
                o.cb.on_delta = on_delta;
                o.cb.on_snapshot = on_snapshot;
                o.codings = FCCMESH_CODINGS_ALL;
                o.name = "soak-honest";
                h->have = 0;
                char addr[320];
                snprintf(addr, sizeof addr, "unix:%s", sock_path);
                if (fccmesh_connect(addr, &o, &h->c) < 0) {
                    fccmesh_close(h->c);
                    h->c = NULL;
                    continue;
                }
            }
            if (fccmesh_poll(h->c, 0) < 0)
                close_honest(h);
        }
        for (int i = 0; i < nabusers; i++)
            cut += (uint64_t)abuse(&ab[i], now);
        if (now >= next_rss) {
            long r = rss_kb(daemon_pid);
            if (r > 0) {
                if (rss_start < 0)
                    rss_start = r;
                rss_peak = r > rss_peak ? r : rss_peak;
                rss_end = r;
            }
            next_rss = now + 1;
        }
        if (now >= next_kill) {
            struct stat st;
            if (stat(state_path, &st) == 0) {
                double age = (double)time(NULL) - (double)st.st_mtime;
                lost_max = age > lost_max ? age : lost_max;
            } else {
                lost_max = now - t0 > lost_max ? now - t0 : lost_max;
            }
            kill(daemon_pid, SIGKILL);
            waitpid(daemon_pid, NULL, 0);
            daemon_pid = start_daemon();
            restarts++;
            next_kill = now + kill_every;
        }
        usleep(5000);
    }
    uint64_t gaps = 0, deltas = 0;
    for (int i = 0; i < nclients; i++) {
        if (hc[i].c)
            close_honest(&hc[i]);
        gaps += hc[i].gaps;
        deltas += hc[i].deltas;
    }
    for (int i = 0; i < nabusers; i++)
        if (ab[i].fd >= 0)
            close(ab[i].fd);
    kill(daemon_pid, SIGTERM);
    waitpid(daemon_pid, NULL, 0);
    unlink(sock_path);
    unlink(state_path);
    char cmd[400];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
    if (system(cmd) != 0)
        fprintf(stderr, "soak: could not remove %s\n", dir);
    printf("{\"bench\":\"soak\",\"minutes\":%.2f,\"clients\":%d,\"abusers\":%d,\"rss_start_mb\":%.1f,"
           "\"rss_peak_mb\":%.1f,\"rss_end_mb\":%.1f,\"honest_gaps\":%llu,\"honest_deltas\":%llu,\"restarts\":%llu,"
           "\"lost_seconds_max\":%.0f,\"abusive_cut_off\":%llu}\n",
           minutes, nclients, nabusers, rss_start / 1024.0, rss_peak / 1024.0, rss_end / 1024.0,
           (unsigned long long)gaps, (unsigned long long)deltas, (unsigned long long)restarts, lost_max,
           (unsigned long long)cut);
    return 0;
}
