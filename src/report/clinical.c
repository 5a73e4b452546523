/* clinical.c: the quality flag of a fitted u_c and the cohort statistics
 * of u_c (clinical.h, docs/clinical-index.md). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "pulsefit/clinical.h"
#include "base/util.h"

void pf_uc_limits_init(struct pf_uc_limits *l) {
  l->max_rmse_mmhg = 1.0;
  l->max_dense_dev_mmhg = 2.0;
  l->max_ci_rel_width = 1.0;
}

double pf_uc_ci_rel_width(const struct pf_uc_site *s) {
  double w = s->ci95_hi_m_s - s->ci95_lo_m_s;
  if (isnan(s->u_c_m_s) || isnan(w)) return NAN;
  return s->u_c_m_s == 0 ? INFINITY : w / fabs(s->u_c_m_s);
}

/* Appends "; " (unless first) and the formatted reason to why. */
static void add_reason(char *why, size_t size, const char *text) {
  if (why == NULL || size == 0) return;
  size_t len = strlen(why);
  snprintf(why + len, size - len, "%s%s", len ? "; " : "", text);
}

/* Checks one value against its limit: missing or above is a reason. */
static int check(double v, double limit, const char *what, const char *unit, char *why,
                 size_t size) {
  char text[160];
  if (isnan(v)) snprintf(text, sizeof text, "%s missing", what);
  else if (v > limit) snprintf(text, sizeof text, "%s %.3g%s > %.3g%s", what, v, unit, limit, unit);
  else return 0;
  add_reason(why, size, text);
  return 1;
}

enum pf_uc_flag pf_uc_flag_site(const struct pf_uc_site *s, const struct pf_uc_limits *l,
                                char *why, size_t size) {
  if (why && size) why[0] = '\0';
  if (!s->fitted || isnan(s->u_c_m_s)) {
    add_reason(why, size, s->fitted ? "u_c was not a free parameter" : "not fitted");
    return PF_UC_FAILED;
  }
  int poor = 0;
  if (!s->converged) {
    add_reason(why, size, "not converged");
    poor = 1;
  }
  poor |= check(s->rmse_mmhg, l->max_rmse_mmhg, "rmse", " mmHg", why, size);
  poor |= check(s->dense_max_dev_mmhg, l->max_dense_dev_mmhg, "dense-grid deviation", " mmHg",
                why, size);
  poor |= check(pf_uc_ci_rel_width(s), l->max_ci_rel_width, "CI width/u_c", "", why, size);
  if (s->ident != PF_UC_IDENTIFIED) {
    char text[96];
    snprintf(text, sizeof text, "u_c %s%s", pf_uc_ident_name(s->ident),
             s->ident == PF_UC_NOT_ASSESSED ? " (no global profile)" : ", not identified");
    add_reason(why, size, text);
    poor = 1;
  }
  return poor ? PF_UC_POOR : PF_UC_OK;
}

enum pf_uc_ident pf_uc_ident_parse(const char *name) {
  const enum pf_uc_ident all[] = {PF_UC_IDENTIFIED, PF_UC_BOUNDED_BELOW, PF_UC_BOUNDED_ABOVE,
                                  PF_UC_MULTIMODAL, PF_UC_UNIDENTIFIED};
  for (size_t k = 0; name != NULL && k < sizeof all / sizeof *all; k++)
    if (strcmp(name, pf_uc_ident_name(all[k])) == 0) return all[k];
  return PF_UC_NOT_ASSESSED;
}

const char *pf_uc_flag_name(enum pf_uc_flag f) {
  return f == PF_UC_OK ? "ok" : f == PF_UC_POOR ? "poor" : "failed";
}

double pf_quantile_sorted(const double *x, size_t n, double p) {
  return pf_quantile_sorted_type7(x, n, p);
}

void pf_uc_stats_compute(double *x, size_t n, struct pf_uc_stats *out) {
  size_t k = 0;
  for (size_t i = 0; i < n; i++)
    if (isfinite(x[i])) {
      double v = x[i];
      x[i] = x[k];
      x[k++] = v;
    }
  if (k > 1) qsort(x, k, sizeof *x, pf_cmp_double);
  out->n = k;
  out->median_m_s = pf_quantile_sorted(x, k, 0.5);
  out->q1_m_s = pf_quantile_sorted(x, k, 0.25);
  out->q3_m_s = pf_quantile_sorted(x, k, 0.75);
  out->iqr_m_s = out->q3_m_s - out->q1_m_s;
  out->min_m_s = k ? x[0] : NAN;
  out->max_m_s = k ? x[k - 1] : NAN;
}
