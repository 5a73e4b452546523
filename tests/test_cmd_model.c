/* test_cmd_model.c: the `pulsefit model` command beyond its CSV columns:
 * --vary sweeps give the same rows as separate runs, --plot writes valid
 * PNG and SVG files, and bad options or values give the documented exit
 * codes and write nothing. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "helpers.h"

/* A one-site, one-term file with u_c and q filled in by params(). */
static const char *TEMPLATE =
    "[site radial]\n"
    "rho_b = 1000 kg/m^3\n"
    "P_ref = 99 mmHg\n"
    "u_c   = %s\n"
    "[solitary]\n"
    "b1 = -6 mmHg*s\nb2 = 400 mmHg/s\nb3 = 100 mmHg/s^2\nt_s = 0.182 s\nt0 = 1 s\n"
    "[term F]\n"
    "q = %s\nc = 74.7e-4\nkappa = 1\nn = 3\nsigma0 = 0.3\ngamma = 50.6e-5\n"
    "t0 = 1 s\nt_b = 40 ms\nL = 2 m\nh = 0.5 mm\nz = 40 cm\nxi_m = 1 mm\nR0 = 4 mm\n";

/* A temporary parameter file with the given u_c and q texts. */
static const char *params(const char *u_c, const char *q) {
  char text[2048];
  snprintf(text, sizeof text, TEMPLATE, u_c, q);
  return pf_test_write_temp(text, ".ini");
}

/* Runs `pulsefit model FILE --t-end 0.25 -o OUT [extra...]` and returns the
 * CSV text (malloc'd), or NULL on a non-zero exit. */
static char *model_csv(const char *file, const char *out, const char *x1, const char *x2) {
  struct pf_run r = pf_run_cli("model", file, "--t-end", "0.25", "-o", out, x1, x2, NULL);
  if (r.status != 0) print_error("exit %d: %s\n", r.status, r.err);
  int ok = r.status == 0;
  pf_run_free(&r);
  return ok ? pf_test_read_file(out) : NULL;
}

/* Checks that the rows of sweep whose first field is `value` are, after
 * that field, exactly the data rows of single; and the headers agree. */
static void expect_block(const char *sweep, const char *value, const char *single,
                         const char *column) {
  const char *s_nl = strchr(sweep, '\n'), *o_nl = strchr(single, '\n');
  size_t col = strlen(column);
  assert_true(strncmp(sweep, column, col) == 0 && sweep[col] == ',');
  assert_int_equal(s_nl - (sweep + col + 1), o_nl - single);
  assert_true(strncmp(sweep + col + 1, single, (size_t)(o_nl - single)) == 0);
  size_t vlen = strlen(value), rows = 0;
  const char *want = o_nl + 1;
  for (const char *line = s_nl + 1; *line != '\0'; line = strchr(line, '\n') + 1) {
    const char *nl = strchr(line, '\n');
    if (strncmp(line, value, vlen) != 0 || line[vlen] != ',') continue;
    const char *wnl = strchr(want, '\n');
    assert_non_null(wnl);
    assert_int_equal(nl - (line + vlen + 1), wnl - want);
    assert_true(strncmp(line + vlen + 1, want, (size_t)(wnl - want)) == 0);
    want = wnl + 1;
    rows++;
  }
  assert_int_equal(*want, '\0'); /* every row of the single run was matched */
  assert_int_equal(rows, 251);
}

static void test_u_c_sweep_equals_separate_runs(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir();
  char out[128], one[128];
  snprintf(out, sizeof out, "%s/sweep.csv", dir);
  snprintf(one, sizeof one, "%s/one.csv", dir);
  char *sweep = model_csv(params("78.5 cm/s", "4"), out, "--vary", "radial.u_c=4,600cm/s,8m/s");
  assert_non_null(sweep);
  const char *u_c[] = {"4 m/s", "6 m/s", "8 m/s"}, *si[] = {"4", "6", "8"};
  for (int i = 0; i < 3; i++) {
    char *single = model_csv(params(u_c[i], "4"), one, NULL, NULL);
    assert_non_null(single);
    expect_block(sweep, si[i], single, "radial.u_c_m_s");
    free(single);
  }
  free(sweep);
}

static void test_dimensionless_sweep_equals_separate_runs(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir();
  char out[128], one[128];
  snprintf(out, sizeof out, "%s/sweep.csv", dir);
  snprintf(one, sizeof one, "%s/one.csv", dir);
  char *sweep = model_csv(params("5 m/s", "4"), out, "--vary", "F.q=2.25,16");
  assert_non_null(sweep);
  const char *q[] = {"2.25", "16"};
  for (int i = 0; i < 2; i++) {
    char *single = model_csv(params("5 m/s", q[i]), one, NULL, NULL);
    assert_non_null(single);
    expect_block(sweep, q[i], single, "F.q");
    free(single);
  }
  free(sweep);
}

/* 1 when path starts with the PNG signature (ISO/IEC 15948 §5.2) and is
 * larger than min bytes. */
static int is_png(const char *path, long min) {
  FILE *f = fopen(path, "rb");
  unsigned char b[8] = {0};
  int ok = f != NULL && fread(b, 1, 8, f) == 8 && memcmp(b, "\x89PNG\r\n\x1a\n", 8) == 0;
  if (f != NULL) {
    fseek(f, 0, SEEK_END);
    ok = ok && ftell(f) > min;
    fclose(f);
  }
  return ok;
}

static void test_plots_of_each_quantity_are_valid_files(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir(), *file = params("5 m/s", "4");
  const char *q[] = {"P", "u", "tau_s", "R"};
  char png[128], svg[128], csv[128];
  snprintf(csv, sizeof csv, "%s/m.csv", dir);
  for (int i = 0; i < 4; i++) {
    snprintf(png, sizeof png, "%s/%s.png", dir, q[i]);
    struct pf_run r = pf_run_cli("model", file, "-o", csv, "--plot", png, "--quantity",
                                 q[i], NULL);
    assert_int_equal(r.status, 0);
    pf_run_free(&r);
    assert_true(is_png(png, 10000));
  }
  snprintf(svg, sizeof svg, "%s/sweep.svg", dir);
  struct pf_run r = pf_run_cli("model", file, "-o", csv, "--plot", svg, "--vary",
                               "radial.u_c=4,5,8,16m/s", NULL);
  assert_int_equal(r.status, 0);
  pf_run_free(&r);
  char *text = pf_test_read_file(svg);
  assert_non_null(text);
  assert_true(strncmp(text, "<?xml", 5) == 0);
  assert_non_null(strstr(text, "<svg"));
  assert_non_null(strstr(text, "</svg>"));
  assert_true(strlen(text) > 10000);
  free(text);
}

/* Runs model with the given options and expects exit code `code`, a
 * one-line error containing `needle`, and no file in the output dir. */
static void expect_refused(int code, const char *needle, const char *a1, const char *a2) {
  const char *dir = pf_test_temp_dir(), *file = params("5 m/s", "4");
  char csv[128], png[128];
  snprintf(csv, sizeof csv, "%s/m.csv", dir);
  snprintf(png, sizeof png, "%s/m.png", dir);
  struct pf_run r = pf_run_cli("model", file, "-o", csv, "--plot", png, a1, a2, NULL);
  if (r.status != code || strstr(r.err, needle) == NULL)
    print_error("exit %d (want %d), stderr '%s' (want '%s')\n", r.status, code, r.err,
                needle);
  assert_int_equal(r.status, code);
  assert_non_null(strstr(r.err, needle));
  assert_true(strncmp(r.err, "pulsefit: error: ", 17) == 0);
  pf_run_free(&r);
  assert_false(pf_test_exists(csv));
  assert_false(pf_test_exists(png));
}

static void test_bad_sweeps_and_plot_options_are_refused(void **state) {
  (void)state;
  expect_refused(2, "no parameter 'radial.nope'", "--vary", "radial.nope=1,2");
  expect_refused(2, "is not a velocity", "--vary", "radial.u_c=1,2kg");
  expect_refused(2, "not a whole number", "--vary", "F.n=1.5");
  expect_refused(2, "NAME=V1,V2", "--vary", "radial.u_c");
  expect_refused(2, "--quantity is P, u, tau_s or R", "--quantity", "pressure");
  expect_refused(3, "outside its domain", "--vary", "radial.u_c=4,-1m/s");
  expect_refused(3, "Eq. (24)", "--vary", "F.kappa=1,1e-9");
}

static void test_plot_needs_png_or_svg_and_a_writable_place(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir(), *file = params("5 m/s", "4");
  char path[160];
  snprintf(path, sizeof path, "%s/m.pdf", dir);
  struct pf_run r = pf_run_cli("model", file, "--plot", path, NULL);
  assert_int_equal(r.status, 2);
  assert_non_null(strstr(r.err, ".png or .svg"));
  pf_run_free(&r);
  snprintf(path, sizeof path, "%s/missing/m.png", dir);
  char csv[128];
  snprintf(csv, sizeof csv, "%s/m.csv", dir);
  r = pf_run_cli("model", file, "-o", csv, "--plot", path, NULL);
  assert_int_equal(r.status, 1);
  assert_non_null(strstr(r.err, "m.png"));
  pf_run_free(&r);
  assert_false(pf_test_exists(path));
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_u_c_sweep_equals_separate_runs),
      cmocka_unit_test(test_dimensionless_sweep_equals_separate_runs),
      cmocka_unit_test(test_plots_of_each_quantity_are_valid_files),
      cmocka_unit_test(test_bad_sweeps_and_plot_options_are_refused),
      cmocka_unit_test(test_plot_needs_png_or_svg_and_a_writable_place),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
