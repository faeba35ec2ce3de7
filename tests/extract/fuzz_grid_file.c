/* libFuzzer harness for the grid-file decoder (built with FCCMESH_FUZZ=ON under clang).
 * Every input is decoded twice: as given (mostly stopped by the length and checksum checks),
 * and with its length field and checksum repaired so the structural parser sees it. A decode
 * either fails with "fuzz: ..." and hands out nothing, or yields a self-consistent grid that
 * re-encodes and decodes to itself. Anything else aborts. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <xxhash.h>
#include "grid/grid_file.h"
#include "tests/extract/grid_equal.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static void check(const uint8_t *buf, size_t len)
{
    char err[512] = "";
    grid_meta *m = NULL;
    grid_t *g = grid_file_decode(buf, len, "fuzz", &m, err, sizeof err);
    if (!g) {
        if (m || strncmp(err, "fuzz: ", 6) || strlen(err) <= 6)
            abort();
        return;
    }
    if (!m || !grid_consistent(g))
        abort();
    uint8_t *b2;
    size_t l2;
    if (grid_file_encode(g, m, &b2, &l2))
        abort();
    grid_meta *m2 = NULL;
    grid_t *g2 = grid_file_decode(b2, l2, "again", &m2, err, sizeof err);
    if (!g2 || !grids_equal(g, g2) || grid_meta_count(m) != grid_meta_count(m2))
        abort();
    for (size_t i = 0; i < grid_meta_count(m); i++)
        if (strcmp(grid_meta_value_at(m, i), grid_meta_get(m2, grid_meta_key_at(m, i))))
            abort();
    free(b2);
    grid_free(g2);
    grid_meta_free(m2);
    grid_free(g);
    grid_meta_free(m);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    check(data, size);
    if (size >= 152 && size < (1u << 24)) {
        uint8_t *c = malloc(size);
        if (!c)
            return 0;
        memcpy(c, data, size);
        for (int i = 0; i < 8; i++)
            c[16 + i] = (uint8_t)((uint64_t)size >> (8 * i));
        uint64_t s = XXH64(c, size - 8, 0);
        for (int i = 0; i < 8; i++)
            c[size - 8 + i] = (uint8_t)(s >> (8 * i));
        check(c, size);
        free(c);
    }
    return 0;
}
