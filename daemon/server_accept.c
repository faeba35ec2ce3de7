/* The network thread's listeners and accepting (see server_int.h). */
#define _GNU_SOURCE 1 /* accept4 */
#include "daemon/server_int.h"
#include "base/clock.h"
#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

int srv_bind_tcp(listener *l, char *err, size_t errlen)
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

int srv_bind_unix(listener *l, char *err, size_t errlen)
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

int srv_auth_throttled(void *ud, const char *peer, uint64_t now)
{
    struct auth_peer *p = auth_peer_find(ud, peer, 0, now);
    return p && now < p->blocked_until_ns;
}

void srv_auth_failed(void *ud, const char *peer, uint64_t now)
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
void srv_raise_nofile(int max_clients)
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

/* ---- accepting ---- */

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

void srv_resume_accepting(server *s)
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

/* Make room for a new connection: 1 if it may be accepted. Over the pending-handshake cap or
 * max-clients, the HELLOs that have arrived are taken first, then the oldest handshake still
 * pending goes, however young (slowloris cannot hold the slots, and neither can connections
 * that are each dropped before some age: with a minimum age, a churn of silent connections
 * kept every newcomer out); with no handshake pending the newcomer is refused. An honest
 * client's HELLO comes one round trip after connecting, so it is evicted only if the cap's
 * worth of connections arrive within that round trip. */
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
                    srv_drop_session(s, i);
                    continue;
                }
                srv_update_interest(s, x);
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
    if (oldest < 0)
        return 0;
    session *x = s->sess[oldest];
    session_send_error(x, PROTO_E_TIMEOUT, "handshake too slow: closed to admit another client");
    session_progress(x, now);
    srv_drop_session(s, oldest);
    return 1;
}

/* A connected socket c becomes a session named peer (refused E_FULL when there is no room). */
static void admit(server *s, event_loop *l, int c, int tcp, const char *peer)
{
    uint64_t now = fcc_now_ns();
    if (!make_room(s, now)) {
        s->refused++;
        refuse(c, PROTO_E_FULL, "too many clients");
        return;
    }
    if (tcp) {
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
            return;
        }
        s->sess = ns;
        s->capsess = nc;
    }
    session *x = session_new(c, &s->env, now);
    if (!x || evloop_add(l, c, EV_READ, srv_on_session, s)) {
        if (x)
            session_free(x);
        else
            close(c);
        return;
    }
    session_set_peer(x, peer);
    s->sess[s->nsess++] = x;
    s->accepted++;
    dlog(LOG_DEBUG, "client fd %d connected (%d clients)", c, s->nsess);
}

void srv_on_listener(event_loop *l, int fd, uint32_t ev, void *ud)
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
        char peer[64];
        peer_name(c, ls->a.kind, peer, sizeof peer);
        admit(s, l, c, ls->a.kind == LISTEN_TCP, peer);
    }
    (void)ev;
}

/* ---- sockets handed over by other threads (server_adopt) ---- */

typedef struct adopt_rec { int fd; char peer[60]; } adopt_rec; /* < PIPE_BUF: written whole */

int server_adopt(server *s, int fd, const char *peer)
{
    adopt_rec r;
    memset(&r, 0, sizeof r);
    r.fd = fd;
    snprintf(r.peer, sizeof r.peer, "%s", peer ? peer : "");
    if (write(s->adopt_fd[1], &r, sizeof r) != (ssize_t)sizeof r) { /* (full: the network thread is stuck) */
        close(fd);
        return -1;
    }
    return 0;
}

void srv_on_adopt(event_loop *l, int fd, uint32_t ev, void *ud)
{
    server *s = ud;
    adopt_rec r;
    for (int k = 0; k < 64 && read(fd, &r, sizeof r) == (ssize_t)sizeof r; k++) {
        r.peer[sizeof r.peer - 1] = 0;
        admit(s, l, r.fd, 0, r.peer);
    }
    (void)ev;
}

void srv_adopt_close_pending(server *s)
{
    adopt_rec r;
    while (read(s->adopt_fd[0], &r, sizeof r) == (ssize_t)sizeof r)
        close(r.fd);
}
