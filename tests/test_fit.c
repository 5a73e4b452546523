/* test_fit.c: the fitter (fit.h): recovery of known parameters from
 * synthetic beats made by the forward model (the independent reference is
 * the generating parameter set), uncertainty that covers the truth, the
 * joint aortic-radial fit, unfittable data, determinism, bad input. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <gsl/gsl_errno.h>

#include "helpers.h"
#include "pulsefit/fit.h"
#include "pulsefit/recover.h"
#include "pulsefit/synth.h"

#define RECOVERY "fits/recovery-aorta.ini"


static const struct pf_fit_param *param(const struct pf_fit_result *r, const char *q) {
  for (int i = 0; i < r->n_free; i++)
    if (strcmp(r->param[i].qname, q) == 0) return &r->param[i];
  fail_msg("no free parameter %s", q);
  return NULL;
}

/* Fits beat b of site 0 of p from p's own values. */
static struct pf_fit_result *fit_one(const struct pf_params *p, const struct pf_beat *b,
                                     int starts, int profile) {
  struct pf_fit_options o;
  pf_fit_options_init(&o);
  o.n_starts = starts;
  o.profile_u_c = profile;
  struct pf_fit_result *r = pf_fit_result_alloc();
  struct pf_fit_data d = {0, b, NULL, 0, NULL};
  struct pf_error err;
  assert_int_equal(pf_fit_run(p, &d, 1, &o, r, &err), PF_OK);
  return r;
}

static void test_noise_free_beat_is_recovered_exactly_from_the_truth(void **state) {
  (void)state;
  struct pf_params *p = pf_test_load_params(RECOVERY);
  struct pf_beat *b = NULL;
  struct pf_error err;
  assert_int_equal(pf_synth_beat(p, 0, 128, 0.8, 0.0, 1, &b, &err), PF_OK);
  struct pf_fit_result *r = fit_one(p, b, 1, 0);
  assert_int_equal(r->status, PF_FIT_OK);
  assert_true(r->site[0].rmse_mmhg < 1e-3);
  /* The generating parameters are the reference. */
  assert_close(param(r, "aorta.u_c")->value, 1.5, 1e-3);
  assert_close(param(r, "F.t_b")->value, 0.08, 1e-3);
  assert_close(param(r, "F.kappa")->value, 0.1, 1e-3);
  pf_fit_result_free(r);
  pf_beat_free(b);
  free(p);
}

static void test_noisy_beat_gives_noise_level_rmse_and_a_ci_that_covers_u_c(void **state) {
  (void)state;
  struct pf_params *p = pf_test_load_params(RECOVERY);
  struct pf_beat *b = NULL;
  struct pf_error err;
  assert_int_equal(pf_synth_beat(p, 0, 128, 0.8, 0.5, 7, &b, &err), PF_OK);
  struct pf_fit_result *r = fit_one(p, b, 4, 1);
  assert_int_equal(r->status, PF_FIT_OK);
  /* 102 samples, 11 free parameters: E[RMSE] ~ 0.5 sqrt(91/102) = 0.47. */
  assert_true(r->site[0].rmse_mmhg > 0.35 && r->site[0].rmse_mmhg < 0.6);
  const struct pf_fit_param *uc = param(r, "aorta.u_c");
  assert_true(uc->ci95_lo <= 1.5 && 1.5 <= uc->ci95_hi);
  assert_true(isfinite(uc->stderr_) && uc->stderr_ > 0);
  /* The profile interval brackets the estimate. */
  assert_true(r->site[0].u_c_profile_lo < uc->value && uc->value < r->site[0].u_c_profile_hi);
  /* The dense-grid check sees no oscillation between samples. */
  assert_true(r->site[0].dense_max_dev_mmhg < r->site[0].max_abs_residual_mmhg + 1.0);
  for (int i = 0; i < r->n_free; i++) assert_true(isfinite(r->param[i].value));
  pf_fit_result_free(r);
  pf_beat_free(b);
  free(p);
}

static void test_same_seed_gives_identical_parameters(void **state) {
  (void)state;
  struct pf_params *p = pf_test_load_params(RECOVERY);
  struct pf_beat *b = NULL;
  struct pf_error err;
  assert_int_equal(pf_synth_beat(p, 0, 128, 0.8, 0.5, 3, &b, &err), PF_OK);
  struct pf_fit_result *r1 = fit_one(p, b, 6, 0), *r2 = fit_one(p, b, 6, 0);
  assert_int_equal(r1->n_free, r2->n_free);
  for (int i = 0; i < r1->n_free; i++) {
    assert_true(r1->param[i].value == r2->param[i].value);
    assert_true(r1->param[i].stderr_ == r2->param[i].stderr_ ||
                (isnan(r1->param[i].stderr_) && isnan(r2->param[i].stderr_)));
  }
  assert_int_equal(r1->evaluations, r2->evaluations);
  pf_fit_result_free(r1);
  pf_fit_result_free(r2);
  pf_beat_free(b);
  free(p);
}

static void test_joint_fit_recovers_shared_solitary_pulse_and_both_u_c(void **state) {
  (void)state;
  struct pf_params *p = pf_test_load_params("fits/pair.ini");
  /* Make the truth identifiable: a visible flow pulse at both sites. */
  pf_params_find(p, "AF.c", NULL)->value = 0.01;
  pf_params_find(p, "AF.kappa", NULL)->value = 0.1;
  pf_params_find(p, "aorta.u_c", NULL)->value = 1.5;
  pf_params_find(p, "radial.u_c", NULL)->value = 3.0;
  struct pf_beat *ba = NULL, *br = NULL;
  struct pf_error err;
  assert_int_equal(pf_synth_beat(p, 0, 128, 0.8, 0.2, 11, &ba, &err), PF_OK);
  assert_int_equal(pf_synth_beat(p, 1, 128, 0.8, 0.2, 12, &br, &err), PF_OK);
  struct pf_fit_options o;
  pf_fit_options_init(&o);
  o.n_starts = 2;
  o.profile_u_c = 0;
  struct pf_fit_result *r = pf_fit_result_alloc();
  struct pf_fit_data d[2] = {{0, ba, NULL, 0, NULL}, {1, br, NULL, 0, NULL}};
  assert_int_equal(pf_fit_run(p, d, 2, &o, r, &err), PF_OK);
  assert_int_equal(r->n_sites, 2);
  assert_true(r->site[0].rmse_mmhg < 0.3 && r->site[1].rmse_mmhg < 0.3);
  const struct pf_fit_param *ua = param(r, "aorta.u_c"), *ur = param(r, "radial.u_c");
  assert_true(ua->ci95_lo <= 1.5 && 1.5 <= ua->ci95_hi);
  assert_true(ur->ci95_lo <= 3.0 && 3.0 <= ur->ci95_hi);
  /* P_ref is shared: reported once, equal at both sites. */
  assert_true(r->fitted.site[0].p[PF_SITE_P_REF].value == r->fitted.site[1].p[PF_SITE_P_REF].value);
  assert_close(param(r, "aorta.P_ref")->value, 80 * 133.322387415, 0.01);
  pf_fit_result_free(r);
  pf_beat_free(ba);
  pf_beat_free(br);
  free(p);
}

static void test_flat_line_is_reported_failed_not_fitted(void **state) {
  (void)state;
  struct pf_params *p = pf_test_load_params(RECOVERY);
  struct pf_beat *b = pf_beat_alloc(100, 128);
  for (size_t j = 0; j < b->n; j++) b->p_mmhg[j] = 90.0;
  struct pf_fit_result *r = fit_one(p, b, 2, 0);
  assert_int_equal(r->status, PF_FIT_FAILED);
  assert_non_null(strstr(r->message, "flat line"));
  pf_fit_result_free(r);
  pf_beat_free(b);
  free(p);
}

static void test_pulmonary_pressure_is_not_systemic(void **state) {
  (void)state;
  struct pf_params *p = pf_test_load_params(RECOVERY);
  struct pf_beat *b = pf_beat_alloc(100, 128);
  for (size_t j = 0; j < b->n; j++) b->p_mmhg[j] = 12 + 10 * sin(3.14159 * (double)j / 100);
  struct pf_fit_result *r = fit_one(p, b, 2, 0);
  assert_int_equal(r->status, PF_FIT_FAILED);
  assert_non_null(strstr(r->message, "not a systemic"));
  pf_fit_result_free(r);
  pf_beat_free(b);
  free(p);
}

static void test_no_free_parameter_is_invalid_input(void **state) {
  (void)state;
  struct pf_params *p = pf_test_load_params("fits/paper-aorta.ini");
  struct pf_beat *b = NULL;
  struct pf_error err;
  assert_int_equal(pf_synth_beat(p, 0, 128, 0.8, 0.0, 1, &b, &err), PF_OK);
  struct pf_fit_options o;
  pf_fit_options_init(&o);
  struct pf_fit_result *r = pf_fit_result_alloc();
  struct pf_fit_data d = {0, b, NULL, 0, NULL};
  assert_int_equal(pf_fit_run(p, &d, 1, &o, r, &err), PF_ERR_INVALID);
  assert_non_null(strstr(err.msg, "no free parameter"));
  pf_fit_result_free(r);
  pf_beat_free(b);
  free(p);
}

static void test_kappa_bounds_above_the_data_rate_are_refused(void **state) {
  (void)state;
  struct pf_params *p = pf_test_load_params(RECOVERY);
  /* kappa >= 1 forces eps_b/(2 t_b) ~ u_b kappa/R0 ~ 360 rad/s > Nyquist/8. */
  struct pf_param *k = pf_params_find(p, "F.kappa", NULL);
  k->lo = 1.0;
  k->value = 1.0;
  struct pf_beat *b = NULL;
  struct pf_error err;
  assert_int_equal(pf_synth_beat(p, 0, 128, 0.8, 0.0, 1, &b, &err), PF_OK);
  struct pf_fit_options o;
  pf_fit_options_init(&o);
  struct pf_fit_result *r = pf_fit_result_alloc();
  struct pf_fit_data d = {0, b, NULL, 0, NULL};
  assert_int_equal(pf_fit_run(p, &d, 1, &o, r, &err), PF_ERR_INVALID);
  assert_non_null(strstr(err.msg, "above the"));
  pf_fit_result_free(r);
  pf_beat_free(b);
  free(p);
}

/* model-notes §2: L enters the pressure only through c L (Eq. 38), so a
 * fit with both free has a flat direction, which must be reported and
 * its parameters not presented as recovered. */
static void test_flat_direction_c_with_L_is_reported(void **state) {
  (void)state;
  struct pf_params *truth = pf_test_load_params(RECOVERY), *p = pf_test_load_params(RECOVERY);
  struct pf_param *L = pf_params_find(p, "F.L", NULL);
  L->is_free = 1;
  L->lo = 0.2;
  L->hi = 5;
  struct pf_beat *b = NULL;
  struct pf_error err;
  assert_int_equal(pf_synth_beat(truth, 0, 128, 0.8, 0.3, 4, &b, &err), PF_OK);
  struct pf_fit_result *r = fit_one(p, b, 4, 0);
  assert_int_equal(r->status, PF_FIT_OK);
  assert_non_null(strstr(r->degeneracy, "F.c"));
  assert_non_null(strstr(r->degeneracy, "F.L"));
  assert_true(isnan(param(r, "F.c")->stderr_));
  assert_true(isnan(param(r, "F.L")->stderr_));
  /* u_c is not part of the flat direction. */
  assert_true(isfinite(param(r, "aorta.u_c")->stderr_));
  pf_fit_result_free(r);
  pf_beat_free(b);
  free(p);
  free(truth);
}

/* The sum of squares is bimodal in t_s: at large t_s, with b1 at its bound,
 * P_s bends to mimic the true one and local runs stay there (3 of 40
 * recovery trials ended there before the P_s sweep). A fit started in that
 * basin must come out in the true one. Reference: the generating values. */
static void test_fit_started_in_the_large_t_s_basin_finds_the_true_one(void **state) {
  (void)state;
  struct pf_params *p = pf_test_load_params(RECOVERY), *start = malloc(sizeof *start);
  assert_non_null(start);
  struct pf_beat *b = NULL;
  struct pf_error err;
  assert_int_equal(pf_synth_beat(p, 0, 128, 0.8, 0.5, 6, &b, &err), PF_OK);
  *start = *p;
  start->sol.p[PF_SOL_T_S].value = 1.5;
  start->sol.p[PF_SOL_B1].value = start->sol.p[PF_SOL_B1].lo;
  struct pf_fit_result *r = fit_one(start, b, 1, 0);
  assert_int_equal(r->status, PF_FIT_OK);
  assert_close(param(r, "solitary.t_s")->value, 0.182, 0.25);
  assert_false(param(r, "solitary.b1")->at_bound);
  assert_true(r->site[0].rmse_mmhg < 0.55);
  pf_fit_result_free(r);
  pf_beat_free(b);
  free(start);
  free(p);
}

#define ABP_BEAT "datasets/mimic_041s01_abp_beat1.csv"

/* The bundled 041s01 ABP beat (125 Hz), read by the input layer. */
static struct pf_beat *abp_beat(void) {
  struct pf_beat *b = NULL;
  struct pf_error err;
  assert_int_equal(pf_beat_read(ABP_BEAT, NULL, &b, NULL, &err), PF_OK);
  return b;
}

/* A default fit of beat b with seed and tries, no profile. */
static struct pf_fit_result *fit_seeded(const struct pf_params *p, const struct pf_beat *b,
                                        unsigned long seed, int tries) {
  struct pf_fit_options o;
  pf_fit_options_init(&o);
  o.seed = seed;
  o.tries = tries;
  o.confirm_runs = 0; /* the single fit of the seed (no confirmation runs) */
  o.profile_u_c = 0;
  struct pf_fit_result *r = pf_fit_result_alloc();
  struct pf_fit_data d = {0, b, NULL, 0, NULL};
  struct pf_error err;
  assert_int_equal(pf_fit_run(p, &d, 1, &o, r, &err), PF_OK);
  return r;
}

/* Three terms added one stage at a time used to stall: the new term's
 * screened starts were the nearly vanishing ones, and on this bundled ABP
 * beat of MIMIC 041s01 seed 2 ended at 0.63 mmHg (seed 1 at 0.15). The
 * reference is model-notes §5's multi-start trial, 0.06 mmHg on a beat of
 * 041s01; the bar is the 0.2 mmHg for ABP beats, per seed. */
static void test_staged_three_term_fit_of_an_abp_beat_does_not_stall(void **state) {
  (void)state;
  struct pf_params *p = pf_test_load_params("fits/radial.ini");
  struct pf_beat *b = abp_beat();
  for (unsigned long seed = 1; seed <= 2; seed++) {
    struct pf_fit_result *r = fit_seeded(p, b, seed, 1);
    if (!(r->site[0].rmse_mmhg < 0.1)) fail_msg("seed %lu: RMSE %.3f mmHg", seed, r->site[0].rmse_mmhg);
    /* No term decays faster than the samples can show: 2 t_b >= 1/w_max,
     * w_max = Nyquist/8 = pi 125/8 rad/s (the beat is at 125 Hz). */
    for (int t = 0; t < r->fitted.n_terms; t++)
      assert_true(r->fitted.term[t].p[PF_TERM_T_B].value >= 0.5 / (3.14159265358979 * 125 / 8) * (1 - 1e-9));
    pf_fit_result_free(r);
  }
  pf_beat_free(b);
  free(p);
}

/* --tries N: the best of the seeded fits seed .. seed+N-1, each exactly the
 * single fit of its seed. Reference: the single fits themselves, on the
 * bundled ABP beat, where seeds 1 and 2 end in different optima. */
static void test_tries_keep_the_best_of_the_seeded_fits(void **state) {
  (void)state;
  struct pf_params *p = pf_test_load_params("fits/radial.ini");
  struct pf_beat *b = abp_beat();
  struct pf_fit_result *one[2];
  long evals = 0;
  for (int k = 0; k < 2; k++) {
    one[k] = fit_seeded(p, b, 1 + (unsigned long)k, 1);
    evals += one[k]->evaluations;
  }
  double r0 = one[0]->site[0].rmse_mmhg, r1 = one[1]->site[0].rmse_mmhg;
  assert_true(fabs(r0 - r1) > 1e-4); /* the precondition: the seeds differ */
  struct pf_fit_result *best = fit_seeded(p, b, 1, 2);
  assert_int_equal(best->tries, 2);
  assert_close(best->try_rmse_mmhg[0], r0, 1e-9);
  assert_close(best->try_rmse_mmhg[1], r1, 1e-9);
  assert_true(best->site[0].rmse_mmhg == fmin(r0, r1));
  assert_int_equal(best->evaluations, evals);
  for (int k = 0; k < 2; k++) pf_fit_result_free(one[k]);
  pf_fit_result_free(best);
  pf_beat_free(b);
  free(p);
}

/* t_b bounds that only allow an envelope faster than the samples can show
 * (2 t_b < 1/w_max, 10 ms at 128 Hz) are refused as invalid input. */
static void test_t_b_bounds_below_the_data_rate_are_refused(void **state) {
  (void)state;
  struct pf_params *p = pf_test_load_params(RECOVERY);
  struct pf_beat *b = NULL;
  struct pf_error err;
  assert_int_equal(pf_synth_beat(p, 0, 128, 0.8, 0.0, 1, &b, &err), PF_OK);
  struct pf_param *tb = &p->term[0].p[PF_TERM_T_B];
  tb->lo = 0.002;
  tb->hi = 0.008;
  tb->value = 0.005;
  struct pf_fit_options o;
  pf_fit_options_init(&o);
  struct pf_fit_result *r = pf_fit_result_alloc();
  struct pf_fit_data d = {0, b, NULL, 0, NULL};
  assert_int_equal(pf_fit_run(p, &d, 1, &o, r, &err), PF_ERR_INVALID);
  assert_non_null(strstr(err.msg, "t_b"));
  pf_fit_result_free(r);
  pf_beat_free(b);
  free(p);
}

/* A fast version of the recovery study of docs/validation.md (40 trials
 * there): 8 seeded replicates at 128 Hz with 0.5 mmHg noise, fitted from
 * perturbed starts. The reference is the generating parameter set. */
static void test_recovery_study_recovers_u_c_within_5_percent(void **state) {
  (void)state;
  struct pf_params *p = pf_test_load_params(RECOVERY);
  struct pf_recover_opts o = {.trials = 8, .rate_hz = 128, .duration_s = 0.8,
                              .noise_mmhg = 0.5, .seed = 1, .perturb = 0.2};
  pf_fit_options_init(&o.fit);
  o.fit.profile_u_c = 0;
  struct pf_recover_result *r = malloc(sizeof *r);
  struct pf_error err;
  assert_int_equal(pf_recover_run(p, 0, &o, r, &err), PF_OK);
  assert_int_equal(r->ok, 8);
  int covered = 0, total = 0;
  for (int k = 0; k < r->n_param; k++) {
    if (strcmp(r->param[k].qname, "aorta.u_c") == 0) {
      assert_true(r->param[k].within5 >= 7);  /* >= 90% of 8, rounded down */
      assert_true(r->param[k].covered >= 7);
    }
    covered += r->param[k].covered;
    total += r->ok;
  }
  /* Coverage of the 95% CIs over all free parameters: nominal 95%, 88-100%
   * per parameter in the 40-trial study (docs/validation.md); 8 trials are
   * noisy (85% here), so the fast test asks for 80%. */
  assert_true(covered >= 0.80 * total);
  assert_true(r->rmse_mmhg_median > 0.4 && r->rmse_mmhg_median < 0.55);
  free(r);
  free(p);
}

int main(void) {
  gsl_set_error_handler_off();
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_noise_free_beat_is_recovered_exactly_from_the_truth),
      cmocka_unit_test(test_noisy_beat_gives_noise_level_rmse_and_a_ci_that_covers_u_c),
      cmocka_unit_test(test_same_seed_gives_identical_parameters),
      cmocka_unit_test(test_joint_fit_recovers_shared_solitary_pulse_and_both_u_c),
      cmocka_unit_test(test_flat_line_is_reported_failed_not_fitted),
      cmocka_unit_test(test_pulmonary_pressure_is_not_systemic),
      cmocka_unit_test(test_no_free_parameter_is_invalid_input),
      cmocka_unit_test(test_kappa_bounds_above_the_data_rate_are_refused),
      cmocka_unit_test(test_flat_direction_c_with_L_is_reported),
      cmocka_unit_test(test_fit_started_in_the_large_t_s_basin_finds_the_true_one),
      cmocka_unit_test(test_staged_three_term_fit_of_an_abp_beat_does_not_stall),
      cmocka_unit_test(test_tries_keep_the_best_of_the_seeded_fits),
      cmocka_unit_test(test_t_b_bounds_below_the_data_rate_are_refused),
      cmocka_unit_test(test_recovery_study_recovers_u_c_within_5_percent),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
