/* bessel.h: Bessel functions of real order for the eigenfunctions of
 * Eq. (29) and the radial profiles of Eqs. (35) and (37). Internal to the
 * library; implemented over GSL's special functions in bessel_gsl.c. */
#ifndef PULSEFIT_BESSEL_H
#define PULSEFIT_BESSEL_H

#include "pulsefit/status.h"

#define PF_PI 3.14159265358979323846

/* J_nu(x) for any real nu and x >= 0. Negative non-integer orders use the
 * reflection J_-nu = cos(pi nu) J_nu - sin(pi nu) Y_nu, negative integers
 * J_-n = (-1)^n J_n (model-notes §6). Returns PF_ERR_DOMAIN when x < 0, or
 * x == 0 with a negative non-integer order (J diverges there). */
enum pf_status pf_bessel_jnu(double nu, double x, double *out);

/* J_nu(x) and J_{nu+1}(x) for nu >= 0 and x > 0: the two calls an
 * eigenfunction evaluation cannot avoid. */
enum pf_status pf_bessel_jnu_pair(double nu, double x, double *j_nu,
                                  double *j_nu1);

/* J_0(x) and J_1(x). */
double pf_bessel_j0(double x);
double pf_bessel_j1(double x);

/* 1/Gamma(x), zero at the poles of Gamma (x = 0, -1, -2, ...). */
double pf_gammainv(double x);

#endif
