/* The fccmesh wire protocol: one codec for the daemon, the C clients and (by the same rules)
 * the browser viewer. The byte layout is specified in docs/protocol.md; this is its only
 * implementation in C.
 *
 * A message is a 16-byte header (magic "FCCM", version, type, flags, payload length,
 * per-connection sequence) followed by the payload. Everything is little-endian. Block meshes
 * travel as block records: block id, revision, a canonical mesh in block-local integer
 * coordinates, coded raw, with meshoptimizer's codecs, or with zstd. Decoding rebuilds the
 * canonical mesh exactly (same keys, same triangle order); a raw-coded record is canonical, so
 * decode -> encode reproduces its bytes.
 *
 * Every length is checked against the limits below before it is used; bad input yields a
 * negative proto_err, never a crash. Functions return 0 (or a count) on success and a
 * negative proto_err on failure. Not thread-safe per object; distinct objects are independent.
 *
 * Use:
 *   encode:  proto_buf b = {0}; proto_encode(&b, &msg, PROTO_CODING_MESHOPT); send(b.p, b.n)
 *            or, for block messages built from pre-encoded records (the daemon's cache):
 *            proto_begin_delta(&b, &mk, ...); proto_append_block(&b, &mk, ...)...; proto_finish(&b, &mk)
 *   decode:  proto_decoder *d = proto_decoder_new(0);
 *            while ((r = proto_decoder_next(d, &p, &n, &msg)) == 1) { use(&msg); proto_msg_free(&msg); }
 *            r == 0: all bytes used, wait for more; r < 0: protocol error, drop the peer.
 */
#ifndef FCCMESH_PROTO_PROTO_H
#define FCCMESH_PROTO_PROTO_H
#include <stddef.h>
#include <stdint.h>
#include "grid/grid.h"
#include "grid/lattice.h"
#include "mesh/delta.h"
#include "mesh/mesh.h"

#define PROTO_MAGIC "FCCM"               /* bytes 0..3 of every message */
#define PROTO_VERSION 1                  /* the header byte of every version-1 message type */
#define PROTO_VERSION_MIN 1              /* the versions this codec speaks: 1 .. PROTO_VERSION_MAX */
#define PROTO_VERSION_MAX 2              /* version 2 = version 1 + POSE (docs/protocol.md §3) */
/* A message's version byte is the version that defined its type: types 1..11 (version 1) are
 * always sent with byte 1, POSE (version 2) with byte 2. Other pairings are E_VERSION / E_TYPE. */
#define PROTO_HEADER_SIZE 16
#define PROTO_BLOCK_HEADER_SIZE 44       /* fixed part of a block record */

/* Hard limits (docs/protocol.md, "Limits"). */
#define PROTO_MAX_MESSAGE (16u << 20)        /* payload bytes */
#define PROTO_MAX_BLOCKS 16384u              /* block records per message */
#define PROTO_MAX_BLOCK_VERTICES 65536u      /* per block */
#define PROTO_MAX_BLOCK_TRIANGLES 131072u    /* per block */
#define PROTO_MAX_MSG_VERTICES (4u << 20)    /* sum over the blocks of one message */
#define PROTO_MAX_MSG_TRIANGLES (8u << 20)
#define PROTO_MAX_TOKEN 256                  /* bytes of the HELLO token */
#define PROTO_MAX_NAME 64                    /* client/server name, method */
#define PROTO_MAX_UNITS 16
#define PROTO_MAX_TEXT 1024                  /* ERROR/BYE text */
#define PROTO_MAX_STATS 64                   /* STATS entries */
#define PROTO_MAX_STAT_KEY 32

typedef enum proto_type {
    PROTO_HELLO = 1,     /* client -> server: versions, codings, token */
    PROTO_WELCOME = 2,   /* server -> client: chosen version/coding, lattice, transform, method */
    PROTO_SUBSCRIBE = 3, /* client -> server: region of interest (answered by a SNAPSHOT) */
    PROTO_SNAPSHOT = 4,  /* server -> client: all non-empty blocks, in parts BEGIN .. END */
    PROTO_DELTA = 5,     /* server -> client: block replacements base_seq -> seq */
    PROTO_RESYNC = 6,    /* client -> server: "I lost track", answered by a SNAPSHOT */
    PROTO_STATS = 7,     /* server -> client counters; client -> server with 0 entries: request */
    PROTO_PING = 8,
    PROTO_PONG = 9,
    PROTO_ERROR = 10,    /* code + text; the sender closes after it */
    PROTO_BYE = 11,      /* orderly close */
    PROTO_POSE = 12,     /* client -> server (version 2): a sensor pose for a poses=stream source */
    PROTO_TYPE_MAX = 12
} proto_type;
#define PROTO_TYPE_MAX_V1 11
/* The version that defined a message type (1 or 2), 0 if none. */
int proto_type_version(int type);

/* Header flags: only SNAPSHOT defines any in version 1; all other bits must be 0. */
#define PROTO_FLAG_BEGIN 0x0001u   /* first part of a snapshot: the receiver starts afresh */
#define PROTO_FLAG_END 0x0002u     /* last part: the snapshot is complete */

/* Error codes: returned (negated) by every function here and carried by ERROR messages. */
typedef enum proto_err {
    PROTO_OK = 0,
    PROTO_E_MAGIC = 1,      /* first bytes are not "FCCM" */
    PROTO_E_VERSION = 2,    /* version byte not spoken / no common version */
    PROTO_E_TYPE = 3,       /* type not defined by the version */
    PROTO_E_FLAGS = 4,      /* flag bits not defined for the type */
    PROTO_E_TOOBIG = 5,     /* payload length above the limit */
    PROTO_E_TRUNCATED = 6,  /* the stream ended inside a message */
    PROTO_E_LENGTH = 7,     /* lengths inside the payload disagree with it (short / trailing) */
    PROTO_E_LIMIT = 8,      /* a count above its limit (blocks, vertices, triangles, text) */
    PROTO_E_INDEX = 9,      /* triangle index out of range, or a degenerate triangle */
    PROTO_E_CANON = 10,     /* not canonical: order, duplicates, unused vertex, padding */
    PROTO_E_CODEC = 11,     /* unknown/unnegotiated coding, or a body that does not decode */
    PROTO_E_VALUE = 12,     /* a field value out of its domain */
    PROTO_E_NOMEM = 13,
    PROTO_E_STATE = 14,     /* a message the session state does not allow */
    PROTO_E_AUTH = 15,      /* bad token */
    PROTO_E_SEQ = 16,       /* header sequence is not the next one */
    PROTO_E_FULL = 17,      /* server has no room for another client */
    PROTO_E_IO = 18,        /* socket error / peer closed (client library) */
    PROTO_E_TIMEOUT = 19,   /* no answer in time (client library) */
    PROTO_E_ADDR = 20,      /* address not understood / unreachable (client library) */
    PROTO_E_MAX = 20
} proto_err;

const char *proto_strerror(int err);     /* accepts err or -err */
const char *proto_err_name(int err);     /* "E_MAGIC", ... (fixtures, logs) */
const char *proto_type_name(int type);   /* "HELLO", ...; NULL if unknown */

/* Block codings; HELLO offers a mask of (1 << coding), WELCOME picks one. */
typedef enum proto_coding {
    PROTO_CODING_RAW = 0,      /* block-local integers, fixed width, delta-coded indices */
    PROTO_CODING_MESHOPT = 1,  /* meshoptimizer vertex + index codecs */
    PROTO_CODING_ZSTD = 2,     /* the raw body, zstd-compressed */
    PROTO_CODING_DELTA = 3,    /* delta-coded vertices and index steps as varints, zstd-compressed */
    PROTO_CODING_DIFF = 4,     /* edits of a base revision of the block (none: delta's content), zstd-compressed */
    PROTO_CODING_COUNT = 5
} proto_coding;
const char *proto_coding_name(int c);               /* "none", "meshopt", "zstd", "delta", "diff" */
int proto_coding_parse(const char *name, proto_coding *out); /* 0 or -PROTO_E_VALUE */

typedef struct proto_header {
    uint8_t version;
    uint8_t type;
    uint16_t flags;
    uint32_t length;    /* payload bytes after the header */
    uint32_t seq;       /* per connection and direction: 0, 1, 2, ... */
} proto_header;

/* Messages as decoded / to encode. Strings are NUL-terminated, without embedded NULs. */
typedef struct proto_hello {
    uint16_t version_min, version_max;
    uint32_t codings;                   /* mask of 1 << proto_coding; RAW is always allowed */
    char token[PROTO_MAX_TOKEN + 1];
    char name[PROTO_MAX_NAME + 1];
} proto_hello;

typedef struct proto_welcome {
    uint16_t version;
    uint8_t lattice;                    /* lattice_kind */
    uint8_t coding;                     /* proto_coding the server will use */
    uint8_t block_log2;                 /* block edge = 1 << block_log2 positions */
    uint32_t vkey_den;                  /* VKEY_DEN (840) */
    uint64_t epoch, seq;                /* producer life and its current delta sequence */
    lattice_xf xf;                      /* world = t + s * R * lattice */
    char method[PROTO_MAX_NAME + 1];    /* extractor name, e.g. "rd" */
    char units[PROTO_MAX_UNITS + 1];    /* world units, e.g. "m" */
    char name[PROTO_MAX_NAME + 1];      /* server name/version */
} proto_welcome;

typedef enum { PROTO_REGION_ALL = 0, PROTO_REGION_LATTICE = 1, PROTO_REGION_WORLD = 2 } proto_region_frame;
typedef struct proto_subscribe {
    uint8_t frame;                      /* proto_region_frame; ALL: lo = hi = 0 */
    double lo[3], hi[3];                /* axis-aligned box, lo <= hi */
} proto_subscribe;

typedef struct proto_blocks {          /* SNAPSHOT and DELTA */
    mesh_delta d;                       /* epoch, seq and the updates, ids strictly increasing */
    uint64_t base_seq;                  /* DELTA: the state it applies to (seq - 1 normally) */
    uint32_t part;                      /* SNAPSHOT: part number, 0 with BEGIN */
} proto_blocks;

typedef struct proto_resync { uint64_t epoch, seq; } proto_resync;   /* what the client holds */

typedef enum { PROTO_STAT_U64 = 0, PROTO_STAT_F64 = 1 } proto_stat_kind;
typedef struct proto_stat {
    char key[PROTO_MAX_STAT_KEY + 1];   /* [a-z0-9_]+ */
    uint8_t kind;                       /* proto_stat_kind */
    union { uint64_t u; double f; } v;
} proto_stat;
typedef struct proto_stats { uint16_t n; proto_stat e[PROTO_MAX_STATS]; } proto_stats;

typedef struct proto_ping { uint64_t nonce, time_ns; } proto_ping;   /* PING and PONG */
typedef struct proto_error { uint16_t code; char text[PROTO_MAX_TEXT + 1]; } proto_error; /* ERROR and BYE */

/* POSE: camera-to-world pose of a named source at a sensor timestamp; world = R(q)*cam + p. */
typedef struct proto_pose {
    uint64_t timestamp_ns;              /* the sensor's clock, as in its frames */
    double p[3];                        /* position (world units) */
    double q[4];                        /* quaternion x, y, z, w; |q| = 1 within 1e-6 */
    char source[PROTO_MAX_NAME + 1];    /* the source's name= */
} proto_pose;
#define PROTO_POSE_QUAT_TOL 1e-6

typedef struct proto_msg {
    proto_header h;                     /* type, flags and seq are used by proto_encode */
    union {
        proto_hello hello;
        proto_welcome welcome;
        proto_subscribe subscribe;
        proto_blocks blocks;
        proto_resync resync;
        proto_stats stats;
        proto_ping ping;
        proto_error error;
        proto_pose pose;
    } u;
} proto_msg;

void proto_msg_free(proto_msg *m);     /* frees block meshes; safe on any decoded message */

/* Growable output buffer. */
typedef struct proto_buf { uint8_t *p; size_t n, cap; } proto_buf;
int proto_buf_reserve(proto_buf *b, size_t extra);
void proto_buf_free(proto_buf *b);

/* Header: write 16 bytes; parse+validate (magic, version, type, flags; not the length limit). */
void proto_header_write(uint8_t out[PROTO_HEADER_SIZE], const proto_header *h);
int proto_header_parse(const uint8_t in[PROTO_HEADER_SIZE], proto_header *h);
/* Patch the sequence of an encoded message (one frame shared by many clients). */
void proto_set_seq(uint8_t *frame, uint32_t seq);

/* Encode any message (header from m->h: type, flags, seq) and append it to b. Block messages
 * code every block with `coding`. Returns 0 or -err (E_LIMIT/E_TOOBIG: split the message). */
int proto_encode(proto_buf *b, const proto_msg *m, proto_coding coding);

/* Block messages assembled record by record. */
typedef struct proto_mark {
    size_t start;          /* offset of the message's header in the buffer */
    size_t count_at;       /* offset of the block count */
    uint32_t nblocks;      /* records appended */
    uint64_t nv, nt;       /* vertices / triangles appended (message limits) */
    block_id last;         /* id of the last record (ids must increase) */
    uint8_t type;          /* PROTO_SNAPSHOT or PROTO_DELTA */
} proto_mark;
int proto_begin_delta(proto_buf *b, proto_mark *mk, uint32_t hseq, uint64_t epoch, uint64_t base_seq, uint64_t seq);
int proto_begin_snapshot(proto_buf *b, proto_mark *mk, uint32_t hseq, uint16_t flags, uint64_t epoch, uint64_t seq, uint32_t part);
/* One block record: m == NULL or m->nt == 0 encodes a removal. Callers append in increasing
 * id order. */
int proto_append_block(proto_buf *b, proto_mark *mk, block_id id, uint64_t revision, const mesh *m, proto_coding coding);
/* A record produced earlier by proto_block_encode (bytes copied verbatim). */
int proto_append_record(proto_buf *b, proto_mark *mk, const uint8_t *rec, size_t len);
int proto_finish(proto_buf *b, proto_mark *mk);   /* patches length and count, checks limits */

/* One block record on its own (the unit a broker carries, the daemon caches). */
int proto_block_encode(proto_buf *b, block_id id, uint64_t revision, const mesh *m, proto_coding coding);
/* Decode one record from p[0..len): fills id, revision, m (canonical, global keys; empty for a
 * removal) and *used (bytes of the record). */
int proto_block_decode(const uint8_t *p, size_t len, block_id *id, uint64_t *revision, mesh *m, size_t *used);
/* A diff record of m over base, the block's mesh at base_revision (< revision; base NULL or
 * empty: none, a self-contained record). Records that need a base only fit a live DELTA to a
 * receiver known to hold it (docs/protocol.md §5.3, diff). */
int proto_block_encode_diff(proto_buf *b, block_id id, uint64_t revision, const mesh *m, uint64_t base_revision,
                            const mesh *base);
/* The base revision a record needs (diff records naming one; else 0). */
int proto_block_base(const uint8_t *p, size_t len, uint64_t *base_revision);
/* proto_block_decode, with the receiver's mesh of the block (base, NULL: none) at
 * base_revision: a diff record naming another revision, or one when base is NULL, is E_STATE. */
int proto_block_decode_on(const uint8_t *p, size_t len, const mesh *base, uint64_t base_revision, block_id *id,
                          uint64_t *revision, mesh *m, size_t *used);

/* Decode one whole frame (header + payload, exactly len bytes; e.g. a WebSocket message).
 * On success *out must be released with proto_msg_free. */
int proto_decode(const uint8_t *frame, size_t len, proto_msg *out);
/* Decode a payload whose header was parsed already. */
int proto_decode_payload(const proto_header *h, const uint8_t *payload, proto_msg *out);

/* Where a DELTA's diff records find their bases (the receiver's blocks, canonical as every
 * decoded mesh is): 0 with *m, *revision the block's mesh and revision when the receiver holds
 * it at `want`; 1 when it will not apply the DELTA (it is not at (epoch, base_seq): a gap), or
 * holds the block at another revision (it must resync: the callback notes that itself). Records
 * answered 1 are left undecoded, as empty updates of revision 0, which a store ignores; the
 * receiver must then not apply the DELTA. */
typedef int (*proto_base_fn)(void *user, uint64_t epoch, uint64_t base_seq, block_id id, uint64_t want,
                             const mesh **m, uint64_t *revision);
typedef struct proto_base_src { proto_base_fn fn; void *user; } proto_base_src;
/* proto_decode_payload with a base source (NULL: none; a diff record naming a base is E_STATE). */
int proto_decode_payload_on(const proto_header *h, const uint8_t *payload, proto_msg *out, const proto_base_src *bases);

/* Streaming decoder: takes bytes in any chunking, yields whole messages. Holds at most one
 * message; checks the header (magic byte by byte, version, type, flags, length limit, and the
 * sequence when enabled) before buffering the payload. Errors are sticky. */
typedef struct proto_decoder proto_decoder;
proto_decoder *proto_decoder_new(uint32_t max_length);   /* 0: PROTO_MAX_MESSAGE */
void proto_decoder_free(proto_decoder *d);
/* DELTAs' diff records decode against bases (the source is copied; NULL: none). */
void proto_decoder_set_bases(proto_decoder *d, const proto_base_src *bases);
/* Expect header sequences next, next+1, ... (off by default). */
void proto_decoder_check_seq(proto_decoder *d, uint32_t next);
/* Consume from *buf, *len (both advanced past what was used). 1: *out holds a message (free it),
 * 0: input used up, waiting for more, < 0: error. */
int proto_decoder_next(proto_decoder *d, const uint8_t **buf, size_t *len, proto_msg *out);
/* Raw bytes of the message last returned (valid until the next call). */
const uint8_t *proto_decoder_frame(const proto_decoder *d, size_t *len);
/* Bytes of an incomplete message held: at end of stream, > 0 means truncated. */
size_t proto_decoder_pending(const proto_decoder *d);

#endif
