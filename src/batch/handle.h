/* handle.h: the batch handle (struct pf_batch of include/pulsefit/batch.h)
 * as the files of the batch layer share it: run.c sets it up (inputs,
 * summary exports, matching), pool.c runs the workers over it. */
#ifndef PULSEFIT_BATCH_HANDLE_H
#define PULSEFIT_BATCH_HANDLE_H

#include <pthread.h>
#include <signal.h>

#include "batch/inputs.h"
#include "batch/settings.h"
#include "batch/summary_match.h"
#include "io/hash.h"
#include "pulsefit/batch.h"
#include "pulsefit/params.h"

#define BATCH_MAX_SUMMARY 16 /* added summary exports */

/* The handle; also everything the workers share. */
struct pf_batch {
  struct pf_batch_options o;         /* options (borrowed strings) */
  struct pf_params *params, *pair;   /* the parameter files, read */
  char params_sha[PF_SHA256_HEX];    /* their hashes */
  char pair_sha[PF_SHA256_HEX];
  char settings_sha[PF_SHA256_HEX];  /* hash of the settings that change a fit */
  const char *input_dir;             /* the folder added ("" for a manifest) */
  const char *manifest;              /* the manifest added, or NULL */
  int have_inputs;                   /* 1 once a folder or manifest was added */
  struct batch_list list;            /* the inputs */
  const char *summary[BATCH_MAX_SUMMARY]; /* added summary exports */
  int n_summary;
  struct batch_summaries sums;       /* the summary exports read */
  char sums_sha[PF_SHA256_HEX];      /* their combined hash, "" when none */
  size_t n_bad;                      /* summary exports that could not be read */
  char bad[PF_BATCH_BAD_KEPT][PF_ERROR_TEXT_MAX + 80]; /* the first ones: FILE:LINE: what */
  int prepared;                      /* 1 after pf_batch_prepare */
  pf_batch_note_fn note;             /* notes, or NULL */
  void *note_user;
  /* the run */
  pf_batch_progress_fn progress;     /* or NULL */
  void *progress_user;
  const volatile sig_atomic_t *stop; /* or NULL */
  char **row_path;                   /* per item: its row file once done, else NULL */
  pthread_mutex_t lock;              /* guards the fields below */
  size_t next;                       /* next item to take */
  size_t done, failed, skipped;      /* progress counts */
  int interrupted;                   /* the stop flag at the end */
  double t_start;                    /* wall clock at the start */
};

#endif
