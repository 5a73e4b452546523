/* test_fit_status.c: the status says what happened (issue 12 §4): plain
 * "ok" only without flags. The bundled demo beat (u_c pinned with
 * |r(u_c, F.c)| = 1) and the tutorial's radial fit (u_c at the kappa-reality
 * cap, which was not reported as a bound) both said "ok" before. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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
  assert_non_null(strstr(r.out, "aorta.u_c and F.c move together"));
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

static void test_kappa_cap_is_a_bound(void **state) {
  (void)state;
  const char *out = pf_test_temp_dir();
  /* radial.ini with u_c free up to 1000 m/s: nothing but the cap holds a
   * large u_c. Which fit ends at the cap depends on the search: since the
   * analytic LM Jacobian the default seed's fit with radial.ini is off it
   * (at a lower sum of squares), seed 10 of this one is at it (seeds 3, 9
   * too, but their flag detail is cut at 1024 characters before the cap). */
  char *ini = pf_test_read_file("fits/radial.ini");
  assert_non_null(ini);
  char *uc = strstr(ini, "\nu_c ");
  assert_non_null(uc);
  char *eol0 = strchr(uc + 1, '\n');
  assert_non_null(eol0);
  char wide[16384];
  snprintf(wide, sizeof wide, "%.*s\nu_c   = 78.5 cm/s fit 0 100000%s", (int)(uc - ini), ini, eol0);
  free(ini);
  const char *params = pf_test_write_temp(wide, ".ini");
  struct pf_run r = pf_run_cli("fit", "datasets/sphygmocor_named_pwa.txt", "--params", params,
                               "-o", out, "--profile", "off", "--confirm-runs", "0", "--seed", "10",
                               NULL);
  assert_int_equal(r.status, 0);
  const char *line = strstr(r.out, "\nradial.u_c ");
  assert_non_null(line);
  const char *eol = strchr(line + 1, '\n');
  assert_non_null(eol);
  char buf[256];
  snprintf(buf, sizeof buf, "%.*s", (int)(eol - line - 1), line + 1);
  assert_non_null(strstr(buf, "(at bound: the kappa cap)"));
  /* the interval ends at the cap (the value), not past it */
  double v = 0, lo = 0, hi = 0;
  assert_int_equal(sscanf(buf, "radial.u_c %lf %*f [ %lf , %lf ]", &v, &lo, &hi), 3);
  assert_true(hi <= v * (1 + 1e-4));
  assert_non_null(strstr(r.out, "flag: at_bound"));
  assert_non_null(strstr(r.out, "kappa-reality cap"));
  pf_run_free(&r);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_demo_beat_is_flagged_degenerate),
      cmocka_unit_test(test_kappa_cap_is_a_bound),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
