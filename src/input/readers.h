/* readers.h: the format readers (wave_csv.c, wave_sphygmocor.c,
 * wave_wfdb.c), called by recording.c only. Not a public header. */
#ifndef PULSEFIT_INPUT_READERS_H
#define PULSEFIT_INPUT_READERS_H

#include "input/series.h"
#include "pulsefit/status.h"
#include "pulsefit/waveform.h"

/* The format readers: each fills s (times optional) or returns an error
 * naming the file and line/sample. */
enum pf_status pf_read_csv_series(const char *path, const struct pf_read_opts *o,
                                  struct pf_series *s, struct pf_input_report *rep,
                                  struct pf_error *err);
enum pf_status pf_read_pwa_series(const char *path, const struct pf_read_opts *o,
                                  struct pf_series *s, struct pf_input_report *rep,
                                  struct pf_error *err);
enum pf_status pf_read_wfdb_series(const char *path, const struct pf_read_opts *o,
                                   struct pf_series *s, struct pf_input_report *rep,
                                   struct pf_error *err);

#endif
