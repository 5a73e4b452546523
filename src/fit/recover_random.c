/* recover_random.c: the random recovery benchmark (recover.h,
 * `pulsefit recover --random`). Each case is a beat drawn at random in the
 * fitter's shape coordinates (fit_problem.c: peak flow, q, t_b, front
 * arrival T, oscillation rate w per term; t_s, P_ref, u_c, b1..b3 per
 * fit), mapped to the paper's parameters by the fit problem itself,
 * synthesised by the forward model (pf_synth_beat) with Gaussian noise,
 * and fitted twice: with the default options from the template's start
 * values, and by a local fit started at the truth (the reference optimum).
 * docs/validation.md documents the distribution. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "base/util.h"
#include "fit/fit_problem.h"
#include "fit/fit_velocity.h"
#include "pulsefit/model.h"
#include "fit/profile_global.h"
#include "pulsefit/recover.h"
#include "pulsefit/synth.h"
#include "pulsefit/units.h"

#define MMHG PF_PA_PER_MMHG
#define MAX_DRAWS 2000 /* draws per case before giving up */

/* Start values of the j-th term of a site (the presets' starts,
 * fits/aorta.ini and fits/radial.ini, cycled): q, c, kappa, gamma, t_b. */
static const double AORTA_START[2][5] = {{4, 0.005, 0.05, 101.3e-5, 0.080},
                                         {2.25, 0.003, 0.1, 101.3e-5, 0.060}};
static const double RADIAL_START[3][5] = {{4, 0.0005, 0.01, 50.6e-5, 0.040},
                                          {2.25, 0.0003, 0.01, 50.6e-5, 0.040},
                                          {6, 0.0003, 0.01, 7.7e-5, 0.060}};

/* Appends one [term] of site `site` (geometry of the aorta or the radial
 * artery, Table 1 via the presets) to buf. */
static void add_term(char *buf, size_t size, const char *name, const char *site, int radial,
                     int j) {
  const double *s = radial ? RADIAL_START[j % 3] : AORTA_START[j % 2];
  size_t len = strlen(buf);
  snprintf(buf + len, size - len,
           "[term %s]\nsite = %s\nq = %g fit 1.5 20\nc = %g fit -10 10\n"
           "kappa = %g fit %g 2\nn = 3\nsigma0 = 0.3\ngamma = %g fit %g 1\nt0 = 1 s\n"
           "t_b = %g ms fit 5 2000\nL = %s m\nh = 0.5 mm\nz = %s cm\nxi_m = 1 mm\n"
           "R0 = %s mm\n\n",
           name, site, s[0], s[1], s[2], radial ? 1e-4 : 5e-4, s[3], radial ? 1e-7 : 1e-6,
           1e3 * s[4], radial ? "2" : "1", radial ? "40" : "5", radial ? "4" : "10");
}

/* The parameter file of a class, with the presets' free sets, bounds and
 * start values (the starts of the default fit; never the truths). */
static enum pf_status class_template(int terms, int pair, int radial, struct pf_params *p,
                                     struct pf_error *err) {
  size_t size = 16384;
  char *buf = malloc(size);
  if (buf == NULL) return pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
  snprintf(buf, size, "%s", "");
  if (pair)
    snprintf(buf, size, "[site aorta]\nrho_b = 1000 kg/m^3\nP_ref = 80 mmHg fit 20 160\n"
                        "u_c = 50 cm/s fit 0 1000\n\n");
  size_t len = strlen(buf);
  snprintf(buf + len, size - len,
           "[site %s]\nrho_b = 1000 kg/m^3\nP_ref = 80 mmHg fit 20 160\n"
           "u_c = %s cm/s fit 0 1000\n\n[solitary]\nb1 = -6 mmHg*s fit -2000 2000\n"
           "b2 = 400 mmHg/s fit -5000 5000\nb3 = 100 mmHg/s^2 fit -20000 20000\n"
           "t_s = 0.182 s fit 0.02 2\nt0 = 1 s\n\n",
           radial ? "radial" : "aorta", radial ? "78.5" : "50");
  if (pair) add_term(buf, size, "AF", "aorta", 0, 0);
  for (int j = 0; j < terms; j++) {
    char name[16];
    if (j == 0) snprintf(name, sizeof name, "F");
    else snprintf(name, sizeof name, "R%d", j);
    add_term(buf, size, name, radial ? "radial" : "aorta", radial, j);
  }
  enum pf_status st = pf_params_read_string(buf, pair ? "recover-pair" : "recover-class", p, err);
  free(buf);
  return st;
}

/* Uniform in [lo, hi] and log-uniform in [lo, hi]. */
static double uni(struct pf_rng *r, double lo, double hi) {
  return lo + (hi - lo) * pf_rng_uniform(r);
}
static double logu(struct pf_rng *r, double lo, double hi) {
  return lo * pow(hi / lo, pf_rng_uniform(r));
}

/* 1 when every free parameter of p lies inside its bounds. */
static int inside_bounds(const struct pf_params *p) {
  for (int s = 0; s < p->n_sites; s++)
    for (int k = 0; k < PF_SITE_NKEYS; k++) {
      const struct pf_param *q = &p->site[s].p[k];
      if (q->is_free && !(q->value >= q->lo && q->value <= q->hi)) return 0;
    }
  for (int k = 0; k < PF_SOL_NKEYS; k++) {
    const struct pf_param *q = &p->sol.p[k];
    if (q->is_free && !(q->value >= q->lo && q->value <= q->hi)) return 0;
  }
  for (int t = 0; t < p->n_terms; t++)
    for (int k = 0; k < PF_TERM_NKEYS; k++) {
      const struct pf_param *q = &p->term[t].p[k];
      if (q->is_free && !(q->value >= q->lo && q->value <= q->hi)) return 0;
    }
  return 1;
}

/* A plausible arterial beat: finite, mean 40..160 mmHg, minimum above
 * 20, pulse pressure 10..150 mmHg. */
static int plausible(const struct pf_beat *b) {
  double lo = INFINITY, hi = -INFINITY, mean = 0;
  for (size_t j = 0; j < b->n; j++) {
    if (!isfinite(b->p_mmhg[j])) return 0;
    lo = fmin(lo, b->p_mmhg[j]);
    hi = fmax(hi, b->p_mmhg[j]);
    mean += b->p_mmhg[j] / (double)b->n;
  }
  return mean >= 40 && mean <= 160 && lo > 20 && hi - lo >= 10 && hi - lo <= 150;
}

/* One draw of the truth (docs/validation.md): shape coordinates mapped by
 * the fit problem built on the template tp at the case's sample times.
 * Returns PF_OK with *truth set, PF_ERR_DOMAIN for a draw to reject. */
static enum pf_status draw_truth(const struct pf_params *tp, const struct pf_fit_data *data,
                                 int n_data, double w_max, struct pf_rng *r,
                                 struct pf_params *truth, struct pf_error *err) {
  struct fit_problem *fp = calloc(1, sizeof *fp);
  if (fp == NULL) return pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
  enum pf_status st = pf_fp_init(fp, tp, data, n_data, w_max, err);
  double *res = st == PF_OK ? malloc(sizeof(double) * fp->n_rows) : NULL;
  if (st == PF_OK && res == NULL) st = pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
  double y[PF_FIT_MAX_FREE];
  for (int i = 0; i < fp->n_coord && st == PF_OK; i++) {
    const struct fp_coord *c = &fp->coord[i];
    double x = NAN;
    switch (c->kind) {
      case FP_AMP: x = uni(r, 0.3, 1.5); break;     /* peak flow, m/s */
      case FP_Q: x = uni(r, 2.0, 10.0); break;
      case FP_TB: x = logu(r, 0.02, 0.2); break;    /* s */
      case FP_FRONT: x = uni(r, 0.005, 0.25); break; /* s */
      case FP_OMEGA: x = logu(r, 2.0, 50.0); break; /* rad/s */
      case FP_PAPER:
        x = c->param == &fp->p.sol.p[PF_SOL_T_S] ? logu(r, 0.1, 0.6) : uni(r, c->lo, c->hi);
        break;
    }
    if (!(x >= c->lo && x <= c->hi)) st = PF_ERR_DOMAIN;
    else y[i] = pf_fp_to_unit(fp, i, x);
  }
  if (st == PF_OK && pf_fp_residuals(fp, y, res) != PF_OK) st = PF_ERR_DOMAIN;
  /* The linear parameters, set after the shapes (u_c below the kappa-reality
   * cap of every term of its site, Eq. 24). */
  double P_ref = uni(r, 60, 100) * MMHG;
  for (int k = 0; k < fp->n_lin && st == PF_OK; k++) {
    struct fp_linear *l = &fp->lin[k];
    if (!l->free) continue;
    switch (l->kind) {
      case FL_B1: l->value = uni(r, -10, 10) * MMHG; break;
      case FL_B2: l->value = uni(r, 0, 300) * MMHG; break;
      case FL_B3: l->value = uni(r, -300, 300) * MMHG; break;
      case FL_PREF: l->value = P_ref; break;
      case FL_UC: {
        double cap = INFINITY;
        for (int i = 0; i < fp->n_terms; i++) {
          const struct fp_term *t = &fp->term[i];
          if (t->data != l->data) continue;
          double z = fp->p.term[fp->term_index[i]].p[PF_TERM_Z].value;
          double eps = 2.0 * t->w * t->t_b;
          cap = fmin(cap, (z / t->T) * sqrt(1.0 + eps * eps));
        }
        l->value = uni(r, 0.2, 0.9) * fmin(cap, l->hi);
        break;
      }
    }
  }
  if (st == PF_OK && pf_fp_write_params(fp, truth) != PF_OK) st = PF_ERR_DOMAIN;
  if (st == PF_OK && !inside_bounds(truth)) st = PF_ERR_DOMAIN;
  free(res);
  pf_fp_free(fp);
  free(fp);
  return st;
}

/* Sum of squares of a fit over its sites (infinite when failed). */
/* The fit's objective in mmHg^2: the pressure rows, and the velocity
 * rows weighted by w = sigma_P/sigma_u (fit_velocity.h). */
static double fit_ssr(const struct pf_fit_result *r, double w) {
  if (r->status == PF_FIT_FAILED) return INFINITY;
  double ss = 0;
  for (int d = 0; d < r->n_sites; d++) {
    ss += r->site[d].rmse_mmhg * r->site[d].rmse_mmhg * (double)r->site[d].n;
    if (r->site[d].velocity_n > 0)
      ss += w * w * r->site[d].velocity_rmse_m_s * r->site[d].velocity_rmse_m_s *
            (double)r->site[d].velocity_n;
  }
  return ss;
}

/* The velocity channel of data set d (site d of the truth) at the beat's
 * times: the forward model's <u> (Eq. 60) plus N(0, sd^2) noise from its
 * own seeded stream; t and u hold b->n values. */
static enum pf_status velocity_channel(const struct pf_params *truth, int d,
                                       const struct pf_beat *b, double sd,
                                       unsigned long long seed, double *t, double *u,
                                       double *ss_noise) {
  struct pf_model m;
  if (pf_model_init(&m, truth, d, NULL) != PF_OK) return PF_ERR_DOMAIN;
  memcpy(t, b->t_s, sizeof(double) * b->n);
  struct pf_model_out out = {.u_m_s = u};
  if (pf_model_eval(&m, t, b->n, &out) != PF_OK) return PF_ERR_DOMAIN;
  struct pf_rng r;
  pf_rng_seed(&r, seed, PF_RNG_STREAM_SYNTH);
  for (size_t j = 0; j < b->n; j++) {
    double e = sd * pf_rng_normal(&r);
    u[j] += e;
    *ss_noise += e * e;
  }
  return PF_OK;
}

/* caseN-SITE.u.csv: time_s,velocity_m_s (a valid SITE.u input of pulsefit fit). */
static enum pf_status write_velocity(const char *path, const struct pf_fit_velocity *v,
                                     struct pf_error *err) {
  FILE *f = fopen(path, "w");
  if (f == NULL) return pf_error_set(err, PF_ERR_IO, path, 0, "cannot write");
  fprintf(f, "time_s,velocity_m_s\n");
  for (size_t j = 0; j < v->n; j++) fprintf(f, "%.9g,%.9g\n", v->t_s[j], v->u_m_s[j]);
  return fclose(f) == 0 ? PF_OK : pf_error_set(err, PF_ERR_IO, path, 0, "cannot write");
}

void pf_recover_random_opts_init(struct pf_recover_random_opts *o) {
  memset(o, 0, sizeof *o);
  o->terms = 1;
  o->seed = 1;
  o->rate_hz = 128;
  o->noise_mmhg = 0.5;
  pf_fit_options_init(&o->fit);
}

const char *pf_recover_class_name(const struct pf_recover_random_opts *o, char *buf,
                                  size_t size) {
  if (o->pair)
    snprintf(buf, size, "joint aorta (1 term) + radial (%d term%s)", o->terms,
             o->terms == 1 ? "" : "s");
  else
    snprintf(buf, size, "%s, %d term%s", o->terms >= 3 ? "radial-like" : "aorta", o->terms,
             o->terms == 1 ? "" : "s");
  if (o->velocity_noise_m_s > 0) {
    size_t len = strlen(buf);
    snprintf(buf + len, size - len, ", + velocity (%g m/s)", o->velocity_noise_m_s);
  }
  return buf;
}

/* The options of a plain local fit (the reference's, as the issue defines
 * the optimum): fo's, with one start (the caller's), all terms at once, no
 * tries, confirmation runs, term hops, u_c profile, --profile NAME or
 * --terms auto. */
static void plain_local(const struct pf_fit_options *fo, struct pf_fit_options *lo) {
  *lo = *fo;
  lo->n_starts = 1;
  lo->staged = 0;
  lo->tries = 1;
  lo->confirm_runs = 0;
  lo->hops = 0;
  lo->profile_u_c = 0;
  lo->profile_params[0] = '\0';
  lo->terms_auto = 0;
}

/* Is every drawn term detectable (recover.h, docs/validation.md "The number
 * of terms")? For --terms auto: out->bic_fewer gets the lowest BIC of the
 * fits with fewer terms at the last data set's site than the truth: the
 * candidates of the fit under test (fr) and local fits from the truth
 * without some of that site's terms (every proper non-empty subset, kept
 * in file order, fitted as the reference is: options lo); out->detectable
 * = bic_ref < bic_fewer. out->term_snr_min: the smallest RMS of a drawn
 * term's noise-free pressure contribution (the clean beat minus the beat
 * synthesised without it) against sigma sqrt(k_j ln N / N). */
static enum pf_status detectability(const struct pf_params *truth, const struct pf_fit_data *data,
                                    int n_data, const struct pf_beat *const *clean,
                                    const struct pf_recover_random_opts *o,
                                    const struct pf_fit_options *lo,
                                    const struct pf_fit_result *fr, struct pf_recover_case *out,
                                    struct pf_error *err) {
  int d = n_data - 1, site = data[d].site, K = 0, idx[PF_MAX_TERMS];
  for (int t = 0; t < truth->n_terms; t++)
    if (truth->term[t].site == site) idx[K++] = t;
  out->bic_fewer = INFINITY;
  out->ssr_search_k = out->bic_search_k = NAN;
  out->term_snr_min = INFINITY;
  for (int i = 0; i < fr->n_term_models; i++) {
    const struct pf_fit_term_model *m = &fr->term_model[i];
    if (m->terms[d] < K && isfinite(m->bic)) out->bic_fewer = fmin(out->bic_fewer, m->bic);
    if (m->terms[d] == K) {
      out->ssr_search_k = m->ssr_mmhg2;
      out->bic_search_k = m->bic;
    }
  }
  struct pf_params *sub = malloc(sizeof *sub);
  struct pf_fit_result *r = pf_fit_result_alloc();
  enum pf_status st = sub && r ? PF_OK : pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
  size_t N = 0;
  for (int e = 0; e < n_data; e++) N += data[e].beat->n;
  for (unsigned mask = 1; st == PF_OK && K <= 6 && mask + 1 < (1u << K); mask++) {
    *sub = *truth;
    sub->n_terms = 0;
    for (int t = 0, j = 0; t < truth->n_terms; t++) {
      int at = truth->term[t].site == site, keep = !at || (mask >> j & 1u);
      j += at;
      if (keep) sub->term[sub->n_terms++] = truth->term[t];
    }
    struct pf_error e = {0};
    enum pf_status s = pf_fit_run(sub, data, n_data, lo, r, &e);
    if (s == PF_ERR_NOMEM) st = pf_error_set(err, s, NULL, 0, "out of memory");
    else if (s == PF_OK && r->status != PF_FIT_FAILED && isfinite(r->bic))
      out->bic_fewer = fmin(out->bic_fewer, r->bic);
  }
  for (int j = 0; j < K && st == PF_OK; j++) { /* each term's own contribution */
    *sub = *truth;
    sub->n_terms = 0;
    int kj = 0;
    for (int t = 0; t < truth->n_terms; t++)
      if (t != idx[j]) sub->term[sub->n_terms++] = truth->term[t];
      else
        for (int k = 0; k < PF_TERM_NKEYS; k++) kj += truth->term[t].p[k].is_free;
    struct pf_beat *w = NULL;
    if (pf_synth_beat(sub, d, o->rate_hz, out->period_s, 0.0, 0, &w, NULL) != PF_OK) {
      pf_beat_free(w);
      continue;
    }
    double ss = 0;
    for (size_t i = 0; i < w->n && i < clean[d]->n; i++) {
      double c = clean[d]->p_mmhg[i] - w->p_mmhg[i];
      ss += c * c;
    }
    pf_beat_free(w);
    double thr = o->noise_mmhg * sqrt((double)kj * log((double)N) / (double)N);
    double rms = sqrt(ss / (double)clean[d]->n);
    if (thr > 0) out->term_snr_min = fmin(out->term_snr_min, rms / thr);
  }
  out->detectable = out->bic_ref < out->bic_fewer;
  free(sub);
  pf_fit_result_free(r);
  return st;
}

enum pf_status pf_recover_random_case(const struct pf_recover_random_opts *o, int index,
                                      struct pf_recover_case *out, struct pf_error *err) {
  memset(out, 0, sizeof *out);
  out->index = index;
  if (o->terms < 1 || o->terms > 6)
    return pf_error_set(err, PF_ERR_INVALID, NULL, 0, "--terms must be 1 to 6");
  struct pf_params *tp = malloc(sizeof *tp), *truth = malloc(sizeof *truth);
  struct pf_fit_result *fr = pf_fit_result_alloc(), *ref = pf_fit_result_alloc();
  struct pf_beat *b[2] = {NULL, NULL}, *clean[2] = {NULL, NULL};
  enum pf_status st = tp && truth && fr && ref ? PF_OK : PF_ERR_NOMEM;
  if (st != PF_OK) pf_error_set(err, st, NULL, 0, "out of memory");
  /* With --terms auto the fit under test gets one term more than the
   * truth (the same first terms, one more of the site's kind), so that
   * the count can be over- as well as under-estimated. */
  int radial = o->pair || o->terms >= 3;
  struct pf_params *fp_start = o->fit.terms_auto ? malloc(sizeof *fp_start) : tp;
  if (st == PF_OK && fp_start == NULL) st = pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
  if (st == PF_OK) st = class_template(o->terms, o->pair, radial, tp, err);
  if (st == PF_OK && fp_start != tp)
    st = class_template(o->terms + 1, o->pair, radial, fp_start, err);
  int n_data = o->pair ? 2 : 1;
  struct pf_rng r;
  pf_rng_seed(&r, o->seed * 1000003ULL + (unsigned long long)index, PF_RNG_STREAM_SYNTH);
  double w_max = 3.14159265358979 * o->rate_hz / 8; /* the fit's cap (search.c) */
  struct pf_fit_data data[2];
  /* With a velocity channel the fits weigh it as it was made. */
  struct pf_fit_options fo = o->fit;
  int vel = o->velocity_noise_m_s > 0;
  if (vel) {
    fo.noise_mmhg = o->noise_mmhg > 0 ? o->noise_mmhg : fo.noise_mmhg;
    fo.velocity_noise_m_s = o->velocity_noise_m_s;
  }
  double vw = pf_fv_opt_weight(&fo);
  struct pf_fit_velocity vch[2] = {{0, NULL, NULL}, {0, NULL, NULL}};
  double *vbuf = NULL;
  int found = 0;
  for (int draw = 0; draw < MAX_DRAWS && st == PF_OK && !found; draw++) {
    for (int d = 0; d < 2; d++) {
      pf_beat_free(b[d]);
      pf_beat_free(clean[d]);
      b[d] = clean[d] = NULL;
    }
    /* The beat length, the same at both sites of a pair. */
    out->period_s = uni(&r, 0.7, 1.0);
    size_t n = (size_t)floor(out->period_s * o->rate_hz + 0.5);
    for (int d = 0; d < n_data && st == PF_OK; d++) {
      if ((b[d] = pf_beat_alloc(n, o->rate_hz)) == NULL) st = PF_ERR_NOMEM;
      else memset(b[d]->p_mmhg, 0, sizeof(double) * n);
      data[d] = (struct pf_fit_data){d, b[d], NULL, 0, NULL};
    }
    if (st == PF_ERR_NOMEM) pf_error_set(err, st, NULL, 0, "out of memory");
    if (st != PF_OK) break;
    enum pf_status ds = draw_truth(tp, data, n_data, w_max, &r, truth, err);
    if (ds == PF_ERR_NOMEM || ds == PF_ERR_INVALID) st = ds;
    if (ds != PF_OK) continue;
    unsigned long long noise_seed = o->seed * 7919ULL + (unsigned long long)index * 104729ULL;
    int ok = 1;
    for (int d = 0; d < n_data && ok; d++) {
      pf_beat_free(b[d]);
      b[d] = NULL;
      ok = pf_synth_beat(truth, d, o->rate_hz, out->period_s, o->noise_mmhg,
                         noise_seed + (unsigned long long)d, &b[d], NULL) == PF_OK &&
           pf_synth_beat(truth, d, o->rate_hz, out->period_s, 0.0, 0, &clean[d], NULL) ==
               PF_OK &&
           plausible(clean[d]);
      data[d].beat = b[d];
    }
    found = ok;
  }
  if (st == PF_OK && !found)
    st = pf_error_set(err, PF_ERR_INTERNAL, NULL, 0, "no plausible beat in %d draws", MAX_DRAWS);
  double ss_vel = 0;
  if (st == PF_OK && vel) {
    size_t n = b[0]->n;
    vbuf = malloc(sizeof(double) * 4 * n);
    if (vbuf == NULL) st = pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
    unsigned long long vseed = o->seed * 15485863ULL + (unsigned long long)index * 32452843ULL;
    for (int d = 0; d < n_data && st == PF_OK; d++) {
      double *t = vbuf + 2 * (size_t)d * n, *u = t + n;
      if (velocity_channel(truth, d, b[d], o->velocity_noise_m_s, vseed + (unsigned long long)d,
                           t, u, &ss_vel) != PF_OK)
        st = pf_error_set(err, PF_ERR_INTERNAL, NULL, 0, "case %d: the true flow is not finite",
                          index);
      vch[d] = (struct pf_fit_velocity){n, t, u};
      data[d].n_velocity = 1;
      data[d].velocity = &vch[d];
    }
  }
  if (st == PF_OK) {
    out->ssr_truth = vw * vw * ss_vel;
    for (int d = 0; d < n_data; d++)
      for (size_t j = 0; j < b[d]->n; j++) {
        double e = b[d]->p_mmhg[j] - clean[d]->p_mmhg[j];
        out->ssr_truth += e * e;
      }
    /* The reference: a plain local fit from the truth, as the issue
     * defines the optimum: one start (the truth), all terms at once, its
     * local run and LM polish; no confirmation runs, no term hops, no
     * profile, whatever the options under test say (they searched before:
     * the reference then moved with the search it judged). */
    struct pf_fit_options lo;
    plain_local(&fo, &lo);
    st = pf_fit_run(truth, data, n_data, &lo, ref, err);
    out->ssr_ref = st == PF_OK ? fmin(fit_ssr(ref, vw), out->ssr_truth) : out->ssr_truth;
    out->bic_ref = st == PF_OK && ref->status != PF_FIT_FAILED ? ref->bic : NAN;
    for (int d = 0; d < PF_FIT_MAX_DATA; d++) out->u_c_se_truth[d] = NAN;
    for (int k = 0; st == PF_OK && ref->status != PF_FIT_FAILED && k < ref->n_free; k++)
      for (int d = 0; d < n_data; d++) {
        char qn[PF_NAME_MAX + 8];
        snprintf(qn, sizeof qn, "%s.u_c", truth->site[d].name);
        if (strcmp(ref->param[k].qname, qn) == 0) out->u_c_se_truth[d] = ref->param[k].stderr_;
      }
    /* The profile at the true u_c, in the true basin: the same local fit
     * with that site's u_c held at its truth. The profile there is at most
     * this, so a set that misses the truth while this lies below its
     * threshold is a miss of the search, not of the statistics. */
    for (int d = 0; d < PF_FIT_MAX_DATA; d++) out->ssr_u_c_truth[d] = NAN;
    for (int d = 0; d < n_data && st == PF_OK; d++) {
      struct pf_param *uc = &truth->site[d].p[PF_SITE_U_C];
      if (!uc->is_free) continue;
      uc->is_free = 0;
      st = pf_fit_run(truth, data, n_data, &lo, ref, err);
      uc->is_free = 1;
      if (st == PF_OK) out->ssr_u_c_truth[d] = fmin(fit_ssr(ref, vw), out->ssr_truth);
    }
    /* ... and the profile's own point solver from the truth, which keeps
     * the front arrivals inside the kappa cap (a plain fit at fixed u_c
     * can stop at the cap's domain error). */
    struct fit_problem *tfp = st == PF_OK ? calloc(1, sizeof *tfp) : NULL;
    if (tfp != NULL && pf_fp_init(tfp, truth, data, n_data, w_max, err) == PF_OK) {
      for (int k = 0; k < tfp->n_lin; k++) {
        const struct fp_linear *l = &tfp->lin[k];
        if (l->kind != FL_UC || !l->free) continue;
        double y[PF_FIT_MAX_FREE];
        pf_fp_start_unit(tfp, y);
        double f = pf_pg_ssr_at(tfp, k, l->param->value, y, 200);
        out->ssr_u_c_truth[l->data] = fmin(out->ssr_u_c_truth[l->data], f);
      }
      pf_fp_free(tfp);
    }
    free(tfp);
  }
  for (int d = 0; d < n_data && st == PF_OK && o->dump_dir; d++) { /* to reproduce a case */
    char path[4096];
    snprintf(path, sizeof path, "%s/case%d-%s.csv", o->dump_dir, index, tp->site[d].name);
    st = pf_beat_write_csv(b[d], path, err);
    if (st == PF_OK && vel) {
      snprintf(path, sizeof path, "%s/case%d-%s.u.csv", o->dump_dir, index, tp->site[d].name);
      st = write_velocity(path, &vch[d], err);
    }
    const char *what[2] = {"truth", "start"};
    const struct pf_params *which[2] = {truth, fp_start};
    for (int w = 0; w < 2 && st == PF_OK && d == 0; w++) {
      snprintf(path, sizeof path, "%s/case%d-%s.ini", o->dump_dir, index, what[w]);
      FILE *f = fopen(path, "w");
      st = f ? pf_params_write(which[w], f) : pf_error_set(err, PF_ERR_IO, path, 0, "cannot write");
      if (f && fclose(f) != 0 && st == PF_OK) st = pf_error_set(err, PF_ERR_IO, path, 0, "cannot write");
    }
  }
  if (st == PF_OK) st = pf_fit_run(fp_start, data, n_data, &fo, fr, err);
  if (st == PF_OK) {
    out->terms_truth = out->terms_found = o->terms;
    out->terms_auto = o->fit.terms_auto;
    out->bic_fit = fr->status != PF_FIT_FAILED ? fr->bic : NAN;
    if (fr->n_term_models > 0) out->terms_found = fr->term_model[fr->term_model_kept].terms[n_data - 1];
    out->status = fr->status;
    out->ssr_fit = fit_ssr(fr, vw);
    out->optimum = out->ssr_fit <= 1.01 * out->ssr_ref;
    out->time_s = fr->time_s;
    out->evaluations = fr->evaluations;
    out->starts_at_best = fr->starts_at_best;
    out->confirmed_by = fr->optimum_confirmed_by;
    out->flags = fr->flags;
    out->tries = fr->tries;
    out->free_rmse_mmhg = fr->free_rmse_mmhg;
    out->n_param = fr->n_free;
    memcpy(out->param, fr->param, sizeof(struct pf_fit_param) * (size_t)fr->n_free);
    for (int k = 0; k < fr->n_free; k++) {
      const struct pf_param *q = pf_params_find(truth, fr->param[k].qname, NULL);
      out->truth[k] = q ? q->value : NAN;
    }
    out->n_sites = fr->n_sites;
    memcpy(out->site, fr->site, sizeof(struct pf_fit_site) * (size_t)fr->n_sites);
    for (int d = 0; d < fr->n_sites; d++)
      out->u_c_truth[d] = truth->site[fr->site[d].site].p[PF_SITE_U_C].value;
    out->u_c_fit[0] = out->u_c_fit[1] = NAN;
    for (int d = 0; d < fr->n_sites; d++)
      out->u_c_fit[d] = fr->fitted.site[fr->site[d].site].p[PF_SITE_U_C].value;
  }
  if (st == PF_OK && fr->n_term_models > 0) {
    struct pf_fit_options lo; /* as the reference's local fit */
    plain_local(&fo, &lo);
    const struct pf_beat *cl[2] = {clean[0], clean[1]};
    st = detectability(truth, data, n_data, cl, o, &lo, fr, out, err);
  }
  /* The same beats, each site fitted alone (the pair against its parts). */
  for (int d = 0; d < n_data && st == PF_OK && o->single && n_data > 1; d++) {
    st = pf_fit_run(tp, &data[d], 1, &o->fit, fr, err);
    if (st != PF_OK) break;
    out->single_site[d] = fr->site[0];
    out->u_c_single[d] = fr->fitted.site[data[d].site].p[PF_SITE_U_C].value;
    out->n_single = d + 1;
  }
  for (int d = 0; d < 2; d++) {
    pf_beat_free(b[d]);
    pf_beat_free(clean[d]);
  }
  free(vbuf);
  if (fp_start != tp) free(fp_start);
  free(tp);
  free(truth);
  pf_fit_result_free(fr);
  pf_fit_result_free(ref);
  return st;
}
