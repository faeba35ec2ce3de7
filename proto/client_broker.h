/* libfccmesh over a broker (proto/client_mqtt.c): what client.c dispatches to when
 * fccmesh_connect is given mqtt://HOST:PORT/PREFIX or mqtts://... (docs/broker.md). Internal. */
#ifndef FCCMESH_PROTO_CLIENT_BROKER_H
#define FCCMESH_PROTO_CLIENT_BROKER_H
#include "proto/client.h"

typedef struct fccmesh_broker fccmesh_broker;

/* Connect, subscribe, wait (opt->timeout_ms) for the space's meta. On failure *out may be
 * set (for its error text) and must still be closed. */
int fccmesh_broker_connect(const char *addr, const fccmesh_options *opt, fccmesh_broker **out);
int fccmesh_broker_poll(fccmesh_broker *b, int timeout_ms);
int fccmesh_broker_resync(fccmesh_broker *b);
void fccmesh_broker_close(fccmesh_broker *b);
int fccmesh_broker_fd(const fccmesh_broker *b);
fccmesh_state fccmesh_broker_state(const fccmesh_broker *b);
const proto_welcome *fccmesh_broker_welcome(const fccmesh_broker *b);
const mesh_store *fccmesh_broker_store(const fccmesh_broker *b);
void fccmesh_broker_counters(const fccmesh_broker *b, fccmesh_counters *out);
void fccmesh_broker_position(const fccmesh_broker *b, uint64_t *epoch, uint64_t *seq);
const char *fccmesh_broker_error_text(const fccmesh_broker *b);

#endif
