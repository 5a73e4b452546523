/* polish.c: the Levenberg-Marquardt polish of a fit's best starts (GSL,
 * lsq_gsl.c), the P_s sweep between polishes, and the choice of the best
 * candidate (run.h). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fit/lsq.h"
#include "fit/run.h"

/* Polishes y with Levenberg-Marquardt; returns the new sum of squares. */
static double polish(struct run *R, double *y, int maxiter, char *why, size_t why_size,
                     int *ok) {
  int n = R->fp.n_coord, iters = 0;
  size_t rows = R->use_coarse ? R->coarse.n_rows : R->fp.n_rows;
  double v[PF_FIT_MAX_FREE];
  for (int i = 0; i < n; i++) v[i] = Y2V(y[i]);
  enum pf_status st = n > 0 ? pf_lsq_lm_jac(pf_run_lm_residuals, pf_run_lm_jacobian, R, rows, (size_t)n, v,
                                        maxiter, 1e-7, 1e-4, &iters,
                                        why, why_size)
                            : PF_OK;
  if (n == 0) snprintf(why, why_size, "linear only");
  *ok = st == PF_OK;
  if (st == PF_ERR_NOMEM) R->nomem = 1;
  if (st == PF_OK || st == PF_ERR_NOCONV)
    for (int i = 0; i < n; i++) y[i] = V2Y(v[i]);
  double f = pf_run_ssr(y, R);
  if (st == PF_ERR_NOCONV) {
    /* Out of iterations: converged in value if 20 more barely help. */
    char again[48];
    st = pf_lsq_lm_jac(pf_run_lm_residuals, pf_run_lm_jacobian, R, rows, (size_t)n, v, 20, 1e-7, 1e-10, &iters,
                   again, sizeof again);
    if (st == PF_ERR_NOMEM) R->nomem = 1;
    double y2[PF_FIT_MAX_FREE];
    for (int i = 0; i < n; i++) y2[i] = V2Y(v[i]);
    double f2 = pf_run_ssr(y2, R);
    if (f2 <= f) {
      *ok = st == PF_OK || (f - f2) <= 1e-6 * f;
      if (st != PF_OK && *ok) snprintf(why, why_size, "sum of squares stalled (rel. change < 1e-6)");
      memcpy(y, y2, sizeof(double) * (size_t)n);
      f = f2;
    }
  }
  return f;
}

/* One polished candidate. */
struct cand {
  double f;                   /* sum of squares */
  int ok;                     /* LM converged */
  int start;                  /* start it came from */
  double y[PF_FIT_MAX_FREE];  /* point */
  char why[48];               /* LM outcome */
};

static int cmp_cand(const void *a, const void *b) {
  double fa = ((const struct cand *)a)->f, fb = ((const struct cand *)b)->f;
  return (fa > fb) - (fa < fb);
}

/* 1 for the coordinates of P_s's shape (t_s, t0 of Eq. 59): moving them
 * costs no Bessel evaluation, only the basis and the linear solve. */
static int is_ps_shape(const struct fit_problem *fp, int i) {
  const struct fp_coord *c = &fp->coord[i];
  return c->kind == FP_PAPER &&
         (c->param == &fp->p.sol.p[PF_SOL_T_S] || c->param == &fp->p.sol.p[PF_SOL_T0]);
}

/* Sweeps each P_s shape coordinate of y over its whole range (SWEEP_POINTS
 * steps in unit coordinates) with the rest held, and moves y to the best
 * point. The sum of squares is bimodal in t_s: besides the true basin there
 * is one at large t_s with b1 at its bound, where the flow shape is right
 * but P_s is not, and local runs from there stay there. Returns the sum of
 * squares at y (f when no point is better). */
#define SWEEP_POINTS 24
static double sweep_ps(struct run *R, double *y, double f) {
  double u[SWEEP_POINTS + 1];
  for (int k = 0; k <= SWEEP_POINTS; k++) u[k] = (double)k / SWEEP_POINTS;
  for (int i = 0; i < R->fp.n_coord; i++)
    if (is_ps_shape(&R->fp, i)) f = pf_run_scan_coord(R, y, i, u, SWEEP_POINTS + 1, f);
  return f;
}

/* After a polish of candidate c: if a P_s sweep finds a sum of squares
 * lower by SWEEP_GAIN or more (another basin, not the same one polished
 * further), polish again from there and keep what is better. */
#define SWEEP_GAIN 0.02
static void sweep_and_repolish(struct run *R, struct cand *c, int iters) {
  int n = R->fp.n_coord;
  double y[PF_FIT_MAX_FREE];
  memcpy(y, c->y, sizeof(double) * (size_t)n);
  double f = sweep_ps(R, y, c->f);
  if (!(f < (1.0 - SWEEP_GAIN) * c->f)) return;
  int ok;
  char why[48];
  f = polish(R, y, iters, why, sizeof why, &ok);
  if (f < c->f) {
    c->f = f;
    c->ok = ok;
    memcpy(c->y, y, sizeof(double) * (size_t)n);
    snprintf(c->why, sizeof c->why, "%s", why);
  }
}

/* Successive halving over the best local optima: up to polish_count of
 * them get a short LM run (a quarter of polish_maxiter), the best two a
 * full one, and the winner, if still not converged, five times that. */
void pf_run_polish_best(struct run *R, struct start *st, int n_starts, double *y_best,
                        double *f_best, struct pf_fit_result *res) {
  int K = R->opt->polish_count < n_starts ? R->opt->polish_count : n_starts;
  if (!R->final && K > 3) K = 3; /* an intermediate stage only seeds the next */
  if (K < 1) K = 1;
  if (K > 16) K = 16;
  int n = R->fp.n_coord, m = 0;
  struct cand c[16] = {{0}};
  size_t bytes = sizeof(double) * (size_t)n;
  int short_iter = R->opt->polish_maxiter / 4 > 5 ? R->opt->polish_maxiter / 4 : 5;
  R->use_coarse = R->have_coarse; /* the short runs on the coarse samples (one-stage fits) */
  for (int k = 0; k < n_starts && m < K; k++) {
    int same = 0; /* next to an optimum already polished: the same basin */
    for (int e = 0; e < m && !same; e++) {
      double dmax = 0;
      for (int i = 0; i < n; i++) dmax = fmax(dmax, fabs(st[k].y[i] - c[e].y[i]));
      same = dmax < 0.02;
    }
    if (same) continue;
    memcpy(c[m].y, st[k].y, bytes);
    c[m].start = k;
    double f0 = R->use_coarse ? pf_run_ssr(st[k].y, R) : st[k].f;
    c[m].f = polish(R, c[m].y, short_iter, c[m].why, sizeof c[m].why, &c[m].ok);
    if (f0 < c[m].f) { /* LM made it worse (should not): keep the start */
      memcpy(c[m].y, st[k].y, bytes);
      c[m].f = pf_run_ssr(c[m].y, R);
    }
    sweep_and_repolish(R, &c[m], short_iter);
    m++;
  }
  if (R->use_coarse) { /* back to all samples: re-score; the best two get full runs */
    R->use_coarse = 0;
    for (int e = 0; e < m; e++) {
      c[e].f = pf_run_ssr(c[e].y, R);
      c[e].ok = 0;
    }
  }
  qsort(c, (size_t)m, sizeof *c, cmp_cand);
  for (int k = 0; k < m && k < 2; k++)
    if (!c[k].ok) {
      double y[PF_FIT_MAX_FREE];
      memcpy(y, c[k].y, bytes);
      int ok;
      char why[48];
      double f = polish(R, y, R->opt->polish_maxiter, why, sizeof why, &ok);
      if (f <= c[k].f) {
        c[k].f = f;
        c[k].ok = ok;
        memcpy(c[k].y, y, bytes);
        snprintf(c[k].why, sizeof c[k].why, "%s", why);
      }
    }
  if (m > 1) qsort(c, 2, sizeof *c, cmp_cand);
  if (m > 0 && !c[0].ok) {
    double y[PF_FIT_MAX_FREE];
    memcpy(y, c[0].y, bytes);
    int ok;
    char why[48];
    double f = polish(R, y, 5 * R->opt->polish_maxiter, why, sizeof why, &ok);
    if (f <= c[0].f) {
      c[0].f = f;
      c[0].ok = ok;
      memcpy(c[0].y, y, bytes);
      snprintf(c[0].why, sizeof c[0].why, "%s", why);
    }
  }
  *f_best = m > 0 ? c[0].f : INFINITY;
  /* Candidates from distinct starts that ended within 0.1% of the best
   * sum of squares: independent confirmations of the optimum. */
  R->cand_at_best = 0;
  for (int e = 0; e < m; e++) R->cand_at_best += c[e].f <= (1 + 1e-3) * c[0].f;
  if (m > 0) {
    memcpy(y_best, c[0].y, bytes);
    snprintf(res->local_result, sizeof res->local_result, "%s", st[c[0].start].result);
    snprintf(res->polish_result, sizeof res->polish_result, "%s", c[0].why);
  }
  int ok_best = m > 0 && c[0].ok;
  res->status = ok_best ? PF_FIT_OK : PF_FIT_NOT_CONVERGED;
  if (!ok_best)
    snprintf(res->message, sizeof res->message,
             "Levenberg-Marquardt polish did not converge (%s)", res->polish_result);
}

double pf_run_polish_point(struct run *R, double *y, int maxiter) {
  char why[48];
  int ok;
  return polish(R, y, maxiter, why, sizeof why, &ok);
}
