/* model.c: the evaluation core. For one site it sums the flow terms of
 * Eq. (60) and forms the pressure of Eq. (21), the radius of Eq. (57) and
 * the wall shear stress of Eq. (61), sample by sample, allocating nothing. */
#include <math.h>
#include <string.h>

#include "pulsefit/model.h"
#include "pulsefit/units.h"

/* Eq. (59). */
double pf_solitary_Pa(const struct pf_solitary *sol, double t) {
  double b1 = sol->p[PF_SOL_B1].value, b2 = sol->p[PF_SOL_B2].value;
  double b3 = sol->p[PF_SOL_B3].value, ts = sol->p[PF_SOL_T_S].value;
  double t0 = sol->p[PF_SOL_T0].value;
  return b1 * t / (t * t + t0 * t0) + (b2 * t + b3 * t * t) * exp(-t / ts);
}

enum pf_status pf_model_init(struct pf_model *m, const struct pf_params *p,
                             int site, struct pf_error *err) {
  memset(m, 0, sizeof *m);
  if (site < 0 || site >= p->n_sites)
    return pf_error_set(err, PF_ERR_INVALID, p->file, 0, "no site %d", site);
  m->site = site;
  for (int t = 0; t < p->n_terms; t++) {
    if (p->term[t].site != site) continue;
    int i = m->n_terms++;
    m->term[i] = t;
    m->q[i] = p->term[t].p[PF_TERM_Q].value;
    m->c[i] = p->term[t].p[PF_TERM_C].value;
    enum pf_status st = pf_term_derive(p, t, &m->d[i], err);
    if (st != PF_OK) return st;
    if (i == 0) m->R0_m = p->term[t].p[PF_TERM_R0].value;
  }
  if (m->n_terms == 0)
    return pf_error_set(err, PF_ERR_INVALID, p->file, p->site[site].line,
                        "site %s has no [term] sections", p->site[site].name);
  m->rho_b = p->site[site].p[PF_SITE_RHO_B].value;
  m->P_ref_Pa = p->site[site].p[PF_SITE_P_REF].value;
  m->u_c_m_s = p->site[site].p[PF_SITE_U_C].value;
  m->sol = p->sol;
  return PF_OK;
}

/* One sample of one term: its flow, radius and shear contributions. */
static enum pf_status term_at(const struct pf_model *m, int i, double t,
                              double *u, double *xi, double *tau_s) {
  const struct pf_term_derived *d = &m->d[i];
  double psi[3];
  /* Eq. (24): tau_b = eps_b t/(2 t_b), eta_b = eps_b z/(2 t_b u_b). */
  enum pf_status st = pf_eigen_psi3(m->q[i], d->eps_b, d->k, d->tau_per_s * t,
                                    d->eta_b, psi);
  if (st != PF_OK) return st;
  double Psi = pf_eigen_dtau(psi, d->eps_b);                      /* Eq. (30) */
  *u = m->c[i] * d->u_A_m_s * Psi;                                /* Eqs. (38), (60) */
  *xi = m->c[i] * d->xi_scale_m * pf_eigen_minus_deta(psi, d->eps_b, d->k); /* (57) */
  *tau_s = m->c[i] * d->tau_s_scale_Pa * Psi;                     /* Eq. (61) */
  return PF_OK;
}

enum pf_status pf_model_eval(const struct pf_model *m, const double *t_s,
                             size_t n, const struct pf_model_out *out) {
  for (size_t j = 0; j < n; j++) {
    double u = 0.0, xi = 0.0, tau = 0.0;
    for (int i = 0; i < m->n_terms; i++) {
      double ui, xii, taui;
      enum pf_status st = term_at(m, i, t_s[j], &ui, &xii, &taui);
      if (st != PF_OK) return st;
      if (out->u_term_m_s && out->u_term_m_s[i]) out->u_term_m_s[i][j] = ui;
      u += ui;
      xi += xii;
      tau += taui;
    }
    /* Eq. (21): P = P_s - P_b + P_c + P_ref. */
    double Ps = pf_solitary_Pa(&m->sol, t_s[j]);
    double Pb = 0.5 * m->rho_b * u * u;
    double Pc = m->rho_b * m->u_c_m_s * u;
    double P = Ps - Pb + Pc + m->P_ref_Pa;
    if (!isfinite(P) || !isfinite(xi) || !isfinite(tau)) return PF_ERR_DOMAIN;
    if (out->P_mmHg) out->P_mmHg[j] = P / PF_PA_PER_MMHG;
    if (out->Ps_mmHg) out->Ps_mmHg[j] = Ps / PF_PA_PER_MMHG;
    if (out->Pb_mmHg) out->Pb_mmHg[j] = Pb / PF_PA_PER_MMHG;
    if (out->Pc_mmHg) out->Pc_mmHg[j] = Pc / PF_PA_PER_MMHG;
    if (out->u_m_s) out->u_m_s[j] = u;
    if (out->R_m) out->R_m[j] = m->R0_m + xi;
    if (out->tau_s_Pa) out->tau_s_Pa[j] = tau;
  }
  return PF_OK;
}
