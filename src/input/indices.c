/* indices.c: pulse-wave indices of a representative beat (indices.h) with
 * SphygmoCor-compatible definitions: SBP = max, DBP = min of the first 75 %, PP, MAP = mean
 * over the beat, HR = 60/period, the dicrotic notch (the first pressure
 * minimum after the steepest late-systolic fall, else the largest
 * curvature there), ED = foot to the incisura (d2P/dt2 peak at the
 * notch), the systolic inflection
 * points P1, P2 (peaks of P or minima/maxima of dP/dt), AP, AIx, AIx@75. */
#include <math.h>
#include <stddef.h>
#include <stdlib.h>

#include "pulsefit/indices.h"
#include "input/pchip.h"

#define NOTCH_SEARCH_END 0.75 /* the notch is searched up to 75 % of the beat */
#define ED_BEFORE_NOTCH_S 0.0625 /* the incisura is searched 62 ms before the notch */
#define DBP_WINDOW 0.75       /* DBP is the minimum of the first 75 % */
#define RISE_WINDOW_S 0.15    /* a notch is followed by a rise within 150 ms */

static const struct pf_index_info infos[PF_IDX_COUNT] = {
    {"SBP", "sbp_mmHg", "mmHg", 1},      {"DBP", "dbp_mmHg", "mmHg", 1},
    {"PP", "pp_mmHg", "mmHg", 1},        {"MAP", "map_mmHg", "mmHg", 1},
    {"HR", "hr_per_min", "/min", 1},     {"T_sys", "t_sys_ms", "ms", 1e3},
    {"T_notch", "t_notch_ms", "ms", 1e3}, {"P_notch", "p_notch_mmHg", "mmHg", 1},
    {"ED", "ed_ms", "ms", 1e3},          {"T1", "t1_ms", "ms", 1e3},
    {"P1", "p1_mmHg", "mmHg", 1},        {"T2", "t2_ms", "ms", 1e3},
    {"P2", "p2_mmHg", "mmHg", 1},        {"AP", "ap_mmHg", "mmHg", 1},
    {"AIx", "aix_pct", "%", 1},          {"AIx@75", "aix75_pct", "%", 1},
};

const struct pf_index_info *pf_index_info(enum pf_index_id id) {
  return &infos[(unsigned)id < PF_IDX_COUNT ? id : 0];
}

double pf_index_value(const struct pf_indices *ix, enum pf_index_id id) {
  const double v[PF_IDX_COUNT] = {
      ix->sbp_mmhg, ix->dbp_mmhg, ix->pp_mmhg,    ix->map_mmhg,  ix->hr_bpm,
      ix->t_sys_s,  ix->t_notch_s, ix->p_notch_mmhg, ix->ed_s,   ix->t1_s,
      ix->p1_mmhg,  ix->t2_s,     ix->p2_mmhg,    ix->ap_mmhg,   ix->aix_pct,
      ix->aix75_pct};
  return (unsigned)id < PF_IDX_COUNT ? v[id] : NAN;
}

/* Work arrays: the beat and its first and second differences per sample. */
struct shape {
  const double *p;  /* pressures */
  double *d1;       /* dP/di, central differences */
  double *d2;       /* d2P/di2 */
  double *d2s;      /* smoothed d2P/di2 (two least-squares slopes) */
  double *d3;       /* smoothed d3P/di3 (three least-squares slopes) */
  size_t n;         /* samples */
  double rate;      /* Hz */
  double pp;        /* pulse pressure */
};

/* Least-squares slope of v over +-m samples (the straight line through
 * 2m + 1 points; fewer at the ends), per sample. */
static void ls_slope(const double *v, size_t n, size_t m, double *out) {
  for (size_t i = 0; i < n; i++) {
    size_t a = i >= m ? i - m : 0, b = i + m < n ? i + m : n - 1;
    double sx = 0, sy = 0, sxx = 0, sxy = 0, k = (double)(b - a + 1);
    for (size_t j = a; j <= b; j++) {
      double x = (double)j - (double)i;
      sx += x;
      sy += v[j];
      sxx += x * x;
      sxy += x * v[j];
    }
    double den = k * sxx - sx * sx;
    out[i] = den > 0 ? (k * sxy - sx * sy) / den : 0;
  }
}

/* The smoothed third derivative of SphygmoCor's T1 shoulder: three
 * successive least-squares slopes over +-3 samples at 128 Hz (+-23 ms). */
static void third_derivative(struct shape *s) {
  size_t m = (size_t)fmax(1, round(3.0 * s->rate / 128.0));
  ls_slope(s->p, s->n, m, s->d3);
  ls_slope(s->d3, s->n, m, s->d2s);
  ls_slope(s->d2s, s->n, m, s->d3);
}

static void differences(struct shape *s) {
  size_t n = s->n;
  for (size_t i = 0; i < n; i++) {
    size_t a = i ? i - 1 : 0, b = i + 1 < n ? i + 1 : n - 1;
    s->d1[i] = (s->p[b] - s->p[a]) / (double)(b - a);
    s->d2[i] = i && i + 1 < n ? s->p[i + 1] - 2 * s->p[i] + s->p[i - 1] : 0;
  }
}

/* Sub-sample position of the extremum of v near i (parabola through
 * i-1, i, i+1), within +-0.5. */
static double refine(const double *v, size_t n, size_t i) {
  if (i == 0 || i + 1 >= n) return (double)i;
  double den = v[i - 1] - 2 * v[i] + v[i + 1];
  if (den == 0) return (double)i;
  double off = 0.5 * (v[i - 1] - v[i + 1]) / den;
  return (double)i + fmax(-0.5, fmin(0.5, off));
}

/* Index of the largest (sign +1) / smallest (-1) of v over [a, b]. */
static size_t arg_ext(const double *v, size_t a, size_t b, int sign) {
  size_t k = a;
  for (size_t i = a; i <= b; i++)
    if (sign * v[i] > sign * v[k]) k = i;
  return k;
}

/* The notch (fractional sample) or -1: the lowest local minimum of P
 * after the steepest fall following the peak (up to 75 % of the beat) that
 * is followed by a rise; without one, the largest local maximum of d2P
 * there (the incisura as an inflection). */
static double find_notch(const struct shape *s, size_t i_sys) {
  size_t end = (size_t)(NOTCH_SEARCH_END * (double)s->n);
  if (end + 2 > s->n) end = s->n - 2;
  if (i_sys + 2 >= end) return -1;
  size_t i_fall = arg_ext(s->d1, i_sys + 1, end, -1);
  size_t rise = (size_t)(RISE_WINDOW_S * s->rate) + 1;
  size_t best = 0;
  for (size_t i = i_fall + 1; i <= end; i++) {
    if (!(s->p[i] < s->p[i - 1] && s->p[i] <= s->p[i + 1])) continue;
    size_t e = i + rise < s->n ? i + rise : s->n - 1;
    if (s->p[arg_ext(s->p, i, e, +1)] > s->p[i] + 2e-3 * s->pp &&
        (best == 0 || s->p[i] < s->p[best]))
      best = i;
  }
  if (best != 0) return refine(s->p, s->n, best);
  if (i_fall + 1 >= end) return -1;
  size_t k = arg_ext(s->d2, i_fall + 1, end, +1);
  int inside = k > i_fall + 1 && k < end && s->d2[k] > s->d2[k - 1] &&
               s->d2[k] >= s->d2[k + 1];
  return inside && s->d2[k] > 0 ? refine(s->d2, s->n, k) : -1;
}

/* A local maximum of P strictly inside (a, b), or 0. */
static size_t peak_in(const struct shape *s, size_t a, size_t b) {
  for (size_t i = a + 1; i < b && i + 1 < s->n; i++)
    if (s->p[i] > s->p[i - 1] && s->p[i] >= s->p[i + 1]) return i;
  return 0;
}

/* The deepest local minimum (sign -1) or highest maximum (+1) of dP/dt
 * inside (a, b) with dP/dt of sign want (+1 rising, -1 falling) that the
 * slope recovers from by 2 % of the upstroke slope; 0 when none. */
static size_t shoulder_in(const struct shape *s, size_t a, size_t b, int sign,
                          int want, double up_slope) {
  size_t best = 0;
  for (size_t i = a + 1; i < b && i + 1 < s->n; i++) {
    const double *d = s->d1;
    int ext = sign < 0 ? d[i] < d[i - 1] && d[i] <= d[i + 1]
                       : d[i] > d[i - 1] && d[i] >= d[i + 1];
    if (!ext || want * d[i] <= 0) continue;
    size_t o = arg_ext(d, i, b, -sign);
    if (fabs(d[o] - d[i]) < 0.02 * up_slope) continue;
    if (best == 0 || sign * d[i] > sign * d[best]) best = i;
  }
  return best;
}

/* P1 and P2 (fractional samples t1, t2) in systole [0, i_notch]. Returns
 * 0 when found, -1 when P1 is not (no inflection before the peak and none
 * after it). */
static int find_p1_p2(const struct shape *s, size_t i_sys, size_t i_notch,
                      double *t1, double *t2) {
  size_t i_up = arg_ext(s->d1, 0, i_sys, +1);
  double up = s->d1[i_up];
  size_t k = peak_in(s, i_up, i_sys);
  if (k == 0) k = shoulder_in(s, i_up, i_sys, -1, +1, up);
  if (k != 0 && s->d1[k] > 0 && !(s->p[k] < s->p[k - 1])) {
    /* a shoulder: SphygmoCor's T1 is the largest positive maximum of the
     * third derivative before it (the knee of the shoulder) */
    size_t best = 0;
    for (size_t i = i_up + 1; i < k && i + 1 < s->n; i++)
      if (s->d3[i] > 0 && s->d3[i] > s->d3[i - 1] && s->d3[i] >= s->d3[i + 1] &&
          (best == 0 || s->d3[i] > s->d3[best]))
        best = i;
    if (best != 0) {
      *t1 = refine(s->d3, s->n, best);
      *t2 = refine(s->p, s->n, i_sys);
      return 0;
    }
  }
  if (k != 0) { /* type A: an early peak or shoulder, then the maximum */
    *t1 = s->p[k] < s->p[k - 1] || s->d1[k] <= 0 ? refine(s->p, s->n, k)
                                                 : refine(s->d1, s->n, k);
    *t2 = refine(s->p, s->n, i_sys);
    return 0;
  }
  *t1 = refine(s->p, s->n, i_sys); /* type C: the maximum, then a later one */
  size_t e = i_notch > 0 ? i_notch : (size_t)(NOTCH_SEARCH_END * (double)s->n);
  k = peak_in(s, i_sys + 1, e);
  if (k != 0) {
    *t2 = refine(s->p, s->n, k);
    return 0;
  }
  k = shoulder_in(s, i_sys, e, +1, -1, up);
  if (k != 0) {
    *t2 = refine(s->d1, s->n, k);
    return 0;
  }
  /* SphygmoCor's late shoulder: the lowest local minimum of the smoothed
   * d2P/dt2 from 31 ms after the peak to 16 ms before the notch, and T2 the
   * lowest minimum of d3P/dt3 between them while P falls (else the d2
   * minimum itself) */
  size_t lz = (size_t)fmax(1, round(4.0 * s->rate / 128.0));
  size_t sz = (size_t)fmax(1, round(2.0 * s->rate / 128.0));
  size_t sh = 0;
  for (size_t i = i_sys + lz; i + sz < e && i + 1 < s->n; i++)
    if (s->d2s[i] < s->d2s[i - 1] && s->d2s[i] <= s->d2s[i + 1] &&
        (sh == 0 || s->d2s[i] < s->d2s[sh]))
      sh = i;
  if (sh == 0) {
    *t2 = -1;
    return 0;
  }
  size_t m3 = 0;
  for (size_t i = i_sys + lz; i < sh; i++)
    if (s->d1[i] < 0 && s->d3[i] < s->d3[i - 1] && s->d3[i] <= s->d3[i + 1] &&
        (m3 == 0 || s->d3[i] < s->d3[m3]))
      m3 = i;
  *t2 = m3 ? refine(s->d3, s->n, m3) : refine(s->d2s, s->n, sh);
  return 0;
}

/* Pressure of the beat at fractional sample x: at a local extremum of P
 * the vertex of the parabola through the three nearest samples (PCHIP is
 * flat at a sampled extremum), elsewhere the PCHIP interpolant. */
static double p_at(const struct shape *s, double x) {
  size_t i = (size_t)lround(x);
  if (i > 0 && i + 1 < s->n &&
      (s->p[i] - s->p[i - 1]) * (s->p[i + 1] - s->p[i]) <= 0) {
    double a = 0.5 * (s->p[i + 1] + s->p[i - 1]) - s->p[i];
    double b = 0.5 * (s->p[i + 1] - s->p[i - 1]);
    double u = x - (double)i;
    return s->p[i] + b * u + a * u * u;
  }
  return pf_pchip(NULL, s->p, s->n, x);
}

static void set_missing(struct pf_indices *o, enum pf_index_id id, const char *why) {
  o->missing[id] = why;
  switch (id) {
    case PF_IDX_T_NOTCH: o->t_notch_s = NAN; break;
    case PF_IDX_P_NOTCH: o->p_notch_mmhg = NAN; break;
    case PF_IDX_ED: o->ed_s = NAN; break;
    case PF_IDX_T1: o->t1_s = NAN; break;
    case PF_IDX_P1: o->p1_mmhg = NAN; break;
    case PF_IDX_T2: o->t2_s = NAN; break;
    case PF_IDX_P2: o->p2_mmhg = NAN; break;
    case PF_IDX_AP: o->ap_mmhg = NAN; break;
    case PF_IDX_AIX: o->aix_pct = NAN; break;
    case PF_IDX_AIX75: o->aix75_pct = NAN; break;
    default: break;
  }
}

/* Pressures and rate: SBP, DBP, PP, MAP (rectangle rule over one period,
 * exact mean of a periodic sampled beat), HR. Returns i_sys. */
static size_t pressures(const struct pf_beat *b, struct pf_indices *o) {
  size_t i_sys = arg_ext(b->p_mmhg, 0, b->n - 1, +1);
  /* DBP: the minimum over the first 75 % of the beat (SphygmoCor's
   * calibration minimum; a late diastolic dip below the foot is not it) */
  size_t i_min = arg_ext(b->p_mmhg, 0, (size_t)(DBP_WINDOW * (double)b->n), -1);
  double sum = 0;
  for (size_t i = 0; i < b->n; i++) sum += b->p_mmhg[i];
  o->sbp_mmhg = b->p_mmhg[i_sys];
  o->dbp_mmhg = b->p_mmhg[i_min];
  o->pp_mmhg = o->sbp_mmhg - o->dbp_mmhg;
  o->map_mmhg = sum / (double)b->n;
  o->hr_bpm = 60.0 / b->period_s;
  o->t_sys_s = (double)i_sys / b->rate_hz;
  return i_sys;
}

/* Augmentation: AP, AIx and AIx@75 (HR 40-110 only). */
static void augmentation(struct pf_indices *o) {
  if (o->missing[PF_IDX_P1] || o->missing[PF_IDX_P2]) {
    const char *why = o->missing[PF_IDX_P1] ? "P1 not found" : "P2 not found";
    set_missing(o, PF_IDX_AP, why);
    set_missing(o, PF_IDX_AIX, why);
    set_missing(o, PF_IDX_AIX75, why);
    return;
  }
  o->ap_mmhg = o->p2_mmhg - o->p1_mmhg;
  if (!(o->pp_mmhg > 0)) {
    set_missing(o, PF_IDX_AIX, "pulse pressure is zero");
    set_missing(o, PF_IDX_AIX75, "pulse pressure is zero");
    return;
  }
  o->aix_pct = 100 * o->ap_mmhg / o->pp_mmhg;
  if (o->hr_bpm < 40 || o->hr_bpm > 110)
    set_missing(o, PF_IDX_AIX75, "HR outside 40-110/min: no AIx@75");
  else
    o->aix75_pct = o->aix_pct - 0.48 * (75 - o->hr_bpm);
}

/* Notch, ED, P1 and P2 from the shape. */
static void timing(const struct shape *s, size_t i_sys, struct pf_indices *o) {
  double xn = find_notch(s, i_sys);
  if (xn < 0) {
    set_missing(o, PF_IDX_T_NOTCH, "no dicrotic notch before 75 % of the beat");
    set_missing(o, PF_IDX_P_NOTCH, "no dicrotic notch before 75 % of the beat");
    set_missing(o, PF_IDX_ED, "no dicrotic notch: ejection end unknown");
  } else {
    o->t_notch_s = o->ed_s = xn / s->rate;
    /* ED: SphygmoCor ends ejection at the incisura, the largest maximum of
     * the smoothed d2P/dt2 in the 62 ms up to the notch minimum */
    size_t i_n = (size_t)lround(xn), w = (size_t)lround(ED_BEFORE_NOTCH_S * s->rate);
    size_t best = 0;
    for (size_t i = i_n > w ? i_n - w : 1; i <= i_n && i + 1 < s->n; i++)
      if (s->d2s[i] > 0 && s->d2s[i] > s->d2s[i - 1] && s->d2s[i] >= s->d2s[i + 1] &&
          (best == 0 || s->d2s[i] > s->d2s[best]))
        best = i;
    if (best > i_sys) o->ed_s = refine(s->d2s, s->n, best) / s->rate;
    o->p_notch_mmhg = p_at(s, xn);
  }
  double t1, t2;
  size_t i_notch = xn > 0 ? (size_t)xn : 0;
  if (find_p1_p2(s, i_sys, i_notch, &t1, &t2) != 0 || t1 < 0) {
    set_missing(o, PF_IDX_T1, "no systolic inflection found");
    set_missing(o, PF_IDX_P1, "no systolic inflection found");
  } else {
    o->t1_s = t1 / s->rate;
    o->p1_mmhg = p_at(s, t1);
  }
  if (t2 < 0 || o->missing[PF_IDX_P1]) {
    set_missing(o, PF_IDX_T2, "no second systolic peak or shoulder before the notch");
    set_missing(o, PF_IDX_P2, "no second systolic peak or shoulder before the notch");
  } else {
    o->t2_s = t2 / s->rate;
    o->p2_mmhg = p_at(s, t2);
  }
}

enum pf_status pf_indices_compute(const struct pf_beat *beat,
                                  struct pf_indices *out, struct pf_error *err) {
  *out = (struct pf_indices){0};
  for (int i = 0; i < PF_IDX_COUNT; i++) out->missing[i] = NULL;
  if (beat == NULL || beat->n < 8) {
    for (int i = 0; i < PF_IDX_COUNT; i++) set_missing(out, i, "beat too short");
    out->sbp_mmhg = out->dbp_mmhg = out->pp_mmhg = out->map_mmhg = NAN;
    out->hr_bpm = out->t_sys_s = NAN;
    return pf_error_set(err, PF_ERR_INVALID, NULL, 0,
                        "a beat needs at least 8 samples for its indices");
  }
  size_t i_sys = pressures(beat, out);
  struct shape s = {beat->p_mmhg, malloc(beat->n * sizeof(double)),
                    malloc(beat->n * sizeof(double)), malloc(beat->n * sizeof(double)),
                    malloc(beat->n * sizeof(double)), beat->n, beat->rate_hz,
                    out->pp_mmhg};
  if (s.d1 == NULL || s.d2 == NULL || s.d2s == NULL || s.d3 == NULL) {
    free(s.d1);
    free(s.d2);
    free(s.d2s);
    free(s.d3);
    return pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
  }
  differences(&s);
  third_derivative(&s);
  timing(&s, i_sys, out);
  augmentation(out);
  free(s.d1);
  free(s.d2);
  free(s.d2s);
  free(s.d3);
  return PF_OK;
}
