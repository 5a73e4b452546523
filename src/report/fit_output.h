/* fit_output.h: the files a fit writes into its output directory:
 * STEM.json (the report), STEM.ini (the fitted parameter file, a valid
 * input of `pulsefit model` and `pulsefit fit`), STEM.residuals.csv and
 * STEM.png/.svg (data, fitted curve on the dense grid, decomposition and
 * residuals). Every file is written atomically. docs/formats.md. */
#ifndef PULSEFIT_FIT_OUTPUT_H
#define PULSEFIT_FIT_OUTPUT_H

#include <signal.h>
#include <stdio.h>

#include "pulsefit/fit.h"
#include "io/hash.h"
#include "report/plot.h"
#include "pulsefit/waveform.h"

#define PF_REPORT_SCHEMA_VERSION 1

/* One input of a fit, as the report describes it. */
struct pf_fit_input {
  const char *path;                  /* the recording */
  char sha256[PF_SHA256_HEX];        /* its hash */
  int site;                          /* site index in the params */
  const struct pf_beat *beat;        /* the beat that was fitted */
  const struct pf_input_report *rep; /* what the input layer found (may be NULL) */
};

/* One velocity recording of a fit, as the report describes it. */
struct pf_fit_velocity_input {
  const char *path;                  /* the file */
  char sha256[PF_SHA256_HEX];        /* its hash */
  int site;                          /* site index in the params */
  const struct pf_velocity_beat *beat; /* what was fitted (times from 0, m/s) */
};

/* What the report says about the run besides the result. */
struct pf_fit_run_info {
  const char *tool_version;          /* e.g. "0.1.0" */
  const char *params_path;           /* --params */
  char params_sha256[PF_SHA256_HEX]; /* its hash */
  const struct pf_fit_options *opt;  /* options used */
  int n_inputs;                      /* inputs */
  struct pf_fit_input input[PF_FIT_MAX_DATA]; /* one per site */
  int n_velocity;                    /* velocity recordings */
  struct pf_fit_velocity_input velocity[PF_FIT_MAX_DATA * PF_FIT_MAX_VELOCITY];
};

#define PF_FIT_CORR_LISTED 0.9 /* |r| above which a pair is listed (report, terminal) */

/* The definitions of chi2, redchi2, AIC and BIC, in words (the report's). */
const char *pf_fit_stats_definition(void);

/* "ok", "flagged", "not_converged" or "failed" of a --terms auto candidate. */
const char *pf_fit_term_model_status(const struct pf_fit_term_model *t);

/* The JSON report (schema_version PF_REPORT_SCHEMA_VERSION). NaN and Inf
 * are written as null with a "..._reason". */
enum pf_status pf_fit_write_report(FILE *f, const struct pf_fit_result *res,
                                   const struct pf_fit_run_info *info);

/* t_s,site,measured_mmHg,fitted_mmHg,residual_mmHg for every sample; with
 * velocity recordings also measured_m_s,fitted_m_s,residual_m_s, filled on
 * their rows (site "SITE.u", "SITE.u2", ...; docs/formats.md). */
enum pf_status pf_fit_write_residuals(FILE *f, const struct pf_fit_result *res,
                                      const struct pf_fit_run_info *info);

/* The picture of the fit. */
enum pf_status pf_fit_write_plot(const char *path, enum pf_plot_format fmt,
                                 const struct pf_fit_result *res,
                                 const struct pf_fit_run_info *info,
                                 struct pf_error *err);

/* The u_c profile of every site with a global profile, one panel each
 * (nothing is written when no site has one). */
enum pf_status pf_fit_write_profile_plot(const char *path, enum pf_plot_format fmt,
                                         const struct pf_fit_result *res,
                                         const struct pf_fit_run_info *info,
                                         struct pf_error *err);

/* Writes all four files as OUTDIR/STEM.{json,ini,residuals.csv,png|svg},
 * and STEM.u_c_profile.png|svg with a global u_c profile
 * (the plot is skipped for a failed fit), all or none (pf_fit_write_set). Refuses (PF_ERR_INVALID) to
 * write over an input or the parameter file. */
enum pf_status pf_fit_write_all(const char *outdir, const char *stem,
                                enum pf_plot_format fmt,
                                const struct pf_fit_result *res,
                                const struct pf_fit_run_info *info,
                                struct pf_error *err);

/* pf_fit_write_all, all or nothing: the files go to temporary files first
 * and are renamed into place only when all are written, so a failure
 * leaves none of the new set. *writing (may be NULL) is 1 while temporary
 * files exist; when *stop (may be NULL, set by a signal handler) is set
 * before the renames, nothing is published and PF_ERR_IO returned. */
enum pf_status pf_fit_write_set(const char *outdir, const char *stem,
                                enum pf_plot_format fmt,
                                const struct pf_fit_result *res,
                                const struct pf_fit_run_info *info,
                                const volatile sig_atomic_t *stop,
                                volatile sig_atomic_t *writing, struct pf_error *err);

/* "ok", "not_converged" or "failed". */
const char *pf_fit_status_name(enum pf_fit_status s);

#endif
