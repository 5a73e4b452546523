/* fuzz_common.h: what the libFuzzer harnesses (tests/fuzz/fuzz_*.c) share:
 * the invariant check (abort under libFuzzer, a cmocka failure when the
 * harness is compiled into tests/test_fuzz_regressions.c with
 * PF_FUZZ_IN_TEST), writing an input to a scratch file (the readers take
 * paths) and the checks every failed read must pass: a known status, a
 * non-empty one-line message and no result. */
#ifndef PULSEFIT_FUZZ_COMMON_H
#define PULSEFIT_FUZZ_COMMON_H

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "pulsefit/status.h"
#include "pulsefit/waveform.h"

#ifdef PF_FUZZ_IN_TEST
#define PF_FUZZ_CHECK(cond, what)                                   \
  do {                                                              \
    if (!(cond)) fail_msg("fuzz invariant failed: %s (%s)", what, #cond); \
  } while (0)
#else
#define PF_FUZZ_CHECK(cond, what)                                   \
  do {                                                              \
    if (!(cond)) {                                                  \
      fprintf(stderr, "fuzz invariant failed: %s (%s)\n", what, #cond); \
      abort();                                                      \
    }                                                               \
  } while (0)
#endif

/* A scratch directory for this process (made once, never removed while
 * the process runs; /tmp is cleaned by the system). */
static inline const char *pf_fuzz_dir(void) {
  static char dir[64];
  if (dir[0] == '\0') {
    snprintf(dir, sizeof dir, "/tmp/pf_fuzz_XXXXXX");
    if (mkdtemp(dir) == NULL) abort();
  }
  return dir;
}

/* Writes data[0..size) to DIR/name (replacing it); returns the path in
 * buf. Aborts when the scratch file cannot be written (not a finding). */
static inline const char *pf_fuzz_write(const char *name, const uint8_t *data, size_t size,
                                 char *buf, size_t bufsize) {
  snprintf(buf, bufsize, "%s/%s", pf_fuzz_dir(), name);
  FILE *f = fopen(buf, "wb");
  if (f == NULL) abort();
  if (size > 0 && fwrite(data, 1, size, f) != size) abort();
  if (fclose(f) != 0) abort();
  return buf;
}

/* A failed read: a known status other than PF_OK, and a one-line message. */
static inline void pf_fuzz_check_failure(enum pf_status st, const struct pf_error *err) {
  PF_FUZZ_CHECK(st > PF_OK && st <= PF_ERR_INTERNAL, "status is a known failure");
  PF_FUZZ_CHECK(err->msg[0] != '\0', "a failure has a message");
  PF_FUZZ_CHECK(strchr(err->msg, '\n') == NULL, "the message is one line");
  PF_FUZZ_CHECK(err->line >= 0, "line/sample numbers are not negative");
}

/* The outcome of pf_beat_read: a failure as above with no beat, or a beat
 * with samples, a positive finite rate and finite pressures. */
static inline void pf_fuzz_check_beat(enum pf_status st, const struct pf_beat *b,
                               const struct pf_error *err) {
  if (st != PF_OK) {
    pf_fuzz_check_failure(st, err);
    PF_FUZZ_CHECK(b == NULL, "no beat after a failure");
    return;
  }
  PF_FUZZ_CHECK(b != NULL && b->n > 0, "a beat has samples");
  PF_FUZZ_CHECK(isfinite(b->rate_hz) && b->rate_hz > 0, "the rate is positive");
  PF_FUZZ_CHECK(isfinite(b->period_s) && b->period_s > 0, "the period is positive");
  for (size_t i = 0; i < b->n; i++) {
    PF_FUZZ_CHECK(isfinite(b->p_mmhg[i]), "beat pressures are finite");
    PF_FUZZ_CHECK(isfinite(b->t_s[i]), "beat times are finite");
  }
}

/* Reads path as a beat with opts and checks the outcome. */
static inline void pf_fuzz_beat(const char *path, const struct pf_read_opts *opts) {
  struct pf_beat *b = (struct pf_beat *)1;
  struct pf_input_report rep;
  struct pf_error err = {0};
  enum pf_status st = pf_beat_read(path, opts, &b, &rep, &err);
  pf_fuzz_check_beat(st, b, &err);
  PF_FUZZ_CHECK(rep.n_warnings >= 0 && rep.n_warnings <= PF_MAX_WARNINGS,
                "warning count in range");
  pf_beat_free(b);
}

#endif
