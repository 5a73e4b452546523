/* test_eigen.c: the eigenfunctions psi_q of Eq. (29) and their derivatives
 * (eigen.c), and the real-order Bessel adapter (bessel_gsl.c): Eqs. (30)
 * and (31) against central finite differences, the Klein-Gordon equation
 * (27), negative orders, continuity at integer q, the front, and the switch
 * between the internal series (s <= 1) and GSL (s > 1). */
#include <math.h>
#include <stdio.h>

#include <gsl/gsl_errno.h>

#include "bessel.h"
#include "helpers.h"
#include "pulsefit/model.h"

/* A point of the (q, eps, k, tau, eta) space. */
struct pt {
  double q, eps, k, tau, eta;
};

/* Points on both sides of the series/GSL switch at s = sqrt(tau^2-eta^2) = 1
 * (src/eigen.c, SERIES_MAX_S), with integer, non-integer and q < 1 orders,
 * and parameters of the paper presets (eps_b, k of model-notes §1). */
static const struct pt POINTS[] = {
    {4.0, 180.57, 0.087, 0.9, 0.5},        /* s = 0.75, series */
    {4.0, 180.57, 0.087, 300.0, 99.9985},  /* radial F at t = 0.133 s, GSL */
    {2.25, 180.57, 0.087, 0.8, 0.3},       /* s = 0.74, series */
    {2.25, 180.57, 0.087, 1.2, 0.3},       /* s = 1.16, GSL */
    {2.25, 180.57, 0.087, 700.0, 99.9985}, /* radial R1 at t = 0.31 s */
    {0.5, 10.0, 0.3, 0.9, 0.2},            /* q < 1, s = 0.88, series */
    {0.5, 10.0, 0.3, 5.0, 2.0},            /* q < 1, s = 4.6, GSL */
    {0.3, 64.56, 1.24e-4, 20.0, 5.0},      /* q < 1, aorta eps and k, GSL */
    {0.0, 5.0, 0.5, 0.7, 0.2},             /* q = 0 (order -1), series */
    {0.0, 5.0, 0.5, 3.0, 1.0},             /* q = 0, GSL */
    {16.0, 173.58, 0.0339, 200.0, 99.998}, /* radial R2, GSL */
    {16.0, 173.58, 0.0339, 1.0, 0.3},      /* q = 16, series (tiny values) */
};
#define N_POINTS (sizeof POINTS / sizeof POINTS[0])

static void psi3_at(double q, double eps, double k, double tau, double eta,
                    double out[3]) {
  assert_int_equal(pf_eigen_psi3(q, eps, k, tau, eta, out), PF_OK);
}

static double psi_at(const struct pt *p, double tau, double eta) {
  double v[3];
  psi3_at(p->q, p->eps, p->k, tau, eta, v);
  return v[1];
}

/* The size of psi_{q-1}, psi_q, psi_{q+1} at a point: tolerances scale with
 * it, so values near a zero of J are not judged relatively. */
static double psi_scale(const double v[3]) {
  return fmax(fabs(v[0]), fmax(fabs(v[1]), fabs(v[2])));
}

static void test_eq30_matches_central_difference_in_tau(void **state) {
  (void)state;
  const double h = 1e-4; /* 5-point stencil: truncation ~h^4/30 psi^(5) */
  for (size_t i = 0; i < N_POINTS; i++) {
    const struct pt *p = &POINTS[i];
    double v[3];
    psi3_at(p->q, p->eps, p->k, p->tau, p->eta, v);
    double fd = (8 * (psi_at(p, p->tau + h, p->eta) - psi_at(p, p->tau - h, p->eta)) -
                 (psi_at(p, p->tau + 2 * h, p->eta) - psi_at(p, p->tau - 2 * h, p->eta))) /
                (12 * h);
    double an = pf_eigen_dtau(v, p->eps);
    if (!(fabs(fd - an) <= 1e-7 * psi_scale(v)))
      print_error("point %zu: Eq. (30) %.12g, FD %.12g\n", i, an, fd);
    assert_true(fabs(fd - an) <= 1e-7 * psi_scale(v));
    assert_true(psi_scale(v) > 0.0);
  }
}

static void test_eq31_matches_central_difference_in_eta(void **state) {
  (void)state;
  const double h = 1e-4;
  for (size_t i = 0; i < N_POINTS; i++) {
    const struct pt *p = &POINTS[i];
    double v[3];
    psi3_at(p->q, p->eps, p->k, p->tau, p->eta, v);
    double fd = (8 * (psi_at(p, p->tau, p->eta + h) - psi_at(p, p->tau, p->eta - h)) -
                 (psi_at(p, p->tau, p->eta + 2 * h) - psi_at(p, p->tau, p->eta - 2 * h))) /
                (12 * h);
    double an = pf_eigen_minus_deta(v, p->eps, p->k); /* this is -d psi/d eta */
    if (!(fabs(-fd - an) <= 1e-7 * psi_scale(v)))
      print_error("point %zu: Eq. (31) %.12g, -FD %.12g\n", i, an, -fd);
    assert_true(fabs(-fd - an) <= 1e-7 * psi_scale(v));
  }
}

/* Phi = psi_q e^{-(k eta - tau)/eps} (Eq. 25 inverted). */
static double phi_at(const struct pt *p, double tau, double eta) {
  return psi_at(p, tau, eta) * exp(-(p->k * eta - tau) / p->eps);
}

static void test_klein_gordon_residual_of_eq27_vanishes(void **state) {
  (void)state;
  const double h = 1e-3; /* truncation ~h^2/12 Phi'''', roundoff ~1e-16/h^2 */
  for (size_t i = 0; i < N_POINTS; i++) {
    const struct pt *p = &POINTS[i];
    double t = p->tau, e = p->eta;
    double f0 = phi_at(p, t, e);
    double ftt = (phi_at(p, t + h, e) - 2 * f0 + phi_at(p, t - h, e)) / (h * h);
    double fee = (phi_at(p, t, e + h) - 2 * f0 + phi_at(p, t, e - h)) / (h * h);
    double res = fee - ftt - f0; /* Eq. (27) */
    double scale = fabs(f0) + fabs(ftt) + fabs(fee);
    if (!(fabs(res) <= 1e-5 * scale))
      print_error("point %zu: KG residual %.3g, scale %.3g\n", i, res, scale);
    assert_true(scale > 0.0);
    assert_true(fabs(res) <= 1e-5 * scale);
  }
}

/* The check above can fail: a wrong mass term (Phi_ee - Phi_tt + Phi) does
 * not vanish at the same points. */
static void test_klein_gordon_check_detects_a_wrong_equation(void **state) {
  (void)state;
  const struct pt *p = &POINTS[1];
  const double h = 1e-3;
  double t = p->tau, e = p->eta, f0 = phi_at(p, t, e);
  double ftt = (phi_at(p, t + h, e) - 2 * f0 + phi_at(p, t - h, e)) / (h * h);
  double fee = (phi_at(p, t, e + h) - 2 * f0 + phi_at(p, t, e - h)) / (h * h);
  assert_true(fabs(fee - ftt + f0) > 1e-3 * (fabs(f0) + fabs(ftt) + fabs(fee)));
}

/* Negative orders (model-notes §6). References:
 * - scipy.special.jv (scipy 1.10.1, computed once with /usr/bin/python3):
 *   jv(-0.75, 2.5) = -0.5008973144767699, jv(-0.25, 7.3) = 0.24160820454947907,
 *   jv(-0.75, 0.3) = 1.0422621958764426, jv(-0.75, 40) = -0.11392468528972473,
 *   jv(-1, 3) = -0.3390589585259365;
 * - the closed form J_{-1/2}(x) = sqrt(2/(pi x)) cos x. */
static void test_negative_orders_match_scipy_and_closed_form(void **state) {
  (void)state;
  const struct { double nu, x, want; } ref[] = {
      {-0.75, 2.5, -0.5008973144767699}, {-0.25, 7.3, 0.24160820454947907},
      {-0.75, 0.3, 1.0422621958764426},  {-0.75, 40.0, -0.11392468528972473},
      {-1.0, 3.0, -0.3390589585259365},
  };
  for (size_t i = 0; i < sizeof ref / sizeof ref[0]; i++) {
    double j;
    assert_int_equal(pf_bessel_jnu(ref[i].nu, ref[i].x, &j), PF_OK);
    assert_close(j, ref[i].want, 1e-12);
  }
  for (double x = 0.25; x < 30; x *= 1.7) {
    double j;
    assert_int_equal(pf_bessel_jnu(-0.5, x, &j), PF_OK);
    assert_near(j, sqrt(2.0 / (PF_PI * x)) * cos(x), 1e-13);
  }
}

/* The Wronskian J_nu J_{1-nu} + J_{-nu} J_{nu-1} = 2 sin(nu pi)/(pi x)
 * (Abramowitz & Stegun 9.1.15) ties each negative order to positive ones. */
static void test_negative_orders_satisfy_the_wronskian(void **state) {
  (void)state;
  const double nus[] = {0.25, 0.5, 0.75, 1.3, 2.6};
  const double xs[] = {0.2, 1.0, 3.7, 12.0, 55.0};
  for (size_t a = 0; a < 5; a++)
    for (size_t b = 0; b < 5; b++) {
      double nu = nus[a], x = xs[b], j1, j2, j3, j4;
      assert_int_equal(pf_bessel_jnu(nu, x, &j1), PF_OK);
      assert_int_equal(pf_bessel_jnu(1 - nu, x, &j2), PF_OK);
      assert_int_equal(pf_bessel_jnu(-nu, x, &j3), PF_OK);
      assert_int_equal(pf_bessel_jnu(nu - 1, x, &j4), PF_OK);
      double want = 2 * sin(nu * PF_PI) / (PF_PI * x);
      double scale = fabs(j1 * j2) + fabs(j3 * j4);
      assert_near(j1 * j2 + j3 * j4, want, 1e-12 * fmax(scale, fabs(want)));
    }
}

static void test_bessel_domain_errors(void **state) {
  (void)state;
  double j;
  assert_int_equal(pf_bessel_jnu(1.0, -1.0, &j), PF_ERR_DOMAIN);
  assert_int_equal(pf_bessel_jnu(-0.5, 0.0, &j), PF_ERR_DOMAIN); /* diverges */
  assert_int_equal(pf_bessel_jnu(-2.0, 0.0, &j), PF_OK);         /* J_-2(0) = 0 */
  assert_near(j, 0.0, 0);
  assert_int_equal(pf_bessel_jnu(NAN, 1.0, &j), PF_ERR_DOMAIN);
}

/* Integer orders go through their own branches (J_-n = (-1)^n J_n, the
 * q - 1 = -1 product form, the recurrence for J_{q-1}). Continuity with
 * q +- 1e-9: the integer value is the midpoint of its neighbours to O(1e-18)
 * and each neighbour is within 1e-9 |d/dq| of it (the slope from +-1e-4;
 * it is large for J_-n at small x, where the Y_n term of the reflection
 * enters with weight sin(pi nu) ~ pi 1e-9). */
static void assert_continuous(double f0, double fm, double fp, double fm4,
                              double fp4, double scale) {
  double slope = fabs(fp4 - fm4) / 2e-4;
  assert_near(0.5 * (fm + fp), f0, 1e-11 * scale);
  assert_near(fp, f0, 1e-9 * slope * 1.01 + 1e-12 * scale);
  assert_near(fm, f0, 1e-9 * slope * 1.01 + 1e-12 * scale);
}

static void test_integer_orders_are_continuous(void **state) {
  (void)state;
  for (double n = -3; n <= 3; n += 1)
    for (double x = 0.3; x < 20; x *= 2.3) {
      double f[5];
      const double dn[5] = {0, -1e-9, 1e-9, -1e-4, 1e-4};
      for (int i = 0; i < 5; i++)
        assert_int_equal(pf_bessel_jnu(n + dn[i], x, &f[i]), PF_OK);
      assert_continuous(f[0], f[1], f[2], f[3], f[4], fmax(1.0, fabs(f[0])));
    }
  const double qs[] = {1.0, 2.0, 4.0, 16.0};
  const double taus[] = {0.5, 0.9, 3.0, 250.0}; /* series and GSL branches */
  for (size_t a = 0; a < 4; a++)
    for (size_t b = 0; b < 4; b++) {
      double q = qs[a], tau = taus[b], eta = 0.3 * tau, v[5][3];
      const double dq[5] = {0, -1e-9, 1e-9, -1e-4, 1e-4};
      for (int i = 0; i < 5; i++) psi3_at(q + dq[i], 50.0, 0.1, tau, eta, v[i]);
      for (int i = 0; i < 3; i++)
        assert_continuous(v[0][i], v[1][i], v[2][i], v[3][i], v[4][i], psi_scale(v[0]));
    }
  /* q = 0 only from above (q >= 0). */
  for (size_t b = 0; b < 4; b++) {
    double tau = taus[b], eta = 0.3 * tau, v0[3], v1[3], v4[3];
    psi3_at(0.0, 50.0, 0.1, tau, eta, v0);
    psi3_at(1e-9, 50.0, 0.1, tau, eta, v1);
    psi3_at(1e-4, 50.0, 0.1, tau, eta, v4);
    for (int i = 0; i < 3; i++)
      assert_near(v1[i], v0[i], 2e-5 * fabs(v4[i] - v0[i]) + 1e-12 * psi_scale(v0));
  }
}

/* The two branches of pf_eigen_psi3 agree across s = 1: each side is
 * extrapolated linearly in s^2 to s^2 = 1 from s^2 = 1 -+ 1e-6, 1 -+ 2e-6
 * (error O(1e-12 q^2)), and the two limits must coincide. */
static void test_series_and_gsl_branches_agree_at_s_equal_1(void **state) {
  (void)state;
  const double qs[] = {0.0, 0.3, 1.0, 2.25, 4.0, 16.0};
  const double etas[] = {0.0, 0.5, 3.0};
  const double del = 1e-6;
  for (size_t a = 0; a < 6; a++)
    for (size_t b = 0; b < 3; b++) {
      double eta = etas[b], v[4][3];
      const double s2[4] = {1 - del, 1 - 2 * del, 1 + del, 1 + 2 * del};
      for (int i = 0; i < 4; i++)
        psi3_at(qs[a], 20.0, 0.1, sqrt(eta * eta + s2[i]), eta, v[i]);
      for (int i = 0; i < 3; i++) {
        double below = 2 * v[0][i] - v[1][i], above = 2 * v[2][i] - v[3][i];
        assert_near(below, above, 1e-9 * psi_scale(v[0]));
      }
    }
}

/* In the series region, Eq. (29) evaluated directly (e^.. r^{nu/2} J_nu(s),
 * with J_nu from pf_bessel_jnu: GSL, and the reflection for nu < 0) gives
 * the same psi_{q-1}, psi_q, psi_{q+1}. */
static void test_series_region_matches_direct_eq29(void **state) {
  (void)state;
  const double qs[] = {0.3, 0.5, 1.0, 2.25, 4.0};
  for (size_t a = 0; a < 5; a++)
    for (double s = 0.05; s <= 1.0; s += 0.0475) { /* up to s = 1 */
      double q = qs[a], eta = 0.4, tau = sqrt(eta * eta + s * s);
      double eps = 30.0, k = 0.2, v[3];
      psi3_at(q, eps, k, tau, eta, v);
      double r = (tau - eta) / (tau + eta), e = exp((k * eta - tau) / eps);
      for (int i = 0; i < 3; i++) {
        double nu = q - 1 + i, j;
        assert_int_equal(pf_bessel_jnu(nu, s, &j), PF_OK);
        assert_close(v[i], e * pow(r, nu / 2) * j, 1e-11);
      }
    }
}

static void test_psi_is_zero_before_and_at_the_front(void **state) {
  (void)state;
  const double qs[] = {0.0, 0.5, 2.25, 4.0};
  for (size_t a = 0; a < 4; a++) {
    double v[3];
    psi3_at(qs[a], 180.0, 0.087, 99.0, 100.0, v);
    for (int i = 0; i < 3; i++) assert_near(v[i], 0.0, 0);
    psi3_at(qs[a], 180.0, 0.087, 100.0, 100.0, v);
    for (int i = 0; i < 3; i++) assert_near(v[i], 0.0, 0);
    psi3_at(qs[a], 180.0, 0.087, 0.0, 0.0, v);
    for (int i = 0; i < 3; i++) assert_near(v[i], 0.0, 0);
  }
}

/* model-notes §6: just after the front, r^{nu/2} J_nu(s) ~ (tau-eta)^nu /
 * (2^nu Gamma(nu+1)), so psi_q ~ (tau-eta)^q/(2^q Gamma(q+1)) e^{(k eta -
 * tau)/eps}, with relative error O(s^2) (here s^2 ~ 2e-7). Gamma from libm
 * tgamma, independent of GSL. For q >= 1 all three values are finite; for
 * q < 1, psi_{q-1} diverges integrably and follows the same law. */
static void test_near_front_value_is_finite_and_matches_product_law(void **state) {
  (void)state;
  const double qs[] = {0.5, 1.0, 2.25, 4.0, 16.0};
  const double eta = 100.0, eps = 180.57, k = 0.087;
  const double ds[] = {1e-9, 1e-12};
  for (size_t a = 0; a < 5; a++)
    for (size_t b = 0; b < 2; b++) {
      double q = qs[a], tau = eta + ds[b], d = tau - eta, v[3]; /* d exact */
      psi3_at(q, eps, k, tau, eta, v);
      double e = exp((k * eta - tau) / eps);
      for (int i = 0; i < 3; i++) {
        double nu = q - 1 + i;
        assert_true(isfinite(v[i]));
        assert_close(v[i], e * pow(d, nu) / (pow(2, nu) * tgamma(nu + 1)), 1e-5);
      }
    }
}

/* q = 0: psi_{-1} = r^{-1/2} J_{-1}(s) = -r^{-1/2} J_1(s) ~ -(tau+eta)/2
 * just after the front (J_1(s) ~ s/2): finite and nonzero, with no 0*inf;
 * psi_0 ~ e^{(k eta - tau)/eps} there. */
static void test_order_minus_one_at_q0_is_finite_at_the_front(void **state) {
  (void)state;
  double v[3];
  const double tau = 1.0 + 1e-10, eta = 1.0;
  psi3_at(0.0, 10.0, 0.2, tau, eta, v);
  double e = exp((0.2 * eta - tau) / 10.0);
  for (int i = 0; i < 3; i++) assert_true(isfinite(v[i]));
  assert_close(v[0], -e * (tau + eta) / 2, 1e-9);
  assert_close(v[1], e, 1e-9);
}

int main(void) {
  gsl_set_error_handler_off();
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_eq30_matches_central_difference_in_tau),
      cmocka_unit_test(test_eq31_matches_central_difference_in_eta),
      cmocka_unit_test(test_klein_gordon_residual_of_eq27_vanishes),
      cmocka_unit_test(test_klein_gordon_check_detects_a_wrong_equation),
      cmocka_unit_test(test_negative_orders_match_scipy_and_closed_form),
      cmocka_unit_test(test_negative_orders_satisfy_the_wronskian),
      cmocka_unit_test(test_bessel_domain_errors),
      cmocka_unit_test(test_integer_orders_are_continuous),
      cmocka_unit_test(test_series_and_gsl_branches_agree_at_s_equal_1),
      cmocka_unit_test(test_series_region_matches_direct_eq29),
      cmocka_unit_test(test_psi_is_zero_before_and_at_the_front),
      cmocka_unit_test(test_near_front_value_is_finite_and_matches_product_law),
      cmocka_unit_test(test_order_minus_one_at_q0_is_finite_at_the_front),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
