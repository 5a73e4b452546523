/* vary.h: value lists on the command line: "V1,V2,...[UNIT]" (--kappa of
 * `pulsefit profile`) and parameter sweeps "NAME=V1,V2,...[UNIT]" (--vary of
 * `pulsefit model`), with units and labels for legends. */
#ifndef PULSEFIT_CLI_VARY_H
#define PULSEFIT_CLI_VARY_H

#include "cli.h"
#include "pulsefit/params.h"

#define CLI_LIST_MAX 24 /* values in one list (one plot legend) */

/* A parsed value list. */
struct cli_list {
  int n;                          /* number of values */
  double si[CLI_LIST_MAX];        /* the values, SI */
  char text[CLI_LIST_MAX][64];    /* each in its written unit, e.g. "4 m/s" */
};

/* Parses "V1,V2,...[UNIT]" of dimension dim into out. A value may carry
 * its own unit; one without takes the unit written after the last value,
 * or bare_unit when there is none. Returns 0, or -1 with a reason in why
 * (why_size bytes). */
int cli_list_parse(const char *text, enum pf_dim dim, const char *bare_unit,
                   struct cli_list *out, char *why, int why_size);

/* A parameter sweep. */
struct cli_vary {
  char name[80];                   /* qualified name, e.g. "radial.u_c" */
  const struct pf_key_info *key;   /* the parameter's key */
  struct cli_list values;          /* the values */
  char label[CLI_LIST_MAX][160];   /* legend text, e.g. "radial.u_c = 4 m/s" */
  char column[96];                 /* CSV column, e.g. "radial.u_c_m_s" */
};

/* Parses "NAME=V1,V2,...[UNIT]" with NAME a parameter of p (pf_params_find).
 * Integer keys need whole values. Returns 0, or prints a usage error for
 * cmd and returns CLI_EXIT_USAGE. */
int cli_vary_parse(const struct cli_command *cmd, const char *spec,
                   struct pf_params *p, struct cli_vary *out);

/* Sets the i-th value of v in p and checks p (pf_params_validate,
 * pf_model_check). Returns 0, or prints why and returns CLI_EXIT_INPUT. */
int cli_vary_apply(const struct cli_vary *v, int i, struct pf_params *p);

#endif
