/* The vertex split of `sharp` (docs/sharp-boundary.md, "Split lattice points"): a lattice
 * point p where the triangles of the 8 cuberilles sharing p do not form one disc (two sheets
 * touching at p, or an edge at p in 4 triangles) gets one copy per disc, moved towards that
 * disc's side by CS_DELTA key units (along CS_TILT x the sum of its link vertices + the sum of
 * its normals). Every cuberille at p computes the same answer from the
 * same 8 table entries, so the copies weld across cuberilles.
 */
#ifndef FCCMESH_MARCH_CUBIC_CUBIC_SPLIT_H
#define FCCMESH_MARCH_CUBIC_CUBIC_SPLIT_H
#include <stdint.h>
#include "march/cubic/cubic_cases.h"

enum { CS_MAXT = 64, CS_DELTA = 8, CS_TILT = 4 * 840 /* 4 VKEY_DEN */ };

/* cells[ci]: the table entry of the cuberille anchored at p - (1,1,1) + (ci&1, ci>>1&1,
 * ci>>2&1), or NULL (no triangles); p is its corner 7 - ci. Returns 0 when the triangles at p
 * form one disc (p is kept), 1 when p is split: then off[j] gets, for each triangle j (index
 * from cells[me]->first) of cells[me] with p as a vertex, the offset of p's copy in key units.
 * More than CS_MAXT triangles at p, or a link that is not a 2-cycle: 0. */
int cs_split(const cuberille_table *tb, const ct_entry *const cells[8], int me, int16_t (*off)[3]);

/* 1 if the triangles at p (cells as for cs_split) form one disc: every link vertex starts one
 * link edge and the link edges make one cycle (the quick test before cs_split; it gives the
 * same answer as cs_split's own) */
int cs_one_disc(const cuberille_table *tb, const ct_entry *const cells[8]);

#endif
