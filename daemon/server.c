/* The network thread (see server.h). */
#define _GNU_SOURCE 1 /* accept4 */
#include "daemon/server.h"
#include "base/clock.h"
#include <arpa/inet.h>
#include <errno.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <fcntl.h>
#include <sys/resource.h>
#include <sys/signalfd.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/timerfd.h>
#include <sys/un.h>
#include <unistd.h>
#include "daemon/event_loop.h"
#include "daemon/publisher.h"
#include "daemon/session.h"

typedef struct listener {
    int fd;
    listen_addr a;      /* actual address (tcp port filled in) */
    server *srv;
} listener;

struct server {
    fccmeshd *d;
    event_loop *loop;
    listener ls[CONFIG_MAX_LISTEN];
    int nls;
    int sigfd, timerfd;
    session **sess;
    int nsess, capsess;
    session_env env;
    uint64_t bytes_out, errors, refused, accepted;
    uint64_t last_stats_ns;
    int signo;
    int spare_fd;             /* reserve descriptor: freed to accept-and-refuse at EMFILE */
    struct auth_peer {
        char key[64];
        uint32_t fails;           /* in the window */
        uint64_t window_ns;       /* start of the window */
        uint64_t blocked_until_ns;
    } peers[64];
    uint64_t auth_log_ns, auth_log_suppressed;
    int accept_paused;        /* listeners out of the loop until a descriptor frees */
    uint64_t accept_log_ns, accept_log_suppressed;
};

static int bind_tcp(listener *l, char *err, size_t errlen)
{
    int fd = socket(l->a.family, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (fd < 0) {
        snprintf(err, errlen, "socket: %s", strerror(errno));
        return -1;
    }
    int one = 1;
    setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    struct sockaddr_storage ss;
    socklen_t sl;
    memset(&ss, 0, sizeof ss);
    if (l->a.family == AF_INET) {
        struct sockaddr_in *sin = (struct sockaddr_in *)&ss;
        sin->sin_family = AF_INET;
        sin->sin_port = htons((uint16_t)l->a.port);
        inet_pton(AF_INET, l->a.host, &sin->sin_addr);
        sl = sizeof *sin;
    } else {
        struct sockaddr_in6 *s6 = (struct sockaddr_in6 *)&ss;
        s6->sin6_family = AF_INET6;
        s6->sin6_port = htons((uint16_t)l->a.port);
        inet_pton(AF_INET6, l->a.host, &s6->sin6_addr);
        setsockopt(fd, IPPROTO_IPV6, IPV6_V6ONLY, &one, sizeof one);
        sl = sizeof *s6;
    }
    char name[200];
    listen_addr_format(&l->a, name, sizeof name);
    if (bind(fd, (struct sockaddr *)&ss, sl) || listen(fd, 128)) {
        snprintf(err, errlen, "cannot listen on %s: %s", name, strerror(errno));
        close(fd);
        return -1;
    }
    sl = sizeof ss;
    if (getsockname(fd, (struct sockaddr *)&ss, &sl) == 0)
        l->a.port = ntohs(l->a.family == AF_INET ? ((struct sockaddr_in *)&ss)->sin_port
                                                 : ((struct sockaddr_in6 *)&ss)->sin6_port);
    l->fd = fd;
    return 0;
}

static int bind_unix(listener *l, char *err, size_t errlen)
{
    struct sockaddr_un sun;
    memset(&sun, 0, sizeof sun);
    sun.sun_family = AF_UNIX;
    snprintf(sun.sun_path, sizeof sun.sun_path, "%s", l->a.path);
    int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (fd < 0) {
        snprintf(err, errlen, "socket: %s", strerror(errno));
        return -1;
    }
    /* a leftover socket file from a dead daemon is replaced; a live one is not */
    struct stat st;
    if (lstat(l->a.path, &st) == 0) {
        if (!S_ISSOCK(st.st_mode)) {
            snprintf(err, errlen, "cannot listen on unix:%s: exists and is not a socket", l->a.path);
            close(fd);
            return -1;
        }
        int probe = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
        if (probe >= 0 && connect(probe, (struct sockaddr *)&sun, sizeof sun) == 0) {
            close(probe);
            snprintf(err, errlen, "cannot listen on unix:%s: another server is listening there", l->a.path);
            close(fd);
            return -1;
        }
        if (probe >= 0)
            close(probe);
        unlink(l->a.path);
    }
    mode_t old = umask(0117);   /* socket file mode 0660 */
    int rc = bind(fd, (struct sockaddr *)&sun, sizeof sun);
    umask(old);
    if (rc || chmod(l->a.path, 0660) || listen(fd, 128)) {
        snprintf(err, errlen, "cannot listen on unix:%s: %s", l->a.path, strerror(errno));
        close(fd);
        return -1;
    }
    l->fd = fd;
    return 0;
}

static void fill_stats(void *ud, proto_stats *st);
static int on_pose(void *ud, const proto_pose *p, char *why, size_t whylen);

/* ---- failed tokens: logged (rate-limited), throttled per peer ---- */

#define AUTH_WINDOW_NS 10000000000ull   /* failures counted over 10 s */
#define AUTH_FAILS_MAX 5                /* this many in the window: the peer waits */
#define AUTH_BLOCK_NS 10000000000ull    /* for 10 s */

static struct auth_peer *auth_peer_find(server *s, const char *key, int create, uint64_t now)
{
    struct auth_peer *lru = &s->peers[0];
    for (size_t i = 0; i < sizeof s->peers / sizeof s->peers[0]; i++) {
        struct auth_peer *p = &s->peers[i];
        if (p->key[0] && !strcmp(p->key, key))
            return p;
        if (!p->key[0] || p->window_ns < lru->window_ns)
            lru = p;
    }
    if (!create)
        return NULL;
    memset(lru, 0, sizeof *lru);
    snprintf(lru->key, sizeof lru->key, "%s", key);
    lru->window_ns = now;
    return lru;
}

static int auth_throttled(void *ud, const char *peer, uint64_t now)
{
    struct auth_peer *p = auth_peer_find(ud, peer, 0, now);
    return p && now < p->blocked_until_ns;
}

static void auth_failed(void *ud, const char *peer, uint64_t now)
{
    server *s = ud;
    struct auth_peer *p = auth_peer_find(s, peer, 1, now);
    if (now - p->window_ns > AUTH_WINDOW_NS) {
        p->window_ns = now;
        p->fails = 0;
    }
    p->fails++;
    if (p->fails >= AUTH_FAILS_MAX && now >= p->blocked_until_ns) {
        p->blocked_until_ns = now + AUTH_BLOCK_NS;
        dlog(LOG_WARN, "%u failed token attempts from %s in %.0f s: refusing its HELLOs for %.0f s", p->fails,
             peer[0] ? peer : "?", AUTH_WINDOW_NS / 1e9, AUTH_BLOCK_NS / 1e9);
        p->fails = 0;
        p->window_ns = now;
        return;
    }
    if (s->auth_log_ns && now - s->auth_log_ns < AUTH_WINDOW_NS) {
        s->auth_log_suppressed++;
        return;
    }
    if (s->auth_log_suppressed)
        dlog(LOG_WARN, "bad token from %s (%llu more bad tokens since the last report)", peer[0] ? peer : "?",
             (unsigned long long)s->auth_log_suppressed);
    else
        dlog(LOG_WARN, "bad token from %s", peer[0] ? peer : "?");
    s->auth_log_ns = now;
    s->auth_log_suppressed = 0;
}

/* The peer of an accepted connection: its address (tcp) or user id (unix). */
static void peer_name(int fd, listen_kind kind, char *out, size_t n)
{
    out[0] = 0;
    if (kind == LISTEN_UNIX) {
        struct ucred cr;
        socklen_t l = sizeof cr;
        if (getsockopt(fd, SOL_SOCKET, SO_PEERCRED, &cr, &l) == 0)
            snprintf(out, n, "uid %u", (unsigned)cr.uid);
        return;
    }
    struct sockaddr_storage ss;
    socklen_t sl = sizeof ss;
    if (getpeername(fd, (struct sockaddr *)&ss, &sl))
        return;
    if (ss.ss_family == AF_INET)
        inet_ntop(AF_INET, &((struct sockaddr_in *)&ss)->sin_addr, out, (socklen_t)n);
    else if (ss.ss_family == AF_INET6)
        inet_ntop(AF_INET6, &((struct sockaddr_in6 *)&ss)->sin6_addr, out, (socklen_t)n);
}

/* Descriptors besides the clients': listeners, epoll, signal/timer/event fds, the reserve,
 * sources, state and log files, the web bridge. */
#define NOFILE_OVERHEAD 64

/* Raise the soft RLIMIT_NOFILE to what --max-clients needs, or say that it cannot. */
static void raise_nofile(int max_clients)
{
    struct rlimit rl;
    if (getrlimit(RLIMIT_NOFILE, &rl))
        return;
    rlim_t need = (rlim_t)max_clients + NOFILE_OVERHEAD;
    if (rl.rlim_cur != RLIM_INFINITY && rl.rlim_cur < need) {
        rlim_t want = rl.rlim_max == RLIM_INFINITY || rl.rlim_max >= need ? need : rl.rlim_max;
        rlim_t old = rl.rlim_cur;
        rl.rlim_cur = want;
        if (want > old && setrlimit(RLIMIT_NOFILE, &rl) == 0)
            dlog(LOG_INFO, "raised the open-file limit from %llu to %llu", (unsigned long long)old,
                 (unsigned long long)want);
        else
            rl.rlim_cur = old;
    }
    if (rl.rlim_cur != RLIM_INFINITY && rl.rlim_cur < need)
        dlog(LOG_WARN,
             "--max-clients %d needs %llu open files but the limit is %llu (hard limit %llu): clients past "
             "about %lld get E_FULL; raise it with ulimit -n or LimitNOFILE=",
             max_clients, (unsigned long long)need, (unsigned long long)rl.rlim_cur,
             (unsigned long long)rl.rlim_max, (long long)rl.rlim_cur - NOFILE_OVERHEAD);
}

server *server_new(fccmeshd *d, char *err, size_t errlen)
{
    server *s = calloc(1, sizeof *s);
    if (!s) {
        snprintf(err, errlen, "out of memory");
        return NULL;
    }
    s->sigfd = s->timerfd = -1;
    s->d = d;
    raise_nofile(d->cfg.max_clients);
    s->spare_fd = open("/dev/null", O_RDONLY | O_CLOEXEC);
    for (int i = 0; i < d->cfg.n_listen; i++) {
        listener *l = &s->ls[i];
        l->fd = -1;
        l->a = d->cfg.listen[i];
        l->srv = s;
        int rc = l->a.kind == LISTEN_UNIX ? bind_unix(l, err, errlen) : bind_tcp(l, err, errlen);
        if (rc) {
            server_free(s);
            return NULL;
        }
        s->nls++;
    }
    sigset_t set;
    sigemptyset(&set);
    sigaddset(&set, SIGTERM);
    sigaddset(&set, SIGINT);
    s->sigfd = signalfd(-1, &set, SFD_NONBLOCK | SFD_CLOEXEC);
    s->timerfd = timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC);
    s->loop = evloop_new();
    if (s->sigfd < 0 || s->timerfd < 0 || !s->loop) {
        snprintf(err, errlen, "cannot set up the event loop: %s", strerror(errno));
        server_free(s);
        return NULL;
    }
    s->env.cfg = &d->cfg;
    s->env.pub = d->pub;
    s->env.lattice = grid_lattice(d->grid);
    s->env.xf = *grid_xf(d->grid);
    s->env.method = d->ex->name;
    s->env.bytes_out = &s->bytes_out;
    s->env.errors = &s->errors;
    s->env.fill_stats = fill_stats;
    s->env.on_pose = on_pose;
    s->env.auth_throttled = auth_throttled;
    s->env.auth_failed = auth_failed;
    s->env.ud = s;
    return s;
}

void server_listen_name(const server *s, int i, char *out, size_t n) { listen_addr_format(&s->ls[i].a, out, n); }

static void resume_accepting(server *s);

static void drop_session(server *s, int i)
{
    session *x = s->sess[i];
    evloop_del(s->loop, session_fd(x));
    session_free(x);
    s->sess[i] = s->sess[--s->nsess];
    resume_accepting(s);   /* a descriptor is free again */
}

void server_free(server *s)
{
    if (!s)
        return;
    while (s->nsess)
        drop_session(s, s->nsess - 1);
    free(s->sess);
    for (int i = 0; i < s->nls; i++) {
        if (s->ls[i].fd >= 0)
            close(s->ls[i].fd);
        if (s->ls[i].a.kind == LISTEN_UNIX)
            unlink(s->ls[i].a.path);
    }
    if (s->sigfd >= 0)
        close(s->sigfd);
    if (s->spare_fd >= 0)
        close(s->spare_fd);
    if (s->timerfd >= 0)
        close(s->timerfd);
    evloop_free(s->loop);
    free(s);
}

/* ---- stats ---- */

static void stat_u(proto_stats *st, const char *k, uint64_t v)
{
    if (st->n >= PROTO_MAX_STATS)
        return;
    proto_stat *e = &st->e[st->n++];
    snprintf(e->key, sizeof e->key, "%s", k);
    e->kind = PROTO_STAT_U64;
    e->v.u = v;
}

static void stat_f(proto_stats *st, const char *k, double v)
{
    if (st->n >= PROTO_MAX_STATS)
        return;
    proto_stat *e = &st->e[st->n++];
    snprintf(e->key, sizeof e->key, "%s", k);
    e->kind = PROTO_STAT_F64;
    e->v.f = v;
}

static void fill_stats(void *ud, proto_stats *st)
{
    server *s = ud;
    fccmeshd *d = s->d;
    const mesh_store *ms = publisher_store(d->pub);
    size_t pend = 0, mem = 0;
    for (int i = 0; i < s->nsess; i++) {
        size_t p = session_pending(s->sess[i]);
        if (p > pend)
            pend = p;
        mem += session_bytes(s->sess[i]);
    }
    st->n = 0;
    stat_u(st, "frames_in", atomic_load(&d->c.frames_in));
    stat_u(st, "frames_dropped", frame_queue_dropped(d->frames));
    stat_u(st, "frames_bad", atomic_load(&d->c.frames_bad));
    stat_u(st, "frames_integrated", atomic_load(&d->c.frames_done));
    stat_u(st, "dirty_blocks", atomic_load(&d->c.dirty_blocks));
    stat_f(st, "march_ms", (double)atomic_load(&d->c.march_us_last) / 1000.0);
    stat_f(st, "march_ms_total", (double)atomic_load(&d->c.march_us_total) / 1000.0);
    stat_f(st, "integrate_ms_total", (double)atomic_load(&d->c.integrate_us_total) / 1000.0);
    stat_u(st, "frames_settled", atomic_load(&d->c.frames_settled));
    stat_u(st, "worker_seq", atomic_load(&d->c.worker_seq));
    stat_u(st, "deltas", atomic_load(&d->c.deltas));
    stat_u(st, "clients", (uint64_t)s->nsess);
    stat_u(st, "clients_refused", s->refused);
    stat_u(st, "clients_cut", s->errors);
    stat_u(st, "bytes_out", s->bytes_out);
    stat_u(st, "triangles", mesh_store_triangles(ms));
    stat_u(st, "blocks", mesh_store_count(ms));
    stat_u(st, "block_ids", mesh_store_ids(ms));
    stat_u(st, "epoch", publisher_epoch(d->pub));
    stat_u(st, "seq", publisher_seq(d->pub));
    stat_u(st, "pending_max", pend);
    stat_u(st, "session_bytes", mem);
    stat_u(st, "sources_running", (uint64_t)atomic_load(&d->c.sources_running));
    stat_u(st, "checkpoints", atomic_load(&d->checkpoints));
    stat_u(st, "checkpoint_failures", atomic_load(&d->checkpoint_failures));
    stat_u(st, "checkpoint_frames", atomic_load(&d->checkpoint_frames));
    stat_f(st, "checkpoint_copy_ms", (double)atomic_load(&d->checkpoint_copy_us_last) / 1000.0);
    stat_f(st, "checkpoint_write_ms", (double)atomic_load(&d->checkpoint_write_us_last) / 1000.0);
    /* poses, in total and per source (sN_: the N-th --source) */
    uint64_t rx = 0, back = 0, nop = 0;
    for (int i = 0; i < d->n_cap; i++) {
        rx += d->cap[i].poses_rx;
        back += d->cap[i].poses_backwards;
        nop += atomic_load(&d->cap[i].no_pose);
    }
    stat_u(st, "poses_received", rx);
    stat_u(st, "poses_backwards", back);
    stat_u(st, "frames_no_pose", nop);
    for (int i = 0; i < d->n_cap && st->n + 4 <= PROTO_MAX_STATS; i++) {
        char k[PROTO_MAX_STAT_KEY + 1];
        snprintf(k, sizeof k, "s%d_frames", i);
        stat_u(st, k, atomic_load(&d->cap[i].frames));
        snprintf(k, sizeof k, "s%d_no_pose", i);
        stat_u(st, k, atomic_load(&d->cap[i].no_pose));
        snprintf(k, sizeof k, "s%d_poses", i);
        stat_u(st, k, d->cap[i].poses_rx);
        snprintf(k, sizeof k, "s%d_pose_lag_ms", i);
        stat_f(st, k, (double)atomic_load(&d->cap[i].pose_lag_us) / 1000.0);
    }
}

static int on_pose(void *ud, const proto_pose *p, char *why, size_t whylen)
{
    server *s = ud;
    fccmeshd *d = s->d;
    for (int i = 0; i < d->n_cap; i++) {
        capture_ctx *cx = &d->cap[i];
        if (!cx->src || strcmp(cx->src->name, p->source))
            continue;
        if (!source_pose_stream(cx->src)) {
            snprintf(why, whylen, "POSE for source '%s', which was not opened with poses=stream", p->source);
            return -PROTO_E_VALUE;
        }
        pose_sample ps;
        ps.t_ns = p->timestamp_ns;
        memcpy(ps.p, p->p, sizeof ps.p);
        memcpy(ps.q, p->q, sizeof ps.q);
        int r = source_push_pose(cx->src, &ps);
        if (r == 1) {
            cx->poses_backwards++;
            if (cx->poses_backwards <= 10 || cx->poses_backwards % 1000 == 0)
                dlog(LOG_WARN, "source %s: POSE at %.9f s is not after the previous one: dropped (%llu so far)",
                     p->source, (double)p->timestamp_ns * 1e-9, (unsigned long long)cx->poses_backwards);
        } else if (r == 0) {
            cx->poses_rx++;
        }
        return 0;
    }
    size_t k = (size_t)snprintf(why, whylen, "POSE for unknown source '%s' (sources:", p->source);
    for (int i = 0; i < d->n_cap && k < whylen; i++)
        k += (size_t)snprintf(why + k, whylen - k, " %s", d->cap[i].src ? d->cap[i].src->name : "?");
    if (k < whylen)
        snprintf(why + k, whylen - k, ")");
    return -PROTO_E_VALUE;
}

/* ---- events ---- */

static void update_interest(server *s, session *x)
{
    evloop_mod(s->loop, session_fd(x), (session_wants_read(x) ? EV_READ : 0) | (session_wants_write(x) ? EV_WRITE : 0));
}

static int find_session(server *s, int fd)
{
    for (int i = 0; i < s->nsess; i++)
        if (session_fd(s->sess[i]) == fd)
            return i;
    return -1;
}

static void on_session(event_loop *l, int fd, uint32_t ev, void *ud)
{
    server *s = ud;
    int i = find_session(s, fd);
    if (i < 0)
        return;
    session *x = s->sess[i];
    uint64_t now = fcc_now_ns();
    if (ev & EV_READ)
        session_on_readable(x, now);
    else if ((ev & EV_HUP) && session_get_state(x) != SESSION_DEAD)
        session_on_hangup(x, now);
    if ((ev & EV_WRITE) && session_get_state(x) != SESSION_DEAD)
        session_on_writable(x, now);
    if (session_get_state(x) == SESSION_DEAD) {
        dlog(LOG_DEBUG, "client fd %d closed", fd);
        drop_session(s, i);
        return;
    }
    update_interest(s, x);
    (void)l;
}

static void refuse(int fd, int code, const char *text)
{
    proto_msg m;
    memset(&m, 0, sizeof m);
    m.h.type = PROTO_ERROR;
    m.h.version = PROTO_VERSION;
    m.u.error.code = (uint16_t)code;
    snprintf(m.u.error.text, sizeof m.u.error.text, "%s", text);
    proto_buf b = {0};
    if (proto_encode(&b, &m, PROTO_CODING_RAW) == 0) {
        ssize_t w = send(fd, b.p, b.n, MSG_NOSIGNAL | MSG_DONTWAIT);
        (void)w;
    }
    proto_buf_free(&b);
    shutdown(fd, SHUT_WR);
    close(fd);
}

#define SESSION_KERNEL_SNDBUF (256 * 1024)

/* A repeated warning at most every 10 s, with the number of repeats left out. */
static void accept_warn(server *s, const char *what)
{
    uint64_t now = fcc_now_ns();
    if (s->accept_log_ns && now - s->accept_log_ns < 10000000000ull) {
        s->accept_log_suppressed++;
        return;
    }
    if (s->accept_log_suppressed)
        dlog(LOG_WARN, "accept: %s (%llu more since the last report)", what,
             (unsigned long long)s->accept_log_suppressed);
    else
        dlog(LOG_WARN, "accept: %s", what);
    s->accept_log_ns = now;
    s->accept_log_suppressed = 0;
}

static void pause_accepting(server *s)
{
    if (s->accept_paused)
        return;
    for (int i = 0; i < s->nls; i++)
        evloop_mod(s->loop, s->ls[i].fd, 0);
    s->accept_paused = 1;
}

static void resume_accepting(server *s)
{
    if (!s->accept_paused || !s->loop)
        return;
    if (s->spare_fd < 0)
        s->spare_fd = open("/dev/null", O_RDONLY | O_CLOEXEC);
    for (int i = 0; i < s->nls; i++)
        evloop_mod(s->loop, s->ls[i].fd, EV_READ);
    s->accept_paused = 0;
}

/* Out of descriptors: give up the reserve one to accept a waiting connection and refuse it
 * with E_FULL (so it is not left hanging), then take the reserve back. When even that fails
 * the listeners leave the loop until a session closes or the next timer tick. */
static void on_no_descriptors(server *s, int lfd, int e)
{
    char what[160];
    snprintf(what, sizeof what, "%s; refusing new clients with E_FULL until descriptors free up", strerror(e));
    accept_warn(s, what);
    for (int k = 0; k < 64 && s->spare_fd >= 0; k++) {
        close(s->spare_fd);
        s->spare_fd = -1;
        int c = accept4(lfd, NULL, NULL, SOCK_NONBLOCK | SOCK_CLOEXEC);
        if (c >= 0) {
            s->refused++;
            refuse(c, PROTO_E_FULL, "server out of file descriptors");
        }
        s->spare_fd = open("/dev/null", O_RDONLY | O_CLOEXEC);
        if (c < 0)
            break;
    }
    pause_accepting(s);
}

/* Pending handshakes (no HELLO yet) hold at most half the client slots (all of them up to 8). */
static int handshake_cap(const server *s)
{
    int m = s->d->cfg.max_clients;
    return m <= 8 ? m : (m / 2 > 8 ? m / 2 : 8);
}

/* A handshake older than this may be evicted for a new connection when slots are short. */
#define EVICT_HANDSHAKE_NS 1000000000ull

/* Make room for a new connection: 1 if it may be accepted. Over the pending-handshake cap or
 * max-clients, the oldest pending handshake goes if it is old enough (slowloris cannot hold
 * the slots), else the newcomer is refused. */
static int make_room(server *s, uint64_t now)
{
    int pend = 0, oldest = -1;
    if (s->nsess >= s->d->cfg.max_clients || s->nsess >= handshake_cap(s)) {
        /* first take the HELLOs that have arrived (connections accepted in a burst) */
        for (int i = 0; i < s->nsess;) {
            session *x = s->sess[i];
            if (session_get_state(x) == SESSION_HELLO_WAIT) {
                session_on_readable(x, now);
                if (session_get_state(x) == SESSION_DEAD) {
                    drop_session(s, i);
                    continue;
                }
                update_interest(s, x);
            }
            i++;
        }
    }
    for (int i = 0; i < s->nsess; i++) {
        if (session_get_state(s->sess[i]) != SESSION_HELLO_WAIT)
            continue;
        pend++;
        if (oldest < 0 || session_born_ns(s->sess[i]) < session_born_ns(s->sess[oldest]))
            oldest = i;
    }
    if (s->nsess < s->d->cfg.max_clients && pend < handshake_cap(s))
        return 1;
    if (oldest < 0 || now - session_born_ns(s->sess[oldest]) < EVICT_HANDSHAKE_NS)
        return 0;
    session *x = s->sess[oldest];
    session_send_error(x, PROTO_E_TIMEOUT, "handshake too slow: closed to admit another client");
    session_progress(x, now);
    drop_session(s, oldest);
    return 1;
}

static void on_listener(event_loop *l, int fd, uint32_t ev, void *ud)
{
    listener *ls = ud;
    server *s = ls->srv;
    for (int k = 0; k < 64 && !s->accept_paused; k++) {
        int c = accept4(fd, NULL, NULL, SOCK_NONBLOCK | SOCK_CLOEXEC);
        if (c < 0) {
            if (errno == EINTR || errno == ECONNABORTED)
                continue;
            if (errno == EMFILE || errno == ENFILE || errno == ENOBUFS || errno == ENOMEM) {
                on_no_descriptors(s, fd, errno);
                break;
            }
            if (errno != EAGAIN && errno != EWOULDBLOCK)
                accept_warn(s, strerror(errno));
            break;
        }
        uint64_t now = fcc_now_ns();
        if (!make_room(s, now)) {
            s->refused++;
            refuse(c, PROTO_E_FULL, "too many clients");
            continue;
        }
        if (ls->a.kind == LISTEN_TCP) {
            int one = 1;
            setsockopt(c, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
        }
        /* cap the kernel's send buffer too (TCP autotuning would let it reach megabytes per
         * client): a stalled client then costs its session bound plus this, nothing more */
        int sndbuf = SESSION_KERNEL_SNDBUF;
        setsockopt(c, SOL_SOCKET, SO_SNDBUF, &sndbuf, sizeof sndbuf);
        if (s->nsess == s->capsess) {
            int nc = s->capsess ? 2 * s->capsess : 16;
            session **ns = realloc(s->sess, (size_t)nc * sizeof *ns);
            if (!ns) {
                close(c);
                continue;
            }
            s->sess = ns;
            s->capsess = nc;
        }
        session *x = session_new(c, &s->env, now);
        if (!x || evloop_add(l, c, EV_READ, on_session, s)) {
            if (x)
                session_free(x);
            else
                close(c);
            continue;
        }
        char peer[64];
        peer_name(c, ls->a.kind, peer, sizeof peer);
        session_set_peer(x, peer);
        s->sess[s->nsess++] = x;
        s->accepted++;
        dlog(LOG_DEBUG, "client fd %d connected (%d clients)", c, s->nsess);
    }
    (void)ev;
}

/* FCCMESHD_LATENCY_LOG=FILE: one line "seq t_in_ns t_pub_ns" per delta (CLOCK_MONOTONIC), for
 * `fccmesh-bench e2e`, which matches them with the times its clients applied each seq. */
static FILE *latency_log(void)
{
    static int tried;
    static FILE *f;
    if (!tried++) {
        const char *p = getenv("FCCMESHD_LATENCY_LOG");
        if (p && *p)
            f = fopen(p, "w");
    }
    return f;
}

static void fanout(const pub_delta *pd, void *ud)
{
    server *s = ud;
    FILE *lf = latency_log();
    if (lf) {
        fprintf(lf, "%llu %llu %llu\n", (unsigned long long)pd->seq, (unsigned long long)pd->t_in_ns,
                (unsigned long long)fcc_now_ns());
        fflush(lf);
    }
    for (int i = 0; i < s->nsess; i++)
        session_on_delta(s->sess[i], pd);
}

static void after_all(server *s)
{
    uint64_t now = fcc_now_ns();
    for (int i = 0; i < s->nsess;) {
        session *x = s->sess[i];
        session_progress(x, now);
        if (session_get_state(x) == SESSION_DEAD) {
            drop_session(s, i);
            continue;
        }
        update_interest(s, x);
        i++;
    }
}

static void on_wake(event_loop *l, int fd, uint32_t ev, void *ud)
{
    server *s = ud;
    if (publisher_drain(s->d->pub, fanout, s) < 0)
        dlog(LOG_ERROR, "out of memory applying a delta");
    after_all(s);
    (void)l;
    (void)fd;
    (void)ev;
}

static void on_timer(event_loop *l, int fd, uint32_t ev, void *ud)
{
    server *s = ud;
    uint64_t n;
    ssize_t r = read(fd, &n, sizeof n);
    (void)r;
    uint64_t now = fcc_now_ns();
    resume_accepting(s);   /* after EMFILE: try again each tick (accept pauses again if still out) */
    for (int i = 0; i < s->nsess; i++)
        session_check_idle(s->sess[i], now, s->d->cfg.idle_timeout);
    double iv = s->d->cfg.stats_interval;
    if (iv > 0 && (double)(now - s->last_stats_ns) >= iv * 1e9) {
        s->last_stats_ns = now;
        for (int i = 0; i < s->nsess; i++)
            session_send_stats(s->sess[i]);
    }
    after_all(s);
    (void)l;
    (void)ev;
}

static void on_signal(event_loop *l, int fd, uint32_t ev, void *ud)
{
    server *s = ud;
    struct signalfd_siginfo si;
    if (read(fd, &si, sizeof si) == (ssize_t)sizeof si) {
        s->signo = (int)si.ssi_signo;
        evloop_stop(l);
    }
    (void)ev;
}

int server_run(server *s)
{
    for (int i = 0; i < s->nls; i++)
        if (evloop_add(s->loop, s->ls[i].fd, EV_READ, on_listener, &s->ls[i]))
            return -1;
    if (evloop_add(s->loop, publisher_wake_fd(s->d->pub), EV_READ, on_wake, s) ||
        evloop_add(s->loop, s->sigfd, EV_READ, on_signal, s) ||
        evloop_add(s->loop, s->timerfd, EV_READ, on_timer, s))
        return -1;
    struct itimerspec its = {.it_interval = {0, 100000000L}, .it_value = {0, 100000000L}};
    timerfd_settime(s->timerfd, 0, &its, NULL);
    s->last_stats_ns = fcc_now_ns();
    while (!evloop_stopped(s->loop))
        if (evloop_run_once(s->loop, -1) < 0) {
            dlog(LOG_ERROR, "epoll: %s", strerror(errno));
            return -1;
        }
    /* stop taking clients; say BYE and give the BYEs a bounded time to drain */
    for (int i = 0; i < s->nls; i++)
        evloop_del(s->loop, s->ls[i].fd);
    evloop_del(s->loop, s->sigfd);
    evloop_del(s->loop, publisher_wake_fd(s->d->pub));
    for (int i = 0; i < s->nsess; i++)
        session_send_bye(s->sess[i], "server shutting down");
    after_all(s);
    uint64_t deadline = fcc_now_ns() + 1000000000ull;
    while (s->nsess && fcc_now_ns() < deadline) {
        evloop_run_once(s->loop, 50);
        after_all(s);
    }
    return s->signo;
}
