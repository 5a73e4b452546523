/* fuzz_wfdb.c: libFuzzer harness of the WFDB reader (src/wave_wfdb.c):
 * header and data file through the whole path -> beat call. An input is
 * the text of the header r.hea, a NUL byte, then the bytes of the data
 * file r.dat (both written to a scratch directory; the header names its
 * data file, normally "r.dat"). Without a NUL the whole input is the
 * header and r.dat is empty. Read with the default signal choice and with
 * --signal ABP. */
#include <stdint.h>
#include <string.h>

#include "fuzz_common.h"
#include "pulsefit/waveform.h"

static int pf_fuzz_wfdb_one(const uint8_t *data, size_t size) {
  const uint8_t *nul = memchr(data, 0, size);
  size_t nh = nul ? (size_t)(nul - data) : size;
  char hea[128], dat[128];
  pf_fuzz_write("r.hea", data, nh, hea, sizeof hea);
  pf_fuzz_write("r.dat", nul ? nul + 1 : data, nul ? size - nh - 1 : 0, dat, sizeof dat);
  struct pf_read_opts o;
  pf_read_opts_init(&o);
  o.format = PF_FMT_WFDB;
  pf_fuzz_beat(hea, &o);
  o.signal = "ABP";
  pf_fuzz_beat(hea, &o);
  return 0;
}

#ifndef PF_FUZZ_IN_TEST
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  return pf_fuzz_wfdb_one(data, size);
}
#endif
