#include "proto/addr.h"
#include <stdio.h>
#include <string.h>

static int bad(char *err, size_t errlen, const char *what)
{
    if (err && errlen)
        snprintf(err, errlen, "%s", what);
    return -1;
}

int addr_split(const char *text, addr_parts *out, char *err, size_t errlen)
{
    memset(out, 0, sizeof *out);
    if (!strncmp(text, "unix:", 5)) {
        const char *p = text + 5;
        if (!*p)
            return bad(err, errlen, "empty socket path");
        if (strlen(p) >= sizeof out->path) {
            if (err && errlen)
                snprintf(err, errlen, "socket path longer than %zu bytes", sizeof out->path - 1);
            return -1;
        }
        out->kind = ADDR_UNIX;
        memcpy(out->path, p, strlen(p) + 1);
        return 0;
    }
    if (strncmp(text, "tcp://", 6))
        return bad(err, errlen, "expected tcp://HOST:PORT or unix:PATH");
    const char *h = text + 6, *colon;
    size_t hl;
    if (*h == '[') {
        const char *rb = strchr(h, ']');
        if (!rb || rb[1] != ':')
            return bad(err, errlen, "expected [IPv6]:PORT");
        h++;
        hl = (size_t)(rb - h);
        colon = rb + 1;
    } else {
        colon = strrchr(h, ':');
        if (!colon || colon == h)
            return bad(err, errlen, "expected tcp://HOST:PORT");
        hl = (size_t)(colon - h);
    }
    if (hl >= sizeof out->host)
        return bad(err, errlen, "host too long");
    memcpy(out->host, h, hl);
    out->host[hl] = 0;
    out->kind = ADDR_TCP;
    out->port = colon + 1;
    return 0;
}
