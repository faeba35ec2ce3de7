/* Sparse occupancy grid: cube-aligned blocks of GRID_B^3 integer positions in a hash map,
 * created on first touch. Each position holds a clamped fixed-point log-odds (int8,
 * GRID_LOGODDS_ONE units per nat); a position is occupied iff its log-odds > 0. Untouched
 * positions read 0 (unknown = background). On fcc only positions with x+y+z even are lattice
 * points; writes to other positions are refused (-1).
 *
 * Updates report the points whose occupied bit flipped into a flip_list (may be NULL).
 * Block ids pack the signed block coordinates, 21 bits each, into a uint64 (the id space used
 * on the wire and by brokers). Not thread-safe: one writer, or readers with no writer.
 */
#ifndef FCCMESH_GRID_GRID_H
#define FCCMESH_GRID_GRID_H
#include <stddef.h>
#include <stdint.h>
#include "grid/lattice.h"

#define GRID_B_LOG2 4
#define GRID_B (1 << GRID_B_LOG2)         /* block edge, in integer positions */
#define GRID_B_VOL (GRID_B * GRID_B * GRID_B)
#define GRID_LOGODDS_ONE 16               /* fixed-point units per nat */
#define GRID_COORD_LIMIT (1 << 21)        /* |coordinate| < this: vertex keys (x840) stay int32 */

typedef uint64_t block_id;

typedef struct ipt3 { int32_t x, y, z; } ipt3;

typedef struct flip_list {
    ipt3 *p;          /* flipped points, in update order (a point may appear twice) */
    size_t n, cap;
} flip_list;

typedef struct grid_block {
    int32_t b[3];          /* block coordinates: positions b*GRID_B .. b*GRID_B+GRID_B-1 */
    block_id id;
    uint32_t n_occupied;   /* positions with log-odds > 0 */
    int8_t v[GRID_B_VOL];  /* log-odds, index ((z*GRID_B)+y)*GRID_B+x (local coords) */
} grid_block;

typedef struct grid grid_t;

grid_t *grid_new(lattice_kind kind, const lattice_xf *xf);
void grid_free(grid_t *g);
grid_t *grid_clone(const grid_t *g);
void grid_clear(grid_t *g);

lattice_kind grid_lattice(const grid_t *g);
const lattice_xf *grid_xf(const grid_t *g);
void grid_set_xf(grid_t *g, const lattice_xf *xf);
/* Clamp range of the log-odds (default -64..64, i.e. -4..4 nats). */
void grid_set_clamp(grid_t *g, int8_t lo, int8_t hi);
void grid_get_clamp(const grid_t *g, int8_t *lo, int8_t *hi);

int8_t grid_get(const grid_t *g, int x, int y, int z);
static inline int grid_occupied(const grid_t *g, int x, int y, int z) { return grid_get(g, x, y, z) > 0; }

/* Set / add (clamped). Return 1 if the occupied bit flipped, 0 if not, -1 if (x,y,z) is not a
 * lattice point or out of range, -2 on allocation failure. A flip is appended to flips. */
int grid_set(grid_t *g, int x, int y, int z, int8_t v, flip_list *flips);
int grid_add(grid_t *g, int x, int y, int z, int delta, flip_list *flips);

/* Blocks: lookup, create, dense iteration (index order is creation order). */
static inline int grid_floor_div(int a) { return a >= 0 ? a >> GRID_B_LOG2 : -((-a + GRID_B - 1) >> GRID_B_LOG2); }
block_id block_id_pack(int bx, int by, int bz);
void block_id_unpack(block_id id, int b[3]);
const grid_block *grid_find_block(const grid_t *g, int bx, int by, int bz);
grid_block *grid_get_block(grid_t *g, int bx, int by, int bz); /* creates; NULL on OOM */
size_t grid_block_count(const grid_t *g);
const grid_block *grid_block_at(const grid_t *g, size_t i);
grid_block *grid_block_at_mut(grid_t *g, size_t i);
/* Recount n_occupied of a block after writing its v[] directly. */
void grid_block_recount(grid_block *b);

/* Occupancy of the box [lo, lo+dim) into occ (x fastest): 1 occupied, 0 not. Reads block by
 * block; the workhorse of the extractors. */
void grid_gather(const grid_t *g, const int lo[3], const int dim[3], uint8_t *occ);

/* Bounding box of the blocks holding occupied positions, in positions: [lo, hi). Returns 0 if
 * there are none. */
int grid_occupied_bounds(const grid_t *g, int lo[3], int hi[3]);
uint64_t grid_count_occupied(const grid_t *g);
size_t grid_bytes(const grid_t *g);   /* memory held */

int flip_list_push(flip_list *f, int x, int y, int z);
void flip_list_clear(flip_list *f);
void flip_list_free(flip_list *f);

#endif
