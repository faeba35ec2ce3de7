#include "mesh/radix_sort.h"
#include <string.h>

radix_pair *radix_sort_pairs(radix_pair *a, radix_pair *tmp, size_t n, int bits)
{
    enum { DMAX = 11 };
    size_t count[1 << DMAX];
    /* small arrays: 8-bit digits, so clearing and scanning the counts stays cheap */
    const int D = n < 8192 ? 8 : DMAX, R = 1 << D;
    for (int shift = 0; shift < bits && n > 1; shift += D) {
        memset(count, 0, (size_t)R * sizeof count[0]);
        for (size_t i = 0; i < n; i++)
            count[(a[i].key >> shift) & (R - 1)]++;
        if (count[(a[0].key >> shift) & (R - 1)] == n)
            continue; /* every key has the same digit here: the pass would not move anything */
        size_t sum = 0;
        for (int d = 0; d < R; d++) {
            size_t c = count[d];
            count[d] = sum;
            sum += c;
        }
        for (size_t i = 0; i < n; i++)
            tmp[count[(a[i].key >> shift) & (R - 1)]++] = a[i];
        radix_pair *t = a;
        a = tmp;
        tmp = t;
    }
    return a;
}
