/* test_cli_options.c: the option tables of every command (issue 11 "one
 * option table per command", issue 15 "one meaning per option"): ids and
 * handlers checked by the hidden `pulsefit --check-options`, the error of a
 * bad option names that option, -q and --version on every command,
 * `--version extra` refused, `recover --trials 0` refused; one name per
 * meaning (--input-format, --format for the output), '-' for standard input
 * and output, -o described as a file or a folder, and the messages for a
 * folder or a recording in the wrong place. */
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "helpers.h"

/* Every command of `pulsefit --help`. */
static const char *const COMMANDS[] = {"model", "derive", "inspect", "profile", "fit",
                                       "synth", "recover", "batch", "index", "merge"};
#define N_COMMANDS (sizeof COMMANDS / sizeof COMMANDS[0])

static void expect_status(const struct pf_run *r, int status) {
  if (r->status != status)
    print_error("exit %d (want %d); stdout: %s\nstderr: %s\n", r->status, status, r->out, r->err);
  assert_int_equal(r->status, status);
}

/* Each table: ids > 0 and unique, no name or letter twice, and a handler
 * that refuses an id of no option instead of falling through into another
 * option (the old cmd_index.c set the CI limit for any unmatched name). */
static void test_every_table_and_handler_is_checked(void **state) {
  (void)state;
  struct pf_run r = pf_run_cli("--check-options", NULL);
  expect_status(&r, 0);
  assert_string_equal(r.err, "");
  pf_run_free(&r);
}

/* The list above is the list of `pulsefit --help`. */
static void test_the_command_list_is_complete(void **state) {
  (void)state;
  struct pf_run r = pf_run_cli("--help", NULL);
  expect_status(&r, 0);
  int listed = 0;
  for (const char *s = strstr(r.out, "Commands:\n"); s && (s = strstr(s, "\n  ")) != NULL; s++) {
    if (s[3] == ' ' || s[3] == '-') break;
    listed++;
  }
  assert_int_equal(listed, (int)N_COMMANDS);
  for (size_t i = 0; i < N_COMMANDS; i++) {
    char want[32];
    snprintf(want, sizeof want, "\n  %s ", COMMANDS[i]);
    assert_non_null(strstr(r.out, want));
  }
  pf_run_free(&r);
}

/* `inspect -beat.csv` said "unknown option 'inspect'". */
static void test_a_bad_option_is_named(void **state) {
  (void)state;
  struct pf_run r = pf_run_cli("inspect", "-beat.csv", NULL);
  expect_status(&r, 2);
  assert_null(strstr(r.err, "'inspect'"));
  assert_non_null(strstr(r.err, "unknown option '-b' in '-beat.csv'"));
  assert_non_null(strstr(r.err, "./-beat.csv"));
  pf_run_free(&r);
  r = pf_run_cli("fit", "x.csv", "--nope=3", NULL);
  expect_status(&r, 2);
  assert_non_null(strstr(r.err, "unknown option '--nope'"));
  pf_run_free(&r);
  r = pf_run_cli("model", "fits/paper-radial.ini", "--summary=yes", NULL);
  expect_status(&r, 2);
  assert_non_null(strstr(r.err, "option '--summary' takes no argument"));
  pf_run_free(&r);
  r = pf_run_cli("derive", "fits/paper-radial.ini", "-o", NULL);
  expect_status(&r, 2);
  assert_non_null(strstr(r.err, "option '-o' needs an argument"));
  pf_run_free(&r);
}

/* -q and --version on every command; --version takes no other argument. */
static void test_quiet_and_version_on_every_command(void **state) {
  (void)state;
  for (size_t i = 0; i < N_COMMANDS; i++) {
    struct pf_run r = pf_run_cli(COMMANDS[i], "--version", NULL);
    expect_status(&r, 0);
    assert_string_equal(r.out, "pulsefit 0.1.0\n");
    pf_run_free(&r);
    r = pf_run_cli(COMMANDS[i], "--version", "extra", NULL);
    expect_status(&r, 2);
    assert_non_null(strstr(r.err, "--version takes no other argument, got 'extra'"));
    assert_string_equal(r.out, "");
    pf_run_free(&r);
    r = pf_run_cli(COMMANDS[i], "-q", "--help", NULL);
    expect_status(&r, 0);
    assert_non_null(strstr(r.out, "-q, --quiet"));
    assert_non_null(strstr(r.out, "--version"));
    pf_run_free(&r);
  }
  struct pf_run r = pf_run_cli("--version", "extra", NULL);
  expect_status(&r, 2);
  pf_run_free(&r);
}

/* --profile NAME (docs/cli.md): a name that is no free parameter of the
 * file is a usage error (exit 2) naming it and the free ones, before any
 * fit or output; a value that is neither a mode nor SECTION.KEY too; the
 * same for batch. */
static void test_profile_name_must_be_free(void **state) {
  (void)state;
  const char *out = pf_test_temp_dir();
  struct pf_run r = pf_run_cli("fit", "datasets/mimic_041s01_abp_beat1.csv", "-p", "fits/aorta.ini",
                               "-o", out, "--profile", "F.nosuch", NULL);
  expect_status(&r, 2);
  assert_non_null(strstr(r.err, "--profile F.nosuch: no such parameter"));
  assert_non_null(strstr(r.err, "F.gamma"));
  assert_string_equal(r.out, "");
  pf_run_free(&r);
  r = pf_run_cli("fit", "datasets/mimic_041s01_abp_beat1.csv", "-p", "fits/aorta.ini", "-o", out,
                 "--profile", "F.n", NULL);
  expect_status(&r, 2);
  assert_non_null(strstr(r.err, "F.n: not a free parameter"));
  pf_run_free(&r);
  r = pf_run_cli("fit", "datasets/mimic_041s01_abp_beat1.csv", "-p", "fits/aorta.ini", "-o", out,
                 "--profile", "wide", NULL);
  expect_status(&r, 2);
  assert_non_null(strstr(r.err, "not 'wide'"));
  pf_run_free(&r);
  r = pf_run_cli("batch", "datasets", "-p", "fits/aorta.ini", "-o", out, "--profile", "G.c", NULL);
  expect_status(&r, 2);
  assert_non_null(strstr(r.err, "--profile G.c: no such parameter"));
  pf_run_free(&r);
}

static void test_recover_refuses_zero_trials(void **state) {
  (void)state;
  struct pf_run r = pf_run_cli("recover", "--trials", "0", "fits/paper-radial.ini", NULL);
  expect_status(&r, 2);
  assert_non_null(strstr(r.err, "--trials needs at least 1"));
  assert_string_equal(r.out, "");
  pf_run_free(&r);
}


/* Runs the CLI with stdin from the file in_path; returns the exit status
 * and stdout in *out (malloc'd). */
static int run_with_stdin(const char *in_path, char **out, const char *const *args) {
  char tmpl[] = "/tmp/pf-stdout-XXXXXX";
  int fd = mkstemp(tmpl);
  assert_true(fd >= 0);
  pid_t pid = fork();
  assert_true(pid >= 0);
  if (pid == 0) {
    int in = open(in_path, O_RDONLY), devnull = open("/dev/null", O_WRONLY);
    dup2(in, 0);
    dup2(fd, 1);
    dup2(devnull, 2);
    const char *bin = getenv("PULSEFIT") ? getenv("PULSEFIT") : "build/pulsefit";
    char *argv[16] = {(char *)bin};
    for (int i = 0; args[i] != NULL && i < 14; i++) argv[i + 1] = (char *)args[i];
    execv(bin, argv);
    _exit(127);
  }
  int status = 0;
  waitpid(pid, &status, 0);
  close(fd);
  *out = pf_test_read_file(tmpl);
  remove(tmpl);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

/* '-' is standard output for -o and standard input for a parameter file or
 * a recording (model -o - wrote a file named '-'). */
static void test_dash_is_standard_input_and_output(void **state) {
  (void)state;
  remove("-");
  struct pf_run r = pf_run_cli("model", "fits/aorta.ini", "-o", "-", NULL);
  expect_status(&r, 0);
  assert_int_equal(strncmp(r.out, "t_s,P_mmHg,", 11), 0);
  assert_false(pf_test_exists("-"));
  pf_run_free(&r);
  r = pf_run_cli("fit", "datasets/mimic_041s01_abp_beat1.csv", "-p", "fits/aorta.ini", "-o", "-",
                 NULL);
  expect_status(&r, 2);
  assert_non_null(strstr(r.err, "-o takes a folder"));
  assert_false(pf_test_exists("-"));
  pf_run_free(&r);
  char *out = NULL;
  const char *model[] = {"model", "-", NULL};
  assert_int_equal(run_with_stdin("fits/aorta.ini", &out, model), 0);
  assert_int_equal(strncmp(out, "t_s,P_mmHg,", 11), 0);
  free(out);
  const char *derive[] = {"derive", "--format", "json", "-", "-o", "-", NULL};
  assert_int_equal(run_with_stdin("fits/paper-aorta.ini", &out, derive), 0);
  assert_non_null(strstr(out, "\"parameter_file\":\t\"-\""));
  free(out);
  const char *inspect[] = {"inspect", "-", NULL};
  assert_int_equal(run_with_stdin("datasets/mimic_041s01_abp_beat1.csv", &out, inspect), 0);
  assert_int_equal(strncmp(out, "file           -\nformat         csv\n", 36), 0);
  free(out);
  assert_false(pf_test_exists("-"));
}

/* --format is the output format, --input-format the input format; the old
 * spellings still work for one version, with a warning naming the new. */
static void test_one_name_per_meaning(void **state) {
  (void)state;
  struct pf_run r = pf_run_cli("inspect", "--input-format", "csv",
                               "datasets/mimic_041s01_abp_beat1.csv", "--format", "json", NULL);
  expect_status(&r, 0);
  assert_string_equal(r.err, "");
  assert_non_null(strstr(r.out, "\"format\""));
  pf_run_free(&r);
  r = pf_run_cli("inspect", "--format", "csv", "datasets/mimic_041s01_abp_beat1.csv", NULL);
  expect_status(&r, 0);
  assert_non_null(strstr(r.err, "is now --input-format"));
  pf_run_free(&r);
  r = pf_run_cli("inspect", "--format", "xml", "datasets/mimic_041s01_abp_beat1.csv", NULL);
  expect_status(&r, 2);
  assert_non_null(strstr(r.err, "--format is table or json"));
  pf_run_free(&r);
  r = pf_run_cli("inspect", "--input-format", "sphygmocor", "datasets/sphygmocor_named_pwa.txt",
                 NULL);
  expect_status(&r, 0);
  assert_non_null(strstr(r.err, "'sphygmocor' is now 'sphygmocor-pwa'"));
  pf_run_free(&r);
  r = pf_run_cli("fit", "--input-format", "nope", "x.csv", "-p", "fits/aorta.ini", "-o", "x", NULL);
  expect_status(&r, 2);
  assert_non_null(strstr(r.err, "auto, csv, sphygmocor-pwa, sphygmocor-summary, wfdb"));
  pf_run_free(&r);
  const char *cmds[] = {"fit", "batch", "inspect"};
  for (int i = 0; i < 3; i++) {
    r = pf_run_cli(cmds[i], "--help", NULL);
    assert_non_null(strstr(r.out, "--input-format FMT"));
    assert_non_null(strstr(r.out, "sphygmocor-pwa"));
    pf_run_free(&r);
  }
}

/* Every -o says whether it takes a file or a folder. */
static void test_every_output_option_says_file_or_folder(void **state) {
  (void)state;
  for (size_t i = 0; i < N_COMMANDS; i++) {
    struct pf_run r = pf_run_cli(COMMANDS[i], "--help", NULL);
    const char *o = strstr(r.out, "-o, --output");
    if (o != NULL) {
      const char *eol = strchr(o, '\n');
      char line[256];
      snprintf(line, sizeof line, "%.*s", (int)(eol - o), o);
      if (!strstr(line, "output file") && !strstr(line, "output folder"))
        print_error("%s: %s\n", COMMANDS[i], line);
      assert_true(strstr(line, "output file") || strstr(line, "output folder"));
    }
    pf_run_free(&r);
  }
}

/* A folder or a recording where it does not belong: named as such. */
static void test_misplaced_files_are_named(void **state) {
  (void)state;
  struct pf_run r = pf_run_cli("inspect", "datasets", NULL);
  expect_status(&r, 3);
  assert_non_null(strstr(r.err, "datasets: is a folder, not a recording"));
  pf_run_free(&r);
  r = pf_run_cli("fit", "datasets", "-p", "fits/aorta.ini", "-o", "/nonexistent/x", NULL);
  expect_status(&r, 3);
  assert_non_null(strstr(r.err, "pulsefit batch datasets"));
  pf_run_free(&r);
  const char *cmds[] = {"model", "derive", "profile", "synth", "recover"};
  for (int i = 0; i < 5; i++) {
    r = pf_run_cli(cmds[i], "fits", NULL);
    expect_status(&r, 3);
    assert_non_null(strstr(r.err, "fits: is a folder, not a parameter file"));
    pf_run_free(&r);
  }
  char out[4096];
  snprintf(out, sizeof out, "%s/o", pf_test_temp_dir());
  r = pf_run_cli("fit", "datasets/mimic_041s01_abp_beat1.csv", "--params",
                 "datasets/mimic_041s01_abp_beat1.csv", "-o", out, NULL);
  expect_status(&r, 3);
  assert_non_null(strstr(r.err, "is a recording, not a parameter file"));
  assert_false(pf_test_exists(out));
  pf_run_free(&r);
  r = pf_run_cli("batch", "datasets", "--params", "fits", "-o", out, NULL);
  expect_status(&r, 3);
  assert_non_null(strstr(r.err, "fits: is a folder, not a parameter file"));
  pf_run_free(&r);
  r = pf_run_cli("batch", "datasets", "--params", "datasets/mimic_041s01_abp_beat1.csv", "-o", out,
                 NULL);
  expect_status(&r, 3);
  assert_non_null(strstr(r.err, "is a recording, not a parameter file"));
  pf_run_free(&r);
  r = pf_run_cli("fit", "radial=datasets/mimic_041s01_abp_beat1.csv", "--params",
                 "fits/aorta.ini", "-o", out, NULL);
  expect_status(&r, 2);
  assert_non_null(strstr(r.err, "fits/aorta.ini has no site 'radial' (its one site is aorta)"));
  assert_non_null(strstr(r.err, "fits/radial.ini"));
  pf_run_free(&r);
}

/* A warning once: in inspect's report, not on stderr too (the SphygmoCor
 * padding warning was printed on both; the padding is now read as the
 * layout, without a warning, so a PAP recording's two warnings stand in). */
static void test_a_warning_is_printed_once(void **state) {
  (void)state;
  char pap[4096];
  snprintf(pap, sizeof pap, "%s/datasets/raw/physionet-mimicdb/041s01_PAP.csv",
           pf_test_shared_dir());
  struct pf_run r = pf_run_cli("inspect", pap, NULL);
  expect_status(&r, 0);
  assert_string_equal(r.err, "");
  const char *w = strstr(r.out, "not a systemic arterial pressure");
  assert_non_null(w);
  assert_null(strstr(w + 1, "not a systemic arterial pressure"));
  pf_run_free(&r);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_every_table_and_handler_is_checked),
      cmocka_unit_test(test_the_command_list_is_complete),
      cmocka_unit_test(test_a_bad_option_is_named),
      cmocka_unit_test(test_quiet_and_version_on_every_command),
      cmocka_unit_test(test_recover_refuses_zero_trials),
      cmocka_unit_test(test_dash_is_standard_input_and_output),
      cmocka_unit_test(test_one_name_per_meaning),
      cmocka_unit_test(test_every_output_option_says_file_or_folder),
      cmocka_unit_test(test_misplaced_files_are_named),
      cmocka_unit_test(test_a_warning_is_printed_once),
      cmocka_unit_test(test_profile_name_must_be_free),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
