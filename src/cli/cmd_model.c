/* cmd_model.c: `pulsefit model PARAMS.ini`: evaluates the forward model of
 * one site on a uniform time grid and writes every column as CSV. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "pulsefit/model.h"
#include "pulsefit/output.h"
#include "pulsefit/params.h"
#include "pulsefit/plot.h"

static const struct cli_opt model_opts[] = {
    {"site", 0, "NAME", "site to evaluate (default: the only site)"},
    {"t-end", 0, "S", "end time, s unless a unit is given (default 1 s)"},
    {"dt", 0, "S", "time step, s unless a unit is given (default 1 ms)"},
    {"output", 'o', "FILE", "write the CSV to FILE (default: stdout)"},
    {"summary", 0, NULL, "print a short summary of the curve on stderr"},
    {"plot", 0, "FILE", "draw the curve into FILE.png or FILE.svg"},
    {"quantity", 0, "Q", "what --plot draws: P (default), u, tau_s or R"},
    {NULL, 0, NULL, NULL}};

static int run_model(int argc, char **argv);

const struct cli_command cmd_model = {
    "model", "evaluate the forward model of a parameter file",
    "PARAMS.ini [OPTIONS]",
    "Evaluates pressure (Eq. 21), its parts, the flow pulse and each flow term\n"
    "(Eq. 60), the radius pulse (Eq. 57) and the wall shear stress (Eq. 61)\n"
    "from t = 0 to --t-end, and writes them as CSV with the header\n"
    "t_s,P_mmHg,Ps_mmHg,Pb_mmHg,Pc_mmHg,u_m_s,u_<TERM>_m_s...,R_m,tau_s_Pa.\n"
    "--plot draws the chosen --quantity: for P, the pressure with P_s + P_ref,\n"
    "its flow parts (P_c, -P_b) and the flow pulse with each term below.",
    model_opts, run_model};

/* Options of one run. */
struct model_args {
  const char *site;    /* --site, NULL = the only one */
  double t_end_s;      /* --t-end */
  double dt_s;         /* --dt */
  const char *output;  /* -o, NULL = stdout */
  int summary;         /* --summary */
  const char *plot;    /* --plot FILE, NULL = no plot */
  int quantity;        /* --quantity, enum quantity */
};

/* What --plot draws. */
enum quantity { Q_P, Q_U, Q_TAU_S, Q_R };

/* --quantity names, by enum quantity. */
static const char *const QUANTITY_NAMES[] = {"P", "u", "tau_s", "R"};

static int handle(void *user, const char *name, const char *arg) {
  struct model_args *a = user;
  if (strcmp(name, "site") == 0) a->site = arg;
  if (strcmp(name, "output") == 0) a->output = arg;
  if (strcmp(name, "summary") == 0) a->summary = 1;
  if (strcmp(name, "plot") == 0) {
    if (pf_plot_format_from_path(arg) == PF_PLOT_NONE)
      return cli_usage_error(&cmd_model, "--plot needs a .png or .svg file, got '%s'", arg);
    a->plot = arg;
  }
  if (strcmp(name, "quantity") == 0) {
    a->quantity = -1;
    for (int i = 0; i < 4; i++)
      if (strcmp(arg, QUANTITY_NAMES[i]) == 0) a->quantity = i;
    if (a->quantity < 0)
      return cli_usage_error(&cmd_model, "--quantity is P, u, tau_s or R, got '%s'", arg);
  }
  if (strcmp(name, "t-end") == 0 &&
      (cli_parse_quantity(arg, PF_DIM_TIME, "s", &a->t_end_s) != 0 ||
       !(a->t_end_s > 0)))
    return cli_usage_error(&cmd_model, "--t-end needs a positive time, got '%s'", arg);
  if (strcmp(name, "dt") == 0 &&
      (cli_parse_quantity(arg, PF_DIM_TIME, "s", &a->dt_s) != 0 || !(a->dt_s > 0)))
    return cli_usage_error(&cmd_model, "--dt needs a positive time, got '%s'", arg);
  return 0;
}

/* Column arrays of one evaluation: t, then the model outputs. */
struct columns {
  size_t n;                        /* samples */
  int n_terms;                     /* flow terms */
  double *block;                   /* one allocation for all columns */
  double *t, *P, *Ps, *Pb, *Pc, *u, *R, *tau; /* the fixed columns */
  double *u_term[PF_MAX_TERMS];    /* one per term */
};

static int alloc_columns(struct columns *c, size_t n, int n_terms) {
  c->n = n;
  c->n_terms = n_terms;
  c->block = malloc(sizeof(double) * n * (size_t)(8 + n_terms));
  if (c->block == NULL) return -1;
  double **fixed[] = {&c->t, &c->P, &c->Ps, &c->Pb, &c->Pc, &c->u, &c->R, &c->tau};
  for (size_t i = 0; i < 8; i++) *fixed[i] = c->block + i * n;
  for (int i = 0; i < n_terms; i++) c->u_term[i] = c->block + (size_t)(8 + i) * n;
  return 0;
}

static void write_csv(FILE *f, const struct columns *c, const struct pf_params *p,
                      const struct pf_model *m) {
  const char *head[] = {"t_s", "P_mmHg", "Ps_mmHg", "Pb_mmHg", "Pc_mmHg", "u_m_s"};
  for (int i = 0; i < 6; i++) pf_csv_put_text(f, head[i], i == 0);
  char name[PF_NAME_MAX + 16];
  for (int i = 0; i < m->n_terms; i++) {
    snprintf(name, sizeof name, "u_%s_m_s", p->term[m->term[i]].name);
    pf_csv_put_text(f, name, 0);
  }
  pf_csv_put_text(f, "R_m", 0);
  pf_csv_put_text(f, "tau_s_Pa", 0);
  pf_csv_end_row(f);
  for (size_t j = 0; j < c->n; j++) {
    const double row[] = {c->t[j], c->P[j], c->Ps[j], c->Pb[j], c->Pc[j], c->u[j]};
    for (int i = 0; i < 6; i++) pf_csv_put_number(f, row[i], i == 0);
    for (int i = 0; i < c->n_terms; i++) pf_csv_put_number(f, c->u_term[i][j], 0);
    pf_csv_put_number(f, c->R[j], 0);
    pf_csv_put_number(f, c->tau[j], 0);
    pf_csv_end_row(f);
  }
}

/* A few lines a person can read: extremes, what the flow adds, timescales. */
static void print_summary(FILE *f, const struct columns *c,
                          const struct pf_params *p, const struct pf_model *m) {
  size_t imax = 0, imin = 0;
  double dev = 0, umax = 0;
  for (size_t j = 0; j < c->n; j++) {
    if (c->P[j] > c->P[imax]) imax = j;
    if (c->P[j] < c->P[imin]) imin = j;
    double base = c->Ps[j] + m->P_ref_Pa / PF_PA_PER_MMHG;
    dev = fmax(dev, fabs(c->P[j] - base));
    umax = fmax(umax, fabs(c->u[j]));
  }
  fprintf(f, "site %s: %d term(s), %zu samples, t = 0 .. %g s\n",
          p->site[m->site].name, m->n_terms, c->n, c->t[c->n - 1]);
  fprintf(f, "  P max %.3f mmHg at %.3f s, min %.3f mmHg at %.3f s\n", c->P[imax],
          c->t[imax], c->P[imin], c->t[imin]);
  fprintf(f, "  flow pulse: max |u| = %.4g m/s; max |P - (P_s + P_ref)| = %.4g mmHg\n",
          umax, dev);
  double nyq = 3.14159265358979 / (c->t[1] - c->t[0]); /* rad/s */
  for (int i = 0; i < m->n_terms; i++) {
    const struct pf_term_derived *d = &m->d[i];
    fprintf(f, "  term %-4s oscillation %.4g rad/s (%.3g Hz), front at %.4g s%s\n",
            p->term[m->term[i]].name, d->tau_per_s, d->tau_per_s / (2 * 3.14159265358979),
            d->front_s, d->tau_per_s > nyq ? "  [faster than the grid's Nyquist rate]" : "");
  }
}

/* Axis label of each quantity (enum quantity), with its unit. */
static const char *const QUANTITY_LABELS[] = {"P (mmHg)", "⟨u⟩ (m/s)", "τ_s (Pa)",
                                              "R (mm)"};
/* Legend name of each quantity (enum quantity). */
static const char *const QUANTITY_SYMBOLS[] = {"P", "⟨u⟩", "τ_s", "R"};

/* The column of quantity q in c, in the unit of its axis label; R is
 * converted to mm into scratch (c->n long). */
static const double *quantity_column(const struct columns *c, int q, double *scratch) {
  if (q == Q_U) return c->u;
  if (q == Q_TAU_S) return c->tau;
  if (q == Q_R) {
    for (size_t j = 0; j < c->n; j++) scratch[j] = c->R[j] * 1e3;
    return scratch;
  }
  return c->P;
}

/* Plot title: the parameter file and the site. */
static void plot_title(char *buf, size_t size, const struct pf_params *p,
                       const struct pf_model *m) {
  snprintf(buf, size, "%s, site %s", p->file, p->site[m->site].name);
}

/* Draws the pressure of one evaluation in three panels: P with P_s + P_ref;
 * the flow parts P_c, -P_b and their sum; the flow pulse and each term. */
static enum pf_status plot_pressure(const char *path, const struct columns *c,
                                    const struct pf_params *p, const struct pf_model *m,
                                    double *scratch, struct pf_error *err) {
  size_t n = c->n;
  double *base = scratch, *mPb = scratch + n, *flow = scratch + 2 * n;
  for (size_t j = 0; j < n; j++) {
    base[j] = c->Ps[j] + m->P_ref_Pa / PF_PA_PER_MMHG;
    mPb[j] = -c->Pb[j];
    flow[j] = c->P[j] - base[j];
  }
  struct pf_plot_series top[] = {{"P", c->t, c->P, n, PF_PLOT_LINE, 1},
                                 {"P_s + P_ref", c->t, base, n, PF_PLOT_DASHED, -1}};
  struct pf_plot_series mid[] = {{"P − (P_s + P_ref)", c->t, flow, n, PF_PLOT_LINE, 1},
                                 {"P_c = ρ u_c ⟨u⟩", c->t, c->Pc, n, PF_PLOT_DASHED, 2},
                                 {"−P_b = −ρ ⟨u⟩²/2", c->t, mPb, n, PF_PLOT_DASHED, 3}};
  struct pf_plot_series low[1 + PF_MAX_TERMS];
  char names[PF_MAX_TERMS][PF_NAME_MAX + 8];
  low[0] = (struct pf_plot_series){"⟨u⟩", c->t, c->u, n, PF_PLOT_LINE, 1};
  for (int i = 0; i < c->n_terms && i + 1 < PF_PLOT_MAX_SERIES; i++) {
    snprintf(names[i], sizeof names[i], "term %s", p->term[m->term[i]].name);
    low[i + 1] = (struct pf_plot_series){names[i], c->t, c->u_term[i], n,
                                         PF_PLOT_DASHED, 2 + i % (PF_PLOT_N_COLORS - 1)};
  }
  int n_low = c->n_terms + 1 < PF_PLOT_MAX_SERIES ? c->n_terms + 1 : PF_PLOT_MAX_SERIES;
  struct pf_plot_panel panels[] = {{NULL, "P (mmHg)", top, 2, 2.2, 0},
                                   {NULL, "flow part (mmHg)", mid, 3, 1.2, 0},
                                   {"t (s)", "⟨u⟩ (m/s)", low, n_low, 1.2, 0}};
  char title[320];
  plot_title(title, sizeof title, p, m);
  return pf_plot_write(path, pf_plot_format_from_path(path), title, panels, 3, err);
}

/* Draws quantity q of one evaluation (P in three panels, else one). */
static enum pf_status plot_single(const char *path, int q, const struct columns *c,
                                  const struct pf_params *p, const struct pf_model *m,
                                  struct pf_error *err) {
  double *scratch = malloc(sizeof(double) * 3 * c->n);
  if (scratch == NULL) return pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
  enum pf_status st;
  if (q == Q_P) {
    st = plot_pressure(path, c, p, m, scratch, err);
  } else {
    struct pf_plot_series s = {QUANTITY_SYMBOLS[q], c->t, quantity_column(c, q, scratch),
                               c->n, PF_PLOT_LINE, 1};
    struct pf_plot_panel panel = {"t (s)", QUANTITY_LABELS[q], &s, 1, 1, 0};
    char title[320];
    plot_title(title, sizeof title, p, m);
    st = pf_plot_write(path, pf_plot_format_from_path(path), title, &panel, 1, err);
  }
  free(scratch);
  return st;
}

/* Picks the site: --site NAME, or the only one. Returns -1 after an error. */
static int choose_site(const struct pf_params *p, const char *name) {
  if (name == NULL) {
    if (p->n_sites == 1) return 0;
    cli_usage_error(&cmd_model, "%s has %d sites; choose one with --site", p->file,
                    p->n_sites);
    return -1;
  }
  int s = pf_params_site_index(p, name);
  if (s < 0) cli_usage_error(&cmd_model, "%s has no site '%s'", p->file, name);
  return s;
}

static int evaluate_and_write(const struct model_args *a, const struct pf_params *p,
                              const struct pf_model *m) {
  double nd = floor(a->t_end_s / a->dt_s + 0.5) + 1;
  if (nd > 1e7 || nd < 2)
    return cli_usage_error(&cmd_model, "--t-end/--dt gives %.0f samples (2 .. 1e7)", nd);
  struct columns c = {0};
  if (alloc_columns(&c, (size_t)nd, m->n_terms) != 0) {
    cli_error("out of memory for %.0f samples", nd);
    return CLI_EXIT_RUNTIME;
  }
  for (size_t j = 0; j < c.n; j++) c.t[j] = (double)j * a->dt_s;
  struct pf_model_out out = {c.P, c.Ps, c.Pb, c.Pc, c.u, c.u_term, c.R, c.tau};
  enum pf_status st = pf_model_eval(m, c.t, c.n, &out);
  int rc = CLI_EXIT_OK;
  struct pf_error err = {0};
  if (st != PF_OK) {
    pf_error_set(&err, st, p->file, 0, "the model is not finite at these parameters");
    rc = cli_fail(st, &err);
  } else if (a->output == NULL) {
    write_csv(stdout, &c, p, m);
  } else {
    struct pf_out o;
    if ((st = pf_out_open(&o, a->output, &err)) == PF_OK) {
      write_csv(o.f, &c, p, m);
      st = pf_out_commit(&o, &err);
    }
    if (st != PF_OK) {
      cli_fail(st, &err);
      rc = CLI_EXIT_RUNTIME;
    }
  }
  if (rc == CLI_EXIT_OK && a->plot != NULL &&
      (st = plot_single(a->plot, a->quantity, &c, p, m, &err)) != PF_OK) {
    cli_fail(st, &err);
    rc = CLI_EXIT_RUNTIME;
  }
  if (rc == CLI_EXIT_OK && a->summary) print_summary(stderr, &c, p, m);
  free(c.block);
  return rc;
}

static int run_model(int argc, char **argv) {
  struct model_args a = {NULL, 1.0, 1e-3, NULL, 0, NULL, Q_P};
  int first, r = cli_parse(&cmd_model, argc, argv, handle, &a, &first);
  if (r >= 0) return r;
  if (argc - first != 1)
    return cli_usage_error(&cmd_model, "expected one parameter file, got %d",
                           argc - first);
  const char *path = argv[first];
  if (a.output != NULL && pf_same_file(a.output, path))
    return cli_usage_error(&cmd_model, "-o %s would overwrite the parameter file",
                           a.output);
  if (a.plot != NULL && pf_same_file(a.plot, path))
    return cli_usage_error(&cmd_model, "--plot %s would overwrite the parameter file",
                           a.plot);
  struct pf_params *p = malloc(sizeof *p);
  if (p == NULL) return CLI_EXIT_RUNTIME;
  struct pf_error err = {0};
  struct pf_model m;
  enum pf_status st = pf_params_read_file(path, p, &err);
  int site = st == PF_OK ? choose_site(p, a.site) : 0;
  if (st != PF_OK) {
    r = cli_fail(st, &err);
  } else if (site < 0) {
    r = CLI_EXIT_USAGE;
  } else if ((st = pf_model_init(&m, p, site, &err)) != PF_OK) {
    r = cli_fail(st, &err);
  } else {
    r = evaluate_and_write(&a, p, &m);
  }
  free(p);
  return r;
}
