/* The network thread (see server.h and server_int.h): set-up and the event dispatch. */
#define _GNU_SOURCE /* pipe2 */
#include "daemon/server_int.h"
#include "base/clock.h"
#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/signalfd.h>
#include <sys/timerfd.h>
#include <unistd.h>

server *server_new(fccmeshd *d, char *err, size_t errlen)
{
    server *s = calloc(1, sizeof *s);
    if (!s) {
        snprintf(err, errlen, "out of memory");
        return NULL;
    }
    s->sigfd = s->timerfd = -1;
    s->adopt_fd[0] = s->adopt_fd[1] = -1;
    s->d = d;
    srv_raise_nofile(d->cfg.max_clients);
    s->spare_fd = open("/dev/null", O_RDONLY | O_CLOEXEC);
    for (int i = 0; i < d->cfg.n_listen; i++) {
        listener *l = &s->ls[i];
        l->fd = -1;
        l->a = d->cfg.listen[i];
        l->srv = s;
        int rc = l->a.kind == LISTEN_UNIX ? srv_bind_unix(l, err, errlen) : srv_bind_tcp(l, err, errlen);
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
    if (pipe2(s->adopt_fd, O_NONBLOCK | O_CLOEXEC))
        s->adopt_fd[0] = s->adopt_fd[1] = -1;
    if (s->sigfd < 0 || s->timerfd < 0 || !s->loop || s->adopt_fd[0] < 0) {
        snprintf(err, errlen, "cannot set up the event loop: %s", strerror(errno));
        server_free(s);
        return NULL;
    }
    s->env.cfg = &d->cfg;
    s->env.feed = publisher_feed(d->pub);
    s->env.lattice = grid_lattice(d->grid);
    s->env.xf = *grid_xf(d->grid);
    s->env.method = d->ex->name;
    s->env.bytes_out = &s->bytes_out;
    s->env.errors = &s->errors;
    s->env.fill_stats = srv_fill_stats;
    s->env.on_pose = srv_on_pose;
    s->env.auth_throttled = srv_auth_throttled;
    s->env.auth_failed = srv_auth_failed;
    s->env.coding_users = d->coding_users;
    s->env.ud = s;
    return s;
}

void server_listen_name(const server *s, int i, char *out, size_t n) { listen_addr_format(&s->ls[i].a, out, n); }

void srv_drop_session(server *s, int i)
{
    session *x = s->sess[i];
    evloop_del(s->loop, session_fd(x));
    session_free(x);
    s->sess[i] = s->sess[--s->nsess];
    srv_resume_accepting(s);   /* a descriptor is free again */
}

void server_free(server *s)
{
    if (!s)
        return;
    while (s->nsess)
        srv_drop_session(s, s->nsess - 1);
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
    if (s->adopt_fd[0] >= 0) {
        srv_adopt_close_pending(s);
        close(s->adopt_fd[0]);
        close(s->adopt_fd[1]);
    }
    evloop_free(s->loop);
    free(s);
}

/* ---- events ---- */

void srv_update_interest(server *s, session *x)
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

void srv_on_session(event_loop *l, int fd, uint32_t ev, void *ud)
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
        srv_drop_session(s, i);
        return;
    }
    srv_update_interest(s, x);
    (void)l;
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
            srv_drop_session(s, i);
            continue;
        }
        srv_update_interest(s, x);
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
    srv_resume_accepting(s);   /* after EMFILE: try again each tick (accept pauses again if still out) */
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
        if (evloop_add(s->loop, s->ls[i].fd, EV_READ, srv_on_listener, &s->ls[i]))
            return -1;
    if (evloop_add(s->loop, publisher_wake_fd(s->d->pub), EV_READ, on_wake, s) ||
        evloop_add(s->loop, s->sigfd, EV_READ, on_signal, s) ||
        evloop_add(s->loop, s->timerfd, EV_READ, on_timer, s) ||
        evloop_add(s->loop, s->adopt_fd[0], EV_READ, srv_on_adopt, s))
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
    evloop_del(s->loop, s->adopt_fd[0]);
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
