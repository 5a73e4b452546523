/* run.c: the objective of one fit run (run.h): the sum of squares and
 * the LM residuals at a unit point, on the full problem or on the coarse
 * one of the global stage, and a one-coordinate scan. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fit/fit_velocity.h"
#include "fit/run.h"

/* --maxeval is a cap on the search and the polish: once their
 * evaluations reach it, every further one is refused (an infeasible
 * point), the stage ends with what it has, and the fit is reported not
 * converged (issue 12: --maxeval 50 ran 2,363 evaluations). */
int pf_run_capped(struct run *R) {
  if (R->uncapped || R->fp.evals + R->coarse.evals < R->eval_cap) return 0;
  R->cap_hit = 1;
  return 1;
}

/* Sum of squares at y; infeasible points get a large finite value. */
double pf_run_ssr(const double *y, void *user) {
  struct run *R = user;
  struct fit_problem *fp = R->use_coarse ? &R->coarse : &R->fp;
  if (pf_run_capped(R) || pf_fp_residuals(fp, y, R->r) != PF_OK) return 1e30;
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
enum pf_status pf_run_setup_coarse(struct run *R, const struct pf_params *p,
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
  enum pf_status st = pf_fp_init(&R->coarse, p, cd, n_data, w_max, err);
  if (st == PF_OK)
    pf_fv_set_noise(&R->coarse, pf_fv_sigma_p_mmhg(R->opt), R->opt->velocity_noise_m_s);
  R->have_coarse = st == PF_OK;
  if (st == PF_OK && R->coarse.n_rows < (size_t)R->coarse.n_coord + 1) {
    /* Too few samples left for the LM runs on them: all samples it is. */
    pf_fp_free(&R->coarse);
    R->have_coarse = 0;
  }
  return st;
}

int pf_run_lm_residuals(const double *v, double *r, void *user) {
  struct run *R = user;
  double y[PF_FIT_MAX_FREE];
  for (int i = 0; i < R->fp.n_coord; i++) y[i] = V2Y(v[i]);
  if (pf_run_capped(R)) return -1;
  return pf_fp_residuals(R->use_coarse ? &R->coarse : &R->fp, y, r) == PF_OK ? 0 : -1;
}

int pf_run_lm_jacobian(const double *v, double *J, void *user) {
  struct run *R = user;
  struct fit_problem *fp = R->use_coarse ? &R->coarse : &R->fp;
  double y[PF_FIT_MAX_FREE];
  int n = fp->n_coord;
  for (int i = 0; i < n; i++) y[i] = V2Y(v[i]);
  if (pf_run_capped(R) || pf_fp_jacobian(fp, y, J) != PF_OK) return -1;
  /* A coordinate pushed past its bound is clamped there: its column is 0
   * (as the finite differences in v found it). */
  for (int i = 0; i < n; i++)
    if (v[i] < 0.0 || v[i] > 1.0)
      for (size_t j = 0; j < fp->n_rows; j++) J[j * (size_t)n + (size_t)i] = 0.0;
  return 0;
}

/* Tries coordinate i of y at each unit value u[0..n-1], the rest held,
 * and keeps the best (y[i] stays when none beats f, the sum of squares at
 * y). Returns the sum of squares at the new y. */
double pf_run_scan_coord(struct run *R, double *y, int i, const double *u, size_t n,
                         double f) {
  double best = y[i];
  for (size_t k = 0; k < n; k++) {
    y[i] = u[k];
    double g = pf_run_ssr(y, R);
    if (g < f) {
      f = g;
      best = y[i];
    }
  }
  y[i] = best;
  return f;
}
