/* wave_sphygmocor.c: SphygmoCor CvMS exports, read through libcsv
 * (csvio.h). The waveform export (*_pwa.txt): header lines, then
 * tab-separated columns peripheral (radial) signal, central (aortic)
 * signal, peripheral and central average pulse; the averages are padded
 * with NaN, empty cells or trailing zeros; 9999 means missing; 128 Hz
 * unless the header states a rate. Columns are found by their header names
 * when the header has them, else by position. The summary export: one
 * header row, one tab-separated row per measurement (SP, DP, MP, HR, ED,
 * AIx, ...). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "io/csvio.h"
#include "input/readers.h"
#include "input/series.h"
#include "base/util.h"

#define PWA_RATE_HZ 128.0   /* SphygmoCor's fixed sampling rate */
#define PWA_MISSING 9999.0  /* the export's "no value" */
#define PWA_COLS 4          /* radial, aortic, radial-avg, aortic-avg */
#define PWA_MAX_HEADER 16   /* header lines kept */

static const char *const pwa_signals[PWA_COLS] = {"radial", "aortic", "radial-avg",
                                                  "aortic-avg"};

/* A copied header row. */
struct hrow {
  size_t n;     /* fields */
  char **f;     /* field texts */
};

/* State of one waveform-export read. */
struct pwa_state {
  const char *path;             /* file */
  int want;                     /* signal index 0..3 */
  long col;                     /* its column, -1 until the data start */
  int data;                     /* data rows have started */
  struct hrow hdr[PWA_MAX_HEADER]; /* header rows */
  int n_hdr;                    /* header rows kept */
  double *v;                    /* the chosen column (NaN = missing) */
  long *line;                   /* line of each value */
  size_t n, cap;                /* values */
};

/* 1 when every non-blank field is a number / NaN / 9999 (a data row). */
static int data_row(size_t n, const char *const *f) {
  int any = 0;
  for (size_t i = 0; i < n; i++) {
    double v;
    if (pf_blank(f[i])) continue;
    if (pf_parse_number(f[i], 0, &v) != 0 && !pf_streq_ci(f[i], "nan")) return 0;
    any = 1;
  }
  return any;
}

static void free_hrows(struct pwa_state *st) {
  for (int r = 0; r < st->n_hdr; r++) {
    for (size_t i = 0; i < st->hdr[r].n; i++) free(st->hdr[r].f[i]);
    free(st->hdr[r].f);
  }
  st->n_hdr = 0;
}

/* Keeps a copy of a header row. */
static enum pf_status keep_header(struct pwa_state *st, size_t n,
                                  const char *const *f) {
  if (st->n_hdr >= PWA_MAX_HEADER) return PF_OK;
  struct hrow *h = &st->hdr[st->n_hdr];
  h->f = calloc(n, sizeof *h->f);
  if (h->f == NULL) return PF_ERR_NOMEM;
  st->n_hdr++;
  for (size_t i = 0; i < n; i++) {
    h->f[i] = strdup(f[i]);
    if (h->f[i] == NULL) return PF_ERR_NOMEM;
    h->n = i + 1;
  }
  return PF_OK;
}

/* Column of signal k named in a header row, or -1. */
static long named_column(const struct hrow *h, int k) {
  for (size_t i = 0; i < h->n; i++) {
    const char *s = h->f[i];
    int periph = pf_contains_ci(s, "periph") || pf_contains_ci(s, "radial");
    int central = pf_contains_ci(s, "central") || pf_contains_ci(s, "aort");
    int avg = pf_contains_ci(s, "pulse") || pf_contains_ci(s, "av");
    int sig = pf_contains_ci(s, "signal");
    if (((k == 0 || k == 2) && !periph) || ((k == 1 || k == 3) && !central)) continue;
    if ((k < 2 && sig && !avg) || (k >= 2 && avg && !sig)) return (long)i;
  }
  return -1;
}

/* The column of the wanted signal: by name in the last header row that
 * names any, else by position. */
static long pick_column(const struct pwa_state *st) {
  for (int r = st->n_hdr - 1; r >= 0; r--) {
    long c = named_column(&st->hdr[r], st->want);
    if (c >= 0) return c;
    for (int k = 0; k < PWA_COLS; k++)
      if (named_column(&st->hdr[r], k) >= 0) return -1; /* named, but not ours */
  }
  return st->want;
}

/* The sampling rate stated in the header ("...rate..." over a value, or
 * "rate=128"), or the SphygmoCor default of 128 Hz. */
static double header_rate(const struct pwa_state *st) {
  for (int r = 0; r < st->n_hdr; r++)
    for (size_t i = 0; i < st->hdr[r].n; i++) {
      const char *s = st->hdr[r].f[i];
      if (!pf_contains_ci(s, "rate") || pf_contains_ci(s, "heart")) continue;
      double v;
      const char *eq = strpbrk(s, "=:");
      /* A stated rate is returned even when <= 0: the caller refuses it. */
      if (eq && pf_parse_number(eq + 1, 0, &v) == 0) return v;
      if (r + 1 < st->n_hdr && i < st->hdr[r + 1].n &&
          pf_parse_number(st->hdr[r + 1].f[i], 0, &v) == 0)
        return v;
      if (i + 1 < st->hdr[r].n && pf_parse_number(st->hdr[r].f[i + 1], 0, &v) == 0)
        return v;
    }
  return PWA_RATE_HZ;
}

/* Appends a value (NaN = missing) of the chosen column. */
static enum pf_status push_value(struct pwa_state *st, double v, long line) {
  if (st->n == st->cap) {
    size_t cv = st->cap, cl = st->cap;  /* both arrays grow alike */
    if (pf_grow(&st->v, &cv, st->n + 1, sizeof *st->v) != 0 ||
        pf_grow(&st->line, &cl, st->n + 1, sizeof *st->line) != 0)
      return PF_ERR_NOMEM;
    st->cap = cv;
  }
  st->v[st->n] = v;
  st->line[st->n++] = line;
  return PF_OK;
}

/* Row callback of the waveform export. */
static enum pf_status pwa_row(void *user, long line, size_t n, const char *const *f,
                              struct pf_error *err) {
  struct pwa_state *st = user;
  if (!st->data && !data_row(n, f)) {
    if (keep_header(st, n, f) != PF_OK)
      return pf_error_set(err, PF_ERR_NOMEM, st->path, line, "out of memory");
    return PF_OK;
  }
  if (!st->data) {
    st->data = 1;
    st->col = pick_column(st);
    if (st->col < 0)
      return pf_error_set(err, PF_ERR_INVALID, st->path, line - 1,
                          "no column for signal '%s' in the header",
                          pwa_signals[st->want]);
  }
  double v = NAN;
  if ((size_t)st->col < n && !pf_blank(f[st->col]) && !pf_streq_ci(f[st->col], "nan")) {
    if (pf_parse_number(f[st->col], 0, &v) != 0)
      return pf_error_set(err, PF_ERR_PARSE, st->path, line,
                          "'%.40s' is not a number", f[st->col]);
    if (v == PWA_MISSING) v = NAN;
  }
  if (push_value(st, v, line) != PF_OK)
    return pf_error_set(err, PF_ERR_NOMEM, st->path, line, "out of memory");
  return PF_OK;
}

/* Trims missing values and (averages) zero padding from both ends, and
 * fails on a missing value inside. */
static enum pf_status trim_copy(struct pwa_state *st, struct pf_series *s,
                                struct pf_input_report *rep, struct pf_error *err) {
  size_t a = 0, b = st->n;
  while (a < b && (isnan(st->v[a]) || (st->want >= 2 && st->v[a] == 0))) a++;
  while (b > a && (isnan(st->v[b - 1]) || (st->want >= 2 && st->v[b - 1] == 0))) b--;
  if (a == b)
    return pf_error_set(err, PF_ERR_INVALID, st->path, 0,
                        "signal '%s' has no values", pwa_signals[st->want]);
  if (a > 0 || b < st->n)
    pf_report_warn(rep, PF_WARN_PADDING, "%zu padding/missing samples trimmed "
                   "from the ends of '%s'", a + st->n - b, pwa_signals[st->want]);
  for (size_t i = a; i < b; i++) {
    if (isnan(st->v[i]))
      return pf_error_set(err, PF_ERR_INVALID, st->path, st->line[i],
                          "missing value (NaN, empty or 9999) inside signal '%s'",
                          pwa_signals[st->want]);
    if (pf_series_push(s, 0, st->v[i], st->line[i]) != PF_OK)
      return pf_error_set(err, PF_ERR_NOMEM, st->path, 0, "out of memory");
  }
  return PF_OK;
}

enum pf_status pf_read_pwa_series(const char *path, const struct pf_read_opts *o,
                                  struct pf_series *s, struct pf_input_report *rep,
                                  struct pf_error *err) {
  struct pwa_state st;
  memset(&st, 0, sizeof st);
  st.path = path;
  st.want = -1;
  const char *sig = o->signal ? o->signal : "radial-avg";
  for (int k = 0; k < PWA_COLS; k++)
    if (pf_streq_ci(sig, pwa_signals[k])) st.want = k;
  if (st.want < 0)
    return pf_error_set(err, PF_ERR_INVALID, path, 0, "unknown SphygmoCor signal "
                        "'%s' (radial, aortic, radial-avg or aortic-avg)", sig);
  enum pf_status r = pf_csv_read(path, '\t', 0, pwa_row, &st, err);
  if (r == PF_OK && !st.data)
    r = pf_error_set(err, PF_ERR_INVALID, path, 0, "no waveform rows after the header");
  if (r == PF_OK) r = trim_copy(&st, s, rep, err);
  if (r == PF_OK) {
    s->rate_hz = o->rate_hz > 0 ? o->rate_hz : header_rate(&st);
    if (!(s->rate_hz > 0))
      r = pf_error_set(err, PF_ERR_INVALID, path, 0, "the header states a sampling "
                       "rate of %g Hz; it must be positive", s->rate_hz);
    s->single_beat = st.want >= 2;
    snprintf(s->signal, sizeof s->signal, "%s", pwa_signals[st.want]);
  }
  free_hrows(&st);
  free(st.v);
  free(st.line);
  return r;
}

/* ---- summary export ----------------------------------------------------- */

/* A field of struct pf_summary_row and the column names it is read from. */
struct alias {
  size_t offset;            /* of the double in struct pf_summary_row */
  const char *names[6];     /* accepted column names, case-insensitive */
};

#define OFF(f) offsetof(struct pf_summary_row, f)
static const struct alias aliases[] = {
    {OFF(sp_mmhg), {"SP", "SBP", "BRACHIAL_SP", NULL}},
    {OFF(dp_mmhg), {"DP", "DBP", "BRACHIAL_DP", NULL}},
    {OFF(mp_mmhg), {"MP", "MAP", "MEANP", NULL}},
    {OFF(hr_bpm), {"HR", "P_HR", "PULSE_HR", "HEART_RATE", NULL}},
    {OFF(ed_ms), {"ED", "C_ED", "P_ED", "ED_MS", NULL}},
    {OFF(aix_pct), {"C_AGPH", "AIX", "C_AIX", "AI", NULL}},
    {OFF(aix75_pct), {"C_AGPH_HR75", "AIX75", "AIX@75", "AIX_HR75", NULL}},
    {OFF(ap_mmhg), {"C_AP", "AP", NULL}},
    {OFF(c_sp_mmhg), {"C_SP", "CSP", NULL}},
    {OFF(c_dp_mmhg), {"C_DP", "CDP", NULL}},
    {OFF(c_pp_mmhg), {"C_PP", "CPP", NULL}},
};
#define N_ALIASES (sizeof aliases / sizeof aliases[0])

static const char *const id_names[] = {"PATIENT_ID", "PATIENT ID", "PATIENT_NUMBER",
                                       "PATIENT", "ID", "SUBJECT", NULL};
static const char *const date_names[] = {"DATETIME", "DATE_TIME", "DATE", NULL};

/* State of one summary read. */
struct sum_state {
  const char *path;          /* file */
  struct pf_summary *s;      /* being filled */
  long col[N_ALIASES];       /* column of each numeric field, -1 = none */
  long id_col, date_col;     /* text columns, -1 = none */
  size_t cap;                /* rows allocated */
};

/* Column among names (first match wins by name order), or -1. */
static long find_col(const struct pf_summary *s, const char *const *names) {
  for (const char *const *nm = names; *nm; nm++)
    for (size_t i = 0; i < s->n_cols; i++)
      if (pf_streq_ci(s->col[i], *nm)) return (long)i;
  return -1;
}

static enum pf_status sum_header(struct sum_state *st, size_t n, const char *const *f) {
  struct pf_summary *s = st->s;
  s->col = calloc(n, sizeof *s->col);
  if (s->col == NULL) return PF_ERR_NOMEM;
  for (size_t i = 0; i < n; i++) {
    if ((s->col[i] = strdup(f[i])) == NULL) return PF_ERR_NOMEM;
    s->n_cols = i + 1;
  }
  for (size_t a = 0; a < N_ALIASES; a++) st->col[a] = find_col(s, aliases[a].names);
  st->id_col = find_col(s, id_names);
  st->date_col = find_col(s, date_names);
  return PF_OK;
}

/* Copies the cells of a row (n_cols of them; missing ones ""). */
static enum pf_status copy_cells(struct pf_summary *s, size_t r, size_t n,
                                 const char *const *f) {
  s->cell[r] = calloc(s->n_cols, sizeof **s->cell);
  if (s->cell[r] == NULL) return PF_ERR_NOMEM;
  for (size_t c = 0; c < s->n_cols; c++)
    if ((s->cell[r][c] = strdup(c < n ? f[c] : "")) == NULL) return PF_ERR_NOMEM;
  return PF_OK;
}

static enum pf_status sum_row(void *user, long line, size_t n, const char *const *f,
                              struct pf_error *err) {
  struct sum_state *st = user;
  struct pf_summary *s = st->s;
  if (s->col == NULL)
    return sum_header(st, n, f) == PF_OK ? PF_OK
           : pf_error_set(err, PF_ERR_NOMEM, st->path, line, "out of memory");
  if (s->n_rows == st->cap) {
    size_t cr = st->cap, cc = st->cap;  /* both arrays grow alike */
    if (pf_grow(&s->row, &cr, s->n_rows + 1, sizeof *s->row) != 0 ||
        pf_grow(&s->cell, &cc, s->n_rows + 1, sizeof *s->cell) != 0)
      return pf_error_set(err, PF_ERR_NOMEM, st->path, line, "out of memory");
    st->cap = cr;
  }
  size_t r = s->n_rows;
  s->cell[r] = NULL;
  s->n_rows++;
  if (copy_cells(s, r, n, f) != PF_OK)
    return pf_error_set(err, PF_ERR_NOMEM, st->path, line, "out of memory");
  struct pf_summary_row *row = &s->row[r];
  memset(row, 0, sizeof *row);
  row->line = line;
  if (st->id_col >= 0 && (size_t)st->id_col < n)
    snprintf(row->patient_id, sizeof row->patient_id, "%s", f[st->id_col]);
  if (st->date_col >= 0 && (size_t)st->date_col < n)
    snprintf(row->date_time, sizeof row->date_time, "%s", f[st->date_col]);
  for (size_t a = 0; a < N_ALIASES; a++) {
    double *dst = (double *)(void *)((char *)row + aliases[a].offset), v = NAN;
    long c = st->col[a];
    if (c >= 0 && (size_t)c < n && !pf_blank(f[c]) && !pf_streq_ci(f[c], "nan")) {
      if (pf_parse_number(f[c], 0, &v) != 0)
        return pf_error_set(err, PF_ERR_PARSE, st->path, line,
                            "column %s: '%.40s' is not a number", s->col[c], f[c]);
      if (v == PWA_MISSING) v = NAN;
    }
    *dst = v;
  }
  return PF_OK;
}

enum pf_status pf_summary_read(const char *path, struct pf_summary **out,
                               struct pf_error *err) {
  *out = NULL;
  struct sum_state st;
  memset(&st, 0, sizeof st);
  st.path = path;
  st.s = calloc(1, sizeof *st.s);
  if (st.s == NULL) return pf_error_set(err, PF_ERR_NOMEM, path, 0, "out of memory");
  enum pf_status r = pf_csv_read(path, '\t', 0, sum_row, &st, err);
  if (r == PF_OK && st.s->col == NULL)
    r = pf_error_set(err, PF_ERR_INVALID, path, 0, "empty file: no header row");
  if (r == PF_OK && (st.col[0] < 0 || st.col[1] < 0))
    r = pf_error_set(err, PF_ERR_INVALID, path, 1, "no SP and DP columns: not a "
                     "SphygmoCor summary export");
  if (r != PF_OK) pf_summary_free(st.s);
  else *out = st.s;
  return r;
}

void pf_summary_free(struct pf_summary *s) {
  if (s == NULL) return;
  for (size_t r = 0; r < s->n_rows; r++) {
    for (size_t c = 0; s->cell[r] && c < s->n_cols; c++) free(s->cell[r][c]);
    free(s->cell[r]);
  }
  for (size_t c = 0; c < s->n_cols; c++) free(s->col[c]);
  free(s->col);
  free(s->cell);
  free(s->row);
  free(s);
}

/* ---- patient id and date of a waveform export's header ----------------- */

/* 1 when text (spaces trimmed by the reader) is one of names. */
static int is_name(const char *text, const char *const *names) {
  for (const char *const *nm = names; *nm; nm++)
    if (pf_streq_ci(text, *nm)) return 1;
  return 0;
}

/* Copies text to out without surrounding blanks. */
static void copy_trimmed(char *out, size_t size, const char *text) {
  while (*text == ' ' || *text == '\t') text++;
  size_t n = strlen(text);
  while (n > 0 && (text[n - 1] == ' ' || text[n - 1] == '\t')) n--;
  snprintf(out, size, "%.*s", (int)(n < size ? n : size - 1), text);
}

/* "NAME=VALUE" / "NAME: VALUE" in one field: the value when NAME is one of
 * names, else NULL. */
static const char *inline_value(const char *field, const char *const *names) {
  const char *sep = strpbrk(field, "=:");
  if (sep == NULL || sep == field) return NULL;
  char name[64];
  size_t n = (size_t)(sep - field);
  snprintf(name, sizeof name, "%.*s", (int)(n < sizeof name ? n : sizeof name - 1), field);
  char trimmed[64];
  copy_trimmed(trimmed, sizeof trimmed, name);
  return is_name(trimmed, names) ? sep + 1 : NULL;
}

/* The value the header rows give to a field of names (rules in
 * waveform.h), copied to out; out is "" when there is none. */
static void header_value(const struct pwa_state *st, const char *const *names, char *out,
                         size_t size) {
  out[0] = '\0';
  for (int r = 0; r < st->n_hdr; r++)
    for (size_t i = 0; i < st->hdr[r].n; i++) {
      const struct hrow *h = &st->hdr[r];
      if (h->f[i] == NULL) continue; /* not reached: kept fields are copies */
      const char *v = inline_value(h->f[i], names);
      if (v == NULL && is_name(h->f[i], names)) {
        const struct hrow *below = r + 1 < st->n_hdr ? &st->hdr[r + 1] : NULL;
        if (h->n == 2 && i == 0) v = h->f[1];
        else if (below && i < below->n && !pf_blank(below->f[i])) v = below->f[i];
        else if (i + 1 < h->n) v = h->f[i + 1];
      }
      if (v == NULL || pf_blank(v)) continue;
      copy_trimmed(out, size, v);
      return;
    }
}

/* Row callback: keeps the header rows, stops at the first data row. */
static enum pf_status head_row(void *user, long line, size_t n, const char *const *f,
                               struct pf_error *err) {
  struct pwa_state *st = user;
  if (data_row(n, f)) {
    st->data = 1;
    return PF_ERR_NOCONV; /* stop; st->data says it is not a failure */
  }
  if (keep_header(st, n, f) != PF_OK)
    return pf_error_set(err, PF_ERR_NOMEM, st->path, line, "out of memory");
  return PF_OK;
}

enum pf_status pf_pwa_header_read(const char *path, struct pf_pwa_header *h,
                                  struct pf_error *err) {
  struct pwa_state st;
  memset(&st, 0, sizeof st);
  memset(h, 0, sizeof *h);
  st.path = path;
  enum pf_status r = pf_csv_read(path, '\t', 0, head_row, &st, err);
  if (r == PF_ERR_NOCONV && st.data) r = PF_OK;
  if (r == PF_OK) {
    header_value(&st, id_names, h->patient_id, sizeof h->patient_id);
    header_value(&st, date_names, h->date_time, sizeof h->date_time);
  }
  free_hrows(&st);
  return r;
}
