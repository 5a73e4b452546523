/* index_plot.c: the picture of `pulsefit index --plot`: the distribution of
 * u_c across the cohort (a histogram per site) and u_c against AIx, over
 * plot.h. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "index.h"
#include "report/plot.h"

int index_counts(enum pf_uc_flag f, int include_poor) {
  return f == PF_UC_OK || (include_poor && f == PF_UC_POOR);
}

/* Range of the u_c values that are counted. lo > hi when there is none. */
static void counted_range(const struct index_points *p, int include_poor, double *lo,
                          double *hi) {
  *lo = INFINITY;
  *hi = -INFINITY;
  for (size_t i = 0; i < p->n; i++)
    if (index_counts(p->pt[i].flag, include_poor) && isfinite(p->pt[i].u_c_m_s)) {
      *lo = fmin(*lo, p->pt[i].u_c_m_s);
      *hi = fmax(*hi, p->pt[i].u_c_m_s);
    }
}

/* The histogram of site s over n_bins bins of [lo, hi] as a step outline
 * with a bin's width of baseline on either side: 2 n_bins + 4 points into
 * x, y (y needs n_bins more cells of scratch). Returns the values counted. */
static size_t histogram(const struct index_points *p, int s, int include_poor, double lo,
                        double hi, int n_bins, double *x, double *y) {
  double *count = y + 2 * n_bins + 4;
  size_t used = 0;
  for (int b = 0; b < n_bins; b++) count[b] = 0;
  for (size_t i = 0; i < p->n; i++) {
    const struct index_point *q = &p->pt[i];
    if (q->site != s || !index_counts(q->flag, include_poor) || !isfinite(q->u_c_m_s)) continue;
    int b = (int)floor((q->u_c_m_s - lo) / (hi - lo) * n_bins);
    count[b < 0 ? 0 : b >= n_bins ? n_bins - 1 : b]++;
    used++;
  }
  double w = (hi - lo) / n_bins;
  x[0] = lo - w;
  x[1] = lo;
  y[0] = y[1] = 0;
  for (int b = 0; b < n_bins; b++) {
    x[2 * b + 2] = lo + b * w;
    x[2 * b + 3] = lo + (b + 1) * w;
    y[2 * b + 2] = y[2 * b + 3] = count[b];
  }
  x[2 * n_bins + 2] = hi;
  x[2 * n_bins + 3] = hi + w;
  y[2 * n_bins + 2] = y[2 * n_bins + 3] = 0;
  return used;
}

/* u_c against AIx of the rows of site s with flag f, into x, y. */
static size_t scatter(const struct index_points *p, int s, enum pf_uc_flag f, double *x,
                      double *y) {
  size_t k = 0;
  for (size_t i = 0; i < p->n; i++)
    if (p->pt[i].site == s && p->pt[i].flag == f) {
      x[k] = p->pt[i].aix_pct;
      y[k++] = p->pt[i].u_c_m_s;
    }
  return k;
}

/* An undrawn series (two lone points) that widens the ranges of the
 * scatter by 4% on each side, so no point sits on the frame. */
static void frame_series(const struct pf_plot_series *ss, int n, double fx[3], double fy[3],
                         struct pf_plot_series *out) {
  struct { double lo, hi; } r[2] = {{INFINITY, -INFINITY}, {INFINITY, -INFINITY}};
  for (int s = 0; s < n; s++)
    for (size_t i = 0; i < ss[s].n; i++)
      if (isfinite(ss[s].x[i]) && isfinite(ss[s].y[i])) {
        r[0].lo = fmin(r[0].lo, ss[s].x[i]);
        r[0].hi = fmax(r[0].hi, ss[s].x[i]);
        r[1].lo = fmin(r[1].lo, ss[s].y[i]);
        r[1].hi = fmax(r[1].hi, ss[s].y[i]);
      }
  double *f[2] = {fx, fy};
  for (int k = 0; k < 2; k++) {
    double w = r[k].hi - r[k].lo;
    if (!(w >= 0)) r[k].lo = r[k].hi = w = 0;
    if (w <= 0) w = fabs(r[k].lo) > 0 ? 0.1 * fabs(r[k].lo) : 1;
    f[k][0] = r[k].lo - 0.04 * w;
    f[k][1] = NAN;
    f[k][2] = r[k].hi + 0.04 * w;
  }
  *out = (struct pf_plot_series){NULL, fx, fy, 3, PF_PLOT_LINE, -1};
}

/* Bins of a histogram of n values: ceil(sqrt(n)), 5 to 40. */
static int bin_count(size_t n) {
  double k = ceil(sqrt((double)n));
  return (int)fmin(40, fmax(5, k));
}

/* Rows of site s with flag f whose u_c is finite but AIx is not (they
 * cannot be placed in the scatter; the legend says how many). */
static size_t without_aix(const struct index_points *p, int s, enum pf_uc_flag f) {
  size_t k = 0;
  for (size_t i = 0; i < p->n; i++)
    k += p->pt[i].site == s && p->pt[i].flag == f && isfinite(p->pt[i].u_c_m_s) &&
         !isfinite(p->pt[i].aix_pct);
  return k;
}

#define MAX_SITE_PANELS (PF_PLOT_MAX_PANELS / 2) /* a histogram and a scatter each */

enum pf_status index_plot_write(const char *path, const struct index_points *p,
                                int include_poor, struct pf_error *err) {
  enum { MAXB = 40 };
  int ns = p->n_sites < MAX_SITE_PANELS ? p->n_sites : MAX_SITE_PANELS;
  size_t n = p->n ? p->n : 1, hsize = 3 * MAXB + 4;
  double *buf = malloc(sizeof(double) * (size_t)(ns > 0 ? ns : 1) * (2 * hsize + 4 * n + 6) + 1);
  if (buf == NULL) return pf_error_set(err, PF_ERR_NOMEM, path, 0, "out of memory");
  double lo, hi;
  counted_range(p, include_poor, &lo, &hi);
  if (!(lo <= hi)) lo = hi = 0;
  if (hi - lo <= 1e-12 * fmax(1, fabs(lo))) { /* one value: a bin around it */
    double w = fabs(lo) > 0 ? 0.05 * fabs(lo) : 0.05;
    lo -= w;
    hi += w;
  }
  int bins = bin_count(p->n);
  /* Per site: its histogram panel and its scatter panel (ok and poor as
   * their own series; a class without points has no legend entry). */
  struct pf_plot_series hs[MAX_SITE_PANELS][1], ss[MAX_SITE_PANELS][3];
  struct pf_plot_panel pan[PF_PLOT_MAX_PANELS];
  char hl[MAX_SITE_PANELS][PF_NAME_MAX + 64], sl[MAX_SITE_PANELS][2][PF_NAME_MAX + 96];
  char hy_lab[MAX_SITE_PANELS][PF_NAME_MAX + 32];
  size_t counted = 0;
  int np = 0;
  for (int s = 0; s < ns; s++) {
    double *hx = buf + (size_t)s * (2 * hsize + 4 * n + 6), *hy = hx + hsize;
    double *ox = hy + hsize, *oy = ox + n, *px = oy + n, *py = px + n;
    double *fx = py + n, *fy = fx + 3;
    size_t used = histogram(p, s, include_poor, lo, hi, bins, hx, hy);
    counted += used;
    snprintf(hl[s], sizeof hl[s], "%zu %s", used, include_poor ? "ok or poor" : "ok");
    hs[s][0] = (struct pf_plot_series){hl[s], hx, hy, (size_t)(2 * bins + 4), PF_PLOT_LINE, s + 1};
    snprintf(hy_lab[s], sizeof hy_lab[s], "%s: recordings", p->site[s]);
    pan[np++] = (struct pf_plot_panel){"u_c (m/s)", hy_lab[s], hs[s], 1, 1, 0};
    size_t k_ok = scatter(p, s, PF_UC_OK, ox, oy), k_poor = scatter(p, s, PF_UC_POOR, px, py);
    size_t m_ok = without_aix(p, s, PF_UC_OK), m_poor = without_aix(p, s, PF_UC_POOR);
    int m = 0;
    const size_t kk[2] = {k_ok, k_poor}, mm[2] = {m_ok, m_poor};
    double *xs[2] = {ox, px}, *ys[2] = {oy, py};
    for (int c = 0; c < 2; c++) {
      if (kk[c] + mm[c] == 0) continue; /* no points: no legend entry */
      int len = snprintf(sl[s][c], sizeof sl[s][c], "%s (%zu)", c ? "poor" : "ok", kk[c] - mm[c]);
      if (mm[c] > 0 && len > 0)
        snprintf(sl[s][c] + len - 1, sizeof sl[s][c] - (size_t)len + 1, "; %zu without AIx not shown)", mm[c]);
      ss[s][m++] = (struct pf_plot_series){sl[s][c], xs[c], ys[c], kk[c], PF_PLOT_POINTS,
                                           c ? (ns + s) % PF_PLOT_N_COLORS + 1 : s + 1};
    }
    frame_series(ss[s], m, fx, fy, &ss[s][m]);
    m++;
    pan[np++] = (struct pf_plot_panel){"AIx (%)", "u_c (m/s)", ss[s], m, 1, 1};
  }
  char title[200];
  snprintf(title, sizeof title, "u_c across the cohort: n = %zu rows, %zu %s%s", p->n, counted,
           include_poor ? "ok or poor" : "ok", p->n_sites > ns ? " (first 4 sites)" : "");
  if (np == 0) pan[np++] = (struct pf_plot_panel){"u_c (m/s)", "recordings", NULL, 0, 1, 1};
  enum pf_status st = pf_plot_write(path, pf_plot_format_from_path(path), title, pan, np, err);
  free(buf);
  return st;
}
