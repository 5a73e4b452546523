/* velocity.c: the velocity recording reader (waveform.h, pf_velocity_read;
 * docs/formats.md "Velocity recordings"). A CSV/TSV (through libcsv via
 * csvio.h) with a header naming a time column (s or ms) and a velocity
 * column (m/s or cm/s), or a headerless t,u file. The unit comes from the
 * column name; without one, from the largest |u|: at most 3 is m/s, at
 * least 10 is cm/s (peak arterial mean velocities are 0.1-2 m/s), between
 * is refused as ambiguous. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "io/csvio.h"
#include "input/series.h"
#include "pulsefit/waveform.h"

#define MS_MAX 3.0    /* largest |u| read as m/s when the unit is not named */
#define CMS_MIN 10.0  /* smallest largest-|u| read as cm/s */
#define MAX_N 1000000 /* samples */

struct vel_state {
  const char *path;
  int decimal_comma, started;
  long tcol, ucol;            /* 0-based columns */
  double t_scale, u_scale;    /* to s and to m/s; u_scale 0: unit from magnitude */
  char unit[8];
  size_t n, cap, n_cols;
  double *t, *u;
  long *line;
};

/* The unit in a column name: "velocity (cm/s)", "u [m/s]", "u_cm_s",
 * "velocity_m_s", "time (ms)", "t_s". *known 0 when a bracket holds
 * something that is not one of them. Returns the unit or NULL. */
static const char *name_unit(const char *name, int *bracket, char *what, size_t size) {
  static const char *const units[] = {"m/s", "cm/s", "mm/s", "s", "ms"};
  static const char *const suffix[] = {"_m_s", "_cm_s", "_mm_s", "_s", "_ms"};
  *bracket = 0;
  what[0] = '\0';
  const char *br = strpbrk(name, "([");
  if (br != NULL) {
    *bracket = 1;
    const char *a = br + 1;
    while (*a == ' ') a++;
    size_t len = strcspn(a, ")]");
    while (len > 0 && a[len - 1] == ' ') len--;
    snprintf(what, size, "%.*s", (int)len, a);
    for (size_t i = 0; i < sizeof units / sizeof units[0]; i++)
      if (pf_streq_ci(what, units[i])) return units[i];
    return NULL;
  }
  size_t n = strlen(name);
  for (size_t i = 0; i < sizeof suffix / sizeof suffix[0]; i++) {
    size_t k = strlen(suffix[i]);
    if (n > k && pf_streq_ci(name + n - k, suffix[i])) return units[i];
  }
  return NULL;
}

/* The lower-case base of a name (before a bracket or a unit suffix). */
static void base_of(const char *name, char *out, size_t size) {
  size_t n = strcspn(name, "([");
  snprintf(out, size, "%.*s", (int)n, name);
  n = strlen(out);
  static const char *const suffix[] = {"_m_s", "_cm_s", "_mm_s", "_ms", "_s"};
  for (size_t i = 0; i < sizeof suffix / sizeof suffix[0]; i++) {
    size_t k = strlen(suffix[i]);
    if (n > k && pf_streq_ci(out + n - k, suffix[i])) {
      out[n - k] = '\0';
      break;
    }
  }
  n = strlen(out);
  while (n > 0 && (out[n - 1] == ' ' || out[n - 1] == '_')) out[--n] = '\0';
  for (char *c = out; *c; c++) *c = (char)(*c >= 'A' && *c <= 'Z' ? *c - 'A' + 'a' : *c);
}

static int is_time(const char *base) {
  return strcmp(base, "t") == 0 || strncmp(base, "time", 4) == 0 || strcmp(base, "sec") == 0;
}

static int is_velocity(const char *base) {
  return strcmp(base, "u") == 0 || strcmp(base, "v") == 0 || strcmp(base, "vel") == 0 ||
         strstr(base, "velocity") != NULL || strcmp(base, "flow") == 0;
}

static enum pf_status header(struct vel_state *st, size_t n, const char *const *f, long line,
                             struct pf_error *err) {
  st->tcol = st->ucol = -1;
  char base[64], what[32];
  int br;
  for (size_t i = 0; i < n; i++) {
    base_of(f[i], base, sizeof base);
    if (st->tcol < 0 && is_time(base)) st->tcol = (long)i;
    else if (st->ucol < 0 && is_velocity(base)) st->ucol = (long)i;
  }
  if (st->tcol < 0 || st->ucol < 0)
    return pf_error_set(err, PF_ERR_INVALID, st->path, line,
                        "a velocity file needs a time column and a velocity column (e.g. "
                        "time_s,velocity_m_s or t (ms),u (cm/s)); found %s",
                        st->tcol < 0 ? "no time column" : "no velocity column");
  const char *tu = name_unit(f[st->tcol], &br, what, sizeof what);
  if (br && (tu == NULL || (strcmp(tu, "s") != 0 && strcmp(tu, "ms") != 0)))
    return pf_error_set(err, PF_ERR_INVALID, st->path, line,
                        "unknown time unit '%s' in column '%s' (s or ms)", what, f[st->tcol]);
  st->t_scale = tu != NULL && strcmp(tu, "ms") == 0 ? 1e-3 : 1.0;
  const char *uu = name_unit(f[st->ucol], &br, what, sizeof what);
  if (br && (uu == NULL || strcmp(uu, "s") == 0 || strcmp(uu, "ms") == 0))
    return pf_error_set(err, PF_ERR_INVALID, st->path, line,
                        "unknown velocity unit '%s' in column '%s' (m/s or cm/s)", what,
                        f[st->ucol]);
  if (uu != NULL && (strcmp(uu, "s") == 0 || strcmp(uu, "ms") == 0)) uu = NULL;
  st->u_scale = uu == NULL ? 0 : strcmp(uu, "m/s") == 0 ? 1 : strcmp(uu, "cm/s") == 0 ? 1e-2 : 1e-3;
  if (uu) snprintf(st->unit, sizeof st->unit, "%s", uu);
  return PF_OK;
}


static enum pf_status cell(struct vel_state *st, size_t n, const char *const *f, long col,
                           const char *what, long line, double *v, struct pf_error *err) {
  if ((size_t)col >= n || pf_blank(f[col]))
    return pf_error_set(err, PF_ERR_PARSE, st->path, line, "missing %s cell", what);
  if (pf_parse_number(f[col], st->decimal_comma, v) != 0)
    return pf_error_set(err, PF_ERR_PARSE, st->path, line,
                        "%s cell '%.40s' is not a finite number", what, f[col]);
  return PF_OK;
}

static enum pf_status on_row(void *user, long line, size_t n, const char *const *f,
                             struct pf_error *err) {
  struct vel_state *st = user;
  int blank = 1;
  for (size_t i = 0; i < n; i++) blank &= pf_blank(f[i]);
  if (blank) return PF_OK;
  if (!st->started) {
    st->started = 1;
    st->n_cols = n;
    if (pf_row_is_header(n, f, st->decimal_comma)) return header(st, n, f, line, err);
    if (n < 2)
      return pf_error_set(err, PF_ERR_INVALID, st->path, line,
                          "a velocity file needs a time and a velocity column");
    st->tcol = 0;
    st->ucol = 1;
    st->t_scale = 1;
    st->u_scale = 0;
  }
  double t, u;
  enum pf_status r = cell(st, n, f, st->tcol, "time", line, &t, err);
  if (r == PF_OK) r = cell(st, n, f, st->ucol, "velocity", line, &u, err);
  if (r != PF_OK) return r;
  if (st->n == MAX_N)
    return pf_error_set(err, PF_ERR_INVALID, st->path, line, "more than %d samples", MAX_N);
  if (st->n == st->cap) {
    size_t cap = st->cap ? 2 * st->cap : 256;
    double *a = realloc(st->t, cap * sizeof *a);
    if (a) st->t = a;
    double *b = a ? realloc(st->u, cap * sizeof *b) : NULL;
    if (b) st->u = b;
    long *c = b ? realloc(st->line, cap * sizeof *c) : NULL;
    if (c == NULL) return pf_error_set(err, PF_ERR_NOMEM, st->path, line, "out of memory");
    st->line = c;
    st->cap = cap;
  }
  st->t[st->n] = t * st->t_scale;
  st->u[st->n] = u;
  st->line[st->n++] = line;
  return PF_OK;
}

/* The unit from the values, and the scale to m/s; checks a named unit. */
static enum pf_status settle_unit(struct vel_state *st, int *from_magnitude,
                                  struct pf_error *err) {
  double mx = 0;
  for (size_t j = 0; j < st->n; j++) mx = fmax(mx, fabs(st->u[j]));
  *from_magnitude = st->u_scale == 0;
  if (st->u_scale == 0) {
    if (mx <= MS_MAX) st->u_scale = 1, snprintf(st->unit, sizeof st->unit, "m/s");
    else if (mx >= CMS_MIN) st->u_scale = 1e-2, snprintf(st->unit, sizeof st->unit, "cm/s");
    else
      return pf_error_set(err, PF_ERR_INVALID, st->path, 0,
                          "velocity unit unknown: no unit in the header and the largest "
                          "|u| is %g, which could be m/s or cm/s; name the column e.g. "
                          "velocity_m_s or velocity (cm/s)", mx);
  }
  if (mx * st->u_scale > 10)
    return pf_error_set(err, PF_ERR_INVALID, st->path, 0,
                        "the largest |u| is %g %s = %g m/s: not an arterial mean velocity "
                        "(a wrong unit in the header?)", mx, st->unit, mx * st->u_scale);
  return PF_OK;
}

enum pf_status pf_velocity_read(const char *path, struct pf_velocity_beat **out,
                                struct pf_error *err) {
  *out = NULL;
  char delim;
  enum pf_status r = pf_csv_detect_delim(path, &delim, err);
  if (r != PF_OK) return r;
  struct vel_state st = {.path = path, .decimal_comma = delim != ','};
  r = pf_csv_read(path, delim, 1, on_row, &st, err);
  int from_mag = 0;
  if (r == PF_OK && st.n < 4)
    r = pf_error_set(err, PF_ERR_INVALID, path, 0, "%zu velocity samples (at least 4)", st.n);
  for (size_t j = 1; j < st.n && r == PF_OK; j++)
    if (!(st.t[j] > st.t[j - 1]))
      r = pf_error_set(err, PF_ERR_INVALID, path, st.line[j],
                       "time %g s is not after the previous %g s", st.t[j], st.t[j - 1]);
  if (r == PF_OK) r = settle_unit(&st, &from_mag, err);
  struct pf_velocity_beat *v = NULL;
  if (r == PF_OK) {
    v = calloc(1, sizeof *v);
    if (v == NULL) r = pf_error_set(err, PF_ERR_NOMEM, path, 0, "out of memory");
  }
  if (r == PF_OK) {
    double t0 = st.t[0];
    for (size_t j = 0; j < st.n; j++) {
      st.t[j] -= t0;
      st.u[j] *= st.u_scale;
    }
    v->n = st.n;
    v->t_s = st.t;
    v->u_m_s = st.u;
    v->rate_hz = (double)(st.n - 1) / st.t[st.n - 1];
    v->period_s = (double)st.n / v->rate_hz;
    snprintf(v->unit, sizeof v->unit, "%s", st.unit);
    v->unit_from_magnitude = from_mag;
    st.t = st.u = NULL;
    *out = v;
  }
  free(st.t);
  free(st.u);
  free(st.line);
  return r;
}

void pf_velocity_free(struct pf_velocity_beat *v) {
  if (v == NULL) return;
  free(v->t_s);
  free(v->u_m_s);
  free(v);
}
