/* Writes tests/data/depth_ramp.fccrec, the recording the replay test plays: data that is not
 * the simulator's, encoded here byte by byte from docs/recording.md (independently of
 * drivers/record.c), pixels compressed with zstd directly.
 *   frames 0..2: Z16 32x24, depth(u, v) = 1000 + 10 u + 500 [v >= 12] + 100 i millimetres
 *                (a ramp with a step), column 5 of frame 1 dropped (0); fx = fy = 30,
 *                cx = 15.5, cy = 11.5; pose identity, t = (0, 0, 0.1 i); t_ns = 33333333 i
 *   frame 3:     GREY 16x8 slice, layer 7, threshold 128, a checkerboard of 255/0 by (u + v)
 * Usage: gen_replay_data OUT */
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <zstd.h>
#include "base/le.h"

static uint32_t crc32(const uint8_t *p, size_t n)
{
    uint32_t c = 0xffffffffu;
    for (size_t i = 0; i < n; i++) {
        c ^= p[i];
        for (int k = 0; k < 8; k++)
            c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1)));
    }
    return ~c;
}

static int put_frame(FILE *f, uint32_t format, uint32_t w, uint32_t h, uint32_t stride, int32_t layer, uint64_t ts,
                     uint64_t seq, const double K[4], const double t[3], uint32_t threshold, const void *px, size_t n)
{
    uint8_t comp[8192];
    ZSTD_CCtx *cc = ZSTD_createCCtx();
    ZSTD_CCtx_setParameter(cc, ZSTD_c_checksumFlag, 1);
    ZSTD_CCtx_setParameter(cc, ZSTD_c_contentSizeFlag, 1);
    size_t cn = ZSTD_compress2(cc, comp, sizeof comp, px, n);
    ZSTD_freeCCtx(cc);
    if (ZSTD_isError(cn))
        return -1;
    uint8_t hd[196] = {0};
    memcpy(hd, "FRM1", 4);
    le_put32(hd + 4, format);
    le_put32(hd + 8, w);
    le_put32(hd + 12, h);
    le_put32(hd + 16, stride);
    le_put32(hd + 20, (uint32_t)layer);
    le_put64(hd + 24, ts);
    le_put64(hd + 32, seq);
    for (int i = 0; i < 4; i++)
        le_putf64(hd + 40 + 8 * i, K[i]);
    for (int i = 0; i < 9; i++)
        le_putf64(hd + 72 + 8 * i, i % 4 == 0 ? 1.0 : 0.0);
    for (int i = 0; i < 3; i++)
        le_putf64(hd + 144 + 8 * i, t[i]);
    le_put32(hd + 168, threshold);
    le_put64(hd + 176, n);
    le_put64(hd + 184, cn);
    le_put32(hd + 192, crc32(hd, 192));
    return fwrite(hd, 1, sizeof hd, f) == sizeof hd && fwrite(comp, 1, cn, f) == cn ? 0 : -1;
}

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: gen_replay_data OUT\n");
        return 2;
    }
    FILE *f = fopen(argv[1], "wb");
    if (!f)
        return 1;
    uint8_t fh[32] = {0};
    memcpy(fh, "FCCMREC1", 8);
    le_put32(fh + 8, 1);
    le_put32(fh + 12, 32);
    le_put32(fh + 28, crc32(fh, 28));
    fwrite(fh, 1, sizeof fh, f);
    const double K[4] = {30, 30, 15.5, 11.5}, K0[4] = {0, 0, 0, 0};
    for (int i = 0; i < 3; i++) {
        uint8_t px[32 * 24 * 2];
        for (int v = 0; v < 24; v++)
            for (int u = 0; u < 32; u++) {
                uint32_t d = (i == 1 && u == 5) ? 0 : 1000 + 10 * u + (v >= 12 ? 500 : 0) + 100 * i;
                px[2 * (v * 32 + u)] = (uint8_t)(d & 0xff); /* Z16 little-endian */
                px[2 * (v * 32 + u) + 1] = (uint8_t)(d >> 8);
            }
        double t[3] = {0, 0, 0.1 * i};
        if (put_frame(f, 1, 32, 24, 64, -1, 33333333ull * i, i, K, t, 0, px, sizeof px))
            return 1;
    }
    uint8_t sl[16 * 8];
    for (int v = 0; v < 8; v++)
        for (int u = 0; u < 16; u++)
            sl[v * 16 + u] = ((u + v) & 1) ? 0 : 255;
    double t0[3] = {0, 0, 0};
    if (put_frame(f, 4, 16, 8, 16, 7, 100000000ull, 3, K0, t0, 128, sl, sizeof sl))
        return 1;
    return fclose(f) ? 1 : 0;
}
