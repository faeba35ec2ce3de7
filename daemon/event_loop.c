/* epoll event loop (see event_loop.h). Handlers live in an array indexed by fd; a generation
 * counter per slot lets a round skip events of fds deleted (and maybe reused) meanwhile. */
#include "daemon/event_loop.h"
#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <sys/epoll.h>
#include <unistd.h>

typedef struct ev_slot {
    ev_callback cb;
    void *ud;
    uint32_t mask;
    uint32_t gen;    /* bumped on add and delete */
    int used;
} ev_slot;

struct event_loop {
    int epfd;
    ev_slot *slot;
    int nslot;
    int stop;
    uint64_t events;  /* readiness events dispatched, ever */
};

event_loop *evloop_new(void)
{
    event_loop *l = calloc(1, sizeof *l);
    if (!l)
        return NULL;
    l->epfd = epoll_create1(EPOLL_CLOEXEC);
    if (l->epfd < 0) {
        free(l);
        return NULL;
    }
    return l;
}

void evloop_free(event_loop *l)
{
    if (!l)
        return;
    close(l->epfd);
    free(l->slot);
    free(l);
}

static uint32_t to_epoll(uint32_t mask)
{
    return (mask & EV_READ ? EPOLLIN : 0) | (mask & EV_WRITE ? EPOLLOUT : 0);
}

int evloop_add(event_loop *l, int fd, uint32_t mask, ev_callback cb, void *ud)
{
    if (fd < 0) {
        errno = EBADF;
        return -1;
    }
    if (fd >= l->nslot) {
        int n = l->nslot ? l->nslot : 64;
        while (n <= fd)
            n *= 2;
        ev_slot *s = realloc(l->slot, (size_t)n * sizeof *s);
        if (!s)
            return -1;
        memset(s + l->nslot, 0, (size_t)(n - l->nslot) * sizeof *s);
        l->slot = s;
        l->nslot = n;
    }
    struct epoll_event ev = {.events = to_epoll(mask)};
    ev.data.u64 = (uint64_t)(uint32_t)fd | ((uint64_t)(l->slot[fd].gen + 1) << 32);
    if (epoll_ctl(l->epfd, EPOLL_CTL_ADD, fd, &ev))
        return -1;
    ev_slot *s = &l->slot[fd];
    s->gen++;
    s->cb = cb;
    s->ud = ud;
    s->mask = mask;
    s->used = 1;
    return 0;
}

int evloop_mod(event_loop *l, int fd, uint32_t mask)
{
    if (fd < 0 || fd >= l->nslot || !l->slot[fd].used) {
        errno = EBADF;
        return -1;
    }
    ev_slot *s = &l->slot[fd];
    if (s->mask == mask)
        return 0;
    struct epoll_event ev = {.events = to_epoll(mask)};
    ev.data.u64 = (uint64_t)(uint32_t)fd | ((uint64_t)s->gen << 32);
    if (epoll_ctl(l->epfd, EPOLL_CTL_MOD, fd, &ev))
        return -1;
    s->mask = mask;
    return 0;
}

int evloop_del(event_loop *l, int fd)
{
    if (fd < 0 || fd >= l->nslot || !l->slot[fd].used) {
        errno = EBADF;
        return -1;
    }
    epoll_ctl(l->epfd, EPOLL_CTL_DEL, fd, NULL);
    l->slot[fd].used = 0;
    l->slot[fd].gen++;
    l->slot[fd].cb = NULL;
    return 0;
}

int evloop_run_once(event_loop *l, int timeout_ms)
{
    struct epoll_event evs[64];
    int n = epoll_wait(l->epfd, evs, 64, timeout_ms);
    if (n < 0)
        return errno == EINTR ? 0 : -1;
    for (int i = 0; i < n; i++) {
        int fd = (int)(uint32_t)evs[i].data.u64;
        uint32_t gen = (uint32_t)(evs[i].data.u64 >> 32);
        if (fd >= l->nslot || !l->slot[fd].used || l->slot[fd].gen != gen)
            continue;
        uint32_t e = evs[i].events, r = 0;
        if (e & EPOLLIN)
            r |= EV_READ;
        if (e & EPOLLOUT)
            r |= EV_WRITE;
        if (e & (EPOLLHUP | EPOLLERR))
            r |= EV_HUP;
        ev_slot *s = &l->slot[fd];
        l->events++;
        s->cb(l, fd, r, s->ud);
    }
    return n;
}

uint64_t evloop_events(const event_loop *l) { return l->events; }

void evloop_stop(event_loop *l) { l->stop = 1; }
int evloop_stopped(const event_loop *l) { return l->stop; }
