/* The browser bridge (web_bridge.h): libwebsockets serves the viewer and relays each
 * WebSocket to a connection of the daemon's own (open_upstream), an ordinary stream client.
 *
 * Each bridged connection (struct conn) is seen by lws twice: as the WebSocket wsi (protocol
 * "fccmesh") and as a raw-file wsi over the upstream connection (protocol "fccmesh-raw"),
 * both serviced by the one bridge thread. Two fixed buffers:
 *   up   (browser -> daemon): WebSocket payload bytes not yet written to the socket; above
 *        UP_HIGH the WebSocket's rx is paused until the daemon reads.
 *   down (daemon -> browser): socket bytes not yet sent; when full the socket's POLLIN is
 *        paused until the WebSocket drains. msg_left tracks where the current protocol
 *        message ends so each becomes one WebSocket message (first fragment BINARY, the rest
 *        CONTINUATION, FIN on its last byte).
 * The conn is freed when both wsis have closed (refs).
 */
#include "daemon/web_bridge.h"

#include <arpa/inet.h>
#include <errno.h>
#include <libwebsockets.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>

#include "proto/proto.h"

#define UP_CAP WEB_BRIDGE_BUFFER
#define UP_HIGH (WEB_BRIDGE_BUFFER / 2)
#define DOWN_CAP WEB_BRIDGE_BUFFER
#define WS_RX_CHUNK 4096

struct web_bridge {
    struct lws_context *ctx;
    struct lws_vhost *vhost;
    pthread_t thread;
    int thread_started;
    atomic_int stop;
    atomic_int nconn;
    int port;
    char host[64];        /* lws keeps a pointer to the interface name */
    web_bridge_upstream_fn upstream;
    void *upstream_ctx;
    char static_dir[1024];
    char origins[WEB_BRIDGE_MAX_ORIGINS][160];   /* accepted besides the loopback ones */
    int n_origins;
    int max_conn;         /* WebSockets bridged at once, at most (0: no limit) */
    struct lws_http_mount mount;
    struct lws_protocol_vhost_options pvo_default, pvo;
};

struct conn {
    web_bridge *b;
    struct lws *ws;       /* NULL once the WebSocket closed */
    struct lws *raw;      /* NULL once our socket end closed */
    int fd;               /* the upstream connection */
    int refs;             /* wsis still holding this conn */
    int daemon_eof;       /* daemon side ended: flush down, then close the WebSocket */
    int ws_rx_paused, raw_rx_paused;
    int bad_stream;       /* daemon sent something that is not protocol framing */
    uint64_t msg_left;    /* bytes of the current protocol message still to send */
    int msg_started;      /* its first fragment went out */
    size_t up_len;
    size_t down_off, down_len;
    uint8_t up[UP_CAP + WS_RX_CHUNK];
    uint8_t down[LWS_PRE + DOWN_CAP];
};

static void conn_unref(struct conn *c)
{
    if (--c->refs == 0) {
        atomic_fetch_sub(&c->b->nconn, 1);
        free(c);
    }
}

/* ---- daemon -> browser ---------------------------------------------------------------- */

static void down_compact(struct conn *c)
{
    if (c->down_off && c->down_len)
        memmove(c->down + LWS_PRE, c->down + LWS_PRE + c->down_off, c->down_len);
    c->down_off = 0;
}

/* The daemon side ended: what it sent goes down, then the WebSocket closes; a browser that does
 * not take it within WEB_BRIDGE_DRAIN_S is closed anyway (else it holds its buffers forever). */
static void daemon_ended(struct conn *c)
{
    if (c->daemon_eof)
        return; /* (the end of stream read, then the close it leads to) */
    c->daemon_eof = 1;
    if (c->ws) {
        lws_callback_on_writable(c->ws);
        lws_set_timeout(c->ws, PENDING_TIMEOUT_USER_OK, WEB_BRIDGE_DRAIN_S);
    }
}

static int raw_readable(struct conn *c)
{
    if (c->down_off + c->down_len == DOWN_CAP)
        down_compact(c);
    size_t space = DOWN_CAP - c->down_off - c->down_len;
    if (space == 0) {
        if (!c->raw_rx_paused) {
            c->raw_rx_paused = 1;
            lws_rx_flow_control(c->raw, 0);
        }
        return 0;
    }
    ssize_t n = recv(c->fd, c->down + LWS_PRE + c->down_off + c->down_len, space, 0);
    if (n < 0) {
        if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR)
            return 0;
        n = 0; /* a socket error ends the stream like EOF */
    }
    if (n == 0) {
        daemon_ended(c);
        return -1; /* close our end */
    }
    c->down_len += (size_t)n;
    if (c->ws)
        lws_callback_on_writable(c->ws);
    if (c->down_off + c->down_len == DOWN_CAP && c->down_off == 0 && !c->raw_rx_paused) {
        c->raw_rx_paused = 1;
        lws_rx_flow_control(c->raw, 0);
    }
    return 0;
}

/* One fragment out; -1 closes the WebSocket. */
static int ws_writable(struct conn *c)
{
    if (c->bad_stream) {
        lws_close_reason(c->ws, LWS_CLOSE_STATUS_UNEXPECTED_CONDITION, (unsigned char *)"bad stream", 10);
        return -1;
    }
    if (c->msg_left == 0 && c->down_len >= PROTO_HEADER_SIZE) {
        const uint8_t *h = c->down + LWS_PRE + c->down_off;
        uint32_t len = (uint32_t)h[8] | (uint32_t)h[9] << 8 | (uint32_t)h[10] << 16 | (uint32_t)h[11] << 24;
        if (memcmp(h, PROTO_MAGIC, 4) || len > PROTO_MAX_MESSAGE) {
            lwsl_warn("daemon stream is not protocol framing; closing\n");
            c->bad_stream = 1;
            lws_close_reason(c->ws, LWS_CLOSE_STATUS_UNEXPECTED_CONDITION, (unsigned char *)"bad stream", 10);
            return -1;
        }
        c->msg_left = PROTO_HEADER_SIZE + (uint64_t)len;
        c->msg_started = 0;
    }
    if (c->msg_left > 0 && c->down_len > 0) {
        size_t n = c->down_len;
        if (n > c->msg_left)
            n = (size_t)c->msg_left;
        if (n > WEB_BRIDGE_FRAGMENT)
            n = WEB_BRIDGE_FRAGMENT;
        int flags = c->msg_started ? LWS_WRITE_CONTINUATION : LWS_WRITE_BINARY;
        if (n < c->msg_left)
            flags |= LWS_WRITE_NO_FIN;
        /* lws writes its frame header into the LWS_PRE bytes before the data: those are
         * headroom or bytes already sent, so nothing live is overwritten. */
        uint8_t *p = c->down + LWS_PRE + c->down_off;
        if (lws_write(c->ws, p, n, (enum lws_write_protocol)flags) < (int)n)
            return -1;
        c->msg_started = 1;
        c->msg_left -= n;
        c->down_off += n;
        c->down_len -= n;
        if (c->down_len == 0)
            c->down_off = 0;
        if (c->raw_rx_paused && c->raw) {
            c->raw_rx_paused = 0;
            lws_rx_flow_control(c->raw, 1);
        }
    }
    int more = c->down_len > 0 && (c->msg_left > 0 || c->down_len >= PROTO_HEADER_SIZE);
    if (more) {
        lws_callback_on_writable(c->ws);
        return 0;
    }
    if (c->daemon_eof) {
        /* everything the daemon wrote has gone out (a partial message cannot complete) */
        lws_close_reason(c->ws, LWS_CLOSE_STATUS_NORMAL, (unsigned char *)"bye", 3);
        return -1;
    }
    return 0;
}

/* ---- browser -> daemon ---------------------------------------------------------------- */

static int up_flush(struct conn *c)
{
    while (c->up_len > 0) {
        ssize_t n = send(c->fd, c->up, c->up_len, MSG_NOSIGNAL | MSG_DONTWAIT);
        if (n < 0) {
            if (errno == EINTR)
                continue;
            if (errno == EAGAIN || errno == EWOULDBLOCK)
                break;
            return -1;
        }
        memmove(c->up, c->up + n, c->up_len - (size_t)n);
        c->up_len -= (size_t)n;
    }
    if (c->up_len > 0 && c->raw)
        lws_callback_on_writable(c->raw);
    if (c->ws_rx_paused && c->up_len < UP_HIGH && c->ws) {
        c->ws_rx_paused = 0;
        lws_rx_flow_control(c->ws, 1);
    }
    return 0;
}

static int ws_received(struct conn *c, struct lws *wsi, const void *in, size_t len)
{
    if (!lws_frame_is_binary(wsi)) {
        lws_close_reason(wsi, LWS_CLOSE_STATUS_UNACCEPTABLE_OPCODE, (unsigned char *)"binary only", 11);
        return -1;
    }
    if (!c->raw)
        return 0; /* daemon side gone; the close is on its way */
    while (len > 0) {
        size_t room = sizeof c->up - c->up_len;
        if (room == 0) {
            /* cannot happen with lws's rx chunk below the slack, but never overrun */
            lws_close_reason(wsi, LWS_CLOSE_STATUS_MESSAGE_TOO_LARGE, (unsigned char *)"overrun", 7);
            return -1;
        }
        size_t n = len < room ? len : room;
        memcpy(c->up + c->up_len, in, n);
        c->up_len += n;
        in = (const uint8_t *)in + n;
        len -= n;
        if (up_flush(c))
            return -1;
    }
    if (c->up_len >= UP_HIGH && !c->ws_rx_paused) {
        c->ws_rx_paused = 1;
        lws_rx_flow_control(wsi, 0);
    }
    return 0;
}

/* ---- the WebSocket side --------------------------------------------------------------- */

/* Origins accepted besides the loopback ones, for bridges started after the call. */
static char g_origins[WEB_BRIDGE_MAX_ORIGINS][160];
static int g_n_origins;

void web_bridge_set_origins(const char *const *origins, int n)
{
    g_n_origins = 0;
    for (int i = 0; i < n && g_n_origins < WEB_BRIDGE_MAX_ORIGINS; i++)
        snprintf(g_origins[g_n_origins++], sizeof g_origins[0], "%s", origins[i]);
}

static int g_max_conn;

void web_bridge_set_max_connections(int n) { g_max_conn = n > 0 ? n : 0; }

/* host[:port] of a Host header or an origin's authority is a loopback name with our port:
 * 127.0.0.1, localhost or [::1]; default_port applies when none is written. */
static int loopback_authority(const char *a, size_t n, int port, int default_port)
{
    static const char *names[] = {"127.0.0.1", "localhost", "[::1]"};
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++) {
        size_t l = strlen(names[i]);
        if (n < l || strncasecmp(a, names[i], l))
            continue;
        if (n == l)
            return port == default_port;
        if (a[l] != ':')
            continue;
        char num[8];
        size_t k = n - l - 1;
        if (k == 0 || k >= sizeof num)
            return 0;
        memcpy(num, a + l + 1, k);
        num[k] = 0;
        char *end;
        long p = strtol(num, &end, 10);
        return !*end && p == port;
    }
    return 0;
}

/* The authority (host[:port]) of "scheme://authority[/...]" and the scheme's default port. */
static const char *origin_authority(const char *origin, size_t *n, int *default_port)
{
    const char *o = strstr(origin, "://");
    if (!o)
        return NULL;
    *default_port = !strncasecmp(origin, "https://", 8) ? 443 : 80;
    o += 3;
    *n = strcspn(o, "/");
    return o;
}

/* DNS rebinding: a page of another site made to resolve to 127.0.0.1 sends its own Origin
 * and Host. A browser's WebSocket upgrade is accepted only when its Origin is a loopback one
 * (http://127.0.0.1:PORT, http://localhost:PORT, http://[::1]:PORT) or listed, and its Host
 * names this server by a loopback name or a listed origin's host. No Origin: not a browser
 * page (a rebinding page always sends one). */
static int origin_ok(struct lws *wsi)
{
    web_bridge *b = lws_context_user(lws_get_context(wsi));
    char origin[256], host[256];
    if (lws_hdr_total_length(wsi, WSI_TOKEN_ORIGIN) <= 0)
        return 1;
    if (lws_hdr_copy(wsi, origin, sizeof origin, WSI_TOKEN_ORIGIN) < 0 ||
        lws_hdr_copy(wsi, host, sizeof host, WSI_TOKEN_HOST) < 0)
        return 0;
    size_t on;
    int odef;
    const char *oa = origin_authority(origin, &on, &odef);
    if (!oa || (strncasecmp(origin, "http://", 7) && strncasecmp(origin, "https://", 8)))
        return 0;
    int origin_listed = 0, host_listed = 0;
    for (int i = 0; i < b->n_origins; i++) {
        if (!strcasecmp(origin, b->origins[i]))
            origin_listed = 1;
        size_t ln;
        int ldef;
        const char *la = origin_authority(b->origins[i], &ln, &ldef);
        if (la && ln == strlen(host) && !strncasecmp(la, host, ln))
            host_listed = 1;
    }
    int origin_loop = loopback_authority(oa, on, b->port, odef) && !strncasecmp(origin, "http://", 7) &&
                      oa[on] == 0;
    int host_loop = loopback_authority(host, strlen(host), b->port, 80);
    return (origin_loop || origin_listed) && (host_loop || host_listed);
}

static void conn_open(struct lws *wsi, struct conn **slot)
{
    web_bridge *b = lws_context_user(lws_get_context(wsi));
    *slot = NULL;
    char peer[64] = "";
    lws_get_peer_simple(wsi, peer, sizeof peer);
    int fd = b->upstream(b->upstream_ctx, peer);
    if (fd < 0) {
        lwsl_warn("no upstream connection for a WebSocket\n");
        return;
    }
    struct conn *c = calloc(1, sizeof *c);
    if (!c) {
        close(fd);
        return;
    }
    c->b = b;
    c->ws = wsi;
    c->fd = fd;
    c->refs = 1;
    atomic_fetch_add(&b->nconn, 1);
    lws_adopt_desc_t ad;
    memset(&ad, 0, sizeof ad);
    ad.vh = lws_get_vhost(wsi);
    ad.type = LWS_ADOPT_RAW_FILE_DESC;
    ad.fd.filefd = fd;
    ad.vh_prot_name = "fccmesh-raw";
    ad.opaque = c;
    struct lws *raw = lws_adopt_descriptor_vhost_via_info(&ad); /* closes fd on failure */
    if (!raw) {
        lwsl_err("cannot adopt the relay socket\n");
        conn_unref(c);
        return;
    }
    lws_set_opaque_user_data(raw, c);
    c->raw = raw;
    c->refs++;
    *slot = c;
}

static int ws_callback(struct lws *wsi, enum lws_callback_reasons reason, void *user, void *in, size_t len)
{
    struct conn **slot = user;
    struct conn *c = slot ? *slot : NULL;
    switch (reason) {
    case LWS_CALLBACK_FILTER_PROTOCOL_CONNECTION:
        if (!origin_ok(wsi)) {
            lwsl_warn("refused a WebSocket from a foreign origin\n");
            return 1;
        }
        {
            web_bridge *b = lws_context_user(lws_get_context(wsi));
            if (b->max_conn && atomic_load(&b->nconn) >= b->max_conn) {
                lwsl_warn("refused a WebSocket: %d bridged already\n", b->max_conn);
                return 1;
            }
        }
        return 0;
    case LWS_CALLBACK_ESTABLISHED:
        conn_open(wsi, slot);
        if (!*slot) {
            lws_close_reason(wsi, (enum lws_close_status)1013 /* try again later */, (unsigned char *)"busy", 4);
            return -1;
        }
        return 0;
    case LWS_CALLBACK_RECEIVE:
        return c ? ws_received(c, wsi, in, len) : -1;
    case LWS_CALLBACK_SERVER_WRITEABLE:
        return c ? ws_writable(c) : -1;
    case LWS_CALLBACK_CLOSED:
        if (c) {
            c->ws = NULL;
            if (c->raw)
                lws_set_timeout(c->raw, PENDING_TIMEOUT_KILLED_BY_PARENT, LWS_TO_KILL_ASYNC);
            *slot = NULL;
            conn_unref(c);
        }
        return 0;
    default:
        return lws_callback_http_dummy(wsi, reason, user, in, len);
    }
}

/* ---- the upstream connection ---------------------------------------------------------- */

static int raw_callback(struct lws *wsi, enum lws_callback_reasons reason, void *user, void *in, size_t len)
{
    struct conn *c = lws_get_opaque_user_data(wsi);
    switch (reason) {
    case LWS_CALLBACK_RAW_ADOPT_FILE:
        return 0;
    case LWS_CALLBACK_RAW_RX_FILE:
        return c ? raw_readable(c) : -1;
    case LWS_CALLBACK_RAW_WRITEABLE_FILE:
        return c ? up_flush(c) : -1;
    case LWS_CALLBACK_RAW_CLOSE_FILE:
        if (c) {
            lws_set_opaque_user_data(wsi, NULL);
            c->raw = NULL;
            daemon_ended(c);
            conn_unref(c);
        }
        return 0;
    default:
        return lws_callback_http_dummy(wsi, reason, user, in, len);
    }
}

static const struct lws_protocols PROTOCOLS[] = {
    {"http", lws_callback_http_dummy, 0, 0, 0, NULL, 0},
    {WEB_BRIDGE_SUBPROTOCOL, ws_callback, sizeof(struct conn *), WS_RX_CHUNK, 0, NULL, 0},
    {"fccmesh-raw", raw_callback, 0, 0, 0, NULL, 0},
    {NULL, NULL, 0, 0, 0, NULL, 0},
};

/* ---- start / stop --------------------------------------------------------------------- */

static void *service_thread(void *arg)
{
    web_bridge *b = arg;
    while (!atomic_load(&b->stop))
        if (lws_service(b->ctx, 0) < 0)
            break;
    return NULL;
}

static void log_emit(int level, const char *line)
{
    fprintf(stderr, "fccmeshd: web: %s", line);
}

int web_bridge_parse_addr(const char *text, unsigned flags, char *host, size_t hostlen, int *port,
                          char *err, size_t errlen)
{
    char h[64];
    const char *colon;
    if (!text || !*text) {
        snprintf(err, errlen, "empty --http address (want HOST:PORT, e.g. 127.0.0.1:8080)");
        return -1;
    }
    if (text[0] == '[') {
        const char *close_br = strchr(text, ']');
        if (!close_br || close_br[1] != ':' || (size_t)(close_br - text - 1) >= sizeof h) {
            snprintf(err, errlen, "bad --http address '%s' (want [IPv6]:PORT)", text);
            return -1;
        }
        memcpy(h, text + 1, (size_t)(close_br - text - 1));
        h[close_br - text - 1] = 0;
        colon = close_br + 1;
    } else {
        colon = strrchr(text, ':');
        if (!colon || colon == text || (size_t)(colon - text) >= sizeof h || memchr(text, ':', (size_t)(colon - text))) {
            snprintf(err, errlen, "bad --http address '%s' (want HOST:PORT, e.g. 127.0.0.1:8080)", text);
            return -1;
        }
        memcpy(h, text, (size_t)(colon - text));
        h[colon - text] = 0;
    }
    char *end;
    errno = 0;
    long p = strtol(colon + 1, &end, 10);
    if (!colon[1] || *end || errno || p < 0 || p > 65535) {
        snprintf(err, errlen, "bad port in --http address '%s' (0..65535)", text);
        return -1;
    }
    if (!strcmp(h, "localhost"))
        strcpy(h, "127.0.0.1");
    unsigned char a[16];
    int loop;
    if (inet_pton(AF_INET, h, a) == 1)
        loop = a[0] == 127;
    else if (inet_pton(AF_INET6, h, a) == 1)
        loop = !memcmp(a, (const unsigned char[16]){0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1}, 16);
    else {
        snprintf(err, errlen, "bad host in --http address '%s' (a numeric IP address or localhost)", text);
        return -1;
    }
    if (!loop && !(flags & WEB_BRIDGE_ALLOW_REMOTE)) {
        snprintf(err, errlen, "--http %s is not a loopback address (allow remote access explicitly)", text);
        return -1;
    }
    if (strlen(h) + 1 > hostlen) {
        snprintf(err, errlen, "host too long");
        return -1;
    }
    strcpy(host, h);
    *port = (int)p;
    return 0;
}

web_bridge *web_bridge_start(const char *http_addr, const char *static_dir, unsigned flags,
                             web_bridge_upstream_fn open_upstream, void *ctx, char *err, size_t errlen)
{
    char host[64];
    int port;
    if (web_bridge_parse_addr(http_addr, flags, host, sizeof host, &port, err, errlen))
        return NULL;
    if (!open_upstream) {
        snprintf(err, errlen, "web bridge: no open_upstream");
        return NULL;
    }
    struct stat st;
    char index[1100];
    if (!static_dir || stat(static_dir, &st) || !S_ISDIR(st.st_mode)) {
        snprintf(err, errlen, "viewer directory '%s' is not a directory (build the 'web' target)",
                 static_dir ? static_dir : "(null)");
        return NULL;
    }
    snprintf(index, sizeof index, "%s/index.html", static_dir);
    if (stat(index, &st) || !S_ISREG(st.st_mode)) {
        snprintf(err, errlen, "viewer directory '%s' has no index.html (build the 'web' target)", static_dir);
        return NULL;
    }
    if (strlen(static_dir) >= sizeof ((web_bridge *)0)->static_dir) {
        snprintf(err, errlen, "viewer directory path too long");
        return NULL;
    }
    web_bridge *b = calloc(1, sizeof *b);
    if (!b) {
        snprintf(err, errlen, "out of memory");
        return NULL;
    }
    strcpy(b->static_dir, static_dir);
    strcpy(b->host, host);
    b->n_origins = g_n_origins;
    b->max_conn = g_max_conn;
    memcpy(b->origins, g_origins, sizeof b->origins);
    b->upstream = open_upstream;
    b->upstream_ctx = ctx;
    b->mount.mountpoint = "/";
    b->mount.mountpoint_len = 1;
    b->mount.origin = b->static_dir;
    b->mount.def = "index.html";
    b->mount.origin_protocol = LWSMPRO_FILE;
    b->pvo_default.name = "default";
    b->pvo_default.value = "1";
    b->pvo.name = WEB_BRIDGE_SUBPROTOCOL;
    b->pvo.options = &b->pvo_default;

    lws_set_log_level(LLL_ERR | LLL_WARN, log_emit);
    struct lws_context_creation_info info;
    memset(&info, 0, sizeof info);
    info.port = port;
    info.iface = b->host;
    info.protocols = PROTOCOLS;
    info.mounts = &b->mount;
    info.pvo = &b->pvo;
    info.user = b;
    info.options = LWS_SERVER_OPTION_EXPLICIT_VHOSTS;
    if (!strchr(host, ':'))
        info.options |= LWS_SERVER_OPTION_DISABLE_IPV6;
    info.vhost_name = "fccmesh";
    info.timeout_secs = 30;
    b->ctx = lws_create_context(&info);
    if (!b->ctx) {
        snprintf(err, errlen, "web bridge: cannot create the HTTP server context");
        free(b);
        return NULL;
    }
    b->vhost = lws_create_vhost(b->ctx, &info);
    if (!b->vhost) {
        snprintf(err, errlen, "web bridge: cannot listen on %s (in use, or not an address of this host)", http_addr);
        lws_context_destroy(b->ctx);
        free(b);
        return NULL;
    }
    b->port = lws_get_vhost_listen_port(b->vhost);
    if (pthread_create(&b->thread, NULL, service_thread, b)) {
        snprintf(err, errlen, "web bridge: cannot start its thread");
        lws_context_destroy(b->ctx);
        free(b);
        return NULL;
    }
    b->thread_started = 1;
    return b;
}

const char *web_bridge_default_root(void)
{
#ifdef FCCMESH_WEB_BUILD_DIR
    struct stat st;
    if (stat(FCCMESH_WEB_BUILD_DIR "/index.html", &st) == 0)
        return FCCMESH_WEB_BUILD_DIR;
#endif
#ifdef FCCMESH_WEB_INSTALL_DIR
    return FCCMESH_WEB_INSTALL_DIR;
#else
    return "/usr/local/share/fccmesh/web";
#endif
}

int web_bridge_port(const web_bridge *b) { return b ? b->port : -1; }

int web_bridge_connections(const web_bridge *b) { return b ? atomic_load(&((web_bridge *)b)->nconn) : 0; }

void web_bridge_stop(web_bridge *b)
{
    if (!b)
        return;
    atomic_store(&b->stop, 1);
    lws_cancel_service(b->ctx);
    if (b->thread_started)
        pthread_join(b->thread, NULL);
    lws_context_destroy(b->ctx);
    free(b);
}
