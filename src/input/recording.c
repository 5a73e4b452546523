/* recording.c: the input layer's common part (include/pulsefit/waveform.h):
 * recordings (alloc/free), format names and detection, the
 * validation of a raw series into a uniformly sampled recording (time
 * order, duplicates, step uniformity, jitter resampling, window, pressure
 * plausibility) and the path -> beat call. The format readers are in
 * wave_csv.c, wave_sphygmocor.c and wave_wfdb.c (input/readers.h), the
 * shared helpers in series.c; beats in beat.c. */
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "pulsefit/indices.h"
#include "io/hash.h"
#include "io/output.h"
#include "io/spool.h"
#include "pulsefit/waveform.h"
#include "input/pchip.h"
#include "input/readers.h"
#include "input/series.h"
#include "base/util.h"

void pf_read_opts_init(struct pf_read_opts *o) { memset(o, 0, sizeof *o); }

struct pf_recording *pf_recording_alloc(size_t n, double rate_hz) {
  if (n == 0) return NULL;
  struct pf_recording *r = calloc(1, sizeof *r);
  if (r == NULL) return NULL;
  r->p_mmhg = malloc(n * sizeof *r->p_mmhg);
  if (r->p_mmhg == NULL) {
    free(r);
    return NULL;
  }
  r->n = n;
  r->rate_hz = rate_hz;
  return r;
}

void pf_recording_free(struct pf_recording *r) {
  if (r == NULL) return;
  free(r->p_mmhg);
  free(r);
}

/* ---- formats -------------------------------------------------------- */

static const char *const format_names[] = {"auto", "csv", "sphygmocor-pwa",
                                           "sphygmocor-summary", "wfdb"};

const char *pf_input_format_name(enum pf_input_format f) {
  if ((unsigned)f < sizeof format_names / sizeof format_names[0])
    return format_names[f];
  return "?";
}

int pf_input_format_parse(const char *name, enum pf_input_format *f) {
  for (unsigned i = 0; i < sizeof format_names / sizeof format_names[0]; i++)
    if (pf_streq_ci(name, format_names[i])) {
      *f = (enum pf_input_format)i;
      return 0;
    }
  if (pf_streq_ci(name, "tsv")) {
    *f = PF_FMT_CSV;
    return 0;
  }
  return -1;
}

/* 1 when path ends with suffix (case-insensitive). */
static int ends_with_ci(const char *path, const char *suffix) {
  size_t a = strlen(path), b = strlen(suffix);
  return a >= b && pf_streq_ci(path + a - b, suffix);
}

/* 1 when "path.hea" exists (a WFDB record named without extension). */
static int has_hea_sibling(const char *path) {
  char buf[4096];
  struct stat st;
  if ((size_t)snprintf(buf, sizeof buf, "%s.hea", path) >= sizeof buf) return 0;
  return stat(buf, &st) == 0;
}

/* 1 when the tab- or comma-separated line has the fields SP and DP. */
static int has_sp_dp(char *line) {
  int sp = 0, dp = 0;
  for (char *tok = strtok(line, "\t"); tok; tok = strtok(NULL, "\t")) {
    while (*tok == ' ') tok++;
    sp |= pf_streq_ci(tok, "SP");
    dp |= pf_streq_ci(tok, "DP");
  }
  return sp && dp;
}

/* Classifies the first lines of a text file: SphygmoCor waveform export
 * (two or more non-numeric header lines, then tab-separated numeric rows),
 * SphygmoCor summary export (a tab header with SP and DP columns and no
 * such numeric block after further header lines), else CSV. */
static enum pf_input_format sniff_text(FILE *f) {
  char line[8192];
  int header_lines = 0, tabs = 0, sp_dp = 0, numeric_row = 0, seen = 0, reads = 0;
  /* reads: blank (or NUL-filled) chunks count too, so a 2 GB sparse file
   * is not scanned to its end. */
  while (seen < 64 && reads++ < 1024 && fgets(line, sizeof line, f) != NULL) {
    line[strcspn(line, "\r\n")] = '\0';
    if (pf_blank(line)) continue;
    seen++;
    if (strchr(line, '\t') != NULL) tabs = 1;
    double v;
    char *tab = strchr(line, '\t');
    if (tab) *tab = '\0';
    int numeric = pf_parse_number(line, 0, &v) == 0 || pf_streq_ci(line, "nan");
    if (tab) *tab = '\t';
    if (numeric) {
      numeric_row = 1;
      break;
    }
    if (header_lines == 0 && tabs) sp_dp = has_sp_dp(line);
    header_lines++;
  }
  if (sp_dp && (header_lines == 1 || !numeric_row)) return PF_FMT_SPHYGMOCOR_SUMMARY;
  return tabs && header_lines >= 2 && numeric_row ? PF_FMT_SPHYGMOCOR_PWA : PF_FMT_CSV;
}

enum pf_status pf_input_detect(const char *path, enum pf_input_format *f,
                               struct pf_error *err) {
  if (ends_with_ci(path, ".hea") || ends_with_ci(path, ".dat") ||
      (!ends_with_ci(path, ".csv") && has_hea_sibling(path))) {
    *f = PF_FMT_WFDB;
    return PF_OK;
  }
  struct stat sb;
  if (stat(path, &sb) == 0 && (S_ISFIFO(sb.st_mode) || S_ISCHR(sb.st_mode))) {
    *f = PF_FMT_CSV; /* a stream is read once, by pf_recording_read, which detects */
    return PF_OK;
  }
  enum pf_cvms_kind kind;
  long kline = 0;
  enum pf_status st = pf_cvms_sniff(path, &kind, &kline, err);
  if (st == PF_OK) st = pf_cvms_refuse(path, kind, kline, err);
  if (st != PF_OK) return st;
  if (kind == PF_CVMS_PWA || kind == PF_CVMS_BLOCK) {
    *f = PF_FMT_SPHYGMOCOR_PWA;
    return PF_OK;
  }
  if (kind == PF_CVMS_SUMMARY) {
    *f = PF_FMT_SPHYGMOCOR_SUMMARY;
    return PF_OK;
  }
  FILE *fp = fopen(path, "rb");
  if (fp == NULL)
    return pf_error_set(err, PF_ERR_IO, path, 0, "cannot open: %s", strerror(errno));
  *f = sniff_text(fp);
  fclose(fp);
  if (*f == PF_FMT_CSV && ends_with_ci(path, "_pwa.txt")) *f = PF_FMT_SPHYGMOCOR_PWA;
  return PF_OK;
}

enum pf_status pf_recording_sha256(const char *path, char hex[65], struct pf_error *err) {
  enum pf_input_format f = PF_FMT_CSV;
  if (ends_with_ci(path, ".hea") || ends_with_ci(path, ".dat") ||
      (!ends_with_ci(path, ".csv") && has_hea_sibling(path)))
    f = PF_FMT_WFDB;
  return f == PF_FMT_WFDB ? pf_wfdb_sha256(path, hex, err) : pf_sha256_file(path, hex, err);
}

/* ---- validation: series -> uniform recording ------------------------ */

/* "line N" or "sample N" for messages. */
static const char *where_word(const struct pf_series *s) {
  return s->by_sample ? "sample" : "line";
}

/* Checks time order and duplicates; *med_dt receives the median step. */
static enum pf_status check_times(const char *path, const struct pf_series *s,
                                  double *med_dt, struct pf_error *err) {
  double *dt = malloc((s->n - 1) * sizeof *dt);
  if (dt == NULL) return pf_error_set(err, PF_ERR_NOMEM, path, 0, "out of memory");
  for (size_t i = 1; i < s->n; i++) {
    double d = s->t_s[i] - s->t_s[i - 1];
    long l = s->by_sample ? 0 : s->line[i];
    if (d == 0) {
      free(dt);
      return pf_error_set(err, PF_ERR_INVALID, path, l,
                          "duplicate timestamp t = %g s (also at %s %ld)",
                          s->t_s[i], where_word(s), s->line[i - 1]);
    }
    if (d < 0) {
      free(dt);
      return pf_error_set(err, PF_ERR_INVALID, path, l,
                          "time is not increasing: t = %g s after %g s",
                          s->t_s[i], s->t_s[i - 1]);
    }
    dt[i - 1] = d;
  }
  *med_dt = pf_median(dt, s->n - 1);
  free(dt);
  return PF_OK;
}

/* Largest relative step deviation; *worst is its sample index. */
static double jitter_of(const struct pf_series *s, double med, size_t *worst) {
  double jmax = 0;
  *worst = 1;
  for (size_t i = 1; i < s->n; i++) {
    double j = fabs(s->t_s[i] - s->t_s[i - 1] - med) / med;
    if (j > jmax) {
      jmax = j;
      *worst = i;
    }
  }
  return jmax;
}

/* Puts samples [i0, i1] of s on a uniform grid of step dt (PCHIP when
 * resample, else as they are) into a new recording. */
static enum pf_status to_uniform(const struct pf_series *s, size_t i0, size_t i1,
                                 double dt, int resample,
                                 struct pf_recording **out) {
  double t0 = s->t_s ? s->t_s[i0] : s->t0_s + (double)i0 * dt;
  size_t n = i1 - i0 + 1;
  if (resample) n = (size_t)floor((s->t_s[i1] - t0) / dt + 1e-9) + 1;
  struct pf_recording *r = pf_recording_alloc(n, 1.0 / dt);
  if (r == NULL) return PF_ERR_NOMEM;
  r->t0_s = t0;
  for (size_t k = 0; k < n; k++)
    r->p_mmhg[k] = resample ? pf_pchip(s->t_s + i0, s->p_mmhg + i0, i1 - i0 + 1,
                                       t0 + (double)k * dt)
                            : s->p_mmhg[i0 + k];
  if (!resample && s->t_s && n > 1)
    r->rate_hz = (double)(n - 1) / (s->t_s[i1] - s->t_s[i0]);
  *out = r;
  return PF_OK;
}

/* Sample range [*i0, *i1] of the window from_s..to_s. */
static enum pf_status window_of(const char *path, const struct pf_series *s,
                                double dt, const struct pf_read_opts *o,
                                size_t *i0, size_t *i1, struct pf_error *err) {
  *i0 = 0;
  *i1 = s->n - 1;
  if (o->from_s <= 0 && o->to_s <= 0) return PF_OK;
  double tstart = s->t_s ? s->t_s[0] : s->t0_s;
  double tend = s->t_s ? s->t_s[s->n - 1] : s->t0_s + (double)(s->n - 1) * dt;
  double from = o->from_s, to = o->to_s > 0 ? o->to_s : INFINITY;
  while (*i0 < s->n && (s->t_s ? s->t_s[*i0] : s->t0_s + (double)*i0 * dt) < from - 1e-9)
    (*i0)++;
  while (*i1 > *i0 && (s->t_s ? s->t_s[*i1] : s->t0_s + (double)*i1 * dt) > to + 1e-9)
    (*i1)--;
  if (*i0 >= s->n || to <= from || *i1 - *i0 < 1)
    return pf_error_set(err, PF_ERR_INVALID, path, 0,
                        "--from %g s --to %g s selects no samples (the record "
                        "spans %g-%g s)", from, o->to_s, tstart, tend);
  return PF_OK;
}

/* Flags pressures below 0 or above 300 mmHg. */
static void check_plausible(const struct pf_recording *r,
                            struct pf_input_report *rep) {
  double lo = INFINITY, hi = -INFINITY;
  for (size_t i = 0; i < r->n; i++) {
    lo = fmin(lo, r->p_mmhg[i]);
    hi = fmax(hi, r->p_mmhg[i]);
  }
  if (lo < 0)
    pf_report_warn(rep, PF_WARN_P_LOW,
                   "implausible pressure: minimum %.1f mmHg is below 0 mmHg", lo);
  if (hi > 300)
    pf_report_warn(rep, PF_WARN_P_HIGH,
                   "implausible pressure: maximum %.1f mmHg is above 300 mmHg", hi);
}

#define MIN_RATE_HZ 1.0      /* slower sampling cannot resolve a pulse */
#define MAX_ABS_P_MMHG 1e6   /* |pressure| beyond this is a wrong unit or scale */

/* Refuses a pressure beyond MAX_ABS_P_MMHG (1e302 mmHg printed as a
 * 300-digit SBP) and a sampling rate below MIN_RATE_HZ (a step of 8e9 s
 * ran beat detection out of memory), each naming where. */
static enum pf_status check_range(const char *path, const struct pf_series *s, double dt,
                                  struct pf_error *err) {
  for (size_t i = 0; i < s->n; i++)
    if (fabs(s->p_mmhg[i]) > MAX_ABS_P_MMHG)
      return pf_error_set(err, PF_ERR_INVALID, path, s->by_sample ? 0 : s->line[i],
                          "pressure %g mmHg%s is beyond +-%g mmHg: a wrong unit or scale",
                          s->p_mmhg[i], s->by_sample ? " (a sample)" : "", MAX_ABS_P_MMHG);
  if (1.0 / dt < MIN_RATE_HZ)
    return pf_error_set(err, PF_ERR_INVALID, path, 0,
                        "sampling step %g s (%g Hz) is too slow to resolve a pulse (at "
                        "least %g Hz); is the time column in seconds (time_s, time_ms)?",
                        dt, 1.0 / dt, MIN_RATE_HZ);
  return PF_OK;
}

/* Validates s into a uniform, windowed recording. */
static enum pf_status validate(const char *path, const struct pf_series *s,
                               const struct pf_read_opts *o,
                               struct pf_recording **out,
                               struct pf_input_report *rep, struct pf_error *err) {
  if (s->n < 2)
    return pf_error_set(err, PF_ERR_INVALID, path, 0,
                        "only %zu sample(s): fewer samples than one beat", s->n);
  double dt = 0;
  int resample = 0;
  if (s->t_s == NULL) {
    double rate = o->rate_hz > 0 ? o->rate_hz : s->rate_hz;
    if (!(rate > 0))
      return pf_error_set(err, PF_ERR_INVALID, path, 0,
                          "no time column: give the sampling rate with --rate HZ");
    dt = 1.0 / rate;
  } else {
    enum pf_status st = check_times(path, s, &dt, err);
    if (st != PF_OK) return st;
    size_t worst;
    double tol = o->jitter_tol > 0 ? o->jitter_tol : PF_JITTER_TOL_DEFAULT;
    double j = jitter_of(s, dt, &worst);
    if (rep) rep->jitter_max = j;
    if (j > tol)
      return pf_error_set(err, PF_ERR_INVALID, path,
                          s->by_sample ? 0 : s->line[worst],
                          "non-uniform sampling: step %.6g s, median step %.6g s "
                          "(%.1f %%, tolerance %.1f %%)",
                          s->t_s[worst] - s->t_s[worst - 1], dt, 100 * j, 100 * tol);
    resample = j > 1e-3;
  }
  size_t i0, i1;
  enum pf_status st = check_range(path, s, dt, err);
  if (st == PF_OK) st = window_of(path, s, dt, o, &i0, &i1, err);
  if (st == PF_OK) st = to_uniform(s, i0, i1, dt, resample, out);
  if (st == PF_ERR_NOMEM) return pf_error_set(err, st, path, 0, "out of memory");
  if (st != PF_OK) return st;
  if (resample)
    pf_report_warn(rep, PF_WARN_RESAMPLED,
                   "timing jitter up to %.2f %% of the step: resampled to a "
                   "uniform %.6g Hz grid", 100 * rep->jitter_max, 1.0 / dt);
  if (rep) rep->resampled = resample;
  check_plausible(*out, rep);
  return PF_OK;
}

/* Reads path with the reader of format f into s. */
static enum pf_status read_series(const char *path, enum pf_input_format f,
                                  const struct pf_read_opts *o, struct pf_series *s,
                                  struct pf_input_report *rep, struct pf_error *err) {
  switch (f) {
    case PF_FMT_CSV: return pf_read_csv_series(path, o, s, rep, err);
    case PF_FMT_SPHYGMOCOR_PWA: return pf_read_pwa_series(path, o, s, rep, err);
    case PF_FMT_WFDB: return pf_read_wfdb_series(path, o, s, rep, err);
    case PF_FMT_SPHYGMOCOR_SUMMARY:
      return pf_error_set(err, PF_ERR_INVALID, path, 0,
                          "a SphygmoCor summary export holds no waveform (use "
                          "`pulsefit inspect` to list its rows)");
    case PF_FMT_AUTO: break;
  }
  return pf_error_set(err, PF_ERR_INTERNAL, path, 0, "no reader for the format");
}

static enum pf_status recording_read(const char *path, const struct pf_read_opts *opts,
                                     struct pf_recording **out,
                                     struct pf_input_report *rep, struct pf_error *err);

enum pf_status pf_recording_read(const char *path, const struct pf_read_opts *opts,
                                 struct pf_recording **out,
                                 struct pf_input_report *rep, struct pf_error *err) {
  struct stat sb;
  int pipe_like = stat(path, &sb) == 0 && (S_ISFIFO(sb.st_mode) || S_ISCHR(sb.st_mode)) &&
                  !ends_with_ci(path, ".hea") && !ends_with_ci(path, ".dat");
  if (!pipe_like) return recording_read(path, opts, out, rep, err);
  *out = NULL;
  char tmp[4096];
  enum pf_status st = pf_spool_stream(path, tmp, sizeof tmp, err);
  if (st == PF_OK) {
    st = recording_read(tmp, opts, out, rep, err);
    if (st != PF_OK && err != NULL && strcmp(err->file, tmp) == 0)
      snprintf(err->file, sizeof err->file, "%s", path); /* messages name the input */
  }
  if (tmp[0] != '\0') unlink(tmp);
  return st;
}

static enum pf_status recording_read(const char *path, const struct pf_read_opts *opts,
                                     struct pf_recording **out,
                                     struct pf_input_report *rep, struct pf_error *err) {
  struct pf_read_opts o0;
  pf_read_opts_init(&o0);
  const struct pf_read_opts *o = opts ? opts : &o0;
  struct pf_input_report rep0;
  if (rep == NULL) rep = &rep0;
  memset(rep, 0, sizeof *rep);
  *out = NULL;
  enum pf_input_format f = o->format;
  enum pf_status st = f == PF_FMT_AUTO ? pf_input_detect(path, &f, err) : PF_OK;
  if (st != PF_OK) return st;
  rep->format = f;
  struct pf_series s = {0};
  st = read_series(path, f, o, &s, rep, err);
  if (st == PF_OK) {
    snprintf(rep->signal, sizeof rep->signal, "%s", s.signal);
    st = validate(path, &s, o, out, rep, err);
  }
  if (st == PF_OK) {
    rep->rate_hz = (*out)->rate_hz;
    rep->n_samples = (*out)->n;
    rep->duration_s = (double)(*out)->n / (*out)->rate_hz;
    int one = s.single_beat || (o != NULL && o->one_beat);
    rep->continuous = !one;
    (*out)->single_beat = one;
  }
  pf_series_clear(&s);
  return st;
}

/* Signal names that are not systemic arterial pressure. */
static int non_systemic_name(const char *name) {
  static const char *const names[] = {"PAP", "PA", "CVP", "RAP", "LAP", "ICP",
                                      "UAP", "RVP", "PCWP", "PAWP"};
  for (size_t i = 0; i < sizeof names / sizeof names[0]; i++)
    if (pf_streq_ci(name, names[i])) return 1;
  return 0;
}

/* Warns when the beat does not look like systemic arterial pressure: a
 * pulmonary/venous signal name, or a mean below 30 mmHg (PAP ~ 15, the
 * most hypotensive systemic records ~ 35). */
static void check_systemic(const struct pf_beat *b, struct pf_input_report *rep) {
  struct pf_indices ix;
  if (pf_indices_compute(b, &ix, NULL) != PF_OK) return;
  if (non_systemic_name(rep->signal))
    pf_report_warn(rep, PF_WARN_NOT_SYSTEMIC,
                   "signal '%s' is not a systemic arterial pressure", rep->signal);
  else if (ix.map_mmhg < 30)
    pf_report_warn(rep, PF_WARN_NOT_SYSTEMIC,
                   "not a systemic arterial pressure? mean %.1f mmHg (%.0f/%.0f "
                   "mmHg) is below 30 mmHg: pulmonary or venous?",
                   ix.map_mmhg, ix.sbp_mmhg, ix.dbp_mmhg);
}

enum pf_status pf_beat_read(const char *path, const struct pf_read_opts *opts,
                            struct pf_beat **out, struct pf_input_report *rep,
                            struct pf_error *err) {
  struct pf_input_report rep0;
  if (rep == NULL) rep = &rep0;
  struct pf_recording *r = NULL;
  *out = NULL;
  enum pf_status st = pf_recording_read(path, opts, &r, rep, err);
  if (st == PF_OK) {
    st = pf_beat_from_recording(r, out, rep, err);
    if (st != PF_OK && err != NULL && err->file[0] == '\0')
      snprintf(err->file, sizeof err->file, "%s", path);
  }
  if (st == PF_OK) check_systemic(*out, rep);
  pf_recording_free(r);
  return st;
}

void pf_beat_print_csv(const struct pf_beat *beat, FILE *f) {
  pf_csv_put_text(f, "time_s", 1);
  pf_csv_put_text(f, "pressure_mmHg", 0);
  pf_csv_end_row(f);
  for (size_t i = 0; i < beat->n; i++) {
    pf_csv_put_number(f, beat->t_s[i], 1);
    pf_csv_put_number(f, beat->p_mmhg[i], 0);
    pf_csv_end_row(f);
  }
}

enum pf_status pf_beat_write_csv(const struct pf_beat *beat, const char *path,
                                 struct pf_error *err) {
  struct pf_out o = {0};
  enum pf_status st = pf_out_open(&o, path, err);
  if (st != PF_OK) return st;
  pf_beat_print_csv(beat, o.f);
  return pf_out_commit(&o, err);
}
