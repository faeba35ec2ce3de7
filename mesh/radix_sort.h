/* Stable LSD radix sort of (64-bit key, 32-bit payload) pairs on the low `bits` bits of the
 * key, 8 or 11 bits per pass. Used to canonicalise meshes without comparison sorts. */
#ifndef FCCMESH_MESH_RADIX_SORT_H
#define FCCMESH_MESH_RADIX_SORT_H
#include <stddef.h>
#include <stdint.h>

typedef struct radix_pair { uint64_t key; uint32_t val; } radix_pair;

/* Sorts a[0..n) in place using tmp (n elements). Returns the array that holds the result
 * (a or tmp). */
radix_pair *radix_sort_pairs(radix_pair *a, radix_pair *tmp, size_t n, int bits);

#endif
