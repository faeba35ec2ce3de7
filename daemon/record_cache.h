/* Encoded block records, cached per (block id, revision, coding): each block state is encoded
 * once per coding however many clients receive it (in deltas, snapshots or pending flushes).
 * An entry for an older revision is replaced. Memory is about the wire size of the mesh.
 * Used only by the feed (feed.h), whose feed_record is what everything else calls.
 */
#ifndef FCCMESH_DAEMON_RECORD_CACHE_H
#define FCCMESH_DAEMON_RECORD_CACHE_H
#include <stddef.h>
#include <stdint.h>
#include "proto/proto.h"

typedef struct record_cache record_cache;

record_cache *record_cache_new(void);
void record_cache_free(record_cache *c);
/* The record of block id at revision (m NULL or empty = removal) coded with coding; encodes
 * it on a miss. NULL on failure (err set to a negative proto_err). The pointer is valid until
 * the next call that may encode. */
const uint8_t *record_cache_get(record_cache *c, block_id id, uint64_t revision, const mesh *m, proto_coding coding,
                                size_t *len, int *err);
/* Take rec (a record of block id at revision coded with coding, as record_cache_get would
 * encode it) into the cache; rec is left empty (its old buffer, if any, is swapped out and
 * freed). -1 out of memory (rec untouched). */
int record_cache_adopt(record_cache *c, block_id id, uint64_t revision, proto_coding coding, proto_buf *rec);
/* Drop a block's entry (after removal). */
void record_cache_drop(record_cache *c, block_id id);
size_t record_cache_bytes(const record_cache *c);

#endif
