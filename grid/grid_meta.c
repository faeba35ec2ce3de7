/* The metadata of grid and state files (grid_file.h): an ordered set of key = value
 * strings, keys [a-z0-9_.-], values UTF-8 without control characters. */
#include "grid/grid_meta_int.h"
#include <stdio.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

grid_meta *grid_meta_new(void) { return calloc(1, sizeof(grid_meta)); }

void grid_meta_free(grid_meta *m)
{
    if (!m)
        return;
    for (size_t i = 0; i < m->n; i++) {
        free(m->key[i]);
        free(m->val[i]);
    }
    free(m->key);
    free(m->val);
    free(m);
}

int gmeta_key_valid(const char *k, size_t n)
{
    if (n < 1 || n > GRID_META_KEY_MAX)
        return 0;
    for (size_t i = 0; i < n; i++) {
        char c = k[i];
        if (!((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
              c == '.' || c == '-'))
            return 0;
    }
    return 1;
}

int gmeta_value_valid(const char *v, size_t n)
{
    return n <= GRID_META_VALUE_MAX && memchr(v, 0, n) == NULL;
}

long gmeta_index(const grid_meta *m, const char *key, size_t klen)
{
    for (size_t i = 0; i < m->n; i++)
        if (strlen(m->key[i]) == klen && !memcmp(m->key[i], key, klen))
            return (long)i;
    return -1;
}

static char *dup_n(const char *s, size_t n)
{
    char *d = malloc(n + 1);
    if (d) {
        memcpy(d, s, n);
        d[n] = 0;
    }
    return d;
}

/* Set key (klen bytes) to value (vlen bytes); both already validated. */
int gmeta_set_n(grid_meta *m, const char *key, size_t klen, const char *value, size_t vlen)
{
    char *v = dup_n(value, vlen);
    if (!v)
        return -2;
    long i = gmeta_index(m, key, klen);
    if (i >= 0) {
        free(m->val[i]);
        m->val[i] = v;
        return 0;
    }
    if (m->n == GRID_META_COUNT_MAX) {
        free(v);
        return -1;
    }
    if (m->n == m->cap) {
        size_t cap = m->cap ? 2 * m->cap : 8;
        char **nk = realloc(m->key, cap * sizeof *nk);
        if (!nk) {
            free(v);
            return -2;
        }
        m->key = nk;
        char **nv = realloc(m->val, cap * sizeof *nv);
        if (!nv) {
            free(v);
            return -2;
        }
        m->val = nv;
        m->cap = cap;
    }
    char *k = dup_n(key, klen);
    if (!k) {
        free(v);
        return -2;
    }
    m->key[m->n] = k;
    m->val[m->n] = v;
    m->n++;
    return 0;
}

int grid_meta_set(grid_meta *m, const char *key, const char *value)
{
    if (!m || !key || !value)
        return -1;
    size_t kl = strlen(key), vl = strlen(value);
    if (!gmeta_key_valid(key, kl) || !gmeta_value_valid(value, vl))
        return -1;
    return gmeta_set_n(m, key, kl, value, vl);
}

int grid_meta_set_u64(grid_meta *m, const char *key, uint64_t value)
{
    char buf[24];
    snprintf(buf, sizeof buf, "%llu", (unsigned long long)value);
    return grid_meta_set(m, key, buf);
}

const char *grid_meta_get(const grid_meta *m, const char *key)
{
    if (!m || !key)
        return NULL;
    long i = gmeta_index(m, key, strlen(key));
    return i >= 0 ? m->val[i] : NULL;
}

int grid_meta_get_u64(const grid_meta *m, const char *key, uint64_t *out)
{
    const char *v = grid_meta_get(m, key);
    if (!v || !*v || strlen(v) > 20)
        return -1;
    uint64_t x = 0;
    for (const char *p = v; *p; p++) {
        if (*p < '0' || *p > '9')
            return -1;
        unsigned d = (unsigned)(*p - '0');
        if (x > (UINT64_MAX - d) / 10)
            return -1;
        x = x * 10 + d;
    }
    *out = x;
    return 0;
}

int grid_meta_remove(grid_meta *m, const char *key)
{
    if (!m || !key)
        return -1;
    long i = gmeta_index(m, key, strlen(key));
    if (i < 0)
        return -1;
    free(m->key[i]);
    free(m->val[i]);
    memmove(m->key + i, m->key + i + 1, (m->n - (size_t)i - 1) * sizeof *m->key);
    memmove(m->val + i, m->val + i + 1, (m->n - (size_t)i - 1) * sizeof *m->val);
    m->n--;
    return 0;
}

size_t grid_meta_count(const grid_meta *m) { return m ? m->n : 0; }
const char *grid_meta_key_at(const grid_meta *m, size_t i) { return m && i < m->n ? m->key[i] : NULL; }
const char *grid_meta_value_at(const grid_meta *m, size_t i) { return m && i < m->n ? m->val[i] : NULL; }
