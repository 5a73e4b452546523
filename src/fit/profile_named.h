/* profile_named.h: the global profiles of the parameters --profile NAME
 * names (internal; profile_named.c, docs/fitting.md). */
#ifndef PULSEFIT_PROFILE_NAMED_H
#define PULSEFIT_PROFILE_NAMED_H

#include "pulsefit/fit.h"

/* The whole fit each point runs: pf_fit_run, handed in by fit.c (calls
 * between the files of a layer run one way, scripts/check-layers.sh:
 * fit.c calls this file, this file calls back through the pointer). */
typedef enum pf_status (*pf_fit_fn)(const struct pf_params *start,
                                    const struct pf_fit_data *data, int n_data,
                                    const struct pf_fit_options *opt,
                                    struct pf_fit_result *res, struct pf_error *err);

/* The profile of every name of opt->profile_params that is a free
 * parameter of res (a fit of data with opt) into res->profiled; each a
 * series of whole fits (fit, i.e. pf_fit_run) with the parameter held, at most
 * PF_FIT_NAMED_PROFILE_FITS. Their cost is added to res's. A point better
 * than the fit is named in res->message. Returns PF_OK or PF_ERR_NOMEM. */
enum pf_status pf_run_profile_named(const struct pf_fit_data *data, int n_data,
                                    const struct pf_fit_options *opt, struct pf_fit_result *res,
                                    pf_fit_fn fit, struct pf_error *err);

#endif
