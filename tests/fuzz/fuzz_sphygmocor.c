/* fuzz_sphygmocor.c: libFuzzer harness of both SphygmoCor layouts
 * (src/wave_sphygmocor.c): the waveform export (*_pwa.txt) read as a beat
 * for two of its signals (radial-avg, the default single beat, and aortic,
 * the continuous signal), its header's patient id and date-time
 * (pf_pwa_header_read), and the summary export (pf_summary_read). A
 * summary that reads has consistent rows and cells. */
#include <stdint.h>
#include <string.h>

#include "fuzz_common.h"
#include "pulsefit/waveform.h"

/* The summary layout: rows, columns and cells agree. */
static void pf_fuzz_summary(const char *path) {
  struct pf_summary *s = (struct pf_summary *)1;
  struct pf_error err = {0};
  enum pf_status st = pf_summary_read(path, &s, &err);
  if (st != PF_OK) {
    pf_fuzz_check_failure(st, &err);
    PF_FUZZ_CHECK(s == NULL, "no summary after a failure");
    return;
  }
  PF_FUZZ_CHECK(s != NULL && s->n_cols > 0, "a summary has a header");
  for (size_t r = 0; r < s->n_rows; r++) {
    PF_FUZZ_CHECK(s->row[r].line > 0, "rows have lines");
    for (size_t c = 0; c < s->n_cols; c++)
      PF_FUZZ_CHECK(s->cell[r][c] != NULL, "every cell is there");
  }
  pf_summary_free(s);
}

/* The header's patient id and date-time: terminated strings, or a failure
 * with its message. */
static void pf_fuzz_header(const char *path) {
  struct pf_pwa_header h;
  struct pf_error err = {0};
  enum pf_status st = pf_pwa_header_read(path, &h, &err);
  if (st != PF_OK) {
    pf_fuzz_check_failure(st, &err);
    return;
  }
  PF_FUZZ_CHECK(memchr(h.patient_id, '\0', sizeof h.patient_id) != NULL, "patient id terminated");
  PF_FUZZ_CHECK(memchr(h.date_time, '\0', sizeof h.date_time) != NULL, "date-time terminated");
}

static int pf_fuzz_sphygmocor_one(const uint8_t *data, size_t size) {
  char path[128];
  pf_fuzz_write("in_pwa.txt", data, size, path, sizeof path);
  struct pf_read_opts o;
  pf_read_opts_init(&o);
  o.format = PF_FMT_SPHYGMOCOR_PWA;
  pf_fuzz_beat(path, &o);
  o.signal = "aortic";
  pf_fuzz_beat(path, &o);
  pf_fuzz_header(path);
  pf_fuzz_summary(path);
  return 0;
}

#ifndef PF_FUZZ_IN_TEST
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  return pf_fuzz_sphygmocor_one(data, size);
}
#endif
