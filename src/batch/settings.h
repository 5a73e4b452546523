/* settings.h: the settings of a batch that change a fit, as the text whose
 * hash --resume compares (settings_sha256) and as the "settings" object of
 * summary.json. */
#ifndef PULSEFIT_BATCH_SETTINGS_H
#define PULSEFIT_BATCH_SETTINGS_H

#include <stddef.h>

#include "batch/summary_match.h"
#include "io/hash.h"
#include "io/output.h"
#include "pulsefit/batch.h"

#define PF_BATCH_BAD_KEPT 8 /* unreadable summary exports named in summary.json */

/* What summary.json's settings say besides the options. */
struct pf_batch_settings_ctx {
  const struct pf_batch_options *o;      /* the options */
  const char *params_sha, *pair_sha;     /* hashes of the parameter files */
  const char *settings_sha;              /* pf_batch_settings_hash of o */
  const char *manifest;                  /* the manifest added, or NULL */
  const struct batch_summaries *sums;    /* the summary exports read */
  const char *sums_sha;                  /* their combined hash */
  size_t n_bad;                          /* exports that could not be read */
  char (*bad)[PF_ERROR_TEXT_MAX + 80];       /* the first PF_BATCH_BAD_KEPT, described */
};

/* The SHA-256 of the settings text of o. */
void pf_batch_settings_hash(const struct pf_batch_options *o, char hex[PF_SHA256_HEX]);

/* The settings as a JSON object (NULL when out of memory). */
struct pf_json *pf_batch_settings_json(const struct pf_batch_settings_ctx *c);

#endif
