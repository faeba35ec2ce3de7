/* One client connection (see session.h): lifecycle, input and timers. */
#include "daemon/session_int.h"
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>

session *session_new(int fd, const session_env *env, uint64_t now_ns)
{
    session *s = calloc(1, sizeof *s);
    if (!s)
        return NULL;
    s->dec = proto_decoder_new(env->cfg->max_message < 65536 ? env->cfg->max_message : 65536);
    if (!s->dec) {
        free(s);
        return NULL;
    }
    proto_decoder_check_seq(s->dec, 0);
    s->fd = fd;
    s->env = env;
    s->st = SESSION_HELLO_WAIT;
    s->born_ns = s->last_in_ns = s->last_out_ns = now_ns;
    return s;
}

void session_free(session *s)
{
    if (!s)
        return;
    if (s->fd >= 0)
        close(s->fd);
    if (s->coding_counted)
        atomic_fetch_sub(&s->env->coding_users[s->coding], 1);
    proto_decoder_free(s->dec);
    proto_buf_free(&s->out);
    for (size_t i = s->ref_head; i < s->nrefs; i++)
        pub_frame_unref(s->refs[i].f);
    free(s->refs);
    block_set_free(&s->pending);
    free(s->scratch);
    free(s);
}

int session_fd(const session *s) { return s->fd; }
session_state session_get_state(const session *s) { return s->st; }
size_t session_pending(const session *s) { return s->pending.n; }
size_t session_buffered(const session *s) { return s->out.n - s->off + s->ref_bytes; }
size_t session_bytes(const session *s)
{
    return sizeof *s + s->out.cap + s->refcap * sizeof *s->refs + block_set_bytes(&s->pending) +
           s->scratch_cap * sizeof(block_id);
}
int session_in_step(const session *s)
{
    return s->st == SESSION_LIVE && !s->snap_active && s->pending.n == 0 && s->synced &&
           s->seq == feed_seq(s->env->feed);
}

/* ---- input ---- */

static int tokens_equal(const char *a, const char *b)
{
    size_t la = strlen(a), lb = strlen(b);
    unsigned char d = (unsigned char)(la != lb);
    for (size_t i = 0; i < la; i++)
        d |= (unsigned char)(a[i] ^ b[i < lb ? i : 0]);
    return d == 0;
}

/* Well-formed UTF-8 (no overlongs, surrogates or code points past U+10FFFF). */
static int utf8_valid(const char *str)
{
    const unsigned char *p = (const unsigned char *)str;
    while (*p) {
        unsigned c = *p++;
        int n;
        unsigned min;
        if (c < 0x80)
            continue;
        else if ((c & 0xE0) == 0xC0)
            n = 1, min = 0x80, c &= 0x1F;
        else if ((c & 0xF0) == 0xE0)
            n = 2, min = 0x800, c &= 0x0F;
        else if ((c & 0xF8) == 0xF0)
            n = 3, min = 0x10000, c &= 0x07;
        else
            return 0;
        for (int i = 0; i < n; i++, p++) {
            if ((*p & 0xC0) != 0x80)
                return 0;
            c = c << 6 | (*p & 0x3Fu);
        }
        if (c < min || c > 0x10FFFF || (c >= 0xD800 && c <= 0xDFFF))
            return 0;
    }
    return 1;
}

static void on_hello(session *s, const proto_hello *h)
{
    if (!utf8_valid(h->token) || !utf8_valid(h->name)) {
        session_send_error(s, PROTO_E_VALUE, "HELLO token and name must be UTF-8");
        return;
    }
    if (h->version_min > PROTO_VERSION_MAX || h->version_max < PROTO_VERSION_MIN) {
        session_send_error(s, PROTO_E_VERSION, "no common protocol version");
        return;
    }
    if (s->env->cfg->token[0]) {
        const session_env *e = s->env;
        if (e->auth_throttled && e->auth_throttled(e->ud, s->peer, s->last_in_ns)) {
            session_send_error(s, PROTO_E_AUTH, "too many failed token attempts from this peer; retry later");
            return;
        }
        if (!tokens_equal(h->token, e->cfg->token)) {
            if (e->auth_failed)
                e->auth_failed(e->ud, s->peer, s->last_in_ns);
            session_send_error(s, PROTO_E_AUTH, h->token[0] ? "bad token" : "no token given: this server requires one");
            return;
        }
    }
    if (h->codings & (1u << PROTO_CODING_DIFF))
        s->coding = PROTO_CODING_DIFF;
    else if (h->codings & (1u << PROTO_CODING_DELTA))
        s->coding = PROTO_CODING_DELTA;
    else if (h->codings & (1u << PROTO_CODING_MESHOPT))
        s->coding = PROTO_CODING_MESHOPT;
    else if (h->codings & (1u << PROTO_CODING_ZSTD))
        s->coding = PROTO_CODING_ZSTD;
    else
        s->coding = PROTO_CODING_RAW;
    if (s->env->coding_users && !s->coding_counted) {
        atomic_fetch_add(&s->env->coding_users[s->coding], 1);
        s->coding_counted = 1;
    }
    proto_msg m;
    memset(&m, 0, sizeof m);
    m.h.type = PROTO_WELCOME;
    proto_welcome *w = &m.u.welcome;
    s->version = h->version_max < PROTO_VERSION_MAX ? h->version_max : PROTO_VERSION_MAX;
    w->version = s->version;
    w->lattice = (uint8_t)s->env->lattice;
    w->coding = (uint8_t)s->coding;
    w->block_log2 = GRID_B_LOG2;
    w->vkey_den = VKEY_DEN;
    w->epoch = feed_epoch(s->env->feed);
    w->seq = feed_seq(s->env->feed);
    w->xf = s->env->xf;
    snprintf(w->method, sizeof w->method, "%s", s->env->method);
    snprintf(w->units, sizeof w->units, "m");
    snprintf(w->name, sizeof w->name, "fccmeshd");
    if (sess_put_msg(s, &m) < 0) {
        session_send_error(s, PROTO_E_NOMEM, "cannot encode WELCOME");
        return;
    }
    s->st = SESSION_LIVE;
    sess_start_snapshot(s);
}

static void handle(session *s, proto_msg *m)
{
    int type = m->h.type;
    if (s->st == SESSION_HELLO_WAIT && type == PROTO_POSE && s->env->cfg->token[0]) {
        session_send_error(s, PROTO_E_AUTH, "POSE needs a HELLO with the token first");
        return;
    }
    if (s->st == SESSION_HELLO_WAIT && type != PROTO_HELLO) {
        session_send_error(s, PROTO_E_STATE, "HELLO expected first");
        return;
    }
    switch (type) {
    case PROTO_HELLO:
        if (s->st != SESSION_HELLO_WAIT)
            session_send_error(s, PROTO_E_STATE, "HELLO sent twice");
        else
            on_hello(s, &m->u.hello);
        break;
    case PROTO_SUBSCRIBE:
        sess_set_region(s, &m->u.subscribe);
        sess_start_snapshot(s);
        break;
    case PROTO_RESYNC:
        sess_start_snapshot(s);
        break;
    case PROTO_STATS:
        session_send_stats(s);
        break;
    case PROTO_PING: {
        proto_msg r;
        memset(&r, 0, sizeof r);
        r.h.type = PROTO_PONG;
        r.u.ping = m->u.ping;
        if (sess_put_msg(s, &r) < 0)
            session_send_error(s, PROTO_E_NOMEM, "cannot encode PONG");
        break;
    }
    case PROTO_PONG:
        break;
    case PROTO_POSE: {
        if (s->version < 2) {
            session_send_error(s, PROTO_E_TYPE, "POSE needs protocol version 2 (this session speaks 1)");
            break;
        }
        char why[160] = "";
        int r = s->env->on_pose ? s->env->on_pose(s->env->ud, &m->u.pose, why, sizeof why) : -PROTO_E_VALUE;
        if (r < 0)
            session_send_error(s, -r, why[0] ? why : "POSE not accepted");
        break;
    }
    case PROTO_BYE:
    case PROTO_ERROR:
        /* the peer is leaving: nothing more to say */
        die(s);
        break;
    default:
        session_send_error(s, PROTO_E_STATE, "message type not accepted from a client");
        break;
    }
}

static int reading(const session *s) { return s->st == SESSION_HELLO_WAIT || s->st == SESSION_LIVE; }


/* Decode and handle the stashed input while there is room for replies. */
static void decode_stash(session *s, uint64_t now_ns)
{
    while (s->in_off < s->in_n && reading(s) && has_room(s)) {
        const uint8_t *p = s->in + s->in_off;
        size_t n = s->in_n - s->in_off;
        proto_msg m;
        int rc = proto_decoder_next(s->dec, &p, &n, &m);
        s->in_off = s->in_n - n;
        if (rc == 1) {
            s->last_in_ns = now_ns;   /* only complete messages count as activity */
            handle(s, &m);
            proto_msg_free(&m);
        } else if (rc < 0) {
            char text[160];
            snprintf(text, sizeof text, "bad message: %s", proto_strerror(rc));
            session_send_error(s, rc, text);
        }
    }
    if (s->in_off >= s->in_n || !reading(s))
        s->in_off = s->in_n = 0;
}

int session_wants_read(const session *s)
{
    if (s->st == SESSION_CLOSING) /* input is discarded so the socket does not stay readable; */
        return !s->peer_eof;      /* at its end of stream there is nothing more to wait for */
    return reading(s) && s->in_n == 0 && has_room(s);
}

void session_on_readable(session *s, uint64_t now_ns)
{
    decode_stash(s, now_ns);
    for (int round = 0; round < 16 && reading(s) && s->in_n == 0 && has_room(s); round++) {
        ssize_t r = recv(s->fd, s->in, sizeof s->in, MSG_DONTWAIT);
        if (r == 0) {
            if (proto_decoder_pending(s->dec) > 0) {
                /* half-closed inside a message: say so (the write side may still be open) */
                session_send_error(s, -PROTO_E_TRUNCATED, "the stream ended inside a message");
                s->peer_eof = 1;
                break;
            }
            die(s);  /* peer closed between messages: nothing to answer */
            return;
        }
        if (r < 0) {
            if (errno == EINTR)
                continue;
            if (errno != EAGAIN && errno != EWOULDBLOCK)
                die(s);
            break;
        }
        s->in_off = 0;
        s->in_n = (size_t)r;
        decode_stash(s, now_ns);
    }
    if (s->st == SESSION_CLOSING) {
        /* discard further input so the socket does not stay readable */
        uint8_t buf[16384];
        for (int i = 0; i < 4 && !s->peer_eof; i++) {
            ssize_t r = recv(s->fd, buf, sizeof buf, MSG_DONTWAIT);
            s->peer_eof = r == 0; /* (a readable end of stream would wake the loop forever) */
            if (r <= 0)
                break;
        }
    }
    if (s->st != SESSION_DEAD)
        sess_progress(s, now_ns);
}

void session_on_hangup(session *s, uint64_t now_ns)
{
    if (session_wants_read(s))
        session_on_readable(s, now_ns);   /* reads the end of stream (or the error) */
    else
        die(s);                           /* not reading: the peer is gone either way */
}

/* After output drained: handle the stashed input it made room for. */
static void resume_input(session *s, uint64_t now_ns)
{
    if (s->in_n && reading(s) && has_room(s)) {
        decode_stash(s, now_ns);
        if (s->st != SESSION_DEAD)
            sess_progress(s, now_ns);
    }
}

void session_on_writable(session *s, uint64_t now_ns)
{
    if (s->st == SESSION_DEAD)
        return;
    sess_progress(s, now_ns);
    resume_input(s, now_ns);
}

int session_wants_write(const session *s) { return s->st != SESSION_DEAD && session_buffered(s) > 0; }
uint64_t session_born_ns(const session *s) { return s->born_ns; }
void session_set_peer(session *s, const char *peer) { snprintf(s->peer, sizeof s->peer, "%s", peer); }

/* Cut off with ERROR, dropping what the client was not sent yet so the ERROR reaches it. */
static void cut(session *s, int code, const char *text, uint64_t now_ns)
{
    sess_cut_unsent(s);
    session_send_error(s, code, text);
    sess_flush(s, now_ns);
}

/* A client with unread requests and no room for their replies this long is cut off. */
#define SESSION_STALL_MAX_S 10.0

int session_check_idle(session *s, uint64_t now_ns, double idle_s)
{
    if (s->st == SESSION_DEAD)
        return 0;
    if (s->st == SESSION_CLOSING) {
        if (!s->closing_since_ns)
            s->closing_since_ns = now_ns;
        else if (now_ns - s->closing_since_ns > 2000000000ull) {
            die(s);
            return 1;
        }
        return 0;
    }
    double hs = s->env->cfg->handshake_timeout;
    if (s->st == SESSION_HELLO_WAIT && hs > 0 && (double)(now_ns - s->born_ns) > hs * 1e9) {
        cut(s, PROTO_E_TIMEOUT, "no complete HELLO within --handshake-timeout", now_ns);
        return 1;
    }
    uint8_t peek;
    if (!has_room(s) && (s->in_n || recv(s->fd, &peek, 1, MSG_PEEK | MSG_DONTWAIT) == 1)) {
        double stall = idle_s > 0 && idle_s < SESSION_STALL_MAX_S ? idle_s : SESSION_STALL_MAX_S;
        if (!s->blocked_since_ns)
            s->blocked_since_ns = now_ns;
        else if ((double)(now_ns - s->blocked_since_ns) > stall * 1e9) {
            cut(s, PROTO_E_LIMIT, "replies over --client-buffer: the client does not read them", now_ns);
            return 1;
        }
        return 0;   /* the stall limit, not idleness, applies while blocked */
    } else {
        s->blocked_since_ns = 0;
    }
    uint64_t last = s->last_in_ns > s->last_out_ns ? s->last_in_ns : s->last_out_ns;
    if (idle_s > 0 && (double)(now_ns - last) > idle_s * 1e9) {
        session_send_error(s, PROTO_E_TIMEOUT, "idle too long");
        sess_flush(s, now_ns);
        return 1;
    }
    return 0;
}

void session_progress(session *s, uint64_t now_ns)
{
    if (s->st == SESSION_DEAD)
        return;
    sess_progress(s, now_ns);
    resume_input(s, now_ns);
}

