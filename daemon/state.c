/* --state: the grid plus metadata (method, epoch, last sequence, source) in the grid file
 * format (grid/grid_file.h), checked and loaded at start, saved atomically at checkpoints (a
 * background thread writing a copy of the grid the worker made) and at shutdown. */
#include <dirent.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include "daemon/daemon.h"
#include "daemon/publisher.h"
#include "grid/grid_file.h"
#include <xxhash.h>

/* A load refused for its version field: tell a file of a newer fccmesh (its checksum holds)
 * from a corrupt one (it does not). 1 if err was rewritten. */
static int explain_version(const char *path, char *err, size_t errlen)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return 0;
    uint8_t head[12];
    int rc = 0;
    if (fread(head, 1, sizeof head, f) == sizeof head && !memcmp(head, GRID_FILE_MAGIC, 8)) {
        uint32_t version = (uint32_t)head[8] | (uint32_t)head[9] << 8 | (uint32_t)head[10] << 16 | (uint32_t)head[11] << 24;
        if (version == 0 || version > GRID_FILE_VERSION) {
            int sum_ok = 0;
            struct stat st;
            if (fstat(fileno(f), &st) == 0 && st.st_size > 8 + 12) {
                size_t len = (size_t)st.st_size;
                uint8_t *buf = malloc(len);
                if (buf && fseek(f, 0, SEEK_SET) == 0 && fread(buf, 1, len, f) == len) {
                    uint64_t stored = 0;
                    for (int i = 7; i >= 0; i--)
                        stored = stored << 8 | buf[len - 8 + (size_t)i];
                    sum_ok = XXH64(buf, len - 8, 0) == stored;
                }
                free(buf);
            }
            if (sum_ok && version > GRID_FILE_VERSION)
                snprintf(err, errlen,
                         "%s: made by a newer version of fccmesh (grid file format %u; this one reads up to %u): "
                         "upgrade fccmesh, or move the file away to start empty",
                         path, version, GRID_FILE_VERSION);
            else
                snprintf(err, errlen, "%s: corrupt (the format version field reads %u and the checksum does not match)",
                         path, version);
            rc = 1;
        }
    }
    fclose(f);
    return rc;
}

grid_t *state_load(const char *path, const char *method, uint64_t *epoch, uint64_t *seq, char *err, size_t errlen)
{
    grid_meta *meta = NULL;
    grid_t *g = grid_file_load(path, &meta, err, errlen);
    if (!g) {
        explain_version(path, err, errlen);
        return NULL;
    }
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

/* The folder of path ("." if none) into dir. */
static void folder_of(const char *path, char *dir, size_t n)
{
    const char *slash = strrchr(path, '/');
    if (!slash)
        snprintf(dir, n, ".");
    else if (slash == path)
        snprintf(dir, n, "/");
    else
        snprintf(dir, n, "%.*s", (int)(slash - path), path);
}

int state_check(const char *path, char *err, size_t errlen)
{
    char dir[1024];
    folder_of(path, dir, sizeof dir);
    struct stat st;
    if (stat(dir, &st)) {
        snprintf(err, errlen, "%s: its folder %s: %s", path, dir, strerror(errno));
        return -1;
    }
    if (!S_ISDIR(st.st_mode)) {
        snprintf(err, errlen, "%s: %s is not a folder", path, dir);
        return -1;
    }
    if (stat(path, &st) == 0 && !S_ISREG(st.st_mode)) {
        snprintf(err, errlen, "%s: not a regular file", path);
        return -1;
    }
    char tmp[1100];
    snprintf(tmp, sizeof tmp, "%s.tmp-XXXXXX", path);
    int fd = mkstemp(tmp);
    if (fd < 0) {
        snprintf(err, errlen, "%s: cannot create a file beside it (in %s): %s", path, dir, strerror(errno));
        return -1;
    }
    close(fd);
    unlink(tmp);
    return 0;
}

int state_remove_stale(const char *path)
{
    char dir[1024];
    folder_of(path, dir, sizeof dir);
    const char *slash = strrchr(path, '/');
    const char *base = slash ? slash + 1 : path;
    size_t bl = strlen(base);
    DIR *dh = opendir(dir);
    if (!dh)
        return 0;
    int n = 0;
    struct dirent *e;
    while ((e = readdir(dh))) {
        /* exactly BASE.tmp-XXXXXX, the names atomic_file_open gives its temporaries */
        const char *nm = e->d_name;
        if (strncmp(nm, base, bl) || strncmp(nm + bl, ".tmp-", 5) || strlen(nm + bl + 5) != 6)
            continue;
        char full[2048];
        snprintf(full, sizeof full, "%s/%s", dir, nm);
        struct stat st;
        if (lstat(full, &st) || !S_ISREG(st.st_mode))
            continue;
        if (unlink(full) == 0) {
            dlog(LOG_INFO, "removed %s, left by a save that did not finish", full);
            n++;
        }
    }
    closedir(dh);
    return n;
}

int state_save_grid(const char *path, const grid_t *g, const char *method, uint64_t epoch, uint64_t seq,
                    const char *src_uri, char *err, size_t errlen)
{
    grid_meta *meta = grid_meta_new();
    if (!meta) {
        snprintf(err, errlen, "%s: out of memory", path);
        return -1;
    }
    int rc = grid_meta_set(meta, GRID_META_METHOD, method) | grid_meta_set_u64(meta, GRID_META_EPOCH, epoch) |
             grid_meta_set_u64(meta, GRID_META_SEQUENCE, seq) | grid_meta_set(meta, GRID_META_SOURCE, src_uri);
    if (rc) {
        grid_meta_free(meta);
        snprintf(err, errlen, "%s: cannot build the metadata", path);
        return -1;
    }
    rc = grid_file_save(path, g, meta, err, errlen);
    grid_meta_free(meta);
    return rc;
}

int state_save(const char *path, const fccmeshd *d, char *err, size_t errlen)
{
    return state_save_grid(path, d->grid, d->ex->name, d->epoch, mesher_seq(d->mesher),
                           d->cfg.n_source ? d->cfg.source[0] : "", err, errlen);
}
