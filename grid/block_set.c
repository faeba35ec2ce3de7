/* Open-addressing set of block ids (see block_set.h). */
#include "grid/block_set.h"
#include "base/block_hash.h"
#include <stdlib.h>
#include <string.h>

static void insert_raw(uint64_t *slot, size_t cap, uint64_t v)
{
    size_t j = block_hash(v - 1) & (cap - 1);
    while (slot[j])
        j = (j + 1) & (cap - 1);
    slot[j] = v;
}

int block_set_add(block_set *s, block_id id)
{
    if (block_set_has(s, id))
        return 0;
    if (2 * (s->n + 1) > s->cap) {
        size_t nc = s->cap ? 2 * s->cap : 64;
        uint64_t *ns = calloc(nc, sizeof *ns);
        if (!ns)
            return -1;
        for (size_t i = 0; i < s->cap; i++)
            if (s->slot[i])
                insert_raw(ns, nc, s->slot[i]);
        free(s->slot);
        s->slot = ns;
        s->cap = nc;
    }
    insert_raw(s->slot, s->cap, id + 1);
    s->n++;
    return 1;
}

int block_set_has(const block_set *s, block_id id)
{
    if (!s->n)
        return 0;
    size_t j = block_hash(id) & (s->cap - 1);
    while (s->slot[j]) {
        if (s->slot[j] == id + 1)
            return 1;
        j = (j + 1) & (s->cap - 1);
    }
    return 0;
}

int block_set_remove(block_set *s, block_id id)
{
    if (!s->n)
        return 0;
    size_t mask = s->cap - 1, j = block_hash(id) & mask;
    while (s->slot[j] && s->slot[j] != id + 1)
        j = (j + 1) & mask;
    if (!s->slot[j])
        return 0;
    /* backward-shift deletion: move later members of the probe run into the hole when their
     * home slot does not lie (cyclically) between the hole and them */
    size_t hole = j;
    for (size_t k = (j + 1) & mask; s->slot[k]; k = (k + 1) & mask) {
        size_t home = block_hash(s->slot[k] - 1) & mask;
        int stays = hole <= k ? (hole < home && home <= k) : (hole < home || home <= k);
        if (!stays) {
            s->slot[hole] = s->slot[k];
            hole = k;
        }
    }
    s->slot[hole] = 0;
    s->n--;
    return 1;
}

void block_set_clear(block_set *s)
{
    if (s->slot)
        memset(s->slot, 0, s->cap * sizeof *s->slot);
    s->n = 0;
}

void block_set_free(block_set *s)
{
    free(s->slot);
    memset(s, 0, sizeof *s);
}

static int cmp_u64(const void *a, const void *b)
{
    uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
    return x < y ? -1 : x > y;
}

size_t block_set_take_sorted(block_set *s, block_id *out, size_t max)
{
    if (!s->n || !max)
        return 0;
    block_id *all = malloc(s->n * sizeof *all);
    size_t k = 0;
    if (!all) {
        /* no memory for sorting: hand out in slot order (still valid ids) */
        for (size_t i = 0; i < s->cap && k < max; i++)
            if (s->slot[i])
                out[k++] = s->slot[i] - 1;
        qsort(out, k, sizeof *out, cmp_u64);
    } else {
        for (size_t i = 0; i < s->cap; i++)
            if (s->slot[i])
                all[k++] = s->slot[i] - 1;
        qsort(all, k, sizeof *all, cmp_u64);
        if (k > max)
            k = max;
        memcpy(out, all, k * sizeof *out);
        free(all);
    }
    if (k == s->n) {
        /* emptied: a table far larger than what it held (a mark-all once, a few dirty
         * blocks a frame since) is swapped for a small empty one, so that neither this scan
         * nor the clear costs the grid's size every time. It keeps room for the k ids taken
         * (4k slots), so adding them back (a caller that could not use them) never allocates. */
        size_t nc = 64;
        while (nc < 4 * k)
            nc *= 2;
        uint64_t *small = nc * 4 <= s->cap ? calloc(nc, sizeof *small) : NULL;
        if (small) {
            free(s->slot);
            s->slot = small;
            s->cap = nc;
            s->n = 0;
        } else
            block_set_clear(s);
        return k;
    }
    /* rebuild without the taken ids */
    uint64_t *old = s->slot;
    size_t cap = s->cap;
    s->slot = calloc(cap, sizeof *s->slot);
    if (!s->slot) {
        s->slot = old;  /* keep everything; the caller re-sends current state, harmless */
        return k;
    }
    s->n = 0;
    for (size_t i = 0; i < cap; i++) {
        if (!old[i])
            continue;
        block_id id = old[i] - 1;
        if (bsearch(&id, out, k, sizeof *out, cmp_u64))
            continue;
        insert_raw(s->slot, cap, old[i]);
        s->n++;
    }
    free(old);
    return k;
}

size_t block_set_bytes(const block_set *s) { return s->cap * sizeof *s->slot; }

int block_set_next(const block_set *s, size_t *pos, block_id *id)
{
    for (size_t i = *pos; i < s->cap; i++)
        if (s->slot[i]) {
            *id = s->slot[i] - 1;
            *pos = i + 1;
            return 1;
        }
    *pos = s->cap;
    return 0;
}
