/* test_velocity.c: a measured flow-velocity channel fitted with the
 * pressure (fit_velocity.c, docs/fitting.md "A velocity channel"): the
 * rows against an independent evaluation with the forward model (its
 * <u> of Eq. 60, its P of Eq. 21) and the weights written out; u_c
 * recovered from a synthetic beat where pressure alone barely fixes it;
 * bad velocity data refused. */
#include <math.h>
#include <stdio.h>
#include <unistd.h>
#include <stdlib.h>
#include <string.h>

#include "helpers.h"
#include "base/util.h"
#include "fit/fit_problem.h"
#include "fit/fit_velocity.h"
#include "pulsefit/fit.h"
#include "pulsefit/model.h"
#include "pulsefit/recover.h"
#include "pulsefit/synth.h"

#define RECOVERY "fits/recovery-aorta.ini"

static struct pf_params *load(void) {
  struct pf_params *p = malloc(sizeof *p);
  struct pf_error err;
  assert_non_null(p);
  assert_int_equal(pf_params_read_file(RECOVERY, p, &err), PF_OK);
  return p;
}

/* A weak-flow variant of the recovery preset: peak flow ~0.4 m/s, so the
 * Bernoulli term is ~1 mmHg and pressure alone pins u_c poorly. */
static struct pf_params *weak_flow(void) {
  struct pf_params *p = load();
  p->term[0].p[PF_TERM_C].value *= 0.25;
  return p;
}

/* The forward model's <u> of site 0 of p at n times t (rate_hz from
 * t0_s), plus noise sd (seeded), into t and u. */
static void velocity_of(const struct pf_params *p, double rate_hz, double t0_s, size_t n,
                        double sd, unsigned long long seed, double *t, double *u) {
  struct pf_model m;
  struct pf_error err;
  assert_int_equal(pf_model_init(&m, p, 0, &err), PF_OK);
  for (size_t j = 0; j < n; j++) t[j] = t0_s + (double)j / rate_hz;
  struct pf_model_out o = {.u_m_s = u};
  assert_int_equal(pf_model_eval(&m, t, n, &o), PF_OK);
  struct pf_rng r;
  pf_rng_seed(&r, seed, PF_RNG_STREAM_SYNTH);
  for (size_t j = 0; j < n; j++) u[j] += sd * pf_rng_normal(&r);
}

static const struct pf_fit_param *param(const struct pf_fit_result *r, const char *q) {
  for (int i = 0; i < r->n_free; i++)
    if (strcmp(r->param[i].qname, q) == 0) return &r->param[i];
  fail_msg("no free parameter %s", q);
  return NULL;
}

/* The fit problem's rows at its start point against the forward model:
 * pressure rows P(Eq. 21) - data in mmHg, velocity rows
 * (sigma_P/sigma_u)(<u>(Eq. 60) - data), and the sum of squares against
 * sigma_P^2 [sum (r_P/sigma_P)^2 + sum (r_u/sigma_u)^2] written out. */
static void test_rows_match_the_forward_model_and_the_weighted_objective(void **state) {
  (void)state;
  struct pf_params *p = weak_flow(), *q = malloc(sizeof *q);
  struct pf_beat *b = NULL;
  struct pf_error err;
  assert_int_equal(pf_synth_beat(p, 0, 128, 0.8, 0.5, 3, &b, &err), PF_OK);
  enum { NV = 70 };
  double t[NV], u[NV]; /* 90 Hz, another grid than the pressure's */
  velocity_of(p, 90, 0.004, NV, 0.03, 5, t, u);
  struct pf_fit_velocity v = {NV, t, u};
  struct pf_fit_data d = {0, b, NULL, 1, &v};
  struct fit_problem *fp = calloc(1, sizeof *fp);
  assert_int_equal(pf_fp_init(fp, p, &d, 1, 3.14159265358979 * 128 / 8, &err), PF_OK);
  assert_int_equal(fp->n_rows, b->n + NV);
  const double sp = 0.7, su = 0.05;
  pf_fv_set_noise(fp, sp, su);
  double y[PF_FIT_MAX_FREE], *r = malloc(sizeof(double) * fp->n_rows);
  pf_fp_start_unit(fp, y);
  y[0] = 0.9 * y[0] + 0.05; /* off the start a little */
  assert_int_equal(pf_fp_residuals(fp, y, r), PF_OK);
  assert_int_equal(pf_fp_write_params(fp, q), PF_OK);
  /* Independent: the forward model at the mapped parameters. */
  struct pf_model m;
  assert_int_equal(pf_model_init(&m, q, 0, &err), PF_OK);
  double *P = malloc(sizeof(double) * b->n), U[NV];
  struct pf_model_out o = {.P_mmHg = P};
  assert_int_equal(pf_model_eval(&m, b->t_s, b->n, &o), PF_OK);
  struct pf_model_out ou = {.u_m_s = U};
  assert_int_equal(pf_model_eval(&m, t, NV, &ou), PF_OK);
  double chi2 = 0, ssr = 0, umax = 0;
  for (size_t j = 0; j < b->n; j++) {
    assert_near(r[j], P[j] - b->p_mmhg[j], 1e-6);
    chi2 += pow((P[j] - b->p_mmhg[j]) / sp, 2);
  }
  for (size_t j = 0; j < NV; j++) {
    umax = fmax(umax, fabs(U[j]));
    assert_near(r[b->n + j] / (sp / su), U[j] - u[j], 1e-8);
    chi2 += pow((U[j] - u[j]) / su, 2);
  }
  assert_true(umax > 0.2); /* the flow is there, not a trivial zero */
  for (size_t j = 0; j < fp->n_rows; j++) ssr += r[j] * r[j];
  assert_close(ssr, sp * sp * chi2, 1e-7);
  free(P);
  free(r);
  pf_fp_free(fp);
  free(fp);
  free(q);
  free(p);
  pf_beat_free(b);
}

/* Pressure alone against pressure + velocity on the weak-flow beat,
 * both fitted from the truth: with velocity u_c is within 3% and its
 * standard error below 5% and several times smaller (measured: 1.995 +-
 * 1.239 from pressure, 1.480 +- 0.063 with velocity; truth 1.5). */
static void test_velocity_channel_pins_u_c(void **state) {
  (void)state;
  struct pf_params *p = weak_flow();
  struct pf_beat *b = NULL;
  struct pf_error err;
  assert_int_equal(pf_synth_beat(p, 0, 128, 0.8, 0.5, 11, &b, &err), PF_OK);
  enum { NV = 102 };
  double t[NV], u[NV];
  velocity_of(p, 128, 0, NV, 0.03, 13, t, u);
  struct pf_fit_velocity v = {NV, t, u};
  struct pf_fit_options o;
  pf_fit_options_init(&o);
  o.n_starts = 1;
  o.staged = 0;
  o.profile_u_c = PF_FIT_PROFILE_OFF;
  o.confirm_runs = 0;
  struct pf_fit_result *rp = pf_fit_result_alloc(), *rv = pf_fit_result_alloc();
  struct pf_fit_data dp = {0, b, NULL, 0, NULL}, dv = {0, b, NULL, 1, &v};
  assert_int_equal(pf_fit_run(p, &dp, 1, &o, rp, &err), PF_OK);
  assert_int_equal(pf_fit_run(p, &dv, 1, &o, rv, &err), PF_OK);
  double truth = p->site[0].p[PF_SITE_U_C].value;
  const struct pf_fit_param *up = param(rp, "aorta.u_c"), *uv = param(rv, "aorta.u_c");
  print_message("u_c truth %.4f: pressure %.4f +- %.4f, with velocity %.4f +- %.4f; "
                "velocity RMSE %.4f m/s\n", truth, up->value, up->stderr_, uv->value,
                uv->stderr_, rv->site[0].velocity_rmse_m_s);
  assert_true(fabs(uv->value - truth) <= 0.03 * truth);
  assert_true(uv->stderr_ < 0.3 * up->stderr_);
  assert_true(uv->stderr_ < 0.05 * truth);
  /* The velocity residuals are at the noise level: RMSE ~ 0.03 m/s. */
  assert_int_equal(rv->site[0].n_velocity, 1);
  assert_int_equal(rv->site[0].velocity_n, NV);
  assert_true(rv->site[0].velocity_rmse_m_s > 0.02 && rv->site[0].velocity_rmse_m_s < 0.04);
  assert_true(isnan(rp->site[0].velocity_rmse_m_s));
  /* The fit's own bookkeeping (tries, confirmation) is of the whole
   * objective: pressure SSR + (sigma_P/sigma_u)^2 velocity SSR over all
   * rows, not of the pressure alone. */
  double w = 0.5 / 0.03, full = pow(rv->site[0].rmse_mmhg, 2) * (double)b->n +
                                 w * w * pow(rv->site[0].velocity_rmse_m_s, 2) * NV;
  assert_close(pow(rv->try_rmse_mmhg[0], 2) * (double)(b->n + NV), full, 1e-9);
  pf_fit_result_free(rp);
  pf_fit_result_free(rv);
  pf_beat_free(b);
  free(p);
}

static void test_bad_velocity_data_is_refused(void **state) {
  (void)state;
  struct pf_params *p = load();
  struct pf_beat *b = NULL;
  struct pf_error err;
  assert_int_equal(pf_synth_beat(p, 0, 128, 0.8, 0.5, 1, &b, &err), PF_OK);
  double t[8] = {0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7}, u[8] = {0, 0.5, 0.8, 0.6, 0.3, 0.1, 0, 0};
  struct pf_fit_options o;
  pf_fit_options_init(&o);
  o.n_starts = 1;
  o.profile_u_c = PF_FIT_PROFILE_OFF;
  struct pf_fit_result *r = pf_fit_result_alloc();
  struct pf_fit_velocity v = {8, t, u};
  struct pf_fit_data d = {0, b, NULL, 1, &v};
  t[3] = 0.2; /* not increasing */
  assert_int_equal(pf_fit_run(p, &d, 1, &o, r, &err), PF_ERR_INVALID);
  assert_non_null(strstr(err.msg, "increasing"));
  t[3] = 0.3;
  u[2] = NAN;
  assert_int_equal(pf_fit_run(p, &d, 1, &o, r, &err), PF_ERR_INVALID);
  u[2] = 0.8;
  v.n = 3;
  assert_int_equal(pf_fit_run(p, &d, 1, &o, r, &err), PF_ERR_INVALID);
  assert_non_null(strstr(err.msg, "at least 4"));
  v.n = 8;
  o.velocity_noise_m_s = 0;
  assert_int_equal(pf_fit_run(p, &d, 1, &o, r, &err), PF_ERR_INVALID);
  assert_non_null(strstr(err.msg, "noise"));
  o.velocity_noise_m_s = 0.03;
  d.n_velocity = PF_FIT_MAX_VELOCITY + 1;
  assert_int_equal(pf_fit_run(p, &d, 1, &o, r, &err), PF_ERR_INVALID);
  pf_fit_result_free(r);
  pf_beat_free(b);
  free(p);
}

static const struct pf_fit_param *param_of_case(const struct pf_recover_case *c, const char *q) {
  for (int i = 0; i < c->n_param; i++)
    if (strcmp(c->param[i].qname, q) == 0) return &c->param[i];
  fail_msg("no free parameter %s", q);
  return NULL;
}

/* The benchmark's velocity channel (recover --random N --velocity-noise):
 * fitted at the noise level, and the case's sums of squares count it. */
static void test_random_case_with_a_velocity_channel(void **state) {
  (void)state;
  struct pf_recover_random_opts o;
  pf_recover_random_opts_init(&o);
  assert_true(o.velocity_noise_m_s == 0);
  o.velocity_noise_m_s = 0.03;
  o.fit.profile_u_c = PF_FIT_PROFILE_OFF;
  o.fit.confirm_runs = 0;
  struct pf_recover_case *c = malloc(sizeof *c);
  struct pf_error err;
  assert_int_equal(pf_recover_random_case(&o, 0, c, &err), PF_OK);
  assert_int_equal(c->site[0].n_velocity, 1);
  assert_true(c->site[0].velocity_n >= 80);
  print_message("case 0: velocity RMSE %.4f m/s, status %d, ssr %.4g ref %.4g\n",
                c->site[0].velocity_rmse_m_s, c->status, c->ssr_fit, c->ssr_ref);
  assert_true(c->site[0].velocity_rmse_m_s > 0.015 && c->site[0].velocity_rmse_m_s < 0.045);
  /* ssr_truth = pressure noise + (0.5/0.03)^2 velocity noise: about
   * n (0.25 + 0.25) mmHg^2, twice the pressure's alone. */
  double n = (double)c->site[0].n;
  assert_true(c->ssr_truth > 0.35 * n && c->ssr_truth < 0.65 * n);
  /* u_c's standard error at the truth (the reference fit's): the case's
   * fit ends at the same optimum (ssr within 1%), so its own u_c stderr
   * is an independent evaluation at nearly the same point. */
  const struct pf_fit_param *uc = param_of_case(c, "aorta.u_c");
  print_message("case 0: u_c se at the truth %.4g, at the fit %.4g m/s\n", c->u_c_se_truth[0],
                uc->stderr_);
  assert_true(isfinite(c->u_c_se_truth[0]) && c->u_c_se_truth[0] > 0);
  if (c->optimum)
    assert_true(c->u_c_se_truth[0] > 0.7 * uc->stderr_ && c->u_c_se_truth[0] < 1.4 * uc->stderr_);
  assert_true(isnan(c->u_c_se_truth[1]));
  free(c);
}

/* Writes text to a new file in a fresh folder; returns its path (static). */
static const char *write_tmp(const char *name, const char *text) {
  static char dir[64] = "", path[128];
  if (dir[0] == '\0') {
    snprintf(dir, sizeof dir, "/tmp/pf_vel_XXXXXX");
    assert_non_null(mkdtemp(dir));
  }
  snprintf(path, sizeof path, "%s/%s", dir, name);
  FILE *f = fopen(path, "w");
  assert_non_null(f);
  fputs(text, f);
  fclose(f);
  return path;
}

/* Units from the header (m/s, cm/s, ms times) and from the magnitude. */
static void test_velocity_units_are_detected(void **state) {
  (void)state;
  struct pf_velocity_beat *v = NULL;
  struct pf_error err;
  const char *cases[][2] = {
      {"time_s,velocity_m_s\n0.1,0\n0.2,0.5\n0.3,1.2\n0.4,0.4\n", "m/s"},
      {"t (ms),u (cm/s)\n100,0\n200,50\n300,120\n400,40\n", "cm/s"},
      {"time_s;velocity [cm/s]\n0;0\n0,1;50\n0,2;120\n0,3;40\n", "cm/s"},
      {"0,0\n0.1,0.5\n0.2,1.2\n0.3,0.4\n", "m/s"},      /* no header: magnitude */
      {"t,u\n0,0\n0.1,50\n0.2,120\n0.3,40\n", "cm/s"},  /* no unit: magnitude */
  };
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    const char *path = write_tmp("v.csv", cases[i][0]);
    if (pf_velocity_read(path, &v, &err) != PF_OK) fail_msg("case %zu: %s", i, err.msg);
    assert_string_equal(v->unit, cases[i][1]);
    assert_int_equal(v->unit_from_magnitude, i >= 3);
    assert_int_equal(v->n, 4);
    assert_near(v->t_s[0], 0, 1e-15); /* the first sample is t = 0 */
    assert_near(v->t_s[3], 0.3, 1e-12);
    assert_near(v->u_m_s[2], 1.2, 1e-12); /* in m/s */
    assert_near(v->period_s, 0.4, 1e-12);
    pf_velocity_free(v);
  }
}

/* Bad velocity files: one error naming the file (and line), nothing read. */
static void test_bad_velocity_files_are_refused(void **state) {
  (void)state;
  struct pf_velocity_beat *v = NULL;
  struct pf_error err;
  const char *cases[][2] = {
      {"t,u\n0,0\n0.1,5\n0.2,6\n0.3,4\n", "could be m/s or cm/s"},  /* ambiguous */
      {"t,u (km/h)\n0,0\n0.1,1\n0.2,2\n0.3,1\n", "unknown velocity unit 'km/h'"},
      {"t,u_m_s\n0,0\n0.1,50\n0.2,120\n0.3,40\n", "not an arterial mean velocity"},
      {"t,u\n0,0\n0.1,0.5\n0.1,1\n0.3,0.4\n", "is not after"},
      {"t,u\n0,0\n0.1,abc\n", "not a finite number"},
      {"t,u\n0,0\n0.1,0.5\n", "at least 4"},
      {"time_s,pressure_mmHg\n0,80\n0.1,90\n0.2,100\n0.3,90\n", "no velocity column"},
  };
  for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
    const char *path = write_tmp("bad.csv", cases[i][0]);
    enum pf_status st = pf_velocity_read(path, &v, &err);
    if (st == PF_OK) fail_msg("case %zu read", i);
    assert_null(v);
    if (strstr(err.msg, cases[i][1]) == NULL) fail_msg("case %zu: '%s'", i, err.msg);
  }
  /* The CLI: the one-line error, exit 3 (invalid input), nothing written. */
  char bad[160], ppath[160], out[200], varg[200];
  snprintf(bad, sizeof bad, "%s", write_tmp("amb.csv", cases[0][0]));
  snprintf(ppath, sizeof ppath, "%s", write_tmp("P0.csv", ""));
  struct pf_params *p = load();
  struct pf_beat *b = NULL;
  assert_int_equal(pf_synth_beat(p, 0, 128, 0.8, 0.5, 1, &b, &err), PF_OK);
  assert_int_equal(pf_beat_write_csv(b, ppath, &err), PF_OK);
  snprintf(out, sizeof out, "%s.out", bad);
  snprintf(varg, sizeof varg, "aorta.u=%s", bad);
  struct pf_run r = pf_run_cli("fit", ppath, varg, "--params", RECOVERY, "-o", out, "--profile",
                               "off", NULL);
  assert_int_equal(r.status, 3);
  assert_non_null(strstr(r.err, "amb.csv"));
  assert_non_null(strstr(r.err, "could be m/s or cm/s"));
  assert_int_equal(access(out, F_OK), -1); /* nothing written, the folder removed */
  pf_run_free(&r);
  /* A velocity recording of a site without a pressure recording. */
  r = pf_run_cli("fit", "radial.u=x.csv", "--params", RECOVERY, "-o", out, NULL);
  assert_int_equal(r.status, 2);
  pf_run_free(&r);
  pf_beat_free(b);
  free(p);
}

/* pulsefit fit P.csv aorta.u=U.csv: the report, the residual columns and
 * the terminal line of the velocity channel. */
static void test_cli_fit_with_a_velocity_recording(void **state) {
  (void)state;
  struct pf_params *p = weak_flow();
  struct pf_beat *b = NULL;
  struct pf_error err;
  assert_int_equal(pf_synth_beat(p, 0, 128, 0.8, 0.5, 11, &b, &err), PF_OK);
  enum { NV = 102 };
  double t[NV], u[NV];
  velocity_of(p, 128, 0, NV, 0.03, 13, t, u);
  char *text = malloc(64 * NV + 64);
  size_t len = (size_t)sprintf(text, "time (ms),velocity (cm/s)\n");
  for (int j = 0; j < NV; j++) len += (size_t)sprintf(text + len, "%.6f,%.6f\n", 1e3 * t[j], 100 * u[j]);
  char vpath[160], ppath[160], ipath[160], outdir[200], varg[200], res[260];
  snprintf(vpath, sizeof vpath, "%s", write_tmp("U.csv", text));
  snprintf(ppath, sizeof ppath, "%s", write_tmp("P.csv", ""));
  assert_int_equal(pf_beat_write_csv(b, ppath, &err), PF_OK);
  snprintf(ipath, sizeof ipath, "%s", write_tmp("weak.ini", ""));
  FILE *f = fopen(ipath, "w");
  assert_int_equal(pf_params_write(p, f), PF_OK);
  fclose(f);
  snprintf(outdir, sizeof outdir, "%s.out", ipath);
  snprintf(varg, sizeof varg, "aorta.u=%s", vpath);
  struct pf_run r = pf_run_cli("fit", ppath, varg, "--params", ipath, "-o", outdir, "--profile",
                               "off", "--starts", "2", "--confirm-runs", "0", "--no-stages", NULL);
  if (r.status != 0 && r.status != 4) fail_msg("exit %d: %s", r.status, r.err);
  assert_non_null(strstr(r.out, "velocity: 1 recording, 102 samples"));
  pf_run_free(&r);
  snprintf(res, sizeof res, "%s/P.residuals.csv", outdir);
  f = fopen(res, "r");
  assert_non_null(f);
  char line[256];
  assert_non_null(fgets(line, sizeof line, f));
  assert_string_equal(line, "t_s,site,measured_mmHg,fitted_mmHg,residual_mmHg,measured_m_s,"
                            "fitted_m_s,residual_m_s\n");
  int nu = 0;
  while (fgets(line, sizeof line, f)) nu += strncmp(strchr(line, ',') + 1, "aorta.u,", 8) == 0;
  fclose(f);
  assert_int_equal(nu, NV);
  snprintf(res, sizeof res, "%s/P.json", outdir);
  f = fopen(res, "r");
  assert_non_null(f);
  static char json[200000];
  size_t got = fread(json, 1, sizeof json - 1, f);
  json[got] = '\0';
  fclose(f);
  assert_non_null(strstr(json, "\"velocity_rmse_m_s\""));
  assert_non_null(strstr(json, "\"unit\":\t\"cm/s\""));
  free(text);
  free(p);
  pf_beat_free(b);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_rows_match_the_forward_model_and_the_weighted_objective),
      cmocka_unit_test(test_velocity_channel_pins_u_c),
      cmocka_unit_test(test_bad_velocity_data_is_refused),
      cmocka_unit_test(test_random_case_with_a_velocity_channel),
      cmocka_unit_test(test_velocity_units_are_detected),
      cmocka_unit_test(test_bad_velocity_files_are_refused),
      cmocka_unit_test(test_cli_fit_with_a_velocity_recording),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
