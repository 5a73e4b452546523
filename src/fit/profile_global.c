/* profile_global.c: the global profile likelihood of u_c (profile_global.h).
 *
 * Raue et al. 2009 (Bioinformatics 25:1923), as PESTO and Data2Dynamics do
 * it: u_c of one site is held at a value v, every other free parameter is
 * re-fitted, and the lowest sum of squares found there is the profile
 * PL(v). The values are a grid across u_c's whole bounds (uniform in
 * asinh(v/s), finer near 0 where relative widths are judged), refined by
 * bisection where PL crosses the threshold. Each point is re-fitted from
 * its neighbours' optima (warm starts, which carry a basin along the
 * curve) and from fresh random starts (which find the basins the
 * neighbours are not in); two sweeps along the curve, up and down, then
 * pass every point's optimum to its neighbours. PL is the lower envelope
 * over all of them.
 *
 * Held at v, u_c must stay below the cap that keeps each term's kappa real
 * (Eq. 24; fp_u_c_cap): the front arrival T of each of the site's terms is
 * projected onto T <= 0.998 z sqrt(1 + eps_b^2)/v before the residuals, so
 * every point the optimisers try is a real model, and a v no shape can
 * reach is infeasible (PL = +inf, outside the set). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fit/lsq.h"
#include "fit/optim.h"
#include "fit/profile_global.h"
#include "base/util.h"

#define GRID_POINTS 17     /* grid across the bounds, both bounds included */
#define GRID_SCALE 0.02    /* asinh scale s = GRID_SCALE * max(|lo|, |hi|) */
#define POINT_ITER 25      /* LM iterations of a warm start */
#define FRESH_STARTS 2     /* fresh starts per grid point (local NLopt run + LM) */
#define FRESH_SCREEN 48    /* random points screened per fresh start */
#define REFINE_ROUNDS 4    /* bisections of each threshold crossing */
#define REFINE_REL 0.01    /* stop bisecting below this width (of s + |v|) */
#define N_LIB 8            /* distinct optima kept and screened at every grid point */
#define N_POLISH 2         /* best screened starts polished at a grid point */

/* One profile point. */
struct ppt {
  double u;                     /* u_c held, m/s */
  double f;                     /* lowest sum of squares found (1e30: infeasible) */
  double y[PF_FIT_MAX_FREE];    /* its unit coordinates */
};

/* The profile's working state. */
struct pg {
  struct fit_problem *fp;
  struct fp_linear *l;          /* the profiled u_c */
  int d;                        /* its data set */
  int n;                        /* coordinates */
  double v;                     /* u_c held now */
  double *r;                    /* residual scratch */
  int front[PF_MAX_TERMS], omega[PF_MAX_TERMS], tb[PF_MAX_TERMS]; /* coordinate per term, -1 */
  struct pf_rng rng;            /* the seeded generator (util.h) */
  int nomem;                    /* 1 once an allocation failed */
  struct ppt lib[N_LIB];        /* distinct good optima met so far */
  int n_lib;
};

/* Moves y's front arrivals of the profiled site's terms inside the cap
 * for u_c = G->v (see the head of the file). */
static void project(const struct pg *G, double *y) {
  const struct fit_problem *fp = G->fp;
  if (!(G->v > 0)) return;
  for (int i = 0; i < fp->n_terms; i++) {
    if (G->front[i] < 0) continue;
    double w = G->omega[i] >= 0 ? pf_fp_from_unit(fp, G->omega[i], y[G->omega[i]]) : fp->term[i].w;
    double tb = G->tb[i] >= 0 ? pf_fp_from_unit(fp, G->tb[i], y[G->tb[i]]) : fp->term[i].t_b;
    double eps = 2.0 * w * tb, z = fp->p.term[fp->term_index[i]].p[PF_TERM_Z].value;
    double t_cap = 0.998 * z * sqrt(1.0 + eps * eps) / G->v;
    int k = G->front[i];
    if (pf_fp_from_unit(fp, k, y[k]) > t_cap) y[k] = pf_fp_to_unit(fp, k, t_cap);
  }
}

/* Residuals at unit point y with u_c held at G->v; -1 where no real model
 * exists there. */
static int residuals(struct pg *G, const double *y_in, double *r) {
  double y[PF_FIT_MAX_FREE];
  for (int i = 0; i < G->n; i++) y[i] = fmin(fmax(y_in[i], 0.0), 1.0);
  project(G, y);
  G->l->param->value = G->v;
  if (pf_fp_residuals(G->fp, y, r) != PF_OK) return -1;
  return G->v < pf_fp_u_c_cap(G->fp, G->d) ? 0 : -1;
}

static double ssr(const double *y, void *user) {
  struct pg *G = user;
  if (residuals(G, y, G->r) != 0) return 1e30;
  double s = 0;
  for (size_t i = 0; i < G->fp->n_rows; i++) s += G->r[i] * G->r[i];
  return s;
}

static int lm_fn(const double *v, double *r, void *user) { return residuals(user, v, r); }

/* A short LM run from y (updated to its clamped, projected end); returns
 * the sum of squares there. */
static double polish(struct pg *G, double *y, int iters) {
  double v[PF_FIT_MAX_FREE];
  memcpy(v, y, sizeof(double) * (size_t)G->n);
  double f0 = ssr(y, G);
  if (G->n == 0 || !(f0 < 1e29)) return f0;
  int it = 0;
  char why[64];
  enum pf_status st = pf_lsq_lm(lm_fn, G, G->fp->n_rows, (size_t)G->n, v, iters, 1e-7, 1e-4, &it,
                                why, sizeof why);
  if (st == PF_ERR_NOMEM) G->nomem = 1;
  if (st != PF_OK && st != PF_ERR_NOCONV) return f0;
  for (int i = 0; i < G->n; i++) v[i] = fmin(fmax(v[i], 0.0), 1.0);
  project(G, v);
  double f = ssr(v, G);
  if (!(f < f0)) return f0;
  memcpy(y, v, sizeof(double) * (size_t)G->n);
  return f;
}

/* A random unit point: uniform, peak flows log-uniform in 0.03..3 m/s
 * with either sign (as the fit's own random starts). */
static void random_point(struct pg *G, double *y) {
  const struct fit_problem *fp = G->fp;
  for (int i = 0; i < G->n; i++) {
    const struct fp_coord *c = &fp->coord[i];
    if (c->kind == FP_AMP) {
      double mag = 3.0 * pow(10.0, -2.0 * pf_rng_uniform(&G->rng));
      double a = pf_rng_uniform(&G->rng) < 0.5 ? -mag : mag;
      y[i] = pf_fp_to_unit(fp, i, fmin(fmax(a, c->lo), c->hi));
    } else {
      y[i] = pf_rng_uniform(&G->rng);
    }
  }
  project(G, y);
}

/* Keeps y (sum of squares f) among the distinct optima tried everywhere. */
static void remember(struct pg *G, const double *y, double f) {
  if (!(f < 1e29)) return;
  for (int k = 0; k < G->n_lib; k++) {
    double dmax = 0;
    for (int i = 0; i < G->n; i++) dmax = fmax(dmax, fabs(y[i] - G->lib[k].y[i]));
    if (dmax < 0.02) {
      if (f < G->lib[k].f) {
        G->lib[k].f = f;
        memcpy(G->lib[k].y, y, sizeof(double) * (size_t)G->n);
      }
      return;
    }
  }
  int slot = G->n_lib < N_LIB ? G->n_lib++ : -1;
  if (slot < 0) { /* replace the worst */
    slot = 0;
    for (int k = 1; k < N_LIB; k++)
      if (G->lib[k].f > G->lib[slot].f) slot = k;
    if (!(f < G->lib[slot].f)) return;
  }
  G->lib[slot].f = f;
  memcpy(G->lib[slot].y, y, sizeof(double) * (size_t)G->n);
}

/* Tries y0 as a start at point p (u_c held at p->u) and keeps the better. */
static void try_start(struct pg *G, struct ppt *p, const double *y0, int iters) {
  double y[PF_FIT_MAX_FREE];
  memcpy(y, y0, sizeof(double) * (size_t)G->n);
  project(G, y);
  double f = polish(G, y, iters);
  if (f < p->f) {
    p->f = f;
    memcpy(p->y, y, sizeof(double) * (size_t)G->n);
  }
}

/* Fresh starts at p: the best of FRESH_SCREEN random points, a local
 * NLopt run from it, then LM; fresh times. */
static void fresh_starts(struct pg *G, struct ppt *p, int fresh) {
  for (int s = 0; s < fresh && G->n > 0; s++) {
    double y[PF_FIT_MAX_FREE], best[PF_FIT_MAX_FREE], fb = INFINITY;
    for (int k = 0; k < FRESH_SCREEN; k++) {
      random_point(G, y);
      double f = ssr(y, G);
      if (f < fb) {
        fb = f;
        memcpy(best, y, sizeof(double) * (size_t)G->n);
      }
    }
    if (!(fb < 1e29)) continue;
    struct pf_optim_result res = {0};
    if (pf_optim_minimize("bobyqa", G->n, best, ssr, G, 25 * (G->n + 1), 1e-7, 1e-5,
                          (unsigned long)(G->rng.s & 0xffffffffUL), &res) == PF_ERR_NOMEM)
      G->nomem = 1;
    try_start(G, p, best, POINT_ITER);
  }
}

/* y0, a point fitted at u_c = u0, as a start at u_c = G->v with every
 * peak flow of the profiled site scaled by u0/v into y: P_c = rho u_c u
 * (Eq. 21) dominates the flow's share of the pressure, so this keeps it
 * while u_c moves (the scale kept within 1/4..4). Returns 0 when there is
 * nothing to scale. */
static int scaled(const struct pg *G, const double *y0, double u0, double *y) {
  if (!(fabs(u0) > 0) || !(fabs(G->v) > 0)) return 0;
  double k = fmin(fmax(u0 / G->v, 0.25), 4.0);
  if (fabs(k - 1) < 1e-3) return 0;
  const struct fit_problem *fp = G->fp;
  memcpy(y, y0, sizeof(double) * (size_t)G->n);
  for (int i = 0; i < G->n; i++) {
    const struct fp_coord *c = &fp->coord[i];
    if (c->kind != FP_AMP || fp->term[c->term].data != G->d) continue;
    double a = pf_fp_from_unit(fp, i, y[i]) * k;
    y[i] = pf_fp_to_unit(fp, i, fmin(fmax(a, c->lo), c->hi));
  }
  return 1;
}

/* A start screened at a grid point. */
struct cand {
  double f;
  double y[PF_FIT_MAX_FREE];
};

static int cmp_cand(const void *a, const void *b) {
  double x = ((const struct cand *)a)->f, y = ((const struct cand *)b)->f;
  return (x > y) - (x < y);
}

/* Adds y (projected) and its sum of squares at G->v to the candidates. */
static void add_cand(struct pg *G, struct cand *c, int *n, const double *y) {
  memcpy(c[*n].y, y, sizeof(double) * (size_t)G->n);
  project(G, c[*n].y);
  c[*n].f = ssr(c[*n].y, G);
  (*n)++;
}

/* Re-fits point p: every start given (warm[k], fitted at warm_u[k]), each
 * also with its peak flows rescaled (scaled), and every optimum of the
 * library is screened by its sum of squares at p->u (one evaluation
 * each); the best N_POLISH distinct ones get an LM run; then fresh
 * starts. */
static void solve_point(struct pg *G, struct ppt *p, const double *const *warm,
                        const double *warm_u, int n_warm, int fresh) {
  G->v = p->u;
  struct cand c[2 * 4 + N_LIB];
  int n = 0;
  double y[PF_FIT_MAX_FREE];
  for (int k = 0; k < n_warm && k < 4; k++) {
    if (warm[k] == NULL) continue;
    add_cand(G, c, &n, warm[k]);
    if (scaled(G, warm[k], warm_u[k], y)) add_cand(G, c, &n, y);
  }
  for (int k = 0; k < G->n_lib; k++) add_cand(G, c, &n, G->lib[k].y);
  qsort(c, (size_t)n, sizeof *c, cmp_cand);
  for (int k = 0, done = 0; k < n && done < N_POLISH; k++) {
    if (!(c[k].f < 1e29)) break;
    int same = 0;
    for (int j = 0; j < k && !same; j++) {
      double dmax = 0;
      for (int i = 0; i < G->n; i++) dmax = fmax(dmax, fabs(c[k].y[i] - c[j].y[i]));
      same = dmax < 0.02;
    }
    if (same) continue;
    try_start(G, p, c[k].y, POINT_ITER);
    done++;
  }
  fresh_starts(G, p, fresh);
  remember(G, p->y, p->f);
}

/* The sweeps' step: point p from its neighbour q's optimum (and rescaled),
 * polished only when its sum of squares there is within SWEEP_SCREEN of
 * p's own. */
#define SWEEP_SCREEN 1.5
static void sweep_from(struct pg *G, struct ppt *p, const struct ppt *q) {
  G->v = p->u;
  struct cand c[2];
  int n = 0;
  double y[PF_FIT_MAX_FREE];
  add_cand(G, c, &n, q->y);
  if (scaled(G, q->y, q->u, y)) add_cand(G, c, &n, y);
  qsort(c, (size_t)n, sizeof *c, cmp_cand);
  if (c[0].f < SWEEP_SCREEN * p->f) try_start(G, p, c[0].y, POINT_ITER);
}

static int cmp_ppt(const void *a, const void *b) {
  double x = ((const struct ppt *)a)->u, y = ((const struct ppt *)b)->u;
  return (x > y) - (x < y);
}

/* Inserts a point at u (kept ascending); returns its index or -1 when full. */
static int insert(struct ppt *pt, int *n, double u) {
  if (*n >= PF_FIT_PROFILE_MAX) return -1;
  int i = *n;
  while (i > 0 && pt[i - 1].u > u) {
    pt[i] = pt[i - 1];
    i--;
  }
  pt[i].u = u;
  pt[i].f = 1e30;
  (*n)++;
  return i;
}

const char *pf_uc_ident_name(enum pf_uc_ident v) {
  switch (v) {
    case PF_UC_NOT_ASSESSED: return "not_assessed";
    case PF_UC_IDENTIFIED: return "identified";
    case PF_UC_BOUNDED_BELOW: return "bounded_below";
    case PF_UC_BOUNDED_ABOVE: return "bounded_above";
    case PF_UC_MULTIMODAL: return "multimodal";
    case PF_UC_UNIDENTIFIED: return "unidentified";
  }
  return "not_assessed";
}

enum pf_uc_ident pf_pg_verdict(const double (*set)[2], int n, double u_hat, int touch_lo,
                            int touch_hi) {
  if (n <= 0) return PF_UC_NOT_ASSESSED;
  if (n > 1) return PF_UC_MULTIMODAL;
  if (touch_lo && touch_hi) return PF_UC_UNIDENTIFIED;
  if (touch_lo) return PF_UC_BOUNDED_ABOVE;
  if (touch_hi) return PF_UC_BOUNDED_BELOW;
  double w = set[0][1] - set[0][0];
  return fabs(u_hat) > 0 && w <= 0.5 * fabs(u_hat) ? PF_UC_IDENTIFIED : PF_UC_UNIDENTIFIED;
}

/* Where the curve (u[i], f[i]) crosses thr between i (inside) and j
 * (outside): linear in the sum of squares; the midpoint when j is
 * infeasible. */
static double crossing_at(const double *u, const double *f, int i, int j, double thr) {
  if (!(f[j] < 1e29)) return 0.5 * (u[i] + u[j]);
  double t = (thr - f[i]) / (f[j] - f[i]);
  return u[i] + fmin(fmax(t, 0.0), 1.0) * (u[j] - u[i]);
}

void pf_pg_set_from_curve(const double *u, const double *f_in, int n, double thr,
                          struct pg_set *out) {
  memset(out, 0, sizeof *out);
  double f[PF_FIT_PROFILE_MAX];
  if (n > PF_FIT_PROFILE_MAX) n = PF_FIT_PROFILE_MAX;
  for (int i = 0; i < n; i++) f[i] = isfinite(f_in[i]) ? f_in[i] : 1e30;
  /* The gap rule (docs/fitting.md, "Gaps of one point"): one point above
   * the threshold between two points inside, less than the threshold's
   * rise (thr - min) above it, or beside an island, is one re-fit that
   * missed its neighbours' basin, not a barrier between two: it counts as
   * inside. */
  double fmin_ = INFINITY;
  for (int i = 0; i < n; i++) fmin_ = fmin(fmin_, f[i]);
  double rise = thr - fmin_;
  int bridged[PF_FIT_PROFILE_MAX] = {0};
  for (int i = 1; i + 1 < n; i++) {
    if (!(f[i] > thr && f[i] < 1e29 && f[i - 1] <= thr && f[i + 1] <= thr)) continue;
    /* an island beside the gap: one point inside with both neighbours
     * outside (a point lowered by a whole fit whose neighbours were not):
     * the re-fits there are not to be trusted either, whatever the height */
    int island = (i >= 2 && f[i - 2] > thr) || (i + 2 < n && f[i + 2] > thr);
    bridged[i] = f[i] - thr < rise || island;
  }
  int touch_lo = 0, touch_hi = 0, m = 0;
  double lo = NAN;
#define IN(k) (f[k] <= thr || bridged[k])
  for (int i = 0; i < n; i++) {
    int in = IN(i);
    int prev_in = i > 0 && IN(i - 1);
    if (in && !prev_in) {
      if (i == 0) {
        lo = u[0];
        touch_lo = 1;
      } else {
        lo = crossing_at(u, f, i, i - 1, thr);
        touch_lo |= m == 0 && !(f[i - 1] < 1e29); /* the model ends below */
      }
    }
    int next_in = i + 1 < n && IN(i + 1);
    if (in && !next_in) {
      double hi = i + 1 == n ? u[i] : crossing_at(u, f, i, i + 1, thr);
      if (i + 1 == n) touch_hi = 1;
      else if (!(f[i + 1] < 1e29)) {
        int all_infeasible = 1; /* the model ends above: nothing feasible beyond */
        for (int j = i + 1; j < n; j++) all_infeasible &= !(f[j] < 1e29);
        touch_hi |= all_infeasible;
      }
      if (m < PF_FIT_UC_MAX_SETS) {
        out->set[m][0] = lo;
        out->set[m][1] = hi;
        m++;
      } else {
        out->set[m - 1][1] = hi; /* more pieces than slots: the last absorbs the rest */
      }
    }
  }
#undef IN
  out->n = m;
  out->touch_lo = touch_lo;
  out->touch_hi = touch_hi;
}

/* The set, its bound contacts and the verdict from the points. */
static void build_set(const struct ppt *pt, int n, double thr, double u_hat,
                      struct pf_fit_site *s) {
  double u[PF_FIT_PROFILE_MAX], f[PF_FIT_PROFILE_MAX];
  if (n > PF_FIT_PROFILE_MAX) n = PF_FIT_PROFILE_MAX;
  for (int i = 0; i < n; i++) {
    u[i] = pt[i].u;
    f[i] = pt[i].f;
  }
  struct pg_set g;
  pf_pg_set_from_curve(u, f, n, thr, &g);
  int m = g.n;
  memcpy(s->u_c_set, g.set, sizeof g.set);
  s->u_c_n_sets = m;
  s->u_c_set_touches_lo = g.touch_lo;
  s->u_c_set_touches_hi = g.touch_hi;
  s->u_c_profile_lo = m > 0 ? s->u_c_set[0][0] : NAN;
  s->u_c_profile_hi = m > 0 ? s->u_c_set[m - 1][1] : NAN;
  s->u_c_ident = pf_pg_verdict((const double(*)[2])s->u_c_set, m, u_hat, g.touch_lo, g.touch_hi);
}

/* Sets up G for holding fp->lin[lin] (its data set, the coordinates of
 * its site's shapes). */
static void pg_setup(struct pg *G, struct fit_problem *fp, int lin, double *r) {
  struct fp_linear *l = &fp->lin[lin];
  *G = (struct pg){.fp = fp, .l = l, .d = l->data, .n = fp->n_coord, .r = r};
  for (int i = 0; i < fp->n_terms; i++) G->front[i] = G->omega[i] = G->tb[i] = -1;
  for (int i = 0; i < fp->n_coord; i++) {
    const struct fp_coord *c = &fp->coord[i];
    if (c->term < 0 || fp->term[c->term].data != l->data) continue;
    if (c->kind == FP_FRONT) G->front[c->term] = i;
    if (c->kind == FP_OMEGA) G->omega[c->term] = i;
    if (c->kind == FP_TB) G->tb[c->term] = i;
  }
}

double pf_pg_ssr_at(struct fit_problem *fp, int lin, double v, double *y, int iters) {
  double *r = malloc(sizeof(double) * fp->n_rows);
  struct pg *G = calloc(1, sizeof *G);
  double f = INFINITY;
  if (r != NULL && G != NULL) {
    pg_setup(G, fp, lin, r);
    int was_free = G->l->free;
    double keep = G->l->param->value;
    G->l->free = 0;
    G->v = v;
    project(G, y);
    f = polish(G, y, iters);
    G->l->free = was_free;
    G->l->param->value = keep;
    if (!(f < 1e29)) f = INFINITY;
  }
  free(G);
  free(r);
  return f;
}

enum pf_status pf_pg_profile_u_c(struct fit_problem *fp, int lin, const double *y0, double ssr0,
                                 const double *seeds, int n_seeds, int dof, unsigned long seed,
                                 struct pf_fit_site *site, struct pg_outcome *out) {
  double t0 = pf_now_s();
  long e0 = fp->evals;
  memset(out, 0, sizeof *out);
  if (dof <= 0) return PF_OK;
  struct pg *G = calloc(1, sizeof *G);
  struct ppt *pt = calloc(PF_FIT_PROFILE_MAX, sizeof *pt);
  double *r = malloc(sizeof(double) * fp->n_rows);
  if (G == NULL || pt == NULL || r == NULL) {
    free(G);
    free(pt);
    free(r);
    return PF_ERR_NOMEM;
  }
  struct fp_linear *l = &fp->lin[lin];
  pg_setup(G, fp, lin, r);
  pf_rng_seed(&G->rng, seed, PF_RNG_STREAM_PROFILE);
  double keep = l->param->value, u_hat = l->value, lo = l->lo, hi = l->hi;
  size_t bytes = sizeof(double) * (size_t)G->n;
  l->free = 0;

  /* The grid, uniform in asinh(v/s), and the fit's own optimum. */
  double s = GRID_SCALE * fmax(fmax(fabs(lo), fabs(hi)), 1e-6);
  double g_lo = asinh(lo / s), g_hi = asinh(hi / s);
  int n = 0;
  for (int k = 0; k < GRID_POINTS; k++) {
    double u = s * sinh(g_lo + (g_hi - g_lo) * k / (GRID_POINTS - 1));
    if (k == 0) u = lo;
    if (k == GRID_POINTS - 1) u = hi;
    if (fabs(u - u_hat) > 1e-3 * (s + fabs(u_hat))) insert(pt, &n, u);
  }
  int i0 = insert(pt, &n, u_hat);
  pt[i0].f = ssr0;
  memcpy(pt[i0].y, y0, bytes);
  remember(G, y0, ssr0);
  /* The search's own local optima (other basins, at other u_c) seed the
   * library. */
  l->free = 1;
  for (int k = 0; k < n_seeds; k++) {
    double f = pf_fp_residuals(fp, seeds + (size_t)k * PF_FIT_MAX_FREE, r) == PF_OK ? 0 : 1e30;
    for (size_t j = 0; f < 1e29 && j < fp->n_rows; j++) f += r[j] * r[j];
    remember(G, seeds + (size_t)k * PF_FIT_MAX_FREE, f);
  }
  l->free = 0;

  /* Outward from the optimum, each point warm from the last, plus fresh. */
  for (int i = i0 + 1; i < n && !G->nomem; i++) {
    const double *w[2] = {pt[i - 1].y, y0}, wu[2] = {pt[i - 1].u, u_hat};
    solve_point(G, &pt[i], w, wu, 2, FRESH_STARTS);
  }
  for (int i = i0 - 1; i >= 0 && !G->nomem; i--) {
    const double *w[2] = {pt[i + 1].y, y0}, wu[2] = {pt[i + 1].u, u_hat};
    solve_point(G, &pt[i], w, wu, 2, FRESH_STARTS);
  }
  /* Two sweeps pass each point's optimum on to its neighbours. */
  for (int i = 1; i < n && !G->nomem; i++) sweep_from(G, &pt[i], &pt[i - 1]);
  for (int i = n - 2; i >= 0 && !G->nomem; i--) sweep_from(G, &pt[i], &pt[i + 1]);

  /* Threshold (F form), then bisect every crossing. */
  double F = pf_lsq_f1_quantile(0.95, dof), fmin_ = INFINITY, thr = 0;
  for (int round = 0; round < REFINE_ROUNDS && !G->nomem; round++) {
    fmin_ = INFINITY;
    for (int i = 0; i < n; i++) fmin_ = fmin(fmin_, pt[i].f);
    thr = fmin_ * (1.0 + F / dof);
    double mids[2 * PF_FIT_PROFILE_MAX];
    int nm = 0;
    for (int i = 0; i + 1 < n; i++) {
      int a = pt[i].f <= thr, b = pt[i + 1].f <= thr;
      double gap = pt[i + 1].u - pt[i].u, scale = s + fmin(fabs(pt[i].u), fabs(pt[i + 1].u));
      if (a != b && gap > REFINE_REL * scale) mids[nm++] = 0.5 * (pt[i].u + pt[i + 1].u);
    }
    if (nm == 0) break;
    for (int k = 0; k < nm; k++) {
      int i = insert(pt, &n, mids[k]);
      if (i < 0) break;
      const double *w[2] = {pt[i - 1].y, pt[i + 1].y}, wu[2] = {pt[i - 1].u, pt[i + 1].u};
      solve_point(G, &pt[i], w, wu, 2, 1);
    }
  }
  fmin_ = INFINITY;
  for (int i = 0; i < n; i++) fmin_ = fmin(fmin_, pt[i].f);
  thr = fmin_ * (1.0 + F / dof);
  qsort(pt, (size_t)n, sizeof *pt, cmp_ppt);

  site->u_c_profile_mode = PF_FIT_PROFILE_GLOBAL;
  site->u_c_n_profile = n;
  for (int i = 0; i < n; i++) {
    site->u_c_profile_u[i] = pt[i].u;
    site->u_c_profile_ssr[i] = pt[i].f < 1e29 ? pt[i].f : INFINITY;
  }
  site->u_c_profile_threshold = thr;
  site->u_c_profile_ssr_min = fmin_;
  build_set(pt, n, thr, u_hat, site);
  if (fmin_ < ssr0 * (1.0 - 1e-3)) { /* 0.1% lower: another optimum, not the same one polished further */
    for (int i = 0; i < n; i++)
      if (pt[i].f == fmin_) {
        out->found_lower = 1;
        out->u_low = pt[i].u;
        out->ssr_low = pt[i].f;
        G->v = pt[i].u;
        memcpy(out->y_low, pt[i].y, bytes);
        project(G, out->y_low);
        break;
      }
  }
  /* Leave the problem as it was: u_c free, at the optimum. */
  l->free = 1;
  l->param->value = keep;
  l->value = u_hat;
  pf_fp_residuals(fp, y0, r);
  site->u_c_profile_evals = fp->evals - e0;
  site->u_c_profile_time_s = pf_now_s() - t0;
  int nomem = G->nomem;
  free(G);
  free(pt);
  free(r);
  return nomem ? PF_ERR_NOMEM : PF_OK;
}

void pf_pg_rebuild_set(struct pf_fit_site *s, double u_hat, int dof) {
  int n = s->u_c_n_profile;
  if (n <= 0 || dof <= 0) return;
  struct ppt *pt = malloc(sizeof *pt * (size_t)n);
  if (pt == NULL) return; /* the set stays as it was */
  double m = INFINITY;
  for (int i = 0; i < n; i++) {
    pt[i].u = s->u_c_profile_u[i];
    pt[i].f = isfinite(s->u_c_profile_ssr[i]) ? s->u_c_profile_ssr[i] : 1e30;
    m = fmin(m, pt[i].f);
  }
  double F = pf_lsq_f1_quantile(0.95, dof), thr = m * (1.0 + F / dof);
  s->u_c_profile_threshold = thr;
  s->u_c_profile_ssr_min = m;
  build_set(pt, n, thr, u_hat, s);
  free(pt);
}

int pf_pg_include_estimate(struct pf_fit_site *s, double u_hat, double f_fit, int dof) {
  int n = s->u_c_n_profile, i = 0;
  if (n <= 0 || dof <= 0 || !isfinite(f_fit) || !isfinite(u_hat)) return 1;
  double tol = 1e-9 * (1 + fabs(u_hat));
  while (i < n && s->u_c_profile_u[i] < u_hat - tol) i++;
  if (i < n && fabs(s->u_c_profile_u[i] - u_hat) <= tol) {
    if (!(s->u_c_profile_ssr[i] <= f_fit)) s->u_c_profile_ssr[i] = f_fit;
  } else if (n < PF_FIT_PROFILE_MAX) {
    memmove(&s->u_c_profile_u[i + 1], &s->u_c_profile_u[i], sizeof(double) * (size_t)(n - i));
    memmove(&s->u_c_profile_ssr[i + 1], &s->u_c_profile_ssr[i], sizeof(double) * (size_t)(n - i));
    s->u_c_profile_u[i] = u_hat;
    s->u_c_profile_ssr[i] = f_fit;
    s->u_c_n_profile = n + 1;
  }
  pf_pg_rebuild_set(s, u_hat, dof);
  for (int k = 0; k < s->u_c_n_sets; k++)
    if (s->u_c_set[k][0] - tol <= u_hat && u_hat <= s->u_c_set[k][1] + tol) return 1;
  return 0;
}
