/* profile.c: the radial profiles of the vector potential, Eq. (35), and of
 * the axial velocity, Eq. (37). r is the dimensionless radius r~ = r/R_0. */
#include <math.h>

#include "model/bessel.h"
#include "pulsefit/model.h"

/* Eq. (35). */
double pf_profile_alpha(const struct pf_term_derived *d, double n, double kappa,
                        double r) {
  double ra = d->r_a;
  return d->c_r * ((n + 1.0) / (kappa * ra) * pf_bessel_j1(kappa * r) /
                       pf_bessel_j0(kappa * ra) -
                   pow(r / ra, n));
}

/* Eq. (37), which satisfies alpha_z(r~_a) = 0 (Eq. 33, read as
 * alpha_z = alpha' + alpha/r~; model-notes §6). */
double pf_profile_alpha_z(const struct pf_term_derived *d, double n,
                          double kappa, double r) {
  double ra = d->r_a;
  return (n + 1.0) * d->c_r / ra *
         (pf_bessel_j0(kappa * r) / pf_bessel_j0(kappa * ra) - pow(r / ra, n - 1.0));
}
