/* pool.c: pf_batch_run (include/pulsefit/batch.h): the worker pool over
 * the inputs of a prepared handle; per input the resume check (a row is up
 * to date when its inputs, parameter file and settings hash agree and its
 * outputs exist), the clean-up of the temporary files a killed run left,
 * the fit and its row; then the summary. */
#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "base/util.h"
#include "batch/handle.h"
#include "batch/rows.h"
#include "io/output.h"
#include "report/fit_job.h"

/* Joins the item's paths with ';'. */
static void join_paths(const struct batch_item *it, char *buf, size_t size) {
  buf[0] = '\0';
  for (int k = 0; k < it->n; k++) {
    size_t len = strlen(buf);
    snprintf(buf + len, size - len, "%s%s", k ? ";" : "", it->path[k]);
  }
}

/* Joins the item's velocity paths with ';' ("" when none). */
static void join_velocity_paths(const struct batch_item *it, char *buf, size_t size) {
  buf[0] = '\0';
  for (int k = 0; k < it->n_velocity; k++) {
    size_t len = strlen(buf);
    snprintf(buf + len, size - len, "%s%s", k ? ";" : "", it->vpath[k]);
  }
}

/* Hashes of the item's files joined by ';': the recordings, then the
 * velocity recordings (none: as before they existed, so such rows resume). */
static enum pf_status hash_inputs(const struct batch_item *it, char *buf, size_t size,
                                  struct pf_error *err) {
  buf[0] = '\0';
  for (int k = 0; k < it->n + it->n_velocity; k++) {
    char h[PF_SHA256_HEX];
    enum pf_status st = k < it->n ? pf_recording_sha256(it->path[k], h, err) /* WFDB: .dat too */
                                  : pf_sha256_file(it->vpath[k - it->n], h, err);
    if (st != PF_OK) return st;
    size_t len = strlen(buf);
    snprintf(buf + len, size - len, "%s%s", k ? ";" : "", h);
  }
  return PF_OK;
}

/* 1 when dir/row.csv is complete for these hashes and every output it
 * lists exists; *ok receives whether its status is "ok". */
static int up_to_date(const char *dir, const char *row_path, const char *inputs_sha,
                      const char *params_sha, const char *settings_sha, int *ok) {
  struct batch_row row = {0};
  if (pf_batch_row_read(row_path, &row, NULL) != PF_OK) return 0;
  const char *ih = pf_batch_row_get(&row, "inputs_sha256"), *ph = pf_batch_row_get(&row, "params_sha256");
  const char *sh = pf_batch_row_get(&row, "settings_sha256"), *outs = pf_batch_row_get(&row, "outputs");
  const char *status = pf_batch_row_get(&row, "status");
  int good = ih && ph && sh && outs && status && strcmp(ih, inputs_sha) == 0 &&
             strcmp(ph, params_sha) == 0 && strcmp(sh, settings_sha) == 0;
  char list[4096];
  snprintf(list, sizeof list, "%s", good ? outs : "");
  for (char *save = NULL, *f = strtok_r(list, ";", &save); good && f; f = strtok_r(NULL, ";", &save)) {
    char p[8192];
    struct stat st;
    snprintf(p, sizeof p, "%s/%s", dir, f);
    good = stat(p, &st) == 0 && S_ISREG(st.st_mode);
  }
  *ok = good && (strcmp(status, "ok") == 0 || strcmp(status, "flagged") == 0);
  pf_batch_row_clear(&row);
  return good;
}

/* Resume of an up-to-date row: its summary-export cells are set to this
 * run's match, and the row rewritten when they changed (no refit: the
 * export does not enter the fit). */
static enum pf_status refresh_match(const char *row_path, const struct batch_match *m) {
  struct batch_row row = {0};
  int changed = 0;
  enum pf_status st = pf_batch_row_read(row_path, &row, NULL);
  if (st == PF_OK) st = pf_batch_row_set_match(&row, m, &changed);
  if (st == PF_OK && changed) st = pf_batch_row_write(&row, row_path, NULL);
  pf_batch_row_clear(&row);
  return st;
}

/* Sets up the job of an item: parameter file, sites. Returns PF_OK or an
 * error for the item's row. */
static enum pf_status item_job(const struct pf_batch *b, const struct batch_item *it,
                               const char *dir, struct pf_fit_job *job, struct pf_error *err) {
  const struct pf_params *p = it->pair ? b->pair : b->params;
  if (it->orphan_velocity) {
    const char *slash = strrchr(it->path[0], '/'), *name = slash ? slash + 1 : it->path[0];
    int stem = (int)strcspn(name, "."); /* NAME ends _u, _u2 .. _u4 (inputs.c) */
    while (stem > 0 && name[stem - 1] != '_') stem--;
    return pf_error_set(err, PF_ERR_INVALID, it->path[0], 0,
                        "named as a velocity recording of %.*s (%s), but there is no recording "
                        "%.*s.csv (.tsv, .txt, .hea) beside it; rename it if it is a pressure "
                        "recording", stem > 0 ? stem - 1 : 0, name, name, stem > 0 ? stem - 1 : 0,
                        name);
  }
  if (p == NULL)
    return pf_error_set(err, PF_ERR_INVALID, it->path[0], 0,
                        "an aortic-radial pair needs --pair-params");
  *job = (struct pf_fit_job){.params_path = it->pair ? b->o.pair_params_path : b->o.params_path,
                             .params = p, .fo = &b->o.fit, .ro = &b->o.read,
                             .resample_hz = b->o.resample_hz, .outdir = dir,
                             .plot_fmt = b->o.plot_svg ? PF_PLOT_SVG : PF_PLOT_PNG,
                             .tool_version = b->o.tool_version, .n_inputs = it->n};
  for (int k = 0; k < it->n; k++) {
    const char *hint = it->site_hint[k] ? it->site_hint[k] : it->pair ? (k ? "radial" : "aorta") : NULL;
    int s = p->n_sites == 1 ? 0 : hint ? pf_params_site_index(p, hint) : -1;
    if (s < 0 && hint && strcmp(hint, "aorta") == 0) s = pf_params_site_index(p, "aortic");
    if (s < 0)
      return pf_error_set(err, PF_ERR_INVALID, job->params_path, 0,
                          "no site for %s (%d sites; name them aorta and radial)", it->path[k],
                          p->n_sites);
    job->input[k] = (struct pf_job_input){.path = it->path[k], .site = s};
  }
  for (int k = 0; k < it->n_velocity; k++)
    job->velocity[k] = (struct pf_job_velocity){.path = it->vpath[k],
                                                .site = job->input[it->vinput[k]].site};
  job->n_velocity = it->n_velocity;
  return PF_OK;
}

/* The state of one item's run, for its row. */
struct item_run {
  struct pf_fit_job job;        /* the job */
  struct pf_error err;          /* the failure, if any */
  char inputs_sha[(2 + BATCH_MAX_VELOCITY) * PF_SHA256_HEX + 12]; /* input hashes */
  char message[1100];           /* row message */
  const char *status;           /* row status */
  int have_res;                 /* 1 when res holds this item's result */
  int retry;                    /* 1: an output could not be written: not a result */
  int up_to_date_ok;            /* resumed: 1 when the row says ok */
};

/* Fits the item (the job is set up). */
static void item_fit(struct item_run *r, struct pf_fit_result *res) {
  enum pf_job_stage stage = PF_JOB_DONE;
  enum pf_status st = pf_fit_file_job(&r->job, res, &stage, &r->err);
  if (st != PF_OK) {
    r->status = "error";
    pf_error_format(&r->err, r->message, sizeof r->message);
    if (stage == PF_JOB_OUTDIR || stage == PF_JOB_WRITE) {
      r->retry = 1; /* the disk, not the input: fitted again by --resume */
      size_t n = strlen(r->message);
      snprintf(r->message + n, sizeof r->message - n, " (an output could not be written; --resume fits it again)");
    }
    return;
  }
  r->have_res = 1;
  r->status = pf_fit_result_status(res);
  snprintf(r->message, sizeof r->message, "%s", res->message);
}

/* Runs one item: resume check, fit, row. */
static enum pf_batch_outcome run_item(struct pf_batch *b, size_t i, struct pf_fit_result *res,
                                      struct item_run *r) {
  const struct batch_item *it = &b->list.item[i];
  double t0 = pf_now_s();
  char dir[4096], row_path[4400], files[8400], vfiles[BATCH_MAX_VELOCITY * 4200];
  snprintf(dir, sizeof dir, "%s/%s", b->o.outdir, it->id);
  snprintf(row_path, sizeof row_path, "%s/%s", dir, PF_BATCH_ROW_FILE);
  memset(r, 0, sizeof *r);
  const char *psha = it->pair ? b->pair_sha : b->params_sha;
  enum pf_status st = hash_inputs(it, r->inputs_sha, sizeof r->inputs_sha, &r->err);
  int ok = 0;
  if (st == PF_OK && b->o.resume && up_to_date(dir, row_path, r->inputs_sha, psha, b->settings_sha, &ok)) {
    if (refresh_match(row_path, it->match) != PF_OK) {
      snprintf(r->message, sizeof r->message, "%.900s: cannot rewrite the row", row_path);
      return PF_BATCH_NO_ROW;
    }
    b->row_path[i] = strdup(row_path);
    r->up_to_date_ok = ok;
    return PF_BATCH_UP_TO_DATE;
  }
  if (pf_fit_job_ensure_dir(dir, &r->err) != PF_OK) {
    pf_error_format(&r->err, r->message, sizeof r->message);
    return PF_BATCH_NO_ROW;
  }
  pf_out_remove_stale(dir);
  if (st == PF_OK) st = item_job(b, it, dir, &r->job, &r->err);
  if (st == PF_OK) item_fit(r, res);
  else {
    r->status = "error";
    pf_error_format(&r->err, r->message, sizeof r->message);
  }
  join_paths(it, files, sizeof files);
  join_velocity_paths(it, vfiles, sizeof vfiles);
  struct batch_outcome o = {it->id, files, vfiles, r->status, r->message, st == PF_OK ? &r->job : NULL,
                            r->have_res ? res : NULL, r->inputs_sha, psha, b->settings_sha,
                            pf_now_s() - t0, it->match, r->retry};
  struct batch_row row = {0};
  st = pf_batch_row_from_outcome(&row, &o);
  struct pf_error werr = {0};
  if (st == PF_OK) st = pf_batch_row_write(&row, row_path, &werr);
  pf_batch_row_clear(&row);
  pf_fit_file_job_release(&r->job);
  if (st != PF_OK) {
    pf_error_format(&werr, r->message, sizeof r->message);
    return PF_BATCH_NO_ROW;
  }
  b->row_path[i] = strdup(row_path);
  return strcmp(r->status, "ok") == 0 || strcmp(r->status, "flagged") == 0 ? PF_BATCH_OK
                                                                            : PF_BATCH_FAILED;
}

/* Progress after one item (the lock is held). */
static void report(struct pf_batch *b, size_t i, enum pf_batch_outcome outcome,
                   const struct item_run *r) {
  if (b->progress == NULL) return;
  struct pf_batch_progress p = {i, b->list.item[i].id, outcome, r->up_to_date_ok,
                                outcome == PF_BATCH_FAILED || outcome == PF_BATCH_NO_ROW
                                    ? r->message : "",
                                b->done, b->list.n, b->failed, b->skipped, pf_now_s() - b->t_start,
                                outcome == PF_BATCH_OK ? r->status : NULL};
  b->progress(b->progress_user, &p);
}

static int stop_requested(const struct pf_batch *b) { return b->stop != NULL && *b->stop != 0; }

/* A worker: takes items until none is left or a stop is requested. */
static void *worker(void *arg) {
  struct pf_batch *b = arg;
  struct pf_fit_result *res = pf_fit_result_alloc();
  struct item_run *r = malloc(sizeof *r);
  for (;;) {
    pthread_mutex_lock(&b->lock);
    size_t i = b->next;
    int go = !stop_requested(b) && i < b->list.n && res && r;
    if (go) b->next++;
    pthread_mutex_unlock(&b->lock);
    if (!go) break;
    enum pf_batch_outcome outcome = run_item(b, i, res, r);
    pthread_mutex_lock(&b->lock);
    b->done++;
    b->failed += outcome != PF_BATCH_OK && !(outcome == PF_BATCH_UP_TO_DATE && r->up_to_date_ok);
    b->skipped += outcome == PF_BATCH_UP_TO_DATE;
    report(b, i, outcome, r);
    pthread_mutex_unlock(&b->lock);
  }
  free(r);
  pf_fit_result_free(res);
  return NULL;
}

/* Runs the workers; returns 0, or -1 when no thread could be started. */
static int run_workers(struct pf_batch *b, long jobs) {
  pthread_t th[PF_BATCH_MAX_JOBS];
  int n = (int)fmin((double)jobs, fmin(PF_BATCH_MAX_JOBS, fmax(1, (double)b->list.n))), started = 0;
  pthread_attr_t attr;
  pthread_attr_init(&attr);
  pthread_attr_setstacksize(&attr, PF_BATCH_THREAD_STACK_BYTES);
  for (int k = 0; k < n; k++)
    if (pthread_create(&th[started], &attr, worker, b) == 0) started++;
  pthread_attr_destroy(&attr);
  for (int k = 0; k < started; k++) pthread_join(th[k], NULL);
  return started > 0 ? 0 : -1;
}

/* Writes the summary of what is done. */
static enum pf_status finish(struct pf_batch *b, struct pf_error *err) {
  struct pf_batch_settings_ctx sc = {&b->o, b->params_sha, b->pair_sha, b->settings_sha, b->manifest,
                                     &b->sums, b->sums_sha, b->n_bad, b->bad};
  struct pf_json *settings = pf_batch_settings_json(&sc);
  char shard[48];
  snprintf(shard, sizeof shard, "%lu/%lu", b->o.shard_k, b->o.shard_n);
  struct batch_summary_info info = {b->o.tool_version, settings, b->list.n, b->failed,
                                    b->interrupted, b->o.shard_n ? shard : NULL};
  enum pf_status st = pf_batch_summary_write(b->o.outdir, b->row_path, b->list.n, &info, err);
  pf_json_free(settings);
  return st;
}

/* Creates and removes a probe file in dir, so that an output directory
 * nothing can be written in (a read-only file system, /proc; root ignores
 * permission bits) stops the batch before any fit. PF_ERR_IO, err says why. */
static enum pf_status probe_writable(const char *dir, struct pf_error *err) {
  char p[4200];
  snprintf(p, sizeof p, "%s/.pulsefit-probe-XXXXXX", dir);
  int fd = mkstemp(p);
  if (fd < 0)
    return pf_error_set(err, PF_ERR_IO, dir, 0, "cannot write in the output directory: %s",
                        strerror(errno));
  close(fd);
  unlink(p);
  return PF_OK;
}

enum pf_status pf_batch_run(struct pf_batch *b, pf_batch_progress_fn progress, void *user,
                            const volatile sig_atomic_t *stop, struct pf_error *err) {
  enum pf_status st = pf_batch_prepare(b, err);
  if (st != PF_OK) return st;
  if ((st = pf_batch_make_dirs(b->o.outdir, err)) != PF_OK || (st = probe_writable(b->o.outdir, err)) != PF_OK)
    return st;
  pf_batch_settings_hash(&b->o, b->settings_sha);
  b->row_path = calloc(b->list.n + 1, sizeof *b->row_path);
  if (b->row_path == NULL || pthread_mutex_init(&b->lock, NULL) != 0) {
    free(b->row_path);
    b->row_path = NULL;
    return pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
  }
  b->progress = progress;
  b->progress_user = user;
  b->stop = stop;
  b->next = b->done = b->failed = b->skipped = 0;
  b->t_start = pf_now_s();
  long jobs = b->o.jobs > 0 ? b->o.jobs : sysconf(_SC_NPROCESSORS_ONLN);
  if (run_workers(b, jobs > 0 ? jobs : 1) != 0)
    st = pf_error_set(err, PF_ERR_INTERNAL, NULL, 0, "cannot start worker threads");
  b->interrupted = stop_requested(b);
  if (st == PF_OK) st = finish(b, err);
  pthread_mutex_destroy(&b->lock);
  for (size_t i = 0; i < b->list.n; i++) free(b->row_path[i]);
  free(b->row_path);
  b->row_path = NULL;
  return st;
}

