/* fit_output.c: writing the outputs of a fit (fit_output.h): the JSON
 * report, the fitted INI file, the residuals CSV and the plot. */
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "report/fit_output.h"
#include "pulsefit/model.h"
#include "io/output.h"

const char *pf_fit_status_name(enum pf_fit_status s) {
  switch (s) {
    case PF_FIT_OK: return "ok";
    case PF_FIT_NOT_CONVERGED: return "not_converged";
    case PF_FIT_FAILED: return "failed";
  }
  return "failed";
}

/* The free-parameter entry of the result for qname, or NULL. */
static const struct pf_fit_param *free_entry(const struct pf_fit_result *res,
                                             const char *qname) {
  for (int i = 0; i < res->n_free; i++)
    if (strcmp(res->param[i].qname, qname) == 0) return &res->param[i];
  return NULL;
}

/* Adds a two-element array [a, b] under key. */
static enum pf_status add_pair(struct pf_json *o, const char *key, double a, double b) {
  struct pf_json *arr = pf_json_array();
  if (arr == NULL) return PF_ERR_NOMEM;
  enum pf_status st = pf_json_add_number(arr, NULL, a);
  if (st == PF_OK) st = pf_json_add_number(arr, NULL, b);
  if (st == PF_OK) return pf_json_add(o, key, arr);
  pf_json_free(arr);
  return st;
}

/* The named profile of qname (--profile NAME), or NULL. */
static const struct pf_fit_param_profile *named_profile(const struct pf_fit_result *res,
                                                        const char *qname) {
  for (int i = 0; i < res->n_profiled; i++)
    if (strcmp(res->profiled[i].qname, qname) == 0) return &res->profiled[i];
  return NULL;
}

/* A list of [lo, hi] intervals under key. */
static enum pf_status add_intervals(struct pf_json *o, const char *key, const double (*set)[2],
                                    int n) {
  struct pf_json *arr = pf_json_array();
  enum pf_status st = arr ? PF_OK : PF_ERR_NOMEM;
  for (int k = 0; k < n && st == PF_OK; k++) {
    struct pf_json *iv = pf_json_array();
    st = iv ? pf_json_add_number(iv, NULL, set[k][0]) : PF_ERR_NOMEM;
    if (st == PF_OK) st = pf_json_add_number(iv, NULL, set[k][1]);
    if (st == PF_OK) st = pf_json_add(arr, NULL, iv);
    else pf_json_free(iv);
  }
  if (st == PF_OK) return pf_json_add(o, key, arr);
  pf_json_free(arr);
  return st;
}

/* A profile curve as a JSON array of [value, ssr] pairs; an SSR that is
 * not finite (no fit, or no real model, at that point) is written as
 * null. */
static enum pf_status curve_points(const double *x, const double *ssr, int n,
                                   struct pf_json **out) {
  struct pf_json *pts = pf_json_array();
  enum pf_status st = pts ? PF_OK : PF_ERR_NOMEM;
  for (int i = 0; i < n && st == PF_OK; i++) {
    struct pf_json *pt = pf_json_array();
    st = pt ? pf_json_add_number(pt, NULL, x[i]) : PF_ERR_NOMEM;
    if (st == PF_OK) st = pf_json_add_number(pt, NULL, isfinite(ssr[i]) ? ssr[i] : NAN);
    if (st == PF_OK) st = pf_json_add(pts, NULL, pt);
    else pf_json_free(pt);
  }
  if (st != PF_OK) {
    pf_json_free(pts);
    pts = NULL;
  }
  *out = pts;
  return st;
}

/* A named profile's keys in parameter object o: ci95_set, identifiability
 * and the curve under "profile" (docs/formats.md). */
static enum pf_status add_named_profile(struct pf_json *o, const struct pf_fit_param_profile *g) {
  enum pf_status st = add_intervals(o, "ci95_set", (const double(*)[2])g->set, g->n_sets);
  if (st == PF_OK) st = pf_json_add_string(o, "ci95_method", "profile_global");
  if (st == PF_OK) st = pf_json_add_string(o, "identifiability", pf_uc_ident_name(g->ident));
  struct pf_json *pr = pf_json_object(), *pts = NULL;
  if (st == PF_OK) st = pr ? curve_points(g->v, g->ssr, g->n, &pts) : PF_ERR_NOMEM;
  if (st == PF_OK) st = pf_json_add_string(pr, "method", "global: whole fits with the parameter held");
  if (st == PF_OK) st = pf_json_add_string(pr, "columns", "value_si, ssr_mmHg2");
  if (st == PF_OK) { st = pf_json_add(pr, "points", pts); pts = NULL; }
  if (st == PF_OK) st = pf_json_add_number(pr, "threshold_ssr_mmHg2", g->threshold);
  if (st == PF_OK) st = pf_json_add_number(pr, "ssr_min_mmHg2", g->ssr_min);
  if (st == PF_OK) st = pf_json_add_bool(pr, "touches_lower_bound", g->touches_lo);
  if (st == PF_OK) st = pf_json_add_bool(pr, "touches_upper_bound", g->touches_hi);
  if (st == PF_OK) st = pf_json_add_number(pr, "fits", g->fits);
  if (st == PF_OK) st = pf_json_add_number(pr, "evaluations", (double)g->evaluations);
  if (st == PF_OK)
    st = g->found_lower ? add_pair(pr, "lower_point", g->lower_v, g->lower_ssr)
                        : pf_json_add_null(pr, "lower_point");
  if (st == PF_OK) { st = pf_json_add(o, "profile", pr); pr = NULL; }
  pf_json_free(pts);
  pf_json_free(pr);
  return st;
}

/* One parameter object. */
static enum pf_status add_param(struct pf_json *params, const char *qname,
                                const struct pf_key_info *key, const struct pf_param *p,
                                const struct pf_fit_result *res) {
  struct pf_json *o = pf_json_object();
  if (o == NULL) return PF_ERR_NOMEM;
  const struct pf_fit_param *f = free_entry(res, qname);
  enum pf_status st = pf_json_add_number(o, "value", f ? f->value : p->value);
  if (st == PF_OK) st = pf_json_add_string(o, "unit", key->si_unit);
  if (st == PF_OK) st = pf_json_add_bool(o, "free", f != NULL);
  if (st == PF_OK && f) {
    st = pf_json_add_number_or_reason(o, "stderr", f->stderr_,
                                      "not estimable (flat direction or too few samples)");
    if (st == PF_OK) st = add_pair(o, "ci95", f->ci95_lo, f->ci95_hi);
    if (st == PF_OK) st = add_pair(o, "bounds", f->lo, f->hi);
    if (st == PF_OK) st = pf_json_add_number(o, "init", f->init);
    if (st == PF_OK) st = pf_json_add_bool(o, "at_bound", f->at_bound);
    if (st == PF_OK)
      st = f->wanted_past_bound
               ? pf_json_add_string(o, "wanted_past_bound", f->wanted_past_bound < 0 ? "lower" : "upper")
               : pf_json_add_null(o, "wanted_past_bound");
  }
  const struct pf_fit_param_profile *g = f ? named_profile(res, qname) : NULL;
  if (st == PF_OK && g) st = add_named_profile(o, g);
  if (st == PF_OK) return pf_json_add(params, qname, o);
  pf_json_free(o);
  return st;
}

/* Every parameter of the fitted sites, keyed SECTION.KEY. */
static enum pf_status add_params(struct pf_json *root, const struct pf_fit_result *res) {
  struct pf_json *params = pf_json_object();
  if (params == NULL) return PF_ERR_NOMEM;
  const struct pf_params *p = &res->fitted;
  char q[PF_NAME_MAX + 16];
  int nk;
  enum pf_status st = PF_OK;
  const struct pf_key_info *sk = pf_params_keys(PF_SEC_SITE, &nk);
  for (int s = 0; s < p->n_sites && st == PF_OK; s++)
    for (int k = 0; k < nk && st == PF_OK; k++) {
      snprintf(q, sizeof q, "%s.%s", p->site[s].name, sk[k].name);
      st = add_param(params, q, &sk[k], &p->site[s].p[k], res);
    }
  const struct pf_key_info *ok = pf_params_keys(PF_SEC_SOLITARY, &nk);
  for (int k = 0; k < nk && st == PF_OK; k++) {
    snprintf(q, sizeof q, "solitary.%s", ok[k].name);
    st = add_param(params, q, &ok[k], &p->sol.p[k], res);
  }
  const struct pf_key_info *tk = pf_params_keys(PF_SEC_TERM, &nk);
  for (int t = 0; t < p->n_terms && st == PF_OK; t++)
    for (int k = 0; k < nk && st == PF_OK; k++) {
      snprintf(q, sizeof q, "%s.%s", p->term[t].name, tk[k].name);
      st = add_param(params, q, &tk[k], &p->term[t].p[k], res);
    }
  if (st == PF_OK) return pf_json_add(root, "parameters", params);
  pf_json_free(params);
  return st;
}

static const char *profile_mode_name(int m) {
  return m == PF_FIT_PROFILE_GLOBAL ? "global" : m == PF_FIT_PROFILE_LOCAL ? "local" : "off";
}

/* u_c's 95% set of a site: u_c_ci95_m_s (a list of [lo, hi]), its hull
 * under the old key u_c_profile_ci95_m_s, the verdict and the curve. */
static enum pf_status add_uc_set(struct pf_json *o, const struct pf_fit_site *s) {
  struct pf_json *set = pf_json_array();
  enum pf_status st = set ? PF_OK : PF_ERR_NOMEM;
  for (int k = 0; k < s->u_c_n_sets && st == PF_OK; k++) {
    struct pf_json *iv = pf_json_array();
    st = iv ? pf_json_add_number(iv, NULL, s->u_c_set[k][0]) : PF_ERR_NOMEM;
    if (st == PF_OK) st = pf_json_add_number(iv, NULL, s->u_c_set[k][1]);
    if (st == PF_OK) st = pf_json_add(set, NULL, iv);
    else pf_json_free(iv);
  }
  if (st == PF_OK) st = pf_json_add(o, "u_c_ci95_m_s", set);
  else pf_json_free(set);
  if (st == PF_OK) st = add_pair(o, "u_c_profile_ci95_m_s", s->u_c_profile_lo, s->u_c_profile_hi);
  if (st == PF_OK && isnan(s->u_c_profile_lo))
    st = pf_json_add_string(o, "u_c_profile_ci95_reason",
                            "not computed (u_c fixed, profile off, or interval not bracketed)");
  if (st == PF_OK) st = pf_json_add_string(o, "u_c_identifiability", pf_uc_ident_name(s->u_c_ident));
  if (st == PF_OK) st = pf_json_add_string(o, "u_c_profile_method", profile_mode_name(s->u_c_profile_mode));
  if (st != PF_OK || s->u_c_n_profile == 0) return st;
  struct pf_json *pr = pf_json_object(), *pts = NULL;
  st = pr ? curve_points(s->u_c_profile_u, s->u_c_profile_ssr, s->u_c_n_profile, &pts)
          : PF_ERR_NOMEM;
  if (st == PF_OK) st = pf_json_add_string(pr, "columns", "u_c_m_s, ssr_mmHg2");
  if (st == PF_OK) { st = pf_json_add(pr, "points", pts); pts = NULL; }
  if (st == PF_OK) st = pf_json_add_number(pr, "threshold_ssr_mmHg2", s->u_c_profile_threshold);
  if (st == PF_OK) st = pf_json_add_number(pr, "ssr_min_mmHg2", s->u_c_profile_ssr_min);
  if (st == PF_OK) st = pf_json_add_number(pr, "evaluations", (double)s->u_c_profile_evals);
  if (st == PF_OK) { st = pf_json_add(o, "u_c_profile", pr); pr = NULL; }
  pf_json_free(pts);
  pf_json_free(pr);
  return st;
}

/* Per-site fit quality. */
static enum pf_status add_sites(struct pf_json *root, const struct pf_fit_result *res) {
  struct pf_json *sites = pf_json_object();
  if (sites == NULL) return PF_ERR_NOMEM;
  enum pf_status st = PF_OK;
  for (int d = 0; d < res->n_sites && st == PF_OK; d++) {
    const struct pf_fit_site *s = &res->site[d];
    struct pf_json *o = pf_json_object();
    if (o == NULL) { st = PF_ERR_NOMEM; break; }
    st = pf_json_add_number(o, "samples", (double)s->n);
    if (st == PF_OK) st = pf_json_add_number(o, "ssr_mmHg2", s->ssr_mmhg2);
    if (st == PF_OK) st = pf_json_add_number(o, "chi2", s->chi2);
    if (st == PF_OK) st = pf_json_add_number(o, "rmse_mmHg", s->rmse_mmhg);
    if (st == PF_OK) st = pf_json_add_number(o, "max_abs_residual_mmHg", s->max_abs_residual_mmhg);
    if (st == PF_OK) st = pf_json_add_number(o, "dense_max_dev_mmHg", s->dense_max_dev_mmhg);
    if (st == PF_OK) st = pf_json_add_number_or_reason(o, "r2", s->r2, "measured pressure is constant");
    if (st == PF_OK) st = pf_json_add_number(o, "sbp_error_mmHg", s->sbp_err_mmhg);
    if (st == PF_OK) st = pf_json_add_number(o, "dbp_error_mmHg", s->dbp_err_mmhg);
    if (st == PF_OK) st = pf_json_add_number(o, "pp_error_mmHg", s->pp_err_mmhg);
    if (st == PF_OK) st = add_uc_set(o, s);
    if (st == PF_OK && s->n_velocity > 0) { /* the velocity channel (docs/fitting.md) */
      st = pf_json_add_number(o, "velocity_recordings", s->n_velocity);
      if (st == PF_OK) st = pf_json_add_number(o, "velocity_samples", (double)s->velocity_n);
      if (st == PF_OK) st = pf_json_add_number(o, "velocity_rmse_m_s", s->velocity_rmse_m_s);
      if (st == PF_OK)
        st = pf_json_add_number(o, "velocity_max_abs_residual_m_s",
                                s->velocity_max_abs_residual_m_s);
    }
    if (st == PF_OK) st = pf_json_add(sites, res->fitted.site[s->site].name, o);
    else pf_json_free(o);
  }
  if (st == PF_OK) return pf_json_add(root, "sites", sites);
  pf_json_free(sites);
  return st;
}

/* Correlation matrix with its parameter names. */
static enum pf_status add_corr(struct pf_json *root, const struct pf_fit_result *res) {
  struct pf_json *o = pf_json_object(), *names = pf_json_array(), *m = pf_json_array();
  enum pf_status st = o && names && m ? PF_OK : PF_ERR_NOMEM;
  for (int i = 0; i < res->n_free && st == PF_OK; i++) {
    st = pf_json_add_string(names, NULL, res->param[i].qname);
    struct pf_json *row = st == PF_OK ? pf_json_array() : NULL;
    if (row == NULL) { st = PF_ERR_NOMEM; break; }
    for (int j = 0; j < res->n_free && st == PF_OK; j++)
      st = pf_json_add_number(row, NULL, res->corr[i * res->n_free + j]);
    if (st == PF_OK) st = pf_json_add(m, NULL, row);
    else pf_json_free(row);
  }
  if (st == PF_OK) { st = pf_json_add(o, "names", names); names = NULL; }
  if (st == PF_OK) { st = pf_json_add(o, "matrix", m); m = NULL; }
  if (st == PF_OK) { st = pf_json_add(root, "correlation", o); o = NULL; }
  pf_json_free(names);
  pf_json_free(m);
  pf_json_free(o);
  return st;
}

const char *pf_fit_stats_definition(void) {
  return "lmfit: chi2 = sum(r^2) / sigma^2 with sigma = noise_mmHg when given, else the plain "
         "sum of squares in mmHg^2 (sigma = 1 mmHg) and sigma estimated as sqrt(redchi2); "
         "redchi2 = chi2 / dof; aic = N ln(chi2 / N) + 2 k; bic = N ln(chi2 / N) + k ln N";
}

/* The pairs of free parameters with |r| > PF_FIT_CORR_LISTED, [a, b, r] each. */
static enum pf_status add_corr_pairs(struct pf_json *o, const struct pf_fit_result *res) {
  struct pf_json *arr = pf_json_array();
  enum pf_status st = arr ? PF_OK : PF_ERR_NOMEM;
  int p = res->n_free;
  for (int i = 0; i < p && st == PF_OK; i++)
    for (int j = i + 1; j < p && st == PF_OK; j++) {
      double r = res->corr[i * p + j];
      if (!(fabs(r) > PF_FIT_CORR_LISTED)) continue;
      struct pf_json *e = pf_json_array();
      st = e ? pf_json_add_string(e, NULL, res->param[i].qname) : PF_ERR_NOMEM;
      if (st == PF_OK) st = pf_json_add_string(e, NULL, res->param[j].qname);
      if (st == PF_OK) st = pf_json_add_number(e, NULL, r);
      if (st == PF_OK) st = pf_json_add(arr, NULL, e);
      else pf_json_free(e);
    }
  if (st == PF_OK) st = pf_json_add_number(o, "high_correlation_threshold", PF_FIT_CORR_LISTED);
  if (st == PF_OK) return pf_json_add(o, "high_correlations", arr);
  pf_json_free(arr);
  return st;
}

/* "statistics": lmfit's fit statistics (docs/fitting.md, "Statistics"). */
static enum pf_status add_statistics(struct pf_json *root, const struct pf_fit_result *res) {
  struct pf_json *o = pf_json_object();
  if (o == NULL) return PF_ERR_NOMEM;
  enum pf_status st = pf_json_add_number(o, "samples", res->n_data_total);
  if (st == PF_OK) st = pf_json_add_number(o, "free_parameters", res->n_free);
  if (st == PF_OK) st = pf_json_add_number(o, "dof", res->dof);
  if (st == PF_OK) st = pf_json_add_number(o, "ssr_mmHg2", res->ssr_mmhg2);
  if (st == PF_OK)
    st = pf_json_add_number_or_reason(o, "noise_mmHg", res->noise_mmhg, "no degrees of freedom");
  if (st == PF_OK)
    st = pf_json_add_string(o, "noise_source", res->noise_given ? "given (--noise-mmHg)"
                                                                : "estimated from the residual");
  if (st == PF_OK) st = pf_json_add_number(o, "chi2", res->chi2);
  if (st == PF_OK)
    st = pf_json_add_number_or_reason(o, "redchi2", res->redchi2, "no degrees of freedom");
  if (st == PF_OK) st = pf_json_add_number(o, "aic", res->aic);
  if (st == PF_OK) st = pf_json_add_number(o, "bic", res->bic);
  if (st == PF_OK) st = pf_json_add_string(o, "definitions", pf_fit_stats_definition());
  if (st == PF_OK) st = add_corr_pairs(o, res);
  if (st == PF_OK) return pf_json_add(root, "statistics", o);
  pf_json_free(o);
  return st;
}

const char *pf_fit_term_model_status(const struct pf_fit_term_model *t) {
  switch (t->status) {
    case PF_FIT_OK: return t->flags ? "flagged" : "ok";
    case PF_FIT_NOT_CONVERGED: return "not_converged";
    case PF_FIT_FAILED: return "failed";
  }
  return "failed";
}

/* "term_selection" of --terms auto: each candidate's counts, SSR, k, AIC,
 * BIC and status, and the kept one. */
static enum pf_status add_term_selection(struct pf_json *root, const struct pf_fit_result *res,
                                         const struct pf_fit_run_info *info) {
  if (res->n_term_models == 0) return PF_OK;
  struct pf_json *o = pf_json_object(), *tab = pf_json_array();
  enum pf_status st = o && tab ? PF_OK : PF_ERR_NOMEM;
  if (st == PF_OK) st = pf_json_add_string(o, "method", "lowest BIC of 1..K terms per site");
  for (int i = 0; i < res->n_term_models && st == PF_OK; i++) {
    const struct pf_fit_term_model *t = &res->term_model[i];
    struct pf_json *e = pf_json_object(), *terms = pf_json_object();
    st = e && terms ? PF_OK : PF_ERR_NOMEM;
    for (int d = 0; d < info->n_inputs && st == PF_OK; d++)
      st = pf_json_add_number(terms, res->fitted.site[info->input[d].site].name, t->terms[d]);
    if (st == PF_OK) { st = pf_json_add(e, "terms", terms); terms = NULL; }
    if (st == PF_OK)
      st = pf_json_add_number_or_reason(e, "ssr_mmHg2", t->ssr_mmhg2, "the fit failed");
    if (st == PF_OK) st = pf_json_add_number(e, "k", t->n_free);
    if (st == PF_OK) st = pf_json_add_number_or_reason(e, "aic", t->aic, "the fit failed");
    if (st == PF_OK) st = pf_json_add_number_or_reason(e, "bic", t->bic, "the fit failed");
    if (st == PF_OK) st = pf_json_add_string(e, "status", pf_fit_term_model_status(t));
    if (st == PF_OK) st = pf_json_add_bool(e, "kept", i == res->term_model_kept);
    pf_json_free(terms);
    if (st == PF_OK) st = pf_json_add(tab, NULL, e);
    else pf_json_free(e);
  }
  if (st == PF_OK) { st = pf_json_add(o, "candidates", tab); tab = NULL; }
  if (st == PF_OK) { st = pf_json_add(root, "term_selection", o); o = NULL; }
  pf_json_free(tab);
  pf_json_free(o);
  return st;
}

/* The inputs with their hashes and what the input layer found. */
static enum pf_status add_inputs(struct pf_json *root, const struct pf_fit_run_info *info,
                                 const struct pf_params *p) {
  struct pf_json *arr = pf_json_array();
  if (arr == NULL) return PF_ERR_NOMEM;
  enum pf_status st = PF_OK;
  for (int i = 0; i < info->n_inputs && st == PF_OK; i++) {
    const struct pf_fit_input *in = &info->input[i];
    struct pf_json *o = pf_json_object(), *w = pf_json_array();
    if (o == NULL || w == NULL) { pf_json_free(o); pf_json_free(w); st = PF_ERR_NOMEM; break; }
    st = pf_json_add_string(o, "site", p->site[in->site].name);
    if (st == PF_OK) st = pf_json_add_string(o, "path", in->path);
    if (st == PF_OK) st = pf_json_add_string(o, "sha256", in->sha256);
    if (st == PF_OK) st = pf_json_add_number(o, "fitted_rate_hz", in->beat->rate_hz);
    if (st == PF_OK) st = pf_json_add_number(o, "fitted_samples", (double)in->beat->n);
    if (st == PF_OK && in->rep) {
      st = pf_json_add_number(o, "recording_rate_hz", in->rep->rate_hz);
      if (st == PF_OK) st = pf_json_add_number(o, "beats_found", in->rep->beats_found);
      if (st == PF_OK) st = pf_json_add_number(o, "beats_used", in->rep->beats_used);
      for (int k = 0; k < in->rep->n_warnings && st == PF_OK; k++)
        st = pf_json_add_string(w, NULL, in->rep->warning[k]);
    }
    if (st == PF_OK) { st = pf_json_add(o, "warnings", w); w = NULL; }
    pf_json_free(w);
    if (st == PF_OK) st = pf_json_add(arr, NULL, o);
    else pf_json_free(o);
  }
  if (st == PF_OK) st = pf_json_add(root, "inputs", arr);
  else pf_json_free(arr);
  if (st != PF_OK || info->n_velocity == 0) return st;
  /* The velocity recordings: file, hash, unit and how it was found. */
  arr = pf_json_array();
  if (arr == NULL) return PF_ERR_NOMEM;
  for (int k = 0; k < info->n_velocity && st == PF_OK; k++) {
    const struct pf_fit_velocity_input *v = &info->velocity[k];
    struct pf_json *o = pf_json_object();
    if (o == NULL) { st = PF_ERR_NOMEM; break; }
    st = pf_json_add_string(o, "site", p->site[v->site].name);
    if (st == PF_OK) st = pf_json_add_string(o, "path", v->path);
    if (st == PF_OK) st = pf_json_add_string(o, "sha256", v->sha256);
    if (st == PF_OK) st = pf_json_add_string(o, "unit", v->beat->unit);
    if (st == PF_OK)
      st = pf_json_add_string(o, "unit_from", v->beat->unit_from_magnitude ? "magnitude" : "header");
    if (st == PF_OK) st = pf_json_add_number(o, "samples", (double)v->beat->n);
    if (st == PF_OK) st = pf_json_add_number(o, "rate_hz", v->beat->rate_hz);
    if (st == PF_OK) st = pf_json_add_number(o, "period_s", v->beat->period_s);
    if (st == PF_OK) st = pf_json_add(arr, NULL, o);
    else pf_json_free(o);
  }
  if (st == PF_OK) return pf_json_add(root, "velocity_inputs", arr);
  pf_json_free(arr);
  return st;
}

/* Run settings, timing and start statistics. */
static enum pf_status add_run(struct pf_json *root, const struct pf_fit_result *res,
                              const struct pf_fit_run_info *info) {
  const struct pf_fit_options *o = info->opt;
  struct pf_json *pf = pf_json_object(), *ss = pf_json_object();
  enum pf_status st = pf && ss ? PF_OK : PF_ERR_NOMEM;
  if (st == PF_OK) st = pf_json_add_string(pf, "path", info->params_path);
  if (st == PF_OK) st = pf_json_add_string(pf, "sha256", info->params_sha256);
  if (st == PF_OK) { st = pf_json_add(root, "parameter_file", pf); pf = NULL; }
  if (st == PF_OK) st = pf_json_add_number(root, "seed", (double)o->seed);
  if (st == PF_OK) st = pf_json_add_number(root, "tries", res->tries > 1 ? res->tries : 1);
  if (st == PF_OK && res->tries > 1) { /* the RMSE of each seeded fit, seed first */
    struct pf_json *tr = pf_json_array();
    st = tr ? PF_OK : PF_ERR_NOMEM;
    for (int k = 0; k < res->tries && st == PF_OK; k++)
      st = pf_json_add_number(tr, NULL, res->try_rmse_mmhg[k]);
    if (st == PF_OK) st = pf_json_add(root, "try_rmse_mmHg", tr);
    else pf_json_free(tr);
  }
  if (st == PF_OK) st = pf_json_add_string(root, "algorithm", o->algorithm);
  if (st == PF_OK) st = pf_json_add_number(root, "evaluations", (double)res->evaluations);
  if (st == PF_OK) st = pf_json_add_number(root, "time_s", res->time_s);
  if (st == PF_OK) st = pf_json_add_number(ss, "starts", res->starts);
  if (st == PF_OK) st = pf_json_add_number(ss, "at_best", res->starts_at_best);
  if (st == PF_OK) st = pf_json_add_number(ss, "optimum_confirmed_by", res->optimum_confirmed_by);
  if (st == PF_OK) st = pf_json_add_number(ss, "rmse_min_mmHg", res->start_rmse_min);
  if (st == PF_OK) st = pf_json_add_number(ss, "rmse_median_mmHg", res->start_rmse_median);
  if (st == PF_OK) st = pf_json_add_number(ss, "rmse_max_mmHg", res->start_rmse_max);
  if (st == PF_OK) st = pf_json_add_string(ss, "best_local_result", res->local_result);
  if (st == PF_OK) st = pf_json_add_string(ss, "polish_result", res->polish_result);
  if (st == PF_OK) { st = pf_json_add(root, "start_statistics", ss); ss = NULL; }
  if (st == PF_OK) st = pf_json_add_string(root, "degeneracy", res->degeneracy);
  if (st == PF_OK) { /* why a converged fit is not plain ok (docs/cli.md, "Fit status") */
    struct pf_json *fl = pf_json_array();
    st = fl ? PF_OK : PF_ERR_NOMEM;
    for (int b = 0; b < PF_FIT_N_FLAGS && st == PF_OK; b++)
      if (res->flags & (1u << b)) st = pf_json_add_string(fl, NULL, pf_fit_flag_name(1u << b));
    if (st == PF_OK) st = pf_json_add(root, "flags", fl);
    else pf_json_free(fl);
  }
  if (st == PF_OK) st = pf_json_add_string(root, "flag_detail", res->flag_detail);
  if (st == PF_OK) /* the search's optimum past a bound, before the fit was held inside */
    st = isfinite(res->free_rmse_mmhg) ? pf_json_add_number(root, "free_rmse_mmHg", res->free_rmse_mmhg)
                                       : pf_json_add_null(root, "free_rmse_mmHg");
  if (st == PF_OK) st = pf_json_add_number_or_reason(root, "jacobian_condition", res->rank_cond,
                                                     "singular Jacobian");
  pf_json_free(pf);
  pf_json_free(ss);
  return st;
}

enum pf_status pf_fit_write_report(FILE *f, const struct pf_fit_result *res,
                                   const struct pf_fit_run_info *info) {
  struct pf_json *root = pf_json_object();
  if (root == NULL) return PF_ERR_NOMEM;
  enum pf_status st = pf_json_add_number(root, "schema_version", PF_REPORT_SCHEMA_VERSION);
  if (st == PF_OK) st = pf_json_add_string(root, "tool", "pulsefit");
  if (st == PF_OK) st = pf_json_add_string(root, "tool_version", info->tool_version);
  if (st == PF_OK) st = pf_json_add_string(root, "status", pf_fit_result_status(res));
  if (st == PF_OK) st = pf_json_add_string(root, "message", res->message);
  if (st == PF_OK) st = add_inputs(root, info, &res->fitted);
  if (st == PF_OK) st = add_run(root, res, info);
  if (st == PF_OK && res->status != PF_FIT_FAILED) st = add_statistics(root, res);
  if (st == PF_OK) st = add_term_selection(root, res, info);
  if (st == PF_OK && res->status != PF_FIT_FAILED) st = add_sites(root, res);
  if (st == PF_OK) st = add_params(root, res);
  if (st == PF_OK && res->status != PF_FIT_FAILED) st = add_corr(root, res);
  if (st == PF_OK) st = pf_json_write(root, f);
  pf_json_free(root);
  return st;
}

/* The velocity rows of the residuals CSV: "SITE.u" (the site's first
 * recording), "SITE.u2", ...; the pressure cells empty. */
static enum pf_status velocity_residuals(FILE *f, const struct pf_fit_result *res,
                                         const struct pf_fit_run_info *info) {
  for (int k = 0; k < info->n_velocity; k++) {
    const struct pf_fit_velocity_input *v = &info->velocity[k];
    int nth = 1;
    for (int j = 0; j < k; j++) nth += info->velocity[j].site == v->site;
    char name[PF_NAME_MAX + 16];
    snprintf(name, sizeof name, nth > 1 ? "%s.u%d" : "%s.u", res->fitted.site[v->site].name, nth);
    struct pf_model m;
    double *u = malloc(sizeof(double) * v->beat->n);
    if (u == NULL) return PF_ERR_NOMEM;
    struct pf_model_out out = {.u_m_s = u};
    enum pf_status st = pf_model_init(&m, &res->fitted, v->site, NULL);
    if (st == PF_OK) st = pf_model_eval(&m, v->beat->t_s, v->beat->n, &out);
    for (size_t j = 0; j < v->beat->n && st == PF_OK; j++) {
      pf_csv_put_number(f, v->beat->t_s[j], 1);
      pf_csv_put_text(f, name, 0);
      for (int e = 0; e < 3; e++) pf_csv_put_text(f, "", 0);
      pf_csv_put_number(f, v->beat->u_m_s[j], 0);
      pf_csv_put_number(f, u[j], 0);
      pf_csv_put_number(f, u[j] - v->beat->u_m_s[j], 0);
      pf_csv_end_row(f);
    }
    free(u);
    if (st != PF_OK) return st;
  }
  return PF_OK;
}

enum pf_status pf_fit_write_residuals(FILE *f, const struct pf_fit_result *res,
                                      const struct pf_fit_run_info *info) {
  const char *head[] = {"t_s", "site", "measured_mmHg", "fitted_mmHg", "residual_mmHg",
                        "measured_m_s", "fitted_m_s", "residual_m_s"};
  int nh = info->n_velocity > 0 ? 8 : 5;
  for (int i = 0; i < nh; i++) pf_csv_put_text(f, head[i], i == 0);
  pf_csv_end_row(f);
  for (int i = 0; i < info->n_inputs; i++) {
    const struct pf_beat *b = info->input[i].beat;
    struct pf_model m;
    double *P = malloc(sizeof(double) * b->n);
    if (P == NULL) return PF_ERR_NOMEM;
    struct pf_model_out out = {.P_mmHg = P};
    enum pf_status st = pf_model_init(&m, &res->fitted, info->input[i].site, NULL);
    if (st == PF_OK) st = pf_model_eval(&m, b->t_s, b->n, &out);
    for (size_t j = 0; j < b->n && st == PF_OK; j++) {
      pf_csv_put_number(f, b->t_s[j], 1);
      pf_csv_put_text(f, res->fitted.site[info->input[i].site].name, 0);
      pf_csv_put_number(f, b->p_mmhg[j], 0);
      pf_csv_put_number(f, P[j], 0);
      pf_csv_put_number(f, P[j] - b->p_mmhg[j], 0);
      for (int e = 0; e < nh - 5; e++) pf_csv_put_text(f, "", 0);
      pf_csv_end_row(f);
    }
    free(P);
    if (st != PF_OK) return st;
  }
  enum pf_status vs = velocity_residuals(f, res, info);
  if (vs != PF_OK) return vs;
  return ferror(f) ? PF_ERR_IO : PF_OK;
}

/* Arrays of one site's picture. */
struct site_curves {
  size_t nd;                          /* dense points */
  double *block;                      /* one allocation */
  double *td, *P, *base, *mPb, *Pc, *u, *res; /* dense curves; res at samples */
  double *uterm[PF_MAX_TERMS];        /* dense flow of each term */
  char label[PF_MAX_TERMS][PF_NAME_MAX + 8]; /* legend of each term */
  char title[3][96];                  /* legends with the site name */
};

/* Evaluates the fitted model of input i densely for the picture. */
static enum pf_status site_curves(const struct pf_fit_result *res, const struct pf_fit_input *in,
                                  struct site_curves *c, struct pf_model *m) {
  const struct pf_beat *b = in->beat;
  enum pf_status st = pf_model_init(m, &res->fitted, in->site, NULL);
  if (st != PF_OK) return st;
  c->nd = (b->n - 1) * PF_FIT_DENSE_MIN + 1;
  c->block = malloc(sizeof(double) * (c->nd * (6 + (size_t)m->n_terms) + b->n));
  if (c->block == NULL) return PF_ERR_NOMEM;
  double *q = c->block;
  double **arr[] = {&c->td, &c->P, &c->base, &c->mPb, &c->Pc, &c->u};
  for (int i = 0; i < 6; i++, q += c->nd) *arr[i] = q;
  for (int i = 0; i < m->n_terms; i++, q += c->nd) c->uterm[i] = q;
  c->res = q;
  double dt = (b->t_s[b->n - 1] - b->t_s[0]) / (double)(c->nd - 1);
  for (size_t j = 0; j < c->nd; j++) c->td[j] = b->t_s[0] + (double)j * dt;
  struct pf_model_out out = {c->P, c->base, c->mPb, c->Pc, c->u, c->uterm, NULL, NULL};
  if ((st = pf_model_eval(m, c->td, c->nd, &out)) != PF_OK) return st;
  for (size_t j = 0; j < c->nd; j++) {
    c->base[j] += m->P_ref_Pa / PF_PA_PER_MMHG;
    c->mPb[j] = -c->mPb[j];
  }
  double Ps[1] = {0}, P1[1] = {0};
  struct pf_model_out o1 = {.P_mmHg = P1, .Ps_mmHg = Ps};
  for (size_t j = 0; j < b->n && st == PF_OK; j++) {
    st = pf_model_eval(m, &b->t_s[j], 1, &o1);
    c->res[j] = P1[0] - b->p_mmhg[j];
  }
  return st;
}

/* The four panels of one site. */
static void site_panels(const struct pf_fit_result *res, const struct pf_fit_input *in,
                        struct site_curves *c, const struct pf_model *m,
                        struct pf_plot_series *s, struct pf_plot_panel *pan) {
  const char *site = res->fitted.site[in->site].name;
  const struct pf_beat *b = in->beat;
  /* Legends in words; docs/formats.md ("The plot") gives each one's
   * equation: fitted pressure P (Eq. 21), solitary pulse P_s + P_ref
   * (Eq. 59), Bernoulli -P_b and convective P_c (Eq. 21), mean flow <u>
   * and its terms (Eq. 60). */
  snprintf(c->title[0], sizeof c->title[0], "%s measured", site);
  snprintf(c->title[1], sizeof c->title[1], "fitted pressure");
  snprintf(c->title[2], sizeof c->title[2], "solitary pulse + reference");
  s[0] = (struct pf_plot_series){c->title[0], b->t_s, b->p_mmhg, b->n, PF_PLOT_POINTS, -1};
  s[1] = (struct pf_plot_series){c->title[1], c->td, c->P, c->nd, PF_PLOT_LINE, 1};
  s[2] = (struct pf_plot_series){c->title[2], c->td, c->base, c->nd, PF_PLOT_DASHED, 2};
  s[3] = (struct pf_plot_series){"Bernoulli (negative)", c->td, c->mPb, c->nd, PF_PLOT_LINE, 3};
  s[4] = (struct pf_plot_series){"convective", c->td, c->Pc, c->nd, PF_PLOT_LINE, 4};
  s[5] = (struct pf_plot_series){"mean flow velocity", c->td, c->u, c->nd, PF_PLOT_LINE, -1};
  int ns = 6;
  for (int i = 0; i < m->n_terms && ns < PF_PLOT_MAX_SERIES - 1; i++) {
    snprintf(c->label[i], sizeof c->label[i], "flow of term %s", res->fitted.term[m->term[i]].name);
    s[ns++] = (struct pf_plot_series){c->label[i], c->td, c->uterm[i], c->nd, PF_PLOT_DASHED, 5 + i};
  }
  s[ns] = (struct pf_plot_series){"residual", b->t_s, c->res, b->n, PF_PLOT_POINTS, 1};
  pan[0] = (struct pf_plot_panel){NULL, "pressure (mmHg)", s, 3, 3.0, 0};
  pan[1] = (struct pf_plot_panel){NULL, "parts (mmHg)", s + 3, 2, 1.4, 0};
  pan[2] = (struct pf_plot_panel){NULL, "flow (m/s)", s + 5, ns - 5, 1.4, 0};
  pan[3] = (struct pf_plot_panel){"time (s)", "residual (mmHg)", s + ns, 1, 1.0, 0};
}

/* The last part of a path. */
static const char *base_name(const char *path) {
  const char *b = strrchr(path, '/');
  return b ? b + 1 : path;
}

/* "[a, b] u [c, d] m/s, verdict" of a site's u_c set into buf. */
static void uc_set_text(char *buf, size_t size, const struct pf_fit_site *s) {
  size_t len = 0;
  buf[0] = '\0';
  for (int k = 0; k < s->u_c_n_sets && len < size; k++)
    len += (size_t)snprintf(buf + len, size - len, "%s[%.3g, %.3g]", k ? " u " : "",
                            s->u_c_set[k][0], s->u_c_set[k][1]);
  if (len < size)
    snprintf(buf + len, size - len, "%s%s", s->u_c_n_sets ? " m/s, " : "no 95% set, ",
             pf_uc_ident_name(s->u_c_ident));
}

/* The plot's title: the file, the status, and per site u_c with its 95%
 * set and verdict. */
static void fit_title(char *title, size_t size, const struct pf_fit_result *res,
                      const struct pf_fit_run_info *info) {
  size_t len = (size_t)snprintf(title, size, "%s: %s, RMSE %.3g mmHg",
                                info->n_inputs > 0 ? base_name(info->input[0].path) : "pulsefit fit",
                                pf_fit_result_status(res),
                                res->n_sites > 0 ? res->site[0].rmse_mmhg : NAN);
  for (int d = 0; d < res->n_sites && len < size; d++) {
    const struct pf_fit_site *s = &res->site[d];
    const struct pf_param *uc = &res->fitted.site[s->site].p[PF_SITE_U_C];
    if (!uc->is_free) continue;
    char set[200];
    uc_set_text(set, sizeof set, s);
    len += (size_t)snprintf(title + len, size - len, "; %s%su_c %.3g m/s, %s",
                            res->n_sites > 1 ? res->fitted.site[s->site].name : "",
                            res->n_sites > 1 ? " " : "", uc->value, set);
  }
}

/* 1 when some site has a global u_c profile (and so a profile plot). */
static int has_profile(const struct pf_fit_result *res) {
  int any = 0;
  for (int d = 0; d < res->n_sites; d++)
    any |= res->site[d].u_c_n_profile > 0 && res->site[d].u_c_profile_ssr_min > 0 && res->dof > 0;
  for (int k = 0; k < res->n_profiled; k++)
    any |= res->profiled[k].n > 0 && res->profiled[k].ssr_min > 0 && res->dof > 0;
  return any;
}

/* The u_c profile plot into out (staged), or in place when out is NULL. */
static enum pf_status profile_plot(struct pf_out *out, const char *path, enum pf_plot_format fmt,
                                   const struct pf_fit_result *res,
                                   const struct pf_fit_run_info *info, struct pf_error *err) {
  /* Per site: the profile as the F statistic (SSR - SSR_min)/(SSR_min/dof),
   * its threshold F(0.95; 1, dof), and the set drawn along the axis. */
#define NPAN (PF_FIT_MAX_DATA + PF_FIT_MAX_PROFILED)
  struct pf_plot_series s[NPAN][3];
  struct pf_plot_panel pan[NPAN];
  if (!has_profile(res)) return PF_OK;
  double *buf = malloc(sizeof(double) * NPAN * (2 * PF_FIT_PROFILE_MAX + 2 + 6 * PF_FIT_UC_MAX_SETS));
  char ylab[NPAN][96], lab[NPAN][300], xlab[NPAN][PF_NAME_MAX + 40];
  if (buf == NULL) return pf_error_set(err, PF_ERR_NOMEM, path, 0, "out of memory");
  int n = 0;
  double *q = buf;
  for (int d = 0; d < res->n_sites; d++) {
    const struct pf_fit_site *si = &res->site[d];
    if (si->u_c_n_profile == 0 || !(si->u_c_profile_ssr_min > 0) || res->dof <= 0) continue;
    double scale = si->u_c_profile_ssr_min / res->dof, *F = q, *tx = F + si->u_c_n_profile,
           *ty = tx + 2, *sx = ty + 2, *sy = sx + 3 * PF_FIT_UC_MAX_SETS;
    q = sy + 3 * PF_FIT_UC_MAX_SETS;
    double cap = 25.0 * (si->u_c_profile_threshold - si->u_c_profile_ssr_min) / scale;
    for (int i = 0; i < si->u_c_n_profile; i++) /* capped: the threshold region stays legible */
      F[i] = fmin((si->u_c_profile_ssr[i] - si->u_c_profile_ssr_min) / scale, cap);
    tx[0] = si->u_c_profile_u[0];
    tx[1] = si->u_c_profile_u[si->u_c_n_profile - 1];
    ty[0] = ty[1] = (si->u_c_profile_threshold - si->u_c_profile_ssr_min) / scale;
    int m = 0;
    for (int k = 0; k < si->u_c_n_sets; k++) { /* segments at 0, broken by NaN */
      sx[m] = si->u_c_set[k][0];
      sx[m + 1] = si->u_c_set[k][1];
      sx[m + 2] = NAN;
      sy[m] = sy[m + 1] = 0;
      sy[m + 2] = NAN;
      m += 3;
    }
    char set[200];
    uc_set_text(set, sizeof set, si);
    snprintf(lab[n], sizeof lab[n], "95%% set %s", set);
    snprintf(ylab[n], sizeof ylab[n], "%s: SSR rise / residual variance (capped)",
             res->fitted.site[si->site].name);
    s[n][0] = (struct pf_plot_series){"profile (everything else re-fitted)", si->u_c_profile_u, F,
                                      (size_t)si->u_c_n_profile, PF_PLOT_LINE, 1};
    s[n][1] = (struct pf_plot_series){"95% threshold", tx, ty, 2, PF_PLOT_DASHED, -1};
    s[n][2] = (struct pf_plot_series){lab[n], sx, sy, (size_t)m, PF_PLOT_LINE, 3};
    pan[n] = (struct pf_plot_panel){"u_c (m/s)", ylab[n], s[n], 3, 1.0, 1};
    n++;
  }
  /* The named profiles (--profile NAME), a panel each while there is room. */
  for (int k = 0; k < res->n_profiled && n < PF_PLOT_MAX_PANELS && n < NPAN; k++) {
    const struct pf_fit_param_profile *g = &res->profiled[k];
    if (g->n == 0 || !(g->ssr_min > 0) || res->dof <= 0) continue;
    double scale = g->ssr_min / res->dof, *F = q, *tx = F + g->n, *ty = tx + 2,
           *sx = ty + 2, *sy = sx + 3 * PF_FIT_UC_MAX_SETS;
    q = sy + 3 * PF_FIT_UC_MAX_SETS;
    double cap = 25.0 * (g->threshold - g->ssr_min) / scale;
    for (int i = 0; i < g->n; i++) F[i] = fmin((g->ssr[i] - g->ssr_min) / scale, cap);
    tx[0] = g->v[0];
    tx[1] = g->v[g->n - 1];
    ty[0] = ty[1] = (g->threshold - g->ssr_min) / scale;
    int m = 0;
    size_t len = 0;
    char set[200] = "";
    for (int j = 0; j < g->n_sets; j++) {
      sx[m] = g->set[j][0];
      sx[m + 1] = g->set[j][1];
      sx[m + 2] = NAN;
      sy[m] = sy[m + 1] = 0;
      sy[m + 2] = NAN;
      m += 3;
      if (len < sizeof set)
        len += (size_t)snprintf(set + len, sizeof set - len, "%s[%.3g, %.3g]", j ? " u " : "",
                                g->set[j][0], g->set[j][1]);
    }
    const struct pf_fit_param *e = free_entry(res, g->qname);
    snprintf(lab[n], sizeof lab[n], "95%% set %s, %s", g->n_sets ? set : "none",
             pf_uc_ident_name(g->ident));
    snprintf(xlab[n], sizeof xlab[n], "%s (%s)", g->qname,
             e && e->info && e->info->si_unit[0] ? e->info->si_unit : "1");
    snprintf(ylab[n], sizeof ylab[n], "%s: SSR rise / residual variance (capped)", g->qname);
    s[n][0] = (struct pf_plot_series){"profile (everything else re-fitted)", g->v, F,
                                      (size_t)g->n, PF_PLOT_LINE, 1};
    s[n][1] = (struct pf_plot_series){"95% threshold", tx, ty, 2, PF_PLOT_DASHED, -1};
    s[n][2] = (struct pf_plot_series){lab[n], sx, sy, (size_t)m, PF_PLOT_LINE, 3};
    pan[n] = (struct pf_plot_panel){xlab[n], ylab[n], s[n], 3, 1.0, 1};
    n++;
  }
#undef NPAN
  enum pf_status st = PF_OK;
  char title[300];
  snprintf(title, sizeof title, res->n_profiled ? "%s: profile likelihoods" : "%s: profile likelihood of u_c",
           info->n_inputs > 0 ? base_name(info->input[0].path) : "pulsefit fit");
  if (n > 0)
    st = out != NULL ? pf_plot_write_staged(out, path, fmt, title, pan, n, err)
                     : pf_plot_write(path, fmt, title, pan, n, err);
  free(buf);
  return st;
}

enum pf_status pf_fit_write_profile_plot(const char *path, enum pf_plot_format fmt,
                                         const struct pf_fit_result *res,
                                         const struct pf_fit_run_info *info,
                                         struct pf_error *err) {
  return profile_plot(NULL, path, fmt, res, info, err);
}

/* The velocity panel of a site with velocity recordings (docs/formats.md,
 * "The plot"): each recording's samples, the fitted mean velocity <u>
 * (Eq. 60) on the dense grid, and each recording's residuals, all in m/s.
 * Appends it to pan (*np panels so far); *vres gets the residual arrays. */
static enum pf_status velocity_panel(const struct pf_fit_result *res,
                                     const struct pf_fit_run_info *info, int site,
                                     struct site_curves *c, struct pf_plot_series *sv,
                                     double **vres, struct pf_plot_panel *pan, int *np) {
  size_t total = 0;
  int nk = 0;
  for (int k = 0; k < info->n_velocity; k++)
    if (info->velocity[k].site == site) total += info->velocity[k].beat->n;
  if (total == 0 || *np >= PF_PLOT_MAX_PANELS) return PF_OK;
  double *r = *vres = malloc(sizeof(double) * total);
  if (r == NULL) return PF_ERR_NOMEM;
  struct pf_model m;
  enum pf_status st = pf_model_init(&m, &res->fitted, site, NULL);
  int ns = 0;
  static const char *const meas[PF_FIT_MAX_VELOCITY] = {
      "velocity measured", "velocity measured (2)", "velocity measured (3)",
      "velocity measured (4)"};
  static const char *const resid[PF_FIT_MAX_VELOCITY] = {
      "velocity residual", "velocity residual (2)", "velocity residual (3)",
      "velocity residual (4)"};
  sv[ns++] = (struct pf_plot_series){"fitted mean velocity", c->td, c->u, c->nd, PF_PLOT_LINE, 1};
  for (int k = 0; k < info->n_velocity && st == PF_OK && nk < PF_FIT_MAX_VELOCITY; k++) {
    const struct pf_velocity_beat *v = info->velocity[k].beat;
    if (info->velocity[k].site != site) continue;
    struct pf_model_out out = {.u_m_s = r};
    st = pf_model_eval(&m, v->t_s, v->n, &out);
    for (size_t j = 0; j < v->n && st == PF_OK; j++) r[j] -= v->u_m_s[j];
    sv[ns++] = (struct pf_plot_series){meas[nk], v->t_s, v->u_m_s, v->n, PF_PLOT_POINTS, -1};
    sv[ns++] = (struct pf_plot_series){resid[nk], v->t_s, r, v->n, PF_PLOT_POINTS, 3 + nk};
    r += v->n;
    nk++;
  }
  if (st != PF_OK) return st;
  pan[(*np)++] = (struct pf_plot_panel){NULL, "velocity (m/s)", sv, ns, 1.6, 0};
  return PF_OK;
}

/* The picture of the fit into out (staged: pf_plot_write_staged), or
 * written in place when out is NULL. */
static enum pf_status fit_plot(struct pf_out *out, const char *path, enum pf_plot_format fmt,
                               const struct pf_fit_result *res,
                               const struct pf_fit_run_info *info, struct pf_error *err) {
  struct site_curves c[2] = {0};
  struct pf_model m[2];
  struct pf_plot_series s[2][PF_PLOT_MAX_SERIES], sv[2][2 * PF_FIT_MAX_VELOCITY + 1];
  struct pf_plot_panel pan[PF_PLOT_MAX_PANELS];
  double *vres[2] = {NULL, NULL};
  int n = info->n_inputs < 2 ? info->n_inputs : 2, np = 0;
  enum pf_status st = PF_OK;
  for (int i = 0; i < n && st == PF_OK; i++) {
    st = site_curves(res, &info->input[i], &c[i], &m[i]);
    if (st == PF_OK) site_panels(res, &info->input[i], &c[i], &m[i], s[i], pan + np);
    if (st == PF_OK) np += 4;
    if (st == PF_OK) st = velocity_panel(res, info, info->input[i].site, &c[i], sv[i], &vres[i],
                                         pan, &np);
  }
  char title[400];
  fit_title(title, sizeof title, res, info);
  if (st == PF_OK)
    st = out != NULL ? pf_plot_write_staged(out, path, fmt, title, pan, np, err)
                     : pf_plot_write(path, fmt, title, pan, np, err);
  else pf_error_set(err, st, path, 0, "cannot evaluate the fitted model for the plot");
  for (int i = 0; i < 2; i++) {
    free(c[i].block);
    free(vres[i]);
  }
  return st;
}

enum pf_status pf_fit_write_plot(const char *path, enum pf_plot_format fmt,
                                 const struct pf_fit_result *res,
                                 const struct pf_fit_run_info *info, struct pf_error *err) {
  return fit_plot(NULL, path, fmt, res, info, err);
}

/* STEM.ini: the fitted parameters as a parameter file. */
static enum pf_status write_fitted_ini(FILE *f, const struct pf_fit_result *res) {
  struct pf_params *p = malloc(sizeof *p);
  if (p == NULL) return PF_ERR_NOMEM;
  *p = res->fitted; /* every bound as declared: a fit never leaves them (docs/fitting.md) */
  enum pf_status st = pf_params_write(p, f);
  free(p);
  return st;
}

/* Writes one output into a finished, unpublished temporary file (o). */
static enum pf_status write_one(struct pf_out *o, const char *path,
                                const struct pf_fit_result *res,
                                const struct pf_fit_run_info *info, int kind,
                                struct pf_error *err) {
  enum pf_status st = pf_out_open(o, path, err);
  if (st != PF_OK) return st;
  errno = 0;
  if (kind == 0) st = pf_fit_write_report(o->f, res, info);
  else if (kind == 1) st = write_fitted_ini(o->f, res);
  else st = pf_fit_write_residuals(o->f, res, info);
  if (st != PF_OK) {
    int e = errno; /* the failed write's reason (ENOSPC, EIO), 0 if none */
    pf_out_abort(o);
    return pf_error_set(err, st, path, 0, "cannot write output: %s",
                        st == PF_ERR_IO && e != 0 ? strerror(e) : pf_status_string(st));
  }
  return pf_out_finish(o, err);
}

enum pf_status pf_fit_write_all(const char *outdir, const char *stem, enum pf_plot_format fmt,
                                const struct pf_fit_result *res,
                                const struct pf_fit_run_info *info, struct pf_error *err) {
  return pf_fit_write_set(outdir, stem, fmt, res, info, NULL, NULL, err);
}

enum pf_status pf_fit_write_set(const char *outdir, const char *stem, enum pf_plot_format fmt,
                                const struct pf_fit_result *res,
                                const struct pf_fit_run_info *info,
                                const volatile sig_atomic_t *stop,
                                volatile sig_atomic_t *writing, struct pf_error *err) {
  const char *ext[5] = {".json", ".ini", ".residuals.csv",
                        fmt == PF_PLOT_SVG ? ".svg" : ".png",
                        fmt == PF_PLOT_SVG ? ".u_c_profile.svg" : ".u_c_profile.png"};
  char path[5][4096];
  for (int k = 0; k < 5; k++) {
    snprintf(path[k], sizeof path[k], "%s/%s%s", outdir, stem, ext[k]);
    int clash = pf_same_file(path[k], info->params_path);
    for (int i = 0; i < info->n_inputs; i++) clash |= pf_same_file(path[k], info->input[i].path);
    if (clash)
      return pf_error_set(err, PF_ERR_INVALID, path[k], 0,
                          "refusing to overwrite an input file with an output");
  }
  /* All four into temporary files first, then renamed into place together:
   * a failure (a plot that cannot be drawn, a full disk) or a stop request
   * leaves no part of a new set. */
  struct pf_out o[5];
  int published[5] = {0};
  memset(o, 0, sizeof o);
  int n = res->status == PF_FIT_FAILED ? 3 : has_profile(res) ? 5 : 4;
  if (writing) *writing = 1;
  enum pf_status st = PF_OK;
  for (int k = 0; k < 3 && st == PF_OK; k++) st = write_one(&o[k], path[k], res, info, k, err);
  if (st == PF_OK && n >= 4) st = fit_plot(&o[3], path[3], fmt, res, info, err);
  if (st == PF_OK && n == 5) st = profile_plot(&o[4], path[4], fmt, res, info, err);
  if (st == PF_OK && stop != NULL && *stop)
    st = pf_error_set(err, PF_ERR_IO, outdir, 0, "interrupted: no output written");
  for (int k = 0; k < n && st == PF_OK; k++)
    if ((st = pf_out_publish(&o[k], err)) == PF_OK) published[k] = !o[k].direct;
  if (st != PF_OK)
    for (int k = 0; k < n; k++) {
      if (published[k]) remove(path[k]); /* renamed before the failure: not half a set */
      pf_out_abort(&o[k]);
    }
  if (writing) *writing = 0;
  return st;
}
