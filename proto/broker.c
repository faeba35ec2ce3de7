/* Broker mapping helpers (see broker.h). */
#include "base/block_hash.h"
#include "proto/broker.h"
#include <ctype.h>
#include <errno.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int fail(char *err, size_t errlen, const char *fmt, ...)
{
    if (err && errlen) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(err, errlen, fmt, ap);
        va_end(ap);
    }
    return -1;
}

int broker_url_is(const char *t) { return t && (!strncmp(t, "mqtt://", 7) || !strncmp(t, "mqtts://", 8)); }

int broker_name_ok(const char *s)
{
    size_t n = strlen(s);
    if (!n || n > BROKER_MAX_NAME)
        return 0;
    for (size_t i = 0; i < n; i++)
        if (!isalnum((unsigned char)s[i]) && s[i] != '.' && s[i] != '_' && s[i] != '-')
            return 0;
    return 1;
}

static int prefix_ok(const char *p)
{
    size_t n = strlen(p);
    if (!n || n > BROKER_MAX_PREFIX || p[0] == '$' || p[0] == '/' || p[n - 1] == '/' || strstr(p, "//"))
        return 0;
    for (size_t i = 0; i < n; i++)
        if (p[i] == '+' || p[i] == '#' || (unsigned char)p[i] < 0x21 || p[i] == 0x7f)
            return 0;
    return 1;
}

static int query_value(const char *q, const char *key, char *out, size_t n)
{
    size_t kl = strlen(key);
    for (const char *p = q; p && *p;) {
        const char *amp = strchr(p, '&');
        size_t l = amp ? (size_t)(amp - p) : strlen(p);
        if (l > kl && !strncmp(p, key, kl) && p[kl] == '=') {
            size_t vl = l - kl - 1;
            if (vl >= n)
                return -1;
            memcpy(out, p + kl + 1, vl);
            out[vl] = 0;
            return 1;
        }
        p = amp ? amp + 1 : NULL;
    }
    return 0;
}

int broker_url_parse(const char *text, broker_url *u, char *err, size_t errlen)
{
    memset(u, 0, sizeof *u);
    const char *p;
    if (!strncmp(text, "mqtt://", 7)) {
        p = text + 7;
        u->port = 1883;
    } else if (!strncmp(text, "mqtts://", 8)) {
        p = text + 8;
        u->tls = 1;
        u->port = 8883;
    } else {
        return fail(err, errlen, "broker address '%s': expected mqtt://HOST:PORT/PREFIX or mqtts://...", text);
    }
    const char *slash = strchr(p, '/');
    if (!slash)
        return fail(err, errlen, "broker address '%s': no /PREFIX", text);
    const char *hend = slash, *colon = NULL;
    if (*p == '[') {
        const char *rb = memchr(p, ']', (size_t)(slash - p));
        if (!rb)
            return fail(err, errlen, "broker address '%s': expected [IPv6]", text);
        if (rb + 1 < slash) {
            if (rb[1] != ':')
                return fail(err, errlen, "broker address '%s': expected [IPv6]:PORT", text);
            colon = rb + 1;
        }
        if ((size_t)(rb - p - 1) >= sizeof u->host || rb == p + 1)
            return fail(err, errlen, "broker address '%s': bad host", text);
        memcpy(u->host, p + 1, (size_t)(rb - p - 1));
    } else {
        for (const char *c = p; c < slash; c++)
            if (*c == ':')
                colon = c;
        hend = colon ? colon : slash;
        if (hend == p || (size_t)(hend - p) >= sizeof u->host)
            return fail(err, errlen, "broker address '%s': bad host", text);
        memcpy(u->host, p, (size_t)(hend - p));
    }
    if (colon) {
        char *end;
        errno = 0;
        long port = strtol(colon + 1, &end, 10);
        if (end != slash || errno || port < 1 || port > 65535)
            return fail(err, errlen, "broker address '%s': port must be 1..65535", text);
        u->port = (int)port;
    }
    const char *q = strchr(slash + 1, '?');
    size_t pl = q ? (size_t)(q - slash - 1) : strlen(slash + 1);
    if (pl > BROKER_MAX_PREFIX)
        return fail(err, errlen, "broker address '%s': prefix longer than %d bytes", text, BROKER_MAX_PREFIX);
    memcpy(u->prefix, slash + 1, pl);
    u->prefix[pl] = 0;
    if (!prefix_ok(u->prefix))
        return fail(err, errlen,
                    "broker address '%s': PREFIX must be non-empty topic levels without '+', '#', "
                    "empty levels or a leading '$'",
                    text);
    if (q) {
        if (query_value(q + 1, "ca", u->ca, sizeof u->ca) < 0 || query_value(q + 1, "user", u->user, sizeof u->user) < 0 ||
            query_value(q + 1, "password_file", u->password_file, sizeof u->password_file) < 0)
            return fail(err, errlen, "broker address '%s': query value too long", text);
    }
    return 0;
}

int broker_read_password(const char *path, char *out, size_t n, char *err, size_t errlen)
{
    FILE *f = fopen(path, "r");
    if (!f)
        return fail(err, errlen, "password file %s: %s", path, strerror(errno));
    if (!fgets(out, (int)n, f)) {
        fclose(f);
        return fail(err, errlen, "password file %s: empty", path);
    }
    fclose(f);
    size_t l = strlen(out);
    while (l && (out[l - 1] == '\n' || out[l - 1] == '\r'))
        out[--l] = 0;
    return 0;
}

void broker_topic_block(char *out, size_t n, const char *prefix, block_id id)
{
    snprintf(out, n, "%s/blocks/%016llx", prefix, (unsigned long long)id);
}

int broker_topic_block_id(const char *topic, const char *prefix, block_id *id)
{
    size_t pl = strlen(prefix);
    if (strncmp(topic, prefix, pl) || strncmp(topic + pl, "/blocks/", 8))
        return -1;
    const char *h = topic + pl + 8;
    if (strlen(h) != 16)
        return -1;
    uint64_t v = 0;
    for (int i = 0; i < 16; i++) {
        char c = h[i];
        int d = c >= '0' && c <= '9' ? c - '0' : c >= 'a' && c <= 'f' ? c - 'a' + 10 : -1;
        if (d < 0)
            return -1;
        v = v << 4 | (uint64_t)d;
    }
    if (v >> 63)
        return -1;
    *id = v;
    return 0;
}

int broker_block_payload(proto_buf *b, uint64_t epoch, uint64_t seq, const uint8_t *rec, size_t len)
{
    proto_mark mk;
    int rc = proto_begin_delta(b, &mk, 0, epoch, 0, seq);
    if (rc >= 0)
        rc = proto_append_record(b, &mk, rec, len);
    if (rc >= 0)
        rc = proto_finish(b, &mk);
    return rc < 0 ? rc : 0;
}

int broker_block_decode(const uint8_t *p, size_t n, block_id want_id, proto_msg *out)
{
    int rc = proto_decode(p, n, out);
    if (rc < 0)
        return rc;
    if (out->h.type != PROTO_DELTA || out->u.blocks.d.n != 1 || out->u.blocks.d.u[0].id != want_id) {
        proto_msg_free(out);
        return -PROTO_E_VALUE;
    }
    return 0;
}

int broker_meta_payload(proto_buf *b, const proto_welcome *w)
{
    proto_msg m;
    memset(&m, 0, sizeof m);
    m.h.type = PROTO_WELCOME;
    m.u.welcome = *w;
    return proto_encode(b, &m, PROTO_CODING_RAW);
}

int broker_meta_decode(const uint8_t *p, size_t n, proto_welcome *out)
{
    proto_msg m;
    int rc = proto_decode(p, n, &m);
    if (rc < 0)
        return rc;
    if (m.h.type != PROTO_WELCOME) {
        proto_msg_free(&m);
        return -PROTO_E_TYPE;
    }
    *out = m.u.welcome;
    proto_msg_free(&m);
    return 0;
}

int broker_meta_compatible(const proto_welcome *a, const proto_welcome *b, char *why, size_t n)
{
    if (a->lattice != b->lattice)
        return snprintf(why, n, "lattice %s vs %s", a->lattice ? "cubic" : "fcc", b->lattice ? "cubic" : "fcc"), 0;
    if (strcmp(a->method, b->method))
        return snprintf(why, n, "method %s vs %s", a->method, b->method), 0;
    if (a->xf.s != b->xf.s)
        return snprintf(why, n, "spacing %g vs %g", a->xf.s, b->xf.s), 0;
    if (a->block_log2 != b->block_log2 || memcmp(a->xf.R, b->xf.R, sizeof a->xf.R) ||
        memcmp(a->xf.t, b->xf.t, sizeof a->xf.t))
        return snprintf(why, n, "lattice transform or block size"), 0;
    return 1;
}

long broker_idmap_get(const broker_idmap *m, block_id id)
{
    if (!m->cap)
        return -1;
    for (size_t j = block_hash(id) & (m->cap - 1);; j = (j + 1) & (m->cap - 1)) {
        if (!m->key[j])
            return -1;
        if (m->key[j] == id + 1)
            return (long)m->val[j];
    }
}

int broker_idmap_put(broker_idmap *m, block_id id, uint32_t val)
{
    if (2 * (m->n + 1) > m->cap) {
        size_t nc = m->cap ? 2 * m->cap : 256;
        uint64_t *nk = calloc(nc, sizeof *nk);
        uint32_t *nv = calloc(nc, sizeof *nv);
        if (!nk || !nv) {
            free(nk);
            free(nv);
            return -1;
        }
        for (size_t i = 0; i < m->cap; i++)
            if (m->key[i]) {
                size_t j = block_hash(m->key[i] - 1) & (nc - 1);
                while (nk[j])
                    j = (j + 1) & (nc - 1);
                nk[j] = m->key[i];
                nv[j] = m->val[i];
            }
        free(m->key);
        free(m->val);
        m->key = nk;
        m->val = nv;
        m->cap = nc;
    }
    size_t j = block_hash(id) & (m->cap - 1);
    while (m->key[j] && m->key[j] != id + 1)
        j = (j + 1) & (m->cap - 1);
    if (!m->key[j])
        m->n++;
    m->key[j] = id + 1;
    m->val[j] = val;
    return 0;
}

void broker_idmap_free(broker_idmap *m)
{
    free(m->key);
    free(m->val);
    memset(m, 0, sizeof *m);
}
