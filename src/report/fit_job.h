/* fit_job.h: one fit end to end, as `pulsefit fit` and `pulsefit batch` run
 * it: read each recording's representative beat (resampled to 128 Hz when
 * faster than 192 Hz, or to a given rate), hash the inputs and the
 * parameter file, fit, create the output directory and write
 * OUTDIR/STEM.{json,ini,residuals.csv,png|svg} atomically. Reentrant: a job
 * owns all its state, so jobs may run in parallel threads. */
#ifndef PULSEFIT_FIT_JOB_H
#define PULSEFIT_FIT_JOB_H

#include <signal.h>
#include <stddef.h>

#include "pulsefit/fit.h"
#include "report/fit_output.h"
#include "report/plot.h"
#include "pulsefit/waveform.h"

/* Where a job stopped when it failed. */
enum pf_job_stage {
  PF_JOB_DONE = 0,   /* no failure: the outputs are written */
  PF_JOB_READ,       /* reading or resampling an input */
  PF_JOB_FIT,        /* hashing or pf_fit_run refused the input */
  PF_JOB_OUTDIR,     /* the output directory cannot be created */
  PF_JOB_WRITE       /* an output file cannot be written */
};

/* One recording of a job. */
struct pf_job_input {
  const char *path;            /* the file (caller-owned) */
  int site;                    /* its site index in the params */
  struct pf_beat *beat;        /* its beat once loaded (job-owned) */
  struct pf_input_report rep;  /* what the reader found */
};

/* One velocity recording of a job (`pulsefit fit SITE.u=FILE`). */
struct pf_job_velocity {
  const char *path;                /* the file (caller-owned) */
  int site;                        /* its site index (a site with a pressure input) */
  struct pf_velocity_beat *beat;   /* once loaded (job-owned) */
};
#define PF_JOB_MAX_VELOCITY (PF_FIT_MAX_DATA * PF_FIT_MAX_VELOCITY)

/* One fit: what to read, how to fit and where to write. */
struct pf_fit_job {
  const char *params_path;           /* the parameter file (hashed) */
  const struct pf_params *params;    /* it, read */
  const struct pf_fit_options *fo;   /* fit options */
  const struct pf_read_opts *ro;     /* input options (NULL = detect) */
  double resample_hz;                /* < 0 automatic, 0 never, else Hz */
  const char *outdir;                /* output directory (created if missing) */
  enum pf_plot_format plot_fmt;      /* format of the plot */
  const char *tool_version;          /* for the report */
  int n_inputs;                      /* 1 .. PF_FIT_MAX_DATA */
  struct pf_job_input input[PF_FIT_MAX_DATA]; /* the recordings */
  int n_velocity;                    /* velocity recordings, 0 .. PF_JOB_MAX_VELOCITY */
  struct pf_job_velocity velocity[PF_JOB_MAX_VELOCITY]; /* in argument order */
  struct pf_fit_run_info info;       /* hashes and inputs, filled by the run */
  char stem[512];                    /* STEM of the outputs, filled by the run */
  const volatile sig_atomic_t *stop; /* NULL, or set by a signal handler: publish nothing */
  volatile sig_atomic_t *writing;    /* NULL, or 1 while the job's temporary files exist */
};

/* The rate a beat of rate_hz is resampled to under resample_hz (< 0
 * automatic: 128 Hz when faster than 192 Hz), or 0 for "leave it". */
double pf_fit_job_target_rate(double resample_hz, double rate_hz);

/* Reads in->path into in->beat and in->rep (pf_beat_read), resampled as
 * pf_fit_job_target_rate says. Errors as pf_beat_read; a failed resample
 * is reported with the file. in->beat is NULL on failure. */
enum pf_status pf_fit_job_load(struct pf_job_input *in,
                               const struct pf_read_opts *ro,
                               double resample_hz, struct pf_error *err);

/* Reads v->path into v->beat (pf_velocity_read). v->beat is NULL on failure. */
enum pf_status pf_fit_job_load_velocity(struct pf_job_velocity *v, struct pf_error *err);

/* STEM: each input's name without directory and extension, joined by
 * '+' for a joint fit. */
void pf_fit_job_make_stem(const struct pf_job_input *in, int n, char *stem,
                          size_t size);

/* Creates directory dir, and its missing parents, unless it exists.
 * PF_ERR_IO (err names the directory) when one cannot be made or is not a
 * directory. */
enum pf_status pf_fit_job_ensure_dir(const char *dir, struct pf_error *err);

/* With every input loaded: hashes, fits (into res, caller-allocated with
 * pf_fit_result_alloc), creates the output directory and writes the four
 * files. *stage (may be NULL) says where it failed. Returns the failing
 * status (err set) or PF_OK; PF_OK with res->status != PF_FIT_OK is a fit
 * that did not converge or could not be fitted, whose report is written. */
enum pf_status pf_fit_job_fit_write(struct pf_fit_job *job,
                                    struct pf_fit_result *res,
                                    enum pf_job_stage *stage,
                                    struct pf_error *err);

/* The whole job: loads every input (pf_fit_job_load), then
 * pf_fit_job_fit_write. Same returns. Release with pf_fit_file_job_release. */
enum pf_status pf_fit_file_job(struct pf_fit_job *job, struct pf_fit_result *res,
                               enum pf_job_stage *stage, struct pf_error *err);

/* Frees the beats of job; harmless on a job never run. */
void pf_fit_file_job_release(struct pf_fit_job *job);

#endif
