/* derive.c: derived quantities of a flow term from its parameters and its
 * site's: Eqs. (22)-(24), (26), (36), (40), (43), (58), and the radial
 * amplitudes of Eqs. (35), (37), (38) that scale flow, radius and shear. */
#include <math.h>

#include "model/bessel.h"
#include "pulsefit/model.h"

/* Smallest |J_0(kappa r~_a)| accepted: Eq. (35) divides by it. */
#define J0_MIN 1e-12

/* Eqs. (22)-(24), (36), (40), (43), (58): everything but the profile. */
static void derive_material(const struct pf_params *p, int t,
                            struct pf_term_derived *d) {
  const struct pf_term *tm = &p->term[t];
  const struct pf_site *st = &p->site[tm->site];
  const double rho = st->p[PF_SITE_RHO_B].value;
  const double P_ref = st->p[PF_SITE_P_REF].value;
  const double u_c = st->p[PF_SITE_U_C].value;
  const double sigma0 = tm->p[PF_TERM_SIGMA0].value;
  const double gamma = tm->p[PF_TERM_GAMMA].value;
  const double t0 = tm->p[PF_TERM_T0].value, t_b = tm->p[PF_TERM_T_B].value;
  const double L = tm->p[PF_TERM_L].value, h = tm->p[PF_TERM_H].value;
  const double z = tm->p[PF_TERM_Z].value, R0 = tm->p[PF_TERM_R0].value;
  const double kappa = tm->p[PF_TERM_KAPPA].value;
  /* Eq. (58): u_b = u_a fixes the effective viscosity. */
  d->mu_b_Pa_s = h * P_ref * sigma0 * t_b / (12.0 * R0 * gamma);
  /* Eq. (40). */
  d->C1_N_m = P_ref * sigma0 * h / (6.0 * gamma);
  d->C0_Pa_m = P_ref / R0;
  d->E_Pa = P_ref * R0 / (gamma * h) * (1.0 - pow(R0 * sigma0 / h, 2));
  /* Eq. (43) and Eq. (23). */
  d->u_a_m_s = sqrt(d->C1_N_m / (2.0 * rho * R0));
  d->u_b_m_s = sqrt(d->mu_b_Pa_s / (rho * t_b));
  /* Eq. (36). */
  d->u_ref_m_s = P_ref * R0 / d->mu_b_Pa_s;
  /* Eqs. (22)-(23). */
  d->u_0_m_s = L / t0;
  d->P_0_Pa = rho * d->u_0_m_s * d->u_0_m_s;
  d->De_b = t_b / t0;
  d->Re = rho * d->u_0_m_s * L / d->mu_b_Pa_s;
  d->U_b = d->u_b_m_s / d->u_0_m_s;
  d->U_c = u_c / d->u_0_m_s;
  d->k = d->U_c / d->U_b;
  d->beta = L / R0;
  d->zeta = kappa * d->beta; /* Eq. (26): kappa = zeta/beta */
  /* Eq. (24). */
  double ubdz = d->U_b * d->De_b * d->zeta;
  d->eps_b2 = 4.0 * ubdz * ubdz + d->k * d->k - 1.0;
  d->eps_b = d->eps_b2 > 0.0 ? sqrt(d->eps_b2) : NAN;
  d->tau_per_s = d->eps_b / (2.0 * t_b);
  d->eta_b = d->eps_b * z / (2.0 * t_b * d->u_b_m_s);
  d->front_s = z / d->u_b_m_s;
}

/* Eqs. (35), (37), (38), (57), (61): profile amplitudes at the wall. */
static void derive_profile(const struct pf_params *p, int t,
                           struct pf_term_derived *d) {
  const struct pf_term *tm = &p->term[t];
  const double n = tm->p[PF_TERM_N].value, kappa = tm->p[PF_TERM_KAPPA].value;
  const double R0 = tm->p[PF_TERM_R0].value, L = tm->p[PF_TERM_L].value;
  d->r_a = 1.0 + tm->p[PF_TERM_XI_M].value / R0;
  d->c_r = d->u_ref_m_s * pow(d->r_a, n) / (d->u_0_m_s * kappa * kappa);
  d->alpha_a = pf_profile_alpha(d, n, kappa, d->r_a);
  double j0a = pf_bessel_j0(kappa * d->r_a);
  d->dalpha_z_a = (n + 1.0) * d->c_r / d->r_a *
                  (-kappa * pf_bessel_j1(kappa * d->r_a) / j0a -
                   (n - 1.0) * pow(d->r_a, n - 2.0) / pow(d->r_a, n - 1.0));
  d->u_A_m_s = d->u_0_m_s * d->beta * d->alpha_a / d->r_a;
  d->xi_scale_m = L * d->alpha_a / d->U_b;
  d->tau_s_scale_Pa = d->mu_b_Pa_s * d->u_0_m_s / R0 * d->dalpha_z_a;
}

enum pf_status pf_term_derive(const struct pf_params *p, int t,
                              struct pf_term_derived *out, struct pf_error *err) {
  const struct pf_term *tm = &p->term[t];
  derive_material(p, t, out);
  if (!(out->eps_b2 > 0.0))
    return pf_error_set(err, PF_ERR_INVALID, p->file, tm->line,
                        "term %s: eps_b^2 = %.6g <= 0, but Eq. (24) needs eps_b > 0 "
                        "(raise kappa, t_b or u_b, or u_c)", tm->name, out->eps_b2);
  double kr = tm->p[PF_TERM_KAPPA].value * (1.0 + tm->p[PF_TERM_XI_M].value /
                                                      tm->p[PF_TERM_R0].value);
  if (fabs(pf_bessel_j0(kr)) < J0_MIN)
    return pf_error_set(err, PF_ERR_INVALID, p->file, tm->line,
                        "term %s: J_0(kappa r_a) = 0 at kappa r_a = %.6g; Eq. (35) "
                        "divides by it", tm->name, kr);
  derive_profile(p, t, out);
  if (!isfinite(out->u_A_m_s) || !isfinite(out->xi_scale_m) ||
      !isfinite(out->tau_s_scale_Pa))
    return pf_error_set(err, PF_ERR_INVALID, p->file, tm->line,
                        "term %s: the flow amplitude u_A (Eq. 38) is not finite",
                        tm->name);
  return PF_OK;
}

enum pf_status pf_model_check(const struct pf_params *p, struct pf_error *err) {
  struct pf_term_derived d;
  for (int t = 0; t < p->n_terms; t++) {
    enum pf_status st = pf_term_derive(p, t, &d, err);
    if (st != PF_OK) return st;
  }
  return PF_OK;
}
