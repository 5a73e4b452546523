/* test_fit_status.c: the status says what happened (issue 12 §4): plain
 * "ok" only without flags. The bundled demo beat (u_c pinned with
 * |r(u_c, F.c)| = 1) and a fit with u_c at the kappa-reality cap (which
 * was not reported as a bound) both said "ok" before; a fit that mapped a
 * value past its bounds reported it there and widened the bound. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "helpers.h"

static void test_demo_beat_is_flagged_degenerate(void **state) {
  (void)state;
  const char *out = pf_test_temp_dir();
  struct pf_run r = pf_run_cli("fit", "datasets/pwdb_subj0244_aortic_root.csv", "--params",
                               "fits/aorta.ini", "-o", out, "--profile", "off", NULL);
  assert_int_equal(r.status, 0); /* converged: flags are not failures */
  assert_non_null(strstr(r.out, "status: flagged"));
  assert_null(strstr(r.out, "status: ok"));
  assert_non_null(strstr(r.out, "flag: degenerate"));
  /* the pairs (u_c, F.c), (u_c, F.kappa), (F.c, F.kappa) as one set */
  assert_non_null(strstr(r.out, "aorta.u_c, F.c and F.kappa move together"));
  /* u_c ends just below its bound 10, which its interval reaches: at its bound */
  assert_non_null(strstr(r.out, "aorta.u_c = "));
  assert_non_null(strstr(strstr(r.out, "aorta.u_c = "), " at its bound [0, 10]"));
  char path[600];
  snprintf(path, sizeof path, "%s/pwdb_subj0244_aortic_root.json", out);
  char *json = pf_test_read_file(path);
  assert_non_null(json);
  assert_non_null(strstr(json, "\"flagged\""));
  assert_non_null(strstr(json, "\"degenerate\""));
  assert_non_null(strstr(json, "optimum_confirmed_by"));
  free(json);
  pf_run_free(&r);
}

/* Several PWDB aortic beats (../shared) with fits/aorta.ini end with u_c
 * at the kappa-reality cap; which ones moves with the search and its
 * seeds (1518 did, then 0762 with seeds 1-3, then 0327 and 1469 once the
 * confirmation runs got seeds of their own), so the test fits four and
 * checks every one that ends at the cap, asking for at least one. (The
 * tutorial's radial fit, which did with --confirm-runs 0, had R1.gamma =
 * 9.995e-8 below its bound 1e-7 and now fits elsewhere, inside its
 * bounds.) */
static void test_kappa_cap_is_a_bound(void **state) {
  (void)state;
  const char *subjects[] = {"0327", "0762", "1469", "1518"};
  int at_cap = 0;
  for (size_t k = 0; k < sizeof subjects / sizeof subjects[0]; k++) {
    const char *out = pf_test_temp_dir();
    char beat[600];
    snprintf(beat, sizeof beat,
             "%s/datasets/raw/pwdb-sample/per_subject/PWs_AorticRoot_P_sample_subj%s.csv",
             pf_test_shared_dir(), subjects[k]);
    struct pf_run r = pf_run_cli("fit", beat, "--params", "fits/aorta.ini", "-o", out,
                                 "--profile", "off", NULL);
    assert_int_equal(r.status, 0);
    const char *line = strstr(r.out, "\naorta.u_c ");
    assert_non_null(line);
    const char *eol = strchr(line + 1, '\n');
    assert_non_null(eol);
    char buf[256];
    snprintf(buf, sizeof buf, "%.*s", (int)(eol - line - 1), line + 1);
    if (strstr(buf, "(at bound: the kappa cap") != NULL) {
      at_cap++;
      /* the interval ends at the cap (the value), not past it */
      double v = 0, lo = 0, hi = 0;
      assert_int_equal(sscanf(buf, "aorta.u_c %lf %*f [ %lf , %lf ]", &v, &lo, &hi), 3);
      assert_true(hi <= v * (1 + 1e-4));
      assert_non_null(strstr(r.out, "flag: at_bound"));
      assert_non_null(strstr(r.out, "kappa-reality cap"));
    }
    pf_run_free(&r);
  }
  assert_true(at_cap >= 1);
}

/* The aortic recovery preset with a lower bound of gamma above where
 * the fit goes: started at P_ref = 100 mmHg, the shape coordinates' box
 * (set at the start's P_ref) let the fit map gamma = 0.0016 below its
 * bound 0.002 (reported "outside its bounds", and the fitted INI widened
 * the bound to 0.0016: issue 12 §4). */
static const char *TIGHT_GAMMA_INI =
    "[site aorta]\nrho_b = 1000 kg/m^3\nP_ref = 100 mmHg fit 20 160\nu_c = 150 cm/s fit 0 1000\n\n"
    "[solitary]\nb1 = -6 mmHg*s fit -2000 2000\nb2 = 400 mmHg/s fit -5000 5000\n"
    "b3 = 100 mmHg/s^2 fit -20000 20000\nt_s = 0.182 s fit 0.02 2\nt0 = 1 s\n\n"
    "[term F]\nq = 4 fit 1.5 20\nc = 0.02 fit -10 10\nkappa = 0.1 fit 0.0005 2\nn = 3\n"
    "sigma0 = 0.3\ngamma = 3e-3 fit 2e-3 1\nt0 = 1 s\nt_b = 80 ms fit 5 2000\nL = 1 m\n"
    "h = 0.5 mm\nz = 5 cm\nxi_m = 1 mm\nR0 = 10 mm\n";

/* The value of KEY's line "KEY = VALUE fit LO HI" in an INI text. */
static void ini_fit_line(const char *ini, const char *key, double *v, double *lo, double *hi) {
  char pat[64];
  snprintf(pat, sizeof pat, "\n%s ", key);
  const char *line = strstr(ini, pat);
  assert_non_null(line);
  char k[32];
  assert_int_equal(sscanf(line + 1, "%31s = %lf fit %lf %lf", k, v, lo, hi), 4);
}

/* A value outside its bounds is never reported, the fitted INI never
 * widens a bound, and where the fit wanted past one the flag names the
 * parameter and the side: on the terminal, in the report and in batch's
 * summary.csv (issue 12 §4; failed before: F.gamma = 0.0016 "outside its
 * bounds", INI "fit 0.0016 1"). */
static void test_a_bound_that_binds_is_held_and_named(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir();
  char study[600], beat[700], ini[600], out[600], path[800];
  snprintf(study, sizeof study, "%s/study", dir);
  snprintf(beat, sizeof beat, "%s/beat.csv", study);
  snprintf(ini, sizeof ini, "%s/tight.ini", dir);
  snprintf(out, sizeof out, "%s/fit", dir);
  assert_int_equal(mkdir(study, 0700), 0);
  FILE *f = fopen(ini, "w");
  assert_non_null(f);
  fputs(TIGHT_GAMMA_INI, f);
  fclose(f);
  struct pf_run r = pf_run_cli("synth", "fits/recovery-aorta.ini", "--noise-mmhg", "0.3", "--seed",
                               "1", "-o", beat, NULL);
  assert_int_equal(r.status, 0);
  pf_run_free(&r);
  r = pf_run_cli("fit", beat, "--params", ini, "-o", out, "--profile", "off", "--starts", "4",
                 "--confirm-runs", "0", NULL);
  assert_int_equal(r.status, 0);
  assert_non_null(strstr(r.out, "flag: past_bound: F.gamma below"));
  assert_non_null(strstr(r.out, "(at bound: wanted below)"));
  assert_null(strstr(r.out, "outside its bounds"));
  assert_non_null(strstr(r.out, "held inside them"));
  pf_run_free(&r);
  snprintf(path, sizeof path, "%s/beat.ini", out);
  char *text = pf_test_read_file(path);
  assert_non_null(text);
  double v, lo, hi;
  ini_fit_line(text, "gamma", &v, &lo, &hi);
  assert_true(lo == 2e-3 && hi == 1); /* the declared bounds, not widened */
  assert_true(v >= lo && v <= lo * (1 + 1e-9));
  ini_fit_line(text, "kappa", &v, &lo, &hi);
  assert_true(v >= lo && v <= hi && lo == 5e-4 && hi == 2);
  ini_fit_line(text, "c", &v, &lo, &hi);
  assert_true(v >= lo && v <= hi && lo == -10 && hi == 10);
  free(text);
  snprintf(path, sizeof path, "%s/beat.json", out);
  text = pf_test_read_file(path);
  assert_non_null(text);
  assert_non_null(strstr(text, "\"past_bound\""));
  assert_non_null(strstr(text, "\"wanted_past_bound\""));
  assert_non_null(strstr(text, "\"lower\""));
  assert_null(strstr(text, "outside_bounds"));
  assert_null(strstr(text, "\"free_rmse_mmHg\": null"));
  free(text);
  snprintf(path, sizeof path, "%s/beat.ini", out);
  r = pf_run_cli("model", path, "-o", "/dev/null", NULL); /* still a valid input */
  assert_int_equal(r.status, 0);
  pf_run_free(&r);
  snprintf(out, sizeof out, "%s/batch", dir);
  r = pf_run_cli("batch", study, "--params", ini, "-o", out, "--profile", "off", "--starts", "4",
                 "--confirm-runs", "0", "--quiet", NULL);
  assert_int_equal(r.status, 0);
  pf_run_free(&r);
  snprintf(path, sizeof path, "%s/summary.csv", out);
  text = pf_test_read_file(path);
  assert_non_null(text);
  assert_non_null(strstr(text, "past_bound:F.gamma:lower"));
  free(text);
}

/* at_bound is judged in the coordinate's own scale, and the edge of a
 * shape coordinate's search box is a bound too: PWDB subject 1698's
 * F.gamma = 1.057e-6 lies 5.7% above its declared lower bound 1e-6, where
 * its front arrival T meets the box set at the start's P_ref. It was "at
 * its bound [1e-06, 1]" when the tolerance was 1e-6 of hi - lo (every
 * gamma below 2e-6), which named the wrong bound. */
static void test_at_bound_is_relative_and_names_the_search_box(void **state) {
  (void)state;
  const char *out = pf_test_temp_dir();
  char beat[600];
  snprintf(beat, sizeof beat,
           "%s/datasets/raw/pwdb-sample/per_subject/PWs_AorticRoot_P_sample_subj1698.csv",
           pf_test_shared_dir());
  struct pf_run r = pf_run_cli("fit", beat, "--params", "fits/aorta.ini", "-o", out, "--profile",
                               "off", NULL);
  assert_int_equal(r.status, 0);
  /* the value, 5-6% above the bound 1e-6 (1.057e-6 or 1.058e-6 with
   * seeds 1-3), is named at its search box's edge, not at its bound */
  const char *at = strstr(r.out, "F.gamma = 1.05");
  assert_non_null(at);
  double g = 0;
  char where[64] = "";
  assert_int_equal(sscanf(at, "F.gamma = %lf at the %63[a-z ]", &g, where), 2);
  assert_true(g > 1.05e-6 && g < 1.065e-6);
  assert_true(strncmp(where, "lower edge of its search box", 28) == 0);
  assert_null(strstr(r.out, "at its bound [1e-06"));
  assert_non_null(strstr(r.out, "(at bound: its search box"));
  pf_run_free(&r);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_demo_beat_is_flagged_degenerate),
      cmocka_unit_test(test_kappa_cap_is_a_bound),
      cmocka_unit_test(test_a_bound_that_binds_is_held_and_named),
      cmocka_unit_test(test_at_bound_is_relative_and_names_the_search_box),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
