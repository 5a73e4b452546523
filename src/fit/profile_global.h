/* profile_global.h: the global profile likelihood of a site's u_c and its
 * identifiability verdict (internal; profile_global.c, docs/fitting.md). */
#ifndef PULSEFIT_PROFILE_GLOBAL_H
#define PULSEFIT_PROFILE_GLOBAL_H

#include "fit/fit_problem.h"
#include "pulsefit/fit.h"

/* What the global profile found beyond the set itself. */
struct pg_outcome {
  int found_lower;              /* 1: a profile point fits better than the fit's optimum */
  double u_low;                 /* its u_c, m/s */
  double ssr_low;               /* its sum of squares */
  double y_low[PF_FIT_MAX_FREE];/* its unit coordinates */
};

/* The profile of fp->lin[lin] (a free FL_UC) across its bounds: at each
 * u_c every other free parameter re-fitted from the neighbours' optima and
 * from fresh starts, the lower envelope kept; the 95% set is where the
 * profile sum of squares stays below SSR_min (1 + F(0.95; 1, dof)/dof).
 * y0/ssr0 are the fit's optimum; seeds (n_seeds points, PF_FIT_MAX_FREE
 * apart) other optima of the search, tried along the curve; the curve, the set and the verdict go to
 * *site; *out tells whether a better point turned up. fp is left at y0
 * with the parameter free again. Returns PF_ERR_NOMEM or PF_OK. */
enum pf_status pf_pg_profile_u_c(struct fit_problem *fp, int lin, const double *y0, double ssr0,
                                 const double *seeds, int n_seeds, int dof, unsigned long seed,
                                 struct pf_fit_site *site, struct pg_outcome *out);

/* The profile's own point solver on its own: the sum of squares with
 * fp->lin[lin] (an FL_UC) held at v and the coordinates re-fitted from y
 * by an LM run of at most iters iterations (front arrivals kept inside the
 * kappa cap); y gets the end point. INFINITY where no real model was
 * found. fp is left with the parameter as it was. (The recovery benchmark
 * uses it from the truth, as a diagnosis of the search.) */
double pf_pg_ssr_at(struct fit_problem *fp, int lin, double v, double *y, int iters);

/* The threshold, the 95% set and the verdict of site s again from its
 * curve (u_c_profile_u/_ssr, after points were lowered or added), for the
 * estimate u_hat and dof degrees of freedom. */
void pf_pg_rebuild_set(struct pf_fit_site *s, double u_hat, int dof);

/* The verdict of a set of n ascending intervals set[k] = [lo, hi] of an
 * estimate u_hat within bounds [lo, hi]; touch_lo/touch_hi: the set
 * reaches the lower/upper bound (or where the model stops being real). */
enum pf_uc_ident pf_pg_verdict(const double (*set)[2], int n, double u_hat, int touch_lo,
                            int touch_hi);

/* The fit itself is a point of its profile: PL(u_hat) <= its objective
 * f_fit. Lowers (or inserts) the curve of s there, rebuilds the set and
 * the verdict, and returns 1 when u_hat lies in the set, 0 when it does
 * not (the profile fits better elsewhere by more than the threshold's
 * rise, and the fit was not moved there). */
int pf_pg_include_estimate(struct pf_fit_site *s, double u_hat, double f_fit, int dof);

/* A 95% set: disjoint ascending intervals and its bound contacts. */
struct pg_set {
  int n;                                /* intervals */
  double set[PF_FIT_UC_MAX_SETS][2];    /* [lo, hi] each */
  int touch_lo, touch_hi;               /* reaches the lower / upper bound (or the model's end) */
};

/* The set of the curve (u[i] ascending, f[i] its sum of squares, >= 1e29
 * or inf: infeasible) below thr, n <= PF_FIT_PROFILE_MAX points; the ends
 * interpolated linearly in f; a gap of one point less than thr - min(f)
 * above thr is bridged (docs/fitting.md, "Gaps of one point"). */
void pf_pg_set_from_curve(const double *u, const double *f, int n, double thr,
                          struct pg_set *out);

#endif
