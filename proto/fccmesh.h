/* libfccmesh: the C client of the fccmesh protocol (docs/protocol.md). The public header:
 * self-contained, every name prefixed fccmesh_ / FCCMESH_, usable from C and C++.
 * `#include <fccmesh.h>` with `pkg-config --cflags --libs fccmesh`.
 *
 * Connects to a daemon (tcp://HOST:PORT or unix:PATH) or reads from an MQTT broker
 * (mqtt://HOST:PORT/PREFIX, mqtts://...?ca=FILE&user=U&password_file=F; docs/broker.md),
 * shakes hands (token, codings), keeps the mesh from the snapshot and the deltas, calls back
 * per block update, detects sequence gaps and resyncs (RESYNC -> SNAPSHOT) by itself, answers
 * PINGs. One client object per connection; not thread-safe; no threads of its own: the
 * caller drives it with fccmesh_poll (or polls fccmesh_fd itself and then calls
 * fccmesh_poll(c, 0)).
 *
 *   fccmesh_client *c;
 *   fccmesh_options o = {0};
 *   o.token = "T";
 *   o.codings = FCCMESH_CODINGS_ALL;
 *   if (fccmesh_connect("tcp://127.0.0.1:7878", &o, &c)) ...;      // returns -FCCMESH_E_...
 *   fccmesh_wait_idle(c, 500, 60000);                              // the mesh, settled
 *   fccmesh_mesh m;
 *   fccmesh_get_mesh(c, 1, &m);                                    // welded, world coordinates
 *   ... m.vertices, m.nv, m.triangles, m.nt ...
 *   fccmesh_mesh_free(&m);
 *   fccmesh_close(c);
 *
 * Return values: >= 0 success, else a negative FCCMESH_E_* code (fccmesh_strerror gives the
 * text; the numbers are the protocol's error codes, docs/protocol.md section 7).
 */
#ifndef FCCMESH_H
#define FCCMESH_H
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define FCCMESH_VERSION_STRING "0.1.0"

typedef struct fccmesh_client fccmesh_client;

/* Error codes: the protocol's (section 7); functions return them negated. */
enum fccmesh_error {
    FCCMESH_E_MAGIC = 1, FCCMESH_E_VERSION = 2, FCCMESH_E_TYPE = 3, FCCMESH_E_FLAGS = 4,
    FCCMESH_E_TOOBIG = 5, FCCMESH_E_TRUNCATED = 6, FCCMESH_E_LENGTH = 7, FCCMESH_E_LIMIT = 8,
    FCCMESH_E_INDEX = 9, FCCMESH_E_CANON = 10, FCCMESH_E_CODEC = 11, FCCMESH_E_VALUE = 12,
    FCCMESH_E_NOMEM = 13, FCCMESH_E_STATE = 14, FCCMESH_E_AUTH = 15, FCCMESH_E_SEQ = 16,
    FCCMESH_E_FULL = 17, FCCMESH_E_IO = 18, FCCMESH_E_TIMEOUT = 19, FCCMESH_E_ADDR = 20
};
const char *fccmesh_strerror(int err);      /* accepts err or -err */

/* Block codings a client offers (options.codings is a mask of 1 << coding). */
enum fccmesh_coding { FCCMESH_CODING_RAW = 0, FCCMESH_CODING_MESHOPT = 1, FCCMESH_CODING_ZSTD = 2, FCCMESH_CODING_DELTA = 3, FCCMESH_CODING_DIFF = 4 };
#define FCCMESH_CODINGS_ALL 31u

typedef enum fccmesh_state {
    FCCMESH_WAIT_SNAPSHOT = 0,  /* WELCOME received (or RESYNC sent): waiting for SNAPSHOT BEGIN */
    FCCMESH_IN_SNAPSHOT = 1,    /* between SNAPSHOT BEGIN and END */
    FCCMESH_LIVE = 2,           /* snapshot complete, applying deltas */
    FCCMESH_CLOSED = 3          /* BYE, ERROR or end of stream */
} fccmesh_state;

/* Block ids: docs/protocol.md 5.1 (block coordinates packed in 3 x 21 bits). */
typedef uint64_t fccmesh_block_id;

/* A vertex key: the position in lattice coordinates times FCCMESH_KEY_DEN, exact, so equal
 * keys are the same vertex across blocks. */
#define FCCMESH_KEY_DEN 840
typedef struct fccmesh_key { int32_t x, y, z; } fccmesh_key;

/* One block's mesh, a view into the client's store: valid until the next call that reads from
 * the connection (fccmesh_poll, fccmesh_wait_*) or fccmesh_close. Canonical: vertices sorted by
 * key, triangles counter-clockwise seen from outside, smallest index first, sorted. */
typedef struct fccmesh_block {
    fccmesh_block_id id;
    uint64_t revision;
    uint32_t nv, nt;
    const fccmesh_key *keys;            /* nv vertex keys */
    const uint32_t (*triangles)[3];     /* nt triangles: indices into keys */
} fccmesh_block;

/* One STATS entry (docs/protocol.md section 4); key valid as a block view is. */
typedef struct fccmesh_stat {
    const char *key;
    int is_f64;                         /* 1: f64 holds the value; 0: u64 does */
    uint64_t u64;
    double f64;
} fccmesh_stat;

typedef struct fccmesh_callbacks {
    void *user;
    /* A block of the store changed: b is its mesh now, or NULL when the block was removed. */
    void (*on_block)(void *user, fccmesh_block_id id, uint64_t revision, const fccmesh_block *b);
    /* SNAPSHOT BEGIN (begin = 1: the store was just cleared) and END (begin = 0). */
    void (*on_snapshot)(void *user, int begin, uint64_t epoch, uint64_t seq);
    /* A DELTA was applied (after its on_block calls). records: the block records it carried
     * (one per block, removals included), not how many of them changed the store (records not
     * newer than the held revision change nothing and get no on_block). */
    void (*on_delta)(void *user, uint64_t epoch, uint64_t seq, size_t records);
    /* A gap was detected; a RESYNC was sent. */
    void (*on_resync)(void *user, uint64_t held_epoch, uint64_t held_seq);
    void (*on_stats)(void *user, const fccmesh_stat *entries, size_t n);
    void (*on_pong)(void *user, uint64_t nonce, uint64_t rtt_ns);
} fccmesh_callbacks;

typedef struct fccmesh_options {
    const char *token;          /* shared secret, NULL or "" for none */
    uint32_t codings;           /* mask of 1 << fccmesh_coding offered; raw is always offered, so
                                 * 0 means raw only, as on the wire; FCCMESH_CODINGS_ALL: all */
    const char *name;           /* client name sent in HELLO; NULL: "libfccmesh/VERSION" */
    int timeout_ms;             /* handshake timeout; 0: 5000 */
    fccmesh_callbacks cb;
    /* Optional: where a failed fccmesh_connect / fccmesh_attach writes its cause in words
     * ("no such socket /run/x.sock", "connection refused by 127.0.0.1:7878", "unknown scheme:
     * expected tcp://HOST:PORT or unix:PATH", or the server's ERROR text). NULL: not wanted. */
    char *why;
    size_t why_len;
} fccmesh_options;

/* What the server said in WELCOME. World position of lattice point p: t + s * R * p. */
typedef struct fccmesh_info {
    int version;                /* protocol version of the session */
    int lattice;                /* 0 fcc, 1 cubic */
    int coding;                 /* fccmesh_coding the server sends */
    int block_log2;             /* block edge 1 << block_log2 lattice positions */
    uint64_t epoch, seq;        /* the producer's life and its delta sequence at WELCOME */
    double s, R[9], t[3];       /* spacing, rotation (row-major), translation */
    char method[65];            /* extractor: "delaunay", "rd", ... */
    char units[17];             /* world unit, "m" */
    char name[65];              /* server name */
} fccmesh_info;

typedef struct fccmesh_counters {
    uint64_t messages_in, bytes_in, bytes_out;
    uint64_t mesh_messages;     /* SNAPSHOT parts and DELTAs received */
    uint64_t snapshots;         /* completed */
    uint64_t deltas;            /* applied */
    uint64_t blocks_changed;    /* on_block calls */
    uint64_t resyncs;           /* gaps detected */
    uint64_t stats;             /* STATS messages received */
    uint64_t malformed;         /* broker: payloads skipped (bad topic or record) */
} fccmesh_counters;

/* A region to subscribe to: frame 0 everything (lo, hi ignored), 1 lattice coordinates,
 * 2 world coordinates; lo <= hi per axis. */
typedef struct fccmesh_region { int frame; double lo[3], hi[3]; } fccmesh_region;

/* A welded, indexed mesh (fccmesh_get_mesh): vertices 3 floats each, triangles 3 indices. */
typedef struct fccmesh_mesh {
    float *vertices;
    uint32_t *triangles;
    size_t nv, nt;
} fccmesh_mesh;

/* Connect and handshake (HELLO -> WELCOME). A broker address (mqtt://, mqtts://) subscribes
 * and returns once the space's meta (the WELCOME fields) has arrived; the retained blocks
 * then arrive as a snapshot (LIVE at its end), then live updates. Over a broker ping,
 * subscribe, request_stats and send_pose are -FCCMESH_E_STATE, resync re-reads the retained
 * blocks, and the client reconnects by itself (state WAIT_SNAPSHOT meanwhile). An ERROR from
 * the server is returned as its code (e.g. -FCCMESH_E_AUTH for a bad token; options.why has
 * its text). */
int fccmesh_connect(const char *addr, const fccmesh_options *opt, fccmesh_client **out);
/* The same on a connected stream socket (takes ownership of fd, also on failure). */
int fccmesh_attach(int fd, const fccmesh_options *opt, fccmesh_client **out);
/* BYE (best effort), close, free. NULL is fine. */
void fccmesh_close(fccmesh_client *c);

/* Read what arrives within timeout_ms (0: only what is there, -1: wait) and process it.
 * Returns the number of mesh messages processed (SNAPSHOT parts and DELTAs; STATS, PING and
 * PONG are handled but not counted, so a caller polling for idleness sees only mesh
 * progress), or a negative error: -FCCMESH_E_IO once the server closed (after BYE: the state
 * is CLOSED), -FCCMESH_E_TRUNCATED if it closed inside a message, a decode error for a
 * malformed message, the code of a server ERROR. */
int fccmesh_poll(fccmesh_client *c, int timeout_ms);
/* Poll until the state is LIVE (a complete snapshot) or timeout_ms passed (-FCCMESH_E_TIMEOUT). */
int fccmesh_wait_live(fccmesh_client *c, int timeout_ms);
/* Poll until LIVE and no mesh message arrived for quiet_ms, or timeout_ms passed
 * (-FCCMESH_E_TIMEOUT). 0 when idle. */
int fccmesh_wait_idle(fccmesh_client *c, int quiet_ms, int timeout_ms);

int fccmesh_ping(fccmesh_client *c, uint64_t nonce);
int fccmesh_subscribe(fccmesh_client *c, const fccmesh_region *region);  /* answered by a snapshot */
int fccmesh_request_stats(fccmesh_client *c);
/* POSE (protocol version 2): the camera-to-world pose of the daemon's source `source` (its
 * name=) at the sensor timestamp t_ns: world = R(q)*cam + p, q = x, y, z, w. -FCCMESH_E_VERSION
 * if the server speaks only version 1, -FCCMESH_E_VALUE for NaN, a non-unit q or a bad name. */
int fccmesh_send_pose(fccmesh_client *c, const char *source, uint64_t t_ns, const double p[3], const double q[4]);
int fccmesh_resync(fccmesh_client *c);                                    /* ask for a snapshot */

int fccmesh_fd(const fccmesh_client *c);
fccmesh_state fccmesh_get_state(const fccmesh_client *c);
void fccmesh_get_info(const fccmesh_client *c, fccmesh_info *out);
void fccmesh_get_counters(const fccmesh_client *c, fccmesh_counters *out);
/* Epoch and delta sequence the store is at (valid in LIVE). */
void fccmesh_position(const fccmesh_client *c, uint64_t *epoch, uint64_t *seq);
/* Text of the last ERROR or BYE from the server ("" if none). */
const char *fccmesh_error_text(const fccmesh_client *c);

/* The mesh held: blocks with triangles, triangles (each in exactly one block), and the
 * welded vertex count (vertices shared by blocks counted once; walks the whole mesh). */
size_t fccmesh_block_count(const fccmesh_client *c);
uint64_t fccmesh_triangle_count(const fccmesh_client *c);
size_t fccmesh_vertex_count(const fccmesh_client *c);
/* The i-th block with triangles in ascending id order, i < fccmesh_block_count. 0 or
 * -FCCMESH_E_VALUE. */
int fccmesh_get_block(const fccmesh_client *c, size_t i, fccmesh_block *out);
/* The union of all blocks welded into one canonical indexed mesh (vertices sorted by key,
 * triangles smallest index first and sorted: the mesh fccmesh-cat writes): world = 1 gives world coordinates (t + s*R*p, in binary64
 * rounded to float as docs/protocol.md section 10 says), 0 lattice coordinates. Free with
 * fccmesh_mesh_free. 0 or -FCCMESH_E_NOMEM. */
int fccmesh_get_mesh(const fccmesh_client *c, int world, fccmesh_mesh *out);
void fccmesh_mesh_free(fccmesh_mesh *m);
/* Which surface (docs/depth-fusion.md, "Measured and fill"): what the views measured (open
 * where nothing was seen), or the closed mesh (measured + the fill that closes it). */
#define FCCMESH_SURFACE_MEASURED 0
#define FCCMESH_SURFACE_CLOSED 1
/* Measured components of fewer triangles are held back (counted as fill) by default. */
#define FCCMESH_MIN_COMPONENT_DEFAULT 32
/* fccmesh_get_mesh for one surface, with each triangle's kind: the measured surface has each
 * vertex one fan (smaller fans become fill) and no measured component of fewer than
 * min_component triangles (0: keep all). measured (may be NULL) receives nt flags, 1 measured
 * and 0 fill (all 1 for FCCMESH_SURFACE_MEASURED; NULL for an empty mesh), freed with
 * fccmesh_free. 0, -FCCMESH_E_VALUE for another surface, or -FCCMESH_E_NOMEM. */
int fccmesh_get_surface(const fccmesh_client *c, int world, int surface, uint32_t min_component, fccmesh_mesh *out,
                        uint8_t **measured);
/* Triangles in fill records now (fccmesh_triangle_count less this are measured). */
uint64_t fccmesh_fill_triangle_count(const fccmesh_client *c);
void fccmesh_free(void *p);
/* The entries of the last STATS received (fccmesh_counters.stats counts them): up to cap
 * copied into out, the number held returned. Keys valid as a block view is. */
size_t fccmesh_get_stats(const fccmesh_client *c, fccmesh_stat *out, size_t cap);

#ifdef __cplusplus
}
#endif
#endif
