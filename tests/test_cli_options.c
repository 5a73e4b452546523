/* test_cli_options.c: the option tables of every command (issue 11 "one
 * option table per command", issue 15 "one meaning per option"): ids and
 * handlers checked by the hidden `pulsefit --check-options`, the error of a
 * bad option names that option, -q and --version on every command,
 * `--version extra` refused, `recover --trials 0` refused. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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

static void test_recover_refuses_zero_trials(void **state) {
  (void)state;
  struct pf_run r = pf_run_cli("recover", "--trials", "0", "fits/paper-radial.ini", NULL);
  expect_status(&r, 2);
  assert_non_null(strstr(r.err, "--trials needs at least 1"));
  assert_string_equal(r.out, "");
  pf_run_free(&r);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_every_table_and_handler_is_checked),
      cmocka_unit_test(test_the_command_list_is_complete),
      cmocka_unit_test(test_a_bad_option_is_named),
      cmocka_unit_test(test_quiet_and_version_on_every_command),
      cmocka_unit_test(test_recover_refuses_zero_trials),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
