/* Frame pacing behind a pollable fd. A paced pacer is a CLOCK_MONOTONIC timerfd armed for
 * the absolute time the next frame is due (so rates do not drift); an unpaced one is an
 * eventfd that is always readable ("as fast as possible"). Backends arm it after each frame
 * and hand its fd out as the source's fd. */
#ifndef FCCMESH_DRIVERS_PACER_H
#define FCCMESH_DRIVERS_PACER_H
#include <stdint.h>

typedef struct pacer {
    int fd;      /* timerfd (paced) or eventfd (unpaced); -1 if closed */
    int paced;
} pacer;

int pacer_init(pacer *p, int paced);          /* 0, or -1 (errno) */
void pacer_close(pacer *p);
int pacer_arm(pacer *p, uint64_t due_ns);     /* readable from due_ns on (absolute) */
/* Wait until due: 1 due (and consumed), 0 timeout (timeout_ms < 0: wait forever), -1 error. */
int pacer_wait(pacer *p, int timeout_ms);

#endif
