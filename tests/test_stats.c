/* test_stats.c: the lmfit-style statistics of a fit (issue 12 §5) against
 * an independent computation from the written outputs (SSR from the
 * residuals CSV, chi^2, AIC and BIC from their formulas, k from the
 * report's free parameters, the listed correlations from the matrix), the
 * --noise-mmHg option and its bad values, and --terms auto (§6) on two
 * clear cases: a 1-term beat keeps 1 term, a clear 2-term beat keeps 2,
 * and the fitted INI holds only the kept terms. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cJSON.h"
#include "helpers.h"

/* The sum of squares and the count of the residual_mmHg column. */
static double residual_ssr(const char *path, int *n) {
  FILE *f = fopen(path, "r");
  assert_non_null(f);
  char line[512];
  double ss = 0;
  *n = 0;
  assert_non_null(fgets(line, sizeof line, f));
  assert_non_null(strstr(line, "residual_mmHg"));
  while (fgets(line, sizeof line, f)) {
    char *last = strrchr(line, ',');
    assert_non_null(last);
    double r = strtod(last + 1, NULL);
    ss += r * r;
    (*n)++;
  }
  fclose(f);
  return ss;
}

static cJSON *read_json(const char *dir, const char *stem) {
  char path[700];
  snprintf(path, sizeof path, "%s/%s.json", dir, stem);
  char *text = pf_test_read_file(path);
  assert_non_null(text);
  cJSON *j = cJSON_Parse(text);
  free(text);
  assert_non_null(j);
  return j;
}

static double num(const cJSON *o, const char *key) {
  const cJSON *v = cJSON_GetObjectItemCaseSensitive(o, key);
  assert_non_null(v);
  assert_true(cJSON_IsNumber(v));
  return v->valuedouble;
}

/* Checks the statistics of the demo beat's fit in dir against its outputs;
 * sigma > 0 is the --noise-mmHg given, 0 none. */
static void check_statistics(const char *dir, double sigma) {
  const char *stem = "pwdb_subj0244_aortic_root";
  char path[700];
  snprintf(path, sizeof path, "%s/%s.residuals.csv", dir, stem);
  int n = 0;
  double ssr = residual_ssr(path, &n);
  cJSON *j = read_json(dir, stem);
  const cJSON *st = cJSON_GetObjectItemCaseSensitive(j, "statistics");
  assert_non_null(st);
  /* k: the parameters the report marks free */
  int k = 0;
  const cJSON *p;
  cJSON_ArrayForEach(p, cJSON_GetObjectItemCaseSensitive(j, "parameters")) {
    k += cJSON_IsTrue(cJSON_GetObjectItemCaseSensitive(p, "free"));
    if (cJSON_IsTrue(cJSON_GetObjectItemCaseSensitive(p, "free")))
      assert_true(cJSON_IsNumber(cJSON_GetObjectItemCaseSensitive(p, "init")));
  }
  assert_int_equal((int)num(st, "samples"), n);
  assert_int_equal((int)num(st, "free_parameters"), k);
  assert_int_equal((int)num(st, "dof"), n - k);
  assert_close(num(st, "ssr_mmHg2"), ssr, 1e-6);
  double s2 = sigma > 0 ? sigma * sigma : 1.0, chi2 = ssr / s2;
  assert_close(num(st, "chi2"), chi2, 1e-6);
  assert_close(num(st, "redchi2"), chi2 / (n - k), 1e-6);
  assert_close(num(st, "aic"), n * log(chi2 / n) + 2.0 * k, 1e-6);
  assert_close(num(st, "bic"), n * log(chi2 / n) + log((double)n) * k, 1e-6);
  assert_close(num(st, "noise_mmHg"), sigma > 0 ? sigma : sqrt(ssr / (n - k)), 1e-6);
  const char *src = cJSON_GetObjectItemCaseSensitive(st, "noise_source")->valuestring;
  assert_non_null(strstr(src, sigma > 0 ? "given" : "estimated"));
  const cJSON *site = cJSON_GetObjectItemCaseSensitive(cJSON_GetObjectItemCaseSensitive(j, "sites"), "aorta");
  assert_close(num(site, "ssr_mmHg2"), ssr, 1e-6);
  assert_close(num(site, "chi2"), chi2, 1e-6);
  /* the listed pairs are exactly the matrix's |r| > 0.9 above the diagonal */
  const cJSON *corr = cJSON_GetObjectItemCaseSensitive(j, "correlation");
  const cJSON *m = cJSON_GetObjectItemCaseSensitive(corr, "matrix");
  int want = 0;
  for (int a = 0; a < k; a++)
    for (int b = a + 1; b < k; b++) {
      const cJSON *r = cJSON_GetArrayItem(cJSON_GetArrayItem(m, a), b);
      want += cJSON_IsNumber(r) && fabs(r->valuedouble) > 0.9;
    }
  const cJSON *pairs = cJSON_GetObjectItemCaseSensitive(st, "high_correlations");
  assert_true(want > 0); /* the demo beat has them: |r(u_c, F.c)| = 1 */
  assert_int_equal(cJSON_GetArraySize(pairs), want);
  cJSON_ArrayForEach(p, pairs) assert_true(fabs(cJSON_GetArrayItem(p, 2)->valuedouble) > 0.9);
  cJSON_Delete(j);
}

static void test_statistics_match_the_residuals(void **state) {
  (void)state;
  const char *out = pf_test_temp_dir();
  struct pf_run r = pf_run_cli("fit", "datasets/pwdb_subj0244_aortic_root.csv", "--params",
                               "fits/aorta.ini", "-o", out, "--profile", "off", NULL);
  assert_int_equal(r.status, 0);
  assert_non_null(strstr(r.out, "statistics: N 115 (aorta 115), k 11"));
  assert_non_null(strstr(r.out, "estimated from the residual"));
  assert_non_null(strstr(r.out, "correlations with |r| > 0.9:"));
  assert_non_null(strstr(r.out, "aorta.u_c        ~ F.c"));
  /* the initial value of P_ref: the file's 80 mmHg in Pa */
  assert_non_null(strstr(r.out, "10666 Pa"));
  check_statistics(out, 0);
  pf_run_free(&r);
  const char *out2 = pf_test_temp_dir();
  r = pf_run_cli("fit", "datasets/pwdb_subj0244_aortic_root.csv", "--params", "fits/aorta.ini",
                 "-o", out2, "--profile", "off", "--noise-mmHg", "0.5", NULL);
  assert_int_equal(r.status, 0);
  assert_non_null(strstr(r.out, "given by --noise-mmHg"));
  check_statistics(out2, 0.5);
  pf_run_free(&r);
}

static void test_bad_noise_values_are_refused(void **state) {
  (void)state;
  const char *bad[] = {"-1", "nan", "abc", "0", "inf", "1e999", ""};
  for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
    const char *out = pf_test_temp_dir();
    struct pf_run r = pf_run_cli("fit", "datasets/pwdb_subj0244_aortic_root.csv", "--params",
                                 "fits/aorta.ini", "-o", out, "--noise-mmHg", bad[i], NULL);
    assert_int_equal(r.status, 2);
    assert_non_null(strstr(r.err, "--noise-mmHg needs a positive number"));
    const char *e2 = strstr(r.err, "error:");
    assert_non_null(e2);
    assert_null(strstr(e2 + 1, "error:")); /* one error line (and the --help hint) */
    pf_run_free(&r);
    r = pf_run_cli("batch", "datasets", "--params", "fits/aorta.ini", "-o", out,
                   "--noise-mmHg", bad[i], NULL);
    assert_int_equal(r.status, 2);
    assert_non_null(strstr(r.err, "--noise-mmHg needs a positive number"));
    pf_run_free(&r);
  }
}

/* Synthesises truth (seed 3, 0.5 mmHg, 128 Hz, 0.8 s), fits it with the
 * 2-term start and --terms auto, and returns the kept count; checks the
 * BIC table against the formula and the fitted INI's terms. */
static int terms_kept(const char *truth) {
  const char *dir = pf_test_temp_dir();
  char beat[700];
  snprintf(beat, sizeof beat, "%s/beat.csv", dir);
  struct pf_run r = pf_run_cli("synth", truth, "--noise-mmhg", "0.5", "--seed", "3", "--rate",
                               "128", "--duration", "0.8", "-o", beat, NULL);
  assert_int_equal(r.status, 0);
  pf_run_free(&r);
  r = pf_run_cli("fit", beat, "--params", "tests/data/terms-start2.ini", "-o", dir, "--profile",
                 "off", "--terms", "auto", "--starts", "4", "--confirm-runs", "0", NULL);
  assert_true(r.status == 0 || r.status == 4);
  assert_non_null(strstr(r.out, "terms auto (lowest BIC kept):"));
  assert_non_null(strstr(r.out, "<- kept"));
  pf_run_free(&r);
  cJSON *j = read_json(dir, "beat");
  const cJSON *ts = cJSON_GetObjectItemCaseSensitive(j, "term_selection");
  assert_non_null(ts);
  const cJSON *c;
  int kept = 0, n = (int)num(cJSON_GetObjectItemCaseSensitive(j, "statistics"), "samples");
  double best = INFINITY;
  cJSON_ArrayForEach(c, cJSON_GetObjectItemCaseSensitive(ts, "candidates")) {
    double ssr = num(c, "ssr_mmHg2"), k = num(c, "k");
    double bic = n * log(ssr / n) + log((double)n) * k;
    assert_close(num(c, "bic"), bic, 1e-6);
    int m = (int)num(cJSON_GetObjectItemCaseSensitive(c, "terms"), "aorta");
    if (bic < best) best = bic, kept = m;
    if (cJSON_IsTrue(cJSON_GetObjectItemCaseSensitive(c, "kept")))
      assert_close(num(cJSON_GetObjectItemCaseSensitive(j, "statistics"), "bic"), bic, 1e-9);
  }
  cJSON_ArrayForEach(c, cJSON_GetObjectItemCaseSensitive(ts, "candidates"))
    assert_int_equal(cJSON_IsTrue(cJSON_GetObjectItemCaseSensitive(c, "kept")),
                     (int)num(cJSON_GetObjectItemCaseSensitive(c, "terms"), "aorta") == kept);
  cJSON_Delete(j);
  /* the fitted INI holds the kept terms, the first of the file's */
  char path[700];
  snprintf(path, sizeof path, "%s/beat.ini", dir);
  char *ini = pf_test_read_file(path);
  assert_non_null(ini);
  assert_non_null(strstr(ini, "[term F]"));
  assert_int_equal(strstr(ini, "[term R1]") != NULL, kept == 2);
  free(ini);
  return kept;
}

static void test_terms_auto_keeps_one_term_of_a_one_term_beat(void **state) {
  (void)state;
  assert_int_equal(terms_kept("tests/data/terms-truth1.ini"), 1);
}

static void test_terms_auto_keeps_two_terms_of_a_clear_two_term_beat(void **state) {
  (void)state;
  assert_int_equal(terms_kept("tests/data/terms-truth2.ini"), 2);
}

static void test_terms_option_values(void **state) {
  (void)state;
  const char *out = pf_test_temp_dir();
  struct pf_run r = pf_run_cli("fit", "datasets/pwdb_subj0244_aortic_root.csv", "--params",
                               "fits/aorta.ini", "-o", out, "--terms", "3", NULL);
  assert_int_equal(r.status, 2);
  assert_non_null(strstr(r.err, "--terms is auto or all"));
  pf_run_free(&r);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_statistics_match_the_residuals),
      cmocka_unit_test(test_bad_noise_values_are_refused),
      cmocka_unit_test(test_terms_auto_keeps_one_term_of_a_one_term_beat),
      cmocka_unit_test(test_terms_auto_keeps_two_terms_of_a_clear_two_term_beat),
      cmocka_unit_test(test_terms_option_values),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
