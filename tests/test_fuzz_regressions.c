/* test_fuzz_regressions.c: every input the fuzzers found a bug with
 * (tests/fuzz/regressions/TARGET/, docs/reliability.md) is fed again to
 * the same harness, compiled here with PF_FUZZ_IN_TEST so that a broken
 * invariant is a test failure: no crash, a known status, a one-line
 * message, finite results. The seeds (tests/fuzz/corpus/TARGET/) run too,
 * so each harness is exercised on valid inputs in every `make test`. */
#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "helpers.h"

#define PF_FUZZ_IN_TEST 1
#include "fuzz/fuzz_csv.c"
#include "fuzz/fuzz_params.c"
#include "fuzz/fuzz_sphygmocor.c"
#include "fuzz/fuzz_wfdb.c"
#include "fuzz/fuzz_velocity.c"

/* Reads a whole (binary) file; *n receives its size. NULL on failure. */
static uint8_t *read_bytes(const char *path, size_t *n) {
  FILE *f = fopen(path, "rb");
  if (f == NULL) return NULL;
  uint8_t *buf = NULL;
  size_t cap = 0, len = 0, got;
  do {
    if (len == cap) {
      uint8_t *nb = realloc(buf, cap = cap ? 2 * cap : 4096);
      if (nb == NULL) break;
      buf = nb;
    }
    got = fread(buf + len, 1, cap - len, f);
    len += got;
  } while (got > 0);
  fclose(f);
  *n = len;
  return buf;
}

/* Feeds every regular file of dir to one(); returns how many. */
static int feed_dir(const char *dir, int (*one)(const uint8_t *, size_t)) {
  DIR *d = opendir(dir);
  if (d == NULL) return 0;
  int count = 0;
  struct dirent *e;
  while ((e = readdir(d)) != NULL) {
    if (e->d_name[0] == '.') continue;
    char path[1024];
    snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
    size_t n = 0;
    uint8_t *data = read_bytes(path, &n);
    if (data == NULL) fail_msg("cannot read %s", path);
    print_message("  %s (%zu bytes)\n", path, n);
    one(data, n);
    free(data);
    count++;
  }
  closedir(d);
  return count;
}

/* The regressions and seeds of one target; the seeds must exist. */
static void run_target(const char *target, int (*one)(const uint8_t *, size_t)) {
  char dir[256];
  snprintf(dir, sizeof dir, "tests/fuzz/regressions/%s", target);
  feed_dir(dir, one);
  snprintf(dir, sizeof dir, "tests/fuzz/corpus/%s", target);
  assert_true(feed_dir(dir, one) > 0);
}

static void test_params_regressions_fail_cleanly(void **state) {
  (void)state;
  run_target("params", pf_fuzz_params_one);
}

static void test_csv_regressions_fail_cleanly(void **state) {
  (void)state;
  run_target("csv", pf_fuzz_csv_one);
}

static void test_sphygmocor_regressions_fail_cleanly(void **state) {
  (void)state;
  run_target("sphygmocor", pf_fuzz_sphygmocor_one);
}

static void test_wfdb_regressions_fail_cleanly(void **state) {
  (void)state;
  run_target("wfdb", pf_fuzz_wfdb_one);
}

static void test_velocity_regressions_fail_cleanly(void **state) {
  (void)state;
  run_target("velocity", pf_fuzz_velocity_one);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_params_regressions_fail_cleanly),
      cmocka_unit_test(test_csv_regressions_fail_cleanly),
      cmocka_unit_test(test_sphygmocor_regressions_fail_cleanly),
      cmocka_unit_test(test_wfdb_regressions_fail_cleanly),
      cmocka_unit_test(test_velocity_regressions_fail_cleanly),
  };
  int failed = cmocka_run_group_tests(tests, NULL, NULL);
  /* the harnesses' scratch directory and its files */
  const char *names[] = {"in.csv", "in_pwa.txt", "r.hea", "r.dat", "in_u.csv"};
  char path[256];
  for (int i = 0; i < 5; i++) {
    snprintf(path, sizeof path, "%s/%s", pf_fuzz_dir(), names[i]);
    unlink(path);
  }
  rmdir(pf_fuzz_dir());
  return failed;
}
