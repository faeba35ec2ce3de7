/* Error text: every function that can fail writes its reason into a caller's buffer
 * (char *err, size_t errlen) through these. A NULL or zero-sized buffer is fine (nothing is
 * written); the text is cut to fit. */
#ifndef FCCMESH_BASE_ERR_H
#define FCCMESH_BASE_ERR_H
#include <stdarg.h>
#include <stddef.h>

#if defined(__GNUC__) || defined(__clang__)
#define FCC_PRINTF(f, a) __attribute__((format(printf, f, a)))
#else
#define FCC_PRINTF(f, a)
#endif

/* err = the formatted text. Returns -1, so `return fcc_err(err, errlen, ...);` fails a call. */
int fcc_err(char *err, size_t errlen, const char *fmt, ...) FCC_PRINTF(3, 4);
/* err = "WHO: " then the formatted text (nothing more if WHO alone fills the buffer). -1. */
int fcc_err_at(char *err, size_t errlen, const char *who, const char *fmt, ...) FCC_PRINTF(4, 5);
/* The va_list form of both (who NULL: no prefix). -1. */
int fcc_verr(char *err, size_t errlen, const char *who, const char *fmt, va_list ap) FCC_PRINTF(4, 0);

#endif
