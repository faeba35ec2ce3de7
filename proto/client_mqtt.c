/* libfccmesh over an MQTT broker (docs/broker.md): the mesh from the retained messages under
 * PREFIX, then live updates, with the callbacks and store of a daemon connection.
 *
 * No threads: fccmesh_poll drives libmosquitto (its external-loop calls: mosquitto_socket,
 * mosquitto_loop_read/_write/_misc) in the caller's thread, and
 * the callbacks run inside it. On (re)connect the client subscribes to PREFIX/meta,
 * PREFIX/meta/+, PREFIX/blocks/+ and its echo topic PREFIX/sync/<name>, then publishes a token
 * there: the retained messages (the broker's snapshot) come before the echo, which ends the
 * snapshot (state LIVE; without publish rights on sync/, 1 s without messages ends it).
 * Blocks held from before a reconnect and not seen again by then were removed meanwhile and
 * are dropped. A block record replaces the held one if its epoch (the DELTA's) is newer, or
 * the epoch is the same and its revision newer; an empty message removes the block. The
 * store's revisions are this client's own counter (records of different daemon lives are not
 * comparable by revision); on_block reports the record's revision. Payloads that do not
 * decode, or whose topic is not PREFIX/blocks/<16 hex digits>, are skipped and counted
 * (fccmesh_counters.malformed).
 */
#include "base/clock.h"
#include "proto/client_broker.h"
#include <errno.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>
#include "proto/broker.h"

#ifdef FCCMESH_HAVE_MOSQUITTO
#include <mosquitto.h>
#include <pthread.h>

typedef struct held { block_id id; uint64_t epoch, rev; uint32_t gen; } held;

struct fccmesh_broker {
    broker_url u;
    char password[256];
    fccmesh_options opt;
    char name[40];
    struct mosquitto *mq;
    int connected, connack;
    fccmesh_state state;
    proto_welcome welcome;
    int have_welcome;
    mesh_store *store;
    uint64_t local_rev;
    broker_idmap map;
    held *h;
    size_t nh, caph;
    uint32_t gen;
    uint64_t sync_token, subscribed_ns, last_msg_ns, retry_ns;
    int synced, ever_synced;
    double backoff;
    uint64_t epoch, seq;
    fccmesh_counters n;
    int processed;
    char err_text[PROTO_MAX_TEXT + 1];
};

static pthread_once_t lib_once = PTHREAD_ONCE_INIT;
static void lib_init(void) { mosquitto_lib_init(); }

static held *held_get(fccmesh_broker *b, block_id id)
{
    long i = broker_idmap_get(&b->map, id);
    if (i >= 0)
        return &b->h[i];
    if (b->nh == b->caph) {
        size_t nc = b->caph ? 2 * b->caph : 256;
        held *nh = realloc(b->h, nc * sizeof *nh);
        if (!nh)
            return NULL;
        b->h = nh;
        b->caph = nc;
    }
    if (broker_idmap_put(&b->map, id, (uint32_t)b->nh))
        return NULL;
    held *x = &b->h[b->nh++];
    memset(x, 0, sizeof *x);
    x->id = id;
    return x;
}

static void removed(fccmesh_broker *b, block_id id)
{
    if (!mesh_store_find(b->store, id, NULL))
        return;
    mesh none = {0};
    if (mesh_store_put(b->store, id, ++b->local_rev, &none) == 1) {
        b->n.blocks_changed++;
        if (b->opt.cb.on_block)
            b->opt.cb.on_block(b->opt.cb.user, id, 0, NULL);
    }
}

static void end_snapshot(fccmesh_broker *b)
{
    b->synced = 1;
    /* blocks held from before a reconnect that the broker no longer has */
    for (size_t i = 0; i < b->nh; i++)
        if (b->h[i].gen != b->gen) {
            removed(b, b->h[i].id);
            /* forget its (epoch, revision): a daemon republishing the same record to a broker that
             * lost its store must be taken again */
            b->h[i].epoch = b->h[i].rev = 0;
        }
    b->state = FCCMESH_LIVE;
    b->ever_synced = 1;
    b->n.snapshots++;
    if (b->opt.cb.on_snapshot)
        b->opt.cb.on_snapshot(b->opt.cb.user, 0, b->epoch, b->seq);
}

static void on_block_msg(fccmesh_broker *b, const struct mosquitto_message *msg)
{
    block_id id;
    if (broker_topic_block_id(msg->topic, b->u.prefix, &id)) {
        b->n.malformed++;
        return;
    }
    held *x = held_get(b, id);
    if (!x)
        return;
    x->gen = b->gen;
    if (!msg->payloadlen) { /* cleared: per-topic order makes whatever comes next newer */
        removed(b, id);
        x->epoch = x->rev = 0;
        return;
    }
    proto_msg m;
    if (broker_block_decode(msg->payload, (size_t)msg->payloadlen, id, &m)) {
        b->n.malformed++;
        return;
    }
    block_update *u = &m.u.blocks.d.u[0];
    uint64_t ep = m.u.blocks.d.epoch, sq = m.u.blocks.d.seq;
    if (ep > x->epoch || (ep == x->epoch && u->revision > x->rev)) {
        x->epoch = ep;
        x->rev = u->revision;
        const int live = u->m.nt != 0;
        if (!live) {
            removed(b, id);
        } else if (mesh_store_put(b->store, id, ++b->local_rev, &u->m) == 1) {
            b->n.blocks_changed++;
            if (b->opt.cb.on_block) {
                fccmesh_block v;
                fccmesh_block_view(id, x->rev, mesh_store_find(b->store, id, NULL), &v);
                b->opt.cb.on_block(b->opt.cb.user, id, x->rev, &v);
            }
        }
        b->epoch = ep;
        b->seq = sq;
        if (b->state == FCCMESH_LIVE && !msg->retain) {
            b->n.deltas++;
            if (b->opt.cb.on_delta)
                b->opt.cb.on_delta(b->opt.cb.user, ep, sq, 1);
        }
    }
    proto_msg_free(&m);
}

static void on_message(struct mosquitto *mq, void *ud, const struct mosquitto_message *msg)
{
    fccmesh_broker *b = ud;
    (void)mq;
    b->processed++;
    b->n.messages_in++;
    b->n.bytes_in += (uint64_t)msg->payloadlen + strlen(msg->topic);
    b->last_msg_ns = fcc_now_ns();
    size_t pl = strlen(b->u.prefix);
    if (strncmp(msg->topic, b->u.prefix, pl) || msg->topic[pl] != '/')
        return;
    const char *rest = msg->topic + pl + 1;
    if (!strncmp(rest, "blocks/", 7)) {
        on_block_msg(b, msg);
    } else if (!strcmp(rest, "meta") || !strncmp(rest, "meta/", 5)) {
        proto_welcome w;
        if (!msg->payloadlen)
            return;
        if (broker_meta_decode(msg->payload, (size_t)msg->payloadlen, &w)) {
            b->n.malformed++;
            return;
        }
        /* PREFIX/meta describes the space; a daemon's own meta stands in until it comes */
        if (!b->have_welcome || (!strcmp(rest, "meta") && broker_meta_compatible(&b->welcome, &w, NULL, 0))) {
            b->welcome = w;
            b->have_welcome = 1;
        }
    } else if (!strncmp(rest, "sync/", 5) && !strcmp(rest + 5, b->name)) {
        uint64_t tok = 0;
        if (msg->payloadlen == 8)
            memcpy(&tok, msg->payload, 8);
        if (tok == b->sync_token && !b->synced)
            end_snapshot(b);
    }
}

static void subscribe_all(fccmesh_broker *b)
{
    char t[BROKER_MAX_TOPIC];
    b->gen++;
    b->synced = 0;
    b->state = FCCMESH_IN_SNAPSHOT;
    if (b->opt.cb.on_snapshot)
        b->opt.cb.on_snapshot(b->opt.cb.user, 1, b->epoch, b->seq);
    snprintf(t, sizeof t, "%s/meta", b->u.prefix);
    mosquitto_subscribe(b->mq, NULL, t, 1);
    snprintf(t, sizeof t, "%s/meta/+", b->u.prefix);
    mosquitto_subscribe(b->mq, NULL, t, 1);
    snprintf(t, sizeof t, "%s/blocks/+", b->u.prefix);
    mosquitto_subscribe(b->mq, NULL, t, 1);
    snprintf(t, sizeof t, "%s/sync/%s", b->u.prefix, b->name);
    mosquitto_subscribe(b->mq, NULL, t, 1);
    b->sync_token = fcc_now_ns() ^ ((uint64_t)(uintptr_t)b << 16);
    mosquitto_publish(b->mq, NULL, t, 8, &b->sync_token, 1, false);
    b->subscribed_ns = b->last_msg_ns = fcc_now_ns();
}

static void on_connect(struct mosquitto *mq, void *ud, int rc)
{
    fccmesh_broker *b = ud;
    (void)mq;
    b->connack = rc;
    if (rc)
        return;
    b->connected = 1;
    b->backoff = 0.25;
    subscribe_all(b);
}

static void lost(fccmesh_broker *b)
{
    b->connected = 0;
    b->state = FCCMESH_WAIT_SNAPSHOT;
    b->retry_ns = fcc_now_ns() + (uint64_t)(b->backoff * 1e9);
    b->backoff = b->backoff * 2 > 5 ? 5 : b->backoff * 2;
}

/* One pass of I/O within timeout_ms: poll the socket, then read packets while they carry
 * messages (libmosquitto's external-loop calls: no select per packet), write what is queued
 * (PUBACKs go out as they are produced), keep alive. 0 or -1 (connection lost). */
static int pump(fccmesh_broker *b, int timeout_ms)
{
    int rc = MOSQ_ERR_NO_CONN;
    int s = mosquitto_socket(b->mq);
    if (s >= 0) {
        struct pollfd pf = {s, (short)(POLLIN | (mosquitto_want_write(b->mq) ? POLLOUT : 0)), 0};
        int pr = poll(&pf, 1, timeout_ms < 0 ? 1000 : timeout_ms);
        rc = pr < 0 && errno != EINTR ? MOSQ_ERR_ERRNO : MOSQ_ERR_SUCCESS;
        if (!rc && pr > 0 && (pf.revents & (POLLIN | POLLHUP | POLLERR)))
            for (int k = 0; k < 4096; k++) {
                int before = b->processed;
                rc = mosquitto_loop_read(b->mq, 1);
                if (rc || b->processed == before)
                    break;
            }
        if (!rc && mosquitto_want_write(b->mq))
            rc = mosquitto_loop_write(b->mq, 1);
        if (!rc)
            rc = mosquitto_loop_misc(b->mq);
    }
    if (rc != MOSQ_ERR_SUCCESS) {
        snprintf(b->err_text, sizeof b->err_text, "broker: %s",
                 rc == MOSQ_ERR_ERRNO ? strerror(errno) : mosquitto_strerror(rc));
        lost(b);
        return -1;
    }
    return 0;
}

static int set_up(fccmesh_broker *b)
{
    b->mq = mosquitto_new(NULL, true, b);
    if (!b->mq)
        return -PROTO_E_NOMEM;
    mosquitto_int_option(b->mq, MOSQ_OPT_PROTOCOL_VERSION, MQTT_PROTOCOL_V311);
    mosquitto_int_option(b->mq, MOSQ_OPT_TCP_NODELAY, 1);
    mosquitto_connect_callback_set(b->mq, on_connect);
    mosquitto_message_callback_set(b->mq, on_message);
    if (b->u.tls) {
        int rc = b->u.ca[0] ? mosquitto_tls_set(b->mq, b->u.ca, NULL, NULL, NULL, NULL)
                            : mosquitto_int_option(b->mq, MOSQ_OPT_TLS_USE_OS_CERTS, 1);
        if (rc) {
            snprintf(b->err_text, sizeof b->err_text, "TLS: %s", mosquitto_strerror(rc));
            return -PROTO_E_ADDR;
        }
    }
    if (b->u.user[0] && mosquitto_username_pw_set(b->mq, b->u.user, b->password[0] ? b->password : NULL))
        return -PROTO_E_NOMEM;
    return 0;
}

int fccmesh_broker_connect(const char *addr, const fccmesh_options *opt, fccmesh_broker **out)
{
    *out = NULL;
    fccmesh_broker *b = calloc(1, sizeof *b);
    if (!b)
        return -PROTO_E_NOMEM;
    *out = b;
    if (opt)
        b->opt = *opt;
    if (!b->opt.timeout_ms)
        b->opt.timeout_ms = 5000;
    b->backoff = 0.25;
    b->state = FCCMESH_WAIT_SNAPSHOT;
    snprintf(b->name, sizeof b->name, "c%08x%08llx", (unsigned)getpid(), (unsigned long long)(fcc_now_ns() ^ (uintptr_t)b));
    b->store = mesh_store_new();
    if (!b->store)
        return -PROTO_E_NOMEM;
    if (broker_url_parse(addr, &b->u, b->err_text, sizeof b->err_text))
        return -PROTO_E_ADDR;
    if (b->u.password_file[0] && broker_read_password(b->u.password_file, b->password, sizeof b->password, b->err_text,
                                                      sizeof b->err_text))
        return -PROTO_E_ADDR;
    pthread_once(&lib_once, lib_init);
    int r = set_up(b);
    if (r)
        return r;
    b->connack = -1;
    int rc = mosquitto_connect(b->mq, b->u.host, b->u.port, 30);
    if (rc) {
        snprintf(b->err_text, sizeof b->err_text, "broker %s:%d: %s", b->u.host, b->u.port,
                 rc == MOSQ_ERR_ERRNO ? strerror(errno) : mosquitto_strerror(rc));
        return -PROTO_E_ADDR;
    }
    uint64_t end = fcc_now_ns() + (uint64_t)b->opt.timeout_ms * 1000000ull;
    while (!(b->have_welcome && b->connected)) {
        uint64_t now = fcc_now_ns();
        if (now >= end)
            return -PROTO_E_TIMEOUT;
        if (pump(b, (int)((end - now) / 1000000ull) + 1))
            return -PROTO_E_IO;
        if (b->connack > 0) {
            snprintf(b->err_text, sizeof b->err_text, "broker refused: %s", mosquitto_connack_string(b->connack));
            return -PROTO_E_AUTH;
        }
    }
    return 0;
}

int fccmesh_broker_poll(fccmesh_broker *b, int timeout_ms)
{
    b->processed = 0;
    if (!b->connected) {
        uint64_t now = fcc_now_ns();
        if (now < b->retry_ns) {
            uint64_t w = (b->retry_ns - now) / 1000000ull + 1;
            int ms = timeout_ms >= 0 && (uint64_t)timeout_ms < w ? timeout_ms : (int)w;
            poll(NULL, 0, ms);
            return 0;
        }
        b->connack = -1;
        if (mosquitto_reconnect(b->mq) != MOSQ_ERR_SUCCESS) {
            lost(b);
            return 0;
        }
    }
    if (pump(b, timeout_ms))
        return b->processed;
    if (b->connected && !b->synced && fcc_now_ns() - b->last_msg_ns > 1000000000ull)
        end_snapshot(b);   /* no echo (no publish rights on sync/): 1 s of quiet ends the snapshot */
    return b->processed;
}

int fccmesh_broker_resync(fccmesh_broker *b)
{
    if (!b->connected)
        return -PROTO_E_IO;
    char t[BROKER_MAX_TOPIC];
    snprintf(t, sizeof t, "%s/blocks/+", b->u.prefix);
    mosquitto_unsubscribe(b->mq, NULL, t);
    subscribe_all(b);
    return 0;
}

void fccmesh_broker_close(fccmesh_broker *b)
{
    if (!b)
        return;
    if (b->mq) {
        if (b->connected)
            mosquitto_disconnect(b->mq);
        mosquitto_destroy(b->mq);
    }
    mesh_store_free(b->store);
    broker_idmap_free(&b->map);
    free(b->h);
    free(b);
}

int fccmesh_broker_fd(const fccmesh_broker *b) { return b->mq ? mosquitto_socket(b->mq) : -1; }
fccmesh_state fccmesh_broker_state(const fccmesh_broker *b) { return b->state; }
const proto_welcome *fccmesh_broker_welcome(const fccmesh_broker *b) { return &b->welcome; }
const mesh_store *fccmesh_broker_store(const fccmesh_broker *b) { return b->store; }
void fccmesh_broker_counters(const fccmesh_broker *b, fccmesh_counters *out) { *out = b->n; }
void fccmesh_broker_position(const fccmesh_broker *b, uint64_t *epoch, uint64_t *seq)
{
    *epoch = b->epoch;
    *seq = b->seq;
}
const char *fccmesh_broker_error_text(const fccmesh_broker *b) { return b->err_text; }

#else /* built without libmosquitto */

struct fccmesh_broker { char err_text[128]; };

int fccmesh_broker_connect(const char *addr, const fccmesh_options *opt, fccmesh_broker **out)
{
    (void)opt;
    *out = calloc(1, sizeof **out);
    if (*out)
        snprintf((*out)->err_text, sizeof (*out)->err_text, "%.40s: MQTT support is not built into libfccmesh", addr);
    return -PROTO_E_ADDR;
}
int fccmesh_broker_poll(fccmesh_broker *b, int timeout_ms) { (void)b; (void)timeout_ms; return -PROTO_E_IO; }
int fccmesh_broker_resync(fccmesh_broker *b) { (void)b; return -PROTO_E_IO; }
void fccmesh_broker_close(fccmesh_broker *b) { free(b); }
int fccmesh_broker_fd(const fccmesh_broker *b) { (void)b; return -1; }
fccmesh_state fccmesh_broker_state(const fccmesh_broker *b) { (void)b; return FCCMESH_CLOSED; }
const proto_welcome *fccmesh_broker_welcome(const fccmesh_broker *b) { (void)b; static proto_welcome w; return &w; }
const mesh_store *fccmesh_broker_store(const fccmesh_broker *b) { (void)b; return NULL; }
void fccmesh_broker_counters(const fccmesh_broker *b, fccmesh_counters *out) { (void)b; memset(out, 0, sizeof *out); }
void fccmesh_broker_position(const fccmesh_broker *b, uint64_t *epoch, uint64_t *seq) { (void)b; *epoch = *seq = 0; }
const char *fccmesh_broker_error_text(const fccmesh_broker *b) { return b->err_text; }

#endif
