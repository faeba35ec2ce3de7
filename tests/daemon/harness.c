#define _XOPEN_SOURCE 700 /* nftw */
/* Daemon test harness (see harness.h). */
#include "harness.h"
#include "base/clock.h"
#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <ftw.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

int harness_sanitized(void)
{
    const char *s = getenv("FCCMESH_SANITIZED");
    return s && *s == '1';
}

double harness_slow(void)
{
    const char *e = getenv("FCCMESH_TEST_SLOW");
    double f = e && *e ? atof(e) : 1;
    if (!(f >= 1))
        f = 1;
    if (f > 100)
        f = 100;
    return harness_sanitized() ? 3 * f : f;
}

int harness_ms(int ms)
{
    double v = ms * harness_slow();
    return v > 2e9 ? 2000000000 : (int)v;
}

int harness_polls(int n) { return harness_ms(n); }

static int rm_one(const char *path, const struct stat *st, int flag, struct FTW *ftw)
{
    (void)st;
    (void)flag;
    (void)ftw;
    remove(path);
    return 0;
}

void harness_rmtree(const char *dir)
{
    if (dir && strstr(dir, "fccmeshd-test-"))
        nftw(dir, rm_one, 16, FTW_DEPTH | FTW_PHYS);
}

/* Temp dirs made by this process, removed at exit (after the daemons are killed). */
static char g_tmpdirs[64][256];
static int g_ntmpdirs;
static void rm_tmpdirs(void)
{
    for (int i = 0; i < g_ntmpdirs; i++)
        harness_rmtree(g_tmpdirs[i]);
    g_ntmpdirs = 0;
}

int harness_tmpdir(char *out, size_t n)
{
    const char *t = getenv("TMPDIR");
    snprintf(out, n, "%s/fccmeshd-test-XXXXXX", t && *t ? t : "/tmp");
    if (!mkdtemp(out))
        return -1;
    if (g_ntmpdirs == 0)
        atexit(rm_tmpdirs);   /* registered before any daemon: runs after kill_daemons */
    if (g_ntmpdirs < 64)
        snprintf(g_tmpdirs[g_ntmpdirs++], sizeof g_tmpdirs[0], "%s", out);
    return 0;
}

/* Resource limits applied in the children spawned next. */
static struct {
    int resource;
    rlim_t value;
} g_child_limits[4];
static int g_nchild_limits;

void harness_child_rlimit(int resource, long long value)
{
    if (value < 0) {
        g_nchild_limits = 0;
        return;
    }
    if (g_nchild_limits < 4) {
        g_child_limits[g_nchild_limits].resource = resource;
        g_child_limits[g_nchild_limits].value = (rlim_t)value;
        g_nchild_limits++;
    }
}

const char *harness_bin(const char *name, char *out, size_t n)
{
    const char *b = getenv("FCCMESH_BIN_DIR");
    snprintf(out, n, "%s/%s", b && *b ? b : ".", name);
    return out;
}

char *read_file_all(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return NULL;
    size_t cap = 4096, n = 0;
    char *b = malloc(cap);
    for (;;) {
        if (n + 1 >= cap) {
            cap *= 2;
            b = realloc(b, cap);
        }
        size_t r = fread(b + n, 1, cap - 1 - n, f);
        if (!r)
            break;
        n += r;
    }
    fclose(f);
    b[n] = 0;
    if (len)
        *len = n;
    return b;
}

char *daemon_log(const daemon_proc *p) { return read_file_all(p->log, NULL); }

/* every daemon started, so a failed assertion (which longjmps past daemon_stop) cannot
 * leave one running: killed at exit */
static pid_t g_daemons[64];
static int g_ndaemons;

static void kill_daemons(void)
{
    for (int i = 0; i < g_ndaemons; i++)
        if (g_daemons[i] > 0) {
            kill(g_daemons[i], SIGKILL);
            waitpid(g_daemons[i], NULL, 0);
            g_daemons[i] = 0;
        }
}

void harness_kill_all(void) { kill_daemons(); }

static void track(pid_t pid)
{
    static int registered;
    if (!registered++)
        atexit(kill_daemons);
    for (int i = 0; i < g_ndaemons; i++)
        if (g_daemons[i] <= 0) {
            g_daemons[i] = pid;
            return;
        }
    if (g_ndaemons < 64)
        g_daemons[g_ndaemons++] = pid;
}

static void untrack(pid_t pid)
{
    for (int i = 0; i < g_ndaemons; i++)
        if (g_daemons[i] == pid)
            g_daemons[i] = 0;
}

static pid_t spawn(const char *const *argv, const char *out_path, const char *err_path)
{
    pid_t pid = fork();
    if (pid != 0)
        return pid;
    if (out_path) {
        int fd = open(out_path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
        if (fd >= 0)
            dup2(fd, 1);
    }
    if (err_path) {
        int fd = open(err_path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
        if (fd >= 0)
            dup2(fd, 2);
    }
    /* unblock everything the test may have blocked */
    sigset_t none;
    sigemptyset(&none);
    sigprocmask(SIG_SETMASK, &none, NULL);
    for (int i = 0; i < g_nchild_limits; i++) {
        struct rlimit rl = {g_child_limits[i].value, g_child_limits[i].value};
        setrlimit(g_child_limits[i].resource, &rl);
    }
    /* under ASan the daemon's RSS bounds assume a small quarantine of freed blocks
     * (scripts/test sets 8 MiB): give the daemon that when the runner did not say */
    if (harness_sanitized()) {
        const char *ao = getenv("ASAN_OPTIONS");
        if (!ao || !strstr(ao, "quarantine_size_mb")) {
            char opts[512];
            snprintf(opts, sizeof opts, "%s%squarantine_size_mb=8", ao ? ao : "", ao && *ao ? ":" : "");
            setenv("ASAN_OPTIONS", opts, 1);
        }
    }
    execv(argv[0], (char *const *)argv);
    _exit(127);
}

static int wait_exit(pid_t pid, int timeout_ms)
{
    uint64_t end = fcc_now_ms() + (uint64_t)harness_ms(timeout_ms);
    for (;;) {
        int st;
        pid_t r = waitpid(pid, &st, WNOHANG);
        if (r == pid)
            return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
        if (r < 0)
            return -1;
        if (fcc_now_ms() >= end)
            return -2;
        usleep(10000);
    }
}

int run_cmd(const char *const *argv, int timeout_ms, const char *out_path, const char *err_path)
{
    pid_t pid = spawn(argv, out_path, err_path);
    if (pid < 0)
        return -1;
    int rc = wait_exit(pid, timeout_ms);
    if (rc == -2) {
        kill(pid, SIGKILL);
        waitpid(pid, NULL, 0);
        return -1;
    }
    return rc;
}

int daemon_start(daemon_proc *p, const char *dir, const char *const *args)
{
    memset(p, 0, sizeof *p);
    p->pid = -1;
    if (dir)
        snprintf(p->dir, sizeof p->dir, "%s", dir);
    else if (harness_tmpdir(p->dir, sizeof p->dir))
        return -1;
    static int nstart;
    snprintf(p->log, sizeof p->log, "%s/fccmeshd-%d.log", p->dir, nstart++);
    unlink(p->log);
    const char *argv[64];
    char bin[512], listen[300];
    int n = 0, has_listen = 0;
    argv[n++] = harness_bin("fccmeshd", bin, sizeof bin);
    for (int i = 0; args[i] && n < 60; i++) {
        if (!strncmp(args[i], "--listen", 8))
            has_listen = 1;
        argv[n++] = args[i];
    }
    if (!has_listen) {
        snprintf(listen, sizeof listen, "unix:%s/d.sock", p->dir);
        argv[n++] = "--listen";
        argv[n++] = listen;
    }
    argv[n] = NULL;
    p->pid = spawn(argv, NULL, p->log);
    if (p->pid < 0)
        return -1;
    track(p->pid);
    uint64_t end = fcc_now_ms() + (uint64_t)harness_ms(15000);
    while (fcc_now_ms() < end) {
        char *log = daemon_log(p);
        const char *l = log ? strstr(log, "listening on ") : NULL;
        if (l) {
            l += strlen("listening on ");
            size_t k = strcspn(l, "\n");
            if (l[k] == '\n') {
                snprintf(p->addr, sizeof p->addr, "%.*s", (int)k, l);
                free(log);
                return 0;
            }
        }
        free(log);
        if (wait_exit(p->pid, 0) != -2) {
            untrack(p->pid);
            p->pid = -1;
            return -1;
        }
        usleep(20000);
    }
    daemon_stop(p, SIGKILL, 2000);
    return -1;
}

int daemon_alive(const daemon_proc *p) { return p->pid > 0 && kill(p->pid, 0) == 0 && wait_exit(p->pid, 0) == -2; }

int daemon_stop(daemon_proc *p, int sig, int timeout_ms)
{
    if (p->pid <= 0)
        return -1;
    kill(p->pid, sig);
    int rc = wait_exit(p->pid, timeout_ms);
    if (rc == -2) {
        kill(p->pid, SIGKILL);
        waitpid(p->pid, NULL, 0);
        rc = -1;
    }
    untrack(p->pid);
    p->pid = -1;
    return rc;
}

long daemon_rss_kb(const daemon_proc *p)
{
    char path[64];
    snprintf(path, sizeof path, "/proc/%d/status", (int)p->pid);
    char *s = read_file_all(path, NULL);
    if (!s)
        return -1;
    const char *l = strstr(s, "VmRSS:");
    long kb = l ? strtol(l + 6, NULL, 10) : -1;
    free(s);
    return kb;
}

int harness_connect(const char *addr)
{
    int fd;
    if (!strncmp(addr, "unix:", 5)) {
        struct sockaddr_un sun;
        memset(&sun, 0, sizeof sun);
        sun.sun_family = AF_UNIX;
        snprintf(sun.sun_path, sizeof sun.sun_path, "%s", addr + 5);
        fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
        if (fd < 0 || connect(fd, (struct sockaddr *)&sun, sizeof sun)) {
            if (fd >= 0)
                close(fd);
            return -1;
        }
        return fd;
    }
    if (strncmp(addr, "tcp://", 6))
        return -1;
    char host[64];
    const char *colon = strrchr(addr + 6, ':');
    if (!colon)
        return -1;
    snprintf(host, sizeof host, "%.*s", (int)(colon - addr - 6), addr + 6);
    struct sockaddr_in sin;
    memset(&sin, 0, sizeof sin);
    sin.sin_family = AF_INET;
    sin.sin_port = htons((uint16_t)atoi(colon + 1));
    if (inet_pton(AF_INET, host, &sin.sin_addr) != 1)
        return -1;
    fd = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd < 0 || connect(fd, (struct sockaddr *)&sin, sizeof sin)) {
        if (fd >= 0)
            close(fd);
        return -1;
    }
    return fd;
}

/* ---- client ---- */

/* The bases of diff records: the client's blocks, when it is live at the DELTA's base. */
static int tclient_base(void *u, uint64_t epoch, uint64_t base_seq, block_id id, uint64_t want, const mesh **m,
                        uint64_t *rev)
{
    tclient *c = u;
    if (!c->live || epoch != c->epoch || base_seq != c->seq)
        return 1;
    *m = mesh_store_find(c->store, id, rev);
    if (!*m || *rev != want) {
        c->base_misses++; /* the server sent an edit of a revision we do not hold */
        return 1;
    }
    c->base_hits++;
    return 0;
}

int tclient_open(tclient *c, const char *addr)
{
    memset(c, 0, sizeof *c);
    c->fd = harness_connect(addr);
    if (c->fd < 0)
        return -1;
    c->dec = proto_decoder_new(0);
    proto_decoder_check_seq(c->dec, 0);
    proto_decoder_set_bases(c->dec, &(proto_base_src){tclient_base, c}); /* (c must not move) */
    c->store = mesh_store_new();
    return c->dec && c->store ? 0 : -1;
}

void tclient_close(tclient *c)
{
    if (c->fd >= 0)
        close(c->fd);
    c->fd = -1;
    proto_decoder_free(c->dec);
    mesh_store_free(c->store);
    c->dec = NULL;
    c->store = NULL;
}

static int send_all(int fd, const uint8_t *p, size_t n)
{
    while (n) {
        ssize_t w = send(fd, p, n, MSG_NOSIGNAL);
        if (w < 0 && errno == EINTR)
            continue;
        if (w <= 0)
            return -1;
        p += w;
        n -= (size_t)w;
    }
    return 0;
}

int tclient_send(tclient *c, proto_msg *m)
{
    proto_buf b = {0};
    m->h.version = PROTO_VERSION;
    m->h.seq = c->hseq++;
    int rc = proto_encode(&b, m, PROTO_CODING_RAW);
    if (rc == 0)
        rc = send_all(c->fd, b.p, b.n);
    proto_buf_free(&b);
    return rc;
}

int tclient_hello(tclient *c, const char *token, uint32_t codings)
{
    proto_msg m;
    memset(&m, 0, sizeof m);
    m.h.type = PROTO_HELLO;
    m.u.hello.version_min = m.u.hello.version_max = PROTO_VERSION;
    m.u.hello.codings = codings;
    snprintf(m.u.hello.token, sizeof m.u.hello.token, "%s", token ? token : "");
    snprintf(m.u.hello.name, sizeof m.u.hello.name, "harness");
    return tclient_send(c, &m);
}

static void apply_blocks(tclient *c, proto_blocks *x)
{
    for (size_t i = 0; i < x->d.n; i++) {
        block_update *u = &x->d.u[i];
        mesh_store_put(c->store, u->id, u->revision, &u->m);  /* takes the mesh when it applies */
    }
}

static void handle(tclient *c, proto_msg *m)
{
    switch (m->h.type) {
    case PROTO_WELCOME:
        c->welcome = m->u.welcome;
        c->welcomed = 1;
        c->epoch = m->u.welcome.epoch;
        break;
    case PROTO_SNAPSHOT:
        if (m->h.flags & PROTO_FLAG_BEGIN) {
            mesh_store_clear(c->store);
            c->in_snapshot = 1;
            c->live = 0;
        }
        if (!c->in_snapshot)
            c->gaps++;
        apply_blocks(c, &m->u.blocks);
        if (m->h.flags & PROTO_FLAG_END) {
            c->in_snapshot = 0;
            c->live = 1;
            c->epoch = m->u.blocks.d.epoch;
            c->seq = m->u.blocks.d.seq;
            c->snapshots++;
        }
        break;
    case PROTO_DELTA:
        if (!c->live || m->u.blocks.base_seq != c->seq || m->u.blocks.d.epoch != c->epoch || c->base_misses) {
            c->gaps++;
            break;
        }
        apply_blocks(c, &m->u.blocks);
        c->seq = m->u.blocks.d.seq;
        c->deltas++;
        break;
    case PROTO_STATS:
        c->stats = m->u.stats;
        c->stats_count++;
        break;
    case PROTO_BYE:
        c->got_bye = 1;
        break;
    case PROTO_ERROR:
        c->error_code = m->u.error.code;
        break;
    default:
        break;
    }
}

int tclient_feed(tclient *c, const uint8_t *p, size_t n)
{
    c->bytes += (uint64_t)n;
    while (n) {
        proto_msg m;
        int rc = proto_decoder_next(c->dec, &p, &n, &m);
        if (rc < 0) {
            fprintf(stderr, "harness: decode error %s\n", proto_err_name(rc));
            return -1;
        }
        if (rc == 0)
            break;
        if (c->on_msg)
            c->on_msg(c, &m);
        handle(c, &m);
        proto_msg_free(&m);
    }
    return 0;
}

int tclient_pump(tclient *c, int timeout_ms)
{
    uint64_t end = fcc_now_ms() + (uint64_t)timeout_ms;
    uint8_t buf[65536];
    for (;;) {
        int left = (int)(end > fcc_now_ms() ? end - fcc_now_ms() : 0);
        struct pollfd pf = {.fd = c->fd, .events = POLLIN};
        int pr = poll(&pf, 1, left);
        if (pr <= 0)
            return 0;
        ssize_t r = recv(c->fd, buf, sizeof buf, MSG_DONTWAIT);
        if (r == 0) {
            c->closed = 1;
            return 0;
        }
        if (r < 0) {
            if (errno == EAGAIN || errno == EINTR)
                continue;
            c->closed = 1;
            return 0;
        }
        if (tclient_feed(c, buf, (size_t)r) < 0)
            return -1;
        if (!left)
            return 0;
    }
}

int64_t tclient_stat(const tclient *c, const char *key)
{
    for (unsigned i = 0; i < c->stats.n; i++)
        if (!strcmp(c->stats.e[i].key, key))
            return c->stats.e[i].kind == PROTO_STAT_U64 ? (int64_t)c->stats.e[i].v.u : (int64_t)c->stats.e[i].v.f;
    return -1;
}

int tclient_wait_quiet(tclient *c, int timeout_ms)
{
    uint64_t end = fcc_now_ms() + (uint64_t)harness_ms(timeout_ms);
    while (fcc_now_ms() < end && !c->closed) {
        proto_msg m;
        memset(&m, 0, sizeof m);
        m.h.type = PROTO_STATS;
        if (tclient_send(c, &m)) {
            fprintf(stderr, "harness: send failed: %s\n", strerror(errno));
            return -1;
        }
        uint64_t want = c->stats_count + 1;
        uint64_t until = fcc_now_ms() + 2000;
        while (c->stats_count < want && fcc_now_ms() < until && !c->closed)
            if (tclient_pump(c, 50) < 0)
                return -1;
        int64_t in = tclient_stat(c, "frames_in"), settled = tclient_stat(c, "frames_settled"),
                dropped = tclient_stat(c, "frames_dropped"), running = tclient_stat(c, "sources_running"),
                wseq = tclient_stat(c, "worker_seq");
        if (c->live && running == 0 && settled + dropped == in && (uint64_t)wseq == c->seq)
            return 0;
        tclient_pump(c, 50);
    }
    fprintf(stderr, "harness: not quiet: live %d closed %d seq %llu gaps %d error %d; stats:", c->live, c->closed,
            (unsigned long long)c->seq, c->gaps, c->error_code);
    for (unsigned i = 0; i < c->stats.n; i++)
        fprintf(stderr, " %s=%llu", c->stats.e[i].key,
                c->stats.e[i].kind == PROTO_STAT_U64 ? (unsigned long long)c->stats.e[i].v.u
                                                     : (unsigned long long)c->stats.e[i].v.f);
    fprintf(stderr, "\n");
    return -1;
}

int tclient_mesh(const tclient *c, mesh *out) { return mesh_store_union(c->store, out); }
