#include "base/atomic_file.h"
#include "base/err.h"
#include <errno.h>
#include <fcntl.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

static void say(char *err, size_t errlen, const char *path, const char *what, int e)
{
    fcc_err_at(err, errlen, path, "%s%s%s", what, e ? ": " : "", e ? strerror(e) : "");
}

FILE *atomic_file_open(atomic_file *a, const char *path, char *err, size_t errlen)
{
    memset(a, 0, sizeof *a);
    a->path = path;
    size_t pl = strlen(path);
    a->tmp = malloc(pl + 12);
    if (!a->tmp) {
        say(err, errlen, path, "out of memory", 0);
        return NULL;
    }
    memcpy(a->tmp, path, pl);
    memcpy(a->tmp + pl, ".tmp-XXXXXX", 12);
    int fd = mkstemp(a->tmp);
    if (fd < 0) {
        say(err, errlen, path, "cannot create a temporary file beside it", errno);
        free(a->tmp);
        a->tmp = NULL;
        return NULL;
    }
    a->f = fdopen(fd, "wb");
    if (!a->f) {
        say(err, errlen, path, "fdopen failed", errno);
        close(fd);
        unlink(a->tmp);
        free(a->tmp);
        a->tmp = NULL;
    }
    return a->f;
}

void atomic_file_abort(atomic_file *a)
{
    if (a->f)
        fclose(a->f);
    if (a->tmp) {
        unlink(a->tmp);
        free(a->tmp);
    }
    memset(a, 0, sizeof *a);
}

static void sync_folder(const char *path)
{
    const char *slash = strrchr(path, '/');
    char dir[4096] = ".";
    if (slash) {
        size_t n = slash == path ? 1 : (size_t)(slash - path);
        if (n >= sizeof dir)
            return;
        memcpy(dir, path, n);
        dir[n] = 0;
    }
    int fd = open(dir, O_RDONLY | O_DIRECTORY);
    if (fd >= 0) { /* best effort: makes the rename durable */
        fsync(fd);
        close(fd);
    }
}

int atomic_file_commit(atomic_file *a, char *err, size_t errlen)
{
    const char *what = NULL;
    int e = 0, fd = fileno(a->f);
    if (fflush(a->f) || ferror(a->f))
        e = errno, what = "write failed";
    else if (fchmod(fd, 0644))
        e = errno, what = "chmod failed";
    else if (fsync(fd))
        e = errno, what = "fsync failed";
    if (fclose(a->f) && !what)
        e = errno, what = "close failed";
    a->f = NULL;
    if (!what && rename(a->tmp, a->path))
        e = errno, what = "rename failed";
    if (what) {
        say(err, errlen, a->path, what, e);
        atomic_file_abort(a);
        return -1;
    }
    free(a->tmp);
    a->tmp = NULL;
    sync_folder(a->path);
    return 0;
}
