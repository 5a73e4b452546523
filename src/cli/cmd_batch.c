/* cmd_batch.c: `pulsefit batch DIR --params P.ini -o OUTDIR`: fits every
 * recording under DIR (or of a manifest) in worker threads, one
 * OUTDIR/ID/ per input, with a row per input and OUTDIR/summary.{csv,json};
 * --resume skips inputs already done with the same inputs and settings,
 * SIGINT/SIGTERM stop cleanly. docs/cli.md. */
#include <dirent.h>
#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <signal.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "batch.h"
#include "batch_inputs.h"
#include "batch_summary.h"
#include "cli.h"
#include "fit_opts.h"
#include "report/fit_job.h"
#include "io/hash.h"
#include "io/output.h"

enum batch_opt { BO_PARAMS = 1, BO_OUTPUT, BO_PATTERN, BO_RECURSIVE, BO_MANIFEST, BO_SUMMARY, BO_NO_SUMMARY, BO_PAIR_PARAMS, BO_JOBS, BO_RESUME, BO_SHARD, BO_QUIET };

static const struct cli_opt batch_opts[] = {
    {BO_PARAMS, "params", 'p', "FILE", "parameter file with free parameters (fit LO HI); required"},
    {BO_OUTPUT, "output", 'o', "DIR", "output directory (created, with its parents, if missing); required"},
    {BO_PATTERN, "pattern", 0, "GLOB", "only files whose name matches GLOB (e.g. '*_pwa.txt')"},
    {BO_RECURSIVE, "recursive", 'r', NULL, "descend into subdirectories"},
    {BO_MANIFEST, "manifest", 0, "FILE.csv", "inputs from a CSV with columns id,aorta,radial (instead of DIR)"},
    {BO_SUMMARY, "summary", 0, "FILE", "SphygmoCor summary export: patient ids, brachial SBP/DBP (repeatable)"},
    {BO_NO_SUMMARY, "no-summary", 0, NULL, "do not read the summary exports found in DIR (--summary still is)"},
    {BO_PAIR_PARAMS, "pair-params", 0, "FILE", "parameter file of joint aortic-radial fits (e.g. fits/pair.ini)"},
    {BO_JOBS, "jobs", 'j', "N", "worker threads (default: the number of cores)"},
    {BO_RESUME, "resume", 0, NULL, "skip inputs whose outputs are complete and up to date"},
    {BO_SHARD, "shard", 0, "K/N", "fit only the K-th of N deterministic shards (pulsefit merge joins them)"},
    CLI_FIT_OPTS,
    {BO_QUIET, "quiet", 'q', NULL, "print nothing but errors (no progress)"},
    CLI_OPT_END};

static int run_batch(int argc, char **argv);
static int handle(void *user, int id, const char *arg);

const struct cli_command cmd_batch = {
    "batch", "fit every recording of a directory or manifest, in parallel",
    "DIR --params P.ini -o OUTDIR [OPTIONS] | --manifest FILE.csv --params P.ini -o OUTDIR",
    "Fits each recording under DIR (.csv .tsv .txt .hea; --pattern, --recursive)\n"
    "or each row of --manifest, as 'pulsefit fit' would, with -j worker\n"
    "threads. ID_aortic.* and ID_radial.* (or a manifest row with both) are\n"
    "fitted jointly with --pair-params. SphygmoCor summary exports found in DIR\n"
    "(whatever --pattern) or given with --summary give each input its patient\n"
    "id and brachial SBP/DBP (docs/formats.md). Writes OUTDIR/ID/ (the fit's\n"
    "files and row.csv) and OUTDIR/summary.csv and summary.json in id order.\n"
    "Exit status 0 when every input was fitted, 4 when some failed (their rows\n"
    "say why) or a summary export could not be read, 130 when interrupted (the\n"
    "summary holds what was done).",
    batch_opts, handle, run_batch};

#define BATCH_MAX_SUMMARY 16 /* --summary files */
#define BATCH_BAD_KEPT 8     /* unreadable summary exports named in summary.json */

/* Options of one run. */
struct batch_args {
  const char *params, *pair_params, *outdir; /* --params, --pair-params, -o */
  const char *pattern, *manifest;            /* --pattern, --manifest */
  const char *summary[BATCH_MAX_SUMMARY];    /* --summary FILE ... */
  int n_summary, no_summary;                 /* how many; --no-summary */
  int recursive, resume, quiet;              /* flags */
  long jobs;                                 /* -j, 0 = cores */
  long shard_k, shard_n;                     /* --shard K/N (1-based K), 0/0 = all */
  char shard_text[48];                       /* "K/N" as given, for summary.json */
  struct pf_fit_options fo;                  /* fit options */
  struct pf_read_opts ro;                    /* input options */
  double resample_hz;                        /* < 0 automatic */
  enum pf_plot_format plot_fmt;              /* --plot-format */
};

/* Set by SIGINT / SIGTERM: take no new inputs. */
static volatile sig_atomic_t stop_requested;

static void on_signal(int sig) {
  (void)sig;
  stop_requested = 1;
}

static int parse_count_opt(const char *name, const char *arg, long min, long *out) {
  if (cli_parse_count(arg, out) != 0 || *out < min)
    return cli_usage_error(&cmd_batch, "--%s needs a whole number >= %ld, got '%s'", name, min, arg);
  return 0;
}

/* --shard K/N: whole numbers with 1 <= K <= N. */
static int parse_shard(struct batch_args *a, const char *arg) {
  char *end = NULL, *end2 = NULL;
  errno = 0;
  long k = strtol(arg, &end, 10), n = 0;
  if (end != arg && *end == '/') n = strtol(end + 1, &end2, 10);
  if (end == arg || *end != '/' || end2 == end + 1 || end2 == NULL || *end2 != '\0' || errno ||
      k < 1 || n < k || n > 1000000)
    return cli_usage_error(&cmd_batch, "--shard needs K/N with 1 <= K <= N (e.g. 2/8), got '%s'", arg);
  a->shard_k = k;
  a->shard_n = n;
  snprintf(a->shard_text, sizeof a->shard_text, "%ld/%ld", k, n);
  return 0;
}

static int handle(void *user, int id, const char *arg) {
  struct batch_args *a = user;
  switch ((enum batch_opt)id) {
    case BO_PARAMS: a->params = arg; return 0;
    case BO_PAIR_PARAMS: a->pair_params = arg; return 0;
    case BO_OUTPUT: a->outdir = arg; return 0;
    case BO_PATTERN: a->pattern = arg; return 0;
    case BO_MANIFEST: a->manifest = arg; return 0;
    case BO_NO_SUMMARY: a->no_summary = 1; return 0;
    case BO_SUMMARY:
      if (a->n_summary == BATCH_MAX_SUMMARY)
        return cli_usage_error(&cmd_batch, "at most %d --summary files", BATCH_MAX_SUMMARY);
      a->summary[a->n_summary++] = arg;
      return 0;
    case BO_RECURSIVE: a->recursive = 1; return 0;
    case BO_RESUME: a->resume = 1; return 0;
    case BO_QUIET: a->quiet = 1; return 0;
    case BO_JOBS: return parse_count_opt("jobs", arg, 1, &a->jobs);
    case BO_SHARD: return parse_shard(a, arg);
  }
  const struct cli_fit_targets t = {&a->fo, &a->ro, &a->resample_hz, &a->plot_fmt};
  return cli_fit_opt(&cmd_batch, &t, id, arg);
}

/* Everything the workers share. */
struct batch_ctx {
  const struct batch_args *a;        /* options */
  struct batch_list *list;           /* inputs */
  const struct pf_params *params;    /* --params */
  const struct pf_params *pair;      /* --pair-params, or NULL */
  char params_sha[PF_SHA256_HEX];    /* their hashes */
  char pair_sha[PF_SHA256_HEX];
  char settings_sha[PF_SHA256_HEX];  /* hash of the settings that change a fit */
  char **row_path;                   /* per item: its row file once done, else NULL */
  pthread_mutex_t lock;              /* guards the fields below */
  size_t next;                       /* next item to take */
  size_t done, failed, skipped;      /* progress counts */
  double t_start;                    /* wall clock at the start */
  int tty;                           /* 1: progress bar; 0: a line per input */
  struct batch_summaries sums;       /* the summary exports read */
  char sums_sha[PF_SHA256_HEX];      /* their combined hash, "" when none */
  size_t n_bad;                      /* summary exports that could not be read */
  char bad[BATCH_BAD_KEPT][PF_ERROR_TEXT_MAX + 80]; /* the first ones: FILE:LINE: what */
};

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* The settings that change a fit, as text (hashed for --resume). */
static void settings_text(const struct batch_args *a, char *buf, size_t size) {
  const struct pf_fit_options *o = &a->fo;
  snprintf(buf, size,
           "tool=%s;seed=%lu;starts=%d;local_maxeval=%d;polish=%d/%d;maxeval=%ld;"
           "ftol=%.17g;xtol=%.17g;algorithm=%s;max_omega=%.17g;dense=%d;profile=%d;"
           "resample=%.17g;format=%d;signal=%s;rate=%.17g;plot=%d;staged=%d;tries=%d",
           PF_VERSION, o->seed, o->n_starts, o->local_maxeval, o->polish_count,
           o->polish_maxiter, o->maxeval, o->ftol_rel, o->xtol_rel, o->algorithm,
           o->max_omega_rad_s, o->dense_factor, o->profile_u_c, a->resample_hz,
           (int)a->ro.format, a->ro.signal ? a->ro.signal : "", a->ro.rate_hz, (int)a->plot_fmt,
           o->staged, o->tries > 1 ? o->tries : 1);
}

/* The settings as the JSON object of summary.json. */
static struct pf_json *settings_json(const struct batch_ctx *c) {
  const struct batch_args *a = c->a;
  struct pf_json *j = pf_json_object();
  if (j == NULL) return NULL;
  pf_json_add_string(j, "params", a->params);
  pf_json_add_string(j, "params_sha256", c->params_sha);
  if (a->pair_params) pf_json_add_string(j, "pair_params", a->pair_params);
  if (a->pair_params) pf_json_add_string(j, "pair_params_sha256", c->pair_sha);
  pf_json_add_string(j, "settings_sha256", c->settings_sha);
  pf_json_add_number(j, "seed", (double)a->fo.seed);
  pf_json_add_number(j, "tries", a->fo.tries > 1 ? a->fo.tries : 1);
  pf_json_add_number(j, "starts", a->fo.n_starts);
  pf_json_add_number(j, "maxeval", (double)a->fo.maxeval);
  pf_json_add_string(j, "algorithm", a->fo.algorithm);
  pf_json_add_number(j, "max_omega_rad_s", a->fo.max_omega_rad_s);
  pf_json_add_bool(j, "profile_u_c", a->fo.profile_u_c);
  pf_json_add_bool(j, "staged", a->fo.staged);
  pf_json_add_number(j, "resample_hz", a->resample_hz);
  pf_json_add_string(j, "format", pf_input_format_name(a->ro.format));
  pf_json_add_string(j, "plot_format", a->plot_fmt == PF_PLOT_SVG ? "svg" : "png");
  if (a->pattern) pf_json_add_string(j, "pattern", a->pattern);
  if (a->manifest) pf_json_add_string(j, "manifest", a->manifest);
  pf_json_add_bool(j, "recursive", a->recursive);
  struct pf_json *files = pf_json_array(), *bad = pf_json_array();
  for (size_t i = 0; files && i < c->sums.n_files; i++) pf_json_add_string(files, NULL, c->sums.file[i]);
  for (size_t i = 0; bad && i < c->n_bad && i < BATCH_BAD_KEPT; i++) pf_json_add_string(bad, NULL, c->bad[i]);
  pf_json_add(j, "summary_exports", files);
  pf_json_add_string(j, "summary_exports_sha256", c->sums_sha);
  pf_json_add_number(j, "summary_exports_failed", (double)c->n_bad);
  pf_json_add(j, "summary_errors", bad);
  return j;
}

/* Joins the item's paths with ';'. */
static void join_paths(const struct batch_item *it, char *buf, size_t size) {
  buf[0] = '\0';
  for (int k = 0; k < it->n; k++) {
    size_t len = strlen(buf);
    snprintf(buf + len, size - len, "%s%s", k ? ";" : "", it->path[k]);
  }
}

/* Hashes of the item's files joined by ';'. */
static enum pf_status hash_inputs(const struct batch_item *it, char *buf, size_t size,
                                  struct pf_error *err) {
  buf[0] = '\0';
  for (int k = 0; k < it->n; k++) {
    char h[PF_SHA256_HEX];
    enum pf_status st = pf_sha256_file(it->path[k], h, err);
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
  if (batch_row_read(row_path, &row, NULL) != PF_OK) return 0;
  const char *ih = batch_row_get(&row, "inputs_sha256"), *ph = batch_row_get(&row, "params_sha256");
  const char *sh = batch_row_get(&row, "settings_sha256"), *outs = batch_row_get(&row, "outputs");
  const char *status = batch_row_get(&row, "status");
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
  *ok = good && strcmp(status, "ok") == 0;
  batch_row_clear(&row);
  return good;
}

/* --resume of an up-to-date row: its summary-export cells are set to this
 * run's match, and the row rewritten when they changed (no refit: the
 * export does not enter the fit). */
static enum pf_status refresh_match(const char *row_path, const struct batch_match *m) {
  struct batch_row row = {0};
  int changed = 0;
  enum pf_status st = batch_row_read(row_path, &row, NULL);
  if (st == PF_OK) st = batch_row_set_match(&row, m, &changed);
  if (st == PF_OK && changed) st = batch_row_write(&row, row_path, NULL);
  batch_row_clear(&row);
  return st;
}

/* Removes temporary files (NAME.tmpXXXXXX) left in dir by a killed run. */
static void remove_stale(const char *dir);

/* Sets up the job of an item: parameter file, sites. Returns PF_OK or an
 * error for the item's row. */
static enum pf_status item_job(const struct batch_ctx *c, const struct batch_item *it,
                               const char *dir, struct pf_fit_job *job, struct pf_error *err) {
  const struct pf_params *p = it->pair ? c->pair : c->params;
  if (p == NULL)
    return pf_error_set(err, PF_ERR_INVALID, it->path[0], 0,
                        "an aortic-radial pair needs --pair-params");
  *job = (struct pf_fit_job){.params_path = it->pair ? c->a->pair_params : c->a->params,
                             .params = p, .fo = &c->a->fo, .ro = &c->a->ro,
                             .resample_hz = c->a->resample_hz, .outdir = dir,
                             .plot_fmt = c->a->plot_fmt, .tool_version = PF_VERSION,
                             .n_inputs = it->n};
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
  return PF_OK;
}

/* The state of one item's run, for its row. */
struct item_run {
  struct pf_fit_job job;        /* the job */
  struct pf_error err;          /* the failure, if any */
  char inputs_sha[2 * PF_SHA256_HEX + 2]; /* input hashes */
  char message[1100];           /* row message */
  const char *status;           /* row status */
  int have_res;                 /* 1 when res holds this item's result */
};

/* Fits the item (the job is set up). */
static void item_fit(struct item_run *r, struct pf_fit_result *res) {
  enum pf_job_stage stage = PF_JOB_DONE;
  enum pf_status st = pf_fit_file_job(&r->job, res, &stage, &r->err);
  if (st != PF_OK) {
    r->status = "error";
    pf_error_format(&r->err, r->message, sizeof r->message);
    return;
  }
  r->have_res = 1;
  r->status = pf_fit_status_name(res->status);
  snprintf(r->message, sizeof r->message, "%s", res->message);
}

/* Runs one item: resume check, fit, row. Returns 1 when its row is ok, 0
 * when failed, -1 when no row could be written; *skipped = 1 for --resume. */
static int run_item(struct batch_ctx *c, size_t i, struct pf_fit_result *res, struct item_run *r,
                    int *skipped) {
  const struct batch_item *it = &c->list->item[i];
  double t0 = now_s();
  char dir[4096], row_path[4400], files[8400];
  snprintf(dir, sizeof dir, "%s/%s", c->a->outdir, it->id);
  snprintf(row_path, sizeof row_path, "%s/%s", dir, BATCH_ROW_FILE);
  memset(r, 0, sizeof *r);
  *skipped = 0;
  const char *psha = it->pair ? c->pair_sha : c->params_sha;
  enum pf_status st = hash_inputs(it, r->inputs_sha, sizeof r->inputs_sha, &r->err);
  int ok = 0;
  if (st == PF_OK && c->a->resume && up_to_date(dir, row_path, r->inputs_sha, psha, c->settings_sha, &ok)) {
    *skipped = 1;
    if (refresh_match(row_path, it->match) != PF_OK) return -1;
    c->row_path[i] = strdup(row_path);
    return ok;
  }
  if (pf_fit_job_ensure_dir(dir, &r->err) != PF_OK) return -1;
  remove_stale(dir);
  if (st == PF_OK) st = item_job(c, it, dir, &r->job, &r->err);
  if (st == PF_OK) item_fit(r, res);
  else {
    r->status = "error";
    pf_error_format(&r->err, r->message, sizeof r->message);
  }
  join_paths(it, files, sizeof files);
  struct batch_outcome o = {it->id, files, r->status, r->message, st == PF_OK ? &r->job : NULL,
                            r->have_res ? res : NULL, r->inputs_sha, psha, c->settings_sha,
                            now_s() - t0, it->match};
  struct batch_row row = {0};
  st = batch_row_from_outcome(&row, &o);
  if (st == PF_OK) st = batch_row_write(&row, row_path, NULL);
  batch_row_clear(&row);
  pf_fit_file_job_release(&r->job);
  if (st != PF_OK) return -1;
  c->row_path[i] = strdup(row_path);
  return strcmp(r->status, "ok") == 0;
}

static void remove_stale(const char *dir) {
  DIR *d = opendir(dir);
  if (d == NULL) return;
  for (struct dirent *e; (e = readdir(d)) != NULL;) {
    const char *t = strstr(e->d_name, ".tmp");
    if (t == NULL || strlen(t) != 10) continue;
    char p[8192];
    snprintf(p, sizeof p, "%s/%s", dir, e->d_name);
    unlink(p);
  }
  closedir(d);
}

/* Progress after one item (the lock is held). */
static void report(struct batch_ctx *c, size_t i, int outcome, int skipped) {
  if (c->a->quiet) return;
  size_t total = c->list->n, done = c->done;
  double el = now_s() - c->t_start, rate = el > 0 ? (double)(done - c->skipped) / el : 0;
  if (!c->tty) {
    const char *what = skipped ? "up to date" : outcome > 0 ? "ok" : outcome == 0 ? "failed" : "error";
    fprintf(stderr, "batch: %zu/%zu %s: %s\n", done, total, c->list->item[i].id, what);
    return;
  }
  int width = 30, fill = total ? (int)((double)width * (double)done / (double)total) : width;
  double eta = rate > 0 ? (double)(total - done) / rate : 0;
  fprintf(stderr, "\r[%.*s%*s] %zu/%zu, %zu failed, %.2f files/s, ETA %ld:%02ld ", fill,
          "##############################", width - fill, "", done, total, c->failed, rate,
          (long)eta / 60, (long)eta % 60);
  if (done == total) fputc('\n', stderr);
}

/* A worker: takes items until none is left or a stop is requested. */
static void *worker(void *arg) {
  struct batch_ctx *c = arg;
  struct pf_fit_result *res = pf_fit_result_alloc();
  struct item_run *r = malloc(sizeof *r);
  for (;;) {
    pthread_mutex_lock(&c->lock);
    size_t i = c->next;
    int go = !stop_requested && i < c->list->n && res && r;
    if (go) c->next++;
    pthread_mutex_unlock(&c->lock);
    if (!go) break;
    int skipped = 0, outcome = run_item(c, i, res, r, &skipped);
    pthread_mutex_lock(&c->lock);
    c->done++;
    c->failed += outcome != 1;
    c->skipped += skipped;
    report(c, i, outcome, skipped);
    pthread_mutex_unlock(&c->lock);
  }
  free(r);
  pf_fit_result_free(res);
  return NULL;
}

/* Runs the workers; returns 0, or -1 when no thread could be started. */
static int run_workers(struct batch_ctx *c, long jobs) {
  pthread_t th[256];
  int n = (int)fmin((double)jobs, fmin(256, fmax(1, (double)c->list->n))), started = 0;
  pthread_attr_t attr;
  pthread_attr_init(&attr);
  pthread_attr_setstacksize(&attr, 16u << 20); /* the fit keeps large arrays on the stack */
  for (int k = 0; k < n; k++)
    if (pthread_create(&th[started], &attr, worker, c) == 0) started++;
  pthread_attr_destroy(&attr);
  for (int k = 0; k < started; k++) pthread_join(th[k], NULL);
  return started > 0 ? 0 : -1;
}

/* SIGINT and SIGTERM set stop_requested; a second one acts as usual. */
static void install_signals(void) {
  struct sigaction sa;
  memset(&sa, 0, sizeof sa);
  sa.sa_handler = on_signal;
  sa.sa_flags = SA_RESETHAND;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, NULL);
  sigaction(SIGTERM, &sa, NULL);
}

/* Reads a parameter file and its hash. Returns an exit code. */
static int load_params(const char *path, struct pf_params **p, char sha[PF_SHA256_HEX]) {
  struct pf_error err = {0};
  *p = malloc(sizeof **p);
  enum pf_status st = *p ? pf_params_read_file(path, *p, &err) : PF_ERR_NOMEM;
  if (st == PF_OK) st = pf_sha256_file(path, sha, &err);
  return st == PF_OK ? CLI_EXIT_OK : cli_fail(st, &err);
}

/* 1 when OUTDIR (stat st) is the input directory: DIR, or the manifest's. */
static int outdir_is_input_dir(const struct batch_args *a, const char *dir,
                               const struct stat *st) {
  char base[4096];
  snprintf(base, sizeof base, "%s", a->manifest ? a->manifest : dir);
  char *slash = a->manifest ? strrchr(base, '/') : NULL;
  if (a->manifest && slash == NULL) snprintf(base, sizeof base, ".");
  else if (slash != NULL) slash[slash == base] = '\0';
  struct stat in;
  return stat(base, &in) == 0 && in.st_dev == st->st_dev && in.st_ino == st->st_ino;
}

/* Reads one summary export into c->sums. An export that cannot be read is
 * reported (FILE:LINE: what) and counted; the batch goes on. Returns an
 * exit code: 3 when a --summary file (given) cannot be opened. */
static int read_summary(struct batch_ctx *c, const char *path, int given) {
  struct pf_error err = {0};
  enum pf_status st = batch_summaries_add(&c->sums, path, &err);
  if (st == PF_OK) return CLI_EXIT_OK;
  if (given && st == PF_ERR_IO) return cli_fail(st, &err);
  char text[PF_ERROR_TEXT_MAX + 64];
  pf_error_format(&err, text, sizeof text);
  cli_error("%s (summary export not used)", text);
  if (c->n_bad < BATCH_BAD_KEPT) snprintf(c->bad[c->n_bad], sizeof c->bad[0], "%s", text);
  c->n_bad++;
  return CLI_EXIT_OK;
}

/* 1 when path is also one of the --summary files. */
static int given_summary(const struct batch_args *a, const char *path) {
  for (int k = 0; k < a->n_summary; k++)
    if (pf_same_file(a->summary[k], path)) return 1;
  return 0;
}

/* The warnings of the matching: rows without a recording, last rows taken,
 * conflicts between exports. */
static void match_warnings(const struct batch_ctx *c, const struct batch_list *l) {
  size_t last = 0;
  for (size_t i = 0; i < l->n; i++) last += l->item[i].match && l->item[i].match->chose_last;
  char some[1024];
  size_t unused = batch_summaries_unused(&c->sums, some, sizeof some);
  if (unused)
    cli_warn("%zu summary-export rows are of patients without a recording: %s%s", unused, some,
             unused > 3 ? ", ..." : "");
  if (last)
    cli_warn("%zu inputs have several summary rows and no date_time to choose by: the last row "
             "was taken (column summary_match says which)", last);
  for (size_t k = 0; k < c->sums.n_conflicts && k < BATCH_CONFLICTS_KEPT; k++)
    cli_warn("summary exports disagree: %s", c->sums.conflict[k]);
  if (c->sums.n_conflicts > BATCH_CONFLICTS_KEPT)
    cli_warn("%zu more disagreements between summary exports", c->sums.n_conflicts - BATCH_CONFLICTS_KEPT);
}

/* Reads the summary exports (those found unless --no-summary, then the
 * --summary files) and matches every input, before any sharding so that
 * each shard matches as the whole run does. Returns an exit code. */
static int match_summaries(struct batch_ctx *c, struct batch_list *l) {
  const struct batch_args *a = c->a;
  int rc = CLI_EXIT_OK;
  for (size_t i = 0; !a->no_summary && i < l->n_summaries && rc == CLI_EXIT_OK; i++)
    if (!given_summary(a, l->summary[i])) rc = read_summary(c, l->summary[i], 0);
  for (int k = 0; k < a->n_summary && rc == CLI_EXIT_OK; k++) rc = read_summary(c, a->summary[k], 1);
  if (rc != CLI_EXIT_OK) return rc;
  if (batch_summaries_finish(&c->sums) != PF_OK) {
    cli_error("out of memory");
    return CLI_EXIT_RUNTIME;
  }
  batch_summaries_hash(&c->sums, c->sums_sha);
  for (size_t i = 0; i < l->n; i++) {
    if ((l->item[i].match = malloc(sizeof *l->item[i].match)) == NULL) {
      cli_error("out of memory");
      return CLI_EXIT_RUNTIME;
    }
    batch_match_item(&c->sums, &l->item[i], a->ro.format, c->n_bad, l->item[i].match);
  }
  if (!a->quiet) match_warnings(c, l);
  return CLI_EXIT_OK;
}

/* Selects the inputs and matches them to the summary exports. Returns an
 * exit code. */
static int select_inputs(struct batch_ctx *c, const char *dir, struct batch_list *l) {
  const struct batch_args *a = c->a;
  struct pf_error err = {0};
  struct batch_scan sc = {dir, a->pattern, a->recursive, a->pair_params != NULL, 0, 0};
  struct stat st;
  if (stat(a->outdir, &st) == 0) {
    sc.skip_dev = st.st_dev;
    sc.skip_ino = st.st_ino;
    if (outdir_is_input_dir(a, dir, &st)) {
      cli_error("%s: the output directory is the input directory; give another -o",
                a->outdir);
      return CLI_EXIT_USAGE;
    }
  }
  enum pf_status s = a->manifest ? batch_list_manifest(l, a->manifest, &err)
                                 : batch_list_scan(l, &sc, &err);
  if (s != PF_OK) return cli_fail(s, &err);
  int rc = match_summaries(c, l);
  if (rc != CLI_EXIT_OK) return rc;
  if (a->shard_n > 0)
    batch_list_shard(l, a->manifest ? NULL : dir, (unsigned long)(a->shard_k - 1),
                     (unsigned long)a->shard_n);
  if (!a->quiet && l->n_unpaired)
    cli_warn("%zu files are named *_aortic / *_radial: fitted one by one; give "
             "--pair-params (e.g. fits/pair.ini) to fit the pairs jointly", l->n_unpaired);
  return CLI_EXIT_OK;
}

/* Writes the summary of what is done. Returns an exit code. */
static int finish(struct batch_ctx *c) {
  struct pf_json *settings = settings_json(c);
  size_t failed = 0, done = 0;
  for (size_t i = 0; i < c->list->n; i++) done += c->row_path[i] != NULL;
  failed = c->failed + (c->list->n - c->done);
  struct batch_summary_info info = {PF_VERSION, settings, c->list->n, c->failed, stop_requested != 0,
                                    c->a->shard_n ? c->a->shard_text : NULL};
  struct pf_error err = {0};
  enum pf_status st = batch_summary_write(c->a->outdir, c->row_path, c->list->n, &info, &err);
  pf_json_free(settings);
  if (st != PF_OK) {
    cli_fail(st, &err);
    return CLI_EXIT_RUNTIME;
  }
  if (!c->a->quiet)
    printf("batch: %s%s%s%zu inputs, %zu done (%zu up to date), %zu failed%s; wrote %s/summary.csv\n",
           c->a->shard_n ? "shard " : "", c->a->shard_n ? c->a->shard_text : "",
           c->a->shard_n ? ": " : "", c->list->n, done, c->skipped, c->failed,
           stop_requested ? ", interrupted" : "", c->a->outdir);
  if (stop_requested) return CLI_EXIT_INTERRUPTED;
  return failed || c->n_bad ? CLI_EXIT_NOCONV : CLI_EXIT_OK;
}

/* Checks the command line. Returns -1 to go on, or an exit code. */
static int check_args(const struct batch_args *a, int n_pos) {
  if (a->params == NULL) return cli_usage_error(&cmd_batch, "--params FILE is required");
  if (a->outdir == NULL) return cli_usage_error(&cmd_batch, "-o OUTDIR is required");
  if (a->manifest ? n_pos > 1 : n_pos != 1)
    return cli_usage_error(&cmd_batch, "expected one DIR (or --manifest FILE), got %d arguments", n_pos);
  if (a->manifest && (a->pattern || a->recursive))
    return cli_usage_error(&cmd_batch, "--pattern and --recursive select files of DIR, not of a manifest");
  return -1;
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

/* Runs the batch once the inputs are known. Returns an exit code. */
static int run_list(struct batch_ctx *c) {
  struct pf_error err = {0};
  if (batch_make_dirs(c->a->outdir, &err) != PF_OK || probe_writable(c->a->outdir, &err) != PF_OK) {
    cli_fail(PF_ERR_IO, &err);
    return CLI_EXIT_RUNTIME;
  }
  char text[2048];
  settings_text(c->a, text, sizeof text);
  pf_sha256_buffer(text, strlen(text), c->settings_sha);
  c->row_path = calloc(c->list->n + 1, sizeof *c->row_path);
  if (c->row_path == NULL || pthread_mutex_init(&c->lock, NULL) != 0) {
    cli_error("out of memory");
    free(c->row_path);
    return CLI_EXIT_RUNTIME;
  }
  c->t_start = now_s();
  c->tty = isatty(2);
  long jobs = c->a->jobs > 0 ? c->a->jobs : sysconf(_SC_NPROCESSORS_ONLN);
  install_signals();
  int rc = run_workers(c, jobs > 0 ? jobs : 1) == 0 ? finish(c) : CLI_EXIT_RUNTIME;
  if (rc == CLI_EXIT_RUNTIME && c->done == 0) cli_error("cannot start worker threads");
  pthread_mutex_destroy(&c->lock);
  for (size_t i = 0; i < c->list->n; i++) free(c->row_path[i]);
  free(c->row_path);
  return rc;
}

static int run_batch(int argc, char **argv) {
  struct batch_args a = {0};
  pf_fit_options_init(&a.fo);
  pf_read_opts_init(&a.ro);
  a.resample_hz = -1;
  a.plot_fmt = PF_PLOT_PNG;
  int first, r = cli_parse(&cmd_batch, argc, argv, &a, &first);
  if (r >= 0) return r;
  if ((r = check_args(&a, argc - first)) >= 0) return r;
  struct batch_ctx c = {.a = &a};
  struct pf_params *p = NULL, *pair = NULL;
  struct batch_list list = {0};
  int rc = load_params(a.params, &p, c.params_sha);
  if (rc == CLI_EXIT_OK && a.pair_params) rc = load_params(a.pair_params, &pair, c.pair_sha);
  if (rc == CLI_EXIT_OK) rc = select_inputs(&c, a.manifest ? "" : argv[first], &list);
  if (rc == CLI_EXIT_OK) {
    c.list = &list;
    c.params = p;
    c.pair = pair;
    rc = run_list(&c);
  }
  batch_list_free(&list);
  batch_summaries_free(&c.sums);
  free(p);
  free(pair);
  return rc;
}
