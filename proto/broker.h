/* The broker mapping of the fccmesh protocol (docs/broker.md): what the daemon's broker
 * publisher (daemon/broker_pub.c) and the client's broker reader (proto/client_mqtt.c) share.
 * No MQTT library is needed here: addresses, topic names, payload framing (with the codec of
 * proto/proto.h, the same bytes as the socket protocol) and a small block-id index.
 *
 * Topics under PREFIX:
 *   PREFIX/blocks/<id>   one block's current record; <id> = 16 lower-case hex digits
 *   PREFIX/meta          the space: a WELCOME message (method, lattice, transform, epoch, seq)
 *   PREFIX/meta/<name>   the same, per daemon (its own epoch and seq; WELCOME name = <name>)
 *   PREFIX/sync/<name>   echo topic: a subscriber publishes here and, when its message comes
 *                        back, every retained message of its earlier subscriptions has arrived
 */
#ifndef FCCMESH_PROTO_BROKER_H
#define FCCMESH_PROTO_BROKER_H
#include <stddef.h>
#include <stdint.h>
#include "proto/proto.h"

#define BROKER_MAX_PREFIX 192
#define BROKER_MAX_NAME 64          /* daemon / client names in topics ([A-Za-z0-9._-]) */
#define BROKER_MAX_TOPIC (BROKER_MAX_PREFIX + 96)

typedef struct broker_url {
    int tls;                        /* mqtts:// */
    char host[256];
    int port;                       /* default 1883, mqtts 8883 */
    char prefix[BROKER_MAX_PREFIX + 1];
    /* optional query ?ca=FILE&user=NAME&password_file=FILE (the client's way to give them) */
    char ca[512];
    char user[256];
    char password_file[512];
} broker_url;

/* 1 if text starts with mqtt:// or mqtts:// (a broker address), else 0. */
int broker_url_is(const char *text);
/* mqtt[s]://HOST[:PORT]/PREFIX[?ca=..&user=..&password_file=..]. HOST may be [IPv6].
 * PREFIX: one or more '/'-separated levels, no empty level, no '+', '#', no leading '$'.
 * 0, or -1 with a message. */
int broker_url_parse(const char *text, broker_url *out, char *err, size_t errlen);
/* First line of a password file (trailing newline removed). 0 or -1 with a message. */
int broker_read_password(const char *path, char *out, size_t n, char *err, size_t errlen);
/* A name usable as one topic level: 1..BROKER_MAX_NAME of [A-Za-z0-9._-]. */
int broker_name_ok(const char *name);

void broker_topic_block(char *out, size_t n, const char *prefix, block_id id);
/* The block id of PREFIX/blocks/<16 hex>: 0 and *id, -1 if topic is not one. */
int broker_topic_block_id(const char *topic, const char *prefix, block_id *id);

/* Payload of a block topic: a DELTA message holding exactly the one record rec (bytes of
 * proto_block_encode, e.g. from the daemon's record cache), base_seq 0, header seq 0.
 * Appended to b. 0 or -proto_err. */
int broker_block_payload(proto_buf *b, uint64_t epoch, uint64_t seq, const uint8_t *rec, size_t len);
/* Decode a block payload: a DELTA of one record whose id is want_id. On success *out holds
 * the message (release with proto_msg_free). 0 or -proto_err (-PROTO_E_VALUE: not one record
 * of that block). */
int broker_block_decode(const uint8_t *p, size_t n, block_id want_id, proto_msg *out);
/* Payload of a meta topic: a WELCOME message. */
int broker_meta_payload(proto_buf *b, const proto_welcome *w);
int broker_meta_decode(const uint8_t *p, size_t n, proto_welcome *out);
/* Two metas describe one space: same lattice, block size, method and transform (spacing,
 * rotation, translation). 1 if so, else 0 and what differs in why. */
int broker_meta_compatible(const proto_welcome *a, const proto_welcome *b, char *why, size_t n);

/* Block id -> index (open addressing). */
typedef struct broker_idmap {
    uint64_t *key;                  /* id + 1; 0 = empty */
    uint32_t *val;
    size_t cap, n;
} broker_idmap;
/* The index of id, or -1. */
long broker_idmap_get(const broker_idmap *m, block_id id);
/* Set id -> val (inserts or replaces). 0 or -1 on OOM. */
int broker_idmap_put(broker_idmap *m, block_id id, uint32_t val);
void broker_idmap_free(broker_idmap *m);

#endif
