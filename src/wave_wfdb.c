/* wave_wfdb.c: PhysioNet WFDB records (.hea + .dat). */
#include "pulsefit/waveform.h"
#include "wave_internal.h"

enum pf_status pf_read_wfdb_series(const char *path, const struct pf_read_opts *o,
                                   struct pf_series *s, struct pf_input_report *rep,
                                   struct pf_error *err) {
  (void)o; (void)s; (void)rep;
  return pf_error_set(err, PF_ERR_INTERNAL, path, 0, "not implemented yet");
}
