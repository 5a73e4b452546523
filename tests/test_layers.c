/* test_layers.c: the layer rule of docs/architecture.md holds on the tree
 * (scripts/check-layers.sh: includes and the calls between the built
 * objects), and the check does fail on a tree that breaks it: a low layer
 * including a higher one's header, a low object calling a higher one, and
 * two files of one layer calling each other. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "helpers.h"

static void test_tree_keeps_the_layer_rule(void **state) {
  (void)state;
  char build[1024], cmd[2048], *out = NULL;
  pf_test_build_dir(build, sizeof build);
  snprintf(cmd, sizeof cmd, "scripts/check-layers.sh %s", build);
  int rc = pf_test_sh(cmd, &out);
  if (rc != 0) print_error("%s\n", out ? out : "");
  assert_int_equal(rc, 0);
  assert_non_null(strstr(out, "the layer rule holds"));
  free(out);
}

/* A small tree with three violations, objects compiled with cc. */
static void test_check_fails_on_back_edges_and_cycles(void **state) {
  (void)state;
  const char *root = pf_test_temp_dir();
  char cmd[8192], *out = NULL;
  snprintf(cmd, sizeof cmd,
           "set -e; cd %s; mkdir -p src/base src/fit src/input include/pulsefit b/src/base "
           "b/src/fit b/src/input;"
           "printf 'int pf_high(void);\\n' > src/fit/high.h;"
           "printf '#include \"fit/high.h\"\\nint pf_low(void) { return pf_high(); }\\n' > src/base/low.c;"
           "printf 'int pf_high(void) { return 1; }\\n' > src/fit/high.c;"
           "printf 'int pf_b(void);\\nint pf_a(int n) { return n ? pf_b() : 0; }\\n' > src/input/a.c;"
           "printf 'int pf_a(int);\\nint pf_b(void) { return pf_a(0); }\\n' > src/input/b.c;"
           "for f in base/low fit/high input/a input/b; do cc -c -Isrc -o b/src/$f.o src/$f.c; done",
           root);
  int rc = pf_test_sh(cmd, &out);
  if (rc != 0) print_error("%s\n", out ? out : "");
  assert_int_equal(rc, 0);
  free(out);
  char here[1024];
  assert_non_null(getcwd(here, sizeof here));
  snprintf(cmd, sizeof cmd, "LAYER_ROOT=%s %s/scripts/check-layers.sh b", root, here);
  rc = pf_test_sh(cmd, &out);
  assert_int_not_equal(rc, 0);
  assert_non_null(strstr(out, "src/base/low.c:1: layer base includes fit/high.h"));
  assert_non_null(strstr(out, "calls pf_high of the higher layer"));
  assert_non_null(strstr(out, "call cycle between"));
  assert_null(strstr(out, "the layer rule holds"));
  free(out);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_tree_keeps_the_layer_rule),
      cmocka_unit_test(test_check_fails_on_back_edges_and_cycles),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
