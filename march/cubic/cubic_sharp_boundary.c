/* Boundary S of the sharp method (see cubic_sharp_boundary.h). The masks are generated from the
 * axis permutations and sign flips of one quadrant / one octant pattern at first use. */
#include "march/cubic/cubic_sharp_boundary.h"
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

/* ---- bit-row form ---- */
#include <pthread.h>
#include "march/cubic/cubic_bits.h"

typedef struct roff { int8_t dx, dy, dz; } roff;
typedef struct row_masks {
    roff p1b[12][4], p1w[12][4];            /* pass 1: black (object), white (not object) */
    roff ab[8][6], aw[8][8], bb[8][6], bw[8][4];
} row_masks;

static void row_masks_init(row_masks *m)
{
    int nm = 0;
    for (int a = 0; a < 3; a++)
        for (int b = a + 1; b < 3; b++)
            for (int su = -1; su <= 1; su += 2)
                for (int sv = -1; sv <= 1; sv += 2) {
                    for (int k = 0; k < 4; k++) {
                        int d[3] = {0, 0, 0}, w[3] = {0, 0, 0};
                        d[a] = su * P1_BLACK[k][0];
                        d[b] = sv * P1_BLACK[k][1];
                        w[a] = su * P1_WHITE[k][0];
                        w[b] = sv * P1_WHITE[k][1];
                        m->p1b[nm][k] = (roff){(int8_t)d[0], (int8_t)d[1], (int8_t)d[2]};
                        m->p1w[nm][k] = (roff){(int8_t)w[0], (int8_t)w[1], (int8_t)w[2]};
                    }
                    nm++;
                }
    for (int o = 0; o < 8; o++) {
        int s[3];
        for (int a = 0; a < 3; a++)
            s[a] = o >> a & 1 ? -1 : 1;
        int k = 0;
        for (int a = 0; a < 3; a++)
            for (int j = 1; j <= 2; j++) {
                int d[3] = {0, 0, 0};
                d[a] = j * s[a];
                m->ab[o][k++] = (roff){(int8_t)d[0], (int8_t)d[1], (int8_t)d[2]};
            }
        k = 0;
        for (int z = 1; z <= 2; z++)
            for (int y = 1; y <= 2; y++)
                for (int x = 1; x <= 2; x++)
                    m->aw[o][k++] = (roff){(int8_t)(x * s[0]), (int8_t)(y * s[1]), (int8_t)(z * s[2])};
        static const int B6[6][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 1, 0}, {1, 0, 1}, {0, 1, 1}};
        static const int W4[4][3] = {{1, 1, 1}, {2, 1, 1}, {1, 2, 1}, {1, 1, 2}};
        for (k = 0; k < 6; k++)
            m->bb[o][k] = (roff){(int8_t)(B6[k][0] * s[0]), (int8_t)(B6[k][1] * s[1]), (int8_t)(B6[k][2] * s[2])};
        for (k = 0; k < 4; k++)
            m->bw[o][k] = (roff){(int8_t)(W4[k][0] * s[0]), (int8_t)(W4[k][1] * s[1]), (int8_t)(W4[k][2] * s[2])};
    }
}

static row_masks M;
static pthread_once_t MASKS_ONCE = PTHREAD_ONCE_INIT;
static void masks_once(void) { row_masks_init(&M); }

/* word of rows r at (row y, z) + offset, shifted to the centre's bit positions */
static inline uint64_t at(const uint64_t *r, long row, int ny, roff d)
{
    return cb_shift(r[row + d.dz * (long)ny + d.dy], d.dx);
}

static uint64_t bits_from(int a, int b)
{
    if (b <= a)
        return 0;
    uint64_t hi = b >= 64 ? ~0ull : (1ull << b) - 1;
    return hi & ~((1ull << a) - 1);
}

void sharp_boundary_rows(const uint64_t *o, const int dim[3], uint64_t *s1, uint64_t *s)
{
    pthread_once(&MASKS_ONCE, masks_once);
    const int nx = dim[0], ny = dim[1], nz = dim[2];
    const size_t nrows = (size_t)ny * nz;
    memset(s1, 0, nrows * sizeof *s1);
    memset(s, 0, nrows * sizeof *s);
    const uint64_t v2 = bits_from(2, nx - 2), v4 = bits_from(4, nx - 4);
    for (int z = 2; z < nz - 2; z++)
        for (int y = 2; y < ny - 2; y++) {
            const long row = (long)z * ny + y;
            const uint64_t c = o[row];
            if (!(c & v2))
                continue;
            const uint64_t nb = (c >> 1) & (c << 1) & o[row - 1] & o[row + 1] & o[row - ny] & o[row + ny];
            const uint64_t b0 = c & ~nb;
            uint64_t in = c & nb & v2, p1 = 0;
            if (in) {
                /* a pass-1 mask needs a background point at an in-plane diagonal (1,1) */
                uint64_t d = o[row - ny - 1] & o[row - ny + 1] & o[row + ny - 1] & o[row + ny + 1];
                d &= (o[row - 1] >> 1) & (o[row - 1] << 1) & (o[row + 1] >> 1) & (o[row + 1] << 1);
                d &= (o[row - ny] >> 1) & (o[row - ny] << 1) & (o[row + ny] >> 1) & (o[row + ny] << 1);
                in &= ~d;
                for (int m = 0; m < 12 && in & ~p1; m++) {
                    uint64_t w = in;
                    for (int k = 0; k < 4 && w; k++)
                        w &= at(o, row, ny, M.p1b[m][k]) & ~at(o, row, ny, M.p1w[m][k]);
                    p1 |= w;
                }
            }
            s1[row] = (b0 | p1) & v2;
        }
    for (int z = 4; z < nz - 4; z++)
        for (int y = 4; y < ny - 4; y++) {
            const long row = (long)z * ny + y;
            const uint64_t c = o[row] & v4;
            if (!c)
                continue;
            uint64_t cand = c & ~s1[row], hit = 0;
            if (cand) {
                /* both masks need the octant diagonal (1,1,1) white */
                uint64_t d = ~0ull;
                for (int dz = -1; dz <= 1; dz += 2)
                    for (int dy = -1; dy <= 1; dy += 2) {
                        uint64_t w = o[row + dz * (long)ny + dy];
                        d &= (w >> 1) & (w << 1);
                    }
                cand &= ~d;
                for (int q = 0; q < 8 && cand & ~hit; q++) {
                    uint64_t a = cand & ~at(o, row, ny, M.bw[q][0]);
                    if (!a)
                        continue;
                    uint64_t ha = a, hb = a;
                    for (int k = 0; k < 6 && ha; k++)
                        ha &= at(s1, row, ny, M.ab[q][k]);
                    for (int k = 0; k < 8 && ha; k++)
                        ha &= ~at(o, row, ny, M.aw[q][k]);
                    for (int k = 0; k < 6 && hb; k++)
                        hb &= at(s1, row, ny, M.bb[q][k]);
                    for (int k = 1; k < 4 && hb; k++)
                        hb &= ~at(o, row, ny, M.bw[q][k]);
                    hit |= ha | hb;
                }
            }
            s[row] = (s1[row] | hit) & c;
        }
}
