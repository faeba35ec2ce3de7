/* The browser bridge: HTTP + WebSocket (libwebsockets) in front of the daemon's ordinary
 * socket protocol. It serves the bundled viewer's static files and turns every WebSocket
 * into what looks, to the daemon, like one more stream client.
 *
 * Per WebSocket connection the bridge makes a socketpair(AF_UNIX, SOCK_STREAM), keeps one
 * end and hands the other to the daemon through adopt_client(ctx, fd) -- the daemon treats
 * that fd exactly like an accepted TCP client (HELLO, WELCOME, SNAPSHOT, DELTA... in the
 * protocol of docs/protocol.md). There is no second format:
 *   browser -> daemon: the payloads of binary WebSocket messages are written to the socket
 *     as one byte stream (message boundaries do not matter; the protocol is length-prefixed).
 *     Text frames close the WebSocket (1003).
 *   daemon -> browser: the byte stream is cut back into protocol messages using the 16-byte
 *     header's length field (offset 8, little-endian u32); each protocol message becomes
 *     exactly one binary WebSocket message (sent as fragments of at most
 *     WEB_BRIDGE_FRAGMENT bytes, so no whole message is ever buffered). A stream that is
 *     not "FCCM" framing or whose length exceeds PROTO_MAX_MESSAGE closes the WebSocket (1011).
 * Buffers are fixed per connection (WEB_BRIDGE_BUFFER each way): when the browser does not
 * keep up the bridge stops reading its end of the socketpair, so the daemon sees an
 * ordinary slow client (its own pending-blocks logic applies); memory never grows with the
 * backlog. When the daemon closes its end, buffered bytes (e.g. ERROR/BYE) are delivered,
 * then the WebSocket is closed (1000). When the browser goes away, the bridge closes its end
 * and the daemon reads EOF.
 *
 * Threads: the bridge runs its own service thread. adopt_client is CALLED FROM THAT THREAD;
 * it must be thread-safe with respect to the daemon's network loop (e.g. push the fd to a
 * queue and wake the loop with an eventfd). It returns 0 when it took ownership of fd (it
 * must close it eventually), or -1 to refuse (the bridge then closes fd and the WebSocket,
 * status 1013). To refuse with a protocol ERROR (e.g. E_FULL) the daemon should instead
 * accept the fd, write the ERROR and close it.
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
#define WEB_BRIDGE_ALLOW_REMOTE 1u       /* flag: accept a non-loopback bind address */
#define WEB_BRIDGE_SUBPROTOCOL "fccmesh"
#define WEB_BRIDGE_MAX_ORIGINS 8

typedef struct web_bridge web_bridge;

/* The daemon's hook: take fd as a new stream client. 0 = taken, -1 = refused. */
typedef int (*web_bridge_adopt_fn)(void *ctx, int fd);

/* Upstream mode, for a daemon without an adopt hook: instead of a socketpair, each WebSocket
 * is relayed to a fresh connection that open_upstream(ctx) returns (e.g. connected to the
 * daemon's own --listen address); -1 refuses the WebSocket (1013). Same relay, same bounds. */
typedef int (*web_bridge_upstream_fn)(void *ctx);

/* Start serving on http_addr with static files from static_dir (must be a directory holding
 * index.html). Returns NULL with a message in err on a bad address, a missing directory or a
 * bind failure. flags: 0 or WEB_BRIDGE_ALLOW_REMOTE. */
web_bridge *web_bridge_start(const char *http_addr, const char *static_dir, unsigned flags,
                             web_bridge_adopt_fn adopt_client, void *ctx, char *err, size_t errlen);
web_bridge *web_bridge_start_upstream(const char *http_addr, const char *static_dir, unsigned flags,
                                      web_bridge_upstream_fn open_upstream, void *ctx, char *err,
                                      size_t errlen);
/* Origins ("http://host:port", exact) accepted besides the loopback ones by bridges started
 * after this call (the list is copied at start). */
void web_bridge_set_origins(const char *const *origins, int n);
/* The viewer directory to serve when none is given: the build tree's bundle if it exists,
 * else the installed one (FCCMESH_WEB_BUILD_DIR / FCCMESH_WEB_INSTALL_DIR at build time). */
const char *web_bridge_default_root(void);
/* The TCP port actually bound (useful with port 0). */
int web_bridge_port(const web_bridge *b);
/* Number of WebSocket connections currently bridged (for STATS and tests). */
int web_bridge_connections(const web_bridge *b);
/* Stop the service thread, close every WebSocket and socketpair end, free. NULL is fine. */
void web_bridge_stop(web_bridge *b);

/* Parse "HOST:PORT" as above (exposed for the daemon's config checks and tests).
 * host gets the numeric host ("127.0.0.1", "::1"); 0 or -1 with a message. */
int web_bridge_parse_addr(const char *text, unsigned flags, char *host, size_t hostlen, int *port,
                          char *err, size_t errlen);

#endif
