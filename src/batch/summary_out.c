/* summary_out.c: OUTDIR/summary.csv and summary.json of a batch (or a
 * merge) from the row files, in input order: one pass for the union of
 * the columns, one to write, one row in memory at a time (rows.h). */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "batch/rows.h"
#include "io/output.h"
#include "report/fit_job.h"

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
  pf_batch_put_line(csv->f, header->key, header->n);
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
    errno = 0;
    st = write_tables(&csv, &json, &header, row_path, n, info, err);
    if (st != PF_OK) {
      int e = errno;
      if (err != NULL && err->msg[0] == '\0')
        pf_error_set(err, st, ferror(csv.f) ? csv.path : json.path, 0, "cannot write output: %s",
                     e ? strerror(e) : pf_status_string(st));
      pf_out_abort(&csv);
      pf_out_abort(&json);
    } else if ((st = pf_out_finish(&csv, err)) != PF_OK) {
      pf_out_abort(&json);
    } else if ((st = pf_out_finish(&json, err)) != PF_OK) {
      pf_out_abort(&csv);
    } else if ((st = pf_out_publish(&csv, err)) == PF_OK) {
      /* both are complete before either is published: a full disk leaves
       * the old pair (or none), never a new summary.csv with an old .json */
      st = pf_out_publish(&json, err);
    } else {
      pf_out_abort(&json);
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
