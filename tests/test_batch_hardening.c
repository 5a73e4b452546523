/* test_batch_hardening.c: the batch items of the hardening issue
 * (../shared/repro/README.md), each failing before its fix:
 * - #10 an output that cannot be written (here a folder where the plot
 *   goes; a full disk in the reproducer) is no fit result: the row has no
 *   outputs, the progress line gives the reason, and --resume fits it again;
 * - #11 an input id that is a batch output's name (summary.json from
 *   summary.json.csv, summary.csv in a manifest) is refused before any fit;
 * - #12 --recursive visits each real folder once: a link back up fits the
 *   recording once, not 33 times;
 * - a newline in a file name does not split a progress line;
 * - column names: Pa*s is Pa_x_s and Pa/s is Pa_s, in summary.csv, in
 *   `model --vary` and in `derive`'s keys (mu_b_Pa_x_s). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "helpers.h"

#define FAST "--starts", "2", "--profile", "off", "--maxeval", "3000", "-j", "2"


static char *read_at(const char *dir, const char *name) {
  char p[1200];
  snprintf(p, sizeof p, "%s/%s", dir, name);
  return pf_test_read_file(p);
}

static int lines(const char *s) {
  int n = 0;
  for (; s && *s; s++) n += *s == '\n';
  return n;
}

static void test_write_failure_is_refitted_by_resume(void **state) {
  (void)state;
  const char *tmp = pf_test_temp_dir();
  char in[512], out[512], path[1200];
  pf_test_study_dir(tmp, "in", "g0.csv", in, sizeof in);
  snprintf(out, sizeof out, "%s/out", tmp);
  snprintf(path, sizeof path, "%s/g0", out);
  assert_int_equal(mkdir(out, 0755), 0);
  assert_int_equal(mkdir(path, 0755), 0);
  snprintf(path, sizeof path, "%s/g0/g0.png", out); /* the plot cannot be written */
  assert_int_equal(mkdir(path, 0755), 0);
  struct pf_run r = pf_run_cli("batch", in, "--params", "fits/aorta.ini", "-o", out, FAST, NULL);
  assert_int_equal(r.status, 4);
  assert_non_null(strstr(r.err, "g0: failed: "));
  assert_non_null(strstr(r.err, "could not be written"));
  pf_run_free(&r);
  char *row = read_at(out, "g0/row.csv");
  assert_non_null(row);
  assert_non_null(strstr(row, ",error,"));
  assert_null(strstr(row, "outputs"));
  free(row);
  assert_int_equal(rmdir(path), 0); /* space again */
  r = pf_run_cli("batch", in, "--params", "fits/aorta.ini", "-o", out, FAST, "--resume", NULL);
  if (r.status != 0) fail_msg("resume exit %d: %s", r.status, r.err);
  assert_null(strstr(r.err, "up to date"));
  pf_run_free(&r);
  row = read_at(out, "g0/row.csv");
  assert_true(strstr(row, ",ok,") || strstr(row, ",flagged,")); /* converged (issue 12 §4) */
  free(row);
}

static void test_id_of_an_output_name_is_refused_before_any_fit(void **state) {
  (void)state;
  const char *tmp = pf_test_temp_dir();
  char in[512], out[512], path[1200];
  pf_test_study_dir(tmp, "rs", "summary.json.csv", in, sizeof in);
  snprintf(out, sizeof out, "%s/out", tmp);
  snprintf(path, sizeof path, "%s/a.csv", in);
  pf_test_synth(path);
  struct pf_run r = pf_run_cli("batch", in, "--params", "fits/aorta.ini", "-o", out, FAST, NULL);
  assert_int_equal(r.status, 3);
  assert_non_null(strstr(r.err, "input id 'summary.json'"));
  pf_run_free(&r);
  snprintf(path, sizeof path, "%s/a", out);
  assert_false(pf_test_exists(path)); /* refused at the start */
  snprintf(path, sizeof path, "%s/m.csv", in);
  FILE *f = fopen(path, "w");
  assert_non_null(f);
  fputs("id,aorta\nsummary.csv,a.csv\n", f);
  fclose(f);
  r = pf_run_cli("batch", "--manifest", path, "--params", "fits/aorta.ini", "-o", out, FAST, NULL);
  assert_int_equal(r.status, 3);
  assert_non_null(strstr(r.err, "input id 'summary.csv'"));
  pf_run_free(&r);
}

static void test_recursive_visits_each_folder_once(void **state) {
  (void)state;
  const char *tmp = pf_test_temp_dir();
  char a[512], path[1200], out[512];
  snprintf(a, sizeof a, "%s/A", tmp);
  snprintf(out, sizeof out, "%s/outA", tmp);
  assert_int_equal(mkdir(a, 0755), 0);
  snprintf(path, sizeof path, "%s/sub", a);
  assert_int_equal(mkdir(path, 0755), 0);
  snprintf(path, sizeof path, "%s/sub/x.csv", a);
  pf_test_synth(path);
  snprintf(path, sizeof path, "%s/g.csv", a);
  pf_test_synth(path);
  snprintf(path, sizeof path, "%s/sub/up", a); /* a loop */
  assert_int_equal(symlink("..", path), 0);
  snprintf(path, sizeof path, "%s/sublink", a); /* a second way into sub */
  assert_int_equal(symlink("sub", path), 0);
  struct pf_run r = pf_run_cli("batch", a, "-r", "--params", "fits/aorta.ini", "-o", out, FAST, "-q", NULL);
  assert_int_equal(r.status, 0);
  pf_run_free(&r);
  char *sum = read_at(out, "summary.csv");
  assert_non_null(sum);
  assert_int_equal(lines(sum), 3); /* header, g, sub_x */
  free(sum);
}

static void test_newline_in_a_file_name_stays_on_one_progress_line(void **state) {
  (void)state;
  const char *tmp = pf_test_temp_dir();
  char in[512], out[512], path[1200];
  pf_test_study_dir(tmp, "nl", NULL, in, sizeof in);
  snprintf(out, sizeof out, "%s/out", tmp);
  snprintf(path, sizeof path, "%s/a\nb.csv", in);
  FILE *f = fopen(path, "w");
  assert_non_null(f);
  fputs("t_s,p_mmHg\n0,80\nfoo,bar\n", f);
  fclose(f);
  struct pf_run r = pf_run_cli("batch", in, "--params", "fits/aorta.ini", "-o", out, FAST, NULL);
  assert_int_equal(r.status, 4);
  const char *l = strstr(r.err, "batch: 1/1 a?b: failed: ");
  if (l == NULL) fail_msg("no one-line progress in: %s", r.err);
  const char *why = l + strlen("batch: 1/1 a?b: failed: ");
  assert_true(*why != '\n' && *why != '\0'); /* a reason, on the same line */
  pf_run_free(&r);
}

static void test_column_names_keep_times_and_per_apart(void **state) {
  (void)state;
  const char *tmp = pf_test_temp_dir();
  char in[512], out[512];
  pf_test_study_dir(tmp, "in", "g.csv", in, sizeof in);
  snprintf(out, sizeof out, "%s/out", tmp);
  struct pf_run r = pf_run_cli("batch", in, "--params", "fits/aorta.ini", "-o", out, FAST, "-q", NULL);
  assert_int_equal(r.status, 0);
  pf_run_free(&r);
  char *sum = read_at(out, "summary.csv");
  assert_non_null(sum);
  assert_non_null(strstr(sum, ",solitary.b1_Pa_x_s,"));      /* Pa*s */
  assert_non_null(strstr(sum, ",solitary.b1_stderr_Pa_x_s,"));
  assert_non_null(strstr(sum, ",solitary.b2_Pa_s,"));        /* Pa/s */
  assert_null(strstr(sum, "b1_Pas"));
  free(sum);
  r = pf_run_cli("model", "fits/aorta.ini", "--vary", "solitary.b1=0,1", NULL);
  assert_int_equal(r.status, 0);
  assert_true(strncmp(r.out, "solitary.b1_Pa_x_s,", 19) == 0);
  pf_run_free(&r);
  r = pf_run_cli("derive", "fits/paper-aorta.ini", "--format", "json", NULL);
  assert_int_equal(r.status, 0);
  assert_non_null(strstr(r.out, "\"mu_b_Pa_x_s\":")); /* viscosity, Pa*s */
  pf_run_free(&r);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_write_failure_is_refitted_by_resume),
      cmocka_unit_test(test_id_of_an_output_name_is_refused_before_any_fit),
      cmocka_unit_test(test_recursive_visits_each_folder_once),
      cmocka_unit_test(test_newline_in_a_file_name_stays_on_one_progress_line),
      cmocka_unit_test(test_column_names_keep_times_and_per_apart)};
  return cmocka_run_group_tests(tests, NULL, NULL);
}
