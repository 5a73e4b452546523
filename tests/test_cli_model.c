/* test_cli_model.c: `pulsefit model` and `pulsefit derive` end to end
 * through the built binary (pf_run_cli): CSV header and values, JSON keys,
 * --help/--version, usage errors (exit 2), parameter-file errors (exit 3,
 * "pulsefit: error: FILE:LINE:", no output written) and the -o guard. */
#include <dirent.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "helpers.h"

#define PA_PER_MMHG 133.322387415 /* conventional mmHg (NIST SP 811) */

/* The exact header of issue 2 for the three-term radial preset. */
static const char *RADIAL_HEADER =
    "t_s,P_mmHg,Ps_mmHg,Pb_mmHg,Pc_mmHg,u_m_s,u_F_m_s,u_R1_m_s,u_R2_m_s,R_m,tau_s_Pa";

/* Counts lines of text. */
static int count_lines(const char *s) {
  int n = 0;
  for (; *s; s++) n += *s == '\n';
  return n;
}

/* Field `col` (0-based) of line `row` (0 = header) of CSV text, as a double. */
static double csv_field(const char *text, int row, int col) {
  const char *s = text;
  for (int r = 0; r < row && s; r++) {
    s = strchr(s, '\n');
    if (s) s++;
  }
  assert_non_null(s);
  for (int c = 0; c < col; c++) {
    s = strchr(s, ',');
    assert_non_null(s);
    s++;
  }
  char *end;
  double v = strtod(s, &end);
  assert_true(end != s);
  return v;
}

static void expect_status(struct pf_run *r, int status) {
  if (r->status != status)
    print_error("exit %d (want %d); stderr: %s\n", r->status, status, r->err);
  assert_int_equal(r->status, status);
}

static void test_model_writes_the_exact_header_and_rows(void **state) {
  (void)state;
  struct pf_run r = pf_run_cli("model", "fits/paper-radial.ini", NULL);
  expect_status(&r, 0);
  size_t hl = strlen(RADIAL_HEADER);
  assert_int_equal(strncmp(r.out, RADIAL_HEADER, hl), 0);
  assert_true(r.out[hl] == '\n' || (r.out[hl] == '\r' && r.out[hl + 1] == '\n'));
  assert_int_equal(count_lines(r.out), 1 + 1001); /* 0 .. 1 s by 1 ms */
  assert_string_equal(r.err, "");
  pf_run_free(&r);

  r = pf_run_cli("model", "fits/paper-aorta.ini", "--t-end", "0.1", NULL);
  expect_status(&r, 0);
  assert_int_equal(
      strncmp(r.out, "t_s,P_mmHg,Ps_mmHg,Pb_mmHg,Pc_mmHg,u_m_s,u_F_m_s,R_m,tau_s_Pa\n",
              strlen("t_s,P_mmHg,Ps_mmHg,Pb_mmHg,Pc_mmHg,u_m_s,u_F_m_s,R_m,tau_s_Pa\n")),
      0);
  assert_int_equal(count_lines(r.out), 1 + 101);
  pf_run_free(&r);
}

/* Values: t = 0 is P_ref exactly with R = R_0 = 4 mm (no flow yet); Ps
 * follows Eq. (59) with the paper's constants in mmHg; P differs from
 * Ps + P_ref by at most 0.38 mmHg (model-notes §3); the term flows add to u. */
static void test_model_values_follow_eq59_and_eq21(void **state) {
  (void)state;
  struct pf_run r = pf_run_cli("model", "fits/paper-radial.ini", "--t-end", "500ms",
                               "--dt", "10 ms", NULL);
  expect_status(&r, 0);
  assert_int_equal(count_lines(r.out), 1 + 51);
  assert_near(csv_field(r.out, 1, 0), 0.0, 0);
  assert_near(csv_field(r.out, 1, 1), 99.0, 1e-9);
  assert_near(csv_field(r.out, 1, 9), 0.004, 1e-12);
  for (int row = 1; row <= 51; row++) {
    double t = csv_field(r.out, row, 0);
    assert_near(t, (row - 1) * 0.01, 1e-9);
    double ps = -6 * t / (t * t + 1) + (400 * t + 100 * t * t) * exp(-t / 0.182);
    assert_near(csv_field(r.out, row, 2), ps, 1e-7 * fmax(1, fabs(ps)));
    double P = csv_field(r.out, row, 1);
    assert_true(fabs(P - (ps + 99)) < 0.39);
    double u = csv_field(r.out, row, 5);
    double usum = csv_field(r.out, row, 6) + csv_field(r.out, row, 7) +
                  csv_field(r.out, row, 8);
    assert_near(u, usum, 1e-9 * fmax(1e-3, fabs(u)));
    assert_true(fabs(u) < 0.07);
    assert_near(P, ps - csv_field(r.out, row, 3) + csv_field(r.out, row, 4) + 99,
                1e-7);
  }
  /* Near the systolic peak of P_s (t = t_s = 0.182 s) P is ~126 mmHg. */
  double peak = csv_field(r.out, 1 + 18, 1);
  assert_true(peak > 125 && peak < 127);
  pf_run_free(&r);
}

static void test_model_output_file_and_site_option(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir();
  char out[128];
  snprintf(out, sizeof out, "%s/radial.csv", dir);
  struct pf_run r = pf_run_cli("model", "fits/paper-radial.ini", "--site", "radial",
                               "-o", out, "--summary", NULL);
  expect_status(&r, 0);
  assert_string_equal(r.out, "");
  assert_non_null(strstr(r.err, "max |P - (P_s + P_ref)|"));
  char *text = pf_test_read_file(out);
  assert_non_null(text);
  assert_int_equal(strncmp(text, RADIAL_HEADER, strlen(RADIAL_HEADER)), 0);
  free(text);
  remove(out);
  pf_run_free(&r);
}

/* Finds "KEY": in JSON text and returns the number after it. */
static double json_number(const char *json, const char *key) {
  char pat[80];
  snprintf(pat, sizeof pat, "\"%s\":", key);
  const char *s = strstr(json, pat);
  if (s == NULL) print_error("no key %s\n", pat);
  assert_non_null(s);
  char *end;
  double v = strtod(s + strlen(pat), &end);
  assert_true(end != s + strlen(pat));
  return v;
}

/* JSON keys carry their units; values are those of model-notes §1. */
static void test_derive_json_has_unit_keys_and_table2_values(void **state) {
  (void)state;
  struct pf_run r = pf_run_cli("derive", "fits/paper-aorta.ini", "--format", "json", NULL);
  expect_status(&r, 0);
  const char *keys[] = {"mu_b_Pa_s", "C1_N_m", "C0_Pa_m", "E_Pa", "u_a_m_s",
                        "u_b_m_s", "u_ref_m_s", "u_0_m_s", "P_0_Pa", "De_b", "Re",
                        "U_b", "U_c", "k", "beta", "zeta", "eps_b", "eta_b",
                        "u_A_m_s", "front_arrival_s", "oscillation_rad_s"};
  for (size_t i = 0; i < sizeof keys / sizeof keys[0]; i++) {
    char pat[80];
    snprintf(pat, sizeof pat, "\"%s\":", keys[i]);
    if (strstr(r.out, pat) == NULL) print_error("missing JSON key %s\n", keys[i]);
    assert_non_null(strstr(r.out, pat));
  }
  assert_non_null(strstr(r.out, "\"terms\":"));
  assert_non_null(strstr(r.out, "\"F\":"));
  /* model-notes §1, aorta F: 1303 Pa s, 325.7 N/m, 10.13 cm/s, 4.036 m/s. */
  assert_close(json_number(r.out, "mu_b_Pa_s"), 1303, 1e-3);
  assert_close(json_number(r.out, "C1_N_m"), 325.7, 1e-3);
  assert_close(json_number(r.out, "u_ref_m_s"), 0.1013, 1e-3);
  assert_close(json_number(r.out, "u_a_m_s"), 4.036, 1e-3);
  assert_close(json_number(r.out, "front_arrival_s"), 0.0124, 1e-2);
  pf_run_free(&r);
}

static void test_derive_table_lists_every_term(void **state) {
  (void)state;
  struct pf_run r = pf_run_cli("derive", "fits/paper-radial.ini", NULL);
  expect_status(&r, 0);
  assert_non_null(strstr(r.out, "R1"));
  assert_non_null(strstr(r.out, "R2"));
  const char *line = strstr(r.out, "\nmu_b");
  assert_non_null(line);
  assert_non_null(strstr(line, "3260.6"));  /* model-notes §1: 3261 */
  assert_non_null(strstr(line, "8035.05")); /* model-notes §1: 8035 */
  pf_run_free(&r);
}

static void test_help_and_version_exit_0_on_stdout(void **state) {
  (void)state;
  const char *cases[][2] = {{"--help", NULL}, {"-h", NULL}, {"model", "--help"},
                            {"derive", "--help"}, {"--version", NULL}, {"-V", NULL}};
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    struct pf_run r = pf_run_cli(cases[i][0], cases[i][1], NULL);
    expect_status(&r, 0);
    assert_true(strlen(r.out) > 0);
    assert_string_equal(r.err, "");
    if (strcmp(cases[i][0], "--version") == 0)
      assert_int_equal(strncmp(r.out, "pulsefit ", 9), 0);
    else if (cases[i][0][0] != '-' || cases[i][0][1] != 'V')
      assert_int_equal(strncmp(r.out, "Usage: pulsefit", 15), 0);
    pf_run_free(&r);
  }
  struct pf_run r = pf_run_cli("model", "--help", NULL);
  const char *opts[] = {"--site", "--t-end", "--dt", "--output", "--summary"};
  for (size_t i = 0; i < 5; i++) assert_non_null(strstr(r.out, opts[i]));
  pf_run_free(&r);
}

static void test_usage_errors_exit_2(void **state) {
  (void)state;
  const char *cases[][6] = {
      {NULL},
      {"frobnicate", NULL},
      {"model", NULL},
      {"model", "fits/paper-radial.ini", "fits/paper-aorta.ini", NULL},
      {"model", "fits/paper-radial.ini", "--bogus", NULL},
      {"model", "fits/paper-radial.ini", "--t-end", "-1", NULL},
      {"model", "fits/paper-radial.ini", "--dt", "abc", NULL},
      {"model", "fits/paper-radial.ini", "--dt", "3 mm", NULL},
      {"model", "fits/paper-radial.ini", "--site", "femoral", NULL},
      {"model", "fits/paper-radial.ini", "-o", NULL},
      {"derive", NULL},
      {"derive", "fits/paper-radial.ini", "--format", "xml", NULL},
  };
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    const char *const *a = cases[i]; /* unused slots are NULL */
    struct pf_run r = pf_run_cli(a[0], a[1], a[2], a[3], a[4], NULL);
    if (r.status != 2) print_error("case %zu (%s %s)\n", i, a[0], a[0] ? a[1] : "");
    expect_status(&r, 2);
    if (i > 0) assert_non_null(strstr(r.err, "pulsefit: error: "));
    pf_run_free(&r);
  }
}

/* A one-site, one-term parameter file with lines 5 (u_c) and 15 (kappa)
 * given; written to a temporary .ini file. */
static const char *param_file(const char *u_c_line, const char *kappa_line) {
  char text[1024];
  snprintf(text, sizeof text,
           "; test file\n"                                        /* 1 */
           "[site radial]\nrho_b = 1000 kg/m^3\nP_ref = 99 mmHg\n" /* 2-4 */
           "%s\n"                                                 /* 5 */
           "[solitary]\nb1 = -6\nb2 = 400\nb3 = 100\nt_s = 0.182 s\n"
           "t0 = 1 s\n"                                           /* 6-11 */
           "[term F]\nq = 4\nc = 74.7e-4\n"                       /* 12-14 */
           "%s\n"                                                 /* 15 */
           "n = 3\nsigma0 = 0.3\ngamma = 50.6e-5\nt0 = 1 s\nt_b = 40 ms\n"
           "L = 2 m\nh = 0.5 mm\nz = 40 cm\nxi_m = 1 mm\nR0 = 4 mm\n",
           u_c_line, kappa_line);
  return pf_test_write_temp(text, ".ini");
}

/* Number of entries in dir besides . and .. */
static int dir_entries(const char *dir) {
  DIR *d = opendir(dir);
  assert_non_null(d);
  int n = 0;
  for (struct dirent *e; (e = readdir(d)) != NULL;)
    n += strcmp(e->d_name, ".") != 0 && strcmp(e->d_name, "..") != 0;
  closedir(d);
  return n;
}

static void expect_input_error(const char *cmd, const char *path, long line,
                               const char *needle) {
  const char *dir = pf_test_temp_dir();
  char out[128], prefix[256];
  snprintf(out, sizeof out, "%s/out.csv", dir);
  struct pf_run r = pf_run_cli(cmd, path, "-o", out, NULL);
  expect_status(&r, 3);
  if (line > 0)
    snprintf(prefix, sizeof prefix, "pulsefit: error: %s:%ld: ", path, line);
  else
    snprintf(prefix, sizeof prefix, "pulsefit: error: %s", path);
  if (strncmp(r.err, prefix, strlen(prefix)) != 0)
    print_error("stderr '%s', want prefix '%s'\n", r.err, prefix);
  assert_int_equal(strncmp(r.err, prefix, strlen(prefix)), 0);
  assert_non_null(strstr(r.err, needle));
  assert_int_equal(count_lines(r.err), 1);
  assert_false(pf_test_exists(out));
  assert_int_equal(dir_entries(dir), 0); /* no temporary left behind either */
  assert_string_equal(r.out, "");
  pf_run_free(&r);
}

static void test_parameter_file_errors_exit_3_with_file_line_and_no_output(void **state) {
  (void)state;
  const char *good = param_file("u_c = 78.5 cm/s", "kappa = 1");
  struct pf_run r = pf_run_cli("derive", good, NULL);
  expect_status(&r, 0); /* the template itself is valid */
  pf_run_free(&r);
  const char *bad = param_file("u_c = 78.5 mm", "kappa = 1");
  expect_input_error("model", bad, 5, "u_c");
  expect_input_error("derive", bad, 5, "u_c");
  const char *unknown = param_file("u_c = 78.5 cm/s", "kapa = 1");
  expect_input_error("model", unknown, 15, "unknown key 'kapa'");
  /* eps_b^2 <= 0 (kappa tiny): reported at the [term F] header, line 12. */
  const char *epsf = param_file("u_c = 78.5 cm/s", "kappa = 1e-4");
  expect_input_error("model", epsf, 12, "Eq. (24) needs eps_b > 0");
  expect_input_error("derive", epsf, 12, "term F");
  /* A file that does not exist is invalid input too. */
  expect_input_error("model", "/nonexistent/params.ini", 0, "");
}

static void test_output_refuses_to_overwrite_the_parameter_file(void **state) {
  (void)state;
  char *orig = pf_test_read_file("fits/paper-radial.ini");
  assert_non_null(orig);
  const char *copy = pf_test_write_temp(orig, ".ini");
  const char *cmds[] = {"model", "derive"};
  for (int i = 0; i < 2; i++) {
    struct pf_run r = pf_run_cli(cmds[i], copy, "-o", copy, NULL);
    expect_status(&r, 2);
    assert_non_null(strstr(r.err, "would overwrite the parameter file"));
    char *now = pf_test_read_file(copy);
    assert_string_equal(now, orig);
    free(now);
    pf_run_free(&r);
  }
  remove(copy);
  free(orig);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_model_writes_the_exact_header_and_rows),
      cmocka_unit_test(test_model_values_follow_eq59_and_eq21),
      cmocka_unit_test(test_model_output_file_and_site_option),
      cmocka_unit_test(test_derive_json_has_unit_keys_and_table2_values),
      cmocka_unit_test(test_derive_table_lists_every_term),
      cmocka_unit_test(test_help_and_version_exit_0_on_stdout),
      cmocka_unit_test(test_usage_errors_exit_2),
      cmocka_unit_test(test_parameter_file_errors_exit_3_with_file_line_and_no_output),
      cmocka_unit_test(test_output_refuses_to_overwrite_the_parameter_file),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
