/* status.h: the status codes every fallible pulsefit function returns, and
 * the optional error record that carries the details (file, line, key and a
 * message) to the caller. The library never prints; the CLI formats this. */
/* Contract (every header of include/pulsefit/ follows it; pulsefit(3)):
 * - Ownership: the caller owns every struct it passes. A function that
 *   allocates says so ("the caller frees *out with pf_X_free"); a pointer
 *   it returns into its own static tables is const and never freed. The
 *   large records (struct pf_params 15 KB, struct pf_fit_result 108 KB)
 *   are passed by pointer, never by value.
 * - Threads: no function keeps mutable global state, so every function is
 *   reentrant: calls on distinct objects may run in parallel threads; one
 *   object is used by one thread at a time unless it is passed const.
 *   Before the first call, once, in the main thread: pf_init().
 * - Errors: a fallible function returns enum pf_status and fills the
 *   optional struct pf_error; the library never prints or exits.
 * - Units: SI inside (pressure in Pa) except where a name says otherwise
 *   (p_mmhg, rmse_mmhg).
 * - Stack: small, except pf_fit_run (fit.h, PF_FIT_STACK_BYTES). */
#ifndef PULSEFIT_STATUS_H
#define PULSEFIT_STATUS_H

#include <stddef.h>
#include "pulsefit/export.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Status of a library call. PF_OK is zero; everything else is a failure. */
enum pf_status {
  PF_OK = 0,          /* success */
  PF_ERR_NOMEM,       /* an allocation failed */
  PF_ERR_IO,          /* a file could not be opened, read or written */
  PF_ERR_PARSE,       /* malformed input: syntax, unknown key, bad number */
  PF_ERR_INVALID,     /* well-formed input with a value outside its domain */
  PF_ERR_DOMAIN,      /* the model cannot be evaluated at these parameters */
  PF_ERR_NOCONV,      /* an iterative method did not converge */
  PF_ERR_INTERNAL     /* a foreign library failed unexpectedly */
};

#define PF_ERROR_TEXT_MAX 512

/* Details of a failure. Every field is optional: empty string / 0 = unknown. */
struct pf_error {
  char file[PF_ERROR_TEXT_MAX]; /* input file the problem is in */
  long line;                    /* 1-based line (or sample) number, 0 = none */
  char key[64];                 /* parameter key or column, "" = none */
  char msg[PF_ERROR_TEXT_MAX];  /* one line saying what is wrong */
};

/* Fills err (if non-NULL) with file, line and a printf-style message, and
 * returns status so a caller can write `return pf_error_set(...)`.
 * file may be NULL. */
PF_API enum pf_status pf_error_set(struct pf_error *err, enum pf_status status,
                                   const char *file, long line, const char *fmt, ...)
           __attribute__((format(printf, 5, 6)));

/* Clears err (if non-NULL). */
PF_API void pf_error_clear(struct pf_error *err);

/* Formats err as "FILE:LINE: msg" (omitting what is unknown) into buf.
 * Returns buf. */
PF_API char *pf_error_format(const struct pf_error *err, char *buf, size_t size);

/* Sets up the process for the library, once, before the first other call
 * (in the main thread, before starting threads that call pulsefit): turns
 * GSL's default error handler, which aborts the process, off (the library
 * checks every GSL status and returns PF_ERR_*). This is the one piece of
 * process-wide state the library touches; a program that installs its own
 * GSL handler need not call it. Idempotent. */
PF_API void pf_init(void);

/* A short constant name for a status ("ok", "out of memory", ...). */
PF_API const char *pf_status_string(enum pf_status status);

#ifdef __cplusplus
}
#endif

#endif
