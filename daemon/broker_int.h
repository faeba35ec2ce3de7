/* fccmeshd --publish internals shared by broker_pub.c (the set: start, the network thread's
 * hand-over, stop) and broker_thread.c (one thread per broker: the queue, libmosquitto,
 * reconnect and reconcile). Not for other files. */
#ifndef FCCMESH_DAEMON_BROKER_INT_H
#define FCCMESH_DAEMON_BROKER_INT_H
#include <pthread.h>
#include <stdatomic.h>
#include "daemon/broker_pub.h"
#include "proto/broker.h"

struct broker_target;

struct broker_set {
    int has_region;
    double region[6];
    lattice_xf xf;
    proto_coding coding;
    proto_buf frame;                   /* network thread: one payload being framed */
    struct broker_target *t[CONFIG_MAX_PUBLISH];
    int n;
};

#ifdef FCCMESH_HAVE_MOSQUITTO

typedef struct bp_entry {
    block_id id;
    uint8_t *pl;          /* payload; NULL/len 0: removal (an empty retained message) */
    uint32_t len;
    uint64_t seq;         /* delta seq of the last change */
    uint8_t dirty;        /* in the queue */
} bp_entry;

typedef struct inflight { int mid; uint32_t idx; } inflight;

typedef enum { ST_DOWN, ST_CONNECTING, ST_SYNC_META, ST_SYNC_BLOCKS, ST_LIVE } tstate;

typedef struct broker_target {
    char url_text[512];
    broker_url u;
    char id[BROKER_MAX_NAME + 1];
    char password[256];
    const daemon_config *cfg;
    proto_welcome meta;                 /* ours; seq patched when published */
    pthread_t thread;
    int efd;
    /* shared with the network thread (mu) */
    pthread_mutex_t mu;
    bp_entry *e;
    size_t ne, cape;
    broker_idmap map;
    uint32_t *q;                        /* queue of entry indices (dirty) */
    size_t qhead, qlen, qcap;
    uint64_t latest_seq;                /* seq of the last delta handed over */
    atomic_int quit;
    /* thread only */
    struct mosquitto *mq;
    tstate st;
    int connack;                        /* -1 waiting, else the CONNACK code */
    inflight fl[BROKER_PUB_INFLIGHT];
    int nfl;
    int meta_mids;                      /* meta messages not yet acknowledged */
    uint64_t meta_seq;                  /* seq in the last meta published (this connection) */
    int meta_sent;
    uint64_t last_meta_ns;
    uint64_t sync_token;
    int sync_done;
    int own_meta;                       /* broker holds our meta of this epoch: own_seq */
    uint64_t own_seq;
    block_id *stale;                    /* SYNC_BLOCKS: retained blocks to clear */
    size_t nstale, capstale;
    uint64_t events;                    /* callbacks seen (progress) */
    char peers[16][BROKER_MAX_NAME + 1];   /* mismatching peers already logged */
    uint64_t peer_epoch[16];
    int npeers;
} broker_target;

/* the queue: caller holds t->mu */
int bp_q_push(broker_target *t, uint32_t idx);
long bp_q_pop(broker_target *t);
/* network thread: the latest payload of block id (NULL: removal) */
int bp_target_put(broker_target *t, block_id id, const uint8_t *pl, size_t len, uint64_t seq);
void bp_wake(broker_target *t);
void bp_topic_sub(char *out, size_t n, const broker_target *t, const char *what);
void *bp_target_main(void *arg);
void bp_target_free(broker_target *t);
#endif

#endif
