/* test_profile.c: u_c's global profile likelihood and its verdict
 * (profile_global.c, docs/fitting.md): the verdict rules, a beat whose u_c
 * the pressure pins, one whose flow is too small to show u_c, and the
 * curve's own consistency with the threshold (GSL's F quantile as the
 * independent reference). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <gsl/gsl_cdf.h>

#include "helpers.h"
#include "fit/profile_global.h"
#include "pulsefit/fit.h"
#include "pulsefit/synth.h"

#define RECOVERY "fits/recovery-aorta.ini"


static const struct pf_fit_param *param(const struct pf_fit_result *r, const char *q) {
  for (int i = 0; i < r->n_free; i++)
    if (strcmp(r->param[i].qname, q) == 0) return &r->param[i];
  fail_msg("no free parameter %s", q);
  return NULL;
}

/* Fits a synthetic beat of p (noise sd, seed) with the profile mode. */
static struct pf_fit_result *fit_synth(const struct pf_params *p, double noise, unsigned seed,
                                       int mode) {
  struct pf_beat *b = NULL;
  struct pf_error err;
  assert_int_equal(pf_synth_beat(p, 0, 128, 0.8, noise, seed, &b, &err), PF_OK);
  struct pf_fit_options o;
  pf_fit_options_init(&o);
  o.profile_u_c = mode;
  struct pf_fit_result *r = pf_fit_result_alloc();
  struct pf_fit_data d = {0, b, NULL, 0, NULL};
  assert_int_equal(pf_fit_run(p, &d, 1, &o, r, &err), PF_OK);
  pf_beat_free(b);
  return r;
}

/* The curve agrees with the set: the threshold is SSR_min (1 + F/dof),
 * every point below it lies in the set, every point above it outside,
 * and the set's ends lie between a point inside and one outside. */
static void check_curve(const struct pf_fit_result *r) {
  const struct pf_fit_site *s = &r->site[0];
  assert_true(s->u_c_n_profile >= 17 && s->u_c_n_profile <= PF_FIT_PROFILE_MAX);
  double mn = INFINITY;
  for (int i = 0; i < s->u_c_n_profile; i++) {
    mn = fmin(mn, s->u_c_profile_ssr[i]);
    if (i > 0) assert_true(s->u_c_profile_u[i] > s->u_c_profile_u[i - 1]);
  }
  assert_close(s->u_c_profile_ssr_min, mn, 1e-12 * mn);
  double F = gsl_cdf_fdist_Pinv(0.95, 1, r->dof);
  assert_close(s->u_c_profile_threshold, mn * (1 + F / r->dof), 1e-9 * mn);
  for (int i = 0; i < s->u_c_n_profile; i++) {
    double u = s->u_c_profile_u[i];
    int in_set = 0;
    for (int k = 0; k < s->u_c_n_sets; k++)
      in_set |= s->u_c_set[k][0] <= u && u <= s->u_c_set[k][1];
    assert_int_equal(in_set, s->u_c_profile_ssr[i] <= s->u_c_profile_threshold);
  }
  for (int k = 0; k < s->u_c_n_sets; k++) {
    assert_true(s->u_c_set[k][0] <= s->u_c_set[k][1]);
    if (k > 0) assert_true(s->u_c_set[k][0] > s->u_c_set[k - 1][1]);
  }
  assert_true(s->u_c_profile_lo == s->u_c_set[0][0]);
  assert_true(s->u_c_profile_hi == s->u_c_set[s->u_c_n_sets - 1][1]);
}

static void test_verdict_rules(void **state) {
  (void)state;
  const double one[1][2] = {{0.9, 1.3}}, wide[1][2] = {{0.5, 1.6}}, two[2][2] = {{0.2, 0.4}, {2, 3}};
  assert_int_equal(pf_pg_verdict(one, 1, 1.1, 0, 0), PF_UC_IDENTIFIED);   /* width 36% */
  assert_int_equal(pf_pg_verdict(wide, 1, 1.1, 0, 0), PF_UC_UNIDENTIFIED); /* width 100% */
  assert_int_equal(pf_pg_verdict(one, 1, 1.1, 1, 0), PF_UC_BOUNDED_ABOVE);
  assert_int_equal(pf_pg_verdict(one, 1, 1.1, 0, 1), PF_UC_BOUNDED_BELOW);
  assert_int_equal(pf_pg_verdict(one, 1, 1.1, 1, 1), PF_UC_UNIDENTIFIED);
  assert_int_equal(pf_pg_verdict(two, 2, 0.3, 0, 0), PF_UC_MULTIMODAL);
  assert_int_equal(pf_pg_verdict(one, 0, 1.1, 0, 0), PF_UC_NOT_ASSESSED);
  assert_string_equal(pf_uc_ident_name(PF_UC_BOUNDED_BELOW), "bounded_below");
  assert_string_equal(pf_uc_ident_name(PF_UC_IDENTIFIED), "identified");
}

/* A 1.5 m/s u_c with a visible flow pulse (the recovery preset): the
 * global profile finds one interval around the truth. */
static void test_global_profile_identifies_a_pinned_u_c(void **state) {
  (void)state;
  struct pf_params *p = pf_test_load_params(RECOVERY);
  struct pf_fit_result *r = fit_synth(p, 0.5, 7, PF_FIT_PROFILE_GLOBAL);
  assert_int_equal(r->status, PF_FIT_OK);
  const struct pf_fit_site *s = &r->site[0];
  assert_int_equal(s->u_c_profile_mode, PF_FIT_PROFILE_GLOBAL);
  assert_int_equal(s->u_c_ident, PF_UC_IDENTIFIED);
  assert_int_equal(s->u_c_n_sets, 1);
  assert_true(s->u_c_set[0][0] < 1.5 && 1.5 < s->u_c_set[0][1]);
  double u = param(r, "aorta.u_c")->value;
  assert_true(s->u_c_set[0][0] < u && u < s->u_c_set[0][1]);
  check_curve(r);
  /* The cost bound of docs/fitting.md: at most 25 fits' evaluations. */
  assert_true(s->u_c_profile_evals <= 25 * (r->evaluations - s->u_c_profile_evals));
  pf_fit_result_free(r);
  free(p);
}

/* A flow pulse of a few cm/s: P_c = rho u_c u and the Bernoulli term are
 * below the noise, so no value of u_c can be told apart. */
static void test_global_profile_does_not_identify_a_hidden_u_c(void **state) {
  (void)state;
  struct pf_params *p = pf_test_load_params(RECOVERY);
  pf_params_find(p, "F.c", NULL)->value = 0.002;
  struct pf_fit_result *r = fit_synth(p, 0.5, 3, PF_FIT_PROFILE_GLOBAL);
  assert_int_equal(r->status, PF_FIT_OK);
  const struct pf_fit_site *s = &r->site[0];
  assert_true(s->u_c_ident != PF_UC_IDENTIFIED && s->u_c_ident != PF_UC_NOT_ASSESSED);
  assert_true(s->u_c_set_touches_lo || s->u_c_set_touches_hi || s->u_c_n_sets > 1);
  check_curve(r);
  pf_fit_result_free(r);
  free(p);
}

/* --profile local keeps one interval around the estimate; off gives none. */
static void test_local_and_off_modes(void **state) {
  (void)state;
  struct pf_params *p = pf_test_load_params(RECOVERY);
  struct pf_fit_result *r = fit_synth(p, 0.5, 7, PF_FIT_PROFILE_LOCAL);
  const struct pf_fit_site *s = &r->site[0];
  assert_int_equal(s->u_c_profile_mode, PF_FIT_PROFILE_LOCAL);
  assert_int_equal(s->u_c_n_sets, 1);
  assert_int_equal(s->u_c_n_profile, 0);
  double u = param(r, "aorta.u_c")->value;
  assert_true(s->u_c_set[0][0] < u && u < s->u_c_set[0][1]);
  pf_fit_result_free(r);
  r = fit_synth(p, 0.5, 7, PF_FIT_PROFILE_OFF);
  assert_int_equal(r->site[0].u_c_n_sets, 0);
  assert_int_equal(r->site[0].u_c_ident, PF_UC_NOT_ASSESSED);
  assert_true(isnan(r->site[0].u_c_profile_lo));
  pf_fit_result_free(r);
  free(p);
}

/* The set rebuilt from a curve given by hand (what the whole-fit check
 * does after lowering points): the threshold from the lowest point and
 * GSL's F quantile, the pieces where the curve is below it, ends linear in
 * the sum of squares, a piece that reaches a bound touching it. */
static void test_set_rebuilt_from_a_curve(void **state) {
  (void)state;
  struct pf_fit_site *s = calloc(1, sizeof *s);
  assert_non_null(s);
  const double u[] = {0, 1, 2, 3, 4, 5, 6, 7}, f[] = {30, 10.8, 10, 30, 11, 10.9, 30, INFINITY};
  s->u_c_n_profile = 8;
  for (int i = 0; i < 8; i++) {
    s->u_c_profile_u[i] = u[i];
    s->u_c_profile_ssr[i] = f[i];
  }
  int dof = 40;
  pf_pg_rebuild_set(s, 2.0, dof);
  double thr = 10 * (1 + gsl_cdf_fdist_Pinv(0.95, 1, dof) / dof);
  assert_close(s->u_c_profile_ssr_min, 10, 1e-12);
  assert_close(s->u_c_profile_threshold, thr, 1e-9);
  assert_int_equal(s->u_c_n_sets, 2); /* 30 is far above the threshold (about 11.02) */
  assert_true(thr < 11.5 && thr > 11);
  assert_close(s->u_c_set[0][0], 1 - (thr - 10.8) / (30 - 10.8), 1e-9);
  assert_close(s->u_c_set[0][1], 2 + (thr - 10) / (30 - 10), 1e-9);
  assert_close(s->u_c_set[1][0], 3 + (30 - thr) / (30 - 11), 1e-9);
  assert_int_equal(s->u_c_ident, PF_UC_MULTIMODAL);
  /* Lowered at 3: one piece. */
  s->u_c_profile_ssr[1] = 10.5;
  s->u_c_profile_ssr[3] = 10.8;
  pf_pg_rebuild_set(s, 2.0, dof);
  assert_int_equal(s->u_c_n_sets, 1);
  assert_true(s->u_c_set[0][0] < 1 && s->u_c_set[0][1] > 4);
  assert_int_equal(s->u_c_set_touches_lo, 0);
  assert_int_equal(s->u_c_ident, PF_UC_UNIDENTIFIED); /* wider than half of 2 */
  free(s);
}

/* The gap rule (docs/fitting.md, "Gaps of one point"): one point above
 * the threshold between two inside, by less than the threshold's rise,
 * is bridged; by more, or two points, it splits the set. */
static void test_gap_of_one_point_is_bridged(void **state) {
  (void)state;
  const double u[] = {0, 1, 2, 3, 4, 5, 6};
  double f[] = {30, 10.5, 10, 11.5, 10.2, 10.6, 30};
  double thr = 11.0; /* rise 1.0 above the minimum 10 */
  struct pg_set g;
  pf_pg_set_from_curve(u, f, 7, thr, &g);
  assert_int_equal(g.n, 1); /* 11.5 is 0.5 above: bridged */
  assert_close(g.set[0][0], 0 + (30 - thr) / (30 - 10.5), 1e-12);
  assert_close(g.set[0][1], 5 + (thr - 10.6) / (30 - 10.6), 1e-12);
  f[3] = 12.5; /* 1.5 above: a barrier */
  pf_pg_set_from_curve(u, f, 7, thr, &g);
  assert_int_equal(g.n, 2);
  assert_close(g.set[0][1], 2 + (thr - 10) / (12.5 - 10), 1e-12);
  f[3] = 11.5;
  f[4] = 11.5; /* two points above: not one re-fit, split */
  pf_pg_set_from_curve(u, f, 7, thr, &g);
  assert_int_equal(g.n, 2);
  f[4] = 10.2;
  f[3] = INFINITY; /* no model there: never bridged */
  pf_pg_set_from_curve(u, f, 7, thr, &g);
  assert_int_equal(g.n, 2);
  assert_int_equal(g.touch_lo + g.touch_hi, 0);
  /* An island (one point inside, both neighbours outside) beside a gap of
   * one point: bridged whatever the gap's height; islands apart by two
   * points stay apart. */
  const double u2[] = {0, 1, 2, 3, 4, 5, 6, 7, 8};
  double f2[] = {30, 10.5, 10, 20, 10.4, 20, 30, 10.8, 30};
  pf_pg_set_from_curve(u2, f2, 9, thr, &g);
  assert_int_equal(g.n, 2); /* [~0.97, ~4.03] and the island at 7 */
  assert_true(g.set[0][0] < 1 && g.set[0][1] > 4 && g.set[0][1] < 5);
  assert_true(g.set[1][0] > 6 && g.set[1][1] < 8);
  f2[3] = 10.9; /* no island at 4 any more, the gap at 5 (20) then splits: */
  f2[5] = 20;
  f2[6] = 10.9; /* ... unless 6 is inside, making 4 and 6 ... */
  pf_pg_set_from_curve(u2, f2, 9, thr, &g);
  assert_int_equal(g.n, 2); /* 4 and 6 are no islands (3 and 7 inside): 5 splits */
}

/* The estimate is a point of its own profile: a curve that misses it
 * (a fit moved after its profile) is lowered there, so an estimate
 * about as good as the curve's minimum lies in its set; one far worse
 * stays outside and is reported (pf_pg_include_estimate returns 0). */
static void test_estimate_joins_its_set(void **state) {
  (void)state;
  struct pf_fit_site *s = calloc(1, sizeof *s);
  assert_non_null(s);
  const double u[] = {0.5, 1, 1.5, 2, 3}, f[] = {30, 10, 30, 30, 30};
  s->u_c_n_profile = 5;
  for (int i = 0; i < 5; i++) {
    s->u_c_profile_u[i] = u[i];
    s->u_c_profile_ssr[i] = f[i];
  }
  assert_int_equal(pf_pg_include_estimate(s, 2.5, 10.2, 40), 1);
  assert_int_equal(s->u_c_n_profile, 6);
  assert_close(s->u_c_profile_u[4], 2.5, 1e-15);
  assert_int_equal(s->u_c_n_sets, 2);
  assert_true(s->u_c_set[1][0] < 2.5 && 2.5 < s->u_c_set[1][1]);
  assert_int_equal(s->u_c_ident, PF_UC_MULTIMODAL);
  /* at a point of the curve: lowered, not inserted */
  assert_int_equal(pf_pg_include_estimate(s, 3, 10.1, 40), 1);
  assert_int_equal(s->u_c_n_profile, 6);
  assert_close(s->u_c_profile_ssr[5], 10.1, 1e-15);
  /* far worse than the curve's minimum: outside, the curve kept */
  assert_int_equal(pf_pg_include_estimate(s, 0.5, 40, 40), 0);
  assert_close(s->u_c_profile_ssr[0], 30, 1e-15);
  free(s);
}

/* --profile NAME on a well-determined parameter of a synthetic beat: its
 * set is one interval around the estimate that agrees with the Wald
 * interval (quadratic there), the curve is consistent with its
 * threshold (GSL's F quantile), and the cost stays in its budget. Small
 * searches (2 starts a fit) keep it short under valgrind. */
static void test_named_profile_agrees_with_wald(void **state) {
  (void)state;
  struct pf_params *p = pf_test_load_params(RECOVERY);
  struct pf_beat *b = NULL;
  struct pf_error err;
  assert_int_equal(pf_synth_beat(p, 0, 128, 0.8, 0.5, 7, &b, &err), PF_OK);
  struct pf_fit_options o;
  pf_fit_options_init(&o);
  o.profile_u_c = PF_FIT_PROFILE_OFF;
  o.n_starts = 2;
  o.confirm_runs = 0;
  assert_int_equal(pf_fit_add_profile_param(&o, "aorta.P_ref"), 0);
  struct pf_fit_result *r = pf_fit_result_alloc();
  struct pf_fit_data d = {0, b, NULL, 0, NULL};
  assert_int_equal(pf_fit_run(p, &d, 1, &o, r, &err), PF_OK);
  assert_int_equal(r->status, PF_FIT_OK);
  assert_int_equal(r->n_profiled, 1);
  const struct pf_fit_param_profile *g = &r->profiled[0];
  const struct pf_fit_param *e = param(r, "aorta.P_ref");
  assert_string_equal(g->qname, "aorta.P_ref");
  assert_true(g->fits >= 16 && g->fits <= PF_FIT_NAMED_PROFILE_FITS);
  assert_int_equal(g->n_sets, 1);
  assert_int_equal(g->ident, PF_UC_IDENTIFIED);
  assert_true(g->set[0][0] < e->value && e->value < g->set[0][1]);
  double half = 0.5 * (e->ci95_hi - e->ci95_lo);
  fprintf(stderr, "P_ref %.6g wald [%.6g, %.6g] profile [%.6g, %.6g]\n", e->value, e->ci95_lo,
          e->ci95_hi, g->set[0][0], g->set[0][1]);
  assert_close(g->set[0][0], e->ci95_lo, 0.25 * half);
  assert_close(g->set[0][1], e->ci95_hi, 0.25 * half);
  double mn = INFINITY;
  for (int i = 0; i < g->n; i++) {
    mn = fmin(mn, g->ssr[i]);
    if (i > 0) assert_true(g->v[i] > g->v[i - 1]);
  }
  assert_close(g->ssr_min, mn, 1e-12 * mn);
  assert_close(g->threshold, mn * (1 + gsl_cdf_fdist_Pinv(0.95, 1, r->dof) / r->dof), 1e-9 * mn);
  assert_close(g->v[0], e->lo, 1e-12 * fabs(e->lo));
  assert_close(g->v[g->n - 1], e->hi, 1e-12 * fabs(e->hi));
  /* an unknown name is refused before any fit */
  struct pf_fit_result *r2 = pf_fit_result_alloc();
  pf_fit_add_profile_param(&o, "F.nosuch");
  assert_int_equal(pf_fit_run(p, &d, 1, &o, r2, &err), PF_ERR_INVALID);
  assert_non_null(strstr(err.msg, "F.nosuch: no such parameter"));
  assert_int_equal(pf_fit_add_profile_param(&o, "a,b"), -1);
  pf_fit_result_free(r2);
  pf_fit_result_free(r);
  pf_beat_free(b);
  free(p);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_verdict_rules),
      cmocka_unit_test(test_set_rebuilt_from_a_curve),
      cmocka_unit_test(test_gap_of_one_point_is_bridged),
      cmocka_unit_test(test_estimate_joins_its_set),
      cmocka_unit_test(test_named_profile_agrees_with_wald),
      cmocka_unit_test(test_global_profile_identifies_a_pinned_u_c),
      cmocka_unit_test(test_global_profile_does_not_identify_a_hidden_u_c),
      cmocka_unit_test(test_local_and_off_modes),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
