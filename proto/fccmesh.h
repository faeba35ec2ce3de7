/* libfccmesh: the C client of the fccmesh protocol (docs/protocol.md).
 *
 * Connects to a daemon (tcp://HOST:PORT or unix:PATH) or reads from an MQTT broker
 * (mqtt://HOST:PORT/PREFIX, mqtts://...?ca=FILE&user=U&password_file=F; docs/broker.md), shakes hands (token, codings), keeps
 * the mesh as a mesh_store (march/delta.h) from the snapshot and the deltas, calls back per
 * block update, detects sequence gaps and resyncs (RESYNC -> SNAPSHOT) by itself, answers
 * PINGs. One client object per connection; not thread-safe; no threads of its own: the
 * caller drives it with fccmesh_poll (or polls fccmesh_fd itself and then calls
 * fccmesh_poll(c, 0)).
 *
 *   fccmesh_client *c;
 *   fccmesh_options o = {.token = "T"};
 *   if (fccmesh_connect("tcp://127.0.0.1:7878", &o, &c)) ...;       // returns -proto_err
 *   while (fccmesh_poll(c, 1000) >= 0) { ... fccmesh_store(c) ... }
 *   fccmesh_close(c);
 *
 * Return values: >= 0 success, else a negative proto_err (proto_strerror gives the text).
 */
#ifndef FCCMESH_PROTO_FCCMESH_H
#define FCCMESH_PROTO_FCCMESH_H
#include <stddef.h>
#include <stdint.h>
#include "march/delta.h"
#include "proto/proto.h"

#define FCCMESH_VERSION_STRING "0.1.0"

typedef struct fccmesh_client fccmesh_client;

typedef enum fccmesh_state {
    FCCMESH_WAIT_SNAPSHOT = 0,  /* WELCOME received (or RESYNC sent): waiting for SNAPSHOT BEGIN */
    FCCMESH_IN_SNAPSHOT = 1,    /* between SNAPSHOT BEGIN and END */
    FCCMESH_LIVE = 2,           /* snapshot complete, applying deltas */
    FCCMESH_CLOSED = 3          /* BYE, ERROR or end of stream */
} fccmesh_state;

typedef struct fccmesh_callbacks {
    void *user;
    /* A block changed in the store: m is its mesh now (global keys), NULL if removed. */
    void (*on_block)(void *user, block_id id, uint64_t revision, const mesh *m);
    /* SNAPSHOT BEGIN (begin = 1: the store was just cleared) and END (begin = 0). */
    void (*on_snapshot)(void *user, int begin, uint64_t epoch, uint64_t seq);
    /* A DELTA was applied (after its on_block calls). */
    void (*on_delta)(void *user, uint64_t epoch, uint64_t seq, size_t nblocks);
    /* A gap was detected; a RESYNC was sent. */
    void (*on_resync)(void *user, uint64_t held_epoch, uint64_t held_seq);
    void (*on_stats)(void *user, const proto_stats *s);
    void (*on_pong)(void *user, uint64_t nonce, uint64_t rtt_ns);
} fccmesh_callbacks;

typedef struct fccmesh_options {
    const char *token;          /* shared secret, NULL or "" for none */
    uint32_t codings;           /* mask of 1 << proto_coding offered; 0: all */
    const char *name;           /* client name sent in HELLO; NULL: "libfccmesh/VERSION" */
    int timeout_ms;             /* handshake timeout; 0: 5000 */
    fccmesh_callbacks cb;
} fccmesh_options;

typedef struct fccmesh_counters {
    uint64_t messages_in, bytes_in, bytes_out;
    uint64_t snapshots;         /* completed */
    uint64_t deltas;            /* applied */
    uint64_t blocks_changed;    /* on_block calls */
    uint64_t resyncs;           /* gaps detected */
    uint64_t malformed;         /* broker (issue 16): payloads skipped (bad topic or record) */
} fccmesh_counters;

/* Connect and handshake (HELLO -> WELCOME). A broker address (mqtt://, mqtts://) subscribes
 * and returns once the space's meta (the WELCOME fields) has arrived; the retained blocks
 * then arrive as a snapshot (LIVE at its end), then live updates. Over a broker ping,
 * subscribe, request_stats and send_pose are -PROTO_E_STATE, resync re-reads the retained
 * blocks, and the client reconnects by itself (state WAIT_SNAPSHOT meanwhile). An ERROR from the server is returned as its code
 * (e.g. -PROTO_E_AUTH for a bad token; fccmesh_error_text has its text if c was created). */
int fccmesh_connect(const char *addr, const fccmesh_options *opt, fccmesh_client **out);
/* The same on a connected stream socket (takes ownership of fd, also on failure). */
int fccmesh_attach(int fd, const fccmesh_options *opt, fccmesh_client **out);
/* BYE (best effort), close, free. NULL is fine. */
void fccmesh_close(fccmesh_client *c);

/* Read what arrives within timeout_ms (0: only what is there, -1: wait) and process it.
 * Returns the number of messages processed, or a negative proto_err: -PROTO_E_IO once the
 * server closed (after BYE: the state is CLOSED), -PROTO_E_TRUNCATED if it closed inside a
 * message, a decode error for a malformed message, the code of a server ERROR. */
int fccmesh_poll(fccmesh_client *c, int timeout_ms);
/* Poll until the state is LIVE (a complete snapshot) or timeout_ms passed (-PROTO_E_TIMEOUT). */
int fccmesh_wait_live(fccmesh_client *c, int timeout_ms);

int fccmesh_ping(fccmesh_client *c, uint64_t nonce);
int fccmesh_subscribe(fccmesh_client *c, const proto_subscribe *region);  /* answered by a snapshot */
int fccmesh_request_stats(fccmesh_client *c);
/* POSE (protocol version 2): the camera-to-world pose of the daemon's source `source` (its
 * name=) at the sensor timestamp t_ns: world = R(q)*cam + p, q = x, y, z, w. -PROTO_E_VERSION
 * if the server speaks only version 1, -PROTO_E_VALUE for NaN, a non-unit q or a bad name. */
int fccmesh_send_pose(fccmesh_client *c, const char *source, uint64_t t_ns, const double p[3], const double q[4]);
int fccmesh_resync(fccmesh_client *c);                                    /* ask for a snapshot */

int fccmesh_fd(const fccmesh_client *c);
fccmesh_state fccmesh_get_state(const fccmesh_client *c);
const proto_welcome *fccmesh_welcome(const fccmesh_client *c);
const mesh_store *fccmesh_store(const fccmesh_client *c);
void fccmesh_get_counters(const fccmesh_client *c, fccmesh_counters *out);
/* Epoch and delta sequence the store is at (valid in LIVE). */
void fccmesh_position(const fccmesh_client *c, uint64_t *epoch, uint64_t *seq);
/* Text of the last ERROR or BYE from the server ("" if none). */
const char *fccmesh_error_text(const fccmesh_client *c);

#endif
