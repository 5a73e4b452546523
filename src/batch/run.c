/* run.c: the batch handle (include/pulsefit/batch.h) up to the run: the
 * options and parameter files, the inputs, the summary exports and their
 * matching, the shard; and the counts after it. The run itself (worker
 * pool, resume, clean-up, summary) is pool.c. */
#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "base/util.h"
#include "batch/handle.h"
#include "batch/inputs.h"
#include "batch/rows.h"
#include "batch/settings.h"
#include "batch/summary_match.h"
#include "io/hash.h"
#include "io/output.h"
#include "pulsefit/batch.h"
#include "report/fit_job.h"

void pf_batch_options_init(struct pf_batch_options *o) {
  *o = (struct pf_batch_options){0};
  pf_fit_options_init(&o->fit);
  pf_read_opts_init(&o->read);
  o->read.same_folder = 1; /* a WFDB header in the study folder names files beside it */
  o->resample_hz = -1;
  o->tool_version = "unknown";
}

static void note(const struct pf_batch *b, enum pf_batch_note_kind kind, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

static void note(const struct pf_batch *b, enum pf_batch_note_kind kind, const char *fmt, ...) {
  if (b->note == NULL) return;
  char text[2048];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(text, sizeof text, fmt, ap);
  va_end(ap);
  b->note(b->note_user, kind, text);
}

/* Reads a parameter file and its hash. */
static enum pf_status load_params(const char *path, struct pf_params **p,
                                  char sha[PF_SHA256_HEX], struct pf_error *err) {
  *p = malloc(sizeof **p);
  if (*p == NULL) return pf_error_set(err, PF_ERR_NOMEM, path, 0, "out of memory");
  enum pf_status st = pf_params_read_file(path, *p, err);
  if (st == PF_OK) st = pf_sha256_file(path, sha, err);
  return st;
}

enum pf_status pf_batch_create(const struct pf_batch_options *o, struct pf_batch **out,
                               struct pf_error *err) {
  *out = NULL;
  if (o->params_path == NULL || o->outdir == NULL)
    return pf_error_set(err, PF_ERR_INVALID, NULL, 0, "a batch needs a parameter file and an output folder");
  struct pf_batch *b = calloc(1, sizeof *b);
  if (b == NULL) return pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
  b->o = *o;
  enum pf_status st = load_params(o->params_path, &b->params, b->params_sha, err);
  if (st == PF_OK && o->pair_params_path)
    st = load_params(o->pair_params_path, &b->pair, b->pair_sha, err);
  if (st != PF_OK) {
    pf_batch_free(b);
    return st;
  }
  *out = b;
  return PF_OK;
}

void pf_batch_free(struct pf_batch *b) {
  if (b == NULL) return;
  pf_batch_list_free(&b->list);
  pf_batch_summaries_free(&b->sums);
  free(b->params);
  free(b->pair);
  free(b);
}

void pf_batch_set_notes(struct pf_batch *b, pf_batch_note_fn fn, void *user) {
  b->note = fn;
  b->note_user = user;
}

enum pf_status pf_batch_add_summary(struct pf_batch *b, const char *path, struct pf_error *err) {
  if (b->n_summary == BATCH_MAX_SUMMARY)
    return pf_error_set(err, PF_ERR_INVALID, path, 0, "at most %d summary exports",
                        BATCH_MAX_SUMMARY);
  b->summary[b->n_summary++] = path;
  return PF_OK;
}

/* 1 when the output folder (stat st) is the input folder: dir, or the
 * manifest's. */
static int outdir_is_input_dir(const char *manifest, const char *dir, const struct stat *st) {
  char base[4096];
  snprintf(base, sizeof base, "%s", manifest ? manifest : dir);
  char *slash = manifest ? strrchr(base, '/') : NULL;
  if (manifest && slash == NULL) snprintf(base, sizeof base, ".");
  else if (slash != NULL) slash[slash == base] = '\0';
  struct stat in;
  return stat(base, &in) == 0 && in.st_dev == st->st_dev && in.st_ino == st->st_ino;
}

/* Adds a folder (manifest NULL) or a manifest. */
static enum pf_status add_inputs(struct pf_batch *b, const char *dir, const char *manifest,
                                 struct pf_error *err) {
  if (b->have_inputs)
    return pf_error_set(err, PF_ERR_INVALID, manifest ? manifest : dir, 0,
                        "a batch takes one folder or one manifest");
  struct batch_scan sc = {dir, b->o.pattern, b->o.recursive, b->o.pair_params_path != NULL, 0, 0};
  struct stat st;
  if (stat(b->o.outdir, &st) == 0) {
    sc.skip_dev = st.st_dev;
    sc.skip_ino = st.st_ino;
    if (outdir_is_input_dir(manifest, dir, &st))
      return pf_error_set(err, PF_ERR_INVALID, b->o.outdir, 0,
                          "the output directory is the input directory; give another -o");
  }
  b->have_inputs = 1;
  b->input_dir = manifest ? "" : dir;
  b->manifest = manifest;
  return manifest ? pf_batch_list_manifest(&b->list, manifest, err)
                  : pf_batch_list_scan(&b->list, &sc, err);
}

enum pf_status pf_batch_add_folder(struct pf_batch *b, const char *dir, struct pf_error *err) {
  return add_inputs(b, dir, NULL, err);
}

enum pf_status pf_batch_add_manifest(struct pf_batch *b, const char *path,
                                     struct pf_error *err) {
  return add_inputs(b, NULL, path, err);
}

/* Reads one summary export into b->sums. An export that cannot be read is
 * a note (FILE:LINE: what) and counted; the batch goes on, but an added
 * one that cannot be opened fails. */
static enum pf_status read_summary(struct pf_batch *b, const char *path, int given,
                                   struct pf_error *err) {
  struct pf_error e = {0};
  enum pf_status st = pf_batch_summaries_add(&b->sums, path, &e);
  if (st == PF_OK) return PF_OK;
  if (given && st == PF_ERR_IO) {
    if (err) *err = e;
    return st;
  }
  char text[PF_ERROR_TEXT_MAX + 64];
  pf_error_format(&e, text, sizeof text);
  note(b, PF_BATCH_NOTE_ERROR, "%s (summary export not used)", text);
  if (b->n_bad < PF_BATCH_BAD_KEPT) snprintf(b->bad[b->n_bad], sizeof b->bad[0], "%s", text);
  b->n_bad++;
  return PF_OK;
}

/* 1 when path is also one of the added summary exports. */
static int given_summary(const struct pf_batch *b, const char *path) {
  for (int k = 0; k < b->n_summary; k++)
    if (pf_same_file(b->summary[k], path)) return 1;
  return 0;
}

/* The warnings of the matching: rows without a recording, last rows taken,
 * conflicts between exports. */
static void match_warnings(const struct pf_batch *b) {
  const struct batch_list *l = &b->list;
  size_t last = 0;
  for (size_t i = 0; i < l->n; i++) last += l->item[i].match && l->item[i].match->chose_last;
  char some[1024];
  size_t unused = pf_batch_summaries_unused(&b->sums, some, sizeof some);
  if (unused)
    note(b, PF_BATCH_NOTE_WARNING, "%zu summary-export rows are of patients without a recording: %s%s",
         unused, some, unused > 3 ? ", ..." : "");
  if (last)
    note(b, PF_BATCH_NOTE_WARNING,
         "%zu inputs have several summary rows and no date_time to choose by: the last row "
         "was taken (column summary_match says which)", last);
  for (size_t k = 0; k < b->sums.n_conflicts && k < BATCH_CONFLICTS_KEPT; k++)
    note(b, PF_BATCH_NOTE_WARNING, "summary exports disagree: %s", b->sums.conflict[k]);
  if (b->sums.n_conflicts > BATCH_CONFLICTS_KEPT)
    note(b, PF_BATCH_NOTE_WARNING, "%zu more disagreements between summary exports",
         b->sums.n_conflicts - BATCH_CONFLICTS_KEPT);
}

enum pf_status pf_batch_prepare(struct pf_batch *b, struct pf_error *err) {
  if (b->prepared) return PF_OK;
  struct batch_list *l = &b->list;
  enum pf_status st = PF_OK;
  for (size_t i = 0; !b->o.skip_found_summaries && i < l->n_summaries && st == PF_OK; i++)
    if (!given_summary(b, l->summary[i])) st = read_summary(b, l->summary[i], 0, err);
  for (int k = 0; k < b->n_summary && st == PF_OK; k++) st = read_summary(b, b->summary[k], 1, err);
  if (st != PF_OK) return st;
  if (pf_batch_summaries_finish(&b->sums) != PF_OK)
    return pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
  pf_batch_summaries_hash(&b->sums, b->sums_sha);
  for (size_t i = 0; i < l->n; i++) {
    if ((l->item[i].match = malloc(sizeof *l->item[i].match)) == NULL)
      return pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
    pf_batch_match_item(&b->sums, &l->item[i], b->o.read.format, b->n_bad, l->item[i].match);
  }
  match_warnings(b);
  if (b->o.shard_n > 0)
    pf_batch_list_shard(l, b->manifest ? NULL : b->input_dir, b->o.shard_k - 1, b->o.shard_n);
  if (l->n_unpaired)
    note(b, PF_BATCH_NOTE_WARNING,
         "%zu files are named *_aortic / *_radial: fitted one by one; give "
         "--pair-params (e.g. fits/pair.ini) to fit the pairs jointly", l->n_unpaired);
  b->prepared = 1;
  return PF_OK;
}

void pf_batch_get_counts(const struct pf_batch *b, struct pf_batch_counts *c) {
  *c = (struct pf_batch_counts){b->list.n, b->list.n_pairs, b->list.n_unpaired, b->done,
                                b->skipped, b->failed, b->list.n - b->done, b->n_bad,
                                b->interrupted};
}
