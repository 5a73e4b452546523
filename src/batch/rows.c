/* batch_out.c: the rows of `pulsefit batch` (one per input, written to
 * OUTDIR/ID/row.csv), reading them back for --resume, `index` and `merge`,
 * and assembling summary.csv / summary.json in input order. See batch.h. */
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
  static const char *const text[] = {"id", "patient_id", "files", "status", "message",
                                     "summary_match", "stem", "outputs"};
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
  if (st == PF_OK) st = pf_batch_row_put(row, key, uc == NULL ? "" : prof ? "profile" : "wald");
  struct pf_indices ix;
  int have = beat != NULL && pf_indices_compute(beat, &ix, NULL) == PF_OK;
  const enum pf_index_id ids[] = {PF_IDX_SBP, PF_IDX_DBP, PF_IDX_PP, PF_IDX_MAP,
                                  PF_IDX_HR, PF_IDX_AIX, PF_IDX_AIX75};
  for (size_t k = 0; k < sizeof ids / sizeof *ids && st == PF_OK; k++) {
    const struct pf_index_info *info = pf_index_info(ids[k]);
    snprintf(key, sizeof key, "%s.%s", name, info->key);
    st = pf_batch_row_num(row, key, have ? pf_index_value(&ix, ids[k]) * info->scale : NAN);
  }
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
  if (st == PF_OK) st = pf_batch_row_set_match(row, o->match, &changed);
  if (st == PF_OK) st = pf_batch_row_num(row, "rmse_mmHg", q[0]);
  if (st == PF_OK) st = pf_batch_row_num(row, "dense_max_dev_mmHg", q[1]);
  if (st == PF_OK) st = pf_batch_row_num(row, "r2", q[2]);
  if (st == PF_OK && o->res) st = put_params(row, o->res);
  for (int d = 0; o->res && d < o->res->n_sites && st == PF_OK; d++)
    st = put_site(row, o->res, d, job_beat(o->job, o->res->site[d].site));
  if (st == PF_OK) st = pf_batch_row_num(row, "evaluations", o->res ? (double)o->res->evaluations : NAN);
  if (st == PF_OK) st = pf_batch_row_num(row, "time_s", o->time_s);
  if (st == PF_OK) st = pf_batch_row_put(row, "stem", o->job ? o->job->stem : "");
  if (st == PF_OK && !o->retry) st = pf_batch_row_put(row, "outputs", outputs);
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
  char sbp[64], dbp[64];
  pressure_text(sbp, sizeof sbp, m ? m->sbp_mmhg : NAN);
  pressure_text(dbp, sizeof dbp, m ? m->dbp_mmhg : NAN);
  const char *key[4] = {"patient_id", "brachial_sbp_mmHg", "brachial_dbp_mmHg", "summary_match"};
  const char *val[4] = {m ? m->patient_id : "", sbp, dbp, m ? m->note : ""};
  enum pf_status st = PF_OK;
  for (int k = 0; k < 4 && st == PF_OK; k++) {
    const char *old = pf_batch_row_get(row, key[k]);
    if (old && strcmp(old, val[k]) == 0) continue;
    *changed = 1;
    st = pf_batch_row_set(row, key[k], val[k]);
  }
  return st;
}

/* Writes one line of cells: the keys (header) or the values. */
static void put_line(FILE *f, char *const *cells, size_t n) {
  for (size_t i = 0; i < n; i++) pf_csv_put_text(f, cells[i], i == 0);
  pf_csv_end_row(f);
}

enum pf_status pf_batch_row_write(const struct batch_row *row, const char *path,
                               struct pf_error *err) {
  struct pf_out o;
  enum pf_status st = pf_out_open(&o, path, err);
  if (st != PF_OK) return st;
  put_line(o.f, row->key, row->n);
  put_line(o.f, row->val, row->n);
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

/* Adds the keys of row that header lacks, in order. */
static enum pf_status union_keys(struct batch_row *header, const struct batch_row *row) {
  enum pf_status st = PF_OK;
  for (size_t i = 0; i < row->n && st == PF_OK; i++)
    if (pf_batch_row_get(header, row->key[i]) == NULL) st = pf_batch_row_put(header, row->key[i], "");
  return st;
}

/* Moves the bookkeeping columns (evaluations ... settings_sha256) to the
 * end of header, in that order, after every parameter and site column. */
static void tail_last(struct batch_row *h) {
  static const char *const tail[] = {"evaluations", "time_s", "stem", "outputs",
                                     "inputs_sha256", "params_sha256", "settings_sha256"};
  for (size_t t = 0; t < sizeof tail / sizeof *tail; t++)
    for (size_t i = 0; i < h->n; i++) {
      if (strcmp(h->key[i], tail[t]) != 0) continue;
      char *k = h->key[i], *v = h->val[i];
      memmove(h->key + i, h->key + i + 1, (h->n - i - 1) * sizeof *h->key);
      memmove(h->val + i, h->val + i + 1, (h->n - i - 1) * sizeof *h->val);
      h->key[h->n - 1] = k;
      h->val[h->n - 1] = v;
      break;
    }
}

/* The row as a JSON object: text columns as strings, the others as numbers
 * (an empty cell is null). */
static struct pf_json *row_json(const struct batch_row *row) {
  struct pf_json *j = pf_json_object();
  enum pf_status st = j ? PF_OK : PF_ERR_NOMEM;
  for (size_t i = 0; i < row->n && st == PF_OK; i++) {
    const char *k = row->key[i], *v = row->val[i];
    char *end = NULL;
    errno = 0;
    double d = v[0] ? strtod(v, &end) : NAN;
    if (pf_batch_text_column(k)) st = pf_json_add_string(j, k, v);
    else if (v[0] == '\0') st = pf_json_add_null(j, k);
    else if (*end == '\0' && errno == 0) st = pf_json_add_number(j, k, d);
    else st = pf_json_add_string(j, k, v);
  }
  if (st != PF_OK) {
    pf_json_free(j);
    return NULL;
  }
  return j;
}

/* The head of summary.json, up to the opening of "rows". */
static enum pf_status json_head(FILE *f, const struct batch_summary_info *info) {
  fprintf(f, "{\n\t\"tool\":\t\"pulsefit\",\n\t\"tool_version\":\t\"%s\",\n\t\"settings\":\t",
          info->tool_version);
  enum pf_status st = info->settings ? pf_json_write(info->settings, f) : PF_OK;
  if (info->settings == NULL) fputs("{}\n", f);
  fprintf(f, ",\n\t\"n_inputs\":\t%zu,\n\t\"n_failed\":\t%zu,\n\t\"interrupted\":\t%s,\n",
          info->n_inputs, info->n_failed, info->interrupted ? "true" : "false");
  if (info->shard) fprintf(f, "\t\"shard\":\t\"%s\",\n", info->shard); /* digits and '/' */
  fputs("\t\"rows\":\t[\n", f);
  return st;
}

/* Writes one row to both files, in the column order of header. */
static enum pf_status write_row(FILE *csv, FILE *json, const struct batch_row *header,
                                const struct batch_row *row, int first) {
  for (size_t c = 0; c < header->n; c++) {
    const char *v = pf_batch_row_get(row, header->key[c]);
    pf_csv_put_text(csv, v ? v : "", c == 0);
  }
  pf_csv_end_row(csv);
  struct pf_json *j = row_json(row);
  if (j == NULL) return PF_ERR_NOMEM;
  if (!first) fputs(",\n", json);
  enum pf_status st = pf_json_write(j, json);
  pf_json_free(j);
  return st;
}

/* Pass 2: both files, rows in order. */
static enum pf_status write_tables(struct pf_out *csv, struct pf_out *json,
                                   const struct batch_row *header, char *const *row_path,
                                   size_t n, const struct batch_summary_info *info,
                                   struct pf_error *err) {
  put_line(csv->f, header->key, header->n);
  enum pf_status st = json_head(json->f, info);
  int first = 1;
  for (size_t i = 0; i < n && st == PF_OK; i++) {
    if (row_path[i] == NULL) continue;
    struct batch_row row = {0};
    st = pf_batch_row_read(row_path[i], &row, err);
    if (st == PF_OK) st = write_row(csv->f, json->f, header, &row, first);
    first = 0;
    pf_batch_row_clear(&row);
  }
  fputs("\t]\n}\n", json->f);
  return st;
}

enum pf_status pf_batch_summary_write(const char *outdir, char *const *row_path, size_t n,
                                   const struct batch_summary_info *info,
                                   struct pf_error *err) {
  struct batch_row header = {0};
  enum pf_status st = PF_OK;
  for (size_t i = 0; i < n && st == PF_OK; i++) {
    if (row_path[i] == NULL) continue;
    struct batch_row row = {0};
    st = pf_batch_row_read(row_path[i], &row, err);
    if (st == PF_OK) st = union_keys(&header, &row);
    pf_batch_row_clear(&row);
  }
  if (st == PF_OK && header.n == 0) st = pf_batch_row_put(&header, "id", "");
  if (st == PF_OK) tail_last(&header);
  char path[4096];
  struct pf_out csv = {0}, json = {0};
  snprintf(path, sizeof path, "%s/summary.csv", outdir);
  if (st == PF_OK) st = pf_out_open(&csv, path, err);
  snprintf(path, sizeof path, "%s/summary.json", outdir);
  if (st == PF_OK && (st = pf_out_open(&json, path, err)) != PF_OK) pf_out_abort(&csv);
  if (st == PF_OK) {
    st = write_tables(&csv, &json, &header, row_path, n, info, err);
    if (st != PF_OK) {
      pf_out_abort(&csv);
      pf_out_abort(&json);
    } else if ((st = pf_out_commit(&csv, err)) != PF_OK) {
      pf_out_abort(&json);
    } else {
      st = pf_out_commit(&json, err);
    }
  }
  pf_batch_row_clear(&header);
  return st;
}

enum pf_status pf_batch_make_dirs(const char *dir, struct pf_error *err) {
  char p[4096];
  if (snprintf(p, sizeof p, "%s", dir) >= (int)sizeof p)
    return pf_error_set(err, PF_ERR_IO, dir, 0, "path too long");
  for (char *c = p + 1; *c; c++) {
    if (*c != '/') continue;
    *c = '\0';
    enum pf_status st = pf_fit_job_ensure_dir(p, err);
    *c = '/';
    if (st != PF_OK) return st;
  }
  return pf_fit_job_ensure_dir(p, err);
}
