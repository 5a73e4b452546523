/* waveform.h: the input layer. Reading pressure recordings (generic CSV/TSV,
 * SphygmoCor CvMS waveform and summary exports, PhysioNet WFDB records),
 * validating them, and turning each into one representative beat: uniform
 * time from 0 s at the pulse foot, pressure in mmHg. Also the interpolant of
 * a beat and its resampling. The indices of a beat are in indices.h. */
/* Contract: the readers allocate their results (*out), which the caller
 * frees with pf_recording_free / pf_beat_free / pf_summary_free; a NULL
 * *out is harmless to free. Resampling: pf_recording_read resamples a
 * recording with small timing jitter to a uniform grid (and says so in the
 * report, PF_WARN_RESAMPLED); pf_beat_from_recording samples the averaged
 * beat on the recording's own grid; only pf_beat_resample changes the
 * rate. Threads: reentrant, no global state (the readers use libcsv and
 * their own state). Stack: small. */
#ifndef PULSEFIT_WAVEFORM_H
#define PULSEFIT_WAVEFORM_H

#include <stddef.h>
#include <stdio.h>

#include "pulsefit/status.h"
#include "pulsefit/export.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Input formats. PF_FMT_AUTO detects the format from the file. */
enum pf_input_format {
  PF_FMT_AUTO = 0,           /* detect (--format auto) */
  PF_FMT_CSV,                /* generic CSV / TSV / semicolon-separated */
  PF_FMT_SPHYGMOCOR_PWA,     /* SphygmoCor CvMS waveform export (*_pwa.txt) */
  PF_FMT_SPHYGMOCOR_SUMMARY, /* SphygmoCor summary export (one row a measurement) */
  PF_FMT_WFDB                /* PhysioNet WFDB record (.hea + .dat) */
};

/* Options of pf_recording_read / pf_beat_read. Zero-initialise
 * ({0} or pf_read_opts_init) for "detect everything". */
struct pf_read_opts {
  enum pf_input_format format; /* PF_FMT_AUTO = detect */
  const char *signal;       /* WFDB signal name ("ABP"), SphygmoCor
                               "radial|aortic|radial-avg|aortic-avg";
                               NULL = default (ABP-like / radial-avg) */
  double rate_hz;           /* sampling rate when the file has no time
                               (one-column CSV); 0 = from the file. Given
                               with a time column it is an error. */
  const char *time_col;     /* CSV time column: header name or 1-based
                               number; NULL = detect */
  const char *pressure_col; /* CSV pressure column: name or number; NULL = detect */
  double from_s;            /* window start, s from the start of the record (0) */
  double to_s;              /* window end, s; <= 0 means the end of the record */
  int same_folder;          /* 1: a WFDB header may name data files only in
                               its own folder (pulsefit batch sets it, as
                               it refuses a manifest's ../) */
  double jitter_tol;        /* largest |dt - median dt| / median dt that is
                               resampled; beyond it the file is rejected.
                               0 = default PF_JITTER_TOL_DEFAULT */
  int one_beat;             /* 1: the file is one beat (as `recover --dump`
                               and `inspect --beat-out` write it): no beat
                               detection, the samples used whole (fit
                               --one-beat) */
};

#define PF_JITTER_TOL_DEFAULT 0.05 /* 5 % of the sampling step */

/* Sets o to the defaults (same as zero-initialising). */
PF_API void pf_read_opts_init(struct pf_read_opts *o);

/* Warning flags (a bit each) of a recording or beat. */
enum pf_warning {
  PF_WARN_RESAMPLED = 1u << 0,      /* small timing jitter: resampled to a uniform grid */
  PF_WARN_P_LOW = 1u << 1,          /* pressure below 0 mmHg */
  PF_WARN_P_HIGH = 1u << 2,         /* pressure above 300 mmHg */
  PF_WARN_NOT_SYSTEMIC = 1u << 3,   /* looks like a non-systemic pressure (e.g. PAP) */
  PF_WARN_FEW_BEATS = 1u << 4,      /* fewer than 3 beats were used */
  PF_WARN_VARIABLE = 1u << 5,       /* beat-to-beat variability is high */
  PF_WARN_REJECTED = 1u << 6,       /* some beats were rejected as ectopic/artefact */
  PF_WARN_PADDING = 1u << 7,        /* padding / missing samples were trimmed */
  PF_WARN_NO_UNIT = 1u << 8         /* pressure unit not stated, mmHg assumed */
};

#define PF_MAX_WARNINGS 12
#define PF_WARNING_TEXT_MAX 160

/* What the reader found and did: the "report" of a read. */
struct pf_input_report {
  enum pf_input_format format;  /* format read (detected or forced) */
  char signal[64];              /* name of the signal / column used */
  double rate_hz;               /* sampling rate of the recording, Hz */
  double duration_s;            /* duration of the (windowed) recording, s */
  size_t n_samples;             /* samples in the (windowed) recording */
  int resampled;                /* 1 when jitter was resampled to a uniform grid */
  double jitter_max;            /* largest |dt - median dt| / median dt seen */
  int continuous;               /* 1 = several beats, ensemble-averaged;
                                   0 = used as one beat */
  int beats_found;              /* complete foot-to-foot beats detected */
  int beats_used;               /* beats in the ensemble average */
  int beats_rejected;           /* rejected: length outside 0.6-1.5 x median */
  double period_median_s;       /* median foot-to-foot length of the found beats */
  double period_mean_s;         /* mean length of the used beats, s */
  double period_sd_s;           /* SD of the used beat lengths, s */
  double sbp_sd_mmhg;           /* SD of the per-beat systolic pressure, mmHg */
  double dbp_sd_mmhg;           /* SD of the per-beat foot pressure, mmHg */
  double rms_residual_mmhg;     /* RMS of (beat - average) over used beats, mmHg */
  unsigned warnings;            /* enum pf_warning bits */
  int n_warnings;               /* entries in warning[] */
  char warning[PF_MAX_WARNINGS][PF_WARNING_TEXT_MAX]; /* one line each */
};

/* A uniformly sampled pressure recording (continuous or a single beat). */
struct pf_recording {
  size_t n;          /* samples */
  double rate_hz;    /* sampling rate, Hz */
  double t0_s;       /* time of sample 0, s from the start of the file */
  int single_beat;   /* 1: the file holds one (averaged) beat: no detection */
  double *p_mmhg;    /* n pressures, mmHg */
};

/* A representative beat: n samples at t_s[i] = i / rate_hz, from the pulse
 * foot (t = 0) to one step before the next foot. period_s = n / rate_hz. */
struct pf_beat {
  size_t n;          /* samples */
  double rate_hz;    /* sampling rate, Hz */
  double period_s;   /* beat length n / rate_hz, s (60/HR) */
  double *t_s;       /* n times, s, t_s[i] = i / rate_hz */
  double *p_mmhg;    /* n pressures, mmHg */
};

/* Allocates a recording / beat of n samples (arrays uninitialised; the
 * beat's t_s is filled from rate_hz). NULL when out of memory or n == 0. */
PF_API struct pf_recording *pf_recording_alloc(size_t n, double rate_hz);
PF_API void pf_recording_free(struct pf_recording *r); /* NULL is harmless */
PF_API struct pf_beat *pf_beat_alloc(size_t n, double rate_hz);
PF_API void pf_beat_free(struct pf_beat *b); /* NULL is harmless */

/* One measured flow-velocity beat (pulsefit fit SITE.u=FILE): a CSV/TSV of
 * time and the cross-section mean velocity, in m/s or cm/s (from the
 * column name, else from the magnitude; docs/formats.md, "Velocity
 * recordings"). Times are shifted so that t_s[0] = 0: the beat's first
 * sample is put at the pressure beat's foot. */
struct pf_velocity_beat {
  size_t n;          /* samples, >= 4 */
  double rate_hz;    /* mean rate (n - 1) / (t_s[n-1] - t_s[0]) */
  double period_s;   /* beat length n / rate_hz, s */
  double *t_s;       /* n times, s, increasing, t_s[0] = 0 */
  double *u_m_s;     /* n velocities, m/s */
  char unit[8];      /* the unit read: "m/s" or "cm/s" */
  int unit_from_magnitude; /* 1: no unit in the file, taken from the values' size */
};

/* Reads path as one velocity beat. On failure *out is NULL and err names
 * the file and line: PF_ERR_IO (cannot open), PF_ERR_PARSE (a bad cell),
 * PF_ERR_INVALID (no velocity or time column, an unknown or ambiguous
 * unit, times not increasing, fewer than 4 samples). The caller frees
 * *out with pf_velocity_free. */
PF_API enum pf_status pf_velocity_read(const char *path, struct pf_velocity_beat **out,
                                       struct pf_error *err);
PF_API void pf_velocity_free(struct pf_velocity_beat *v); /* NULL is harmless */

/* Reads path as a uniformly sampled recording (validated, jitter
        * resampled, windowed by from_s/to_s, in mmHg). opts may be NULL. rep (may
        * be NULL) receives format, signal, rate, duration and warnings. On failure
        * *out is NULL and err names the file and the line (text formats) or sample
        * (WFDB, 1-based) of the problem: PF_ERR_IO (cannot open), PF_ERR_PARSE
        * (malformed), PF_ERR_INVALID (time not increasing, duplicate time,
        * non-uniform step, too short, unknown signal, ...). The caller frees *out. */
PF_API enum pf_status pf_recording_read(const char *path, const struct pf_read_opts *opts,
                                        struct pf_recording **out,
                                        struct pf_input_report *rep, struct pf_error *err);

/* From a recording to one beat. A continuous recording (more than ~1.5
 * beats) is split at intersecting-tangent feet, beats with length outside
 * 0.6-1.5 x the median are rejected, and the rest are averaged aligned at
 * the foot over the median length. A single beat is used as it is, rotated
 * to start at its foot. Fills the beat fields of rep (may be NULL).
 * PF_ERR_INVALID when fewer samples than one beat, or no beat is found. */
PF_API enum pf_status pf_beat_from_recording(const struct pf_recording *rec,
                                             struct pf_beat **out,
                                             struct pf_input_report *rep,
                                             struct pf_error *err);

/* The one call: path -> representative beat (pf_recording_read then
 * pf_beat_from_recording, with the non-systemic check). opts may be NULL.
 * The caller frees *out with pf_beat_free. */
PF_API enum pf_status pf_beat_read(const char *path, const struct pf_read_opts *opts,
                                   struct pf_beat **out, struct pf_input_report *rep,
                                   struct pf_error *err);

/* Evaluates the monotone piecewise-cubic Hermite interpolant (PCHIP,
 * Fritsch-Carlson slopes as in Fritsch & Butland 1984 / scipy's
 * PchipInterpolator) of beat at the n times t_s[] (s), writing p_mmhg[].
 * It passes through every sample, never overshoots the neighbouring
 * samples, and is C1. Times before 0 or after the last sample take the end
 * values. No allocation; O(1) per point. */
PF_API void pf_beat_eval(const struct pf_beat *beat, const double *t_s, size_t n,
                         double *p_mmhg);

/* One point of the same interpolant. */
PF_API double pf_beat_eval1(const struct pf_beat *beat, double t_s);

/* Resamples beat to rate_hz with the PCHIP interpolant: the new beat has
 * round(period_s * rate_hz) samples at i / rate_hz. *out is NULL on
 * failure: PF_ERR_INVALID (rate_hz not positive and finite, or fewer than 2
 * new samples), PF_ERR_NOMEM. The caller frees *out. */
PF_API enum pf_status pf_beat_resample(const struct pf_beat *beat, double rate_hz,
                                       struct pf_beat **out);

/* Writes beat to path as CSV `time_s,pressure_mmHg` (atomically: a
 * temporary file renamed into place). PF_ERR_IO on failure, with err
 * filled. */
PF_API enum pf_status pf_beat_write_csv(const struct pf_beat *beat, const char *path,
                                        struct pf_error *err);

/* The same CSV written to the open stream f (stdout, say); the caller
 * checks ferror(f). */
PF_API void pf_beat_print_csv(const struct pf_beat *beat, FILE *f);

/* Name of a format: "csv", "sphygmocor-pwa", "sphygmocor-summary", "wfdb",
 * "auto". */
PF_API const char *pf_input_format_name(enum pf_input_format f);

/* Parses a format name (as above) into *f. Returns 0, or -1 when unknown. */
PF_API int pf_input_format_parse(const char *name, enum pf_input_format *f);

/* Detects the format of path from its name and first bytes. PF_ERR_IO when
 * it cannot be opened. */
PF_API enum pf_status pf_input_detect(const char *path, enum pf_input_format *f,
                                      struct pf_error *err);

/* SHA-256 (64 hex digits) of what the recording at path is read from: the
 * file itself, or for a WFDB record (X, X.hea, X.dat) its header and every
 * data file it names, with a multi-segment record's master and segment
 * headers (an absent segment file counts as absent), so a changed .dat
 * changes the hash. PF_ERR_IO when a file cannot be read. */
PF_API enum pf_status pf_recording_sha256(const char *path, char hex[65], struct pf_error *err);

/* What the header lines of a SphygmoCor waveform export say about the
 * measurement ("" where they say nothing). */
struct pf_pwa_header {
  char patient_id[64];   /* patient id / number */
  char date_time[64];    /* date and time of the measurement */
};

/* Reads the header lines (those before the numeric block) of the SphygmoCor
 * waveform export path and fills h with the patient id and date-time they
 * name. A field named as a summary-export column (PATIENT_ID, PATIENT,
 * PATIENT_NUMBER, ID, SUBJECT; DATETIME, DATE_TIME, DATE; case-insensitive)
 * gives its value: after '=' or ':' in the field itself ("Patient: P001"),
 * the second field of a two-field line ("Patient<TAB>P001"), the field
 * below it in the next header line, or else the next field of its line.
 * PF_ERR_IO when path cannot be opened, PF_ERR_PARSE on malformed quoting. */
PF_API enum pf_status pf_pwa_header_read(const char *path, struct pf_pwa_header *h,
                                         struct pf_error *err);

/* One measurement (row) of a SphygmoCor summary export. Missing numbers
 * are NaN. */
struct pf_summary_row {
  long line;             /* 1-based line of the row in the file */
  char patient_id[64];   /* patient id / number ("" when absent) */
  char date_time[64];    /* date and time of the measurement ("" when absent) */
  double sp_mmhg;        /* SP: brachial systolic pressure entered, mmHg */
  double dp_mmhg;        /* DP: brachial diastolic pressure, mmHg */
  double mp_mmhg;        /* MP: mean pressure, mmHg */
  double hr_bpm;         /* pulse heart rate, /min */
  double ed_ms;          /* ejection duration, ms */
  double aix_pct;        /* augmentation index (central), % */
  double aix75_pct;      /* AIx at HR 75, % */
  double ap_mmhg;        /* augmentation pressure, mmHg */
  double c_sp_mmhg;      /* central (aortic) systolic, mmHg */
  double c_dp_mmhg;      /* central diastolic, mmHg */
  double c_pp_mmhg;      /* central pulse pressure, mmHg */
};

/* A SphygmoCor summary export: rows plus all columns as text. */
struct pf_summary {
  size_t n_rows;              /* rows */
  struct pf_summary_row *row; /* n_rows parsed rows */
  size_t n_cols;              /* header columns */
  char **col;                 /* n_cols header names */
  char ***cell;               /* cell[r][c]: raw text of every row/column */
};

/* Reads a SphygmoCor summary export (tab-separated, one header row, one
 * row per measurement). PF_ERR_PARSE with the line on malformed rows or
 * numbers. The caller frees *out with pf_summary_free. */
PF_API enum pf_status pf_summary_read(const char *path, struct pf_summary **out,
                                      struct pf_error *err);
PF_API void pf_summary_free(struct pf_summary *s); /* NULL is harmless */

#ifdef __cplusplus
}
#endif

#endif
