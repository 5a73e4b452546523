/* cmd_index.c: `pulsefit index OUTDIR`: the clinical u_c table of a batch
 * output (one row per patient and site: u_c with its 95% interval, a
 * quality flag, the recording's indices), the cohort summary (n, median,
 * IQR, shares ok/poor/failed) and a picture. Reads OUTDIR/summary.csv and,
 * for rows without a fitted site, the fit report. docs/cli.md,
 * docs/clinical-index.md. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "index.h"
#include "pulsefit/batch.h"
#include "pulsefit/clinical.h"
#include "report/plot.h"
#include "io/jsonread.h"
#include "io/output.h"

enum index_opt { IX_OUTPUT = 1, IX_FORMAT, IX_PLOT, IX_MAX_RMSE_MMHG, IX_MAX_DENSE_DEV_MMHG, IX_MAX_CI_REL_WIDTH, IX_INCLUDE_POOR, IX_QUIET };

static const struct cli_opt index_opts[] = {
    {IX_OUTPUT, "output", 'o', "FILE", "output file of the table ('-' = stdout; default OUTDIR/index.csv or .json)"},
    {IX_FORMAT, "format", 0, "csv|json", "table format (default csv, json when FILE ends in .json)"},
    {IX_PLOT, "plot", 0, "FILE.png", "picture: u_c histogram per site and u_c against AIx (.png or .svg)"},
    {IX_MAX_RMSE_MMHG, "max-rmse-mmhg", 0, "X", "poor when the site's RMSE exceeds X mmHg (default 1.0)"},
    {IX_MAX_DENSE_DEV_MMHG, "max-dense-dev-mmhg", 0, "X", "poor when the dense-grid deviation exceeds X mmHg (default 2.0)"},
    {IX_MAX_CI_REL_WIDTH, "max-ci-rel-width", 0, "X", "poor when the 95% CI of u_c is wider than X |u_c| (default 1.0)"},
    {IX_INCLUDE_POOR, "include-poor", 0, NULL, "count poor rows in the cohort statistics and the histogram"},
    {IX_QUIET, "quiet", 'q', NULL, "no cohort summary"},
    CLI_OPT_END};

static int run_index(int argc, char **argv);
static int handle(void *user, int id, const char *arg);

const struct cli_command cmd_index = {
    "index", "the clinical u_c table of a batch output, with a cohort summary",
    "OUTDIR [-o FILE] [--format csv|json] [--plot FILE.png] [--max-rmse-mmhg X] ...",
    "Reads OUTDIR/summary.csv of 'pulsefit batch' and writes one row per patient\n"
    "and site: u_c_m_s with its 95% interval (profile likelihood where computed,\n"
    "else Wald), a quality flag ok/poor/failed (limits on RMSE, dense-grid\n"
    "deviation and CI width; docs/clinical-index.md), the recording's SBP,\n"
    "DBP, PP, MAP, HR, AIx and AIx@75, and the patient id and brachial SBP/DBP\n"
    "of a SphygmoCor summary export. Prints the cohort summary per site (n,\n"
    "median and IQR of u_c over the ok rows, shares ok/poor/failed).\n"
    "u_c is a research index, not a validated diagnostic.",
    index_opts, handle, run_index};

/* Options. */
struct index_args {
  const char *outdir, *output, *plot; /* OUTDIR, -o, --plot */
  int json, format_given;            /* --format json; 1 when --format was given */
  int include_poor, quiet;           /* flags */
  struct pf_uc_limits lim;           /* quality limits */
};

/* A limit: a positive number, or inf to disable the check. */
static int parse_limit(const char *name, const char *arg, double *out) {
  char *end = NULL;
  errno = 0;
  double v = strtod(arg, &end);
  if (end == arg || *end != '\0' || errno || isnan(v) || v <= 0)
    return cli_usage_error(&cmd_index, "--%s needs a number > 0 (or inf), got '%s'", name, arg);
  *out = v;
  return 0;
}

static int handle(void *user, int id, const char *arg) {
  struct index_args *a = user;
  switch ((enum index_opt)id) {
    case IX_OUTPUT: a->output = arg; return 0;
    case IX_PLOT: a->plot = arg; return 0;
    case IX_INCLUDE_POOR: a->include_poor = 1; return 0;
    case IX_QUIET: a->quiet = 1; return 0;
    case IX_FORMAT:
      if (strcmp(arg, "csv") != 0 && strcmp(arg, "json") != 0)
        return cli_usage_error(&cmd_index, "--format is csv or json, not '%s'", arg);
      a->json = strcmp(arg, "json") == 0;
      a->format_given = 1;
      return 0;
    case IX_MAX_RMSE_MMHG: return parse_limit("max-rmse-mmhg", arg, &a->lim.max_rmse_mmhg);
    case IX_MAX_DENSE_DEV_MMHG:
      return parse_limit("max-dense-dev-mmhg", arg, &a->lim.max_dense_dev_mmhg);
    case IX_MAX_CI_REL_WIDTH: return parse_limit("max-ci-rel-width", arg, &a->lim.max_ci_rel_width);
  }
  return CLI_OPT_UNHANDLED;
}

/* State of a run. */
struct index_run {
  const struct index_args *a; /* options */
  char summary[4200];         /* OUTDIR/summary.csv, for messages */
  FILE *f;                    /* the table */
  long rows;                  /* summary rows read */
  int first;                  /* 1 before the first JSON row */
  struct index_points pts;    /* the rows, for the statistics and the plot */
  struct pf_error err[1];     /* the failure, if any */
};

#define N_COLS PF_IX_N_COLS
#define COL_KEY(c) pf_batch_index_col_name((enum pf_batch_index_col)(c))
#define COL_TEXT(c) pf_batch_index_col_text((enum pf_batch_index_col)(c))

/* Index of site name in the points' site list, added when new; -1 for "". */
static enum pf_status site_index(struct index_run *r, const char *name, int *out) {
  struct index_points *p = &r->pts;
  *out = -1;
  if (name[0] == '\0') return PF_OK;
  for (int i = 0; i < p->n_sites; i++)
    if (strcmp(p->site[i], name) == 0) return (*out = i), PF_OK;
  if (p->n_sites == INDEX_MAX_SITES)
    return pf_error_set(r->err, PF_ERR_INVALID, r->summary, r->rows + 2,
                        "more than %d site names", INDEX_MAX_SITES);
  snprintf(p->site[p->n_sites], sizeof p->site[0], "%s", name);
  *out = p->n_sites++;
  return PF_OK;
}

/* Writes line as a CSV line or a JSON object. */
static enum pf_status write_line(struct index_run *r, const struct pf_batch_index_line *l) {
  if (!r->a->json) {
    for (int c = 0; c < N_COLS; c++)
      if (COL_TEXT(c)) pf_csv_put_text(r->f, l->txt[c], c == 0);
      else pf_csv_put_number(r->f, l->num[c], c == 0);
    pf_csv_end_row(r->f);
    return PF_OK;
  }
  struct pf_json *j = pf_json_object();
  enum pf_status st = j ? PF_OK : PF_ERR_NOMEM;
  for (int c = 0; c < N_COLS && st == PF_OK; c++)
    st = COL_TEXT(c) ? pf_json_add_string(j, COL_KEY(c), l->txt[c])
                      : pf_json_add_number(j, COL_KEY(c), l->num[c]);
  if (st == PF_OK) {
    if (!r->first) fputs(",\n", r->f);
    r->first = 0;
    st = pf_json_write(j, r->f);
  }
  pf_json_free(j);
  return st;
}

/* Keeps the row's u_c, flag and AIx for the statistics and the plot. */
static enum pf_status keep_point(struct index_run *r, const struct pf_batch_index_line *l) {
  struct index_points *p = &r->pts;
  if (p->n == p->cap) {
    size_t cap = p->cap ? 2 * p->cap : 256;
    struct index_point *np = realloc(p->pt, cap * sizeof *np);
    if (np == NULL) return pf_error_set(r->err, PF_ERR_NOMEM, r->summary, 0, "out of memory");
    p->pt = np;
    p->cap = cap;
  }
  struct index_point *q = &p->pt[p->n];
  enum pf_status st = site_index(r, l->txt[PF_IX_SITE], &q->site);
  if (st != PF_OK) return st;
  q->flag = strcmp(l->txt[PF_IX_QUALITY], "ok") == 0     ? PF_UC_OK
            : strcmp(l->txt[PF_IX_QUALITY], "poor") == 0 ? PF_UC_POOR : PF_UC_FAILED;
  q->u_c_m_s = l->num[PF_IX_UC];
  q->aix_pct = l->num[PF_IX_AIX];
  p->n++;
  return PF_OK;
}

/* One line of the table: written, and kept for the statistics. */
static enum pf_status on_line(void *user, const struct pf_batch_index_line *l,
                              struct pf_error *err) {
  struct index_run *r = user;
  (void)err;
  enum pf_status st = write_line(r, l);
  if (st == PF_OK) st = keep_point(r, l);
  return st;
}

/* Counts of the rows of site s (s = -2: every row). */
struct counts {
  size_t n, ok, poor, failed;  /* rows by flag */
  struct pf_uc_stats u;        /* u_c of the counted rows */
};

static enum pf_status site_counts(const struct index_run *r, int s, struct counts *c) {
  const struct index_points *p = &r->pts;
  double *u = malloc((p->n + 1) * sizeof *u);
  if (u == NULL) return PF_ERR_NOMEM;
  size_t k = 0;
  *c = (struct counts){0};
  for (size_t i = 0; i < p->n; i++) {
    const struct index_point *q = &p->pt[i];
    if (s != -2 && q->site != s) continue;
    c->n++;
    c->ok += q->flag == PF_UC_OK;
    c->poor += q->flag == PF_UC_POOR;
    c->failed += q->flag == PF_UC_FAILED;
    if (index_counts(q->flag, r->a->include_poor)) u[k++] = q->u_c_m_s;
  }
  pf_uc_stats_compute(u, k, &c->u);
  free(u);
  return PF_OK;
}

static double share(size_t k, size_t n) { return n ? (double)k / (double)n : NAN; }

/* The counts as a JSON object (name NULL: the whole cohort). */
static struct pf_json *counts_json(const struct counts *c, const char *name) {
  struct pf_json *j = pf_json_object();
  if (j == NULL) return NULL;
  if (name) pf_json_add_string(j, "site", name);
  pf_json_add_number(j, "n", (double)c->n);
  pf_json_add_number(j, "n_ok", (double)c->ok);
  pf_json_add_number(j, "n_poor", (double)c->poor);
  pf_json_add_number(j, "n_failed", (double)c->failed);
  pf_json_add_number(j, "share_ok", share(c->ok, c->n));
  pf_json_add_number(j, "share_poor", share(c->poor, c->n));
  pf_json_add_number(j, "share_failed", share(c->failed, c->n));
  if (name == NULL) return j;
  pf_json_add_number(j, "u_c_n", (double)c->u.n);
  pf_json_add_number(j, "u_c_median_m_s", c->u.median_m_s);
  pf_json_add_number(j, "u_c_q1_m_s", c->u.q1_m_s);
  pf_json_add_number(j, "u_c_q3_m_s", c->u.q3_m_s);
  pf_json_add_number(j, "u_c_iqr_m_s", c->u.iqr_m_s);
  pf_json_add_number(j, "u_c_min_m_s", c->u.min_m_s);
  pf_json_add_number(j, "u_c_max_m_s", c->u.max_m_s);
  return j;
}

/* The cohort summary: as text on f, and as JSON (*out, may be NULL). */
static enum pf_status cohort(const struct index_run *r, FILE *f, struct pf_json **out) {
  struct counts all, c;
  enum pf_status st = site_counts(r, -2, &all);
  struct pf_json *j = out ? counts_json(&all, NULL) : NULL, *sites = out ? pf_json_array() : NULL;
  if (st == PF_OK && out && (j == NULL || sites == NULL)) st = PF_ERR_NOMEM;
  const char *over = r->a->include_poor ? "ok or poor" : "ok";
  if (st == PF_OK && f)
    fprintf(f, "index: %ld patients, %zu rows: %zu ok (%.1f%%), %zu poor (%.1f%%), %zu failed (%.1f%%)\n",
            r->rows, all.n, all.ok, 100 * share(all.ok, all.n), all.poor, 100 * share(all.poor, all.n),
            all.failed, 100 * share(all.failed, all.n));
  for (int s = 0; s < r->pts.n_sites && st == PF_OK; s++) {
    st = site_counts(r, s, &c);
    if (st == PF_OK && f) {
      fprintf(f, "index: site %s: %zu rows (%zu ok, %zu poor, %zu failed); ", r->pts.site[s], c.n,
              c.ok, c.poor, c.failed);
      if (c.u.n == 0) fprintf(f, "no %s u_c\n", over);
      else
        fprintf(f, "u_c of the %zu %s: median %.4g m/s, IQR %.4g to %.4g m/s (%.4g m/s)\n", c.u.n,
                over, c.u.median_m_s, c.u.q1_m_s, c.u.q3_m_s, c.u.iqr_m_s);
    }
    if (st == PF_OK && out) st = pf_json_add(sites, NULL, counts_json(&c, r->pts.site[s]));
  }
  if (st == PF_OK && out) {
    pf_json_add_string(j, "u_c_over", r->a->include_poor ? "ok+poor" : "ok");
    st = pf_json_add(j, "sites", sites);
    sites = NULL;
    *out = j;
    j = NULL;
  }
  pf_json_free(sites);
  pf_json_free(j);
  return st;
}

/* The start of the table: the CSV header, or the JSON head up to "rows". */
static enum pf_status write_head(struct index_run *r) {
  if (!r->a->json) {
    for (int c = 0; c < N_COLS; c++) pf_csv_put_text(r->f, COL_KEY(c), c == 0);
    pf_csv_end_row(r->f);
    return PF_OK;
  }
  struct pf_json *lim = pf_json_object();
  if (lim == NULL) return PF_ERR_NOMEM;
  pf_json_add_number(lim, "max_rmse_mmHg", r->a->lim.max_rmse_mmhg);
  pf_json_add_number(lim, "max_dense_dev_mmHg", r->a->lim.max_dense_dev_mmhg);
  pf_json_add_number(lim, "max_ci_rel_width", r->a->lim.max_ci_rel_width);
  fprintf(r->f, "{\n\t\"tool\":\t\"pulsefit\",\n\t\"tool_version\":\t\"%s\",\n\t\"limits\":\t", PF_VERSION);
  enum pf_status st = pf_json_write(lim, r->f);
  pf_json_free(lim);
  fputs(",\n\t\"rows\":\t[\n", r->f);
  r->first = 1;
  return st;
}

/* The end of a JSON table: the cohort. */
static enum pf_status write_tail(struct index_run *r) {
  if (!r->a->json) return PF_OK;
  struct pf_json *c = NULL;
  enum pf_status st = cohort(r, NULL, &c);
  fputs("\t],\n\t\"cohort\":\t", r->f);
  if (st == PF_OK) st = pf_json_write(c, r->f);
  fputs("}\n", r->f);
  pf_json_free(c);
  return st;
}

/* Reads the summary into the open table. Returns an exit code. */
static int fill_table(struct index_run *r) {
  enum pf_status st = write_head(r);
  if (st == PF_OK) st = pf_batch_index_read(r->a->outdir, &r->a->lim, on_line, r, &r->rows, r->err);
  if (st == PF_OK) st = write_tail(r);
  return st == PF_OK ? -1 : cli_fail(st, r->err);
}

/* Where the table goes (a path, or "-"). */
static void table_path(const struct index_args *a, char *buf, size_t size) {
  if (a->output) snprintf(buf, size, "%s", a->output);
  else snprintf(buf, size, "%s/index.%s", a->outdir, a->json ? "json" : "csv");
}

/* Writes the table. Returns -1 on success, else an exit code. */
static int write_table(struct index_run *r, const char *path) {
  struct pf_error err = {0};
  struct pf_out o = {0};
  if (strcmp(path, "-") == 0) {
    r->f = stdout;
    int rc = fill_table(r);
    return fflush(stdout) == 0 ? rc : CLI_EXIT_RUNTIME;
  }
  if (pf_out_open(&o, path, &err) != PF_OK) {
    cli_fail(PF_ERR_IO, &err);
    return CLI_EXIT_RUNTIME;
  }
  r->f = o.f;
  int rc = fill_table(r);
  if (rc >= 0) {
    pf_out_abort(&o);
    return rc;
  }
  if (pf_out_commit(&o, &err) != PF_OK) {
    cli_fail(PF_ERR_IO, &err);
    return CLI_EXIT_RUNTIME;
  }
  return -1;
}

/* Checks the command line. Returns -1 to go on, or an exit code. */
static int check_args(struct index_args *a, int n_pos) {
  if (n_pos != 1) return cli_usage_error(&cmd_index, "expected one OUTDIR, got %d arguments", n_pos);
  size_t n = a->output ? strlen(a->output) : 0;
  if (!a->format_given && n >= 5 && strcmp(a->output + n - 5, ".json") == 0) a->json = 1;
  if (a->plot && pf_plot_format_from_path(a->plot) == PF_PLOT_NONE)
    return cli_usage_error(&cmd_index, "--plot needs a .png or .svg file name, got '%s'", a->plot);
  return -1;
}

static int run_index(int argc, char **argv) {
  struct index_args a = {0};
  pf_uc_limits_init(&a.lim);
  int first, rc = cli_parse(&cmd_index, argc, argv, &a, &first);
  if (rc >= 0) return rc;
  if ((rc = check_args(&a, argc - first)) >= 0) return rc;
  a.outdir = argv[first];
  struct index_run r = {.a = &a};
  snprintf(r.summary, sizeof r.summary, "%s/summary.csv", a.outdir);
  char path[4200];
  table_path(&a, path, sizeof path);
  rc = write_table(&r, path);
  struct pf_error err = {0};
  if (rc < 0 && a.plot && index_plot_write(a.plot, &r.pts, a.include_poor, &err) != PF_OK) {
    cli_fail(PF_ERR_IO, &err);
    rc = CLI_EXIT_RUNTIME;
  }
  FILE *say = strcmp(path, "-") == 0 ? stderr : stdout;
  if (rc < 0 && !a.quiet && cohort(&r, say, NULL) == PF_OK) {
    if (strcmp(path, "-") != 0) fprintf(say, "index: wrote %s%s%s\n", path, a.plot ? " and " : "", a.plot ? a.plot : "");
  }
  free(r.pts.pt);
  return rc < 0 ? CLI_EXIT_OK : rc;
}
