/* fccmeshd's --http (web_viewer.h). */
#include "daemon/web_viewer.h"
#include <errno.h>
#include <stdio.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>
#include "daemon/server.h"

/* A WebSocket's daemon session: one end of a socketpair, handed to the network thread as a
 * client named "ws ADDRESS" (the browser's), so the token throttle sees each browser apart and
 * not all of them as the daemon itself; the other end goes to the bridge. */
static int open_upstream(void *ctx, const char *peer)
{
    server *srv = ctx;
    int sv[2];
    if (socketpair(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0, sv)) {
        dlog(LOG_WARN, "web: no socket pair for a WebSocket: %s", strerror(errno));
        return -1;
    }
    char name[64];
    snprintf(name, sizeof name, "ws %s", peer && peer[0] ? peer : "?");
    if (server_adopt(srv, sv[1], name)) { /* (closed it) */
        close(sv[0]);
        return -1;
    }
    return sv[0];
}

web_bridge *web_viewer_start(fccmeshd *d, char *err, size_t errlen)
{
    err[0] = 0;
    if (!d->cfg.http[0])
        return NULL;
    char name[200];
    const char *root = d->cfg.web_root[0] ? d->cfg.web_root : web_bridge_default_root();
    const char *origins[CONFIG_MAX_ORIGINS];
    for (int i = 0; i < d->cfg.n_http_origin; i++)
        origins[i] = d->cfg.http_origin[i];
    web_bridge_set_origins(origins, d->cfg.n_http_origin);
    /* every live session is one of --max-clients; as many again may be draining the end of
     * theirs (an E_FULL, a cut) for up to WEB_BRIDGE_DRAIN_S */
    web_bridge_set_max_connections(2 * d->cfg.max_clients);
    web_bridge *b = web_bridge_start(d->cfg.http, root, d->cfg.allow_remote ? WEB_BRIDGE_ALLOW_REMOTE : 0,
                                     open_upstream, d->srv, err, errlen);
    if (b) {
        char host[64];
        int port;
        web_bridge_parse_addr(d->cfg.http, WEB_BRIDGE_ALLOW_REMOTE, host, sizeof host, &port, name, sizeof name);
        int v6 = strchr(host, ':') != NULL;
        dlog(LOG_INFO, "viewer on http://%s%s%s:%d/ (files from %s)", v6 ? "[" : "", host, v6 ? "]" : "",
             web_bridge_port(b), root);
    }
    return b;
}
