/* lsq.h: the small linear-algebra and statistics pieces of the fitter,
 * implemented over GSL in lsq_gsl.c (internal). */
#ifndef PULSEFIT_LSQ_H
#define PULSEFIT_LSQ_H

#include <stddef.h>

#include "pulsefit/status.h"

/* Box-bounded linear least squares min ||D z - y|| for a small number L
 * (<= 16) of variables, from its normal equations G z = c (G = D^T D, L x L
 * row-major; c = D^T y): columns scaled to unit norm, Cholesky; a variable
 * that leaves its bounds is fixed at the bound and the rest re-solved
 * (O(L^3) a pass). Variables with free[k] = 0 are held at z[k]. lo/hi may
 * hold -inf/+inf. Returns PF_ERR_DOMAIN when the columns are singular. */
enum pf_status pf_lsq_bounded_normal(const double *G, const double *c, int L, const int *free,
                                     const double *lo, const double *hi, double *z);

/* Levenberg-Marquardt over unconstrained coordinates v (dimension p) of a
 * residual function f(v, r, user) (n residuals), finite-difference
 * Jacobian. Returns PF_OK (converged), PF_ERR_NOCONV (iteration limit) or
 * PF_ERR_DOMAIN; *iters receives the iterations, reason a short text. */
typedef int (*pf_lsq_fn)(const double *v, double *r, void *user);
enum pf_status pf_lsq_lm(pf_lsq_fn f, void *user, size_t n, size_t p, double *v,
                         int maxiter, double xtol, double ftol, int *iters,
                         char *reason, size_t reason_size);

/* The same with the Jacobian from jac(v, J, user) (J n x p, row-major;
 * nonzero return: not available there) instead of finite differences;
 * jac NULL is pf_lsq_lm. */
typedef int (*pf_lsq_jac_fn)(const double *v, double *J, void *user);
enum pf_status pf_lsq_lm_jac(pf_lsq_fn f, pf_lsq_jac_fn jac, void *user, size_t n, size_t p,
                             double *v, int maxiter, double xtol, double ftol, int *iters,
                             char *reason, size_t reason_size);

/* Variable projection's correction of derivative columns: with D_f the
 * columns a of D (n x m, column-major) with use[a] = 1, replaces each
 * column E_i (n x p, column-major) by
 *   E_i - D_f (D_f^T D_f)^-1 (D_f^T E_i + C_i),
 * C_i = C + i ldc (m values; the rows of unused columns are ignored):
 * the projection P_perp E_i of Kaufman's Jacobian and Golub and Pereyra's
 * term D_f^+T (dD_f)^T r. Returns PF_ERR_DOMAIN when D_f is singular. */
enum pf_status pf_lsq_vp_project(const double *D, size_t n, int m, const int *use, double *E,
                                 int p, const double *C, int ldc);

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
