/* test_fit_defects.c: the defects of issue 12 §7, each shown by a check
 * that failed before its fix:
 * - a fixed or narrowly bounded u_c made fits end "no feasible point":
 *   the fit problem accepted points where that u_c is above the
 *   kappa-reality cap (Eq. 24), which no paper parameter set represents;
 * - --tries kept a not-converged try over converged ones;
 * - --maxeval was not a cap;
 * - a joint fit of beats whose periods differ by more than 10% passed;
 * - the u_c profile ran inside every confirmation run and its evaluations
 *   counted in the budget the runs share, so a first run's profile could
 *   starve the runs meant to rescue it. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "helpers.h"
#include "fit/fit_problem.h"
#include "pulsefit/fit.h"
#include "pulsefit/synth.h"

#define RECOVERY "fits/recovery-aorta.ini"


/* Every point the fit problem accepts maps to paper parameters, with u_c
 * fixed high (10 m/s) or bounded to a narrow range near it: before the fix
 * pf_fp_residuals accepted points whose cap lay below u_c, and
 * pf_fp_write_params then failed ("no feasible point was found"). */
static void check_accepted_points_map(struct pf_params *p) {
  struct pf_beat *b = NULL;
  struct pf_error err;
  struct pf_params q = *p;
  q.site[0].p[PF_SITE_U_C].is_free = 1; /* synthesise at a feasible u_c */
  q.site[0].p[PF_SITE_U_C].value = 1.5;
  assert_int_equal(pf_synth_beat(&q, 0, 128, 0.8, 0.5, 3, &b, &err), PF_OK);
  struct fit_problem *fp = calloc(1, sizeof *fp);
  struct pf_params *out = malloc(sizeof *out);
  assert_non_null(fp);
  assert_non_null(out);
  struct pf_fit_data d = {0, b, NULL, 0, NULL};
  assert_int_equal(pf_fp_init(fp, p, &d, 1, 3.14159265358979 * 128 / 8, &err), PF_OK);
  double *r = malloc(sizeof(double) * fp->n_rows), y[PF_FIT_MAX_FREE];
  assert_non_null(r);
  unsigned long long s = 99;
  int accepted = 0, mapped = 0;
  for (int k = 0; k < 400; k++) {
    for (int i = 0; i < fp->n_coord; i++) {
      s = s * 6364136223846793005ULL + 1442695040888963407ULL;
      y[i] = (double)(s >> 11) / 9007199254740992.0;
    }
    if (pf_fp_residuals(fp, y, r) != PF_OK) continue;
    accepted++;
    mapped += pf_fp_write_params(fp, out) == PF_OK;
  }
  assert_true(accepted > 20); /* the test sees feasible points at all */
  assert_int_equal(mapped, accepted);
  free(r);
  free(out);
  pf_fp_free(fp);
  free(fp);
  pf_beat_free(b);
}

static void test_fixed_u_c_points_map_to_parameters(void **state) {
  (void)state;
  struct pf_params *p = pf_test_load_params(RECOVERY);
  p->site[0].p[PF_SITE_U_C].is_free = 0;
  p->site[0].p[PF_SITE_U_C].value = 10.0;
  check_accepted_points_map(p);
  free(p);
}

static void test_narrow_u_c_points_map_to_parameters(void **state) {
  (void)state;
  struct pf_params *p = pf_test_load_params(RECOVERY);
  p->site[0].p[PF_SITE_U_C].value = 9.9;
  p->site[0].p[PF_SITE_U_C].lo = 9.8;
  p->site[0].p[PF_SITE_U_C].hi = 10.0;
  check_accepted_points_map(p);
  free(p);
}

/* A synthetic beat of site 0 of p at 128 Hz (seed 7, 0.5 mmHg). */
static struct pf_beat *synth(const struct pf_params *p, int site, double duration) {
  struct pf_beat *b = NULL;
  struct pf_error err;
  assert_int_equal(pf_synth_beat(p, site, 128, duration, 0.5, 7, &b, &err), PF_OK);
  return b;
}

/* With a polish of 1 iteration, seeds 1-8 of this beat end some converged
 * and some not, at about equal sums of squares: --tries 8 kept a
 * not-converged one and reported not_converged. (Since the analytic LM
 * Jacobian the beat of synth() converges with every seed; this one, noise
 * seed 1, ends converged with 2 of the 8 and not with 6 since the seeds
 * give unrelated starts (util.c; it was noise seed 19 before). The first
 * assertion checks that the case still is a mix.) */
static void test_tries_prefers_a_converged_try(void **state) {
  (void)state;
  struct pf_params *p = pf_test_load_params(RECOVERY);
  struct pf_beat *b = NULL;
  struct pf_error serr;
  assert_int_equal(pf_synth_beat(p, 0, 128, 0.8, 0.5, 1, &b, &serr), PF_OK);
  struct pf_fit_data d = {0, b, NULL, 0, NULL};
  struct pf_fit_result *r = pf_fit_result_alloc();
  struct pf_error err;
  struct pf_fit_options o;
  pf_fit_options_init(&o);
  o.profile_u_c = PF_FIT_PROFILE_OFF;
  o.polish_maxiter = 1;
  int converged = 0, not_converged = 0;
  for (unsigned long seed = 1; seed <= 8; seed++) { /* each try alone */
    o.seed = seed;
    assert_int_equal(pf_fit_run(p, &d, 1, &o, r, &err), PF_OK);
    converged += r->status == PF_FIT_OK;
    not_converged += r->status == PF_FIT_NOT_CONVERGED;
  }
  assert_true(converged > 0 && not_converged > 0); /* the case is a mix */
  o.seed = 1;
  o.tries = 8;
  assert_int_equal(pf_fit_run(p, &d, 1, &o, r, &err), PF_OK);
  assert_int_equal(r->tries, 8);
  assert_int_equal(r->status, PF_FIT_OK);
  pf_fit_result_free(r);
  pf_beat_free(b);
  free(p);
}

/* --maxeval caps the search and the polish: --maxeval 50 ran 2,363
 * evaluations and reported ok. */
static void test_maxeval_is_a_cap(void **state) {
  (void)state;
  struct pf_params *p = pf_test_load_params(RECOVERY);
  struct pf_beat *b = synth(p, 0, 0.8);
  struct pf_fit_data d = {0, b, NULL, 0, NULL};
  struct pf_fit_result *r = pf_fit_result_alloc();
  struct pf_error err;
  struct pf_fit_options o;
  pf_fit_options_init(&o);
  o.maxeval = 50;
  assert_int_equal(pf_fit_run(p, &d, 1, &o, r, &err), PF_OK);
  assert_true(r->evaluations <= 50 + 1); /* + the final state's evaluation */
  assert_int_equal(r->status, PF_FIT_NOT_CONVERGED);
  assert_non_null(strstr(r->message, "--maxeval"));
  for (int k = 0; k < r->n_free; k++) assert_true(isfinite(r->param[k].value));
  o.maxeval = 200000; /* the default is no cap on a normal fit */
  assert_int_equal(pf_fit_run(p, &d, 1, &o, r, &err), PF_OK);
  assert_int_equal(r->status, PF_FIT_OK);
  pf_fit_result_free(r);
  pf_beat_free(b);
  free(p);
}

/* Joint beats of different lengths: > 50% refused, > 10% flagged (a
 * 0.39 s radial beat and a 1.0 s aortic one were fitted and reported ok). */
static void test_joint_beats_of_different_lengths(void **state) {
  (void)state;
  struct pf_params *p = pf_test_load_params("fits/pair.ini");
  struct pf_beat *a = synth(p, 0, 1.0), *r1 = synth(p, 1, 0.39), *r2 = synth(p, 1, 0.8),
                 *r3 = synth(p, 1, 0.95);
  struct pf_fit_result *r = pf_fit_result_alloc();
  struct pf_error err = {0};
  struct pf_fit_options o;
  pf_fit_options_init(&o);
  o.profile_u_c = PF_FIT_PROFILE_OFF;
  o.n_starts = 2;
  o.staged = 0;
  struct pf_fit_data d[2] = {{0, a, NULL, 0, NULL}, {1, r1, NULL, 0, NULL}};
  assert_int_equal(pf_fit_run(p, d, 2, &o, r, &err), PF_ERR_INVALID);
  assert_non_null(strstr(err.msg, "one heartbeat"));
  d[1].beat = r2; /* 25% longer: fitted, flagged */
  assert_int_equal(pf_fit_run(p, d, 2, &o, r, &err), PF_OK);
  assert_true(r->flags & PF_FIT_FLAG_PERIODS);
  assert_non_null(strstr(r->flag_detail, "25%"));
  d[1].beat = r3; /* 5%: not flagged for it */
  assert_int_equal(pf_fit_run(p, d, 2, &o, r, &err), PF_OK);
  assert_false(r->flags & PF_FIT_FLAG_PERIODS);
  pf_fit_result_free(r);
  pf_beat_free(a);
  pf_beat_free(r1);
  pf_beat_free(r2);
  pf_beat_free(r3);
  free(p);
}

/* The u_c profile is the kept run's report and does not change the search:
 * the confirmation runs, their number and their sums of squares are the
 * same with the global profile as without it. Before, the first run's
 * profile evaluations (tens of thousands) counted in the --maxeval the
 * runs share, and with a budget that the search alone keeps to, the
 * profiled fit stopped after its first, unconfirmed run. */
static void test_profile_does_not_starve_confirmation_runs(void **state) {
  (void)state;
  struct pf_params *p = pf_test_load_params(RECOVERY);
  struct pf_beat *b = synth(p, 0, 0.8);
  struct pf_fit_data d = {0, b, NULL, 0, NULL};
  struct pf_fit_result *a = pf_fit_result_alloc(), *g = pf_fit_result_alloc();
  struct pf_error err;
  struct pf_fit_options o;
  pf_fit_options_init(&o);
  o.n_starts = 1; /* one start: the first run is unconfirmed */
  o.profile_check = 0;
  o.profile_u_c = PF_FIT_PROFILE_OFF;
  assert_int_equal(pf_fit_run(p, &d, 1, &o, a, &err), PF_OK);
  assert_true(a->tries >= 2); /* the case runs confirmation runs */
  o.maxeval = a->evaluations + 200; /* enough for the search alone */
  assert_int_equal(pf_fit_run(p, &d, 1, &o, a, &err), PF_OK);
  o.profile_u_c = PF_FIT_PROFILE_GLOBAL;
  assert_int_equal(pf_fit_run(p, &d, 1, &o, g, &err), PF_OK);
  assert_true(g->site[0].u_c_n_profile > 0);            /* profiled */
  assert_true(g->evaluations > a->evaluations + 1000);  /* and its cost is counted */
  assert_int_equal(g->tries, a->tries);
  for (int k = 0; k < a->tries; k++)
    assert_true(fabs(g->try_rmse_mmhg[k] - a->try_rmse_mmhg[k]) <= 1e-9 * a->try_rmse_mmhg[k]);
  assert_true(g->ssr_mmhg2 <= a->ssr_mmhg2 * (1 + 1e-9)); /* the kept run, or a lower point the profile found */
  pf_fit_result_free(a);
  pf_fit_result_free(g);
  pf_beat_free(b);
  free(p);
}

/* The same for the retries of a stalled final stage (fit.c,
 * run_stage_retrying): a beat of one term fitted with two, so that the
 * second stage cannot halve the sum of squares and is retried. With the
 * global profile the fit ends where the search without it ends. (This
 * beat's retries do not win, and the test passes on the code before the
 * fix too; the defect was seen on recover --random 18 --terms 2 --seed 1,
 * case 17: 1.64x the reference, now 0.997x. It guards the property.) */
static void test_profile_does_not_starve_stage_retries(void **state) {
  (void)state;
  struct pf_params *p = pf_test_load_params(RECOVERY);
  struct pf_beat *b = synth(p, 0, 0.8);
  p->term[1] = p->term[0];
  strcpy(p->term[1].name, "R1");
  p->n_terms = 2;
  struct pf_fit_data d = {0, b, NULL, 0, NULL};
  struct pf_fit_result *a = pf_fit_result_alloc(), *g = pf_fit_result_alloc();
  struct pf_error err;
  struct pf_fit_options o;
  pf_fit_options_init(&o);
  o.confirm_runs = 0;
  o.profile_check = 0;
  o.profile_u_c = PF_FIT_PROFILE_OFF;
  assert_int_equal(pf_fit_run(p, &d, 1, &o, a, &err), PF_OK);
  o.maxeval = a->evaluations + 200; /* enough for the search alone */
  assert_int_equal(pf_fit_run(p, &d, 1, &o, a, &err), PF_OK);
  o.profile_u_c = PF_FIT_PROFILE_GLOBAL;
  assert_int_equal(pf_fit_run(p, &d, 1, &o, g, &err), PF_OK);
  assert_true(g->site[0].u_c_n_profile > 0);
  /* the retries ran as without the profile: the search's evaluations
   * are at least those of the fit without it (more when a retry won and
   * was run again with the profile) */
  assert_true(g->evaluations - g->site[0].u_c_profile_evals >= a->evaluations);
  assert_int_equal(g->status, a->status);
  assert_true(g->ssr_mmhg2 <= a->ssr_mmhg2 * (1 + 1e-9));
  pf_fit_result_free(a);
  pf_fit_result_free(g);
  pf_beat_free(b);
  free(p);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_fixed_u_c_points_map_to_parameters),
      cmocka_unit_test(test_narrow_u_c_points_map_to_parameters),
      cmocka_unit_test(test_tries_prefers_a_converged_try),
      cmocka_unit_test(test_maxeval_is_a_cap),
      cmocka_unit_test(test_joint_beats_of_different_lengths),
      cmocka_unit_test(test_profile_does_not_starve_confirmation_runs),
      cmocka_unit_test(test_profile_does_not_starve_stage_retries),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
