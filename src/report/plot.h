/* plot.h: line and point plots written to PNG or SVG files. A figure is a
 * stack of panels, top to bottom; each panel has labelled axes, any number
 * of labelled series (lines, dashed lines or points, in distinct colours)
 * and a legend. Panels may share the x range. The implementation
 * (plot_plplot.c) is the only user of PLplot; nothing of it shows here. */
#ifndef PULSEFIT_PLOT_H
#define PULSEFIT_PLOT_H

#include <stddef.h>

#include "pulsefit/status.h"

#define PF_PLOT_MAX_PANELS 10  /* panels in one figure (a fit: 4 per site, +1 with velocity) */
#define PF_PLOT_MAX_SERIES 24  /* series in one panel */
#define PF_PLOT_N_COLORS 10    /* distinct series colours before they repeat */

/* File format of a plot. */
enum pf_plot_format {
  PF_PLOT_PNG,    /* PNG image, 1000 px wide */
  PF_PLOT_SVG,    /* SVG vector image */
  PF_PLOT_NONE    /* unknown (pf_plot_format_from_path found no match) */
};

/* How a series is drawn. */
enum pf_plot_style {
  PF_PLOT_LINE,    /* solid line */
  PF_PLOT_DASHED,  /* dashed line */
  PF_PLOT_POINTS   /* a filled dot at each point, no line */
};

/* One series: n points (x[i], y[i]). Non-finite points are skipped: a line
 * is broken there, and they do not count for the axis ranges. */
struct pf_plot_series {
  const char *label;        /* legend text (UTF-8), NULL = not in the legend */
  const double *x;          /* n abscissae (caller-owned) */
  const double *y;          /* n ordinates (caller-owned) */
  size_t n;                 /* number of points, may be 0 */
  enum pf_plot_style style; /* line, dashed or points */
  int color;                /* 0 = automatic (series index), k >= 1 = palette
                               entry (k - 1) mod PF_PLOT_N_COLORS + 1 (the
                               colours repeat, as automatic ones do), -1 = black */
};

/* One panel. The y range covers every finite point of the panel's series;
 * the x range covers the panel's own points (own_x = 1) or those of every
 * panel with own_x = 0 (shared x). Of the panels sharing x, only the lowest
 * one numbers its x axis. */
struct pf_plot_panel {
  const char *xlabel;                   /* x axis label with unit, NULL = none */
  const char *ylabel;                   /* y axis label with unit, NULL = none */
  const struct pf_plot_series *series;  /* n_series series (caller-owned) */
  int n_series;                         /* 0 .. PF_PLOT_MAX_SERIES */
  double weight;                        /* relative height; <= 0 counts as 1 */
  int own_x;                            /* 1: own x range; 0: shared x range */
};

/* Draws the panels, stacked top to bottom under an optional title (UTF-8,
 * NULL = none), into a new file at path in format fmt. The file is written
 * to a temporary file in the same directory and renamed into place, so
 * path is either the complete plot or untouched. Text is plain UTF-8 (no
 * escape characters). Thread-safe: plots are drawn one at a time.
 * Returns PF_ERR_INVALID for a bad figure (no panels, too many panels or
 * series, NULL arrays, unknown format), PF_ERR_IO when path cannot be
 * written, PF_ERR_INTERNAL when the plotting library fails; err says why. */
enum pf_status pf_plot_write(const char *path, enum pf_plot_format fmt,
                             const char *title,
                             const struct pf_plot_panel *panels, int n_panels,
                             struct pf_error *err);

/* pf_plot_write without the last step: the plot is in out's finished
 * temporary file, for the caller to pf_out_publish (or pf_out_abort)
 * together with other outputs. Nothing to publish or abort on failure. */
struct pf_out;
enum pf_status pf_plot_write_staged(struct pf_out *out, const char *path,
                                    enum pf_plot_format fmt, const char *title,
                                    const struct pf_plot_panel *panels, int n_panels,
                                    struct pf_error *err);

/* The format named by path's extension: ".png" or ".svg" (any case), else
 * PF_PLOT_NONE. */
enum pf_plot_format pf_plot_format_from_path(const char *path);

#endif
