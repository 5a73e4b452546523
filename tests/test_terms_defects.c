/* test_terms_defects.c: defects of issue 12 found with --terms auto and
 * the random benchmark, each shown by a check that failed before its fix:
 * - the flag detail (1024 characters) dropped the flags after a long list
 *   of correlated pairs, the kappa cap's among them;
 * - the demo beat's u_c = 9.970 with bound 10, |r| = 1 with F.c and a
 *   standard error of 576 m/s, was not at its bound;
 * - the refusal of kappa bounds that force the oscillation past the cap
 *   was decided at the start's shape, so with u_c up to 1000 m/s it
 *   depended on where an earlier stage (a seed) left u_c;
 * - a case `recover --dump` wrote could not be re-fitted: beat detection
 *   cut the synthetic beat short. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "helpers.h"
#include "fit/fit_problem.h"
#include "fit/run.h"
#include "pulsefit/fit.h"
#include "pulsefit/recover.h"
#include "pulsefit/synth.h"
#include "pulsefit/waveform.h"

/* A result of 40 free parameters, every pair correlated at r = 0.995, the
 * last one u_c at the kappa cap: the detail names every flag. Before, the
 * 780 pairs filled the 1024 characters and the cap was not mentioned. */
static void test_flag_detail_is_complete(void **state) {
  (void)state;
  struct pf_fit_result *r = pf_fit_result_alloc();
  struct pf_params *p = calloc(1, sizeof *p);
  assert_non_null(r);
  assert_non_null(p);
  int n = 40;
  r->status = PF_FIT_OK;
  r->n_free = n;
  r->optimum_confirmed_by = PF_FIT_CONFIRM;
  for (int i = 0; i < n; i++) {
    snprintf(r->param[i].qname, sizeof r->param[i].qname, "Term%02d.kappa", i);
    r->param[i].value = 0.5;
    r->param[i].lo = 0;
    r->param[i].hi = 1;
    for (int j = 0; j < n; j++) r->corr[i * n + j] = i == j ? 1 : 0.995;
  }
  struct pf_fit_param *uc = &r->param[n - 1];
  snprintf(uc->qname, sizeof uc->qname, "radial.u_c");
  uc->value = 1.5;
  uc->hi = 10;
  uc->at_bound = uc->at_cap = 1;
  uc->bound_side = +1;
  assert_int_equal(pf_run_set_flags(r, p, NULL, 0, 8, 1.0, 0, 0), PF_OK);
  assert_true(r->flags & PF_FIT_FLAG_DEGENERATE);
  assert_true(r->flags & PF_FIT_FLAG_AT_BOUND);
  assert_non_null(strstr(r->flag_detail, "radial.u_c = 1.5 at the kappa-reality cap"));
  assert_non_null(strstr(r->flag_detail, "Term00.kappa, Term01.kappa"));
  assert_non_null(strstr(r->flag_detail, "and radial.u_c move together (780 pairs"));
  free(p);
  pf_fit_result_free(r);
}

/* The demo beat's optimum without the profile (`pulsefit fit
 * datasets/pwdb_subj0244_aortic_root.csv --params fits/aorta.ini
 * --profile off`, its fitted INI, at f4edb45): u_c = 9.9702 m/s
 * in [0, 10], 0.3% of the range below its bound, with |r| = 1 against F.c
 * and F.kappa. Its Wald interval reaches the bound: at_bound, upper side.
 * t_s = 1.717 s in [0.02, 2] (3% of its log range below 2, standard error
 * small) is not. */
static const char DEMO_FIT[] =
    "[site aorta]\nrho_b = 1000 kg/m^3\nP_ref = 75.1881614386581 mmHg fit 20 160\n"
    "u_c = 997.0198130434626 cm/s fit 0 1000\n\n[solitary]\n"
    "b1 = -579.7793290336895 mmHg*s fit -2000 2000\nb2 = 812.9173000841438 mmHg/s fit -5000 5000\n"
    "b3 = -303.34749059858166 mmHg/s^2 fit -20000 20000\nt_s = 1.717384645092457 s fit 0.02 2\n"
    "t0 = 1 s\n\n[term F]\nsite = aorta\nq = 1.5 fit 1.5 20\nc = 7.249575417619979e-05 fit -10 10\n"
    "kappa = 0.03794206234438244 fit 0.0005 2\nn = 3\nsigma0 = 0.3\n"
    "gamma = 0.0003059165297858013 fit 1e-06 1\nt0 = 1 s\nt_b = 188.3765252041723 ms fit 5 2000\n"
    "L = 1 m\nh = 0.5 mm\nz = 5 cm\nxi_m = 1 mm\nR0 = 10 mm\n";

static const struct pf_fit_param *param(const struct pf_fit_result *r, const char *q) {
  for (int k = 0; k < r->n_free; k++)
    if (strcmp(r->param[k].qname, q) == 0) return &r->param[k];
  fail_msg("no free parameter %s", q);
  return NULL;
}

static void test_pinned_near_its_bound_is_at_bound(void **state) {
  (void)state;
  struct pf_params *p = malloc(sizeof *p);
  struct pf_fit_result *r = pf_fit_result_alloc();
  struct fit_problem *fp = calloc(1, sizeof *fp);
  assert_non_null(p);
  assert_non_null(r);
  assert_non_null(fp);
  struct pf_error err = {0};
  assert_int_equal(pf_params_read_string(DEMO_FIT, "demo-fit", p, &err), PF_OK);
  struct pf_beat *raw = NULL, *b = NULL, *m = NULL;
  assert_int_equal(pf_beat_read("datasets/pwdb_subj0244_aortic_root.csv", NULL, &raw, NULL, &err),
                   PF_OK);
  assert_int_equal(pf_beat_resample(raw, 128, &b), PF_OK); /* as fit does (--resample auto) */
  assert_int_equal(pf_synth_beat(p, 0, b->rate_hz, b->period_s, 0, 0, &m, &err), PF_OK);
  double ssr = 0;
  for (size_t i = 0; i < b->n && i < m->n; i++)
    ssr += (m->p_mmhg[i] - b->p_mmhg[i]) * (m->p_mmhg[i] - b->p_mmhg[i]);
  assert_true(ssr > 5 && ssr < 20); /* the demo's optimum: SSR about 10.2 mmHg^2 */
  struct pf_fit_data d = {0, b, NULL, 0, NULL};
  assert_int_equal(pf_fp_init(fp, p, &d, 1, 3.14159265358979 * 128 / 8, &err), PF_OK);
  r->fitted = *p;
  assert_int_equal(pf_run_uncertainty(r, fp, &d, 1, ssr), PF_OK);
  const struct pf_fit_param *u = param(r, "aorta.u_c");
  assert_true(u->value < u->hi);           /* not on the bound itself */
  assert_true(u->stderr_ > 10 || isnan(u->stderr_)); /* the data cannot tell it from 10 */
  assert_int_equal(u->at_bound, 1);
  assert_int_equal(u->bound_side, +1);
  const struct pf_fit_param *ts = param(r, "solitary.t_s");
  assert_int_equal(ts->at_bound, 0);
  pf_fp_free(fp);
  free(fp);
  pf_beat_free(raw);
  pf_beat_free(b);
  pf_beat_free(m);
  pf_fit_result_free(r);
  free(p);
}

/* The fit problem of a radial term whose start has a large u_c (as an
 * earlier stage with u_c bounded at 1000 m/s can leave it: seeds 2 and 4
 * of fits/radial.ini on the bundled beat): accepted whatever the start's
 * u_c, since the bounds allow a slow oscillation; a kappa bound that forces
 * a fast one is refused, also whatever the start. */
static enum pf_status init_at(double u_c, double kappa_lo, double gamma_lo, double gamma_hi,
                              struct pf_error *err) {
  char ini[1024];
  snprintf(ini, sizeof ini,
           "[site radial]\nrho_b = 1000 kg/m^3\nP_ref = 80 mmHg fit 20 160\n"
           "u_c = %g m/s fit 0 1000\n\n[solitary]\nb1 = -6 mmHg*s fit -2000 2000\n"
           "b2 = 400 mmHg/s fit -5000 5000\nb3 = 100 mmHg/s^2 fit -20000 20000\n"
           "t_s = 0.182 s fit 0.02 2\nt0 = 1 s\n\n[term R1]\nsite = radial\nq = 2.25 fit 1.5 20\n"
           "c = 0.0003 fit -10 10\nkappa = %g fit %g 2\nn = 3\nsigma0 = 0.3\n"
           "gamma = 50.6e-5 fit %g %g\nt0 = 1 s\nt_b = 40 ms fit 5 2000\nL = 2 m\nh = 0.5 mm\n"
           "z = 40 cm\nxi_m = 1 mm\nR0 = 4 mm\n",
           u_c, fmax(0.01, kappa_lo), kappa_lo, gamma_lo, gamma_hi);
  struct pf_params *p = malloc(sizeof *p);
  struct fit_problem *fp = calloc(1, sizeof *fp);
  assert_non_null(p);
  assert_non_null(fp);
  assert_int_equal(pf_params_read_string(ini, "radial-uc1000", p, err), PF_OK);
  struct pf_beat *b = NULL;
  assert_int_equal(pf_synth_beat(p, 0, 128, 0.8, 0.0, 0, &b, err), PF_OK);
  struct pf_fit_data d = {0, b, NULL, 0, NULL};
  enum pf_status st = pf_fp_init(fp, p, &d, 1, 3.14159265358979 * 128 / 8, err);
  if (st == PF_OK) pf_fp_free(fp);
  free(fp);
  pf_beat_free(b);
  free(p);
  return st;
}

static void test_kappa_refusal_depends_on_the_bounds_only(void **state) {
  (void)state;
  struct pf_error err = {0};
  assert_int_equal(init_at(0.785, 1e-4, 1e-7, 1, &err), PF_OK);
  assert_int_equal(init_at(300, 1e-4, 1e-7, 1, &err), PF_OK); /* was: "force ... >= 462 rad/s" */
  /* at the term's gamma, P_ref's lower bound and u_c = 0, u_b = 4 m/s (Eq. 58):
   * kappa >= 1 forces w >= 1000 rad/s, whatever the start's u_c */
  assert_int_equal(init_at(0.785, 1.0, 1e-7, 1, &err), PF_ERR_INVALID);
  assert_non_null(strstr(err.msg, "the bounds of kappa force an oscillation rate"));
  memset(&err, 0, sizeof err);
  assert_int_equal(init_at(300, 1.0, 1e-7, 1, &err), PF_ERR_INVALID);
}

/* Case 3 of `recover --random --terms 1 --seed 1` (a beat whose later rise
 * beat detection takes for a second upstroke: read as a recording it is
 * cut to 0.309 s of 0.891), dumped and re-fitted by `pulsefit fit
 * --one-beat` with the same options: the same sum of squares. */
static void test_dumped_case_refits(void **state) {
  (void)state;
  const char *dir = pf_test_temp_dir();
  struct pf_recover_random_opts o;
  pf_recover_random_opts_init(&o);
  o.terms = 1;
  o.seed = 1;
  o.fit.n_starts = 2;
  o.fit.confirm_runs = 0;
  o.fit.profile_u_c = 0;
  o.dump_dir = dir;
  struct pf_recover_case *c = malloc(sizeof *c);
  assert_non_null(c);
  struct pf_error err = {0};
  assert_int_equal(pf_recover_random_case(&o, 3, c, &err), PF_OK);
  char csv[4200], ini[4200], out[4200];
  snprintf(csv, sizeof csv, "%s/case3-aorta.csv", dir);
  snprintf(ini, sizeof ini, "%s/case3-start.ini", dir);
  snprintf(out, sizeof out, "%s/fit", dir);
  struct pf_run r = pf_run_cli("fit", csv, "--params", ini, "--one-beat", "--starts", "2",
                               "--confirm-runs", "0", "--no-profile", "-o", out, NULL);
  assert_true(r.status == 0 || r.status == 4);
  /* k counts b1..b3, P_ref and u_c, solved linearly, besides the term's 5 and t_s */
  assert_non_null(strstr(r.out, "k 11 free (with the linearly solved)"));
  const char *s = strstr(r.out, "chi2 ");
  assert_non_null(s);
  double chi2 = strtod(s + 5, NULL); /* without --noise-mmHg chi2 is the SSR in mmHg^2 */
  assert_close(chi2, c->ssr_fit, 1e-4);
  pf_run_free(&r);
  free(c);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_flag_detail_is_complete),
      cmocka_unit_test(test_pinned_near_its_bound_is_at_bound),
      cmocka_unit_test(test_kappa_refusal_depends_on_the_bounds_only),
      cmocka_unit_test(test_dumped_case_refits),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
