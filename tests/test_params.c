/* test_params.c: the parameter-file reader (params.c, params_ini.c): units,
 * `fit LO HI`, every documented error with its line and key, and the
 * write/read round trip. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "helpers.h"
#include "pulsefit/model.h"
#include "pulsefit/params.h"

/* A valid one-site file; tests substitute lines into it. */
static const char *BASE =
    "[site radial]\n"                 /* 1 */
    "rho_b = 1000 kg/m^3\n"           /* 2 */
    "P_ref = 99 mmHg\n"               /* 3 */
    "u_c   = 78.5 cm/s fit 0 1000\n"  /* 4 */
    "\n"                              /* 5 */
    "[solitary] ; Eq. (59)\n"         /* 6 */
    "b1  = -6\n"                      /* 7 */
    "b2  = 400\n"                     /* 8 */
    "b3  = 100\n"                     /* 9 */
    "t_s = 0.182 s\n"                 /* 10 */
    "t0  = 1 s\n"                     /* 11 */
    "\n"                              /* 12 */
    "[term F]\n"                      /* 13 */
    "site   = radial ; may be left out\n" /* 14 */
    "q      = 4\n"                    /* 15 */
    "c      = 74.7e-4\n"              /* 16 */
    "kappa  = 1\n"                    /* 17 */
    "n      = 3\n"                    /* 18 */
    "sigma0 = 0.3\n"                  /* 19 */
    "gamma  = 50.6e-5\n"              /* 20 */
    "t0     = 1 s\n"                  /* 21 */
    "t_b    = 40 ms\n"                /* 22 */
    "L      = 2 m\n"                  /* 23 */
    "h      = 0.5 mm\n"               /* 24 */
    "z      = 40 cm\n"                /* 25 */
    "xi_m   = 1 mm\n"                 /* 26 */
    "R0     = 4 mm\n";                /* 27 */

/* BASE with line `line` (1-based) replaced by `with` (NULL deletes it). */
static char *edit(int line, const char *with) {
  char *out = calloc(1, strlen(BASE) + (with ? strlen(with) : 0) + 4);
  const char *s = BASE;
  for (int l = 1; *s; l++) {
    const char *nl = strchr(s, '\n');
    size_t len = (size_t)(nl - s) + 1;
    if (l == line) {
      if (with) { strcat(out, with); strcat(out, "\n"); }
    } else {
      strncat(out, s, len);
    }
    s += len;
  }
  return out;
}

/* Reads text and expects failure with status st at line, msg containing
 * `needle`. */
static void expect_error(const char *text, enum pf_status st, long line,
                         const char *needle) {
  struct pf_params p;
  struct pf_error err;
  enum pf_status got = pf_params_read_string(text, "t.ini", &p, &err);
  if (got == PF_OK) got = pf_model_check(&p, &err);
  if (got != st || err.line != line || strstr(err.msg, needle) == NULL)
    print_error("status %d (want %d), line %ld (want %ld), msg '%s' (want '%s')\n",
                got, st, err.line, line, err.msg, needle);
  assert_int_equal(got, st);
  assert_int_equal(err.line, line);
  assert_non_null(strstr(err.msg, needle));
  assert_string_equal(err.file, "t.ini");
}

static void test_base_file_reads_with_units_in_si(void **state) {
  (void)state;
  struct pf_params p;
  struct pf_error err;
  assert_int_equal(pf_params_read_string(BASE, "t.ini", &p, &err), PF_OK);
  assert_int_equal(p.n_sites, 1);
  assert_int_equal(p.n_terms, 1);
  assert_string_equal(p.site[0].name, "radial");
  assert_string_equal(p.term[0].name, "F");
  assert_close(p.site[0].p[PF_SITE_P_REF].value, 99 * 133.322387415, 1e-15);
  assert_close(p.site[0].p[PF_SITE_U_C].value, 0.785, 1e-15);
  assert_close(p.term[0].p[PF_TERM_T_B].value, 0.040, 1e-15);
  assert_close(p.term[0].p[PF_TERM_H].value, 0.5e-3, 1e-15);
  assert_close(p.term[0].p[PF_TERM_Z].value, 0.40, 1e-15);
  /* b1..b3 bare numbers are in the mmHg units Eq. (59) prints them in. */
  assert_close(p.sol.p[PF_SOL_B1].value, -6 * 133.322387415, 1e-15);
  assert_close(p.sol.p[PF_SOL_B3].value, 100 * 133.322387415, 1e-15);
  assert_int_equal(p.term[0].site, 0);
}

static void test_fit_marks_parameter_free_with_si_bounds(void **state) {
  (void)state;
  struct pf_params p;
  struct pf_error err;
  assert_int_equal(pf_params_read_string(BASE, "t.ini", &p, &err), PF_OK);
  const struct pf_param *u = &p.site[0].p[PF_SITE_U_C];
  assert_true(u->is_free);
  assert_close(u->lo, 0.0, 0);
  assert_close(u->hi, 10.0, 1e-15);
  assert_false(p.term[0].p[PF_TERM_Q].is_free);
  assert_int_equal(u->line, 4);
}

static void test_every_unit_of_the_contract_is_accepted(void **state) {
  (void)state;
  const struct { const char *key_line; int l; double si; int kind, key; } cases[] = {
      {"h = 0.05 cm", 24, 0.5e-3, PF_SEC_TERM, PF_TERM_H},
      {"h = 0.0005 m", 24, 0.5e-3, PF_SEC_TERM, PF_TERM_H},
      {"t_b = 0.04 s", 22, 0.04, PF_SEC_TERM, PF_TERM_T_B},
      {"P_ref = 13.2 kPa", 3, 13200, PF_SEC_SITE, PF_SITE_P_REF},
      {"P_ref = 13200 Pa", 3, 13200, PF_SEC_SITE, PF_SITE_P_REF},
      {"P_ref = 13200", 3, 13200, PF_SEC_SITE, PF_SITE_P_REF},
      {"u_c = 5 m/s", 4, 5, PF_SEC_SITE, PF_SITE_U_C},
      {"u_c = 500 mm/s", 4, 0.5, PF_SEC_SITE, PF_SITE_U_C},
      {"rho_b = 1.05 g/cm^3", 2, 1050, PF_SEC_SITE, PF_SITE_RHO_B},
  };
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    char *text = edit(cases[i].l, cases[i].key_line);
    struct pf_params p;
    struct pf_error err;
    assert_int_equal(pf_params_read_string(text, "t.ini", &p, &err), PF_OK);
    double v = cases[i].kind == PF_SEC_TERM ? p.term[0].p[cases[i].key].value
                                            : p.site[0].p[cases[i].key].value;
    assert_close(v, cases[i].si, 1e-14);
    free(text);
  }
}

static void test_unknown_section_is_an_error_at_its_line(void **state) {
  (void)state;
  char *t = edit(13, "[terms F]");
  expect_error(t, PF_ERR_PARSE, 13, "unknown section [terms F]");
  free(t);
}

static void test_unknown_key_is_an_error_naming_it(void **state) {
  (void)state;
  char *t = edit(17, "kapa = 1");
  expect_error(t, PF_ERR_PARSE, 17, "unknown key 'kapa'");
  free(t);
}

static void test_missing_key_names_key_and_section(void **state) {
  (void)state;
  char *t = edit(20, NULL); /* gamma */
  expect_error(t, PF_ERR_PARSE, 13, "missing required key 'gamma' in [term F]");
  free(t);
}

static void test_duplicate_key_is_an_error(void **state) {
  (void)state;
  char *t = edit(18, "n = 3\nn = 4");
  expect_error(t, PF_ERR_PARSE, 19, "duplicate key 'n'");
  free(t);
}

static void test_number_that_does_not_parse(void **state) {
  (void)state;
  char *t = edit(15, "q = four");
  expect_error(t, PF_ERR_PARSE, 15, "'four' is not a finite number");
  free(t);
  t = edit(15, "q = 1e999");
  expect_error(t, PF_ERR_PARSE, 15, "not a finite number");
  free(t);
  t = edit(15, "q = nan");
  expect_error(t, PF_ERR_PARSE, 15, "not a finite number");
  free(t);
}

static void test_unknown_unit(void **state) {
  (void)state;
  char *t = edit(23, "L = 2 furlongs");
  expect_error(t, PF_ERR_PARSE, 23, "unknown unit 'furlongs'");
  free(t);
}

static void test_unit_of_wrong_dimension(void **state) {
  (void)state;
  char *t = edit(15, "q = 4 mm");
  expect_error(t, PF_ERR_PARSE, 15, "unit 'mm' is a length, but q is a dimensionless");
  free(t);
  t = edit(22, "t_b = 40 mmHg");
  expect_error(t, PF_ERR_PARSE, 22, "but t_b is a time");
  free(t);
}

static void test_values_outside_their_domain(void **state) {
  (void)state;
  const struct { int line; const char *text; const char *needle; } cases[] = {
      {27, "R0 = 0 mm", "F.R0 = 0 m is outside its domain (> 0)"},
      {24, "h = -1 mm", "F.h"},
      {22, "t_b = 0 s", "F.t_b"},
      {18, "n = 0", "F.n = 0  is outside its domain (an integer >= 1)"},
      {18, "n = 2.5", "an integer >= 1"},
      {15, "q = -1", "F.q"},
      {3, "P_ref = 0 mmHg", "radial.P_ref"},
      {2, "rho_b = -1", "radial.rho_b"},
      {10, "t_s = 0 s", "solitary.t_s"},
      {26, "xi_m = -5 mm", "must exceed -R0"},
  };
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    char *t = edit(cases[i].line, cases[i].text);
    expect_error(t, PF_ERR_INVALID, cases[i].line, cases[i].needle);
    free(t);
  }
}

static void test_eps_b_squared_not_positive_names_term_and_eq24(void **state) {
  (void)state;
  /* eps_b^2 = 4 (u_b t_b kappa/R0)^2 + k^2 - 1 < 0 for small kappa. */
  char *t = edit(17, "kappa = 1e-4");
  expect_error(t, PF_ERR_INVALID, 13, "term F: eps_b^2 = ");
  expect_error(t, PF_ERR_INVALID, 13, "Eq. (24) needs eps_b > 0");
  free(t);
}

static void test_fit_bounds_errors(void **state) {
  (void)state;
  char *t = edit(4, "u_c = 78.5 cm/s fit 100 10");
  expect_error(t, PF_ERR_INVALID, 4, "need LO < HI");
  free(t);
  t = edit(4, "u_c = 78.5 cm/s fit 0 50");
  expect_error(t, PF_ERR_INVALID, 4, "outside its fit bounds");
  free(t);
  t = edit(4, "u_c = 78.5 cm/s fit 0");
  expect_error(t, PF_ERR_PARSE, 4, "expected 'NUMBER [UNIT] [fit LO HI]'");
  free(t);
}

static void test_structure_errors(void **state) {
  (void)state;
  char *t = edit(13, "[site radial]");
  expect_error(t, PF_ERR_PARSE, 13, "duplicate section [site radial]");
  free(t);
  t = edit(14, "site = femoral");
  expect_error(t, PF_ERR_PARSE, 14, "names site 'femoral'");
  free(t);
  t = edit(5, "this is not ini");
  expect_error(t, PF_ERR_PARSE, 5, "expected 'key = value'");
  free(t);
}

static void test_missing_file_is_an_io_error(void **state) {
  (void)state;
  struct pf_params p;
  struct pf_error err;
  assert_int_equal(pf_params_read_file("/nonexistent/x.ini", &p, &err), PF_ERR_IO);
  assert_string_equal(err.file, "/nonexistent/x.ini");
}

static void test_site_may_be_left_out_with_one_site(void **state) {
  (void)state;
  char *t = edit(14, NULL);
  struct pf_params p;
  struct pf_error err;
  assert_int_equal(pf_params_read_string(t, "t.ini", &p, &err), PF_OK);
  assert_int_equal(p.term[0].site, 0);
  free(t);
}

static void test_find_by_qualified_name(void **state) {
  (void)state;
  struct pf_params p;
  struct pf_error err;
  assert_int_equal(pf_params_read_string(BASE, "t.ini", &p, &err), PF_OK);
  const struct pf_key_info *info = NULL;
  struct pf_param *u = pf_params_find(&p, "radial.u_c", &info);
  assert_ptr_equal(u, &p.site[0].p[PF_SITE_U_C]);
  assert_string_equal(info->name, "u_c");
  assert_ptr_equal(pf_params_find(&p, "F.q", NULL), &p.term[0].p[PF_TERM_Q]);
  assert_ptr_equal(pf_params_find(&p, "solitary.b2", NULL), &p.sol.p[PF_SOL_B2]);
  assert_null(pf_params_find(&p, "F.nope", NULL));
  assert_null(pf_params_find(&p, "X.q", NULL));
  assert_null(pf_params_find(&p, "q", NULL));
}

static void test_write_then_read_gives_identical_values(void **state) {
  (void)state;
  struct pf_params p, q;
  struct pf_error err;
  char *t = edit(16, "c = 0.1234567890123456789");
  assert_int_equal(pf_params_read_string(t, "t.ini", &p, &err), PF_OK);
  char path[] = "/tmp/pf_roundtripXXXXXX";
  int fd = mkstemp(path);
  assert_true(fd >= 0);
  FILE *f = fdopen(fd, "w");
  assert_int_equal(pf_params_write(&p, f), PF_OK);
  fclose(f);
  assert_int_equal(pf_params_read_file(path, &q, &err), PF_OK);
  for (int k = 0; k < PF_TERM_NKEYS; k++) {
    assert_true(p.term[0].p[k].value == q.term[0].p[k].value);
    assert_string_equal(p.term[0].p[k].unit, q.term[0].p[k].unit);
  }
  for (int k = 0; k < PF_SITE_NKEYS; k++) {
    assert_true(p.site[0].p[k].value == q.site[0].p[k].value);
    assert_int_equal(p.site[0].p[k].is_free, q.site[0].p[k].is_free);
    assert_true(p.site[0].p[k].lo == q.site[0].p[k].lo);
    assert_true(p.site[0].p[k].hi == q.site[0].p[k].hi);
  }
  for (int k = 0; k < PF_SOL_NKEYS; k++)
    assert_true(p.sol.p[k].value == q.sol.p[k].value);
  remove(path);
  free(t);
}

static void test_presets_read_and_match_table1(void **state) {
  (void)state;
  struct pf_params p;
  struct pf_error err;
  assert_int_equal(pf_params_read_file("fits/paper-radial.ini", &p, &err), PF_OK);
  assert_int_equal(p.n_terms, 3);
  /* Table 1 read as in model-notes §1. */
  assert_close(p.term[2].p[PF_TERM_C].value, 95.9566, 1e-12);
  assert_close(p.term[2].p[PF_TERM_GAMMA].value, 7.7e-5, 1e-12);
  assert_close(p.term[2].p[PF_TERM_T_B].value, 0.015, 1e-12);
  assert_close(p.term[1].p[PF_TERM_Q].value, 2.25, 0);
  assert_int_equal(pf_params_read_file("fits/paper-aorta.ini", &p, &err), PF_OK);
  assert_close(p.term[0].p[PF_TERM_R0].value, 0.010, 1e-12);
  assert_close(p.site[0].p[PF_SITE_U_C].value, 0.0005, 1e-12);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_base_file_reads_with_units_in_si),
      cmocka_unit_test(test_fit_marks_parameter_free_with_si_bounds),
      cmocka_unit_test(test_every_unit_of_the_contract_is_accepted),
      cmocka_unit_test(test_unknown_section_is_an_error_at_its_line),
      cmocka_unit_test(test_unknown_key_is_an_error_naming_it),
      cmocka_unit_test(test_missing_key_names_key_and_section),
      cmocka_unit_test(test_duplicate_key_is_an_error),
      cmocka_unit_test(test_number_that_does_not_parse),
      cmocka_unit_test(test_unknown_unit),
      cmocka_unit_test(test_unit_of_wrong_dimension),
      cmocka_unit_test(test_values_outside_their_domain),
      cmocka_unit_test(test_eps_b_squared_not_positive_names_term_and_eq24),
      cmocka_unit_test(test_fit_bounds_errors),
      cmocka_unit_test(test_structure_errors),
      cmocka_unit_test(test_missing_file_is_an_io_error),
      cmocka_unit_test(test_site_may_be_left_out_with_one_site),
      cmocka_unit_test(test_find_by_qualified_name),
      cmocka_unit_test(test_write_then_read_gives_identical_values),
      cmocka_unit_test(test_presets_read_and_match_table1),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
