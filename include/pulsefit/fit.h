/* fit.h: fitting the quasi-lumped model to measured beats with NLopt
 * (multi-start global stage) and a GSL Levenberg-Marquardt polish, with
 * standard errors, confidence intervals, correlations, a profile-likelihood
 * interval for u_c, start statistics and the dense-grid check against the
 * aliasing trap (model-notes §4). docs/fitting.md explains the method. */
/* Contract: the caller owns start, data and res; pf_fit_run reads start and
 * the beats and writes res, which it does not allocate (pf_fit_result_alloc,
 * 108 KB: keep it on the heap, never copy it by value). pf_fit_run does not
 * resample: it fits every sample of each beat as given, so a 1 kHz beat
 * costs eight times a 125 Hz one; resample first with pf_beat_resample (the
 * CLI and pf_batch_run do, to their --resample rate). Threads: reentrant,
 * no global state; fits on distinct results may run in parallel. Stack: a
 * fit keeps its work arrays on the stack; a thread running it needs
 * PF_FIT_STACK_BYTES (measured: 3- and 8-term fits ran with a 256 KiB
 * stack, ulimit -s; glibc's default 8 MiB thread stack is enough). */
#ifndef PULSEFIT_FIT_H
#define PULSEFIT_FIT_H

#include <stddef.h>

#include "pulsefit/params.h"
#include "pulsefit/status.h"
#include "pulsefit/waveform.h"
#include "pulsefit/export.h"

#ifdef __cplusplus
extern "C" {
#endif

#define PF_FIT_PRESSURE_SIGMA_DEFAULT_MMHG 0.5 /* sigma_P of a velocity fit without --noise-mmHg */
#define PF_FIT_STACK_BYTES (1u << 20) /* stack a thread running pf_fit_run needs */
#define PF_FIT_MAX_FREE 96      /* free parameters of one fit */
#define PF_FIT_MAX_DATA 4       /* data sets (sites) of one joint fit */
#define PF_FIT_DENSE_MIN 8      /* dense grid at least 8x the data rate */
#define PF_FIT_MAX_TRIES 16     /* seeded fits of one --tries run */
#define PF_FIT_UC_MAX_SETS 8    /* disjoint intervals of u_c's 95% set */
#define PF_FIT_PROFILE_MAX 64   /* points of u_c's profile curve */
#define PF_FIT_MAX_VELOCITY 4   /* velocity recordings of one site */
#define PF_FIT_MAX_PROFILED 8   /* parameters --profile NAME profiles in one fit */
#define PF_FIT_PROFILED_CHARS 512 /* pf_fit_options.profile_params, with the NUL */
#define PF_FIT_NAMED_PROFILE_FITS 25 /* whole fits one named profile costs at most */

/* How u_c's 95% set is found (pf_fit_options.profile_u_c). */
enum pf_fit_profile_mode {
  PF_FIT_PROFILE_OFF = 0,       /* none: the Wald interval only */
  PF_FIT_PROFILE_LOCAL = 1,     /* the profile inside the fitted basin (two ends) */
  PF_FIT_PROFILE_GLOBAL = 2     /* across u_c's bounds, re-fitted at every point (docs/fitting.md) */
};

/* What the data say about u_c (docs/fitting.md, "u_c's verdict"). */
enum pf_uc_ident {
  PF_UC_NOT_ASSESSED = 0,       /* no profile (u_c fixed, profile off, fit failed) */
  PF_UC_IDENTIFIED,             /* one interval inside the bounds, width <= 50% of u_c */
  PF_UC_BOUNDED_BELOW,          /* one interval reaching the upper bound only: a lower limit */
  PF_UC_BOUNDED_ABOVE,          /* one interval reaching the lower bound only: an upper limit */
  PF_UC_MULTIMODAL,             /* two or more disjoint intervals */
  PF_UC_UNIDENTIFIED            /* touches both bounds, or one interval wider than 50% */
};

/* "identified", "bounded_below", ... ("not_assessed" for PF_UC_NOT_ASSESSED). */
PF_API const char *pf_uc_ident_name(enum pf_uc_ident v);

/* One measured flow-velocity beat of a site: the cross-section mean
 * velocity <u> of Eqs. (38), (60), the quantity the model's flow pulse is
 * (docs/fitting.md, "A velocity channel"). Its times are on the pressure
 * beat's clock: t = 0 is the pressure beat's first sample (its foot). */
struct pf_fit_velocity {
  size_t n;                     /* samples, >= 4 */
  const double *t_s;            /* n times, s, increasing, >= 0 */
  const double *u_m_s;          /* n measured mean velocities, m/s */
};

/* One measured beat and the site of the parameter file it belongs to. */
struct pf_fit_data {
  int site;                     /* index of the site in the params */
  const struct pf_beat *beat;   /* uniform beat from the foot, mmHg */
  const struct pf_input_report *rep; /* what the reader found, or NULL */
  int n_velocity;               /* velocity recordings of the site, 0..PF_FIT_MAX_VELOCITY */
  const struct pf_fit_velocity *velocity; /* n_velocity of them (NULL when 0) */
};

/* Options of a fit; pf_fit_options_init sets the documented defaults. */
struct pf_fit_options {
  unsigned long seed;           /* seed of the start points and NLopt */
  int n_starts;                 /* multi-start count, >= 1 */
  int local_maxeval;            /* evaluations of each NLopt local run */
  int polish_count;             /* best starts polished by Levenberg-Marquardt */
  int polish_maxiter;           /* LM iterations of one polish */
  long maxeval;                 /* cap on all evaluations of the fit */
  double ftol_rel;              /* relative tolerance on the sum of squares */
  double xtol_rel;              /* relative tolerance on the coordinates */
  char algorithm[32];           /* NLopt algorithm of the global stage */
  double max_omega_rad_s;       /* cap on eps_b/(2 t_b); 0 = Nyquist/8 */
  int dense_factor;             /* dense check grid factor (>= 8) */
  int profile_u_c;              /* u_c's profile likelihood: PF_FIT_PROFILE_OFF, _LOCAL or _GLOBAL */
  int staged;                   /* 1: add each site's terms one stage at a time */
  int tries;                    /* independent seeded fits (seed, seed+1, ...), best kept; <= 1: one */
  int confirm_runs;             /* tries <= 1: up to this many more runs (other seed, staged and
                                 * all-at-once alternately) while the optimum is unconfirmed */
  double velocity_noise_m_s;    /* sigma_u of every velocity channel (default 0.03 m/s); the
                                 * objective is sum (r_P/sigma_P)^2 + sum (r_u/sigma_u)^2 */
  double noise_mmhg;            /* sigma_P, the pressure noise, mmHg (--noise-mmHg): sigma of chi^2
                                 * and, with a velocity channel, the pressure rows' sigma in the
                                 * objective; 0 = none given: chi^2 is the plain sum of squares,
                                 * sigma is estimated from it, and a velocity fit weighs the
                                 * pressure with PF_FIT_PRESSURE_SIGMA_DEFAULT_MMHG */
  int terms_auto;               /* 1 (--terms auto): fit 1..K terms per site, keep the lowest BIC */
  int profile_check;            /* 1 (default): the global profile is checked by whole fits at
                                 * fixed u_c (docs/fitting.md); 0: the curve alone */
  char profile_params[PF_FIT_PROFILED_CHARS]; /* --profile NAME: the free parameters to profile
                                 * globally by whole fits (docs/fitting.md, "Profiles of other
                                 * parameters"), comma separated "SECTION.KEY"; "" = none */
  int hops;                     /* 1 (default): term hops after the polish (docs/fitting.md,
                                 * step 5); 0: none (a plain local fit, as recover's reference) */
};

PF_API void pf_fit_options_init(struct pf_fit_options *o);

/* 1 when name is an accepted --algorithm value. */
PF_API int pf_fit_algorithm_known(const char *name);

/* Names of the accepted --algorithm values, comma separated. */
PF_API const char *pf_fit_algorithm_list(void);

/* Why a converged fit is not plain "ok" (docs/cli.md, "Fit status"):
 * the bits of pf_fit_result.flags. */
enum pf_fit_flag {
  PF_FIT_FLAG_UNCONFIRMED = 1u << 0, /* fewer than PF_FIT_CONFIRM starts reached the best optimum */
  PF_FIT_FLAG_DEGENERATE = 1u << 1,  /* flat parameters: |r| >= 0.99 or a vanishing singular value */
  PF_FIT_FLAG_AT_BOUND = 1u << 2,    /* a free parameter at a bound (the kappa cap on u_c is one) */
  PF_FIT_FLAG_DENSE = 1u << 3,       /* between samples the model strays > 1 mmHg beyond the largest residual */
  PF_FIT_FLAG_PERIODS = 1u << 4,     /* a joint fit's beat lengths differ by more than 10% */
  PF_FIT_FLAG_PAST_BOUND = 1u << 5   /* at a bound, the sum of squares falls past it: the fit
                                      * wanted to go there (pf_fit_param.wanted_past_bound) */
};
#define PF_FIT_N_FLAGS 6
#define PF_FIT_CONFIRM 2        /* starts that must agree on the best optimum */

/* "unconfirmed", "degenerate", "at_bound", "dense_grid", "periods_differ",
 * "past_bound" for one bit; "" for another value. */
PF_API const char *pf_fit_flag_name(unsigned bit);

/* The status of a result: "ok" (converged, no flag), "flagged" (converged,
 * some flag set), "not_converged" or "failed". */
struct pf_fit_result;
PF_API const char *pf_fit_result_status(const struct pf_fit_result *r);

/* Outcome of a fit. */
enum pf_fit_status {
  PF_FIT_OK = 0,            /* converged (incl. NLopt ROUNDOFF_LIMITED) */
  PF_FIT_NOT_CONVERGED,     /* iteration or evaluation limit reached */
  PF_FIT_FAILED             /* data cannot be fitted (flat, non-systemic, ...) */
};

/* One free parameter in the result. Values are SI. */
struct pf_fit_param {
  char qname[PF_NAME_MAX + 16]; /* "SECTION.KEY", e.g. "radial.u_c" */
  double value;                 /* fitted value */
  double stderr_;               /* standard error (NaN when not estimable) */
  double ci95_lo, ci95_hi;      /* 95% confidence interval (Student t) */
  double profile_lo, profile_hi; /* profile-likelihood 95% interval of a linear
                                  * parameter (u_c, P_ref); NaN when not computed */
  double lo, hi;                /* bounds */
  int at_bound;                 /* 1 when within 1e-6 of a bound (of the range, in the
                                 * coordinate's scale: log for gamma, kappa, t_b, ...) */
  int outside_bounds;           /* 1 when the value left its bounds: never in a reported
                                 * fit (pf_fit_run fails such a fit; docs/fitting.md) */
  int at_cap;                   /* u_c: at the kappa-reality cap (Eq. 24), a bound too */
  int at_edge;                  /* at_bound at the edge of the search box of the shape
                                 * coordinate standing for it (T, w, t_b, the peak flow;
                                 * docs/fitting.md), inside the declared bounds */
  int bound_side;               /* at_bound: -1 the lower side, +1 the upper, 0 not */
  int wanted_past_bound;        /* at a bound: -1 / +1 when the sum of squares falls past
                                 * the lower / upper one (the fit wanted to go there), 0 not */
  const struct pf_key_info *info; /* key description (units) */
  double init;                  /* initial value: the parameter file's (the first start) */
};

/* Fit quality of one site. */
struct pf_fit_site {
  int site;                     /* index in the params */
  size_t n;                     /* samples fitted */
  double rmse_mmhg;             /* RMSE at the samples */
  double max_abs_residual_mmhg; /* largest |residual| at the samples */
  double dense_max_dev_mmhg;    /* max |model - interpolant| on the dense grid */
  double r2;                    /* coefficient of determination */
  double sbp_err_mmhg;          /* fitted - measured systolic pressure */
  double dbp_err_mmhg;          /* fitted - measured diastolic pressure */
  double pp_err_mmhg;           /* fitted - measured pulse pressure */
  double u_c_profile_lo;        /* u_c's 95% set, m/s: its hull (lowest lo, highest hi) */
  double u_c_profile_hi;        /*   (NaN when not computed) */
  double u_c_cap_m_s;           /* the kappa-reality cap on u_c at the fit (Eq. 24), m/s; 0 = none */
  int u_c_profile_mode;         /* enum pf_fit_profile_mode that made the set */
  int u_c_n_sets;               /* disjoint intervals of the set (0: none computed) */
  double u_c_set[PF_FIT_UC_MAX_SETS][2]; /* [lo, hi] each, m/s, ascending */
  int u_c_set_touches_lo;       /* 1: the set reaches u_c's lower bound (or where the model ends) */
  int u_c_set_touches_hi;       /* 1: the set reaches u_c's upper bound (or where the model ends) */
  enum pf_uc_ident u_c_ident;   /* the verdict from the set */
  int u_c_n_profile;            /* points of the global profile curve */
  double u_c_profile_u[PF_FIT_PROFILE_MAX];   /* u_c, m/s, ascending */
  double u_c_profile_ssr[PF_FIT_PROFILE_MAX]; /* lowest SSR found there, mmHg^2 (inf: infeasible) */
  double u_c_profile_threshold; /* SSR threshold of the 95% set, mmHg^2 */
  double u_c_profile_ssr_min;   /* lowest SSR on the profile, mmHg^2 */
  long u_c_profile_evals;       /* model evaluations the global profile took */
  double u_c_profile_time_s;    /* and its wall time */
  int n_velocity;               /* velocity recordings fitted at the site (0: none) */
  size_t velocity_n;            /* their samples in all */
  double velocity_rmse_m_s;     /* RMSE of <u> (Eq. 60) against them, m/s (NaN: none) */
  double velocity_max_abs_residual_m_s; /* largest |residual|, m/s */
  double ssr_mmhg2;             /* sum of squared residuals at the samples, mmHg^2 */
  double chi2;                  /* its chi^2: ssr / sigma^2 (sigma = noise_mmhg or 1 mmHg) */
};

/* The global profile of one named free parameter (--profile NAME;
 * docs/fitting.md, "Profiles of other parameters"): the parameter held at
 * each value v of a grid across its bounds, everything else re-fitted by
 * a whole fit (warm from the neighbouring point, plus the fit's own random
 * starts); the 95% set is where the objective stays below the threshold,
 * with the same F form as u_c's. */
struct pf_fit_param_profile {
  char qname[PF_NAME_MAX + 16]; /* "SECTION.KEY" */
  double value;                 /* the fit's estimate */
  int n;                        /* points of the curve */
  double v[PF_FIT_PROFILE_MAX];   /* values held, SI, ascending */
  double ssr[PF_FIT_PROFILE_MAX]; /* objective there, mmHg^2 (inf: no fit there) */
  double threshold;             /* the 95% set's threshold, mmHg^2 */
  double ssr_min;               /* lowest objective on the curve (the fit's included), mmHg^2 */
  int n_sets;                   /* disjoint intervals of the set */
  double set[PF_FIT_UC_MAX_SETS][2]; /* [lo, hi] each, SI, ascending */
  int touches_lo, touches_hi;   /* 1: the set reaches the lower / upper bound */
  enum pf_uc_ident ident;       /* the verdict, by u_c's rules (docs/fitting.md) */
  int fits;                     /* whole fits it took (<= PF_FIT_NAMED_PROFILE_FITS) */
  long evaluations;             /* model evaluations of those fits */
  double time_s;                /* their wall time */
  int found_lower;              /* 1: a point fits better than the fit's optimum (by > 0.1%) */
  double lower_v, lower_ssr;    /* the best such point */
};

/* One candidate of --terms auto: a fit with terms[d] terms at site d. */
#define PF_FIT_MAX_TERM_MODELS 16
struct pf_fit_term_model {
  int terms[PF_FIT_MAX_DATA];   /* terms kept per data set (site) */
  double ssr_mmhg2;             /* its sum of squares, mmHg^2 (inf: failed) */
  int n_free;                   /* its free parameters k */
  double aic, bic;              /* its AIC and BIC (docs/fitting.md) */
  enum pf_fit_status status;    /* its fit's status */
  unsigned flags;               /* its fit's flags */
};

/* The text of pf_fit_result.degeneracy and .flag_detail, complete for
 * PF_FIT_MAX_FREE parameters: the flat directions name each parameter
 * once; the flag detail names each at most once among the sets that move
 * together (|r| >= 0.99), once at its bound (up to about 200 characters
 * with the bounds) and once past it (about 120), besides the degeneracy
 * text and a few lines per fit and site. */
#define PF_FIT_DEGENERACY_MAX (PF_FIT_MAX_FREE * (PF_NAME_MAX + 18) + 64)
#define PF_FIT_FLAG_DETAIL_MAX \
  (PF_FIT_DEGENERACY_MAX + PF_FIT_MAX_FREE * (3 * (PF_NAME_MAX + 18) + 384) + \
   PF_FIT_MAX_DATA * 256 + 1024)

/* Everything a fit reports. Large: allocate it (pf_fit_result_alloc). */
struct pf_fit_result {
  enum pf_fit_status status;    /* ok / not converged / failed */
  char message[512];            /* why, for not_converged and failed */
  struct pf_params fitted;      /* the parameter set with fitted values */
  int n_free;                   /* free parameters */
  struct pf_fit_param param[PF_FIT_MAX_FREE];        /* in file order */
  double corr[PF_FIT_MAX_FREE * PF_FIT_MAX_FREE];    /* correlation, row-major */
  int n_sites;                  /* sites fitted */
  struct pf_fit_site site[PF_FIT_MAX_DATA];          /* per site */
  long evaluations;             /* model evaluations in all */
  double time_s;                /* wall time of the fit */
  int starts;                   /* starts run */
  int starts_at_best;           /* starts whose optimum is within 1% of the best RMSE */
  double start_rmse_min, start_rmse_median, start_rmse_max; /* optima spread, mmHg */
  char local_result[48];        /* NLopt result of the best start */
  char polish_result[48];       /* LM outcome */
  char degeneracy[PF_FIT_DEGENERACY_MAX]; /* flat directions found, "" = none */
  double rank_cond;             /* condition number of the Jacobian */
  int n_data_total;             /* samples in all */
  int dof;                      /* degrees of freedom N - n_free */
  int tries;                    /* seeded fits run (the result is the best) */
  double try_rmse_mmhg[PF_FIT_MAX_TRIES]; /* RMSE over all samples of each try */
  unsigned flags;               /* PF_FIT_FLAG_* bits: why a converged fit is not plain "ok" */
  char flag_detail[PF_FIT_FLAG_DETAIL_MAX]; /* what each flag found, "; "-separated ("" =
                                 * none); complete: sized for every flag of PF_FIT_MAX_FREE
                                 * parameters (each named at most three times) */
  int optimum_confirmed_by;     /* starts of the final stage that reached the best optimum */
  /* lmfit-style statistics (docs/fitting.md, "Statistics"); NaN when failed */
  double ssr_mmhg2;             /* sum of squared residuals over all samples, mmHg^2 */
  int noise_given;              /* 1: sigma is opt.noise_mmhg; 0: chi^2 uses sigma = 1 mmHg */
  double noise_mmhg;            /* the given sigma, or sqrt(ssr / dof) estimated from the residual */
  double chi2;                  /* ssr / sigma^2 (sigma given) or ssr in mmHg^2 (lmfit unweighted) */
  double redchi2;               /* chi2 / dof */
  double aic;                   /* N ln(chi2 / N) + 2 k */
  double bic;                   /* N ln(chi2 / N) + k ln N */
  int n_term_models;            /* --terms auto: candidates fitted (0: not asked) */
  struct pf_fit_term_model term_model[PF_FIT_MAX_TERM_MODELS]; /* in fitting order */
  int term_model_kept;          /* the index of the kept one (the lowest BIC) */
  int n_profiled;               /* named profiles (--profile NAME), in the order asked */
  struct pf_fit_param_profile profiled[PF_FIT_MAX_PROFILED];
  double free_rmse_mmhg;        /* RMSE of the search's optimum where it mapped a c, gamma or
                                 * kappa past its bounds, before the fit was held inside them
                                 * (what the bounds cost); NaN when it stayed inside */
};

/* Checks opt->profile_params (--profile NAME) against start: every name a
 * free parameter of start, at most PF_FIT_MAX_PROFILED, none twice.
 * Returns PF_OK or PF_ERR_INVALID with a message naming the bad name and
 * the free parameters. pf_fit_run checks the same. */
PF_API enum pf_status pf_fit_check_profile_params(const struct pf_params *start,
                                                  const char *names, struct pf_error *err);

/* Appends name to opt->profile_params. Returns 0, or -1 when it does not
 * fit or holds a comma or space. */
PF_API int pf_fit_add_profile_param(struct pf_fit_options *opt, const char *name);

PF_API struct pf_fit_result *pf_fit_result_alloc(void);
PF_API void pf_fit_result_free(struct pf_fit_result *r);

/* Fits the free parameters of start to the data sets. A data set per
 * site; several sites share [solitary] and P_ref (a joint fit). Returns
 * PF_ERR_INVALID for unusable input (no free parameter, bad bounds, a site
 * without data, ...) with err set; otherwise PF_OK with res->status
 * telling whether the fit converged. Reentrant: no global state. */
PF_API enum pf_status pf_fit_run(const struct pf_params *start,
                                 const struct pf_fit_data *data, int n_data,
                                 const struct pf_fit_options *opt,
                                 struct pf_fit_result *res, struct pf_error *err);

#ifdef __cplusplus
}
#endif

#endif
