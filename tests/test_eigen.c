/* test_eigen.c: the eigenfunctions psi_q of Eq. (29) and their derivatives
 * (eigen.c), and the real-order Bessel adapter (bessel_gsl.c): Eqs. (30)
 * and (31) against central finite differences, the Klein-Gordon equation
 * (27), negative orders, continuity at integer q, the front, and the switch
 * between the internal series (s <= 1) and GSL (s > 1); the fitter's grid
 * evaluation (Taylor steps of Bessel's equation) against scipy and GSL. */
#include <math.h>
#include <stdio.h>

#include <gsl/gsl_errno.h>

#include "model/bessel.h"
#include "helpers.h"
#include "pulsefit/model.h"

/* A point of the (q, eps, k, tau, eta) space. */
struct pt {
  double q, eps, k, tau, eta;
};

/* Points on both sides of the series/GSL switch at s = sqrt(tau^2-eta^2) = 1
 * (src/model/eigen.c, SERIES_MAX_S), with integer, non-integer and q < 1 orders,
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

/* The grid evaluation pf_eigen_bessel3_grid, at t_j = j/128 s (j = 0..127),
 * against b_i = r^(nu/2) J_nu(s) of scipy.special.jv (scipy 1.10.1,
 * Debian's python3-scipy; J_-1 = -J_1), r = (t-T)/(t+T), s = w sqrt(t^2-T^2)
 * (Eq. 24). The first case is where GSL's J_nu is off by ~1e-9 relative
 * (nu near 15, s from 1.2 to 16); the grid must be within 1e-12 of each
 * order's largest value on the grid (max[], from scipy too). */
struct grid_ref {
  double q, w, T;      /* order, rate (rad/s), front (s) */
  double max[3];       /* max_j |b_i| over the grid */
  int j[4];            /* sample indices checked */
  double b[4][3];      /* b_0..b_2 there */
};
static const struct grid_ref GRID_REFS[] = {
    {14.9721, 15.8442, 0.0537666,
     {0.12687652146273448, 0.10030019649730071, 0.067398102687890815},
     {31, 60, 100, 127},
     {{2.6328688370014281e-09, 2.6644286289553202e-10, 2.5230245639154926e-11},
      {8.0704214025869691e-05, 1.8853370026817276e-05, 4.0962681445920131e-06},
      {0.031726120595181671, 0.015090371119373674, 0.0065140034282448198},
      {0.12687652146273448, 0.10030019649730071, 0.067398102687890815}}},
    {4.0, 20.0, 0.05,
     {0.21895718240075834, 0.19273034127894767, 0.17490384706254314},
     {8, 9, 30, 127},
     {{0.00031423642308422609, 9.8897541548433916e-06, 2.4841220786245456e-07},
      {0.0013135324178679476, 6.7534860441077323e-05, 2.7662706575646443e-06},
      {0.21863985493733101, 0.15017484899693115, 0.069479442091260071},
      {-0.060967471848778286, 0.12364015595655457, 0.10257161236835276}}},
    {2.25, 45.0, 0.0,
     {0.55017870249690448, 0.46722845706185989, 0.42374921460230092},
     {1, 5, 64, 127},
     {{0.099084975524912661, 0.0077739363161303567, 0.00042140932155592574},
      {0.52208527445645636, 0.22969786240703291, 0.065941253305548203},
      {0.10053228587999991, 0.14264706972368449, -0.072002871935263002},
      {-0.056969905656288268, -0.10716369295578784, 0.046169155500114377}}},
    {0.0, 10.0, 0.05,
     {0.77523994968708032, 0.98776950870720237, 0.4500537505056928},
     {7, 10, 50, 127},
     {{-0.5202332753042026, 0.98776950870720237, 0.023294027252426984},
      {-0.61219875132817037, 0.91192087094099805, 0.13438509175496424},
      {0.019315923901192571, -0.40239854010007703, -0.014932168122198513},
      {-0.069494536634317108, -0.24096417020979963, 0.062826395188145756}}},
    {0.5, 30.0, 0.3,
     {1.1329157146184214, 0.18726758788124534, 0.093908322156163085},
     {39, 40, 80, 127},
     {{-0.056157413537413797, 0.18726758788124534, 0.010758434406749715},
      {-1.1329157146184214, 0.091935504221229716, 0.028124021616497349},
      {-0.18855757064792783, -0.10222192554839069, 0.062566284261944258},
      {-0.17425144756956695, -0.012545522348232349, 0.093017839737874905}}},
    {20.0, 50.0, 0.2,
     {0.0023671348002348019, 0.0017286299247328319, 0.0015619080701604149},
     {27, 40, 90, 127},
     {{1.4256183543078417e-28, 1.9622930094685323e-30, 2.570788149200698e-32},
      {4.2391336755809279e-10, 6.5777005690884965e-11, 9.622147712043978e-12},
      {-0.00038657085351363838, 0.0001004484063030008, 0.00030433460010125939},
      {-0.0023671348002348019, -0.00028650262545185009, 0.0013806657922512415}}},
};
#define GRID_N 128

static void test_grid_matches_scipy_to_1e12_of_its_size(void **state) {
  (void)state;
  double t[GRID_N], b[3][GRID_N];
  for (int j = 0; j < GRID_N; j++) t[j] = j / 128.0;
  for (size_t c = 0; c < sizeof GRID_REFS / sizeof GRID_REFS[0]; c++) {
    const struct grid_ref *g = &GRID_REFS[c];
    assert_int_equal(pf_eigen_bessel3_grid(g->q, g->w, g->T, t, GRID_N, b[0], b[1], b[2]), PF_OK);
    for (int i = 0; i < 3; i++) {
      double mx = 0;
      for (int j = 0; j < GRID_N; j++) mx = fmax(mx, fabs(b[i][j]));
      assert_near(mx, g->max[i], 1e-12 * g->max[i]);
      for (int k = 0; k < 4; k++) {
        double got = b[i][g->j[k]], want = g->b[k][i];
        if (!(fabs(got - want) <= 1e-12 * g->max[i]))
          print_error("case %zu order %d j %d: grid %.17g scipy %.17g\n", c, i, g->j[k], got, want);
        assert_near(got, want, 1e-12 * g->max[i]);
      }
    }
  }
}

/* The grid and pf_eigen_bessel3 (GSL per sample) agree on random grids
 * over the fitter's range (q in [0, 20], w in [0.5, 400] rad/s, T in
 * [0, 0.6] s, 128 or 1000 Hz) to GSL's own accuracy, 1e-7 of each order's
 * size (the grid is the more accurate: see the scipy test above). */
static void test_grid_matches_per_sample_evaluation(void **state) {
  (void)state;
  enum { N = 400 };
  static double t[N], g[3][N];
  unsigned long long seed = 12345;
  for (int c = 0; c < 300; c++) {
    seed = seed * 6364136223846793005ULL + 1442695040888963407ULL;
    double u1 = (double)(seed >> 11) / 9007199254740992.0;
    seed = seed * 6364136223846793005ULL + 1442695040888963407ULL;
    double u2 = (double)(seed >> 11) / 9007199254740992.0;
    seed = seed * 6364136223846793005ULL + 1442695040888963407ULL;
    double u3 = (double)(seed >> 11) / 9007199254740992.0;
    double q = c % 7 == 0 ? floor(20.0 * u1) : 20.0 * u1;
    double w = 0.5 * pow(800.0, u2), T = 0.6 * u3, dt = c % 2 ? 1.0 / 128 : 1e-3;
    for (int j = 0; j < N; j++) t[j] = 0.01 + j * dt;
    assert_int_equal(pf_eigen_bessel3_grid(q, w, T, t, N, g[0], g[1], g[2]), PF_OK);
    double mx[3] = {0}, err[3] = {0};
    for (int j = 0; j < N; j++) {
      double v[3];
      assert_int_equal(pf_eigen_bessel3(q, w * t[j], w * T, v), PF_OK);
      for (int i = 0; i < 3; i++) {
        mx[i] = fmax(mx[i], fabs(v[i]));
        err[i] = fmax(err[i], fabs(v[i] - g[i][j]));
      }
    }
    for (int i = 0; i < 3; i++) {
      if (!(err[i] <= 1e-7 * mx[i]))
        print_error("q %g w %g T %g order %d: max diff %.3g of %.3g\n", q, w, T, i, err[i], mx[i]);
      assert_true(err[i] <= 1e-7 * mx[i]);
    }
  }
}

/* Times out of order restart the march; the values stay those of sorted
 * times, and samples at or before the front are zero. */
static void test_grid_accepts_unsorted_times(void **state) {
  (void)state;
  const double t[6] = {0.5, 0.1, 0.9, 0.02, 0.3, 0.3};
  double g[3][6];
  assert_int_equal(pf_eigen_bessel3_grid(4.5, 30.0, 0.05, t, 6, g[0], g[1], g[2]), PF_OK);
  for (int j = 0; j < 6; j++) {
    double v[3];
    assert_int_equal(pf_eigen_bessel3(4.5, 30.0 * t[j], 30.0 * 0.05, v), PF_OK);
    for (int i = 0; i < 3; i++) assert_near(g[i][j], v[i], 1e-7 * fmax(fabs(v[i]), 1e-3));
  }
  for (int i = 0; i < 3; i++) assert_true(g[i][3] == 0.0);
  assert_int_equal(pf_eigen_bessel3_grid(-0.5, 30.0, 0.05, t, 6, g[0], g[1], g[2]),
                   PF_ERR_DOMAIN);
}

/* pf_eigen_bessel3_grid_lanes gives each lane the very doubles of its own
 * pf_eigen_bessel3_grid (the fitter's cache of several terms relies on it:
 * a fit is chaotic in the last digits): every pair and triple of the scipy
 * cases above, on a sorted and on an unsorted grid (restarts), and a lane
 * with q < 0 fails alone (PF_ERR_DOMAIN, its ok 0) while the others are
 * still filled. */
static void test_grid_lanes_equal_single_grids(void **state) {
  (void)state;
  enum { N = 96 };
  static double t[N], one[3][3][N], many[3][3][N];
  const size_t nc = sizeof GRID_REFS / sizeof GRID_REFS[0];
  for (int pass = 0; pass < 2; pass++) {
    for (int j = 0; j < N; j++) t[j] = pass == 0 ? j / 128.0 : fmod(0.37 * j, 0.75);
    for (size_t a = 0; a < nc; a++)
      for (size_t b = a + 1; b < nc; b++)
        for (size_t c = b; c <= nc; c++) { /* c == b: a pair; c == nc: triple with q < 0 */
          size_t pick[3] = {a, b, c};
          int L = c == b ? 2 : 3, ok[3] = {-1, -1, -1};
          double q[3], w[3], T[3];
          double *b0[3], *b1[3], *b2[3];
          for (int l = 0; l < L; l++) {
            const struct grid_ref *g = &GRID_REFS[pick[l] < nc ? pick[l] : 0];
            q[l] = pick[l] < nc ? g->q : -0.5;
            w[l] = g->w;
            T[l] = g->T;
            b0[l] = many[l][0];
            b1[l] = many[l][1];
            b2[l] = many[l][2];
            if (pick[l] < nc)
              assert_int_equal(pf_eigen_bessel3_grid(q[l], w[l], T[l], t, N, one[l][0],
                                                     one[l][1], one[l][2]), PF_OK);
          }
          enum pf_status st = pf_eigen_bessel3_grid_lanes(L, q, w, T, t, N, b0, b1, b2, ok);
          assert_int_equal(st, c == nc ? PF_ERR_DOMAIN : PF_OK);
          for (int l = 0; l < L; l++) {
            assert_int_equal(ok[l], pick[l] < nc);
            if (pick[l] < nc)
              assert_memory_equal(many[l], one[l], sizeof one[l]);
          }
        }
  }
  double q1 = 1.0, w1 = 1.0, T1 = 0.0, *p = many[0][0];
  assert_int_equal(pf_eigen_bessel3_grid_lanes(0, &q1, &w1, &T1, t, N, &p, &p, &p, NULL),
                   PF_ERR_INVALID);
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
      cmocka_unit_test(test_grid_lanes_equal_single_grids),
      cmocka_unit_test(test_integer_orders_are_continuous),
      cmocka_unit_test(test_series_and_gsl_branches_agree_at_s_equal_1),
      cmocka_unit_test(test_series_region_matches_direct_eq29),
      cmocka_unit_test(test_psi_is_zero_before_and_at_the_front),
      cmocka_unit_test(test_near_front_value_is_finite_and_matches_product_law),
      cmocka_unit_test(test_order_minus_one_at_q0_is_finite_at_the_front),
      cmocka_unit_test(test_grid_matches_scipy_to_1e12_of_its_size),
      cmocka_unit_test(test_grid_matches_per_sample_evaluation),
      cmocka_unit_test(test_grid_accepts_unsorted_times),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
