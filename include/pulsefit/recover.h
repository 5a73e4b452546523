/* recover.h: the built-in recovery study: synthetic beats from known
 * parameters with seeded noise, fitted from perturbed starts, summarised
 * per parameter as bias, RMSE and 95% CI coverage. */
/* Contract: pf_recover_run and pf_recover_random_case fill the caller's
 * result structs and free what they allocate; each runs pf_fit_run, so the
 * calling thread needs PF_FIT_STACK_BYTES of stack (fit.h). The synthetic
 * beats are fitted at their own rate (no resampling). Reentrant, seeded:
 * the same options give the same result. */
#ifndef PULSEFIT_RECOVER_H
#define PULSEFIT_RECOVER_H

#include "pulsefit/fit.h"
#include "pulsefit/export.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Settings of a study. */
struct pf_recover_opts {
  int trials;                 /* replicates */
  double rate_hz;             /* sampling rate of the synthetic data */
  double duration_s;          /* beat length */
  double noise_mmhg;          /* noise SD */
  unsigned long long seed;    /* seed of noise, start perturbation and fits */
  double perturb;             /* relative start perturbation (log scale SD) */
  struct pf_fit_options fit;  /* fit options of every trial */
};

/* Per free parameter. */
struct pf_recover_param {
  char qname[PF_NAME_MAX + 16]; /* SECTION.KEY */
  double truth;                 /* true value */
  double mean;                  /* mean estimate over converged trials */
  double bias;                  /* mean - truth */
  double rmse;                  /* RMS of estimate - truth */
  double mean_stderr;           /* mean reported standard error (calibration: ~ rmse) */
  int covered;                  /* trials whose Wald 95% CI holds the truth */
  int profiled;                 /* trials with a profile-likelihood interval */
  int profile_covered;          /* trials whose profile interval holds the truth */
  int within5;                  /* trials within 5% of the truth */
};

/* The study's result. */
struct pf_recover_result {
  int trials;                   /* run */
  int ok;                       /* converged */
  int n_param;                  /* free parameters */
  struct pf_recover_param param[PF_FIT_MAX_FREE]; /* in file order */
  double rmse_mmhg_median;      /* median fit RMSE */
  double time_s;                /* wall time */
};

/* Runs the study on site `site` of p (a single-site fit). */
PF_API enum pf_status pf_recover_run(const struct pf_params *p, int site,
                                     const struct pf_recover_opts *o,
                                     struct pf_recover_result *res, struct pf_error *err);


/* The random recovery benchmark (`pulsefit recover --random`): cases of
 * one class drawn at random in the fitter's shape coordinates
 * (docs/validation.md gives the distribution), each fitted with the
 * options `fit` from the class template's start values and compared with
 * a local fit started at the truth. */
struct pf_recover_random_opts {
  int terms;                  /* terms of the (radial) site, 1..6 */
  int pair;                   /* 1: a joint aorta (1 term) + radial (terms) fit */
  unsigned long long seed;    /* seed of the draws and the noise */
  double rate_hz;             /* sampling rate (128) */
  double noise_mmhg;          /* noise SD (0.5) */
  struct pf_fit_options fit;  /* options of the fit under test (the defaults) */
  const char *dump_dir;       /* NULL, or a folder: each case's beats (caseN-SITE.csv), truth
                               * (caseN-truth.ini) and start (caseN-start.ini) are written there */
  double velocity_noise_m_s;  /* > 0: every site also gets a velocity channel, the true <u>
                               * (Eq. 60) at the beat's times plus noise of this SD, fitted
                               * with sigma_P = noise_mmhg, sigma_u = this (caseN-SITE.u.csv
                               * in dump_dir); 0: pressure alone (the default) */
  int single;                 /* with pair: also fit each site's beat alone (same options) */
};

/* Sets the defaults above (1 term, seed 1, 128 Hz, 0.5 mmHg, default fit,
 * no velocity). */
PF_API void pf_recover_random_opts_init(struct pf_recover_random_opts *o);

/* "aorta, 2 terms", "radial-like, 3 terms", "joint aorta (1 term) + ...". */
PF_API const char *pf_recover_class_name(const struct pf_recover_random_opts *o, char *buf,
                                         size_t size);

/* One case of the benchmark: what a table needs, copied out of the fit. */
struct pf_recover_case {
  int index;                    /* case number (the draw depends on seed and it) */
  double period_s;              /* beat length (both sites of a pair) */
  enum pf_fit_status status;    /* of the fit under test */
  double ssr_fit;               /* its sum of squares, mmHg^2 (infinite when failed) */
  double ssr_ref;               /* the local fit from the truth (or the truth's own, if lower) */
  double ssr_truth;             /* at the truth: the noise's */
  int optimum;                  /* 1: ssr_fit <= 1.01 ssr_ref */
  double time_s;                /* wall time of the fit under test */
  long evaluations;             /* its evaluations */
  int starts_at_best;           /* its starts within 1% of its best */
  int confirmed_by;             /* its optimum_confirmed_by */
  unsigned flags;               /* its flags */
  int tries;                    /* its runs (tries, or confirmation runs) */
  double free_rmse_mmhg;        /* its free_rmse_mmhg: the search's optimum, where it mapped
                                 * c, gamma or kappa past its bounds (NaN: it did not) */
  int n_param;                  /* free parameters reported */
  struct pf_fit_param param[PF_FIT_MAX_FREE]; /* as reported by the fit */
  double truth[PF_FIT_MAX_FREE];              /* the true value of each */
  int n_sites;                  /* sites fitted */
  struct pf_fit_site site[PF_FIT_MAX_DATA];   /* as reported */
  double u_c_truth[PF_FIT_MAX_DATA];          /* true u_c per site, m/s */
  double u_c_fit[PF_FIT_MAX_DATA];            /* fitted u_c per site, m/s */
  int terms_auto;               /* 1: fitted with fit.terms_auto (--terms auto) */
  int terms_truth;              /* terms of the truth at the (radial) site */
  double bic_fit, bic_ref;      /* BIC of the fit under test and of the truth-started fit */
  int terms_found;              /* fit.terms_auto: the terms kept at the (radial) site, from 1 to
                                 * terms + 1 (the fit's file declares one more than the truth);
                                 * else terms */
  /* fit.terms_auto: is every drawn term detectable (docs/validation.md, "The number of
   * terms")? bic_fewer is the lowest BIC of any fit found with fewer terms at the (radial)
   * site: the fit under test's candidates and local fits from the truth without some of
   * its terms; detectable = bic_ref < bic_fewer, so BIC prefers the truth's count at the
   * truth's own optimum. term_snr_min is the smallest over the site's drawn terms of the
   * RMS of the term's noise-free pressure contribution against sigma sqrt(k_j ln N / N),
   * k_j its free parameters: below 1 the term cannot pay its BIC penalty even if no other
   * term absorbs any of it. ssr_search_k / bic_search_k: the fit's own candidate with the
   * truth's count (NaN: none), against ssr_ref: the search's K-term fit worse than the
   * truth-started one is a miss of the search, not of the criterion. */
  int detectable;
  double bic_fewer;
  double term_snr_min;
  double ssr_search_k, bic_search_k;
  double ssr_u_c_truth[PF_FIT_MAX_DATA];      /* the profile at the true u_c, found from the
                                               * truth: a local fit from it with that site's
                                               * u_c held (NaN when u_c is not free) */
  int n_single;                               /* sites also fitted alone (single), else 0 */
  struct pf_fit_site single_site[PF_FIT_MAX_DATA]; /* each site's own fit of the same beat */
  double u_c_single[PF_FIT_MAX_DATA];         /* its fitted u_c, m/s */
  double u_c_se_truth[PF_FIT_MAX_DATA];       /* u_c's standard error (the Jacobian's, as
                                               * pf_fit_param.stderr_) of the reference fit,
                                               * the local fit from the truth: the local
                                               * (Fisher) estimate at the truth, m/s (NaN:
                                               * none) */
};

/* Draws, synthesises and fits case `index` of the class o. Returns PF_OK
 * with *out set, or an error (memory, bad options). About 2 fits' time.
 * Reentrant: no global state; stack use small (heap for the results). */
PF_API enum pf_status pf_recover_random_case(const struct pf_recover_random_opts *o, int index,
                                             struct pf_recover_case *out, struct pf_error *err);

#ifdef __cplusplus
}
#endif

#endif
