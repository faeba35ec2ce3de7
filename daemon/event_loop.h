/* A small epoll event loop for the network thread: file descriptors with read/write
 * interest and one callback each. Not thread-safe: other threads wake it through an fd they
 * write (an eventfd). Callbacks may add, modify or delete any fd, including their own;
 * events for an fd deleted during the current round are not delivered.
 */
#ifndef FCCMESH_DAEMON_EVENT_LOOP_H
#define FCCMESH_DAEMON_EVENT_LOOP_H
#include <stdint.h>

#define EV_READ 1u
#define EV_WRITE 2u
#define EV_HUP 4u   /* reported only: peer hung up or the fd is in error */

typedef struct event_loop event_loop;
/* events: EV_READ | EV_WRITE | EV_HUP that are ready */
typedef void (*ev_callback)(event_loop *l, int fd, uint32_t events, void *ud);

event_loop *evloop_new(void);
void evloop_free(event_loop *l);          /* does not close the fds */
/* Register fd with interest mask (EV_READ/EV_WRITE). 0, or -1 (errno set). */
int evloop_add(event_loop *l, int fd, uint32_t mask, ev_callback cb, void *ud);
int evloop_mod(event_loop *l, int fd, uint32_t mask);
int evloop_del(event_loop *l, int fd);
/* Wait up to timeout_ms (-1 forever) and dispatch. Returns events handled, -1 on error. */
int evloop_run_once(event_loop *l, int timeout_ms);
/* evloop_run: until evloop_stop (from a callback). */
void evloop_stop(event_loop *l);
int evloop_stopped(const event_loop *l);
/* Readiness events dispatched to callbacks so far (STATS net_events: a socket that stays ready
 * for nothing shows as a count that races ahead). */
uint64_t evloop_events(const event_loop *l);

#endif
