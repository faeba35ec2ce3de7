/* libfccmesh: connection, handshake, and the client side of the session state machine
 * (docs/protocol.md, section 6). */
#include "proto/client.h"
#include <assert.h>
#include "base/clock.h"
#include "base/err.h"
#include "proto/addr.h"
#include "proto/broker.h"
#include "proto/client_broker.h"
#include <errno.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>

struct fccmesh_client {
    int fd;
    fccmesh_state state;
    fccmesh_options opt;
    char token[PROTO_MAX_TOKEN + 1];
    proto_decoder *dec;
    uint32_t out_seq;            /* header seq of our next message */
    proto_welcome welcome;
    int have_welcome;
    mesh_store *store;
    uint64_t epoch, seq;         /* position of the store (LIVE) */
    fccmesh_counters n;
    char err_text[PROTO_MAX_TEXT + 1];
    int closed_err;              /* what poll returns once closed */
    proto_buf out;
    proto_stats stats;           /* the last STATS received */
    fccmesh_stat stat_view[PROTO_MAX_STATS];
    fccmesh_broker *broker;      /* issue 16: mqtt:// (client_mqtt.c); everything dispatches to it */
    int base_gap;                /* the DELTA being decoded names a base revision we do not hold */
};

/* The public header restates the codec's numbers and layouts; they must agree. */
static_assert((int)FCCMESH_E_MAGIC == (int)PROTO_E_MAGIC && (int)FCCMESH_E_ADDR == (int)PROTO_E_ADDR &&
                  (int)FCCMESH_E_TIMEOUT == (int)PROTO_E_TIMEOUT && (int)FCCMESH_E_ADDR == (int)PROTO_E_MAX,
              "error codes");
static_assert((int)FCCMESH_CODING_MESHOPT == (int)PROTO_CODING_MESHOPT && (int)FCCMESH_CODING_ZSTD == (int)PROTO_CODING_ZSTD &&
                  FCCMESH_CODINGS_ALL == (1u << PROTO_CODING_COUNT) - 1,
              "codings");
static_assert(sizeof(fccmesh_key) == sizeof(vkey) && FCCMESH_KEY_DEN == VKEY_DEN, "keys");
static_assert(sizeof(((fccmesh_info *)0)->method) == sizeof(((proto_welcome *)0)->method) &&
              sizeof(((fccmesh_info *)0)->units) == sizeof(((proto_welcome *)0)->units) &&
              sizeof(((fccmesh_info *)0)->name) == sizeof(((proto_welcome *)0)->name), "names");

const char *fccmesh_strerror(int err) { return proto_strerror(err); }

void fccmesh_block_view(fccmesh_block_id id, uint64_t revision, const mesh *m, fccmesh_block *out)
{
    out->id = id;
    out->revision = revision;
    out->nv = m->nv;
    out->nt = m->nt;
    out->keys = (const fccmesh_key *)(const void *)m->v;
    out->triangles = (const uint32_t(*)[3])m->t;
}

static int send_all(fccmesh_client *c, const uint8_t *p, size_t n)
{
    while (n) {
        ssize_t w = send(c->fd, p, n, MSG_NOSIGNAL);
        if (w < 0) {
            if (errno == EINTR)
                continue;
            if (errno == EAGAIN || errno == EWOULDBLOCK) {
                struct pollfd pf = {c->fd, POLLOUT, 0};
                if (poll(&pf, 1, 5000) <= 0)
                    return -PROTO_E_TIMEOUT;
                continue;
            }
            return -PROTO_E_IO;
        }
        p += w;
        n -= (size_t)w;
        c->n.bytes_out += (uint64_t)w;
    }
    return 0;
}

static int send_msg(fccmesh_client *c, proto_msg *m)
{
    if (c->broker) /* issue 16: no requests over a broker */
        return -PROTO_E_STATE;
    if (c->state == FCCMESH_CLOSED)
        return -PROTO_E_IO;
    c->out.n = 0;
    m->h.seq = c->out_seq;
    int r = proto_encode(&c->out, m, PROTO_CODING_RAW);
    if (r)
        return r;
    c->out_seq++;
    return send_all(c, c->out.p, c->out.n);
}

static int send_simple(fccmesh_client *c, uint8_t type)
{
    proto_msg m;
    memset(&m, 0, sizeof m);
    m.h.type = type;
    return send_msg(c, &m);
}

int fccmesh_ping(fccmesh_client *c, uint64_t nonce)
{
    proto_msg m;
    memset(&m, 0, sizeof m);
    m.h.type = PROTO_PING;
    m.u.ping.nonce = nonce;
    m.u.ping.time_ns = fcc_now_ns();
    return send_msg(c, &m);
}

int fccmesh_send_pose(fccmesh_client *c, const char *source, uint64_t t_ns, const double p[3], const double q[4])
{
    if (!c->have_welcome || c->welcome.version < 2)
        return -PROTO_E_VERSION;
    if (!source || !*source || strlen(source) > PROTO_MAX_NAME)
        return -PROTO_E_VALUE;
    double n2 = 0;
    for (int i = 0; i < 3; i++)
        if (!(p[i] - p[i] == 0))
            return -PROTO_E_VALUE;   /* NaN or infinite */
    for (int i = 0; i < 4; i++) {
        if (!(q[i] - q[i] == 0))
            return -PROTO_E_VALUE;
        n2 += q[i] * q[i];
    }
    /* |n - 1| <= tol  <=>  (1 - tol)^2 <= n2 <= (1 + tol)^2 */
    if (n2 < (1 - PROTO_POSE_QUAT_TOL) * (1 - PROTO_POSE_QUAT_TOL) || n2 > (1 + PROTO_POSE_QUAT_TOL) * (1 + PROTO_POSE_QUAT_TOL))
        return -PROTO_E_VALUE;
    proto_msg m;
    memset(&m, 0, sizeof m);
    m.h.type = PROTO_POSE;
    m.u.pose.timestamp_ns = t_ns;
    memcpy(m.u.pose.p, p, sizeof m.u.pose.p);
    memcpy(m.u.pose.q, q, sizeof m.u.pose.q);
    snprintf(m.u.pose.source, sizeof m.u.pose.source, "%s", source);
    return send_msg(c, &m);
}

int fccmesh_subscribe(fccmesh_client *c, const fccmesh_region *region)
{
    if (region->frame < 0 || region->frame > 2)
        return -PROTO_E_VALUE;
    proto_msg m;
    memset(&m, 0, sizeof m);
    m.h.type = PROTO_SUBSCRIBE;
    m.u.subscribe.frame = (uint8_t)region->frame;
    if (region->frame)
        for (int i = 0; i < 3; i++) {
            m.u.subscribe.lo[i] = region->lo[i];
            m.u.subscribe.hi[i] = region->hi[i];
        }
    int r = send_msg(c, &m);
    if (!r && c->state != FCCMESH_IN_SNAPSHOT)
        c->state = FCCMESH_WAIT_SNAPSHOT;
    return r;
}

int fccmesh_request_stats(fccmesh_client *c) { return send_simple(c, PROTO_STATS); }

int fccmesh_resync(fccmesh_client *c)
{
    if (c->broker) /* issue 16 */
        return fccmesh_broker_resync(c->broker);
    proto_msg m;
    memset(&m, 0, sizeof m);
    m.h.type = PROTO_RESYNC;
    m.u.resync.epoch = c->epoch;
    m.u.resync.seq = c->seq;
    int r = send_msg(c, &m);
    if (!r && c->state != FCCMESH_IN_SNAPSHOT)
        c->state = FCCMESH_WAIT_SNAPSHOT;
    return r;
}

static void close_with(fccmesh_client *c, int err)
{
    c->state = FCCMESH_CLOSED;
    if (!c->closed_err)
        c->closed_err = err;
}

static int apply_blocks(fccmesh_client *c, proto_msg *m)
{
    mesh_delta *d = &m->u.blocks.d;
    for (size_t i = 0; i < d->n; i++) {
        block_update *u = &d->u[i];
        int r = mesh_store_put(c->store, u->id, u->revision, &u->m);
        if (r < 0)
            return -PROTO_E_NOMEM;
        if (r == 1) {
            c->n.blocks_changed++;
            if (c->opt.cb.on_block) {
                uint64_t rev;
                const mesh *now = mesh_store_find(c->store, u->id, &rev);
                fccmesh_block b;
                if (now && now->nt)
                    fccmesh_block_view(u->id, u->revision, now, &b);
                c->opt.cb.on_block(c->opt.cb.user, u->id, u->revision, now && now->nt ? &b : NULL);
            }
        }
    }
    return 0;
}

/* The bases of a DELTA's diff records: the held blocks, when the client is live at the
 * DELTA's base (otherwise it will not apply it: a gap, or a snapshot to wait for). */
static int held_base(void *user, uint64_t epoch, uint64_t base_seq, block_id id, uint64_t want, const mesh **m,
                     uint64_t *revision)
{
    fccmesh_client *c = user;
    if (c->state != FCCMESH_LIVE || epoch != c->epoch || base_seq != c->seq)
        return 1;
    *m = mesh_store_find(c->store, id, revision);
    if (!*m || *revision != want) { /* not what the server thinks we hold: resync, as on a gap */
        c->base_gap = 1;
        return 1;
    }
    return 0;
}

/* One message through the state machine. 0, or a negative error that ends the session. */
static int handle(fccmesh_client *c, proto_msg *m)
{
    const fccmesh_callbacks *cb = &c->opt.cb;
    if (!c->have_welcome && m->h.type != PROTO_WELCOME && m->h.type != PROTO_ERROR && m->h.type != PROTO_BYE)
        return -PROTO_E_STATE;
    switch (m->h.type) {
    case PROTO_WELCOME: {
        if (c->have_welcome)
            return -PROTO_E_STATE;
        const proto_welcome *w = &m->u.welcome;
        if (w->version < PROTO_VERSION_MIN || w->version > PROTO_VERSION_MAX)
            return -PROTO_E_VERSION;
        if (w->coding != PROTO_CODING_RAW && !(c->opt.codings & (1u << w->coding)))
            return -PROTO_E_CODEC;
        c->welcome = *w;
        c->have_welcome = 1;
        c->state = FCCMESH_WAIT_SNAPSHOT;
        return 0;
    }
    case PROTO_SNAPSHOT: {
        const proto_blocks *b = &m->u.blocks;
        if (m->h.flags & PROTO_FLAG_BEGIN) {
            mesh_store_clear(c->store);
            c->state = FCCMESH_IN_SNAPSHOT;
            c->epoch = b->d.epoch;
            c->seq = b->d.seq;
            if (cb->on_snapshot)
                cb->on_snapshot(cb->user, 1, b->d.epoch, b->d.seq);
        } else if (c->state != FCCMESH_IN_SNAPSHOT) {
            return -PROTO_E_STATE;
        } else if (b->d.epoch != c->epoch || b->d.seq != c->seq) {
            return -PROTO_E_VALUE;   /* parts of one snapshot disagree */
        }
        int r = apply_blocks(c, m);
        if (r)
            return r;
        if (m->h.flags & PROTO_FLAG_END) {
            c->state = FCCMESH_LIVE;
            c->n.snapshots++;
            if (cb->on_snapshot)
                cb->on_snapshot(cb->user, 0, c->epoch, c->seq);
        }
        return 0;
    }
    case PROTO_DELTA: {
        const proto_blocks *b = &m->u.blocks;
        if (c->state == FCCMESH_IN_SNAPSHOT)
            return -PROTO_E_STATE;
        if (c->state == FCCMESH_WAIT_SNAPSHOT)
            return 0;   /* after a gap: everything until the next snapshot is moot */
        if (b->d.epoch != c->epoch || b->base_seq != c->seq || c->base_gap) {
            c->base_gap = 0;
            c->n.resyncs++;
            if (cb->on_resync)
                cb->on_resync(cb->user, c->epoch, c->seq);
            return fccmesh_resync(c);
        }
        int r = apply_blocks(c, m);
        if (r)
            return r;
        c->seq = b->d.seq;
        c->n.deltas++;
        if (cb->on_delta)
            cb->on_delta(cb->user, c->epoch, c->seq, b->d.n);
        return 0;
    }
    case PROTO_STATS:
        c->stats = m->u.stats;
        for (int i = 0; i < c->stats.n; i++) {
            const proto_stat *e = &c->stats.e[i];
            c->stat_view[i] = (fccmesh_stat){e->key, e->kind == PROTO_STAT_F64, e->kind == PROTO_STAT_F64 ? 0 : e->v.u,
                                             e->kind == PROTO_STAT_F64 ? e->v.f : 0};
        }
        c->n.stats++;
        if (cb->on_stats)
            cb->on_stats(cb->user, c->stat_view, c->stats.n);
        return 0;
    case PROTO_PING: {
        proto_msg p;
        memset(&p, 0, sizeof p);
        p.h.type = PROTO_PONG;
        p.u.ping = m->u.ping;
        return send_msg(c, &p);
    }
    case PROTO_PONG:
        if (cb->on_pong)
            cb->on_pong(cb->user, m->u.ping.nonce, fcc_now_ns() - m->u.ping.time_ns);
        return 0;
    case PROTO_ERROR:
        snprintf(c->err_text, sizeof c->err_text, "%s", m->u.error.text);
        close_with(c, m->u.error.code ? -(int)m->u.error.code : -PROTO_E_IO);
        return 0;
    case PROTO_BYE:
        snprintf(c->err_text, sizeof c->err_text, "%s", m->u.error.text);
        close_with(c, -PROTO_E_IO);
        return 0;
    default: /* HELLO, SUBSCRIBE, RESYNC: client-to-server only */
        return -PROTO_E_STATE;
    }
}

static int read_some(fccmesh_client *c, int timeout_ms, int *processed)
{
    struct pollfd pf = {c->fd, POLLIN, 0};
    int pr = poll(&pf, 1, timeout_ms);
    if (pr < 0)
        return errno == EINTR ? 0 : -PROTO_E_IO;
    if (pr == 0)
        return 0;
    uint8_t buf[65536];
    ssize_t got = recv(c->fd, buf, sizeof buf, 0);
    if (got < 0) {
        if (errno == EINTR || errno == EAGAIN || errno == EWOULDBLOCK)
            return 0;
        return proto_decoder_pending(c->dec) ? -PROTO_E_TRUNCATED : -PROTO_E_IO;
    }
    if (got == 0) {
        close_with(c, proto_decoder_pending(c->dec) ? -PROTO_E_TRUNCATED : -PROTO_E_IO);
        return 0;
    }
    c->n.bytes_in += (uint64_t)got;
    const uint8_t *p = buf;
    size_t n = (size_t)got;
    proto_msg m;
    int r;
    while (c->state != FCCMESH_CLOSED && (r = proto_decoder_next(c->dec, &p, &n, &m)) == 1) {
        c->n.messages_in++;
        if (m.h.type == PROTO_SNAPSHOT || m.h.type == PROTO_DELTA) {
            (*processed)++;
            c->n.mesh_messages++;
        }
        int e = handle(c, &m);
        proto_msg_free(&m);
        if (e)
            return e;
    }
    return c->state == FCCMESH_CLOSED ? 0 : r;
}

int fccmesh_poll(fccmesh_client *c, int timeout_ms)
{
    if (c->broker) /* issue 16 */
        return fccmesh_broker_poll(c->broker, timeout_ms);
    if (c->state == FCCMESH_CLOSED)
        return c->closed_err ? c->closed_err : -PROTO_E_IO;
    int processed = 0;
    int r = read_some(c, timeout_ms, &processed);
    if (r < 0) {
        close_with(c, r);
        return r;
    }
    /* drain what is already buffered in the socket, without waiting (bounded) */
    for (int i = 0; i < 64 && c->state != FCCMESH_CLOSED; i++) {
        struct pollfd pf = {c->fd, POLLIN, 0};
        if (poll(&pf, 1, 0) <= 0)
            break;
        if ((r = read_some(c, 0, &processed)) < 0) {
            close_with(c, r);
            return r;
        }
    }
    if (c->state == FCCMESH_CLOSED && !processed)
        return c->closed_err;
    return processed;
}

int fccmesh_wait_live(fccmesh_client *c, int timeout_ms)
{
    uint64_t end = fcc_now_ns() + (uint64_t)timeout_ms * 1000000u;
    while (fccmesh_get_state(c) != FCCMESH_LIVE) {
        uint64_t t = fcc_now_ns();
        if (t >= end)
            return -PROTO_E_TIMEOUT;
        int r = fccmesh_poll(c, (int)((end - t) / 1000000u) + 1);
        if (r < 0)
            return r;
    }
    return 0;
}

/* Connect to addr; on failure the cause in words into why (if given). */
static int dial(const char *addr, int *fd, char *why, size_t n)
{
    addr_parts a;
    char e[160];
    if (addr_split(addr, &a, e, sizeof e)) {
        if (strncmp(addr, "unix:", 5) && strncmp(addr, "tcp://", 6)) /* a client takes a broker too */
            fcc_err(why, n, "expected tcp://HOST:PORT, unix:PATH or mqtt://HOST:PORT/PREFIX");
        else
            fcc_err(why, n, "%s", e);
        return -PROTO_E_ADDR;
    }
    if (a.kind == ADDR_UNIX) {
        struct sockaddr_un sa;
        memset(&sa, 0, sizeof sa);
        sa.sun_family = AF_UNIX;
        memcpy(sa.sun_path, a.path, strlen(a.path));
        int s = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
        if (s < 0) {
            fcc_err(why, n, "socket: %s", strerror(errno));
            return -PROTO_E_IO;
        }
        if (connect(s, (struct sockaddr *)&sa, sizeof sa)) {
            int en = errno;
            close(s);
            if (en == ENOENT)
                fcc_err(why, n, "no such socket %s", a.path);
            else if (en == ECONNREFUSED)
                fcc_err(why, n, "connection refused: nothing listens on %s", a.path);
            else
                fcc_err(why, n, "%s: %s", a.path, strerror(en));
            return -PROTO_E_ADDR;
        }
        *fd = s;
        return 0;
    }
    if (!*a.port) {
        fcc_err(why, n, "no port in %s (tcp://HOST:PORT)", addr);
        return -PROTO_E_ADDR;
    }
    struct addrinfo hints, *res = NULL;
    memset(&hints, 0, sizeof hints);
    hints.ai_family = AF_UNSPEC;
    hints.ai_socktype = SOCK_STREAM;
    int g = getaddrinfo(a.host, a.port, &hints, &res);
    if (g || !res) {
        fcc_err(why, n, "cannot resolve %s port %s: %s", a.host, a.port, g ? gai_strerror(g) : "no address");
        return -PROTO_E_ADDR;
    }
    int r = -PROTO_E_ADDR, en = 0;
    for (struct addrinfo *ai = res; ai; ai = ai->ai_next) {
        int s = socket(ai->ai_family, ai->ai_socktype | SOCK_CLOEXEC, ai->ai_protocol);
        if (s < 0) {
            en = errno;
            continue;
        }
        if (!connect(s, ai->ai_addr, ai->ai_addrlen)) {
            int one = 1;
            setsockopt(s, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
            *fd = s;
            r = 0;
            break;
        }
        en = errno;
        close(s);
    }
    freeaddrinfo(res);
    if (r && en == ECONNREFUSED)
        fcc_err(why, n, "connection refused by %s port %s", a.host, a.port);
    else if (r)
        fcc_err(why, n, "%s port %s: %s", a.host, a.port, strerror(en));
    return r;
}

int fccmesh_connect(const char *addr, const fccmesh_options *opt, fccmesh_client **out)
{
    *out = NULL;
    if (broker_url_is(addr)) { /* issue 16: a broker (client_mqtt.c) */
        fccmesh_client *c = calloc(1, sizeof *c);
        if (!c)
            return -PROTO_E_NOMEM;
        c->fd = -1;
        int r = fccmesh_broker_connect(addr, opt, &c->broker);
        if (r) {
            fccmesh_close(c);
            return r;
        }
        *out = c;
        return 0;
    }
    int fd = -1;
    int r = dial(addr, &fd, opt ? opt->why : NULL, opt ? opt->why_len : 0);
    if (r)
        return r;
    return fccmesh_attach(fd, opt, out);
}

int fccmesh_attach(int fd, const fccmesh_options *opt, fccmesh_client **out)
{
    *out = NULL;
    fccmesh_client *c = calloc(1, sizeof *c);
    if (!c) {
        close(fd);
        return -PROTO_E_NOMEM;
    }
    c->fd = fd;
    if (opt)
        c->opt = *opt;
    /* raw is always acceptable (so 0 means raw only, as on the wire); undefined bits dropped */
    c->opt.codings = (c->opt.codings & FCCMESH_CODINGS_ALL) | 1u << PROTO_CODING_RAW;
    if (!c->opt.timeout_ms)
        c->opt.timeout_ms = 5000;
    c->dec = proto_decoder_new(0);
    c->store = mesh_store_new();
    if (!c->dec || !c->store) {
        fccmesh_close(c);
        return -PROTO_E_NOMEM;
    }
    proto_decoder_check_seq(c->dec, 0);
    proto_decoder_set_bases(c->dec, &(proto_base_src){held_base, c});
    c->state = FCCMESH_WAIT_SNAPSHOT;
    proto_msg h;
    memset(&h, 0, sizeof h);
    h.h.type = PROTO_HELLO;
    h.u.hello.version_min = PROTO_VERSION_MIN;
    h.u.hello.version_max = PROTO_VERSION_MAX;
    h.u.hello.codings = c->opt.codings;
    if (c->opt.token && strlen(c->opt.token) > PROTO_MAX_TOKEN) {
        fccmesh_close(c);
        return -PROTO_E_LIMIT;
    }
    snprintf(h.u.hello.token, sizeof h.u.hello.token, "%s", c->opt.token ? c->opt.token : "");
    snprintf(h.u.hello.name, sizeof h.u.hello.name, "%s", c->opt.name ? c->opt.name : "libfccmesh/" FCCMESH_VERSION_STRING);
    int r = send_msg(c, &h);
    if (!r) {
        uint64_t end = fcc_now_ns() + (uint64_t)c->opt.timeout_ms * 1000000u;
        while (!c->have_welcome && !r) {
            uint64_t t = fcc_now_ns();
            if (t >= end) {
                r = -PROTO_E_TIMEOUT;
                break;
            }
            int processed = 0;
            r = read_some(c, (int)((end - t) / 1000000u) + 1, &processed);
            if (!r && c->state == FCCMESH_CLOSED)
                r = c->closed_err ? c->closed_err : -PROTO_E_IO;
        }
    }
    if (r) {
        if (opt && opt->why)
            fcc_err(opt->why, opt->why_len, "%s", c->err_text[0] ? c->err_text : proto_strerror(r));
        fccmesh_close(c);
        return r;
    }
    *out = c;
    return 0;
}

void fccmesh_close(fccmesh_client *c)
{
    if (!c)
        return;
    fccmesh_broker_close(c->broker); /* issue 16 */
    if (c->fd >= 0 && c->state != FCCMESH_CLOSED && c->have_welcome) {
        proto_msg m;
        memset(&m, 0, sizeof m);
        m.h.type = PROTO_BYE;
        send_msg(c, &m);
    }
    if (c->fd >= 0)
        close(c->fd);
    proto_decoder_free(c->dec);
    mesh_store_free(c->store);
    proto_buf_free(&c->out);
    free(c);
}

/* issue 16: each getter answers from the broker reader when there is one */
int fccmesh_fd(const fccmesh_client *c) { return c->broker ? fccmesh_broker_fd(c->broker) : c->fd; }
fccmesh_state fccmesh_get_state(const fccmesh_client *c)
{
    return c->broker ? fccmesh_broker_state(c->broker) : c->state;
}
const proto_welcome *fccmesh_welcome(const fccmesh_client *c)
{
    return c->broker ? fccmesh_broker_welcome(c->broker) : &c->welcome;
}
const mesh_store *fccmesh_store(const fccmesh_client *c) { return c->broker ? fccmesh_broker_store(c->broker) : c->store; }
void fccmesh_get_counters(const fccmesh_client *c, fccmesh_counters *out)
{
    if (c->broker)
        fccmesh_broker_counters(c->broker, out);
    else
        *out = c->n;
}
const char *fccmesh_error_text(const fccmesh_client *c)
{
    return c->broker && !c->err_text[0] ? fccmesh_broker_error_text(c->broker) : c->err_text;
}

void fccmesh_position(const fccmesh_client *c, uint64_t *epoch, uint64_t *seq)
{
    if (c->broker) {
        fccmesh_broker_position(c->broker, epoch, seq);
        return;
    }
    *epoch = c->epoch;
    *seq = c->seq;
}

int fccmesh_wait_idle(fccmesh_client *c, int quiet_ms, int timeout_ms)
{
    uint64_t start = fcc_now_ns(), end = start + (uint64_t)timeout_ms * 1000000u, quiet = (uint64_t)quiet_ms * 1000000u;
    uint64_t last = start;   /* the last mesh progress (poll > 0) */
    for (;;) {
        uint64_t t = fcc_now_ns();
        int live = fccmesh_get_state(c) == FCCMESH_LIVE;
        if (live && t - last >= quiet)
            return 0;
        if (t >= end)
            return -PROTO_E_TIMEOUT;
        uint64_t wait = end - t;
        if (live && last + quiet - t < wait)
            wait = last + quiet - t;
        int r = fccmesh_poll(c, (int)(wait / 1000000u) + 1);
        if (r < 0)
            return r;
        if (r > 0)
            last = fcc_now_ns();
    }
}

size_t fccmesh_get_stats(const fccmesh_client *c, fccmesh_stat *out, size_t cap)
{
    for (size_t i = 0; i < c->stats.n && i < cap; i++)
        out[i] = c->stat_view[i];
    return c->stats.n;
}
