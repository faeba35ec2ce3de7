/* The boundary S of the sharp method on a dense box (docs/sharp-boundary.md):
 * 6-border B0, pass 1 (concave-edge masks, 3 planes x 4 orientations), pass 2 (two
 * concave-corner masks in each of the 8 octants). S(q) reads the occupancy within L-inf
 * distance SHARP_S_RADIUS of q.
 *
 * sharp_boundary_compute: occ is a dense box of dim[0]*dim[1]*dim[2] bytes (x fastest,
 * 1 = object). On return bits of f (same layout) hold: SB_OBJ (object), SB_S1 (6-border or
 * pass 1) on points at distance >= 2 from the box faces, SB_S (the boundary S) on points at
 * distance >= SHARP_S_RADIUS. Other bits are 0.
 *
 * sharp_boundary_rows: the same on bit rows (march/cubic/cubic_bits.h layout, dim[0] <= 64): from
 * the object rows o, s1 gets the SB_S1 bits and s the SB_S bits, equal bit for bit to
 * sharp_boundary_compute (the byte form is the reference; the rows are what `sharp` runs).
 * Rows without a background point within distance 2 are skipped with a few word operations.
 */
#ifndef FCCMESH_MARCH_CUBIC_CUBIC_SHARP_BOUNDARY_H
#define FCCMESH_MARCH_CUBIC_CUBIC_SHARP_BOUNDARY_H
#include <stdint.h>

#define SHARP_S_RADIUS 4
#define SB_OBJ 1u
#define SB_S1 2u
#define SB_S 4u

void sharp_boundary_compute(const uint8_t *occ, const int dim[3], uint8_t *f);
void sharp_boundary_rows(const uint64_t *o, const int dim[3], uint64_t *s1, uint64_t *s);

#endif
