/* fuzz_velocity.c: libFuzzer harness of the velocity recording reader
 * (src/input/velocity.c over src/io/csv_io.c, pf_velocity_read).
 * Invariants: a failure has a known status, a one-line message and no
 * beat; a beat has >= 4 samples, t_s[0] = 0, increasing finite times, a
 * positive finite rate and period, finite velocities of at most 10 m/s,
 * and the unit "m/s" or "cm/s". */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "fuzz_common.h"
#include "pulsefit/waveform.h"

static int pf_fuzz_velocity_one(const uint8_t *data, size_t size) {
  char path[128];
  pf_fuzz_write("in_u.csv", data, size, path, sizeof path);
  struct pf_velocity_beat *v = NULL;
  struct pf_error err = {0};
  enum pf_status st = pf_velocity_read(path, &v, &err);
  if (st != PF_OK) {
    pf_fuzz_check_failure(st, &err);
    PF_FUZZ_CHECK(v == NULL, "no beat after a failure");
    return 0;
  }
  PF_FUZZ_CHECK(v != NULL && v->n >= 4, "a beat of at least 4 samples");
  PF_FUZZ_CHECK(v->t_s[0] == 0, "the first sample is t = 0");
  for (size_t j = 0; j < v->n; j++) {
    PF_FUZZ_CHECK(isfinite(v->t_s[j]) && (j == 0 || v->t_s[j] > v->t_s[j - 1]),
                  "times increase");
    PF_FUZZ_CHECK(isfinite(v->u_m_s[j]) && fabs(v->u_m_s[j]) <= 10, "velocities finite, <= 10 m/s");
  }
  PF_FUZZ_CHECK(v->rate_hz > 0 && isfinite(v->rate_hz) && v->period_s > 0 && isfinite(v->period_s),
                "rate and period positive, finite");
  PF_FUZZ_CHECK(strcmp(v->unit, "m/s") == 0 || strcmp(v->unit, "cm/s") == 0 ||
                    strcmp(v->unit, "mm/s") == 0, "a known unit");
  pf_velocity_free(v);
  return 0;
}

#ifndef PF_FUZZ_IN_TEST
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  return pf_fuzz_velocity_one(data, size);
}
#endif
