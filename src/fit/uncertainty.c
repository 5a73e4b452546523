/* uncertainty.c: the report of a fitted point (run.h): fit quality per
 * site checked independently with the forward model (pf_model_eval) at
 * the samples and on a dense grid; standard errors, Wald intervals and
 * correlations from the Jacobian in the paper's parameters; flat
 * directions. */
#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#include "fit/fit_velocity.h"
#include "fit/lsq.h"
#include "fit/run.h"
#include "pulsefit/model.h"

/* Fit quality of data set d at params p, with the forward model itself. */
static enum pf_status site_quality(const struct pf_params *p, const struct pf_fit_data *d,
                                   int dense_factor, struct pf_fit_site *q) {
  const struct pf_beat *b = d->beat;
  struct pf_model m;
  if (pf_model_init(&m, p, d->site, NULL) != PF_OK) return PF_ERR_DOMAIN;
  size_t nd = (b->n - 1) * (size_t)dense_factor + 1;
  double *P = malloc(sizeof(double) * (b->n + 3 * nd));
  if (P == NULL) return PF_ERR_NOMEM;
  double *td = P + b->n, *Pd = td + nd, *Id = Pd + nd;
  struct pf_model_out out = {.P_mmHg = P};
  enum pf_status st = pf_model_eval(&m, b->t_s, b->n, &out);
  for (size_t j = 0; j < nd; j++) td[j] = b->t_s[0] + (double)j * (b->t_s[1] - b->t_s[0]) / dense_factor;
  out.P_mmHg = Pd;
  if (st == PF_OK) st = pf_model_eval(&m, td, nd, &out);
  if (st == PF_OK) {
    pf_beat_eval(b, td, nd, Id);
    double ss = 0, mean = 0, st2 = 0, maxr = 0, dense = 0;
    double smax = -INFINITY, smin = INFINITY, fmax_ = -INFINITY, fmin_ = INFINITY;
    for (size_t j = 0; j < b->n; j++) mean += b->p_mmhg[j] / (double)b->n;
    for (size_t j = 0; j < b->n; j++) {
      double r = P[j] - b->p_mmhg[j];
      ss += r * r;
      st2 += (b->p_mmhg[j] - mean) * (b->p_mmhg[j] - mean);
      maxr = fmax(maxr, fabs(r));
      smax = fmax(smax, b->p_mmhg[j]);
      smin = fmin(smin, b->p_mmhg[j]);
      fmax_ = fmax(fmax_, P[j]);
      fmin_ = fmin(fmin_, P[j]);
    }
    for (size_t j = 0; j < nd; j++) dense = fmax(dense, fabs(Pd[j] - Id[j]));
    q->site = d->site;
    q->n = b->n;
    q->rmse_mmhg = sqrt(ss / (double)b->n);
    q->ssr_mmhg2 = ss;
    q->max_abs_residual_mmhg = maxr;
    q->dense_max_dev_mmhg = dense;
    q->r2 = st2 > 0 ? 1 - ss / st2 : NAN;
    q->sbp_err_mmhg = fmax_ - smax;
    q->dbp_err_mmhg = fmin_ - smin;
    q->pp_err_mmhg = (fmax_ - fmin_) - (smax - smin);
  }
  free(P);
  return st;
}

/* The free parameters reported: file order, P_ref of a joint fit once. */
static int list_free(struct pf_params *p, const struct fit_problem *fp,
                     struct pf_param **lst, const struct pf_key_info **info,
                     char (*names)[PF_NAME_MAX + 16]) {
  int n = 0, nk;
  for (int d = 0; d < fp->n_data; d++) {
    struct pf_site *s = &p->site[fp->data[d].site];
    const struct pf_key_info *keys = pf_params_keys(PF_SEC_SITE, &nk);
    for (int k = 0; k < nk && n < PF_FIT_MAX_FREE; k++) {
      if (!s->p[k].is_free || (k == PF_SITE_P_REF && d > 0)) continue;
      snprintf(names[n], PF_NAME_MAX + 16, "%s.%s", s->name, keys[k].name);
      info[n] = &keys[k];
      lst[n++] = &s->p[k];
    }
  }
  const struct pf_key_info *sk = pf_params_keys(PF_SEC_SOLITARY, &nk);
  for (int k = 0; k < nk && n < PF_FIT_MAX_FREE; k++) {
    if (!p->sol.p[k].is_free) continue;
    snprintf(names[n], PF_NAME_MAX + 16, "solitary.%s", sk[k].name);
    info[n] = &sk[k];
    lst[n++] = &p->sol.p[k];
  }
  for (int i = 0; i < fp->n_terms; i++) {
    struct pf_term *t = &p->term[fp->term_index[i]];
    const struct pf_key_info *keys = pf_params_keys(PF_SEC_TERM, &nk);
    for (int k = 0; k < nk && n < PF_FIT_MAX_FREE; k++) {
      if (!t->p[k].is_free) continue;
      snprintf(names[n], PF_NAME_MAX + 16, "%s.%s", t->name, keys[k].name);
      info[n] = &keys[k];
      lst[n++] = &t->p[k];
    }
  }
  return n;
}

/* Residuals of the forward model at the params p (all data sets), then
 * the velocity rows (fit_velocity.h) with the fit's weight vw. */
static enum pf_status model_residuals(const struct pf_params *p, const struct pf_fit_data *data,
                                      int n_data, double vw, double *r) {
  size_t row = 0;
  for (int d = 0; d < n_data; d++) {
    struct pf_model m;
    if (pf_model_init(&m, p, data[d].site, NULL) != PF_OK) return PF_ERR_DOMAIN;
    struct pf_model_out out = {.P_mmHg = r + row};
    if (pf_model_eval(&m, data[d].beat->t_s, data[d].beat->n, &out) != PF_OK)
      return PF_ERR_DOMAIN;
    for (size_t j = 0; j < data[d].beat->n; j++) r[row + j] -= data[d].beat->p_mmhg[j];
    row += data[d].beat->n;
  }
  return pf_fv_model_residuals(p, data, n_data, vw, r + row);
}

/* Sets a parameter and, for P_ref, every site's (a joint fit shares it). */
static void set_param(struct pf_params *p, struct pf_param *q, const struct pf_key_info *info,
                      double v) {
  q->value = v;
  if (strcmp(info->name, "P_ref") == 0)
    for (int s = 0; s < p->n_sites; s++) p->site[s].p[PF_SITE_P_REF].value = v;
}

/* The coordinate of fp that moves free parameter q of p (a copy of
 * fp->p), or -1 (a linear parameter). */
static int coord_of(const struct fit_problem *fp, const struct pf_params *p,
                    const struct pf_param *q) {
  ptrdiff_t off = (const char *)q - (const char *)p;
  for (int i = 0; i < fp->n_coord; i++)
    if ((const char *)fp->coord[i].param - (const char *)&fp->p == off) return i;
  return -1;
}

/* The current internal value of coordinate i (fp at the fitted point). */
static double coord_value(const struct fit_problem *fp, int i) {
  const struct fp_coord *c = &fp->coord[i];
  const struct fp_term *t = c->term >= 0 ? &fp->term[c->term] : NULL;
  switch (c->kind) {
    case FP_AMP: return t->a_peak;
    case FP_Q: return t->q;
    case FP_TB: return t->t_b;
    case FP_FRONT: return t->T;
    case FP_OMEGA: return t->w;
    case FP_PAPER: break;
  }
  return c->param->value;
}

/* -1 at the lower bound, +1 at the upper, 0 inside: within AT_BOUND_REL
 * of the range in the coordinate's own scale (log: of ln(hi/lo)). */
#define AT_BOUND_REL 1e-6
static int bound_side(double v, double lo, double hi, int log_scale) {
  if (log_scale && lo > 0 && v > 0) {
    double tol = AT_BOUND_REL * log(hi / lo);
    return log(v / lo) <= tol ? -1 : log(hi / v) <= tol ? +1 : 0;
  }
  double tol = AT_BOUND_REL * (hi - lo);
  return v - lo <= tol ? -1 : hi - v <= tol ? +1 : 0;
}

/* Within reach of a bound (docs/fitting.md, "at_bound"): a value inside
 * AT_BOUND_REL is at its bound; so is one within NEAR_BOUND_REL of the
 * range (the same scale) whose 95% Wald interval, unclipped, reaches past
 * that bound (half-width tq*se at least the distance; a parameter of a
 * flat direction, se unknown, reaches any bound): the data cannot tell it
 * from the bound. The demo beat's u_c = 9.970 in [0, 10], 0.3% of the
 * range below 10 with se 576 m/s (|r| = 1 with F.c), is at its bound; a
 * well-determined value 0.3% from a bound is not. Returns the side. */
#define NEAR_BOUND_REL 1e-2
static int reach_side(double v, double lo, double hi, int log_scale, double half) {
  double dl = v - lo, dh = hi - v, rl, rh;
  if (log_scale && lo > 0 && v > 0) {
    rl = log(v / lo) / log(hi / lo);
    rh = log(hi / v) / log(hi / lo);
  } else {
    rl = dl / (hi - lo);
    rh = dh / (hi - lo);
  }
  int reach_l = !(half < dl), reach_h = !(half < dh); /* NaN half-width reaches */
  if (rl <= NEAR_BOUND_REL && reach_l && (rl <= rh)) return -1;
  if (rh <= NEAR_BOUND_REL && reach_h) return +1;
  return 0;
}

/* 1 when the sum of squares falls past the bound on side (-1 lower, +1
 * upper) of parameter k: its first-order change 2 r.J_k per unit step
 * outwards is negative and not rounding (cosine of r and J_k below
 * -1e-6). J's column at a bound is one-sided inwards, so this is the
 * gradient the bound stops: the fit wanted to go past it. */
static int wants_out(const double *J, const double *r, size_t n, int p, int k, int side) {
  double g = 0, nr = 0, nj = 0;
  for (size_t i = 0; i < n; i++) {
    double j = J[i * (size_t)p + (size_t)k];
    g += r[i] * j;
    nr += r[i] * r[i];
    nj += j * j;
  }
  return side * g < -1e-6 * sqrt(nr * nj);
}

/* Standard errors, CIs, correlations and flat directions from the
 * central-difference Jacobian of the forward model in the paper's
 * parameters. */
enum pf_status pf_run_uncertainty(struct pf_fit_result *res, const struct fit_problem *fp,
                                  const struct pf_fit_data *data, int n_data, double ssr) {
  struct pf_params *work = malloc(sizeof *work);
  struct pf_param *lst[PF_FIT_MAX_FREE];
  const struct pf_key_info *info[PF_FIT_MAX_FREE];
  char names[PF_FIT_MAX_FREE][PF_NAME_MAX + 16];
  size_t n = fp->n_rows;
  double vw = pf_fv_weight(fp);
  int p = list_free(&res->fitted, fp, lst, info, names);
  double *J = malloc(sizeof(double) * (n * (size_t)p + 2 * n + (size_t)p * (size_t)p));
  int degen[PF_FIT_MAX_FREE] = {0};
  enum pf_status st = work && J ? PF_OK : PF_ERR_NOMEM;
  double *rp = J + n * (size_t)p, *rm = rp + n, *cov = rm + n;
  res->n_free = p;
  res->n_data_total = (int)n;
  res->dof = (int)n - p;
  double *r0 = malloc(sizeof(double) * n);
  if (r0 == NULL || (st == PF_OK && model_residuals(&res->fitted, data, n_data, vw, r0) != PF_OK))
    st = r0 ? PF_ERR_DOMAIN : PF_ERR_NOMEM;
  for (int k = 0; k < p && st == PF_OK; k++) {
    /* Central differences; one-sided at a bound or where one side leaves
     * the model's domain; a column that cannot be formed is flat. */
    double v = lst[k]->value, span = lst[k]->hi - lst[k]->lo;
    double h = 1e-6 * fmax(fabs(v), 1e-3 * span);
    struct pf_param *q = (struct pf_param *)((char *)work + ((char *)lst[k] - (char *)&res->fitted));
    *work = res->fitted;
    set_param(work, q, info[k], v + h);
    int up = v + h <= lst[k]->hi && model_residuals(work, data, n_data, vw, rp) == PF_OK;
    set_param(work, q, info[k], v - h);
    int down = v - h >= lst[k]->lo && model_residuals(work, data, n_data, vw, rm) == PF_OK;
    double den = up && down ? 2 * h : h;
    if (!up) memcpy(rp, r0, sizeof(double) * n);
    if (!down) memcpy(rm, r0, sizeof(double) * n);
    if (!up && !down) degen[k] = 1;
    for (size_t i = 0; i < n; i++) J[i * (size_t)p + (size_t)k] = (rp[i] - rm[i]) / den;
  }
  int jac_ok = st == PF_OK; /* J and r0 hold the Jacobian and the residuals */
  double s2 = res->dof > 0 ? ssr / res->dof : NAN;
  int flat[PF_FIT_MAX_FREE] = {0};
  if (st == PF_OK && res->dof > 0)
    st = pf_lsq_covariance(J, n, (size_t)p, s2, 1e-9, cov, flat, &res->rank_cond);
  for (int k = 0; k < p; k++) degen[k] |= flat[k];
  double tq = pf_lsq_t_quantile(0.975, res->dof);
  res->degeneracy[0] = '\0';
  for (int k = 0; k < p; k++) {
    struct pf_fit_param *fpp = &res->param[k];
    snprintf(fpp->qname, sizeof fpp->qname, "%s", names[k]);
    fpp->value = lst[k]->value;
    fpp->lo = lst[k]->lo;
    fpp->hi = lst[k]->hi;
    fpp->info = info[k];
    fpp->profile_lo = fpp->profile_hi = NAN;
    /* At a bound: within 1e-6 of the range in the coordinate's own scale
     * (log for gamma, kappa, t_b, t_s, ...: 1e-6 of the whole range was
     * 10 times gamma's lower bound of 1e-7). */
    int ci = coord_of(fp, &res->fitted, lst[k]);
    const struct fp_coord *co = ci >= 0 ? &fp->coord[ci] : NULL;
    int lg = co && (co->log || co->kind == FP_FRONT || co->kind == FP_OMEGA);
    int side = bound_side(fpp->value, fpp->lo, fpp->hi, lg);
    /* The edge of the coordinate's own box is a bound too (issue 12: no
     * hidden bounds): T and w are boxed at the start's P_ref and u_c, w
     * also at Nyquist/8, t_b at 1/(2 w_max), the peak flow at 5 m/s. The
     * side is the paper parameter's: gamma grows with T, kappa with w, c
     * with the peak flow times the sign of c/a. */
    fpp->at_edge = 0;
    if (side == 0 && co) {
      double x = coord_value(fp, ci);
      int e = bound_side(x, co->lo, co->hi, lg);
      if (e != 0 && co->kind == FP_AMP) e = fpp->value / x > 0 ? e : -e;
      side = e;
      fpp->at_edge = e != 0;
    }
    fpp->at_bound = side != 0;
    fpp->bound_side = side;
    fpp->outside_bounds = fpp->value < fpp->lo || fpp->value > fpp->hi;
    fpp->at_cap = 0;
    fpp->wanted_past_bound = side != 0 && jac_ok && wants_out(J, r0, n, p, k, side) ? side : 0;
    double var = st == PF_OK && res->dof > 0 ? cov[k * p + k] : NAN;
    fpp->stderr_ = degen[k] || !(var >= 0) ? NAN : sqrt(var);
    if (side == 0 && st == PF_OK && res->dof > 0) { /* within reach of a bound */
      side = reach_side(fpp->value, fpp->lo, fpp->hi, lg, tq * fpp->stderr_);
      fpp->at_bound = side != 0;
      fpp->bound_side = side;
    }
    /* The Wald interval, clipped to the bounds (the parameter space). */
    fpp->ci95_lo = fmax(fpp->value - tq * fpp->stderr_, fpp->lo);
    fpp->ci95_hi = fmin(fpp->value + tq * fpp->stderr_, fpp->hi);
    if (degen[k]) {
      size_t len = strlen(res->degeneracy);
      snprintf(res->degeneracy + len, sizeof res->degeneracy - len, "%s%s",
               len ? ", " : "flat direction among: ", names[k]);
    }
    for (int j = 0; j < p; j++) {
      double c = st == PF_OK ? cov[k * p + j] / sqrt(cov[k * p + k] * cov[j * p + j]) : NAN;
      res->corr[k * p + j] = degen[k] || degen[j] ? NAN : c;
    }
  }
  /* The kappa-reality cap (Eq. 24) is an upper bound of u_c like its own:
   * at it u_c is at a bound, and its interval ends there. */
  for (int k = 0; k < fp->n_lin; k++) {
    const struct fp_linear *l = &fp->lin[k];
    if (l->kind != FL_UC || !l->free) continue;
    double cap = pf_fp_u_c_cap(fp, l->data);
    res->site[l->data].u_c_cap_m_s = cap;
    char q[PF_NAME_MAX + 16];
    snprintf(q, sizeof q, "%s.u_c", fp->p.site[fp->data[l->data].site].name);
    for (int i = 0; i < p; i++) {
      struct pf_fit_param *e = &res->param[i];
      if (strcmp(e->qname, q) != 0 || !(cap < e->hi)) continue;
      double gap = cap - e->value; /* at the cap, or within reach of it (reach_side) */
      e->at_cap = gap <= 1e-6 * (e->hi - e->lo) ||
                  (st == PF_OK && res->dof > 0 && gap <= NEAR_BOUND_REL * (e->hi - e->lo) &&
                   !(tq * e->stderr_ < gap));
      e->at_bound |= e->at_cap;
      if (e->at_cap) e->bound_side = +1;
      e->ci95_hi = fmin(e->ci95_hi, cap);
      if (e->at_cap && jac_ok && wants_out(J, r0, n, p, i, +1)) e->wanted_past_bound = +1;
    }
  }
  free(r0);
  free(work);
  free(J);
  return st == PF_ERR_INVALID ? PF_OK : st;
}

/* Quality of every site at the fitted parameters. */
enum pf_status pf_run_all_quality(struct pf_fit_result *res, const struct pf_fit_data *data,
                                  int n_data, int dense) {
  res->n_sites = n_data;
  for (int d = 0; d < n_data; d++) {
    res->site[d].u_c_profile_lo = res->site[d].u_c_profile_hi = NAN;
    enum pf_status st = site_quality(&res->fitted, &data[d], dense, &res->site[d]);
    if (st == PF_OK) st = pf_fv_site_quality(&res->fitted, &data[d], &res->site[d]);
    if (st != PF_OK) return st;
  }
  return PF_OK;
}

/* lmfit's statistics (docs/fitting.md, "Statistics"): N, k and dof, chi^2
 * with sigma given (opt->noise_mmhg > 0) or lmfit's unweighted chi^2 = SSR
 * in mmHg^2 (sigma = 1 mmHg) with sigma estimated as sqrt(SSR / dof), the
 * reduced chi^2, AIC = N ln(chi^2/N) + 2k and BIC = N ln(chi^2/N) + k ln N
 * (lmfit's MinimizerResult definitions), and each free parameter's
 * initial value, the start's. The residual is the fit's own: the pressure
 * rows and, with a velocity channel, its rows weighted by sigma_P/sigma_u
 * (fit_velocity.h), so N counts both. */
void pf_run_statistics(struct pf_fit_result *res, const struct pf_params *start,
                       const struct pf_fit_options *opt) {
  double ssr = 0, noise = opt->noise_mmhg;
  double vw = pf_fv_opt_weight(opt);
  size_t N = 0;
  for (int d = 0; d < res->n_sites; d++) {
    const struct pf_fit_site *q = &res->site[d];
    ssr += q->ssr_mmhg2;
    N += q->n;
    if (q->n_velocity > 0 && q->velocity_n > 0 && isfinite(q->velocity_rmse_m_s)) {
      ssr += vw * vw * q->velocity_rmse_m_s * q->velocity_rmse_m_s * (double)q->velocity_n;
      N += q->velocity_n;
    }
  }
  int k = res->n_free;
  double s2 = noise > 0 ? noise * noise : 1.0;
  for (int d = 0; d < res->n_sites; d++) res->site[d].chi2 = res->site[d].ssr_mmhg2 / s2;
  res->noise_given = noise > 0;
  int ok = res->status != PF_FIT_FAILED && N > 0;
  if (ok) {
    res->n_data_total = (int)N;
    res->dof = (int)N - k;
  }
  res->ssr_mmhg2 = ok ? ssr : NAN;
  res->chi2 = ok ? ssr / s2 : NAN;
  res->redchi2 = ok && res->dof > 0 ? res->chi2 / res->dof : NAN;
  res->noise_mmhg = noise > 0 ? noise : sqrt(res->redchi2);
  /* lmfit floors chi^2 at 1e-250 so that an exact fit has a finite log */
  double ll = ok ? (double)N * log(fmax(res->chi2, 1e-250) / (double)N) : NAN;
  res->aic = ll + 2.0 * k;
  res->bic = ll + log((double)N) * k;
  for (int i = 0; i < k; i++) {
    const struct pf_param *q =
        start ? pf_params_find((struct pf_params *)start, res->param[i].qname, NULL) : NULL;
    res->param[i].init = q ? q->value : NAN;
  }
}
