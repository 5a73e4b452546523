/* wave_csv.c: the generic CSV/TSV recording reader (through libcsv via
 * csvio.h). Detects the delimiter, a header row, the time and pressure
 * columns by name (with the unit taken from the name: `time_s`,
 * `time (ms)`, `P [kPa]`, `pressure_mmHg`, `ABP`), or takes a headerless
 * file as t,P (two columns) or P (one column, --rate). Every cell is
 * checked; a bad one is an error naming the file and line. */
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "io/csvio.h"
#include "pulsefit/units.h"
#include "input/readers.h"
#include "input/series.h"

/* A column name split into its lower-case base and unit. */
struct colname {
  char base[64];        /* e.g. "time", "p", "pressure" */
  const char *unit;     /* canonical unit name, NULL when none */
  char bad_unit[32];    /* a unit given that is none of unit_of's ("" = none) */
};

/* Canonical unit of text (case-insensitive, spaces ignored: "mm Hg"),
 * NULL when not a unit. */
static const char *unit_of(const char *written) {
  static const char *const units[] = {"mmHg", "kPa", "Pa", "cmH2O", "s", "ms"};
  char text[32];
  size_t k = 0;
  for (const char *c = written; *c && k + 1 < sizeof text; c++)
    if (*c != ' ') text[k++] = *c;
  text[k] = '\0';
  for (size_t i = 0; i < sizeof units / sizeof units[0]; i++)
    if (pf_streq_ci(text, units[i])) return units[i];
  if (pf_streq_ci(text, "sec")) return "s";
  if (pf_streq_ci(text, "msec")) return "ms";
  return NULL;
}

/* 1 when text names a unit that a recording's time or pressure column
 * does not take: a unit of the parameter files' table (pf_unit_find: cm,
 * m/s, Pa/s, ...; the ones a column takes are caught by unit_of first), or
 * one of the other pressure, time, length and signal units below. Any
 * other word is a name ("pressure_aortic", "p_carotid", "abp_mean"): a
 * real export's column names are read as before, never refused for a word
 * that is not a unit. */
static int is_foreign_unit(const char *text) {
  static const char *const words[] = {
      "psi",  "bar",  "mbar",  "hPa",     "atm",     "torr",       "inHg",  "mmH2O", "inH2O",
      "min",  "mins", "minute", "minutes", "h",      "hr",         "hour",  "hours", "day",
      "days", "us",   "ns",    "fortnight", "fortnights", "furlong", "furlongs", "mV",
      "V",    "uV",   "adu",   "counts",  "Hz",      "bpm",        "ft",    "in"};
  if (*text == '\0') return 0;
  if (pf_unit_find(text) != NULL) return 1;
  for (size_t i = 0; i < sizeof words / sizeof words[0]; i++)
    if (pf_streq_ci(text, words[i])) return 1;
  return 0;
}

/* Splits "time (ms)", "P [kPa]", "pressure_mmHg", "t" into base and unit. */
static void split_name(const char *name, struct colname *c) {
  char buf[64];
  snprintf(buf, sizeof buf, "%s", name);
  c->unit = NULL;
  c->bad_unit[0] = '\0';
  char *br = strpbrk(buf, "([");
  if (br != NULL) {
    char *close = strpbrk(br + 1, ")]");
    if (close) *close = '\0';
    char *u = br + 1;
    while (*u == ' ') u++;
    c->unit = unit_of(u);
    if (c->unit == NULL && is_foreign_unit(u)) snprintf(c->bad_unit, sizeof c->bad_unit, "%s", u);
    *br = '\0';
  } else {
    char *sep = strrchr(buf, '_');
    if (sep == NULL) sep = strrchr(buf, ' ');
    if (sep != NULL && unit_of(sep + 1) != NULL) {
      c->unit = unit_of(sep + 1);
      *sep = '\0';
    } else if (sep != NULL && is_foreign_unit(sep + 1)) {
      /* "pressure_furlongs", "time_min": a unit, and not one this column
       * takes (it was read as mmHg / s). */
      snprintf(c->bad_unit, sizeof c->bad_unit, "%s", sep + 1);
    }
  }
  size_t n = strlen(buf);
  while (n > 0 && (buf[n - 1] == ' ' || buf[n - 1] == '_')) buf[--n] = '\0';
  for (size_t i = 0; i <= n; i++) c->base[i] = (char)tolower((unsigned char)buf[i]);
}

static int is_time_name(const struct colname *c) {
  static const char *const names[] = {"t", "time", "sec", "seconds", "timestamp",
                                      "elapsed", "elapsed time"};
  for (size_t i = 0; i < sizeof names / sizeof names[0]; i++)
    if (strcmp(c->base, names[i]) == 0) return 1;
  return strncmp(c->base, "time", 4) == 0 ||
         (c->unit != NULL && (c->unit[0] == 's' || strcmp(c->unit, "ms") == 0));
}

static int is_pressure_name(const struct colname *c) {
  static const char *const names[] = {"p", "pressure", "abp", "bp", "art", "ap",
                                      "pap", "aop", "ao", "radial", "aortic",
                                      "brachial", "carotid", "femoral", "pulse",
                                      "waveform", "signal", "value", "pressure_wave"};
  for (size_t i = 0; i < sizeof names / sizeof names[0]; i++)
    if (strcmp(c->base, names[i]) == 0) return 1;
  if (strstr(c->base, "pressure") != NULL) return 1;
  return c->unit != NULL && strcmp(c->unit, "s") != 0 && strcmp(c->unit, "ms") != 0;
}

/* State of one read. */
struct csv_state {
  const char *path;             /* file */
  const struct pf_read_opts *o; /* options */
  struct pf_series *s;          /* output */
  struct pf_input_report *rep;  /* report */
  int decimal_comma;            /* 1 for ';' or tab files */
  int started;                  /* the first row has been seen */
  long tcol, pcol;              /* 0-based columns, tcol -1 = no time */
  double t_scale, p_scale;      /* to s and to mmHg */
  char tname[64], pname[64];    /* column names for messages */
  size_t n_cols;                /* fields of the first row */
};

/* Finds a column given on the command line by name or 1-based number. */
static enum pf_status find_named(struct csv_state *st, const char *want,
                                 size_t n, const char *const *f, int header,
                                 long line, long *col, struct pf_error *err) {
  char *end = NULL;
  errno = 0;
  long k = strtol(want, &end, 10);
  if (end != want && *end == '\0' && errno == 0) {
    if (k < 1 || (size_t)k > n)
      return pf_error_set(err, PF_ERR_INVALID, st->path, line,
                          "column %ld does not exist (the file has %zu)", k, n);
    *col = k - 1;
    return PF_OK;
  }
  for (size_t i = 0; header && i < n; i++)
    if (pf_streq_ci(f[i], want)) {
      *col = (long)i;
      return PF_OK;
    }
  return pf_error_set(err, PF_ERR_INVALID, st->path, line,
                      "no column named '%s' in the header", want);
}

/* 1 for the pressure units of unit_of, 0 for its time units. */
static int is_pressure_unit(const char *unit) {
  return strcmp(unit, "s") != 0 && strcmp(unit, "ms") != 0;
}

/* Scale to mmHg (or s) of a canonical unit; default when NULL. */
static double scale_of(const char *unit, int pressure) {
  if (unit == NULL) return 1.0;
  const struct pf_unit *u = pf_unit_find(unit);
  if (u == NULL) return 1.0;
  return pressure ? u->to_si / PF_PA_PER_MMHG : u->to_si;
}

/* Picks the columns from the header names (or the overrides). */
static enum pf_status header_columns(struct csv_state *st, size_t n,
                                     const char *const *f, long line,
                                     struct pf_error *err) {
  st->tcol = st->pcol = -1;
  for (size_t i = 0; i < n; i++) {
    struct colname c;
    split_name(f[i], &c);
    if (st->tcol < 0 && is_time_name(&c)) st->tcol = (long)i;
    else if (st->pcol < 0 && is_pressure_name(&c)) st->pcol = (long)i;
  }
  if (st->pcol < 0 && n == 2 && st->tcol >= 0) st->pcol = 1 - st->tcol;
  if (st->pcol < 0 && n == 1 && st->tcol < 0) st->pcol = 0;
  enum pf_status r = PF_OK;
  if (st->o->time_col)
    r = find_named(st, st->o->time_col, n, f, 1, line, &st->tcol, err);
  if (r == PF_OK && st->o->pressure_col)
    r = find_named(st, st->o->pressure_col, n, f, 1, line, &st->pcol, err);
  if (r != PF_OK) return r;
  if (st->pcol < 0)
    return pf_error_set(err, PF_ERR_INVALID, st->path, line,
                        "no pressure column found in the header (name it e.g. "
                        "pressure_mmHg, or use --pressure-col)");
  struct colname c;
  split_name(f[st->pcol], &c);
  if (c.bad_unit[0] || (c.unit != NULL && !is_pressure_unit(c.unit)))
    return pf_error_set(err, PF_ERR_INVALID, st->path, line,
                        "pressure column '%s': unknown pressure unit '%s' (known: mmHg, kPa, "
                        "Pa, cmH2O)", f[st->pcol], c.bad_unit[0] ? c.bad_unit : c.unit);
  st->p_scale = scale_of(c.unit, 1);
  snprintf(st->pname, sizeof st->pname, "%s", f[st->pcol]);
  if (st->tcol >= 0) {
    split_name(f[st->tcol], &c);
    if (c.bad_unit[0] || (c.unit != NULL && is_pressure_unit(c.unit)))
      return pf_error_set(err, PF_ERR_INVALID, st->path, line,
                          "time column '%s': unknown time unit '%s' (known: s, ms)", f[st->tcol],
                          c.bad_unit[0] ? c.bad_unit : c.unit);
    st->t_scale = scale_of(c.unit, 0);
    snprintf(st->tname, sizeof st->tname, "%s", f[st->tcol]);
  }
  return PF_OK;
}

/* Headerless: t,P for two or more columns, P for one. */
static enum pf_status plain_columns(struct csv_state *st, size_t n,
                                    const char *const *f, long line,
                                    struct pf_error *err) {
  st->tcol = n >= 2 ? 0 : -1;
  st->pcol = n >= 2 ? 1 : 0;
  enum pf_status r = PF_OK;
  if (st->o->time_col)
    r = find_named(st, st->o->time_col, n, f, 0, line, &st->tcol, err);
  if (r == PF_OK && st->o->pressure_col)
    r = find_named(st, st->o->pressure_col, n, f, 0, line, &st->pcol, err);
  if (r != PF_OK) return r;
  if (n == 1 || (st->o->rate_hz > 0 && st->o->time_col == NULL)) st->tcol = -1;
  st->t_scale = st->p_scale = 1;
  snprintf(st->pname, sizeof st->pname, "column %ld", st->pcol + 1);
  snprintf(st->tname, sizeof st->tname, "column %ld", st->tcol + 1);
  pf_report_warn(st->rep, PF_WARN_NO_UNIT,
                 "no header: %s taken as pressure in mmHg%s", st->pname,
                 st->tcol >= 0 ? " and column 1 as time in s" : "");
  return PF_OK;
}


/* Parses the cell of column col as a number or fails naming the line. */
static enum pf_status cell(struct csv_state *st, size_t n, const char *const *f,
                           long col, const char *name, long line, double *v,
                           struct pf_error *err) {
  if ((size_t)col >= n)
    return pf_error_set(err, PF_ERR_PARSE, st->path, line,
                        "missing %s cell (the row has %zu fields)", name, n);
  if (pf_blank(f[col]))
    return pf_error_set(err, PF_ERR_PARSE, st->path, line, "empty %s cell", name);
  if (pf_parse_number(f[col], st->decimal_comma, v) != 0)
    return pf_error_set(err, PF_ERR_PARSE, st->path, line,
                        "%s cell '%.40s' is not a finite number", name, f[col]);
  return PF_OK;
}

/* Row callback: the header or a sample. */
static enum pf_status on_row(void *user, long line, size_t n,
                             const char *const *f, struct pf_error *err) {
  struct csv_state *st = user;
  int all_blank = 1;
  for (size_t i = 0; i < n; i++) all_blank &= pf_blank(f[i]);
  if (all_blank) return PF_OK;
  if (!st->started) {
    st->started = 1;
    st->n_cols = n;
    int hdr = pf_row_is_header(n, f, st->decimal_comma);
    enum pf_status r = hdr ? header_columns(st, n, f, line, err)
                           : plain_columns(st, n, f, line, err);
    if (r != PF_OK) return r;
    if (st->tcol >= 0) {
      st->s->t_s = malloc(sizeof(double));
      if (st->s->t_s == NULL)
        return pf_error_set(err, PF_ERR_NOMEM, st->path, line, "out of memory");
      st->s->cap = 0;
    }
    if (hdr) return PF_OK;
  }
  /* More (non-blank) fields than the first row: most often a comma used as
   * the decimal mark in a comma-separated file ("0,008,43,5"), which would
   * otherwise be read as other numbers. */
  for (size_t i = st->n_cols; i < n; i++)
    if (!pf_blank(f[i]))
      return pf_error_set(err, PF_ERR_PARSE, st->path, line,
                          "the row has %zu fields, the first row %zu (a comma used "
                          "as the decimal mark? write '.' or separate with ';')",
                          n, st->n_cols);
  double t = 0, p;
  enum pf_status r = PF_OK;
  if (st->tcol >= 0) r = cell(st, n, f, st->tcol, st->tname, line, &t, err);
  if (r == PF_OK) r = cell(st, n, f, st->pcol, st->pname, line, &p, err);
  if (r != PF_OK) return r;
  if (pf_series_push(st->s, t * st->t_scale, p * st->p_scale, line) != PF_OK)
    return pf_error_set(err, PF_ERR_NOMEM, st->path, line, "out of memory");
  return PF_OK;
}

enum pf_status pf_read_csv_series(const char *path, const struct pf_read_opts *o,
                                  struct pf_series *s, struct pf_input_report *rep,
                                  struct pf_error *err) {
  char delim;
  enum pf_status r = pf_csv_detect_delim(path, &delim, err);
  if (r != PF_OK) return r;
  struct csv_state st = {path, o, s, rep, delim != ',', 0, -1, -1, 1, 1,
                         "", "", 0};
  r = pf_csv_read(path, delim, 1, on_row, &st, err);
  if (r == PF_OK && s->n == 0)
    r = pf_error_set(err, PF_ERR_INVALID, path, 0, "no samples in the file");
  if (r == PF_OK && st.tcol >= 0 && o->rate_hz > 0)
    r = pf_error_set(err, PF_ERR_INVALID, path, 0,
                     "--rate given, but the file has a time column '%s'", st.tname);
  if (r == PF_OK) snprintf(s->signal, sizeof s->signal, "%s", st.pname);
  return r;
}
