/* Daemon addresses as text, the one parser for both ends: the client's connect
 * (fccmesh_connect) and the daemon's --listen.
 *   tcp://HOST:PORT   HOST a name or numeric address, an IPv6 address in brackets ([::1]:7878)
 *                     or not (the port follows the last ':')
 *   unix:PATH         PATH shorter than a sockaddr_un path (107 bytes)
 * Only the text is split here; each end checks the host and port its own way (the client
 * resolves names and service ports, the daemon wants numbers and loopback). */
#ifndef FCCMESH_PROTO_ADDR_H
#define FCCMESH_PROTO_ADDR_H
#include <stddef.h>

#define ADDR_PATH_MAX 108   /* sizeof (struct sockaddr_un).sun_path, terminator included */

typedef enum { ADDR_TCP = 1, ADDR_UNIX = 2 } addr_kind;

typedef struct addr_parts {
    addr_kind kind;
    char host[256];          /* tcp: without brackets; may be empty only as "[]" */
    const char *port;        /* tcp: the text after the host's ':' (into the input; may be "") */
    char path[ADDR_PATH_MAX]; /* unix */
} addr_parts;

/* 0, or -1 with a message (no address prefix): "empty socket path", "socket path longer than
 * 107 bytes", "expected tcp://HOST:PORT or unix:PATH", "expected [IPv6]:PORT",
 * "expected tcp://HOST:PORT", "host too long". err may be NULL. */
int addr_split(const char *text, addr_parts *out, char *err, size_t errlen);

#endif
