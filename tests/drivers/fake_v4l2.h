/* An in-process fake V4L2 capture device behind the v4l2_sys seam (drivers/v4l2_sys.h).
 * It answers QUERYCAP/ENUM_FMT/G_FMT/S_FMT/REQBUFS/QUERYBUF/QBUF/DQBUF/STREAMON/STREAMOFF/
 * SUBSCRIBE_EVENT/DQEVENT, lends malloc'd memory as "mmap" buffers, and plays a script: one
 * step per DQBUF (frames, EAGAIN, ENODEV with the node gone for N opens, EIO, short, oversized
 * and error-flagged buffers, a format change raised as a source-change event). poll never
 * sleeps: nothing ready means an immediate timeout. Each filled buffer carries a key (the
 * count of buffers filled so far) from which its pixels follow: fake_v4l2_pixel(). */
#ifndef FCCMESH_TESTS_FAKE_V4L2_H
#define FCCMESH_TESTS_FAKE_V4L2_H
#include <stdint.h>
#include "drivers/v4l2_sys.h"

typedef enum {
    FV_FRAME,        /* a good frame */
    FV_EAGAIN,       /* DQBUF fails with EAGAIN once */
    FV_ENODEV,       /* the device vanishes; the next a opens fail with ENOENT, then it is back */
    FV_EIO,          /* DQBUF fails with EIO (the node stays) */
    FV_SHORT,        /* bytesused = half the image */
    FV_OVERSIZE,     /* bytesused beyond the buffer's length */
    FV_ERRFLAG,      /* V4L2_BUF_FLAG_ERROR set */
    FV_FMT_CHANGE,   /* the format becomes a x b (pixel format fourcc c if nonzero) */
    FV_UNPLUG,       /* seen by poll: the device vanishes (POLLERR, then ENODEV); back after a opens */
} fv_kind;

typedef struct fv_step { fv_kind kind; uint32_t a, b, c; } fv_step;

#define FV_MAX_BUFS 32

typedef struct fake_v4l2 {
    v4l2_sys sys;                /* ctx points back here */
    /* configuration */
    uint32_t caps;               /* device capabilities */
    uint32_t formats[8];         /* offered pixel formats */
    int nformats;
    uint32_t fourcc, w, h;       /* current format */
    unsigned max_bufs;
    const fv_step *script;
    size_t nscript, pos;
    /* state */
    int fd;                      /* open descriptor, -1 if closed */
    int gone;
    unsigned gone_opens_left;
    int streaming;
    struct { uint8_t *mem; size_t len; int queued; int mapped; uint32_t key; } bufs[FV_MAX_BUFS];
    unsigned nbuf;
    unsigned fifo[FV_MAX_BUFS];
    unsigned fifo_n;
    uint32_t seq;                /* device sequence, reset by STREAMON */
    uint32_t key;                /* buffers filled, never reset */
    int event_pending;
    /* counts for the tests */
    unsigned opens, failed_opens, closes, streamons, mapped;
} fake_v4l2;

/* A device offering the given formats (current: the first), with capture + streaming caps. */
void fake_v4l2_init(fake_v4l2 *f, const uint32_t *formats, int nformats, uint32_t w, uint32_t h,
                    const fv_step *script, size_t nscript);
void fake_v4l2_free(fake_v4l2 *f);
/* The value of pixel (x, y) of the buffer with this key, truncated to the format's width. */
uint16_t fake_v4l2_pixel(uint32_t key, uint32_t x, uint32_t y);
/* The key of the buffer whose memory starts at data, or UINT32_MAX. */
uint32_t fake_v4l2_key_of(const fake_v4l2 *f, const void *data);
/* Timestamp (microseconds) the fake stamps on the buffer with this key. */
uint64_t fake_v4l2_ts_us(uint32_t key);

#endif
