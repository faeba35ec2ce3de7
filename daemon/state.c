/* --state: the grid plus metadata (method, epoch, last sequence, source) in the grid file
 * format (grid/grid_file.h), loaded at start and saved atomically at shutdown. */
#include <stdio.h>
#include <string.h>
#include "daemon/daemon.h"
#include "daemon/publisher.h"
#include "grid/grid_file.h"

grid_t *state_load(const char *path, const char *method, uint64_t *epoch, uint64_t *seq, char *err, size_t errlen)
{
    grid_meta *meta = NULL;
    grid_t *g = grid_file_load(path, &meta, err, errlen);
    if (!g)
        return NULL;
    const char *m = grid_meta_get(meta, GRID_META_METHOD);
    if (m && method && strcmp(m, method)) {
        dlog(LOG_WARN, "%s was saved by method %s; re-marching it with %s", path, m, method);
    }
    if (grid_meta_get_u64(meta, GRID_META_EPOCH, epoch))
        *epoch = 0;
    if (grid_meta_get_u64(meta, GRID_META_SEQUENCE, seq))
        *seq = 0;
    grid_meta_free(meta);
    return g;
}

int state_save(const char *path, const fccmeshd *d, char *err, size_t errlen)
{
    grid_meta *meta = grid_meta_new();
    if (!meta) {
        snprintf(err, errlen, "%s: out of memory", path);
        return -1;
    }
    int rc = grid_meta_set(meta, GRID_META_METHOD, d->ex->name) | grid_meta_set_u64(meta, GRID_META_EPOCH, d->epoch) |
             grid_meta_set_u64(meta, GRID_META_SEQUENCE, mesher_seq(d->mesher)) |
             grid_meta_set(meta, GRID_META_SOURCE, d->cfg.n_source ? d->cfg.source[0] : "");
    if (rc) {
        grid_meta_free(meta);
        snprintf(err, errlen, "%s: cannot build the metadata", path);
        return -1;
    }
    rc = grid_file_save(path, d->grid, meta, err, errlen);
    grid_meta_free(meta);
    return rc;
}
