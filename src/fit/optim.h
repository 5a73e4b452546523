/* optim.h: bounded minimisation over the unit box through NLopt (internal;
 * implemented in optim_nlopt.c, the only file that includes <nlopt.h>). */
#ifndef PULSEFIT_OPTIM_H
#define PULSEFIT_OPTIM_H

#include "pulsefit/status.h"

/* Objective: a sum of squares at unit point y (dimension n). */
typedef double (*pf_optim_fn)(const double *y, void *user);

/* Outcome of one minimisation. */
struct pf_optim_result {
  double f;          /* best objective */
  int evals;         /* objective evaluations */
  int converged;     /* 1: a tolerance was met (or ROUNDOFF_LIMITED, a soft success) */
  char result[48];   /* nlopt_result_to_string of the outcome */
};

/* Minimises f over [0,1]^n from y (updated in place) with the named
 * algorithm, maxeval, ftol_rel and xtol_rel always set, and the seed given
 * to nlopt_srand. Returns PF_ERR_INVALID for an unknown algorithm,
 * PF_ERR_INTERNAL when NLopt fails outright. */
enum pf_status pf_optim_minimize(const char *algorithm, int n, double *y,
                                 pf_optim_fn f, void *user, int maxeval,
                                 double ftol_rel, double xtol_rel,
                                 unsigned long seed, struct pf_optim_result *res);

/* 1 when algorithm names a global method (run once, not per start). */
int pf_optim_is_global(const char *algorithm);

/* 1 when algorithm is known; the list of names. */
int pf_optim_known(const char *algorithm);
const char *pf_optim_list(void);

#endif
