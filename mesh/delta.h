/* Block meshes and mesh deltas.
 *
 * The maintained mesh is a set of block meshes: block id -> (revision, canonical mesh over
 * global vertex keys, holding the triangles of the cells anchored in that block). A delta
 * lists replaced blocks; an update with an empty mesh removes the block. Applying is per-block
 * replace guarded by the revision: an update whose revision is not newer than the held one
 * is ignored, so applying the same delta twice changes nothing.
 *
 * epoch names one life of the producer (a restart gives a new epoch); seq numbers its deltas
 * 1, 2, 3, ... within an epoch.
 */
#ifndef FCCMESH_MESH_DELTA_H
#define FCCMESH_MESH_DELTA_H
#include <stddef.h>
#include <stdint.h>
#include "grid/grid.h"
#include "mesh/mesh.h"

typedef struct block_update {
    block_id id;
    uint64_t revision;
    mesh m;            /* m.nt == 0: the block is removed */
    /* the mesh m replaces at its producer (the mesher: its store's, shared), at base_revision;
     * empty when unknown or none. What diff records are coded against (proto.h); freed with
     * the update. */
    mesh base;
    uint64_t base_revision;
} block_update;

typedef struct mesh_delta {
    uint64_t epoch, seq;
    block_update *u;   /* sorted by id */
    size_t n, cap;
} mesh_delta;

void mesh_delta_free(mesh_delta *d);   /* frees the updates' meshes too */
void mesh_delta_clear(mesh_delta *d);
/* Append an update; the delta takes ownership of m. */
int mesh_delta_push(mesh_delta *d, block_id id, uint64_t revision, mesh *m);

typedef struct mesh_store mesh_store;

mesh_store *mesh_store_new(void);
void mesh_store_free(mesh_store *s);
void mesh_store_clear(mesh_store *s);
/* Apply a delta (copies the meshes). Returns the number of blocks changed, -1 on OOM. */
int mesh_store_apply(mesh_store *s, const mesh_delta *d);
/* Apply one update, taking ownership of m when it returns 1 (changed); else m is untouched. */
int mesh_store_put(mesh_store *s, block_id id, uint64_t revision, mesh *m);
/* mesh_store_put, and aux (an allocation of the caller's, or NULL) travels with the block's
 * mesh: taken when it returns 1, freed with free() when the mesh is replaced or the store
 * cleared. The mesher keeps each published block's vertex order there. */
int mesh_store_put_aux(mesh_store *s, block_id id, uint64_t revision, mesh *m, void *aux);
/* mesh_store_put_aux that hands the replaced mesh and its revision to *old (an empty mesh and 0
 * if none) instead of freeing it; *old is untouched unless it returns 1. */
int mesh_store_swap(mesh_store *s, block_id id, uint64_t revision, mesh *m, void *aux, mesh *old, uint64_t *old_rev);
void *mesh_store_aux(const mesh_store *s, block_id id);   /* NULL: none, or no such block */
/* Lookup: NULL if the block has no mesh. */
const mesh *mesh_store_find(const mesh_store *s, block_id id, uint64_t *revision);
size_t mesh_store_count(const mesh_store *s);            /* non-empty blocks */
size_t mesh_store_ids(const mesh_store *s);              /* blocks ever held, removed ones included */
/* i-th block in id order, 0 <= i < count */
const mesh *mesh_store_at(const mesh_store *s, size_t i, block_id *id, uint64_t *revision);
uint64_t mesh_store_triangles(const mesh_store *s);
size_t mesh_store_bytes(const mesh_store *s);
/* Canonical union of all block meshes. */
int mesh_store_union(const mesh_store *s, mesh *out);
/* A delta that rebuilds s from nothing (every block, current revision). */
int mesh_store_snapshot(const mesh_store *s, mesh_delta *out);

#endif
