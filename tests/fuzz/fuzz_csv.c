/* fuzz_csv.c: libFuzzer harness of the generic CSV/TSV waveform reader
 * (src/wave_csv.c over src/csv_io.c), through the whole path -> beat call
 * (validation, jitter resampling, beat detection and averaging in
 * waveform.c and beat.c). Each input is read twice: with the defaults and
 * with --rate 125 (the headerless one-column layout). Invariants: see
 * pf_fuzz_check_beat in fuzz_common.h. */
#include <stdint.h>

#include "fuzz_common.h"
#include "pulsefit/waveform.h"

static int pf_fuzz_csv_one(const uint8_t *data, size_t size) {
  char path[128];
  pf_fuzz_write("in.csv", data, size, path, sizeof path);
  struct pf_read_opts o;
  pf_read_opts_init(&o);
  o.format = PF_FMT_CSV;
  pf_fuzz_beat(path, &o);
  o.rate_hz = 125;
  pf_fuzz_beat(path, &o);
  return 0;
}

#ifndef PF_FUZZ_IN_TEST
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  return pf_fuzz_csv_one(data, size);
}
#endif
