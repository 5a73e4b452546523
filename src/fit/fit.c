/* fit.c: pf_fit_run. Its options, results, the data checks, one seeded
 * fit (the stages of search.c, each with polish.c's Levenberg-Marquardt
 * polish, reported by uncertainty.c and profile.c) and the best of
 * several seeded fits (--tries). The run's private interface: run.h. */
#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>

#include "fit/optim.h"
#include "fit/fit_velocity.h"
#include "fit/profile_global.h"
#include "fit/profile_named.h"
#include "fit/run.h"
#include "base/util.h"
#include "pulsefit/fit.h"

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
  o->profile_u_c = PF_FIT_PROFILE_GLOBAL;
  o->staged = 1;
  o->tries = 1;
  o->confirm_runs = 3;
  o->profile_check = 1;
  o->hops = 1;
  o->velocity_noise_m_s = 0.03;
}

int pf_fit_algorithm_known(const char *name) { return pf_optim_known(name); }
const char *pf_fit_algorithm_list(void) { return pf_optim_list(); }

struct pf_fit_result *pf_fit_result_alloc(void) { return calloc(1, sizeof(struct pf_fit_result)); }
void pf_fit_result_free(struct pf_fit_result *r) { free(r); }

const char *pf_fit_flag_name(unsigned bit) {
  switch (bit) {
    case PF_FIT_FLAG_UNCONFIRMED: return "unconfirmed";
    case PF_FIT_FLAG_DEGENERATE: return "degenerate";
    case PF_FIT_FLAG_AT_BOUND: return "at_bound";
    case PF_FIT_FLAG_DENSE: return "dense_grid";
    case PF_FIT_FLAG_PERIODS: return "periods_differ";
    case PF_FIT_FLAG_PAST_BOUND: return "past_bound";
    default: return "";
  }
}

/* Adds flag bit with its detail (printf-style) to res. */
static void add_flag(struct pf_fit_result *res, unsigned bit, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
static void add_flag(struct pf_fit_result *res, unsigned bit, const char *fmt, ...) {
  res->flags |= bit;
  size_t len = strlen(res->flag_detail);
  if (len + 3 >= sizeof res->flag_detail) return;
  if (len) len += (size_t)snprintf(res->flag_detail + len, sizeof res->flag_detail - len, "; ");
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(res->flag_detail + len, sizeof res->flag_detail - len, fmt, ap);
  va_end(ap);
}

/* The pairs with |r| >= DEGEN_R, as the sets of parameters they connect
 * (a set of two reads "A and B move together (r = ...)", a larger one
 * names each member once with its number of pairs and their r): each
 * parameter is named once, so the detail is bounded by
 * PF_FIT_FLAG_DETAIL_MAX; every pair with its r is in the report's
 * statistics.high_correlations. A list of pairs ran past the detail's
 * 1024 characters on fits with many correlated pairs and dropped the flags
 * after it (the kappa cap's). */
#define DEGEN_R 0.99
static void degenerate_sets(struct pf_fit_result *res) {
  int p = res->n_free, set[PF_FIT_MAX_FREE];
  for (int i = 0; i < p; i++) set[i] = i;
  for (int i = 0; i < p; i++)
    for (int j = i + 1; j < p; j++)
      if (fabs(res->corr[i * p + j]) >= DEGEN_R && set[j] != set[i])
        for (int k = 0, from = set[j]; k < p; k++)
          if (set[k] == from) set[k] = set[i];
  for (int a = 0; a < p; a++) {
    int n = 0, pairs = 0, last = a;
    double rlo = INFINITY, rhi = -INFINITY;
    for (int i = 0; i < p; i++) {
      if (set[i] != a) continue;
      n++;
      last = i;
      for (int j = i + 1; j < p; j++) {
        double r = res->corr[i * p + j];
        if (set[j] != a || !(fabs(r) >= DEGEN_R)) continue;
        pairs++;
        rlo = fmin(rlo, r);
        rhi = fmax(rhi, r);
      }
    }
    if (n < 2) continue;
    if (n == 2) {
      add_flag(res, PF_FIT_FLAG_DEGENERATE, "%s and %s move together (r = %.3f)",
               res->param[a].qname, res->param[last].qname, rlo);
      continue;
    }
    char names[PF_FIT_MAX_FREE * (PF_NAME_MAX + 18) + 8];
    size_t len = 0;
    for (int i = 0, k = 0; i < p; i++)
      if (set[i] == a)
        len += (size_t)snprintf(names + len, sizeof names - len, "%s%s", k++ == 0 ? ""
                                : i == last ? " and " : ", ", res->param[i].qname);
    add_flag(res, PF_FIT_FLAG_DEGENERATE, "%s move together (%d pairs with |r| >= %.2f, r from "
             "%.3f to %.3f)", names, pairs, DEGEN_R, rlo, rhi);
  }
}

/* The beat lengths of a joint fit: beats of one heartbeat have about one
 * length. Longer / shorter > PERIOD_REFUSE is refused (PF_ERR_INVALID),
 * > PERIOD_WARN flagged (issue 12: a 0.39 s radial beat was fitted with a
 * 1.0 s aortic one and reported ok). *ratio gets longer / shorter. */
#define PERIOD_WARN 1.10
#define PERIOD_REFUSE 1.50
static enum pf_status check_periods(const struct pf_params *p, const struct pf_fit_data *data,
                                    int n_data, double *ratio, int *lo_d, int *hi_d,
                                    struct pf_error *err) {
  double lo = INFINITY, hi = 0;
  *ratio = 1;
  *lo_d = *hi_d = 0;
  for (int d = 0; d < n_data; d++) {
    if (data[d].beat == NULL || !(data[d].beat->period_s > 0)) continue;
    double T = data[d].beat->period_s;
    if (T < lo) { lo = T; *lo_d = d; }
    if (T > hi) { hi = T; *hi_d = d; }
  }
  if (!(lo < INFINITY) || n_data < 2) return PF_OK;
  *ratio = hi / lo;
  const char *a = data[*lo_d].site >= 0 && data[*lo_d].site < p->n_sites ? p->site[data[*lo_d].site].name : "?";
  const char *b = data[*hi_d].site >= 0 && data[*hi_d].site < p->n_sites ? p->site[data[*hi_d].site].name : "?";
  if (*ratio > PERIOD_REFUSE)
    return pf_error_set(err, PF_ERR_INVALID, NULL, 0,
                        "the beats of a joint fit must be of one heartbeat: site %s's is %.3g s, "
                        "site %s's %.3g s (%.0f%% longer; at most %.0f%% is fitted)",
                        a, lo, b, hi, 100 * (*ratio - 1), 100 * (PERIOD_REFUSE - 1));
  return PF_OK;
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

/* The free parameters of p that a fit of data estimates (the fitted sites,
 * P_ref once, the solitary pulse, the fitted sites' terms). */
static int count_free(const struct pf_params *p, const struct pf_fit_data *data, int n_data) {
  int n = 0, nk, fitted[PF_MAX_SITES] = {0};
  for (int d = 0; d < n_data; d++)
    if (data[d].site >= 0 && data[d].site < p->n_sites) fitted[data[d].site] = 1;
  pf_params_keys(PF_SEC_SITE, &nk);
  for (int s = 0, first = 1; s < p->n_sites; s++) {
    if (!fitted[s]) continue;
    for (int k = 0; k < nk; k++) n += p->site[s].p[k].is_free && (k != PF_SITE_P_REF || first);
    first = 0;
  }
  pf_params_keys(PF_SEC_SOLITARY, &nk);
  for (int k = 0; k < nk; k++) n += p->sol.p[k].is_free;
  pf_params_keys(PF_SEC_TERM, &nk);
  for (int t = 0; t < p->n_terms; t++)
    for (int k = 0; k < nk && fitted[p->term[t].site]; k++) n += p->term[t].p[k].is_free;
  return n;
}

/* Refuses a fit with at least as many free parameters as samples: the
 * least-squares problem is underdetermined and has no standard errors. */
static enum pf_status too_many_free(const struct pf_params *p, const struct pf_fit_data *data,
                                    int n_data, struct pf_error *err) {
  size_t rows = 0;
  for (int d = 0; d < n_data; d++) rows += data[d].beat ? data[d].beat->n : 0;
  int n_free = count_free(p, data, n_data);
  if ((size_t)n_free < rows) return PF_OK;
  return pf_error_set(err, PF_ERR_INVALID, p->file, 0,
                      "%d free parameters but only %zu samples to fit them to: mark fewer "
                      "parameters 'fit LO HI' (fewer terms), or fit a longer or faster-sampled "
                      "beat (--resample 0 keeps the recorded rate)", n_free, rows);
}

/* Keeping the best of several runs without copying a ~100 KB result: the
 * best stays where *best points, each new run goes into *spare, and a
 * better one is kept by swapping the two pointers (the caller copies the
 * best into its result once at the end if it is not there). */
static void keep_spare(struct pf_fit_result **best, struct pf_fit_result **spare) {
  struct pf_fit_result *t = *best;
  *best = *spare;
  *spare = t;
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
  enum pf_status s =
      pf_run_stage(p, is_new, k == 1, final, data, n_data, opt, res, evals, &f, err);
  /* The best run stays where it is (best), the next runs into spare; the
   * results are swapped by pointer, and copied once at the end if the
   * best is not in res (a pf_fit_result is ~100 KB). As in run_tries, the
   * u_c profile is the report of the kept attempt: the retries of a final
   * stage run without it, and their budget leaves out the first
   * attempt's profile evaluations; a retry that wins is run again with
   * the profile from the same budget (an attempt is deterministic).
   * Before, each retry profiled and the profiles' evaluations counted in
   * --maxeval: recover --random 18 --terms 2 --seed 1, case 17, ended
   * not converged at 85.2 where the same search without the profile
   * reached 39.2. */
  struct pf_fit_result *alt = NULL, *best = res, *spare = NULL;
  long hidden = 0, win_ev_at = 0;
  unsigned long win_seed = 0;
  int won = 0;
  for (int a = 1; a <= STAGE_RETRIES && s == PF_OK && k > 1 && f >= (1.0 - STALL_GAIN) * *f_prev;
       a++) {
    if (alt == NULL && (alt = spare = pf_fit_result_alloc()) == NULL)
      return pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
    if (a == 1)
      for (int d = 0; d < res->n_sites; d++) hidden += res->site[d].u_c_profile_evals;
    if (a == 1) *evals -= hidden;
    struct pf_fit_options o = *opt;
    o.seed = opt->seed + 7919UL * (unsigned long)a;
    o.profile_u_c = PF_FIT_PROFILE_OFF;
    double fa = INFINITY;
    long ev_at = *evals;
    s = pf_run_stage(p, is_new, 0, final, data, n_data, &o, spare, evals, &fa, err);
    if (s == PF_OK && fa < f) {
      f = fa;
      won = 1;
      win_seed = o.seed;
      win_ev_at = ev_at;
      keep_spare(&best, &spare);
    }
  }
  if (s == PF_OK && won && final && opt->profile_u_c != PF_FIT_PROFILE_OFF &&
      best->status != PF_FIT_FAILED) {
    struct pf_fit_options o = *opt;
    o.seed = win_seed;
    long ev = win_ev_at;
    double fr = INFINITY;
    s = pf_run_stage(p, is_new, 0, final, data, n_data, &o, spare, &ev, &fr, err);
    if (s == PF_OK) {
      *evals += ev - win_ev_at;
      f = fr;
      keep_spare(&best, &spare);
    }
  }
  *evals += hidden;
  if (best != res) memcpy(res, best, sizeof *res);
  pf_fit_result_free(alt);
  *f_prev = f;
  return s;
}

/* One seeded fit (pf_fit_run without tries). */
static enum pf_status fit_once(const struct pf_params *start, const struct pf_fit_data *data,
                               int n_data, const struct pf_fit_options *opt,
                               struct pf_fit_result *res, struct pf_error *err) {
  double t0 = pf_now_s();
  memset(res, 0, sizeof *res);
  res->fitted = *start;
  res->free_rmse_mmhg = NAN;
  if (!pf_optim_known(opt->algorithm))
    return pf_error_set(err, PF_ERR_INVALID, NULL, 0, "unknown algorithm '%s' (known: %s)",
                        opt->algorithm, pf_optim_list());
  if (unfittable(start, data, n_data, res->message, sizeof res->message)) {
    res->status = PF_FIT_FAILED;
    res->time_s = pf_now_s() - t0;
    return PF_OK;
  }
  enum pf_status s = too_many_free(start, data, n_data, err);
  if (s != PF_OK) return s;
  /* Term by term: a site's terms are added one stage at a time, each stage
   * starting from the last one's fit and randomising only the new term. */
  unsigned is_new[PF_MAX_TERMS] = {0};
  struct pf_params *sub = malloc(sizeof *sub), *prev = malloc(sizeof *prev);
  long evals = 0;
  s = sub && prev ? PF_OK : PF_ERR_NOMEM;
  int stages = s == PF_OK ? pf_run_stage_params(start, NULL, 1, sub, is_new) : 0;
  if (!opt->staged) stages = 1;
  double f_prev = INFINITY;
  for (int k = 1; k <= stages && s == PF_OK; k++) {
    int final = k == stages;
    if (final && !opt->staged) {
      *sub = *start;
      for (int t = 0; t < start->n_terms; t++) is_new[t] = 1;
    } else {
      pf_run_stage_params(start, k > 1 ? prev : NULL, k, sub, is_new);
    }
    /* Every stage runs in res; the final one from a clean result. */
    if (final && k > 1) {
      memset(res, 0, sizeof *res);
      res->fitted = *start;
      res->free_rmse_mmhg = NAN;
    }
    s = run_stage_retrying(sub, is_new, k, final, data, n_data, opt, res, &evals, &f_prev, err);
    if (s == PF_OK && !final && res->status == PF_FIT_FAILED) break;
    if (s == PF_OK && !final) *prev = res->fitted;
  }
  if (s == PF_ERR_NOMEM && !(sub && prev)) pf_error_set(err, s, NULL, 0, "out of memory");
  free(sub);
  free(prev);
  res->evaluations = evals;
  res->time_s = pf_now_s() - t0;
  return s;
}

/* Sum of squares of a result over all sites (infinite when failed). */
/* The objective of a result (with velocity rows weighted by w: the
 * comparison of tries uses the fit's whole objective). */
static double result_ssr(const struct pf_fit_result *r, double w) {
  return pf_fv_result_ssr(r, w);
}

/* 1 when try a (status sa, sum of squares fa) beats the best so far b: a
 * sum of squares lower by more than TRY_TIE wins; within TRY_TIE a
 * converged try beats one that did not converge (which beats a failed
 * one), then the lower sum of squares (issue 12: --tries kept a
 * not-converged try over converged ones at the same optimum). */
#define TRY_TIE 0.01
static int better_try(enum pf_fit_status sa, double fa, enum pf_fit_status sb, double fb) {
  if (sa == PF_FIT_FAILED || sb == PF_FIT_FAILED) return sa != sb ? sa < sb : fa < fb;
  if (fa < (1 - TRY_TIE) * fb) return 1;
  if (fb < (1 - TRY_TIE) * fa) return 0;
  if (sa != sb) return sa < sb; /* PF_FIT_OK < PF_FIT_NOT_CONVERGED */
  return fa < fb;
}

#define RECOMBINE_SHARE 8 /* --maxeval / this is kept for the recombination */

/* The tries of a fit (--tries): the best of them in res. */
static enum pf_status run_tries(const struct pf_params *start, const struct pf_fit_data *data,
                                int n_data, const struct pf_fit_options *opt,
                                struct pf_fit_result *res, struct pf_error *err) {
  int tries = opt->tries > 1 ? (opt->tries < PF_FIT_MAX_TRIES ? opt->tries : PF_FIT_MAX_TRIES) : 1;
  /* Without --tries, confirmation runs: while the optimum is unconfirmed,
   * up to confirm_runs more runs with seeds of their own, all-at-once and
   * staged alternately (they are trapped in different cases, issue 12),
   * until two runs agree. */
  int confirming = tries == 1 && opt->confirm_runs > 0;
  if (confirming) tries = 1 + (opt->confirm_runs < PF_FIT_MAX_TRIES - 1 ? opt->confirm_runs : PF_FIT_MAX_TRIES - 1);
  /* The u_c profile is the report of the kept run, not part of the
   * search: the first run computes it (it is usually the one kept), the
   * later runs do not, and their budget is the first run's search
   * evaluations only. A later run that wins is repeated with the profile
   * (a run is deterministic in its start and options). With the profile
   * in every run and its evaluations in the shared --maxeval, a
   * mis-staged first run's profile left the next run 20% of the budget,
   * and the fit ended at the cap at 18x the optimum's sum of squares
   * (recover --random --pair --seed 1, case 0). */
  enum pf_status s = fit_once(start, data, n_data, opt, res, err);
  double vw = pf_fv_opt_weight(opt);
  double try_rmse[PF_FIT_MAX_TRIES], best = result_ssr(res, vw), rows = (double)pf_fv_rows(data, n_data);
  for (int d = 0; d < n_data; d++) rows += data[d].beat ? (double)data[d].beat->n : 0;
  try_rmse[0] = isfinite(best) ? sqrt(best / fmax(rows, 1)) : NAN;
  if (s != PF_OK || tries == 1 || res->status == PF_FIT_FAILED ||
      (confirming && res->optimum_confirmed_by >= PF_FIT_CONFIRM)) {
    res->tries = 1;
    res->try_rmse_mmhg[0] = try_rmse[0];
    return s;
  }
  /* The best of several seeded fits (seed, seed + 1, ...): the multi-start
   * search is chaotic enough that another seed can land in a better basin.
   * The best stays where it is; results swap by pointer and are copied
   * once at the end if the best is not in res. */
  struct pf_fit_result *tmp = pf_fit_result_alloc(), *bestr = res, *spare = tmp;
  /* each finished run's optimum, for the recombination below */
  struct pf_params *opt_of = confirming ? malloc(sizeof *opt_of * (size_t)(tries + 1)) : NULL;
  int n_opt = 0;
  if (tmp == NULL || (confirming && opt_of == NULL)) {
    pf_fit_result_free(tmp);
    free(opt_of);
    return pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
  }
  if (opt_of != NULL && isfinite(best)) opt_of[n_opt++] = res->fitted;
  /* evaluations kept back from the confirmation runs for the recombination */
  long reserve = confirming && start->n_terms > n_data ? opt->maxeval / RECOMBINE_SHARE : 0;
  struct pf_fit_options o = *opt, o_best = *opt;
  o.profile_u_c = PF_FIT_PROFILE_OFF;
  long evals = res->evaluations, evals_report = 0, search_evals = res->evaluations;
  for (int d = 0; d < res->n_sites; d++) search_evals -= res->site[d].u_c_profile_evals;
  double time_s = res->time_s;
  int run = 1, best_run = 0;
  for (int k = 1; k < tries && s == PF_OK; k++, run++) {
    /* --tries: seed + k. Confirmation runs: a seed of their own,
     * seed ^ (k << 40), so that --seed s and s + 1 do not share runs
     * (with seed + k, seeds 1 and 3 both ran seeds 3 and 4, and the seed
     * table's rows agreed by construction). */
    o.seed = confirming ? opt->seed ^ ((unsigned long long)k << 40) : opt->seed + (unsigned long)k;
    if (confirming) { /* the runs share --maxeval */
      o.staged = k % 2 ? !opt->staged : opt->staged;
      o.maxeval = opt->maxeval - search_evals - reserve;
      if (o.maxeval <= 0) break;
    }
    s = fit_once(start, data, n_data, &o, spare, err);
    if (confirming && s != PF_OK && s != PF_ERR_NOMEM) { /* e.g. an all-at-once start that */
      s = PF_OK;                                         /* cannot be evaluated: skip it */
      if (err) memset(err, 0, sizeof *err);
      try_rmse[k] = NAN;
      continue;
    }
    if (s != PF_OK) break;
    evals += spare->evaluations;
    search_evals += spare->evaluations;
    time_s += spare->time_s;
    double f = result_ssr(spare, vw);
    try_rmse[k] = isfinite(f) ? sqrt(f / fmax(rows, 1)) : NAN;
    if (opt_of != NULL && isfinite(f)) opt_of[n_opt++] = spare->fitted;
    if (better_try(spare->status, f, bestr->status, best)) {
      best = f;
      best_run = k;
      o_best = o;
      keep_spare(&bestr, &spare);
    }
    if (confirming) { /* two runs at the best optimum: confirmed */
      int agree = 0;
      for (int j = 0; j <= k; j++)
        agree += isfinite(try_rmse[j]) && try_rmse[j] * try_rmse[j] * fmax(rows, 1) <= 1.005 * best;
      if (agree >= PF_FIT_CONFIRM) {
        run++;
        break;
      }
    }
  }
  tries = run;
  int agree = 0;
  for (int k = 0; k < tries; k++)
    agree += isfinite(try_rmse[k]) && try_rmse[k] * try_rmse[k] * fmax(rows, 1) <= 1.005 * best;
  /* Runs that disagree: recombine them. The best run's optimum is fitted
   * again with each of its terms replaced in turn by each term of the same
   * site of every other run's optimum (pf_run_recombine); the runs of a
   * multi-term fit often each hold some terms in their true basins and
   * others not. Not a run of its own: it confirms nothing, and its
   * optimum is kept only when it is lower. Without the profile, as the
   * confirmation runs; when it wins it is run again with it (below). */
  const struct pf_params *donor[PF_FIT_MAX_TRIES];
  int nd = 0, recombined = 0;
  struct pf_params *from = NULL;
  if (s == PF_OK && confirming && agree < PF_FIT_CONFIRM && n_opt >= 2 &&
      start->n_terms > n_data && opt->maxeval - search_evals > 0) {
    for (int k = 0; k < n_opt; k++)
      if (memcmp(&opt_of[k], &bestr->fitted, sizeof opt_of[k]) != 0) donor[nd++] = &opt_of[k];
    if (nd > 0 && (from = malloc(sizeof *from)) == NULL)
      s = pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
    if (nd > 0 && s == PF_OK) {
      *from = bestr->fitted;
      memset(spare, 0, sizeof *spare);
      spare->fitted = *from;
      spare->free_rmse_mmhg = NAN;
      o = *opt;
      o.profile_u_c = PF_FIT_PROFILE_OFF;
      o.maxeval = opt->maxeval - search_evals;
      long ev = 0;
      double fr = INFINITY, t0 = pf_now_s();
      enum pf_status s2 =
          pf_run_recombine(from, donor, nd, data, n_data, &o, spare, &ev, &fr, err);
      spare->evaluations = ev;
      spare->time_s = pf_now_s() - t0;
      evals += ev;
      search_evals += ev;
      time_s += spare->time_s;
      if (s2 == PF_ERR_NOMEM) s = s2;
      else if (s2 != PF_OK) {
        if (err) memset(err, 0, sizeof *err);
      } else if (spare->status != PF_FIT_FAILED) {
        double f = result_ssr(spare, vw);
        /* (a recombination that ran out of evaluations does not replace
         * a converged run) */
        if (f < (1 - 1e-3) * best && spare->status <= bestr->status &&
            better_try(spare->status, f, bestr->status, best)) {
          best = f;
          recombined = 1;
          o_best = o;
          keep_spare(&bestr, &spare);
        }
      }
    }
    agree = 0;
    for (int k = 0; k < tries; k++)
      agree += isfinite(try_rmse[k]) && try_rmse[k] * try_rmse[k] * fmax(rows, 1) <= 1.005 * best;
  }
  if (s == PF_OK && (best_run > 0 || recombined) && opt->profile_u_c != PF_FIT_PROFILE_OFF &&
      bestr->status != PF_FIT_FAILED) {
    /* the kept run again, with the profile (its search is the same) */
    o_best.profile_u_c = opt->profile_u_c;
    struct pf_fit_result *again = bestr == res ? tmp : res;
    if (recombined) {
      long ev = 0;
      double fr = INFINITY, t0 = pf_now_s();
      memset(again, 0, sizeof *again);
      again->fitted = *from;
      again->free_rmse_mmhg = NAN;
      s = pf_run_recombine(from, donor, nd, data, n_data, &o_best, again, &ev, &fr, err);
      again->evaluations = ev;
      again->time_s = pf_now_s() - t0;
    } else {
      s = fit_once(start, data, n_data, &o_best, again, err);
    }
    if (s == PF_OK) {
      evals_report = again->evaluations;
      time_s += again->time_s;
      bestr = again;
    }
  }
  if (s == PF_OK && recombined) {
    size_t len = strlen(bestr->message);
    snprintf(bestr->message + len, sizeof bestr->message - len,
             "%sthe optimum recombines the terms of %d runs", len ? "; " : "", nd + 1);
  }
  free(from);
  free(opt_of);
  if (bestr != res) memcpy(res, bestr, sizeof *res);
  pf_fit_result_free(tmp);
  /* Tries that reached the reported optimum (within 0.5%) confirm it too. */
  if (agree > res->optimum_confirmed_by) res->optimum_confirmed_by = agree;
  res->evaluations = evals + evals_report;
  res->time_s = time_s;
  res->tries = tries;
  memcpy(res->try_rmse_mmhg, try_rmse, sizeof(double) * (size_t)tries);
  return s;
}

const char *pf_fit_result_status(const struct pf_fit_result *r) {
  switch (r->status) {
    case PF_FIT_OK: return r->flags ? "flagged" : "ok";
    case PF_FIT_NOT_CONVERGED: return "not_converged";
    case PF_FIT_FAILED: return "failed";
  }
  return "failed";
}

/* A value outside its bounds is never reported (issue 12): the search
 * holds c, gamma and kappa inside theirs (search.c keep_inside;
 * fit_problem.c: the linear solve follows the bounds of gamma and kappa,
 * a term's amplitude is held where c reaches its own), so one here is a
 * defect; the fit fails and says which. */
static int refuse_outside(struct pf_fit_result *res) {
  for (int k = 0; k < res->n_free; k++) {
    const struct pf_fit_param *e = &res->param[k];
    if (!e->outside_bounds) continue;
    res->status = PF_FIT_FAILED;
    snprintf(res->message, sizeof res->message,
             "internal error: %s = %.6g left its bounds [%.6g, %.6g]; not reported", e->qname,
             e->value, e->lo, e->hi);
    return 1;
  }
  return 0;
}

/* The flags of a converged fit (docs/cli.md, "Fit status"): the optimum
 * confirmed by fewer than PF_FIT_CONFIRM starts or tries, degenerate
 * parameters (|r| >= 0.99 or a flat direction), parameters at a bound
 * (the kappa cap on u_c, and values the fit wanted past one), the dense
 * grid, and a joint fit's beat lengths. */
#define DENSE_EXCESS_MMHG 1.0
enum pf_status pf_run_set_flags(struct pf_fit_result *res, const struct pf_params *start,
                                const struct pf_fit_data *data, int n_data, int dense,
                                double ratio, int lo_d, int hi_d) {
  res->flags = 0;
  res->flag_detail[0] = '\0';
  if (res->status == PF_FIT_FAILED) return PF_OK;
  (void)n_data;
  (void)dense;
  if (refuse_outside(res)) return PF_OK;
  if (isfinite(res->free_rmse_mmhg)) { /* the search's optimum lay past a bound */
    double rows = 0, ss = result_ssr(res, 0); /* the pressure's RMSE */
    for (int d = 0; d < res->n_sites; d++) rows += (double)res->site[d].n;
    size_t len = strlen(res->message);
    snprintf(res->message + len, sizeof res->message - len,
             "%sthe search's optimum (RMSE %.4g mmHg) mapped a c, gamma or kappa past its bounds; "
             "the fit was held inside them (RMSE %.4g mmHg)", len ? "; " : "",
             res->free_rmse_mmhg, sqrt(ss / fmax(rows, 1)));
  }
  if (res->optimum_confirmed_by < PF_FIT_CONFIRM)
    add_flag(res, PF_FIT_FLAG_UNCONFIRMED, "the best optimum was reached by %d start%s (%d "
             "needed)", res->optimum_confirmed_by, res->optimum_confirmed_by == 1 ? "" : "s",
             PF_FIT_CONFIRM);
  int p = res->n_free;
  if (res->degeneracy[0]) add_flag(res, PF_FIT_FLAG_DEGENERATE, "%s", res->degeneracy);
  degenerate_sets(res);
  for (int k = 0; k < p; k++) {
    const struct pf_fit_param *e = &res->param[k];
    if (!e->at_bound) continue;
    if (e->at_cap)
      add_flag(res, PF_FIT_FLAG_AT_BOUND, "%s = %.4g at the kappa-reality cap (Eq. 24)",
               e->qname, e->value);
    else if (e->at_edge)
      add_flag(res, PF_FIT_FLAG_AT_BOUND, "%s = %.4g at the %s edge of its search box (its "
               "shape coordinate's, set at the start; inside its bounds [%.4g, %.4g])", e->qname,
               e->value, e->bound_side < 0 ? "lower" : "upper", e->lo, e->hi);
    else
      add_flag(res, PF_FIT_FLAG_AT_BOUND, "%s = %.4g at its bound [%.4g, %.4g]%s", e->qname,
               e->value, e->lo, e->hi, e->value == (e->bound_side < 0 ? e->lo : e->hi) ? ""
               : " (its 95% interval reaches it)");
    /* The sum of squares falls past the bound: the fit wanted to go there. */
    if (e->wanted_past_bound)
      add_flag(res, PF_FIT_FLAG_PAST_BOUND, "%s: the fit wanted %s its %s %.4g", e->qname,
               e->wanted_past_bound < 0 ? "below" : "above",
               e->at_cap ? "kappa-reality cap" : e->at_edge ? "search box's edge"
               : e->wanted_past_bound < 0 ? "lower bound" : "upper bound",
               e->at_cap || e->at_edge ? e->value : e->wanted_past_bound < 0 ? e->lo : e->hi);
  }
  for (int d = 0; d < res->n_sites; d++) {
    const struct pf_fit_site *s = &res->site[d];
    if (s->dense_max_dev_mmhg > s->max_abs_residual_mmhg + DENSE_EXCESS_MMHG)
      add_flag(res, PF_FIT_FLAG_DENSE, "site %s: between the samples the model leaves the data "
               "by %.2f mmHg, %.2f more than its largest residual", start->site[s->site].name,
               s->dense_max_dev_mmhg, s->dense_max_dev_mmhg - s->max_abs_residual_mmhg);
  }
  if (ratio > PERIOD_WARN)
    add_flag(res, PF_FIT_FLAG_PERIODS,
             "the beats differ in length by %.0f%% (site %s %.3g s, site %s %.3g s): a joint "
             "fit assumes one heartbeat", 100 * (ratio - 1), start->site[data[lo_d].site].name,
             data[lo_d].beat->period_s, start->site[data[hi_d].site].name,
             data[hi_d].beat->period_s);
  return PF_OK;
}

/* The global profile's check by whole fits (docs/fitting.md). The
 * profile's own re-fits at each u_c are short local runs from its
 * neighbours and a few fresh starts; on two- and three-term beats they
 * often miss the basin a whole fit at that u_c finds (issue 13: sets
 * narrow around a wrong value). So at CHECK_SPREAD points spread along
 * the curve and at the first point outside each end of the set, u_c is
 * fixed and the fit's own search (stages and starts, one run, no
 * profile) re-fits everything else; where it fits better, the curve is
 * lowered there, and the set and verdict are rebuilt. Where the set has
 * grown, its new outer neighbours are checked too (CHECK_ROUNDS). A
 * whole fit better than the fit's optimum means the search missed it:
 * the fit is run again from that point with u_c free (its own profile
 * then rests on the lower optimum) and kept if it is better. The
 * evaluations count as the profile's. */
#define CHECK_SPREAD 4
#define CHECK_ROUNDS 3
#define CHECK_MAX 10 /* whole fits per site at most */

/* Lowers the curve of site s at u to f (inserting u, kept ascending,
 * where it is not a point of the curve yet and there is room). */
static void curve_merge(struct pf_fit_site *s, double u, double f) {
  int n = s->u_c_n_profile, i = 0;
  while (i < n && s->u_c_profile_u[i] < u - 1e-9 * (1 + fabs(u))) i++;
  if (i < n && fabs(s->u_c_profile_u[i] - u) <= 1e-9 * (1 + fabs(u))) {
    if (f < s->u_c_profile_ssr[i]) s->u_c_profile_ssr[i] = f;
    return;
  }
  if (n >= PF_FIT_PROFILE_MAX) return;
  memmove(&s->u_c_profile_u[i + 1], &s->u_c_profile_u[i], sizeof(double) * (size_t)(n - i));
  memmove(&s->u_c_profile_ssr[i + 1], &s->u_c_profile_ssr[i], sizeof(double) * (size_t)(n - i));
  s->u_c_profile_u[i] = u;
  s->u_c_profile_ssr[i] = f;
  s->u_c_n_profile = n + 1;
}

/* The curve points of s to check: in the first round CHECK_SPREAD spread
 * along the curve, and in every round the first point outside each end
 * of the set (not a bound, not checked before). Returns how many went to
 * u (at most max). */
static int check_points(const struct pf_fit_site *s, int first, const double *done, int n_done,
                        double *u, int max) {
  int n = s->u_c_n_profile, m = 0;
  double thr = s->u_c_profile_threshold;
  int pick[PF_FIT_PROFILE_MAX] = {0};
  for (int i = 0; i < n; i++) {
    int in = s->u_c_profile_ssr[i] <= thr;
    int next_in = (i > 0 && s->u_c_profile_ssr[i - 1] <= thr) ||
                  (i + 1 < n && s->u_c_profile_ssr[i + 1] <= thr);
    if (!in && next_in && isfinite(s->u_c_profile_ssr[i])) pick[i] = 1;
  }
  for (int j = 0; first && j < CHECK_SPREAD; j++) pick[(int)((j + 0.5) * n / CHECK_SPREAD)] = 1;
  for (int i = 0; i < n && m < max; i++) {
    if (!pick[i]) continue;
    int seen = 0;
    for (int k = 0; k < n_done && !seen; k++) seen = done[k] == s->u_c_profile_u[i];
    if (!seen) u[m++] = s->u_c_profile_u[i];
  }
  return m;
}

/* Adds fit r's cost to site s's profile cost and to the fit's. */
static void charge(struct pf_fit_result *res, int d, const struct pf_fit_result *r) {
  res->site[d].u_c_profile_evals += r->evaluations;
  res->site[d].u_c_profile_time_s += r->time_s;
  res->evaluations += r->evaluations;
  res->time_s += r->time_s;
}

static enum pf_status run_tries(const struct pf_params *start, const struct pf_fit_data *data,
                                int n_data, const struct pf_fit_options *opt,
                                struct pf_fit_result *res, struct pf_error *err);

/* The check of site d's set (see above); res is the fit. */
static enum pf_status check_site(const struct pf_params *start, const struct pf_fit_data *data,
                                 int n_data, const struct pf_fit_options *opt, int d,
                                 struct pf_fit_result *res, struct pf_error *err) {
  struct pf_fit_site *s = &res->site[d];
  int site = s->site;
  if (!start->site[site].p[PF_SITE_U_C].is_free || s->u_c_profile_mode != PF_FIT_PROFILE_GLOBAL ||
      s->u_c_n_profile <= 0 || res->dof <= 0 || res->status == PF_FIT_FAILED)
    return PF_OK;
  struct pf_params *p = malloc(sizeof *p);
  struct pf_fit_result *r = pf_fit_result_alloc(), *r2 = NULL;
  enum pf_status st = p && r ? PF_OK : PF_ERR_NOMEM;
  struct pf_fit_options o = *opt;
  o.profile_u_c = PF_FIT_PROFILE_OFF;
  o.confirm_runs = 0; /* one run per point: the points' seeds differ (diversity at a quarter of the cost) */
  double vw = pf_fv_opt_weight(opt);
  double done[CHECK_MAX], best_f = INFINITY, f_fit = result_ssr(res, vw);
  int n_done = 0, moved = 0;
  for (int round = 0; round < CHECK_ROUNDS && st == PF_OK && n_done < CHECK_MAX; round++) {
    double u[CHECK_MAX];
    int m = check_points(&res->site[d], round == 0, done, n_done, u, CHECK_MAX - n_done);
    if (m == 0) break;
    int grew = 0;
    for (int k = 0; k < m && st == PF_OK; k++) {
      *p = *start;
      p->site[site].p[PF_SITE_U_C].is_free = 0;
      p->site[site].p[PF_SITE_U_C].value = u[k];
      o.seed = opt->seed + 101 + (unsigned long)n_done;
      st = run_tries(p, data, n_data, &o, r, err);
      if (st != PF_OK) {
        if (st == PF_ERR_NOMEM) break;
        st = PF_OK; /* a u_c at which no start can be evaluated: nothing learnt */
        if (err) memset(err, 0, sizeof *err);
        done[n_done++] = u[k];
        continue;
      }
      done[n_done++] = u[k];
      charge(res, d, r);
      double f = result_ssr(r, vw);
      double thr = res->site[d].u_c_profile_threshold;
      int i = 0;
      while (i < res->site[d].u_c_n_profile && res->site[d].u_c_profile_u[i] != u[k]) i++;
      if (i < res->site[d].u_c_n_profile && f < res->site[d].u_c_profile_ssr[i]) {
        grew |= f <= thr && res->site[d].u_c_profile_ssr[i] > thr;
        curve_merge(&res->site[d], u[k], f);
      }
      if (f < best_f && f < f_fit * (1.0 - 1e-3) && !moved) { /* the search missed this one */
        best_f = f;
        if (r2 == NULL && (r2 = pf_fit_result_alloc()) == NULL) st = PF_ERR_NOMEM;
        if (st == PF_OK) {
          *p = r->fitted;
          p->site[site].p[PF_SITE_U_C] = start->site[site].p[PF_SITE_U_C];
          p->site[site].p[PF_SITE_U_C].value = u[k];
          struct pf_fit_options o2 = *opt;
          o2.seed = opt->seed + 201;
          o2.staged = 0;       /* all terms at once: the start is the whole fit at u[k] (a */
          o2.confirm_runs = 0; /* staged run would begin from its first term only) */
          enum pf_status s2 = run_tries(p, data, n_data, &o2, r2, err);
          if (s2 == PF_ERR_NOMEM) st = s2;
          else if (s2 != PF_OK && err) memset(err, 0, sizeof *err);
          if (s2 == PF_OK && result_ssr(r2, vw) < f_fit * (1.0 - 1e-3) &&
              r2->site[d].u_c_n_profile > 0) {
            /* the refit's own profile, with what the checks learnt so far */
            struct pf_fit_site old = res->site[d];
            long evals = res->evaluations + r2->evaluations;
            double time_s = res->time_s + r2->time_s;
            size_t len = strlen(r2->message);
            *res = *r2;
            res->evaluations = evals;
            res->time_s = time_s;
            /* the refit, its search too, is the check's cost */
            res->site[d].u_c_profile_evals = old.u_c_profile_evals + r2->evaluations;
            res->site[d].u_c_profile_time_s = old.u_c_profile_time_s + r2->time_s;
            for (int j = 0; j < old.u_c_n_profile; j++)
              if (isfinite(old.u_c_profile_ssr[j]))
                curve_merge(&res->site[d], old.u_c_profile_u[j], old.u_c_profile_ssr[j]);
            snprintf(res->message + len, sizeof res->message - len,
                     "%sa whole fit at u_c = %.4g m/s (the profile's check) fitted better; the "
                     "fit was run again from there", len ? "; " : "", u[k]);
            f_fit = result_ssr(res, vw);
            moved = 1;
            grew = 1;
          } else if (s2 == PF_OK) {
            charge(res, d, r2);
          }
        }
      }
      pf_pg_rebuild_set(&res->site[d], res->fitted.site[site].p[PF_SITE_U_C].value, res->dof);
    }
    if (!grew && round > 0) break;
  }
  /* The estimate's entry carries the hull. */
  char q[PF_NAME_MAX + 16];
  snprintf(q, sizeof q, "%s.u_c", start->site[site].name);
  for (int i = 0; i < res->n_free; i++)
    if (strcmp(res->param[i].qname, q) == 0) {
      res->param[i].profile_lo = res->site[d].u_c_profile_lo;
      res->param[i].profile_hi = res->site[d].u_c_profile_hi;
    }
  free(p);
  pf_fit_result_free(r);
  pf_fit_result_free(r2);
  if (st == PF_ERR_NOMEM) return pf_error_set(err, st, NULL, 0, "out of memory");
  return st;
}

/* The estimate of u_c is a point of its own profile (docs/fitting.md,
 * "the estimate in its set"). A curve whose lowest point lies more than
 * the threshold's rise above the fit is stale and profiled again (see
 * below). Then the curve of site d is lowered to the fit's
 * objective at the estimate, and the set rebuilt. An estimate still
 * outside the set means the profile fits better elsewhere by more than
 * the threshold's rise and the fit could not be moved there: the message
 * says so, with the better point. */
static enum pf_status estimate_in_set(const struct pf_params *start,
                                      const struct pf_fit_data *data, int n_data,
                                      const struct pf_fit_options *opt, int d,
                                      struct pf_fit_result *res, struct pf_error *err) {
  struct pf_fit_site *s = &res->site[d];
  int site = s->site;
  if (!start->site[site].p[PF_SITE_U_C].is_free || s->u_c_profile_mode != PF_FIT_PROFILE_GLOBAL ||
      s->u_c_n_profile <= 0 || res->dof <= 0)
    return PF_OK;
  double vw = pf_fv_opt_weight(opt);
  double u = res->fitted.site[site].p[PF_SITE_U_C].value, f = result_ssr(res, vw);
  double rise = s->u_c_profile_threshold - s->u_c_profile_ssr_min;
  if (f < s->u_c_profile_ssr_min - rise) {
    /* A stale curve: every point was re-fitted around a worse optimum (the
     * fit moved after this site's profile, e.g. by another site's). The
     * fit is run again from its own optimum (all terms at once, one run),
     * which profiles the sites afresh, and kept when it is no worse. */
    struct pf_params *p = malloc(sizeof *p);
    struct pf_fit_result *r2 = pf_fit_result_alloc();
    enum pf_status st = p && r2 ? PF_OK : PF_ERR_NOMEM;
    if (st == PF_OK) {
      *p = res->fitted;
      struct pf_fit_options o2 = *opt;
      o2.seed = opt->seed + 301;
      o2.staged = 0;
      o2.confirm_runs = 0;
      o2.profile_params[0] = '\0';
      enum pf_status s2 = run_tries(p, data, n_data, &o2, r2, err);
      if (s2 == PF_ERR_NOMEM) st = s2;
      else if (s2 != PF_OK && err) memset(err, 0, sizeof *err);
      if (s2 == PF_OK && r2->status != PF_FIT_FAILED && result_ssr(r2, vw) <= f * (1 + 1e-3) &&
          r2->site[d].u_c_n_profile > 0) {
        long evals = res->evaluations + r2->evaluations;
        double time_s = res->time_s + r2->time_s;
        long pe = res->site[d].u_c_profile_evals + r2->evaluations;
        double pt = res->site[d].u_c_profile_time_s + r2->time_s;
        char msg[sizeof res->message];
        snprintf(msg, sizeof msg, "%s", res->message);
        *res = *r2;
        res->evaluations = evals;
        res->time_s = time_s;
        res->site[d].u_c_profile_evals = pe; /* the refit is the profile's cost */
        res->site[d].u_c_profile_time_s = pt;
        size_t len = strlen(msg);
        snprintf(msg + len, sizeof msg - len, "%s%s's u_c profile was computed before the fit "
                 "moved; the fit was run again from its optimum to profile it there",
                 len ? "; " : "", start->site[site].name);
        snprintf(res->message, sizeof res->message, "%s", msg);
        u = res->fitted.site[site].p[PF_SITE_U_C].value;
        f = result_ssr(res, vw);
      } else if (s2 == PF_OK) {
        charge(res, d, r2);
      }
    }
    free(p);
    pf_fit_result_free(r2);
    if (st != PF_OK) return pf_error_set(err, st, NULL, 0, "out of memory");
  }
  int inside = pf_pg_include_estimate(s, u, f, res->dof);
  char q[PF_NAME_MAX + 16];
  snprintf(q, sizeof q, "%s.u_c", start->site[site].name);
  for (int i = 0; i < res->n_free; i++)
    if (strcmp(res->param[i].qname, q) == 0) {
      res->param[i].profile_lo = s->u_c_profile_lo;
      res->param[i].profile_hi = s->u_c_profile_hi;
    }
  if (inside) return PF_OK;
  int k = 0;
  for (int i = 1; i < s->u_c_n_profile; i++)
    if (s->u_c_profile_ssr[i] < s->u_c_profile_ssr[k]) k = i;
  size_t len = strlen(res->message);
  snprintf(res->message + len, sizeof res->message - len,
           "%s%s.u_c = %.4g m/s lies outside its own 95%% set: the profile fits better at u_c = "
           "%.4g m/s (SSR %.4g against %.4g) and the fit could not be moved there",
           len ? "; " : "", start->site[site].name, u, s->u_c_profile_u[k],
           s->u_c_profile_ssr[k], f);
  return PF_OK;
}

/* One fit of the terms start declares (pf_fit_run without --terms auto). */
static enum pf_status fit_counted(const struct pf_params *start, const struct pf_fit_data *data,
                                  int n_data, const struct pf_fit_options *opt,
                                  struct pf_fit_result *res, struct pf_error *err) {
  double ratio;
  int lo_d, hi_d;
  enum pf_status s = check_periods(start, data, n_data, &ratio, &lo_d, &hi_d, err);
  if (s == PF_OK) s = pf_fv_check(start, data, n_data, opt, err);
  if (s == PF_OK) s = run_tries(start, data, n_data, opt, res, err);
  for (int d = 0; d < res->n_sites && s == PF_OK && opt->profile_u_c == PF_FIT_PROFILE_GLOBAL &&
                  opt->profile_check; d++)
    s = check_site(start, data, n_data, opt, d, res, err);
  for (int d = 0; d < res->n_sites && s == PF_OK && res->status != PF_FIT_FAILED; d++)
    s = estimate_in_set(start, data, n_data, opt, d, res, err);
  int dense = opt->dense_factor < PF_FIT_DENSE_MIN ? PF_FIT_DENSE_MIN : opt->dense_factor;
  if (s == PF_OK) s = pf_run_set_flags(res, start, data, n_data, dense, ratio, lo_d, hi_d);
  if (s == PF_OK) pf_run_statistics(res, start, opt);
  if (s == PF_ERR_NOMEM) pf_error_set(err, s, NULL, 0, "out of memory");
  else if (s != PF_OK && err && !err->msg[0])
    pf_error_set(err, s, NULL, 0, "the fitted parameters cannot be evaluated");
  return s;
}

/* --terms auto (docs/fitting.md, "The number of terms"). The terms of a
 * site are dropped from the end: a candidate with m terms at a site keeps
 * the first m of that site's terms in file order (the preset's later
 * terms removed); terms of sites without data stay. */
static void keep_terms(const struct pf_params *full, const struct pf_fit_data *data, int n_data,
                       const int *m, struct pf_params *out) {
  *out = *full;
  out->n_terms = 0;
  int seen[PF_MAX_SITES] = {0};
  for (int t = 0; t < full->n_terms; t++) {
    int s = full->term[t].site, keep = 1;
    for (int d = 0; d < n_data; d++)
      if (data[d].site == s) keep = seen[s] < m[d];
    seen[s]++;
    if (keep) out->term[out->n_terms++] = full->term[t];
  }
}

/* The terms start declares at the site of each data set. */
static void declared_terms(const struct pf_params *start, const struct pf_fit_data *data,
                           int n_data, int *K) {
  for (int d = 0; d < n_data; d++) {
    K[d] = 0;
    for (int t = 0; t < start->n_terms; t++) K[d] += start->term[t].site == data[d].site;
  }
}

/* The start of a warm candidate: sub (m terms) with the values of the
 * fit prev (m - 1 terms, same site) for the site, the solitary pulse and
 * the terms they share, clamped into each free parameter's bounds; the
 * new term keeps the file's values. */
static void warm_start(struct pf_params *sub, const struct pf_params *prev) {
  for (int s = 0; s < sub->n_sites; s++)
    for (int k = 0; k < PF_SITE_NKEYS; k++) sub->site[s].p[k].value = prev->site[s].p[k].value;
  for (int k = 0; k < PF_SOL_NKEYS; k++) sub->sol.p[k].value = prev->sol.p[k].value;
  for (int t = 0; t < sub->n_terms; t++)
    for (int u = 0; u < prev->n_terms; u++)
      if (strcmp(sub->term[t].name, prev->term[u].name) == 0)
        for (int k = 0; k < PF_TERM_NKEYS; k++) sub->term[t].p[k].value = prev->term[u].p[k].value;
  struct pf_param *all[PF_MAX_SITES * PF_SITE_NKEYS + PF_SOL_NKEYS + PF_MAX_TERMS * PF_TERM_NKEYS];
  int n = 0;
  for (int s = 0; s < sub->n_sites; s++)
    for (int k = 0; k < PF_SITE_NKEYS; k++) all[n++] = &sub->site[s].p[k];
  for (int k = 0; k < PF_SOL_NKEYS; k++) all[n++] = &sub->sol.p[k];
  for (int t = 0; t < sub->n_terms; t++)
    for (int k = 0; k < PF_TERM_NKEYS; k++) all[n++] = &sub->term[t].p[k];
  for (int i = 0; i < n; i++)
    if (all[i]->is_free) all[i]->value = fmin(fmax(all[i]->value, all[i]->lo), all[i]->hi);
}

/* The state of --terms auto: the table, each candidate's best fit so far
 * and its start, and the run with the lowest BIC overall (the kept). */
struct terms_auto {
  struct pf_fit_term_model tab[PF_FIT_MAX_TERM_MODELS];
  int done[PF_FIT_MAX_TERM_MODELS];              /* 1: tab[i] holds a usable fit */
  struct pf_params fit[PF_FIT_MAX_TERM_MODELS];  /* tab[i]'s fitted parameters */
  struct pf_params kept_start;                   /* where the kept run started */
  struct pf_fit_options kept_opt;                /* and its options */
  int kept;                                      /* index of the kept run's count, -1: none */
  double kept_bic;
  struct pf_fit_result *best, *spare;            /* the kept run; the buffer of the next */
  long evals;
  double time_s;
};

/* Records the run in A->spare (count i, from start `from` with options
 * `with`): tab[i] keeps the lower sum of squares of its runs, the kept
 * run the lowest BIC (ties: the earlier, so the fewer terms). */
static void consider(struct terms_auto *A, int i, const struct pf_params *from,
                     const struct pf_fit_options *with) {
  struct pf_fit_result *r = A->spare;
  struct pf_fit_term_model *t = &A->tab[i];
  A->evals += r->evaluations;
  A->time_s += r->time_s;
  int usable = r->status != PF_FIT_FAILED && isfinite(r->bic);
  if (!A->done[i] && (usable || t->n_free == 0)) { /* the first run of i, or a failed one */
    t->status = r->status;
    t->flags = r->flags;
    t->n_free = r->n_free;
    t->ssr_mmhg2 = t->aic = t->bic = INFINITY;
  }
  if (usable && (!A->done[i] || r->ssr_mmhg2 < t->ssr_mmhg2)) {
    t->status = r->status;
    t->flags = r->flags;
    t->n_free = r->n_free;
    t->ssr_mmhg2 = r->ssr_mmhg2;
    t->aic = r->aic;
    t->bic = r->bic;
    A->done[i] = 1;
    A->fit[i] = r->fitted;
  }
  if (A->kept < 0 || (usable && r->bic < A->kept_bic)) {
    A->kept = i;
    A->kept_bic = usable ? r->bic : INFINITY;
    A->kept_start = *from;
    A->kept_opt = *with;
    A->spare = A->best;
    A->best = r;
  }
}

/* The backward warm start of one site: sub (m terms) from the fit prev of
 * m + 1 terms without its term `drop`: the site and solitary values, and
 * the free values of prev's other terms, in order, into sub's terms;
 * clamped into the bounds. */
static void warm_start_drop(struct pf_params *sub, const struct pf_params *prev, int drop) {
  struct pf_params p = *prev;
  for (int u = drop; u + 1 < p.n_terms; u++) /* prev's terms but `drop`, renamed in order */
    for (int k = 0; k < PF_TERM_NKEYS; k++)
      if (p.term[u].p[k].is_free) p.term[u].p[k].value = p.term[u + 1].p[k].value;
  if (drop < p.n_terms) p.n_terms--;
  warm_start(sub, &p);
}

/* Fits every combination of 1..K[d] terms per data set (a joint fit
 * chooses the counts of its sites together, by the joint BIC) and keeps
 * the lowest BIC. A one-site fit also runs warm candidates, all at once
 * (one run each): m terms from the (m - 1)-term fit plus the file's new
 * term (forward), then from the (m + 1)-term fit without each one of its
 * terms in turn (backward); each count keeps its lowest sum of squares. The m-term model
 * holds the (m - 1)-term one, and a trapped search must not make one count
 * look worse than its neighbours' fits allow. The candidates run without
 * the u_c profile; the kept run is repeated from its start with the
 * profile the options ask for. A candidate refused as underdetermined is
 * recorded as failed. */
static enum pf_status fit_terms_auto(const struct pf_params *start,
                                     const struct pf_fit_data *data, int n_data,
                                     const struct pf_fit_options *opt,
                                     struct pf_fit_result *res, struct pf_error *err) {
  int K[PF_FIT_MAX_DATA], m[PF_FIT_MAX_DATA], n_models = 1;
  declared_terms(start, data, n_data, K);
  for (int d = 0; d < n_data; d++) {
    if (K[d] < 1)
      return pf_error_set(err, PF_ERR_INVALID, start->file, 0, "--terms auto: site %s has no "
                          "term to count", start->site[data[d].site].name);
    n_models *= K[d];
    if (n_models > PF_FIT_MAX_TERM_MODELS)
      return pf_error_set(err, PF_ERR_INVALID, start->file, 0, "--terms auto fits every "
                          "combination of the sites' term counts, at most %d: declare fewer "
                          "terms", PF_FIT_MAX_TERM_MODELS);
  }
  struct terms_auto *A = calloc(1, sizeof *A);
  struct pf_params *sub = malloc(2 * sizeof *sub);
  struct pf_fit_result *a = pf_fit_result_alloc(), *b = pf_fit_result_alloc();
  if (A == NULL || sub == NULL || a == NULL || b == NULL) {
    free(A);
    free(sub);
    pf_fit_result_free(a);
    pf_fit_result_free(b);
    return pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
  }
  struct pf_params *warm = sub + 1;
  struct pf_fit_options o = *opt, ow;
  o.terms_auto = 0;
  o.profile_u_c = PF_FIT_PROFILE_OFF;
  ow = o;
  ow.staged = 0;
  ow.tries = 1;
  ow.confirm_runs = 0;
  A->best = a;
  A->spare = b;
  A->kept = -1;
  enum pf_status s = PF_OK;
  /* pass 0: every count from the file's values, then (one site) warm
   * forward within the same loop; pass 1: warm backward */
  for (int i = 0; i < n_models && s == PF_OK; i++) {
    for (int d = 0, r = i; d < n_data; d++) { /* the last data set's count runs fastest */
      int div = 1;
      for (int e = d + 1; e < n_data; e++) div *= K[e];
      m[d] = 1 + (r / div) % K[d];
    }
    keep_terms(start, data, n_data, m, sub);
    struct pf_fit_term_model *t = &A->tab[i];
    memcpy(t->terms, m, sizeof m);
    t->n_free = 0;
    struct pf_error e = {0};
    s = fit_counted(sub, data, n_data, &o, A->spare, &e);
    if (s == PF_ERR_INVALID) { /* e.g. more free parameters than samples */
      s = PF_OK;
      t->status = PF_FIT_FAILED;
      t->ssr_mmhg2 = t->aic = t->bic = INFINITY;
      t->n_free = count_free(sub, data, n_data);
      continue;
    }
    if (s == PF_OK) consider(A, i, sub, &o);
    if (s == PF_OK && n_data == 1 && i > 0 && A->done[i - 1]) {
      *warm = *sub;
      warm_start(warm, &A->fit[i - 1]);
      s = fit_counted(warm, data, n_data, &ow, A->spare, &e);
      if (s == PF_OK) consider(A, i, warm, &ow);
      else if (s != PF_ERR_NOMEM) s = PF_OK; /* a warm start that cannot be evaluated */
    }
    if (s != PF_OK && err) *err = e;
  }
  for (int i = n_models - 2; i >= 0 && s == PF_OK && n_data == 1; i--) {
    if (!A->done[i + 1] || A->tab[i].n_free == 0) continue;
    m[0] = i + 1;
    struct pf_params *up = &A->fit[i + 1];
    for (int drop = 0; drop <= i + 1 && s == PF_OK; drop++) { /* without each of its terms */
      keep_terms(start, data, n_data, m, warm);
      warm_start_drop(warm, up, drop);
      struct pf_error e = {0};
      s = fit_counted(warm, data, n_data, &ow, A->spare, &e);
      if (s == PF_OK) consider(A, i, warm, &ow);
      else if (s != PF_ERR_NOMEM) s = PF_OK;
      else if (err) *err = e;
    }
  }
  if (s == PF_OK && A->kept < 0) /* every candidate refused: the full set's own error */
    s = fit_counted(start, data, n_data, opt, res, err);
  else if (s == PF_OK && opt->profile_u_c != PF_FIT_PROFILE_OFF) {
    A->kept_opt.profile_u_c = opt->profile_u_c;
    s = fit_counted(&A->kept_start, data, n_data, &A->kept_opt, res, err);
    if (s == PF_OK) {
      A->evals += res->evaluations;
      A->time_s += res->time_s;
      struct pf_fit_term_model *t = &A->tab[A->kept];
      t->status = res->status;
      t->flags = res->flags;
      if (res->status != PF_FIT_FAILED && isfinite(res->bic)) {
        t->ssr_mmhg2 = res->ssr_mmhg2;
        t->aic = res->aic;
        t->bic = res->bic;
      }
    }
  } else if (s == PF_OK)
    memcpy(res, A->best, sizeof *res);
  if (s == PF_OK && A->kept >= 0) {
    res->evaluations = A->evals;
    res->time_s = A->time_s;
    res->n_term_models = n_models;
    memcpy(res->term_model, A->tab, sizeof A->tab[0] * (size_t)n_models);
    res->term_model_kept = A->kept;
    for (int k = 0; k < res->n_free; k++) { /* the initial values are the file's */
      const struct pf_param *q = pf_params_find((struct pf_params *)start, res->param[k].qname, NULL);
      res->param[k].init = q ? q->value : NAN;
    }
  }
  free(A);
  free(sub);
  pf_fit_result_free(a);
  pf_fit_result_free(b);
  return s;
}

enum pf_status pf_fit_run(const struct pf_params *start, const struct pf_fit_data *data,
                          int n_data, const struct pf_fit_options *opt,
                          struct pf_fit_result *res, struct pf_error *err) {
  if (!(opt->noise_mmhg >= 0) || !isfinite(opt->noise_mmhg))
    return pf_error_set(err, PF_ERR_INVALID, NULL, 0, "the noise sigma must be a number >= 0 "
                        "mmHg (0: estimated), not %g", opt->noise_mmhg);
  enum pf_status s = pf_fit_check_profile_params(start, opt->profile_params, err);
  if (s != PF_OK) return s;
  if (opt->terms_auto && n_data >= 1 && n_data <= PF_FIT_MAX_DATA)
    s = fit_terms_auto(start, data, n_data, opt, res, err);
  else
    s = fit_counted(start, data, n_data, opt, res, err);
  if (s == PF_OK) s = pf_run_profile_named(data, n_data, opt, res, pf_fit_run, err); /* --profile NAME */
  return s;
}
