/* params.c: the parameter-set key tables, value parsing ("NUMBER [UNIT]
 * [fit LO HI]"), domain validation, lookup by qualified name, and writing a
 * parameter set back as an INI file. Reading the INI syntax itself is the
 * inih adapter's job (params_ini.c). */
#include <errno.h>
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "pulsefit/params.h"

/* Domains follow the model: Eqs. (23), (36) and (58) need P_ref, rho_b,
 * t_b, sigma_0, gamma, h and R_0 positive; Eq. (32) needs an integer n. */
static const struct pf_key_info site_keys[PF_SITE_NKEYS] = {
    [PF_SITE_RHO_B] = {"rho_b", PF_DIM_DENSITY, "kg/m^3", "kg/m^3", 0, 0, 1, 1, "> 0"},
    [PF_SITE_P_REF] = {"P_ref", PF_DIM_PRESSURE, "Pa", "Pa", 0, 0, 1, 1, "> 0"},
    [PF_SITE_U_C] = {"u_c", PF_DIM_VELOCITY, "m/s", "m/s", 0, 0, 0, 1, ">= 0"},
};

/* Eq. (59) prints b1..b3 in mmHg units; a bare number is read in them. */
static const struct pf_key_info sol_keys[PF_SOL_NKEYS] = {
    [PF_SOL_B1] = {"b1", PF_DIM_P_TIME, "mmHg*s", "Pa*s", 0, 0, 0, 0, "any"},
    [PF_SOL_B2] = {"b2", PF_DIM_P_RATE, "mmHg/s", "Pa/s", 0, 0, 0, 0, "any"},
    [PF_SOL_B3] = {"b3", PF_DIM_P_RATE2, "mmHg/s^2", "Pa/s^2", 0, 0, 0, 0, "any"},
    [PF_SOL_T_S] = {"t_s", PF_DIM_TIME, "s", "s", 0, 0, 1, 1, "> 0"},
    [PF_SOL_T0] = {"t0", PF_DIM_TIME, "s", "s", 0, 0, 1, 1, "> 0"},
};

static const struct pf_key_info term_keys[PF_TERM_NKEYS] = {
    [PF_TERM_Q] = {"q", PF_DIM_NONE, "", "", 0, 0, 0, 1, ">= 0"},
    [PF_TERM_C] = {"c", PF_DIM_NONE, "", "", 0, 0, 0, 0, "any"},
    [PF_TERM_KAPPA] = {"kappa", PF_DIM_NONE, "", "", 0, 0, 1, 1, "> 0"},
    [PF_TERM_N] = {"n", PF_DIM_NONE, "", "", 1, 1, 0, 1, "an integer >= 1"},
    [PF_TERM_SIGMA0] = {"sigma0", PF_DIM_NONE, "", "", 0, 0, 1, 1, "> 0"},
    [PF_TERM_GAMMA] = {"gamma", PF_DIM_NONE, "", "", 0, 0, 1, 1, "> 0"},
    [PF_TERM_T0] = {"t0", PF_DIM_TIME, "s", "s", 0, 0, 1, 1, "> 0"},
    [PF_TERM_T_B] = {"t_b", PF_DIM_TIME, "s", "s", 0, 0, 1, 1, "> 0"},
    [PF_TERM_L] = {"L", PF_DIM_LENGTH, "m", "m", 0, 0, 1, 1, "> 0"},
    [PF_TERM_H] = {"h", PF_DIM_LENGTH, "m", "m", 0, 0, 1, 1, "> 0"},
    [PF_TERM_Z] = {"z", PF_DIM_LENGTH, "m", "m", 0, 0, 0, 1, ">= 0"},
    [PF_TERM_XI_M] = {"xi_m", PF_DIM_LENGTH, "m", "m", 0, 0, 0, 0, "> -R0"},
    [PF_TERM_R0] = {"R0", PF_DIM_LENGTH, "m", "m", 0, 0, 1, 1, "> 0"},
};

const struct pf_key_info *pf_params_keys(enum pf_section_kind kind, int *n) {
  switch (kind) {
    case PF_SEC_SITE: *n = PF_SITE_NKEYS; return site_keys;
    case PF_SEC_SOLITARY: *n = PF_SOL_NKEYS; return sol_keys;
    case PF_SEC_TERM: *n = PF_TERM_NKEYS; return term_keys;
  }
  *n = 0;
  return NULL;
}

/* Parses a finite double from the whole token; 0 on failure. */
static int parse_number(const char *tok, double *out) {
  char *end = NULL;
  errno = 0;
  double v = strtod(tok, &end);
  /* Out of range either way (1e999, or below DBL_MIN: 1e-400, 0x1p-1074)
   * is refused, so what pf_params_write prints always reads back. */
  if (end == tok || *end != '\0' || errno == ERANGE || !isfinite(v) ||
      (v != 0 && fabs(v) < DBL_MIN))
    return 0;
  *out = v;
  return 1;
}

/* Splits text into at most max whitespace-separated tokens in buf. */
static int tokenize(const char *text, char *buf, size_t size, char **tok,
                    int max) {
  snprintf(buf, size, "%s", text);
  int n = 0;
  char *save = NULL;
  for (char *t = strtok_r(buf, " \t\r\n", &save); t != NULL;
       t = strtok_r(NULL, " \t\r\n", &save)) {
    if (n == max) return max + 1;
    tok[n++] = t;
  }
  return n;
}

/* Converts a number written in `unit` ("" = the key's bare unit) to SI. */
static enum pf_status to_si(const struct pf_key_info *key, const char *unit,
                            double v, double *si, struct pf_error *err) {
  const char *name = unit[0] != '\0' ? unit : key->bare_unit;
  if (name[0] == '\0') {
    *si = v;
    return PF_OK;
  }
  const struct pf_unit *u = pf_unit_find(name);
  if (u == NULL)
    return pf_error_set(err, PF_ERR_PARSE, NULL, 0, "unknown unit '%s'", name);
  if (u->dim != key->dim)
    return pf_error_set(err, PF_ERR_PARSE, NULL, 0,
                        "unit '%s' is a %s, but %s is a %s", name,
                        pf_dim_name(u->dim), key->name, pf_dim_name(key->dim));
  *si = v * u->to_si;
  return PF_OK;
}

enum pf_status pf_param_parse(const struct pf_key_info *key, const char *text,
                              struct pf_param *out, struct pf_error *err) {
  char buf[256], *tok[6];
  if (strlen(text) >= sizeof buf)
    return pf_error_set(err, PF_ERR_PARSE, NULL, 0, "value of %s is too long",
                        key->name);
  int n = tokenize(text, buf, sizeof buf, tok, 5);
  if (n == 0)
    return pf_error_set(err, PF_ERR_PARSE, NULL, 0, "%s has no value", key->name);
  memset(out, 0, sizeof *out);
  double v;
  if (!parse_number(tok[0], &v))
    return pf_error_set(err, PF_ERR_PARSE, NULL, 0,
                        "'%s' is not a finite number (key %s)", tok[0], key->name);
  int i = 1;
  if (i < n && strcmp(tok[i], "fit") != 0) {
    if (strlen(tok[i]) >= sizeof out->unit)
      return pf_error_set(err, PF_ERR_PARSE, NULL, 0, "unknown unit '%s'", tok[i]);
    snprintf(out->unit, sizeof out->unit, "%s", tok[i]);
    i++;
  }
  enum pf_status st = to_si(key, out->unit, v, &out->value, err);
  if (st != PF_OK) return st;
  if (i < n) {
    if (strcmp(tok[i], "fit") != 0 || n - i != 3)
      return pf_error_set(err, PF_ERR_PARSE, NULL, 0,
                          "expected 'NUMBER [UNIT] [fit LO HI]' for %s", key->name);
    double lo, hi;
    if (!parse_number(tok[i + 1], &lo) || !parse_number(tok[i + 2], &hi))
      return pf_error_set(err, PF_ERR_PARSE, NULL, 0,
                          "fit bounds of %s are not finite numbers", key->name);
    if ((st = to_si(key, out->unit, lo, &out->lo, err)) != PF_OK) return st;
    if ((st = to_si(key, out->unit, hi, &out->hi, err)) != PF_OK) return st;
    if (!(out->lo < out->hi))
      return pf_error_set(err, PF_ERR_INVALID, NULL, 0,
                          "fit bounds of %s need LO < HI (got %s, %s)", key->name,
                          tok[i + 1], tok[i + 2]);
    if (out->value < out->lo || out->value > out->hi)
      return pf_error_set(err, PF_ERR_INVALID, NULL, 0,
                          "%s = %s lies outside its fit bounds [%s, %s]",
                          key->name, tok[0], tok[i + 1], tok[i + 2]);
    out->is_free = 1;
  }
  return PF_OK;
}

/* Checks one value against its key's domain. */
static enum pf_status check_domain(const struct pf_key_info *key,
                                   const struct pf_param *p, const char *sec,
                                   const char *file, struct pf_error *err) {
  int bad = 0;
  if (key->has_min)
    bad = key->min_strict ? !(p->value > key->min) : !(p->value >= key->min);
  if (!bad && key->integer) bad = p->value != floor(p->value);
  if (!bad) return PF_OK;
  if (err) snprintf(err->key, sizeof err->key, "%s.%s", sec, key->name);
  return pf_error_set(err, PF_ERR_INVALID, file, p->line,
                      "%s.%s = %g %s is outside its domain (%s)", sec, key->name,
                      p->value, key->si_unit, key->domain_text);
}

enum pf_status pf_params_validate(const struct pf_params *p,
                                  struct pf_error *err) {
  enum pf_status st;
  if (p->n_sites < 1)
    return pf_error_set(err, PF_ERR_INVALID, p->file, 0, "no [site NAME] section");
  if (p->n_terms < 1)
    return pf_error_set(err, PF_ERR_INVALID, p->file, 0, "no [term NAME] section");
  for (int s = 0; s < p->n_sites; s++)
    for (int k = 0; k < PF_SITE_NKEYS; k++)
      if ((st = check_domain(&site_keys[k], &p->site[s].p[k], p->site[s].name,
                             p->file, err)) != PF_OK)
        return st;
  for (int k = 0; k < PF_SOL_NKEYS; k++)
    if ((st = check_domain(&sol_keys[k], &p->sol.p[k], "solitary", p->file,
                           err)) != PF_OK)
      return st;
  for (int t = 0; t < p->n_terms; t++) {
    const struct pf_term *tm = &p->term[t];
    for (int k = 0; k < PF_TERM_NKEYS; k++)
      if ((st = check_domain(&term_keys[k], &tm->p[k], tm->name, p->file,
                             err)) != PF_OK)
        return st;
    if (!(tm->p[PF_TERM_XI_M].value > -tm->p[PF_TERM_R0].value)) {
      if (err) snprintf(err->key, sizeof err->key, "%s.xi_m", tm->name);
      return pf_error_set(err, PF_ERR_INVALID, p->file, tm->p[PF_TERM_XI_M].line,
                          "%s.xi_m = %g m must exceed -R0 = %g m (Eq. 34 needs "
                          "R0 + xi_m > 0)", tm->name, tm->p[PF_TERM_XI_M].value,
                          -tm->p[PF_TERM_R0].value);
    }
  }
  return PF_OK;
}

int pf_params_site_index(const struct pf_params *p, const char *name) {
  for (int s = 0; s < p->n_sites; s++)
    if (strcmp(p->site[s].name, name) == 0) return s;
  return -1;
}

/* Index of key `name` in a table of n keys, or -1. */
static int key_index(const struct pf_key_info *keys, int n, const char *name) {
  for (int k = 0; k < n; k++)
    if (strcmp(keys[k].name, name) == 0) return k;
  return -1;
}

struct pf_param *pf_params_find(struct pf_params *p, const char *qname,
                                const struct pf_key_info **info) {
  const char *dot = strrchr(qname, '.');
  if (dot == NULL || dot == qname || (size_t)(dot - qname) >= PF_NAME_MAX)
    return NULL;
  char sec[PF_NAME_MAX];
  memcpy(sec, qname, (size_t)(dot - qname));
  sec[dot - qname] = '\0';
  const char *key = dot + 1;
  int k;
  if (strcmp(sec, "solitary") == 0) {
    if ((k = key_index(sol_keys, PF_SOL_NKEYS, key)) < 0) return NULL;
    if (info) *info = &sol_keys[k];
    return &p->sol.p[k];
  }
  int s = pf_params_site_index(p, sec);
  if (s >= 0) {
    if ((k = key_index(site_keys, PF_SITE_NKEYS, key)) < 0) return NULL;
    if (info) *info = &site_keys[k];
    return &p->site[s].p[k];
  }
  for (int t = 0; t < p->n_terms; t++) {
    if (strcmp(p->term[t].name, sec) != 0) continue;
    if ((k = key_index(term_keys, PF_TERM_NKEYS, key)) < 0) return NULL;
    if (info) *info = &term_keys[k];
    return &p->term[t].p[k];
  }
  return NULL;
}

/* Shortest "%.Ng" text of v that strtod reads back exactly. */
static void format_exact(double v, char *buf, int size) {
  for (int prec = 6; prec <= 17; prec++) {
    snprintf(buf, (size_t)size, "%.*g", prec, v);
    if (strtod(buf, NULL) == v) return;
  }
}

/* Factor from SI to the unit a param is written in. */
static double si_per_unit(const struct pf_key_info *key, const struct pf_param *p) {
  const char *name = p->unit[0] != '\0' ? p->unit : key->bare_unit;
  const struct pf_unit *u = name[0] != '\0' ? pf_unit_find(name) : NULL;
  return u != NULL ? u->to_si : 1.0;
}

void pf_param_format(const struct pf_key_info *key, const struct pf_param *param,
                     char *buf, int size) {
  double f = si_per_unit(key, param);
  char v[40], lo[40], hi[40];
  format_exact(param->value / f, v, sizeof v);
  int n = snprintf(buf, (size_t)size, "%s%s%s", v, param->unit[0] ? " " : "",
                   param->unit);
  if (param->is_free && n > 0 && n < size) {
    format_exact(param->lo / f, lo, sizeof lo);
    format_exact(param->hi / f, hi, sizeof hi);
    snprintf(buf + n, (size_t)(size - n), " fit %s %s", lo, hi);
  }
}

/* Writes the keys of one section. */
static void write_keys(FILE *f, const struct pf_key_info *keys, int n,
                       const struct pf_param *vals) {
  char buf[160];
  for (int k = 0; k < n; k++) {
    pf_param_format(&keys[k], &vals[k], buf, sizeof buf);
    fprintf(f, "%-6s = %s\n", keys[k].name, buf);
  }
}

enum pf_status pf_params_write(const struct pf_params *p, FILE *f) {
  for (int s = 0; s < p->n_sites; s++) {
    fprintf(f, "[site %s]\n", p->site[s].name);
    write_keys(f, site_keys, PF_SITE_NKEYS, p->site[s].p);
    fputc('\n', f);
  }
  fprintf(f, "[solitary]\n");
  write_keys(f, sol_keys, PF_SOL_NKEYS, p->sol.p);
  for (int t = 0; t < p->n_terms; t++) {
    fprintf(f, "\n[term %s]\nsite   = %s\n", p->term[t].name,
            p->site[p->term[t].site].name);
    write_keys(f, term_keys, PF_TERM_NKEYS, p->term[t].p);
  }
  return ferror(f) ? PF_ERR_IO : PF_OK;
}
