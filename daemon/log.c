/* Logging to stderr with a level filter: "fccmeshd: LEVEL: message". */
#include <stdarg.h>
#include <stdio.h>
#include "daemon/daemon.h"

static log_level g_level = LOG_INFO;

void dlog_set_level(log_level lvl) { g_level = lvl; }

void dlog(log_level lvl, const char *fmt, ...)
{
    static const char *names[] = {"error", "warning", "info", "debug"};
    if (lvl > g_level)
        return;
    char line[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    fprintf(stderr, "fccmeshd: %s: %s\n", names[lvl], line);
}
