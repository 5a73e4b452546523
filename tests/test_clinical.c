/* test_clinical.c: the u_c quality flag (each limit, the boundary, missing
 * values, not converged / not fitted) and the cohort statistics (type-7
 * quantiles, NaN values ignored). Reference quantiles: numpy 1.24
 * numpy.quantile(x, p) with its default method='linear' (= type 7). */
#include <math.h>
#include <string.h>

#include "helpers.h"
#include "pulsefit/clinical.h"

/* A converged site well inside the default limits. */
static struct pf_uc_site good_site(void) {
  return (struct pf_uc_site){1, 1, 0.5, 0.4, 0.6, 0.5, 1.0, PF_UC_IDENTIFIED};
}

static void test_clinical_defaults_are_the_documented_limits(void **state) {
  (void)state;
  struct pf_uc_limits l;
  pf_uc_limits_init(&l);
  assert_true(l.max_rmse_mmhg == 1.0); /* docs/clinical-index.md */
  assert_true(l.max_dense_dev_mmhg == 2.0);
  assert_true(l.max_ci_rel_width == 1.0);
}

static void test_clinical_good_site_is_ok_with_no_reason(void **state) {
  (void)state;
  struct pf_uc_limits l;
  pf_uc_limits_init(&l);
  struct pf_uc_site s = good_site();
  char why[256];
  assert_int_equal(pf_uc_flag_site(&s, &l, why, sizeof why), PF_UC_OK);
  assert_string_equal(why, "");
  assert_close(pf_uc_ci_rel_width(&s), 0.2 / 0.5, 1e-12); /* (0.6-0.4)/0.5 */
  assert_string_equal(pf_uc_flag_name(PF_UC_OK), "ok");
}

static void test_clinical_each_limit_makes_poor_and_equality_passes(void **state) {
  (void)state;
  struct pf_uc_limits l;
  pf_uc_limits_init(&l);
  char why[256];
  struct pf_uc_site s = good_site();
  s.rmse_mmhg = 1.0; /* equal: passes */
  assert_int_equal(pf_uc_flag_site(&s, &l, why, sizeof why), PF_UC_OK);
  s.rmse_mmhg = 1.5;
  assert_int_equal(pf_uc_flag_site(&s, &l, why, sizeof why), PF_UC_POOR);
  assert_string_equal(why, "rmse 1.5 mmHg > 1 mmHg");
  s = good_site();
  s.dense_max_dev_mmhg = 2.5;
  assert_int_equal(pf_uc_flag_site(&s, &l, why, sizeof why), PF_UC_POOR);
  assert_string_equal(why, "dense-grid deviation 2.5 mmHg > 2 mmHg");
  s = good_site();
  s.ci95_lo_m_s = 0.2;
  s.ci95_hi_m_s = 0.8; /* width 0.6 / 0.5 = 1.2 */
  assert_int_equal(pf_uc_flag_site(&s, &l, why, sizeof why), PF_UC_POOR);
  assert_string_equal(why, "CI width/u_c 1.2 > 1");
  l.max_ci_rel_width = INFINITY; /* the check disabled */
  assert_int_equal(pf_uc_flag_site(&s, &l, why, sizeof why), PF_UC_OK);
}

static void test_clinical_reasons_accumulate_and_missing_is_poor(void **state) {
  (void)state;
  struct pf_uc_limits l;
  pf_uc_limits_init(&l);
  char why[256];
  struct pf_uc_site s = good_site();
  s.converged = 0;
  s.rmse_mmhg = 3;
  s.ci95_hi_m_s = NAN;
  assert_int_equal(pf_uc_flag_site(&s, &l, why, sizeof why), PF_UC_POOR);
  assert_string_equal(why, "not converged; rmse 3 mmHg > 1 mmHg; CI width/u_c missing");
  s = good_site();
  s.u_c_m_s = 0; /* any interval is infinitely wide relative to 0 */
  assert_true(isinf(pf_uc_ci_rel_width(&s)));
  assert_int_equal(pf_uc_flag_site(&s, &l, NULL, 0), PF_UC_POOR);
}

static void test_clinical_unfitted_or_fixed_u_c_is_failed(void **state) {
  (void)state;
  struct pf_uc_limits l;
  pf_uc_limits_init(&l);
  char why[256];
  struct pf_uc_site s = {0, 0, NAN, NAN, NAN, NAN, NAN, PF_UC_NOT_ASSESSED};
  assert_int_equal(pf_uc_flag_site(&s, &l, why, sizeof why), PF_UC_FAILED);
  assert_string_equal(why, "not fitted");
  s = good_site();
  s.u_c_m_s = NAN;
  assert_int_equal(pf_uc_flag_site(&s, &l, why, sizeof why), PF_UC_FAILED);
  assert_string_equal(why, "u_c was not a free parameter");
  assert_string_equal(pf_uc_flag_name(PF_UC_FAILED), "failed");
}

/* Only an identified u_c is ok, whatever its width (issue 13: the demo
 * beat, u_c at its bound with [0, 10], was graded ok by width alone). */
static void test_clinical_only_identified_is_ok(void **state) {
  (void)state;
  struct pf_uc_limits l;
  pf_uc_limits_init(&l);
  char why[256];
  const enum pf_uc_ident other[] = {PF_UC_BOUNDED_BELOW, PF_UC_BOUNDED_ABOVE, PF_UC_MULTIMODAL,
                                    PF_UC_UNIDENTIFIED, PF_UC_NOT_ASSESSED};
  for (size_t k = 0; k < sizeof other / sizeof *other; k++) {
    struct pf_uc_site s = good_site();
    s.ident = other[k];
    assert_int_equal(pf_uc_flag_site(&s, &l, why, sizeof why), PF_UC_POOR);
    assert_non_null(strstr(why, pf_uc_ident_name(other[k])));
  }
  struct pf_uc_site s = good_site();
  assert_int_equal(pf_uc_flag_site(&s, &l, why, sizeof why), PF_UC_OK);
  assert_int_equal(pf_uc_ident_parse("bounded_above"), PF_UC_BOUNDED_ABOVE);
  assert_int_equal(pf_uc_ident_parse("identified"), PF_UC_IDENTIFIED);
  assert_int_equal(pf_uc_ident_parse(""), PF_UC_NOT_ASSESSED);
  assert_int_equal(pf_uc_ident_parse(NULL), PF_UC_NOT_ASSESSED);
}

static void test_clinical_quantiles_match_numpy_type7(void **state) {
  (void)state;
  const double y[] = {1.0, 2.0, 4.0, 8.0};
  /* numpy.quantile([1,2,4,8], [0.25,0.5,0.75,0.1]) = 1.75, 3, 5, 1.3 */
  assert_close(pf_quantile_sorted(y, 4, 0.25), 1.75, 1e-15);
  assert_close(pf_quantile_sorted(y, 4, 0.5), 3.0, 1e-15);
  assert_close(pf_quantile_sorted(y, 4, 0.75), 5.0, 1e-15);
  assert_close(pf_quantile_sorted(y, 4, 0.1), 1.3, 1e-15);
  assert_close(pf_quantile_sorted(y, 4, 1.0), 8.0, 0);
  assert_close(pf_quantile_sorted(y, 1, 0.5), 1.0, 0);
  assert_true(isnan(pf_quantile_sorted(y, 0, 0.5)));
}

static void test_clinical_stats_sort_and_skip_nan(void **state) {
  (void)state;
  /* numpy.quantile([0.7,0.2,0.5,0.9,0.3], [0.25,0.5,0.75]) = 0.3, 0.5, 0.7 */
  double x[] = {0.7, NAN, 0.2, 0.5, 0.9, NAN, 0.3};
  struct pf_uc_stats s;
  pf_uc_stats_compute(x, 7, &s);
  assert_int_equal(s.n, 5);
  assert_close(s.median_m_s, 0.5, 1e-15);
  assert_close(s.q1_m_s, 0.3, 1e-15);
  assert_close(s.q3_m_s, 0.7, 1e-15);
  assert_close(s.iqr_m_s, 0.4, 1e-14);
  assert_close(s.min_m_s, 0.2, 0);
  assert_close(s.max_m_s, 0.9, 0);
  double none[] = {NAN};
  pf_uc_stats_compute(none, 1, &s);
  assert_int_equal(s.n, 0);
  assert_true(isnan(s.median_m_s) && isnan(s.iqr_m_s) && isnan(s.min_m_s));
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_clinical_defaults_are_the_documented_limits),
      cmocka_unit_test(test_clinical_good_site_is_ok_with_no_reason),
      cmocka_unit_test(test_clinical_each_limit_makes_poor_and_equality_passes),
      cmocka_unit_test(test_clinical_reasons_accumulate_and_missing_is_poor),
      cmocka_unit_test(test_clinical_unfitted_or_fixed_u_c_is_failed),
      cmocka_unit_test(test_clinical_only_identified_is_ok),
      cmocka_unit_test(test_clinical_quantiles_match_numpy_type7),
      cmocka_unit_test(test_clinical_stats_sort_and_skip_nan),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
