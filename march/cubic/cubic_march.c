#include "march/cubic/cubic_march.h"
#include <stdlib.h>

int cubic_tiles(const grid_t *g, const int lo[3], const int hi[3], const int tile[3], size_t scratch_words,
                tri_soup *out, march_stats *st, const cuberille_table *tb, cubic_tile_fn fn)
{
    for (int a = 0; a < 3; a++)
        if (hi[a] <= lo[a])
            return 0;
    uint64_t *scratch = malloc(scratch_words * sizeof *scratch);
    int r = scratch ? 0 : -1;
    for (int z = lo[2]; z < hi[2] && !r; z += tile[2])
        for (int y = lo[1]; y < hi[1] && !r; y += tile[1])
            for (int x = lo[0]; x < hi[0] && !r; x += tile[0]) {
                int tlo[3] = {x, y, z}, thi[3];
                for (int a = 0; a < 3; a++) {
                    thi[a] = tlo[a] + tile[a];
                    if (thi[a] > hi[a])
                        thi[a] = hi[a];
                }
                r = fn(g, tlo, thi, out, st, tb, scratch);
            }
    free(scratch);
    return r;
}
