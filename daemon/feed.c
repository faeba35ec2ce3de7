/* The feed (see feed.h). */
#include "daemon/feed.h"
#include <stdlib.h>
#include <string.h>
#include "daemon/record_cache.h"

struct feed {
    uint64_t epoch, seq;
    mesh_store *store;
    record_cache *cache;
    block_id *ids;                         /* the current delta's changed blocks */
    size_t idcap;
    const pub_delta *cur;                  /* the delta being fanned out, or NULL */
    int frame_state[PROTO_CODING_COUNT];   /* 0 not built, 1 built, -1 cannot be one message */
    pub_frame *frame[PROTO_CODING_COUNT];
    /* the current delta's diff records that name a base (aligned with ids; n == 0: none):
     * they fit its live DELTA only, so the record cache never holds them */
    proto_buf *diff;
    size_t diffcap, ndiff;
    uint64_t diff_records;                 /* such records put into DELTA frames, total */
};

pub_frame *pub_frame_ref(pub_frame *f)
{
    f->refs++;
    return f;
}

void pub_frame_unref(pub_frame *f)
{
    if (f && --f->refs == 0) {
        proto_buf_free(&f->buf);
        free(f);
    }
}

feed *feed_new(uint64_t epoch, uint64_t start_seq)
{
    feed *f = calloc(1, sizeof *f);
    if (!f)
        return NULL;
    f->store = mesh_store_new();
    f->cache = record_cache_new();
    if (!f->store || !f->cache) {
        feed_free(f);
        return NULL;
    }
    f->epoch = epoch;
    f->seq = start_seq;
    return f;
}

void feed_free(feed *f)
{
    if (!f)
        return;
    feed_end_delta(f);
    mesh_store_free(f->store);
    record_cache_free(f->cache);
    free(f->ids);
    free(f->diff);
    free(f);
}

int feed_apply(feed *f, mesh_delta *d, uint64_t t_in_ns, pub_delta *pd, proto_buf *const pre[PROTO_CODING_COUNT])
{
    feed_end_delta(f);
    if (d->n > f->idcap) {
        block_id *ni = realloc(f->ids, d->n * sizeof *ni);
        if (!ni) {
            mesh_delta_free(d);
            return -1;
        }
        f->ids = ni;
        f->idcap = d->n;
    }
    proto_buf *dpre = pre[PROTO_CODING_DIFF];
    int keep_diffs = dpre != NULL;
    if (dpre && d->n > f->diffcap) {
        proto_buf *nd = realloc(f->diff, d->n * sizeof *nd);
        if (nd) {
            f->diff = nd;
            f->diffcap = d->n;
        } else {
            keep_diffs = 0; /* the DELTA in diff then holds self-contained records */
        }
    }
    size_t k = 0;
    for (size_t i = 0; i < d->n; i++) {
        block_update *u = &d->u[i];
        uint64_t held = 0, base = 0;
        const int has_diff = dpre && dpre[i].n;
        if (has_diff && !mesh_store_find(f->store, u->id, &held))
            held = 0;
        int rc = mesh_store_put(f->store, u->id, u->revision, &u->m);
        if (rc < 0) {
            mesh_delta_free(d);
            return -1; /* (the diff records kept so far go with the next feed_end_delta) */
        }
        if (rc != 1)
            continue;
        /* a diff naming a base goes only into this DELTA, and only if it names the revision
         * the feed held (what every session at base_seq holds); never into the record cache,
         * whose records snapshots and catch-up send to anyone */
        proto_buf live = {0};
        if (has_diff && (proto_block_base(dpre[i].p, dpre[i].n, &base) || base)) {
            if (keep_diffs && base && base == held)
                live = dpre[i];             /* moved */
            else
                proto_buf_free(&dpre[i]);   /* the frame takes the self-contained record */
            memset(&dpre[i], 0, sizeof dpre[i]);
        }
        if (keep_diffs)
            f->diff[k] = live;
        f->ids[k++] = u->id;
        if (keep_diffs)
            f->ndiff = k;
        if (!mesh_store_find(f->store, u->id, NULL))
            record_cache_drop(f->cache, u->id);
        else
            for (int c = 0; c < PROTO_CODING_COUNT; c++)
                if (pre[c] && pre[c][i].n) /* out of memory adopting: encoded again on demand */
                    (void)record_cache_adopt(f->cache, u->id, u->revision, (proto_coding)c, &pre[c][i]);
    }
    *pd = (pub_delta){.epoch = f->epoch, .base_seq = f->seq, .seq = d->seq, .ids = f->ids, .n = k,
                      .t_in_ns = t_in_ns, .f = f};
    if (d->seq > f->seq)
        f->seq = d->seq;
    mesh_delta_free(d);
    f->cur = pd;
    return 0;
}

void feed_end_delta(feed *f)
{
    for (int c = 0; c < PROTO_CODING_COUNT; c++) {
        f->frame_state[c] = 0;
        pub_frame_unref(f->frame[c]);
        f->frame[c] = NULL;
    }
    for (size_t i = 0; i < f->ndiff; i++)
        proto_buf_free(&f->diff[i]);
    f->ndiff = 0;
    f->cur = NULL;
}

const mesh_store *feed_store(const feed *f) { return f->store; }
uint64_t feed_epoch(const feed *f) { return f->epoch; }
uint64_t feed_seq(const feed *f) { return f->seq; }
uint64_t feed_diff_records(const feed *f) { return f->diff_records; }

const uint8_t *feed_record(feed *f, block_id id, proto_coding coding, size_t *len, int *err)
{
    uint64_t rev;
    const mesh *m = mesh_store_find(f->store, id, &rev);
    return record_cache_get(f->cache, id, rev, m, coding, len, err);
}

/* Encode pd's DELTA message straight into a new shared frame. NULL if it cannot be one. */
static pub_frame *build_delta(feed *f, const pub_delta *pd, proto_coding coding)
{
    pub_frame *x = calloc(1, sizeof *x);
    if (!x)
        return NULL;
    proto_buf *b = &x->buf;
    proto_mark mk;
    int rc = proto_begin_delta(b, &mk, 0, pd->epoch, pd->base_seq, pd->seq);
    for (size_t i = 0; rc >= 0 && i < pd->n; i++) {
        size_t rl;
        int err;
        if (coding == PROTO_CODING_DIFF && i < f->ndiff && f->diff[i].n) { /* against the block at base_seq */
            rc = proto_append_record(b, &mk, f->diff[i].p, f->diff[i].n);
            f->diff_records += rc >= 0;
            continue;
        }
        const uint8_t *rec = feed_record(f, pd->ids[i], coding, &rl, &err);
        rc = rec ? proto_append_record(b, &mk, rec, rl) : err;
    }
    if (rc >= 0)
        rc = proto_finish(b, &mk);
    if (rc < 0) {
        proto_buf_free(b);
        free(x);
        return NULL;
    }
    x->refs = 1;
    x->data = b->p;
    x->len = b->n;
    return x;
}

pub_frame *feed_delta_frame(const pub_delta *pd, proto_coding coding)
{
    feed *f = pd->f;
    if ((int)coding < 0 || coding >= PROTO_CODING_COUNT || f->cur != pd)
        return NULL;
    if (f->frame_state[coding] == 0) {
        f->frame[coding] = build_delta(f, pd, coding);
        f->frame_state[coding] = f->frame[coding] ? 1 : -1;
    }
    return f->frame[coding];
}
