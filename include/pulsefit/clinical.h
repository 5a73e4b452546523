/* clinical.h: u_c as a clinical research index (docs/clinical-index.md):
 * the quality flag of one fitted site against documented, adjustable
 * limits, and the cohort statistics of u_c (quantiles, median, IQR). u_c is
 * the mean axial velocity constant of the Oseen-type convection of
 * vorticity, Eq. (9), that enters P_c = rho_b u_c u of Eq. (21). */
/* Contract: plain computations on the caller's values: no allocation, no
 * global state (reentrant), small stack, nothing resampled.
 * pf_uc_stats_compute reorders the caller's array. */
#ifndef PULSEFIT_CLINICAL_H
#define PULSEFIT_CLINICAL_H

#include <stddef.h>

#include "pulsefit/fit.h"
#include "pulsefit/status.h"
#include "pulsefit/export.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The limits past which a fitted u_c is flagged poor. A limit of +Inf
 * disables its check. */
struct pf_uc_limits {
  double max_rmse_mmhg;      /* RMSE of the site's fit (default 1.0 mmHg) */
  double max_dense_dev_mmhg; /* max |model - interpolant| on the dense grid (default 2.0 mmHg) */
  double max_ci_rel_width;   /* 95% interval width over |u_c| (default 1.0) */
};

/* Sets the documented default limits. */
PF_API void pf_uc_limits_init(struct pf_uc_limits *l);

/* The quality of one site's u_c. */
enum pf_uc_flag {
  PF_UC_OK = 0,   /* converged, every check within its limit */
  PF_UC_POOR,     /* fitted, but not converged or some check past its limit */
  PF_UC_FAILED    /* no u_c: the input was unreadable or unfittable, or u_c not free */
};

/* What the fit of one site says about its u_c (SI, mmHg for pressures). */
struct pf_uc_site {
  int fitted;                /* 1: the fit ran to a result (converged or not) */
  int converged;             /* 1: the fit converged */
  double u_c_m_s;            /* fitted u_c, m/s; NaN when u_c was not free */
  double ci95_lo_m_s;        /* lower end of its 95% interval, m/s (NaN = none) */
  double ci95_hi_m_s;        /* upper end, m/s (NaN = none) */
  double rmse_mmhg;          /* RMSE of the site at the samples, mmHg */
  double dense_max_dev_mmhg; /* dense-grid deviation of the site, mmHg */
  enum pf_uc_ident ident;    /* the verdict on u_c's 95% set (PF_UC_NOT_ASSESSED: none) */
};

/* The verdict named name ("identified", ...; pf_uc_ident_name), or
 * PF_UC_NOT_ASSESSED for any other text (an empty cell, an old summary). */
PF_API enum pf_uc_ident pf_uc_ident_parse(const char *name);

/* (hi - lo) / |u_c|: the relative width of the interval. NaN when u_c or
 * an end is missing, +Inf when u_c is 0. */
PF_API double pf_uc_ci_rel_width(const struct pf_uc_site *s);

/* The flag of s under limits l. Only an identified u_c can be ok: any
 * other verdict makes it poor (docs/clinical-index.md). A value above its
 * limit, a missing RMSE / deviation / interval and a fit that did not
 * converge make it poor
 * (a value equal to its limit passes). why (size bytes, may be NULL)
 * receives the reasons joined by "; " ("" when ok), e.g.
 * "rmse 1.5 mmHg > 1 mmHg; CI width 1.2 x u_c > 1". */
PF_API enum pf_uc_flag pf_uc_flag_site(const struct pf_uc_site *s, const struct pf_uc_limits *l,
                                       char *why, size_t size);

/* "ok", "poor" or "failed". */
PF_API const char *pf_uc_flag_name(enum pf_uc_flag f);

/* The p-quantile (0 <= p <= 1) of x[0..n-1] sorted ascending: linear
 * interpolation between order statistics at h = (n - 1) p (Hyndman and
 * Fan's type 7, the default of R's quantile() and numpy.quantile). NaN when
 * n is 0. */
PF_API double pf_quantile_sorted(const double *x, size_t n, double p);

/* Summary statistics of a set of u_c values. */
struct pf_uc_stats {
  size_t n;            /* values used (the finite ones) */
  double median_m_s;   /* median, m/s (NaN when n = 0) */
  double q1_m_s;       /* first quartile (type 7), m/s */
  double q3_m_s;       /* third quartile, m/s */
  double iqr_m_s;      /* q3 - q1, m/s */
  double min_m_s;      /* smallest value, m/s */
  double max_m_s;      /* largest value, m/s */
};

/* The statistics of the finite values among x[0..n-1]. Reorders x (the
 * finite values first, sorted). Never fails. */
PF_API void pf_uc_stats_compute(double *x, size_t n, struct pf_uc_stats *out);

#ifdef __cplusplus
}
#endif

#endif
