/* fit.c: pf_fit_run. A multi-start global stage (NLopt, from seeded start
 * points in the unit box of fit_problem.c's coordinates), a
 * Levenberg-Marquardt polish of the best starts (GSL), then the report:
 * fit quality per site checked independently with the forward model
 * (pf_model_eval) at the samples and on a dense grid, standard errors and
 * correlations from the Jacobian in the paper's parameters, flat
 * directions, and a profile-likelihood interval for u_c. */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fit/fit_problem.h"
#include "fit/lsq.h"
#include "fit/optim.h"
#include "pulsefit/fit.h"
#include "pulsefit/model.h"

#define MAX_STARTS 256

void pf_fit_options_init(struct pf_fit_options *o) {
  memset(o, 0, sizeof *o);
  o->seed = 1;
  o->n_starts = 0;        /* 0 = 8 + 8 per term */
  o->local_maxeval = 0;   /* 0 = 25 (n + 1) */
  o->polish_count = 8;
  o->polish_maxiter = 100;
  o->maxeval = 200000;
  o->ftol_rel = 1e-7;
  o->xtol_rel = 1e-5;
  snprintf(o->algorithm, sizeof o->algorithm, "bobyqa");
  o->max_omega_rad_s = 0;
  o->dense_factor = PF_FIT_DENSE_MIN;
  o->profile_u_c = 1;
  o->staged = 1;
  o->tries = 1;
}

int pf_fit_algorithm_known(const char *name) { return pf_optim_known(name); }
const char *pf_fit_algorithm_list(void) { return pf_optim_list(); }

struct pf_fit_result *pf_fit_result_alloc(void) { return calloc(1, sizeof(struct pf_fit_result)); }
void pf_fit_result_free(struct pf_fit_result *r) { free(r); }

/* A small seeded generator (splitmix64): the fit's own, no global state. */
static double rng_unit(unsigned long long *s) {
  unsigned long long z = (*s += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  z ^= z >> 31;
  return (double)(z >> 11) * (1.0 / 9007199254740992.0);
}

/* Everything one run carries around. */
struct run {
  struct fit_problem fp;        /* the problem */
  struct fit_problem coarse;    /* the same on every other sample (global stage) */
  int have_coarse;              /* 1 when coarse is set up */
  int use_coarse;               /* 1 while ssr_at evaluates coarse (global stage) */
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
};

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Sum of squares at y; infeasible points get a large finite value. */
static double ssr_at(const double *y, void *user) {
  struct run *R = user;
  struct fit_problem *fp = R->use_coarse ? &R->coarse : &R->fp;
  if (fp_residuals(fp, y, R->r) != PF_OK) return 1e30;
  double s = 0;
  for (size_t i = 0; i < fp->n_rows; i++) s += R->r[i] * R->r[i];
  return s;
}

/* Every COARSE_STEP-th sample of b into c, its arrays at q (2 c->n). */
#define COARSE_STEP 2
static void coarse_beat(const struct pf_beat *b, struct pf_beat *c, double *q) {
  c->n = (b->n + COARSE_STEP - 1) / COARSE_STEP;
  c->rate_hz = b->rate_hz / COARSE_STEP;
  c->period_s = b->period_s;
  c->t_s = q;
  c->p_mmhg = q + c->n;
  for (size_t j = 0; j < c->n; j++) {
    c->t_s[j] = b->t_s[COARSE_STEP * j];
    c->p_mmhg[j] = b->p_mmhg[COARSE_STEP * j];
  }
}

/* The global stage's problem: p fitted to every other sample of each data
 * set (coarse beats, half the rate). The shape coordinates and their
 * bounds do not depend on the samples (w_max is passed in, not derived
 * from them), so a unit point means the same model in both problems, up
 * to FP_AMP's peak flow being the peak over the samples of each. The
 * half-rate grid still has 8 samples per turn of the fastest oscillation
 * allowed (w_max = Nyquist/8 of the full rate, model-notes §4), enough to
 * rank basins, at half the cost per evaluation; the LM polish then fits
 * all samples. Leaves have_coarse 0 (the full problem is used) when a
 * data set would keep fewer than COARSE_MIN_N samples. */
#define COARSE_MIN_N 16
static enum pf_status setup_coarse(struct run *R, const struct pf_params *p,
                                   const struct pf_fit_data *data, int n_data, double w_max,
                                   struct pf_error *err) {
  size_t total = 0;
  for (int d = 0; d < n_data; d++) {
    size_t n = (data[d].beat->n + COARSE_STEP - 1) / COARSE_STEP;
    if (n < COARSE_MIN_N) return PF_OK;
    total += n;
  }
  R->cbuf = malloc(sizeof(double) * 2 * total);
  if (R->cbuf == NULL) return pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
  struct pf_fit_data cd[PF_FIT_MAX_DATA];
  double *q = R->cbuf;
  for (int d = 0; d < n_data; d++) {
    coarse_beat(data[d].beat, &R->cbeat[d], q);
    q += 2 * R->cbeat[d].n;
    cd[d] = data[d];
    cd[d].beat = &R->cbeat[d];
  }
  enum pf_status st = fp_init(&R->coarse, p, cd, n_data, w_max, err);
  R->have_coarse = st == PF_OK;
  return st;
}

/* LM works on unbounded v; y = clamp(v, 0, 1) keeps it in the unit box
 * (a coordinate pushed past a bound stops there: its gradient is zero). */
#define V2Y(v) fmin(fmax((v), 0.0), 1.0)
#define Y2V(y) (y)
static int lm_residuals(const double *v, double *r, void *user) {
  struct run *R = user;
  double y[PF_FIT_MAX_FREE];
  for (int i = 0; i < R->fp.n_coord; i++) y[i] = V2Y(v[i]);
  return fp_residuals(R->use_coarse ? &R->coarse : &R->fp, y, r) == PF_OK ? 0 : -1;
}

/* Polishes y with Levenberg-Marquardt; returns the new sum of squares. */
static double polish(struct run *R, double *y, int maxiter, char *why, size_t why_size,
                     int *ok) {
  int n = R->fp.n_coord, iters = 0;
  size_t rows = R->use_coarse ? R->coarse.n_rows : R->fp.n_rows;
  double v[PF_FIT_MAX_FREE];
  for (int i = 0; i < n; i++) v[i] = Y2V(y[i]);
  enum pf_status st = n > 0 ? pf_lsq_lm(lm_residuals, R, rows, (size_t)n, v,
                                        maxiter, 1e-7, 1e-4, &iters,
                                        why, why_size)
                            : PF_OK;
  if (n == 0) snprintf(why, why_size, "linear only");
  *ok = st == PF_OK;
  if (st == PF_ERR_NOMEM) R->nomem = 1;
  if (st == PF_OK || st == PF_ERR_NOCONV)
    for (int i = 0; i < n; i++) y[i] = V2Y(v[i]);
  double f = ssr_at(y, R);
  if (st == PF_ERR_NOCONV) {
    /* Out of iterations: converged in value if 20 more barely help. */
    char again[48];
    st = pf_lsq_lm(lm_residuals, R, rows, (size_t)n, v, 20, 1e-7, 1e-10, &iters,
                   again, sizeof again);
    if (st == PF_ERR_NOMEM) R->nomem = 1;
    double y2[PF_FIT_MAX_FREE];
    for (int i = 0; i < n; i++) y2[i] = V2Y(v[i]);
    double f2 = ssr_at(y2, R);
    if (f2 <= f) {
      *ok = st == PF_OK || (f - f2) <= 1e-6 * f;
      if (st != PF_OK && *ok) snprintf(why, why_size, "sum of squares stalled (rel. change < 1e-6)");
      memcpy(y, y2, sizeof(double) * (size_t)n);
      f = f2;
    }
  }
  return f;
}

/* A random start: log-uniform magnitudes for amplitudes, uniform else. */
static void random_start(struct fit_problem *fp, const int *fresh, unsigned long long *s,
                         double *y) {
  fp_start_unit(fp, y);
  for (int i = 0; i < fp->n_coord; i++) {
    const struct fp_coord *c = &fp->coord[i];
    if (!fresh[i]) continue;
    if (c->kind == FP_AMP) { /* peak flow: log-uniform in 0.03 .. 3 m/s */
      double mag = 3.0 * pow(10.0, -2.0 * rng_unit(s));
      double a = rng_unit(s) < 0.5 ? -mag : mag;
      y[i] = fp_to_unit(fp, i, fmin(fmax(a, c->lo), c->hi));
    } else {
      y[i] = rng_unit(s);
    }
  }
}

/* One start's outcome. */
struct start {
  double f;                   /* sum of squares after the local stage */
  double y[PF_FIT_MAX_FREE];  /* its point */
  char result[48];            /* NLopt result */
};

static int cmp_start(const void *a, const void *b) {
  double fa = ((const struct start *)a)->f, fb = ((const struct start *)b)->f;
  return (fa > fb) - (fa < fb);
}

/* Tries coordinate i of y at each unit value u[0..n-1], the rest held,
 * and keeps the best (y[i] stays when none beats f, the sum of squares at
 * y). Returns the sum of squares at the new y. */
static double scan_coord(struct run *R, double *y, int i, const double *u, size_t n,
                         double f) {
  double best = y[i];
  for (size_t k = 0; k < n; k++) {
    y[i] = u[k];
    double g = ssr_at(y, R);
    if (g < f) {
      f = g;
      best = y[i];
    }
  }
  y[i] = best;
  return f;
}

/* Peak flows tried for each fresh term of a screened point, m/s, with
 * both signs: a log grid over the random range (0.03 .. 3 m/s). */
static const double SCREEN_PEAKS_M_S[] = {0.03, 0.1, 0.3, 1.0, 3.0};
#define N_SCREEN_PEAKS (sizeof SCREEN_PEAKS_M_S / sizeof SCREEN_PEAKS_M_S[0])

/* The sum of squares of a random point y; in a later stage, with each
 * fresh term's peak flow set to the best of its random value and
 * SCREEN_PEAKS_M_S (y keeps the best). There a shape judged at a random
 * amplitude is mostly judged by the amplitude, and the best-looking new
 * terms would be the ones that nearly vanish and leave the last stage's
 * fit as it was. A peak-flow change costs no Bessel evaluation (the
 * shape is cached). In a first stage, where every term is new, the scan
 * was measured to make starts less diverse and fits worse. */
static double screen_point(struct run *R, double *y) {
  double f = ssr_at(y, R), u[2 * N_SCREEN_PEAKS];
  for (int i = 0; i < R->fp.n_coord && !R->first; i++) {
    const struct fp_coord *c = &R->fp.coord[i];
    if (!R->fresh[i] || c->kind != FP_AMP) continue;
    for (size_t k = 0; k < 2 * N_SCREEN_PEAKS; k++) {
      double a = (k % 2 ? -1.0 : 1.0) * SCREEN_PEAKS_M_S[k / 2];
      u[k] = fp_to_unit(&R->fp, i, fmin(fmax(a, c->lo), c->hi));
    }
    f = scan_coord(R, y, i, u, 2 * N_SCREEN_PEAKS, f);
  }
  return f;
}

/* The start points: the parameter file's values, then the best of
 * SCREEN_PER_START random points per remaining start (SCREEN_PER_LATER in
 * a later stage, where each point also scans its new term's peak flow;
 * screen_point), screened by their sum of squares: cheap, and far better
 * than blind starts in a landscape as multi-modal as the oscillation
 * phase and front time make it. */
#define SCREEN_PER_START 64
#define SCREEN_PER_LATER 32 /* later stages: each point scans its new term's peak flow */
static void screen(struct run *R, struct start *st, int n_starts, unsigned long long *seed) {
  fp_start_unit(&R->fp, st[0].y);
  int m = n_starts - 1, n = R->fp.n_coord;
  if (m <= 0) return;
  int total = m * (R->first ? SCREEN_PER_START : SCREEN_PER_LATER);
  struct start *pool = malloc(sizeof *pool * (size_t)total);
  if (pool == NULL) { /* the fit ends PF_ERR_NOMEM (no silent fallback) */
    R->nomem = 1;
    return;
  }
  for (int i = 0; i < total; i++) {
    random_start(&R->fp, R->fresh, seed, pool[i].y);
    pool[i].f = screen_point(R, pool[i].y);
  }
  R->budget -= total;
  qsort(pool, (size_t)total, sizeof *pool, cmp_start);
  for (int s = 1; s < n_starts; s++) memcpy(st[s].y, pool[s - 1].y, sizeof(double) * (size_t)n);
  free(pool);
}

/* Ends the coarse part of the global stage: the starts' sums of squares
 * on all samples (what the polish and the start statistics compare). */
static void rescore_full(struct run *R, struct start *st, int n) {
  if (!R->use_coarse) return;
  R->use_coarse = 0;
  for (int s = 0; s < n; s++) st[s].f = ssr_at(st[s].y, R);
  R->budget -= n;
}

/* Global stage: n starts, each a local NLopt run (or one global run); the
 * screening and the NLopt runs on the coarse problem (setup_coarse). */
static enum pf_status global_stage(struct run *R, struct start *st, int *n_out,
                                   struct pf_error *err) {
  const struct pf_fit_options *o = R->opt;
  int n = R->fp.n_coord, n_starts = o->n_starts > 0 ? o->n_starts : R->first ? 8 + 8 * R->n_new_terms : 4 + 4 * R->n_new_terms;
  if (n_starts > MAX_STARTS) n_starts = MAX_STARTS;
  int local = o->local_maxeval > 0 ? o->local_maxeval : 25 * (n + 1);
  int global = pf_optim_is_global(o->algorithm);
  if (global) n_starts = 1;
  unsigned long long seed = o->seed * 0x9E3779B97F4A7C15ULL + 12345;
  R->use_coarse = R->have_coarse;
  screen(R, st, n_starts, &seed);
  if (R->nomem) return pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
  for (int s = 0; s < n_starts; s++) {
    enum pf_status ost = PF_OK;
    struct pf_optim_result res = {0};
    int budget = global ? (int)fmin(R->budget, 400.0 * (n + 1)) : local;
    if (n == 0) {
      st[s].f = ssr_at(st[s].y, R);
      snprintf(st[s].result, sizeof st[s].result, "linear only");
    } else if ((ost = pf_optim_minimize(o->algorithm, n, st[s].y, ssr_at, R, budget, o->ftol_rel,
                                        o->xtol_rel, o->seed + (unsigned long)s, &res)) != PF_OK) {
      if (ost == PF_ERR_NOMEM) return pf_error_set(err, ost, NULL, 0, "out of memory (NLopt)");
      return pf_error_set(err, PF_ERR_INTERNAL, NULL, 0, "NLopt failed: %s", res.result);
    } else {
      st[s].f = res.f;
      snprintf(st[s].result, sizeof st[s].result, "%s", res.result);
    }
    R->budget -= res.evals;
    *n_out = s + 1;
    if (R->budget <= 0) break;
  }
  rescore_full(R, st, *n_out);
  qsort(st, (size_t)*n_out, sizeof *st, cmp_start);
  return PF_OK;
}

/* Fit quality of data set d at params p, with the forward model itself. */
static enum pf_status site_quality(const struct pf_params *p, const struct pf_fit_data *d,
                                   int dense_factor, struct pf_fit_site *q) {
  const struct pf_beat *b = d->beat;
  struct pf_model m;
  if (pf_model_init(&m, p, d->site, NULL) != PF_OK) return PF_ERR_DOMAIN;
  size_t nd = (b->n - 1) * (size_t)dense_factor + 1;
  double *P = malloc(sizeof(double) * (b->n + 3 * nd));
  if (P == NULL) return PF_ERR_NOMEM;
  double *td = P + b->n, *Pd = td + nd, *Id = Pd + nd;
  struct pf_model_out out = {.P_mmHg = P};
  enum pf_status st = pf_model_eval(&m, b->t_s, b->n, &out);
  for (size_t j = 0; j < nd; j++) td[j] = b->t_s[0] + (double)j * (b->t_s[1] - b->t_s[0]) / dense_factor;
  out.P_mmHg = Pd;
  if (st == PF_OK) st = pf_model_eval(&m, td, nd, &out);
  if (st == PF_OK) {
    pf_beat_eval(b, td, nd, Id);
    double ss = 0, mean = 0, st2 = 0, maxr = 0, dense = 0;
    double smax = -INFINITY, smin = INFINITY, fmax_ = -INFINITY, fmin_ = INFINITY;
    for (size_t j = 0; j < b->n; j++) mean += b->p_mmhg[j] / (double)b->n;
    for (size_t j = 0; j < b->n; j++) {
      double r = P[j] - b->p_mmhg[j];
      ss += r * r;
      st2 += (b->p_mmhg[j] - mean) * (b->p_mmhg[j] - mean);
      maxr = fmax(maxr, fabs(r));
      smax = fmax(smax, b->p_mmhg[j]);
      smin = fmin(smin, b->p_mmhg[j]);
      fmax_ = fmax(fmax_, P[j]);
      fmin_ = fmin(fmin_, P[j]);
    }
    for (size_t j = 0; j < nd; j++) dense = fmax(dense, fabs(Pd[j] - Id[j]));
    q->site = d->site;
    q->n = b->n;
    q->rmse_mmhg = sqrt(ss / (double)b->n);
    q->max_abs_residual_mmhg = maxr;
    q->dense_max_dev_mmhg = dense;
    q->r2 = st2 > 0 ? 1 - ss / st2 : NAN;
    q->sbp_err_mmhg = fmax_ - smax;
    q->dbp_err_mmhg = fmin_ - smin;
    q->pp_err_mmhg = (fmax_ - fmin_) - (smax - smin);
  }
  free(P);
  return st;
}

/* The free parameters reported: file order, P_ref of a joint fit once. */
static int list_free(struct pf_params *p, const struct fit_problem *fp,
                     struct pf_param **lst, const struct pf_key_info **info,
                     char (*names)[PF_NAME_MAX + 16]) {
  int n = 0, nk;
  for (int d = 0; d < fp->n_data; d++) {
    struct pf_site *s = &p->site[fp->data[d].site];
    const struct pf_key_info *keys = pf_params_keys(PF_SEC_SITE, &nk);
    for (int k = 0; k < nk && n < PF_FIT_MAX_FREE; k++) {
      if (!s->p[k].is_free || (k == PF_SITE_P_REF && d > 0)) continue;
      snprintf(names[n], PF_NAME_MAX + 16, "%s.%s", s->name, keys[k].name);
      info[n] = &keys[k];
      lst[n++] = &s->p[k];
    }
  }
  const struct pf_key_info *sk = pf_params_keys(PF_SEC_SOLITARY, &nk);
  for (int k = 0; k < nk && n < PF_FIT_MAX_FREE; k++) {
    if (!p->sol.p[k].is_free) continue;
    snprintf(names[n], PF_NAME_MAX + 16, "solitary.%s", sk[k].name);
    info[n] = &sk[k];
    lst[n++] = &p->sol.p[k];
  }
  for (int i = 0; i < fp->n_terms; i++) {
    struct pf_term *t = &p->term[fp->term_index[i]];
    const struct pf_key_info *keys = pf_params_keys(PF_SEC_TERM, &nk);
    for (int k = 0; k < nk && n < PF_FIT_MAX_FREE; k++) {
      if (!t->p[k].is_free) continue;
      snprintf(names[n], PF_NAME_MAX + 16, "%s.%s", t->name, keys[k].name);
      info[n] = &keys[k];
      lst[n++] = &t->p[k];
    }
  }
  return n;
}

/* Residuals of the forward model at the params p (all data sets). */
static enum pf_status model_residuals(const struct pf_params *p, const struct pf_fit_data *data,
                                      int n_data, double *r) {
  size_t row = 0;
  for (int d = 0; d < n_data; d++) {
    struct pf_model m;
    if (pf_model_init(&m, p, data[d].site, NULL) != PF_OK) return PF_ERR_DOMAIN;
    struct pf_model_out out = {.P_mmHg = r + row};
    if (pf_model_eval(&m, data[d].beat->t_s, data[d].beat->n, &out) != PF_OK)
      return PF_ERR_DOMAIN;
    for (size_t j = 0; j < data[d].beat->n; j++) r[row + j] -= data[d].beat->p_mmhg[j];
    row += data[d].beat->n;
  }
  return PF_OK;
}

/* Sets a parameter and, for P_ref, every site's (a joint fit shares it). */
static void set_param(struct pf_params *p, struct pf_param *q, const struct pf_key_info *info,
                      double v) {
  q->value = v;
  if (strcmp(info->name, "P_ref") == 0)
    for (int s = 0; s < p->n_sites; s++) p->site[s].p[PF_SITE_P_REF].value = v;
}

/* Standard errors, CIs, correlations and flat directions from the
 * central-difference Jacobian of the forward model in the paper's
 * parameters. */
static enum pf_status uncertainty(struct pf_fit_result *res, const struct fit_problem *fp,
                                  const struct pf_fit_data *data, int n_data, double ssr) {
  struct pf_params *work = malloc(sizeof *work);
  struct pf_param *lst[PF_FIT_MAX_FREE];
  const struct pf_key_info *info[PF_FIT_MAX_FREE];
  char names[PF_FIT_MAX_FREE][PF_NAME_MAX + 16];
  size_t n = fp->n_rows;
  int p = list_free(&res->fitted, fp, lst, info, names);
  double *J = malloc(sizeof(double) * (n * (size_t)p + 2 * n + (size_t)p * (size_t)p));
  int degen[PF_FIT_MAX_FREE] = {0};
  enum pf_status st = work && J ? PF_OK : PF_ERR_NOMEM;
  double *rp = J + n * (size_t)p, *rm = rp + n, *cov = rm + n;
  res->n_free = p;
  res->n_data_total = (int)n;
  res->dof = (int)n - p;
  double *r0 = malloc(sizeof(double) * n);
  if (r0 == NULL || (st == PF_OK && model_residuals(&res->fitted, data, n_data, r0) != PF_OK))
    st = r0 ? PF_ERR_DOMAIN : PF_ERR_NOMEM;
  for (int k = 0; k < p && st == PF_OK; k++) {
    /* Central differences; one-sided at a bound or where one side leaves
     * the model's domain; a column that cannot be formed is flat. */
    double v = lst[k]->value, span = lst[k]->hi - lst[k]->lo;
    double h = 1e-6 * fmax(fabs(v), 1e-3 * span);
    struct pf_param *q = (struct pf_param *)((char *)work + ((char *)lst[k] - (char *)&res->fitted));
    *work = res->fitted;
    set_param(work, q, info[k], v + h);
    int up = v + h <= lst[k]->hi && model_residuals(work, data, n_data, rp) == PF_OK;
    set_param(work, q, info[k], v - h);
    int down = v - h >= lst[k]->lo && model_residuals(work, data, n_data, rm) == PF_OK;
    double den = up && down ? 2 * h : h;
    if (!up) memcpy(rp, r0, sizeof(double) * n);
    if (!down) memcpy(rm, r0, sizeof(double) * n);
    if (!up && !down) degen[k] = 1;
    for (size_t i = 0; i < n; i++) J[i * (size_t)p + (size_t)k] = (rp[i] - rm[i]) / den;
  }
  free(r0);
  double s2 = res->dof > 0 ? ssr / res->dof : NAN;
  int flat[PF_FIT_MAX_FREE] = {0};
  if (st == PF_OK && res->dof > 0)
    st = pf_lsq_covariance(J, n, (size_t)p, s2, 1e-9, cov, flat, &res->rank_cond);
  for (int k = 0; k < p; k++) degen[k] |= flat[k];
  double tq = pf_lsq_t_quantile(0.975, res->dof);
  res->degeneracy[0] = '\0';
  for (int k = 0; k < p; k++) {
    struct pf_fit_param *fpp = &res->param[k];
    snprintf(fpp->qname, sizeof fpp->qname, "%s", names[k]);
    fpp->value = lst[k]->value;
    fpp->lo = lst[k]->lo;
    fpp->hi = lst[k]->hi;
    fpp->info = info[k];
    fpp->profile_lo = fpp->profile_hi = NAN;
    double tol = 1e-6 * (fpp->hi - fpp->lo);
    fpp->at_bound = fabs(fpp->value - fpp->lo) <= tol || fabs(fpp->value - fpp->hi) <= tol;
    fpp->outside_bounds = fpp->value < fpp->lo - tol || fpp->value > fpp->hi + tol;
    double var = st == PF_OK && res->dof > 0 ? cov[k * p + k] : NAN;
    fpp->stderr_ = degen[k] || !(var >= 0) ? NAN : sqrt(var);
    /* The Wald interval, clipped to the bounds (the parameter space). */
    fpp->ci95_lo = fmax(fpp->value - tq * fpp->stderr_, fpp->lo);
    fpp->ci95_hi = fmin(fpp->value + tq * fpp->stderr_, fpp->hi);
    if (degen[k]) {
      size_t len = strlen(res->degeneracy);
      snprintf(res->degeneracy + len, sizeof res->degeneracy - len, "%s%s",
               len ? ", " : "flat direction among: ", names[k]);
    }
    for (int j = 0; j < p; j++) {
      double c = st == PF_OK ? cov[k * p + j] / sqrt(cov[k * p + k] * cov[j * p + j]) : NAN;
      res->corr[k * p + j] = degen[k] || degen[j] ? NAN : c;
    }
  }
  free(work);
  free(J);
  return st == PF_ERR_INVALID ? PF_OK : st;
}

/* Sum of squares with linear parameter l held at v and the nonlinear
 * coordinates re-minimised from y by a short LM run (PROFILE_ITER
 * iterations, no retry: a profile point needs the sum of squares to about
 * 1%, not a converged point); y gets the new point. */
#define PROFILE_ITER 15
static double ssr_with_linear(struct run *R, struct fp_linear *l, double v, double *y) {
  double keep = l->param->value, w[PF_FIT_MAX_FREE];
  int n = R->fp.n_coord, iters = 0;
  l->free = 0;
  l->param->value = v;
  for (int i = 0; i < n; i++) w[i] = Y2V(y[i]);
  char why[64];
  enum pf_status st = n > 0 ? pf_lsq_lm(lm_residuals, R, R->fp.n_rows, (size_t)n, w, PROFILE_ITER,
                                        1e-7, 1e-4, &iters, why, sizeof why)
                            : PF_OK;
  if (st == PF_ERR_NOMEM) R->nomem = 1;
  if (st == PF_OK || st == PF_ERR_NOCONV)
    for (int i = 0; i < n; i++) y[i] = V2Y(w[i]);
  double f = ssr_at(y, R);
  l->free = 1;
  l->param->value = keep;
  return f;
}

/* One end of the profile-likelihood interval of linear parameter l: the
 * distance d from v0 (direction dir = +-1) where the profile sum of squares
 * reaches thr. The signed root z(d) = sqrt(SSR(d) - ssr0) is linear in d
 * for a quadratic sum of squares, so the search starts at the Wald end d1
 * and steps by secant / regula falsi on z until z is within 2% of its
 * target or the bracket is 1% wide (the inner polishes are short, so z is
 * known to about that), at most PROFILE_STEPS polishes. Each polish starts
 * from the point of the farthest d found inside. Returns the bound when the
 * profile stays below thr up to it, NaN when it cannot be bracketed. */
#define PROFILE_STEPS 6
static double profile_end(struct run *R, struct fp_linear *l, double v0, double d1,
                          double dir, double ssr0, double thr, const double *y0) {
  double zt = sqrt(thr - ssr0), bound = dir > 0 ? l->hi : l->lo, dmax = fabs(bound - v0);
  double d_in = 0, z_in = 0, d_out = NAN, z_out = NAN, d = fmin(d1, dmax);
  if (!(dmax > 0)) return bound; /* at the bound already */
  double y_in[PF_FIT_MAX_FREE], y[PF_FIT_MAX_FREE];
  size_t bytes = sizeof(double) * (size_t)R->fp.n_coord;
  memcpy(y_in, y0, bytes);
  for (int it = 0; it < PROFILE_STEPS && d > 0; it++) {
    memcpy(y, y_in, bytes);
    double f = ssr_with_linear(R, l, v0 + dir * d, y);
    if (!(f < 1e29)) { /* infeasible there: the end lies before */
      d_out = d;
      z_out = INFINITY;
    } else {
      double z = sqrt(fmax(f - ssr0, 0.0));
      if (fabs(z - zt) <= 0.02 * zt) return v0 + dir * d;
      if (z < zt) {
        if (d >= dmax) return bound;
        d_in = d;
        z_in = z;
        memcpy(y_in, y, bytes);
      } else {
        d_out = d;
        z_out = z;
      }
    }
    double next;
    if (isnan(d_out)) /* not bracketed: extrapolate z linearly, at most x4 */
      next = z_in > 0 ? fmin(d_in * zt / z_in, 4 * d_in) : 4 * d_in;
    else if (isfinite(z_out)) /* regula falsi, kept off the bracket ends */
      next = d_in + (d_out - d_in) * (zt - z_in) / (z_out - z_in);
    else
      next = 0.5 * (d_in + d_out);
    double gap = isnan(d_out) ? 0 : d_out - d_in;
    if (gap > 0 && gap <= 0.01 * d_out) break;
    if (gap > 0) next = fmin(fmax(next, d_in + 0.05 * gap), d_out - 0.05 * gap);
    d = fmin(next, dmax);
  }
  return isnan(d_out) ? NAN : v0 + dir * 0.5 * (d_in + d_out);
}

/* The reported free parameter for linear parameter l, or NULL. */
static struct pf_fit_param *linear_entry(struct run *R, struct pf_fit_result *res,
                                         const struct fp_linear *l) {
  char q[PF_NAME_MAX + 16];
  int site = l->kind == FL_UC ? R->fp.data[l->data].site : R->fp.data[0].site;
  snprintf(q, sizeof q, "%s.%s", R->fp.p.site[site].name, l->kind == FL_UC ? "u_c" : "P_ref");
  for (int i = 0; i < res->n_free; i++)
    if (strcmp(res->param[i].qname, q) == 0) return &res->param[i];
  return NULL;
}

/* Profile-likelihood 95% intervals of the free u_c (the clinical index):
 * where the sum of squares, re-minimised over everything else, rises to
 * SSR_min (1 + F(0.95; 1, dof)/dof). The code serves any linear parameter;
 * P_ref's was measured (recovery study, docs/fitting.md) to cover no better
 * than its Wald interval, so it is not computed. */
static void profile_linear(struct run *R, struct pf_fit_result *res, const double *y,
                           double ssr) {
  if (res->dof <= 0) return;
  double F = pf_lsq_f1_quantile(0.95, res->dof), thr = ssr * (1.0 + F / res->dof);
  for (int k = 0; k < R->fp.n_lin; k++) {
    struct fp_linear *l = &R->fp.lin[k];
    if (l->kind != FL_UC || !l->free) continue;
    struct pf_fit_param *e = linear_entry(R, res, l);
    if (e == NULL) continue;
    double v0 = l->value, se = e->stderr_;
    double d1 = isfinite(se) && se > 0 ? sqrt(F) * se : fmax(1e-3, 0.05 * fabs(v0));
    e->profile_lo = profile_end(R, l, v0, d1, -1, ssr, thr, y);
    e->profile_hi = profile_end(R, l, v0, d1, +1, ssr, thr, y);
    if (l->kind == FL_UC) {
      res->site[l->data].u_c_profile_lo = e->profile_lo;
      res->site[l->data].u_c_profile_hi = e->profile_hi;
    }
  }
  ssr_at(y, R); /* leave the problem at the optimum */
}

/* Data a fit cannot use: a flat line or a non-systemic pressure. */
static int unfittable(const struct pf_params *p, const struct pf_fit_data *data, int n_data,
                      char *msg, size_t size) {
  for (int d = 0; d < n_data; d++) {
    const struct pf_beat *b = data[d].beat;
    if (b == NULL || b->n < 8) continue;
    double lo = INFINITY, hi = -INFINITY, mean = 0;
    for (size_t j = 0; j < b->n; j++) {
      lo = fmin(lo, b->p_mmhg[j]);
      hi = fmax(hi, b->p_mmhg[j]);
      mean += b->p_mmhg[j] / (double)b->n;
    }
    const char *site = data[d].site >= 0 && data[d].site < p->n_sites ? p->site[data[d].site].name : "?";
    if (hi - lo < 2.0) {
      snprintf(msg, size, "site %s: flat line (pulse pressure %.3g mmHg); nothing to fit", site, hi - lo);
      return 1;
    }
    /* The input layer's rule (waveform.c): a mean below 30 mmHg, or a
     * recording it flagged (a PAP-type signal). */
    int flagged = data[d].rep != NULL && (data[d].rep->warnings & PF_WARN_NOT_SYSTEMIC);
    if (mean < 30.0 || flagged) {
      snprintf(msg, size, "site %s: not a systemic arterial pressure (mean %.1f mmHg%s); "
               "the model describes systemic arteries", site, mean,
               flagged ? ", flagged by the input layer" : "");
      return 1;
    }
  }
  return 0;
}

/* Start statistics of the local stage. */
static void start_stats(struct pf_fit_result *res, const struct start *st, int n, size_t rows) {
  double rm[MAX_STARTS];
  int k = 0;
  for (int s = 0; s < n; s++)
    if (st[s].f < 1e29) rm[k++] = sqrt(st[s].f / (double)rows);
  res->starts = n;
  if (k == 0) return;
  /* st is sorted: rm is ascending. */
  res->start_rmse_min = rm[0];
  res->start_rmse_median = rm[k / 2];
  res->start_rmse_max = rm[k - 1];
  for (int s = 0; s < k; s++) res->starts_at_best += rm[s] <= 1.01 * rm[0];
}

/* Local stage done: polish the best few and keep the best. */
/* One polished candidate. */
struct cand {
  double f;                   /* sum of squares */
  int ok;                     /* LM converged */
  int start;                  /* start it came from */
  double y[PF_FIT_MAX_FREE];  /* point */
  char why[48];               /* LM outcome */
};

static int cmp_cand(const void *a, const void *b) {
  double fa = ((const struct cand *)a)->f, fb = ((const struct cand *)b)->f;
  return (fa > fb) - (fa < fb);
}

/* 1 for the coordinates of P_s's shape (t_s, t0 of Eq. 59): moving them
 * costs no Bessel evaluation, only the basis and the linear solve. */
static int is_ps_shape(const struct fit_problem *fp, int i) {
  const struct fp_coord *c = &fp->coord[i];
  return c->kind == FP_PAPER &&
         (c->param == &fp->p.sol.p[PF_SOL_T_S] || c->param == &fp->p.sol.p[PF_SOL_T0]);
}

/* Sweeps each P_s shape coordinate of y over its whole range (SWEEP_POINTS
 * steps in unit coordinates) with the rest held, and moves y to the best
 * point. The sum of squares is bimodal in t_s: besides the true basin there
 * is one at large t_s with b1 at its bound, where the flow shape is right
 * but P_s is not, and local runs from there stay there. Returns the sum of
 * squares at y (f when no point is better). */
#define SWEEP_POINTS 24
static double sweep_ps(struct run *R, double *y, double f) {
  double u[SWEEP_POINTS + 1];
  for (int k = 0; k <= SWEEP_POINTS; k++) u[k] = (double)k / SWEEP_POINTS;
  for (int i = 0; i < R->fp.n_coord; i++)
    if (is_ps_shape(&R->fp, i)) f = scan_coord(R, y, i, u, SWEEP_POINTS + 1, f);
  return f;
}

/* After a polish of candidate c: if a P_s sweep finds a sum of squares
 * lower by SWEEP_GAIN or more (another basin, not the same one polished
 * further), polish again from there and keep what is better. */
#define SWEEP_GAIN 0.02
static void sweep_and_repolish(struct run *R, struct cand *c, int iters) {
  int n = R->fp.n_coord;
  double y[PF_FIT_MAX_FREE];
  memcpy(y, c->y, sizeof(double) * (size_t)n);
  double f = sweep_ps(R, y, c->f);
  if (!(f < (1.0 - SWEEP_GAIN) * c->f)) return;
  int ok;
  char why[48];
  f = polish(R, y, iters, why, sizeof why, &ok);
  if (f < c->f) {
    c->f = f;
    c->ok = ok;
    memcpy(c->y, y, sizeof(double) * (size_t)n);
    snprintf(c->why, sizeof c->why, "%s", why);
  }
}

/* Successive halving over the best local optima: up to polish_count of
 * them get a short LM run (a quarter of polish_maxiter), the best two a
 * full one, and the winner, if still not converged, five times that. */
static void polish_best(struct run *R, struct start *st, int n_starts, double *y_best,
                        double *f_best, struct pf_fit_result *res) {
  int K = R->opt->polish_count < n_starts ? R->opt->polish_count : n_starts;
  if (!R->final && K > 3) K = 3; /* an intermediate stage only seeds the next */
  if (K < 1) K = 1;
  if (K > 16) K = 16;
  int n = R->fp.n_coord, m = 0;
  struct cand c[16] = {{0}};
  size_t bytes = sizeof(double) * (size_t)n;
  int short_iter = R->opt->polish_maxiter / 4 > 5 ? R->opt->polish_maxiter / 4 : 5;
  R->use_coarse = R->have_coarse; /* the short runs on the coarse samples (one-stage fits) */
  for (int k = 0; k < n_starts && m < K; k++) {
    int same = 0; /* next to an optimum already polished: the same basin */
    for (int e = 0; e < m && !same; e++) {
      double dmax = 0;
      for (int i = 0; i < n; i++) dmax = fmax(dmax, fabs(st[k].y[i] - c[e].y[i]));
      same = dmax < 0.02;
    }
    if (same) continue;
    memcpy(c[m].y, st[k].y, bytes);
    c[m].start = k;
    double f0 = R->use_coarse ? ssr_at(st[k].y, R) : st[k].f;
    c[m].f = polish(R, c[m].y, short_iter, c[m].why, sizeof c[m].why, &c[m].ok);
    if (f0 < c[m].f) { /* LM made it worse (should not): keep the start */
      memcpy(c[m].y, st[k].y, bytes);
      c[m].f = ssr_at(c[m].y, R);
    }
    sweep_and_repolish(R, &c[m], short_iter);
    m++;
  }
  if (R->use_coarse) { /* back to all samples: re-score; the best two get full runs */
    R->use_coarse = 0;
    for (int e = 0; e < m; e++) {
      c[e].f = ssr_at(c[e].y, R);
      c[e].ok = 0;
    }
  }
  qsort(c, (size_t)m, sizeof *c, cmp_cand);
  for (int k = 0; k < m && k < 2; k++)
    if (!c[k].ok) {
      double y[PF_FIT_MAX_FREE];
      memcpy(y, c[k].y, bytes);
      int ok;
      char why[48];
      double f = polish(R, y, R->opt->polish_maxiter, why, sizeof why, &ok);
      if (f <= c[k].f) {
        c[k].f = f;
        c[k].ok = ok;
        memcpy(c[k].y, y, bytes);
        snprintf(c[k].why, sizeof c[k].why, "%s", why);
      }
    }
  if (m > 1) qsort(c, 2, sizeof *c, cmp_cand);
  if (m > 0 && !c[0].ok) {
    double y[PF_FIT_MAX_FREE];
    memcpy(y, c[0].y, bytes);
    int ok;
    char why[48];
    double f = polish(R, y, 5 * R->opt->polish_maxiter, why, sizeof why, &ok);
    if (f <= c[0].f) {
      c[0].f = f;
      c[0].ok = ok;
      memcpy(c[0].y, y, bytes);
      snprintf(c[0].why, sizeof c[0].why, "%s", why);
    }
  }
  *f_best = m > 0 ? c[0].f : INFINITY;
  if (m > 0) {
    memcpy(y_best, c[0].y, bytes);
    snprintf(res->local_result, sizeof res->local_result, "%s", st[c[0].start].result);
    snprintf(res->polish_result, sizeof res->polish_result, "%s", c[0].why);
  }
  int ok_best = m > 0 && c[0].ok;
  res->status = ok_best ? PF_FIT_OK : PF_FIT_NOT_CONVERGED;
  if (!ok_best)
    snprintf(res->message, sizeof res->message,
             "Levenberg-Marquardt polish did not converge (%s)", res->polish_result);
}

/* Quality of every site at the fitted parameters. */
static enum pf_status all_quality(struct pf_fit_result *res, const struct pf_fit_data *data,
                                  int n_data, int dense) {
  res->n_sites = n_data;
  for (int d = 0; d < n_data; d++) {
    res->site[d].u_c_profile_lo = res->site[d].u_c_profile_hi = NAN;
    enum pf_status st = site_quality(&res->fitted, &data[d], dense, &res->site[d]);
    if (st != PF_OK) return st;
  }
  return PF_OK;
}

/* Which coordinates a stage randomises: those of the terms it adds (all of
 * them in the first stage or an unstaged fit), site and solitary ones only
 * in the first stage. */
static void mark_fresh(struct run *R, const unsigned *is_new, int first) {
  R->n_new_terms = 0;
  R->first = first;
  for (int i = 0; i < R->fp.n_terms; i++) R->n_new_terms += (int)is_new[R->fp.term_index[i]];
  for (int i = 0; i < R->fp.n_coord; i++) {
    int t = R->fp.coord[i].term;
    R->fresh[i] = t >= 0 ? (int)is_new[R->fp.term_index[t]] : first;
  }
}

/* One fit of params p (a stage, or the whole fit when final): global
 * stage, polish, and for the final stage the whole report. */
static enum pf_status run_stage(const struct pf_params *p, const unsigned *is_new, int first,
                                int final, const struct pf_fit_data *data, int n_data,
                                const struct pf_fit_options *opt, struct pf_fit_result *res,
                                long *evals, double *ssr, struct pf_error *err) {
  struct run *R = calloc(1, sizeof *R);
  struct start *st = R ? calloc(MAX_STARTS, sizeof *st) : NULL;
  if (st == NULL) {
    free(R);
    return pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
  }
  R->opt = opt;
  R->budget = opt->maxeval - *evals;
  double rate = data[0].beat->rate_hz;
  double w_max = opt->max_omega_rad_s > 0 ? opt->max_omega_rad_s : 3.14159265358979 * rate / 8;
  enum pf_status s = fp_init(&R->fp, p, data, n_data, w_max, err);
  R->r = s == PF_OK ? malloc(sizeof(double) * R->fp.n_rows) : NULL;
  if (s == PF_OK && R->r == NULL) s = pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
  /* Coarse samples only in a fit of one stage: in every stage of a staged
   * three-term fit they made 041s01 worse (docs/fitting.md). */
  if (s == PF_OK && first && final) s = setup_coarse(R, p, data, n_data, w_max, err);
  if (s == PF_OK) mark_fresh(R, is_new, first);
  R->final = final;
  int n_starts = 0;
  if (s == PF_OK) s = global_stage(R, st, &n_starts, err);
  double y[PF_FIT_MAX_FREE], f = INFINITY;
  if (s == PF_OK) polish_best(R, st, n_starts, y, &f, res);
  if (s == PF_OK && R->nomem) s = pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
  if (s == PF_OK) {
    start_stats(res, st, n_starts, R->fp.n_rows);
    if (f < 1e29) f = ssr_at(y, R); /* the problem's state is the best point */
    if (!(f < 1e29) || fp_write_params(&R->fp, &res->fitted) != PF_OK) {
      res->status = PF_FIT_FAILED;
      snprintf(res->message, sizeof res->message, "no feasible point was found");
    }
  }
  if (final && s == PF_OK && res->status != PF_FIT_FAILED) {
    s = all_quality(res, data, n_data, opt->dense_factor < PF_FIT_DENSE_MIN ? PF_FIT_DENSE_MIN : opt->dense_factor);
    if (s == PF_OK) s = uncertainty(res, &R->fp, data, n_data, f);
    if (s == PF_OK && opt->profile_u_c) profile_linear(R, res, y, f);
    if (s == PF_OK && R->nomem) s = PF_ERR_NOMEM;
    if (s == PF_ERR_NOMEM) {
      pf_error_set(err, s, NULL, 0, "out of memory");
    } else if (s != PF_OK) {
      res->status = PF_FIT_FAILED;
      snprintf(res->message, sizeof res->message, "the fitted parameters cannot be evaluated");
      s = PF_OK;
    }
  }
  *ssr = res->status == PF_FIT_FAILED ? INFINITY : f;
  *evals += R->fp.evals + R->coarse.evals;
  fp_free(&R->fp);
  fp_free(&R->coarse);
  free(R->cbuf);
  free(R->r);
  free(R);
  free(st);
  return s;
}

/* The parameters of stage k: every site keeps its first k terms. The
 * values of terms, sites and P_s come from prev (the last stage's fit)
 * where prev has them. is_new[t] marks the terms (indices of full) that
 * the stage adds. Returns the largest term count of a site. */
static int stage_params(const struct pf_params *full, const struct pf_params *prev, int k,
                        struct pf_params *out, unsigned *is_new) {
  *out = *full;
  out->n_terms = 0;
  int per_site[PF_MAX_SITES] = {0}, most = 0;
  for (int t = 0; t < full->n_terms; t++) {
    int s = full->term[t].site;
    per_site[s]++;
    most = per_site[s] > most ? per_site[s] : most;
    is_new[t] = per_site[s] == k;
    if (per_site[s] > k) continue;
    out->term[out->n_terms] = full->term[t];
    if (prev != NULL && per_site[s] < k)
      for (int u = 0; u < prev->n_terms; u++)
        if (strcmp(prev->term[u].name, full->term[t].name) == 0)
          memcpy(out->term[out->n_terms].p, prev->term[u].p, sizeof prev->term[u].p);
    out->n_terms++;
  }
  if (prev != NULL) {
    out->sol = prev->sol;
    for (int s = 0; s < full->n_sites; s++) out->site[s] = prev->site[s];
  }
  return most;
}

/* A later stage that does not cut the last stage's sum of squares by
 * STALL_GAIN has stalled: the new term found no basin of its own (on the
 * bundled 041s01 ABP beat and the 041s01 record, stage 2 cut it by 79-90%
 * in the runs that went on to fit at 0.04-0.07 mmHg, by 0-17% in those
 * that ended at 0.2-0.31 mmHg). It is run again, up to STAGE_RETRIES
 * times, with another seed, and the best run is kept. */
#define STALL_GAIN 0.5
#define STAGE_RETRIES 2
static enum pf_status run_stage_retrying(const struct pf_params *p, const unsigned *is_new,
                                         int k, int final, const struct pf_fit_data *data,
                                         int n_data, const struct pf_fit_options *opt,
                                         struct pf_fit_result *res, long *evals, double *f_prev,
                                         struct pf_error *err) {
  double f = INFINITY;
  enum pf_status s = run_stage(p, is_new, k == 1, final, data, n_data, opt, res, evals, &f, err);
  struct pf_fit_result *alt = NULL;
  for (int a = 1; a <= STAGE_RETRIES && s == PF_OK && k > 1 && f >= (1.0 - STALL_GAIN) * *f_prev;
       a++) {
    if (alt == NULL && (alt = pf_fit_result_alloc()) == NULL)
      return pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
    struct pf_fit_options o = *opt;
    o.seed = opt->seed + 7919UL * (unsigned long)a;
    double fa = INFINITY;
    s = run_stage(p, is_new, 0, final, data, n_data, &o, alt, evals, &fa, err);
    if (s == PF_OK && fa < f) {
      f = fa;
      *res = *alt;
    }
  }
  pf_fit_result_free(alt);
  *f_prev = f;
  return s;
}

/* One seeded fit (pf_fit_run without tries). */
static enum pf_status fit_once(const struct pf_params *start, const struct pf_fit_data *data,
                               int n_data, const struct pf_fit_options *opt,
                               struct pf_fit_result *res, struct pf_error *err) {
  double t0 = now_s();
  memset(res, 0, sizeof *res);
  res->fitted = *start;
  if (!pf_optim_known(opt->algorithm))
    return pf_error_set(err, PF_ERR_INVALID, NULL, 0, "unknown algorithm '%s' (known: %s)",
                        opt->algorithm, pf_optim_list());
  if (unfittable(start, data, n_data, res->message, sizeof res->message)) {
    res->status = PF_FIT_FAILED;
    res->time_s = now_s() - t0;
    return PF_OK;
  }
  /* Term by term: a site's terms are added one stage at a time, each stage
   * starting from the last one's fit and randomising only the new term. */
  unsigned is_new[PF_MAX_TERMS] = {0};
  struct pf_params *sub = malloc(sizeof *sub), *prev = malloc(sizeof *prev);
  struct pf_fit_result *tmp = pf_fit_result_alloc();
  long evals = 0;
  enum pf_status s = sub && prev && tmp ? PF_OK : PF_ERR_NOMEM;
  int stages = s == PF_OK ? stage_params(start, NULL, 1, sub, is_new) : 0;
  if (!opt->staged) stages = 1;
  double f_prev = INFINITY;
  for (int k = 1; k <= stages && s == PF_OK; k++) {
    int final = k == stages;
    if (final && !opt->staged) {
      *sub = *start;
      for (int t = 0; t < start->n_terms; t++) is_new[t] = 1;
    } else {
      stage_params(start, k > 1 ? prev : NULL, k, sub, is_new);
    }
    struct pf_fit_result *r = final ? res : tmp;
    s = run_stage_retrying(sub, is_new, k, final, data, n_data, opt, r, &evals, &f_prev, err);
    if (s == PF_OK && !final && tmp->status == PF_FIT_FAILED) {
      *res = *tmp;
      break;
    }
    if (s == PF_OK && !final) *prev = tmp->fitted;
  }
  if (s == PF_ERR_NOMEM && !(sub && prev && tmp)) pf_error_set(err, s, NULL, 0, "out of memory");
  free(sub);
  free(prev);
  pf_fit_result_free(tmp);
  res->evaluations = evals;
  res->time_s = now_s() - t0;
  return s;
}

/* Sum of squares of a result over all sites (infinite when failed). */
static double result_ssr(const struct pf_fit_result *r) {
  if (r->status == PF_FIT_FAILED) return INFINITY;
  double ss = 0;
  for (int d = 0; d < r->n_sites; d++)
    ss += r->site[d].rmse_mmhg * r->site[d].rmse_mmhg * (double)r->site[d].n;
  return ss;
}

enum pf_status pf_fit_run(const struct pf_params *start, const struct pf_fit_data *data,
                          int n_data, const struct pf_fit_options *opt,
                          struct pf_fit_result *res, struct pf_error *err) {
  int tries = opt->tries > 1 ? (opt->tries < PF_FIT_MAX_TRIES ? opt->tries : PF_FIT_MAX_TRIES) : 1;
  enum pf_status s = fit_once(start, data, n_data, opt, res, err);
  double try_rmse[PF_FIT_MAX_TRIES], best = result_ssr(res), rows = 0;
  for (int d = 0; d < n_data; d++) rows += data[d].beat ? (double)data[d].beat->n : 0;
  try_rmse[0] = isfinite(best) ? sqrt(best / fmax(rows, 1)) : NAN;
  if (s != PF_OK || tries == 1 || res->status == PF_FIT_FAILED) {
    res->tries = 1;
    res->try_rmse_mmhg[0] = try_rmse[0];
    return s;
  }
  /* The best of several seeded fits (seed, seed + 1, ...): the multi-start
   * search is chaotic enough that another seed can land in a better basin. */
  struct pf_fit_result *tmp = pf_fit_result_alloc();
  if (tmp == NULL) return pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
  struct pf_fit_options o = *opt;
  long evals = res->evaluations;
  double time_s = res->time_s;
  for (int k = 1; k < tries && s == PF_OK; k++) {
    o.seed = opt->seed + (unsigned long)k;
    s = fit_once(start, data, n_data, &o, tmp, err);
    if (s != PF_OK) break;
    evals += tmp->evaluations;
    time_s += tmp->time_s;
    double f = result_ssr(tmp);
    try_rmse[k] = isfinite(f) ? sqrt(f / fmax(rows, 1)) : NAN;
    if (f < best) {
      best = f;
      *res = *tmp;
    }
  }
  pf_fit_result_free(tmp);
  res->evaluations = evals;
  res->time_s = time_s;
  res->tries = tries;
  memcpy(res->try_rmse_mmhg, try_rmse, sizeof(double) * (size_t)tries);
  return s;
}
