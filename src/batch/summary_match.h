/* batch_summary.h: the SphygmoCor summary exports of `pulsefit batch`:
 * their rows gathered into one table, and the match of each input to its
 * patient's row (patient id, brachial SBP/DBP, and which row it was or why
 * there is none). The rules are in docs/formats.md, "Summary exports in a
 * batch". */
#ifndef PULSEFIT_BATCH_SUMMARY_MATCH_H
#define PULSEFIT_BATCH_SUMMARY_MATCH_H

#include <stddef.h>

#include "inputs.h"
#include "io/hash.h"
#include "pulsefit/status.h"
#include "pulsefit/waveform.h"

#define BATCH_NOTE_MAX 640     /* a match note */
#define BATCH_CONFLICTS_KEPT 4 /* conflicts described in full */

/* What an input gets from the summary exports (stored with its item). */
struct batch_match {
  char patient_id[64];       /* the summary's, else the recording header's, else the id stem */
  double sbp_mmhg;           /* brachial systolic pressure of the chosen row, mmHg; NaN = none */
  double dbp_mmhg;           /* brachial diastolic pressure of that row, mmHg; NaN = none */
  char date_time[64];        /* that row's date and time as written ("" = none) */
  double aix_pct;            /* SphygmoCor's own central AIx of that row (C_AGPH), %; NaN = none */
  double hr_per_min;         /* SphygmoCor's heart rate of that row (HR), /min; NaN = none */
  int chose_last;            /* 1: several rows, no date_time to choose by: the last was taken */
  char note[BATCH_NOTE_MAX]; /* "FILE:LINE" of the row (and how it was chosen), or why none */
};

/* One measurement of the table. */
struct batch_sum_row {
  char patient_id[64];       /* as written, blanks trimmed */
  char key[64];              /* patient_id in lower case, for matching */
  char date[64];             /* date_time as written ("" when absent) */
  char digits[64];           /* the digits of date, for matching */
  double sbp_mmhg;           /* SP, mmHg (NaN = missing) */
  double dbp_mmhg;           /* DP, mmHg (NaN = missing) */
  double aix_pct;            /* C_AGPH, % (NaN = missing) */
  double hr_per_min;         /* HR, /min (NaN = missing) */
  size_t file;               /* index of its export in file[] */
  long line;                 /* its line in that export */
  int used;                  /* 1 once an input of its patient was matched */
  int dup;                   /* 1: the same as a row of another export (ignored) */
};

/* The rows of every export read. */
struct batch_summaries {
  size_t n_files;            /* exports read */
  char **file;               /* their paths (malloc'd) */
  char (*sha)[PF_SHA256_HEX];/* their sha256 */
  size_t n, cap;             /* rows, allocated */
  struct batch_sum_row *row; /* in export order, then line order */
  size_t *order;             /* row indices sorted by key, then export and line */
  size_t n_conflicts;        /* rows of two exports, same patient and date_time, other SP/DP */
  char conflict[BATCH_CONFLICTS_KEPT][BATCH_NOTE_MAX]; /* the first ones, described */
};

void pf_batch_summaries_free(struct batch_summaries *s); /* s reusable */

/* Reads the export at path (pf_summary_read) and adds its rows; on failure
 * nothing is added and err says where. */
enum pf_status pf_batch_summaries_add(struct batch_summaries *s, const char *path,
                                   struct pf_error *err);

/* Sorts the table for matching and finds the conflicts. Call once, after
 * the last pf_batch_summaries_add. PF_ERR_NOMEM. */
enum pf_status pf_batch_summaries_finish(struct batch_summaries *s);

/* The sha256 of the exports' sha256 joined by ';' ("" when none). */
void pf_batch_summaries_hash(const struct batch_summaries *s, char hex[PF_SHA256_HEX]);

/* Matches item it: its patient id is the one the header of a SphygmoCor
 * waveform export names (format PF_FMT_AUTO or PF_FMT_SPHYGMOCOR_PWA),
 * else its id, id stem or file-name stem; among that patient's rows the
 * one of the recording's date_time, else the last. Marks the patient's
 * rows used. n_bad: exports that could not be read (named in the note of
 * an unmatched input). */
void pf_batch_match_item(struct batch_summaries *s, const struct batch_item *it,
                      enum pf_input_format format, size_t n_bad, struct batch_match *m);

/* Rows of patients that no input matched (duplicates not counted); buf
 * receives the first few as "ID (FILE:LINE), ...". */
size_t pf_batch_summaries_unused(const struct batch_summaries *s, char *buf, size_t size);

#endif
