/* test_vp_jacobian.c: pf_fp_jacobian, the Jacobian of the
 * variable-projection residual (fit_problem.c), against a central
 * difference of pf_fp_residuals at random unit points of one-term,
 * three-term and joint problems: every column (analytic for a, t_b, T, w,
 * t_s; a one-sided difference for q), with the linear parameters
 * re-solved at each point, so the projection, Golub and Pereyra's term and
 * a u_c held at its kappa-reality cap are all in what is compared. Points
 * where the central difference would cross a change of the bounded linear
 * solve's active set are skipped (the residual has a kink there). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <gsl/gsl_errno.h>

#include "helpers.h"
#include "fit/fit_problem.h"
#include "pulsefit/fit.h"
#include "pulsefit/synth.h"

#define W_MAX (3.14159265358979 * 128 / 8)

/* What one run of check_problem saw. */
struct seen {
  int points;    /* points compared */
  int tries;     /* feasible points drawn */
  int at_cap;    /* of them, with a u_c held at its cap */
  int active;    /* with any linear parameter at a bound */
  double worst;  /* largest relative column error of an analytic column */
  double worst_q; /* of a difference column (q) */
};

static double uniform(unsigned long long *s) {
  *s = *s * 6364136223846793005ULL + 1442695040888963407ULL;
  return (double)(*s >> 11) / 9007199254740992.0;
}

/* The active-set signature of the last solve. */
static unsigned active_set(const struct fit_problem *fp) {
  unsigned m = 0;
  for (int k = 0; k < fp->n_lin; k++)
    m |= (unsigned)(fp->lin[k].active + 2 * fp->lin[k].at_cap) << (2 * k);
  return m;
}

/* Compares J with central differences at `want` random feasible points. */
static void check_problem(struct fit_problem *fp, int want, unsigned long long seed,
                          double tol, struct seen *out) {
  size_t n = fp->n_rows, p = (size_t)fp->n_coord;
  double *J = malloc(sizeof(double) * n * p), *rp = malloc(sizeof(double) * n);
  double *rm = malloc(sizeof(double) * n), y[PF_FIT_MAX_FREE], y2[PF_FIT_MAX_FREE];
  assert_non_null(J);
  assert_non_null(rp);
  assert_non_null(rm);
  memset(out, 0, sizeof *out);
  /* Two central differences, steps h and h/4: the reference is trusted
   * where they agree (the residuals carry ~1e-11 of rounding from the
   * linear solve, and a step can cross a sample of the front or a change
   * of the peak sample, where r has a kink). */
  const double h = 4e-5;
  double *rp2 = malloc(sizeof(double) * n), *rm2 = malloc(sizeof(double) * n);
  assert_non_null(rp2);
  assert_non_null(rm2);
  int bad_col = -1;
  for (int tries = 0; tries < 4000 && out->points < want; tries++) {
    for (size_t i = 0; i < p; i++) y[i] = 0.05 + 0.9 * uniform(&seed);
    if (pf_fp_residuals(fp, y, rp) != PF_OK) continue;
    unsigned act = active_set(fp);
    int cap = 0, any = 0;
    for (int k = 0; k < fp->n_lin; k++) {
      cap |= fp->lin[k].at_cap;
      any |= fp->lin[k].active;
    }
    if (pf_fp_jacobian(fp, y, J) != PF_OK) continue;
    out->tries++;
    int kink = 0;
    double worst = 0, worst_q = 0;
    for (size_t i = 0; i < p && !kink; i++) {
      memcpy(y2, y, sizeof(double) * p);
      double *pm[4] = {rp, rm, rp2, rm2}, st[4] = {h, -h, h / 4, -h / 4};
      for (int k = 0; k < 4; k++) {
        y2[i] = y[i] + st[k];
        kink |= pf_fp_residuals(fp, y2, pm[k]) != PF_OK || active_set(fp) != act;
      }
      double num = 0, den = 0, self = 0;
      for (size_t j = 0; j < n; j++) {
        double fd = (rp[j] - rm[j]) / (2 * h), fd2 = (rp2[j] - rm2[j]) / (h / 2);
        num = fmax(num, fabs(J[j * p + i] - fd));
        self = fmax(self, fabs(fd2 - fd));
        den = fmax(den, fabs(fd));
      }
      den = fmax(den, 1e-12);
      kink |= self / den > 0.1 * tol;
      double rel = num / den;
      if (fp->coord[i].kind == FP_Q) worst_q = fmax(worst_q, rel);
      else worst = fmax(worst, rel);
      if (rel > (fp->coord[i].kind == FP_Q ? 10 * tol : tol) && bad_col < 0) bad_col = (int)i;
    }
    if (kink) continue;
    out->points++;
    out->at_cap += cap;
    out->active += any;
    out->worst = fmax(out->worst, worst);
    out->worst_q = fmax(out->worst_q, worst_q);
    if (worst > tol || worst_q > 10 * tol)
      fail_msg("point %d: Jacobian column %d (kind %d) off by %.3g (q: %.3g) of its size",
               out->points, bad_col, (int)fp->coord[bad_col].kind, worst, worst_q);
    bad_col = -1;
  }
  free(rp2);
  free(rm2);
  free(J);
  free(rp);
  free(rm);
}

/* A problem of preset `path` on beats synthesised from it (u_c set to
 * uc_m_s on each site, so that it lies under its cap at the preset). */
static struct fit_problem *problem(const char *path, double uc_m_s, struct pf_beat **b) {
  struct pf_params *p = malloc(sizeof *p);
  struct pf_error err;
  assert_non_null(p);
  assert_int_equal(pf_params_read_file(path, p, &err), PF_OK);
  struct pf_params q = *p;
  struct pf_fit_data d[PF_FIT_MAX_DATA];
  for (int s = 0; s < p->n_sites; s++) {
    q.site[s].p[PF_SITE_U_C].value = uc_m_s;
    assert_int_equal(pf_synth_beat(&q, s, 128, 0.8, 0.5, 3 + (unsigned)s, &b[s], &err), PF_OK);
    d[s] = (struct pf_fit_data){s, b[s], NULL, 0, NULL};
  }
  struct fit_problem *fp = calloc(1, sizeof *fp);
  assert_non_null(fp);
  assert_int_equal(pf_fp_init(fp, p, d, p->n_sites, W_MAX, &err), PF_OK);
  free(p);
  return fp;
}

static void run_preset(const char *path, double uc, int want, double tol, struct seen *s) {
  struct pf_beat *b[PF_FIT_MAX_DATA] = {NULL};
  struct fit_problem *fp = problem(path, uc, b);
  check_problem(fp, want, 7, tol, s);
  print_message("%s: %d of %d points (%d with u_c at its cap, %d with a bound active), "
                "worst column error %.2g, q %.2g\n", path, s->points, s->tries, s->at_cap, s->active,
                s->worst, s->worst_q);
  assert_true(s->points >= want / 2); /* the comparison ran at all */
  pf_fp_free(fp);
  free(fp);
  for (int k = 0; k < PF_FIT_MAX_DATA; k++) pf_beat_free(b[k]);
}

static void test_one_term(void **state) {
  (void)state;
  struct seen s;
  run_preset("fits/aorta.ini", 0.5, 40, 1e-4, &s);
}

static void test_three_terms(void **state) {
  (void)state;
  struct seen s;
  run_preset("fits/radial.ini", 0.5, 30, 1e-4, &s);
}

static void test_joint(void **state) {
  (void)state;
  struct seen s;
  run_preset("fits/pair.ini", 0.5, 20, 1e-4, &s);
}

/* The cap's own derivative is compared: some points hold u_c at it. */
static void test_u_c_at_its_cap(void **state) {
  (void)state;
  struct seen s;
  run_preset("fits/aorta.ini", 0.5, 60, 1e-4, &s);
  assert_true(s.at_cap >= 3);
}

/* The Bessel cache (two slots per term, the terms whose (q, T, w) moved
 * filled together: pf_eigen_bessel3_grid_lanes) and the shape g kept
 * while its slot, w and t_b stay change no residual (each fails this
 * when its key misses w, or t_b): a
 * problem walked through points that move one term's coordinates, one
 * coordinate, or all of them gives at each point the very doubles of a
 * fresh problem (empty cache) at that point. Three terms on one site, and
 * the joint preset (terms on two sites, filled per data set). */
static void cached_equals_fresh(const char *path) {
  struct pf_beat *b[PF_FIT_MAX_DATA] = {NULL}, *b2[PF_FIT_MAX_DATA] = {NULL};
  struct fit_problem *fp = problem(path, 0.5, b);
  size_t n = fp->n_rows, p = (size_t)fp->n_coord;
  double *r = malloc(sizeof(double) * n), *r2 = malloc(sizeof(double) * n), y[PF_FIT_MAX_FREE];
  assert_non_null(r);
  assert_non_null(r2);
  unsigned long long seed = 99;
  for (size_t i = 0; i < p; i++) y[i] = 0.05 + 0.9 * uniform(&seed);
  int compared = 0;
  for (int step = 0; step < 24; step++) {
    int how = step % 3, term = (int)(uniform(&seed) * fp->n_terms), one = (int)(uniform(&seed) * (double)p);
    for (size_t i = 0; i < p; i++)
      if (how == 2 || (how == 0 && fp->coord[i].term == term) || (how == 1 && (int)i == one))
        y[i] = 0.05 + 0.9 * uniform(&seed);
    enum pf_status st = pf_fp_residuals(fp, y, r);
    struct fit_problem *fresh = problem(path, 0.5, b2);
    assert_int_equal(pf_fp_residuals(fresh, y, r2), st);
    if (st == PF_OK) {
      assert_memory_equal(r, r2, sizeof(double) * n);
      compared++;
    }
    pf_fp_free(fresh);
    free(fresh);
    for (int k = 0; k < PF_FIT_MAX_DATA; k++) {
      pf_beat_free(b2[k]);
      b2[k] = NULL;
    }
  }
  print_message("%s: %d feasible points compared\n", path, compared);
  assert_true(compared >= 8);
  free(r);
  free(r2);
  pf_fp_free(fp);
  free(fp);
  for (int k = 0; k < PF_FIT_MAX_DATA; k++) pf_beat_free(b[k]);
}

static void test_cached_shapes_equal_fresh(void **state) {
  (void)state;
  cached_equals_fresh("fits/radial.ini");
  cached_equals_fresh("fits/pair.ini");
}

int main(void) {
  gsl_set_error_handler_off();
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_cached_shapes_equal_fresh),
      cmocka_unit_test(test_one_term),
      cmocka_unit_test(test_three_terms),
      cmocka_unit_test(test_joint),
      cmocka_unit_test(test_u_c_at_its_cap),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
