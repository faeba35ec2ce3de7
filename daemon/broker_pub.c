/* fccmeshd --publish (see broker_pub.h and docs/broker.md). */
#include "base/clock.h"
#include "base/err.h"
#include "daemon/broker_int.h"
#include <errno.h>
#include <math.h>
#include <poll.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/eventfd.h>
#include <time.h>
#include <unistd.h>
#include "daemon/daemon.h"
#include "proto/broker.h"
#ifdef FCCMESH_HAVE_MOSQUITTO
#include <mosquitto.h>
#endif

/* ---- ownership ---- */


int broker_set_owns(const broker_set *b, block_id id) { return broker_region_owns(b->has_region, b->region, &b->xf, id); }

#ifdef FCCMESH_HAVE_MOSQUITTO

static pthread_once_t lib_once = PTHREAD_ONCE_INIT;
static void lib_init(void) { mosquitto_lib_init(); }

static void default_id(const daemon_config *cfg, char *out, size_t n)
{
    char host[64] = "fccmeshd";
    gethostname(host, sizeof host - 1);
    host[sizeof host - 1] = 0;
    for (char *c = host; *c; c++)
        if (!((*c >= 'a' && *c <= 'z') || (*c >= 'A' && *c <= 'Z') || (*c >= '0' && *c <= '9') || *c == '-' || *c == '_'))
            *c = '_';
    if (!host[0])
        snprintf(host, sizeof host, "fccmeshd");
    if (!cfg->has_region) {
        snprintf(out, n, "%.40s", host);
        return;
    }
    uint64_t h = 1469598103934665603ull;   /* FNV-1a over the region's bytes */
    const unsigned char *p = (const unsigned char *)cfg->region;
    for (size_t i = 0; i < sizeof cfg->region; i++)
        h = (h ^ p[i]) * 1099511628211ull;
    snprintf(out, n, "%.40s-r%08llx", host, (unsigned long long)(h & 0xffffffffu));
}

broker_set *broker_set_start(const daemon_config *cfg, const proto_welcome *meta, proto_coding coding, char *err,
                             size_t errlen)
{
    if (errlen)
        err[0] = 0;
    if (!cfg->n_publish)
        return NULL;
    pthread_once(&lib_once, lib_init);
    broker_set *b = calloc(1, sizeof *b);
    if (!b)
        return fcc_err(err, errlen, "out of memory"), NULL;
    b->has_region = cfg->has_region;
    memcpy(b->region, cfg->region, sizeof b->region);
    b->xf = meta->xf;
    b->coding = coding;
    char password[256] = "";
    if (cfg->publish_password_file[0] && broker_read_password(cfg->publish_password_file, password, sizeof password, err, errlen)) {
        free(b);
        return NULL;
    }
    for (int i = 0; i < cfg->n_publish; i++) {
        broker_target *t = calloc(1, sizeof *t);
        if (!t) {
            fcc_err(err, errlen, "out of memory");
            broker_set_stop(b);
            return NULL;
        }
        pthread_mutex_init(&t->mu, NULL);
        t->efd = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
        snprintf(t->url_text, sizeof t->url_text, "%s", cfg->publish[i]);
        if (broker_url_parse(cfg->publish[i], &t->u, err, errlen) || t->efd < 0) {
            if (t->efd < 0)
                fcc_err(err, errlen, "eventfd: %s", strerror(errno));
            bp_target_free(t);
            broker_set_stop(b);
            return NULL;
        }
        /* a password in the URL's query is not used by the daemon; its flag is */
        memcpy(t->password, password, sizeof password);
        if (cfg->publish_id[0])
            snprintf(t->id, sizeof t->id, "%s", cfg->publish_id);
        else
            default_id(cfg, t->id, sizeof t->id);
        t->cfg = cfg;
        t->meta = *meta;
        t->meta.coding = (uint8_t)coding;
        if (pthread_create(&t->thread, NULL, bp_target_main, t)) {
            fcc_err(err, errlen, "cannot start the publish thread");
            bp_target_free(t);
            broker_set_stop(b);
            return NULL;
        }
        b->t[b->n++] = t;
    }
    return b;
}

void broker_set_on_delta(const pub_delta *pd, void *ud)
{
    broker_set *b = ud;
    if (!b)
        return;
    for (size_t i = 0; i < pd->n; i++) {
        block_id id = pd->ids[i];
        if (!broker_set_owns(b, id))
            continue;
        const int removal = !mesh_store_find(feed_store(pd->f), id, NULL);
        b->frame.n = 0;
        if (!removal) {
            size_t rl;
            int err;
            const uint8_t *rec = feed_record(pd->f, id, b->coding, &rl, &err);   /* the record cache */
            if (!rec || broker_block_payload(&b->frame, pd->epoch, pd->seq, rec, rl) < 0) {
                dlog(LOG_ERROR, "publish: cannot encode block %016llx: %s", (unsigned long long)id,
                     proto_strerror(rec ? -PROTO_E_LIMIT : err));
                continue;
            }
        }
        for (int k = 0; k < b->n; k++)
            if (bp_target_put(b->t[k], id, removal ? NULL : b->frame.p, removal ? 0 : b->frame.n, pd->seq))
                dlog(LOG_ERROR, "publish: out of memory queueing block %016llx", (unsigned long long)id);
    }
    for (int k = 0; k < b->n; k++) {
        pthread_mutex_lock(&b->t[k]->mu);
        if (pd->seq > b->t[k]->latest_seq)
            b->t[k]->latest_seq = pd->seq;
        pthread_mutex_unlock(&b->t[k]->mu);
        bp_wake(b->t[k]);
    }
}

void broker_set_stop(broker_set *b)
{
    if (!b)
        return;
    for (int k = 0; k < b->n; k++) {
        atomic_store(&b->t[k]->quit, 1);
        bp_wake(b->t[k]);
    }
    for (int k = 0; k < b->n; k++) {
        pthread_join(b->t[k]->thread, NULL);
        bp_target_free(b->t[k]);
    }
    proto_buf_free(&b->frame);
    free(b);
}

#else /* no libmosquitto */

broker_set *broker_set_start(const daemon_config *cfg, const proto_welcome *meta, proto_coding coding, char *err,
                             size_t errlen)
{
    (void)meta;
    (void)coding;
    if (errlen)
        err[0] = 0;
    if (!cfg->n_publish)
        return NULL;
    fcc_err(err, errlen, "--publish %s: MQTT support is not built in (build with libmosquitto-dev installed)",
         cfg->publish[0]);
    return NULL;
}

void broker_set_on_delta(const pub_delta *pd, void *ud)
{
    (void)pd;
    (void)ud;
}

void broker_set_stop(broker_set *b) { free(b); }

#endif

broker_set *broker_daemon_start(fccmeshd *d, char *err, size_t errlen)
{
    proto_welcome w;
    memset(&w, 0, sizeof w);
    w.version = PROTO_VERSION;
    w.lattice = (uint8_t)d->ex->lattice;
    w.block_log2 = GRID_B_LOG2;
    w.vkey_den = VKEY_DEN;
    w.epoch = d->epoch;
    w.xf = *grid_xf(d->grid);
    snprintf(w.method, sizeof w.method, "%s", d->ex->name);
    snprintf(w.units, sizeof w.units, "m");
    broker_set *b = broker_set_start(&d->cfg, &w, PROTO_CODING_MESHOPT, err, errlen);
    if (b)
        publisher_set_observer(d->pub, broker_set_on_delta, b);
    return b;
}
