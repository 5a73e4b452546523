/* fit_problem.h: the least-squares problem behind pf_fit_run (internal).
 * It maps the free parameters to well-conditioned internal coordinates,
 * caches each term's Bessel values, solves the linear parameters by
 * variable projection and evaluates residuals. fit_problem.c. */
#ifndef PULSEFIT_FIT_PROBLEM_H
#define PULSEFIT_FIT_PROBLEM_H

#include "pulsefit/fit.h"
#include "pulsefit/model.h"

struct fv_set;

/* Kind of an internal coordinate. Per-term shape coordinates follow
 * model-notes §2: the amplitude A = c u_A e^(k eta/eps) (Eqs. 29, 38),
 * the front arrival T = z/u_b (stands for gamma via Eq. 58) and the
 * oscillation rate w = eps_b/(2 t_b) (stands for kappa via Eq. 24). */
enum fp_kind {
  FP_AMP,    /* peak flow a = A max|g| of a structured term, m/s (stands for c) */
  FP_Q,      /* q */
  FP_TB,     /* t_b, s */
  FP_FRONT,  /* T = z/u_b, s (stands for gamma) */
  FP_OMEGA,  /* w = eps_b/(2 t_b), rad/s (stands for kappa) */
  FP_PAPER   /* a paper parameter used as it is */
};

/* One coordinate the optimiser moves. */
struct fp_coord {
  enum fp_kind kind;       /* what it is */
  int term;                /* term index, -1 for site/solitary ones */
  struct pf_param *param;  /* the paper parameter it stands for (in p) */
  double lo, hi;           /* bounds in internal units */
  int log;                 /* 1: searched on a log scale */
  double log_lo, log_span; /* log: log(lo) and log(hi) - log(lo), formed once */
};

/* Kind of a linear parameter (solved by variable projection). */
enum fl_kind { FL_B1, FL_B2, FL_B3, FL_PREF, FL_UC };

/* One linear parameter: a column of the design matrix when free. */
struct fp_linear {
  enum fl_kind kind;       /* which */
  int data;                /* data set (site) for FL_UC, else -1 */
  int free;                /* 1: solved; 0: fixed at value */
  double lo, hi;           /* bounds, SI */
  double value;            /* current value, SI */
  struct pf_param *param;  /* paper parameter (in p) */
  int col;                 /* its design column in the last solve, -1: not solved */
  int active;              /* 1: the last solve held it at a bound */
  int at_cap;              /* 1: FL_UC held at the kappa-reality cap (below hi) */
};

/* A term's current shape and its Bessel cache at its site's times. */
struct fp_term {
  int structured;          /* 1: shape coordinates; 0: derived from p */
  int data;                /* data set of its site */
  double A, q, t_b, T, w;  /* current shape, SI */
  double a_peak;           /* structured: peak flow max|A g|, m/s (the coordinate) */
  double key[2][3];        /* (q, T, w) each cache slot holds */
  int valid[2];            /* 1 when slot k holds key[k] */
  int last;                /* slot used last */
  double *slot[2][3];      /* per slot: Bessel parts of orders q-1, q, q+1 */
  double *B0, *B1, *B2;    /* the slot in use */
  double *g;               /* current unit-amplitude flow shape */
  int g_slot;              /* the slot g was formed from, -1: none (g_w, g_tb its w, t_b) */
  double g_w, g_tb;
  double g_peak;           /* max |g| (shape_peak), formed with g */
};

/* One data set. */
struct fp_data {
  int site;                /* site index in p */
  size_t n;                /* samples */
  size_t row;              /* first row in the residual vector */
  const double *t_s;       /* times */
  const double *p_mmhg;    /* measured pressure */
  double *u;               /* current flow pulse at t_s */
  double *basis;           /* Eq. (59) columns t/(t^2+t0^2), t e^(-t/t_s), t^2 e^(-t/t_s) */
  double basis_ts, basis_t0; /* the t_s, t0 basis holds (NaN: none) */
  int uniform;             /* 1 when t_s[j] = t_s[0] + j dt exactly enough */
  double rho;              /* blood density of the site */
};

/* The problem. */
struct fit_problem {
  struct pf_params p;                       /* working parameter set */
  int n_data;                               /* data sets */
  struct fp_data data[PF_FIT_MAX_DATA];     /* per site */
  size_t n_rows;                            /* residuals in all */
  int n_terms;                              /* terms of the fitted sites */
  int term_index[PF_MAX_TERMS];             /* fp term -> p term */
  struct fp_term term[PF_MAX_TERMS];        /* shapes and caches */
  int n_coord;                              /* nonlinear coordinates */
  struct fp_coord coord[PF_FIT_MAX_FREE];   /* in order */
  int n_lin;                                /* linear parameters */
  struct fp_linear lin[4 + PF_FIT_MAX_DATA];/* b1, b2, b3, P_ref, u_c per site */
  int lin_eligible;                         /* P_ref, u_c linear (all structured) */
  double w_max;                             /* cap on the oscillation rate */
  double *design;                           /* n_rows x (n_lin + 1), column-major: the free columns (pf_fp_jacobian) */
  double *block;                            /* one allocation for arrays */
  long evals;                               /* residual evaluations */
  struct fv_set *vel;                       /* velocity rows after the pressure rows
                                             * (fit_velocity.c); NULL: none */
  double last_y[PF_FIT_MAX_FREE];           /* the point of the last evaluation */
  int last_ok;                              /* 1: it was feasible; r_last holds its residuals */
  double *r_last;                           /* n_rows */
  double *jac;                              /* n_rows x (n_coord + 2), Jacobian scratch */
  double gram[4][4];                        /* normal equations of b1..b3, P_ref (basis block) */
  int gram_valid;                           /* 1 while gram holds the current basis' */
  int bounded;                              /* 1: c, gamma, kappa held inside their bounds
                                             * (solve_linear, hold_c); 0: the free search */
};

/* Builds the problem. Allocates its arrays (pf_fp_free releases them). */
enum pf_status pf_fp_init(struct fit_problem *fp, const struct pf_params *start,
                       const struct pf_fit_data *data, int n_data,
                       double w_max, struct pf_error *err);
void pf_fp_free(struct fit_problem *fp);

/* Internal value x of coordinate i <-> optimiser unit y in [0, 1]. */
double pf_fp_to_unit(const struct fit_problem *fp, int i, double x);
double pf_fp_from_unit(const struct fit_problem *fp, int i, double y);

/* The start point (the parameter file's values) in unit coordinates. */
void pf_fp_start_unit(struct fit_problem *fp, double *y);

/* Residuals (model - data, mmHg) at unit point y into r (n_rows).
 * Returns PF_ERR_DOMAIN at an infeasible point (r is then undefined). */
enum pf_status pf_fp_residuals(struct fit_problem *fp, const double *y, double *r);

/* The Jacobian of the variable-projection residual at unit point y:
 * J[j * n_coord + i] = d r_j / d y_i (n_rows x n_coord, row-major), with
 * the linear parameters re-solved (Golub-Pereyra: the derivative of the
 * projection included, and of a bound of u_c that moves with the shape).
 * Analytic for a structured term's a, t_b, T, w (Bessel recurrences) and
 * for t_s, t0; a one-sided difference (one evaluation) for q and any other
 * coordinate, and for every coordinate of a problem with velocity rows.
 * Returns PF_ERR_DOMAIN at an infeasible point. */
enum pf_status pf_fp_jacobian(struct fit_problem *fp, const double *y, double *J);

/* The largest u_c of data set d at which every structured term's kappa
 * stays real at the current shapes (Eq. 24: eps_b^2 + 1 - (u_c/u_b)^2 > 0,
 * kept 0.1% inside); +inf without a structured term. */
double pf_fp_u_c_cap(const struct fit_problem *fp, int d);

/* The range [*floor_m_s, *cap_m_s] of |u_c| of data set d that keeps
 * every structured term's kappa inside its bounds and real at the
 * current shapes (Eq. 24); 0 when there is none. */
int pf_fp_u_c_range(const struct fit_problem *fp, int d, double *floor_m_s, double *cap_m_s);

/* 1 when the current point (after pf_fp_residuals) maps every structured
 * term's c, gamma and kappa inside their bounds. */
int pf_fp_mapped_inside(struct fit_problem *fp);

/* Writes the current point (after pf_fp_residuals at y) into p's paper
 * parameters: c, gamma, kappa of structured terms, P_ref, u_c, b1..b3.
 * Returns PF_ERR_DOMAIN when a mapped value is not real. */
enum pf_status pf_fp_write_params(struct fit_problem *fp, struct pf_params *out);

#endif
