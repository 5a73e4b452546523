/* eigen.c: the eigenfunctions psi_q of Eq. (29) and their derivatives,
 * Eqs. (30) and (31), for real q >= 0 (so orders q-1 >= -1 appear). */
#include <math.h>

#include "bessel.h"
#include "pulsefit/model.h"

/* Below this Bessel argument s = sqrt(tau^2 - eta^2) the product form is
 * summed instead of calling GSL: it has no 0*inf at the front and its
 * series converges to full precision in a dozen terms for s <= 1. */
#define SERIES_MAX_S 1.0
#define SERIES_MAX_TERMS 60

/* G_nu(s) = sum_m (-s^2/4)^m / (m! Gamma(m+nu+1)) = J_nu(s) / (s/2)^nu,
 * an entire function of s for every real nu. */
static double bessel_reduced_series(double nu, double s) {
  double x = -0.25 * s * s, sum = 0.0;
  if (nu > -1.0) {
    /* term_m = term_{m-1} x / (m (m + nu)): one 1/Gamma for the series. */
    double term = pf_gammainv(nu + 1.0);
    for (int m = 0; m < SERIES_MAX_TERMS; m++) {
      if (m > 0) term *= x / (m * (m + nu));
      sum += term;
      if (m >= 2 && fabs(term) <= 1e-17 * fabs(sum)) break;
    }
    return sum;
  }
  double pw = 1.0; /* nu <= -1: 1/Gamma vanishes at the poles, term by term */
  for (int m = 0; m < SERIES_MAX_TERMS; m++) {
    double term = pw * pf_gammainv(m + nu + 1.0);
    sum += term;
    if (m >= 2 && fabs(term) <= 1e-17 * fabs(sum)) break;
    pw *= x / (m + 1);
  }
  return sum;
}

/* Eq. (29) near the front: with J_nu(s) = (s/2)^nu G_nu(s) and
 * s^2 = (tau-eta)(tau+eta), r^(nu/2) J_nu(s) = (tau-eta)^nu 2^-nu G_nu(s).
 * For the negative integer nu = -1 (q = 0), J_-1 = -J_1 gives instead
 * r^(-1/2) J_-1(s) = -((tau+eta)/2) G_1(s). */
static double psi_product_form(double nu, double d, double sum, double s,
                               double e) {
  if (nu == -1.0) return -e * 0.5 * sum * bessel_reduced_series(1.0, s);
  return e * pow(0.5 * d, nu) * bessel_reduced_series(nu, s);
}

enum pf_status pf_eigen_bessel3(double q, double tau, double eta, double b[3]) {
  b[0] = b[1] = b[2] = 0.0;
  double d = tau - eta;
  if (!(d > 0.0)) return PF_OK; /* before the front, Eq. (29) with tau >= eta */
  double sum = tau + eta;
  double s = sqrt(d * sum);
  if (s <= SERIES_MAX_S) {
    for (int i = 0; i < 3; i++) b[i] = psi_product_form(q - 1.0 + i, d, sum, s, 1.0);
    return PF_OK;
  }
  /* Two GSL calls; J_{q-1} by the downward recurrence
   * J_{q-1} = (2q/s) J_q - J_{q+1}, stable in both regimes. */
  double jq, jq1;
  enum pf_status st = pf_bessel_jnu_pair(q, s, &jq, &jq1);
  if (st != PF_OK) return st;
  double jqm1 = (2.0 * q / s) * jq - jq1;
  double log_r = log(d) - log(sum); /* r = (tau-eta)/(tau+eta) */
  double base = exp(0.5 * q * log_r); /* r^(q/2) */
  double sr = exp(0.5 * log_r);       /* r^(1/2) */
  b[0] = base / sr * jqm1;
  b[1] = base * jq;
  b[2] = base * sr * jq1;
  return PF_OK;
}

enum pf_status pf_eigen_psi3(double q, double eps, double k, double tau,
                             double eta, double psi[3]) {
  enum pf_status st = pf_eigen_bessel3(q, tau, eta, psi);
  if (st != PF_OK || !(tau > eta)) return st;
  double e = exp((k * eta - tau) / eps); /* the exponential of Eq. (29) */
  for (int i = 0; i < 3; i++) psi[i] *= e;
  return PF_OK;
}

/* Eq. (30). */
double pf_eigen_dtau(const double psi3[3], double eps) {
  return 0.5 * (psi3[0] - psi3[2] - 2.0 / eps * psi3[1]);
}

/* Eq. (31). */
double pf_eigen_minus_deta(const double psi3[3], double eps, double k) {
  return 0.5 * (psi3[0] + psi3[2] - 2.0 * k / eps * psi3[1]);
}
