/* fccmeshd's --http: start the browser bridge (web_bridge.h) in front of this daemon.
 * Each WebSocket is relayed to one end of a socketpair whose other end the network loop takes
 * as a client named "ws BROWSER-ADDRESS" (server_adopt), so the browser is an ordinary client
 * (max-clients, token, slow-client handling all apply) and the token throttle keys it by the
 * browser, not by the daemon's own address. Call after server_new; stop after server_run
 * returned (its BYEs have been relayed by then). */
#ifndef FCCMESH_DAEMON_WEB_VIEWER_H
#define FCCMESH_DAEMON_WEB_VIEWER_H
#include <stddef.h>
#include "daemon/daemon.h"
#include "daemon/web_bridge.h"

/* NULL with a message on failure; NULL with err[0] == 0 when --http is not set. */
web_bridge *web_viewer_start(fccmeshd *d, char *err, size_t errlen);

#endif
