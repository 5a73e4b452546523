/* profile.c: the profile-likelihood 95% interval of the free u_c, a
 * linear parameter of the variable projection (run.h). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fit/lsq.h"
#include "fit/run.h"
#include "fit/profile_global.h"

/* Sum of squares with linear parameter l held at v and the nonlinear
 * coordinates re-minimised from y by a short LM run (PROFILE_ITER
 * iterations, no retry: a profile point needs the sum of squares to about
 * 1%, not a converged point); y gets the new point. */
#define PROFILE_ITER 15
static double ssr_with_linear(struct run *R, struct fp_linear *l, double v, double *y) {
  double keep = l->param->value, w[PF_FIT_MAX_FREE];
  int n = R->fp.n_coord, iters = 0;
  l->free = 0;
  l->param->value = v;
  for (int i = 0; i < n; i++) w[i] = Y2V(y[i]);
  char why[64];
  enum pf_status st = n > 0 ? pf_lsq_lm_jac(pf_run_lm_residuals, pf_run_lm_jacobian, R, R->fp.n_rows, (size_t)n, w, PROFILE_ITER,
                                        1e-7, 1e-4, &iters, why, sizeof why)
                            : PF_OK;
  if (st == PF_ERR_NOMEM) R->nomem = 1;
  if (st == PF_OK || st == PF_ERR_NOCONV)
    for (int i = 0; i < n; i++) y[i] = V2Y(w[i]);
  double f = pf_run_ssr(y, R);
  l->free = 1;
  l->param->value = keep;
  return f;
}

/* One end of the profile-likelihood interval of linear parameter l: the
 * distance d from v0 (direction dir = +-1) where the profile sum of squares
 * reaches thr. The signed root z(d) = sqrt(SSR(d) - ssr0) is linear in d
 * for a quadratic sum of squares, so the search starts at the Wald end d1
 * and steps by secant / regula falsi on z until z is within 2% of its
 * target or the bracket is 1% wide (the inner polishes are short, so z is
 * known to about that), at most PROFILE_STEPS polishes. Each polish starts
 * from the point of the farthest d found inside. Returns the bound when the
 * profile stays below thr up to it, NaN when it cannot be bracketed. */
#define PROFILE_STEPS 6
static double profile_end(struct run *R, struct fp_linear *l, double v0, double d1,
                          double dir, double ssr0, double thr, const double *y0) {
  double zt = sqrt(thr - ssr0), bound = dir > 0 ? l->hi : l->lo, dmax = fabs(bound - v0);
  double d_in = 0, z_in = 0, d_out = NAN, z_out = NAN, d = fmin(d1, dmax);
  if (!(dmax > 0)) return bound; /* at the bound already */
  double y_in[PF_FIT_MAX_FREE], y[PF_FIT_MAX_FREE];
  size_t bytes = sizeof(double) * (size_t)R->fp.n_coord;
  memcpy(y_in, y0, bytes);
  for (int it = 0; it < PROFILE_STEPS && d > 0; it++) {
    memcpy(y, y_in, bytes);
    double f = ssr_with_linear(R, l, v0 + dir * d, y);
    if (!(f < 1e29)) { /* infeasible there: the end lies before */
      d_out = d;
      z_out = INFINITY;
    } else {
      double z = sqrt(fmax(f - ssr0, 0.0));
      if (fabs(z - zt) <= 0.02 * zt) return v0 + dir * d;
      if (z < zt) {
        if (d >= dmax) return bound;
        d_in = d;
        z_in = z;
        memcpy(y_in, y, bytes);
      } else {
        d_out = d;
        z_out = z;
      }
    }
    double next;
    if (isnan(d_out)) /* not bracketed: extrapolate z linearly, at most x4 */
      next = z_in > 0 ? fmin(d_in * zt / z_in, 4 * d_in) : 4 * d_in;
    else if (isfinite(z_out)) /* regula falsi, kept off the bracket ends */
      next = d_in + (d_out - d_in) * (zt - z_in) / (z_out - z_in);
    else
      next = 0.5 * (d_in + d_out);
    double gap = isnan(d_out) ? 0 : d_out - d_in;
    if (gap > 0 && gap <= 0.01 * d_out) break;
    if (gap > 0) next = fmin(fmax(next, d_in + 0.05 * gap), d_out - 0.05 * gap);
    d = fmin(next, dmax);
  }
  return isnan(d_out) ? NAN : v0 + dir * 0.5 * (d_in + d_out);
}

/* The reported free parameter for linear parameter l, or NULL. */
static struct pf_fit_param *linear_entry(struct run *R, struct pf_fit_result *res,
                                         const struct fp_linear *l) {
  char q[PF_NAME_MAX + 16];
  int site = l->kind == FL_UC ? R->fp.data[l->data].site : R->fp.data[0].site;
  snprintf(q, sizeof q, "%s.%s", R->fp.p.site[site].name, l->kind == FL_UC ? "u_c" : "P_ref");
  for (int i = 0; i < res->n_free; i++)
    if (strcmp(res->param[i].qname, q) == 0) return &res->param[i];
  return NULL;
}

/* Profile-likelihood 95% intervals of the free u_c (the clinical index):
 * where the sum of squares, re-minimised over everything else, rises to
 * SSR_min (1 + F(0.95; 1, dof)/dof). The code serves any linear parameter;
 * P_ref's was measured (recovery study, docs/fitting.md) to cover no better
 * than its Wald interval, so it is not computed. */
void pf_run_profile_linear(struct run *R, struct pf_fit_result *res, const double *y,
                           double ssr) {
  if (res->dof <= 0) return;
  double F = pf_lsq_f1_quantile(0.95, res->dof), thr = ssr * (1.0 + F / res->dof);
  for (int k = 0; k < R->fp.n_lin; k++) {
    struct fp_linear *l = &R->fp.lin[k];
    if (l->kind != FL_UC || !l->free) continue;
    struct pf_fit_param *e = linear_entry(R, res, l);
    if (e == NULL) continue;
    double v0 = l->value, se = e->stderr_;
    double d1 = isfinite(se) && se > 0 ? sqrt(F) * se : fmax(1e-3, 0.05 * fabs(v0));
    e->profile_lo = profile_end(R, l, v0, d1, -1, ssr, thr, y);
    e->profile_hi = profile_end(R, l, v0, d1, +1, ssr, thr, y);
    if (l->kind == FL_UC) {
      res->site[l->data].u_c_profile_lo = e->profile_lo;
      res->site[l->data].u_c_profile_hi = e->profile_hi;
    }
  }
  pf_run_ssr(y, R); /* leave the problem at the optimum */
}

/* The local profile's set: its one interval, and the verdict from it (an
 * end at a bound touches it; an end that could not be bracketed leaves
 * the set empty). */
static void local_set(struct pf_fit_site *site, const struct fp_linear *l) {
  site->u_c_profile_mode = PF_FIT_PROFILE_LOCAL;
  if (isnan(site->u_c_profile_lo) || isnan(site->u_c_profile_hi)) return;
  site->u_c_n_sets = 1;
  site->u_c_set[0][0] = site->u_c_profile_lo;
  site->u_c_set[0][1] = site->u_c_profile_hi;
  double tol = 1e-9 * (l->hi - l->lo);
  site->u_c_set_touches_lo = site->u_c_profile_lo <= l->lo + tol;
  site->u_c_set_touches_hi = site->u_c_profile_hi >= l->hi - tol;
  site->u_c_ident = pf_pg_verdict((const double(*)[2])site->u_c_set, 1, l->value,
                               site->u_c_set_touches_lo, site->u_c_set_touches_hi);
}

/* Up to MAX_SEEDS distinct start points of the search (sorted best first)
 * into seeds (PF_FIT_MAX_FREE apart); returns how many. */
#define MAX_SEEDS 6
static int distinct_seeds(const struct run *R, const struct start *st, int n_starts,
                          double *seeds) {
  int m = 0, n = R->fp.n_coord;
  for (int k = 0; k < n_starts && m < MAX_SEEDS; k++) {
    if (!(st[k].f < 1e29)) continue;
    int same = 0;
    for (int j = 0; j < m && !same; j++) {
      double dmax = 0;
      for (int i = 0; i < n; i++) dmax = fmax(dmax, fabs(st[k].y[i] - seeds[j * PF_FIT_MAX_FREE + i]));
      same = dmax < 0.02;
    }
    if (!same) memcpy(seeds + (size_t)m++ * PF_FIT_MAX_FREE, st[k].y, sizeof(double) * (size_t)n);
  }
  return m;
}

enum pf_status pf_run_profile_u_c(struct run *R, struct pf_fit_result *res, const double *y,
                                  double ssr, const struct start *st, int n_starts,
                                  struct pg_outcome *better) {
  better->found_lower = 0;
  if (R->opt->profile_u_c == PF_FIT_PROFILE_LOCAL) {
    pf_run_profile_linear(R, res, y, ssr);
    for (int k = 0; k < R->fp.n_lin; k++)
      if (R->fp.lin[k].kind == FL_UC && R->fp.lin[k].free)
        local_set(&res->site[R->fp.lin[k].data], &R->fp.lin[k]);
    return PF_OK;
  }
  if (R->opt->profile_u_c != PF_FIT_PROFILE_GLOBAL) return PF_OK;
  for (int k = 0; k < R->fp.n_lin; k++) {
    struct fp_linear *l = &R->fp.lin[k];
    if (l->kind != FL_UC || !l->free) continue;
    struct pg_outcome out;
    struct pf_fit_site *site = &res->site[l->data];
    double seeds[MAX_SEEDS * PF_FIT_MAX_FREE];
    int n_seeds = distinct_seeds(R, st, n_starts, seeds);
    enum pf_status ps = pf_pg_profile_u_c(&R->fp, k, y, ssr, seeds, n_seeds, res->dof,
                                          R->opt->seed, site, &out);
    if (ps != PF_OK) return ps;
    struct pf_fit_param *e = linear_entry(R, res, l);
    if (e != NULL) {
      e->profile_lo = site->u_c_profile_lo;
      e->profile_hi = site->u_c_profile_hi;
    }
    if (out.found_lower && (!better->found_lower || out.ssr_low < better->ssr_low)) *better = out;
  }
  pf_run_ssr(y, R); /* leave the problem at the optimum */
  return PF_OK;
}
