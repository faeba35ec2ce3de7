/* Inside the network thread (see server.h): the state shared by its parts.
 *   server.c         set-up, teardown, the event dispatch (sessions, deltas, timer, signals)
 *   server_accept.c  listeners, accepting under --max-clients and descriptor limits, the
 *                    failed-token throttle
 *   server_stats.c   the STATS counters and POSE routing to sources
 */
#ifndef FCCMESH_DAEMON_SERVER_INT_H
#define FCCMESH_DAEMON_SERVER_INT_H
#include "daemon/server.h"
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
    int adopt_fd[2];          /* server_adopt's pipe: {fd, peer} records from other threads */
    uint64_t accept_log_ns, accept_log_suppressed;
};

/* server.c */
void srv_drop_session(server *s, int i);
void srv_update_interest(server *s, session *x);
void srv_on_session(event_loop *l, int fd, uint32_t ev, void *ud);

/* server_accept.c */
int srv_bind_tcp(listener *l, char *err, size_t errlen);
int srv_bind_unix(listener *l, char *err, size_t errlen);
void srv_raise_nofile(int max_clients);
int srv_auth_throttled(void *ud, const char *peer, uint64_t now);
void srv_auth_failed(void *ud, const char *peer, uint64_t now);
void srv_on_listener(event_loop *l, int fd, uint32_t ev, void *ud);
void srv_on_adopt(event_loop *l, int fd, uint32_t ev, void *ud);
void srv_adopt_close_pending(server *s);
void srv_resume_accepting(server *s);

/* server_stats.c */
void srv_fill_stats(void *ud, proto_stats *st);
int srv_on_pose(void *ud, const proto_pose *p, char *why, size_t whylen);

#endif
