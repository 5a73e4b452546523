/* model_curves.h: what `pulsefit model` shares between its command
 * (cmd_model.c) and its plots (model_plot.c): the evaluated columns of a
 * curve and the quantities --plot can draw. */
#ifndef PULSEFIT_CLI_MODEL_CURVES_H
#define PULSEFIT_CLI_MODEL_CURVES_H

#include <stddef.h>

#include "pulsefit/model.h"
#include "pulsefit/params.h"
#include "pulsefit/status.h"

/* What --plot draws. */
enum quantity {
  Q_P,      /* pressure P, mmHg */
  Q_U,      /* flow pulse <u>, m/s */
  Q_TAU_S,  /* wall shear stress, Pa */
  Q_R,      /* radius, drawn in mm */
  Q_COUNT   /* number of quantities */
};

/* --quantity names, by enum quantity. */
extern const char *const model_quantity_names[Q_COUNT];

/* Column arrays of one evaluation: t, then the model outputs. */
struct columns {
  size_t n;                        /* samples */
  int n_terms;                     /* flow terms */
  double *block;                   /* one allocation for all columns */
  double *t, *P, *Ps, *Pb, *Pc, *u, *R, *tau; /* the fixed columns (CSV units) */
  double *u_term[PF_MAX_TERMS];    /* one per term, m/s */
};

/* One evaluated curve: its model plan and its columns. */
struct curve {
  struct pf_model m;   /* the model the columns came from */
  struct columns c;    /* the evaluated columns */
};

/* Draws quantity q of one curve into path (.png/.svg): for P, three panels
 * (P with P_s + P_ref; the flow parts; the flow pulse and each term), else
 * one. p gives the file and term names. */
enum pf_status model_plot_single(const char *path, int q, const struct curve *cv,
                                 const struct pf_params *p, struct pf_error *err);

/* Draws quantity q of n curves of a sweep, one labelled line each (labels[i]);
 * for P a second panel shows each P - (P_s + P_ref). what names the sweep in
 * the title. */
enum pf_status model_plot_sweep(const char *path, int q, const struct curve *cv,
                                int n, const char *const *labels, const char *what,
                                const struct pf_params *p, struct pf_error *err);

#endif
