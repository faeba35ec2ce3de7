/* popcount of a 64-bit word without a libgcc call when the target has no POPCNT
 * (the fcc marcher's row masks and the element welder's prefix counts). */
#ifndef FCCMESH_MARCH_FCC_FCC_POPCOUNT_H
#define FCCMESH_MARCH_FCC_FCC_POPCOUNT_H
#include <stdint.h>

static inline int popc64(uint64_t x)
{
#if defined(__POPCNT__)
    return __builtin_popcountll(x);
#else
    x = x - ((x >> 1) & UINT64_C(0x5555555555555555));
    x = (x & UINT64_C(0x3333333333333333)) + ((x >> 2) & UINT64_C(0x3333333333333333));
    x = (x + (x >> 4)) & UINT64_C(0x0f0f0f0f0f0f0f0f);
    return (int)((x * UINT64_C(0x0101010101010101)) >> 56);
#endif
}

#endif
