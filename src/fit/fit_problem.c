/* fit_problem.c: the least-squares problem of a fit (fit_problem.h).
 *
 * Per structured term the optimiser moves the shape coordinates of
 * model-notes §2: amplitude A, q, t_b, front arrival T = z/u_b and
 * oscillation rate w = eps_b/(2 t_b). With tau_b = w t and eta_b = w T
 * (Eq. 24) the flow of the term is (Eqs. 29, 30, 38, 60)
 *   u_i(t) = A e^(-t/(2 t_b)) [ (B_{q-1} - B_{q+1})/2 - B_q/(2 w t_b) ],
 * B_nu = r^(nu/2) J_nu(w sqrt(t^2 - T^2)), A = c u_A e^(k eta_b/eps_b).
 * B depends on (q, T, w) only and is cached. Pressure (Eq. 21) is then
 * linear in b1, b2, b3, P_ref and u_c, which variable projection solves. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fit/fit_problem.h"
#include "fit/fit_velocity.h"
#include "fit/lsq.h"
#include "pulsefit/units.h"

#define MMHG PF_PA_PER_MMHG
#define W_MIN 0.5    /* smallest oscillation rate searched, rad/s */
#define A_PEAK_MAX 5.0 /* largest peak flow of a term searched, m/s */

/* 1 when a term can use shape coordinates: c, gamma and kappa free, z > 0,
 * and nothing else free but q and t_b. */
static int term_structurable(const struct pf_term *t) {
  if (!t->p[PF_TERM_C].is_free || !t->p[PF_TERM_GAMMA].is_free ||
      !t->p[PF_TERM_KAPPA].is_free || !(t->p[PF_TERM_Z].value > 0))
    return 0;
  for (int k = 0; k < PF_TERM_NKEYS; k++)
    if (t->p[k].is_free && k != PF_TERM_C && k != PF_TERM_GAMMA &&
        k != PF_TERM_KAPPA && k != PF_TERM_Q && k != PF_TERM_T_B)
      return 0;
  return 1;
}

/* The data set of a site, or -1. */
static int data_of_site(const struct fit_problem *fp, int site) {
  for (int d = 0; d < fp->n_data; d++)
    if (fp->data[d].site == site) return d;
  return -1;
}

/* Oscillation rate w of Eq. (24) for a kappa, at shape (u_b, t_b, k). */
static double omega_of_kappa(double kappa, double u_b, double t_b, double k,
                             double R0) {
  double a = u_b * t_b * kappa / R0;
  double e2 = 4 * a * a + k * k - 1;
  return e2 > 0 ? sqrt(e2) / (2 * t_b) : W_MIN;
}

/* Adds a nonlinear coordinate. */
static enum pf_status add_coord(struct fit_problem *fp, enum fp_kind kind, int term,
                                struct pf_param *param, double lo, double hi,
                                int log_scale, struct pf_error *err) {
  if (fp->n_coord == PF_FIT_MAX_FREE)
    return pf_error_set(err, PF_ERR_INVALID, fp->p.file, 0, "too many free parameters");
  if (!(lo < hi)) {
    if (!(lo <= hi)) return pf_error_set(err, PF_ERR_INVALID, fp->p.file, param->line,
                                         "empty search range for a free parameter");
    hi = lo * (1 + 1e-9) + 1e-300;
  }
  if (log_scale && !(lo > 0)) log_scale = 0;
  fp->coord[fp->n_coord++] = (struct fp_coord){kind, term, param, lo, hi, log_scale,
                                               log_scale ? log(lo) : 0.0,
                                               log_scale ? log(hi) - log(lo) : 0.0};
  return PF_OK;
}

/* Coordinates of a structured term from its paper bounds at the start. */
static enum pf_status add_structured(struct fit_problem *fp, int i,
                                     struct pf_error *err) {
  struct pf_term *t = &fp->p.term[fp->term_index[i]];
  struct pf_term_derived d;
  enum pf_status st = pf_term_derive(&fp->p, fp->term_index[i], &d, err);
  if (st != PF_OK) return st;
  const struct pf_site *s = &fp->p.site[t->site];
  double rho = s->p[PF_SITE_RHO_B].value, P_ref = s->p[PF_SITE_P_REF].value;
  double h = t->p[PF_TERM_H].value, R0 = t->p[PF_TERM_R0].value;
  double sig = t->p[PF_TERM_SIGMA0].value, z = t->p[PF_TERM_Z].value;
  double t_b = t->p[PF_TERM_T_B].value;
  struct fp_term *ft = &fp->term[i];
  ft->structured = 1;
  ft->q = t->p[PF_TERM_Q].value;
  ft->t_b = t_b;
  ft->T = d.front_s;
  ft->w = fmin(d.tau_per_s, fp->w_max);
  double amp_scale = d.u_A_m_s * exp(d.k * d.eta_b / d.eps_b);
  ft->A = t->p[PF_TERM_C].value * amp_scale;
  /* Eq. (58): u_b^2 = h P_ref sigma0 / (12 R0 gamma rho). */
  const struct pf_param *g = &t->p[PF_TERM_GAMMA];
  double ub_hi = sqrt(h * P_ref * sig / (12 * R0 * fmax(g->lo, 1e-300) * rho));
  double ub_lo = sqrt(h * P_ref * sig / (12 * R0 * g->hi * rho));
  const struct pf_param *c = &t->p[PF_TERM_C], *kap = &t->p[PF_TERM_KAPPA];
  /* The amplitude is searched as the term's peak flow (m/s), which keeps
   * it apart from the shape; |peak| <= A_PEAK_MAX. The bounds of c are
   * kept by the objective (c_inside), those of gamma and kappa by the
   * linear solve (solve_linear). */
  (void)c;
  double a_lo = -A_PEAK_MAX, a_hi = A_PEAK_MAX;
  double w_lo = fmax(omega_of_kappa(kap->lo, d.u_b_m_s, t_b, d.k, R0), W_MIN);
  double w_hi = fmin(omega_of_kappa(kap->hi, d.u_b_m_s, t_b, d.k, R0), fp->w_max);
  if (!(w_lo < fp->w_max)) {
    /* At the start's shape the lower bound of kappa is past the cap. It
     * was refused there, and a large u_c (an earlier stage's, with u_c
     * bounded at 1000 m/s: k = u_c/u_b >> 1) put it past the cap, so seeds
     * 2 and 4 of a radial fit exited 3 and seeds 1 and 3 did not. u_c and
     * P_ref are solved linearly and move with the seed; so the refusal is
     * decided at the lowest rate they allow: u_c at its smallest |u_c| in
     * its bounds, P_ref at its lower bound (u_b^2 is proportional to P_ref,
     * Eq. 58; w grows with u_b at u_c = 0), kappa at its lower bound, the
     * term's own gamma and t_b (the file's for a new term; an earlier
     * stage's term fitted with kappa inside its bounds passes). If that
     * rate is below the cap the box of w opens down to it, and the linear
     * solve keeps kappa inside its bounds through u_c (solve_linear). */
    const struct pf_param *pr = &s->p[PF_SITE_P_REF], *uc = &s->p[PF_SITE_U_C];
    double pr_lo = pr->is_free ? fmin(fmax(pr->lo, 0), P_ref) : P_ref;
    double uc_min = !uc->is_free ? uc->value : uc->lo <= 0 && uc->hi >= 0 ? 0
                    : fmin(fabs(uc->lo), fabs(uc->hi));
    double ub = d.u_b_m_s * sqrt(pr_lo / P_ref);
    double w_floor = fmax(omega_of_kappa(kap->lo, ub, t_b, uc_min / ub, R0), W_MIN);
    if (!(w_floor < fp->w_max))
      return pf_error_set(err, PF_ERR_INVALID, fp->p.file, kap->line,
                          "term %s: the bounds of kappa force an oscillation rate "
                          "eps_b/(2 t_b) >= %.4g rad/s, above the %.4g rad/s the data "
                          "can show (model-notes §4)", t->name, w_floor, fp->w_max);
    w_lo = w_floor;
  }
  st = add_coord(fp, FP_AMP, i, &t->p[PF_TERM_C], a_lo, a_hi, 0, err);
  if (st == PF_OK && t->p[PF_TERM_Q].is_free)
    st = add_coord(fp, FP_Q, i, &t->p[PF_TERM_Q], t->p[PF_TERM_Q].lo,
                   t->p[PF_TERM_Q].hi, 0, err);
  /* The envelope e^(-t/(2 t_b)) of Eq. (29) may not decay faster than the
   * oscillation may turn: 2 t_b >= 1/w_max, about 2.5 samples. A term with
   * t_b below a sample interval is a spike the samples cannot show (found
   * as a 1.4 mmHg excess on the dense grid with t_b = 5 ms at 125 Hz). */
  const struct pf_param *tb = &t->p[PF_TERM_T_B];
  double tb_lo = fmax(fmax(tb->lo, 1e-4), 0.5 / fp->w_max);
  if (st == PF_OK && tb->is_free && !(tb_lo < tb->hi))
    return pf_error_set(err, PF_ERR_INVALID, fp->p.file, tb->line,
                        "term %s: the bounds of t_b force an envelope decay faster than "
                        "the data can show (t_b < %.4g s; model-notes §4)", t->name, tb_lo);
  if (st == PF_OK && tb->is_free)
    st = add_coord(fp, FP_TB, i, &t->p[PF_TERM_T_B], tb_lo, tb->hi, 1, err);
  if (st == PF_OK)
    st = add_coord(fp, FP_FRONT, i, &t->p[PF_TERM_GAMMA], z / ub_hi, z / ub_lo, 1, err);
  if (st == PF_OK)
    st = add_coord(fp, FP_OMEGA, i, &t->p[PF_TERM_KAPPA], w_lo, w_hi, 1, err);
  return st;
}

/* The linear parameters: b1..b3, P_ref and u_c of every data site. */
static void add_linear(struct fit_problem *fp) {
  struct pf_params *p = &fp->p;
  const enum pf_sol_key bk[3] = {PF_SOL_B1, PF_SOL_B2, PF_SOL_B3};
  for (int i = 0; i < 3; i++) {
    struct pf_param *q = &p->sol.p[bk[i]];
    fp->lin[fp->n_lin++] = (struct fp_linear){(enum fl_kind)(FL_B1 + i), -1, q->is_free,
                                              q->is_free ? q->lo : -INFINITY,
                                              q->is_free ? q->hi : INFINITY, q->value, q, -1, 0, 0};
  }
  struct pf_param *pr = &p->site[fp->data[0].site].p[PF_SITE_P_REF];
  int pr_free = pr->is_free && fp->lin_eligible;
  fp->lin[fp->n_lin++] = (struct fp_linear){FL_PREF, -1, pr_free, pr->lo, pr->hi,
                                            pr->value, pr, -1, 0, 0};
  for (int d = 0; d < fp->n_data; d++) {
    struct pf_param *uc = &p->site[fp->data[d].site].p[PF_SITE_U_C];
    int f = uc->is_free && fp->lin_eligible;
    fp->lin[fp->n_lin++] = (struct fp_linear){FL_UC, d, f, uc->lo, uc->hi, uc->value, uc, -1, 0, 0};
  }
}

/* Nonlinear coordinates of the site and solitary parameters. */
static enum pf_status add_site_coords(struct fit_problem *fp, struct pf_error *err) {
  struct pf_params *p = &fp->p;
  enum pf_status st = PF_OK;
  for (int d = 0; d < fp->n_data && st == PF_OK; d++) {
    struct pf_site *s = &p->site[fp->data[d].site];
    for (int k = 0; k < PF_SITE_NKEYS && st == PF_OK; k++) {
      struct pf_param *q = &s->p[k];
      if (!q->is_free) continue;
      if ((k == PF_SITE_P_REF || k == PF_SITE_U_C) && fp->lin_eligible) continue;
      if (k == PF_SITE_P_REF && d > 0) continue; /* shared with data set 0 */
      st = add_coord(fp, FP_PAPER, -1, q, q->lo, q->hi, k != PF_SITE_U_C, err);
    }
  }
  const enum pf_sol_key nk[2] = {PF_SOL_T_S, PF_SOL_T0};
  for (int i = 0; i < 2 && st == PF_OK; i++) {
    struct pf_param *q = &p->sol.p[nk[i]];
    if (q->is_free) st = add_coord(fp, FP_PAPER, -1, q, fmax(q->lo, 1e-4), q->hi, 1, err);
  }
  return st;
}

/* Nonlinear coordinates of a term that is not structured: its own free
 * parameters, searched as they are. */
static enum pf_status add_paper_term(struct fit_problem *fp, int i,
                                     struct pf_error *err) {
  struct pf_term *t = &fp->p.term[fp->term_index[i]];
  int n;
  const struct pf_key_info *keys = pf_params_keys(PF_SEC_TERM, &n);
  enum pf_status st = PF_OK;
  for (int k = 0; k < n && st == PF_OK; k++) {
    struct pf_param *q = &t->p[k];
    if (q->is_free)
      st = add_coord(fp, FP_PAPER, i, q, q->lo, q->hi,
                     keys[k].has_min && keys[k].min_strict, err);
  }
  return st;
}

/* Allocates the arrays: flow per data set, Bessel cache per term, design. */
static enum pf_status alloc_arrays(struct fit_problem *fp) {
  size_t total = fp->n_rows * (1 + 3 + (size_t)fp->n_lin + 1 + 1 + (size_t)fp->n_coord + 2);
  for (int i = 0; i < fp->n_terms; i++) total += 7 * fp->data[fp->term[i].data].n;
  fp->block = calloc(total, sizeof(double));
  if (fp->block == NULL) return PF_ERR_NOMEM;
  double *q = fp->block;
  for (int d = 0; d < fp->n_data; d++) {
    fp->data[d].u = q;
    q += fp->data[d].n;
    fp->data[d].basis = q;
    q += 3 * fp->data[d].n;
    fp->data[d].basis_ts = fp->data[d].basis_t0 = NAN;
  }
  fp->design = q; /* n_lin columns and a scratch one */
  q += fp->n_rows * ((size_t)fp->n_lin + 1);
  fp->r_last = q;
  q += fp->n_rows;
  fp->jac = q; /* n_coord columns and two scratch ones */
  q += fp->n_rows * ((size_t)fp->n_coord + 2);
  for (int i = 0; i < fp->n_terms; i++) {
    size_t n = fp->data[fp->term[i].data].n;
    struct fp_term *t = &fp->term[i];
    for (int k = 0; k < 2; k++)
      for (int a = 0; a < 3; a++, q += n) t->slot[k][a] = q;
    t->g = q;
    t->g_slot = -1;
    q += n;
  }
  return PF_OK;
}

/* Data sets and the terms of their sites. */
static enum pf_status init_data(struct fit_problem *fp, const struct pf_fit_data *data,
                                int n_data, struct pf_error *err) {
  if (n_data < 1 || n_data > PF_FIT_MAX_DATA)
    return pf_error_set(err, PF_ERR_INVALID, fp->p.file, 0, "need 1 to %d data sets",
                        PF_FIT_MAX_DATA);
  for (int d = 0; d < n_data; d++) {
    int s = data[d].site;
    if (s < 0 || s >= fp->p.n_sites || data_of_site(fp, s) >= 0)
      return pf_error_set(err, PF_ERR_INVALID, fp->p.file, 0,
                          "data set %d names no site, or a site twice", d + 1);
    if (data[d].beat == NULL || data[d].beat->n < 8)
      return pf_error_set(err, PF_ERR_INVALID, fp->p.file, 0,
                          "site %s: fewer than 8 samples to fit", fp->p.site[s].name);
    struct fp_data *fd = &fp->data[fp->n_data++];
    fd->site = s;
    fd->n = data[d].beat->n;
    fd->row = fp->n_rows;
    fd->t_s = data[d].beat->t_s;
    fd->p_mmhg = data[d].beat->p_mmhg;
    fd->rho = fp->p.site[s].p[PF_SITE_RHO_B].value;
    double dt = (fd->t_s[fd->n - 1] - fd->t_s[0]) / (double)(fd->n - 1);
    fd->uniform = dt > 0;
    for (size_t j = 0; j < fd->n && fd->uniform; j++)
      fd->uniform = fabs(fd->t_s[j] - (fd->t_s[0] + (double)j * dt)) <= 1e-9 * dt;
    fp->n_rows += fd->n;
  }
  for (int t = 0; t < fp->p.n_terms; t++) {
    int d = data_of_site(fp, fp->p.term[t].site);
    if (d < 0) continue;
    fp->term_index[fp->n_terms] = t;
    fp->term[fp->n_terms++].data = d;
  }
  for (int d = 0; d < fp->n_data; d++) {
    int has = 0;
    for (int i = 0; i < fp->n_terms; i++) has |= fp->term[i].data == d;
    if (!has)
      return pf_error_set(err, PF_ERR_INVALID, fp->p.file, 0, "site %s has no [term]",
                          fp->p.site[fp->data[d].site].name);
  }
  return PF_OK;
}

enum pf_status pf_fp_init(struct fit_problem *fp, const struct pf_params *start,
                       const struct pf_fit_data *data, int n_data, double w_max,
                       struct pf_error *err) {
  memset(fp, 0, sizeof *fp);
  fp->p = *start;
  fp->w_max = w_max;
  enum pf_status st = init_data(fp, data, n_data, err);
  if (st != PF_OK) return st;
  fp->lin_eligible = 1;
  for (int i = 0; i < fp->n_terms; i++)
    fp->lin_eligible &= term_structurable(&fp->p.term[fp->term_index[i]]);
  for (int d = 0; d < fp->n_data; d++)
    fp->lin_eligible &= !fp->p.site[fp->data[d].site].p[PF_SITE_RHO_B].is_free;
  if (fp->lin_eligible)
    for (int i = 0; i < fp->n_terms && st == PF_OK; i++) st = add_structured(fp, i, err);
  else
    for (int i = 0; i < fp->n_terms && st == PF_OK; i++) st = add_paper_term(fp, i, err);
  if (st == PF_OK) st = add_site_coords(fp, err);
  if (st != PF_OK) return st;
  add_linear(fp);
  int n_free = fp->n_coord;
  for (int k = 0; k < fp->n_lin; k++) n_free += fp->lin[k].free;
  if (n_free == 0)
    return pf_error_set(err, PF_ERR_INVALID, fp->p.file, 0,
                        "no free parameter: mark some with 'fit LO HI'");
  /* Velocity rows after the pressure rows; their design rows stay zero. */
  if ((st = pf_fv_init(fp, data, n_data)) != PF_OK || (st = alloc_arrays(fp)) != PF_OK) {
    pf_fv_free(fp);
    return pf_error_set(err, st, fp->p.file, 0, "out of memory");
  }
  return PF_OK;
}

void pf_fp_free(struct fit_problem *fp) {
  free(fp->block);
  fp->block = NULL;
  pf_fv_free(fp);
}

/* fmin(fmax(y, 0), 1) without the two calls: a NaN goes to 0 as there. */
static double clamp_unit(double y) {
  y = y > 0.0 ? y : 0.0;
  return y < 1.0 ? y : 1.0;
}

double pf_fp_to_unit(const struct fit_problem *fp, int i, double x) {
  const struct fp_coord *c = &fp->coord[i];
  double y = c->log ? (log(x) - c->log_lo) / c->log_span : (x - c->lo) / (c->hi - c->lo);
  return clamp_unit(y);
}

double pf_fp_from_unit(const struct fit_problem *fp, int i, double y) {
  const struct fp_coord *c = &fp->coord[i];
  y = clamp_unit(y);
  return c->log ? exp(c->log_lo + y * c->log_span) : c->lo + y * (c->hi - c->lo);
}

/* Largest |g| of term i (after term_shape). */
static double shape_peak(const struct fit_problem *fp, int i) { return fp->term[i].g_peak; }

static enum pf_status term_shape(struct fit_problem *fp, int i);

void pf_fp_start_unit(struct fit_problem *fp, double *y) {
  for (int i = 0; i < fp->n_terms; i++)
    if (fp->term[i].structured)
      fp->term[i].a_peak = term_shape(fp, i) == PF_OK ? fp->term[i].A * shape_peak(fp, i) : 0;
  for (int i = 0; i < fp->n_coord; i++) {
    const struct fp_coord *c = &fp->coord[i];
    const struct fp_term *t = c->term >= 0 ? &fp->term[c->term] : NULL;
    double x = c->param->value;
    switch (c->kind) {
      case FP_AMP: x = t->a_peak; break;
      case FP_FRONT: x = t->T; break;
      case FP_OMEGA: x = t->w; break;
      default: break;
    }
    y[i] = pf_fp_to_unit(fp, i, x);
  }
}

/* Sets the coordinates into the shapes and the working parameters. */
static void apply_coords(struct fit_problem *fp, const double *y) {
  for (int i = 0; i < fp->n_coord; i++) {
    const struct fp_coord *c = &fp->coord[i];
    double x = pf_fp_from_unit(fp, i, y[i]);
    struct fp_term *t = c->term >= 0 ? &fp->term[c->term] : NULL;
    switch (c->kind) {
      case FP_AMP: t->a_peak = x; break;
      case FP_Q: t->q = x; c->param->value = x; break;
      case FP_TB: t->t_b = x; c->param->value = x; break;
      case FP_FRONT: t->T = x; break;
      case FP_OMEGA: t->w = x; break;
      case FP_PAPER: c->param->value = x; break;
    }
  }
  /* A joint fit shares P_ref (Eq. 21's P_ref with the solitary pulse). */
  for (int d = 1; d < fp->n_data; d++)
    fp->p.site[fp->data[d].site].p[PF_SITE_P_REF].value =
        fp->p.site[fp->data[0].site].p[PF_SITE_P_REF].value;
}

/* Shape of a term that is not structured, from its paper parameters. */
static enum pf_status derive_shape(struct fit_problem *fp, int i) {
  struct pf_term_derived d;
  enum pf_status st = pf_term_derive(&fp->p, fp->term_index[i], &d, NULL);
  if (st != PF_OK) return PF_ERR_DOMAIN;
  struct fp_term *t = &fp->term[i];
  const struct pf_term *pt = &fp->p.term[fp->term_index[i]];
  t->q = pt->p[PF_TERM_Q].value;
  t->t_b = pt->p[PF_TERM_T_B].value;
  t->T = d.front_s;
  t->w = d.tau_per_s;
  t->A = pt->p[PF_TERM_C].value * d.u_A_m_s * exp(d.k * d.eta_b / d.eps_b);
  if (t->w > fp->w_max || !isfinite(t->A)) return PF_ERR_DOMAIN;
  return PF_OK;
}

/* The cache slot of term i that holds its current (q, T, w), or -1. Two
 * slots: a finite-difference Jacobian moves one coordinate at a time, so
 * the base point stays cached while q, T or w is perturbed. */
static int cached_slot(const struct fp_term *t) {
  for (int s = 0; s < 2; s++)
    if (t->valid[s] && t->key[s][0] == t->q && t->key[s][1] == t->T && t->key[s][2] == t->w)
      return s;
  return -1;
}

/* Term i's shape g from its Bessel parts in slot k, and its peak; kept
 * while the slot, w and t_b are those it was formed from (a move of the
 * peak flow, P_s, or another term's shape leaves it as it is). */
static void shape_from_slot(struct fit_problem *fp, int i, int k) {
  struct fp_term *t = &fp->term[i];
  const struct fp_data *d = &fp->data[t->data];
  t->last = k;
  t->B0 = t->slot[k][0];
  t->B1 = t->slot[k][1];
  t->B2 = t->slot[k][2];
  if (t->g_slot == k && t->g_w == t->w && t->g_tb == t->t_b) return;
  /* Eq. (30) with the exponential of Eq. (29): eps_b = 2 w t_b. On a
   * uniform grid the envelope e^(-t/(2 t_b)) is a running product. */
  double inv_eps = 1.0 / (2.0 * t->w * t->t_b);
  double env = exp(-d->t_s[0] / (2.0 * t->t_b));
  double step = d->uniform ? exp(-(d->t_s[1] - d->t_s[0]) / (2.0 * t->t_b)) : 0.0;
  for (size_t j = 0; j < d->n; j++) {
    if (!d->uniform) env = exp(-d->t_s[j] / (2.0 * t->t_b));
    t->g[j] = env * (0.5 * (t->B0[j] - t->B2[j]) - inv_eps * t->B1[j]);
    env *= step;
  }
  double m = 0;
  for (size_t j = 0; j < d->n; j++) { /* fmax(m, |g|): a NaN is skipped */
    double a = fabs(t->g[j]);
    m = a > m ? a : m;
  }
  t->g_peak = m;
  t->g_slot = k;
  t->g_w = t->w;
  t->g_tb = t->t_b;
}

/* Slot k of term t is about to be refilled: nothing formed from it stays. */
static void slot_refill(struct fp_term *t, int k) {
  t->valid[k] = 0;
  if (t->g_slot == k) t->g_slot = -1;
}

/* Marks term i's slot k as holding its current (q, T, w). */
static void slot_filled(struct fp_term *t, int k) {
  t->key[k][0] = t->q;
  t->key[k][1] = t->T;
  t->key[k][2] = t->w;
  t->valid[k] = 1;
}

/* Fills the Bessel cache of term i if (q, T, w) changed, then its shape. */
static enum pf_status term_shape(struct fit_problem *fp, int i) {
  struct fp_term *t = &fp->term[i];
  const struct fp_data *d = &fp->data[t->data];
  int k = cached_slot(t);
  if (k < 0) {
    k = 1 - t->last;
    slot_refill(t, k);
    /* Eq. (24): tau_b = w t, eta_b = w T, along the (increasing) times. */
    if (pf_eigen_bessel3_grid(t->q, t->w, t->T, d->t_s, d->n, t->slot[k][0],
                              t->slot[k][1], t->slot[k][2]) != PF_OK)
      return PF_ERR_DOMAIN;
    slot_filled(t, k);
  }
  shape_from_slot(fp, i, k);
  return PF_OK;
}

/* term_shape of every term: the terms of a data set whose (q, T, w)
 * changed are filled PF_EIGEN_LANES at a time (pf_eigen_bessel3_grid_lanes:
 * the same values as one at a time, in less time). */
static enum pf_status all_shapes(struct fit_problem *fp) {
  int slot[PF_MAX_TERMS], fill[PF_MAX_TERMS]; /* fill: slot[i] is to be filled */
  for (int i = 0; i < fp->n_terms; i++) {
    struct fp_term *t = &fp->term[i];
    int k = cached_slot(t);
    fill[i] = k < 0;
    slot[i] = k < 0 ? 1 - t->last : k;
    if (fill[i]) slot_refill(t, slot[i]);
  }
  for (int d = 0; d < fp->n_data; d++) {
    const struct fp_data *fd = &fp->data[d];
    int i = 0;
    while (i < fp->n_terms) {
      int idx[PF_EIGEN_LANES], L = 0, ok[PF_EIGEN_LANES];
      double q[PF_EIGEN_LANES], w[PF_EIGEN_LANES], T[PF_EIGEN_LANES];
      double *b0[PF_EIGEN_LANES], *b1[PF_EIGEN_LANES], *b2[PF_EIGEN_LANES];
      for (; i < fp->n_terms && L < PF_EIGEN_LANES; i++) {
        struct fp_term *t = &fp->term[i];
        if (t->data != d || !fill[i]) continue;
        idx[L] = i;
        q[L] = t->q;
        w[L] = t->w;
        T[L] = t->T;
        b0[L] = t->slot[slot[i]][0];
        b1[L] = t->slot[slot[i]][1];
        b2[L] = t->slot[slot[i]][2];
        L++;
      }
      if (L == 0) break;
      enum pf_status st = pf_eigen_bessel3_grid_lanes(L, q, w, T, fd->t_s, fd->n, b0, b1, b2, ok);
      for (int l = 0; l < L; l++)
        if (ok[l]) slot_filled(&fp->term[idx[l]], slot[idx[l]]);
      if (st != PF_OK) return PF_ERR_DOMAIN;
    }
  }
  for (int i = 0; i < fp->n_terms; i++) shape_from_slot(fp, i, slot[i]);
  return PF_OK;
}

/* Design column of linear parameter k at row (data set d, sample j), mmHg
 * per SI unit of the parameter: Eq. (59) for b1..b3, Eq. (21) for P_ref
 * and u_c. */

/* column() for every sample of data set d at once, into out (n values). */
static void fill_column(const struct fit_problem *fp, const struct fp_linear *l, int d,
                        double *out) {
  const struct fp_data *fd = &fp->data[d];
  const double *src = NULL;
  double scale = 1.0 / MMHG;
  switch (l->kind) {
    case FL_B1: src = fd->basis; break;
    case FL_B2: src = fd->basis + fd->n; break;
    case FL_B3: src = fd->basis + 2 * fd->n; break;
    case FL_PREF: break;
    case FL_UC:
      src = l->data == d ? fd->u : NULL;
      scale = l->data == d ? fd->rho / MMHG : 0.0;
      break;
  }
  for (size_t j = 0; j < fd->n; j++) out[j] = src ? scale * src[j] : scale;
}

/* Eq. (59)'s basis functions at the data times, recomputed when t_s or
 * t0 moved. */
static void update_basis(struct fit_problem *fp) {
  double ts = fp->p.sol.p[PF_SOL_T_S].value, t0 = fp->p.sol.p[PF_SOL_T0].value;
  for (int d = 0; d < fp->n_data; d++) {
    struct fp_data *fd = &fp->data[d];
    if (fd->basis_ts == ts && fd->basis_t0 == t0) continue;
    for (size_t j = 0; j < fd->n; j++) {
      double t = fd->t_s[j], e = exp(-t / ts);
      fd->basis[j] = t / (t * t + t0 * t0);
      fd->basis[fd->n + j] = t * e;
      fd->basis[2 * fd->n + j] = t * t * e;
    }
    fd->basis_ts = ts;
    fd->basis_t0 = t0;
    fp->gram_valid = 0; /* normal_equations' basis block */
  }
}

/* Upper bound on u_c of data set d for which kappa stays real: Eq. (24)
 * needs eps_b^2 + 1 - k^2 > 0 for a real kappa, k = u_c/u_b. */
double pf_fp_u_c_cap(const struct fit_problem *fp, int d) {
  double cap = INFINITY;
  for (int i = 0; i < fp->n_terms; i++) {
    const struct fp_term *t = &fp->term[i];
    if (t->data != d || !t->structured) continue;
    double z = fp->p.term[fp->term_index[i]].p[PF_TERM_Z].value;
    double eps = 2.0 * t->w * t->t_b;
    cap = fmin(cap, 0.999 * (z / t->T) * sqrt(1.0 + eps * eps));
  }
  return cap;
}

/* The range of |u_c| of data set d that keeps every structured term's
 * kappa inside its bounds [kappa_lo, kappa_hi] at the current shapes
 * (issue 12: a value outside its bounds is never reported). Inverting
 * Eq. (24), kappa = R0/(2 u_b t_b) sqrt(eps_b^2 + 1 - u_c^2/u_b^2):
 *   kappa >= kappa_lo  <=>  u_c^2 <= u_b^2 (eps_b^2 + 1) - (2 u_b^2 t_b kappa_lo/R0)^2,
 *   kappa <= kappa_hi  <=>  u_c^2 >= u_b^2 (eps_b^2 + 1) - (2 u_b^2 t_b kappa_hi/R0)^2,
 * and the kappa-reality cap (pf_fp_u_c_cap). Returns 0 when no u_c
 * gives every term a kappa inside its bounds. */
int pf_fp_u_c_range(const struct fit_problem *fp, int d, double *floor_m_s, double *cap_m_s) {
  double lo = 0, hi = pf_fp_u_c_cap(fp, d);
  for (int i = 0; i < fp->n_terms; i++) {
    const struct fp_term *t = &fp->term[i];
    if (t->data != d || !t->structured) continue;
    const struct pf_term *pt = &fp->p.term[fp->term_index[i]];
    double z = pt->p[PF_TERM_Z].value, R0 = pt->p[PF_TERM_R0].value;
    const struct pf_param *kap = &pt->p[PF_TERM_KAPPA];
    double ub = z / t->T, eps = 2.0 * t->w * t->t_b, Q = ub * ub * (1.0 + eps * eps);
    double m_lo = 2.0 * ub * ub * t->t_b * kap->lo / R0, m_hi = 2.0 * ub * ub * t->t_b * kap->hi / R0;
    double top = Q - m_lo * m_lo, bottom = Q - m_hi * m_hi;
    if (!(top > 0)) return 0;
    hi = fmin(hi, sqrt(top));
    if (bottom > 0) lo = fmax(lo, sqrt(bottom));
  }
  *floor_m_s = lo;
  *cap_m_s = hi;
  return lo <= hi;
}

/* The range of P_ref that keeps every structured term's gamma inside its
 * bounds at the current front arrivals T: Eq. (58) with u_b = z/T gives
 * gamma = h P_ref sigma0 T^2 / (12 R0 rho z^2), linear in P_ref. A joint
 * fit shares P_ref, so every fitted term counts. */
static void p_ref_range(const struct fit_problem *fp, double *lo, double *hi) {
  *lo = -INFINITY;
  *hi = INFINITY;
  for (int i = 0; i < fp->n_terms; i++) {
    const struct fp_term *t = &fp->term[i];
    if (!t->structured) continue;
    const struct pf_term *pt = &fp->p.term[fp->term_index[i]];
    double rho = fp->data[t->data].rho, z = pt->p[PF_TERM_Z].value;
    double kg = pt->p[PF_TERM_H].value * pt->p[PF_TERM_SIGMA0].value * t->T * t->T /
                (12.0 * pt->p[PF_TERM_R0].value * rho * z * z);
    const struct pf_param *g = &pt->p[PF_TERM_GAMMA];
    *lo = fmax(*lo, g->lo / kg);
    *hi = fmin(*hi, g->hi / kg);
  }
}

/* 1 when x lies in [lo, hi] up to rounding. */
static int inside(double x, double lo, double hi) {
  double tol = 1e-12 * fmax(fabs(lo), fabs(hi));
  return x >= lo - tol && x <= hi + tol;
}

/* The normal equations of the linear parameters over all of them, free
 * or not: G = D^T D (n_lin x n_lin, row-major) and c = D^T y0, with D's
 * columns those of fill_column and y0 = P_data + rho u^2/2 (Eq. 21 less
 * its linear part). The block of b1..b3 and P_ref depends only on the
 * basis (t_s, t0) and is kept until the basis moves; the entries of u_c
 * and c are sums of a few products per sample, so no design column is
 * formed. */
static void normal_equations(struct fit_problem *fp, double *G, double *c) {
  int L = fp->n_lin;
  const double iM = 1.0 / MMHG;
  if (!fp->gram_valid) {
    /* S[a][b] = sum_j v_a v_b, v = (b1, b2, b3 basis, 1), each sum in a
     * register of its own (the same additions in the same order as a
     * loop over an array, which went through memory every sample). */
    double s00 = 0, s10 = 0, s11 = 0, s20 = 0, s21 = 0, s22 = 0, s30 = 0, s31 = 0, s32 = 0,
           s33 = 0;
    for (int d = 0; d < fp->n_data; d++) {
      const struct fp_data *fd = &fp->data[d];
      const double *p0 = fd->basis, *p1 = fd->basis + fd->n, *p2 = fd->basis + 2 * fd->n;
      for (size_t j = 0; j < fd->n; j++) {
        double v0 = p0[j], v1 = p1[j], v2 = p2[j];
        s00 += v0 * v0;
        s10 += v1 * v0;
        s11 += v1 * v1;
        s20 += v2 * v0;
        s21 += v2 * v1;
        s22 += v2 * v2;
        s30 += v0; /* 1.0 * v[b] */
        s31 += v1;
        s32 += v2;
        s33 += 1.0;
      }
    }
    const double S[4][4] = {{s00, 0, 0, 0}, {s10, s11, 0, 0}, {s20, s21, s22, 0}, {s30, s31, s32, s33}};
    for (int a = 0; a < 4; a++)
      for (int b = 0; b <= a; b++) fp->gram[a][b] = fp->gram[b][a] = S[a][b] * iM * iM;
    fp->gram_valid = 1;
  }
  memset(G, 0, sizeof(double) * (size_t)(L * L));
  memset(c, 0, sizeof(double) * (size_t)L);
  for (int a = 0; a < 4; a++)
    for (int b = 0; b < 4; b++) G[a * L + b] = fp->gram[a][b];
  for (int d = 0; d < fp->n_data; d++) {
    const struct fp_data *fd = &fp->data[d];
    const double *b0 = fd->basis, *b1 = fd->basis + fd->n, *b2 = fd->basis + 2 * fd->n;
    double su[4] = {0}, suu = 0, sy[4] = {0}, suy = 0;
    for (size_t j = 0; j < fd->n; j++) {
      double u = fd->u[j], y0 = fd->p_mmhg[j] + 0.5 * fd->rho * u * u * iM;
      su[0] += b0[j] * u;
      su[1] += b1[j] * u;
      su[2] += b2[j] * u;
      su[3] += u;
      suu += u * u;
      sy[0] += b0[j] * y0;
      sy[1] += b1[j] * y0;
      sy[2] += b2[j] * y0;
      sy[3] += y0;
      suy += u * y0;
    }
    for (int a = 0; a < 4; a++) c[a] += sy[a] * iM;
    int k = FL_UC + d; /* lin order: b1, b2, b3, P_ref, then u_c of each data set */
    double ku = fd->rho * iM;
    for (int a = 0; a < 4; a++) G[a * L + k] = G[k * L + a] = su[a] * iM * ku;
    G[k * L + k] = suu * ku * ku;
    c[k] = suy * ku;
  }
}

/* Held inside the bounds (fp->bounded), P_ref and u_c are solved inside
 * the ranges that keep the structured terms' gamma and kappa inside their
 * bounds (p_ref_range, pf_fp_u_c_range): the paper's parameters follow
 * their own bounds, so the point never maps a value past one (issue 12).
 * Narrows [*lo, *hi] of linear parameter l; PF_ERR_DOMAIN where no P_ref
 * or u_c does (or a fixed one lies outside). */
static enum pf_status bounded_range(const struct fit_problem *fp, const struct fp_linear *l,
                                    double *lo, double *hi) {
  if (l->kind == FL_PREF) {
    double pr_lo, pr_hi;
    p_ref_range(fp, &pr_lo, &pr_hi);
    if (!l->free) return inside(l->value, pr_lo, pr_hi) ? PF_OK : PF_ERR_DOMAIN;
    *lo = fmax(*lo, pr_lo);
    *hi = fmin(*hi, pr_hi);
    return *lo <= *hi ? PF_OK : PF_ERR_DOMAIN;
  }
  if (l->kind != FL_UC) return PF_OK;
  double fl, cap;
  if (!pf_fp_u_c_range(fp, l->data, &fl, &cap)) return PF_ERR_DOMAIN;
  if (!l->free) return inside(fabs(l->value), fl, cap) ? PF_OK : PF_ERR_DOMAIN;
  /* |u_c| in [fl, cap]: the positive piece, or the negative one when the
   * bounds allow only it or the last solve was there. */
  double a = *lo, b = *hi;
  int pos_ok = fmax(a, fl) <= fmin(b, cap), neg_ok = fmax(a, -cap) <= fmin(b, -fl);
  if (pos_ok && (!neg_ok || l->value >= 0)) {
    *lo = fmax(a, fl);
    *hi = fmin(b, cap);
  } else if (neg_ok) {
    *lo = fmax(a, -cap);
    *hi = fmin(b, -fl);
  } else {
    return PF_ERR_DOMAIN;
  }
  return PF_OK;
}

/* Variable projection: solves the free linear parameters (inside the
 * bounds of gamma and kappa when fp->bounded: bounded_range). */
static enum pf_status solve_linear(struct fit_problem *fp) {
  double lo[16], hi[16], z[16], G[16 * 16], c[16];
  int fr[16];
  for (int k = 0; k < fp->n_lin; k++) {
    struct fp_linear *l = &fp->lin[k];
    /* A u_c that must stay above the kappa-reality cap (fixed there, or a
     * lower bound above it) has no paper parameters at this point
     * (map_term): the point is infeasible, not capped to a u_c the
     * bounds forbid (issue 12: fixed or narrow u_c ended "no feasible
     * point was found"). */
    double cap = l->kind == FL_UC ? pf_fp_u_c_cap(fp, l->data) : INFINITY;
    l->col = -1;
    l->active = l->at_cap = 0;
    if (!l->free) l->value = l->param->value;
    if (l->kind == FL_UC && (l->free ? l->lo : l->value) > cap) return PF_ERR_DOMAIN;
    fr[k] = l->free;
    lo[k] = l->lo;
    hi[k] = l->kind == FL_UC ? fmin(l->hi, cap) : l->hi;
    z[k] = l->value;
    if (fp->bounded && bounded_range(fp, l, &lo[k], &hi[k]) != PF_OK) return PF_ERR_DOMAIN;
  }
  normal_equations(fp, G, c);
  if (pf_lsq_bounded_normal(G, c, fp->n_lin, fr, lo, hi, z) != PF_OK) return PF_ERR_DOMAIN;
  int m = 0;
  for (int k = 0; k < fp->n_lin; k++) {
    struct fp_linear *l = &fp->lin[k];
    if (!l->free) continue;
    l->value = z[k];
    l->col = m++; /* its column in fp->design when pf_fp_jacobian forms it */
    /* pf_lsq_bounded_normal holds a variable that left its box exactly at
     * the bound: that is how the Jacobian tells the active ones. */
    l->active = z[k] == lo[k] || z[k] == hi[k];
    l->at_cap = l->kind == FL_UC && z[k] == hi[k] && hi[k] < l->hi;
  }
  return PF_OK;
}

static enum pf_status residuals(struct fit_problem *fp, const double *y, double *r);
/* Within rounding of [lo, hi] (relative to the bound itself): 1e-9. */
#define SNAP_REL 1e-9
static int within(double v, const struct pf_param *q) {
  return v >= q->lo - SNAP_REL * fabs(q->lo) && v <= q->hi + SNAP_REL * fabs(q->hi);
}

/* A mapped value within rounding of its bounds is put on them: the
 * linear solve puts P_ref or u_c exactly where gamma or kappa reaches its
 * bound, and the mapping back may miss it by an ulp. */
static double snap(double v, const struct pf_param *q) {
  return !q->is_free ? v : v < q->lo && within(v, q) ? q->lo : v > q->hi && within(v, q) ? q->hi : v;
}

static enum pf_status map_term(const struct fit_problem *fp, int i, struct pf_params *out);

/* The c of structured term i at the current point (after the linear
 * solve): c = A / (u_A e^(k eta_b/eps_b)) (Eq. 38), which depends on u_c
 * and P_ref through kappa and gamma. The term, its site's P_ref and u_c
 * are mapped in place in fp->p and restored. NaN where no real c exists. */
static double term_c(struct fit_problem *fp, int i) {
  struct pf_term *pt = &fp->p.term[fp->term_index[i]];
  struct pf_site *s = &fp->p.site[pt->site];
  double keep_t[PF_TERM_NKEYS], keep_pr = s->p[PF_SITE_P_REF].value, keep_uc = s->p[PF_SITE_U_C].value;
  for (int k = 0; k < PF_TERM_NKEYS; k++) keep_t[k] = pt->p[k].value;
  for (int k = 0; k < fp->n_lin; k++) {
    const struct fp_linear *l = &fp->lin[k];
    if (l->kind == FL_PREF) s->p[PF_SITE_P_REF].value = l->value;
    if (l->kind == FL_UC && l->data == fp->term[i].data) s->p[PF_SITE_U_C].value = l->value;
  }
  double c = map_term(fp, i, &fp->p) == PF_OK ? pt->p[PF_TERM_C].value : NAN;
  for (int k = 0; k < PF_TERM_NKEYS; k++) pt->p[k].value = keep_t[k];
  s->p[PF_SITE_P_REF].value = keep_pr;
  s->p[PF_SITE_U_C].value = keep_uc;
  return c;
}

static int c_inside(struct fit_problem *fp, int i) {
  double c = term_c(fp, i);
  return isfinite(c) && within(c, &fp->p.term[fp->term_index[i]].p[PF_TERM_C]);
}

/* The flow pulse of every data set from the terms' amplitudes A and shapes g. */
static void sum_flow(struct fit_problem *fp) {
  for (int d = 0; d < fp->n_data; d++) {
    struct fp_data *fd = &fp->data[d];
    for (size_t j = 0; j < fd->n; j++) {
      double u = 0;
      for (int i = 0; i < fp->n_terms; i++)
        if (fp->term[i].data == d) u += fp->term[i].A * fp->term[i].g[j];
      fd->u[j] = u;
    }
  }
}

/* Held inside the bounds (fp->bounded), a term whose c would leave its
 * bounds has its amplitude A scaled back to the bound: c is proportional
 * to A at a given u_c and P_ref, but those are solved from the flow, so
 * the flow and the linear solve are redone, up to C_ROUNDS times, until
 * every c is inside (within SNAP_REL). The peak-flow coordinate past that
 * point is flat, as a coordinate past its box is. Returns PF_ERR_DOMAIN
 * when it does not settle. */
#define C_ROUNDS 6
static enum pf_status hold_c(struct fit_problem *fp) {
  for (int round = 0; round < C_ROUNDS; round++) {
    int moved = 0;
    for (int i = 0; i < fp->n_terms; i++) {
      if (!fp->term[i].structured) continue;
      const struct pf_param *cp = &fp->p.term[fp->term_index[i]].p[PF_TERM_C];
      double c = term_c(fp, i);
      if (!isfinite(c)) return PF_ERR_DOMAIN;
      if (within(c, cp)) continue;
      double target = c < cp->lo ? cp->lo : cp->hi;
      fp->term[i].A *= target / c;
      moved = 1;
    }
    if (!moved) return PF_OK;
    sum_flow(fp);
    if (solve_linear(fp) != PF_OK) return PF_ERR_DOMAIN;
  }
  for (int i = 0; i < fp->n_terms; i++)
    if (fp->term[i].structured && !c_inside(fp, i)) return PF_ERR_DOMAIN;
  return PF_OK;
}

enum pf_status pf_fp_residuals(struct fit_problem *fp, const double *y, double *r) {
  enum pf_status st = residuals(fp, y, r);
  memcpy(fp->last_y, y, sizeof(double) * (size_t)fp->n_coord);
  fp->last_ok = st == PF_OK;
  if (st == PF_OK && r != fp->r_last) memcpy(fp->r_last, r, sizeof(double) * fp->n_rows);
  return st;
}

static enum pf_status residuals(struct fit_problem *fp, const double *y, double *r) {
  fp->evals++;
  apply_coords(fp, y);
  for (int i = 0; i < fp->n_terms; i++)
    if (!fp->term[i].structured && derive_shape(fp, i) != PF_OK) return PF_ERR_DOMAIN;
  if (all_shapes(fp) != PF_OK) return PF_ERR_DOMAIN;
  for (int i = 0; i < fp->n_terms; i++)
    if (fp->term[i].structured) {
      double gm = shape_peak(fp, i);
      fp->term[i].A = gm > 0 ? fp->term[i].a_peak / gm : 0.0;
    }
  sum_flow(fp);
  update_basis(fp);
  if (solve_linear(fp) != PF_OK) return PF_ERR_DOMAIN;
  if (fp->bounded && hold_c(fp) != PF_OK) return PF_ERR_DOMAIN;
  for (int d = 0; d < fp->n_data; d++) {
    const struct fp_data *fd = &fp->data[d];
    /* Eq. (21) with Eq. (59): the columns of fill_column, summed in place. */
    double *rr = r + fd->row, x1 = fp->lin[FL_B1].value, x2 = fp->lin[FL_B2].value;
    double x3 = fp->lin[FL_B3].value, xp = fp->lin[FL_PREF].value;
    double xu = fp->lin[FL_UC + d].value, k = fd->rho;
    const double *b0 = fd->basis, *b1 = fd->basis + fd->n, *b2 = fd->basis + 2 * fd->n;
    for (size_t j = 0; j < fd->n; j++) {
      double u = fd->u[j];
      rr[j] = (x1 * b0[j] + x2 * b1[j] + x3 * b2[j] + xp + k * u * (xu - 0.5 * u)) / MMHG -
              fd->p_mmhg[j];
      if (!isfinite(rr[j])) return PF_ERR_DOMAIN;
    }
  }
  return pf_fv_residuals(fp, r);
}


/* ---- The Jacobian of the residuals (pf_fp_jacobian) ---- */

/* d x / d y of coordinate i at unit point y (pf_fp_from_unit's slope). */
static double unit_slope(const struct fit_problem *fp, int i, double y) {
  const struct fp_coord *c = &fp->coord[i];
  return c->log ? pf_fp_from_unit(fp, i, y) * (log(c->hi) - log(c->lo)) : c->hi - c->lo;
}

/* The sample of term i's largest |g| (the first, as shape_peak). */
static size_t shape_peak_at(const struct fit_problem *fp, int i) {
  const struct fp_term *t = &fp->term[i];
  size_t at = 0;
  for (size_t j = 1; j < fp->data[t->data].n; j++)
    if (fabs(t->g[j]) > fabs(t->g[at])) at = j;
  return at;
}

/* d g / d x of structured term i's shape g (term_shape) for x = t_b, T or
 * w (kind), into dg. With B_nu = r^(nu/2) J_nu(s), s = w sqrt(t^2 - T^2),
 * r = (t - T)/(t + T) (Eqs. 24, 29), J_nu' = (nu/s) J_nu - J_{nu+1} gives
 *   dB_nu/dw = (nu/w) B_nu - (t + T) B_{nu+1},
 *   dB_nu/dT = (eta B_{nu+1} - nu B_nu)/(t - T),
 * and B_{q+2} = (2(q+1)/(tau+eta)) B_{q+1} - ((tau-eta)/(tau+eta)) B_q is
 * the recurrence J_{nu+1} = (2 nu/s) J_nu - J_{nu-1}. Then Eq. (30):
 * g = e^(-t/(2 t_b)) [(B_{q-1} - B_{q+1})/2 - B_q/(2 w t_b)]. */
static void shape_derivative(const struct fit_problem *fp, int i, enum fp_kind kind,
                             double *dg) {
  const struct fp_term *t = &fp->term[i];
  const struct fp_data *d = &fp->data[t->data];
  double q = t->q, w = t->w, T = t->T, tb = t->t_b, inv_eps = 1.0 / (2.0 * w * tb);
  /* The envelope as term_shape forms it (a running product on a uniform grid). */
  double env = exp(-d->t_s[0] / (2.0 * tb)), step = d->uniform ? exp(-(d->t_s[1] - d->t_s[0]) / (2.0 * tb)) : 0.0;
  for (size_t j = 0; j < d->n; j++, env *= step) {
    double tt = d->t_s[j];
    if (!d->uniform) env = exp(-tt / (2.0 * tb));
    if (!(tt > T)) { dg[j] = 0.0; continue; } /* before the front: g = 0 */
    double b0 = t->B0[j], b1 = t->B1[j], b2 = t->B2[j];
    if (kind == FP_TB) {
      dg[j] = t->g[j] * tt / (2.0 * tb * tb) + env * b1 * inv_eps / tb;
      continue;
    }
    double sum = w * (tt + T), dif = w * (tt - T);
    double b3 = (2.0 * (q + 1.0) / sum) * b2 - (dif / sum) * b1;
    double d0, d1, d2;
    if (kind == FP_OMEGA) {
      d0 = ((q - 1.0) / w) * b0 - (tt + T) * b1;
      d1 = (q / w) * b1 - (tt + T) * b2;
      d2 = ((q + 1.0) / w) * b2 - (tt + T) * b3;
      dg[j] = env * (0.5 * (d0 - d2) - inv_eps * d1 + inv_eps * b1 / w);
    } else { /* FP_FRONT */
      double eta = w * T, dt = tt - T;
      d0 = (eta * b1 - (q - 1.0) * b0) / dt;
      d1 = (eta * b2 - q * b1) / dt;
      d2 = (eta * b3 - (q + 1.0) * b2) / dt;
      dg[j] = env * (0.5 * (d0 - d2) - inv_eps * d1);
    }
  }
}

/* The linear parameter of kind k (data set d for FL_UC), or NULL. */
static const struct fp_linear *linear_of(const struct fit_problem *fp, enum fl_kind k, int d) {
  for (int a = 0; a < fp->n_lin; a++)
    if (fp->lin[a].kind == k && (k != FL_UC || fp->lin[a].data == d)) return &fp->lin[a];
  return NULL;
}

/* The term that sets data set d's kappa-reality cap (pf_fp_u_c_cap). */
static int cap_term(const struct fit_problem *fp, int d) {
  double cap = INFINITY;
  int at = -1;
  for (int i = 0; i < fp->n_terms; i++) {
    const struct fp_term *t = &fp->term[i];
    if (t->data != d || !t->structured) continue;
    double z = fp->p.term[fp->term_index[i]].p[PF_TERM_Z].value, eps = 2.0 * t->w * t->t_b;
    double c = 0.999 * (z / t->T) * sqrt(1.0 + eps * eps);
    if (c < cap) { cap = c; at = i; }
  }
  return at;
}

/* Column i (coordinate of a structured term) of the direct derivative
 * e = sum_k x_k dD_k/dx - d(rho u^2/2)/dx at the solved x (into e, all
 * rows), and the derivative of the free design columns against the
 * residuals, C[a] = (dD_a/dx)^T r (the Golub-Pereyra term). du: scratch. */
static void term_direct(const struct fit_problem *fp, const struct fp_coord *c, double *e,
                        double *C, double *du) {
  const struct fp_term *t = &fp->term[c->term];
  const struct fp_data *d = &fp->data[t->data];
  size_t n = d->n;
  double gm = fabs(t->g[shape_peak_at(fp, c->term)]);
  if (c->kind == FP_AMP) {
    for (size_t j = 0; j < n; j++) du[j] = gm > 0 ? t->g[j] / gm : 0.0;
  } else {
    /* u_i = a g / max|g|: the peak's own derivative enters (Eq. 60 with
     * the amplitude as the peak flow coordinate). */
    size_t at = shape_peak_at(fp, c->term);
    shape_derivative(fp, c->term, c->kind, du);
    double rel = t->g[at] != 0.0 ? du[at] / t->g[at] : 0.0;
    for (size_t j = 0; j < n; j++) du[j] = t->A * (du[j] - t->g[j] * rel);
  }
  memset(e, 0, sizeof(double) * fp->n_rows);
  const struct fp_linear *uc = linear_of(fp, FL_UC, t->data);
  double k = d->rho / MMHG, ucv = uc ? uc->value : 0.0;
  const double *r = fp->r_last + d->row;
  double *ed = e + d->row, cr = 0.0;
  for (size_t j = 0; j < n; j++) {
    ed[j] = k * (ucv - d->u[j]) * du[j]; /* Eq. (21): rho u_c u - rho u^2/2 */
    cr += k * du[j] * r[j];
  }
  if (uc && uc->col >= 0 && !uc->active) C[uc->col] = cr;
  if (uc && uc->at_cap && cap_term(fp, t->data) == c->term && c->kind != FP_AMP) {
    /* u_c held at the cap 0.999 (z/T) sqrt(1 + eps^2), eps = 2 w t_b, moves with it. */
    double eps = 2.0 * t->w * t->t_b, f = eps / (1.0 + eps * eps), dcap;
    if (c->kind == FP_FRONT) dcap = -uc->value / t->T;
    else if (c->kind == FP_OMEGA) dcap = uc->value * f * 2.0 * t->t_b;
    else if (c->kind == FP_TB) dcap = uc->value * f * 2.0 * t->w;
    else dcap = 0.0;
    for (size_t j = 0; j < n; j++) ed[j] += dcap * k * d->u[j];
  }
}

/* The same for t_s or t0 of Eq. (59) (which = 0 or 1). */
static void basis_direct(const struct fit_problem *fp, int which, double *e, double *C) {
  double ts = fp->p.sol.p[PF_SOL_T_S].value, t0 = fp->p.sol.p[PF_SOL_T0].value;
  const struct fp_linear *b[3];
  for (int k = 0; k < 3; k++) b[k] = linear_of(fp, (enum fl_kind)(FL_B1 + k), -1);
  double cr[3] = {0, 0, 0};
  for (int dd = 0; dd < fp->n_data; dd++) {
    const struct fp_data *d = &fp->data[dd];
    for (size_t j = 0; j < d->n; j++) {
      double tt = d->t_s[j], db[3] = {0, 0, 0};
      if (which == 0) { /* d/dt_s of t e^(-t/t_s), t^2 e^(-t/t_s) */
        double f = tt / (ts * ts) * exp(-tt / ts);
        db[1] = tt * f;
        db[2] = tt * tt * f;
      } else { /* d/dt0 of t/(t^2 + t0^2) */
        double q = tt * tt + t0 * t0;
        db[0] = -2.0 * tt * t0 / (q * q);
      }
      double v = 0.0;
      for (int k = 0; k < 3; k++) {
        v += b[k]->value * db[k] / MMHG;
        cr[k] += db[k] / MMHG * fp->r_last[d->row + j];
      }
      e[d->row + j] = v;
    }
  }
  for (int k = 0; k < 3; k++)
    if (b[k]->col >= 0 && !b[k]->active) C[b[k]->col] = cr[k];
}

/* 1 when coordinate i has an analytic column. */
static int analytic_coord(const struct fit_problem *fp, int i) {
  const struct fp_coord *c = &fp->coord[i];
  /* Velocity rows (fit_velocity.c) sit at their own times: no formula
   * here, every column by differences. */
  if (!fp->lin_eligible || fp->vel != NULL) return 0;
  /* Held inside the bounds, the linear parameters' boxes move with the
   * shape and c may hold a term's amplitude: every column by differences. */
  if (fp->bounded) return 0;
  if (c->kind == FP_AMP || c->kind == FP_TB || c->kind == FP_FRONT || c->kind == FP_OMEGA)
    return 1;
  return c->kind == FP_PAPER &&
         (c->param == &fp->p.sol.p[PF_SOL_T_S] || c->param == &fp->p.sol.p[PF_SOL_T0]);
}

/* A one-sided difference of the residuals in coordinate i into col. */
static enum pf_status difference_column(struct fit_problem *fp, const double *y, int i,
                                        double *col) {
  double y2[PF_FIT_MAX_FREE], *r2 = fp->jac + (size_t)(fp->n_coord + 1) * fp->n_rows;
  memcpy(y2, y, sizeof(double) * (size_t)fp->n_coord);
  /* 1e-6 of the unit range (q: about 2e-5): the Bessel grid's rounding
   * (~1e-12) would dominate GSL's step 1e-7 |y|. */
  double h = 1e-6;
  if (y[i] + h > 1.0) h = -h; /* stay in the unit box */
  y2[i] = y[i] + h;
  fp->last_ok = 0; /* the state moves off y */
  if (residuals(fp, y2, r2) != PF_OK) {
    h = -h;
    y2[i] = y[i] + h;
    if (residuals(fp, y2, r2) != PF_OK) return PF_ERR_DOMAIN;
  }
  for (size_t j = 0; j < fp->n_rows; j++) col[j] = (r2[j] - fp->r_last[j]) / h;
  return PF_OK;
}

enum pf_status pf_fp_jacobian(struct fit_problem *fp, const double *y, double *J) {
  size_t n = fp->n_rows, p = (size_t)fp->n_coord;
  if (!fp->last_ok || memcmp(fp->last_y, y, sizeof(double) * p) != 0) {
    if (pf_fp_residuals(fp, y, fp->r_last) != PF_OK) return PF_ERR_DOMAIN;
  }
  fp->evals++; /* the analytic columns cost about one evaluation */
  for (int k = 0; k < fp->n_lin; k++) /* the free columns, D_f of pf_lsq_vp_project */
    if (fp->lin[k].col >= 0)
      for (int d = 0; d < fp->n_data; d++)
        fill_column(fp, &fp->lin[k], d,
                    fp->design + (size_t)fp->lin[k].col * fp->n_rows + fp->data[d].row);
  double C[PF_FIT_MAX_FREE * 16] = {0};
  int use[16] = {0}, m = 0, na = 0, map[PF_FIT_MAX_FREE];
  for (int k = 0; k < fp->n_lin; k++)
    if (fp->lin[k].col >= 0) {
      use[fp->lin[k].col] = !fp->lin[k].active;
      m = fp->lin[k].col + 1 > m ? fp->lin[k].col + 1 : m;
    }
  /* Analytic columns first (they read the state at y), packed. */
  double *du = fp->jac + p * n; /* scratch column */
  for (int i = 0; i < fp->n_coord; i++) {
    if (!analytic_coord(fp, i)) continue;
    const struct fp_coord *c = &fp->coord[i];
    double *e = fp->jac + (size_t)na * n, *Ci = C + (size_t)na * 16;
    if (c->kind == FP_PAPER) basis_direct(fp, c->param == &fp->p.sol.p[PF_SOL_T_S] ? 0 : 1, e, Ci);
    else term_direct(fp, c, e, Ci, du);
    map[na++] = i;
  }
  if (na > 0 && pf_lsq_vp_project(fp->design, n, m, use, fp->jac, na, C, 16) != PF_OK)
    return PF_ERR_DOMAIN;
  for (int a = 0; a < na; a++) {
    double s = unit_slope(fp, map[a], y[map[a]]);
    const double *e = fp->jac + (size_t)a * n;
    for (size_t j = 0; j < n; j++) J[j * p + (size_t)map[a]] = e[j] * s;
  }
  /* Then the differences (q, and coordinates without a formula). */
  for (int i = 0; i < fp->n_coord; i++) {
    if (analytic_coord(fp, i)) continue;
    if (difference_column(fp, y, i, du) != PF_OK) return PF_ERR_DOMAIN;
    for (size_t j = 0; j < n; j++) J[j * p + (size_t)i] = du[j];
  }
  for (size_t j = 0; j < n * p; j++)
    if (!isfinite(J[j])) return PF_ERR_DOMAIN;
  return PF_OK;
}

/* Paper parameters c, gamma, kappa of structured term i (Eqs. 24, 38, 58). */
static enum pf_status map_term(const struct fit_problem *fp, int i,
                               struct pf_params *out) {
  const struct fp_term *t = &fp->term[i];
  struct pf_term *pt = &out->term[fp->term_index[i]];
  const struct pf_site *s = &out->site[pt->site];
  double rho = s->p[PF_SITE_RHO_B].value, P_ref = s->p[PF_SITE_P_REF].value;
  double u_c = s->p[PF_SITE_U_C].value, z = pt->p[PF_TERM_Z].value;
  double R0 = pt->p[PF_TERM_R0].value, h = pt->p[PF_TERM_H].value;
  double u_b = z / t->T, eps = 2.0 * t->w * t->t_b, k = u_c / u_b;
  double kk = eps * eps + 1.0 - k * k;
  if (!(kk > 0)) return PF_ERR_DOMAIN;
  pt->p[PF_TERM_Q].value = t->q;
  pt->p[PF_TERM_T_B].value = t->t_b;
  pt->p[PF_TERM_GAMMA].value =
      snap(h * P_ref * pt->p[PF_TERM_SIGMA0].value / (12.0 * R0 * rho * u_b * u_b),
           &pt->p[PF_TERM_GAMMA]);
  pt->p[PF_TERM_KAPPA].value = snap(R0 / (2.0 * u_b * t->t_b) * sqrt(kk), &pt->p[PF_TERM_KAPPA]);
  pt->p[PF_TERM_C].value = 1.0;
  struct pf_term_derived d;
  if (pf_term_derive(out, fp->term_index[i], &d, NULL) != PF_OK) return PF_ERR_DOMAIN;
  pt->p[PF_TERM_C].value = snap(t->A / (d.u_A_m_s * exp(d.k * d.eta_b / d.eps_b)), &pt->p[PF_TERM_C]);
  return isfinite(pt->p[PF_TERM_C].value) ? PF_OK : PF_ERR_DOMAIN;
}

enum pf_status pf_fp_write_params(struct fit_problem *fp, struct pf_params *out) {
  *out = fp->p;
  for (int k = 0; k < fp->n_lin; k++) {
    const struct fp_linear *l = &fp->lin[k];
    if (!l->free) continue;
    if (l->kind == FL_PREF) {
      for (int d = 0; d < fp->n_data; d++)
        out->site[fp->data[d].site].p[PF_SITE_P_REF].value = l->value;
    } else if (l->kind == FL_UC) {
      out->site[fp->data[l->data].site].p[PF_SITE_U_C].value = l->value;
    } else {
      out->sol.p[PF_SOL_B1 + (l->kind - FL_B1)].value = l->value;
    }
  }
  for (int i = 0; i < fp->n_terms; i++)
    if (fp->term[i].structured && map_term(fp, i, out) != PF_OK) return PF_ERR_DOMAIN;
  return PF_OK;
}

int pf_fp_mapped_inside(struct fit_problem *fp) {
  double pr_lo, pr_hi;
  p_ref_range(fp, &pr_lo, &pr_hi);
  for (int k = 0; k < fp->n_lin; k++) {
    const struct fp_linear *l = &fp->lin[k];
    double fl, cap;
    if (l->kind == FL_PREF && !inside(l->value, pr_lo, pr_hi)) return 0;
    if (l->kind == FL_UC &&
        (!pf_fp_u_c_range(fp, l->data, &fl, &cap) || !inside(fabs(l->value), fl, cap)))
      return 0;
  }
  for (int i = 0; i < fp->n_terms; i++)
    if (fp->term[i].structured && !c_inside(fp, i)) return 0;
  return 1;
}
