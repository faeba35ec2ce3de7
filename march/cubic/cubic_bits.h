/* Bit-packed occupancy of a box of the cubic grid, the input format of the cubic extractors'
 * tiles: one uint64_t per (y, z) row, bit i = point x = plo[0] + i (x extent <= 64), rows
 * indexed z * dim[1] + y. Bits at or above dim[0] are 0.
 *
 * cubic_gather_bits reads block by block (absent and empty blocks cost nothing, full blocks
 * set whole row spans) and returns CB_EMPTY if no point of the box is occupied, CB_FULL if
 * every point is, CB_MIXED otherwise.
 */
#ifndef FCCMESH_MARCH_CUBIC_CUBIC_BITS_H
#define FCCMESH_MARCH_CUBIC_CUBIC_BITS_H
#include <stdint.h>
#include "grid/grid.h"

enum { CB_EMPTY = 0, CB_MIXED = 1, CB_FULL = 2 };
#define CB_MAX_X 64

int cubic_gather_bits(const grid_t *g, const int plo[3], const int dim[3], uint64_t *rows);

/* value of the row word at point offset dx (bit i of the result = bit i + dx of w) */
static inline uint64_t cb_shift(uint64_t w, int dx)
{
    return dx >= 0 ? w >> dx : w << -dx;
}

#endif
