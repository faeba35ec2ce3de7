/* fccmeshd's --http (web_viewer.h). */
#include "daemon/web_viewer.h"
#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <stdio.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>
#include "daemon/server.h"

static listen_addr g_upstream; /* the listener the bridge connects to (set before the thread starts) */

static int open_upstream(void *ctx)
{
    const listen_addr *a = ctx;
    struct sockaddr_storage ss;
    socklen_t sl;
    memset(&ss, 0, sizeof ss);
    int family;
    if (a->kind == LISTEN_UNIX) {
        struct sockaddr_un *sun = (struct sockaddr_un *)&ss;
        sun->sun_family = AF_UNIX;
        snprintf(sun->sun_path, sizeof sun->sun_path, "%s", a->path);
        sl = sizeof *sun;
        family = AF_UNIX;
    } else if (a->family == AF_INET6) {
        struct sockaddr_in6 *s6 = (struct sockaddr_in6 *)&ss;
        s6->sin6_family = AF_INET6;
        s6->sin6_port = htons((uint16_t)a->port);
        inet_pton(AF_INET6, a->host, &s6->sin6_addr);
        sl = sizeof *s6;
        family = AF_INET6;
    } else {
        struct sockaddr_in *s4 = (struct sockaddr_in *)&ss;
        s4->sin_family = AF_INET;
        s4->sin_port = htons((uint16_t)a->port);
        /* a wildcard listener (--allow-remote 0.0.0.0) is reached on loopback */
        if (inet_pton(AF_INET, a->host, &s4->sin_addr) != 1 || s4->sin_addr.s_addr == htonl(INADDR_ANY))
            s4->sin_addr.s_addr = htonl(INADDR_LOOPBACK);
        sl = sizeof *s4;
        family = AF_INET;
    }
    int fd = socket(family, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd < 0)
        return -1;
    if (connect(fd, (struct sockaddr *)&ss, sl) < 0) { /* loopback: immediate */
        dlog(LOG_WARN, "web: cannot reach the daemon's listener: %s", strerror(errno));
        close(fd);
        return -1;
    }
    if (family != AF_UNIX) {
        int one = 1;
        setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    }
    fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) | O_NONBLOCK);
    return fd;
}

web_bridge *web_viewer_start(fccmeshd *d, char *err, size_t errlen)
{
    err[0] = 0;
    if (!d->cfg.http[0])
        return NULL;
    char name[200];
    server_listen_name(d->srv, 0, name, sizeof name); /* actual port for tcp port 0 */
    if (listen_addr_parse(name, 1, &g_upstream, err, errlen))
        return NULL;
    const char *root = d->cfg.web_root[0] ? d->cfg.web_root : web_bridge_default_root();
    const char *origins[CONFIG_MAX_ORIGINS];
    for (int i = 0; i < d->cfg.n_http_origin; i++)
        origins[i] = d->cfg.http_origin[i];
    web_bridge_set_origins(origins, d->cfg.n_http_origin);
    /* every live session is one of --max-clients; as many again may be draining the end of
     * theirs (an E_FULL, a cut) for up to WEB_BRIDGE_DRAIN_S */
    web_bridge_set_max_connections(2 * d->cfg.max_clients);
    web_bridge *b = web_bridge_start(d->cfg.http, root, d->cfg.allow_remote ? WEB_BRIDGE_ALLOW_REMOTE : 0,
                                     open_upstream, &g_upstream, err, errlen);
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
