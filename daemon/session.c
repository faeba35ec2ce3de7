/* One client connection (see session.h). */
#include "daemon/session.h"
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/uio.h>
#include <unistd.h>
#include "grid/block_set.h"

struct session {
    int fd;
    const session_env *env;
    session_state st;
    proto_decoder *dec;
    proto_buf out;
    size_t off;               /* bytes of out already sent */
    /* shared DELTA frames queued without copying, in order: refs[i] goes out after the bytes
     * of out before refs[i].at; refs[ref_head..nrefs) are unsent */
    struct out_ref {
        size_t at;            /* offset in out */
        pub_frame *f;
        size_t sent;          /* bytes of it sent */
        uint8_t hdr[PROTO_HEADER_SIZE];   /* this session's header (its seq) */
    } *refs;
    size_t ref_head, nrefs, refcap;
    size_t ref_bytes;         /* unsent bytes in refs */
    uint32_t hseq;            /* next header sequence we send */
    proto_coding coding;
    int version;              /* negotiated protocol version (1 or 2) */
    /* region of interest, lattice coordinates; region_on == 0: everything */
    int region_on;
    double lo[3], hi[3];
    /* synchronisation */
    int snap_active;          /* a snapshot is being streamed */
    int snap_begun;           /* its first part went out */
    block_id snap_cursor;     /* next id to send (valid when snap_begun) */
    uint64_t snap_seq;        /* S0: store seq when it began */
    uint32_t snap_part;
    int synced;               /* a whole snapshot was received */
    uint64_t seq;             /* the delta seq the client's state is labelled with */
    block_set pending;
    block_id *scratch;        /* ids being flushed */
    size_t scratch_cap;
    size_t base;              /* an own-message boundary in out, <= off */
    /* received bytes not decoded yet: kept while the output is over its bound */
    uint8_t in[16384];
    size_t in_off, in_n;
    uint64_t born_ns;         /* connected */
    uint64_t last_in_ns;      /* last complete message received */
    uint64_t last_out_ns;     /* last byte sent */
    uint64_t blocked_since_ns;/* input waiting, output over its bound (0: not blocked) */
    uint64_t closing_since_ns;
    char peer[64];
};

static uint32_t out_limit(const session *s) { return s->env->cfg->client_buffer; }
static uint32_t msg_limit(const session *s)
{
    uint32_t m = s->env->cfg->max_message;
    return m < PROTO_MAX_MESSAGE ? m : PROTO_MAX_MESSAGE;
}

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

/* ---- output ---- */

/* Room for more: every byte queued (replies too) counts against --client-buffer. */
static int has_room(const session *s) { return session_buffered(s) < out_limit(s); }

static void die(session *s) { s->st = SESSION_DEAD; }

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
static void cut_unsent(session *s)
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

static void flush_socket(session *s, uint64_t now_ns)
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
static int queue_shared(session *s, pub_frame *f, uint32_t hseq)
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
static int put_msg(session *s, proto_msg *m)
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
    if (put_msg(s, &m) < 0) {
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
    if (put_msg(s, &m) < 0) {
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
    if (put_msg(s, &m) < 0)
        session_send_error(s, PROTO_E_NOMEM, "cannot encode STATS");
}

/* ---- regions ---- */

static int block_wanted(const session *s, block_id id)
{
    if (!s->region_on)
        return 1;
    int b[3];
    block_id_unpack(id, b);
    for (int i = 0; i < 3; i++) {
        /* cells anchored in the block reach at most one unit past it */
        double lo = (double)b[i] * GRID_B - 1, hi = (double)(b[i] + 1) * GRID_B + 1;
        if (hi < s->lo[i] || lo > s->hi[i])
            return 0;
    }
    return 1;
}

static void set_region(session *s, const proto_subscribe *sub)
{
    if (sub->frame == PROTO_REGION_ALL) {
        s->region_on = 0;
        return;
    }
    s->region_on = 1;
    if (sub->frame == PROTO_REGION_LATTICE) {
        memcpy(s->lo, sub->lo, sizeof s->lo);
        memcpy(s->hi, sub->hi, sizeof s->hi);
        return;
    }
    /* world box: the lattice bounding box of its 8 corners */
    for (int i = 0; i < 3; i++) {
        s->lo[i] = 1e300;
        s->hi[i] = -1e300;
    }
    for (int c = 0; c < 8; c++) {
        double w[3] = {c & 1 ? sub->hi[0] : sub->lo[0], c & 2 ? sub->hi[1] : sub->lo[1], c & 4 ? sub->hi[2] : sub->lo[2]};
        double p[3];
        xf_to_lattice(&s->env->xf, w, p);
        for (int i = 0; i < 3; i++) {
            if (p[i] < s->lo[i])
                s->lo[i] = p[i];
            if (p[i] > s->hi[i])
                s->hi[i] = p[i];
        }
    }
}

/* ---- synchronisation ---- */

static void start_snapshot(session *s)
{
    s->snap_active = 1;
    s->snap_begun = 0;
    s->snap_part = 0;
    s->synced = 0;
    block_set_clear(&s->pending);
}

static int add_pending(session *s, block_id id)
{
    if (!block_wanted(s, id))
        return 0;
    if (block_set_add(&s->pending, id) < 0) {
        /* no memory for the set: fall back to a resync, which needs none */
        start_snapshot(s);
        return -1;
    }
    return 0;
}

/* First store index whose id >= cursor. */
static size_t store_lower_bound(const mesh_store *st, block_id cursor)
{
    size_t lo = 0, hi = mesh_store_count(st);
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        block_id id;
        mesh_store_at(st, mid, &id, NULL);
        if (id < cursor)
            lo = mid + 1;
        else
            hi = mid;
    }
    return lo;
}

/* Build the next snapshot part into the output buffer. 0 ok, < 0 proto error. */
static int snapshot_part(session *s)
{
    feed *fd = s->env->feed;
    const mesh_store *st = feed_store(fd);
    if (!s->snap_begun) {
        s->snap_seq = feed_seq(fd);
        s->snap_cursor = 0;
    }
    size_t n = mesh_store_count(st);
    size_t i = s->snap_begun ? store_lower_bound(st, s->snap_cursor) : 0;
    uint32_t budget = msg_limit(s) - 64;
    uint32_t soft = out_limit(s) / 2 < budget ? out_limit(s) / 2 : budget;
    /* pass 1: choose the blocks of this part (encoding them into the cache) */
    size_t first = i, bytes = 0, count = 0, end = i;
    for (; end < n; end++) {
        block_id id;
        mesh_store_at(st, end, &id, NULL);
        if (!block_wanted(s, id))
            continue;
        size_t rl;
        int err;
        if (!feed_record(fd, id, s->coding, &rl, &err))
            return err;
        if (count && (bytes + rl > budget || count >= PROTO_MAX_BLOCKS || bytes + rl > soft))
            break;
        bytes += rl;
        count++;
    }
    int last = end == n;
    uint16_t flags = (s->snap_part == 0 ? PROTO_FLAG_BEGIN : 0) | (last ? PROTO_FLAG_END : 0);
    proto_mark mk;
    size_t start = s->out.n;
    int rc = proto_begin_snapshot(&s->out, &mk, s->hseq, flags, feed_epoch(fd), s->snap_seq, s->snap_part);
    for (size_t j = first; rc >= 0 && j < end; j++) {
        block_id id;
        mesh_store_at(st, j, &id, NULL);
        if (!block_wanted(s, id))
            continue;
        size_t rl;
        int err;
        const uint8_t *rec = feed_record(fd, id, s->coding, &rl, &err);
        rc = rec ? proto_append_record(&s->out, &mk, rec, rl) : err;
    }
    if (rc >= 0)
        rc = proto_finish(&s->out, &mk);
    if (rc < 0) {
        s->out.n = start;
        return rc;
    }
    s->hseq++;
    s->snap_begun = 1;
    s->snap_part++;
    if (last) {
        s->snap_active = 0;
        s->synced = 1;
        s->seq = s->snap_seq;
    } else {
        block_id id;
        mesh_store_at(st, end, &id, NULL);
        s->snap_cursor = id;
    }
    return 0;
}

/* Send the pending blocks' current state in one DELTA; resync if they do not fit. */
static int pending_flush(session *s)
{
    feed *fd = s->env->feed;
    uint64_t cur = feed_seq(fd);
    if (cur <= s->seq) {
        /* nothing newer than what the client holds: pending ids are stale marks */
        block_set_clear(&s->pending);
        return 0;
    }
    size_t n = s->pending.n;
    if (n > PROTO_MAX_BLOCKS) {
        start_snapshot(s);
        return 0;
    }
    if (n > s->scratch_cap) {
        block_id *ns = realloc(s->scratch, n * sizeof *ns);
        if (!ns)
            return -PROTO_E_NOMEM;
        s->scratch = ns;
        s->scratch_cap = n;
    }
    n = block_set_take_sorted(&s->pending, s->scratch, n);
    proto_mark mk;
    size_t start = s->out.n;
    int rc = proto_begin_delta(&s->out, &mk, s->hseq, feed_epoch(fd), s->seq, cur);
    size_t bytes = 0;
    for (size_t i = 0; rc >= 0 && i < n; i++) {
        size_t rl;
        int err;
        const uint8_t *rec = feed_record(fd, s->scratch[i], s->coding, &rl, &err);
        if (!rec) {
            rc = err;
            break;
        }
        bytes += rl;
        if (bytes > msg_limit(s) - 64) {
            rc = -PROTO_E_TOOBIG;
            break;
        }
        rc = proto_append_record(&s->out, &mk, rec, rl);
    }
    if (rc >= 0)
        rc = proto_finish(&s->out, &mk);
    if (rc == -PROTO_E_TOOBIG || rc == -PROTO_E_LIMIT) {
        s->out.n = start;
        start_snapshot(s);
        return 0;
    }
    if (rc < 0) {
        s->out.n = start;
        return rc;
    }
    s->hseq++;
    s->seq = cur;
    return 0;
}

/* Write, then refill from the snapshot cursor / pending set while the buffer is low. */
static void progress(session *s, uint64_t now_ns)
{
    flush_socket(s, now_ns);
    while (s->st == SESSION_LIVE && session_buffered(s) < out_limit(s) / 2) {
        int rc;
        if (s->snap_active)
            rc = snapshot_part(s);
        else if (s->synced && (s->pending.n || s->seq < feed_seq(s->env->feed)))
            rc = pending_flush(s);
        else
            break;
        if (rc < 0) {
            session_send_error(s, rc, "server failed to encode the mesh");
            break;
        }
        flush_socket(s, now_ns);
    }
    if (s->st == SESSION_CLOSING)
        flush_socket(s, now_ns);
}

void session_on_delta(session *s, const pub_delta *pd)
{
    if (s->st != SESSION_LIVE)
        return;
    if (s->snap_active) {
        if (s->snap_begun)
            for (size_t i = 0; i < pd->n; i++)
                if (pd->ids[i] < s->snap_cursor && add_pending(s, pd->ids[i]) < 0)
                    break;
        return;   /* blocks at or past the cursor go out in their current state anyway */
    }
    if (!s->region_on && s->pending.n == 0 && s->synced && s->seq == pd->base_seq) {
        pub_frame *f = feed_delta_frame(pd, s->coding);
        if (f && f->len >= PROTO_HEADER_SIZE && session_buffered(s) + f->len <= out_limit(s) &&
            queue_shared(s, f, s->hseq) == 0) {
            s->hseq++;
            s->seq = pd->seq;
            return;
        }
    }
    for (size_t i = 0; i < pd->n; i++)
        if (add_pending(s, pd->ids[i]) < 0)
            break;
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
            session_send_error(s, PROTO_E_AUTH, "bad token");
            return;
        }
    }
    if (h->codings & (1u << PROTO_CODING_MESHOPT))
        s->coding = PROTO_CODING_MESHOPT;
    else if (h->codings & (1u << PROTO_CODING_ZSTD))
        s->coding = PROTO_CODING_ZSTD;
    else
        s->coding = PROTO_CODING_RAW;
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
    if (put_msg(s, &m) < 0) {
        session_send_error(s, PROTO_E_NOMEM, "cannot encode WELCOME");
        return;
    }
    s->st = SESSION_LIVE;
    start_snapshot(s);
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
        set_region(s, &m->u.subscribe);
        start_snapshot(s);
        break;
    case PROTO_RESYNC:
        start_snapshot(s);
        break;
    case PROTO_STATS:
        session_send_stats(s);
        break;
    case PROTO_PING: {
        proto_msg r;
        memset(&r, 0, sizeof r);
        r.h.type = PROTO_PONG;
        r.u.ping = m->u.ping;
        if (put_msg(s, &r) < 0)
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
    if (s->st == SESSION_CLOSING)
        return 1;   /* input is discarded so the socket does not stay readable */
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
        for (int i = 0; i < 4; i++) {
            ssize_t r = recv(s->fd, buf, sizeof buf, MSG_DONTWAIT);
            if (r <= 0)
                break;
        }
    }
    if (s->st != SESSION_DEAD)
        progress(s, now_ns);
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
            progress(s, now_ns);
    }
}

void session_on_writable(session *s, uint64_t now_ns)
{
    if (s->st == SESSION_DEAD)
        return;
    progress(s, now_ns);
    resume_input(s, now_ns);
}

int session_wants_write(const session *s) { return s->st != SESSION_DEAD && session_buffered(s) > 0; }
uint64_t session_born_ns(const session *s) { return s->born_ns; }
void session_set_peer(session *s, const char *peer) { snprintf(s->peer, sizeof s->peer, "%s", peer); }

/* Cut off with ERROR, dropping what the client was not sent yet so the ERROR reaches it. */
static void cut(session *s, int code, const char *text, uint64_t now_ns)
{
    cut_unsent(s);
    session_send_error(s, code, text);
    flush_socket(s, now_ns);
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
        flush_socket(s, now_ns);
        return 1;
    }
    return 0;
}

void session_progress(session *s, uint64_t now_ns)
{
    if (s->st == SESSION_DEAD)
        return;
    progress(s, now_ns);
    resume_input(s, now_ns);
}
