/* cmd_model.c: `pulsefit model PARAMS.ini`: evaluates the forward model of
 * one site on a uniform time grid and writes every column as CSV, once or
 * for each value of a --vary sweep, with an optional plot. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "model_curves.h"
#include "pulsefit/model.h"
#include "io/output.h"
#include "pulsefit/params.h"
#include "report/plot.h"
#include "vary.h"

enum model_opt { MO_SITE = 1, MO_T_END, MO_DT, MO_OUTPUT, MO_SUMMARY, MO_VARY, MO_PLOT, MO_QUANTITY, MO_QUIET };

static const struct cli_opt model_opts[] = {
    {MO_SITE, "site", 0, "NAME", "site to evaluate (default: the only site)"},
    {MO_T_END, "t-end", 0, "S", "end time, s unless a unit is given (default 1 s)"},
    {MO_DT, "dt", 0, "S", "time step, s unless a unit is given (default 1 ms)"},
    {MO_OUTPUT, "output", 'o', "FILE", "output file of the CSV (default or '-': stdout)"},
    {MO_SUMMARY, "summary", 0, NULL, "print a short summary of the curve on stderr"},
    {MO_VARY, "vary", 0, "NAME=LIST", "one run per value, e.g. radial.u_c=4,5,8m/s or F.q=2,4"},
    {MO_PLOT, "plot", 0, "FILE", "draw the curve(s) into FILE.png or FILE.svg"},
    {MO_QUANTITY, "quantity", 0, "Q", "what --plot draws: P (default), u, tau_s or R"},
{MO_QUIET, "quiet", 'q', NULL, "no warnings (the CSV and --summary are unchanged)"},
    CLI_OPT_END};

static int run_model(int argc, char **argv);
static int handle(void *user, int id, const char *arg);

const struct cli_command cmd_model = {
    "model", "evaluate the forward model of a parameter file",
    "PARAMS.ini [OPTIONS]",
    "Evaluates pressure (Eq. 21), its parts, the flow pulse and each flow term\n"
    "(Eq. 60), the radius pulse (Eq. 57) and the wall shear stress (Eq. 61)\n"
    "from t = 0 to --t-end, and writes them as CSV with the header\n"
    "t_s,P_mmHg,Ps_mmHg,Pb_mmHg,Pc_mmHg,u_m_s,u_<TERM>_m_s...,R_m,tau_s_Pa.\n"
    "--vary NAME=V1,V2,... evaluates once per value of the parameter NAME\n"
    "(SECTION.KEY, e.g. radial.u_c, F.q, solitary.b2; a unit after the last\n"
    "value applies to all) and writes one long CSV whose first column is the\n"
    "varied value in SI, e.g. radial.u_c_m_s.\n"
    "--plot draws the chosen --quantity: for P, the pressure with P_s + P_ref,\n"
    "its flow parts (P_c, -P_b) and the flow pulse with each term below; for a\n"
    "sweep, one labelled curve per value (and, for P, P - (P_s + P_ref)).",
    model_opts, handle, run_model};

/* Options of one run. */
struct model_args {
  const char *site;    /* --site, NULL = the only one */
  double t_end_s;      /* --t-end */
  double dt_s;         /* --dt */
  const char *output;  /* -o, NULL = stdout */
  int summary;         /* --summary */
  const char *vary;    /* --vary spec, NULL = one evaluation */
  const char *plot;    /* --plot FILE, NULL = no plot */
  int quantity;        /* --quantity, enum quantity */
  int quiet;           /* -q */
};

static int handle(void *user, int id, const char *arg) {
  struct model_args *a = user;
  switch ((enum model_opt)id) {
    case MO_SITE: a->site = arg; return 0;
    case MO_OUTPUT: a->output = arg; return 0;
    case MO_SUMMARY: a->summary = 1; return 0;
    case MO_QUIET: a->quiet = 1; return 0;
    case MO_VARY:
      if (a->vary != NULL) return cli_usage_error(&cmd_model, "--vary may be given once");
      a->vary = arg;
      return 0;
    case MO_T_END:
      if (cli_parse_quantity(arg, PF_DIM_TIME, "s", &a->t_end_s) != 0 || !(a->t_end_s > 0))
        return cli_usage_error(&cmd_model, "--t-end needs a positive time, got '%s'", arg);
      return 0;
    case MO_DT:
      if (cli_parse_quantity(arg, PF_DIM_TIME, "s", &a->dt_s) != 0 || !(a->dt_s > 0))
        return cli_usage_error(&cmd_model, "--dt needs a positive time, got '%s'", arg);
      return 0;
    case MO_PLOT:
      if (pf_plot_format_from_path(arg) == PF_PLOT_NONE)
        return cli_usage_error(&cmd_model, "--plot needs a .png or .svg file, got '%s'", arg);
      a->plot = arg;
      return 0;
    case MO_QUANTITY:
      a->quantity = -1;
      for (int i = 0; i < Q_COUNT; i++)
        if (strcmp(arg, model_quantity_names[i]) == 0) a->quantity = i;
      if (a->quantity < 0)
        return cli_usage_error(&cmd_model, "--quantity is P, u, tau_s or R, got '%s'", arg);
      return 0;
  }
  return CLI_OPT_UNHANDLED;
}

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

/* The header row; `first` (may be NULL) is an extra leading column. */
static void write_header(FILE *f, const char *first, const struct pf_params *p,
                         const struct pf_model *m) {
  if (first != NULL) pf_csv_put_text(f, first, 1);
  const char *head[] = {"t_s", "P_mmHg", "Ps_mmHg", "Pb_mmHg", "Pc_mmHg", "u_m_s"};
  for (int i = 0; i < 6; i++) pf_csv_put_text(f, head[i], i == 0 && first == NULL);
  char name[PF_NAME_MAX + 16];
  for (int i = 0; i < m->n_terms; i++) {
    snprintf(name, sizeof name, "u_%s_m_s", p->term[m->term[i]].name);
    pf_csv_put_text(f, name, 0);
  }
  pf_csv_put_text(f, "R_m", 0);
  pf_csv_put_text(f, "tau_s_Pa", 0);
  pf_csv_end_row(f);
}

/* The rows of c; with_value adds `value` as a leading column. */
static void write_rows(FILE *f, const struct columns *c, int with_value, double value) {
  for (size_t j = 0; j < c->n; j++) {
    if (with_value) pf_csv_put_number(f, value, 1);
    const double row[] = {c->t[j], c->P[j], c->Ps[j], c->Pb[j], c->Pc[j], c->u[j]};
    for (int i = 0; i < 6; i++) pf_csv_put_number(f, row[i], i == 0 && !with_value);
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

/* Everything one run evaluates: a curve per value (one without --vary). */
struct run {
  const struct model_args *a;     /* the options */
  const struct pf_params *p;      /* the parameter file as read */
  int site;                       /* evaluated site */
  struct cli_vary vary;           /* the sweep, when a->vary is set */
  int n;                          /* number of curves */
  struct curve *cv;               /* n curves */
};

/* Evaluates curve k of r at parameters q. Returns an exit code. */
static int evaluate(struct run *r, int k, const struct pf_params *q, size_t n) {
  struct curve *cv = &r->cv[k];
  struct pf_error err = {0};
  enum pf_status st = pf_model_init(&cv->m, q, r->site, &err);
  if (st != PF_OK) return cli_fail(st, &err);
  if (alloc_columns(&cv->c, n, cv->m.n_terms) != 0) {
    cli_error("out of memory for %zu samples", n);
    return CLI_EXIT_RUNTIME;
  }
  for (size_t j = 0; j < n; j++) cv->c.t[j] = (double)j * r->a->dt_s;
  struct columns *c = &cv->c;
  struct pf_model_out out = {c->P, c->Ps, c->Pb, c->Pc, c->u, c->u_term, c->R, c->tau};
  if ((st = pf_model_eval(&cv->m, c->t, n, &out)) != PF_OK) {
    pf_error_set(&err, st, q->file, 0, "the model is not finite at these parameters%s%s",
                 r->a->vary ? " with --vary " : "", r->a->vary ? r->vary.label[k] : "");
    return cli_fail(st, &err);
  }
  return CLI_EXIT_OK;
}

/* Evaluates every curve of r. Returns an exit code. */
static int evaluate_all(struct run *r) {
  double nd = floor(r->a->t_end_s / r->a->dt_s + 0.5) + 1;
  if (nd > 1e7 || nd * r->n > 2e7 || nd < 2)
    return cli_usage_error(&cmd_model, "--t-end/--dt gives %.0f samples (2 .. 1e7)", nd);
  struct pf_params *q = malloc(sizeof *q);
  if (q == NULL) return CLI_EXIT_RUNTIME;
  int rc = CLI_EXIT_OK;
  for (int k = 0; k < r->n && rc == CLI_EXIT_OK; k++) {
    *q = *r->p;
    if (r->a->vary != NULL) rc = cli_vary_apply(&r->vary, k, q);
    if (rc == CLI_EXIT_OK) rc = evaluate(r, k, q, (size_t)nd);
  }
  free(q);
  return rc;
}

/* The CSV of r: the plain table, or the long table of a sweep. */
static void write_csv(FILE *f, const struct run *r) {
  int sweep = r->a->vary != NULL;
  write_header(f, sweep ? r->vary.column : NULL, r->p, &r->cv[0].m);
  for (int k = 0; k < r->n; k++)
    write_rows(f, &r->cv[k].c, sweep, sweep ? r->vary.values.si[k] : 0);
}

/* Writes the CSV (stdout or -o), the plot and the summary. */
static int write_outputs(const struct run *r) {
  const struct model_args *a = r->a;
  struct pf_error err = {0};
  enum pf_status st = PF_OK;
  if (a->output == NULL) {
    write_csv(stdout, r);
  } else {
    struct pf_out o;
    if ((st = pf_out_open(&o, a->output, &err)) == PF_OK) {
      write_csv(o.f, r);
      st = pf_out_commit(&o, &err);
    }
  }
  if (st == PF_OK && a->plot != NULL) {
    const char *labels[CLI_LIST_MAX];
    char what[160];
    for (int k = 0; k < r->n; k++) labels[k] = r->vary.label[k];
    snprintf(what, sizeof what, "sweep of %s", r->vary.name);
    st = a->vary == NULL
             ? model_plot_single(a->plot, a->quantity, &r->cv[0], r->p, &err)
             : model_plot_sweep(a->plot, a->quantity, r->cv, r->n, labels, what, r->p, &err);
  }
  if (st != PF_OK) {
    cli_fail(st, &err);
    return CLI_EXIT_RUNTIME;
  }
  for (int k = 0; a->summary && k < r->n; k++) {
    if (a->vary != NULL) fprintf(stderr, "%s\n", r->vary.label[k]);
    print_summary(stderr, &r->cv[k].c, r->p, &r->cv[k].m);
  }
  return CLI_EXIT_OK;
}

/* Reads the file, sets up the sweep, evaluates and writes. */
static int run_file(const struct model_args *a, const char *path, struct pf_params *p) {
  int rc0 = cli_read_params(path, p);
  if (rc0 != 0) return rc0;
  struct run *r = calloc(1, sizeof *r);
  if (r == NULL) return CLI_EXIT_RUNTIME;
  r->a = a;
  r->p = p;
  r->site = choose_site(p, a->site);
  r->n = 1;
  int rc = r->site < 0 ? CLI_EXIT_USAGE : CLI_EXIT_OK;
  if (rc == CLI_EXIT_OK && a->vary != NULL &&
      (rc = cli_vary_parse(&cmd_model, a->vary, p, &r->vary)) == CLI_EXIT_OK)
    r->n = r->vary.values.n;
  if (rc == CLI_EXIT_OK && (r->cv = calloc((size_t)r->n, sizeof *r->cv)) == NULL)
    rc = CLI_EXIT_RUNTIME;
  if (rc == CLI_EXIT_OK) rc = evaluate_all(r);
  if (rc == CLI_EXIT_OK) rc = write_outputs(r);
  for (int k = 0; r->cv != NULL && k < r->n; k++) free(r->cv[k].c.block);
  free(r->cv);
  free(r);
  return rc;
}

static int run_model(int argc, char **argv) {
  struct model_args a = {NULL, 1.0, 1e-3, NULL, 0, NULL, NULL, Q_P, 0};
  int first, r = cli_parse(&cmd_model, argc, argv, &a, &first);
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
  r = run_file(&a, path, p);
  free(p);
  return r;
}
