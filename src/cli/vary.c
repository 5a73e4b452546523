/* vary.c: value lists and parameter sweeps on the command line (vary.h). */
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "pulsefit/model.h"
#include "pulsefit/units.h"
#include "vary.h"

/* The unit written after the number in item ("" when none), into buf. */
static void item_unit(const char *item, char *buf, size_t size) {
  char *end = NULL;
  errno = 0;
  (void)strtod(item, &end);
  while (end != NULL && *end == ' ') end++;
  snprintf(buf, size, "%s", end != NULL && end != item ? end : "");
  size_t n = strlen(buf);
  while (n > 0 && buf[n - 1] == ' ') buf[--n] = '\0';
}

/* Formats si in unit (or bare) as "4 m/s" into buf. */
static void format_value(double si, const char *unit, char *buf, size_t size) {
  const struct pf_unit *u = unit[0] != '\0' ? pf_unit_find(unit) : NULL;
  double v = u != NULL ? si / u->to_si : si;
  snprintf(buf, size, "%.6g%s%s", v, u != NULL ? " " : "", u != NULL ? unit : "");
}

int cli_list_parse(const char *text, enum pf_dim dim, const char *bare_unit,
                   struct cli_list *out, char *why, int why_size) {
  char copy[1024], *items[CLI_LIST_MAX + 1];
  int n = 0;
  if (snprintf(copy, sizeof copy, "%s", text) >= (int)sizeof copy)
    return snprintf(why, (size_t)why_size, "the list is too long"), -1;
  for (char *s = copy, *c; n <= CLI_LIST_MAX; s = c + 1) {
    items[n++] = s;
    if ((c = strchr(s, ',')) == NULL) break;
    *c = '\0';
  }
  if (n > CLI_LIST_MAX)
    return snprintf(why, (size_t)why_size, "more than %d values", CLI_LIST_MAX), -1;
  char last_unit[32], unit[32];
  item_unit(items[n - 1], last_unit, sizeof last_unit);
  const char *dflt = last_unit[0] != '\0' ? last_unit : bare_unit;
  for (int i = 0; i < n; i++) {
    item_unit(items[i], unit, sizeof unit);
    const char *u = unit[0] != '\0' ? unit : dflt;
    if (cli_parse_quantity(items[i], dim, dflt, &out->si[i]) != 0) {
      if (dim == PF_DIM_NONE)
        snprintf(why, (size_t)why_size, "'%s' is not a plain number", items[i]);
      else
        snprintf(why, (size_t)why_size, "'%s'%s%s is not a %s (in a unit of %s)", items[i],
                 unit[0] == '\0' && u[0] != '\0' ? " in " : "", unit[0] == '\0' ? u : "",
                 pf_dim_name(dim), pf_dim_si_name(dim));
      return -1;
    }
    format_value(out->si[i], u, out->text[i], sizeof out->text[i]);
  }
  out->n = n;
  return 0;
}

int cli_vary_parse(const struct cli_command *cmd, const char *spec,
                   struct pf_params *p, struct cli_vary *out) {
  const char *eq = strchr(spec, '=');
  if (eq == NULL || eq == spec || (size_t)(eq - spec) >= sizeof out->name)
    return cli_usage_error(cmd, "--vary needs NAME=V1,V2,..., got '%s'", spec);
  memset(out, 0, sizeof *out);
  memcpy(out->name, spec, (size_t)(eq - spec));
  if (pf_params_find(p, out->name, &out->key) == NULL)
    return cli_usage_error(cmd, "--vary: %s has no parameter '%s' (write SECTION.KEY, "
                           "e.g. radial.u_c or F.q)", p->file, out->name);
  char why[160];
  if (cli_list_parse(eq + 1, out->key->dim, out->key->bare_unit, &out->values, why,
                     sizeof why) != 0)
    return cli_usage_error(cmd, "--vary %s: %s", out->name, why);
  for (int i = 0; i < out->values.n; i++) {
    if (out->key->integer && out->values.si[i] != floor(out->values.si[i]))
      return cli_usage_error(cmd, "--vary %s: %s is not a whole number", out->name,
                             out->values.text[i]);
    snprintf(out->label[i], sizeof out->label[i], "%s = %s", out->name,
             out->values.text[i]);
  }
  pf_unit_column_name(out->column, sizeof out->column, out->name, out->key->si_unit);
  return 0;
}

int cli_vary_apply(const struct cli_vary *v, int i, struct pf_params *p) {
  struct pf_param *par = pf_params_find(p, v->name, NULL);
  if (par == NULL) return CLI_EXIT_INPUT;
  par->value = v->values.si[i];
  par->is_free = 0; /* a model run ignores fit bounds */
  struct pf_error err = {0};
  enum pf_status st = pf_params_validate(p, &err);
  if (st == PF_OK) st = pf_model_check(p, &err);
  if (st == PF_OK) return 0;
  cli_error("--vary %s: %s", v->label[i], err.msg[0] ? err.msg : pf_status_string(st));
  return CLI_EXIT_INPUT;
}
