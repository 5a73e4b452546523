/* merge.c: pf_batch_merge (include/pulsefit/batch.h): joins the outputs
 * of batch runs over disjoint inputs (the shards of `pulsefit batch
 * --shard K/N`): checks that they were made with the same parameter files,
 * settings and summary exports and that no id is in two of them, copies
 * (or moves) the per-id folders and writes summary.csv and summary.json as
 * one unsharded run would have. docs/scaling.md. */
#include <dirent.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "batch/rows.h"
#include "io/jsonread.h"
#include "io/output.h"
#include "pulsefit/batch.h"
#include "report/fit_job.h"

/* One input directory, from its summary.json. */
struct shard {
  const char *dir;                 /* the directory */
  struct pf_json *doc;             /* its summary.json */
  const struct pf_json *settings;  /* doc's settings */
  long k, n;                       /* shard K/N, 0/0 when not a shard */
  double n_inputs, n_failed;       /* counts */
  int interrupted;                 /* 1 when the run was interrupted */
};

/* Reads dir/summary.json into sh. */
static enum pf_status read_shard(const char *dir, struct shard *sh, struct pf_error *err) {
  char path[4200];
  snprintf(path, sizeof path, "%s/summary.json", dir);
  *sh = (struct shard){.dir = dir};
  enum pf_status st = pf_json_read_file(path, &sh->doc, err);
  if (st != PF_OK) return st;
  sh->settings = pf_json_get(sh->doc, "settings");
  sh->n_inputs = pf_json_number(pf_json_get(sh->doc, "n_inputs"));
  sh->n_failed = pf_json_number(pf_json_get(sh->doc, "n_failed"));
  sh->interrupted = pf_json_truth(pf_json_get(sh->doc, "interrupted")) == 1;
  if (sh->settings == NULL || isnan(sh->n_inputs) || isnan(sh->n_failed))
    return pf_error_set(err, PF_ERR_PARSE, path, 0, "not the summary of a pulsefit batch");
  const char *s = pf_json_text(pf_json_get(sh->doc, "shard"));
  if (s == NULL) return PF_OK;
  char *end = NULL;
  sh->k = strtol(s, &end, 10);
  sh->n = *end == '/' ? strtol(end + 1, &end, 10) : 0;
  if (*end != '\0' || sh->k < 1 || sh->n < sh->k)
    return pf_error_set(err, PF_ERR_PARSE, path, 0, "bad shard '%s'", s);
  return PF_OK;
}

/* 1 when settings key of a and b are the same text (or both absent). */
static int same_text(const struct shard *a, const struct shard *b, const char *key) {
  const char *x = pf_json_text(pf_json_get(a->settings, key));
  const char *y = pf_json_text(pf_json_get(b->settings, key));
  return (x == NULL && y == NULL) || (x && y && strcmp(x, y) == 0);
}

/* Checks that the shards belong together. */
static enum pf_status check_shards(const struct shard *sh, int m, int partial,
                                   struct pf_error *err) {
  static const char *const keys[] = {"settings_sha256", "params_sha256", "pair_params_sha256",
                                     "summary_exports_sha256"};
  static const char *const what[] = {"settings", "parameter files", "parameter files",
                                     "summary exports"};
  for (int i = 1; i < m; i++) {
    for (size_t k = 0; k < sizeof keys / sizeof *keys; k++)
      if (!same_text(&sh[0], &sh[i], keys[k]))
        return pf_error_set(err, PF_ERR_INVALID, sh[i].dir, 0,
                            "made with other %s than %s (%s differs)",
                            what[k], sh[0].dir, keys[k]);
    if ((sh[i].n == 0) != (sh[0].n == 0) || sh[i].n != sh[0].n)
      return pf_error_set(err, PF_ERR_INVALID, sh[i].dir, 0,
                          "shard %ld/%ld does not go with %s (shard %ld/%ld)", sh[i].k, sh[i].n,
                          sh[0].dir, sh[0].k, sh[0].n);
    for (int j = 0; j < i; j++)
      if (sh[i].n && sh[i].k == sh[j].k)
        return pf_error_set(err, PF_ERR_INVALID, sh[i].dir, 0, "shard %ld/%ld is also %s",
                            sh[i].k, sh[i].n, sh[j].dir);
  }
  if (sh[0].n && m < sh[0].n && !partial)
    return pf_error_set(err, PF_ERR_INVALID, NULL, 0,
                        "%d of %ld shards given (add the others, or --partial)", m, sh[0].n);
  return PF_OK;
}

/* An id and the shard it comes from. */
struct entry {
  char *id;   /* malloc'd */
  int shard;  /* index into the shards */
};

/* The ids of all shards. */
struct entries {
  struct entry *e;  /* n entries */
  size_t n, cap;    /* used, allocated */
  int shard;        /* the shard being read */
};

static enum pf_status add_id(void *user, const struct batch_row *row) {
  struct entries *l = user;
  const char *id = pf_batch_row_get(row, "id");
  if (id == NULL || id[0] == '\0' || strchr(id, '/') || strcmp(id, "..") == 0) return PF_ERR_PARSE;
  if (l->n == l->cap) {
    size_t cap = l->cap ? 2 * l->cap : 256;
    struct entry *e = realloc(l->e, cap * sizeof *e);
    if (e == NULL) return PF_ERR_NOMEM;
    l->e = e;
    l->cap = cap;
  }
  if ((l->e[l->n].id = strdup(id)) == NULL) return PF_ERR_NOMEM;
  l->e[l->n++].shard = l->shard;
  return PF_OK;
}

static int cmp_entry(const void *a, const void *b) {
  return strcmp(((const struct entry *)a)->id, ((const struct entry *)b)->id);
}

/* Reads the ids of every shard's summary.csv, sorted; an id twice is an error. */
static enum pf_status collect(const struct shard *sh, int m, struct entries *l,
                              struct pf_error *err) {
  for (int i = 0; i < m; i++) {
    char path[4200];
    snprintf(path, sizeof path, "%s/summary.csv", sh[i].dir);
    l->shard = i;
    enum pf_status st = pf_batch_table_read(path, add_id, l, err);
    if (st == PF_ERR_PARSE && err->msg[0] == '\0')
      pf_error_set(err, st, path, 0, "not a batch summary (a row without a plain id)");
    if (st != PF_OK) return st;
  }
  if (l->n) qsort(l->e, l->n, sizeof *l->e, cmp_entry);
  for (size_t i = 1; i < l->n; i++)
    if (strcmp(l->e[i].id, l->e[i - 1].id) == 0)
      return pf_error_set(err, PF_ERR_INVALID, sh[l->e[i].shard].dir, 0,
                          "id '%s' is also in %s", l->e[i].id, sh[l->e[i - 1].shard].dir);
  return PF_OK;
}

/* Copies file src to dst atomically. */
static enum pf_status copy_file(const char *src, const char *dst, struct pf_error *err) {
  FILE *in = fopen(src, "rb");
  if (in == NULL) return pf_error_set(err, PF_ERR_IO, src, 0, "cannot open: %s", strerror(errno));
  struct pf_out o;
  enum pf_status st = pf_out_open(&o, dst, err);
  char buf[1 << 15];
  size_t n;
  while (st == PF_OK && (n = fread(buf, 1, sizeof buf, in)) > 0)
    if (fwrite(buf, 1, n, o.f) != n) st = pf_error_set(err, PF_ERR_IO, dst, 0, "cannot write");
  if (st == PF_OK && ferror(in)) st = pf_error_set(err, PF_ERR_IO, src, 0, "cannot read");
  fclose(in);
  if (st == PF_OK) return pf_out_commit(&o, err);
  pf_out_abort(&o);
  return st;
}

/* Copies the regular files of directory src into dst, row.csv last. */
static enum pf_status copy_dir(const char *src, const char *dst, struct pf_error *err) {
  enum pf_status st = pf_fit_job_ensure_dir(dst, err);
  DIR *d = st == PF_OK ? opendir(src) : NULL;
  if (st == PF_OK && d == NULL)
    return pf_error_set(err, PF_ERR_IO, src, 0, "cannot open directory: %s", strerror(errno));
  char s[8400], t[8400];
  for (struct dirent *e; st == PF_OK && (e = readdir(d)) != NULL;) {
    struct stat sb;
    snprintf(s, sizeof s, "%s/%s", src, e->d_name);
    if (strcmp(e->d_name, PF_BATCH_ROW_FILE) == 0 || pf_out_is_temp_name(e->d_name) ||
        stat(s, &sb) != 0 || !S_ISREG(sb.st_mode))
      continue;
    snprintf(t, sizeof t, "%s/%s", dst, e->d_name);
    st = copy_file(s, t, err);
  }
  if (d) closedir(d);
  snprintf(s, sizeof s, "%s/%s", src, PF_BATCH_ROW_FILE);
  snprintf(t, sizeof t, "%s/%s", dst, PF_BATCH_ROW_FILE);
  if (st == PF_OK) st = copy_file(s, t, err);
  return st;
}

/* Puts shard/ID at OUT/ID: a rename with --move when OUT/ID does not
 * exist yet (across file systems, a copy), else a copy. */
static enum pf_status place(const char *src, const char *dst, int move, struct pf_error *err) {
  struct stat sb;
  if (move && stat(dst, &sb) != 0 && rename(src, dst) == 0) return PF_OK;
  return copy_dir(src, dst, err);
}

/* Places every id and writes the summaries. */
static enum pf_status merge_into(const char *out, const struct pf_batch_merge_options *o, const struct shard *sh, int m,
                                 const struct entries *l, struct pf_batch_merge_result *r,
                                 struct pf_error *err) {
  char **rows = calloc(l->n + 1, sizeof *rows);
  enum pf_status st = rows ? pf_batch_make_dirs(out, err) : PF_ERR_NOMEM;
  char src[4400], dst[4400];
  for (size_t i = 0; i < l->n && st == PF_OK; i++) {
    snprintf(src, sizeof src, "%s/%s", sh[l->e[i].shard].dir, l->e[i].id);
    snprintf(dst, sizeof dst, "%s/%s", out, l->e[i].id);
    st = place(src, dst, o->move, err);
    snprintf(dst + strlen(dst), sizeof dst - strlen(dst), "/%s", PF_BATCH_ROW_FILE);
    if (st == PF_OK && (rows[i] = strdup(dst)) == NULL) st = PF_ERR_NOMEM;
  }
  struct batch_summary_info info = {pf_json_text(pf_json_get(sh[0].doc, "tool_version")),
                                    sh[0].settings, 0, 0, 0, NULL};
  for (int i = 0; i < m; i++) {
    info.n_inputs += (size_t)sh[i].n_inputs;
    info.n_failed += (size_t)sh[i].n_failed;
    info.interrupted |= sh[i].interrupted;
  }
  if (info.tool_version == NULL) info.tool_version = o->tool_version ? o->tool_version : "unknown";
  double bad = pf_json_number(pf_json_get(sh[0].settings, "summary_exports_failed"));
  if (st == PF_OK) st = pf_batch_summary_write(out, rows, l->n, &info, err);
  for (size_t i = 0; rows && i < l->n; i++) free(rows[i]);
  free(rows);
  *r = (struct pf_batch_merge_result){l->n, info.n_failed, info.interrupted, bad > 0, 1};
  if (st == PF_ERR_NOMEM && err && err->msg[0] == '\0') pf_error_set(err, st, out, 0, "out of memory");
  return st;
}

enum pf_status pf_batch_merge(const char *const *dirs, int m, const char *out,
                              const struct pf_batch_merge_options *o,
                              struct pf_batch_merge_result *r, struct pf_error *err) {
  *r = (struct pf_batch_merge_result){0};
  struct shard *sh = calloc((size_t)m, sizeof *sh);
  struct entries l = {0};
  enum pf_status st = sh ? PF_OK : pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
  for (int i = 0; i < m && st == PF_OK; i++) st = read_shard(dirs[i], &sh[i], err);
  if (st == PF_OK) st = check_shards(sh, m, o->partial, err);
  if (st == PF_OK) st = collect(sh, m, &l, err);
  if (st == PF_OK) st = merge_into(out, o, sh, m, &l, r, err);
  for (size_t i = 0; i < l.n; i++) free(l.e[i].id);
  free(l.e);
  for (int i = 0; sh && i < m; i++) pf_json_free(sh[i].doc);
  free(sh);
  return st;
}
