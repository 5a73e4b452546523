/* indices.h: the classic pulse-wave indices of a representative beat, with
 * SphygmoCor-compatible definitions: SBP, DBP, PP, MAP (mean over the beat),
 * HR, dicrotic notch, ejection duration, the inflection points P1 and P2,
 * AP = P2 - P1, AIx = AP/PP and AIx@75. An index that cannot be found is
 * NaN with a reason; it is never made up. docs/formats.md defines each. */
/* Contract: pf_indices_compute reads the beat and fills the caller's
 * struct pf_indices (no allocation); pf_index_info returns the library's
 * const table. It does not resample: it evaluates the beat's interpolant
 * (PCHIP) where it needs values between samples. Reentrant. Stack: small. */
#ifndef PULSEFIT_INDICES_H
#define PULSEFIT_INDICES_H

#include "pulsefit/status.h"
#include "pulsefit/waveform.h"
#include "pulsefit/export.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Identifies one index (the order of the table printed by inspect). */
enum pf_index_id {
  PF_IDX_SBP = 0,  /* systolic (max) pressure */
  PF_IDX_DBP,      /* diastolic pressure: min of the first 75 % of the beat */
  PF_IDX_PP,       /* pulse pressure SBP - DBP */
  PF_IDX_MAP,      /* mean pressure over the beat */
  PF_IDX_HR,       /* heart rate 60/period */
  PF_IDX_T_SYS,    /* time of the systolic peak */
  PF_IDX_T_NOTCH,  /* time of the dicrotic notch */
  PF_IDX_P_NOTCH,  /* pressure at the notch */
  PF_IDX_ED,       /* ejection duration: foot to the incisura (formats.md) */
  PF_IDX_T1,       /* time of the first systolic shoulder / peak P1 */
  PF_IDX_P1,       /* pressure P1 */
  PF_IDX_T2,       /* time of the second systolic peak P2 */
  PF_IDX_P2,       /* pressure P2 */
  PF_IDX_AP,       /* augmentation pressure P2 - P1 */
  PF_IDX_AIX,      /* augmentation index AP/PP, % */
  PF_IDX_AIX75,    /* AIx + 0.48 (HR - 75) normalised to HR 75, % */
  PF_IDX_COUNT     /* number of indices */
};

/* The indices of one beat. Missing values are NaN and missing[id] says why
 * (a constant string); present values have missing[id] == NULL. */
struct pf_indices {
  double sbp_mmhg;       /* systolic pressure, mmHg */
  double dbp_mmhg;       /* diastolic pressure, mmHg */
  double pp_mmhg;        /* pulse pressure, mmHg */
  double map_mmhg;       /* mean arterial pressure (mean over the beat), mmHg */
  double hr_bpm;         /* heart rate, /min */
  double t_sys_s;        /* time of the systolic maximum from the foot, s */
  double t_notch_s;      /* time of the dicrotic notch from the foot, s */
  double p_notch_mmhg;   /* pressure at the notch, mmHg */
  double ed_s;           /* ejection duration (foot to the incisura at the notch), s */
  double t1_s;           /* time of P1 from the foot, s */
  double p1_mmhg;        /* first systolic peak / shoulder P1, mmHg */
  double t2_s;           /* time of P2 from the foot, s */
  double p2_mmhg;        /* second systolic peak / shoulder P2, mmHg */
  double ap_mmhg;        /* augmentation pressure P2 - P1, mmHg */
  double aix_pct;        /* augmentation index 100 AP/PP, % */
  double aix75_pct;      /* AIx - 0.48 (75 - HR), %; only for HR 40-110 */
  const char *missing[PF_IDX_COUNT]; /* NULL = present; else why missing */
};

/* Descriptor of one index, for tables and JSON. */
struct pf_index_info {
  const char *label;  /* short label, e.g. "SBP" */
  const char *key;    /* JSON / CSV key with its unit, e.g. "sbp_mmHg" */
  const char *unit;   /* unit as printed: "mmHg", "ms", "/min", "%" */
  double scale;       /* printed value = stored value * scale (s -> ms) */
};

/* The descriptor of index id (id < PF_IDX_COUNT), never NULL. */
PF_API const struct pf_index_info *pf_index_info(enum pf_index_id id);

/* The stored value of index id of ix (NaN when missing). */
PF_API double pf_index_value(const struct pf_indices *ix, enum pf_index_id id);

/* Computes the indices of beat (its foot at t = 0, one period long).
 * Always fills out; returns PF_ERR_INVALID (err says why) only when beat
 * has fewer than 8 samples, otherwise PF_OK, with the indices that could
 * not be found NaN and their reasons in out->missing. */
PF_API enum pf_status pf_indices_compute(const struct pf_beat *beat,
                                         struct pf_indices *out, struct pf_error *err);

#ifdef __cplusplus
}
#endif

#endif
