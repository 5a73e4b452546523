/* pchip.c: the monotone piecewise-cubic Hermite interpolant (PCHIP,
 * Fritsch & Carlson 1980; scipy's PchipInterpolator end rule) used by beat
 * alignment, resampling and the pulse indices (input/pchip.h). A leaf of
 * the input layer: calls nothing else in it. */
#include <math.h>
#include <stddef.h>

#include "input/pchip.h"

/* x spacing h_i = x[i+1] - x[i] (1 when x is NULL). */
static double step(const double *x, size_t i) { return x ? x[i + 1] - x[i] : 1.0; }

/* Fritsch-Carlson/Butland slope at an end point (scipy's edge rule):
 * the three-point estimate, zeroed when it has the wrong sign, limited to
 * 3 x the secant when the data change direction. h0, d0 are the end
 * interval, h1, d1 the next one. */
static double edge_slope(double h0, double h1, double d0, double d1) {
  double d = ((2 * h0 + h1) * d0 - h0 * d1) / (h0 + h1);
  if ((d > 0) != (d0 > 0) || d0 == 0) return 0;
  if ((d0 > 0) != (d1 > 0) && fabs(d) > 3 * fabs(d0)) return 3 * d0;
  return d;
}

/* PCHIP derivative at sample i: the weighted harmonic mean of the two
 * neighbouring secants, 0 at a local extremum (Fritsch & Butland 1984). */
static double pchip_slope(const double *x, const double *y, size_t n, size_t i) {
  if (n < 2) return 0;
  if (n == 2) return (y[1] - y[0]) / step(x, 0);
  if (i == 0) {
    double h0 = step(x, 0), h1 = step(x, 1);
    return edge_slope(h0, h1, (y[1] - y[0]) / h0, (y[2] - y[1]) / h1);
  }
  if (i == n - 1) {
    double h0 = step(x, n - 2), h1 = step(x, n - 3);
    return edge_slope(h0, h1, (y[n - 1] - y[n - 2]) / h0, (y[n - 2] - y[n - 3]) / h1);
  }
  double h0 = step(x, i - 1), h1 = step(x, i);
  double d0 = (y[i] - y[i - 1]) / h0, d1 = (y[i + 1] - y[i]) / h1;
  if (d0 * d1 <= 0) return 0;
  double w1 = 2 * h1 + h0, w2 = h1 + 2 * h0;
  return (w1 + w2) / (w1 / d0 + w2 / d1);
}

/* Index k of the interval [x[k], x[k+1]] holding xq (inside the range). */
static size_t interval_of(const double *x, size_t n, double xq) {
  if (x == NULL) {
    size_t k = (size_t)floor(xq);
    return k >= n - 1 ? n - 2 : k;
  }
  size_t lo = 0, hi = n - 1;
  while (hi - lo > 1) {
    size_t mid = (lo + hi) / 2;
    if (x[mid] <= xq) lo = mid;
    else hi = mid;
  }
  return lo;
}

double pf_pchip(const double *x, const double *y, size_t n, double xq) {
  if (n == 0) return NAN;
  double x0 = x ? x[0] : 0, xn = x ? x[n - 1] : (double)(n - 1);
  if (n == 1 || xq <= x0) return y[0];
  if (xq >= xn) return y[n - 1];
  size_t k = interval_of(x, n, xq);
  double h = step(x, k), t = (xq - (x ? x[k] : (double)k)) / h;
  double d0 = pchip_slope(x, y, n, k), d1 = pchip_slope(x, y, n, k + 1);
  double t2 = t * t, t3 = t2 * t;
  return (2 * t3 - 3 * t2 + 1) * y[k] + (t3 - 2 * t2 + t) * h * d0 +
         (-2 * t3 + 3 * t2) * y[k + 1] + (t3 - t2) * h * d1;
}
