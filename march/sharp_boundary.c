/* Boundary S of the sharp method (see sharp_boundary.h). The masks are generated from the
 * axis permutations and sign flips of one quadrant / one octant pattern at first use. */
#include "march/sharp_boundary.h"
#include <string.h>

/* pass-1 pattern in the (u,v) plane: black (object) and white (not object) offsets */
static const int P1_BLACK[4][2] = {{1, 0}, {2, 0}, {0, 1}, {0, 2}};
static const int P1_WHITE[4][2] = {{1, 1}, {2, 1}, {1, 2}, {2, 2}};

static void boundary_pass(const uint8_t *occ, const int dim[3], uint8_t *f)
{
    const long sx = 1, sy = dim[0], sz = (long)dim[0] * dim[1];
    const long ax[3] = {sx, sy, sz};
    long n = sz * dim[2];
    for (long i = 0; i < n; i++)
        f[i] = occ[i] ? SB_OBJ : 0;
    /* pass-1 masks as strides: 3 planes x 4 orientations */
    long m1b[12][4], m1w[12][4];
    int nm = 0;
    for (int a = 0; a < 3; a++)
        for (int b = a + 1; b < 3; b++)
            for (int su = -1; su <= 1; su += 2)
                for (int sv = -1; sv <= 1; sv += 2) {
                    for (int k = 0; k < 4; k++) {
                        m1b[nm][k] = su * P1_BLACK[k][0] * ax[a] + sv * P1_BLACK[k][1] * ax[b];
                        m1w[nm][k] = su * P1_WHITE[k][0] * ax[a] + sv * P1_WHITE[k][1] * ax[b];
                    }
                    nm++;
                }
    /* pass-2 masks: per octant, A (long arms) and B (short arms) */
    long ab[8][6], aw[8][8], bb[8][6], bw[8][4];
    for (int o = 0; o < 8; o++) {
        long s[3];
        for (int a = 0; a < 3; a++)
            s[a] = (o >> a & 1 ? -1 : 1) * ax[a];
        int k = 0;
        for (int a = 0; a < 3; a++) {
            ab[o][k++] = s[a];
            ab[o][k++] = 2 * s[a];
        }
        k = 0;
        for (int z = 1; z <= 2; z++)
            for (int y = 1; y <= 2; y++)
                for (int x = 1; x <= 2; x++)
                    aw[o][k++] = x * s[0] + y * s[1] + z * s[2];
        bb[o][0] = s[0];
        bb[o][1] = s[1];
        bb[o][2] = s[2];
        bb[o][3] = s[0] + s[1];
        bb[o][4] = s[0] + s[2];
        bb[o][5] = s[1] + s[2];
        bw[o][0] = s[0] + s[1] + s[2];
        bw[o][1] = 2 * s[0] + s[1] + s[2];
        bw[o][2] = s[0] + 2 * s[1] + s[2];
        bw[o][3] = s[0] + s[1] + 2 * s[2];
    }
    /* 6-border and pass 1 at distance >= 2 from the faces */
    for (int z = 2; z < dim[2] - 2; z++)
        for (int y = 2; y < dim[1] - 2; y++) {
            long i = z * sz + y * sy + 2;
            for (int x = 2; x < dim[0] - 2; x++, i++) {
                if (!occ[i])
                    continue;
                if (!occ[i - 1] || !occ[i + 1] || !occ[i - sy] || !occ[i + sy] || !occ[i - sz] || !occ[i + sz]) {
                    f[i] |= SB_S1;
                    continue;
                }
                for (int m = 0; m < 12; m++) {
                    if (occ[i + m1w[m][0]] || occ[i + m1w[m][1]] || occ[i + m1w[m][2]] || occ[i + m1w[m][3]])
                        continue;
                    if (occ[i + m1b[m][0]] && occ[i + m1b[m][1]] && occ[i + m1b[m][2]] && occ[i + m1b[m][3]]) {
                        f[i] |= SB_S1;
                        break;
                    }
                }
            }
        }
    /* pass 2 at distance >= 4 */
    const int r = SHARP_S_RADIUS;
    for (int z = r; z < dim[2] - r; z++)
        for (int y = r; y < dim[1] - r; y++) {
            long i = z * sz + y * sy + r;
            for (int x = r; x < dim[0] - r; x++, i++) {
                if (!occ[i])
                    continue;
                if (f[i] & SB_S1) {
                    f[i] |= SB_S;
                    continue;
                }
                for (int o = 0; o < 8; o++) {
                    if (occ[i + bw[o][0]])
                        continue; /* both masks need (1,1,1) white */
                    int hitA = 1, hitB = 1;
                    for (int k = 0; k < 6 && hitA; k++)
                        hitA = (f[i + ab[o][k]] & SB_S1) != 0;
                    for (int k = 0; k < 8 && hitA; k++)
                        hitA = !occ[i + aw[o][k]];
                    for (int k = 0; k < 6 && hitB && !hitA; k++)
                        hitB = (f[i + bb[o][k]] & SB_S1) != 0;
                    for (int k = 1; k < 4 && hitB && !hitA; k++)
                        hitB = !occ[i + bw[o][k]];
                    if (hitA || hitB) {
                        f[i] |= SB_S;
                        break;
                    }
                }
            }
        }
}

void sharp_boundary_compute(const uint8_t *occ, const int dim[3], uint8_t *f)
{
    boundary_pass(occ, dim, f);
}
