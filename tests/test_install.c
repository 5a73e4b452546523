/* test_install.c: `make install` into a temporary prefix gives a working
 * binary, a man page generated from the option tables, and a library that
 * a small C program finds through pkg-config, builds against and runs;
 * `make uninstall` removes it all again. Uses the build directory of the
 * binary under test ($PULSEFIT), so nothing is rebuilt. */
#include <libgen.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "helpers.h"

/* The program built against the installed library: evaluates a model
 * through the public headers only and prints P at t = 0 and t = 0.1 s. */
static const char *PROGRAM =
    "#include <stdio.h>\n"
    "#include <pulsefit/model.h>\n"
    "#include <pulsefit/params.h>\n"
    "int main(int argc, char **argv) {\n"
    "  static struct pf_params p;\n"
    "  struct pf_model m;\n"
    "  struct pf_error err;\n"
    "  if (argc != 2 || pf_params_read_file(argv[1], &p, &err) != PF_OK ||\n"
    "      pf_model_init(&m, &p, 0, &err) != PF_OK) return 1;\n"
    "  double t[2] = {0, 0.1}, P[2];\n"
    "  struct pf_model_out out = {0};\n"
    "  out.P_mmHg = P;\n"
    "  enum pf_status st = pf_model_eval(&m, t, 2, &out);\n"
    "  printf(\"%s %.10g %.10g\\n\", pf_status_string(st), P[0], P[1]);\n"
    "  return st == PF_OK ? 0 : 1;\n"
    "}\n";

/* Runs a shell command; returns its exit status. Output goes to log. */
static int sh(const char *cmd, const char *log) {
  char full[4096];
  snprintf(full, sizeof full, "env -u MAKEFLAGS -u MFLAGS -u MAKELEVEL sh -c '%s' >%s 2>&1",
           cmd, log);
  int rc = system(full);
  if (rc != 0) {
    char *text = pf_test_read_file(log);
    print_error("command failed (%d): %s\n%s\n", rc, cmd, text ? text : "");
    free(text);
  }
  return rc;
}

/* The build directory of $PULSEFIT (default build/pulsefit). */
static void build_dir(char *buf, size_t size) {
  const char *bin = getenv("PULSEFIT");
  char copy[1024];
  snprintf(copy, sizeof copy, "%s", bin ? bin : "build/pulsefit");
  snprintf(buf, size, "%s", dirname(copy));
}

static void test_install_build_against_it_and_uninstall(void **state) {
  (void)state;
  char build[1024], cmd[4096], path[1200], log[1200];
  build_dir(build, sizeof build);
  const char *dir = pf_test_temp_dir();
  snprintf(log, sizeof log, "%s/log", dir);
  snprintf(cmd, sizeof cmd, "make -s BUILD=%s PREFIX=%s/usr install", build, dir);
  assert_int_equal(sh(cmd, log), 0);

  /* the binary runs */
  snprintf(cmd, sizeof cmd, "%s/usr/bin/pulsefit --version", dir);
  assert_int_equal(sh(cmd, log), 0);
  char *text = pf_test_read_file(log);
  assert_non_null(strstr(text, "pulsefit "));
  free(text);

  /* the man page comes from the option tables */
  snprintf(path, sizeof path, "%s/usr/share/man/man1/pulsefit.1", dir);
  text = pf_test_read_file(path);
  assert_non_null(text);
  assert_true(strncmp(text, ".TH PULSEFIT 1", 14) == 0);
  const char *needles[] = {"pulsefit model", "pulsefit profile", "pulsefit derive",
                           "\\fB\\-\\-vary\\fR", "\\fB\\-\\-kappa\\fR", "EXIT STATUS"};
  for (int i = 0; i < 6; i++) {
    if (strstr(text, needles[i]) == NULL) print_error("man page lacks %s\n", needles[i]);
    assert_non_null(strstr(text, needles[i]));
  }
  free(text);

  /* a program built with pkg-config against the installed library */
  snprintf(path, sizeof path, "%s/prog.c", dir);
  FILE *f = fopen(path, "w");
  assert_non_null(f);
  fputs(PROGRAM, f);
  fclose(f);
  snprintf(cmd, sizeof cmd,
           "export PKG_CONFIG_PATH=%s/usr/lib/pkgconfig; cd %s && "
           "cc -std=c11 -Wall -Werror prog.c -o prog $(pkg-config --cflags --libs pulsefit)"
           " $PF_TEST_LDFLAGS" /* make sanitize: the library is instrumented */
           " && ./prog %s/fits/paper-radial.ini",
           dir, dir, getenv("PWD") ? getenv("PWD") : ".");
  assert_int_equal(sh(cmd, log), 0);
  text = pf_test_read_file(log);
  const char *ok = strstr(text, "ok ");
  assert_non_null(ok);
  char *end;
  double p0 = strtod(ok + 3, &end), p1 = strtod(end, NULL);
  /* P(0) = P_ref = 99 mmHg: P_s(0) = 0 by Eq. (59) and no flow before the
   * front (Table 1, model-notes §1); P(0.1 s) is the systolic upstroke. */
  assert_close(p0, 99.0, 1e-9);
  assert_true(p1 > 110 && p1 < 130);
  free(text);

  /* make uninstall removes every installed file */
  snprintf(cmd, sizeof cmd, "make -s BUILD=%s PREFIX=%s/usr uninstall", build, dir);
  assert_int_equal(sh(cmd, log), 0);
  const char *gone[] = {"bin/pulsefit", "lib/libpulsefit.a", "lib/pkgconfig/pulsefit.pc",
                        "share/man/man1/pulsefit.1", "include/pulsefit"};
  for (int i = 0; i < 5; i++) {
    snprintf(path, sizeof path, "%s/usr/%s", dir, gone[i]);
    if (pf_test_exists(path)) print_error("%s is still there\n", path);
    assert_false(pf_test_exists(path));
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_install_build_against_it_and_uninstall),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
