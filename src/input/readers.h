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

/* Reads o->signal (name, 0-based number or NULL = the arterial pressure)
 * of the WFDB record path in digital units (no scaling, invalid samples
 * kept as the format's invalid value; a multi-segment record over
 * o->from_s..o->to_s): the decoder, for tests against rdsamp. */
enum pf_status pf_wfdb_read_digital(const char *path, const struct pf_read_opts *o,
                                    struct pf_series *s, struct pf_error *err);

/* SHA-256 (hex) of a WFDB record: its header and every data file it
 * names; for a multi-segment record the master header and each segment's
 * header and data files (an absent one counted as absent). */
enum pf_status pf_wfdb_sha256(const char *path, char hex[65], struct pf_error *err);

/* What a SphygmoCor CvMS text file is, from its first lines
 * (wave_sphygmocor.c; rules in docs/formats.md). */
enum pf_cvms_kind {
  PF_CVMS_NONE = 0,     /* not an AtCor layout (CSV or a hand-made export) */
  PF_CVMS_PWA,          /* one pulse wave analysis: title line, values, waveform block */
  PF_CVMS_BLOCK,        /* the waveform block alone (PeriphSignal ... titles) */
  PF_CVMS_SUMMARY,      /* PWA summary: title line, one row per measurement */
  PF_CVMS_PWV,          /* pulse wave velocity export (refused) */
  PF_CVMS_HRV,          /* heart rate variability export (refused) */
  PF_CVMS_PWM,          /* pulse wave monitoring export (refused) */
  PF_CVMS_PWM_SESSION   /* PWM session trend export (refused) */
};

/* Classifies path. *line (may be NULL) receives the line that decided a
 * refused kind. PF_ERR_IO when it cannot be opened. */
enum pf_status pf_cvms_sniff(const char *path, enum pf_cvms_kind *kind, long *line,
                             struct pf_error *err);

/* PF_ERR_INVALID "this is a SphygmoCor PWV export, not a pulse wave
 * analysis" for the refused kinds, PF_OK for the others. */
enum pf_status pf_cvms_refuse(const char *path, enum pf_cvms_kind kind, long line,
                              struct pf_error *err);

#endif
