/* The browser bridge: HTTP + WebSocket (libwebsockets) in front of the daemon's ordinary
 * socket protocol. It serves the bundled viewer's static files and turns every WebSocket
 * into what looks, to the daemon, like one more stream client.
 *
 * Per WebSocket connection the bridge asks open_upstream(ctx, browser address) for a connection
 * to the daemon (a socketpair the network loop adopts, web_viewer.c) and relays between the two; to the daemon
 * that is one more stream client (HELLO, WELCOME, SNAPSHOT, DELTA... in the protocol of
 * docs/protocol.md), with the sessions, limits and token checks of any other. There is no
 * second format:
 *   browser -> daemon: the payloads of binary WebSocket messages are written to the upstream
 *     connection as one byte stream (message boundaries do not matter; the protocol is
 *     length-prefixed). Text frames close the WebSocket (1003).
 *   daemon -> browser: the byte stream is cut back into protocol messages using the 16-byte
 *     header's length field (offset 8, little-endian u32); each protocol message becomes
 *     exactly one binary WebSocket message (sent as fragments of at most
 *     WEB_BRIDGE_FRAGMENT bytes, so no whole message is ever buffered). A stream that is
 *     not "FCCM" framing or whose length exceeds PROTO_MAX_MESSAGE closes the WebSocket (1011).
 * Buffers are fixed per connection (WEB_BRIDGE_BUFFER each way): when the browser does not
 * keep up the bridge stops reading the upstream connection, so the daemon sees an ordinary
 * slow client (its own pending-blocks logic applies); memory never grows with the backlog.
 * When the daemon closes its end, buffered bytes (e.g. ERROR/BYE) are delivered, then the
 * WebSocket is closed (1000). When the browser goes away, the bridge closes the upstream
 * connection and the daemon reads EOF.
 *
 * Threads: the bridge runs its own service thread; open_upstream is CALLED FROM THAT THREAD.
 * It returns a non-blocking connected fd the bridge then owns, or -1 to refuse the WebSocket
 * (closed with status 1013).
 *
 * Addresses: "HOST:PORT" with HOST an IPv4 address, "localhost", or "[IPv6]"; PORT 0 picks
 * a free port (see web_bridge_port). Only loopback hosts unless WEB_BRIDGE_ALLOW_REMOTE.
 * WebSocket upgrades from a browser page (an Origin header) are accepted only when the Origin
 * is http://127.0.0.1:PORT, http://localhost:PORT or http://[::1]:PORT (PORT: the bound one)
 * or one set with web_bridge_set_origins, and the Host header is 127.0.0.1:PORT,
 * localhost:PORT, [::1]:PORT or the host[:port] of a set origin: a DNS-rebinding page
 * (its own name resolved to 127.0.0.1) cannot drive a local daemon. The WebSocket subprotocol is
 * "fccmesh" (also chosen when the browser offers none). Any path serves static_dir
 * ("/" -> index.html); the WebSocket may use any path (the viewer uses "/ws").
 */
#ifndef FCCMESH_DAEMON_WEB_BRIDGE_H
#define FCCMESH_DAEMON_WEB_BRIDGE_H
#include <stddef.h>

#define WEB_BRIDGE_BUFFER (256u << 10)   /* bytes buffered per connection and direction */
#define WEB_BRIDGE_FRAGMENT (64u << 10)  /* largest WebSocket fragment sent */
#define WEB_BRIDGE_DRAIN_S 10            /* seconds a browser has to take the end of its stream */
#define WEB_BRIDGE_ALLOW_REMOTE 1u       /* flag: accept a non-loopback bind address */
#define WEB_BRIDGE_SUBPROTOCOL "fccmesh"
#define WEB_BRIDGE_MAX_ORIGINS 8

typedef struct web_bridge web_bridge;

/* A new connection to the daemon for one WebSocket from peer (the browser's address, "" if
 * unknown): a connected non-blocking fd, or -1. */
typedef int (*web_bridge_upstream_fn)(void *ctx, const char *peer);

/* Start serving on http_addr with static files from static_dir (must be a directory holding
 * index.html), relaying each WebSocket to a connection open_upstream(ctx) returns. Returns
 * NULL with a message in err on a bad address, a missing directory or a bind failure.
 * flags: 0 or WEB_BRIDGE_ALLOW_REMOTE. */
web_bridge *web_bridge_start(const char *http_addr, const char *static_dir, unsigned flags,
                             web_bridge_upstream_fn open_upstream, void *ctx, char *err, size_t errlen);
/* Origins ("http://host:port", exact) accepted besides the loopback ones by bridges started
 * after this call (the list is copied at start). */
void web_bridge_set_origins(const char *const *origins, int n);
/* At most n WebSockets bridged at once by bridges started after this call (0: no limit): an
 * upgrade beyond is refused. A WebSocket whose daemon session ended is closed once what the
 * daemon sent has gone down, or after WEB_BRIDGE_DRAIN_S if the browser does not take it. */
void web_bridge_set_max_connections(int n);
/* The viewer directory to serve when none is given: the build tree's bundle if it exists,
 * else the installed one (FCCMESH_WEB_BUILD_DIR / FCCMESH_WEB_INSTALL_DIR at build time). */
const char *web_bridge_default_root(void);
/* The TCP port actually bound (useful with port 0). */
int web_bridge_port(const web_bridge *b);
/* Number of WebSocket connections currently bridged (for STATS and tests). */
int web_bridge_connections(const web_bridge *b);
/* Stop the service thread, close every WebSocket and upstream connection, free. NULL is fine. */
void web_bridge_stop(web_bridge *b);

/* Parse "HOST:PORT" as above (exposed for the daemon's config checks and tests).
 * host gets the numeric host ("127.0.0.1", "::1"); 0 or -1 with a message. */
int web_bridge_parse_addr(const char *text, unsigned flags, char *host, size_t hostlen, int *port,
                          char *err, size_t errlen);

#endif
