/* Record cache (see record_cache.h): open addressing on block id, one buffer per coding. */
#include "daemon/record_cache.h"
#include "base/block_hash.h"
#include <stdlib.h>
#include <string.h>

typedef struct rc_entry {
    uint64_t key;                         /* id + 1; 0 = empty; UINT64_MAX = deleted */
    uint64_t revision;
    proto_buf rec[PROTO_CODING_COUNT];    /* n == 0: not encoded yet */
} rc_entry;

struct record_cache {
    rc_entry *e;
    size_t cap, used;   /* used counts live + deleted slots */
    size_t bytes;
};

#define RC_DELETED UINT64_MAX

record_cache *record_cache_new(void) { return calloc(1, sizeof(record_cache)); }

static void entry_free(rc_entry *e)
{
    for (int i = 0; i < PROTO_CODING_COUNT; i++)
        proto_buf_free(&e->rec[i]);
}

void record_cache_free(record_cache *c)
{
    if (!c)
        return;
    for (size_t i = 0; i < c->cap; i++)
        if (c->e[i].key && c->e[i].key != RC_DELETED)
            entry_free(&c->e[i]);
    free(c->e);
    free(c);
}

static rc_entry *find(record_cache *c, block_id id)
{
    if (!c->cap)
        return NULL;
    size_t j = block_hash(id) & (c->cap - 1);
    while (c->e[j].key) {
        if (c->e[j].key == id + 1)
            return &c->e[j];
        j = (j + 1) & (c->cap - 1);
    }
    return NULL;
}

static int grow(record_cache *c)
{
    size_t nc = c->cap ? 2 * c->cap : 256;
    rc_entry *ne = calloc(nc, sizeof *ne);
    if (!ne)
        return -1;
    size_t used = 0;
    for (size_t i = 0; i < c->cap; i++) {
        rc_entry *o = &c->e[i];
        if (!o->key || o->key == RC_DELETED)
            continue;
        size_t j = block_hash(o->key - 1) & (nc - 1);
        while (ne[j].key)
            j = (j + 1) & (nc - 1);
        ne[j] = *o;
        used++;
    }
    free(c->e);
    c->e = ne;
    c->cap = nc;
    c->used = used;
    return 0;
}

static rc_entry *insert(record_cache *c, block_id id)
{
    rc_entry *e = find(c, id);
    if (e)
        return e;
    if (2 * (c->used + 1) > c->cap && grow(c))
        return NULL;
    size_t j = block_hash(id) & (c->cap - 1);
    while (c->e[j].key && c->e[j].key != RC_DELETED)
        j = (j + 1) & (c->cap - 1);
    if (!c->e[j].key)
        c->used++;
    memset(&c->e[j], 0, sizeof c->e[j]);
    c->e[j].key = id + 1;
    return &c->e[j];
}

/* Block id's entry, made if missing, holding revision: an entry of another revision is
 * emptied first (its buffers kept for reuse). NULL out of memory. */
static rc_entry *entry_at(record_cache *c, block_id id, uint64_t revision)
{
    rc_entry *e = insert(c, id);
    if (e && e->revision != revision) {
        for (int i = 0; i < PROTO_CODING_COUNT; i++) {
            c->bytes -= e->rec[i].n;
            e->rec[i].n = 0;
        }
        e->revision = revision;
    }
    return e;
}

const uint8_t *record_cache_get(record_cache *c, block_id id, uint64_t revision, const mesh *m, proto_coding coding,
                                size_t *len, int *err)
{
    *err = 0;
    if ((int)coding < 0 || coding >= PROTO_CODING_COUNT) {
        *err = -PROTO_E_CODEC;
        return NULL;
    }
    rc_entry *e = entry_at(c, id, revision);
    if (!e) {
        *err = -PROTO_E_NOMEM;
        return NULL;
    }
    proto_buf *b = &e->rec[coding];
    if (!b->n) {
        int rc = proto_block_encode(b, id, revision, m && m->nt ? m : NULL, coding);
        if (rc < 0) {
            b->n = 0;
            *err = rc;
            return NULL;
        }
        c->bytes += b->n;
    }
    *len = b->n;
    return b->p;
}

int record_cache_adopt(record_cache *c, block_id id, uint64_t revision, proto_coding coding, proto_buf *rec)
{
    if ((int)coding < 0 || coding >= PROTO_CODING_COUNT)
        return -1;
    rc_entry *e = entry_at(c, id, revision);
    if (!e)
        return -1;
    proto_buf old = e->rec[coding];
    c->bytes -= old.n;
    e->rec[coding] = *rec;
    c->bytes += rec->n;
    proto_buf_free(&old);
    memset(rec, 0, sizeof *rec);
    return 0;
}

void record_cache_drop(record_cache *c, block_id id)
{
    rc_entry *e = find(c, id);
    if (!e)
        return;
    for (int i = 0; i < PROTO_CODING_COUNT; i++)
        c->bytes -= e->rec[i].n;
    entry_free(e);
    memset(e, 0, sizeof *e);
    e->key = RC_DELETED;
}

size_t record_cache_bytes(const record_cache *c) { return c->bytes; }
