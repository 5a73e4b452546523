/* profile_named.c: the global profile of any free parameter named by
 * --profile NAME (pulsefit/fit.h, struct pf_fit_param_profile;
 * docs/fitting.md, "Profiles of other parameters").
 *
 * u_c's profile (profile_global.c) holds a linear parameter of the
 * variable projection and re-fits the shape coordinates inside the
 * problem. Most parameters are no coordinate of their own (c stands
 * behind a term's peak flow, gamma behind its front arrival, kappa behind
 * its oscillation rate, model-notes §2), so a named parameter is held the
 * one way that works for all of them: in the parameter set, fixed at the
 * value, and everything else re-fitted by a whole fit (pf_fit_run, called back through a pointer). The
 * method is Raue et al. 2009 as for u_c:
 *
 * - a grid across the parameter's whole bounds, uniform in
 *   asinh((v - v_hat)/s) with s its Wald standard error (points dense near
 *   the estimate, geometric towards the bounds);
 * - each point fitted warm from its inner neighbour's optimum (the fit's
 *   first start is the start file's values, here that optimum with the
 *   parameter moved), plus the fit's own random starts (fresh);
 * - a point lying more than the threshold's rise above a neighbour is
 *   fitted again from that neighbour's optimum (the basin the outward
 *   sweep left behind);
 * - every threshold crossing bisected while the budget lasts;
 * - the lower envelope, the fit's own optimum included; the threshold
 *   SSR_min (1 + F(0.95; 1, dof)/dof), the F form of u_c's; the set and
 *   its verdict by u_c's rules (pf_pg_set_from_curve, pf_pg_verdict).
 *
 * At most PF_FIT_NAMED_PROFILE_FITS whole fits per parameter. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fit/fit_velocity.h"
#include "fit/lsq.h"
#include "fit/profile_global.h"
#include "fit/profile_named.h"

#define GRID_FITS 16       /* grid points besides the estimate */
#define RESWEEP_FITS 4     /* re-fits from a lower neighbour at most */

/* The names of a comma-separated list, one at a time: copies the next into
 * name (size PF_NAME_MAX + 16) and returns the rest, or NULL at the end. */
static const char *next_name(const char *s, char *name, size_t size) {
  while (*s == ',') s++;
  if (*s == '\0') return NULL;
  size_t k = strcspn(s, ",");
  size_t m = k < size - 1 ? k : size - 1;
  memcpy(name, s, m);
  name[m] = '\0';
  return s + k;
}

int pf_fit_add_profile_param(struct pf_fit_options *opt, const char *name) {
  size_t len = strlen(opt->profile_params), k = strlen(name);
  if (k == 0 || strpbrk(name, ", \t") != NULL) return -1;
  if (len + (len > 0) + k + 1 > sizeof opt->profile_params) return -1;
  if (len > 0) opt->profile_params[len++] = ',';
  memcpy(opt->profile_params + len, name, k + 1);
  return 0;
}

/* The free parameters of p, comma separated, into buf. */
static void free_list(const struct pf_params *p, char *buf, size_t size) {
  size_t n = 0;
  buf[0] = '\0';
  int nk;
  const struct pf_key_info *sk = pf_params_keys(PF_SEC_SITE, &nk);
  for (int s = 0; s < p->n_sites; s++)
    for (int k = 0; k < nk; k++)
      if (p->site[s].p[k].is_free && n < size)
        n += (size_t)snprintf(buf + n, size - n, "%s%s.%s", n ? ", " : "", p->site[s].name, sk[k].name);
  const struct pf_key_info *ok = pf_params_keys(PF_SEC_SOLITARY, &nk);
  for (int k = 0; k < nk; k++)
    if (p->sol.p[k].is_free && n < size)
      n += (size_t)snprintf(buf + n, size - n, "%ssolitary.%s", n ? ", " : "", ok[k].name);
  const struct pf_key_info *tk = pf_params_keys(PF_SEC_TERM, &nk);
  for (int t = 0; t < p->n_terms; t++)
    for (int k = 0; k < nk; k++)
      if (p->term[t].p[k].is_free && n < size)
        n += (size_t)snprintf(buf + n, size - n, "%s%s.%s", n ? ", " : "", p->term[t].name, tk[k].name);
}

enum pf_status pf_fit_check_profile_params(const struct pf_params *start, const char *names,
                                           struct pf_error *err) {
  char name[PF_FIT_MAX_PROFILED + 1][PF_NAME_MAX + 16], list[1024];
  int m = 0;
  struct pf_params *p = (struct pf_params *)start; /* pf_params_find does not write */
  for (const char *s = names; s != NULL && (s = next_name(s, name[m], sizeof name[m])) != NULL;) {
    const struct pf_param *q = pf_params_find(p, name[m], NULL);
    if (q == NULL || !q->is_free) {
      free_list(start, list, sizeof list);
      return pf_error_set(err, PF_ERR_INVALID, start->file[0] ? start->file : NULL, 0,
                          "--profile %s: %s (the free parameters: %s)", name[m],
                          q == NULL ? "no such parameter" : "not a free parameter (no fit LO HI)",
                          list[0] ? list : "none");
    }
    for (int j = 0; j < m; j++)
      if (strcmp(name[j], name[m]) == 0)
        return pf_error_set(err, PF_ERR_INVALID, NULL, 0, "--profile %s is given twice", name[m]);
    if (++m > PF_FIT_MAX_PROFILED)
      return pf_error_set(err, PF_ERR_INVALID, NULL, 0,
                          "--profile names at most %d parameters", PF_FIT_MAX_PROFILED);
  }
  return PF_OK;
}

/* One profile point: the value held, the objective, the fitted set. */
struct npt {
  double v, f;
  struct pf_params *fit; /* its optimum (NULL: none) */
};

/* The profile's working state. */
struct np {
  const struct pf_fit_data *data;
  int n_data;
  struct pf_fit_options o;   /* the point fits' options */
  pf_fit_fn fit;             /* pf_fit_run */
  double w;                  /* velocity weight of the objective (fit_velocity.h) */
  const char *qname;
  struct pf_fit_result *r;   /* scratch result */
  struct pf_params *p;       /* scratch start */
  struct pf_fit_param_profile *out;
  int nomem;
};

/* Fits point t at t->v from the optimum warm (the fit's or a neighbour's);
 * keeps it when better than what t has. */
static void fit_point(struct np *N, struct npt *t, const struct pf_params *warm) {
  if (N->out->fits >= PF_FIT_NAMED_PROFILE_FITS || N->nomem) return;
  *N->p = *warm;
  struct pf_param *q = pf_params_find(N->p, N->qname, NULL);
  if (q == NULL) return;
  q->is_free = 0;
  q->value = t->v;
  N->o.seed += 1;
  struct pf_error e = {0};
  enum pf_status s = N->fit(N->p, N->data, N->n_data, &N->o, N->r, &e);
  N->out->fits++;
  N->out->evaluations += N->r->evaluations;
  N->out->time_s += N->r->time_s;
  if (s == PF_ERR_NOMEM) {
    N->nomem = 1;
    return;
  }
  if (s != PF_OK || N->r->status == PF_FIT_FAILED) return; /* no fit there: nothing learnt */
  double f = pf_fv_result_ssr(N->r, N->w);
  if (!(f < t->f)) return;
  if (t->fit == NULL && (t->fit = malloc(sizeof *t->fit)) == NULL) {
    N->nomem = 1;
    return;
  }
  t->f = f;
  *t->fit = N->r->fitted;
  /* the fitted set as a start: the parameter free again, with its bounds */
  struct pf_param *qf = pf_params_find(t->fit, N->qname, NULL);
  if (qf != NULL) qf->is_free = 1;
}

static int cmp_npt(const void *a, const void *b) {
  double x = ((const struct npt *)a)->v, y = ((const struct npt *)b)->v;
  return (x > y) - (x < y);
}

/* The threshold of the curve pt[0..n-1]. */
static double threshold(const struct npt *pt, int n, int dof, double *fmin_) {
  double m = INFINITY;
  for (int i = 0; i < n; i++) m = fmin(m, pt[i].f);
  *fmin_ = m;
  return m * (1.0 + pf_lsq_f1_quantile(0.95, dof) / dof);
}

/* The profile of one parameter e of res (a fit of start). */
static enum pf_status profile_one(struct np *N, const struct pf_fit_result *res,
                                  const struct pf_fit_param *e,
                                  struct pf_fit_param_profile *out) {
  memset(out, 0, sizeof *out);
  snprintf(out->qname, sizeof out->qname, "%s", e->qname);
  out->value = e->value;
  N->out = out;
  N->qname = out->qname;
  struct npt pt[PF_FIT_PROFILE_MAX];
  memset(pt, 0, sizeof pt);
  double lo = e->lo, hi = e->hi, vh = e->value, f0 = pf_fv_result_ssr(res, N->w);
  double s = e->stderr_;
  if (!(isfinite(s) && s > 0)) s = fabs(vh) > 0 ? 0.1 * fabs(vh) : 0.01 * (hi - lo);
  s = fmax(fmin(s, 0.25 * (hi - lo)), 1e-9 * (hi - lo) + 1e-300);
  /* Grid: uniform in asinh((v - vh)/s) on each side, the points shared out
   * by the sides' extents (at least 2 on a side with room). */
  double a_lo = asinh((vh - lo) / s), a_hi = asinh((hi - vh) / s);
  int n_lo = 0, n_hi = 0;
  if (a_lo + a_hi > 0) {
    n_lo = (int)lround(GRID_FITS * a_lo / (a_lo + a_hi));
    if (a_lo > 1e-6 && n_lo < 2) n_lo = 2;
    if (a_hi > 1e-6 && GRID_FITS - n_lo < 2) n_lo = GRID_FITS - 2;
    if (a_lo <= 1e-6) n_lo = 0;
    n_hi = a_hi > 1e-6 ? GRID_FITS - n_lo : 0;
  }
  int n = 0;
  pt[n++] = (struct npt){vh, f0, NULL};
  pt[0].fit = malloc(sizeof *pt[0].fit);
  if (pt[0].fit == NULL) return PF_ERR_NOMEM;
  *pt[0].fit = res->fitted;
  /* Outward sweeps, each point warm from the one before it. */
  for (int side = -1; side <= 1; side += 2) {
    int m = side < 0 ? n_lo : n_hi;
    double a = side < 0 ? a_lo : a_hi;
    const struct pf_params *warm = res->fitted.n_sites ? &res->fitted : NULL;
    for (int k = 1; k <= m && !N->nomem; k++) {
      double v = k == m ? (side < 0 ? lo : hi) : vh + side * s * sinh(a * k / m);
      struct npt *t = &pt[n++];
      *t = (struct npt){v, INFINITY, NULL};
      fit_point(N, t, warm);
      if (t->fit != NULL) warm = t->fit;
    }
  }
  qsort(pt, (size_t)n, sizeof pt[0], cmp_npt);
  /* Re-fits from a neighbour that lies lower by more than the rise. */
  double fmin_, thr = threshold(pt, n, res->dof, &fmin_);
  for (int round = 0, done = 0; round < 2 && done < RESWEEP_FITS && !N->nomem; round++) {
    int any = 0;
    for (int i = 0; i < n && done < RESWEEP_FITS; i++)
      for (int j = i - 1; j <= i + 1 && done < RESWEEP_FITS; j += 2) {
        if (j < 0 || j >= n || pt[j].fit == NULL) continue;
        if (!(pt[i].f > pt[j].f + (thr - fmin_))) continue;
        double was = pt[i].f;
        fit_point(N, &pt[i], pt[j].fit);
        done++;
        any |= pt[i].f < was;
      }
    if (!any) break;
    thr = threshold(pt, n, res->dof, &fmin_);
  }
  /* Bisect the crossings while the budget lasts (nearest the estimate first). */
  while (out->fits < PF_FIT_NAMED_PROFILE_FITS && n < PF_FIT_PROFILE_MAX && !N->nomem) {
    thr = threshold(pt, n, res->dof, &fmin_);
    int best = -1;
    double best_d = INFINITY;
    for (int i = 0; i + 1 < n; i++) {
      int a = pt[i].f <= thr, b = pt[i + 1].f <= thr;
      if (a == b) continue;
      double gap = pt[i + 1].v - pt[i].v;
      if (!(gap > 0.02 * s)) continue; /* resolved to a fiftieth of a standard error */
      double d = fabs(0.5 * (pt[i].v + pt[i + 1].v) - vh) / gap; /* near and wide first */
      if (d < best_d) {
        best_d = d;
        best = i;
      }
    }
    if (best < 0) break;
    struct npt t = {0.5 * (pt[best].v + pt[best + 1].v), INFINITY, NULL};
    int in = pt[best].f <= thr ? best : best + 1; /* warm from the side inside */
    fit_point(N, &t, pt[in].fit ? pt[in].fit : pt[best + (in == best)].fit ? pt[best + (in == best)].fit : &res->fitted);
    memmove(&pt[best + 2], &pt[best + 1], sizeof pt[0] * (size_t)(n - best - 1));
    pt[best + 1] = t;
    n++;
  }
  thr = threshold(pt, n, res->dof, &fmin_);
  out->n = n;
  double u[PF_FIT_PROFILE_MAX], f[PF_FIT_PROFILE_MAX];
  for (int i = 0; i < n; i++) {
    out->v[i] = u[i] = pt[i].v;
    out->ssr[i] = f[i] = isfinite(pt[i].f) ? pt[i].f : INFINITY;
    if (pt[i].f < f0 * (1.0 - 1e-3) && (!out->found_lower || pt[i].f < out->lower_ssr)) {
      out->found_lower = 1;
      out->lower_v = pt[i].v;
      out->lower_ssr = pt[i].f;
    }
    free(pt[i].fit);
  }
  out->threshold = thr;
  out->ssr_min = fmin_;
  struct pg_set g;
  pf_pg_set_from_curve(u, f, n, thr, &g);
  out->n_sets = g.n;
  memcpy(out->set, g.set, sizeof g.set);
  out->touches_lo = g.touch_lo;
  out->touches_hi = g.touch_hi;
  out->ident = pf_pg_verdict((const double(*)[2])out->set, g.n, vh, g.touch_lo, g.touch_hi);
  return N->nomem ? PF_ERR_NOMEM : PF_OK;
}

enum pf_status pf_run_profile_named(const struct pf_fit_data *data, int n_data,
                                    const struct pf_fit_options *opt, struct pf_fit_result *res,
                                    pf_fit_fn fit, struct pf_error *err) {
  res->n_profiled = 0;
  if (opt->profile_params[0] == '\0' || res->status == PF_FIT_FAILED || res->dof <= 0)
    return PF_OK;
  struct np N = {.data = data, .n_data = n_data, .o = *opt, .fit = fit, .w = pf_fv_opt_weight(opt)};
  N.o.profile_params[0] = '\0';
  N.o.profile_u_c = PF_FIT_PROFILE_OFF;
  N.o.profile_check = 0;
  N.o.confirm_runs = 0; /* one run per point: the warm start and the points' own seeds */
  N.o.tries = 1;
  N.o.terms_auto = 0;   /* the kept model's terms (res->fitted) */
  N.o.seed = opt->seed + 1009;
  N.r = calloc(1, sizeof *N.r); /* not pf_fit_result_alloc: fit.c is above */
  N.p = malloc(sizeof *N.p);
  enum pf_status st = N.r && N.p ? PF_OK : PF_ERR_NOMEM;
  char name[PF_NAME_MAX + 16];
  for (const char *s = opt->profile_params;
       st == PF_OK && res->n_profiled < PF_FIT_MAX_PROFILED &&
       (s = next_name(s, name, sizeof name)) != NULL;) {
    const struct pf_fit_param *e = NULL;
    for (int i = 0; i < res->n_free && e == NULL; i++)
      if (strcmp(res->param[i].qname, name) == 0) e = &res->param[i];
    if (e == NULL) continue; /* checked before the fit (pf_fit_check_profile_params) */
    struct pf_fit_param_profile *out = &res->profiled[res->n_profiled++];
    st = profile_one(&N, res, e, out);
    /* the entry's profile interval: the set's hull (u_c's stays its own set's) */
    size_t len_q = strlen(name);
    int is_u_c = len_q >= 4 && strcmp(name + len_q - 4, ".u_c") == 0;
    if (st == PF_OK && !is_u_c && out->n_sets > 0) {
      struct pf_fit_param *w = &res->param[e - res->param];
      w->profile_lo = out->set[0][0];
      w->profile_hi = out->set[out->n_sets - 1][1];
    }
    res->evaluations += out->evaluations;
    res->time_s += out->time_s;
    if (st == PF_OK && out->found_lower) {
      size_t len = strlen(res->message);
      snprintf(res->message + len, sizeof res->message - len,
               "%sthe profile of %s found a better fit at %s = %.4g (SSR %.4g against %.4g): "
               "the search missed that optimum", len ? "; " : "", name, name, out->lower_v,
               out->lower_ssr, pf_fv_result_ssr(res, N.w));
    }
  }
  free(N.r);
  free(N.p);
  if (st == PF_ERR_NOMEM) return pf_error_set(err, st, NULL, 0, "out of memory");
  return st;
}
