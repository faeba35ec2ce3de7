/* Recordings of frame streams: every frame with all its metadata, its pixels compressed
 * losslessly (one zstd frame with content size and checksum per frame). The byte layout is
 * in docs/recording.md. Writing works on any source's frames (the CLI's and the daemon's
 * --record); reading stops at the first bad record with a message naming it, after
 * returning every good record before it. */
#ifndef FCCMESH_DRIVERS_RECORD_H
#define FCCMESH_DRIVERS_RECORD_H
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include "base/frame.h"

#define RECORD_FILE_MAGIC "FCCMREC1"
#define RECORD_FRAME_MAGIC "FRM1"
#define RECORD_VERSION 2          /* written; version 1 (32-byte header, no hints) is still read */
#define RECORD_FILE_HEADER 96     /* version 2 */
#define RECORD_FILE_HEADER_V1 32

/* What the recorded source suggested about its frames (drivers/source.h): carried so that a
 * replay integrates exactly as the live run did. */
typedef struct record_hints {
    int has_volume;
    double volume[6];       /* world metres x0, y0, z0, x1, y1, z1 */
    double no_return_free;  /* 0 = none */
    int has_edge_filter;    /* the depth edge filter the source's frames were fused with: */
    double edge_filter;     /* 0 off, -1 the sensor model, > 0 a jump in metres (whole micrometres) */
} record_hints;
#define RECORD_FRAME_HEADER 196
#define RECORD_MAX_FRAME_BYTES ((uint64_t)1 << 30)

typedef struct record_writer record_writer;
typedef struct record_reader record_reader;

/* Create (truncate) path; NULL with a message in err. level: zstd level (0 = default 3). */
record_writer *record_writer_open(const char *path, int level, char *err, size_t errlen);
/* The same, recording the source's hints in the header (NULL = none). */
record_writer *record_writer_open_hints(const char *path, int level, const record_hints *h, char *err,
                                        size_t errlen);
/* Append a frame (its f->size bytes, whatever they hold). 0, or -1 with a message. */
int record_writer_write(record_writer *w, const frame *f, char *err, size_t errlen);
/* Flush and close; 0, or -1 if anything failed to reach the file. */
int record_writer_close(record_writer *w, char *err, size_t errlen);

record_reader *record_reader_open(const char *path, char *err, size_t errlen);
/* The same over an open stream (taken over: closed by record_reader_close, or on failure);
 * path names it in messages. */
record_reader *record_reader_open_stream(FILE *f, const char *path, char *err, size_t errlen);
/* Next frame: 1 (f valid until the next call), 0 at a clean end of file, -1 at a bad or
 * truncated record with a message naming its index and byte offset. After -1, every later
 * call returns -1 again. */
int record_reader_next(record_reader *r, frame *f, char *err, size_t errlen);
uint64_t record_reader_index(const record_reader *r); /* records read so far */
void record_reader_close(record_reader *r);
/* The hints of the file (all zero for version 1 or a source without hints). */
void record_reader_hints(const record_reader *r, record_hints *out);

/* CRC-32 (IEEE 802.3, reflected, as zlib's crc32) of a buffer. */
uint32_t record_crc32(const uint8_t *p, size_t n);

#endif
