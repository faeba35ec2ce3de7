/* Parsing of a source URI's argument (the part after "scheme:"):
 *     [POSITIONAL][,]KEY=VAL,KEY=VAL,...
 * POSITIONAL is the text before the first comma when it holds no '=' (a device path, a
 * file name; commas cannot appear in it). Each getter marks its key used; after reading
 * every key a backend knows, source_args_check_unused() rejects the rest by name, so a
 * typo is a clear error and never silently ignored. Backends of every kind use this. */
#ifndef FCCMESH_DRIVERS_SOURCE_ARGS_H
#define FCCMESH_DRIVERS_SOURCE_ARGS_H
#include <stddef.h>
#include <stdint.h>

#define SOURCE_ARGS_MAX 32

typedef struct source_args {
    char positional[512];
    int n;
    struct {
        char key[32];
        char val[256];
        int used;
    } kv[SOURCE_ARGS_MAX];
} source_args;

/* 0, or -1 with a message ("empty key", "duplicate key", "too long", ...). */
int source_args_parse(source_args *a, const char *arg, char *err, size_t errlen);
/* The value of key, or def if absent. */
const char *source_args_str(source_args *a, const char *key, const char *def);
/* Numeric getters: absent -> def; present but not a number in [lo, hi] -> -1 with a message. */
int source_args_double(source_args *a, const char *key, double def, double lo, double hi, double *out, char *err,
                       size_t errlen);
int source_args_u64(source_args *a, const char *key, uint64_t def, uint64_t lo, uint64_t hi, uint64_t *out, char *err,
                    size_t errlen);
/* -1 with "unknown option 'K' (known: KNOWN)" if a key was never read. */
int source_args_check_unused(const source_args *a, const char *known, char *err, size_t errlen);

#endif
