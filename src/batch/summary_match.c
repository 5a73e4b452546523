/* batch_summary.c: the SphygmoCor summary exports of `pulsefit batch`: one
 * table of their rows (patient id, date_time, brachial SP/DP), sorted by
 * patient for matching, with the rows of two exports that disagree found;
 * and the match of each input (by the patient id of a waveform export's
 * header, else by its id or id stem; among repeat measurements by
 * date_time, else the last row). See batch_summary.h, docs/formats.md. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "summary_match.h"

void pf_batch_summaries_free(struct batch_summaries *s) {
  for (size_t i = 0; i < s->n_files; i++) free(s->file[i]);
  free(s->file);
  free(s->sha);
  free(s->row);
  free(s->order);
  *s = (struct batch_summaries){0};
}

/* Copies text to out without surrounding blanks. */
static void trimmed(char *out, size_t size, const char *text) {
  while (*text == ' ' || *text == '\t') text++;
  size_t n = strlen(text);
  while (n > 0 && (text[n - 1] == ' ' || text[n - 1] == '\t')) n--;
  snprintf(out, size, "%.*s", (int)(n < size ? n : size - 1), text);
}

/* The matching key of a patient id: blanks trimmed, lower case. */
static void make_key(char *out, size_t size, const char *id) {
  trimmed(out, size, id);
  for (char *c = out; *c; c++)
    if (*c >= 'A' && *c <= 'Z') *c = (char)(*c - 'A' + 'a');
}

/* The digits of a date_time ("2024-01-02 10:00" -> "202401021000"). */
static void make_digits(char *out, size_t size, const char *date) {
  size_t k = 0;
  for (const char *c = date; *c && k + 1 < size; c++)
    if (*c >= '0' && *c <= '9') out[k++] = *c;
  out[k] = '\0';
}

/* Room for one more export and n_rows more rows. */
static enum pf_status grow(struct batch_summaries *s, size_t n_rows) {
  char **f = realloc(s->file, (s->n_files + 1) * sizeof *f);
  if (f == NULL) return PF_ERR_NOMEM;
  s->file = f;
  char(*h)[PF_SHA256_HEX] = realloc(s->sha, (s->n_files + 1) * sizeof *h);
  if (h == NULL) return PF_ERR_NOMEM;
  s->sha = h;
  if (s->n + n_rows <= s->cap) return PF_OK;
  size_t cap = s->n + n_rows + 16;
  struct batch_sum_row *r = realloc(s->row, cap * sizeof *r);
  if (r == NULL) return PF_ERR_NOMEM;
  s->row = r;
  s->cap = cap;
  return PF_OK;
}

enum pf_status pf_batch_summaries_add(struct batch_summaries *s, const char *path,
                                   struct pf_error *err) {
  struct pf_summary *sum = NULL;
  enum pf_status st = pf_summary_read(path, &sum, err);
  char hex[PF_SHA256_HEX];
  if (st == PF_OK) st = pf_sha256_file(path, hex, err);
  if (st == PF_OK && grow(s, sum->n_rows) != PF_OK)
    st = pf_error_set(err, PF_ERR_NOMEM, path, 0, "out of memory");
  if (st == PF_OK && (s->file[s->n_files] = strdup(path)) == NULL)
    st = pf_error_set(err, PF_ERR_NOMEM, path, 0, "out of memory");
  if (st != PF_OK) {
    pf_summary_free(sum);
    return st;
  }
  memcpy(s->sha[s->n_files], hex, sizeof hex);
  for (size_t i = 0; i < sum->n_rows; i++) {
    const struct pf_summary_row *in = &sum->row[i];
    struct batch_sum_row *r = &s->row[s->n++];
    *r = (struct batch_sum_row){.sbp_mmhg = in->sp_mmhg, .dbp_mmhg = in->dp_mmhg,
                                .aix_pct = in->aix_pct, .hr_per_min = in->hr_bpm,
                                .file = s->n_files, .line = in->line};
    trimmed(r->patient_id, sizeof r->patient_id, in->patient_id);
    make_key(r->key, sizeof r->key, in->patient_id);
    trimmed(r->date, sizeof r->date, in->date_time);
    make_digits(r->digits, sizeof r->digits, in->date_time);
  }
  s->n_files++;
  pf_summary_free(sum);
  return PF_OK;
}

/* Order of rows i and j: by key, then as read (export, then line). */
static int cmp_rows(const struct batch_sum_row *row, size_t i, size_t j) {
  int k = strcmp(row[i].key, row[j].key);
  return k ? k : (i > j) - (i < j);
}

/* Sorts the n row indices x by cmp_rows (a merge sort: stable, and qsort
 * has no user pointer in C11); tmp holds n. */
static void sort_indices(size_t *x, size_t *tmp, size_t n, const struct batch_sum_row *row) {
  if (n < 2) return;
  size_t h = n / 2;
  sort_indices(x, tmp, h, row);
  sort_indices(x + h, tmp, n - h, row);
  size_t i = 0, j = h, k = 0;
  while (i < h && j < n) tmp[k++] = cmp_rows(row, x[i], x[j]) <= 0 ? x[i++] : x[j++];
  while (i < h) tmp[k++] = x[i++];
  while (j < n) tmp[k++] = x[j++];
  memcpy(x, tmp, n * sizeof *x);
}

/* 1 when two pressures are the same (both missing counts as the same). */
static int same_p(double a, double b) { return (isnan(a) && isnan(b)) || a == b; }

/* Describes a conflict between rows a and b (of two exports). */
static void note_conflict(struct batch_summaries *s, const struct batch_sum_row *a,
                          const struct batch_sum_row *b) {
  if (s->n_conflicts < BATCH_CONFLICTS_KEPT)
    snprintf(s->conflict[s->n_conflicts], BATCH_NOTE_MAX,
             "patient %s%s%s: %s:%ld gives SP/DP %g/%g mmHg, %s:%ld gives %g/%g mmHg",
             a->patient_id, a->date[0] ? " at " : "", a->date, s->file[a->file], a->line,
             a->sbp_mmhg, a->dbp_mmhg, s->file[b->file], b->line, b->sbp_mmhg, b->dbp_mmhg);
  s->n_conflicts++;
}

/* Within the run of one patient's rows order[a..b): a row of a later
 * export with the date_time of an earlier one is a duplicate when SP and DP
 * agree, a conflict when not. */
static void check_run(struct batch_summaries *s, size_t a, size_t b) {
  for (size_t i = a; i < b; i++)
    for (size_t j = a; j < i; j++) {
      struct batch_sum_row *x = &s->row[s->order[j]], *y = &s->row[s->order[i]];
      if (x->dup || x->file == y->file || strcmp(x->digits, y->digits) != 0) continue;
      if (same_p(x->sbp_mmhg, y->sbp_mmhg) && same_p(x->dbp_mmhg, y->dbp_mmhg)) y->dup = 1;
      else note_conflict(s, x, y);
      if (y->dup) break;
    }
}

enum pf_status pf_batch_summaries_finish(struct batch_summaries *s) {
  free(s->order);
  s->order = malloc((s->n + 1) * sizeof *s->order);
  size_t *tmp = malloc((s->n + 1) * sizeof *tmp);
  if (s->order == NULL || tmp == NULL) {
    free(tmp);
    return PF_ERR_NOMEM;
  }
  for (size_t i = 0; i < s->n; i++) s->order[i] = i;
  sort_indices(s->order, tmp, s->n, s->row);
  free(tmp);
  for (size_t a = 0, b; a < s->n; a = b) {
    for (b = a + 1; b < s->n && strcmp(s->row[s->order[b]].key, s->row[s->order[a]].key) == 0; b++) {}
    if (s->row[s->order[a]].key[0]) check_run(s, a, b);
  }
  return PF_OK;
}

void pf_batch_summaries_hash(const struct batch_summaries *s, char hex[PF_SHA256_HEX]) {
  hex[0] = '\0';
  if (s->n_files == 0) return;
  char *all = malloc(s->n_files * PF_SHA256_HEX + 1);
  if (all == NULL) return;
  size_t k = 0;
  for (size_t i = 0; i < s->n_files; i++) {
    if (i) all[k++] = ';';
    size_t m = strlen(s->sha[i]);
    memcpy(all + k, s->sha[i], m);
    k += m;
  }
  pf_sha256_buffer(all, k, hex);
  free(all);
}

/* The first position in order of key, and the end of its run ([*a, *b)). */
static void find_run(const struct batch_summaries *s, const char *key, size_t *a, size_t *b) {
  size_t lo = 0, hi = s->n;
  while (lo < hi) {
    size_t mid = lo + (hi - lo) / 2;
    if (strcmp(s->row[s->order[mid]].key, key) < 0) lo = mid + 1;
    else hi = mid;
  }
  *a = *b = lo;
  while (*b < s->n && strcmp(s->row[s->order[*b]].key, key) == 0) (*b)++;
}

/* id without a trailing _aortic, _radial, _aorta or _pwa (any case). */
static void id_stem(char *out, size_t size, const char *id) {
  static const char *const tails[] = {"_aortic", "_radial", "_aorta", "_pwa"};
  snprintf(out, size, "%s", id);
  size_t n = strlen(out);
  for (size_t t = 0; t < sizeof tails / sizeof *tails; t++) {
    size_t m = strlen(tails[t]);
    if (n > m && strncasecmp(out + n - m, tails[t], m) == 0) {
      out[n - m] = '\0';
      return;
    }
  }
}

/* The file name of path without directory and extension. */
static void file_stem(char *out, size_t size, const char *path) {
  const char *slash = strrchr(path, '/');
  snprintf(out, size, "%s", slash ? slash + 1 : path);
  char *dot = strrchr(out, '.');
  if (dot && dot != out) *dot = '\0';
}

/* What the headers of the item's SphygmoCor waveform exports name: the
 * first patient id, and the date_time of that file (or the first one). */
static void item_header(const struct batch_item *it, enum pf_input_format format,
                        struct pf_pwa_header *h) {
  memset(h, 0, sizeof *h);
  for (int k = 0; k < it->n && h->patient_id[0] == '\0'; k++) {
    enum pf_input_format f = format;
    if (f == PF_FMT_AUTO && pf_input_detect(it->path[k], &f, NULL) != PF_OK) continue;
    struct pf_pwa_header x;
    if (f != PF_FMT_SPHYGMOCOR_PWA || pf_pwa_header_read(it->path[k], &x, NULL) != PF_OK) continue;
    if (x.patient_id[0] || h->date_time[0] == '\0') snprintf(h->date_time, sizeof h->date_time, "%s", x.date_time);
    snprintf(h->patient_id, sizeof h->patient_id, "%s", x.patient_id);
  }
}

/* 1 when the digits of two date_times agree (one may be the other's start:
 * a date matches the measurements of that day). */
static int same_time(const char *a, const char *b) {
  size_t n = strlen(a), m = strlen(b);
  return n && m && strncmp(a, b, n < m ? n : m) == 0;
}

/* Takes row r for m, noting how it was chosen (what, may be ""). */
static void take(struct batch_summaries *s, struct batch_match *m, size_t r, const char *what) {
  struct batch_sum_row *row = &s->row[r];
  snprintf(m->patient_id, sizeof m->patient_id, "%s", row->patient_id);
  m->sbp_mmhg = row->sbp_mmhg;
  m->dbp_mmhg = row->dbp_mmhg;
  snprintf(m->date_time, sizeof m->date_time, "%s", row->date);
  m->aix_pct = row->aix_pct;
  m->hr_per_min = row->hr_per_min;
  const char *miss = isnan(row->sbp_mmhg) && isnan(row->dbp_mmhg) ? "; SP and DP missing"
                     : isnan(row->sbp_mmhg)                       ? "; SP missing"
                     : isnan(row->dbp_mmhg)                       ? "; DP missing" : "";
  snprintf(m->note, sizeof m->note, "%s:%ld%s%s%s%s", s->file[row->file], row->line,
           what[0] ? " (" : "", what, what[0] ? ")" : "", miss);
}

/* Chooses among the rows order[a..b) of one patient (duplicates skipped)
 * by the recording's date_time (digits, may be ""), else the last; marks
 * them all used (their patient has a recording). */
static void choose(struct batch_summaries *s, size_t a, size_t b, const char *date,
                   const char *digits, struct batch_match *m) {
  size_t n = 0, n_at = 0, last = 0, last_at = 0, dated = 0;
  for (size_t i = a; i < b; i++) {
    struct batch_sum_row *r = &s->row[s->order[i]];
    r->used = 1; /* the patient has a recording */
    if (r->dup) continue;
    n++;
    last = s->order[i];
    dated += r->digits[0] != '\0';
    if (digits[0] && same_time(digits, r->digits)) n_at++, last_at = s->order[i];
  }
  char what[400] = "";
  if (n_at > 0) {
    if (n_at > 1) snprintf(what, sizeof what, "last of %zu rows at date_time %s", n_at, date);
    else snprintf(what, sizeof what, "date_time %s", date);
    take(s, m, last_at, what);
  } else if (digits[0] && dated > 0) {
    snprintf(m->patient_id, sizeof m->patient_id, "%s", s->row[last].patient_id);
    snprintf(m->note, sizeof m->note, "none: %zu summary row%s for patient %s, none at the "
             "recording's date_time %s", n, n == 1 ? "" : "s", s->row[last].patient_id, date);
  } else {
    if (n > 1)
      snprintf(what, sizeof what, "last of %zu rows for patient %s; %s", n, s->row[last].patient_id,
               digits[0] ? "the rows name no date_time" : "the recording names no date_time");
    m->chose_last = n > 1;
    take(s, m, last, what);
  }
}

void pf_batch_match_item(struct batch_summaries *s, const struct batch_item *it,
                      enum pf_input_format format, size_t n_bad, struct batch_match *m) {
  *m = (struct batch_match){.sbp_mmhg = NAN, .dbp_mmhg = NAN, .aix_pct = NAN, .hr_per_min = NAN};
  struct pf_pwa_header h;
  item_header(it, format, &h);
  char cand[4][256], digits[64];
  int n = 0;
  if (h.patient_id[0]) snprintf(cand[n++], sizeof cand[0], "%s", h.patient_id);
  else {
    snprintf(cand[n++], sizeof cand[0], "%s", it->id);
    id_stem(cand[n++], sizeof cand[0], it->id);
    file_stem(cand[n], sizeof cand[0], it->path[0]);
    id_stem(cand[n + 1], sizeof cand[0], cand[n]);
    n += 2;
  }
  make_digits(digits, sizeof digits, h.date_time);
  for (int c = 0; c < n && s->n; c++) {
    char key[64];
    size_t a, b;
    make_key(key, sizeof key, cand[c]);
    if (key[0] == '\0') continue;
    find_run(s, key, &a, &b);
    if (a < b) {
      choose(s, a, b, h.date_time, digits, m);
      return;
    }
  }
  snprintf(m->patient_id, sizeof m->patient_id, "%s", cand[h.patient_id[0] ? 0 : 1]);
  char bad[96] = "";
  if (n_bad) snprintf(bad, sizeof bad, "; %zu summary export%s could not be read", n_bad, n_bad == 1 ? "" : "s");
  if (s->n_files == 0 && n_bad == 0) snprintf(m->note, sizeof m->note, "none: no summary export");
  else snprintf(m->note, sizeof m->note, "none: no summary row for patient %s%s", m->patient_id, bad);
}

size_t pf_batch_summaries_unused(const struct batch_summaries *s, char *buf, size_t size) {
  size_t n = 0;
  buf[0] = '\0';
  for (size_t i = 0; i < s->n; i++) {
    const struct batch_sum_row *r = &s->row[i];
    if (r->used || r->dup) continue;
    if (n < 3) {
      size_t len = strlen(buf);
      snprintf(buf + len, size - len, "%s%s (%s:%ld)", n ? ", " : "",
               r->patient_id[0] ? r->patient_id : "no id", s->file[r->file], r->line);
    }
    n++;
  }
  return n;
}
