/* test_recover_random.c: the random recovery benchmark (recover.h,
 * `pulsefit recover --random`): the draws are reproducible, lie inside the
 * bounds and away from the presets' start values, the reference optimum
 * is no worse than the truth, and the CLI prints its tables. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "helpers.h"
#include "pulsefit/recover.h"

static struct pf_recover_case *run_case(int terms, int pair, unsigned long long seed, int index) {
  struct pf_recover_random_opts o;
  pf_recover_random_opts_init(&o);
  o.terms = terms;
  o.pair = pair;
  o.seed = seed;
  o.fit.n_starts = 4; /* the draw, not the search, is under test here */
  o.fit.profile_u_c = 0;
  struct pf_recover_case *c = malloc(sizeof *c);
  assert_non_null(c);
  struct pf_error err = {0};
  assert_int_equal(pf_recover_random_case(&o, index, c, &err), PF_OK);
  return c;
}

static void test_cases_are_reproducible_and_differ_by_index(void **state) {
  (void)state;
  struct pf_recover_case *a = run_case(1, 0, 5, 0), *b = run_case(1, 0, 5, 0),
                         *c = run_case(1, 0, 5, 1);
  assert_int_equal(a->n_param, b->n_param);
  for (int k = 0; k < a->n_param; k++) assert_true(a->truth[k] == b->truth[k]);
  assert_true(a->ssr_fit == b->ssr_fit);
  int differ = 0;
  for (int k = 0; k < a->n_param; k++) differ += a->truth[k] != c->truth[k];
  assert_int_equal(differ, a->n_param);
  free(a);
  free(b);
  free(c);
}

/* Truths inside the bounds, never the presets' start values; q, u_c in
 * the documented ranges; noise at its SD; the reference optimum no worse
 * than the truth. */
static void test_truth_is_drawn_not_the_preset(void **state) {
  (void)state;
  for (int i = 0; i < 3; i++) {
    struct pf_recover_case *c = run_case(2, 0, 2, i);
    assert_int_equal(c->n_sites, 1);
    for (int k = 0; k < c->n_param; k++) {
      assert_true(c->truth[k] >= c->param[k].lo && c->truth[k] <= c->param[k].hi);
      const char *q = c->param[k].qname;
      if (strcmp(q, "F.q") == 0 || strcmp(q, "R1.q") == 0) {
        assert_true(c->truth[k] >= 2 && c->truth[k] <= 10);
        assert_true(c->truth[k] != 4 && c->truth[k] != 2.25);
      }
      if (strcmp(q, "aorta.u_c") == 0) assert_true(c->truth[k] > 0 && c->truth[k] != 0.5);
    }
    double n = (double)c->site[0].n;
    assert_true(c->ssr_truth / n > 0.25 * 0.5 && c->ssr_truth / n < 0.25 * 1.6);
    assert_true(c->ssr_ref <= c->ssr_truth);
    assert_true(c->period_s >= 0.7 && c->period_s <= 1.0);
    free(c);
  }
}

/* A pair: two sites of one beat length; with single, each site's beat is
 * also fitted alone (its own fit of as many samples, a u_c inside the
 * bounds); the profile at the true u_c from the truth is no worse than
 * the truth itself. */
static void test_pair_draws_two_sites(void **state) {
  (void)state;
  struct pf_recover_random_opts o;
  pf_recover_random_opts_init(&o);
  o.terms = 2;
  o.pair = 1;
  o.single = 1;
  o.fit.n_starts = 4;
  o.fit.profile_u_c = 0;
  struct pf_recover_case *c = malloc(sizeof *c);
  assert_non_null(c);
  struct pf_error err = {0};
  assert_int_equal(pf_recover_random_case(&o, 0, c, &err), PF_OK);
  assert_int_equal(c->n_sites, 2);
  assert_int_equal(c->site[0].n, c->site[1].n); /* one beat length */
  assert_true(c->u_c_truth[0] > 0 && c->u_c_truth[1] > 0);
  assert_int_equal(c->n_single, 2);
  for (int d = 0; d < 2; d++) {
    assert_int_equal(c->single_site[d].n, c->site[d].n);
    assert_true(c->single_site[d].rmse_mmhg > 0);
    assert_true(c->u_c_single[d] >= 0 && c->u_c_single[d] <= 10);
    assert_true(c->ssr_u_c_truth[d] <= c->ssr_truth);
  }
  free(c);
}

static void test_cli_prints_the_tables(void **state) {
  (void)state;
  struct pf_run r = pf_run_cli("recover", "--random", "2", "--terms", "1", "--seed", "3",
                               "--cases", "--rate", "100", "--noise-mmhg", "0.4", NULL);
  assert_int_equal(r.status, 0);
  assert_non_null(strstr(r.out, "100 Hz, noise 0.4 mmHg")); /* the options reach the draws */
  assert_non_null(strstr(r.out, "site 0: u_c true"));
  assert_non_null(strstr(r.out, "aorta, 1 term"));
  assert_non_null(strstr(r.out, "optimum"));
  assert_non_null(strstr(r.out, "u_c_within5%"));
  assert_non_null(strstr(r.out, "aorta.u_c"));
  assert_non_null(strstr(r.out, "case   1:"));
  pf_run_free(&r);
  r = pf_run_cli("recover", "--terms", "2", "fits/recovery-aorta.ini", NULL);
  assert_int_equal(r.status, 2);
  pf_run_free(&r);
  r = pf_run_cli("recover", "--random", "1", "fits/recovery-aorta.ini", NULL);
  assert_int_equal(r.status, 2);
  pf_run_free(&r);
  r = pf_run_cli("recover", "--random", "1", "--terms", "9", NULL);
  assert_int_equal(r.status, 2);
  pf_run_free(&r);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_cases_are_reproducible_and_differ_by_index),
      cmocka_unit_test(test_truth_is_drawn_not_the_preset),
      cmocka_unit_test(test_pair_draws_two_sites),
      cmocka_unit_test(test_cli_prints_the_tables),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
