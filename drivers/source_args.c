#include "drivers/source_args.h"
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int source_args_parse(source_args *a, const char *arg, char *err, size_t errlen)
{
    memset(a, 0, sizeof *a);
    const char *p = arg ? arg : "";
    const char *comma = strchr(p, ',');
    size_t first = comma ? (size_t)(comma - p) : strlen(p);
    if (!memchr(p, '=', first)) {
        if (first >= sizeof a->positional) {
            snprintf(err, errlen, "'%.40s...' is too long", p);
            return -1;
        }
        memcpy(a->positional, p, first);
        a->positional[first] = 0;
        p += first;
        if (*p == ',')
            p++;
    }
    while (*p) {
        const char *end = strchr(p, ',');
        size_t len = end ? (size_t)(end - p) : strlen(p);
        const char *eq = memchr(p, '=', len);
        if (!len) {
            snprintf(err, errlen, "empty option (two commas in a row?)");
            return -1;
        }
        if (!eq) {
            snprintf(err, errlen, "option '%.*s' has no '=VALUE'", (int)len, p);
            return -1;
        }
        size_t klen = (size_t)(eq - p), vlen = len - klen - 1;
        if (!klen) {
            snprintf(err, errlen, "option '%.*s' has an empty name", (int)len, p);
            return -1;
        }
        if (klen >= sizeof a->kv[0].key || vlen >= sizeof a->kv[0].val) {
            snprintf(err, errlen, "option '%.*s' is too long", (int)(len > 40 ? 40 : len), p);
            return -1;
        }
        if (a->n == SOURCE_ARGS_MAX) {
            snprintf(err, errlen, "more than %d options", SOURCE_ARGS_MAX);
            return -1;
        }
        for (int i = 0; i < a->n; i++)
            if (strlen(a->kv[i].key) == klen && !memcmp(a->kv[i].key, p, klen)) {
                snprintf(err, errlen, "option '%.*s' given twice", (int)klen, p);
                return -1;
            }
        memcpy(a->kv[a->n].key, p, klen);
        memcpy(a->kv[a->n].val, eq + 1, vlen);
        a->n++;
        p += len;
        if (*p == ',') {
            p++;
            if (!*p) {
                snprintf(err, errlen, "trailing comma");
                return -1;
            }
        }
    }
    return 0;
}

static const char *lookup(source_args *a, const char *key)
{
    for (int i = 0; i < a->n; i++)
        if (!strcmp(a->kv[i].key, key)) {
            a->kv[i].used = 1;
            return a->kv[i].val;
        }
    return NULL;
}

const char *source_args_str(source_args *a, const char *key, const char *def)
{
    const char *v = lookup(a, key);
    return v ? v : def;
}

int source_args_double(source_args *a, const char *key, double def, double lo, double hi, double *out, char *err,
                       size_t errlen)
{
    const char *v = lookup(a, key);
    if (!v) {
        *out = def;
        return 0;
    }
    char *end;
    errno = 0;
    double d = strtod(v, &end);
    if (!*v || *end || errno || !isfinite(d) || d < lo || d > hi) {
        snprintf(err, errlen, "option %s=%s: expected a number in [%g, %g]", key, v, lo, hi);
        return -1;
    }
    *out = d;
    return 0;
}

int source_args_u64(source_args *a, const char *key, uint64_t def, uint64_t lo, uint64_t hi, uint64_t *out, char *err,
                    size_t errlen)
{
    const char *v = lookup(a, key);
    if (!v) {
        *out = def;
        return 0;
    }
    char *end;
    errno = 0;
    unsigned long long d = strtoull(v, &end, 10);
    if (!*v || *v == '-' || *v == '+' || *end || errno || d < lo || d > hi) {
        snprintf(err, errlen, "option %s=%s: expected an integer in [%llu, %llu]", key, v, (unsigned long long)lo,
                 (unsigned long long)hi);
        return -1;
    }
    *out = d;
    return 0;
}

int source_args_check_unused(const source_args *a, const char *known, char *err, size_t errlen)
{
    for (int i = 0; i < a->n; i++)
        if (!a->kv[i].used) {
            snprintf(err, errlen, "unknown option '%s' (known: %s)", a->kv[i].key, known);
            return -1;
        }
    return 0;
}
