/* test_model.c: the radial profiles (profile.c, Eqs. 33, 35, 37, 38), the
 * solitary pulse (Eq. 59) and the evaluation core (model.c): the parts of
 * the pressure of Eq. (21), the flow sum of Eq. (60), the radius (Eq. 57)
 * and wall shear stress (Eq. 61), and the numbers of model-notes §3. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include <gsl/gsl_errno.h>

#include "helpers.h"
#include "pulsefit/model.h"
#include "pulsefit/params.h"
#include "pulsefit/units.h"

static void read_preset(const char *path, struct pf_params *p) {
  struct pf_error err = {0};
  enum pf_status st = pf_params_read_file(path, p, &err);
  if (st != PF_OK) print_error("%s: %s\n", path, err.msg);
  assert_int_equal(st, PF_OK);
}

/* Derived quantities of a term with kappa and n changed (to test the
 * profile beyond kappa = 1, n = 3 of Table 1). */
static void derive_with(struct pf_params *p, int t, double kappa, double n,
                        struct pf_term_derived *d) {
  struct pf_error err;
  p->term[t].p[PF_TERM_KAPPA].value = kappa;
  p->term[t].p[PF_TERM_N].value = n;
  assert_int_equal(pf_term_derive(p, t, d, &err), PF_OK);
}

/* (kappa, n) pairs: Table 1's, and others of Fig. 3's range. */
static const double PROFILES[][2] = {{1, 3}, {3, 3}, {5, 3}, {0.5, 1}, {2, 6}};
#define N_PROFILES (sizeof PROFILES / sizeof PROFILES[0])

static void test_alpha_z_vanishes_at_the_wall_eq33(void **state) {
  (void)state;
  struct pf_params p;
  read_preset("fits/paper-radial.ini", &p);
  for (size_t i = 0; i < N_PROFILES; i++) {
    struct pf_term_derived d;
    double kappa = PROFILES[i][0], n = PROFILES[i][1];
    derive_with(&p, 0, kappa, n, &d);
    double centre = pf_profile_alpha_z(&d, n, kappa, 0.0);
    assert_true(fabs(centre) > 0.0);
    assert_near(pf_profile_alpha_z(&d, n, kappa, d.r_a), 0.0, 1e-14 * fabs(centre));
  }
}

/* Eq. (33) read as alpha_z = alpha' + alpha/r~ (model-notes §6): Eq. (37)
 * against a central difference of Eq. (35). */
static void test_alpha_z_is_alpha_prime_plus_alpha_over_r(void **state) {
  (void)state;
  struct pf_params p;
  read_preset("fits/paper-radial.ini", &p);
  const double h = 1e-5;
  for (size_t i = 0; i < N_PROFILES; i++) {
    struct pf_term_derived d;
    double kappa = PROFILES[i][0], n = PROFILES[i][1];
    derive_with(&p, 0, kappa, n, &d);
    double scale = fabs(pf_profile_alpha_z(&d, n, kappa, 0.0));
    for (double r = 0.1; r <= d.r_a; r += 0.1) {
      double da = (pf_profile_alpha(&d, n, kappa, r + h) -
                   pf_profile_alpha(&d, n, kappa, r - h)) / (2 * h);
      double want = da + pf_profile_alpha(&d, n, kappa, r) / r;
      assert_near(pf_profile_alpha_z(&d, n, kappa, r), want, 1e-8 * scale);
    }
    /* The literal Eq. (33), alpha + alpha/r~, does not give Eq. (37). */
    double r = 0.5, a = pf_profile_alpha(&d, n, kappa, r);
    assert_true(fabs(a + a / r - pf_profile_alpha_z(&d, n, kappa, r)) > 1e-3 * scale);
  }
}

/* d alpha_z/d r~ at the wall (used by Eq. 61) against a central difference
 * of Eq. (37). */
static void test_wall_slope_of_alpha_z_matches_difference(void **state) {
  (void)state;
  struct pf_params p;
  read_preset("fits/paper-radial.ini", &p);
  const double h = 1e-5;
  for (size_t i = 0; i < N_PROFILES; i++) {
    struct pf_term_derived d;
    double kappa = PROFILES[i][0], n = PROFILES[i][1];
    derive_with(&p, 0, kappa, n, &d);
    double fd = (pf_profile_alpha_z(&d, n, kappa, d.r_a + h) -
                 pf_profile_alpha_z(&d, n, kappa, d.r_a - h)) / (2 * h);
    assert_close(d.dalpha_z_a, fd, 1e-7);
    assert_close(d.tau_s_scale_Pa,
                 d.mu_b_Pa_s * d.u_0_m_s / p.term[0].p[PF_TERM_R0].value * fd, 1e-7);
  }
}

/* With alpha_z = (r~ alpha)'/r~, the flux integral int_0^{r~_a} r~ alpha_z
 * dr~ is r~_a alpha(r~_a) (Simpson's rule, 2000 panels). Eq. (38) as
 * printed, u_A = u_0 beta alpha(r~_a)/r~_a, is therefore Q/(2 pi R^2) with
 * R = r~_a R_0 (docs/model.md); the implementation follows Eq. (38). */
static void test_flux_integral_and_eq38_amplitude(void **state) {
  (void)state;
  struct pf_params p;
  read_preset("fits/paper-radial.ini", &p);
  for (size_t i = 0; i < N_PROFILES; i++) {
    struct pf_term_derived d;
    double kappa = PROFILES[i][0], n = PROFILES[i][1];
    derive_with(&p, 0, kappa, n, &d);
    const int m = 2000;
    double hr = d.r_a / m, sum = 0;
    for (int j = 0; j <= m; j++) {
      double r = j * hr, w = (j == 0 || j == m) ? 1 : (j % 2 ? 4 : 2);
      sum += w * r * pf_profile_alpha_z(&d, n, kappa, r);
    }
    sum *= hr / 3;
    double alpha_a = pf_profile_alpha(&d, n, kappa, d.r_a);
    assert_close(sum, d.r_a * alpha_a, 1e-9);
    assert_close(d.alpha_a, alpha_a, 1e-15);
    assert_close(d.u_A_m_s, d.u_0_m_s * d.beta * alpha_a / d.r_a, 1e-15);
  }
}

/* Eq. (59) with the paper's constants written directly in mmHg
 * (b1 = -6 mmHg s, b2 = 400 mmHg/s, b3 = 100 mmHg/s^2, t_s = 0.182 s,
 * t_0 = 1 s), independent of the parameter-file units. */
static void test_solitary_pulse_is_eq59(void **state) {
  (void)state;
  struct pf_params p;
  read_preset("fits/paper-radial.ini", &p);
  for (double t = 0; t <= 1.0; t += 0.05) {
    double want = -6 * t / (t * t + 1) + (400 * t + 100 * t * t) * exp(-t / 0.182);
    assert_near(pf_solitary_Pa(&p.sol, t) / PF_PA_PER_MMHG, want, 1e-12 * 100);
  }
}

/* Every output column of one evaluation, n samples. */
struct run {
  size_t n;
  double *t, *P, *Ps, *Pb, *Pc, *u, *R, *tau, *ut[PF_MAX_TERMS];
  double *block;
};

static void run_model(const struct pf_model *m, double t_end, size_t n,
                      struct run *r) {
  r->n = n;
  r->block = calloc((9 + (size_t)m->n_terms) * n, sizeof(double));
  assert_non_null(r->block);
  double **cols[] = {&r->t, &r->P, &r->Ps, &r->Pb, &r->Pc, &r->u, &r->R, &r->tau};
  for (size_t i = 0; i < 8; i++) *cols[i] = r->block + i * n;
  for (int i = 0; i < m->n_terms; i++) r->ut[i] = r->block + (size_t)(8 + i) * n;
  for (size_t j = 0; j < n; j++) r->t[j] = t_end * (double)j / (double)(n - 1);
  struct pf_model_out out = {r->P, r->Ps, r->Pb, r->Pc, r->u, r->ut, r->R, r->tau};
  assert_int_equal(pf_model_eval(m, r->t, n, &out), PF_OK);
}

static void init_model(const char *path, struct pf_params *p, struct pf_model *m) {
  read_preset(path, p);
  struct pf_error err;
  assert_int_equal(pf_model_init(m, p, 0, &err), PF_OK);
}

/* Eq. (21) and Eq. (60): the parts add up, P_b = rho u^2/2, P_c = rho u_c
 * u, u is the sum of the term flows, each term is c u_A Psi_q (Eqs. 30,
 * 38) recomputed here from pf_eigen_psi3, and R = R_0 + xi (Eq. 57), tau_s
 * (Eq. 61) likewise. */
static void test_pressure_parts_and_flow_sum(void **state) {
  (void)state;
  const char *files[] = {"fits/paper-radial.ini", "fits/paper-aorta.ini"};
  for (int f = 0; f < 2; f++) {
    struct pf_params p;
    struct pf_model m;
    struct run r;
    init_model(files[f], &p, &m);
    run_model(&m, 1.0, 128, &r);
    double rho = p.site[0].p[PF_SITE_RHO_B].value;
    double P_ref = p.site[0].p[PF_SITE_P_REF].value / PF_PA_PER_MMHG;
    double u_c = p.site[0].p[PF_SITE_U_C].value;
    for (size_t j = 0; j < r.n; j++) {
      assert_near(r.P[j], r.Ps[j] - r.Pb[j] + r.Pc[j] + P_ref, 1e-12);
      assert_close(r.Pb[j] * PF_PA_PER_MMHG, 0.5 * rho * r.u[j] * r.u[j], 1e-12);
      assert_near(r.Pc[j] * PF_PA_PER_MMHG, rho * u_c * r.u[j], 1e-12);
      assert_near(r.Ps[j], pf_solitary_Pa(&p.sol, r.t[j]) / PF_PA_PER_MMHG, 1e-12);
      double usum = 0, xi = 0, tau = 0;
      for (int i = 0; i < m.n_terms; i++) {
        const struct pf_term_derived *d = &m.d[i];
        double v[3];
        assert_int_equal(pf_eigen_psi3(m.q[i], d->eps_b, d->k, d->tau_per_s * r.t[j],
                                       d->eta_b, v), PF_OK);
        double Psi = 0.5 * (v[0] - v[2] - 2 / d->eps_b * v[1]);          /* (30) */
        double mdeta = 0.5 * (v[0] + v[2] - 2 * d->k / d->eps_b * v[1]); /* (31) */
        assert_near(r.ut[i][j], m.c[i] * d->u_A_m_s * Psi, 1e-15);
        usum += r.ut[i][j];
        xi += m.c[i] * d->xi_scale_m * mdeta;
        tau += m.c[i] * d->tau_s_scale_Pa * Psi;
      }
      assert_near(r.u[j], usum, 1e-15);
      assert_near(r.R[j], p.term[0].p[PF_TERM_R0].value + xi, 1e-15);
      assert_near(r.tau[j], tau, 1e-12 * fmax(1, fabs(tau)));
      assert_true(isfinite(r.R[j]) && isfinite(r.tau[j]) && r.R[j] > 0);
    }
    free(r.block);
  }
}

/* Before the front (t < z/u_b for every term) no flow has arrived: P is
 * P_s + P_ref exactly, R = R_0, tau_s = 0; after it the flow is nonzero. */
static void test_nothing_moves_before_the_front(void **state) {
  (void)state;
  struct pf_params p;
  struct pf_model m;
  struct run r;
  init_model("fits/paper-radial.ini", &p, &m);
  double front = m.d[0].front_s;
  for (int i = 1; i < m.n_terms; i++) front = fmin(front, m.d[i].front_s);
  run_model(&m, 2 * front, 201, &r);
  int moved = 0;
  for (size_t j = 0; j < r.n; j++) {
    if (r.t[j] < front) {
      assert_near(r.u[j], 0, 0);
      assert_near(r.P[j], r.Ps[j] + 99.0, 1e-12);
      assert_near(r.R[j], 0.004, 0);
      assert_near(r.tau[j], 0, 0);
    } else if (r.u[j] != 0) {
      moved = 1;
    }
  }
  assert_true(moved);
  free(r.block);
}

/* model-notes §3 (an independent evaluation of the paper's equations with
 * Table 1 as printed): the flow pulse stays below 0.07 m/s, and max |P -
 * (P_s + P_ref)| is 0.001 mmHg (aorta) and 0.38 mmHg (radial), to the
 * digits printed there. Grid 0.1 ms over 1 s: the radial R2 term
 * oscillates at 921 Hz, so a coarse grid misses its peaks. */
static void check_notes3(const char *file, double dev_want, int dev_digits) {
  struct pf_params p;
  struct pf_model m;
  struct run r;
  init_model(file, &p, &m);
  run_model(&m, 1.0, 10001, &r);
  double umax = 0, dev = 0;
  for (size_t j = 0; j < r.n; j++) {
    umax = fmax(umax, fabs(r.u[j]));
    dev = fmax(dev, fabs(r.P[j] - (r.Ps[j] + 99.0)));
  }
  double e = pow(10, floor(log10(dev)) - (dev_digits - 1));
  if (fabs(round(dev / e) * e - dev_want) > 1e-12)
    print_error("%s: max |P - (P_s + P_ref)| = %.6g, model-notes says %g\n", file,
                dev, dev_want);
  assert_near(round(dev / e) * e, dev_want, 1e-12);
  assert_true(umax < 0.07);
  assert_true(umax > 0.001); /* the flow is there, just small */
  free(r.block);
}

static void test_model_notes3_aorta_deviation_is_0_001_mmHg(void **state) {
  (void)state;
  check_notes3("fits/paper-aorta.ini", 0.001, 1);
}

static void test_model_notes3_radial_deviation_is_0_38_mmHg(void **state) {
  (void)state;
  check_notes3("fits/paper-radial.ini", 0.38, 2);
}

/* NULL outputs are skipped; the core writes only what is asked for. */
static void test_eval_accepts_null_outputs(void **state) {
  (void)state;
  struct pf_params p;
  struct pf_model m;
  init_model("fits/paper-radial.ini", &p, &m);
  double t[4] = {0.0, 0.1, 0.2, 0.3}, P[4] = {0};
  struct pf_model_out out = {P, NULL, NULL, NULL, NULL, NULL, NULL, NULL};
  assert_int_equal(pf_model_eval(&m, t, 4, &out), PF_OK);
  assert_near(P[0], 99.0, 1e-12);
  struct pf_model_out none = {0};
  assert_int_equal(pf_model_eval(&m, t, 4, &none), PF_OK);
}

static void test_init_rejects_a_site_that_does_not_exist(void **state) {
  (void)state;
  struct pf_params p;
  struct pf_model m;
  struct pf_error err;
  read_preset("fits/paper-radial.ini", &p);
  assert_int_equal(pf_model_init(&m, &p, 1, &err), PF_ERR_INVALID);
  assert_int_equal(pf_model_init(&m, &p, -1, &err), PF_ERR_INVALID);
}

int main(void) {
  gsl_set_error_handler_off();
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_alpha_z_vanishes_at_the_wall_eq33),
      cmocka_unit_test(test_alpha_z_is_alpha_prime_plus_alpha_over_r),
      cmocka_unit_test(test_wall_slope_of_alpha_z_matches_difference),
      cmocka_unit_test(test_flux_integral_and_eq38_amplitude),
      cmocka_unit_test(test_solitary_pulse_is_eq59),
      cmocka_unit_test(test_pressure_parts_and_flow_sum),
      cmocka_unit_test(test_nothing_moves_before_the_front),
      cmocka_unit_test(test_model_notes3_aorta_deviation_is_0_001_mmHg),
      cmocka_unit_test(test_model_notes3_radial_deviation_is_0_38_mmHg),
      cmocka_unit_test(test_eval_accepts_null_outputs),
      cmocka_unit_test(test_init_rejects_a_site_that_does_not_exist),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
