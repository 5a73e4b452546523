/* bench_model.c: `make bench`: the cost of one forward evaluation
 * (pf_model_eval) of a parameter file at 128 samples over one second, and,
 * measured in the same run, the floor: the GSL Bessel calls such an
 * evaluation cannot avoid, two J_nu (J_q and J_{q+1}, gsl_sf_bessel_Jnu_e)
 * per sample after the front and per term, at the same arguments. Prints
 * both medians and their ratio (goal: <= 1.5). Then, per term, the three
 * ways to fill the fitter's Bessel cache at those arguments: the two GSL
 * calls per sample, GSL's own ordered-argument routine
 * (gsl_sf_bessel_sequence_Jnu_e, orders q and q+1) and the Taylor march
 * pf_eigen_bessel3_grid the fitter uses, with the march's largest
 * deviation from GSL. A benchmark, not a test: it includes GSL directly,
 * which library code may not. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <gsl/gsl_errno.h>
#include <gsl/gsl_sf_bessel.h>

#include "pulsefit/model.h"
#include "pulsefit/params.h"

#define N_SAMPLES 128   /* samples over one second (128 Hz, SphygmoCor) */
#define N_REPS 3001     /* timed repetitions of each (median) */
#define N_WARMUP 200    /* untimed repetitions first */

/* The Bessel arguments one evaluation needs: order q and s per call. */
struct floor_set {
  int n;         /* number of (sample, term) pairs after the front */
  double *q;     /* order q of the pair */
  double *s;     /* s = sqrt(tau^2 - eta^2) of the pair, Eq. (29) */
};

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int cmp_double(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

static double median(double *v, int n) {
  qsort(v, (size_t)n, sizeof *v, cmp_double);
  return v[n / 2];
}

/* Fills f with the arguments pf_model_eval's terms use (tau_b, eta_b of
 * Eq. 24); pairs before or at the front (psi = 0) need no Bessel call. */
static int build_floor(const struct pf_model *m, const double *t, struct floor_set *f) {
  f->q = malloc(sizeof(double) * N_SAMPLES * (size_t)m->n_terms);
  f->s = malloc(sizeof(double) * N_SAMPLES * (size_t)m->n_terms);
  if (f->q == NULL || f->s == NULL) return -1;
  f->n = 0;
  for (int j = 0; j < N_SAMPLES; j++)
    for (int i = 0; i < m->n_terms; i++) {
      double tau = m->d[i].tau_per_s * t[j], eta = m->d[i].eta_b;
      if (!(tau > eta)) continue;
      f->q[f->n] = m->q[i];
      f->s[f->n] = sqrt((tau - eta) * (tau + eta));
      f->n++;
    }
  return 0;
}

/* The floor: two GSL calls per pair. Returns a checksum so the calls stay. */
static double run_floor(const struct floor_set *f) {
  double sum = 0.0;
  gsl_sf_result a, b;
  for (int i = 0; i < f->n; i++) {
    gsl_sf_bessel_Jnu_e(f->q[i], f->s[i], &a);
    gsl_sf_bessel_Jnu_e(f->q[i] + 1.0, f->s[i], &b);
    sum += a.val + b.val;
  }
  return sum;
}

/* Median time of fill(q, s, n) over reps repetitions, s. */
#define FILL_REPS 301
static double time_fill(int method, const struct pf_model *m, int i, const double *t,
                        double *out, double *gsl) {
  const struct pf_term_derived *d = &m->d[i];
  double q = m->q[i], w = d->tau_per_s, T = d->eta_b / w, s[N_SAMPLES], v[N_SAMPLES];
  double b0[N_SAMPLES], b1[N_SAMPLES], b2[N_SAMPLES], times[FILL_REPS];
  int n = 0;
  for (int j = 0; j < N_SAMPLES; j++) {
    double tau = w * t[j], eta = d->eta_b;
    if (tau > eta) s[n++] = sqrt((tau - eta) * (tau + eta));
  }
  for (int r = 0; r < FILL_REPS; r++) {
    double t0 = now_s();
    if (method == 0) {
      gsl_sf_result a, b;
      for (int k = 0; k < n; k++) {
        gsl_sf_bessel_Jnu_e(q, s[k], &a);
        gsl_sf_bessel_Jnu_e(q + 1.0, s[k], &b);
        gsl[k] = a.val;
      }
    } else if (method == 1) {
      for (int o = 0; o < 2; o++) {
        memcpy(v, s, sizeof(double) * (size_t)n);
        gsl_sf_bessel_sequence_Jnu_e(q + o, GSL_PREC_DOUBLE, (size_t)n, v);
      }
    } else {
      pf_eigen_bessel3_grid(q, w, T, t, N_SAMPLES, b0, b1, b2);
    }
    times[r] = now_s() - t0;
  }
  if (method == 2) { /* b1 = r^(q/2) J_q(s) after the front: undo r^(q/2) */
    int k = 0;
    *out = 0.0;
    for (int j = 0; j < N_SAMPLES; j++) {
      double tau = w * t[j], eta = d->eta_b;
      if (!(tau > eta)) continue;
      double jq = b1[j] / pow((tau - eta) / (tau + eta), 0.5 * q);
      *out = fmax(*out, fabs(jq - gsl[k++]));
    }
  }
  return median(times, FILL_REPS);
}

/* Per term: the three cache fills (see the file comment). */
static void compare_fills(const struct pf_model *m, const double *t) {
  printf("  cache fill per term (median of %d): 2 GSL J_nu per sample | GSL sequence_Jnu "
         "(q, q+1) | Taylor march (pf_eigen_bessel3_grid), max |march - GSL| of J_q\n",
         FILL_REPS);
  for (int i = 0; i < m->n_terms; i++) {
    double gsl[N_SAMPLES], dev = 0.0;
    double a = time_fill(0, m, i, t, NULL, gsl), b = time_fill(1, m, i, t, NULL, gsl);
    double c = time_fill(2, m, i, t, &dev, gsl);
    printf("  term %d (q %.3g, eps_b/(2 t_b) %.4g rad/s): %8.1f us | %8.1f us | %8.1f us  "
           "(march/GSL %.2f, sequence/GSL %.1f)  max dev %.1e\n",
           i, m->q[i], m->d[i].tau_per_s, a * 1e6, b * 1e6, c * 1e6, c / a, b / a, dev);
  }
}

static int load(const char *path, struct pf_params *p, struct pf_model *m) {
  struct pf_error err = {0};
  enum pf_status st = pf_params_read_file(path, p, &err);
  if (st == PF_OK) st = pf_model_init(m, p, 0, &err);
  if (st == PF_OK) return 0;
  char buf[2 * PF_ERROR_TEXT_MAX];
  fprintf(stderr, "bench_model: error: %s\n", pf_error_format(&err, buf, sizeof buf));
  return -1;
}

int main(int argc, char **argv) {
  gsl_set_error_handler_off();
  const char *path = argc > 1 ? argv[1] : "fits/paper-radial.ini";
  static struct pf_params p;
  static struct pf_model m;
  if (load(path, &p, &m) != 0) return 3;
  double t[N_SAMPLES], P[N_SAMPLES], u[N_SAMPLES], R[N_SAMPLES], tau[N_SAMPLES];
  for (int j = 0; j < N_SAMPLES; j++) t[j] = (double)j / N_SAMPLES;
  struct pf_model_out out = {P, NULL, NULL, NULL, u, NULL, R, tau};
  struct floor_set f;
  if (build_floor(&m, t, &f) != 0) return 1;
  static double t_eval[N_REPS], t_floor[N_REPS];
  volatile double sink = 0.0;
  for (int r = 0; r < N_WARMUP; r++) {
    if (pf_model_eval(&m, t, N_SAMPLES, &out) != PF_OK) return 1;
    sink += run_floor(&f);
  }
  for (int r = 0; r < N_REPS; r++) { /* interleaved: same machine state */
    double t0 = now_s();
    pf_model_eval(&m, t, N_SAMPLES, &out);
    double t1 = now_s();
    sink += run_floor(&f);
    double t2 = now_s();
    t_eval[r] = t1 - t0;
    t_floor[r] = t2 - t1;
    sink += P[N_SAMPLES / 2];
  }
  double me = median(t_eval, N_REPS), mf = median(t_floor, N_REPS);
  printf("bench_model: %s, site %s, %d term(s), %d samples over 1 s, %d repetitions\n",
         path, p.site[m.site].name, m.n_terms, N_SAMPLES, N_REPS);
  printf("  evaluation (pf_model_eval)   median %8.1f us\n", me * 1e6);
  printf("  floor: %4d x 2 GSL J_nu     median %8.1f us  (%.3f us a call)\n", f.n,
         mf * 1e6, mf * 1e6 / (2.0 * f.n));
  printf("  ratio evaluation / floor     %.3f  (goal <= 1.5)\n", me / mf);
  compare_fills(&m, t);
  free(f.q);
  free(f.s);
  return sink == 12345.678 ? 1 : 0;
}
