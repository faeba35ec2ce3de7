/* Atomic file replacement: write into a temporary file beside the target, then commit
 * (flush, mode 0644, fsync, rename over the target, fsync the folder). Readers see the old
 * file or the new one, never a part. Errors name the target and the step that failed. */
#ifndef FCCMESH_BASE_ATOMIC_FILE_H
#define FCCMESH_BASE_ATOMIC_FILE_H
#include <stddef.h>
#include <stdio.h>

typedef struct atomic_file {
    FILE *f;        /* write here between open and commit */
    char *tmp;      /* the temporary path */
    const char *path;
} atomic_file;

/* NULL with a message in err on failure. */
FILE *atomic_file_open(atomic_file *a, const char *path, char *err, size_t errlen);
/* 0, or -1 with a message (the temporary file is removed either way). */
int atomic_file_commit(atomic_file *a, char *err, size_t errlen);
/* Give up: close and remove the temporary file; the target is untouched. */
void atomic_file_abort(atomic_file *a);

#endif
