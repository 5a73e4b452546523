/* optim_nlopt.c: the NLopt adapter. Maps algorithm names to NLopt
 * algorithms, always sets ftol, xtol and maxeval, and maps every
 * nlopt_result to converged / not (ROUNDOFF_LIMITED is a soft success). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include <nlopt.h>

#include "fit/optim.h"

/* One accepted --algorithm name. */
struct algo {
  const char *name;        /* as on the command line */
  nlopt_algorithm alg;     /* NLopt algorithm */
  int global;              /* 1: global method */
};

static const struct algo algos[] = {
    {"bobyqa", NLOPT_LN_BOBYQA, 0},  {"sbplx", NLOPT_LN_SBPLX, 0},
    {"neldermead", NLOPT_LN_NELDERMEAD, 0}, {"cobyla", NLOPT_LN_COBYLA, 0},
    {"praxis", NLOPT_LN_PRAXIS, 0},  {"crs2", NLOPT_GN_CRS2_LM, 1},
    {"isres", NLOPT_GN_ISRES, 1},    {"direct", NLOPT_GN_DIRECT_L, 1},
    {"mlsl", NLOPT_G_MLSL_LDS, 1},   {"esch", NLOPT_GN_ESCH, 1},
};

static const struct algo *find(const char *name) {
  for (size_t i = 0; i < sizeof algos / sizeof algos[0]; i++)
    if (strcmp(algos[i].name, name) == 0) return &algos[i];
  return NULL;
}

int pf_optim_known(const char *algorithm) { return find(algorithm) != NULL; }

int pf_optim_is_global(const char *algorithm) {
  const struct algo *a = find(algorithm);
  return a != NULL && a->global;
}

const char *pf_optim_list(void) {
  return "bobyqa, sbplx, neldermead, cobyla, praxis (local, multi-start); "
         "crs2, isres, direct, mlsl, esch (global)";
}

/* Data of the NLopt callback. */
struct cb {
  pf_optim_fn f;   /* objective */
  void *user;      /* its data */
  int evals;       /* calls so far */
};

static double objective(unsigned n, const double *y, double *grad, void *data) {
  (void)n;
  (void)grad; /* derivative-free algorithms only */
  struct cb *c = data;
  c->evals++;
  return c->f(y, c->user);
}

/* Sets bounds and tolerances common to the main and a local optimiser.
 * The initial step of each coordinate is at most 0.15 of the box and less
 * than its distance to the nearer bound (BOBYQA would otherwise move a
 * start near a bound inwards by a whole step, away from a good start). */
static int configure(nlopt_opt o, int n, double *y, int maxeval, double ftol, double xtol) {
  int bad = nlopt_set_lower_bounds1(o, 0.0) < 0 || nlopt_set_upper_bounds1(o, 1.0) < 0;
  bad |= nlopt_set_maxeval(o, maxeval) < 0 || nlopt_set_ftol_rel(o, ftol) < 0;
  bad |= nlopt_set_xtol_rel(o, xtol) < 0 || nlopt_set_ftol_abs(o, 1e-14) < 0;
  double dx[128];
  for (int i = 0; i < n && i < 128; i++) {
    y[i] = fmin(fmax(y[i], 0.01), 0.99);
    dx[i] = fmax(0.009, fmin(0.15, 0.9 * fmin(y[i], 1.0 - y[i])));
  }
  if (n <= 128) bad |= nlopt_set_initial_step(o, dx) < 0;
  return bad;
}

enum pf_status pf_optim_minimize(const char *algorithm, int n, double *y,
                                 pf_optim_fn f, void *user, int maxeval,
                                 double ftol_rel, double xtol_rel,
                                 unsigned long seed, struct pf_optim_result *res) {
  const struct algo *a = find(algorithm);
  if (a == NULL) return PF_ERR_INVALID;
  nlopt_srand(seed);
  nlopt_opt o = nlopt_create(a->alg, (unsigned)n), local = NULL;
  if (o == NULL) return PF_ERR_NOMEM;
  struct cb c = {f, user, 0};
  int bad = configure(o, n, y, maxeval, ftol_rel, xtol_rel);
  if (a->alg == NLOPT_G_MLSL_LDS) {
    local = nlopt_create(NLOPT_LN_BOBYQA, (unsigned)n);
    bad |= local == NULL || configure(local, n, y, maxeval / 10 + 1, ftol_rel, xtol_rel) ||
           nlopt_set_local_optimizer(o, local) < 0;
  }
  bad |= nlopt_set_min_objective(o, objective, &c) < 0;
  double fmin = HUGE_VAL;
  nlopt_result r = bad ? NLOPT_INVALID_ARGS : nlopt_optimize(o, y, &fmin);
  res->f = fmin;
  res->evals = c.evals;
  snprintf(res->result, sizeof res->result, "%s", nlopt_result_to_string(r));
  res->converged = r == NLOPT_SUCCESS || r == NLOPT_FTOL_REACHED ||
                   r == NLOPT_XTOL_REACHED || r == NLOPT_STOPVAL_REACHED ||
                   r == NLOPT_ROUNDOFF_LIMITED;
  nlopt_destroy(local);
  nlopt_destroy(o);
  if (r == NLOPT_OUT_OF_MEMORY) return PF_ERR_NOMEM;
  if (r < 0 && r != NLOPT_ROUNDOFF_LIMITED && r != NLOPT_FORCED_STOP && !isfinite(fmin))
    return PF_ERR_INTERNAL;
  return PF_OK;
}
