/* search.c: the global stage of a fit and its stages (run.h). Seeded
 * random start points in the unit box of fit_problem.c's coordinates,
 * screened by their sum of squares, local NLopt runs from the best; a
 * fit of several terms per site is run term by term (stages), each stage
 * starting from the last one's fit. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fit/optim.h"
#include "fit/profile_global.h"
#include "fit/fit_velocity.h"
#include "fit/run.h"
#include "base/util.h"

/* A random start: log-uniform magnitudes for amplitudes, uniform else. */
static void random_start(struct fit_problem *fp, const int *fresh, struct pf_rng *s,
                         double *y) {
  pf_fp_start_unit(fp, y);
  for (int i = 0; i < fp->n_coord; i++) {
    const struct fp_coord *c = &fp->coord[i];
    if (!fresh[i]) continue;
    if (c->kind == FP_AMP) { /* peak flow: log-uniform in 0.03 .. 3 m/s */
      double mag = 3.0 * pow(10.0, -2.0 * pf_rng_uniform(s));
      double a = pf_rng_uniform(s) < 0.5 ? -mag : mag;
      y[i] = pf_fp_to_unit(fp, i, fmin(fmax(a, c->lo), c->hi));
    } else {
      y[i] = pf_rng_uniform(s);
    }
  }
}

static int cmp_start(const void *a, const void *b) {
  double fa = ((const struct start *)a)->f, fb = ((const struct start *)b)->f;
  return (fa > fb) - (fa < fb);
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
  double f = pf_run_ssr(y, R), u[2 * N_SCREEN_PEAKS];
  for (int i = 0; i < R->fp.n_coord && !R->first; i++) {
    const struct fp_coord *c = &R->fp.coord[i];
    if (!R->fresh[i] || c->kind != FP_AMP) continue;
    for (size_t k = 0; k < 2 * N_SCREEN_PEAKS; k++) {
      double a = (k % 2 ? -1.0 : 1.0) * SCREEN_PEAKS_M_S[k / 2];
      u[k] = pf_fp_to_unit(&R->fp, i, fmin(fmax(a, c->lo), c->hi));
    }
    f = pf_run_scan_coord(R, y, i, u, 2 * N_SCREEN_PEAKS, f);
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
static void screen(struct run *R, struct start *st, int n_starts, struct pf_rng *rng) {
  pf_fp_start_unit(&R->fp, st[0].y);
  int m = n_starts - 1, n = R->fp.n_coord;
  if (m <= 0) return;
  int total = m * (R->first ? SCREEN_PER_START : SCREEN_PER_LATER);
  struct start *pool = malloc(sizeof *pool * (size_t)total);
  if (pool == NULL) { /* the fit ends PF_ERR_NOMEM (no silent fallback) */
    R->nomem = 1;
    return;
  }
  for (int i = 0; i < total; i++) {
    random_start(&R->fp, R->fresh, rng, pool[i].y);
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
  for (int s = 0; s < n; s++) st[s].f = pf_run_ssr(st[s].y, R);
  R->budget -= n;
}

/* The starts of a recombination (pf_run_recombine): the problem's start
 * (the best run's optimum) and, for each donor and each pair of terms t of
 * the problem and u of the donor at the same site, that start with term t's
 * coordinates replaced by term u's (mapped through physical units: the
 * donor's box was set at its own P_ref and u_c). Returns the count. */
static int donor_starts(struct run *R, struct start *st, int max) {
  struct fit_problem *fb = calloc(1, sizeof *fb);
  int n = R->fp.n_coord, m = 1;
  pf_fp_start_unit(&R->fp, st[0].y);
  if (fb == NULL) {
    R->nomem = 1;
    return m;
  }
  for (int d = 0; d < R->n_donors && m < max; d++) {
    struct pf_error e = {0};
    if (pf_fp_init(fb, R->donor[d], R->data, R->n_data, R->w_max, &e) != PF_OK) {
      pf_fp_free(fb);
      memset(fb, 0, sizeof *fb);
      continue;
    }
    double yb[PF_FIT_MAX_FREE];
    pf_fp_start_unit(fb, yb);
    for (int t = 0; t < R->fp.n_terms && fb->n_coord == n; t++)
      for (int u = 0; u < fb->n_terms && m < max; u++) {
        if (R->fp.term[t].data != fb->term[u].data) continue;
        int ok = 1, j = 0;
        memcpy(st[m].y, st[0].y, sizeof(double) * (size_t)n);
        for (int i = 0; i < n && ok; i++) {
          if (R->fp.coord[i].term != t) continue;
          while (j < n && fb->coord[j].term != u) j++;
          ok = j < n && fb->coord[j].kind == R->fp.coord[i].kind;
          if (ok) st[m].y[i] = fmin(fmax(pf_fp_to_unit(&R->fp, i, pf_fp_from_unit(fb, j, yb[j])), 0), 1);
          j++;
        }
        if (ok) m++;
      }
    pf_fp_free(fb);
    memset(fb, 0, sizeof *fb);
  }
  free(fb);
  return m;
}

/* Global stage: n starts, each a local NLopt run (or one global run); the
 * screening and the NLopt runs on the coarse problem (pf_run_setup_coarse). */
static enum pf_status global_stage(struct run *R, struct start *st, int *n_out,
                                   struct pf_error *err) {
  const struct pf_fit_options *o = R->opt;
  int n = R->fp.n_coord, n_starts = o->n_starts > 0 ? o->n_starts : R->first ? 8 + 8 * R->n_new_terms : 4 + 4 * R->n_new_terms;
  if (n_starts > MAX_STARTS) n_starts = MAX_STARTS;
  int local = o->local_maxeval > 0 ? o->local_maxeval : 25 * (n + 1);
  int global = pf_optim_is_global(o->algorithm);
  if (global) n_starts = 1;
  struct pf_rng rng;
  pf_rng_seed(&rng, o->seed, PF_RNG_STREAM_FIT);
  R->use_coarse = R->have_coarse;
  if (R->n_donors > 0 && !global) { /* the most promising recombinations first */
    n_starts = donor_starts(R, st, MAX_STARTS - 1);
    for (int k = 0; k < n_starts; k++) st[k].f = pf_run_ssr(st[k].y, R);
    R->budget -= n_starts;
    qsort(st, (size_t)n_starts, sizeof *st, cmp_start);
  } else {
    screen(R, st, n_starts, &rng);
  }
  if (R->nomem) return pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
  for (int s = 0; s < n_starts; s++) {
    enum pf_status ost = PF_OK;
    struct pf_optim_result res = {0};
    int budget = global ? (int)fmin(R->budget, 400.0 * (n + 1)) : local;
    if (n == 0) {
      st[s].f = pf_run_ssr(st[s].y, R);
      snprintf(st[s].result, sizeof st[s].result, "linear only");
    } else if ((ost = pf_optim_minimize(o->algorithm, n, st[s].y, pf_run_ssr, R, budget, o->ftol_rel,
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

/* Term hops (basin hopping, one term at a time): from the best point y
 * (sum of squares *f), each term in turn is drawn afresh HOPS_PER_TERM
 * times with the rest held (each draw the best of HOP_DRAWS screened
 * points, with the peak-flow scan of a later stage: screen_point) and
 * polished by a short LM run on all samples; a hop that lowers the sum of
 * squares by HOP_GAIN moves y. A pass over the terms is repeated while it
 * moved y, at most HOP_PASSES times. Returns the number of moves.
 * Measured (docs/fitting.md, "Term hops"): the misses of the staged and
 * the all-at-once search are mostly one term in a wrong basin (a spike at
 * the t_b floor with an amplitude of 1e22, the others right), which no
 * new start of the whole fit reliably finds and a redraw of that term
 * does. */
#define HOP_DRAWS 32
#define HOPS_PER_TERM 3
#define HOP_PASSES 2
#define HOP_GAIN 1e-3
static int hop_terms(struct run *R, double *y, double *f, struct pf_rng *rng) {
  int n = R->fp.n_coord, moves = 0, fresh[PF_FIT_MAX_FREE], first = R->first;
  int hops = HOPS_PER_TERM, passes = HOP_PASSES;
  int iters = R->opt->polish_maxiter / 4 > 5 ? R->opt->polish_maxiter / 4 : 5;
  memcpy(fresh, R->fresh, sizeof fresh);
  R->use_coarse = 0;
  R->first = 0; /* the peak-flow scan of screen_point */
  for (int pass = 0; pass < passes; pass++) {
    int moved = 0;
    for (int t = 0; t < R->fp.n_terms; t++) {
      for (int i = 0; i < n; i++) R->fresh[i] = R->fp.coord[i].term == t;
      for (int h = 0; h < hops; h++) {
        double yb[PF_FIT_MAX_FREE], yt[PF_FIT_MAX_FREE], fb = INFINITY;
        for (int k = 0; k < HOP_DRAWS; k++) {
          random_start(&R->fp, R->fresh, rng, yt);
          for (int i = 0; i < n; i++)
            if (!R->fresh[i]) yt[i] = y[i];
          double ft = screen_point(R, yt);
          if (ft < fb) {
            fb = ft;
            memcpy(yb, yt, sizeof(double) * (size_t)n);
          }
        }
        if (!(fb < 1e29)) continue;
        fb = pf_run_polish_point(R, yb, iters);
        if (fb < (1 - HOP_GAIN) * *f) {
          memcpy(y, yb, sizeof(double) * (size_t)n);
          *f = fb;
          moved = 1;
          moves++;
        }
      }
    }
    if (!moved) break;
  }
  memcpy(R->fresh, fresh, sizeof fresh);
  R->first = first;
  return moves;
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
  res->start_rmse_median = pf_median_sorted(rm, (size_t)k); /* util.h: mean of the middle two for even k */
  res->start_rmse_max = rm[k - 1];
  for (int s = 0; s < k; s++) res->starts_at_best += rm[s] <= 1.01 * rm[0];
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

/* The global profile of u_c met a point that fits better than the search's
 * optimum y (sum of squares *f): polish it with u_c free, and if it is
 * still better, move the fit there (parameters, quality, uncertainty; the
 * profile and its set stay, their threshold already rests on the lower
 * sum of squares) and say so in the message. */
static enum pf_status adopt_better(struct run *R, struct pf_fit_result *res,
                                   const struct pf_fit_data *data, int n_data, double *y,
                                   double *f, const struct pg_outcome *b) {
  int n = R->fp.n_coord;
  double yb[PF_FIT_MAX_FREE];
  memcpy(yb, b->y_low, sizeof(double) * (size_t)n);
  double fb = pf_run_polish_point(R, yb, R->opt->polish_maxiter);
  if (!(fb < *f)) {
    pf_run_ssr(y, R);
    return PF_OK;
  }
  struct pf_fit_site *keep = malloc(sizeof(struct pf_fit_site) * PF_FIT_MAX_DATA);
  struct pf_fit_result *old = malloc(sizeof *old); /* not pf_fit_result_alloc: fit.c is above */
  if (keep == NULL || old == NULL) {
    free(keep);
    free(old);
    return PF_ERR_NOMEM;
  }
  memcpy(keep, res->site, sizeof(struct pf_fit_site) * PF_FIT_MAX_DATA);
  *old = *res;
  pf_run_ssr(yb, R);
  double rmse_old = sqrt(*f / (double)R->fp.n_rows), rmse_new = sqrt(fb / (double)R->fp.n_rows);
  int dense = R->opt->dense_factor < PF_FIT_DENSE_MIN ? PF_FIT_DENSE_MIN : R->opt->dense_factor;
  enum pf_status s = pf_fp_write_params(&R->fp, &res->fitted) == PF_OK ? PF_OK : PF_ERR_DOMAIN;
  if (s == PF_OK) s = pf_run_all_quality(res, data, n_data, dense);
  /* The forward model must agree with the problem's sum of squares there
   * (the reported fit is the forward model's): otherwise stay. */
  /* (velocity rows weighted as in the problem: fit_velocity.h) */
  double fwd = 0, vw = R->fp.vel ? pf_fv_weight(&R->fp) : 0;
  for (int d = 0; d < res->n_sites && s == PF_OK; d++) {
    fwd += res->site[d].rmse_mmhg * res->site[d].rmse_mmhg * (double)res->site[d].n;
    if (vw > 0 && res->site[d].velocity_n > 0)
      fwd += vw * vw * res->site[d].velocity_rmse_m_s * res->site[d].velocity_rmse_m_s *
             (double)res->site[d].velocity_n;
  }
  if (s != PF_OK || !(fwd <= 1.01 * fb) || !(fwd < *f)) {
    if (s == PF_ERR_NOMEM) {
      free(keep);
      free(old);
      return s;
    }
    *res = *old;
    pf_run_ssr(y, R);
    free(keep);
    free(old);
    return PF_OK;
  }
  if (s == PF_OK) s = pf_run_uncertainty(res, &R->fp, data, n_data, fb);
  /* Nor may it map more parameters past their bounds than the search's
   * optimum (none should: the objective keeps them inside, and pf_fit_run
   * fails a fit that left one). */
  int out_new = 0, out_old = 0;
  for (int k = 0; k < res->n_free; k++) out_new += res->param[k].outside_bounds;
  for (int k = 0; k < old->n_free; k++) out_old += old->param[k].outside_bounds;
  if (s == PF_OK && out_new > out_old) {
    *res = *old;
    pf_run_ssr(y, R);
    free(keep);
    free(old);
    return PF_OK;
  }
  free(old);
  for (int d = 0; d < res->n_sites && s == PF_OK; d++) { /* the new quality, the profile kept */
    struct pf_fit_site q = res->site[d];
    res->site[d] = keep[d];
    res->site[d].site = q.site;
    res->site[d].n = q.n;
    res->site[d].rmse_mmhg = q.rmse_mmhg;
    res->site[d].max_abs_residual_mmhg = q.max_abs_residual_mmhg;
    res->site[d].dense_max_dev_mmhg = q.dense_max_dev_mmhg;
    res->site[d].r2 = q.r2;
    res->site[d].sbp_err_mmhg = q.sbp_err_mmhg;
    res->site[d].dbp_err_mmhg = q.dbp_err_mmhg;
    res->site[d].pp_err_mmhg = q.pp_err_mmhg;
  }
  for (int k = 0; k < R->fp.n_lin && s == PF_OK; k++) {
    const struct fp_linear *l = &R->fp.lin[k];
    if (l->kind != FL_UC || !l->free) continue;
    struct pf_fit_site *site = &res->site[l->data];
    char q[PF_NAME_MAX + 16];
    snprintf(q, sizeof q, "%s.u_c", R->fp.p.site[R->fp.data[l->data].site].name);
    for (int i = 0; i < res->n_free; i++)
      if (strcmp(res->param[i].qname, q) == 0) {
        res->param[i].profile_lo = site->u_c_profile_lo;
        res->param[i].profile_hi = site->u_c_profile_hi;
      }
    site->u_c_ident = pf_pg_verdict((const double(*)[2])site->u_c_set, site->u_c_n_sets, l->value,
                                 site->u_c_set_touches_lo, site->u_c_set_touches_hi);
  }
  free(keep);
  if (s != PF_OK) return s;
  memcpy(y, yb, sizeof(double) * (size_t)n);
  *f = fb;
  size_t len = strlen(res->message);
  snprintf(res->message + len, sizeof res->message - len,
           "%sthe u_c profile found a better optimum at u_c = %.4g m/s; the fit was moved there "
           "(RMSE %.4g -> %.4g mmHg)", len ? "; " : "", b->u_low, rmse_old, rmse_new);
  return PF_OK;
}

/* Holds the fit inside the bounds (issue 12: a value outside its bounds
 * is never reported). The search runs free: c, gamma and kappa come from
 * the shape coordinates and P_ref and u_c, and may map past their bounds.
 * When the optimum y does, the problem is switched to bounded (the linear
 * solve keeps gamma and kappa inside, a term's amplitude is held where c
 * reaches its bounds; fit_problem.c) and the stage is polished again from every start
 * and from y, re-scored there, and from the starts of a global stage run
 * again bounded. Searching bounded from the start was measured
 * to find worse optima where no bound binds (the random starts and the
 * local runs meet walls), so the free search stays and a fit whose optimum
 * lies inside its bounds is unchanged. *f_free gets the free optimum's sum
 * of squares (what the bounds cost), NaN when it was inside. */
static enum pf_status keep_inside(struct run *R, struct start *st, int *n_starts, double *y,
                                  double *f, double *f_free, struct pf_fit_result *res,
                                  struct pf_error *err) {
  *f_free = NAN;
  if (!(*f < 1e29) || R->fp.n_coord == 0) return PF_OK;
  R->use_coarse = 0;
  if (pf_run_ssr(y, R) < 1e29 && pf_fp_mapped_inside(&R->fp)) return PF_OK;
  *f_free = *f;
  R->fp.bounded = R->coarse.bounded = 1;
  R->fp.last_ok = R->coarse.last_ok = 0; /* the Jacobian's cached residuals were free ones */
  int n = R->fp.n_coord, m = *n_starts < MAX_STARTS ? *n_starts : MAX_STARTS - 1;
  memcpy(st[m].y, y, sizeof(double) * (size_t)n);
  snprintf(st[m].result, sizeof st[m].result, "free optimum");
  for (int k = 0; k <= m; k++) st[k].f = pf_run_ssr(st[k].y, R);
  R->budget -= m + 1;
  m++;
  /* and a global stage held inside, from fresh screened starts: the free
   * starts polished inside missed the bounded optimum of a truth-started
   * fit (recover --random 10 --terms 2, case 0: 32.9 against 30.9) */
  struct start *st2 = calloc(MAX_STARTS, sizeof *st2);
  if (st2 == NULL) return pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
  int m2 = 0;
  enum pf_status s = global_stage(R, st2, &m2, err);
  if (s != PF_OK) {
    free(st2);
    return s;
  }
  for (int k = 0; k < m && m2 < MAX_STARTS; k++) st2[m2++] = st[k];
  qsort(st2, (size_t)m2, sizeof *st2, cmp_start);
  memcpy(st, st2, sizeof *st * (size_t)m2);
  free(st2);
  m = m2;
  *n_starts = m;
  *f = INFINITY;
  res->message[0] = '\0'; /* the free polish's outcome is replaced */
  pf_run_polish_best(R, st, m, y, f, res);
  return PF_OK;
}

/* One fit of params p (a stage, or the whole fit when final): global
 * stage, polish, and for the final stage the whole report. */
static enum pf_status run_stage(const struct pf_params *p, const unsigned *is_new, int first,
                                int final, const struct pf_fit_data *data, int n_data,
                                const struct pf_fit_options *opt, struct pf_fit_result *res,
                                long *evals, double *ssr, const struct pf_params *const *donor,
                                int n_donors, struct pf_error *err) {
  struct run *R = calloc(1, sizeof *R);
  struct start *st = R ? calloc(MAX_STARTS, sizeof *st) : NULL;
  if (st == NULL) {
    free(R);
    return pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
  }
  R->opt = opt;
  R->donor = donor;
  R->n_donors = n_donors;
  R->data = data;
  R->n_data = n_data;
  R->budget = opt->maxeval - *evals;
  R->eval_cap = R->budget;
  double rate = data[0].beat->rate_hz;
  double w_max = opt->max_omega_rad_s > 0 ? opt->max_omega_rad_s : 3.14159265358979 * rate / 8;
  R->w_max = w_max;
  enum pf_status s = pf_fp_init(&R->fp, p, data, n_data, w_max, err);
  if (s == PF_OK) pf_fv_set_noise(&R->fp, pf_fv_sigma_p_mmhg(opt), opt->velocity_noise_m_s);
  R->r = s == PF_OK ? malloc(sizeof(double) * R->fp.n_rows) : NULL;
  if (s == PF_OK && R->r == NULL) s = pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
  /* Coarse samples only in a fit of one stage: in every stage of a staged
   * three-term fit they made 041s01 worse (docs/fitting.md). */
  if (s == PF_OK && first && final) s = pf_run_setup_coarse(R, p, data, n_data, w_max, err);
  if (s == PF_OK) mark_fresh(R, is_new, first);
  R->final = final;
  int n_starts = 0;
  if (s == PF_OK) s = global_stage(R, st, &n_starts, err);
  double y[PF_FIT_MAX_FREE], f = INFINITY, f_free = NAN;
  if (s == PF_OK) pf_run_polish_best(R, st, n_starts, y, &f, res);
  if (s == PF_OK && !R->nomem) s = keep_inside(R, st, &n_starts, y, &f, &f_free, res, err);
  if (final) res->free_rmse_mmhg = sqrt(f_free / (double)R->fp.n_rows);
  /* Term hops in the reported stage of a fit with more terms than sites
   * (a one-term site's hop is a new start of the whole fit), after
   * keep_inside: they search in the same (held or free) problem. */
  if (s == PF_OK && !R->nomem && final && opt->hops && R->fp.n_terms > R->fp.n_data && f < 1e29 &&
      !R->cap_hit) {
    struct pf_rng hr;
    pf_rng_seed(&hr, opt->seed ^ 0x9E3779B97F4A7C15ULL, PF_RNG_STREAM_FIT);
    double yh[PF_FIT_MAX_FREE], fh = f;
    memcpy(yh, y, sizeof(double) * (size_t)R->fp.n_coord);
    if (hop_terms(R, yh, &fh, &hr) > 0) {
      /* the hopped optimum gets the whole polish (and its status) */
      struct start one;
      memcpy(one.y, yh, sizeof one.y);
      one.f = fh;
      snprintf(one.result, sizeof one.result, "term hop");
      int cand = R->cand_at_best;
      double y2[PF_FIT_MAX_FREE], f2 = INFINITY;
      struct pf_fit_result *keep = malloc(sizeof *keep);
      if (keep == NULL) R->nomem = 1;
      else {
        memcpy(keep, res, sizeof *keep);
        pf_run_polish_best(R, &one, 1, y2, &f2, res);
        /* a free hop must map inside the bounds too (keep_inside) */
        int inside = f2 < f && (R->fp.bounded || (R->use_coarse = 0, pf_run_ssr(y2, R) < 1e29 &&
                                                  pf_fp_mapped_inside(&R->fp)));
        if (inside) {
          memcpy(y, y2, sizeof y2);
          f = f2;
        } else {
          memcpy(res, keep, sizeof *keep);
          R->cand_at_best = cand;
        }
        free(keep);
      }
    }
  }
  if (s == PF_OK && R->nomem) s = pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
  if (s == PF_OK) {
    start_stats(res, st, n_starts, R->fp.n_rows);
    R->uncapped = 1; /* from here on the report, not the search */
    if (f < 1e29 || (R->cap_hit && n_starts > 0))
      f = pf_run_ssr(y, R); /* the problem's state is the best point */
    /* Confirmations of the optimum: starts whose local run ended within 2%
     * of its sum of squares, or polished candidates that reached it. */
    int close = 0;
    for (int k = 0; k < n_starts; k++) close += st[k].f <= 1.02 * f;
    res->optimum_confirmed_by = close > R->cand_at_best ? close : R->cand_at_best;
    /* A fit held inside its bounds is not confirmed by its own starts: they
     * were re-polished inside and meet at the same bound (the tutorial's
     * radial fit was "confirmed by 2" at 0.063 mmHg, where another run
     * finds 0.005); only runs that agree confirm it (fit.c). */
    if ((isfinite(f_free) || R->n_donors > 0) && res->optimum_confirmed_by > 1)
      res->optimum_confirmed_by = 1; /* (a recombination's starts come from the runs) */
    /* Nor is a later stage of a staged fit: its starts redraw only the new
     * terms and share the earlier stages' fit, so starts that meet there
     * are one arrival at the earlier terms' basin, not independent ones
     * (recover --random 10 --pair --seed 1, case 5: "confirmed by 3" at
     * 1.06x the truth-started fit's sum of squares, no other run made);
     * runs of their own (fit.c, all-at-once and staged) confirm it. */
    if (!R->first && res->optimum_confirmed_by > 1) res->optimum_confirmed_by = 1;
    if (!(f < 1e29) || pf_fp_write_params(&R->fp, &res->fitted) != PF_OK) {
      res->status = PF_FIT_FAILED;
      snprintf(res->message, sizeof res->message, "no feasible point was found");
    } else if (R->cap_hit) {
      res->status = PF_FIT_NOT_CONVERGED;
      snprintf(res->message, sizeof res->message,
               "the evaluation cap (--maxeval %ld) was reached before the search and polish "
               "ended", opt->maxeval);
    }
  }
  if (final && s == PF_OK && res->status != PF_FIT_FAILED) {
    s = pf_run_all_quality(res, data, n_data, opt->dense_factor < PF_FIT_DENSE_MIN ? PF_FIT_DENSE_MIN : opt->dense_factor);
    if (s == PF_OK) s = pf_run_uncertainty(res, &R->fp, data, n_data, f);
    if (s == PF_OK && opt->profile_u_c && !R->cap_hit) {
      struct pg_outcome better;
      s = pf_run_profile_u_c(R, res, y, f, st, n_starts, &better);
      /* A better point moves the fit; the profile is then run again from
       * there (its threshold and the estimate change), once. */
      for (int round = 0; round < 2 && s == PF_OK && better.found_lower; round++) {
        double f_was = f;
        s = adopt_better(R, res, data, n_data, y, &f, &better);
        if (s != PF_OK || !(f < f_was) || round == 1) break;
        s = pf_run_profile_u_c(R, res, y, f, st, n_starts, &better);
      }
    }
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
  pf_fp_free(&R->fp);
  pf_fp_free(&R->coarse);
  free(R->cbuf);
  free(R->r);
  free(R);
  free(st);
  return s;
}

enum pf_status pf_run_stage(const struct pf_params *p, const unsigned *is_new, int first,
                            int final, const struct pf_fit_data *data, int n_data,
                            const struct pf_fit_options *opt, struct pf_fit_result *res,
                            long *evals, double *ssr, struct pf_error *err) {
  return run_stage(p, is_new, first, final, data, n_data, opt, res, evals, ssr, NULL, 0, err);
}

enum pf_status pf_run_recombine(const struct pf_params *p, const struct pf_params *const *donor,
                                int n_donors, const struct pf_fit_data *data, int n_data,
                                const struct pf_fit_options *opt, struct pf_fit_result *res,
                                long *evals, double *ssr, struct pf_error *err) {
  unsigned is_new[PF_MAX_TERMS];
  for (int t = 0; t < PF_MAX_TERMS; t++) is_new[t] = 1;
  return run_stage(p, is_new, 1, 1, data, n_data, opt, res, evals, ssr, donor, n_donors, err);
}

/* The parameters of stage k: every site keeps its first k terms. The
 * values of terms, sites and P_s come from prev (the last stage's fit)
 * where prev has them. is_new[t] marks the terms (indices of full) that
 * the stage adds. Returns the largest term count of a site. */
int pf_run_stage_params(const struct pf_params *full, const struct pf_params *prev, int k,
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
