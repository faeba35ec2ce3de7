/* Grid files: a whole grid (lattice kind, transform, clamp range, every block's log-odds) plus
 * optional key=value metadata, in one versioned, checksummed file. The daemon's `--state FILE`
 * is this format; `fccmesh-extract --grid/--state FILE` reads it. Layout: docs/grid-file.md
 * (magic "FCCMGRID", u32 version, fixed header, metadata, blocks as zstd frames in ascending
 * block-id order, XXH64 of everything before it as the last 8 bytes).
 *
 * Load is all-or-nothing: an empty, truncated, foreign (bad magic), future-version, corrupt
 * (checksum) or malformed file returns NULL with a message "FILE: what is wrong" in err, and
 * neither a grid nor any metadata is handed out. Save writes a temp file in the same folder,
 * fsyncs it and renames it over the target, so a reader never sees half a file.
 *
 * Metadata keys are 1..GRID_META_KEY_MAX bytes of [A-Za-z0-9_.-]; values are 0..
 * GRID_META_VALUE_MAX bytes of text without NUL. The daemon's keys are GRID_META_METHOD, ...
 */
#ifndef FCCMESH_GRID_GRID_FILE_H
#define FCCMESH_GRID_GRID_FILE_H
#include <stddef.h>
#include <stdint.h>
#include "grid/grid.h"

#define GRID_FILE_MAGIC "FCCMGRID"      /* 8 bytes, no terminator in the file */
#define GRID_FILE_VERSION 2u
#define GRID_META_KEY_MAX 64
#define GRID_META_VALUE_MAX 4096
#define GRID_META_COUNT_MAX 1024

/* Well-known metadata keys. */
#define GRID_META_METHOD "method"       /* extractor name, e.g. "rd" */
#define GRID_META_EPOCH "epoch"         /* daemon epoch, decimal u64 */
#define GRID_META_SEQUENCE "sequence"   /* last delta sequence, decimal u64 */
#define GRID_META_SOURCE "source"       /* source URI, e.g. "sim:scene=torus" */

typedef struct grid_meta grid_meta;    /* ordered list of unique keys */

grid_meta *grid_meta_new(void);
void grid_meta_free(grid_meta *m);
/* Set (replace) a key. 0, -1 if key or value is invalid, -2 on allocation failure. */
int grid_meta_set(grid_meta *m, const char *key, const char *value);
int grid_meta_set_u64(grid_meta *m, const char *key, uint64_t value);
/* Value of key, or NULL. */
const char *grid_meta_get(const grid_meta *m, const char *key);
/* 0 and *out if key holds a decimal u64; -1 if missing or not a number. */
int grid_meta_get_u64(const grid_meta *m, const char *key, uint64_t *out);
int grid_meta_remove(grid_meta *m, const char *key); /* 0 removed, -1 absent */
size_t grid_meta_count(const grid_meta *m);
const char *grid_meta_key_at(const grid_meta *m, size_t i);
const char *grid_meta_value_at(const grid_meta *m, size_t i);

/* Encode into a malloc'd buffer (*buf, *len). meta may be NULL. 0, or -1 on failure. */
int grid_file_encode(const grid_t *g, const grid_meta *meta, uint8_t **buf, size_t *len);
/* Decode a buffer; name is used in error messages. On success returns the grid and, if meta
 * is not NULL, a new metadata list in *meta (caller frees). On failure returns NULL, writes
 * "name: problem" into err (if errlen > 0) and leaves *meta untouched. */
grid_t *grid_file_decode(const uint8_t *buf, size_t len, const char *name, grid_meta **meta, char *err,
                         size_t errlen);

/* Save atomically. 0, or -1 with "path: problem" in err. */
int grid_file_save(const char *path, const grid_t *g, const grid_meta *meta, char *err, size_t errlen);
/* Load a file: as grid_file_decode, plus read errors (missing file, unreadable). */
grid_t *grid_file_load(const char *path, grid_meta **meta, char *err, size_t errlen);

#endif
