/* units.c: the table of accepted units and their SI factors. */
#include <stdio.h>
#include <string.h>

#include "pulsefit/units.h"

static const struct pf_unit units[] = {
    {"1", PF_DIM_NONE, 1.0},
    {"m", PF_DIM_LENGTH, 1.0},
    {"cm", PF_DIM_LENGTH, 1e-2},
    {"mm", PF_DIM_LENGTH, 1e-3},
    {"um", PF_DIM_LENGTH, 1e-6},
    {"s", PF_DIM_TIME, 1.0},
    {"ms", PF_DIM_TIME, 1e-3},
    {"Pa", PF_DIM_PRESSURE, 1.0},
    {"kPa", PF_DIM_PRESSURE, 1e3},
    {"mmHg", PF_DIM_PRESSURE, PF_PA_PER_MMHG},
    {"cmH2O", PF_DIM_PRESSURE, 98.0665},
    {"m/s", PF_DIM_VELOCITY, 1.0},
    {"cm/s", PF_DIM_VELOCITY, 1e-2},
    {"mm/s", PF_DIM_VELOCITY, 1e-3},
    {"kg/m^3", PF_DIM_DENSITY, 1.0},
    {"g/cm^3", PF_DIM_DENSITY, 1e3},
    {"Pa*s", PF_DIM_P_TIME, 1.0},
    {"mmHg*s", PF_DIM_P_TIME, PF_PA_PER_MMHG},
    {"Pa/s", PF_DIM_P_RATE, 1.0},
    {"mmHg/s", PF_DIM_P_RATE, PF_PA_PER_MMHG},
    {"Pa/s^2", PF_DIM_P_RATE2, 1.0},
    {"mmHg/s^2", PF_DIM_P_RATE2, PF_PA_PER_MMHG},
};

const struct pf_unit *pf_unit_find(const char *name) {
  for (size_t i = 0; i < sizeof units / sizeof units[0]; i++)
    if (strcmp(units[i].name, name) == 0) return &units[i];
  return NULL;
}

const char *pf_dim_si_name(enum pf_dim dim) {
  switch (dim) {
    case PF_DIM_NONE: return "";
    case PF_DIM_LENGTH: return "m";
    case PF_DIM_TIME: return "s";
    case PF_DIM_PRESSURE: return "Pa";
    case PF_DIM_VELOCITY: return "m/s";
    case PF_DIM_DENSITY: return "kg/m^3";
    case PF_DIM_P_TIME: return "Pa*s";
    case PF_DIM_P_RATE: return "Pa/s";
    case PF_DIM_P_RATE2: return "Pa/s^2";
  }
  return "?";
}

const char *pf_dim_name(enum pf_dim dim) {
  switch (dim) {
    case PF_DIM_NONE: return "dimensionless";
    case PF_DIM_LENGTH: return "length";
    case PF_DIM_TIME: return "time";
    case PF_DIM_PRESSURE: return "pressure";
    case PF_DIM_VELOCITY: return "velocity";
    case PF_DIM_DENSITY: return "density";
    case PF_DIM_P_TIME: return "pressure*time";
    case PF_DIM_P_RATE: return "pressure/time";
    case PF_DIM_P_RATE2: return "pressure/time^2";
  }
  return "?";
}

void pf_unit_column_name(char *buf, size_t size, const char *name, const char *si_unit) {
  if (size == 0) return;
  size_t n = (size_t)snprintf(buf, size, "%s%s", name, si_unit && si_unit[0] ? "_" : "");
  for (const char *c = si_unit ? si_unit : ""; *c && n + 1 < size; c++) {
    const char *add = *c == '/' ? "_" : *c == '*' ? "_x_" : *c == '^' ? "" : NULL;
    char one[2] = {*c, '\0'};
    for (const char *a = add ? add : one; *a && n + 1 < size; a++) buf[n++] = *a;
    buf[n] = '\0';
  }
}
