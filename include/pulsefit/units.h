/* units.h: physical dimensions, the unit names accepted in parameter files
 * and on the command line, and their conversion to SI. */
/* Contract: the tables are the library's, const (never freed); every
 * function is reentrant. */
#ifndef PULSEFIT_UNITS_H
#define PULSEFIT_UNITS_H

#include <stddef.h>

#include "pulsefit/export.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Dimension of a quantity. Each has one SI unit. */
enum pf_dim {
  PF_DIM_NONE = 0,   /* dimensionless */
  PF_DIM_LENGTH,     /* m */
  PF_DIM_TIME,       /* s */
  PF_DIM_PRESSURE,   /* Pa */
  PF_DIM_VELOCITY,   /* m/s */
  PF_DIM_DENSITY,    /* kg/m^3 */
  PF_DIM_P_TIME,     /* Pa*s: b1 of Eq. (59) */
  PF_DIM_P_RATE,     /* Pa/s: b2 of Eq. (59) */
  PF_DIM_P_RATE2     /* Pa/s^2: b3 of Eq. (59) */
};

/* One accepted unit. */
struct pf_unit {
  const char *name;  /* as written, e.g. "cm/s" */
  enum pf_dim dim;   /* what it measures */
  double to_si;      /* SI value of 1 of this unit */
};

#define PF_PA_PER_MMHG 133.322387415 /* conventional millimetre of mercury */

/* Looks up a unit by exact name. Returns NULL when unknown. */
PF_API const struct pf_unit *pf_unit_find(const char *name);

/* The column (or key) name of a quantity: name, then "_" and its SI unit
 * written with '/' as '_' (per), '*' as '_x_' (times) and '^' dropped:
 * m/s -> u_c_m_s, Pa*s -> b1_Pa_x_s, Pa/s -> b2_Pa_s, Pa/s^2 -> b3_Pa_s2;
 * a dimensionless unit ("" or NULL) adds nothing. One scheme for every
 * table pulsefit writes (docs/formats.md, "Column names"). Writes at most
 * size bytes (NUL included) to buf. */
PF_API void pf_unit_column_name(char *buf, size_t size, const char *name, const char *si_unit);

/* The SI unit name of a dimension ("" for dimensionless). */
PF_API const char *pf_dim_si_name(enum pf_dim dim);

/* A human name of a dimension ("length", "time", ...). */
PF_API const char *pf_dim_name(enum pf_dim dim);

#ifdef __cplusplus
}
#endif

#endif
