/* The libcamera backend's ops table (drivers/libcamera_source.c; camera work in
 * libcamera_glue.cpp). Always registered; says "not built in" when libcamera was absent. */
#ifndef FCCMESH_DRIVERS_LIBCAMERA_SOURCE_H
#define FCCMESH_DRIVERS_LIBCAMERA_SOURCE_H
#include "drivers/source.h"

extern const source_ops SOURCE_LIBCAMERA;

#endif
