/* Publisher (see publisher.h). */
#include "daemon/publisher.h"
#include <errno.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include <sys/eventfd.h>
#include <unistd.h>

typedef struct inbox_item {
    mesh_delta d;
    uint64_t t_in_ns;
} inbox_item;

struct publisher {
    pthread_mutex_t mu;
    pthread_cond_t room;
    inbox_item *box;
    int cap, head, len;
    int shut;
    int efd;
    /* network thread only */
    uint64_t epoch, seq;
    mesh_store *store;
    record_cache *cache;
    block_id *ids;
    size_t idcap;
    proto_buf frame[PROTO_CODING_COUNT];
    int frame_state[PROTO_CODING_COUNT];   /* 0 not built, 1 built, -1 too large */
    pub_frame *shared[PROTO_CODING_COUNT]; /* the built frame as a shared buffer, or NULL */
    const pub_delta *cur;
    pub_fanout_fn obs;   /* issue 16: publisher_set_observer */
    void *obs_ud;
};

publisher *publisher_new(uint64_t epoch, uint64_t start_seq, int inbox_capacity)
{
    publisher *p = calloc(1, sizeof *p);
    if (!p)
        return NULL;
    p->cap = inbox_capacity > 0 ? inbox_capacity : 4;
    p->box = calloc((size_t)p->cap, sizeof *p->box);
    p->store = mesh_store_new();
    p->cache = record_cache_new();
    p->efd = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
    if (!p->box || !p->store || !p->cache || p->efd < 0) {
        if (p->efd >= 0)
            close(p->efd);
        free(p->box);
        mesh_store_free(p->store);
        record_cache_free(p->cache);
        free(p);
        return NULL;
    }
    pthread_mutex_init(&p->mu, NULL);
    pthread_cond_init(&p->room, NULL);
    p->epoch = epoch;
    p->seq = start_seq;
    return p;
}

void publisher_free(publisher *p)
{
    if (!p)
        return;
    for (int i = 0; i < p->len; i++)
        mesh_delta_free(&p->box[(p->head + i) % p->cap].d);
    free(p->box);
    close(p->efd);
    mesh_store_free(p->store);
    record_cache_free(p->cache);
    free(p->ids);
    for (int i = 0; i < PROTO_CODING_COUNT; i++) {
        proto_buf_free(&p->frame[i]);
        pub_frame_unref(p->shared[i]);
    }
    pthread_mutex_destroy(&p->mu);
    pthread_cond_destroy(&p->room);
    free(p);
}

int publisher_wake_fd(const publisher *p) { return p->efd; }

int publisher_post(publisher *p, mesh_delta *d, uint64_t t_in_ns)
{
    pthread_mutex_lock(&p->mu);
    while (p->len == p->cap && !p->shut)
        pthread_cond_wait(&p->room, &p->mu);
    if (p->shut) {
        pthread_mutex_unlock(&p->mu);
        mesh_delta_free(d);
        return -1;
    }
    inbox_item *it = &p->box[(p->head + p->len) % p->cap];
    it->d = *d;
    it->t_in_ns = t_in_ns;
    memset(d, 0, sizeof *d);
    p->len++;
    pthread_mutex_unlock(&p->mu);
    uint64_t one = 1;
    ssize_t w = write(p->efd, &one, sizeof one);
    (void)w;
    return 0;
}

void publisher_shut(publisher *p)
{
    pthread_mutex_lock(&p->mu);
    p->shut = 1;
    pthread_cond_broadcast(&p->room);
    pthread_mutex_unlock(&p->mu);
}

static int take(publisher *p, inbox_item *out)
{
    pthread_mutex_lock(&p->mu);
    int got = 0;
    if (p->len) {
        *out = p->box[p->head];
        p->head = (p->head + 1) % p->cap;
        p->len--;
        got = 1;
        pthread_cond_signal(&p->room);
    }
    pthread_mutex_unlock(&p->mu);
    return got;
}

int publisher_drain(publisher *p, pub_fanout_fn fan, void *ud)
{
    uint64_t cnt;
    ssize_t r = read(p->efd, &cnt, sizeof cnt);
    (void)r;
    int applied = 0;
    inbox_item it;
    while (take(p, &it)) {
        mesh_delta *d = &it.d;
        if (d->n > p->idcap) {
            block_id *ni = realloc(p->ids, d->n * sizeof *ni);
            if (!ni) {
                mesh_delta_free(d);
                return -1;
            }
            p->ids = ni;
            p->idcap = d->n;
        }
        size_t k = 0;
        for (size_t i = 0; i < d->n; i++) {
            block_update *u = &d->u[i];
            int rc = mesh_store_put(p->store, u->id, u->revision, &u->m);
            if (rc < 0) {
                mesh_delta_free(d);
                return -1;
            }
            if (rc == 1) {
                p->ids[k++] = u->id;
                if (!mesh_store_find(p->store, u->id, NULL))
                    record_cache_drop(p->cache, u->id);
            }
        }
        pub_delta pd = {.epoch = p->epoch, .base_seq = p->seq, .seq = d->seq, .ids = p->ids, .n = k,
                        .t_in_ns = it.t_in_ns, .pub = p};
        if (d->seq > p->seq)
            p->seq = d->seq;
        mesh_delta_free(d);
        for (int c = 0; c < PROTO_CODING_COUNT; c++) {
            p->frame_state[c] = 0;
            pub_frame_unref(p->shared[c]);
            p->shared[c] = NULL;
        }
        p->cur = &pd;
        fan(&pd, ud);
        if (p->obs) /* issue 16: the broker publisher */
            p->obs(&pd, p->obs_ud);
        p->cur = NULL;
        applied++;
    }
    return applied;
}

const uint8_t *publisher_record(publisher *p, block_id id, proto_coding coding, size_t *len, int *err)
{
    uint64_t rev;
    const mesh *m = mesh_store_find(p->store, id, &rev);
    return record_cache_get(p->cache, id, rev, m, coding, len, err);
}

const uint8_t *pub_delta_frame(const pub_delta *pd, proto_coding coding, size_t *len)
{
    publisher *p = pd->pub;
    if ((int)coding < 0 || coding >= PROTO_CODING_COUNT || p->cur != pd)
        return NULL;
    if (p->frame_state[coding] == 0) {
        proto_buf *b = &p->frame[coding];
        b->n = 0;
        proto_mark mk;
        int rc = proto_begin_delta(b, &mk, 0, pd->epoch, pd->base_seq, pd->seq);
        for (size_t i = 0; rc >= 0 && i < pd->n; i++) {
            size_t rl;
            int err;
            const uint8_t *rec = publisher_record(p, pd->ids[i], coding, &rl, &err);
            rc = rec ? proto_append_record(b, &mk, rec, rl) : err;
        }
        if (rc >= 0)
            rc = proto_finish(b, &mk);
        p->frame_state[coding] = rc >= 0 ? 1 : -1;
    }
    if (p->frame_state[coding] != 1)
        return NULL;
    *len = p->frame[coding].n;
    return p->frame[coding].p;
}

pub_frame *pub_delta_shared(const pub_delta *pd, proto_coding coding)
{
    size_t len;
    const uint8_t *f = pub_delta_frame(pd, coding, &len);
    if (!f)
        return NULL;
    publisher *p = pd->pub;
    if (!p->shared[coding]) {
        pub_frame *x = malloc(sizeof *x + len);
        if (!x)
            return NULL;
        x->refs = 1;
        x->len = len;
        memcpy(x->data, f, len);
        p->shared[coding] = x;
    }
    return p->shared[coding];
}

pub_frame *pub_frame_ref(pub_frame *f)
{
    f->refs++;
    return f;
}

void pub_frame_unref(pub_frame *f)
{
    if (f && --f->refs == 0)
        free(f);
}

void publisher_set_observer(publisher *p, pub_fanout_fn obs, void *ud)
{
    p->obs = obs;
    p->obs_ud = ud;
}

const mesh_store *publisher_store(const publisher *p) { return p->store; }
record_cache *publisher_cache(publisher *p) { return p->cache; }
uint64_t publisher_epoch(const publisher *p) { return p->epoch; }
uint64_t publisher_seq(const publisher *p) { return p->seq; }
