/* A session's send queue (see session_int.h). */
#include "daemon/session_int.h"
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/uio.h>

/* The unsent output as at most n iovecs, in order (own bytes and shared frames). */
static int gather(const session *s, struct iovec *iov, int n)
{
    int k = 0;
    size_t pos = s->off, i;
    for (i = s->ref_head; i < s->nrefs && k + 3 <= n; i++) {
        const struct out_ref *r = &s->refs[i];
        if (r->at > pos)
            iov[k++] = (struct iovec){s->out.p + pos, r->at - pos};
        pos = r->at;
        if (r->sent < PROTO_HEADER_SIZE)
            iov[k++] = (struct iovec){(void *)(r->hdr + r->sent), PROTO_HEADER_SIZE - r->sent};
        size_t b = r->sent > PROTO_HEADER_SIZE ? r->sent : PROTO_HEADER_SIZE;
        if (r->f->len > b)
            iov[k++] = (struct iovec){(void *)(r->f->data + b), r->f->len - b};
    }
    if (i == s->nrefs && k < n && s->out.n > pos)
        iov[k++] = (struct iovec){s->out.p + pos, s->out.n - pos};
    return k;
}

/* w bytes went out: advance through own bytes and shared frames in order. */
static void consumed(session *s, size_t w)
{
    while (w) {
        size_t own_end = s->ref_head < s->nrefs ? s->refs[s->ref_head].at : s->out.n;
        if (s->off < own_end) {
            size_t k = own_end - s->off < w ? own_end - s->off : w;
            s->off += k;
            w -= k;
            continue;
        }
        struct out_ref *r = &s->refs[s->ref_head];
        size_t k = r->f->len - r->sent < w ? r->f->len - r->sent : w;
        r->sent += k;
        s->ref_bytes -= k;
        w -= k;
        if (r->sent == r->f->len) {
            pub_frame_unref(r->f);
            s->ref_head++;
        }
    }
    if (s->ref_head == s->nrefs)
        s->ref_head = s->nrefs = 0;
}

/* Length of the own message starting at offset b of out (header + payload). */
static size_t msg_len_at(const session *s, size_t b)
{
    if (b + PROTO_HEADER_SIZE > s->out.n)
        return s->out.n - b + 1;   /* past the end: callers stop */
    const uint8_t *h = s->out.p + b;
    uint32_t len = (uint32_t)h[8] | (uint32_t)h[9] << 8 | (uint32_t)h[10] << 16 | (uint32_t)h[11] << 24;
    return PROTO_HEADER_SIZE + (size_t)len;
}

/* Drop every queued message not begun yet (a partly sent one is finished first), so that
 * what is queued next (an ERROR) reaches a client that has stopped reading. */
void sess_cut_unsent(session *s)
{
    size_t b, keep = s->ref_head;
    if (s->ref_head < s->nrefs && s->refs[s->ref_head].sent > 0) {
        /* a shared frame is partly sent (own bytes before it all went out): finish it */
        keep++;
        b = s->off;
    } else {
        /* the end of the own message holding off (off itself at a boundary) */
        b = s->base;
        while (b < s->off)
            b += msg_len_at(s, b);
        if (b > s->out.n)
            b = s->out.n;
    }
    /* what is dropped is the tail of the stream: give its header sequences back */
    uint32_t dropped = 0;
    for (size_t e = b; e < s->out.n; e += msg_len_at(s, e))
        dropped++;
    for (size_t i = keep; i < s->nrefs; i++) {
        s->ref_bytes -= s->refs[i].f->len - s->refs[i].sent;
        pub_frame_unref(s->refs[i].f);
        dropped++;
    }
    s->hseq -= dropped;
    s->nrefs = keep;
    if (s->ref_head == s->nrefs)
        s->ref_head = s->nrefs = 0;
    s->out.n = b;
}

void sess_flush(session *s, uint64_t now_ns)
{
    while (session_buffered(s)) {
        struct iovec iov[48];
        struct msghdr mh = {.msg_iov = iov, .msg_iovlen = (size_t)gather(s, iov, 48)};
        ssize_t w = sendmsg(s->fd, &mh, MSG_NOSIGNAL | MSG_DONTWAIT);
        if (w > 0) {
            consumed(s, (size_t)w);
            *s->env->bytes_out += (uint64_t)w;
            s->last_out_ns = now_ns;
            continue;
        }
        if (w < 0 && errno == EINTR)
            continue;
        if (w < 0 && (errno == EAGAIN || errno == EWOULDBLOCK))
            break;
        die(s);   /* EPIPE, ECONNRESET, ... */
        return;
    }
    if (!session_buffered(s)) {
        s->out.n = s->off = s->base = 0;
        /* give back a buffer that a snapshot or burst grew */
        if (s->out.cap > 2 * (size_t)out_limit(s) + msg_limit(s)) {
            proto_buf_free(&s->out);
        }
        if (s->st == SESSION_CLOSING) {
            shutdown(s->fd, SHUT_WR);
            die(s);
        }
    } else if (s->off > (1u << 20) && s->off * 2 > s->out.n) {
        /* compact from the last message boundary at or before off (kept for cut_unsent) */
        size_t b = s->base;
        for (;;) {
            size_t e = b + msg_len_at(s, b);
            if (e > s->off)
                break;
            b = e;
        }
        memmove(s->out.p, s->out.p + b, s->out.n - b);
        for (size_t i = s->ref_head; i < s->nrefs; i++)
            s->refs[i].at -= b;
        s->out.n -= b;
        s->off -= b;
        s->base = 0;
    }
}

/* Queue shared frame f after what is queued, with header seq hseq. 0, or -1 on OOM. */
int sess_queue_shared(session *s, pub_frame *f, uint32_t hseq)
{
    if (s->nrefs == s->refcap) {
        size_t cap = s->refcap ? 2 * s->refcap : 8;
        struct out_ref *nr = realloc(s->refs, cap * sizeof *nr);
        if (!nr)
            return -1;
        s->refs = nr;
        s->refcap = cap;
    }
    struct out_ref *r = &s->refs[s->nrefs++];
    r->at = s->out.n;
    r->f = pub_frame_ref(f);
    r->sent = 0;
    memcpy(r->hdr, f->data, PROTO_HEADER_SIZE);
    proto_set_seq(r->hdr, hseq);
    s->ref_bytes += f->len;
    return 0;
}

/* Encode a small message into the output buffer with the next header sequence. */
int sess_put_msg(session *s, proto_msg *m)
{
    m->h.version = PROTO_VERSION;
    m->h.seq = s->hseq;
    int rc = proto_encode(&s->out, m, s->coding);
    if (rc < 0)
        return rc;
    s->hseq++;
    return 0;
}

void session_send_error(session *s, int code, const char *text)
{
    if (s->st == SESSION_CLOSING || s->st == SESSION_DEAD)
        return;
    proto_msg m;
    memset(&m, 0, sizeof m);
    m.h.type = PROTO_ERROR;
    m.u.error.code = (uint16_t)(code < 0 ? -code : code);
    snprintf(m.u.error.text, sizeof m.u.error.text, "%s", text ? text : proto_strerror(code));
    (*s->env->errors)++;
    if (sess_put_msg(s, &m) < 0) {
        die(s);
        return;
    }
    s->st = SESSION_CLOSING;
}

void session_send_bye(session *s, const char *why)
{
    if (s->st == SESSION_CLOSING || s->st == SESSION_DEAD)
        return;
    proto_msg m;
    memset(&m, 0, sizeof m);
    m.h.type = PROTO_BYE;
    m.u.error.code = 1;   /* docs/protocol.md: BYE(1) on shutdown */
    snprintf(m.u.error.text, sizeof m.u.error.text, "%s", why ? why : "");
    if (sess_put_msg(s, &m) < 0) {
        die(s);
        return;
    }
    s->st = SESSION_CLOSING;
}

void session_send_stats(session *s)
{
    if (s->st != SESSION_LIVE || !has_room(s))
        return;   /* periodic STATS skip a client with no room (requests wait for room) */
    proto_msg m;
    memset(&m, 0, sizeof m);
    m.h.type = PROTO_STATS;
    if (s->env->fill_stats)
        s->env->fill_stats(s->env->ud, &m.u.stats);
    if (sess_put_msg(s, &m) < 0)
        session_send_error(s, PROTO_E_NOMEM, "cannot encode STATS");
}
