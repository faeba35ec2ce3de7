/* One client connection: the server side of the protocol's session state machine.
 *
 *   HELLO_WAIT --HELLO ok--> WELCOME sent, snapshot starts --> LIVE --BYE/error--> CLOSING
 *
 * Input: a streaming proto_decoder (header sequence checked); a malformed message, a bad
 * token, an oversized length or a message the state does not allow gets ERROR and the
 * connection closes (after the ERROR is flushed, or at once if it cannot be).
 *
 * Output, memory bounded by the number of blocks, never by the backlog:
 *   - a snapshot is streamed in parts from the published store by an id cursor as the socket
 *     drains (each part holds the blocks' state at the time it is built); a block behind the
 *     cursor that changes meanwhile goes into the pending set. The parts claim the seq S0 of
 *     the store when the snapshot began;
 *   - a delta goes out as the shared pre-encoded DELTA message only when the client is in
 *     step (its seq is the delta's base, nothing pending, room in its output buffer);
 *     otherwise its block ids join the pending set;
 *   - when the output buffer runs low, pending blocks are sent in one DELTA (base = the
 *     client's seq, seq = the store's) holding their current state; if they do not fit one
 *     message the client is resynced by a snapshot instead.
 * The output buffer grows past client_buffer by at most one message. Every byte queued counts
 * against it, replies (PONG, STATS) too: while a session has no room, its input is not read
 * (at most one recv buffer is held undecoded), periodic STATS skip it, and one that stays so
 * with requests waiting (min(idle_timeout, 10 s)) is cut off with ERROR E_LIMIT after its
 * unsent queue is dropped. A connection without a complete HELLO within handshake_timeout
 * gets ERROR E_TIMEOUT; idleness is measured from the last complete message received or the
 * last byte sent.
 */
#ifndef FCCMESH_DAEMON_SESSION_H
#define FCCMESH_DAEMON_SESSION_H
#include <stdatomic.h>
#include <stddef.h>
#include <stdint.h>
#include "daemon/config.h"
#include "daemon/feed.h"
#include "grid/lattice.h"
#include "proto/proto.h"

typedef struct session session;

/* What a session needs to know about its daemon (shared, read-only for sessions). */
typedef struct session_env {
    const daemon_config *cfg;
    feed *feed;              /* the published mesh: read only, never written by sessions */
    lattice_kind lattice;
    lattice_xf xf;
    const char *method;
    uint64_t *bytes_out;     /* daemon-wide byte counter (network thread only) */
    uint64_t *errors;        /* clients cut off for protocol errors */
    /* Failed tokens: auth_throttled says the peer must wait (its HELLO is refused without a
     * check); auth_failed records (and logs) a bad token. Either may be NULL. */
    int (*auth_throttled)(void *ud, const char *peer, uint64_t now_ns);
    void (*auth_failed)(void *ud, const char *peer, uint64_t now_ns);
    /* POSE from a LIVE version-2 session: 0 taken (or dropped as backwards, counted), or
     * -proto_err with a reason in why (E_VALUE: unknown source, or one without poses=stream). */
    int (*on_pose)(void *ud, const proto_pose *p, char *why, size_t whylen);
    /* Fill a STATS message (daemon-wide counters). */
    void (*fill_stats)(void *ud, proto_stats *st);
    /* sessions per coding, counted from WELCOME to session_free (NULL: not counted) */
    atomic_int *coding_users;
    void *ud;
} session_env;

typedef enum { SESSION_HELLO_WAIT = 0, SESSION_LIVE = 1, SESSION_CLOSING = 2, SESSION_DEAD = 3 } session_state;

session *session_new(int fd, const session_env *env, uint64_t now_ns);
void session_free(session *s);           /* closes the fd */
int session_fd(const session *s);
session_state session_get_state(const session *s);

/* Socket events. Afterwards check session_get_state (DEAD: free it) and session_wants_write. */
void session_on_readable(session *s, uint64_t now_ns);
void session_on_writable(session *s, uint64_t now_ns);
/* EPOLLHUP/ERR: read the end of the stream if reading, else the session dies. */
void session_on_hangup(session *s, uint64_t now_ns);
int session_wants_write(const session *s);
int session_wants_read(const session *s);     /* 0 while over its output bound (backpressure) */
uint64_t session_born_ns(const session *s);
/* Who is at the other end ("127.0.0.1", "uid 1000"), for the token throttle and logs. */
void session_set_peer(session *s, const char *peer);

/* A delta was published (the store already holds it); queues, does not write. */
void session_on_delta(session *s, const pub_delta *pd);
/* Write what is queued and refill from the snapshot cursor / pending set. */
void session_progress(session *s, uint64_t now_ns);
/* Queue STATS / BYE (BYE moves to CLOSING). */
void session_send_stats(session *s);
void session_send_bye(session *s, const char *why);
/* Queue ERROR and move to CLOSING. */
void session_send_error(session *s, int code, const char *text);
/* Timers: handshake deadline (cfg->handshake_timeout), a stall over the output bound, and
 * idleness: no complete message in and no byte out for idle_s seconds (0: never). 1 if cut. */
int session_check_idle(session *s, uint64_t now_ns, double idle_s);

/* Introspection for STATS and tests. */
size_t session_pending(const session *s);     /* pending block ids */
size_t session_buffered(const session *s);    /* unsent output bytes */
size_t session_bytes(const session *s);       /* memory held */
int session_in_step(const session *s);        /* live, no snapshot, nothing pending, seq current */

#endif
