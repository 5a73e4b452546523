/* fit_velocity.h: the velocity rows of a fit (internal; fit_velocity.c).
 *
 * A measured flow-velocity beat of a site adds one residual row per
 * sample, after every pressure row:
 *   r_u = (sigma_P / sigma_u) (<u>(t) - u_measured(t)),
 * <u> the model's cross-section mean velocity (Eqs. 38, 60), so that the
 * sum of squares of all rows is sigma_P^2 [sum (r_P/sigma_P)^2 + sum
 * (r_u/sigma_u)^2] and stays in mmHg^2 (docs/fitting.md, "A velocity
 * channel"). <u> does not depend on the linear parameters (b1..b3, P_ref,
 * u_c): their variable projection (fit_problem.c) is solved on the
 * pressure rows alone; the velocity rows of its design are zero. */
#ifndef PULSEFIT_FIT_VELOCITY_H
#define PULSEFIT_FIT_VELOCITY_H

#include <stddef.h>

#include "pulsefit/fit.h"
#include "pulsefit/params.h"

struct fit_problem;
struct fv_set;

/* Checks the velocity channels of data (count, times, values) and the two
 * noise levels of opt. PF_ERR_INVALID with err naming the site. */
enum pf_status pf_fv_check(const struct pf_params *p, const struct pf_fit_data *data,
                           int n_data, const struct pf_fit_options *opt, struct pf_error *err);

/* Rows all velocity channels of data add. */
size_t pf_fv_rows(const struct pf_fit_data *data, int n_data);

/* Sets up fp->vel for the channels of data (rows from fp->n_rows on;
 * adds them to fp->n_rows), weight sigma_P / sigma_u at the defaults
 * (pf_fv_set_noise changes it). NULL, and no rows, without a channel.
 * Call before the problem's arrays are allocated. */
enum pf_status pf_fv_init(struct fit_problem *fp, const struct pf_fit_data *data, int n_data);

/* Frees fp->vel. */
void pf_fv_free(struct fit_problem *fp);

/* The weight sigma_P / sigma_u of the velocity rows, mmHg per m/s. */
void pf_fv_set_noise(struct fit_problem *fp, double sigma_p_mmhg, double sigma_u_m_s);
double pf_fv_weight(const struct fit_problem *fp);

/* The velocity rows of r at the term shapes pf_fp_residuals just set.
 * PF_ERR_DOMAIN when a value is not finite. */
enum pf_status pf_fv_residuals(struct fit_problem *fp, double *r);

/* The same rows from the forward model (pf_model_eval's u_m_s) at the
 * paper parameters p, weight w: an independent evaluation, for the
 * Jacobian in the paper's parameters (uncertainty.c). */
enum pf_status pf_fv_model_residuals(const struct pf_params *p, const struct pf_fit_data *data,
                                     int n_data, double w, double *r);

/* The objective of a reported fit in mmHg^2 (fit_velocity.h's rows): each
 * site's pressure SSR, plus w^2 times its velocity SSR (w = sigma_P /
 * sigma_u of opt; 0 for the pressure alone). Infinite for a failed fit. */
double pf_fv_result_ssr(const struct pf_fit_result *r, double w);

/* sigma_P / sigma_u of opt (0 when either is not positive). */
double pf_fv_opt_weight(const struct pf_fit_options *opt);

/* sigma_P of the objective: opt->noise_mmhg (--noise-mmHg) when given,
 * else PF_FIT_PRESSURE_SIGMA_DEFAULT_MMHG. */
double pf_fv_sigma_p_mmhg(const struct pf_fit_options *opt);

/* Velocity RMSE and largest |residual| (m/s) of data set d at p into q. */
enum pf_status pf_fv_site_quality(const struct pf_params *p, const struct pf_fit_data *d,
                                  struct pf_fit_site *q);

#endif
