/* The occupancy rule written from the table in docs/depth-fusion.md ("Three states, and what
 * unknown counts as"), for tests; it does not call grid_occ_rule. m = min_weight.
 *   observed free       w >= m, v <= 0                               empty
 *   observed occupied   w >= m, v > 0                                occupied
 *   unknown, hidden     w = 0 and v = 1, or 0 < w < m and v > -127   occupied inside the volume
 *   unknown, unseen     w = 0 and v = 0, or 0 < w < m and v = -127   empty
 *   outside the working volume everything unknown is empty; on fcc a position with x+y+z odd
 *   is no lattice point and never occupied.
 * States the table does not name (w = 0 with v other than 0 and 1; v = -128) are reported as
 * -1 so that a test never generates them by accident. */
#ifndef FCCMESH_TESTS_GRID_OCC_ORACLE_H
#define FCCMESH_TESTS_GRID_OCC_ORACLE_H

static inline int occ_oracle(int v, int w, int m, int in_volume, int lattice_point)
{
    if (v < -127 || v > 127 || w < 0 || w > 255 || m < 1)
        return -1;
    if (!lattice_point)
        return 0;
    const int observed = w >= m;
    if (observed)
        return v > 0 ? 1 : 0;
    /* unknown */
    int hidden;
    if (w == 0) {
        if (v == 1)
            hidden = 1;
        else if (v == 0)
            hidden = 0;
        else
            return -1;
    } else {
        hidden = v != -127;
    }
    return hidden && in_volume ? 1 : 0;
}

#endif
