/* test_cli_fit_outputs.c: `pulsefit fit` with many terms, an output set
 * that is complete or absent, and SIGTERM (issue 15, items 7-9; the
 * reproducers in ../shared/repro/fit-*). */
#include <dirent.h>
#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "helpers.h"

#define BEAT "datasets/mimic_041s01_abp_beat1.csv"
#define STEM "mimic_041s01_abp_beat1"

static void expect_status(const struct pf_run *r, int status) {
  if (r->status != status)
    print_error("exit %d (want %d); stdout: %s\nstderr: %s\n", r->status, status, r->out, r->err);
  assert_int_equal(r->status, status);
}

/* Files in dir (0 when it does not exist); *tmp counts the temporary ones. */
static int count_files(const char *dir, int *tmp) {
  DIR *d = opendir(dir);
  int n = 0;
  *tmp = 0;
  if (d == NULL) return 0;
  struct dirent *e;
  while ((e = readdir(d)) != NULL) {
    if (e->d_name[0] == '.') continue;
    n++;
    *tmp += strstr(e->d_name, ".tmp") != NULL;
  }
  closedir(d);
  return n;
}

static int exists_in(const char *dir, const char *ext) {
  char p[4096];
  snprintf(p, sizeof p, "%s/%s%s", dir, STEM, ext);
  return pf_test_exists(p);
}

static void expect_full_set(const char *dir) {
  const char *ext[] = {".json", ".ini", ".residuals.csv", ".png"};
  for (int k = 0; k < 4; k++) {
    if (!exists_in(dir, ext[k])) print_error("%s/%s%s missing\n", dir, STEM, ext[k]);
    assert_true(exists_in(dir, ext[k]));
  }
}

/* 16 terms (the documented limit) hold more free parameters than the beat
 * has samples: refused at once with exit 3 and no output folder, not
 * "out of memory" after 55 s. */
static void test_more_free_parameters_than_samples_is_refused(void **state) {
  (void)state;
  char out[4096];
  snprintf(out, sizeof out, "%s/o16/sub", pf_test_temp_dir());
  struct pf_run r = pf_run_cli("fit", BEAT, "--params", "tests/bad-inputs/params-16-terms.ini",
                               "-o", out, NULL);
  expect_status(&r, 3);
  assert_non_null(strstr(r.err, "86 free parameters but only 79 samples"));
  assert_null(strstr(r.err, "out of memory"));
  int tmp;
  assert_int_equal(count_files(out, &tmp), 0);
  assert_false(pf_test_exists(out));
  pf_run_free(&r);
}

/* 7 and 8 terms: fewer parameters than samples, but more than the coarse
 * samples of the global stage had (40): they fit and plot (the flow panel
 * has 1 + n_terms series, past the palette's 10 colours). */
static void test_seven_and_eight_terms_fit_and_plot(void **state) {
  (void)state;
  const char *files[] = {"fit-7-terms-plot-colour/terms7.ini",
                         "fit-many-terms-out-of-memory/terms8.ini"};
  for (int i = 0; i < 2; i++) {
    char params[4096], out[4096];
    snprintf(params, sizeof params, "%s/repro/%s", pf_test_shared_dir(), files[i]);
    snprintf(out, sizeof out, "%s/o%d", pf_test_temp_dir(), i);
    struct pf_run r = pf_run_cli("fit", BEAT, "--params", params, "-o", out, "--no-stages",
                                 "--starts", "1", "--maxeval", "20", "--no-profile", NULL);
    if (r.status != 0 && r.status != 4)
      print_error("exit %d; stderr: %s\n", r.status, r.err);
    assert_true(r.status == 0 || r.status == 4);
    assert_null(strstr(r.err, "colour"));
    expect_full_set(out);
    assert_non_null(strstr(r.out, ".{json,ini,residuals.csv,png}"));
    pf_run_free(&r);
  }
}

/* One output that cannot be written (STEM.png is a folder): none of the
 * set is left, and `fit -o a/b/c` made the parents first. */
static void test_the_output_set_is_complete_or_absent(void **state) {
  (void)state;
  char out[4096], png[4200];
  snprintf(out, sizeof out, "%s/a/b/c", pf_test_temp_dir());
  struct pf_run r = pf_run_cli("fit", BEAT, "--params", "fits/aorta.ini", "-o", out, "-q",
                               "--starts", "2", "--maxeval", "200", "--no-profile", NULL);
  assert_true(r.status == 0 || r.status == 4);
  expect_full_set(out);
  pf_run_free(&r);
  snprintf(out, sizeof out, "%s/partial", pf_test_temp_dir());
  snprintf(png, sizeof png, "%s/%s.png", out, STEM);
  assert_int_equal(mkdir(out, 0755), 0);
  assert_int_equal(mkdir(png, 0755), 0);
  r = pf_run_cli("fit", BEAT, "--params", "fits/aorta.ini", "-o", out, "-q", "--starts", "2",
                 "--maxeval", "200", "--no-profile", NULL);
  assert_int_not_equal(r.status, 0);
  assert_int_not_equal(r.status, 4);
  assert_non_null(strstr(r.err, "is a directory"));
  int tmp;
  assert_int_equal(count_files(out, &tmp), 1); /* only the folder in the way */
  assert_int_equal(tmp, 0);
  pf_run_free(&r);
}

/* The binary the tests run. */
static const char *binary(void) {
  const char *b = getenv("PULSEFIT");
  return b != NULL ? b : "build/pulsefit";
}

/* SIGTERM at several moments of a fit (the fit, the writing of the PNG,
 * after): exit 130, no temporary file, and either no output or all four.
 * Every delay must end the same way. The delays count from the moment the
 * output folder exists (the handler is installed just before it is made),
 * so that a slow start (valgrind, ASan) does not eat them. */
static void test_sigterm_leaves_nothing_half_written(void **state) {
  (void)state;
  const double delays_s[] = {0.02, 0.08, 0.14, 0.2, 0.3, 0.45, 0.7, 1.0};
  int interrupted = 0;
  for (size_t k = 0; k < sizeof delays_s / sizeof delays_s[0]; k++) {
    char out[4096];
    snprintf(out, sizeof out, "%s/sig%zu", pf_test_temp_dir(), k);
    pid_t pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) {
      int devnull = open("/dev/null", O_WRONLY);
      dup2(devnull, 1);
      dup2(devnull, 2);
      execl(binary(), binary(), "fit", BEAT, "--params", "fits/aorta.ini", "-o", out, "-q",
            "--no-profile", (char *)NULL); /* a short fit: the delays reach the writing */
      _exit(127);
    }
    struct timespec tick = {0, 1000000}, ts = {0, (long)(delays_s[k] * 1e9)};
    struct stat sb;
    for (int w = 0; w < 120000 && stat(out, &sb) != 0; w++) {
      if (waitpid(pid, NULL, WNOHANG) == pid) fail_msg("fit ended before making %s", out);
      nanosleep(&tick, NULL);
    }
    nanosleep(&ts, NULL);
    kill(pid, SIGTERM);
    int status = 0;
    assert_int_equal(waitpid(pid, &status, 0), pid);
    assert_true(WIFEXITED(status)); /* not killed by the signal: exit 130 or done */
    int rc = WEXITSTATUS(status), tmp;
    int n = count_files(out, &tmp);
    if (tmp != 0 || (n != 0 && n != 4) || (rc != 130 && rc != 0 && rc != 4))
      print_error("delay %.2f s: exit %d, %d files, %d temporary\n", delays_s[k], rc, n, tmp);
    assert_int_equal(tmp, 0);
    assert_true(n == 0 || n == 4);
    assert_true(rc == 130 || rc == 0 || rc == 4);
    if (rc == 130 && n == 4) expect_full_set(out);
    interrupted += rc == 130;
    if (getenv("PF_TEST_VERBOSE")) print_message("delay %.2f s: exit %d, %d files\n", delays_s[k], rc, n);
  }
  assert_true(interrupted > 0);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_more_free_parameters_than_samples_is_refused),
      cmocka_unit_test(test_seven_and_eight_terms_fit_and_plot),
      cmocka_unit_test(test_the_output_set_is_complete_or_absent),
      cmocka_unit_test(test_sigterm_leaves_nothing_half_written),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
