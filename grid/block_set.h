/* A set of block ids (open addressing, linear probing): the mesher's dirty blocks, a slow
 * client's pending blocks.
 * Memory is bounded by the number of distinct ids ever held at once, i.e. by the number of
 * blocks, however many deltas touch them.
 */
#ifndef FCCMESH_GRID_BLOCK_SET_H
#define FCCMESH_GRID_BLOCK_SET_H
#include <stddef.h>
#include "grid/grid.h"

typedef struct block_set {
    uint64_t *slot;     /* 0 = empty, else id + 1 (ids never reach UINT64_MAX) */
    size_t cap, n;
} block_set;

int block_set_add(block_set *s, block_id id);        /* 1 added, 0 present, -1 OOM */
int block_set_has(const block_set *s, block_id id);
int block_set_remove(block_set *s, block_id id);     /* 1 removed, 0 absent */
void block_set_clear(block_set *s);
void block_set_free(block_set *s);
/* Walk the ids in slot order without removing them: start with *pos = 0; 1 and the next id
 * while there is one, then 0. The set must not change during the walk. */
int block_set_next(const block_set *s, size_t *pos, block_id *id);
/* Remove and return up to max ids, smallest first, into out (sorted ascending). */
size_t block_set_take_sorted(block_set *s, block_id *out, size_t max);
size_t block_set_bytes(const block_set *s);

#endif
