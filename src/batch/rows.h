/* batch.h: what `pulsefit batch`, `pulsefit index` and `pulsefit merge`
 * share: the per-input row (OUTDIR/ID/row.csv, a header and one line of
 * values), reading it back, and assembling OUTDIR/summary.csv and
 * summary.json in input order without holding the rows in memory. */
#ifndef PULSEFIT_BATCH_ROWS_H
#define PULSEFIT_BATCH_ROWS_H

#include <stddef.h>
#include <stdio.h>

#include "pulsefit/fit.h"
#include "report/fit_job.h"
#include "pulsefit/status.h"

#define PF_BATCH_ROW_FILE "row.csv"

/* A row: named text cells in column order (both arrays malloc'd). */
struct batch_row {
  size_t n, cap;    /* cells used, allocated */
  char **key;       /* column names */
  char **val;       /* cell texts ("" = missing) */
};

void pf_batch_row_clear(struct batch_row *r);  /* frees the cells; r reusable */
/* Appends KEY=text (copied). Returns PF_OK or PF_ERR_NOMEM. */
enum pf_status pf_batch_row_put(struct batch_row *r, const char *key, const char *text);
/* Appends KEY=number (%.10g; NaN/Inf as ""). */
enum pf_status pf_batch_row_num(struct batch_row *r, const char *key, double v);
/* Sets KEY=text: replaces the cell of key, or appends it. PF_ERR_NOMEM. */
enum pf_status pf_batch_row_set(struct batch_row *r, const char *key, const char *text);
/* The cell of key, or NULL. */
const char *pf_batch_row_get(const struct batch_row *r, const char *key);

struct batch_match; /* batch_summary.h */

/* What a worker knows about one input when it writes its row. */
struct batch_outcome {
  const char *id;                   /* input id */
  const char *files;                /* input paths joined by ';' */
  const char *velocity_files;       /* velocity recordings' paths joined by ';', "" or NULL */
  const char *status;               /* ok, not_converged, failed, error */
  const char *message;              /* why, "" when ok */
  const struct pf_fit_job *job;     /* the job (inputs, hashes, stem), or NULL */
  const struct pf_fit_result *res;  /* the result, NULL when none */
  const char *inputs_sha256;        /* input hashes joined by ';' (velocity ones last) */
  const char *params_sha256;        /* hash of the parameter file used */
  const char *settings_sha256;      /* hash of the settings */
  double time_s;                    /* wall time of the whole job */
  const struct batch_match *match;  /* its summary-export match, or NULL */
  int retry;                        /* 1: an output could not be written (a full disk): not a
                                       result; the row has no outputs cell, so --resume refits */
};

/* Fills row with every column of o (docs/cli.md, `pulsefit batch`). */
enum pf_status pf_batch_row_from_outcome(struct batch_row *row, const struct batch_outcome *o);

/* Sets the summary-export cells of row (patient_id, brachial_sbp_mmHg,
 * brachial_dbp_mmHg, summary_date_time, summary_aix_pct (C_AGPH),
 * summary_hr_per_min (HR), summary_match) from m (NULL: empty). *changed = 1
 * when a cell was missing or differed. PF_ERR_NOMEM. */
enum pf_status pf_batch_row_set_match(struct batch_row *row, const struct batch_match *m,
                                   int *changed);

/* Writes one CSV line of cells (a row's keys or its values). */
void pf_batch_put_line(FILE *f, char *const *cells, size_t n);

/* Writes row as PATH (header line and value line), atomically. */
enum pf_status pf_batch_row_write(const struct batch_row *row, const char *path,
                               struct pf_error *err);

/* Reads a two-line row file written by pf_batch_row_write. PF_ERR_IO when it
 * does not exist, PF_ERR_PARSE when it is not a header and one row. */
enum pf_status pf_batch_row_read(const char *path, struct batch_row *row, struct pf_error *err);

/* Calls fn(user, row) for each row of a CSV table (header + rows), such as
 * summary.csv. Stops at the first status fn returns that is not PF_OK. */
enum pf_status pf_batch_table_read(const char *path,
                                enum pf_status (*fn)(void *user, const struct batch_row *row),
                                void *user, struct pf_error *err);

struct pf_json;

/* What summary.json says besides the rows. */
struct batch_summary_info {
  const char *tool_version;       /* PF_VERSION */
  const struct pf_json *settings; /* the run's settings (an object) */
  size_t n_inputs;                /* inputs selected */
  size_t n_failed;                /* rows whose status is not ok */
  int interrupted;                /* 1 when stopped by a signal */
  const char *shard;              /* "K/N" for a --shard run, NULL otherwise */
};

/* Writes OUTDIR/summary.csv and OUTDIR/summary.json (atomically) from the
 * row files row_path[0..n-1] (NULL entries skipped), in that order: one
 * pass for the union of the columns (in order of first appearance), one to
 * write, one row in memory at a time. */
enum pf_status pf_batch_summary_write(const char *outdir, char *const *row_path, size_t n,
                                   const struct batch_summary_info *info,
                                   struct pf_error *err);

/* Creates directory dir and any missing parents (mkdir -p). PF_ERR_IO (err
 * names the directory) when one cannot be made or is not a directory. */
enum pf_status pf_batch_make_dirs(const char *dir, struct pf_error *err);

/* 1 when the cells of column key are text in JSON (id, patient_id, files,
 * status, message, summary_match, stem, outputs, *_sha256, *_method), 0
 * when numbers. */
int pf_batch_text_column(const char *key);

#endif
