/* series.h: the bottom of the input layer (series.c): the raw series a
 * format reader produces before validation, number parsing, case-blind
 * comparison and the warnings of an input report. Not a public header. */
#ifndef PULSEFIT_INPUT_SERIES_H
#define PULSEFIT_INPUT_SERIES_H

#include <stddef.h>

#include "pulsefit/status.h"
#include "pulsefit/waveform.h"

/* Samples as a format reader delivers them. */
struct pf_series {
  size_t n, cap;       /* samples used / allocated */
  double *t_s;         /* n times, s; NULL when the file has no time */
  double *p_mmhg;      /* n pressures, mmHg */
  long *line;          /* n source lines (text) or 1-based samples (WFDB) */
  int by_sample;       /* 1: line[] are sample numbers, not lines */
  double rate_hz;      /* rate stated by the file (0 = none) */
  double t0_s;         /* time of sample 0 when there are no times (a window
                          read from the middle of a WFDB record), s */
  int single_beat;     /* 1: the format says this is one averaged beat */
  char signal[64];     /* name of the signal / column read */
};

/* Appends one sample (t_s ignored when the series has no times). Returns
 * PF_ERR_NOMEM on failure. */
enum pf_status pf_series_push(struct pf_series *s, double t_s, double p_mmhg,
                              long line);

/* Frees the arrays of s and zeroes it. */
void pf_series_clear(struct pf_series *s);

/* Parses a whole field as a finite decimal number (spaces around allowed;
 * no hex, nan or inf).
 * decimal_comma 1 also accepts "1,5". Returns 0 on success. */
int pf_parse_number(const char *text, int decimal_comma, double *out);

/* 1 when text (ignoring spaces) is empty. */
int pf_blank(const char *text);

/* 1 when some non-blank field of the row f[0..n) is not a number
 * (pf_parse_number): a header row. */
int pf_row_is_header(size_t n, const char *const *f, int decimal_comma);

/* Case-insensitive comparisons (ASCII). */
int pf_streq_ci(const char *a, const char *b);
int pf_contains_ci(const char *hay, const char *needle);

/* Adds a warning (flag and one line of text) to rep (NULL is harmless). */
void pf_report_warn(struct pf_input_report *rep, unsigned flag, const char *fmt,
                    ...) __attribute__((format(printf, 3, 4)));

#endif
