/* test_reference.c: cross-checks the C forward model (`pulsefit model`)
 * against the independent numpy/scipy reference scripts/reference/
 * pulse_model.py, written from the paper and model-notes only. Every column
 * of the CSV, at every sample, must agree to 1e-7 of the column's largest
 * magnitude, on the paper presets and the sets in tests/data/reference/.
 * The reference needs Debian's python3-scipy; without it the tests fail
 * (`make deps` installs it). */
#define _DEFAULT_SOURCE
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>

#include "helpers.h"

#define REF_PYTHON "/usr/bin/python3"
#define REF_SCRIPT "scripts/reference/pulse_model.py"
#define REF_RTOL 1e-7    /* of each column's max |value| */
#define MAX_COLS 32

/* A parsed numeric CSV: a header and a row-major table. */
struct table {
  char header[1024];  /* the header line, without the newline */
  int n_cols;         /* columns per row */
  int n_rows;         /* data rows */
  double *v;          /* n_rows * n_cols values (free with free) */
};

/* Parses CSV text: one header line, then rows of numbers. Returns 0 on
 * success, -1 (with a message printed) on anything malformed. */
static int parse_table(const char *text, struct table *t) {
  memset(t, 0, sizeof *t);
  if (text == NULL) return -1;
  const char *nl = strchr(text, '\n');
  if (nl == NULL || (size_t)(nl - text) >= sizeof t->header) return -1;
  memcpy(t->header, text, (size_t)(nl - text));
  t->n_cols = 1;
  for (const char *c = t->header; *c; c++) t->n_cols += *c == ',';
  size_t cap = 1024;
  t->v = malloc(cap * sizeof *t->v);
  const char *s = nl + 1;
  while (*s) {
    for (int j = 0; j < t->n_cols; j++) {
      char *end = NULL;
      errno = 0;
      double x = strtod(s, &end);
      char want = j + 1 < t->n_cols ? ',' : '\n';
      if (end == s || errno == ERANGE || *end != want) {
        print_error("bad CSV at row %d column %d\n", t->n_rows + 1, j + 1);
        return -1;
      }
      if ((size_t)(t->n_rows + 1) * (size_t)t->n_cols > cap) {
        cap *= 2;
        t->v = realloc(t->v, cap * sizeof *t->v);
      }
      t->v[(size_t)t->n_rows * (size_t)t->n_cols + (size_t)j] = x;
      s = end + 1;
    }
    t->n_rows++;
  }
  return 0;
}

/* Runs the Python reference on params with extra arguments (a string of
 * shell words); returns its stdout (malloc'd) or NULL, *status its exit. */
static char *run_reference(const char *params, const char *extra, int *status) {
  char cmd[1024];
  snprintf(cmd, sizeof cmd, "%s %s '%s' %s", REF_PYTHON, REF_SCRIPT, params,
           extra);
  FILE *p = popen(cmd, "r");
  if (p == NULL) return NULL;
  size_t cap = 1 << 16, n = 0, got;
  char *buf = malloc(cap);
  while ((got = fread(buf + n, 1, cap - n - 1, p)) > 0) {
    n += got;
    if (cap - n - 1 == 0) buf = realloc(buf, cap *= 2);
  }
  buf[n] = '\0';
  int st = pclose(p);
  *status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return buf;
}

/* Worst deviation of a column between two tables, over the column's max
 * |value| in the reference. *row receives the row of the worst sample. */
static double column_rel_dev(const struct table *ref, const struct table *got,
                             int j, int *row) {
  double scale = 0, worst = 0;
  *row = 0;
  for (int i = 0; i < ref->n_rows; i++)
    scale = fmax(scale, fabs(ref->v[i * ref->n_cols + j]));
  for (int i = 0; i < ref->n_rows; i++) {
    double d = fabs(ref->v[i * ref->n_cols + j] - got->v[i * got->n_cols + j]);
    if (!(d <= worst)) { worst = d; *row = i; }
  }
  return worst / fmax(scale, 1e-300);
}

/* Name of column j of a header (static buffer). */
static const char *column_name(const char *header, int j) {
  static char name[64];
  const char *s = header;
  for (int k = 0; k < j; k++) s = strchr(s, ',') + 1;
  size_t len = strcspn(s, ",");
  if (len >= sizeof name) len = sizeof name - 1;
  memcpy(name, s, len);
  name[len] = '\0';
  return name;
}

/* Runs both models on params (with --site site unless NULL) and returns the
 * worst relative column deviation; prints the worst column. Fails the test on
 * a run failure, a header mismatch or a different number of rows. */
static double compare_models(const char *params, const char *site) {
  char extra[128];
  snprintf(extra, sizeof extra, "--dt 0.001 --t-end 1%s%s",
           site ? " --site " : "", site ? site : "");
  int st = -1;
  char *ref_out = run_reference(params, extra, &st);
  if (st != 0)
    fail_msg("%s failed (status %d) on %s: is python3-scipy installed? "
             "(make deps)", REF_SCRIPT, st, params);
  struct pf_run r = site ? pf_run_cli("model", params, "--dt", "0.001",
                                      "--t-end", "1", "--site", site, NULL)
                         : pf_run_cli("model", params, "--dt", "0.001",
                                      "--t-end", "1", NULL);
  assert_int_equal(r.status, 0);
  struct table a, b;
  assert_int_equal(parse_table(ref_out, &a), 0);
  assert_int_equal(parse_table(r.out, &b), 0);
  assert_string_equal(b.header, a.header);
  assert_int_equal(b.n_rows, a.n_rows);
  assert_true(a.n_rows == 1001);
  double worst = 0;
  int worst_col = 0, worst_row = 0;
  for (int j = 0; j < a.n_cols; j++) {
    int row;
    double d = column_rel_dev(&a, &b, j, &row);
    if (d >= worst) { worst = d; worst_col = j; worst_row = row; }
  }
  print_message("  %s: worst column %s, rel dev %.2e at t = %.3f s\n", params,
                column_name(a.header, worst_col), worst,
                a.v[worst_row * a.n_cols]);
  free(a.v);
  free(b.v);
  free(ref_out);
  pf_run_free(&r);
  return worst;
}

/* The reference's own requirements: Debian's numpy and scipy. A missing
 * python3-scipy is a failure, not a skip. */
static void test_reference_has_numpy_and_scipy(void **state) {
  (void)state;
  int st = system(REF_PYTHON " -c 'import numpy, scipy.special' 2>/dev/null");
  if (!(WIFEXITED(st) && WEXITSTATUS(st) == 0))
    fail_msg("%s cannot import numpy and scipy: install python3-scipy "
             "python3-numpy (make deps)", REF_PYTHON);
}

/* Reference: pulse_model.py (independent implementation of Eqs. 21-38,
 * 57-61 from the paper), for each file below. */
static void test_paper_aorta_matches_reference(void **state) {
  (void)state;
  assert_true(compare_models("fits/paper-aorta.ini", NULL) <= REF_RTOL);
}

static void test_paper_radial_matches_reference(void **state) {
  (void)state;
  assert_true(compare_models("fits/paper-radial.ini", NULL) <= REF_RTOL);
}

/* Smooth regime: 31 rad/s oscillation, flow effect of about 4 mmHg. */
static void test_smooth_regime_matches_reference(void **state) {
  (void)state;
  assert_true(compare_models("tests/data/reference/smooth-aorta.ini", NULL) <=
              REF_RTOL);
}

/* q = 0.37 and 0.81: negative non-integer Bessel orders q - 1. */
static void test_q_below_one_matches_reference(void **state) {
  (void)state;
  assert_true(compare_models("tests/data/reference/q-below-one.ini", NULL) <=
              REF_RTOL);
}

/* q = 12 and 7.5, with t0 = 0.8 s in one term. */
static void test_large_q_matches_reference(void **state) {
  (void)state;
  assert_true(compare_models("tests/data/reference/q-large.ini", NULL) <=
              REF_RTOL);
}

/* Two sites sharing P_s, one chosen with --site; values with fit bounds. */
static void test_second_site_matches_reference(void **state) {
  (void)state;
  assert_true(compare_models("tests/data/reference/two-sites.ini", "radial") <=
              REF_RTOL);
}

/* Negative control: the tolerance is tight enough to see u_c changed by
 * 1e-5 relative (the reference runs on the original, the C model on the
 * perturbed copy). */
static void test_comparison_detects_a_small_change(void **state) {
  (void)state;
  char *text = pf_test_read_file("tests/data/reference/smooth-aorta.ini");
  assert_non_null(text);
  char *at = strstr(text, "u_c   = 4.5 m/s");
  assert_non_null(at);
  char *edited = malloc(strlen(text) + 16);
  snprintf(edited, strlen(text) + 16, "%.*su_c   = 4.500045 m/s%s",
           (int)(at - text), text, at + strlen("u_c   = 4.5 m/s"));
  const char *tmp = pf_test_write_temp(edited, ".ini");
  assert_non_null(tmp);
  int st = -1;
  char *ref_out = run_reference("tests/data/reference/smooth-aorta.ini",
                                "--dt 0.001 --t-end 1", &st);
  assert_int_equal(st, 0);
  struct pf_run r = pf_run_cli("model", tmp, "--dt", "0.001", "--t-end", "1",
                               NULL);
  assert_int_equal(r.status, 0);
  struct table a, b;
  assert_int_equal(parse_table(ref_out, &a), 0);
  assert_int_equal(parse_table(r.out, &b), 0);
  int row;
  double d = column_rel_dev(&a, &b, 4, &row);  /* Pc_mmHg */
  assert_string_equal(column_name(a.header, 4), "Pc_mmHg");
  assert_true(d > 10 * REF_RTOL);
  free(a.v);
  free(b.v);
  free(ref_out);
  free(edited);
  free(text);
  pf_run_free(&r);
  remove(tmp);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_reference_has_numpy_and_scipy),
      cmocka_unit_test(test_paper_aorta_matches_reference),
      cmocka_unit_test(test_paper_radial_matches_reference),
      cmocka_unit_test(test_smooth_regime_matches_reference),
      cmocka_unit_test(test_q_below_one_matches_reference),
      cmocka_unit_test(test_large_q_matches_reference),
      cmocka_unit_test(test_second_site_matches_reference),
      cmocka_unit_test(test_comparison_detects_a_small_change),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
