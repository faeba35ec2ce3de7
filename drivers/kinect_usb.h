/* The usb backend: `usb:kinect[:SERIAL][,fx=,fy=,cx=,cy=][,backoff_ms=B]`, the Kinect v1
 * camera device (USB 045e:02ae) through libusb-1.0.
 * open: find the camera (by serial if given; the serial is read from sysfs, so no device is
 * opened just to be compared), open it, claim interface 0. No camera -> an error naming the
 * serials seen. start: the camera's register commands for 11-bit 640x480 depth at 30 Hz, then
 * isochronous transfers on endpoint 0x82; a libusb event thread reassembles packets
 * (drivers/kinect_stream.h) and hands finished frames over through an eventfd (source_fd).
 * Frames are Z16 millimetres (raw readings converted, 0 = none), CLOCK_MONOTONIC timestamps.
 * Incomplete frames are counted in c.malformed. Detach (hotplug, or a transfer reporting
 * NO_DEVICE) -> close; the camera is reopened when it comes back (hotplug arrival, or polling
 * with backoff where hotplug is unsupported), counted in c.reopens and logged.
 * Without libusb at build time the backend registers and open() says so. */
#ifndef FCCMESH_DRIVERS_KINECT_USB_H
#define FCCMESH_DRIVERS_KINECT_USB_H
#include "drivers/source.h"

#define KINECT_USB_VID 0x045e
#define KINECT_USB_PID_CAMERA 0x02ae

extern const source_ops SOURCE_USB;

#endif
