#include "base/err.h"
#include <stdio.h>

int fcc_verr(char *err, size_t errlen, const char *who, const char *fmt, va_list ap)
{
    if (!err || !errlen)
        return -1;
    size_t k = 0;
    if (who) {
        int w = snprintf(err, errlen, "%s: ", who);
        if (w < 0 || (size_t)w >= errlen)
            return -1;
        k = (size_t)w;
    }
    vsnprintf(err + k, errlen - k, fmt, ap);
    return -1;
}

int fcc_err(char *err, size_t errlen, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fcc_verr(err, errlen, NULL, fmt, ap);
    va_end(ap);
    return -1;
}

int fcc_err_at(char *err, size_t errlen, const char *who, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fcc_verr(err, errlen, who, fmt, ap);
    va_end(ap);
    return -1;
}
