/* The one hash of block ids (a 64-bit finaliser mix), shared by every open-addressing table
 * keyed by block id: the grid's block map, block id sets, the mesh store, record caches. */
#ifndef FCCMESH_BASE_BLOCK_HASH_H
#define FCCMESH_BASE_BLOCK_HASH_H
#include <stdint.h>

static inline uint64_t block_hash(uint64_t k)
{
    k ^= k >> 33;
    k *= UINT64_C(0xff51afd7ed558ccd);
    k ^= k >> 33;
    k *= UINT64_C(0xc4ceb9fe1a85ec53);
    k ^= k >> 33;
    return k;
}

#endif
