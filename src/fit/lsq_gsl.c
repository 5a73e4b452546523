/* lsq_gsl.c: the GSL linear-algebra, nonlinear least-squares and
 * distribution adapter of the fitter (gsl_linalg, gsl_multifit_nlinear,
 * gsl_cdf). GSL status codes become enum pf_status here. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <gsl/gsl_blas.h>
#include <gsl/gsl_cdf.h>
#include <gsl/gsl_errno.h>
#include <gsl/gsl_linalg.h>
#include <gsl/gsl_multifit_nlinear.h>

#include "fit/lsq.h"

#define LSQ_MAX_M 16

enum pf_status pf_lsq_vp_project(const double *D, size_t n, int m, const int *use, double *E,
                                 int p, const double *C, int ldc) {
  if (m > LSQ_MAX_M) return PF_ERR_INTERNAL;
  int idx[LSQ_MAX_M], f = 0;
  for (int a = 0; a < m; a++)
    if (use[a]) idx[f++] = a;
  if (f == 0) return PF_OK;
  double G[LSQ_MAX_M * LSQ_MAX_M], sc[LSQ_MAX_M], b[LSQ_MAX_M];
  for (int a = 0; a < f; a++) { /* columns scaled to unit norm */
    const double *ca = D + (size_t)idx[a] * n;
    double nn = 0;
    for (size_t i = 0; i < n; i++) nn += ca[i] * ca[i];
    if (!(nn > 0)) return PF_ERR_DOMAIN;
    sc[a] = 1.0 / sqrt(nn);
  }
  for (int a = 0; a < f; a++)
    for (int c = 0; c <= a; c++) {
      const double *ca = D + (size_t)idx[a] * n, *cc = D + (size_t)idx[c] * n;
      double v = 0;
      for (size_t i = 0; i < n; i++) v += ca[i] * cc[i];
      G[a * f + c] = G[c * f + a] = v * sc[a] * sc[c];
    }
  gsl_matrix_view Gm = gsl_matrix_view_array(G, (size_t)f, (size_t)f);
  if (gsl_linalg_cholesky_decomp1(&Gm.matrix) != GSL_SUCCESS) return PF_ERR_DOMAIN;
  gsl_vector_view bv = gsl_vector_view_array(b, (size_t)f);
  for (int k = 0; k < p; k++) {
    double *e = E + (size_t)k * n;
    const double *ck = C + (size_t)k * (size_t)ldc;
    for (int a = 0; a < f; a++) {
      const double *ca = D + (size_t)idx[a] * n;
      double v = ck[idx[a]];
      for (size_t i = 0; i < n; i++) v += ca[i] * e[i];
      b[a] = v * sc[a];
    }
    if (gsl_linalg_cholesky_svx(&Gm.matrix, &bv.vector) != GSL_SUCCESS) return PF_ERR_DOMAIN;
    for (int a = 0; a < f; a++) {
      const double *ca = D + (size_t)idx[a] * n;
      double z = b[a] * sc[a];
      for (size_t i = 0; i < n; i++) e[i] -= ca[i] * z;
    }
  }
  return PF_OK;
}

/* Solves the variables with cur[k] = 1 of G z = c, the others held:
 * columns scaled to unit norm, Cholesky. */
static enum pf_status normal_subset(const double *G, const double *c, int L, const int *cur,
                                    double *z) {
  int idx[LSQ_MAX_M], f = 0;
  for (int k = 0; k < L; k++)
    if (cur[k]) idx[f++] = k;
  if (f == 0) return PF_OK;
  double A[LSQ_MAX_M * LSQ_MAX_M], b[LSQ_MAX_M], sc[LSQ_MAX_M];
  for (int a = 0; a < f; a++) { /* columns scaled to unit norm */
    double g = G[idx[a] * L + idx[a]];
    if (!(g > 0)) return PF_ERR_DOMAIN;
    sc[a] = 1.0 / sqrt(g);
  }
  for (int a = 0; a < f; a++) {
    double v = c[idx[a]];
    for (int k = 0; k < L; k++)
      if (!cur[k]) v -= G[idx[a] * L + k] * z[k];
    b[a] = v * sc[a];
    for (int e = 0; e < f; e++) A[a * f + e] = G[idx[a] * L + idx[e]] * sc[a] * sc[e];
  }
  gsl_matrix_view Am = gsl_matrix_view_array(A, (size_t)f, (size_t)f);
  gsl_vector_view bv = gsl_vector_view_array(b, (size_t)f);
  if (gsl_linalg_cholesky_decomp1(&Am.matrix) != GSL_SUCCESS) return PF_ERR_DOMAIN;
  if (gsl_linalg_cholesky_svx(&Am.matrix, &bv.vector) != GSL_SUCCESS) return PF_ERR_DOMAIN;
  for (int a = 0; a < f; a++) z[idx[a]] = b[a] * sc[a];
  return PF_OK;
}

enum pf_status pf_lsq_bounded_normal(const double *G, const double *c, int L, const int *free,
                                     const double *lo, const double *hi, double *z) {
  if (L > LSQ_MAX_M) return PF_ERR_INTERNAL;
  int cur[LSQ_MAX_M] = {0};
  for (int k = 0; k < L; k++) cur[k] = free[k] != 0;
  for (int pass = 0; pass <= L; pass++) {
    enum pf_status st = normal_subset(G, c, L, cur, z);
    if (st != PF_OK) return st;
    int worst = -1;
    double wv = 0;
    for (int k = 0; k < L; k++) {
      if (!cur[k]) continue;
      double v = z[k] < lo[k] ? lo[k] - z[k] : z[k] > hi[k] ? z[k] - hi[k] : 0;
      double scale = fmax(fabs(z[k]), 1e-300);
      if (v / scale > wv) { wv = v / scale; worst = k; }
    }
    if (worst < 0) return PF_OK;
    z[worst] = z[worst] < lo[worst] ? lo[worst] : hi[worst];
    cur[worst] = 0;
  }
  return PF_OK;
}

/* User data of the GSL callback. */
struct lm_user {
  pf_lsq_fn f;   /* residual function */
  pf_lsq_jac_fn jac; /* its Jacobian, or NULL */
  void *user;    /* its data */
  double *x, *r; /* contiguous copies of x (p) and r (n) */
  double *J;     /* n x p, row-major (jac only) */
};

/* GSL passes strided views (a column of J in the finite-difference
 * Jacobian), so x and r go through contiguous buffers. */
static int lm_f(const gsl_vector *x, void *params, gsl_vector *r) {
  struct lm_user *u = params;
  for (size_t i = 0; i < x->size; i++) u->x[i] = gsl_vector_get(x, i);
  int bad = u->f(u->x, u->r, u->user) != 0;
  for (size_t i = 0; i < r->size; i++) gsl_vector_set(r, i, u->r[i]);
  return bad ? GSL_EDOM : GSL_SUCCESS;
}

/* The Jacobian through u->J (GSL's matrix may have a row stride). */
static int lm_df(const gsl_vector *x, void *params, gsl_matrix *J) {
  struct lm_user *u = params;
  for (size_t i = 0; i < x->size; i++) u->x[i] = gsl_vector_get(x, i);
  if (u->jac(u->x, u->J, u->user) != 0) return GSL_EDOM;
  for (size_t i = 0; i < J->size1; i++)
    memcpy(J->data + i * J->tda, u->J + i * J->size2, J->size2 * sizeof(double));
  return GSL_SUCCESS;
}

/* Squared norm of the workspace's residual vector. */
static double cost(gsl_multifit_nlinear_workspace *w) {
  double r;
  gsl_blas_ddot(gsl_multifit_nlinear_residual(w), gsl_multifit_nlinear_residual(w), &r);
  return r;
}

enum pf_status pf_lsq_lm(pf_lsq_fn f, void *user, size_t n, size_t p, double *v,
                         int maxiter, double xtol, double ftol, int *iters,
                         char *reason, size_t reason_size) {
  return pf_lsq_lm_jac(f, NULL, user, n, p, v, maxiter, xtol, ftol, iters, reason, reason_size);
}

enum pf_status pf_lsq_lm_jac(pf_lsq_fn f, pf_lsq_jac_fn jac, void *user, size_t n, size_t p,
                             double *v, int maxiter, double xtol, double ftol, int *iters,
                             char *reason, size_t reason_size) {
  if (n < p) { /* GSL cannot fit fewer rows than parameters (its alloc fails) */
    snprintf(reason, reason_size, "fewer residuals (%zu) than parameters (%zu)", n, p);
    return PF_ERR_INVALID;
  }
  struct lm_user u = {f, jac, user, malloc(p * sizeof(double)), malloc(n * sizeof(double)),
                      jac ? malloc(n * p * sizeof(double)) : NULL};
  gsl_multifit_nlinear_parameters prm = gsl_multifit_nlinear_default_parameters();
  prm.trs = gsl_multifit_nlinear_trs_lm;
  prm.h_df = 1e-7;
  gsl_multifit_nlinear_workspace *w =
      u.x && u.r && (u.J || !jac) ? gsl_multifit_nlinear_alloc(gsl_multifit_nlinear_trust, &prm, n, p)
                                  : NULL;
  if (w == NULL) {
    free(u.x);
    free(u.r);
    free(u.J);
    return PF_ERR_NOMEM;
  }
  gsl_multifit_nlinear_fdf fdf = {lm_f, jac ? lm_df : NULL, NULL, n, p, &u, 0, 0, 0};
  gsl_vector_view xv = gsl_vector_view_array(v, p);
  int info = 0, st = gsl_multifit_nlinear_init(&xv.vector, &fdf, w), it = 0;
  double ring[10];
  const char *why = "iteration limit";
  double best = st == GSL_SUCCESS ? cost(w) : INFINITY;
  /* Iterate by hand: GSL's tests, plus a stop when the sum of squares has
   * fallen by less than a relative ftol over the last 10 iterations (a
   * flat valley, where LM crawls). */
  while (st == GSL_SUCCESS && it < maxiter) {
    st = gsl_multifit_nlinear_iterate(w);
    it++;
    if (st == GSL_ENOPROG) { why = "no further progress"; st = GSL_SUCCESS; break; }
    if (st != GSL_SUCCESS) break;
    if (gsl_multifit_nlinear_test(xtol, 1e-7, ftol, &info, w) == GSL_SUCCESS) {
      why = info == 1 ? "small step" : "small gradient";
      break;
    }
    best = fmin(best, cost(w));
    ring[it % 10] = best;
    if (it >= 10 && ring[(it + 1) % 10] - best <= ftol * best) {
      why = "sum of squares stalled";
      break;
    }
  }
  if (st == GSL_SUCCESS && it >= maxiter && strcmp(why, "iteration limit") == 0) st = GSL_EMAXITER;
  *iters = it;
  if (st == GSL_SUCCESS || st == GSL_EMAXITER)
    memcpy(v, gsl_multifit_nlinear_position(w)->data, p * sizeof *v);
  snprintf(reason, reason_size, "%s", st == GSL_SUCCESS || st == GSL_EMAXITER ? why : gsl_strerror(st));
  gsl_multifit_nlinear_free(w);
  free(u.x);
  free(u.r);
  free(u.J);
  if (st == GSL_SUCCESS) return PF_OK;
  if (st == GSL_EMAXITER) return PF_ERR_NOCONV;
  return PF_ERR_DOMAIN;
}

enum pf_status pf_lsq_covariance(const double *J, size_t n, size_t p, double s2,
                                 double rcond, double *cov, int *degenerate,
                                 double *cond) {
  if (n < p || p == 0) return PF_ERR_INVALID;
  /* One block and views on it: GSL 2.7's gsl_matrix_alloc leaks the
   * matrix struct when allocating its data fails (test_alloc_failure). */
  double *mem = malloc(sizeof(double) * (n * p + p * p + 2 * p));
  if (mem == NULL) return PF_ERR_NOMEM;
  gsl_matrix_view Av = gsl_matrix_view_array(mem, n, p);
  gsl_matrix_view Vv = gsl_matrix_view_array(mem + n * p, p, p);
  gsl_vector_view Sv = gsl_vector_view_array(mem + n * p + p * p, p);
  gsl_vector_view scv = gsl_vector_view_array(mem + n * p + p * p + p, p);
  gsl_matrix *A = &Av.matrix, *V = &Vv.matrix;
  gsl_vector *S = &Sv.vector, *scale = &scv.vector;
  enum pf_status st = PF_OK;
  for (size_t j = 0; j < p; j++) {
    double nn = 0;
    for (size_t i = 0; i < n; i++) nn += J[i * p + j] * J[i * p + j];
    double s = nn > 0 ? 1.0 / sqrt(nn) : 1.0;
    gsl_vector_set(scale, j, s);
    for (size_t i = 0; i < n; i++) gsl_matrix_set(A, i, j, J[i * p + j] * s);
  }
  /* One-sided Jacobi, not gsl_linalg_SV_decomp: it allocates nothing,
   * while GSL 2.7's bidiagonalisation allocates a workspace it does not
   * check (a segfault when that malloc fails: test_alloc_failure). */
  if (gsl_linalg_SV_decomp_jacobi(A, V, S) != GSL_SUCCESS) st = PF_ERR_DOMAIN;
  if (st == PF_OK) {
    double smax = gsl_vector_max(S), smin = gsl_vector_min(S);
    *cond = smin > 0 ? smax / smin : INFINITY;
    memset(cov, 0, p * p * sizeof *cov);
    memset(degenerate, 0, p * sizeof *degenerate);
    for (size_t k = 0; k < p; k++) {
      double sk = gsl_vector_get(S, k);
      if (!(sk > rcond * smax)) {
        for (size_t j = 0; j < p; j++)
          if (fabs(gsl_matrix_get(V, j, k)) > 0.3) degenerate[j] = 1;
        continue;
      }
      for (size_t a = 0; a < p; a++)
        for (size_t b = 0; b < p; b++)
          cov[a * p + b] += gsl_matrix_get(V, a, k) * gsl_matrix_get(V, b, k) / (sk * sk);
    }
    for (size_t a = 0; a < p; a++)
      for (size_t b = 0; b < p; b++)
        cov[a * p + b] *= s2 * gsl_vector_get(scale, a) * gsl_vector_get(scale, b);
  }
  free(mem);
  return st;
}

double pf_lsq_t_quantile(double prob, double dof) {
  return dof > 0 ? gsl_cdf_tdist_Pinv(prob, dof) : NAN;
}

double pf_lsq_f1_quantile(double prob, double dof) {
  return dof > 0 ? gsl_cdf_fdist_Pinv(prob, 1.0, dof) : NAN;
}
