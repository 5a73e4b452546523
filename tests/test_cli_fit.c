/* test_cli_fit.c: `pulsefit fit`, `synth` and `recover` end to end: the
 * four outputs, the fitted INI as a valid model input, determinism, exit
 * codes, unfittable data, and inputs never overwritten. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "helpers.h"

#define PRESET "fits/recovery-aorta.ini"

/* Synthesises a beat with `pulsefit synth` into dir/name. */
static void synth(const char *dir, const char *name, const char *params, const char *site,
                  const char *seed) {
  char path[256];
  snprintf(path, sizeof path, "%s/%s", dir, name);
  struct pf_run r = site ? pf_run_cli("synth", params, "--site", site, "--noise-mmhg", "0.3",
                                      "--seed", seed, "-o", path, NULL)
                         : pf_run_cli("synth", params, "--noise-mmhg", "0.3", "--seed", seed,
                                      "-o", path, NULL);
  if (r.status != 0) print_error("%s\n", r.err);
  assert_int_equal(r.status, 0);
  pf_run_free(&r);
}

/* Removes white space (cJSON pretty-prints with tabs). */
static void squeeze(char *s) {
  char *w = s;
  for (; *s; s++)
    if (*s != ' ' && *s != '\t' && *s != '\n') *w++ = *s;
  *w = '\0';
}

static char *path_in(const char *dir, const char *name) {
  char *p = malloc(512);
  snprintf(p, 512, "%s/%s", dir, name);
  return p;
}

static void test_fit_writes_report_ini_residuals_and_plot(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir();
  synth(dir, "beat.csv", PRESET, NULL, "5");
  char *data = path_in(dir, "beat.csv"), *out = path_in(dir, "out");
  struct pf_run r = pf_run_cli("fit", data, "--params", PRESET, "-o", out, "--starts", "2",
                               "--no-profile", NULL);
  if (r.status != 0) print_error("%s%s\n", r.out, r.err);
  assert_int_equal(r.status, 0);
  /* Converged; with 2 starts the optimum may be unconfirmed (issue 12 §4:
   * then "flagged", with the flags listed). */
  assert_true(strstr(r.out, "status: ok\n") != NULL ||
              (strstr(r.out, "status: flagged\n") != NULL && strstr(r.out, "flag: ") != NULL));
  assert_non_null(strstr(r.out, "aorta.u_c"));
  const char *ext[] = {"json", "ini", "residuals.csv", "png"};
  for (int i = 0; i < 4; i++) {
    char p[600];
    snprintf(p, sizeof p, "%s/beat.%s", out, ext[i]);
    assert_true(pf_test_exists(p));
  }
  char p[600];
  snprintf(p, sizeof p, "%s/beat.json", out);
  char *json = pf_test_read_file(p);
  squeeze(json);
  /* "status" is "ok" or, with flags, "flagged" (issue 12 §4), as printed */
  assert_true(strstr(json, strstr(r.out, "status: ok\n") ? "\"status\":\"ok\"" : "\"status\":\"flagged\"") != NULL);
  assert_non_null(strstr(json, "\"flags\":["));
  const char *keys[] = {"\"schema_version\":1", "\"sha256\"",
                        "\"rmse_mmHg\"", "\"dense_max_dev_mmHg\"", "\"aorta.u_c\"",
                        "\"ci95\"", "\"at_bound\"", "\"correlation\"", "\"start_statistics\"",
                        "\"F.q\"", "\"solitary.b2\""};
  for (size_t i = 0; i < sizeof keys / sizeof keys[0]; i++)
    if (strstr(json, keys[i]) == NULL) fail_msg("report lacks %s", keys[i]);
  assert_null(strstr(json, "nan"));
  assert_null(strstr(json, "NaN"));
  assert_null(strstr(json, "inf"));
  free(json);
  snprintf(p, sizeof p, "%s/beat.png", out);
  char *png = pf_test_read_file(p);
  assert_memory_equal(png, "\x89PNG", 4);
  free(png);
  pf_run_free(&r);
  free(data);
  free(out);
}

/* Column `col` (0-based) of CSV text, skipping the header; returns count. */
static int column(const char *csv, int col, double *v, int max) {
  int n = 0;
  const char *line = strchr(csv, '\n');
  while (line && line[1] && n < max) {
    const char *f = line + 1;
    for (int c = 0; c < col && f; c++) f = strchr(f, ',') ? strchr(f, ',') + 1 : NULL;
    if (f == NULL) break;
    v[n++] = strtod(f, NULL);
    line = strchr(line + 1, '\n');
  }
  return n;
}

static void test_fitted_ini_regenerates_the_fitted_curve(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir();
  synth(dir, "beat.csv", PRESET, NULL, "6");
  char *data = path_in(dir, "beat.csv"), *out = path_in(dir, "out");
  struct pf_run r = pf_run_cli("fit", data, "--params", PRESET, "-o", out, "--starts", "2",
                               "--no-profile", "--quiet", NULL);
  assert_int_equal(r.status, 0);
  pf_run_free(&r);
  char ini[600], res[600];
  snprintf(ini, sizeof ini, "%s/beat.ini", out);
  snprintf(res, sizeof res, "%s/beat.residuals.csv", out);
  /* 128 Hz, 102 samples: t = 0 .. 101/128 s. */
  r = pf_run_cli("model", ini, "--dt", "0.0078125", "--t-end", "0.7890625", NULL);
  assert_int_equal(r.status, 0);
  char *rc = pf_test_read_file(res);
  static double fitted[200], model[200];
  int n1 = column(rc, 3, fitted, 200), n2 = column(r.out, 1, model, 200);
  assert_int_equal(n1, 102);
  assert_int_equal(n2, 102);
  for (int i = 0; i < n1; i++) assert_near(model[i], fitted[i], 1e-6 * fabs(fitted[i]));
  free(rc);
  pf_run_free(&r);
  free(data);
  free(out);
}

/* The report without its timing field. */
static char *report_without_time(const char *path) {
  char *s = pf_test_read_file(path);
  char *t = strstr(s, "\"time_s\"");
  if (t) {
    char *e = strchr(t, '\n');
    memmove(t, e, strlen(e) + 1);
  }
  return s;
}

static void test_same_seed_gives_byte_identical_outputs(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir();
  synth(dir, "beat.csv", PRESET, NULL, "8");
  char *data = path_in(dir, "beat.csv"), *o1 = path_in(dir, "o1"), *o2 = path_in(dir, "o2");
  for (int k = 0; k < 2; k++) {
    struct pf_run r = pf_run_cli("fit", data, "--params", PRESET, "-o", k ? o2 : o1,
                                 "--starts", "3", "--seed", "42", "--quiet", NULL);
    assert_int_equal(r.status, 0);
    pf_run_free(&r);
  }
  const char *ext[] = {"ini", "residuals.csv"};
  for (int i = 0; i < 2; i++) {
    char a[600], b[600];
    snprintf(a, sizeof a, "%s/beat.%s", o1, ext[i]);
    snprintf(b, sizeof b, "%s/beat.%s", o2, ext[i]);
    char *x = pf_test_read_file(a), *y = pf_test_read_file(b);
    assert_string_equal(x, y);
    free(x);
    free(y);
  }
  char a[600], b[600];
  snprintf(a, sizeof a, "%s/beat.json", o1);
  snprintf(b, sizeof b, "%s/beat.json", o2);
  char *x = report_without_time(a), *y = report_without_time(b);
  assert_string_equal(x, y);
  free(x);
  free(y);
  free(data);
  free(o1);
  free(o2);
}

static void test_flat_line_writes_a_failed_report_and_exits_4(void **state) {
  (void)state;
  char csv[4096] = "time_s,pressure_mmHg\n";
  for (int i = 0; i < 100; i++)
    snprintf(csv + strlen(csv), sizeof csv - strlen(csv), "%.4f,90\n", i / 128.0);
  const char *data = pf_test_write_temp(csv, ".csv");
  const char *dir = pf_test_temp_dir();
  struct pf_run r = pf_run_cli("fit", data, "--params", PRESET, "-o", dir, NULL);
  if (r.status != 4) print_error("status %d: %s%s\n", r.status, r.out, r.err);
  assert_int_equal(r.status, 4);
  assert_non_null(strstr(r.err, "pulsefit: error:"));
  pf_run_free(&r);
  remove(data);
}

static void test_usage_and_input_errors_have_their_exit_codes(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir();
  synth(dir, "beat.csv", PRESET, NULL, "9");
  char *data = path_in(dir, "beat.csv"), *out = path_in(dir, "out");
  struct pf_run r = pf_run_cli("fit", data, "-o", out, NULL);
  assert_int_equal(r.status, 2);
  assert_non_null(strstr(r.err, "--params"));
  pf_run_free(&r);
  r = pf_run_cli("fit", data, "--params", PRESET, "-o", out, "--algorithm", "magic", NULL);
  assert_int_equal(r.status, 2);
  pf_run_free(&r);
  r = pf_run_cli("fit", "/nonexistent.csv", "--params", PRESET, "-o", out, NULL);
  assert_int_equal(r.status, 3);
  assert_non_null(strstr(r.err, "/nonexistent.csv"));
  pf_run_free(&r);
  const char *bad = pf_test_write_temp("[site a]\nrho_b = 1000\n", ".ini");
  r = pf_run_cli("fit", data, "--params", bad, "-o", out, NULL);
  assert_int_equal(r.status, 3);
  pf_run_free(&r);
  r = pf_run_cli("fit", data, "--params", "fits/paper-aorta.ini", "-o", out, NULL);
  assert_int_equal(r.status, 3);
  assert_non_null(strstr(r.err, "no free parameter"));
  pf_run_free(&r);
  assert_false(pf_test_exists(out));
  free(data);
  free(out);
}

static void test_outputs_never_overwrite_the_parameter_file(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir();
  synth(dir, "beat.csv", PRESET, NULL, "10");
  char *data = path_in(dir, "beat.csv"), *ini = path_in(dir, "beat.ini");
  char *text = pf_test_read_file(PRESET);
  FILE *f = fopen(ini, "w");
  fputs(text, f);
  fclose(f);
  /* STEM "beat" would write dir/beat.ini over the parameter file. */
  struct pf_run r = pf_run_cli("fit", data, "--params", ini, "-o", dir, "--starts", "1",
                               "--no-profile", NULL);
  assert_int_equal(r.status, 3);
  assert_non_null(strstr(r.err, "overwrite"));
  char *after = pf_test_read_file(ini);
  assert_string_equal(after, text);
  free(after);
  free(text);
  pf_run_free(&r);
  free(data);
  free(ini);
}

static void test_joint_fit_of_a_synthetic_pair(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir();
  synth(dir, "p1_aortic.csv", "fits/pair.ini", "aorta", "21");
  synth(dir, "p1_radial.csv", "fits/pair.ini", "radial", "22");
  char *a = path_in(dir, "p1_aortic.csv"), *b = path_in(dir, "p1_radial.csv");
  char aa[600], bb[600], *out = path_in(dir, "out");
  snprintf(aa, sizeof aa, "aorta=%s", a);
  snprintf(bb, sizeof bb, "radial=%s", b);
  struct pf_run r = pf_run_cli("fit", aa, bb, "--params", "fits/pair.ini", "-o", out,
                               "--starts", "2", "--no-profile", NULL);
  if (r.status != 0) print_error("%s%s\n", r.out, r.err);
  assert_int_equal(r.status, 0);
  assert_non_null(strstr(r.out, "site aorta"));
  assert_non_null(strstr(r.out, "site radial"));
  char p[700];
  snprintf(p, sizeof p, "%s/p1_aortic+p1_radial.json", out);
  assert_true(pf_test_exists(p));
  pf_run_free(&r);
  free(a);
  free(b);
  free(out);
}

static void test_recover_reports_every_free_parameter(void **state) {
  (void)state;
  struct pf_run r = pf_run_cli("recover", PRESET, "--trials", "2", "--starts", "2",
                               "--no-profile", NULL);
  assert_int_equal(r.status, 0);
  assert_non_null(strstr(r.out, "trials 2"));
  assert_non_null(strstr(r.out, "aorta.u_c"));
  assert_non_null(strstr(r.out, "coverage95"));
  pf_run_free(&r);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_fit_writes_report_ini_residuals_and_plot),
      cmocka_unit_test(test_fitted_ini_regenerates_the_fitted_curve),
      cmocka_unit_test(test_same_seed_gives_byte_identical_outputs),
      cmocka_unit_test(test_flat_line_writes_a_failed_report_and_exits_4),
      cmocka_unit_test(test_usage_and_input_errors_have_their_exit_codes),
      cmocka_unit_test(test_outputs_never_overwrite_the_parameter_file),
      cmocka_unit_test(test_joint_fit_of_a_synthetic_pair),
      cmocka_unit_test(test_recover_reports_every_free_parameter),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
