/* settings.c: the settings text hashed for --resume and the settings of
 * summary.json (settings.h), both made from the one list of fit settings
 * (fit_settings.h). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "batch/fit_settings.h"
#include "batch/settings.h"

/* Every fit setting: the command-line ones, then the fixed ones. */
#define SETTING_ID(id, ...) S_##id,
enum setting { PF_FIT_SETTINGS(SETTING_ID) PF_FIT_FIXED_SETTINGS(SETTING_ID) N_SETTINGS };

#define SETTING_KEY_X(id, opt, arg, help, key) key,
#define SETTING_KEY_Y(id, key) key,
static const char *const setting_key[N_SETTINGS] = {PF_FIT_SETTINGS(SETTING_KEY_X)
                                                        PF_FIT_FIXED_SETTINGS(SETTING_KEY_Y)};

/* The value of one setting: a number, a truth or a text (NULL: none). */
struct value {
  enum { V_NONE, V_NUM, V_BOOL, V_TEXT } kind; /* V_NONE: an alias, no term */
  double num;        /* V_NUM, V_BOOL (0 or 1) */
  const char *text;  /* V_TEXT; NULL when unset */
};

static struct value num(double v) { return (struct value){V_NUM, v, NULL}; }
static struct value truth(int b) { return (struct value){V_BOOL, b != 0, NULL}; }
static struct value text(const char *s) { return (struct value){V_TEXT, 0, s}; }

static struct value setting_value(const struct pf_batch_options *a, enum setting s) {
  const struct pf_fit_options *o = &a->fit;
  switch (s) {
    case S_SEED: return num((double)o->seed);
    case S_TRIES: return num(o->tries > 1 ? o->tries : 1);
    case S_CONFIRM_RUNS: return num(o->confirm_runs);
    case S_ALGORITHM: return text(o->algorithm);
    case S_STARTS: return num(o->n_starts);
    case S_MAXEVAL: return num((double)o->maxeval);
    case S_MAX_OMEGA: return num(o->max_omega_rad_s);
    case S_PROFILE:
      return text(o->profile_u_c == PF_FIT_PROFILE_OFF     ? "off"
                  : o->profile_u_c == PF_FIT_PROFILE_LOCAL ? "local"
                                                           : "global");
    case S_NO_PROFILE: return (struct value){V_NONE, 0, NULL};
    case S_NO_STAGES: return truth(o->staged);
    case S_TERMS: return text(o->terms_auto ? "auto" : "all");
    case S_NOISE: return num(o->noise_mmhg);
    case S_NOISE_LC: return (struct value){V_NONE, 0, NULL}; /* alias of --noise-mmHg */
    case S_RESAMPLE: return num(a->resample_hz);
    case S_INPUT_FORMAT: return text(pf_input_format_name(a->read.format));
    case S_FORMAT: return (struct value){V_NONE, 0, NULL}; /* alias of --input-format */
    case S_SIGNAL: return text(a->read.signal);
    case S_FROM: return num(a->read.from_s);
    case S_TO: return num(a->read.to_s);
    case S_RATE: return num(a->read.rate_hz);
    case S_PLOT_FORMAT: return text(a->plot_svg ? "svg" : "png");
    case S_VELOCITY_NOISE: return num(o->velocity_noise_m_s);
    case S_LOCAL_MAXEVAL: return num(o->local_maxeval);
    case S_POLISH_COUNT: return num(o->polish_count);
    case S_POLISH_MAXITER: return num(o->polish_maxiter);
    case S_FTOL_REL: return num(o->ftol_rel);
    case S_XTOL_REL: return num(o->xtol_rel);
    case S_DENSE_FACTOR: return num(o->dense_factor);
    case S_PROFILE_PARAMS: return text(o->profile_params);
    case N_SETTINGS: break;
  }
  return text(NULL);
}

/* The settings that change a fit, as text: tool=V;KEY=VALUE;... (numbers
 * %.17g, truths 0/1, an unset text empty). */
static void settings_text(const struct pf_batch_options *a, char *buf, size_t size) {
  size_t n = (size_t)snprintf(buf, size, "tool=%s", a->tool_version);
  for (int s = 0; s < N_SETTINGS && n < size; s++) {
    struct value v = setting_value(a, (enum setting)s);
    if (v.kind == V_NONE) continue;
    if (v.kind == V_TEXT)
      n += (size_t)snprintf(buf + n, size - n, ";%s=%s", setting_key[s], v.text ? v.text : "");
    else
      n += (size_t)snprintf(buf + n, size - n, ";%s=%.17g", setting_key[s], v.num);
  }
}

void pf_batch_settings_hash(const struct pf_batch_options *o, char hex[PF_SHA256_HEX]) {
  char buf[4096];
  settings_text(o, buf, sizeof buf);
  pf_sha256_buffer(buf, strlen(buf), hex);
}

/* Adds every fit setting to j. */
static void add_settings(struct pf_json *j, const struct pf_batch_options *a) {
  for (int s = 0; s < N_SETTINGS; s++) {
    struct value v = setting_value(a, (enum setting)s);
    if (v.kind == V_NONE) continue;
    if (v.kind == V_BOOL) pf_json_add_bool(j, setting_key[s], v.num != 0);
    else if (v.kind == V_NUM) pf_json_add_number(j, setting_key[s], v.num);
    else if (v.text) pf_json_add_string(j, setting_key[s], v.text);
    else pf_json_add_null(j, setting_key[s]);
  }
}

struct pf_json *pf_batch_settings_json(const struct pf_batch_settings_ctx *c) {
  const struct pf_batch_options *a = c->o;
  struct pf_json *j = pf_json_object();
  if (j == NULL) return NULL;
  pf_json_add_string(j, "params", a->params_path);
  pf_json_add_string(j, "params_sha256", c->params_sha);
  if (a->pair_params_path) pf_json_add_string(j, "pair_params", a->pair_params_path);
  if (a->pair_params_path) pf_json_add_string(j, "pair_params_sha256", c->pair_sha);
  pf_json_add_string(j, "settings_sha256", c->settings_sha);
  add_settings(j, a);
  if (a->pattern) pf_json_add_string(j, "pattern", a->pattern);
  if (c->manifest) pf_json_add_string(j, "manifest", c->manifest);
  pf_json_add_bool(j, "recursive", a->recursive);
  struct pf_json *files = pf_json_array(), *bad = pf_json_array();
  for (size_t i = 0; files && i < c->sums->n_files; i++) pf_json_add_string(files, NULL, c->sums->file[i]);
  for (size_t i = 0; bad && i < c->n_bad && i < PF_BATCH_BAD_KEPT; i++) pf_json_add_string(bad, NULL, c->bad[i]);
  pf_json_add(j, "summary_exports", files);
  pf_json_add_string(j, "summary_exports_sha256", c->sums_sha);
  pf_json_add_number(j, "summary_exports_failed", (double)c->n_bad);
  pf_json_add(j, "summary_errors", bad);
  return j;
}
