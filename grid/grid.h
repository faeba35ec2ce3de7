/* Sparse occupancy grid: cube-aligned blocks of GRID_B^3 integer positions in a hash map,
 * created on first touch. Each position holds a value v (int8, positive inside the object:
 * a truncated signed distance for depth data, +-GRID_LOGODDS_ONE for slices and digitised
 * shapes) and an evidence weight w (uint8, 0 = never observed). docs/depth-fusion.md.
 *
 * Occupancy (what every extractor marches), three states folded into two (grid_occ_rule):
 *   observed (w >= min_weight): occupied iff v > 0;
 *   unknown  (w <  min_weight): occupied iff the block lies in the working volume, the point
 *     lies in the closure (grid_set_closure: by default the closure hull H of the observed-
 *     occupied points, grid/closure_hull.h) and some view saw the point hidden behind, inside
 *     or near a surface (w = 0 with v = 1 marks "only ever occluded"; 0 < w < min_weight with
 *     v > -GRID_V_MAX); never-seen points and points seen only as far free space are empty.
 * The working volume is a block-aligned box of blocks that all exist (created by
 * grid_set_volume), so a missing block is always outside it: unknown and background.
 * Without a volume every unknown position is background. Writes by grid_set/grid_add mark
 * the position fully observed (w = GRID_W_MAX). On fcc only positions with x+y+z even are
 * lattice points; writes to other positions are refused (-1), and the others never count as
 * occupied.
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
#define GRID_W_MAX 255                    /* weight of a position written by grid_set/grid_add */
#define GRID_V_MAX 127                    /* |v| of a distance at (or beyond) the truncation */

/* Directions of the closure hull's k-DOP (grid/closure_hull.c; 26: the cube's faces, edges
 * and corners). */
#ifndef GRID_HULL_K
#define GRID_HULL_K 26
#endif
/* Where hidden unknown points count as occupied (grid_set_closure): the working volume, and
 * with GRID_CLOSURE_HULL also only inside the closure hull. */
#define GRID_CLOSURE_VOLUME 1u
#define GRID_CLOSURE_HULL 2u

typedef uint64_t block_id;

typedef struct ipt3 { int32_t x, y, z; } ipt3;

typedef struct flip_list {
    ipt3 *p;          /* flipped points, in update order (a point may appear twice) */
    size_t n, cap;
} flip_list;

typedef struct grid_block {
    int32_t b[3];          /* block coordinates: positions b*GRID_B .. b*GRID_B+GRID_B-1 */
    block_id id;
    uint32_t n_occupied;   /* lattice points that count as occupied (see above) */
    uint8_t in_volume;     /* 1: inside the working volume (hidden unknown points count as occupied) */
    uint8_t settled;       /* integrator hint: every lattice point fully weighted free space */
    uint8_t occluded;      /* integrator hint: no lattice point is left never seen (w = 0, v = 0) */
    uint8_t hidden;        /* in the volume and may hold hidden unknown points (exact after a recount) */
    int32_t ext[GRID_HULL_K]; /* closure hull: max d_k . p over the block's observed-occupied points
                                 (INT32_MIN: none); kept while the grid has a working volume */
    uint64_t ext_stale;    /* bit k: ext[k] is only an upper bound (a point attaining it left while
                              the block held no maximum of the grid; exact again when needed) */
    uint16_t occ[GRID_B * GRID_B]; /* occupancy (grid_occ_rule) as bits: bit x of occ[z*GRID_B+y];
                                      kept by every write (grid_block_recount after direct ones) */
    int8_t v[GRID_B_VOL];  /* value, index ((z*GRID_B)+y)*GRID_B+x (local coords) */
    uint8_t w[GRID_B_VOL]; /* evidence weight, same index */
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
uint8_t grid_get_weight(const grid_t *g, int x, int y, int z);
int grid_occupied(const grid_t *g, int x, int y, int z);
/* The occupancy rule (docs/depth-fusion.md) for value v, weight w, in or out of the volume,
 * before the closure hull: under GRID_CLOSURE_HULL an unknown point it calls occupied is
 * occupied only inside the hull (grid_occupied, the bits). */
static inline int grid_occ_rule(int v, unsigned w, unsigned min_weight, unsigned in_volume)
{
    if (w >= min_weight)
        return v > 0;                       /* observed */
    if (!in_volume)
        return 0;
    return w ? v > -GRID_V_MAX : v > 0;     /* unknown: solid if any view put it near, inside or
                                               behind a surface (w = 0, v = 1: occluded) */
}
/* Occupancy of local index i of block b under g's rule (b must be a block of g): its bit. */
static inline int grid_block_occ(const grid_block *b, int i, uint8_t min_weight)
{
    (void)min_weight;
    return (b->occ[i >> GRID_B_LOG2] >> (i & (GRID_B - 1))) & 1;
}
/* Evidence needed before a position counts as observed (default 1; 1..GRID_W_MAX). Changing
 * it recounts every block. */
void grid_set_min_weight(grid_t *g, uint8_t w);
uint8_t grid_min_weight(const grid_t *g);
/* Where hidden unknown points count (GRID_CLOSURE_VOLUME, or GRID_CLOSURE_HULL with or
 * without GRID_CLOSURE_VOLUME; default GRID_CLOSURE_HULL on fcc, GRID_CLOSURE_VOLUME on the
 * cubic lattice, whose extractors evaluate the volume rule from the values). Recounts the
 * volume's blocks and appends the 8 corners of the box of each block's flipped points to
 * flips (may be NULL). 0; -1 for the hull on a cubic grid or no closure; -2 out of memory. */
int grid_set_closure(grid_t *g, unsigned closure, flip_list *flips);
unsigned grid_closure(const grid_t *g);
/* Working volume: blocks b with blo[a] <= b[a] <= bhi[a]. Creates every block of it (positions
 * never seen, so empty; on fcc the non-lattice positions are marked observed background) and
 * appends to flips the 8 corners of each block whose occupancy changed (an existing block
 * with unknown occluded points), so a mesher dirties exactly the right blocks. Only once per grid: -1 if a volume is set already,
 * the box is empty or too large (> 2^24 blocks), -2 on allocation failure. */
int grid_set_volume(grid_t *g, const int blo[3], const int bhi[3], flip_list *flips);
/* 1 and the box if g has a working volume. */
int grid_volume(const grid_t *g, int blo[3], int bhi[3]);
/* The block-aligned volume holding the world box [lo, hi] (metres) under g's transform. */
void grid_volume_from_world(const grid_t *g, const double lo[3], const double hi[3], int blo[3], int bhi[3]);

/* Set / add (clamped). Return 1 if the occupied bit flipped, 0 if not, -1 if (x,y,z) is not a
 * lattice point or out of range, -2 on allocation failure. A flip is appended to flips. */
int grid_set(grid_t *g, int x, int y, int z, int8_t v, flip_list *flips);
int grid_add(grid_t *g, int x, int y, int z, int delta, flip_list *flips);

/* Blocks: lookup, create, dense iteration (index order is creation order). */
static inline int grid_floor_div(int a) { return (int)((int64_t)a >> GRID_B_LOG2); } /* arithmetic shift: floor, two's complement */
/* A block's id: its three coordinates, 21 bits each (inline: every block lookup packs one). */
#define GRID_ID_BITS 21
static inline block_id block_id_pack(int bx, int by, int bz)
{
    const uint64_t m = (UINT64_C(1) << GRID_ID_BITS) - 1;
    return ((uint64_t)(uint32_t)bx & m) | (((uint64_t)(uint32_t)by & m) << GRID_ID_BITS) |
           (((uint64_t)(uint32_t)bz & m) << (2 * GRID_ID_BITS));
}
/* The coordinates of a block id (a fill id's: its block's). */
void block_id_unpack(block_id id, int b[3]);
/* Fill records (docs/depth-fusion.md, "Measured and fill"): a block's fill triangles travel
 * under its id with bit 61 flipped. A real id has bits 61 and 62 equal (|block coordinate| <=
 * 2^17, so bits 17..20 of the z field all copy its sign); a fill id has them different. */
#define BLOCK_ID_FILL_BIT (UINT64_C(1) << 61)
static inline int block_id_is_fill(block_id id) { return (int)(((id >> 61) ^ (id >> 62)) & 1); }
static inline block_id block_id_fill(block_id id) { return block_id_is_fill(id) ? id : id ^ BLOCK_ID_FILL_BIT; }
static inline block_id block_id_base(block_id id) { return block_id_is_fill(id) ? id ^ BLOCK_ID_FILL_BIT : id; }
const grid_block *grid_find_block(const grid_t *g, int bx, int by, int bz);
grid_block *grid_get_block(grid_t *g, int bx, int by, int bz); /* creates; NULL on OOM */
size_t grid_block_count(const grid_t *g);
const grid_block *grid_block_at(const grid_t *g, size_t i);
grid_block *grid_block_at_mut(grid_t *g, size_t i);
/* Recount n_occupied of a block of g after writing its v[] / w[] directly; with a working
 * volume also the block's closure hull maxima and, if H changed, every block H's move
 * reaches (unreported: a direct writer reports or re-marches what it changed). */
void grid_block_recount(grid_t *g, grid_block *b);

/* Occupancy of the box [lo, lo+dim) into occ (x fastest): 1 occupied, 0 not, evaluated from
 * the values and weights (the reference for the bits below). */
void grid_gather(const grid_t *g, const int lo[3], const int dim[3], uint8_t *occ);
/* The same box as bit rows (dim[0] <= 64): bit x - lo[0] of rows[(z - lo[2]) * dim[1] + y -
 * lo[1]], read from the blocks' occupancy bits; the workhorse of the fcc extractors. */
void grid_gather_rows(const grid_t *g, const int lo[3], const int dim[3], uint64_t *rows);
/* The same with the box's blocks already found (by a caller that looked at them first):
 * blk[((bz - bz0) * nby + by - by0) * nbx + bx - bx0] for the blocks the box spans, from
 * (bx0, by0, bz0) = the blocks of lo, nbx * nby * nbz of them (NULL: none there). */
void grid_gather_rows_found(const grid_t *g, const int lo[3], const int dim[3], const grid_block *const *blk,
                            uint64_t *rows);
/* Flip the occupancy bit of local index i of b (after a write that flipped it). */
static inline void grid_block_flip_bit(grid_block *b, int i)
{
    b->occ[i >> GRID_B_LOG2] ^= (uint16_t)(1u << (i & (GRID_B - 1)));
}
/* Whether every block's occupancy bits and count agree with its values, and (with a working
 * volume) the closure hull's maxima with the values (tests). */
int grid_check_bits(const grid_t *g);

/* Bounding box of the blocks holding occupied positions, in positions: [lo, hi). Returns 0 if
 * there are none. */
int grid_occupied_bounds(const grid_t *g, int lo[3], int hi[3]);
uint64_t grid_count_occupied(const grid_t *g);
size_t grid_bytes(const grid_t *g);   /* memory held */

int flip_list_push(flip_list *f, int x, int y, int z);
void flip_list_clear(flip_list *f);
void flip_list_free(flip_list *f);

#endif
