/* v4l2_sys_libc: the seam's real implementation, straight onto libc. */
#include "drivers/v4l2_sys.h"
#include <fcntl.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

static int sys_open(void *ctx, const char *path, int flags) { (void)ctx; return open(path, flags); }
static int sys_close(void *ctx, int fd) { (void)ctx; return close(fd); }
static int sys_ioctl(void *ctx, int fd, unsigned long request, void *arg)
{
    (void)ctx;
    return ioctl(fd, request, arg);
}
static void *sys_mmap(void *ctx, size_t length, int prot, int flags, int fd, off_t offset)
{
    (void)ctx;
    return mmap(NULL, length, prot, flags, fd, offset);
}
static int sys_munmap(void *ctx, void *addr, size_t length) { (void)ctx; return munmap(addr, length); }
static int sys_poll(void *ctx, struct pollfd *fds, nfds_t nfds, int timeout_ms)
{
    (void)ctx;
    return poll(fds, nfds, timeout_ms);
}

const v4l2_sys v4l2_sys_libc = {
    sys_open, sys_close, sys_ioctl, sys_mmap, sys_munmap, sys_poll, NULL,
};
