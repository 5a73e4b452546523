/* test_robustness.c: the forward model at the edges of the preset bounds
 * (fits/aorta.ini, fits/radial.ini) and beyond them: q from 0 to 50, t_b
 * from 1 ms to 1 s, eps_b^2 just above 0, Bessel arguments up to 1e4, u_b
 * (through gamma) at its bounds. Every case must give finite values or a
 * reported error (PF_ERR_INVALID from pf_model_init with a message, or
 * PF_ERR_DOMAIN from pf_model_eval): never a NaN or Inf with PF_OK. A
 * randomized property test draws thousands of parameter sets inside the
 * presets' fit bounds with a fixed seed. No reference values: the property
 * itself (finite or reported) is what is checked. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "helpers.h"
#include "pulsefit/model.h"
#include "pulsefit/params.h"

#define NT 96 /* time points over one beat */

/* Outcome counts of a batch of evaluations. */
struct tally {
  int ok, invalid, domain;
};

static struct pf_params *load(const char *path) {
  struct pf_params *p = malloc(sizeof *p);
  struct pf_error err;
  assert_non_null(p);
  if (pf_params_read_file(path, p, &err) != PF_OK) fail_msg("%s: %s", path, err.msg);
  return p;
}

/* Evaluates every site of p on [0, 1 s]; fails the test on a non-finite
 * value returned with PF_OK, or an error without a message. */
static void eval_all(const struct pf_params *p, struct tally *t, const char *what) {
  static double ts[NT], P[NT], u[NT], R[NT], tau[NT];
  for (int i = 0; i < NT; i++) ts[i] = (double)i / (NT - 1);
  for (int s = 0; s < p->n_sites; s++) {
    struct pf_model m;
    struct pf_error err = {0};
    enum pf_status st = pf_model_init(&m, p, s, &err);
    if (st != PF_OK) {
      if (err.msg[0] == '\0' || (st != PF_ERR_INVALID && st != PF_ERR_DOMAIN))
        fail_msg("%s: pf_model_init status %d without a clear message", what, st);
      t->invalid++;
      continue;
    }
    struct pf_model_out out = {0};
    out.P_mmHg = P;
    out.u_m_s = u;
    out.R_m = R;
    out.tau_s_Pa = tau;
    st = pf_model_eval(&m, ts, NT, &out);
    if (st == PF_ERR_DOMAIN) {
      t->domain++;
      continue;
    }
    assert_int_equal(st, PF_OK);
    for (int i = 0; i < NT; i++)
      if (!isfinite(P[i]) || !isfinite(u[i]) || !isfinite(R[i]) || !isfinite(tau[i]))
        fail_msg("%s: non-finite value at t = %g s with PF_OK", what, ts[i]);
    t->ok++;
  }
}

/* Sets key k of every term of p to v. */
static void set_terms(struct pf_params *p, int k, double v) {
  for (int t = 0; t < p->n_terms; t++) p->term[t].p[k].value = v;
}

static void test_q_from_0_to_50_is_finite_or_reported(void **state) {
  (void)state;
  const char *presets[] = {"fits/aorta.ini", "fits/radial.ini"};
  const double qs[] = {0, 1e-9, 0.5, 1 - 1e-12, 1, 1 + 1e-12, 2, 7.5, 20, 35, 50};
  for (int f = 0; f < 2; f++) {
    struct pf_params *p = load(presets[f]);
    struct tally t = {0};
    for (size_t i = 0; i < sizeof qs / sizeof qs[0]; i++) {
      set_terms(p, PF_TERM_Q, qs[i]);
      eval_all(p, &t, "q");
    }
    assert_true(t.ok > 0);
    free(p);
  }
}

static void test_t_b_from_1_ms_to_1_s_is_finite_or_reported(void **state) {
  (void)state;
  struct pf_params *p = load("fits/aorta.ini");
  struct tally t = {0};
  for (double tb = 1e-3; tb <= 1.0 + 1e-12; tb *= 1.5) {
    set_terms(p, PF_TERM_T_B, tb);
    eval_all(p, &t, "t_b");
  }
  assert_true(t.ok > 0);
  free(p);
}

/* kappa chosen so that eps_b^2 = delta (Eq. 24 solved for kappa with the
 * derived u_b, k of the preset): the smallest positive eps_b values. */
static void test_eps_b2_just_above_zero_is_finite_or_reported(void **state) {
  (void)state;
  struct pf_params *p = load("fits/aorta.ini");
  struct pf_term_derived d;
  struct pf_error err;
  assert_int_equal(pf_term_derive(p, 0, &d, &err), PF_OK);
  struct tally t = {0};
  const double deltas[] = {1e-300, 1e-200, 1e-100, 1e-30, 1e-16, 1e-12, 1e-8, 1e-4};
  double R0 = p->term[0].p[PF_TERM_R0].value, tb = p->term[0].p[PF_TERM_T_B].value;
  for (size_t i = 0; i < sizeof deltas / sizeof deltas[0]; i++) {
    double kappa = R0 / (2 * d.u_b_m_s * tb) * sqrt(fmax(1 - d.k * d.k, 0) + deltas[i]);
    set_terms(p, PF_TERM_KAPPA, kappa);
    eval_all(p, &t, "eps_b^2 -> 0+");
  }
  set_terms(p, PF_TERM_KAPPA, R0 / (2 * d.u_b_m_s * tb) * sqrt(fmax(1 - d.k * d.k, 0)) * 0.999);
  eval_all(p, &t, "eps_b^2 < 0");
  assert_true(t.invalid >= 1); /* eps_b^2 <= 0 is refused (Eq. 24) */
  free(p);
}

/* The eigenfunctions directly: tau and eta up to 1e4 (Bessel argument
 * sqrt(tau^2 - eta^2) up to 1e4), orders q - 1 .. q + 1 for q up to 50. */
static void test_bessel_arguments_up_to_1e4_are_finite_or_reported(void **state) {
  (void)state;
  const double qs[] = {0, 0.3, 1, 4, 12.5, 50};
  const double taus[] = {1e-6, 1e-2, 1, 10, 100, 1e3, 5e3, 1e4};
  int ok = 0;
  for (size_t a = 0; a < sizeof qs / sizeof qs[0]; a++)
    for (size_t b = 0; b < sizeof taus / sizeof taus[0]; b++)
      for (int e = 0; e < 4; e++) {
        double tau = taus[b], eta = tau * (e == 0 ? 0 : e == 1 ? 0.5 : e == 2 ? 1 - 1e-9 : 1e-3);
        double psi[3];
        enum pf_status st = pf_eigen_psi3(qs[a], 64.56, 0.01, tau, eta, psi);
        if (st == PF_ERR_DOMAIN) continue;
        assert_int_equal(st, PF_OK);
        for (int i = 0; i < 3; i++)
          if (!isfinite(psi[i]))
            fail_msg("psi3(q=%g, tau=%g, eta=%g)[%d] = %g with PF_OK", qs[a], tau, eta, i,
                     psi[i]);
        ok++;
      }
  assert_true(ok > 0);
}

/* u_b moves with gamma (Eqs. 23, 40, 43): gamma at its fit bounds and a
 * decade beyond each. */
static void test_u_b_at_its_bounds_is_finite_or_reported(void **state) {
  (void)state;
  const char *presets[] = {"fits/aorta.ini", "fits/radial.ini"};
  for (int f = 0; f < 2; f++) {
    struct pf_params *p = load(presets[f]);
    struct tally t = {0};
    for (int tm = 0; tm < p->n_terms; tm++) {
      struct pf_param *g = &p->term[tm].p[PF_TERM_GAMMA];
      if (!g->is_free) continue;
      double save = g->value;
      const double v[] = {g->lo, g->lo * 1.000001, g->hi * 0.999999, g->hi, g->lo / 10,
                          g->hi * 10};
      for (int i = 0; i < 6; i++) {
        g->value = v[i];
        eval_all(p, &t, "gamma (u_b)");
      }
      g->value = save;
    }
    assert_true(t.ok > 0);
    free(p);
  }
}

/* xorshift64*: a fixed-seed generator of the test (no global state). */
static double uniform01(unsigned long long *s) {
  *s ^= *s >> 12;
  *s ^= *s << 25;
  *s ^= *s >> 27;
  return (double)((*s * 2685821657736338717ULL) >> 11) * 0x1.0p-53;
}

/* Draws every free parameter of p (from the preset base) uniformly in its
 * bounds, log-uniformly when the bounds are positive and span > 100x. */
static void draw(struct pf_params *p, const struct pf_params *base, unsigned long long *s) {
  *p = *base;
  struct pf_param *all[PF_MAX_SITES * PF_SITE_NKEYS + PF_SOL_NKEYS + PF_MAX_TERMS * PF_TERM_NKEYS];
  int n = 0;
  for (int i = 0; i < p->n_sites; i++)
    for (int k = 0; k < PF_SITE_NKEYS; k++) all[n++] = &p->site[i].p[k];
  for (int k = 0; k < PF_SOL_NKEYS; k++) all[n++] = &p->sol.p[k];
  for (int i = 0; i < p->n_terms; i++)
    for (int k = 0; k < PF_TERM_NKEYS; k++) all[n++] = &p->term[i].p[k];
  for (int i = 0; i < n; i++) {
    struct pf_param *a = all[i];
    if (!a->is_free) continue;
    double x = uniform01(s);
    a->value = a->lo > 0 && a->hi > 100 * a->lo ? a->lo * pow(a->hi / a->lo, x)
                                                : a->lo + (a->hi - a->lo) * x;
  }
}

static void test_random_draws_within_the_preset_bounds_are_finite_or_reported(void **state) {
  (void)state;
  const char *presets[] = {"fits/aorta.ini", "fits/radial.ini"};
  unsigned long long seed = 20240607ULL;
  static struct pf_params p;
  for (int f = 0; f < 2; f++) {
    struct pf_params *base = load(presets[f]);
    struct tally t = {0};
    char what[64];
    for (int i = 0; i < 2000; i++) {
      draw(&p, base, &seed);
      snprintf(what, sizeof what, "%s draw %d", presets[f], i);
      eval_all(&p, &t, what);
    }
    print_message("  %s: %d finite, %d refused (eps_b^2 <= 0, ...), %d domain errors\n",
                  presets[f], t.ok, t.invalid, t.domain);
    assert_true(t.ok > 0);
    free(base);
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_q_from_0_to_50_is_finite_or_reported),
      cmocka_unit_test(test_t_b_from_1_ms_to_1_s_is_finite_or_reported),
      cmocka_unit_test(test_eps_b2_just_above_zero_is_finite_or_reported),
      cmocka_unit_test(test_bessel_arguments_up_to_1e4_are_finite_or_reported),
      cmocka_unit_test(test_u_b_at_its_bounds_is_finite_or_reported),
      cmocka_unit_test(test_random_draws_within_the_preset_bounds_are_finite_or_reported),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
