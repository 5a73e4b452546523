/* fit_job.c: one fit end to end (read, resample, hash, fit, write), shared
 * by `pulsefit fit` and `pulsefit batch`. See fit_job.h. */
#include "report/fit_job.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#define PF_JOINT_PERIOD_TOL 1.10 /* the beats of a joint fit may differ by 10 % in length */

#include "io/hash.h"
#include "pulsefit/model.h"

double pf_fit_job_target_rate(double resample_hz, double rate_hz) {
  double target = resample_hz < 0 ? (rate_hz > 192 ? 128 : 0) : resample_hz;
  if (target > 0 && fabs(target - rate_hz) > 1e-9 * target) return target;
  return 0;
}

enum pf_status pf_fit_job_load(struct pf_job_input *in, const struct pf_read_opts *ro,
                               double resample_hz, struct pf_error *err) {
  in->beat = NULL;
  enum pf_status st = pf_beat_read(in->path, ro, &in->beat, &in->rep, err);
  if (st != PF_OK) return st;
  double target = pf_fit_job_target_rate(resample_hz, in->beat->rate_hz);
  if (target > 0) {
    struct pf_beat *r = NULL;
    if ((st = pf_beat_resample(in->beat, target, &r)) != PF_OK) {
      pf_beat_free(in->beat);
      in->beat = NULL;
      return pf_error_set(err, st, in->path, 0, "cannot resample to %g Hz", target);
    }
    pf_beat_free(in->beat);
    in->beat = r;
  }
  return PF_OK;
}

enum pf_status pf_fit_job_load_velocity(struct pf_job_velocity *v, struct pf_error *err) {
  v->beat = NULL;
  return pf_velocity_read(v->path, &v->beat, err);
}

void pf_fit_job_make_stem(const struct pf_job_input *in, int n, char *stem, size_t size) {
  stem[0] = '\0';
  for (int i = 0; i < n; i++) {
    const char *b = strrchr(in[i].path, '/');
    b = b ? b + 1 : in[i].path;
    char part[256];
    snprintf(part, sizeof part, "%s", b);
    char *dot = strrchr(part, '.');
    if (dot && dot != part) *dot = '\0';
    size_t len = strlen(stem);
    snprintf(stem + len, size - len, "%s%s", i ? "+" : "", part);
  }
}

/* One directory level (its parent exists). */
static enum pf_status ensure_one(const char *dir, struct pf_error *err) {
  struct stat st;
  if (stat(dir, &st) == 0) {
    if (S_ISDIR(st.st_mode)) return PF_OK;
    return pf_error_set(err, PF_ERR_IO, dir, 0, "output path exists and is not a directory");
  }
  if (mkdir(dir, 0755) != 0 && !(errno == EEXIST && stat(dir, &st) == 0 && S_ISDIR(st.st_mode)))
    return pf_error_set(err, PF_ERR_IO, dir, 0, "cannot create output directory: %s",
                        strerror(errno));
  return PF_OK;
}

enum pf_status pf_fit_job_ensure_dir(const char *dir, struct pf_error *err) {
  char p[4096];
  if (snprintf(p, sizeof p, "%s", dir) >= (int)sizeof p)
    return pf_error_set(err, PF_ERR_IO, dir, 0, "output path is too long");
  for (char *c = p + 1; *c; c++) {
    if (*c != '/' || c[-1] == '/') continue;
    *c = '\0';
    enum pf_status st = ensure_one(p, err);
    *c = '/';
    if (st != PF_OK) return st;
  }
  return ensure_one(p, err);
}

/* Fills job->info (tool, params and input hashes) and runs the fit. */
static enum pf_status hash_and_fit(struct pf_fit_job *job, struct pf_fit_result *res,
                                   struct pf_error *err) {
  struct pf_fit_run_info *info = &job->info;
  struct pf_fit_data data[PF_FIT_MAX_DATA];
  memset(info, 0, sizeof *info);
  info->tool_version = job->tool_version;
  info->params_path = job->params_path;
  info->opt = job->fo;
  info->n_inputs = job->n_inputs;
  enum pf_status st = pf_sha256_file(job->params_path, info->params_sha256, err);
  /* The velocity recordings, grouped by the data set of their site. */
  struct pf_fit_velocity vel[PF_JOB_MAX_VELOCITY];
  int nv = 0;
  for (int i = 0; i < job->n_inputs && st == PF_OK; i++) {
    struct pf_job_input *in = &job->input[i];
    data[i] = (struct pf_fit_data){in->site, in->beat, &in->rep, 0, vel + nv};
    info->input[i] = (struct pf_fit_input){in->path, "", in->site, in->beat, &in->rep};
    st = pf_recording_sha256(in->path, info->input[i].sha256, err); /* .dat files too */
    for (int k = 0; k < job->n_velocity && st == PF_OK; k++) {
      const struct pf_job_velocity *v = &job->velocity[k];
      if (v->site != in->site) continue;
      vel[nv] = (struct pf_fit_velocity){v->beat->n, v->beat->t_s, v->beat->u_m_s};
      info->velocity[nv] = (struct pf_fit_velocity_input){v->path, "", v->site, v->beat};
      st = pf_sha256_file(v->path, info->velocity[nv].sha256, err);
      nv++;
      data[i].n_velocity++;
    }
  }
  info->n_velocity = nv;
  if (st == PF_OK) st = pf_fit_run(job->params, data, job->n_inputs, job->fo, res, err);
  return st;
}

/* A joint fit is of one heartbeat at two sites: beat periods more than
 * 10 % apart mean a beat was misread (a dicrotic wave taken for a beat) or
 * the files are not of one recording. */
static enum pf_status check_velocity(struct pf_fit_job *job, struct pf_error *err);
static enum pf_status check_joint_periods(struct pf_fit_job *job, struct pf_error *err) {
  enum pf_status vs = check_velocity(job, err);
  if (vs != PF_OK) return vs;
  for (int i = 1; i < job->n_inputs; i++) {
    double a = job->input[0].beat->period_s, b = job->input[i].beat->period_s;
    if (fmax(a, b) > PF_JOINT_PERIOD_TOL * fmin(a, b))
      return pf_error_set(err, PF_ERR_INVALID, job->input[i].path, 0,
                          "its beat lasts %.3f s (HR %.0f/min), the beat of %s %.3f s (HR "
                          "%.0f/min): more than 10 %% apart, so not one heartbeat at two "
                          "sites; check both recordings with `pulsefit inspect`",
                          b, 60 / b, job->input[0].path, a, 60 / a);
  }
  return PF_OK;
}

/* A velocity recording belongs to a site with a pressure recording, at
 * most PF_FIT_MAX_VELOCITY per site, and is a beat of the same length as
 * that site's pressure beat within 10% (docs/fitting.md, "A velocity
 * channel": both start at t = 0, the pressure beat's foot). */
static enum pf_status check_velocity(struct pf_fit_job *job, struct pf_error *err) {
  for (int k = 0; k < job->n_velocity; k++) {
    const struct pf_job_velocity *v = &job->velocity[k];
    const struct pf_job_input *in = NULL;
    int count = 0;
    for (int i = 0; i < job->n_inputs; i++)
      if (job->input[i].site == v->site) in = &job->input[i];
    for (int j = 0; j <= k; j++) count += job->velocity[j].site == v->site;
    const char *site = job->params->site[v->site].name;
    if (in == NULL)
      return pf_error_set(err, PF_ERR_INVALID, v->path, 0,
                          "a velocity recording of site %s, but no pressure recording of %s "
                          "is given (write %s=PRESSURE.csv too)", site, site, site);
    if (count > PF_FIT_MAX_VELOCITY)
      return pf_error_set(err, PF_ERR_INVALID, v->path, 0,
                          "more than %d velocity recordings of site %s", PF_FIT_MAX_VELOCITY,
                          site);
    double a = in->beat->period_s, b = v->beat->period_s;
    if (fmax(a, b) > PF_JOINT_PERIOD_TOL * fmin(a, b))
      return pf_error_set(err, PF_ERR_INVALID, v->path, 0,
                          "its velocity beat lasts %.3f s, the pressure beat of %s %.3f s: "
                          "more than 10 %% apart, so not one heartbeat (a velocity file is "
                          "one beat from its foot; docs/formats.md)", b, in->path, a);
  }
  return PF_OK;
}

/* The model at the parameter file's own values must be finite over each
 * beat, as `pulsefit model` requires: else the fit searched from nowhere
 * and its outputs failed as "cannot write output: model domain error"
 * (exit 1; in a batch a write failure, refitted by every --resume). */
static enum pf_status check_start_model(struct pf_fit_job *job, struct pf_error *err) {
  for (int i = 0; i < job->n_inputs; i++) {
    const struct pf_beat *b = job->input[i].beat;
    struct pf_model m;
    enum pf_status st = pf_model_init(&m, job->params, job->input[i].site, err);
    if (st != PF_OK) return st;
    double *p = malloc(b->n * sizeof *p);
    if (p == NULL) return pf_error_set(err, PF_ERR_NOMEM, job->input[i].path, 0, "out of memory");
    struct pf_model_out o = {.P_mmHg = p};
    st = pf_model_eval(&m, b->t_s, b->n, &o);
    free(p);
    if (st != PF_OK)
      return pf_error_set(err, PF_ERR_INVALID, job->params_path, 0,
                          "the model is not finite at these parameters over the beat of %s "
                          "(check the values with `pulsefit model`)", job->input[i].path);
  }
  return PF_OK;
}

enum pf_status pf_fit_job_fit_write(struct pf_fit_job *job, struct pf_fit_result *res,
                                    enum pf_job_stage *stage, struct pf_error *err) {
  enum pf_job_stage where = PF_JOB_READ;
  enum pf_status st = check_joint_periods(job, err);
  if (st == PF_OK) st = check_start_model(job, err);
  if (st == PF_OK) {
    where = PF_JOB_FIT;
    st = hash_and_fit(job, res, err);
  }
  pf_fit_job_make_stem(job->input, job->n_inputs, job->stem, sizeof job->stem);
  if (st == PF_OK) {
    where = PF_JOB_OUTDIR;
    st = pf_fit_job_ensure_dir(job->outdir, err);
  }
  if (st == PF_OK) {
    where = PF_JOB_WRITE;
    st = pf_fit_write_set(job->outdir, job->stem, job->plot_fmt, res, &job->info, job->stop,
                          job->writing, err);
  }
  if (stage) *stage = st == PF_OK ? PF_JOB_DONE : where;
  return st;
}

enum pf_status pf_fit_file_job(struct pf_fit_job *job, struct pf_fit_result *res,
                               enum pf_job_stage *stage, struct pf_error *err) {
  for (int i = 0; i < job->n_inputs; i++) {
    enum pf_status st = pf_fit_job_load(&job->input[i], job->ro, job->resample_hz, err);
    if (st != PF_OK) {
      pf_fit_job_make_stem(job->input, job->n_inputs, job->stem, sizeof job->stem);
      if (stage) *stage = PF_JOB_READ;
      return st;
    }
  }
  for (int k = 0; k < job->n_velocity; k++) {
    enum pf_status st = pf_fit_job_load_velocity(&job->velocity[k], err);
    if (st != PF_OK) {
      pf_fit_job_make_stem(job->input, job->n_inputs, job->stem, sizeof job->stem);
      if (stage) *stage = PF_JOB_READ;
      return st;
    }
  }
  return pf_fit_job_fit_write(job, res, stage, err);
}

void pf_fit_file_job_release(struct pf_fit_job *job) {
  for (int i = 0; i < job->n_inputs; i++) {
    pf_beat_free(job->input[i].beat);
    job->input[i].beat = NULL;
  }
  for (int k = 0; k < job->n_velocity; k++) {
    pf_velocity_free(job->velocity[k].beat);
    job->velocity[k].beat = NULL;
  }
}
