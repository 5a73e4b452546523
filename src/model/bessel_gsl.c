/* bessel_gsl.c: the GSL special-function adapter. The only file that calls
 * gsl_sf_*; GSL status codes become enum pf_status here. It never touches
 * GSL's error handler (the CLI and test mains switch it off). */
#include <math.h>

#include <gsl/gsl_errno.h>
#include <gsl/gsl_sf_bessel.h>
#include <gsl/gsl_sf_gamma.h>

#include "model/bessel.h"

/* GSL's J_nu for nu >= 0; an underflow is a true zero for our purposes.
 * GSL 2.7 answers EDOM at x = 0, where J_0 = 1 and J_nu = 0 for nu > 0. */
static enum pf_status jnu_nonneg(double nu, double x, double *out) {
  if (x == 0.0) {
    *out = nu == 0.0 ? 1.0 : 0.0;
    return PF_OK;
  }
  gsl_sf_result r;
  int st = gsl_sf_bessel_Jnu_e(nu, x, &r);
  if (st == GSL_SUCCESS || st == GSL_EUNDRFLW) {
    *out = st == GSL_SUCCESS ? r.val : 0.0;
    return PF_OK;
  }
  return PF_ERR_DOMAIN;
}

enum pf_status pf_bessel_jnu(double nu, double x, double *out) {
  if (!(x >= 0.0) || !isfinite(nu)) return PF_ERR_DOMAIN;
  if (nu >= 0.0) return jnu_nonneg(nu, x, out);
  double m = -nu;
  if (m == floor(m)) { /* J_-n = (-1)^n J_n */
    enum pf_status st = jnu_nonneg(m, x, out);
    if (st == PF_OK && fmod(m, 2.0) != 0.0) *out = -*out;
    return st;
  }
  if (x == 0.0) return PF_ERR_DOMAIN;
  double j, y;
  enum pf_status st = jnu_nonneg(m, x, &j);
  if (st != PF_OK) return st;
  gsl_sf_result r;
  int gs = gsl_sf_bessel_Ynu_e(m, x, &r);
  if (gs != GSL_SUCCESS) return PF_ERR_DOMAIN;
  y = r.val;
  *out = cos(PF_PI * m) * j - sin(PF_PI * m) * y;
  return PF_OK;
}

enum pf_status pf_bessel_jnu_pair(double nu, double x, double *j_nu,
                                  double *j_nu1) {
  if (!(nu >= 0.0) || !(x > 0.0)) return PF_ERR_DOMAIN;
  enum pf_status st = jnu_nonneg(nu, x, j_nu);
  if (st != PF_OK) return st;
  return jnu_nonneg(nu + 1.0, x, j_nu1);
}

double pf_bessel_j0(double x) { return gsl_sf_bessel_J0(x); }
double pf_bessel_j1(double x) { return gsl_sf_bessel_J1(x); }

double pf_gammainv(double x) { return gsl_sf_gammainv(x); }
