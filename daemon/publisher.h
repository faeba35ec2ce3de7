/* The publisher: the hand-over of the worker's deltas to the network thread.
 *
 * Worker side: publisher_post hands over a delta (ownership) and wakes the network thread
 * through an eventfd. The inbox is bounded: when it is full the worker waits (backpressure,
 * which in turn makes the frame queue drop its oldest frames); deltas are never dropped.
 * Network side: publisher_drain applies each delta to the feed (feed.h: the published store
 * and its encoded records and frames) and calls the fan-out with the pub_delta. Sessions read
 * the feed only; nothing calls back into the publisher.
 */
#ifndef FCCMESH_DAEMON_PUBLISHER_H
#define FCCMESH_DAEMON_PUBLISHER_H
#include <stdint.h>
#include "daemon/feed.h"
#include "mesh/delta.h"

typedef struct publisher publisher;

publisher *publisher_new(uint64_t epoch, uint64_t start_seq, int inbox_capacity);
void publisher_free(publisher *p);
int publisher_wake_fd(const publisher *p);       /* readable when deltas wait */

/* Worker thread. 0, or -1 when the publisher is shut (the delta is freed either way). */
/* pre: the updates' records the worker already encoded, pre[c] NULL or d->n buffers (aligned
 * with d->u) in coding c, owned by the publisher from here (freed either way). */
int publisher_post(publisher *p, mesh_delta *d, uint64_t t_in_ns, proto_buf *pre[PROTO_CODING_COUNT]);
void publisher_shut(publisher *p);               /* wakes a waiting worker; posts then fail */

/* Network thread. */
typedef void (*pub_fanout_fn)(const pub_delta *pd, void *ud);
/* Apply every waiting delta to the feed and call fan(pd, ud) for each (pd and its frames are
 * valid during the call). Returns deltas applied, -1 on OOM. */
int publisher_drain(publisher *p, pub_fanout_fn fan, void *ud);
feed *publisher_feed(publisher *p);              /* what sessions read */
/* issue 16 hook: obs(pd, ud) is called after each fan-out, with the same pd (its records via
 * feed_record(pd->f, ...)), e.g. the broker publisher (broker_pub.h). NULL removes it. */
void publisher_set_observer(publisher *p, pub_fanout_fn obs, void *ud);

#endif
