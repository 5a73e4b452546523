/* test_velocity.c: a measured flow-velocity channel fitted with the
 * pressure (fit_velocity.c, docs/fitting.md "A velocity channel"): the
 * rows against an independent evaluation with the forward model (its
 * <u> of Eq. 60, its P of Eq. 21) and the weights written out; u_c
 * recovered from a synthetic beat where pressure alone barely fixes it;
 * bad velocity data refused. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "helpers.h"
#include "base/util.h"
#include "fit/fit_problem.h"
#include "fit/fit_velocity.h"
#include "pulsefit/fit.h"
#include "pulsefit/model.h"
#include "pulsefit/recover.h"
#include "pulsefit/synth.h"

#define RECOVERY "fits/recovery-aorta.ini"

static struct pf_params *load(void) {
  struct pf_params *p = malloc(sizeof *p);
  struct pf_error err;
  assert_non_null(p);
  assert_int_equal(pf_params_read_file(RECOVERY, p, &err), PF_OK);
  return p;
}

/* A weak-flow variant of the recovery preset: peak flow ~0.4 m/s, so the
 * Bernoulli term is ~1 mmHg and pressure alone pins u_c poorly. */
static struct pf_params *weak_flow(void) {
  struct pf_params *p = load();
  p->term[0].p[PF_TERM_C].value *= 0.25;
  return p;
}

/* The forward model's <u> of site 0 of p at n times t (rate_hz from
 * t0_s), plus noise sd (seeded), into t and u. */
static void velocity_of(const struct pf_params *p, double rate_hz, double t0_s, size_t n,
                        double sd, unsigned long long seed, double *t, double *u) {
  struct pf_model m;
  struct pf_error err;
  assert_int_equal(pf_model_init(&m, p, 0, &err), PF_OK);
  for (size_t j = 0; j < n; j++) t[j] = t0_s + (double)j / rate_hz;
  struct pf_model_out o = {.u_m_s = u};
  assert_int_equal(pf_model_eval(&m, t, n, &o), PF_OK);
  struct pf_rng r;
  pf_rng_seed(&r, seed, PF_RNG_STREAM_SYNTH);
  for (size_t j = 0; j < n; j++) u[j] += sd * pf_rng_normal(&r);
}

static const struct pf_fit_param *param(const struct pf_fit_result *r, const char *q) {
  for (int i = 0; i < r->n_free; i++)
    if (strcmp(r->param[i].qname, q) == 0) return &r->param[i];
  fail_msg("no free parameter %s", q);
  return NULL;
}

/* The fit problem's rows at its start point against the forward model:
 * pressure rows P(Eq. 21) - data in mmHg, velocity rows
 * (sigma_P/sigma_u)(<u>(Eq. 60) - data), and the sum of squares against
 * sigma_P^2 [sum (r_P/sigma_P)^2 + sum (r_u/sigma_u)^2] written out. */
static void test_rows_match_the_forward_model_and_the_weighted_objective(void **state) {
  (void)state;
  struct pf_params *p = weak_flow(), *q = malloc(sizeof *q);
  struct pf_beat *b = NULL;
  struct pf_error err;
  assert_int_equal(pf_synth_beat(p, 0, 128, 0.8, 0.5, 3, &b, &err), PF_OK);
  enum { NV = 70 };
  double t[NV], u[NV]; /* 90 Hz, another grid than the pressure's */
  velocity_of(p, 90, 0.004, NV, 0.03, 5, t, u);
  struct pf_fit_velocity v = {NV, t, u};
  struct pf_fit_data d = {0, b, NULL, 1, &v};
  struct fit_problem *fp = calloc(1, sizeof *fp);
  assert_int_equal(pf_fp_init(fp, p, &d, 1, 3.14159265358979 * 128 / 8, &err), PF_OK);
  assert_int_equal(fp->n_rows, b->n + NV);
  const double sp = 0.7, su = 0.05;
  pf_fv_set_noise(fp, sp, su);
  double y[PF_FIT_MAX_FREE], *r = malloc(sizeof(double) * fp->n_rows);
  pf_fp_start_unit(fp, y);
  y[0] = 0.9 * y[0] + 0.05; /* off the start a little */
  assert_int_equal(pf_fp_residuals(fp, y, r), PF_OK);
  assert_int_equal(pf_fp_write_params(fp, q), PF_OK);
  /* Independent: the forward model at the mapped parameters. */
  struct pf_model m;
  assert_int_equal(pf_model_init(&m, q, 0, &err), PF_OK);
  double *P = malloc(sizeof(double) * b->n), U[NV];
  struct pf_model_out o = {.P_mmHg = P};
  assert_int_equal(pf_model_eval(&m, b->t_s, b->n, &o), PF_OK);
  struct pf_model_out ou = {.u_m_s = U};
  assert_int_equal(pf_model_eval(&m, t, NV, &ou), PF_OK);
  double chi2 = 0, ssr = 0, umax = 0;
  for (size_t j = 0; j < b->n; j++) {
    assert_near(r[j], P[j] - b->p_mmhg[j], 1e-6);
    chi2 += pow((P[j] - b->p_mmhg[j]) / sp, 2);
  }
  for (size_t j = 0; j < NV; j++) {
    umax = fmax(umax, fabs(U[j]));
    assert_near(r[b->n + j] / (sp / su), U[j] - u[j], 1e-8);
    chi2 += pow((U[j] - u[j]) / su, 2);
  }
  assert_true(umax > 0.2); /* the flow is there, not a trivial zero */
  for (size_t j = 0; j < fp->n_rows; j++) ssr += r[j] * r[j];
  assert_close(ssr, sp * sp * chi2, 1e-7);
  free(P);
  free(r);
  pf_fp_free(fp);
  free(fp);
  free(q);
  free(p);
  pf_beat_free(b);
}

/* Pressure alone against pressure + velocity on the weak-flow beat,
 * both fitted from the truth: with velocity u_c is within 3% and its
 * standard error below 5% and several times smaller (measured: 1.995 +-
 * 1.239 from pressure, 1.480 +- 0.063 with velocity; truth 1.5). */
static void test_velocity_channel_pins_u_c(void **state) {
  (void)state;
  struct pf_params *p = weak_flow();
  struct pf_beat *b = NULL;
  struct pf_error err;
  assert_int_equal(pf_synth_beat(p, 0, 128, 0.8, 0.5, 11, &b, &err), PF_OK);
  enum { NV = 102 };
  double t[NV], u[NV];
  velocity_of(p, 128, 0, NV, 0.03, 13, t, u);
  struct pf_fit_velocity v = {NV, t, u};
  struct pf_fit_options o;
  pf_fit_options_init(&o);
  o.n_starts = 1;
  o.staged = 0;
  o.profile_u_c = PF_FIT_PROFILE_OFF;
  o.confirm_runs = 0;
  struct pf_fit_result *rp = pf_fit_result_alloc(), *rv = pf_fit_result_alloc();
  struct pf_fit_data dp = {0, b, NULL, 0, NULL}, dv = {0, b, NULL, 1, &v};
  assert_int_equal(pf_fit_run(p, &dp, 1, &o, rp, &err), PF_OK);
  assert_int_equal(pf_fit_run(p, &dv, 1, &o, rv, &err), PF_OK);
  double truth = p->site[0].p[PF_SITE_U_C].value;
  const struct pf_fit_param *up = param(rp, "aorta.u_c"), *uv = param(rv, "aorta.u_c");
  print_message("u_c truth %.4f: pressure %.4f +- %.4f, with velocity %.4f +- %.4f; "
                "velocity RMSE %.4f m/s\n", truth, up->value, up->stderr_, uv->value,
                uv->stderr_, rv->site[0].velocity_rmse_m_s);
  assert_true(fabs(uv->value - truth) <= 0.03 * truth);
  assert_true(uv->stderr_ < 0.3 * up->stderr_);
  assert_true(uv->stderr_ < 0.05 * truth);
  /* The velocity residuals are at the noise level: RMSE ~ 0.03 m/s. */
  assert_int_equal(rv->site[0].n_velocity, 1);
  assert_int_equal(rv->site[0].velocity_n, NV);
  assert_true(rv->site[0].velocity_rmse_m_s > 0.02 && rv->site[0].velocity_rmse_m_s < 0.04);
  assert_true(isnan(rp->site[0].velocity_rmse_m_s));
  pf_fit_result_free(rp);
  pf_fit_result_free(rv);
  pf_beat_free(b);
  free(p);
}

static void test_bad_velocity_data_is_refused(void **state) {
  (void)state;
  struct pf_params *p = load();
  struct pf_beat *b = NULL;
  struct pf_error err;
  assert_int_equal(pf_synth_beat(p, 0, 128, 0.8, 0.5, 1, &b, &err), PF_OK);
  double t[8] = {0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7}, u[8] = {0, 0.5, 0.8, 0.6, 0.3, 0.1, 0, 0};
  struct pf_fit_options o;
  pf_fit_options_init(&o);
  o.n_starts = 1;
  o.profile_u_c = PF_FIT_PROFILE_OFF;
  struct pf_fit_result *r = pf_fit_result_alloc();
  struct pf_fit_velocity v = {8, t, u};
  struct pf_fit_data d = {0, b, NULL, 1, &v};
  t[3] = 0.2; /* not increasing */
  assert_int_equal(pf_fit_run(p, &d, 1, &o, r, &err), PF_ERR_INVALID);
  assert_non_null(strstr(err.msg, "increasing"));
  t[3] = 0.3;
  u[2] = NAN;
  assert_int_equal(pf_fit_run(p, &d, 1, &o, r, &err), PF_ERR_INVALID);
  u[2] = 0.8;
  v.n = 3;
  assert_int_equal(pf_fit_run(p, &d, 1, &o, r, &err), PF_ERR_INVALID);
  assert_non_null(strstr(err.msg, "at least 4"));
  v.n = 8;
  o.velocity_noise_m_s = 0;
  assert_int_equal(pf_fit_run(p, &d, 1, &o, r, &err), PF_ERR_INVALID);
  assert_non_null(strstr(err.msg, "noise"));
  o.velocity_noise_m_s = 0.03;
  d.n_velocity = PF_FIT_MAX_VELOCITY + 1;
  assert_int_equal(pf_fit_run(p, &d, 1, &o, r, &err), PF_ERR_INVALID);
  pf_fit_result_free(r);
  pf_beat_free(b);
  free(p);
}

/* The benchmark's velocity channel (recover --random N --velocity-noise):
 * fitted at the noise level, and the case's sums of squares count it. */
static void test_random_case_with_a_velocity_channel(void **state) {
  (void)state;
  struct pf_recover_random_opts o;
  pf_recover_random_opts_init(&o);
  assert_true(o.velocity_noise_m_s == 0);
  o.velocity_noise_m_s = 0.03;
  o.fit.profile_u_c = PF_FIT_PROFILE_OFF;
  o.fit.confirm_runs = 0;
  struct pf_recover_case *c = malloc(sizeof *c);
  struct pf_error err;
  assert_int_equal(pf_recover_random_case(&o, 0, c, &err), PF_OK);
  assert_int_equal(c->site[0].n_velocity, 1);
  assert_true(c->site[0].velocity_n >= 80);
  assert_true(c->site[0].velocity_rmse_m_s > 0.015 && c->site[0].velocity_rmse_m_s < 0.045);
  /* ssr_truth = pressure noise + (0.5/0.03)^2 velocity noise: about
   * n (0.25 + 0.25) mmHg^2, twice the pressure's alone. */
  double n = (double)c->site[0].n;
  assert_true(c->ssr_truth > 0.35 * n && c->ssr_truth < 0.65 * n);
  free(c);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_rows_match_the_forward_model_and_the_weighted_objective),
      cmocka_unit_test(test_velocity_channel_pins_u_c),
      cmocka_unit_test(test_bad_velocity_data_is_refused),
      cmocka_unit_test(test_random_case_with_a_velocity_channel),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
