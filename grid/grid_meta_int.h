/* grid_meta internals shared by grid_meta.c and the file decoder (grid_file.c). */
#ifndef FCCMESH_GRID_META_INT_H
#define FCCMESH_GRID_META_INT_H
#include <stddef.h>
#include "grid/grid_file.h"

struct grid_meta {
    char **key, **val;
    size_t n, cap;
};

int gmeta_key_valid(const char *k, size_t n);     /* 1..GRID_META_KEY_MAX of [A-Za-z0-9_.-] */
int gmeta_value_valid(const char *v, size_t n);   /* no control characters */
long gmeta_index(const grid_meta *m, const char *key, size_t klen);   /* -1: absent */
int gmeta_set_n(grid_meta *m, const char *key, size_t klen, const char *value, size_t vlen);

#endif
