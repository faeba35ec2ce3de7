/* The v4l2 backend: `v4l2:/dev/videoN[,format=Z16|Y16|GREY][,width=W,height=H][,buffers=N]
 * [,fx=,fy=,cx=,cy=][,threshold=T][,backoff_ms=B][,backoff_max_ms=M]`.
 * open: capability check (VIDEO_CAPTURE + STREAMING), format negotiation (Z16 depth, Y16 or
 * GREY slices; anything else is refused naming what the device offers). start: mmap
 * streaming with N buffers (default 4). next: poll, DQBUF, hand the buffer out until the next
 * call, timestamps from the driver (CLOCK_MONOTONIC). Malformed buffers (error flag, short or
 * oversized bytesused) are counted and requeued. A source-change event renegotiates the
 * format. Device loss (ENODEV, EIO, POLLERR) closes the node and reopens it with exponential
 * backoff inside next(), which still honours its timeout; each reopen is counted in
 * c.reopens and logged to stderr. The pollable fd changes on reopen: ask source_fd() again. */
#ifndef FCCMESH_DRIVERS_V4L2_H
#define FCCMESH_DRIVERS_V4L2_H
#include "drivers/source.h"
#include "drivers/v4l2_sys.h"

extern const source_ops SOURCE_V4L2;

/* open with an explicit system-call seam (SOURCE_V4L2.open uses &v4l2_sys_libc);
 * s->ops must already be &SOURCE_V4L2. 0, or SOURCE_ERR with a message in s->err. */
int v4l2_open_with(source *s, const char *arg, const v4l2_sys *sys);

#endif
