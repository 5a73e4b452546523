/* batch.h: fitting a study folder or a manifest, many recordings in worker
 * threads, with resumable outputs (NLopt/SUNDIALS-style opaque handle).
 *
 *   struct pf_batch *b;
 *   pf_batch_create(&opts, &b, &err);          reads the parameter files
 *   pf_batch_add_folder(b, "study", &err);     and/or pf_batch_add_manifest
 *   pf_batch_add_summary(b, "summary.txt", &err);   (optional, repeatable)
 *   pf_batch_prepare(b, &err);                 summary exports, matching, shard
 *   pf_batch_run(b, progress, user, &stop, &err);   fits, rows, summary
 *   pf_batch_get_counts(b, &counts);
 *   pf_batch_free(b);
 *
 * Outputs (docs/formats.md, docs/cli.md `pulsefit batch`): OUTDIR/ID/ holds
 * the fit's files and PF_BATCH_ROW_FILE (a header and one row: the input's
 * cells of the summary); OUTDIR/summary.csv and summary.json join the rows
 * in id order. pf_batch_merge joins the outputs of runs over disjoint
 * inputs (the shards of one run) as one run would have written them.
 *
 * Threads and stack: pf_batch_run starts opts.jobs worker threads (0: one
 * per online core, at most 256), each with a stack of
 * PF_BATCH_THREAD_STACK_BYTES (a fit keeps large arrays on its stack; a
 * caller fitting in its own threads needs as much). The handle is not
 * thread safe: one thread calls the functions of a handle; the callbacks
 * run in the worker threads, one at a time (serialised by the batch).
 * Different handles are independent. The library never prints: notes and
 * progress go to the callbacks. pf_batch_run resamples each beat as
 * pf_fit_job does (opts.resample_hz). */
#ifndef PULSEFIT_BATCH_H
#define PULSEFIT_BATCH_H

#include <signal.h>
#include <stddef.h>

#include "pulsefit/clinical.h"
#include "pulsefit/fit.h"
#include "pulsefit/status.h"
#include "pulsefit/waveform.h"
#include "pulsefit/export.h"

#ifdef __cplusplus
extern "C" {
#endif

#define PF_BATCH_ROW_FILE "row.csv"              /* OUTDIR/ID/row.csv */
#define PF_BATCH_THREAD_STACK_BYTES (16u << 20)  /* stack of a worker thread */
#define PF_BATCH_MAX_JOBS 256                    /* worker threads at most */

/* What a batch does. Every pointer is borrowed: it must outlive the handle. */
struct pf_batch_options {
  const char *params_path;      /* parameter file with free parameters; required */
  const char *pair_params_path; /* parameter file of aortic-radial pairs, or NULL */
  const char *outdir;           /* output folder (created with its parents); required */
  const char *pattern;          /* folder scans: glob on file names, NULL = all */
  int recursive;                /* folder scans: descend into subfolders */
  int skip_found_summaries;     /* 1: do not read summary exports found in folders */
  int resume;                   /* 1: skip inputs whose outputs are complete and up to date */
  long jobs;                    /* worker threads, 0 = online cores */
  unsigned long shard_k;        /* fit only shard K (1-based) of shard_n ... */
  unsigned long shard_n;        /*   0 = no sharding */
  struct pf_fit_options fit;    /* fit options (pf_fit_options_init) */
  struct pf_read_opts read;     /* input options (pf_read_opts_init) */
  double resample_hz;           /* beats resampled to this rate; < 0 automatic, 0 never */
  int plot_svg;                 /* 1: SVG plots, 0: PNG */
  const char *tool_version;     /* written to the outputs and hashed, e.g. "0.1.0" */
};

/* Defaults: no files, automatic resampling, PNG, every core. */
PF_API void pf_batch_options_init(struct pf_batch_options *o);

struct pf_batch; /* opaque */

/* Reads and hashes the parameter files and keeps a copy of *o. On success
 * *out is a new handle (pf_batch_free); on failure *out is NULL and err
 * says why (PF_ERR_IO, PF_ERR_PARSE, PF_ERR_INVALID, PF_ERR_NOMEM). */
PF_API enum pf_status pf_batch_create(const struct pf_batch_options *o, struct pf_batch **out,
                                      struct pf_error *err);

/* Adds the recordings (.csv .tsv .txt .hea) in dir (below it with
 * o->recursive, each real folder once) whose name matches o->pattern;
 * SphygmoCor summary exports found are kept for pf_batch_prepare, not
 * fitted. The id of a file is its path below dir without the extension,
 * '/' written '_'; ID_aortic.* and ID_radial.* are one pair input when
 * o->pair_params_path is given. PF_ERR_INVALID when dir is the output
 * folder, when two files give one id or an id clashes with an output of
 * the batch (summary.csv, summary.json); PF_ERR_IO when dir cannot be read. */
PF_API enum pf_status pf_batch_add_folder(struct pf_batch *b, const char *dir, struct pf_error *err);

/* Adds the rows of a manifest CSV (columns id and aorta and/or radial;
 * paths relative to the manifest's folder and inside it). Errors as
 * pf_batch_add_folder, and PF_ERR_PARSE for a malformed manifest. Call
 * either this or pf_batch_add_folder, once. */
PF_API enum pf_status pf_batch_add_manifest(struct pf_batch *b, const char *path,
                                            struct pf_error *err);

/* Adds a SphygmoCor summary export (patient ids, brachial SBP/DBP) read in
 * pf_batch_prepare. PF_ERR_INVALID after 16 of them. */
PF_API enum pf_status pf_batch_add_summary(struct pf_batch *b, const char *path, struct pf_error *err);

/* The kinds of note the batch passes to the caller. */
enum pf_batch_note_kind {
  PF_BATCH_NOTE_WARNING, /* something the user should know (e.g. summary rows unused) */
  PF_BATCH_NOTE_ERROR    /* a failure the batch goes on after (an unreadable export) */
};

/* Receives one line of text (no newline) per note. */
typedef void (*pf_batch_note_fn)(void *user, enum pf_batch_note_kind kind, const char *text);

/* Where notes go (default: nowhere). */
PF_API void pf_batch_set_notes(struct pf_batch *b, pf_batch_note_fn fn, void *user);

/* Reads the summary exports (those found, unless skipped, then those
 * added), matches every input to its patient's row, then keeps only the
 * inputs of the shard. An export that cannot be read is a note and is
 * counted; an added one that cannot be opened fails (PF_ERR_IO). Called
 * by pf_batch_run when not called before. */
PF_API enum pf_status pf_batch_prepare(struct pf_batch *b, struct pf_error *err);

/* How one input ended. */
enum pf_batch_outcome {
  PF_BATCH_OK,          /* fitted, status ok */
  PF_BATCH_FAILED,      /* a row was written; its status is not ok */
  PF_BATCH_NO_ROW,      /* no row could be written (the output folder): redone by resume */
  PF_BATCH_UP_TO_DATE   /* resume: its outputs were complete and current */
};

/* Progress after one input. The strings live until the callback returns. */
struct pf_batch_progress {
  size_t index;                  /* the input (0-based, id order) */
  const char *id;                /* its id (may hold any byte but '/') */
  enum pf_batch_outcome outcome; /* how it ended */
  int up_to_date_ok;             /* PF_BATCH_UP_TO_DATE: 1 when its row says ok */
  const char *reason;            /* why it failed ("" when ok) */
  size_t done, total;            /* inputs finished, inputs of the run */
  size_t failed, skipped;        /* of the finished: not ok, up to date */
  double elapsed_s;              /* since the workers started */
  const char *status;            /* PF_BATCH_OK: the fit's status as summary.csv has it ("ok",
                                  * "flagged"); NULL otherwise */
};

typedef void (*pf_batch_progress_fn)(void *user, const struct pf_batch_progress *p);

/* Fits the inputs with the worker threads: for each input, unless resumed,
 * its outputs and row; then OUTDIR/summary.csv and summary.json of every
 * input with a row. progress (may be NULL) is called after each input.
 * When *stop (may be NULL) becomes nonzero no new input is taken; the
 * summary then holds what was done and says "interrupted". Returns PF_OK
 * when the summary was written, whatever the fits gave (see
 * pf_batch_get_counts); PF_ERR_IO when the output folder cannot be made or
 * written, PF_ERR_NOMEM, PF_ERR_INTERNAL when no thread could be started. */
PF_API enum pf_status pf_batch_run(struct pf_batch *b, pf_batch_progress_fn progress, void *user,
                                   const volatile sig_atomic_t *stop, struct pf_error *err);

/* What a batch found and did. */
struct pf_batch_counts {
  size_t n_inputs;       /* inputs of this run (after sharding) */
  size_t n_pairs;        /* of which aortic-radial pairs */
  size_t n_unpaired;     /* *_aortic / *_radial files fitted one by one (no pair file) */
  size_t done;           /* inputs finished (rows written or up to date) */
  size_t up_to_date;     /* of which resumed */
  size_t failed;         /* finished inputs that are not ok, or without a row */
  size_t not_run;        /* inputs not taken (interrupted) */
  size_t summary_failed; /* summary exports that could not be read */
  int interrupted;       /* 1 when *stop ended the run */
};

PF_API void pf_batch_get_counts(const struct pf_batch *b, struct pf_batch_counts *c);

PF_API void pf_batch_free(struct pf_batch *b); /* NULL is fine */

/* Joining outputs. */
struct pf_batch_merge_options {
  int move;    /* 1: rename the per-id folders (consumes the inputs) */
  int partial; /* 1: merge even when shards of K/N are missing */
  const char *tool_version; /* written when the inputs' summaries name none */
};

/* What pf_batch_merge did. */
struct pf_batch_merge_result {
  size_t n_inputs;       /* ids merged */
  size_t n_failed;       /* the shards' failed counts, summed */
  int interrupted;       /* 1 when a shard was interrupted */
  int summary_failed;    /* 1 when a shard could not read a summary export */
  int writing;           /* 1 when the failure (if any) came while writing out */
};

/* Joins the batch outputs dirs[0..n-1] into out: refuses outputs of other
 * parameter files, settings or summary exports, an id in two of them and
 * (without partial) a missing shard; copies (or moves) each ID/ and writes
 * out/summary.csv and summary.json equal to those of one run apart from
 * time_s. PF_ERR_INVALID / PF_ERR_PARSE for inputs that do not go
 * together, PF_ERR_IO for a write failure (r->writing). */
PF_API enum pf_status pf_batch_merge(const char *const *dirs, int n, const char *out,
                                     const struct pf_batch_merge_options *o,
                                     struct pf_batch_merge_result *r, struct pf_error *err);

/* The clinical u_c table of a batch output (`pulsefit index`,
 * docs/clinical-index.md): one line per input and site, read from
 * OUTDIR/summary.csv (and, for a row whose cells name no site, from the
 * fit report). */
enum pf_batch_index_col {
  PF_IX_ID, PF_IX_PATIENT, PF_IX_SITE, PF_IX_UC, PF_IX_UC_SE, PF_IX_LO, PF_IX_HI, PF_IX_METHOD,
  PF_IX_QUALITY, PF_IX_REASON, PF_IX_SBP, PF_IX_DBP, PF_IX_BSBP, PF_IX_BDBP,
  PF_IX_SDATE, PF_IX_SAIX, PF_IX_SHR, PF_IX_PP,
  PF_IX_MAP, PF_IX_HR, PF_IX_AIX, PF_IX_AIX75, PF_IX_RMSE, PF_IX_DENSE, PF_IX_R2, PF_IX_RELW,
  PF_IX_STATUS, PF_IX_SET, PF_IX_IDENT, PF_IX_VEL_N, PF_IX_VEL_RMSE, PF_IX_N_COLS
};

/* The name (CSV header, JSON key) of column c, and whether it is text. */
PF_API const char *pf_batch_index_col_name(enum pf_batch_index_col c);
PF_API int pf_batch_index_col_text(enum pf_batch_index_col c);

/* One line of the table. Strings live until the callback returns. */
struct pf_batch_index_line {
  const char *txt[PF_IX_N_COLS]; /* text cells ("" for the number columns) */
  double num[PF_IX_N_COLS];      /* number cells (NaN = empty) */
  enum pf_uc_flag flag;          /* the quality of the line */
  char reason[800];              /* why poor or failed */
};

typedef enum pf_status (*pf_batch_index_fn)(void *user, const struct pf_batch_index_line *l,
                                            struct pf_error *err);

/* Calls fn for each line of the table of outdir, in summary order, with
 * the quality limits lim. *n_rows receives the summary rows read (the
 * patients). Stops at the first status fn returns that is not PF_OK.
 * PF_ERR_IO / PF_ERR_PARSE for a missing or malformed summary. */
PF_API enum pf_status pf_batch_index_read(const char *outdir, const struct pf_uc_limits *lim,
                                          pf_batch_index_fn fn, void *user, long *n_rows,
                                          struct pf_error *err);

#ifdef __cplusplus
}
#endif

#endif
