/* model_plot.c: the plots of `pulsefit model --plot`: one curve with its
 * pressure decomposition, or every curve of a --vary sweep (plot.h). */
#include <stdio.h>
#include <stdlib.h>

#include "model_curves.h"
#include "report/plot.h"

const char *const model_quantity_names[Q_COUNT] = {"P", "u", "tau_s", "R"};

/* Axis label of each quantity, with its unit. */
static const char *const QUANTITY_LABELS[Q_COUNT] = {"P (mmHg)", "⟨u⟩ (m/s)",
                                                     "τ_s (Pa)", "R (mm)"};
/* Legend name of each quantity. */
static const char *const QUANTITY_SYMBOLS[Q_COUNT] = {"P", "⟨u⟩", "τ_s", "R"};

/* Quantity q of c in the unit of its axis label, into out (c->n long). */
static void quantity_values(const struct columns *c, int q, double *out) {
  const double *src = q == Q_U ? c->u : q == Q_TAU_S ? c->tau : q == Q_R ? c->R : c->P;
  double scale = q == Q_R ? 1e3 : 1.0; /* R: m to mm */
  for (size_t j = 0; j < c->n; j++) out[j] = src[j] * scale;
}

/* P - (P_s + P_ref) of a curve, mmHg, into out. */
static void flow_part(const struct curve *cv, double *out) {
  for (size_t j = 0; j < cv->c.n; j++)
    out[j] = cv->c.P[j] - cv->c.Ps[j] - cv->m.P_ref_Pa / PF_PA_PER_MMHG;
}

/* "FILE, site NAME" (+ ": what") as a title. */
static void title_of(char *buf, size_t size, const struct pf_params *p,
                     const struct pf_model *m, const char *what) {
  snprintf(buf, size, "%s, site %s%s%s", p->file, p->site[m->site].name,
           what ? ": " : "", what ? what : "");
}

/* The three panels of a pressure plot; scratch holds 3 n doubles. */
static enum pf_status plot_pressure(const char *path, const struct curve *cv,
                                    const struct pf_params *p, double *scratch,
                                    struct pf_error *err) {
  const struct columns *c = &cv->c;
  size_t n = c->n;
  double *base = scratch, *mPb = scratch + n, *flow = scratch + 2 * n;
  flow_part(cv, flow);
  for (size_t j = 0; j < n; j++) {
    base[j] = c->P[j] - flow[j];
    mPb[j] = -c->Pb[j];
  }
  struct pf_plot_series top[] = {{"P", c->t, c->P, n, PF_PLOT_LINE, 1},
                                 {"P_s + P_ref", c->t, base, n, PF_PLOT_DASHED, -1}};
  struct pf_plot_series mid[] = {{"P − (P_s + P_ref)", c->t, flow, n, PF_PLOT_LINE, 1},
                                 {"P_c = ρ u_c ⟨u⟩", c->t, c->Pc, n, PF_PLOT_DASHED, 2},
                                 {"−P_b = −ρ ⟨u⟩²/2", c->t, mPb, n, PF_PLOT_DASHED, 3}};
  struct pf_plot_series low[PF_PLOT_MAX_SERIES];
  char names[PF_PLOT_MAX_SERIES][PF_NAME_MAX + 8];
  low[0] = (struct pf_plot_series){"⟨u⟩", c->t, c->u, n, PF_PLOT_LINE, 1};
  int n_low = 1;
  for (int i = 0; i < c->n_terms && n_low < PF_PLOT_MAX_SERIES; i++, n_low++) {
    snprintf(names[i], sizeof names[i], "term %s", p->term[cv->m.term[i]].name);
    low[n_low] = (struct pf_plot_series){names[i], c->t, c->u_term[i], n, PF_PLOT_DASHED,
                                         2 + i % (PF_PLOT_N_COLORS - 1)};
  }
  struct pf_plot_panel panels[] = {{NULL, "P (mmHg)", top, 2, 2.2, 0},
                                   {NULL, "flow part (mmHg)", mid, 3, 1.2, 0},
                                   {"t (s)", "⟨u⟩ (m/s)", low, n_low, 1.2, 0}};
  char title[400];
  title_of(title, sizeof title, p, &cv->m, NULL);
  return pf_plot_write(path, pf_plot_format_from_path(path), title, panels, 3, err);
}

enum pf_status model_plot_single(const char *path, int q, const struct curve *cv,
                                 const struct pf_params *p, struct pf_error *err) {
  double *scratch = malloc(sizeof(double) * 3 * cv->c.n);
  if (scratch == NULL) return pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
  enum pf_status st;
  if (q == Q_P) {
    st = plot_pressure(path, cv, p, scratch, err);
  } else {
    quantity_values(&cv->c, q, scratch);
    struct pf_plot_series s = {QUANTITY_SYMBOLS[q], cv->c.t, scratch, cv->c.n,
                               PF_PLOT_LINE, 1};
    struct pf_plot_panel panel = {"t (s)", QUANTITY_LABELS[q], &s, 1, 1, 0};
    char title[400];
    title_of(title, sizeof title, p, &cv->m, NULL);
    st = pf_plot_write(path, pf_plot_format_from_path(path), title, &panel, 1, err);
  }
  free(scratch);
  return st;
}

enum pf_status model_plot_sweep(const char *path, int q, const struct curve *cv,
                                int n, const char *const *labels, const char *what,
                                const struct pf_params *p, struct pf_error *err) {
  if (n < 1 || n > PF_PLOT_MAX_SERIES)
    return pf_error_set(err, PF_ERR_INVALID, NULL, 0, "a sweep plot takes 1 to %d curves",
                        PF_PLOT_MAX_SERIES);
  size_t len = cv[0].c.n;
  double *scratch = malloc(sizeof(double) * 2 * len * (size_t)n);
  if (scratch == NULL) return pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
  struct pf_plot_series each[PF_PLOT_MAX_SERIES], flow[PF_PLOT_MAX_SERIES];
  for (int i = 0; i < n; i++) {
    double *v = scratch + (size_t)(2 * i) * len, *f = v + len;
    quantity_values(&cv[i].c, q, v);
    flow_part(&cv[i], f);
    each[i] = (struct pf_plot_series){labels[i], cv[i].c.t, v, cv[i].c.n, PF_PLOT_LINE, 0};
    flow[i] = (struct pf_plot_series){NULL, cv[i].c.t, f, cv[i].c.n, PF_PLOT_LINE, 0};
  }
  struct pf_plot_panel panels[] = {
      {q == Q_P ? NULL : "t (s)", QUANTITY_LABELS[q], each, n, 2, 0},
      {"t (s)", "P − (P_s + P_ref) (mmHg)", flow, n, 1.2, 0}};
  char title[400];
  title_of(title, sizeof title, p, &cv[0].m, what);
  enum pf_status st = pf_plot_write(path, pf_plot_format_from_path(path), title, panels,
                                    q == Q_P ? 2 : 1, err);
  free(scratch);
  return st;
}
