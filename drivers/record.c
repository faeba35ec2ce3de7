#include "drivers/record.h"
#include "base/le.h"
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <zstd.h>

uint32_t record_crc32(const uint8_t *p, size_t n)
{
    static uint32_t table[256];
    static int ready;
    if (!ready) { /* idempotent: racing initialisers write the same values */
        for (uint32_t i = 0; i < 256; i++) {
            uint32_t c = i;
            for (int k = 0; k < 8; k++)
                c = (c & 1) ? 0xedb88320u ^ (c >> 1) : c >> 1;
            table[i] = c;
        }
        ready = 1;
    }
    uint32_t c = 0xffffffffu;
    for (size_t i = 0; i < n; i++)
        c = table[(c ^ p[i]) & 0xff] ^ (c >> 8);
    return c ^ 0xffffffffu;
}


/* ---- writer ---- */

struct record_writer {
    FILE *f;
    ZSTD_CCtx *cc;
    void *buf;
    size_t cap;
    int failed;
};


record_writer *record_writer_open(const char *path, int level, char *err, size_t errlen)
{
    return record_writer_open_hints(path, level, NULL, err, errlen);
}

record_writer *record_writer_open_hints(const char *path, int level, const record_hints *hints, char *err,
                                        size_t errlen)
{
    record_writer *w = calloc(1, sizeof *w);
    if (!w) {
        snprintf(err, errlen, "out of memory");
        return NULL;
    }
    w->f = fopen(path, "wb");
    if (!w->f) {
        snprintf(err, errlen, "cannot create recording %s: %s", path, strerror(errno));
        free(w);
        return NULL;
    }
    w->cc = ZSTD_createCCtx();
    if (!w->cc) {
        snprintf(err, errlen, "out of memory");
        fclose(w->f);
        free(w);
        return NULL;
    }
    ZSTD_CCtx_setParameter(w->cc, ZSTD_c_compressionLevel, level ? level : 3);
    ZSTD_CCtx_setParameter(w->cc, ZSTD_c_checksumFlag, 1);
    ZSTD_CCtx_setParameter(w->cc, ZSTD_c_contentSizeFlag, 1);
    uint8_t h[RECORD_FILE_HEADER] = {0};
    memcpy(h, RECORD_FILE_MAGIC, 8);
    le_put32(h + 8, RECORD_VERSION);
    le_put32(h + 12, RECORD_FILE_HEADER);
    uint32_t flags = 0;
    if (hints && hints->has_volume) {
        flags |= 1;
        for (int i = 0; i < 6; i++)
            le_putf64(h + 32 + 8 * i, hints->volume[i]);
    }
    if (hints && hints->no_return_free > 0) {
        flags |= 2;
        le_putf64(h + 80, hints->no_return_free);
    }
    if (hints && hints->has_edge_filter) { /* i32: -1 the sensor model, 0 off, else micrometres (<= 0.5 m) */
        double e = hints->edge_filter;
        flags |= 4;
        le_put32(h + 88, (uint32_t)(int32_t)(e < 0 ? -1 : e > 0 ? llround(fmin(e, 0.5) * 1e6) : 0));
    }
    le_put32(h + 16, flags);
    le_put32(h + 28, record_crc32(h, 28));
    le_put32(h + 92, record_crc32(h + 32, 60));
    if (fwrite(h, 1, sizeof h, w->f) != sizeof h) {
        snprintf(err, errlen, "cannot write recording %s: %s", path, strerror(errno));
        fclose(w->f);
        ZSTD_freeCCtx(w->cc);
        free(w);
        return NULL;
    }
    return w;
}

int record_writer_write(record_writer *w, const frame *f, char *err, size_t errlen)
{
    if (f->size > RECORD_MAX_FRAME_BYTES || (f->size && !f->data)) {
        snprintf(err, errlen, "frame of %zu bytes cannot be recorded", f->size);
        return -1;
    }
    size_t bound = ZSTD_compressBound(f->size);
    if (bound > w->cap) {
        void *b = realloc(w->buf, bound);
        if (!b) {
            snprintf(err, errlen, "out of memory");
            return -1;
        }
        w->buf = b;
        w->cap = bound;
    }
    size_t n = ZSTD_compress2(w->cc, w->buf, w->cap, f->data ? (const void *)f->data : "", f->size);
    if (ZSTD_isError(n)) {
        snprintf(err, errlen, "zstd: %s", ZSTD_getErrorName(n));
        return -1;
    }
    uint8_t h[RECORD_FRAME_HEADER] = {0};
    memcpy(h, RECORD_FRAME_MAGIC, 4);
    le_put32(h + 4, (uint32_t)f->format);
    le_put32(h + 8, f->width);
    le_put32(h + 12, f->height);
    le_put32(h + 16, f->stride);
    le_put32(h + 20, (uint32_t)f->layer);
    le_put64(h + 24, f->timestamp_ns);
    le_put64(h + 32, f->sequence);
    le_putf64(h + 40, f->K.fx);
    le_putf64(h + 48, f->K.fy);
    le_putf64(h + 56, f->K.cx);
    le_putf64(h + 64, f->K.cy);
    for (int i = 0; i < 9; i++)
        le_putf64(h + 72 + 8 * i, f->pose.R[i]);
    for (int i = 0; i < 3; i++)
        le_putf64(h + 144 + 8 * i, f->pose.t[i]);
    le_put32(h + 168, f->threshold);
    le_put64(h + 176, f->size);
    le_put64(h + 184, n);
    le_put32(h + 192, record_crc32(h, 192));
    if (fwrite(h, 1, sizeof h, w->f) != sizeof h || fwrite(w->buf, 1, n, w->f) != n || fflush(w->f)) {
        w->failed = 1;
        snprintf(err, errlen, "cannot write recording: %s", strerror(errno));
        return -1;
    }
    return 0;
}

int record_writer_close(record_writer *w, char *err, size_t errlen)
{
    if (!w)
        return 0;
    int bad = w->failed;
    if (fclose(w->f))
        bad = 1;
    if (bad && err)
        snprintf(err, errlen, "recording incomplete: %s", strerror(errno));
    ZSTD_freeCCtx(w->cc);
    free(w->buf);
    free(w);
    return bad ? -1 : 0;
}

/* ---- reader ---- */

struct record_reader {
    FILE *f;
    ZSTD_DCtx *dc;
    uint8_t *comp, *raw;
    size_t comp_cap, raw_cap;
    uint64_t index;   /* records returned */
    uint64_t offset;  /* byte offset of the next record */
    char failed[200]; /* sticky error */
    record_hints hints;
};

void record_reader_hints(const record_reader *r, record_hints *out) { *out = r->hints; }

record_reader *record_reader_open(const char *path, char *err, size_t errlen)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        snprintf(err, errlen, "cannot open recording %s: %s", path, strerror(errno));
        return NULL;
    }
    return record_reader_open_stream(f, path, err, errlen);
}

record_reader *record_reader_open_stream(FILE *f, const char *path, char *err, size_t errlen)
{
    uint8_t h[RECORD_FILE_HEADER] = {0};
    size_t got = fread(h, 1, RECORD_FILE_HEADER_V1, f);
    const char *why = NULL;
    uint32_t version = 0, hsize = 0, flags = 0;
    if (got != RECORD_FILE_HEADER_V1)
        why = "file shorter than its 32-byte header";
    else if (memcmp(h, RECORD_FILE_MAGIC, 8))
        why = "not an fccmesh recording (bad magic)";
    else if (le_get32(h + 28) != record_crc32(h, 28))
        why = "file header checksum mismatch";
    else if ((version = le_get32(h + 8)) != 1 && version != 2)
        why = "unsupported recording version";
    else if ((hsize = le_get32(h + 12)) != (version == 1 ? RECORD_FILE_HEADER_V1 : RECORD_FILE_HEADER))
        why = "unexpected file header size";
    else if (version == 2 && fread(h + 32, 1, RECORD_FILE_HEADER - 32, f) != RECORD_FILE_HEADER - 32)
        why = "file shorter than its 96-byte header";
    else if (version == 2 && le_get32(h + 92) != record_crc32(h + 32, 60))
        why = "file header extension checksum mismatch";
    else if (version == 2 && ((flags = le_get32(h + 16)) & ~7u))
        why = "unknown header flags";
    if (why) {
        snprintf(err, errlen, "%s: %s", path, why);
        fclose(f);
        return NULL;
    }
    record_reader *r = calloc(1, sizeof *r);
    if (!r || !(r->dc = ZSTD_createDCtx())) {
        snprintf(err, errlen, "out of memory");
        free(r);
        fclose(f);
        return NULL;
    }
    r->f = f;
    r->offset = hsize;
    if (flags & 1) {
        r->hints.has_volume = 1;
        for (int i = 0; i < 6; i++)
            r->hints.volume[i] = le_getf64(h + 32 + 8 * i);
        for (int i = 0; i < 3; i++)
            if (!isfinite(r->hints.volume[i]) || !isfinite(r->hints.volume[i + 3]) ||
                !(r->hints.volume[i] < r->hints.volume[i + 3]))
                r->hints.has_volume = 0; /* a nonsensical volume is no hint */
    }
    if (flags & 2) {
        double d = le_getf64(h + 80);
        r->hints.no_return_free = isfinite(d) && d > 0 ? d : 0;
    }
    if (flags & 4) {
        int32_t e = (int32_t)le_get32(h + 88);
        r->hints.has_edge_filter = e >= -1 && e <= 500000; /* anything else is no hint */
        r->hints.edge_filter = e < 0 ? -1.0 : (double)e / 1e6;
    }
    return r;
}

static int grow(uint8_t **p, size_t *cap, size_t n)
{
    if (n <= *cap)
        return 0;
    uint8_t *b = realloc(*p, n ? n : 1);
    if (!b)
        return -1;
    *p = b;
    *cap = n;
    return 0;
}

static int fail(record_reader *r, char *err, size_t errlen, const char *why)
{
    snprintf(r->failed, sizeof r->failed, "record %llu at byte %llu: %s", (unsigned long long)r->index,
             (unsigned long long)r->offset, why);
    snprintf(err, errlen, "%s", r->failed);
    return -1;
}

int record_reader_next(record_reader *r, frame *f, char *err, size_t errlen)
{
    if (r->failed[0]) {
        snprintf(err, errlen, "%s", r->failed);
        return -1;
    }
    uint8_t h[RECORD_FRAME_HEADER];
    size_t got = fread(h, 1, sizeof h, r->f);
    if (got == 0 && feof(r->f))
        return 0;
    if (got != sizeof h)
        return fail(r, err, errlen, "truncated record header");
    if (memcmp(h, RECORD_FRAME_MAGIC, 4))
        return fail(r, err, errlen, "bad record magic (corrupt file)");
    if (le_get32(h + 192) != record_crc32(h, 192))
        return fail(r, err, errlen, "record header checksum mismatch (corrupt file)");
    uint64_t raw = le_get64(h + 176), comp = le_get64(h + 184);
    if (raw > RECORD_MAX_FRAME_BYTES || comp > ZSTD_compressBound((size_t)raw))
        return fail(r, err, errlen, "record sizes out of range");
    if (grow(&r->comp, &r->comp_cap, (size_t)comp) || grow(&r->raw, &r->raw_cap, (size_t)raw))
        return fail(r, err, errlen, "out of memory");
    if (fread(r->comp, 1, (size_t)comp, r->f) != comp)
        return fail(r, err, errlen, "truncated pixel data");
    unsigned long long content = ZSTD_getFrameContentSize(r->comp, (size_t)comp);
    if (content != raw)
        return fail(r, err, errlen, "pixel data is not one zstd frame of the recorded size");
    size_t n = ZSTD_decompressDCtx(r->dc, r->raw, r->raw_cap, r->comp, (size_t)comp);
    if (ZSTD_isError(n) || n != raw) {
        char why[120];
        snprintf(why, sizeof why, "pixel data does not decompress (%s)",
                 ZSTD_isError(n) ? ZSTD_getErrorName(n) : "short");
        return fail(r, err, errlen, why);
    }
    memset(f, 0, sizeof *f);
    f->format = (frame_format)le_get32(h + 4);
    f->width = le_get32(h + 8);
    f->height = le_get32(h + 12);
    f->stride = le_get32(h + 16);
    f->layer = (int32_t)le_get32(h + 20);
    f->timestamp_ns = le_get64(h + 24);
    f->sequence = le_get64(h + 32);
    f->K.fx = le_getf64(h + 40);
    f->K.fy = le_getf64(h + 48);
    f->K.cx = le_getf64(h + 56);
    f->K.cy = le_getf64(h + 64);
    for (int i = 0; i < 9; i++)
        f->pose.R[i] = le_getf64(h + 72 + 8 * i);
    for (int i = 0; i < 3; i++)
        f->pose.t[i] = le_getf64(h + 144 + 8 * i);
    f->threshold = (uint16_t)le_get32(h + 168);
    f->data = r->raw;
    f->size = (size_t)raw;
    r->index++;
    r->offset += sizeof h + comp;
    return 1;
}

uint64_t record_reader_index(const record_reader *r) { return r->index; }

void record_reader_close(record_reader *r)
{
    if (!r)
        return;
    fclose(r->f);
    ZSTD_freeDCtx(r->dc);
    free(r->comp);
    free(r->raw);
    free(r);
}
