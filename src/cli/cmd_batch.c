/* cmd_batch.c: `pulsefit batch DIR --params P.ini -o OUTDIR`: fits every
 * recording under DIR (or of a manifest) in worker threads, one
 * OUTDIR/ID/ per input, with a row per input and OUTDIR/summary.{csv,json};
 * --resume skips inputs already done with the same inputs and settings,
 * SIGINT/SIGTERM stop cleanly. docs/cli.md. */
#include <errno.h>
#include <signal.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "cli.h"
#include "fit_opts.h"
#include "pulsefit/batch.h"

enum batch_opt { BO_PARAMS = 1, BO_OUTPUT, BO_PATTERN, BO_RECURSIVE, BO_MANIFEST, BO_SUMMARY, BO_NO_SUMMARY, BO_PAIR_PARAMS, BO_JOBS, BO_RESUME, BO_SHARD, BO_QUIET };

static const struct cli_opt batch_opts[] = {
    {BO_PARAMS, "params", 'p', "FILE", "parameter file with free parameters (fit LO HI); required"},
    {BO_OUTPUT, "output", 'o', "DIR", "output folder (created, with its parents, if missing); required"},
    {BO_PATTERN, "pattern", 0, "GLOB", "only files whose name matches GLOB (e.g. '*_pwa.txt')"},
    {BO_RECURSIVE, "recursive", 'r', NULL, "descend into subdirectories"},
    {BO_MANIFEST, "manifest", 0, "FILE.csv", "inputs from a CSV with columns id,aorta,radial[,aorta.u,radial.u] (instead of DIR; - reads it from stdin)"},
    {BO_SUMMARY, "summary", 0, "FILE", "SphygmoCor summary export: patient ids, brachial SBP/DBP (repeatable)"},
    {BO_NO_SUMMARY, "no-summary", 0, NULL, "do not read the summary exports found in DIR (--summary still is)"},
    {BO_PAIR_PARAMS, "pair-params", 0, "FILE", "parameter file of joint aortic-radial fits (e.g. fits/pair.ini)"},
    {BO_JOBS, "jobs", 'j', "N", "worker threads (default: the number of cores)"},
    {BO_RESUME, "resume", 0, NULL, "skip inputs whose outputs are complete and up to date"},
    {BO_SHARD, "shard", 0, "K/N", "fit only the K-th of N deterministic shards (pulsefit merge joins them)"},
    CLI_FIT_OPTS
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
    "fitted jointly with --pair-params. STEM_u.csv (STEM_u2.csv ..) beside\n"
    "STEM.csv, or a manifest column aorta.u / radial.u, is a flow-velocity\n"
    "recording fitted with that pressure (as 'fit SITE.u=FILE'; docs/formats.md\n"
    "\"Velocity recordings in a batch\"). SphygmoCor summary exports found in DIR\n"
    "(whatever --pattern) or given with --summary give each input its patient\n"
    "id and brachial SBP/DBP (docs/formats.md). Writes OUTDIR/ID/ (the fit's\n"
    "files and row.csv) and OUTDIR/summary.csv and summary.json in id order.\n"
    "Exit status 0 when every input was fitted, 4 when some failed (their rows\n"
    "say why) or a summary export could not be read, 130 when interrupted (the\n"
    "summary holds what was done).",
    batch_opts, handle, run_batch};

#define BATCH_MAX_SUMMARY 16 /* --summary files */

/* Options of one run. */
struct batch_args {
  struct pf_batch_options o;                 /* what the batch does */
  const char *manifest;                      /* --manifest */
  const char *summary[BATCH_MAX_SUMMARY];    /* --summary FILE ... */
  int n_summary;                             /* how many */
  int quiet;                                 /* -q */
  char shard_text[48];                       /* "K/N" as given */
  enum pf_plot_format plot_fmt;              /* --plot-format */
};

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
  a->o.shard_k = (unsigned long)k;
  a->o.shard_n = (unsigned long)n;
  snprintf(a->shard_text, sizeof a->shard_text, "%ld/%ld", k, n);
  return 0;
}

static int handle(void *user, int id, const char *arg) {
  struct batch_args *a = user;
  switch ((enum batch_opt)id) {
    case BO_PARAMS: a->o.params_path = arg; return 0;
    case BO_PAIR_PARAMS: a->o.pair_params_path = arg; return 0;
    case BO_OUTPUT: a->o.outdir = arg; return 0;
    case BO_PATTERN: a->o.pattern = arg; return 0;
    case BO_MANIFEST: a->manifest = arg; return 0;
    case BO_NO_SUMMARY: a->o.skip_found_summaries = 1; return 0;
    case BO_SUMMARY:
      if (a->n_summary == BATCH_MAX_SUMMARY)
        return cli_usage_error(&cmd_batch, "at most %d --summary files", BATCH_MAX_SUMMARY);
      a->summary[a->n_summary++] = arg;
      return 0;
    case BO_RECURSIVE: a->o.recursive = 1; return 0;
    case BO_RESUME: a->o.resume = 1; return 0;
    case BO_QUIET: a->quiet = 1; return 0;
    case BO_JOBS: return parse_count_opt("jobs", arg, 1, &a->o.jobs);
    case BO_SHARD: return parse_shard(a, arg);
  }
  const struct cli_fit_targets t = {&a->o.fit, &a->o.read, &a->o.resample_hz, &a->plot_fmt};
  return cli_fit_opt(&cmd_batch, &t, id, arg);
}

/* Copies s to buf on one line: control characters (a newline in a file
 * name) as '?', as in the error messages. */
static const char *one_line(const char *s, char *buf, size_t size) {
  snprintf(buf, size, "%s", s);
  for (char *c = buf; *c; c++)
    if ((unsigned char)*c < 0x20 || *c == 0x7f) *c = '?';
  return buf;
}

/* Progress after one input: a line per input (with the reason of a
 * failure), or a bar on a terminal. */
static void on_progress(void *user, const struct pf_batch_progress *p) {
  const struct batch_args *a = user;
  if (a->quiet) return;
  double rate = p->elapsed_s > 0 ? (double)(p->done - p->skipped) / p->elapsed_s : 0;
  if (!isatty(2)) {
    const char *what = p->outcome == PF_BATCH_UP_TO_DATE ? "up to date"
                       : p->outcome == PF_BATCH_OK       ? (p->status ? p->status : "ok")
                       : p->outcome == PF_BATCH_FAILED   ? "failed"
                                                         : "error";
    char id[1024], why[1200];
    fprintf(stderr, "batch: %zu/%zu %s: %s%s%s\n", p->done, p->total, one_line(p->id, id, sizeof id),
            what, p->reason[0] ? ": " : "", one_line(p->reason, why, sizeof why));
    return;
  }
  int width = 30, fill = p->total ? (int)((double)width * (double)p->done / (double)p->total) : width;
  double eta = rate > 0 ? (double)(p->total - p->done) / rate : 0;
  fprintf(stderr, "\r[%.*s%*s] %zu/%zu, %zu failed, %.2f files/s, ETA %ld:%02ld ", fill,
          "##############################", width - fill, "", p->done, p->total, p->failed, rate,
          (long)eta / 60, (long)eta % 60);
  if (p->done == p->total) fputc('\n', stderr);
}

/* Notes of the batch: errors always, warnings unless -q. */
static void on_note(void *user, enum pf_batch_note_kind kind, const char *text) {
  const struct batch_args *a = user;
  if (kind == PF_BATCH_NOTE_ERROR) cli_error("%s", text);
  else if (!a->quiet) cli_warn("%s", text);
}

/* Set by SIGINT / SIGTERM: take no new inputs. */
static volatile sig_atomic_t stop_requested;

static void on_signal(int sig) {
  (void)sig;
  stop_requested = 1;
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

/* 1 when arg is "-" (standard input or output). */
static int is_dash(const char *arg) { return arg != NULL && strcmp(arg, "-") == 0; }

/* '-' where batch needs a folder or a named file: refused (a batch reads
 * its files by name, more than once, and hashes them for --resume); but
 * --manifest - is the manifest on stdin.
 * Returns -1 to go on, or an exit code. */
static int check_dashes(const struct batch_args *a, char **pos, int n_pos) {
  if (is_dash(a->o.outdir))
    return cli_usage_error(&cmd_batch, "-o takes a folder (one subfolder per input and "
                           "summary.csv); '-' (stdout) cannot hold them");
  for (int i = 0; i < n_pos; i++)
    if (is_dash(pos[i]))
      return cli_usage_error(&cmd_batch, "DIR is a folder of recordings; '-' (stdin) is not one "
                             "(fit one recording from stdin with 'pulsefit fit -')");
  /* --manifest - reads the manifest from stdin (its paths relative to the
   * current directory): it is read once, and --resume hashes the inputs
   * it names, not the manifest. */
  const char *what = is_dash(a->o.params_path) ? "--params"
                   : is_dash(a->o.pair_params_path) ? "--pair-params" : NULL;
  for (int k = 0; k < a->n_summary && what == NULL; k++)
    if (is_dash(a->summary[k])) what = "--summary";
  if (what != NULL)
    return cli_usage_error(&cmd_batch, "%s takes a file name: batch reads its files by name "
                           "(and hashes them for --resume), so '-' (stdin) is not accepted; "
                           "save it to a file first", what);
  return -1;
}

/* Checks the command line. Returns -1 to go on, or an exit code. */
static int check_args(const struct batch_args *a, char **pos, int n_pos) {
  if (a->o.params_path == NULL) return cli_usage_error(&cmd_batch, "--params FILE is required");
  if (a->o.outdir == NULL) return cli_usage_error(&cmd_batch, "-o OUTDIR is required");
  if (a->manifest ? n_pos > 1 : n_pos != 1)
    return cli_usage_error(&cmd_batch, "expected one DIR (or --manifest FILE), got %d arguments", n_pos);
  int r = check_dashes(a, pos, n_pos);
  if (r >= 0) return r;
  if (a->manifest && (a->o.pattern || a->o.recursive))
    return cli_usage_error(&cmd_batch, "--pattern and --recursive select files of DIR, not of a manifest");
  return -1;
}

/* The final line and the exit code of a run. */
static int report_end(const struct batch_args *a, const struct pf_batch_counts *c) {
  if (!a->quiet)
    printf("batch: %s%s%s%zu inputs, %zu done (%zu up to date), %zu failed%s; wrote %s/summary.csv\n",
           a->o.shard_n ? "shard " : "", a->o.shard_n ? a->shard_text : "", a->o.shard_n ? ": " : "",
           c->n_inputs, c->done, c->up_to_date, c->failed, c->interrupted ? ", interrupted" : "",
           a->o.outdir);
  if (c->interrupted) return CLI_EXIT_INTERRUPTED;
  return c->failed || c->not_run || c->summary_failed ? CLI_EXIT_NOCONV : CLI_EXIT_OK;
}

/* --profile NAME: each name a free parameter of --params and of
 * --pair-params (every fit profiles them). Returns -1 to go on, or an exit
 * code. */
static int check_profile_params(const struct batch_args *a) {
  if (a->o.fit.profile_params[0] == '\0') return -1;
  const char *path[2] = {a->o.params_path, a->o.pair_params_path};
  struct pf_params *p = malloc(sizeof *p);
  int rc = p ? -1 : CLI_EXIT_RUNTIME;
  for (int k = 0; k < 2 && rc < 0; k++) {
    if (path[k] == NULL) continue;
    struct pf_error err = {0};
    int c = cli_read_params(path[k], p);
    if (c != 0) rc = c;
    else if (pf_fit_check_profile_params(p, a->o.fit.profile_params, &err) != PF_OK)
      rc = cli_usage_error(&cmd_batch, "%s: %s", path[k], err.msg);
  }
  free(p);
  return rc;
}

/* Selects the inputs, fits them, writes the summary. Returns an exit code. */
static int run(struct pf_batch *b, struct batch_args *a, const char *dir) {
  struct pf_error err = {0};
  enum pf_status st = a->manifest ? pf_batch_add_manifest(b, a->manifest, &err)
                                  : pf_batch_add_folder(b, dir, &err);
  if (st == PF_ERR_INVALID && strstr(err.msg, "the output directory is the input directory")) {
    cli_error("%s: %s", a->o.outdir, err.msg);
    return CLI_EXIT_USAGE;
  }
  for (int k = 0; k < a->n_summary && st == PF_OK; k++) st = pf_batch_add_summary(b, a->summary[k], &err);
  if (st == PF_OK) st = pf_batch_prepare(b, &err);
  if (st != PF_OK) return cli_fail(st, &err);
  install_signals();
  if ((st = pf_batch_run(b, on_progress, a, &stop_requested, &err)) != PF_OK) {
    cli_fail(st, &err);
    return CLI_EXIT_RUNTIME;
  }
  struct pf_batch_counts c;
  pf_batch_get_counts(b, &c);
  return report_end(a, &c);
}

static int run_batch(int argc, char **argv) {
  struct batch_args a = {0};
  pf_batch_options_init(&a.o);
  a.o.tool_version = PF_VERSION;
  a.plot_fmt = PF_PLOT_PNG;
  int first, r = cli_parse(&cmd_batch, argc, argv, &a, &first);
  if (r >= 0) return r;
  if ((r = check_args(&a, argv + first, argc - first)) >= 0) return r;
  a.o.plot_svg = a.plot_fmt == PF_PLOT_SVG;
  if ((r = check_profile_params(&a)) >= 0) return r;
  struct pf_error err = {0};
  struct pf_batch *b = NULL;
  enum pf_status st = pf_batch_create(&a.o, &b, &err);
  if (st != PF_OK) return cli_fail(st, &err);
  pf_batch_set_notes(b, on_note, &a);
  int rc = run(b, &a, a.manifest ? "" : argv[first]);
  pf_batch_free(b);
  return rc;
}
