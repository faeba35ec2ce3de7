/* fccmeshd's --http: start the browser bridge (web_bridge.h) in front of this daemon.
 * Each WebSocket is relayed to a fresh connection to the daemon's first --listen address, so
 * the browser is an ordinary client of the network loop (max-clients, token, slow-client
 * handling all apply) and server.c needs no hook. Call after server_new (listeners bound);
 * stop after server_run returned (its BYEs have been relayed by then). */
#ifndef FCCMESH_DAEMON_WEB_VIEWER_H
#define FCCMESH_DAEMON_WEB_VIEWER_H
#include <stddef.h>
#include "daemon/daemon.h"
#include "daemon/web_bridge.h"

/* NULL with a message on failure; NULL with err[0] == 0 when --http is not set. */
web_bridge *web_viewer_start(fccmeshd *d, char *err, size_t errlen);

#endif
