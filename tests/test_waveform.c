/* test_waveform.c: the input layer (waveform.h, indices.h, csvio.h): every
 * format read from small files of our own, the shared PhysioNet and PWDB
 * data, beat detection and averaging, PCHIP, indices on synthetic beats
 * whose P1, P2, notch and MAP are known by construction, and every
 * bad-input error through the CLI (exit code, message, no output). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "helpers.h"
#include "io/csvio.h"
#include "pulsefit/indices.h"
#include "pulsefit/waveform.h"

#define MIMIC "/datasets/raw/physionet-mimicdb/"
#define PWDB "/datasets/raw/pwdb-sample/"

/* A shared-data path. */
static const char *shared(const char *rel) {
  static char buf[4][1024];
  static int slot;
  char *b = buf[slot++ % 4];
  snprintf(b, 1024, "%s%s", pf_test_shared_dir(), rel);
  return b;
}

/* Reads path as a recording with default options; fails on error. */
static struct pf_recording *read_rec(const char *path, const struct pf_read_opts *o,
                                     struct pf_input_report *rep) {
  struct pf_recording *r = NULL;
  struct pf_error err = {0};
  enum pf_status st = pf_recording_read(path, o, &r, rep, &err);
  if (st != PF_OK) print_error("%s: %s (line %ld)\n", path, err.msg, err.line);
  assert_int_equal(st, PF_OK);
  return r;
}

/* A synthetic pulse (DBP + three Gaussians) as text "t,p" rows. */
static double gauss(double t, double c, double w) {
  return exp(-0.5 * (t - c) * (t - c) / (w * w));
}
static double pulse(double t) {
  double u = fmod(t, 0.8);
  return 80 + 30 * gauss(u, 0.15, 0.05) + 10 * gauss(u, 0.42, 0.05);
}

/* ---- generic CSV ---------------------------------------------------- */

static void test_csv_comma_header_reads_time_and_pressure(void **state) {
  (void)state;
  const char *p = pf_test_write_temp("time_s,pressure_mmHg\n0,80\n0.01,81\n0.02,83.5\n", ".csv");
  struct pf_input_report rep;
  struct pf_recording *r = read_rec(p, NULL, &rep);
  assert_int_equal(rep.format, PF_FMT_CSV);
  assert_int_equal(r->n, 3);
  assert_close(r->rate_hz, 100, 1e-9);
  assert_close(r->p_mmhg[2], 83.5, 1e-12);
  assert_string_equal(rep.signal, "pressure_mmHg");
  pf_recording_free(r);
}

static void test_csv_semicolon_decimal_comma_and_units_in_names(void **state) {
  (void)state;
  /* 1 kPa = 7.50062 mmHg (1000 Pa / 133.322387415 Pa per mmHg) */
  const char *p = pf_test_write_temp("Time (ms);P [kPa]\n0;10,0\n8;10,5\n16;11\n", ".csv");
  struct pf_recording *r = read_rec(p, NULL, NULL);
  assert_close(r->rate_hz, 125, 1e-9);
  assert_close(r->p_mmhg[0], 10 * 1000 / 133.322387415, 1e-12);
  assert_close(r->p_mmhg[1], 10.5 * 1000 / 133.322387415, 1e-12);
  pf_recording_free(r);
}

/* A word after a pressure name that is no unit is a name, read in mmHg as
 * before (real exports name sites and channels so); a spaced unit counts
 * ("mm Hg", "cm H2O"); a unit the column does not take is refused
 * (tests/bad-inputs/csv-unit-*.csv). */
static void test_csv_name_words_are_not_units(void **state) {
  (void)state;
  const char *names[] = {"time_s,pressure_aortic", "t,p_carotid", "t,P (radial)",
                         "t,Pressure (mm Hg)", "time (sec),ABP_femoral"};
  for (size_t i = 0; i < sizeof names / sizeof names[0]; i++) {
    char text[128];
    snprintf(text, sizeof text, "%s\n0,80\n0.01,81\n0.02,83.5\n", names[i]);
    struct pf_recording *r = read_rec(pf_test_write_temp(text, ".csv"), NULL, NULL);
    assert_close(r->rate_hz, 100, 1e-9);
    assert_close(r->p_mmhg[2], 83.5, 1e-12);
    pf_recording_free(r);
  }
  struct pf_recording *r =
      read_rec(pf_test_write_temp("t,P [cm H2O]\n0,100\n0.5,110\n1.0,120\n", ".csv"), NULL, NULL);
  assert_close(r->p_mmhg[0], 100 * 98.0665 / 133.322387415, 1e-12);
  pf_recording_free(r);
  const char *bad[] = {"t,pressure_cm", "time_min,p", "t,P (bar)"};
  for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
    char text[128];
    snprintf(text, sizeof text, "%s\n0,80\n0.01,81\n0.02,83.5\n", bad[i]);
    struct pf_error err = {0};
    struct pf_recording *b = NULL;
    assert_int_equal(pf_recording_read(pf_test_write_temp(text, ".csv"), NULL, &b, NULL, &err),
                     PF_ERR_INVALID);
    assert_non_null(strstr(err.msg, "unknown"));
    assert_null(b);
  }
}

static void test_csv_tab_headerless_two_columns_are_t_and_p(void **state) {
  (void)state;
  const char *p = pf_test_write_temp("0\t70\n0.004\t71\n0.008\t72\n", ".txt");
  struct pf_input_report rep;
  struct pf_recording *r = read_rec(p, NULL, &rep);
  assert_close(r->rate_hz, 250, 1e-9);
  assert_close(r->p_mmhg[2], 72, 1e-12);
  assert_true(rep.warnings & PF_WARN_NO_UNIT);
  pf_recording_free(r);
}

static void test_csv_one_column_uses_rate(void **state) {
  (void)state;
  const char *p = pf_test_write_temp("ABP\n70\n71\n72\n73\n", ".csv");
  struct pf_read_opts o;
  pf_read_opts_init(&o);
  o.rate_hz = 128;
  struct pf_recording *r = read_rec(p, &o, NULL);
  assert_int_equal(r->n, 4);
  assert_close(r->rate_hz, 128, 1e-12);
  pf_recording_free(r);
}

static void test_csv_column_overrides_and_cmh2o_pa(void **state) {
  (void)state;
  /* 1 cmH2O = 98.0665 Pa; 1 mmHg = 133.322387415 Pa (units.c) */
  const char *p = pf_test_write_temp(
      "sample,clock,ref_cmH2O,art_Pa\n1,0,100,13332.2387415\n2,0.5,110,13000\n"
      "3,1.0,120,12000\n", ".csv");
  struct pf_read_opts o;
  pf_read_opts_init(&o);
  o.time_col = "clock";
  o.pressure_col = "3";
  struct pf_recording *r = read_rec(p, &o, NULL);
  assert_close(r->p_mmhg[0], 100 * 98.0665 / 133.322387415, 1e-12);
  o.pressure_col = "art_Pa";
  pf_recording_free(r);
  r = read_rec(p, &o, NULL);
  assert_close(r->p_mmhg[0], 100, 1e-12);
  assert_close(r->rate_hz, 2, 1e-12);
  pf_recording_free(r);
}

static void test_csv_small_jitter_is_resampled_and_reported(void **state) {
  (void)state;
  char text[8192] = "t,p\n";
  for (int i = 0; i < 100; i++) {
    char row[64];
    double t = i * 0.01 + (i % 3 == 1 ? 0.0002 : 0);
    snprintf(row, sizeof row, "%.6f,%.6f\n", t, 80 + 10 * sin(t));
    strcat(text, row);
  }
  struct pf_input_report rep;
  struct pf_recording *r = read_rec(pf_test_write_temp(text, ".csv"), NULL, &rep);
  assert_true(rep.resampled);
  assert_true(rep.warnings & PF_WARN_RESAMPLED);
  assert_close(r->rate_hz, 100, 1e-9);
  /* on the grid, the value is that of the smooth signal to PCHIP accuracy */
  assert_near(r->p_mmhg[40], 80 + 10 * sin(0.40), 2e-4);
  pf_recording_free(r);
}

static void test_csv_window_from_to(void **state) {
  (void)state;
  struct pf_read_opts o;
  pf_read_opts_init(&o);
  o.from_s = 2;
  o.to_s = 4;
  struct pf_recording *r = read_rec(shared(MIMIC "041s01_ABP.csv"), &o, NULL);
  assert_int_equal(r->n, 251); /* 2.000 .. 4.000 s at 125 Hz, inclusive */
  assert_close(r->t0_s, 2, 1e-9);
  pf_recording_free(r);
}

/* Rows seen by the csvio callback. */
struct rows {
  long line[4]; /* line of each row */
  size_t n;     /* rows */
};

static enum pf_status row_cb(void *u, long line, size_t n, const char *const *f,
                             struct pf_error *e) {
  (void)e;
  struct rows *r = u;
  if (r->n == 1) {
    assert_int_equal(n, 2);
    assert_string_equal(f[0], "x,1");
  }
  if (r->n < 4) r->line[r->n++] = line;
  return PF_OK;
}

static void test_csv_reader_reports_line_numbers(void **state) {
  (void)state;
  /* the streaming reader, straight: rows and their lines, '#' skipped */
  const char *p = pf_test_write_temp("# comment\na,b\n\n\"x,1\",2\n", ".csv");
  struct rows rows = {{0}, 0};
  struct pf_error err;
  assert_int_equal(pf_csv_read(p, ',', 1, row_cb, &rows, &err), PF_OK);
  assert_int_equal(rows.n, 2);
  assert_int_equal(rows.line[0], 2);
  assert_int_equal(rows.line[1], 4);
}

/* ---- WFDB ----------------------------------------------------------- */

/* Compares signal `sig` of a record with a derived CSV, sample for sample
 * (the CSVs carry 4 decimals: |diff| <= 5e-5). Source: the shared README,
 * checked there against PhysioNet's rdsamp. */
static void compare_with_csv(const char *rec, const char *sig, const char *csv,
                             double to_s) {
  struct pf_read_opts o;
  pf_read_opts_init(&o);
  o.signal = sig;
  o.to_s = to_s;
  struct pf_input_report rep;
  struct pf_recording *w = read_rec(shared(rec), &o, &rep);
  assert_int_equal(rep.format, PF_FMT_WFDB);
  struct pf_recording *c = read_rec(shared(csv), NULL, NULL);
  size_t n = c->n < w->n ? c->n : w->n;
  assert_true(n + 1 >= c->n);
  assert_close(w->rate_hz, 125, 1e-12);
  for (size_t i = 0; i < n; i++) {
    if (fabs(w->p_mmhg[i] - c->p_mmhg[i]) > 5.01e-5)
      print_error("sample %zu: %.6f vs %.6f\n", i + 1, w->p_mmhg[i], c->p_mmhg[i]);
    assert_near(w->p_mmhg[i], c->p_mmhg[i], 5.01e-5);
  }
  pf_recording_free(w);
  pf_recording_free(c);
}

static void test_wfdb_041_abp_and_pap_match_derived_csv(void **state) {
  (void)state;
  compare_with_csv(MIMIC "041s01.hea", "ABP", MIMIC "041s01_ABP.csv", 0);
  compare_with_csv(MIMIC "041s01", "PAP", MIMIC "041s01_PAP.csv", 0);
  compare_with_csv(MIMIC "041s02.dat", "ABP", MIMIC "041s02_ABP.csv", 0);
}

static void test_wfdb_037_abp_matches_derived_csv(void **state) {
  (void)state;
  /* the CSV holds 0-10 s: rows up to t = 9.992 s */
  compare_with_csv(MIMIC "03700181", "ABP", MIMIC "03700181_ABP_0-10s.csv", 9.995);
}

/* Writes a small record with formats 16 (2 samples a frame) and 80. */
static const char *write_record(void) {
  const char *dir = pf_test_temp_dir();
  static char hea[256];
  char dat[256];
  snprintf(hea, sizeof hea, "%s/rec.hea", dir);
  snprintf(dat, sizeof dat, "%s/rec.dat", dir);
  FILE *f = fopen(hea, "w");
  fprintf(f, "rec 2 50 400\n"
             "rec.dat 16x2 100(-1000)/mmHg 16 0 0 0 0 ART\n"
             "rec.dat 16 10/kPa 16 0 0 0 0 CVP\n");
  fclose(f);
  f = fopen(dat, "wb");
  for (int fr = 0; fr < 400; fr++) {
    for (int m = 0; m < 2; m++) {
      double t = (2 * fr + m) / 100.0;
      int d = (int)lround(100 * (pulse(t)) - 1000);
      fputc(d & 0xFF, f);
      fputc((d >> 8) & 0xFF, f);
    }
    fputc(50, f);
    fputc(0, f);
  }
  fclose(f);
  snprintf(dat, sizeof dat, "%s/rec80.hea", dir);
  f = fopen(dat, "w");
  fprintf(f, "rec80 1 100 3\nrec80.dat 80 1(10)/mmHg 8 0 0 0 0 ABP\n");
  fclose(f);
  snprintf(dat, sizeof dat, "%s/rec80.dat", dir);
  f = fopen(dat, "wb");
  fputc(128 + 90, f); /* offset binary: digital 90 -> (90 - 10)/1 = 80 */
  fputc(128 + 0, f);  /* digital 0 -> -10 */
  fputc(128 - 20, f); /* digital -20 -> -30 */
  fclose(f);
  return hea;
}

static void test_wfdb_format_16_multifrequency_and_80(void **state) {
  (void)state;
  const char *hea = write_record();
  struct pf_input_report rep;
  struct pf_recording *r = read_rec(hea, NULL, &rep);
  assert_string_equal(rep.signal, "ART");
  assert_int_equal(r->n, 800);
  assert_close(r->rate_hz, 100, 1e-12);
  for (int i = 0; i < 800; i += 37) /* (digital + 1000)/100, digital rounded */
    assert_near(r->p_mmhg[i], pulse(i / 100.0), 0.005 + 1e-9);
  pf_recording_free(r);
  struct pf_read_opts o;
  pf_read_opts_init(&o);
  o.signal = "CVP";
  r = read_rec(hea, &o, NULL);
  assert_int_equal(r->n, 400);
  assert_close(r->p_mmhg[0], 5 * 1000 / 133.322387415, 1e-12); /* 50/10 kPa */
  pf_recording_free(r);
  char p80[300];
  snprintf(p80, sizeof p80, "%.*s80.hea", (int)(strlen(hea) - 4), hea);
  o.signal = NULL;
  struct pf_read_opts o2;
  pf_read_opts_init(&o2);
  o2.format = PF_FMT_WFDB;
  r = read_rec(p80, &o2, NULL);
  assert_close(r->p_mmhg[0], 80, 1e-12);
  assert_close(r->p_mmhg[1], -10, 1e-12);
  assert_close(r->p_mmhg[2], -30, 1e-12);
  pf_recording_free(r);
}

/* ---- beats on shared data ------------------------------------------- */

static struct pf_beat *read_beat(const char *path, const char *sig,
                                 struct pf_input_report *rep) {
  struct pf_read_opts o;
  pf_read_opts_init(&o);
  o.signal = sig;
  struct pf_beat *b = NULL;
  struct pf_error err = {0};
  enum pf_status st = pf_beat_read(path, &o, &b, rep, &err);
  if (st != PF_OK) print_error("%s: %s\n", path, err.msg);
  assert_int_equal(st, PF_OK);
  return b;
}

static void test_record_041_hr_about_96(void **state) {
  (void)state;
  /* HR ~ 96/min, ~13 beats in 8 s: the shared README */
  const char *recs[] = {MIMIC "041s01.hea", MIMIC "041s02.hea", MIMIC "041s01_ABP.csv"};
  for (int i = 0; i < 3; i++) {
    struct pf_input_report rep;
    struct pf_beat *b = read_beat(shared(recs[i]), NULL, &rep);
    struct pf_indices ix;
    pf_indices_compute(b, &ix, NULL);
    assert_near(ix.hr_bpm, 96, 3);
    assert_in_range(rep.beats_found, 10, 14);
    assert_true(rep.beats_used >= rep.beats_found - 1);
    assert_near(ix.sbp_mmhg, 85, 4);
    assert_near(ix.dbp_mmhg, 41, 4);
    assert_false(rep.warnings & PF_WARN_NOT_SYSTEMIC);
    pf_beat_free(b);
  }
}

static void test_record_037_hr_about_123(void **state) {
  (void)state;
  /* HR ~ 123/min, ~50/29 mmHg, ~20 beats in 10 s: the shared README */
  struct pf_input_report rep;
  struct pf_beat *b = read_beat(shared(MIMIC "03700181_ABP_0-10s.csv"), NULL, &rep);
  struct pf_indices ix;
  pf_indices_compute(b, &ix, NULL);
  assert_near(ix.hr_bpm, 123, 3);
  assert_in_range(rep.beats_found, 17, 22);
  assert_near(ix.sbp_mmhg, 50, 4);
  assert_near(ix.dbp_mmhg, 29, 3);
  assert_false(rep.warnings & PF_WARN_NOT_SYSTEMIC);
  pf_beat_free(b);
  /* the whole 600 s: ~1230 beats at 123/min */
  b = read_beat(shared(MIMIC "03700181.hea"), "ABP", &rep);
  pf_indices_compute(b, &ix, NULL);
  assert_near(ix.hr_bpm, 123, 3);
  assert_in_range(rep.beats_found, 1150, 1300);
  pf_beat_free(b);
}

static void test_pap_is_flagged_not_systemic(void **state) {
  (void)state;
  struct pf_input_report rep;
  struct pf_beat *b = read_beat(shared(MIMIC "041s01_PAP.csv"), NULL, &rep);
  assert_true(rep.warnings & PF_WARN_NOT_SYSTEMIC);
  pf_beat_free(b);
  b = read_beat(shared(MIMIC "041s01.hea"), "PAP", &rep);
  assert_true(rep.warnings & PF_WARN_NOT_SYSTEMIC);
  pf_beat_free(b);
}

/* hr [bpm] of a subject from pwdb_model_configs_sample_subjects.csv. */
static double pwdb_hr(int subject) {
  char *text = pf_test_read_file(shared(PWDB "pwdb_model_configs_sample_subjects.csv"));
  assert_non_null(text);
  double hr = NAN;
  for (char *l = strchr(text, '\n'); l && *l; l = strchr(l, '\n')) {
    l++;
    char *end;
    if (strtol(l, &end, 10) == subject && *end == ',') {
      /* columns: Subject, base, base_age, age, hr, ... */
      for (int c = 0; c < 3; c++) end = strchr(end + 1, ',');
      hr = strtod(end + 1, NULL);
      break;
    }
  }
  free(text);
  return hr;
}

static void test_pwdb_beat_length_is_60_over_hr(void **state) {
  (void)state;
  const int subj[] = {244, 327, 440, 762, 922, 932, 1096, 1469, 1518, 1698};
  for (int i = 0; i < 10; i++) {
    char rel[256];
    snprintf(rel, sizeof rel, PWDB "per_subject/PWs_AorticRoot_P_sample_subj%04d.csv",
             subj[i]);
    struct pf_input_report rep;
    struct pf_beat *b = read_beat(shared(rel), NULL, &rep);
    double hr = pwdb_hr(subj[i]);
    assert_false(isnan(hr));
    /* README: beat length equals 60/HR of the configs row to within 2 ms */
    assert_near(b->period_s, 60 / hr, 0.002 + 1e-9);
    assert_false(rep.continuous);
    pf_beat_free(b);
  }
}

/* ---- PCHIP and resampling ------------------------------------------- */

static void test_pchip_matches_scipy(void **state) {
  (void)state;
  const double y[8] = {80, 82, 95, 110, 104, 100, 92, 91};
  struct pf_beat *b = pf_beat_alloc(8, 1.0);
  memcpy(b->p_mmhg, y, sizeof y);
  /* scipy.interpolate.PchipInterpolator(arange(8), y), scipy 1.10 */
  const double q[7] = {0.3, 1.5, 2.25, 3.5, 4.75, 6.6, 6.95};
  const double want[7] = {80.2136, 87.1922619047619, 99.30245535714286,
                          107.60000000000001, 101.15, 91.18133333333334,
                          91.00302777777777};
  double got[7];
  pf_beat_eval(b, q, 7, got);
  for (int i = 0; i < 7; i++) assert_close(got[i], want[i], 1e-12);
  for (int i = 0; i < 8; i++) assert_close(pf_beat_eval1(b, i), y[i], 1e-15);
  assert_close(pf_beat_eval1(b, -1), 80, 1e-15);
  assert_close(pf_beat_eval1(b, 9), 91, 1e-15);
  pf_beat_free(b);
}

static void test_resample_keeps_period_and_shape(void **state) {
  (void)state;
  struct pf_beat *b = pf_beat_alloc(400, 500), *r = NULL;
  for (size_t i = 0; i < b->n; i++) b->p_mmhg[i] = pulse(b->t_s[i]);
  assert_int_equal(pf_beat_resample(b, 128, &r), PF_OK);
  assert_int_equal(r->n, 102); /* round(0.8 s * 128 Hz) */
  for (size_t i = 0; i < r->n; i++) assert_near(r->p_mmhg[i], pulse(r->t_s[i]), 5e-3);
  pf_beat_free(r);
  assert_int_equal(pf_beat_resample(b, 0, &r), PF_ERR_INVALID);
  assert_null(r);
  pf_beat_free(b);
  pf_beat_free(NULL);
  pf_recording_free(NULL);
}

/* ---- indices on synthetic beats ------------------------------------- */

/* A beat of three Gaussian waves: forward (a1, c1, w1), reflected (a2, c2,
 * w2) and dicrotic (a3, c3, w3) on 70 mmHg, period T. */
struct waves { double a[3], c[3], w[3], T; };

static double wv(const struct waves *W, double t, int deriv) {
  double s = deriv ? 0 : 70;
  for (int k = 0; k < 3; k++) {
    double g = W->a[k] * gauss(t, W->c[k], W->w[k]);
    double x = (t - W->c[k]) / (W->w[k] * W->w[k]);
    double u = (t - W->c[k]) / W->w[k], iw = 1 / W->w[k]; /* Hermite: g^(n) = (-1/w)^n He_n(u) g */
    s += deriv == 0   ? g
         : deriv == 1 ? -x * g
         : deriv == 2 ? (x * x - 1 / (W->w[k] * W->w[k])) * g
         : deriv == 3 ? -iw * iw * iw * (u * u * u - 3 * u) * g
                      : iw * iw * iw * iw * (u * u * u * u - 6 * u * u + 3) * g;
  }
  return s;
}

static struct pf_beat *sample_waves(const struct waves *W, double rate) {
  struct pf_beat *b = pf_beat_alloc((size_t)lround(W->T * rate), rate);
  for (size_t i = 0; i < b->n; i++) b->p_mmhg[i] = wv(W, b->t_s[i], 0);
  return b;
}

/* Where derivative `d` of the analytic beat changes sign from s to -s in
 * [a, b], by a 1 us scan: the known-by-construction feature times. */
static double crossing(const struct waves *W, int d, double a, double b, int s) {
  for (double t = a; t < b; t += 1e-6)
    if (s * wv(W, t, d) > 0 && s * wv(W, t + 1e-6, d) <= 0) return t;
  return NAN;
}

/* Exact mean of the beat over [0, T] (Gaussian integrals by erf). */
static double exact_map(const struct waves *W, double T) {
  double s = 70 * T;
  for (int k = 0; k < 3; k++)
    s += W->a[k] * W->w[k] * sqrt(M_PI / 2) *
         (erf((T - W->c[k]) / (W->w[k] * sqrt(2))) + erf(W->c[k] / (W->w[k] * sqrt(2))));
  return s / T;
}

static void test_indices_type_a_shoulder_then_peak(void **state) {
  (void)state;
  /* forward wave, then a larger late reflection: P1 is a shoulder on the
   * upstroke (dP/dt minimum, d2P = 0), P2 the maximum, AIx > 0 */
  struct waves W = {{20, 30, 8}, {0.10, 0.22, 0.42}, {0.045, 0.06, 0.04}, 0.8};
  struct pf_beat *b = sample_waves(&W, 128);
  struct pf_indices ix;
  assert_int_equal(pf_indices_compute(b, &ix, NULL), PF_OK);
  double t_up = crossing(&W, 2, 0.01, 0.2, +1);      /* max dP/dt */
  double t_sh = crossing(&W, 2, t_up + 1e-3, 0.3, -1); /* dP/dt minimum: the shoulder */
  double t1 = crossing(&W, 4, t_up + 1e-3, t_sh, +1); /* its knee, d3P/dt3 maximum
                                                         (SphygmoCor's T1) */
  double t2 = crossing(&W, 1, t_sh + 1e-3, 0.4, +1);  /* the peak */
  double tn = crossing(&W, 1, t2 + 1e-3, 0.6, -1);    /* notch: P minimum */
  double ted = crossing(&W, 3, tn - 0.0625, tn, +1);  /* incisura: d2P/dt2 maximum */
  /* the knee through the +-23 ms least-squares smoothing: within 1.5 samples */
  assert_near(ix.t1_s, t1, 1.5 / 128);
  assert_near(ix.p1_mmhg, wv(&W, t1, 0), 0.3);
  assert_near(ix.t2_s, t2, 0.5 / 128);
  assert_near(ix.p2_mmhg, wv(&W, t2, 0), 0.05);
  assert_near(ix.t_notch_s, tn, 0.5 / 128);
  assert_near(ix.p_notch_mmhg, wv(&W, tn, 0), 0.05);
  assert_true(ted < tn - 0.5 / 128); /* ED ends before the notch minimum */
  assert_near(ix.ed_s, ted, 1.5 / 128);
  /* the sampled mean is a left Riemann sum: error ~ (P(0) - P(T)) / 2n,
   * here 1.3 mmHg / 204 = 0.007 mmHg */
  assert_near(ix.map_mmhg, exact_map(&W, b->period_s), 0.01);
  assert_near(ix.hr_bpm, 60 / b->period_s, 1e-9);
  assert_true(ix.aix_pct > 0);
  assert_near(ix.aix_pct, 100 * (ix.p2_mmhg - ix.p1_mmhg) / ix.pp_mmhg, 1e-9);
  assert_near(ix.aix75_pct, ix.aix_pct - 0.48 * (75 - ix.hr_bpm), 1e-9);
  assert_null(ix.missing[PF_IDX_AIX75]);
  pf_beat_free(b);
}

static void test_indices_type_c_peak_then_shoulder(void **state) {
  (void)state;
  /* a large forward wave, then a small late one on the fall: P1 is the
   * maximum, P2 a shoulder (dP/dt maximum while falling), AIx < 0 */
  struct waves W = {{30, 8, 8}, {0.12, 0.24, 0.42}, {0.045, 0.05, 0.04}, 0.8};
  struct pf_beat *b = sample_waves(&W, 128);
  struct pf_indices ix;
  pf_indices_compute(b, &ix, NULL);
  double t1 = crossing(&W, 1, 0.05, 0.2, +1);
  double t2 = crossing(&W, 2, t1 + 0.02, 0.3, +1);
  assert_near(ix.t1_s, t1, 0.5 / 128);
  assert_near(ix.p1_mmhg, wv(&W, t1, 0), 0.05);
  assert_near(ix.t2_s, t2, 0.5 / 128);
  assert_near(ix.p2_mmhg, wv(&W, t2, 0), 0.3);
  assert_true(ix.aix_pct < 0);
  pf_beat_free(b);
}

static void test_indices_missing_have_reasons(void **state) {
  (void)state;
  /* HR 120: AIx@75 is not given; a monotone decay: no notch, no P2 */
  struct waves W = {{20, 30, 8}, {0.08, 0.16, 0.30}, {0.03, 0.04, 0.03}, 0.5};
  struct pf_beat *b = sample_waves(&W, 128);
  struct pf_indices ix;
  pf_indices_compute(b, &ix, NULL);
  assert_near(ix.hr_bpm, 120, 1e-9);
  assert_true(isnan(ix.aix75_pct));
  assert_non_null(strstr(ix.missing[PF_IDX_AIX75], "40-110"));
  pf_beat_free(b);
  b = pf_beat_alloc(100, 100);
  for (size_t i = 0; i < b->n; i++) b->p_mmhg[i] = 80 + 40 * exp(-b->t_s[i] / 0.3);
  pf_indices_compute(b, &ix, NULL);
  assert_true(isnan(ix.t_notch_s));
  assert_non_null(ix.missing[PF_IDX_T_NOTCH]);
  assert_non_null(ix.missing[PF_IDX_ED]);
  assert_true(isnan(ix.p2_mmhg));
  assert_non_null(ix.missing[PF_IDX_AIX]);
  assert_near(ix.sbp_mmhg, 120, 1e-12);
  pf_beat_free(b);
}

/* ---- continuous synthetic recording ---------------------------------- */

static void test_ectopic_beat_is_rejected(void **state) {
  (void)state;
  /* 12 beats of 0.8 s at 200 Hz, one of them cut to 0.4 s (premature) */
  struct pf_recording *r = pf_recording_alloc(2000, 200);
  size_t n = 0;
  for (int k = 0; k < 12 && n < 2000; k++) {
    double T = k == 6 ? 0.4 : 0.8;
    for (double t = 0; t < T - 1e-9 && n < 2000; t += 0.005)
      r->p_mmhg[n++] = pulse(t);
  }
  r->n = n;
  struct pf_beat *b = NULL;
  struct pf_input_report rep;
  memset(&rep, 0, sizeof rep);
  assert_int_equal(pf_beat_from_recording(r, &b, &rep, NULL), PF_OK);
  assert_true(rep.beats_rejected >= 1);
  assert_true(rep.warnings & PF_WARN_REJECTED);
  assert_near(b->period_s, 0.8, 0.006);
  assert_near(rep.period_mean_s, 0.8, 0.006);
  /* the average of identical beats is the beat (foot-aligned) */
  struct pf_indices ix;
  pf_indices_compute(b, &ix, NULL);
  assert_near(ix.sbp_mmhg, 110, 0.2);
  pf_beat_free(b);
  pf_recording_free(r);
}

/* ---- bad input through the CLI ---------------------------------------- */

/* Runs inspect on text; expects exit 3, a message with "FILE:LINE" (or
 * `where`) and `needle`, and no --beat-out file. */
static void expect_bad(const char *text, const char *suffix, const char *extra,
                       const char *where, const char *needle) {
  const char *p = pf_test_write_temp(text, suffix);
  char out[128], loc[1200];
  snprintf(out, sizeof out, "%s/beat.csv", pf_test_temp_dir());
  struct pf_run r = extra ? pf_run_cli("inspect", p, "--beat-out", out, extra, NULL)
                          : pf_run_cli("inspect", p, "--beat-out", out, NULL);
  snprintf(loc, sizeof loc, "%s%s", p, where);
  if (r.status != 3 || !strstr(r.err, loc) || !strstr(r.err, needle))
    print_error("status %d, stderr: %s (want '%s' and '%s')\n", r.status, r.err, loc, needle);
  assert_int_equal(r.status, 3);
  assert_non_null(strstr(r.err, "pulsefit: error: "));
  assert_non_null(strstr(r.err, loc));
  assert_non_null(strstr(r.err, needle));
  assert_false(pf_test_exists(out));
  pf_run_free(&r);
}

static void test_bad_input_errors_name_file_and_line(void **state) {
  (void)state;
  expect_bad("t,p\n0,80\n0.01,81\n0.005,82\n", ".csv", NULL, ":4:", "not increasing");
  expect_bad("t,p\n0,80\n0.01,81\n0.01,82\n", ".csv", NULL, ":4:", "duplicate timestamp");
  expect_bad("t,p\n0,80\n0.01,nan\n", ".csv", NULL, ":3:", "not a finite number");
  expect_bad("t,p\n0,80\n0.01,\n", ".csv", NULL, ":3:", "empty p cell");
  expect_bad("t,p\n0,80\n0.01,abc\n", ".csv", NULL, ":3:", "'abc' is not a finite");
  expect_bad("t,p\n0,80\n0.01\n", ".csv", NULL, ":3:", "missing p cell");
  expect_bad("t,p\n0,80\n0.01,81\n0.02,82\n", ".csv", NULL, ":", "fewer samples than one beat");
  expect_bad("t,p\n0,80\n0.01,81\n0.02,82\n0.04,83\n0.05,84\n", ".csv", NULL, ":5:",
             "non-uniform sampling");
  expect_bad("p\n80\n81\n", ".csv", NULL, ":", "--rate");
  expect_bad("t,p\n\"0,80\n", ".csv", NULL, ":", "malformed CSV");
  expect_bad("t,q\n0,80\n", ".csv", "--pressure-col=zz", ":1:", "no column named 'zz'");
  expect_bad("time,mood,x\n0,ok,1\n", ".csv", NULL, ":1:", "no pressure column");
  expect_bad("t,p\n0,80\n1,81\n", ".csv", "--from=5", ":", "selects no samples");
}

static void test_bad_wfdb_errors(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir();
  char hea[256], dat[256];
  snprintf(hea, sizeof hea, "%s/r.hea", dir);
  snprintf(dat, sizeof dat, "%s/r.dat", dir);
  FILE *f = fopen(hea, "w");
  fprintf(f, "r 1 100 10\nr.dat 16 100/mmHg 16 0 0 0 0 ABP\n");
  fclose(f);
  f = fopen(dat, "wb");
  for (int i = 0; i < 6; i++) { fputc(0x40, f); fputc(0x1F, f); }
  fclose(f);
  struct pf_run r = pf_run_cli("inspect", hea, NULL);
  assert_int_equal(r.status, 3);
  assert_non_null(strstr(r.err, "r.dat: data ends at frame 7"));
  pf_run_free(&r);
  f = fopen(dat, "wb");
  for (int i = 0; i < 10; i++) { fputc(i == 4 ? 0x00 : 0x40, f); fputc(i == 4 ? 0x80 : 0x1F, f); }
  fclose(f);
  r = pf_run_cli("inspect", hea, NULL);
  assert_int_equal(r.status, 3);
  assert_non_null(strstr(r.err, "sample 5 (t = 0.040 s) of ABP is marked invalid"));
  pf_run_free(&r);
  r = pf_run_cli("inspect", hea, "--signal", "ICP", NULL);
  assert_int_equal(r.status, 3);
  assert_non_null(strstr(r.err, "no signal 'ICP' (signals: ABP"));
  pf_run_free(&r);
}

static void test_inspect_prints_table_json_and_beat_out(void **state) {
  (void)state;
  char out[128];
  snprintf(out, sizeof out, "%s/beat.csv", pf_test_temp_dir());
  struct pf_run r = pf_run_cli("inspect", shared(MIMIC "041s01.hea"), "--beat-out",
                               out, NULL);
  assert_int_equal(r.status, 0);
  assert_non_null(strstr(r.out, "format         wfdb"));
  assert_non_null(strstr(r.out, "AIx@75"));
  pf_run_free(&r);
  char *csv = pf_test_read_file(out);
  assert_non_null(csv);
  assert_true(strncmp(csv, "time_s,pressure_mmHg\n0,", 23) == 0);
  free(csv);
  struct pf_input_report rep;
  struct pf_recording *rb = read_rec(out, NULL, &rep);
  assert_close(rb->rate_hz, 125, 1e-6);
  pf_recording_free(rb);
  r = pf_run_cli("inspect", shared(MIMIC "041s01_PAP.csv"), "--format", "json", NULL);
  assert_int_equal(r.status, 0);
  assert_non_null(strstr(r.out, "\"not_systemic\":\ttrue"));
  assert_non_null(strstr(r.out, "\"hr_per_min\""));
  /* Issue 15 ("print it once"): the warning is in the report, not on
   * stderr too (this assertion was on r.err before). */
  /* (was "4 of 13 beats rejected": the PAP's secondary upstrokes are no longer beats, 11
   * found at its true 0.63 s, none rejected) */
  assert_non_null(strstr(r.out, "\"warnings\":\t[\"not a systemic arterial pressure"));
  assert_non_null(strstr(r.out, "not a systemic"));
  assert_null(strstr(r.err, "not a systemic"));
  pf_run_free(&r);
  r = pf_run_cli("inspect", "/nonexistent/x.csv", NULL);
  assert_int_equal(r.status, 3);
  assert_non_null(strstr(r.err, "/nonexistent/x.csv: cannot open"));
  pf_run_free(&r);
  r = pf_run_cli("inspect", NULL);
  assert_int_equal(r.status, 2);
  pf_run_free(&r);
}

/* ---- SphygmoCor ----------------------------------------------------- */

/* The synthetic radial pulse of datasets/README.md (same formula). */
static double radial(double t) {
  double u = fmod(t, 0.8);
  return 80 + 30 * gauss(u, 0.15, 0.05) + 10 * gauss(u, 0.42, 0.05);
}

static void test_sphygmocor_named_columns_nan_padding_9999(void **state) {
  (void)state;
  struct pf_input_report rep;
  struct pf_beat *b = read_beat("datasets/sphygmocor_named_pwa.txt", NULL, &rep);
  assert_int_equal(rep.format, PF_FMT_SPHYGMOCOR_PWA);
  assert_string_equal(rep.signal, "radial-avg");
  assert_false(rep.continuous);
  assert_int_equal(b->n, 102); /* NaN padding trimmed */
  assert_close(b->rate_hz, 128, 1e-12);
  for (size_t i = 0; i < b->n; i++) assert_near(b->p_mmhg[i], radial(b->t_s[i]), 0.006);
  assert_false(rep.warnings & PF_WARN_PADDING); /* the padding of an average pulse is its layout: no warning */
  pf_beat_free(b);
  /* the radial signal: 9999 at the start trimmed, 5 beats averaged */
  b = read_beat("datasets/sphygmocor_named_pwa.txt", "radial", &rep);
  assert_true(rep.continuous);
  assert_int_equal(rep.n_samples, 638);
  assert_near(b->period_s, 0.8, 0.008);
  pf_beat_free(b);
}

static void test_sphygmocor_positional_zero_padding(void **state) {
  (void)state;
  struct pf_input_report rep;
  struct pf_beat *b = read_beat("datasets/sphygmocor_positional_pwa.txt", "aortic-avg", &rep);
  assert_int_equal(rep.format, PF_FMT_SPHYGMOCOR_PWA);
  assert_int_equal(b->n, 102); /* trailing zeros trimmed */
  pf_beat_free(b);
  struct pf_recording *r = NULL;
  struct pf_read_opts o;
  pf_read_opts_init(&o);
  o.signal = "radial";
  r = read_rec("datasets/sphygmocor_positional_pwa.txt", &o, &rep);
  assert_int_equal(r->n, 637); /* three 9999 at the end */
  assert_near(r->p_mmhg[10], radial(10 / 128.0), 0.006);
  pf_recording_free(r);
}

static void test_sphygmocor_bad_signal_and_inner_missing(void **state) {
  (void)state;
  expect_bad("h1\nh2\nh3\nh4\n80\t1\t2\t3\n9999\t1\t2\t3\n81\t1\t2\t3\n", "_pwa.txt",
             "--signal=radial", ":6:", "missing value");
  expect_bad("h1\nh2\nh3\nh4\n80\t1\t2\t3\n", "_pwa.txt", "--signal=brachial", ":",
             "unknown SphygmoCor signal");
  expect_bad("h1\nh2\n80\t1\nx\t1\n", "_pwa.txt", "--signal=radial", ":4:", "not a number");
}

/* The patient id and date-time of a waveform export's header: the values
 * are those written in datasets/sphygmocor_*_pwa.txt (datasets/README.md)
 * and in the small files below. */
static void test_pwa_header_names_patient_and_date_time(void **state) {
  (void)state;
  struct pf_pwa_header h;
  struct pf_error err;
  assert_int_equal(pf_pwa_header_read("datasets/sphygmocor_named_pwa.txt", &h, &err), PF_OK);
  assert_string_equal(h.patient_id, "SYN-001"); /* the field below PATIENT_ID */
  assert_string_equal(h.date_time, "2024-01-02 10:00");
  assert_int_equal(pf_pwa_header_read("datasets/sphygmocor_positional_pwa.txt", &h, &err), PF_OK);
  assert_string_equal(h.patient_id, "SYN-002"); /* "Patient<TAB>SYN-002" */
  assert_string_equal(h.date_time, "");
  const char *inl = pf_test_write_temp("export\nPatient ID: P 17\tDate= 2024-05-06 08:30\nx\n"
                                       "80\t1\t2\t3\n81\t1\t2\t3\n", "_pwa.txt");
  assert_int_equal(pf_pwa_header_read(inl, &h, &err), PF_OK);
  assert_string_equal(h.patient_id, "P 17");
  assert_string_equal(h.date_time, "2024-05-06 08:30");
  const char *none = pf_test_write_temp("h1\nh2\nPATIENT_ID\n80\t1\t2\t3\n", "_pwa.txt");
  assert_int_equal(pf_pwa_header_read(none, &h, &err), PF_OK);
  assert_string_equal(h.patient_id, ""); /* named, but no value before the data */
  assert_int_equal(pf_pwa_header_read("/nonexistent_pwa.txt", &h, &err), PF_ERR_IO);
}

static void test_summary_rows_patient_ids_and_missing(void **state) {
  (void)state;
  struct pf_summary *s = NULL;
  struct pf_error err;
  assert_int_equal(pf_summary_read("datasets/sphygmocor_summary.txt", &s, &err), PF_OK);
  assert_int_equal(s->n_rows, 3);
  assert_string_equal(s->row[1].patient_id, "SYN-002");
  assert_close(s->row[1].sp_mmhg, 135, 1e-12);
  assert_close(s->row[1].dp_mmhg, 85, 1e-12);
  assert_close(s->row[1].aix75_pct, 30.6, 1e-12);
  assert_int_equal(s->row[2].line, 4);
  assert_true(isnan(s->row[2].mp_mmhg)); /* 9999 */
  assert_true(isnan(s->row[2].ed_ms));   /* empty */
  assert_string_equal(s->cell[0][0], "SYN-001");
  pf_summary_free(s);
  pf_summary_free(NULL);
  struct pf_run r = pf_run_cli("inspect", "datasets/sphygmocor_summary.txt", NULL);
  assert_int_equal(r.status, 0);
  assert_non_null(strstr(r.out, "SYN-003"));
  assert_non_null(strstr(r.out, "sphygmocor-summary"));
  pf_run_free(&r);
  const char *bad = pf_test_write_temp("ID\tSP\tDP\nA\t120\tlow\n", ".txt");
  r = pf_run_cli("inspect", bad, NULL);
  assert_int_equal(r.status, 3);
  assert_non_null(strstr(r.err, ":2: column DP: 'low' is not a number"));
  pf_run_free(&r);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_csv_comma_header_reads_time_and_pressure),
      cmocka_unit_test(test_csv_semicolon_decimal_comma_and_units_in_names),
      cmocka_unit_test(test_csv_tab_headerless_two_columns_are_t_and_p),
      cmocka_unit_test(test_csv_one_column_uses_rate),
      cmocka_unit_test(test_csv_column_overrides_and_cmh2o_pa),
      cmocka_unit_test(test_csv_name_words_are_not_units),
      cmocka_unit_test(test_csv_small_jitter_is_resampled_and_reported),
      cmocka_unit_test(test_csv_window_from_to),
      cmocka_unit_test(test_csv_reader_reports_line_numbers),
      cmocka_unit_test(test_wfdb_041_abp_and_pap_match_derived_csv),
      cmocka_unit_test(test_wfdb_037_abp_matches_derived_csv),
      cmocka_unit_test(test_wfdb_format_16_multifrequency_and_80),
      cmocka_unit_test(test_record_041_hr_about_96),
      cmocka_unit_test(test_record_037_hr_about_123),
      cmocka_unit_test(test_pap_is_flagged_not_systemic),
      cmocka_unit_test(test_pwdb_beat_length_is_60_over_hr),
      cmocka_unit_test(test_pchip_matches_scipy),
      cmocka_unit_test(test_resample_keeps_period_and_shape),
      cmocka_unit_test(test_indices_type_a_shoulder_then_peak),
      cmocka_unit_test(test_indices_type_c_peak_then_shoulder),
      cmocka_unit_test(test_indices_missing_have_reasons),
      cmocka_unit_test(test_ectopic_beat_is_rejected),
      cmocka_unit_test(test_bad_input_errors_name_file_and_line),
      cmocka_unit_test(test_bad_wfdb_errors),
      cmocka_unit_test(test_inspect_prints_table_json_and_beat_out),
      cmocka_unit_test(test_sphygmocor_named_columns_nan_padding_9999),
      cmocka_unit_test(test_sphygmocor_positional_zero_padding),
      cmocka_unit_test(test_sphygmocor_bad_signal_and_inner_missing),
      cmocka_unit_test(test_pwa_header_names_patient_and_date_time),
      cmocka_unit_test(test_summary_rows_patient_ids_and_missing),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
