/* beat.c: from a recording to one representative beat. Beat onsets by the
 * intersecting-tangent foot, ectopic/artefact rejection (length outside
 * 0.6-1.5 x the median), ensemble averaging aligned at the foot, the
 * beat-to-beat variability, beat alloc/free, and pf_beat_eval and
 * pf_beat_resample on the PCHIP interpolant of pchip.c. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "pulsefit/waveform.h"
#include "input/pchip.h"
#include "input/series.h"
#include "base/util.h"

#define REFRACTORY_S 0.25   /* shortest beat considered: HR 240/min */
#define FOOT_SEARCH_S 0.30  /* the foot is searched this far before the upstroke */
#define SLOPE_FRACTION 0.40 /* an upstroke has dP/dt above 40 % of the 98th pct */
#define SINGLE_MAX_S 3.0    /* a recording without beats up to 3 s is one beat */
#define MIN_BEAT_S 0.20     /* fewer samples than this is not a beat */
#define FLAT_PP_MMHG 2.0         /* a range below 2 mmHg is a flat line (as in the fit) */
#define DICROTIC_RISE_S 0.30    /* an upstroke's rise is measured over 300 ms */
#define DICROTIC_WINDOW_S 2.0    /* ... against the upstrokes within +-2 s */
#define DICROTIC_RISE_FRAC 0.5   /* a beat rises by >= 50 % of the largest rise */
#define DICROTIC_START_FRAC 0.5  /* ... from the lower half of the range */
#define ECTOPIC_LO 0.6      /* beats shorter than 0.6 x median are rejected */
#define ECTOPIC_HI 1.5      /* beats longer than 1.5 x median are rejected */

/* ---- beats (alloc/free) ---------------------------------------------- */

struct pf_beat *pf_beat_alloc(size_t n, double rate_hz) {
  if (n == 0 || !(rate_hz > 0)) return NULL;
  struct pf_beat *b = calloc(1, sizeof *b);
  if (b == NULL) return NULL;
  b->t_s = malloc(n * sizeof *b->t_s);
  b->p_mmhg = malloc(n * sizeof *b->p_mmhg);
  if (b->t_s == NULL || b->p_mmhg == NULL) {
    pf_beat_free(b);
    return NULL;
  }
  b->n = n;
  b->rate_hz = rate_hz;
  b->period_s = (double)n / rate_hz;
  for (size_t i = 0; i < n; i++) b->t_s[i] = (double)i / rate_hz;
  return b;
}

void pf_beat_free(struct pf_beat *b) {
  if (b == NULL) return;
  free(b->t_s);
  free(b->p_mmhg);
  free(b);
}

/* ---- evaluation and resampling (PCHIP, input/pchip.h) ---------------- */

double pf_beat_eval1(const struct pf_beat *beat, double t_s) {
  return pf_pchip(NULL, beat->p_mmhg, beat->n, t_s * beat->rate_hz);
}

void pf_beat_eval(const struct pf_beat *beat, const double *t_s, size_t n,
                  double *p_mmhg) {
  for (size_t i = 0; i < n; i++) p_mmhg[i] = pf_beat_eval1(beat, t_s[i]);
}

enum pf_status pf_beat_resample(const struct pf_beat *beat, double rate_hz,
                                struct pf_beat **out) {
  *out = NULL;
  if (!(rate_hz > 0) || !isfinite(rate_hz) || beat == NULL) return PF_ERR_INVALID;
  double nn = round(beat->period_s * rate_hz);
  if (nn < 2 || nn > 1e8) return PF_ERR_INVALID;
  struct pf_beat *b = pf_beat_alloc((size_t)nn, rate_hz);
  if (b == NULL) return PF_ERR_NOMEM;
  pf_beat_eval(beat, b->t_s, b->n, b->p_mmhg);
  *out = b;
  return PF_OK;
}

/* ---- onsets ------------------------------------------------------------- */

/* Smoothed derivative dP/dt (mmHg/s): central difference over +-h samples
 * (h ~ 8 ms), one-sided at the ends. */
static void derivative(const double *p, size_t n, double rate, double *d) {
  size_t h = (size_t)fmax(1, round(0.008 * rate));
  for (size_t i = 0; i < n; i++) {
    size_t a = i >= h ? i - h : 0, b = i + h < n ? i + h : n - 1;
    d[i] = b > a ? (p[b] - p[a]) * rate / (double)(b - a) : 0;
  }
}

/* The q-quantile (0..1, util.h's type 7) of v[0..n-1] (sorted copy in tmp). */
static double quantile(const double *v, size_t n, double q, double *tmp) {
  memcpy(tmp, v, n * sizeof *tmp);
  qsort(tmp, n, sizeof *tmp, pf_cmp_double);
  return pf_quantile_sorted_type7(tmp, n, q);
}

/* Upstrokes: in each run of dP/dt above the threshold, the sample of
 * steepest rise; two within the refractory time keep the steeper. Writes
 * up to cap indices to up[]; returns how many. */
static size_t find_upstrokes(const double *d, size_t n, double rate, double thr,
                             size_t *up, size_t cap) {
  size_t m = 0, refr = (size_t)(REFRACTORY_S * rate);
  for (size_t i = 0; i < n;) {
    if (d[i] <= thr) {
      i++;
      continue;
    }
    size_t best = i;
    for (; i < n && d[i] > thr; i++)
      if (d[i] > d[best]) best = i;
    if (m > 0 && best - up[m - 1] < refr) {
      if (d[best] > d[up[m - 1]]) up[m - 1] = best;
    } else if (m < cap) {
      up[m++] = best;
    }
  }
  return m;
}

/* Intersecting-tangent foot of the upstroke at u (fractional sample): the
 * tangent at the steepest point meets the horizontal through the minimum of
 * the preceding FOOT_SEARCH_S (not before lo). Returns -1 when the minimum
 * lies at the start of the record (the foot may be outside it). */
static double tangent_foot(const double *p, const double *d, size_t u, size_t lo,
                           double rate) {
  size_t w = (size_t)(FOOT_SEARCH_S * rate);
  size_t a = u > w ? u - w : 0;
  if (a < lo) a = lo;
  size_t imin = a;
  for (size_t i = a; i <= u; i++)
    if (p[i] < p[imin]) imin = i;
  if (imin == 0) return -1;
  double slope = d[u] / rate; /* mmHg per sample */
  if (!(slope > 0)) return (double)imin;
  double f = (double)u - (p[u] - p[imin]) / slope;
  return fmin(fmax(f, (double)imin), (double)u);
}

/* Drops the upstrokes that are dicrotic (or other secondary) waves, not
 * beats: a beat's upstroke starts near the diastolic level and rises by
 * about the pulse pressure, a dicrotic wave starts from the notch, high
 * in the pulse, and rises by a fraction of it. An upstroke is kept when its
 * rise (maximum of the next DICROTIC_RISE_S minus the minimum of the
 * preceding FOOT_SEARCH_S) is at least DICROTIC_RISE_FRAC of the largest
 * rise within +-DICROTIC_WINDOW_S, and its start lies in the lower half of
 * the pressure range there. rise[] is work space (n values). Returns the
 * upstrokes kept (compacted in up[]). */
static size_t drop_dicrotic(const double *p, size_t n, double rate, size_t *up, size_t nu,
                            double *rise) {
  size_t back = (size_t)(FOOT_SEARCH_S * rate), ahead = (size_t)(DICROTIC_RISE_S * rate);
  size_t win = (size_t)(DICROTIC_WINDOW_S * rate);
  double *start = rise + nu; /* rise has n >= 2 nu entries: nu upstrokes are >= 0.25 s apart */
  if (2 * nu > n) return nu;
  for (size_t k = 0; k < nu; k++) {
    size_t a = up[k] > back ? up[k] - back : 0, b = up[k] + ahead < n ? up[k] + ahead : n - 1;
    double lo = p[up[k]], hi = p[up[k]];
    for (size_t i = a; i <= up[k]; i++) lo = fmin(lo, p[i]);
    for (size_t i = up[k]; i <= b; i++) hi = fmax(hi, p[i]);
    rise[k] = hi - lo;
    start[k] = lo;
  }
  size_t m = 0;
  double near[64];
  for (size_t k = 0; k < nu; k++) {
    size_t a = up[k] > win ? up[k] - win : 0, b = up[k] + win < n ? up[k] + win : n - 1;
    double lo = INFINITY, hi = -INFINITY;
    size_t nn = 0;
    for (size_t j = 0; j < nu && nn < 64; j++)
      if (up[j] >= a && up[j] <= b) near[nn++] = rise[j];
    qsort(near, nn, sizeof *near, pf_cmp_double);
    /* the reference rise: the largest of up to 3 upstrokes, else the upper
     * quartile (robust to a flush artefact, and half the upstrokes may be
     * dicrotic) */
    double ref = nn < 4 ? near[nn - 1] : near[(size_t)(0.75 * (double)(nn - 1))];
    for (size_t i = a; i <= b; i++) {
      lo = fmin(lo, p[i]);
      hi = fmax(hi, p[i]);
    }
    int low_start = start[k] - lo <= DICROTIC_START_FRAC * (hi - lo);
    if (rise[k] >= DICROTIC_RISE_FRAC * ref && (low_start || nn >= 4)) up[m++] = up[k];
  }
  return m;
}

/* Finds the beat feet of r (fractional samples, ascending). *feet is
 * malloc'd; returns the count, or -1 when out of memory. */
static long find_feet(const struct pf_recording *r, double **feet) {
  size_t n = r->n;
  double *d = malloc(n * sizeof *d), *tmp = malloc(n * sizeof *tmp);
  size_t cap = (size_t)((double)n / (REFRACTORY_S * r->rate_hz)) + 2;
  size_t *up = malloc(cap * sizeof *up);
  double *f = malloc(cap * sizeof *f);
  long m = -1;
  if (d && tmp && up && f) {
    derivative(r->p_mmhg, n, r->rate_hz, d);
    double thr = SLOPE_FRACTION * quantile(d, n, 0.98, tmp);
    size_t nu = thr > 0 ? find_upstrokes(d, n, r->rate_hz, thr, up, cap) : 0;
    nu = drop_dicrotic(r->p_mmhg, n, r->rate_hz, up, nu, tmp);
    m = 0;
    for (size_t k = 0; k < nu; k++) {
      double ft = tangent_foot(r->p_mmhg, d, up[k], k ? up[k - 1] : 0, r->rate_hz);
      if (ft >= 0 && (m == 0 || ft > f[m - 1])) f[m++] = ft;
    }
  }
  free(d);
  free(tmp);
  free(up);
  if (m < 0) free(f);
  else *feet = f;
  return m;
}

/* ---- ensemble --------------------------------------------------------- */

/* Median of v[0..n-1] (n > 0, util.h's definition), using tmp. */
static double median(const double *v, size_t n, double *tmp) {
  memcpy(tmp, v, n * sizeof *tmp);
  return pf_median(tmp, n);
}

/* Averages the used beats (len[j] > 0) sampled from foot[j] on the common
 * grid, each up to its own length, into b (b->n samples). Returns the
 * number of samples with at least one beat. */
static size_t average(const struct pf_recording *r, const double *foot,
                      const double *len, size_t nb, struct pf_beat *b,
                      double *cnt) {
  memset(b->p_mmhg, 0, b->n * sizeof *b->p_mmhg);
  memset(cnt, 0, b->n * sizeof *cnt);
  for (size_t j = 0; j < nb; j++) {
    if (len[j] <= 0) continue;
    for (size_t k = 0; k < b->n && (double)k < len[j]; k++) {
      b->p_mmhg[k] += pf_pchip(NULL, r->p_mmhg, r->n, foot[j] + (double)k);
      cnt[k] += 1;
    }
  }
  size_t k = 0;
  while (k < b->n && cnt[k] > 0) {
    b->p_mmhg[k] /= cnt[k];
    k++;
  }
  return k;
}

/* Mean and SD of v[j] over used beats (len[j] > 0). */
static void mean_sd(const double *v, const double *len, size_t nb, double *mean,
                    double *sd) {
  double s = 0, s2 = 0;
  size_t m = 0;
  for (size_t j = 0; j < nb; j++)
    if (len[j] > 0) {
      s += v[j];
      s2 += v[j] * v[j];
      m++;
    }
  *mean = m ? s / (double)m : NAN;
  *sd = m > 1 ? sqrt(fmax(0, (s2 - s * s / (double)m) / (double)(m - 1))) : 0;
}

/* Per-beat systolic and foot pressure and the RMS of beat - average. */
static void variability(const struct pf_recording *r, const double *foot,
                        const double *len, size_t nb, const struct pf_beat *b,
                        double *sys, double *dia, struct pf_input_report *rep) {
  double ss = 0;
  size_t cnt = 0;
  for (size_t j = 0; j < nb; j++) {
    sys[j] = -INFINITY;
    dia[j] = pf_pchip(NULL, r->p_mmhg, r->n, foot[j]);
    for (size_t k = 0; (double)k < len[j] && len[j] > 0; k++) {
      double p = pf_pchip(NULL, r->p_mmhg, r->n, foot[j] + (double)k);
      sys[j] = fmax(sys[j], p);
      if (k < b->n) {
        ss += (p - b->p_mmhg[k]) * (p - b->p_mmhg[k]);
        cnt++;
      }
    }
  }
  double m;
  mean_sd(sys, len, nb, &m, &rep->sbp_sd_mmhg);
  mean_sd(dia, len, nb, &m, &rep->dbp_sd_mmhg);
  rep->rms_residual_mmhg = cnt ? sqrt(ss / (double)cnt) : 0;
}

/* Marks beats outside 0.6-1.5 x the median length as rejected (len 0). */
static size_t reject_ectopic(double *len, size_t nb, double med) {
  size_t used = 0;
  for (size_t j = 0; j < nb; j++) {
    if (len[j] < ECTOPIC_LO * med || len[j] > ECTOPIC_HI * med) len[j] = 0;
    else used++;
  }
  return used;
}

/* Fills the beat statistics of rep and its warnings. */
static void report_beats(struct pf_input_report *rep, const double *len,
                         size_t nb, size_t used, double med, double rate) {
  double mean, sd;
  mean_sd(len, len, nb, &mean, &sd);
  rep->continuous = 1;
  rep->beats_found = (int)nb;
  rep->beats_used = (int)used;
  rep->beats_rejected = (int)(nb - used);
  rep->period_median_s = med / rate;
  rep->period_mean_s = mean / rate;
  rep->period_sd_s = sd / rate;
  if (nb > used)
    pf_report_warn(rep, PF_WARN_REJECTED,
                   "%zu of %zu beats rejected: length outside 0.6-1.5 x the "
                   "median %.3f s", nb - used, nb, med / rate);
  if (used < 3)
    pf_report_warn(rep, PF_WARN_FEW_BEATS, "only %zu beat(s) averaged", used);
  if (sd > 0.1 * mean)
    pf_report_warn(rep, PF_WARN_VARIABLE,
                   "variable beat length: SD %.0f ms is over 10 %% of the mean",
                   1e3 * sd / rate);
}

/* Ensemble-averages the beats between consecutive feet into *out. */
static enum pf_status ensemble(const struct pf_recording *r, const double *feet,
                               size_t nf, struct pf_beat **out,
                               struct pf_input_report *rep) {
  size_t nb = nf - 1;
  double *len = malloc(nb * sizeof *len), *tmp = malloc(3 * nb * sizeof *tmp);
  enum pf_status st = len && tmp ? PF_OK : PF_ERR_NOMEM;
  struct pf_beat *b = NULL;
  double *cnt = NULL;
  if (st == PF_OK) {
    for (size_t j = 0; j < nb; j++) len[j] = feet[j + 1] - feet[j];
    double med = median(len, nb, tmp);
    size_t used = reject_ectopic(len, nb, med);
    b = used ? pf_beat_alloc((size_t)fmax(2, round(med)), r->rate_hz) : NULL;
    cnt = b ? malloc(b->n * sizeof *cnt) : NULL;
    if (cnt == NULL) st = PF_ERR_NOMEM;
    if (st == PF_OK) {
      size_t k = average(r, feet, len, nb, b, cnt);
      b->n = k;
      b->period_s = (double)k / b->rate_hz;
      report_beats(rep, len, nb, used, med, r->rate_hz);
      variability(r, feet, len, nb, b, tmp + nb, tmp + 2 * nb, rep);
    }
  }
  free(len);
  free(tmp);
  free(cnt);
  if (st != PF_OK) pf_beat_free(b);
  else *out = b;
  return st;
}

/* A single beat, used as it is. */
static enum pf_status single(const struct pf_recording *r, struct pf_beat **out,
                             struct pf_input_report *rep) {
  struct pf_beat *b = pf_beat_alloc(r->n, r->rate_hz);
  if (b == NULL) return PF_ERR_NOMEM;
  memcpy(b->p_mmhg, r->p_mmhg, r->n * sizeof *b->p_mmhg);
  rep->continuous = 0;
  rep->beats_found = rep->beats_used = 1;
  rep->beats_rejected = 0;
  rep->period_median_s = rep->period_mean_s = b->period_s;
  rep->period_sd_s = 0;
  *out = b;
  return PF_OK;
}

enum pf_status pf_beat_from_recording(const struct pf_recording *rec,
                                      struct pf_beat **out,
                                      struct pf_input_report *rep,
                                      struct pf_error *err) {
  struct pf_input_report rep0;
  if (rep == NULL) {
    memset(&rep0, 0, sizeof rep0);
    rep = &rep0;
  }
  *out = NULL;
  double dur = (double)rec->n / rec->rate_hz;
  if (rec->n < 8 || dur < MIN_BEAT_S)
    return pf_error_set(err, PF_ERR_INVALID, NULL, 0,
                        "%zu samples (%.3f s): fewer samples than one beat",
                        rec->n, dur);
  double *feet = NULL;
  long nf = rec->single_beat ? 0 : find_feet(rec, &feet);
  enum pf_status st;
  if (nf < 0) st = PF_ERR_NOMEM;
  else if (nf >= 2) st = ensemble(rec, feet, (size_t)nf, out, rep);
  else if (dur <= SINGLE_MAX_S) st = single(rec, out, rep);
  else {
    double lo = INFINITY, hi = -INFINITY;
    for (size_t i = 0; i < rec->n; i++) {
      lo = fmin(lo, rec->p_mmhg[i]);
      hi = fmax(hi, rec->p_mmhg[i]);
    }
    /* longer than one beat and no upstroke: nothing to fit, exit 3 (a flat
     * beat of up to 3 s is read as one beat and reported unfittable, exit 4) */
    st = hi - lo < FLAT_PP_MMHG
             ? pf_error_set(err, PF_ERR_INVALID, NULL, 0,
                            "a flat line: %.1f s of recording within %.2f mmHg, no beats",
                            dur, hi - lo)
             : pf_error_set(err, PF_ERR_INVALID, NULL, 0,
                            "no beats found in %.1f s of recording (no pulse upstrokes)",
                            dur);
  }
  free(feet);
  if (st == PF_ERR_NOMEM) pf_error_set(err, st, NULL, 0, "out of memory");
  if (st == PF_OK && (*out)->n < 8) {
    pf_beat_free(*out);
    *out = NULL;
    st = pf_error_set(err, PF_ERR_INVALID, NULL, 0,
                      "the representative beat has fewer than 8 samples");
  }
  return st;
}
