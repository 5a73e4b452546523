/* run.h: the private interface between the files of pf_fit_run (internal).
 *
 *   fit.c          pf_fit_run, options, results, data checks, the stage
 *                  loop and its retries, --tries
 *     search.c     one stage: the global stage
 *                  (screened random starts, local NLopt runs)
 *       polish.c   Levenberg-Marquardt polish of the best starts, P_s sweep
 *       uncertainty.c  fit quality per site, standard errors, correlations
 *       profile.c  the profile-likelihood interval of u_c
 *         run.c    the objective: sum of squares, LM residuals, coarse problem
 *
 * Calls run down this list only (scripts/check-layers.sh checks that the
 * calls between the files of a layer have no cycle). */
#ifndef PULSEFIT_FIT_RUN_H
#define PULSEFIT_FIT_RUN_H

#include <stddef.h>

#include "fit/fit_problem.h"
#include "pulsefit/fit.h"

#define MAX_STARTS 256

/* Everything one run carries around. */
struct run {
  struct fit_problem fp;        /* the problem */
  struct fit_problem coarse;    /* the same on every other sample (global stage) */
  int have_coarse;              /* 1 when coarse is set up */
  int use_coarse;               /* 1 while pf_run_ssr evaluates coarse (global stage) */
  struct pf_beat cbeat[PF_FIT_MAX_DATA]; /* coarse's beats (arrays in cbuf) */
  double *cbuf;                 /* their times and pressures */
  int fresh[PF_FIT_MAX_FREE];   /* 1: coordinate randomised in random starts */
  int n_new_terms;              /* terms added in this stage (for the start count) */
  int first;                    /* 1 in the first stage */
  int final;                    /* 1 in the last stage (the reported fit) */
  const struct pf_fit_options *opt; /* options */
  double *r;                    /* residual scratch, n_rows */
  long budget;                  /* evaluations left */
  double t_start;               /* monotonic start time */
  int nomem;                    /* 1 once an allocation failed: the fit ends PF_ERR_NOMEM */
  long eval_cap;                /* evaluations this stage may spend (--maxeval less earlier stages') */
  int cap_hit;                  /* 1 once the search or polish was refused an evaluation */
  int uncapped;                 /* 1: the report's evaluations, not counted against eval_cap */
  int cand_at_best;             /* polished candidates (distinct starts) that ended at the best optimum */
  const struct pf_params *const *donor; /* recombination (pf_run_recombine): other runs' optima */
  int n_donors;                 /* their count; 0 in a plain stage */
  const struct pf_fit_data *data; /* the data (donor problems are built on it) */
  int n_data;
  double w_max;                 /* the cap on w (donor problems) */
};

/* 1 when the search and polish may not evaluate any more (sets cap_hit). */
int pf_run_capped(struct run *R);

/* One start's outcome. */
struct start {
  double f;                   /* sum of squares after the local stage */
  double y[PF_FIT_MAX_FREE];  /* its point */
  char result[48];            /* NLopt result */
};

/* LM works on unbounded v; y = clamp(v, 0, 1) keeps it in the unit box
 * (a coordinate pushed past a bound stops there: its gradient is zero). */
#define V2Y(v) fmin(fmax((v), 0.0), 1.0)
#define Y2V(y) (y)

/* run.c. Sum of squares at unit point y (user: the struct run), on the
 * coarse problem while use_coarse; infeasible points get 1e30. */
double pf_run_ssr(const double *y, void *user);
/* The LM residuals at unbounded v (clamped to the unit box, V2Y); returns
 * -1 at an infeasible point. */
int pf_run_lm_residuals(const double *v, double *r, void *user);
/* Their Jacobian at v (pf_fp_jacobian; n_rows x n_coord row-major, zero
 * columns for coordinates clamped at a bound); -1 at an infeasible point. */
int pf_run_lm_jacobian(const double *v, double *J, void *user);
/* Sets up R->coarse: p fitted to every other sample of each data set. */
enum pf_status pf_run_setup_coarse(struct run *R, const struct pf_params *p,
                                   const struct pf_fit_data *data, int n_data, double w_max,
                                   struct pf_error *err);
/* Tries coordinate i of y at each unit value u[0..n-1], the rest held,
 * and keeps the best; f is the sum of squares at y; returns the new one. */
double pf_run_scan_coord(struct run *R, double *y, int i, const double *u, size_t n,
                         double f);

/* polish.c. Polishes the best of the n_starts sorted starts st, writes
 * the best point and its sum of squares, and the polish outcome into res
 * (local_result, polish_result, status, message). */
void pf_run_polish_best(struct run *R, struct start *st, int n_starts, double *y_best,
                        double *f_best, struct pf_fit_result *res);

/* uncertainty.c. The quality of every site at res->fitted (forward model,
 * samples and the dense grid). */
enum pf_status pf_run_all_quality(struct pf_fit_result *res, const struct pf_fit_data *data,
                                  int n_data, int dense);
/* Standard errors, Wald intervals, correlations and flat directions of
 * res->fitted; ssr its sum of squares. */
/* N, k, dof, chi^2 (sigma = opt->noise_mmhg when > 0, else 1 mmHg),
 * reduced chi^2, AIC, BIC and each free parameter's initial value
 * (start's) into res (uncertainty.c; docs/fitting.md, "Statistics"). */
void pf_run_statistics(struct pf_fit_result *res, const struct pf_params *start,
                       const struct pf_fit_options *opt);

/* fit.c: the flags of a converged fit and their detail (docs/cli.md, "Fit
 * status"), from res's statistics; ratio, lo_d, hi_d of check_periods. */
enum pf_status pf_run_set_flags(struct pf_fit_result *res, const struct pf_params *start,
                                const struct pf_fit_data *data, int n_data, int dense,
                                double ratio, int lo_d, int hi_d);

enum pf_status pf_run_uncertainty(struct pf_fit_result *res, const struct fit_problem *fp,
                                  const struct pf_fit_data *data, int n_data, double ssr);

/* profile.c. The profile-likelihood 95% interval of each free u_c, from the
 * optimum y (sum of squares ssr); leaves the problem at y. */
void pf_run_profile_linear(struct run *R, struct pf_fit_result *res, const double *y,
                           double ssr);

/* profile.c. u_c's 95% set of each free u_c as opt->profile_u_c asks
 * (local: pf_run_profile_linear; global: profile_global.c), with the
 * verdict, into res->site (st: the search's n_starts starts, whose
 * distinct optima seed the global profile); *better tells whether the global profile met a
 * point that fits better than y (search.c then moves the fit there). */
struct pg_outcome;
enum pf_status pf_run_profile_u_c(struct run *R, struct pf_fit_result *res, const double *y,
                                  double ssr, const struct start *st, int n_starts,
                                  struct pg_outcome *better);

/* polish.c. One LM polish of y (maxiter iterations, with the fit's
 * retry); returns the sum of squares at the new y. */
double pf_run_polish_point(struct run *R, double *y, int maxiter);

/* search.c. The parameters of stage k (every site keeps its first k
 * terms, values from prev where it has them); is_new marks the terms the
 * stage adds. Returns the largest term count of a site. */
int pf_run_stage_params(const struct pf_params *full, const struct pf_params *prev, int k,
                        struct pf_params *out, unsigned *is_new);
/* One stage of a fit (first: the first one; final: the reported one, with
 * the whole report in res): global stage and polish. *ssr gets its sum of
 * squares (infinite when it failed), *evals the evaluations added. */
enum pf_status pf_run_stage(const struct pf_params *p, const unsigned *is_new, int first,
                            int final, const struct pf_fit_data *data, int n_data,
                            const struct pf_fit_options *opt, struct pf_fit_result *res,
                            long *evals, double *ssr, struct pf_error *err);

/* search.c. Recombination of runs (fit.c, after unconfirmed confirmation
 * runs): a whole fit of p (the best run's optimum, all terms at once) whose
 * starts are p itself and p with one term replaced by one term of the same
 * site of a donor (another run's optimum), each start's local run (in the
 * order of their sums of squares) and the polish as in pf_run_stage; its
 * optimum is confirmed by none of its starts (they are not independent). */
enum pf_status pf_run_recombine(const struct pf_params *p, const struct pf_params *const *donor,
                                int n_donors, const struct pf_fit_data *data, int n_data,
                                const struct pf_fit_options *opt, struct pf_fit_result *res,
                                long *evals, double *ssr, struct pf_error *err);

#endif
