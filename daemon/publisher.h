/* The publisher: fan-out of the worker's deltas to the sessions.
 *
 * Worker side: publisher_post hands over a delta (ownership) and wakes the network thread
 * through an eventfd. The inbox is bounded: when it is full the worker waits (backpressure,
 * which in turn makes the frame queue drop its oldest frames); deltas are never dropped.
 * Network side: publisher_drain applies each delta to the published mesh_store (the store
 * that snapshots and pending-block flushes read) and gives every session a pub_delta: the
 * changed ids plus the DELTA message encoded once per coding on first use.
 */
#ifndef FCCMESH_DAEMON_PUBLISHER_H
#define FCCMESH_DAEMON_PUBLISHER_H
#include <stddef.h>
#include <stdint.h>
#include "daemon/record_cache.h"
#include "march/delta.h"
#include "proto/proto.h"

typedef struct publisher publisher;

typedef struct pub_delta {
    uint64_t epoch, base_seq, seq;
    const block_id *ids;           /* changed blocks, ascending */
    size_t n;
    uint64_t t_in_ns;              /* when its oldest frame entered the daemon */
    publisher *pub;
} pub_delta;

publisher *publisher_new(uint64_t epoch, uint64_t start_seq, int inbox_capacity);
void publisher_free(publisher *p);
int publisher_wake_fd(const publisher *p);       /* readable when deltas wait */

/* Worker thread. 0, or -1 when the publisher is shut (the delta is freed either way). */
int publisher_post(publisher *p, mesh_delta *d, uint64_t t_in_ns);
void publisher_shut(publisher *p);               /* wakes a waiting worker; posts then fail */

/* Network thread. */
typedef void (*pub_fanout_fn)(const pub_delta *pd, void *ud);
/* Apply every waiting delta and call fan(pd, ud) for each. Returns deltas applied, -1 on OOM. */
int publisher_drain(publisher *p, pub_fanout_fn fan, void *ud);
/* The DELTA message of pd coded with coding (header seq 0; patch it with proto_set_seq).
 * NULL if it cannot be one message (too large: send its blocks as pending instead). */
const uint8_t *pub_delta_frame(const pub_delta *pd, proto_coding coding, size_t *len);

/* The same message as a reference-counted buffer that sessions queue without copying (each
 * sends its own copy of the 16-byte header with its seq, then the shared rest). Borrowed:
 * valid while pd is being fanned out; pub_frame_ref to keep it. Network thread only. */
typedef struct pub_frame {
    unsigned refs;
    size_t len;
    uint8_t data[];
} pub_frame;
pub_frame *pub_delta_shared(const pub_delta *pd, proto_coding coding);
pub_frame *pub_frame_ref(pub_frame *f);
void pub_frame_unref(pub_frame *f);    /* frees at zero; NULL is fine */

/* issue 16 hook: obs(pd, ud) is called after each fan-out, with the same pd (its records via
 * publisher_record), e.g. the broker publisher (broker_pub.h). NULL removes it. */
void publisher_set_observer(publisher *p, pub_fanout_fn obs, void *ud);

const mesh_store *publisher_store(const publisher *p);
record_cache *publisher_cache(publisher *p);
uint64_t publisher_epoch(const publisher *p);
uint64_t publisher_seq(const publisher *p);      /* seq of the last applied delta */
/* The current record of block id (a removal if it has no mesh), from the record cache. */
const uint8_t *publisher_record(publisher *p, block_id id, proto_coding coding, size_t *len, int *err);

#endif
