/* eigen.c: the eigenfunctions psi_q of Eq. (29) and their derivatives,
 * Eqs. (30) and (31), for real q >= 0 (so orders q-1 >= -1 appear), at one
 * point or, for the fitter, along a grid of increasing times. */
#include <math.h>

#include "model/bessel.h"
#include "pulsefit/model.h"

/* Below this Bessel argument s = sqrt(tau^2 - eta^2) the product form is
 * summed instead of calling GSL: it has no 0*inf at the front and its
 * series converges to full precision in a dozen terms for s <= 1. */
#define SERIES_MAX_S 1.0
#define SERIES_MAX_TERMS 60

/* Taylor steps of Bessel's equation (grid evaluation): a step is at most
 * MARCH_MAX_FRAC of the argument (the series about s0 converges for
 * |h| < s0, the equation's singular point being s = 0) and MARCH_MAX_STEP;
 * at most MARCH_TERMS terms. */
#define MARCH_MAX_FRAC 0.25
#define MARCH_MAX_STEP 1.0
#define MARCH_TERMS 48

/* The step's coefficients for k = 0 .. MARCH_TERMS-1: -1/((k+2)(k+1))
 * (the divisor with the recurrence's sign: -(x) * c and x * (-c) are the
 * same double), (k+1)(2k+1) and k^2 (exact integers, as the products the
 * loop formed from k before). */
#define NINV2(k) (-1.0 / (((k) + 2.0) * ((k) + 1.0)))
#define ODD2(k) (((k) + 1.0) * (2.0 * (k) + 1.0))
#define SQ(k) ((double)(k) * (double)(k))
#define TAB8(F, k) F(k), F(k + 1), F(k + 2), F(k + 3), F(k + 4), F(k + 5), F(k + 6), F(k + 7)
#define TAB48(F) TAB8(F, 0), TAB8(F, 8), TAB8(F, 16), TAB8(F, 24), TAB8(F, 32), TAB8(F, 40)
static const double NEG_INV_PAIR[MARCH_TERMS] = {TAB48(NINV2)};
static const double ODD_PAIR[MARCH_TERMS] = {TAB48(ODD2)};
static const double K_SQ[MARCH_TERMS] = {TAB48(SQ)};

/* G_nu(s) = sum_m (-s^2/4)^m / (m! Gamma(m+nu+1)) = J_nu(s) / (s/2)^nu for
 * nu > -1, given ginv = 1/Gamma(nu+1): term_m = term_{m-1} x / (m (m + nu)). */
static double reduced_series_above(double nu, double s, double ginv) {
  double x = -0.25 * s * s, sum = 0.0, term = ginv;
  for (int m = 0; m < SERIES_MAX_TERMS; m++) {
    if (m > 0) term *= x / (m * (m + nu));
    sum += term;
    if (m >= 2 && fabs(term) <= 1e-17 * fabs(sum)) break;
  }
  return sum;
}

/* G_nu(s) = sum_m (-s^2/4)^m / (m! Gamma(m+nu+1)) = J_nu(s) / (s/2)^nu,
 * an entire function of s for every real nu. */
static double bessel_reduced_series(double nu, double s) {
  if (nu > -1.0) return reduced_series_above(nu, s, pf_gammainv(nu + 1.0));
  double x = -0.25 * s * s, sum = 0.0;
  double pw = 1.0; /* nu <= -1: 1/Gamma vanishes at the poles, term by term */
  for (int m = 0; m < SERIES_MAX_TERMS; m++) {
    double term = pw * pf_gammainv(m + nu + 1.0);
    sum += term;
    if (m >= 2 && fabs(term) <= 1e-17 * fabs(sum)) break;
    pw *= x / (m + 1);
  }
  return sum;
}

/* Eq. (29) near the front: with J_nu(s) = (s/2)^nu G_nu(s) and
 * s^2 = (tau-eta)(tau+eta), r^(nu/2) J_nu(s) = (tau-eta)^nu 2^-nu G_nu(s).
 * For the negative integer nu = -1 (q = 0), J_-1 = -J_1 gives instead
 * r^(-1/2) J_-1(s) = -((tau+eta)/2) G_1(s). */
static double psi_product_form(double nu, double d, double sum, double s,
                               double e) {
  if (nu == -1.0) return -e * 0.5 * sum * bessel_reduced_series(1.0, s);
  return e * pow(0.5 * d, nu) * bessel_reduced_series(nu, s);
}

enum pf_status pf_eigen_bessel3(double q, double tau, double eta, double b[3]) {
  b[0] = b[1] = b[2] = 0.0;
  double d = tau - eta;
  if (!(d > 0.0)) return PF_OK; /* before the front, Eq. (29) with tau >= eta */
  double sum = tau + eta;
  double s = sqrt(d * sum);
  if (s <= SERIES_MAX_S) {
    for (int i = 0; i < 3; i++) b[i] = psi_product_form(q - 1.0 + i, d, sum, s, 1.0);
    return PF_OK;
  }
  /* Two GSL calls; J_{q-1} by the downward recurrence
   * J_{q-1} = (2q/s) J_q - J_{q+1}, stable in both regimes. */
  double jq, jq1;
  enum pf_status st = pf_bessel_jnu_pair(q, s, &jq, &jq1);
  if (st != PF_OK) return st;
  double jqm1 = (2.0 * q / s) * jq - jq1;
  double log_r = log(d) - log(sum); /* r = (tau-eta)/(tau+eta) */
  double base = exp(0.5 * q * log_r); /* r^(q/2) */
  double sr = exp(0.5 * log_r);       /* r^(1/2) */
  b[0] = base / sr * jqm1;
  b[1] = base * jq;
  b[2] = base * sr * jq1;
  return PF_OK;
}

enum pf_status pf_eigen_psi3(double q, double eps, double k, double tau,
                             double eta, double psi[3]) {
  enum pf_status st = pf_eigen_bessel3(q, tau, eta, psi);
  if (st != PF_OK || !(tau > eta)) return st;
  double e = exp((k * eta - tau) / eps); /* the exponential of Eq. (29) */
  for (int i = 0; i < 3; i++) psi[i] *= e;
  return PF_OK;
}

/* Eq. (30). */
double pf_eigen_dtau(const double psi3[3], double eps) {
  return 0.5 * (psi3[0] - psi3[2] - 2.0 / eps * psi3[1]);
}

/* Eq. (31). */
double pf_eigen_minus_deta(const double psi3[3], double eps, double k) {
  return 0.5 * (psi3[0] + psi3[2] - 2.0 * k / eps * psi3[1]);
}

/* One Taylor step of Bessel's equation s^2 y'' + s y' + (s^2 - nu^2) y = 0
 * (the equation J_nu of Eq. 29 solves) from s0 to s0 + h, 0 < h <= s0/4:
 * (y, dy) = (J_nu, J_nu') at s0 on entry, at s0 + h on return. With
 * b_k = y^(k)(s0) h^k / k! and u = h/s0 the equation, expanded about s0,
 * gives (k+2)(k+1) b_{k+2} = -[(k+1)(2k+1) u b_{k+1}
 * + (k^2 + s0^2 - nu^2) u^2 b_k + 2 h^2 u b_{k-1} + h^2 u^2 b_{k-2}]. */
static void bessel_taylor_step(double nu, double s0, double h, double *y, double *dy) {
  double u = h / s0, u2 = u * u;
  double c1 = 2.0 * h * h * u, c2 = h * h * u2, c0 = (s0 * s0 - nu * nu) * u2;
  double bm2 = 0.0, bm1 = 0.0, b0 = *y, b1 = *dy * h;
  double sum = b0 + b1, dsum = b1, tol = 1e-17 * (fabs(b0) + fabs(b1));
  for (int k = 0; k < MARCH_TERMS; k++) {
    double b2 = (ODD_PAIR[k] * u * b1 + (K_SQ[k] * u2 + c0) * b0 + c1 * bm1 + c2 * bm2) *
                NEG_INV_PAIR[k];
    sum += b2;
    dsum += ((double)k + 2.0) * b2;
    bm2 = bm1;
    bm1 = b0;
    b0 = b1;
    b1 = b2;
    if (fabs(b1) + fabs(b0) + fabs(bm1) <= tol) break;
  }
  *y = sum;
  *dy = dsum / h;
}

/* Carries (J_nu, J_nu') from s0 to s >= s0 in steps of bessel_taylor_step. */
static void bessel_march(double nu, double s0, double s, double *y, double *dy) {
  while (s0 < s) {
    /* fmin's values without its call (all positive and finite here) */
    double h = MARCH_MAX_FRAC * s0 < MARCH_MAX_STEP ? MARCH_MAX_FRAC * s0 : MARCH_MAX_STEP;
    if (s - s0 < h) h = s - s0;
    if (s - s0 - h < 1e-3 * h) h = s - s0; /* no sliver of a last step */
    bessel_taylor_step(nu, s0, h, y, dy);
    s0 = h == s - s0 ? s : s0 + h;
  }
}

/* Eq. (29)'s Bessel parts b[i] = r^(nu/2) J_nu(s), nu = q-1+i, from J_q and
 * J_q' at s = sqrt(d sum), r = d/sum: J_{q+-1} = (q/s) J_q -+ J_q'. */
static void bessel3_from(double q, double s, double d, double sum, double j,
                         double dj, double b[3]) {
  double r = d / sum, base = exp(0.5 * q * log(r)), sr = sqrt(r);
  b[0] = base / sr * ((q / s) * j + dj);
  b[1] = base * j;
  b[2] = base * sr * ((q / s) * j - dj);
}

/* Eq. (29) near the front, s <= SERIES_MAX_S: psi_product_form's values
 * for the three orders, with ginv[i] = 1/Gamma of order i's series
 * computed once per grid instead of once per sample. */
static void bessel3_series(double q, double d, double sum, double s,
                           const double ginv[3], double b[3]) {
  double half = 0.5 * d, pw = NAN; /* pw = (d/2)^nu, carried from order to order */
  for (int i = 0; i < 3; i++) {
    double nu = q - 1.0 + i;
    if (nu == -1.0) {
      b[i] = -0.5 * sum * reduced_series_above(1.0, s, ginv[i]);
    } else if (nu > -1.0) {
      pw = isnan(pw) ? pow(half, nu) : pw * half;
      b[i] = pw * reduced_series_above(nu, s, ginv[i]);
    } else {
      b[i] = psi_product_form(nu, d, sum, s, 1.0);
    }
  }
}

/* J_q and J_q' at s = SERIES_MAX_S from the series, where it is exact to
 * rounding (GSL's J_nu is not: ~1e-9 relative near nu = 15, s = 1..16).
 * Returns 0 when J_q underflows there (very large q). */
static int bessel_start(double q, const double ginv[3], double *j, double *dj) {
  double s = SERIES_MAX_S, half = pow(0.5 * s, q);
  *j = half * reduced_series_above(q, s, ginv[1]);
  double j1 = half * 0.5 * s * reduced_series_above(q + 1.0, s, ginv[2]);
  *dj = (q / s) * *j - j1; /* J_q' = (q/s) J_q - J_{q+1} */
  return fabs(*j) > 1e-250;
}

/* Carries (j, dj) = (J_q, J_q') from s0 to sample argument s, starting
 * afresh when *have is 0 or s < s0: from the series at s = SERIES_MAX_S,
 * or from GSL at s when J_q underflows there. */
static enum pf_status bessel_to(double q, const double ginv[3], double s, int *have,
                                double *s0, double *j, double *dj) {
  if (!*have || s < *s0) {
    *s0 = SERIES_MAX_S;
    if (!bessel_start(q, ginv, j, dj)) {
      double jq1;
      if (pf_bessel_jnu_pair(q, s, j, &jq1) != PF_OK) return PF_ERR_DOMAIN;
      *dj = (q / s) * *j - jq1;
      *s0 = s;
    }
    *have = 1;
  }
  bessel_march(q, *s0, s, j, dj);
  *s0 = s;
  return PF_OK;
}

/* One Taylor step each of up to PF_EIGEN_LANES lanes with on[l] set, in
 * one loop: lane X's statements are bessel_taylor_step's, in its order,
 * and a lane that meets its stopping test stops updating (its sum is
 * frozen where bessel_taylor_step would break), so each lane ends with
 * the same doubles as a step of its own. */
#define LANE_SETUP(X)                                                                  \
  double u##X = 0, u2##X = 0, c1##X = 0, c2##X = 0, c0##X = 0, bm2##X = 0, bm1##X = 0,  \
         b0##X = 0, b1##X = 0, sum##X = 0, dsum##X = 0, tol##X = 0;                    \
  int on##X = L > X && on[X];                                                         \
  if (on##X) {                                                                        \
    u##X = h[X] / s0[X], u2##X = u##X * u##X;                                         \
    c1##X = 2.0 * h[X] * h[X] * u##X, c2##X = h[X] * h[X] * u2##X,                    \
    c0##X = (s0[X] * s0[X] - nu[X] * nu[X]) * u2##X;                                  \
    b0##X = y[X], b1##X = dy[X] * h[X];                                               \
    sum##X = b0##X + b1##X, dsum##X = b1##X, tol##X = 1e-17 * (fabs(b0##X) + fabs(b1##X)); \
  }
#define LANE_ITER(X)                                                                   \
  if (on##X) {                                                                        \
    double b2 = (ODD_PAIR[k] * u##X * b1##X + (K_SQ[k] * u2##X + c0##X) * b0##X +      \
                 c1##X * bm1##X + c2##X * bm2##X) *                                   \
                NEG_INV_PAIR[k];                                                      \
    sum##X += b2;                                                                     \
    dsum##X += ((double)k + 2.0) * b2;                                                \
    bm2##X = bm1##X;                                                                  \
    bm1##X = b0##X;                                                                   \
    b0##X = b1##X;                                                                    \
    b1##X = b2;                                                                       \
    if (fabs(b1##X) + fabs(b0##X) + fabs(bm1##X) <= tol##X) on##X = 0;               \
  }
#define LANE_END(X)                                                                    \
  if (L > X && on[X]) {                                                               \
    y[X] = sum##X;                                                                    \
    dy[X] = dsum##X / h[X];                                                           \
  }
static void taylor_step_lanes(int L, const int *on, const double *nu, const double *s0,
                              const double *h, double *y, double *dy) {
  LANE_SETUP(0)
  LANE_SETUP(1)
  LANE_SETUP(2)
  for (int k = 0; k < MARCH_TERMS && (on0 | on1 | on2); k++) {
    LANE_ITER(0)
    LANE_ITER(1)
    LANE_ITER(2)
  }
  LANE_END(0)
  LANE_END(1)
  LANE_END(2)
}

/* One grid's state along the samples (pf_eigen_bessel3_grid_lanes). */
struct lane {
  double q, w, eta, ginv[3];
  int have;         /* 1: (j, dj) hold J_q, J_q' at s0 */
  double s0, j, dj;
  double s;         /* this sample's argument */
  int march;        /* 1: this sample is marched to */
};

/* bessel_to's restart: (j, dj) from the series at SERIES_MAX_S, or from
 * GSL at s when J_q underflows there. */
static enum pf_status lane_restart(struct lane *a) {
  a->s0 = SERIES_MAX_S;
  if (!bessel_start(a->q, a->ginv, &a->j, &a->dj)) {
    double jq1;
    if (pf_bessel_jnu_pair(a->q, a->s, &a->j, &jq1) != PF_OK) return PF_ERR_DOMAIN;
    a->dj = (a->q / a->s) * a->j - jq1;
    a->s0 = a->s;
  }
  a->have = 1;
  return PF_OK;
}

enum pf_status pf_eigen_bessel3_grid_lanes(int L, const double *q, const double *w,
                                           const double *T, const double *t_s, size_t n,
                                           double *const *b0, double *const *b1,
                                           double *const *b2, int *ok) {
  if (L < 1 || L > PF_EIGEN_LANES) return PF_ERR_INVALID;
  if (L == 1) {
    enum pf_status st = pf_eigen_bessel3_grid(q[0], w[0], T[0], t_s, n, b0[0], b1[0], b2[0]);
    if (ok != NULL) ok[0] = st == PF_OK;
    return st;
  }
  struct lane ln[PF_EIGEN_LANES];
  int bad[PF_EIGEN_LANES] = {0}, any_bad = 0;
  for (int l = 0; l < L; l++) {
    struct lane *a = &ln[l];
    a->q = q[l];
    a->w = w[l];
    a->eta = w[l] * T[l];
    a->have = 0;
    a->s0 = a->j = a->dj = 0.0;
    bad[l] = !(q[l] >= 0.0);
    any_bad |= bad[l];
    for (int i = 0; i < 3 && !bad[l]; i++)
      a->ginv[i] = pf_gammainv(q[l] - 1.0 + i == -1.0 ? 2.0 : q[l] + i);
  }
  for (size_t m = 0; m < n; m++) {
    int nm = 0;
    for (int l = 0; l < L; l++) {
      struct lane *a = &ln[l];
      a->march = 0;
      if (bad[l]) continue;
      double tau = a->w * t_s[m], d = tau - a->eta, sum = tau + a->eta; /* Eq. (24) */
      double s = d > 0.0 ? sqrt(d * sum) : 0.0, b[3];
      if (!(d > 0.0)) {
        b[0] = b[1] = b[2] = 0.0; /* before the front */
        a->have = 0;
      } else if (s <= SERIES_MAX_S) {
        bessel3_series(a->q, d, sum, s, a->ginv, b);
        a->have = 0;
      } else {
        a->s = s;
        if ((!a->have || s < a->s0) && lane_restart(a) != PF_OK) {
          bad[l] = any_bad = 1;
          continue;
        }
        a->march = 1;
        nm++;
        continue;
      }
      b0[l][m] = b[0];
      b1[l][m] = b[1];
      b2[l][m] = b[2];
    }
    /* bessel_march of every marching lane, their steps side by side */
    while (nm > 0) {
      int on[PF_EIGEN_LANES] = {0}, act = 0, only = -1;
      double nu[PF_EIGEN_LANES], s0[PF_EIGEN_LANES], h[PF_EIGEN_LANES];
      double y[PF_EIGEN_LANES], dy[PF_EIGEN_LANES];
      for (int l = 0; l < L; l++) {
        struct lane *a = &ln[l];
        if (!a->march || !(a->s0 < a->s)) continue;
        double hh = MARCH_MAX_FRAC * a->s0 < MARCH_MAX_STEP ? MARCH_MAX_FRAC * a->s0 : MARCH_MAX_STEP;
        if (a->s - a->s0 < hh) hh = a->s - a->s0;
        if (a->s - a->s0 - hh < 1e-3 * hh) hh = a->s - a->s0; /* no sliver of a last step */
        on[l] = 1;
        nu[l] = a->q;
        s0[l] = a->s0;
        h[l] = hh;
        y[l] = a->j;
        dy[l] = a->dj;
        act++;
        only = l;
      }
      if (act == 0) break;
      if (act == 1) bessel_taylor_step(nu[only], s0[only], h[only], &y[only], &dy[only]);
      else taylor_step_lanes(L, on, nu, s0, h, y, dy);
      for (int l = 0; l < L; l++) {
        if (!on[l]) continue;
        struct lane *a = &ln[l];
        a->j = y[l];
        a->dj = dy[l];
        a->s0 = h[l] == a->s - a->s0 ? a->s : a->s0 + h[l];
      }
    }
    for (int l = 0; l < L; l++) {
      struct lane *a = &ln[l];
      if (!a->march) continue;
      a->s0 = a->s;
      double tau = a->w * t_s[m], d = tau - a->eta, sum = tau + a->eta, b[3];
      bessel3_from(a->q, a->s, d, sum, a->j, a->dj, b);
      b0[l][m] = b[0];
      b1[l][m] = b[1];
      b2[l][m] = b[2];
    }
  }
  for (int l = 0; ok != NULL && l < L; l++) ok[l] = !bad[l];
  return any_bad ? PF_ERR_DOMAIN : PF_OK;
}

/* One grid: the lanes' loop with one lane costs some 15% more instructions
 * than this plain one (the one-term fits' case), so it stays. */
enum pf_status pf_eigen_bessel3_grid(double q, double w, double T, const double *t_s,
                                     size_t n, double *b0, double *b1, double *b2) {
  if (!(q >= 0.0)) return PF_ERR_DOMAIN;
  double ginv[3], eta = w * T, s0 = 0.0, j = 0.0, dj = 0.0, b[3];
  for (int i = 0; i < 3; i++) ginv[i] = pf_gammainv(q - 1.0 + i == -1.0 ? 2.0 : q + i);
  int have = 0; /* 1: (j, dj) hold J_q, J_q' at s0 */
  for (size_t m = 0; m < n; m++) {
    double tau = w * t_s[m], d = tau - eta, sum = tau + eta; /* Eq. (24) */
    double s = d > 0.0 ? sqrt(d * sum) : 0.0;
    if (!(d > 0.0)) {
      b[0] = b[1] = b[2] = 0.0; /* before the front */
      have = 0;
    } else if (s <= SERIES_MAX_S) {
      bessel3_series(q, d, sum, s, ginv, b);
      have = 0;
    } else {
      if (bessel_to(q, ginv, s, &have, &s0, &j, &dj) != PF_OK) return PF_ERR_DOMAIN;
      bessel3_from(q, s, d, sum, j, dj, b);
    }
    b0[m] = b[0];
    b1[m] = b[1];
    b2[m] = b[2];
  }
  return PF_OK;
}
