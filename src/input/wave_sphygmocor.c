/* wave_sphygmocor.c: SphygmoCor CvMS exports, read through libcsv
 * (csvio.h). The waveform export (*_pwa.txt): header lines, then
 * tab-separated columns peripheral (radial) signal, central (aortic)
 * signal, peripheral and central average pulse; the averages are padded
 * with NaN, empty cells or trailing zeros; 9999 means missing; 128 Hz
 * unless the header states a rate. Columns are found by their header names
 * when the header has them, else by position. The summary export: one
 * header row, one tab-separated row per measurement (SP, DP, MP, HR, ED,
 * AIx, ...). */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "base/textfile.h"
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
  long line;    /* its line */
  size_t n;     /* fields */
  char **f;     /* field texts */
};

/* State of one waveform-export read. */
struct pwa_state {
  const char *path;             /* file */
  int want;                     /* signal index 0..3 */
  long col;                     /* its column, -1 until the data start */
  int data;                     /* data rows have started */
  int atcor;                    /* AtCor's own layout (PeriphSignal ... titles) */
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
static enum pf_status keep_header(struct pwa_state *st, long line, size_t n,
                                  const char *const *f) {
  if (st->n_hdr >= PWA_MAX_HEADER) return PF_OK;
  struct hrow *h = &st->hdr[st->n_hdr];
  h->line = line;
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

/* Checks a stated rate text: a finite positive number of Hz, else
 * PF_ERR_INVALID naming the line. */
static enum pf_status rate_value(const struct pwa_state *st, const char *name,
                                 const char *text, long line, double *out,
                                 struct pf_error *err) {
  double v;
  /* decimal only: strtod would also take hex ("0x40") */
  if (strspn(text, " 0123456789.eE+-\r") != strlen(text) ||
      pf_parse_number(text, 0, &v) != 0 || !(v > 0))
    return pf_error_set(err, PF_ERR_INVALID, st->path, line,
                        "%.40s '%.40s' is not a sampling rate: it must be a positive "
                        "number of Hz", name, text);
  *out = v;
  return PF_OK;
}

/* The sampling rate stated in the header: a field whose name holds "rate"
 * (not "heart rate") with its value after '=' or ':', in the field below
 * it, or in the next field; else the SphygmoCor default of 128 Hz. A
 * stated value that is not a positive number is an error with its line. */
static enum pf_status header_rate(const struct pwa_state *st, double *rate,
                                  struct pf_error *err) {
  *rate = PWA_RATE_HZ;
  for (int r = 0; r < st->n_hdr; r++)
    for (size_t i = 0; i < st->hdr[r].n; i++) {
      const char *s = st->hdr[r].f[i];
      if (!pf_contains_ci(s, "rate") || pf_contains_ci(s, "heart")) continue;
      const char *eq = strpbrk(s, "=:");
      if (eq && !pf_blank(eq + 1))
        return rate_value(st, s, eq + 1, st->hdr[r].line, rate, err);
      if (r + 1 < st->n_hdr && i < st->hdr[r + 1].n && !pf_blank(st->hdr[r + 1].f[i]))
        return rate_value(st, s, st->hdr[r + 1].f[i], st->hdr[r + 1].line, rate, err);
      const char *next = i + 1 < st->hdr[r].n ? st->hdr[r].f[i + 1] : "";
      int below = r + 1 < st->n_hdr && i < st->hdr[r + 1].n; /* a names row over values */
      if (!pf_blank(next) && (!below || strspn(next, " 0123456789.+-") > 0))
        return rate_value(st, s, next, st->hdr[r].line, rate, err);
      if (below) /* was: the next name ('SP') taken as the value */
        return pf_error_set(err, PF_ERR_INVALID, st->path, st->hdr[r + 1].line,
                            "%.40s is empty: it must be a positive number of Hz", s);
    }
  return PF_OK;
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
    if (keep_header(st, line, n, f) != PF_OK)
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
  if ((a > 0 || b < st->n) && st->want < 2) /* the averages' padding is the layout */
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
  if (pf_streq_ci(sig, "peripheral-avg")) st.want = 2;
  if (pf_streq_ci(sig, "central-avg")) st.want = 3;
  if (st.want < 0)
    return pf_error_set(err, PF_ERR_INVALID, path, 0, "unknown SphygmoCor signal "
                        "'%s' (radial, aortic, radial-avg or aortic-avg)", sig);
  enum pf_cvms_kind kind;
  long kline = 0;
  enum pf_status r = pf_cvms_sniff(path, &kind, &kline, err);
  if (r == PF_OK) r = pf_cvms_refuse(path, kind, kline, err);
  if (r == PF_OK && kind == PF_CVMS_SUMMARY)
    r = pf_error_set(err, PF_ERR_INVALID, path, 0, "a SphygmoCor summary export holds "
                     "no waveform (use `pulsefit inspect` to list its rows)");
  if (r != PF_OK) return r;
  st.atcor = kind == PF_CVMS_PWA || kind == PF_CVMS_BLOCK;
  if (st.atcor && st.want < 2)
    return pf_error_set(err, PF_ERR_INVALID, path, 0,
                        "column %s holds the raw, uncalibrated tonometer signal "
                        "(device units, not mmHg): use --signal radial-avg (PeriphPulse) "
                        "or aortic-avg (CentralPulse), the calibrated average pulses",
                        st.want == 0 ? "PeriphSignal" : "CentralSignal");
  r = pf_csv_read_unquoted(path, '\t', pwa_row, &st, err);
  if (r == PF_OK && !st.data)
    r = pf_error_set(err, PF_ERR_INVALID, path, 0, "no waveform rows after the header");
  if (r == PF_OK) r = trim_copy(&st, s, rep, err);
  /* AtCor's average pulse runs from foot to foot, both included
   * (C_PERIOD = (n - 1)/rate): the last sample is the next beat's foot. */
  if (r == PF_OK && st.atcor && s->n > 2) s->n--;
  if (r == PF_OK) {
    if (o->rate_hz > 0) s->rate_hz = o->rate_hz;
    else r = header_rate(&st, &s->rate_hz, err);
  }
  if (r == PF_OK) {
    s->single_beat = st.want >= 2;
    snprintf(s->signal, sizeof s->signal, "%s", pwa_signals[st.want]);
  }
  free_hrows(&st);
  free(st.v);
  free(st.line);
  return r;
}

/* ---- what kind of CvMS file (docs/formats.md) --------------------------- */

#define SNIFF_LINES 64 /* non-blank lines looked at */
#define SNIFF_LINE_MAX 65536 /* longer lines are not AtCor's */

/* AtCor's waveform titles (TPWA::ExportArrays) and those of a PWV export. */
static const char *const atcor_wave_titles[] = {"PeriphSignal", "CentralSignal",
                                                "PeriphPulse", "CentralPulse", NULL};
static const char *const pwv_wave_titles[] = {"SiteA Pressure", "Site A ECG",
                                              "SiteB Pressure", "Site B ECG", NULL};
/* Row labels of a PWM session (trend) export. */
static const char *const pwm_session_labels[] = {"Radial Sp", "Radial Dp", "Aortic Sp",
                                                 "Aortic Dp", "Mean P", "Heart rate",
                                                 NULL};

/* Splits line (modified) at tabs into at most max trimmed fields. */
static size_t split_tabs(char *line, char **f, size_t max) {
  size_t n = 0;
  char *s = line;
  while (n < max) {
    char *tab = strchr(s, '\t');
    if (tab) *tab = '\0';
    while (*s == ' ' || *s == '\r' || *s == '\n') s++;
    size_t len = strlen(s);
    while (len > 0 && (s[len - 1] == ' ' || s[len - 1] == '\r' || s[len - 1] == '\n'))
      s[--len] = '\0';
    f[n++] = s;
    if (tab == NULL) break;
    s = tab + 1;
  }
  return n;
}

/* 1 when one of the n fields equals (ignoring case) one of names. */
static int has_field(char **f, size_t n, const char *const *names) {
  for (size_t i = 0; i < n; i++)
    for (const char *const *nm = names; *nm; nm++)
      if (pf_streq_ci(f[i], *nm)) return 1;
  return 0;
}

/* 1 when every non-blank field is a number (or NaN): a data row. */
static int numeric_fields(char **f, size_t n) {
  int any = 0;
  for (size_t i = 0; i < n; i++) {
    double v;
    if (pf_blank(f[i])) continue;
    if (pf_parse_number(f[i], 0, &v) != 0 && !pf_streq_ci(f[i], "nan")) return 0;
    any = 1;
  }
  return any;
}

#define MAX_SNIFF_FIELDS 512

enum pf_status pf_cvms_sniff(const char *path, enum pf_cvms_kind *kind, long *line_out,
                             struct pf_error *err) {
  static const char *const title_marks[] = {"DATA_REV", "System ID", NULL};
  static const char *const sp_names[] = {"SP", NULL}, *const dp_names[] = {"DP", NULL};
  static const char *const pwm_marks[] = {"SESSION_ID", NULL};
  static const char *const pwv_marks[] = {"PX_DIST", "PWV", "PWV_DIST", NULL};
  static const char *const hrv_marks[] = {"NUMBER_PULSES", "START_PULSE", NULL};
  *kind = PF_CVMS_NONE;
  long where = 0;
  struct stat sb;
  if (stat(path, &sb) == 0 && !S_ISREG(sb.st_mode))
    return PF_OK; /* not a regular file: the reader refuses it */
  FILE *fp = fopen(path, "rb");
  if (fp == NULL)
    return pf_error_set(err, PF_ERR_IO, path, 0, "cannot open: %s", strerror(errno));
  struct pf_error ignored;
  if (pf_text_check(fp, path, "not a text file", &ignored) != PF_OK) {
    fclose(fp); /* binary: not ours; the reader says why */
    return PF_OK;
  }
  char *buf = malloc(SNIFF_LINE_MAX);
  char **f = malloc(MAX_SNIFF_FIELDS * sizeof *f);
  if (f == NULL || buf == NULL) {
    free(f);
    free(buf);
    fclose(fp);
    return pf_error_set(err, PF_ERR_NOMEM, path, 0, "out of memory");
  }
  int seen = 0, title = 0;
  long lineno = 0;
  while (seen < SNIFF_LINES && fgets(buf, SNIFF_LINE_MAX, fp) != NULL) {
    lineno++;
    size_t got = strlen(buf);
    if (got + 1 == SNIFF_LINE_MAX && buf[got - 1] != '\n') break; /* not a CvMS line */
    if (pf_blank(buf)) {
      if (lineno > 4 * SNIFF_LINES) break; /* a sparse or blank file */
      continue;
    }
    size_t n = split_tabs(buf, f, MAX_SNIFF_FIELDS);
    seen++;
    if (seen == 1 && n >= 2 && has_field(f, 1, pwm_session_labels)) {
      *kind = PF_CVMS_PWM_SESSION;
      where = lineno;
      break;
    }
    if (seen > 1 && n == 1 && pf_streq_ci(f[0], "R to R Intervals")) {
      *kind = PF_CVMS_HRV;
      where = lineno;
      break;
    }
    /* A line of wave titles: PWV's (its line is reported), or AtCor's: a
     * block export on the first line, a PWA export below a title. */
    if (has_field(f, n, pwv_wave_titles)) {
      *kind = PF_CVMS_PWV;
      where = lineno;
      break;
    }
    if (has_field(f, n, atcor_wave_titles)) {
      *kind = seen == 1 ? PF_CVMS_BLOCK : PF_CVMS_PWA;
      break;
    }
    if (seen == 1) {
      title = has_field(f, n, title_marks) ||
              (has_field(f, n, sp_names) && has_field(f, n, dp_names));
      if (!title) break;
      *kind = PF_CVMS_SUMMARY;
      if (!has_field(f, n, title_marks)) *kind = PF_CVMS_NONE; /* hand-made */
      where = lineno;
      if (has_field(f, n, pwm_marks)) *kind = PF_CVMS_PWM;
      else if (has_field(f, n, pwv_marks)) *kind = PF_CVMS_PWV;
      else if (has_field(f, n, hrv_marks)) *kind = PF_CVMS_HRV;
      if (*kind >= PF_CVMS_PWV) break;
      continue;
    }
    if (*kind == PF_CVMS_NONE && numeric_fields(f, n)) break; /* hand-made waveform */
  }
  free(f);
  free(buf);
  int bad = ferror(fp);
  fclose(fp);
  if (bad) return pf_error_set(err, PF_ERR_IO, path, lineno, "read error");
  if (line_out) *line_out = where;
  return PF_OK;
}

enum pf_status pf_cvms_refuse(const char *path, enum pf_cvms_kind kind, long line,
                              struct pf_error *err) {
  const char *what = kind == PF_CVMS_PWV           ? "a SphygmoCor pulse wave velocity (PWV) export"
                     : kind == PF_CVMS_HRV         ? "a SphygmoCor heart rate variability (HRV) export"
                     : kind == PF_CVMS_PWM         ? "a SphygmoCor pulse wave monitoring (PWM) export"
                     : kind == PF_CVMS_PWM_SESSION ? "a SphygmoCor PWM session (trend) export"
                                                   : NULL;
  if (what == NULL) return PF_OK;
  return pf_error_set(err, PF_ERR_INVALID, path, line,
                      "this is %s, not a pulse wave analysis: pulsefit "
                      "reads PWA exports (*_pwa.txt) and PWA summary exports", what);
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
    {OFF(c_pp_mmhg), {"C_PP", "CPP", "C_PH", NULL}},
};
#define N_ALIASES (sizeof aliases / sizeof aliases[0])

static const char *const id_names[] = {"PATIENT_ID", "PATIENT ID", "PATIENT_NUMBER",
                                       "PATIENT", "ID", "SUBJECT", NULL};
static const char *const number_names[] = {"PATIENT_NUMBER", "PATIENT NUMBER", NULL};
static const char *const date_names[] = {"DATETIME", "DATE_TIME", "DATE", NULL};

/* State of one summary read. */
struct sum_state {
  const char *path;          /* file */
  struct pf_summary *s;      /* being filled */
  long col[N_ALIASES];       /* column of each numeric field, -1 = none */
  long id_col, date_col;     /* text columns, -1 = none */
  long id_col2;              /* the id when id_col is empty (Patient Number) */
  int done;                  /* an AtCor waveform block began: no more rows */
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
  st->id_col2 = find_col(s, number_names);
  if (st->id_col2 == st->id_col) st->id_col2 = -1;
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
  for (size_t i = 0; i < n && !st->done; i++)
    for (const char *const *t = atcor_wave_titles; *t; t++)
      if (pf_streq_ci(f[i], *t)) st->done = 1;
  if (st->done) return PF_OK; /* a PWA export's waveform: not measurements */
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
  if (pf_blank(row->patient_id) && st->id_col2 >= 0 && (size_t)st->id_col2 < n)
    snprintf(row->patient_id, sizeof row->patient_id, "%s", f[st->id_col2]);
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
      /* SP, DP and MP of 0 mean "not entered" (CvMS writes 0) */
      if (v == 0 && a < 3) v = NAN;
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
  enum pf_cvms_kind kind;
  long kline = 0;
  enum pf_status r = pf_cvms_sniff(path, &kind, &kline, err);
  if (r == PF_OK) r = pf_cvms_refuse(path, kind, kline, err);
  if (r == PF_OK) r = pf_csv_read_unquoted(path, '\t', sum_row, &st, err);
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

/* The value the header rows give to a field of one name (rules in
 * waveform.h), copied to out; out is "" when there is none. */
static void header_value1(const struct pwa_state *st, const char *name, char *out,
                          size_t size) {
  const char *names[2] = {name, NULL};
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
        else if (below && i < below->n) continue; /* a blank cell below */
        else if (i + 1 < h->n) v = h->f[i + 1];
      }
      if (v == NULL || pf_blank(v)) continue;
      copy_trimmed(out, size, v);
      return;
    }
}

/* The first of names (in their order) that the header gives a value. */
static void header_value(const struct pwa_state *st, const char *const *names, char *out,
                         size_t size) {
  out[0] = '\0';
  for (const char *const *nm = names; *nm && out[0] == '\0'; nm++)
    header_value1(st, *nm, out, size);
}

/* Row callback: keeps the header rows, stops at the first data row. */
static enum pf_status head_row(void *user, long line, size_t n, const char *const *f,
                               struct pf_error *err) {
  struct pwa_state *st = user;
  if (data_row(n, f)) {
    st->data = 1;
    return PF_ERR_NOCONV; /* stop; st->data says it is not a failure */
  }
  if (keep_header(st, line, n, f) != PF_OK)
    return pf_error_set(err, PF_ERR_NOMEM, st->path, line, "out of memory");
  return PF_OK;
}

enum pf_status pf_pwa_header_read(const char *path, struct pf_pwa_header *h,
                                  struct pf_error *err) {
  struct pwa_state st;
  memset(&st, 0, sizeof st);
  memset(h, 0, sizeof *h);
  st.path = path;
  enum pf_status r = pf_csv_read_unquoted(path, '\t', head_row, &st, err);
  if (r == PF_ERR_NOCONV && st.data) r = PF_OK;
  if (r == PF_OK) {
    header_value(&st, id_names, h->patient_id, sizeof h->patient_id);
    if (h->patient_id[0] == '\0')
      header_value(&st, number_names, h->patient_id, sizeof h->patient_id);
    header_value(&st, date_names, h->date_time, sizeof h->date_time);
  }
  free_hrows(&st);
  return r;
}
