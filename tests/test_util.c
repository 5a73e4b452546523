/* test_util.c: the shared utilities of src/base/util.h against independent
 * references: splitmix64's published first output for state 0 (Vigna's
 * splitmix64.c: 0xE220A8397B1DCDAF), R's quantile(type = 7) values, the
 * median of odd and even counts, the comparison order, the growing array
 * and the atomic writer's temporary-file names. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "helpers.h"
#include "base/util.h"
#include "io/output.h"

static void test_rng_is_splitmix64(void **state) {
  (void)state;
  struct pf_rng r;
  pf_rng_seed(&r, 0, 0); /* state 0 */
  double u = pf_rng_uniform(&r);
  /* the top 53 bits of 0xE220A8397B1DCDAF, over 2^53 */
  assert_true(u == (double)(0xE220A8397B1DCDAFULL >> 11) / 9007199254740992.0);
  /* neighbouring seeds give unrelated sequences: with the state
   * s * golden + k, seed 4 was seed 3 shifted by one draw (each draw adds
   * golden), so consecutive seeds and recover --random's cases drew the
   * same numbers one place apart. No value of seed 4's first 200 draws
   * occurs among seed 3's first 400, nor across streams. */
  struct pf_rng a, b;
  double seq3[400];
  pf_rng_seed(&a, 3, PF_RNG_STREAM_SYNTH);
  for (int i = 0; i < 400; i++) seq3[i] = pf_rng_uniform(&a);
  unsigned long long others[][2] = {{4, PF_RNG_STREAM_SYNTH}, {2, PF_RNG_STREAM_SYNTH},
                                    {3, PF_RNG_STREAM_SYNTH + 1}, {3, PF_RNG_STREAM_FIT}};
  for (size_t k = 0; k < sizeof others / sizeof others[0]; k++) {
    pf_rng_seed(&b, others[k][0], others[k][1]);
    for (int i = 0; i < 200; i++) {
      double v = pf_rng_uniform(&b);
      for (int j = 0; j < 400; j++) assert_false(v == seq3[j]);
    }
  }
  /* and the same (seed, stream) the same sequence */
  pf_rng_seed(&a, 3, PF_RNG_STREAM_SYNTH);
  for (int i = 0; i < 400; i++) assert_true(pf_rng_uniform(&a) == seq3[i]);
  /* normals: mean 0, variance 1 within 4 standard errors over 20000 draws */
  double s1 = 0, s2 = 0;
  pf_rng_seed(&a, 1, PF_RNG_STREAM_FIT);
  for (int i = 0; i < 20000; i++) {
    double z = pf_rng_normal(&a);
    s1 += z;
    s2 += z * z;
  }
  assert_near(s1 / 20000, 0.0, 4 / sqrt(20000.0));
  assert_near(s2 / 20000, 1.0, 4 * sqrt(2.0 / 20000));
}

static void test_quantiles_are_type_7(void **state) {
  (void)state;
  /* R: quantile(c(1, 2, 4, 8, 16), c(0, .1, .3, .5, .9, 1), type = 7)
   *    = 1.0 1.4 2.4 4.0 12.8 16.0 */
  const double x[] = {1, 2, 4, 8, 16};
  const double p[] = {0, 0.1, 0.3, 0.5, 0.9, 1};
  const double want[] = {1.0, 1.4, 2.4, 4.0, 12.8, 16.0};
  for (int i = 0; i < 6; i++) assert_close(pf_quantile_sorted_type7(x, 5, p[i]), want[i], 1e-15);
  assert_true(isnan(pf_quantile_sorted_type7(x, 0, 0.5)));
  assert_close(pf_quantile_sorted_type7(x, 5, -1), 1.0, 0); /* clamped */
  assert_close(pf_quantile_sorted_type7(x, 5, 2), 16.0, 0);
}

static void test_median_middle_value_or_mean_of_the_two(void **state) {
  (void)state;
  double odd[] = {5, 1, 4, 2, 3}, even[] = {9, 1, 3, 2}, one[] = {7};
  assert_close(pf_median(odd, 5), 3.0, 0);
  assert_close(pf_median(even, 4), 2.5, 0); /* (2 + 3) / 2, not 3 */
  assert_close(pf_median(one, 1), 7.0, 0);
  assert_true(isnan(pf_median(one, 0)));
  /* pf_median sorted in place */
  for (int i = 1; i < 4; i++) assert_true(even[i - 1] <= even[i]);
  double a = 1, b = 2;
  assert_true(pf_cmp_double(&a, &b) < 0 && pf_cmp_double(&b, &a) > 0 &&
              pf_cmp_double(&a, &a) == 0);
}

static void test_grow_doubles_and_keeps_contents(void **state) {
  (void)state;
  int *v = NULL;
  size_t cap = 0;
  for (int i = 0; i < 1000; i++) {
    assert_int_equal(pf_grow(&v, &cap, (size_t)i + 1, sizeof *v), 0);
    v[i] = i;
  }
  assert_int_equal(cap, 1024); /* 16, 32, ..., 1024 */
  for (int i = 0; i < 1000; i++) assert_int_equal(v[i], i);
  /* an impossible size fails and leaves the array as it was */
  int *keep = v;
  assert_int_equal(pf_grow(&v, &cap, SIZE_MAX / 2, sizeof *v), -1);
  assert_ptr_equal(v, keep);
  assert_int_equal(cap, 1024);
  free(v);
}

static void test_temp_names_of_the_atomic_writer(void **state) {
  (void)state;
  assert_true(pf_out_is_temp_name("fit.json.tmpA1b2C3"));
  assert_true(pf_out_is_temp_name("dir/row.csv.tmpXXXXXX"));
  assert_false(pf_out_is_temp_name("fit.json"));
  assert_false(pf_out_is_temp_name("a.tmp"));
  assert_false(pf_out_is_temp_name("notes.tmp.txt"));
  assert_false(pf_out_is_temp_name(".tmpABCDEF")); /* no file before it */
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_rng_is_splitmix64),
      cmocka_unit_test(test_quantiles_are_type_7),
      cmocka_unit_test(test_median_middle_value_or_mean_of_the_two),
      cmocka_unit_test(test_grow_doubles_and_keeps_contents),
      cmocka_unit_test(test_temp_names_of_the_atomic_writer),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
