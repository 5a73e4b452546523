/* recover.h: the built-in recovery study: synthetic beats from known
 * parameters with seeded noise, fitted from perturbed starts, summarised
 * per parameter as bias, RMSE and 95% CI coverage. */
#ifndef PULSEFIT_RECOVER_H
#define PULSEFIT_RECOVER_H

#include "pulsefit/fit.h"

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
enum pf_status pf_recover_run(const struct pf_params *p, int site,
                              const struct pf_recover_opts *o,
                              struct pf_recover_result *res, struct pf_error *err);

#endif
