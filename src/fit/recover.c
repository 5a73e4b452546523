/* recover.c: the recovery study (recover.h). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "pulsefit/recover.h"
#include "pulsefit/synth.h"
#include "base/util.h"

/* Moves every free parameter of p by a random log-normal factor (or a
 * normal step of the bound width for parameters that may be <= 0),
 * staying inside its bounds. */
static void perturb(struct pf_params *p, struct pf_rng *r, double rel) {
  struct pf_param *all[PF_MAX_SITES * PF_SITE_NKEYS + PF_SOL_NKEYS + PF_MAX_TERMS * PF_TERM_NKEYS];
  int n = 0;
  for (int s = 0; s < p->n_sites; s++)
    for (int k = 0; k < PF_SITE_NKEYS; k++) all[n++] = &p->site[s].p[k];
  for (int k = 0; k < PF_SOL_NKEYS; k++) all[n++] = &p->sol.p[k];
  for (int t = 0; t < p->n_terms; t++)
    for (int k = 0; k < PF_TERM_NKEYS; k++) all[n++] = &p->term[t].p[k];
  for (int i = 0; i < n; i++) {
    struct pf_param *q = all[i];
    if (!q->is_free) continue;
    double v = q->value > 0 && q->lo > 0 ? q->value * exp(rel * pf_rng_normal(r))
                                         : q->value + 0.1 * rel * (q->hi - q->lo) * pf_rng_normal(r);
    q->value = fmin(fmax(v, q->lo), q->hi);
  }
}

/* Adds one trial's estimates to the sums. */
static void accumulate(struct pf_recover_result *res, const struct pf_fit_result *fr,
                       const struct pf_params *truth) {
  struct pf_params tcopy = *truth;
  if (res->n_param == 0) {
    res->n_param = fr->n_free;
    for (int k = 0; k < fr->n_free; k++) {
      snprintf(res->param[k].qname, sizeof res->param[k].qname, "%s", fr->param[k].qname);
      const struct pf_param *tp = pf_params_find(&tcopy, fr->param[k].qname, NULL);
      res->param[k].truth = tp ? tp->value : NAN;
    }
  }
  for (int k = 0; k < fr->n_free && k < res->n_param; k++) {
    struct pf_recover_param *rp = &res->param[k];
    double e = fr->param[k].value - rp->truth;
    rp->mean += fr->param[k].value;
    rp->rmse += e * e;
    rp->mean_stderr += isfinite(fr->param[k].stderr_) ? fr->param[k].stderr_ : 0.0;
    rp->covered += fr->param[k].ci95_lo <= rp->truth && rp->truth <= fr->param[k].ci95_hi;
    rp->within5 += fabs(e) <= 0.05 * fabs(rp->truth);
    if (!isnan(fr->param[k].profile_lo) && !isnan(fr->param[k].profile_hi)) {
      rp->profiled++;
      rp->profile_covered += fr->param[k].profile_lo <= rp->truth && rp->truth <= fr->param[k].profile_hi;
    }
  }
}

enum pf_status pf_recover_run(const struct pf_params *p, int site,
                              const struct pf_recover_opts *o,
                              struct pf_recover_result *res, struct pf_error *err) {
  double t0 = pf_now_s();
  memset(res, 0, sizeof *res);
  struct pf_fit_result *fr = pf_fit_result_alloc();
  struct pf_params *start = malloc(sizeof *start);
  double *rm = malloc(sizeof(double) * (size_t)(o->trials > 0 ? o->trials : 1));
  enum pf_status st = fr && start && rm ? PF_OK : PF_ERR_NOMEM;
  struct pf_rng rng;
  pf_rng_seed(&rng, o->seed, PF_RNG_STREAM_SYNTH);
  for (int i = 0; i < o->trials && st == PF_OK; i++) {
    struct pf_beat *b = NULL;
    st = pf_synth_beat(p, site, o->rate_hz, o->duration_s, o->noise_mmhg,
                       o->seed * 1000003ULL + (unsigned long long)i, &b, err);
    if (st != PF_OK) break;
    *start = *p;
    perturb(start, &rng, o->perturb);
    struct pf_fit_options fo = o->fit;
    fo.seed = o->fit.seed + (unsigned long)i;
    struct pf_fit_data d = {site, b, NULL, 0, NULL};
    st = pf_fit_run(start, &d, 1, &fo, fr, err);
    pf_beat_free(b);
    res->trials++;
    if (st == PF_OK && fr->status == PF_FIT_OK) {
      rm[res->ok++] = fr->site[0].rmse_mmhg;
      accumulate(res, fr, p);
    }
  }
  for (int k = 0; k < res->n_param && res->ok > 0; k++) {
    res->param[k].mean /= res->ok;
    res->param[k].bias = res->param[k].mean - res->param[k].truth;
    res->param[k].rmse = sqrt(res->param[k].rmse / res->ok);
    res->param[k].mean_stderr /= res->ok;
  }
  if (res->ok > 0) res->rmse_mmhg_median = pf_median(rm, (size_t)res->ok);
  res->time_s = pf_now_s() - t0;
  pf_fit_result_free(fr);
  free(start);
  free(rm);
  return st;
}
