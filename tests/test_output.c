/* test_output.c: atomic output files (atomic_file.c) and the SHA-256 of
 * files (sha256_nettle.c). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "helpers.h"
#include "io/hash.h"
#include "io/output.h"

static void test_output_appears_only_at_commit(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir();
  char path[256];
  snprintf(path, sizeof path, "%s/out.csv", dir);
  struct pf_out o;
  struct pf_error err;
  assert_int_equal(pf_out_open(&o, path, &err), PF_OK);
  fputs("a,b\n", o.f);
  assert_false(pf_test_exists(path));
  assert_int_equal(pf_out_commit(&o, &err), PF_OK);
  char *text = pf_test_read_file(path);
  assert_string_equal(text, "a,b\n");
  free(text);
  remove(path);
  rmdir(dir);
}

static void test_abort_leaves_nothing_behind(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir();
  char path[256];
  snprintf(path, sizeof path, "%s/out.csv", dir);
  struct pf_out o;
  struct pf_error err;
  assert_int_equal(pf_out_open(&o, path, &err), PF_OK);
  fputs("half", o.f);
  pf_out_abort(&o);
  assert_false(pf_test_exists(path));
  assert_int_equal(rmdir(dir), 0); /* empty: no temporary file left */
}

static void test_device_is_written_in_place_never_replaced(void **state) {
  (void)state;
  struct pf_out o;
  struct pf_error err;
  assert_int_equal(pf_out_open(&o, "/dev/null", &err), PF_OK);
  fputs("discarded\n", o.f);
  assert_int_equal(pf_out_commit(&o, &err), PF_OK);
  struct stat st;
  assert_int_equal(stat("/dev/null", &st), 0);
  assert_true(S_ISCHR(st.st_mode));
}

static void test_directory_and_missing_directory_are_io_errors(void **state) {
  (void)state;
  struct pf_out o;
  struct pf_error err;
  assert_int_equal(pf_out_open(&o, "/tmp", &err), PF_ERR_IO);
  assert_non_null(strstr(err.msg, "directory"));
  assert_int_equal(pf_out_open(&o, "/nonexistent-dir/x.csv", &err), PF_ERR_IO);
}

static void test_sha256_of_known_text(void **state) {
  (void)state;
  /* FIPS 180-2 test vector: SHA-256("abc"). */
  char hex[PF_SHA256_HEX];
  pf_sha256_buffer("abc", 3, hex);
  assert_string_equal(hex, "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  const char *p = pf_test_write_temp("abc", ".txt");
  struct pf_error err;
  char hf[PF_SHA256_HEX];
  assert_int_equal(pf_sha256_file(p, hf, &err), PF_OK);
  assert_string_equal(hf, hex);
  remove(p);
  assert_int_equal(pf_sha256_file("/nonexistent", hf, &err), PF_ERR_IO);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_output_appears_only_at_commit),
      cmocka_unit_test(test_abort_leaves_nothing_behind),
      cmocka_unit_test(test_device_is_written_in_place_never_replaced),
      cmocka_unit_test(test_directory_and_missing_directory_are_io_errors),
      cmocka_unit_test(test_sha256_of_known_text),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
