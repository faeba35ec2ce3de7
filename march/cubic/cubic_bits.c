#include "march/cubic/cubic_bits.h"
#include <string.h>

static uint64_t span_mask(int a, int b) /* bits [a, b), 0 <= a <= b <= 64 */
{
    uint64_t hi = b >= 64 ? ~0ull : (1ull << b) - 1;
    uint64_t lo = (1ull << a) - 1;
    return hi & ~lo;
}

int cubic_gather_bits(const grid_t *g, const int plo[3], const int dim[3], uint64_t *rows)
{
    const size_t nrows = (size_t)dim[1] * dim[2];
    const uint8_t mw = grid_min_weight(g);
    memset(rows, 0, nrows * sizeof *rows);
    int b0[3], b1[3];
    for (int a = 0; a < 3; a++) {
        b0[a] = grid_floor_div(plo[a]);
        b1[a] = grid_floor_div(plo[a] + dim[a] - 1);
    }
    for (int bz = b0[2]; bz <= b1[2]; bz++)
        for (int by = b0[1]; by <= b1[1]; by++)
            for (int bx = b0[0]; bx <= b1[0]; bx++) {
                const grid_block *blk = grid_find_block(g, bx, by, bz);
                if (!blk || !blk->n_occupied)
                    continue;
                int base[3] = {bx * GRID_B, by * GRID_B, bz * GRID_B}, l0[3], l1[3];
                for (int a = 0; a < 3; a++) {
                    l0[a] = plo[a] > base[a] ? plo[a] - base[a] : 0;
                    l1[a] = plo[a] + dim[a] < base[a] + GRID_B ? plo[a] + dim[a] - base[a] : GRID_B;
                }
                const int sh = base[0] - plo[0];
                const uint64_t keep = span_mask(l0[0], l1[0]);
                const int full = blk->n_occupied == GRID_B_VOL;
                for (int z = l0[2]; z < l1[2]; z++)
                    for (int y = l0[1]; y < l1[1]; y++) {
                        uint64_t m;
                        if (full) {
                            m = keep;
                        } else {
                            const int8_t *v = blk->v + (z * GRID_B + y) * GRID_B;
                            const uint8_t *wt = blk->w + (z * GRID_B + y) * GRID_B;
                            unsigned bits = 0;
                            for (int x = 0; x < GRID_B; x++) /* grid.h's rule: observed, or unknown in the volume */
                                bits |= (unsigned)grid_occ_rule(v[x], wt[x], mw, blk->in_volume) << x;
                            m = bits & keep;
                        }
                        if (!m)
                            continue;
                        uint64_t w = sh >= 0 ? m << sh : m >> -sh;
                        rows[(size_t)(base[2] + z - plo[2]) * dim[1] + (size_t)(base[1] + y - plo[1])] |= w;
                    }
            }
    const uint64_t fullrow = span_mask(0, dim[0]);
    int any = 0, all = 1;
    for (size_t i = 0; i < nrows; i++) {
        any |= rows[i] != 0;
        all &= rows[i] == fullrow;
    }
    return !any ? CB_EMPTY : all ? CB_FULL : CB_MIXED;
}
