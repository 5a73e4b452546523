/* fit_velocity.c: the velocity rows of a fit (fit_velocity.h).
 *
 * The model's flow pulse of a site is the cross-section mean velocity
 * <u>(t) = sum_i c_i u_A,i Psi_q,i (Eqs. 38, 60): in the fit's shape
 * coordinates (fit_problem.c) the term i contributes
 *   A_i e^(-t/(2 t_b)) [ (B_{q-1} - B_{q+1})/2 - B_q/(2 w t_b) ],
 * B_nu the Bessel parts of Eq. (29) at tau = w t, eta = w T (Eq. 24).
 * A velocity channel has its own sample times, so each (channel, term)
 * keeps its own two-slot Bessel cache keyed on (q, T, w), as the pressure
 * grid's does: a finite-difference step moves one coordinate at a time. */
#include "fit/fit_velocity.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fit/fit_problem.h"
#include "pulsefit/model.h"

#define SIGMA_P_DEFAULT PF_FIT_PRESSURE_SIGMA_DEFAULT_MMHG
#define SIGMA_U_DEFAULT 0.03  /* m/s */

/* The Bessel cache of one term at one channel's times. */
struct fv_cache {
  int term;                /* fp term index */
  double key[2][3];        /* (q, T, w) of each slot */
  int valid[2];            /* 1 when slot k holds key[k] */
  int last;                /* slot used last */
  double *slot[2][3];      /* Bessel parts of orders q-1, q, q+1 */
};

/* One velocity channel. */
struct fv_chan {
  int data;                /* data set (site) */
  size_t n, row;           /* samples; its first row */
  const double *t_s;       /* times on the pressure beat's clock */
  const double *u_m_s;     /* measured <u> */
  double *u;               /* model <u> at t_s (scratch) */
  int n_cache;             /* terms of the site */
  struct fv_cache cache[PF_MAX_TERMS];
};

struct fv_set {
  double weight;           /* sigma_P / sigma_u, mmHg per m/s */
  int n_chan;
  struct fv_chan chan[PF_FIT_MAX_DATA * PF_FIT_MAX_VELOCITY];
  double *block;           /* every array */
};

enum pf_status pf_fv_check(const struct pf_params *p, const struct pf_fit_data *data,
                           int n_data, const struct pf_fit_options *opt, struct pf_error *err) {
  int any = 0;
  for (int d = 0; d < n_data; d++) {
    const struct pf_fit_data *fd = &data[d];
    const char *site = fd->site >= 0 && fd->site < p->n_sites ? p->site[fd->site].name : "?";
    if (fd->n_velocity < 0 || fd->n_velocity > PF_FIT_MAX_VELOCITY ||
        (fd->n_velocity > 0 && fd->velocity == NULL))
      return pf_error_set(err, PF_ERR_INVALID, NULL, 0,
                          "site %s: %d velocity recordings (0 to %d are fitted)", site,
                          fd->n_velocity, PF_FIT_MAX_VELOCITY);
    for (int k = 0; k < fd->n_velocity; k++) {
      const struct pf_fit_velocity *v = &fd->velocity[k];
      any = 1;
      if (v->n < 4 || v->t_s == NULL || v->u_m_s == NULL)
        return pf_error_set(err, PF_ERR_INVALID, NULL, 0,
                            "site %s: velocity recording %d has %zu samples (at least 4)", site,
                            k + 1, v->n);
      for (size_t j = 0; j < v->n; j++) {
        if (!isfinite(v->t_s[j]) || !isfinite(v->u_m_s[j]) || v->t_s[j] < 0 ||
            (j > 0 && !(v->t_s[j] > v->t_s[j - 1])))
          return pf_error_set(err, PF_ERR_INVALID, NULL, 0,
                              "site %s: velocity recording %d, sample %zu: times must be "
                              "finite, >= 0 and increasing, velocities finite", site, k + 1,
                              j + 1);
      }
    }
  }
  double sp = pf_fv_sigma_p_mmhg(opt);
  if (any && !(sp > 0 && isfinite(sp) && opt->velocity_noise_m_s > 0 &&
               isfinite(opt->velocity_noise_m_s)))
    return pf_error_set(err, PF_ERR_INVALID, NULL, 0,
                        "the pressure and velocity noise levels must be positive (%g mmHg, "
                        "%g m/s)", sp, opt->velocity_noise_m_s);
  return PF_OK;
}

size_t pf_fv_rows(const struct pf_fit_data *data, int n_data) {
  size_t n = 0;
  for (int d = 0; d < n_data; d++)
    for (int k = 0; k < data[d].n_velocity; k++) n += data[d].velocity[k].n;
  return n;
}

enum pf_status pf_fv_init(struct fit_problem *fp, const struct pf_fit_data *data, int n_data) {
  fp->vel = NULL;
  size_t rows = pf_fv_rows(data, n_data);
  if (rows == 0) return PF_OK;
  struct fv_set *V = calloc(1, sizeof *V);
  if (V == NULL) return PF_ERR_NOMEM;
  V->weight = SIGMA_P_DEFAULT / SIGMA_U_DEFAULT;
  size_t total = 0;
  for (int d = 0; d < n_data; d++)
    for (int k = 0; k < data[d].n_velocity; k++) {
      struct fv_chan *c = &V->chan[V->n_chan++];
      c->data = d;
      c->n = data[d].velocity[k].n;
      c->t_s = data[d].velocity[k].t_s;
      c->u_m_s = data[d].velocity[k].u_m_s;
      c->row = fp->n_rows;
      fp->n_rows += c->n;
      for (int i = 0; i < fp->n_terms; i++)
        if (fp->term[i].data == d) c->cache[c->n_cache++].term = i;
      total += c->n * (1 + 6 * (size_t)c->n_cache);
    }
  V->block = malloc(sizeof(double) * total);
  if (V->block == NULL) {
    free(V);
    return PF_ERR_NOMEM;
  }
  double *q = V->block;
  for (int c = 0; c < V->n_chan; c++) {
    struct fv_chan *ch = &V->chan[c];
    ch->u = q;
    q += ch->n;
    for (int i = 0; i < ch->n_cache; i++)
      for (int s = 0; s < 2; s++)
        for (int a = 0; a < 3; a++, q += ch->n) ch->cache[i].slot[s][a] = q;
  }
  fp->vel = V;
  return PF_OK;
}

void pf_fv_free(struct fit_problem *fp) {
  if (fp->vel == NULL) return;
  free(fp->vel->block);
  free(fp->vel);
  fp->vel = NULL;
}

void pf_fv_set_noise(struct fit_problem *fp, double sigma_p_mmhg, double sigma_u_m_s) {
  if (fp->vel && sigma_p_mmhg > 0 && sigma_u_m_s > 0)
    fp->vel->weight = sigma_p_mmhg / sigma_u_m_s;
}

double pf_fv_weight(const struct fit_problem *fp) {
  return fp->vel ? fp->vel->weight : SIGMA_P_DEFAULT / SIGMA_U_DEFAULT;
}

/* The Bessel parts of cache entry e at the channel's times for (q, T, w). */
static const double *const *bessel(struct fv_chan *ch, struct fv_cache *e, double q, double T,
                                   double w) {
  int k = -1;
  for (int s = 0; s < 2 && k < 0; s++)
    if (e->valid[s] && e->key[s][0] == q && e->key[s][1] == T && e->key[s][2] == w) k = s;
  if (k < 0) {
    k = 1 - e->last;
    e->valid[k] = 0;
    if (pf_eigen_bessel3_grid(q, w, T, ch->t_s, ch->n, e->slot[k][0], e->slot[k][1],
                              e->slot[k][2]) != PF_OK)
      return NULL;
    e->key[k][0] = q;
    e->key[k][1] = T;
    e->key[k][2] = w;
    e->valid[k] = 1;
  }
  e->last = k;
  return (const double *const *)e->slot[k];
}

enum pf_status pf_fv_residuals(struct fit_problem *fp, double *r) {
  struct fv_set *V = fp->vel;
  if (V == NULL) return PF_OK;
  for (int c = 0; c < V->n_chan; c++) {
    struct fv_chan *ch = &V->chan[c];
    memset(ch->u, 0, sizeof(double) * ch->n);
    for (int i = 0; i < ch->n_cache; i++) {
      const struct fp_term *t = &fp->term[ch->cache[i].term];
      const double *const *B = bessel(ch, &ch->cache[i], t->q, t->T, t->w);
      if (B == NULL) return PF_ERR_DOMAIN;
      /* Eq. (30) with the exponential of Eq. (29), eps_b = 2 w t_b. */
      double inv_eps = 1.0 / (2.0 * t->w * t->t_b);
      for (size_t j = 0; j < ch->n; j++) {
        double env = exp(-ch->t_s[j] / (2.0 * t->t_b));
        ch->u[j] += t->A * env * (0.5 * (B[0][j] - B[2][j]) - inv_eps * B[1][j]);
      }
    }
    double *rr = r + ch->row;
    for (size_t j = 0; j < ch->n; j++) {
      rr[j] = V->weight * (ch->u[j] - ch->u_m_s[j]);
      if (!isfinite(rr[j])) return PF_ERR_DOMAIN;
    }
  }
  return PF_OK;
}

/* The forward model's <u> of site s at the times of v into u. */
static enum pf_status model_u(const struct pf_params *p, int site,
                              const struct pf_fit_velocity *v, double *u) {
  struct pf_model m;
  if (pf_model_init(&m, p, site, NULL) != PF_OK) return PF_ERR_DOMAIN;
  struct pf_model_out out = {.u_m_s = u};
  return pf_model_eval(&m, v->t_s, v->n, &out) == PF_OK ? PF_OK : PF_ERR_DOMAIN;
}

enum pf_status pf_fv_model_residuals(const struct pf_params *p, const struct pf_fit_data *data,
                                     int n_data, double w, double *r) {
  for (int d = 0; d < n_data; d++)
    for (int k = 0; k < data[d].n_velocity; k++) {
      const struct pf_fit_velocity *v = &data[d].velocity[k];
      if (model_u(p, data[d].site, v, r) != PF_OK) return PF_ERR_DOMAIN;
      for (size_t j = 0; j < v->n; j++) r[j] = w * (r[j] - v->u_m_s[j]);
      r += v->n;
    }
  return PF_OK;
}

enum pf_status pf_fv_site_quality(const struct pf_params *p, const struct pf_fit_data *d,
                                  struct pf_fit_site *q) {
  q->n_velocity = d->n_velocity;
  q->velocity_n = 0;
  q->velocity_rmse_m_s = q->velocity_max_abs_residual_m_s = NAN;
  if (d->n_velocity <= 0) return PF_OK;
  double ss = 0, mx = 0;
  for (int k = 0; k < d->n_velocity; k++) {
    const struct pf_fit_velocity *v = &d->velocity[k];
    double *u = malloc(sizeof(double) * v->n);
    if (u == NULL) return PF_ERR_NOMEM;
    enum pf_status st = model_u(p, d->site, v, u);
    for (size_t j = 0; j < v->n && st == PF_OK; j++) {
      double e = u[j] - v->u_m_s[j];
      ss += e * e;
      mx = fmax(mx, fabs(e));
    }
    free(u);
    if (st != PF_OK) return st;
    q->velocity_n += v->n;
  }
  q->velocity_rmse_m_s = sqrt(ss / (double)q->velocity_n);
  q->velocity_max_abs_residual_m_s = mx;
  return PF_OK;
}

double pf_fv_result_ssr(const struct pf_fit_result *r, double w) {
  if (r->status == PF_FIT_FAILED) return INFINITY;
  double ss = 0;
  for (int d = 0; d < r->n_sites; d++) {
    const struct pf_fit_site *s = &r->site[d];
    ss += s->rmse_mmhg * s->rmse_mmhg * (double)s->n;
    if (s->n_velocity > 0 && s->velocity_n > 0 && w > 0)
      ss += w * w * s->velocity_rmse_m_s * s->velocity_rmse_m_s * (double)s->velocity_n;
  }
  return ss;
}

double pf_fv_sigma_p_mmhg(const struct pf_fit_options *opt) {
  return opt->noise_mmhg > 0 ? opt->noise_mmhg : SIGMA_P_DEFAULT;
}

double pf_fv_opt_weight(const struct pf_fit_options *opt) {
  double sp = pf_fv_sigma_p_mmhg(opt);
  return sp > 0 && opt->velocity_noise_m_s > 0 ? sp / opt->velocity_noise_m_s : 0;
}
