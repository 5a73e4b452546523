/* bench_fit.c: `make bench-fit`. Times one fit per beat on one core
 * (median of REPEATS runs; the fitter is single-threaded) with the default
 * options, with and without the u_c profile likelihood, and compares its
 * RMSE with the best a fit with 8x the starts finds on the same beat. In
 * the same run it times one forward evaluation at the fitted parameters, so
 * a fit's cost is also given as a ratio (model evaluations) that does not
 * depend on how loaded the machine is, and the CPU time of the fit without
 * the profile (np_cpu_s), which depends on the load much less than its
 * wall time (noprof_s).
 * Usage: bench_fit REPEATS [--noprof-only] PRESET:BEAT.csv ...
 * --noprof-only: only the fits without the profile (the bars' columns
 * noprof_s, np_cpu_s, evals and rmse of those fits; time_s and best8x
 * print as 0): the quick form for comparing two builds back to back. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <gsl/gsl_errno.h>

#include "pulsefit/fit.h"
#include "pulsefit/model.h"
#include "pulsefit/waveform.h"

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* CPU seconds of this process (the fitter is single-threaded): under a
 * shared machine's load the wall time stretches by the CPU share the
 * process gets, its CPU time much less. */
static double cpu_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int cmp(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

/* Median of n values (sorts them). */
static double median(double *v, int n) {
  qsort(v, (size_t)n, sizeof *v, cmp);
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/* Seconds per forward evaluation at the fitted parameters (median of 201). */
static double eval_cost(const struct pf_fit_result *r, const struct pf_beat *b) {
  struct pf_model m;
  double *P = malloc(sizeof(double) * b->n), t[201];
  struct pf_model_out o = {.P_mmHg = P};
  pf_model_init(&m, &r->fitted, 0, NULL);
  for (int k = 0; k < 201; k++) {
    double t0 = now_s();
    for (int j = 0; j < 20; j++) pf_model_eval(&m, b->t_s, b->n, &o);
    t[k] = (now_s() - t0) / 20;
  }
  free(P);
  return median(t, 201);
}

/* Loads PRESET:BEAT, resampled to 128 Hz when faster than 192 Hz. */
static int load(const char *arg, struct pf_params *p, struct pf_beat **b, const char **name) {
  char preset[512];
  const char *colon = strchr(arg, ':');
  if (colon == NULL || (size_t)(colon - arg) >= sizeof preset) return -1;
  memcpy(preset, arg, (size_t)(colon - arg));
  preset[colon - arg] = '\0';
  struct pf_error err = {0};
  if (pf_params_read_file(preset, p, &err) != PF_OK) return fprintf(stderr, "%s\n", err.msg), -1;
  if (pf_beat_read(colon + 1, NULL, b, NULL, &err) != PF_OK)
    return fprintf(stderr, "%s: %s\n", colon + 1, err.msg), -1;
  if ((*b)->rate_hz > 192) {
    struct pf_beat *r = NULL;
    if (pf_beat_resample(*b, 128, &r) != PF_OK) return -1;
    pf_beat_free(*b);
    *b = r;
  }
  *name = strrchr(colon + 1, '/') ? strrchr(colon + 1, '/') + 1 : colon + 1;
  return 0;
}

/* Times one beat; prints its line. */
static void bench_one(const struct pf_params *p, const struct pf_beat *b, const char *name,
                      int repeats, int noprof_only, struct pf_fit_result *r) {
  struct pf_fit_options o, on, big;
  pf_fit_options_init(&o);
  on = o;
  on.profile_u_c = 0;
  big = on;
  struct pf_fit_data d = {0, b, NULL, 0, NULL};
  struct pf_error err;
  double t[64], tn[64], cn[64];
  for (int k = 0; k < repeats && k < 64; k++) {
    double c0 = cpu_s();
    pf_fit_run(p, &d, 1, &on, r, &err);
    cn[k] = cpu_s() - c0;
    tn[k] = r->time_s;
    t[k] = 0;
    if (noprof_only) continue;
    pf_fit_run(p, &d, 1, &o, r, &err);
    t[k] = r->time_s;
  }
  double rmse = r->site[0].rmse_mmhg, evals = (double)r->evaluations;
  double cost = eval_cost(r, b);
  int nt = r->fitted.n_terms;
  big.n_starts = 8 * (8 + 8 * nt);
  big.polish_count = 16;
  double rmse8 = 0;
  if (!noprof_only) {
    pf_fit_run(p, &d, 1, &big, r, &err);
    rmse8 = r->site[0].rmse_mmhg;
  }
  double tm = median(t, repeats), tnm = median(tn, repeats), cnm = median(cn, repeats);
  printf("%-44s %5d %9.4f %9.4f %8.0f %8.3f %8.3f %8.3f %10.1f %9.1f\n", name, nt, rmse,
         rmse8, evals, tm, tnm, cnm, 1e6 * cost, (noprof_only ? tnm : tm) / cost);
}

int main(int argc, char **argv) {
  gsl_set_error_handler_off();
  if (argc < 3) {
    fprintf(stderr, "usage: bench_fit REPEATS PRESET:BEAT.csv ...\n");
    return 2;
  }
  int repeats = atoi(argv[1]), first = 2, noprof_only = 0;
  if (argc > 3 && strcmp(argv[2], "--noprof-only") == 0) {
    noprof_only = 1;
    first = 3;
  }
  struct pf_params *p = malloc(sizeof *p);
  struct pf_fit_result *r = pf_fit_result_alloc();
  printf("%-44s %5s %9s %9s %8s %8s %8s %8s %10s %9s\n", "beat", "terms", "rmse", "best8x",
         "evals", "time_s", "noprof_s", "np_cpu_s", "eval_us", "fit/eval");
  for (int i = first; i < argc; i++) {
    struct pf_beat *b = NULL;
    const char *name;
    if (load(argv[i], p, &b, &name) != 0) return 1;
    bench_one(p, b, name, repeats, noprof_only, r);
    pf_beat_free(b);
    fflush(stdout);
  }
  pf_fit_result_free(r);
  free(p);
  return 0;
}
