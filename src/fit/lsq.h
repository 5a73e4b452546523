/* lsq.h: the small linear-algebra and statistics pieces of the fitter,
 * implemented over GSL in lsq_gsl.c (internal). */
#ifndef PULSEFIT_LSQ_H
#define PULSEFIT_LSQ_H

#include <stddef.h>

#include "pulsefit/status.h"

/* Box-bounded linear least squares min ||D z - y|| for a small m (<= 16):
 * D is n x m column-major. Unconstrained normal equations (columns scaled
 * to unit norm, Cholesky); a variable that leaves its bounds is fixed at
 * the bound and the rest re-solved. lo/hi may hold -inf/+inf.
 * Returns PF_ERR_DOMAIN when the columns are singular. */
enum pf_status pf_lsq_bounded(const double *D, const double *y, size_t n,
                              int m, const double *lo, const double *hi,
                              double *z);

/* Levenberg-Marquardt over unconstrained coordinates v (dimension p) of a
 * residual function f(v, r, user) (n residuals), finite-difference
 * Jacobian. Returns PF_OK (converged), PF_ERR_NOCONV (iteration limit) or
 * PF_ERR_DOMAIN; *iters receives the iterations, reason a short text. */
typedef int (*pf_lsq_fn)(const double *v, double *r, void *user);
enum pf_status pf_lsq_lm(pf_lsq_fn f, void *user, size_t n, size_t p, double *v,
                         int maxiter, double xtol, double ftol, int *iters,
                         char *reason, size_t reason_size);

/* Covariance of least squares from the Jacobian J (n x p, row-major):
 * cov = s2 (J^T J)^-1 through the SVD of the column-scaled J. Directions
 * with singular value below rcond * max are dropped and their parameters
 * flagged in degenerate[] (1 = part of a flat direction, weight > 0.3).
 * cond receives the condition number. cov is p x p row-major. */
enum pf_status pf_lsq_covariance(const double *J, size_t n, size_t p, double s2,
                                 double rcond, double *cov, int *degenerate,
                                 double *cond);

/* Quantiles: Student t with dof degrees of freedom, and F(1, dof). */
double pf_lsq_t_quantile(double prob, double dof);
double pf_lsq_f1_quantile(double prob, double dof);

#endif
