/* test_attack.c: failures found by attacking the hardened main (issue 15,
 * verification round; docs/reliability.md), each failing before its fix:
 * - a full disk (/dev/full) under a PNG named only libpng's "Write
 *   Error": now the file and the reason (No space left on device);
 * - a full disk (/dev/full) under a fit output names the file and the
 *   reason (was "cannot write input/output error"), and under summary.json
 *   names summary.json (was a bare "pulsefit: error: input/output error"),
 *   with no summary.csv published without its summary.json;
 * - '-' where batch or merge needs a folder or a named file (batch -o -
 *   made a folder named '-'; batch - said "-: read error"): exit 2 naming
 *   the option, nothing made; --manifest - reads the manifest from stdin
 *   (was refused), its paths below the current directory;
 * - WFDB multi-segment headers that contradict themselves were read
 *   silently: a segment whose header has another length than the master
 *   gives it (read short), another frame rate (times off by the ratio), a
 *   record line whose count is not the segments' sum, segment lengths
 *   whose sum overflows a long (signed overflow), and a segment that is a
 *   multi-segment record itself (a loop: "signal not recorded");
 * - a parameter file whose model is not finite over the beat (c = 1e300)
 *   was fitted, then failed as "cannot write output: model domain error"
 *   (fit: exit 1; batch: a write failure that every --resume refits). */
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "helpers.h"

#define FAST "--starts", "2", "--profile", "off", "--maxeval", "3000", "-j", "2"


static int have_dev_full(void) {
  struct stat st;
  return stat("/dev/full", &st) == 0 && S_ISCHR(st.st_mode);
}

static void test_full_disk_names_the_file_and_the_reason(void **state) {
  (void)state;
  if (!have_dev_full()) skip();
  const char *tmp = pf_test_temp_dir();
  char in[512], out[512], path[1200];
  pf_test_study_dir(tmp, "in", "g0.csv", in, sizeof in);
  snprintf(out, sizeof out, "%s/out", tmp);
  assert_int_equal(mkdir(out, 0755), 0);
  snprintf(path, sizeof path, "%s/g0", out);
  assert_int_equal(mkdir(path, 0755), 0);
  snprintf(path, sizeof path, "%s/g0/g0.ini", out); /* the fitted INI: a full disk */
  assert_int_equal(symlink("/dev/full", path), 0);
  struct pf_run r = pf_run_cli("batch", in, "--params", "fits/aorta.ini", "-o", out, FAST, NULL);
  assert_int_equal(r.status, 4);
  if (strstr(r.err, "g0.ini: cannot write output: No space left on device") == NULL)
    fail_msg("no file and reason in: %s", r.err);
  pf_run_free(&r);
  assert_int_equal(unlink(path), 0);

  snprintf(path, sizeof path, "%s/summary.csv", out);
  unlink(path);
  snprintf(path, sizeof path, "%s/summary.json", out);
  unlink(path);
  assert_int_equal(symlink("/dev/full", path), 0);
  r = pf_run_cli("batch", in, "--params", "fits/aorta.ini", "-o", out, FAST, "--resume", NULL);
  assert_int_equal(r.status, 1);
  if (strstr(r.err, "summary.json: cannot write output: No space left on device") == NULL)
    fail_msg("summary.json not named in: %s", r.err);
  pf_run_free(&r);
  snprintf(path, sizeof path, "%s/summary.csv", out);
  assert_int_not_equal(access(path, F_OK), 0); /* no summary.csv without its .json */
}

/* A full disk under a PNG named only libpng's "Write Error": the line
 * names the file and the reason, exit 1 (docs/cli.md). */
static void test_full_disk_under_a_png_names_the_reason(void **state) {
  (void)state;
  if (!have_dev_full()) skip();
  char path[600];
  snprintf(path, sizeof path, "%s/curve.png", pf_test_temp_dir());
  assert_int_equal(symlink("/dev/full", path), 0);
  struct pf_run r = pf_run_cli("model", "fits/aorta.ini", "--plot", path, "-o", "/dev/null", NULL);
  assert_int_equal(r.status, 1);
  if (strstr(r.err, "curve.png: cannot write the PNG: No space left on device") == NULL)
    fail_msg("no file and reason in: %s", r.err);
  assert_null(strchr(strchr(r.err, '\n') ? strchr(r.err, '\n') + 1 : "", ':')); /* one line */
  pf_run_free(&r);
  assert_int_equal(unlink(path), 0);
}

static void expect_usage(struct pf_run r, const char *what) {
  if (r.status != 2 || strstr(r.err, what) == NULL)
    fail_msg("exit %d, wanted 2 with '%s': %s", r.status, what, r.err);
  pf_run_free(&r);
}

static void test_dash_is_refused_where_a_folder_is_needed(void **state) {
  (void)state;
  const char *tmp = pf_test_temp_dir();
  char in[512], path[1200];
  pf_test_study_dir(tmp, "in", "g.csv", in, sizeof in);
  assert_int_not_equal(access("-", F_OK), 0);
  expect_usage(pf_run_cli("batch", in, "--params", "fits/aorta.ini", "-o", "-", FAST, NULL),
               "-o takes a folder");
  assert_int_not_equal(access("-", F_OK), 0); /* no folder named '-' */
  snprintf(path, sizeof path, "%s/out", tmp);
  expect_usage(pf_run_cli("batch", "-", "--params", "fits/aorta.ini", "-o", path, NULL),
               "DIR is a folder of recordings");
  expect_usage(pf_run_cli("batch", in, "--params", "-", "-o", path, NULL), "--params takes a file name");
  expect_usage(pf_run_cli("batch", in, "--params", "fits/aorta.ini", "--summary", "-", "-o", path, NULL),
               "--summary takes a file name");
  assert_int_not_equal(access(path, F_OK), 0);
  expect_usage(pf_run_cli("merge", in, "-o", "-", NULL), "-o takes a folder");
  expect_usage(pf_run_cli("merge", "-", "-o", path, NULL), "'-' (stdin) is not one");
  assert_int_not_equal(access("-", F_OK), 0);
  assert_int_not_equal(access(path, F_OK), 0);
}

/* --manifest - reads the manifest from stdin (it was refused, exit 2):
 * paths relative to the current directory, fitted as from a file; a bad
 * row names "stdin" and its line (exit 3). */
static void test_manifest_from_stdin(void **state) {
  (void)state;
  const char *tmp = pf_test_temp_dir();
  char path[1200], bin[PATH_MAX], params[PATH_MAX], cmd[3 * PATH_MAX + 1400];
  pf_test_study_dir(tmp, "in", "g.csv", path, sizeof path);
  const char *pb = getenv("PULSEFIT");
  assert_non_null(realpath(pb && *pb ? pb : "build/pulsefit", bin));
  assert_non_null(realpath("fits/aorta.ini", params));
  snprintf(cmd, sizeof cmd, "cd '%s' && printf 'id,aorta\\ng,in/g.csv\\n' | '%s' batch --manifest - "
           "--params '%s' -o out --starts 2 --profile off --maxeval 3000 --quiet", tmp, bin, params);
  char *out = NULL;
  int rc = pf_test_sh(cmd, &out);
  if (rc != 0) fail_msg("exit %d: %s", rc, out ? out : "");
  free(out);
  snprintf(path, sizeof path, "%s/out/summary.csv", tmp);
  char *csv = pf_test_read_file(path);
  assert_non_null(csv);
  assert_non_null(strstr(csv, "\ng,g,in/g.csv,"));
  free(csv);
  snprintf(cmd, sizeof cmd, "cd '%s' && printf 'id,aorta\\ng,../g.csv\\n' | '%s' batch --manifest - "
           "--params '%s' -o out2 --quiet", tmp, bin, params);
  rc = pf_test_sh(cmd, &out);
  assert_true(WIFEXITED(rc) && WEXITSTATUS(rc) == 3);
  assert_non_null(out);
  if (strstr(out, "stdin:2: path '../g.csv' is outside the manifest's directory") == NULL)
    fail_msg("no stdin:2 in: %s", out);
  free(out);
}

/* dir/NAME.hea with text. */
static void put(const char *dir, const char *name, const char *text) {
  char p[1200];
  snprintf(p, sizeof p, "%s/%s.hea", dir, name);
  FILE *f = fopen(p, "w");
  assert_non_null(f);
  fputs(text, f);
  assert_int_equal(fclose(f), 0);
}

/* inspect dir/NAME.hea: exit 3 with want in the message. */
static void refused(const char *dir, const char *name, const char *want) {
  char p[1200];
  snprintf(p, sizeof p, "%s/%s.hea", dir, name);
  struct pf_run r = pf_run_cli("inspect", p, NULL);
  if (r.status != 3 || strstr(r.err, want) == NULL)
    fail_msg("%s: exit %d, wanted 3 with '%s': %s", name, r.status, want, r.err);
  pf_run_free(&r);
}

static void test_multi_segment_headers_that_disagree_are_refused(void **state) {
  (void)state;
  const char *d = pf_test_temp_dir();
  char p[1200];
  snprintf(p, sizeof p, "%s/r.dat", d);
  FILE *f = fopen(p, "wb");
  assert_non_null(f);
  for (int i = 0; i < 300; i++) { /* 3 s at 100 Hz of a 1 Hz pulse, 10 units/mmHg */
    int ph = i % 100;
    short v = (short)(10 * (80 + (ph < 20 ? 2 * ph : 40 - (ph - 20) / 2)));
    fputc(v & 0xff, f);
    fputc((v >> 8) & 0xff, f);
  }
  assert_int_equal(fclose(f), 0);
  put(d, "seg1", "seg1 1 100 300\nr.dat 16 10(0)/mmHg 16 0 0 0 0 ABP\n");
  put(d, "seg2", "seg2 1 100 300\nr.dat 16 10(0)/mmHg 16 0 0 0 0 ABP\n");
  put(d, "ok", "ok/2 1 100 600\nseg1 300\nseg2 300\n");
  snprintf(p, sizeof p, "%s/ok.hea", d);
  struct pf_run r = pf_run_cli("inspect", p, NULL); /* the consistent record reads */
  if (r.status != 0) fail_msg("ok.hea: exit %d: %s", r.status, r.err);
  assert_non_null(strstr(r.out, "600 samples"));
  pf_run_free(&r);
  put(d, "longer", "longer/2 1 100 600\nseg1 500\nseg2 100\n");
  refused(d, "longer", "segment seg1 has 300 samples, its record");
  put(d, "rate", "rate/2 1 250 600\nseg1 300\nseg2 300\n");
  refused(d, "rate", "segment seg1 is sampled at 100 Hz, its record");
  put(d, "sum", "sum/2 1 100 10\nseg1 300\nseg2 300\n");
  refused(d, "sum", "the record line gives 10 samples, its segment lines add up to 600");
  put(d, "ovf", "ovf/2 1 100\nseg1 9000000000000000000\nseg2 9000000000000000000\n");
  refused(d, "ovf", "the segment lengths add up to more than");
  put(d, "loopa", "loopa/2 1 100 600\nseg1 300\nloopb 300\n");
  put(d, "loopb", "loopb/2 1 100 600\nseg1 300\nloopa 300\n");
  refused(d, "loopa", "segment loopb of");
  refused(d, "loopa", "is itself a multi-segment record");
  put(d, "self", "self/1 1 100 300\nself 300\n");
  refused(d, "self", "is itself a multi-segment record");
}

static void test_a_model_not_finite_at_the_start_is_bad_input(void **state) {
  (void)state;
  char *ini = pf_test_read_file("fits/aorta.ini");
  assert_non_null(ini);
  char *c = strstr(ini, "\nc      = 0.005 fit -10 10");
  assert_non_null(c);
  const char *fixed = "\nc      = 1e300           "; /* fixed, far beyond a finite model */
  assert_int_equal(strlen(fixed), strlen("\nc      = 0.005 fit -10 10"));
  memcpy(c, fixed, strlen(fixed));
  const char *params = pf_test_write_temp(ini, ".ini");
  free(ini);
  const char *tmp = pf_test_temp_dir();
  char out[512], in[512];
  snprintf(out, sizeof out, "%s/fit", tmp);
  struct pf_run r = pf_run_cli("fit", "datasets/mimic_041s01_abp_beat1.csv", "--params", params,
                               "-o", out, "--starts", "2", "--profile", "off", NULL);
  if (r.status != 3 || strstr(r.err, "the model is not finite at these parameters") == NULL)
    fail_msg("fit: exit %d: %s", r.status, r.err);
  pf_run_free(&r);
  assert_int_not_equal(access(out, F_OK), 0); /* nothing made */
  pf_test_study_dir(tmp, "in", "g.csv", in, sizeof in);
  snprintf(out, sizeof out, "%s/batch", tmp);
  r = pf_run_cli("batch", in, "--params", params, "-o", out, FAST, NULL);
  assert_int_equal(r.status, 4);
  assert_non_null(strstr(r.err, "the model is not finite at these parameters"));
  assert_null(strstr(r.err, "could not be written"));
  pf_run_free(&r);
  r = pf_run_cli("batch", in, "--params", params, "-o", out, FAST, "--resume", NULL);
  assert_non_null(strstr(r.err, "up to date")); /* a result, not a write failure */
  pf_run_free(&r);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_full_disk_names_the_file_and_the_reason),
      cmocka_unit_test(test_dash_is_refused_where_a_folder_is_needed),
      cmocka_unit_test(test_manifest_from_stdin),
      cmocka_unit_test(test_full_disk_under_a_png_names_the_reason),
      cmocka_unit_test(test_multi_segment_headers_that_disagree_are_refused),
      cmocka_unit_test(test_a_model_not_finite_at_the_start_is_bad_input)};
  return cmocka_run_group_tests(tests, NULL, NULL);
}
