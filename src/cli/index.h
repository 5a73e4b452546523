/* index.h: what `pulsefit index` (cmd_index.c) and its plot
 * (index_plot.c) share: the u_c of one table row, kept for the cohort
 * statistics and the picture. */
#ifndef PULSEFIT_CLI_INDEX_H
#define PULSEFIT_CLI_INDEX_H

#include <stddef.h>

#include "pulsefit/clinical.h"
#include "pulsefit/params.h"
#include "pulsefit/status.h"

#define INDEX_MAX_SITES 16 /* distinct site names in one table */

/* One row of the table (a patient and site). */
struct index_point {
  int site;              /* index into the site names, -1 = unknown site */
  enum pf_uc_flag flag;  /* quality */
  double u_c_m_s;        /* fitted u_c, m/s (NaN when failed) */
  double aix_pct;        /* AIx of the recording, % (NaN when unknown) */
};

/* The rows of a table and the sites they name. */
struct index_points {
  struct index_point *pt;                 /* n rows (malloc'd) */
  size_t n, cap;                          /* rows, allocated */
  int n_sites;                            /* distinct site names */
  char site[INDEX_MAX_SITES][PF_NAME_MAX]; /* in order of first appearance */
};

/* 1 when a row of this flag enters the statistics and the plot. */
int index_counts(enum pf_uc_flag f, int include_poor);

/* Writes the cohort picture to path (format by extension): the u_c
 * histogram of each site, and u_c against AIx (ok and poor rows as points
 * of their own colour). Returns the plot status; err says why. */
enum pf_status index_plot_write(const char *path, const struct index_points *p,
                                int include_poor, struct pf_error *err);

#endif
