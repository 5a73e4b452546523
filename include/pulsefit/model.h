/* model.h: the forward model of the quasi-lumped arterial pulse (paper
 * §2–§4). Derived quantities of a term (Eqs. 22–24, 36, 40, 43, 58), the
 * solitary pulse (Eq. 59), the eigenfunctions (Eqs. 29–31), the radial
 * profiles (Eqs. 35, 37, 38) and the evaluation core that gives pressure
 * (Eq. 21), flow (Eq. 60), radius (Eq. 57) and wall shear stress (Eq. 61).
 * Everything is SI; docs/model.md maps each equation to its function. */
/* Contract: struct pf_model is a plain value filled by pf_model_init (no
 * allocation, nothing to free; 4 KB); pf_model_eval reads it (const) and
 * writes only the caller's output arrays, so one model may be evaluated
 * from several threads at once. No function resamples: the model is
 * evaluated at the caller's times. Stack: small. */
#ifndef PULSEFIT_MODEL_H
#define PULSEFIT_MODEL_H

#include <stddef.h>

#include "pulsefit/params.h"
#include "pulsefit/status.h"
#include "pulsefit/export.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Derived quantities of one term. All SI. */
struct pf_term_derived {
  double mu_b_Pa_s;      /* effective blood viscosity mu_b, Eq. (58) */
  double C1_N_m;         /* wall constant C_1, Eq. (40) */
  double C0_Pa_m;        /* wall constant C_0 ~ P_ref/R_0, Eq. (40) */
  double E_Pa;           /* Young's modulus E, Eq. (40) */
  double u_a_m_s;        /* wall wave velocity u_a, Eq. (43) */
  double u_b_m_s;        /* shear wave velocity u_b, Eq. (23) */
  double u_ref_m_s;      /* reference velocity u_ref, Eq. (36) */
  double u_0_m_s;        /* characteristic velocity u_0 = L/t_0, Eq. (23) */
  double P_0_Pa;         /* characteristic pressure P_0 = rho_b u_0^2, Eq. (23) */
  double De_b;           /* Deborah number t_b/t_0, Eq. (24) */
  double Re;             /* Reynolds number rho_b u_0 L/mu_b, Eq. (22) */
  double U_b;            /* u_b/u_0 = 1/sqrt(De_b Re), Eq. (22) */
  double U_c;            /* convection number u_c/u_0, Eq. (22) */
  double k;              /* U_c/U_b = u_c/u_b, Eq. (22) */
  double beta;           /* L/R_0, Eq. (22) */
  double zeta;           /* kappa beta, Eq. (26) */
  double eps_b2;         /* eps_b^2, Eq. (24) */
  double eps_b;          /* eps_b, Eq. (24) */
  double eta_b;          /* eta_b at the term's z, Eq. (24) */
  double tau_per_s;      /* d tau_b / dt = eps_b/(2 t_b), rad/s, Eq. (24) */
  double front_s;        /* front arrival time z/u_b */
  double r_a;            /* r~_a = 1 + xi_m/R_0, Eqs. (34), (55) */
  double c_r;            /* c_r of Eq. (35) */
  double alpha_a;        /* alpha(r~_a), Eq. (35) */
  double dalpha_z_a;     /* d alpha_z/d r~ at r~_a, from Eq. (37) */
  double u_A_m_s;        /* flow amplitude u_A, Eq. (38) */
  double xi_scale_m;     /* L alpha(r~_a)/U_b: xi per c (-d psi/d eta), Eq. (57) */
  double tau_s_scale_Pa; /* mu_b (u_0/R_0) d alpha_z/d r~: tau_s per c Psi, Eq. (61) */
};

/* Derives the quantities of term t of p. Returns PF_ERR_INVALID (with the
 * term, its value and the equation in err) when eps_b^2 <= 0 (Eq. 24) or
 * J_0(kappa r~_a) = 0 (Eq. 35). */
PF_API enum pf_status pf_term_derive(const struct pf_params *p, int t,
                                     struct pf_term_derived *out, struct pf_error *err);

/* Checks that every term of p can be evaluated (pf_term_derive succeeds). */
PF_API enum pf_status pf_model_check(const struct pf_params *p, struct pf_error *err);

/* Eq. (59): P_s(t) in Pa, with b1 in Pa*s, b2 in Pa/s, b3 in Pa/s^2. */
PF_API double pf_solitary_Pa(const struct pf_solitary *sol, double t_s);

/* Eq. (29): psi_{q-1}, psi_q and psi_{q+1} at (tau, eta), for q >= 0,
 * eps > 0. psi[] = 0 before and at the front (tau <= eta). Near the front
 * the product form (tau-eta)^nu 2^-nu sum_m ... is used, never 0*inf.
 * Returns PF_ERR_DOMAIN if a Bessel evaluation fails. */
PF_API enum pf_status pf_eigen_psi3(double q, double eps, double k, double tau,
                                    double eta, double psi[3]);

/* The Bessel part of Eq. (29) without its exponential:
 * b[i] = ((tau-eta)/(tau+eta))^(nu/2) J_nu(sqrt(tau^2-eta^2)), nu = q-1+i,
 * so psi_nu = e^((k eta - tau)/eps) b[i]. Same domain and front rule as
 * pf_eigen_psi3. The fitter caches these while t_b and amplitudes move. */
PF_API enum pf_status pf_eigen_bessel3(double q, double tau, double eta, double b[3]);

/* pf_eigen_bessel3 along a grid: b0[m], b1[m], b2[m] = b[0..2] at
 * tau = w t_s[m], eta = w T (Eq. 24), w in rad/s, T and t_s in s, q >= 0.
 * Past the near-front series it carries J_q and J_q' from s = 1 (where the
 * series gives them) along the increasing arguments s by Taylor steps of
 * Bessel's equation: no GSL call, about a quarter of pf_eigen_bessel3's
 * cost, and accurate to ~1e-14 of the values' size (pf_eigen_bessel3's GSL
 * J_nu is off by up to ~1e-9 relative near nu = 15). Unsorted times only
 * restart the march.
 * Returns PF_ERR_DOMAIN if a Bessel evaluation fails or q < 0. */
PF_API enum pf_status pf_eigen_bessel3_grid(double q, double w, double T, const double *t_s,
                                            size_t n, double *b0, double *b1, double *b2);

/* pf_eigen_bessel3_grid for L <= PF_EIGEN_LANES terms (q[l], w[l], T[l])
 * on the same times at once, into b0[l], b1[l], b2[l]: the lanes' Taylor
 * steps run interleaved (one step is a chain of dependent operations, so
 * independent lanes fill each other's wait), each lane's arithmetic
 * exactly that of pf_eigen_bessel3_grid, so its values are the same
 * doubles. ok[l] (may be NULL) is set to 1 for each lane filled; on a
 * failed lane the call returns PF_ERR_DOMAIN. */
#define PF_EIGEN_LANES 3
PF_API enum pf_status pf_eigen_bessel3_grid_lanes(int L, const double *q, const double *w,
                                                  const double *T, const double *t_s, size_t n,
                                                  double *const *b0, double *const *b1,
                                                  double *const *b2, int *ok);

/* Eq. (30): Psi_q = d psi_q/d tau from psi3 = {psi_{q-1}, psi_q, psi_{q+1}}. */
PF_API double pf_eigen_dtau(const double psi3[3], double eps);

/* Eq. (31): -d psi_q/d eta from psi3. */
PF_API double pf_eigen_minus_deta(const double psi3[3], double eps, double k);

/* Eq. (35): alpha(r~) of term d with integer n and kappa. */
PF_API double pf_profile_alpha(const struct pf_term_derived *d, double n, double kappa,
                               double r);

/* Eq. (37): alpha_z(r~), zero at r~ = r~_a (Eq. 33). */
PF_API double pf_profile_alpha_z(const struct pf_term_derived *d, double n,
                                 double kappa, double r);

/* A plan for evaluating one site: derived quantities of its terms. Plain
 * data, no heap: set up once with pf_model_init, evaluate many times. */
struct pf_model {
  int site;                                 /* site index in the params */
  int n_terms;                              /* terms of that site */
  int term[PF_MAX_TERMS];                   /* their indices in the params */
  double q[PF_MAX_TERMS];                   /* order q of each term */
  double c[PF_MAX_TERMS];                   /* c_i of each term (Eq. 60) */
  struct pf_term_derived d[PF_MAX_TERMS];   /* derived quantities */
  double rho_b;                             /* site blood density, kg/m^3 */
  double P_ref_Pa;                          /* site reference pressure */
  double u_c_m_s;                           /* site u_c */
  double R0_m;                              /* radius of the site's first term */
  struct pf_solitary sol;                   /* shared P_s, Eq. (59) */
};

/* Prepares m for site `site` of p. Fails like pf_term_derive. */
PF_API enum pf_status pf_model_init(struct pf_model *m, const struct pf_params *p,
                                    int site, struct pf_error *err);

/* Output arrays of pf_model_eval; each may be NULL. Caller-owned, n long. */
struct pf_model_out {
  double *P_mmHg;     /* pressure P, Eq. (21) */
  double *Ps_mmHg;    /* solitary pulse P_s alone (without P_ref), Eq. (59) */
  double *Pb_mmHg;    /* Bernoulli pressure P_b = rho u^2/2, Eq. (21) */
  double *Pc_mmHg;    /* convective pressure P_c = rho u_c u, Eq. (21) */
  double *u_m_s;      /* average flow pulse <u>, Eqs. (38), (60) */
  double **u_term_m_s;/* per-term flows c_i u_A,i Psi_i (n_terms arrays) */
  double *R_m;        /* radius R = R_0 + xi, Eqs. (34), (57) */
  double *tau_s_Pa;   /* wall shear stress, Eqs. (37), (61) */
};

/* Evaluates the model at n times t_s into out. Allocates nothing.
 * Returns PF_ERR_DOMAIN if a value is not finite. */
PF_API enum pf_status pf_model_eval(const struct pf_model *m, const double *t_s,
                                    size_t n, const struct pf_model_out *out);

#ifdef __cplusplus
}
#endif

#endif
