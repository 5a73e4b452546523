/* cmd_derive.c: `pulsefit derive PARAMS.ini`: every derived quantity of
 * every term (Eqs. 22-24, 26, 35-38, 40, 43, 58) as a table, or as JSON
 * with the unit in each key. For the paper presets this is Table 2. */
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "pulsefit/model.h"
#include "io/output.h"
#include "pulsefit/params.h"

enum derive_opt { DO_FORMAT = 1, DO_OUTPUT, DO_QUIET };

static const struct cli_opt derive_opts[] = {
    {DO_FORMAT, "format", 0, "table|json", "output format (default table)"},
    {DO_OUTPUT, "output", 'o', "FILE", "output file (default or '-': stdout)"},
{DO_QUIET, "quiet", 'q', NULL, "no warnings (the output is unchanged)"},
    CLI_OPT_END};

static int run_derive(int argc, char **argv);
static int handle(void *user, int id, const char *arg);

const struct cli_command cmd_derive = {
    "derive", "print the derived quantities of every term (Table 2)",
    "PARAMS.ini [OPTIONS]",
    "Prints mu_b, C_1, E, u_a, u_b, u_ref, u_0, P_0, De_b, U_b, U_c, k, beta,\n"
    "zeta, eps_b, the front arrival time z/u_b and the oscillation rate\n"
    "eps_b/(2 t_b) of each term. For fits/paper-*.ini these are Table 2.",
    derive_opts, handle, run_derive};

/* One row of the table. */
struct quantity {
  const char *label;   /* as printed in the table */
  const char *key;     /* JSON key, unit in the name */
  const char *unit;    /* unit shown in the table */
  double scale;        /* table value = SI value * scale */
  size_t offset;       /* field in struct pf_term_derived */
  const char *eq;      /* equation */
  const char *old_key; /* the key before the column-name scheme (docs/formats.md), also
                          written for one version; NULL when it did not change */
};

#define Q(label, key, unit, scale, field, eq) \
  {label, key, unit, scale, offsetof(struct pf_term_derived, field), eq, NULL}
static const struct quantity quantities[] = {
    {"mu_b", "mu_b_Pa_x_s", "Pa s", 1, offsetof(struct pf_term_derived, mu_b_Pa_s), "58",
     "mu_b_Pa_s"},
    Q("C_1", "C1_N_m", "N/m", 1, C1_N_m, "40"),
    Q("C_0", "C0_Pa_m", "Pa/m", 1, C0_Pa_m, "40"),
    Q("E", "E_Pa", "Pa", 1, E_Pa, "40"),
    Q("u_a", "u_a_m_s", "m/s", 1, u_a_m_s, "43"),
    Q("u_b", "u_b_m_s", "m/s", 1, u_b_m_s, "23"),
    Q("u_ref", "u_ref_m_s", "cm/s", 100, u_ref_m_s, "36"),
    Q("u_0", "u_0_m_s", "m/s", 1, u_0_m_s, "23"),
    Q("P_0", "P_0_Pa", "Pa", 1, P_0_Pa, "23"),
    Q("De_b", "De_b", "", 1, De_b, "24"),
    Q("Re", "Re", "", 1, Re, "22"),
    Q("U_b", "U_b", "", 1, U_b, "22"),
    Q("U_c", "U_c", "", 1, U_c, "22"),
    Q("k", "k", "", 1, k, "22"),
    Q("beta", "beta", "", 1, beta, "22"),
    Q("zeta", "zeta", "", 1, zeta, "26"),
    Q("eps_b", "eps_b", "", 1, eps_b, "24"),
    Q("eta_b", "eta_b", "", 1, eta_b, "24"),
    Q("r_a", "r_a", "", 1, r_a, "34"),
    Q("u_A", "u_A_m_s", "m/s", 1, u_A_m_s, "38"),
    Q("front z/u_b", "front_arrival_s", "ms", 1e3, front_s, "24"),
    Q("eps_b/(2 t_b)", "oscillation_rad_s", "rad/s", 1, tau_per_s, "24"),
};
#define N_QUANTITIES (sizeof quantities / sizeof quantities[0])

static double get(const struct pf_term_derived *d, const struct quantity *q) {
  return *(const double *)(const void *)((const char *)d + q->offset);
}

/* Options of one run. */
struct derive_args {
  int json;            /* --format json */
  const char *output;  /* -o */
  int quiet;           /* -q */
};

static int handle(void *user, int id, const char *arg) {
  struct derive_args *a = user;
  switch ((enum derive_opt)id) {
    case DO_OUTPUT: a->output = arg; return 0;
    case DO_QUIET: a->quiet = 1; return 0;
    case DO_FORMAT:
      if (strcmp(arg, "json") == 0)
        a->json = 1;
      else if (strcmp(arg, "table") == 0)
        a->json = 0;
      else
        return cli_usage_error(&cmd_derive, "--format is table or json, not '%s'", arg);
      return 0;
  }
  return CLI_OPT_UNHANDLED;
}

static void write_table(FILE *f, const struct pf_params *p,
                        const struct pf_term_derived *d) {
  fprintf(f, "%-16s %-6s %-5s", "quantity", "unit", "Eq.");
  for (int t = 0; t < p->n_terms; t++)
    fprintf(f, " %14s", p->term[t].name);
  fprintf(f, "\n%-16s %-6s %-5s", "site", "", "");
  for (int t = 0; t < p->n_terms; t++)
    fprintf(f, " %14s", p->site[p->term[t].site].name);
  fputc('\n', f);
  for (size_t i = 0; i < N_QUANTITIES; i++) {
    const struct quantity *q = &quantities[i];
    fprintf(f, "%-16s %-6s %-5s", q->label, q->unit, q->eq);
    for (int t = 0; t < p->n_terms; t++)
      fprintf(f, " %14.6g", get(&d[t], q) * q->scale);
    fputc('\n', f);
  }
}

static enum pf_status build_json(const struct pf_params *p,
                                 const struct pf_term_derived *d,
                                 struct pf_json **out) {
  struct pf_json *root = pf_json_object(), *terms = pf_json_object();
  enum pf_status st = root && terms ? PF_OK : PF_ERR_NOMEM;
  if (st == PF_OK) st = pf_json_add_string(root, "parameter_file", p->file);
  for (int t = 0; t < p->n_terms && st == PF_OK; t++) {
    struct pf_json *o = pf_json_object();
    if (o == NULL || (st = pf_json_add(terms, p->term[t].name, o)) != PF_OK) {
      pf_json_free(o);
      st = PF_ERR_NOMEM;
      break;
    }
    st = pf_json_add_string(o, "site", p->site[p->term[t].site].name);
    for (size_t i = 0; i < N_QUANTITIES && st == PF_OK; i++) {
      st = pf_json_add_number(o, quantities[i].key, get(&d[t], &quantities[i]));
      if (st == PF_OK && quantities[i].old_key)
        st = pf_json_add_number(o, quantities[i].old_key, get(&d[t], &quantities[i]));
    }
  }
  if (st == PF_OK) st = pf_json_add(root, "terms", terms);
  else pf_json_free(terms);
  if (st != PF_OK) pf_json_free(root);
  *out = st == PF_OK ? root : NULL;
  return st;
}

static int write_all(const struct derive_args *a, const struct pf_params *p,
                     const struct pf_term_derived *d) {
  struct pf_json *j = NULL;
  struct pf_error err = {0};
  enum pf_status st = a->json ? build_json(p, d, &j) : PF_OK;
  struct pf_out o = {0};
  FILE *f = stdout;
  if (st == PF_OK && a->output != NULL) {
    st = pf_out_open(&o, a->output, &err);
    f = o.f;
  }
  if (st == PF_OK) {
    if (a->json) st = pf_json_write(j, f);
    else write_table(f, p, d);
  }
  if (st == PF_OK && a->output != NULL) st = pf_out_commit(&o, &err);
  else if (a->output != NULL) pf_out_abort(&o);
  pf_json_free(j);
  if (st == PF_OK) return CLI_EXIT_OK;
  cli_fail(st, &err);
  return CLI_EXIT_RUNTIME;
}

static int run_derive(int argc, char **argv) {
  struct derive_args a = {0, NULL, 0};
  int first, r = cli_parse(&cmd_derive, argc, argv, &a, &first);
  if (r >= 0) return r;
  if (argc - first != 1)
    return cli_usage_error(&cmd_derive, "expected one parameter file, got %d",
                           argc - first);
  if (a.output != NULL && pf_same_file(a.output, argv[first]))
    return cli_usage_error(&cmd_derive, "-o %s would overwrite the parameter file",
                           a.output);
  struct pf_params *p = malloc(sizeof *p);
  struct pf_term_derived *d = malloc(sizeof *d * PF_MAX_TERMS);
  struct pf_error err = {0};
  r = p && d ? cli_read_params(argv[first], p) : CLI_EXIT_RUNTIME;
  enum pf_status st = PF_OK;
  for (int t = 0; r == 0 && st == PF_OK && t < p->n_terms; t++)
    st = pf_term_derive(p, t, &d[t], &err);
  if (r == 0) r = st == PF_OK ? write_all(&a, p, d) : cli_fail(st, &err);
  free(p);
  free(d);
  return r;
}
