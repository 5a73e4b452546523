/* test_api.c: the public API is what include/pulsefit/ declares and no
 * more. Each public header compiles on its own, as C11 and as C++ (with
 * include/ alone on the include path, so no internal header can slip in);
 * libpulsefit.so exports exactly the PF_API functions and libpulsefit.a
 * defines only pf_ names (scripts/check-exports.sh), and that check does
 * fail on a library that breaks each rule; the version macros, pf_version()
 * and `pulsefit --version` agree. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "helpers.h"
#include "pulsefit/version.h"

static void test_each_public_header_compiles_alone_in_c_and_cpp(void **state) {
  (void)state;
  char cmd[4096], *out = NULL;
  snprintf(cmd, sizeof cmd,
           "set -e; d=%s; n=0; for h in include/pulsefit/*.h; do b=$(basename $h .h);"
           " printf '#include <pulsefit/%%s.h>\\n#include <pulsefit/%%s.h>\\nint pf_t_%%s;\\n'"
           " $b $b $b > $d/$b.c; cp $d/$b.c $d/$b.cpp;"
           " cc -std=c11 -Wall -Wextra -Wpedantic -Werror -Iinclude -c -o $d/$b.o $d/$b.c;"
           " c++ -std=c++11 -Wall -Wextra -Werror -Iinclude -c -o $d/$b.oo $d/$b.cpp;"
           " ! grep -q '^PF_API' $h || grep -q 'extern \"C\"' $h || { echo \"$h: no extern C guard\"; exit 1; };"
           " a=$(grep -n '^PF_API' $h | tail -1 | cut -d: -f1); z=$(grep -n '^}$' $h | tail -1 | cut -d: -f1);"
           " [ -z \"$a\" ] || [ \"${z:-0}\" -gt \"$a\" ] || { echo \"$h:$a: PF_API after the extern C block\"; exit 1; };"
           " n=$((n+1)); done; echo \"headers: $n\"",
           pf_test_temp_dir());
  int rc = pf_test_sh(cmd, &out);
  if (rc != 0) print_error("%s\n", out ? out : "");
  assert_int_equal(rc, 0);
  int n = 0;
  assert_int_equal(sscanf(strstr(out, "headers: "), "headers: %d", &n), 1);
  assert_true(n >= 10);
  free(out);
}

static void test_library_exports_exactly_the_api(void **state) {
  (void)state;
  char build[1024], cmd[2048], *out = NULL;
  pf_test_build_dir(build, sizeof build);
  snprintf(cmd, sizeof cmd, "scripts/check-exports.sh %s", build);
  int rc = pf_test_sh(cmd, &out);
  if (rc != 0) print_error("%s\n", out ? out : "");
  assert_int_equal(rc, 0);
  assert_non_null(strstr(out, "libpulsefit.so exports exactly the"));
  /* pf_version is among them, an internal helper is not */
  free(out);
  snprintf(cmd, sizeof cmd, "nm -D --defined-only %s/libpulsefit.so", build);
  assert_int_equal(pf_test_sh(cmd, &out), 0);
  assert_non_null(strstr(out, " pf_version\n"));
  assert_non_null(strstr(out, " pf_fit_run\n"));
  assert_null(strstr(out, " pf_median\n"));
  assert_null(strstr(out, " pf_json_object\n"));
  free(out);
}

/* A small tree whose library breaks each rule once. */
static void test_check_fails_on_leaks_and_missing_exports(void **state) {
  (void)state;
  const char *root = pf_test_temp_dir();
  char here[1024], cmd[8192], *out = NULL;
  assert_non_null(getcwd(here, sizeof here));
  snprintf(cmd, sizeof cmd,
           "set -e; cd %s; mkdir -p include/pulsefit b;"
           "cp %s/include/pulsefit/export.h include/pulsefit/;"
           "printf '#include \"pulsefit/export.h\"\\nPF_API int pf_ok(void);\\n"
           "int pf_unmarked(void);\\nPF_API int pf_absent(void);\\n' > include/pulsefit/a.h;"
           "printf '#include \"pulsefit/a.h\"\\nint pf_ok(void) { return 1; }\\n"
           "int pf_unmarked(void) { return 2; }\\n"
           "__attribute__((visibility(\"default\"))) int pf_secret(void) { return 3; }\\n"
           "int helper(void);\\nint helper(void) { return 4; }\\n' > b/a.c;"
           "cc -fPIC -fvisibility=hidden -Iinclude -c -o b/a.o b/a.c;"
           "cc -shared -o b/libpulsefit.so b/a.o; ar rcs b/libpulsefit.a b/a.o",
           root, here);
  int rc = pf_test_sh(cmd, &out);
  if (rc != 0) print_error("%s\n", out ? out : "");
  assert_int_equal(rc, 0);
  free(out);
  snprintf(cmd, sizeof cmd, "EXPORT_ROOT=%s %s/scripts/check-exports.sh b", root, here);
  rc = pf_test_sh(cmd, &out);
  assert_int_not_equal(rc, 0);
  const char *want[] = {"pf_unmarked is declared without PF_API",
                        "exports pf_secret, which no public header declares",
                        "does not export pf_absent",
                        "does not export pf_unmarked",
                        "a.o: defines helper without the pf_ prefix"};
  for (size_t i = 0; i < sizeof want / sizeof *want; i++) {
    if (strstr(out, want[i]) == NULL) print_error("missing \"%s\" in:\n%s\n", want[i], out);
    assert_non_null(strstr(out, want[i]));
  }
  assert_null(strstr(out, "pf_ok"));
  assert_null(strstr(out, "exports exactly"));
  free(out);
}

static void test_version_macros_function_and_cli_agree(void **state) {
  (void)state;
  char want[64];
  snprintf(want, sizeof want, "%d.%d.%d", PF_VERSION_MAJOR, PF_VERSION_MINOR, PF_VERSION_PATCH);
  assert_string_equal(pf_version(), want);
  assert_string_equal(PF_VERSION_STRING, want);
  assert_int_equal(pf_version_number(),
                   PF_VERSION_MAJOR * 10000 + PF_VERSION_MINOR * 100 + PF_VERSION_PATCH);
  struct pf_run r = pf_run_cli("--version", NULL);
  assert_int_equal(r.status, 0);
  char line[80];
  snprintf(line, sizeof line, "pulsefit %s\n", want);
  assert_string_equal(r.out, line);
  pf_run_free(&r);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_each_public_header_compiles_alone_in_c_and_cpp),
      cmocka_unit_test(test_library_exports_exactly_the_api),
      cmocka_unit_test(test_check_fails_on_leaks_and_missing_exports),
      cmocka_unit_test(test_version_macros_function_and_cli_agree),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
