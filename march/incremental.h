/* The incremental mesher: flipped points -> dirty blocks -> re-march -> delta.
 *
 * A flip at point p dirties every block holding an anchor a with |a_i - p_i| <= reach (the
 * extractor's dependency reach), so cells owned by neighbour blocks are included. mesher_march
 * re-marches exactly the dirty blocks, compares each result with the held block mesh and
 * emits an update only for blocks whose mesh changed (new revision). After any sequence of
 * updates the union of the held block meshes equals march_full of the grid, bit for bit
 * (with mesher_set_hold: after mesher_flush).
 */
#ifndef FCCMESH_MARCH_INCREMENTAL_H
#define FCCMESH_MARCH_INCREMENTAL_H
#include "mesh/delta.h"
#include "march/extractor.h"

typedef struct mesher mesher;

typedef struct mesher_stats {
    uint64_t marches;        /* mesher_march calls */
    uint64_t blocks_marched; /* total blocks re-marched */
    uint64_t blocks_changed; /* total updates emitted */
    uint64_t blocks_held;    /* re-marches held back as small moves (mesher_set_hold) */
    uint64_t blocks_held_paired; /* of those, held through the pairing of lattice elements */
    uint64_t blocks_unheld;  /* small moves published after all: a neighbour published a vertex they share */
    uint64_t blocks_resized; /* updates whose vertex or triangle count differs from the held mesh */
    double last_ms;          /* wall time of the last mesher_march */
    march_stats cells;       /* extractor counts of the last mesher_march */
} mesher_stats;

mesher *mesher_new(const grid_t *g, const extractor *ex, uint64_t epoch);
/* Re-march dirty blocks on the pool's threads (NULL: the caller's only). The deltas and the
 * store are bit-identical whatever the pool. The pool must outlive its use here. 0 or -1. */
struct task_pool;
int mesher_set_pool(mesher *m, struct task_pool *pool);
void mesher_free(mesher *m);
/* Mark the blocks around each flipped point dirty. */
int mesher_note_flips(mesher *m, const flip_list *flips);
/* Mark every candidate block dirty (after loading a grid). */
int mesher_mark_all(mesher *m);
size_t mesher_dirty_count(const mesher *m);
/* Re-march the dirty blocks; out receives (epoch, seq, changed blocks), sorted by id. seq
 * advances only when the delta holds updates. On -1 (out of memory) out is still a valid
 * delta of the blocks finished before the failure (publish it as usual); the rest stay dirty
 * for the next call. */
int mesher_march(mesher *m, mesh_delta *out);
/* Holding small moves (docs/depth-fusion.md): with tol > 0, a re-marched block whose mesh has
 * the held block's triangles with every vertex within tol key units (per axis) of the held
 * one is not published; the block is remembered as held. tol 0 (the default) publishes every
 * change. The held mesh then stays within tol of the exact one, vertex by vertex. */
void mesher_set_hold(mesher *m, int32_t tol);
/* One placement step (march/fcc/fcc_place.h: 1/FCC_PLACE_STEPS lattice unit) in key units. */
#define MESHER_PLACE_STEP (VKEY_DEN / 40)
size_t mesher_held_count(const mesher *m);
/* Re-march the held blocks (and any dirty ones) and publish them exactly, as mesher_march;
 * afterwards the store is again march_full of the grid, bit for bit. */
int mesher_flush(mesher *m, mesh_delta *out);
const mesh_store *mesher_store(const mesher *m);
const mesher_stats *mesher_get_stats(const mesher *m);
uint64_t mesher_epoch(const mesher *m);
uint64_t mesher_seq(const mesher *m);

#endif
