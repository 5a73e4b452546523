/* index.c: pf_batch_index_read (include/pulsefit/batch.h): the rows of a
 * batch summary as lines of the clinical u_c table, one per site (the
 * SITE.* cells of a row, else the sites of its fit report), each flagged
 * ok/poor/failed by pf_uc_flag_site. docs/clinical-index.md. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "batch/rows.h"
#include "io/jsonread.h"
#include "pulsefit/batch.h"

#define INDEX_MAX_SITES 16 /* sites of one row */

/* A column of the table: text or number; src is the summary column after
 * "SITE." it is copied from (NULL: computed here). */
struct col {
  const char *key;  /* column name / JSON key */
  int text;         /* 1: text, 0: number */
  const char *src;  /* source column suffix, or NULL */
};

static const struct col COLS[PF_IX_N_COLS] = {
    {"id", 1, NULL}, {"patient_id", 1, NULL}, {"site", 1, NULL}, {"u_c_m_s", 0, "u_c_m_s"},
    {"u_c_stderr_m_s", 0, "u_c_stderr_m_s"}, {"u_c_ci95_lo_m_s", 0, "u_c_ci95_lo_m_s"},
    {"u_c_ci95_hi_m_s", 0, "u_c_ci95_hi_m_s"}, {"u_c_ci95_method", 1, "u_c_ci95_method"},
    {"quality", 1, NULL}, {"quality_reason", 1, NULL}, {"sbp_mmHg", 0, "sbp_mmHg"},
    {"dbp_mmHg", 0, "dbp_mmHg"}, {"brachial_sbp_mmHg", 0, NULL}, {"brachial_dbp_mmHg", 0, NULL},
    {"summary_date_time", 1, NULL}, {"summary_aix_pct", 0, NULL}, {"summary_hr_per_min", 0, NULL},
    {"pp_mmHg", 0, "pp_mmHg"}, {"map_mmHg", 0, "map_mmHg"},
    {"hr_per_min", 0, "hr_per_min"}, {"aix_pct", 0, "aix_pct"}, {"aix75_pct", 0, "aix75_pct"},
    {"rmse_mmHg", 0, "rmse_mmHg"}, {"dense_max_dev_mmHg", 0, "dense_max_dev_mmHg"},
    {"r2", 0, "r2"}, {"u_c_ci95_rel_width", 0, NULL}, {"fit_status", 1, NULL},
    {"u_c_ci95_set_m_s", 1, "u_c_ci95_set_m_s"}, {"u_c_identifiability", 1, "u_c_identifiability"},
    {"velocity_recordings", 0, "velocity_recordings"},
    {"velocity_rmse_m_s", 0, "velocity_rmse_m_s"}};

const char *pf_batch_index_col_name(enum pf_batch_index_col c) { return COLS[c].key; }
int pf_batch_index_col_text(enum pf_batch_index_col c) { return COLS[c].text; }

/* State of a read. */
struct index_read {
  const char *outdir;               /* the batch output */
  char summary[4200];               /* OUTDIR/summary.csv */
  const struct pf_uc_limits *lim;   /* quality limits */
  pf_batch_index_fn fn;             /* per line */
  void *user;                       /* its data */
  long rows;                        /* summary rows read */
  struct pf_error *err;             /* the failure, if any */
};

/* The number in column key of row (NaN when absent or empty). */
static enum pf_status cell_number(struct index_read *r, const struct batch_row *row,
                                  const char *key, double *out) {
  const char *v = pf_batch_row_get(row, key);
  *out = NAN;
  if (v == NULL || v[0] == '\0') return PF_OK;
  char *end = NULL;
  errno = 0;
  double d = strtod(v, &end);
  if (end == v || *end != '\0' || errno == ERANGE)
    return pf_error_set(r->err, PF_ERR_PARSE, r->summary, r->rows + 2,
                        "column %s: '%s' is not a number", key, v);
  *out = d;
  return PF_OK;
}

/* Fills line from the SITE.* cells of row and flags it; patient_id and the
 * brachial SBP/DBP, date, C_AGPH and HR of the summary export are per row (patient_id falls
 * back to the id for summaries without the column). */
static enum pf_status fill_line(struct index_read *r, const struct batch_row *row,
                                const char *site, struct pf_batch_index_line *l) {
  const char *status = pf_batch_row_get(row, "status"), *msg = pf_batch_row_get(row, "message");
  char key[1024];
  enum pf_status st = PF_OK;
  for (int c = 0; c < PF_IX_N_COLS; c++) {
    l->txt[c] = "";
    l->num[c] = NAN;
    if (COLS[c].src == NULL || site[0] == '\0' || st != PF_OK) continue;
    snprintf(key, sizeof key, "%s.%s", site, COLS[c].src);
    if (COLS[c].text) l->txt[c] = pf_batch_row_get(row, key) ? pf_batch_row_get(row, key) : "";
    else st = cell_number(r, row, key, &l->num[c]);
  }
  int converged = strcmp(status, "ok") == 0 || strcmp(status, "flagged") == 0;
  int fitted = converged || strcmp(status, "not_converged") == 0;
  struct pf_uc_site s = {fitted, converged, l->num[PF_IX_UC], l->num[PF_IX_LO],
                         l->num[PF_IX_HI], l->num[PF_IX_RMSE], l->num[PF_IX_DENSE],
                         pf_uc_ident_parse(l->txt[PF_IX_IDENT])};
  l->flag = pf_uc_flag_site(&s, r->lim, l->reason, sizeof l->reason);
  /* The fit's status flags (docs/fitting.md) that make its u_c untrustworthy
   * whatever the profile says: a model that strays between the samples, or
   * a joint fit of beats of different lengths. The others (unconfirmed,
   * degenerate, at_bound) are what the global profile itself examines for
   * u_c: it re-fits everything else across u_c's bounds and its verdict
   * says whether the set reaches a bound. docs/clinical-index.md. */
  const char *flags = pf_batch_row_get(row, "flags");
  const char *bad[2] = {"dense_grid", "periods_differ"};
  for (int k = 0; k < 2 && flags != NULL && l->flag != PF_UC_FAILED; k++)
    if (strstr(flags, bad[k]) != NULL) {
      size_t len = strlen(l->reason);
      snprintf(l->reason + len, sizeof l->reason - len, "%sfit flagged %s", len ? "; " : "", bad[k]);
      l->flag = PF_UC_POOR;
    }
  if (!fitted)
    snprintf(l->reason, sizeof l->reason, "%s%s%s", status, msg && msg[0] ? ": " : "", msg ? msg : "");
  const char *pid = pf_batch_row_get(row, "patient_id");
  if (st == PF_OK) st = cell_number(r, row, "brachial_sbp_mmHg", &l->num[PF_IX_BSBP]);
  if (st == PF_OK) st = cell_number(r, row, "brachial_dbp_mmHg", &l->num[PF_IX_BDBP]);
  if (st == PF_OK) st = cell_number(r, row, "summary_aix_pct", &l->num[PF_IX_SAIX]);
  if (st == PF_OK) st = cell_number(r, row, "summary_hr_per_min", &l->num[PF_IX_SHR]);
  const char *sdate = pf_batch_row_get(row, "summary_date_time");
  l->txt[PF_IX_SDATE] = sdate ? sdate : "";
  l->txt[PF_IX_ID] = pf_batch_row_get(row, "id");
  l->txt[PF_IX_PATIENT] = pid && pid[0] ? pid : l->txt[PF_IX_ID];
  l->txt[PF_IX_SITE] = site;
  l->txt[PF_IX_QUALITY] = pf_uc_flag_name(l->flag);
  l->txt[PF_IX_REASON] = l->reason;
  l->txt[PF_IX_STATUS] = status;
  l->num[PF_IX_RELW] = pf_uc_ci_rel_width(&s);
  return st;
}

/* The sites of the fit report OUTDIR/ID/STEM.json (inputs[].site), for a
 * row whose summary cells name none. Returns how many (0 when none). */
static int report_sites(const struct index_read *r, const struct batch_row *row,
                        char site[][PF_NAME_MAX], int max) {
  const char *id = pf_batch_row_get(row, "id"), *stem = pf_batch_row_get(row, "stem");
  if (stem == NULL || stem[0] == '\0' || strchr(id, '/') || strchr(stem, '/')) return 0;
  char path[8600];
  snprintf(path, sizeof path, "%s/%s/%s.json", r->outdir, id, stem);
  struct pf_json *doc = NULL;
  if (pf_json_read_file(path, &doc, NULL) != PF_OK) return 0;
  const struct pf_json *in = pf_json_get(doc, "inputs");
  int n = 0;
  for (size_t i = 0; i < pf_json_count(in) && n < max; i++) {
    const char *s = pf_json_text(pf_json_get(pf_json_at(in, i), "site"));
    if (s && s[0]) snprintf(site[n++], PF_NAME_MAX, "%s", s);
  }
  pf_json_free(doc);
  return n;
}

/* The sites of a summary row: those with an RMSE cell, in column order;
 * else those of its report; else one unknown site "". */
static int row_sites(const struct index_read *r, const struct batch_row *row,
                     char site[][PF_NAME_MAX], int max) {
  static const char tail[] = ".rmse_mmHg";
  int n = 0;
  for (size_t i = 0; i < row->n && n < max; i++) {
    size_t len = strlen(row->key[i]), m = sizeof tail - 1;
    if (len <= m || len - m >= PF_NAME_MAX || strcmp(row->key[i] + len - m, tail) != 0 ||
        row->val[i][0] == '\0')
      continue;
    snprintf(site[n], PF_NAME_MAX, "%.*s", (int)(len - m), row->key[i]);
    n++;
  }
  if (n == 0) n = report_sites(r, row, site, max);
  if (n == 0) site[n++][0] = '\0';
  return n;
}

/* One summary row: a table line per site. */
static enum pf_status on_row(void *user, const struct batch_row *row) {
  struct index_read *r = user;
  if (pf_batch_row_get(row, "id") == NULL || pf_batch_row_get(row, "status") == NULL)
    return pf_error_set(r->err, PF_ERR_PARSE, r->summary, 1,
                        "not a pulsefit batch summary (no id or status column)");
  char site[INDEX_MAX_SITES][PF_NAME_MAX];
  int n = row_sites(r, row, site, INDEX_MAX_SITES);
  struct pf_batch_index_line *l = malloc(sizeof *l);
  if (l == NULL) return pf_error_set(r->err, PF_ERR_NOMEM, r->summary, 0, "out of memory");
  enum pf_status st = PF_OK;
  for (int k = 0; k < n && st == PF_OK; k++) {
    st = fill_line(r, row, site[k], l);
    if (st == PF_OK) st = r->fn(r->user, l, r->err);
  }
  free(l);
  r->rows++;
  return st;
}

enum pf_status pf_batch_index_read(const char *outdir, const struct pf_uc_limits *lim,
                                   pf_batch_index_fn fn, void *user, long *n_rows,
                                   struct pf_error *err) {
  struct index_read r = {.outdir = outdir, .lim = lim, .fn = fn, .user = user, .err = err};
  snprintf(r.summary, sizeof r.summary, "%s/summary.csv", outdir);
  enum pf_status st = pf_batch_table_read(r.summary, on_row, &r, err);
  if (n_rows) *n_rows = r.rows;
  return st;
}
