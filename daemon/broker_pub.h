/* fccmeshd --publish: the mesh as retained MQTT messages (docs/broker.md).
 *
 *   fccmeshd --publish mqtt://HOST:PORT/PREFIX [--publish mqtts://...] [--publish-ca FILE]
 *            [--publish-user NAME --publish-password-file FILE] [--publish-id NAME]
 *            [--region X0,Y0,Z0,X1,Y1,Z1]
 *
 * Every owned block's current record is a retained QoS 1 message on PREFIX/blocks/<id>: a
 * DELTA holding exactly that record, framed around the bytes of the daemon's record cache
 * (the socket protocol's encoder, meshopt coding). A removal is an empty retained message.
 * PREFIX/meta and PREFIX/meta/<publish-id> are retained WELCOME messages.
 *
 * Ownership (--region, world metres): a daemon publishes block b iff the world position of
 * its anchor, lattice point b*16, lies in [X0, X1) x [Y0, Y1) x [Z0, Z1) (half-open), so
 * disjoint regions never both publish a block and regions that share faces cover the space.
 *
 * Threads: the network thread hands each delta's owned records to every target (broker_set_
 * on_delta, called from the publisher's observer hook): it frames them once and puts them in
 * each target's table (latest record per block, plus a queue of blocks not yet published),
 * under that target's mutex, then wakes the target through an eventfd. Each --publish target
 * runs one thread of its own that owns its libmosquitto handle (mosquitto_loop driven by that
 * thread; no mosquitto_loop_start): connect with backoff (0.5 s doubling to 30 s, one log
 * line per attempt), reconcile with what the broker holds, publish queued blocks with at most
 * BROKER_PUB_INFLIGHT unacknowledged, publish the metas when everything is acknowledged.
 * A lost connection puts the unacknowledged blocks back in the queue: the queue is a set of
 * blocks (each published with its current record), never a backlog of messages.
 */
#ifndef FCCMESH_DAEMON_BROKER_PUB_H
#define FCCMESH_DAEMON_BROKER_PUB_H
#include <stddef.h>
#include <stdint.h>
#include "daemon/config.h"
#include "daemon/publisher.h"
#include "proto/proto.h"

#define BROKER_PUB_INFLIGHT 256

typedef struct broker_set broker_set;

/* Config hooks (config.c): keys publish, publish-ca, publish-user, publish-password-file,
 * publish-id, region. broker_config_key: 1 if key is one of them. */
int broker_config_key(const char *key);
int broker_config_set(daemon_config *c, const char *key, const char *value, char *err, size_t errlen);
int broker_config_validate(daemon_config *c, char *err, size_t errlen);

/* Start one thread per --publish target (none: returns NULL with err ""). meta: the WELCOME
 * fields of this daemon (lattice, block_log2, xf, method, epoch); coding: the record coding.
 * NULL with a message in err when a target cannot be started (e.g. MQTT not built in). The
 * targets then connect in the background. */
broker_set *broker_set_start(const daemon_config *cfg, const proto_welcome *meta, proto_coding coding, char *err,
                             size_t errlen);
/* fccmeshd: broker_set_start with this daemon's metadata, registered as d->pub's observer.
 * Call before server_run; NULL with err "" when there is no --publish. */
struct fccmeshd;
broker_set *broker_daemon_start(struct fccmeshd *d, char *err, size_t errlen);
/* The publisher observer (publisher_set_observer): network thread. */
void broker_set_on_delta(const pub_delta *pd, void *ud);
/* Stop: each connected target gets up to 2 s to publish what is queued, then disconnects. */
void broker_set_stop(broker_set *b);
/* The ownership rule: 1 if the world position (xf) of block id's anchor lies in the half-open
 * box r (X0,Y0,Z0,X1,Y1,Z1); has = 0: always 1. */
int broker_region_owns(int has, const double r[6], const lattice_xf *xf, block_id id);
/* 1 if this daemon owns block id (no --region: every block). */
int broker_set_owns(const broker_set *b, block_id id);

#endif
