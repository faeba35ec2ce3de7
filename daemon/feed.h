/* The feed: the published mesh as the sessions read it, one way (network thread only).
 *
 * The publisher is its only writer: it applies each delta to the feed's store (feed_apply),
 * fans the resulting pub_delta out to the sessions, then ends it (feed_end_delta). Sessions
 * only read: the stream's position (epoch, seq), the store (snapshot order), and encoded
 * bytes through two calls, both encoding once per coding and sharing the result:
 *   - feed_record: the record of block B in coding C at this point (snapshots, pending-block
 *     catch-up and the delta frames below are all built from it; record_cache.h caches it);
 *   - feed_delta_frame: the current delta's whole DELTA message in coding C, encoded straight
 *     into a reference-counted pub_frame on first use, that sessions queue without copying.
 */
#ifndef FCCMESH_DAEMON_FEED_H
#define FCCMESH_DAEMON_FEED_H
#include <stddef.h>
#include <stdint.h>
#include "mesh/delta.h"
#include "proto/proto.h"

typedef struct feed feed;

/* One encoded message shared by every session that sends it (each sends its own copy of the
 * 16-byte header with its seq, then the shared rest). data/len are the bytes of buf. */
typedef struct pub_frame {
    unsigned refs;
    size_t len;
    const uint8_t *data;
    proto_buf buf;
} pub_frame;
pub_frame *pub_frame_ref(pub_frame *f);
void pub_frame_unref(pub_frame *f);    /* frees at zero; NULL is fine */

/* A published delta as fanned out: the blocks it changed (ascending) and its stream position. */
typedef struct pub_delta {
    uint64_t epoch, base_seq, seq;
    const block_id *ids;
    size_t n;
    uint64_t t_in_ns;              /* when its oldest frame entered the daemon */
    feed *f;
} pub_delta;

feed *feed_new(uint64_t epoch, uint64_t start_seq);
void feed_free(feed *f);

/* Writer (the publisher). Apply d to the store (d is freed) and describe it in *pd, valid
 * until feed_end_delta. 0, or -1 on OOM. pre[c] (NULL, or d->n buffers aligned with d->u):
 * the updates' records the worker encoded in coding c; the record cache adopts those of the
 * blocks the store keeps (the caller frees what is left). */
int feed_apply(feed *f, mesh_delta *d, uint64_t t_in_ns, pub_delta *pd, proto_buf *const pre[PROTO_CODING_COUNT]);
void feed_end_delta(feed *f);          /* the delta's frames are released (queued copies stay) */

/* Readers. */
const mesh_store *feed_store(const feed *f);
uint64_t feed_epoch(const feed *f);
uint64_t feed_seq(const feed *f);      /* seq of the last applied delta */
/* Diff records naming a base put into DELTA frames so far (once per block and delta, however
 * many sessions queue the frame). */
uint64_t feed_diff_records(const feed *f);
/* The current record of block id (a removal if it has no mesh) coded with coding. NULL on
 * failure (err a negative proto_err). Valid until the next call that may encode. */
const uint8_t *feed_record(feed *f, block_id id, proto_coding coding, size_t *len, int *err);
/* The DELTA message of pd (the delta being fanned out) coded with coding, header seq 0 (a
 * session patches its own). Borrowed: pub_frame_ref to keep it. NULL if it cannot be one
 * message (too large: send its blocks as pending instead) or pd is not current. */
pub_frame *feed_delta_frame(const pub_delta *pd, proto_coding coding);

#endif
