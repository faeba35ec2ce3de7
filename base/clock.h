/* The monotonic clock (CLOCK_MONOTONIC), the one time source for timeouts, pacing, latency
 * and benchmark timings. */
#ifndef FCCMESH_BASE_CLOCK_H
#define FCCMESH_BASE_CLOCK_H
#include <stdint.h>
#include <time.h>

static inline uint64_t fcc_now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000u + (uint64_t)ts.tv_nsec;
}
/* whole milliseconds */
static inline uint64_t fcc_now_ms(void) { return fcc_now_ns() / 1000000u; }
/* seconds, for measured durations */
static inline double fcc_now_s(void) { return (double)fcc_now_ns() * 1e-9; }
/* A time of this clock as a timespec (absolute deadlines: pthread_cond_timedwait on a
 * condition variable set to CLOCK_MONOTONIC). */
static inline struct timespec fcc_timespec(uint64_t ns)
{
    struct timespec ts = {(time_t)(ns / 1000000000u), (long)(ns % 1000000000u)};
    return ts;
}

#endif
