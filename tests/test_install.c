/* test_install.c: `make install` into a temporary prefix gives a working
 * binary, the man pages pulsefit(1) (generated from the option tables) and
 * pulsefit(3) (the API), the docs, and a library that programs find through
 * pkg-config: the C example of pulsefit(3) and a C++ program are each
 * built against it twice, shared (libpulsefit.so, found at run time) and
 * static (libpulsefit.a with pkg-config --static), and run. `make
 * uninstall` removes every file and every folder the install created.
 * Uses the build directory of the binary under test ($PULSEFIT), so
 * nothing is rebuilt. */
#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "helpers.h"

/* The C++ program: evaluates a model through the public headers only and
 * prints the status, the library's version and P at t = 0 and t = 0.1 s. */
static const char *CXX_PROGRAM =
    "#include <cstdio>\n"
    "#include <memory>\n"
    "#include <vector>\n"
    "#include <pulsefit/pulsefit.h>\n"
    "int main(int argc, char **argv) {\n"
    "  pf_init();\n"
    "  std::unique_ptr<pf_params> p(new pf_params());\n"
    "  pf_model m;\n"
    "  pf_error err;\n"
    "  if (argc != 2 || pf_params_read_file(argv[1], p.get(), &err) != PF_OK ||\n"
    "      pf_model_init(&m, p.get(), 0, &err) != PF_OK) return 1;\n"
    "  std::vector<double> t = {0, 0.1}, P(2);\n"
    "  pf_model_out out = {};\n"
    "  out.P_mmHg = P.data();\n"
    "  pf_status st = pf_model_eval(&m, t.data(), t.size(), &out);\n"
    "  std::printf(\"%s %s %.10g %.10g\\n\", pf_status_string(st), pf_version(), P[0], P[1]);\n"
    "  return st == PF_OK && pf_version_number() == PF_VERSION_NUMBER ? 0 : 1;\n"
    "}\n";

/* Runs a shell command; returns its exit status. Output goes to log. */
static int sh(const char *cmd, const char *log) {
  char full[8192];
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

/* Builds SRC (in dir) as OUT with COMPILER, shared or static, through the
 * installed pulsefit.pc, then checks with readelf whether OUT needs
 * libpulsefit.so. */
static void build_against(const char *dir, const char *compiler, const char *src,
                          const char *out, int shared, const char *log) {
  char cmd[4096];
  const char *libs = shared ? "$(pkg-config --libs pulsefit)"
                            /* the archive, and what it needs */
                            : "$(pkg-config --static --libs pulsefit | sed s/-lpulsefit/-l:libpulsefit.a/)";
  snprintf(cmd, sizeof cmd,
           "export PKG_CONFIG_PATH=%s/usr/lib/pkgconfig; cd %s && "
           "%s -Wall -Wextra -Werror $(pkg-config --cflags pulsefit) %s -o %s %s"
           " $PF_TEST_LDFLAGS" /* make sanitize: the library is instrumented */
           " && readelf -d %s",
           dir, dir, compiler, src, out, libs, out);
  assert_int_equal(sh(cmd, log), 0);
  char *text = pf_test_read_file(log);
  int needs = strstr(text, "[libpulsefit.so.") != NULL;
  if (needs != shared) print_error("%s: %s libpulsefit.so\n%s", out, needs ? "needs" : "lacks", text);
  assert_int_equal(needs, shared);
  free(text);
}

/* Runs dir/prog ARGS (with the installed lib on LD_LIBRARY_PATH when
 * shared); returns its output (malloc'd). */
static char *run_prog(const char *dir, const char *prog, const char *args, int shared,
                      const char *log) {
  char cmd[4096];
  snprintf(cmd, sizeof cmd, "%s%s%s %s/%s %s", shared ? "LD_LIBRARY_PATH=" : "",
           shared ? dir : "", shared ? "/usr/lib" : "", dir, prog, args);
  assert_int_equal(sh(cmd, log), 0);
  return pf_test_read_file(log);
}

static void test_install_build_against_it_and_uninstall(void **state) {
  (void)state;
  char build[1024], cmd[4096], path[1200], log[1200], here[1024];
  pf_test_build_dir(build, sizeof build);
  snprintf(here, sizeof here, "%s", getenv("PWD") ? getenv("PWD") : ".");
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

  /* pulsefit(3) names every public header and carries the version */
  snprintf(path, sizeof path, "%s/usr/share/man/man3/pulsefit.3", dir);
  text = pf_test_read_file(path);
  assert_non_null(text);
  assert_non_null(strstr(text, ".TH PULSEFIT 3"));
  assert_null(strstr(text, "@VERSION@"));
  DIR *d = opendir("include/pulsefit");
  assert_non_null(d);
  int n_headers = 0;
  for (struct dirent *e; (e = readdir(d)) != NULL;) {
    if (strstr(e->d_name, ".h") == NULL || strcmp(e->d_name, "export.h") == 0) continue;
    char want[300];
    snprintf(want, sizeof want, "pulsefit/%s", e->d_name);
    if (strstr(text, want) == NULL) print_error("pulsefit(3) does not name %s\n", want);
    assert_non_null(strstr(text, want));
    n_headers++;
  }
  closedir(d);
  assert_true(n_headers >= 10);
  free(text);

  /* the docs */
  const char *docs[] = {"README.md", "architecture.md", "cli.md", "formats.md"};
  for (int i = 0; i < 4; i++) {
    snprintf(path, sizeof path, "%s/usr/share/doc/pulsefit/%s", dir, docs[i]);
    if (!pf_test_exists(path)) print_error("%s is missing\n", path);
    assert_true(pf_test_exists(path));
  }

  /* pulsefit.pc: the libraries behind libpulsefit are private */
  snprintf(cmd, sizeof cmd,
           "export PKG_CONFIG_PATH=%s/usr/lib/pkgconfig; echo shared: $(pkg-config --libs pulsefit);"
           " echo static: $(pkg-config --static --libs pulsefit)",
           dir);
  assert_int_equal(sh(cmd, log), 0);
  text = pf_test_read_file(log);
  char *st = strstr(text, "static:");
  assert_non_null(st);
  *st = '\0';
  assert_non_null(strstr(text, "-lpulsefit"));
  assert_null(strstr(text, "-lgsl"));
  assert_non_null(strstr(st + 1, "-lgsl"));
  assert_non_null(strstr(st + 1, "-lcsv"));
  free(text);

  /* the C example of pulsefit(3), shared and static: its fit of the demo
   * beat has the RMSE that the installed pulsefit reports */
  snprintf(cmd, sizeof cmd,
           "awk \"/^\\.SH EXAMPLE/{f=1;next} f&&/^\\.nf/{g=1;next} g&&/^\\.fi/{exit} g\" "
           "%s/usr/share/man/man3/pulsefit.3 | sed -e \"s/\\\\\\\\e/\\\\\\\\/g\" -e \"s/\\\\\\\\-/-/g\" "
           "> %s/example.c && grep -q pf_fit_run %s/example.c",
           dir, dir, dir);
  assert_int_equal(sh(cmd, log), 0);
  snprintf(cmd, sizeof cmd,
           "%s/usr/bin/pulsefit fit %s/datasets/pwdb_subj0244_aortic_root.csv --params "
           "%s/fits/aorta.ini -o %s/cli -q && cat %s/cli/*.json",
           dir, here, here, dir, dir);
  int rc = sh(cmd, log);
  assert_true(rc == 0);
  text = pf_test_read_file(log);
  const char *k = strstr(text, "\"rmse_mmHg\"");
  assert_non_null(k);
  double cli_rmse = strtod(strchr(k, ':') + 1, NULL);
  free(text);
  char args[2400];
  snprintf(args, sizeof args, "%s/fits/aorta.ini %s/datasets/pwdb_subj0244_aortic_root.csv", here,
           here);
  for (int shared = 1; shared >= 0; shared--) {
    const char *exe = shared ? "example-shared" : "example-static";
    build_against(dir, "cc -std=c11", "example.c", exe, shared, log);
    text = run_prog(dir, exe, args, shared, log);
    double rmse = 0;
    const char *r = strstr(text, "RMSE ");
    assert_non_null(r);
    rmse = strtod(r + 5, NULL);
    assert_near(rmse, cli_rmse, 0.0005); /* printed with 3 decimals */
    free(text);
  }

  /* the C++ program, shared and static */
  snprintf(path, sizeof path, "%s/prog.cpp", dir);
  FILE *f = fopen(path, "w");
  assert_non_null(f);
  fputs(CXX_PROGRAM, f);
  fclose(f);
  snprintf(args, sizeof args, "%s/fits/paper-radial.ini", here);
  for (int shared = 1; shared >= 0; shared--) {
    const char *exe = shared ? "prog-shared" : "prog-static";
    build_against(dir, "c++ -std=c++11", "prog.cpp", exe, shared, log);
    text = run_prog(dir, exe, args, shared, log);
    const char *ok = strstr(text, "ok ");
    assert_non_null(ok);
    char *end;
    strtod(ok + 3, &end); /* the version: "0.1.0" reads as 0.1 */
    end = strchr(ok + 3, ' ');
    assert_non_null(end);
    double p0 = strtod(end, &end), p1 = strtod(end, NULL);
    /* P(0) = P_ref = 99 mmHg: P_s(0) = 0 by Eq. (59) and no flow before the
     * front (Table 1, model-notes §1); P(0.1 s) is the systolic upstroke. */
    assert_close(p0, 99.0, 1e-9);
    assert_true(p1 > 110 && p1 < 130);
    free(text);
  }

  /* make uninstall removes every installed file, and the folders: the
   * prefix did not exist before the install */
  snprintf(cmd, sizeof cmd, "make -s BUILD=%s PREFIX=%s/usr uninstall", build, dir);
  assert_int_equal(sh(cmd, log), 0);
  const char *gone[] = {"bin/pulsefit", "lib/libpulsefit.a", "lib/libpulsefit.so",
                        "lib/pkgconfig/pulsefit.pc", "share/man/man1/pulsefit.1",
                        "share/man/man3/pulsefit.3", "include/pulsefit", "share/doc/pulsefit",
                        "lib", "share", ""};
  for (int i = 0; i < 11; i++) {
    snprintf(path, sizeof path, "%s/usr/%s", dir, gone[i]);
    if (pf_test_exists(path)) print_error("%s is still there\n", path);
    assert_false(pf_test_exists(path));
  }
}

/* Into a prefix that already has the standard folders (with a file of
 * someone else's in lib/), make uninstall keeps those folders. */
static void test_uninstall_keeps_folders_it_did_not_create(void **state) {
  (void)state;
  char build[1024], cmd[4096], path[1200], log[1200];
  pf_test_build_dir(build, sizeof build);
  const char *dir = pf_test_temp_dir();
  snprintf(log, sizeof log, "%s/log", dir);
  snprintf(cmd, sizeof cmd,
           "mkdir -p %s/usr/lib/pkgconfig %s/usr/include %s/usr/share/man/man1 && touch %s/usr/lib/other.so"
           " && make -s BUILD=%s PREFIX=%s/usr install && make -s BUILD=%s PREFIX=%s/usr uninstall",
           dir, dir, dir, dir, build, dir, build, dir);
  assert_int_equal(sh(cmd, log), 0);
  const char *kept[] = {"lib/other.so", "lib/pkgconfig", "include", "share/man/man1"};
  for (int i = 0; i < 4; i++) {
    snprintf(path, sizeof path, "%s/usr/%s", dir, kept[i]);
    if (!pf_test_exists(path)) print_error("%s was removed\n", path);
    assert_true(pf_test_exists(path));
  }
  const char *gone[] = {"bin", "share/man/man3", "share/doc", "include/pulsefit"};
  for (int i = 0; i < 4; i++) {
    snprintf(path, sizeof path, "%s/usr/%s", dir, gone[i]);
    if (pf_test_exists(path)) print_error("%s is still there\n", path);
    assert_false(pf_test_exists(path));
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_install_build_against_it_and_uninstall),
      cmocka_unit_test(test_uninstall_keeps_folders_it_did_not_create),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
