/* The network thread: listeners (TCP loopback unless --allow-remote, Unix sockets mode 0660),
 * accepted sessions, the publisher's wake-up eventfd, SIGTERM/SIGINT through a signalfd and
 * a 100 ms timerfd tick (idle checks, periodic STATS). On a signal: BYE to every client, a
 * bounded wait (1 s) for the BYEs to drain, then everything closes.
 * SIGTERM, SIGINT and SIGPIPE must be blocked in every thread before server_new.
 */
#ifndef FCCMESH_DAEMON_SERVER_H
#define FCCMESH_DAEMON_SERVER_H
#include <stddef.h>
#include "daemon/daemon.h"

/* Bind every --listen address. NULL with a message on failure (address in use, ...). */
server *server_new(fccmeshd *d, char *err, size_t errlen);
/* Run until a signal (returns its number) or a fatal error (-1). */
int server_run(server *s);
void server_free(server *s);    /* closes sessions and listeners, unlinks Unix sockets */
/* The bound address of listener i (actual port for tcp port 0). */
void server_listen_name(const server *s, int i, char *out, size_t n);
/* From any thread: make connected socket fd a client session of the network thread, as if
 * accepted, with peer as its identity (the token throttle's key; at most 63 bytes). The web
 * bridge hands over one end of a socketpair per WebSocket, named by the browser's address,
 * so browsers are throttled each on its own. 0, or -1 (fd closed) if it cannot be queued. */
int server_adopt(server *s, int fd, const char *peer);

#endif
