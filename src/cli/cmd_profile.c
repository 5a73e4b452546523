/* cmd_profile.c: `pulsefit profile PARAMS.ini --term NAME`: the axial
 * velocity profile u_z(r) = u_0 alpha_z(r~) Psi (Eq. 37 with Eq. 38's text)
 * of one term across the radius, from the axis to the wall r~_a, for one
 * or several kappa (Fig. 3 of the paper), as CSV and an optional plot. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "pulsefit/model.h"
#include "io/output.h"
#include "pulsefit/params.h"
#include "report/plot.h"
#include "vary.h"

#define PSI_FIG3 2e-3 /* Psi at the systolic peak in the caption of Fig. 3 */

enum profile_opt { PO_TERM = 1, PO_KAPPA, PO_PSI, PO_POINTS, PO_OUTPUT, PO_PLOT, PO_QUIET };

static const struct cli_opt profile_opts[] = {
    {PO_TERM, "term", 0, "NAME", "the flow term (default: the only term)"},
    {PO_KAPPA, "kappa", 0, "LIST", "kappa values, e.g. 1,3,5 (default: the term's kappa)"},
    {PO_PSI, "psi", 0, "VALUE", "the value of Psi (default 2e-3, Fig. 3's systolic peak)"},
    {PO_POINTS, "points", 0, "N", "radial samples from the axis to the wall (default 201)"},
    {PO_OUTPUT, "output", 'o', "FILE", "output file of the CSV (default or '-': stdout)"},
    {PO_PLOT, "plot", 0, "FILE", "draw the profiles into FILE.png or FILE.svg"},
{PO_QUIET, "quiet", 'q', NULL, "no warnings (the CSV is unchanged)"},
    CLI_OPT_END};

static int run_profile(int argc, char **argv);
static int handle(void *user, int id, const char *arg);

const struct cli_command cmd_profile = {
    "profile", "axial velocity profile u_z(r) of a term (Eq. 37, Fig. 3)",
    "PARAMS.ini [--term NAME] [OPTIONS]",
    "Evaluates u_z(r) = u_0 alpha_z(r~) Psi (Eq. 37) of one term from the axis\n"
    "(r = 0) to the wall (r = R_0 + xi_m, r~ = r~_a, where u_z = 0 by Eq. 33),\n"
    "for each --kappa, at a fixed value of Psi. Writes the CSV columns\n"
    "kappa,r_m,r_tilde,alpha_z,u_z_m_s (one block per kappa); --plot draws\n"
    "u_z against r with one labelled curve per kappa.",
    profile_opts, handle, run_profile};

/* Options of one run. */
struct profile_args {
  const char *term;       /* --term, NULL = the only one */
  const char *kappa;      /* --kappa list text, NULL = the term's */
  double psi;             /* --psi */
  long points;            /* --points */
  const char *output;     /* -o, NULL = stdout */
  const char *plot;       /* --plot, NULL = none */
  int quiet;              /* -q */
};

static int handle(void *user, int id, const char *arg) {
  struct profile_args *a = user;
  switch ((enum profile_opt)id) {
    case PO_TERM: a->term = arg; return 0;
    case PO_KAPPA: a->kappa = arg; return 0;
    case PO_OUTPUT: a->output = arg; return 0;
    case PO_QUIET: a->quiet = 1; return 0;
    case PO_PSI:
      if (cli_parse_quantity(arg, PF_DIM_NONE, "", &a->psi) != 0)
        return cli_usage_error(&cmd_profile, "--psi needs a number, got '%s'", arg);
      return 0;
    case PO_POINTS:
      if (cli_parse_count(arg, &a->points) != 0 || a->points < 2 || a->points > 1000000)
        return cli_usage_error(&cmd_profile, "--points needs 2 .. 1000000, got '%s'", arg);
      return 0;
    case PO_PLOT:
      if (pf_plot_format_from_path(arg) == PF_PLOT_NONE)
        return cli_usage_error(&cmd_profile, "--plot needs a .png or .svg file, got '%s'", arg);
      a->plot = arg;
      return 0;
  }
  return CLI_OPT_UNHANDLED;
}

/* The profiles: one block of columns per kappa. */
struct profiles {
  int n_kappa;                        /* number of profiles */
  size_t n;                           /* samples per profile */
  double *block;                      /* one allocation for every column */
  double *r_m[CLI_LIST_MAX];          /* radius r, m */
  double *r_tilde[CLI_LIST_MAX];      /* r~ = r/R_0 */
  double *alpha_z[CLI_LIST_MAX];      /* alpha_z(r~), Eq. (37) */
  double *u_z[CLI_LIST_MAX];          /* u_z = u_0 alpha_z Psi, m/s */
  struct cli_list kappa;              /* the kappa values */
  char label[CLI_LIST_MAX][80];       /* legend text per profile */
};

/* Index of the term: --term NAME, or the only one. -1 after an error. */
static int choose_term(const struct pf_params *p, const char *name) {
  for (int t = 0; name != NULL && t < p->n_terms; t++)
    if (strcmp(p->term[t].name, name) == 0) return t;
  if (name != NULL) {
    cli_usage_error(&cmd_profile, "%s has no term '%s'", p->file, name);
    return -1;
  }
  if (p->n_terms == 1) return 0;
  cli_usage_error(&cmd_profile, "%s has %d terms; choose one with --term", p->file,
                  p->n_terms);
  return -1;
}

/* Eq. (37) across the radius for kappa number k of pr, term t of p
 * (whose kappa is replaced). Returns an exit code. */
static int fill_profile(struct profiles *pr, int k, const struct pf_params *p, int t,
                        double psi) {
  struct pf_params *q = malloc(sizeof *q);
  if (q == NULL) return CLI_EXIT_RUNTIME;
  *q = *p;
  double kappa = pr->kappa.si[k];
  q->term[t].p[PF_TERM_KAPPA].value = kappa;
  struct pf_term_derived d;
  struct pf_error err = {0};
  enum pf_status st = pf_term_derive(q, t, &d, &err);
  double n_exp = q->term[t].p[PF_TERM_N].value, R0 = q->term[t].p[PF_TERM_R0].value;
  free(q);
  if (st != PF_OK) {
    cli_error("%s: --kappa %s: %s", p->file, pr->kappa.text[k], err.msg);
    return CLI_EXIT_INPUT;
  }
  for (size_t j = 0; j < pr->n; j++) {
    /* r~ from the axis to the wall r~_a (Eq. 34), the last sample exactly */
    double r = j + 1 == pr->n ? d.r_a : d.r_a * (double)j / (double)(pr->n - 1);
    pr->r_tilde[k][j] = r;
    pr->r_m[k][j] = r * R0;
    pr->alpha_z[k][j] = pf_profile_alpha_z(&d, n_exp, kappa, r);
    pr->u_z[k][j] = d.u_0_m_s * pr->alpha_z[k][j] * psi;
  }
  snprintf(pr->label[k], sizeof pr->label[k], "κ = %s", pr->kappa.text[k]);
  return CLI_EXIT_OK;
}

/* Allocates the columns of pr (n_kappa profiles of n samples). */
static int alloc_profiles(struct profiles *pr) {
  pr->block = malloc(sizeof(double) * 4 * pr->n * (size_t)pr->kappa.n);
  if (pr->block == NULL) return -1;
  pr->n_kappa = pr->kappa.n;
  for (int k = 0; k < pr->n_kappa; k++) {
    double *b = pr->block + (size_t)(4 * k) * pr->n;
    pr->r_m[k] = b;
    pr->r_tilde[k] = b + pr->n;
    pr->alpha_z[k] = b + 2 * pr->n;
    pr->u_z[k] = b + 3 * pr->n;
  }
  return 0;
}

static void write_csv(FILE *f, const struct profiles *pr) {
  const char *head[] = {"kappa", "r_m", "r_tilde", "alpha_z", "u_z_m_s"};
  for (int i = 0; i < 5; i++) pf_csv_put_text(f, head[i], i == 0);
  pf_csv_end_row(f);
  for (int k = 0; k < pr->n_kappa; k++)
    for (size_t j = 0; j < pr->n; j++) {
      const double row[] = {pr->kappa.si[k], pr->r_m[k][j], pr->r_tilde[k][j],
                            pr->alpha_z[k][j], pr->u_z[k][j]};
      for (int i = 0; i < 5; i++) pf_csv_put_number(f, row[i], i == 0);
      pf_csv_end_row(f);
    }
}

/* u_z against r, in mm and mm/s, one curve per kappa. */
static enum pf_status plot_profiles(const char *path, const struct profiles *pr,
                                    const struct pf_params *p, int t, double psi,
                                    struct pf_error *err) {
  double *mm = malloc(sizeof(double) * 2 * pr->n * (size_t)pr->n_kappa);
  if (mm == NULL) return pf_error_set(err, PF_ERR_NOMEM, NULL, 0, "out of memory");
  struct pf_plot_series s[CLI_LIST_MAX];
  for (int k = 0; k < pr->n_kappa; k++) {
    double *r = mm + (size_t)(2 * k) * pr->n, *u = r + pr->n;
    for (size_t j = 0; j < pr->n; j++) {
      r[j] = pr->r_m[k][j] * 1e3;
      u[j] = pr->u_z[k][j] * 1e3;
    }
    s[k] = (struct pf_plot_series){pr->label[k], r, u, pr->n, PF_PLOT_LINE, 0};
  }
  struct pf_plot_panel panel = {"r (mm)", "u_z (mm/s)", s, pr->n_kappa, 1, 1};
  char title[400];
  snprintf(title, sizeof title, "%s, term %s: u_z = u_0 α_z(r/R_0) Ψ, Ψ = %g (Eq. 37)",
           p->file, p->term[t].name, psi);
  enum pf_status st = pf_plot_write(path, pf_plot_format_from_path(path), title, &panel,
                                    1, err);
  free(mm);
  return st;
}

/* Writes the CSV (stdout or -o) and the plot. */
static int write_outputs(const struct profile_args *a, const struct profiles *pr,
                         const struct pf_params *p, int t) {
  struct pf_error err = {0};
  enum pf_status st = PF_OK;
  if (a->output == NULL) {
    write_csv(stdout, pr);
  } else {
    struct pf_out o;
    if ((st = pf_out_open(&o, a->output, &err)) == PF_OK) {
      write_csv(o.f, pr);
      st = pf_out_commit(&o, &err);
    }
  }
  if (st == PF_OK && a->plot != NULL) st = plot_profiles(a->plot, pr, p, t, a->psi, &err);
  if (st == PF_OK) return CLI_EXIT_OK;
  cli_fail(st, &err);
  return CLI_EXIT_RUNTIME;
}

/* Everything after the options: read, compute, write. */
static int run_file(const struct profile_args *a, const char *path, struct pf_params *p) {
  int rc0 = cli_read_params(path, p);
  if (rc0 != 0) return rc0;
  int t = choose_term(p, a->term);
  if (t < 0) return CLI_EXIT_USAGE;
  struct profiles pr = {0};
  pr.n = (size_t)a->points;
  char why[160], own[64];
  snprintf(own, sizeof own, "%.17g", p->term[t].p[PF_TERM_KAPPA].value);
  if (cli_list_parse(a->kappa ? a->kappa : own, PF_DIM_NONE, "", &pr.kappa, why,
                     sizeof why) != 0)
    return cli_usage_error(&cmd_profile, "--kappa: %s", why);
  for (int k = 0; k < pr.kappa.n; k++)
    if (!(pr.kappa.si[k] > 0))
      return cli_usage_error(&cmd_profile, "--kappa: %s is not > 0", pr.kappa.text[k]);
  if (alloc_profiles(&pr) != 0) return CLI_EXIT_RUNTIME;
  int rc = CLI_EXIT_OK;
  for (int k = 0; k < pr.n_kappa && rc == CLI_EXIT_OK; k++)
    rc = fill_profile(&pr, k, p, t, a->psi);
  if (rc == CLI_EXIT_OK) rc = write_outputs(a, &pr, p, t);
  free(pr.block);
  return rc;
}

static int run_profile(int argc, char **argv) {
  struct profile_args a = {NULL, NULL, PSI_FIG3, 201, NULL, NULL, 0};
  int first, r = cli_parse(&cmd_profile, argc, argv, &a, &first);
  if (r >= 0) return r;
  if (argc - first != 1)
    return cli_usage_error(&cmd_profile, "expected one parameter file, got %d",
                           argc - first);
  const char *path = argv[first];
  const char *outs[] = {a.output, a.plot};
  for (int i = 0; i < 2; i++)
    if (outs[i] != NULL && pf_same_file(outs[i], path))
      return cli_usage_error(&cmd_profile, "%s would overwrite the parameter file",
                             outs[i]);
  struct pf_params *p = malloc(sizeof *p);
  if (p == NULL) return CLI_EXIT_RUNTIME;
  r = run_file(&a, path, p);
  free(p);
  return r;
}
