/* test_sphygmocor.c: SphygmoCor CvMS exports as AtCor's software writes
 * them (issue 14, section 1), on the real, anonymised exports in
 * ../shared/datasets/raw/sphygmocor-cvms/ (README there): every kind
 * detected without --format, PWV/HRV/PWM refused, the padding of the
 * average pulses read as the layout, the raw tonometer columns refused, the
 * SAMPLE_RATE checked, and the indices compared with those SphygmoCor wrote
 * in line 2 of the same file (the oracle). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "helpers.h"
#include "pulsefit/indices.h"
#include "pulsefit/waveform.h"

/* Path of a shared CvMS file (static storage, rotating). */
static const char *cvms(const char *name) {
  static char buf[4][1024];
  static int k;
  k = (k + 1) % 4;
  snprintf(buf[k], sizeof buf[k], "%s/datasets/raw/sphygmocor-cvms/%s",
           pf_test_shared_dir(), name);
  return buf[k];
}

static void need_shared(void) {
  if (!pf_test_exists(cvms("pwa_rev130_radial_4col.txt"))) {
    print_message("skipped: ../shared/datasets/raw/sphygmocor-cvms is not here\n");
    skip();
  }
}

/* The value of field name in line 2 of a CvMS export (NaN when absent). */
static double line2(const char *path, const char *name) {
  char *text = pf_test_read_file(path);
  assert_non_null(text);
  char *l1 = text, *l2 = strchr(text, '\n');
  assert_non_null(l2);
  *l2++ = '\0';
  char *e2 = strchr(l2, '\n');
  if (e2) *e2 = '\0';
  double v = NAN;
  /* fields may be empty: walk both lines tab by tab */
  for (char *a = l1, *b = l2; a && b;) {
    char *ta = strchr(a, '\t'), *tb = strchr(b, '\t');
    if (ta) *ta = '\0';
    if (tb) *tb = '\0';
    if (strcmp(a, name) == 0) {
      v = strtod(b, NULL);
      break;
    }
    a = ta ? ta + 1 : NULL;
    b = tb ? tb + 1 : NULL;
  }
  free(text);
  return v;
}

static struct pf_beat *beat_of(const char *path, const char *signal,
                               struct pf_input_report *rep) {
  struct pf_read_opts o;
  pf_read_opts_init(&o);
  o.signal = signal;
  struct pf_beat *b = NULL;
  struct pf_error err = {0};
  enum pf_status st = pf_beat_read(path, &o, &b, rep, &err);
  if (st != PF_OK) print_error("%s: %s\n", path, err.msg);
  assert_int_equal(st, PF_OK);
  return b;
}

static void test_every_kind_is_detected(void **state) {
  (void)state;
  need_shared();
  static const struct {
    const char *file;
    enum pf_input_format f;
  } k[] = {
      {"pwa_rev100_radial_4col.txt", PF_FMT_SPHYGMOCOR_PWA},
      {"pwa_rev130_radial_4col.txt", PF_FMT_SPHYGMOCOR_PWA},
      {"pwa_rev130_radial_7col_avi.txt", PF_FMT_SPHYGMOCOR_PWA},
      {"pwa_rev130_simulation_7col.txt", PF_FMT_SPHYGMOCOR_PWA},
      {"waveblock_no_header_young.txt", PF_FMT_SPHYGMOCOR_PWA},
      {"waveblock_no_header_hypertensive.txt", PF_FMT_SPHYGMOCOR_PWA},
      {"summary_patient_rev100.txt", PF_FMT_SPHYGMOCOR_SUMMARY},
      {"summary_patient_rev130.txt", PF_FMT_SPHYGMOCOR_SUMMARY},
      {"summary_alldata_rev100_raw_quotes_excerpt.txt", PF_FMT_SPHYGMOCOR_SUMMARY},
  };
  for (size_t i = 0; i < sizeof k / sizeof k[0]; i++) {
    enum pf_input_format f = PF_FMT_AUTO;
    struct pf_error err = {0};
    assert_int_equal(pf_input_detect(cvms(k[i].file), &f, &err), PF_OK);
    if (f != k[i].f) print_error("%s: detected %s\n", k[i].file, pf_input_format_name(f));
    assert_int_equal(f, k[i].f);
  }
}

static void test_pwv_and_pwm_exports_are_refused_exit_3(void **state) {
  (void)state;
  need_shared();
  const char *pwv = cvms("pwv_export_not_pwa.txt"), *pwm = cvms("pwm_session_not_pwa.txt");
  struct pf_run r = pf_run_cli("inspect", pwv, NULL);
  assert_int_equal(r.status, 3);
  assert_non_null(strstr(r.err, "this is a SphygmoCor pulse wave velocity (PWV) export, "
                                "not a pulse wave analysis"));
  pf_run_free(&r);
  r = pf_run_cli("fit", pwm, "--params", "fits/radial.ini", "-o", pf_test_temp_dir(), NULL);
  assert_int_equal(r.status, 3);
  assert_non_null(strstr(r.err, "PWM session (trend) export, not a pulse wave analysis"));
  pf_run_free(&r);
  /* forcing the format does not make them one */
  r = pf_run_cli("inspect", pwv, "--input-format", "sphygmocor-pwa", NULL);
  assert_int_equal(r.status, 3);
  assert_non_null(strstr(r.err, "(PWV) export"));
  pf_run_free(&r);
  struct pf_summary *s = NULL;
  struct pf_error err = {0};
  assert_int_equal(pf_summary_read(pwv, &s, &err), PF_ERR_INVALID);
  assert_null(s);
}

/* The average pulses end where the rows get shorter: that is the layout,
 * read without a warning; the pulse holds both feet, so the beat is n - 1
 * samples and HR = 60 / ((n - 1)/128 s), SphygmoCor's HR. */
static void test_padding_is_the_layout_and_the_period_is_n_minus_1(void **state) {
  (void)state;
  need_shared();
  const char *f = cvms("pwa_rev130_radial_4col.txt"); /* 142 rows of 4 columns */
  struct pf_input_report rep;
  struct pf_beat *b = beat_of(f, NULL, &rep);
  assert_string_equal(rep.signal, "radial-avg");
  assert_int_equal(rep.n_warnings, 0);
  assert_false(rep.warnings & PF_WARN_PADDING);
  assert_int_equal(b->n, 141);
  assert_close(b->rate_hz, 128, 0);
  assert_near(b->period_s * 1e3, line2(f, "C_PERIOD"), 0.5);
  struct pf_indices ix;
  assert_int_equal(pf_indices_compute(b, &ix, NULL), PF_OK);
  assert_near(ix.hr_bpm, line2(f, "HR"), 0.5);
  pf_beat_free(b);
  struct pf_run r = pf_run_cli("inspect", f, NULL);
  assert_int_equal(r.status, 0);
  assert_null(strstr(r.err, "warning"));
  pf_run_free(&r);
}

static void test_raw_tonometer_counts_are_refused(void **state) {
  (void)state;
  need_shared();
  const char *files[] = {"pwa_rev130_radial_4col.txt", "waveblock_no_header_young.txt"};
  for (int i = 0; i < 2; i++) {
    struct pf_run r = pf_run_cli("inspect", cvms(files[i]), "--signal", i ? "aortic" : "radial",
                                 NULL);
    assert_int_equal(r.status, 3);
    assert_non_null(strstr(r.err, i ? "column CentralSignal holds the raw, uncalibrated"
                                    : "column PeriphSignal holds the raw, uncalibrated"));
    assert_non_null(strstr(r.err, "--signal radial-avg (PeriphPulse) or aortic-avg (CentralPulse)"));
    pf_run_free(&r);
  }
}

/* SphygmoCor's own indices (line 2) against pulsefit's on the same pulses:
 * the peripheral pulse's SBP, DBP, MAP against P_SP, P_DP, P_MEANP; the
 * central pulse's SBP, DBP, MAP, HR, AIx and ED against C_SP, C_DP,
 * C_MEANP, HR, C_AGPH and ED. Line 2 holds integers, so half a unit of
 * rounding is added to the 1 mmHg, 1/min and 20 ms tolerances (3 points
 * for AIx). At least 90 % of the files must match on every index. */
static void test_indices_match_sphygmocor_line_2(void **state) {
  (void)state;
  need_shared();
  const char *files[] = {"pwa_rev100_radial_4col.txt", "pwa_rev130_radial_4col.txt",
                         "pwa_rev130_radial_7col_avi.txt",
                         "pwa_rev130_simulation_7col.txt"};
  int n = 0, ok = 0;
  for (size_t i = 0; i < sizeof files / sizeof files[0]; i++) {
    const char *f = cvms(files[i]);
    struct pf_input_report rep;
    struct pf_indices p, c;
    struct pf_beat *bp = beat_of(f, "radial-avg", &rep), *bc = beat_of(f, "aortic-avg", &rep);
    assert_int_equal(pf_indices_compute(bp, &p, NULL), PF_OK);
    assert_int_equal(pf_indices_compute(bc, &c, NULL), PF_OK);
    const struct {
      const char *what;
      double ours, theirs, tol;
    } cmp[] = {
        {"P SBP", p.sbp_mmhg, line2(f, "P_SP"), 1.5},
        {"P DBP", p.dbp_mmhg, line2(f, "P_DP"), 1.5},
        {"P MAP", p.map_mmhg, line2(f, "P_MEANP"), 1.5},
        {"C SBP", c.sbp_mmhg, line2(f, "C_SP"), 1.5},
        {"C DBP", c.dbp_mmhg, line2(f, "C_DP"), 1.5},
        {"C MAP", c.map_mmhg, line2(f, "C_MEANP"), 1.5},
        {"HR", c.hr_bpm, line2(f, "HR"), 1.5},
        {"AIx", c.aix_pct, line2(f, "C_AGPH"), 3.5},
        {"ED", c.ed_s * 1e3, line2(f, "ED"), 20.5},
    };
    int good = 1;
    for (size_t k = 0; k < sizeof cmp / sizeof cmp[0]; k++) {
      assert_false(isnan(cmp[k].theirs));
      if (!(fabs(cmp[k].ours - cmp[k].theirs) <= cmp[k].tol)) {
        print_message("%s: %s %.2f, SphygmoCor %.0f\n", files[i], cmp[k].what, cmp[k].ours,
                      cmp[k].theirs);
        good = 0;
      }
    }
    n++;
    ok += good;
    pf_beat_free(bp);
    pf_beat_free(bc);
  }
  assert_true(10 * ok >= 9 * n);
}

/* Summary exports: raw quotes in free text, C_PH, MP = 0 missing, the id
 * from Patient Number when Patient ID is empty. */
static void test_summary_exports_as_atcor_writes_them(void **state) {
  (void)state;
  need_shared();
  struct pf_summary *s = NULL;
  struct pf_error err = {0};
  const char *q = cvms("summary_alldata_rev100_raw_quotes_excerpt.txt");
  enum pf_status st = pf_summary_read(q, &s, &err);
  if (st != PF_OK) print_error("%s\n", err.msg);
  assert_int_equal(st, PF_OK);
  assert_int_equal(s->n_rows, 21);
  int quoted = 0;
  for (size_t r = 0; r < s->n_rows; r++)
    for (size_t c = 0; c < s->n_cols; c++) quoted |= strcmp(s->cell[r][c], "ANON \"X\"") == 0;
  assert_true(quoted); /* the cell kept as written */
  assert_string_equal(s->row[0].patient_id, "243"); /* Patient ID empty: Patient Number */
  assert_string_equal(s->row[0].date_time, "08/11/1994 15:00:41");
  assert_close(s->row[0].sp_mmhg, 140, 0);
  assert_close(s->row[0].dp_mmhg, 56, 0);
  assert_true(isnan(s->row[0].mp_mmhg)); /* MP 0: not entered */
  assert_close(s->row[0].aix_pct, 35, 0);
  assert_close(s->row[0].hr_bpm, 83, 0);
  assert_close(s->row[0].c_pp_mmhg, 72, 0); /* C_PH */
  pf_summary_free(s);
  assert_int_equal(pf_summary_read(cvms("summary_patient_rev130.txt"), &s, &err), PF_OK);
  assert_int_equal(s->n_rows, 6);
  assert_string_equal(s->row[0].patient_id, "ANON0001");
  assert_close(s->row[0].c_pp_mmhg, 31, 0);
  pf_summary_free(s);
  /* the PWA export's header gives the same id as its summary row would */
  struct pf_pwa_header h;
  assert_int_equal(pf_pwa_header_read(cvms("pwa_rev100_radial_4col.txt"), &h, &err), PF_OK);
  assert_string_equal(h.patient_id, "661");
  assert_string_equal(h.date_time, "29/06/1998 09:51:59");
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_every_kind_is_detected),
      cmocka_unit_test(test_pwv_and_pwm_exports_are_refused_exit_3),
      cmocka_unit_test(test_padding_is_the_layout_and_the_period_is_n_minus_1),
      cmocka_unit_test(test_raw_tonometer_counts_are_refused),
      cmocka_unit_test(test_indices_match_sphygmocor_line_2),
      cmocka_unit_test(test_summary_exports_as_atcor_writes_them),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
