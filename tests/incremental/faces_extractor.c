#include "tests/incremental/faces_extractor.h"
#include <stdlib.h>

static int march_faces(const grid_t *g, const int lo[3], const int hi[3], tri_soup *out, march_stats *st)
{
    int glo[3], dim[3];
    for (int a = 0; a < 3; a++) {
        glo[a] = lo[a] - 1;
        dim[a] = hi[a] - lo[a] + 2;
    }
    uint8_t *o = malloc((size_t)dim[0] * dim[1] * dim[2]);
    if (!o)
        return -1;
    grid_gather(g, glo, dim, o);
#define OCC(x, y, z) o[(((size_t)((z) - glo[2]) * dim[1]) + (size_t)((y) - glo[1])) * dim[0] + (size_t)((x) - glo[0])]
    static const int E[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
    for (int z = lo[2]; z < hi[2]; z++)
        for (int y = lo[1]; y < hi[1]; y++)
            for (int x = lo[0]; x < hi[0]; x++) {
                if (!OCC(x, y, z))
                    continue;
                if (st)
                    st->cells++;
                for (int f = 0; f < 6; f++) {
                    if (OCC(x + E[f][0], y + E[f][1], z + E[f][2]))
                        continue;
                    /* face centre c = p + e/2; two tangent axes u, v with u x v = e */
                    int ax = f / 2, s = (f & 1) ? -1 : 1, u = (ax + 1) % 3, v = (ax + 2) % 3;
                    int c[4][3];
                    static const int Q[4][2] = {{-1, -1}, {1, -1}, {1, 1}, {-1, 1}};
                    for (int k = 0; k < 4; k++) {
                        int d[3] = {0, 0, 0};
                        d[ax] = s;
                        d[u] = Q[k][0];
                        d[v] = s * Q[k][1];
                        c[k][0] = 2 * x + d[0];
                        c[k][1] = 2 * y + d[1];
                        c[k][2] = 2 * z + d[2];
                    }
                    vkey k0 = vkey_frac(0, 0, 0, c[0][0], c[0][1], c[0][2], 2);
                    vkey k1 = vkey_frac(0, 0, 0, c[1][0], c[1][1], c[1][2], 2);
                    vkey k2 = vkey_frac(0, 0, 0, c[2][0], c[2][1], c[2][2], 2);
                    vkey k3 = vkey_frac(0, 0, 0, c[3][0], c[3][1], c[3][2], 2);
                    if (soup_push(out, k0, k1, k2) || soup_push(out, k0, k2, k3)) {
                        free(o);
                        return -1;
                    }
                }
            }
#undef OCC
    free(o);
    return 0;
}

const extractor TEST_EXTRACTOR_FACES = {
    .name = "test-faces",
    .lattice = LATTICE_CUBIC,
    .reach = 1,
    .summary = "cuberille faces (test only)",
    .march_box = march_faces,
};
