/* batch_out.c: the rows of `pulsefit batch` (one per input, written to
 * OUTDIR/ID/row.csv), reading them back for --resume, `index` and `merge`
 * (summary_out.c assembles summary.csv / summary.json from them). See
 * rows.h. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "rows.h"
#include "summary_match.h"
#include "io/csvio.h"
#include "report/fit_job.h"
#include "pulsefit/indices.h"
#include "pulsefit/units.h"
#include "io/output.h"

void pf_batch_row_clear(struct batch_row *r) {
  for (size_t i = 0; i < r->n; i++) {
    free(r->key[i]);
    free(r->val[i]);
  }
  free(r->key);
  free(r->val);
  *r = (struct batch_row){0};
}

enum pf_status pf_batch_row_put(struct batch_row *r, const char *key, const char *text) {
  if (r->n == r->cap) {
    size_t cap = r->cap ? 2 * r->cap : 64;
    char **k = realloc(r->key, cap * sizeof *k);
    if (k == NULL) return PF_ERR_NOMEM;
    r->key = k;
    char **v = realloc(r->val, cap * sizeof *v);
    if (v == NULL) return PF_ERR_NOMEM;
    r->val = v;
    r->cap = cap;
  }
  r->key[r->n] = strdup(key);
  r->val[r->n] = strdup(text ? text : "");
  if (r->key[r->n] == NULL || r->val[r->n] == NULL) {
    free(r->key[r->n]);
    free(r->val[r->n]);
    return PF_ERR_NOMEM;
  }
  r->n++;
  return PF_OK;
}

enum pf_status pf_batch_row_num(struct batch_row *r, const char *key, double v) {
  char buf[64] = "";
  if (isfinite(v)) snprintf(buf, sizeof buf, "%.10g", v);
  return pf_batch_row_put(r, key, buf);
}

enum pf_status pf_batch_row_set(struct batch_row *r, const char *key, const char *text) {
  for (size_t i = 0; i < r->n; i++) {
    if (strcmp(r->key[i], key) != 0) continue;
    char *v = strdup(text ? text : "");
    if (v == NULL) return PF_ERR_NOMEM;
    free(r->val[i]);
    r->val[i] = v;
    return PF_OK;
  }
  return pf_batch_row_put(r, key, text);
}

const char *pf_batch_row_get(const struct batch_row *r, const char *key) {
  for (size_t i = 0; i < r->n; i++)
    if (strcmp(r->key[i], key) == 0) return r->val[i];
  return NULL;
}

int pf_batch_text_column(const char *key) {
  static const char *const text[] = {"id", "patient_id", "files", "velocity_files", "status",
                                     "message", "flags", "summary_match", "summary_date_time", "stem",
                                     "outputs"};
  for (size_t i = 0; i < sizeof text / sizeof *text; i++)
    if (strcmp(key, text[i]) == 0) return 1;
  size_t n = strlen(key);
  return (n >= 7 && strcmp(key + n - 7, "_sha256") == 0) ||
         (n >= 7 && strcmp(key + n - 7, "_method") == 0);
}

/* Pooled quality of all sites: RMSE over all samples, worst dense-grid
 * deviation, lowest R². */
static void pooled_quality(const struct pf_fit_result *res, double q[3]) {
  double ss = 0, n = 0;
  q[1] = 0;
  q[2] = INFINITY;
  for (int d = 0; d < res->n_sites; d++) {
    const struct pf_fit_site *s = &res->site[d];
    ss += s->rmse_mmhg * s->rmse_mmhg * (double)s->n;
    n += (double)s->n;
    q[1] = fmax(q[1], s->dense_max_dev_mmhg);
    q[2] = fmin(q[2], s->r2);
  }
  q[0] = n > 0 ? sqrt(ss / n) : NAN;
  if (res->n_sites == 0) q[1] = q[2] = NAN;
}

/* The free parameters with their standard errors. */
static enum pf_status put_params(struct batch_row *row, const struct pf_fit_result *res) {
  enum pf_status st = PF_OK;
  char key[128];
  for (int i = 0; i < res->n_free && st == PF_OK; i++) {
    const struct pf_fit_param *p = &res->param[i];
    const char *unit = p->info ? p->info->si_unit : "";
    pf_unit_column_name(key, sizeof key, p->qname, unit);
    st = pf_batch_row_num(row, key, p->value);
    char se[PF_NAME_MAX + 32];
    snprintf(se, sizeof se, "%s_stderr", p->qname);
    pf_unit_column_name(key, sizeof key, se, unit);
    if (st == PF_OK) st = pf_batch_row_num(row, key, p->stderr_);
  }
  return st;
}

/* A 95% set as text: "lo..hi" pieces joined by " | " (no comma, so a cut
 * of the CSV keeps its columns); "" when empty. */
static void set_text(char *buf, size_t size, const double (*set)[2], int n) {
  size_t len = 0;
  buf[0] = '\0';
  for (int k = 0; k < n && len < size; k++)
    len += (size_t)snprintf(buf + len, size - len, "%s%.6g..%.6g", k ? " | " : "", set[k][0],
                            set[k][1]);
}

/* The named profiles (--profile NAME): NAME.ci95_set and
 * NAME.identifiability, in the order asked (docs/cli.md, `pulsefit
 * batch`). */
static enum pf_status put_named_profiles(struct batch_row *row, const struct pf_fit_result *res) {
  enum pf_status st = PF_OK;
  for (int i = 0; i < res->n_profiled && st == PF_OK; i++) {
    const struct pf_fit_param_profile *g = &res->profiled[i];
    char key[sizeof g->qname + 32], set[PF_FIT_UC_MAX_SETS * 64];
    set_text(set, sizeof set, (const double(*)[2])g->set, g->n_sets);
    snprintf(key, sizeof key, "%s.ci95_set", g->qname);
    st = pf_batch_row_put(row, key, set);
    snprintf(key, sizeof key, "%s.identifiability", g->qname);
    if (st == PF_OK) st = pf_batch_row_put(row, key, pf_uc_ident_name(g->ident));
  }
  return st;
}

/* Per site: quality, the u_c interval (profile likelihood where it was
 * computed, else the Student-t interval of the fit) and the indices of the
 * fitted beat. */
static enum pf_status put_site(struct batch_row *row, const struct pf_fit_result *res, int d,
                               const struct pf_beat *beat) {
  const struct pf_fit_site *s = &res->site[d];
  const char *name = res->fitted.site[s->site].name;
  char key[128], qn[PF_NAME_MAX + 16];
  snprintf(qn, sizeof qn, "%s.u_c", name);
  const struct pf_fit_param *uc = NULL;
  for (int i = 0; i < res->n_free; i++)
    if (strcmp(res->param[i].qname, qn) == 0) uc = &res->param[i];
  int prof = !isnan(s->u_c_profile_lo) && !isnan(s->u_c_profile_hi);
  double lo = prof ? s->u_c_profile_lo : uc ? uc->ci95_lo : NAN;
  double hi = prof ? s->u_c_profile_hi : uc ? uc->ci95_hi : NAN;
  const double q[3] = {s->rmse_mmhg, s->dense_max_dev_mmhg, s->r2};
  const char *qk[3] = {"rmse_mmHg", "dense_max_dev_mmHg", "r2"};
  enum pf_status st = PF_OK;
  for (int k = 0; k < 3 && st == PF_OK; k++) {
    snprintf(key, sizeof key, "%s.%s", name, qk[k]);
    st = pf_batch_row_num(row, key, q[k]);
  }
  snprintf(key, sizeof key, "%s.u_c_ci95_lo_m_s", name);
  if (st == PF_OK) st = pf_batch_row_num(row, key, lo);
  snprintf(key, sizeof key, "%s.u_c_ci95_hi_m_s", name);
  if (st == PF_OK) st = pf_batch_row_num(row, key, hi);
  snprintf(key, sizeof key, "%s.u_c_ci95_method", name);
  if (st == PF_OK)
    st = pf_batch_row_put(row, key, uc == NULL ? "" : !prof ? "wald"
                       : s->u_c_profile_mode == PF_FIT_PROFILE_GLOBAL ? "profile_global"
                                                                       : "profile_local");
  /* u_c's 95% set and its verdict */
  char set[PF_FIT_UC_MAX_SETS * 64];
  set_text(set, sizeof set, (const double(*)[2])s->u_c_set, s->u_c_n_sets);
  snprintf(key, sizeof key, "%s.u_c_ci95_set_m_s", name);
  if (st == PF_OK) st = pf_batch_row_put(row, key, set);
  snprintf(key, sizeof key, "%s.u_c_identifiability", name);
  if (st == PF_OK) st = pf_batch_row_put(row, key, uc == NULL ? "" : pf_uc_ident_name(s->u_c_ident));
  struct pf_indices ix;
  int have = beat != NULL && pf_indices_compute(beat, &ix, NULL) == PF_OK;
  const enum pf_index_id ids[] = {PF_IDX_SBP, PF_IDX_DBP, PF_IDX_PP, PF_IDX_MAP,
                                  PF_IDX_HR, PF_IDX_AIX, PF_IDX_AIX75};
  for (size_t k = 0; k < sizeof ids / sizeof *ids && st == PF_OK; k++) {
    const struct pf_index_info *info = pf_index_info(ids[k]);
    snprintf(key, sizeof key, "%s.%s", name, info->key);
    st = pf_batch_row_num(row, key, have ? pf_index_value(&ix, ids[k]) * info->scale : NAN);
  }
  /* the velocity recordings fitted with the site's pressure (0: pressure
   * alone) and the RMSE of their residuals */
  snprintf(key, sizeof key, "%s.velocity_recordings", name);
  if (st == PF_OK) st = pf_batch_row_num(row, key, s->n_velocity);
  snprintf(key, sizeof key, "%s.velocity_rmse_m_s", name);
  if (st == PF_OK) st = pf_batch_row_num(row, key, s->n_velocity > 0 ? s->velocity_rmse_m_s : NAN);
  return st;
}

/* The beat of site index `site` in the job, or NULL. */
static const struct pf_beat *job_beat(const struct pf_fit_job *job, int site) {
  for (int i = 0; job && i < job->n_inputs; i++)
    if (job->input[i].site == site) return job->input[i].beat;
  return NULL;
}

/* The output files of the job ("STEM.json;STEM.ini;..."), "" when none. */
static void outputs_text(const struct batch_outcome *o, char *buf, size_t size) {
  buf[0] = '\0';
  if (o->res == NULL || o->job == NULL) return;
  const char *plot = o->job->plot_fmt == PF_PLOT_SVG ? "svg" : "png";
  if (o->res->status == PF_FIT_FAILED)
    snprintf(buf, size, "%s.json;%s.ini;%s.residuals.csv", o->job->stem, o->job->stem,
             o->job->stem);
  else
    snprintf(buf, size, "%s.json;%s.ini;%s.residuals.csv;%s.%s", o->job->stem, o->job->stem,
             o->job->stem, o->job->stem, plot);
}

enum pf_status pf_batch_row_from_outcome(struct batch_row *row, const struct batch_outcome *o) {
  char outputs[2600];
  outputs_text(o, outputs, sizeof outputs);
  double q[3] = {NAN, NAN, NAN};
  if (o->res) pooled_quality(o->res, q);
  int changed = 0;
  enum pf_status st = pf_batch_row_put(row, "id", o->id);
  if (st == PF_OK) st = pf_batch_row_put(row, "patient_id", "");
  if (st == PF_OK) st = pf_batch_row_put(row, "files", o->files);
  if (st == PF_OK) st = pf_batch_row_put(row, "status", o->status);
  if (st == PF_OK) st = pf_batch_row_put(row, "message", o->message);
  if (st == PF_OK) { /* why a converged fit is not plain ok, ';'-separated (docs/cli.md) */
    char flags[1024] = "";
    for (int b = 0; o->res && b < PF_FIT_N_FLAGS; b++) {
      if (!(o->res->flags & (1u << b))) continue;
      if ((1u << b) == PF_FIT_FLAG_PAST_BOUND) { /* past_bound:NAME:lower|upper per parameter */
        for (int i = 0; i < o->res->n_free; i++) {
          const struct pf_fit_param *e = &o->res->param[i];
          size_t len = strlen(flags);
          if (e->wanted_past_bound)
            snprintf(flags + len, sizeof flags - len, "%s%s:%s:%s", len ? ";" : "",
                     pf_fit_flag_name(1u << b), e->qname, e->wanted_past_bound < 0 ? "lower" : "upper");
        }
        continue;
      }
      size_t len = strlen(flags);
      snprintf(flags + len, sizeof flags - len, "%s%s", len ? ";" : "", pf_fit_flag_name(1u << b));
    }
    st = pf_batch_row_put(row, "flags", flags);
  }
  if (st == PF_OK) st = pf_batch_row_set_match(row, o->match, &changed);
  if (st == PF_OK) st = pf_batch_row_num(row, "rmse_mmHg", q[0]);
  if (st == PF_OK) st = pf_batch_row_num(row, "dense_max_dev_mmHg", q[1]);
  if (st == PF_OK) st = pf_batch_row_num(row, "r2", q[2]);
  /* lmfit's statistics of the fit (docs/fitting.md, "Statistics") */
  int stats = o->res && o->res->status != PF_FIT_FAILED;
  if (st == PF_OK) st = pf_batch_row_num(row, "chi2", stats ? o->res->chi2 : NAN);
  if (st == PF_OK) st = pf_batch_row_num(row, "redchi2", stats ? o->res->redchi2 : NAN);
  if (st == PF_OK) st = pf_batch_row_num(row, "aic", stats ? o->res->aic : NAN);
  if (st == PF_OK) st = pf_batch_row_num(row, "bic", stats ? o->res->bic : NAN);
  if (st == PF_OK && o->res && o->res->n_term_models > 0) { /* --terms auto: the kept counts */
    char terms[200] = "";
    const struct pf_fit_term_model *t = &o->res->term_model[o->res->term_model_kept];
    for (int d = 0; d < o->res->n_sites; d++) {
      size_t len = strlen(terms);
      snprintf(terms + len, sizeof terms - len, "%s%s=%d", d ? ";" : "",
               o->res->fitted.site[o->res->site[d].site].name, t->terms[d]);
    }
    st = pf_batch_row_put(row, "terms_kept", terms);
  }
  if (st == PF_OK && o->res) st = put_params(row, o->res);
  for (int d = 0; o->res && d < o->res->n_sites && st == PF_OK; d++)
    st = put_site(row, o->res, d, job_beat(o->job, o->res->site[d].site));
  if (st == PF_OK && o->res) st = put_named_profiles(row, o->res);
  if (st == PF_OK) st = pf_batch_row_num(row, "evaluations", o->res ? (double)o->res->evaluations : NAN);
  if (st == PF_OK) st = pf_batch_row_num(row, "time_s", o->time_s);
  if (st == PF_OK) st = pf_batch_row_put(row, "stem", o->job ? o->job->stem : "");
  if (st == PF_OK && !o->retry) st = pf_batch_row_put(row, "outputs", outputs);
  /* after the columns of pressure-only batches, so that their positions
   * (cut -f ...) stay as they were */
  if (st == PF_OK) st = pf_batch_row_put(row, "velocity_files", o->velocity_files);
  if (st == PF_OK) st = pf_batch_row_put(row, "inputs_sha256", o->inputs_sha256);
  if (st == PF_OK) st = pf_batch_row_put(row, "params_sha256", o->params_sha256);
  if (st == PF_OK) st = pf_batch_row_put(row, "settings_sha256", o->settings_sha256);
  return st;
}

/* Text of a pressure cell (%.10g, "" when NaN). */
static void pressure_text(char *buf, size_t size, double v) {
  buf[0] = '\0';
  if (isfinite(v)) snprintf(buf, size, "%.10g", v);
}

enum pf_status pf_batch_row_set_match(struct batch_row *row, const struct batch_match *m,
                                   int *changed) {
  char sbp[64], dbp[64], aix[64], hr[64];
  pressure_text(sbp, sizeof sbp, m ? m->sbp_mmhg : NAN);
  pressure_text(dbp, sizeof dbp, m ? m->dbp_mmhg : NAN);
  pressure_text(aix, sizeof aix, m ? m->aix_pct : NAN);
  pressure_text(hr, sizeof hr, m ? m->hr_per_min : NAN);
  enum { N_MATCH_CELLS = 7 };
  const char *key[N_MATCH_CELLS] = {"patient_id",         "brachial_sbp_mmHg",
                                    "brachial_dbp_mmHg",  "summary_date_time",
                                    "summary_aix_pct",    "summary_hr_per_min",
                                    "summary_match"};
  const char *val[N_MATCH_CELLS] = {m ? m->patient_id : "", sbp, dbp,
                                    m ? m->date_time : "",  aix, hr,
                                    m ? m->note : ""};
  enum pf_status st = PF_OK;
  for (int k = 0; k < N_MATCH_CELLS && st == PF_OK; k++) {
    const char *old = pf_batch_row_get(row, key[k]);
    if (old && strcmp(old, val[k]) == 0) continue;
    *changed = 1;
    st = pf_batch_row_set(row, key[k], val[k]);
  }
  return st;
}

void pf_batch_put_line(FILE *f, char *const *cells, size_t n) {
  for (size_t i = 0; i < n; i++) pf_csv_put_text(f, cells[i], i == 0);
  pf_csv_end_row(f);
}

enum pf_status pf_batch_row_write(const struct batch_row *row, const char *path,
                               struct pf_error *err) {
  struct pf_out o;
  enum pf_status st = pf_out_open(&o, path, err);
  if (st != PF_OK) return st;
  pf_batch_put_line(o.f, row->key, row->n);
  pf_batch_put_line(o.f, row->val, row->n);
  return pf_out_commit(&o, err);
}

/* State of a table read: the header, then a row per line. */
struct table_read {
  struct batch_row header;   /* keys only (val unused) */
  enum pf_status (*fn)(void *user, const struct batch_row *row); /* per row */
  void *user;                /* its data */
  const char *path;          /* for messages */
  long rows;                 /* data rows seen */
};

static enum pf_status table_row(void *user, long line, size_t n_fields,
                                const char *const *fields, struct pf_error *err) {
  struct table_read *t = user;
  enum pf_status st = PF_OK;
  if (t->header.n == 0) {
    for (size_t i = 0; i < n_fields && st == PF_OK; i++) st = pf_batch_row_put(&t->header, fields[i], "");
    return st;
  }
  if (n_fields != t->header.n)
    return pf_error_set(err, PF_ERR_PARSE, t->path, line, "%zu fields, the header has %zu",
                        n_fields, t->header.n);
  struct batch_row row = {0};
  for (size_t i = 0; i < n_fields && st == PF_OK; i++)
    st = pf_batch_row_put(&row, t->header.key[i], fields[i]);
  t->rows++;
  if (st == PF_OK) st = t->fn(t->user, &row);
  pf_batch_row_clear(&row);
  return st;
}

enum pf_status pf_batch_table_read(const char *path,
                                enum pf_status (*fn)(void *user, const struct batch_row *row),
                                void *user, struct pf_error *err) {
  struct table_read t = {{0}, fn, user, path, 0};
  enum pf_status st = pf_csv_read(path, ',', 0, table_row, &t, err);
  if (st == PF_OK && t.header.n == 0)
    st = pf_error_set(err, PF_ERR_PARSE, path, 1, "no header");
  pf_batch_row_clear(&t.header);
  return st;
}

/* Keeps the one row of a row file. */
static enum pf_status keep_row(void *user, const struct batch_row *row) {
  struct batch_row *out = user;
  if (out->n != 0) return PF_ERR_PARSE;
  enum pf_status st = PF_OK;
  for (size_t i = 0; i < row->n && st == PF_OK; i++) st = pf_batch_row_put(out, row->key[i], row->val[i]);
  return st;
}

enum pf_status pf_batch_row_read(const char *path, struct batch_row *row, struct pf_error *err) {
  FILE *f = fopen(path, "r");
  if (f == NULL) return pf_error_set(err, PF_ERR_IO, path, 0, "cannot open: %s", strerror(errno));
  fclose(f);
  enum pf_status st = pf_batch_table_read(path, keep_row, row, err);
  if (st == PF_OK && row->n == 0) st = PF_ERR_PARSE;
  if (st == PF_ERR_PARSE && err && err->msg[0] == '\0')
    pf_error_set(err, st, path, 0, "not a row file (a header and one row)");
  if (st != PF_OK) pf_batch_row_clear(row);
  return st;
}
