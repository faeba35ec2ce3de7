#include "drivers/pacer.h"
#include <errno.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/timerfd.h>
#include <time.h>
#include <unistd.h>

int pacer_init(pacer *p, int paced)
{
    p->paced = paced;
    if (paced)
        p->fd = timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC);
    else
        p->fd = eventfd(1, EFD_NONBLOCK | EFD_CLOEXEC); /* never read: stays readable */
    return p->fd < 0 ? -1 : 0;
}

void pacer_close(pacer *p)
{
    if (p->fd >= 0)
        close(p->fd);
    p->fd = -1;
}

int pacer_arm(pacer *p, uint64_t due_ns)
{
    if (!p->paced)
        return 0;
    if (!due_ns)
        due_ns = 1; /* an all-zero value would disarm */
    struct itimerspec its = {0};
    its.it_value.tv_sec = (time_t)(due_ns / 1000000000u);
    its.it_value.tv_nsec = (long)(due_ns % 1000000000u);
    return timerfd_settime(p->fd, TFD_TIMER_ABSTIME, &its, NULL);
}

int pacer_wait(pacer *p, int timeout_ms)
{
    if (!p->paced)
        return 1;
    for (;;) {
        struct pollfd pfd = {.fd = p->fd, .events = POLLIN};
        int r = poll(&pfd, 1, timeout_ms);
        if (r < 0 && errno == EINTR)
            continue;
        if (r < 0)
            return -1;
        if (r == 0)
            return 0;
        uint64_t n;
        if (read(p->fd, &n, sizeof n) == (ssize_t)sizeof n)
            return 1;
        if (errno == EAGAIN || errno == EINTR)
            continue;
        return -1;
    }
}
