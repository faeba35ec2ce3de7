#include "base/frame.h"
#include <stdio.h>

const char *frame_format_name(frame_format f)
{
    switch (f) {
    case FRAME_Z16: return "Z16";
    case FRAME_F32: return "F32";
    case FRAME_Y16: return "Y16";
    case FRAME_GREY: return "GREY";
    }
    return "?";
}

int frame_format_bpp(frame_format f)
{
    switch (f) {
    case FRAME_Z16:
    case FRAME_Y16: return 2;
    case FRAME_F32: return 4;
    case FRAME_GREY: return 1;
    }
    return 0;
}

int frame_validate(const frame *f, char *err, size_t errlen)
{
    int bpp = frame_format_bpp(f->format);
    if (!bpp) {
        snprintf(err, errlen, "unknown frame format %d", (int)f->format);
        return -1;
    }
    if (!f->width || !f->height || f->width > 16384 || f->height > 16384) {
        snprintf(err, errlen, "bad frame size %ux%u", f->width, f->height);
        return -1;
    }
    if (f->stride < (uint64_t)f->width * (uint64_t)bpp) {
        snprintf(err, errlen, "stride %u below width %u x %d bytes", f->stride, f->width, bpp);
        return -1;
    }
    if (!f->data || f->size < (uint64_t)f->stride * f->height) {
        snprintf(err, errlen, "buffer of %zu bytes, %llu needed for %ux%u %s", f->size,
                 (unsigned long long)f->stride * f->height, f->width, f->height, frame_format_name(f->format));
        return -1;
    }
    return 0;
}
