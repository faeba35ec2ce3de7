/* The V4L2 backend's system-call seam: the six calls it makes on a device node, as a small
 * ops table with an opaque ctx. v4l2_sys_libc calls libc (the real /dev/videoN path); tests
 * pass an in-process fake device. Each call behaves like its libc namesake: -1 (or
 * MAP_FAILED for mmap) with errno set on failure. The backend retries EINTR itself. */
#ifndef FCCMESH_DRIVERS_V4L2_SYS_H
#define FCCMESH_DRIVERS_V4L2_SYS_H
#include <poll.h>
#include <stddef.h>
#include <sys/types.h>

typedef struct v4l2_sys {
    int (*open)(void *ctx, const char *path, int flags);
    int (*close)(void *ctx, int fd);
    int (*ioctl)(void *ctx, int fd, unsigned long request, void *arg);
    void *(*mmap)(void *ctx, size_t length, int prot, int flags, int fd, off_t offset);
    int (*munmap)(void *ctx, void *addr, size_t length);
    int (*poll)(void *ctx, struct pollfd *fds, nfds_t nfds, int timeout_ms);
    void *ctx;                                       /* passed back to every call */
} v4l2_sys;

extern const v4l2_sys v4l2_sys_libc;                 /* the real device node */

#endif
