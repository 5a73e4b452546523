/* wave_sphygmocor.c: SphygmoCor CvMS exports: the waveform export
 * (*_pwa.txt) and the summary export (one row a measurement). */
#include <stdlib.h>

#include "pulsefit/waveform.h"
#include "wave_internal.h"

enum pf_status pf_read_pwa_series(const char *path, const struct pf_read_opts *o,
                                  struct pf_series *s, struct pf_input_report *rep,
                                  struct pf_error *err) {
  (void)o; (void)s; (void)rep;
  return pf_error_set(err, PF_ERR_INTERNAL, path, 0, "not implemented yet");
}

enum pf_status pf_summary_read(const char *path, struct pf_summary **out,
                               struct pf_error *err) {
  *out = NULL;
  return pf_error_set(err, PF_ERR_INTERNAL, path, 0, "not implemented yet");
}

void pf_summary_free(struct pf_summary *s) { free(s); }
