/* version.h: the version of the pulsefit API. The macros are the version a
 * program was compiled against, pf_version() the one it runs with (they
 * differ when libpulsefit.so was upgraded under it). Semantic versioning;
 * while MAJOR is 0 the ABI may change with MINOR, and the soname of
 * libpulsefit.so follows it (libpulsefit.so.0.MINOR). */
/* Contract: pf_version returns a static string (never freed); both
 * functions are reentrant. */
#ifndef PULSEFIT_VERSION_H
#define PULSEFIT_VERSION_H

#include "pulsefit/export.h"

#define PF_VERSION_MAJOR 0
#define PF_VERSION_MINOR 1
#define PF_VERSION_PATCH 0

#define PF_VERSION_STR_(x) #x
#define PF_VERSION_STR(x) PF_VERSION_STR_(x)
/* "MAJOR.MINOR.PATCH", e.g. "0.1.0". */
#define PF_VERSION_STRING                                              \
  PF_VERSION_STR(PF_VERSION_MAJOR) "." PF_VERSION_STR(PF_VERSION_MINOR) "." \
  PF_VERSION_STR(PF_VERSION_PATCH)
#define PF_VERSION_NUMBER \
  (PF_VERSION_MAJOR * 10000 + PF_VERSION_MINOR * 100 + PF_VERSION_PATCH)

#ifdef __cplusplus
extern "C" {
#endif

/* The library's version, "MAJOR.MINOR.PATCH": a static string (do not
 * free), thread safe. */
PF_API const char *pf_version(void);

/* The same as one number, MAJOR * 10000 + MINOR * 100 + PATCH, to compare
 * with PF_VERSION_NUMBER. */
PF_API int pf_version_number(void);

#ifdef __cplusplus
}
#endif

#endif
