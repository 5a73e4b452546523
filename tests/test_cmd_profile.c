/* test_cmd_profile.c: `pulsefit profile`: the axial velocity profile is
 * zero at the wall (Eq. 33), equals Eq. 37 evaluated here independently
 * (POSIX j0, model-notes §1 values) at sampled radii, is drawn into a valid
 * plot, and bad options give the documented exit codes. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "helpers.h"

#define RADIAL "fits/paper-radial.ini"

/* One CSV row of the profile. */
struct row {
  double kappa, r_m, r_tilde, alpha_z, u_z_m_s; /* the five columns */
};

/* Parses the profile CSV text into rows (at most max); returns the count. */
static int parse_rows(const char *text, struct row *rows, int max) {
  const char *line = strchr(text, '\n');
  int n = 0;
  while (line != NULL && line[1] != '\0' && n < max) {
    double v[5];
    char *end = (char *)line + 1;
    for (int i = 0; i < 5; i++) {
      errno = 0;
      v[i] = strtod(end, &end);
      assert_int_equal(errno, 0);
      if (i < 4) assert_int_equal(*end++, ',');
    }
    rows[n++] = (struct row){v[0], v[1], v[2], v[3], v[4]};
    line = strchr(end, '\n');
  }
  return n;
}

/* Runs profile with the given extra options into a temporary CSV and
 * returns its rows (malloc'd, *n set). */
static struct row *profile(const char *kappa, const char *psi, int *n) {
  char out[128];
  snprintf(out, sizeof out, "%s/p.csv", pf_test_temp_dir());
  struct pf_run r = pf_run_cli("profile", RADIAL, "--term", "F", "--kappa", kappa, "--psi",
                               psi, "--points", "51", "-o", out, NULL);
  if (r.status != 0) print_error("exit %d: %s\n", r.status, r.err);
  assert_int_equal(r.status, 0);
  pf_run_free(&r);
  char *text = pf_test_read_file(out);
  assert_non_null(text);
  struct row *rows = calloc(1000, sizeof *rows);
  *n = parse_rows(text, rows, 1000);
  free(text);
  return rows;
}

static void test_profile_is_zero_at_the_wall_for_every_kappa(void **state) {
  (void)state;
  int n;
  struct row *rows = profile("0.5,1,3,5", "2e-3", &n);
  assert_int_equal(n, 4 * 51);
  for (int k = 0; k < 4; k++) {
    const struct row *wall = &rows[51 * k + 50], *axis = &rows[51 * k];
    /* Eq. (34): the wall is at r~_a = 1 + xi_m/R_0 = 1 + 1 mm/4 mm (Table 1). */
    assert_close(wall->r_tilde, 1.25, 1e-12);
    assert_close(wall->r_m, 5e-3, 1e-12);
    assert_near(axis->r_m, 0, 0);
    /* Eq. (33): alpha_z(r~_a) = 0, so u_z vanishes at the wall, while it
     * does not on the axis. */
    assert_near(wall->u_z_m_s, 0, 1e-12 * fabs(axis->u_z_m_s));
    assert_near(wall->alpha_z, 0, 1e-12 * fabs(axis->alpha_z));
    assert_true(fabs(axis->u_z_m_s) > 1e-6);
  }
  free(rows);
}

/* Eq. (37) times u_0 Psi, written out here: u_0 = L/t_0 = 2 m/s, n = 3,
 * r~_a = 1.25 (Table 1 radial, model-notes §1); c_r = u_ref r~_a^n/(u_0
 * kappa^2) of Eq. (35) with u_ref = 1.619 cm/s (model-notes §1 table,
 * unrounded value of Table 2's 1.6 cm/s); J_0 is POSIX j0(). */
static double eq37_u_z(double kappa, double r, double psi) {
  const double u0 = 2.0, n = 3, ra = 1.25, u_ref = 1.619e-2;
  double c_r = u_ref * pow(ra, n) / (u0 * kappa * kappa);
  double alpha_z = (n + 1) * c_r / ra * (j0(kappa * r) / j0(kappa * ra) - pow(r / ra, n - 1));
  return u0 * alpha_z * psi;
}

static void test_profile_matches_eq37_at_sampled_radii(void **state) {
  (void)state;
  int n;
  struct row *rows = profile("1,3,5", "4e-3", &n);
  assert_int_equal(n, 3 * 51);
  const double kappa[] = {1, 3, 5};
  for (int k = 0; k < 3; k++) {
    for (int j = 0; j < 50; j += 7) {
      const struct row *w = &rows[51 * k + j];
      assert_close(w->kappa, kappa[k], 1e-15);
      assert_close(w->r_tilde, 1.25 * j / 50.0, 1e-12);
      /* u_ref is known to 4 digits, hence rtol 5e-4 */
      assert_close(w->u_z_m_s, eq37_u_z(kappa[k], w->r_tilde, 4e-3), 5e-4);
    }
  }
  free(rows);
}

static void test_psi_scales_the_profile_linearly(void **state) {
  (void)state;
  int n1, n2;
  struct row *a = profile("3", "1e-3", &n1), *b = profile("3", "-3e-3", &n2);
  assert_int_equal(n1, n2);
  for (int j = 0; j < n1; j++) assert_close(b[j].u_z_m_s, -3 * a[j].u_z_m_s, 1e-9);
  free(a);
  free(b);
}

static void test_profile_plot_is_a_valid_png(void **state) {
  (void)state;
  char png[128], csv[128];
  const char *dir = pf_test_temp_dir();
  snprintf(png, sizeof png, "%s/fig3.png", dir);
  snprintf(csv, sizeof csv, "%s/fig3.csv", dir);
  struct pf_run r = pf_run_cli("profile", RADIAL, "--term", "F", "--kappa", "1,3,5",
                               "-o", csv, "--plot", png, NULL);
  assert_int_equal(r.status, 0);
  pf_run_free(&r);
  FILE *f = fopen(png, "rb");
  assert_non_null(f);
  unsigned char b[8];
  assert_int_equal(fread(b, 1, 8, f), 8);
  fseek(f, 0, SEEK_END);
  long size = ftell(f);
  fclose(f);
  assert_memory_equal(b, "\x89PNG\r\n\x1a\n", 8); /* ISO/IEC 15948 §5.2 */
  assert_true(size > 10000);
}

/* Expects exit `code` and `needle` on stderr. */
static void expect_refused(int code, const char *needle, const char *a1, const char *a2,
                           const char *a3) {
  struct pf_run r = pf_run_cli("profile", RADIAL, a1, a2, a3, NULL);
  if (r.status != code || strstr(r.err, needle) == NULL)
    print_error("exit %d (want %d), stderr '%s' (want '%s')\n", r.status, code, r.err,
                needle);
  assert_int_equal(r.status, code);
  assert_non_null(strstr(r.err, needle));
  pf_run_free(&r);
}

static void test_bad_options_are_refused(void **state) {
  (void)state;
  expect_refused(2, "choose one with --term", "--kappa", "1", NULL);
  expect_refused(2, "no term 'X'", "--term", "X", NULL);
  expect_refused(2, "is not > 0", "--term", "F", "--kappa=1,0");
  expect_refused(2, "not a plain number", "--term", "F", "--kappa=1,abc");
  expect_refused(2, "--psi needs a number", "--term", "F", "--psi=x");
  expect_refused(2, ".png or .svg", "--term", "F", "--plot=a.gif");
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_profile_is_zero_at_the_wall_for_every_kappa),
      cmocka_unit_test(test_profile_matches_eq37_at_sampled_radii),
      cmocka_unit_test(test_psi_scales_the_profile_linearly),
      cmocka_unit_test(test_profile_plot_is_a_valid_png),
      cmocka_unit_test(test_bad_options_are_refused),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
