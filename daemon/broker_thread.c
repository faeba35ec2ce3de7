/* fccmeshd --publish: one thread per broker (see broker_int.h, docs/broker.md). */
#include "daemon/broker_int.h"
#include "base/clock.h"
#include "base/err.h"
#include <errno.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/eventfd.h>
#include <time.h>
#include <unistd.h>
#include "daemon/daemon.h"

#ifdef FCCMESH_HAVE_MOSQUITTO
#include <mosquitto.h>

/* queue: caller holds mu */
int bp_q_push(broker_target *t, uint32_t idx)
{
    if (t->e[idx].dirty)
        return 0;
    if (t->qlen == t->qcap) {
        size_t nc = t->qcap ? 2 * t->qcap : 1024;
        uint32_t *nq = malloc(nc * sizeof *nq);
        if (!nq)
            return -1;
        for (size_t i = 0; i < t->qlen; i++)
            nq[i] = t->q[(t->qhead + i) % t->qcap];
        free(t->q);
        t->q = nq;
        t->qcap = nc;
        t->qhead = 0;
    }
    t->q[(t->qhead + t->qlen) % t->qcap] = idx;
    t->qlen++;
    t->e[idx].dirty = 1;
    return 0;
}

long bp_q_pop(broker_target *t)
{
    if (!t->qlen)
        return -1;
    uint32_t idx = t->q[t->qhead];
    t->qhead = (t->qhead + 1) % t->qcap;
    t->qlen--;
    t->e[idx].dirty = 0;
    return (long)idx;
}

/* Network thread: the latest payload of block id (NULL: removal). */
int bp_target_put(broker_target *t, block_id id, const uint8_t *pl, size_t len, uint64_t seq)
{
    int rc = 0;
    pthread_mutex_lock(&t->mu);
    long i = broker_idmap_get(&t->map, id);
    if (i < 0) {
        if (!pl) { /* a removal of a block never published: nothing to clear */
            pthread_mutex_unlock(&t->mu);
            return 0;
        }
        if (t->ne == t->cape) {
            size_t nc = t->cape ? 2 * t->cape : 1024;
            bp_entry *ne = realloc(t->e, nc * sizeof *ne);
            if (!ne) {
                pthread_mutex_unlock(&t->mu);
                return -1;
            }
            t->e = ne;
            t->cape = nc;
        }
        i = (long)t->ne;
        if (broker_idmap_put(&t->map, id, (uint32_t)i)) {
            pthread_mutex_unlock(&t->mu);
            return -1;
        }
        memset(&t->e[i], 0, sizeof t->e[i]);
        t->e[i].id = id;
        t->ne++;
    }
    bp_entry *e = &t->e[i];
    uint8_t *np = NULL;
    if (pl && len) {
        np = malloc(len);
        if (!np) {
            pthread_mutex_unlock(&t->mu);
            return -1;
        }
        memcpy(np, pl, len);
    }
    free(e->pl);
    e->pl = np;
    e->len = np ? (uint32_t)len : 0;
    e->seq = seq;
    rc = bp_q_push(t, (uint32_t)i);
    pthread_mutex_unlock(&t->mu);
    return rc;
}

void bp_wake(broker_target *t)
{
    uint64_t one = 1;
    ssize_t w = write(t->efd, &one, sizeof one);
    (void)w;
}

void bp_topic_sub(char *out, size_t n, const broker_target *t, const char *what)
{
    snprintf(out, n, "%s/%s", t->u.prefix, what);
}

/* ---- libmosquitto callbacks (called from mosquitto_loop in the target's thread) ---- */

static void on_connect(struct mosquitto *m, void *ud, int rc)
{
    broker_target *t = ud;
    t->connack = rc;
    t->events++;
    (void)m;
}

static void on_publish(struct mosquitto *m, void *ud, int mid)
{
    broker_target *t = ud;
    t->events++;
    for (int i = 0; i < t->nfl; i++)
        if (t->fl[i].mid == mid) {
            t->fl[i] = t->fl[--t->nfl];
            return;
        }
    if (t->meta_mids > 0)
        t->meta_mids--;
    (void)m;
}

static void check_peer(broker_target *t, const proto_welcome *w, const char *from)
{
    if (!strcmp(w->name, t->id) && w->epoch == t->meta.epoch)
        return;   /* our own */
    char why[160];
    if (broker_meta_compatible(&t->meta, w, why, sizeof why))
        return;
    for (int i = 0; i < t->npeers; i++)
        if (!strcmp(t->peers[i], w->name) && t->peer_epoch[i] == w->epoch)
            return;   /* logged already */
    int k = t->npeers < 16 ? t->npeers++ : 15;
    snprintf(t->peers[k], sizeof t->peers[k], "%s", w->name);
    t->peer_epoch[k] = w->epoch;
    dlog(LOG_WARN,
         "publish %s: metadata mismatch on prefix '%s': daemon '%s' (%s) has %s; ours (%s) is method %s, %s, spacing %g",
         t->url_text, t->u.prefix, w->name, from, why, t->id, t->meta.method, lattice_name((lattice_kind)t->meta.lattice),
         t->meta.xf.s);
}

static void on_message(struct mosquitto *m, void *ud, const struct mosquitto_message *msg)
{
    broker_target *t = ud;
    t->events++;
    (void)m;
    const char *topic = msg->topic;
    size_t pl = strlen(t->u.prefix);
    if (strncmp(topic, t->u.prefix, pl) || topic[pl] != '/')
        return;
    const char *rest = topic + pl + 1;
    if (!strncmp(rest, "sync/", 5)) {
        uint64_t tok = 0;
        if (msg->payloadlen == 8)
            memcpy(&tok, msg->payload, 8);
        if (tok == t->sync_token)
            t->sync_done = 1;
        return;
    }
    if (!strcmp(rest, "meta") || !strncmp(rest, "meta/", 5)) {
        proto_welcome w;
        if (!msg->payloadlen || broker_meta_decode(msg->payload, (size_t)msg->payloadlen, &w))
            return;
        if (!strncmp(rest, "meta/", 5) && !strcmp(rest + 5, t->id)) {
            if (t->st == ST_SYNC_META && w.epoch == t->meta.epoch) {
                t->own_meta = 1;
                t->own_seq = w.seq;
            }
            return;
        }
        check_peer(t, &w, rest);
        return;
    }
    block_id id;
    if (t->st == ST_SYNC_BLOCKS && msg->payloadlen && !broker_topic_block_id(topic, t->u.prefix, &id)) {
        /* a retained block: stale if in our region and not one we hold */
        pthread_mutex_lock(&t->mu);
        long i = broker_idmap_get(&t->map, id);
        int held = i >= 0 && t->e[i].len;
        pthread_mutex_unlock(&t->mu);
        if (held)
            return;
        if (!broker_region_owns(t->cfg->has_region, t->cfg->region, &t->meta.xf, id))
            return;
        if (t->nstale == t->capstale) {
            size_t nc = t->capstale ? 2 * t->capstale : 256;
            block_id *ns = realloc(t->stale, nc * sizeof *ns);
            if (!ns)
                return;
            t->stale = ns;
            t->capstale = nc;
        }
        t->stale[t->nstale++] = id;
    }
}

/* ---- the target's thread ---- */

static int stopping(broker_target *t) { return atomic_load(&t->quit); }

/* Wait up to ms for the eventfd (or quit). */
static void idle_wait(broker_target *t, int ms)
{
    struct pollfd pf = {t->efd, POLLIN, 0};
    poll(&pf, 1, ms);
    uint64_t n;
    ssize_t r = read(t->efd, &n, sizeof n);
    (void)r;
}

static const char *mosq_err(int rc)
{
    return rc == MOSQ_ERR_ERRNO ? strerror(errno) : mosquitto_strerror(rc);
}

/* One round of I/O: poll the socket and the eventfd up to ms, then let libmosquitto read,
 * write and keep alive (repeated while callbacks show progress: TLS may hold buffered
 * records that poll does not see). 0, or a mosquitto error (connection lost). */
static int pump(broker_target *t, int ms)
{
    int s = mosquitto_socket(t->mq);
    if (s < 0)
        return MOSQ_ERR_NO_CONN;
    struct pollfd pf[2] = {{s, (short)(POLLIN | (mosquitto_want_write(t->mq) ? POLLOUT : 0)), 0}, {t->efd, POLLIN, 0}};
    if (poll(pf, 2, ms) < 0 && errno != EINTR)
        return MOSQ_ERR_ERRNO;
    if (pf[1].revents) {
        uint64_t n;
        ssize_t r = read(t->efd, &n, sizeof n);
        (void)r;
    }
    for (int k = 0; k < 64; k++) {
        uint64_t before = t->events;
        int rc = mosquitto_loop(t->mq, 0, 1);
        if (rc != MOSQ_ERR_SUCCESS)
            return rc;
        if (t->events == before)
            break;
    }
    return 0;
}

/* Everything acknowledged: return 1 and the seq covered. */
static int all_acked(broker_target *t, uint64_t *seq)
{
    pthread_mutex_lock(&t->mu);
    int done = t->qlen == 0 && t->nfl == 0;
    *seq = t->latest_seq;
    pthread_mutex_unlock(&t->mu);
    return done;
}

static int publish_meta(broker_target *t, uint64_t seq)
{
    proto_buf b = {0};
    proto_welcome w = t->meta;
    w.seq = seq;
    snprintf(w.name, sizeof w.name, "%s", t->id);
    int rc = broker_meta_payload(&b, &w);
    if (rc >= 0) {
        char topic[BROKER_MAX_TOPIC];
        snprintf(topic, sizeof topic, "%s/meta/%s", t->u.prefix, t->id);
        int r1 = mosquitto_publish(t->mq, NULL, topic, (int)b.n, b.p, 1, true);
        snprintf(topic, sizeof topic, "%s/meta", t->u.prefix);
        int r2 = mosquitto_publish(t->mq, NULL, topic, (int)b.n, b.p, 1, true);
        rc = r1 ? r1 : r2;
        if (!rc) {
            t->meta_mids += 2;
            t->meta_seq = seq;
            t->meta_sent = 1;
            t->last_meta_ns = fcc_now_ns();
        }
    }
    proto_buf_free(&b);
    return rc;
}

/* Publish queued blocks while the in-flight window has room. 0 or a mosquitto error. */
static int publish_queued(broker_target *t)
{
    char topic[BROKER_MAX_TOPIC];
    int rc = 0;
    pthread_mutex_lock(&t->mu);
    while (t->nfl < BROKER_PUB_INFLIGHT && t->qlen) {
        uint32_t idx = (uint32_t)bp_q_pop(t);
        bp_entry *e = &t->e[idx];
        broker_topic_block(topic, sizeof topic, t->u.prefix, e->id);
        int mid = 0;
        rc = mosquitto_publish(t->mq, &mid, topic, (int)e->len, e->pl, 1, true);
        if (rc) {
            bp_q_push(t, idx);
            break;
        }
        t->fl[t->nfl++] = (inflight){mid, idx};
    }
    pthread_mutex_unlock(&t->mu);
    return rc;
}

/* After a lost connection: what was not acknowledged goes back in the queue. */
static void requeue_inflight(broker_target *t)
{
    pthread_mutex_lock(&t->mu);
    for (int i = 0; i < t->nfl; i++)
        bp_q_push(t, t->fl[i].idx);
    t->nfl = 0;
    pthread_mutex_unlock(&t->mu);
    t->meta_mids = 0;
}

/* Publish a sync token and pump until it comes back (or timeout / error). */
static int sync_round(broker_target *t, int timeout_ms)
{
    char topic[BROKER_MAX_TOPIC];
    snprintf(topic, sizeof topic, "%s/sync/%s", t->u.prefix, t->id);
    t->sync_token = fcc_now_ns() ^ ((uint64_t)rand() << 32);
    t->sync_done = 0;
    int rc = mosquitto_publish(t->mq, NULL, topic, 8, &t->sync_token, 1, false);
    if (rc)
        return rc;
    t->meta_mids++;   /* its PUBACK: not a block */
    uint64_t end = fcc_now_ns() + (uint64_t)timeout_ms * 1000000ull;
    while (!t->sync_done && fcc_now_ns() < end && !stopping(t))
        if ((rc = pump(t, 50)))
            return rc;
    return 0;
}

/* Connected (CONNACK 0): learn what the broker holds of ours, queue what it lacks. */
static int reconcile(broker_target *t)
{
    char topic[BROKER_MAX_TOPIC];
    int rc;
    t->st = ST_SYNC_META;
    t->own_meta = 0;
    bp_topic_sub(topic, sizeof topic, t, "meta");
    if ((rc = mosquitto_subscribe(t->mq, NULL, topic, 1)))
        return rc;
    bp_topic_sub(topic, sizeof topic, t, "meta/+");
    if ((rc = mosquitto_subscribe(t->mq, NULL, topic, 1)))
        return rc;
    snprintf(topic, sizeof topic, "%s/sync/%s", t->u.prefix, t->id);
    if ((rc = mosquitto_subscribe(t->mq, NULL, topic, 1)))
        return rc;
    if ((rc = sync_round(t, 5000)))
        return rc;
    if (t->own_meta) {
        /* the broker kept our retained records up to own_seq: requeue what changed since */
        size_t n = 0;
        pthread_mutex_lock(&t->mu);
        for (size_t i = 0; i < t->ne; i++)
            if (t->e[i].seq > t->own_seq) {
                bp_q_push(t, (uint32_t)i);
                n++;
            }
        pthread_mutex_unlock(&t->mu);
        dlog(LOG_INFO, "publish %s: broker holds our blocks up to seq %llu; republishing %zu changed since",
             t->url_text, (unsigned long long)t->own_seq, n);
    } else {
        /* unknown to this broker (or it lost its store): look at what it holds, clear the
         * blocks of our region we do not hold, republish all of ours */
        t->st = ST_SYNC_BLOCKS;
        t->nstale = 0;
        bp_topic_sub(topic, sizeof topic, t, "blocks/+");
        if ((rc = mosquitto_subscribe(t->mq, NULL, topic, 1)))
            return rc;
        if ((rc = sync_round(t, 10000)))
            return rc;
        mosquitto_unsubscribe(t->mq, NULL, topic);
        size_t n = 0;
        pthread_mutex_lock(&t->mu);
        for (size_t i = 0; i < t->ne; i++)
            if (t->e[i].len) {
                bp_q_push(t, (uint32_t)i);
                n++;
            }
        pthread_mutex_unlock(&t->mu);
        for (size_t i = 0; i < t->nstale; i++) {
            broker_topic_block(topic, sizeof topic, t->u.prefix, t->stale[i]);
            if ((rc = mosquitto_publish(t->mq, NULL, topic, 0, NULL, 1, true)))
                return rc;
            t->meta_mids++;
        }
        dlog(LOG_INFO, "publish %s: republishing all %zu blocks; %zu stale retained blocks cleared", t->url_text, n,
             t->nstale);
    }
    t->st = ST_LIVE;
    /* the space's description right away (readers need it); its seq promises only what the
     * broker held already */
    return publish_meta(t, t->own_meta ? t->own_seq : 0);
}

static int connect_once(broker_target *t, char *why, size_t n)
{
    t->mq = mosquitto_new(NULL, true, t);
    if (!t->mq)
        return snprintf(why, n, "out of memory"), -1;
    mosquitto_int_option(t->mq, MOSQ_OPT_PROTOCOL_VERSION, MQTT_PROTOCOL_V311);
    mosquitto_int_option(t->mq, MOSQ_OPT_TCP_NODELAY, 1);
    mosquitto_max_inflight_messages_set(t->mq, BROKER_PUB_INFLIGHT + 64);
    mosquitto_connect_callback_set(t->mq, on_connect);
    mosquitto_publish_callback_set(t->mq, on_publish);
    mosquitto_message_callback_set(t->mq, on_message);
    int rc;
    if (t->u.tls) {
        const char *ca = t->cfg->publish_ca[0] ? t->cfg->publish_ca : t->u.ca[0] ? t->u.ca : NULL;
        rc = ca ? mosquitto_tls_set(t->mq, ca, NULL, NULL, NULL, NULL) : mosquitto_int_option(t->mq, MOSQ_OPT_TLS_USE_OS_CERTS, 1);
        if (rc)
            return snprintf(why, n, "TLS setup: %s", mosq_err(rc)), -1;
    }
    if (t->cfg->publish_user[0] && (rc = mosquitto_username_pw_set(t->mq, t->cfg->publish_user,
                                                                     t->password[0] ? t->password : NULL)))
        return snprintf(why, n, "login: %s", mosq_err(rc)), -1;
    t->connack = -1;
    rc = mosquitto_connect_async(t->mq, t->u.host, t->u.port, 10);
    if (rc)
        return snprintf(why, n, "%s", mosq_err(rc)), -1;
    uint64_t end = fcc_now_ns() + 5000000000ull;
    while (t->connack < 0) {
        if (stopping(t))
            return snprintf(why, n, "stopping"), -1;
        if (fcc_now_ns() >= end)
            return snprintf(why, n, "no CONNACK within 5 s"), -1;
        if ((rc = pump(t, 100)))
            return snprintf(why, n, "%s", mosq_err(rc)), -1;
    }
    if (t->connack)
        return snprintf(why, n, "refused: %s", mosquitto_connack_string(t->connack)), -1;
    return 0;
}

static void drop_connection(broker_target *t)
{
    if (t->mq) {
        mosquitto_disconnect(t->mq);
        mosquitto_destroy(t->mq);
        t->mq = NULL;
    }
    requeue_inflight(t);
    t->st = ST_DOWN;
}

/* Connected: publish until the connection fails or we stop (then up to 2 s to flush). */
static int run_live(broker_target *t)
{
    uint64_t flush_end = 0;
    for (;;) {
        int rc = publish_queued(t);
        if (rc)
            return rc;
        uint64_t seq;
        int done = all_acked(t, &seq);
        uint64_t now = fcc_now_ns();
        if (done && t->meta_mids == 0 && seq > t->meta_seq && now - t->last_meta_ns >= 250000000ull)
            if ((rc = publish_meta(t, seq)))
                return rc;
        if (stopping(t)) {
            if (!flush_end)
                flush_end = now + 2000000000ull;
            if ((done && t->meta_mids == 0 && t->meta_seq == seq) || now >= flush_end)
                return 0;
        }
        int wait = done && seq > t->meta_seq ? 50 : 1000;   /* new records wake us through efd */
        if ((rc = pump(t, stopping(t) ? 20 : wait)))
            return rc;
    }
}

void *bp_target_main(void *arg)
{
    broker_target *t = arg;
    double backoff = 0.5;
    int ever = 0;
    while (!stopping(t)) {
        char why[300];
        t->st = ST_CONNECTING;
        if (connect_once(t, why, sizeof why)) {
            drop_connection(t);
            if (stopping(t))
                break;
            dlog(LOG_WARN, "publish %s: cannot connect: %s; next attempt in %.1f s", t->url_text, why, backoff);
            uint64_t end = fcc_now_ns() + (uint64_t)(backoff * 1e9);
            while (!stopping(t) && fcc_now_ns() < end)
                idle_wait(t, (int)((end - fcc_now_ns()) / 1000000ull) + 1);
            backoff = backoff * 2 > 30 ? 30 : backoff * 2;
            continue;
        }
        backoff = 0.5;
        dlog(LOG_INFO, "publish %s: connected%s (as %s)", t->url_text, ever ? " again" : "", t->id);
        ever = 1;
        int rc = reconcile(t);
        if (!rc)
            rc = run_live(t);
        int lost = rc != 0;
        drop_connection(t);
        if (lost && !stopping(t))
            dlog(LOG_WARN, "publish %s: connection lost (%s); reconnecting", t->url_text, mosq_err(rc));
    }
    return NULL;
}

void bp_target_free(broker_target *t)
{
    if (!t)
        return;
    for (size_t i = 0; i < t->ne; i++)
        free(t->e[i].pl);
    free(t->e);
    free(t->q);
    free(t->stale);
    broker_idmap_free(&t->map);
    if (t->efd >= 0)
        close(t->efd);
    pthread_mutex_destroy(&t->mu);
    free(t);
}

#endif
