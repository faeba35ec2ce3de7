/* Inside a session (see session.h): the state shared by its three parts.
 *   session.c        lifecycle, input (HELLO handshake, requests), timers
 *   session_queue.c  the send queue: own bytes and shared frames, sendmsg, cut-off
 *   session_sync.c   region, snapshot parts, pending-block catch-up, live deltas
 * Everything a session sends comes from the feed (feed.h), read only.
 */
#ifndef FCCMESH_DAEMON_SESSION_INT_H
#define FCCMESH_DAEMON_SESSION_INT_H
#include "daemon/session.h"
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
    int coding_counted;        /* counted in env->coding_users[coding] */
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
    int peer_eof;                 /* the peer shut its write side: nothing more to read (CLOSING) */
    char peer[64];
};

static inline uint32_t out_limit(const session *s) { return s->env->cfg->client_buffer; }
static inline uint32_t msg_limit(const session *s)
{
    uint32_t m = s->env->cfg->max_message;
    return m < PROTO_MAX_MESSAGE ? m : PROTO_MAX_MESSAGE;
}

/* Room for more: every byte queued (replies too) counts against --client-buffer. */
static inline int has_room(const session *s) { return session_buffered(s) < out_limit(s); }
static inline void die(session *s) { s->st = SESSION_DEAD; }

/* session_queue.c */
void sess_flush(session *s, uint64_t now_ns);                    /* write what the socket takes */
int sess_queue_shared(session *s, pub_frame *f, uint32_t hseq);  /* 0, or -1 on OOM */
int sess_put_msg(session *s, proto_msg *m);                      /* a small message, next header seq */
void sess_cut_unsent(session *s);                                /* drop every message not begun */

/* session_sync.c */
void sess_start_snapshot(session *s);
void sess_set_region(session *s, const proto_subscribe *sub);
void sess_progress(session *s, uint64_t now_ns);                 /* write, then refill */

#endif
