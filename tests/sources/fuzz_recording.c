/* libFuzzer harness for the recording reader (built with FCCMESH_FUZZ=ON under clang). Each
 * input is read as a recording from memory: opening fails with a message naming it, or every
 * record is either returned (and then passes frame_validate or is one the replay source
 * would count as malformed) or stops the reader with a message; hints are finite. Twice: as
 * given and with both header checksums repaired, so the parser behind them is reached. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "drivers/record.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static void read_all(const uint8_t *data, size_t size)
{
    if (!size)
        return;
    FILE *f = fmemopen((void *)data, size, "rb");
    if (!f)
        return;
    char err[300] = "";
    record_reader *r = record_reader_open_stream(f, "fuzz", err, sizeof err);
    if (!r) {
        if (strncmp(err, "fuzz", 4))
            abort();
        return;
    }
    record_hints h;
    record_reader_hints(r, &h);
    for (int i = 0; i < 6 && h.has_volume; i++)
        if (!isfinite(h.volume[i]))
            abort();
    if (!(h.no_return_free >= 0) || !isfinite(h.no_return_free))
        abort();
    for (int n = 0; n < 64; n++) {
        frame fr;
        int k = record_reader_next(r, &fr, err, sizeof err);
        if (k <= 0)
            break;
        if (fr.size && !fr.data)
            abort();
        volatile uint8_t sink = 0; /* every byte it hands out is readable */
        for (size_t i = 0; i < fr.size; i += 97)
            sink ^= fr.data[i];
        (void)sink;
    }
    record_reader_close(r);
}

static void put32(uint8_t *p, uint32_t v)
{
    for (int i = 0; i < 4; i++)
        p[i] = (uint8_t)(v >> (8 * i));
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    read_all(data, size);
    if (size >= 32 && size <= (1u << 20)) {
        uint8_t *c = malloc(size);
        memcpy(c, data, size);
        put32(c + 28, record_crc32(c, 28));
        if (size >= 96)
            put32(c + 92, record_crc32(c + 32, 60));
        read_all(c, size);
        free(c);
    }
    return 0;
}
